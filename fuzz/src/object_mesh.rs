//! `object::GraspObject` on meshes of any shape and size, including degenerate ones (flat,
//! needle-like, all-degenerate, open, flipped, non-manifold, huge or tiny coordinates), with
//! any options; then the convex hull's support queries.
//!
//! Properties: an error exactly for the documented reasons (no vertices or triangles,
//! non-finite vertex, index out of range, invalid option, all triangles degenerate, zero
//! radius), never a panic; an accepted object has finite CoG, max radius (> 0) and area,
//! a consistent repair report, indices in range, and a hull whose support vertex is a
//! maximiser.

use super::gen::Gen;
use pfc_rs::object::{GraspObject, ObjectError, ObjectOptions};

pub fn run(data: &[u8]) {
    let mut g = Gen::new(data);
    let size = 10f64.powi(g.int(-8, 8) as i32) * [1.0, 0.05, 0.3][g.usize(0, 2)];
    let specials = g.byte() % 4 == 0;
    let (v, t) = g.mesh(size, specials);
    let mut opts = ObjectOptions::default();
    if g.bool() {
        opts.merge_tolerance_m = match g.byte() % 4 {
            0 => g.special(),
            1 => size * 10f64.powi(-(g.int(0, 30) as i32)),
            _ => 1e-9,
        };
    }
    if g.byte() % 4 == 0 {
        opts.cog_override = Some(if specials {
            g.vec3(size, true)
        } else {
            g.vec3(size, false)
        });
    }
    if g.byte() % 4 == 0 {
        opts.max_radius_override_m = Some(if specials {
            g.special()
        } else {
            g.uniform(0.0, 2.0) * size
        });
    }
    let obj = match GraspObject::with_options(v.clone(), t.clone(), &opts) {
        Err(e) => {
            let msg = e.to_string();
            assert!(!msg.is_empty());
            if let ObjectError::IndexOutOfRange {
                index, n_vertices, ..
            } = e
            {
                assert!(index as usize >= n_vertices);
            }
            return;
        }
        Ok(o) => o,
    };
    assert!(
        v.iter().flatten().all(|c| c.is_finite()),
        "non-finite vertex accepted"
    );
    let cog = obj.center_of_gravity();
    assert!(
        cog.coords.iter().all(|c| c.is_finite()),
        "non-finite CoG {cog:?}: {v:?} {t:?}"
    );
    let r = obj.max_radius_m();
    assert!(r.is_finite() && r > 0.0, "max radius {r}: {v:?} {t:?}");
    let area = obj.surface_area_m2();
    assert!(
        area.is_finite() && area > 0.0,
        "surface area {area}: {v:?} {t:?}"
    );
    let ts = obj.torque_scale();
    assert!(
        ts.center.iter().all(|c| c.is_finite()) && ts.radius_m.is_finite() && ts.radius_m > 0.0
    );
    let rep = obj.repair_report();
    assert_eq!(rep.vertices_in, v.len());
    assert_eq!(rep.triangles_in, t.len());
    assert_eq!(rep.vertices_out, obj.vertices().len());
    assert_eq!(rep.triangles_out, obj.triangles().len());
    assert!(rep.triangles_out > 0 && rep.triangles_out <= t.len());
    assert_eq!(
        rep.triangles_in - rep.triangles_out,
        rep.dropped_repeated_index_triangles + rep.dropped_zero_area_triangles,
        "{rep:?}"
    );
    assert_eq!(
        obj.is_watertight(),
        rep.boundary_edges == 0 && rep.non_manifold_edges == 0
    );
    let nv = obj.vertices().len();
    assert!(obj.triangles().iter().flatten().all(|&i| (i as usize) < nv));
    // The hull must contain the mesh: its support value bounds every vertex's (the
    // simulator's gap lower bounds rest on it), to HULL_SLACK_M plus rounding.
    if let Some(h) = obj.convex_hull() {
        let slack = pfc_rs::object::HULL_SLACK_M + 1e-12 * (r + cog.coords.norm());
        for _ in 0..4 {
            let d = nalgebra::Vector3::from(g.unit3());
            let s = h.support(&d) as usize;
            assert!(s < h.points().len());
            let best = obj
                .vertices()
                .iter()
                .map(|p| p.coords.dot(&d))
                .fold(f64::NEG_INFINITY, f64::max);
            let got = h.points()[s].coords.dot(&d);
            assert!(
                got >= best - slack,
                "hull support {got} < vertex max {best} along {d:?}: {v:?} {t:?}"
            );
        }
    }
}
