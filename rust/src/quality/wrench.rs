//! Contact wrenches of point contacts with friction, as GraspIt! builds its "L1" grasp
//! wrench space: the union of the linearised friction-cone edges of every contact.

use super::QualityError;
use crate::defaults::MAX_CONE_EDGES;

/// A 6-D wrench: force (3) then torque scaled by the object's max radius (3). Dimensionless
/// once the force normal component is 1.
pub type Wrench = [f64; 6];

/// A point contact on the object, in the object frame: `point` in metres, `normal` a unit
/// vector pointing INTO the object (from the finger toward the object, as GraspIt!).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    pub point: [f64; 3],
    pub normal: [f64; 3],
}

/// How torques are made commensurate with forces: torque = (p - center) x f / radius_m.
/// GraspIt!'s defaults are the mesh's area-weighted surface centroid and its largest vertex
/// distance from that centroid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TorqueScale {
    pub center: [f64; 3],
    pub radius_m: f64,
}

pub(crate) fn dot3(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
pub(crate) fn cross3(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn normalized(a: [f64; 3]) -> [f64; 3] {
    let n = dot3(&a, &a).sqrt();
    [a[0] / n, a[1] / n, a[2] / n]
}

/// GraspIt!'s tangent rule: tX = normalize(n x X) with X = (1,0,0), or Z = (0,0,1) when n is
/// (anti)parallel to X within 1e-9; tY = normalize(n x tX). `n` must be unit.
pub fn tangents(n: &[f64; 3]) -> ([f64; 3], [f64; 3]) {
    let axis = if dot3(n, &[1.0, 0.0, 0.0]).abs() > 1.0 - 1e-9 {
        [0.0, 0.0, 1.0]
    } else {
        [1.0, 0.0, 0.0]
    };
    let tx = normalized(cross3(n, &axis));
    let ty = normalized(cross3(n, &tx));
    (tx, ty)
}

/// The 6x3 contact map of one contact: columns are the wrenches of a unit force along the
/// normal, tX and tY. A force f = fn*n + f1*tX + f2*tY gives the wrench `G * (fn, f1, f2)`.
pub fn contact_map(c: &Contact, scale: &TorqueScale) -> [Wrench; 3] {
    let (tx, ty) = tangents(&c.normal);
    let r = [
        c.point[0] - scale.center[0],
        c.point[1] - scale.center[1],
        c.point[2] - scale.center[2],
    ];
    let col = |d: [f64; 3]| -> Wrench {
        let t = cross3(&r, &d);
        let k = 1.0 / scale.radius_m;
        [d[0], d[1], d[2], t[0] * k, t[1] * k, t[2] * k]
    };
    [col(c.normal), col(tx), col(ty)]
}

/// Check a contact set and torque scale; normals are renormalised (a non-unit normal is a
/// caller's rounding, a zero one is an error).
pub fn validate_contacts(
    contacts: &[Contact],
    scale: &TorqueScale,
) -> Result<Vec<Contact>, QualityError> {
    if !(scale.radius_m.is_finite() && scale.radius_m > 0.0) {
        return Err(QualityError::InvalidInput(format!(
            "radius must be finite and > 0, got {}",
            scale.radius_m
        )));
    }
    if scale.center.iter().any(|v| !v.is_finite()) {
        return Err(QualityError::InvalidInput(
            "center has a non-finite coordinate".into(),
        ));
    }
    contacts
        .iter()
        .enumerate()
        .map(|(i, c)| {
            if c.point.iter().chain(c.normal.iter()).any(|v| !v.is_finite()) {
                return Err(QualityError::InvalidInput(format!("contact {i} has a non-finite coordinate")));
            }
            let mut n = c.normal;
            if !dot3(&n, &n).is_finite() {
                // A huge normal's squares overflow (and 1/inf would zero it): scale it first.
                let m = n.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                n = n.map(|v| v / m);
            }
            let len = dot3(&n, &n).sqrt();
            if len < 1e-12 {
                return Err(QualityError::InvalidInput(format!("contact {i} has a zero normal")));
            }
            let c = Contact { point: c.point, normal: [n[0] / len, n[1] / len, n[2] / len] };
            // The torque (p - center) x f / radius can overflow for finite input (far points,
            // tiny radius): refuse it here rather than hand on inf or NaN wrenches.
            if contact_map(&c, scale).iter().flatten().any(|v| !v.is_finite()) {
                return Err(QualityError::InvalidInput(format!(
                    "contact {i}: its wrench is not finite (torque of point {:?} about center {:?} / radius {} \
                     overflows): check units, center and radius",
                    c.point, scale.center, scale.radius_m
                )));
            }
            Ok(c)
        })
        .collect()
}

/// The primitive wrenches of every contact: `cone_edges` edges per contact, edge j at angle
/// a = 2 pi j / cone_edges with force n + mu (cos a tX + sin a tY) (normal component 1, not
/// normalised, as GraspIt!). Contact-major order: rows [i*cone_edges, (i+1)*cone_edges).
pub fn contact_wrenches(
    contacts: &[Contact],
    mu: f64,
    cone_edges: usize,
    scale: &TorqueScale,
) -> Result<Vec<Wrench>, QualityError> {
    if !(mu.is_finite() && mu >= 0.0) {
        return Err(QualityError::InvalidInput(format!(
            "mu must be finite and >= 0, got {mu}"
        )));
    }
    contact_wrenches_each(contacts, &vec![mu; contacts.len()], cone_edges, scale)
}

/// [`contact_wrenches`] with a friction coefficient per contact (`mu[i]` for contact i):
/// GraspIt!'s per-contact coefficient from the two bodies' materials.
pub fn contact_wrenches_each(
    contacts: &[Contact],
    mu: &[f64],
    cone_edges: usize,
    scale: &TorqueScale,
) -> Result<Vec<Wrench>, QualityError> {
    if mu.len() != contacts.len() {
        return Err(QualityError::InvalidInput(format!(
            "{} friction coefficients for {} contacts",
            mu.len(),
            contacts.len()
        )));
    }
    if let Some(m) = mu.iter().find(|m| !(m.is_finite() && **m >= 0.0)) {
        return Err(QualityError::InvalidInput(format!(
            "mu must be finite and >= 0, got {m}"
        )));
    }
    if !(1..=MAX_CONE_EDGES).contains(&cone_edges) {
        return Err(QualityError::InvalidInput(format!(
            "cone_edges must be in [1, {MAX_CONE_EDGES}], got {cone_edges}"
        )));
    }
    let contacts = validate_contacts(contacts, scale)?;
    let mut out = Vec::with_capacity(contacts.len() * cone_edges);
    for (c, &mu) in contacts.iter().zip(mu) {
        let g = contact_map(c, scale);
        for j in 0..cone_edges {
            let a = 2.0 * std::f64::consts::PI * j as f64 / cone_edges as f64;
            let (s1, s2) = (mu * a.cos(), mu * a.sin());
            let mut w = [0.0; 6];
            for k in 0..6 {
                w[k] = g[0][k] + s1 * g[1][k] + s2 * g[2][k];
            }
            if w.iter().any(|v| !v.is_finite()) {
                return Err(QualityError::InvalidInput(format!(
                    "contact wrenches are not finite with mu = {mu:e}: friction too large for f64"
                )));
            }
            out.push(w);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tangent_rule_matches_graspit() {
        let (tx, ty) = tangents(&[0.0, 0.0, 1.0]);
        // n x X = (0,0,1) x (1,0,0) = (0,1,0); n x tX = (0,0,1) x (0,1,0) = (-1,0,0)
        assert_eq!(tx, [0.0, 1.0, 0.0]);
        assert_eq!(ty, [-1.0, 0.0, 0.0]);
        let (tx, _) = tangents(&[1.0, 0.0, 0.0]);
        // falls back to Z: (1,0,0) x (0,0,1) = (0,-1,0)
        assert_eq!(tx, [0.0, -1.0, 0.0]);
    }

    #[test]
    fn edges_have_unit_normal_component_and_scaled_torque() {
        let c = Contact {
            point: [0.1, 0.0, 0.0],
            normal: [-1.0, 0.0, 0.0],
        };
        let s = TorqueScale {
            center: [0.0; 3],
            radius_m: 0.1,
        };
        let w = contact_wrenches(&[c], 0.5, 8, &s).unwrap();
        assert_eq!(w.len(), 8);
        for e in &w {
            assert!((-e[0] - 1.0).abs() < 1e-15);
            let f = [e[0], e[1], e[2]];
            let t = cross3(&[1.0, 0.0, 0.0], &f); // r / radius = (1,0,0)
            for k in 0..3 {
                assert!((e[3 + k] - t[k]).abs() < 1e-15);
            }
            assert!(((f[1] * f[1] + f[2] * f[2]).sqrt() - 0.5).abs() < 1e-15);
        }
    }

    /// Per-contact friction: each contact's edges are those of a one-contact call with its mu.
    #[test]
    fn per_contact_mu_matches_single_contact_calls() {
        let s = TorqueScale {
            center: [0.0; 3],
            radius_m: 0.1,
        };
        let a = Contact {
            point: [0.1, 0.0, 0.0],
            normal: [-1.0, 0.0, 0.0],
        };
        let b = Contact {
            point: [-0.1, 0.02, 0.0],
            normal: [1.0, 0.0, 0.0],
        };
        let w = contact_wrenches_each(&[a, b], &[0.3, 2.0], 8, &s).unwrap();
        assert_eq!(w[..8], contact_wrenches(&[a], 0.3, 8, &s).unwrap()[..]);
        assert_eq!(w[8..], contact_wrenches(&[b], 2.0, 8, &s).unwrap()[..]);
        assert!(contact_wrenches_each(&[a, b], &[0.3], 8, &s).is_err());
        assert!(contact_wrenches_each(&[a], &[f64::NAN], 8, &s).is_err());
        assert!(contact_wrenches(&[], -1.0, 8, &s).is_err());
    }

    #[test]
    fn bad_input_is_an_error() {
        let s = TorqueScale {
            center: [0.0; 3],
            radius_m: 1.0,
        };
        let c = Contact {
            point: [f64::NAN, 0.0, 0.0],
            normal: [0.0, 0.0, 1.0],
        };
        assert!(contact_wrenches(&[c], 1.0, 8, &s).is_err());
        let c = Contact {
            point: [0.0; 3],
            normal: [0.0; 3],
        };
        assert!(contact_wrenches(&[c], 1.0, 8, &s).is_err());
        let s0 = TorqueScale {
            center: [0.0; 3],
            radius_m: 0.0,
        };
        let c = Contact {
            point: [0.0; 3],
            normal: [0.0, 0.0, 1.0],
        };
        assert!(contact_wrenches(&[c], 1.0, 8, &s0).is_err());
    }
}
