//! Wrench sets seen through their support function h(u) = max_{w in set} u.w: the only
//! question the expanding polytope and the min-norm search ask of the grasp wrench space.

use super::linalg::{dot6, norm6_robust};
use super::wrench::{contact_map, Contact, TorqueScale, Wrench};

/// A compact set of wrenches (the GWS is its convex hull), known by its support mapping.
pub trait SupportSet {
    /// A point of the set maximising u.w, and that maximum h(u).
    fn support(&self, u: &Wrench) -> (Wrench, f64);
    /// Points of the set to start from (any finite subset whose hull is full where the set is).
    fn seed_points(&self) -> &[Wrench];
    /// Largest norm of the set's points (the scale of every tolerance).
    fn scale(&self) -> f64;
}

/// Largest norm of the points, NaN if any point has a NaN (f64::max would skip it, and a
/// set of NaN points would pass the magnitude check as an all-zero set).
fn max_norm(points: &[Wrench]) -> f64 {
    points.iter().map(norm6_robust).fold(0.0, |m, n| {
        if n.is_nan() || m.is_nan() {
            f64::NAN
        } else {
            m.max(n)
        }
    })
}

/// A finite wrench set: GraspIt!'s linearised cones (the "L1" GWS).
pub struct PointSet<'a> {
    points: &'a [Wrench],
    scale: f64,
}

impl<'a> PointSet<'a> {
    pub fn new(points: &'a [Wrench]) -> Self {
        let scale = max_norm(points);
        PointSet { points, scale }
    }
}

impl SupportSet for PointSet<'_> {
    fn support(&self, u: &Wrench) -> (Wrench, f64) {
        // Lowest index wins ties, so the answer never depends on scheduling.
        let mut best = (0, f64::NEG_INFINITY);
        for (i, w) in self.points.iter().enumerate() {
            let h = dot6(u, w);
            if h > best.1 {
                best = (i, h);
            }
        }
        (self.points[best.0], best.1)
    }
    fn seed_points(&self) -> &[Wrench] {
        self.points
    }
    fn scale(&self) -> f64 {
        self.scale
    }
}

/// The exact (circular) Coulomb cones: contact i contributes the disc
/// {G_i (1, a, b) : a^2 + b^2 <= mu^2}. Its support has a closed form,
/// h_i(u) = c_n + mu ||c_t|| with c = G_i^T u, so no cone is linearised.
///
/// The tangential columns are stored times mu (the disc becomes the unit disc): a tiny mu
/// with a tiny torque radius gives columns near 1e300 whose products with u would overflow
/// in ||c_t|| although the disc itself (mu times them) is of ordinary size.
pub struct DiscSet {
    maps: Vec<[Wrench; 3]>,
    seeds: Vec<Wrench>,
    scale: f64,
}

impl DiscSet {
    /// `seed_edges` inscribed edges per contact seed the search (8 = GraspIt!'s cone).
    pub fn new(contacts: &[Contact], mu: f64, scale: &TorqueScale, seed_edges: usize) -> Self {
        let maps: Vec<[Wrench; 3]> = contacts
            .iter()
            .map(|c| {
                let [g0, g1, g2] = contact_map(c, scale);
                [g0, g1.map(|v| mu * v), g2.map(|v| mu * v)]
            })
            .collect();
        let mut seeds = Vec::with_capacity(maps.len() * seed_edges);
        for g in &maps {
            for j in 0..seed_edges {
                let a = 2.0 * std::f64::consts::PI * j as f64 / seed_edges as f64;
                seeds.push(combine(g, 1.0, a.cos(), a.sin()));
            }
        }
        let scale = max_norm(&seeds);
        DiscSet { maps, seeds, scale }
    }
}

fn combine(g: &[Wrench; 3], fnrm: f64, f1: f64, f2: f64) -> Wrench {
    let mut w = [0.0; 6];
    for k in 0..6 {
        w[k] = fnrm * g[0][k] + f1 * g[1][k] + f2 * g[2][k];
    }
    w
}

impl SupportSet for DiscSet {
    fn support(&self, u: &Wrench) -> (Wrench, f64) {
        let mut best = ([0.0; 6], f64::NEG_INFINITY);
        for g in &self.maps {
            let (cn, c1, c2) = (dot6(u, &g[0]), dot6(u, &g[1]), dot6(u, &g[2]));
            let ct = (c1 * c1 + c2 * c2).sqrt();
            let h = cn + ct;
            if h > best.1 {
                // With no tangential pull any rim point is a maximiser; take the edge at angle 0.
                let (a, b) = if ct > 0.0 {
                    (c1 / ct, c2 / ct)
                } else {
                    (1.0, 0.0)
                };
                best = (combine(g, 1.0, a, b), h);
            }
        }
        best
    }
    fn seed_points(&self) -> &[Wrench] {
        &self.seeds
    }
    fn scale(&self) -> f64 {
        self.scale
    }
}
