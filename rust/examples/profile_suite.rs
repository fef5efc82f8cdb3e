//! Replays the cases of `benches/bench_suite.py` (exported by `benches/export_suite.py`) in
//! Rust, for per-phase timing and for instruction counts under callgrind:
//! `cargo run --release -p pfc_rs --example profile_suite -- FILE [poses=N] [only=SUBSTR]
//! [eps] [detail] [reps=R] [slow=US]`.
//!
//! Default: fc mode as the grid runs it (simulation without epsilon, then the certified fc
//! test); `eps`: the exact epsilon instead. Prints per case the median and worst per phase
//! (closing = phases 1a-3, contacts, quality) in us, the fc count, the contact count and a
//! checksum of the contact points (compare outcomes between builds); `detail`: one line per
//! pose; `slow`: the phases of every pose slower than US microseconds. Instruction counts per
//! simulation: (count at reps=3 - at reps=1) / (2 * poses * cases).

use nalgebra::{Point3, Vector3};
use pfc_rs::hand::barrett_bh8_280;
use pfc_rs::object::GraspObject;
use pfc_rs::pipeline::grasp::pose_from_position_quaternion;
use pfc_rs::pipeline::{
    link_friction, simulate, ErrorFrame, Grasp, Perturbation, PlannedContact, SimOptions, SimStatus,
};
use pfc_rs::quality::{contact_wrenches_each, force_closure, Contact};
use std::time::Instant;

struct Case {
    object: usize,
    kind: String,
    grasp: Grasp,
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let file = args.first().expect(
        "usage: profile_suite FILE [poses=N] [only=SUBSTR] [eps] [detail] [reps=R] [slow=US]",
    );
    let kv = |k: &str| {
        args.iter()
            .find_map(|a| a.strip_prefix(&format!("{k}=")).map(str::to_string))
    };
    let eps_mode = args.iter().any(|a| a == "eps");
    let detail = args.iter().any(|a| a == "detail");
    let reps: usize = kv("reps").and_then(|s| s.parse().ok()).unwrap_or(1);
    let only = kv("only");
    let slow_us: Option<f64> = kv("slow").and_then(|s| s.parse().ok());
    let text = std::fs::read_to_string(file).expect("read the case file");
    let mut lines = text.lines();
    let nums = |l: &str| -> Vec<f64> {
        l.split_whitespace()
            .map(|s| s.parse().expect("number"))
            .collect()
    };
    let head: Vec<String> = lines
        .next()
        .unwrap()
        .split_whitespace()
        .map(str::to_string)
        .collect();
    let n_poses: usize = head[1].parse().unwrap();
    let mut poses: Vec<[f64; 3]> = (0..n_poses)
        .map(|_| {
            let v = nums(lines.next().unwrap());
            [v[0], v[1], v[2]]
        })
        .collect();
    if let Some(n) = kv("poses").and_then(|s| s.parse::<usize>().ok()) {
        poses.truncate(n);
    }
    let mut objects: Vec<(String, Option<GraspObject>, Vector3<f64>)> = Vec::new();
    let mut cases: Vec<Case> = Vec::new();
    while let Some(l) = lines.next() {
        let w: Vec<&str> = l.split_whitespace().collect();
        match w[0] {
            "object" => {
                let (nv, nt): (usize, usize) = (w[2].parse().unwrap(), w[3].parse().unwrap());
                let up = nums(lines.next().unwrap());
                let v: Vec<[f64; 3]> = (0..nv)
                    .map(|_| {
                        let p = nums(lines.next().unwrap());
                        [p[0], p[1], p[2]]
                    })
                    .collect();
                let t: Vec<[u32; 3]> = (0..nt)
                    .map(|_| {
                        let p = nums(lines.next().unwrap());
                        [p[0] as u32, p[1] as u32, p[2] as u32]
                    })
                    .collect();
                // Built only when a case of it runs (the hull and BVH of a big mesh take a while).
                let keep = only
                    .as_ref()
                    .map_or(true, |o| w[1].contains(o.split(':').next().unwrap_or("")));
                let obj = keep.then(|| GraspObject::new(v, t).expect("valid mesh"));
                // Its lazily built structures now, so that no case's count holds them (a case
                // whose first poses need no mesh walk would leave the trees to the next one).
                if let Some(o) = &obj {
                    o.convex_hull();
                    o.convex_pieces();
                    o.walk_tree();
                    o.exact_walk_tree();
                    o.coarse_boxes();
                }
                objects.push((w[1].to_string(), obj, Vector3::new(up[0], up[1], up[2])));
            }
            "grasp" => {
                let nc: usize = w[3].parse().unwrap();
                let pos = nums(lines.next().unwrap());
                let q = nums(lines.next().unwrap());
                let dofs = nums(lines.next().unwrap());
                let planned = (0..nc)
                    .map(|_| {
                        let c = nums(lines.next().unwrap());
                        PlannedContact {
                            point: Point3::new(c[0], c[1], c[2]),
                            link: Some(c[3] as usize),
                        }
                    })
                    .collect();
                let pose = pose_from_position_quaternion(
                    [pos[0], pos[1], pos[2]],
                    [q[0], q[1], q[2], q[3]],
                )
                .unwrap();
                let grasp = Grasp {
                    pregrasp_pose: pose,
                    pregrasp_dofs: dofs,
                    final_dofs: None,
                    planned_contacts: planned,
                };
                cases.push(Case {
                    object: objects.len() - 1,
                    kind: w[1].to_string(),
                    grasp,
                });
            }
            _ => panic!("bad line {l}"),
        }
    }
    let hand = barrett_bh8_280();
    let opts = SimOptions {
        compute_quality: eps_mode,
        timing: true,
        ..Default::default()
    };
    let link_mu = link_friction(&hand, &opts).unwrap();
    let med = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let mut all: [Vec<f64>; 4] = Default::default();
    let mut worst: [(f64, String); 4] = Default::default();
    let (mut tot_fc, mut tot_nc, mut tot_sum) = (0usize, 0usize, 0.0f64);
    for case in &cases {
        let (name, obj, up) = &objects[case.object];
        let label = format!("{name}:{}", case.kind);
        let Some(obj) = obj
            .as_ref()
            .filter(|_| only.as_ref().map_or(true, |o| label.contains(o.as_str())))
        else {
            continue;
        };
        obj.convex_hull(); // built once per object, outside the per-case counts
        let (mut t, nfc, nc, sum) = run_case(
            &hand,
            obj,
            &case.grasp,
            *up,
            &poses,
            reps,
            &opts,
            &link_mu,
            eps_mode,
            detail,
            slow_us,
            &label,
        );
        let meds: Vec<f64> = (0..4).map(|k| med(&mut t[k])).collect();
        let maxs: Vec<f64> = (0..4)
            .map(|k| t[k].iter().cloned().fold(0.0, f64::max))
            .collect();
        let mean = t[3].iter().sum::<f64>() / t[3].len().max(1) as f64;
        println!(
            "{label:28} tris {:6} closing {:7.0} contacts {:6.0} quality {:6.0} total {:7.0} us (mean {mean:7.0}, pose max {:7.0}) fc {nfc} contacts {nc} sum {sum:.12e}",
            obj.triangles().len(), meds[0], meds[1], meds[2], meds[3], maxs[3]
        );
        for k in 0..4 {
            all[k].push(meds[k]);
            if meds[k] > worst[k].0 {
                worst[k] = (meds[k], label.clone());
            }
        }
        tot_fc += nfc;
        tot_nc += nc;
        tot_sum += sum;
    }
    if !all[0].is_empty() {
        for (k, n) in ["closing", "contacts", "quality", "total"]
            .iter()
            .enumerate()
        {
            println!(
                "{n}: median {:.0} us, worst {:.0} us ({})",
                med(&mut all[k].clone()),
                worst[k].0,
                worst[k].1
            );
        }
    }
    println!("fc {tot_fc}, contacts {tot_nc}, checksum {tot_sum:.12e}");
}

/// One case's simulations (a separate function: `valgrind --tool=callgrind
/// --dump-after=run_case` then gives one instruction count per case).
#[inline(never)]
#[allow(clippy::too_many_arguments)]
fn run_case(
    hand: &pfc_rs::hand::HandModel,
    obj: &GraspObject,
    grasp: &Grasp,
    up: Vector3<f64>,
    poses: &[[f64; 3]],
    reps: usize,
    opts: &SimOptions,
    link_mu: &[f64],
    eps_mode: bool,
    detail: bool,
    slow_us: Option<f64>,
    label: &str,
) -> ([Vec<f64>; 4], usize, usize, f64) {
    let frame = ErrorFrame::for_grasp(grasp, up, obj.center_of_gravity()).expect("frame");
    let mut t: [Vec<f64>; 4] = Default::default();
    let (mut nfc, mut nc, mut sum) = (0usize, 0usize, 0.0f64);
    for _ in 0..reps {
        for p in poses {
            let pert = Perturbation::new(frame, p[0], p[1], p[2]);
            let r = simulate(hand, obj, grasp, &pert, &opts);
            let ts = r.times.unwrap_or_default();
            let t0 = Instant::now();
            let fc = if eps_mode {
                r.force_closure
            } else if r.status == SimStatus::Ok {
                let cs: Vec<Contact> = r
                    .contacts
                    .iter()
                    .map(|c| Contact {
                        point: c.point.coords.into(),
                        normal: c.normal.into_inner().into(),
                    })
                    .collect();
                let mus: Vec<f64> = r.contacts.iter().map(|c| link_mu[c.link]).collect();
                contact_wrenches_each(&cs, &mus, opts.cone_edges, &obj.torque_scale())
                    .and_then(|w| force_closure(&w, opts.fc_delta))
                    .unwrap_or(false)
            } else {
                false
            };
            let q_ns = if eps_mode {
                ts.quality_ns as f64
            } else {
                t0.elapsed().as_nanos() as f64
            };
            let closing =
                (ts.phase1a_ns + ts.phase1b_ns + ts.phase2a_ns + ts.phase2b_ns + ts.phase3_ns)
                    as f64;
            let row = [
                closing / 1e3,
                ts.contacts_ns as f64 / 1e3,
                q_ns / 1e3,
                (closing + ts.contacts_ns as f64 + q_ns) / 1e3,
            ];
            for k in 0..4 {
                t[k].push(row[k]);
            }
            if slow_us.is_some_and(|s| row[3] > s) {
                println!(
                    "{label} slow {:?} closing {:.0} contacts {:.0} us (1a {:.0} 1b {:.0} 2a {:.0} 2b {:.0} 3 {:.0})",
                    p, row[0], row[1], ts.phase1a_ns as f64 / 1e3, ts.phase1b_ns as f64 / 1e3,
                    ts.phase2a_ns as f64 / 1e3, ts.phase2b_ns as f64 / 1e3, ts.phase3_ns as f64 / 1e3
                );
            }
            if detail {
                println!(
                    "{label} {:?} {} contacts fc {fc} eps {:.9} joints {:.6?}",
                    p,
                    r.contacts.len(),
                    r.epsilon,
                    r.joints
                );
            }
            nfc += fc as usize;
            nc += r.contacts.len();
            sum += r.contacts.iter().map(|c| c.point.coords.sum()).sum::<f64>();
        }
    }
    (t, nfc, nc, sum)
}
