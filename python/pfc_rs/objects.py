"""Object meshes for the grasping pipeline: loading, units, repair and GraspIt!'s frame data.

Any format trimesh reads (OBJ, STL, PLY, OFF - the Princeton Shape Benchmark's -, GLB) is
accepted. The core works in metres: give ``units="mm"`` (or a ``scale``) for millimetre
files, as the PSB and GraspIt! models are.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pfc_rs.quality import torque_scale

UNIT_SCALE = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254}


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
        What loading changed: merged vertices, dropped degenerate/duplicate faces, ...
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
        raise ValueError("the mesh is flat (its vertices span no volume), so it has no stable pose: pass up=")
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
) -> LoadedObject:
    """Validate, repair and convert a trimesh mesh (see :func:`load_object`)."""
    import trimesh

    if isinstance(mesh, trimesh.Scene):
        if not mesh.geometry:
            raise ValueError(f"{name}: the file holds no mesh")
        mesh = mesh.to_geometry()
    if not isinstance(mesh, trimesh.Trimesh):
        raise ValueError(f"{name}: expected a triangle mesh, got {type(mesh).__name__}")
    if units not in UNIT_SCALE:
        raise ValueError(f"units must be one of {sorted(UNIT_SCALE)}, got {units!r}")
    s = UNIT_SCALE[units] if scale is None else float(scale)
    if not (np.isfinite(s) and s > 0):
        raise ValueError(f"scale must be finite and > 0, got {scale}")
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64)
    if len(f) == 0:
        raise ValueError(f"{name}: the mesh has no faces")
    if not np.isfinite(v).all():
        raise ValueError(f"{name}: the mesh has NaN or Inf vertices")
    if f.min() < 0 or f.max() >= len(v):
        raise ValueError(f"{name}: a face index is out of range")
    m = trimesh.Trimesh(v * s, f, process=False)
    n_v, n_f = len(m.vertices), len(m.faces)
    m.merge_vertices()
    merged = n_v - len(m.vertices)
    keep = m.nondegenerate_faces()
    m.update_faces(keep)
    degenerate = int((~keep).sum())
    before = len(m.faces)
    m.update_faces(m.unique_faces())
    duplicate = before - len(m.faces)
    m.remove_unreferenced_vertices()
    if len(m.faces) == 0:
        raise ValueError(f"{name}: every face is degenerate")
    repairs = {
        "vertices_in": n_v,
        "faces_in": n_f,
        "merged_vertices": int(merged),
        "degenerate_faces_dropped": degenerate,
        "duplicate_faces_dropped": duplicate,
        "watertight": bool(m.is_watertight),
        "scale_to_m": s,
    }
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
            raise ValueError(f"{name}: {e}") from None
        repairs["up_from"] = "most probable stable pose (trimesh)"
    else:
        up_v = np.asarray(up, dtype=np.float64)
        if up_v.shape != (3,) or not np.isfinite(up_v).all() or np.linalg.norm(up_v) < 1e-12:
            raise ValueError(f"up must be a non-zero 3-vector, got {up!r}")
        up_v = up_v / np.linalg.norm(up_v)
    return LoadedObject(name, np.ascontiguousarray(m.vertices), np.ascontiguousarray(m.faces, dtype=np.int64),
                        np.asarray(cog, dtype=np.float64), float(radius), up_v, repairs)


def load_object(path, *, units: str = "m", scale: float | None = None, up=None, **overrides) -> LoadedObject:
    """Load a mesh file for the pipeline.

    Parameters
    ----------
    path : str or Path
        Any format trimesh reads (.obj, .stl, .ply, .off, .glb, ...).
    units : {"m", "cm", "mm", "in"}
        Units of the file; the result is in metres.
    scale : float, optional
        Explicit factor to metres (overrides ``units``).
    up : array_like, shape (3,), optional
        Support-surface normal in the object frame; default: the most probable stable pose.
    **overrides
        ``center_of_gravity`` (metres, object frame) and ``max_radius_m``.

    Raises
    ------
    FileNotFoundError
        The file does not exist.
    ValueError
        The file is not a mesh, has no faces, NaN vertices or out-of-range indices.
    """
    import trimesh

    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"no such mesh file: {p}")
    try:
        mesh = trimesh.load(str(p), process=False)
    except Exception as e:  # trimesh raises many types for unreadable files
        raise ValueError(f"{p}: not a readable mesh ({type(e).__name__}: {e})") from None
    return prepare(mesh, p.stem, units=units, scale=scale, up=up, **overrides)
