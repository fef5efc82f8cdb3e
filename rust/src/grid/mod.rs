//! The pose-error analysis of Weisz & Allen 2012: the error model's poses (Sec. II-B), each
//! planned grasp evaluated over all of them in parallel and summarised as P(fc) (Sec. III),
//! and the robustness radius the paper proposes as future work (Sec. V).
//!
//! - [`error_model`]: the paper's 21 x 21 x 41 grid, configurable grids, seeded random samples;
//! - [`evaluate`]: one grasp over all poses (fc or exact-epsilon mode), per-pose records and
//!   the per-grasp summary;
//! - [`robustness`]: the smallest normalised pose error at which the grasp fails.

pub mod error_model;
pub mod evaluate;
pub mod robustness;

pub use error_model::{ErrorModel, GridAxis, PoseError, Sampling};
pub use evaluate::{
    evaluate_grasp, evaluate_indices, evaluate_indices_detailed, evaluate_pose,
    evaluate_pose_detailed, planned_simulation, pose_statistics, status_code, summarize, EvalMode,
    EvalOptions, GraspEvaluation, GraspSummary, PoseRecord, PoseStatistics, QUANTILES, STATUSES,
};
pub use robustness::{robustness_radius, visiting_order, Robustness, RobustnessOptions};

#[cfg(test)]
mod tests;
