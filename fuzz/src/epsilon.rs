//! The epsilon engine on wrench sets of any size, scale and degeneracy:
//! `quality::grasp_quality`, `quality::force_closure` and, where the set is full-dimensional
//! and well away from degeneracy, qhull's full hull as an independent reference.
//!
//! Properties: an error exactly when an entry is NaN/inf or the largest norm is outside
//! `[MIN_WRENCH_NORM, MAX_WRENCH_NORM]`; otherwise epsilon finite (-inf only for the empty
//! set), `lower <= epsilon <= upper`, status consistent with the sign, the certificate
//! `max_i n.w_i = epsilon` for force closure, `fc(w, delta)` = `epsilon > delta` away from
//! the threshold, epsilon scaling linearly (x2 is exact in floating point), and agreement
//! with qhull to 1e-8 of the scale.

use super::gen::{robust_max_norm, Gen};
use pfc_rs::defaults::{FC_DELTA, MAX_WRENCH_NORM, MIN_WRENCH_NORM};
use pfc_rs::quality::{self, Contact, QualityOptions, QualityStatus, TorqueScale, Wrench};

/// A wrench set from the bytes, by one of several recipes.
pub fn wrench_set(g: &mut Gen) -> Vec<Wrench> {
    let kind = g.byte() % 7;
    let n = g.usize(0, 48);
    let mut w: Vec<Wrench> = match kind {
        // Raw values, specials included.
        0 => (0..n)
            .map(|_| std::array::from_fn(|_| g.real(1.0, true)))
            .collect(),
        // Small lattice: duplicates, coplanar facets, symmetric sets.
        1 => (0..n)
            .map(|_| std::array::from_fn(|_| g.int(-2, 2) as f64))
            .collect(),
        // Contact wrenches of random contacts (the sets the pipeline produces).
        2 => {
            let k = g.usize(1, 8);
            let contacts: Vec<Contact> = (0..k)
                .map(|_| {
                    let p = g.unit3();
                    let r = g.uniform(0.2, 1.0);
                    let inward = g.bool();
                    let n = if inward { p.map(|v| -v) } else { g.unit3() };
                    Contact {
                        point: p.map(|v| v * r),
                        normal: n,
                    }
                })
                .collect();
            let mu = [0.0, 0.1, 0.5, 1.0, 2.0][g.usize(0, 4)];
            let edges = [1, 2, 3, 4, 8, 16][g.usize(0, 5)];
            let scale = TorqueScale {
                center: [0.0; 3],
                radius_m: 1.0,
            };
            quality::contact_wrenches(&contacts, mu, edges, &scale).unwrap_or_default()
        }
        // Low rank: combinations of d < 6 basis vectors (lower dimensional), maybe with noise.
        3 => {
            let d = g.usize(1, 6);
            let basis: Vec<Wrench> = (0..d)
                .map(|_| std::array::from_fn(|_| g.int(-2, 2) as f64))
                .collect();
            let noise = [0.0, 1e-14, 1e-9][g.usize(0, 2)];
            (0..n)
                .map(|_| {
                    let c: Vec<f64> = (0..d).map(|_| g.real(1.0, false)).collect();
                    std::array::from_fn(|k| {
                        basis.iter().zip(&c).map(|(b, c)| b[k] * c).sum::<f64>()
                            + noise * g.uniform(-1.0, 1.0)
                    })
                })
                .collect()
        }
        // Centrally symmetric: the origin inside (or on the boundary of a flat set).
        4 => {
            let half: Vec<Wrench> = (0..n / 2)
                .map(|_| std::array::from_fn(|_| g.real(1.0, false)))
                .collect();
            half.iter().flat_map(|w| [*w, w.map(|v| -v)]).collect()
        }
        // A set shifted by an offset: the origin near, on or beyond the boundary.
        5 => {
            let off: Wrench = std::array::from_fn(|_| g.int(-4, 4) as f64 * 0.25);
            (0..n)
                .map(|_| std::array::from_fn(|k| g.int(-1, 1) as f64 + off[k]))
                .collect()
        }
        // Wildly different magnitudes in one set.
        _ => (0..n)
            .map(|_| {
                let s = g.pow2(-200, 200);
                std::array::from_fn(|_| g.real(1.0, false) * s)
            })
            .collect(),
    };
    // Duplicate some points, then rescale the whole set exactly (powers of two).
    if g.byte() % 4 == 0 && !w.is_empty() {
        for _ in 0..g.usize(1, 8) {
            let i = g.usize(0, w.len() - 1);
            w.push(w[i]);
        }
    }
    if g.byte() % 4 == 0 {
        let s = g.pow2(-400, 400);
        w.iter_mut()
            .for_each(|r| r.iter_mut().for_each(|v| *v *= s));
    }
    w
}

fn dot(a: &Wrench, b: &Wrench) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// qhull's epsilon (min facet distance; negative when the origin is outside), when it builds.
fn qhull_epsilon(w: &[Wrench]) -> Option<f64> {
    let qh = qhull::Qh::builder()
        .compute(true)
        .triangulate(true)
        .build_from_iter(w.iter().copied())
        .ok()?;
    let e = qh
        .facets()
        .map(|f| -f.offset())
        .fold(f64::INFINITY, f64::min);
    // qhull-enhanced's Drop frees only qhull's long memory (about 1 MB a hull leaks, which
    // exhausts a fuzzing run): free all of it here; the Drop after it is then a no-op.
    unsafe {
        let p = qhull::Qh::raw_ptr(&qh);
        qhull::sys::qh_freeqhull(p, qhull::sys::qh_ALL as _);
        let (mut curlong, mut totlong) = (0, 0);
        qhull::sys::qh_memfreeshort(p, &mut curlong, &mut totlong);
    }
    e.is_finite().then_some(e)
}

/// Checks every documented property of `grasp_quality` on `w`; returns the quality.
pub fn check_set(w: &[Wrench], delta: f64) -> Option<quality::Quality> {
    let opts = QualityOptions::default();
    let r = quality::grasp_quality(w, &opts);
    let nonfinite = w.iter().flatten().any(|v| !v.is_finite());
    let scale = if nonfinite {
        f64::NAN
    } else {
        robust_max_norm(w)
    };
    let out_of_range =
        !nonfinite && (scale > MAX_WRENCH_NORM || (scale > 0.0 && scale < MIN_WRENCH_NORM));
    // Norms within a factor 1 + 1e-12 of a limit may round either way.
    let near_limit = [MAX_WRENCH_NORM, MIN_WRENCH_NORM]
        .iter()
        .any(|l| (scale / l - 1.0).abs() < 1e-12);
    let q = match r {
        Err(e) => {
            assert!(
                nonfinite || out_of_range || near_limit,
                "valid set refused ({e}), scale {scale:e}: {w:?}"
            );
            assert!(
                quality::force_closure(w, delta).is_err(),
                "grasp_quality refused but force_closure did not"
            );
            return None;
        }
        Ok(q) => q,
    };
    assert!(
        !nonfinite && (!out_of_range || near_limit),
        "invalid set accepted, scale {scale:e}: {q:?} {w:?}"
    );
    if w.is_empty() {
        assert_eq!(q.status, QualityStatus::Empty);
        assert_eq!(q.epsilon, f64::NEG_INFINITY);
        return Some(q);
    }
    assert!(
        q.status != QualityStatus::Empty,
        "non-empty set reported empty: {w:?}"
    );
    assert!(
        q.epsilon.is_finite() && q.lower.is_finite() && q.upper.is_finite(),
        "non-finite quality {q:?} for {w:?}"
    );
    assert!(
        q.normal.iter().all(|v| v.is_finite()),
        "non-finite normal {q:?}"
    );
    let tol = 1e-9 * scale;
    assert!(
        q.lower <= q.epsilon + tol && q.epsilon <= q.upper + tol,
        "bracket violated {q:?}"
    );
    match q.status {
        QualityStatus::ForceClosure => {
            assert!(q.force_closure && q.epsilon > 0.0, "{q:?}");
            let nn = dot(&q.normal, &q.normal).sqrt();
            assert!(
                (nn - 1.0).abs() < 1e-9,
                "certificate normal not unit: {q:?}"
            );
            let h = w
                .iter()
                .map(|x| dot(x, &q.normal))
                .fold(f64::NEG_INFINITY, f64::max);
            assert!(
                (h - q.epsilon).abs() <= tol,
                "certificate h(n) = {h} vs epsilon {}: {w:?}",
                q.epsilon
            );
        }
        QualityStatus::OriginOutside => assert!(!q.force_closure && q.epsilon < 0.0, "{q:?}"),
        QualityStatus::OriginOnBoundary => assert!(!q.force_closure && q.epsilon == 0.0, "{q:?}"),
        QualityStatus::LowerDimensional => assert!(!q.force_closure && q.epsilon <= 0.0, "{q:?}"),
        QualityStatus::Bracketed => assert_eq!(q.epsilon, q.upper),
        QualityStatus::Empty => unreachable!(),
    }
    // The force-closure test agrees with the sign of epsilon - delta away from the threshold.
    let fc = quality::force_closure(w, delta).expect("grasp_quality accepted the set");
    let width = (q.upper - q.lower).max(0.0);
    if (q.epsilon - delta).abs() > tol + width {
        assert_eq!(
            fc,
            q.epsilon > delta,
            "force_closure(delta = {delta}) = {fc} but epsilon = {}: {w:?}",
            q.epsilon
        );
    }
    Some(q)
}

pub fn run(data: &[u8]) {
    let mut g = Gen::new(data);
    let w = wrench_set(&mut g);
    let delta = match g.byte() % 4 {
        0 | 1 => FC_DELTA,
        2 => 0.0,
        _ => g.real(0.5, false),
    };
    let Some(q) = check_set(&w, delta) else {
        return;
    };
    let scale = robust_max_norm(&w);
    // Epsilon is positively homogeneous: doubling every wrench doubles it.
    if scale > 0.0 && scale * 2.0 <= MAX_WRENCH_NORM * (1.0 - 1e-12) {
        let w2: Vec<Wrench> = w.iter().map(|r| r.map(|v| 2.0 * v)).collect();
        if let Some(q2) = check_set(&w2, 2.0 * delta) {
            let tol = 1e-9 * scale + 2.0 * (q.upper - q.lower).max(0.0);
            assert!(
                (q2.epsilon - 2.0 * q.epsilon).abs() <= 2.0 * tol,
                "epsilon(2w) = {} but 2 epsilon(w) = {}",
                q2.epsilon,
                2.0 * q.epsilon
            );
        }
    }
    // qhull as a reference where it is reliable: full-dimensional, origin well inside or out.
    // (On one input in 32: qhull's error paths leak memory the harness cannot free.)
    let use_qhull = g.byte() % 32 == 0;
    if use_qhull && (7..=40).contains(&w.len()) && scale > 1e-50 && scale < 1e50 {
        if let Some(e) = qhull_epsilon(&w) {
            if e > 1e-6 * scale && q.status == QualityStatus::ForceClosure {
                assert!(
                    (q.epsilon - e).abs() <= 1e-8 * scale,
                    "epsilon {} vs qhull {e}: {w:?}",
                    q.epsilon
                );
            }
            if e < -1e-6 * scale {
                assert!(
                    !q.force_closure,
                    "qhull says the origin is outside (epsilon {e}), the engine {q:?}: {w:?}"
                );
            }
            if e > 1e-6 * scale {
                assert!(
                    q.force_closure,
                    "qhull says force closure (epsilon {e}), the engine {q:?}: {w:?}"
                );
            }
        }
    }
}
