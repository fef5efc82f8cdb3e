"""Built-in object set: procedurally generated tools and household objects.

The paper (Weisz & Allen, ICRA 2012, Sec. III) evaluated 96 objects of the
Princeton Shape Benchmark 'Tool' class through the Columbia Grasp Database.
Neither can be downloaded here, so this module builds a deterministic stand-in
from code: parametric hammers, screwdrivers, spanners, saws, ... plus a few
household objects like those of the paper's physical experiments (mug,
detergent bottle, drink carton) and simple solids for tests.

Conventions
-----------
* Units are metres throughout.
* Every mesh is watertight, consistently wound (outward normals) and has
  positive volume.
* Every object is returned *in its resting pose*: it lies on a table whose
  normal is ``up`` = +z, resting on a convex-hull facet that is statically
  stable for uniform density (the volume centroid projects inside the contact
  polygon).  The object frame origin is the bounding-box centre, so the table
  plane is ``z = mesh.bounds[0, 2]``.
* Design frame before resting: long axis along +x, the natural bottom on -z.
  Objects that cannot lie exactly flat (a hammer whose head is thicker than
  its handle) are tilted by the few degrees needed to rest on a real facet.
* Everything is a pure function of ``(kind, params, resolution, subdivide)``;
  variation uses ``np.random.default_rng([seed, crc32(kind), index])`` and
  output arrays are put in a canonical order, so vertices are bit-identical
  across runs and processes.

Only numpy, trimesh and manifold3d (the boolean/hull engine) are needed.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import re
import zlib
from collections.abc import Callable

import manifold3d as m3d
import numpy as np
import trimesh

__all__ = [
    "BuiltinObject",
    "KINDS",
    "TOOL_KINDS",
    "HOUSEHOLD_KINDS",
    "SOLID_KINDS",
    "DEFAULT_OBJECTS",
    "names",
    "get",
    "make",
    "variants",
    "tools",
    "household",
    "default_objects",
]

_M = m3d.Manifold
_CS = m3d.CrossSection

#: Up axis of every built-in object (the table normal in the object frame).
UP = (0.0, 0.0, 1.0)

# Minimum distance (m) from the centre-of-mass projection to the edge of the
# contact polygon for a resting facet to count as stable.
_MIN_REST_MARGIN = 1.0e-3
# Vertices within this distance (m) of a supporting plane belong to the facet.
_PLANE_TOL = 1.0e-7
#: Default lower bound on triangle count (see :func:`make`).
DEFAULT_MIN_FACES = 500


@dataclasses.dataclass(frozen=True)
class BuiltinObject:
    """One built-in object, in its resting pose.

    Attributes
    ----------
    name : str
        Unique name, e.g. ``"hammer"`` (nominal) or ``"hammer_003"`` (variant).
    mesh : trimesh.Trimesh
        Watertight triangle mesh in metres, object frame (origin at the
        bounding-box centre).
    up : numpy.ndarray, shape (3,)
        Unit support-surface normal in the object frame for the object's
        natural stable pose; the object rests on the plane
        ``dot(x, up) = min(mesh.vertices @ up)``.  Always +z for built-ins.
    category : str
        ``"tool"``, ``"household"`` or ``"solid"``.
    params : dict
        Design parameters (lengths in m) plus ``kind``, ``seed``, ``index``,
        ``rest_tilt_deg`` (tilt from the design pose needed to rest stably)
        and ``rest_margin_m`` (distance from the centre-of-mass projection to
        the edge of the contact polygon).
    """

    name: str
    mesh: trimesh.Trimesh
    up: np.ndarray
    category: str
    params: dict

    @property
    def table_height(self) -> float:
        """Height (m) of the supporting table plane along ``up``."""
        return float(np.min(self.mesh.vertices @ self.up))


# ---------------------------------------------------------------------------
# Primitive helpers (all return manifold3d.Manifold, metres)
# ---------------------------------------------------------------------------

# Rotations taking the local +z axis of a primitive to the named axis.
_FROM_Z = {
    "x": np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]),  # Ry(+90)
    "y": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]),  # Rx(-90)
    "z": np.eye(3),
}
# Cyclic maps (u, v, w) -> world for planar profiles: a polygon in (u, v)
# extruded along w.  Axis z: (x, y); axis x: (y, z); axis y: (z, x).
_CYCLIC = {
    "z": np.eye(3),
    "x": np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]),
    "y": np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]),
}


def _seg(n: int, res: float) -> int:
    """Circle segment count ``n`` scaled by ``res``, a multiple of 4, >= 8."""
    return max(8, 4 * int(round(n * res / 4.0)))


def _place(man: m3d.Manifold, rot=None, t=(0.0, 0.0, 0.0)) -> m3d.Manifold:
    mat = np.zeros((3, 4))
    mat[:, :3] = np.eye(3) if rot is None else rot
    mat[:, 3] = t
    return man.transform(mat)


def _rot_axis(axis: str, deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    if axis == "x":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]], float)
    if axis == "y":
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]], float)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]], float)


def _box(size, centre=(0.0, 0.0, 0.0)) -> m3d.Manifold:
    return _M.cube(tuple(float(s) for s in size), True).translate(tuple(centre))


def _cyl(r, a0, a1, axis="x", seg=32, r1=None, at=(0.0, 0.0), spin_deg=None):
    """Cylinder/cone along ``axis`` from coordinate ``a0`` to ``a1``.

    ``at`` is the position in the other two (cyclic) coordinates, ``spin_deg``
    rotates the polygon about its own axis.  By default a horizontal (x or y)
    cylinder has a flat, not an edge, facing -z: lying objects then rest on
    faces rather than on knife edges.
    """
    if spin_deg is None:
        spin_deg = 0.0 if axis == "z" else 180.0 / seg
    c = _M.cylinder(a1 - a0, r, r if r1 is None else r1, seg, False)
    if spin_deg:
        c = c.rotate((0.0, 0.0, spin_deg))
    c = c.translate((0.0, 0.0, a0))
    if axis == "z":
        return c.translate((at[0], at[1], 0.0))
    c = _place(c, _FROM_Z[axis])
    if axis == "x":
        return c.translate((0.0, at[0], at[1]))
    return c.translate((at[1], 0.0, at[0]))  # axis y: at = (z, x)


def _sphere(r, centre=(0.0, 0.0, 0.0), seg=24, scale=None):
    s = _M.sphere(r, seg)
    if scale is not None:
        s = s.scale(tuple(scale))
    return s.translate(tuple(centre))


def _hull(*parts) -> m3d.Manifold:
    return _M.batch_hull(list(parts))


def _capsule(p0, p1, r, seg=24) -> m3d.Manifold:
    return _hull(_sphere(r, p0, seg), _sphere(r, p1, seg))


def _rounded_box(size, radius, centre=(0.0, 0.0, 0.0), seg=16):
    """Box of extents ``size`` with edges rounded by ``radius`` (hull of 8 spheres)."""
    half = np.asarray(size, float) / 2.0 - radius
    c = np.asarray(centre, float)
    return _hull(*[_sphere(radius, tuple(c + half * (2 * np.array(s) - 1)), seg) for s in np.ndindex(2, 2, 2)])


def _ccw(poly) -> np.ndarray:
    p = np.asarray(poly, float)
    area2 = np.dot(p[:, 0], np.roll(p[:, 1], -1)) - np.dot(np.roll(p[:, 0], -1), p[:, 1])
    return p if area2 > 0 else p[::-1].copy()


def _section(poly) -> m3d.CrossSection:
    return _CS([_ccw(poly)])


def _extrude(cs: m3d.CrossSection, w0: float, w1: float, axis="z") -> m3d.Manifold:
    """Extrude cross-section ``cs`` (in the cyclic (u, v) plane of ``axis``) from w0 to w1."""
    return _place(cs.extrude(w1 - w0).translate((0.0, 0.0, w0)), _CYCLIC[axis])


def _prism(poly, w0, w1, axis="z") -> m3d.Manifold:
    return _extrude(_section(poly), w0, w1, axis)


def _revolve(profile, axis="x", seg=48, spin_deg=None) -> m3d.Manifold:
    """Solid of revolution: ``profile`` is a list of (radius, axial) points.

    Like :func:`_cyl`, a horizontal revolve has a flat facing -z by default.
    """
    if spin_deg is None:
        spin_deg = 0.0 if axis == "z" else 180.0 / seg
    r = _section(profile).revolve(seg)
    if spin_deg:
        r = r.rotate((0.0, 0.0, spin_deg))
    return _place(r, _FROM_Z[axis])


def _stadium2d(p0, p1, r, seg=24) -> m3d.CrossSection:
    a = _CS.circle(r, seg).translate(tuple(p0))
    b = _CS.circle(r, seg).translate(tuple(p1))
    return _CS.batch_hull([a, b])


def _rounded2d(poly, r, seg=24) -> m3d.CrossSection:
    """Polygon with convex corners rounded by ``r`` (morphological opening)."""
    jt = m3d.JoinType.Round
    return _section(poly).offset(-r, jt, 2.0, seg).offset(r, jt, 2.0, seg)


def _union(*parts) -> m3d.Manifold:
    return _M.batch_boolean(list(parts), m3d.OpType.Add)


def _minus(base, *cuts) -> m3d.Manifold:
    return base - _union(*cuts) if len(cuts) > 1 else base - cuts[0]


def _dish(plate: m3d.Manifold, half_width: float, flat: float, lift: float, edge: float = 0.008) -> m3d.Manifold:
    """Bend a thin plate in the xy-plane up at its sides (shovel/trowel blades).

    Points with ``|y| > flat/2`` rise by ``lift * ((|y|-flat/2)/(half_width-flat/2))**2``;
    a shear in z, so it cannot self-intersect.
    """
    span = max(half_width - flat / 2.0, 1e-6)

    def f(v):
        v = np.array(v, dtype=float, copy=True)
        d = np.clip(np.abs(v[:, 1]) - flat / 2.0, 0.0, None) / span
        v[:, 2] += lift * d * d
        return v

    return plate.refine_to_length(edge).warp_batch(f)


def _mesh_arrays(man: m3d.Manifold):
    if man.is_empty():
        raise RuntimeError("internal error: generated solid is empty")
    mesh = man.to_mesh64()
    return (
        np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3].copy(),
        np.asarray(mesh.tri_verts, dtype=np.int64).copy(),
    )


def _centre_of_mass(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Volume centroid (uniform density) of a closed, outward-wound mesh."""
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    vol6 = np.einsum("ij,ij->i", a, np.cross(b, c))
    return ((a + b + c) * vol6[:, None]).sum(axis=0) / (4.0 * vol6.sum())


# ---------------------------------------------------------------------------
# Resting pose, canonical form
# ---------------------------------------------------------------------------


def _hull2d(p: np.ndarray) -> np.ndarray:
    """Convex hull (counter-clockwise, no collinear points) of 2-D points."""
    pts = np.unique(p, axis=0)
    if len(pts) < 3:
        return pts

    def half(seq):
        out = []
        for q in seq:
            while len(out) >= 2:
                o, a = out[-2], out[-1]
                if (a[0] - o[0]) * (q[1] - o[1]) - (a[1] - o[1]) * (q[0] - o[0]) > 1e-18:
                    break
                out.pop()
            out.append(q)
        return out

    lower, upper = half(pts), half(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


def support_margin(points2d: np.ndarray, c: np.ndarray) -> float:
    """Signed distance (m) from ``c`` to the boundary of the convex hull of ``points2d``.

    Positive inside, negative outside (or on a degenerate hull: a point or a
    segment has no interior, so the margin is minus the distance to it, at most 0).
    """
    h = _hull2d(np.asarray(points2d, float))
    if len(h) < 3:
        if len(h) == 1:
            return -float(np.linalg.norm(c - h[0]))
        a, b = h[0], h[1]
        t = np.clip(np.dot(c - a, b - a) / max(np.dot(b - a, b - a), 1e-300), 0.0, 1.0)
        return -float(np.linalg.norm(c - (a + t * (b - a))))
    e = np.roll(h, -1, axis=0) - h
    nrm = np.stack([e[:, 1], -e[:, 0]], axis=1) / np.linalg.norm(e, axis=1)[:, None]
    d = np.einsum("ij,ij->i", h - c, nrm)  # >0 for c inside (outward normals)
    return float(np.min(d))


def _plane_basis(n: np.ndarray):
    a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(n, a)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(n, e1)


def _rest_rotation(v: np.ndarray, com: np.ndarray, down=(0.0, 0.0, -1.0), nearest=True):
    """Rotation putting the object on a stable convex-hull facet.

    With ``nearest``, scans hull facet normals in order of alignment with
    ``down`` and takes the first within 45 degrees of it whose contact
    polygon contains the centre-of-mass projection with at least
    ``_MIN_REST_MARGIN``; failing that, the widest positive margin within 45
    degrees of ``down``, then the widest overall.  Without ``nearest``, takes
    the facet of widest margin (the "most stable" pose, for shapes without a
    designed bottom).
    Returns (R, tilt_deg, margin_m) with ``R @ n = -z``.
    """
    down = np.asarray(down, float)
    hull = _M.hull_points(v).to_mesh64()
    hv = np.asarray(hull.vert_properties, float)[:, :3]
    hf = np.asarray(hull.tri_verts, np.int64)
    n = np.cross(hv[hf[:, 1]] - hv[hf[:, 0]], hv[hf[:, 2]] - hv[hf[:, 0]])
    area2 = np.linalg.norm(n, axis=1)
    n = n[area2 > 1e-14] / area2[area2 > 1e-14][:, None]  # skip slivers
    align = n @ down
    order = np.argsort(-align, kind="stable")
    seen: list[np.ndarray] = []
    best = (-np.inf, None)  # widest margin overall
    best_near = (-np.inf, None)  # widest margin within 45 degrees of `down`
    chosen = None
    for i in order:
        ni = n[i]
        if any(np.dot(ni, s) > 1.0 - 1e-9 for s in seen):
            continue
        seen.append(ni)
        h = hv @ ni
        sup = hv[h >= h.max() - _PLANE_TOL]
        e1, e2 = _plane_basis(ni)
        basis = np.stack([e1, e2], axis=1)
        margin = support_margin(sup @ basis, com @ basis)
        if margin > best[0]:
            best = (margin, ni)
        near = align[i] > math.cos(math.radians(45.0))
        if near and margin > best_near[0]:
            best_near = (margin, ni)
        if nearest and near and margin >= _MIN_REST_MARGIN:
            chosen = (margin, ni)
            break
    if chosen is None:
        # nothing comfortably stable near `down`: the widest margin near it if
        # positive (a marginal but real rest), else the widest margin overall
        chosen = best_near if nearest and best_near[0] > 0.0 else best
    margin, ni = chosen
    target = np.array([0.0, 0.0, -1.0])
    axis = np.cross(ni, target)
    s, c = np.linalg.norm(axis), float(np.dot(ni, target))
    tilt = math.degrees(math.atan2(s, c))
    if s < 1e-9:  # already flat (or numerically so): keep the design frame exact
        return np.eye(3), 0.0, float(margin)
    k = axis / s
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    rot = np.eye(3) + s * kx + (1.0 - c) * (kx @ kx)  # Rodrigues
    return rot, tilt, float(margin)


def _canonical(v: np.ndarray, f: np.ndarray):
    """Sort vertices and faces so equal geometry gives bit-identical arrays."""
    v = np.ascontiguousarray(v, dtype=np.float64) + 0.0  # -0.0 -> +0.0
    v, inv = np.unique(v, axis=0, return_inverse=True)
    f = inv.reshape(-1)[f]
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0])]
    shift = np.argmin(f, axis=1)  # cyclic shift keeps the winding
    idx = (np.arange(3)[None, :] + shift[:, None]) % 3
    f = np.take_along_axis(f, idx, axis=1)
    f = f[np.lexsort((f[:, 2], f[:, 1], f[:, 0]))]
    return v, np.ascontiguousarray(f, dtype=np.int64)


def _finish(solid, subdivide: int = 0, rest: str = "nearest", min_faces: int = 0):
    """Solid (Manifold or (v, f)) -> resting, centred, canonical Trimesh + rest info."""
    v, f = _mesh_arrays(solid) if isinstance(solid, _M) else solid
    com = _centre_of_mass(v, f)
    rot, tilt, margin = _rest_rotation(v, com, nearest=(rest == "nearest"))
    v = v @ rot.T
    lo, hi = v.min(axis=0), v.max(axis=0)
    v = v - (lo + hi) / 2.0
    n_sub = 0
    while len(f) * 4**n_sub < min_faces:
        n_sub += 1
    n_sub += int(subdivide)
    for _ in range(n_sub):
        v, f = trimesh.remesh.subdivide(v, f)
    v, f = _canonical(v, f)
    mesh = trimesh.Trimesh(vertices=v, faces=f, process=False)
    return mesh, tilt, margin


# ---------------------------------------------------------------------------
# Object builders: each maps (params, resolution) -> solid in the design frame
# (long axis +x, natural bottom -z).  Dimensions in metres.
# ---------------------------------------------------------------------------


def _hammer(p, res):
    """Claw hammer lying on its side: handle along x, head along y."""
    L, hl, hs = p["length"], p["head_length"], p["head_size"]
    hw, ht, fr = p["handle_width"], p["handle_thickness"], p["face_radius"]
    xh = L - hs / 2.0
    handle = _place(_M.cylinder(xh, 1.0, 0.82, _seg(32, res)).scale((ht / 2, hw / 2, 1.0)), _FROM_Z["x"])
    knob = _sphere(1.0, (0.012, 0.0, 0.0), _seg(24, res), (0.012, hw / 2 * 1.06, ht / 2))
    eye = _box((hs * 1.05, 0.036, hs), (xh, 0.0, 0.0))
    fl = hl * 0.5
    neck = _cyl(fr * 0.8, 0.0, fl - 0.010, "y", _seg(32, res), at=(0.0, xh))
    face = _cyl(fr, fl - 0.014, fl, "y", _seg(32, res), r1=fr * 0.93, at=(0.0, xh))
    cl = hl - fl
    claw = _hull(
        _box((hs, 0.004, hs), (xh, -0.016, 0.0)),
        _box((0.004, 0.003, hs * 0.9), (xh - hs / 2 + 0.002, -cl + 0.0015, 0.0)),
    )
    sw = p["claw_slot"]
    # V notch between the two claw prongs, cut along the handle direction (x).
    slot = _prism([(-cl - 0.003, -sw / 2), (-cl - 0.003, sw / 2), (-cl + 0.036, 0.0)], xh - hs, xh + hs, "x")
    head = _minus(_union(eye, neck, face, claw), slot)
    return _union(handle, knob, head)


def _mallet(p, res):
    """Rubber mallet lying down: cylindrical head along y on a round handle along x."""
    L, rh, lh, rg = p["length"], p["head_radius"], p["head_length"], p["handle_radius"]
    xh = L - rh
    # chamfered striking faces: full radius in the middle, 0.92 R at the ends
    head = _union(
        _cyl(rh, -lh / 2 + 0.004, lh / 2 - 0.004, "y", _seg(48, res), at=(0.0, xh)),
        _cyl(rh * 0.92, -lh / 2, lh / 2, "y", _seg(48, res), at=(0.0, xh)),
    )
    handle = _cyl(rg, 0.0, xh, "x", _seg(32, res), r1=rg * 0.85)
    butt = _sphere(1.0, (0.006, 0.0, 0.0), _seg(24, res), (0.008, rg * 1.08, rg * 1.08))
    return _union(handle, butt, head)


def _screwdriver(p, res):
    """Flat-blade screwdriver with a fluted handle (flats stop it rolling)."""
    R, Lh, rs, Ls = p["handle_radius"], p["handle_length"], p["shaft_radius"], p["shaft_length"]
    nfl = int(p["flutes"])
    rf = 0.24 * R
    prof = [
        (0.0, 0.0),
        (0.72 * R, 0.0),
        (0.93 * R, 0.005),
        (R, 0.013),
        (R, Lh - 0.028),
        (0.74 * R, Lh - 0.010),
        (2.2 * rs, Lh - 0.008),
        (2.2 * rs, Lh),
        (0.0, Lh),
    ]
    handle = _revolve(prof, "x", _seg(48, res))
    flutes = [
        _cyl(
            rf,
            -0.005,
            Lh - 0.012,
            "x",
            _seg(16, res),
            at=((R + 0.45 * rf) * math.cos(a), (R + 0.45 * rf) * math.sin(a)),
        )
        for a in (-math.pi / 2 + 2 * math.pi * k / nfl for k in range(nfl))
    ]
    handle = _minus(handle, *flutes)
    xt = Lh + Ls
    shaft = _cyl(rs, Lh - 0.005, xt - 0.012, "x", _seg(16, res))
    tip = _hull(
        _cyl(rs, xt - 0.014, xt - 0.012, "x", _seg(16, res)), _box((0.001, 2.1 * rs, 0.0009), (xt - 0.0005, 0.0, 0.0))
    )
    return _union(handle, shaft, tip)


def _wrench(p, res):
    """Combination spanner lying flat: ring end at x=0, open end at x=length."""
    L, s1, s2, t, w = p["length"], p["open_size"], p["ring_size"], p["thickness"], p["shaft_width"]
    seg = _seg(48, res)
    r_ring = s2 / math.sqrt(3.0) + 0.0055
    r_head = 0.95 * s1 + 0.004
    ring = _cyl(r_ring, -t / 2, t / 2, "z", seg)
    shaft = _hull(
        _cyl(w / 2, -t * 0.45, t * 0.45, "z", seg, at=(r_ring * 0.5, 0.0)),
        _cyl(w / 2 * 1.15, -t * 0.45, t * 0.45, "z", seg, at=(L - r_head * 0.5, 0.0)),
    )
    head = _cyl(r_head, -t / 2, t / 2, "z", seg, at=(L, 0.0))
    slot_len = 2.5 * r_head
    slot = _place(_box((slot_len, s1, 3 * t), (slot_len / 2 - 0.3 * s1, 0.0, 0.0)), _rot_axis("z", 15.0), (L, 0.0, 0.0))
    throat = _cyl(
        s1 / 2, -t, t, "z", seg, at=(L - 0.3 * s1 * math.cos(math.radians(15)), -0.3 * s1 * math.sin(math.radians(15)))
    )
    open_end = _minus(head, slot, throat)
    nut_hole = _cyl(s2 / math.sqrt(3.0), -t, t, "z", 6, spin_deg=30.0)  # hexagon, s2 across flats
    return _minus(_union(ring, shaft, open_end), nut_hole)


def _pliers(p, res):
    """Combination pliers lying flat, jaws toward +x, plastic-sleeved grips toward -x."""
    L, jt, gr, spread = p["length"], p["jaw_thickness"], p["grip_radius"], p["grip_spread"]
    lj = 0.34 * L
    lg = L - lj
    seg = _seg(32, res)
    jaw = _hull(_cyl(0.012, -jt / 2, jt / 2, "z", seg), _cyl(0.0035, -jt / 2, jt / 2, "z", seg, at=(lj - 0.0035, 0.0)))
    boss = _cyl(0.0135, -jt / 2, jt / 2, "z", seg, at=(-0.002, 0.0))
    parts = [jaw, boss]
    for sgn in (1.0, -1.0):
        y0 = sgn * 0.006
        parts.append(
            _hull(
                _cyl(0.008, -jt * 0.45, jt * 0.45, "z", seg, at=(-0.004, y0 * 0.5)),
                _cyl(0.006, -jt * 0.45, jt * 0.45, "z", seg, at=(-0.035, y0 * 1.3)),
            )
        )
        grip = _capsule((-0.03, y0 * 1.3, 0.0), (-lg + gr, sgn * spread / 2, 0.0), gr, _seg(24, res)).scale(
            (1.0, 1.0, 0.85)
        )
        parts.append(grip)
    return _union(*parts)


def _blade_outline(x0, length, width, tip="round", n=12):
    """Shovel/trowel blade outline (list of (x, y)), back edge at x0."""
    hw = width / 2.0
    pts = [(x0, -hw * 0.85), (x0 + 0.015, -hw)]
    xs = x0 + (0.62 if tip == "round" else 0.35) * length
    pts.append((xs, -hw))
    for k in range(1, n):
        a = math.pi / 2 * k / n
        if tip == "round":
            pts.append((xs + (x0 + length - xs) * math.sin(a), -hw * math.cos(a)))
        else:  # pointed leaf, convex sides
            s = k / n
            pts.append((xs + (x0 + length - xs) * s, -hw * (1.0 - s * s) ** 0.9))
    pts.append((x0 + length, 0.0))
    mirror = [(x, -y) for (x, y) in reversed(pts[:-1])]
    return pts + mirror


def _shovel(p, res):
    """Garden spade with a loop grip, lying down."""
    Lh, rh, lb, wb, lift = p["handle_length"], p["handle_radius"], p["blade_length"], p["blade_width"], p["blade_lift"]
    seg = _seg(32, res)
    rt, Rg = 0.012, 0.05
    loop = _CS.circle(rt, _seg(16, res)).translate((Rg, 0.0)).revolve(_seg(48, res))
    loop = loop.scale((0.85, 1.0, 1.0)).translate((-Rg * 0.85 + 0.004, 0.0, 0.0))
    handle = _cyl(rh, 0.0, Lh, "x", seg)
    socket = _cyl(rh, Lh - 0.01, Lh + 0.12, "x", seg, r1=rh * 1.3)
    x0 = Lh + 0.08
    tb = 0.0025
    plate = _prism(_blade_outline(x0, lb, wb, "round"), -tb / 2, tb / 2, "z")
    blade = _dish(plate, wb / 2, 0.35 * wb, lift, 0.01 / max(res, 0.25))
    return _union(loop, handle, socket, blade)


def _trowel(p, res):
    """Hand trowel: wooden handle, cranked shank, dished pointed blade below the handle."""
    R, Lh, lb, wb, crank = p["handle_radius"], p["handle_length"], p["blade_length"], p["blade_width"], p["crank"]
    handle = _tool_handle(R, Lh, res, Lh)
    ferrule = _cyl(0.55 * R, Lh - 0.002, Lh + 0.014, "x", _seg(24, res))
    zb = -crank
    shank = _union(
        _capsule((Lh + 0.01, 0.0, 0.0), (Lh + 0.035, 0.0, zb), 0.004, _seg(16, res)),
        _capsule((Lh + 0.035, 0.0, zb), (Lh + 0.06, 0.0, zb), 0.004, _seg(16, res)),
    )
    x0 = Lh + 0.03
    tb = 0.002
    plate = _prism(_blade_outline(x0, lb, wb, "pointed"), zb - tb / 2, zb + tb / 2, "z")
    blade = _dish(plate, wb / 2, 0.3 * wb, p["blade_lift"], 0.008 / max(res, 0.25))
    return _union(handle, ferrule, shank, blade)


def _spatula(p, res):
    """Slotted kitchen turner: handle at z=0, blade cranked down."""
    Lh, w, t, lb, wb, crank = (
        p["handle_length"],
        p["handle_width"],
        p["handle_thickness"],
        p["blade_length"],
        p["blade_width"],
        p["crank"],
    )
    handle = _rounded_box((Lh, w, t), min(w, t) * 0.3, (Lh / 2, 0.0, 0.0), _seg(16, res))
    zb = -crank
    tb = 0.0018
    neck = _hull(_box((0.012, 0.012, 0.004), (Lh - 0.006, 0.0, 0.0)), _box((0.008, 0.016, tb), (Lh + 0.035, 0.0, zb)))
    x0 = Lh + 0.03
    outline = [(x0, -0.009), (x0 + lb, -wb / 2), (x0 + lb, wb / 2), (x0, 0.009)]
    plate = _extrude(_rounded2d(outline, 0.006, _seg(24, res)), zb - tb / 2, zb + tb / 2, "z")
    ns = int(p["slots"])
    xs0, xs1 = x0 + 0.45 * lb, x0 + lb - 0.014
    ymax = 0.3 * wb
    slots = [
        _extrude(_stadium2d((xs0, y), (xs1, y), 0.0025, _seg(16, res)), zb - 0.01, zb + 0.01, "z")
        for y in np.linspace(-ymax, ymax, ns)
    ]
    blade = _minus(plate, *slots)
    return _union(handle, neck, blade)


def _saw(p, res):
    """Hand saw lying flat: toothed blade toward +x, closed grip handle at x<0."""
    Lb, h0, h1, pitch, th = (
        p["blade_length"],
        p["heel_height"],
        p["tip_height"],
        p["tooth_pitch"],
        p["handle_thickness"],
    )
    depth, tb = 0.003, 0.0012
    n = int(Lb / pitch)
    xs = -0.03 + np.arange(n + 1) * ((Lb + 0.03) / n)
    pts = []
    for i, x in enumerate(xs):
        pts.append((x, 0.0))
        if i < n:
            pts.append((x + 0.5 * (xs[1] - xs[0]), depth))
    pts += [(Lb, h1), (-0.03, h0)]
    blade = _prism(pts, -tb / 2, tb / 2, "z")
    hl = p["handle_length"]
    outline = [(-hl, -0.012), (0.02, -0.012), (0.02, h0 + 0.012), (-hl, h0 + 0.03)]
    grip = _rounded2d(outline, 0.012, _seg(32, res))
    # finger hole (~36 mm wide), leaning back like a real saw grip
    hole = _stadium2d((-0.5 * hl + 0.004, 0.034), (-0.5 * hl + 0.022, h0 - 0.008), 0.018, _seg(32, res))
    handle = _extrude(grip - hole, -th / 2, th / 2, "z")
    return _union(blade, handle)


def _tool_handle(R, Lh, res, x_front=0.0):
    """Wooden tool handle along -x ending at ``x_front`` (file, chisel, trowel).

    Octagonal (``R`` = across-flats radius, a flat facing -z, so it does not
    roll) with rounded arrises, a chamfered butt and a flat front face.  All
    edges a lying tool can pivot on are straight, so its resting facet is
    well defined.
    """
    seg = _seg(40, res)
    cham = min(0.005, 0.1 * Lh)
    octo = _hull(
        _cyl(0.86 * R / math.cos(math.pi / 8), 0.0, 0.001, "x", 8), _cyl(R / math.cos(math.pi / 8), cham, Lh, "x", 8)
    )
    arris = _cyl(1.04 * R, -0.001, Lh + 0.001, "x", seg)
    return (octo ^ arris).translate((x_front - Lh, 0.0, 0.0))


def _file(p, res):
    """Flat file with a wooden handle, lying down (blade raised above the table)."""
    Lb, wb, tb, R, Lh = (
        p["blade_length"],
        p["blade_width"],
        p["blade_thickness"],
        p["handle_radius"],
        p["handle_length"],
    )
    xt = 0.6 * Lb
    body = _box((xt + 0.02, wb, tb), ((xt - 0.02) / 2, 0.0, 0.0))
    taper = _hull(_box((0.002, wb, tb), (xt, 0.0, 0.0)), _box((0.002, 0.55 * wb, 0.6 * tb), (Lb - 0.001, 0.0, 0.0)))
    # octagonal ferrule flush with the handle flats: the file rests on the
    # whole handle length, pivoting (if at all) at the ferrule's front edge
    ferrule = _cyl(R / math.cos(math.pi / 8), -0.014, 0.0, "x", 8) ^ _cyl(1.04 * R, -0.015, 0.001, "x", _seg(40, res))
    handle = _tool_handle(R, Lh, res, -0.012)
    return _union(body, taper, ferrule, handle)


def _chisel(p, res):
    """Bevel-edge wood chisel lying flat on its back."""
    Lb, wb, tb, R, Lh = (
        p["blade_length"],
        p["blade_width"],
        p["blade_thickness"],
        p["handle_radius"],
        p["handle_length"],
    )
    bevel = min(0.025, 0.4 * Lb)
    body = _box((Lb - bevel + 0.02, wb, tb), ((Lb - bevel - 0.02) / 2, 0.0, 0.0))
    edge = _hull(
        _box((0.002, wb, tb), (Lb - bevel, 0.0, 0.0)), _box((0.0008, wb, 0.0006), (Lb - 0.0004, 0.0, -tb / 2 + 0.0003))
    )
    neck = _cyl(0.006, -0.035, 0.005, "x", _seg(24, res), r1=min(0.0045, wb * 0.45))
    ferrule = _cyl(0.7 * R, -0.045, -0.03, "x", _seg(40, res))
    handle = _tool_handle(R, Lh, res, -0.042)
    cap = _cyl(0.9 * R, -0.042 - Lh - 0.006, -0.042 - Lh + 0.002, "x", _seg(40, res))
    return _union(body, edge, neck, ferrule, handle, cap)


def _knife(p, res):
    """Kitchen knife lying on its side: blade in the xy-plane toward +x."""
    Lb, hb, t, Lh, wh, th = (
        p["blade_length"],
        p["blade_height"],
        p["blade_thickness"],
        p["handle_length"],
        p["handle_width"],
        p["handle_thickness"],
    )
    s = np.linspace(0.0, 1.0, 25)
    edge = [(Lb * u, 0.8 * hb * u**3) for u in s]
    spine = [(Lb * u, hb - 0.2 * hb * max(0.0, (u - 0.6) / 0.4) ** 2) for u in s[::-1][1:-1]]
    pts = [(-0.012, 0.0)] + edge[1:] + spine + [(0.0, hb), (-0.012, hb)]
    blade = _prism(pts, -t / 2, t / 2, "z")

    def taper(v):  # thins the blade toward the edge; affine per face, so stays planar
        v = np.array(v, dtype=float, copy=True)
        v[:, 2] *= 0.3 + 0.7 * np.clip(v[:, 1] / hb, 0.0, 1.0)
        return v

    blade = blade.warp_batch(taper)
    yc = hb - wh / 2 + 0.002
    bolster = _rounded_box((0.012, wh * 0.95, t * 3.5), 0.002, (-0.006, yc, 0.0), _seg(12, res))
    handle = _rounded_box((Lh, wh, th), min(wh, th) * 0.3, (-0.006 - Lh / 2, yc, 0.0), _seg(16, res))
    return _union(blade, bolster, handle)


def _flashlight(p, res):
    """Torch with an octagonal anti-roll head, lying down, head toward +x."""
    rb, Lb, rh, lh = p["body_radius"], p["body_length"], p["head_radius"], p["head_length"]
    seg = _seg(48, res)
    prof = [
        (0.0, 0.0),
        (rb * 0.9, 0.0),
        (rb + 0.0015, 0.003),
        (rb + 0.0015, 0.02),
        (rb, 0.022),
        (rb, Lb),
        (0.95 * rh, Lb + 0.025),
        (0.0, Lb + 0.025),
    ]
    body = _revolve(prof, "x", seg)
    x0 = Lb + 0.02
    head = _cyl(rh / math.cos(math.pi / 8), x0, x0 + lh, "x", 8)  # a flat faces -z
    lens = _cyl(0.8 * rh, x0 + lh - 0.004, x0 + lh + 0.01, "x", seg)
    switch = _rounded_box((0.018, 0.011, 0.006), 0.002, (0.7 * Lb, 0.0, rb), _seg(12, res))
    return _minus(_union(body, head, switch), lens)


def _drill(p, res):
    """Cordless pistol drill standing on its battery pack, chuck toward +x."""
    rb, Lb = p["body_radius"], p["body_length"]
    hx, hy, hh = p["grip_depth"], p["grip_width"], p["grip_height"]
    bx, by, bz = p["battery_length"], p["battery_width"], p["battery_height"]
    seg = _seg(48, res)
    zc = bz + hh + 0.6 * rb
    xb = 0.0  # rear of the motor housing
    body = _union(
        _cyl(rb, xb, xb + Lb, "x", seg, at=(0.0, zc)), _sphere(1.0, (xb + 0.01, 0.0, zc), seg, (0.02, rb, rb))
    )
    gear = _cyl(rb * 0.85, xb + Lb - 0.002, xb + Lb + 0.03, "x", seg, r1=rb * 0.7, at=(0.0, zc))
    chuck = _union(
        _cyl(0.019, xb + Lb + 0.028, xb + Lb + 0.065, "x", seg, at=(0.0, zc)),
        _cyl(0.019, xb + Lb + 0.065, xb + Lb + 0.078, "x", seg, r1=0.008, at=(0.0, zc)),
    )
    gx = xb + 0.35 * Lb  # grip top centre, behind the middle of the housing
    grip = _hull(
        *[
            _place(_M.cylinder(0.004, 1.0, 1.0, _seg(32, res)).scale((hx / 2, hy / 2, 1.0)), None, (gx - dx, 0.0, z))
            for dx, z in ((0.0, zc - 0.02), (0.012, bz - 0.012))
        ]
    )
    trigger = _rounded_box((0.02, 0.012, 0.03), 0.004, (gx + hx / 2, 0.0, zc - rb - 0.012), _seg(12, res))
    upper = _union(body, gear, chuck, grip, trigger)
    # Centre the battery under the upper part's centre of mass (so the drill
    # stands), as far as the grip allows.
    cx = _centre_of_mass(*_mesh_arrays(upper))[0]
    slack = bx / 2 - hx / 2 - 0.005  # keep the grip's foot on the battery
    cx = float(np.clip(cx, gx - 0.012 - slack, gx - 0.012 + slack))
    battery = _rounded_box((bx, by, bz), 0.006, (cx, 0.0, bz / 2), _seg(16, res))
    return _union(upper, battery)


def _detergent_bottle(p, res):
    """Laundry-detergent jug: rounded body, offset spout with cap, loop handle at the rear."""
    w, d, h, rc = p["width"], p["depth"], p["height"], p["corner_radius"]
    seg = _seg(32, res)
    sq = [(-w / 2, -d / 2), (w / 2, -d / 2), (w / 2, d / 2), (-w / 2, d / 2)]
    base = _rounded2d(sq, rc, seg)
    inset = base.offset(-0.005, m3d.JoinType.Round, 2.0, seg)
    body = _hull(_extrude(inset, 0.0, 0.001, "z"), _extrude(base, 0.006, h, "z"))
    rn = p["neck_radius"]
    xn = w / 2 - rn - 0.012
    shoulder = _hull(_extrude(base, h - 0.001, h, "z"), _cyl(rn, h + 0.035, h + 0.037, "z", seg, at=(xn, 0.0)))
    neck = _cyl(rn, h + 0.03, h + 0.045, "z", seg, at=(xn, 0.0))
    cap = _cyl(rn + 0.003, h + 0.043, h + 0.043 + p["cap_height"], "z", seg, at=(xn, 0.0))
    tb, gap = 0.024, 0.028
    z_lo, z_hi = 0.42 * h, h + 0.018
    outer = [(-w / 2 - gap - tb, z_lo), (-w / 2 + 0.02, z_lo), (-w / 2 + 0.02, z_hi), (-w / 2 - gap - tb, z_hi)]
    inner = [
        (-w / 2 - gap, z_lo + tb),
        (-w / 2 + 0.01, z_lo + tb),
        (-w / 2 + 0.01, z_hi - tb),
        (-w / 2 - gap, z_hi - tb),
    ]
    ring_cs = _rounded2d(outer, 0.011, seg) - _rounded2d(inner, 0.006, seg)
    # the ring is drawn in (x, z) and extruded along y: map (u, v, w) = (x, z, y)
    ring = _place(
        ring_cs.extrude(0.03).translate((0.0, 0.0, -0.015)),
        np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]),
    )
    return _union(body, shoulder, neck, cap, ring)


def _drink_carton(p, res):
    """Gable-top drink carton (milk/juice), standing."""
    a, b, h, gh = p["width"], p["depth"], p["height"], p["gable_height"]
    body = _box((a, b, h), (0.0, 0.0, h / 2))
    roof = _prism([(h - 0.001, -a / 2), (h - 0.001, a / 2), (h + gh, 0.0)], -b / 2, b / 2, "y")
    fin = _box((0.005, b, 0.012), (0.0, 0.0, h + gh + 0.004))
    parts = [body, roof, fin]
    if p["spout"] > 0.5:
        ang = math.degrees(math.atan2(gh, a / 2))
        cap = _cyl(0.012, -0.004, 0.012, "z", _seg(32, res))
        cap = _place(cap, _rot_axis("y", -ang), (-a / 4, 0.0, h + gh / 2))
        parts.append(cap)
    return _union(*parts)


def _mug(p, res):
    """Coffee mug with a D-shaped handle on +x, standing."""
    R, H, wall, bot = p["radius"], p["height"], p["wall"], p["bottom"]
    seg = _seg(64, res)
    prof = [(0.0, 0.0), (R - 0.003, 0.0), (R, 0.003), (R, H), (R - wall, H), (R - wall, bot), (0.0, bot)]
    cup = _revolve(prof, "z", seg)
    rt = p["handle_tube"]
    az, ax = 0.3 * H, p["handle_reach"]
    torus = _CS.circle(rt, _seg(20, res)).translate((az, 0.0)).revolve(_seg(48, res))
    torus = torus.scale((ax / az, 1.0, 1.0))
    torus = _place(torus, _rot_axis("x", 90.0), (R - wall / 2 + ax, 0.0, 0.52 * H))
    cavity = _cyl(R - wall, bot, H + 0.01, "z", seg)
    return _minus(_union(cup, torus), cavity)


def _rock(p, res):
    """Irregular rock: seeded bumps on an icosphere, an ellipsoid scale, flat fractures.

    The bumped surface is star-shaped about the centre (so it cannot
    self-intersect); the fractures are plane cuts, one of them the bottom.
    """
    sub = int(np.clip(round(3 + math.log2(max(res, 1e-3))), 1, 6))
    ico = trimesh.creation.icosphere(subdivisions=sub, radius=1.0)
    u = np.asarray(ico.vertices, float)
    u /= np.linalg.norm(u, axis=1)[:, None]
    rng = np.random.default_rng(int(p["shape_seed"]))
    k = 24
    centres = rng.normal(size=(k, 3))
    centres /= np.linalg.norm(centres, axis=1)[:, None]
    kappa = rng.uniform(3.0, 25.0, k)
    amp = rng.normal(0.0, p["roughness"], k)
    r = 1.0 + (amp[None, :] * np.exp(kappa[None, :] * (u @ centres.T - 1.0))).sum(axis=1)
    r = np.clip(r, 0.6, 1.5)
    v = u * r[:, None] * (np.array([p["size_x"], p["size_y"], p["size_z"]]) / 2.0)
    rock = _M(m3d.Mesh64(np.ascontiguousarray(v), np.asarray(ico.faces, np.uint64)))
    # a flat-ish bottom and a few fracture faces elsewhere
    half = np.array([p["size_x"], p["size_y"], p["size_z"]]) / 2.0
    normals = [np.array([0.0, 0.0, 1.0])] + list(rng.normal(size=(int(p["fractures"]), 3)))
    for i, nrm in enumerate(normals):
        nrm = nrm / np.linalg.norm(nrm)
        reach = np.linalg.norm(nrm * half)  # support of the unbumped ellipsoid along nrm
        depth = 0.72 if i == 0 else rng.uniform(0.75, 0.9)
        rock = rock.trim_by_plane(tuple(nrm), -depth * reach)
    return rock


def _box_solid(p, res):
    """Rectangular block lying on its largest face."""
    return _box((p["size_x"], p["size_y"], p["size_z"]))


def _cylinder_solid(p, res):
    """Upright circular cylinder (a can)."""
    return _cyl(p["radius"], 0.0, p["height"], "z", _seg(48, res))


def _sphere_solid(p, res):
    """Geodesic sphere."""
    return _M.sphere(p["radius"], _seg(32, res))


# ---------------------------------------------------------------------------
# Registry
# ---------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class _Kind:
    name: str
    category: str
    build: Callable
    # param -> (nominal, low, high); ints are sampled with rng.integers
    params: dict
    # "nearest": stable facet nearest the design bottom (-z); "stable": widest-margin facet
    rest: str = "nearest"


def _k(name, category, build, rest="nearest", **params):
    return _Kind(name, category, build, params, rest)


_KIND_LIST = [
    # ---- tools -------------------------------------------------------------
    _k(
        "hammer",
        "tool",
        _hammer,
        length=(0.30, 0.26, 0.36),
        head_length=(0.11, 0.095, 0.13),
        head_size=(0.026, 0.022, 0.03),
        handle_width=(0.033, 0.028, 0.038),
        handle_thickness=(0.024, 0.021, 0.027),
        face_radius=(0.0145, 0.012, 0.016),
        claw_slot=(0.009, 0.007, 0.011),
    ),
    _k(
        "mallet",
        "tool",
        _mallet,
        length=(0.30, 0.26, 0.36),
        head_radius=(0.035, 0.028, 0.042),
        head_length=(0.12, 0.09, 0.14),
        handle_radius=(0.013, 0.011, 0.016),
    ),
    _k(
        "screwdriver",
        "tool",
        _screwdriver,
        handle_radius=(0.0145, 0.012, 0.018),
        handle_length=(0.10, 0.085, 0.12),
        shaft_radius=(0.0035, 0.0025, 0.0045),
        shaft_length=(0.10, 0.075, 0.15),
        flutes=(6, 5, 8),
    ),
    _k(
        "wrench",
        "tool",
        _wrench,
        length=(0.17, 0.13, 0.23),
        open_size=(0.017, 0.012, 0.022),
        ring_size=(0.017, 0.012, 0.022),
        thickness=(0.007, 0.005, 0.009),
        shaft_width=(0.016, 0.013, 0.021),
    ),
    _k(
        "pliers",
        "tool",
        _pliers,
        length=(0.20, 0.16, 0.25),
        jaw_thickness=(0.010, 0.008, 0.012),
        grip_radius=(0.0085, 0.0075, 0.010),
        grip_spread=(0.05, 0.04, 0.065),
    ),
    _k(
        "shovel",
        "tool",
        _shovel,
        handle_length=(0.62, 0.5, 0.72),
        handle_radius=(0.017, 0.015, 0.019),
        blade_length=(0.27, 0.23, 0.30),
        blade_width=(0.19, 0.16, 0.22),
        blade_lift=(0.025, 0.015, 0.035),
    ),
    _k(
        "trowel",
        "tool",
        _trowel,
        handle_radius=(0.0155, 0.013, 0.018),
        handle_length=(0.12, 0.105, 0.135),
        blade_length=(0.15, 0.13, 0.17),
        blade_width=(0.08, 0.065, 0.095),
        crank=(0.025, 0.021, 0.03),
        blade_lift=(0.016, 0.01, 0.022),
    ),
    _k(
        "spatula",
        "tool",
        _spatula,
        handle_length=(0.14, 0.12, 0.16),
        handle_width=(0.025, 0.021, 0.03),
        handle_thickness=(0.016, 0.013, 0.02),
        blade_length=(0.095, 0.08, 0.11),
        blade_width=(0.075, 0.06, 0.09),
        crank=(0.022, 0.016, 0.028),
        slots=(4, 3, 5),
    ),
    _k(
        "saw",
        "tool",
        _saw,
        blade_length=(0.36, 0.30, 0.45),
        heel_height=(0.10, 0.09, 0.12),
        tip_height=(0.05, 0.04, 0.06),
        tooth_pitch=(0.005, 0.004, 0.006),
        handle_length=(0.13, 0.12, 0.14),
        handle_thickness=(0.024, 0.022, 0.027),
    ),
    _k(
        "file",
        "tool",
        _file,
        blade_length=(0.20, 0.15, 0.25),
        blade_width=(0.021, 0.016, 0.025),
        blade_thickness=(0.005, 0.004, 0.006),
        handle_radius=(0.0135, 0.012, 0.016),
        handle_length=(0.10, 0.09, 0.12),
    ),
    _k(
        "chisel",
        "tool",
        _chisel,
        blade_length=(0.11, 0.08, 0.13),
        blade_width=(0.019, 0.008, 0.032),
        blade_thickness=(0.005, 0.004, 0.007),
        handle_radius=(0.0145, 0.013, 0.017),
        handle_length=(0.11, 0.10, 0.13),
    ),
    _k(
        "knife",
        "tool",
        _knife,
        blade_length=(0.16, 0.10, 0.21),
        blade_height=(0.038, 0.022, 0.048),
        blade_thickness=(0.002, 0.0015, 0.0025),
        handle_length=(0.115, 0.10, 0.13),
        handle_width=(0.024, 0.02, 0.028),
        handle_thickness=(0.017, 0.014, 0.02),
    ),
    _k(
        "flashlight",
        "tool",
        _flashlight,
        body_radius=(0.016, 0.013, 0.02),
        body_length=(0.14, 0.10, 0.18),
        head_radius=(0.024, 0.02, 0.03),
        head_length=(0.04, 0.03, 0.05),
    ),
    _k(
        "drill",
        "tool",
        _drill,
        body_radius=(0.034, 0.03, 0.038),
        body_length=(0.17, 0.15, 0.19),
        grip_depth=(0.05, 0.045, 0.056),
        grip_width=(0.034, 0.03, 0.038),
        grip_height=(0.10, 0.09, 0.12),
        battery_length=(0.11, 0.10, 0.12),
        battery_width=(0.08, 0.075, 0.085),
        battery_height=(0.06, 0.05, 0.075),
    ),
    # ---- household ---------------------------------------------------------
    _k(
        "detergent_bottle",
        "household",
        _detergent_bottle,
        width=(0.12, 0.10, 0.14),
        depth=(0.075, 0.06, 0.085),
        height=(0.22, 0.18, 0.26),
        corner_radius=(0.018, 0.014, 0.024),
        neck_radius=(0.02, 0.018, 0.023),
        cap_height=(0.03, 0.025, 0.04),
    ),
    _k(
        "drink_carton",
        "household",
        _drink_carton,
        width=(0.07, 0.06, 0.095),
        depth=(0.07, 0.06, 0.095),
        height=(0.195, 0.11, 0.22),
        gable_height=(0.03, 0.022, 0.038),
        spout=(1, 0, 1),
    ),
    _k(
        "mug",
        "household",
        _mug,
        radius=(0.04, 0.036, 0.046),
        height=(0.10, 0.085, 0.115),
        wall=(0.005, 0.004, 0.006),
        bottom=(0.007, 0.006, 0.009),
        handle_tube=(0.007, 0.006, 0.008),
        handle_reach=(0.022, 0.02, 0.026),
    ),
    # ---- solids ------------------------------------------------------------
    _k(
        "rock",
        "solid",
        _rock,
        size_x=(0.09, 0.06, 0.12),
        size_y=(0.07, 0.05, 0.09),
        size_z=(0.05, 0.035, 0.065),
        roughness=(0.12, 0.06, 0.18),
        fractures=(3, 1, 5),
        shape_seed=(0, 0, 2**31 - 1),
    ),
    _k("box", "solid", _box_solid, size_x=(0.10, 0.06, 0.14), size_y=(0.07, 0.04, 0.09), size_z=(0.05, 0.03, 0.06)),
    _k("cylinder", "solid", _cylinder_solid, radius=(0.033, 0.025, 0.045), height=(0.12, 0.07, 0.16)),
    _k("sphere", "solid", _sphere_solid, rest="stable", radius=(0.04, 0.025, 0.06)),
]

#: All object kinds by name.
KINDS: dict[str, _Kind] = {k.name: k for k in _KIND_LIST}
TOOL_KINDS: tuple[str, ...] = tuple(k.name for k in _KIND_LIST if k.category == "tool")
HOUSEHOLD_KINDS: tuple[str, ...] = tuple(k.name for k in _KIND_LIST if k.category == "household")
SOLID_KINDS: tuple[str, ...] = tuple(k.name for k in _KIND_LIST if k.category == "solid")
#: The quick-demo set returned by :func:`default_objects`.
DEFAULT_OBJECTS: tuple[str, ...] = ("hammer", "screwdriver", "mug", "drill", "detergent_bottle", "drink_carton")

_VARIANT_RE = re.compile(r"^(?P<kind>[a-z_]+?)_(?P<index>\d+)$")


def _kind(name: str) -> _Kind:
    try:
        return KINDS[name]
    except KeyError:
        raise ValueError(f"unknown object kind {name!r}; known kinds: {', '.join(KINDS)}") from None


def _sample_params(kind: _Kind, seed: int | None, index: int) -> dict:
    if seed is None:
        return {k: v[0] for k, v in kind.params.items()}
    if int(seed) < 0 or int(index) < 0:
        raise ValueError(f"seed and index must be non-negative, got seed={seed}, index={index}")
    rng = np.random.default_rng([int(seed), zlib.crc32(kind.name.encode()), int(index)])
    out = {}
    for k, (nominal, lo, hi) in kind.params.items():
        if isinstance(nominal, int):
            out[k] = int(rng.integers(lo, hi + 1))
        else:
            out[k] = float(rng.uniform(lo, hi))
    return out


@functools.lru_cache(maxsize=256)
def _build_cached(kind_name: str, seed, index: int, resolution: float, subdivide: int, min_faces: int):
    kind = KINDS[kind_name]
    params = _sample_params(kind, seed, index)
    mesh, tilt, margin = _finish(kind.build(params, resolution), subdivide, kind.rest, min_faces)
    info = dict(params, kind=kind_name, seed=seed, index=index, rest_tilt_deg=tilt, rest_margin_m=margin)
    return mesh, info


def make(
    kind: str,
    seed: int | None = None,
    index: int = 0,
    *,
    name: str | None = None,
    resolution: float = 1.0,
    subdivide: int = 0,
    min_faces: int = DEFAULT_MIN_FACES,
) -> BuiltinObject:
    """Build one object of a given kind.

    Parameters
    ----------
    kind : str
        Object kind, one of :data:`KINDS` (see :func:`names`).
    seed : int or None
        ``None`` gives the nominal design.  Otherwise dimensions are drawn
        uniformly from the kind's ranges with
        ``np.random.default_rng([seed, crc32(kind), index])``.
    index : int
        Variant number for a given seed (ignored when ``seed`` is None).
    name : str, optional
        Name to give the object; default ``kind`` (nominal) or
        ``f"{kind}_{index:03d}"``.
    resolution : float
        Multiplier on the number of segments used for curved surfaces.
    subdivide : int
        Number of extra uniform 1-to-4 midpoint subdivisions (adds triangles
        without changing the geometry).
    min_faces : int
        Midpoint-subdivide (uniformly, geometry unchanged) until the mesh has
        at least this many triangles, so that flat-sided objects are not
        12-triangle boxes.  0 keeps the minimal triangulation.  The defaults
        give 500 to ~10k triangles per object.

    Returns
    -------
    BuiltinObject
        The object in its resting pose (``up`` = +z).

    Raises
    ------
    ValueError
        For an unknown ``kind``, a negative seed/index, non-positive
        ``resolution`` or negative ``subdivide``.
    """
    k = _kind(kind)
    if not resolution > 0:
        raise ValueError(f"resolution must be > 0, got {resolution}")
    if int(subdivide) < 0:
        raise ValueError(f"subdivide must be >= 0, got {subdivide}")
    if int(min_faces) < 0:
        raise ValueError(f"min_faces must be >= 0, got {min_faces}")
    seed = None if seed is None else int(seed)
    index = 0 if seed is None else int(index)
    mesh, info = _build_cached(k.name, seed, index, float(resolution), int(subdivide), int(min_faces))
    if name is None:
        name = k.name if seed is None else f"{k.name}_{index:03d}"
    return BuiltinObject(name=name, mesh=mesh.copy(), up=np.array(UP), category=k.category, params=dict(info))


def names(category: str | None = None) -> list[str]:
    """Names of the object kinds, optionally only those of one category.

    Parameters
    ----------
    category : {"tool", "household", "solid"} or None

    Returns
    -------
    list of str
        Kind names accepted by :func:`get` and :func:`make`.
    """
    if category is not None and category not in ("tool", "household", "solid"):
        raise ValueError(f"category must be 'tool', 'household', 'solid' or None, got {category!r}")
    return [k.name for k in _KIND_LIST if category is None or k.category == category]


def get(
    name: str,
    seed: int | None = None,
    *,
    resolution: float = 1.0,
    subdivide: int = 0,
    min_faces: int = DEFAULT_MIN_FACES,
) -> BuiltinObject:
    """Look an object up by name.

    Parameters
    ----------
    name : str
        A kind (``"hammer"``) or a variant name (``"hammer_003"``) as produced
        by :func:`tools`, :func:`household` and :func:`variants`.
    seed : int or None
        For a kind: ``None`` gives the nominal design, an int gives variant 0
        of that seed.  For a variant name: the seed it was generated with
        (default 0, the default of :func:`tools`).
    resolution, subdivide, min_faces
        See :func:`make`.

    Returns
    -------
    BuiltinObject

    Raises
    ------
    ValueError
        If ``name`` is neither a kind nor ``<kind>_<index>``.
    """
    opts = dict(resolution=resolution, subdivide=subdivide, min_faces=min_faces)
    if name in KINDS:
        return make(name, seed, 0, **opts)
    m = _VARIANT_RE.match(name)
    if m is None or m.group("kind") not in KINDS:
        raise ValueError(
            f"unknown object {name!r}; expected a kind ({', '.join(KINDS)}) or a variant name like 'hammer_003'"
        )
    return make(m.group("kind"), 0 if seed is None else seed, int(m.group("index")), **opts)


def variants(kind: str, n: int, seed: int = 0, **opts) -> list[BuiltinObject]:
    """``n`` seeded variants of one kind, named ``f"{kind}_{i:03d}"``.

    Variant ``i`` is ``make(kind, seed, i, **opts)``; it depends only on
    ``(kind, seed, i)``, not on ``n``.
    """
    return [make(kind, seed, i, **opts) for i in range(int(n))]


def _cycle(kinds, n, seed, opts):
    if int(n) < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    return [make(kinds[i % len(kinds)], seed, i // len(kinds), **opts) for i in range(int(n))]


def tools(n: int = 96, seed: int = 0, **opts) -> list[BuiltinObject]:
    """A set of ``n`` varied tools, the stand-in for the paper's 96 PSB 'Tool' models.

    Cycles through :data:`TOOL_KINDS`; the ``j``-th object of a kind is
    ``make(kind, seed, j)`` and is named ``f"{kind}_{j:03d}"``, so
    ``tools(n, s)[:m] == tools(m, s)`` and ``get("hammer_003", seed=s)`` finds
    the same object.

    Parameters
    ----------
    n : int
        Number of objects.
    seed : int
        Variation seed (non-negative).
    **opts
        ``resolution``, ``subdivide``, ``min_faces``: see :func:`make`.

    Returns
    -------
    list of BuiltinObject
    """
    return _cycle(TOOL_KINDS, n, seed, opts)


def household(n: int = len(HOUSEHOLD_KINDS), seed: int = 0, **opts) -> list[BuiltinObject]:
    """``n`` varied household objects, cycling through :data:`HOUSEHOLD_KINDS`.

    Named and seeded like :func:`tools`; ``opts`` as for :func:`make`.
    """
    return _cycle(HOUSEHOLD_KINDS, n, seed, opts)


def default_objects(**opts) -> list[BuiltinObject]:
    """The nominal quick-demo set: hammer, screwdriver, mug, drill, detergent bottle, drink carton.

    ``opts`` (``resolution``, ``subdivide``, ``min_faces``) are passed to :func:`make`.
    """
    return [make(k, **opts) for k in DEFAULT_OBJECTS]
