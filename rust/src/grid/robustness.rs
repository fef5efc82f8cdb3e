//! The robustness radius, the "pose error space analog to epsilon" the paper proposes as
//! future work (Sec. V): the magnitude of the smallest pose error at which the grasp is not
//! force closure.
//!
//! Norm: `||(dx / 10 mm, dy / 10 mm, dtheta / 20 deg)||_2` (scales = the error model's
//! half-ranges). Dividing each axis by its half-range makes the paper's box the cube
//! [-1, 1]^3, and the paper chose those ranges so that each axis at its half-range moves the
//! planned contacts by about the same amount (>= 10 mm; 20 deg on a 5 cm circle is 17 mm), so
//! one unit is "one full error" on any axis and the axes are commensurable. Euclidean
//! because simultaneous errors compound: (10 mm, 10 mm, 0) is a larger error than
//! (10 mm, 0, 0), which the max-norm would rank equal. The faces of the box are at norm 1 and
//! its corners at sqrt(3): a radius <= 1 means a whole ball of poses was sampled in every
//! direction; above 1 the ball is only partly inside the model (`within_box = false`).
//!
//! Algorithm: the model's poses sorted by (norm, pose index), visited in batches evaluated in
//! parallel; within a batch the first failure *in order* is taken (not the first to finish),
//! so the answer is the minimum over failing poses of (norm, index), as a full scan would
//! give, for any thread count and batch size.

use super::error_model::{ErrorModel, PoseError};
use super::evaluate::{evaluate_pose, planned_simulation, EvalMode, EvalOptions, PoseRecord};
use crate::defaults::{GRID_THETA_HALF_RANGE_DEG, GRID_XY_HALF_RANGE_MM, ROBUSTNESS_BATCH};
use crate::hand::HandModel;
use crate::object::GraspObject;
use crate::pipeline::Grasp;
use rayon::prelude::*;

/// Scales of the normalised pose-error norm (defaults: the paper's half-ranges).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobustnessOptions {
    pub xy_scale_mm: f64,
    pub theta_scale_deg: f64,
    /// Poses per parallel batch (any value gives the same answer; larger = less idle time,
    /// more wasted simulations past the first failure).
    pub batch: usize,
}

impl Default for RobustnessOptions {
    fn default() -> Self {
        RobustnessOptions {
            xy_scale_mm: GRID_XY_HALF_RANGE_MM,
            theta_scale_deg: GRID_THETA_HALF_RANGE_DEG,
            batch: ROBUSTNESS_BATCH,
        }
    }
}

impl RobustnessOptions {
    /// The normalised magnitude of a pose error.
    pub fn norm(&self, p: &PoseError) -> f64 {
        let (a, b, c) = (
            p.dx_mm / self.xy_scale_mm,
            p.dy_mm / self.xy_scale_mm,
            p.dtheta_deg / self.theta_scale_deg,
        );
        (a * a + b * b + c * c).sqrt()
    }
}

/// The robustness radius of a grasp under a model.
#[derive(Clone, Debug, PartialEq)]
pub struct Robustness {
    /// Norm of the smallest failing pose; +inf when no pose of the model fails.
    pub radius: f64,
    /// The failing pose (index in the model and its record); None when none fails.
    pub failing_index: Option<usize>,
    pub failing: Option<PoseRecord>,
    /// Largest norm among the poses evaluated (all of them when none fails): with no
    /// failure, the radius is only known to exceed this.
    pub max_norm_evaluated: f64,
    /// Simulations run (a multiple of the batch size, or all poses).
    pub n_evaluated: usize,
    /// The failure lies within the model's box in every direction (radius <= the distance
    /// from the origin to the box's nearest face in normalised units).
    pub within_box: bool,
}

/// The visiting order: pose indices sorted by (norm, index).
pub fn visiting_order(model: &ErrorModel, ropts: &RobustnessOptions) -> Vec<(f64, usize)> {
    let mut order: Vec<(f64, usize)> = (0..model.len())
        .map(|k| (ropts.norm(&model.pose(k)), k))
        .collect();
    order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    order
}

/// The robustness radius of `grasp` (force closure decided by the certified fc test,
/// whatever `opts.mode`). See the module doc.
pub fn robustness_radius(
    hand: &HandModel,
    obj: &GraspObject,
    grasp: &Grasp,
    model: &ErrorModel,
    opts: &EvalOptions,
    ropts: &RobustnessOptions,
) -> Result<Robustness, String> {
    model.validate()?;
    if !(ropts.xy_scale_mm > 0.0 && ropts.theta_scale_deg > 0.0) {
        return Err(format!("robustness scales must be > 0, got {ropts:?}"));
    }
    let (_, frame) = planned_simulation(hand, obj, grasp, opts)?;
    let order = visiting_order(model, ropts);
    let inner = {
        let m = model;
        let f = |lo: f64, hi: f64, s: f64| (-lo).min(hi) / s;
        f(m.x_mm.min, m.x_mm.max, ropts.xy_scale_mm)
            .min(f(m.y_mm.min, m.y_mm.max, ropts.xy_scale_mm))
            .min(f(m.theta_deg.min, m.theta_deg.max, ropts.theta_scale_deg))
    };
    let mut n_evaluated = 0;
    let mut max_norm: f64 = 0.0;
    for chunk in order.chunks(ropts.batch.max(1)) {
        let recs: Vec<PoseRecord> = chunk
            .par_iter()
            .map(|&(_, k)| {
                evaluate_pose(
                    hand,
                    obj,
                    grasp,
                    frame,
                    model.pose(k),
                    EvalMode::Fc,
                    &opts.sim,
                )
            })
            .collect();
        n_evaluated += chunk.len();
        if let Some(i) = recs.iter().position(|r| !r.fc) {
            let (norm, k) = chunk[i];
            max_norm = max_norm.max(chunk.last().map_or(0.0, |c| c.0));
            return Ok(Robustness {
                radius: norm,
                failing_index: Some(k),
                failing: Some(recs[i]),
                max_norm_evaluated: max_norm,
                n_evaluated,
                within_box: norm <= inner,
            });
        }
        max_norm = max_norm.max(chunk.last().map_or(0.0, |c| c.0));
    }
    Ok(Robustness {
        radius: f64::INFINITY,
        failing_index: None,
        failing: None,
        max_norm_evaluated: max_norm,
        n_evaluated,
        within_box: false,
    })
}
