//! What every phase shares: the obstacles (the object, and the optional support plane), the
//! hand's state (palm pose in the object frame, joint values, link poses), and the two motion
//! casts the phases are made of: the whole hand translating (phases 1b, 2b) and one finger's
//! joints turning at constant rates (phases 2a, 3).
//!
//! Frames: the object sits at the identity; the palm pose is in the object frame (metres).

use nalgebra::{Isometry3, Point3, Vector3};
use parry3d_f64::bounding_volume::{Aabb, BoundingVolume};
use parry3d_f64::query::PointQuery;

use super::collision::{self, CastHit, CollisionError, CollisionOptions, StartState};
use crate::hand::{dh_transform, HandError, HandModel};
use crate::object::GraspObject;

/// Half extent (metres) of the support-plane box in the plane, and its thickness.
pub const SUPPORT_PLANE_HALF_EXTENT_M: f64 = 2.0;
pub const SUPPORT_PLANE_THICKNESS_M: f64 = 0.02;

/// Casts that return unconverged (iteration budget spent, safe but short of contact) are
/// resumed at most this many times before the motion is declared stuck where it is.
pub(crate) const MAX_CAST_RESUMES: usize = 50;

/// The obstacles of one simulation and per-hand bounds used to skip far-away queries.
pub(crate) struct Scene<'a> {
    pub hand: &'a HandModel,
    pub object: &'a GraspObject,
    /// Support plane (table) as a thin closed box, object frame; `None` when off.
    pub table: Option<GraspObject>,
    pub copts: CollisionOptions,
    /// `reach[link][i]`: upper bound (metres) on the distance from the origin of the `i`-th
    /// joint of the link's chain to any point of the link (rigid chain lengths + link size).
    pub reach: Vec<Vec<f64>>,
    /// Obstacle AABBs (object frame) loosened by the contact threshold.
    aabbs: [Aabb; 2],
}

/// A motion stopped by an obstacle: the motion parameter reached, the link and obstacle
/// (0 = object, 1 = support plane), and whether the gap is on target (a contact).
#[derive(Clone, Copy, Debug)]
pub(crate) struct MotionHit {
    pub t: f64,
    pub link: usize,
    pub obstacle: usize,
    pub converged: bool,
    pub start: StartState,
}

impl<'a> Scene<'a> {
    /// `up`: the support surface's normal (object frame), used only for the table.
    pub fn new(
        hand: &'a HandModel,
        object: &'a GraspObject,
        copts: CollisionOptions,
        table_up: Option<Vector3<f64>>,
    ) -> Result<Self, String> {
        let table = match table_up {
            None => None,
            Some(up) => Some(support_plane(object, &up)?),
        };
        let loose = |a: Aabb| a.loosened(copts.threshold_m);
        let obj_aabb = loose(object.mesh().local_aabb());
        let table_aabb = table.as_ref().map(|t| loose(t.mesh().local_aabb())).unwrap_or(obj_aabb);
        Ok(Scene { hand, object, table, copts, reach: reach_bounds(hand), aabbs: [obj_aabb, table_aabb] })
    }

    /// The obstacles in order: (index, mesh, loosened AABB).
    pub fn obstacles(&self) -> impl Iterator<Item = (usize, &GraspObject, &Aabb)> {
        std::iter::once((0, self.object, &self.aabbs[0])).chain(self.table.as_ref().map(|t| (1, t, &self.aabbs[1])))
    }
}

/// The support plane: a thin box just under the object's lowest point along `up`, 2 m wide.
fn support_plane(object: &GraspObject, up: &Vector3<f64>) -> Result<GraspObject, String> {
    let up = up.try_normalize(1e-12).ok_or("support plane needs a non-zero up axis")?;
    let low = object.vertices().iter().map(|v| v.coords.dot(&up)).fold(f64::INFINITY, f64::min);
    let c = object.center_of_gravity().coords;
    let c = c - up * (c.dot(&up) - low) - up * (SUPPORT_PLANE_THICKNESS_M / 2.0);
    let a = if up.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
    let e1 = (a - up * a.dot(&up)).normalize();
    let e2 = up.cross(&e1);
    let (h, t) = (SUPPORT_PLANE_HALF_EXTENT_M, SUPPORT_PLANE_THICKNESS_M / 2.0);
    let mut v = Vec::with_capacity(8);
    for i in 0..8u32 {
        let s = |bit: u32| if i & bit != 0 { 1.0 } else { -1.0 };
        let p = c + e1 * (s(1) * h) + e2 * (s(2) * h) + up * (s(4) * t);
        v.push([p.x, p.y, p.z]);
    }
    let quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
    let tris = quads.iter().flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).collect();
    GraspObject::new(v, tris).map_err(|e| format!("support plane: {e}"))
}

/// Largest distance (metres) from `p` (link frame) to any collider of global link `l`.
fn part_radius_about(hand: &HandModel, l: usize, p: &Point3<f64>) -> f64 {
    let link = hand.link(l).expect("link index in range");
    link.parts()
        .iter()
        .map(|part| {
            let s = part.collider().compute_local_bounding_sphere();
            (part.collider_pose() * s.center - p).norm() + s.radius
        })
        .fold(0.0, f64::max)
}

fn reach_bounds(hand: &HandModel) -> Vec<Vec<f64>> {
    let mut out = vec![Vec::new(); hand.num_links()];
    for (c, ch) in hand.chains().iter().enumerate() {
        for k in 0..ch.joints.len() {
            let l = hand.link_index(c, k).expect("chain link");
            // Origin of joint k in link k's frame: the DH transform at theta = 0 moves it the
            // same distance as at any theta (Rz is about that origin).
            let dh = dh_transform(&ch.joints[k].dh, -ch.joints[k].dh.theta_offset);
            let own = part_radius_about(hand, l, &dh.inverse_transform_point(&Point3::origin()));
            let mut r = vec![0.0; k + 1];
            let mut acc = own;
            for i in (0..=k).rev() {
                r[i] = acc;
                if i > 0 {
                    let p = &ch.joints[i - 1].dh;
                    acc += (p.a * p.a + p.d * p.d).sqrt();
                }
            }
            out[l] = r;
        }
    }
    out
}

/// The hand's configuration: palm pose in the object frame, joint values (global order,
/// radians) and the palm-frame link poses they give.
#[derive(Clone, Debug)]
pub(crate) struct HandState {
    pub palm: Isometry3<f64>,
    pub joints: Vec<f64>,
    pub poses: Vec<Isometry3<f64>>,
}

impl HandState {
    pub fn new(hand: &HandModel, palm: Isometry3<f64>, joints: Vec<f64>) -> Result<Self, HandError> {
        let mut s = HandState { palm, joints, poses: Vec::with_capacity(hand.num_links()) };
        s.refresh(hand)?;
        Ok(s)
    }

    /// Recomputes the link poses after the joints changed.
    pub fn refresh(&mut self, hand: &HandModel) -> Result<(), HandError> {
        hand.link_poses_from_joints_into(&self.joints, &mut self.poses)
    }

    /// Object-frame pose of a link's frame.
    pub fn link_pose(&self, link: usize) -> Isometry3<f64> {
        self.palm * self.poses[link]
    }

    /// Object-frame pose of the frame of chain `c`'s joint `k` (before its DH transform).
    pub fn joint_frame(&self, hand: &HandModel, c: usize, k: usize) -> Isometry3<f64> {
        if k == 0 {
            self.palm * hand.chains()[c].base
        } else {
            self.link_pose(hand.link_index(c, k - 1).expect("chain link"))
        }
    }
}

/// The whole hand (every link with parts) translating by up to `max_m` along `dir` (object
/// frame, unit): the first stop over all links and obstacles, or `None` when free.
pub(crate) fn cast_hand_translation(
    scene: &Scene,
    state: &HandState,
    dir: &Vector3<f64>,
    max_m: f64,
) -> Result<Option<MotionHit>, CollisionError> {
    let hand = scene.hand;
    let mut best: Option<MotionHit> = None;
    let id = Isometry3::identity();
    for l in 0..hand.num_links() {
        let lp = state.link_pose(l);
        for part in hand.link(l).expect("link").parts() {
            let pose = lp * part.collider_pose();
            let shape = part.collider();
            let a0 = shape.compute_aabb(&pose);
            let far = best.map_or(max_m, |b| b.t);
            let swept = a0.merged(&a0.transform_by(&Isometry3::translation(dir.x * far, dir.y * far, dir.z * far)));
            for (oi, obs, aabb) in scene.obstacles() {
                if !swept.intersects(aabb) {
                    continue;
                }
                let limit = best.map_or(max_m, |b| b.t);
                if let Some(h) = collision::cast_translation(obs, &id, shape, &pose, dir, limit, &scene.copts)? {
                    take_min(&mut best, h, h.travel, l, oi);
                }
            }
        }
    }
    Ok(best)
}

fn take_min(best: &mut Option<MotionHit>, h: CastHit, t: f64, link: usize, obstacle: usize) {
    if best.map_or(true, |b| t < b.t) {
        *best = Some(MotionHit { t, link, obstacle, converged: h.converged, start: h.start });
    }
}

/// Joint values of chain `c` at parameter `t`: `start[i] + rates[i] * t` (chain-local order).
#[inline]
fn chain_link_pose_at(
    hand: &HandModel,
    c: usize,
    k: usize,
    start: &[f64],
    rates: &[f64],
    t: f64,
) -> Isometry3<f64> {
    let ch = &hand.chains()[c];
    let mut f = ch.base;
    for i in 0..=k {
        f *= dh_transform(&ch.joints[i].dh, start[i] + rates[i] * t);
    }
    f
}

/// Chain `c`'s joints turning at constant `rates` (radians per unit of `t`, chain-local
/// order; 0 for joints held still) from `state.joints`, for `t` in `[0, t_max]`: the first
/// stop over the chain's moving links and all obstacles, or `None` when free. A link turned
/// by one joint only is cast as a rotation (exact lever arm); one turned by several, by
/// conservative advancement bounded by `sum |rate_i| * reach_i`.
pub(crate) fn cast_chain_motion(
    scene: &Scene,
    state: &HandState,
    c: usize,
    rates: &[f64],
    t_max: f64,
) -> Result<Option<MotionHit>, CollisionError> {
    let hand = scene.hand;
    let ch = &hand.chains()[c];
    let n = ch.joints.len();
    let g0 = hand.joint_index(c, 0).expect("chain has joints");
    let start = &state.joints[g0..g0 + n];
    let Some(first) = rates.iter().position(|r| *r != 0.0) else { return Ok(None) };
    // The first moving joint's origin stays put: every moving link stays in a ball around it.
    let f_first = state.joint_frame(hand, c, first);
    let pivot = Point3::from(f_first.translation.vector);
    let id = Isometry3::identity();
    let mut best: Option<MotionHit> = None;
    for k in first..n {
        let l = hand.link_index(c, k).expect("chain link");
        let parts = hand.link(l).expect("link").parts();
        if parts.is_empty() {
            continue;
        }
        let reach = &scene.reach[l];
        let nonzero = (0..=k).filter(|&i| rates[i] != 0.0).count();
        let ball_r = reach[first];
        let lp = state.link_pose(l);
        for part in parts {
            let shape = part.collider();
            for (oi, obs, aabb) in scene.obstacles() {
                if aabb.distance_to_local_point(&pivot, true) > ball_r {
                    continue;
                }
                let limit = best.map_or(t_max, |b| b.t);
                let hit = if nonzero == 1 {
                    let axis = f_first.rotation * Vector3::z();
                    let pose = lp * part.collider_pose();
                    let r = rates[first];
                    collision::cast_rotation(obs, &id, shape, &pose, &pivot, &axis, r * limit, &scene.copts)?
                        .map(|h| (h, h.travel / r))
                } else {
                    let speed: f64 = (0..=k).map(|i| rates[i].abs() * reach[i]).sum();
                    let palm = state.palm;
                    let cp = *part.collider_pose();
                    let pose_at = |t: f64| palm * chain_link_pose_at(hand, c, k, start, rates, t) * cp;
                    collision::cast_path(obs, &id, shape, &pose_at, limit, speed, &scene.copts)?.map(|h| (h, h.travel))
                };
                if let Some((h, t)) = hit {
                    take_min(&mut best, h, t.max(0.0), l, oi);
                }
            }
        }
    }
    Ok(best)
}
