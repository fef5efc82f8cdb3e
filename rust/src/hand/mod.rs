//! The hand model and its kinematics (paper Sec. II-A: the kinematic grasping simulation
//! moves a hand described here).
//!
//! A hand is data ([`HandModel`]): a palm [`Link`], serial [`Chain`]s of revolute or
//! prismatic DH [`Joint`]s each followed by a [`Link`], and the [`Dof`]s that drive the joints through a
//! linear coupling `joint = ratio * dof`. Every link carries convex collision shapes
//! ([`LinkShape`]), built once as parry shapes for the simulator's shape casts.
//!
//! - [`model`]: the declarative description and its validation;
//! - [`kinematics`]: DOF -> joint coupling, forward kinematics, collision meshes;
//! - [`material`]: link and object materials, GraspIt!'s friction table;
//! - [`barrett`]: the built-in Barrett BH8-280, the paper's hand.
//!
//! Units: metres and radians (a prismatic joint's value and its DOF: metres). Poses are
//! palm-frame unless a function takes a palm pose.

pub mod barrett;
pub mod kinematics;
pub mod material;
pub mod model;

pub use barrett::barrett_bh8_280;
pub use kinematics::{dh_transform, dh_transform_prismatic, Mesh};
pub use material::{static_friction, Material, STATIC_FRICTION};
pub use model::{
    Chain, Dh, Dof, EigenGrasps, HandModel, Joint, JointKind, Link, LinkInfo, LinkPart, LinkShape,
    VirtualContact,
};

/// Errors of the hand model: a malformed hand description, or DOF / joint values that do
/// not fit the hand (wrong count, not finite, outside the limits). Never a panic.
#[derive(Clone, Debug, PartialEq)]
pub enum HandError {
    /// `what` ("DOF values", "joint values") had `got` entries, the hand needs `expected`.
    WrongLength {
        what: &'static str,
        expected: usize,
        got: usize,
    },
    /// Entry `index` (named `name`) of `what` is NaN or infinite.
    NotFinite {
        what: &'static str,
        index: usize,
        name: String,
        value: f64,
    },
    /// Entry `index` (named `name`) of `what` lies outside `[min, max]` (radians; metres for a
    /// prismatic joint or the DOF driving one).
    OutOfLimits {
        what: &'static str,
        index: usize,
        name: String,
        value: f64,
        min: f64,
        max: f64,
    },
    /// A collision shape cannot be built (non-positive size, non-finite or degenerate points).
    BadShape {
        link: String,
        part: usize,
        reason: String,
    },
    /// The hand description itself is inconsistent (bad DOF index, limits, counts, ...).
    BadModel(String),
}

impl std::fmt::Display for HandError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            HandError::WrongLength {
                what,
                expected,
                got,
            } => {
                write!(f, "{what}: expected {expected} values, got {got}")
            }
            HandError::NotFinite {
                what,
                index,
                name,
                value,
            } => {
                write!(f, "{what}[{index}] ({name}) is not finite: {value}")
            }
            HandError::OutOfLimits {
                what,
                index,
                name,
                value,
                min,
                max,
            } => write!(
                f,
                "{what}[{index}] ({name}) = {value} is outside its limits [{min}, {max}] (radians; metres if prismatic)"
            ),
            HandError::BadShape { link, part, reason } => {
                write!(f, "link '{link}', shape {part}: {reason}")
            }
            HandError::BadModel(m) => write!(f, "invalid hand model: {m}"),
        }
    }
}

impl std::error::Error for HandError {}
