//! The epsilon quality and the force-closure test of a wrench set (paper Sec. I-A, III).
//!
//! Sign convention (one number for every case): for a force-closure set, epsilon is the
//! distance from the origin to the nearest facet of conv W; otherwise it is minus the
//! distance from the origin to conv W (0.0 when the origin lies on it). GraspIt! reports
//! -1 for every non-force-closure set: see [`graspit_epsilon`].

use rayon::prelude::*;

use super::expanding_polytope::{expand, Bracket, Outcome, Stop, Tolerances};
use super::linalg::{dot6, hash_unit};
use super::min_norm::min_norm_point;
use super::support::{DiscSet, PointSet, SupportSet};
use super::wrench::{validate_contacts, Contact, TorqueScale};
use super::{QualityError, Wrench};
use crate::defaults::{CONE_EDGES, MAX_WRENCH_NORM, MIN_WRENCH_NORM};

/// How a quality was decided.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum QualityStatus {
    /// The origin is strictly inside conv W; epsilon > 0 is the nearest-facet distance.
    ForceClosure,
    /// The origin is outside conv W; epsilon = -distance.
    OriginOutside,
    /// The origin lies on the boundary of conv W (to rounding); epsilon = 0.
    OriginOnBoundary,
    /// conv W has dimension < 6 (e.g. one contact, or frictionless contacts); epsilon is
    /// minus the distance to it (0 when it contains the origin).
    LowerDimensional,
    /// No wrenches: epsilon = -inf.
    Empty,
    /// Converged only to the bracket [lower, upper] (curved exact cones at the iteration
    /// cap, or where rounding stalls the polytope update short of the 1e-12 gap); epsilon
    /// reports the certified upper bound.
    Bracketed,
}

impl QualityStatus {
    pub fn as_str(&self) -> &'static str {
        match self {
            QualityStatus::ForceClosure => "force_closure",
            QualityStatus::OriginOutside => "origin_outside",
            QualityStatus::OriginOnBoundary => "origin_on_boundary",
            QualityStatus::LowerDimensional => "lower_dimensional",
            QualityStatus::Empty => "empty",
            QualityStatus::Bracketed => "bracketed",
        }
    }
}

/// Epsilon with its certificate.
#[derive(Clone, Copy, Debug)]
pub struct Quality {
    /// Signed epsilon (see the module doc).
    pub epsilon: f64,
    pub force_closure: bool,
    /// Certificate direction u (unit): max_i u.w_i = epsilon up to rounding. For force
    /// closure it is the outward normal of the nearest facet; otherwise it points from the
    /// nearest point of conv W toward the origin.
    pub normal: Wrench,
    /// Certified bounds: lower <= true epsilon <= upper.
    pub lower: f64,
    pub upper: f64,
    pub status: QualityStatus,
    /// Expanding-polytope iterations, points and live facets of the inner polytope at the end.
    pub iterations: u32,
    pub vertices: u32,
    pub facets: u32,
    /// Whether the points had to be joggled (by at most `joggle` per coordinate) to get past
    /// rounding-level degeneracy; the reported epsilon is then re-evaluated on the input.
    pub joggle: f64,
}

/// Options of the epsilon search.
#[derive(Clone, Copy, Debug)]
pub struct QualityOptions {
    pub tolerances: Tolerances,
}

impl Default for QualityOptions {
    fn default() -> Self {
        QualityOptions {
            tolerances: Tolerances::default(),
        }
    }
}

/// Joggle sizes tried after a rounding failure, relative to the set's scale.
const JOGGLES: [f64; 4] = [1e-11, 1e-10, 1e-9, 1e-8];

/// The wrench set as a support set, once its entries are finite and its magnitude usable.
fn checked(w: &[Wrench]) -> Result<PointSet<'_>, QualityError> {
    for (i, r) in w.iter().enumerate() {
        if r.iter().any(|v| !v.is_finite()) {
            return Err(QualityError::InvalidInput(format!(
                "wrench {i} has a NaN or Inf component"
            )));
        }
    }
    let set = PointSet::new(w);
    check_magnitude(set.scale())?;
    Ok(set)
}

/// Refuses a set whose largest wrench norm `scale` would overflow or underflow the search's
/// squared norms (an all-zero set, scale 0, is valid: lower dimensional).
fn check_magnitude(scale: f64) -> Result<(), QualityError> {
    if scale > MAX_WRENCH_NORM || (scale > 0.0 && scale < MIN_WRENCH_NORM) || scale.is_nan() {
        return Err(QualityError::InvalidInput(format!(
            "largest wrench norm {scale:e} is outside [{MIN_WRENCH_NORM:e}, {MAX_WRENCH_NORM:e}]: rescale the wrenches \
             (epsilon scales linearly), or check mu, radius and units"
        )));
    }
    Ok(())
}

/// Deterministic joggle: each coordinate moved by at most `size` (same on every run).
fn joggled(w: &[Wrench], size: f64, round: u64) -> Vec<Wrench> {
    w.iter()
        .enumerate()
        .map(|(i, r)| {
            std::array::from_fn(|k| r[k] + size * hash_unit(i as u64 * 6 + k as u64, round))
        })
        .collect()
}

/// Epsilon of a wrench set with its certificate (the exact expanding-polytope search).
pub fn grasp_quality(w: &[Wrench], opts: &QualityOptions) -> Result<Quality, QualityError> {
    Ok(quality_of(&checked(w)?, w, opts))
}

/// Epsilon with exact (circular) Coulomb cones: the same search on the discs' support,
/// seeded by GraspIt!'s 8-edge cones. Errors: invalid contacts or scale, mu not finite or
/// negative, `max_iterations` 0, or wrench magnitudes out of range.
pub fn exact_cone_quality(
    contacts: &[Contact],
    mu: f64,
    scale: &TorqueScale,
    opts: &QualityOptions,
) -> Result<Quality, QualityError> {
    let contacts = validate_contacts(contacts, scale)?;
    if !(mu.is_finite() && mu >= 0.0) {
        return Err(QualityError::InvalidInput(format!(
            "mu must be finite and >= 0, got {mu}"
        )));
    }
    if opts.tolerances.max_iterations < 1 {
        return Err(QualityError::InvalidInput(
            "max_iterations must be >= 1, got 0".into(),
        ));
    }
    let set = DiscSet::new(&contacts, mu, scale, CONE_EDGES);
    if set.seed_points().iter().flatten().any(|v| !v.is_finite()) {
        return Err(QualityError::InvalidInput(format!(
            "exact-cone wrenches are not finite with mu = {mu:e}: mu times the contact torques overflows"
        )));
    }
    check_magnitude(set.scale())?;
    Ok(quality_of(&set, &[], opts))
}

/// Epsilon of any support set (point sets, exact cones). `points` are the set's points when
/// it is finite (for the joggled retry), empty otherwise.
pub fn quality_of<S: SupportSet>(set: &S, points: &[Wrench], opts: &QualityOptions) -> Quality {
    let tol = &opts.tolerances;
    let scale = set.scale();
    let empty = Quality {
        epsilon: f64::NEG_INFINITY,
        force_closure: false,
        normal: [0.0; 6],
        lower: f64::NEG_INFINITY,
        upper: f64::NEG_INFINITY,
        status: QualityStatus::Empty,
        iterations: 0,
        vertices: 0,
        facets: 0,
        joggle: 0.0,
    };
    if set.seed_points().is_empty() {
        return empty;
    }
    let mut joggle = 0.0;
    let mut outcome = expand(set, Stop::Converge, tol);
    if matches!(outcome, Outcome::Failed(_)) && !points.is_empty() {
        for (round, rel) in JOGGLES.iter().enumerate() {
            joggle = rel * scale;
            let jp = joggled(points, joggle, round as u64);
            outcome = expand(&PointSet::new(&jp), Stop::Converge, tol);
            if !matches!(outcome, Outcome::Failed(_)) {
                break;
            }
        }
    }
    let gap = tol.gap_rel * scale;
    match outcome {
        Outcome::Converged(br) | Outcome::MaxIterations(br) | Outcome::Failed(br) => {
            let converged = matches!(outcome, Outcome::Converged(_));
            // Re-evaluate the certificate on the caller's set (matters after a joggle).
            let (normal, upper) = if joggle > 0.0 {
                polish(set, points, br.normal, gap)
            } else {
                (br.normal, br.upper)
            };
            let slack = joggle * 6f64.sqrt();
            let lower = br.lower - slack;
            if lower > gap && converged {
                return Quality {
                    epsilon: upper,
                    force_closure: true,
                    normal,
                    lower,
                    upper,
                    status: QualityStatus::ForceClosure,
                    iterations: br.iterations,
                    vertices: br.vertices,
                    facets: br.facets,
                    joggle,
                };
            }
            if converged || upper <= gap {
                return outside(set, tol, br, joggle, QualityStatus::OriginOutside);
            }
            // Curved set at the cap (or a joggle that never resolved): report the bracket.
            Quality {
                epsilon: upper,
                force_closure: br.lower > gap,
                normal,
                lower,
                upper,
                status: QualityStatus::Bracketed,
                iterations: br.iterations,
                vertices: br.vertices,
                facets: br.facets,
                joggle,
            }
        }
        Outcome::LowerDimensional { .. } => {
            let br = Bracket {
                lower: 0.0,
                upper: 0.0,
                normal: [0.0; 6],
                iterations: 0,
                vertices: 0,
                facets: 0,
            };
            outside(set, tol, br, 0.0, QualityStatus::LowerDimensional)
        }
        Outcome::Decided { .. } => unreachable!("Stop::Converge never decides early"),
    }
}

/// The origin is not strictly inside: epsilon = -distance from Wolfe's method.
fn outside<S: SupportSet>(
    set: &S,
    tol: &Tolerances,
    br: Bracket,
    joggle: f64,
    status: QualityStatus,
) -> Quality {
    let mn = min_norm_point(set, 1e-13, tol.max_iterations);
    let scale = set.scale();
    let on_boundary = mn.distance <= tol.gap_rel * scale;
    let d = if on_boundary { 0.0 } else { mn.distance };
    let normal = if d > 0.0 {
        std::array::from_fn(|k| -mn.point[k] / mn.distance)
    } else {
        br.normal
    };
    let status = if status == QualityStatus::LowerDimensional {
        status
    } else if on_boundary {
        QualityStatus::OriginOnBoundary
    } else {
        status
    };
    Quality {
        epsilon: if d > 0.0 { -d } else { 0.0 },
        force_closure: false,
        normal,
        lower: -mn.distance,
        upper: -mn.lower.min(mn.distance),
        status,
        iterations: br.iterations + mn.iterations,
        vertices: br.vertices,
        facets: br.facets,
        joggle,
    }
}

/// After a joggled search: fit the true facet through the input points active at the
/// joggled normal, and keep whichever normal gives the smaller (still certified) h_W.
fn polish<S: SupportSet>(set: &S, points: &[Wrench], n0: Wrench, gap: f64) -> (Wrench, f64) {
    let (_, h0) = set.support(&n0);
    let band = 1e-7 * set.scale().max(gap);
    let active: Vec<Wrench> = points
        .iter()
        .copied()
        .filter(|w| dot6(&n0, w) >= h0 - band)
        .collect();
    if active.len() < 6 {
        return (n0, h0);
    }
    let m = active.len();
    let mut mean = [0.0; 6];
    for w in &active {
        for k in 0..6 {
            mean[k] += w[k] / m as f64;
        }
    }
    let mat = nalgebra::DMatrix::from_fn(m, 6, |i, k| active[i][k] - mean[k]);
    let svd = nalgebra::linalg::SVD::new(mat, false, true);
    let Some(vt) = svd.v_t else { return (n0, h0) };
    let (mut kmin, mut smin) = (0, f64::INFINITY);
    for (k, s) in svd.singular_values.iter().enumerate() {
        if *s < smin {
            smin = *s;
            kmin = k;
        }
    }
    let mut n: Wrench = std::array::from_fn(|k| vt[(kmin, k)]);
    if dot6(&n, &n0) < 0.0 {
        n.iter_mut().for_each(|c| *c = -*c);
    }
    let (_, h) = set.support(&n);
    if h < h0 {
        (n, h)
    } else {
        (n0, h0)
    }
}

/// Signed epsilon of a wrench set (see the module doc for the sign convention).
pub fn epsilon(w: &[Wrench]) -> Result<f64, QualityError> {
    Ok(grasp_quality(w, &QualityOptions::default())?.epsilon)
}

/// GraspIt!'s convention: epsilon for force closure, -1.0 for everything else.
pub fn graspit_epsilon(q: &Quality) -> f64 {
    if q.force_closure {
        q.epsilon
    } else {
        -1.0
    }
}

/// Force closure with margin: is epsilon > delta? For delta > 0 (the paper's 0.001) it
/// stops as soon as either side is certified, which is what makes it cheaper than the full
/// epsilon; a delta <= 0 is answered from the full signed epsilon.
pub fn force_closure(w: &[Wrench], delta: f64) -> Result<bool, QualityError> {
    let set = checked(w)?;
    if !delta.is_finite() {
        return Err(QualityError::InvalidInput(format!(
            "delta must be finite, got {delta}"
        )));
    }
    Ok(force_closure_of(&set, w, delta, &QualityOptions::default()))
}

/// The force-closure test on any support set (see [`force_closure`]).
pub fn force_closure_of<S: SupportSet>(
    set: &S,
    points: &[Wrench],
    delta: f64,
    opts: &QualityOptions,
) -> bool {
    if set.seed_points().is_empty() {
        return false;
    }
    if delta <= 0.0 {
        // The early stops certify only positive margins; a non-positive delta asks about the
        // distance to the hull, so decide on the full signed epsilon.
        return quality_of(set, points, opts).epsilon > delta;
    }
    match expand(set, Stop::Threshold(delta), &opts.tolerances) {
        Outcome::Decided { above, .. } => above,
        Outcome::Converged(br) => br.lower > delta.max(opts.tolerances.gap_rel * set.scale()),
        Outcome::LowerDimensional { .. } => false,
        // Rare rounding trouble: decide on the full (joggled, re-certified) epsilon.
        Outcome::Failed(_) | Outcome::MaxIterations(_) => {
            let q = quality_of(set, points, opts);
            q.force_closure && q.epsilon > delta
        }
    }
}

/// Epsilon of many wrench sets in parallel (rayon); results in input order.
pub fn epsilon_batch(sets: &[Vec<Wrench>]) -> Vec<Result<Quality, QualityError>> {
    let opts = QualityOptions::default();
    sets.par_iter().map(|w| grasp_quality(w, &opts)).collect()
}

/// Force-closure tests of many wrench sets in parallel (rayon); results in input order.
pub fn force_closure_batch(sets: &[Vec<Wrench>], delta: f64) -> Vec<Result<bool, QualityError>> {
    sets.par_iter().map(|w| force_closure(w, delta)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quality::synthetic;

    fn axes(scale: f64) -> Vec<Wrench> {
        let mut pts = Vec::new();
        for k in 0..6 {
            for s in [-1.0, 1.0] {
                let mut w = [0.0; 6];
                w[k] = s * scale;
                pts.push(w);
            }
        }
        pts
    }

    #[test]
    fn cross_polytope_and_cube_have_known_epsilon() {
        // conv{+-e_k}: every facet sum |x_k| = 1 is 1/sqrt(6) away.
        let q = grasp_quality(&axes(1.0), &QualityOptions::default()).unwrap();
        assert_eq!(q.status, QualityStatus::ForceClosure);
        assert!((q.epsilon - 1.0 / 6f64.sqrt()).abs() < 1e-14, "{q:?}");
        // the cube [-1, 1]^6 (64 vertices, heavily degenerate facets): epsilon = 1.
        let cube: Vec<Wrench> = (0..64u32)
            .map(|i| std::array::from_fn(|k| if i >> k & 1 == 1 { 1.0 } else { -1.0 }))
            .collect();
        let q = grasp_quality(&cube, &QualityOptions::default()).unwrap();
        assert!((q.epsilon - 1.0).abs() < 1e-12, "{q:?}");
        assert!(force_closure(&cube, 0.999).unwrap() && !force_closure(&cube, 1.001).unwrap());
    }

    #[test]
    fn shifted_set_gives_minus_its_distance() {
        let pts: Vec<Wrench> = axes(1.0)
            .iter()
            .map(|w| {
                let mut v = *w;
                v[0] += 3.0;
                v
            })
            .collect();
        let q = grasp_quality(&pts, &QualityOptions::default()).unwrap();
        assert_eq!(q.status, QualityStatus::OriginOutside);
        assert!((q.epsilon + 2.0).abs() < 1e-12, "{q:?}");
        assert!(!force_closure(&pts, 0.001).unwrap());
        // on the boundary: shift by exactly one
        let pts: Vec<Wrench> = axes(1.0)
            .iter()
            .map(|w| {
                let mut v = *w;
                v[0] += 1.0;
                v
            })
            .collect();
        let q = grasp_quality(&pts, &QualityOptions::default()).unwrap();
        assert_eq!(q.epsilon, 0.0);
        assert_eq!(q.status, QualityStatus::OriginOnBoundary);
    }

    #[test]
    fn certificate_and_bracket_hold_on_synthetic_grasps() {
        for w in synthetic::wrench_sets(300, 5, 1.0, 8, 3) {
            let q = grasp_quality(&w, &QualityOptions::default()).unwrap();
            let h = w
                .iter()
                .map(|x| dot6(x, &q.normal))
                .fold(f64::NEG_INFINITY, f64::max);
            assert!((h - q.epsilon).abs() < 1e-12, "{q:?}");
            assert!(q.lower <= q.epsilon + 1e-15 && q.epsilon <= q.upper + 1e-15);
            assert_eq!(force_closure(&w, 0.001).unwrap(), q.epsilon > 0.001);
        }
    }

    #[test]
    fn nan_is_an_error_and_empty_is_minus_infinity() {
        let mut w = axes(1.0);
        w[3][2] = f64::NAN;
        assert!(grasp_quality(&w, &QualityOptions::default()).is_err());
        assert!(force_closure(&w, 0.001).is_err());
        let q = grasp_quality(&[], &QualityOptions::default()).unwrap();
        assert_eq!(q.status, QualityStatus::Empty);
        assert_eq!(q.epsilon, f64::NEG_INFINITY);
    }

    #[test]
    fn batch_is_bit_identical_for_any_thread_count() {
        let sets = synthetic::wrench_sets(200, 6, 2.0, 8, 9);
        let run = |threads| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                epsilon_batch(&sets)
                    .into_iter()
                    .map(|q| q.unwrap().epsilon.to_bits())
                    .collect::<Vec<_>>()
            })
        };
        assert_eq!(run(1), run(2));
    }

    #[test]
    fn exact_cones_bound_the_linearised_epsilon() {
        use crate::quality::{contact_wrenches, DiscSet};
        for seed in 0..20 {
            let (c, scale) = synthetic::ellipsoid_contacts(5, [0.05, 0.04, 0.03], seed);
            let lin = grasp_quality(
                &contact_wrenches(&c, 1.0, 8, &scale).unwrap(),
                &QualityOptions::default(),
            )
            .unwrap();
            let exact = quality_of(
                &DiscSet::new(&c, 1.0, &scale, 8),
                &[],
                &QualityOptions::default(),
            );
            if lin.force_closure {
                assert!(
                    exact.force_closure && exact.epsilon >= lin.epsilon - 1e-12,
                    "{lin:?} {exact:?}"
                );
            }
        }
    }
}
