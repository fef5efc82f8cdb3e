//! The planned grasp (the Columbia Grasp Database's pre-grasp / final-grasp pair, Sec. II-A)
//! and the paper's error model (Sec. II-B): an object on a support surface moved by
//! `(dx, dy)` in the plane and turned by `dtheta` about the up axis through the centroid of
//! the planned contacts.
//!
//! Frames: everything is in the object frame (metres, radians). The simulator keeps the
//! object fixed and moves the hand by the inverse of the perturbation, so its results are in
//! the (perturbed) object's own frame, as the wrench code wants them.

use nalgebra::{Isometry3, Point3, Quaternion, Translation3, Unit, UnitQuaternion, Vector3};

/// A non-unit quaternion within this of norm 1 is renormalised; farther is an error.
pub const QUATERNION_NORM_TOLERANCE: f64 = 1e-6;

/// Errors in a grasp or perturbation description (always about the caller's input).
#[derive(Clone, Debug, PartialEq)]
pub enum GraspError {
    /// A position, quaternion, DOF, contact or perturbation value is NaN or infinite.
    NotFinite(String),
    /// The quaternion's norm is farther than [`QUATERNION_NORM_TOLERANCE`] from 1.
    NotUnitQuaternion { norm: f64 },
    /// A direction (up axis) is zero or not finite.
    BadAxis(String),
    /// A position or length is beyond [`MAX_COORDINATE_M`].
    TooFar(String),
}

/// Largest position or length (metres) a grasp, perturbation or contact threshold may have:
/// squared distances stay finite far beyond it (parry's point queries overflowed and panicked
/// on a palm pose at 1e300 m, found by fuzzing). The quality engine's wrench limit is the same.
pub const MAX_COORDINATE_M: f64 = 1e100;

impl std::fmt::Display for GraspError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            GraspError::NotFinite(m) => write!(f, "{m} is not finite"),
            GraspError::NotUnitQuaternion { norm } => write!(
                f,
                "quaternion (w, x, y, z) has norm {norm}, not 1 (renormalised only within {QUATERNION_NORM_TOLERANCE})"
            ),
            GraspError::BadAxis(m) => write!(f, "{m}"),
            GraspError::TooFar(m) => write!(f, "{m} is beyond {MAX_COORDINATE_M} m"),
        }
    }
}

impl std::error::Error for GraspError {}

fn finite(what: &str, v: &[f64]) -> Result<(), GraspError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(GraspError::NotFinite(format!("{what} {v:?}")))
    }
}

/// Finite and within [`MAX_COORDINATE_M`].
fn near(what: &str, v: &[f64]) -> Result<(), GraspError> {
    finite(what, v)?;
    if v.iter().all(|x| x.abs() <= MAX_COORDINATE_M) {
        Ok(())
    } else {
        Err(GraspError::TooFar(format!("{what} {v:?}")))
    }
}

/// A pose from a position (metres) and a unit quaternion `[w, x, y, z]` (the CGDB order).
/// A quaternion within [`QUATERNION_NORM_TOLERANCE`] of unit norm is renormalised; otherwise,
/// or on NaN / infinite values, an error.
pub fn pose_from_position_quaternion(
    position_m: [f64; 3],
    wxyz: [f64; 4],
) -> Result<Isometry3<f64>, GraspError> {
    finite("position", &position_m)?;
    finite("quaternion", &wxyz)?;
    let q = Quaternion::new(wxyz[0], wxyz[1], wxyz[2], wxyz[3]);
    let norm = q.norm();
    if (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
        return Err(GraspError::NotUnitQuaternion { norm });
    }
    Ok(Isometry3::from_parts(
        Translation3::new(position_m[0], position_m[1], position_m[2]),
        UnitQuaternion::from_quaternion(q),
    ))
}

/// Checks that a pose is finite with a unit rotation (e.g. one built from a 4x4 matrix).
pub fn check_pose(what: &str, pose: &Isometry3<f64>) -> Result<(), GraspError> {
    finite(what, pose.translation.vector.as_slice())?;
    finite(what, pose.rotation.coords.as_slice())?;
    let norm = pose.rotation.coords.norm();
    if (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
        return Err(GraspError::NotUnitQuaternion { norm });
    }
    Ok(())
}

/// A planned contact: a point on the object (object frame, metres) and, when known, the global
/// hand link that makes it (0 = palm; see [`crate::hand::HandModel::link_infos`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlannedContact {
    pub point: Point3<f64>,
    pub link: Option<usize>,
}

/// A planned grasp: the pre-grasp palm pose in the object frame (metres), the pre-grasp DOF
/// values (radians), and optionally the planned final DOFs and contacts. The contacts give
/// the error model's rotation centre ([`ErrorFrame::for_grasp`]) and decide phase 2b
/// ([`crate::pipeline::simulate::Phase2b`]); the final DOFs only help infer unknown contact links.
#[derive(Clone, Debug, PartialEq)]
pub struct Grasp {
    pub pregrasp_pose: Isometry3<f64>,
    pub pregrasp_dofs: Vec<f64>,
    pub final_dofs: Option<Vec<f64>>,
    pub planned_contacts: Vec<PlannedContact>,
}

impl Grasp {
    /// A grasp from a position (metres) and quaternion `[w, x, y, z]` (validated as in
    /// [`pose_from_position_quaternion`]) and pre-grasp DOFs; no final DOFs or contacts.
    /// DOF counts and limits are checked by the simulator against its hand.
    pub fn from_position_quaternion(
        position_m: [f64; 3],
        wxyz: [f64; 4],
        pregrasp_dofs: Vec<f64>,
    ) -> Result<Self, GraspError> {
        let pose = pose_from_position_quaternion(position_m, wxyz)?;
        Ok(Grasp {
            pregrasp_pose: pose,
            pregrasp_dofs,
            final_dofs: None,
            planned_contacts: Vec::new(),
        })
    }

    /// Checks every value is finite and the rotation is unit (counts and limits are the
    /// hand's business: see [`crate::hand::HandModel::check_dofs`]).
    pub fn validate(&self) -> Result<(), GraspError> {
        check_pose("pre-grasp pose", &self.pregrasp_pose)?;
        near(
            "pre-grasp position",
            self.pregrasp_pose.translation.vector.as_slice(),
        )?;
        finite("pre-grasp DOFs", &self.pregrasp_dofs)?;
        if let Some(d) = &self.final_dofs {
            finite("final DOFs", d)?;
        }
        for (i, c) in self.planned_contacts.iter().enumerate() {
            near(&format!("planned contact {i}"), c.point.coords.as_slice())?;
        }
        Ok(())
    }

    /// Centroid of the planned contact points (object frame), `None` without contacts.
    pub fn contact_centroid(&self) -> Option<Point3<f64>> {
        let n = self.planned_contacts.len();
        (n > 0).then(|| {
            Point3::from(
                self.planned_contacts
                    .iter()
                    .fold(Vector3::zeros(), |a, c| a + c.point.coords)
                    / n as f64,
            )
        })
    }
}

/// The error model's frame (Sec. II-B, Fig. 3), object frame: `up` is the support surface's
/// normal (unit), `x_axis` and `up x x_axis` span the support plane, `center` is the point the
/// rotation turns about (the paper: the centroid of the planned contacts).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ErrorFrame {
    pub up: Unit<Vector3<f64>>,
    pub x_axis: Unit<Vector3<f64>>,
    pub center: Point3<f64>,
}

impl ErrorFrame {
    /// A frame from an up axis (any non-zero length) and a rotation centre (metres). The plane's
    /// x axis is the object's X projected onto the plane (its Y when X is within 1e-6 of up),
    /// so dx, dy are along the object's own axes whenever up is the object's Z.
    pub fn new(up: Vector3<f64>, center: Point3<f64>) -> Result<Self, GraspError> {
        finite("up axis", up.as_slice())?;
        finite("rotation centre", center.coords.as_slice())?;
        let up = Unit::try_new(up, 1e-12)
            .ok_or_else(|| GraspError::BadAxis("up axis must be non-zero".into()))?;
        let proj = |v: Vector3<f64>| v - up.into_inner() * v.dot(&up);
        let x = proj(Vector3::x());
        let x = if x.norm() > 1e-6 {
            x
        } else {
            proj(Vector3::y())
        };
        Ok(ErrorFrame {
            up,
            x_axis: Unit::new_normalize(x),
            center,
        })
    }

    /// The paper's frame for a grasp: rotation centre = centroid of the planned contacts, or,
    /// without planned contacts, `fallback_center` (e.g. the object's centre of gravity).
    pub fn for_grasp(
        grasp: &Grasp,
        up: Vector3<f64>,
        fallback_center: Point3<f64>,
    ) -> Result<Self, GraspError> {
        ErrorFrame::new(up, grasp.contact_centroid().unwrap_or(fallback_center))
    }

    /// The plane's second axis, `up x x_axis`.
    pub fn y_axis(&self) -> Vector3<f64> {
        self.up.cross(&self.x_axis)
    }
}

/// One sample of the error model: the object is moved by `dx_m` along the frame's x axis and
/// `dy_m` along its y axis and turned by `dtheta_rad` about `up` through `center` (rotation
/// first, about the planned centre, then the translation).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Perturbation {
    pub frame: ErrorFrame,
    pub dx_m: f64,
    pub dy_m: f64,
    pub dtheta_rad: f64,
}

impl Perturbation {
    /// The unperturbed case: up = +z through the origin, no motion.
    pub fn none() -> Self {
        Perturbation {
            frame: ErrorFrame::new(Vector3::z(), Point3::origin()).expect("z is a valid axis"),
            dx_m: 0.0,
            dy_m: 0.0,
            dtheta_rad: 0.0,
        }
    }

    /// A perturbation in `frame`.
    pub fn new(frame: ErrorFrame, dx_m: f64, dy_m: f64, dtheta_rad: f64) -> Self {
        Perturbation {
            frame,
            dx_m,
            dy_m,
            dtheta_rad,
        }
    }

    /// Checks every value is finite.
    pub fn validate(&self) -> Result<(), GraspError> {
        finite(
            "perturbation (dx_m, dy_m, dtheta_rad)",
            &[self.dx_m, self.dy_m, self.dtheta_rad],
        )?;
        near("perturbation (dx_m, dy_m)", &[self.dx_m, self.dy_m])?;
        finite("error frame up", self.frame.up.as_slice())?;
        near("error frame centre", self.frame.center.coords.as_slice())
    }

    /// Where the perturbed object sits, as a transform of the planned object frame.
    pub fn object_motion(&self) -> Isometry3<f64> {
        let f = &self.frame;
        let rot = Isometry3::rotation_wrt_point(
            UnitQuaternion::from_axis_angle(&f.up, self.dtheta_rad),
            f.center,
        );
        let t = f.x_axis.into_inner() * self.dx_m + f.y_axis() * self.dy_m;
        Translation3::from(t) * rot
    }

    /// A pose planned in the object frame, expressed in the perturbed object's frame (the
    /// hand moved by the inverse of the object's motion).
    pub fn hand_in_object(&self, planned: &Isometry3<f64>) -> Isometry3<f64> {
        self.object_motion().inverse() * planned
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_quaternion_validation() {
        let p = pose_from_position_quaternion([0.1, 0.0, 0.0], [1.0, 0.0, 0.0, 1e-7]).unwrap();
        assert!((p.rotation.coords.norm() - 1.0).abs() < 1e-15);
        assert!(matches!(
            pose_from_position_quaternion([0.0; 3], [1.0, 0.1, 0.0, 0.0]),
            Err(GraspError::NotUnitQuaternion { .. })
        ));
        assert!(matches!(
            pose_from_position_quaternion([f64::NAN, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]),
            Err(GraspError::NotFinite(_))
        ));
        assert!(pose_from_position_quaternion([0.0; 3], [f64::NAN, 0.0, 0.0, 0.0]).is_err());
        assert!(ErrorFrame::new(Vector3::zeros(), Point3::origin()).is_err());
    }

    #[test]
    fn perturbation_moves_object_about_contact_centroid() {
        let frame = ErrorFrame::new(Vector3::z() * 2.0, Point3::new(0.1, 0.0, 0.0)).unwrap();
        assert_eq!(frame.x_axis.into_inner(), Vector3::x());
        let p = Perturbation::new(frame, 0.01, -0.002, std::f64::consts::FRAC_PI_2);
        let m = p.object_motion();
        // The centre only translates; a point 1 cm in +x of it turns to +y.
        assert!((m * frame.center - Point3::new(0.11, -0.002, 0.0)).norm() < 1e-12);
        assert!((m * Point3::new(0.11, 0.0, 0.0) - Point3::new(0.11, 0.008, 0.0)).norm() < 1e-12);
        // The hand seen from the moved object: the inverse motion.
        let h = Isometry3::translation(0.0, 0.0, 0.3);
        assert!(((m * p.hand_in_object(&h)).to_homogeneous() - h.to_homogeneous()).norm() < 1e-12);
        let f2 = ErrorFrame::new(Vector3::x(), Point3::origin()).unwrap();
        assert_eq!(f2.x_axis.into_inner(), Vector3::y());
    }
}
