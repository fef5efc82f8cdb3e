//! Contact wrenches and grasp quality (paper Sec. I-A): the epsilon of Ferrari and Canny,
//! computed exactly without enumerating the convex hull of the wrenches.
//!
//! - [`wrench`]: GraspIt!-compatible contact wrenches;
//! - [`epsilon`]: epsilon, its certificate and the force-closure test;
//! - [`expanding_polytope`]: the exact search behind them;
//! - [`min_norm`]: the distance to the wrench space when the origin is outside;
//! - [`support`]: wrench sets as support functions (linearised and exact cones);
//! - [`conic`]: Clarabel's second-order-cone programs (exact cones, reference distances).

pub mod conic;
pub mod epsilon;
pub mod expanding_polytope;
pub mod linalg;
pub mod min_norm;
pub mod support;
pub mod synthetic;
pub mod wrench;

pub use epsilon::{
    epsilon, epsilon_batch, force_closure, force_closure_batch, grasp_quality, graspit_epsilon,
    Quality, QualityOptions, QualityStatus,
};
pub use support::{DiscSet, PointSet, SupportSet};
pub use wrench::{
    contact_map, contact_wrenches, contact_wrenches_each, tangents, Contact, TorqueScale, Wrench,
};

/// Errors of the quality engine: always about the caller's input.
#[derive(Clone, Debug, PartialEq)]
pub enum QualityError {
    InvalidInput(String),
}

impl std::fmt::Display for QualityError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            QualityError::InvalidInput(m) => write!(f, "{m}"),
        }
    }
}

impl std::error::Error for QualityError {}
