//! Simulation time per phase for three hands on the benchmarks' ~10k-triangle tool handle:
//! the built-in Barrett (convex boxes, capsules and a cylinder), the same Barrett with
//! mesh links (each part replaced by a 136-vertex, 268-triangle convex mesh hugging it within
//! 1 mm: the size of GraspIt!'s Barrett palm mesh), and a parallel-jaw gripper (prismatic
//! fingers) closing across the handle's height. The same 64 pose-error samples (x, y in
//! [-10, 10] mm, theta in [-20, 20] deg) for each; medians per phase.
//!
//! `cargo bench -p pfc_rs --bench hands` (no criterion: the per-phase table is the result).

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use pfc_rs::hand::{barrett_bh8_280, Chain, Dh, Dof, HandModel, Joint, JointKind, Link, LinkShape};
use pfc_rs::object::GraspObject;
use pfc_rs::pipeline::{simulate, ErrorFrame, Grasp, Perturbation, PlannedContact, SimOptions};
use std::f64::consts::PI;

/// Directions on a Fibonacci sphere: their support points, pushed out by 1 mm, give a convex
/// mesh of `n` vertices and 2n - 4 triangles.
const MESH_VERTICES: usize = 136;
const ROUNDING_M: f64 = 1e-3;

fn fibonacci(n: usize) -> Vec<Vector3<f64>> {
    (0..n)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let (r, a) = ((1.0 - z * z).sqrt(), PI * (3.0 - 5f64.sqrt()) * i as f64);
            Vector3::new(r * a.cos(), r * a.sin(), z)
        })
        .collect()
}

/// A link whose every part is a 268-triangle convex mesh around the original part.
fn mesh_link(l: &Link) -> Link {
    let dirs = fibonacci(MESH_VERTICES);
    let parts = l
        .parts()
        .iter()
        .map(|p| {
            let sm = p.collider().as_support_map().expect("convex part");
            let pose = p.collider_pose();
            let points = dirs
                .iter()
                .map(|d| {
                    let local = pose.inverse_transform_vector(d);
                    pose * sm.local_support_point(&local) + d * ROUNDING_M
                })
                .collect();
            (Isometry3::identity(), LinkShape::ConvexHull { points })
        })
        .collect();
    Link::new(l.name(), parts)
        .expect("mesh link")
        .with_material(l.material())
}

fn mesh_barrett() -> HandModel {
    let b = barrett_bh8_280();
    let chains = b
        .chains()
        .iter()
        .map(|c| Chain {
            links: c.links.iter().map(mesh_link).collect(),
            ..c.clone()
        })
        .collect();
    HandModel::new(
        "barrett_mesh_links",
        mesh_link(b.palm()),
        chains,
        b.dofs().to_vec(),
        b.approach(),
        b.mu(),
    )
    .expect("mesh Barrett")
}

/// A Franka-hand-like gripper: palm box, two 20 x 12 x 54 mm box fingers 58.4 mm above the
/// palm sliding 0-40 mm along the palm's +-y, coupled; DOF = -opening (closes toward 0).
fn gripper() -> HandModel {
    let bx = |c: [f64; 3], h: [f64; 3]| {
        (
            Isometry3::translation(c[0], c[1], c[2]),
            LinkShape::Box {
                half_extents: Vector3::new(h[0], h[1], h[2]),
            },
        )
    };
    let palm = Link::new("palm", vec![bx([0.0, 0.0, 0.0292], [0.025, 0.1, 0.0292])]).unwrap();
    let finger = |name: &str, flip: bool| Chain {
        name: name.into(),
        base: Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 0.0584),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), if flip { PI } else { 0.0 })
                * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), -PI / 2.0),
        ),
        joints: vec![Joint {
            kind: JointKind::Prismatic,
            dh: Dh {
                d: 0.0,
                a: 0.0,
                alpha: 0.0,
                theta_offset: 0.0,
            },
            dof: 0,
            ratio: -1.0,
            limits: (0.0, 0.04),
            breakaway: false,
        }],
        links: vec![Link::new(name, vec![bx([0.0, -0.027, 0.006], [0.01, 0.027, 0.006])]).unwrap()],
    };
    let dof = Dof {
        name: "opening".into(),
        min: -0.04,
        max: 0.0,
        closes: true,
    };
    HandModel::new(
        "jaw",
        palm,
        vec![finger("f1", false), finger("f2", true)],
        vec![dof],
        Vector3::z(),
        0.5,
    )
    .unwrap()
}

fn down(x: f64, z: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(x, 0.0, z),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI),
    )
}

/// The pipeline bench's Barrett power grasp (palm 40 mm above the handle; phase 2b runs).
fn barrett_grasp() -> Grasp {
    Grasp {
        pregrasp_pose: down(0.01, 0.065),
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
    }
}

/// The gripper from the side (approach -y), jaws closing across the handle's 50 mm height
/// onto its flattened top and bottom (fingertip grasp: no phase 2b).
fn gripper_grasp() -> Grasp {
    Grasp {
        pregrasp_pose: Isometry3::from_parts(
            Translation3::new(0.01, 0.09, 0.0),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI / 2.0),
        ),
        pregrasp_dofs: vec![-0.04],
        final_dofs: None,
        planned_contacts: vec![
            PlannedContact {
                point: Point3::new(0.01, 0.0, 0.025),
                link: Some(1),
            },
            PlannedContact {
                point: Point3::new(0.01, 0.0, -0.025),
                link: Some(2),
            },
        ],
    }
}

fn samples(frame: ErrorFrame) -> Vec<Perturbation> {
    (0..64)
        .map(|k| {
            let (i, j, l) = (k % 4, (k / 4) % 4, k / 16);
            let f = |n: usize| -1.0 + 2.0 * n as f64 / 3.0;
            Perturbation::new(frame, 0.01 * f(i), 0.01 * f(j), 20f64.to_radians() * f(l))
        })
        .collect()
}

fn median(v: &mut [u64]) -> f64 {
    v.sort_unstable();
    v[v.len() / 2] as f64 / 1000.0
}

fn phase_split(
    name: &str,
    hand: &HandModel,
    obj: &GraspObject,
    grasp: &Grasp,
    reps: usize,
) -> Vec<f64> {
    let frame = ErrorFrame::for_grasp(grasp, Vector3::z(), obj.center_of_gravity()).unwrap();
    let opts = SimOptions {
        timing: true,
        ..Default::default()
    };
    let ps = samples(frame);
    let mut cols: Vec<Vec<u64>> = vec![Vec::new(); 8];
    let (mut fc, mut nc, mut ok, mut links, mut eps) = (0, 0, 0, 0, Vec::new());
    for _ in 0..reps {
        for p in &ps {
            let r = simulate(hand, obj, grasp, p, &opts);
            let t = r.times.expect("timing on");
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
            ok += (r.status.as_str() == "ok") as usize;
            fc += r.force_closure as usize;
            nc += r.contacts.len();
            let mut touched: Vec<usize> = r.contacts.iter().map(|c| c.link).collect();
            touched.sort_unstable();
            touched.dedup();
            links += touched.len();
            eps.push(r.epsilon);
        }
    }
    let n = (reps * ps.len()) as f64;
    let tris: usize = (0..hand.num_links())
        .map(|l| hand.link(l).unwrap().mesh().1.len())
        .sum();
    println!(
        "{name}: {} links, {tris} hull triangles; ok {:.0}%, force closure {:.0}%, mean contacts {:.1} on {:.1} links, \
         median epsilon {:.4}",
        hand.num_links(),
        100.0 * ok as f64 / n,
        100.0 * fc as f64 / n,
        nc as f64 / n,
        links as f64 / n,
        {
            eps.sort_by(f64::total_cmp);
            eps[eps.len() / 2]
        }
    );
    cols.iter_mut().map(|c| median(c)).collect()
}

fn main() {
    let reps = if std::env::args().any(|a| a == "--quick") {
        3
    } else {
        15
    };
    let (v, t) = pfc_rs::shapes::tool_handle(100, 50);
    let obj = GraspObject::new(v, t).expect("handle");
    let convex = barrett_bh8_280();
    let mesh = mesh_barrett();
    let jaw = gripper();
    let rows = [
        (
            "Barrett, built-in convex links",
            phase_split("convex Barrett", &convex, &obj, &barrett_grasp(), reps),
        ),
        (
            "Barrett, 268-triangle mesh links",
            phase_split("mesh Barrett", &mesh, &obj, &barrett_grasp(), reps),
        ),
        (
            "parallel-jaw gripper (prismatic)",
            phase_split("gripper", &jaw, &obj, &gripper_grasp(), reps),
        ),
    ];
    println!(
        "\nper-phase medians (us) over {} simulations each ({} triangles):",
        reps * 64,
        obj.triangles().len()
    );
    println!("| hand | 1a | 1b | 2a | 2b | 3 close | contacts | quality | total |");
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|");
    for (name, r) in &rows {
        let cells: Vec<String> = r.iter().map(|v| format!("{v:.1}")).collect();
        println!("| {name} | {} |", cells.join(" | "));
    }
}
