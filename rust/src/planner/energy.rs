//! The Eigengrasp planner's energies (GraspIt!'s `SearchEnergy` family), computed from the
//! hand's virtual contacts ([`crate::hand::VirtualContact`]) and the object mesh.
//!
//! For each virtual contact, `d` is the vector from the contact to the nearest point of the
//! object and `cos_theta` the cosine between the contact's outward normal and `d`.
//! GraspIt! works in millimetres and so do these formulas (its constants are in mm):
//! - contact energy (`ContactEnergy`): the mean over all contacts of `|d| + 50 (1 - cos_theta)`;
//! - potential quality (`PotentialQualityEnergy`): each contact's wrenches are scaled by
//!   `cos(3.14 |d| / 50) + 1` when `|d| <= 50 mm` and `cos_theta >= 0.7`, else 0; with at least
//!   three contacts scaled by more than 0.25, the energy is minus the epsilon quality of the
//!   scaled contact forces (the 3-D force subspace, as GraspIt! approximates it), otherwise
//!   minus GraspIt!'s -1;
//! - guided potential quality (`GuidedPotentialQualityEnergy`, the planner dialog's default):
//!   the potential-quality energy where it is not positive, the contact energy where it is.
//!
//! A state is legal when no hand link interpenetrates the object nor, with a support plane,
//! reaches below the table (GraspIt!'s `SearchEnergy::legal` is `World::noCollision(hand)`:
//! any collision of a hand link with any other body, obstacles such as a table included;
//! hand self-collision is not modelled, see the planner's docs).

use nalgebra::{Isometry3, Point3, Vector3};
use parry3d_f64::bounding_volume::BoundingVolume;
use parry3d_f64::query::{intersection_test, PointQuery};

use crate::hand::HandModel;
use crate::object::GraspObject;
use crate::pipeline::scene::{mesh_closest_point, part_enclosed, part_within};
use crate::pipeline::SupportPlane;

/// GraspIt!'s potential-quality cut-off distance (mm).
pub const POTENTIAL_MAX_DISTANCE_MM: f64 = 50.0;
/// GraspIt!'s potential-quality alignment cut-off (cosine, about 45 deg).
pub const POTENTIAL_MIN_COS: f64 = 0.7;
/// GraspIt!'s literal for pi in the scaling function, kept for like-for-like energies.
pub const GRASPIT_PI: f64 = 3.14;
/// A contact counts toward the quality when its scale factor exceeds this.
pub const MARK_FACTOR: f64 = 0.25;
/// Contacts that must count before the quality is computed.
pub const MIN_MARKED_CONTACTS: usize = 3;
/// Weight (mm) of the normal misalignment in the contact energy: GraspIt!'s `100 / 2`.
pub const ALIGNMENT_WEIGHT_MM: f64 = 50.0;
/// Friction-cone edges per virtual contact in the force estimate: GraspIt!'s files give 8
/// (fingertips) or 20 (soft-finger contacts) edges; projected on the forces, the 20 are the
/// same 8 unit-circle edges plus points inside their cone, so 8 give the same hull.
pub const FORCE_CONE_EDGES: usize = 8;

/// Which energy the annealer minimises.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EnergyType {
    Contact,
    PotentialQuality,
    GuidedPotentialQuality,
}

impl EnergyType {
    /// GraspIt!'s name (`CONTACT_ENERGY`, ...).
    pub fn graspit_name(&self) -> &'static str {
        match self {
            EnergyType::Contact => "CONTACT_ENERGY",
            EnergyType::PotentialQuality => "POTENTIAL_QUALITY_ENERGY",
            EnergyType::GuidedPotentialQuality => "GUIDED_POTENTIAL_QUALITY_ENERGY",
        }
    }
}

/// One virtual contact at a hand configuration (object frame).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactTerm {
    pub point: Point3<f64>,
    /// Unit outward normal.
    pub normal: Vector3<f64>,
    /// Distance to the object (mm).
    pub distance_mm: f64,
    /// Cosine between the normal and the direction to the object (0 at distance 0).
    pub cos_theta: f64,
    /// Potential-quality scale factor.
    pub factor: f64,
    pub mu: f64,
}

/// Every energy term of one configuration.
#[derive(Clone, Debug, PartialEq)]
pub struct EnergyTerms {
    pub contacts: Vec<ContactTerm>,
    pub contact_energy: f64,
    /// Contacts with factor > [`MARK_FACTOR`].
    pub marked: usize,
    /// The force-space epsilon (GraspIt!'s -1 when not force closure or too few contacts).
    pub potential_quality: f64,
}

impl EnergyTerms {
    /// The energy of the given type.
    pub fn energy(&self, kind: EnergyType) -> f64 {
        let potential = -self.potential_quality;
        match kind {
            EnergyType::Contact => self.contact_energy,
            EnergyType::PotentialQuality => potential,
            EnergyType::GuidedPotentialQuality if potential > 0.0 => self.contact_energy,
            EnergyType::GuidedPotentialQuality => potential,
        }
    }
}

/// GraspIt!'s `potentialQualityScalingFunction` (distance in mm).
pub fn potential_factor(distance_mm: f64, cos_theta: f64) -> f64 {
    if cos_theta < POTENTIAL_MIN_COS || distance_mm > POTENTIAL_MAX_DISTANCE_MM {
        return 0.0;
    }
    (GRASPIT_PI * distance_mm / POTENTIAL_MAX_DISTANCE_MM).cos() + 1.0
}

/// Does any link part interpenetrate the object (overlapping triangles, a part inside the
/// closed mesh, or the mesh inside a part)? `poses` are palm-frame link poses.
pub fn hand_collides(
    hand: &HandModel,
    obj: &GraspObject,
    palm: &Isometry3<f64>,
    poses: &[Isometry3<f64>],
) -> bool {
    let aabb = obj.mesh().local_aabb();
    let probe = obj.vertices().first().copied();
    for (l, lp) in poses.iter().enumerate() {
        let lp = palm * lp;
        for part in hand.link(l).expect("link").parts() {
            let pose = lp * part.collider_pose();
            let shape = part.collider().as_ref();
            if !shape.compute_aabb(&pose).intersects(&aabb) {
                continue;
            }
            // Touching (to within GAP_EPS_M) by the collision walks, which on a mesh of long
            // strips open what the part nearly touches where parry's intersection test runs
            // GJK on every strip whose box meets the part's. A part that is no support map
            // takes parry's test, and a query parry cannot answer counts as a collision:
            // never accept what is unchecked.
            let touches = if shape.as_support_map().is_some() {
                part_within(obj, shape, &pose, 0.0)
            } else {
                intersection_test(&pose, shape, &Isometry3::identity(), obj.mesh()).unwrap_or(true)
            };
            if touches
                || part_enclosed(obj, shape, &pose)
                || probe.is_some_and(|p| shape.contains_point(&pose, &p))
            {
                return true;
            }
        }
    }
    false
}

/// The virtual-contact terms at palm pose `palm` with palm-frame link poses `poses`.
pub fn contact_terms(
    hand: &HandModel,
    obj: &GraspObject,
    palm: &Isometry3<f64>,
    poses: &[Isometry3<f64>],
) -> Vec<ContactTerm> {
    let id = Isometry3::identity();
    hand.virtual_contacts()
        .iter()
        .map(|vc| {
            let at = palm * poses[vc.link];
            let point = at * vc.point;
            let normal = at.rotation * vc.normal.into_inner();
            let closest = mesh_closest_point(obj, &point)
                .unwrap_or_else(|| obj.mesh().project_point(&id, &point, false).point);
            let d = closest - point;
            let dist = d.norm();
            // Eigen's normalized() leaves a zero vector zero: cos_theta 0 at distance 0.
            let cos_theta = if dist > 0.0 {
                normal.dot(&(d / dist))
            } else {
                0.0
            };
            let distance_mm = dist * 1e3;
            ContactTerm {
                point,
                normal,
                distance_mm,
                cos_theta,
                factor: potential_factor(distance_mm, cos_theta),
                mu: vc.mu,
            }
        })
        .collect()
}

/// GraspIt!'s contact energy of the terms (0 without contacts).
pub fn contact_energy(terms: &[ContactTerm]) -> f64 {
    if terms.is_empty() {
        return 0.0;
    }
    let total: f64 = terms
        .iter()
        .map(|t| t.distance_mm.abs() + (1.0 - t.cos_theta) * ALIGNMENT_WEIGHT_MM)
        .sum();
    total / terms.len() as f64
}

/// Scaled contact forces of the potential-quality estimate: each contact's cone edges
/// `factor * (n + mu (cos a t_x + sin a t_y))` with GraspIt!'s virtual-contact tangents
/// (`t_x = normalize(y x n)`, `t_y = n x t_x`). Contacts scaled by 0 add the origin (once).
pub fn scaled_forces(terms: &[ContactTerm]) -> Vec<Point3<f64>> {
    let mut out = Vec::with_capacity(terms.len() * FORCE_CONE_EDGES + 1);
    let mut origin = false;
    for t in terms {
        if t.factor == 0.0 {
            origin = true;
            continue;
        }
        let tx = Vector3::y().cross(&t.normal);
        let tx = if tx.norm() > 0.0 { tx.normalize() } else { tx };
        let ty = t.normal.cross(&tx);
        for k in 0..FORCE_CONE_EDGES {
            let a = std::f64::consts::TAU * k as f64 / FORCE_CONE_EDGES as f64;
            let f = t.normal + (tx * a.cos() + ty * a.sin()) * t.mu;
            out.push(Point3::from(f * t.factor));
        }
    }
    if origin {
        out.push(Point3::origin());
    }
    out
}

/// Epsilon of a 3-D point set in GraspIt!'s convention: the distance from the origin to the
/// nearest facet of the convex hull when the origin is inside, 0 when it lies on the hull
/// (within 1e-12 of the set's scale: GraspIt!'s joggled qhull gives about +-1e-11 there), and
/// -1 when it is outside or the hull is flat (qhull fails on a flat set; GraspIt! returns -1).
pub fn force_epsilon_3d(points: &[Point3<f64>]) -> f64 {
    if points.len() < 4 {
        return -1.0;
    }
    let scale = points.iter().map(|p| p.coords.norm()).fold(0.0, f64::max);
    if !(scale.is_finite() && scale > 0.0) {
        return -1.0;
    }
    let hull = std::panic::catch_unwind(|| parry3d_f64::transformation::try_convex_hull(points));
    let Ok(Ok((v, tris))) = hull else { return -1.0 };
    if tris.len() < 4 {
        return -1.0;
    }
    let c = v.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / v.len() as f64;
    let mut volume = 0.0;
    let mut eps = f64::INFINITY;
    for t in &tris {
        let (a, b, cc) = (
            v[t[0] as usize].coords,
            v[t[1] as usize].coords,
            v[t[2] as usize].coords,
        );
        let n = (b - a).cross(&(cc - a));
        let area2 = n.norm();
        if area2 <= 1e-300 {
            continue;
        }
        let mut n = n / area2;
        if n.dot(&(c - a)) > 0.0 {
            n = -n; // outward
        }
        volume += (a - c).dot(&n) * area2 / 6.0;
        // The origin is inside this facet's half-space when n.a > 0; n.a is its distance.
        eps = eps.min(n.dot(&a));
    }
    if !(volume > 1e-12 * scale.powi(3)) || !eps.is_finite() {
        return -1.0;
    }
    if eps.abs() <= 1e-12 * scale {
        0.0
    } else if eps < 0.0 {
        -1.0
    } else {
        eps
    }
}

/// Every energy term of the hand at palm pose `palm` and DOFs `dofs`, or `None` when the
/// configuration is illegal (interpenetration of the object, any link reaching below the
/// support plane `table` when there is one, or DOFs the hand rejects). The table is only an
/// obstacle: the energies are measured to the object alone (GraspIt!'s energies measure
/// the virtual contacts to the target object, its legality test is any collision).
pub fn analyze(
    hand: &HandModel,
    obj: &GraspObject,
    palm: &Isometry3<f64>,
    dofs: &[f64],
    table: Option<&SupportPlane>,
) -> Option<EnergyTerms> {
    let poses = hand.link_poses(dofs).ok()?;
    if table.is_some_and(|t| t.hand_penetrates(hand, palm, &poses))
        || hand_collides(hand, obj, palm, &poses)
    {
        return None;
    }
    let contacts = contact_terms(hand, obj, palm, &poses);
    let marked = contacts.iter().filter(|t| t.factor > MARK_FACTOR).count();
    let potential_quality = if marked >= MIN_MARKED_CONTACTS {
        force_epsilon_3d(&scaled_forces(&contacts))
    } else {
        -1.0
    };
    Some(EnergyTerms {
        contact_energy: contact_energy(&contacts),
        contacts,
        marked,
        potential_quality,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn planner_potential_factor_is_graspits() {
        assert_eq!(potential_factor(0.0, 1.0), 2.0);
        assert!((potential_factor(25.0, 0.9) - ((3.14f64 / 2.0).cos() + 1.0)).abs() < 1e-15);
        assert_eq!(potential_factor(50.1, 1.0), 0.0);
        assert_eq!(potential_factor(10.0, 0.69), 0.0);
        assert!(potential_factor(50.0, 0.7) > 0.0);
    }

    #[test]
    fn planner_force_epsilon_3d_octahedron_and_cases() {
        let e = |v: &[[f64; 3]]| {
            force_epsilon_3d(&v.iter().map(|p| Point3::from(*p)).collect::<Vec<_>>())
        };
        let oct = [
            [1.0, 0.0, 0.0],
            [-1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, -1.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.0, 0.0, -1.0],
        ];
        assert!((e(&oct) - 1.0 / 3f64.sqrt()).abs() < 1e-12);
        // Shifted off the origin: not force closure.
        let shifted: Vec<[f64; 3]> = oct.iter().map(|p| [p[0] + 2.0, p[1], p[2]]).collect();
        assert_eq!(e(&shifted), -1.0);
        // The origin as a vertex: on the boundary.
        assert_eq!(
            e(&[
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [0.0, 0.0, 1.0]
            ]),
            0.0
        );
        // Flat: -1.
        assert_eq!(
            e(&[
                [1.0, 0.0, 0.0],
                [-1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [0.0, -1.0, 0.0]
            ]),
            -1.0
        );
        // Points inside do not change it.
        let mut more = oct.to_vec();
        more.extend([[0.1, 0.2, 0.0], [0.0, 0.0, 0.0], [-0.3, 0.1, 0.2]]);
        assert!((e(&more) - 1.0 / 3f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn planner_energy_of_hand_computed_contact_terms() {
        let n = Vector3::z();
        let t = |d: f64, cos: f64| ContactTerm {
            point: Point3::origin(),
            normal: n,
            distance_mm: d,
            cos_theta: cos,
            factor: potential_factor(d, cos),
            mu: 0.2,
        };
        // (10 + 50 (1 - 1) + 30 + 50 (1 - 0.5)) / 2 = 32.5
        let terms = [t(10.0, 1.0), t(30.0, 0.5)];
        assert!((contact_energy(&terms) - 32.5).abs() < 1e-12);
        let et = EnergyTerms {
            contacts: terms.to_vec(),
            contact_energy: 32.5,
            marked: 1,
            potential_quality: -1.0,
        };
        assert_eq!(et.energy(EnergyType::Contact), 32.5);
        assert_eq!(et.energy(EnergyType::PotentialQuality), 1.0);
        assert_eq!(et.energy(EnergyType::GuidedPotentialQuality), 32.5);
        let fc = EnergyTerms {
            potential_quality: 0.3,
            ..et
        };
        assert_eq!(fc.energy(EnergyType::GuidedPotentialQuality), -0.3);
        // Two opposed contacts and a third: the scaled forces are the cone edges times the factor.
        let f = scaled_forces(&[t(0.0, 1.0)]);
        assert_eq!(f.len(), FORCE_CONE_EDGES);
        assert!(f
            .iter()
            .all(|p| (p.z - 2.0).abs() < 1e-12
                && ((p.x * p.x + p.y * p.y).sqrt() - 0.4).abs() < 1e-12));
    }
}
