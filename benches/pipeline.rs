//! One full kinematic simulation (phases 1a-3, contacts, wrenches, epsilon) of a Barrett
//! grasp on a ~10k-triangle tool-handle mesh built here, plus a per-phase split.
//!
//! `cargo bench -p pfc_rs --bench pipeline` (criterion), or with `-- --quick`.

use criterion::{black_box, criterion_group, Criterion};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use pfc_rs::hand::barrett_bh8_280;
use pfc_rs::object::GraspObject;
use pfc_rs::pipeline::{
    simulate, ErrorFrame, Grasp, Perturbation, PlannedContact, SimOptions, SimResult,
};
use std::f64::consts::PI;
use std::time::Duration;

/// The benchmarks' ~10k-triangle tool handle (`pfc_rs::shapes::tool_handle`).
fn handle(nu: usize, nv: usize) -> GraspObject {
    let (v, t) = pfc_rs::shapes::tool_handle(nu, nv);
    GraspObject::new(v, t).expect("valid handle mesh")
}

fn setup() -> (pfc_rs::hand::HandModel, GraspObject, Grasp, ErrorFrame) {
    let hand = barrett_bh8_280();
    let obj = handle(100, 50);
    // Palm 40 mm above the handle, looking down (-z), fingers closing across it (along y).
    let pose = Isometry3::from_parts(
        Translation3::new(0.01, 0.0, 0.065),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI),
    );
    let grasp = Grasp {
        pregrasp_pose: pose,
        pregrasp_dofs: vec![0.0, 0.3, 0.3, 0.3],
        final_dofs: None,
        // A power grasp (palm contact): phase 2b runs.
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
    let frame = ErrorFrame::for_grasp(&grasp, Vector3::z(), obj.center_of_gravity()).unwrap();
    (hand, obj, grasp, frame)
}

/// 64 samples spread over the paper's grid (x, y in [-10, 10] mm, theta in [-20, 20] deg).
fn samples(frame: ErrorFrame) -> Vec<Perturbation> {
    (0..64)
        .map(|k| {
            let (i, j, l) = (k % 4, (k / 4) % 4, k / 16);
            let f = |n: usize| -1.0 + 2.0 * n as f64 / 3.0;
            Perturbation::new(frame, 0.01 * f(i), 0.01 * f(j), 20f64.to_radians() * f(l))
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let (hand, obj, grasp, frame) = setup();
    let opts = SimOptions::default();
    let mut g = c.benchmark_group("pipeline");
    g.measurement_time(Duration::from_secs(8));
    g.bench_function("simulate_handle_10k_unperturbed", |b| {
        b.iter(|| {
            simulate(
                &hand,
                &obj,
                black_box(&grasp),
                &Perturbation::new(frame, 0.0, 0.0, 0.0),
                &opts,
            )
        })
    });
    let ps = samples(frame);
    let mut k = 0;
    g.bench_function("simulate_handle_10k_grid_samples", |b| {
        b.iter(|| {
            k = (k + 1) % ps.len();
            simulate(&hand, &obj, black_box(&grasp), &ps[k], &opts)
        })
    });
    g.finish();
}

fn median(v: &mut [u64]) -> f64 {
    v.sort_unstable();
    v[v.len() / 2] as f64 / 1000.0
}

/// Per-phase medians (microseconds) over the 64 samples x `reps`, printed as a table.
fn phase_split() {
    let (hand, obj, grasp, frame) = setup();
    let opts = SimOptions {
        timing: true,
        ..Default::default()
    };
    let ps = samples(frame);
    let reps = 30;
    let mut cols: Vec<Vec<u64>> = vec![Vec::new(); 8];
    let mut statuses = std::collections::BTreeMap::new();
    let (mut fc, mut ncontacts) = (0, 0);
    for _ in 0..reps {
        for p in &ps {
            let r: SimResult = simulate(&hand, &obj, &grasp, p, &opts);
            let t = r.times.unwrap();
            let row = [
                t.phase1a_ns,
                t.phase1b_ns,
                t.phase2a_ns,
                t.phase2b_ns,
                t.phase3_ns,
                t.contacts_ns,
                t.quality_ns,
            ];
            for (i, v) in row.iter().enumerate() {
                cols[i].push(*v);
            }
            cols[7].push(row.iter().sum());
            *statuses.entry(r.status.as_str()).or_insert(0) += 1;
            fc += r.force_closure as usize;
            ncontacts += r.contacts.len();
        }
    }
    let n = reps * ps.len();
    println!(
        "\nper-phase medians over {n} simulations ({} triangles; statuses {statuses:?}; force closure {:.0}%; mean contacts {:.1}):",
        obj.triangles().len(),
        100.0 * fc as f64 / n as f64,
        ncontacts as f64 / n as f64
    );
    let names = [
        "1a", "1b", "2a", "2b", "3 close", "contacts", "quality", "total",
    ];
    for (name, col) in names.iter().zip(cols.iter_mut()) {
        println!("  {name:>9}: {:8.1} us", median(col));
    }
}

criterion_group!(benches, bench);

fn main() {
    phase_split();
    benches();
    Criterion::default().configure_from_args().final_summary();
}
