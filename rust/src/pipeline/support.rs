//! The support plane (the table the object rests on) as a half-space, for legality tests:
//! a hand configuration is illegal when any link part reaches below the plane.
//!
//! The plane is `{x : up . x = offset_m}` in the object frame, through the object's lowest
//! vertex along `up` (the object resting on it in the stable pose `up` names). The pipeline's
//! motions stop on the table's closed box ([`super::SUPPORT_PLANE_THICKNESS_M`] thick,
//! `scene.rs`), whose top face is this plane; legality uses the whole half-space below it,
//! so a hand wholly under a thin table is illegal too (no arm could put it there; MuJoCo's
//! table in the lift test is the same half-space).

use nalgebra::{Isometry3, Unit, Vector3};
use parry3d_f64::shape::Shape;

use crate::hand::HandModel;
use crate::object::GraspObject;

/// A support plane in the object frame: unit normal `up` and `offset_m` (metres), the plane
/// being `up . x = offset_m`; the table is the half-space `up . x < offset_m`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SupportPlane {
    pub up: Unit<Vector3<f64>>,
    pub offset_m: f64,
}

impl SupportPlane {
    /// The plane under `object` resting with normal `up` (any non-zero length): through its
    /// lowest vertex along `up`. `None` for a zero or non-finite `up`.
    pub fn under(object: &GraspObject, up: &Vector3<f64>) -> Option<Self> {
        if !up.iter().all(|v| v.is_finite()) {
            return None;
        }
        let up = Unit::try_new(*up, 1e-12)?;
        let offset_m = object
            .vertices()
            .iter()
            .map(|v| v.coords.dot(&up))
            .fold(f64::INFINITY, f64::min);
        offset_m
            .is_finite()
            .then_some(SupportPlane { up, offset_m })
    }

    /// Height (metres) of the lowest point of a convex shape at `pose` (object frame) above
    /// the plane; negative when it reaches into the table. Exact for shapes with a support
    /// map (every hand part); a lower bound (the world AABB's lowest corner) otherwise.
    pub fn clearance(&self, shape: &dyn Shape, pose: &Isometry3<f64>) -> f64 {
        let low = match shape.as_support_map() {
            Some(sm) => (pose
                * sm.local_support_point(&pose.inverse_transform_vector(&-self.up.into_inner())))
            .coords
            .dot(&self.up),
            None => {
                let a = shape.compute_aabb(pose);
                let (lo, hi) = (a.mins.coords, a.maxs.coords);
                let u = self.up.into_inner();
                (0..3)
                    .map(|i| {
                        if u[i] >= 0.0 {
                            lo[i] * u[i]
                        } else {
                            hi[i] * u[i]
                        }
                    })
                    .sum()
            }
        };
        low - self.offset_m
    }

    /// The hand's clearance (metres): the smallest [`Self::clearance`] over every link part,
    /// with the palm at `palm` (object frame) and palm-frame link poses `poses`.
    pub fn hand_clearance(
        &self,
        hand: &HandModel,
        palm: &Isometry3<f64>,
        poses: &[Isometry3<f64>],
    ) -> f64 {
        let mut low = f64::INFINITY;
        for (l, lp) in poses.iter().enumerate() {
            let lp = palm * lp;
            for part in hand.link(l).expect("link").parts() {
                low =
                    low.min(self.clearance(part.collider().as_ref(), &(lp * part.collider_pose())));
            }
        }
        low
    }

    /// Does any link part reach below the plane (clearance < 0)?
    pub fn hand_penetrates(
        &self,
        hand: &HandModel,
        palm: &Isometry3<f64>,
        poses: &[Isometry3<f64>],
    ) -> bool {
        !(self.hand_clearance(hand, palm, poses) >= 0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hand::barrett_bh8_280;
    use crate::object::test_meshes as shapes;
    use nalgebra::{Translation3, UnitQuaternion};

    #[test]
    fn support_plane_clearance_of_the_hand() {
        // A 4 cm cube on z = -0.02: the plane through its lowest vertex.
        let (v, t) = shapes::cuboid([0.0, 0.0, 0.0], [0.02, 0.02, 0.02]);
        let obj = GraspObject::new(v, t).unwrap();
        let p = SupportPlane::under(&obj, &Vector3::new(0.0, 0.0, 3.0)).unwrap();
        assert!((p.offset_m + 0.02).abs() < 1e-15 && p.up.z == 1.0);
        assert!(SupportPlane::under(&obj, &Vector3::zeros()).is_none());
        let h = barrett_bh8_280();
        let poses = h.link_poses(&[0.0; 4]).unwrap();
        // Palm facing down (-z) high above: clear by about the height less the hand's reach
        // below the palm origin; moved down by the clearance (plus 1 mm), it penetrates.
        let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        let high = Isometry3::from_parts(Translation3::new(0.0, 0.0, 0.5), down);
        let c = p.hand_clearance(&h, &high, &poses);
        assert!(c > 0.2 && c < 0.52, "{c}");
        assert!(!p.hand_penetrates(&h, &high, &poses));
        let low = Isometry3::from_parts(Translation3::new(0.0, 0.0, 0.5 - c - 1e-3), down);
        assert!((p.hand_clearance(&h, &low, &poses) + 1e-3).abs() < 1e-12);
        assert!(p.hand_penetrates(&h, &low, &poses));
    }
}
