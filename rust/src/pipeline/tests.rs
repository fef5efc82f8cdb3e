//! Tests of the whole pipeline (phases 1a-3) on small closed meshes.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use std::f64::consts::PI;

use super::*;
use crate::hand::barrett_bh8_280;
use crate::object::test_meshes::{cube, cuboid, gridded_box, icosphere};
use crate::object::GraspObject;
use crate::testing::uniform;

fn obj((v, t): (Vec<[f64; 3]>, Vec<[u32; 3]>)) -> GraspObject {
    GraspObject::new(v, t).unwrap()
}

/// Palm looking down (-z of the object) from height `z`, approach = -z.
fn from_above(z: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(0.0, 0.0, z),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI),
    )
}

fn grasp(pose: Isometry3<f64>, dofs: [f64; 4]) -> Grasp {
    Grasp {
        pregrasp_pose: pose,
        pregrasp_dofs: dofs.to_vec(),
        final_dofs: None,
        planned_contacts: vec![],
    }
}

fn show(r: &SimResult) -> String {
    let mut s = format!(
        "status {} '{}' eps {:.4} fc {} shortfall {:.4} 2b {} ({:.4}) dofs {:?}\n",
        r.status.as_str(),
        r.message,
        r.epsilon,
        r.force_closure,
        r.pregrasp_shortfall_m,
        r.phase2b_ran,
        r.phase2b_travel_m,
        r.dofs
            .iter()
            .map(|d| (d.to_degrees() * 10.0).round() / 10.0)
            .collect::<Vec<_>>()
    );
    for f in &r.fingers {
        s += &format!(
            "  finger {} {} links {:?} breakaway {:.3}\n",
            f.chain,
            f.stop.as_str(),
            f.contact_links,
            f.breakaway_rad
        );
    }
    for c in &r.contacts {
        s += &format!(
            "  contact link {} at {:?} mm n {:?} gap {:.2e}\n",
            c.link,
            (c.point.coords * 1000.0)
                .map(|v| (v * 10.0).round() / 10.0)
                .as_slice(),
            c.normal.map(|v| (v * 100.0).round() / 100.0).as_slice(),
            c.gap_m
        );
    }
    s
}

fn opts() -> SimOptions {
    SimOptions {
        check_penetration: true,
        ..Default::default()
    }
}

fn never_2b() -> SimOptions {
    SimOptions {
        phase2b: Phase2b::Never,
        ..opts()
    }
}

const MM: f64 = 1e-3;

/// Contacts of links `a` and `b` mirror each other through x = 0 (fingers 1 and 2), each point
/// within `tol_m` of a mirrored one, both ways. (The per-link 3 mm merge of near-equal gaps may
/// keep different, nearby, candidates on the two sides: `tol_m` up to 2 x 3 mm covers it.)
fn assert_mirrored(r: &SimResult, a: &[usize], b: &[usize], tol_m: f64) {
    let pa: Vec<_> = r.contacts.iter().filter(|c| a.contains(&c.link)).collect();
    let pb: Vec<_> = r.contacts.iter().filter(|c| b.contains(&c.link)).collect();
    assert!(!pa.is_empty() && !pb.is_empty(), "{}", show(r));
    for (from, to) in [(&pa, &pb), (&pb, &pa)] {
        for c in from.iter() {
            let m = Point3::new(-c.point.x, c.point.y, c.point.z);
            assert!(
                to.iter().any(|d| (d.point - m).norm() < tol_m),
                "no mirror of {:?}\n{}",
                c.point,
                show(r)
            );
        }
    }
}

/// Every finger touches the object (some link within the threshold) or has every closing
/// joint at its limit; and nothing penetrates more than 0.5 mm.
fn assert_settled(hand: &crate::hand::HandModel, o: &GraspObject, r: &SimResult) {
    assert!(
        r.max_penetration_m.unwrap() <= 0.5 * MM,
        "penetration {:?}\n{}",
        r.max_penetration_m,
        show(r)
    );
    let poses = hand.link_poses_from_joints(&r.joints).unwrap();
    for (c, ch) in hand.chains().iter().enumerate() {
        let mut gap = f64::INFINITY;
        for k in 0..ch.joints.len() {
            let l = hand.link_index(c, k).unwrap();
            for part in hand.link(l).unwrap().parts() {
                let pose = r.palm_pose * poses[l] * part.collider_pose();
                let d = parry3d_f64::query::distance(
                    &Isometry3::identity(),
                    o.mesh(),
                    &pose,
                    part.collider().as_ref(),
                )
                .unwrap();
                gap = gap.min(d);
            }
        }
        let g0 = hand.joint_index(c, 0).unwrap();
        let at_limits = ch.joints.iter().enumerate().all(|(i, j)| {
            !hand.dofs()[j.dof].closes || (r.joints[g0 + i] - j.limits.1).abs() < 1e-9
        });
        assert!(
            gap <= CONTACT_THRESHOLD_M || at_limits,
            "finger {c}: gap {gap}, joints not at limits\n{}",
            show(r)
        );
        if gap <= CONTACT_THRESHOLD_M {
            assert!(gap > 0.0, "finger {c} overlaps the object");
        }
    }
}

use crate::defaults::CONTACT_THRESHOLD_M;

/// A 60 x 60 x 120 mm box, top face at z = 0, grasped from above: the palm lands on the top
/// face, fingers 1 and 2 close on the y = -30 mm face and the thumb on y = +30 mm.
#[test]
fn pipeline_box_contacts_on_side_faces() {
    let hand = barrett_bh8_280();
    let o = obj(cuboid([0.0, 0.0, -0.06], [0.03, 0.03, 0.06]));
    let r = simulate(
        &hand,
        &o,
        &grasp(from_above(0.05), [0.0; 4]),
        &Perturbation::none(),
        &opts(),
    );
    assert_eq!(r.status, SimStatus::Ok, "{}", show(&r));
    assert!(r.force_closure && r.epsilon > 0.1, "{}", show(&r));
    assert!(
        r.phase2b_ran && (r.phase2b_travel_m - 0.05).abs() < 0.2 * MM,
        "{}",
        show(&r)
    );
    for c in &r.contacts {
        let (p, n) = (c.point, c.normal.into_inner());
        match c.link {
            0 => assert!(p.z.abs() < 1e-6 && n.z < -0.999, "palm {c:?}"),
            3 | 6 => assert!((p.y + 0.03).abs() < 1e-6 && n.y > 0.999, "finger 1/2 {c:?}"),
            8 => assert!((p.y - 0.03).abs() < 1e-6 && n.y < -0.999, "thumb {c:?}"),
            l => panic!("unexpected contact on link {l}: {}", show(&r)),
        }
    }
    for l in [0, 3, 6, 8] {
        assert!(
            r.contacts.iter().any(|c| c.link == l),
            "no contact on link {l}\n{}",
            show(&r)
        );
    }
    assert!(r
        .fingers
        .iter()
        .all(|f| f.stop == FingerStop::ContactDistal));
    assert_mirrored(&r, &[1, 2, 3], &[4, 5, 6], 6.0 * MM);
    assert_settled(&hand, &o, &r);
    // Symmetric closure: fingers 1 and 2 stop at the same DOF value.
    assert!((r.dofs[1] - r.dofs[2]).abs() < 1e-9);
}

/// A 60 mm cube from above: shorter than the proximal links, so they close on its bottom
/// edges after the palm lands on the top face; force closure, mirror-symmetric.
#[test]
fn pipeline_cube_60mm_from_above() {
    let hand = barrett_bh8_280();
    let o = obj(cube([0.0; 3], 0.06));
    let r = simulate(
        &hand,
        &o,
        &grasp(from_above(0.1), [0.0; 4]),
        &Perturbation::none(),
        &opts(),
    );
    assert_eq!(r.status, SimStatus::Ok, "{}", show(&r));
    assert!(r.force_closure, "{}", show(&r));
    for c in &r.contacts {
        let m = c.point.coords.abs().max();
        assert!(
            (m - 0.03).abs() < 1e-6,
            "contact off the cube surface: {c:?}"
        );
    }
    assert_mirrored(&r, &[1, 2, 3], &[4, 5, 6], 6.0 * MM);
    assert_settled(&hand, &o, &r);
}

/// A 40 mm-radius sphere from above: palm on the pole, every finger on the sphere; normals
/// point to the centre.
#[test]
fn pipeline_sphere_from_above() {
    let hand = barrett_bh8_280();
    let o = obj(icosphere([0.0; 3], 0.04, 3));
    let r = simulate(
        &hand,
        &o,
        &grasp(from_above(0.1), [0.0; 4]),
        &Perturbation::none(),
        &opts(),
    );
    assert_eq!(r.status, SimStatus::Ok, "{}", show(&r));
    assert!(r.force_closure, "{}", show(&r));
    for c in &r.contacts {
        let d = c.point.coords.norm();
        assert!(
            d <= 0.04 + 1e-9 && d > 0.039,
            "contact off the sphere: {c:?}"
        );
        assert!(
            c.normal.dot(&(-c.point.coords / d)) > 0.95,
            "normal not toward the centre: {c:?}"
        );
    }
    assert!(r
        .contacts
        .iter()
        .any(|c| c.link == 0 && (c.point.z - 0.04).abs() < 1e-6));
    for f in &r.fingers {
        assert_eq!(f.stop, FingerStop::ContactDistal, "{}", show(&r));
    }
    assert_mirrored(&r, &[1, 2, 3], &[4, 5, 6], 6.0 * MM);
    assert_settled(&hand, &o, &r);
}

/// A 2 mm plate across the closing path of fingers 1 and 2: they stop on its outer side,
/// never through it.
#[test]
fn pipeline_no_tunnelling_through_2mm_plate() {
    let hand = barrett_bh8_280();
    let o = obj(cuboid([0.0, 0.1, 0.14], [0.1, 0.001, 0.07]));
    let r = simulate(
        &hand,
        &o,
        &grasp(Isometry3::identity(), [0.0; 4]),
        &Perturbation::none(),
        &never_2b(),
    );
    assert_eq!(r.status, SimStatus::Ok, "{}", show(&r));
    assert_eq!(r.pregrasp_shortfall_m, 0.0);
    assert_eq!(r.fingers[0].stop, FingerStop::ContactDistal, "{}", show(&r));
    assert_eq!(r.fingers[1].stop, FingerStop::ContactDistal, "{}", show(&r));
    assert_eq!(r.fingers[2].stop, FingerStop::JointLimit, "{}", show(&r));
    let poses = hand.link_poses_from_joints(&r.joints).unwrap();
    for tip in [3, 6] {
        let (v, _) = hand.link(tip).unwrap().mesh();
        let min_y = v
            .iter()
            .map(|p| (poses[tip] * p).y)
            .fold(f64::INFINITY, f64::min);
        assert!(
            min_y > 0.101 - 1e-9 || r.contacts.iter().all(|c| c.point.y > 0.1009),
            "finger went through: {min_y}"
        );
    }
    assert!(
        r.contacts
            .iter()
            .all(|c| (c.point.y - 0.101).abs() < 1e-6 && c.normal.y < -0.9),
        "{}",
        show(&r)
    );
    assert_settled(&hand, &o, &r);
}

/// A bar just above the thumb's proximal link: the proximal link touches it first and the
/// distal joint closes on alone (breakaway) to its limit.
#[test]
fn pipeline_breakaway_after_proximal_contact() {
    let hand = barrett_bh8_280();
    let o = obj(cuboid([0.0, -0.085, 0.035], [0.008, 0.01, 0.005]));
    let r = simulate(
        &hand,
        &o,
        &grasp(Isometry3::identity(), [0.0; 4]),
        &Perturbation::none(),
        &never_2b(),
    );
    assert_eq!(r.status, SimStatus::Ok, "{}", show(&r));
    let f3 = &r.fingers[2];
    assert_eq!(f3.stop, FingerStop::ContactProximal, "{}", show(&r));
    assert_eq!(f3.contact_links, vec![7]);
    assert!(f3.breakaway_rad > 0.5, "{}", show(&r));
    // The proximal joint stopped; the distal one left the 1:3 coupling and reached its limit.
    let (q_prox, q_dist) = (r.joints[6], r.joints[7]);
    assert!(
        q_prox < 0.5 && (q_dist - 48f64.to_radians()).abs() < 1e-9 && q_dist > q_prox / 3.0 + 0.5
    );
    assert!((r.dofs[3] - q_prox).abs() < 1e-12);
    assert!(
        r.fingers[0].stop == FingerStop::JointLimit && r.fingers[1].stop == FingerStop::JointLimit
    );
    assert_settled(&hand, &o, &r);
}

/// Perturbed grasps of a sphere and a cube: every finger settles (touching or at its limits)
/// without penetrating, and the object frame follows the perturbation.
#[test]
fn pipeline_perturbed_grasps_settle() {
    let hand = barrett_bh8_280();
    let objects = [obj(icosphere([0.0; 3], 0.04, 2)), obj(cube([0.0; 3], 0.06))];
    for o in &objects {
        let g = grasp(from_above(0.1), [0.3, 0.2, 0.2, 0.2]);
        let frame = ErrorFrame::new(Vector3::z(), Point3::origin()).unwrap();
        for (dx, dy, dth) in [(0.01, 0.0, 0.0), (-0.01, 0.01, 0.35), (0.004, -0.007, -0.2)] {
            let p = Perturbation::new(frame, dx, dy, dth);
            let r = simulate(&hand, o, &g, &p, &opts());
            assert_eq!(r.status, SimStatus::Ok, "{}", show(&r));
            assert_settled(&hand, o, &r);
            assert!(r.contacts.iter().all(|c| c.normal.norm() > 0.999));
        }
    }
}

/// Same input, same output (bit for bit).
#[test]
fn pipeline_is_deterministic() {
    let hand = barrett_bh8_280();
    let o = obj(icosphere([0.0; 3], 0.04, 2));
    let g = grasp(from_above(0.1), [0.2, 0.1, 0.1, 0.3]);
    let p = Perturbation::new(
        ErrorFrame::new(Vector3::z(), Point3::origin()).unwrap(),
        0.003,
        -0.002,
        0.1,
    );
    let a = simulate(&hand, &o, &g, &p, &opts());
    let b = simulate(&hand, &o, &g, &p, &opts());
    assert_eq!(format!("{a:?}"), format!("{b:?}"));
}

#[test]
fn pipeline_bad_input_is_a_status() {
    let hand = barrett_bh8_280();
    let o = obj(cube([0.0; 3], 0.06));
    let none = Perturbation::none();
    let bad = |g: &Grasp, p: &Perturbation| {
        let r = simulate(&hand, &o, g, p, &opts());
        assert_eq!(r.status, SimStatus::InvalidInput, "{}", show(&r));
        assert!(!r.message.is_empty());
    };
    let mut g = grasp(from_above(0.1), [0.0; 4]);
    g.pregrasp_pose.translation.vector.x = f64::NAN;
    bad(&g, &none);
    let mut g = grasp(from_above(0.1), [0.0; 4]);
    g.pregrasp_pose.rotation =
        UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(1.0, 0.1, 0.0, 0.0));
    bad(&g, &none);
    bad(
        &Grasp {
            pregrasp_dofs: vec![0.0; 3],
            ..grasp(from_above(0.1), [0.0; 4])
        },
        &none,
    );
    bad(&grasp(from_above(0.1), [0.0, 3.0, 0.0, 0.0]), &none);
    bad(&grasp(from_above(0.1), [0.0, f64::NAN, 0.0, 0.0]), &none);
    let mut g = grasp(from_above(0.1), [0.0; 4]);
    g.planned_contacts.push(PlannedContact {
        point: Point3::origin(),
        link: Some(99),
    });
    bad(&g, &none);
    bad(
        &grasp(from_above(0.1), [0.0; 4]),
        &Perturbation {
            dx_m: f64::NAN,
            ..none
        },
    );
    assert!(Grasp::from_position_quaternion([0.0; 3], [1.0, 0.1, 0.0, 0.0], vec![0.0; 4]).is_err());
    assert!(Grasp::from_position_quaternion(
        [0.0, f64::INFINITY, 0.0],
        [1.0, 0.0, 0.0, 0.0],
        vec![0.0; 4]
    )
    .is_err());
    let r = simulate(
        &hand,
        &o,
        &grasp(from_above(0.1), [0.0; 4]),
        &none,
        &SimOptions {
            threshold_m: -1.0,
            ..opts()
        },
    );
    assert_eq!(r.status, SimStatus::InvalidInput);

    // A pre-grasp with the palm inside the object is not an error: phase 1b stops at the
    // first contact, short of it (the paper's stop).
    let r = simulate(&hand, &o, &grasp(from_above(0.0), [0.0; 4]), &none, &opts());
    assert!(
        matches!(r.status, SimStatus::Ok | SimStatus::NoContact),
        "{}",
        show(&r)
    );
    assert!(
        r.pregrasp_shortfall_m > 0.02 && r.approach_contact_link.is_some(),
        "{}",
        show(&r)
    );
    assert_settled(&hand, &o, &r);
}

/// Phase 2b runs only for grasps with non-fingertip planned contacts (or unknown ones).
#[test]
fn pipeline_phase2b_policy() {
    let hand = barrett_bh8_280();
    let o = obj(cuboid([0.0, 0.0, -0.06], [0.03, 0.03, 0.06]));
    let mut g = grasp(from_above(0.05), [0.0; 4]);
    for l in [3, 6, 8] {
        g.planned_contacts.push(PlannedContact {
            point: Point3::new(0.0, 0.0, -0.05),
            link: Some(l),
        });
    }
    let r = simulate(&hand, &o, &g, &Perturbation::none(), &opts());
    assert!(!r.phase2b_ran, "{}", show(&r));
    assert!(r.contacts.iter().all(|c| c.link != 0));
    g.planned_contacts.push(PlannedContact {
        point: Point3::new(0.0, 0.0, 0.0),
        link: Some(0),
    });
    let r = simulate(&hand, &o, &g, &Perturbation::none(), &opts());
    assert!(
        r.phase2b_ran && r.contacts.iter().any(|c| c.link == 0),
        "{}",
        show(&r)
    );
    let r = simulate(&hand, &o, &g, &Perturbation::none(), &never_2b());
    assert!(!r.phase2b_ran);
    // Unknown links, inferred from the planned final DOFs: a point at the palm centre is a palm contact.
    let g2 = Grasp {
        final_dofs: Some(vec![0.0, 1.0, 1.0, 1.0]),
        planned_contacts: vec![PlannedContact {
            point: Point3::new(0.0, 0.0, 0.049),
            link: None,
        }],
        ..g
    };
    assert!(simulate(&hand, &o, &g2, &Perturbation::none(), &opts()).phase2b_ran);
}

/// Phase 1a: an open pre-grasp starts open; a curled one opens until the tips clear the knuckles.
#[test]
fn pipeline_initial_posture() {
    let hand = barrett_bh8_280();
    assert_eq!(
        approach::initial_posture(&hand, &[0.3, 0.0, 0.0, 0.0]).unwrap(),
        vec![0.3, 0.0, 0.0, 0.0]
    );
    let pre = [0.0, 1.5, 1.5, 1.5];
    let init = approach::initial_posture(&hand, &pre).unwrap();
    assert_eq!(init[0], 0.0);
    for d in 1..4 {
        assert!(init[d] < pre[d] - 0.1 && init[d] >= 0.0, "{init:?}");
    }
    // The criterion opening q satisfies init = 0.9 q; slightly less open, the tip is still inside.
    let q = init[1] / 0.9;
    assert!(q < 1.5);
    let tip = |dofs: &[f64]| {
        let p = hand.link_poses(dofs).unwrap();
        (p[3] * approach::fingertip_point(&hand, 0))
            .coords
            .xy()
            .norm()
    };
    let knuckle_max = {
        let p = hand.link_poses(&pre).unwrap();
        let (v, _) = hand.link(2).unwrap().mesh();
        v.iter()
            .map(|x| (p[2] * x).coords.xy().norm())
            .fold(0.0, f64::max)
    };
    assert!(tip(&[0.0, q, q, q]) > 0.5 * knuckle_max);
    let init2 = approach::initial_posture(&hand, &[0.0, 2.5, 0.0, 0.0]).unwrap();
    assert!(init2[1] < 2.5 && init2[2] == 0.0);
}

/// The support plane stops fingers; an initial pose inside it is a status.
#[test]
fn pipeline_support_plane() {
    let hand = barrett_bh8_280();
    let o = obj(cube([0.0; 3], 0.06));
    let on = SimOptions {
        support_plane: true,
        ..opts()
    };
    let r = simulate(
        &hand,
        &o,
        &grasp(from_above(0.1), [0.0; 4]),
        &Perturbation::none(),
        &on,
    );
    assert_eq!(r.status, SimStatus::Ok, "{}", show(&r));
    // Without the table the proximal links reach the cube's bottom edges (z = -30 mm); with it
    // they cannot go below the table top, also at z = -30 mm.
    let poses = hand.link_poses_from_joints(&r.joints).unwrap();
    for l in 1..hand.num_links() {
        let (v, _) = hand.link(l).unwrap().mesh();
        let low = v
            .iter()
            .map(|p| (r.palm_pose * poses[l] * p).z)
            .fold(f64::INFINITY, f64::min);
        assert!(
            low > -0.03 - 0.5 * MM,
            "link {l} below the table: {low}\n{}",
            show(&r)
        );
    }
    // Approaching sideways at table height: the backed-off hand is in the table.
    let side = Isometry3::from_parts(
        Translation3::new(0.1, 0.0, -0.04),
        UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -PI / 2.0),
    );
    let r = simulate(
        &hand,
        &o,
        &grasp(side, [0.0; 4]),
        &Perturbation::none(),
        &on,
    );
    assert_eq!(r.status, SimStatus::InitialPoseInCollision, "{}", show(&r));
}

/// The pipeline's contact search (exact gap + pruned triangles) gives the same contacts as
/// `collision::contacts` at final configurations.
#[test]
fn pipeline_fast_contacts_match_reference() {
    use super::collision::{contacts, contacts_near_triangles};
    let hand = barrett_bh8_280();
    for o in [obj(icosphere([0.0; 3], 0.04, 3)), obj(cube([0.0; 3], 0.06))] {
        let r = simulate(
            &hand,
            &o,
            &grasp(from_above(0.1), [0.2, 0.1, 0.1, 0.1]),
            &Perturbation::none(),
            &opts(),
        );
        let poses = hand.link_poses_from_joints(&r.joints).unwrap();
        let id = Isometry3::identity();
        let mut n = 0;
        for l in 0..hand.num_links() {
            for part in hand.link(l).unwrap().parts() {
                let pose = r.palm_pose * poses[l] * part.collider_pose();
                if part.collider().as_cylinder().is_some() {
                    continue; // collision::contacts has no cylinder support (the pipeline uses a proxy)
                }
                let reference =
                    contacts(&o, &id, part.collider(), &pose, CONTACT_THRESHOLD_M).unwrap();
                let mut tris = Vec::new();
                super::scene::triangles_near(
                    &o,
                    part.collider().as_ref(),
                    &pose,
                    CONTACT_THRESHOLD_M,
                    u32::MAX,
                    &mut tris,
                );
                let within = super::scene::part_within(
                    &o,
                    part.collider().as_ref(),
                    &pose,
                    CONTACT_THRESHOLD_M,
                );
                let fast = if !within {
                    vec![]
                } else {
                    contacts_near_triangles(
                        &o,
                        &id,
                        part.collider(),
                        &pose,
                        CONTACT_THRESHOLD_M,
                        &tris,
                    )
                    .unwrap()
                };
                assert_eq!(fast, reference, "link {l}");
                n += reference.len();
            }
        }
        assert!(n >= 3);
    }
}

/// Random grasps (palm on a sphere of directions around the object, random spread and
/// pre-shape, random perturbations) on a sphere, a box and a thin plate: no failure status,
/// nothing penetrates, every finger settles: 300 simulations in release, 45 in debug builds.
#[test]
fn pipeline_random_grasps_sweep() {
    let per_object = if cfg!(debug_assertions) { 15 } else { 100 };
    let hand = barrett_bh8_280();
    let objects = [
        obj(icosphere([0.0; 3], 0.035, 4)),
        obj(cuboid([0.0; 3], [0.05, 0.02, 0.03])),
        obj(cuboid([0.0; 3], [0.001, 0.06, 0.04])),
    ];
    let mut rnd = uniform(12345);
    let mut counts = std::collections::BTreeMap::new();
    for (oi, o) in objects.iter().enumerate() {
        for _ in 0..per_object {
            let (u, v) = (rnd(), rnd());
            let (th, ph) = ((1.0 - 2.0 * u).acos(), 2.0 * PI * v);
            let dir = Vector3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos());
            let rot = UnitQuaternion::rotation_between(&Vector3::z(), &-dir)
                .unwrap_or_else(|| UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI))
                * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 2.0 * PI * rnd());
            let pose = Isometry3::from_parts(Translation3::from(dir * (0.08 + 0.05 * rnd())), rot);
            let dofs = [PI * rnd(), 1.2 * rnd(), 1.2 * rnd(), 1.2 * rnd()];
            let frame = ErrorFrame::new(Vector3::z(), Point3::origin()).unwrap();
            let p = Perturbation::new(
                frame,
                0.02 * rnd() - 0.01,
                0.02 * rnd() - 0.01,
                0.7 * rnd() - 0.35,
            );
            let r = simulate(&hand, o, &grasp(pose, dofs), &p, &opts());
            *counts.entry((oi, r.status.as_str())).or_insert(0) += 1;
            assert!(
                matches!(r.status, SimStatus::Ok | SimStatus::NoContact),
                "object {oi}: {}",
                show(&r)
            );
            assert_settled(&hand, o, &r);
        }
    }
    eprintln!("{counts:?}");
}

/// Shared read-only across rayon workers: the same results as sequentially, in any order.
#[test]
fn pipeline_parallel_matches_sequential() {
    use rayon::prelude::*;
    let hand = barrett_bh8_280();
    let o = obj(icosphere([0.0; 3], 0.04, 2));
    let g = grasp(from_above(0.1), [0.2, 0.1, 0.1, 0.1]);
    let frame = ErrorFrame::new(Vector3::z(), Point3::origin()).unwrap();
    let ps: Vec<Perturbation> = (0..12)
        .map(|k| {
            Perturbation::new(
                frame,
                0.002 * (k % 4) as f64 - 0.003,
                0.001 * k as f64 - 0.005,
                0.05 * k as f64 - 0.3,
            )
        })
        .collect();
    let seq: Vec<String> = ps
        .iter()
        .map(|p| format!("{:?}", simulate(&hand, &o, &g, p, &opts())))
        .collect();
    let par: Vec<String> = ps
        .par_iter()
        .map(|p| format!("{:?}", simulate(&hand, &o, &g, p, &opts())))
        .collect();
    assert_eq!(seq, par);
}

/// An open (non-watertight) mesh: a box without its bottom face. Still simulated, no failure.
#[test]
fn pipeline_open_mesh() {
    let hand = barrett_bh8_280();
    let (v, mut t) = cuboid([0.0, 0.0, -0.06], [0.03, 0.03, 0.06]);
    t.drain(0..2); // the -z face
    let o = GraspObject::new(v, t).unwrap();
    assert!(!o.is_watertight());
    let r = simulate(
        &hand,
        &o,
        &grasp(from_above(0.05), [0.0; 4]),
        &Perturbation::none(),
        &opts(),
    );
    assert_eq!(r.status, SimStatus::Ok, "{}", show(&r));
    assert!(r.force_closure, "{}", show(&r));
    assert_settled(&hand, &o, &r);
}

/// Two 40 mm cubes 30 mm apart along x, as one mesh: not convex, so its hull bound is 0 in
/// the slot between them and the casts fall back to the mesh there.
fn two_cubes() -> GraspObject {
    let (mut v, mut t) = cuboid([-0.035, 0.0, -0.02], [0.02, 0.02, 0.02]);
    let (v2, t2) = cuboid([0.035, 0.0, -0.02], [0.02, 0.02, 0.02]);
    let off = v.len() as u32;
    v.extend(v2);
    t.extend(t2.into_iter().map(|f| [f[0] + off, f[1] + off, f[2] + off]));
    GraspObject::new(v, t).unwrap()
}

/// The hull bound of the casts never exceeds the true gap (convex or not, cold or warm
/// started), and on convex objects it is within its GJK tolerance of it; the hull's upper
/// bound, where offered, is within GAP_EPS_M above the gap.
#[test]
fn hull_gap_bounds_the_mesh_gap() {
    let hand = barrett_bh8_280();
    let (hv, ht) = crate::shapes::tool_handle(30, 15);
    let objects = [
        (obj(icosphere([0.0; 3], 0.035, 3)), true),
        (obj(cuboid([0.0; 3], [0.05, 0.02, 0.03])), true),
        (obj(cuboid([0.0; 3], [0.001, 0.06, 0.04])), true),
        (GraspObject::new(hv, ht).unwrap(), true),
        (two_cubes(), false),
        // convex pieces: the least bound over their hulls is the gap
        (
            obj(crate::object::test_meshes::box_hammer(
                0.04, 0.015, 0.03, 0.01, 0.15,
            )),
            true,
        ),
    ];
    let mut rnd = uniform(99u64);
    let id = Isometry3::identity();
    let (mut n, mut near, mut uppers, mut hammer_uppers) = (0, 0, 0, 0);
    for (oi, (o, convex)) in objects.iter().enumerate() {
        assert!(o.convex_hull().is_some(), "object {oi}");
        for l in 0..hand.num_links() {
            for part in hand.link(l).unwrap().parts() {
                let shape = part.collider().as_ref();
                let local = shape.compute_local_aabb();
                let slot: Vec<_> = (0..o.convex_pieces().len().max(1))
                    .map(|_| std::cell::Cell::new(super::scene::HullHint::default()))
                    .collect();
                let mut pose = Isometry3::from_parts(
                    Translation3::new(0.1 * rnd() - 0.05, 0.1 * rnd() - 0.05, 0.1 * rnd() - 0.05),
                    UnitQuaternion::from_scaled_axis(
                        Vector3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5) * 6.0,
                    ),
                );
                // A random walk of small moves: the warm start carries over between them.
                for _ in 0..40 {
                    let step = Isometry3::from_parts(
                        Translation3::new(
                            0.004 * rnd() - 0.002,
                            0.004 * rnd() - 0.002,
                            0.004 * rnd() - 0.002,
                        ),
                        UnitQuaternion::from_scaled_axis(
                            Vector3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5) * 0.1,
                        ),
                    );
                    pose = step * pose;
                    let d = parry3d_f64::query::distance(&id, o.mesh(), &pose, shape).unwrap();
                    let hg = super::scene::hull_gap(o, shape, &local, &pose, &slot);
                    let h = hg.lower;
                    // Where it is offered, the hull's upper bound is the gap to the walk's accuracy.
                    if let Some((u, _)) = super::scene::hull_upper(o, &hg) {
                        assert!(
                            u >= d - 1e-12 && u <= d + super::scene::GAP_EPS_M + 1e-12,
                            "object {oi} link {l}: upper {u}, gap {d}"
                        );
                        uppers += 1;
                        hammer_uppers += (oi + 1 == objects.len()) as usize;
                    }
                    let cold = super::scene::hull_gap(
                        o,
                        shape,
                        &local,
                        &pose,
                        &vec![std::cell::Cell::new(Default::default()); slot.len()],
                    )
                    .lower;
                    for b in [h, cold] {
                        assert!(
                            b <= d + 1e-12,
                            "object {oi} link {l}: hull bound {b} above the gap {d}"
                        );
                        if *convex && d > 0.0 {
                            assert!(
                                b >= d - (1e-2 * d + 1e-6) - 1e-8,
                                "object {oi} link {l}: hull bound {b}, gap {d}"
                            );
                        }
                    }
                    n += 1;
                    near += (d < 0.005) as usize;
                }
            }
        }
    }
    assert!(
        n > 1000 && near > 50 && uppers > 20 && hammer_uppers > 0,
        "{n} poses, {near} near, {uppers} upper bounds ({hammer_uppers} on the box hammer)"
    );
}

/// A convex part turned by `rot` with its lowest point along the normal of the face that `r`
/// (in [0, 1)) picks put `lift` metres above that face's centroid: the pose and the unit
/// normal.
pub(super) fn part_over_face(
    o: &GraspObject,
    shape: &dyn parry3d_f64::shape::Shape,
    r: f64,
    rot: UnitQuaternion<f64>,
    lift: f64,
) -> (Isometry3<f64>, Vector3<f64>) {
    let (verts, tris) = (o.vertices(), o.triangles());
    let f = tris[(r * tris.len() as f64) as usize % tris.len()];
    let [a, b, c] = f.map(|i| verts[i as usize]);
    let nrm = (b - a).cross(&(c - a)).normalize();
    let centre = Point3::from((a.coords + b.coords + c.coords) / 3.0);
    let sm = shape.as_support_map().expect("a convex part");
    let low = rot * sm.local_support_point(&(rot.inverse() * -nrm));
    (
        Isometry3::from_parts(Translation3::from(centre + nrm * lift - low), rot),
        nrm,
    )
}

/// A bumpy ball of 20k small triangles (no long strips): its exact walks take the OBB tree
/// over its own triangles.
fn bumpy_ball() -> GraspObject {
    bumpy_ball_of(5)
}

/// The bumpy ball on an icosphere of `level` subdivisions (20 * 4^level triangles).
fn bumpy_ball_of(level: u32) -> GraspObject {
    let (v, t) = icosphere([0.0; 3], 1.0, level);
    let v = v
        .into_iter()
        .map(|p| {
            let r = 0.04 * (1.0 + 0.1 * (5.0 * p[2].acos()).sin() * (4.0 * p[1].atan2(p[0])).sin());
            [p[0] * r, p[1] * r, p[2] * r]
        })
        .collect();
    let o = GraspObject::new(v, t).unwrap();
    assert!(!o.walk_tree().split() && o.exact_walk_tree().obb.is_some());
    o
}

/// An ellipsoid (30 x 50 x 80 mm) of 16 bands by 600 sectors: 18,000 long thin triangles
/// tilted off the axes all around, none much longer than the others (so none is split).
fn band_ellipsoid() -> GraspObject {
    let (bands, sectors) = (16u32, 600u32);
    let mut v = vec![[0.0, 0.0, 0.08]];
    for i in 1..bands {
        let th = PI * i as f64 / bands as f64;
        for j in 0..sectors {
            let ph = 2.0 * PI * j as f64 / sectors as f64;
            v.push([
                0.03 * th.sin() * ph.cos(),
                0.05 * th.sin() * ph.sin(),
                0.08 * th.cos(),
            ]);
        }
    }
    v.push([0.0, 0.0, -0.08]);
    let ring = |i: u32, j: u32| 1 + (i - 1) * sectors + j % sectors;
    let south = v.len() as u32 - 1;
    let mut t = Vec::new();
    for j in 0..sectors {
        t.push([0, ring(1, j), ring(1, j + 1)]);
        for i in 1..bands - 1 {
            t.push([ring(i, j), ring(i + 1, j), ring(i + 1, j + 1)]);
            t.push([ring(i, j), ring(i + 1, j + 1), ring(i, j + 1)]);
        }
        t.push([ring(bands - 1, j), south, ring(bands - 1, j + 1)]);
    }
    GraspObject::new(v, t).unwrap()
}

/// The final contacts' triangle search returns every triangle within its distance of the
/// part (parry's distance), over each of its trees: the OBB tree on a mesh of long tilted
/// bands and on a fine bumpy ball, the BVH on a coarser one and the split tree on a cylinder
/// of strips; every Barrett part, 8 placements each from 0.2 mm into a random face (no plane:
/// GJK finds the shapes overlapping) to 1 mm off it, at the contact threshold and at 1 mm;
/// without the supporting plane, with it at the face below the part (the pipeline's closest
/// triangle) and at a random triangle (a stale hint). The plane at the face keeps at most 3 in
/// 5 of the triangles on the bands, 9 in 10 on the bumpy balls and fewer on the strips; the
/// stale one fewer on each object (any plane the part lies below is sound).
#[test]
fn triangle_search_holds_every_triangle_within_reach() {
    use parry3d_f64::bounding_volume::BoundingVolume;
    let hand = barrett_bh8_280();
    let (cv, ct) = crate::shapes::strip_cylinder(0.015, 0.2, 160, 4);
    let objects = [
        band_ellipsoid(),
        bumpy_ball(),
        bumpy_ball_of(4),
        GraspObject::new(cv, ct).unwrap(),
    ];
    assert!(objects[0].near_obb().is_some() && objects[1].near_obb().is_some());
    assert!(objects[2].near_obb().is_none() && objects[3].near_obb().is_none());
    assert!(objects[3].walk_tree().split());
    let mut rnd = uniform(23);
    let id = Isometry3::identity();
    let mut within = [0usize; 4];
    // (triangles listed without a plane, with the face's, with the stale one's)
    let mut listed = [[0usize; 3]; 4];
    for (oi, o) in objects.iter().enumerate() {
        let boxes: Vec<_> = (0..o.triangles().len() as u32)
            .map(|t| o.mesh().triangle(t).local_aabb())
            .collect();
        for l in 0..hand.num_links() {
            for part in hand.link(l).unwrap().parts() {
                let shape = part.collider().as_ref();
                for _ in 0..8 {
                    let rot = UnitQuaternion::from_scaled_axis(
                        Vector3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5) * 6.0,
                    );
                    let r = rnd();
                    // (up to 0.2 mm into the face too: GJK then finds no direction, no plane)
                    let (pose, _) = part_over_face(o, shape, r, rot, 1.2e-3 * rnd() - 0.2e-3);
                    let n = o.triangles().len();
                    let below = (r * n as f64) as usize % n;
                    let stale = (rnd() * n as f64) as usize % n;
                    for (k, dist) in [u32::MAX, below as u32, stale as u32]
                        .into_iter()
                        .enumerate()
                        .flat_map(|p| [CONTACT_THRESHOLD_M, 1e-3].map(|d| (p, d)))
                    {
                        let mut got = Vec::new();
                        super::scene::triangles_near(o, shape, &pose, dist, k.1, &mut got);
                        listed[oi][k.0] += got.len();
                        let set: std::collections::HashSet<u32> = got.iter().copied().collect();
                        assert_eq!(set.len(), got.len(), "object {oi}: a triangle twice");
                        let reach = shape.compute_aabb(&pose).loosened(dist);
                        for (t, b) in boxes.iter().enumerate() {
                            if !b.intersects(&reach) {
                                continue;
                            }
                            let tri = o.mesh().triangle(t as u32);
                            let d = parry3d_f64::query::distance(&id, &tri, &pose, shape).unwrap();
                            if d <= dist {
                                assert!(
                                    set.contains(&(t as u32)),
                                    "object {oi} link {l}: triangle {t} at {d} m not found within {dist} m"
                                );
                                within[oi] += 1;
                            }
                        }
                    }
                }
            }
        }
    }
    assert!(
        within.iter().all(|&n| n > 500),
        "{within:?} triangles within reach"
    );
    assert!(
        5 * listed[0][1] <= 3 * listed[0][0]
            && (1..3).all(|k| 10 * listed[k][1] <= 9 * listed[k][0])
            && listed[3][1] < listed[3][0]
            && listed.iter().all(|l| l[2] < l[0]),
        "{listed:?} triangles listed"
    );
}

/// The meshes the gap and time-of-impact walks are checked on: faces split into many coplanar
/// triangles, a fine sphere, a tool handle, a non-convex pair of cubes, a cylinder of
/// full-length strips (whose walk tree is split into pieces) and a fine bumpy ball.
fn near_surface_objects() -> [GraspObject; 7] {
    let (hv, ht) = crate::shapes::tool_handle(30, 15);
    let (cv, ct) = crate::shapes::strip_cylinder(0.015, 0.2, 160, 4);
    let strips = GraspObject::new(cv, ct).unwrap();
    assert!(strips.walk_tree().split());
    [
        obj(gridded_box([0.03, 0.02, 0.025], 8)),
        obj(icosphere([0.0; 3], 0.035, 4)),
        GraspObject::new(hv, ht).unwrap(),
        two_cubes(),
        strips,
        tilted_strips_and_ball(),
        bumpy_ball(),
    ]
}

/// A cylinder of 200 mm strips tilted off the object's axes, beside a fine ball whose small
/// triangles make the strips 13 pieces each: a mesh mostly of pieces, whose exact walks take
/// the OBB tree (an axis-aligned box of a patch of the tilted strips is thick).
fn tilted_strips_and_ball() -> GraspObject {
    let (mut v, mut t) = crate::shapes::strip_cylinder(0.015, 0.2, 160, 1);
    let (bv, bt) = icosphere([0.16, 0.0, 0.0], 0.01, 3);
    let off = v.len() as u32;
    v.extend(bv);
    t.extend(bt.into_iter().map(|f| [f[0] + off, f[1] + off, f[2] + off]));
    let r = UnitQuaternion::from_euler_angles(0.3, 0.5, 0.7);
    let v = v
        .into_iter()
        .map(|p| (r * Point3::from(p)).coords.into())
        .collect();
    let o = GraspObject::new(v, t).unwrap();
    assert!(o.walk_tree().split() && o.exact_walk_tree().obb.is_some());
    o
}

/// Every gap walk of one kind (`exact` or the cheap bound) over every Barrett part but the
/// cylinders, 25 placements each within `max_lift_m` of a random face of each of the
/// near-surface objects, warm-started from the part's previous placement: calls
/// `check(object index, link, walk's gap, parry's distance)`.
fn gap_walks_against_parry(
    seed: u64,
    max_lift_m: f64,
    exact: bool,
    mut check: impl FnMut(usize, usize, f64, f64),
) {
    let hand = barrett_bh8_280();
    let mut rnd = uniform(seed);
    let id = Isometry3::identity();
    for (oi, o) in near_surface_objects().iter().enumerate() {
        for l in 0..hand.num_links() {
            for part in hand.link(l).unwrap().parts() {
                let shape = part.collider().as_ref();
                if shape.as_cylinder().is_some() {
                    continue;
                }
                let mut hint = u32::MAX;
                for _ in 0..25 {
                    let rot = UnitQuaternion::from_scaled_axis(
                        Vector3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5) * 6.0,
                    );
                    let (pose, _) = part_over_face(o, shape, rnd(), rot, max_lift_m * rnd());
                    let d = parry3d_f64::query::distance(&id, o.mesh(), &pose, shape).unwrap();
                    let g = super::scene::gap_walk(o, shape, &pose, &mut hint, exact);
                    check(oi, l, g, d);
                }
            }
        }
    }
}

/// The exact gap walk (warm-started from the previous placement's closest triangle) is within
/// [GAP_EPS_M] above parry's own mesh distance and never below it, for Barrett parts held
/// within a millimetre of the surface (where the casts use it): over faces split into many
/// coplanar triangles, a fine sphere, a tool handle, a non-convex pair of cubes and a cylinder
/// of full-length strips (split into pieces in the walk tree).
#[test]
fn exact_gap_walk_matches_parry_distance() {
    let (mut n, mut near) = (0, 0);
    gap_walks_against_parry(7, 1e-3, true, |oi, l, g, d| {
        let g = g.max(0.0);
        assert!(
            g >= d - 1e-12 && g <= d + super::scene::GAP_EPS_M + 1e-12,
            "object {oi} link {l}: walk {g}, parry {d}"
        );
        n += 1;
        near += (d > 0.0 && d < 1e-3) as usize;
    });
    assert!(n > 500 && near > 200, "{n} poses, {near} within 1 mm");
}

/// The exact gap walk resumed from the part's last walk front is within [GAP_EPS_M] (without
/// a window) above parry's mesh distance and never below it, along paths of Barrett parts over the
/// near-surface objects: steps of up to 1.5 mm and 3 degrees that keep the part within 2 mm
/// of the surface, with a jump to a new face now and then (most of the cut costed again).
/// Walks for a stop window (a cast's, or 0) are within their `walk_slack` above it, with the
/// windows mixed along a path: a cut made for one window serves the next walk's.
#[test]
fn resumed_gap_walk_matches_parry_distance() {
    let hand = barrett_bh8_280();
    let mut rnd = uniform(23);
    let id = Isometry3::identity();
    let (mut n, mut resumed, mut near, mut slack) = (0, 0, 0, 0);
    for o in near_surface_objects() {
        assert!(o.exact_walk_tree().obb.is_some());
        for l in 0..hand.num_links() {
            for part in hand.link(l).unwrap().parts() {
                let shape = part.collider().as_ref();
                if shape.as_cylinder().is_none() {
                    let (mut hint, mut front) = (u32::MAX, super::scene::WalkFront::default());
                    let mut pose = Isometry3::identity();
                    let mut far = true;
                    for k in 0..200 {
                        if far || k % 50 == 0 {
                            let rot = UnitQuaternion::from_scaled_axis(
                                Vector3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5) * 6.0,
                            );
                            pose = part_over_face(&o, shape, rnd(), rot, 1e-3 * rnd()).0;
                        } else {
                            let step = Vector3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5);
                            let turn = Vector3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5);
                            let c = pose * shape.compute_local_aabb().center();
                            pose = Isometry3::rotation_wrt_point(
                                UnitQuaternion::from_scaled_axis(turn * 0.06),
                                c,
                            ) * Translation3::from(step * 1.5e-3)
                                * pose;
                        }
                        let d = parry3d_f64::query::distance(&id, o.mesh(), &pose, shape).unwrap();
                        far = !(d > 0.0 && d < 2e-3);
                        if far {
                            continue;
                        }
                        let before = front.resumes;
                        let window = [f64::INFINITY, 5e-5, 0.0][k % 3];
                        let g = super::scene::mesh_gap_from(
                            &o,
                            shape,
                            part.face_planes(),
                            &pose,
                            &mut hint,
                            &mut front,
                            window,
                        );
                        let within = super::scene::walk_slack(g, window);
                        assert!(
                            g >= d - 1e-12 && g <= d + within + 1e-12,
                            "link {l} step {k} window {window}: walk {g}, parry {d}"
                        );
                        slack += (g > d + super::scene::GAP_EPS_M + 1e-12) as usize;
                        n += 1;
                        resumed += (front.resumes > before) as usize;
                        near += (d < 5e-4) as usize;
                    }
                }
            }
        }
    }
    assert!(
        n > 300 && resumed > n / 3 && near > 50 && slack > 0,
        "{n} walks, {resumed} resumed, {near} near, {slack} used the far slack"
    );
}

/// The cheap lower-bound walk never exceeds parry's mesh distance, for Barrett parts held
/// up to 5 mm off the surface of the same meshes; and over the cylinder of full-length
/// strips it stays useful: a strip's own box-axis separation from a link lying across it is
/// near zero whatever the gap, and the casts then take an exact walk at every step, so each
/// piece of a split triangle stands for itself with its own box's bound.
#[test]
fn cheap_gap_walk_bounds_parry_distance_from_below() {
    let (mut n, mut ratios) = (0, Vec::new());
    gap_walks_against_parry(11, 5e-3, false, |oi, l, lb, d| {
        assert!(
            lb <= d + 1e-12,
            "object {oi} link {l}: bound {lb}, parry {d}"
        );
        if oi == 4 && d > 1e-3 {
            ratios.push(lb / d);
        }
        n += 1;
    });
    assert!(
        n > 500 && ratios.len() > 100,
        "{n} poses, {} over strips",
        ratios.len()
    );
    // (with the strips' own separation alone: 25 of 239 zero, median bound / gap 0.94; with
    // the pieces' bounds: 9, 0.98)
    let zero = ratios.iter().filter(|&&r| r <= 0.0).count();
    ratios.sort_by(f64::total_cmp);
    let median = ratios[ratios.len() / 2];
    assert!(
        zero * 100 <= 6 * ratios.len() && median >= 0.96,
        "strips 1-5 mm off: {zero} of {} bounds zero, median bound / gap {median}",
        ratios.len()
    );
}

/// The time-of-impact walk stops where parry's own shape cast says, within what its cube
/// dilation and pruning allow: for every Barrett part translating toward a gridded box, a
/// fine sphere, a tool handle and two cubes (from 1-20 mm off, up to 60 degrees oblique), the
/// stop lies between parry's first time at a distance of sqrt(3) c and at c, plus the
/// pruning's c / 20; a walk that finds no stop is one where parry finds none either.
#[test]
fn time_of_impact_walk_matches_parry_shape_cast() {
    use parry3d_f64::query::{cast_shapes, ShapeCastOptions};
    let hand = barrett_bh8_280();
    let objects = near_surface_objects();
    let mut rnd = uniform(5u64);
    let id = Isometry3::identity();
    let c = 27.5e-6;
    let (s_max, eta) = (0.05, c / 20.0);
    let (mut hits, mut misses) = (0, 0);
    for (oi, o) in objects.iter().enumerate() {
        for l in 0..hand.num_links() {
            for part in hand.link(l).unwrap().parts() {
                let shape = part.collider().as_ref();
                for k in 0..10 {
                    let rot = UnitQuaternion::from_scaled_axis(
                        Vector3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5) * 6.0,
                    );
                    let r = rnd();
                    let face = (r * o.triangles().len() as f64) as u32 % o.triangles().len() as u32;
                    let (pose, nrm) = part_over_face(o, shape, r, rot, 1e-3 + 0.019 * rnd());
                    let tilt = UnitQuaternion::from_scaled_axis(
                        Vector3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5).normalize()
                            * (PI / 3.0 * rnd()),
                    );
                    let dir = tilt * -nrm;
                    let cast = |target: f64| {
                        let opts = ShapeCastOptions {
                            max_time_of_impact: s_max,
                            target_distance: target,
                            stop_at_penetration: true,
                            compute_impact_geometry_on_penetration: false,
                        };
                        cast_shapes(&id, &Vector3::zeros(), o.mesh(), &pose, &dir, shape, opts)
                            .unwrap()
                            .map(|h| h.time_of_impact)
                    };
                    let (t_c, t_3) = (cast(c), cast(3f64.sqrt() * c));
                    // (any triangle may come as the hint: none, one at random, the one the
                    // part was placed over)
                    let hint = match k % 3 {
                        0 => u32::MAX,
                        1 => (rnd() * o.triangles().len() as f64) as u32,
                        _ => face,
                    };
                    let Ok(s) = super::scene::mesh_toi(o, shape, &pose, &dir, s_max, c, hint)
                    else {
                        continue; // a failed walk falls back to the cast's steps
                    };
                    match s {
                        Some(s) => {
                            let lo = t_3.unwrap_or(s_max);
                            let hi = t_c.unwrap_or(s_max);
                            assert!(
                                s >= lo - 1e-9 && s <= hi + eta + 1e-9,
                                "object {oi} link {l}: stop {s}, parry {t_3:?} .. {t_c:?}"
                            );
                            hits += 1;
                        }
                        None => {
                            assert!(
                                t_c.is_none_or(|t| t >= s_max - eta),
                                "object {oi} link {l}: no stop, parry {t_c:?}"
                            );
                            misses += 1;
                        }
                    }
                }
            }
        }
    }
    assert!(hits > 200 && misses > 5, "{hits} stops, {misses} misses");
}

/// `part_within` answers "gap <= d" as parry's distance does, up to GAP_EPS_M: for every
/// Barrett part (the 90 mm wrist cylinder too) held from 1 mm into (overlapping: within any
/// threshold, 0 too) to 6 mm over the surface of a gridded
/// box, a fine sphere, a tool handle and two cubes, at thresholds of 0, 0.1, 1.5 and 4 mm
/// (the last two beyond the 1 mm of the cheap bound's cut-off: once a part farther than that
/// counted as within any threshold of at least 1 mm).
#[test]
fn part_within_decides_the_gap_like_parry() {
    let hand = barrett_bh8_280();
    let objects = near_surface_objects();
    let mut rnd = uniform(11u64);
    let id = Isometry3::identity();
    let eps = super::scene::GAP_EPS_M;
    let (mut yes, mut no, mut far_no, mut overlap) = (0, 0, 0, 0);
    for (oi, o) in objects.iter().enumerate() {
        for l in 0..hand.num_links() {
            for part in hand.link(l).unwrap().parts() {
                let shape = part.collider().as_ref();
                for _ in 0..12 {
                    let rot = UnitQuaternion::from_scaled_axis(
                        Vector3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5) * 6.0,
                    );
                    // (from 1 mm into the surface, overlapping it, to 6 mm off)
                    let (pose, _) = part_over_face(o, shape, rnd(), rot, 7e-3 * rnd() - 1e-3);
                    let d = parry3d_f64::query::distance(&id, o.mesh(), &pose, shape).unwrap();
                    overlap += (d == 0.0) as usize;
                    for th in [0.0, 1e-4, 1.5e-3, 4e-3] {
                        let w = super::scene::part_within(o, shape, &pose, th);
                        if d <= th - 1e-12 || d == 0.0 {
                            assert!(w, "object {oi} link {l}: gap {d} <= {th} not within");
                            yes += 1;
                        } else if d > th + eps + 1e-12 {
                            assert!(!w, "object {oi} link {l}: gap {d} > {th} within");
                            no += 1;
                            far_no += (th >= 1e-3 && d > 1e-3) as usize;
                        }
                    }
                }
            }
        }
    }
    assert!(
        yes > 300 && no > 300 && far_no > 50 && overlap > 50,
        "{yes} within, {no} not, {far_no} far, {overlap} overlapping"
    );
}

/// A flat mesh (an open square): its hull is a flat polygon, still a sound bound; simulated
/// without failure.
#[test]
fn flat_mesh_hull_bound() {
    let v = vec![
        [-0.03, -0.03, 0.0],
        [0.03, -0.03, 0.0],
        [0.03, 0.03, 0.0],
        [-0.03, 0.03, 0.0],
    ];
    let o = GraspObject::new(v, vec![[0, 1, 2], [0, 2, 3]]).unwrap();
    let hand = barrett_bh8_280();
    for z in [0.02, 0.005, -0.01] {
        let part = &hand.link(0).unwrap().parts()[0];
        let pose = Isometry3::translation(0.01, 0.0, z);
        let shape = part.collider().as_ref();
        let local = shape.compute_local_aabb();
        let h = super::scene::hull_gap(&o, shape, &local, &pose, &[Default::default()]).lower;
        let d = parry3d_f64::query::distance(
            &Isometry3::identity(),
            o.mesh(),
            &pose,
            part.collider().as_ref(),
        )
        .unwrap();
        assert!(h <= d + 1e-12, "z {z}: hull bound {h}, gap {d}");
    }
    let r = simulate(
        &hand,
        &o,
        &grasp(from_above(0.05), [0.0; 4]),
        &Perturbation::none(),
        &opts(),
    );
    assert!(
        !matches!(r.status, SimStatus::CollisionFailed),
        "{}",
        show(&r)
    );
}

/// Grasps from above over the slot of a non-convex object: the casts leave the hull bound
/// for the mesh walk there; nothing penetrates and every finger settles.
#[test]
fn pipeline_non_convex_object_settles() {
    let hand = barrett_bh8_280();
    let o = two_cubes();
    let frame = ErrorFrame::new(Vector3::z(), Point3::origin()).unwrap();
    for k in 0..8 {
        let p = Perturbation::new(
            frame,
            0.003 * (k % 3) as f64 - 0.003,
            0.002 * (k % 4) as f64 - 0.003,
            0.1 * k as f64 - 0.35,
        );
        for dofs in [[0.0, 0.2, 0.2, 0.2], [PI / 2.0, 0.3, 0.3, 0.3]] {
            let r = simulate(&hand, &o, &grasp(from_above(0.08), dofs), &p, &opts());
            assert!(
                matches!(r.status, SimStatus::Ok | SimStatus::NoContact),
                "{}",
                show(&r)
            );
            assert_settled(&hand, &o, &r);
        }
    }
}

/// A parallel-jaw gripper: palm box, two box fingers on prismatic joints 58.4 mm above the
/// palm sliding along the palm's +-y (the second coupled to the first), opening 0-40 mm;
/// the DOF is the negated opening (closing = toward its max, 0).
fn gripper() -> crate::hand::HandModel {
    use crate::hand::{Chain, Dh, Dof, HandModel, Joint, JointKind, Link, LinkShape};
    let bx = |c: [f64; 3], h: [f64; 3]| {
        (
            Isometry3::translation(c[0], c[1], c[2]),
            LinkShape::Box {
                half_extents: Vector3::new(h[0], h[1], h[2]),
            },
        )
    };
    let palm = Link::new("palm", vec![bx([0.0, 0.0, 0.0292], [0.025, 0.1, 0.0292])]).unwrap();
    // DH frame z along the slide: the chain base turns palm +y (or -y) onto z.
    let finger = |name: &str, side: f64| Chain {
        name: name.into(),
        base: Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 0.0584),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), if side < 0.0 { PI } else { 0.0 })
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
        // link frame: z = the slide (palm +-y), -y = palm z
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
        vec![finger("f1", 1.0), finger("f2", -1.0)],
        vec![dof],
        Vector3::z(),
        0.5,
    )
    .unwrap()
}

#[test]
fn pipeline_gripper_closes_on_box_with_exact_stops() {
    let h = gripper();
    // The DH chain puts finger 1 on palm +y: at opening q its inner face is at y = q.
    let q = 0.013;
    let poses = h.link_poses(&[-q]).unwrap();
    let inner = poses[1] * Point3::new(0.0, -0.027, 0.0);
    assert!(
        (inner - Point3::new(0.0, q, 0.0584 + 0.027)).norm() < 1e-12,
        "{inner:?}"
    );
    let o = obj(cuboid([0.0; 3], [0.015, 0.02, 0.03]));
    let g = Grasp {
        pregrasp_pose: from_above(0.1004),
        pregrasp_dofs: vec![-0.04],
        final_dofs: None,
        planned_contacts: vec![],
    };
    let r = simulate(&h, &o, &g, &Perturbation::none(), &never_2b());
    assert_eq!(r.status, SimStatus::Ok, "{}", show(&r));
    assert!(
        r.fingers
            .iter()
            .all(|f| f.stop == close::FingerStop::ContactDistal),
        "{}",
        show(&r)
    );
    // Each jaw stops in the gap window off its face (y = +-20 mm), on both sides.
    let t = crate::defaults::CONTACT_THRESHOLD_M;
    for &j in &r.joints {
        assert!(
            j >= 0.02 + t / 4.0 - 1e-9 && j <= 0.02 + t / 2.0 + 1e-9,
            "{}",
            show(&r)
        );
    }
    assert_eq!(r.initial_dofs, vec![-0.04]); // phase 1a: the jaws open fully
    for c in &r.contacts {
        assert!(
            (c.point.y.abs() - 0.02).abs() < 1e-9
                && (c.gap_m - (r.joints[c.link - 1] - 0.02)).abs() < 1e-9
        );
        assert!(
            (c.normal.y + c.point.y.signum()).abs() < 1e-9,
            "{}",
            show(&r)
        );
    }
    assert!(
        r.force_closure && r.max_penetration_m.unwrap() == 0.0,
        "{}",
        show(&r)
    );
    // Nothing between the jaws: they close exactly onto their limit.
    let g = Grasp {
        pregrasp_pose: Translation3::new(0.5, 0.0, 0.0) * from_above(0.1004),
        ..g
    };
    let r = simulate(&h, &o, &g, &Perturbation::none(), &never_2b());
    assert_eq!(r.status, SimStatus::NoContact, "{}", show(&r));
    assert_eq!(
        (r.joints.clone(), r.dofs.clone()),
        (vec![0.0, 0.0], vec![0.0])
    );
    assert!(r
        .fingers
        .iter()
        .all(|f| f.stop == close::FingerStop::JointLimit));
}

/// The point queries on the walk tree answer as parry's own projection on the mesh: the
/// closest distance (and nothing when it is beyond the limit) and inside or not, at points
/// near and on the surfaces of the walk meshes (pieces of long strips included) and far off.
#[test]
fn point_queries_on_the_walk_tree_match_parry_projection() {
    use parry3d_f64::query::PointQueryWithLocation;
    let mut rnd = uniform(11u64);
    let mut inside = 0;
    for (oi, o) in near_surface_objects().iter().enumerate() {
        let b = o.mesh().local_aabb();
        let n = o.triangles().len() as u32;
        for k in 0..400 {
            // Half near a surface point (within 3 mm, either side), half anywhere in the box
            // grown by half its size.
            let p = if k % 2 == 0 {
                let t = o.mesh().triangle((rnd() * n as f64) as u32 % n);
                let (u, v) = (rnd(), rnd());
                let (u, v) = if u + v > 1.0 {
                    (1.0 - u, 1.0 - v)
                } else {
                    (u, v)
                };
                let q = t.a + (t.b - t.a) * u + (t.c - t.a) * v;
                let off = Vector3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5) * 6e-3;
                q + off * (k % 4) as f64 / 3.0
            } else {
                let c = b.center();
                let e = b.half_extents() * 1.5;
                c + Vector3::new(
                    (2.0 * rnd() - 1.0) * e.x,
                    (2.0 * rnd() - 1.0) * e.y,
                    (2.0 * rnd() - 1.0) * e.z,
                )
            };
            let (proj, _) = o.mesh().project_local_point_and_get_location(&p, true);
            let d = (proj.point - p).norm();
            let (dw, _) = super::scene::mesh_point_within(o, &p, f64::MAX).unwrap();
            assert!((dw - d).abs() <= 1e-12, "object {oi}: walk {dw}, parry {d}");
            // (the planner's closest point: parry's, not solid)
            let q = super::scene::mesh_closest_point(o, &p).unwrap();
            let qp = parry3d_f64::query::PointQuery::project_local_point(o.mesh(), &p, false).point;
            assert!(
                (q - qp).norm() <= 1e-9,
                "object {oi}: closest {q:?}, parry {qp:?}"
            );
            let lim = d * (0.5 + rnd());
            match super::scene::mesh_point_within(o, &p, lim) {
                Some((dl, _)) => assert!(lim >= d - 1e-12 && (dl - d).abs() <= 1e-12),
                None => assert!(lim < d + 1e-12),
            }
            if o.is_watertight() {
                let ins = super::scene::mesh_point_inside(o, &p);
                assert_eq!(ins, proj.is_inside, "object {oi} at {p:?} ({d} m off)");
                inside += ins as usize;
            }
        }
    }
    assert!(inside > 300, "{inside} points inside");
}

/// The slab time of two boxes is the first travel at which they overlap: they overlap there
/// (to rounding) and not 1 um of travel before; a miss never overlaps over a long range.
#[test]
fn box_translation_toi_is_the_first_overlap() {
    use parry3d_f64::bounding_volume::{Aabb, BoundingVolume};
    let mut rnd = uniform(11u64);
    let (mut hits, mut misses) = (0, 0);
    for _ in 0..2000 {
        let mut pt = |s: f64| Point3::new(s * (rnd() - 0.5), s * (rnd() - 0.5), s * (rnd() - 0.5));
        let (a, b) = (pt(0.2), pt(0.02));
        let part = Aabb::new(a, a + (pt(0.04) - Point3::origin()).abs());
        let c = pt(0.2);
        let obs = Aabb::new(c, c + (pt(0.1) - Point3::origin()).abs());
        // Half aimed near the obstacle, half anywhere; axis-aligned ones too (their zero
        // components take the other branch).
        let towards = obs.center() - part.center() + 5.0 * (b - Point3::origin());
        let d = if rnd() < 0.5 {
            towards
        } else {
            b - Point3::origin()
        }
        .normalize();
        let dir = if rnd() < 0.15 {
            Vector3::new(d.x.signum(), 0.0, 0.0)
        } else {
            d
        };
        let at = |t: f64| Aabb::new(part.mins + dir * t, part.maxs + dir * t);
        let t = scene::box_translation_toi(&part, &obs, &dir);
        if t.is_finite() {
            hits += 1;
            assert!(t >= 0.0);
            assert!(at(t).loosened(1e-12).intersects(&obs), "no overlap at {t}");
            if t > 1e-6 {
                assert!(!at(t - 1e-6).intersects(&obs), "overlap before {t}");
            } else {
                assert!(part.loosened(1e-6).intersects(&obs));
            }
        } else {
            misses += 1;
            assert!((0..=1000).all(|k| !at(k as f64 * 1e-3).intersects(&obs)));
        }
    }
    assert!(hits > 200 && misses > 200, "{hits} hits, {misses} misses");
}

/// The coarse boxes hold every triangle, are at most `COARSE_BOXES`, and keep two cubes
/// 30 mm apart in separate boxes (the gap between them is in none).
#[test]
fn coarse_boxes_hold_the_mesh_and_keep_parts_apart() {
    use parry3d_f64::bounding_volume::BoundingVolume;
    for o in [
        two_cubes(),
        obj(icosphere([0.0; 3], 0.05, 3)),
        obj(gridded_box([0.05, 0.03, 0.01], 8)),
    ] {
        let boxes = o.coarse_boxes();
        assert!(!boxes.is_empty() && boxes.len() <= crate::object::COARSE_BOXES);
        for i in 0..o.triangles().len() as u32 {
            let a = o.mesh().triangle(i).local_aabb();
            assert!(
                boxes.iter().any(|b| b.loosened(1e-12).contains(&a)),
                "triangle {i} is in no coarse box"
            );
        }
    }
    let o = two_cubes();
    let gap = Point3::new(0.0, 0.0, 0.0);
    assert!(o
        .coarse_boxes()
        .iter()
        .all(|b| !b.contains_local_point(&gap)));
}

/// The whole hand's translation stops at the first stop of any of its parts, whichever part
/// is cast first: at the stop no part is closer to the object than the target gap (parry's
/// distance), one is within the stop window, and no part came closer on the way there.
#[test]
fn hand_translation_stops_at_the_first_part() {
    use parry3d_f64::query::distance;
    use scene::{cast_hand_translation, HandState, Scene};
    let hand = barrett_bh8_280();
    let copts = crate::pipeline::collision::CollisionOptions::default();
    let mut rnd = uniform(17u64);
    let mut stops = 0;
    for o in [two_cubes(), obj(icosphere([0.0; 3], 0.04, 3))] {
        let scene = Scene::new(&hand, &o, copts, None).unwrap();
        for _ in 0..12 {
            let tilt =
                UnitQuaternion::from_scaled_axis(Vector3::new(rnd() - 0.5, rnd() - 0.5, 0.0) * 1.2);
            let palm = Isometry3::from_parts(
                Translation3::new(0.04 * (rnd() - 0.5), 0.04 * (rnd() - 0.5), 0.0),
                tilt * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI),
            );
            let a = palm.rotation * hand.approach();
            let palm = Translation3::from(-a * 0.2) * palm;
            let joints: Vec<f64> = vec![PI * rnd() / 2.0, 0.3 * rnd(), 0.3 * rnd(), 0.3 * rnd()];
            let Ok(state) = hand
                .joint_values(&joints)
                .and_then(|j| HandState::new(&hand, palm, j))
            else {
                continue;
            };
            let gaps = |t: f64| -> Vec<f64> {
                let mut s = HandState::new(
                    &hand,
                    Translation3::from(a * t) * palm,
                    state.joints.clone(),
                )
                .unwrap();
                s.refresh(&hand).unwrap();
                (0..hand.num_links())
                    .flat_map(|l| {
                        let lp = s.link_pose(l);
                        hand.link(l).unwrap().parts().iter().map(move |p| (lp, p))
                    })
                    .map(|(lp, p)| {
                        let pose = lp * p.collider_pose();
                        distance(
                            &pose,
                            p.collider().as_ref(),
                            &Isometry3::identity(),
                            o.mesh(),
                        )
                        .unwrap()
                    })
                    .collect()
            };
            let Some(hit) = cast_hand_translation(&scene, &state, &a, 0.4).unwrap() else {
                continue;
            };
            stops += 1;
            let slack = 1e-7;
            let at = gaps(hit.t);
            let least = at.iter().cloned().fold(f64::INFINITY, f64::min);
            assert!(
                least >= copts.target_gap_m - slack,
                "a part is {least} m away at the stop"
            );
            assert!(
                least <= copts.target_gap_m + copts.gap_tolerance_m + slack,
                "no part in the stop window at the stop: {least} m"
            );
            for k in 0..50 {
                let t = hit.t * k as f64 / 50.0;
                let g = gaps(t).into_iter().fold(f64::INFINITY, f64::min);
                assert!(g >= copts.target_gap_m - slack, "{g} m at {t} of {}", hit.t);
            }
        }
    }
    assert!(stops >= 10, "{stops} stops");
}
