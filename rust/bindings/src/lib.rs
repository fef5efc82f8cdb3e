//! The one binding layer between the Rust core (`pfc_rs`, which knows nothing of Python)
//! and the Python package: converts arrays, maps errors to ValueError, releases the GIL
//! around heavy work. Input checking of shapes happens here; semantics stay in the core.

use numpy::{PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

mod grid;
mod hand;
mod pipeline;
mod planner;

use pfc_rs::defaults;
use pfc_rs::quality::{self, conic, Contact, Quality, QualityOptions, TorqueScale, Wrench};

/// Every core error reaches Python as a ValueError carrying the core's message.
pub(crate) fn value_error<E: std::fmt::Display>(e: E) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// Rows of an (n, N) float64 array, or a ValueError naming the argument.
pub(crate) fn rows<const N: usize>(
    a: &PyReadonlyArray2<f64>,
    name: &str,
) -> PyResult<Vec<[f64; N]>> {
    let shape = a.shape();
    if shape[1] != N {
        return Err(PyValueError::new_err(format!(
            "{name} must have shape (n, {N}), got {shape:?}"
        )));
    }
    let view = a.as_array();
    Ok(view
        .outer_iter()
        .map(|r| std::array::from_fn(|k| r[k]))
        .collect())
}

fn vec3(a: &PyReadonlyArray1<f64>, name: &str) -> PyResult<[f64; 3]> {
    let v = a.as_array();
    if v.len() != 3 {
        return Err(PyValueError::new_err(format!(
            "{name} must have shape (3,), got ({},)",
            v.len()
        )));
    }
    Ok([v[0], v[1], v[2]])
}

fn contacts_of(
    points: &PyReadonlyArray2<f64>,
    normals: &PyReadonlyArray2<f64>,
) -> PyResult<Vec<Contact>> {
    let p = rows::<3>(points, "points")?;
    let n = rows::<3>(normals, "normals")?;
    if p.len() != n.len() {
        return Err(PyValueError::new_err(format!(
            "points has {} rows but normals has {}",
            p.len(),
            n.len()
        )));
    }
    Ok(p.into_iter()
        .zip(n)
        .map(|(point, normal)| Contact { point, normal })
        .collect())
}

fn quality_dict<'py>(py: Python<'py>, q: &Quality) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("epsilon", q.epsilon)?;
    d.set_item("force_closure", q.force_closure)?;
    d.set_item("normal", PyArray1::from_slice(py, &q.normal))?;
    d.set_item("lower", q.lower)?;
    d.set_item("upper", q.upper)?;
    d.set_item("status", q.status.as_str())?;
    d.set_item("iterations", q.iterations)?;
    d.set_item("hull_points", q.vertices)?;
    d.set_item("hull_facets", q.facets)?;
    d.set_item("joggle", q.joggle)?;
    d.set_item("graspit_epsilon", quality::graspit_epsilon(q))?;
    Ok(d)
}

#[pyfunction]
#[pyo3(signature = (points, normals, mu, cone_edges, center, radius))]
fn contact_wrenches<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<f64>,
    normals: PyReadonlyArray2<f64>,
    mu: f64,
    cone_edges: usize,
    center: PyReadonlyArray1<f64>,
    radius: f64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let contacts = contacts_of(&points, &normals)?;
    let scale = TorqueScale {
        center: vec3(&center, "center")?,
        radius_m: radius,
    };
    let w = quality::contact_wrenches(&contacts, mu, cone_edges, &scale).map_err(value_error)?;
    let flat: Vec<Vec<f64>> = w.iter().map(|r| r.to_vec()).collect();
    if flat.is_empty() {
        return Ok(PyArray2::zeros(py, [0, 6], false));
    }
    PyArray2::from_vec2(py, &flat).map_err(value_error)
}

#[pyfunction]
fn grasp_quality<'py>(
    py: Python<'py>,
    wrenches: PyReadonlyArray2<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let w = rows::<6>(&wrenches, "wrenches")?;
    let q = py
        .allow_threads(|| quality::grasp_quality(&w, &QualityOptions::default()))
        .map_err(value_error)?;
    quality_dict(py, &q)
}

#[pyfunction]
fn epsilon(py: Python<'_>, wrenches: PyReadonlyArray2<f64>) -> PyResult<f64> {
    let w = rows::<6>(&wrenches, "wrenches")?;
    py.allow_threads(|| quality::epsilon(&w))
        .map_err(value_error)
}

#[pyfunction]
fn force_closure(py: Python<'_>, wrenches: PyReadonlyArray2<f64>, delta: f64) -> PyResult<bool> {
    let w = rows::<6>(&wrenches, "wrenches")?;
    py.allow_threads(|| quality::force_closure(&w, delta))
        .map_err(value_error)
}

fn batch_rows(sets: Vec<PyReadonlyArray2<f64>>) -> PyResult<Vec<Vec<Wrench>>> {
    sets.iter()
        .enumerate()
        .map(|(i, a)| rows::<6>(a, &format!("wrench set {i}")))
        .collect()
}

#[pyfunction]
fn epsilon_batch<'py>(
    py: Python<'py>,
    sets: Vec<PyReadonlyArray2<f64>>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let sets = batch_rows(sets)?;
    let out = py.allow_threads(|| quality::epsilon_batch(&sets));
    let eps: Vec<f64> = out
        .into_iter()
        .enumerate()
        .map(|(i, r)| {
            r.map(|q| q.epsilon)
                .map_err(|e| value_error(format!("wrench set {i}: {e}")))
        })
        .collect::<PyResult<_>>()?;
    Ok(PyArray1::from_vec(py, eps))
}

#[pyfunction]
fn force_closure_batch<'py>(
    py: Python<'py>,
    sets: Vec<PyReadonlyArray2<f64>>,
    delta: f64,
) -> PyResult<Bound<'py, PyArray1<bool>>> {
    let sets = batch_rows(sets)?;
    let out = py.allow_threads(|| quality::force_closure_batch(&sets, delta));
    let fc: Vec<bool> = out
        .into_iter()
        .enumerate()
        .map(|(i, r)| r.map_err(|e| value_error(format!("wrench set {i}: {e}"))))
        .collect::<PyResult<_>>()?;
    Ok(PyArray1::from_vec(py, fc))
}

/// Exact (circular) cones: epsilon by the same expanding polytope on the discs' support.
#[pyfunction]
#[pyo3(signature = (points, normals, mu, center, radius, max_iterations))]
fn exact_cone_quality<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<f64>,
    normals: PyReadonlyArray2<f64>,
    mu: f64,
    center: PyReadonlyArray1<f64>,
    radius: f64,
    max_iterations: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let contacts = contacts_of(&points, &normals)?;
    let scale = TorqueScale {
        center: vec3(&center, "center")?,
        radius_m: radius,
    };
    let mut opts = QualityOptions::default();
    opts.tolerances.max_iterations = max_iterations;
    let q = py
        .allow_threads(|| quality::epsilon::exact_cone_quality(&contacts, mu, &scale, &opts))
        .map_err(value_error)?;
    quality_dict(py, &q)
}

fn conic_dict<'py>(py: Python<'py>, d: &conic::ConicDistance) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    out.set_item("distance", d.distance)?;
    out.set_item("lower_bound", d.lower_bound)?;
    out.set_item("point", PyArray1::from_slice(py, &d.point))?;
    out.set_item("status", conic_status(&d.status))?;
    out.set_item("iterations", d.iterations)?;
    Ok(out)
}

fn conic_status(s: &conic::ConicStatus) -> String {
    match s {
        conic::ConicStatus::Solved => "solved".into(),
        conic::ConicStatus::AlmostSolved => "almost_solved".into(),
        conic::ConicStatus::Failed(m) => format!("failed: {m}"),
    }
}

/// Clarabel SOCP: distance from the origin to conv(W) (an independent reference).
#[pyfunction]
fn conic_distance<'py>(
    py: Python<'py>,
    wrenches: PyReadonlyArray2<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let w = rows::<6>(&wrenches, "wrenches")?;
    let d = py
        .allow_threads(|| conic::min_norm_distance(&w))
        .map_err(value_error)?;
    conic_dict(py, &d)
}

/// Clarabel SOCP: distance from the origin to the exact-cone wrench space.
#[pyfunction]
fn exact_cone_distance<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<f64>,
    normals: PyReadonlyArray2<f64>,
    mu: f64,
    center: PyReadonlyArray1<f64>,
    radius: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let contacts = contacts_of(&points, &normals)?;
    let scale = TorqueScale {
        center: vec3(&center, "center")?,
        radius_m: radius,
    };
    let d = py
        .allow_threads(|| conic::exact_cone_distance(&contacts, mu, &scale))
        .map_err(value_error)?;
    conic_dict(py, &d)
}

/// Clarabel SOCPs: exact-cone force closure (12 axis rays).
#[pyfunction]
fn exact_cone_force_closure<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<f64>,
    normals: PyReadonlyArray2<f64>,
    mu: f64,
    center: PyReadonlyArray1<f64>,
    radius: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let contacts = contacts_of(&points, &normals)?;
    let scale = TorqueScale {
        center: vec3(&center, "center")?,
        radius_m: radius,
    };
    let r = py
        .allow_threads(|| conic::exact_cone_force_closure(&contacts, mu, &scale))
        .map_err(value_error)?;
    let out = PyDict::new(py);
    out.set_item("force_closure", r.force_closure)?;
    out.set_item("margin", r.margin)?;
    out.set_item("status", conic_status(&r.status))?;
    Ok(out)
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("MU", defaults::MU)?;
    m.add("CONE_EDGES", defaults::CONE_EDGES)?;
    m.add("FC_DELTA", defaults::FC_DELTA)?;
    m.add("CONTACT_THRESHOLD_M", defaults::CONTACT_THRESHOLD_M)?;
    m.add("GRID_XY_HALF_RANGE_MM", defaults::GRID_XY_HALF_RANGE_MM)?;
    m.add("GRID_XY_STEP_MM", defaults::GRID_XY_STEP_MM)?;
    m.add(
        "GRID_THETA_HALF_RANGE_DEG",
        defaults::GRID_THETA_HALF_RANGE_DEG,
    )?;
    m.add("GRID_THETA_STEP_DEG", defaults::GRID_THETA_STEP_DEG)?;
    m.add("MAX_CONE_EDGES", defaults::MAX_CONE_EDGES)?;
    m.add("MAX_POSES", defaults::MAX_POSES)?;
    m.add("ROTATION_TOLERANCE", defaults::ROTATION_TOLERANCE)?;
    m.add_function(wrap_pyfunction!(contact_wrenches, m)?)?;
    m.add_function(wrap_pyfunction!(grasp_quality, m)?)?;
    m.add_function(wrap_pyfunction!(epsilon, m)?)?;
    m.add_function(wrap_pyfunction!(force_closure, m)?)?;
    m.add_function(wrap_pyfunction!(epsilon_batch, m)?)?;
    m.add_function(wrap_pyfunction!(force_closure_batch, m)?)?;
    m.add_function(wrap_pyfunction!(exact_cone_quality, m)?)?;
    m.add_function(wrap_pyfunction!(conic_distance, m)?)?;
    m.add_function(wrap_pyfunction!(exact_cone_distance, m)?)?;
    m.add_function(wrap_pyfunction!(exact_cone_force_closure, m)?)?;
    pipeline::register(m)?;
    hand::register(m)?;
    grid::register(m)?;
    planner::register(m)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
