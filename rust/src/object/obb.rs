//! An OBB tree over the walk tree's leaves (Gottschalk, Lin & Manocha, "OBBTree", SIGGRAPH
//! 1996): each node's box is fitted along the principal axes of its leaves' points, for the
//! exact gap walks over meshes of long strips.
//!
//! An axis-aligned box of a patch of a curved surface is as thick as the patch is wide
//! wherever the surface's normal is off the object's axes, and an exact walk opens every such
//! box within the part's gap. A group of pieces of a finely meshed cylinder lies within its
//! own sagitta of its principal plane, so its oriented box is microns thick. (Over whole
//! strips the boxes are as long as the strips, 222 mm on the strip mallet, and any tilt
//! makes them thick: that tree opened more nodes than the axis-aligned one.)

use nalgebra::{Matrix3, Vector3};

/// An oriented box: the points `c + sum_j s_j h_j axes.row(j)` with `|s_j| <= 1`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Obb {
    /// Centre (object frame, metres).
    pub c: Vector3<f64>,
    /// Orthonormal axes, one per row (object frame).
    pub axes: Matrix3<f64>,
    /// Half extents along the axes (metres, >= 0).
    pub h: Vector3<f64>,
}

impl Obb {
    /// Smallest value of `d . x` over the box.
    #[inline]
    pub fn min_along(&self, d: &Vector3<f64>) -> f64 {
        let a = self.axes * d;
        d.dot(&self.c) - (a.x.abs() * self.h.x + a.y.abs() * self.h.y + a.z.abs() * self.h.z)
    }

    /// Half extents of the box's axis-aligned box.
    #[inline]
    pub fn aabb_half_extents(&self) -> Vector3<f64> {
        self.axes.abs().transpose() * self.h
    }
}

/// A node: a leaf holds one walk-tree leaf, an internal node its two children at `kid`, `kid + 1`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ObbNode {
    pub obb: Obb,
    kid: u32,
    leaf: u32,
}

const INTERNAL: u32 = u32::MAX;

impl ObbNode {
    /// The walk-tree leaf of a leaf node, `None` for an internal node.
    #[inline]
    pub fn leaf(&self) -> Option<u32> {
        (self.leaf != INTERNAL).then_some(self.leaf)
    }
}

/// The tree; node 0 is the root.
#[derive(Clone, Debug)]
pub(crate) struct ObbTree {
    nodes: Vec<ObbNode>,
}

/// Depth of the tree and bound of the traversal stack: surface-area splits down to
/// [`SAH_DEPTH`], median splits below (depth <= log2(leaves) + 1 more, leaves < 2^31).
const MAX_DEPTH: usize = 96;
const SAH_DEPTH: usize = 48;

impl ObbTree {
    /// Build over items: item `i` is the convex hull of `points[starts[i]..starts[i + 1]]`
    /// (at least one point each) and stands for walk-tree leaf `i`. Binned surface-area
    /// splits of the items' centroids, as parry builds its BVH (median splits along the box's
    /// longest axis opened 7-70 % more nodes on the strip mallet); the median where every
    /// centroid falls in one bin. Deterministic. `None` for no items.
    pub fn new(starts: &[u32], points: &[Vector3<f64>]) -> Option<Self> {
        let n = starts.len().checked_sub(1)?;
        if n == 0 || n >= INTERNAL as usize {
            return None;
        }
        let item = |i: u32| &points[starts[i as usize] as usize..starts[i as usize + 1] as usize];
        // Rounding margin of the fitted boxes (relative to the coordinates' size, as the
        // projections round).
        let scale = points.iter().fold(1.0f64, |m, p| m.max(p.amax()));
        let margin = 1e-12 * scale;
        let centroids: Vec<Vector3<f64>> = (0..n as u32)
            .map(|i| item(i).iter().sum::<Vector3<f64>>() / item(i).len() as f64)
            .collect();
        let boxes: Vec<(Vector3<f64>, Vector3<f64>)> = (0..n as u32)
            .map(|i| {
                item(i).iter().fold(
                    (Vector3::repeat(f64::MAX), Vector3::repeat(f64::MIN)),
                    |(lo, hi), p| (lo.inf(p), hi.sup(p)),
                )
            })
            .collect();
        let fit = |ids: &[u32]| -> Obb {
            // (a leaf: its polygon's own frame, no eigen decomposition)
            let axes = match ids {
                [i] => polygon_axes(item(*i)),
                _ => None,
            }
            .unwrap_or_else(|| {
                // (moments about the node's first point: an object far from the origin would
                // lose the covariance to cancellation)
                let o = item(ids[0])[0];
                let (mut k, mut sum, mut sq) = (0.0, Vector3::zeros(), Matrix3::zeros());
                for p in ids.iter().flat_map(|&i| item(i)) {
                    let d = p - o;
                    k += 1.0;
                    sum += d;
                    sq += d * d.transpose();
                }
                let mean = sum / k;
                principal_axes(&(sq / k - mean * mean.transpose()))
            });
            let (mut lo, mut hi) = (Vector3::repeat(f64::MAX), Vector3::repeat(f64::MIN));
            for p in ids.iter().flat_map(|&i| item(i)) {
                let q = axes * p;
                lo = lo.inf(&q);
                hi = hi.sup(&q);
            }
            Obb {
                c: axes.transpose() * ((lo + hi) * 0.5),
                axes,
                h: (hi - lo) * 0.5 + Vector3::repeat(margin),
            }
        };
        let mut ids: Vec<u32> = (0..n as u32).collect();
        let mut nodes = Vec::with_capacity(2 * n);
        nodes.push(ObbNode {
            obb: fit(&ids),
            kid: INTERNAL,
            leaf: INTERNAL,
        });
        // (node, first, end, depth): ranges of `ids` still to split
        let mut todo = vec![(0usize, 0usize, n, 0usize)];
        while let Some((node, first, end, depth)) = todo.pop() {
            if end - first == 1 {
                nodes[node].leaf = ids[first];
                continue;
            }
            let sah = (depth < SAH_DEPTH)
                .then(|| sah_split(&mut ids[first..end], &centroids, &boxes))
                .flatten();
            let half = sah.unwrap_or_else(|| {
                let obb = nodes[node].obb;
                let axis = obb.axes.row(obb.h.imax()).transpose();
                let half = (end - first) / 2;
                ids[first..end].select_nth_unstable_by(half, |&a, &b| {
                    axis.dot(&centroids[a as usize])
                        .total_cmp(&axis.dot(&centroids[b as usize]))
                        .then(a.cmp(&b))
                });
                half
            });
            let kid = nodes.len();
            nodes[node].kid = kid as u32;
            for (a, b) in [(first, first + half), (first + half, end)] {
                nodes.push(ObbNode {
                    obb: fit(&ids[a..b]),
                    kid: INTERNAL,
                    leaf: INTERNAL,
                });
            }
            todo.push((kid + 1, first + half, end, depth + 1));
            todo.push((kid, first, first + half, depth + 1));
        }
        Some(ObbTree { nodes })
    }

    /// Node `i`.
    #[inline]
    pub fn node(&self, i: u32) -> &ObbNode {
        &self.nodes[i as usize]
    }

    /// Every node (tests).
    #[cfg(test)]
    pub(crate) fn nodes(&self) -> &[ObbNode] {
        &self.nodes
    }

    /// Calls `leaf` for every leaf whose path from the root `enter` accepts (each node's box,
    /// the leaf's own included), depth first.
    pub fn visit_leaves(&self, enter: impl Fn(&Obb) -> bool, mut leaf: impl FnMut(u32)) {
        let mut stack = [0u32; MAX_DEPTH + 1];
        let mut depth = 1usize;
        while depth > 0 {
            depth -= 1;
            let node = &self.nodes[stack[depth] as usize];
            if !enter(&node.obb) {
                continue;
            }
            match node.leaf() {
                Some(l) => leaf(l),
                None => {
                    stack[depth] = node.kid + 1;
                    stack[depth + 1] = node.kid;
                    depth += 2;
                }
            }
        }
    }

    /// The leaf minimising a cost, as parry's `Bvh::find_best`: `node_cost(node, best)` bounds
    /// the cost of every leaf below `node` from below (`f64::MAX`: skip it), `leaf_cost(leaf,
    /// best)` is the cost of a leaf (`None`: none). Depth first, the cheaper child first; a
    /// deferred sibling is skipped when the best has since dropped to its bound. Returns the
    /// best (leaf, cost) below `max_cost`.
    pub fn find_best(
        &self,
        max_cost: f64,
        node_cost: impl Fn(&ObbNode, f64) -> f64,
        leaf_cost: impl Fn(u32, f64) -> Option<f64>,
    ) -> Option<(u32, f64)> {
        self.find_best_cut(0, max_cost, node_cost, leaf_cost, |_, _| {})
    }

    /// [`ObbTree::find_best`] below node `from` (an internal node is not costed itself: the
    /// caller has), reporting the cut where the walk stopped: `cut(node, cost)` for every node
    /// costed but not opened (skipped, a leaf, or deferred until the best dropped to its
    /// bound). The cut's nodes hold every leaf below `from`, each once.
    pub fn find_best_cut(
        &self,
        from: u32,
        max_cost: f64,
        node_cost: impl Fn(&ObbNode, f64) -> f64,
        leaf_cost: impl Fn(u32, f64) -> Option<f64>,
        mut cut: impl FnMut(u32, f64),
    ) -> Option<(u32, f64)> {
        let mut best = (u32::MAX, max_cost);
        let mut found = false;
        let top = &self.nodes[from as usize];
        if let Some(leaf) = top.leaf() {
            let s = node_cost(top, max_cost);
            cut(from, s);
            if s < max_cost {
                return leaf_cost(leaf, max_cost)
                    .filter(|&c| c < max_cost)
                    .map(|c| (leaf, c));
            }
            return None;
        }
        let mut stack = [(0u32, 0.0f64); MAX_DEPTH];
        let mut depth = 0usize;
        let mut cur = from as usize;
        loop {
            let kid = self.nodes[cur].kid as usize;
            let (mut a, mut b) = (kid, kid + 1);
            let (mut sa, mut sb) = (
                node_cost(&self.nodes[a], best.1),
                node_cost(&self.nodes[b], best.1),
            );
            if sa > sb {
                std::mem::swap(&mut a, &mut b);
                std::mem::swap(&mut sa, &mut sb);
            }
            let mut next = None;
            for (c, s) in [(a, sa), (b, sb)] {
                if !(s < best.1) || s == f64::MAX {
                    cut(c as u32, s);
                    continue;
                }
                match self.nodes[c].leaf() {
                    Some(leaf) => {
                        cut(c as u32, s);
                        if let Some(v) = leaf_cost(leaf, best.1) {
                            if v < best.1 {
                                (best, found) = ((leaf, v), true);
                            }
                        }
                    }
                    None if next.is_none() => next = Some(c),
                    None => {
                        stack[depth] = (c as u32, s);
                        depth += 1;
                    }
                }
            }
            cur = match next {
                Some(c) => c,
                None => loop {
                    if depth == 0 {
                        return found.then_some(best);
                    }
                    depth -= 1;
                    let (c, s) = stack[depth];
                    if s < best.1 {
                        break c as usize;
                    }
                    cut(c, s);
                },
            };
        }
    }
}

/// A binned surface-area-heuristic split of `ids` (16 bins of the centroids' longest axis):
/// reorders `ids` and returns the size of the first part, `None` when every centroid falls
/// in one bin.
fn sah_split(
    ids: &mut [u32],
    centroids: &[Vector3<f64>],
    boxes: &[(Vector3<f64>, Vector3<f64>)],
) -> Option<usize> {
    const BINS: usize = 16;
    let (lo, hi) = ids.iter().fold(
        (Vector3::repeat(f64::MAX), Vector3::repeat(f64::MIN)),
        |(lo, hi), &i| {
            (
                lo.inf(&centroids[i as usize]),
                hi.sup(&centroids[i as usize]),
            )
        },
    );
    let a = (hi - lo).imax();
    let span = hi[a] - lo[a];
    if !(span > 0.0) {
        return None;
    }
    let bin =
        |i: u32| (((centroids[i as usize][a] - lo[a]) / span * BINS as f64) as usize).min(BINS - 1);
    let empty = (Vector3::repeat(f64::MAX), Vector3::repeat(f64::MIN), 0usize);
    let mut bins = [empty; BINS];
    for &i in ids.iter() {
        let (b, (l, h)) = (bin(i), boxes[i as usize]);
        bins[b] = (bins[b].0.inf(&l), bins[b].1.sup(&h), bins[b].2 + 1);
    }
    let area = |(l, h, n): (Vector3<f64>, Vector3<f64>, usize)| {
        if n == 0 {
            return 0.0;
        }
        let e = h - l;
        (e.x * e.y + e.y * e.z + e.z * e.x) * n as f64
    };
    let merge = |x: (Vector3<f64>, Vector3<f64>, usize), y: (Vector3<f64>, Vector3<f64>, usize)| {
        (x.0.inf(&y.0), x.1.sup(&y.1), x.2 + y.2)
    };
    let mut right = [empty; BINS];
    for k in (0..BINS - 1).rev() {
        right[k] = merge(right[k + 1], bins[k + 1]);
    }
    let (mut left, mut best) = (empty, None::<(f64, usize)>);
    for k in 0..BINS - 1 {
        left = merge(left, bins[k]);
        if left.2 == 0 || right[k].2 == 0 {
            continue;
        }
        let cost = area(left) + area(right[k]);
        if best.is_none_or(|(c, _)| cost < c) {
            best = Some((cost, k));
        }
    }
    let (_, k) = best?;
    // (a stable partition: the same input gives the same order)
    let (mut l, mut r): (Vec<u32>, Vec<u32>) = ids.iter().partition(|&&i| bin(i) <= k);
    let m = l.len();
    l.append(&mut r);
    ids.copy_from_slice(&l);
    Some(m)
}

/// A planar polygon's frame (rows): its longest chord from the first point, the in-plane
/// normal to it, the plane's normal; `None` when the polygon is degenerate.
fn polygon_axes(p: &[Vector3<f64>]) -> Option<Matrix3<f64>> {
    let chord = p
        .iter()
        .map(|q| q - p[0])
        .max_by(|a, b| a.norm_squared().total_cmp(&b.norm_squared()))?;
    let area: Vector3<f64> = p
        .windows(2)
        .map(|w| (w[0] - p[0]).cross(&(w[1] - p[0])))
        .sum();
    let a0 = chord.try_normalize(1e-300)?;
    let a2 = (area - a0 * a0.dot(&area)).try_normalize(1e-300)?;
    let a1 = a2.cross(&a0);
    Some(Matrix3::from_rows(&[
        a0.transpose(),
        a1.transpose(),
        a2.transpose(),
    ]))
}

/// Orthonormal principal axes (rows, largest variance first) of a covariance matrix; the
/// object's axes where it has no clear principal frame (NaN, or all variance zero).
fn principal_axes(cov: &Matrix3<f64>) -> Matrix3<f64> {
    let eig = nalgebra::SymmetricEigen::new(*cov);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&i, &j| {
        eig.eigenvalues[j]
            .total_cmp(&eig.eigenvalues[i])
            .then(i.cmp(&j))
    });
    let a0 = eig.eigenvectors.column(order[0]).into_owned();
    let a1 = eig.eigenvectors.column(order[1]).into_owned();
    // Re-orthonormalised, so the box's rows are orthonormal to rounding.
    let Some(a0) = a0.try_normalize(1e-12) else {
        return Matrix3::identity();
    };
    let Some(a1) = (a1 - a0 * a0.dot(&a1)).try_normalize(1e-12) else {
        return Matrix3::identity();
    };
    let a2 = a0.cross(&a1);
    if !(a0
        .iter()
        .chain(a1.iter())
        .chain(a2.iter())
        .all(|x| x.is_finite()))
    {
        return Matrix3::identity();
    }
    Matrix3::from_rows(&[a0.transpose(), a1.transpose(), a2.transpose()])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Appends the leaves below node `i`, by walking the tree.
    fn collect(t: &[ObbNode], i: usize, out: &mut Vec<u32>) {
        match t[i].leaf() {
            Some(l) => out.push(l),
            None => {
                collect(t, t[i].kid as usize, out);
                collect(t, t[i].kid as usize + 1, out);
            }
        }
    }

    /// Every node's box holds every point of the items below it (the walk's bounds rest on
    /// it), the leaves are the items once each, and a curved patch's boxes are thin: pieces of
    /// a cylinder's strips, as the walk tree cuts them.
    #[test]
    fn boxes_hold_their_items_and_are_thin_on_a_cylinder() {
        // 64 strips of a 15 mm cylinder, 200 mm long, cut into 10 pieces each (quads as items)
        let (r, len) = (0.015, 0.2);
        let mut starts = vec![0u32];
        let mut points = Vec::new();
        for s in 0..64 {
            let (a0, a1) = (
                std::f64::consts::TAU * s as f64 / 64.0,
                std::f64::consts::TAU * (s + 1) as f64 / 64.0,
            );
            for k in 0..10 {
                let (x0, x1) = (len * k as f64 / 10.0, len * (k + 1) as f64 / 10.0);
                for (x, a) in [(x0, a0), (x1, a0), (x1, a1), (x0, a1)] {
                    points.push(Vector3::new(x + 0.3, r * a.cos() - 0.1, r * a.sin() + 0.2));
                }
                starts.push(points.len() as u32);
            }
        }
        let n = starts.len() - 1;
        let tree = ObbTree::new(&starts, &points).unwrap();
        let nodes = tree.nodes();
        assert_eq!(nodes.len(), 2 * n - 1);
        // items below each node, by walking the tree
        let mut below = vec![Vec::new(); nodes.len()];
        for (i, b) in below.iter_mut().enumerate() {
            collect(nodes, i, b);
        }
        let mut all = below[0].clone();
        all.sort();
        assert_eq!(all, (0..n as u32).collect::<Vec<_>>());
        let mut thin = 0;
        for (node, items) in nodes.iter().zip(&below) {
            let o = &node.obb;
            let orth = o.axes * o.axes.transpose() - Matrix3::identity();
            assert!(orth.amax() < 1e-12);
            for &i in items {
                for p in &points[starts[i as usize] as usize..starts[i as usize + 1] as usize] {
                    let q = o.axes * (p - o.c);
                    for j in 0..3 {
                        assert!(q[j].abs() <= o.h[j], "node misses a point: {q:?} {:?}", o.h);
                    }
                    for d in [
                        Vector3::x(),
                        Vector3::y(),
                        Vector3::z(),
                        Vector3::new(0.3, -0.8, 0.5).normalize(),
                    ] {
                        assert!(o.min_along(&d) <= d.dot(p) + 1e-15);
                    }
                }
            }
            // groups of 8 strips (arc 0.785 rad) or fewer are within their sagitta of a plane
            if items.len() <= 8 && items.len() > 1 {
                thin += 1;
                assert!(
                    o.h.min() <= r * (1.0 - (0.5 * 0.785f64).cos()) + 1e-9,
                    "{:?}",
                    o.h
                );
            }
            let e = o.aabb_half_extents();
            for j in 0..3 {
                let corner_span: f64 = (0..3).map(|k| o.axes[(k, j)].abs() * o.h[k]).sum();
                assert!((e[j] - corner_span).abs() < 1e-15);
            }
        }
        assert!(thin > 100, "{thin}");
        // The depth stays within the traversal stack on a lopsided set (points at 2^-k:
        // a surface-area split cuts off the few largest, 100 levels for 400 points).
        let (mut st, mut pts) = (vec![0u32], Vec::new());
        for k in 0..400 {
            pts.push(Vector3::new(0.5f64.powi(k), 0.0, 0.0));
            st.push(pts.len() as u32);
        }
        let t = ObbTree::new(&st, &pts).unwrap();
        fn depth(t: &[ObbNode], i: usize) -> usize {
            match t[i].leaf() {
                Some(_) => 1,
                None => 1 + depth(t, t[i].kid as usize).max(depth(t, t[i].kid as usize + 1)),
            }
        }
        let d = depth(t.nodes(), 0);
        assert!(d <= MAX_DEPTH && d > SAH_DEPTH, "depth {d}");
        let hit = t.find_best(f64::MAX, |_, _| 0.0, |l, _| Some(l as f64));
        assert_eq!(hit, Some((0, 0.0)));
        // a point query by find_best: the nearest item centroid's box, against brute force
        let q = Vector3::new(0.41, -0.08, 0.21);
        let cost = |l: u32| {
            let p = &points[starts[l as usize] as usize..starts[l as usize + 1] as usize];
            p.iter().map(|p| (p - q).norm()).fold(f64::MAX, f64::min)
        };
        let best = tree
            .find_best(
                f64::MAX,
                |node, _| {
                    let o = &node.obb;
                    let d = o.axes * (q - o.c);
                    (0..3)
                        .map(|j| (d[j].abs() - o.h[j]).max(0.0).powi(2))
                        .sum::<f64>()
                        .sqrt()
                },
                |l, _| Some(cost(l)),
            )
            .unwrap();
        let brute = (0..n as u32).map(cost).fold(f64::MAX, f64::min);
        assert_eq!(best.1, brute);
    }

    /// A walk's cut holds every leaf below its start node exactly once, and the walk from the
    /// root finds what `find_best` finds: the nearest of random points to a random query
    /// point, by each node's box distance, from the root and from every internal node.
    #[test]
    fn a_walks_cut_holds_every_leaf_below_it_once() {
        let mut rnd = crate::testing::uniform(0x9e3779b97f4a7c15);
        let points: Vec<Vector3<f64>> = (0..500)
            .map(|_| Vector3::new(rnd(), 0.3 * rnd(), 0.1 * rnd()))
            .collect();
        let starts: Vec<u32> = (0..=points.len() as u32).collect();
        let tree = ObbTree::new(&starts, &points).unwrap();
        let nodes = tree.nodes();
        for _ in 0..20 {
            let q = Vector3::new(rnd(), rnd(), rnd()) - Vector3::repeat(0.3);
            // (the box's distance from q: its slabs' excess, a lower bound for its points)
            let box_d = |n: &ObbNode| {
                let d = n.obb.axes * (q - n.obb.c);
                (d.abs() - n.obb.h).sup(&Vector3::zeros()).norm()
            };
            let leaf_d = |l: u32, _: f64| Some((points[l as usize] - q).norm());
            let plain = tree.find_best(f64::MAX, |n, _| box_d(n), leaf_d);
            let brute = (0..points.len() as u32)
                .map(|l| (l, (points[l as usize] - q).norm()))
                .min_by(|a, b| a.1.total_cmp(&b.1));
            assert_eq!(plain, brute);
            for from in (0..nodes.len()).filter(|&i| nodes[i].leaf().is_none()) {
                let mut cut = Vec::new();
                let found = tree.find_best_cut(
                    from as u32,
                    f64::MAX,
                    |n, _| box_d(n),
                    leaf_d,
                    |n, c| cut.push((n, c)),
                );
                let (mut want, mut got) = (Vec::new(), Vec::new());
                collect(nodes, from, &mut want);
                for &(n, c) in &cut {
                    assert_eq!(c, box_d(&nodes[n as usize]));
                    collect(nodes, n as usize, &mut got);
                }
                want.sort();
                got.sort();
                assert_eq!(got, want, "from node {from}");
                if from == 0 {
                    assert_eq!(found, plain);
                    assert!(
                        cut.len() < points.len() / 4,
                        "{} of {}",
                        cut.len(),
                        points.len()
                    );
                }
            }
        }
    }
}
