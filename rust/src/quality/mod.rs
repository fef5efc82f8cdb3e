//! Contact wrenches and grasp quality (paper Sec. I-A): the epsilon of Ferrari and Canny,
//! computed exactly without enumerating the convex hull of the wrenches.

pub mod conic;
pub mod linalg;
pub mod wrench;

pub use wrench::{contact_map, contact_wrenches, tangents, Contact, TorqueScale, Wrench};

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
