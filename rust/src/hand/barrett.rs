//! The built-in Barrett BH8-280, the paper's hand: GraspIt!'s kinematics (DH chains, 4 DOFs,
//! 1:3 distal coupling with breakaway) and our own convex collision shapes sized from the
//! public envelopes (see `shared/notes/barrett-hand.md`).
//!
//! Frames. Palm: origin at the centre of the palm contact face, +z = approach, face at z = 0;
//! fingers 1 (+x) and 2 (-x) sit at y = +50 mm, finger 3 (the thumb) at y = -50 mm. In every
//! finger link frame (DH frame at the link's distal end) x runs along the link, z is the joint
//! axis and the grasping (inner) face is on +y: closing turns x toward +y.

use super::material::Material;
use super::model::{
    Chain, Dh, Dof, EigenGrasps, HandModel, Joint, JointKind, Link, LinkShape, VirtualContact,
};
use super::HandError;
use crate::defaults::MU;
use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};
use std::f64::consts::{FRAC_PI_2, PI};

/// Physical fingertip in the distal link frame (metres): 57 mm beyond the distal joint on
/// the link axis, 2 mm past the DH end frame (a = 55 mm).
pub const FINGERTIP_POINT_M: [f64; 3] = [0.002, 0.0, 0.0];
/// Inner (grasping) face of the proximal link: y = +14 mm in its link frame.
pub const PROXIMAL_INNER_FACE_Y_M: f64 = 0.014;
/// Inner (grasping) face of the distal link: y = +10.7 mm in its link frame.
pub const DISTAL_INNER_FACE_Y_M: f64 = 0.0107;

const MM: f64 = 1e-3;

fn deg(v: f64) -> f64 {
    v.to_radians()
}

fn pose_mm(t: [f64; 3], r: UnitQuaternion<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::new(t[0] * MM, t[1] * MM, t[2] * MM), r)
}

/// A convex prism: side profile `(x, y, half_width)` in mm, extruded +-half_width along z.
fn prism_mm(profile: &[(f64, f64, f64)]) -> LinkShape {
    let points = profile
        .iter()
        .flat_map(|&(x, y, w)| {
            [
                Point3::new(x * MM, y * MM, -w * MM),
                Point3::new(x * MM, y * MM, w * MM),
            ]
        })
        .collect();
    LinkShape::ConvexHull { points }
}

/// Housing of a finger's proximal joint, in a frame at the joint with x radially outward,
/// y = palm +z, z = joint axis: 23 mm along x, 25 mm wide, up to 12.8 mm above the palm face.
fn joint_housing() -> LinkShape {
    let w = 12.5;
    prism_mm(&[
        (-10.0, -11.0, w),
        (13.0, -11.0, w),
        (13.0, 10.8, w),
        (10.0, 13.8, w),
        (-7.0, 13.8, w),
        (-10.0, 10.8, w),
    ])
}

fn palm() -> Result<Link, HandError> {
    // Contact face: 88.6 x 53 mm rounded rectangle (corners chamfered 8 mm), 12 mm thick.
    let (hx, hy, c) = (44.3, 26.5, 8.0);
    let mut plate = Vec::new();
    for z in [0.0, -12.0] {
        for (sx, sy) in [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)] {
            plate.push(Point3::new(sx * hx * MM, sy * (hy - c) * MM, z * MM));
            plate.push(Point3::new(sx * (hx - c) * MM, sy * hy * MM, z * MM));
        }
    }
    Link::new(
        "palm",
        vec![
            (
                Isometry3::identity(),
                LinkShape::ConvexHull { points: plate },
            ),
            // Body / wrist: r 45 mm down to z = -83 mm.
            (
                pose_mm([0.0, 0.0, -47.5], UnitQuaternion::identity()),
                LinkShape::Cylinder {
                    half_height: 35.5 * MM,
                    radius: 45.0 * MM,
                },
            ),
            // Finger 3's proximal-joint housing, fixed to the palm (y -63..-40 mm, up to z 12.8).
            (finger3_base(), joint_housing()),
        ],
    )
    .map(|l| l.with_material(Some(Material::Plastic)))
}

fn knuckle(name: &str) -> Result<Link, HandError> {
    Link::new(
        name,
        vec![
            (Isometry3::identity(), joint_housing()),
            // The 50 mm spread arm under the palm face (its top at palm z = -1 mm): matters
            // only where the spread swings it out past the palm outline.
            (
                pose_mm([-25.0, -12.0, 0.0], UnitQuaternion::identity()),
                LinkShape::Box {
                    half_extents: Vector3::new(38.0, 12.0, 23.5) * MM,
                },
            ),
        ],
    )
    .map(|l| l.with_material(Some(Material::Wood)))
}

fn proximal(name: &str) -> Result<Link, HandError> {
    // Joints at x = -70 and 0 mm; 92 mm long, 25 wide, 19 thick (y -5..+14), inner face y = +14.
    let w = 12.5;
    Link::new(
        name,
        vec![(
            Isometry3::identity(),
            prism_mm(&[
                (-81.0, 5.0, w),
                (-77.0, 14.0, w),
                (7.0, 14.0, w),
                (11.0, 5.0, w),
                (11.0, -1.0, w),
                (7.0, -5.0, w),
                (-77.0, -5.0, w),
                (-81.0, -1.0, w),
            ]),
        )],
    )
    .map(|l| l.with_material(Some(Material::Wood)))
}

fn distal(name: &str) -> Result<Link, HandError> {
    // Distal joint at x = -55 mm, tip at x = +2 (57 mm beyond the joint); 23 wide tapering
    // to 18 at the tip, 20 thick (y -9.3..+10.7), inner face y = +10.7.
    let (w, t) = (11.5, 9.0);
    Link::new(
        name,
        vec![(
            Isometry3::identity(),
            prism_mm(&[
                (-64.0, 4.0, w),
                (-60.0, 10.7, w),
                (-8.0, 10.7, w),
                (0.0, 7.0, t),
                (2.0, 2.0, t),
                (2.0, -3.0, t),
                (-3.0, -7.0, t),
                (-10.0, -9.3, w),
                (-60.0, -9.3, w),
                (-64.0, -4.0, w),
            ]),
        )],
    )
    .map(|l| l.with_material(Some(Material::Wood)))
}

fn finger3_base() -> Isometry3<f64> {
    let ry = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -FRAC_PI_2);
    let rz = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -FRAC_PI_2);
    pose_mm([0.0, -50.0, -1.0], ry * rz)
}

fn closing_joints(dof: usize) -> [Joint; 2] {
    [
        Joint {
            kind: JointKind::Revolute,
            dh: Dh {
                d: 0.0,
                a: 70.0 * MM,
                alpha: 0.0,
                theta_offset: deg(5.0),
            },
            dof,
            ratio: 1.0,
            limits: (0.0, deg(144.0)),
            breakaway: false,
        },
        Joint {
            kind: JointKind::Revolute,
            dh: Dh {
                d: 0.0,
                a: 55.0 * MM,
                alpha: 0.0,
                theta_offset: deg(40.0),
            },
            dof,
            ratio: 1.0 / 3.0,
            limits: (0.0, deg(48.0)),
            breakaway: true,
        },
    ]
}

fn spread_joint(alpha: f64) -> Joint {
    Joint {
        kind: JointKind::Revolute,
        dh: Dh {
            d: 0.0,
            a: 50.0 * MM,
            alpha,
            theta_offset: FRAC_PI_2,
        },
        dof: 0,
        ratio: 1.0,
        limits: (0.0, PI),
        breakaway: false,
    }
}

fn build() -> Result<HandModel, HandError> {
    let [p1, d1] = closing_joints(1);
    let [p2, d2] = closing_joints(2);
    let [p3, d3] = closing_joints(3);
    let chains = vec![
        Chain {
            name: "finger1".into(),
            base: pose_mm(
                [25.0, 0.0, -1.0],
                UnitQuaternion::from_axis_angle(&Vector3::y_axis(), PI),
            ),
            joints: vec![spread_joint(-FRAC_PI_2), p1, d1],
            links: vec![
                knuckle("f1_knuckle")?,
                proximal("f1_proximal")?,
                distal("f1_distal")?,
            ],
        },
        Chain {
            name: "finger2".into(),
            base: pose_mm([-25.0, 0.0, -1.0], UnitQuaternion::identity()),
            joints: vec![spread_joint(FRAC_PI_2), p2, d2],
            links: vec![
                knuckle("f2_knuckle")?,
                proximal("f2_proximal")?,
                distal("f2_distal")?,
            ],
        },
        Chain {
            name: "finger3".into(),
            base: finger3_base(),
            joints: vec![p3, d3],
            links: vec![proximal("f3_proximal")?, distal("f3_distal")?],
        },
    ];
    let close = |name: &str| Dof {
        name: name.into(),
        min: 0.0,
        max: deg(144.0),
        closes: true,
    };
    let dofs = vec![
        Dof {
            name: "spread".into(),
            min: 0.0,
            max: PI,
            closes: false,
        },
        close("finger1"),
        close("finger2"),
        close("finger3"),
    ];
    let hand = HandModel::new("Barrett BH8-280", palm()?, chains, dofs, Vector3::z(), MU)?;
    let vcs = virtual_contacts(&hand)?;
    hand.with_virtual_contacts(vcs)?
        .with_eigengrasps(eigengrasps())
}

/// The Barrett's two eigengrasps, as GraspIt!'s `models/robots/Barrett/eigen/barrett_eigen.xml`
/// gives them: the spread alone, and the three fingers closing together, about the origin
/// posture (spread 1.13 rad, fingers 0.79 rad). The file sets no amplitude limits, so GraspIt!
/// uses [-4, 4] for both (`PostureStateEigen`).
pub fn eigengrasps() -> EigenGrasps {
    EigenGrasps {
        origin: vec![1.13, 0.79, 0.79, 0.79],
        directions: vec![vec![1.0, 0.0, 0.0, 0.0], vec![0.0, 1.0, 1.0, 1.0]],
        amplitude_limits: vec![(-4.0, 4.0), (-4.0, 4.0)],
    }
}

/// GraspIt!'s Barrett virtual contacts (`models/robots/Barrett/virtual/all_16_contacts.xml`,
/// the set `Barrett.xml` loads: 19 contacts) as (chain, link in chain, location in the link
/// frame in mm, outward normal, friction coefficient); chain `None` is the palm. Two on each
/// proximal and distal inner face, one on each fingertip, four on the palm face.
const GRASPIT_VIRTUAL_CONTACTS: [(Option<usize>, usize, [f64; 3], [f64; 3], f64); 19] = [
    (
        Some(2),
        0,
        [-19.860898, 13.339955, -0.000111],
        [0.045928, 0.998945, 0.0],
        0.2,
    ),
    (
        Some(2),
        0,
        [-51.137918, 14.777979, -0.000141],
        [0.045928, 0.998945, 0.0],
        0.2,
    ),
    (
        Some(0),
        1,
        [-51.631324, 14.800664, -0.871951],
        [0.045928, 0.998945, 0.0],
        0.2,
    ),
    (
        Some(0),
        1,
        [-17.745113, 13.242678, -0.871951],
        [0.045928, 0.998945, 0.0],
        0.2,
    ),
    (
        Some(1),
        1,
        [-17.393825, 13.226526, -0.882433],
        [0.045928, 0.998945, 0.0],
        0.2,
    ),
    (
        Some(1),
        1,
        [-51.326702, 14.786659, -0.882594],
        [0.045928, 0.998945, 0.0],
        0.2,
    ),
    (
        Some(2),
        1,
        [-5.399459, 10.730456, -0.000124],
        [0.000087, 1.0, 0.0],
        0.2,
    ),
    (
        Some(2),
        1,
        [-40.243061, 10.733497, -0.000208],
        [0.000087, 1.0, 0.0],
        0.2,
    ),
    (
        Some(0),
        2,
        [-7.611385, 10.730649, -1.355261],
        [0.000087, 1.0, 0.0],
        0.2,
    ),
    (
        Some(0),
        2,
        [-41.735123, 10.733627, -1.355261],
        [0.000087, 1.0, 0.0],
        0.2,
    ),
    (
        Some(1),
        2,
        [-42.158164, 10.733664, -0.845615],
        [0.000087, 1.0, 0.0],
        0.2,
    ),
    (
        Some(1),
        2,
        [-7.409509, 10.730631, -0.845615],
        [0.000087, 1.0, 0.0],
        0.2,
    ),
    (
        Some(2),
        1,
        [1.000651, 9.729984, -0.000089],
        [0.781832, 0.623490, 0.0],
        1.0,
    ),
    (
        Some(1),
        2,
        [0.975212, 9.755424, 0.144361],
        [0.707107, 0.707107, 0.0],
        1.0,
    ),
    (
        Some(0),
        2,
        [0.975212, 9.755424, 0.639167],
        [0.707107, 0.707107, 0.0],
        1.0,
    ),
    (None, 0, [20.000109, -10.363796, 0.0], [0.0, 0.0, 1.0], 0.2),
    (None, 0, [20.000109, 9.636204, 0.0], [0.0, 0.0, 1.0], 0.2),
    (None, 0, [-19.999891, -10.363796, 0.0], [0.0, 0.0, 1.0], 0.2),
    (None, 0, [-19.999891, 9.636204, 0.0], [0.0, 0.0, 1.0], 0.2),
];

/// GraspIt!'s virtual contacts placed on our link shapes: each location is moved to the
/// nearest point of our link's surface (our shapes are not GraspIt!'s meshes: the proximal and
/// distal faces coincide within 1 mm, the fingertip points move about 3 mm onto our tip
/// chamfer); normals and friction coefficients are GraspIt!'s.
fn virtual_contacts(hand: &HandModel) -> Result<Vec<VirtualContact>, HandError> {
    GRASPIT_VIRTUAL_CONTACTS
        .iter()
        .map(|&(chain, k, loc, n, mu)| {
            let link = match chain {
                None => 0,
                Some(c) => hand.link_index(c, k).ok_or_else(|| {
                    HandError::BadModel(format!("virtual contact on chain {c} link {k}"))
                })?,
            };
            let p = Point3::new(loc[0] * MM, loc[1] * MM, loc[2] * MM);
            let point = hand
                .link(link)
                .expect("link")
                .parts()
                .iter()
                .map(|part| {
                    part.collider()
                        .project_point(part.collider_pose(), &p, false)
                        .point
                })
                .min_by(|a, b| (a - p).norm().total_cmp(&(b - p).norm()))
                .ok_or_else(|| {
                    HandError::BadModel(format!("virtual contact on link {link} without shapes"))
                })?;
            Ok(VirtualContact {
                link,
                point,
                normal: Unit::new_normalize(Vector3::from(n)),
                mu,
            })
        })
        .collect()
}

/// The Barrett BH8-280: 4 DOFs (0 spread 0..180 deg, 1-3 closing of fingers 1-3,
/// 0..144 deg), 8 joints in global order [f1 spread, f1 proximal, f1 distal, f2 spread,
/// f2 proximal, f2 distal, f3 proximal, f3 distal], 9 links (palm, then the chains' links
/// in the same order), approach +z, mu = [`MU`]. Materials as GraspIt!'s Barrett files give
/// them (palm plastic, finger links wood), used only with
/// [`crate::pipeline::Friction::Materials`]. Built from constants checked by the tests.
pub fn barrett_bh8_280() -> HandModel {
    build().expect("the built-in Barrett model is valid")
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry3d_f64::query::intersection_test;
    use parry3d_f64::shape::Cuboid;

    const TOL_M: f64 = 1e-4; // 0.1 mm

    fn close_to(p: Vector3<f64>, mm: [f64; 3]) -> bool {
        (p - Vector3::new(mm[0], mm[1], mm[2]) * MM).norm() < TOL_M
    }

    fn assert_at(p: Vector3<f64>, mm: [f64; 3], what: &str) {
        assert!(
            close_to(p, mm),
            "{what}: at {:?} mm, expected {mm:?}",
            (p / MM).as_slice()
        );
    }

    fn tip(pose: &Isometry3<f64>) -> Vector3<f64> {
        (pose * Point3::from(Vector3::from(FINGERTIP_POINT_M))).coords
    }

    /// Palm-frame poses of the Barrett at DOF values.
    fn poses(dofs: [f64; 4]) -> Vec<Isometry3<f64>> {
        barrett_bh8_280().link_poses(&dofs).unwrap()
    }

    #[test]
    fn hand_barrett_layout() {
        let h = barrett_bh8_280();
        assert_eq!((h.num_dofs(), h.num_joints(), h.num_links()), (4, 8, 9));
        assert_eq!(h.fingertips(), vec![3, 6, 8]);
        assert_eq!(h.approach(), Vector3::z());
        assert_eq!(h.mu(), 2.0);
        assert_eq!(h.link_infos()[7].moving_joints, vec![6]);
        assert_eq!(h.link_infos()[3].moving_joints, vec![0, 1, 2]);
        assert_eq!(h.link_infos()[3].moving_dofs, vec![0, 1]);
        assert_eq!(h.dof_joints(0), &[0, 3]);
        assert_eq!(h.dof_joints(3), &[6, 7]);
        assert!(h.joint(2).unwrap().breakaway && !h.joint(1).unwrap().breakaway);
        assert!(!h.dofs()[0].closes && h.dofs()[1..].iter().all(|d| d.closes));
        assert_eq!(h.palm().material(), Some(Material::Plastic));
        assert!((1..9).all(|l| h.link(l).unwrap().material() == Some(Material::Wood)));
    }

    #[test]
    fn hand_barrett_fk_at_zero() {
        let p = poses([0.0; 4]);
        // Link 1/4 frames = fingers 1/2 proximal joints; link 2/5 = distal joints; 3/6 = DH ends.
        assert_at(
            p[1].translation.vector,
            [25.0, 50.0, -1.0],
            "finger 1 proximal joint",
        );
        assert_at(
            p[4].translation.vector,
            [-25.0, 50.0, -1.0],
            "finger 2 proximal joint",
        );
        assert_at(
            p[2].translation.vector,
            [25.0, 119.73, 5.10],
            "finger 1 distal joint",
        );
        assert_at(
            p[5].translation.vector,
            [-25.0, 119.73, 5.10],
            "finger 2 distal joint",
        );
        // The DH end frame (a = 55 mm) is 2 mm short of the physical tip the note quotes.
        assert_at(
            p[3].translation.vector,
            [25.0, 158.62, 43.99],
            "finger 1 DH end",
        );
        assert_at(tip(&p[3]), [25.0, 160.04, 45.41], "finger 1 tip");
        assert_at(tip(&p[6]), [-25.0, 160.04, 45.41], "finger 2 tip");
        // Finger 3 mirrors at -y: its proximal joint is the chain base.
        assert_at(h_base3(), [0.0, -50.0, -1.0], "finger 3 proximal joint");
        assert_at(
            p[7].translation.vector,
            [0.0, -119.73, 5.10],
            "finger 3 distal joint",
        );
        assert_at(
            p[8].translation.vector,
            [0.0, -158.62, 43.99],
            "finger 3 DH end",
        );
        assert_at(tip(&p[8]), [0.0, -160.04, 45.41], "finger 3 tip");
        // Link elevation above the palm plane: proximal 5 deg, distal 45 deg.
        for (link, want) in [
            (2, 5.0),
            (3, 45.0),
            (5, 5.0),
            (6, 45.0),
            (7, 5.0),
            (8, 45.0),
        ] {
            let x = p[link].rotation * Vector3::x();
            assert!(
                (x.z.asin().to_degrees() - want).abs() < 1e-6,
                "link {link} elevation"
            );
        }
    }

    fn h_base3() -> Vector3<f64> {
        barrett_bh8_280().chains()[2].base.translation.vector
    }

    #[test]
    fn hand_barrett_spread() {
        let p = poses([FRAC_PI_2, 0.0, 0.0, 0.0]);
        assert_at(
            p[1].translation.vector,
            [75.0, 0.0, -1.0],
            "finger 1 proximal joint, spread 90",
        );
        assert_at(
            p[4].translation.vector,
            [-75.0, 0.0, -1.0],
            "finger 2 proximal joint, spread 90",
        );
        let p = poses([PI, 0.0, 0.0, 0.0]);
        assert_at(
            p[1].translation.vector,
            [25.0, -50.0, -1.0],
            "finger 1, spread 180",
        );
        assert_at(
            p[4].translation.vector,
            [-25.0, -50.0, -1.0],
            "finger 2, spread 180",
        );
        // Finger 3 does not spread.
        assert_at(
            p[7].translation.vector,
            [0.0, -119.73, 5.10],
            "finger 3 distal joint, spread 180",
        );
    }

    #[test]
    fn hand_barrett_closing_moves_tips_up_and_in() {
        let h = barrett_bh8_280();
        for (dof, tip_link) in [(1, 3), (2, 6), (3, 8)] {
            let mut last: Option<Vector3<f64>> = None;
            // Past q ~ 1 rad the tip curls over and starts to descend; it keeps moving inward.
            for q in [0.0, 0.3, 0.6, 0.9, 1.2, 1.5] {
                let mut d = [0.0; 4];
                d[dof] = q;
                let t = tip(&h.link_poses(&d).unwrap()[tip_link]);
                if let Some(l) = last {
                    assert!(
                        q > 1.0 || t.z > l.z,
                        "DOF {dof}: tip must rise while closing (q = {q})"
                    );
                    assert!(
                        t.xy().norm() < l.xy().norm(),
                        "DOF {dof}: tip must move toward the palm axis (q = {q})"
                    );
                }
                last = Some(t);
            }
        }
    }

    /// The +y (inner) face of each finger link faces the grasp space: a point on the approach
    /// axis 80 mm in front of the palm, at several closures.
    #[test]
    fn hand_barrett_inner_faces_face_the_object() {
        let h = barrett_bh8_280();
        let target = Vector3::new(0.0, 0.0, 0.08);
        for q in [0.0, 0.5, 1.0] {
            let p = h.link_poses(&[0.0, q, q, q]).unwrap();
            for (link, mid_x) in [
                (2, -0.035),
                (3, -0.027),
                (5, -0.035),
                (6, -0.027),
                (7, -0.035),
                (8, -0.027),
            ] {
                let mid = (p[link] * Point3::new(mid_x, 0.0, 0.0)).coords;
                let inner = p[link].rotation * Vector3::y();
                assert!(
                    inner.dot(&(target - mid)) > 0.0,
                    "link {link} at q = {q}: +y must face the grasp space"
                );
            }
        }
    }

    fn front_region() -> (Isometry3<f64>, Cuboid) {
        // |x| < 40, |y| < 30, 0.5 < z < 200 mm: the space in front of the palm's centre.
        (
            Isometry3::translation(0.0, 0.0, 0.10025),
            Cuboid::new(Vector3::new(0.040, 0.030, 0.09975)),
        )
    }

    fn hits_front(h: &HandModel, dofs: &[f64], link: usize) -> bool {
        let p = h.link_poses(dofs).unwrap();
        let (rp, region) = front_region();
        h.link(link).unwrap().parts().iter().any(|part| {
            intersection_test(
                &(p[link] * part.collider_pose()),
                part.collider().as_ref(),
                &rp,
                &region,
            )
            .unwrap()
        })
    }

    #[test]
    fn hand_barrett_open_hand_leaves_front_clear_and_closing_sweeps_it() {
        let h = barrett_bh8_280();
        for link in 0..h.num_links() {
            assert!(
                !hits_front(&h, &[0.0; 4], link),
                "link {link} intrudes in front of the palm at DOF 0"
            );
            assert!(
                !hits_front(&h, &[FRAC_PI_2, 0.0, 0.0, 0.0], link),
                "link {link} intrudes at spread 90"
            );
        }
        for (dof, distal) in [(1, 3), (2, 6), (3, 8)] {
            let mut d = [0.0; 4];
            d[dof] = 1.5;
            assert!(
                hits_front(&h, &d, distal),
                "closing DOF {dof} must sweep the distal link in front of the palm"
            );
        }
    }

    /// Closing one finger alone onto a ball in front of the palm: the first link to touch is
    /// hit on its inner (+y) face.
    #[test]
    fn hand_barrett_closing_touches_ball_with_inner_face() {
        use parry3d_f64::query::contact;
        use parry3d_f64::shape::Ball;
        let h = barrett_bh8_280();
        let (ball_pose, ball) = (Isometry3::translation(0.0, 0.0, 0.07), Ball::new(0.035));
        for (dof, links) in [(1, [2, 3]), (2, [5, 6]), (3, [7, 8])] {
            let mut touched = None;
            for step in 0..=251 {
                let mut d = [0.0; 4];
                d[dof] = step as f64 * 0.01;
                let p = h.link_poses(&d).unwrap();
                for link in links {
                    for part in h.link(link).unwrap().parts() {
                        let at = p[link] * part.collider_pose();
                        if let Some(c) =
                            contact(&at, part.collider().as_ref(), &ball_pose, &ball, 0.0).unwrap()
                        {
                            touched =
                                Some((link, p[link].rotation.inverse() * c.normal1.into_inner()));
                        }
                    }
                }
                if touched.is_some() {
                    break;
                }
            }
            let (link, n_local) =
                touched.unwrap_or_else(|| panic!("DOF {dof}: finger never reached the ball"));
            assert!(
                n_local.y > 0.5,
                "DOF {dof}: link {link} touched with normal {:?} (link frame)",
                n_local.as_slice()
            );
        }
    }

    /// The virtual contacts sit on the link surfaces, near GraspIt!'s locations, facing the
    /// grasp space; the eigengrasps map amplitudes to clamped DOFs.
    #[test]
    fn hand_barrett_virtual_contacts_and_eigengrasps() {
        let h = barrett_bh8_280();
        let vcs = h.virtual_contacts();
        assert_eq!(vcs.len(), 19);
        let per_link = |l: usize| vcs.iter().filter(|c| c.link == l).count();
        assert_eq!([0, 2, 3, 5, 6, 7, 8].map(per_link), [4, 2, 3, 2, 3, 2, 3]);
        for (c, g) in vcs.iter().zip(GRASPIT_VIRTUAL_CONTACTS.iter()) {
            let link = h.link(c.link).unwrap();
            let d = link
                .parts()
                .iter()
                .map(|p| {
                    p.collider()
                        .distance_to_point(p.collider_pose(), &c.point, false)
                })
                .fold(f64::INFINITY, f64::min);
            assert!(
                d < 1e-9,
                "virtual contact off the surface of link {} by {d} m",
                c.link
            );
            let moved = (c.point.coords - Vector3::from(g.2) * MM).norm();
            assert!(moved < 0.0035, "moved {moved} m from GraspIt!'s location");
        }
        // Inner faces face the space in front of the palm at the eigengrasp origin.
        let eg = h.eigengrasps().unwrap();
        let p = h.link_poses(&eg.origin).unwrap();
        let target = Vector3::new(0.0, 0.0, 0.09);
        for c in vcs {
            let at = p[c.link] * c.point;
            let n = p[c.link].rotation * c.normal.into_inner();
            assert!(
                n.dot(&(target - at.coords)) > 0.0,
                "link {} contact faces away",
                c.link
            );
        }
        assert_eq!(
            h.eigengrasp_dofs(&[0.0, 0.0]).unwrap(),
            vec![1.13, 0.79, 0.79, 0.79]
        );
        let d = h.eigengrasp_dofs(&[-4.0, 1.0]).unwrap();
        assert_eq!(d[0], 0.0);
        // The closing direction is normalised: (1, 1, 1) / sqrt 3 over the fingers.
        assert!((d[1] - (0.79 + 1.0 / 3f64.sqrt())).abs() < 1e-12);
        let d = h.eigengrasp_dofs(&[4.0, 4.0]).unwrap();
        assert_eq!(d[0], PI);
        assert_eq!(d[3], deg(144.0));
    }

    #[test]
    fn hand_barrett_palm_face_at_z0() {
        let h = barrett_bh8_280();
        let (v, _) = h.palm().parts()[0].mesh();
        let top = v.iter().map(|p| p.z).fold(f64::MIN, f64::max);
        assert!(top.abs() < 1e-12, "palm plate face at z = 0");
        // The shapes' extents match the envelopes: tip 57 mm past the distal joint.
        let (dv, _) = h.link(3).unwrap().mesh();
        let max_x = dv.iter().map(|p| p.x).fold(f64::MIN, f64::max);
        assert!((max_x - FINGERTIP_POINT_M[0]).abs() < 1e-12);
        let max_y = dv.iter().map(|p| p.y).fold(f64::MIN, f64::max);
        assert!((max_y - DISTAL_INNER_FACE_Y_M).abs() < 1e-12);
        let (pv, _) = h.link(2).unwrap().mesh();
        let max_y = pv.iter().map(|p| p.y).fold(f64::MIN, f64::max);
        assert!((max_y - PROXIMAL_INNER_FACE_Y_M).abs() < 1e-12);
    }
}
