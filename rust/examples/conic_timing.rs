//! Wall time of the Clarabel references in `quality::conic` for 6 contacts on an ellipsoid
//! (mu = 2, 8 edges: 48 wrenches). Measures, asserts nothing:
//! `cargo run --release -p pfc_rs --example conic_timing`.

use pfc_rs::defaults::{CONE_EDGES, MU};
use pfc_rs::quality::conic::{
    exact_cone_distance, exact_cone_force_closure, min_norm_distance, ray_shoot,
};
use pfc_rs::quality::{contact_wrenches, Contact, TorqueScale};
use std::time::Instant;

/// A contact on the ellipsoid with semi-axes `ax` (metres) at the surface point in the
/// direction (polar `th`, azimuth `ph`), normal into the body.
fn contact(ax: [f64; 3], th: f64, ph: f64) -> Contact {
    let d = [th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()];
    let s = 1.0 / ((d[0] / ax[0]).powi(2) + (d[1] / ax[1]).powi(2) + (d[2] / ax[2]).powi(2)).sqrt();
    let p = [d[0] * s, d[1] * s, d[2] * s];
    let g = [
        p[0] / (ax[0] * ax[0]),
        p[1] / (ax[1] * ax[1]),
        p[2] / (ax[2] * ax[2]),
    ];
    let n = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
    Contact {
        point: p,
        normal: [-g[0] / n, -g[1] / n, -g[2] / n],
    }
}

fn median_us(reps: usize, mut f: impl FnMut()) -> f64 {
    let mut t: Vec<f64> = (0..reps)
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64() * 1e6
        })
        .collect();
    t.sort_by(|a, b| a.partial_cmp(b).unwrap());
    t[reps / 2]
}

fn main() {
    let ax = [0.05, 0.04, 0.03];
    let scale = TorqueScale {
        center: [0.0; 3],
        radius_m: 0.05,
    };
    let spread: Vec<Contact> = [
        (0.3, 0.0),
        (1.2, 1.0),
        (1.9, 2.1),
        (2.6, 3.0),
        (1.0, 4.2),
        (2.0, 5.3),
    ]
    .map(|(t, p)| contact(ax, t, p))
    .to_vec();
    let one_side: Vec<Contact> = [
        (0.2, 0.0),
        (0.4, 1.0),
        (0.5, 2.0),
        (0.6, 3.0),
        (0.4, 4.0),
        (0.3, 5.0),
    ]
    .map(|(t, p)| contact(ax, t, p))
    .to_vec();
    let reps = 200;
    for (name, cs) in [
        ("spread (force closure)", &spread),
        ("one side (not force closure)", &one_side),
    ] {
        let w = contact_wrenches(cs, MU, CONE_EDGES, &scale).unwrap();
        let d = min_norm_distance(&w).unwrap();
        let e = exact_cone_distance(cs, MU, &scale).unwrap();
        let fc = exact_cone_force_closure(cs, MU, &scale).unwrap();
        let r = ray_shoot(&w, &[1.0, 0.0, 0.0, 0.0, 0.0, 0.0]).unwrap();
        println!("{name}: {} wrenches", w.len());
        let t = median_us(reps, || drop(min_norm_distance(&w)));
        println!(
            "  min_norm_distance      {t:8.1} us  ({} it, d = {:.3e}, bracket {:.1e})",
            d.iterations,
            d.distance,
            d.distance - d.lower_bound
        );
        let t = median_us(reps, || drop(exact_cone_distance(cs, MU, &scale)));
        println!(
            "  exact_cone_distance    {t:8.1} us  ({} it, d = {:.3e}, bracket {:.1e})",
            e.iterations,
            e.distance,
            e.distance - e.lower_bound
        );
        let t = median_us(reps, || drop(exact_cone_force_closure(cs, MU, &scale)));
        println!(
            "  exact_cone_force_closure {t:6.1} us  (fc = {}, margin = {:.3e})",
            fc.force_closure, fc.margin
        );
        let t = median_us(reps, || {
            drop(ray_shoot(&w, &[1.0, 0.0, 0.0, 0.0, 0.0, 0.0]))
        });
        println!(
            "  ray_shoot (+e_1)       {t:8.1} us  ({} it, t = {:?})",
            r.iterations, r.t
        );
    }
}
