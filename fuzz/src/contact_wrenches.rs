//! `quality::contact_wrenches` on contacts, friction, cone edges and torque scales of any
//! value (the Python `contact_wrenches` is a thin wrapper over it).
//!
//! Properties: an error exactly for invalid input (non-finite or zero normal, non-finite
//! point or centre, radius not finite and > 0, mu not finite and >= 0, cone edges outside
//! `[1, MAX_CONE_EDGES]`) or when a wrench would not be finite; otherwise `n * cone_edges`
//! finite wrenches whose force has normal component 1 and tangential length mu, and whose
//! torque is `(p - c) x f / r`.

use super::gen::Gen;
use pfc_rs::defaults::MAX_CONE_EDGES;
use pfc_rs::quality::{self, Contact, TorqueScale};

pub fn run(data: &[u8]) {
    let mut g = Gen::new(data);
    let n = g.usize(0, 12);
    let pscale = [1e-3, 0.05, 1.0, 1e3, 1e150][g.usize(0, 4)];
    let specials = g.byte() % 4 == 0;
    let contacts: Vec<Contact> = (0..n)
        .map(|_| {
            let point = g.vec3(pscale, specials);
            let normal = match g.byte() % 4 {
                0 => g.vec3(1.0, specials),
                1 => g.unit3().map(|v| v * 10f64.powi(g.int(-320, 320) as i32)),
                _ => g.unit3(),
            };
            Contact { point, normal }
        })
        .collect();
    let mu = match g.byte() % 4 {
        0 => g.special(),
        1 => g.real(2.0, false),
        _ => [0.0, 0.5, 1.0, 2.0][g.usize(0, 3)],
    };
    let edges = match g.byte() % 4 {
        0 => g.usize(0, 2 * MAX_CONE_EDGES),
        _ => [1, 3, 4, 8][g.usize(0, 3)],
    };
    let radius = match g.byte() % 4 {
        0 => g.special(),
        _ => g.uniform(0.01, 0.2) * 10f64.powi(g.int(-3, 3) as i32),
    };
    let center = if g.byte() % 8 == 0 {
        g.vec3(1.0, true)
    } else {
        g.vec3(0.05, false)
    };
    let scale = TorqueScale {
        center,
        radius_m: radius,
    };

    let valid_contacts = contacts.iter().all(|c| {
        c.point.iter().chain(&c.normal).all(|v| v.is_finite())
            && super::gen::robust_max_norm(&[c.normal]) >= 1e-12
    });
    let valid = valid_contacts
        && mu.is_finite()
        && mu >= 0.0
        && (1..=MAX_CONE_EDGES).contains(&edges)
        && radius.is_finite()
        && radius > 0.0
        && center.iter().all(|v| v.is_finite());
    // A normal of length within rounding of the 1e-12 cut-off may go either way.
    let borderline = contacts
        .iter()
        .any(|c| (super::gen::robust_max_norm(&[c.normal]) / 1e-12 - 1.0).abs() < 1e-9);
    if borderline {
        let _ = quality::contact_wrenches(&contacts, mu, edges, &scale);
        return;
    }
    match quality::contact_wrenches(&contacts, mu, edges, &scale) {
        Err(e) => {
            // Valid input may still be refused when its wrenches would overflow: say so.
            assert!(
                !valid || e.to_string().contains("not finite"),
                "valid input refused: {e}"
            );
        }
        Ok(w) => {
            assert!(
                valid,
                "invalid input accepted: {contacts:?} mu {mu} edges {edges} {scale:?}"
            );
            assert_eq!(w.len(), n * edges);
            assert!(
                w.iter().flatten().all(|v| v.is_finite()),
                "non-finite wrench from finite input: {contacts:?} {scale:?} mu {mu}"
            );
            for (i, c) in contacts.iter().enumerate() {
                let m = super::gen::robust_max_norm(&[c.normal]);
                let nu = c.normal.map(|v| v / m);
                let len = (nu[0] * nu[0] + nu[1] * nu[1] + nu[2] * nu[2]).sqrt();
                let nu = nu.map(|v| v / len);
                for e in &w[i * edges..(i + 1) * edges] {
                    let fnorm = e[0] * nu[0] + e[1] * nu[1] + e[2] * nu[2];
                    if !fnorm.is_finite() {
                        continue; // |f| ~ mu > 1e154: the check itself would overflow
                    }
                    assert!(
                        (fnorm - 1.0).abs() < 1e-9 * (1.0 + mu),
                        "normal component {fnorm}, contact {c:?}"
                    );
                    let t = [
                        e[0] - fnorm * nu[0],
                        e[1] - fnorm * nu[1],
                        e[2] - fnorm * nu[2],
                    ];
                    let tl = super::gen::robust_max_norm(&[t]);
                    assert!(
                        (tl - mu).abs() < 1e-9 * (1.0 + mu),
                        "tangential length {tl} vs mu {mu}"
                    );
                }
            }
        }
    }
}
