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

/// Sets whose origin lies outside the hull, where the search's upper bound turns negative
/// (RELIABILITY.md, finding 20): qhull says outside, so epsilon must be negative and neither
/// test may report force closure. Two fuzz findings, then synthetic grasps pushed off the
/// origin by a quarter to four times their own epsilon in random directions.
#[test]
fn origin_outside_sets_are_never_force_closure() {
    use pfc_rs::quality::{contact_wrenches, Contact, TorqueScale};
    let check = |w: &[[f64; 6]], what: &str| -> bool {
        let Some(reference) = qhull_epsilon(w) else {
            return false;
        };
        let scale = w
            .iter()
            .map(|x| x.iter().map(|v| v * v).sum::<f64>().sqrt())
            .fold(0.0, f64::max);
        if reference >= -1e-9 * scale {
            return false;
        }
        let q = quality::grasp_quality(w, &QualityOptions::default()).unwrap();
        assert!(
            !q.force_closure && q.epsilon < 0.0,
            "{what}: qhull {reference}, got {q:?}"
        );
        // -distance <= the nearest facet plane's signed offset (qhull's min over facets).
        assert!(
            q.epsilon <= reference + 1e-9 * scale,
            "{what}: {} vs qhull {reference}",
            q.epsilon
        );
        assert!(!quality::force_closure(w, 0.001).unwrap(), "{what}: fc");
        assert!(!quality::force_closure(w, 0.0).unwrap(), "{what}: fc at 0");
        true
    };
    // Three cube-corner contacts whose cones just fail to positively span the forces
    // (linearised, 8 edges, mu 2): epsilon -0.348 by qhull, force closure 0.0212 before the fix.
    let n = |x: f64, y: f64, z: f64| [x, y, z];
    let corner = n(
        -0.5773502691896258,
        -0.5773502691896258,
        -0.5773502691896258,
    );
    let mut contacts = vec![
        ([0.05, -0.05, -0.05], corner),
        (
            [-0.05, -0.05, -0.05],
            n(
                -0.6481350123004975,
                -0.3998024658008849,
                -0.6481350123004975,
            ),
        ),
    ];
    contacts.extend(std::iter::repeat(([-0.05, -0.05, -0.05], corner)).take(4));
    contacts.push((
        [-0.05, 0.05, -0.05],
        n(
            -0.5042506548882499,
            -0.2059332871789948,
            -0.8386434035252556,
        ),
    ));
    let contacts: Vec<Contact> = contacts
        .into_iter()
        .map(|(point, normal)| Contact { point, normal })
        .collect();
    let unit = TorqueScale {
        center: [0.0; 3],
        radius_m: 1.0,
    };
    let w = contact_wrenches(&contacts, 2.0, 8, &unit).unwrap();
    assert!(check(&w, "cube corners"));
    // 16 wrenches of norm ~1e44 (epsilon 1.4e42 before the fix, qhull -7.8e43).
    let w: Vec<[f64; 6]> = vec![
        [
            1.2615206524315476e+44,
            -1.78405961588245e+43,
            -1.2615206524315476e+44,
            1.171188974648572e+43,
            0.0,
            1.171188974648572e+43,
        ],
        [
            1.1353685871883929e+44,
            -1.0924214490392494e+27,
            -1.3876727176747023e+44,
            7.171464145000222e+26,
            -1.65631133204985e+43,
            7.171464145000222e+26,
        ],
        [
            1.2615206524315476e+44,
            1.78405961588245e+43,
            -1.2615206524315476e+44,
            -1.171188974648572e+43,
            -2.0283963711863376e+27,
            -1.171188974648572e+43,
        ],
        [
            1.3876727176747023e+44,
            3.277264347117748e+27,
            -1.1353685871883929e+44,
            -2.1514392435000667e+27,
            1.65631133204985e+43,
            -2.1514392435000667e+27,
        ],
        [
            1.030027299480073e+44,
            9.038752342369182e+43,
            -1.1561793647232276e+44,
            6.070016385089478e+42,
            -3.035008192544739e+42,
            3.035008192544739e+42,
        ],
        [
            8.843594418261476e+43,
            1.1028612283070355e+44,
            -1.1028612283070355e+44,
            3.716813068385909e+26,
            -5.256788390875275e+42,
            -5.256788390875275e+42,
        ],
        [
            1.030027299480073e+44,
            1.1561793647232276e+44,
            -9.038752342369182e+43,
            -6.070016385089478e+42,
            3.0350081925447385e+42,
            -3.03500819254474e+42,
        ],
        [
            1.1756951571339981e+44,
            9.571933706531103e+43,
            -9.571933706531103e+43,
            -1.1150439205157725e+27,
            5.2567883908752754e+42,
            5.256788390875274e+42,
        ],
        [
            1.030027299480073e+44,
            9.038752342369182e+43,
            -1.1561793647232276e+44,
            1.45212659517753e+43,
            -7.26063297588765e+42,
            7.26063297588765e+42,
        ],
        [
            8.843594418261476e+43,
            1.1028612283070355e+44,
            -1.1028612283070355e+44,
            8.891710933704532e+26,
            -1.2575785209347426e+43,
            -1.2575785209347426e+43,
        ],
        [
            1.030027299480073e+44,
            1.1561793647232276e+44,
            -9.038752342369182e+43,
            -1.45212659517753e+43,
            7.260632975887649e+42,
            -7.260632975887652e+42,
        ],
        [
            1.1756951571339981e+44,
            9.571933706531103e+43,
            -9.571933706531103e+43,
            -2.6675132801113595e+27,
            1.257578520934743e+43,
            1.2575785209347424e+43,
        ],
        [
            9.65788126227499e+43,
            1.0428652060919139e+44,
            1.09287824450563e+44,
            -1.162949928018165e+41,
            4.0466112314874237e+43,
            -3.8511503406164957e+43,
        ],
        [
            8.157840593406105e+43,
            9.581072924947467e+43,
            1.2771938712454747e+44,
            4.971784246383024e+42,
            4.115921787756451e+43,
            -3.405187741321057e+43,
        ],
        [
            9.65788126227499e+43,
            7.574383985456526e+43,
            1.3069957030531642e+44,
            9.458381385795952e+42,
            4.468619108421499e+43,
            -3.2885976095605723e+43,
        ],
        [
            1.1157921931143875e+44,
            8.421963121428197e+43,
            1.1226800763133195e+44,
            4.370302146611111e+42,
            4.3993085521524725e+43,
            -3.734560208856011e+43,
        ],
    ];
    assert!(check(&w, "1e44 set"));
    // Synthetic grasps moved off the origin.
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut uniform = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut checked = 0;
    for contacts in 3..=6 {
        for w in synthetic::wrench_sets(40, contacts, 2.0, 8, 300 + contacts as u64) {
            let Some(eps) = qhull_epsilon(&w).filter(|e| *e > 1e-6) else {
                continue;
            };
            let d: [f64; 6] = std::array::from_fn(|_| uniform() - 0.5);
            let len = d.iter().map(|v| v * v).sum::<f64>().sqrt();
            let shift = eps * (0.25 + 3.75 * uniform()) / len;
            let moved: Vec<[f64; 6]> = w
                .iter()
                .map(|x| std::array::from_fn(|k| x[k] + shift * d[k]))
                .collect();
            if check(&moved, "shifted synthetic set") {
                checked += 1;
            }
        }
    }
    assert!(checked > 40, "only {checked} origin-outside sets");
}
