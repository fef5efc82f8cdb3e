//! Small dense helpers in R^6, kept allocation-free for the per-pose hot path.

use super::Wrench;

#[inline]
pub fn dot6(a: &Wrench, b: &Wrench) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3] + a[4] * b[4] + a[5] * b[5]
}

#[inline]
pub fn sub6(a: &Wrench, b: &Wrench) -> Wrench {
    [
        a[0] - b[0],
        a[1] - b[1],
        a[2] - b[2],
        a[3] - b[3],
        a[4] - b[4],
        a[5] - b[5],
    ]
}

#[inline]
pub fn norm6(a: &Wrench) -> f64 {
    dot6(a, a).sqrt()
}

/// The norm without spurious overflow or underflow of the squares: the plain formula while
/// its square is a normal f64, else rescaled by the largest entry. The magnitude limits are
/// decided on it (a set of norm 1e-170 has squares that flush to 0 and would pass for zero).
pub fn norm6_robust(a: &Wrench) -> f64 {
    let d = dot6(a, a);
    if d.is_finite() && (d >= f64::MIN_POSITIVE || a.iter().all(|v| *v == 0.0)) {
        return d.sqrt();
    }
    let m = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if m == 0.0 || !m.is_finite() {
        return if a.iter().any(|v| v.is_nan()) {
            f64::NAN
        } else {
            m
        };
    }
    m * a.iter().map(|v| (v / m) * (v / m)).sum::<f64>().sqrt()
}

/// Remove from `v` its components along the orthonormal vectors `basis` (two passes of
/// modified Gram-Schmidt: "twice is enough" for orthogonality to rounding level).
#[inline]
pub fn orthogonalize(v: &mut Wrench, basis: &[Wrench]) {
    for _ in 0..2 {
        for q in basis {
            let c = dot6(v, q);
            for k in 0..6 {
                v[k] -= c * q[k];
            }
        }
    }
}

/// Unit normal of the hyperplane through six points of R^6, or None when they are affinely
/// dependent to within `rel_tol` (each edge keeps less than `rel_tol` of its length after
/// removing the span of the previous ones). The sign is arbitrary.
pub fn hyperplane_normal(p: &[Wrench; 6], rel_tol: f64) -> Option<Wrench> {
    let mut basis: [Wrench; 5] = [[0.0; 6]; 5];
    for k in 1..6 {
        let mut e = sub6(&p[k], &p[0]);
        let len = norm6(&e);
        orthogonalize(&mut e, &basis[..k - 1]);
        let r = norm6(&e);
        if !(r > rel_tol * len) || r == 0.0 {
            return None;
        }
        for c in e.iter_mut() {
            *c /= r;
        }
        basis[k - 1] = e;
    }
    // The coordinate axis least covered by the span gives the best-conditioned complement.
    let mut best = (0, f64::INFINITY);
    for j in 0..6 {
        let cover: f64 = basis.iter().map(|q| q[j] * q[j]).sum();
        if cover < best.1 {
            best = (j, cover);
        }
    }
    let mut n = [0.0; 6];
    n[best.0] = 1.0;
    orthogonalize(&mut n, &basis);
    let len = norm6(&n);
    for c in n.iter_mut() {
        *c /= len;
    }
    Some(n)
}

/// Deterministic pseudo-random value in [-1, 1] from two integers (splitmix64): used to
/// joggle degenerate inputs the same way on every run and thread.
pub fn hash_unit(a: u64, b: u64) -> f64 {
    let mut z = a.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ b.wrapping_add(0xD1B5_4A32_D192_ED03);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_is_orthogonal_to_edges() {
        let mut p = [[0.0; 6]; 6];
        for k in 0..6 {
            for j in 0..6 {
                p[k][j] = hash_unit(k as u64, j as u64);
            }
        }
        let n = hyperplane_normal(&p, 1e-12).unwrap();
        assert!((norm6(&n) - 1.0).abs() < 1e-14);
        for k in 1..6 {
            assert!(dot6(&n, &sub6(&p[k], &p[0])).abs() < 1e-14);
        }
        p[5] = p[4];
        assert!(hyperplane_normal(&p, 1e-12).is_none());
    }

    #[test]
    fn hash_unit_in_range() {
        for i in 0..1000 {
            let v = hash_unit(i, 7);
            assert!((-1.0..=1.0).contains(&v));
        }
    }
}
