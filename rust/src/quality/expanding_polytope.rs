//! The support-driven expanding inner polytope (the GJK/EPA idea in 6-D; Zheng, T-RO 2013).
//!
//! Q = conv(S), S a growing subset of the wrench set W. At every step the facet F of Q
//! nearest the origin (unit outward normal n, offset b) gives a certified bracket
//! b <= eps(W) <= h_W(n) once the origin is inside Q (then B(0, b) is in Q, which is in
//! conv W, while h_W(n) bounds the support function's minimum from above). When
//! h_W(n) - b falls to the tolerance, F is a facet of conv W and b is epsilon. Otherwise
//! the support point argmax n.w is added and Q is updated locally (beneath-beyond).
//! Facets are simplices (6 vertices); geometry that rounding cannot resolve is reported
//! as `Failed`, and the caller retries on a joggled copy of the input.

use std::cell::RefCell;
use std::collections::BinaryHeap;

use super::linalg::{dot6, hyperplane_normal, norm6, orthogonalize, sub6};
use super::support::SupportSet;
use super::Wrench;

/// When the search may stop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Stop {
    /// Run to convergence: epsilon itself.
    Converge,
    /// Stop as soon as eps > delta or eps < delta is certified (the force-closure test).
    Threshold(f64),
}

/// What the search ended with. Bounds are on the signed epsilon of the caller's set.
#[derive(Clone, Copy, Debug)]
pub enum Outcome {
    /// h_W(n) - b <= tol: `lower` = b, `upper` = h_W(n), `normal` = n.
    Converged(Bracket),
    /// Threshold mode only: `above` says whether eps > delta.
    Decided { above: bool, bracket: Bracket },
    /// conv W is not full-dimensional: affine rank of the set.
    LowerDimensional { rank: usize },
    /// Rounding made the local update inconsistent; the bracket so far (upper only).
    Failed(Bracket),
    /// The iteration, facet or vertex cap was hit (only possible with curved sets, e.g.
    /// exact cones).
    MaxIterations(Bracket),
}

/// A bracket [lower, upper] of epsilon with the facet normal that attains `upper`, and the
/// work it took. `lower` is a certified lower bound only when it is positive (origin in Q).
#[derive(Clone, Copy, Debug)]
pub struct Bracket {
    pub lower: f64,
    pub upper: f64,
    pub normal: Wrench,
    pub iterations: u32,
    pub vertices: u32,
    pub facets: u32,
}

#[derive(Clone, Copy, Debug)]
struct Facet {
    v: [u32; 6],
    /// nb[k]: the facet across the ridge opposite v[k].
    nb: [u32; 6],
    n: Wrench,
    b: f64,
    alive: bool,
    seen: u32,
    visible: u32,
    /// n.p - b for the point of the update that last tested the facet (`seen`).
    dist: f64,
}

/// A queue entry: min-heap on b, ties by facet id, so the order never depends on anything
/// but input. One integer (b's bits in f64::total_cmp order, then the id) compares fastest.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
struct Nearest(std::cmp::Reverse<u128>);

impl Nearest {
    fn new(b: f64, id: u32) -> Self {
        let bits = b.to_bits();
        let ordered = if bits >> 63 == 1 {
            !bits
        } else {
            bits | 1 << 63
        };
        Nearest(std::cmp::Reverse((ordered as u128) << 32 | id as u128))
    }

    fn id(&self) -> u32 {
        self.0 .0 as u32
    }
}

/// Tolerances of one search, relative to the set's scale (largest wrench norm).
#[derive(Clone, Copy, Debug)]
pub struct Tolerances {
    /// Convergence gap h_W(n) - b and the visibility margin of a point beyond a facet.
    pub gap_rel: f64,
    /// Relative residual below which points are taken as affinely dependent.
    pub rank_rel: f64,
    pub max_iterations: usize,
    /// Facets the inner polytope may create before the search stops at its certified
    /// bracket, as at `max_iterations`: on curved sets (exact cones with a large mu) facets
    /// grow roughly as the cube of the points (1.4 M facets, 3 s for 3 contacts at mu 4.9).
    pub max_facets: usize,
}

impl Default for Tolerances {
    fn default() -> Self {
        Tolerances {
            gap_rel: 1e-12,
            rank_rel: 1e-10,
            max_iterations: 4096,
            max_facets: 1 << 18,
        }
    }
}

struct Polytope {
    verts: Vec<Wrench>,
    facets: Vec<Facet>,
    heap: BinaryHeap<Nearest>,
    interior: Wrench,
    eps: f64,
    epoch: u32,
    alive: u32,
    // Scratch reused by every update (no allocation per added point).
    visible: Vec<u32>,
    horizon: Vec<(u32, u8, u32, u8)>,
    links: LinkTable,
    residuals: Vec<Wrench>,
}

thread_local! {
    // One polytope per thread, reused by every search: a search then allocates nothing once
    // the buffers have grown to its size (the fc test's whole cost is a few microseconds).
    static POLYTOPE: RefCell<Polytope> = RefCell::new(Polytope::empty());
}

/// Buffers above this many facets (~4 MB) are released after the search rather than kept.
const KEEP_FACETS: usize = 1 << 15;

/// Run the expanding polytope on `set` (see the module doc).
pub fn expand<S: SupportSet>(set: &S, stop: Stop, tol: &Tolerances) -> Outcome {
    POLYTOPE.with(|cell| match cell.try_borrow_mut() {
        Ok(mut q) => {
            let out = q.search(set, stop, tol);
            if q.facets.capacity() > KEEP_FACETS {
                *q = Polytope::empty();
            }
            out
        }
        // A support set whose support calls `expand` itself: use a fresh polytope.
        Err(_) => Polytope::empty().search(set, stop, tol),
    })
}

impl Polytope {
    fn search<S: SupportSet>(&mut self, set: &S, stop: Stop, tol: &Tolerances) -> Outcome {
        let scale = set.scale().max(f64::MIN_POSITIVE);
        let simplex =
            match initial_simplex(set.seed_points(), tol.rank_rel * scale, &mut self.residuals) {
                Ok(s) => s,
                Err(rank) => return Outcome::LowerDimensional { rank },
            };
        if !self.reset(simplex, tol.gap_rel * scale, tol.rank_rel) {
            return Outcome::LowerDimensional { rank: 6 };
        }
        let q = self;
        let mut best = Bracket {
            lower: f64::NEG_INFINITY,
            upper: f64::INFINITY,
            normal: [0.0; 6],
            iterations: 0,
            vertices: 7,
            facets: 7,
        };
        // (Capped at u32::MAX: a larger count must not wrap to zero iterations.)
        for it in 1..=tol.max_iterations.min(u32::MAX as usize) as u32 {
            let f = q.nearest();
            let (n, b) = (q.facets[f as usize].n, q.facets[f as usize].b);
            let (p, h) = set.support(&n);
            best.iterations = it;
            best.lower = b;
            best.vertices = q.verts.len() as u32;
            best.facets = q.alive;
            if h < best.upper {
                best.upper = h;
                best.normal = n;
            }
            if let Stop::Threshold(delta) = stop {
                // b is the minimum over Q's facets: b > 0 puts the origin inside Q.
                if b > delta && b > 0.0 {
                    return Outcome::Decided {
                        above: true,
                        bracket: best,
                    };
                }
                if best.upper < delta {
                    return Outcome::Decided {
                        above: false,
                        bracket: best,
                    };
                }
            }
            if h - b <= q.eps {
                return Outcome::Converged(Bracket {
                    upper: h,
                    normal: n,
                    ..best
                });
            }
            if q.verts.len() >= MAX_VERTICES {
                return Outcome::MaxIterations(best);
            }
            if !q.add_point(f, p, best.upper) {
                return Outcome::Failed(best);
            }
            if q.facets.len() > tol.max_facets {
                return Outcome::MaxIterations(best);
            }
        }
        Outcome::MaxIterations(best)
    }
}

/// Greedy simplex of 7 affinely independent seed points (each next point farthest from the
/// affine hull of the previous ones), or the affine rank reached when there is none.
/// `residuals` is scratch space.
fn initial_simplex(
    pts: &[Wrench],
    abs_tol: f64,
    residuals: &mut Vec<Wrench>,
) -> Result<[Wrench; 7], usize> {
    if pts.is_empty() {
        return Err(0);
    }
    let mut mean = [0.0; 6];
    for p in pts {
        for k in 0..6 {
            mean[k] += p[k] / pts.len() as f64;
        }
    }
    let far = |from: &Wrench| -> (usize, f64) {
        let mut best = (0, -1.0);
        for (i, p) in pts.iter().enumerate() {
            let d = norm6(&sub6(p, from));
            if d > best.1 {
                best = (i, d);
            }
        }
        best
    };
    let mut chosen = [[0.0; 6]; 7];
    chosen[0] = pts[far(&mean).0];
    // Each candidate's residual after one Gram-Schmidt pass over the basis so far, updated
    // with the newest basis vector only: it ranks the candidates; the chosen one is then
    // re-orthogonalised from scratch.
    residuals.clear();
    residuals.extend(pts.iter().map(|p| sub6(p, &chosen[0])));
    let mut basis: [Wrench; 6] = [[0.0; 6]; 6];
    for k in 1..7 {
        let mut best = (0usize, -1.0f64);
        for (i, e) in residuals.iter_mut().enumerate() {
            if k > 1 {
                let q = &basis[k - 2];
                let c = dot6(e, q);
                for j in 0..6 {
                    e[j] -= c * q[j];
                }
            }
            let r = dot6(e, e);
            if r > best.1 {
                best = (i, r);
            }
        }
        let mut e = sub6(&pts[best.0], &chosen[0]);
        orthogonalize(&mut e, &basis[..k - 1]);
        let len = norm6(&e);
        if len <= abs_tol {
            return Err(k);
        }
        chosen[k] = pts[best.0];
        for c in e.iter_mut() {
            *c /= len;
        }
        basis[k - 1] = e;
    }
    Ok(chosen)
}

impl Polytope {
    fn empty() -> Self {
        Polytope {
            verts: Vec::new(),
            facets: Vec::new(),
            heap: BinaryHeap::new(),
            interior: [0.0; 6],
            eps: 0.0,
            epoch: 0,
            alive: 0,
            visible: Vec::new(),
            horizon: Vec::new(),
            links: LinkTable::new(),
            residuals: Vec::new(),
        }
    }

    /// Start over from the simplex `s`; false when a facet of it is degenerate (to within
    /// `rank_rel`, see [`hyperplane_normal`]).
    fn reset(&mut self, s: [Wrench; 7], eps: f64, rank_rel: f64) -> bool {
        let mut interior = [0.0; 6];
        for p in &s {
            for k in 0..6 {
                interior[k] += p[k] / 7.0;
            }
        }
        self.verts.clear();
        self.verts.extend_from_slice(&s);
        self.facets.clear();
        self.heap.clear();
        self.interior = interior;
        self.eps = eps;
        self.epoch = 0;
        self.alive = 0;
        // Each facet's normal is solved through its own six vertices. (Not the rows of the
        // edges' R^-1 Q^T, which are cheaper but, on a nearly flat simplex, tilted enough to
        // make a facet's offset an unsound lower bound: RELIABILITY.md, finding 21.)
        // Facet k omits vertex k; the ridge opposite vertex j is shared with facet j.
        for k in 0..7u32 {
            let mut v = [0u32; 6];
            let mut nb = [0u32; 6];
            let mut m = 0;
            for j in 0..7u32 {
                if j != k {
                    v[m] = j;
                    nb[m] = j;
                    m += 1;
                }
            }
            let p: [Wrench; 6] = std::array::from_fn(|i| self.verts[v[i] as usize]);
            let Some((n, b)) = hyperplane_normal(&p, rank_rel).and_then(|n| self.plane(&v, n))
            else {
                return false;
            };
            self.push(Facet {
                v,
                nb,
                n,
                b,
                alive: true,
                seen: 0,
                visible: 0,
                dist: 0.0,
            });
        }
        true
    }

    /// Outward unit normal and offset of the hyperplane through a facet's vertices, from
    /// their unit normal `n` of either orientation; None when the facet passes through the
    /// interior.
    fn plane(&self, v: &[u32; 6], mut n: Wrench) -> Option<(Wrench, f64)> {
        let mut b = v
            .iter()
            .map(|&x| dot6(&n, &self.verts[x as usize]))
            .sum::<f64>()
            / 6.0;
        let side = dot6(&n, &self.interior) - b;
        if side.abs() <= self.eps {
            return None;
        }
        if side > 0.0 {
            n.iter_mut().for_each(|c| *c = -*c);
            b = -b;
        }
        Some((n, b))
    }

    fn push(&mut self, f: Facet) -> u32 {
        let id = self.facets.len() as u32;
        self.heap.push(Nearest::new(f.b, id));
        self.facets.push(f);
        self.alive += 1;
        id
    }

    fn nearest(&mut self) -> u32 {
        loop {
            let Some(top) = self.heap.peek() else {
                // Only facets within the upper bound are queued (`add_point`); should rounding
                // ever leave none, queue every live facet again.
                self.requeue();
                continue;
            };
            let top = top.id();
            if self.facets[top as usize].alive {
                return top;
            }
            self.heap.pop();
        }
    }

    fn requeue(&mut self) {
        let live = self.facets.iter().enumerate().filter(|(_, f)| f.alive);
        self.heap
            .extend(live.map(|(id, f)| Nearest::new(f.b, id as u32)));
        assert!(
            !self.heap.is_empty(),
            "a closed polytope always has live facets"
        );
    }

    /// Beneath-beyond update with point p, which lies beyond facet `from`. Returns false when
    /// rounding makes the update inconsistent (degenerate new facet, non-convex horizon, or a
    /// horizon that is not a closed 4-manifold); Q is then unusable.
    ///
    /// Only new facets with b <= max(`upper`, 0) (+ the gap tolerance) enter the nearest-facet
    /// queue, and a farther facet can never be the one the search takes: with the origin
    /// inside Q the nearest facet is eps(Q) <= eps(W) <= upper away; with the origin outside
    /// Q some facet has b < 0; and max(upper, 0) only decreases. (Not `upper` alone: once
    /// upper < 0 the nearest facet can lie beyond it, and leaving it out of the queue made
    /// the search converge on a farther facet with b > 0, a false force closure.)
    fn add_point(&mut self, from: u32, p: Wrench, upper: f64) -> bool {
        self.epoch += 1;
        let ep = self.epoch;
        let pid = self.verts.len() as u32;
        self.verts.push(p);
        let mut visible = std::mem::take(&mut self.visible);
        let mut horizon = std::mem::take(&mut self.horizon);
        visible.clear();
        horizon.clear();
        visible.push(from);
        let ff = &mut self.facets[from as usize];
        ff.seen = ep;
        ff.visible = ep;
        ff.dist = dot6(&ff.n, &p) - ff.b;
        // Breadth-first over the visible facets (connected to `from`); the horizon is every
        // side of a visible facet that faces a hidden one, collected in the same pass (each
        // neighbour is tested once, before any side facing it is classified).
        let mut i = 0;
        while i < visible.len() {
            let g = visible[i];
            let nb = self.facets[g as usize].nb;
            i += 1;
            for (m, &h) in nb.iter().enumerate() {
                let fh = &mut self.facets[h as usize];
                if fh.seen != ep {
                    fh.seen = ep;
                    fh.dist = dot6(&fh.n, &p) - fh.b;
                    if fh.dist > self.eps {
                        fh.visible = ep;
                        visible.push(h);
                    }
                }
                if fh.visible != ep {
                    let Some(j) = fh.nb.iter().position(|&x| x == g) else {
                        return false;
                    };
                    horizon.push((g, m as u8, h, j as u8));
                }
            }
        }
        // One new facet per horizon ridge. Its hyperplane contains the ridge, so its normal
        // lies in the span of the two facets' normals: n ~ a n_H - c n_G with
        // a = n_G.p - b_G > 0 and c = n_H.p - b_H <= 0. This is well conditioned (|n| >= a)
        // and outward by construction, unlike a fresh solve through six nearly coplanar points.
        self.links.reset(horizon.len() * 5);
        let first_new = self.facets.len() as u32;
        for &(g, m, h, j) in &horizon {
            let (gf, hf) = (&self.facets[g as usize], &self.facets[h as usize]);
            let (a, c) = (gf.dist, hf.dist.min(0.0));
            let mut n: Wrench = std::array::from_fn(|k| a * hf.n[k] - c * gf.n[k]);
            let len = norm6(&n);
            if !(len > 0.0) {
                return false;
            }
            n.iter_mut().for_each(|x| *x /= len);
            let b = dot6(&n, &p);
            // Vertex lists stay sorted by id and p has the largest id, so the new facet is
            // the ridge followed by p, and every sub-ridge key below comes out sorted.
            let m = m as usize;
            let mut v = [0u32; 6];
            let mut t = 0;
            for (l, &x) in gf.v.iter().enumerate() {
                if l != m {
                    v[t] = x;
                    t += 1;
                }
            }
            v[5] = pid;
            let mut nb = [u32::MAX; 6];
            nb[5] = h;
            let id = self.facets.len() as u32;
            self.facets.push(Facet {
                v,
                nb,
                n,
                b,
                alive: true,
                seen: 0,
                visible: 0,
                dist: 0.0,
            });
            self.facets[h as usize].nb[j as usize] = id;
            // The facet's other ridges contain p; each is keyed by its four horizon vertices
            // and must be shared with exactly one other new facet.
            for (k, key) in sub_ridge_keys(&v).into_iter().enumerate() {
                match self.links.insert(key, id, k as u8) {
                    Link::First => {}
                    Link::Pair(other, ok) => {
                        self.facets[id as usize].nb[k] = other;
                        self.facets[other as usize].nb[ok as usize] = id;
                    }
                    Link::Overfull => return false,
                }
            }
        }
        if self.links.unpaired != 0 {
            return false;
        }
        for &g in &visible {
            self.facets[g as usize].alive = false;
        }
        self.alive -= visible.len() as u32;
        let queue_below = upper.max(0.0) + self.eps;
        for id in first_new..self.facets.len() as u32 {
            let b = self.facets[id as usize].b;
            if b <= queue_below {
                self.heap.push(Nearest::new(b, id));
            }
        }
        self.alive += self.facets.len() as u32 - first_new;
        self.visible = visible;
        self.horizon = horizon;
        true
    }
}

enum Link {
    First,
    Pair(u32, u8),
    Overfull,
}

/// The five sub-ridge keys of a new facet: its sorted horizon vertices v[..5] without v[k],
/// four 16-bit ids packed in order (prefix and suffix products, no inner loop).
#[inline]
fn sub_ridge_keys(v: &[u32; 6]) -> [u64; 5] {
    let x: [u64; 5] = std::array::from_fn(|k| v[k] as u64);
    let (pre2, pre3) = (x[0] << 16 | x[1], (x[0] << 32) | (x[1] << 16) | x[2]);
    let (suf2, suf3) = (x[3] << 16 | x[4], (x[2] << 32) | (x[3] << 16) | x[4]);
    [
        x[1] << 48 | suf3,
        x[0] << 48 | suf3,
        pre2 << 32 | suf2,
        pre3 << 16 | x[4],
        pre3 << 16 | x[3],
    ]
}

/// Vertex ids are packed as 16 bits in the sub-ridge keys: the search stops at its bracket
/// (as at `max_iterations`) before a polytope would have more vertices. The facet cap is
/// reached long before (every point adds at least six facets).
const MAX_VERTICES: usize = 1 << 16;

/// Open-addressing table pairing the new facets around each sub-ridge (4 vertex ids). Slots
/// carry the generation that wrote them, so emptying the table is one increment.
struct LinkTable {
    slots: Vec<Slot>,
    mask: usize,
    generation: u16,
    unpaired: usize,
}

#[derive(Clone, Copy)]
struct Slot {
    key: u64,
    facet: u32,
    k: u8,
    paired: bool,
    generation: u16,
}

impl LinkTable {
    fn new() -> Self {
        LinkTable {
            slots: Vec::new(),
            mask: 0,
            generation: 0,
            unpaired: 0,
        }
    }

    /// Empty the table, sized for `n` keys at load factor <= 1/2.
    fn reset(&mut self, n: usize) {
        let cap = (2 * n.max(8)).next_power_of_two();
        self.generation = self.generation.wrapping_add(1);
        if cap > self.slots.len() || self.generation == 0 {
            let empty = Slot {
                key: 0,
                facet: 0,
                k: 0,
                paired: false,
                generation: 0,
            };
            self.slots.clear();
            self.slots.resize(cap.max(self.slots.capacity()), empty);
            self.generation = 1;
        }
        self.mask = cap - 1;
        self.unpaired = 0;
    }

    fn insert(&mut self, packed: u64, facet: u32, k: u8) -> Link {
        let mut i = (packed.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 32) as usize & self.mask;
        loop {
            let slot = &mut self.slots[i];
            if slot.generation != self.generation {
                *slot = Slot {
                    key: packed,
                    facet,
                    k,
                    paired: false,
                    generation: self.generation,
                };
                self.unpaired += 1;
                return Link::First;
            }
            if slot.key == packed {
                if slot.paired {
                    return Link::Overfull;
                }
                slot.paired = true;
                self.unpaired -= 1;
                return Link::Pair(slot.facet, slot.k);
            }
            i = (i + 1) & self.mask;
        }
    }
}
