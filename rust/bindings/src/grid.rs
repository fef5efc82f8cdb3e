//! Binding of the pose-error grid (`pfc_rs::grid`): a scene (hand + object mesh with its
//! BVH, built once and shared read-only by the workers), per-grasp evaluation in chunks with
//! the GIL released (a progress callback and Ctrl-C check between chunks), and the
//! robustness radius. Per-pose results are returned as numpy columns.

use numpy::{PyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyAny, PyDict};

use nalgebra::{Point3, Vector3};
use pfc_rs::defaults;
use pfc_rs::grid::{
    self, ErrorModel, EvalMode, EvalOptions, GridAxis, PoseRecord, RobustnessOptions, Sampling,
    STATUSES,
};
use pfc_rs::hand::{barrett_bh8_280, HandModel};
use pfc_rs::object::{GraspObject, ObjectOptions};
use std::sync::Arc;

use crate::pipeline::{check_friction, friction_of, result_dict, Hand, Object};
use pfc_rs::pipeline::{Grasp, Phase2b, PlannedContact, SimResult};

use crate::value_error as err;

/// A hand and an object mesh ready for simulation (the BVH is built once, here, or shared
/// with a pipeline `Object`).
#[pyclass(frozen, module = "pfc_rs._core")]
pub struct GridScene {
    hand: HandModel,
    obj: Arc<GraspObject>,
}

/// A hand given as a built-in's name ("barrett") or as a `Hand` (any description).
fn hand_of(hand: &Bound<'_, PyAny>) -> PyResult<HandModel> {
    if let Ok(h) = hand.downcast::<Hand>() {
        return Ok((*h.get().inner).clone());
    }
    let name: String = hand
        .extract()
        .map_err(|_| PyValueError::new_err("hand: expected a Hand or a built-in hand's name"))?;
    match name.to_ascii_lowercase().as_str() {
        "barrett" | "barrett_bh8_280" | "bh8-280" => Ok(barrett_bh8_280()),
        other => Err(PyValueError::new_err(format!(
            "hand: unknown hand {other:?} (known: \"barrett\"; give a Hand for others)"
        ))),
    }
}

#[pymethods]
impl GridScene {
    /// `vertices` (n, 3) metres, `triangles` (m, 3) int vertex indices (outward CCW),
    /// `hand` the name of a built-in hand ("barrett"); `cog` (3,) and `max_radius_m`
    /// override GraspIt!'s centre of gravity and torque radius, as for `Object`.
    #[new]
    #[pyo3(signature = (vertices, triangles, hand=None, cog=None, max_radius_m=None))]
    fn new(
        py: Python<'_>,
        vertices: PyReadonlyArray2<f64>,
        triangles: PyReadonlyArray2<i64>,
        hand: Option<&Bound<'_, PyAny>>,
        cog: Option<[f64; 3]>,
        max_radius_m: Option<f64>,
    ) -> PyResult<Self> {
        let hand = match hand {
            Some(h) => hand_of(h)?,
            None => barrett_bh8_280(),
        };
        if vertices.shape()[1] != 3 || triangles.shape()[1] != 3 {
            return Err(PyValueError::new_err(format!(
                "vertices and triangles must have shape (n, 3), got {:?} and {:?}",
                vertices.shape(),
                triangles.shape()
            )));
        }
        let v: Vec<[f64; 3]> = vertices
            .as_array()
            .outer_iter()
            .map(|r| [r[0], r[1], r[2]])
            .collect();
        let mut t = Vec::with_capacity(triangles.shape()[0]);
        for r in triangles.as_array().outer_iter() {
            if r.iter().any(|&i| i < 0 || i > u32::MAX as i64) {
                return Err(PyValueError::new_err(format!(
                    "triangles: index out of range in row {r:?}"
                )));
            }
            t.push([r[0] as u32, r[1] as u32, r[2] as u32]);
        }
        let opts = ObjectOptions {
            cog_override: cog,
            max_radius_override_m: max_radius_m,
            ..Default::default()
        };
        let obj = py
            .allow_threads(|| GraspObject::with_options(v, t, &opts))
            .map_err(err)?;
        Ok(GridScene {
            hand,
            obj: Arc::new(obj),
        })
    }

    /// A scene on a pipeline `Object`: shares its mesh, BVH, centre of gravity and torque
    /// radius (overrides included), so grid and `simulate` see the same object.
    #[staticmethod]
    #[pyo3(signature = (object, hand=None))]
    fn from_object(object: &Bound<'_, Object>, hand: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let hand = match hand {
            Some(h) => hand_of(h)?,
            None => barrett_bh8_280(),
        };
        Ok(GridScene {
            hand,
            obj: object.get().shared(),
        })
    }

    /// The scene's hand name.
    #[getter]
    fn hand_name(&self) -> String {
        self.hand.name().to_string()
    }

    /// GraspIt!'s torque radius of the object (metres).
    #[getter]
    fn max_radius_m(&self) -> f64 {
        self.obj.max_radius_m()
    }

    #[getter]
    fn n_triangles(&self) -> usize {
        self.obj.triangles().len()
    }

    #[getter]
    fn center_of_gravity(&self) -> [f64; 3] {
        let c = self.obj.center_of_gravity();
        [c.x, c.y, c.z]
    }

    #[getter]
    fn num_dofs(&self) -> usize {
        self.hand.num_dofs()
    }
}

fn get<'py, T: FromPyObject<'py>>(
    d: &Bound<'py, PyDict>,
    key: &str,
    what: &str,
) -> PyResult<Option<T>> {
    match d.get_item(key)? {
        Some(v) if !v.is_none() => v
            .extract()
            .map(Some)
            .map_err(|e| PyValueError::new_err(format!("{what}[{key:?}]: {e}"))),
        _ => Ok(None),
    }
}

fn need<'py, T: FromPyObject<'py>>(d: &Bound<'py, PyDict>, key: &str, what: &str) -> PyResult<T> {
    get(d, key, what)?.ok_or_else(|| PyValueError::new_err(format!("{what}: missing {key:?}")))
}

/// A grasp from a dict, the one grasp format of every binding (``pfc_rs.graspdb.Grasp.to_core``):
/// position_m (3), quaternion_wxyz (4), pregrasp_dofs (n), optional final_dofs (n),
/// contact_points_m (k x 3), contact_links (k, -1 = unknown).
pub(crate) fn grasp_of(d: &Bound<'_, PyDict>) -> PyResult<Grasp> {
    let pos: [f64; 3] = need(d, "position_m", "grasp")?;
    let q: [f64; 4] = need(d, "quaternion_wxyz", "grasp")?;
    let dofs: Vec<f64> = need(d, "pregrasp_dofs", "grasp")?;
    let mut g = Grasp::from_position_quaternion(pos, q, dofs)
        .map_err(|e| PyValueError::new_err(format!("grasp: {e}")))?;
    g.final_dofs = get(d, "final_dofs", "grasp")?;
    let pts: Vec<[f64; 3]> = get(d, "contact_points_m", "grasp")?.unwrap_or_default();
    let links: Vec<i64> = get(d, "contact_links", "grasp")?.unwrap_or_else(|| vec![-1; pts.len()]);
    if links.len() != pts.len() {
        return Err(PyValueError::new_err(format!(
            "grasp: {} contact_points_m but {} contact_links",
            pts.len(),
            links.len()
        )));
    }
    g.planned_contacts = pts
        .iter()
        .zip(&links)
        .map(|(p, &l)| PlannedContact {
            point: Point3::new(p[0], p[1], p[2]),
            link: (l >= 0).then_some(l as usize),
        })
        .collect();
    Ok(g)
}

/// An error model from a dict: x_mm, y_mm, theta_deg = (min, max, step); sampling =
/// "grid" | "uniform" | "gaussian"; n, seed, sigma_xy_mm, sigma_theta_deg.
fn model_of(d: &Bound<'_, PyDict>) -> PyResult<ErrorModel> {
    let def = ErrorModel::default();
    let axis = |key: &str, dflt: GridAxis| -> PyResult<GridAxis> {
        Ok(get::<(f64, f64, f64)>(d, key, "error_model")?
            .map_or(dflt, |(min, max, step)| GridAxis { min, max, step }))
    };
    let n: usize = get(d, "n", "error_model")?.unwrap_or(0);
    let seed: u64 = get(d, "seed", "error_model")?.unwrap_or(0);
    let sampling = match get::<String>(d, "sampling", "error_model")?
        .as_deref()
        .unwrap_or("grid")
    {
        "grid" => Sampling::Grid,
        "uniform" => Sampling::Uniform { n, seed },
        "gaussian" => Sampling::Gaussian {
            n,
            seed,
            sigma_xy_mm: get(d, "sigma_xy_mm", "error_model")?
                .unwrap_or(defaults::GAUSSIAN_SIGMA_XY_MM),
            sigma_theta_deg: get(d, "sigma_theta_deg", "error_model")?
                .unwrap_or(defaults::GAUSSIAN_SIGMA_THETA_DEG),
        },
        s => {
            return Err(PyValueError::new_err(format!(
                "error_model: sampling must be grid, uniform or gaussian, got {s:?}"
            )))
        }
    };
    let m = ErrorModel {
        x_mm: axis("x_mm", def.x_mm)?,
        y_mm: axis("y_mm", def.y_mm)?,
        theta_deg: axis("theta_deg", def.theta_deg)?,
        sampling,
    };
    m.validate()
        .map_err(|e| PyValueError::new_err(format!("error_model: {e}")))?;
    Ok(m)
}

/// Options from a dict: mode ("fc" | "epsilon"), up (3), center (3 or None), mu, fc_delta,
/// cone_edges, threshold_m, support_plane, phase2b ("auto" | "always" | "never").
fn options_of(d: &Bound<'_, PyDict>) -> PyResult<EvalOptions> {
    let mode = match get::<String>(d, "mode", "options")?
        .as_deref()
        .unwrap_or("fc")
    {
        "fc" => EvalMode::Fc,
        "epsilon" => EvalMode::Epsilon,
        m => {
            return Err(PyValueError::new_err(format!(
                "mode must be \"fc\" or \"epsilon\", got {m:?}"
            )))
        }
    };
    let mut o = EvalOptions {
        mode,
        ..Default::default()
    };
    if let Some(u) = get::<[f64; 3]>(d, "up", "options")? {
        o.up = Vector3::from(u);
    }
    o.center = get::<[f64; 3]>(d, "center", "options")?.map(Point3::from);
    o.sim.mu = get(d, "mu", "options")?;
    if let Some(f) = get::<String>(d, "friction", "options")? {
        o.sim.friction = friction_of(&f)?;
    }
    if let Some(x) = get(d, "fc_delta", "options")? {
        o.sim.fc_delta = x;
    }
    if let Some(x) = get(d, "cone_edges", "options")? {
        o.sim.cone_edges = x;
    }
    if let Some(x) = get(d, "threshold_m", "options")? {
        o.sim.threshold_m = x;
    }
    if let Some(x) = get(d, "support_plane", "options")? {
        o.sim.support_plane = x;
    }
    o.sim.phase2b = match get::<String>(d, "phase2b", "options")?
        .as_deref()
        .unwrap_or("auto")
    {
        "auto" => Phase2b::Auto,
        "always" => Phase2b::Always,
        "never" => Phase2b::Never,
        p => {
            return Err(PyValueError::new_err(format!(
                "phase2b must be auto, always or never, got {p:?}"
            )))
        }
    };
    if !o.sim.fc_delta.is_finite() {
        return Err(PyValueError::new_err(format!(
            "fc_delta must be finite, got {}",
            o.sim.fc_delta
        )));
    }
    Ok(o)
}

fn thread_pool(threads: Option<usize>) -> PyResult<Option<rayon::ThreadPool>> {
    match threads {
        None => Ok(None),
        Some(0) => Err(PyValueError::new_err(
            "threads must be >= 1 (or None for all cores)",
        )),
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .map(Some)
            .map_err(err),
    }
}

fn run<R: Send>(pool: &Option<rayon::ThreadPool>, f: impl FnOnce() -> R + Send) -> R {
    match pool {
        Some(p) => p.install(f),
        None => f(),
    }
}

fn records_dict<'py>(py: Python<'py>, recs: &[PoseRecord]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let col = |f: &dyn Fn(&PoseRecord) -> f64| recs.iter().map(f).collect::<Vec<f64>>();
    d.set_item("dx_mm", PyArray1::from_vec(py, col(&|r| r.pose.dx_mm)))?;
    d.set_item("dy_mm", PyArray1::from_vec(py, col(&|r| r.pose.dy_mm)))?;
    d.set_item(
        "dtheta_deg",
        PyArray1::from_vec(py, col(&|r| r.pose.dtheta_deg)),
    )?;
    d.set_item("epsilon", PyArray1::from_vec(py, col(&|r| r.epsilon)))?;
    d.set_item(
        "fc",
        PyArray1::from_vec(py, recs.iter().map(|r| r.fc).collect::<Vec<bool>>()),
    )?;
    d.set_item(
        "n_contacts",
        PyArray1::from_vec(py, recs.iter().map(|r| r.n_contacts).collect::<Vec<u32>>()),
    )?;
    d.set_item(
        "status",
        PyArray1::from_vec(
            py,
            recs.iter()
                .map(|r| grid::status_code(r.status))
                .collect::<Vec<u8>>(),
        ),
    )?;
    Ok(d)
}

/// Adds the pose statistics (n_poses, n_fc, p_fc, n_epsilon, mean_epsilon, epsilon_qNN,
/// share_<status>) to a summary dict.
fn statistics_into(d: &Bound<'_, PyDict>, s: &grid::PoseStatistics) -> PyResult<()> {
    d.set_item("n_poses", s.n_poses)?;
    d.set_item("n_fc", s.n_fc)?;
    d.set_item("p_fc", s.p_fc)?;
    d.set_item("n_epsilon", s.n_epsilon)?;
    d.set_item("mean_epsilon", s.mean_epsilon)?;
    for (q, v) in grid::QUANTILES.iter().zip(s.epsilon_quantiles) {
        d.set_item(format!("epsilon_q{:02}", (q * 100.0).round() as u32), v)?;
    }
    let n = s.n_poses;
    for (st, c) in STATUSES.iter().zip(s.status_counts) {
        d.set_item(
            format!("share_{}", st.as_str()),
            if n > 0 { c as f64 / n as f64 } else { f64::NAN },
        )?;
    }
    Ok(())
}

/// Evaluates one grasp over the error model (or over its poses `pose_range = (lo, hi)`,
/// model order, for a cluster task holding one chunk of a large grid). Returns
/// `(columns, summary)`: numpy columns dx_mm, dy_mm, dtheta_deg, epsilon (NaN = not
/// computed, fc mode), fc, n_contacts, status (uint8 codes into `STATUS_NAMES`), and a
/// summary dict (of the evaluated poses). Poses are simulated in chunks of `chunk` with the
/// GIL released; between chunks `progress(n_done_poses)` is called (an exception from it
/// stops the evaluation) and Ctrl-C is checked.
#[pyfunction]
#[pyo3(signature = (scene, grasp, error_model, options, threads=None, chunk=2048, progress=None, pose_range=None, detail=false))]
#[allow(clippy::too_many_arguments)]
fn grid_evaluate<'py>(
    py: Python<'py>,
    scene: &Bound<'py, GridScene>,
    grasp: &Bound<'py, PyDict>,
    error_model: &Bound<'py, PyDict>,
    options: &Bound<'py, PyDict>,
    threads: Option<usize>,
    chunk: usize,
    progress: Option<Bound<'py, PyAny>>,
    pose_range: Option<(usize, usize)>,
    detail: bool,
) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>)> {
    let g = grasp_of(grasp)?;
    let model = model_of(error_model)?;
    let opts = options_of(options)?;
    let pool = thread_pool(threads)?;
    let sc = scene.get();
    check_friction(&sc.hand, &opts.sim)?;
    let (start, end) = pose_range.unwrap_or((0, model.len()));
    if start > end || end > model.len() {
        return Err(PyValueError::new_err(format!(
            "pose_range must satisfy 0 <= lo <= hi <= {} (the model's poses), got ({start}, {end})",
            model.len()
        )));
    }
    let (planned, frame) = py
        .allow_threads(|| {
            run(&pool, || {
                grid::planned_simulation(&sc.hand, &sc.obj, &g, &opts)
            })
        })
        .map_err(err)?;
    let mut recs: Vec<PoseRecord> = Vec::with_capacity(end - start);
    let mut sims: Vec<SimResult> = Vec::new();
    let step = chunk.max(1);
    let mut lo = start;
    while lo < end {
        let hi = (lo + step).min(end);
        if detail {
            let part = py.allow_threads(|| {
                run(&pool, || {
                    grid::evaluate_indices_detailed(
                        &sc.hand,
                        &sc.obj,
                        &g,
                        frame,
                        &model,
                        lo..hi,
                        &opts,
                    )
                })
            });
            for (r, s) in part {
                recs.push(r);
                sims.push(s);
            }
        } else {
            let part = py.allow_threads(|| {
                run(&pool, || {
                    grid::evaluate_indices(&sc.hand, &sc.obj, &g, frame, &model, lo..hi, &opts)
                })
            });
            recs.extend(part);
        }
        lo = hi;
        py.check_signals()?;
        if let Some(cb) = &progress {
            cb.call1((hi - start,))?;
        }
    }
    let s = grid::summarize(&recs, &planned);
    let d = PyDict::new(py);
    let stats = grid::pose_statistics(&recs);
    // Key order of the summary table: n_poses, n_fc, p_fc, planned_*, then the rest.
    d.set_item("n_poses", stats.n_poses)?;
    d.set_item("n_fc", stats.n_fc)?;
    d.set_item("p_fc", stats.p_fc)?;
    d.set_item("planned_epsilon", s.planned_epsilon)?;
    d.set_item("planned_fc", s.planned_fc)?;
    d.set_item("planned_status", s.planned_status.as_str())?;
    d.set_item("planned_n_contacts", s.planned_n_contacts)?;
    statistics_into(&d, &stats)?;
    let c = frame.center;
    d.set_item("center_m", [c.x, c.y, c.z])?;
    let cols = records_dict(py, &recs)?;
    if detail {
        cols.set_item(
            "detail",
            sims.iter()
                .map(|s| result_dict(py, s, &sc.hand))
                .collect::<PyResult<Vec<_>>>()?,
        )?;
    }
    Ok((cols, d))
}

/// The error model's rotation centre of a grasp (object frame, metres) and the unperturbed
/// simulation behind it: `{"center_m": [x, y, z], "source": "option" | "planned_contacts" |
/// "simulated_contacts" | "center_of_gravity"}`.
#[pyfunction]
fn grid_center<'py>(
    py: Python<'py>,
    scene: &Bound<'py, GridScene>,
    grasp: &Bound<'py, PyDict>,
    options: &Bound<'py, PyDict>,
) -> PyResult<Bound<'py, PyDict>> {
    let g = grasp_of(grasp)?;
    let opts = options_of(options)?;
    let sc = scene.get();
    check_friction(&sc.hand, &opts.sim)?;
    let (planned, frame) = py
        .allow_threads(|| grid::planned_simulation(&sc.hand, &sc.obj, &g, &opts))
        .map_err(err)?;
    let source = if opts.center.is_some() {
        "option"
    } else if g.contact_centroid().is_some() {
        "planned_contacts"
    } else if !planned.contacts.is_empty() {
        "simulated_contacts"
    } else {
        "center_of_gravity"
    };
    let d = PyDict::new(py);
    let c = frame.center;
    d.set_item("center_m", [c.x, c.y, c.z])?;
    d.set_item("source", source)?;
    d.set_item("up", [frame.up.x, frame.up.y, frame.up.z])?;
    Ok(d)
}

/// The pose statistics (the summary keys that depend on the poses only) of per-pose
/// columns as returned by `grid_evaluate`, e.g. of chunks concatenated in pose order: the
/// same values, bit for bit, as one evaluation of all the poses.
#[pyfunction]
fn grid_summarize<'py>(
    py: Python<'py>,
    columns: &Bound<'py, PyDict>,
) -> PyResult<Bound<'py, PyDict>> {
    let recs = records_of(columns)?;
    let d = PyDict::new(py);
    statistics_into(&d, &grid::pose_statistics(&recs))?;
    Ok(d)
}

/// Per-pose records from the columns of `records_dict` (the inverse).
fn records_of(columns: &Bound<'_, PyDict>) -> PyResult<Vec<PoseRecord>> {
    fn col<'py, T: numpy::Element + Copy>(d: &Bound<'py, PyDict>, key: &str) -> PyResult<Vec<T>> {
        let v = d
            .get_item(key)?
            .ok_or_else(|| PyValueError::new_err(format!("columns: missing {key:?}")))?;
        let a: numpy::PyReadonlyArray1<T> = v.extract().map_err(|_| {
            PyValueError::new_err(format!(
                "columns[{key:?}]: expected a 1-D numpy array of {}",
                std::any::type_name::<T>()
            ))
        })?;
        Ok(a.as_array().to_vec())
    }
    let (dx, dy, dt) = (
        col::<f64>(columns, "dx_mm")?,
        col::<f64>(columns, "dy_mm")?,
        col::<f64>(columns, "dtheta_deg")?,
    );
    let (eps, fc) = (col::<f64>(columns, "epsilon")?, col::<bool>(columns, "fc")?);
    let (nc, st) = (
        col::<u32>(columns, "n_contacts")?,
        col::<u8>(columns, "status")?,
    );
    let n = dx.len();
    if [dy.len(), dt.len(), eps.len(), fc.len(), nc.len(), st.len()]
        .iter()
        .any(|&k| k != n)
    {
        return Err(PyValueError::new_err(
            "columns: all columns must have the same length",
        ));
    }
    (0..n)
        .map(|i| {
            let status = *STATUSES.get(st[i] as usize).ok_or_else(|| {
                PyValueError::new_err(format!(
                    "columns[\"status\"][{i}]: unknown status code {}",
                    st[i]
                ))
            })?;
            let pose = grid::PoseError {
                dx_mm: dx[i],
                dy_mm: dy[i],
                dtheta_deg: dt[i],
            };
            Ok(PoseRecord {
                pose,
                epsilon: eps[i],
                fc: fc[i],
                n_contacts: nc[i],
                status,
            })
        })
        .collect()
}

/// The robustness radius of one grasp (see `pfc_rs::grid::robustness`): dict with radius
/// (+inf if nothing fails), the failing pose (dx_mm, dy_mm, dtheta_deg, n_contacts, status)
/// or None, max_norm_evaluated, n_evaluated, within_box.
#[pyfunction]
#[pyo3(signature = (scene, grasp, error_model, options, threads=None, batch=None, xy_scale_mm=None, theta_scale_deg=None))]
#[allow(clippy::too_many_arguments)]
fn grid_robustness<'py>(
    py: Python<'py>,
    scene: &Bound<'py, GridScene>,
    grasp: &Bound<'py, PyDict>,
    error_model: &Bound<'py, PyDict>,
    options: &Bound<'py, PyDict>,
    threads: Option<usize>,
    batch: Option<usize>,
    xy_scale_mm: Option<f64>,
    theta_scale_deg: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let g = grasp_of(grasp)?;
    let model = model_of(error_model)?;
    let opts = options_of(options)?;
    let pool = thread_pool(threads)?;
    let mut ro = RobustnessOptions::default();
    ro.batch = batch.unwrap_or(ro.batch);
    ro.xy_scale_mm = xy_scale_mm.unwrap_or(ro.xy_scale_mm);
    ro.theta_scale_deg = theta_scale_deg.unwrap_or(ro.theta_scale_deg);
    let sc = scene.get();
    check_friction(&sc.hand, &opts.sim)?;
    let r = py
        .allow_threads(|| {
            run(&pool, || {
                grid::robustness_radius(&sc.hand, &sc.obj, &g, &model, &opts, &ro)
            })
        })
        .map_err(err)?;
    let d = PyDict::new(py);
    d.set_item("radius", r.radius)?;
    d.set_item("max_norm_evaluated", r.max_norm_evaluated)?;
    d.set_item("n_evaluated", r.n_evaluated)?;
    d.set_item("within_box", r.within_box)?;
    d.set_item("failing_index", r.failing_index)?;
    match r.failing {
        Some(f) => {
            let p = PyDict::new(py);
            p.set_item("dx_mm", f.pose.dx_mm)?;
            p.set_item("dy_mm", f.pose.dy_mm)?;
            p.set_item("dtheta_deg", f.pose.dtheta_deg)?;
            p.set_item("n_contacts", f.n_contacts)?;
            p.set_item("status", f.status.as_str())?;
            d.set_item("failing", p)?;
        }
        None => d.set_item("failing", py.None())?,
    }
    Ok(d)
}

type Columns3<'py> = (
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
);

/// The poses of an error model as numpy columns `(dx_mm, dy_mm, dtheta_deg)` (model order).
#[pyfunction]
fn grid_poses<'py>(py: Python<'py>, error_model: &Bound<'py, PyDict>) -> PyResult<Columns3<'py>> {
    let m = model_of(error_model)?;
    let p = m.poses();
    Ok((
        PyArray1::from_vec(py, p.iter().map(|q| q.dx_mm).collect()),
        PyArray1::from_vec(py, p.iter().map(|q| q.dy_mm).collect()),
        PyArray1::from_vec(py, p.iter().map(|q| q.dtheta_deg).collect()),
    ))
}

/// The number of poses of an error model (validated; without generating them).
#[pyfunction]
fn grid_len(error_model: &Bound<'_, PyDict>) -> PyResult<usize> {
    Ok(model_of(error_model)?.len())
}

/// Adds the grid's class, functions and constants to the extension module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<GridScene>()?;
    m.add_function(wrap_pyfunction!(grid_evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(grid_robustness, m)?)?;
    m.add_function(wrap_pyfunction!(grid_poses, m)?)?;
    m.add_function(wrap_pyfunction!(grid_len, m)?)?;
    m.add_function(wrap_pyfunction!(grid_summarize, m)?)?;
    m.add_function(wrap_pyfunction!(grid_center, m)?)?;
    m.add(
        "STATUS_NAMES",
        STATUSES.iter().map(|s| s.as_str()).collect::<Vec<_>>(),
    )?;
    m.add("GAUSSIAN_SIGMA_XY_MM", defaults::GAUSSIAN_SIGMA_XY_MM)?;
    m.add(
        "GAUSSIAN_SIGMA_THETA_DEG",
        defaults::GAUSSIAN_SIGMA_THETA_DEG,
    )?;
    m.add("ROBUSTNESS_BATCH", defaults::ROBUSTNESS_BATCH)?;
    Ok(())
}
