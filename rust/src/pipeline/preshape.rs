//! Phase 2a of the grasping pipeline (paper Sec. II-A): the fingers move from the initial
//! posture to the pre-grasp posture by linear interpolation of their joint values, each
//! finger (chain) stopping on its own at its first contact. A finger still short of both
//! after `MAX_CAST_RESUMES` casts is `CollisionError::Unresolved`.

use super::collision::{CollisionError, StartState};
use super::scene::{cast_chain_motion, HandState, Scene, MAX_CAST_RESUMES};

/// How one finger's phase 2a ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PreshapeOutcome {
    /// Fraction of the interpolation done (1 = reached the pre-grasp posture).
    pub fraction: f64,
    /// The link that touched and the obstacle (0 object, 1 support plane), if any.
    pub contact: Option<(usize, usize)>,
}

/// Phase 2a for every chain: `target_joints` (global order) are the pre-grasp joint values;
/// `state.joints` start at the initial posture and end where each finger stopped.
pub(crate) fn phase2a_preshape(
    scene: &Scene,
    state: &mut HandState,
    target_joints: &[f64],
) -> Result<Vec<PreshapeOutcome>, CollisionError> {
    let hand = scene.hand;
    let mut out = Vec::with_capacity(hand.chains().len());
    let mut rates = Vec::new();
    for (c, ch) in hand.chains().iter().enumerate() {
        let n = ch.joints.len();
        let Some(g0) = hand.joint_index(c, 0) else {
            out.push(PreshapeOutcome {
                fraction: 1.0,
                contact: None,
            });
            continue;
        };
        rates.clear();
        rates.extend((0..n).map(|i| target_joints[g0 + i] - state.joints[g0 + i]));
        let mut done = 0.0;
        let mut contact = None;
        let mut resolved = false;
        for _ in 0..MAX_CAST_RESUMES {
            let hit = cast_chain_motion(scene, state, c, &rates, 1.0 - done)?;
            let t = hit.map_or(1.0 - done, |h| h.t);
            for i in 0..n {
                state.joints[g0 + i] += rates[i] * t;
            }
            done += t;
            if hit.is_none() {
                // Land exactly on the pre-grasp posture (no rounding drift).
                state.joints[g0..g0 + n].copy_from_slice(&target_joints[g0..g0 + n]);
                done = 1.0;
            }
            state
                .refresh(hand)
                .map_err(|e| CollisionError::InvalidInput(e.to_string()))?;
            match hit {
                None => {
                    resolved = true;
                    break;
                }
                Some(h) if h.converged || h.start != StartState::Clear => {
                    contact = Some((h.link, h.obstacle));
                    resolved = true;
                    break;
                }
                Some(_) => {}
            }
        }
        if !resolved {
            return Err(CollisionError::Unresolved(format!(
                "phase 2a: finger {c} is {done} of the way to the pre-grasp posture, short of contact, after \
                 {MAX_CAST_RESUMES} casts of {} distance queries",
                scene.copts.max_iterations
            )));
        }
        out.push(PreshapeOutcome {
            fraction: done,
            contact,
        });
    }
    Ok(out)
}
