//! Distance from the origin to the grasp wrench space when the origin lies outside it
//! (not force closure): Wolfe's minimum-norm-point method driven by support queries
//! (the 6-D GJK). Finite for point sets; convergent (to the tolerance) for exact cones.

use super::linalg::{dot6, norm6};
use super::support::SupportSet;
use super::Wrench;

/// The nearest point of conv(set) to the origin.
#[derive(Clone, Copy, Debug)]
pub struct MinNorm {
    /// Euclidean distance from the origin to conv(set); 0 when the origin lies in it.
    pub distance: f64,
    /// The nearest point itself.
    pub point: Wrench,
    /// A lower bound of the distance from the last support query (max(0, -h(-x/|x|))).
    pub lower: f64,
    pub iterations: u32,
    pub converged: bool,
}

const MAX_CORRAL: usize = 7;

/// Minimum-norm point of conv(set). `tol_rel` bounds the Wolfe gap |x|^2 - min_w x.w
/// relative to scale^2; `max_iter` bounds the major cycles (never loops forever).
pub fn min_norm_point<S: SupportSet>(set: &S, tol_rel: f64, max_iter: usize) -> MinNorm {
    let s = set.scale().max(f64::MIN_POSITIVE);
    let seeds = set.seed_points();
    let start = seeds
        .iter()
        .copied()
        .fold(None::<Wrench>, |best, w| match best {
            Some(b) if dot6(&b, &b) <= dot6(&w, &w) => Some(b),
            _ => Some(w),
        });
    let Some(start) = start else {
        return MinNorm {
            distance: f64::INFINITY,
            point: [0.0; 6],
            lower: f64::INFINITY,
            iterations: 0,
            converged: true,
        };
    };
    let mut corral: Vec<Wrench> = vec![start];
    let mut lambda: Vec<f64> = vec![1.0];
    let mut x = start;
    let mut lower = 0.0f64;
    let mut best = x;
    let max_iter = max_iter.min(u32::MAX as usize); // a larger count must not wrap to 0
    for it in 1..=max_iter as u32 {
        let xx = dot6(&x, &x);
        // Wolfe's iterates decrease strictly in exact arithmetic; a rise is rounding noise
        // at the optimum, so stop there with the best point seen.
        if xx >= dot6(&best, &best) && it > 1 {
            return MinNorm {
                distance: norm6(&best),
                point: best,
                lower: lower.max(0.0),
                iterations: it,
                converged: true,
            };
        }
        best = x;
        if xx.sqrt() <= 1e-14 * s {
            return MinNorm {
                distance: 0.0,
                point: x,
                lower: 0.0,
                iterations: it,
                converged: true,
            };
        }
        let neg = [-x[0], -x[1], -x[2], -x[3], -x[4], -x[5]];
        let (p, h) = set.support(&neg);
        // Every point w of the set has x.w >= -h, so dist >= -h / |x| (a certified bound).
        lower = lower.max(-h / xx.sqrt());
        if xx + h <= tol_rel * s * s || corral.iter().any(|c| c == &p) {
            return MinNorm {
                distance: xx.sqrt(),
                point: x,
                lower: lower.max(0.0),
                iterations: it,
                converged: true,
            };
        }
        if corral.len() == MAX_CORRAL {
            // A full corral can only be affinely dependent through rounding: drop its weakest.
            let k = argmin(&lambda);
            corral.remove(k);
            lambda.remove(k);
        }
        corral.push(p);
        lambda.push(0.0);
        // Minor cycles: move toward the affine minimiser while staying in the simplex. Each
        // one drops a point, so many more cycles than points means NaN arithmetic: stop.
        let mut minor = 0;
        loop {
            minor += 1;
            if minor > 4 * MAX_CORRAL || corral.is_empty() {
                return MinNorm {
                    distance: norm6(&best),
                    point: best,
                    lower: lower.max(0.0),
                    iterations: it,
                    converged: false,
                };
            }
            let Some(alpha) = affine_min_norm(&corral) else {
                let k = argmin(&lambda[..lambda.len() - 1]);
                corral.remove(k);
                lambda.remove(k);
                continue;
            };
            if alpha.iter().all(|&a| a > 1e-14) {
                lambda.copy_from_slice(&alpha);
                break;
            }
            let mut theta = 1.0f64;
            for (l, a) in lambda.iter().zip(alpha.iter()) {
                if *a <= 1e-14 {
                    let t = l / (l - a);
                    if t < theta {
                        theta = t;
                    }
                }
            }
            for (l, a) in lambda.iter_mut().zip(alpha.iter()) {
                *l = (1.0 - theta) * *l + theta * a;
            }
            let mut k = 0;
            while k < corral.len() {
                if lambda[k] <= 1e-14 && corral.len() > 1 {
                    corral.remove(k);
                    lambda.remove(k);
                } else {
                    k += 1;
                }
            }
            let sum: f64 = lambda.iter().sum();
            lambda.iter_mut().for_each(|l| *l /= sum);
            if corral.len() == 1 {
                lambda[0] = 1.0;
                break;
            }
        }
        x = combine(&corral, &lambda);
    }
    MinNorm {
        distance: norm6(&x),
        point: x,
        lower: lower.max(0.0),
        iterations: max_iter as u32,
        converged: false,
    }
}

fn argmin(v: &[f64]) -> usize {
    let mut k = 0;
    for i in 1..v.len() {
        if v[i] < v[k] {
            k = i;
        }
    }
    k
}

fn combine(pts: &[Wrench], l: &[f64]) -> Wrench {
    let mut x = [0.0; 6];
    for (p, w) in pts.iter().zip(l) {
        for k in 0..6 {
            x[k] += w * p[k];
        }
    }
    x
}

/// Affine coefficients (summing to 1) of the minimum-norm point of aff(pts), or None when
/// the points are affinely dependent to rounding.
fn affine_min_norm(pts: &[Wrench]) -> Option<Vec<f64>> {
    let m = pts.len();
    if m == 1 {
        return Some(vec![1.0]);
    }
    let base = pts[0];
    let d: Vec<Wrench> = pts[1..]
        .iter()
        .map(|p| super::linalg::sub6(p, &base))
        .collect();
    let k = m - 1;
    // Normal equations (D D^T) beta = -D base, solved by Cholesky with a rank guard.
    let mut a = [[0.0f64; 6]; 6];
    let mut r = [0.0f64; 6];
    for i in 0..k {
        for j in 0..=i {
            a[i][j] = dot6(&d[i], &d[j]);
        }
        r[i] = -dot6(&d[i], &base);
    }
    let mut l = [[0.0f64; 6]; 6];
    for i in 0..k {
        for j in 0..=i {
            let mut sum = a[i][j];
            for t in 0..j {
                sum -= l[i][t] * l[j][t];
            }
            if i == j {
                if sum <= 1e-13 * a[i][i].max(f64::MIN_POSITIVE) {
                    return None;
                }
                l[i][i] = sum.sqrt();
            } else {
                l[i][j] = sum / l[j][j];
            }
        }
    }
    let mut y = [0.0f64; 6];
    for i in 0..k {
        let mut sum = r[i];
        for t in 0..i {
            sum -= l[i][t] * y[t];
        }
        y[i] = sum / l[i][i];
    }
    let mut beta = [0.0f64; 6];
    for i in (0..k).rev() {
        let mut sum = y[i];
        for t in i + 1..k {
            sum -= l[t][i] * beta[t];
        }
        beta[i] = sum / l[i][i];
    }
    let mut alpha = Vec::with_capacity(m);
    alpha.push(1.0 - beta[..k].iter().sum::<f64>());
    alpha.extend_from_slice(&beta[..k]);
    Some(alpha)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quality::support::PointSet;

    #[test]
    fn nearest_vertex_edge_and_face() {
        // A unit cube in dims 0..3 shifted by +2 along axis 0, flat in the others.
        let mut pts = Vec::new();
        for i in 0..8u32 {
            let mut w = [0.0; 6];
            w[0] = 2.0 + (i & 1) as f64;
            w[1] = ((i >> 1) & 1) as f64 - 0.5;
            w[2] = ((i >> 2) & 1) as f64 - 0.5;
            pts.push(w);
        }
        let r = min_norm_point(&PointSet::new(&pts), 1e-15, 100);
        assert!((r.distance - 2.0).abs() < 1e-14, "{r:?}");
        // Shift so the nearest feature is an edge: distance sqrt(2^2 + 0.5^2).
        let pts2: Vec<Wrench> = pts
            .iter()
            .map(|w| [w[0], w[1] + 1.0, w[2], w[3], w[4], w[5]])
            .collect();
        let r = min_norm_point(&PointSet::new(&pts2), 1e-15, 100);
        assert!((r.distance - (4.25f64).sqrt()).abs() < 1e-14, "{r:?}");
    }

    #[test]
    fn origin_inside_gives_zero() {
        let mut pts = Vec::new();
        for k in 0..6 {
            let mut a = [0.0; 6];
            a[k] = 1.0;
            pts.push(a);
            a[k] = -1.0;
            pts.push(a);
        }
        let r = min_norm_point(&PointSet::new(&pts), 1e-15, 100);
        assert!(r.distance < 1e-12, "{r:?}");
    }
}
