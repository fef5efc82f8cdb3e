"""Object meshes for the grasping pipeline: loading, units, repair and GraspIt!'s frame data.

Any format trimesh reads (OBJ, STL, PLY, OFF - the Princeton Shape Benchmark's -, GLB) is
accepted. The core works in metres: give ``units="mm"`` (or any ``scale`` factor to
metres, e.g. 0.05 as URDF meshes carry) for millimetre files, as the PSB and GraspIt!
models are.

- :func:`load_object` / :func:`prepare`: load, convert and repair; ``repairs`` says what
  changed and whether the result is watertight (:func:`repair_summary` as one line).
- :func:`fingerprint`: the identity of an object as simulated (content hash, units, box,
  CoG, torque radius), stored with planned grasps; :func:`fingerprint_mismatch` compares.
- :func:`check_size`: the object's size against the hand's (:data:`HAND_OBJECT_SIZE_M`).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pfc_rs.quality import torque_scale

UNIT_SCALE = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254}
#: Largest bounding-box extent (metres) of objects the Barrett BH8-280 grasps: roughly 10 mm
#: (smaller, the fingertips cannot close on it) to 300 mm (the spread hand's span), plus
#: 50 mm for long tools held by a part (the built-in hammer is 301 mm). Outside this a unit
#: mistake is far more likely than such an object (:func:`check_size`).
HAND_OBJECT_SIZE_M = (0.010, 0.350)
#: What an open (non-watertight) mesh affects, for warnings and errors.
OPEN_MESH_EFFECTS = (
    "inside/outside tests are off (a link that passes through a hole or ends up inside the object "
    "is not detected), and the centre of gravity and torque radius (GraspIt!'s surface centroid) "
    "describe only the faces present"
)


@dataclass
class LoadedObject:
    """A mesh ready for the pipeline.

    Attributes
    ----------
    name : str
    vertices : ndarray, shape (n, 3), metres
    faces : ndarray, shape (m, 3), int64
    center_of_gravity : ndarray, shape (3,), metres
        GraspIt!'s default: area-weighted surface centroid (overridable).
    max_radius_m : float
        Largest vertex distance from the centre of gravity (overridable).
    up : ndarray, shape (3,)
        Unit normal of the support surface (table) in the object frame, for the error model.
    repairs : dict
        What loading changed: merged vertices, dropped degenerate/duplicate faces,
        ``watertight``, ``open_edges``, ``units`` and ``scale_to_m`` as given, ``source``.
    """

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    center_of_gravity: np.ndarray
    max_radius_m: float
    up: np.ndarray
    repairs: dict = field(default_factory=dict)

    @property
    def mesh(self):
        import trimesh

        return trimesh.Trimesh(self.vertices, self.faces, process=False)


def stable_up(mesh, seed: int = 0) -> np.ndarray:
    """The support normal of the most probable stable pose (trimesh's quasi-static estimate),
    expressed in the object frame."""
    import trimesh

    v = np.asarray(mesh.vertices, dtype=np.float64)
    sv = np.linalg.svd(v - v.mean(axis=0), compute_uv=False) if len(v) >= 4 else np.zeros(3)
    if sv[2] <= 1e-9 * max(sv[0], 1e-300):
        # trimesh's stable-pose search needs a solid hull (it never returns on a flat one).
        raise ValueError(
            "the mesh is flat (its vertices span no volume), so it has no stable pose: give its support "
            "normal (up=[x, y, z]; on the command line --up X Y Z)"
        )
    transforms, probs = trimesh.poses.compute_stable_poses(mesh, n_samples=1, seed=seed)
    if len(transforms) == 0:
        return np.array([0.0, 0.0, 1.0])
    t = transforms[int(np.argmax(probs))]
    # In the resting pose the table normal is +z; map it back into the object frame.
    up = t[:3, :3].T @ np.array([0.0, 0.0, 1.0])
    return up / np.linalg.norm(up)


def prepare(
    mesh,
    name: str = "object",
    *,
    units: str = "m",
    scale: float | None = None,
    up=None,
    center_of_gravity=None,
    max_radius_m: float | None = None,
    source: str | None = None,
) -> LoadedObject:
    """Validate, repair and convert a trimesh mesh (see :func:`load_object`).

    ``source`` (e.g. the file's path) names the mesh in error messages instead of ``name``.
    """
    import trimesh

    label = source or name
    if isinstance(mesh, trimesh.Scene):
        if not mesh.geometry:
            raise ValueError(f"{label}: the file holds no mesh")
        mesh = mesh.to_geometry()
    if not isinstance(mesh, trimesh.Trimesh):
        raise ValueError(f"{label}: expected a triangle mesh, got {type(mesh).__name__}")
    if units not in UNIT_SCALE:
        raise ValueError(f"units must be one of {sorted(UNIT_SCALE)}, got {units!r}")
    try:
        s = UNIT_SCALE[units] if scale is None else float(scale)
    except (TypeError, ValueError):
        raise ValueError(f"scale must be a number (factor to metres), got {scale!r}") from None
    if not (np.isfinite(s) and s > 0):
        raise ValueError(f"scale must be finite and > 0, got {scale}")
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64)
    if len(f) == 0:
        raise ValueError(f"{label}: the mesh has no faces")
    if not np.isfinite(v).all():
        raise ValueError(f"{label}: the mesh has NaN or Inf vertices")
    if f.min() < 0 or f.max() >= len(v):
        raise ValueError(f"{label}: a face index is out of range")
    m = trimesh.Trimesh(v * s, f, process=False)
    n_v, n_f = len(m.vertices), len(m.faces)
    m.merge_vertices()
    merged = n_v - len(m.vertices)
    fi = np.asarray(m.faces)
    collapsed = (fi[:, 0] == fi[:, 1]) | (fi[:, 1] == fi[:, 2]) | (fi[:, 0] == fi[:, 2])
    m.update_faces(~collapsed)
    # Slivers thinner than trimesh's merge tolerance go too, unless they close the mesh: a
    # boolean union's seam is stitched by such slivers (T-junctions), and dropping them
    # would open a closed mesh (the built-in mug: 84 open edges).
    thin = ~m.nondegenerate_faces()
    slivers_kept = 0
    if thin.any():
        trial = m.copy()
        trial.update_faces(~thin)
        if m.is_watertight and not trial.is_watertight:
            slivers_kept = int(thin.sum())
        else:
            m = trial
    degenerate = int(collapsed.sum()) + int(thin.sum()) - slivers_kept
    before = len(m.faces)
    m.update_faces(m.unique_faces())
    duplicate = before - len(m.faces)
    m.remove_unreferenced_vertices()
    if len(m.faces) == 0:
        raise ValueError(f"{label}: every face is degenerate")
    repairs = {
        "vertices_in": n_v,
        "faces_in": n_f,
        "merged_vertices": int(merged),
        "degenerate_faces_dropped": degenerate,
        "slivers_kept": slivers_kept,
        "duplicate_faces_dropped": duplicate,
        "watertight": bool(m.is_watertight),
        "open_edges": _open_edges(m),
        "units": units if scale is None else None,
        "scale_to_m": s,
    }
    if source is not None:
        repairs["source"] = str(source)
    if m.is_watertight and m.volume < 0:
        m.invert()
        repairs["inverted"] = True
    cog, radius = torque_scale(m)
    if center_of_gravity is not None:
        cog = np.asarray(center_of_gravity, dtype=np.float64)  # metres, object frame
        if cog.shape != (3,):
            raise ValueError(f"center_of_gravity must have shape (3,), got {cog.shape}")
        radius = float(np.linalg.norm(m.vertices - cog, axis=1).max())
        repairs["center_of_gravity_given"] = True
    if max_radius_m is not None:
        radius = float(max_radius_m)
        repairs["max_radius_given"] = True
    if up is None:
        try:
            up_v = stable_up(m)
        except ValueError as e:
            raise ValueError(f"{label}: {e}") from None
        repairs["up_from"] = "most probable stable pose (trimesh)"
    else:
        up_v = np.asarray(up, dtype=np.float64)
        if up_v.shape != (3,) or not np.isfinite(up_v).all() or np.linalg.norm(up_v) < 1e-12:
            raise ValueError(f"up must be a non-zero 3-vector, got {up!r}")
        up_v = up_v / np.linalg.norm(up_v)
    return LoadedObject(
        name,
        np.ascontiguousarray(m.vertices),
        np.ascontiguousarray(m.faces, dtype=np.int64),
        np.asarray(cog, dtype=np.float64),
        float(radius),
        up_v,
        repairs,
    )


def load_object(path, *, units: str = "m", scale: float | None = None, up=None, **overrides) -> LoadedObject:
    """Load a mesh file for the pipeline.

    Parameters
    ----------
    path : str or Path
        Any format trimesh reads (.obj, .stl, .ply, .off, .glb, ...), Open Inventor ASCII
        (.iv) or VRML (.wrl) (:mod:`pfc_rs.graspit_models`), or a GraspIt! object XML (.xml:
        its geometry in mm times its scaling, its ``<cog>`` as the centre of gravity with the
        torque radius measured from it, its ``<material>`` in ``repairs["material"]``;
        ``units`` and ``scale`` do not apply).
    units : {"m", "cm", "mm", "in"}
        Units of the file; the result is in metres.
    scale : float, optional
        Any factor to metres (overrides ``units``), e.g. 0.05 for a URDF ``scale``.
    up : array_like, shape (3,), optional
        Support-surface normal in the object frame; default: the most probable stable pose.
    **overrides
        ``center_of_gravity`` (metres, object frame) and ``max_radius_m``.

    Raises
    ------
    FileNotFoundError
        The file does not exist.
    ValueError
        The file is not a mesh, has no faces, NaN vertices or out-of-range indices (the
        message names the file by its path).

    The result is not size-checked (see :func:`check_size`) and may be open (``repairs``).
    """
    import trimesh

    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"no such mesh file: {p}")
    if p.suffix.lower() == ".xml":
        return _load_graspit_object(p, up=up, **overrides)
    if p.suffix.lower() in (".iv", ".wrl", ".vrml"):
        from pfc_rs import graspit_models

        v, f = graspit_models.read_geometry(p)
        return prepare(
            trimesh.Trimesh(v, f, process=False), p.stem, units=units, scale=scale, up=up, source=str(p), **overrides
        )
    try:
        mesh = trimesh.load(str(p), process=False)
    except Exception as e:  # trimesh raises many types for unreadable files
        raise ValueError(f"{p}: not a readable mesh ({type(e).__name__}: {e})") from None
    return prepare(mesh, p.stem, units=units, scale=scale, up=up, source=str(p), **overrides)


def _load_graspit_object(p: Path, *, up=None, **overrides) -> LoadedObject:
    """A GraspIt! object XML: its geometry in mm times its scaling, its ``<cog>`` as the
    centre of gravity (the torque radius measured from it, as GraspIt! does; the surface
    centroid without one) and its ``<material>`` (``repairs["material"]``)."""
    import trimesh

    from pfc_rs import graspit_models

    b = graspit_models.load_object_xml(p)
    if b.cog_m is not None and "center_of_gravity" not in overrides:
        overrides["center_of_gravity"] = b.cog_m
    obj = prepare(
        trimesh.Trimesh(b.vertices, b.faces, process=False), p.stem, units="m", up=up, source=str(p), **overrides
    )
    obj.repairs["units"] = "mm"  # GraspIt!'s unit (the scaling is in the file)
    obj.repairs["scale_to_m"] = 1e-3
    obj.repairs["material"] = b.material
    obj.repairs["graspit_object_xml"] = str(p)
    return obj


def _open_edges(m) -> int:
    """Edges used by exactly one face (0 for a closed mesh)."""
    e = np.sort(np.asarray(m.edges, dtype=np.int64), axis=1)
    if len(e) == 0:
        return 0
    _, counts = np.unique(e, axis=0, return_counts=True)
    return int((counts == 1).sum())


def repair_summary(obj) -> str:
    """One line of what loading did to a mesh (a :class:`LoadedObject` or anything with
    ``.loaded``): size, units, merged and dropped elements, watertight or not."""
    lo = getattr(obj, "loaded", obj)
    r = lo.repairs
    units = r.get("units") or f"scale {r.get('scale_to_m', 1.0):g}"
    ext = np.ptp(lo.vertices, axis=0) * 1e3
    parts = [
        f"{r.get('source', lo.name)} ({units}): {len(lo.vertices)} vertices, {len(lo.faces)} faces, "
        f"{ext[0]:.4g} x {ext[1]:.4g} x {ext[2]:.4g} mm",
        f"merged {r.get('merged_vertices', 0)} vertices",
        f"dropped {r.get('degenerate_faces_dropped', 0)} degenerate and {r.get('duplicate_faces_dropped', 0)} duplicate faces",
    ]
    if r.get("slivers_kept"):
        parts.append(f"kept {r['slivers_kept']} sliver faces that close it")
    if r.get("inverted"):
        parts.append("turned outward")
    parts.append("watertight" if r.get("watertight") else f"NOT watertight ({r.get('open_edges', '?')} open edges)")
    return "; ".join(parts)


def check_size(obj, size_m=HAND_OBJECT_SIZE_M) -> None:
    """Refuse an object whose largest bounding-box extent is outside ``size_m`` (metres;
    default the Barrett's :data:`HAND_OBJECT_SIZE_M`): almost always a unit mistake.

    Raises ``ValueError`` stating the size, the units it was read in, and the units or scale
    that would bring it into range.
    """
    lo = getattr(obj, "loaded", obj)
    r = lo.repairs
    ext = float(np.ptp(lo.vertices, axis=0).max())
    lo_m, hi_m = size_m
    if lo_m <= ext <= hi_m:
        return
    s = float(r.get("scale_to_m", 1.0))
    raw = ext / s  # the size in the file's own numbers
    fits = [u for u, f in UNIT_SCALE.items() if lo_m <= raw * f <= hi_m]
    given = r.get("units") or f"scale {s:g}"
    mid = (lo_m * hi_m) ** 0.5
    hint = (
        f"if the file is in {' or '.join(fits)}, give --units {fits[0]}; else " if fits else "give "
    ) + f"--scale FACTOR (metres per file unit: {mid / raw:.3g} would make it {mid * 1e3:.0f} mm)"
    raise ValueError(
        f"{r.get('source', lo.name)}: the object is {_size(ext)} across (largest extent, read as {given}); "
        f"the Barrett hand grasps objects of about {lo_m * 1e3:g}-{hi_m * 1e3:g} mm: {hint}, "
        "or pass --allow-any-size if it really is that size"
    )


def _size(m: float) -> str:
    return f"{m * 1e3:.3g} mm" if m < 1.0 else f"{m:.3g} m"


#: Relative tolerance of the box in :func:`fingerprint_mismatch` (only used to explain a
#: hash mismatch; the hash itself is compared exactly).
FINGERPRINT_RTOL = 1e-9


def fingerprint(obj) -> dict:
    """The identity of an object as simulated, stored with every planned grasp.

    ``obj``: a pipeline ``GraspObject`` (its CoG and torque radius as the core simulates
    with) or a :class:`LoadedObject`. Returns a JSON-ready dict: ``sha256`` (of the repaired
    mesh in metres: its triangles as float64 coordinates, each started at its smallest
    vertex and sorted, so the order of the faces does not matter; vertex order can, through
    which of two near-coincident vertices the repair keeps), ``units`` and ``scale_to_m``
    as given, ``n_vertices, n_faces, watertight``, ``bbox_min_m, bbox_max_m, cog_m,
    max_radius_m``, ``up`` (the support normal used) and ``source`` (file or built-in name;
    informative only).
    """
    lo = getattr(obj, "loaded", obj)
    v = np.asarray(lo.vertices, dtype=np.float64)
    f = np.asarray(lo.faces, dtype=np.int64)
    tri = v[f]  # (m, 3, 3)
    # Start each triangle at its lexicographically smallest vertex (keeps the orientation).
    idx = (_min_corner(tri)[:, None] + np.arange(3)) % 3
    rolled = tri[np.arange(len(tri))[:, None], idx]
    flat = rolled.reshape(len(rolled), 9)
    canon = flat[np.lexsort(flat.T[::-1])]
    cog = getattr(obj, "center_of_gravity", lo.center_of_gravity)
    radius = getattr(obj, "max_radius_m", lo.max_radius_m)
    r = lo.repairs
    return {
        "sha256": hashlib.sha256(np.ascontiguousarray(canon).tobytes()).hexdigest(),
        "units": r.get("units"),
        "scale_to_m": float(r.get("scale_to_m", 1.0)),
        "n_vertices": int(len(v)),
        "n_faces": int(len(f)),
        "watertight": bool(r.get("watertight", False)),
        "bbox_min_m": [float(x) for x in v.min(axis=0)],
        "bbox_max_m": [float(x) for x in v.max(axis=0)],
        "cog_m": [float(x) for x in np.asarray(cog, dtype=np.float64)],
        "max_radius_m": float(radius),
        "up": [float(x) for x in np.asarray(lo.up, dtype=np.float64)],
        "source": str(r.get("source", lo.name)),
    }


def _min_corner(tri: np.ndarray) -> np.ndarray:
    """Per triangle (m, 3, 3), the index of its lexicographically smallest corner."""
    out = np.zeros(len(tri), dtype=np.int64)
    for k in (1, 2):
        a, b = tri[np.arange(len(tri)), out], tri[:, k]
        d = b - a
        # b < a lexicographically: the first non-zero coordinate difference is negative.
        nz = d != 0
        firstnz = np.where(nz.any(axis=1), nz.argmax(axis=1), 0)
        less = d[np.arange(len(tri)), firstnz] < 0
        out = np.where(less, k, out)
    return out


def fingerprint_mismatch(stored: dict, current: dict) -> str | None:
    """None when two :func:`fingerprint` dicts describe the same object (equal hashes), else
    what differs (size, with a likely unit factor; units; counts; CoG), for an error message."""
    if stored.get("sha256") == current.get("sha256"):
        return None
    why = []
    try:
        a = np.subtract(stored["bbox_max_m"], stored["bbox_min_m"])
        b = np.subtract(current["bbox_max_m"], current["bbox_min_m"])
        ratio = float(b.max() / a.max()) if a.max() > 0 else float("inf")
        if not np.allclose(a, b, rtol=FINGERPRINT_RTOL, atol=0) and abs(ratio - 1) >= 1e-6:
            why.append(f"size {_dims(b)} vs {_dims(a)} planned")
            if ratio > 1.5 or ratio < 1 / 1.5:
                why[-1] += f" ({ratio:.4g}x: check --units/--scale)"
        if (stored.get("units"), stored.get("scale_to_m")) != (current.get("units"), current.get("scale_to_m")):
            why.append(f"read as {_units(current)}, planned as {_units(stored)}")
        if (stored["n_vertices"], stored["n_faces"]) != (current["n_vertices"], current["n_faces"]):
            why.append(
                f"{current['n_vertices']} vertices / {current['n_faces']} faces vs "
                f"{stored['n_vertices']} / {stored['n_faces']} planned"
            )
        if not why:
            d = max(float(np.abs(b - a).max()), float(np.abs(np.subtract(stored["cog_m"], current["cog_m"])).max()))
            why.append(
                f"the same size and centre of gravity to {d * 1e3:.2g} mm, but not the same triangles "
                "(re-exported, rounded or reordered?)"
            )
    except (KeyError, TypeError, ValueError):
        pass
    return "; ".join(why) or "another geometry"


def _dims(e) -> str:
    return " x ".join(f"{x * 1e3:.4g}" for x in e) + " mm"


def _units(fp: dict) -> str:
    return fp.get("units") or f"scale {fp.get('scale_to_m')}"
