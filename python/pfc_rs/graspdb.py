"""A preplanned-grasp database: the record, its schema, JSON and Parquet I/O.

The record is modelled on the Columbia Grasp Database (CGDB) grasp row that the paper
(Weisz & Allen, ICRA 2012, Sec. III) drew its grasps from, restated in this project's
units: metres, radians, unit quaternions ``(w, x, y, z)``, every pose the hand (palm)
pose **in the object frame**. GraspIt!/CGDB inputs in millimetres are converted by
:mod:`pfc_rs.graspit_io`.

Schema, version 1 (``SCHEMA_VERSION``)
--------------------------------------
=========================  ======================  ========  ===================================
field                      type                    required  meaning
=========================  ======================  ========  ===================================
grasp_id                   str (non-empty)         yes       unique within a database
object_id                  str (non-empty)         yes       the object (mesh) the grasp is for
hand                       str (non-empty)         yes       hand model, e.g. ``barrett_bh8_280``
pregrasp_position_m        3 floats, m             yes       palm origin, object frame
pregrasp_quaternion_wxyz   4 floats, unit          yes       palm orientation, object frame
pregrasp_dofs              >= 1 floats, rad        yes       Barrett: [spread, f1, f2, f3]
source                     str                     no ("")   planner / file the grasp came from
final_dofs                 floats, rad             no        DOFs after closing (same length)
final_position_m           3 floats, m             no        palm after approach; with quaternion
final_quaternion_wxyz      4 floats, unit          no        both or neither of the two
planned_contacts_m         list of 3-float, m      no        contact points, object frame
planned_contact_links      list of int             no        link index per contact (same length)
planned_epsilon            float                   no        planner's epsilon (-1: not FC)
volume                     float                   no        planner's GWS volume quality
energy                     float                   no        planner's search energy
metadata                   JSON object             no ({})   free form (str keys, JSON values)
=========================  ======================  ========  ===================================

Every number must be finite. For the hand ``barrett_bh8_280`` the DOF lists have exactly
4 entries. Quaternions: a norm within ``QUAT_TOL`` (1e-6) of 1 is accepted and, if it
differs from 1 by more than 1e-12, silently renormalised (so a stored grasp is already
unit and re-reading it never changes a bit); a norm further from 1 is an error. The sign
of a quaternion is kept as given (q and -q are the same rotation).

Files
-----
* JSON (one grasp): an object with ``"schema_version": 1`` and the fields above
  (``null`` or absent for missing optional fields). :func:`grasp_to_json`,
  :func:`grasp_from_json`.
* Parquet (a database): one row per grasp, one column per field (``metadata`` as a JSON
  string column ``metadata_json``), plus a ``schema_version`` column; the version is also
  in the file's key-value metadata under ``pfc_rs.graspdb.schema_version``.
  :func:`write_database`, :func:`read_database`, :func:`read_database_frame`.

Reading validates everything; problems raise ``ValueError`` naming the field and the row
/ grasp_id. Only numpy, polars and the standard library are used.

Object identity
---------------
``pfc plan`` stores in every record's metadata, under ``object_fingerprint``
(:data:`OBJECT_FINGERPRINT_KEY`), the fingerprint of the object as planned
(:func:`pfc_rs.objects.fingerprint`: content hash of the repaired mesh in metres, units /
scale as given, bounding box, CoG, torque radius, up axis), and ``units``. Commands that
load the mesh again compare it (:func:`object_fingerprints`); records without one (older
databases, imports) still work, with a warning. A replayed grasp reproduces its stored
epsilon when :func:`replay_matches`.

Support plane
-------------
A grasp planned on a table (``plan(..., support_plane=...)``, ``pfc plan --table``)
records it in its metadata under ``support_plane`` (:data:`SUPPORT_PLANE_KEY`):
``{"up": [x, y, z], "offset_m": h}``, the table being the plane ``up . x = h`` of the object
frame (``up`` unit, through the object's lowest vertex), the object resting on it. The
pose-error grid (:func:`pfc_rs.grid.evaluate`), the replay (:func:`pfc_rs.planner.replay`)
and the lift test (:mod:`pfc_rs.lift`) put the same table under the object
(:func:`support_plane`).
"""

from __future__ import annotations

import dataclasses
import inspect
import json
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
import polars as pl

# What reading a damaged Parquet file can raise: polars' own errors, OSError, and on some
# corrupt footers a Rust panic, which reaches Python as pyo3's PanicException (a
# BaseException, so `except Exception` misses it).
PARQUET_READ_ERRORS = (Exception, pl.exceptions.PanicException)

# A child process reads the file first: on some corrupt files polars (2.2) does not raise but
# ends the process (a corrupt page header's size makes it allocate 2^61 bytes; a reader thread
# panics outside Python), which no `except` can catch.
_PARQUET_PROBE = "import sys, polars as pl; pl.read_parquet_metadata(sys.argv[1]); pl.read_parquet(sys.argv[1])"
PARQUET_PROBE_TIMEOUT_S = 300.0


def parquet_crash(path: str | os.PathLike) -> str | None:
    """Why reading this Parquet file would end the process (``None``: it would not).

    Reads it in a child process (~0.2 s): polars raises on most damaged files, which callers
    catch, but on some it aborts, or hangs. Errors the child raises are left to the caller's
    own read, which raises them again.
    """
    import subprocess
    import sys

    try:
        r = subprocess.run(
            [sys.executable, "-c", _PARQUET_PROBE, os.fspath(path)],
            capture_output=True,
            timeout=PARQUET_PROBE_TIMEOUT_S,
        )
    except subprocess.TimeoutExpired:
        return f"the Parquet reader did not finish within {PARQUET_PROBE_TIMEOUT_S:g} s"
    if 0 <= r.returncode < 128:
        return None
    err = r.stderr.decode(errors="replace")
    if "memory allocation" in err:
        detail = "memory allocation failed"
    else:  # the last message line, not a backtrace frame
        detail = next((ln for ln in reversed(err.splitlines()) if ln and not ln.startswith(" ")), "")[:200]
    return f"the Parquet reader crashed on it (corrupt file: {detail})"


__all__ = [
    "SCHEMA_VERSION",
    "BARRETT",
    "QUAT_TOL",
    "FIELDS",
    "Grasp",
    "grasp_to_json",
    "grasp_from_json",
    "write_database",
    "read_database",
    "read_database_frame",
    "database_schema",
    "OBJECT_FINGERPRINT_KEY",
    "REPLAY_EPSILON_TOL",
    "with_object_fingerprint",
    "object_fingerprints",
    "replay_matches",
    "HAND_SHA256_KEY",
    "hand_mismatch",
]

#: Version of the record layout; bump on any incompatible change.
SCHEMA_VERSION = 1
#: Hand name of the paper's hand (the built-in Barrett BH8-280 model).
BARRETT = "barrett_bh8_280"
#: Accepted deviation of a quaternion's norm from 1 before it is an error.
QUAT_TOL = 1e-6
# Below this deviation a quaternion is kept bit-for-bit (renormalising is not idempotent).
_QUAT_KEEP = 1e-12
_BARRETT_NDOF = 4
_KV_KEY = "pfc_rs.graspdb.schema_version"
#: Metadata key of the SHA-256 of the hand model a grasp was planned with
#: (:func:`pfc_rs.hands.hand_sha256`); with the ``hand`` name it ties a record to its hand.
HAND_SHA256_KEY = "hand_sha256"
#: Metadata key of the support plane (table) a grasp was planned on (see the module doc).
SUPPORT_PLANE_KEY = "support_plane"
#: Metadata key of the fingerprint of the object a grasp was planned on.
OBJECT_FINGERPRINT_KEY = "object_fingerprint"
#: A replay reproduces a stored epsilon when ``|replay - stored| <= REPLAY_EPSILON_TOL *
#: max(1, |stored|)``. The planner's records replay bit for bit; the slack only absorbs
#: rounding of other builds. GraspIt!/CGDB epsilons (another simulator) do not replay.
REPLAY_EPSILON_TOL = 1e-9
_META_COL = "metadata_json"

#: Field names in schema order (the ``metadata`` field is ``metadata_json`` in Parquet).
FIELDS = (
    "grasp_id",
    "object_id",
    "hand",
    "pregrasp_position_m",
    "pregrasp_quaternion_wxyz",
    "pregrasp_dofs",
    "source",
    "final_dofs",
    "final_position_m",
    "final_quaternion_wxyz",
    "planned_contacts_m",
    "planned_contact_links",
    "planned_epsilon",
    "volume",
    "energy",
    "metadata",
)
_REQUIRED = ("grasp_id", "object_id", "hand", "pregrasp_position_m", "pregrasp_quaternion_wxyz", "pregrasp_dofs")


def support_plane(grasp: Grasp) -> tuple[np.ndarray, float] | None:
    """The table a grasp was planned on: ``(up (3,) unit, offset_m)`` from its metadata
    (:data:`SUPPORT_PLANE_KEY`), or None when it was planned without one. Raises ValueError
    for a malformed entry."""
    d = grasp.metadata.get(SUPPORT_PLANE_KEY) if hasattr(grasp, "metadata") else None
    if d is None:
        return None
    try:
        up = np.asarray(d["up"], dtype=np.float64).reshape(3)
        off = float(d["offset_m"])
    except (KeyError, TypeError, ValueError):
        raise ValueError(
            f"grasp {grasp.grasp_id!r}: metadata[{SUPPORT_PLANE_KEY!r}] must be "
            f'{{"up": [x, y, z], "offset_m": h}}, got {d!r}'
        ) from None
    n = float(np.linalg.norm(up))
    if not (np.isfinite(up).all() and math.isfinite(off) and abs(n - 1.0) < 1e-9):
        raise ValueError(
            f"grasp {grasp.grasp_id!r}: metadata[{SUPPORT_PLANE_KEY!r}] needs a unit up and a finite "
            f"offset_m, got {d!r}"
        )
    return up, off


def common_support_plane(grasps: Iterable[Grasp], up=None) -> np.ndarray | None:
    """The table normal shared by ``grasps`` (None when none of them records one); a
    ValueError when some record one and others not, when they differ, or when it is not
    ``up`` (the object's resting normal, when given): one object rests one way on one table."""
    planes = [(g.grasp_id, support_plane(g)) for g in grasps]
    have = [(gid, p) for gid, p in planes if p is not None]
    if not have:
        return None
    if len(have) != len(planes):
        without = next(gid for gid, p in planes if p is None)
        raise ValueError(
            f"grasps {have[0][0]!r} and {without!r} of one object were planned with and without a table: "
            "evaluate them separately"
        )
    u0 = have[0][1][0]
    for gid, (u, _) in have[1:]:
        if not np.allclose(u, u0, rtol=0, atol=1e-9):
            raise ValueError(
                f"grasps {have[0][0]!r} and {gid!r} of one object were planned on different tables "
                f"(up {u0.tolist()} and {u.tolist()})"
            )
    if up is not None:
        w = np.asarray(up, dtype=np.float64).reshape(3)
        w = w / np.linalg.norm(w)
        if not np.allclose(w, u0, rtol=0, atol=1e-9):
            raise ValueError(
                f"grasp {have[0][0]!r} was planned on a table with up {u0.tolist()}, but the object rests "
                f"with up {w.tolist()} here (give the same --up as when planning)"
            )
    return u0


def hand_mismatch(grasp: Grasp, hand) -> str | None:
    """Why ``grasp`` was not planned with ``hand`` (a ``pipeline.Hand``), or None: its
    ``hand`` name differs from the hand's record name, or its stored hand SHA-256 differs
    from the hand model's. Records without a hash (older databases, imports) are checked by
    name only."""
    if grasp.hand != hand.record_name:
        return (
            f"grasp {grasp.grasp_id!r} was planned with hand {grasp.hand!r}, not {hand.record_name!r} "
            "(give its hand file with --hand / hand=)"
        )
    sha = grasp.metadata.get(HAND_SHA256_KEY)
    if sha is not None and sha != hand.sha256:
        return (
            f"grasp {grasp.grasp_id!r} was planned with another model of hand {grasp.hand!r} "
            f"(SHA-256 {str(sha)[:12]}..., this one {hand.sha256[:12]}...)"
        )
    return None


def _where(grasp_id: Any = None, row: int | None = None) -> str:
    parts = []
    if row is not None:
        parts.append(f"row {row}")
    if grasp_id not in (None, ""):
        parts.append(f"grasp_id {grasp_id!r}")
    return f" ({', '.join(parts)})" if parts else ""


def _err(field: str, msg: str, where: str) -> ValueError:
    return ValueError(f"grasp field {field!r}{where}: {msg}")


def _float(v: Any, field: str, where: str, label: str = "") -> float:
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise _err(field, f"{label}expected a number, got {type(v).__name__} {v!r}", where)
    f = float(v)
    if not math.isfinite(f):
        raise _err(field, f"{label}must be finite, got {f!r}", where)
    return f


def _floats(
    v: Any, field: str, where: str, n: int | None = None, min_len: int = 0, label: str = ""
) -> tuple[float, ...]:
    if isinstance(v, (str, bytes, Mapping)) or not isinstance(v, (Sequence, np.ndarray)):
        raise _err(field, f"{label}expected a list of numbers, got {type(v).__name__}", where)
    arr = list(v)
    if n is not None and len(arr) != n:
        raise _err(field, f"{label}expected {n} numbers, got {len(arr)}", where)
    if len(arr) < min_len:
        raise _err(field, f"{label}expected at least {min_len} numbers, got {len(arr)}", where)
    return tuple(_float(x, field, where, f"{label}entry {i}: ") for i, x in enumerate(arr))


def _quat(v: Any, field: str, where: str) -> tuple[float, float, float, float]:
    q = _floats(v, field, where, n=4)
    norm = math.sqrt(sum(x * x for x in q))
    dev = abs(norm - 1.0)
    if dev > QUAT_TOL:
        raise _err(field, f"not a unit quaternion (norm {norm!r}, tolerance {QUAT_TOL})", where)
    if dev > _QUAT_KEEP:
        q = tuple(x / norm for x in q)
    return q  # type: ignore[return-value]


def _str(v: Any, field: str, where: str, allow_empty: bool = False) -> str:
    if not isinstance(v, str):
        raise _err(field, f"expected a string, got {type(v).__name__} {v!r}", where)
    if not allow_empty and not v:
        raise _err(field, "must not be empty", where)
    return v


@dataclasses.dataclass(eq=True)
class Grasp:
    """One preplanned grasp (schema version 1; see the module docstring for every field).

    Poses are the palm pose in the object frame: positions in metres, unit quaternions
    ``(w, x, y, z)``; DOFs in radians (Barrett: ``[spread, f1, f2, f3]``). The constructor
    validates and normalises (lists become tuples, numbers floats, near-unit quaternions
    are renormalised) and raises ``ValueError`` naming the field on bad input. Equality is
    exact, field by field.
    """

    grasp_id: str
    object_id: str
    hand: str
    pregrasp_position_m: tuple[float, float, float]
    pregrasp_quaternion_wxyz: tuple[float, float, float, float]
    pregrasp_dofs: tuple[float, ...]
    source: str = ""
    final_dofs: tuple[float, ...] | None = None
    final_position_m: tuple[float, float, float] | None = None
    final_quaternion_wxyz: tuple[float, float, float, float] | None = None
    planned_contacts_m: tuple[tuple[float, float, float], ...] | None = None
    planned_contact_links: tuple[int, ...] | None = None
    planned_epsilon: float | None = None
    volume: float | None = None
    energy: float | None = None
    metadata: dict[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        self.validate()

    def validate(self, row: int | None = None) -> Grasp:
        """Check and normalise every field in place; return self.

        ``row`` only labels error messages (the Parquet row being read).
        Raises ``ValueError`` naming the field, the row and the grasp_id.
        """
        gid = self.grasp_id if isinstance(self.grasp_id, str) else None
        w = _where(gid, row)
        self.grasp_id = _str(self.grasp_id, "grasp_id", w)
        self.object_id = _str(self.object_id, "object_id", w)
        self.hand = _str(self.hand, "hand", w)
        self.source = _str(self.source, "source", w, allow_empty=True)
        self.pregrasp_position_m = _floats(self.pregrasp_position_m, "pregrasp_position_m", w, n=3)
        self.pregrasp_quaternion_wxyz = _quat(self.pregrasp_quaternion_wxyz, "pregrasp_quaternion_wxyz", w)
        ndof = _BARRETT_NDOF if self.hand == BARRETT else None
        self.pregrasp_dofs = _floats(self.pregrasp_dofs, "pregrasp_dofs", w, n=ndof, min_len=1)
        if self.final_dofs is not None:
            self.final_dofs = _floats(self.final_dofs, "final_dofs", w, n=len(self.pregrasp_dofs))
        if (self.final_position_m is None) != (self.final_quaternion_wxyz is None):
            raise _err(
                "final_position_m" if self.final_position_m is None else "final_quaternion_wxyz",
                "final_position_m and final_quaternion_wxyz must be given together",
                w,
            )
        if self.final_position_m is not None:
            self.final_position_m = _floats(self.final_position_m, "final_position_m", w, n=3)
            self.final_quaternion_wxyz = _quat(self.final_quaternion_wxyz, "final_quaternion_wxyz", w)
        if self.planned_contacts_m is not None:
            c = self.planned_contacts_m
            if isinstance(c, np.ndarray):
                c = c.tolist()
            if isinstance(c, (str, bytes, Mapping)) or not isinstance(c, Sequence):
                raise _err("planned_contacts_m", "expected a list of [x, y, z] points", w)
            self.planned_contacts_m = tuple(
                _floats(p, "planned_contacts_m", w, n=3, label=f"contact {i}: ") for i, p in enumerate(c)
            )
        if self.planned_contact_links is not None:
            links = self.planned_contact_links
            if isinstance(links, (str, bytes, Mapping)) or not isinstance(links, (Sequence, np.ndarray)):
                raise _err("planned_contact_links", "expected a list of integers", w)
            out = []
            for i, k in enumerate(links):
                if isinstance(k, (bool, np.bool_)) or not isinstance(k, (int, np.integer)):
                    raise _err("planned_contact_links", f"entry {i}: expected an integer, got {k!r}", w)
                out.append(int(k))
            self.planned_contact_links = tuple(out)
            nc = None if self.planned_contacts_m is None else len(self.planned_contacts_m)
            if nc != len(out):
                raise _err(
                    "planned_contact_links",
                    f"needs planned_contacts_m of the same length ({len(out)} links, {nc} contacts)",
                    w,
                )
        for f in ("planned_epsilon", "volume", "energy"):
            v = getattr(self, f)
            if v is not None:
                setattr(self, f, _float(v, f, w))
        if self.metadata is None:
            self.metadata = {}
        if not isinstance(self.metadata, Mapping):
            raise _err("metadata", f"expected a JSON object (dict), got {type(self.metadata).__name__}", w)
        if any(not isinstance(k, str) for k in self.metadata):
            raise _err("metadata", "keys must be strings", w)
        try:
            # Canonical JSON form (tuples become lists), so a round trip compares equal.
            self.metadata = json.loads(json.dumps(dict(self.metadata), allow_nan=False))
        except (TypeError, ValueError) as e:
            raise _err("metadata", f"not JSON-serialisable: {e}", w) from None
        return self

    # -- the one grasp every call takes ------------------------------------------------
    @classmethod
    def from_pose(
        cls,
        pose: Any = None,
        dofs: Any = (0.0, 0.0, 0.0, 0.0),
        *,
        position_m: Any = None,
        quaternion_wxyz: Any = None,
        hand: Any = BARRETT,
        grasp_id: str = "grasp",
        object_id: str = "object",
        final_dofs: Any = None,
        contacts_m: Any = None,
        contact_links: Any = None,
        **fields: Any,
    ) -> Grasp:
        """A grasp from a pre-grasp palm pose: ``pose`` (4x4, object frame, metres) or
        ``position_m`` (3,) + ``quaternion_wxyz`` (4,); ``dofs`` the pre-grasp DOFs (radians);
        ``hand`` a hand's record name or a :class:`pfc_rs.pipeline.Hand` (its
        ``record_name``); ``contacts_m`` (k, 3) / ``contact_links`` (k,) the planned contacts
        when known; any other record field by name (``planned_epsilon=...``)."""
        if pose is not None:
            if position_m is not None or quaternion_wxyz is not None:
                raise ValueError("give pose (4x4) or position_m + quaternion_wxyz, not both")
            m = np.asarray(pose, dtype=np.float64)
            if m.shape != (4, 4) or not np.isfinite(m).all() or not np.array_equal(m[3], [0.0, 0.0, 0.0, 1.0]):
                raise ValueError(
                    f"pose must be a finite 4x4 homogeneous matrix (last row 0 0 0 1), got shape {m.shape}"
                )
            from pfc_rs.pipeline import quaternion_wxyz as rotation_quaternion

            try:
                quaternion_wxyz = rotation_quaternion(m[:3, :3])
            except ValueError as e:
                raise ValueError(f"pose: {e}") from None
            position_m = m[:3, 3]
        elif position_m is None or quaternion_wxyz is None:
            raise ValueError("a grasp needs pose (4x4) or position_m (3,) + quaternion_wxyz (w, x, y, z)")

        def listed(v: Any) -> Any:  # arrays as nested lists, shapes kept: validation names a wrong one
            return None if v is None else (v.tolist() if isinstance(v, np.ndarray) else v)

        if contacts_m is not None and np.size(contacts_m) == 0 and contact_links is None:
            contacts_m = None
        return cls(
            grasp_id=grasp_id,
            object_id=object_id,
            hand=hand if isinstance(hand, str) else hand.record_name,
            pregrasp_position_m=listed(position_m),
            pregrasp_quaternion_wxyz=listed(quaternion_wxyz),
            pregrasp_dofs=listed(dofs),
            final_dofs=listed(final_dofs),
            planned_contacts_m=listed(contacts_m),
            planned_contact_links=listed(contact_links),
            **fields,
        )

    @property
    def pregrasp_pose(self) -> np.ndarray:
        """The pre-grasp palm pose, 4x4 (object frame, metres)."""
        from pfc_rs.pipeline import pose_matrix

        return pose_matrix(self.pregrasp_position_m, self.pregrasp_quaternion_wxyz)

    def to_core(self) -> dict[str, Any]:
        """The grasp as the Rust core reads it (every binding takes this one dict)."""
        d: dict[str, Any] = {
            "position_m": list(self.pregrasp_position_m),
            "quaternion_wxyz": list(self.pregrasp_quaternion_wxyz),
            "pregrasp_dofs": list(self.pregrasp_dofs),
        }
        if self.final_dofs is not None:
            d["final_dofs"] = list(self.final_dofs)
        if self.planned_contacts_m:
            d["contact_points_m"] = [list(p) for p in self.planned_contacts_m]
            if self.planned_contact_links is not None:
                d["contact_links"] = list(self.planned_contact_links)
        return d

    def replace(self, **fields: Any) -> Grasp:
        """A validated copy with some fields changed."""
        return dataclasses.replace(self, **fields)

    # -- conversions -------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Plain-Python dict of every field (lists for sequences, ``None`` for missing)."""

        def lst(v):
            return None if v is None else list(v)

        return {
            "grasp_id": self.grasp_id,
            "object_id": self.object_id,
            "hand": self.hand,
            "pregrasp_position_m": list(self.pregrasp_position_m),
            "pregrasp_quaternion_wxyz": list(self.pregrasp_quaternion_wxyz),
            "pregrasp_dofs": list(self.pregrasp_dofs),
            "source": self.source,
            "final_dofs": lst(self.final_dofs),
            "final_position_m": lst(self.final_position_m),
            "final_quaternion_wxyz": lst(self.final_quaternion_wxyz),
            "planned_contacts_m": None
            if self.planned_contacts_m is None
            else [list(p) for p in self.planned_contacts_m],
            "planned_contact_links": lst(self.planned_contact_links),
            "planned_epsilon": self.planned_epsilon,
            "volume": self.volume,
            "energy": self.energy,
            "metadata": json.loads(json.dumps(self.metadata)),
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], row: int | None = None) -> Grasp:
        """Build from a dict with the schema's keys; missing optional keys mean absent.

        Unknown keys are an error (a misspelt optional field would otherwise vanish), except
        ``schema_version`` which is checked. Raises ``ValueError`` naming the field.
        """
        if not isinstance(d, Mapping):
            raise ValueError(f"grasp record{_where(None, row)}: expected a dict, got {type(d).__name__}")
        gid = d.get("grasp_id")
        w = _where(gid if isinstance(gid, str) else None, row)
        if "schema_version" in d:
            _check_version(d["schema_version"], f"grasp record{w}")
        unknown = sorted(set(d) - set(FIELDS) - {"schema_version"})
        if unknown:
            raise ValueError(
                f"grasp record{w}: unknown field(s) {unknown}; schema v{SCHEMA_VERSION} fields are {list(FIELDS)}"
            )
        for f in _REQUIRED:
            if d.get(f) is None:
                raise _err(f, "missing (required)", w)
        kw = {f: d[f] for f in FIELDS if f in d}
        if kw.get("source") is None:
            kw["source"] = ""
        if kw.get("metadata") is None:
            kw["metadata"] = {}
        g = cls.__new__(cls)  # skip __init__ so validation can report the row
        for f in dataclasses.fields(cls):
            if f.name in kw:
                setattr(g, f.name, kw[f.name])
            elif f.default is not dataclasses.MISSING:
                setattr(g, f.name, f.default)
            else:
                setattr(g, f.name, f.default_factory())  # type: ignore[misc]
        return g.validate(row=row)


def _check_version(v: Any, what: str) -> None:
    try:
        iv = int(v)
    except (TypeError, ValueError):
        raise ValueError(f"{what}: schema_version {v!r} is not an integer") from None
    if iv != SCHEMA_VERSION:
        raise ValueError(f"{what}: schema_version {iv} is not supported (this pfc_rs reads version {SCHEMA_VERSION})")


# -- JSON -------------------------------------------------------------------------------
def grasp_to_json(grasp: Grasp, indent: int | None = 2) -> str:
    """One grasp as a JSON text: ``{"schema_version": 1, <fields>}``.

    Floats are written with Python's shortest round-trip repr, so
    ``grasp_from_json(grasp_to_json(g)) == g`` exactly.
    """
    d = {"schema_version": SCHEMA_VERSION, **grasp.to_dict()}
    return json.dumps(d, indent=indent, allow_nan=False)


def grasp_from_json(text: str | bytes) -> Grasp:
    """Parse and validate one grasp written by :func:`grasp_to_json`.

    ``schema_version`` is required. Raises ``ValueError`` on invalid JSON, a wrong
    version, an unknown / missing / malformed field (named in the message).
    """
    try:
        d = json.loads(text)
    except json.JSONDecodeError as e:
        raise ValueError(f"not a valid grasp JSON: {e}") from None
    if not isinstance(d, dict):
        raise ValueError(f"not a valid grasp JSON: top level is {type(d).__name__}, not an object")
    if "schema_version" not in d:
        raise ValueError("grasp JSON: field 'schema_version' missing (required)")
    return Grasp.from_dict(d)


# -- Parquet ----------------------------------------------------------------------------
def database_schema() -> dict[str, pl.DataType]:
    """The Parquet column layout (name -> polars dtype), in file order."""
    f64, lf = pl.Float64, pl.List(pl.Float64)
    return {
        "schema_version": pl.Int32,
        "grasp_id": pl.String,
        "object_id": pl.String,
        "hand": pl.String,
        "pregrasp_position_m": lf,
        "pregrasp_quaternion_wxyz": lf,
        "pregrasp_dofs": lf,
        "source": pl.String,
        "final_dofs": lf,
        "final_position_m": lf,
        "final_quaternion_wxyz": lf,
        "planned_contacts_m": pl.List(pl.List(pl.Float64)),
        "planned_contact_links": pl.List(pl.Int64),
        "planned_epsilon": f64,
        "volume": f64,
        "energy": f64,
        _META_COL: pl.String,
    }


def _rows_to_frame(grasps: Sequence[Grasp]) -> pl.DataFrame:
    cols: dict[str, list] = {k: [] for k in database_schema()}
    for g in grasps:
        d = g.to_dict()
        cols["schema_version"].append(SCHEMA_VERSION)
        for k in FIELDS:
            if k == "metadata":
                cols[_META_COL].append(json.dumps(d["metadata"], sort_keys=True))
            else:
                cols[k].append(d[k])
    return pl.DataFrame(cols, schema=database_schema())


def write_database(path: str | os.PathLike, grasps: Iterable[Grasp]) -> None:
    """Write grasps to a Parquet grasp database (schema version 1; see module docs).

    Every grasp is re-validated; grasp_ids must be unique. Floats are stored as float64,
    so :func:`read_database` returns grasps equal to the input. Raises ``ValueError`` on
    an invalid grasp or a duplicate grasp_id.
    """
    gs = list(grasps)
    seen: dict[str, int] = {}
    for i, g in enumerate(gs):
        if not isinstance(g, Grasp):
            raise ValueError(f"write_database: item {i} is {type(g).__name__}, not a Grasp")
        g.validate(row=i)
        if g.grasp_id in seen:
            raise ValueError(f"write_database: duplicate grasp_id {g.grasp_id!r} (rows {seen[g.grasp_id]} and {i})")
        seen[g.grasp_id] = i
    df = _rows_to_frame(gs)
    kw: dict[str, Any] = {}
    if "metadata" in inspect.signature(pl.DataFrame.write_parquet).parameters:
        kw["metadata"] = {_KV_KEY: str(SCHEMA_VERSION)}
    df.write_parquet(os.fspath(path), **kw)


def read_database_frame(path: str | os.PathLike) -> pl.DataFrame:
    """Read a grasp database as a polars DataFrame (columns of :func:`database_schema`).

    Checks that the file is Parquet, the schema version is supported and every column is
    present with the right type; row contents are checked by :func:`read_database`.
    Raises ``ValueError("not a valid grasp database: ...")`` for a missing, truncated or
    non-Parquet file, or one the Parquet reader crashes on (it is read once in a child process
    first, see :func:`parquet_crash`), and ``ValueError`` naming the column for a wrong layout.
    """
    p = os.fspath(path)
    try:
        with open(p, "rb") as fh:
            head = fh.read(4)
            fh.seek(0, os.SEEK_END)
            size = fh.tell()
            fh.seek(max(0, size - 4))
            tail = fh.read(4)
    except OSError as e:
        raise ValueError(f"not a valid grasp database: {p}: {e.strerror or e}") from None
    if size < 12 or head != b"PAR1" or tail != b"PAR1":
        why = (
            "empty file"
            if size == 0
            else "no Parquet header (not a Parquet file)"
            if head != b"PAR1"
            else "no Parquet footer (truncated file?)"
        )
        raise ValueError(f"not a valid grasp database: {p}: {why}")
    crash = parquet_crash(p)
    if crash is not None:
        raise ValueError(f"not a valid grasp database: {p}: {crash}")
    try:
        kv = pl.read_parquet_metadata(p) if hasattr(pl, "read_parquet_metadata") else {}
        df = pl.read_parquet(p)
    except PARQUET_READ_ERRORS as e:
        raise ValueError(f"not a valid grasp database: {p}: {type(e).__name__}: {e}") from None
    if _KV_KEY in kv:
        _check_version(kv[_KV_KEY], f"grasp database {p}")
    schema = database_schema()
    for name, dtype in schema.items():
        if name not in df.columns:
            raise ValueError(f"grasp database {p}: column {name!r} missing")
        if df.schema[name] != dtype:
            raise ValueError(f"grasp database {p}: column {name!r} has type {df.schema[name]}, expected {dtype}")
    extra = [c for c in df.columns if c not in schema]
    if extra:
        raise ValueError(f"grasp database {p}: unknown column(s) {extra}")
    versions = df["schema_version"].unique().to_list()
    for v in versions:
        if v is None:
            raise ValueError(f"grasp database {p}: column 'schema_version' has nulls")
        _check_version(v, f"grasp database {p}")
    return df.select(list(schema))


def read_database(path: str | os.PathLike) -> list[Grasp]:
    """Read and fully validate a Parquet grasp database; grasps in file order.

    Raises ``ValueError`` as :func:`read_database_frame`, and for a bad row with the
    field, row number and grasp_id in the message, or a duplicate grasp_id.
    """
    return frame_to_grasps(read_database_frame(path), f"grasp database {os.fspath(path)}")


def frame_to_grasps(df: pl.DataFrame, what: str = "grasp database") -> list[Grasp]:
    """The records of a grasp-database frame (:func:`read_database_frame`, or one built from
    :func:`database_schema`), validated row by row; a duplicate grasp_id is an error."""
    out: list[Grasp] = []
    seen: dict[str, int] = {}
    for i, r in enumerate(df.iter_rows(named=True)):
        r = dict(r)
        r.pop("schema_version", None)
        meta = r.pop(_META_COL, None)
        if meta is None:
            r["metadata"] = {}
        elif isinstance(meta, Mapping):
            r["metadata"] = meta
        else:
            try:
                r["metadata"] = json.loads(meta)
            except json.JSONDecodeError as e:
                raise _err(
                    "metadata", f"column {_META_COL!r} is not valid JSON: {e}", _where(r.get("grasp_id"), i)
                ) from None
        g = Grasp.from_dict(r, row=i)
        if g.grasp_id in seen:
            raise ValueError(f"{what}: duplicate grasp_id {g.grasp_id!r} (rows {seen[g.grasp_id]} and {i})")
        seen[g.grasp_id] = i
        out.append(g)
    return out


# -- object identity ----------------------------------------------------------------------
def with_object_fingerprint(grasps: Iterable[Grasp], fingerprints: Mapping[str, Mapping]) -> list[Grasp]:
    """Copies of ``grasps`` whose metadata holds the fingerprint of their object
    (``fingerprints[object_id]``, see :func:`pfc_rs.objects.fingerprint`) and its ``units``;
    grasps of other objects unchanged."""
    out = []
    for g in grasps:
        fp = fingerprints.get(g.object_id)
        if fp is None:
            out.append(g)
            continue
        meta = dict(g.metadata, **{OBJECT_FINGERPRINT_KEY: dict(fp)})
        if fp.get("units"):
            meta["units"] = fp["units"]
        out.append(dataclasses.replace(g, metadata=meta))
    return out


def object_fingerprints(grasps: Iterable[Grasp]) -> dict[str, dict | None]:
    """The stored fingerprint of each object id (None where its records have none).

    Raises ``ValueError`` when the records of one object hold different fingerprints (they
    were planned on different meshes), naming two of the grasps."""
    out: dict[str, dict | None] = {}
    first: dict[str, str] = {}
    for g in grasps:
        fp = g.metadata.get(OBJECT_FINGERPRINT_KEY)
        if g.object_id not in out:
            out[g.object_id], first[g.object_id] = fp, g.grasp_id
        elif (out[g.object_id] or {}).get("sha256") != (fp or {}).get("sha256"):
            raise ValueError(
                f"object {g.object_id!r}: grasps {first[g.object_id]!r} and {g.grasp_id!r} were planned on "
                "different meshes (their object fingerprints differ); split the database by mesh"
            )
    return out


def replay_matches(replay_epsilon: float | None, stored_epsilon: float | None) -> bool | None:
    """Does a replayed epsilon reproduce the stored one (within :data:`REPLAY_EPSILON_TOL`)?
    None when either is missing."""
    if replay_epsilon is None or stored_epsilon is None:
        return None
    a, b = float(replay_epsilon), float(stored_epsilon)
    if a == b:
        return True  # also equal infinities
    return bool(math.isfinite(a) and math.isfinite(b) and abs(a - b) <= REPLAY_EPSILON_TOL * max(1.0, abs(b)))
