//! Convex pieces of a watertight mesh, for the casts' hull bounds: the triangles split into
//! regions across the mesh's concave edges (a mallet's handle and its head), each bounded by
//! its own convex hull.
//!
//! Every triangle lies in its piece's hull, so the mesh lies in the union of the hulls and
//! the least gap to them bounds the gap to the mesh from below, whatever the split. Where a
//! piece is convex, its hull's surface is the mesh's, so that bound is the gap itself: the
//! casts then need no mesh walk near the handle of a hammer, which lies deep inside the
//! whole object's hull (the walks over a 37k-triangle mallet's handle cost most of its
//! simulation).

/// Most pieces: the regions beyond the largest `PIECES_MAX - 1` with a hull (flat ones have
/// none) share one piece. Each piece costs one GJK run per cast step.
pub const PIECES_MAX: usize = 8;

/// The pieces are kept only when their hulls' volumes sum to at most this fraction of the
/// whole mesh's hull: else they bound the mesh little tighter than the whole hull for
/// several times its cost (a torus is one region of locally convex edges, its hull the
/// whole one's).
pub const PIECES_MAX_VOLUME_FRACTION: f64 = 0.6;

/// An edge is convex when each triangle's far vertex lies at most this far (relative to the
/// mesh's box diagonal) above the other's plane (flat edges join regions too).
const CONVEX_EDGE_TOLERANCE: f64 = 1e-7;

/// The triangles of each region, largest first (ties by first triangle): triangles joined by
/// convex edges (shared by exactly two triangles), outward orientation assumed (a watertight,
/// repaired mesh). Deterministic.
pub(crate) fn regions(vertices: &[[f64; 3]], triangles: &[[u32; 3]]) -> Vec<Vec<u32>> {
    use nalgebra::Vector3;
    let n = triangles.len();
    let v = |i: u32| Vector3::from(vertices[i as usize]);
    let (lo, hi) = vertices.iter().fold(
        (Vector3::repeat(f64::MAX), Vector3::repeat(f64::MIN)),
        |(lo, hi), p| (lo.inf(&Vector3::from(*p)), hi.sup(&Vector3::from(*p))),
    );
    let tol = CONVEX_EDGE_TOLERANCE * (hi - lo).norm();
    let normal = |t: usize| {
        let [a, b, c] = triangles[t];
        (v(b) - v(a)).cross(&(v(c) - v(a))).try_normalize(0.0)
    };
    // (edge's lower vertex, upper vertex, triangle, far vertex), sorted: a shared edge's two
    // triangles come in a row
    let mut edges: Vec<(u32, u32, u32, u32)> = Vec::with_capacity(3 * n);
    for (t, tri) in triangles.iter().enumerate() {
        for k in 0..3 {
            let (a, b, far) = (tri[k], tri[(k + 1) % 3], tri[(k + 2) % 3]);
            edges.push((a.min(b), a.max(b), t as u32, far));
        }
    }
    edges.sort_unstable();
    let mut parent: Vec<u32> = (0..n as u32).collect();
    fn root(p: &mut [u32], mut i: u32) -> u32 {
        while p[i as usize] != i {
            p[i as usize] = p[p[i as usize] as usize];
            i = p[i as usize];
        }
        i
    }
    let mut i = 0;
    while i < edges.len() {
        let mut j = i + 1;
        while j < edges.len() && edges[j].0 == edges[i].0 && edges[j].1 == edges[i].1 {
            j += 1;
        }
        if j - i == 2 {
            let ((a, _, t1, f1), (_, _, t2, f2)) = (edges[i], edges[i + 1]);
            let below = |t: u32, far: u32| {
                normal(t as usize).is_some_and(|nrm| nrm.dot(&(v(far) - v(a))) <= tol)
            };
            if below(t1, f2) && below(t2, f1) {
                let (r1, r2) = (root(&mut parent, t1), root(&mut parent, t2));
                // (the smaller root wins: the regions do not depend on the merge order)
                let (keep, gone) = (r1.min(r2), r1.max(r2));
                parent[gone as usize] = keep;
            }
        }
        i = j;
    }
    let mut by_root: std::collections::BTreeMap<u32, Vec<u32>> = Default::default();
    for t in 0..n as u32 {
        let r = root(&mut parent, t);
        by_root.entry(r).or_default().push(t);
    }
    let mut out: Vec<Vec<u32>> = by_root.into_values().collect();
    out.sort_by(|a, b| b.len().cmp(&a.len()).then(a[0].cmp(&b[0])));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cube_is_one_region_and_two_cubes_two() {
        let (v, t) = crate::object::test_meshes::cube([0.0; 3], 0.02);
        assert_eq!(regions(&v, &t).len(), 1);
        let (mut v2, mut t2) = crate::object::test_meshes::cube([0.1, 0.0, 0.0], 0.02);
        let off = v.len() as u32;
        t2.iter_mut()
            .for_each(|tri| tri.iter_mut().for_each(|i| *i += off));
        let (mut v, mut t) = (v, t);
        v.append(&mut v2);
        t.append(&mut t2);
        let r = regions(&v, &t);
        assert_eq!(r.len(), 2);
        assert_eq!(r[0].len() + r[1].len(), t.len());
    }
}
