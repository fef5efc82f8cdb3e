//! The declarative hand description: links with convex collision shapes, DH chains, DOFs
//! and their coupling. Everything is validated once, in the constructors.

use super::material::Material;
use super::HandError;
use nalgebra::{Isometry3, Point3, Unit, UnitQuaternion, Vector3};
use parry3d_f64::shape::{ConvexPolyhedron, SharedShape};
use parry3d_f64::transformation::try_convex_hull;
use std::f64::consts::FRAC_PI_2;

/// Segments around the axis when a round shape (cylinder, capsule) is triangulated for
/// [`Link::mesh`]; the collider itself stays exact.
const ROUND_MESH_SEGMENTS: usize = 24;

/// Largest size or coordinate (metres) of a hand description: beyond it a value is a units
/// mistake, and the collision queries' squared distances overflow (fuzzing found a 1e300 m
/// palm box giving contacts at -inf gaps).
pub const MAX_HAND_EXTENT_M: f64 = 1e6;

fn within_extent(v: &[f64]) -> bool {
    v.iter()
        .all(|x| x.is_finite() && x.abs() <= MAX_HAND_EXTENT_M)
}

/// A convex collision shape in its part frame (metres). Combined with a part pose it
/// places one convex piece of a link.
#[derive(Clone, Debug, PartialEq)]
pub enum LinkShape {
    /// Box centred on the part origin, axis-aligned, with these half extents.
    Box { half_extents: Vector3<f64> },
    /// All points within `radius` of the segment `a`-`b`.
    Capsule {
        a: Point3<f64>,
        b: Point3<f64>,
        radius: f64,
    },
    /// Solid cylinder centred on the part origin, axis along the part's local z (URDF's
    /// convention; parry's own cylinder is along y, the conversion is internal).
    Cylinder { half_height: f64, radius: f64 },
    /// Convex hull of these points (at least 4, not coplanar). Any point cloud or mesh
    /// vertex array can be given; only its hull is kept.
    ConvexHull { points: Vec<Point3<f64>> },
}

/// One convex piece of a link: its shape, where it sits in the link frame, and the parry
/// collider built from it (posed in the link frame by [`LinkPart::collider_pose`]).
#[derive(Clone)]
pub struct LinkPart {
    pose: Isometry3<f64>,
    shape: LinkShape,
    collider: SharedShape,
    collider_pose: Isometry3<f64>,
    mesh_vertices: Vec<Point3<f64>>,
    mesh_triangles: Vec<[u32; 3]>,
    face_planes: Vec<(Vector3<f64>, f64)>,
}

impl std::fmt::Debug for LinkPart {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LinkPart")
            .field("pose", &self.pose)
            .field("shape", &self.shape)
            .finish()
    }
}

impl LinkPart {
    /// Pose of the part frame in the link frame, as given.
    pub fn pose(&self) -> &Isometry3<f64> {
        &self.pose
    }
    /// The shape as described.
    pub fn shape(&self) -> &LinkShape {
        &self.shape
    }
    /// The parry shape for collision queries (built once).
    pub fn collider(&self) -> &SharedShape {
        &self.collider
    }
    /// Pose of [`LinkPart::collider`] in the link frame. Equals [`LinkPart::pose`] except for
    /// cylinders, whose parry axis (y) is turned onto the part's z.
    pub fn collider_pose(&self) -> &Isometry3<f64> {
        &self.collider_pose
    }
    /// Closed, outward-wound triangle mesh of the part in the link frame (metres); round
    /// shapes are approximated with 24 segments.
    pub fn mesh(&self) -> (&[Point3<f64>], &[[u32; 3]]) {
        (&self.mesh_vertices, &self.mesh_triangles)
    }
    /// A convex hull part's face planes whose normals are off its collider's axes, in the
    /// collider's frame: (unit n, h) with the part in `n . x <= h` (h its support along n,
    /// over every hull point: a valid plane whatever the normal's rounding). Where a link
    /// tapers or is chamfered its box's corners stand millimetres off it; the gap walks take
    /// these planes as separating axes there. Empty for the other shapes.
    pub fn face_planes(&self) -> &[(Vector3<f64>, f64)] {
        &self.face_planes
    }

    fn new(
        link: &str,
        index: usize,
        pose: Isometry3<f64>,
        shape: LinkShape,
    ) -> Result<Self, HandError> {
        let bad = |reason: String| HandError::BadShape {
            link: link.to_string(),
            part: index,
            reason,
        };
        let pose_ok = pose
            .translation
            .vector
            .iter()
            .chain(pose.rotation.coords.iter())
            .all(|v| v.is_finite())
            && within_extent(pose.translation.vector.as_slice());
        if !pose_ok {
            return Err(bad(format!(
                "part pose is not finite or farther than {MAX_HAND_EXTENT_M} m"
            )));
        }
        let positive = |what: &str, v: f64| {
            if v.is_finite() && v > 0.0 && v <= MAX_HAND_EXTENT_M {
                Ok(())
            } else {
                Err(bad(format!(
                    "{what} must be > 0 and <= {MAX_HAND_EXTENT_M} m, got {v}"
                )))
            }
        };
        let mut face_planes = Vec::new();
        // Sample points whose hull is the shape (exactly, or to 24 segments for round ones).
        let (collider, collider_pose, hull_points) = match &shape {
            LinkShape::Box { half_extents: h } => {
                for (axis, v) in ["x", "y", "z"].iter().zip(h.iter()) {
                    positive(&format!("box half extent {axis}"), *v)?;
                }
                let mut pts = Vec::with_capacity(8);
                for sx in [-1.0, 1.0] {
                    for sy in [-1.0, 1.0] {
                        for sz in [-1.0, 1.0] {
                            pts.push(Point3::new(sx * h.x, sy * h.y, sz * h.z));
                        }
                    }
                }
                (SharedShape::cuboid(h.x, h.y, h.z), pose, pts)
            }
            LinkShape::Capsule { a, b, radius } => {
                positive("capsule radius", *radius)?;
                if !(a
                    .coords
                    .iter()
                    .chain(b.coords.iter())
                    .all(|v| v.is_finite()))
                    || !within_extent(a.coords.as_slice())
                    || !within_extent(b.coords.as_slice())
                {
                    return Err(bad(format!(
                        "capsule end points are not finite or beyond {MAX_HAND_EXTENT_M} m"
                    )));
                }
                let mut pts = sphere_points(a, *radius);
                pts.extend(sphere_points(b, *radius));
                (SharedShape::capsule(*a, *b, *radius), pose, pts)
            }
            LinkShape::Cylinder {
                half_height,
                radius,
            } => {
                positive("cylinder half height", *half_height)?;
                positive("cylinder radius", *radius)?;
                // The contact queries use a circumscribed prism; parry cannot build one for
                // a disc or needle far thinner than wide (found by fuzzing: a panic then).
                if cylinder_proxy(*half_height, *radius).is_none() {
                    return Err(bad(format!(
                        "cylinder (half height {half_height} m, radius {radius} m) is too flat or too thin to be queried"
                    )));
                }
                let mut pts = Vec::with_capacity(2 * ROUND_MESH_SEGMENTS);
                for z in [-*half_height, *half_height] {
                    for i in 0..ROUND_MESH_SEGMENTS {
                        let t = std::f64::consts::TAU * i as f64 / ROUND_MESH_SEGMENTS as f64;
                        pts.push(Point3::new(radius * t.cos(), radius * t.sin(), z));
                    }
                }
                // parry's cylinder axis is y; Rx(+90 deg) maps y onto z.
                let fix = Isometry3::from_parts(
                    Default::default(),
                    UnitQuaternion::from_axis_angle(&Vector3::x_axis(), FRAC_PI_2),
                );
                (
                    SharedShape::cylinder(*half_height, *radius),
                    pose * fix,
                    pts,
                )
            }
            LinkShape::ConvexHull { points } => {
                if let Some(i) = points
                    .iter()
                    .position(|p| !within_extent(p.coords.as_slice()))
                {
                    return Err(bad(format!(
                        "hull point {i} is not finite or beyond {MAX_HAND_EXTENT_M} m"
                    )));
                }
                // parry accepts coplanar input and returns a flat polyhedron: reject it here.
                if !spans_3d(points) {
                    return Err(bad(format!(
                        "convex hull of {} points is degenerate (need >= 4 non-coplanar points)",
                        points.len()
                    )));
                }
                let poly = ConvexPolyhedron::from_convex_hull(points).ok_or_else(|| {
                    bad(format!(
                        "convex hull of {} points is degenerate (need >= 4 non-coplanar points)",
                        points.len()
                    ))
                })?;
                let pts = poly.points().to_vec();
                face_planes = poly
                    .faces()
                    .iter()
                    .map(|f| f.normal.into_inner())
                    .filter(|n| n.amax() <= 1.0 - 1e-9)
                    .map(|n| (n, pts.iter().fold(f64::MIN, |m, p| m.max(n.dot(&p.coords)))))
                    .collect();
                (SharedShape::new(poly), pose, pts)
            }
        };
        let (local_vertices, mesh_triangles) =
            try_convex_hull(&hull_points).map_err(|e| bad(format!("cannot triangulate: {e:?}")))?;
        let mesh_vertices = local_vertices.iter().map(|p| pose * p).collect();
        Ok(LinkPart {
            pose,
            shape,
            collider,
            collider_pose,
            mesh_vertices,
            mesh_triangles,
            face_planes,
        })
    }
}

/// The 64-sided prism circumscribing parry's cylinder (axis y) that the contact and
/// penetration queries use in its place; `None` when parry cannot build its hull.
pub(crate) fn cylinder_proxy(half_height: f64, radius: f64) -> Option<SharedShape> {
    const N: usize = 64;
    let r = radius / (std::f64::consts::PI / N as f64).cos();
    let pts: Vec<Point3<f64>> = (0..N)
        .flat_map(|i| {
            let a = std::f64::consts::TAU * i as f64 / N as f64;
            [
                Point3::new(r * a.cos(), -half_height, r * a.sin()),
                Point3::new(r * a.cos(), half_height, r * a.sin()),
            ]
        })
        .collect();
    SharedShape::convex_hull(&pts)
}

/// True when the points are not (nearly) coplanar: the thinnest spread of the cloud is
/// more than 1e-6 of its widest.
fn spans_3d(points: &[Point3<f64>]) -> bool {
    if points.len() < 4 {
        return false;
    }
    let n = points.len() as f64;
    let c = points.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / n;
    let cov = points.iter().fold(nalgebra::Matrix3::zeros(), |a, p| {
        let d = p.coords - c;
        a + d * d.transpose()
    }) / n;
    let ev = cov.symmetric_eigenvalues();
    ev.min() > 1e-12 * ev.max() && ev.max() > 0.0
}

/// Points on a sphere (8 latitudes x 24 longitudes plus poles) for a capsule's mesh.
fn sphere_points(c: &Point3<f64>, r: f64) -> Vec<Point3<f64>> {
    let mut pts = vec![c + Vector3::z() * r, c - Vector3::z() * r];
    for i in 1..8 {
        let phi = std::f64::consts::PI * i as f64 / 8.0;
        for j in 0..ROUND_MESH_SEGMENTS {
            let t = std::f64::consts::TAU * j as f64 / ROUND_MESH_SEGMENTS as f64;
            pts.push(c + Vector3::new(phi.sin() * t.cos(), phi.sin() * t.sin(), phi.cos()) * r);
        }
    }
    pts
}

/// A rigid body of the hand: a name and convex collision parts in the link frame. A link
/// may have no parts (a massless connector); the simulator then never touches it.
#[derive(Clone, Debug)]
pub struct Link {
    name: String,
    parts: Vec<LinkPart>,
    material: Option<Material>,
}

impl Link {
    /// A link from convex parts `(pose in link frame, shape)`, metres. Fails with
    /// [`HandError::BadShape`] on a non-positive size, a non-finite value or a degenerate hull.
    pub fn new(
        name: impl Into<String>,
        parts: Vec<(Isometry3<f64>, LinkShape)>,
    ) -> Result<Self, HandError> {
        let name = name.into();
        let parts = parts
            .into_iter()
            .enumerate()
            .map(|(i, (pose, shape))| LinkPart::new(&name, i, pose, shape))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Link {
            name,
            parts,
            material: None,
        })
    }

    /// A copy with this surface material (GraspIt!'s friction table gives its friction
    /// against the object's material).
    pub fn with_material(mut self, material: Option<Material>) -> Self {
        self.material = material;
        self
    }

    /// The surface material, if given.
    pub fn material(&self) -> Option<Material> {
        self.material
    }

    /// A link from its own mesh (e.g. a GraspIt!/URDF link mesh): vertices in the link frame,
    /// metres; the collider is their convex hull. Fails if the hull is degenerate.
    pub fn from_mesh(name: impl Into<String>, vertices: &[Point3<f64>]) -> Result<Self, HandError> {
        Link::new(
            name,
            vec![(
                Isometry3::identity(),
                LinkShape::ConvexHull {
                    points: vertices.to_vec(),
                },
            )],
        )
    }

    /// The link's name.
    pub fn name(&self) -> &str {
        &self.name
    }
    /// Its convex parts.
    pub fn parts(&self) -> &[LinkPart] {
        &self.parts
    }
    /// All parts as one triangle soup in the link frame (metres): each part is a closed,
    /// outward-wound shell; shells may overlap.
    pub fn mesh(&self) -> (Vec<Point3<f64>>, Vec<[u32; 3]>) {
        let mut v = Vec::new();
        let mut t = Vec::new();
        for p in &self.parts {
            let base = v.len() as u32;
            v.extend_from_slice(&p.mesh_vertices);
            t.extend(
                p.mesh_triangles
                    .iter()
                    .map(|tr| [tr[0] + base, tr[1] + base, tr[2] + base]),
            );
        }
        (v, t)
    }
}

/// Denavit-Hartenberg parameters of a joint, GraspIt!'s order:
/// `T = Rz(theta) * Tz(d) * Tx(a) * Rx(alpha)`. A revolute joint turns `theta = joint value +
/// theta_offset`; a prismatic one slides `d + joint value` (metres) with `theta = theta_offset`.
/// Metres and radians.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dh {
    pub d: f64,
    pub a: f64,
    pub alpha: f64,
    pub theta_offset: f64,
}

/// How a joint moves its link: turning about, or sliding along, the z axis of the frame
/// before it (the DH joint axis).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum JointKind {
    /// Joint value in radians, added to the DH `theta`.
    #[default]
    Revolute,
    /// Joint value in metres, added to the DH `d` (parallel-jaw fingers; GraspIt!'s prismatic
    /// DH joints).
    Prismatic,
}

/// A joint driven by one DOF: joint value = `ratio * dofs[dof]` (radians for a revolute
/// joint, metres for a prismatic one; the DH offset excluded), kept within `limits = (min,
/// max)` in the same unit. `breakaway` marks a joint that may keep closing alone after a link
/// before it in the chain has been stopped by a contact (the Barrett's distal joints), so its
/// value may leave the coupling.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Joint {
    pub kind: JointKind,
    pub dh: Dh,
    pub dof: usize,
    pub ratio: f64,
    pub limits: (f64, f64),
    pub breakaway: bool,
}

/// A degree of freedom (radians) with its range. `closes` is true for DOFs that the
/// closing phase drives toward `max`; false for the ones held still (the Barrett spread).
#[derive(Clone, Debug, PartialEq)]
pub struct Dof {
    pub name: String,
    pub min: f64,
    pub max: f64,
    pub closes: bool,
}

/// A serial chain (finger): its base pose in the palm frame and `joints[k]` followed by
/// `links[k]` (the link frame is the frame after joint k's DH transform).
#[derive(Clone, Debug)]
pub struct Chain {
    pub name: String,
    pub base: Isometry3<f64>,
    pub joints: Vec<Joint>,
    pub links: Vec<Link>,
}

/// Where a link sits in the hand, by global link index (0 = palm, then every chain's links
/// in order). Global joint indices run over every chain's joints in order, so the link after
/// global joint `j` is global link `j + 1`.
#[derive(Clone, Debug, PartialEq)]
pub struct LinkInfo {
    /// The chain (finger), `None` for the palm.
    pub chain: Option<usize>,
    /// Position in its chain (0 = nearest the palm); 0 for the palm.
    pub index_in_chain: usize,
    /// Global indices of the joints that move this link: its chain's joints up to and
    /// including its own. Empty for the palm.
    pub moving_joints: Vec<usize>,
    /// DOFs driving those joints, sorted, without repeats.
    pub moving_dofs: Vec<usize>,
    /// True for the most distal link of a chain.
    pub is_fingertip: bool,
}

/// A hand: palm, chains, DOFs, approach direction and friction coefficient, validated
/// once at construction and then immutable.
#[derive(Clone, Debug)]
pub struct HandModel {
    name: String,
    palm: Link,
    chains: Vec<Chain>,
    dofs: Vec<Dof>,
    approach: Unit<Vector3<f64>>,
    mu: f64,
    links: Vec<LinkInfo>,
    joint_start: Vec<usize>,
    dof_joints: Vec<Vec<usize>>,
    virtual_contacts: Vec<VirtualContact>,
    eigengrasps: Option<EigenGrasps>,
}

/// A virtual contact (GraspIt!'s "preset contacts" for the Eigengrasp planner): a point on a
/// link's surface and the outward normal there, in the link frame (metres), with the friction
/// coefficient the planner's quality estimate gives it. The planner measures each one's
/// distance to the object and the alignment of its normal with that direction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VirtualContact {
    /// Global link index (0 = palm).
    pub link: usize,
    pub point: Point3<f64>,
    /// Unit outward normal (from the link toward where the object should be).
    pub normal: Unit<Vector3<f64>>,
    /// Friction coefficient of the planner's wrench estimate (GraspIt!'s per-contact `sCof`).
    pub mu: f64,
}

/// Eigengrasps (Ciocarlie & Allen): a low-dimensional posture space. DOF values are
/// `origin + sum_i a_i * directions[i]`, clamped to the DOF limits (GraspIt!'s rigid
/// eigengrasp interface); each direction is a unit vector over the hand's DOFs and each
/// amplitude `a_i` ranges over `amplitude_limits[i]`.
#[derive(Clone, Debug, PartialEq)]
pub struct EigenGrasps {
    pub origin: Vec<f64>,
    pub directions: Vec<Vec<f64>>,
    pub amplitude_limits: Vec<(f64, f64)>,
}

impl HandModel {
    /// Builds and validates a hand. `approach` (palm frame, any non-zero length) is
    /// normalised; `mu` is the Coulomb friction coefficient of every link. Fails with
    /// [`HandError::BadModel`] when a chain's joint and link counts differ, a joint names a
    /// DOF that does not exist, a ratio, limit or pose is not finite, limits are reversed,
    /// or `mu` is negative.
    pub fn new(
        name: impl Into<String>,
        palm: Link,
        chains: Vec<Chain>,
        dofs: Vec<Dof>,
        approach: Vector3<f64>,
        mu: f64,
    ) -> Result<Self, HandError> {
        let bad = |m: String| Err(HandError::BadModel(m));
        for (i, d) in dofs.iter().enumerate() {
            if !(d.min.is_finite() && d.max.is_finite() && d.min <= d.max) {
                return bad(format!(
                    "DOF {i} ({}): limits [{}, {}] rad must be finite and ordered",
                    d.name, d.min, d.max
                ));
            }
        }
        if !(approach.iter().all(|v| v.is_finite()) && approach.norm() > 1e-12) {
            return bad(format!(
                "approach direction {:?} must be finite and non-zero",
                approach.as_slice()
            ));
        }
        if !(mu.is_finite() && mu >= 0.0) {
            return bad(format!(
                "friction coefficient mu = {mu} must be finite and >= 0"
            ));
        }
        let mut links = vec![LinkInfo {
            chain: None,
            index_in_chain: 0,
            moving_joints: vec![],
            moving_dofs: vec![],
            is_fingertip: false,
        }];
        let mut joint_start = Vec::with_capacity(chains.len());
        let mut dof_joints = vec![Vec::new(); dofs.len()];
        let mut next_joint = 0;
        for (c, ch) in chains.iter().enumerate() {
            if ch.joints.len() != ch.links.len() {
                return bad(format!(
                    "chain {c} ({}) has {} joints but {} links (one link follows each joint)",
                    ch.name,
                    ch.joints.len(),
                    ch.links.len()
                ));
            }
            let b = &ch.base;
            if !b
                .translation
                .vector
                .iter()
                .chain(b.rotation.coords.iter())
                .all(|v| v.is_finite())
            {
                return bad(format!("chain {c} ({}) base pose is not finite", ch.name));
            }
            if !within_extent(b.translation.vector.as_slice()) {
                return bad(format!(
                    "chain {c} ({}) base is farther than {MAX_HAND_EXTENT_M} m",
                    ch.name
                ));
            }
            joint_start.push(next_joint);
            let mut moving = Vec::new();
            for (k, j) in ch.joints.iter().enumerate() {
                let where_ = format!("chain {c} ({}) joint {k}", ch.name);
                if j.dof >= dofs.len() {
                    return bad(format!(
                        "{where_} is driven by DOF {} but the hand has {} DOFs",
                        j.dof,
                        dofs.len()
                    ));
                }
                let dh = &j.dh;
                if ![dh.d, dh.a, dh.alpha, dh.theta_offset, j.ratio]
                    .iter()
                    .all(|v| v.is_finite())
                {
                    return bad(format!("{where_}: DH parameters and ratio must be finite"));
                }
                if !within_extent(&[dh.d, dh.a]) {
                    return bad(format!(
                        "{where_}: DH d and a must be within {MAX_HAND_EXTENT_M} m"
                    ));
                }
                if !(j.limits.0.is_finite() && j.limits.1.is_finite() && j.limits.0 <= j.limits.1) {
                    return bad(format!(
                        "{where_}: limits [{}, {}] rad must be finite and ordered",
                        j.limits.0, j.limits.1
                    ));
                }
                if j.kind == JointKind::Prismatic && !within_extent(&[j.limits.0, j.limits.1]) {
                    return bad(format!(
                        "{where_}: prismatic limits must be within {MAX_HAND_EXTENT_M} m"
                    ));
                }
                let g = next_joint + k;
                moving.push(g);
                dof_joints[j.dof].push(g);
                let mut moving_dofs: Vec<usize> = ch.joints[..=k].iter().map(|jj| jj.dof).collect();
                moving_dofs.sort_unstable();
                moving_dofs.dedup();
                links.push(LinkInfo {
                    chain: Some(c),
                    index_in_chain: k,
                    moving_joints: moving.clone(),
                    moving_dofs,
                    is_fingertip: k + 1 == ch.joints.len(),
                });
            }
            next_joint += ch.joints.len();
        }
        Ok(HandModel {
            name: name.into(),
            palm,
            chains,
            dofs,
            approach: Unit::new_normalize(approach),
            mu,
            links,
            joint_start,
            dof_joints,
            virtual_contacts: Vec::new(),
            eigengrasps: None,
        })
    }

    /// A copy with these virtual contacts (the Eigengrasp planner's preset contacts). Fails
    /// when a contact names a link the hand does not have, or a value is not finite, or a
    /// friction coefficient is negative.
    pub fn with_virtual_contacts(
        mut self,
        contacts: Vec<VirtualContact>,
    ) -> Result<Self, HandError> {
        for (i, c) in contacts.iter().enumerate() {
            if c.link >= self.num_links() {
                return Err(HandError::BadModel(format!(
                    "virtual contact {i}: link {} but the hand has {} links",
                    c.link,
                    self.num_links()
                )));
            }
            let finite = c
                .point
                .coords
                .iter()
                .chain(c.normal.iter())
                .all(|v| v.is_finite());
            if !finite || !(c.mu.is_finite() && c.mu >= 0.0) {
                return Err(HandError::BadModel(format!(
                    "virtual contact {i}: point, normal and mu must be finite (mu >= 0)"
                )));
            }
        }
        self.virtual_contacts = contacts;
        Ok(self)
    }

    /// A copy with these eigengrasps. Fails unless the origin and every direction have one
    /// value per DOF, each direction has non-zero length (it is normalised here, as GraspIt!
    /// does) and amplitude limits are finite and ordered.
    pub fn with_eigengrasps(mut self, mut eg: EigenGrasps) -> Result<Self, HandError> {
        let n = self.num_dofs();
        let bad = |m: String| Err(HandError::BadModel(format!("eigengrasps: {m}")));
        if eg.origin.len() != n || eg.origin.iter().any(|v| !v.is_finite()) {
            return bad(format!("origin needs {n} finite DOF values"));
        }
        if eg.directions.is_empty() || eg.directions.len() != eg.amplitude_limits.len() {
            return bad("need at least one direction and one amplitude range per direction".into());
        }
        for (i, d) in eg.directions.iter_mut().enumerate() {
            let norm = d.iter().map(|v| v * v).sum::<f64>().sqrt();
            if d.len() != n || !norm.is_finite() || norm == 0.0 {
                return bad(format!(
                    "direction {i} needs {n} finite values, not all zero"
                ));
            }
            d.iter_mut().for_each(|v| *v /= norm);
        }
        if eg
            .amplitude_limits
            .iter()
            .any(|&(lo, hi)| !(lo.is_finite() && hi.is_finite() && lo <= hi))
        {
            return bad("amplitude limits must be finite and ordered".into());
        }
        self.eigengrasps = Some(eg);
        Ok(self)
    }

    /// The virtual contacts (empty unless given).
    pub fn virtual_contacts(&self) -> &[VirtualContact] {
        &self.virtual_contacts
    }

    /// The eigengrasps, if the hand has them.
    pub fn eigengrasps(&self) -> Option<&EigenGrasps> {
        self.eigengrasps.as_ref()
    }

    /// DOF values of eigengrasp amplitudes: origin plus the weighted directions, each DOF
    /// clamped to its limits (GraspIt!'s `checkSetDOFVals`). `None` without eigengrasps or
    /// with the wrong number of amplitudes.
    pub fn eigengrasp_dofs(&self, amplitudes: &[f64]) -> Option<Vec<f64>> {
        let eg = self.eigengrasps.as_ref()?;
        if amplitudes.len() != eg.directions.len() {
            return None;
        }
        let mut dofs = eg.origin.clone();
        for (a, d) in amplitudes.iter().zip(&eg.directions) {
            for (v, e) in dofs.iter_mut().zip(d) {
                *v += a * e;
            }
        }
        for (v, d) in dofs.iter_mut().zip(&self.dofs) {
            *v = v.clamp(d.min, d.max);
        }
        Some(dofs)
    }

    /// A copy with another friction coefficient (>= 0).
    pub fn with_mu(mut self, mu: f64) -> Result<Self, HandError> {
        if !(mu.is_finite() && mu >= 0.0) {
            return Err(HandError::BadModel(format!(
                "friction coefficient mu = {mu} must be finite and >= 0"
            )));
        }
        self.mu = mu;
        Ok(self)
    }

    /// The hand's name.
    pub fn name(&self) -> &str {
        &self.name
    }
    /// The palm link (global link 0, pose = palm frame).
    pub fn palm(&self) -> &Link {
        &self.palm
    }
    /// The chains (fingers), in global order.
    pub fn chains(&self) -> &[Chain] {
        &self.chains
    }
    /// The DOFs, in the order DOF value slices use.
    pub fn dofs(&self) -> &[Dof] {
        &self.dofs
    }
    /// Unit approach direction in the palm frame (+z for the Barrett).
    pub fn approach(&self) -> Vector3<f64> {
        self.approach.into_inner()
    }
    /// Coulomb friction coefficient of every link.
    pub fn mu(&self) -> f64 {
        self.mu
    }
    /// Number of DOFs.
    pub fn num_dofs(&self) -> usize {
        self.dofs.len()
    }
    /// Total number of joints over all chains.
    pub fn num_joints(&self) -> usize {
        self.links.len() - 1
    }
    /// Number of links including the palm (= joints + 1).
    pub fn num_links(&self) -> usize {
        self.links.len()
    }
    /// The flat link index: entry `i` describes global link `i` (0 = palm).
    pub fn link_infos(&self) -> &[LinkInfo] {
        &self.links
    }
    /// Global link `i` (0 = palm), or `None` past the end.
    pub fn link(&self, i: usize) -> Option<&Link> {
        if i == 0 {
            return Some(&self.palm);
        }
        let info = self.links.get(i)?;
        Some(&self.chains[info.chain?].links[info.index_in_chain])
    }
    /// Global joint `j`, or `None` past the end.
    pub fn joint(&self, j: usize) -> Option<&Joint> {
        let info = self.links.get(j + 1)?;
        Some(&self.chains[info.chain?].joints[info.index_in_chain])
    }
    /// Global joint index of `chains[chain].joints[k]`.
    pub fn joint_index(&self, chain: usize, k: usize) -> Option<usize> {
        let ch = self.chains.get(chain)?;
        (k < ch.joints.len()).then(|| self.joint_start[chain] + k)
    }
    /// Global link index of `chains[chain].links[k]`.
    pub fn link_index(&self, chain: usize, k: usize) -> Option<usize> {
        self.joint_index(chain, k).map(|j| j + 1)
    }
    /// Global indices of the joints driven by DOF `d` (empty past the end).
    pub fn dof_joints(&self, d: usize) -> &[usize] {
        self.dof_joints.get(d).map_or(&[], |v| v.as_slice())
    }
    /// Global link indices of the fingertips (most distal link of each non-empty chain).
    pub fn fingertips(&self) -> Vec<usize> {
        (0..self.links.len())
            .filter(|&i| self.links[i].is_fingertip)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry3d_f64::query::intersection_test;
    use parry3d_f64::shape::Ball;

    /// A chamfered, tapering prism's face planes: each holds every vertex of the part and
    /// touches it, none lies along an axis, and every slanted face is there; a box has none.
    #[test]
    fn face_planes_hold_the_part_and_touch_it() {
        let mut points = Vec::new();
        for (x, y, w) in [
            (-0.06, 0.0, 0.01),
            (-0.05, 0.01, 0.01),
            (0.0, 0.01, 0.008),
            (0.01, 0.0, 0.006),
            (0.0, -0.01, 0.008),
            (-0.05, -0.01, 0.01),
        ] {
            points.push(Point3::new(x, y, -w));
            points.push(Point3::new(x, y, w));
        }
        let link = Link::new(
            "tip",
            vec![(
                Isometry3::identity(),
                LinkShape::ConvexHull {
                    points: points.clone(),
                },
            )],
        )
        .unwrap();
        let part = &link.parts()[0];
        let planes = part.face_planes();
        // (4 slanted sides of the profile; the taper's top and bottom, split or not)
        assert!(planes.len() >= 6, "{} planes", planes.len());
        for (n, h) in planes {
            assert!(
                (n.norm() - 1.0).abs() < 1e-12 && n.amax() < 1.0 - 1e-9,
                "{n:?}"
            );
            let most = points
                .iter()
                .map(|p| n.dot(&p.coords))
                .fold(f64::MIN, f64::max);
            assert!(
                most <= h + 1e-15 && most >= h - 1e-15,
                "plane {n:?} {h}: vertices up to {most}"
            );
        }
        let slanted = [
            Vector3::new(-1.0, -1.0, 0.0),
            Vector3::new(-1.0, 1.0, 0.0),
            Vector3::new(1.0, 1.0, 0.0),
            Vector3::new(1.0, -1.0, 0.0),
        ];
        for d in slanted {
            let d = d.normalize();
            assert!(
                planes.iter().any(|(n, _)| n.dot(&d) > 0.9),
                "no face along {d:?}"
            );
        }
        let cube = Link::new(
            "box",
            vec![(
                Isometry3::identity(),
                LinkShape::Box {
                    half_extents: Vector3::new(0.01, 0.02, 0.03),
                },
            )],
        )
        .unwrap();
        assert!(cube.parts()[0].face_planes().is_empty());
    }

    fn one_joint_hand(dof: usize, limits: (f64, f64)) -> Result<HandModel, HandError> {
        let link = Link::new(
            "l",
            vec![(
                Isometry3::identity(),
                LinkShape::Box {
                    half_extents: Vector3::new(0.01, 0.01, 0.01),
                },
            )],
        )?;
        let chain = Chain {
            name: "c".into(),
            base: Isometry3::identity(),
            joints: vec![Joint {
                kind: JointKind::Revolute,
                dh: Dh {
                    d: 0.0,
                    a: 0.1,
                    alpha: 0.0,
                    theta_offset: 0.0,
                },
                dof,
                ratio: 1.0,
                limits,
                breakaway: false,
            }],
            links: vec![link],
        };
        let palm = Link::new("palm", vec![])?;
        HandModel::new(
            "test",
            palm,
            vec![chain],
            vec![Dof {
                name: "q".into(),
                min: 0.0,
                max: 1.0,
                closes: true,
            }],
            Vector3::z() * 3.0,
            1.0,
        )
    }

    #[test]
    fn hand_model_validation() {
        let h = one_joint_hand(0, (0.0, 1.0)).unwrap();
        assert_eq!(h.approach(), Vector3::z());
        assert_eq!(
            h.link_infos()[1],
            LinkInfo {
                chain: Some(0),
                index_in_chain: 0,
                moving_joints: vec![0],
                moving_dofs: vec![0],
                is_fingertip: true
            }
        );
        assert_eq!(
            (h.link_index(0, 0), h.link_index(0, 1), h.joint_index(1, 0)),
            (Some(1), None, None)
        );
        assert!(
            matches!(one_joint_hand(1, (0.0, 1.0)), Err(HandError::BadModel(m)) if m.contains("DOF 1"))
        );
        assert!(matches!(
            one_joint_hand(0, (1.0, 0.0)),
            Err(HandError::BadModel(_))
        ));
        assert!(matches!(
            one_joint_hand(0, (0.0, f64::NAN)),
            Err(HandError::BadModel(_))
        ));
        assert!(h.clone().with_mu(-1.0).is_err());
        assert_eq!(h.with_mu(0.5).unwrap().mu(), 0.5);
    }

    #[test]
    fn hand_link_shapes() {
        let bad = |s: LinkShape| Link::new("x", vec![(Isometry3::identity(), s)]).unwrap_err();
        assert!(matches!(
            bad(LinkShape::Box {
                half_extents: Vector3::new(0.1, 0.0, 0.1)
            }),
            HandError::BadShape { .. }
        ));
        assert!(matches!(
            bad(LinkShape::Cylinder {
                half_height: 0.1,
                radius: f64::NAN
            }),
            HandError::BadShape { .. }
        ));
        let flat = (0..6)
            .map(|i| Point3::new(i as f64, (i * i) as f64, 0.0))
            .collect();
        let e = bad(LinkShape::ConvexHull { points: flat });
        assert!(e.to_string().contains("degenerate"), "{e}");

        // A mesh link keeps only the hull: a cube with interior points -> 8 vertices.
        let mut pts: Vec<_> = (0..8)
            .map(|i| {
                Point3::new((i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64) * 0.02
            })
            .collect();
        pts.push(Point3::new(0.01, 0.01, 0.01));
        let l = Link::from_mesh("cube", &pts).unwrap();
        assert_eq!(l.mesh().0.len(), 8);

        // Cylinders run along the part's z; capsules between their end points.
        let l = Link::new(
            "round",
            vec![
                (
                    Isometry3::identity(),
                    LinkShape::Cylinder {
                        half_height: 0.05,
                        radius: 0.01,
                    },
                ),
                (
                    Isometry3::translation(0.1, 0.0, 0.0),
                    LinkShape::Capsule {
                        a: Point3::origin(),
                        b: Point3::new(0.0, 0.04, 0.0),
                        radius: 0.01,
                    },
                ),
            ],
        )
        .unwrap();
        let probe = |part: &LinkPart, p: Vector3<f64>| {
            intersection_test(
                part.collider_pose(),
                part.collider().as_ref(),
                &Isometry3::translation(p.x, p.y, p.z),
                &Ball::new(1e-4),
            )
            .unwrap()
        };
        let (cyl, cap) = (&l.parts()[0], &l.parts()[1]);
        assert!(
            probe(cyl, Vector3::new(0.0, 0.0, 0.049)) && !probe(cyl, Vector3::new(0.0, 0.049, 0.0))
        );
        assert!(
            probe(cap, Vector3::new(0.1, 0.049, 0.0)) && !probe(cap, Vector3::new(0.1, 0.0, 0.02))
        );
        let (v, _) = cyl.mesh();
        assert!(v
            .iter()
            .all(|p| p.z.abs() <= 0.05 + 1e-12 && p.xy().coords.norm() <= 0.01 + 1e-12));
        let (v, _) = cap.mesh();
        assert!(v.iter().all(|p| (p.y - 0.02).abs() <= 0.03 + 1e-12));
    }
}
