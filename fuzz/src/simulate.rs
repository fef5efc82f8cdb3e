//! One simulation of the grasping pipeline (`pipeline::simulate`) with random objects
//! (closed, open, flat, needle-like and random meshes, 1 mm .. 1 m), palm poses, DOFs,
//! planned contacts, perturbations and options, on the built-in Barrett hand.
//!
//! Properties (the module doc of `pipeline::simulate`): never a panic (the core's own catch
//! must not fire either); `InvalidInput` exactly when the input is invalid; `QualityFailed`
//! never for objects of ordinary size; `Ok` has contacts, finite contacts and epsilon, DOFs
//! within the limits and `force_closure == epsilon > fc_delta`; `NoContact` has none and
//! epsilon -inf; the same input gives the same output.

use std::sync::OnceLock;

use super::gen::Gen;
use nalgebra::{Point3, Vector3};
use pfc_rs::hand::{barrett_bh8_280, HandModel};
use pfc_rs::object::GraspObject;
use pfc_rs::pipeline::{
    simulate, ErrorFrame, Grasp, Perturbation, Phase2b, PlannedContact, SimOptions, SimResult,
    SimStatus,
};

pub fn barrett() -> &'static HandModel {
    static HAND: OnceLock<HandModel> = OnceLock::new();
    HAND.get_or_init(barrett_bh8_280)
}

/// DOF values for `hand`: within the limits (at them, lattice fractions or uniform), or
/// (when `invalid_ok`) sometimes outside them, of the wrong count or non-finite.
pub fn dofs(g: &mut Gen, hand: &HandModel, invalid_ok: bool) -> Vec<f64> {
    let mut d: Vec<f64> = hand
        .dofs()
        .iter()
        .map(|dof| match g.byte() % 4 {
            0 => dof.min,
            1 => dof.max,
            2 => dof.min + (dof.max - dof.min) * g.int(0, 4) as f64 / 4.0,
            _ => g.uniform(dof.min, dof.max),
        })
        .collect();
    if invalid_ok && g.byte() % 16 == 0 {
        match g.byte() % 3 {
            0 => {
                d.pop();
            }
            1 if !d.is_empty() => {
                let i = g.usize(0, d.len() - 1);
                d[i] = g.special();
            }
            _ if !d.is_empty() => {
                let i = g.usize(0, d.len() - 1);
                d[i] += g.real(1.0, false);
            }
            _ => {}
        }
    }
    d
}

/// What a simulation case was built from, so validity can be judged independently.
pub struct Case {
    pub grasp: Grasp,
    pub pert: Perturbation,
    pub opts: SimOptions,
    /// The generator may have made the input invalid (non-finite, out of limits, ...).
    pub maybe_invalid: bool,
}

/// A grasp, perturbation and options for `hand` around an object of size `size` metres.
pub fn case(g: &mut Gen, hand: &HandModel, obj: &GraspObject, size: f64) -> Case {
    let invalid_ok = g.byte() % 8 == 0;
    // Palm: on a sphere around the object, approach pointing roughly at it (or anywhere).
    let dir = g.unit3();
    let dist = size * g.uniform(0.3, 3.0) + g.uniform(0.0, 0.1);
    let c = obj.center_of_gravity();
    let mut pos = [
        c.x + dir[0] * dist,
        c.y + dir[1] * dist,
        c.z + dir[2] * dist,
    ];
    let q = if g.bool() {
        // Rotate the hand's approach (+z for the Barrett) onto -dir, then spin about it.
        let a = hand.approach();
        let target = -Vector3::from(dir);
        let r = nalgebra::UnitQuaternion::rotation_between(&a, &target).unwrap_or_else(|| {
            nalgebra::UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
        });
        let spin = nalgebra::UnitQuaternion::from_axis_angle(
            &nalgebra::Unit::new_normalize(target),
            g.uniform(-3.2, 3.2),
        );
        let q = spin * r;
        [q.w, q.i, q.j, q.k]
    } else {
        g.unit_quaternion()
    };
    let mut q = q;
    if invalid_ok && g.byte() % 4 == 0 {
        match g.byte() % 3 {
            0 => pos[g.usize(0, 2)] = g.special(),
            1 => q[g.usize(0, 3)] *= 1.0 + g.real(1e-3, false),
            _ => q[g.usize(0, 3)] = g.special(),
        }
    }
    let pose = match pfc_rs::pipeline::grasp::pose_from_position_quaternion(pos, q) {
        Ok(p) => p,
        // An invalid pose cannot be built: take a valid one but keep the case marked.
        Err(_) => pfc_rs::pipeline::grasp::pose_from_position_quaternion(
            [0.0, 0.0, size * 2.0],
            [0.0, 1.0, 0.0, 0.0],
        )
        .unwrap(),
    };
    let pregrasp_dofs = dofs(g, hand, invalid_ok);
    let final_dofs = g.bool().then(|| dofs(g, hand, invalid_ok));
    let n_contacts = g.usize(0, 4);
    let planned_contacts = (0..n_contacts)
        .map(|_| {
            let p = obj.vertices()[g.usize(0, obj.vertices().len() - 1)];
            let link = match g.byte() % 3 {
                0 => None,
                1 => Some(g.usize(0, hand.num_links() - 1)),
                _ => Some(g.usize(0, hand.num_links() + 2)),
            };
            PlannedContact { point: p, link }
        })
        .collect();
    let grasp = Grasp {
        pregrasp_pose: pose,
        pregrasp_dofs,
        final_dofs,
        planned_contacts,
    };
    let up = if g.byte() % 4 == 0 {
        Vector3::from(g.vec3(1.0, invalid_ok))
    } else {
        Vector3::z()
    };
    let center = grasp.contact_centroid().unwrap_or(c);
    let frame = ErrorFrame::new(up, center)
        .unwrap_or_else(|_| ErrorFrame::new(Vector3::z(), Point3::origin()).unwrap());
    let (dx, dy, dt) = match g.byte() % 4 {
        0 => (0.0, 0.0, 0.0),
        1 => (
            g.int(-10, 10) as f64 * 1e-3,
            g.int(-10, 10) as f64 * 1e-3,
            (g.int(-20, 20) as f64).to_radians(),
        ),
        2 => (
            g.real(0.05, invalid_ok),
            g.real(0.05, invalid_ok),
            g.real(3.0, invalid_ok),
        ),
        _ => (
            g.uniform(-1.0, 1.0) * size,
            g.uniform(-1.0, 1.0) * size,
            g.uniform(-7.0, 7.0),
        ),
    };
    let pert = Perturbation::new(frame, dx, dy, dt);
    let mut opts = SimOptions::default();
    if g.bool() {
        opts.threshold_m = if invalid_ok && g.byte() % 4 == 0 {
            g.special()
        } else {
            1e-4 * g.pow2(-4, 4)
        };
        opts.mu = match g.byte() % 4 {
            0 => None,
            1 if invalid_ok => Some(g.special()),
            _ => Some(g.uniform(0.0, 3.0)),
        };
        opts.cone_edges = if invalid_ok && g.byte() % 4 == 0 {
            g.usize(0, 2000)
        } else {
            [1, 3, 4, 8][g.usize(0, 3)]
        };
        opts.fc_delta = if invalid_ok && g.byte() % 4 == 0 {
            g.special()
        } else {
            g.real(0.01, false)
        };
        opts.phase2b = [Phase2b::Auto, Phase2b::Always, Phase2b::Never][g.usize(0, 2)];
        opts.support_plane = g.byte() % 4 == 0;
        opts.compute_quality = g.byte() % 8 != 0;
        opts.check_penetration = g.bool();
        opts.max_cast_iterations = [1, 2, 10, 100, 1000][g.usize(0, 4)];
    }
    Case {
        grasp,
        pert,
        opts,
        maybe_invalid: invalid_ok,
    }
}

/// Is the case valid input for `hand` (the documented `InvalidInput` conditions)?
pub fn is_valid(hand: &HandModel, c: &Case) -> bool {
    let o = &c.opts;
    let mu = o.mu.unwrap_or(hand.mu());
    c.grasp.validate().is_ok()
        && c.pert.validate().is_ok()
        && hand.check_dofs(&c.grasp.pregrasp_dofs).is_ok()
        && hand.joint_values(&c.grasp.pregrasp_dofs).is_ok()
        && c.grasp
            .final_dofs
            .as_ref()
            .map_or(true, |d| hand.check_dofs(d).is_ok())
        && c.grasp
            .planned_contacts
            .iter()
            .all(|p| p.link.map_or(true, |l| l < hand.num_links()))
        && o.threshold_m.is_finite()
        && o.threshold_m >= pfc_rs::pipeline::MIN_CONTACT_THRESHOLD_M
        && o.threshold_m <= pfc_rs::pipeline::grasp::MAX_COORDINATE_M
        && mu.is_finite()
        && mu >= 0.0
        && (1..=pfc_rs::defaults::MAX_CONE_EDGES).contains(&o.cone_edges)
        && o.fc_delta.is_finite()
}

/// Runs the case and checks the result's documented properties.
pub fn check(hand: &HandModel, obj: &GraspObject, c: &Case, repeat: bool) -> SimResult {
    let r = simulate(hand, obj, &c.grasp, &c.pert, &c.opts);
    assert!(
        !r.message.contains("internal panic"),
        "the simulation panicked: {}",
        r.message
    );
    let valid = is_valid(hand, c);
    if !valid {
        assert_eq!(
            r.status,
            SimStatus::InvalidInput,
            "invalid input not refused: {:?} {}",
            r.status,
            r.message
        );
        return r;
    }
    assert!(
        r.status != SimStatus::InvalidInput || c.opts.support_plane,
        "valid input refused: {}",
        r.message
    );
    // (A friction coefficient near 1e100 puts the wrenches past the magnitude limits.)
    let mu = c.opts.mu.unwrap_or(hand.mu());
    assert!(
        r.status != SimStatus::QualityFailed || mu > 1e90,
        "quality engine refused the contacts: {}",
        r.message
    );
    let p = &r.palm_pose;
    assert!(
        p.translation
            .vector
            .iter()
            .chain(p.rotation.coords.iter())
            .all(|v| v.is_finite()),
        "palm pose {p:?}"
    );
    match r.status {
        SimStatus::Ok => {
            assert!(!r.contacts.is_empty());
            for k in &r.contacts {
                assert!(
                    k.point.coords.iter().all(|v| v.is_finite()) && k.gap_m.is_finite(),
                    "contact {k:?}"
                );
                assert!(
                    (k.normal.norm() - 1.0).abs() < 1e-9 && k.normal.iter().all(|v| v.is_finite()),
                    "normal {k:?}"
                );
                assert!(k.link < hand.num_links());
            }
            assert_eq!(r.dofs.len(), hand.num_dofs());
            assert!(
                hand.check_dofs(&r.dofs).is_ok(),
                "final DOFs {:?} outside the limits",
                r.dofs
            );
            assert!(
                hand.check_joints(&r.joints).is_ok(),
                "final joints {:?} outside the limits",
                r.joints
            );
            if c.opts.compute_quality {
                assert!(
                    r.epsilon.is_finite(),
                    "epsilon {} with {} contacts",
                    r.epsilon,
                    r.contacts.len()
                );
                // Force closure with margin: force closure (epsilon > 0) and epsilon > fc_delta.
                let fc = r.quality_status == Some(pfc_rs::quality::QualityStatus::ForceClosure)
                    && r.epsilon > c.opts.fc_delta;
                if r.quality_status != Some(pfc_rs::quality::QualityStatus::Bracketed) {
                    assert_eq!(
                        r.force_closure, fc,
                        "force_closure vs epsilon {} (delta {})",
                        r.epsilon, c.opts.fc_delta
                    );
                }
                assert!(r.quality_status.is_some());
            }
            if let Some(d) = r.max_penetration_m {
                assert!(d.is_finite() && d >= 0.0, "penetration {d}");
            }
        }
        SimStatus::NoContact => {
            assert!(r.contacts.is_empty() && r.epsilon == f64::NEG_INFINITY && !r.force_closure);
        }
        _ => {}
    }
    if repeat {
        let r2 = simulate(hand, obj, &c.grasp, &c.pert, &c.opts);
        assert_eq!(r.status, r2.status);
        assert_eq!(
            r.epsilon.to_bits(),
            r2.epsilon.to_bits(),
            "not deterministic"
        );
        assert_eq!(r.contacts, r2.contacts);
    }
    r
}

pub fn run(data: &[u8]) {
    let mut g = Gen::new(data);
    let size = [0.005, 0.02, 0.05, 0.1, 0.3, 1.0][g.usize(0, 5)] * g.uniform(0.5, 1.5);
    let (v, t) = g.mesh(size, false);
    let Ok(obj) = GraspObject::new(v, t) else {
        return;
    };
    let c = case(&mut g, barrett(), &obj, size);
    let repeat = g.byte() % 8 == 0;
    if std::env::var_os("PFC_FUZZ_DEBUG").is_some() {
        eprintln!(
            "object: size {size} m, {} vertices, {} triangles, watertight {}",
            obj.vertices().len(),
            obj.triangles().len(),
            obj.is_watertight()
        );
        eprintln!(
            "grasp {:?}\nperturbation {:?}\noptions {:?}",
            c.grasp, c.pert, c.opts
        );
        let mut o = c.opts;
        o.timing = true;
        let t = std::time::Instant::now();
        let r = simulate(barrett(), &obj, &c.grasp, &c.pert, &o);
        eprintln!(
            "{:?} {} eps {} in {:?}: {:?}",
            r.status,
            r.message,
            r.epsilon,
            t.elapsed(),
            r.times
        );
    }
    check(barrett(), &obj, &c, repeat);
}
