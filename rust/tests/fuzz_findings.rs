//! One readable test per bug the fuzzing campaign found (RELIABILITY.md); each failed
//! before its fix. The raw reproducers are also replayed by `fuzz_corpus.rs`.

use pfc_rs::grid::{ErrorModel, GridAxis};
use pfc_rs::object::{GraspObject, ObjectOptions};
use pfc_rs::quality::{
    self, epsilon::exact_cone_quality, Contact, QualityOptions, QualityStatus, TorqueScale, Wrench,
};

/// conv{+-s e_k}: force closure with epsilon s / sqrt(6).
fn cross_polytope(s: f64) -> Vec<Wrench> {
    (0..12)
        .map(|i| {
            let mut w = [0.0; 6];
            w[i / 2] = if i % 2 == 0 { s } else { -s };
            w
        })
        .collect()
}

#[test]
fn wrench_sets_below_the_magnitude_limit_are_refused() {
    // |w|^2 flushed to 0, so the set passed as all-zero: epsilon 0, "lower_dimensional".
    assert!(quality::grasp_quality(&cross_polytope(1e-170), &QualityOptions::default()).is_err());
    assert!(quality::force_closure(&cross_polytope(1e-170), 0.0).is_err());
    let q = quality::grasp_quality(&cross_polytope(1e-90), &QualityOptions::default()).unwrap();
    assert_eq!(q.status, QualityStatus::ForceClosure);
}

#[test]
fn max_iterations_beyond_u32_does_not_wrap_to_zero() {
    // `max_iterations as u32` made 2^32 iterations zero: epsilon = +inf.
    let mut opts = QualityOptions::default();
    opts.tolerances.max_iterations = 1 << 32;
    let q = quality::grasp_quality(&cross_polytope(1.0), &opts).unwrap();
    assert!((q.epsilon - 1.0 / 6f64.sqrt()).abs() < 1e-12, "{q:?}");
}

#[test]
fn huge_normals_are_normalised_and_overflowing_torques_refused() {
    let scale = TorqueScale {
        center: [0.0; 3],
        radius_m: 0.05,
    };
    // |n|^2 overflowed to inf, n / inf = 0, and the wrenches were NaN.
    let c = Contact {
        point: [0.05, 0.0, 0.0],
        normal: [-1e200, 1e190, 0.0],
    };
    let w = quality::contact_wrenches(&[c], 1.0, 8, &scale).unwrap();
    assert!(w.iter().flatten().all(|v| v.is_finite()));
    // (p - c) x f / r overflows: an error, not inf wrenches.
    let c = Contact {
        point: [1e300, 1e300, 0.0],
        normal: [0.0, 0.0, 1.0],
    };
    let tiny = TorqueScale {
        center: [-1e300, 0.0, 0.0],
        radius_m: 1e-10,
    };
    assert!(quality::contact_wrenches(&[c], 1.0, 8, &tiny).is_err());
    assert!(exact_cone_quality(&[c], 1.0, &tiny, &QualityOptions::default()).is_err());
}

#[test]
fn exact_cones_stay_finite_for_tiny_mu_with_a_tiny_radius() {
    // Tangential columns ~1e298 (radius 1e-300) squared to inf inside the disc support,
    // though mu = 1e-300 times them is ordinary: epsilon came out +inf.
    let s = 0.5773502691896258;
    let c = |p: [f64; 3], n: [f64; 3]| Contact {
        point: p,
        normal: n,
    };
    let cs = [
        c([-0.05, -0.05, -0.05], [s, s, s]),
        c(
            [0.0, -0.05, 0.05],
            [0.0, 0.7071067811865475, -0.7071067811865475],
        ),
        c([-0.05, 0.05, -0.05], [s, -s, s]),
        c([0.05, -0.05, -0.05], [-s, s, s]),
        c([-0.05, 0.05, 0.05], [s, -s, -s]),
    ];
    let q = exact_cone_quality(
        &cs,
        1e-300,
        &TorqueScale {
            center: [0.0; 3],
            radius_m: 1e-300,
        },
        &QualityOptions::default(),
    )
    .unwrap();
    assert!(
        q.epsilon.is_finite() && q.lower.is_finite() && q.upper.is_finite(),
        "{q:?}"
    );
}

#[test]
fn exact_cones_with_overflowing_seeds_are_refused_not_looped_on() {
    // mu 1e300 x torques 1e298: inf and NaN seeds, whose NaN norms f64::max skipped (scale
    // 0, accepted), then Wolfe's minor cycles never ended on NaN weights.
    let c = Contact {
        point: [0.05, -0.05, -0.05],
        normal: [-0.5773502691896258, 0.5773502691896258, 0.5773502691896258],
    };
    let r = exact_cone_quality(
        &[c],
        1e300,
        &TorqueScale {
            center: [0.0; 3],
            radius_m: 1e-300,
        },
        &QualityOptions::default(),
    );
    assert!(r.is_err(), "{r:?}");
}

#[test]
fn exact_cones_with_a_large_mu_stop_at_the_facet_budget() {
    // 3 contacts, mu 4.86: 1.4 M facets and 3 s (release) before; now a certified bracket.
    let c = |p: [f64; 3], n: [f64; 3]| Contact {
        point: p,
        normal: n,
    };
    let cs = [
        c([-0.05, 0.0, 0.0], [1.0, 0.0, 0.0]),
        c([0.0, 0.0, 0.05], [0.0, 0.0, -1.0]),
        c([0.05, 0.0, 0.0], [-1.0, 0.0, 0.0]),
    ];
    let q = exact_cone_quality(
        &cs,
        4.858992034536552,
        &TorqueScale {
            center: [0.0; 3],
            radius_m: 0.05,
        },
        &QualityOptions::default(),
    )
    .unwrap();
    assert!(q.facets as usize <= (1 << 18) + 64, "{q:?}");
    assert!(
        q.force_closure && q.lower > 2.06 && q.upper < 2.07 && q.lower <= q.upper,
        "{q:?}"
    );
}

#[test]
fn grid_axes_of_more_than_2_pow_53_steps_are_refused() {
    // hi - lo + 1 overflowed i64 (a panic in debug, a wrapped length in release).
    let m = ErrorModel {
        x_mm: GridAxis {
            min: -1e300,
            max: 1e300,
            step: 1e-300,
        },
        ..Default::default()
    };
    assert!(m.validate().is_err());
    assert_eq!(m.x_mm.len(), usize::MAX); // saturated, no panic
    let m = ErrorModel {
        x_mm: GridAxis {
            min: 1e300,
            max: 1e300,
            step: 1.0,
        },
        ..Default::default()
    };
    assert!(
        m.validate().is_err(),
        "indices beyond i64 gave value 9.2e18 outside [min, max]"
    );
}

#[test]
fn merging_with_a_tiny_tolerance_far_from_the_origin_does_not_overflow() {
    // (c / tol).floor() as i64 saturates; the neighbour cell c + 1 then overflowed.
    let (v, t) = (
        vec![
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [1.0, 0.0, 1.0],
            [2.0, 1.0, 1.0],
        ],
        vec![[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]],
    );
    let opts = ObjectOptions {
        merge_tolerance_m: 1e-300,
        ..Default::default()
    };
    let o = GraspObject::with_options(v, t, &opts).unwrap();
    assert_eq!(o.repair_report().merged_vertices, 0);
}

#[test]
fn a_cog_override_too_far_for_f64_is_refused() {
    let (v, t) = (
        vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        ],
        vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
    );
    let opts = ObjectOptions {
        cog_override: Some([1e300, -1e300, 1e300]),
        ..Default::default()
    };
    assert!(
        GraspObject::with_options(v, t, &opts).is_err(),
        "max radius was +inf"
    );
}

#[test]
fn nearly_flat_objects_get_no_hull_whose_support_could_miss() {
    // A 60 x 60 um plate 0.6 nm thick with one corner vertex merged away: parry's hull
    // passed the 64-direction check but hill climbing along -(1,1,1) missed by the width.
    let v = vec![
        [3e-8, -3e-8, 3e-13],
        [3e-8, -3e-8, -3e-13],
        [-3e-8, 3e-8, -3e-13],
        [3e-8, 3e-8, -3e-13],
        [-3e-8, -3e-8, 3e-13],
        [3e-8, -3e-8, 3e-13],
        [-3e-8, 3e-8, 3e-13],
        [3e-8, 3e-8, 3e-13],
    ];
    let t = vec![
        [0, 2, 3],
        [0, 3, 1],
        [4, 5, 7],
        [4, 7, 6],
        [0, 1, 5],
        [0, 5, 4],
        [2, 6, 7],
        [2, 7, 3],
        [0, 4, 6],
        [0, 6, 2],
        [1, 3, 7],
        [1, 7, 5],
    ];
    let o = GraspObject::new(v, t).unwrap();
    if let Some(h) = o.convex_hull() {
        let d = -nalgebra::Vector3::new(1.0, 1.0, 1.0).normalize();
        let best = o
            .vertices()
            .iter()
            .map(|p| p.coords.dot(&d))
            .fold(f64::NEG_INFINITY, f64::max);
        assert!(
            h.points()[h.support(&d) as usize].coords.dot(&d)
                >= best - pfc_rs::object::HULL_SLACK_M
        );
    }
}

/// A palm-only hand (4 x 4 x 2 cm box, approach +z) beside a wall 60 um off its -x face
/// (just above the [25, 50] um stop window), `length_m` long along the approach, ending at a
/// plate across the path at z = 0; the pre-grasp pose is 5 cm past the plate. An open mesh
/// (two quads), like the fuzzer's open box.
fn palm_along_a_wall(
    length_m: f64,
) -> (
    pfc_rs::hand::HandModel,
    GraspObject,
    pfc_rs::pipeline::Grasp,
) {
    use nalgebra::{Isometry3, Vector3};
    use pfc_rs::hand::{HandModel, Link, LinkShape};
    let palm = Link::new(
        "palm",
        vec![(
            Isometry3::identity(),
            LinkShape::Box {
                half_extents: Vector3::new(0.02, 0.02, 0.01),
            },
        )],
    )
    .unwrap();
    let hand = HandModel::new("palm only", palm, vec![], vec![], Vector3::z(), 1.0).unwrap();
    let x = -0.02 - 60e-6;
    let v = vec![
        [x, -0.1, -length_m],
        [x, 0.1, -length_m],
        [x, 0.1, 0.0],
        [x, -0.1, 0.0], // wall
        [-0.03, -0.1, 0.0],
        [0.1, -0.1, 0.0],
        [0.1, 0.1, 0.0],
        [-0.03, 0.1, 0.0], // plate
    ];
    let t = vec![[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]];
    let obj = GraspObject::new(v, t).unwrap();
    let grasp = pfc_rs::pipeline::Grasp {
        pregrasp_pose: Isometry3::translation(0.0, 0.0, 0.05),
        pregrasp_dofs: vec![],
        final_dofs: None,
        planned_contacts: vec![],
    };
    (hand, obj, grasp)
}

#[test]
fn a_long_slide_along_a_wall_reaches_the_contact_ahead() {
    // Conservative advancement steps by the excess gap (35-63 um here), so 5 m along the wall
    // took ~10^5 steps: the cast budget (50 casts of 1000 queries) ran out 3 m along, and
    // phase 1b then put the hand at its pre-grasp pose, through the plate. (The fuzzer's
    // case: a palm 5 cm inside a 700 km open box, seconds per simulation.)
    use pfc_rs::pipeline::{simulate, ErrorFrame, Perturbation, SimOptions, SimStatus};
    let (hand, obj, grasp) = palm_along_a_wall(5.0);
    let pert = Perturbation::new(
        ErrorFrame::new(nalgebra::Vector3::z(), nalgebra::Point3::origin()).unwrap(),
        0.0,
        0.0,
        0.0,
    );
    let r = simulate(&hand, &obj, &grasp, &pert, &SimOptions::default());
    assert_eq!(r.status, SimStatus::Ok, "{}", r.message);
    assert_eq!(r.approach_contact_link, Some(0));
    // Stopped with the palm's front face 25-50 um short of the plate (the geometry's own
    // answer), still 60 um from the wall.
    let p = r.palm_pose.translation.vector;
    let front_gap = -(p.z + 0.01);
    assert!(
        (25e-6 - 1e-9..=50e-6 + 1e-9).contains(&front_gap),
        "front gap {front_gap} (palm at {p:?})"
    );
    assert!(
        p.x.abs() < 1e-12 && p.y.abs() < 1e-12 && r.palm_pose.rotation.angle() < 1e-12,
        "{p:?}"
    );
    assert!(
        (r.pregrasp_shortfall_m - (0.06 + front_gap)).abs() < 1e-9,
        "{}",
        r.pregrasp_shortfall_m
    );
    assert!(
        r.contacts
            .iter()
            .any(|c| (c.normal.z - 1.0).abs() < 1e-9 && c.point.z.abs() < 1e-12),
        "{:?}",
        r.contacts
    );
    assert!(
        r.contacts.iter().all(|c| c.gap_m >= 25e-6 - 1e-9),
        "{:?}",
        r.contacts
    );
}

#[test]
fn a_motion_out_of_cast_budget_is_a_status_not_a_jump() {
    // Phase 1b out of resumes (here casts of 1 query each) ended "without contact", and the
    // hand was put at its pre-grasp pose: 5 cm through the plate, status ok.
    use pfc_rs::pipeline::{simulate, ErrorFrame, Perturbation, SimOptions, SimStatus};
    let (hand, obj, grasp) = palm_along_a_wall(0.5);
    let pert = Perturbation::new(
        ErrorFrame::new(nalgebra::Vector3::z(), nalgebra::Point3::origin()).unwrap(),
        0.0,
        0.0,
        0.0,
    );
    let opts = SimOptions {
        max_cast_iterations: 1,
        ..SimOptions::default()
    };
    let r = simulate(&hand, &obj, &grasp, &pert, &opts);
    // Since translations end in one time-of-impact query (issue 14), one query can resolve
    // this approach; either way the palm never ends through the plate with status ok.
    match r.status {
        SimStatus::Ok => {
            assert!(r.palm_pose.translation.vector.z < -0.01 && r.approach_contact_link == Some(0))
        }
        SimStatus::CollisionFailed => {
            assert!(
                r.message.contains("not resolved") && r.message.contains("phase 1b"),
                "{}",
                r.message
            )
        }
        s => panic!("status {s:?}: {}", r.message),
    }
    // With the default budget the same approach stops at the plate.
    let r = simulate(&hand, &obj, &grasp, &pert, &SimOptions::default());
    assert_eq!(
        (r.status, r.approach_contact_link),
        (SimStatus::Ok, Some(0)),
        "{}",
        r.message
    );
    assert!(r.palm_pose.translation.vector.z < -0.01);
}

#[test]
fn contact_thresholds_below_the_gap_accuracy_are_refused() {
    // The stop window [T/4, T/2] narrower than the casts' 2 um gap accuracy (T < 8 um; a
    // 5e-324 m threshold underflows it to [0, 0]) left gaps just above the window with a
    // lower bound below the target: negative (backward) steps, and a panic inside parry.
    use pfc_rs::pipeline::{
        simulate, ErrorFrame, Perturbation, SimOptions, SimStatus, MIN_CONTACT_THRESHOLD_M,
    };
    let (hand, obj, grasp) = palm_along_a_wall(0.5);
    let pert = Perturbation::new(
        ErrorFrame::new(nalgebra::Vector3::z(), nalgebra::Point3::origin()).unwrap(),
        0.0,
        0.0,
        0.0,
    );
    for t in [5e-324, 1e-9, 7.9e-6] {
        let r = simulate(
            &hand,
            &obj,
            &grasp,
            &pert,
            &SimOptions {
                threshold_m: t,
                ..SimOptions::default()
            },
        );
        assert_eq!(
            r.status,
            SimStatus::InvalidInput,
            "threshold {t}: {}",
            r.message
        );
        assert!(r.message.contains("threshold_m"), "{}", r.message);
    }
    assert_eq!(MIN_CONTACT_THRESHOLD_M, 8e-6);
    let r = simulate(
        &hand,
        &obj,
        &grasp,
        &pert,
        &SimOptions {
            threshold_m: MIN_CONTACT_THRESHOLD_M,
            ..SimOptions::default()
        },
    );
    assert_eq!(
        (r.status, r.approach_contact_link),
        (SimStatus::Ok, Some(0)),
        "{}",
        r.message
    );
    let front_gap = -(r.palm_pose.translation.vector.z + 0.01);
    assert!(
        (2e-6 - 1e-9..=4e-6 + 1e-9).contains(&front_gap),
        "front gap {front_gap}"
    );
}

#[test]
fn poses_and_thresholds_beyond_1e100_m_are_refused() {
    // A palm pose at 1e300 m was valid input: the final penetration check's point query
    // squared 1e300 and parry panicked (the core's last-resort catch: "internal panic").
    use pfc_rs::hand::barrett_bh8_280;
    use pfc_rs::pipeline::grasp::MAX_COORDINATE_M;
    use pfc_rs::pipeline::{simulate, ErrorFrame, Grasp, Perturbation, SimOptions, SimStatus};
    let s = 0.015;
    let v: Vec<[f64; 3]> = (0..8)
        .map(|i| {
            [
                if i & 1 != 0 { s } else { -s },
                if i & 2 != 0 { s } else { -s },
                if i & 4 != 0 { s } else { -s },
            ]
        })
        .collect();
    let t = vec![
        [0, 2, 3],
        [0, 3, 1],
        [4, 5, 7],
        [4, 7, 6],
        [0, 1, 5],
        [0, 5, 4],
        [2, 6, 7],
        [2, 7, 3],
        [0, 4, 6],
        [0, 6, 2],
        [1, 3, 7],
        [1, 7, 5],
    ];
    let cube = GraspObject::new(v, t).unwrap();
    assert!(cube.is_watertight());
    let hand = barrett_bh8_280();
    let pert = Perturbation::new(
        ErrorFrame::new(nalgebra::Vector3::z(), nalgebra::Point3::origin()).unwrap(),
        0.0,
        0.0,
        0.0,
    );
    let opts = SimOptions {
        check_penetration: true,
        ..SimOptions::default()
    };
    let at = |x: f64| Grasp {
        pregrasp_pose: nalgebra::Isometry3::translation(x, 0.0, 0.1),
        pregrasp_dofs: vec![0.0; 4],
        final_dofs: None,
        planned_contacts: vec![],
    };
    for x in [1e300, -2e100] {
        let r = simulate(&hand, &cube, &at(x), &pert, &opts);
        assert_eq!(r.status, SimStatus::InvalidInput, "{}", r.message);
        assert!(r.message.contains("beyond"), "{}", r.message);
    }
    let r = simulate(&hand, &cube, &at(MAX_COORDINATE_M), &pert, &opts);
    assert!(
        !r.message.contains("panic") && r.status != SimStatus::InvalidInput,
        "{:?} {}",
        r.status,
        r.message
    );
    let r = simulate(
        &hand,
        &cube,
        &at(0.0),
        &pert,
        &SimOptions {
            threshold_m: 1e300,
            ..opts
        },
    );
    assert_eq!(r.status, SimStatus::InvalidInput, "{}", r.message);
    let far = Perturbation::new(pert.frame, 1e300, 0.0, 0.0);
    assert_eq!(
        simulate(&hand, &cube, &at(0.0), &far, &opts).status,
        SimStatus::InvalidInput
    );
}

#[test]
fn vertices_beyond_1e50_m_are_refused_and_areas_below_stay_finite() {
    // The fuzzer's mesh mixed 1e-9 m and 2.6e93 m coordinates: |cross|^2 overflowed, so the
    // surface area (and the CoG it weights) came out +inf for an accepted object.
    let t = vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]];
    let tet = |s: f64| vec![[0.0, 0.0, 0.0], [s, 0.0, 0.0], [0.0, s, 0.0], [0.0, 0.0, s]];
    let err = GraspObject::new(tet(2.6e93), t.clone()).unwrap_err();
    assert!(err.to_string().contains("limit"), "{err}");
    let o = GraspObject::new(tet(0.99 * pfc_rs::object::MAX_VERTEX_COORDINATE_M), t).unwrap();
    let s = 0.99e50_f64;
    let exact = 0.5 * s * s * (3.0 + 3f64.sqrt());
    assert!(o.surface_area_m2().is_finite());
    assert!((o.surface_area_m2() - exact).abs() <= 1e-12 * exact);
    assert!(o.center_of_gravity().coords.iter().all(|c| c.is_finite()));
}
