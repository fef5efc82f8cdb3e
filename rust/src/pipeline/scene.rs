//! What every phase shares: the obstacles (the object, and the optional support plane), the
//! hand's state (palm pose in the object frame, joint values, link poses), and the two motion
//! casts the phases are made of: the whole hand translating (phases 1b, 2b) and one finger's
//! joints turning at constant rates (phases 2a, 3).
//!
//! Frames: the object sits at the identity; the palm pose is in the object frame (metres).

use nalgebra::{Isometry3, Point3, Vector3};
use parry3d_f64::bounding_volume::{Aabb, BoundingVolume};
use parry3d_f64::query::PointQuery;
use parry3d_f64::shape::Shape;

use super::collision::{CastHit, CollisionError, CollisionOptions, StartState};
use crate::hand::{HandError, HandModel, JointKind, LinkPart};
use crate::object::{ConvexHull, GraspObject, HULL_SLACK_M};

/// Half extent (metres) of the support-plane box in the plane, and its thickness.
pub const SUPPORT_PLANE_HALF_EXTENT_M: f64 = 2.0;
pub const SUPPORT_PLANE_THICKNESS_M: f64 = 0.02;

/// Casts that return unconverged (iteration budget spent, safe but short of contact) are
/// resumed at most this many times; a motion still short of contact and of its end is then
/// `CollisionError::Unresolved`. The casts of ordinary grasps converge within one
/// (<= 70 of the default 1000 queries); 10 bounds a simulation that cannot converge to
/// ~0.1 s per motion (release). Was 50: 0.5 s, over the fuzzer's 1 s timeout when
/// instrumented (an open sliver mesh 5e8 m long, whose gaps jump 0.7-26 mm between steps).
pub(crate) const MAX_CAST_RESUMES: usize = 10;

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
    /// Closest triangle last found per (part, obstacle): warm starts for later gap queries.
    hints: Vec<std::cell::Cell<u32>>,
    /// Last hull query per (part, obstacle, hull): warm starts for [`hull_gap`], one per
    /// convex piece of the object (`pieces` per (part, obstacle)).
    hull_hints: Vec<std::cell::Cell<HullHint>>,
    pieces: usize,
    /// Where the last exact gap walk per (part, obstacle) stopped in the OBB tree.
    fronts: Vec<std::cell::RefCell<WalkFront>>,
    /// Index of each link's first part in `hints` / 2.
    part_offset: Vec<usize>,
}

/// One part's warm starts against one obstacle, carried from query to query.
struct PartSlots<'s> {
    /// The closest triangle last found.
    hint: &'s std::cell::Cell<u32>,
    /// One per hull [`hull_gap`] takes (the obstacle's convex pieces, else its hull).
    hull: &'s [std::cell::Cell<HullHint>],
    front: &'s std::cell::RefCell<WalkFront>,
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
        let table_aabb = table
            .as_ref()
            .map(|t| loose(t.mesh().local_aabb()))
            .unwrap_or(obj_aabb);
        let mut part_offset = Vec::with_capacity(hand.num_links());
        let mut n = 0;
        for l in 0..hand.num_links() {
            part_offset.push(n);
            n += hand.link(l).expect("link").parts().len();
        }
        let hints = (0..2 * n).map(|_| std::cell::Cell::new(u32::MAX)).collect();
        let pieces = object.convex_pieces().len().max(1);
        let hull_hints = (0..2 * n * pieces)
            .map(|_| std::cell::Cell::new(HullHint::default()))
            .collect();
        let fronts = (0..2 * n).map(|_| Default::default()).collect();
        let reach = reach_bounds(hand);
        Ok(Scene {
            hand,
            object,
            table,
            copts,
            reach,
            aabbs: [obj_aabb, table_aabb],
            hints,
            hull_hints,
            pieces,
            fronts,
            part_offset,
        })
    }

    /// Warm starts of part `part` of link `link` against obstacle `obstacle`.
    fn slots(&self, link: usize, part: usize, obstacle: usize) -> PartSlots<'_> {
        let k = 2 * (self.part_offset[link] + part) + obstacle;
        PartSlots {
            hint: &self.hints[k],
            hull: &self.hull_hints[k * self.pieces..(k + 1) * self.pieces],
            front: &self.fronts[k],
        }
    }

    /// The closest triangle of the object last found for part `part` of link `link`
    /// (`u32::MAX`: none yet).
    pub fn closest_triangle(&self, link: usize, part: usize) -> u32 {
        self.slots(link, part, 0).hint.get()
    }

    /// The obstacles in order: (index, mesh, loosened AABB).
    pub fn obstacles(&self) -> impl Iterator<Item = (usize, &GraspObject, &Aabb)> {
        std::iter::once((0, self.object, &self.aabbs[0]))
            .chain(self.table.as_ref().map(|t| (1, t, &self.aabbs[1])))
    }
}

/// The support plane: a thin box just under the object's lowest point along `up`, 2 m wide.
fn support_plane(object: &GraspObject, up: &Vector3<f64>) -> Result<GraspObject, String> {
    let up = up
        .try_normalize(1e-12)
        .ok_or("support plane needs a non-zero up axis")?;
    let low = object
        .vertices()
        .iter()
        .map(|v| v.coords.dot(&up))
        .fold(f64::INFINITY, f64::min);
    let c = object.center_of_gravity().coords;
    let c = c - up * (c.dot(&up) - low) - up * (SUPPORT_PLANE_THICKNESS_M / 2.0);
    let a = if up.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let e1 = (a - up * a.dot(&up)).normalize();
    let e2 = up.cross(&e1);
    let (h, t) = (SUPPORT_PLANE_HALF_EXTENT_M, SUPPORT_PLANE_THICKNESS_M / 2.0);
    let mut v = Vec::with_capacity(8);
    for i in 0..8u32 {
        let s = |bit: u32| if i & bit != 0 { 1.0 } else { -1.0 };
        let p = c + e1 * (s(1) * h) + e2 * (s(2) * h) + up * (s(4) * t);
        v.push([p.x, p.y, p.z]);
    }
    let quads = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    let tris = quads
        .iter()
        .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
        .collect();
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
            // same distance as at any theta (Rz is about that origin); a prismatic joint moves
            // it at most its largest |limit| from where its zero puts it.
            let jk = &ch.joints[k];
            let dh = jk.zero_transform();
            let own = part_radius_about(hand, l, &dh.inverse_transform_point(&Point3::origin()))
                + jk.max_slide_m();
            let mut r = vec![0.0; k + 1];
            let mut acc = own;
            for i in (0..=k).rev() {
                r[i] = acc;
                if i > 0 {
                    let j = &ch.joints[i - 1];
                    let p = &j.dh;
                    acc += (p.a * p.a + p.d * p.d).sqrt() + j.max_slide_m();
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
    pub fn new(
        hand: &HandModel,
        palm: Isometry3<f64>,
        joints: Vec<f64>,
    ) -> Result<Self, HandError> {
        let mut s = HandState {
            palm,
            joints,
            poses: Vec::with_capacity(hand.num_links()),
        };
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

/// Gap (metres) above which the cheap box-separation bound is trusted for advancing, below
/// which the exact (GJK) gap is computed.
const NEAR_M: f64 = 1.0e-3;
/// The exact gap is computed to within this (metres) from above a triangle or BVH node is
/// skipped when it cannot beat the best so far by more (far below the 25 um cast tolerance;
/// it spares the GJK calls of a link lying flat on a finely meshed surface).
pub(crate) const GAP_EPS_M: f64 = 2.0e-6;
/// How far (metres) above the true gap a [`mesh_gap`] result may be.
#[inline]
fn gap_eps(_b: f64) -> f64 {
    GAP_EPS_M
}
/// Above the stop window an exact walk's answer only sets the next step: it may then lie
/// above the true gap by this fraction of its height above the window (or GAP_EPS_M, the
/// larger), which spares the nodes a part far over a finely meshed surface would open. (A
/// true gap within the window still gets GAP_EPS_M alone: an answer above it by more than
/// that puts the true gap above the window.)
const FAR_SLACK_FRACTION: f64 = 0.25;
/// ... for a part whose last walk from the root costed at least this many nodes: where walks
/// are cheap (coarse meshes) the longer run of shorter steps costs more than the slack spares
/// (+3 to +5 % instructions on the suite's tools with the slack on every walk).
const FAR_SLACK_MIN_NODES: usize = 256;
/// How far (metres) above the true gap an exact walk's result `b` may be, for a stop window
/// topping out at `window_m` (`f64::INFINITY`: GAP_EPS_M alone).
#[inline]
pub(crate) fn walk_slack(b: f64, window_m: f64) -> f64 {
    gap_eps(b) + far_extra(b, window_m)
}
/// [`walk_slack`] beyond GAP_EPS_M (0 up to GAP_EPS_M / FAR_SLACK_FRACTION above the window).
#[inline]
fn far_extra(b: f64, window_m: f64) -> f64 {
    (FAR_SLACK_FRACTION * (b - window_m) - GAP_EPS_M).max(0.0)
}
/// In the cheap lower bound, a BVH node whose radius is at most this fraction of its own
/// distance bound is not opened (the bound then errs by at most a factor 2).
const LB_NODE_RATIO: f64 = 0.5;
const EXACT_AXES: usize = 4;

/// The last few triangles a walk of a split tree ([`crate::object::WalkTreeRef::split`]) has
/// tested: the pieces of one long triangle near the part come in a row, and each would rerun
/// the same exact test on the whole triangle.
#[derive(Default)]
struct Tested {
    ring: std::cell::Cell<[u32; TESTED_RING]>,
    next: std::cell::Cell<usize>,
}

const TESTED_RING: usize = 8;

impl Tested {
    /// Has `tri` been recorded (within the ring)?
    #[inline]
    fn seen(&self, tri: u32) -> bool {
        self.ring.get().contains(&(tri + 1))
    }

    /// True the first time `tri` comes (within the ring); records it.
    #[inline]
    fn first(&self, tri: u32) -> bool {
        if self.seen(tri) {
            return false;
        }
        let mut r = self.ring.get();
        let k = self.next.get();
        r[k % TESTED_RING] = tri + 1; // (0: empty slot)
        self.ring.set(r);
        self.next.set(k + 1);
        true
    }
}

/// The next float above `x` (>= 0) as a walk's starting best, so that costs equal to `x` are
/// still taken (parry's walks take only costs below their best); `x` itself when infinite.
#[inline]
fn just_above(x: f64) -> f64 {
    if x.is_finite() && x >= 0.0 {
        f64::from_bits(x.to_bits() + 1)
    } else {
        x
    }
}

/// The values of the last two keys put (a walk's two sibling leaves, whose bounds parry's
/// walk computes before it tests either; the pieces of one triangle, which come in a row).
struct LastTwo<V: Copy>(std::cell::Cell<[(u32, V); 2]>);

impl<V: Copy + Default> LastTwo<V> {
    fn new() -> Self {
        LastTwo(std::cell::Cell::new([(u32::MAX, V::default()); 2]))
    }

    #[inline]
    fn put(&self, key: u32, v: V) {
        let [a, _] = self.0.get();
        self.0.set([(key, v), a]);
    }

    #[inline]
    fn get(&self, key: u32) -> Option<V> {
        self.0
            .get()
            .iter()
            .find(|(k, _)| *k == key)
            .map(|&(_, v)| v)
    }
}

/// How far the triangle lies beyond the plane `u . x = h` along unit `u` (negative when it
/// crosses it): with the part in `u . x <= h`, a lower bound on their distance.
#[inline]
fn beyond(t: &parry3d_f64::shape::Triangle, u: &Vector3<f64>, h: f64) -> f64 {
    t.a.coords
        .dot(u)
        .min(t.b.coords.dot(u))
        .min(t.c.coords.dot(u))
        - h
}

/// Distance (metres) between a convex part at `pose` and an obstacle mesh (0 when they
/// overlap), by a best-first walk of the mesh's BVH.
///
/// Bounds: for every node, the larger of the box-to-box distance (world axes, as parry's own
/// composite distance) and the separation along the part's own box axes (its oriented local
/// AABB against the node's box); for every triangle the same separation before GJK. parry's
/// composite distance bounds nodes by the part's world AABB only, which for a rotated finger
/// link admits hundreds of triangles near the surface; this visits a few dozen.
/// `exact = false` skips GJK and returns the smallest triangle separation: a cheap lower bound
/// on the gap, tight for box-like links. `hint` carries the last closest triangle between
/// calls (warm start).
fn mesh_gap(
    obs: &GraspObject,
    shape: &dyn Shape,
    pose: &Isometry3<f64>,
    hint: &mut u32,
    exact: bool,
) -> f64 {
    mesh_gap_of(obs, &part_geom(shape, pose), pose, hint, exact)
}

fn part_geom<'a>(shape: &'a dyn Shape, pose: &Isometry3<f64>) -> PartGeom<'a> {
    PartGeom {
        shape: Some(shape),
        support: shape.as_support_map(),
        local: shape.compute_local_aabb(),
        world: shape.compute_aabb(pose),
        faces: &[],
    }
}

/// What [`mesh_gap`] needs of a convex part: its support map (or the shape, for parry's
/// distance), its box in its own frame and in the object's.
struct PartGeom<'a> {
    shape: Option<&'a dyn Shape>,
    support: Option<&'a dyn parry3d_f64::shape::SupportMap>,
    local: Aabb,
    world: Aabb,
    /// The part's face planes off its box's axes ([`LinkPart::face_planes`], its own frame).
    faces: &'a [(Vector3<f64>, f64)],
}

/// A convex part at a few poses along its path (given relative to the first), as one GJK
/// support map: the convex hull of the copies, which holds the chords between them.
struct ChordHull<'a> {
    sm: &'a dyn parry3d_f64::shape::SupportMap,
    rel: &'a [Isometry3<f64>],
}

impl parry3d_f64::shape::SupportMap for ChordHull<'_> {
    fn local_support_point(&self, dir: &Vector3<f64>) -> Point3<f64> {
        let mut best = (f64::NEG_INFINITY, Point3::origin());
        for r in self.rel {
            let p = r * self
                .sm
                .local_support_point(&r.inverse_transform_vector(dir));
            let h = p.coords.dot(dir);
            if h > best.0 {
                best = (h, p);
            }
        }
        best.1
    }
}

/// Exact walks of one turn or chain-path cast before it also tries [`arc_clear`] (shorter
/// casts are unchanged, bit for bit).
const ARC_AFTER_EXACT: usize = 4;
/// Most chords [`arc_clear`] splits an arc into.
const ARC_MAX_CHORDS: usize = 8;

/// Is the part clear of the obstacle by more than `floor` (metres) all along its turn or
/// chain path `motion` from `t` to `t + span`? Cut the span into `n` chords: each point's path
/// strays from its chord by at most the sagitta, `2 lever sin^2(a / (4 n))` for a turn by `a`
/// (points on circles of radius <= the lever), `accel (span / n)^2 / 8` for a path whose
/// points accelerate by at most `accel`. So the swept part lies within that of the hull of
/// the part at the chords' ends, whose exact gap (one walk, [`mesh_gap_of`]) then bounds the
/// gap along the whole path from below. `n` is the fewest chords (up to [`ARC_MAX_CHORDS`])
/// whose sagitta is within `sag_max`. Where a plain step moves the fastest point by the gap's
/// excess, this spans a path whose chords stay clear: far longer for a part moving along the
/// surface rather than toward it. `false` also for motions without a bound.
#[allow(clippy::too_many_arguments)]
fn arc_clear(
    obs: &GraspObject,
    shape: &dyn Shape,
    pose0: &Isometry3<f64>,
    motion: &Motion,
    t: f64,
    span: f64,
    floor: f64,
    sag_max: f64,
    hint: u32,
) -> bool {
    let Some(sm) = shape.as_support_map() else {
        return false;
    };
    // How far a point's path strays from its chords when the span is cut into n.
    let sag = |n: usize| match *motion {
        Motion::Rotate { rate, lever, .. } => {
            2.0 * lever * ((rate * span).abs() / (4.0 * n as f64)).sin().powi(2)
        }
        Motion::Path { accel, .. } => accel * (span / n as f64).powi(2) / 8.0,
        _ => f64::INFINITY,
    };
    let Some(n) = (1..=ARC_MAX_CHORDS).find(|&n| sag(n) <= sag_max) else {
        return false;
    };
    let pose = motion.pose(pose0, t);
    let inv = pose.inverse();
    let mut rel = [Isometry3::identity(); ARC_MAX_CHORDS + 1];
    let (local0, mut world) = (shape.compute_local_aabb(), shape.compute_aabb(&pose));
    let mut local = local0;
    for (k, r) in rel.iter_mut().enumerate().take(n + 1).skip(1) {
        let pk = motion.pose(pose0, t + span * k as f64 / n as f64);
        *r = inv * pk;
        local.merge(&local0.transform_by(r));
        world.merge(&shape.compute_aabb(&pk));
    }
    let chord = ChordHull {
        sm,
        rel: &rel[..n + 1],
    };
    let part = PartGeom {
        shape: None,
        support: Some(&chord),
        local,
        world,
        faces: &[],
    };
    let mut h = hint;
    let g = mesh_gap_of(obs, &part, &pose, &mut h, true);
    g - gap_eps(g) - sag(n) >= floor
}

fn mesh_gap_of(
    obs: &GraspObject,
    part: &PartGeom,
    pose: &Isometry3<f64>,
    hint: &mut u32,
    exact: bool,
) -> f64 {
    mesh_gap_walk(obs, part, pose, hint, exact, None, None, f64::INFINITY)
}

/// The exact gap ([`mesh_gap`]), resuming the part's last walk from where it stopped (tests
/// compare it with parry's distance): at most [`walk_slack`]`(result, window_m)` above the
/// true gap. `faces`: the part's [`LinkPart::face_planes`] (or none).
#[allow(clippy::too_many_arguments)]
pub(crate) fn mesh_gap_from(
    obs: &GraspObject,
    shape: &dyn Shape,
    faces: &[(Vector3<f64>, f64)],
    pose: &Isometry3<f64>,
    hint: &mut u32,
    front: &mut WalkFront,
    window_m: f64,
) -> f64 {
    mesh_gap_walk(
        obs,
        &PartGeom {
            faces,
            ..part_geom(shape, pose)
        },
        pose,
        hint,
        true,
        None,
        Some(front),
        window_m,
    )
}

/// Past this displacement bound (metres) from its last walk a part's cast takes the cheap
/// bound's walk again rather than the walk resumed from its front (which then costs most of
/// the cut's nodes again).
const FRONT_RESUME_M: f64 = 3.0e-3;

/// Where a part's last exact walk over an OBB tree stopped: the cut of the tree into the nodes
/// it costed but did not open, each with a lower bound (metres, plus GAP_EPS_M) on the gap of
/// every leaf below it for the part at `pose`, the last walk's pose. No part point moves
/// farther than [`displacement_bound`], so at a later pose a node's bound less that
/// displacement still bounds its leaves: a node for which that cannot beat the best stays
/// closed, uncosted (its bound lowered by the displacement); the others are costed again (and
/// opened where they now can beat it). The cut holds every leaf once, so the walk still sees
/// every triangle it cannot rule out.
#[derive(Default)]
pub(crate) struct WalkFront {
    pose: Option<Isometry3<f64>>,
    cut: Vec<(u32, f64)>,
    /// (the next cut's buffer)
    next: Vec<(u32, f64)>,
    /// Nodes costed by the walk from the root that made the cut, and by the last walk.
    root_costs: usize,
    last_costs: usize,
    /// Walks resumed from the cut since the walk from the root that made it.
    pub(crate) resumes: usize,
}

impl WalkFront {
    /// The displacement bound from the last walk's pose to `pose`, `None` when the next walk
    /// starts from the root: no cut yet, or the last walk costed more nodes than the walk from
    /// the root that made the cut (the cut has grown too fine).
    fn moved(&self, local: &Aabb, pose: &Isometry3<f64>) -> Option<f64> {
        let p0 = self
            .pose
            .filter(|_| !self.cut.is_empty() && self.last_costs <= self.root_costs)?;
        Some(displacement_bound(local, &p0, pose)).filter(|m| !m.is_nan())
    }

    /// [`ObbTree::find_best`] at `pose`, from the cut (from the root without one); the new cut
    /// replaces the old.
    fn find_best(
        &mut self,
        tree: &crate::object::ObbTree,
        local: &Aabb,
        pose: &Isometry3<f64>,
        start: f64,
        node_cost: impl Fn(&crate::object::ObbNode, f64) -> f64,
        leaf_cost: impl Fn(u32, f64) -> Option<f64>,
    ) -> Option<(u32, f64)> {
        let moved = self.moved(local, pose);
        self.pose = Some(*pose);
        let costs = std::cell::Cell::new(0usize);
        let node_cost = |node: &crate::object::ObbNode, best: f64| {
            costs.set(costs.get() + 1);
            node_cost(node, best)
        };
        // (a node skipped for a piece already tested is costed again next time)
        let kept = |s: f64| if s == f64::MAX { f64::NEG_INFINITY } else { s };
        let Some(moved) = moved else {
            self.cut.clear();
            let cut = &mut self.cut;
            let found = tree.find_best_cut(0, start, node_cost, leaf_cost, |n, s| {
                cut.push((n, kept(s)))
            });
            (self.root_costs, self.last_costs, self.resumes) = (costs.get(), 0, 0);
            return found;
        };
        let mut next = std::mem::take(&mut self.next);
        next.clear();
        let (mut best, mut found) = (start, None);
        for &(n, bound) in &self.cut {
            let bound = bound - moved;
            if bound >= best {
                next.push((n, bound));
                continue;
            }
            let node = tree.node(n);
            let s = node_cost(node, best);
            if !(s < best) || s == f64::MAX {
                next.push((n, kept(s)));
                continue;
            }
            let hit = match node.leaf() {
                Some(leaf) => {
                    next.push((n, kept(s)));
                    leaf_cost(leaf, best)
                        .filter(|&v| v < best)
                        .map(|v| (leaf, v))
                }
                None => tree.find_best_cut(n, best, node_cost, &leaf_cost, |c, s| {
                    next.push((c, kept(s)))
                }),
            };
            if let Some(h) = hit {
                (best, found) = (h.1, Some(h));
            }
        }
        self.next = std::mem::replace(&mut self.cut, next);
        self.last_costs = costs.get();
        self.resumes += 1;
        found
    }
}

/// Bound (metres) on how far any point of a part in box `local` (its own frame) moves from pose
/// `a` to pose `b`: its box centre's travel plus the turn's chord at the box's half diagonal
/// (a little over, for rounding).
fn displacement_bound(local: &Aabb, a: &Isometry3<f64>, b: &Isometry3<f64>) -> f64 {
    let c = local.center();
    let turn = (a.rotation.inverse() * b.rotation).angle();
    let d = (a * c - b * c).norm() + 2.0 * (0.5 * turn).sin() * local.half_extents().norm();
    d * (1.0 + 1e-9) + 1e-12
}

/// [`mesh_gap_of`]; with `below: Some(l)` (exact walks only) it answers only whether the gap
/// walk's result lies below `l`: the walk starts with `l` as its best (nothing that cannot
/// beat it is opened) and stops at the first triangle that does, returning its gap (else `l`).
/// An exact walk's result is at most [`walk_slack`]`(result, window_m)` above the true gap.
#[allow(clippy::too_many_arguments)]
fn mesh_gap_walk(
    obs: &GraspObject,
    part: &PartGeom,
    pose: &Isometry3<f64>,
    hint: &mut u32,
    exact: bool,
    below: Option<f64>,
    front: Option<&mut WalkFront>,
    window_m: f64,
) -> f64 {
    let mesh = obs.mesh();
    // (the bounds and decisions take the split tree: its pieces' boxes are tight)
    let tree = if exact && below.is_none() {
        obs.exact_walk_tree()
    } else {
        obs.walk_tree()
    };
    let aabb = part.world;
    let (shift, margin) = (-aabb.center().coords, aabb.half_extents());
    let inv = pose.inverse();
    let rot = inv.rotation.to_rotation_matrix().into_inner();
    let local = part.local;
    let id = Isometry3::identity();
    let support = part.support;
    let axis: std::cell::Cell<Option<(Vector3<f64>, f64)>> = std::cell::Cell::new(None);
    let ring = std::cell::Cell::new(([(Vector3::zeros(), 0.0); EXACT_AXES], 0usize));
    let tr = inv.translation.vector;
    // A closest pair's direction u, with the part in u . x <= h: a separating axis for the
    // next triangles (the best pair's as `axis`, the last few in the ring).
    let keep = |u: Vector3<f64>, h: f64, closest: bool| {
        if closest {
            axis.set(Some((u, h)));
        }
        let mut r = ring.get();
        r.0[r.1 % EXACT_AXES] = (u, h);
        r.1 += 1;
        ring.set(r);
    };
    // A triangle's separation from the part's own box, along its axes (>= 0).
    let box_sep = |t: &parry3d_f64::shape::Triangle| -> f64 {
        let v = [
            rot * t.a.coords + tr,
            rot * t.b.coords + tr,
            rot * t.c.coords + tr,
        ];
        let mut sep: f64 = 0.0;
        for a in 0..3 {
            let (lo, hi) = (
                v[0][a].min(v[1][a]).min(v[2][a]),
                v[0][a].max(v[1][a]).max(v[2][a]),
            );
            sep = sep.max(lo - local.maxs[a]).max(local.mins[a] - hi);
        }
        sep
    };
    // The part's face planes off its box's axes (object frame) that face the closest pair's
    // direction (the warm start's, when the walk first needs them; none without one): where
    // a link tapers, as a fingertip does, its box's
    // corners stand millimetres off it, and every node within that of the box would be
    // opened. (Turned away from the object, a face rarely separates anything near it.)
    let faces = std::cell::OnceCell::new();
    let faces = || {
        faces.get_or_init(|| {
            let mut out = PartFaces::default();
            // (only `mesh_gap_from`, an exact walk with no limit, passes faces)
            if let Some((u, _)) = axis.get() {
                for &(n, h) in part.faces {
                    let w = pose.rotation * n;
                    if out.len < PART_FACES && w.dot(&u) >= PART_FACE_MIN_COS {
                        out.planes[out.len] = (w, h + w.dot(&pose.translation.vector));
                        out.len += 1;
                    }
                }
            }
            out
        })
    };
    // A triangle's cheap bound (no support query): that separation and the kept closest-pair
    // directions.
    let tri_bound = |tri: u32, best: f64| -> f64 {
        let t = mesh.triangle(tri);
        let mut sep = box_sep(&t);
        if let Some((u, h)) = axis.get() {
            sep = sep.max(beyond(&t, &u, h));
        }
        let r = ring.get();
        for &(u, h) in &r.0[..r.1.min(EXACT_AXES)] {
            sep = sep.max(beyond(&t, &u, h));
        }
        // (the faces only until one rules the triangle out)
        for &(u, h) in faces().planes() {
            if sep >= best {
                break;
            }
            sep = sep.max(beyond(&t, &u, h));
        }
        sep
    };
    let tri_cost = |tri: u32, best: f64| -> Option<f64> {
        let t = mesh.triangle(tri);
        let sep = box_sep(&t);
        if !exact {
            return Some(sep);
        }
        if sep + gap_eps(best) >= best {
            return None;
        }
        // One more separating axis: the direction of the closest pair found so far (the part
        // lies below its own supporting plane there), which spares GJK on the neighbours of
        // the closest triangle that cannot beat it.
        if let Some((u, h)) = axis.get() {
            if beyond(&t, &u, h) + gap_eps(best) >= best {
                return None;
            }
        }
        let r = ring.get();
        for &(u, h) in &r.0[..r.1.min(EXACT_AXES)] {
            if beyond(&t, &u, h) >= best {
                return None;
            }
        }
        match support {
            // GJK started along the triangle's normal toward the part (the closest direction
            // of a part lying over a surface), not parry's default centre-to-centre axis.
            Some(sm) => {
                let (area, dir) = normal_toward(&t, pose);
                // The triangle's plane first: with the part wholly on one side, its support
                // toward the plane bounds the distance from below (over the three vertices:
                // sound whatever the normal's rounding), and is the distance when it projects
                // into the triangle (then no GJK: a link over a face). Differences first, for
                // objects far from the origin; slivers (normal ill-defined) take GJK.
                let span = (t.b - t.a)
                    .norm_squared()
                    .max((t.c - t.b).norm_squared())
                    .max((t.a - t.c).norm_squared());
                if area.norm() > 1e-6 * span {
                    let u = dir.into_inner();
                    let p = pose * sm.local_support_point(&pose.inverse_transform_vector(&u));
                    let s = u
                        .dot(&(t.a - p))
                        .min(u.dot(&(t.b - p)))
                        .min(u.dot(&(t.c - p)));
                    if s > 0.0 {
                        if s + gap_eps(best) >= best {
                            return None;
                        }
                        let q = p + u * s;
                        let inside = [(t.a, t.b), (t.b, t.c), (t.c, t.a)]
                            .iter()
                            .all(|(e0, e1)| (e1 - e0).cross(&(q - e0)).dot(&area) >= 0.0);
                        if inside {
                            keep(u, u.dot(&p.coords), s < best);
                            return Some(s);
                        }
                    }
                }
                match closest_pair_plane(&t, sm, pose, &dir) {
                    Some((d, plane)) => {
                        if let Some((u, h)) = plane {
                            keep(u, h, d < best);
                        }
                        Some(d)
                    }
                    None => Some(0.0),
                }
            }
            None => parry3d_f64::query::distance(&id, &t, pose, part.shape?).ok(),
        }
    };
    let node_bound = |node: &parry3d_f64::partitioning::BvhNode, best: f64| -> (f64, f64) {
        let msum = Aabb {
            mins: node.mins() + shift - margin,
            maxs: node.maxs() + shift + margin,
        };
        let box_d = msum.distance_to_origin();
        let (c, h) = (
            (node.mins() + node.maxs().coords) * 0.5,
            (node.maxs() - node.mins()) * 0.5,
        );
        if box_d >= best {
            return (box_d, h.norm());
        }
        let cl = rot * c.coords + tr;
        let mut sep: f64 = box_d;
        if let Some((u, hu)) = axis.get() {
            sep = sep
                .max(u.dot(&c.coords) - (u.x.abs() * h.x + u.y.abs() * h.y + u.z.abs() * h.z) - hu);
        }
        for a in 0..3 {
            let e = rot[(a, 0)].abs() * h.x + rot[(a, 1)].abs() * h.y + rot[(a, 2)].abs() * h.z;
            sep = sep
                .max(cl[a] - e - local.maxs[a])
                .max(local.mins[a] - cl[a] - e);
        }
        (sep, h.norm())
    };
    if !exact {
        // Lower bound only: nearest child first (parry's ordered walk, so the bound drops
        // early and prunes the rest), and a node small next to its own bound stands for its
        // subtree (its bound is within a factor 1 + 2 * LB_NODE_RATIO of the subtree's minimum).
        let start = if (*hint as usize) < mesh.indices().len() {
            tri_cost(*hint, f64::MAX).unwrap_or(f64::MAX)
        } else {
            f64::MAX
        };
        if start <= 0.0 {
            return 0.0;
        }
        let stand = std::cell::Cell::new(f64::MAX);
        // A piece's box bounds its part of the triangle, and the pieces cover it: the larger
        // of the box's bound and the whole triangle's separation stands for the piece (a long
        // strip's own separation from a link across it is far below its gap). The two
        // sibling leaves' box bounds are kept for their tests, as in `mesh_toi`.
        let piece_bounds = LastTwo::<f64>::new();
        let found = tree.bvh.find_best(
            start,
            |node, best| {
                let best = best.min(stand.get());
                let (b, r) = node_bound(node, best);
                if b >= best {
                    return f64::MAX;
                }
                match node.leaf_data() {
                    Some(leaf) if tree.is_piece(leaf) => piece_bounds.put(leaf, b),
                    Some(_) => {}
                    None if r <= LB_NODE_RATIO * b => {
                        stand.set(b);
                        return f64::MAX;
                    }
                    None => {}
                }
                b
            },
            |leaf, best| {
                let sep = tri_cost(tree.triangle(leaf), best.min(stand.get()))?;
                if !tree.is_piece(leaf) {
                    return Some(sep);
                }
                Some(piece_bounds.get(leaf).map_or(sep, |b| sep.max(b)))
            },
        );
        let best = found.map_or(start, |(_, d)| d).min(stand.get());
        return best.max(0.0);
    }
    if let Some(limit) = below {
        let found = std::cell::Cell::new(None);
        // From just above the limit: the walk skips what cannot beat its best by gap_eps,
        // i.e. bounds >= the distance asked, and from the limit itself it skipped bounds equal
        // to it, every bound of 0 for a distance of 0: a part overlapping the mesh was never
        // within 0.
        tree.bvh.find_best(
            just_above(limit),
            |node, best| {
                if found.get().is_some() {
                    return f64::MAX; // decided: unwind
                }
                node_bound(node, best).0 + gap_eps(best)
            },
            |leaf, best| {
                let tri = tree.triangle(leaf);
                let d = tri_cost(tri, best).filter(|&d| d < limit)?;
                found.set(Some((tri, d)));
                Some(d)
            },
        );
        return match found.get() {
            Some((tri, d)) => {
                *hint = tri;
                d
            }
            None => limit,
        };
    }
    // Warm start: the previous closest triangle bounds the search from the first node.
    let start = if (*hint as usize) < mesh.indices().len() {
        tri_cost(*hint, f64::MAX).unwrap_or(f64::MAX)
    } else {
        f64::MAX
    };
    if start <= 0.0 {
        return 0.0;
    }
    // Nodes and triangles that cannot beat the best by gap_eps(best) are skipped: the result b
    // is at most gap_eps(b) above the true gap (callers subtract it for a safe lower bound).
    // Above the window the walk ranks a triangle at gap d by d - far_extra(d) (increasing in
    // d), so what cannot beat the best by walk_slack(best) is skipped: the cut keeps its
    // nodes' bounds plus GAP_EPS_M alone, valid for any later walk's window.
    // Leaves rank by their triangle's cheap bound, sibling against sibling (see mesh_toi).
    // (A piece's box bounds its part of the triangle: the larger of the two counts. A
    // triangle already tested through another piece cannot beat the best again.)
    let rank = |d: f64| d - far_extra(d, window_m);
    let tested = Tested::default();
    if tree.split() && (*hint as usize) < mesh.indices().len() {
        tested.first(*hint);
    }
    // (the best's gap itself, for the answer)
    let best_gap = std::cell::Cell::new(start);
    let leaf_test = |leaf: u32, best: f64| {
        let tri = tree.triangle(leaf);
        let d = (!tree.is_piece(leaf) || tested.first(tri))
            .then(|| tri_cost(tri, best))
            .flatten()?;
        let r = rank(d);
        if r < best {
            best_gap.set(d);
        }
        Some(r)
    };
    // Every mesh has the OBB tree (`exact_walk_tree`); without one it has no triangle either.
    let Some(obb) = tree.obb else {
        return start;
    };
    // An oriented box against the part: the world boxes' distance, the separations
    // along the part's box axes and along the node's axes (the two boxes' face axes),
    // and the closest pair's plane.
    let (pc, ph) = (pose * local.center(), local.half_extents());
    let obb_bound = |o: &crate::object::Obb, best: f64| -> f64 {
        let e = o.aabb_half_extents();
        let g = (o.c + shift).abs() - e - margin;
        let box_d = g.sup(&Vector3::zeros()).norm();
        if box_d >= best {
            return box_d;
        }
        // m[(k, j)]: the part's axis k along the node's axis j
        let m = rot * o.axes.transpose();
        let cl = rot * o.c + tr;
        let mut sep = box_d;
        for k in 0..3 {
            let e = m[(k, 0)].abs() * o.h.x + m[(k, 1)].abs() * o.h.y + m[(k, 2)].abs() * o.h.z;
            sep = sep
                .max(cl[k] - e - local.maxs[k])
                .max(local.mins[k] - cl[k] - e);
        }
        let d = o.axes * (o.c - pc.coords);
        for j in 0..3 {
            let e = m[(0, j)].abs() * ph.x + m[(1, j)].abs() * ph.y + m[(2, j)].abs() * ph.z;
            sep = sep.max(d[j].abs() - o.h[j] - e);
        }
        if let Some((u, hu)) = axis.get() {
            sep = sep.max(o.min_along(&u) - hu);
        }
        for &(u, hu) in faces().planes() {
            if sep >= best {
                break;
            }
            sep = sep.max(o.min_along(&u) - hu);
        }
        sep
    };
    // A node's rank from its box's bound, a leaf's from its triangle's.
    let node_cost = |node: &crate::object::ObbNode, best: f64| -> f64 {
        match node.leaf() {
            Some(leaf) if tree.is_piece(leaf) => {
                let tri = tree.triangle(leaf);
                if tested.seen(tri) {
                    return f64::MAX;
                }
                // (the bounds may stop once they reach best - gap_eps: that skips the node)
                let b = best - gap_eps(best);
                tri_bound(tri, b).max(obb_bound(&node.obb, b)) + gap_eps(best)
            }
            Some(leaf) => tri_bound(tree.triangle(leaf), best - gap_eps(best)) + gap_eps(best),
            None => obb_bound(&node.obb, best - gap_eps(best)) + gap_eps(best),
        }
    };
    let best = match front {
        Some(f) => f.find_best(obb, &local, pose, rank(start), node_cost, leaf_test),
        None => obb.find_best(rank(start), node_cost, leaf_test),
    };
    match best {
        Some((leaf, _)) => {
            *hint = tree.triangle(leaf);
            best_gap.get()
        }
        None => start,
    }
}

/// Face planes [`mesh_gap_walk`] takes of a part: at most this many, ...
const PART_FACES: usize = 16;
/// ... facing within 60 degrees of the walk's closest pair's direction.
const PART_FACE_MIN_COS: f64 = 0.5;

/// A walk's face planes of the part, in the object frame: (unit n, h), the part in
/// `n . x <= h`.
#[derive(Default)]
struct PartFaces {
    planes: [(Vector3<f64>, f64); PART_FACES],
    len: usize,
}

impl PartFaces {
    fn planes(&self) -> &[(Vector3<f64>, f64)] {
        &self.planes[..self.len]
    }
}

/// The obstacle's convex hull as a GJK support map.
struct HullSupport<'h> {
    hull: &'h ConvexHull,
}

impl parry3d_f64::shape::SupportMap for HullSupport<'_> {
    fn local_support_point(&self, dir: &Vector3<f64>) -> Point3<f64> {
        self.hull.points()[self.hull.support(dir) as usize]
    }
}

/// Lower bound (metres; `-inf` without a hull or a support map) on the gap between a convex
/// part at `pose` and the obstacle: the part's separation from the obstacle's convex hull
/// along the direction GJK converges to (valid whatever GJK returns: any direction's
/// separation bounds the gap from below). One GJK on two small graphs against a BVH walk of
/// ~100 nodes; equal to the gap up to rounding for convex obstacles, 0 where the part is in
/// a concavity of the hull (callers then fall back to the mesh).
///
/// Over an object of convex pieces ([`GraspObject::convex_pieces`]) the bound is the least
/// over the pieces' hulls (the mesh lies in their union), with that piece's closest pair:
/// where that piece is convex it is the gap, deep inside the whole hull too. `slots`: one
/// warm start per piece (else one for the hull).
pub(crate) fn hull_gap(
    obs: &GraspObject,
    shape: &dyn Shape,
    local: &Aabb,
    pose: &Isometry3<f64>,
    slots: &[std::cell::Cell<HullHint>],
) -> HullGap {
    let none = HullGap {
        lower: f64::NEG_INFINITY,
        closest: None,
    };
    let Some(sm) = shape.as_support_map() else {
        return none;
    };
    let pieces = obs.convex_pieces();
    if pieces.is_empty() || slots.len() < pieces.len() {
        return match (obs.convex_hull(), slots.first()) {
            (Some(hull), Some(slot)) => hull_gap_of(obs, hull, shape, sm, pose, slot),
            _ => none,
        };
    }
    // The pieces in the order of a cheap bound, the part's bounding sphere against each
    // piece's box; a piece whose cheap bound is not below the least so far cannot lower it
    // (its gap is at least that bound), so it and the rest are skipped. (`local`: the part's
    // own box)
    let (centre, radius) = (pose * local.center(), local.half_extents().norm());
    let mut order = [(0.0f64, 0usize); crate::object::PIECES_MAX];
    for (k, hull) in pieces.iter().enumerate() {
        order[k] = (
            hull.aabb().distance_to_local_point(&centre, true) - radius,
            k,
        );
    }
    let order = &mut order[..pieces.len()];
    order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let mut best: Option<HullGap> = None;
    for &(cheap, k) in order.iter() {
        if best.is_some_and(|b| cheap - HULL_SLACK_M >= b.lower) {
            break;
        }
        // (a NaN bound is no bound; of equal bounds, the first)
        let g = Some(hull_gap_of(obs, &pieces[k], shape, sm, pose, &slots[k]))
            .filter(|g| !g.lower.is_nan())
            .unwrap_or(none);
        if best.map_or(true, |b| g.lower < b.lower) {
            best = Some(g);
        }
    }
    best.unwrap_or(none)
}

/// [`hull_gap`] against one convex hull.
fn hull_gap_of(
    obs: &GraspObject,
    hull: &ConvexHull,
    shape: &dyn Shape,
    sm: &dyn parry3d_f64::shape::SupportMap,
    pose: &Isometry3<f64>,
    slot: &std::cell::Cell<HullHint>,
) -> HullGap {
    use parry3d_f64::query::gjk::{CSOPoint, VoronoiSimplex};
    let hint = slot.get();
    let hs = HullSupport { hull };
    // Start along the last separating direction of this part, else from the object's centre.
    let dir = nalgebra::Unit::try_new(Vector3::from(hint.dir), 1e-12).unwrap_or_else(|| {
        let c = pose * shape.compute_local_aabb().center();
        nalgebra::Unit::try_new(c - obs.center_of_gravity(), 1e-12).unwrap_or(Vector3::z_axis())
    });
    // GJK on (hull - part): every support point gives the separation along its direction, a
    // lower bound; stop once the upper bound (distance to the simplex) is within tolerance.
    let mut simplex = VoronoiSimplex::new();
    let (mut lower, mut best_dir) = (f64::NEG_INFINITY, dir.into_inner());
    // The last query's final simplex, its part points carried to the new pose: still points
    // of the difference set, and usually next to its closest point, so GJK starts converged
    // (one support query to confirm). Cold: one support point along `dir`.
    let warm = |k: usize| {
        CSOPoint::new(
            Point3::from(hint.hull[k]),
            pose * Point3::from(hint.part[k]),
        )
    };
    if hint.n == 0 {
        let p0 = CSOPoint::from_shapes(pose, &hs, sm, &dir);
        lower = -dir.dot(&p0.point.coords);
        simplex.reset(p0);
    } else {
        simplex.reset(warm(0));
        for k in 1..hint.n.min(3) as usize {
            simplex.add_point(warm(k));
        }
    }
    // The reduced simplex's closest pair: a hull point and a part point.
    let pair = |simplex: &VoronoiSimplex| {
        let (mut ph, mut pp) = (Vector3::zeros(), Vector3::zeros());
        for i in 0..=simplex.dimension() {
            let (w, q) = (simplex.proj_coord(i), simplex.point(i));
            ph += q.orig1.coords * w;
            pp += q.orig2.coords * w;
        }
        (Point3::from(ph), Point3::from(pp))
    };
    let mut closest = None;
    for _ in 0..HULL_GJK_MAX_ITERATIONS {
        let proj = simplex.project_origin_and_reduce();
        let upper = proj.coords.norm();
        if simplex.dimension() == 3 {
            break; // the origin is in the simplex: overlapping hulls, no bound
        }
        let Some(d) = nalgebra::Unit::try_new(-proj.coords, 1e-15) else {
            break;
        };
        let p = CSOPoint::from_shapes(pose, &hs, sm, &d);
        let sep = -d.dot(&p.point.coords);
        if sep > lower {
            (lower, best_dir) = (sep, d.into_inner());
        }
        if upper - lower <= HULL_GJK_REL_TOL * upper + HULL_GJK_ABS_TOL_M {
            closest = Some(pair(&simplex));
            break;
        }
        if !simplex.add_point(p) {
            // No new support point: converged as far as GJK goes (the simplex is unchanged).
            closest = Some(pair(&simplex));
            break;
        }
    }
    let mut next = HullHint {
        dir: best_dir.into(),
        ..Default::default()
    };
    let inv = pose.inverse();
    for k in 0..=simplex.dimension().min(2) {
        let p = simplex.point(k);
        next.hull[k] = p.orig1.coords.into();
        next.part[k] = (inv * p.orig2).coords.into();
        next.n = k as u8 + 1;
    }
    slot.set(next);
    HullGap {
        lower: lower - HULL_SLACK_M,
        closest,
    }
}

/// What [`hull_gap`] found: the lower bound (metres) and, once GJK converged, its closest
/// pair (hull point, part point; object frame), whose distance is within the GJK tolerance
/// of the bound.
#[derive(Clone, Copy, Debug)]
pub(crate) struct HullGap {
    pub lower: f64,
    pub closest: Option<(Point3<f64>, Point3<f64>)>,
}

/// The mesh gap from a converged hull query, when the hull's closest point lies on the mesh
/// (any convex region of the object): an upper bound, the pair's distance plus the hull
/// point's distance to the surface, and the surface triangle (a warm start for the mesh
/// walks). `None` when it is not within [`GAP_EPS_M`] of the lower bound: then the mesh
/// walk decides, as for a non-convex object.
pub(crate) fn hull_upper(obs: &GraspObject, hg: &HullGap) -> Option<(f64, u32)> {
    let (ph, pp) = hg.closest?;
    if hg.lower <= 0.0 {
        return None;
    }
    // Only a mesh point within `slack` of the hull's closest point can give the bound: a walk
    // that opens nothing farther (parry's projection walks its own tree to the closest
    // triangle wherever it is: 110 k instructions a call on a mesh of long strips).
    let hull_pair = (pp - ph).norm();
    let slack = GAP_EPS_M + hg.lower - hull_pair;
    let (d, tri) = mesh_point_within(obs, &ph, slack)?;
    let upper = hull_pair + d;
    (upper - hg.lower <= GAP_EPS_M).then_some((upper, tri))
}

/// The mesh's closest point to `p` (object frame) if it lies within `dist_m`: its distance
/// and triangle (of equally close ones, the first the walk meets), by a walk of
/// [`GraspObject::walk_tree`].
pub(crate) fn mesh_point_within(
    obs: &GraspObject,
    p: &Point3<f64>,
    dist_m: f64,
) -> Option<(f64, u32)> {
    use parry3d_f64::query::PointQuery;
    if !(dist_m >= 0.0) {
        return None;
    }
    let (mesh, tree) = (obs.mesh(), obs.walk_tree());
    // (a point exactly at dist_m counts)
    let limit = just_above(dist_m);
    tree.bvh
        .find_best(
            limit,
            |node, _| {
                Aabb {
                    mins: node.mins(),
                    maxs: node.maxs(),
                }
                .distance_to_local_point(p, true)
            },
            |leaf, _| {
                let tri = tree.triangle(leaf);
                Some(mesh.triangle(tri).distance_to_local_point(p, true))
            },
        )
        .map(|(leaf, d)| (d, tree.triangle(leaf)))
}

/// Warm start of [`hull_gap`] for one (part, obstacle), from its last query: the best
/// separating direction (object frame) and the final simplex's `n` points, each as a hull
/// point (object frame) and a part point (part frame).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct HullHint {
    dir: [f64; 3],
    hull: [[f64; 3]; 3],
    part: [[f64; 3]; 3],
    n: u8,
}

/// GJK stops when its distance bounds agree to this fraction plus [`HULL_GJK_ABS_TOL_M`]:
/// the bound then errs low by at most that much, which shortens a step by as much.
const HULL_GJK_REL_TOL: f64 = 1e-2;
const HULL_GJK_ABS_TOL_M: f64 = 0.5e-6;
const HULL_GJK_MAX_ITERATIONS: usize = 32;

/// Entry and exit (in `[0, s_max]`) of `s` with `lo <= s * rate <= hi`: the motion range over
/// which two intervals on one axis overlap (`None` when they never do).
#[inline]
fn slab(lo: f64, hi: f64, rate: f64, s_max: f64) -> Option<(f64, f64)> {
    let (a, b) = if rate == 0.0 {
        if lo <= 0.0 && hi >= 0.0 {
            return Some((0.0, s_max));
        }
        return None;
    } else if rate > 0.0 {
        (lo / rate, hi / rate)
    } else {
        (hi / rate, lo / rate)
    };
    let (a, b) = (a.max(0.0), b.min(s_max));
    (a <= b).then_some((a, b))
}

/// A triangle dilated by the cube of half side `c` (object axes), as a GJK support map: it
/// holds every point within `c` of the triangle and lies within `sqrt(3) c` of it.
struct CubeDilated<'t> {
    tri: &'t parry3d_f64::shape::Triangle,
    c: f64,
}

impl parry3d_f64::shape::SupportMap for CubeDilated<'_> {
    fn local_support_point(&self, dir: &Vector3<f64>) -> Point3<f64> {
        let s = |v: f64| if v >= 0.0 { self.c } else { -self.c };
        self.tri.local_support_point(dir) + Vector3::new(s(dir.x), s(dir.y), s(dir.z))
    }
}

/// A convex part at `pose` swept along the segment `[near, far]` (object frame), as a GJK
/// support map (the Minkowski sum of the part and the segment).
struct Swept<'s> {
    sm: &'s dyn parry3d_f64::shape::SupportMap,
    pose: &'s Isometry3<f64>,
    near: Vector3<f64>,
    far: Vector3<f64>,
}

impl Swept<'_> {
    fn centre(&self) -> Vector3<f64> {
        self.pose.translation.vector + (self.near + self.far) * 0.5
    }
}

impl parry3d_f64::shape::SupportMap for Swept<'_> {
    fn local_support_point(&self, dir: &Vector3<f64>) -> Point3<f64> {
        let p = self.pose
            * self
                .sm
                .local_support_point(&self.pose.inverse_transform_vector(dir));
        p + if self.far.dot(dir) >= self.near.dot(dir) {
            self.far
        } else {
            self.near
        }
    }
}

/// A few directions (object frame) that separated the swept part from earlier (dilated)
/// triangles in one [`mesh_toi`] walk, with the part's extent along each at its start pose and
/// the rate `u . dir` it moves at: neighbouring triangles mostly share their separating axis,
/// and the test costs a few dot products against a GJK run of ~4k instructions.
#[derive(Default)]
struct SweptAxes {
    /// (u, max of u . x over the part, min of it, u . dir)
    axes: [(Vector3<f64>, f64, f64, f64); SWEPT_AXES],
    len: usize,
    next: usize,
}

/// Separating axes kept per time-of-impact walk.
const SWEPT_AXES: usize = 4;
/// Extra separation (metres) the cached axes must show: far beyond the rounding of the dot
/// products, so the skipped triangle is one the GJK test would reject too.
const SWEPT_AXIS_MARGIN_M: f64 = 1e-9;

impl SweptAxes {
    /// Is the triangle dilated by the cube of half side `c` apart from the part swept over
    /// travels `[s0, s1]` along one of the axes?
    fn separates(&self, t: &parry3d_f64::shape::Triangle, c: f64, s0: f64, s1: f64) -> bool {
        self.axes[..self.len].iter().any(|&(u, hi, lo, ud)| {
            let (e0, e1) = (ud * s0, ud * s1);
            let (p_hi, p_lo) = (hi + e0.max(e1), lo + e0.min(e1));
            let cu = c * (u.x.abs() + u.y.abs() + u.z.abs());
            let (a, b, d) = (u.dot(&t.a.coords), u.dot(&t.b.coords), u.dot(&t.c.coords));
            let (t_lo, t_hi) = (a.min(b).min(d) - cu, a.max(b).max(d) + cu);
            t_lo - p_hi > SWEPT_AXIS_MARGIN_M || p_lo - t_hi > SWEPT_AXIS_MARGIN_M
        })
    }

    fn push(
        &mut self,
        sm: &dyn parry3d_f64::shape::SupportMap,
        pose: &Isometry3<f64>,
        dir: &Vector3<f64>,
        u: Vector3<f64>,
    ) {
        let ext = |v: Vector3<f64>| {
            v.dot(&(pose * sm.local_support_point(&pose.inverse_transform_vector(&v))).coords)
        };
        self.axes[self.next] = (u, ext(u), -ext(-u), u.dot(dir));
        self.next = (self.next + 1) % SWEPT_AXES;
        self.len = (self.len + 1).min(SWEPT_AXES);
    }
}

/// Stop of a convex part translating from `pose` along the unit `dir` (object frame) toward
/// the obstacle: the least `s` in `[0, s_max]` (metres) at which the part touches the mesh
/// dilated by the cube of half side `c_m`, so that every configuration before it keeps a gap
/// above `c_m` and the gap there lies in `[c_m, sqrt(3) c_m]` (up to `c_m / 20`, the slack
/// of the pruning). `Ok(None)`: no contact over the range; `Err(())`: GJK failed on a
/// triangle (the caller falls back to conservative advancement). One walk of the BVH: a node
/// or triangle is opened only while the slabs of the swept part (its world box, its own box
/// axes and, for a triangle, the triangle's normal) meet it before the best time so far;
/// then GJK's ray cast on the (polyhedral) dilated triangle. It replaces the tens of
/// advancement steps of a part that slides along the surface (each only as long as the gap).
/// `hint`: a triangle tested before the walk (any index; out of range: none), whose stop then
/// prunes the walk from its start.
pub(crate) fn mesh_toi(
    obs: &GraspObject,
    shape: &dyn Shape,
    pose: &Isometry3<f64>,
    dir: &Vector3<f64>,
    s_max: f64,
    c_m: f64,
    hint: u32,
) -> Result<Option<f64>, ()> {
    use nalgebra::Unit;
    use parry3d_f64::query::gjk::{
        closest_points, directional_distance, CSOPoint, GJKResult, VoronoiSimplex,
    };
    let id = Isometry3::identity();
    let Some(sm) = shape.as_support_map() else {
        return Err(());
    };
    let mesh = obs.mesh();
    let tree = obs.walk_tree();
    // The dilation reaches c along the object axes and at most sqrt(3) c along any other.
    let (c_axis, c_any) = (c_m, 3f64.sqrt() * c_m);
    // A candidate that cannot beat the best by this much is skipped: it could only move the
    // stop earlier by as much, and the gap there stays above c - eta (metres of travel).
    let eta = c_m / 20.0;
    let aabb = shape.compute_aabb(pose).loosened(c_axis);
    let inv = pose.inverse();
    let rot = inv.rotation.to_rotation_matrix().into_inner();
    let tr = inv.translation.vector;
    let local = shape.compute_local_aabb().loosened(c_any);
    // The part moves by s * dl in its own (start) frame.
    let dl = rot * dir;
    let failed = std::cell::Cell::new(false);
    let axes = std::cell::RefCell::new(SweptAxes::default());
    // Lower bound on the time at which a box (centre c, half extents h; object frame) comes
    // within the dilation of the part: the latest slab entry over the six axes, with the
    // exit time (MAX: never within the range).
    let box_toi = |c: Vector3<f64>, h: Vector3<f64>, best: f64| -> (f64, f64) {
        let (mut enter, mut exit) = (0.0f64, best);
        for a in 0..3 {
            let Some((i, o)) = slab(
                c[a] - h[a] - aabb.maxs[a],
                c[a] + h[a] - aabb.mins[a],
                dir[a],
                exit,
            ) else {
                return (f64::MAX, 0.0);
            };
            (enter, exit) = (enter.max(i), exit.min(o));
        }
        let cl = rot * c + tr;
        for a in 0..3 {
            let e = rot[(a, 0)].abs() * h.x + rot[(a, 1)].abs() * h.y + rot[(a, 2)].abs() * h.z;
            let Some((i, o)) = slab(
                cl[a] - e - local.maxs[a],
                cl[a] + e - local.mins[a],
                dl[a],
                exit,
            ) else {
                return (f64::MAX, 0.0);
            };
            (enter, exit) = (enter.max(i), exit.min(o));
        }
        if enter > exit {
            (f64::MAX, 0.0)
        } else {
            (enter, exit)
        }
    };
    // The part's extent along a triangle's normal: two support queries, kept for the last
    // two triangles (a split triangle's pieces and its own test come in a row).
    let extents = LastTwo::<(f64, f64)>::new();
    let part_extent = |tri: u32, n: &Vector3<f64>| -> (f64, f64) {
        if let Some(e) = extents.get(tri) {
            return e;
        }
        let ext = |u: Vector3<f64>| {
            u.dot(&(pose * sm.local_support_point(&inv.rotation.transform_vector(&u))).coords)
        };
        let e = (ext(*n), -ext(-*n));
        extents.put(tri, e);
        e
    };
    // A triangle's earliest possible stop: its box's slab entry, raised to where the part
    // enters the slab of the triangle's plane (a part sliding along the surface never reaches
    // the plane of the triangles it passes over). `None`: not before `best - eta`.
    // (`piece`: the box of a piece of a split triangle, which bounds that part of it)
    let tri_bound =
        |tri: u32, piece: Option<(Vector3<f64>, Vector3<f64>)>, best: f64| -> Option<f64> {
            let t = mesh.triangle(tri);
            let (lo, hi) = piece.unwrap_or((
                t.a.coords.inf(&t.b.coords).inf(&t.c.coords),
                t.a.coords.sup(&t.b.coords).sup(&t.c.coords),
            ));
            let (enter, exit) = box_toi((lo + hi) * 0.5, (hi - lo) * 0.5, best);
            if enter >= best - eta {
                return None;
            }
            let Some(n) = t.normal() else {
                return Some(enter);
            };
            let (m_hi, m_lo) = part_extent(tri, &n);
            let off = n.dot(&t.a.coords);
            match slab(off - c_any - m_hi, off + c_any - m_lo, n.dot(dir), exit) {
                Some((i, _)) if i.max(enter) < best - eta => Some(i.max(enter)),
                _ => None,
            }
        };
    // Leaves are ranked by that bound, not their box's: the walk takes the nearer of two
    // sibling leaves first, and a box entry ranks a triangle steep to the motion (tall box)
    // early while it is hit late: the ray casts then found ever earlier stops, one after
    // another (20 in a row for the palm over the 19k mallet's head). The two sibling leaves'
    // bounds are kept for their triangle tests.
    let leaf_bounds = LastTwo::<f64>::new();
    let tested = Tested::default();
    let node_cost = |node: &parry3d_f64::partitioning::BvhNode, best: f64| -> f64 {
        if let Some(leaf) = node.leaf_data() {
            let piece = tree
                .is_piece(leaf)
                .then(|| (node.mins().coords, node.maxs().coords));
            let b = tri_bound(tree.triangle(leaf), piece, best).unwrap_or(f64::MAX);
            leaf_bounds.put(leaf, b);
            return b;
        }
        let (c, h) = (
            (node.mins().coords + node.maxs().coords) * 0.5,
            (node.maxs() - node.mins()) * 0.5,
        );
        let enter = box_toi(c, h, best).0;
        if enter >= best - eta {
            f64::MAX
        } else {
            enter
        }
    };
    // The triangle's stop, when before `best`, with the part's travel from `enter` on.
    let hit_test = |tri: u32, enter: f64, best: f64| -> Option<f64> {
        let t = mesh.triangle(tri);
        let far = dir * best;
        if axes.borrow().separates(&t, c_axis, enter, best) {
            return None;
        }
        let cube = CubeDilated { tri: &t, c: c_axis };
        // A GJK separation test against the part swept over [enter, best] first: the ray cast
        // costs several times more, and most triangles near the path are not hit.
        let swept = Swept {
            sm,
            pose,
            near: dir * enter,
            far,
        };
        let d0 = Unit::try_new(swept.centre() - t.a.coords, 1e-15).unwrap_or(Vector3::x_axis());
        let mut simplex = VoronoiSimplex::new();
        simplex.reset(CSOPoint::from_shapes(&id, &cube, &swept, &d0));
        if let GJKResult::NoIntersection(u) =
            closest_points(&id, &cube, &swept, 0.0, false, &mut simplex)
        {
            // (re-checked: GJK also answers NoIntersection when it runs out of iterations)
            if -u.dot(&CSOPoint::from_shapes(&id, &cube, &swept, &u).point.coords) > 0.0 {
                axes.borrow_mut().push(sm, pose, dir, u.into_inner());
                return None;
            }
        }
        match directional_distance(pose, &cube, sm, dir, &mut VoronoiSimplex::new()) {
            Some((s, ..)) if s > 0.0 => (s < best).then_some(s),
            Some(_) => {
                failed.set(true); // touching at the start: the caller's gap says otherwise
                None
            }
            None => None,
        }
    };
    // parry's ray cast can panic on a degenerate simplex (point_tetrahedron; fuzz finding 23):
    // then the caller's advancement steps answer instead, as when the query fails.
    let tri_cost = |leaf: u32, best: f64| -> Option<f64> {
        if failed.get() {
            return None;
        }
        // (every leaf's bound was computed by node_cost just before its test: parry's walk
        // ranks a node's children before it tests them)
        let enter = leaf_bounds.get(leaf)?;
        if enter >= best - eta {
            return None;
        }
        let tri = tree.triangle(leaf);
        // A piece ranks by its own bound, but the tests below take the whole triangle from
        // the whole triangle's bound: then one test answers for all its pieces.
        let enter = if tree.is_piece(leaf) {
            if !tested.first(tri) {
                return None;
            }
            tri_bound(tri, None, best)?
        } else if tri == hint {
            return None; // (tested before the walk)
        } else {
            enter
        };
        hit_test(tri, enter, best)
    };
    // The cast's last closest triangle first: when it is the one hit, the walk prunes with its
    // stop from the start instead of finding ever earlier stops in turn (on the strip mallet
    // a walk ran up to 110 ray casts; this saved 0.5-2 % of the instructions).
    let best = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let first = ((hint as usize) < mesh.indices().len())
            .then(|| {
                if tree.split() {
                    tested.first(hint);
                }
                hit_test(hint, tri_bound(hint, None, s_max)?, s_max)
            })
            .flatten();
        tree.bvh
            .find_best(first.unwrap_or(s_max), node_cost, tri_cost)
            .map(|(_, s)| s)
            .or(first)
    }))
    .map_err(|_| ())?;
    if failed.get() {
        return Err(());
    }
    Ok(best)
}

/// A plane `u . x <= h` (unit `u`, object frame; `h` metres) a convex part lies below.
pub(crate) type Plane = (Vector3<f64>, f64);

/// A plane the convex part at `pose` lies below, `u . x <= h` (unit `u`, object frame): the
/// direction of its closest pair with triangle `tri` (a triangle it touches: the plane is then
/// tangent there, and a surface curving away from it lies beyond it by more than a contact
/// threshold a few millimetres off), `h` its exact support along it. `None`: no triangle, no
/// support map, or touching it (no direction).
pub(crate) fn supporting_plane(
    obs: &GraspObject,
    shape: &dyn Shape,
    pose: &Isometry3<f64>,
    tri: u32,
) -> Option<Plane> {
    let sm = shape.as_support_map()?;
    if tri as usize >= obs.mesh().indices().len() {
        return None;
    }
    let t = obs.mesh().triangle(tri);
    closest_pair_plane(&t, sm, pose, &normal_toward(&t, pose).1)?.1
}

/// A triangle's (unnormalised) normal and its unit normal turned toward the part at `pose`
/// (any axis for a degenerate triangle): the closest direction of a part lying over a face.
fn normal_toward(
    t: &parry3d_f64::shape::Triangle,
    pose: &Isometry3<f64>,
) -> (Vector3<f64>, nalgebra::Unit<Vector3<f64>>) {
    let area = (t.b - t.a).cross(&(t.c - t.a));
    let n = if area.dot(&(pose.translation.vector - t.a.coords)) > 0.0 {
        -area
    } else {
        area
    };
    (
        area,
        nalgebra::Unit::try_new(n, 1e-30).unwrap_or(Vector3::x_axis()),
    )
}

/// GJK's distance between the triangle and the convex part at `pose`, started along `dir`,
/// with the plane `u . x <= h` the part lies below (unit `u` toward the triangle, `h` its exact
/// support along it; `None` when they are within 1e-9 m). `None`: GJK found them touching or
/// overlapping.
fn closest_pair_plane(
    t: &parry3d_f64::shape::Triangle,
    sm: &dyn parry3d_f64::shape::SupportMap,
    pose: &Isometry3<f64>,
    dir: &nalgebra::Unit<Vector3<f64>>,
) -> Option<(f64, Option<Plane>)> {
    use parry3d_f64::query::gjk;
    let mut simplex = gjk::VoronoiSimplex::new();
    simplex.reset(gjk::CSOPoint::from_shapes(pose, t, sm, dir));
    match gjk::closest_points(pose, t, sm, f64::MAX, true, &mut simplex) {
        gjk::GJKResult::ClosestPoints(p1, p2, _) => {
            let d = (p1 - p2).norm();
            let plane = (d > 1e-9).then(|| {
                let u = (p1 - p2) / d;
                let s = pose * sm.local_support_point(&pose.inverse_transform_vector(&u));
                (u, u.dot(&s.coords))
            });
            Some((d, plane))
        }
        _ => None,
    }
}

/// Slack (metres) on [`triangles_near`]'s plane test: far beyond the rounding of its dot
/// products, so that no triangle within the distance is dropped.
const PLANE_SLACK_M: f64 = 1e-9;

/// Triangles [`triangles_near`] lists before it takes the part's supporting plane (one GJK
/// run, ~6k instructions): on a flat or coarse mesh the list stays short and the plane would
/// cost more than it prunes (+2 to +6 % instructions per simulation on the suite's boxes and
/// spheres when taken for every part).
const PLANE_AFTER_TRIANGLES: usize = 16;

/// Appends to `out` every triangle of the obstacle that may be within `dist_m` of the part at
/// `pose` (a superset: the box-axis separation bounds of [`mesh_gap`] prune the rest), over
/// [`GraspObject::near_obb`] where the object has one. Once the list is long, also what lies
/// beyond the part's [`supporting_plane`] at triangle `closest` by more than `dist_m`: on a
/// curved surface all but the triangles around the contact (the part's box over a fine mesh
/// holds hundreds). The list is the same superset of the triangles within reach, minus
/// triangles all of whose points are farther.
pub(crate) fn triangles_near(
    obs: &GraspObject,
    shape: &dyn Shape,
    pose: &Isometry3<f64>,
    dist_m: f64,
    closest: u32,
    out: &mut Vec<u32>,
) {
    let aabb = shape.compute_aabb(pose).loosened(dist_m);
    let inv = pose.inverse();
    let rot = inv.rotation.to_rotation_matrix().into_inner();
    let local = shape.compute_local_aabb().loosened(dist_m);
    let tr = inv.translation.vector;
    let sep_ok = |c: Point3<f64>, h: Vector3<f64>| {
        let cl = rot * c.coords + tr;
        (0..3).all(|a| {
            let e = rot[(a, 0)].abs() * h.x + rot[(a, 1)].abs() * h.y + rot[(a, 2)].abs() * h.z;
            cl[a] - e <= local.maxs[a] && cl[a] + e >= local.mins[a]
        })
    };
    let mesh = obs.mesh();
    let from = out.len();
    // The plane once taken: what reaches below `u . x <= limit` (before: no limit).
    let (pu, plim) = (
        std::cell::Cell::new(Vector3::zeros()),
        std::cell::Cell::new(f64::INFINITY),
    );
    let mut plane_due = closest != u32::MAX;
    let mut push = |out: &mut Vec<u32>, t: u32| {
        let lim = plim.get();
        if lim < f64::INFINITY && beyond(&mesh.triangle(t), &pu.get(), lim) > 0.0 {
            return;
        }
        out.push(t);
        if plane_due && out.len() - from >= PLANE_AFTER_TRIANGLES {
            plane_due = false;
            if let Some((u, h)) = supporting_plane(obs, shape, pose, closest) {
                let lim = h + dist_m + PLANE_SLACK_M;
                pu.set(u);
                plim.set(lim);
                let mut k = from;
                for i in from..out.len() {
                    if beyond(&mesh.triangle(out[i]), &u, lim) <= 0.0 {
                        out[k] = out[i];
                        k += 1;
                    }
                }
                out.truncate(k);
            }
        }
    };
    if let Some(obb) = obs.near_obb() {
        // The OBB's extent along each of the part's box axes (its separation there bounds
        // the distance; the other axes of the box pair rejected 1-4 % more nodes for twice
        // the cost), then the triangle's own: of the BVH's fat boxes, 4 in 5 triangles that
        // passed were beyond the part's box (BENCHMARKS.md).
        let (lc, lh, rt) = (local.center().coords, local.half_extents(), rot.transpose());
        let overlaps = |o: &crate::object::Obb| {
            let (d, b, h) = (rot * o.c + tr - lc, o.axes * rt, &o.h);
            let lim = plim.get();
            (0..3).all(|j| {
                let e = b[(0, j)].abs() * h.x + b[(1, j)].abs() * h.y + b[(2, j)].abs() * h.z;
                d[j].abs() <= lh[j] + e
            }) && (lim == f64::INFINITY || o.min_along(&pu.get()) <= lim)
        };
        let (v, idx) = (mesh.vertices(), mesh.indices());
        obb.visit_leaves(overlaps, |t| {
            let p = idx[t as usize].map(|i| Point3::from(rot * v[i as usize].coords + tr));
            if !super::collision::beyond_box(&local, &p) {
                push(out, t);
            }
        });
        return;
    }
    let tree = obs.walk_tree();
    for leaf in tree
        .bvh
        .leaves(|node: &parry3d_f64::partitioning::BvhNode| {
            let nb = Aabb {
                mins: node.mins(),
                maxs: node.maxs(),
            };
            let lim = plim.get();
            nb.intersects(&aabb)
                && sep_ok(nb.center(), nb.half_extents())
                && (lim == f64::INFINITY || {
                    let (c, h, u) = (nb.center(), nb.half_extents(), pu.get());
                    u.dot(&c.coords) - u.abs().dot(&h) <= lim
                })
        })
    {
        push(out, tree.triangle(leaf));
    }
    if tree.split() {
        // (each triangle once, by index: its pieces may come in any order)
        out[from..].sort_unstable();
        let mut k = from;
        for i in from..out.len() {
            if i == from || out[i] != out[k - 1] {
                out[k] = out[i];
                k += 1;
            }
        }
        out.truncate(k);
    }
}

/// Is a part's gap to an obstacle at most `dist_m` (metres; 0: touching or overlapping)?
/// Exact up to [`GAP_EPS_M`]: true for gaps <= `dist_m`, false beyond `dist_m + GAP_EPS_M`.
/// The cheap bound first, then a decision walk that opens only what could be within
/// `dist_m` and stops at the first triangle that is: a walk for the gap itself opened, for a
/// 90 mm wrist millimetres away whose box bounds are 0, ~100 triangles' GJK runs on a 19k
/// mesh to find how far it is.
pub(crate) fn part_within(
    obs: &GraspObject,
    shape: &dyn Shape,
    pose: &Isometry3<f64>,
    dist_m: f64,
) -> bool {
    let mut hint = u32::MAX;
    let part = part_geom(shape, pose);
    if mesh_gap_of(obs, &part, pose, &mut hint, false) > dist_m {
        return false;
    }
    let limit = dist_m + GAP_EPS_M;
    mesh_gap_walk(
        obs,
        &part,
        pose,
        &mut hint,
        true,
        Some(limit),
        None,
        f64::INFINITY,
    ) < limit
}

/// The exact gap walk (`exact`) or the cheap lower-bound walk itself, warm-started from
/// `hint` (tests compare them with parry's distance).
#[cfg(test)]
pub(crate) fn gap_walk(
    obs: &GraspObject,
    shape: &dyn Shape,
    pose: &Isometry3<f64>,
    hint: &mut u32,
    exact: bool,
) -> f64 {
    mesh_gap(obs, shape, pose, hint, exact)
}

/// The mesh's closest point to `p` (object frame), as parry's `project_point` on the mesh
/// (not solid) but by a walk of [`GraspObject::walk_tree`]: on a mesh of long strips parry's
/// walk of its own tree opens every strip near the point. `None` for an empty mesh.
pub(crate) fn mesh_closest_point(obs: &GraspObject, p: &Point3<f64>) -> Option<Point3<f64>> {
    use parry3d_f64::query::PointQuery;
    let (_, tri) = mesh_point_within(obs, p, f64::MAX)?;
    Some(obs.mesh().triangle(tri).project_local_point(p, false).point)
}

/// Is the part entirely inside the (closed) obstacle? Meaningful when its gap is positive.
pub(crate) fn part_enclosed(obs: &GraspObject, shape: &dyn Shape, pose: &Isometry3<f64>) -> bool {
    enclosed(obs, shape, pose)
}

/// Is a convex part with a positive gap entirely inside a closed obstacle? One surface point decides.
fn enclosed(obs: &GraspObject, shape: &dyn Shape, pose: &Isometry3<f64>) -> bool {
    if !obs.is_watertight() {
        return false;
    }
    let Some(sm) = shape.as_support_map() else {
        return false;
    };
    let p = pose * sm.local_support_point(&Vector3::x());
    mesh_point_inside(obs, &p)
}

/// Is `p` (object frame) inside the closed mesh? parry's solid point projection (the closest
/// feature's pseudo-normal decides), on [`GraspObject::walk_tree`] instead of the mesh's own
/// tree (87 k instructions a call on a mesh of long strips).
pub(crate) fn mesh_point_inside(obs: &GraspObject, p: &Point3<f64>) -> bool {
    use parry3d_f64::query::PointQueryWithLocation;
    use parry3d_f64::shape::TrianglePointLocation;
    let mesh = obs.mesh();
    let Some((_, tri)) = mesh_point_within(obs, p, f64::MAX) else {
        return false;
    };
    let (proj, loc) = mesh
        .triangle(tri)
        .project_local_point_and_get_location(p, true);
    let Some(pn) = mesh.pseudo_normals_if_oriented() else {
        return proj.is_inside;
    };
    let normal = match loc {
        TrianglePointLocation::OnFace(..) | TrianglePointLocation::OnSolid => {
            Some(mesh.triangle(tri).scaled_normal())
        }
        TrianglePointLocation::OnEdge(i, _) => pn
            .edges_pseudo_normal
            .get(tri as usize)
            .map(|e| e[i as usize]),
        TrianglePointLocation::OnVertex(i) => pn
            .vertices_pseudo_normal
            .get(mesh.indices()[tri as usize][i as usize] as usize)
            .copied(),
    };
    normal.map_or(proj.is_inside, |n| (p - proj.point).dot(&n) <= 0.0)
}

/// How a part moves with the parameter `t` (object frame).
#[derive(Clone, Copy)]
enum Motion<'m> {
    /// `pose0` translated by `t` along the unit `dir` (metres).
    Translate { dir: Vector3<f64> },
    /// `pose0` translated by `rate * t` metres along the unit `dir` (a prismatic joint).
    Slide { dir: Vector3<f64>, rate: f64 },
    /// `pose0` turned by `rate * t` radians about the axis through `pivot` along unit `axis`;
    /// `lever` bounds the distance of the part's points from the axis.
    Rotate {
        pivot: Point3<f64>,
        axis: Vector3<f64>,
        rate: f64,
        lever: f64,
    },
    /// Any path with a bound on point speed (metres per unit t).
    Path {
        pose_at: &'m dyn Fn(f64) -> Isometry3<f64>,
        speed: f64,
        /// Bound on point acceleration (metres per unit t squared; infinite: none known).
        accel: f64,
    },
}

impl Motion<'_> {
    fn pose(&self, pose0: &Isometry3<f64>, t: f64) -> Isometry3<f64> {
        match *self {
            Motion::Translate { dir } => nalgebra::Translation3::from(dir * t) * pose0,
            Motion::Slide { dir, rate } => nalgebra::Translation3::from(dir * (rate * t)) * pose0,
            Motion::Rotate {
                pivot, axis, rate, ..
            } => {
                let q = nalgebra::UnitQuaternion::from_scaled_axis(axis * (rate * t));
                Isometry3::rotation_wrt_point(q, pivot) * pose0
            }
            Motion::Path { pose_at, .. } => pose_at(t),
        }
    }

    /// Largest safe step: no point of the part moves more than `excess` (metres).
    fn step(&self, excess: f64) -> f64 {
        match *self {
            Motion::Translate { .. } => excess,
            Motion::Slide { rate, .. } => excess / rate.abs(),
            // Chord bound: a turn by a moves points at most 2 R sin(a / 2).
            Motion::Rotate { rate, lever, .. } if excess < 2.0 * lever => {
                2.0 * (excess / (2.0 * lever)).asin() / rate.abs()
            }
            Motion::Rotate { rate, lever, .. } => excess / (rate.abs() * lever),
            Motion::Path { speed, .. } => excess / speed,
        }
    }

    /// Bound on point speed (metres per unit t); the arc length bounds the rotation's chord.
    fn speed(&self) -> f64 {
        match *self {
            Motion::Translate { .. } => 1.0,
            Motion::Slide { rate, .. } => rate.abs(),
            Motion::Rotate { rate, lever, .. } => rate.abs() * lever,
            Motion::Path { speed, .. } => speed,
        }
    }

    fn moves(&self) -> bool {
        match *self {
            Motion::Translate { .. } => true,
            Motion::Slide { rate, .. } => rate != 0.0,
            Motion::Rotate { rate, lever, .. } => rate != 0.0 && lever > 0.0,
            Motion::Path { speed, .. } => speed > 0.0,
        }
    }
}

/// Plain conservative-advancement steps of one translation cast before its steps also try
/// [`tangent_step`]. A plain step is the excess gap over the target, so a part moving along a
/// surface takes about travel / gap steps: 10^5 for 3 m along a wall 60 um away, 10^7 for a
/// palm 5 cm inside a 700 km open box (found by fuzzing: seconds, then the cast budget ran
/// out). The translation casts of ordinary grasps stop within 10 steps (the pipeline bench,
/// the fuzz corpus but for objects > 10 km), so they are unchanged, bit for bit.
pub(crate) const TANGENT_AFTER_STEPS: usize = 64;
/// Most triangles one tangent-bound step examines; with more, its look-ahead is quartered.
const TANGENT_MAX_TRIANGLES: usize = 512;

/// A safe translation step (metres, at most `look`) for a convex part at `pose` moving along
/// the unit `dir`, after which every triangle of the obstacle is still at least `floor` away;
/// `None` when no step longer than `min_step` is found this way (or the part has no support
/// map). For any unit `n`, the part's separation from a triangle along `n` bounds their
/// distance from below and changes linearly with the travel, by `n . dir` per metre; with
/// `n` along their closest pair (GJK) the bound is the distance's tangent (the distance of
/// two convex sets is convex in a translation), so a part sliding along a surface steps as
/// far as its path stays clear. GJK's accuracy only affects how tight the bound is, never its
/// validity. Triangles farther than `floor + look` ([`triangles_near`]: a superset) cannot
/// come within `floor` during a step of at most `look`.
#[allow(clippy::too_many_arguments)]
fn tangent_step(
    obs: &GraspObject,
    shape: &dyn Shape,
    pose: &Isometry3<f64>,
    dir: &Vector3<f64>,
    floor: f64,
    look: f64,
    min_step: f64,
    tris: &mut Vec<u32>,
) -> Option<f64> {
    let sm = shape.as_support_map()?;
    let mut look = look;
    loop {
        if !(look > min_step.max(0.0)) {
            return None;
        }
        tris.clear();
        triangles_near(obs, shape, pose, floor + look, u32::MAX, tris);
        if tris.len() <= TANGENT_MAX_TRIANGLES {
            break;
        }
        look *= 0.25;
    }
    let mesh = obs.mesh();
    let id = Isometry3::identity();
    let mut step = look;
    for &ti in tris.iter() {
        let tri = mesh.triangle(ti);
        let n = match parry3d_f64::query::closest_points(&id, &tri, pose, shape, floor + look) {
            Ok(parry3d_f64::query::ClosestPoints::WithinMargin(p1, p2)) => {
                nalgebra::Unit::try_new(p2 - p1, 1e-300)?.into_inner()
            }
            Ok(parry3d_f64::query::ClosestPoints::Disjoint) => continue,
            _ => return None,
        };
        // The step `n` allows (the separation's own root; unbounded when it does not close).
        // (Differences first: far from the origin the dot products of coordinates would lose
        // the gap to rounding.)
        let allows = |n: &Vector3<f64>| {
            let p = pose * sm.local_support_point(&pose.inverse_transform_vector(&-n));
            let sep = n
                .dot(&(p - tri.a))
                .min(n.dot(&(p - tri.b)))
                .min(n.dot(&(p - tri.c)));
            let closing = -n.dot(dir);
            if closing > 0.0 {
                (sep - floor) / closing
            } else {
                f64::INFINITY
            }
        };
        // GJK's direction is only as good as its tolerance, which tilts the plane of a long
        // triangle far off: so also the face normal (toward the part), exact where the closest
        // point is inside, and the direction made exactly normal to each edge, exact where it
        // is on that edge.
        let mut s = allows(&n);
        if let Some(f) = tri.normal() {
            let f = if f.dot(&n) < 0.0 {
                -f.into_inner()
            } else {
                f.into_inner()
            };
            s = s.max(allows(&f));
        }
        for (a, b) in [(tri.a, tri.b), (tri.b, tri.c), (tri.c, tri.a)] {
            if let Some(e) = nalgebra::Unit::try_new(b - a, 0.0) {
                if let Some(m) = nalgebra::Unit::try_new(n - *e * e.dot(&n), 1e-12) {
                    s = s.max(allows(&m));
                }
            }
        }
        step = step.min(s);
        if !(step > min_step) {
            return None;
        }
    }
    Some(step)
}

/// One part against one obstacle over `t` in `[0, t_max]`, by conservative advancement: steps
/// bounded by the cheap separation bound while it exceeds [`NEAR_M`], by the exact gap below,
/// until the gap is in `[target, target + tolerance]` (the semantics of `collision`'s casts:
/// every configuration passed keeps the gap >= target, so nothing is tunnelled).
/// Returns the hit and its `t`, or `None` when the range is free.
fn cast_part(
    scene: &Scene,
    obs: &GraspObject,
    slots: &PartSlots,
    part: &LinkPart,
    pose0: &Isometry3<f64>,
    motion: Motion,
    t_max: f64,
) -> Result<Option<(CastHit, f64)>, CollisionError> {
    if !t_max.is_finite() {
        return Err(CollisionError::InvalidInput(format!(
            "motion range {t_max}"
        )));
    }
    let o = &scene.copts;
    let slack = 1e-3 * o.gap_tolerance_m;
    // The stop window's top: exact walks above it may err by a share of the excess.
    let window = o.target_gap_m + o.gap_tolerance_m;
    let (shape, faces) = (part.collider().as_ref(), part.face_planes());
    let mut hint = slots.hint.get();
    let mut front = slots.front.borrow_mut();
    let local_box = shape.compute_local_aabb();
    let mut t = 0.0;
    let mut first_exact = true;
    let mut near = false;
    let speed = motion.speed();
    // Two-sided steps: with gap lower bounds g0 at t0 and g1 at t1 and point speed <= `speed`,
    // the gap on [t0, t1] is >= (g0 + g1 - speed (t1 - t0)) / 2, so a step up to twice the
    // one-sided one is safe when the far end confirms it. `trial` = (t0, g0, one-sided step)
    // of a step still to be confirmed; a refuted one is redone one-sided from t0.
    let mut trial: Option<(f64, f64, f64)> = None;
    // Last confirmed (t, gap lower bound): the observed closing rate picks the step length.
    let mut last: Option<(f64, f64)> = None;
    // Translations: one time-of-impact query replaces the advancement steps once the part
    // needs the mesh walks (`toi_tried`); `toi_from` is where it started, until the exact gap
    // at its answer confirms it (an answer below the target is discarded, advancement redone).
    let mut toi_tried = false;
    let mut toi_from: Option<f64> = None;
    // Tangent-bound steps: the look-ahead (metres) and the triangle buffer.
    let (mut look, mut tris) = (0.0f64, Vec::new());
    // Exact walks so far, and the arc (in t) the last arc test spanned or suggests.
    let (mut exact_walks, mut arc, mut arc_after) = (0usize, 0.0f64, 0.0f64);
    let hit = |t: f64, g: f64, start: StartState, converged: bool, iterations: usize, hint: u32| {
        slots.hint.set(hint);
        Ok(Some((
            CastHit {
                travel: t,
                gap_m: g,
                start,
                converged,
                iterations,
            },
            t,
        )))
    };
    for it in 1..=o.max_iterations {
        let pose = motion.pose(pose0, t);
        // The hull bound first: above the stop window it alone drives the step (the true gap
        // is at least as large, so this is no stop, no start in contact and no penetration).
        let hg = hull_gap(obs, shape, &local_box, &pose, slots.hull);
        let h = hg.lower;
        let clear = h > o.target_gap_m + o.gap_tolerance_m;
        // Near the stop window, where the hull touches the mesh its closest pair gives the
        // gap to within GAP_EPS_M (the mesh walk's own accuracy) for one point projection.
        let from_hull = if clear { None } else { hull_upper(obs, &hg) };
        if let Some((_, tri)) = from_hull {
            hint = tri;
        }
        // A walk resumed from the part's front costs less than the cheap bound's walk from the
        // root: then the exact gap is the bound.
        let resume = !(clear || from_hull.is_some() || near)
            && front
                .moved(&local_box, &pose)
                .is_some_and(|m| m <= FRONT_RESUME_M);
        let lb = if clear || from_hull.is_some() {
            h
        } else if near || resume {
            0.0
        } else {
            mesh_gap(obs, shape, &pose, &mut hint, false).max(h)
        };
        // (the window the exact walk took: its answer's slack)
        let mut walked = f64::INFINITY;
        let exact = if clear {
            None
        } else if let Some((u, _)) = from_hull {
            Some(u)
        } else {
            (lb <= NEAR_M).then(|| {
                if front.root_costs >= FAR_SLACK_MIN_NODES {
                    walked = window;
                }
                mesh_gap_from(obs, shape, faces, &pose, &mut hint, &mut front, walked)
            })
        };
        if let Some(t0) = toi_from.take() {
            if exact.is_some_and(|g_hi| g_hi < o.target_gap_m - slack) {
                (t, near, trial, last) = (t0, false, None, None);
                continue;
            }
        }
        if let Some((t0, g0, dt0)) = trial.take() {
            let g1 = exact.map_or(lb, |g_hi| g_hi - walk_slack(g_hi, walked));
            let tgt = o.target_gap_m;
            if !(g1 >= tgt
                && exact.map_or(true, |g_hi| g_hi > 0.0)
                && (g0 - tgt) + (g1 - tgt) >= speed * (t - t0))
            {
                t = t0 + dt0;
                continue;
            }
        }
        exact_walks += exact.is_some() as usize;
        let g = if let Some(g_hi) = exact {
            // At most walk_slack(g_hi, walked) above the true gap (gap_eps in the window):
            // steps use the lower end, the stop the upper.
            if first_exact {
                first_exact = false;
                // (a part clear of the hull, h > 0, cannot be inside the object)
                if g_hi <= 0.0 || (h <= 0.0 && enclosed(obs, shape, &pose)) {
                    return hit(
                        t,
                        0.0,
                        if t == 0.0 {
                            StartState::Penetrating
                        } else {
                            StartState::Clear
                        },
                        false,
                        it,
                        hint,
                    );
                }
                if t == 0.0 && g_hi <= o.target_gap_m + o.gap_tolerance_m {
                    return hit(
                        t,
                        g_hi,
                        StartState::InContact,
                        g_hi >= o.target_gap_m - slack,
                        it,
                        hint,
                    );
                }
            }
            let excess = g_hi - o.target_gap_m;
            // Every step kept the true gap >= target, so a bracket top in the window is a stop.
            if excess <= o.gap_tolerance_m {
                return hit(t, g_hi, StartState::Clear, excess >= -slack, it, hint);
            }
            // Exact queries cost more the farther the part is: back to the cheap bound when
            // the part is not actually near (the bound was loose, or it moves along the surface).
            near = g_hi <= NEAR_M;
            g_hi - walk_slack(g_hi, walked)
        } else {
            lb
        };
        if !motion.moves() {
            slots.hint.set(hint);
            return Ok(None);
        }
        // (where the hull bounds the gap, clear of the stop window or giving the gap, its
        // steps stop a part that meets the surface within a few; one still going after
        // TANGENT_AFTER_STEPS slides along it, a finger along a handle's convex piece a little
        // above the window, and takes the query too: a strip mallet pose spent 20 ms in such
        // steps)
        if let (Motion::Translate { dir }, false, true) = (
            motion,
            toi_tried,
            !clear && from_hull.is_none() || it > TANGENT_AFTER_STEPS,
        ) {
            toi_tried = true;
            // Gaps [1.1, 1.9] x the target there: in the stop window [1, 2] x the target (defaults).
            match mesh_toi(
                obs,
                shape,
                &pose,
                &dir,
                t_max - t,
                o.target_gap_m + 0.1 * o.gap_tolerance_m,
                hint,
            ) {
                Ok(None) => {
                    slots.hint.set(hint);
                    return Ok(None);
                }
                Ok(Some(s)) => {
                    toi_from = Some(t);
                    (t, near, last) = (t + s, true, None);
                    continue;
                }
                Err(()) => {}
            }
        }
        let mut dt = motion.step(g - o.target_gap_m);
        // A translation still going after many steps is sliding along a surface: try the
        // tangent bound, far longer there (casts that stop sooner are unchanged, bit for bit).
        let mut tangent = false;
        if let (Motion::Translate { dir }, true) = (motion, it > TANGENT_AFTER_STEPS) {
            let l = look.max(4.0 * dt).min(t_max - t);
            if let Some(s) = tangent_step(
                obs,
                shape,
                &pose,
                &dir,
                o.target_gap_m + slack,
                l,
                dt,
                &mut tris,
            ) {
                look = if s >= l { 2.0 * l } else { 2.0 * s };
                if s > dt {
                    (dt, tangent) = (s, true);
                }
            }
        }
        // A turn or chain path still going after a few exact steps: one walk may clear a whole
        // arc, up to where the observed closing rate puts the stop (or, not closing, an arc
        // that doubles while it clears).
        if let (Motion::Rotate { .. } | Motion::Path { .. }, Some(_), true) = (
            motion,
            exact,
            exact_walks > ARC_AFTER_EXACT && t >= arc_after,
        ) {
            // Clear above the stop window, not just the target: a graze that dips into the
            // window is a stop for the plain steps, so it stays theirs.
            let floor = o.target_gap_m + o.gap_tolerance_m + slack;
            let excess = g - floor;
            let closing = last.and_then(|(tp, gp)| (t > tp && gp > g).then(|| (gp - g) / (t - tp)));
            // (closing: land where half the excess is left, the sagitta within a quarter of
            // that; the arc halves after a refusal and doubles after a pass)
            let grown = if arc > 0.0 { arc } else { 8.0 * dt };
            let (want, left) = match closing {
                Some(r) => {
                    let s = (0.5 * excess / r).min(grown);
                    (s, excess - r * s)
                }
                None => (grown, excess),
            };
            let span = want.min(t_max - t);
            if excess > 0.0 && span > 2.0 * dt {
                if arc_clear(
                    obs,
                    shape,
                    pose0,
                    &motion,
                    t,
                    span,
                    floor,
                    0.25 * left,
                    hint,
                ) {
                    arc = 2.0 * span;
                    if t + span >= t_max {
                        slots.hint.set(hint);
                        return Ok(None);
                    }
                    last = Some((t, g));
                    t += span;
                    continue;
                }
                // (refused: plain steps over half the arc before the next try)
                (arc, arc_after) = (0.5 * span, t + 0.5 * span);
            }
        }
        if t + dt >= t_max {
            slots.hint.set(hint);
            return Ok(None);
        }
        if tangent {
            last = Some((t, g));
            t += dt;
            continue;
        }
        // Closing rate seen since the last confirmed point (none yet: assume the worst).
        let rate = last.map_or(speed, |(tp, gp)| {
            if t > tp {
                ((gp - g) / (t - tp)).clamp(0.0, speed)
            } else {
                speed
            }
        });
        last = Some((t, g));
        let dt2 = 0.9 * 2.0 * (g - o.target_gap_m) / (speed + rate);
        if dt2 > 1.2 * dt && t + dt2 < t_max {
            trial = Some((t, g, dt));
            t += dt2;
        } else {
            t += dt;
        }
    }
    if let Some((t0, _, dt0)) = trial {
        t = t0 + dt0; // the unconfirmed step is not taken
    }
    let g = mesh_gap_from(
        obs,
        shape,
        faces,
        &motion.pose(pose0, t),
        &mut hint,
        &mut front,
        f64::INFINITY,
    );
    hit(t, g, StartState::Clear, false, o.max_iterations, hint)
}

/// The whole hand (every link with parts) translating by up to `max_m` along `dir` (object
/// frame, unit): the first stop over all links and obstacles, or `None` when free.
pub(crate) fn cast_hand_translation(
    scene: &Scene,
    state: &HandState,
    dir: &Vector3<f64>,
    max_m: f64,
) -> Result<Option<MotionHit>, CollisionError> {
    // (parry's queries panic on some degenerate geometry: an error, not an unwinding worker)
    super::collision::guarded("cast_hand_translation", || {
        hand_translation(scene, state, dir, max_m)
    })
}

fn hand_translation(
    scene: &Scene,
    state: &HandState,
    dir: &Vector3<f64>,
    max_m: f64,
) -> Result<Option<MotionHit>, CollisionError> {
    let hand = scene.hand;
    // Every (part, obstacle) pair, the soonest predicted stop first. A cast whose limit is an
    // earlier stop mostly runs on the hull bound, while one cast before the winner runs to its
    // own stop: in link order, on the 19k mallet's oblique grasp, those took more than the
    // winner itself. The prediction: the earliest slab entry of the part's box into the
    // obstacle's coarse boxes (both within the contact threshold), a lower bound on the stop.
    let mut order: Vec<(f64, usize, usize, usize, Isometry3<f64>, Aabb)> = Vec::new();
    for l in 0..hand.num_links() {
        let lp = state.link_pose(l);
        for (pi, part) in hand.link(l).expect("link").parts().iter().enumerate() {
            let pose = lp * part.collider_pose();
            let a0 = part.collider().compute_aabb(&pose);
            let reach = a0.loosened(scene.copts.threshold_m);
            for (oi, obs, _) in scene.obstacles() {
                let soon = obs
                    .coarse_boxes()
                    .iter()
                    .map(|b| box_translation_toi(&reach, b, dir))
                    .fold(f64::INFINITY, f64::min);
                order.push((soon, l, pi, oi, pose, a0));
            }
        }
    }
    // (a stable sort: equal predictions stay in link order)
    order.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut best: Option<(MotionHit, (usize, usize, usize))> = None;
    for &(_, l, pi, oi, pose, a0) in &order {
        let far = best.map_or(max_m, |b| b.0.t);
        let (_, obs, aabb) = scene.obstacles().nth(oi).expect("obstacle");
        let part = &hand.link(l).expect("link").parts()[pi];
        let swept = a0.merged(&a0.transform_by(&Isometry3::translation(
            dir.x * far,
            dir.y * far,
            dir.z * far,
        )));
        if !swept.intersects(aabb) {
            continue;
        }
        let motion = Motion::Translate { dir: *dir };
        let slots = scene.slots(l, pi, oi);
        let Some((h, t)) = cast_part(scene, obs, &slots, part, &pose, motion, far)? else {
            continue;
        };
        // The first stop; of equal stops the pair first in link order, as when cast in it.
        if best.map_or(true, |(b, k)| t < b.t || (t == b.t && (l, pi, oi) < k)) {
            best = Some((motion_hit(h, t, l, oi), (l, pi, oi)));
        }
    }
    Ok(best.map(|b| b.0))
}

/// How far (metres) box `part` moves along the unit `dir` before it first meets box `obs`
/// (slabs; 0 when they overlap, infinity when it never does).
pub(crate) fn box_translation_toi(part: &Aabb, obs: &Aabb, dir: &Vector3<f64>) -> f64 {
    let (mut enter, mut exit) = (0.0f64, f64::INFINITY);
    for k in 0..3 {
        let lo_hi = (obs.mins[k] - part.maxs[k], obs.maxs[k] - part.mins[k]);
        let Some((i, o)) = slab(lo_hi.0, lo_hi.1, dir[k], exit) else {
            return f64::INFINITY;
        };
        (enter, exit) = (enter.max(i), exit.min(o));
    }
    if enter <= exit {
        enter
    } else {
        f64::INFINITY
    }
}

fn take_min(best: &mut Option<MotionHit>, h: CastHit, t: f64, link: usize, obstacle: usize) {
    if best.map_or(true, |b| t < b.t) {
        *best = Some(motion_hit(h, t, link, obstacle));
    }
}

fn motion_hit(h: CastHit, t: f64, link: usize, obstacle: usize) -> MotionHit {
    MotionHit {
        t,
        link,
        obstacle,
        converged: h.converged,
        start: h.start,
    }
}

/// Pose of chain `c`'s link `k` in the palm frame with joint values `start[i] + rates[i] * t`
/// (chain-local order).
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
        f *= ch.joints[i].transform(start[i] + rates[i] * t);
    }
    f
}

/// Chain `c`'s joints moving at constant `rates` (radians, or metres for prismatic joints,
/// per unit of `t`, chain-local order; 0 for joints held still) from `state.joints`, for `t`
/// in `[0, t_max]`: the first stop over the chain's moving links and all obstacles, or `None`
/// when free. A link moved by one joint only is cast as a rotation about its axis, or a
/// translation along it (prismatic); one moved by several, by conservative advancement
/// bounded by `sum |rate_i| * reach_i` (`|rate_i|` for a prismatic joint).
pub(crate) fn cast_chain_motion(
    scene: &Scene,
    state: &HandState,
    c: usize,
    rates: &[f64],
    t_max: f64,
) -> Result<Option<MotionHit>, CollisionError> {
    super::collision::guarded("cast_chain_motion", || {
        chain_motion(scene, state, c, rates, t_max)
    })
}

fn chain_motion(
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
    let Some(first) = rates.iter().position(|r| *r != 0.0) else {
        return Ok(None);
    };
    // The first moving joint's origin stays put: every moving link stays in a ball around it.
    let f_first = state.joint_frame(hand, c, first);
    let pivot = Point3::from(f_first.translation.vector);
    let axis = f_first.rotation * Vector3::z();
    let slides = |i: usize| ch.joints[i].kind == JointKind::Prismatic;
    let any_slide = (0..n).any(slides);
    let mut best: Option<MotionHit> = None;
    // Distal links first: fingertips usually touch first, and later casts stop at the best hit so far.
    for k in (first..n).rev() {
        let l = hand.link_index(c, k).expect("chain link");
        let parts = hand.link(l).expect("link").parts();
        if parts.is_empty() {
            continue;
        }
        let reach = &scene.reach[l];
        let nonzero = (0..=k).filter(|&i| rates[i] != 0.0).count();
        let ball_r = reach[first];
        let lp = state.link_pose(l);
        let palm = state.palm;
        for (pi, part) in parts.iter().enumerate() {
            let cp = *part.collider_pose();
            let pose0 = lp * cp;
            let pose_at = |t: f64| palm * chain_link_pose_at(hand, c, k, start, rates, t) * cp;
            let motion = if nonzero == 1 && slides(first) {
                Motion::Slide {
                    dir: axis,
                    rate: rates[first],
                }
            } else if nonzero == 1 {
                Motion::Rotate {
                    pivot,
                    axis,
                    rate: rates[first],
                    lever: ball_r,
                }
            } else if any_slide {
                // A slide moves every point of the links after it at its rate, whatever the lever.
                let speed = (0..=k)
                    .map(|i| rates[i].abs() * if slides(i) { 1.0 } else { reach[i] })
                    .sum();
                Motion::Path {
                    pose_at: &pose_at,
                    speed,
                    accel: f64::INFINITY,
                }
            } else {
                // Turns at constant rates w_i: a point's acceleration sums, per joint, w_i
                // times (the turn of the joint's axis, <= W reach, plus the speeds of the point
                // and of the joint's origin, each <= S), so |a| <= W (W R + 2 S) <= 3 W^2 R
                // with W = sum |w_i|, S the speed bound, R the largest reach.
                let w: f64 = (0..=k).map(|i| rates[i].abs()).sum();
                let r = (0..=k).map(|i| reach[i]).fold(0.0, f64::max);
                Motion::Path {
                    pose_at: &pose_at,
                    speed: (0..=k).map(|i| rates[i].abs() * reach[i]).sum(),
                    accel: 3.0 * w * w * r,
                }
            };
            for (oi, obs, aabb) in scene.obstacles() {
                if aabb.distance_to_local_point(&pivot, true) > ball_r {
                    continue;
                }
                let limit = best.map_or(t_max, |b| b.t);
                let slots = scene.slots(l, pi, oi);
                if let Some((h, t)) = cast_part(scene, obs, &slots, part, &pose0, motion, limit)? {
                    take_min(&mut best, h, t.max(0.0), l, oi);
                }
            }
        }
    }
    Ok(best)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::lcg as rnd;
    use parry3d_f64::shape::Triangle;

    fn v(s: &mut u64) -> Vector3<f64> {
        Vector3::new(rnd(s) - 0.5, rnd(s) - 0.5, rnd(s) - 0.5)
    }

    #[test]
    fn swept_axes_separate_only_what_the_sweep_never_reaches() {
        // Random triangles near a finger-sized box swept along a random direction: a
        // triangle the cached axes call separated over [s0, s1] stays farther than the
        // dilation c from the part at every travel sampled in between (parry's exact distance).
        let part = parry3d_f64::shape::SharedShape::cuboid(0.03, 0.01, 0.012);
        let sm = part.as_support_map().unwrap();
        let c = 4e-5;
        let id = Isometry3::identity();
        let mut s = 7u64;
        let (mut separated, mut total) = (0, 0);
        for _ in 0..40 {
            let rot = nalgebra::UnitQuaternion::from_scaled_axis(v(&mut s) * 6.0);
            let pose = Isometry3::from_parts(nalgebra::Translation3::from(v(&mut s) * 0.02), rot);
            let dir = v(&mut s).normalize();
            let mut axes = SweptAxes::default();
            for _ in 0..4 {
                axes.push(sm, &pose, &dir, v(&mut s).normalize());
            }
            for _ in 0..200 {
                let o = pose.translation.vector + v(&mut s) * 0.12;
                let t = Triangle::new(
                    (o + v(&mut s) * 0.01).into(),
                    (o + v(&mut s) * 0.01).into(),
                    (o + v(&mut s) * 0.01).into(),
                );
                let (s0, s1) = (rnd(&mut s) * 0.05, 0.05 + rnd(&mut s) * 0.05);
                total += 1;
                if axes.separates(&t, c, s0, s1) {
                    separated += 1;
                    for k in 0..=40 {
                        let sk = s0 + (s1 - s0) * k as f64 / 40.0;
                        let pk = nalgebra::Translation3::from(dir * sk) * pose;
                        let d = parry3d_f64::query::distance(&id, &t, &pk, part.as_ref()).unwrap();
                        assert!(d > c, "separated triangle at {d} m <= {c} m at travel {sk}");
                    }
                }
            }
        }
        assert!(
            separated > 200 && separated < total,
            "{separated} of {total}"
        );
    }

    /// The chord-hull arc test only clears turns that stay clear: random turns of the Barrett
    /// parts starting 0-3 mm over a fine sphere, a box and a tool handle, half of them swinging
    /// through their lowest point over the surface (where the arc dips below its chord: the
    /// test fails without the sagitta); every cleared arc sampled at 150 poses against parry's
    /// own mesh distance. Both answers occur.
    #[test]
    fn arc_clear_only_clears_arcs_that_stay_clear() {
        use crate::object::test_meshes::{cuboid, icosphere};
        let hand = crate::hand::barrett_bh8_280();
        let (hv, ht) = crate::shapes::tool_handle(30, 15);
        let objects = [
            {
                let (v, t) = icosphere([0.0; 3], 0.035, 4);
                GraspObject::new(v, t).unwrap()
            },
            {
                let (v, t) = cuboid([0.0; 3], [0.05, 0.02, 0.03]);
                GraspObject::new(v, t).unwrap()
            },
            GraspObject::new(hv, ht).unwrap(),
        ];
        let mut seed = 11u64;
        let id = Isometry3::identity();
        let floor = 50e-6;
        let (mut cleared, mut refused) = (0, 0);
        for o in &objects {
            for l in 0..hand.num_links() {
                for part in hand.link(l).unwrap().parts() {
                    let shape = part.collider().as_ref();
                    if shape.as_support_map().is_none() || shape.as_cylinder().is_some() {
                        continue;
                    }
                    for _ in 0..12 {
                        let rot = nalgebra::UnitQuaternion::from_scaled_axis(v(&mut seed) * 6.0);
                        let (r, lift) = (rnd(&mut seed), 3e-3 * rnd(&mut seed));
                        let (mut pose0, nrm) =
                            super::super::tests::part_over_face(o, shape, r, rot, lift);
                        let span = 0.3 * rnd(&mut seed) * rnd(&mut seed);
                        let pendulum = rnd(&mut seed) < 0.5;
                        let (pivot, axis) = if pendulum {
                            // Swinging through its lowest point halfway, above the surface: the
                            // arc dips below the chord there (the sagitta matters).
                            let pivot =
                                pose0 * Point3::origin() + nrm * (0.02 + 0.08 * rnd(&mut seed));
                            let axis = nrm.cross(&v(&mut seed)).normalize();
                            let back =
                                nalgebra::UnitQuaternion::from_scaled_axis(axis * (-0.5 * span));
                            pose0 = Isometry3::rotation_wrt_point(back, pivot) * pose0;
                            (pivot, axis)
                        } else {
                            // A pivot 2-10 cm away, a random axis.
                            let pivot = pose0 * Point3::origin()
                                + v(&mut seed).normalize() * (0.02 + 0.08 * rnd(&mut seed));
                            (pivot, v(&mut seed).normalize())
                        };
                        let local = shape.compute_local_aabb();
                        let lever = local
                            .vertices()
                            .iter()
                            .map(|q| {
                                let r = pose0 * q - pivot;
                                (r - axis * axis.dot(&r)).norm()
                            })
                            .fold(0.0, f64::max);
                        let rate = if pendulum || rnd(&mut seed) < 0.5 {
                            1.0
                        } else {
                            -1.0
                        };
                        let motion = Motion::Rotate {
                            pivot,
                            axis,
                            rate,
                            lever,
                        };
                        if !arc_clear(o, shape, &pose0, &motion, 0.0, span, floor, 1e-3, u32::MAX) {
                            refused += 1;
                            continue;
                        }
                        cleared += 1;
                        for i in 0..=150 {
                            let pk = motion.pose(&pose0, span * i as f64 / 150.0);
                            let d =
                                parry3d_f64::query::distance(&id, o.mesh(), &pk, shape).unwrap();
                            assert!(
                                d >= floor - 1e-12,
                                "link {l}: arc {span} cleared, gap {d} at {i}/150"
                            );
                        }
                    }
                }
            }
        }
        assert!(
            cleared > 50 && refused > 50,
            "{cleared} cleared, {refused} refused"
        );
    }

    /// The chain paths' acceleration bound `3 W^2 R` holds for the Barrett fingers: central
    /// second differences of every part vertex along random joint-space paths.
    #[test]
    fn chain_path_acceleration_bound_holds() {
        let hand = crate::hand::barrett_bh8_280();
        let reach = reach_bounds(&hand);
        let mut seed = 5u64;
        let mut checked = 0;
        for c in 0..hand.chains().len() {
            let ch = &hand.chains()[c];
            let n = ch.joints.len();
            for _ in 0..50 {
                let start: Vec<f64> = (0..n).map(|_| 2.0 * rnd(&mut seed)).collect();
                let rates: Vec<f64> = (0..n).map(|_| 4.0 * rnd(&mut seed) - 2.0).collect();
                for k in 0..n {
                    let l = hand.link_index(c, k).unwrap();
                    let w: f64 = (0..=k).map(|i| rates[i].abs()).sum();
                    let r = (0..=k).map(|i| reach[l][i]).fold(0.0, f64::max);
                    let bound = 3.0 * w * w * r;
                    let h = 1e-4;
                    for part in hand.link(l).unwrap().parts() {
                        let local = part.collider().compute_local_aabb();
                        for q in local.vertices() {
                            let q = part.collider_pose() * q;
                            for step in 0..20 {
                                let t = 0.05 * step as f64;
                                let at =
                                    |t: f64| chain_link_pose_at(&hand, c, k, &start, &rates, t) * q;
                                let acc = (at(t + h) - 2.0 * at(t).coords + at(t - h).coords)
                                    .coords
                                    / (h * h);
                                assert!(
                                    acc.norm() <= bound * (1.0 + 1e-3) + 1e-6,
                                    "chain {c} link {k}: |a| {} > {bound}",
                                    acc.norm()
                                );
                                checked += 1;
                            }
                        }
                    }
                }
            }
        }
        assert!(checked > 10_000, "{checked}");
    }
}
