//! The Eigengrasp planner (Ciocarlie & Allen, IJRR 2009), the planner behind the Columbia
//! Grasp Database whose grasps the paper evaluates, reimplemented from GraspIt!'s published
//! algorithm (`SimAnnPlanner` as its planner dialog sets it up).
//!
//! - [`search`]: the search state (axis-angle palm pose relative to the object, eigengrasp
//!   amplitudes), GraspIt!'s ranges and state distance;
//! - [`energy`]: virtual-contact energies (contact, potential quality, guided) and legality;
//! - [`sim_ann`]: simulated annealing with GraspIt!'s `ANNEAL_DEFAULT` schedule.
//!
//! [`plan`] runs independent annealing chains (rayon, one seed each), keeps each chain's list
//! of the 20 best distinct states (GraspIt!'s `BEST_LIST_SIZE`, distance 0.2), and [`final_grasps`]
//! closes the hand from each pre-grasp (phase 3 with breakaway, the CGDB's final grasp).
//!
//! Table-aware planning (`PlannerOptions::support_up`): the object rests on a support plane
//! in the stable pose `support_up` names and the table is an obstacle, as a table body in a
//! GraspIt! world is: `SearchEnergy::legal` rejects any state in which the hand collides
//! with anything (`World::noCollision(hand)`), while the energies (and the final grasp's
//! contacts) are measured to the target object only. The table is the half-space below the
//! plane through the object's lowest vertex ([`SupportPlane`]).
//! Deterministic for a seed whatever the thread count.

pub mod energy;
pub mod search;
pub mod sim_ann;

use nalgebra::{Isometry3, Point3, Vector3};
use rayon::prelude::*;

use crate::hand::HandModel;
use crate::object::GraspObject;
use crate::pipeline::{
    simulate, ErrorFrame, Grasp, Perturbation, SimOptions, SimResult, SupportPlane,
};
pub use energy::EnergyType;
use search::{approach_frame, SearchState};
pub use sim_ann::AnnealParams;
use sim_ann::{iterate, Rng, StepResult};

/// GraspIt!'s `BEST_LIST_SIZE`: solutions kept per annealing run.
pub const BEST_LIST_SIZE: usize = 20;
/// GraspIt!'s distance below which two solutions are the same (`addToListOfUniqueSolutions`).
pub const UNIQUE_DISTANCE: f64 = 0.2;
/// Energy a state must beat to enter a list that is not yet full (GraspIt!'s 1e5).
const LIST_ENTRY_ENERGY: f64 = 1.0e5;

/// Planner settings (defaults: GraspIt!'s planner dialog).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlannerOptions {
    pub energy: EnergyType,
    pub anneal: AnnealParams,
    /// The step at which a run ends (GraspIt!'s dialog: 70,000; runs start at `anneal.k0`).
    pub max_steps: u64,
    /// Independent annealing runs (GraspIt!'s planner makes one).
    pub runs: usize,
    pub seed: u64,
    /// A run also ends after this many steps per planned step, failed ones included (a
    /// failed step does not advance the schedule; GraspIt!'s dialog has no such guard, the
    /// headless harness uses 4).
    pub max_loops_per_step: u64,
    /// The support surface's normal (object frame) when the object rests on a table: the
    /// table ([`SupportPlane::under`] the object) is an obstacle, every state with a link
    /// below it is illegal, and the final grasps close on it. `None`: no table (GraspIt!'s
    /// CGDB worlds held the object alone).
    pub support_up: Option<Vector3<f64>>,
}

impl Default for PlannerOptions {
    fn default() -> Self {
        PlannerOptions {
            energy: EnergyType::GuidedPotentialQuality,
            anneal: AnnealParams::DEFAULT,
            max_steps: 70_000,
            runs: 1,
            seed: 0,
            max_loops_per_step: 4,
            support_up: None,
        }
    }
}

/// Work counters of a planning call.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PlanStats {
    pub steps: u64,
    pub failed_steps: u64,
    pub jumps: u64,
    /// States analysed (neighbours drawn) and how many of them were legal.
    pub evaluations: u64,
    pub legal: u64,
}

impl std::ops::AddAssign for PlanStats {
    fn add_assign(&mut self, o: Self) {
        self.steps += o.steps;
        self.failed_steps += o.failed_steps;
        self.jumps += o.jumps;
        self.evaluations += o.evaluations;
        self.legal += o.legal;
    }
}

/// One annealed pre-grasp.
#[derive(Clone, Debug, PartialEq)]
pub struct Solution {
    pub state: SearchState,
    /// Pre-grasp palm pose in the object frame and DOF values.
    pub palm_pose: Isometry3<f64>,
    pub dofs: Vec<f64>,
    /// Annealing energy and the step and run it was found at.
    pub energy: f64,
    pub step: u64,
    pub run: usize,
}

/// Errors: the hand cannot be planned for.
#[derive(Clone, Debug, PartialEq)]
pub enum PlanError {
    NoEigengrasps,
    NoVirtualContacts,
    BadOptions(String),
}

/// The table of a planning call, checked.
fn table_of(obj: &GraspObject, opts: &PlannerOptions) -> Result<Option<SupportPlane>, PlanError> {
    opts.support_up
        .map(|u| {
            SupportPlane::under(obj, &u).ok_or_else(|| {
                PlanError::BadOptions(format!(
                    "support_up must be a non-zero finite vector, got {u:?}"
                ))
            })
        })
        .transpose()
}

impl std::fmt::Display for PlanError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PlanError::NoEigengrasps => write!(
                f,
                "the hand has no eigengrasps (the Eigengrasp planner searches their amplitudes)"
            ),
            PlanError::NoVirtualContacts => write!(
                f,
                "the hand has no virtual contacts (the planner's energies are measured at them)"
            ),
            PlanError::BadOptions(m) => write!(f, "planner options: {m}"),
        }
    }
}

impl std::error::Error for PlanError {}

fn add_unique(list: &mut Vec<SearchState>, s: SearchState, max_radius_m: f64) -> bool {
    let mut i = 0;
    while i < list.len() {
        if s.distance(&list[i], max_radius_m).abs() < UNIQUE_DISTANCE {
            if s.energy < list[i].energy {
                list.remove(i);
                continue;
            }
            return false;
        }
        i += 1;
    }
    list.push(s);
    true
}

/// One annealing run (GraspIt!'s `SimAnnPlanner` main loop) with its own seed: its best list
/// (lowest energy first) and counters.
pub fn anneal(
    hand: &HandModel,
    obj: &GraspObject,
    opts: &PlannerOptions,
    seed: u64,
) -> Result<(Vec<SearchState>, PlanStats), PlanError> {
    let mut current = SearchState::initial(hand).ok_or(PlanError::NoEigengrasps)?;
    let table = table_of(obj, opts)?;
    if hand.virtual_contacts().is_empty() {
        return Err(PlanError::NoVirtualContacts);
    }
    let approach = approach_frame(hand);
    let radius = obj.max_radius_m();
    let mut rng = Rng::new(seed);
    let mut k = opts.anneal.k0;
    let mut best: Vec<SearchState> = Vec::new();
    let mut stats = PlanStats::default();
    let budget = opts
        .max_steps
        .saturating_sub(opts.anneal.k0)
        .saturating_mul(opts.max_loops_per_step.max(1));
    let mut loops = 0;
    while k < opts.max_steps && loops < budget {
        loops += 1;
        let r = iterate(&opts.anneal, &mut k, &mut current, &mut rng, |s| {
            stats.evaluations += 1;
            let dofs = hand.eigengrasp_dofs(&s.amplitudes())?;
            let terms = energy::analyze(hand, obj, &s.palm_pose(&approach), &dofs, table.as_ref())?;
            stats.legal += 1;
            Some(terms.energy(opts.energy))
        });
        match r {
            StepResult::Fail => {
                stats.failed_steps += 1;
                continue;
            }
            StepResult::Keep => stats.steps += 1,
            StepResult::Jump => {
                stats.steps += 1;
                stats.jumps += 1;
                let worst = if best.len() < BEST_LIST_SIZE {
                    LIST_ENTRY_ENERGY
                } else {
                    best[best.len() - 1].energy
                };
                if current.energy < worst && add_unique(&mut best, current.clone(), radius) {
                    best.sort_by(|a, b| a.energy.total_cmp(&b.energy));
                    best.truncate(BEST_LIST_SIZE);
                }
            }
        }
    }
    Ok((best, stats))
}

/// The seed of run `r` of a planning call.
fn run_seed(seed: u64, r: usize) -> u64 {
    seed.wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (r as u64)
            .wrapping_mul(0xD1B5_4A32_D192_ED03)
            .wrapping_add(1)
}

/// Plans pre-grasps: `opts.runs` independent annealing runs in parallel (rayon), their best
/// lists concatenated in run order, lowest energy first within a run.
pub fn plan(
    hand: &HandModel,
    obj: &GraspObject,
    opts: &PlannerOptions,
) -> Result<(Vec<Solution>, PlanStats), PlanError> {
    if opts.runs == 0 || opts.max_steps <= opts.anneal.k0 {
        return Err(PlanError::BadOptions(format!(
            "need runs >= 1 and max_steps > the schedule's first step {} (got runs {}, max_steps {})",
            opts.anneal.k0, opts.runs, opts.max_steps
        )));
    }
    table_of(obj, opts)?;
    let approach = approach_frame(hand);
    let runs: Vec<_> = (0..opts.runs)
        .into_par_iter()
        .map(|r| anneal(hand, obj, opts, run_seed(opts.seed, r)))
        .collect();
    let mut out = Vec::new();
    let mut stats = PlanStats::default();
    for (r, res) in runs.into_iter().enumerate() {
        let (best, s) = res?;
        stats += s;
        for st in best {
            let dofs = hand
                .eigengrasp_dofs(&st.amplitudes())
                .expect("eigengrasps checked");
            out.push(Solution {
                palm_pose: st.palm_pose(&approach),
                dofs,
                energy: st.energy,
                step: st.step,
                run: r,
                state: st,
            });
        }
    }
    Ok((out, stats))
}

/// The final grasp of each pre-grasp: the hand closed from it (phase 3 with breakaway,
/// GraspIt!'s autoGrasp), its contacts and epsilon, in parallel, in input order. With
/// `support_up` the fingers close on the table too (it stops links, gives no grasp contacts).
pub fn final_grasps(
    hand: &HandModel,
    obj: &GraspObject,
    solutions: &[Solution],
    sim: &SimOptions,
    support_up: Option<Vector3<f64>>,
) -> Vec<SimResult> {
    let opts = SimOptions {
        from_pregrasp: true,
        support_plane: sim.support_plane || support_up.is_some(),
        ..*sim
    };
    let mut pert = Perturbation::none();
    if let Some(f) = support_up.and_then(|u| ErrorFrame::new(u, Point3::origin()).ok()) {
        pert.frame = f;
    }
    solutions
        .par_iter()
        .map(|s| {
            let g = Grasp {
                pregrasp_pose: s.palm_pose,
                pregrasp_dofs: s.dofs.clone(),
                final_dofs: None,
                planned_contacts: vec![],
            };
            simulate(hand, obj, &g, &pert, &opts)
        })
        .collect()
}

#[cfg(test)]
mod tests;
