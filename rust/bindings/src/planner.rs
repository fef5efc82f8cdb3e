//! Python face of the Eigengrasp planner: `plan_eigengrasp` (annealing runs plus the final
//! grasp of every solution) and `planner_energy` (the energy terms of one configuration).
//! Converts options and results; the GIL is released while planning.

use numpy::{PyArray1, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use nalgebra::Vector3;
use pfc_rs::pipeline::SupportPlane;
use pfc_rs::planner::{self, energy, AnnealParams, EnergyType, PlannerOptions};

use crate::pipeline::{matrix_of_pose, options_of, pose_of_matrix, result_dict, Hand, Object};
use crate::value_error;

fn energy_type(name: &str) -> PyResult<EnergyType> {
    match name {
        "guided_potential_quality" | "GUIDED_POTENTIAL_QUALITY_ENERGY" => {
            Ok(EnergyType::GuidedPotentialQuality)
        }
        "potential_quality" | "POTENTIAL_QUALITY_ENERGY" => Ok(EnergyType::PotentialQuality),
        "contact" | "CONTACT_ENERGY" => Ok(EnergyType::Contact),
        s => Err(PyValueError::new_err(format!(
            "energy must be guided_potential_quality, potential_quality or contact, got {s:?}"
        ))),
    }
}

/// Plans pre-grasps with the Eigengrasp planner and closes the hand from each (the final
/// grasp). `max_steps`: the step a run ends at (runs start at the schedule's step 30,000);
/// `runs` independent runs in parallel. Returns `{"solutions": [...], "stats": {...}}`, each
/// solution a dict with `palm_pose` (4x4), `dofs`, `amplitudes`, `energy`, `step`, `run` and
/// `final` (a simulation result dict). `options`: simulation options of the final grasps.
/// `support_up` (3 values, object frame): the object rests on a table with that normal; the
/// table is an obstacle of the search and the final grasps close on it.
#[pyfunction]
#[pyo3(signature = (hand, obj, max_steps, runs=1, seed=0, energy="guided_potential_quality", options=None, support_up=None))]
#[allow(clippy::too_many_arguments)]
fn plan_eigengrasp<'py>(
    py: Python<'py>,
    hand: &Hand,
    obj: &Object,
    max_steps: u64,
    runs: usize,
    seed: u64,
    energy: &str,
    options: Option<&Bound<'py, PyDict>>,
    support_up: Option<[f64; 3]>,
) -> PyResult<Bound<'py, PyDict>> {
    let support_up = support_up.map(|u| Vector3::new(u[0], u[1], u[2]));
    let opts = PlannerOptions {
        energy: energy_type(energy)?,
        max_steps,
        runs,
        seed,
        support_up,
        ..Default::default()
    };
    let sim = options_of(options)?;
    let (h, o) = (hand.inner.clone(), obj.inner.clone());
    let (sols, stats, finals) = py
        .allow_threads(|| {
            let (sols, stats) = planner::plan(&h, &o, &opts)?;
            let finals = planner::final_grasps(&h, &o, &sols, &sim, support_up);
            Ok::<_, planner::PlanError>((sols, stats, finals))
        })
        .map_err(value_error)?;
    let list = PyList::empty(py);
    for (s, f) in sols.iter().zip(&finals) {
        let d = PyDict::new(py);
        d.set_item("palm_pose", matrix_of_pose(py, &s.palm_pose))?;
        d.set_item("dofs", PyArray1::from_slice(py, &s.dofs))?;
        d.set_item("amplitudes", PyArray1::from_vec(py, s.state.amplitudes()))?;
        d.set_item("energy", s.energy)?;
        d.set_item("step", s.step)?;
        d.set_item("run", s.run)?;
        d.set_item("final", result_dict(py, f, &hand.inner)?)?;
        list.append(d)?;
    }
    let st = PyDict::new(py);
    st.set_item("steps", stats.steps)?;
    st.set_item("failed_steps", stats.failed_steps)?;
    st.set_item("jumps", stats.jumps)?;
    st.set_item("evaluations", stats.evaluations)?;
    st.set_item("legal", stats.legal)?;
    let out = PyDict::new(py);
    out.set_item("solutions", list)?;
    out.set_item("stats", st)?;
    out.set_item("energy", opts.energy.graspit_name())?;
    out.set_item("k0", AnnealParams::DEFAULT.k0)?;
    Ok(out)
}

/// The planner's energy terms of the hand at `palm_pose` (4x4, object frame) and `dofs`:
/// `None` when the configuration interpenetrates the object, else a dict with per-contact
/// arrays (`distance_mm`, `cos_theta`, `factor`, `points`, `normals`), `contact_energy`,
/// `marked`, `potential_quality` and the three energies. `support_up`: also `None` when a
/// link reaches below the table under the object with that normal.
#[pyfunction]
#[pyo3(signature = (hand, obj, palm_pose, dofs, support_up=None))]
fn planner_energy<'py>(
    py: Python<'py>,
    hand: &Hand,
    obj: &Object,
    palm_pose: PyReadonlyArray2<f64>,
    dofs: PyReadonlyArray1<f64>,
    support_up: Option<[f64; 3]>,
) -> PyResult<Option<Bound<'py, PyDict>>> {
    let palm = pose_of_matrix(&palm_pose, "palm_pose")?;
    let dofs = dofs.as_slice()?.to_vec();
    hand.inner.check_dofs(&dofs).map_err(value_error)?;
    let table = support_plane(&obj.inner, support_up)?;
    let Some(t) =
        py.allow_threads(|| energy::analyze(&hand.inner, &obj.inner, &palm, &dofs, table.as_ref()))
    else {
        return Ok(None);
    };
    let d = PyDict::new(py);
    let col = |f: &dyn Fn(&energy::ContactTerm) -> f64| {
        PyArray1::from_vec(py, t.contacts.iter().map(f).collect())
    };
    d.set_item("distance_mm", col(&|c| c.distance_mm))?;
    d.set_item("cos_theta", col(&|c| c.cos_theta))?;
    d.set_item("factor", col(&|c| c.factor))?;
    d.set_item("contact_energy", t.contact_energy)?;
    d.set_item("marked", t.marked)?;
    d.set_item("potential_quality", t.potential_quality)?;
    for k in [
        EnergyType::Contact,
        EnergyType::PotentialQuality,
        EnergyType::GuidedPotentialQuality,
    ] {
        d.set_item(k.graspit_name(), t.energy(k))?;
    }
    Ok(Some(d))
}

fn support_plane(
    obj: &pfc_rs::object::GraspObject,
    up: Option<[f64; 3]>,
) -> PyResult<Option<SupportPlane>> {
    up.map(|u| {
        SupportPlane::under(obj, &Vector3::new(u[0], u[1], u[2])).ok_or_else(|| {
            PyValueError::new_err(format!(
                "support_up must be a non-zero finite 3-vector, got {u:?}"
            ))
        })
    })
    .transpose()
}

/// The support plane under `obj` with normal `up` (object frame): `(unit up, offset_m)`, the
/// plane being `up . x = offset_m` (through the object's lowest vertex).
#[pyfunction]
fn support_plane_under(obj: &Object, up: [f64; 3]) -> PyResult<([f64; 3], f64)> {
    let p = support_plane(&obj.inner, Some(up))?.expect("given");
    Ok(([p.up.x, p.up.y, p.up.z], p.offset_m))
}

/// The hand's clearance above the support plane under `obj` with normal `up` (metres; the
/// lowest point of any link part, negative when the hand reaches into the table) with the
/// palm at `palm_pose` (4x4, object frame) and joint values `joints` (global order, radians).
#[pyfunction]
fn hand_clearance(
    hand: &Hand,
    obj: &Object,
    up: [f64; 3],
    palm_pose: PyReadonlyArray2<f64>,
    joints: PyReadonlyArray1<f64>,
) -> PyResult<f64> {
    let p = support_plane(&obj.inner, Some(up))?.expect("given");
    let palm = pose_of_matrix(&palm_pose, "palm_pose")?;
    let poses = hand
        .inner
        .link_poses_from_joints(joints.as_slice()?)
        .map_err(value_error)?;
    Ok(p.hand_clearance(&hand.inner, &palm, &poses))
}

/// The virtual contacts of a hand: `links` (k,), `points` (k, 3) and `normals` (k, 3) in their
/// link frames (metres), `mu` (k,).
#[pyfunction]
fn virtual_contacts<'py>(py: Python<'py>, hand: &Hand) -> PyResult<Bound<'py, PyDict>> {
    let vc = hand.inner.virtual_contacts();
    let d = PyDict::new(py);
    d.set_item("links", vc.iter().map(|c| c.link).collect::<Vec<_>>())?;
    d.set_item(
        "points",
        vc.iter()
            .map(|c| [c.point.x, c.point.y, c.point.z])
            .collect::<Vec<_>>(),
    )?;
    d.set_item(
        "normals",
        vc.iter()
            .map(|c| [c.normal.x, c.normal.y, c.normal.z])
            .collect::<Vec<_>>(),
    )?;
    d.set_item("mu", vc.iter().map(|c| c.mu).collect::<Vec<_>>())?;
    Ok(d)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let d = PlannerOptions::default();
    m.add("PLANNER_MAX_STEPS", d.max_steps)?;
    m.add("PLANNER_FIRST_STEP", d.anneal.k0)?;
    m.add("PLANNER_BEST_LIST_SIZE", planner::BEST_LIST_SIZE)?;
    m.add("PLANNER_UNIQUE_DISTANCE", planner::UNIQUE_DISTANCE)?;
    m.add_function(wrap_pyfunction!(plan_eigengrasp, m)?)?;
    m.add_function(wrap_pyfunction!(planner_energy, m)?)?;
    m.add_function(wrap_pyfunction!(virtual_contacts, m)?)?;
    m.add_function(wrap_pyfunction!(support_plane_under, m)?)?;
    m.add_function(wrap_pyfunction!(hand_clearance, m)?)?;
    Ok(())
}
