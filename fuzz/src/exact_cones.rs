//! Exact (circular) friction cones: `quality::epsilon::exact_cone_quality` (the expanding
//! polytope on the discs' support) and, on a fraction of the inputs, Clarabel's SOCP verdict
//! `quality::conic::exact_cone_force_closure`.
//!
//! Properties: valid contacts give a finite, bracketed epsilon (-inf only without contacts);
//! the exact GWS contains the 8-edge linearised one, so exact epsilon >= linearised epsilon
//! (to the bracket and 1e-9 of the scale); a clear verdict (margin beyond 1e-6 of the
//! scale) agrees with Clarabel's.

use super::gen::Gen;
use pfc_rs::quality::{
    self, conic, epsilon::exact_cone_quality, Contact, QualityOptions, QualityStatus, TorqueScale,
};

pub fn run(data: &[u8]) {
    let mut g = Gen::new(data);
    let n = g.usize(0, 7);
    let lattice = g.bool();
    let contacts: Vec<Contact> = (0..n)
        .map(|_| {
            let p = if lattice {
                [
                    g.int(-1, 1) as f64,
                    g.int(-1, 1) as f64,
                    g.int(-1, 1) as f64,
                ]
            } else {
                g.unit3()
            };
            let normal = match g.byte() % 4 {
                0 => g.unit3(),
                _ => {
                    let l = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
                    if l > 0.0 {
                        p.map(|v| -v / l)
                    } else {
                        g.unit3()
                    }
                }
            };
            Contact {
                point: p.map(|v| v * 0.05),
                normal,
            }
        })
        .collect();
    let mu = match g.byte() % 8 {
        0 => g.special(),
        1 => g.uniform(0.0, 5.0),
        _ => [0.0, 0.2, 0.5, 1.0, 2.0][g.usize(0, 4)],
    };
    let radius = if g.byte() % 8 == 0 {
        g.special()
    } else {
        [0.05, 0.1, 1.0][g.usize(0, 2)]
    };
    let scale = TorqueScale {
        center: [0.0; 3],
        radius_m: radius,
    };
    let mut opts = QualityOptions::default();
    if g.byte() % 8 == 0 {
        // (Not 2^32 and up here: the caps then run as asked, minutes on a curved set; the
        // u32 wrap those once caused is pinned by a unit test.)
        opts.tolerances.max_iterations = g.usize(0, 64);
    }
    let debug = std::env::var_os("PFC_FUZZ_DEBUG").is_some();
    if debug {
        eprintln!(
            "contacts {contacts:?}\nmu {mu:e} radius {radius:e} max_iterations {}",
            opts.tolerances.max_iterations
        );
    }
    let valid = mu.is_finite()
        && mu >= 0.0
        && radius.is_finite()
        && radius > 0.0
        && opts.tolerances.max_iterations >= 1;
    let q = match exact_cone_quality(&contacts, mu, &scale, &opts) {
        Err(e) => {
            // Valid values may still give wrenches beyond the magnitude limits (huge mu).
            let m = e.to_string();
            assert!(
                !valid || m.contains("largest wrench norm") || m.contains("not finite"),
                "valid exact-cone input refused: {e}"
            );
            return;
        }
        Ok(q) => q,
    };
    if debug {
        eprintln!("exact {q:?}");
    }
    assert!(
        valid,
        "invalid exact-cone input accepted: mu {mu} radius {radius}"
    );
    if contacts.is_empty() {
        assert_eq!(q.status, QualityStatus::Empty);
        return;
    }
    assert!(
        q.epsilon.is_finite() && q.lower.is_finite() && q.upper.is_finite(),
        "non-finite {q:?}: {contacts:?} mu {mu}"
    );
    let lin = quality::contact_wrenches(&contacts, mu, 8, &scale).expect("valid contacts");
    let sc = super::gen::robust_max_norm(&lin);
    let tol = 1e-9 * sc.max(1.0);
    assert!(
        q.lower <= q.epsilon + tol && q.epsilon <= q.upper + tol,
        "bracket {q:?}"
    );
    if opts.tolerances.max_iterations != 4096 {
        return; // a capped search only promises a bracket
    }
    let l = quality::grasp_quality(&lin, &QualityOptions::default()).expect("valid wrenches");
    if l.force_closure {
        assert!(
            q.upper >= l.epsilon - tol,
            "exact cones {q:?} below the inscribed linearised cones {l:?}: {contacts:?} mu {mu}"
        );
    }
    // Clarabel on one input in 64 (an SOCP costs ~1000x one support query).
    if g.byte() % 64 == 0 {
        let c = conic::exact_cone_force_closure(&contacts, mu, &scale).expect("valid contacts");
        if debug {
            eprintln!("clarabel {c:?}");
        }
        if matches!(c.status, conic::ConicStatus::Solved) {
            if q.lower > 1e-6 * sc {
                assert!(
                    c.force_closure,
                    "engine {q:?} says force closure, Clarabel {c:?}: {contacts:?} mu {mu}"
                );
            }
            if q.upper < -1e-6 * sc {
                assert!(
                    !c.force_closure,
                    "engine {q:?} says not force closure, Clarabel {c:?}: {contacts:?} mu {mu}"
                );
            }
        }
    }
}
