//! Python face of the hand model, the grasped object and the grasping pipeline (paper
//! Sec. II-A/B): `Hand`, `Object`, `simulate` and `simulate_many`. Converts arrays and dicts,
//! maps core errors to ValueError, releases the GIL around simulations. No semantics here.

use std::sync::Arc;

use numpy::ndarray::{Array2, Array3};
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray1, PyReadonlyArray2,
    PyUntypedArrayMethods,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use rayon::prelude::*;

use pfc_rs::defaults::ROTATION_TOLERANCE;
use pfc_rs::hand::{barrett_bh8_280, HandModel, Material};
use pfc_rs::object::{GraspObject, ObjectOptions};
use pfc_rs::pipeline::grasp::{check_pose, pose_from_position_quaternion};
use pfc_rs::pipeline::{
    approach, link_friction, simulate as core_simulate, ErrorFrame, Friction, Grasp, Perturbation,
    Phase2b, PlannedContact, SimOptions, SimResult,
};

use nalgebra::{
    Isometry3, Matrix3, Matrix4, Point3, Rotation3, Translation3, UnitQuaternion, Vector3,
};

use crate::grid::grasp_of;
use crate::{rows, value_error};

fn vec_f64(a: &PyReadonlyArray1<f64>) -> Vec<f64> {
    a.as_array().iter().copied().collect()
}

/// Triangle indices from any integer (n, 3) array.
fn faces_of(faces: &Bound<'_, PyAny>) -> PyResult<Vec<[u32; 3]>> {
    let np = faces.py().import("numpy")?;
    let arr = np.call_method1("asarray", (faces, "int64"))?;
    let a: PyReadonlyArray2<i64> = arr
        .extract()
        .map_err(|_| PyValueError::new_err("faces must be an (m, 3) integer array"))?;
    let shape = a.shape();
    if shape[1] != 3 {
        return Err(PyValueError::new_err(format!(
            "faces must have shape (m, 3), got {shape:?}"
        )));
    }
    a.as_array()
        .outer_iter()
        .enumerate()
        .map(|(i, r)| {
            let mut t = [0u32; 3];
            for k in 0..3 {
                t[k] = u32::try_from(r[k]).map_err(|_| {
                    PyValueError::new_err(format!("faces[{i}] has an invalid index {}", r[k]))
                })?;
            }
            Ok(t)
        })
        .collect()
}

/// A 4x4 homogeneous matrix (metres) to a pose; the rotation must be orthonormal within
/// `ROTATION_TOLERANCE` and the last row (0, 0, 0, 1).
pub(crate) fn pose_of_matrix(m: &PyReadonlyArray2<f64>, name: &str) -> PyResult<Isometry3<f64>> {
    let a = m.as_array();
    if a.shape() != [4, 4] {
        return Err(PyValueError::new_err(format!(
            "{name} must have shape (4, 4), got {:?}",
            a.shape()
        )));
    }
    if a.iter().any(|v| !v.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "{name} has a non-finite entry"
        )));
    }
    let r = Matrix3::from_fn(|i, j| a[[i, j]]);
    if (r.transpose() * r - Matrix3::identity()).abs().max() > ROTATION_TOLERANCE
        || r.determinant() < 0.0
    {
        return Err(PyValueError::new_err(format!(
            "{name}: the 3x3 block is not a rotation (within {ROTATION_TOLERANCE:e})"
        )));
    }
    if (0..3).any(|j| a[[3, j]] != 0.0) || a[[3, 3]] != 1.0 {
        return Err(PyValueError::new_err(format!(
            "{name}: the last row must be (0, 0, 0, 1)"
        )));
    }
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    let pose = Isometry3::from_parts(Translation3::new(a[[0, 3]], a[[1, 3]], a[[2, 3]]), rot);
    check_pose(name, &pose).map_err(value_error)?;
    Ok(pose)
}

pub(crate) fn matrix_of_pose<'py>(
    py: Python<'py>,
    p: &Isometry3<f64>,
) -> Bound<'py, PyArray2<f64>> {
    let m: Matrix4<f64> = p.to_homogeneous();
    Array2::from_shape_fn((4, 4), |(i, j)| m[(i, j)]).into_pyarray(py)
}

fn points_array<'py>(
    py: Python<'py>,
    pts: impl Iterator<Item = [f64; 3]>,
) -> Bound<'py, PyArray2<f64>> {
    let v: Vec<[f64; 3]> = pts.collect();
    Array2::from_shape_fn((v.len(), 3), |(i, k)| v[i][k]).into_pyarray(py)
}

/// A hand model (metres, radians). `Hand.barrett()` is the paper's Barrett BH8-280.
#[pyclass(frozen, module = "pfc_rs._core")]
pub struct Hand {
    pub(crate) inner: Arc<HandModel>,
}

#[pymethods]
impl Hand {
    /// The built-in Barrett BH8-280 (4 DOFs: spread, fingers 1-3; mu = 2.0).
    #[staticmethod]
    fn barrett() -> Self {
        Hand {
            inner: Arc::new(barrett_bh8_280()),
        }
    }

    /// A hand from its description (plain dicts and lists; the format of `pfc_rs.hands`).
    /// Raises ValueError naming the field on any problem.
    #[staticmethod]
    fn from_dict(description: &Bound<'_, PyAny>) -> PyResult<Self> {
        Ok(Hand {
            inner: Arc::new(crate::hand::hand_from_dict(description)?),
        })
    }

    /// The description of this hand (reloads with `from_dict` to the identical model).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        crate::hand::hand_to_dict(py, &self.inner)
    }

    #[getter]
    fn name(&self) -> String {
        self.inner.name().to_string()
    }

    /// Link materials (global link order; None where not given).
    #[getter]
    fn link_materials(&self) -> Vec<Option<&'static str>> {
        (0..self.inner.num_links())
            .map(|i| {
                self.inner
                    .link(i)
                    .and_then(|l| l.material())
                    .map(|m| m.as_str())
            })
            .collect()
    }

    /// Number of joints (global order: every chain's joints in turn).
    #[getter]
    fn num_joints(&self) -> usize {
        self.inner.num_joints()
    }

    /// For every joint: (dof, ratio, breakaway, min_rad, max_rad).
    #[getter]
    fn joints(&self) -> Vec<(usize, f64, bool, f64, f64)> {
        (0..self.inner.num_joints())
            .map(|g| {
                let j = self.inner.joint(g).expect("g < num_joints");
                (j.dof, j.ratio, j.breakaway, j.limits.0, j.limits.1)
            })
            .collect()
    }

    /// Whether each DOF closes in phase 3 (false: held, like the Barrett spread).
    #[getter]
    fn dof_closes(&self) -> Vec<bool> {
        self.inner.dofs().iter().map(|d| d.closes).collect()
    }

    /// DOF names, in the order DOF arrays use.
    #[getter]
    fn dof_names(&self) -> Vec<String> {
        self.inner.dofs().iter().map(|d| d.name.clone()).collect()
    }

    /// (n_dofs, 2) array of [min, max] in radians.
    #[getter]
    fn dof_limits<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let d = self.inner.dofs();
        Array2::from_shape_fn(
            (d.len(), 2),
            |(i, k)| if k == 0 { d[i].min } else { d[i].max },
        )
        .into_pyarray(py)
    }

    /// Link names (global order: palm, then every chain's links).
    #[getter]
    fn link_names(&self) -> Vec<String> {
        (0..self.inner.num_links())
            .map(|i| {
                self.inner
                    .link(i)
                    .map_or(String::new(), |l| l.name().to_string())
            })
            .collect()
    }

    /// Global indices of the fingertip links.
    #[getter]
    fn fingertips(&self) -> Vec<usize> {
        self.inner.fingertips()
    }

    /// Unit approach direction in the palm frame.
    #[getter]
    fn approach<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.approach().as_slice())
    }

    #[getter]
    fn mu(&self) -> f64 {
        self.inner.mu()
    }

    /// Coupled joint values (radians, global joint order) of DOF values.
    fn joint_values<'py>(
        &self,
        py: Python<'py>,
        dofs: PyReadonlyArray1<f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let j = self
            .inner
            .joint_values(&vec_f64(&dofs))
            .map_err(value_error)?;
        Ok(PyArray1::from_vec(py, j))
    }

    /// Forward kinematics: (n_links, 4, 4) palm-frame link poses (metres) at DOF values, or
    /// at explicit joint values when `joints` is given (after breakaway).
    #[pyo3(signature = (dofs=None, joints=None))]
    fn fk<'py>(
        &self,
        py: Python<'py>,
        dofs: Option<PyReadonlyArray1<f64>>,
        joints: Option<PyReadonlyArray1<f64>>,
    ) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let poses = match (dofs, joints) {
            (_, Some(j)) => self.inner.link_poses_from_joints(&vec_f64(&j)),
            (Some(d), None) => self.inner.link_poses(&vec_f64(&d)),
            (None, None) => return Err(PyValueError::new_err("give dofs or joints")),
        }
        .map_err(value_error)?;
        let m: Vec<Matrix4<f64>> = poses.iter().map(|p| p.to_homogeneous()).collect();
        Ok(Array3::from_shape_fn((m.len(), 4, 4), |(l, i, j)| m[l][(i, j)]).into_pyarray(py))
    }

    /// The collision geometry as one triangle soup: (vertices (n, 3) metres, faces (m, 3)) at
    /// DOF values (or explicit `joints`) with the palm at `palm_pose` (4x4, default identity).
    #[pyo3(signature = (dofs=None, palm_pose=None, joints=None))]
    fn hand_mesh<'py>(
        &self,
        py: Python<'py>,
        dofs: Option<PyReadonlyArray1<f64>>,
        palm_pose: Option<PyReadonlyArray2<f64>>,
        joints: Option<PyReadonlyArray1<f64>>,
    ) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<i64>>)> {
        let pose = match palm_pose {
            Some(p) => pose_of_matrix(&p, "palm_pose")?,
            None => Isometry3::identity(),
        };
        let j = match (dofs, joints) {
            (_, Some(j)) => vec_f64(&j),
            (Some(d), None) => self.inner.joint_values(&vec_f64(&d)).map_err(value_error)?,
            (None, None) => return Err(PyValueError::new_err("give dofs or joints")),
        };
        let (v, t) = self.inner.collision_mesh(&j, &pose).map_err(value_error)?;
        let faces = Array2::from_shape_fn((t.len(), 3), |(i, k)| t[i][k] as i64).into_pyarray(py);
        Ok((points_array(py, v.into_iter()), faces))
    }

    /// One mesh per link (global link order), like `hand_mesh` but kept apart: a list of
    /// (vertices (n, 3) metres, faces (m, 3)) pairs, for per-link checks.
    #[pyo3(signature = (joints, palm_pose=None))]
    fn link_meshes<'py>(
        &self,
        py: Python<'py>,
        joints: PyReadonlyArray1<f64>,
        palm_pose: Option<PyReadonlyArray2<f64>>,
    ) -> PyResult<Vec<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<i64>>)>> {
        let pose = match palm_pose {
            Some(p) => pose_of_matrix(&p, "palm_pose")?,
            None => Isometry3::identity(),
        };
        let meshes = self
            .inner
            .link_meshes(&vec_f64(&joints), &pose)
            .map_err(value_error)?;
        Ok(meshes
            .into_iter()
            .map(|(v, t)| {
                let faces =
                    Array2::from_shape_fn((t.len(), 3), |(i, k)| t[i][k] as i64).into_pyarray(py);
                (points_array(py, v.into_iter()), faces)
            })
            .collect())
    }

    /// The whole description as plain data, so another simulator (the MuJoCo lift test,
    /// `pfc_rs.lift`) builds the same hand: a dict with `name`, `mu`, `approach` (3,),
    /// `dofs` (list of {name, min, max, closes}; radians), `palm` ({name, index 0, parts})
    /// and `chains` (list of {name, base (4x4, palm frame, metres), joints, links}). A joint
    /// is {index (global), d, a (metres), alpha, theta_offset (radians), dof, ratio, min, max
    /// (joint value limits, radians, the DH offset excluded), breakaway}; joint k is followed by
    /// link k, whose frame is the frame after joint k's DH transform
    /// `Rz(ratio * dof + theta_offset) Tz(d) Tx(a) Rx(alpha)`. A link is {name, index
    /// (global), parts}; each part is (vertices (n, 3), faces (m, 3)), the closed convex
    /// mesh of one convex piece in its link frame (metres; round shapes to 24 segments).
    fn describe<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let h = &self.inner;
        let parts_of = |link: &pfc_rs::hand::Link| -> PyResult<Bound<'py, PyList>> {
            let out = PyList::empty(py);
            for part in link.parts() {
                let (v, t) = part.mesh();
                let faces =
                    Array2::from_shape_fn((t.len(), 3), |(i, k)| t[i][k] as i64).into_pyarray(py);
                out.append((points_array(py, v.iter().map(|p| [p.x, p.y, p.z])), faces))?;
            }
            Ok(out)
        };
        let d = PyDict::new(py);
        d.set_item("name", h.name())?;
        d.set_item("mu", h.mu())?;
        d.set_item(
            "approach",
            PyArray1::from_slice(py, h.approach().as_slice()),
        )?;
        let dofs = PyList::empty(py);
        for dof in h.dofs() {
            let dd = PyDict::new(py);
            dd.set_item("name", &dof.name)?;
            dd.set_item("min", dof.min)?;
            dd.set_item("max", dof.max)?;
            dd.set_item("closes", dof.closes)?;
            dofs.append(dd)?;
        }
        d.set_item("dofs", dofs)?;
        let palm = PyDict::new(py);
        palm.set_item("name", h.palm().name())?;
        palm.set_item("index", 0)?;
        palm.set_item("parts", parts_of(h.palm())?)?;
        d.set_item("palm", palm)?;
        let chains = PyList::empty(py);
        for (c, ch) in h.chains().iter().enumerate() {
            let cd = PyDict::new(py);
            cd.set_item("name", &ch.name)?;
            cd.set_item("base", matrix_of_pose(py, &ch.base))?;
            let joints = PyList::empty(py);
            let links = PyList::empty(py);
            for (k, (j, l)) in ch.joints.iter().zip(&ch.links).enumerate() {
                let jd = PyDict::new(py);
                jd.set_item("index", h.joint_index(c, k))?;
                jd.set_item(
                    "type",
                    if j.kind == pfc_rs::hand::JointKind::Prismatic {
                        "prismatic"
                    } else {
                        "revolute"
                    },
                )?;
                jd.set_item("d", j.dh.d)?;
                jd.set_item("a", j.dh.a)?;
                jd.set_item("alpha", j.dh.alpha)?;
                jd.set_item("theta_offset", j.dh.theta_offset)?;
                jd.set_item("dof", j.dof)?;
                jd.set_item("ratio", j.ratio)?;
                jd.set_item("min", j.limits.0)?;
                jd.set_item("max", j.limits.1)?;
                jd.set_item("breakaway", j.breakaway)?;
                joints.append(jd)?;
                let ld = PyDict::new(py);
                ld.set_item("name", l.name())?;
                ld.set_item("index", h.link_index(c, k))?;
                ld.set_item("parts", parts_of(l)?)?;
                links.append(ld)?;
            }
            cd.set_item("joints", joints)?;
            cd.set_item("links", links)?;
            chains.append(cd)?;
        }
        d.set_item("chains", chains)?;
        Ok(d)
    }

    /// Phase 1a's initial posture (DOFs, radians) for pre-grasp DOFs (paper Fig. 2).
    fn initial_posture<'py>(
        &self,
        py: Python<'py>,
        pregrasp_dofs: PyReadonlyArray1<f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let d = approach::initial_posture(&self.inner, &vec_f64(&pregrasp_dofs))
            .map_err(value_error)?;
        Ok(PyArray1::from_vec(py, d))
    }

    fn __repr__(&self) -> String {
        format!(
            "Hand('{}', {} DOFs, {} links)",
            self.inner.name(),
            self.inner.num_dofs(),
            self.inner.num_links()
        )
    }
}

/// A grasped object: vertices (n, 3) float64 in metres, faces (m, 3) integer. Repaired on
/// construction (see `repair_report`); CoG and max radius per GraspIt! unless overridden.
#[pyclass(frozen, module = "pfc_rs._core")]
pub struct Object {
    pub(crate) inner: Arc<GraspObject>,
}

impl Object {
    /// The core object, shared (for a grid scene on the same BVH).
    pub(crate) fn shared(&self) -> Arc<GraspObject> {
        Arc::clone(&self.inner)
    }
}

#[pymethods]
impl Object {
    #[new]
    #[pyo3(signature = (vertices, faces, merge_tolerance_m=None, cog=None, max_radius_m=None))]
    fn new(
        py: Python<'_>,
        vertices: PyReadonlyArray2<f64>,
        faces: &Bound<'_, PyAny>,
        merge_tolerance_m: Option<f64>,
        cog: Option<PyReadonlyArray1<f64>>,
        max_radius_m: Option<f64>,
    ) -> PyResult<Self> {
        let v = rows::<3>(&vertices, "vertices")?;
        let f = faces_of(faces)?;
        let mut opts = ObjectOptions::default();
        if let Some(m) = merge_tolerance_m {
            opts.merge_tolerance_m = m;
        }
        if let Some(c) = cog {
            let c = vec_f64(&c);
            if c.len() != 3 {
                return Err(PyValueError::new_err(format!(
                    "cog must have shape (3,), got ({},)",
                    c.len()
                )));
            }
            opts.cog_override = Some([c[0], c[1], c[2]]);
        }
        opts.max_radius_override_m = max_radius_m;
        let obj = py
            .allow_threads(|| GraspObject::with_options(v, f, &opts))
            .map_err(value_error)?;
        Ok(Object {
            inner: Arc::new(obj),
        })
    }

    /// What the repair did, as a dict of counts (and `flipped_orientation`, `is_clean`).
    #[getter]
    fn repair_report<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let r = self.inner.repair_report();
        let d = PyDict::new(py);
        d.set_item("vertices_in", r.vertices_in)?;
        d.set_item("triangles_in", r.triangles_in)?;
        d.set_item("merged_vertices", r.merged_vertices)?;
        d.set_item(
            "dropped_repeated_index_triangles",
            r.dropped_repeated_index_triangles,
        )?;
        d.set_item("dropped_zero_area_triangles", r.dropped_zero_area_triangles)?;
        d.set_item(
            "dropped_unreferenced_vertices",
            r.dropped_unreferenced_vertices,
        )?;
        d.set_item("duplicate_triangles", r.duplicate_triangles)?;
        d.set_item("boundary_edges", r.boundary_edges)?;
        d.set_item("non_manifold_edges", r.non_manifold_edges)?;
        d.set_item("flipped_orientation", r.flipped_orientation)?;
        d.set_item("vertices_out", r.vertices_out)?;
        d.set_item("triangles_out", r.triangles_out)?;
        d.set_item("is_clean", r.is_clean())?;
        Ok(d)
    }

    /// Centre of gravity (object frame, metres).
    #[getter]
    fn cog<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.center_of_gravity().coords.as_slice())
    }

    /// Max radius (metres): GraspIt!'s torque scale.
    #[getter]
    fn max_radius_m(&self) -> f64 {
        self.inner.max_radius_m()
    }

    #[getter]
    fn is_watertight(&self) -> bool {
        self.inner.is_watertight()
    }

    /// Repaired vertices (n, 3), metres.
    #[getter]
    fn vertices<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        points_array(py, self.inner.vertices().iter().map(|p| [p.x, p.y, p.z]))
    }

    /// Repaired faces (m, 3).
    #[getter]
    fn faces<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<i64>> {
        let t = self.inner.triangles();
        Array2::from_shape_fn((t.len(), 3), |(i, k)| t[i][k] as i64).into_pyarray(py)
    }

    fn __repr__(&self) -> String {
        format!(
            "Object({} triangles, watertight={})",
            self.inner.triangles().len(),
            self.inner.is_watertight()
        )
    }
}

/// With friction from materials, a hand link without a material is the caller's error
/// (raised here, naming the link); other bad options stay per-simulation statuses.
pub(crate) fn check_friction(hand: &HandModel, o: &SimOptions) -> PyResult<()> {
    if matches!(o.friction, Friction::Materials(_)) {
        link_friction(hand, o).map_err(PyValueError::new_err)?;
    }
    Ok(())
}

/// `"hand"` (one coefficient) or `"materials:<object material>"` (GraspIt!'s table).
pub(crate) fn friction_of(s: &str) -> PyResult<Friction> {
    if s == "hand" {
        return Ok(Friction::Hand);
    }
    if let Some(m) = s.strip_prefix("materials:") {
        return Material::from_name(m)
            .map(Friction::Materials)
            .ok_or_else(|| {
                let known: Vec<&str> = Material::ALL.iter().map(|m| m.as_str()).collect();
                PyValueError::new_err(format!(
                    "options['friction']: unknown object material {m:?} (GraspIt!'s: {})",
                    known.join(", ")
                ))
            });
    }
    Err(PyValueError::new_err(format!(
        "options['friction'] must be \"hand\" or \"materials:<object material>\", got {s:?}"
    )))
}

/// An option's value, or a ValueError naming the option.
fn option<'py, T: FromPyObject<'py>>(v: &Bound<'py, PyAny>, key: &str) -> PyResult<T> {
    v.extract()
        .map_err(|e| PyValueError::new_err(format!("options[{key:?}]: {e}")))
}

pub(crate) fn options_of(d: Option<&Bound<'_, PyDict>>) -> PyResult<SimOptions> {
    let mut o = SimOptions::default();
    let Some(d) = d else { return Ok(o) };
    for (k, v) in d.iter() {
        let k: String = k.extract()?;
        let v = &v;
        match k.as_str() {
            "threshold_m" => o.threshold_m = option(v, &k)?,
            "mu" => o.mu = option(v, &k)?,
            "friction" => o.friction = friction_of(&option::<String>(v, &k)?)?,
            "cone_edges" => o.cone_edges = option(v, &k)?,
            "fc_delta" => o.fc_delta = option(v, &k)?,
            "phase2b" => {
                o.phase2b = match option::<String>(v, &k)?.as_str() {
                    "auto" => Phase2b::Auto,
                    "always" => Phase2b::Always,
                    "never" => Phase2b::Never,
                    s => {
                        return Err(PyValueError::new_err(format!(
                            "options['phase2b'] must be auto, always or never, got {s:?}"
                        )))
                    }
                }
            }
            "support_plane" => o.support_plane = option(v, &k)?,
            "compute_quality" => o.compute_quality = option(v, &k)?,
            "check_penetration" => o.check_penetration = option(v, &k)?,
            "timing" => o.timing = option(v, &k)?,
            "max_cast_iterations" => o.max_cast_iterations = option(v, &k)?,
            "from_pregrasp" => o.from_pregrasp = option(v, &k)?,
            _ => return Err(PyValueError::new_err(format!("unknown option {k:?}"))),
        }
    }
    Ok(o)
}

/// The error-model frame: `up` (default +z) and rotation centre (default: the planned
/// contacts' centroid, else the object's CoG).
fn frame_of(
    grasp: &Grasp,
    obj: &GraspObject,
    up: Option<Vec<f64>>,
    center: Option<Vec<f64>>,
) -> PyResult<ErrorFrame> {
    let up = match up {
        Some(u) if u.len() == 3 => Vector3::new(u[0], u[1], u[2]),
        Some(_) => return Err(PyValueError::new_err("up must have 3 values")),
        None => Vector3::z(),
    };
    match center {
        Some(c) if c.len() == 3 => {
            ErrorFrame::new(up, Point3::new(c[0], c[1], c[2])).map_err(value_error)
        }
        Some(_) => Err(PyValueError::new_err("center must have 3 values")),
        None => ErrorFrame::for_grasp(grasp, up, obj.center_of_gravity()).map_err(value_error),
    }
}

pub(crate) fn result_dict<'py>(
    py: Python<'py>,
    r: &SimResult,
    hand: &HandModel,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("status", r.status.as_str())?;
    d.set_item("message", &r.message)?;
    d.set_item("palm_pose", matrix_of_pose(py, &r.palm_pose))?;
    d.set_item("dofs", PyArray1::from_slice(py, &r.dofs))?;
    d.set_item("joints", PyArray1::from_slice(py, &r.joints))?;
    d.set_item("initial_dofs", PyArray1::from_slice(py, &r.initial_dofs))?;
    d.set_item("backoff_m", r.backoff_m)?;
    d.set_item("pregrasp_shortfall_m", r.pregrasp_shortfall_m)?;
    d.set_item("approach_contact_link", r.approach_contact_link)?;
    d.set_item("phase2b_ran", r.phase2b_ran)?;
    d.set_item("phase2b_travel_m", r.phase2b_travel_m)?;
    let fingers = PyList::empty(py);
    for f in &r.fingers {
        let fd = PyDict::new(py);
        fd.set_item("chain", f.chain)?;
        fd.set_item("name", hand.chains().get(f.chain).map(|c| c.name.clone()))?;
        fd.set_item("stop", f.stop.as_str())?;
        fd.set_item("preshape_fraction", f.preshape_fraction)?;
        fd.set_item("preshape_contact_link", f.preshape_contact_link)?;
        fd.set_item("contact_links", f.contact_links.clone())?;
        fd.set_item("breakaway_rad", f.breakaway_rad)?;
        fingers.append(fd)?;
    }
    d.set_item("fingers", fingers)?;
    let c = PyDict::new(py);
    c.set_item(
        "points",
        points_array(
            py,
            r.contacts.iter().map(|c| [c.point.x, c.point.y, c.point.z]),
        ),
    )?;
    c.set_item(
        "normals",
        points_array(
            py,
            r.contacts
                .iter()
                .map(|c| [c.normal.x, c.normal.y, c.normal.z]),
        ),
    )?;
    c.set_item(
        "links",
        PyArray1::from_vec(py, r.contacts.iter().map(|c| c.link as i64).collect()),
    )?;
    c.set_item(
        "gaps_m",
        PyArray1::from_vec(py, r.contacts.iter().map(|c| c.gap_m).collect()),
    )?;
    d.set_item("contacts", c)?;
    d.set_item("epsilon", r.epsilon)?;
    d.set_item("force_closure", r.force_closure)?;
    d.set_item("quality_status", r.quality_status.map(|s| s.as_str()))?;
    d.set_item("max_penetration_m", r.max_penetration_m)?;
    if let Some(t) = &r.times {
        let td = PyDict::new(py);
        td.set_item("phase1a_ns", t.phase1a_ns)?;
        td.set_item("phase1b_ns", t.phase1b_ns)?;
        td.set_item("phase2a_ns", t.phase2a_ns)?;
        td.set_item("phase2b_ns", t.phase2b_ns)?;
        td.set_item("phase3_ns", t.phase3_ns)?;
        td.set_item("contacts_ns", t.contacts_ns)?;
        td.set_item("quality_ns", t.quality_ns)?;
        d.set_item("times", td)?;
    } else {
        d.set_item("times", py.None())?;
    }
    Ok(d)
}

/// One simulation of the grasping pipeline (phases 1a-3, contacts, epsilon) with the object
/// moved by `perturbation = (dx_m, dy_m, dtheta_rad)` in the support plane normal to `up`,
/// turning about `center` (default: the planned contacts' centroid, else the CoG). Returns a
/// dict (status, palm_pose, dofs, joints, fingers, contacts, epsilon, force_closure, ...).
/// Failures are statuses; malformed arguments raise ValueError.
#[pyfunction]
#[pyo3(signature = (hand, obj, grasp, perturbation=(0.0, 0.0, 0.0), up=None, center=None, options=None))]
fn simulate<'py>(
    py: Python<'py>,
    hand: &Hand,
    obj: &Object,
    grasp: &Bound<'py, PyDict>,
    perturbation: (f64, f64, f64),
    up: Option<Vec<f64>>,
    center: Option<Vec<f64>>,
    options: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let g = grasp_of(grasp)?;
    let o = options_of(options)?;
    check_friction(&hand.inner, &o)?;
    let frame = frame_of(&g, &obj.inner, up, center)?;
    let p = Perturbation::new(frame, perturbation.0, perturbation.1, perturbation.2);
    let (h, ob) = (hand.inner.clone(), obj.inner.clone());
    let r = py.allow_threads(|| core_simulate(&h, &ob, &g, &p, &o));
    result_dict(py, &r, &hand.inner)
}

/// Many perturbations of one grasp, in parallel (rayon, GIL released): `perturbations` is
/// (n, 3) of (dx_m, dy_m, dtheta_rad). Returns a dict of arrays: `epsilon` (n,),
/// `force_closure` (n,), `status` (list of n strings), `n_contacts` (n,).
#[pyfunction]
#[pyo3(signature = (hand, obj, grasp, perturbations, up=None, center=None, options=None))]
fn simulate_many<'py>(
    py: Python<'py>,
    hand: &Hand,
    obj: &Object,
    grasp: &Bound<'py, PyDict>,
    perturbations: PyReadonlyArray2<f64>,
    up: Option<Vec<f64>>,
    center: Option<Vec<f64>>,
    options: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let g = grasp_of(grasp)?;
    let o = options_of(options)?;
    check_friction(&hand.inner, &o)?;
    let frame = frame_of(&g, &obj.inner, up, center)?;
    let ps: Vec<Perturbation> = rows::<3>(&perturbations, "perturbations")?
        .into_iter()
        .map(|p| Perturbation::new(frame, p[0], p[1], p[2]))
        .collect();
    let (h, ob) = (hand.inner.clone(), obj.inner.clone());
    let out: Vec<(f64, bool, &'static str, i64)> = py.allow_threads(|| {
        ps.par_iter()
            .map(|p| {
                let r = core_simulate(&h, &ob, &g, p, &o);
                (
                    r.epsilon,
                    r.force_closure,
                    r.status.as_str(),
                    r.contacts.len() as i64,
                )
            })
            .collect()
    });
    let d = PyDict::new(py);
    d.set_item(
        "epsilon",
        PyArray1::from_vec(py, out.iter().map(|r| r.0).collect()),
    )?;
    d.set_item(
        "force_closure",
        PyArray1::from_vec(py, out.iter().map(|r| r.1).collect()),
    )?;
    d.set_item("status", out.iter().map(|r| r.2).collect::<Vec<_>>())?;
    d.set_item(
        "n_contacts",
        PyArray1::from_vec(py, out.iter().map(|r| r.3).collect()),
    )?;
    Ok(d)
}

/// Many grasps, each simulated once unperturbed, in parallel (rayon, GIL released): the
/// planner's batch. Returns one result dict per grasp, in input order. `up`: the support
/// surface's normal (default +z; it places the table of `options["support_plane"]`).
#[pyfunction]
#[pyo3(signature = (hand, obj, grasps, options=None, up=None))]
fn simulate_grasps<'py>(
    py: Python<'py>,
    hand: &Hand,
    obj: &Object,
    grasps: Vec<Bound<'py, PyDict>>,
    options: Option<&Bound<'py, PyDict>>,
    up: Option<Vec<f64>>,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    let gs: Vec<Grasp> = grasps.iter().map(grasp_of).collect::<PyResult<_>>()?;
    let o = options_of(options)?;
    check_friction(&hand.inner, &o)?;
    let mut unmoved = Perturbation::none();
    match up.as_deref() {
        Some(&[x, y, z]) => {
            unmoved.frame =
                ErrorFrame::new(Vector3::new(x, y, z), Point3::origin()).map_err(value_error)?
        }
        Some(_) => return Err(PyValueError::new_err("up must have 3 values")),
        None => {}
    }
    let (h, ob) = (hand.inner.clone(), obj.inner.clone());
    let results: Vec<_> = py.allow_threads(|| {
        gs.par_iter()
            .map(|g| core_simulate(&h, &ob, g, &unmoved, &o))
            .collect()
    });
    results
        .iter()
        .map(|r| result_dict(py, r, &hand.inner))
        .collect()
}

/// Adds `Hand`, `Object`, `simulate` and `simulate_many` to the extension module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Hand>()?;
    m.add_class::<Object>()?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_many, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_grasps, m)?)?;
    Ok(())
}
