"""Contact wrenches and the epsilon grasp quality (Weisz & Allen 2012, Sec. I-A).

Epsilon is the radius of the largest origin-centred ball inside the convex hull of the
contact wrenches (GraspIt!'s "L1" grasp wrench space). It is computed exactly by a
support-driven expanding inner polytope, without enumerating the hull, and matches qhull
to rounding.

Sign convention, one number for every case:

- force closure: ``epsilon > 0`` is the distance from the origin to the nearest facet;
- otherwise: ``epsilon = -distance`` from the origin to the hull (``0.0`` when the origin
  lies on it, including hulls of dimension < 6 that contain it).

GraspIt! reports ``-1.0`` for every non-force-closure grasp: pass
``convention="graspit"`` to :func:`epsilon` to get that.

Inputs are converted to contiguous float64 arrays (lists, float32 and non-contiguous
arrays are accepted); wrong shapes, NaN or Inf raise ``ValueError`` naming the argument.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np

from pfc_rs import _core

if TYPE_CHECKING:  # pragma: no cover
    import trimesh

#: Default friction coefficient (GraspIt!'s rubber on rubber), from the Rust core.
MU: float = _core.MU
#: Default number of friction-cone edges per contact.
CONE_EDGES: int = _core.CONE_EDGES
#: Default force-closure margin delta of P(fc) = P(epsilon > delta).
FC_DELTA: float = _core.FC_DELTA


def _count(x, name: str) -> int:
    """A positive integer argument (not a bool or a float), or a ValueError naming it."""
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, np.integer)) or x < 1:
        raise ValueError(f"{name} must be a positive integer, got {x!r}")
    return int(x)


def _array(x, name: str, cols: int, *, allow_empty: bool = True, check_finite: bool = True) -> np.ndarray:
    try:
        a = np.ascontiguousarray(np.asarray(x, dtype=np.float64))
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name} must be a numeric array of shape (n, {cols}): {e}") from None
    if a.ndim == 1 and a.size == cols:
        a = a.reshape(1, cols)
    if a.ndim == 1 and a.size == 0:
        a = a.reshape(0, cols)
    if a.ndim != 2 or a.shape[1] != cols:
        raise ValueError(f"{name} must have shape (n, {cols}), got {a.shape}")
    if not allow_empty and a.shape[0] == 0:
        raise ValueError(f"{name} is empty")
    if check_finite and not np.isfinite(a).all():
        bad = int(np.argwhere(~np.isfinite(a))[0][0])
        raise ValueError(f"{name} has a NaN or Inf in row {bad}")
    return a


def _vec3(x, name: str) -> np.ndarray:
    a = np.ascontiguousarray(np.asarray(x, dtype=np.float64)).reshape(-1)
    if a.shape != (3,) or not np.isfinite(a).all():
        raise ValueError(f"{name} must be 3 finite numbers, got {x!r}")
    return a


@dataclass(frozen=True)
class Quality:
    """Epsilon with its certificate.

    Attributes
    ----------
    epsilon : float
        Signed epsilon (see the module doc), dimensionless.
    force_closure : bool
        Whether the origin is strictly inside the wrench hull.
    normal : ndarray, shape (6,)
        Certificate direction u: ``max_i u . w_i == epsilon`` up to rounding. For force
        closure, the outward unit normal of the nearest facet.
    lower, upper : float
        Certified bounds of the true epsilon.
    status : str
        ``force_closure``, ``origin_outside``, ``origin_on_boundary``,
        ``lower_dimensional``, ``empty`` or ``bracketed`` (exact cones stopped short of the
        1e-12 gap: at the iteration cap, or stalled by rounding; ``lower``/``upper`` still hold).
    iterations, hull_points, hull_facets : int
        Work of the search: support queries, points and facets of the inner polytope (a
        fraction of the full hull's; the full hull's volume is therefore not reported).
    joggle : float
        0, or the size of the deterministic joggle that was needed to get past
        rounding-level degeneracy (the reported epsilon is re-evaluated on the input).
    graspit_epsilon : float
        GraspIt!'s convention: epsilon if force closure, else -1.
    """

    epsilon: float
    force_closure: bool
    normal: np.ndarray
    lower: float
    upper: float
    status: str
    iterations: int
    hull_points: int
    hull_facets: int
    joggle: float
    graspit_epsilon: float


def torque_scale(mesh: trimesh.Trimesh) -> tuple[np.ndarray, float]:
    """GraspIt!'s torque scale of an object mesh.

    Returns
    -------
    center : ndarray, shape (3,)
        Area-weighted surface centroid of the triangles (GraspIt!'s default centre of
        gravity; not the volume centroid), in the mesh's units.
    radius : float
        Largest distance from ``center`` to any vertex.
    """
    tri = np.asarray(mesh.triangles, dtype=np.float64)
    area = np.asarray(mesh.area_faces, dtype=np.float64)
    if tri.size == 0 or area.sum() <= 0:
        raise ValueError("mesh has no triangles with positive area")
    center = (tri.mean(axis=1) * area[:, None]).sum(axis=0) / area.sum()
    radius = float(np.linalg.norm(np.asarray(mesh.vertices) - center, axis=1).max())
    return center, radius


def _scale(center, radius, mesh) -> tuple[np.ndarray, float]:
    if mesh is not None:
        c, r = torque_scale(mesh)
        center = c if center is None else center
        radius = r if radius is None else radius
    if radius is None:
        raise ValueError(
            "radius is required (GraspIt! uses the object's max vertex radius: pass mesh= or see torque_scale)"
        )
    center = np.zeros(3) if center is None else _vec3(center, "center")
    radius = float(radius)
    if not (np.isfinite(radius) and radius > 0):
        raise ValueError(f"radius must be finite and > 0, got {radius}")
    return center, radius


def contact_wrenches(
    points,
    normals,
    mu: float = MU,
    cone_edges: int = CONE_EDGES,
    center=None,
    radius: float | None = None,
    mesh: trimesh.Trimesh | None = None,
) -> np.ndarray:
    """Primitive contact wrenches of point contacts with friction, as GraspIt! builds them.

    Parameters
    ----------
    points : array_like, shape (n, 3)
        Contact points on the object, object frame, metres.
    normals : array_like, shape (n, 3)
        Contact normals pointing INTO the object (renormalised).
    mu : float
        Coulomb friction coefficient.
    cone_edges : int
        Edges of the linearised friction cone; edge j has force
        ``n + mu (cos a tX + sin a tY)``, ``a = 2 pi j / cone_edges``, with GraspIt!'s
        tangent rule.
    center : array_like, shape (3,), optional
        Torque origin (GraspIt!: the surface centroid). Default: the mesh's, else (0, 0, 0).
    radius : float, optional
        Torque scale, metres: torque = (p - center) x f / radius (GraspIt!: max vertex
        radius). Default: the mesh's; required without a mesh.
    mesh : trimesh.Trimesh, optional
        Object mesh to take GraspIt!'s defaults from.

    Returns
    -------
    ndarray, shape (n * cone_edges, 6)
        Force then scaled torque, contact-major.
    """
    p = _array(points, "points", 3)
    n = _array(normals, "normals", 3)
    if p.shape[0] != n.shape[0]:
        raise ValueError(f"points has {p.shape[0]} rows but normals has {n.shape[0]}")
    c, r = _scale(center, radius, mesh)
    return _core.contact_wrenches(p, n, float(mu), _count(cone_edges, "cone_edges"), c, r)


def _wrenches(x, name: str = "wrenches") -> np.ndarray:
    # The core rejects NaN/Inf itself (naming the row), so the hot calls skip a numpy pass.
    return _array(x, name, 6, check_finite=False)


def _quality(d: dict) -> Quality:
    return Quality(**d)


def grasp_quality(wrenches) -> Quality:
    """Exact epsilon of a wrench set with its certificate; see :class:`Quality`.

    Parameters
    ----------
    wrenches : array_like, shape (m, 6)
    """
    return _quality(_core.grasp_quality(_wrenches(wrenches)))


def epsilon(wrenches, convention: Literal["signed", "graspit"] = "signed") -> float:
    """Epsilon of a wrench set (shape (m, 6)).

    ``convention="signed"`` (default): see the module doc. ``"graspit"``: epsilon for force
    closure, -1.0 otherwise (GraspIt!'s quality).
    """
    w = _wrenches(wrenches)
    if convention == "signed":
        return _core.epsilon(w)
    if convention == "graspit":
        return _core.grasp_quality(w)["graspit_epsilon"]
    raise ValueError(f"convention must be 'signed' or 'graspit', got {convention!r}")


def fc(wrenches, delta: float = FC_DELTA) -> bool:
    """Force closure with margin: is epsilon > delta?

    Stops as soon as a certified bound decides it, which is what makes it several times
    cheaper than :func:`epsilon`. This is the per-pose test of P(fc).
    """
    if not math.isfinite(delta):  # (np.isfinite on a scalar costs ~0.7 us, a tenth of fc)
        raise ValueError(f"delta must be finite, got {delta}")
    return _core.force_closure(_wrenches(wrenches), float(delta))


def _sets(sets: Iterable) -> list[np.ndarray]:
    return [_wrenches(w, f"wrench set {i}") for i, w in enumerate(sets)]


def epsilon_batch(sets: Sequence) -> np.ndarray:
    """Signed epsilon of many wrench sets, in parallel (GIL released); shape (len(sets),)."""
    return _core.epsilon_batch(_sets(sets))


def fc_batch(sets: Sequence, delta: float = FC_DELTA) -> np.ndarray:
    """:func:`fc` of many wrench sets, in parallel (GIL released); bool array."""
    if not math.isfinite(delta):  # (np.isfinite on a scalar costs ~0.7 us, a tenth of fc)
        raise ValueError(f"delta must be finite, got {delta}")
    return _core.force_closure_batch(_sets(sets), float(delta))


def contact_quality(
    points,
    normals,
    mu: float = MU,
    cone: Literal["linear", "exact"] = "linear",
    cone_edges: int = CONE_EDGES,
    center=None,
    radius: float | None = None,
    mesh: trimesh.Trimesh | None = None,
    max_iterations: int = 4096,
) -> Quality:
    """Epsilon of a set of frictional point contacts.

    ``cone="linear"``: GraspIt!'s linearised cones (``cone_edges`` edges), exact epsilon.
    ``cone="exact"``: circular Coulomb cones, no linearisation: the same expanding
    polytope driven by the cones' closed-form support function. It converges rather than
    terminates; the result carries the certified bracket ``[lower, upper]`` (gap <= 1e-12
    relative unless ``status == "bracketed"``: iteration cap reached or the update stalled
    by rounding, typically a few 1e-12). A linearised cone with m inscribed edges
    gives a lower bound of the exact-cone epsilon that converges as m grows.
    """
    p = _array(points, "points", 3)
    n = _array(normals, "normals", 3)
    if p.shape[0] != n.shape[0]:
        raise ValueError(f"points has {p.shape[0]} rows but normals has {n.shape[0]}")
    c, r = _scale(center, radius, mesh)
    if cone == "linear":
        return grasp_quality(_core.contact_wrenches(p, n, float(mu), _count(cone_edges, "cone_edges"), c, r))
    if cone == "exact":
        return _quality(_core.exact_cone_quality(p, n, float(mu), c, r, _count(max_iterations, "max_iterations")))
    raise ValueError(f"cone must be 'linear' or 'exact', got {cone!r}")


def conic_distance(wrenches) -> dict:
    """Distance from the origin to conv(wrenches) by a Clarabel second-order-cone program.

    An independent reference for the non-force-closure branch (slow: ~0.2 ms). Returns a
    dict with ``distance``, ``lower_bound`` (certified bracket), ``point``, ``status``.
    """
    return _core.conic_distance(_array(wrenches, "wrenches", 6, allow_empty=False))


def exact_cone_distance(points, normals, mu: float = MU, center=None, radius=None, mesh=None) -> dict:
    """Distance from the origin to the exact-cone wrench space (Clarabel SOCP)."""
    p = _array(points, "points", 3, allow_empty=False)
    n = _array(normals, "normals", 3, allow_empty=False)
    c, r = _scale(center, radius, mesh)
    return _core.exact_cone_distance(p, n, float(mu), c, r)


def exact_cone_fc(points, normals, mu: float = MU, center=None, radius=None, mesh=None) -> dict:
    """Exact-cone force closure by Clarabel SOCPs (12 axis rays): ``force_closure``,
    ``margin`` (> 0: half-width of the largest axis cross-polytope inside; else minus the
    distance), ``status``."""
    p = _array(points, "points", 3, allow_empty=False)
    n = _array(normals, "normals", 3, allow_empty=False)
    c, r = _scale(center, radius, mesh)
    return _core.exact_cone_force_closure(p, n, float(mu), c, r)
