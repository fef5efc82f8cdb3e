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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tool_handle_is_closed_with_the_stated_size() {
        let (v, t) = tool_handle(100, 50);
        assert_eq!(t.len(), 9800);
        let mut edges = std::collections::HashMap::new();
        for tri in &t {
            for k in 0..3 {
                *edges.entry((tri[k], tri[(k + 1) % 3])).or_insert(0) += 1;
            }
        }
        // closed and consistently wound: every directed edge once, its reverse once
        assert!(edges
            .iter()
            .all(|(&(a, b), &n)| n == 1 && edges.get(&(b, a)) == Some(&1)));
        let xmax = v.iter().map(|p| p[0]).fold(f64::MIN, f64::max);
        assert!((xmax - 0.12).abs() < 1e-12);
    }
}
