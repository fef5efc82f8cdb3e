"""Hands as data: build a hand in Python, save and load it (JSON), use it everywhere.

A hand is a palm link and serial chains of revolute or prismatic DH joints, each joint
followed by a link; DOFs drive the joints through a linear coupling (``joint = ratio * dof``); links carry
convex collision parts and optionally a material. The built-in Barrett BH8-280 is one such
description (:func:`barrett_description`); GraspIt! robot files load into one
(:func:`pfc_rs.graspit_models.load_robot`). Every call that takes a hand
(``pipeline.simulate``, ``grid.evaluate``, ``planner.plan``, ``pfc ... --hand FILE``) takes
a :class:`pfc_rs.pipeline.Hand` built from any description.

File format (``pfc_rs.hand``, version 1; JSON, units metres and radians)
--------------------------------------------------------------------------
``{"format": "pfc_rs.hand", "version": 1, ...}`` with:

=====================  ===========================================================================
field                  meaning
=====================  ===========================================================================
name                   str: the hand's name (grasp records store it, with :func:`hand_sha256`)
mu                     float >= 0: friction coefficient of every contact (``friction="hand"``)
approach               [x, y, z]: approach direction in the palm frame (normalised)
palm                   LINK: global link 0; its frame is the palm frame
chains                 [CHAIN]: fingers; global links / joints run over chains in order
dofs                   [{name, min_rad, max_rad, closes}]: ``closes`` = driven toward max in phase 3;
                       a DOF driving prismatic joints gives ``min_m``, ``max_m`` instead (metres)
virtual_contacts       [{link, point_m, normal, mu}] (optional): the Eigengrasp planner's contacts,
                       link frame, outward normal
eigengrasps            {origin, directions, amplitude_limits} (optional): posture subspace
source                 str (optional): where the description came from (ignored by the model)
=====================  ===========================================================================

CHAIN: ``{name, base: POSE, joints: [JOINT], links: [LINK]}`` (one link after each joint).
JOINT: ``{type: "revolute", dh: {d_m, a_m, alpha_rad, theta_offset_rad}, dof, ratio,
limits_rad: [min, max], breakaway}``; GraspIt!'s DH order ``Rz(theta) Tz(d) Tx(a) Rx(alpha)``
with ``theta = ratio * dofs[dof] + theta_offset``; limits on ``ratio * dof`` (offset
excluded); ``breakaway``: the joint may keep closing alone after a link before it in the
chain stopped (the Barrett's distal joints). A prismatic joint (parallel-jaw fingers; GraspIt!'s
prismatic DH joint): ``{type: "prismatic", dh: {...}, dof, ratio, limits_m: [min, max],
breakaway}``, the link sliding along the DH z axis, ``Rz(theta_offset) Tz(d + ratio * dofs[dof])
Tx(a) Rx(alpha)``, joint value and limits in metres. The pipeline is the same for both: a
prismatic joint's motion is cast as a continuous translation along its axis (phases 2a and 3,
stopping at the contact gap, nothing tunnelled); in phase 1a a chain of prismatic joints only
(a jaw) opens fully, having no knuckle to clear. LINK: ``{name, material, parts: [PART]}``;
``material`` one of :data:`MATERIALS` or null. PART: ``{shape, pose: POSE, ...}`` with
``shape`` ``"box"`` (``half_extents_m``), ``"capsule"`` (``a_m``, ``b_m``, ``radius_m``),
``"cylinder"`` (``half_height_m``, ``radius_m``; axis = part z) or ``"convex_hull"``
(``points_m``: any point cloud, only its hull is kept). A ``"mesh"`` part (``vertices_m``,
``faces``) is accepted on input and stored as the convex hull of its vertices: the collider
of a mesh link is its convex hull (GraspIt!'s link meshes are not closed, so inside/outside
is undefined for them; give several parts for a convex decomposition). POSE:
``{position_m: [x, y, z], quaternion_wxyz: [w, x, y, z]}`` (both optional).

Saving writes every float with ``repr`` (exact), so ``load_hand(save_hand(h))`` is the
identical model (``to_dict`` equal, every simulation bit-identical).
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from pfc_rs import _core

#: The format tag and version of hand files.
FORMAT = "pfc_rs.hand"
VERSION = 1
#: GraspIt!'s materials (the order of :data:`FRICTION_TABLE`).
MATERIALS: tuple[str, ...] = tuple(_core.friction_table()["materials"])
#: GraspIt!'s static friction coefficients: ``FRICTION_TABLE[a][b]`` for materials a, b.
FRICTION_TABLE: dict[str, dict[str, float]] = {
    a: dict(zip(MATERIALS, row)) for a, row in zip(MATERIALS, _core.friction_table()["static"])
}
#: GraspIt!'s contact threshold in its current source (qt5): ``threshold_m`` for like-for-like runs.
GRASPIT_CONTACT_THRESHOLD_M: float = _core.GRASPIT_CONTACT_THRESHOLD_M
#: The grasp-record name of the built-in Barrett (kept for existing databases).
BARRETT_RECORD_NAME = "barrett_bh8_280"


def friction(a: str, b: str) -> float:
    """GraspIt!'s static friction coefficient of materials ``a`` and ``b``."""
    for m in (a, b):
        if m not in FRICTION_TABLE:
            raise ValueError(f"unknown material {m!r} (GraspIt!'s: {', '.join(MATERIALS)})")
    return FRICTION_TABLE[a][b]


# ---------------------------------------------------------------------------
# building blocks (plain dicts of the file format)


def pose(position_m=(0.0, 0.0, 0.0), quaternion_wxyz=(1.0, 0.0, 0.0, 0.0)) -> dict:
    """A POSE: position (metres) and unit quaternion (w, x, y, z)."""
    return {"position_m": [float(v) for v in position_m], "quaternion_wxyz": [float(v) for v in quaternion_wxyz]}


def box(half_extents_m, pose_: dict | None = None) -> dict:
    """A box part centred on its pose, axis-aligned in it."""
    return {"shape": "box", "half_extents_m": [float(v) for v in half_extents_m], "pose": pose_ or pose()}


def capsule(a_m, b_m, radius_m: float, pose_: dict | None = None) -> dict:
    """All points within ``radius_m`` of the segment a-b."""
    return {
        "shape": "capsule",
        "a_m": [float(v) for v in a_m],
        "b_m": [float(v) for v in b_m],
        "radius_m": float(radius_m),
        "pose": pose_ or pose(),
    }


def cylinder(half_height_m: float, radius_m: float, pose_: dict | None = None) -> dict:
    """A solid cylinder along its pose's z axis."""
    return {
        "shape": "cylinder",
        "half_height_m": float(half_height_m),
        "radius_m": float(radius_m),
        "pose": pose_ or pose(),
    }


def convex_hull(points_m, pose_: dict | None = None) -> dict:
    """The convex hull of points (metres)."""
    pts = np.asarray(points_m, dtype=np.float64).reshape(-1, 3)
    return {"shape": "convex_hull", "points_m": pts.tolist(), "pose": pose_ or pose()}


def mesh_part(vertices_m, pose_: dict | None = None) -> dict:
    """A mesh link's collider: the convex hull of its vertices (see the module doc)."""
    return convex_hull(vertices_m, pose_)


def link(name: str, parts: list[dict], material: str | None = None) -> dict:
    """A LINK: a name, convex parts in the link frame, an optional material."""
    if material is not None and material not in FRICTION_TABLE:
        raise ValueError(f"link {name!r}: unknown material {material!r} (GraspIt!'s: {', '.join(MATERIALS)})")
    return {"name": str(name), "material": material, "parts": list(parts)}


def revolute(
    dof: int,
    *,
    a_m: float = 0.0,
    d_m: float = 0.0,
    alpha_rad: float = 0.0,
    theta_offset_rad: float = 0.0,
    ratio: float = 1.0,
    limits_rad=(0.0, np.pi),
    breakaway: bool = False,
) -> dict:
    """A JOINT: revolute, GraspIt!'s DH parameters, driven by ``ratio * dofs[dof]``."""
    return {
        "type": "revolute",
        "dh": {
            "d_m": float(d_m),
            "a_m": float(a_m),
            "alpha_rad": float(alpha_rad),
            "theta_offset_rad": float(theta_offset_rad),
        },
        "dof": int(dof),
        "ratio": float(ratio),
        "limits_rad": [float(limits_rad[0]), float(limits_rad[1])],
        "breakaway": bool(breakaway),
    }


def prismatic(
    dof: int,
    *,
    a_m: float = 0.0,
    d_m: float = 0.0,
    alpha_rad: float = 0.0,
    theta_offset_rad: float = 0.0,
    ratio: float = 1.0,
    limits_m=(0.0, 0.04),
    breakaway: bool = False,
) -> dict:
    """A JOINT: prismatic, sliding ``d_m + ratio * dofs[dof]`` metres along its DH z axis."""
    return {
        "type": "prismatic",
        "dh": {
            "d_m": float(d_m),
            "a_m": float(a_m),
            "alpha_rad": float(alpha_rad),
            "theta_offset_rad": float(theta_offset_rad),
        },
        "dof": int(dof),
        "ratio": float(ratio),
        "limits_m": [float(limits_m[0]), float(limits_m[1])],
        "breakaway": bool(breakaway),
    }


def chain(name: str, joints: list[dict], links: list[dict], base: dict | None = None) -> dict:
    """A CHAIN: base pose in the palm frame, joints each followed by its link."""
    return {"name": str(name), "base": base or pose(), "joints": list(joints), "links": list(links)}


def dof(name: str, min_rad: float, max_rad: float, closes: bool = True, *, metres: bool = False) -> dict:
    """A DOF with its range; ``closes`` = driven toward ``max_rad`` when the hand closes.
    ``metres``: the DOF drives prismatic joints (its range is written ``min_m``, ``max_m``)."""
    lo, hi = ("min_m", "max_m") if metres else ("min_rad", "max_rad")
    return {"name": str(name), lo: float(min_rad), hi: float(max_rad), "closes": bool(closes)}


def description(
    name: str,
    palm: dict,
    chains: list[dict],
    dofs: list[dict],
    *,
    approach=(0.0, 0.0, 1.0),
    mu: float = _core.MU,
    virtual_contacts: list[dict] | None = None,
    eigengrasps: dict | None = None,
    source: str | None = None,
) -> dict:
    """A whole hand description (the file's content)."""
    d = {
        "format": FORMAT,
        "version": VERSION,
        "name": str(name),
        "mu": float(mu),
        "approach": [float(v) for v in approach],
        "palm": palm,
        "chains": list(chains),
        "dofs": list(dofs),
        "virtual_contacts": list(virtual_contacts or []),
        "eigengrasps": eigengrasps,
    }
    if source:
        d["source"] = str(source)
    return d


# ---------------------------------------------------------------------------
# normalising, hashing, files


def _normalise(d: Any, where: str) -> dict:
    """Checks the header and turns ``mesh`` parts into convex hulls (the collider)."""
    if not isinstance(d, dict):
        raise ValueError(f"{where}: a hand description is a JSON object, got {type(d).__name__}")
    fmt, ver = d.get("format", FORMAT), d.get("version", VERSION)
    if fmt != FORMAT:
        raise ValueError(f"{where}: format {fmt!r} is not {FORMAT!r}")
    if ver != VERSION:
        raise ValueError(f"{where}: version {ver!r} is not supported (this pfc_rs reads version {VERSION})")
    try:
        d = json.loads(json.dumps(d, allow_nan=False))  # a deep copy of plain values
    except (TypeError, ValueError) as e:
        raise ValueError(
            f"{where}: not plain JSON values (lists, numbers, strings; no numpy arrays, NaN or Inf): {e}"
        ) from None

    def fix_link(lk, path):
        for i, p in enumerate(lk.get("parts") or []) if isinstance(lk, dict) else []:
            if isinstance(p, dict) and p.get("shape") == "mesh":
                v = p.get("vertices_m")
                try:
                    pts = np.asarray(v, dtype=np.float64).reshape(-1, 3)
                except (TypeError, ValueError):
                    raise ValueError(f"{path}.parts[{i}].vertices_m: expected a list of [x, y, z]") from None
                lk["parts"][i] = {"shape": "convex_hull", "points_m": pts.tolist(), "pose": p.get("pose") or pose()}

    fix_link(d.get("palm"), "hand.palm")
    for c, ch in enumerate(d.get("chains") or []):
        for k, lk in enumerate((ch or {}).get("links") or [] if isinstance(ch, dict) else []):
            fix_link(lk, f"hand.chains[{c}].links[{k}]")
    return d


def canonical(d: dict) -> dict:
    """The description of the model a description builds (``Hand.from_dict(d).to_dict()``),
    with the file header: what is saved and hashed."""
    core = _core.Hand.from_dict(_normalise(d, "hand"))
    out = {"format": FORMAT, "version": VERSION, **core.to_dict()}
    if d.get("source"):
        out["source"] = str(d["source"])
    return out


def hand_sha256(hand) -> str:
    """SHA-256 of a hand's model (its canonical description, without ``source``): equal
    for equal models, whatever file they came from. Grasp records store it."""
    d = hand.to_dict() if hasattr(hand, "to_dict") else canonical(hand)
    d = {k: v for k, v in d.items() if k not in ("source", "format", "version")}
    return hashlib.sha256(json.dumps(d, sort_keys=True, allow_nan=False).encode()).hexdigest()


def barrett_description() -> dict:
    """The built-in Barrett BH8-280 as a description (file content)."""
    return {
        "format": FORMAT,
        "version": VERSION,
        **_core.Hand.barrett().to_dict(),
        "source": "pfc_rs built-in Barrett BH8-280 (rust/src/hand/barrett.rs)",
    }


def save_hand(hand, path: str | os.PathLike) -> Path:
    """Write a hand (``pipeline.Hand`` or description) as a ``pfc_rs.hand`` JSON file
    (written under a temporary name, then renamed). Returns the path."""
    d = hand.description() if hasattr(hand, "description") else canonical(hand)
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(d, indent=1, allow_nan=False) + "\n")
    os.replace(tmp, path)
    return path


def load_description(path: str | os.PathLike) -> dict:
    """The description in a hand file: ``pfc_rs.hand`` JSON (``.json``), a GraspIt! robot
    XML (``.xml``; an MJCF file with a ``<mujoco>`` root is recognised and read as MJCF), a
    URDF (``.urdf``, :mod:`pfc_rs.urdf`) or an MJCF (``.mjcf``, :mod:`pfc_rs.mjcf`). Raises
    ValueError naming the file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"hand file {path}: no such file")
    if path.suffix.lower() == ".xml":
        from pfc_rs import graspit_models, mjcf

        if mjcf.is_mjcf(path):
            return mjcf.load_mjcf(path)
        return graspit_models.load_robot(path)
    if path.suffix.lower() == ".urdf":
        from pfc_rs import urdf

        return urdf.load_urdf(path)
    if path.suffix.lower() == ".mjcf":
        from pfc_rs import mjcf

        return mjcf.load_mjcf(path)
    try:
        d = json.loads(path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(f"hand file {path}: not JSON: {e}") from None
    try:
        return _normalise(d, "hand")
    except ValueError as e:
        raise ValueError(f"hand file {path}: {e}") from None


def load_hand(path: str | os.PathLike):
    """A :class:`pfc_rs.pipeline.Hand` from a hand file (see :func:`load_description`)."""
    from pfc_rs.pipeline import Hand

    d = load_description(path)
    try:
        return Hand.from_description(d)
    except ValueError as e:
        raise ValueError(f"hand file {path}: {e}") from None


def record_name(hand) -> str:
    """The name grasp records store for a hand: ``barrett_bh8_280`` for the built-in
    Barrett (existing databases), else the hand's own name."""
    return BARRETT_RECORD_NAME if hand_sha256(hand) == _barrett_sha256() else hand.name


_BARRETT_SHA: list[str] = []


def _barrett_sha256() -> str:
    if not _BARRETT_SHA:
        _BARRETT_SHA.append(hand_sha256(_core.Hand.barrett()))
    return _BARRETT_SHA[0]


def is_builtin_barrett(hand) -> bool:
    """True for the built-in Barrett's model (from ``Hand.barrett()`` or its saved file)."""
    return hand_sha256(hand) == _barrett_sha256()
