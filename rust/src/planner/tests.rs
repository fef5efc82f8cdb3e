use super::*;
use crate::hand::barrett_bh8_280;
use crate::object::test_meshes as shapes;
use nalgebra::{Translation3, UnitQuaternion, Vector3};

fn ball(r: f64) -> GraspObject {
    let (v, t) = shapes::icosphere([0.0, 0.0, 0.0], r, 3);
    GraspObject::new(v, t).unwrap()
}

fn short(seed: u64, runs: usize) -> PlannerOptions {
    // A short run: the schedule's first 2,000 steps.
    PlannerOptions {
        max_steps: AnnealParams::DEFAULT.k0 + 2_000,
        runs,
        seed,
        ..Default::default()
    }
}

/// A palm facing a large box face at a known gap: the palm's four virtual contacts measure
/// that gap, aligned (cos 1), and their factor and the contact energy follow the formulas.
#[test]
fn planner_energy_at_a_known_distance() {
    let h = barrett_bh8_280();
    // A post whose top face (z = 0) lies under the palm face only; the open fingers reach
    // past its sides (|y| > 37 mm), so nothing touches.
    let (v, t) = shapes::cuboid([0.0, 0.0, -0.1], [0.022, 0.03, 0.1]);
    let obj = GraspObject::new(v, t).unwrap();
    // Palm at z = 20 mm above the face (face at z = 0), facing down (-z): turned pi about x.
    let palm = Isometry3::from_parts(
        Translation3::new(0.0, 0.0, 0.02),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
    );
    let dofs = [0.0, 0.0, 0.0, 0.0];
    let terms = energy::analyze(&h, &obj, &palm, &dofs, None).expect("legal: nothing touches");
    let palm_terms: Vec<_> = h
        .virtual_contacts()
        .iter()
        .zip(&terms.contacts)
        .filter(|(vc, _)| vc.link == 0)
        .map(|(_, t)| *t)
        .collect();
    assert_eq!(palm_terms.len(), 4);
    for t in &palm_terms {
        assert!((t.distance_mm - 20.0).abs() < 1e-9, "{}", t.distance_mm);
        assert!((t.cos_theta - 1.0).abs() < 1e-12);
        assert!((t.factor - ((3.14f64 * 20.0 / 50.0).cos() + 1.0)).abs() < 1e-12);
    }
    let expect: f64 = terms
        .contacts
        .iter()
        .map(|t| t.distance_mm + 50.0 * (1.0 - t.cos_theta))
        .sum::<f64>()
        / 19.0;
    assert!((terms.contact_energy - expect).abs() < 1e-9);
    // The fingers' contacts are farther than 50 mm or face away: only the palm's count.
    assert_eq!(terms.marked, 4);
    // Pushed 5 mm into the box: illegal.
    let inside = Isometry3::from_parts(Translation3::new(0.0, 0.0, -0.005), palm.rotation);
    assert!(energy::analyze(&h, &obj, &inside, &dofs, None).is_none());
}

#[test]
fn planner_is_deterministic_for_any_thread_count() {
    let h = barrett_bh8_280();
    let obj = ball(0.04);
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| plan(&h, &obj, &short(5, 3)).unwrap())
    };
    let (a, sa) = run(1);
    let (b, sb) = run(3);
    assert_eq!(sa, sb);
    assert_eq!(a, b);
    assert!(!a.is_empty());
    assert!(a.iter().all(|s| s.run < 3 && s.energy < 1e5));
    // Another seed searches differently.
    let (c, _) = plan(&h, &obj, &short(6, 3)).unwrap();
    assert_ne!(a, c);
}

#[test]
fn planner_finds_force_closure_on_a_ball_and_a_box() {
    let h = barrett_bh8_280();
    let (v, t) = shapes::cuboid([0.0, 0.0, 0.0], [0.03, 0.03, 0.05]);
    for obj in [ball(0.045), GraspObject::new(v, t).unwrap()] {
        let (sols, stats) = plan(&h, &obj, &short(1, 2)).unwrap();
        assert!(stats.legal > 0 && stats.steps > 0);
        let approach = search::approach_frame(&h);
        for s in &sols {
            let poses = h.link_poses(&s.dofs).unwrap();
            assert!(
                !energy::hand_collides(&h, &obj, &s.palm_pose, &poses),
                "pre-grasps are legal"
            );
            assert_eq!(s.palm_pose, s.state.palm_pose(&approach));
        }
        let finals = final_grasps(&h, &obj, &sols, &SimOptions::default(), None);
        let fc = finals.iter().filter(|r| r.force_closure).count();
        assert!(fc >= 1, "no force-closure final grasp among {}", sols.len());
        // The final grasp starts at the pre-grasp: the palm does not move.
        for (s, r) in sols.iter().zip(&finals) {
            assert_eq!(r.palm_pose, s.palm_pose);
            assert!(!r.phase2b_ran);
        }
    }
}

#[test]
fn planner_rejects_hands_without_eigengrasps() {
    let h = barrett_bh8_280();
    let bare = HandModel::new(
        "bare",
        h.palm().clone(),
        h.chains().to_vec(),
        h.dofs().to_vec(),
        h.approach(),
        2.0,
    )
    .unwrap();
    assert_eq!(
        plan(&bare, &ball(0.04), &short(0, 1)).unwrap_err(),
        PlanError::NoEigengrasps
    );
    assert!(matches!(
        plan(
            &h,
            &ball(0.04),
            &PlannerOptions {
                runs: 0,
                ..Default::default()
            }
        ),
        Err(PlanError::BadOptions(_))
    ));
}

/// On a table (a flat box resting on its large face, up = +z), every pre-grasp keeps the hand
/// above the table, the final grasps close on it, and their contacts are on the object only.
#[test]
fn planner_on_a_table_keeps_the_hand_above_it() {
    let h = barrett_bh8_280();
    let (v, t) = shapes::cuboid([0.0, 0.0, 0.0], [0.03, 0.04, 0.025]);
    let obj = GraspObject::new(v, t).unwrap();
    let up = Vector3::z();
    let table = crate::pipeline::SupportPlane::under(&obj, &up).unwrap();
    let opts = PlannerOptions {
        support_up: Some(up),
        ..short(2, 2)
    };
    let (sols, stats) = plan(&h, &obj, &opts).unwrap();
    assert!(stats.legal > 0 && !sols.is_empty());
    let (free, _) = plan(&h, &obj, &short(2, 2)).unwrap();
    assert_ne!(free, sols, "the table changes the search");
    for s in &sols {
        let poses = h.link_poses(&s.dofs).unwrap();
        assert!(table.hand_clearance(&h, &s.palm_pose, &poses) >= 0.0);
        assert!(energy::analyze(&h, &obj, &s.palm_pose, &s.dofs, Some(&table)).is_some());
    }
    let finals = final_grasps(&h, &obj, &sols, &SimOptions::default(), Some(up));
    assert!(finals
        .iter()
        .any(|r| r.status == crate::pipeline::SimStatus::Ok));
    for r in finals
        .iter()
        .filter(|r| r.status == crate::pipeline::SimStatus::Ok)
    {
        let poses = h.link_poses_from_joints(&r.joints).unwrap();
        // Closed on the table: at most the cast's stopping gap into it, never through.
        assert!(table.hand_clearance(&h, &r.palm_pose, &poses) > -1e-6);
        // Contacts are on the object (its box), none on the table beyond it.
        assert!(r.contacts.iter().all(|c| c.point.x.abs() < 0.0301
            && c.point.y.abs() < 0.0401
            && c.point.z.abs() < 0.0251));
    }
    // A state below the table is illegal even when it clears the object.
    let under = Isometry3::from_parts(
        Translation3::new(0.0, 0.0, -0.3),
        UnitQuaternion::identity(),
    );
    assert!(energy::analyze(&h, &obj, &under, &[0.0; 4], None).is_some());
    assert!(energy::analyze(&h, &obj, &under, &[0.0; 4], Some(&table)).is_none());
    let bad = PlannerOptions {
        support_up: Some(Vector3::zeros()),
        ..short(2, 1)
    };
    assert!(matches!(
        plan(&h, &obj, &bad),
        Err(PlanError::BadOptions(_))
    ));
}
