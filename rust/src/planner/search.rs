//! The Eigengrasp planner's search state (GraspIt!'s `GraspPlanningState` with the
//! axis-angle position space and the eigengrasp posture space).
//!
//! Position (`PositionStateAA`, relative to the object frame): a translation `(tx, ty, tz)`
//! and a rotation by `alpha` about the axis `(sin theta cos phi, sin theta sin phi, cos theta)`;
//! the pose is that of the hand's approach frame, so the palm pose is
//! `T(t) * R(alpha, axis) * A^-1`. Posture (`PostureStateEigen`): one amplitude per eigengrasp.
//! Ranges, maximum jumps and start values are GraspIt!'s (`searchStateImpl.cpp`; GraspIt!'s
//! millimetres converted to metres).

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, Unit, UnitQuaternion, Vector3};
use std::f64::consts::PI;

use crate::hand::HandModel;

/// One search variable: its range, current value, the largest jump of one neighbour step,
/// and whether it wraps around (an angle).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SearchVariable {
    pub min: f64,
    pub max: f64,
    pub value: f64,
    pub max_jump: f64,
    pub circular: bool,
}

impl SearchVariable {
    const fn new(min: f64, max: f64, value: f64, max_jump: f64, circular: bool) -> Self {
        SearchVariable {
            min,
            max,
            value,
            max_jump,
            circular,
        }
    }

    /// Width of the range.
    pub fn range(&self) -> f64 {
        self.max - self.min
    }
}

const MM: f64 = 1e-3;

/// Number of position variables: tx, ty, tz (metres), theta, phi, alpha (radians).
pub const POSITION_VARIABLES: usize = 6;

/// GraspIt!'s axis-angle position variables (mm there, metres here): translation within
/// [-250, 250] x [-250, 250] x [-250, 350] mm, jumps of 150 mm, start (0, 0, 350) mm;
/// theta in [0, pi] (jump pi/5), phi in [-pi, pi] (jump pi/2, circular), alpha in [0, pi]
/// (jump pi/2, start pi/2).
pub fn position_variables() -> [SearchVariable; POSITION_VARIABLES] {
    [
        SearchVariable::new(-250.0 * MM, 250.0 * MM, 0.0, 150.0 * MM, false),
        SearchVariable::new(-250.0 * MM, 250.0 * MM, 0.0, 150.0 * MM, false),
        SearchVariable::new(-250.0 * MM, 350.0 * MM, 350.0 * MM, 150.0 * MM, false),
        SearchVariable::new(0.0, PI, 0.0, PI / 5.0, false),
        SearchVariable::new(-PI, PI, 0.0, PI / 2.0, true),
        SearchVariable::new(0.0, PI, PI / 2.0, PI / 2.0, false),
    ]
}

/// GraspIt!'s eigengrasp posture variables: each amplitude over its limits, jump a quarter
/// of the range, starting at the minimum.
pub fn posture_variables(limits: &[(f64, f64)]) -> Vec<SearchVariable> {
    limits
        .iter()
        .map(|&(lo, hi)| SearchVariable::new(lo, hi, lo, (hi - lo) / 4.0, false))
        .collect()
}

/// The hand's approach frame in the palm frame, GraspIt!'s construction from the approach
/// direction (reference location at the palm origin): z = the direction, x = the palm's x
/// (its y when the direction is within ~25 deg of x), y = z x x.
pub fn approach_frame(hand: &HandModel) -> Isometry3<f64> {
    let z = hand.approach();
    let x0 = if z.dot(&Vector3::x()).abs() > 0.9 {
        Vector3::y()
    } else {
        Vector3::x()
    };
    let y = z.cross(&x0).normalize();
    let x = y.cross(&z);
    let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    Isometry3::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_rotation_matrix(&r),
    )
}

/// A search state: position and posture variables, and the energy found for it.
#[derive(Clone, Debug, PartialEq)]
pub struct SearchState {
    pub position: [SearchVariable; POSITION_VARIABLES],
    pub posture: Vec<SearchVariable>,
    pub energy: f64,
    /// The annealing step at which it was found.
    pub step: u64,
}

impl SearchState {
    /// GraspIt!'s start state for a hand with eigengrasps (`None` without them).
    pub fn initial(hand: &HandModel) -> Option<Self> {
        let eg = hand.eigengrasps()?;
        Some(SearchState {
            position: position_variables(),
            posture: posture_variables(&eg.amplitude_limits),
            // SimAnnPlanner::resetParameters: any legal neighbour beats the start.
            energy: 1.0e8,
            step: 0,
        })
    }

    /// The approach frame's pose in the object frame (GraspIt!'s core transform).
    pub fn approach_pose(&self) -> Isometry3<f64> {
        let v = |i: usize| self.position[i].value;
        let (theta, phi, alpha) = (v(3), v(4), v(5));
        let axis = Vector3::new(
            theta.sin() * phi.cos(),
            theta.sin() * phi.sin(),
            theta.cos(),
        );
        let rot = UnitQuaternion::from_axis_angle(&Unit::new_normalize(axis), alpha);
        Isometry3::from_parts(Translation3::new(v(0), v(1), v(2)), rot)
    }

    /// The palm pose in the object frame.
    pub fn palm_pose(&self, approach: &Isometry3<f64>) -> Isometry3<f64> {
        self.approach_pose() * approach.inverse()
    }

    /// The eigengrasp amplitudes.
    pub fn amplitudes(&self) -> Vec<f64> {
        self.posture.iter().map(|v| v.value).collect()
    }

    /// GraspIt!'s state distance (`HandObjectState::distance`): the larger of the approach
    /// frames' distance over the object's max radius and half their relative rotation angle
    /// over pi. The posture is not compared.
    pub fn distance(&self, other: &SearchState, max_radius_m: f64) -> f64 {
        let (a, b) = (self.approach_pose(), other.approach_pose());
        let d = (a.translation.vector - b.translation.vector).norm() / max_radius_m;
        let q = 0.5 * (a.rotation * b.rotation.inverse()).angle().abs() / PI;
        d.max(q)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hand::barrett_bh8_280;

    #[test]
    fn planner_search_state_start_and_pose() {
        let h = barrett_bh8_280();
        assert_eq!(approach_frame(&h), Isometry3::identity());
        let s = SearchState::initial(&h).unwrap();
        // GraspIt!'s start: 350 mm up the object's z, turned 90 deg about z, amplitudes at -4.
        let p = s.palm_pose(&approach_frame(&h));
        assert!((p.translation.vector - Vector3::new(0.0, 0.0, 0.35)).norm() < 1e-15);
        assert!((p.rotation.angle() - PI / 2.0).abs() < 1e-12);
        assert_eq!(s.amplitudes(), vec![-4.0, -4.0]);
        assert_eq!(h.eigengrasp_dofs(&s.amplitudes()).unwrap(), vec![0.0; 4]);
        let mut t = s.clone();
        t.position[0].value = 0.05;
        assert!((s.distance(&t, 0.1) - 0.5).abs() < 1e-12);
        t.position[0].value = 0.0;
        t.position[5].value = PI / 2.0 + 0.4 * PI;
        assert!((s.distance(&t, 0.1) - 0.2).abs() < 1e-12);
    }
}
