"""Pose-error grids, P(fc) and the robustness radius (Weisz & Allen 2012, Sec. II-B, III, V).

Each planned grasp is simulated (the kinematic pipeline of Sec. II-A, in Rust, all cores,
GIL released) at every pose of an error model: the object moved by ``(dx, dy)`` on its
support surface and turned by ``dtheta`` about the up axis through the centroid of the
planned contacts. The default model is the paper's: x, y in [-10, 10] mm, theta in
[-20, 20] deg, 1 mm / 1 deg steps, 21 x 21 x 41 = 18,081 poses.

Per-pose columns (:func:`evaluate` with ``per_pose=True``):

=============  ========  ====================================================================
column         dtype     meaning
=============  ========  ====================================================================
grasp_id       any       the grasp's id (``grasp["grasp_id"]``, else its position in ``grasps``)
dx_mm          Float64   translation along the error frame's x axis (mm)
dy_mm          Float64   translation along its y axis (mm)
dtheta_deg     Float64   rotation about the up axis through the rotation centre (degrees)
epsilon        Float64   signed epsilon (GraspIt!-scaled wrench space; -inf without contacts);
                         null where not computed (``mode="fc"``)
fc             Boolean   force closure with margin: epsilon > delta (0.001)
n_contacts     UInt32    contacts at the final configuration
status         Enum      simulation outcome, one of :data:`STATUS_NAMES`
=============  ========  ====================================================================

Per-grasp summary columns: ``grasp_id, mode, n_poses, n_fc, p_fc`` (P(fc) = n_fc / n_poses,
failed simulations count as not force closure), ``planned_epsilon, planned_fc,
planned_status, planned_n_contacts`` (the unperturbed simulation, always the full epsilon),
``n_epsilon, mean_epsilon, epsilon_q05, epsilon_q25, epsilon_q50, epsilon_q75, epsilon_q95``
(over the poses with a finite epsilon; epsilon mode only, else null),
``share_<status>`` for every status, ``center_x_m, center_y_m, center_z_m`` (rotation centre,
object frame), ``p_fc_ci95_low, p_fc_ci95_high`` (Wilson 95 % interval of P(fc) for random
sampling; null on a grid, whose P(fc) is exact for the model).

Database runs (``out_dir=...``) stream to Parquet: one part file per finished grasp
(written to a temporary name, fsynced, renamed) and a line in ``manifest.jsonl`` with its
SHA-256 and summary. A rerun with the same inputs skips every grasp whose part file checks
out and recomputes the others, including truncated or corrupted ones (:data:`last_run` says
how many were reused). Ctrl-C or a kill loses at most the grasp in progress. One process
writes a run directory at a time (:func:`run_lock`; a second gets :class:`RunInUseError`).
Memory holds one grasp's per-pose table at a time.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import os
import re
import warnings
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any, Literal

import numpy as np
import polars as pl

from pfc_rs import _core
from pfc_rs.graspdb import PARQUET_READ_ERRORS
from pfc_rs.progress import Progress

#: Simulation outcomes, in the order of the core's status codes.
STATUS_NAMES: tuple[str, ...] = tuple(_core.STATUS_NAMES)
STATUS_DTYPE = pl.Enum(list(STATUS_NAMES))
#: Per-pose columns and dtypes (``grasp_id`` keeps the caller's type).
POSE_COLUMNS = ("grasp_id", "dx_mm", "dy_mm", "dtheta_deg", "epsilon", "fc", "n_contacts", "status")

_MANIFEST = "manifest.jsonl"
_CONFIG = "config.json"
_LOCK = ".lock"
# Relative slack of "step divides the half-range" (as the core's lattice test).
_LATTICE_SLACK = 1e-9
_PARTS = "parts"
_SUMMARY = "summary.parquet"


@dataclasses.dataclass(frozen=True)
class ErrorModel:
    """The error model: grid ranges ``(min, max, step)`` in mm and degrees, or random samples.

    Grid values are the multiples ``i * step`` inside ``[min, max]`` (exact, 0 included).
    ``sampling="uniform"`` draws ``n`` poses uniformly in the box; ``"gaussian"`` draws
    zero-mean Gaussians with ``sigma_xy_mm`` / ``sigma_theta_deg`` (Dex-Net style, not
    truncated). Random samples depend only on ``(seed, k)``: reproducible on any machine.
    Defaults come from the Rust core (``pfc_rs._core.GRID_*``).
    """

    x_mm: tuple[float, float, float] = (
        -_core.GRID_XY_HALF_RANGE_MM,
        _core.GRID_XY_HALF_RANGE_MM,
        _core.GRID_XY_STEP_MM,
    )
    y_mm: tuple[float, float, float] = (
        -_core.GRID_XY_HALF_RANGE_MM,
        _core.GRID_XY_HALF_RANGE_MM,
        _core.GRID_XY_STEP_MM,
    )
    theta_deg: tuple[float, float, float] = (
        -_core.GRID_THETA_HALF_RANGE_DEG,
        _core.GRID_THETA_HALF_RANGE_DEG,
        _core.GRID_THETA_STEP_DEG,
    )
    sampling: Literal["grid", "uniform", "gaussian"] = "grid"
    n: int = 0
    seed: int = 0
    sigma_xy_mm: float = _core.GAUSSIAN_SIGMA_XY_MM
    sigma_theta_deg: float = _core.GAUSSIAN_SIGMA_THETA_DEG

    @classmethod
    def grid(cls, xy_half_mm: float, xy_step_mm: float, theta_half_deg: float, theta_step_deg: float) -> ErrorModel:
        """A symmetric grid: x, y in [-xy_half_mm, xy_half_mm], theta in [-theta_half_deg, theta_half_deg].

        Each step must divide its half-range (so both ends are grid values); otherwise a
        ``ValueError`` says which values the grid would have stopped at."""
        for what, half, step, unit in (
            ("xy", xy_half_mm, xy_step_mm, "mm"),
            ("theta", theta_half_deg, theta_step_deg, "deg"),
        ):
            half, step = float(half), float(step)
            if not (np.isfinite(half) and np.isfinite(step) and half >= 0 and step > 0):
                raise ValueError(
                    f"grid: {what} half-range must be >= 0 and step > 0 (finite), got {half:g} and {step:g}"
                )
            q = half / step
            if abs(q - round(q)) > _LATTICE_SLACK * max(1.0, q):
                below, above = np.floor(q) * step, np.ceil(q) * step
                raise ValueError(
                    f"grid: the {what} step {step:g} {unit} does not divide the half-range {half:g} {unit} "
                    f"(the grid would stop at +-{below:g} {unit}); use a half-range of {below:g} or {above:g}, "
                    f"or a step that divides {half:g}"
                )
        xy = (-float(xy_half_mm), float(xy_half_mm), float(xy_step_mm))
        return cls(x_mm=xy, y_mm=xy, theta_deg=(-float(theta_half_deg), float(theta_half_deg), float(theta_step_deg)))

    @classmethod
    def uniform(cls, n: int, seed: int = 0) -> ErrorModel:
        """``n`` poses uniform in the paper's box."""
        return cls(sampling="uniform", n=int(n), seed=int(seed))

    @classmethod
    def gaussian(
        cls, n: int, seed: int = 0, sigma_xy_mm: float | None = None, sigma_theta_deg: float | None = None
    ) -> ErrorModel:
        """``n`` Gaussian poses (defaults: sigma = half the paper's half-ranges, 5 mm and 10 deg)."""
        d = cls()
        return cls(
            sampling="gaussian",
            n=int(n),
            seed=int(seed),
            sigma_xy_mm=d.sigma_xy_mm if sigma_xy_mm is None else float(sigma_xy_mm),
            sigma_theta_deg=d.sigma_theta_deg if sigma_theta_deg is None else float(sigma_theta_deg),
        )

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        for k in ("x_mm", "y_mm", "theta_deg"):
            d[k] = tuple(float(v) for v in d[k])
        return d

    def poses(self) -> pl.DataFrame:
        """The poses in evaluation order: columns dx_mm, dy_mm, dtheta_deg (grid: x slowest, theta fastest)."""
        dx, dy, dt = _core.grid_poses(self.to_dict())
        return pl.DataFrame({"dx_mm": dx, "dy_mm": dy, "dtheta_deg": dt})

    def __len__(self) -> int:
        return _core.grid_len(self.to_dict())


# ---------------------------------------------------------------------------
# inputs


def scene(hand: Any = "barrett", obj: Any = None) -> _core.GridScene:
    """A hand + object ready for simulation (the object's BVH is built once).

    ``obj``: a ``trimesh.Trimesh``, a :class:`pfc_rs.datasets.BuiltinObject`, a
    ``(vertices, faces)`` pair (metres) or an existing scene. ``hand``: ``"barrett"`` or a
    :class:`pfc_rs.pipeline.Hand` (any hand description).
    """
    if isinstance(obj, _core.GridScene):
        return obj
    core = getattr(obj, "_core", None)
    if isinstance(core, _core.Object):  # a pipeline GraspObject: share its BVH and overrides
        return _core.GridScene.from_object(core, _core_hand(hand))
    v, f = _mesh_arrays(obj)
    return _core.GridScene(v, f, _core_hand(hand))


def _core_hand(hand: Any):
    """The core hand (``_core.Hand``) of a ``pipeline.Hand``, or the built-in's name."""
    if hand is None:
        return "barrett"
    if isinstance(hand, _core.Hand):
        return hand
    core = getattr(hand, "_core", None)
    if isinstance(core, _core.Hand):
        return core
    if isinstance(hand, str):
        return hand
    raise ValueError(f'hand: expected a pipeline.Hand or "barrett", got {type(hand).__name__}')


def _hand_identity(hand: Any) -> tuple[str, dict | None]:
    """``(key, description)`` of a hand for run configs and cluster tasks: the built-in
    Barrett is ``("barrett", None)`` (its runs stay valid); any other hand is keyed by its
    model's SHA-256 and travels as its description."""
    from pfc_rs import hands

    core = _core_hand(hand)
    if isinstance(core, str):
        if "barrett" not in core.lower():
            raise ValueError(f'hand: unknown hand {core!r} (built-in: "barrett"; give a pipeline.Hand for others)')
        return "barrett", None
    if hands.is_builtin_barrett(core):
        return "barrett", None
    return "sha256:" + hands.hand_sha256(core), core.to_dict()


def _overrides(obj: Any) -> dict:
    """The centre of gravity and torque radius a pipeline GraspObject simulates with (given
    or computed), for scenes rebuilt from its mesh in other processes; {} for a bare mesh."""
    core = getattr(obj, "_core", None)
    if not isinstance(core, _core.Object):
        return {}
    return {"cog": [float(x) for x in core.cog], "max_radius_m": float(core.max_radius_m)}


def _overrides_given(obj: Any) -> bool:
    """Was a pipeline GraspObject given its centre of gravity or torque radius?"""
    r = getattr(getattr(obj, "loaded", None), "repairs", {})
    return bool(r.get("center_of_gravity_given") or r.get("max_radius_given"))


def _mesh_arrays(obj: Any) -> tuple[np.ndarray, np.ndarray]:
    if obj is None:
        raise ValueError("obj: an object mesh is required")
    mesh = getattr(obj, "mesh", obj)
    if hasattr(mesh, "vertices") and hasattr(mesh, "faces"):
        v, f = mesh.vertices, mesh.faces
    elif isinstance(obj, (tuple, list)) and len(obj) == 2:
        v, f = obj
    else:
        raise ValueError(
            f"obj: expected a trimesh.Trimesh, BuiltinObject or (vertices, faces), got {type(obj).__name__}"
        )
    v = np.ascontiguousarray(np.asarray(v, dtype=np.float64))
    f = np.ascontiguousarray(np.asarray(f, dtype=np.int64))
    if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3:
        raise ValueError(f"obj: vertices and faces must have shape (n, 3), got {v.shape} and {f.shape}")
    return v, f


def _up_of(obj: Any, up) -> list[float]:
    if up is None:
        up = getattr(obj, "up", (0.0, 0.0, 1.0))
    u = np.asarray(up, dtype=np.float64).reshape(-1)
    if u.shape != (3,) or not np.isfinite(u).all() or not np.linalg.norm(u) > 0:
        raise ValueError(f"up must be a non-zero finite 3-vector, got {up!r}")
    return [float(x) for x in u]


def _records(grasps: Any) -> list:
    """The grasps as a list of :class:`pfc_rs.graspdb.Grasp`: one record, an iterable of them
    (read once), or a grasp-database frame (:func:`pfc_rs.graspdb.read_database_frame`);
    grasp_ids unique."""
    from pfc_rs.graspdb import Grasp, frame_to_grasps

    if isinstance(grasps, pl.DataFrame):
        grasps = frame_to_grasps(grasps, "grasps")
    elif isinstance(grasps, Grasp):
        grasps = [grasps]
    elif isinstance(grasps, (Mapping, str, bytes)) or not isinstance(grasps, Iterable):
        raise TypeError(f"grasps must be pfc_rs.graspdb.Grasp records, got {type(grasps).__name__}")
    records = list(grasps)
    for i, g in enumerate(records):
        if not isinstance(g, Grasp):
            raise TypeError(
                f"grasps[{i}] must be a pfc_rs.graspdb.Grasp (Grasp.from_pose(pose, dofs, hand=...), "
                f"Grasp.from_dict(...), a planner's or a database's record), got {type(g).__name__}"
            )
    ids = [g.grasp_id for g in records]
    if len(set(ids)) != len(ids):
        raise ValueError("grasps: grasp_id values must be unique")
    return records


def _grasp_list(grasps: Any) -> list[tuple[str, dict]]:
    """``(grasp_id, core dict)`` of each grasp (:func:`_records`)."""
    return [(g.grasp_id, g.to_core()) for g in _records(grasps)]


def _options(mode: str, up, center, sim: Mapping | None, obj: Any = None) -> dict:
    if mode not in ("fc", "epsilon"):
        raise ValueError(f'mode must be "fc" or "epsilon", got {mode!r}')
    o = {"mode": mode, "up": up}
    if center is not None:
        o["center"] = [float(x) for x in np.asarray(center, dtype=np.float64).reshape(3)]
    for k, v in (sim or {}).items():
        if k not in ("mu", "fc_delta", "cone_edges", "threshold_m", "support_plane", "phase2b", "friction"):
            raise ValueError(f"sim_options: unknown option {k!r}")
        o[k] = v
    if o.get("friction") == "materials":
        from pfc_rs.pipeline import core_options

        o = core_options(o, obj)
    return o


# ---------------------------------------------------------------------------
# one grasp


def _pose_frame(gid: Any, cols: dict) -> pl.DataFrame:
    n = len(cols["dx_mm"])
    eps = pl.Series("epsilon", cols["epsilon"], dtype=pl.Float64).fill_nan(None)
    status = pl.Series("status", np.asarray(STATUS_NAMES, dtype=object)[cols["status"]].tolist(), dtype=STATUS_DTYPE)
    df = pl.DataFrame(
        [
            pl.Series("grasp_id", [gid] * n),
            pl.Series("dx_mm", cols["dx_mm"], dtype=pl.Float64),
            pl.Series("dy_mm", cols["dy_mm"], dtype=pl.Float64),
            pl.Series("dtheta_deg", cols["dtheta_deg"], dtype=pl.Float64),
            eps,
            pl.Series("fc", cols["fc"], dtype=pl.Boolean),
            pl.Series("n_contacts", cols["n_contacts"], dtype=pl.UInt32),
            status,
        ]
    )
    if "detail" in cols:
        df = pl.concat([df, _detail_frame(cols["detail"])], how="horizontal")
    return df


#: Per-pose detail columns (``evaluate(..., detail=True)``), after the per-pose columns.
DETAIL_COLUMNS = (
    "contact_points_m",
    "contact_normals",
    "contact_links",
    "links_touched",
    "phase2b_ran",
    "phase2b_travel_mm",
    "approach_contact_link",
    "pregrasp_shortfall_mm",
    "joints_rad",
    "breakaway_rad",
    "finger_stops",
)


def _detail_frame(details: list[dict]) -> pl.DataFrame:
    """The detail columns of per-pose simulation dicts (the core's result dicts)."""
    f64l, i64l = pl.List(pl.Float64), pl.List(pl.Int64)
    cols = {
        "contact_points_m": ([np.asarray(d["contacts"]["points"]).tolist() for d in details], pl.List(f64l)),
        "contact_normals": ([np.asarray(d["contacts"]["normals"]).tolist() for d in details], pl.List(f64l)),
        "contact_links": ([[int(x) for x in d["contacts"]["links"]] for d in details], i64l),
        "links_touched": ([sorted({int(x) for x in d["contacts"]["links"]}) for d in details], i64l),
        "phase2b_ran": ([bool(d["phase2b_ran"]) for d in details], pl.Boolean),
        "phase2b_travel_mm": ([1e3 * float(d["phase2b_travel_m"]) for d in details], pl.Float64),
        "approach_contact_link": ([d["approach_contact_link"] for d in details], pl.Int64),
        "pregrasp_shortfall_mm": ([1e3 * float(d["pregrasp_shortfall_m"]) for d in details], pl.Float64),
        "joints_rad": ([[float(x) for x in d["joints"]] for d in details], f64l),
        "breakaway_rad": ([[float(f["breakaway_rad"]) for f in d["fingers"]] for d in details], f64l),
        "finger_stops": ([[str(f["stop"]) for f in d["fingers"]] for d in details], pl.List(pl.String)),
    }
    return pl.DataFrame([pl.Series(k, v, dtype=t) for k, (v, t) in cols.items()])


def _empty_poses() -> pl.DataFrame:
    cols = {k: np.zeros(0) for k in ("dx_mm", "dy_mm", "dtheta_deg", "epsilon")}
    cols.update(fc=np.zeros(0, bool), n_contacts=np.zeros(0, np.uint32), status=np.zeros(0, np.uint8))
    return _pose_frame(0, cols)


#: z of the two-sided 95 % normal quantile, for the Wilson interval of P(fc).
_Z95 = 1.959963984540054


def wilson_interval(k: int, n: int, z: float = _Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion k / n (default 95 %): the Monte Carlo
    confidence interval of P(fc) under random sampling of the error model."""
    if n <= 0:
        return float("nan"), float("nan")
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return max(0.0, c - h), min(1.0, c + h)


def _summary_row(gid: Any, mode: str, s: dict, sampling: str = "grid") -> dict:
    row: dict = {"grasp_id": gid, "mode": mode}
    # Random sampling estimates P(fc) under the model: give its 95 % interval. A grid is
    # the model itself (its P(fc) is exact for it): no interval.
    lo, hi = wilson_interval(s["n_fc"], s["n_poses"]) if sampling != "grid" else (None, None)
    s = dict(s, p_fc_ci95_low=lo, p_fc_ci95_high=hi)
    for k, v in s.items():
        if k == "center_m":
            row.update(center_x_m=float(v[0]), center_y_m=float(v[1]), center_z_m=float(v[2]))
        elif isinstance(v, float) and np.isnan(v):
            row[k] = None
        else:
            row[k] = v
    return row


def _summary_frame(rows: list[dict]) -> pl.DataFrame:
    df = pl.DataFrame(rows, infer_schema_length=None)
    casts = {
        c: pl.Float64
        for c in df.columns
        if c.startswith(("epsilon_q", "share_"))
        or c in ("mean_epsilon", "p_fc", "planned_epsilon", "p_fc_ci95_low", "p_fc_ci95_high")
    }
    return df.with_columns([pl.col(c).cast(t) for c, t in casts.items()])


# ---------------------------------------------------------------------------
# database runs on disk


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _part_name(gid: Any) -> str:
    safe = re.sub(r"[^A-Za-z0-9_.-]", "_", str(gid))[:80]
    tag = hashlib.sha1(repr(gid).encode()).hexdigest()[:8]
    return f"grasp_{safe}_{tag}.parquet"


def _fsync_dir(d: Path) -> None:
    try:
        fd = os.open(d, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


class RunInUseError(OSError):
    """A run directory is locked by another live process (its pid is in the message)."""


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # exists, another user's
    return True


@contextlib.contextmanager
def run_lock(out_dir: str | os.PathLike):
    """Hold ``out_dir/.lock`` while writing a run: one writer per run directory.

    The lock is an ``flock`` on the file (released by the kernel when its holder dies, so a
    killed run never blocks the next one); the file holds the holder's pid. A second writer
    gets :class:`RunInUseError` naming that pid. A pid left behind by a process that died is
    a stale lock: it is taken over, with a warning. Re-entrant within a process (a nested
    lock of the same directory is a no-op). The file is emptied on release, never deleted:
    deleting it would let two processes lock two different files of the same name.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = (out / _LOCK).resolve()
    if path in _HELD:
        yield
        return
    fh = open(path, "a+")
    try:
        fh.seek(0)
        old = fh.read().strip()
        try:
            import fcntl

            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except ImportError:  # no flock (not POSIX): trust the recorded pid
            if old.isdigit() and int(old) != os.getpid() and _pid_alive(int(old)):
                raise RunInUseError(
                    f"{out}: in use by another pfc process (pid {old}); wait for it or use another directory"
                ) from None
        except OSError:
            fh.seek(0)
            holder = fh.read().strip() or "unknown"
            raise RunInUseError(
                f"{out}: in use by another pfc process (pid {holder}, lock {path}); wait for it to "
                "finish or use another directory"
            ) from None
        if old and old != str(os.getpid()):
            warnings.warn(
                f"pfc_rs.grid: {out}: took over the stale lock of pid {old} (no longer running)", stacklevel=3
            )
        fh.seek(0)
        fh.truncate()
        fh.write(str(os.getpid()))
        fh.flush()
        _HELD.add(path)
        try:
            yield
        finally:
            _HELD.discard(path)
            fh.seek(0)
            fh.truncate()  # released cleanly: no pid left behind (the file stays, see above)
            fh.flush()
    finally:
        fh.close()  # closing releases the flock


_HELD: set[Path] = set()

_ENTRY_KEYS = {"key": str, "file": str, "sha256": str, "rows": int, "summary": dict}


def _load_manifest(out: Path) -> dict[str, dict]:
    """Entries of the manifest whose part file exists, matches its checksum and reads back."""
    done: dict[str, dict] = {}
    path = out / _MANIFEST
    if not path.exists():
        return done
    for line in path.read_bytes().decode("utf-8", errors="replace").splitlines():
        try:
            e = json.loads(line)
        except json.JSONDecodeError:
            continue  # a line cut by a kill mid-write
        if not (
            isinstance(e, dict)
            and all(isinstance(e.get(k), t) for k, t in _ENTRY_KEYS.items())
            and Path(e["file"]).name == e["file"]
        ):
            warnings.warn(f"pfc_rs.grid: {path}: a line that is not a manifest entry is ignored", stacklevel=3)
            continue
        part = out / _PARTS / e["file"]
        ok = part.exists() and _sha256(part) == e["sha256"]
        if ok:
            try:
                ok = (
                    pl.read_parquet_schema(part) is not None
                    and pl.scan_parquet(part).select(pl.len()).collect().item() == e["rows"]
                )
            except PARQUET_READ_ERRORS:  # any read failure means "not trusted"
                ok = False
        if ok:
            done[e["key"]] = e
        else:
            done.pop(e["key"], None)
            warnings.warn(
                f"pfc_rs.grid: part file {part.name} is missing or corrupted; its grasp is not used "
                "(a resumed run recomputes it)",
                stacklevel=3,
            )
    return done


def _check_config(out: Path, config: dict) -> None:
    path = out / _CONFIG
    text = json.dumps(config, sort_keys=True, default=str)
    if path.exists():
        old = path.read_text()
        if old != text:
            raise ValueError(
                f"out_dir {str(out)!r} holds a run with a different configuration (error model, mode, options or object);"
                " use another directory or delete it"
            )
        return
    tmp = path.with_suffix(".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def _write_part(out: Path, key: str, gid: Any, df: pl.DataFrame, summary: dict) -> dict:
    parts = out / _PARTS
    name = _part_name(gid)
    tmp = parts / (name + ".tmp")
    df.write_parquet(tmp, statistics=True)
    with open(tmp, "rb+") as fh:
        os.fsync(fh.fileno())
    os.replace(tmp, parts / name)
    _fsync_dir(parts)
    entry = {"key": key, "file": name, "sha256": _sha256(parts / name), "rows": df.height, "summary": summary}
    manifest = out / _MANIFEST
    # A kill mid-append can leave a line without its newline: start on a fresh line.
    torn = False
    if manifest.exists() and manifest.stat().st_size > 0:
        with open(manifest, "rb") as fh:
            fh.seek(-1, os.SEEK_END)
            torn = fh.read(1) != b"\n"
    with open(manifest, "a") as fh:
        fh.write(("\n" if torn else "") + json.dumps(entry, default=str) + "\n")
        fh.flush()
        os.fsync(fh.fileno())
    return entry


# ---------------------------------------------------------------------------
# public API


#: Where a run executes, by name: ``"local"`` (this process, rayon threads) and every
#: executor registered with :func:`register_executor` (``"ray"``: tasks on a Ray cluster,
#: :mod:`pfc_rs.ray_executor`, registered when the package is imported). An executor is
#: ``run(jobs, advance, *, threads, chunk, address, cpus_per_task, poses_per_task)``: it
#: evaluates every unfinished grasp of each job, records each with ``job.record``, and calls
#: ``advance(n)`` per ``n`` simulations done. The grid depends on no executor; executors
#: depend on the grid.
EXECUTORS: dict[str, Callable[..., None]] = {}


def register_executor(name: str, run: Callable[..., None]) -> None:
    """Makes ``executor=name`` run jobs with ``run`` (see :data:`EXECUTORS`)."""
    EXECUTORS[str(name)] = run


@dataclasses.dataclass
class _Job:
    """One object's grasps in a run: its inputs, resume state and the results so far."""

    hand: Any
    obj: Any
    mode: str
    model: ErrorModel
    opts: dict
    grasps: list[tuple[Any, dict]]
    out: Path | None
    per_pose: bool
    done: dict[str, dict]
    detail: bool = False
    summaries: dict[str, dict] = dataclasses.field(default_factory=dict)
    frames: dict[str, pl.DataFrame] = dataclasses.field(default_factory=dict)
    _scene: Any = None
    _mesh: tuple[np.ndarray, np.ndarray, dict] | None = None
    _fingerprint: str | None = None

    @property
    def model_dict(self) -> dict:
        return self.model.to_dict()

    @property
    def hand_key(self) -> str:
        """``"barrett"`` for the built-in, else ``"sha256:<model hash>"``."""
        return _hand_identity(self.hand)[0]

    @property
    def hand_description(self) -> dict | None:
        """The hand's description for other processes (None: the built-in Barrett)."""
        return _hand_identity(self.hand)[1]

    @property
    def todo(self) -> list[tuple[Any, dict]]:
        """Grasps without a verified result, in input order."""
        return [(gid, g) for gid, g in self.grasps if repr(gid) not in self.summaries]

    def scene(self) -> _core.GridScene:
        if self._scene is None:
            self._scene = scene(self.hand, self.obj)
        return self._scene

    def mesh(self) -> tuple[np.ndarray, np.ndarray, dict]:
        """``(vertices, faces, overrides)`` of the object, for executors that rebuild its
        scene in other processes: ``_core.GridScene(vertices, faces, hand, **overrides)``."""
        if self._mesh is None:
            if isinstance(self.obj, _core.GridScene):
                raise ValueError(
                    "obj: a cluster run needs the mesh (trimesh.Trimesh, BuiltinObject or (vertices, faces)), not a GridScene"
                )
            self._mesh = (*_mesh_arrays(self.obj), _overrides(self.obj))
        return self._mesh

    def fingerprint(self) -> str:
        """SHA-256 of the object as simulated: its mesh, and its centre of gravity and torque
        radius when given (computed ones follow from the mesh). Keys resumes and scene caches."""
        if self._fingerprint is None:
            if isinstance(self.obj, _core.GridScene):
                h = hashlib.sha256(b"")
            else:
                v, f, overrides = self.mesh()
                h = hashlib.sha256(v.tobytes() + f.tobytes())
                if _overrides_given(self.obj):
                    h.update(json.dumps(overrides).encode())
            self._fingerprint = h.hexdigest()
        return self._fingerprint

    def record(self, gid: Any, cols: dict, s: dict) -> None:
        """Stores one finished grasp: its part file and manifest line for a database run."""
        row = _summary_row(gid, self.mode, s, self.model.sampling)
        df = _pose_frame(gid, cols)
        if self.out is not None:
            _write_part(self.out, repr(gid), gid, df, row)
        elif self.per_pose:
            self.frames[repr(gid)] = df
        self.summaries[repr(gid)] = row

    def finish(self):
        summary = _summary_frame([self.summaries[repr(gid)] for gid, _ in self.grasps])
        if self.out is not None:
            tmp = self.out / (_SUMMARY + ".tmp")
            summary.write_parquet(tmp)
            os.replace(tmp, self.out / _SUMMARY)
        if not self.per_pose:
            return summary
        if self.out is not None:
            files = [str(self.out / _PARTS / _part_name(gid)) for gid, _ in self.grasps]
            return summary, pl.scan_parquet(files)
        frames = [self.frames[repr(gid)] for gid, _ in self.grasps]
        return summary, (pl.concat(frames) if frames else _empty_poses())


def _check_records_hand(hand: Any, records: list) -> None:
    """Every grasp must have been planned with ``hand``: the same name and, when recorded,
    the same model hash (``graspdb.hand_mismatch``)."""
    from pfc_rs.graspdb import hand_mismatch
    from pfc_rs.pipeline import Hand

    if not records:
        return
    core = _core_hand(hand)
    h = Hand(core) if isinstance(core, _core.Hand) else Hand.barrett()
    for g in records:
        why = hand_mismatch(g, h)
        if why is not None:
            raise ValueError(why)


def _record_table(records: list, obj, up, sim_options: Mapping | None) -> Mapping | None:
    """``sim_options`` with the support plane on when the grasp-database records were planned
    on a table (:func:`pfc_rs.graspdb.support_plane`; every record of a job must agree, and
    with the object's ``up``). An explicit ``support_plane`` in ``sim_options`` wins."""
    from pfc_rs import graspdb

    if not records or (sim_options is not None and "support_plane" in sim_options):
        return sim_options
    if graspdb.common_support_plane(records, _up_of(obj, up)) is None:
        return sim_options
    return dict(sim_options or {}, support_plane=True)


def _job(hand, obj, grasps, model, mode, per_pose, out_dir, up, center, sim_options, detail=False) -> _Job:
    if not isinstance(model, ErrorModel):
        raise ValueError(f"error_model must be a pfc_rs.grid.ErrorModel, got {type(model).__name__}")
    if detail and not per_pose:
        raise ValueError("detail=True needs per_pose=True (the detail columns are per pose)")
    records = _records(grasps)
    sim_options = _record_table(records, obj, up, sim_options)
    opts = _options(mode, _up_of(obj, up), center, sim_options, obj)
    key, _ = _hand_identity(hand)  # refuses an unknown hand before any work
    _check_records_hand(hand, records)
    grasp_list = [(g.grasp_id, g.to_core()) for g in records]
    job = _Job(_core_hand(hand), obj, mode, model, opts, grasp_list, None, per_pose, {}, bool(detail))
    if out_dir is not None:
        out = job.out = Path(out_dir)
        (out / _PARTS).mkdir(parents=True, exist_ok=True)
        config = {"error_model": job.model_dict, "options": opts, "hand": key, "object_sha256": job.fingerprint()}
        if detail:
            config["detail"] = True
        _check_config(out, config)
        job.done = _load_manifest(out)
        job.summaries = {k: e["summary"] for k, e in job.done.items()}
    return job


def _run_local(
    jobs: list[_Job], advance: Callable[[int], None], *, threads: int | None, chunk: int, **_cluster
) -> None:
    """Every job in this process, grasp after grasp, each grid on rayon threads."""
    for job in jobs:
        sc, model_d = job.scene(), job.model_dict
        for gid, g in job.todo:
            last = [0]

            def tick(n_done: int, _last=last) -> None:
                advance(n_done - _last[0])
                _last[0] = n_done

            cols, s = _core.grid_evaluate(sc, g, model_d, job.opts, threads, int(chunk), tick, None, job.detail)
            job.record(gid, cols, s)
            del cols


register_executor("local", _run_local)


def evaluate_many(
    hand: Any,
    jobs: Iterable[tuple[Any, Any, str | os.PathLike | None]],
    error_model: ErrorModel | None = None,
    mode: Literal["fc", "epsilon"] = "fc",
    per_pose: bool = False,
    threads: int | None = None,
    progress: bool | Callable[[int, int], Any] | None = None,
    *,
    executor: Literal["local", "ray"] = "local",
    address: str | None = None,
    cpus_per_task: int = 1,
    poses_per_task: int | None = None,
    sim_options: Mapping | None = None,
    chunk: int = 2048,
) -> list:
    """:func:`evaluate` for several objects in one run: ``jobs`` is a list of
    ``(obj, grasps, out_dir)`` (``out_dir`` may be None). Returns one :func:`evaluate`
    result per job, in order. On a cluster (``executor="ray"``) the grasps of all objects
    share the workers, so the run does not wait for the slowest grasp of each object."""
    model = error_model or ErrorModel()
    _check_executor(threads, executor)
    jobs = list(jobs)
    with contextlib.ExitStack() as locks:
        for _, _, out_dir in jobs:
            if out_dir is not None:
                locks.enter_context(run_lock(out_dir))
        run = [
            _job(hand, obj, grasps, model, mode, per_pose, out_dir, None, None, sim_options)
            for obj, grasps, out_dir in jobs
        ]
        _note_resume(run)
        _execute(run, progress, threads, executor, address, cpus_per_task, poses_per_task, chunk)
        return [j.finish() for j in run]


#: What the last :func:`evaluate` / :func:`evaluate_many` in this process found: ``reused``
#: (grasps whose verified results an earlier run left in ``out_dir``) and ``computed``.
last_run: dict[str, int] = {}


def _note_resume(jobs: list[_Job]) -> None:
    todo = sum(len(j.todo) for j in jobs)
    last_run.clear()
    last_run.update(reused=sum(len(j.grasps) for j in jobs) - todo, computed=todo)


def _check_executor(threads, executor) -> None:
    if threads is not None and (int(threads) < 1):
        raise ValueError(f"threads must be >= 1 or None, got {threads}")
    if executor not in EXECUTORS:
        raise ValueError(f"executor must be one of {tuple(EXECUTORS)}, got {executor!r}")


def _execute(jobs: list[_Job], progress, threads, executor, address, cpus_per_task, poses_per_task, chunk) -> None:
    n_poses = len(jobs[0].model) if jobs else 0
    total = sum(len(j.todo) for j in jobs) * n_poses
    callback = progress if callable(progress) else None
    quiet = None if progress is None else (not progress if not callable(progress) else None)
    with Progress(total, "sims", quiet=quiet) as bar:
        done = [0]

        def advance(n: int) -> None:
            bar.update(n)
            done[0] += n
            if callback is not None:
                callback(done[0], total)

        EXECUTORS[executor](
            jobs,
            advance,
            threads=threads,
            chunk=chunk,
            address=address,
            cpus_per_task=cpus_per_task,
            poses_per_task=poses_per_task,
        )


def evaluate(
    hand: Any,
    obj: Any,
    grasps: Any,
    error_model: ErrorModel | None = None,
    mode: Literal["fc", "epsilon"] = "fc",
    per_pose: bool = False,
    threads: int | None = None,
    progress: bool | Callable[[int, int], Any] | None = None,
    *,
    out_dir: str | os.PathLike | None = None,
    up=None,
    center=None,
    sim_options: Mapping | None = None,
    chunk: int = 2048,
    executor: Literal["local", "ray"] = "local",
    address: str | None = None,
    cpus_per_task: int = 1,
    poses_per_task: int | None = None,
    detail: bool = False,
):
    """P(fc) and epsilon statistics of planned grasps under an error model.

    Parameters
    ----------
    hand : str or pipeline.Hand
        ``"barrett"`` (the built-in BH8-280) or any :class:`pfc_rs.pipeline.Hand` (a hand
        description, a saved hand file, a GraspIt! robot).
    obj : pipeline.GraspObject, trimesh.Trimesh, BuiltinObject, (vertices, faces) or scene
        The object mesh (metres, object frame). A ``GraspObject`` shares its BVH and its
        centre of gravity / torque radius (given or computed) with ``simulate``.
    grasps : iterable of mappings (or objects, or a polars DataFrame)
        Each with ``position_m`` (3,), ``quaternion_wxyz`` (4,), ``pregrasp_dofs`` (4,) (radians)
        and optionally ``final_dofs``, ``contact_points_m`` (k, 3), ``contact_links`` (k,),
        ``grasp_id``. Planned contacts set the rotation centre; without them the centroid of
        the unperturbed simulation's contacts is used.
    error_model : ErrorModel
        Default: the paper's 18,081-pose grid.
    mode : "fc" or "epsilon"
        ``"fc"``: the certified epsilon > delta test per pose (fast; epsilon column null);
        ``"epsilon"``: the exact epsilon per pose (distribution statistics).
    per_pose : bool
        Also return the per-pose table (in memory, or a LazyFrame over the part files when
        ``out_dir`` is given).
    threads : int, optional
        Worker threads (default: all cores). Results do not depend on it.
    progress : None, bool or callable
        None: a bar on a terminal only; False: quiet; True: always; a callable is called as
        ``progress(done_simulations, total_simulations)`` as work finishes (raising from it
        stops the run; finished grasps stay on disk).
    out_dir : path, optional
        Stream a database run to Parquet (see the module doc); resumes a previous run.
    up : (3,), optional
        Support-surface normal in the object frame (default: ``obj.up`` or +z).
    center : (3,), optional
        Override of the rotation centre (metres, object frame).
    sim_options : mapping, optional
        ``mu, fc_delta, cone_edges, threshold_m, support_plane, phase2b``. Grasp-database
        records planned on a table (:func:`pfc_rs.graspdb.support_plane`) turn
        ``support_plane`` on unless it is given here.
    executor : "local" or "ray"
        ``"local"`` (default): this process, ``threads`` rayon threads. ``"ray"``: one task
        per grasp on a Ray cluster (:mod:`pfc_rs.ray_executor`); same results, bit for bit,
        and the same Parquet layout.
    address : str, optional
        Ray cluster address (``"host:port"``, ``"auto"``, ``"ray://..."``); None: Ray's own
        default (``RAY_ADDRESS``, else a cluster started on this machine, else a new local
        one). Only with ``executor="ray"``.
    cpus_per_task : int
        CPUs each Ray task reserves; it runs that many evaluator threads.
    poses_per_task : int, optional
        Split grids larger than this into tasks of this many poses (default:
        ``pfc_rs.ray_executor.POSES_PER_TASK``; the paper's grid is one task).
    detail : bool
        With ``per_pose=True``: also the per-pose detail columns :data:`DETAIL_COLUMNS`
        (contact points, normals and links, the links touched, phase 1b/2b travel, final
        joints, breakaway per finger, how each finger stopped), so a failing pose can be
        read without re-simulating it. Costs memory (one simulation result per pose).

    Returns
    -------
    summary : polars.DataFrame, one row per grasp (input order); ``(summary, per_pose)`` when
    ``per_pose=True``.
    """
    _check_executor(threads, executor)
    with run_lock(out_dir) if out_dir is not None else contextlib.nullcontext():
        job = _job(
            hand, obj, grasps, error_model or ErrorModel(), mode, per_pose, out_dir, up, center, sim_options, detail
        )
        _note_resume([job])
        _execute([job], progress, threads, executor, address, cpus_per_task, poses_per_task, chunk)
        return job.finish()


def robustness_radius(
    hand: Any,
    obj: Any,
    grasps: Any,
    error_model: ErrorModel | None = None,
    threads: int | None = None,
    *,
    up=None,
    center=None,
    sim_options: Mapping | None = None,
    batch: int | None = None,
) -> pl.DataFrame:
    """The robustness radius of each grasp (the paper's proposed pose-error analog of epsilon).

    The smallest normalised pose error ``||(dx / 10 mm, dy / 10 mm, dtheta / 20 deg)||_2`` of
    the model's poses at which the grasp is not force closure: poses are visited by increasing
    norm (ties by pose order) and the search stops at the first failure. Each axis is divided
    by the paper's half-range, so the model's box is the unit cube and one unit is a full-range
    error on any axis (the paper sized the ranges so each moves the contacts by >= 10 mm);
    Euclidean because simultaneous errors compound.

    Columns: grasp_id, radius (+inf when no pose fails: then the radius exceeds
    ``max_norm_evaluated``), within_box (the failure's ball lies inside the model's box),
    max_norm_evaluated, n_evaluated, fail_dx_mm, fail_dy_mm, fail_dtheta_deg, fail_n_contacts, fail_status.
    """
    model = error_model or ErrorModel()
    opts = _options("fc", _up_of(obj, up), center, sim_options, obj)
    sc = scene(hand, obj)
    rows = []
    for gid, g in _grasp_list(grasps):
        r = _core.grid_robustness(sc, g, model.to_dict(), opts, threads, batch)
        f = r["failing"] or {}
        rows.append(
            {
                "grasp_id": gid,
                "radius": r["radius"],
                "within_box": r["within_box"],
                "max_norm_evaluated": r["max_norm_evaluated"],
                "n_evaluated": r["n_evaluated"],
                "fail_dx_mm": f.get("dx_mm"),
                "fail_dy_mm": f.get("dy_mm"),
                "fail_dtheta_deg": f.get("dtheta_deg"),
                "fail_n_contacts": f.get("n_contacts"),
                "fail_status": f.get("status"),
            }
        )
    return pl.DataFrame(rows, infer_schema_length=None)


def rotation_center(
    hand: Any, obj: Any, grasp: Any, *, up=None, center=None, sim_options: Mapping | None = None
) -> dict:
    """The error model's rotation centre of one grasp (object frame, metres), as
    :func:`evaluate` uses it: ``{"center_m": (3,), "source": ..., "up": (3,)}`` with source
    ``"option"`` (``center`` given), ``"planned_contacts"`` (their centroid, the paper's),
    ``"simulated_contacts"`` (the unperturbed simulation's contacts) or
    ``"center_of_gravity"`` (no contacts at all)."""
    opts = _options("fc", _up_of(obj, up), center, sim_options, obj)
    ((_, g),) = _grasp_list([grasp])
    r = _core.grid_center(scene(hand, obj), g, opts)
    return {"center_m": np.asarray(r["center_m"]), "source": r["source"], "up": np.asarray(r["up"])}


def read_run(out_dir: str | os.PathLike) -> tuple[pl.DataFrame, pl.LazyFrame]:
    """``(summary, per_pose)`` of a finished (or partial) database run in ``out_dir``: the
    summaries from the manifest's verified entries and a LazyFrame over their part files."""
    out = Path(out_dir)
    if not (out / _CONFIG).is_file():  # written before any grasp runs: present in every run directory
        what = "no such directory" if not out.exists() else f"not a run directory (no {_CONFIG})"
        raise FileNotFoundError(f"read_run: {out}: {what}")
    done = _load_manifest(out)
    summary = _summary_frame([e["summary"] for e in done.values()]) if done else pl.DataFrame()
    files = [str(out / _PARTS / e["file"]) for e in done.values()]
    return summary, (pl.scan_parquet(files) if files else pl.LazyFrame())
