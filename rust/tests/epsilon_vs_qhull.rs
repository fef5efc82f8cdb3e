//! Epsilon against qhull (the C library GraspIt! uses, through the `qhull` crate): an
//! independent full-hull reference inside `cargo test`.

use pfc_rs::quality::{self, synthetic, QualityOptions};

fn qhull_epsilon(w: &[[f64; 6]]) -> Option<f64> {
    let qh = qhull::Qh::builder()
        .compute(true)
        .triangulate(true)
        .build_from_iter(w.iter().copied())
        .ok()?;
    Some(
        qh.facets()
            .map(|f| -f.offset())
            .fold(f64::INFINITY, f64::min),
    )
}

#[test]
fn matches_qhull_on_synthetic_barrett_grasps() {
    let mut checked = 0;
    for contacts in 3..=8 {
        for (i, w) in synthetic::wrench_sets(60, contacts, 2.0, 8, 17 + contacts as u64)
            .iter()
            .enumerate()
        {
            let Some(reference) = qhull_epsilon(w) else {
                continue;
            };
            let q = quality::grasp_quality(w, &QualityOptions::default()).unwrap();
            if reference > 1e-9 {
                assert!(
                    (q.epsilon - reference).abs() <= 1e-9,
                    "{contacts} contacts, set {i}: {} vs qhull {reference}",
                    q.epsilon
                );
                checked += 1;
            } else {
                assert!(!q.force_closure, "qhull says the origin is outside: {q:?}");
            }
        }
    }
    assert!(checked > 200, "only {checked} force-closure sets");
}

/// Contacts on a sphere, normals and torque origin at its centre (a simulated ball grasp):
/// many facets at nearly one distance, the case where the polytope builds most of the hull.
#[test]
fn matches_qhull_on_near_spherical_sets() {
    use pfc_rs::quality::contact_wrenches;
    let mut checked = 0;
    for contacts in [4usize, 6, 8, 12] {
        for seed in 0..25u64 {
            let (c, scale) = synthetic::ellipsoid_contacts(contacts, [0.04; 3], 900 + seed);
            let w = contact_wrenches(&c, 2.0, 8, &scale).unwrap();
            let Some(reference) = qhull_epsilon(&w) else {
                continue;
            };
            let q = quality::grasp_quality(&w, &QualityOptions::default()).unwrap();
            if reference > 1e-9 {
                assert!(
                    (q.epsilon - reference).abs() <= 1e-9,
                    "{contacts} contacts, seed {seed}: {} vs qhull {reference}",
                    q.epsilon
                );
                assert_eq!(
                    quality::force_closure(&w, 0.001).unwrap(),
                    reference > 0.001
                );
                checked += 1;
            } else {
                assert!(!q.force_closure, "qhull says the origin is outside: {q:?}");
            }
        }
    }
    assert!(checked > 60, "only {checked} force-closure sets");
}
