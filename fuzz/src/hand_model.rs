//! The declarative hand model (`hand::HandModel::new`, `hand::Link::new`) with random links
//! (boxes, capsules, cylinders, convex hulls of random and degenerate clouds), chains, DH
//! parameters, couplings and limits; then forward kinematics, the link meshes, phase 1a's
//! initial posture and (on a quarter of the inputs) a simulation with that hand.
//!
//! Properties: building never panics (a bad description is a `HandError`); for valid DOFs
//! every link pose and mesh vertex is finite, mesh indices are in range, the initial
//! posture is within the limits; DOFs of the wrong count, non-finite or outside the limits
//! are errors; the simulation satisfies the `simulate` target's properties.

use super::gen::Gen;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use pfc_rs::hand::{Chain, Dh, Dof, HandModel, Joint, JointKind, Link, LinkShape};
use pfc_rs::object::GraspObject;

fn pose(g: &mut Gen, specials: bool) -> Isometry3<f64> {
    let t = g.vec3(0.05, specials);
    let q = g.unit_quaternion();
    let q = UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]));
    Isometry3::from_parts(Translation3::new(t[0], t[1], t[2]), q)
}

fn shape(g: &mut Gen, specials: bool) -> LinkShape {
    let s = 0.02;
    let pos = |g: &mut Gen| {
        if specials && g.byte() % 8 == 0 {
            g.special()
        } else {
            g.uniform(0.0, 1.0) * s * g.pow2(-20, 4)
        }
    };
    match g.byte() % 4 {
        0 => LinkShape::Box {
            half_extents: Vector3::new(pos(g), pos(g), pos(g)),
        },
        1 => LinkShape::Capsule {
            a: Point3::from(g.vec3(s, specials)),
            b: Point3::from(g.vec3(s, specials)),
            radius: pos(g),
        },
        2 => LinkShape::Cylinder {
            half_height: pos(g),
            radius: pos(g),
        },
        _ => {
            let n = g.usize(0, 24);
            let flat = g.byte() % 4 == 0;
            let points = (0..n)
                .map(|_| {
                    let mut p = g.vec3(s, specials);
                    if flat {
                        p[2] = p[2] * 10f64.powi(-(g.int(4, 16) as i32));
                    }
                    Point3::from(p)
                })
                .collect();
            LinkShape::ConvexHull { points }
        }
    }
}

fn link(g: &mut Gen, name: &str, specials: bool) -> Result<Link, pfc_rs::hand::HandError> {
    let parts = (0..g.usize(0, 2))
        .map(|_| (pose(g, specials), shape(g, specials)))
        .collect();
    Link::new(name, parts)
}

/// A random hand, or `None` when its description is (correctly) refused.
pub fn random_hand(g: &mut Gen) -> Option<HandModel> {
    let specials = g.byte() % 8 == 0;
    let palm = link(g, "palm", specials).ok()?;
    let n_dofs = g.usize(1, 4);
    let dofs: Vec<Dof> = (0..n_dofs)
        .map(|i| {
            let a = g.real(1.5, specials);
            let b = if g.byte() % 8 == 0 {
                a
            } else {
                a + g.uniform(0.0, 3.0)
            };
            Dof {
                name: format!("d{i}"),
                min: a,
                max: b,
                closes: g.byte() % 4 != 0,
            }
        })
        .collect();
    let mut chains = Vec::new();
    for c in 0..g.usize(0, 3) {
        let n = g.usize(0, 3);
        let mut joints = Vec::new();
        let mut links = Vec::new();
        for k in 0..n {
            let dof = if g.byte() % 16 == 0 {
                g.usize(0, n_dofs + 1)
            } else {
                g.usize(0, n_dofs - 1)
            };
            let ratio = [1.0, 1.0 / 3.0, 0.5, -1.0, 0.0][g.usize(0, 4)];
            let (lo, hi) = (
                dofs.get(dof).map_or(0.0, |d| d.min),
                dofs.get(dof).map_or(1.0, |d| d.max),
            );
            let (jl, jh) = if ratio >= 0.0 {
                (ratio * lo, ratio * hi)
            } else {
                (ratio * hi, ratio * lo)
            };
            let slack = if g.byte() % 8 == 0 { -0.1 } else { 0.0 };
            joints.push(Joint {
                // (no byte of its own, so the kept corpus stays valid: half-ratio joints slide)
                kind: if ratio == 0.5 {
                    JointKind::Prismatic
                } else {
                    JointKind::Revolute
                },
                dh: Dh {
                    d: g.real(0.05, specials),
                    a: g.real(0.05, specials),
                    alpha: g.real(1.6, specials),
                    theta_offset: g.real(1.6, specials),
                },
                dof,
                ratio,
                limits: (jl - slack, jh + slack),
                breakaway: g.bool(),
            });
            links.push(link(g, &format!("c{c}l{k}"), specials).ok()?);
        }
        if g.byte() % 16 == 0 {
            links.pop();
        }
        chains.push(Chain {
            name: format!("c{c}"),
            base: pose(g, specials),
            joints,
            links,
        });
    }
    let approach = if g.byte() % 8 == 0 {
        Vector3::from(g.vec3(1.0, true))
    } else {
        Vector3::from(g.unit3())
    };
    let mu = if specials {
        g.special()
    } else {
        g.uniform(0.0, 3.0)
    };
    HandModel::new("fuzz", palm, chains, dofs, approach, mu).ok()
}

fn finite_pose(p: &Isometry3<f64>) -> bool {
    p.translation
        .vector
        .iter()
        .chain(p.rotation.coords.iter())
        .all(|v| v.is_finite())
}

pub fn run(data: &[u8]) {
    let mut g = Gen::new(data);
    let barrett = g.byte() % 4 == 0;
    let hand = if barrett {
        super::simulate::barrett().clone()
    } else {
        match random_hand(&mut g) {
            Some(h) => h,
            None => return,
        }
    };
    let d = super::simulate::dofs(&mut g, &hand, true);
    match hand.joint_values(&d) {
        Err(_) => {
            assert!(hand.link_poses(&d).is_err());
            return;
        }
        Ok(j) => {
            assert_eq!(j.len(), hand.num_joints());
            assert!(j.iter().all(|v| v.is_finite()));
            let poses = hand.link_poses(&d).expect("joint values were accepted");
            assert_eq!(poses.len(), hand.num_links());
            assert!(
                poses.iter().all(finite_pose),
                "non-finite link pose at {d:?}"
            );
            let palm = pose(&mut g, false);
            let meshes = hand.link_meshes(&j, &palm).expect("joints accepted");
            for (v, t) in &meshes {
                assert!(
                    v.iter().flatten().all(|x| x.is_finite()),
                    "non-finite link mesh vertex"
                );
                assert!(
                    t.iter().flatten().all(|&i| (i as usize) < v.len()),
                    "link mesh index out of range"
                );
            }
            let init = pfc_rs::pipeline::approach::initial_posture(&hand, &d);
            if let Ok(init) = &init {
                assert!(
                    hand.joint_values(init).is_ok(),
                    "initial posture {init:?} does not fit the hand"
                );
            }
        }
    }
    if !barrett && g.byte() % 4 == 0 {
        let size = [0.02, 0.05, 0.1][g.usize(0, 2)];
        let (v, t) = g.mesh(size, false);
        let Ok(obj) = GraspObject::new(v, t) else {
            return;
        };
        let c = super::simulate::case(&mut g, &hand, &obj, size);
        if std::env::var_os("PFC_FUZZ_DEBUG").is_some() {
            eprintln!("palm {:?}", hand.palm().parts());
            eprintln!(
                "object {} vertices, watertight {}; grasp {:?}; options {:?}",
                obj.vertices().len(),
                obj.is_watertight(),
                c.grasp,
                c.opts
            );
        }
        super::simulate::check(&hand, &obj, &c, false);
    }
}
