//! Reproducible synthetic grasps for tests and benchmarks: contacts on an ellipsoid with
//! inward normals, like the 3-8 fingertip and link contacts of a Barrett grasp.

use super::linalg::hash_unit;
use super::wrench::{contact_wrenches, Contact, TorqueScale, Wrench};

/// Contacts spread at random on the ellipsoid with semi-axes `axes_m` (metres), normals
/// pointing into it, and the torque scale of its centre and largest semi-axis.
pub fn ellipsoid_contacts(n: usize, axes_m: [f64; 3], seed: u64) -> (Vec<Contact>, TorqueScale) {
    let contacts = (0..n)
        .map(|i| {
            let mut d;
            let mut attempt = 0u64;
            loop {
                attempt += 1;
                let r = seed
                    .wrapping_mul(1_000_003)
                    .wrapping_add(i as u64 * 7919)
                    .wrapping_add(attempt << 40);
                d = [hash_unit(r, 1), hash_unit(r, 2), hash_unit(r, 3)];
                let l = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                if l > 0.1 && l <= 1.0 {
                    d = [d[0] / l, d[1] / l, d[2] / l];
                    break;
                }
            }
            let point = [d[0] * axes_m[0], d[1] * axes_m[1], d[2] * axes_m[2]];
            let g = [
                point[0] / axes_m[0].powi(2),
                point[1] / axes_m[1].powi(2),
                point[2] / axes_m[2].powi(2),
            ];
            let gl = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
            Contact {
                point,
                normal: [-g[0] / gl, -g[1] / gl, -g[2] / gl],
            }
        })
        .collect();
    let radius = axes_m.iter().cloned().fold(0.0, f64::max);
    (
        contacts,
        TorqueScale {
            center: [0.0; 3],
            radius_m: radius,
        },
    )
}

/// Linearised wrench sets of `count` synthetic grasps with `contacts` contacts each.
pub fn wrench_sets(
    count: usize,
    contacts: usize,
    mu: f64,
    cone_edges: usize,
    seed: u64,
) -> Vec<Vec<Wrench>> {
    (0..count as u64)
        .map(|k| {
            let s = seed.wrapping_mul(0x5851_F42D).wrapping_add(k);
            let axes = [
                0.03 + 0.05 * hash_unit(s, 11).abs(),
                0.03 + 0.05 * hash_unit(s, 12).abs(),
                0.03 + 0.05 * hash_unit(s, 13).abs(),
            ];
            let (c, scale) = ellipsoid_contacts(contacts, axes, s);
            contact_wrenches(&c, mu, cone_edges, &scale).expect("synthetic contacts are valid")
        })
        .collect()
}
