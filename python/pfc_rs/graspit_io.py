"""GraspIt! world files and Columbia Grasp Database (CGDB) records <-> :class:`Grasp`.

Both formats speak millimetres and quaternions ``(w, x, y, z)``; the grasp database
(:mod:`pfc_rs.graspdb`) speaks metres, with the palm pose in the object frame. Only numpy
and the standard library are used (plus :mod:`pfc_rs.graspdb`).

GraspIt! world files (verified against graspit-simulator/graspit: ``src/world.cpp``
``World::loadFromXml`` / ``World::save``, ``src/mytools.cpp`` ``getTransform``,
``src/matvecIO.cpp`` ``operator>>(QTextStream&, transf&)``, ``src/dof.cpp``
``BreakAwayDOF::writeToStream``, and ``worlds/plannerMug.xml``, ``worlds/pringles_bhand.xml``)::

    <?xml version="1.0" ?>
    <world>
        <graspableBody>
            <filename>models/objects/mug.xml</filename>
            <transform>
                <fullTransform>(+1 +0 +0 +0)[+0 +0 +105.8]</fullTransform>
            </transform>
        </graspableBody>
        <robot>
            <filename>models/robots/Barrett/Barrett.xml</filename>
            <dofValues>+0 +1.11 +0 +0 +1.17 +0 +0 +1.18 +0 +0 </dofValues>
            <transform>
                <fullTransform>(+0.73 +0.16 -0.14 +0.64)[-88.1 -163.6 +1100.7]</fullTransform>
            </transform>
        </robot>
        <camera>
            <position>...</position><orientation>...</orientation>
            <focalDistance>...</focalDistance>
        </camera>
    </world>

* ``fullTransform`` is ``(qw qx qy qz)[x y z]``: the body's pose in the world, x y z in mm.
  GraspIt! writes 6 significant digits, so quaternions are renormalised on reading
  (tolerance 1e-4). GraspIt! also accepts ``<translation>``/``<rotation>``/``<rotationMatrix>``
  children in ``<transform>``; this reader supports only the single ``<fullTransform>`` that
  GraspIt!'s own ``World::save`` writes. A missing ``<transform>`` is the identity.
* ``<camera>`` is optional; ``<orientation>`` there is an Inventor rotation ``x y z w``.
  Other world elements (``<obstacle>``, ``<connection>``) are ignored on reading.
* ``dofValues`` is each DOF's saved state in order. A rigid DOF writes its value; a
  break-away DOF (the Barrett's finger DOFs, ``<dof type="b">`` in ``Barrett.xml``) writes
  its value then, for each of its joints, ``0`` or ``1 <breakaway value>``. The Barrett
  has DOF 0 = spread (rigid) and DOFs 1-3 = fingers (break-away, 2 joints each), so
  a file holds 10+ numbers; all values are radians.

CGDB records (the CGDB was a PostgreSQL database; GraspIt!'s ``SqlDatabaseManager``
reads the ``grasp`` table columns named below). A record is a dict (or a CSV row with
these headers; arrays as ``{a,b,c}``, ``[a, b, c]`` or space-separated):

=========================  ==========================================================
key                        meaning / conversion
=========================  ==========================================================
grasp_id                   int or str -> ``grasp_id`` (str)
hand_name                  e.g. ``BARRETT_RUBBER`` -> ``barrett_bh8_280``
grasp_pregrasp_joints      DOF values, rad (Barrett: 4) -> ``pregrasp_dofs``
grasp_grasp_joints         DOF values, rad -> ``final_dofs``
grasp_pregrasp_position    [Tx, Ty, Tz] mm then [Qw, Qx, Qy, Qz]: hand pose in the
                           object frame -> ``pregrasp_position_m`` (/1000), quaternion
grasp_grasp_position       same layout -> ``final_position_m`` / ``final_quaternion_wxyz``
grasp_epsilon_quality      -> ``planned_epsilon``
grasp_volume_quality       -> ``volume``
grasp_contacts             flat x y z triples, mm -> ``planned_contacts_m`` (/1000)
grasp_source_name          -> ``source`` (default ``"cgdb"``)
grasp_energy               -> ``energy``
grasp_pregrasp_clearance,  -> ``metadata`` (as given)
grasp_grasp_clearance
scaled_model_id / object_id -> ``object_id`` (or the ``object_id`` argument)
=========================  ==========================================================

In the SQL table itself the joint and position arrays carry one leading element that
GraspIt! drops on reading (``vector::erase(begin())`` in ``SqlDatabaseManager::GetGrasps``);
pass ``sql_arrays=True`` for raw SQL rows.

Frames: a pose ``(q, t)`` maps body coordinates ``p`` to world ``R(q) p + t``. The hand
pose in the object frame is ``inverse(object world pose) * robot world pose``.
"""

from __future__ import annotations

import csv
import importlib.util
import math
import os
import re
import sys
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

if __package__:  # imported as pfc_rs.graspit_io
    from .graspdb import BARRETT, Grasp
else:  # loaded by file path (tests without the compiled extension): load the sibling file
    #: sys.modules name of graspdb.py when this module is loaded by path.
    GRASPDB_MODULE_NAME = "_pfc_rs_graspdb"
    _gdb = sys.modules.get(GRASPDB_MODULE_NAME)
    if _gdb is None:
        _here = os.path.dirname(os.path.abspath(__file__))
        _spec = importlib.util.spec_from_file_location(GRASPDB_MODULE_NAME, os.path.join(_here, "graspdb.py"))
        _gdb = importlib.util.module_from_spec(_spec)
        sys.modules[GRASPDB_MODULE_NAME] = _gdb
        _spec.loader.exec_module(_gdb)  # type: ignore[union-attr]
    BARRETT, Grasp = _gdb.BARRETT, _gdb.Grasp

__all__ = [
    "BARRETT_ROBOT_FILE",
    "parse_full_transform",
    "format_full_transform",
    "read_world",
    "write_world",
    "world_xml",
    "cgdb_record_to_grasp",
    "grasp_to_cgdb_record",
    "read_cgdb_csv",
    "is_barrett_robot_file",
]

#: GraspIt!'s Barrett model, relative to $GRASPIT (as in worlds/plannerMug.xml).
BARRETT_ROBOT_FILE = "models/robots/Barrett/Barrett.xml"
#: Where :func:`write_world` puts the object by default (mm, identity rotation): 1 m from
#: the origin. GraspIt! (qt5) disables collisions between the object and every hand link it
#: finds in contact while loading a world, before it applies the hand's transform; with the
#: object at the origin that silently disabled 5 of the Barrett's 9 links (the hand then
#: passes through the object). 1 m away, nothing is in contact at that moment.
DEFAULT_OBJECT_POSITION_MM = (1000.0, 0.0, 0.0)
# Barrett joints in global order (f1 spread, prox, distal, f2 ..., f3 prox, distal):
# (dof, ratio); the model's coupling, used when no hand is given.
_BARRETT_JOINTS = ((0, 1.0), (1, 1.0), (1, 1.0 / 3.0), (0, 1.0), (2, 1.0), (2, 1.0 / 3.0), (3, 1.0), (3, 1.0 / 3.0))
_BARRETT_BREAKAWAY_DOFS = (False, True, True, True)
# A joint is in break-away when its DOF-equivalent value lags the DOF by more than this
# (rad; GraspIt!'s own test in BreakAwayDOF::updateVal).
_BREAKAWAY_SLACK = 1.0e-5
# Barrett DOF layout: DOF 0 rigid (spread); DOFs 1-3 break-away with 2 joints each.
_BARRETT_BREAKAWAY_JOINTS = (0, 2, 2, 2)
# Externally written quaternions (6 significant digits in GraspIt!, float in the CGDB).
_EXT_QUAT_TOL = 1e-4
# Millimetres per metre; divide (correctly rounded: 9 mm -> 0.009 m exactly as written).
_MM_PER_M = 1000.0

_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_FULL_RE = re.compile(
    rf"^\s*\(\s*({_NUM})[\s,]+({_NUM})[\s,]+({_NUM})[\s,]+({_NUM})\s*\)"
    rf"\s*\[\s*({_NUM})[\s,]+({_NUM})[\s,]+({_NUM})\s*\]\s*$"
)


# -- quaternion helpers (w, x, y, z) ---------------------------------------------------
def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


def _qconj(q: np.ndarray) -> np.ndarray:
    return np.array([q[0], -q[1], -q[2], -q[3]])


def _qrot(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    return _qmul(_qmul(q, np.array([0.0, *v])), _qconj(q))[1:]


def _unit(q: Sequence[float], what: str, tol: float = _EXT_QUAT_TOL) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    n = float(np.linalg.norm(q))
    if not np.all(np.isfinite(q)) or abs(n - 1.0) > tol:
        raise ValueError(f"{what}: quaternion {q.tolist()} is not unit (norm {n!r}, tolerance {tol})")
    return _renorm(q)


def _renorm(q: np.ndarray) -> np.ndarray:
    # Leave already-unit quaternions bit for bit (dividing by 1 +- ulp is not idempotent).
    n = float(np.linalg.norm(q))
    return q if abs(n - 1.0) <= 1e-12 else q / n


def _compose(qa, ta, qb, tb):
    """(qa, ta) * (qb, tb): apply b, then a."""
    return _qmul(qa, qb), _qrot(qa, tb) + ta


def _inverse(q, t):
    qi = _qconj(q)
    return qi, -_qrot(qi, t)


# -- fullTransform ---------------------------------------------------------------------
def parse_full_transform(text: str, what: str = "fullTransform") -> tuple[np.ndarray, np.ndarray]:
    """Parse GraspIt!'s ``(qw qx qy qz)[x y z]`` into ``(quaternion wxyz, translation)``.

    The translation keeps the file's unit (mm); the quaternion is returned as written
    (not normalised). Signs (``+1``), exponents and commas are accepted.
    Raises ``ValueError`` naming ``what`` on any other syntax.
    """
    m = _FULL_RE.match(text or "")
    if not m:
        raise ValueError(f"{what}: cannot parse {text!r}; expected '(qw qx qy qz)[x y z]'")
    v = [float(x) for x in m.groups()]
    return np.array(v[:4]), np.array(v[4:])


def _fmt(x: float) -> str:
    # Shortest round-trip repr (exact on re-reading), explicit sign like GraspIt!'s showpos.
    s = repr(float(x))
    return s if s.startswith("-") else "+" + s


def format_full_transform(q_wxyz: Sequence[float], t: Sequence[float]) -> str:
    """Format ``(qw qx qy qz)[x y z]`` with explicit signs and round-trip precision."""
    return "(" + " ".join(_fmt(v) for v in q_wxyz) + ")[" + " ".join(_fmt(v) for v in t) + "]"


# -- world files -----------------------------------------------------------------------
def is_barrett_robot_file(robot_file: str) -> bool:
    """True for GraspIt!'s Barrett models (``Barrett.xml``, ``BarrettBH8_280*.xml``, ...)."""
    stem = os.path.splitext(os.path.basename(robot_file.replace("\\", "/")))[0]
    return stem.lower().startswith("barrett")


def _text(el: ET.Element | None) -> str | None:
    return None if el is None or el.text is None else el.text.strip()


def _element_pose(parent: ET.Element, what: str) -> tuple[np.ndarray, np.ndarray]:
    tr = parent.find("transform")
    if tr is None:  # GraspIt! leaves the pose at identity
        return np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3)
    kids = list(tr)
    if len(kids) != 1 or kids[0].tag != "fullTransform":
        raise ValueError(
            f"{what}/transform: only a single <fullTransform> is supported (found {[k.tag for k in kids]})"
        )
    q, t = parse_full_transform(_text(kids[0]) or "", f"{what}/transform/fullTransform")
    return _unit(q, f"{what}/transform/fullTransform"), t


def _parse_barrett_dofs(text: str, what: str) -> tuple[list[float], list[list[float | None]]]:
    """DOF values and per-joint break-away values (None: not in break-away)."""
    try:
        tok = [float(x) for x in text.replace(",", " ").split()]
    except ValueError:
        raise ValueError(f"{what}: non-numeric entry in {text!r}") from None
    if len(tok) == len(_BARRETT_BREAKAWAY_JOINTS):  # plain values, hand-written files
        return tok, [[None] * n for n in _BARRETT_BREAKAWAY_JOINTS]
    vals: list[float] = []
    bway: list[list[float | None]] = []
    i = 0
    for d, nj in enumerate(_BARRETT_BREAKAWAY_JOINTS):
        if i >= len(tok):
            raise ValueError(f"{what}: ended before DOF {d} ({len(tok)} numbers in {text!r})")
        vals.append(tok[i])
        i += 1
        joints: list[float | None] = []
        for j in range(nj):
            if i >= len(tok) or tok[i] not in (0.0, 1.0):
                raise ValueError(
                    f"{what}: DOF {d} joint {j}: expected a break-away flag 0 or 1 at position {i} in {text!r}"
                )
            flag = tok[i]
            i += 1
            if flag == 1.0:
                if i >= len(tok):
                    raise ValueError(f"{what}: DOF {d} joint {j}: break-away value missing")
                joints.append(tok[i])
                i += 1
            else:
                joints.append(None)
        bway.append(joints)
    if i != len(tok):
        raise ValueError(f"{what}: {len(tok) - i} unexpected trailing number(s) in {text!r} (a Barrett has 4 DOFs)")
    return vals, bway


def read_world(
    path: str | os.PathLike,
    *,
    allow_other_hands: bool = False,
    grasp_id: str | None = None,
    object_id: str | None = None,
    source: str | None = None,
    body: int = 0,
    robot: int = 0,
) -> Grasp:
    """Read a GraspIt! world file into a :class:`Grasp` (pre-grasp = the saved hand state).

    The hand pose is taken relative to graspable body number ``body`` (GraspIt!'s hand
    grasps the first one): ``inverse(object pose) * robot pose``, mm -> m; DOFs are the
    saved values (rad). ``grasp_id`` defaults to the file name stem, ``object_id`` to the
    body's file stem (``models/objects/mug.xml`` -> ``mug``), ``source`` to
    ``"graspit_world:<file name>"``. ``metadata`` keeps the GraspIt! file names, the raw
    ``dofValues`` text and any break-away joint values.

    Raises ``ValueError`` if the robot is not a Barrett (naming the robot file) unless
    ``allow_other_hands`` (then every ``dofValues`` number is taken as a DOF value and the
    hand name is the robot file stem, lower case), or naming the missing/malformed element.
    """
    p = os.fspath(path)
    try:
        root = ET.parse(p).getroot()
    except (ET.ParseError, OSError) as e:
        raise ValueError(f"not a valid GraspIt! world file: {p}: {e}") from None
    if root.tag != "world":
        raise ValueError(f"not a valid GraspIt! world file: {p}: root element is <{root.tag}>, expected <world>")
    bodies = root.findall("graspableBody")
    robots = root.findall("robot")
    if len(bodies) <= body:
        raise ValueError(f"{p}: <graspableBody> number {body} missing (the world has {len(bodies)})")
    if len(robots) <= robot:
        raise ValueError(f"{p}: <robot> number {robot} missing (the world has {len(robots)})")
    b, r = bodies[body], robots[robot]
    bwhat, rwhat = f"{p}: world/graspableBody[{body}]", f"{p}: world/robot[{robot}]"
    obj_file = _text(b.find("filename"))
    if not obj_file:
        raise ValueError(f"{bwhat}: <filename> missing or empty")
    robot_file = _text(r.find("filename"))
    if not robot_file:
        raise ValueError(f"{rwhat}: <filename> missing or empty")
    barrett = is_barrett_robot_file(robot_file)
    if not barrett and not allow_other_hands:
        raise ValueError(
            f"{rwhat}: robot file {robot_file!r} is not a Barrett hand "
            "(pfc_rs models the Barrett BH8-280; pass allow_other_hands=True, or "
            "--allow-other-hands to pfc import-graspit, to read it anyway)"
        )
    dof_text = _text(r.find("dofValues"))
    if dof_text is None:
        raise ValueError(f"{rwhat}: <dofValues> missing")
    meta: dict[str, Any] = {
        "graspit_world_file": os.path.basename(p),
        "graspit_object_file": obj_file,
        "graspit_robot_file": robot_file,
        "graspit_dof_values": dof_text,
    }
    if barrett:
        dofs, bway = _parse_barrett_dofs(dof_text, f"{rwhat}/dofValues")
        if any(v is not None for js in bway for v in js):
            meta["graspit_breakaway_values"] = bway
            # the joints as GraspIt! rebuilds them (break-away intact), our joint order
            meta["graspit_joints"] = graspit_joint_values(dofs, bway)
        hand = BARRETT
    else:
        try:
            dofs = [float(x) for x in dof_text.replace(",", " ").split()]
        except ValueError:
            raise ValueError(f"{rwhat}/dofValues: non-numeric entry in {dof_text!r}") from None
        hand = os.path.splitext(os.path.basename(robot_file))[0].lower()
    qo, to = _element_pose(b, bwhat)
    qr, tr = _element_pose(r, rwhat)
    qi, ti = _inverse(qo, to)
    q, t = _compose(qi, ti, qr, tr)
    q = _renorm(q)
    return Grasp(
        grasp_id=grasp_id or os.path.splitext(os.path.basename(p))[0],
        object_id=object_id or os.path.splitext(os.path.basename(obj_file))[0],
        hand=hand,
        pregrasp_position_m=tuple(float(x) / _MM_PER_M for x in t),
        pregrasp_quaternion_wxyz=tuple(float(x) for x in q),
        pregrasp_dofs=tuple(dofs),
        source=source if source is not None else f"graspit_world:{os.path.basename(p)}",
        metadata=meta,
    )


def _dof_values_text(dofs: Sequence[float], barrett: bool) -> str:
    if not barrett:
        return " ".join(_fmt(v) for v in dofs) + " "
    parts = []
    for v, nj in zip(dofs, _BARRETT_BREAKAWAY_JOINTS):
        parts.append(_fmt(v))
        parts.extend(["+0"] * nj)  # joints not in break-away
    return " ".join(parts) + " "


def graspit_dof_state(
    joints: Sequence[float], dofs: Sequence[float], hand_joints=None, breakaway_dofs=None
) -> list[tuple[float, list[float | None]]]:
    """GraspIt!'s saved state of every DOF from final joint values (our core's, radians,
    global joint order): ``(value, [break-away value or None per joint of the DOF])``.

    A break-away DOF's value follows its most advanced joint (GraspIt!'s ``BreakAwayDOF``
    keeps closing the joint that is still free: the Barrett thumb's DOF is 3 x its distal
    joint, 1.349 = 3 x 0.450 rad), and each joint that lags it (a proximal joint stopped by
    a contact) is in break-away at its own DOF-equivalent value ``joint / ratio``. Rigid
    DOFs keep ``dofs[d]``. ``hand_joints``: ``(dof, ratio)`` per joint (default: the Barrett);
    ``breakaway_dofs``: which DOFs are GraspIt! break-away DOFs (default: the Barrett's)."""
    hj = list(_BARRETT_JOINTS if hand_joints is None else hand_joints)
    bd = list(_BARRETT_BREAKAWAY_DOFS if breakaway_dofs is None else breakaway_dofs)
    if len(joints) != len(hj):
        raise ValueError(f"final joints: {len(joints)} values for a hand with {len(hj)} joints")
    out = []
    for d, v in enumerate(dofs):
        js = [(g, r) for g, (dd, r) in enumerate(hj) if dd == d and r != 0]
        if not bd[d] or not js:
            out.append((float(v), [None] * (len(js) if bd[d] else 0)))
            continue
        eq = [float(joints[g]) / r for g, r in js]
        q = max(eq)
        out.append((q, [e if e < q - _BREAKAWAY_SLACK else None for e in eq]))
    return out


def _dof_state_text(state: list[tuple[float, list[float | None]]], breakaway_dofs) -> str:
    parts = []
    for (q, bw), b in zip(state, breakaway_dofs):
        parts.append(_fmt(q))
        if b:
            for v in bw:
                parts.extend(["+0"] if v is None else ["+1", _fmt(v)])
    return " ".join(parts) + " "


def graspit_joint_values(
    dofs: Sequence[float], breakaway: Sequence[Sequence[float | None]], hand_joints=None
) -> list[float]:
    """Joint values (radians, global order) of GraspIt!'s saved DOF state: a joint in
    break-away sits at ``ratio * its break-away value``, the others at ``ratio * DOF``
    (GraspIt!'s ``BreakAwayDOF::getJointValues``). The inverse of :func:`graspit_dof_state`."""
    hj = list(_BARRETT_JOINTS if hand_joints is None else hand_joints)
    k = [0] * len(dofs)
    out = []
    for d, r in hj:
        bw = breakaway[d] if d < len(breakaway) else []
        v = bw[k[d]] if k[d] < len(bw) else None
        k[d] += 1
        out.append(r * (dofs[d] if v is None or dofs[d] <= v else v))
    return out


def _prismatic_dofs(hand: Any, n: int) -> list[bool]:
    """Which of ``n`` DOFs of ``hand`` (a ``pipeline.Hand`` or None: the Barrett's) drive
    prismatic joints only (their values are lengths)."""
    if hand is None:
        return [False] * n
    return [("min_m" in d) for d in hand.to_dict()["dofs"]][:n] + [False] * max(0, n - len(hand.to_dict()["dofs"]))


def world_xml(
    grasp: Grasp,
    object_file: str,
    robot_file: str = BARRETT_ROBOT_FILE,
    *,
    state: str = "pregrasp",
    object_pose_mm: tuple[Sequence[float], Sequence[float]] | None = None,
    allow_other_hands: bool = False,
    camera: bool = True,
    hand: Any = None,
) -> str:
    """The GraspIt! world file text for one grasp (see :func:`write_world`)."""
    if state not in ("pregrasp", "final"):
        raise ValueError(f"state must be 'pregrasp' or 'final', got {state!r}")
    barrett = grasp.hand == BARRETT
    if not barrett and not allow_other_hands:
        raise ValueError(
            f"grasp {grasp.grasp_id!r}: hand {grasp.hand!r} is not {BARRETT!r}; pass allow_other_hands=True"
        )
    if barrett and not is_barrett_robot_file(robot_file):
        raise ValueError(
            f"robot_file {robot_file!r} is not a Barrett model, but grasp {grasp.grasp_id!r} is for {BARRETT!r}"
        )
    dof_text = None
    if state == "final":
        if grasp.final_position_m is None or grasp.final_dofs is None:
            raise ValueError(
                f"grasp {grasp.grasp_id!r}: state='final' needs final_dofs, final_position_m and final_quaternion_wxyz"
            )
        pos, quat, dofs = grasp.final_position_m, grasp.final_quaternion_wxyz, grasp.final_dofs
        fj = grasp.metadata.get("final_joints")
        if fj is not None and (barrett or hand is not None):
            hj = None if hand is None else [(d, r) for d, r, *_ in hand._core.joints]
            bd = (
                None
                if hand is None
                else [any(b for dd, _, b, *_ in hand._core.joints if dd == d) for d in range(len(dofs))]
            )
            st = graspit_dof_state(fj, dofs, hj, bd)
            mm = _prismatic_dofs(hand, len(dofs))
            st = [
                (q * _MM_PER_M, [None if v is None else v * _MM_PER_M for v in bw]) if mm[k] else (q, bw)
                for k, (q, bw) in enumerate(st)
            ]
            dof_text = _dof_state_text(st, _BARRETT_BREAKAWAY_DOFS if bd is None else bd)
    else:
        pos, quat, dofs = (grasp.pregrasp_position_m, grasp.pregrasp_quaternion_wxyz, grasp.pregrasp_dofs)
    # GraspIt! keeps a prismatic DOF in millimetres (its unit of length); ours are metres.
    mm = _prismatic_dofs(hand, len(dofs))
    dofs = [v * _MM_PER_M if mm[k] else v for k, v in enumerate(dofs)]
    if object_pose_mm is None:
        qo, to = np.array([1.0, 0.0, 0.0, 0.0]), np.asarray(DEFAULT_OBJECT_POSITION_MM, dtype=float)
    else:
        qo = _unit(object_pose_mm[0], "object_pose_mm", tol=1e-6)
        to = np.asarray(object_pose_mm[1], dtype=float)
        if to.shape != (3,) or not np.all(np.isfinite(to)):
            raise ValueError(f"object_pose_mm: translation must be 3 finite numbers, got {to}")
    qh = np.asarray(quat, dtype=float)
    th = np.asarray(pos, dtype=float) * _MM_PER_M
    qr, tr = _compose(qo, to, qh, th)
    if not np.any(to) and np.array_equal(qo, [1.0, 0.0, 0.0, 0.0]):  # identity: the stored numbers untouched
        qr, tr = qh, th
    i1, i2, i3 = "\t", "\t\t", "\t\t\t"
    lines = [
        '<?xml version="1.0" ?>',
        "<world>",
        f"{i1}<graspableBody>",
        f"{i2}<filename>{_xml_escape(object_file)}</filename>",
        f"{i2}<transform>",
        f"{i3}<fullTransform>{format_full_transform(qo, to)}</fullTransform>",
        f"{i2}</transform>",
        f"{i1}</graspableBody>",
        f"{i1}<robot>",
        f"{i2}<filename>{_xml_escape(robot_file)}</filename>",
        f"{i2}<dofValues>{dof_text or _dof_values_text(dofs, barrett)}</dofValues>",
        f"{i2}<transform>",
        f"{i3}<fullTransform>{format_full_transform(qr, tr)}</fullTransform>",
        f"{i2}</transform>",
        f"{i1}</robot>",
    ]
    if camera:
        # Look down -z at the object from 600 mm above it (Inventor cameras view along -z).
        cx, cy, cz = to
        lines += [
            f"{i1}<camera>",
            f"{i2}<position>{_fmt(cx)} {_fmt(cy)} {_fmt(cz + 600.0)}</position>",
            f"{i2}<orientation>+0 +0 +0 +1</orientation>",
            f"{i2}<focalDistance>+600</focalDistance>",
            f"{i1}</camera>",
        ]
    lines.append("</world>")
    return "\n".join(lines) + "\n"


def _xml_escape(s: str) -> str:
    return s.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def write_world(
    path: str | os.PathLike,
    grasp: Grasp,
    object_file: str,
    robot_file: str = BARRETT_ROBOT_FILE,
    *,
    state: str = "pregrasp",
    object_pose_mm: tuple[Sequence[float], Sequence[float]] | None = None,
    allow_other_hands: bool = False,
    camera: bool = True,
    hand: Any = None,
) -> None:
    """Write one grasp as a GraspIt! world file that GraspIt! can open.

    ``object_file`` and ``robot_file`` are paths relative to ``$GRASPIT`` as GraspIt!
    expects (e.g. ``models/objects/mug.xml``; default robot
    ``models/robots/Barrett/Barrett.xml``). The object is placed at ``object_pose_mm``
    ``((qw, qx, qy, qz), (x, y, z) mm)``, by default 1 m from the origin
    (:data:`DEFAULT_OBJECT_POSITION_MM`: GraspIt! disables collisions for links it finds in
    contact at load time, before the hand is moved to its pose; see there), and the hand at
    ``object pose * grasp pose`` (``state`` ``"pregrasp"`` or ``"final"``). Numbers are
    written with Python's round-trip repr so :func:`read_world` recovers the pose to ~1e-12 m
    and the DOFs exactly. Barrett DOFs are written in GraspIt!'s per-DOF format. The final
    state (``state="final"``: final palm pose and DOFs) carries each joint's break-away
    state when the record has its final joints (``metadata["final_joints"]``, stored by
    :func:`pfc_rs.planner.plan`): a finger whose proximal link stopped is written as GraspIt!
    saves it (DOF value following the distal joint, the proximal joint in break-away at its
    own value, :func:`graspit_dof_state`), so GraspIt! rebuilds the distal joint where it
    closed instead of at DOF / 3. ``hand``: the ``pipeline.Hand`` of a non-Barrett grasp (its
    joint coupling). A ``<camera>`` looking down at the object is included unless
    ``camera=False``. Raises ``ValueError`` for a non-Barrett grasp unless
    ``allow_other_hands`` (DOFs then written as plain values unless ``hand`` is given).
    """
    text = world_xml(
        grasp,
        object_file,
        robot_file,
        state=state,
        object_pose_mm=object_pose_mm,
        allow_other_hands=allow_other_hands,
        camera=camera,
        hand=hand,
    )
    with open(os.fspath(path), "w", encoding="utf-8") as fh:
        fh.write(text)


# -- CGDB records ----------------------------------------------------------------------
_CGDB_KEYS = (
    "grasp_id",
    "hand_name",
    "grasp_pregrasp_joints",
    "grasp_grasp_joints",
    "grasp_pregrasp_position",
    "grasp_grasp_position",
    "grasp_epsilon_quality",
    "grasp_volume_quality",
    "grasp_contacts",
    "grasp_source_name",
    "grasp_energy",
    "grasp_pregrasp_clearance",
    "grasp_grasp_clearance",
    "scaled_model_id",
    "object_id",
)
_CGDB_REQUIRED = ("grasp_id", "hand_name", "grasp_pregrasp_joints", "grasp_pregrasp_position")


def _cgdb_array(v: Any, key: str, where: str) -> list[float]:
    if isinstance(v, str):
        s = v.strip().strip("{}[]()")
        items = [x for x in re.split(r"[\s,]+", s) if x]
        try:
            return [float(x) for x in items]
        except ValueError:
            raise ValueError(f"CGDB record{where}: field {key!r}: non-numeric entry in {v!r}") from None
    if isinstance(v, (Sequence, np.ndarray)) and not isinstance(v, (bytes, Mapping)):
        out = []
        for i, x in enumerate(v):
            if isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)):
                raise ValueError(f"CGDB record{where}: field {key!r}: entry {i} is not a number: {x!r}")
            out.append(float(x))
        return out
    raise ValueError(f"CGDB record{where}: field {key!r}: expected an array, got {type(v).__name__}")


def _cgdb_scalar(v: Any, key: str, where: str) -> float | None:
    if v is None or (isinstance(v, str) and v.strip() in ("", "NULL", "null", "None")):
        return None
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"CGDB record{where}: field {key!r}: not a number: {v!r}") from None
    if not math.isfinite(f):
        raise ValueError(f"CGDB record{where}: field {key!r}: must be finite, got {v!r}")
    return f


def _present(rec: Mapping[str, Any], k: str) -> bool:
    v = rec.get(k)
    return v is not None and not (isinstance(v, str) and v.strip() in ("", "NULL", "null"))


def cgdb_record_to_grasp(
    record: Mapping[str, Any],
    *,
    object_id: str | None = None,
    sql_arrays: bool = False,
    length_unit: str = "mm",
    allow_other_hands: bool = False,
    row: int | None = None,
) -> Grasp:
    """Convert one CGDB-style grasp record (dict; keys in the module docstring) to a Grasp.

    Positions and contacts are divided by 1000 (``length_unit="mm"``, the CGDB's unit;
    ``"m"`` leaves them); quaternions are renormalised (tolerance 1e-4, the table stores
    floats). ``sql_arrays=True`` drops the leading element of the joint and position
    arrays as GraspIt! does for raw SQL rows. The hand name must start with ``barrett``
    (any case) unless ``allow_other_hands``; the original is kept in
    ``metadata["cgdb_hand_name"]``. Raises ``ValueError`` naming the missing/malformed
    key and the grasp_id.
    """
    if not isinstance(record, Mapping):
        raise ValueError(f"CGDB record: expected a dict, got {type(record).__name__}")
    if length_unit not in ("mm", "m"):
        raise ValueError(f"length_unit must be 'mm' or 'm', got {length_unit!r}")
    div = _MM_PER_M if length_unit == "mm" else 1.0
    gid_raw = record.get("grasp_id")
    where = (
        f" (row {row}, grasp_id {gid_raw!r})"
        if row is not None
        else f" (grasp_id {gid_raw!r})"
        if gid_raw is not None
        else ""
    )
    for k in _CGDB_REQUIRED:
        if not _present(record, k):
            raise ValueError(f"CGDB record{where}: field {k!r} missing (required)")
    unknown = sorted(set(record) - set(_CGDB_KEYS))
    if unknown:
        raise ValueError(f"CGDB record{where}: unknown field(s) {unknown}; known: {list(_CGDB_KEYS)}")
    gid = gid_raw
    if isinstance(gid, float) and gid.is_integer():
        gid = int(gid)
    gid = str(gid).strip()
    hand_name = str(record["hand_name"]).strip()
    if hand_name.lower().startswith("barrett"):
        hand = BARRETT
    elif allow_other_hands:
        hand = hand_name.lower()
    else:
        raise ValueError(
            f"CGDB record{where}: field 'hand_name' is {hand_name!r}, not a Barrett "
            "hand (pass allow_other_hands=True, or --allow-other-hands to pfc import-graspit, "
            "to convert it anyway)"
        )

    def arr(k: str) -> list[float]:
        a = _cgdb_array(record[k], k, where)
        if sql_arrays and k != "grasp_contacts":
            if not a:
                raise ValueError(f"CGDB record{where}: field {k!r}: empty SQL array")
            a = a[1:]
        return a

    def pose(k: str) -> tuple[tuple[float, ...], tuple[float, ...]]:
        a = arr(k)
        if len(a) != 7:
            raise ValueError(
                f"CGDB record{where}: field {k!r}: expected 7 numbers [Tx, Ty, Tz, Qw, Qx, Qy, Qz], got {len(a)}"
            )
        q = _unit(a[3:], f"CGDB record{where}: field {k!r}")
        return tuple(x / div for x in a[:3]), tuple(float(x) for x in q)

    pre_t, pre_q = pose("grasp_pregrasp_position")
    kw: dict[str, Any] = {}
    if _present(record, "grasp_grasp_position"):
        kw["final_position_m"], kw["final_quaternion_wxyz"] = pose("grasp_grasp_position")
    if _present(record, "grasp_grasp_joints"):
        kw["final_dofs"] = tuple(arr("grasp_grasp_joints"))
    if _present(record, "grasp_contacts"):
        c = arr("grasp_contacts")
        if len(c) % 3:
            raise ValueError(
                f"CGDB record{where}: field 'grasp_contacts': {len(c)} numbers, "
                "not a multiple of 3 (flat x y z triples)"
            )
        kw["planned_contacts_m"] = tuple(tuple(x / div for x in c[i : i + 3]) for i in range(0, len(c), 3))
    for src, dst in (
        ("grasp_epsilon_quality", "planned_epsilon"),
        ("grasp_volume_quality", "volume"),
        ("grasp_energy", "energy"),
    ):
        v = _cgdb_scalar(record.get(src), src, where)
        if v is not None:
            kw[dst] = v
    meta: dict[str, Any] = {"cgdb_hand_name": hand_name}
    for k in ("grasp_pregrasp_clearance", "grasp_grasp_clearance"):
        v = _cgdb_scalar(record.get(k), k, where)
        if v is not None:
            meta["cgdb_" + k[len("grasp_") :]] = v
    oid = object_id
    if oid is None:
        for k in ("object_id", "scaled_model_id"):
            if _present(record, k):
                v = record[k]
                oid = str(int(v)) if isinstance(v, float) and v.is_integer() else str(v).strip()
                break
    if oid is None:
        raise ValueError(
            f"CGDB record{where}: no object: give 'scaled_model_id' / "
            "'object_id' in the record or the object_id argument"
        )
    src = record.get("grasp_source_name")
    return Grasp(
        grasp_id=gid,
        object_id=oid,
        hand=hand,
        pregrasp_position_m=pre_t,
        pregrasp_quaternion_wxyz=pre_q,
        pregrasp_dofs=tuple(arr("grasp_pregrasp_joints")),
        source=str(src).strip() if _present(record, "grasp_source_name") else "cgdb",
        metadata=meta,
        **kw,
    )


def grasp_to_cgdb_record(grasp: Grasp, hand_name: str = "BARRETT") -> dict[str, Any]:
    """The inverse of :func:`cgdb_record_to_grasp` (mm, clean arrays, lists of floats)."""

    def pose(t, q):
        return [x * _MM_PER_M for x in t] + list(q)

    rec: dict[str, Any] = {
        "grasp_id": grasp.grasp_id,
        "object_id": grasp.object_id,
        "hand_name": grasp.metadata.get("cgdb_hand_name", hand_name),
        "grasp_pregrasp_joints": list(grasp.pregrasp_dofs),
        "grasp_pregrasp_position": pose(grasp.pregrasp_position_m, grasp.pregrasp_quaternion_wxyz),
        "grasp_source_name": grasp.source,
    }
    if grasp.final_dofs is not None:
        rec["grasp_grasp_joints"] = list(grasp.final_dofs)
    if grasp.final_position_m is not None:
        rec["grasp_grasp_position"] = pose(grasp.final_position_m, grasp.final_quaternion_wxyz)
    if grasp.planned_contacts_m is not None:
        rec["grasp_contacts"] = [x * _MM_PER_M for p in grasp.planned_contacts_m for x in p]
    for src, dst in (
        ("planned_epsilon", "grasp_epsilon_quality"),
        ("volume", "grasp_volume_quality"),
        ("energy", "grasp_energy"),
    ):
        if getattr(grasp, src) is not None:
            rec[dst] = getattr(grasp, src)
    for k in ("pregrasp_clearance", "grasp_clearance"):
        if "cgdb_" + k in grasp.metadata:
            rec["grasp_" + k] = grasp.metadata["cgdb_" + k]
    return rec


def read_cgdb_csv(path: str | os.PathLike, **kwargs: Any) -> list[Grasp]:
    """Read CGDB records from a CSV file whose header uses the CGDB column names.

    Array cells may be ``{a,b,c}`` (PostgreSQL), ``[a, b, c]`` or space-separated; empty
    cells mean absent. ``kwargs`` go to :func:`cgdb_record_to_grasp`. Errors name the row.
    """
    p = os.fspath(path)
    out = []
    try:
        with open(p, newline="", encoding="utf-8") as fh:
            for i, rec in enumerate(csv.DictReader(fh)):
                rec = {k.strip(): v for k, v in rec.items() if k is not None and v not in (None, "")}
                out.append(cgdb_record_to_grasp(rec, row=i, **kwargs))
    except (UnicodeDecodeError, csv.Error) as e:
        raise ValueError(f"{p}: not a UTF-8 CSV file ({e})") from None
    return out
