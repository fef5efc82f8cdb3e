//! One kinematic simulation of the grasping pipeline (paper Sec. II-A) under one sample of
//! the error model (Sec. II-B): phases 1a, 1b, 2a, (2b), 3, then the contacts at the final
//! configuration, their wrenches and epsilon.
//!
//! The object stays at the identity and the hand is moved by the inverse of the perturbation,
//! so every result (palm pose, contacts) is in the perturbed object's own frame. Every failure
//! is a [`SimStatus`], never a panic or an `Err`. `simulate` only reads its inputs (`&`), so
//! one object and hand can be shared by rayon workers; identical inputs give identical output.
//!
//! Choices where the paper is silent (each documented at its phase):
//! - 1a: "outside the knuckles" = the fingertip point projected along the approach lies
//!   outside the projected pre-grasp second-most-distal link and farther from the palm axis
//!   than its centroid; the hand is backed off until its bounding spheres clear the object's.
//! - 1b stopping short of the pre-grasp at a contact is the paper's stop, not a failure
//!   (`pregrasp_shortfall_m` says how short).
//! - 2b for grasps of unknown type (no planned contacts, or links unknown and no final DOFs
//!   to infer them): runs ([`Phase2b::Auto`]); 2b goes at most past the far side of the
//!   object's bounding sphere.
//! - 3: fingers close one after the other (no hand self-collision, so the order does not
//!   matter); the support plane stops links but gives no grasp contacts.
//! - Every motion stops with a gap in `[threshold/4, threshold/2]` (default 25-50 um), so the
//!   stopped link is in contact and never overlapping.

use std::time::Instant;

use nalgebra::{Isometry3, Point3, Unit, Vector3};
use parry3d_f64::bounding_volume::BoundingVolume;

use super::approach::{
    initial_pose, initial_posture, phase1b_approach_pregrasp, phase2b_approach_to_contact,
};
use super::close::{phase3_close, CloseOutcome, FingerStop};
use super::collision::{self, CollisionOptions, CONTACT_MERGE_DISTANCE_M};
use super::grasp::{Grasp, Perturbation};
use super::preshape::phase2a_preshape;
use super::scene::{part_enclosed, part_within, triangles_near, HandState, Scene};
use super::support::SupportPlane;
use crate::defaults::{CONE_EDGES, CONTACT_THRESHOLD_M, FC_DELTA, MAX_CONE_EDGES};
use crate::hand::{static_friction, HandModel, Material};
use crate::object::GraspObject;
use crate::quality::{
    contact_wrenches_each, grasp_quality, Contact, QualityOptions, QualityStatus,
};

/// When phase 2b (approach on until contact) runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase2b {
    /// The paper's rule: when some planned contact is not on a fingertip. A contact without a
    /// link is assigned the nearest link at the pre-grasp palm pose with the planned final DOFs;
    /// with neither links nor final DOFs (or no planned contacts at all) the grasp type is
    /// unknown and 2b runs, as GraspIt!'s own database test always approaches to contact.
    Auto,
    Always,
    Never,
}

/// Where each contact's friction coefficient comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Friction {
    /// One coefficient for every contact: [`SimOptions::mu`], else the hand's (the paper's
    /// 2.0 for the Barrett).
    Hand,
    /// GraspIt!'s: the friction table's entry for the touching link's material and this
    /// object material; every link that can touch needs a material.
    Materials(Material),
}

/// Options of one simulation (defaults: the paper's setup).
#[derive(Clone, Copy, Debug)]
pub struct SimOptions {
    /// Contact threshold (metres, from [`MIN_CONTACT_THRESHOLD_M`] to
    /// [`super::grasp::MAX_COORDINATE_M`]); motions stop with gaps in `(threshold/4, threshold/2]`.
    pub threshold_m: f64,
    /// Friction coefficient with [`Friction::Hand`]; `None` = the hand's (2.0 for the Barrett).
    pub mu: Option<f64>,
    pub friction: Friction,
    pub cone_edges: usize,
    /// Force closure = epsilon > `fc_delta` (the paper's P(fc) criterion).
    pub fc_delta: f64,
    pub phase2b: Phase2b,
    /// Put a support plane (table) under the object, normal to the perturbation frame's up axis,
    /// touching the object's lowest vertex: a 2 m wide, 2 cm thick box the hand stops on (its
    /// contacts do not enter the wrenches); an initial pose touching the box or reaching below
    /// its top plane (the half-space, [`super::SupportPlane`]) is `InitialPoseInCollision`.
    /// Off by default, as in the paper's simulations.
    pub support_plane: bool,
    /// Compute epsilon (else only the contacts).
    pub compute_quality: bool,
    /// Measure the hand's largest penetration at the final configuration (a check; costs a
    /// few distance queries per link).
    pub check_penetration: bool,
    /// Record per-phase wall-clock times.
    pub timing: bool,
    /// Distance-query budget of one cast before it is resumed.
    pub max_cast_iterations: usize,
    /// Start at the pre-grasp (palm pose and DOFs) and only close (phase 3): GraspIt!'s
    /// autoGrasp from a planner's pre-grasp, the way the CGDB's final grasps were made. The
    /// pre-grasp must be free of collision (a planner's is); phases 1a-2b do not run.
    pub from_pregrasp: bool,
}

/// Smallest contact threshold (metres): the stop window `[T/4, T/2]` must be at least as wide
/// as the casts' gap accuracy ([`super::scene::GAP_EPS_M`], 2 um), else a gap just above the
/// window has a lower bound below its target and the advancement's step comes out negative
/// (fuzzing: a 5e-324 m threshold, whose window underflows to [0, 0]; the casts stepped
/// backward until their budget ran out, and a tangent step passed parry a negative margin).
pub const MIN_CONTACT_THRESHOLD_M: f64 = 4.0 * super::scene::GAP_EPS_M;

impl Default for SimOptions {
    fn default() -> Self {
        SimOptions {
            threshold_m: CONTACT_THRESHOLD_M,
            mu: None,
            friction: Friction::Hand,
            cone_edges: CONE_EDGES,
            fc_delta: FC_DELTA,
            phase2b: Phase2b::Auto,
            support_plane: false,
            compute_quality: true,
            check_penetration: false,
            timing: false,
            max_cast_iterations: 1000,
            from_pregrasp: false,
        }
    }
}

/// Outcome class of a simulation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SimStatus {
    /// The pipeline ran to the end and the hand touches the object (epsilon computed).
    Ok,
    /// The pipeline ran but the final hand touches nothing (epsilon = -inf, no force closure).
    NoContact,
    /// The initial pose (phase 1a) already touches the support plane or reaches below it (only
    /// possible with the support plane).
    InitialPoseInCollision,
    /// The grasp, perturbation or options are invalid (non-finite, wrong DOF count, ...).
    InvalidInput,
    /// A collision query failed on this geometry.
    CollisionFailed,
    /// The quality engine rejected the contacts.
    QualityFailed,
}

impl SimStatus {
    pub fn as_str(&self) -> &'static str {
        match self {
            SimStatus::Ok => "ok",
            SimStatus::NoContact => "no_contact",
            SimStatus::InitialPoseInCollision => "initial_pose_in_collision",
            SimStatus::InvalidInput => "invalid_input",
            SimStatus::CollisionFailed => "collision_failed",
            SimStatus::QualityFailed => "quality_failed",
        }
    }
}

/// A contact at the final configuration (object frame).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimContact {
    pub point: Point3<f64>,
    /// Unit normal into the object.
    pub normal: Unit<Vector3<f64>>,
    /// Global hand link (0 = palm).
    pub link: usize,
    /// Link-object gap (metres).
    pub gap_m: f64,
}

/// Per-finger result.
#[derive(Clone, Debug, PartialEq)]
pub struct FingerResult {
    pub chain: usize,
    /// How phase 3 ended for it.
    pub stop: FingerStop,
    /// Phase 2a: fraction of the interpolation done and the link that stopped it, if any.
    pub preshape_fraction: f64,
    pub preshape_contact_link: Option<usize>,
    /// Phase 3: links stopped by object contacts; breakaway travel (radians).
    pub contact_links: Vec<usize>,
    pub breakaway_rad: f64,
}

/// Wall-clock nanoseconds per phase (when [`SimOptions::timing`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PhaseTimes {
    pub phase1a_ns: u64,
    pub phase1b_ns: u64,
    pub phase2a_ns: u64,
    pub phase2b_ns: u64,
    pub phase3_ns: u64,
    pub contacts_ns: u64,
    pub quality_ns: u64,
}

/// The result of one simulation. On a failure status the configuration fields hold what was
/// reached (the pre-grasp for input errors) and `message` says what went wrong.
#[derive(Clone, Debug)]
pub struct SimResult {
    pub status: SimStatus,
    pub message: String,
    /// Final palm pose in the (perturbed) object frame.
    pub palm_pose: Isometry3<f64>,
    /// Final DOFs (radians; a DOF whose joints broke away reports its non-breakaway joint's
    /// value) and joint values (global order).
    pub dofs: Vec<f64>,
    pub joints: Vec<f64>,
    /// Phase 1a: initial posture (DOFs) and distance backed off (metres).
    pub initial_dofs: Vec<f64>,
    pub backoff_m: f64,
    /// Phase 1b: distance still to go to the pre-grasp pose when it stopped (0 = reached).
    pub pregrasp_shortfall_m: f64,
    /// Link that stopped phase 1b, if any.
    pub approach_contact_link: Option<usize>,
    /// Phase 2b ran, and how far (metres) it moved.
    pub phase2b_ran: bool,
    pub phase2b_travel_m: f64,
    pub fingers: Vec<FingerResult>,
    pub contacts: Vec<SimContact>,
    /// Signed epsilon (-inf without contacts or quality), GraspIt!-scaled wrench space.
    pub epsilon: f64,
    /// Force closure with margin: the grasp is force closure and epsilon > fc_delta (so a
    /// negative fc_delta does not make a non-force-closure grasp count).
    pub force_closure: bool,
    pub quality_status: Option<QualityStatus>,
    /// Largest link penetration (metres) when [`SimOptions::check_penetration`].
    pub max_penetration_m: Option<f64>,
    pub times: Option<PhaseTimes>,
}

impl SimResult {
    fn failed(status: SimStatus, message: String, grasp: &Grasp) -> Self {
        SimResult {
            status,
            message,
            palm_pose: grasp.pregrasp_pose,
            dofs: grasp.pregrasp_dofs.clone(),
            joints: Vec::new(),
            initial_dofs: Vec::new(),
            backoff_m: 0.0,
            pregrasp_shortfall_m: 0.0,
            approach_contact_link: None,
            phase2b_ran: false,
            phase2b_travel_m: 0.0,
            fingers: Vec::new(),
            contacts: Vec::new(),
            epsilon: f64::NEG_INFINITY,
            force_closure: false,
            quality_status: None,
            max_penetration_m: None,
            times: None,
        }
    }
}

struct Clock {
    on: bool,
    last: Option<Instant>,
}

impl Clock {
    fn new(on: bool) -> Self {
        Clock {
            on,
            last: on.then(Instant::now),
        }
    }
    fn lap(&mut self) -> u64 {
        if !self.on {
            return 0;
        }
        let now = Instant::now();
        let dt = self.last.map_or(0, |l| (now - l).as_nanos() as u64);
        self.last = Some(now);
        dt
    }
}

/// Runs the pipeline for `grasp` (planned in the object frame) with the object moved by
/// `perturbation`. See the module doc and [`SimResult`]; never panics.
pub fn simulate(
    hand: &HandModel,
    obj: &GraspObject,
    grasp: &Grasp,
    perturbation: &Perturbation,
    opts: &SimOptions,
) -> SimResult {
    let run = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        simulate_inner(hand, obj, grasp, perturbation, opts)
    }));
    match run {
        Ok(r) => r,
        Err(_) => SimResult::failed(
            SimStatus::CollisionFailed,
            "internal panic during the simulation".into(),
            grasp,
        ),
    }
}

fn simulate_inner(
    hand: &HandModel,
    obj: &GraspObject,
    grasp: &Grasp,
    pert: &Perturbation,
    opts: &SimOptions,
) -> SimResult {
    let invalid = |m: String| SimResult::failed(SimStatus::InvalidInput, m, grasp);
    if let Err(e) = grasp.validate().and_then(|_| pert.validate()) {
        return invalid(e.to_string());
    }
    if let Err(e) = hand.check_dofs(&grasp.pregrasp_dofs) {
        return invalid(format!("pre-grasp: {e}"));
    }
    if let Some(d) = &grasp.final_dofs {
        if let Err(e) = hand.check_dofs(d) {
            return invalid(format!("final: {e}"));
        }
    }
    if let Some((i, c)) = grasp
        .planned_contacts
        .iter()
        .enumerate()
        .find(|(_, c)| c.link.is_some_and(|l| l >= hand.num_links()))
    {
        return invalid(format!(
            "planned contact {i}: link {:?} is not a link of the hand",
            c.link
        ));
    }
    let mu = opts.mu.unwrap_or(hand.mu());
    let ok = opts.threshold_m.is_finite()
        && opts.threshold_m >= MIN_CONTACT_THRESHOLD_M
        && opts.threshold_m <= super::grasp::MAX_COORDINATE_M
        && mu.is_finite()
        && mu >= 0.0
        && (1..=MAX_CONE_EDGES).contains(&opts.cone_edges)
        && opts.fc_delta.is_finite();
    if !ok {
        return invalid(format!(
            "options: threshold_m must be in [{MIN_CONTACT_THRESHOLD_M}, {}] m, mu >= 0, cone_edges in [1, {MAX_CONE_EDGES}] and fc_delta finite \
             (got {}, {mu}, {}, {})",
            super::grasp::MAX_COORDINATE_M,
            opts.threshold_m,
            opts.cone_edges,
            opts.fc_delta
        ));
    }
    let link_mu = match link_friction(hand, opts) {
        Ok(m) => m,
        Err(e) => return invalid(e),
    };
    let copts = CollisionOptions {
        threshold_m: opts.threshold_m,
        target_gap_m: 0.25 * opts.threshold_m,
        gap_tolerance_m: 0.25 * opts.threshold_m,
        max_iterations: opts.max_cast_iterations.max(1),
    };
    let table_up = opts.support_plane.then(|| pert.frame.up.into_inner());
    let scene = match Scene::new(hand, obj, copts, table_up) {
        Ok(s) => s,
        Err(m) => return invalid(m),
    };
    let mut clock = Clock::new(opts.timing);
    let mut times = PhaseTimes::default();

    // Phase 1a: initial posture (palm frame) and initial pose far back along the approach.
    let pregrasp = pert.hand_in_object(&grasp.pregrasp_pose);
    let collision_failed = |e: collision::CollisionError| {
        SimResult::failed(SimStatus::CollisionFailed, e.to_string(), grasp)
    };
    let (initial_dofs, pre_joints, init_joints) = match initial_posture(hand, &grasp.pregrasp_dofs)
        .and_then(|d| {
            Ok((
                hand.joint_values(&grasp.pregrasp_dofs)?,
                hand.joint_values(&d)?,
                d,
            ))
        }) {
        Ok((pj, ij, d)) => (d, pj, ij),
        Err(e) => return invalid(e.to_string()),
    };
    let state_init = match HandState::new(hand, pregrasp, init_joints) {
        Ok(s) => s,
        Err(e) => return invalid(e.to_string()),
    };
    let (start_pose, backoff) = if opts.from_pregrasp {
        (pregrasp, 0.0)
    } else {
        initial_pose(&scene, &pregrasp, &state_init)
    };
    let mut state = state_init;
    state.palm = start_pose;
    if opts.from_pregrasp {
        state.joints = pre_joints.clone();
        if let Err(e) = state.refresh(hand) {
            return invalid(e.to_string());
        }
    }
    if scene.table.is_some() {
        // The half-space too: a hand wholly under the thin table box is no less illegal.
        let below = table_up
            .and_then(|u| SupportPlane::under(obj, &u))
            .is_some_and(|p| p.hand_penetrates(hand, &state.palm, &state.poses));
        match collision::guarded("hand_touches", || hand_touches(&scene, &state, 1))
            .map(|t| t || below)
        {
            Ok(true) => {
                let mut r = SimResult::failed(
                    SimStatus::InitialPoseInCollision,
                    "the hand at its initial pose collides with the support plane".into(),
                    grasp,
                );
                r.palm_pose = state.palm;
                r.initial_dofs = initial_dofs;
                return r;
            }
            Ok(false) => {}
            Err(e) => return collision_failed(e),
        }
    }
    times.phase1a_ns = clock.lap();

    // Phase 1b: approach the pre-grasp pose, stopping at contact.
    let a1 = if opts.from_pregrasp {
        super::approach::ApproachOutcome {
            travel_m: 0.0,
            contact: None,
        }
    } else {
        match phase1b_approach_pregrasp(&scene, &mut state, backoff) {
            Ok(a) => a,
            Err(e) => return collision_failed(e),
        }
    };
    if a1.contact.is_none() {
        state.palm = pregrasp; // exact, free of accumulated rounding
    }
    times.phase1b_ns = clock.lap();

    // Phase 2a: interpolate the fingers to the pre-grasp posture.
    let pre = if opts.from_pregrasp {
        Vec::new()
    } else {
        match phase2a_preshape(&scene, &mut state, &pre_joints) {
            Ok(p) => p,
            Err(e) => return collision_failed(e),
        }
    };
    times.phase2a_ns = clock.lap();

    // Phase 2b: non-fingertip grasps approach on until contact if nothing touched yet.
    let touched = a1.contact.is_some() || pre.iter().any(|p| p.contact.is_some());
    let run_2b = !opts.from_pregrasp && !touched && wants_phase2b(hand, grasp, opts.phase2b);
    let mut travel_2b = 0.0;
    if run_2b {
        match phase2b_approach_to_contact(&scene, &mut state) {
            Ok(a) => travel_2b = a.travel_m,
            Err(e) => return collision_failed(e),
        }
    }
    times.phase2b_ns = clock.lap();

    // Phase 3: close with breakaway.
    let closed = match phase3_close(&scene, &mut state) {
        Ok(c) => c,
        Err(e) => return collision_failed(e),
    };
    times.phase3_ns = clock.lap();

    // Contacts at the final configuration.
    let contacts = match collision::guarded("final_contacts", || final_contacts(&scene, &state)) {
        Ok(c) => c,
        Err(e) => return collision_failed(e),
    };
    let max_penetration_m = if opts.check_penetration {
        match collision::guarded("max_penetration", || max_penetration(&scene, &state)) {
            Ok(p) => Some(p),
            Err(e) => return collision_failed(e),
        }
    } else {
        None
    };
    times.contacts_ns = clock.lap();

    let mut result = SimResult {
        status: SimStatus::Ok,
        message: String::new(),
        palm_pose: state.palm,
        dofs: final_dofs(hand, &state.joints, &grasp.pregrasp_dofs),
        joints: state.joints.clone(),
        initial_dofs,
        backoff_m: backoff,
        pregrasp_shortfall_m: (backoff - a1.travel_m).max(0.0),
        approach_contact_link: a1.contact.map(|c| c.0),
        phase2b_ran: run_2b,
        phase2b_travel_m: travel_2b,
        fingers: fingers(&pre, closed),
        contacts,
        epsilon: f64::NEG_INFINITY,
        force_closure: false,
        quality_status: None,
        max_penetration_m,
        times: None,
    };
    if result.contacts.is_empty() {
        result.status = SimStatus::NoContact;
    } else if opts.compute_quality {
        let cs: Vec<Contact> = result
            .contacts
            .iter()
            .map(|c| Contact {
                point: c.point.coords.into(),
                normal: c.normal.into_inner().into(),
            })
            .collect();
        let mus: Vec<f64> = result.contacts.iter().map(|c| link_mu[c.link]).collect();
        let q = contact_wrenches_each(&cs, &mus, opts.cone_edges, &obj.torque_scale())
            .and_then(|w| grasp_quality(&w, &QualityOptions::default()));
        match q {
            Ok(q) => {
                result.epsilon = q.epsilon;
                result.force_closure = q.force_closure && q.epsilon > opts.fc_delta;
                result.quality_status = Some(q.status);
            }
            Err(e) => {
                result.status = SimStatus::QualityFailed;
                result.message = e.to_string();
            }
        }
    }
    times.quality_ns = clock.lap();
    if opts.timing {
        result.times = Some(times);
    }
    result
}

/// The friction coefficient of a contact on each link (global link order) under
/// `opts.friction`. Fails, naming the link, when materials are asked for and a link with
/// collision shapes has none, or when `opts.mu` is negative or not finite.
pub fn link_friction(hand: &HandModel, opts: &SimOptions) -> Result<Vec<f64>, String> {
    match opts.friction {
        Friction::Hand => {
            let mu = opts.mu.unwrap_or(hand.mu());
            if !(mu.is_finite() && mu >= 0.0) {
                return Err(format!("options: mu must be finite and >= 0, got {mu}"));
            }
            Ok(vec![mu; hand.num_links()])
        }
        Friction::Materials(object) => (0..hand.num_links())
            .map(|l| {
                let link = hand.link(l).expect("l < num_links");
                match link.material() {
                    Some(m) => Ok(static_friction(m, object)),
                    None if link.parts().is_empty() => Ok(0.0), // never touches
                    None => Err(format!(
                        "friction from materials: link {l} ('{}') has no material (give every link one)",
                        link.name()
                    )),
                }
            })
            .collect(),
    }
}

fn fingers(
    pre: &[super::preshape::PreshapeOutcome],
    closed: Vec<CloseOutcome>,
) -> Vec<FingerResult> {
    closed
        .into_iter()
        .enumerate()
        .map(|(c, o)| FingerResult {
            chain: c,
            stop: o.stop,
            preshape_fraction: pre.get(c).map_or(1.0, |p| p.fraction),
            preshape_contact_link: pre.get(c).and_then(|p| p.contact.map(|x| x.0)),
            contact_links: o.contact_links,
            breakaway_rad: o.breakaway_rad,
        })
        .collect()
}

/// DOF values of final joint values: each closing DOF from its first non-breakaway joint
/// (`joint / ratio`); others keep their pre-grasp values.
fn final_dofs(hand: &HandModel, joints: &[f64], pre: &[f64]) -> Vec<f64> {
    (0..hand.num_dofs())
        .map(|d| {
            hand.dof_joints(d)
                .iter()
                .map(|&g| (g, hand.joint(g).expect("joint")))
                .find(|(_, j)| !j.breakaway && j.ratio != 0.0)
                .map_or(pre[d], |(g, j)| joints[g] / j.ratio)
        })
        .collect()
}

fn wants_phase2b(hand: &HandModel, grasp: &Grasp, policy: Phase2b) -> bool {
    match policy {
        Phase2b::Always => true,
        Phase2b::Never => false,
        Phase2b::Auto => {
            if grasp.planned_contacts.is_empty() {
                return true;
            }
            let infos = hand.link_infos();
            grasp.planned_contacts.iter().any(|c| {
                match c.link.or_else(|| nearest_link(hand, grasp, &c.point)) {
                    Some(l) => !infos[l].is_fingertip,
                    None => true,
                }
            })
        }
    }
}

/// The link nearest to `p` with the palm at the planned pre-grasp pose and the planned final
/// DOFs; `None` without final DOFs.
fn nearest_link(hand: &HandModel, grasp: &Grasp, p: &Point3<f64>) -> Option<usize> {
    let poses = hand.link_poses(grasp.final_dofs.as_ref()?).ok()?;
    let mut best = (f64::INFINITY, None);
    for (l, lp) in poses.iter().enumerate() {
        for part in hand.link(l)?.parts() {
            let pose = grasp.pregrasp_pose * lp * part.collider_pose();
            let d = part.collider().distance_to_point(&pose, p, true);
            if d < best.0 {
                best = (d, Some(l));
            }
        }
    }
    best.1
}

/// Is any link within the contact threshold of obstacle `which` (or penetrating it)?
fn hand_touches(
    scene: &Scene,
    state: &HandState,
    which: usize,
) -> Result<bool, collision::CollisionError> {
    for (oi, obs, aabb) in scene.obstacles() {
        if oi != which {
            continue;
        }
        for l in 0..scene.hand.num_links() {
            let lp = state.link_pose(l);
            for part in scene.hand.link(l).expect("link").parts() {
                let pose = lp * part.collider_pose();
                let shape = part.collider().as_ref();
                if shape.compute_aabb(&pose).intersects(aabb)
                    && (part_within(obs, shape, &pose, scene.copts.threshold_m)
                        || part_enclosed(obs, shape, &pose))
                {
                    return Ok(true);
                }
            }
        }
    }
    Ok(false)
}

/// Every link-object contact within the threshold, merged per link within 3 mm (closer kept).
/// Only the triangles that can be within the threshold of a part are examined (parts with
/// none are skipped).
fn final_contacts(
    scene: &Scene,
    state: &HandState,
) -> Result<Vec<SimContact>, collision::CollisionError> {
    let id = Isometry3::identity();
    let (obj, aabb) = (scene.object, obj_aabb(scene));
    let th = scene.copts.threshold_m;
    let mut out: Vec<SimContact> = Vec::new();
    let mut tris = Vec::new();
    for l in 0..scene.hand.num_links() {
        let lp = state.link_pose(l);
        let first = out.len();
        for (pi, part) in scene.hand.link(l).expect("link").parts().iter().enumerate() {
            let pose = lp * part.collider_pose();
            let shape = part.collider();
            // No exact gap test first: a part with no triangle that can be within the threshold
            // has no contact, and the contact search keeps only gaps <= the threshold anyway.
            if !shape.compute_aabb(&pose).intersects(&aabb) {
                continue;
            }
            // (a cylinder's proxy below is at most 0.13% of its radius larger: look that much farther)
            let extra = shape.as_cylinder().map_or(0.0, |c| 1.3e-3 * c.radius);
            let closest = scene.closest_triangle(l, pi);
            tris.clear();
            triangles_near(obj, shape.as_ref(), &pose, th + extra, closest, &mut tris);
            // (the exact gap still guards the proxy's construction)
            if tris.is_empty() || (extra > 0.0 && !part_within(obj, shape.as_ref(), &pose, th)) {
                continue;
            }
            let mut proxy = None;
            let shape = queryable(shape, &mut proxy);
            if extra > 0.0 {
                tris.clear();
                triangles_near(obj, shape.as_ref(), &pose, th, closest, &mut tris);
            }
            for c in collision::contacts_near_triangles(obj, &id, shape, &pose, th, &tris)? {
                let new = SimContact {
                    point: c.point_on_object,
                    normal: c.normal_into_object,
                    link: l,
                    gap_m: c.gap_m,
                };
                match out[first..]
                    .iter()
                    .position(|o| (o.point - new.point).norm() < CONTACT_MERGE_DISTANCE_M)
                {
                    Some(i) if out[first + i].gap_m <= new.gap_m => {}
                    Some(i) => out[first + i] = new,
                    None => out.push(new),
                }
            }
        }
    }
    Ok(out)
}

/// The shape to hand to `collision::contacts` / `penetration_depth`, which take polyhedral
/// and round-swept links only: a cylinder (the Barrett wrist) becomes a circumscribed 64-gon
/// prism (at most 0.12% of its radius larger), built only when it is needed.
fn queryable<'a>(
    shape: &'a parry3d_f64::shape::SharedShape,
    proxy: &'a mut Option<parry3d_f64::shape::SharedShape>,
) -> &'a parry3d_f64::shape::SharedShape {
    match shape.as_cylinder() {
        Some(cyl) => proxy.insert(cylinder_proxy(cyl.half_height, cyl.radius)),
        None => shape,
    }
}

/// A prism circumscribing parry's cylinder (axis y), 64 sides. Its hull costs ~3 M
/// instructions, more than the rest of a simulation, so each thread keeps the prisms it built
/// (the same shape for the same dimensions: results do not depend on the cache).
fn cylinder_proxy(half_height: f64, radius: f64) -> parry3d_f64::shape::SharedShape {
    type Cache = Vec<((u64, u64), parry3d_f64::shape::SharedShape)>;
    thread_local! {
        static PROXIES: std::cell::RefCell<Cache> = const { std::cell::RefCell::new(Vec::new()) };
    }
    let key = (half_height.to_bits(), radius.to_bits());
    PROXIES.with(|c| {
        if let Some((_, s)) = c.borrow().iter().find(|(k, _)| *k == key) {
            return s.clone();
        }
        let s = crate::hand::model::cylinder_proxy(half_height, radius)
            .expect("Link::new refuses cylinders without a proxy");
        let mut c = c.borrow_mut();
        if c.len() >= 16 {
            c.remove(0); // a bounded cache: many hands in one thread rebuild, never grow it
        }
        c.push((key, s.clone()));
        s
    })
}

fn obj_aabb(scene: &Scene) -> parry3d_f64::bounding_volume::Aabb {
    scene
        .object
        .mesh()
        .local_aabb()
        .loosened(scene.copts.threshold_m)
}

/// Largest penetration depth (metres) of any link part into the object.
fn max_penetration(scene: &Scene, state: &HandState) -> Result<f64, collision::CollisionError> {
    let id = Isometry3::identity();
    let aabb = obj_aabb(scene);
    let mut worst: f64 = 0.0;
    for l in 0..scene.hand.num_links() {
        let lp = state.link_pose(l);
        for part in scene.hand.link(l).expect("link").parts() {
            let pose = lp * part.collider_pose();
            let shape = part.collider();
            if !shape.compute_aabb(&pose).intersects(&aabb)
                || (!part_within(scene.object, shape.as_ref(), &pose, 0.0)
                    && !part_enclosed(scene.object, shape.as_ref(), &pose))
            {
                continue;
            }
            let mut proxy = None;
            let shape = queryable(shape, &mut proxy);
            worst = worst.max(collision::penetration_depth(
                scene.object,
                &id,
                shape,
                &pose,
            )?);
        }
    }
    Ok(worst)
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry3d_f64::query::PointQuery;

    /// Per-link friction: one coefficient (the option's, else the hand's), or GraspIt!'s table
    /// for each link's material against the object's; a link without one is named.
    #[test]
    fn link_friction_from_the_hand_or_the_materials() {
        let h = crate::hand::barrett_bh8_280();
        let o = SimOptions::default();
        assert_eq!(link_friction(&h, &o).unwrap(), vec![2.0; 9]);
        assert_eq!(
            link_friction(&h, &SimOptions { mu: Some(0.5), ..o }).unwrap(),
            vec![0.5; 9]
        );
        assert!(link_friction(
            &h,
            &SimOptions {
                mu: Some(-1.0),
                ..o
            }
        )
        .is_err());
        let m = link_friction(
            &h,
            &SimOptions {
                friction: Friction::Materials(Material::Glass),
                ..o
            },
        )
        .unwrap();
        assert_eq!(m[0], 0.2); // plastic palm on glass
        assert!(m[1..].iter().all(|&v| v == 0.3)); // wood fingers on glass
        let bare = crate::hand::Link::new(
            "bare",
            vec![(
                Isometry3::identity(),
                crate::hand::LinkShape::Box {
                    half_extents: Vector3::new(0.01, 0.01, 0.01),
                },
            )],
        )
        .unwrap();
        let h2 = HandModel::new("one", bare, vec![], vec![], Vector3::z(), 1.0).unwrap();
        let e = link_friction(
            &h2,
            &SimOptions {
                friction: Friction::Materials(Material::Glass),
                ..o
            },
        )
        .unwrap_err();
        assert!(e.contains("'bare'"), "{e}");
    }

    /// The cylinder proxy contains the cylinder and exceeds it by at most 0.12% of its radius.
    #[test]
    fn cylinder_proxy_circumscribes() {
        let (hh, r) = (0.0355, 0.045);
        let proxy = cylinder_proxy(hh, r);
        let cyl = parry3d_f64::shape::Cylinder::new(hh, r);
        let id = Isometry3::identity();
        for i in 0..360 {
            let a = (i as f64).to_radians();
            let rim = Point3::new(
                r * a.cos(),
                hh * (i % 3) as f64 / 2.0 - hh / 2.0,
                r * a.sin(),
            );
            assert!(
                proxy.contains_point(&id, &rim),
                "rim point {i} outside the proxy"
            );
            let out = Point3::new(1.0013 * r * a.cos(), 0.0, 1.0013 * r * a.sin());
            assert!(!proxy.contains_point(&id, &out), "proxy too large at {i}");
        }
        assert!(cyl.contains_local_point(&Point3::new(0.0, hh * 0.99, 0.0)));
    }
}

#[allow(dead_code)]
fn _assert_send_sync() {
    fn check<T: Send + Sync>() {}
    check::<HandModel>();
    check::<GraspObject>();
    check::<SimResult>();
}
