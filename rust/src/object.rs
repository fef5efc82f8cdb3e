//! The grasped object: a validated, repaired triangle mesh with GraspIt!'s object-frame data
//! (centre of gravity, max radius) and parry's BVH, built once and shared read-only by every
//! thread of the pose-error grid (Sec. II-B runs 18,081 simulations against one object).
//!
//! Units: metres, object frame.

use std::collections::HashMap;

use parry3d_f64::bounding_volume::Aabb;
use parry3d_f64::math::{Point, Real};
use parry3d_f64::partitioning::TraversalAction;
use parry3d_f64::shape::{TriMesh, TriMeshFlags};

use crate::quality::TorqueScale;

mod obb;
mod pieces;
pub(crate) use obb::{Obb, ObbNode, ObbTree};
pub use pieces::{PIECES_MAX, PIECES_MAX_VOLUME_FRACTION};

/// Why an object mesh was rejected. Messages name the offending vertex or triangle.
#[derive(Clone, Debug, PartialEq)]
pub enum ObjectError {
    /// No vertices were given.
    NoVertices,
    /// No triangles were given.
    NoTriangles,
    /// A vertex has a NaN or infinite coordinate.
    NonFiniteVertex { vertex: usize },
    /// A vertex lies farther than [`MAX_VERTEX_COORDINATE_M`] from the origin on some axis.
    VertexTooFar { vertex: usize, coordinate: f64 },
    /// A triangle refers to a vertex that does not exist.
    IndexOutOfRange {
        triangle: usize,
        index: u32,
        n_vertices: usize,
    },
    /// Every triangle was degenerate (zero area or repeated vertices): nothing left to grasp.
    AllTrianglesDegenerate { n_triangles: usize },
    /// An option (override or tolerance) is invalid.
    InvalidOption(String),
}

impl std::fmt::Display for ObjectError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ObjectError::NoVertices => write!(f, "object mesh has no vertices"),
            ObjectError::NoTriangles => write!(f, "object mesh has no triangles"),
            ObjectError::NonFiniteVertex { vertex } => {
                write!(f, "object mesh vertex {vertex} has a non-finite coordinate")
            }
            ObjectError::VertexTooFar { vertex, coordinate } => write!(
                f,
                "object mesh vertex {vertex} has a coordinate of {coordinate:e} m, beyond the {MAX_VERTEX_COORDINATE_M:e} m limit (wrong units?)"
            ),
            ObjectError::IndexOutOfRange { triangle, index, n_vertices } => write!(
                f,
                "object mesh triangle {triangle} refers to vertex {index}, but there are only {n_vertices} vertices"
            ),
            ObjectError::AllTrianglesDegenerate { n_triangles } => {
                write!(f, "all {n_triangles} triangles of the object mesh are degenerate (zero area)")
            }
            ObjectError::InvalidOption(m) => write!(f, "{m}"),
        }
    }
}

impl std::error::Error for ObjectError {}

/// How an object is built. `Default` = GraspIt!'s CGDB setup: exact duplicate merging, CoG =
/// area-weighted surface centroid, max radius = largest vertex distance from the CoG.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ObjectOptions {
    /// Vertices closer than this (metres) are merged; 0 merges only bit-identical positions.
    pub merge_tolerance_m: f64,
    /// Centre of gravity in the object frame (metres), replacing the surface centroid
    /// (an object file may set it, per GraspIt!).
    pub cog_override: Option<[f64; 3]>,
    /// Max radius (metres, > 0), replacing the largest vertex distance from the CoG.
    pub max_radius_override_m: Option<f64>,
}

/// What the repair pass did to the input mesh, so that callers can log or refuse it.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RepairReport {
    pub vertices_in: usize,
    pub triangles_in: usize,
    /// Vertices folded into an earlier identical (or within-tolerance) vertex.
    pub merged_vertices: usize,
    /// Triangles dropped because two corners coincide after merging.
    pub dropped_repeated_index_triangles: usize,
    /// Triangles dropped because their three corners are collinear (zero area).
    pub dropped_zero_area_triangles: usize,
    /// Vertices no kept triangle refers to (removed, so they do not count in the max radius).
    pub dropped_unreferenced_vertices: usize,
    /// Triangles with the same three vertices as an earlier one (kept: GraspIt! keeps them).
    pub duplicate_triangles: usize,
    /// Edges used by a single triangle (holes).
    pub boundary_edges: usize,
    /// Edges used by more than two triangles, or twice in the same direction.
    pub non_manifold_edges: usize,
    /// The mesh was closed and consistently wound but inward-facing: every triangle was flipped.
    pub flipped_orientation: bool,
    pub vertices_out: usize,
    pub triangles_out: usize,
}

impl RepairReport {
    /// True when the repair changed nothing.
    pub fn is_clean(&self) -> bool {
        self.merged_vertices == 0
            && self.dropped_repeated_index_triangles == 0
            && self.dropped_zero_area_triangles == 0
            && self.dropped_unreferenced_vertices == 0
            && !self.flipped_orientation
    }
}

/// A grasped object: repaired mesh, parry `TriMesh` with its BVH, and GraspIt!'s frame data.
///
/// Immutable after construction and `Send + Sync`: build one per object and share it (`&` or
/// `Arc`) across rayon workers. When the mesh is closed and consistently oriented
/// ([`is_watertight`](Self::is_watertight)), it is made outward-facing and built with
/// `TriMeshFlags::ORIENTED`, so parry's pseudo-normals give reliable inside/outside answers.
#[derive(Clone, Debug)]
pub struct GraspObject {
    mesh: TriMesh,
    cog: Point<Real>,
    max_radius_m: f64,
    surface_area_m2: f64,
    watertight: bool,
    report: RepairReport,
    /// Built on first use (the first simulation): it costs about twice the BVH build, which
    /// objects that are only inspected need not pay.
    hull: std::sync::OnceLock<Option<ConvexHull>>,
    /// Built on first use, as the hull.
    walk: std::sync::OnceLock<Option<WalkTree>>,
    /// Built on first use, as the hull.
    coarse: std::sync::OnceLock<Vec<Aabb>>,
    /// Built on first use, as the hull: an OBB tree over the triangles of a mesh whose split
    /// tree has none (see [`GraspObject::exact_walk_tree`]).
    plain_obb: std::sync::OnceLock<Option<ObbTree>>,
    /// Built on first use, as the hull: [`GraspObject::convex_pieces`].
    pieces: std::sync::OnceLock<Vec<ConvexHull>>,
}

/// Triangles from which a mesh has the final contacts' triangle search take its OBB tree
/// ([`GraspObject::near_obb`]).
pub const NEAR_OBB_MIN_TRIANGLES: usize = 10_000;

/// Most boxes of [`GraspObject::coarse_boxes`].
pub const COARSE_BOXES: usize = 16;

/// Most pieces one triangle is split into.
const SPLIT_MAX_PIECES: f64 = 64.0;
/// Most leaves of the split tree per triangle of the mesh.
const SPLIT_MAX_LEAVES: f64 = 4.0;
/// Leaves per triangle of the split tree from which exact gap walks take it too.
pub const EXACT_SPLIT_LEAVES: f64 = 2.0;
/// A triangle whose box is longer than this many times the median triangle's is split...
const SPLIT_OVER_MEDIAN: f64 = 8.0;
/// ... and than this fraction of the object's box diagonal.
const SPLIT_OVER_DIAGONAL: f64 = 1.0 / 32.0;

/// A BVH over pieces of the mesh's triangles: a triangle much longer than most is cut by
/// planes across its longest box axis into pieces of at most the split length, each a leaf
/// with the box of its part of the triangle. A full-length strip of a finely meshed cylinder
/// has a box spanning the whole cylinder, and every node holding one does too, so a walk
/// near any part of the cylinder opened them all (4x the instructions per simulation on a
/// 37k-triangle mallet than on a 19k one). A leaf stands for its piece only: bounds from its
/// box hold for that piece, and the walk's exact tests take the whole triangle (the same
/// triangle found twice answers the same).
#[derive(Clone, Debug)]
pub(crate) struct WalkTree {
    bvh: parry3d_f64::partitioning::Bvh,
    /// Triangle of each leaf, with [`PIECE_BIT`] set for a piece of a split triangle.
    piece_tri: Vec<u32>,
    /// For exact gap walks ([`GraspObject::exact_walk_tree`]): an OBB tree over the same
    /// leaves, when the pieces make at least [`EXACT_SPLIT_LEAVES`] leaves per triangle.
    exact: Option<ObbTree>,
}

/// [`GraspObject::walk_tree`]: the BVH and, when its leaves are pieces, each leaf's triangle.
#[derive(Clone, Copy)]
pub struct WalkTreeRef<'a> {
    pub bvh: &'a parry3d_f64::partitioning::Bvh,
    piece_tri: Option<&'a [u32]>,
    /// The OBB tree over the same leaves (exact walks of a mesh mostly of strips).
    pub(crate) obb: Option<&'a ObbTree>,
}

const PIECE_BIT: u32 = 1 << 31;

impl WalkTreeRef<'_> {
    /// The triangle of a leaf.
    #[inline]
    pub fn triangle(&self, leaf: u32) -> u32 {
        self.piece_tri
            .map_or(leaf, |p| p[leaf as usize] & !PIECE_BIT)
    }

    /// Is the leaf a piece of a split triangle (which has several leaves)?
    #[inline]
    pub fn is_piece(&self, leaf: u32) -> bool {
        self.piece_tri
            .is_some_and(|p| p[leaf as usize] & PIECE_BIT != 0)
    }

    /// Does the tree have pieces (a triangle may come more than once)?
    #[inline]
    pub fn split(&self) -> bool {
        self.piece_tri.is_some()
    }
}

/// A triangle's longest box axis, its extent there (metres) and its box.
fn long_axis(mesh: &TriMesh, tri: u32) -> (usize, f64, Aabb) {
    let b = mesh.triangle(tri).local_aabb();
    let e = b.extents();
    let a = e.imax();
    (a, e[a], b)
}

/// Every triangle's longest box extent, partly reordered, and their median (metres).
fn longest_extents(mesh: &TriMesh) -> (Vec<f64>, f64) {
    let n = mesh.indices().len() as u32;
    let mut ext: Vec<f64> = (0..n).map(|t| long_axis(mesh, t).1).collect();
    let mid = ext.len() / 2;
    let median = match ext.is_empty() {
        true => 0.0,
        false => *ext.select_nth_unstable_by(mid, f64::total_cmp).1,
    };
    (ext, median)
}

impl WalkTree {
    /// `None`: no triangle needs splitting (the mesh's own BVH serves).
    fn new(mesh: &TriMesh) -> Option<Self> {
        let n = mesh.indices().len();
        if n >= PIECE_BIT as usize {
            return None;
        }
        let (ext, median) = longest_extents(mesh);
        let diag = mesh.local_aabb().extents().norm();
        let mut len = (SPLIT_OVER_MEDIAN * median).max(SPLIT_OVER_DIAGONAL * diag);
        if !(len > 0.0 && len.is_finite()) {
            return None;
        }
        // At most SPLIT_MAX_LEAVES leaves per triangle in all, and SPLIT_MAX_PIECES per
        // triangle: a mesh of one huge triangle among tiny ones (fuzzed meshes) gets a longer
        // split length, not millions of leaves.
        let pieces = |len: f64, e: f64| (e / len).ceil().clamp(1.0, SPLIT_MAX_PIECES);
        while ext.iter().map(|&e| pieces(len, e)).sum::<f64>() > SPLIT_MAX_LEAVES * n as f64 {
            len *= 2.0;
        }
        let mut leaves: Vec<(usize, Aabb)> = Vec::with_capacity(n);
        // Each leaf's points (a triangle, or the polygon of its piece), for the OBB tree.
        let (mut starts, mut points) = (vec![0u32], Vec::with_capacity(3 * n));
        let mut piece_tri: Vec<u32> = Vec::with_capacity(n);
        let mut any = false;
        for tri in 0..n as u32 {
            let (a, e, b) = long_axis(mesh, tri);
            let k = pieces(len, e);
            if !(k > 1.0) {
                let t = mesh.triangle(tri);
                points.extend([t.a.coords, t.b.coords, t.c.coords]);
                starts.push(points.len() as u32);
                leaves.push((piece_tri.len(), b));
                piece_tri.push(tri);
                continue;
            }
            any = true;
            let t = mesh.triangle(tri);
            let k = k as usize;
            for i in 0..k {
                let lo = b.mins[a] + e * i as f64 / k as f64;
                let hi = if i + 1 == k {
                    b.maxs[a]
                } else {
                    b.mins[a] + e * (i + 1) as f64 / k as f64
                };
                let (pts, m) = clipped_polygon(&[t.a, t.b, t.c], a, lo, hi);
                if let Some(pb) = polygon_box(&pts[..m]) {
                    points.extend(pts[..m].iter().map(|p| p.coords));
                    starts.push(points.len() as u32);
                    leaves.push((piece_tri.len(), pb));
                    piece_tri.push(tri | PIECE_BIT);
                }
            }
        }
        if !any {
            return None;
        }
        let for_exact = piece_tri.len() as f64 >= EXACT_SPLIT_LEAVES * n as f64;
        Some(WalkTree {
            bvh: parry3d_f64::partitioning::Bvh::from_iter(
                parry3d_f64::partitioning::BvhBuildStrategy::Binned,
                leaves,
            ),
            exact: for_exact.then(|| ObbTree::new(&starts, &points)).flatten(),
            piece_tri,
        })
    }
}

/// The polygon of the part of a triangle within `lo <= x[axis] <= hi` (`m` points; 0: empty).
fn clipped_polygon(
    v: &[Point<Real>; 3],
    axis: usize,
    lo: f64,
    hi: f64,
) -> ([Point<Real>; 9], usize) {
    // (at most 3 vertices and 2 crossings per edge; 5 in fact)
    let (mut pts, mut n) = ([Point::origin(); 9], 0);
    for i in 0..3 {
        let (p, q) = (v[i], v[(i + 1) % 3]);
        if p[axis] >= lo && p[axis] <= hi {
            (pts[n], n) = (p, n + 1);
        }
        // Where the edge crosses each bounding plane.
        for c in [lo, hi] {
            if (p[axis] - c) * (q[axis] - c) < 0.0 {
                let s = (c - p[axis]) / (q[axis] - p[axis]);
                (pts[n], n) = (p + (q - p) * s, n + 1);
            }
        }
    }
    (pts, n)
}

/// The box of a clipped polygon (`None`: empty), loosened by a rounding margin so that the
/// pieces' boxes cover the triangle.
fn polygon_box(pts: &[Point<Real>]) -> Option<parry3d_f64::bounding_volume::Aabb> {
    if pts.is_empty() {
        return None;
    }
    let b = parry3d_f64::bounding_volume::Aabb::from_points(pts.iter().copied());
    let m = 1e-12 * (1.0 + b.maxs.coords.amax().max(b.mins.coords.amax()));
    Some(parry3d_f64::bounding_volume::BoundingVolume::loosened(
        &b, m,
    ))
}

/// The object's convex hull as a vertex graph, for support queries by hill climbing: the
/// mesh lies inside it, so the gap from a convex part to the hull (one GJK) is a lower bound
/// on its gap to the mesh, exact for convex objects. Built once per object.
#[derive(Clone, Debug)]
pub struct ConvexHull {
    points: Vec<Point<Real>>,
    /// Neighbours of vertex `i`: `adj[adj_start[i]..adj_start[i + 1]]`.
    adj_start: Vec<u32>,
    adj: Vec<u32>,
    /// Cube map of start vertices: cell (face, i, j) of [`HULL_MAP_N`]^2 per cube face holds
    /// the support vertex of the cell's central direction, so a climb takes a step or two.
    start: Vec<u32>,
    /// Volume (cubic metres).
    volume_m3: f64,
    /// The vertices' box (object frame).
    aabb: Aabb,
}

/// Cells per cube-face side of [`ConvexHull`]'s start map (~3 degrees per cell).
const HULL_MAP_N: usize = 32;

/// Cube-map cell of a direction (any length): the face of its largest component, then the
/// other two components over it, each from [-1, 1] to 0..HULL_MAP_N.
#[inline]
fn hull_map_cell(dir: &nalgebra::Vector3<f64>) -> usize {
    let (ax, ay, az) = (dir.x.abs(), dir.y.abs(), dir.z.abs());
    let (face, m, u, v) = if ax >= ay && ax >= az {
        (if dir.x >= 0.0 { 0 } else { 1 }, ax, dir.y, dir.z)
    } else if ay >= az {
        (if dir.y >= 0.0 { 2 } else { 3 }, ay, dir.x, dir.z)
    } else {
        (if dir.z >= 0.0 { 4 } else { 5 }, az, dir.x, dir.y)
    };
    if m.is_nan() || m <= 0.0 {
        return 0; // zero or NaN direction: any start is sound, the climb decides
    }
    let n = HULL_MAP_N as f64;
    let idx = |w: f64| (((w / m + 1.0) * 0.5 * n) as usize).min(HULL_MAP_N - 1);
    (face * HULL_MAP_N + idx(u)) * HULL_MAP_N + idx(v)
}

/// The central direction of cube-map cell `cell` of `n`^2 per face (the layout of
/// [`hull_map_cell`] at `n = HULL_MAP_N`).
fn hull_map_dir(cell: usize, n: usize) -> nalgebra::Vector3<f64> {
    let (face, i, j) = (cell / (n * n), (cell / n) % n, cell % n);
    let (u, v) = (
        (2.0 * i as f64 + 1.0) / n as f64 - 1.0,
        (2.0 * j as f64 + 1.0) / n as f64 - 1.0,
    );
    let sgn = if face % 2 == 0 { 1.0 } else { -1.0 };
    match face / 2 {
        0 => nalgebra::Vector3::new(sgn, u, v),
        1 => nalgebra::Vector3::new(u, sgn, v),
        _ => nalgebra::Vector3::new(u, v, sgn),
    }
}

impl ConvexHull {
    /// `None` when parry cannot build a hull (degenerate input) or the one it builds fails
    /// the containment check.
    fn new(points: &[Point<Real>]) -> Option<Self> {
        // parry's hull of a nearly flat cloud can drop vertices or have a vertex graph on
        // which hill climbing stops short (fuzzing found a plate 1e-5 as thick as wide whose
        // support missed by its full width), and the containment check below probes only
        // 64 directions: use no hull (the exact BVH path) for clouds thinner than 1e-3 (a
        // needle-like cloud, a 6 nm ball with a 7 um spike, missed along its thin axis too).
        if is_nearly_flat(points) {
            return None;
        }
        let (hp, tris) = parry_hull(points)?;
        Self::from_parts(points, hp, tris)
    }

    /// The hull of a convex piece's points, checked against every point: parry's hull of a
    /// cloud with many coplanar and collinear points (a subdivided cylinder with its flat
    /// cap) can be wrong by centimetres, and 64 directions need not see it. It is built from
    /// the points extreme along 384 directions, then, in rounds, from those and every point
    /// found beyond the last hull, until every point lies within [`HULL_SLACK_M`] of it
    /// ([`HullFacets::locate`]); each round's facets must make a closed, locally convex
    /// surface around their centroid. The points go to parry jittered by 1e-11 of the cloud's
    /// size (its quickhull took tens of milliseconds on a few thousand coplanar points), far
    /// below the slack. `None` when a round fails or 16 do not settle (flat clouds too).
    fn verified(points: &[Point<Real>]) -> Option<Self> {
        if is_nearly_flat(points) {
            return None;
        }
        let mut pick = extreme_points(points);
        let mut settled = vec![false; points.len()];
        let jit = jitter_scale(points);
        for _round in 0..16 {
            pick.sort_unstable();
            pick.dedup();
            // (jittered by a hash of the index, 1e-11 of the cloud's size: parry's quickhull
            // slows to tens of milliseconds on a few thousand coplanar points)
            let sub = jittered(points, &pick, jit);
            let (hp, tris) = parry_hull(&sub)?;
            let facets = HullFacets::new(&hp, &tris)?;
            // (every point beyond by more than the slack joins; a point once within it stays
            // so, the hulls only grow)
            let mut outside: Vec<u32> = Vec::new();
            for &i in &pick {
                settled[i as usize] = true;
            }
            for (i, p) in points.iter().enumerate() {
                if settled[i] {
                    continue;
                }
                if facets.locate(&p.coords)? > HULL_SLACK_M {
                    outside.push(i as u32);
                } else {
                    settled[i] = true;
                }
            }
            if outside.is_empty() {
                // (the last hull against every point, its own picks and those settled by
                // earlier rounds too: parry's hull need not hold its input)
                for p in points {
                    if facets.locate(&p.coords)? > HULL_SLACK_M {
                        return None;
                    }
                }
                return Self::from_parts(points, hp, tris);
            }
            pick.extend(outside);
        }
        None
    }

    /// The hull from parry's vertices and facets: the vertex graph, the start map and the
    /// containment check of [`ConvexHull::new`].
    fn from_parts(
        points: &[Point<Real>],
        hp: Vec<Point<Real>>,
        tris: Vec<[u32; 3]>,
    ) -> Option<Self> {
        if hp.is_empty() || tris.is_empty() || hp.len() > u32::MAX as usize {
            return None;
        }
        let mut nb: Vec<Vec<u32>> = vec![Vec::new(); hp.len()];
        for t in &tris {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                if a as usize >= hp.len() || b as usize >= hp.len() {
                    return None;
                }
                nb[a as usize].push(b);
                nb[b as usize].push(a);
            }
        }
        let (mut adj_start, mut adj) = (Vec::with_capacity(hp.len() + 1), Vec::new());
        for mut n in nb {
            n.sort_unstable();
            n.dedup();
            adj_start.push(adj.len() as u32);
            adj.extend(n);
        }
        adj_start.push(adj.len() as u32);
        let volume_m3 = hull_volume(&hp, &tris);
        let aabb = Aabb::from_points(hp.iter().copied());
        let mut hull = ConvexHull {
            points: hp,
            adj_start,
            adj,
            start: Vec::new(),
            volume_m3,
            aabb,
        };
        let n = HULL_MAP_N;
        let mut start = vec![0u32; 6 * n * n];
        let mut at = 0u32;
        for (cell, slot) in start.iter_mut().enumerate() {
            let dir = hull_map_dir(cell, n);
            *slot = hull.climb(&dir, at);
            at = *slot;
        }
        hull.start = start;
        // Containment check along spread directions: hill climbing must reach every
        // vertex's extreme, else the hull (or its graph) is unsound and is not used.
        let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
        let k = 64;
        for i in 0..k {
            let z = 1.0 - (2.0 * i as f64 + 1.0) / k as f64;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let (sn, cs) = (golden * i as f64).sin_cos();
            let dir = nalgebra::Vector3::new(r * cs, r * sn, z);
            let true_max = points
                .iter()
                .map(|p| p.coords.dot(&dir))
                .fold(f64::NEG_INFINITY, f64::max);
            let v = hull.support(&dir);
            if hull.points[v as usize].coords.dot(&dir) < true_max - HULL_SLACK_M {
                return None;
            }
        }
        Some(hull)
    }

    /// Index of a hull vertex maximizing `p . dir`: hill climbing from the start map's
    /// vertex for the direction (on a convex polytope's vertex graph a local maximum is the
    /// global one).
    #[inline]
    pub fn support(&self, dir: &nalgebra::Vector3<f64>) -> u32 {
        let from = self.start.get(hull_map_cell(dir)).copied().unwrap_or(0);
        self.climb(dir, from)
    }

    fn climb(&self, dir: &nalgebra::Vector3<f64>, from: u32) -> u32 {
        let mut v = from;
        let mut best = self.points[v as usize].coords.dot(dir);
        loop {
            let (s, e) = (
                self.adj_start[v as usize] as usize,
                self.adj_start[v as usize + 1] as usize,
            );
            let mut next = v;
            for &n in &self.adj[s..e] {
                let d = self.points[n as usize].coords.dot(dir);
                if d > best {
                    best = d;
                    next = n;
                }
            }
            if next == v {
                return v;
            }
            v = next;
        }
    }

    pub fn points(&self) -> &[Point<Real>] {
        &self.points
    }

    /// Volume (cubic metres).
    pub fn volume_m3(&self) -> f64 {
        self.volume_m3
    }

    /// The box of its vertices (object frame).
    pub fn aabb(&self) -> &Aabb {
        &self.aabb
    }
}

/// The points extreme along the 384 central directions of an 8 x 8 cube map (of equals, the
/// first).
fn extreme_points(points: &[Point<Real>]) -> Vec<u32> {
    let n = 8;
    (0..6 * n * n)
        .map(|cell| {
            let dir = hull_map_dir(cell, n);
            (0..points.len() as u32)
                .max_by(|&a, &b| {
                    points[a as usize]
                        .coords
                        .dot(&dir)
                        .total_cmp(&points[b as usize].coords.dot(&dir))
                        .then(b.cmp(&a))
                })
                .unwrap_or(0)
        })
        .collect()
}

/// The jitter of the points given to parry: 1e-11 of the cloud's widest extent (metres).
fn jitter_scale(points: &[Point<Real>]) -> f64 {
    1e-11 * Aabb::from_points(points.iter().copied()).extents().amax()
}

/// Volume (cubic metres) of the hull of [`extreme_points`]: at most the whole hull's (up to
/// the jitter), for a decision that need not build it. 0 where parry fails.
fn extreme_hull_volume(points: &[Point<Real>]) -> f64 {
    let sub = jittered(points, &extreme_points(points), jitter_scale(points));
    parry_hull(&sub).map_or(0.0, |(hp, tris)| hull_volume(&hp, &tris))
}

/// Volume (cubic metres) enclosed by closed facets (parry's orientation: the absolute sum).
fn hull_volume(hp: &[Point<Real>], tris: &[[u32; 3]]) -> f64 {
    tris.iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| hp[i as usize].coords);
            a.dot(&b.cross(&c))
        })
        .sum::<f64>()
        .abs()
        / 6.0
}

/// Points `ids` of `points`, each moved by its [`jitter`] times `jit` (metres).
fn jittered(points: &[Point<Real>], ids: &[u32], jit: f64) -> Vec<Point<Real>> {
    ids.iter()
        .map(|&i| points[i as usize] + jitter(i) * jit)
        .collect()
}

/// A pseudo-random vector in the unit cube, from `i` (a splitmix64 hash): deterministic.
fn jitter(i: u32) -> nalgebra::Vector3<f64> {
    let mut z = (i as u64).wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut next = || {
        z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut x = z;
        x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        x ^= x >> 31;
        (x >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    nalgebra::Vector3::new(next(), next(), next())
}

/// parry's convex hull (vertices, facets), `None` where it fails or panics.
fn parry_hull(points: &[Point<Real>]) -> Option<(Vec<Point<Real>>, Vec<[u32; 3]>)> {
    std::panic::catch_unwind(|| parry3d_f64::transformation::try_convex_hull(points))
        .ok()?
        .ok()
}

/// A hull's facets for point location: planes (unit outward normal, offset), the neighbour
/// across each edge, a centre strictly inside, and a start facet per direction cell.
struct HullFacets<'h> {
    hp: &'h [Point<Real>],
    tris: &'h [[u32; 3]],
    planes: Vec<(nalgebra::Vector3<f64>, f64)>,
    /// `nbr[f][k]`: the facet across edge `(tris[f][k], tris[f][k + 1])`.
    nbr: Vec<[u32; 3]>,
    centre: nalgebra::Vector3<f64>,
    /// Per cube-map cell ([`hull_map_cell`]): the facet its central ray leaves by.
    cells: Vec<u32>,
}

impl<'h> HullFacets<'h> {
    /// `None` unless the facets make one closed surface (every edge in two facets, opposite
    /// ways; every facet reached from the first), locally convex (across every edge the
    /// neighbour's far vertex lies below the plane, to 1e-10 of the hull's size) around the
    /// vertices' centroid (strictly below every plane): a closed, connected, locally convex
    /// surface bounds a convex body.
    fn new(hp: &'h [Point<Real>], tris: &'h [[u32; 3]]) -> Option<Self> {
        if hp.is_empty() || tris.is_empty() || tris.len() >= u32::MAX as usize {
            return None;
        }
        let mut edges: Vec<(u32, u32, u32, u32)> = tris
            .iter()
            .enumerate()
            .flat_map(|(f, t)| (0..3).map(move |k| (t[k], t[(k + 1) % 3], f as u32, k as u32)))
            .collect();
        edges.sort_unstable();
        if edges
            .windows(2)
            .any(|w| (w[0].0, w[0].1) == (w[1].0, w[1].1))
        {
            return None;
        }
        let mut nbr = vec![[u32::MAX; 3]; tris.len()];
        for &(a, b, f, k) in &edges {
            let i = edges.binary_search_by(|e| (e.0, e.1).cmp(&(b, a))).ok()?;
            nbr[f as usize][k as usize] = edges[i].2;
        }
        let centre = hp.iter().map(|p| p.coords).sum::<nalgebra::Vector3<f64>>() / hp.len() as f64;
        let mut planes = Vec::with_capacity(tris.len());
        for t in tris {
            let [a, b, c] = t.map(|i| hp.get(i as usize).map(|p| p.coords));
            let (a, b, c) = (a?, b?, c?);
            let nrm = (b - a).cross(&(c - a)).try_normalize(0.0)?;
            let off = nrm.dot(&a);
            if !(off - nrm.dot(&centre) > HULL_SLACK_M) {
                return None;
            }
            planes.push((nrm, off));
        }
        // (convex to rounding, 1e-10 of the hull's size: a slack per edge could add up
        // across many facets to a dent that hill climbing stops in)
        let tol = 1e-10 * Aabb::from_points(hp.iter().copied()).extents().amax();
        for (f, t) in tris.iter().enumerate() {
            let (nrm, off) = planes[f];
            for k in 0..3 {
                let g = &tris[nbr[f][k] as usize];
                let (a, b) = (t[k], t[(k + 1) % 3]);
                let far = g.iter().find(|&&v| v != a && v != b)?;
                if nrm.dot(&hp[*far as usize].coords) - off > tol {
                    return None;
                }
            }
        }
        // (one surface: every facet reached from the first across edges)
        let mut seen = vec![false; tris.len()];
        let mut todo = vec![0usize];
        seen[0] = true;
        while let Some(f) = todo.pop() {
            for &g in &nbr[f] {
                if !seen[g as usize] {
                    seen[g as usize] = true;
                    todo.push(g as usize);
                }
            }
        }
        if seen.contains(&false) {
            return None;
        }
        let mut h = HullFacets {
            hp,
            tris,
            planes,
            nbr,
            centre,
            cells: Vec::new(),
        };
        let mut at = 0usize;
        h.cells = (0..6 * HULL_MAP_N * HULL_MAP_N)
            .map(|cell| {
                at = h.walk(&hull_map_dir(cell, HULL_MAP_N), at).unwrap_or(at);
                at as u32
            })
            .collect();
        Some(h)
    }

    /// The facet whose cone from the centre holds the direction `u`: a walk from facet
    /// `from` over the neighbours, not straight back, and where it does not end within 64
    /// steps (a walk over a triangulation that is not Delaunay can cycle) a scan of every
    /// facet. Within rounding of a cone's side counts as inside (a hull vertex lies on the
    /// sides of every facet around it). `None`: no facet holds it (degenerate).
    fn walk(&self, u: &nalgebra::Vector3<f64>, from: usize) -> Option<usize> {
        let un = u.norm();
        let side = |w: &[nalgebra::Vector3<f64>; 3], k: usize| {
            let c = w[k].cross(&w[(k + 1) % 3]);
            let s = c.dot(u);
            if s < -1e-12 * c.norm() * un {
                s
            } else {
                0.0
            }
        };
        let corners = |f: usize| self.tris[f].map(|i| self.hp[i as usize].coords - self.centre);
        // (the side it lies most beyond, 3 for none)
        let beyond = |f: usize| {
            let w = corners(f);
            (0..3)
                .fold((0.0f64, 3), |(m, kk), k| {
                    let s = side(&w, k);
                    if s < m {
                        (s, k)
                    } else {
                        (m, kk)
                    }
                })
                .1
        };
        let (mut f, mut prev) = (from.min(self.tris.len() - 1), usize::MAX);
        for _ in 0..64 {
            let k = beyond(f);
            if k == 3 {
                return Some(f);
            }
            let mut next = self.nbr[f][k] as usize;
            if next == prev {
                let w = corners(f);
                if let Some(j) =
                    (0..3).find(|&j| j != k && side(&w, j) < 0.0 && self.nbr[f][j] as usize != prev)
                {
                    next = self.nbr[f][j] as usize;
                }
            }
            (prev, f) = (f, next);
        }
        (0..self.tris.len()).find(|&f| beyond(f) == 3)
    }

    /// A bound on `p`'s distance from the hull (0 inside): a point outside a convex body lies
    /// beyond the facet its ray from an inner point leaves by, and no farther from the body
    /// than its height above that plane times the ray's length over the centre's depth below
    /// it. `None`: no facet found (degenerate).
    fn locate(&self, p: &nalgebra::Vector3<f64>) -> Option<f64> {
        let u = p - self.centre;
        let f = self.walk(&u, self.cells[hull_map_cell(&u)] as usize)?;
        let (nrm, off) = self.planes[f];
        let d = nrm.dot(p) - off;
        Some(if d > 0.0 {
            d * u.norm() / (off - nrm.dot(&self.centre))
        } else {
            0.0
        })
    }
}

/// True when the cloud's thinnest extent is below 1e-3 of its widest, measured along its
/// principal axes (a plate or a needle), or its covariance eigenvalues say so (below 1e-6 of
/// the largest), or it has fewer than 4 points. Extents as well as eigenvalues: a few far
/// vertices (a 7 um spike on a 6 nm ball) widen the cloud without moving the covariance.
fn is_nearly_flat(points: &[Point<Real>]) -> bool {
    if points.len() < 4 {
        return true;
    }
    let n = points.len() as f64;
    let c = points
        .iter()
        .fold(nalgebra::Vector3::zeros(), |a, p| a + p.coords)
        / n;
    let cov = points.iter().fold(nalgebra::Matrix3::zeros(), |a, p| {
        let d = p.coords - c;
        a + d * d.transpose()
    }) / n;
    let eig = cov.symmetric_eigen();
    let ev = eig.eigenvalues;
    if !(ev.min() > 1e-6 * ev.max() && ev.max() > 0.0) {
        return true;
    }
    let extent = |k: usize| {
        let axis = eig.eigenvectors.column(k);
        let (lo, hi) = points
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                let x = (p.coords - c).dot(&axis);
                (lo.min(x), hi.max(x))
            });
        hi - lo
    };
    let e = [extent(0), extent(1), extent(2)];
    let widest = e[0].max(e[1]).max(e[2]);
    !(e[0].min(e[1]).min(e[2]) >= 1e-3 * widest && widest > 0.0)
}

/// Largest accepted vertex coordinate (metres). Areas square edge products and volumes
/// cube coordinates; below 1e50 m every such product (up to the sixth power) stays finite,
/// far beyond any graspable object (the Barrett grasps 1e-2 to 3e-1 m).
pub const MAX_VERTEX_COORDINATE_M: f64 = 1e50;

/// Rounding allowance (metres) of hull support values: gap lower bounds from the hull are
/// lowered by it (far below the 25 um contact tolerance).
pub const HULL_SLACK_M: f64 = 1e-9;

impl GraspObject {
    /// Builds an object from vertices (metres, object frame) and triangles (vertex indices,
    /// counter-clockwise seen from outside) with the default [`ObjectOptions`].
    ///
    /// Fails (never panics) on empty input, non-finite coordinates, out-of-range indices or a
    /// mesh whose triangles are all degenerate.
    pub fn new(vertices: Vec<[f64; 3]>, triangles: Vec<[u32; 3]>) -> Result<Self, ObjectError> {
        Self::with_options(vertices, triangles, &ObjectOptions::default())
    }

    /// As [`new`](Self::new), with explicit options (merge tolerance, CoG / radius overrides).
    pub fn with_options(
        vertices: Vec<[f64; 3]>,
        triangles: Vec<[u32; 3]>,
        opts: &ObjectOptions,
    ) -> Result<Self, ObjectError> {
        validate(&vertices, &triangles)?;
        if !(opts.merge_tolerance_m.is_finite() && opts.merge_tolerance_m >= 0.0) {
            return Err(ObjectError::InvalidOption(format!(
                "merge_tolerance_m must be finite and >= 0, got {}",
                opts.merge_tolerance_m
            )));
        }
        if let Some(c) = opts.cog_override {
            if c.iter().any(|v| !v.is_finite()) {
                return Err(ObjectError::InvalidOption(format!(
                    "cog_override has a non-finite coordinate: {c:?}"
                )));
            }
        }
        if let Some(r) = opts.max_radius_override_m {
            if !(r.is_finite() && r > 0.0) {
                return Err(ObjectError::InvalidOption(format!(
                    "max_radius_override_m must be finite and > 0, got {r}"
                )));
            }
        }

        let (points, tris, mut report) = repair(&vertices, &triangles, opts.merge_tolerance_m)?;
        let topo = edge_topology(&tris);
        report.boundary_edges = topo.boundary_edges;
        report.non_manifold_edges = topo.non_manifold_edges;
        let watertight = topo.boundary_edges == 0 && topo.non_manifold_edges == 0;

        let mut tris = tris;
        if watertight && signed_volume(&points, &tris) < 0.0 {
            for t in tris.iter_mut() {
                t.swap(0, 1);
            }
            report.flipped_orientation = true;
        }

        let surface_area_m2 = tris.iter().map(|t| tri_area(&points, t)).sum::<f64>();
        let cog = match opts.cog_override {
            Some(c) => Point::new(c[0], c[1], c[2]),
            // Non-empty after repair, all triangles with positive area: the centroid exists.
            None => {
                surface_centroid(&points, &tris).ok_or(ObjectError::AllTrianglesDegenerate {
                    n_triangles: triangles.len(),
                })?
            }
        };
        let max_radius_m = match opts.max_radius_override_m {
            Some(r) => r,
            None => max_radius(&points, &cog),
        };
        if max_radius_m.is_nan() || max_radius_m <= 0.0 {
            return Err(ObjectError::InvalidOption(
                "max radius is 0 (every vertex is at the centre of gravity); give max_radius_override_m".into(),
            ));
        }
        if !max_radius_m.is_finite() {
            // Finite vertices and CoG can still be too far apart for f64 (huge cog_override).
            return Err(ObjectError::InvalidOption(format!(
                "max radius (largest vertex distance from the centre of gravity {:?}) overflows: check the CoG and units",
                cog.coords.as_slice()
            )));
        }

        // Repair already merged and filtered, so parry is asked only for the BVH and,
        // for closed meshes, the pseudo-normals behind inside/outside tests.
        let flags = if watertight {
            TriMeshFlags::ORIENTED
        } else {
            TriMeshFlags::empty()
        };
        let mesh = TriMesh::with_flags(points, tris, flags).map_err(|e| {
            ObjectError::InvalidOption(format!("parry rejected the repaired mesh: {e}"))
        })?;

        Ok(Self {
            mesh,
            cog,
            max_radius_m,
            surface_area_m2,
            watertight,
            report,
            hull: std::sync::OnceLock::new(),
            walk: std::sync::OnceLock::new(),
            coarse: std::sync::OnceLock::new(),
            plain_obb: std::sync::OnceLock::new(),
            pieces: std::sync::OnceLock::new(),
        })
    }

    /// The parry mesh (object frame, metres) with its BVH.
    pub fn mesh(&self) -> &TriMesh {
        &self.mesh
    }

    /// The convex hull behind the cheap gap lower bound of the collision casts, built on the
    /// first call (`None` when parry cannot build one, e.g. from collinear points; a flat
    /// mesh gives a flat hull, still sound).
    pub fn convex_hull(&self) -> Option<&ConvexHull> {
        self.hull
            .get_or_init(|| ConvexHull::new(self.mesh.vertices()))
            .as_ref()
    }

    /// The hulls of the mesh's convex pieces (see the `pieces` module), built on the first
    /// call: the triangles split across concave edges into at most [`PIECES_MAX`] pieces, each
    /// bounded by its own hull. Empty, and the casts bound the gap by the whole hull, when the
    /// mesh is not watertight (no outward orientation to tell concave edges by), is one
    /// region, a piece has no hull (a flat one), or the pieces' hulls fill more than
    /// [`PIECES_MAX_VOLUME_FRACTION`] of the whole hull's volume.
    pub fn convex_pieces(&self) -> &[ConvexHull] {
        self.pieces.get_or_init(|| {
            let Some(whole) = self.convex_hull().filter(|_| self.watertight) else {
                return Vec::new();
            };
            let v: Vec<[f64; 3]> = self
                .mesh
                .vertices()
                .iter()
                .map(|p| p.coords.into())
                .collect();
            let idx = self.mesh.indices();
            let regions = pieces::regions(&v, idx);
            if regions.len() < 2 {
                return Vec::new();
            }
            // (the distinct vertices of some triangles)
            let points_of = |tris: &[u32]| {
                let mut ids: Vec<u32> = tris.iter().flat_map(|&t| idx[t as usize]).collect();
                ids.sort_unstable();
                ids.dedup();
                ids.iter()
                    .map(|&i| self.mesh.vertices()[i as usize])
                    .collect::<Vec<Point<Real>>>()
            };
            let hull_of = |tris: &[u32]| ConvexHull::verified(&points_of(tris));
            // (a region with no hull, a flat one, joins the rest)
            let (mut hulls, mut rest) = (Vec::new(), Vec::new());
            for r in regions {
                match (hulls.len() + 1 < PIECES_MAX)
                    .then(|| hull_of(&r))
                    .flatten()
                {
                    Some(h) => hulls.push(h),
                    None => rest.extend(r),
                }
            }
            let limit = PIECES_MAX_VOLUME_FRACTION * whole.volume_m3;
            let sum: f64 = hulls.iter().map(|h| h.volume_m3).sum();
            if !rest.is_empty() {
                rest.sort_unstable();
                // (the rest of many small regions, a bumpy ball's, spans about the whole hull:
                // known from 384 of its points before its hull is built and checked)
                if sum + extreme_hull_volume(&points_of(&rest)) > limit {
                    return Vec::new();
                }
                match hull_of(&rest) {
                    Some(h) => hulls.push(h),
                    None => return Vec::new(),
                }
            }
            if hulls.len() < 2 {
                return Vec::new();
            }
            let sum: f64 = hulls.iter().map(|h| h.volume_m3).sum();
            if sum <= limit {
                hulls
            } else {
                Vec::new()
            }
        })
    }

    /// The BVH the collision walks descend: the mesh's own, or, when the mesh has triangles
    /// far longer than most (a cylinder meshed as full-length strips, as CAD exports are), one
    /// whose leaves are pieces of them (see [`WalkTree`]), built on the first call.
    pub fn walk_tree(&self) -> WalkTreeRef<'_> {
        match self.walk.get_or_init(|| WalkTree::new(&self.mesh)).as_ref() {
            Some(w) => WalkTreeRef {
                bvh: &w.bvh,
                piece_tri: Some(&w.piece_tri),
                obb: None,
            },
            None => WalkTreeRef {
                bvh: self.mesh.bvh(),
                piece_tri: None,
                obb: None,
            },
        }
    }

    /// A few boxes that together hold the mesh, tighter than its one box (a mallet's head and
    /// handle apart): the boxes of the highest nodes of [`GraspObject::walk_tree`] at most
    /// 1/k as wide as the whole (box diagonals), for the largest k that keeps them to at
    /// most [`COARSE_BOXES`]; built on the first call.
    pub fn coarse_boxes(&self) -> &[Aabb] {
        self.coarse.get_or_init(|| {
            let bvh = self.walk_tree().bvh;
            // (the boxes, and whether they are all leaves: then no larger k changes them)
            let cut = |k: f64| {
                let small = bvh.root_aabb().extents().norm() / k;
                let (mut boxes, mut leaves) = (Vec::new(), true);
                bvh.traverse(|node| {
                    if node.is_leaf() || (node.maxs() - node.mins()).norm() <= small {
                        boxes.push(node.aabb());
                        leaves &= node.is_leaf();
                        TraversalAction::Prune
                    } else {
                        TraversalAction::Continue
                    }
                });
                (boxes, leaves)
            };
            let mut best = vec![self.mesh.local_aabb()];
            for k in 2..=64 {
                let (boxes, leaves) = cut(k as f64);
                if boxes.len() > COARSE_BOXES {
                    break;
                }
                best = boxes;
                if leaves {
                    break;
                }
            }
            best
        })
    }

    /// Has [`GraspObject::walk_tree`] been built (tests: the walks used it)?
    #[cfg(test)]
    pub(crate) fn walk_tree_built(&self) -> bool {
        self.walk.get().is_some()
    }

    /// The tree for exact gap walks: [`GraspObject::walk_tree`]'s leaves under its OBB tree
    /// where its pieces make at least [`EXACT_SPLIT_LEAVES`] leaves per triangle (a mesh
    /// mostly of long strips), else the mesh's own BVH. Warm-started at the closest triangle,
    /// an exact walk opens every leaf within the part's gap, and the pieces of the long
    /// triangles the part lies over are that many more leaves: on a mesh of a few long strips
    /// among small triangles (the mug's body) they cost more than their tight boxes save
    /// (+10 % instructions per simulation), on one mostly of strips (a 37k-triangle mallet,
    /// 2.3 leaves per triangle) they save 22 %, and the oriented boxes of its curved patches
    /// 15-25 % more (BENCHMARKS.md). Any other mesh gets an OBB tree over its own triangles
    /// (built on the first call): a finger over an 82k-triangle bumpy ball opened hundreds of
    /// axis-aligned boxes per walk, as thick as they are wide where the surface is off the
    /// axes. The walks resume from where the part's last walk stopped (`WalkFront` in the
    /// pipeline's scene), so a node is seldom costed twice and its dearer test no longer costs
    /// more than it saves on small meshes too (BENCHMARKS.md: with the resumed walks, -7.5 %
    /// instructions over the suite's 72 cases, -18 to +12 % each; without the tree below 10k
    /// they gave -0.4 %).
    pub fn exact_walk_tree(&self) -> WalkTreeRef<'_> {
        let t = self.walk_tree();
        match self.walk.get() {
            Some(Some(w)) if w.exact.is_some() => WalkTreeRef {
                obb: w.exact.as_ref(),
                ..t
            },
            _ => WalkTreeRef {
                bvh: self.mesh.bvh(),
                piece_tri: None,
                obb: self
                    .plain_obb
                    .get_or_init(|| {
                        let (v, idx) = (self.mesh.vertices(), self.mesh.indices());
                        let starts: Vec<u32> = (0..=idx.len() as u32).map(|i| 3 * i).collect();
                        let points: Vec<_> = idx
                            .iter()
                            .flat_map(|t| t.map(|i| v[i as usize].coords))
                            .collect();
                        ObbTree::new(&starts, &points)
                    })
                    .as_ref(),
            },
        }
    }

    /// The tree the final contacts' triangle search descends, when it is not the BVH: the OBB
    /// tree of [`GraspObject::exact_walk_tree`] for a mesh of at least
    /// [`NEAR_OBB_MIN_TRIANGLES`] with no split triangles (its leaves are the mesh's own
    /// triangles). A box around a long triangle tilted off the axes is as thick as the
    /// triangle is long, and so is every BVH node above a patch of them: on an ellipsoid of 16
    /// bands by 600 sectors the search opened 955 nodes per part for 90 within the part's box,
    /// the OBB tree 244. Over the small triangles of a fine mesh the OBB tree opened about as
    /// many nodes as the BVH at twice the cost each, until the search took the part's
    /// supporting plane (`triangles_near` in the pipeline's scene): an oriented box over a
    /// curved patch is thin along its normal, so the plane cuts it where an axis-aligned box
    /// still reaches the part (BENCHMARKS.md: -7 % instructions per simulation on an 82k bumpy
    /// ball, -5 to -9 % on a 37k torus). Over split pieces the tree gained nothing (+1 to +5 %
    /// on the mallets), and below 10k triangles it was as often a loss as a gain.
    pub(crate) fn near_obb(&self) -> Option<&ObbTree> {
        if self.mesh.indices().len() < NEAR_OBB_MIN_TRIANGLES || self.walk_tree().split() {
            return None;
        }
        self.exact_walk_tree().obb
    }

    /// Repaired vertices (object frame, metres).
    pub fn vertices(&self) -> &[Point<Real>] {
        self.mesh.vertices()
    }

    /// Repaired triangles, outward counter-clockwise when the mesh is watertight.
    pub fn triangles(&self) -> &[[u32; 3]] {
        self.mesh.indices()
    }

    /// Centre of gravity (object frame, metres): the surface centroid unless overridden.
    pub fn center_of_gravity(&self) -> Point<Real> {
        self.cog
    }

    /// Max radius (metres): largest vertex distance from the CoG unless overridden; GraspIt!'s
    /// torque scale rho.
    pub fn max_radius_m(&self) -> f64 {
        self.max_radius_m
    }

    /// The torque normalisation of the quality engine for this object (CoG, max radius).
    pub fn torque_scale(&self) -> TorqueScale {
        TorqueScale {
            center: [self.cog.x, self.cog.y, self.cog.z],
            radius_m: self.max_radius_m,
        }
    }

    /// Total surface area (square metres).
    pub fn surface_area_m2(&self) -> f64 {
        self.surface_area_m2
    }

    /// Closed, manifold and consistently wound (every edge shared by exactly two triangles in
    /// opposite directions). Only then are inside/outside answers (and penetration of a link
    /// fully inside the object) reliable.
    pub fn is_watertight(&self) -> bool {
        self.watertight
    }

    /// What the repair pass did.
    pub fn repair_report(&self) -> &RepairReport {
        &self.report
    }
}

fn validate(vertices: &[[f64; 3]], triangles: &[[u32; 3]]) -> Result<(), ObjectError> {
    if vertices.is_empty() {
        return Err(ObjectError::NoVertices);
    }
    if triangles.is_empty() {
        return Err(ObjectError::NoTriangles);
    }
    if let Some(vertex) = vertices
        .iter()
        .position(|v| v.iter().any(|c| !c.is_finite()))
    {
        return Err(ObjectError::NonFiniteVertex { vertex });
    }
    if let Some((vertex, coordinate)) = vertices.iter().enumerate().find_map(|(i, v)| {
        v.iter()
            .find(|c| c.abs() > MAX_VERTEX_COORDINATE_M)
            .map(|&c| (i, c))
    }) {
        return Err(ObjectError::VertexTooFar { vertex, coordinate });
    }
    let n = vertices.len();
    for (ti, t) in triangles.iter().enumerate() {
        if let Some(&index) = t.iter().find(|&&i| i as usize >= n) {
            return Err(ObjectError::IndexOutOfRange {
                triangle: ti,
                index,
                n_vertices: n,
            });
        }
    }
    Ok(())
}

type Repaired = (Vec<Point<Real>>, Vec<[u32; 3]>, RepairReport);

/// Merge duplicate vertices, drop degenerate triangles and unreferenced vertices.
fn repair(
    vertices: &[[f64; 3]],
    triangles: &[[u32; 3]],
    tol: f64,
) -> Result<Repaired, ObjectError> {
    let mut report = RepairReport {
        vertices_in: vertices.len(),
        triangles_in: triangles.len(),
        ..Default::default()
    };

    // 1. Merge: representative index for every input vertex.
    let remap = merge_vertices(vertices, tol);
    report.merged_vertices = remap
        .iter()
        .enumerate()
        .filter(|(i, &r)| r as usize != *i)
        .count();

    // 2. Drop degenerate triangles.
    let mut kept: Vec<[u32; 3]> = Vec::with_capacity(triangles.len());
    for t in triangles {
        let m = [
            remap[t[0] as usize],
            remap[t[1] as usize],
            remap[t[2] as usize],
        ];
        if m[0] == m[1] || m[1] == m[2] || m[0] == m[2] {
            report.dropped_repeated_index_triangles += 1;
            continue;
        }
        let p = |i: u32| Point::from(vertices[i as usize]);
        let (a, b, c) = (p(m[0]), p(m[1]), p(m[2]));
        let cross = (b - a).cross(&(c - a)).norm();
        let longest2 = (b - a)
            .norm_squared()
            .max((c - b).norm_squared())
            .max((a - c).norm_squared());
        // Collinear up to rounding: the area is noise relative to the triangle's own size.
        if cross.is_nan() || cross <= 1e-12 * longest2 {
            report.dropped_zero_area_triangles += 1;
            continue;
        }
        kept.push(m);
    }
    if kept.is_empty() {
        return Err(ObjectError::AllTrianglesDegenerate {
            n_triangles: triangles.len(),
        });
    }

    // 3. Compact to referenced vertices (first-use order is deterministic).
    let mut new_index = vec![u32::MAX; vertices.len()];
    let mut points = Vec::new();
    for t in kept.iter_mut() {
        for i in t.iter_mut() {
            let old = *i as usize;
            if new_index[old] == u32::MAX {
                new_index[old] = points.len() as u32;
                points.push(Point::from(vertices[old]));
            }
            *i = new_index[old];
        }
    }
    let representatives = remap
        .iter()
        .enumerate()
        .filter(|(i, &r)| r as usize == *i)
        .count();
    report.dropped_unreferenced_vertices = representatives - points.len();

    // 4. Count (but keep) duplicate triangles.
    let mut seen = std::collections::HashSet::with_capacity(kept.len());
    for t in &kept {
        let mut k = *t;
        k.sort_unstable();
        if !seen.insert(k) {
            report.duplicate_triangles += 1;
        }
    }

    report.vertices_out = points.len();
    report.triangles_out = kept.len();
    Ok((points, kept, report))
}

/// For each vertex, the index of the first vertex it merges into (itself if none).
fn merge_vertices(vertices: &[[f64; 3]], tol: f64) -> Vec<u32> {
    let key_exact = |v: &[f64; 3]| v.map(|c| if c == 0.0 { 0u64 } else { c.to_bits() }); // -0 == +0
    let mut remap = Vec::with_capacity(vertices.len());
    if tol == 0.0 {
        let mut first: HashMap<[u64; 3], u32> = HashMap::with_capacity(vertices.len());
        for (i, v) in vertices.iter().enumerate() {
            remap.push(*first.entry(key_exact(v)).or_insert(i as u32));
        }
        return remap;
    }
    // Grid hashing with cell = tol: a partner within tol lies in one of the 27 neighbour cells.
    let cell = |v: &[f64; 3]| v.map(|c| (c / tol).floor() as i64);
    let mut grid: HashMap<[i64; 3], Vec<u32>> = HashMap::with_capacity(vertices.len());
    for (i, v) in vertices.iter().enumerate() {
        let c = cell(v);
        let mut found = None;
        'search: for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    // Saturating: coordinates / tol beyond i64 clamp to the edge cells (still sound).
                    if let Some(list) = grid.get(&[
                        c[0].saturating_add(dx),
                        c[1].saturating_add(dy),
                        c[2].saturating_add(dz),
                    ]) {
                        for &j in list {
                            let w = &vertices[j as usize];
                            let d2 = (0..3).map(|k| (v[k] - w[k]).powi(2)).sum::<f64>();
                            if d2 <= tol * tol {
                                found = Some(j);
                                break 'search;
                            }
                        }
                    }
                }
            }
        }
        match found {
            Some(j) => remap.push(j),
            None => {
                grid.entry(c).or_default().push(i as u32);
                remap.push(i as u32);
            }
        }
    }
    remap
}

struct EdgeTopology {
    boundary_edges: usize,
    non_manifold_edges: usize,
}

fn edge_topology(tris: &[[u32; 3]]) -> EdgeTopology {
    // Per undirected edge: (uses as low->high, uses as high->low).
    let mut edges: HashMap<(u32, u32), (u32, u32)> = HashMap::with_capacity(tris.len() * 3 / 2);
    for t in tris {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            let e = edges.entry((a.min(b), a.max(b))).or_insert((0, 0));
            if a < b {
                e.0 += 1
            } else {
                e.1 += 1
            }
        }
    }
    let mut topo = EdgeTopology {
        boundary_edges: 0,
        non_manifold_edges: 0,
    };
    for &(f, b) in edges.values() {
        match (f, b) {
            (1, 1) => {}
            (1, 0) | (0, 1) => topo.boundary_edges += 1,
            _ => topo.non_manifold_edges += 1,
        }
    }
    topo
}

fn signed_volume(points: &[Point<Real>], tris: &[[u32; 3]]) -> f64 {
    tris.iter()
        .map(|t| {
            let (a, b, c) = (
                points[t[0] as usize],
                points[t[1] as usize],
                points[t[2] as usize],
            );
            a.coords.dot(&b.coords.cross(&c.coords))
        })
        .sum::<f64>()
        / 6.0
}

fn tri_area(points: &[Point<Real>], t: &[u32; 3]) -> f64 {
    let (a, b, c) = (
        points[t[0] as usize],
        points[t[1] as usize],
        points[t[2] as usize],
    );
    0.5 * (b - a).cross(&(c - a)).norm()
}

/// GraspIt!'s default centre of gravity: the area-weighted centroid of the triangles (surface,
/// not volume). Object frame, metres. `None` if the total area is zero or an index is out of range.
pub fn surface_centroid(vertices: &[Point<Real>], triangles: &[[u32; 3]]) -> Option<Point<Real>> {
    let n = vertices.len();
    let mut acc = nalgebra::Vector3::zeros();
    let mut area = 0.0;
    for t in triangles {
        if t.iter().any(|&i| i as usize >= n) {
            return None;
        }
        let a = tri_area(vertices, t);
        let (p, q, r) = (
            vertices[t[0] as usize],
            vertices[t[1] as usize],
            vertices[t[2] as usize],
        );
        acc += (p.coords + q.coords + r.coords) * (a / 3.0);
        area += a;
    }
    (area > 0.0 && acc.iter().all(|c| c.is_finite())).then(|| Point::from(acc / area))
}

/// GraspIt!'s max radius: the largest distance (metres) from `center` to any vertex.
/// Pass only the vertices triangles use (as [`GraspObject`] does); 0 for an empty slice.
pub fn max_radius(vertices: &[Point<Real>], center: &Point<Real>) -> f64 {
    vertices
        .iter()
        .map(|v| (v - center).norm())
        .fold(0.0, f64::max)
}

/// Small closed meshes for tests: outward counter-clockwise triangles, metres.
#[cfg(test)]
pub(crate) mod test_meshes {
    /// A box whose faces are each split into `n x n` squares (two coplanar triangles each): a
    /// link lying on a face is over many equally close triangles.
    pub fn gridded_box(half: [f64; 3], n: usize) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
        let (mut v, mut t) = (Vec::new(), Vec::new());
        for axis in 0..3 {
            for side in [-1.0, 1.0] {
                let (u, w) = ((axis + 1) % 3, (axis + 2) % 3);
                let base = v.len() as u32;
                for i in 0..=n {
                    for j in 0..=n {
                        let mut p = [0.0; 3];
                        p[axis] = side * half[axis];
                        p[u] = half[u] * (2.0 * i as f64 / n as f64 - 1.0);
                        p[w] = half[w] * (2.0 * j as f64 / n as f64 - 1.0);
                        v.push(p);
                    }
                }
                let at = |i: usize, j: usize| base + (i * (n + 1) + j) as u32;
                for i in 0..n {
                    for j in 0..n {
                        let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
                        // outward normal: (u x w) = +axis, so flip on the negative side
                        if side > 0.0 {
                            t.extend([[a, b, c], [a, c, d]]);
                        } else {
                            t.extend([[a, c, b], [a, d, c]]);
                        }
                    }
                }
            }
        }
        (v, t)
    }

    /// Axis-aligned box with the given centre and half extents (12 triangles).
    pub fn cuboid(center: [f64; 3], half: [f64; 3]) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
        let mut v = Vec::with_capacity(8);
        for i in 0..8u32 {
            let s = |bit: u32| if i & bit != 0 { 1.0 } else { -1.0 };
            v.push([
                center[0] + s(1) * half[0],
                center[1] + s(2) * half[1],
                center[2] + s(4) * half[2],
            ]);
        }
        // Vertex i: bit0 = +x, bit1 = +y, bit2 = +z.
        let quads = [
            [0, 2, 3, 1], // -z
            [4, 5, 7, 6], // +z
            [0, 1, 5, 4], // -y
            [2, 6, 7, 3], // +y
            [0, 4, 6, 2], // -x
            [1, 3, 7, 5], // +x
        ];
        let mut t = Vec::with_capacity(12);
        for q in quads {
            t.push([q[0], q[1], q[2]]);
            t.push([q[0], q[2], q[3]]);
        }
        (v, t)
    }

    /// A hammer of two boxes in one watertight mesh: a head `2 hx x 2 hy x hz` on `z in [0,
    /// hz]` and a square handle of half side `a` and length `len` below it, through a hole in
    /// the head's bottom face (the edges around the hole are concave).
    pub fn box_hammer(
        hx: f64,
        hy: f64,
        hz: f64,
        a: f64,
        len: f64,
    ) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
        let ring = |x: f64, y: f64, z: f64| [[-x, -y, z], [x, -y, z], [x, y, z], [-x, y, z]];
        // top T 0-3, bottom B 4-7, hole H 8-11, handle end E 12-15 (counter-clockwise from +z)
        let v: Vec<[f64; 3]> = [
            ring(hx, hy, hz),
            ring(hx, hy, 0.0),
            ring(a, a, 0.0),
            ring(a, a, -len),
        ]
        .concat();
        let (t, b, h, e) = (0u32, 4u32, 8u32, 12u32);
        let mut f = vec![
            [t, t + 1, t + 2],
            [t, t + 2, t + 3],
            [e, e + 2, e + 1],
            [e, e + 3, e + 2],
        ];
        for k in 0..4u32 {
            let j = (k + 1) % 4;
            f.extend([
                [b + k, b + j, t + j],
                [b + k, t + j, t + k],
                [b + k, h + k, h + j],
                [b + k, h + j, b + j],
                [e + k, e + j, h + j],
                [e + k, h + j, h + k],
            ]);
        }
        (v, f)
    }

    /// Cube of side `side` centred at `center`.
    pub fn cube(center: [f64; 3], side: f64) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
        cuboid(center, [side / 2.0; 3])
    }

    /// Thin plate: a box of the given thickness normal to x, centred at `center`.
    pub fn thin_plate_x(
        center: [f64; 3],
        thickness: f64,
        half_yz: f64,
    ) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
        cuboid(center, [thickness / 2.0, half_yz, half_yz])
    }

    /// Icosphere of the given radius: 20 * 4^level triangles.
    pub fn icosphere(center: [f64; 3], radius: f64, level: u32) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
        let t = (1.0 + 5f64.sqrt()) / 2.0;
        #[rustfmt::skip]
        let mut v: Vec<[f64; 3]> = vec![
            [-1.0, t, 0.0], [1.0, t, 0.0], [-1.0, -t, 0.0], [1.0, -t, 0.0],
            [0.0, -1.0, t], [0.0, 1.0, t], [0.0, -1.0, -t], [0.0, 1.0, -t],
            [t, 0.0, -1.0], [t, 0.0, 1.0], [-t, 0.0, -1.0], [-t, 0.0, 1.0],
        ];
        #[rustfmt::skip]
        let mut f: Vec<[u32; 3]> = vec![
            [0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11],
            [1, 5, 9], [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8],
            [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9],
            [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1],
        ];
        let norm = |p: [f64; 3]| {
            let n = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
            [p[0] / n, p[1] / n, p[2] / n]
        };
        for p in v.iter_mut() {
            *p = norm(*p);
        }
        for _ in 0..level {
            let mut mid = std::collections::HashMap::new();
            let mut nf = Vec::with_capacity(f.len() * 4);
            let mut midpoint = |a: u32, b: u32, v: &mut Vec<[f64; 3]>| -> u32 {
                *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                    let (p, q) = (v[a as usize], v[b as usize]);
                    v.push(norm([
                        (p[0] + q[0]) / 2.0,
                        (p[1] + q[1]) / 2.0,
                        (p[2] + q[2]) / 2.0,
                    ]));
                    (v.len() - 1) as u32
                })
            };
            for [a, b, c] in f {
                let ab = midpoint(a, b, &mut v);
                let bc = midpoint(b, c, &mut v);
                let ca = midpoint(c, a, &mut v);
                nf.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
            }
            f = nf;
        }
        let v = v
            .into_iter()
            .map(|p| {
                [
                    center[0] + radius * p[0],
                    center[1] + radius * p[1],
                    center[2] + radius * p[2],
                ]
            })
            .collect();
        (v, f)
    }
}

#[cfg(test)]
mod tests {
    use super::test_meshes::*;
    use super::*;

    fn assert_send_sync<T: Send + Sync>() {}

    /// A mesh splits into convex pieces across its concave edges, and each piece's hull holds
    /// its triangles; objects that are one region (a box, a torus-like bumpy ball: locally
    /// convex edges all round) or whose pieces would not bound it tighter get none.
    #[test]
    fn convex_pieces_split_a_hammer_at_its_concave_edges() {
        let (v, t) = box_hammer(0.04, 0.015, 0.03, 0.01, 0.15);
        let o = GraspObject::new(v.clone(), t.clone()).unwrap();
        assert!(o.is_watertight());
        let p = o.convex_pieces();
        assert_eq!(p.len(), 2, "head and handle");
        let whole = o.convex_hull().unwrap().volume_m3();
        let (head, handle) = (0.08 * 0.03 * 0.03, 0.02 * 0.02 * 0.15);
        let mut vols: Vec<f64> = p.iter().map(|h| h.volume_m3()).collect();
        vols.sort_by(f64::total_cmp);
        assert!(
            (vols[0] - handle).abs() < 1e-12 && (vols[1] - head).abs() < 1e-12,
            "{vols:?}"
        );
        assert!(vols.iter().sum::<f64>() <= PIECES_MAX_VOLUME_FRACTION * whole);
        // every vertex lies in some piece's hull, along every probe direction of that hull
        let in_hull = |h: &ConvexHull, q: &nalgebra::Vector3<f64>| {
            (0..200).all(|i| {
                let z = 1.0 - (2.0 * i as f64 + 1.0) / 200.0;
                let r = (1.0 - z * z).sqrt();
                let d = nalgebra::Vector3::new(
                    r * (2.4 * i as f64).cos(),
                    r * (2.4 * i as f64).sin(),
                    z,
                );
                h.points()[h.support(&d) as usize].coords.dot(&d) >= q.dot(&d) - HULL_SLACK_M
            })
        };
        for q in &v {
            let q = nalgebra::Vector3::from(*q);
            assert!(p.iter().any(|h| in_hull(h, &q)), "vertex {q:?} in no piece");
        }
        for (v, t) in [
            cuboid([0.0; 3], [0.03, 0.02, 0.01]),
            icosphere([0.0; 3], 0.05, 3),
        ] {
            assert!(GraspObject::new(v, t).unwrap().convex_pieces().is_empty());
        }
        // an open mesh (no outward orientation) gets none
        let (v, mut t) = box_hammer(0.04, 0.015, 0.03, 0.01, 0.15);
        t.pop();
        assert!(GraspObject::new(v, t).unwrap().convex_pieces().is_empty());
    }

    /// The checked hull of a cloud full of coplanar and collinear points (a cylinder sampled
    /// along its lines and over its caps, as a subdivided mesh is) holds every point.
    #[test]
    fn the_checked_hull_holds_every_point_of_a_degenerate_cloud() {
        let mut pts = Vec::new();
        let (n, r, len) = (96usize, 0.015, 0.2);
        for i in 0..n {
            let a = std::f64::consts::TAU * i as f64 / n as f64;
            for k in 0..=16 {
                pts.push(Point::new(r * a.cos(), r * a.sin(), len * k as f64 / 16.0));
            }
            for k in 1..4 {
                let rr = r * k as f64 / 4.0;
                pts.push(Point::new(rr * a.cos(), rr * a.sin(), 0.0));
                pts.push(Point::new(rr * a.cos(), rr * a.sin(), len));
            }
        }
        let h = ConvexHull::verified(&pts).expect("a hull");
        for i in 0..2000 {
            let z = 1.0 - (2.0 * i as f64 + 1.0) / 2000.0;
            let s = (1.0 - z * z).sqrt();
            let d = nalgebra::Vector3::new(
                s * (2.39996 * i as f64).cos(),
                s * (2.39996 * i as f64).sin(),
                z,
            );
            let top = pts
                .iter()
                .map(|p| p.coords.dot(&d))
                .fold(f64::MIN, f64::max);
            assert!(
                h.points()[h.support(&d) as usize].coords.dot(&d) >= top - HULL_SLACK_M,
                "direction {d:?}"
            );
        }
        let vol = std::f64::consts::PI * r * r * len;
        assert!(
            h.volume_m3() <= vol && h.volume_m3() > 0.99 * vol,
            "{}",
            h.volume_m3()
        );
    }

    /// The split tree covers every triangle: any point of a triangle lies in the box of a leaf
    /// of that triangle (found by the tree's own box walk), and the leaves map to triangles.
    #[test]
    fn the_walk_tree_covers_every_triangle_with_its_pieces() {
        let (v, t) = crate::shapes::strip_cylinder(0.015, 0.2, 160, 4);
        let o = GraspObject::new(v, t).unwrap();
        let tree = o.walk_tree();
        assert!(tree.split());
        let leaves = tree.bvh.leaf_count() as usize;
        let n = o.triangles().len();
        // The 320 side strips (200 mm) in pieces of 8 x the median triangle (the ends' ~4 mm
        // rings), the rest whole.
        assert!(
            leaves > n + 320 * 4 && leaves < n + 320 * 16,
            "{leaves} leaves"
        );
        let mut rnd = crate::testing::uniform(12345);
        for tri in 0..n as u32 {
            let tr = o.mesh().triangle(tri);
            for _ in 0..6 {
                let (a, b) = (rnd(), rnd());
                let (a, b) = if a + b > 1.0 {
                    (1.0 - a, 1.0 - b)
                } else {
                    (a, b)
                };
                let p = tr.a + (tr.b - tr.a) * a + (tr.c - tr.a) * b;
                let found = tree
                    .bvh
                    .leaves(|node: &parry3d_f64::partitioning::BvhNode| {
                        p.coords >= node.mins().coords && p.coords <= node.maxs().coords
                    })
                    .any(|leaf| tree.triangle(leaf) == tri);
                assert!(found, "triangle {tri}: point {p:?} in no leaf of its own");
            }
        }
        // A mesh without long triangles keeps the mesh's own tree.
        let (v, t) = crate::shapes::tool_handle(30, 15);
        assert!(!GraspObject::new(v, t).unwrap().walk_tree().split());
    }

    #[test]
    fn a_ball_with_one_far_spike_counts_as_a_needle() {
        // Fuzz finding 19: 80 points on a 3 nm ball 107 m out and one vertex 7 um away. The
        // covariance (eigenvalue ratio 5e-6) calls it solid; its extents (6 nm across, 7 um
        // long) make it a needle, and parry's hull of it missed the support along x.
        let mut pts: Vec<Point<Real>> = (0..80)
            .map(|i| {
                let (t, f) = (
                    i as f64 * 2.399963,
                    (1.0 - (2 * i + 1) as f64 / 80.0).acos(),
                );
                let d = nalgebra::Vector3::new(f.sin() * t.cos(), f.cos(), f.sin() * t.sin());
                Point::new(0.0, 107.0, 0.0) + d * 3e-9
            })
            .collect();
        let solid = !is_nearly_flat(&pts);
        pts.push(Point::new(0.0, 107.0 - 6.9e-6, 1.07e-6));
        let n = pts.len() as f64;
        let c = pts
            .iter()
            .fold(nalgebra::Vector3::zeros(), |a, p| a + p.coords)
            / n;
        let cov = pts.iter().fold(nalgebra::Matrix3::zeros(), |a, p| {
            let d = p.coords - c;
            a + d * d.transpose()
        }) / n;
        let ev = cov.symmetric_eigenvalues();
        assert!(
            ev.min() > 1e-6 * ev.max(),
            "the covariance alone must not catch it"
        );
        assert!(solid && is_nearly_flat(&pts));
    }

    #[test]
    fn object_is_send_sync() {
        assert_send_sync::<GraspObject>();
    }

    #[test]
    fn unit_cube_centroid_and_radius() {
        let side = 0.08;
        let (v, t) = cube([0.01, -0.02, 0.03], side);
        let o = GraspObject::new(v, t).unwrap();
        let c = o.center_of_gravity();
        assert!((c - Point::new(0.01, -0.02, 0.03)).norm() < 1e-15, "{c:?}");
        assert!((o.max_radius_m() - 3f64.sqrt() / 2.0 * side).abs() < 1e-15);
        assert!((o.surface_area_m2() - 6.0 * side * side).abs() < 1e-15);
        assert!(o.is_watertight());
        assert!(o.repair_report().is_clean(), "{:?}", o.repair_report());
        assert!(o.mesh().pseudo_normals_if_oriented().is_some());
    }

    #[test]
    fn surface_centroid_is_area_weighted_not_vertex_mean() {
        // A box 2 x 1 x 1 with extra vertices crowded on one end: the vertex mean moves,
        // the area-weighted surface centroid does not.
        let (v, t) = cuboid([0.0; 3], [1.0, 0.5, 0.5]);
        let pts: Vec<Point<Real>> = v.iter().map(|p| Point::from(*p)).collect();
        let c = surface_centroid(&pts, &t).unwrap();
        assert!(c.coords.norm() < 1e-15);
        assert!(surface_centroid(&pts, &[]).is_none());
    }

    #[test]
    fn repair_counts_duplicates_and_degenerates() {
        // Cube with each face's vertices duplicated (24 vertices, as STL files give), plus a
        // triangle with a repeated index, a collinear sliver and an unused vertex.
        let (v, t) = cube([0.0; 3], 1.0);
        let mut verts = Vec::new();
        let mut tris = Vec::new();
        for tri in &t {
            let base = verts.len() as u32;
            for &i in tri {
                verts.push(v[i as usize]);
            }
            tris.push([base, base + 1, base + 2]);
        }
        assert_eq!(verts.len(), 36);
        tris.push([0, 0, 1]); // repeated index
        let n = verts.len() as u32;
        verts.push([-0.5, -0.5, -0.5]);
        verts.push([0.0, -0.5, -0.5]);
        verts.push([0.5, -0.5, -0.5]);
        tris.push([n, n + 1, n + 2]); // collinear (and its new vertices merge into cube corners but one)
        verts.push([9.0, 9.0, 9.0]); // unreferenced

        let o = GraspObject::new(verts, tris).unwrap();
        let r = o.repair_report();
        // 36 + 3 + 1 = 40 in; unique positions: 8 corners + (0,-.5,-.5) + (9,9,9) = 10.
        assert_eq!(r.vertices_in, 40);
        assert_eq!(r.merged_vertices, 30);
        assert_eq!(r.triangles_in, 14);
        assert_eq!(r.dropped_repeated_index_triangles, 1);
        assert_eq!(r.dropped_zero_area_triangles, 1);
        assert_eq!(r.dropped_unreferenced_vertices, 2); // midpoint of the sliver + (9,9,9)
        assert_eq!(r.vertices_out, 8);
        assert_eq!(r.triangles_out, 12);
        assert!(o.is_watertight());
        assert!((o.max_radius_m() - 3f64.sqrt() / 2.0).abs() < 1e-15);
    }

    #[test]
    fn tolerance_merge_and_inward_mesh_is_flipped() {
        let (mut v, mut t) = cube([0.0; 3], 1.0);
        v.push([0.5 + 1e-9, 0.5, 0.5]); // near-duplicate of corner 7
        t[0] = [t[0][0], t[0][1], t[0][2]];
        for tri in t.iter_mut() {
            tri.swap(0, 1); // inward-facing
            for i in tri.iter_mut() {
                if *i == 7 {
                    *i = 8;
                }
            }
        }
        let opts = ObjectOptions {
            merge_tolerance_m: 1e-6,
            ..Default::default()
        };
        let o = GraspObject::with_options(v.clone(), t.clone(), &opts).unwrap();
        assert_eq!(o.repair_report().merged_vertices, 1);
        assert!(o.is_watertight());
        assert!(o.repair_report().flipped_orientation);
        // Exact merging keeps the near-duplicate: vertex 7 is unused, vertex 8 takes its place.
        let o = GraspObject::new(v, t).unwrap();
        assert_eq!(o.repair_report().merged_vertices, 0);
        assert_eq!(o.repair_report().dropped_unreferenced_vertices, 1);
    }

    #[test]
    fn open_mesh_is_not_watertight() {
        let (v, mut t) = cube([0.0; 3], 1.0);
        t.pop();
        let o = GraspObject::new(v, t).unwrap();
        assert!(!o.is_watertight());
        assert_eq!(o.repair_report().boundary_edges, 3);
        assert!(o.mesh().pseudo_normals_if_oriented().is_none());
    }

    #[test]
    fn overrides_apply() {
        let (v, t) = cube([0.0; 3], 1.0);
        let opts = ObjectOptions {
            cog_override: Some([0.1, 0.0, 0.0]),
            max_radius_override_m: Some(2.0),
            ..Default::default()
        };
        let o = GraspObject::with_options(v, t, &opts).unwrap();
        assert_eq!(o.center_of_gravity(), Point::new(0.1, 0.0, 0.0));
        assert_eq!(o.max_radius_m(), 2.0);
        assert_eq!(o.torque_scale().radius_m, 2.0);
    }

    #[test]
    fn bad_input_errors() {
        let (v, t) = cube([0.0; 3], 1.0);
        assert_eq!(
            GraspObject::new(vec![], t.clone()).unwrap_err(),
            ObjectError::NoVertices
        );
        assert_eq!(
            GraspObject::new(v.clone(), vec![]).unwrap_err(),
            ObjectError::NoTriangles
        );
        let mut bad = v.clone();
        bad[3][1] = f64::NAN;
        assert_eq!(
            GraspObject::new(bad, t.clone()).unwrap_err(),
            ObjectError::NonFiniteVertex { vertex: 3 }
        );
        let mut bt = t.clone();
        bt[5][2] = 8;
        let e = GraspObject::new(v.clone(), bt).unwrap_err();
        assert_eq!(
            e,
            ObjectError::IndexOutOfRange {
                triangle: 5,
                index: 8,
                n_vertices: 8
            }
        );
        assert!(e.to_string().contains("triangle 5"));
        let flat = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]];
        assert_eq!(
            GraspObject::new(flat, vec![[0, 1, 2], [0, 0, 1]]).unwrap_err(),
            ObjectError::AllTrianglesDegenerate { n_triangles: 2 }
        );
        let opts = ObjectOptions {
            max_radius_override_m: Some(-1.0),
            ..Default::default()
        };
        assert!(matches!(
            GraspObject::with_options(v.clone(), t.clone(), &opts),
            Err(ObjectError::InvalidOption(_))
        ));
        let opts = ObjectOptions {
            merge_tolerance_m: f64::NAN,
            ..Default::default()
        };
        assert!(matches!(
            GraspObject::with_options(v, t, &opts),
            Err(ObjectError::InvalidOption(_))
        ));
    }

    #[test]
    fn icosphere_is_closed() {
        let (v, t) = icosphere([0.0; 3], 0.05, 2);
        let o = GraspObject::new(v, t).unwrap();
        assert_eq!(o.triangles().len(), 320);
        assert!(o.is_watertight());
        assert!(!o.repair_report().flipped_orientation);
        assert!((o.max_radius_m() - 0.05).abs() < 1e-3);
    }
}
