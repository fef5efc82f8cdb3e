//! Evaluating one planned grasp over every pose of an error model (Sec. III): one kinematic
//! simulation per pose, rayon-parallel over poses, and the per-grasp summary (P(fc),
//! planned epsilon, epsilon statistics, share of poses per status).
//!
//! Determinism: each pose is simulated independently from read-only inputs and the results
//! are collected in pose order, and the summary is a sequential fold in that order, so the
//! output is bit-identical for any thread count.

use nalgebra::{Point3, Vector3};
use rayon::prelude::*;

use super::error_model::{ErrorModel, PoseError};
use crate::defaults::FC_DELTA;
use crate::hand::HandModel;
use crate::object::GraspObject;
use crate::pipeline::{
    link_friction, simulate, ErrorFrame, Grasp, Perturbation, SimOptions, SimResult, SimStatus,
};
use crate::quality::{contact_wrenches_each, force_closure, Contact};

/// What is computed per pose.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EvalMode {
    /// The certified test epsilon > delta only (stops as soon as either side is certain):
    /// `epsilon` is NaN (not computed) in the records.
    Fc,
    /// The exact epsilon per pose (for distribution statistics); fc = epsilon > delta, as
    /// in [`simulate`].
    Epsilon,
}

impl EvalMode {
    pub fn as_str(&self) -> &'static str {
        match self {
            EvalMode::Fc => "fc",
            EvalMode::Epsilon => "epsilon",
        }
    }
}

/// Every [`SimStatus`], in the order of the `status` codes of [`PoseRecord`] and of
/// [`GraspSummary::status_counts`].
pub const STATUSES: [SimStatus; 6] = [
    SimStatus::Ok,
    SimStatus::NoContact,
    SimStatus::InitialPoseInCollision,
    SimStatus::InvalidInput,
    SimStatus::CollisionFailed,
    SimStatus::QualityFailed,
];

/// The code of a status (its index in [`STATUSES`]).
pub fn status_code(s: SimStatus) -> u8 {
    STATUSES
        .iter()
        .position(|&t| t == s)
        .expect("every status is listed") as u8
}

/// Options of a grasp evaluation (defaults: the paper's setup).
#[derive(Clone, Copy, Debug)]
pub struct EvalOptions {
    pub mode: EvalMode,
    /// Options of every simulation; `fc_delta` is the P(fc) margin delta (0.001).
    pub sim: SimOptions,
    /// The support surface's normal in the object frame (the error model's up axis).
    pub up: Vector3<f64>,
    /// Rotation centre override (object frame, metres); `None` = the paper's: centroid of
    /// the planned contacts, else of the unperturbed simulation's contacts, else the
    /// object's centre of gravity.
    pub center: Option<Point3<f64>>,
}

impl Default for EvalOptions {
    fn default() -> Self {
        EvalOptions {
            mode: EvalMode::Fc,
            sim: SimOptions {
                fc_delta: FC_DELTA,
                ..Default::default()
            },
            up: Vector3::z(),
            center: None,
        }
    }
}

/// The outcome of one pose (paper units for the pose).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseRecord {
    pub pose: PoseError,
    /// Signed epsilon ([`crate::quality`] convention; -inf without contacts); NaN when not
    /// computed ([`EvalMode::Fc`]).
    pub epsilon: f64,
    /// Force closure with margin: epsilon > delta.
    pub fc: bool,
    pub n_contacts: u32,
    pub status: SimStatus,
}

/// Per-grasp summary of an evaluation.
#[derive(Clone, Debug, PartialEq)]
pub struct GraspSummary {
    pub n_poses: usize,
    pub n_fc: usize,
    /// P(fc) = n_fc / n_poses (every failed simulation counts as not force closure).
    pub p_fc: f64,
    /// The unperturbed simulation (always the full epsilon).
    pub planned_epsilon: f64,
    pub planned_fc: bool,
    pub planned_status: SimStatus,
    pub planned_n_contacts: u32,
    /// Number of poses with a finite epsilon (epsilon mode; 0 in fc mode): the mean and
    /// quantiles are over these (poses without contacts have epsilon = -inf and are left
    /// out; their share is in `status_counts`). NaN when there are none.
    pub n_epsilon: usize,
    pub mean_epsilon: f64,
    /// Quantiles 5, 25, 50, 75, 95 % (linear interpolation between order statistics, as
    /// numpy's default).
    pub epsilon_quantiles: [f64; 5],
    /// Poses per status, in the order of [`STATUSES`].
    pub status_counts: [usize; 6],
}

/// The quantile levels of [`GraspSummary::epsilon_quantiles`].
pub const QUANTILES: [f64; 5] = [0.05, 0.25, 0.5, 0.75, 0.95];

/// A whole evaluation: the frame used, the per-pose records (pose order) and the summary.
#[derive(Clone, Debug)]
pub struct GraspEvaluation {
    pub frame: ErrorFrame,
    pub records: Vec<PoseRecord>,
    pub summary: GraspSummary,
}

/// The unperturbed simulation (full epsilon) and the error frame of the paper for `grasp`
/// (see [`EvalOptions::center`]). The frame does not affect the unperturbed simulation: a
/// zero perturbation is the exact identity whatever its frame.
pub fn planned_simulation(
    hand: &HandModel,
    obj: &GraspObject,
    grasp: &Grasp,
    opts: &EvalOptions,
) -> Result<(SimResult, ErrorFrame), String> {
    let sim = SimOptions {
        compute_quality: true,
        ..opts.sim
    };
    let probe = ErrorFrame::new(opts.up, obj.center_of_gravity()).map_err(|e| e.to_string())?;
    let planned = simulate(
        hand,
        obj,
        grasp,
        &Perturbation::new(probe, 0.0, 0.0, 0.0),
        &sim,
    );
    let center = opts
        .center
        .or_else(|| grasp.contact_centroid())
        .or_else(|| {
            let n = planned.contacts.len();
            (n > 0).then(|| {
                Point3::from(
                    planned
                        .contacts
                        .iter()
                        .fold(Vector3::zeros(), |a, c| a + c.point.coords)
                        / n as f64,
                )
            })
        });
    let frame = ErrorFrame::new(opts.up, center.unwrap_or_else(|| obj.center_of_gravity()))
        .map_err(|e| e.to_string())?;
    Ok((planned, frame))
}

/// One pose: a full [`simulate`] in epsilon mode; in fc mode the simulation without quality,
/// then the certified force-closure test on its contact wrenches (same friction, cone edges
/// and torque scale as `simulate`).
pub fn evaluate_pose(
    hand: &HandModel,
    obj: &GraspObject,
    grasp: &Grasp,
    frame: ErrorFrame,
    pose: PoseError,
    mode: EvalMode,
    sim: &SimOptions,
) -> PoseRecord {
    evaluate_pose_detailed(hand, obj, grasp, frame, pose, mode, sim).0
}

/// [`evaluate_pose`] with the simulation behind the record (contacts, links, phase-2b
/// travel, breakaway): the per-pose detail of a grid, on demand.
pub fn evaluate_pose_detailed(
    hand: &HandModel,
    obj: &GraspObject,
    grasp: &Grasp,
    frame: ErrorFrame,
    pose: PoseError,
    mode: EvalMode,
    sim: &SimOptions,
) -> (PoseRecord, SimResult) {
    let p = pose.perturbation(frame);
    match mode {
        EvalMode::Epsilon => {
            let r = simulate(
                hand,
                obj,
                grasp,
                &p,
                &SimOptions {
                    compute_quality: true,
                    ..*sim
                },
            );
            (
                PoseRecord {
                    pose,
                    epsilon: r.epsilon,
                    fc: r.force_closure,
                    n_contacts: r.contacts.len() as u32,
                    status: r.status,
                },
                r,
            )
        }
        EvalMode::Fc => {
            let r = simulate(
                hand,
                obj,
                grasp,
                &p,
                &SimOptions {
                    compute_quality: false,
                    ..*sim
                },
            );
            let mut rec = PoseRecord {
                pose,
                epsilon: f64::NAN,
                fc: false,
                n_contacts: r.contacts.len() as u32,
                status: r.status,
            };
            if r.status == SimStatus::Ok {
                let cs: Vec<Contact> = r
                    .contacts
                    .iter()
                    .map(|c| Contact {
                        point: c.point.coords.into(),
                        normal: c.normal.into_inner().into(),
                    })
                    .collect();
                // simulate accepted these options, so the friction is defined
                let fc = link_friction(hand, sim)
                    .map_err(|_| ())
                    .and_then(|link_mu| {
                        let mus: Vec<f64> = r.contacts.iter().map(|c| link_mu[c.link]).collect();
                        contact_wrenches_each(&cs, &mus, sim.cone_edges, &obj.torque_scale())
                            .and_then(|w| force_closure(&w, sim.fc_delta))
                            .map_err(|_| ())
                    });
                match fc {
                    Ok(fc) => rec.fc = fc,
                    Err(()) => rec.status = SimStatus::QualityFailed,
                }
            } else if r.status == SimStatus::NoContact {
                rec.epsilon = f64::NEG_INFINITY; // known without computing
            }
            (rec, r)
        }
    }
}

/// The poses `indices` of `model`, in parallel (rayon's current pool), in index order.
pub fn evaluate_indices(
    hand: &HandModel,
    obj: &GraspObject,
    grasp: &Grasp,
    frame: ErrorFrame,
    model: &ErrorModel,
    indices: std::ops::Range<usize>,
    opts: &EvalOptions,
) -> Vec<PoseRecord> {
    indices
        .into_par_iter()
        .map(|k| evaluate_pose(hand, obj, grasp, frame, model.pose(k), opts.mode, &opts.sim))
        .collect()
}

/// [`evaluate_indices`] keeping each pose's simulation (more memory: for detail on demand).
pub fn evaluate_indices_detailed(
    hand: &HandModel,
    obj: &GraspObject,
    grasp: &Grasp,
    frame: ErrorFrame,
    model: &ErrorModel,
    indices: std::ops::Range<usize>,
    opts: &EvalOptions,
) -> Vec<(PoseRecord, SimResult)> {
    indices
        .into_par_iter()
        .map(|k| {
            evaluate_pose_detailed(hand, obj, grasp, frame, model.pose(k), opts.mode, &opts.sim)
        })
        .collect()
}

/// Linear-interpolation quantile of sorted values (numpy's default).
fn quantile_sorted(v: &[f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let h = q * (v.len() - 1) as f64;
    let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
    v[lo] + (h - lo as f64) * (v[hi] - v[lo])
}

/// Statistics of per-pose records (in pose order): the part of a [`GraspSummary`] that
/// depends on the poses only, so the records of pose chunks evaluated apart (a cluster run)
/// and merged in pose order give exactly the statistics of the whole evaluation.
#[derive(Clone, Debug, PartialEq)]
pub struct PoseStatistics {
    pub n_poses: usize,
    pub n_fc: usize,
    pub p_fc: f64,
    pub n_epsilon: usize,
    pub mean_epsilon: f64,
    pub epsilon_quantiles: [f64; 5],
    pub status_counts: [usize; 6],
}

/// The [`PoseStatistics`] of `records` (a sequential fold in record order).
pub fn pose_statistics(records: &[PoseRecord]) -> PoseStatistics {
    let n_fc = records.iter().filter(|r| r.fc).count();
    let mut status_counts = [0usize; 6];
    for r in records {
        status_counts[status_code(r.status) as usize] += 1;
    }
    let mut eps: Vec<f64> = records
        .iter()
        .map(|r| r.epsilon)
        .filter(|e| e.is_finite())
        .collect();
    let mean = if eps.is_empty() {
        f64::NAN
    } else {
        eps.iter().sum::<f64>() / eps.len() as f64
    };
    eps.sort_by(f64::total_cmp);
    PoseStatistics {
        n_poses: records.len(),
        n_fc,
        p_fc: if records.is_empty() {
            f64::NAN
        } else {
            n_fc as f64 / records.len() as f64
        },
        n_epsilon: eps.len(),
        mean_epsilon: mean,
        epsilon_quantiles: QUANTILES.map(|q| quantile_sorted(&eps, q)),
        status_counts,
    }
}

/// The summary of `records` (in pose order) with the unperturbed simulation `planned`.
pub fn summarize(records: &[PoseRecord], planned: &SimResult) -> GraspSummary {
    let s = pose_statistics(records);
    GraspSummary {
        n_poses: s.n_poses,
        n_fc: s.n_fc,
        p_fc: s.p_fc,
        planned_epsilon: planned.epsilon,
        planned_fc: planned.force_closure,
        planned_status: planned.status,
        planned_n_contacts: planned.contacts.len() as u32,
        n_epsilon: s.n_epsilon,
        mean_epsilon: s.mean_epsilon,
        epsilon_quantiles: s.epsilon_quantiles,
        status_counts: s.status_counts,
    }
}

/// Evaluates `grasp` over every pose of `model` (rayon's current pool: wrap in
/// `ThreadPool::install` to choose the thread count). Errors only on an invalid model or
/// up axis; every simulation failure is a per-pose status.
pub fn evaluate_grasp(
    hand: &HandModel,
    obj: &GraspObject,
    grasp: &Grasp,
    model: &ErrorModel,
    opts: &EvalOptions,
) -> Result<GraspEvaluation, String> {
    model.validate()?;
    let (planned, frame) = planned_simulation(hand, obj, grasp, opts)?;
    let records = evaluate_indices(hand, obj, grasp, frame, model, 0..model.len(), opts);
    let summary = summarize(&records, &planned);
    Ok(GraspEvaluation {
        frame,
        records,
        summary,
    })
}
