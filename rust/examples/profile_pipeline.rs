//! Profiling driver for the pipeline bench (same handle, grasp and 64 perturbations as
//! `benches/pipeline.rs`), for instruction counts under callgrind:
//! `cargo run --release -p pfc_rs --example profile_pipeline -- REPS [fc] [detail]`.
//! `fc`: quality is the grid's fc test instead of the exact epsilon; `detail`: one line per
//! simulation (contacts, finger stops, joints) to compare outcomes between builds. Ends with
//! a checksum of every contact point. Per simulation = (count at REPS=3 - at REPS=1) / 128.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use pfc_rs::hand::barrett_bh8_280;
use pfc_rs::object::GraspObject;
use pfc_rs::pipeline::{simulate, ErrorFrame, Grasp, Perturbation, PlannedContact, SimOptions};
use pfc_rs::quality::{contact_wrenches, force_closure, Contact};
use std::f64::consts::PI;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let reps: usize = args.first().and_then(|s| s.parse().ok()).unwrap_or(1);
    let fc_mode = args.iter().any(|a| a == "fc");
    let detail = args.iter().any(|a| a == "detail");
    let hand = barrett_bh8_280();
    let (v, t) = pfc_rs::shapes::tool_handle(100, 50);
    let obj = GraspObject::new(v, t).expect("valid handle mesh");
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
    let frame =
        ErrorFrame::for_grasp(&grasp, Vector3::z(), obj.center_of_gravity()).expect("valid frame");
    let ps: Vec<Perturbation> = (0..64)
        .map(|k| {
            let (i, j, l) = (k % 4, (k / 4) % 4, k / 16);
            let f = |n: usize| -1.0 + 2.0 * n as f64 / 3.0;
            Perturbation::new(frame, 0.01 * f(i), 0.01 * f(j), 20f64.to_radians() * f(l))
        })
        .collect();
    let opts = SimOptions {
        compute_quality: !fc_mode,
        ..Default::default()
    };
    let (mut fc, mut nc, mut sum) = (0usize, 0usize, 0.0f64);
    for _ in 0..reps {
        for p in &ps {
            let r = simulate(&hand, &obj, &grasp, p, &opts);
            let ok = if fc_mode {
                let cs: Vec<Contact> = r
                    .contacts
                    .iter()
                    .map(|c| Contact {
                        point: c.point.coords.into(),
                        normal: c.normal.into_inner().into(),
                    })
                    .collect();
                contact_wrenches(&cs, hand.mu(), opts.cone_edges, &obj.torque_scale())
                    .and_then(|w| force_closure(&w, opts.fc_delta))
                    .unwrap_or(false)
            } else {
                r.force_closure
            };
            if detail {
                let stops: Vec<_> = r
                    .fingers
                    .iter()
                    .map(|f| (f.stop.as_str(), f.contact_links.clone()))
                    .collect();
                println!(
                    "{} contacts, eps {:.6}, fingers {stops:?}, joints {:.5?}",
                    r.contacts.len(),
                    r.epsilon,
                    r.joints
                );
            }
            fc += ok as usize;
            nc += r.contacts.len();
            sum += r.contacts.iter().map(|c| c.point.coords.sum()).sum::<f64>();
        }
    }
    println!("fc {fc}, contacts {nc}, checksum {sum:.12e}");
}
