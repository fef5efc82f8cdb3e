//! The paper's full 18,081-pose grid for one Barrett grasp on a ~10k-triangle tool handle,
//! in both modes (fc: certified epsilon > delta test; epsilon: exact epsilon per pose), on
//! all cores. GraspIt! needed up to 2 hours per grasp (paper, Sec. II-B); goal <= 5 s (fc).
//!
//! `cargo bench -p pfc_rs --bench grid`: first one timed run of each full grid (wall time,
//! poses/s, P(fc)), then criterion on a 441-pose slice (dtheta = 0 plane) for stable numbers.

use criterion::{black_box, criterion_group, Criterion};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use pfc_rs::grid::{evaluate_grasp, ErrorModel, EvalMode, EvalOptions, GridAxis, Sampling};
use pfc_rs::hand::{barrett_bh8_280, HandModel};
use pfc_rs::object::GraspObject;
use pfc_rs::pipeline::{Grasp, PlannedContact};
use std::f64::consts::PI;
use std::time::{Duration, Instant};

/// The benchmarks' ~10k-triangle tool handle (`pfc_rs::shapes::tool_handle`).
fn handle(nu: usize, nv: usize) -> GraspObject {
    let (v, t) = pfc_rs::shapes::tool_handle(nu, nv);
    GraspObject::new(v, t).expect("valid handle mesh")
}

fn setup() -> (HandModel, GraspObject, Grasp) {
    let pose = Isometry3::from_parts(
        Translation3::new(0.01, 0.0, 0.065),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI),
    );
    let grasp = Grasp {
        pregrasp_pose: pose,
        pregrasp_dofs: vec![0.0, 0.3, 0.3, 0.3],
        final_dofs: None,
        planned_contacts: vec![
            PlannedContact {
                point: Point3::new(0.01, 0.0, 0.025),
                link: Some(0),
            },
            PlannedContact {
                point: Point3::new(0.035, -0.018, 0.0),
                link: Some(3),
            },
            PlannedContact {
                point: Point3::new(-0.015, -0.018, 0.0),
                link: Some(6),
            },
            PlannedContact {
                point: Point3::new(0.01, 0.018, 0.0),
                link: Some(8),
            },
        ],
    };
    (barrett_bh8_280(), handle(100, 50), grasp)
}

/// CPU seconds (user + system) of this process, from /proc (0 where unavailable): the
/// machine is shared, so wall time alone overstates the cost.
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let rest = stat.rsplit(')').next().unwrap_or("");
    let f: Vec<f64> = rest
        .split_whitespace()
        .filter_map(|x| x.parse().ok())
        .collect();
    // After the command name (state is not numeric): ppid .. cmajflt, then utime, stime.
    if f.len() > 11 {
        (f[10] + f[11]) / 100.0
    } else {
        0.0
    }
}

fn full_grid_once() {
    let (hand, obj, grasp) = setup();
    let model = ErrorModel::default();
    println!(
        "\nfull grid ({} poses, {} triangles, {} threads):",
        model.len(),
        obj.triangles().len(),
        rayon::current_num_threads()
    );
    for mode in [EvalMode::Fc, EvalMode::Epsilon] {
        let (t, c0) = (Instant::now(), cpu_seconds());
        let e = evaluate_grasp(
            &hand,
            &obj,
            &grasp,
            &model,
            &EvalOptions {
                mode,
                ..Default::default()
            },
        )
        .unwrap();
        let s = t.elapsed().as_secs_f64();
        let cpu = cpu_seconds() - c0;
        println!(
            "  {:>7}: {s:6.2} s wall, {cpu:6.2} s CPU ({:.0} us CPU/pose), {:7.0} poses/s, P(fc) = {:.4}, planned epsilon = {:.4}, status counts {:?}",
            mode.as_str(),
            1e6 * cpu / model.len() as f64,
            model.len() as f64 / s,
            e.summary.p_fc,
            e.summary.planned_epsilon,
            e.summary.status_counts
        );
    }
}

fn bench(c: &mut Criterion) {
    let (hand, obj, grasp) = setup();
    let slice = ErrorModel {
        theta_deg: GridAxis::symmetric(0.0, 1.0),
        sampling: Sampling::Grid,
        ..Default::default()
    };
    let mut g = c.benchmark_group("grid");
    g.sample_size(10).measurement_time(Duration::from_secs(10));
    for mode in [EvalMode::Fc, EvalMode::Epsilon] {
        let opts = EvalOptions {
            mode,
            ..Default::default()
        };
        g.bench_function(format!("handle_10k_441_poses_{}", mode.as_str()), |b| {
            b.iter(|| {
                evaluate_grasp(&hand, &obj, black_box(&grasp), &slice, &opts)
                    .unwrap()
                    .summary
                    .n_fc
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);

fn main() {
    full_grid_once();
    benches();
    Criterion::default().configure_from_args().final_summary();
}
