//! Reproducible object meshes built in code, for tests and benchmarks of the pipeline
//! (the Python package has the full built-in object set, `pfc_rs.datasets`).

use std::f64::consts::PI;

/// Vertices (metres) and triangles of a mesh.
pub type MeshData = (Vec<[f64; 3]>, Vec<[u32; 3]>);

/// A tool handle: a UV ellipsoid with semi-axes (120, 18, 25) mm along x, y, z, flattened by
/// superellipse exponents into a rounded-box section; `nu` x `nv` quads give
/// 2 nu (nv - 1) triangles (100 x 50: 9,800, the benchmarks' ~10k-triangle tool).
pub fn tool_handle(nu: usize, nv: usize) -> MeshData {
    let (a, b, c) = (0.12, 0.018, 0.025);
    let se = |t: f64, e: f64| t.signum() * t.abs().powf(e);
    let mut v = vec![[-a, 0.0, 0.0]];
    for j in 1..nv {
        let th = PI * j as f64 / nv as f64; // along x
        for i in 0..nu {
            let ph = 2.0 * PI * i as f64 / nu as f64;
            let r = se(th.sin(), 0.6);
            v.push([
                -a * se(th.cos(), 0.8),
                b * r * se(ph.cos(), 0.6),
                c * r * se(ph.sin(), 0.6),
            ]);
        }
    }
    v.push([a, 0.0, 0.0]);
    let last = (v.len() - 1) as u32;
    let idx = |j: usize, i: usize| (1 + (j - 1) * nu + i % nu) as u32;
    let mut t = Vec::new();
    for i in 0..nu {
        t.push([0, idx(1, i + 1), idx(1, i)]);
        t.push([last, idx(nv - 1, i), idx(nv - 1, i + 1)]);
    }
    for j in 1..nv - 1 {
        for i in 0..nu {
            t.push([idx(j, i), idx(j, i + 1), idx(j + 1, i + 1)]);
            t.push([idx(j, i), idx(j + 1, i + 1), idx(j + 1, i)]);
        }
    }
    (v, t)
}

/// A cylinder along x (radius and length in metres) meshed as CAD exports mesh one: its side
/// as `segments` full-length strips (two triangles each, as long as the cylinder and
/// `2 pi r / segments` wide), each end as `rings` concentric rings of small triangles.
pub fn strip_cylinder(radius: f64, length: f64, segments: usize, rings: usize) -> MeshData {
    let (n, k) = (segments, rings.max(1));
    let mut v = Vec::new();
    // Per end: the centre, then ring j = 1..=k (j = k: the rim), n vertices each.
    for end in 0..2 {
        let x = if end == 0 {
            -0.5 * length
        } else {
            0.5 * length
        };
        v.push([x, 0.0, 0.0]);
        for j in 1..=k {
            let r = radius * j as f64 / k as f64;
            for i in 0..n {
                let a = 2.0 * PI * i as f64 / n as f64;
                v.push([x, r * a.cos(), r * a.sin()]);
            }
        }
    }
    let per_end = 1 + k * n;
    let at = |end: usize, j: usize, i: usize| (end * per_end + 1 + (j - 1) * n + i % n) as u32;
    let centre = |end: usize| (end * per_end) as u32;
    let mut t = Vec::new();
    for end in 0..2 {
        // Outward: -x at the first end, +x at the second (the rings turn counter-clockwise
        // about +x).
        let face = |t: &mut Vec<[u32; 3]>, a: u32, b: u32, c: u32| {
            t.push(if end == 0 { [a, c, b] } else { [a, b, c] })
        };
        for i in 0..n {
            face(&mut t, centre(end), at(end, 1, i), at(end, 1, i + 1));
            for j in 1..k {
                face(
                    &mut t,
                    at(end, j, i),
                    at(end, j + 1, i),
                    at(end, j + 1, i + 1),
                );
                face(
                    &mut t,
                    at(end, j, i),
                    at(end, j + 1, i + 1),
                    at(end, j, i + 1),
                );
            }
        }
    }
    for i in 0..n {
        let (a, b, c, d) = (at(0, k, i), at(0, k, i + 1), at(1, k, i + 1), at(1, k, i));
        t.push([a, b, c]);
        t.push([a, c, d]);
    }
    (v, t)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every directed edge comes once, and its reverse once.
    fn closed_and_consistently_wound(t: &[[u32; 3]]) -> bool {
        let mut edges = std::collections::HashMap::new();
        for tri in t {
            for k in 0..3 {
                *edges.entry((tri[k], tri[(k + 1) % 3])).or_insert(0) += 1;
            }
        }
        edges
            .iter()
            .all(|(&(a, b), &n)| n == 1 && edges.get(&(b, a)) == Some(&1))
    }

    #[test]
    fn strip_cylinder_is_closed_outward_and_long_stripped() {
        let (v, t) = strip_cylinder(0.015, 0.2, 40, 3);
        assert_eq!(t.len(), 2 * 40 * (2 * 3 - 1) + 2 * 40);
        assert!(closed_and_consistently_wound(&t));
        // Outward: the signed volume is the cylinder's (up to the polygon's area).
        let vol: f64 = t
            .iter()
            .map(|tri| {
                let [a, b, c] = tri.map(|i| nalgebra::Vector3::from(v[i as usize]));
                a.dot(&b.cross(&c)) / 6.0
            })
            .sum();
        let polygon = 0.5 * 40.0 * 0.015f64.powi(2) * (2.0 * PI / 40.0).sin();
        assert!((vol - polygon * 0.2).abs() < 1e-12, "{vol}");
    }

    #[test]
    fn tool_handle_is_closed_with_the_stated_size() {
        let (v, t) = tool_handle(100, 50);
        assert_eq!(t.len(), 9800);
        assert!(closed_and_consistently_wound(&t));
        let xmax = v.iter().map(|p| p[0]).fold(f64::MIN, f64::max);
        assert!((xmax - 0.12).abs() < 1e-12);
    }
}
