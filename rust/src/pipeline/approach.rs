//! Phases 1a, 1b and 2b of the grasping pipeline (paper Sec. II-A, Fig. 2): the initial
//! pose and posture far back along the approach direction, the approach to the pre-grasp
//! pose stopping at contact, and (non-fingertip grasps) the approach on until contact.

use nalgebra::{Isometry3, Point2, Point3, Translation3, Vector3};

use super::collision::CollisionError;
use super::scene::{cast_hand_translation, HandState, Scene, MAX_CAST_RESUMES};
use crate::hand::{HandError, HandModel, JointKind};

/// Step (radians) of the phase 1a opening search before it is refined by bisection.
const OPEN_STEP_RAD: f64 = 0.05;
/// Bisection rounds refining the opening (0.05 rad / 2^8 ~ 2e-4 rad).
const OPEN_BISECTIONS: usize = 8;
/// Fraction of the remaining range opened beyond the knuckle criterion (paper Fig. 2).
pub const EXTRA_OPENING_FRACTION: f64 = 0.1;
/// Clearance (metres) between the hand's and the object's bounding volumes at the initial pose.
pub const INITIAL_CLEARANCE_M: f64 = 0.01;

/// Phase 1a, the initial posture (palm frame only; it does not depend on the object).
///
/// Starting from the pre-grasp DOFs, every closing DOF ([`crate::hand::Dof::closes`]) opens
/// (toward its min) at the same rate until, for every chain it drives, the chain's fingertip
/// point projected along the approach direction lies outside the projection of the chain's
/// second most distal link *in the pre-grasp configuration* (the "knuckles" of Fig. 2),
/// and farther from the palm axis than that projection's centroid (so a tip curled inside
/// the knuckles is not "outside"); then it opens a further [`EXTRA_OPENING_FRACTION`] of the
/// range left to its min. The fingertip point is the tip link's collision vertex farthest
/// from its joint. Non-closing DOFs (the Barrett spread) keep their pre-grasp values. A
/// chain of prismatic joints only (a parallel jaw) has no knuckle: its DOFs open fully.
/// Errors: DOFs that do not fit the hand.
pub fn initial_posture(hand: &HandModel, pregrasp_dofs: &[f64]) -> Result<Vec<f64>, HandError> {
    let pre_joints = hand.joint_values(pregrasp_dofs)?;
    let pre_poses = hand.link_poses_from_joints(&pre_joints)?;
    let a = hand.approach();
    let u = a
        .cross(&if a.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        })
        .normalize();
    let v = a.cross(&u);
    let proj = |p: &Point3<f64>| Point2::new(p.coords.dot(&u), p.coords.dot(&v));

    // How far each DOF can open: its min, or higher where a coupled joint's limit is
    // tighter (else the posture would leave the joint limits: fuzzing found such hands).
    let open_min: Vec<f64> = (0..hand.num_dofs())
        .map(|d| {
            let m = hand.dof_joints(d).iter().fold(hand.dofs()[d].min, |m, &g| {
                let j = hand.joint(g).expect("joint");
                if j.ratio > 0.0 {
                    m.max(j.limits.0 / j.ratio)
                } else if j.ratio < 0.0 {
                    m.max(j.limits.1 / j.ratio)
                } else {
                    m
                }
            });
            // (Below the limit slack it is the DOF's own min, bit for bit: the Barrett's case.)
            if m > hand.dofs()[d].min + 1e-9 {
                m.min(pregrasp_dofs[d])
            } else {
                hand.dofs()[d].min
            }
        })
        .collect();
    let mut opening = vec![0.0f64; hand.num_dofs()];
    let mut poses = Vec::with_capacity(hand.num_links());
    let mut joints = vec![0.0; hand.num_joints()];
    let mut dofs = pregrasp_dofs.to_vec();
    for (c, ch) in hand.chains().iter().enumerate() {
        let n = ch.joints.len();
        // Jaws (every joint prismatic) have no knuckle to clear: they open fully.
        if n > 0 && ch.joints.iter().all(|j| j.kind == JointKind::Prismatic) {
            for j in &ch.joints {
                if hand.dofs()[j.dof].closes {
                    opening[j.dof] = opening[j.dof].max(pregrasp_dofs[j.dof] - open_min[j.dof]);
                }
            }
            continue;
        }
        if n < 2 {
            continue;
        }
        let closing: Vec<usize> = {
            let mut d: Vec<usize> = ch
                .joints
                .iter()
                .map(|j| j.dof)
                .filter(|&d| hand.dofs()[d].closes)
                .collect();
            d.sort_unstable();
            d.dedup();
            d
        };
        if closing.is_empty() {
            continue;
        }
        let knuckle = hand.link_index(c, n - 2).expect("chain link");
        let tip = hand.link_index(c, n - 1).expect("chain link");
        let (kv, _) = hand.link(knuckle).expect("link").mesh();
        let knuckle_2d: Vec<Point2<f64>> =
            kv.iter().map(|p| proj(&(pre_poses[knuckle] * p))).collect();
        let hull = convex_hull_2d(knuckle_2d);
        if hull.is_empty() {
            continue;
        }
        let centroid_r = (hull
            .iter()
            .fold(nalgebra::Vector2::zeros(), |s, p| s + p.coords)
            / hull.len() as f64)
            .norm();
        let tip_local = fingertip_point(hand, c);

        // Tip outside at opening s (every closing DOF of this chain opened by s, clamped at min)?
        let mut outside = |s: f64| -> Result<bool, HandError> {
            dofs.copy_from_slice(pregrasp_dofs);
            for &d in &closing {
                dofs[d] = (pregrasp_dofs[d] - s).max(open_min[d]);
            }
            for (g, jv) in joints.iter_mut().enumerate() {
                let j = hand.joint(g).expect("joint");
                *jv = (j.ratio * dofs[j.dof]).clamp(j.limits.0, j.limits.1);
            }
            hand.link_poses_from_joints_into(&joints, &mut poses)?;
            let t = proj(&(poses[tip] * tip_local));
            Ok(!inside_convex(&hull, &t) && t.coords.norm() > centroid_r)
        };
        let s_max = closing
            .iter()
            .map(|&d| pregrasp_dofs[d] - open_min[d])
            .fold(0.0, f64::max);
        let s = if outside(0.0)? {
            0.0
        } else {
            let mut lo = 0.0;
            let mut hi = None;
            let mut s = OPEN_STEP_RAD;
            while s < s_max + OPEN_STEP_RAD {
                let sc = s.min(s_max);
                if outside(sc)? {
                    hi = Some(sc);
                    break;
                }
                lo = sc;
                s += OPEN_STEP_RAD;
            }
            match hi {
                None => s_max, // never outside: open fully
                Some(mut hi) => {
                    for _ in 0..OPEN_BISECTIONS {
                        let mid = 0.5 * (lo + hi);
                        if outside(mid)? {
                            hi = mid;
                        } else {
                            lo = mid;
                        }
                    }
                    hi
                }
            }
        };
        for &d in &closing {
            opening[d] = opening[d].max(s);
        }
    }
    let mut out = pregrasp_dofs.to_vec();
    for (d, dof) in hand.dofs().iter().enumerate() {
        if dof.closes {
            let q = (pregrasp_dofs[d] - opening[d]).max(open_min[d]);
            out[d] = q - EXTRA_OPENING_FRACTION * (q - open_min[d]);
        }
    }
    Ok(out)
}

/// The fingertip point of chain `c` in its tip link's frame: the tip link's collision vertex
/// farthest from the tip joint.
pub fn fingertip_point(hand: &HandModel, c: usize) -> Point3<f64> {
    let ch = &hand.chains()[c];
    let k = ch.joints.len() - 1;
    let joint = ch.joints[k]
        .zero_transform()
        .inverse_transform_point(&Point3::origin());
    let (v, _) = hand
        .link(hand.link_index(c, k).expect("chain link"))
        .expect("link")
        .mesh();
    v.iter()
        .copied()
        .max_by(|a, b| (a - joint).norm().total_cmp(&(b - joint).norm()))
        .unwrap_or(joint)
}

/// Counter-clockwise convex hull (Andrew's monotone chain); collinear points dropped.
fn convex_hull_2d(mut p: Vec<Point2<f64>>) -> Vec<Point2<f64>> {
    p.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let cross = |o: &Point2<f64>, a: &Point2<f64>, b: &Point2<f64>| (a - o).perp(&(b - o));
    let mut h: Vec<Point2<f64>> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = h.len();
        let iter: Box<dyn Iterator<Item = &Point2<f64>>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for q in iter {
            while h.len() >= start + 2 && cross(&h[h.len() - 2], &h[h.len() - 1], q) <= 0.0 {
                h.pop();
            }
            h.push(*q);
        }
        h.pop();
    }
    h
}

/// Point inside (or on) a counter-clockwise convex polygon; degenerate hulls contain nothing.
fn inside_convex(hull: &[Point2<f64>], q: &Point2<f64>) -> bool {
    hull.len() >= 3
        && (0..hull.len())
            .all(|i| (hull[(i + 1) % hull.len()] - hull[i]).perp(&(q - hull[i])) >= 0.0)
}

/// Phase 1a, the initial pose: the pre-grasp palm pose (object frame) moved back along the
/// approach direction until the hand's bounding spheres are behind the object's bounding
/// sphere by [`INITIAL_CLEARANCE_M`]. Returns the pose and the distance backed off (metres).
pub(crate) fn initial_pose(
    scene: &Scene,
    pregrasp: &Isometry3<f64>,
    state_at_pregrasp: &HandState,
) -> (Isometry3<f64>, f64) {
    let a = pregrasp.rotation * scene.hand.approach();
    let aabb = scene.object.mesh().local_aabb();
    let (c_obj, r_obj) = (aabb.center(), aabb.half_extents().norm());
    let mut d: f64 = 0.0;
    for l in 0..scene.hand.num_links() {
        let lp = state_at_pregrasp.link_pose(l);
        for part in scene.hand.link(l).expect("link").parts() {
            let s = part.collider().compute_local_bounding_sphere();
            let c = lp * part.collider_pose() * s.center;
            d = d.max((c - c_obj).dot(&a) + s.radius + r_obj);
        }
    }
    let d = d + INITIAL_CLEARANCE_M;
    (Translation3::from(-a * d) * pregrasp, d)
}

/// Outcome of an approach along the palm normal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ApproachOutcome {
    /// Distance travelled (metres).
    pub travel_m: f64,
    /// The link that touched (stopping the motion) and the obstacle (0 object, 1 support plane).
    pub contact: Option<(usize, usize)>,
}

/// Translates the hand along its approach direction by up to `max_m`, stopping at the first
/// contact (gap on target) of any link; resumes casts that ran out of iterations. Still short
/// of both after [`MAX_CAST_RESUMES`] casts: `CollisionError::Unresolved` (the hand is then
/// neither at a contact nor free to go on to the end, so no pose would be the right one).
fn approach(
    scene: &Scene,
    state: &mut HandState,
    max_m: f64,
    phase: &str,
) -> Result<ApproachOutcome, CollisionError> {
    let a = state.palm.rotation * scene.hand.approach();
    let mut travel = 0.0;
    for _ in 0..MAX_CAST_RESUMES {
        match cast_hand_translation(scene, state, &a, max_m - travel)? {
            None => {
                state.palm = Translation3::from(a * (max_m - travel)) * state.palm;
                return Ok(ApproachOutcome {
                    travel_m: max_m,
                    contact: None,
                });
            }
            Some(h) => {
                state.palm = Translation3::from(a * h.t) * state.palm;
                travel += h.t;
                if h.converged || h.start != super::collision::StartState::Clear {
                    return Ok(ApproachOutcome {
                        travel_m: travel,
                        contact: Some((h.link, h.obstacle)),
                    });
                }
            }
        }
    }
    Err(CollisionError::Unresolved(format!(
        "phase {phase}: the approach is {travel} m along its {max_m} m, short of contact, after {MAX_CAST_RESUMES} casts of {} distance queries",
        scene.copts.max_iterations
    )))
}

/// Phase 1b: from the initial pose, move `backoff_m` along the approach to the pre-grasp
/// pose, stopping at the first contact (the paper's stop; not a failure).
pub(crate) fn phase1b_approach_pregrasp(
    scene: &Scene,
    state: &mut HandState,
    backoff_m: f64,
) -> Result<ApproachOutcome, CollisionError> {
    approach(scene, state, backoff_m, "1b")
}

/// Phase 2b (non-fingertip grasps): keep approaching until contact, at most until the palm
/// has passed the far side of the object's bounding sphere (beyond it nothing can be hit by
/// the palm). Returns the outcome; `contact: None` when nothing was touched.
pub(crate) fn phase2b_approach_to_contact(
    scene: &Scene,
    state: &mut HandState,
) -> Result<ApproachOutcome, CollisionError> {
    let a = state.palm.rotation * scene.hand.approach();
    let aabb = scene.object.mesh().local_aabb();
    let to_far = (aabb.center() - Point3::from(state.palm.translation.vector)).dot(&a)
        + aabb.half_extents().norm();
    approach(scene, state, to_far.max(0.0), "2b")
}
