//! Phase 3 of the grasping pipeline (paper Sec. II-A; GraspIt!'s static autograsp): every
//! closing DOF drives its joints toward their limits until each joint is stopped by a contact
//! or its limit, with breakaway.
//!
//! Rules (GraspIt!, see `shared/notes/graspit-conventions.md`): a link in contact stops every
//! joint from that link back to the chain base, and every later joint of the chain driven by
//! one of those DOFs unless it is a breakaway joint ([`crate::hand::Joint::breakaway`]); so a
//! Barrett proximal-link contact leaves the distal joint closing alone, and a distal contact
//! stops the finger. Non-closing DOFs (the spread) never move. Hand self-collision is not
//! checked. Each motion is continuous (conservative advancement), so nothing is tunnelled. A
//! finger still closing when its rounds run out (each ends at a contact, a limit or an
//! unconverged cast) is `CollisionError::Unresolved`, not a joint-limit stop.

use super::collision::{CollisionError, StartState};
use super::scene::{cast_chain_motion, HandState, Scene, MAX_CAST_RESUMES};

/// Why a finger stopped closing.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FingerStop {
    /// Its fingertip (most distal) link touched.
    ContactDistal,
    /// A link before the tip touched and the tip did not (the breakaway joints, if any, then
    /// closed to their limits).
    ContactProximal,
    /// Nothing touched: every joint reached its limit.
    JointLimit,
    /// Touched only the support plane.
    SupportPlane,
    /// The chain has no closing joint.
    NotClosing,
}

impl FingerStop {
    pub fn as_str(&self) -> &'static str {
        match self {
            FingerStop::ContactDistal => "contact_distal",
            FingerStop::ContactProximal => "contact_proximal",
            FingerStop::JointLimit => "joint_limit",
            FingerStop::SupportPlane => "support_plane",
            FingerStop::NotClosing => "not_closing",
        }
    }
}

/// How one finger's phase 3 ended.
#[derive(Clone, Debug, PartialEq)]
pub struct CloseOutcome {
    pub stop: FingerStop,
    /// Global links stopped by an object contact, in the order they touched.
    pub contact_links: Vec<usize>,
    /// How far (radians) the breakaway joints turned after a link before them had stopped.
    pub breakaway_rad: f64,
}

/// Phase 3 for every chain, from `state` (the end of phase 2a / 2b).
pub(crate) fn phase3_close(
    scene: &Scene,
    state: &mut HandState,
) -> Result<Vec<CloseOutcome>, CollisionError> {
    let hand = scene.hand;
    let mut out = Vec::with_capacity(hand.chains().len());
    let mut active: Vec<bool> = Vec::new();
    let mut rates: Vec<f64> = Vec::new();
    for (c, ch) in hand.chains().iter().enumerate() {
        let n = ch.joints.len();
        let Some(g0) = hand.joint_index(c, 0) else {
            out.push(CloseOutcome {
                stop: FingerStop::NotClosing,
                contact_links: vec![],
                breakaway_rad: 0.0,
            });
            continue;
        };
        // Per joint: moves at `ratio` rad per rad of its DOF, toward the limit the DOF's max maps to.
        let target = |i: usize| {
            let j = &ch.joints[i];
            if j.ratio >= 0.0 {
                j.limits.1
            } else {
                j.limits.0
            }
        };
        active.clear();
        active.extend((0..n).map(|i| {
            let j = &ch.joints[i];
            hand.dofs()[j.dof].closes
                && j.ratio != 0.0
                && (target(i) - state.joints[g0 + i]).abs() > 0.0
        }));
        if !active.iter().any(|&a| a) {
            out.push(CloseOutcome {
                stop: FingerStop::NotClosing,
                contact_links: vec![],
                breakaway_rad: 0.0,
            });
            continue;
        }
        let mut contact_links = Vec::new();
        let mut table_touch = false;
        let mut breakaway_rad = 0.0;
        let mut broken = false; // some link stopped while a breakaway joint went on
                                // Each round ends with a contact, a limit or an unconverged cast: bounded.
        for _ in 0..(4 * n + MAX_CAST_RESUMES) {
            if !active.iter().any(|&a| a) {
                break;
            }
            rates.clear();
            rates.extend((0..n).map(|i| if active[i] { ch.joints[i].ratio } else { 0.0 }));
            // Parameter = DOF travel (radians); the first joint to reach its limit ends the round.
            let t_max = (0..n)
                .filter(|&i| active[i])
                .map(|i| ((target(i) - state.joints[g0 + i]) / rates[i]).max(0.0))
                .fold(f64::INFINITY, f64::min);
            let hit = cast_chain_motion(scene, state, c, &rates, t_max)?;
            let t = hit.map_or(t_max, |h| h.t);
            for i in 0..n {
                if active[i] {
                    let v = state.joints[g0 + i] + rates[i] * t;
                    let (lo, hi) = ch.joints[i].limits;
                    state.joints[g0 + i] = v.clamp(lo, hi);
                    if broken && ch.joints[i].breakaway {
                        breakaway_rad += (rates[i] * t).abs();
                    }
                }
            }
            match hit {
                Some(h) if h.converged || h.start != StartState::Clear => {
                    if h.obstacle == 0 {
                        contact_links.push(h.link);
                    } else {
                        table_touch = true;
                    }
                    // Stop the link's own joints and the non-breakaway joints after it on its DOFs.
                    let k = hand.link_infos()[h.link].index_in_chain;
                    let dofs: Vec<usize> = (0..=k).map(|i| ch.joints[i].dof).collect();
                    for i in 0..n {
                        if i <= k || (!ch.joints[i].breakaway && dofs.contains(&ch.joints[i].dof)) {
                            active[i] = false;
                        }
                    }
                    broken = active.iter().any(|&a| a);
                }
                Some(_) => {} // unconverged: safe but short, cast again from here
                None => {
                    // Joints at their limit stop; snap them exactly onto it.
                    for i in 0..n {
                        if active[i] && ((target(i) - state.joints[g0 + i]) / rates[i]) <= 1e-12 {
                            state.joints[g0 + i] = target(i);
                            active[i] = false;
                        }
                    }
                }
            }
            state
                .refresh(hand)
                .map_err(|e| CollisionError::InvalidInput(e.to_string()))?;
        }
        if active.iter().any(|&a| a) {
            return Err(CollisionError::Unresolved(format!(
                "phase 3: finger {c} still closing, short of contact and of its limits, after {} casts of {} distance queries",
                4 * n + MAX_CAST_RESUMES,
                scene.copts.max_iterations
            )));
        }
        let tip = hand.link_index(c, n - 1).expect("chain link");
        let stop = if contact_links.contains(&tip) {
            FingerStop::ContactDistal
        } else if !contact_links.is_empty() {
            FingerStop::ContactProximal
        } else if table_touch {
            FingerStop::SupportPlane
        } else {
            FingerStop::JointLimit
        };
        out.push(CloseOutcome {
            stop,
            contact_links,
            breakaway_rad,
        });
    }
    Ok(out)
}
