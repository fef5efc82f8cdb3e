//! Grid evaluation tests on small meshes and coarse grids (fast in debug builds).

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use std::f64::consts::PI;

use super::*;
use crate::hand::{barrett_bh8_280, HandModel};
use crate::object::test_meshes::cuboid;
use crate::object::GraspObject;
use crate::pipeline::{simulate, Grasp, SimOptions};

/// A 60 x 60 x 120 mm box (top face at z = 0) grasped from above: force closure unperturbed.
fn setup() -> (HandModel, GraspObject, Grasp) {
    let (v, t) = cuboid([0.0, 0.0, -0.06], [0.03, 0.03, 0.06]);
    let pose = Isometry3::from_parts(
        Translation3::new(0.0, 0.0, 0.05),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI),
    );
    let grasp = Grasp {
        pregrasp_pose: pose,
        pregrasp_dofs: vec![0.0; 4],
        final_dofs: None,
        planned_contacts: vec![],
    };
    (barrett_bh8_280(), GraspObject::new(v, t).unwrap(), grasp)
}

/// A coarse grid reaching far enough (+-40 mm, +-60 deg) that some poses fail.
fn coarse() -> ErrorModel {
    ErrorModel {
        x_mm: GridAxis::symmetric(40.0, 20.0),
        y_mm: GridAxis::symmetric(40.0, 20.0),
        theta_deg: GridAxis::symmetric(60.0, 30.0),
        sampling: Sampling::Grid,
    }
}

fn pool(n: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build()
        .unwrap()
}

fn bits(e: &GraspEvaluation) -> Vec<(u64, u64, u64, u64, bool, u32, u8)> {
    e.records
        .iter()
        .map(|r| {
            let p = r.pose;
            (
                p.dx_mm.to_bits(),
                p.dy_mm.to_bits(),
                p.dtheta_deg.to_bits(),
                r.epsilon.to_bits(),
                r.fc,
                r.n_contacts,
                status_code(r.status),
            )
        })
        .collect()
}

#[test]
fn grid_unperturbed_pose_equals_simulate() {
    let (hand, obj, grasp) = setup();
    let model = ErrorModel {
        x_mm: GridAxis::symmetric(5.0, 5.0),
        y_mm: GridAxis::symmetric(0.0, 1.0),
        theta_deg: GridAxis::symmetric(10.0, 10.0),
        sampling: Sampling::Grid,
    };
    for mode in [EvalMode::Epsilon, EvalMode::Fc] {
        let opts = EvalOptions {
            mode,
            ..Default::default()
        };
        let e = evaluate_grasp(&hand, &obj, &grasp, &model, &opts).unwrap();
        let z = e.records[model.zero_index().unwrap()];
        let r = simulate(
            &hand,
            &obj,
            &grasp,
            &PoseError::ZERO.perturbation(e.frame),
            &SimOptions::default(),
        );
        assert!(r.force_closure);
        assert_eq!(z.pose, PoseError::ZERO);
        assert_eq!(
            (z.fc, z.n_contacts as usize, z.status),
            (r.force_closure, r.contacts.len(), r.status)
        );
        if mode == EvalMode::Epsilon {
            assert_eq!(z.epsilon.to_bits(), r.epsilon.to_bits());
        } else {
            assert!(z.epsilon.is_nan());
        }
        assert_eq!(e.summary.planned_epsilon.to_bits(), r.epsilon.to_bits());
        assert_eq!(e.summary.planned_fc, r.force_closure);
    }
}

/// The same on two parallel cylinders meshed as full-length strips (their hull bridges the
/// gap, so the casts walk the mesh), whose walks take the split walk tree (built once, on
/// first use, by whichever thread comes first).
#[test]
fn grid_on_a_split_walk_tree_is_deterministic_across_thread_counts() {
    let hand = barrett_bh8_280();
    let model = ErrorModel {
        x_mm: GridAxis::symmetric(10.0, 10.0),
        y_mm: GridAxis::symmetric(10.0, 10.0),
        theta_deg: GridAxis::symmetric(20.0, 20.0),
        sampling: Sampling::Grid,
    };
    let grasp = Grasp {
        pregrasp_pose: Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 0.06),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI),
        ),
        pregrasp_dofs: vec![0.0; 4],
        final_dofs: None,
        planned_contacts: vec![],
    };
    for mode in [EvalMode::Fc, EvalMode::Epsilon] {
        let opts = EvalOptions {
            mode,
            ..Default::default()
        };
        let run = |threads: usize| {
            // (a fresh object each time: the tree is built inside the run)
            let (v, t) = crate::shapes::strip_cylinder(0.015, 0.2, 160, 4);
            let n = v.len() as u32;
            let shift = |dy: f64| v.iter().map(move |p| [p[0], p[1] + dy, p[2]]);
            let vs: Vec<[f64; 3]> = shift(-0.02).chain(shift(0.02)).collect();
            let ts: Vec<[u32; 3]> = t
                .iter()
                .copied()
                .chain(t.iter().map(|f| f.map(|i| i + n)))
                .collect();
            let obj = GraspObject::new(vs, ts).unwrap();
            let e = pool(threads).install(|| evaluate_grasp(&hand, &obj, &grasp, &model, &opts));
            assert!(obj.walk_tree_built() && obj.walk_tree().split());
            e.unwrap()
        };
        let (a, b) = (run(1), run(2));
        assert_eq!(bits(&a), bits(&b));
        assert_eq!(format!("{:?}", a.summary), format!("{:?}", b.summary));
        assert!(a.summary.p_fc > 0.0, "{:?}", a.summary);
    }
}

#[test]
fn grid_is_deterministic_across_thread_counts_and_pfc_is_mean_of_fc() {
    let (hand, obj, grasp) = setup();
    let model = coarse();
    for mode in [EvalMode::Fc, EvalMode::Epsilon] {
        let opts = EvalOptions {
            mode,
            ..Default::default()
        };
        let a = pool(1).install(|| evaluate_grasp(&hand, &obj, &grasp, &model, &opts).unwrap());
        let b = pool(2).install(|| evaluate_grasp(&hand, &obj, &grasp, &model, &opts).unwrap());
        assert_eq!(bits(&a), bits(&b));
        // Debug text is exact for f64 (shortest round-trip) and treats NaN as equal.
        assert_eq!(format!("{:?}", a.summary), format!("{:?}", b.summary));
        let s = &a.summary;
        assert_eq!(s.n_poses, model.len());
        let mean_fc =
            a.records.iter().map(|r| r.fc as u32 as f64).sum::<f64>() / a.records.len() as f64;
        assert_eq!(s.p_fc, mean_fc);
        assert!((0.0..=1.0).contains(&s.p_fc));
        assert!(
            s.p_fc > 0.0 && s.p_fc < 1.0,
            "coarse grid should mix outcomes: {s:?}"
        );
        assert_eq!(s.status_counts.iter().sum::<usize>(), model.len());
        if mode == EvalMode::Epsilon {
            assert!(s.n_epsilon > 0);
            let q = s.epsilon_quantiles;
            assert!(q.windows(2).all(|w| w[0] <= w[1]), "{q:?}");
            // fc agrees with epsilon > delta pose by pose.
            assert!(a
                .records
                .iter()
                .all(|r| r.fc == (r.epsilon > crate::defaults::FC_DELTA)));
        }
    }
}

#[test]
fn grid_fc_mode_agrees_with_epsilon_mode() {
    let (hand, obj, grasp) = setup();
    let model = coarse();
    let f = evaluate_grasp(
        &hand,
        &obj,
        &grasp,
        &model,
        &EvalOptions {
            mode: EvalMode::Fc,
            ..Default::default()
        },
    )
    .unwrap();
    let e = evaluate_grasp(
        &hand,
        &obj,
        &grasp,
        &model,
        &EvalOptions {
            mode: EvalMode::Epsilon,
            ..Default::default()
        },
    )
    .unwrap();
    for (a, b) in f.records.iter().zip(&e.records) {
        assert_eq!(
            (a.fc, a.n_contacts, a.status),
            (b.fc, b.n_contacts, b.status),
            "{a:?} vs {b:?}"
        );
    }
}

#[test]
fn grid_robustness_radius_equals_brute_force() {
    let (hand, obj, grasp) = setup();
    let model = coarse();
    let opts = EvalOptions::default();
    let full = evaluate_grasp(&hand, &obj, &grasp, &model, &opts).unwrap();
    let ro = RobustnessOptions::default();
    // Brute force: the minimum of (norm, index) over every failing pose.
    let brute = full
        .records
        .iter()
        .enumerate()
        .filter(|(_, r)| !r.fc)
        .map(|(k, r)| (ro.norm(&r.pose), k))
        .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
        .unwrap();
    for (threads, batch) in [(1, 1), (2, 7), (2, 64)] {
        let r = pool(threads)
            .install(|| {
                robustness_radius(
                    &hand,
                    &obj,
                    &grasp,
                    &model,
                    &opts,
                    &RobustnessOptions { batch, ..ro },
                )
            })
            .unwrap();
        assert_eq!(
            r.radius.to_bits(),
            brute.0.to_bits(),
            "threads {threads} batch {batch}: {r:?}"
        );
        assert_eq!(r.failing_index, Some(brute.1));
        assert_eq!(
            format!("{:?}", r.failing.unwrap()),
            format!("{:?}", full.records[brute.1])
        );
        assert!(r.n_evaluated <= model.len());
    }
    // A model where nothing fails: infinite radius, flagged by the evaluated norm.
    let tiny = ErrorModel {
        x_mm: GridAxis::symmetric(1.0, 1.0),
        y_mm: GridAxis::symmetric(0.0, 1.0),
        theta_deg: GridAxis::symmetric(0.0, 1.0),
        sampling: Sampling::Grid,
    };
    let r = robustness_radius(&hand, &obj, &grasp, &tiny, &opts, &ro).unwrap();
    assert!(
        r.radius.is_infinite()
            && r.failing.is_none()
            && r.n_evaluated == 3
            && r.max_norm_evaluated == 0.1,
        "{r:?}"
    );
}
