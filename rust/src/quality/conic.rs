//! Conic-programming references for grasp quality, solved with Clarabel (interior point):
//! the distance from the origin to a wrench hull, the same for exact (circular) Coulomb
//! cones, an exact-cone force-closure test, and ray shooting. These are slow next to the
//! hull-free epsilon (~0.1-1 ms per solve) and are meant as independent references and
//! for questions asked once per grasp, not for the pose-grid hot path.
//!
//! Clarabel's standard form: minimise 1/2 x'Px + q'x s.t. Ax + s = b, s in K. Every
//! problem here is an LP or SOCP (P = 0).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use super::linalg::{dot6, norm6, orthogonalize, sub6};
use super::wrench::{contact_map, validate_contacts, Contact, TorqueScale, Wrench};
use super::QualityError;

/// How a conic solve ended. `Solved` met the tight tolerances (duality gap 1e-10, residual
/// 1e-8); `AlmostSolved` only the reduced ones (1e-8, 1e-7; values still usable, and the
/// [`ConicDistance`] bracket says how good);
/// `Failed` carries Clarabel's status name (numerical error, iteration limit, ...), and the
/// numbers that come with it are NaN.
#[derive(Clone, Debug, PartialEq)]
pub enum ConicStatus {
    Solved,
    AlmostSolved,
    Failed(String),
}

/// The Euclidean distance (dimensionless, in the 6-D wrench space of [`Wrench`]) from the
/// origin to a convex wrench set, with the nearest point of the set and a certified bracket:
/// the true distance lies in [`lower_bound`, `distance`]. `distance` is the norm of `point`,
/// an exact convex combination of the set's points (so an upper bound); `lower_bound` is
/// min over the set of u.x for a unit u from the solver's dual or from `point` (each such
/// value bounds the distance from below), clamped at 0. Widest brackets measured on 150
/// random grasps: 1e-13 for wrench hulls (polished), 1.5e-8 for exact cones (not polished;
/// `point` is then only known to within sqrt(distance^2 - lower_bound^2), ~1e-4, since the
/// distance is flat to first order along the boundary). When the origin is in the set,
/// `distance` is ~1e-10 and `lower_bound` 0. NaN everywhere if `status` is `Failed`.
///
/// [`lower_bound`]: ConicDistance::lower_bound
/// [`distance`]: ConicDistance::distance
#[derive(Clone, Debug, PartialEq)]
pub struct ConicDistance {
    pub distance: f64,
    pub lower_bound: f64,
    pub point: Wrench,
    pub status: ConicStatus,
    pub iterations: u32,
}

impl ConicDistance {
    fn failed(status: ConicStatus, iterations: u32) -> Self {
        ConicDistance {
            distance: f64::NAN,
            lower_bound: f64::NAN,
            point: NAN_WRENCH,
            status,
            iterations,
        }
    }
}

/// The exact-cone force-closure verdict. `margin` > 0 when force closure: the radius r of
/// the largest axis cross-polytope conv{+-r e_k} in the exact-cone GWS, i.e. min over the 12
/// directions +-e_k of the ray length to the GWS boundary; it brackets the exact-cone
/// epsilon as r / sqrt(6) <= epsilon <= r. `margin` <= 0 otherwise: minus the distance from
/// the origin to the GWS ([`exact_cone_distance`]), 0 when the origin is on its boundary.
/// Both branches tend to 0 at the force-closure boundary, so `margin` is continuous there.
/// On `Failed`, `force_closure` is false and `margin` NaN.
#[derive(Clone, Debug, PartialEq)]
pub struct ConicFc {
    pub force_closure: bool,
    pub margin: f64,
    pub status: ConicStatus,
}

/// The result of ray shooting from the origin along a direction d: `t` is the largest t with
/// t d in the set (may be negative if the origin is outside), `None` if no multiple of d is
/// in the set (Clarabel certified primal infeasibility) or the solve failed (see `status`).
#[derive(Clone, Debug, PartialEq)]
pub struct ConicRay {
    pub t: Option<f64>,
    pub status: ConicStatus,
    pub iterations: u32,
}

/// Rays shorter than this count as zero: the origin is then taken to be on the boundary,
/// not interior (ray lengths are accurate to ~1e-9..1e-8 at the tolerances below).
pub const INTERIOR_TOL: f64 = 1e-8;

/// Tight tolerances: these solves are references for other computations. The duality gap
/// is driven to 1e-10 because it bounds the error of a distance or ray length directly. The
/// feasibility tolerance stays at Clarabel's 1e-8: on degenerate problems (a nearest face
/// with more vertices than its dimension needs) the primal residual floors near 1e-9..1e-8,
/// and tighter values (or less static regularisation) only turned correct answers into
/// failures in a 150-set sweep (`random_sets_are_consistent_sweep`); reported values are rebuilt from exactly feasible weights,
/// so the residual does not leak into them. The reduced ("almost") tolerances are tightened
/// from 5e-5 so that `AlmostSolved` still means ~1e-7.
fn settings() -> DefaultSettings<f64> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(100)
        .tol_gap_abs(1e-10)
        .tol_gap_rel(1e-10)
        .tol_feas(1e-8)
        .reduced_tol_gap_abs(1e-8)
        .reduced_tol_gap_rel(1e-8)
        .reduced_tol_feas(1e-7)
        .build()
        .expect("static Clarabel settings are valid")
}

/// One conic problem with P = 0, assembled row by row in the order of `cones`.
struct Socp {
    n: usize,
    q: Vec<f64>,
    rows: Vec<usize>,
    cols: Vec<usize>,
    vals: Vec<f64>,
    b: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
}

struct Outcome {
    x: Vec<f64>,
    z: Vec<f64>,
    status: SolverStatus,
    iterations: u32,
}

impl Socp {
    fn new(n: usize) -> Self {
        Socp {
            n,
            q: vec![0.0; n],
            rows: vec![],
            cols: vec![],
            vals: vec![],
            b: vec![],
            cones: vec![],
        }
    }
    /// Appends one row `sum_j a_j x_j + s = b`; the caller pushes the cone covering it.
    fn row(&mut self, entries: &[(usize, f64)], b: f64) {
        let r = self.b.len();
        for &(c, v) in entries {
            if v != 0.0 {
                self.rows.push(r);
                self.cols.push(c);
                self.vals.push(v);
            }
        }
        self.b.push(b);
    }
    fn solve(self) -> Result<Outcome, QualityError> {
        let m = self.b.len();
        let a = CscMatrix::new_from_triplets(m, self.n, self.rows, self.cols, self.vals);
        let p = CscMatrix::zeros((self.n, self.n));
        let mut solver = DefaultSolver::new(&p, &self.q, &a, &self.b, &self.cones, settings())
            .map_err(|e| {
                QualityError::InvalidInput(format!("conic problem rejected by Clarabel: {e:?}"))
            })?;
        solver.solve();
        Ok(Outcome {
            x: solver.solution.x.clone(),
            z: solver.solution.z.clone(),
            status: solver.solution.status,
            iterations: solver.solution.iterations,
        })
    }
}

fn conic_status(s: SolverStatus) -> ConicStatus {
    match s {
        SolverStatus::Solved => ConicStatus::Solved,
        SolverStatus::AlmostSolved => ConicStatus::AlmostSolved,
        other => ConicStatus::Failed(format!("{other:?}")),
    }
}

fn check_wrenches(w: &[Wrench], what: &str) -> Result<(), QualityError> {
    if w.is_empty() {
        return Err(QualityError::InvalidInput(format!("{what}: no wrenches")));
    }
    if let Some(i) = w.iter().position(|x| x.iter().any(|v| !v.is_finite())) {
        return Err(QualityError::InvalidInput(format!(
            "{what}: wrench {i} has a non-finite component"
        )));
    }
    Ok(())
}

fn check_mu(mu: f64) -> Result<(), QualityError> {
    if !(mu.is_finite() && mu >= 0.0) {
        return Err(QualityError::InvalidInput(format!(
            "mu must be finite and >= 0, got {mu}"
        )));
    }
    Ok(())
}

const NAN_WRENCH: Wrench = [f64::NAN; 6];

/// Euclidean distance from the origin to conv(W), W the rows of `w` (e.g. the primitive
/// wrenches of [`super::contact_wrenches`], dimensionless, object frame), and the nearest
/// point, with a certified bracket (see [`ConicDistance`]). Solved as the SOCP min t s.t.
/// ||W^T lam|| <= t, lam >= 0, sum lam = 1, then polished onto the nearest face. The SOCP is
/// used rather than the QP min ||W^T lam||^2 because a gap tolerance g bounds the error of t
/// by ~g but of t^2 by g, i.e. of the distance by ~sqrt(g), exactly near 0 (the force-
/// closure boundary). Measured at the same settings on 64-point boxes: QP error 8.5e-6
/// (origin on a facet) and 4.5e-6 (distance 1e-5), SOCP 5e-11 and 3e-20 (polished).
/// Errors: empty `w` or a non-finite component gives `InvalidInput`; a solver failure
/// gives `ConicStatus::Failed` (and NaN values).
pub fn min_norm_distance(w: &[Wrench]) -> Result<ConicDistance, QualityError> {
    check_wrenches(w, "min_norm_distance")?;
    let n = w.len();
    let it = n; // index of t
    let mut p = Socp::new(n + 1);
    p.q[it] = 1.0;
    let ones: Vec<(usize, f64)> = (0..n).map(|i| (i, 1.0)).collect();
    p.row(&ones, 1.0);
    p.cones.push(SupportedConeT::ZeroConeT(1));
    for i in 0..n {
        p.row(&[(i, -1.0)], 0.0);
    }
    p.cones.push(SupportedConeT::NonnegativeConeT(n));
    p.row(&[(it, -1.0)], 0.0);
    for k in 0..6 {
        let e: Vec<(usize, f64)> = (0..n).map(|i| (i, -w[i][k])).collect();
        p.row(&e, 0.0);
    }
    p.cones.push(SupportedConeT::SecondOrderConeT(7));
    let out = p.solve()?;
    let status = conic_status(out.status);
    if let ConicStatus::Failed(_) = status {
        return Ok(ConicDistance::failed(status, out.iterations));
    }
    // Rebuild a point that is exactly in conv(W) from the weights: a certified upper bound.
    let mut lam: Vec<f64> = out.x[..n].iter().map(|v| v.max(0.0)).collect();
    let s: f64 = lam.iter().sum();
    lam.iter_mut().for_each(|v| *v /= s);
    let mut point = combine(w, &lam);
    if let Some(p) = polish_nearest_point(w, &lam, norm6(&point)) {
        point = p;
    }
    let lower = |u: &Wrench| w.iter().map(|wi| dot6(u, wi)).fold(f64::INFINITY, f64::min);
    let lower_bound = certified_lower(&out.z, &point, lower);
    Ok(ConicDistance {
        distance: norm6(&point),
        lower_bound,
        point,
        status,
        iterations: out.iterations,
    })
}

/// The best of two lower bounds on the distance: `lower(u)` = min over the set of u.x, for u
/// the dual direction of the final 7-row second-order cone (t, y) (its multiplier is
/// (1, -u) at optimality) and for u = point/|point|. For unit u every x in the set has
/// |x| >= u.x >= lower(u); a non-unit dual u is normalised first (lower is homogeneous).
fn certified_lower(z: &[f64], point: &Wrench, lower: impl Fn(&Wrench) -> f64) -> f64 {
    let mut best = 0.0f64;
    let zy = &z[z.len() - 6..];
    let ud: Wrench = std::array::from_fn(|k| -zy[k]);
    for u in [ud, *point] {
        let l = norm6(&u);
        if l > 0.0 && l.is_finite() {
            best = best.max(lower(&u.map(|v| v / l)));
        }
    }
    best
}

fn combine(w: &[Wrench], lam: &[f64]) -> Wrench {
    let mut p = [0.0; 6];
    for (wi, li) in w.iter().zip(lam) {
        for k in 0..6 {
            p[k] += wi[k] * li;
        }
    }
    p
}

/// Candidate thresholds for the IPM's support set, tried in order. On the central path the
/// weights of the minimal face holding the nearest point stay O(1/size) while the others
/// fall like the duality measure (~1e-11 here), but a vertex that lies on the supporting
/// hyperplane without being needed can linger at 1e-8..1e-7.
const SUPPORT_WEIGHTS: [f64; 3] = [1e-6, 1e-4, 1e-8];

/// Sharpens the interior-point answer. The distance is flat to first order along the face
/// holding the nearest point, so a duality gap g fixes the distance to ~g but the point only
/// to ~sqrt(g * distance) (measured up to ~1e-5). The nearest point is the projection of the
/// origin onto the affine hull of that face, whose vertices the IPM weights identify: this
/// projects, corrects the weights by the least-norm change that reproduces the projection,
/// and keeps the result only if it is certified: weights >= 0 (so the point is in conv(W)),
/// no farther than `upper`, and every w_i on the far side of the hyperplane through the
/// point normal to it (so no point of conv(W) is nearer, to ~1e-12). Else None.
fn polish_nearest_point(w: &[Wrench], lam: &[f64], upper: f64) -> Option<Wrench> {
    if upper < 1e-9 {
        return None; // origin in (or at) the hull: nothing to sharpen
    }
    let scale = w.iter().map(norm6).fold(1.0, f64::max);
    SUPPORT_WEIGHTS.iter().find_map(|&thr| {
        let support: Vec<usize> = (0..w.len()).filter(|&i| lam[i] > thr).collect();
        let p = project_on_face(w, lam, &support)?;
        let d = norm6(&p);
        let u = p.map(|v| v / d);
        let lower = w
            .iter()
            .map(|wi| dot6(&u, wi))
            .fold(f64::INFINITY, f64::min);
        (d <= upper + 1e-12 * scale && d - lower <= 1e-12 * scale).then_some(p)
    })
}

/// The projection of the origin onto aff{w_i : i in support}, as a convex combination of
/// those w_i obtained by the least-norm correction of `lam`; None if a weight goes negative.
fn project_on_face(w: &[Wrench], lam: &[f64], support: &[usize]) -> Option<Wrench> {
    let base = w[*support.first()?];
    let mut basis: Vec<Wrench> = Vec::with_capacity(6);
    for &i in &support[1..] {
        let mut e = sub6(&w[i], &base);
        let len = norm6(&e);
        orthogonalize(&mut e, &basis);
        let rest = norm6(&e);
        if rest > 1e-9 * len.max(1.0) && basis.len() < 6 {
            basis.push(e.map(|v| v / rest));
        }
    }
    // In face coordinates c_i = Q^T (w_i - base) the projection is c* = -Q^T base. Rows of
    // B = [c_i^T; 1] are independent (the c_i span the face), so the least-norm correction
    // is delta = B^T (B B^T)^-1 r with r = [c*; 1] - B lam_S: a tiny SPD solve.
    let r = basis.len() + 1;
    let row = |j: usize, i: usize| {
        if j < basis.len() {
            dot6(&basis[j], &sub6(&w[i], &base))
        } else {
            1.0
        }
    };
    let mut rhs = [0.0; 7];
    for j in 0..r {
        let target = if j < basis.len() {
            -dot6(&basis[j], &base)
        } else {
            1.0
        };
        rhs[j] = target - support.iter().map(|&i| row(j, i) * lam[i]).sum::<f64>();
    }
    let mut m = [[0.0; 7]; 7];
    for j in 0..r {
        for k in 0..r {
            m[j][k] = support.iter().map(|&i| row(j, i) * row(k, i)).sum();
        }
    }
    let y = solve_spd(&mut m, &mut rhs, r)?;
    let mut p = [0.0; 6];
    let mut total = 0.0;
    let mut new = Vec::with_capacity(support.len());
    for &i in support {
        let v = lam[i] + (0..r).map(|j| row(j, i) * y[j]).sum::<f64>();
        if v < 0.0 {
            return None;
        }
        total += v;
        new.push(v);
    }
    for (&i, v) in support.iter().zip(&new) {
        for k in 0..6 {
            p[k] += w[i][k] * v / total;
        }
    }
    Some(p)
}

/// Cholesky solve of the leading n x n block of an SPD system; None if not numerically SPD.
fn solve_spd(m: &mut [[f64; 7]; 7], b: &mut [f64; 7], n: usize) -> Option<[f64; 7]> {
    for j in 0..n {
        let mut d = m[j][j];
        for k in 0..j {
            d -= m[j][k] * m[j][k];
        }
        if d.is_nan() || d <= 1e-14 * m[j][j].abs().max(1e-300) {
            return None;
        }
        let d = d.sqrt();
        m[j][j] = d;
        for i in j + 1..n {
            let mut v = m[i][j];
            for k in 0..j {
                v -= m[i][k] * m[j][k];
            }
            m[i][j] = v / d;
        }
    }
    for i in 0..n {
        let mut v = b[i];
        for k in 0..i {
            v -= m[i][k] * b[k];
        }
        b[i] = v / m[i][i];
    }
    for i in (0..n).rev() {
        let mut v = b[i];
        for k in i + 1..n {
            v -= m[k][i] * b[k];
        }
        b[i] = v / m[i][i];
    }
    Some(*b)
}

/// The largest t with t d in conv(W) (an LP: max t s.t. W^T lam = t d, lam >= 0,
/// sum lam = 1), `d` any nonzero direction in the wrench space (not necessarily unit; t is
/// in units of |d|). `t` is None when the line through d misses conv(W). Errors: empty or
/// non-finite `w`, zero or non-finite `d` give `InvalidInput`.
pub fn ray_shoot(w: &[Wrench], d: &Wrench) -> Result<ConicRay, QualityError> {
    check_wrenches(w, "ray_shoot")?;
    check_direction(d)?;
    let n = w.len();
    let it = n;
    let mut p = Socp::new(n + 1);
    p.q[it] = -1.0;
    for k in 0..6 {
        let mut e: Vec<(usize, f64)> = (0..n).map(|i| (i, w[i][k])).collect();
        e.push((it, -d[k]));
        p.row(&e, 0.0);
    }
    let ones: Vec<(usize, f64)> = (0..n).map(|i| (i, 1.0)).collect();
    p.row(&ones, 1.0);
    p.cones.push(SupportedConeT::ZeroConeT(7));
    for i in 0..n {
        p.row(&[(i, -1.0)], 0.0);
    }
    p.cones.push(SupportedConeT::NonnegativeConeT(n));
    let out = p.solve()?;
    Ok(ray_outcome(out, it))
}

fn check_direction(d: &Wrench) -> Result<(), QualityError> {
    if d.iter().any(|v| !v.is_finite()) || norm6(d) == 0.0 {
        return Err(QualityError::InvalidInput(
            "ray direction must be finite and nonzero".into(),
        ));
    }
    Ok(())
}

fn ray_outcome(out: Outcome, it: usize) -> ConicRay {
    match out.status {
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => ConicRay {
            t: None,
            status: ConicStatus::Solved,
            iterations: out.iterations,
        },
        s => {
            let status = conic_status(s);
            let t = match status {
                ConicStatus::Failed(_) => None,
                _ => Some(out.x[it]),
            };
            ConicRay {
                t,
                status,
                iterations: out.iterations,
            }
        }
    }
}

/// Contact maps of validated contacts, with the shared input checks of the exact-cone
/// functions.
fn exact_maps(
    contacts: &[Contact],
    mu: f64,
    scale: &TorqueScale,
) -> Result<Vec<[Wrench; 3]>, QualityError> {
    check_mu(mu)?;
    if contacts.is_empty() {
        return Err(QualityError::InvalidInput("no contacts".into()));
    }
    let cs = validate_contacts(contacts, scale)?;
    Ok(cs.iter().map(|c| contact_map(c, scale)).collect())
}

/// Appends the exact friction-cone constraints of every contact to `p`; variables f_i are
/// x[3i..3i+3] = (fn, ft_x, ft_y), in units of the total normal force (sum fn = 1).
fn push_cone_rows(p: &mut Socp, m: usize, mu: f64) {
    let fns: Vec<(usize, f64)> = (0..m).map(|i| (3 * i, 1.0)).collect();
    p.row(&fns, 1.0);
    p.cones.push(SupportedConeT::ZeroConeT(1));
    for i in 0..m {
        p.row(&[(3 * i, -1.0)], 0.0);
    }
    p.cones.push(SupportedConeT::NonnegativeConeT(m));
    if mu == 0.0 {
        // A cone ||ft|| <= 0 has no interior, which interior-point methods dislike: pin ft = 0.
        for i in 0..m {
            p.row(&[(3 * i + 1, 1.0)], 0.0);
            p.row(&[(3 * i + 2, 1.0)], 0.0);
        }
        p.cones.push(SupportedConeT::ZeroConeT(2 * m));
    } else {
        for i in 0..m {
            p.row(&[(3 * i, -mu)], 0.0);
            p.row(&[(3 * i + 1, -1.0)], 0.0);
            p.row(&[(3 * i + 2, -1.0)], 0.0);
            p.cones.push(SupportedConeT::SecondOrderConeT(3));
        }
    }
}

/// Wrench component k of sum_i G_i f_i as (column, coefficient) entries, scaled by `sign`.
fn wrench_row(maps: &[[Wrench; 3]], k: usize, sign: f64) -> Vec<(usize, f64)> {
    let mut e = Vec::with_capacity(3 * maps.len());
    for (i, g) in maps.iter().enumerate() {
        for j in 0..3 {
            e.push((3 * i + j, sign * g[j][k]));
        }
    }
    e
}

/// Projects solver forces onto the exact cones and renormalises sum fn = 1, so the wrench
/// they give is exactly in the exact-cone GWS.
fn feasible_forces(x: &[f64], m: usize, mu: f64) -> Vec<[f64; 3]> {
    let mut f: Vec<[f64; 3]> = (0..m)
        .map(|i| {
            let fnn = x[3 * i].max(0.0);
            let (a, b) = (x[3 * i + 1], x[3 * i + 2]);
            let nt = (a * a + b * b).sqrt();
            let k = if nt > mu * fnn {
                if nt > 0.0 {
                    mu * fnn / nt
                } else {
                    0.0
                }
            } else {
                1.0
            };
            [fnn, a * k, b * k]
        })
        .collect();
    let s: f64 = f.iter().map(|v| v[0]).sum();
    for v in &mut f {
        for c in v.iter_mut() {
            *c /= s;
        }
    }
    f
}

/// Euclidean distance (dimensionless, object-frame 6-D wrench space) from the origin to the
/// exact-cone grasp wrench space: conv of the union of the discs D_i = {G_i (1, a, b) :
/// ||(a, b)|| <= mu} (G_i = [`contact_map`]; normal force component 1, as GraspIt!'s edges).
/// That set equals {sum_i G_i f_i : fn_i >= 0, ||ft_i|| <= mu fn_i, sum fn_i = 1}: a convex
/// combination of points of the union groups per disc (each D_i is convex), giving
/// f_i = theta_i (1, a_i, b_i); conversely f_i with fn_i > 0 is fn_i times a point of D_i,
/// and fn_i = 0 forces ft_i = 0. Solved as the SOCP min t s.t. ||sum G_i f_i|| <= t over
/// that set (no linearisation; the 8-edge GWS is inscribed, so its distance is >= this).
/// Errors: no contacts, non-finite input, mu < 0 or a bad `scale` give `InvalidInput`;
/// a solver failure gives `ConicStatus::Failed` with NaN values.
pub fn exact_cone_distance(
    contacts: &[Contact],
    mu: f64,
    scale: &TorqueScale,
) -> Result<ConicDistance, QualityError> {
    let maps = exact_maps(contacts, mu, scale)?;
    let m = maps.len();
    let it = 3 * m;
    let mut p = Socp::new(3 * m + 1);
    p.q[it] = 1.0;
    push_cone_rows(&mut p, m, mu);
    p.row(&[(it, -1.0)], 0.0);
    for k in 0..6 {
        p.row(&wrench_row(&maps, k, -1.0), 0.0);
    }
    p.cones.push(SupportedConeT::SecondOrderConeT(7));
    let out = p.solve()?;
    let status = conic_status(out.status);
    if let ConicStatus::Failed(_) = status {
        return Ok(ConicDistance::failed(status, out.iterations));
    }
    let f = feasible_forces(&out.x, m, mu);
    let mut point = [0.0; 6];
    for (g, fi) in maps.iter().zip(&f) {
        for k in 0..6 {
            point[k] += g[0][k] * fi[0] + g[1][k] * fi[1] + g[2][k] * fi[2];
        }
    }
    let lower = |u: &Wrench| {
        maps.iter()
            .map(|g| {
                let a = [dot6(&g[0], u), dot6(&g[1], u), dot6(&g[2], u)];
                a[0] - mu * (a[1] * a[1] + a[2] * a[2]).sqrt()
            })
            .fold(f64::INFINITY, f64::min)
    };
    // No polish here: iterating "nearest point of the discs' touching points" from the dual
    // direction is not a contraction (tried); the dual bound already certifies ~1e-8.
    let lower_bound = certified_lower(&out.z, &point, lower);
    Ok(ConicDistance {
        distance: norm6(&point),
        lower_bound,
        point,
        status,
        iterations: out.iterations,
    })
}

/// Exact-cone ray shooting: the largest t with t d in the exact-cone GWS (an SOCP).
fn exact_cone_ray(maps: &[[Wrench; 3]], mu: f64, d: &Wrench) -> Result<ConicRay, QualityError> {
    let m = maps.len();
    let it = 3 * m;
    let mut p = Socp::new(3 * m + 1);
    p.q[it] = -1.0;
    for k in 0..6 {
        let mut e = wrench_row(maps, k, 1.0);
        e.push((it, -d[k]));
        p.row(&e, 0.0);
    }
    p.cones.push(SupportedConeT::ZeroConeT(6));
    push_cone_rows(&mut p, m, mu);
    let out = p.solve()?;
    Ok(ray_outcome(out, it))
}

/// Exact-cone force closure: is the origin in the INTERIOR of the exact-cone GWS C (see
/// [`exact_cone_distance`])? Certificate: shoot the 12 rays +-e_k from the origin. If every
/// ray length t_k is > 0 then C contains conv{+-t_k e_k}, a neighbourhood of the origin;
/// conversely an interior origin makes every t_k > 0. So force closure <=> min_k t_k > 0,
/// decided with tolerance [`INTERIOR_TOL`] (an origin within ~1e-8 of the boundary is not
/// force closure). Note this is not "every contact pushes": contacts may carry zero force.
/// See [`ConicFc`] for `margin`. Units and frames as [`exact_cone_distance`]; the same
/// input errors; a failed solve gives `ConicStatus::Failed`. Costs up to 12 SOCPs (stops at
/// the first non-positive ray, then one distance SOCP).
pub fn exact_cone_force_closure(
    contacts: &[Contact],
    mu: f64,
    scale: &TorqueScale,
) -> Result<ConicFc, QualityError> {
    let maps = exact_maps(contacts, mu, scale)?;
    let mut worst = ConicStatus::Solved;
    let mut r = f64::INFINITY;
    for k in 0..12 {
        let mut d = [0.0; 6];
        d[k / 2] = if k % 2 == 0 { 1.0 } else { -1.0 };
        let ray = exact_cone_ray(&maps, mu, &d)?;
        match (&ray.status, ray.t) {
            (ConicStatus::Failed(_), _) => {
                return Ok(ConicFc {
                    force_closure: false,
                    margin: f64::NAN,
                    status: ray.status,
                })
            }
            (s, Some(t)) if t > INTERIOR_TOL => {
                if *s == ConicStatus::AlmostSolved {
                    worst = ConicStatus::AlmostSolved;
                }
                r = r.min(t);
            }
            _ => {
                // This ray is missed or has zero length: not interior. Margin = -distance.
                let dist = exact_cone_distance(contacts, mu, scale)?;
                let status = match (&dist.status, &ray.status) {
                    (ConicStatus::Failed(_), _) => dist.status.clone(),
                    (ConicStatus::AlmostSolved, _) | (_, ConicStatus::AlmostSolved) => {
                        ConicStatus::AlmostSolved
                    }
                    _ => worst,
                };
                return Ok(ConicFc {
                    force_closure: false,
                    margin: -dist.distance,
                    status,
                });
            }
        }
    }
    Ok(ConicFc {
        force_closure: true,
        margin: r,
        status: worst,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quality::contact_wrenches;
    use std::f64::consts::PI;

    /// All 64 vertices of the box prod_k [lo_k, hi_k].
    fn box_vertices(lo: [f64; 6], hi: [f64; 6]) -> Vec<Wrench> {
        (0..64u32)
            .map(|m| std::array::from_fn(|k| if m >> k & 1 == 1 { hi[k] } else { lo[k] }))
            .collect()
    }

    fn assert_distance(d: &ConicDistance, truth: f64, bracket: f64) {
        assert!(
            matches!(d.status, ConicStatus::Solved | ConicStatus::AlmostSolved),
            "{d:?}"
        );
        assert!(
            (d.distance - truth).abs() < 1e-9,
            "distance {} truth {truth}",
            d.distance
        );
        assert!(
            d.lower_bound <= truth + 1e-12 && d.distance - d.lower_bound < bracket,
            "{d:?}"
        );
    }

    #[test]
    fn box_face_edge_vertex_distances() {
        // Facet: x0 in [1, 2], the rest in [-1, 1]: nearest (1, 0, ..., 0), distance 1.
        let (mut lo, mut hi) = ([-1.0; 6], [1.0; 6]);
        (lo[0], hi[0]) = (1.0, 2.0);
        let d = min_norm_distance(&box_vertices(lo, hi)).unwrap();
        assert_distance(&d, 1.0, 1e-12);
        assert!(
            (d.point[0] - 1.0).abs() < 1e-12 && d.point[1..].iter().all(|v| v.abs() < 1e-12),
            "{d:?}"
        );
        // 4-face: x0, x1 in [1, 2]: nearest (1, 1, 0, 0, 0, 0), distance sqrt 2.
        (lo[1], hi[1]) = (1.0, 2.0);
        let d = min_norm_distance(&box_vertices(lo, hi)).unwrap();
        assert_distance(&d, 2f64.sqrt(), 1e-12);
        // Vertex: [1, 2]^6: nearest (1, ..., 1), distance sqrt 6.
        let d = min_norm_distance(&box_vertices([1.0; 6], [2.0; 6])).unwrap();
        assert_distance(&d, 6f64.sqrt(), 1e-12);
        assert!(d.point.iter().all(|v| (v - 1.0).abs() < 1e-12));
        // Shifted simplex whose edges all leave the origin: nearest point is its vertex c.
        let c: Wrench = [0.5, -0.3, 0.2, 0.1, 0.7, -0.4];
        let mut w = vec![c];
        for k in 0..6 {
            let mut v = c;
            v[k] += c[k].signum();
            w.push(v);
        }
        let d = min_norm_distance(&w).unwrap();
        assert_distance(&d, norm6(&c), 1e-12);
    }

    #[test]
    fn simplex_facet_distance() {
        // conv{e_1..e_6}: nearest point (1/6, ..., 1/6), distance 1/sqrt 6.
        let w: Vec<Wrench> = (0..6)
            .map(|k| std::array::from_fn(|j| if j == k { 1.0 } else { 0.0 }))
            .collect();
        let d = min_norm_distance(&w).unwrap();
        assert_distance(&d, 1.0 / 6f64.sqrt(), 1e-12);
        assert!(d.point.iter().all(|v| (v - 1.0 / 6.0).abs() < 1e-12));
    }

    #[test]
    fn origin_inside_or_on_boundary_gives_zero() {
        let d = min_norm_distance(&box_vertices([-1.0; 6], [1.0; 6])).unwrap();
        assert!(d.distance < 1e-7 && d.lower_bound == 0.0, "{d:?}");
        let mut lo = [-1.0; 6];
        lo[3] = 0.0;
        let d = min_norm_distance(&box_vertices(lo, [1.0; 6])).unwrap();
        assert!(d.distance < 1e-7 && d.lower_bound == 0.0, "{d:?}");
    }

    #[test]
    fn ray_shoot_box() {
        let w = box_vertices([-1.0; 6], [2.0; 6]);
        let t = ray_shoot(&w, &[1.0, 0.0, 0.0, 0.0, 0.0, 0.0])
            .unwrap()
            .t
            .unwrap();
        assert!((t - 2.0).abs() < 1e-8);
        let t = ray_shoot(&w, &[-1.0, -1.0, 0.0, 0.0, 0.0, 0.0])
            .unwrap()
            .t
            .unwrap();
        assert!((t - 1.0).abs() < 1e-8);
        // Box beyond x0 = 1: the line along e_2 misses it; along -e_1 the best t is -1.
        let w = box_vertices([1.0, -1.0, -1.0, -1.0, -1.0, -1.0], [2.0; 6]);
        let r = ray_shoot(&w, &[0.0, 1.0, 0.0, 0.0, 0.0, 0.0]).unwrap();
        assert_eq!((r.t, r.status), (None, ConicStatus::Solved));
        let t = ray_shoot(&w, &[-1.0, 0.0, 0.0, 0.0, 0.0, 0.0])
            .unwrap()
            .t
            .unwrap();
        assert!((t + 1.0).abs() < 1e-8);
    }

    /// A contact on the unit sphere at direction `p`, normal into the sphere.
    fn sphere_contact(p: [f64; 3]) -> Contact {
        let n = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        let p = [p[0] / n, p[1] / n, p[2] / n];
        Contact {
            point: p,
            normal: [-p[0], -p[1], -p[2]],
        }
    }
    const UNIT: TorqueScale = TorqueScale {
        center: [0.0; 3],
        radius_m: 1.0,
    };

    #[test]
    fn bad_input_is_an_error() {
        assert!(min_norm_distance(&[]).is_err());
        assert!(min_norm_distance(&[[0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0]]).is_err());
        assert!(ray_shoot(&[[1.0; 6]], &[0.0; 6]).is_err());
        assert!(ray_shoot(&[[1.0; 6]], &[f64::INFINITY; 6]).is_err());
        assert!(exact_cone_distance(&[], 1.0, &UNIT).is_err());
        let c = sphere_contact([1.0, 0.0, 0.0]);
        assert!(exact_cone_distance(&[c], f64::INFINITY, &UNIT).is_err());
        assert!(exact_cone_force_closure(&[c], -1.0, &UNIT).is_err());
        let bad = TorqueScale {
            center: [0.0; 3],
            radius_m: f64::NAN,
        };
        assert!(exact_cone_force_closure(&[c], 1.0, &bad).is_err());
        let nan = Contact {
            point: [0.0, f64::NAN, 0.0],
            normal: [1.0, 0.0, 0.0],
        };
        assert!(exact_cone_distance(&[nan], 1.0, &UNIT).is_err());
    }

    /// Support function of the exact-cone GWS: h(u) = max_i a_n + mu |a_t|, a = G_i^T u.
    fn support(contacts: &[Contact], mu: f64, u: &Wrench) -> f64 {
        contacts
            .iter()
            .map(|c| {
                let g = contact_map(c, &UNIT);
                let a = [dot6(&g[0], u), dot6(&g[1], u), dot6(&g[2], u)];
                a[0] + mu * (a[1] * a[1] + a[2] * a[2]).sqrt()
            })
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// Deterministic unit directions in R^6 (xorshift, normalised cube samples).
    fn directions(n: usize, seed: u64) -> Vec<Wrench> {
        let mut s = seed | 1;
        let mut next = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        (0..n)
            .map(|_| {
                let v: Wrench = std::array::from_fn(|_| next());
                v.map(|x| x / norm6(&v))
            })
            .collect()
    }

    fn axis(k: usize) -> Wrench {
        std::array::from_fn(|j| {
            if j == k / 2 {
                if k % 2 == 0 {
                    1.0
                } else {
                    -1.0
                }
            } else {
                0.0
            }
        })
    }

    fn tripod() -> Vec<Contact> {
        (0..3)
            .map(|j| (2.0 * PI * j as f64 / 3.0).sin_cos())
            .map(|(s, c)| sphere_contact([c, s, 0.0]))
            .collect()
    }

    fn tetrahedron() -> Vec<Contact> {
        [
            [1.0, 1.0, 1.0],
            [1.0, -1.0, -1.0],
            [-1.0, 1.0, -1.0],
            [-1.0, -1.0, 1.0],
        ]
        .map(sphere_contact)
        .to_vec()
    }

    /// Three contacts near the north pole: all push roughly along -z.
    fn clustered() -> Vec<Contact> {
        vec![
            sphere_contact([0.2, 0.0, 1.0]),
            sphere_contact([-0.1, 0.17, 1.0]),
            sphere_contact([-0.1, -0.17, 1.0]),
        ]
    }

    #[test]
    fn exact_distance_is_bracketed_by_linearisations() {
        let mu = 0.3;
        let cs = clustered();
        let exact = exact_cone_distance(&cs, mu, &UNIT).unwrap();
        assert_eq!(exact.status, ConicStatus::Solved);
        assert!(
            exact.distance > 0.5 && exact.distance - exact.lower_bound < 1e-8,
            "{exact:?}"
        );
        // The inscribed 8-gon cones give a subset (distance >=) that contains the discs
        // shrunk to mu cos(pi/8) (distance <= that exact distance).
        let lin = min_norm_distance(&contact_wrenches(&cs, mu, 8, &UNIT).unwrap()).unwrap();
        let shrunk = exact_cone_distance(&cs, mu * (PI / 8.0).cos(), &UNIT).unwrap();
        assert!(
            exact.distance <= lin.lower_bound + 1e-9,
            "{exact:?} {lin:?}"
        );
        assert!(
            lin.distance <= shrunk.lower_bound + 1e-9,
            "{lin:?} {shrunk:?}"
        );
        assert!(lin.distance - exact.distance > 1e-4); // the gap is real, not noise
                                                       // Separation: u = p/|p| has u.x >= lower_bound > 0 on every disc, so h(-u) < 0.
        let u = exact.point.map(|v| -v / exact.distance);
        assert!(support(&cs, mu, &u) < 0.0);
        // mu = 0: the GWS is the hull of the normal wrenches, as any edge count gives.
        let e0 = exact_cone_distance(&cs, 0.0, &UNIT).unwrap();
        let l0 = min_norm_distance(&contact_wrenches(&cs, 0.0, 1, &UNIT).unwrap()).unwrap();
        assert!((e0.distance - l0.distance).abs() < 1e-9, "{e0:?} {l0:?}");
    }

    #[test]
    fn antipodal_pair_is_not_force_closure() {
        // Torsion about the contact line: every contact torque r x f has zero x-component,
        // so h(e_4) = 0, and the origin (reachable by squeezing) is on the boundary.
        let cs = [
            sphere_contact([1.0, 0.0, 0.0]),
            sphere_contact([-1.0, 0.0, 0.0]),
        ];
        assert!(support(&cs, 0.5, &axis(6)).abs() < 1e-15);
        let fc = exact_cone_force_closure(&cs, 0.5, &UNIT).unwrap();
        assert!(
            !fc.force_closure && fc.margin <= 0.0 && fc.margin > -1e-7,
            "{fc:?}"
        );
    }

    #[test]
    fn spread_contacts_are_force_closure_and_agree_with_sampling() {
        let us = directions(3000, 0x9E3779B97F4A7C15);
        for cs in [tripod(), tetrahedron()] {
            let fc = exact_cone_force_closure(&cs, 1.0, &UNIT).unwrap();
            assert!(
                fc.force_closure && fc.status == ConicStatus::Solved,
                "{fc:?}"
            );
            // epsilon = min_u h(u) >= margin / sqrt 6: every sampled u must respect it.
            let hmin = us
                .iter()
                .map(|u| support(&cs, 1.0, u))
                .fold(f64::INFINITY, f64::min);
            assert!(hmin >= fc.margin / 6f64.sqrt() - 1e-9, "{hmin} {fc:?}");
            // Independent: the inscribed 16-edge GWS (a subset) already reaches every +-e_k by
            // LP, so the exact GWS is force closure; its rays are no longer than the exact ones.
            let w = contact_wrenches(&cs, 1.0, 16, &UNIT).unwrap();
            let maps: Vec<[Wrench; 3]> = cs.iter().map(|c| contact_map(c, &UNIT)).collect();
            for k in 0..12 {
                let t_lin = ray_shoot(&w, &axis(k)).unwrap().t.unwrap();
                let t_ex = exact_cone_ray(&maps, 1.0, &axis(k)).unwrap().t.unwrap();
                assert!(
                    t_lin > 0.0 && t_lin <= t_ex + 1e-9 && t_ex >= fc.margin - 1e-12,
                    "{t_lin} {t_ex}"
                );
                assert!(support(&cs, 1.0, &axis(k)) >= t_ex - 1e-9); // h(d) >= ray length
            }
        }
    }

    #[test]
    fn clustered_contacts_miss_the_origin() {
        let cs = clustered();
        let fc = exact_cone_force_closure(&cs, 0.3, &UNIT).unwrap();
        let d = exact_cone_distance(&cs, 0.3, &UNIT).unwrap();
        assert!(
            !fc.force_closure && fc.margin < -0.5 && (fc.margin + d.distance).abs() < 1e-12,
            "{fc:?}"
        );
    }

    /// Random contact sets on the unit sphere (a third of them shifted towards +z so that
    /// many miss force closure); checks every verdict and bracket against independent facts.
    fn random_sets_are_consistent(trials: usize) {
        let us = directions(2000, 0x2545F4914F6CDD1D);
        let (mut wl, mut we, mut nfc) = (0.0f64, 0.0f64, 0);
        for trial in 0..trials {
            let m = 3 + trial % 4;
            let mu = [0.3, 0.5, 1.0, 2.0][trial % 4];
            let lift = if trial % 3 == 0 { 1.5 } else { 0.0 };
            let cs: Vec<Contact> = (0..m)
                .map(|i| us[(trial * 7 + i * 13) % us.len()])
                .map(|u| sphere_contact([u[0], u[1], u[2] + lift]))
                .collect();
            let w = contact_wrenches(&cs, mu, 8, &UNIT).unwrap();
            let lin = min_norm_distance(&w).unwrap();
            let ex = exact_cone_distance(&cs, mu, &UNIT).unwrap();
            let fc = exact_cone_force_closure(&cs, mu, &UNIT).unwrap();
            assert!(
                lin.status == ConicStatus::Solved && ex.status == ConicStatus::Solved,
                "{trial}"
            );
            // Brackets: tight outside; inside, the distance itself is ~1e-10 and the bound 0.
            let tight = |d: &ConicDistance, tol: f64| {
                d.distance - d.lower_bound < if d.distance > 1e-7 { tol } else { 1e-8 }
            };
            assert!(tight(&lin, 1e-11) && tight(&ex, 1e-7), "{lin:?} {ex:?}");
            if lin.distance > 1e-7 {
                wl = wl.max(lin.distance - lin.lower_bound);
            }
            if ex.distance > 1e-7 {
                we = we.max(ex.distance - ex.lower_bound);
            }
            nfc += fc.force_closure as usize;
            assert!(ex.distance <= lin.lower_bound + 1e-9); // inscribed cones: subset
            if fc.force_closure {
                assert!(ex.distance < 1e-7);
                let hmin = us
                    .iter()
                    .map(|u| support(&cs, mu, u))
                    .fold(f64::INFINITY, f64::min);
                assert!(
                    hmin >= fc.margin / 6f64.sqrt() - 1e-9,
                    "{trial} {hmin} {fc:?}"
                );
            } else if ex.distance > 1e-7 {
                assert!(support(&cs, mu, &ex.point.map(|v| -v / ex.distance)) < 0.0);
                assert!((fc.margin + ex.distance).abs() < 1e-12);
            }
            // Linearised force closure (LP rays) implies exact force closure.
            if (0..12).all(|k| {
                ray_shoot(&w, &axis(k))
                    .unwrap()
                    .t
                    .is_some_and(|t| t > INTERIOR_TOL)
            }) {
                assert!(fc.force_closure, "{trial} {fc:?}");
            }
        }
        println!(
            "{trials} sets, {nfc} force closure; widest brackets: linear {wl:e}, exact {we:e}"
        );
    }

    #[test]
    fn random_sets_are_consistent_small() {
        random_sets_are_consistent(40);
    }
}
