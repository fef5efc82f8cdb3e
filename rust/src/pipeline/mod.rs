//! The grasping pipeline of Weisz & Allen 2012, Sec. II-A (approach, pre-shape, close), the
//! error model of Sec. II-B, and the geometric primitives its phases are built on.
//!
//! - [`grasp`]: the planned grasp and the error model (perturbation about the planned contacts);
//! - [`approach`]: phases 1a (initial pose and posture, Fig. 2), 1b (approach to the
//!   pre-grasp) and 2b (approach on until contact, non-fingertip grasps);
//! - [`preshape`]: phase 2a (fingers interpolated to the pre-grasp posture);
//! - [`close`]: phase 3 (closing with breakaway);
//! - [`simulate`]: one full simulation, its options, statuses and result;
//! - [`collision`]: continuous collision of one link with the object;
//! - [`support`]: the support plane (table) as a half-space, for legality tests;
//! - `scene`: the obstacles, the hand state and the hand/finger motion casts the phases share.

pub mod approach;
pub mod close;
pub mod collision;
pub mod grasp;
pub mod preshape;
pub(crate) mod scene;
pub mod simulate;
pub mod support;

pub use close::FingerStop;
pub use grasp::{ErrorFrame, Grasp, GraspError, Perturbation, PlannedContact};
pub use scene::{SUPPORT_PLANE_HALF_EXTENT_M, SUPPORT_PLANE_THICKNESS_M};
pub use simulate::{
    link_friction, simulate, FingerResult, Friction, Phase2b, PhaseTimes, SimContact, SimOptions,
    SimResult, SimStatus, MIN_CONTACT_THRESHOLD_M,
};
pub use support::SupportPlane;

#[cfg(test)]
mod tests;
