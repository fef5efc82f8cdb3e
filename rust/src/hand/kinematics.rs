//! Forward kinematics: DOF -> joint coupling, link poses from joint values, and the hand's
//! collision geometry as triangles at a configuration.

use super::model::{Dh, HandModel, Joint, JointKind};
use super::HandError;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// A triangle soup: vertices (metres) and triangles indexing them.
pub type Mesh = (Vec<[f64; 3]>, Vec<[u32; 3]>);

/// Slack on limit checks (radians) so that values computed as `ratio * dof` at a limit, or
/// bisected onto it, are not rejected for rounding.
const LIMIT_TOLERANCE_RAD: f64 = 1e-9;

/// The DH transform of one joint at `joint_value` (radians, DH offset excluded):
/// `Rz(theta) * Tz(d) * Tx(a) * Rx(alpha)`, `theta = joint_value + theta_offset`.
#[inline]
pub fn dh_transform(dh: &Dh, joint_value: f64) -> Isometry3<f64> {
    let theta = joint_value + dh.theta_offset;
    let (s, c) = theta.sin_cos();
    let rot = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), theta)
        * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), dh.alpha);
    Isometry3::from_parts(Translation3::new(dh.a * c, dh.a * s, dh.d), rot)
}

/// The DH transform of a prismatic joint at `joint_value` (metres): `Rz(theta_offset) *
/// Tz(d + joint_value) * Tx(a) * Rx(alpha)` (GraspIt!'s prismatic DH joint).
#[inline]
pub fn dh_transform_prismatic(dh: &Dh, joint_value: f64) -> Isometry3<f64> {
    let theta = dh.theta_offset;
    let (s, c) = theta.sin_cos();
    let rot = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), theta)
        * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), dh.alpha);
    Isometry3::from_parts(
        Translation3::new(dh.a * c, dh.a * s, dh.d + joint_value),
        rot,
    )
}

impl Joint {
    /// The joint's transform (frame before it -> its link frame) at `joint_value` (radians
    /// or, prismatic, metres; the DH offset excluded).
    #[inline]
    pub fn transform(&self, joint_value: f64) -> Isometry3<f64> {
        match self.kind {
            JointKind::Revolute => dh_transform(&self.dh, joint_value),
            JointKind::Prismatic => dh_transform_prismatic(&self.dh, joint_value),
        }
    }

    /// The transform with the joint at its DH zero (revolute: `theta = 0`; prismatic: the
    /// slide at 0): where the joint's origin sits relative to its link, whatever the value
    /// of a revolute joint (it turns about that origin).
    pub fn zero_transform(&self) -> Isometry3<f64> {
        match self.kind {
            JointKind::Revolute => dh_transform(&self.dh, -self.dh.theta_offset),
            JointKind::Prismatic => dh_transform_prismatic(&self.dh, 0.0),
        }
    }

    /// Largest distance (metres) the joint can move its link frame's origin from where
    /// [`Joint::zero_transform`] puts it: 0 for a revolute joint (it turns about its own
    /// axis), the largest `|limit|` for a prismatic one.
    pub fn max_slide_m(&self) -> f64 {
        match self.kind {
            JointKind::Revolute => 0.0,
            JointKind::Prismatic => self.limits.0.abs().max(self.limits.1.abs()),
        }
    }
}

impl HandModel {
    /// Checks DOF values (radians): one per DOF, finite, within each DOF's `[min, max]`.
    pub fn check_dofs(&self, dofs: &[f64]) -> Result<(), HandError> {
        const WHAT: &str = "DOF values";
        if dofs.len() != self.num_dofs() {
            return Err(HandError::WrongLength {
                what: WHAT,
                expected: self.num_dofs(),
                got: dofs.len(),
            });
        }
        for (i, (&v, d)) in dofs.iter().zip(self.dofs()).enumerate() {
            if !v.is_finite() {
                return Err(HandError::NotFinite {
                    what: WHAT,
                    index: i,
                    name: d.name.clone(),
                    value: v,
                });
            }
            if v < d.min - LIMIT_TOLERANCE_RAD || v > d.max + LIMIT_TOLERANCE_RAD {
                return Err(HandError::OutOfLimits {
                    what: WHAT,
                    index: i,
                    name: d.name.clone(),
                    value: v,
                    min: d.min,
                    max: d.max,
                });
            }
        }
        Ok(())
    }

    /// Checks joint values (radians, DH offsets excluded): one per joint in global order,
    /// finite, within each joint's limits.
    pub fn check_joints(&self, joints: &[f64]) -> Result<(), HandError> {
        const WHAT: &str = "joint values";
        if joints.len() != self.num_joints() {
            return Err(HandError::WrongLength {
                what: WHAT,
                expected: self.num_joints(),
                got: joints.len(),
            });
        }
        for (g, &v) in joints.iter().enumerate() {
            let j = self.joint(g).expect("g < num_joints");
            let name = || self.joint_name(g);
            if !v.is_finite() {
                return Err(HandError::NotFinite {
                    what: WHAT,
                    index: g,
                    name: name(),
                    value: v,
                });
            }
            let (min, max) = j.limits;
            if v < min - LIMIT_TOLERANCE_RAD || v > max + LIMIT_TOLERANCE_RAD {
                return Err(HandError::OutOfLimits {
                    what: WHAT,
                    index: g,
                    name: name(),
                    value: v,
                    min,
                    max,
                });
            }
        }
        Ok(())
    }

    /// "chain/link" name of global joint `g`, for messages.
    fn joint_name(&self, g: usize) -> String {
        let info = &self.link_infos()[g + 1];
        let ch = &self.chains()[info.chain.expect("joints belong to chains")];
        format!(
            "{} joint {} ({})",
            ch.name,
            info.index_in_chain,
            ch.links[info.index_in_chain].name()
        )
    }

    /// The coupled joint values (radians, global joint order) of DOF values:
    /// `joint = ratio * dofs[joint.dof]`. Fails on a wrong count, a non-finite value, or a
    /// DOF or resulting joint value outside its limits.
    pub fn joint_values(&self, dofs: &[f64]) -> Result<Vec<f64>, HandError> {
        self.check_dofs(dofs)?;
        let joints: Vec<f64> = (0..self.num_joints())
            .map(|g| {
                let j = self.joint(g).expect("g < num_joints");
                j.ratio * dofs[j.dof]
            })
            .collect();
        self.check_joints(&joints)?;
        Ok(joints)
    }

    /// Palm-frame poses of every link (palm first = identity, then each chain's links in
    /// order) at DOF values (radians), through the coupling. Errors as [`Self::joint_values`].
    pub fn link_poses(&self, dofs: &[f64]) -> Result<Vec<Isometry3<f64>>, HandError> {
        let joints = self.joint_values(dofs)?;
        self.link_poses_from_joints(&joints)
    }

    /// Palm-frame poses of every link at explicit joint values (radians, global joint order,
    /// DH offsets excluded): needed once breakaway lets joints leave the DOF coupling.
    /// Fails on a wrong count, a non-finite or an out-of-limit value.
    pub fn link_poses_from_joints(&self, joints: &[f64]) -> Result<Vec<Isometry3<f64>>, HandError> {
        let mut out = Vec::with_capacity(self.num_links());
        self.link_poses_from_joints_into(joints, &mut out)?;
        Ok(out)
    }

    /// [`Self::link_poses_from_joints`] writing into `out` (cleared first) so that the
    /// simulator's inner loop does not allocate.
    pub fn link_poses_from_joints_into(
        &self,
        joints: &[f64],
        out: &mut Vec<Isometry3<f64>>,
    ) -> Result<(), HandError> {
        self.check_joints(joints)?;
        out.clear();
        out.push(Isometry3::identity());
        let mut g = 0;
        for ch in self.chains() {
            let mut t = ch.base;
            for j in &ch.joints {
                t *= j.transform(joints[g]);
                out.push(t);
                g += 1;
            }
        }
        Ok(())
    }

    /// Every link's collision mesh at joint values (radians), in the frame where the palm
    /// sits at `palm_pose` (metres). Entry `i` belongs to global link `i`; each convex part is
    /// a closed, outward-wound shell. Errors as [`Self::link_poses_from_joints`].
    pub fn link_meshes(
        &self,
        joints: &[f64],
        palm_pose: &Isometry3<f64>,
    ) -> Result<Vec<Mesh>, HandError> {
        let poses = self.link_poses_from_joints(joints)?;
        Ok(poses
            .iter()
            .enumerate()
            .map(|(i, pose)| {
                let (v, t) = self.link(i).expect("one pose per link").mesh();
                let world = palm_pose * pose;
                (v.iter().map(|p| (world * p).coords.into()).collect(), t)
            })
            .collect())
    }

    /// The whole hand as one triangle soup at joint values (radians) with the palm at
    /// `palm_pose` (metres): the union of [`Self::link_meshes`], for display and for checks
    /// with other collision libraries. Shells of different parts may overlap.
    pub fn collision_mesh(
        &self,
        joints: &[f64],
        palm_pose: &Isometry3<f64>,
    ) -> Result<Mesh, HandError> {
        let mut vertices = Vec::new();
        let mut triangles = Vec::new();
        for (v, t) in self.link_meshes(joints, palm_pose)? {
            let base = vertices.len() as u32;
            vertices.extend(v);
            triangles.extend(
                t.into_iter()
                    .map(|tr| [tr[0] + base, tr[1] + base, tr[2] + base]),
            );
        }
        Ok((vertices, triangles))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hand::barrett_bh8_280;
    use std::collections::HashMap;

    /// Every directed edge has exactly one opposite twin: closed and consistently wound.
    fn assert_closed(mesh: &Mesh, what: &str) {
        let (v, t) = mesh;
        assert!(!t.is_empty(), "{what}: empty");
        assert!(
            v.iter().flatten().all(|x| x.is_finite()),
            "{what}: non-finite vertex"
        );
        let mut edges: HashMap<(u32, u32), i32> = HashMap::new();
        for tr in t {
            assert!(
                tr.iter().all(|&i| (i as usize) < v.len()),
                "{what}: index out of range"
            );
            for k in 0..3 {
                *edges.entry((tr[k], tr[(k + 1) % 3])).or_default() += 1;
            }
        }
        for (&(a, b), &n) in &edges {
            assert_eq!(n, 1, "{what}: edge {a}-{b} used {n} times in one direction");
            assert_eq!(
                edges.get(&(b, a)),
                Some(&1),
                "{what}: edge {a}-{b} has no twin"
            );
        }
    }

    /// Signed volume of a closed mesh (> 0 when wound outward).
    fn volume(mesh: &Mesh) -> f64 {
        let (v, t) = mesh;
        t.iter()
            .map(|tr| {
                let [a, b, c] = tr.map(|i| Vector3::from(v[i as usize]));
                a.dot(&b.cross(&c)) / 6.0
            })
            .sum()
    }

    #[test]
    fn hand_coupling_and_fk_agree() {
        let h = barrett_bh8_280();
        let dofs = [0.3, 0.9, 1.2, 2.0];
        let j = h.joint_values(&dofs).unwrap();
        let want = [0.3, 0.9, 0.3, 0.3, 1.2, 0.4, 2.0, 2.0 / 3.0];
        for (a, b) in j.iter().zip(want) {
            assert!((a - b).abs() < 1e-12);
        }
        assert_eq!(
            h.link_poses(&dofs).unwrap(),
            h.link_poses_from_joints(&j).unwrap()
        );
        // Breakaway: the distal joint alone moves only the distal link.
        let mut jb = j.clone();
        jb[2] += 0.2;
        let (pa, pb) = (
            h.link_poses_from_joints(&j).unwrap(),
            h.link_poses_from_joints(&jb).unwrap(),
        );
        for i in 0..h.num_links() {
            assert_eq!(pa[i] == pb[i], i != 3, "link {i}");
        }
        // The distal joint turns the distal link by exactly the joint change.
        let rel = pa[3].inverse() * pb[3];
        assert!((rel.rotation.angle() - 0.2).abs() < 1e-12);
    }

    #[test]
    fn hand_bad_input_is_an_error() {
        let h = barrett_bh8_280();
        assert_eq!(
            h.link_poses(&[0.0; 3]),
            Err(HandError::WrongLength {
                what: "DOF values",
                expected: 4,
                got: 3
            })
        );
        assert!(matches!(
            h.link_poses(&[0.0, f64::NAN, 0.0, 0.0]),
            Err(HandError::NotFinite { index: 1, .. })
        ));
        assert!(matches!(
            h.link_poses(&[0.0, 0.0, 0.0, 2.6]),
            Err(HandError::OutOfLimits { index: 3, .. })
        ));
        assert!(matches!(
            h.link_poses(&[-0.1, 0.0, 0.0, 0.0]),
            Err(HandError::OutOfLimits { index: 0, .. })
        ));
        assert!(matches!(
            h.link_poses_from_joints(&[0.0; 9]),
            Err(HandError::WrongLength { expected: 8, .. })
        ));
        let mut j = vec![0.0; 8];
        j[7] = 0.9; // distal joint limit 48 deg = 0.838 rad
        let e = h.link_poses_from_joints(&j).unwrap_err();
        assert!(matches!(e, HandError::OutOfLimits { index: 7, .. }));
        assert!(e.to_string().contains("finger3 joint 1 (f3_distal)"), "{e}");
        j[7] = f64::INFINITY;
        assert!(matches!(
            h.collision_mesh(&j, &Isometry3::identity()),
            Err(HandError::NotFinite { index: 7, .. })
        ));
        // DOF values exactly at the limits are accepted (the coupled 144/3 deg meets 48 deg).
        let max = 144f64.to_radians();
        assert!(h.link_poses(&[std::f64::consts::PI, max, max, max]).is_ok());
    }

    #[test]
    fn hand_collision_mesh_closed_and_placed() {
        let h = barrett_bh8_280();
        let dofs = [0.4, 0.2, 0.7, 1.1];
        let j = h.joint_values(&dofs).unwrap();
        let palm_pose = Isometry3::new(Vector3::new(0.1, -0.2, 0.3), Vector3::new(0.3, -0.5, 0.9));
        let per_link = h.link_meshes(&j, &palm_pose).unwrap();
        assert_eq!(per_link.len(), h.num_links());
        for (i, m) in per_link.iter().enumerate() {
            assert_closed(m, &format!("link {i}"));
            assert!(volume(m) > 0.0, "link {i} wound inward");
        }
        let all = h.collision_mesh(&j, &palm_pose).unwrap();
        assert_closed(&all, "hand");
        // Vertices follow the palm pose: the palm's own mesh equals the local one moved.
        let (local, _) = h.palm().mesh();
        for (a, b) in per_link[0].0.iter().zip(local.iter()) {
            assert!((Vector3::from(*a) - (palm_pose * b).coords).norm() < 1e-12);
        }
        // Hull parts stay small: the simulator shape-casts them thousands of times a second.
        for i in 0..h.num_links() {
            for part in h.link(i).unwrap().parts() {
                if let crate::hand::LinkShape::ConvexHull { points } = part.shape() {
                    assert!(
                        points.len() <= 20,
                        "link {i}: hull of {} points",
                        points.len()
                    );
                }
            }
        }
    }
}
