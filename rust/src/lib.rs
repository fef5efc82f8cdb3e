//! `pfc_rs`: how robust is a preplanned grasp to object pose error?
//!
//! The modules follow Weisz & Allen (ICRA 2012):
//! - [`quality`]: contact wrenches and the epsilon (Ferrari-Canny) quality, exact;
//! - `hand`, `pipeline`, `grid`: the hand model, the grasping pipeline and the pose-error
//!   grid, added on top of the quality engine.
//!
//! Units: metres and radians in the core; the paper's mm and degrees appear only in names
//! that say so (`*_mm`, `*_deg`).

pub mod defaults;
pub mod object;
pub mod pipeline;
pub mod quality;
