//! Hands as data: the conversion between a hand description (plain Python dicts and lists,
//! the JSON format documented in `pfc_rs.hands`) and the core's `HandModel`. Only type
//! conversion and field naming here; the core validates the model itself.

use nalgebra::{Isometry3, Point3, Quaternion, Translation3, Unit, UnitQuaternion, Vector3};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use pfc_rs::hand::{
    Chain, Dh, Dof, EigenGrasps, HandModel, Joint, JointKind, Link, LinkShape, Material,
    VirtualContact,
};

/// A field of the description, for messages: `hand.chains[1].joints[0].dh.a_m`.
fn at(path: &str, key: &str) -> String {
    format!("{path}.{key}")
}

fn bad(path: &str, msg: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(format!("{path}: {msg}"))
}

fn dict<'py>(v: &Bound<'py, PyAny>, path: &str) -> PyResult<Bound<'py, PyDict>> {
    v.downcast::<PyDict>().cloned().map_err(|_| {
        bad(
            path,
            format!("expected an object (dict), got {}", type_name(v)),
        )
    })
}

fn type_name(v: &Bound<'_, PyAny>) -> String {
    v.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".into())
}

/// `d[key]`, `None` when absent or null (`path` names `d` for the caller's messages).
fn field<'py>(
    d: &Bound<'py, PyDict>,
    key: &str,
    _path: &str,
) -> PyResult<Option<Bound<'py, PyAny>>> {
    Ok(d.get_item(key)?.filter(|v| !v.is_none()))
}

fn need<'py>(d: &Bound<'py, PyDict>, key: &str, path: &str) -> PyResult<Bound<'py, PyAny>> {
    field(d, key, path)?.ok_or_else(|| bad(&at(path, key), "missing"))
}

fn num(v: &Bound<'_, PyAny>, path: &str) -> PyResult<f64> {
    if v.is_instance_of::<pyo3::types::PyBool>() {
        return Err(bad(path, "expected a number, got a boolean"));
    }
    let x: f64 = v
        .extract()
        .map_err(|_| bad(path, format!("expected a number, got {}", type_name(v))))?;
    if !x.is_finite() {
        return Err(bad(path, format!("must be finite, got {x}")));
    }
    Ok(x)
}

fn nums(v: &Bound<'_, PyAny>, path: &str, n: Option<usize>) -> PyResult<Vec<f64>> {
    let items = list(v, path)?;
    if let Some(n) = n {
        if items.len() != n {
            return Err(bad(
                path,
                format!("expected {n} numbers, got {}", items.len()),
            ));
        }
    }
    items
        .iter()
        .enumerate()
        .map(|(i, x)| num(x, &format!("{path}[{i}]")))
        .collect()
}

fn list<'py>(v: &Bound<'py, PyAny>, path: &str) -> PyResult<Vec<Bound<'py, PyAny>>> {
    if v.is_instance_of::<pyo3::types::PyString>() || v.is_instance_of::<PyDict>() {
        return Err(bad(path, format!("expected a list, got {}", type_name(v))));
    }
    v.try_iter()
        .map_err(|_| bad(path, format!("expected a list, got {}", type_name(v))))?
        .collect()
}

fn vec3(v: &Bound<'_, PyAny>, path: &str) -> PyResult<Vector3<f64>> {
    let x = nums(v, path, Some(3))?;
    Ok(Vector3::new(x[0], x[1], x[2]))
}

fn string(v: &Bound<'_, PyAny>, path: &str) -> PyResult<String> {
    v.extract()
        .map_err(|_| bad(path, format!("expected a string, got {}", type_name(v))))
}

fn integer(v: &Bound<'_, PyAny>, path: &str) -> PyResult<usize> {
    if v.is_instance_of::<pyo3::types::PyBool>() {
        return Err(bad(path, "expected an integer >= 0, got a boolean"));
    }
    v.extract().map_err(|_| {
        bad(
            path,
            format!(
                "expected an integer >= 0, got {}",
                v.repr().map_or("?".into(), |r| r.to_string())
            ),
        )
    })
}

fn boolean(v: &Bound<'_, PyAny>, path: &str) -> PyResult<bool> {
    v.downcast::<pyo3::types::PyBool>()
        .map(|b| b.is_true())
        .map_err(|_| {
            bad(
                path,
                format!("expected true or false, got {}", type_name(v)),
            )
        })
}

/// A unit quaternion (w, x, y, z): kept bit for bit when it is unit to rounding (so a saved
/// description reloads to the identical model), renormalised within 1e-6, refused beyond.
fn quaternion(v: &Bound<'_, PyAny>, path: &str) -> PyResult<UnitQuaternion<f64>> {
    let q = nums(v, path, Some(4))?;
    let q = Quaternion::new(q[0], q[1], q[2], q[3]);
    let n = q.norm();
    if (n - 1.0).abs() > 1e-6 {
        return Err(bad(
            path,
            format!("not a unit quaternion (w, x, y, z): norm {n}"),
        ));
    }
    Ok(if (n - 1.0).abs() <= 4.0 * f64::EPSILON {
        Unit::new_unchecked(q)
    } else {
        Unit::new_normalize(q)
    })
}

fn pose(v: Option<Bound<'_, PyAny>>, path: &str) -> PyResult<Isometry3<f64>> {
    let Some(v) = v else {
        return Ok(Isometry3::identity());
    };
    let d = dict(&v, path)?;
    for k in d.keys() {
        let k = string(&k, path)?;
        if !["position_m", "quaternion_wxyz"].contains(&k.as_str()) {
            return Err(bad(
                path,
                format!("unknown field {k:?} (a pose has position_m and quaternion_wxyz)"),
            ));
        }
    }
    let t = match field(&d, "position_m", path)? {
        Some(p) => vec3(&p, &at(path, "position_m"))?,
        None => Vector3::zeros(),
    };
    let r = match field(&d, "quaternion_wxyz", path)? {
        Some(q) => quaternion(&q, &at(path, "quaternion_wxyz"))?,
        None => UnitQuaternion::identity(),
    };
    Ok(Isometry3::from_parts(Translation3::from(t), r))
}

fn check_keys(d: &Bound<'_, PyDict>, path: &str, allowed: &[&str]) -> PyResult<()> {
    for k in d.keys() {
        let k = string(&k, path)?;
        if !allowed.contains(&k.as_str()) {
            return Err(bad(
                path,
                format!("unknown field {k:?} (expected one of {allowed:?})"),
            ));
        }
    }
    Ok(())
}

fn part(v: &Bound<'_, PyAny>, path: &str) -> PyResult<(Isometry3<f64>, LinkShape)> {
    let d = dict(v, path)?;
    let kind = string(&need(&d, "shape", path)?, &at(path, "shape"))?;
    let p = pose(field(&d, "pose", path)?, &at(path, "pose"))?;
    let shape = match kind.as_str() {
        "box" => {
            check_keys(&d, path, &["shape", "pose", "half_extents_m"])?;
            LinkShape::Box {
                half_extents: vec3(
                    &need(&d, "half_extents_m", path)?,
                    &at(path, "half_extents_m"),
                )?,
            }
        }
        "capsule" => {
            check_keys(&d, path, &["shape", "pose", "a_m", "b_m", "radius_m"])?;
            LinkShape::Capsule {
                a: Point3::from(vec3(&need(&d, "a_m", path)?, &at(path, "a_m"))?),
                b: Point3::from(vec3(&need(&d, "b_m", path)?, &at(path, "b_m"))?),
                radius: num(&need(&d, "radius_m", path)?, &at(path, "radius_m"))?,
            }
        }
        "cylinder" => {
            check_keys(&d, path, &["shape", "pose", "half_height_m", "radius_m"])?;
            LinkShape::Cylinder {
                half_height: num(
                    &need(&d, "half_height_m", path)?,
                    &at(path, "half_height_m"),
                )?,
                radius: num(&need(&d, "radius_m", path)?, &at(path, "radius_m"))?,
            }
        }
        "convex_hull" => {
            check_keys(&d, path, &["shape", "pose", "points_m"])?;
            let pp = at(path, "points_m");
            let points = list(&need(&d, "points_m", path)?, &pp)?
                .iter()
                .enumerate()
                .map(|(i, q)| vec3(q, &format!("{pp}[{i}]")).map(Point3::from))
                .collect::<PyResult<Vec<_>>>()?;
            LinkShape::ConvexHull { points }
        }
        s => {
            return Err(bad(
                &at(path, "shape"),
                format!("unknown shape {s:?} (box, capsule, cylinder or convex_hull)"),
            ))
        }
    };
    Ok((p, shape))
}

fn material(v: Option<Bound<'_, PyAny>>, path: &str) -> PyResult<Option<Material>> {
    let Some(v) = v else { return Ok(None) };
    let name = string(&v, path)?;
    Material::from_name(&name).map(Some).ok_or_else(|| {
        let known: Vec<&str> = Material::ALL.iter().map(|m| m.as_str()).collect();
        bad(
            path,
            format!(
                "unknown material {name:?} (GraspIt!'s: {})",
                known.join(", ")
            ),
        )
    })
}

fn link(v: &Bound<'_, PyAny>, path: &str) -> PyResult<Link> {
    let d = dict(v, path)?;
    check_keys(&d, path, &["name", "material", "parts"])?;
    let name = string(&need(&d, "name", path)?, &at(path, "name"))?;
    let pp = at(path, "parts");
    let parts = match field(&d, "parts", path)? {
        Some(ps) => list(&ps, &pp)?
            .iter()
            .enumerate()
            .map(|(i, p)| part(p, &format!("{pp}[{i}]")))
            .collect::<PyResult<Vec<_>>>()?,
        None => Vec::new(),
    };
    let m = material(field(&d, "material", path)?, &at(path, "material"))?;
    Ok(Link::new(name, parts)
        .map_err(|e| bad(path, e))?
        .with_material(m))
}

fn joint(v: &Bound<'_, PyAny>, path: &str) -> PyResult<Joint> {
    let d = dict(v, path)?;
    check_keys(
        &d,
        path,
        &[
            "type",
            "dh",
            "dof",
            "ratio",
            "limits_rad",
            "limits_m",
            "breakaway",
        ],
    )?;
    let kind = match field(&d, "type", path)? {
        None => JointKind::Revolute,
        Some(t) => match string(&t, &at(path, "type"))?.as_str() {
            "revolute" => JointKind::Revolute,
            "prismatic" => JointKind::Prismatic,
            t => {
                return Err(bad(
                    &at(path, "type"),
                    format!("\"revolute\" or \"prismatic\" (DH) joints, got {t:?}"),
                ))
            }
        },
    };
    // Limits in the joint's unit: radians (revolute) or metres (prismatic).
    let (lim_key, other, kind_name) = match kind {
        JointKind::Revolute => ("limits_rad", "limits_m", "revolute"),
        JointKind::Prismatic => ("limits_m", "limits_rad", "prismatic"),
    };
    if field(&d, other, path)?.is_some() {
        return Err(bad(
            &at(path, other),
            format!("a {kind_name} joint gives its limits as {lim_key}"),
        ));
    }
    let dp = at(path, "dh");
    let dh = dict(&need(&d, "dh", path)?, &dp)?;
    check_keys(&dh, &dp, &["d_m", "a_m", "alpha_rad", "theta_offset_rad"])?;
    let get = |k: &str| -> PyResult<f64> {
        match field(&dh, k, &dp)? {
            Some(x) => num(&x, &at(&dp, k)),
            None => Ok(0.0),
        }
    };
    let limits = nums(&need(&d, lim_key, path)?, &at(path, lim_key), Some(2))?;
    Ok(Joint {
        kind,
        dh: Dh {
            d: get("d_m")?,
            a: get("a_m")?,
            alpha: get("alpha_rad")?,
            theta_offset: get("theta_offset_rad")?,
        },
        dof: integer(&need(&d, "dof", path)?, &at(path, "dof"))?,
        ratio: match field(&d, "ratio", path)? {
            Some(r) => num(&r, &at(path, "ratio"))?,
            None => 1.0,
        },
        limits: (limits[0], limits[1]),
        breakaway: match field(&d, "breakaway", path)? {
            Some(b) => boolean(&b, &at(path, "breakaway"))?,
            None => false,
        },
    })
}

/// The core hand of a description (see `pfc_rs.hands` for the format). Every problem is a
/// ValueError naming the field (`hand.chains[0].joints[1].limits_rad: ...`).
pub(crate) fn hand_from_dict(v: &Bound<'_, PyAny>) -> PyResult<HandModel> {
    let p = "hand";
    let d = dict(v, p)?;
    check_keys(
        &d,
        p,
        &[
            "format",
            "version",
            "name",
            "mu",
            "approach",
            "palm",
            "chains",
            "dofs",
            "virtual_contacts",
            "eigengrasps",
            "source",
        ],
    )?;
    let name = string(&need(&d, "name", p)?, "hand.name")?;
    let mu = num(&need(&d, "mu", p)?, "hand.mu")?;
    let approach = vec3(&need(&d, "approach", p)?, "hand.approach")?;
    let palm = link(&need(&d, "palm", p)?, "hand.palm")?;
    let mut chains = Vec::new();
    if let Some(cs) = field(&d, "chains", p)? {
        for (c, ch) in list(&cs, "hand.chains")?.iter().enumerate() {
            let cp = format!("hand.chains[{c}]");
            let cd = dict(ch, &cp)?;
            check_keys(&cd, &cp, &["name", "base", "joints", "links"])?;
            let jp = at(&cp, "joints");
            let joints = list(&need(&cd, "joints", &cp)?, &jp)?
                .iter()
                .enumerate()
                .map(|(k, j)| joint(j, &format!("{jp}[{k}]")))
                .collect::<PyResult<Vec<_>>>()?;
            let lp = at(&cp, "links");
            let links = list(&need(&cd, "links", &cp)?, &lp)?
                .iter()
                .enumerate()
                .map(|(k, l)| link(l, &format!("{lp}[{k}]")))
                .collect::<PyResult<Vec<_>>>()?;
            chains.push(Chain {
                name: string(&need(&cd, "name", &cp)?, &at(&cp, "name"))?,
                base: pose(field(&cd, "base", &cp)?, &at(&cp, "base"))?,
                joints,
                links,
            });
        }
    }
    let mut dofs = Vec::new();
    for (i, dv) in list(&need(&d, "dofs", p)?, "hand.dofs")?.iter().enumerate() {
        let dp = format!("hand.dofs[{i}]");
        let dd = dict(dv, &dp)?;
        check_keys(
            &dd,
            &dp,
            &["name", "min_rad", "max_rad", "min_m", "max_m", "closes"],
        )?;
        // A DOF driving prismatic joints gives its range in metres (min_m, max_m).
        let metres = field(&dd, "min_m", &dp)?.is_some() || field(&dd, "max_m", &dp)?.is_some();
        let (lo, hi, other) = if metres {
            ("min_m", "max_m", "min_rad")
        } else {
            ("min_rad", "max_rad", "min_m")
        };
        if field(&dd, other, &dp)?.is_some()
            || field(&dd, if metres { "max_rad" } else { "max_m" }, &dp)?.is_some()
        {
            return Err(bad(
                &dp,
                "give the range as min_rad/max_rad or as min_m/max_m (prismatic), not both",
            ));
        }
        dofs.push(Dof {
            name: string(&need(&dd, "name", &dp)?, &at(&dp, "name"))?,
            min: num(&need(&dd, lo, &dp)?, &at(&dp, lo))?,
            max: num(&need(&dd, hi, &dp)?, &at(&dp, hi))?,
            closes: boolean(&need(&dd, "closes", &dp)?, &at(&dp, "closes"))?,
        });
    }
    let mut hand = HandModel::new(name, palm, chains, dofs, approach, mu).map_err(|e| bad(p, e))?;
    if let Some(vcs) = field(&d, "virtual_contacts", p)? {
        let mut out = Vec::new();
        for (i, vc) in list(&vcs, "hand.virtual_contacts")?.iter().enumerate() {
            let vp = format!("hand.virtual_contacts[{i}]");
            let vd = dict(vc, &vp)?;
            check_keys(&vd, &vp, &["link", "point_m", "normal", "mu"])?;
            let n = vec3(&need(&vd, "normal", &vp)?, &at(&vp, "normal"))?;
            if n.norm() < 1e-12 {
                return Err(bad(&at(&vp, "normal"), "must be non-zero"));
            }
            out.push(VirtualContact {
                link: integer(&need(&vd, "link", &vp)?, &at(&vp, "link"))?,
                point: Point3::from(vec3(&need(&vd, "point_m", &vp)?, &at(&vp, "point_m"))?),
                normal: if (n.norm() - 1.0).abs() <= 4.0 * f64::EPSILON {
                    Unit::new_unchecked(n)
                } else {
                    Unit::new_normalize(n)
                },
                mu: num(&need(&vd, "mu", &vp)?, &at(&vp, "mu"))?,
            });
        }
        hand = hand
            .with_virtual_contacts(out)
            .map_err(|e| bad("hand.virtual_contacts", e))?;
    }
    if let Some(eg) = field(&d, "eigengrasps", p)? {
        let ep = "hand.eigengrasps";
        let ed = dict(&eg, ep)?;
        check_keys(&ed, ep, &["origin", "directions", "amplitude_limits"])?;
        let origin = nums(&need(&ed, "origin", ep)?, "hand.eigengrasps.origin", None)?;
        let directions = list(&need(&ed, "directions", ep)?, "hand.eigengrasps.directions")?
            .iter()
            .enumerate()
            .map(|(i, x)| nums(x, &format!("hand.eigengrasps.directions[{i}]"), None))
            .collect::<PyResult<Vec<_>>>()?;
        let amplitude_limits = list(
            &need(&ed, "amplitude_limits", ep)?,
            "hand.eigengrasps.amplitude_limits",
        )?
        .iter()
        .enumerate()
        .map(|(i, x)| {
            nums(
                x,
                &format!("hand.eigengrasps.amplitude_limits[{i}]"),
                Some(2),
            )
            .map(|v| (v[0], v[1]))
        })
        .collect::<PyResult<Vec<_>>>()?;
        hand = hand
            .with_eigengrasps(EigenGrasps {
                origin,
                directions,
                amplitude_limits,
            })
            .map_err(|e| bad(ep, e))?;
    }
    Ok(hand)
}

fn pose_dict<'py>(py: Python<'py>, p: &Isometry3<f64>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let t = p.translation.vector;
    let q = p.rotation.quaternion();
    d.set_item("position_m", vec![t.x, t.y, t.z])?;
    d.set_item("quaternion_wxyz", vec![q.w, q.i, q.j, q.k])?;
    Ok(d)
}

fn xyz(p: &Point3<f64>) -> Vec<f64> {
    vec![p.x, p.y, p.z]
}

fn link_dict<'py>(py: Python<'py>, l: &Link) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("name", l.name())?;
    d.set_item("material", l.material().map(|m| m.as_str()))?;
    let parts = PyList::empty(py);
    for part in l.parts() {
        let pd = PyDict::new(py);
        pd.set_item("pose", pose_dict(py, part.pose())?)?;
        match part.shape() {
            LinkShape::Box { half_extents: h } => {
                pd.set_item("shape", "box")?;
                pd.set_item("half_extents_m", vec![h.x, h.y, h.z])?;
            }
            LinkShape::Capsule { a, b, radius } => {
                pd.set_item("shape", "capsule")?;
                pd.set_item("a_m", xyz(a))?;
                pd.set_item("b_m", xyz(b))?;
                pd.set_item("radius_m", *radius)?;
            }
            LinkShape::Cylinder {
                half_height,
                radius,
            } => {
                pd.set_item("shape", "cylinder")?;
                pd.set_item("half_height_m", *half_height)?;
                pd.set_item("radius_m", *radius)?;
            }
            LinkShape::ConvexHull { points } => {
                pd.set_item("shape", "convex_hull")?;
                pd.set_item("points_m", points.iter().map(xyz).collect::<Vec<_>>())?;
            }
        }
        parts.append(pd)?;
    }
    d.set_item("parts", parts)?;
    Ok(d)
}

/// The description of a core hand (the inverse of [`hand_from_dict`], value for value).
pub(crate) fn hand_to_dict<'py>(py: Python<'py>, h: &HandModel) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("name", h.name())?;
    d.set_item("mu", h.mu())?;
    let a = h.approach();
    d.set_item("approach", vec![a.x, a.y, a.z])?;
    d.set_item("palm", link_dict(py, h.palm())?)?;
    let chains = PyList::empty(py);
    for ch in h.chains() {
        let cd = PyDict::new(py);
        cd.set_item("name", &ch.name)?;
        cd.set_item("base", pose_dict(py, &ch.base)?)?;
        let joints = PyList::empty(py);
        for j in &ch.joints {
            let jd = PyDict::new(py);
            let prismatic = j.kind == JointKind::Prismatic;
            jd.set_item("type", if prismatic { "prismatic" } else { "revolute" })?;
            let dh = PyDict::new(py);
            dh.set_item("d_m", j.dh.d)?;
            dh.set_item("a_m", j.dh.a)?;
            dh.set_item("alpha_rad", j.dh.alpha)?;
            dh.set_item("theta_offset_rad", j.dh.theta_offset)?;
            jd.set_item("dh", dh)?;
            jd.set_item("dof", j.dof)?;
            jd.set_item("ratio", j.ratio)?;
            jd.set_item(
                if prismatic { "limits_m" } else { "limits_rad" },
                vec![j.limits.0, j.limits.1],
            )?;
            jd.set_item("breakaway", j.breakaway)?;
            joints.append(jd)?;
        }
        cd.set_item("joints", joints)?;
        let links = PyList::empty(py);
        for l in &ch.links {
            links.append(link_dict(py, l)?)?;
        }
        cd.set_item("links", links)?;
        chains.append(cd)?;
    }
    d.set_item("chains", chains)?;
    let dofs = PyList::empty(py);
    for (i, dof) in h.dofs().iter().enumerate() {
        let dd = PyDict::new(py);
        dd.set_item("name", &dof.name)?;
        let js = h.dof_joints(i);
        let metres = !js.is_empty()
            && js
                .iter()
                .all(|&g| h.joint(g).is_some_and(|j| j.kind == JointKind::Prismatic));
        dd.set_item(if metres { "min_m" } else { "min_rad" }, dof.min)?;
        dd.set_item(if metres { "max_m" } else { "max_rad" }, dof.max)?;
        dd.set_item("closes", dof.closes)?;
        dofs.append(dd)?;
    }
    d.set_item("dofs", dofs)?;
    let vcs = PyList::empty(py);
    for c in h.virtual_contacts() {
        let vd = PyDict::new(py);
        vd.set_item("link", c.link)?;
        vd.set_item("point_m", xyz(&c.point))?;
        vd.set_item("normal", vec![c.normal.x, c.normal.y, c.normal.z])?;
        vd.set_item("mu", c.mu)?;
        vcs.append(vd)?;
    }
    d.set_item("virtual_contacts", vcs)?;
    match h.eigengrasps() {
        Some(eg) => {
            let ed = PyDict::new(py);
            ed.set_item("origin", eg.origin.clone())?;
            ed.set_item("directions", eg.directions.clone())?;
            ed.set_item(
                "amplitude_limits",
                eg.amplitude_limits
                    .iter()
                    .map(|&(a, b)| vec![a, b])
                    .collect::<Vec<_>>(),
            )?;
            d.set_item("eigengrasps", ed)?;
        }
        None => d.set_item("eigengrasps", py.None())?,
    }
    Ok(d)
}

/// GraspIt!'s materials and static friction table: `{"materials": [...], "static": [[...]]}`.
#[pyfunction]
fn friction_table<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item(
        "materials",
        Material::ALL.iter().map(|m| m.as_str()).collect::<Vec<_>>(),
    )?;
    d.set_item(
        "static",
        pfc_rs::hand::STATIC_FRICTION
            .iter()
            .map(|r| r.to_vec())
            .collect::<Vec<_>>(),
    )?;
    Ok(d)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(friction_table, m)?)?;
    m.add(
        "GRASPIT_CONTACT_THRESHOLD_M",
        pfc_rs::defaults::GRASPIT_CONTACT_THRESHOLD_M,
    )?;
    Ok(())
}
