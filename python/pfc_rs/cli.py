"""The ``pfc`` command (click): the paper's study from the command line.

``pfc demo`` is the README's main job: on the built-in objects, plan the top 5 grasps per
object, evaluate each over a coarse grid of object pose errors (``--full``: the paper's
18,081 poses), rank by epsilon and by P(fc), print the table and write the report.
The other commands are its steps on your own data: ``plan``, ``evaluate``, ``rank``,
``report``, ``show``, ``import-graspit``.

Errors are one line on stderr, ``pfc: error: ...``; exit code 1 for bad input or a failed
run, 2 for a bad command line, 3 for an internal error (``PFC_DEBUG=1`` shows its traceback). Outputs are written to a temporary name and renamed, so a
failure leaves no half-written file; an interrupted ``evaluate`` keeps every finished grasp
and resumes when rerun with the same arguments.

No silent wrong answers (issue 11): meshes are reported as repaired, refused when open
(``--allow-open``) or outside the hand's size range (``--allow-any-size``), and checked
against the fingerprint their grasps were planned on (``--allow-mesh-mismatch``); grasps
whose replay misses their stored epsilon are named (``replay_ok``); a run directory has one
writer and one database.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import click

from pfc_rs import _core

#: The demo's coarse grid: the paper's ranges at 5 mm / 5 deg steps (5 x 5 x 9 = 225 poses).
DEMO_GRID = (_core.GRID_XY_HALF_RANGE_MM, 5.0, _core.GRID_THETA_HALF_RANGE_DEG, 5.0)
RESULTS_FILE = "results.parquet"
RUN_FILE = "run.json"
MESH_SUFFIXES = (".stl", ".obj", ".ply", ".off", ".glb", ".gltf", ".xml", ".iv", ".wrl")


class PfcError(click.ClickException):
    """A user-facing error: printed as one line, exit code 1."""

    exit_code = 1


def _read_json(path: Path) -> dict:
    """A JSON object file of a run, or a PfcError naming the file."""
    try:
        d = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise PfcError(f"{path}: unreadable ({e}); delete it or use another --out") from None
    if not isinstance(d, dict):
        raise PfcError(f"{path}: not a JSON object; delete it or use another --out")
    return d


def _say(msg: str) -> None:
    click.echo(msg, err=True)


def _warn(msg: str) -> None:
    _say(f"pfc: warning: {msg}")


@dataclasses.dataclass(frozen=True)
class MeshOptions:
    """How a command reads object meshes (``--units/--scale/--up`` and the ``--allow-*`` flags);
    ``units``/``scale``/``up`` None: as recorded with the grasps, else metres / stable pose."""

    units: str | None = None
    scale: float | None = None
    up: tuple[float, float, float] | None = None
    allow_open: bool = False
    allow_any_size: bool = False
    allow_mismatch: bool = False


def _mesh_options(units, scale, up, allow_open=False, allow_any_size=False, allow_mismatch=False) -> MeshOptions:
    if units is not None and scale is not None:
        raise click.UsageError("give --units or --scale, not both")
    return MeshOptions(units, scale, tuple(up) if up else None, allow_open, allow_any_size, allow_mismatch)


# ---------------------------------------------------------------------------
# shared steps (the demo is plan + evaluate + rank + report)


# This invocation's hand (--hand FILE) and simulation options (--graspit-contacts), set
# by the options' callbacks before the command runs; default: the built-in Barrett.
_HAND: list = []
_SIM: dict = {}


def _hand():
    from pfc_rs.pipeline import Hand

    return _HAND[0] if _HAND else Hand.barrett()


def _set_hand(ctx, param, value):
    from pfc_rs.pipeline import Hand

    _HAND.clear()
    if value is not None:
        try:
            _HAND.append(Hand.load(value))
        except (ValueError, FileNotFoundError) as e:
            raise PfcError(f"--hand {value}: {e}") from None
    return value


def _set_graspit_contacts(ctx, param, value):
    from pfc_rs import hands

    _SIM.clear()
    if value:
        _SIM.update(threshold_m=hands.GRASPIT_CONTACT_THRESHOLD_M, friction="materials")
    return value


_hand_opt = click.option(
    "--hand",
    "hand_file",
    type=click.Path(path_type=Path, dir_okay=False),
    default=None,
    expose_value=False,
    callback=_set_hand,
    help="Hand file: a pfc_rs.hand JSON, a GraspIt! robot XML, a URDF or an MJCF (.mjcf, or "
    ".xml with a <mujoco> root) (default: the built-in Barrett).",
)
_graspit_contacts_opt = click.option(
    "--graspit-contacts",
    is_flag=True,
    expose_value=False,
    callback=_set_graspit_contacts,
    help="GraspIt! qt5's contact settings, for like-for-like runs: 0.2 mm contact threshold (ours: 0.1 mm) and each "
    "contact's friction from GraspIt!'s table for the link's and the object's materials (GraspIt! model files).",
)


def _check_hand(grasps: list) -> None:
    """Every grasp was planned with this invocation's hand (name and model hash)."""
    from pfc_rs import graspdb

    hand = _hand()
    for g in grasps:
        why = graspdb.hand_mismatch(g, hand)
        if why is not None:
            raise PfcError(why)


def _builtin(name: str):
    from pfc_rs import datasets
    from pfc_rs.pipeline import GraspObject

    b = datasets.get(name)
    return GraspObject.from_mesh(b.mesh, b.name, up=b.up)


def _mesh_object(
    path: Path,
    units: str | None = "m",
    scale: float | None = None,
    up=None,
    *,
    opts: MeshOptions | None = None,
    refuse_open: bool = True,
):
    """A mesh file as a GraspObject; prints its repair report to stderr and refuses an open
    mesh (``refuse_open``, unless ``--allow-open``) or one outside the hand's size range."""
    from pfc_rs import objects
    from pfc_rs.pipeline import GraspObject

    opts = opts or MeshOptions()
    obj = GraspObject(objects.load_object(path, units=units or "m", scale=scale, up=up))
    _say(f"pfc: mesh {objects.repair_summary(obj)}")
    if not obj.loaded.repairs["watertight"]:
        if refuse_open and not opts.allow_open:
            raise PfcError(
                f"{path}: the mesh is not watertight ({obj.loaded.repairs['open_edges']} open edges), so "
                f"{objects.OPEN_MESH_EFFECTS}; repair it, or pass --allow-open to use it anyway"
            )
        _warn(f"{path}: not watertight: {objects.OPEN_MESH_EFFECTS}")
    return obj


def _check_size(obj, opts: MeshOptions) -> None:
    from pfc_rs import objects

    try:
        objects.check_size(obj)
    except ValueError as e:
        if not opts.allow_any_size:
            raise PfcError(str(e)) from None
        _warn(f"{e} (allowed: --allow-any-size)")


def _check_identity(oid: str, obj, stored: dict | None, opts: MeshOptions, where: str) -> None:
    """The mesh ``obj`` against the fingerprint its grasps were planned on (``stored``)."""
    from pfc_rs import objects

    if stored is None:
        _warn(
            f"object {oid!r}: the grasp database records no fingerprint of the mesh it was planned on "
            f"(planned by an older pfc or imported), so {where} cannot be checked against it"
        )
        _check_size(obj, opts)
        return
    why = objects.fingerprint_mismatch(stored, objects.fingerprint(obj))
    if why is None:
        return
    msg = f"object {oid!r}: {where} is not the mesh its grasps were planned on ({stored.get('source')}): {why}"
    if not opts.allow_mismatch:
        raise PfcError(f"{msg}; give that mesh, or --allow-mesh-mismatch to go on anyway")
    _warn(f"{msg} (allowed: --allow-mesh-mismatch)")
    _check_size(obj, opts)


def _stamp(grasps: list, objs: dict[str, Any]) -> list:
    """The grasps with the fingerprint of the object each was planned on (graspdb metadata)."""
    from pfc_rs import graspdb, objects

    return graspdb.with_object_fingerprint(grasps, {oid: objects.fingerprint(o) for oid, o in objs.items()})


def _resolve_objects(
    object_ids: list[str],
    objects_dir: Path | None,
    units_of: dict[str, str],
    opts: MeshOptions | None = None,
    stored: dict[str, dict | None] | None = None,
    refuse_open: bool = True,
) -> dict[str, Any]:
    """GraspObjects by id: the mesh file ``<id>.<ext>`` in ``objects_dir`` when given (it
    must be there, and be the only one: a grasp is never silently evaluated on another
    mesh), else a built-in. ``stored``: the fingerprints the grasps were planned on (read
    with the units/scale/up recorded there unless ``opts`` gives them; a mismatch is refused
    unless ``--allow-mesh-mismatch``); None: no identity check."""
    from pfc_rs import datasets

    opts = opts or MeshOptions()
    files: dict[str, list[Path]] = {}
    if objects_dir is not None:
        if not objects_dir.is_dir():
            raise PfcError(f"--objects {objects_dir}: not a directory")
        for p in sorted(objects_dir.iterdir()):
            if p.suffix.lower() in MESH_SUFFIXES:
                files.setdefault(p.stem, []).append(p)
        for k, fs in files.items():  # a GraspIt! object XML describes the geometry file beside it
            xml = [p for p in fs if p.suffix.lower() == ".xml"]
            if xml:
                files[k] = xml
    out = {}
    for oid in object_ids:
        fp = None if stored is None else stored.get(oid)
        if objects_dir is not None:
            if oid not in files:
                raise PfcError(
                    f"object {oid!r}: no mesh file {oid}.stl/.obj/.ply/.off/.glb (or GraspIt! {oid}.xml/.iv) "
                    f"in {objects_dir}"
                )
            if len(files[oid]) > 1:
                raise PfcError(
                    f"object {oid!r}: {len(files[oid])} mesh files in {objects_dir}: "
                    f"{' and '.join(map(str, files[oid]))}; keep only the one its grasps were planned on"
                )
            units, scale, up = opts.units, opts.scale, opts.up
            if units is None and scale is None:  # as planned
                if fp:
                    units, scale = fp.get("units"), (None if fp.get("units") else fp.get("scale_to_m"))
                else:
                    units = units_of.get(oid, "m")
            if up is None and fp and fp.get("up"):
                up = fp["up"]
            obj = _mesh_object(files[oid][0], units, scale, up, opts=opts, refuse_open=refuse_open)
            where = str(files[oid][0])
        else:
            try:
                datasets.get(oid)
            except ValueError:
                raise PfcError(
                    f"object {oid!r}: not a built-in object; give --objects DIR with {oid}.stl/.obj/..."
                ) from None
            obj, where = _builtin(oid), f"the built-in {oid}"
        if stored is not None:
            _check_identity(oid, obj, fp, opts, where)
        out[oid] = obj
    return out


def _read_db(path: Path) -> list:
    from pfc_rs import graspdb

    if not path.exists():
        raise PfcError(f"grasp database {path}: no such file")
    grasps = graspdb.read_database(path)
    if not grasps:
        raise PfcError(f"grasp database {path}: empty (no grasps)")
    return grasps


def _atomic_db(path: Path, grasps: list) -> None:
    from pfc_rs import graspdb

    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    try:
        graspdb.write_database(tmp, grasps)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def _plan(
    objs: dict[str, Any],
    k: int,
    seed: int,
    quiet: bool,
    method: str = "eigengrasp",
    cache: Path | None = None,
    table: bool = False,
    runs: int = 1,
) -> list:
    """Plan every object, objects in parallel (one per core; the planner releases the GIL),
    in the objects' order whatever finishes first. ``cache``: a directory of per-object
    databases; an object already planned there (same method, seed and table) is read, not
    planned. ``table``: plan on each object's support plane (``plan(support_plane=True)``);
    ``runs``: the Eigengrasp planner's annealing runs per object."""
    import concurrent.futures as cf

    from pfc_rs import graspdb
    from pfc_rs.planner import EigengraspOptions, plan
    from pfc_rs.progress import Progress

    hand = _hand()

    def one(oid: str, obj) -> tuple[list, float, bool]:
        tag = ("" if runs == 1 or method != "eigengrasp" else f".runs{runs}") + (".table" if table else "")
        f = None if cache is None else cache / f"{oid}.{method}.seed{seed}.k{k}{tag}.parquet"
        if f is not None and f.exists():
            return graspdb.read_database(f), 0.0, True
        t = time.perf_counter()
        opts = EigengraspOptions(runs=runs) if method == "eigengrasp" and runs != 1 else None
        gs = plan(
            hand,
            obj,
            n_grasps=k,
            seed=seed,
            method=method,
            object_id=oid,
            quiet=True,
            support_plane=table or None,
            options=opts,
        )
        if f is not None:
            _atomic_db(f, gs) if gs else None
        return gs, time.perf_counter() - t, False

    done: dict[str, list] = {}
    workers = max(1, min(len(objs), os.cpu_count() or 1))
    with (
        Progress(len(objs), "objects planned", quiet=True if quiet else None) as bar,
        cf.ThreadPoolExecutor(max_workers=workers) as pool,
    ):
        futs = {pool.submit(one, oid, obj): oid for oid, obj in objs.items()}
        for fut in cf.as_completed(futs):
            oid = futs[fut]
            gs, dt, cached = fut.result()
            done[oid] = gs
            bar.update()
            if not quiet and len(objs) <= 12:
                _say(
                    f"planned {oid}: {len(gs)} grasps, best epsilon "
                    f"{gs[0].planned_epsilon if gs else float('nan'):.3f}, " + ("cached" if cached else f"{dt:.1f} s")
                )
    return [g for oid in objs for g in done[oid]]


def _error_model(full: bool, grid: tuple | None):
    from pfc_rs.grid import ErrorModel

    if full and grid:
        raise click.UsageError("give --full or --grid, not both")
    if full:
        return ErrorModel()
    if grid:
        try:
            return ErrorModel.grid(*grid)
        except ValueError as e:
            raise click.BadParameter(str(e), param_hint="'--grid'") from None
    return ErrorModel.grid(*DEMO_GRID)


def _db_digest(grasps: list) -> str:
    """SHA-256 of a grasp database's records (canonical JSON), to tell databases apart."""
    from pfc_rs import graspdb

    h = hashlib.sha256()
    for g in grasps:
        h.update(graspdb.grasp_to_json(g, indent=None).encode() + b"\n")
    return h.hexdigest()


def _write_json(path: Path, d: dict) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(d, indent=2, default=str))
    os.replace(tmp, path)


def _evaluate(
    grasps: list,
    objs: dict[str, Any],
    run: Path,
    model,
    mode: str,
    quiet: bool,
    meta: dict,
    ray_address: str | None = None,
    cpus_per_task: int = 1,
    *,
    fresh_on_other_db: bool = False,
) -> Any:
    """Evaluate every grasp on its object; one resumable grid run per object under run/grid/.
    ``ray_address``: run on a Ray cluster ("" = Ray's default address) instead of in-process.
    The run directory is locked for the whole run; another database's run there is refused
    (``fresh_on_other_db``: replaced, for the demo's own output directory)."""
    from pfc_rs import grid

    try:
        with grid.run_lock(run):
            return _evaluate_locked(
                grasps, objs, run, model, mode, quiet, meta, ray_address, cpus_per_task, fresh_on_other_db
            )
    except grid.RunInUseError as e:
        raise PfcError(f"--out {e}") from None


def _evaluate_locked(grasps, objs, run: Path, model, mode, quiet, meta, ray_address, cpus_per_task, fresh_on_other_db):
    import shutil

    import polars as pl

    from pfc_rs import analysis, graspdb, grid

    hand = _hand()
    _check_hand(grasps)
    info = dict(
        meta,
        database_sha256=_db_digest(grasps),
        n_grasps=len(grasps),
        error_model=model.to_dict(),
        mode=mode,
        n_poses=len(model),
    )
    if hand.record_name != "barrett_bh8_280" or _SIM:  # recorded only when not the defaults (older runs stay valid)
        info.update(hand=hand.record_name, hand_sha256=hand.sha256, sim_options=dict(_SIM))
    if (run / RUN_FILE).exists():
        old = _read_json(run / RUN_FILE)
        if (old.get("error_model"), old.get("mode")) != (json.loads(json.dumps(info["error_model"])), mode):
            raise PfcError(
                f"--out {run} holds a run with another error model or mode; use another directory or delete it"
            )
        other = old.get("database_sha256") not in (None, info["database_sha256"]) or (
            old.get("database_sha256") is None and old.get("database") != info["database"]
        )
        if other and fresh_on_other_db:
            _say(f"pfc: {run} held a run of another grasp database; starting it afresh")
            for sub in ("grid", RESULTS_FILE, RUN_FILE):
                shutil.rmtree(run / sub) if (run / sub).is_dir() else (run / sub).unlink(missing_ok=True)
        elif other:
            raise PfcError(
                f"--out {run} holds a run of another grasp database ({old.get('database')}); its results "
                "would be mixed with this one's: use another directory or delete it"
            )
    run.mkdir(parents=True, exist_ok=True)
    # Recorded before any grasp runs, so an interrupted run is known as one (and as whose).
    _write_json(run / RUN_FILE, dict(info, status="partial"))
    by_obj: dict[str, list] = {}
    for g in grasps:
        by_obj.setdefault(g.object_id, []).append(g)
    ray_opts = (
        {}
        if ray_address is None
        else {"executor": "ray", "address": ray_address or None, "cpus_per_task": cpus_per_task}
    )
    results = grid.evaluate_many(
        hand,
        [(objs[oid], gs, run / "grid" / oid) for oid, gs in by_obj.items()],
        model,
        mode=mode,
        per_pose=True,
        progress=False if quiet else None,
        sim_options=dict(_SIM) or None,
        **ray_opts,
    )
    reused = grid.last_run.get("reused", 0)
    frames = []
    for (oid, gs), (summary, poses) in zip(by_obj.items(), results):
        radius = analysis.radius_from_poses(poses)
        frames.append(
            summary.join(radius, on="grasp_id", how="left")
            .join(_record_columns(gs, objs[oid]), on="grasp_id", how="left")
            .with_columns(pl.lit(oid).alias("object"))
        )
        if not quiet:
            _say(f"evaluated {oid}: {len(gs)} grasps x {len(model)} poses")
    res = pl.concat(frames, how="diagonal_relaxed")
    # planned_epsilon: the database's (what the planner stored and ranks by, as the paper's
    # CGDB epsilon); nominal_epsilon: the pipeline's unperturbed simulation; replay_epsilon:
    # the record simulated as its planner made it (planner.replay), checked against the store.
    res = res.rename({"planned_epsilon": "nominal_epsilon"})
    res = res.with_columns(
        pl.coalesce("stored_epsilon", "nominal_epsilon").alias("planned_epsilon"),
        pl.coalesce("replay_epsilon", "nominal_epsilon").alias("replay_epsilon"),
    )
    res = res.with_columns(
        pl.Series(
            "replay_ok",
            [graspdb.replay_matches(a, b) for a, b in zip(res["replay_epsilon"], res["stored_epsilon"])],
            dtype=pl.Boolean,
        )
    )
    res = res.select(["object"] + [c for c in res.columns if c != "object"])
    _report_replays(res)
    tmp = run / (RESULTS_FILE + ".tmp")
    res.write_parquet(tmp)
    os.replace(tmp, run / RESULTS_FILE)
    _write_json(run / RUN_FILE, dict(info, status="complete", reused_grasps=reused))
    return res


def _record_columns(grasps: list, obj) -> Any:
    """Per grasp: the database's epsilon, the replay of an Eigengrasp record (closing from its
    pre-grasp, as planned; None for records the pipeline replays), the planner, grasp type
    and planned contacts."""
    import polars as pl

    from pfc_rs.planner import FINAL_FROM_PREGRASP, is_fingertip_grasp, replay

    hand = _hand()
    rep = [
        float(replay(hand, obj, g)["epsilon"]) if g.metadata.get("final") == FINAL_FROM_PREGRASP else None
        for g in grasps
    ]
    return pl.DataFrame(
        {
            "grasp_id": [g.grasp_id for g in grasps],
            "stored_epsilon": [g.planned_epsilon for g in grasps],
            "replay_epsilon": rep,
            "planner": [str(g.metadata.get("planner", "")) for g in grasps],
            "fingertip": [
                is_fingertip_grasp(hand, g.planned_contact_links) if g.planned_contact_links else None for g in grasps
            ],
            "n_planned_contacts": [len(g.planned_contacts_m or ()) for g in grasps],
        },
        schema={
            "grasp_id": pl.String,
            "stored_epsilon": pl.Float64,
            "replay_epsilon": pl.Float64,
            "planner": pl.String,
            "fingertip": pl.Boolean,
            "n_planned_contacts": pl.Int64,
        },
    )


#: Per-grasp replay warnings printed before "... and N more" (all are in results.parquet).
MAX_REPLAY_LINES = 20


def _report_replays(res) -> None:
    """One warning per grasp whose unperturbed replay did not reproduce its stored epsilon."""
    import polars as pl

    from pfc_rs import graspdb

    bad = res.filter(pl.col("replay_ok") == False)  # noqa: E712 - polars expression
    for r in bad.head(MAX_REPLAY_LINES).iter_rows(named=True):
        _warn(
            f"grasp {r['grasp_id']} ({r['object']}): its unperturbed replay gives epsilon {r['replay_epsilon']:.6g}, "
            f"the database stores {r['stored_epsilon']:.6g} (tolerance {graspdb.REPLAY_EPSILON_TOL:g} relative): "
            "the mesh, hand or simulator differs from the one it was planned with, so its P(fc) is not for that grasp"
        )
    if bad.height > MAX_REPLAY_LINES:
        _warn(f"... and {bad.height - MAX_REPLAY_LINES} more grasps whose replay differs")
    if bad.height:
        _warn(
            f"{bad.height} of {res.height} grasps do not reproduce their stored epsilon (column replay_ok = false "
            "in results.parquet)"
        )


def _load_results(path: Path):
    """The results table of a run directory, or a results Parquet/CSV file."""
    import polars as pl

    from pfc_rs import graspdb

    if not path.exists():
        raise PfcError(f"results {path}: no such file or directory")
    f = path / RESULTS_FILE if path.is_dir() else path
    if not f.exists():
        if path.is_dir() and ((path / RUN_FILE).exists() or (path / "grid").is_dir()):
            raise PfcError(
                f"results {path}: an unfinished run ({_progress_of(path)}; interrupted, or still running): "
                "rerun `pfc evaluate` with the same arguments to resume it"
            )
        raise PfcError(f"results {path}: not a run directory (no {RESULTS_FILE}; run `pfc evaluate` first)")
    crash = None if f.suffix.lower() == ".csv" else graspdb.parquet_crash(f)
    if crash is not None:
        raise PfcError(f"results {f}: not a readable results table ({crash})")
    try:
        df = pl.read_csv(f) if f.suffix.lower() == ".csv" else pl.read_parquet(f)
    except graspdb.PARQUET_READ_ERRORS as e:
        raise PfcError(f"results {f}: not a readable results table ({type(e).__name__})") from None
    missing = [c for c in ("object", "grasp_id", "planned_epsilon", "p_fc") if c not in df.columns]
    if missing:
        raise PfcError(f"results {f}: column(s) {missing} missing; not a pfc results table")
    if df.height == 0:
        raise PfcError(f"results {f}: empty (no grasps)")
    return df


def _progress_of(run: Path) -> str:
    """ "k of n grasps finished" of a run directory, from its manifests (lines, not verified)."""
    done = set()
    for m in sorted((run / "grid").glob("*/manifest.jsonl")) if (run / "grid").is_dir() else []:
        for line in m.read_text(errors="replace").splitlines():
            try:
                done.add((m.parent.name, json.loads(line)["key"]))
            except (json.JSONDecodeError, KeyError, TypeError):
                continue
    n = None
    if (run / RUN_FILE).exists():
        try:
            n = json.loads((run / RUN_FILE).read_text()).get("n_grasps")
        except (OSError, json.JSONDecodeError, AttributeError):
            n = None
    return f"{len(done)} of {n if n is not None else '?'} grasps finished"


def _run_poses(run: Path):
    """A LazyFrame over every per-pose part file of a run directory, or None."""
    import polars as pl

    from pfc_rs import grid

    if not (run / "grid").is_dir():
        return None
    frames = []
    for d in sorted((run / "grid").iterdir()):
        if not (d / grid._CONFIG).is_file():
            continue  # an object whose run never started
        _, lf = grid.read_run(d)
        if lf.collect_schema().names():
            frames.append(lf)
    return pl.concat(frames, how="vertical_relaxed") if frames else None


def _print_table(df) -> None:
    import polars as pl

    from pfc_rs import analysis

    cols = [
        c for c in ("object", "rank", "grasp_id", "p_fc", "planned_epsilon", "radius", "n_poses") if c in df.columns
    ]
    if "replay_ok" in df.columns and (df["replay_ok"] == False).any():  # noqa: E712
        cols.append("replay_ok")
    with pl.Config(tbl_rows=1000, tbl_cols=20, float_precision=3, tbl_width_chars=160, tbl_hide_dataframe_shape=True):
        click.echo(df.select(cols))
    if "radius" in cols:
        click.echo(analysis.RADIUS_DEFINITION)


def _report(results, out: Path, run: Path | None, scenes_objs: dict | None, grasps: list | None, quiet: bool) -> dict:
    from pfc_rs import report

    poses = _run_poses(run) if run is not None else None
    params = {}
    if run is not None and (run / RUN_FILE).exists():
        params = _read_json(run / RUN_FILE)
    scenes = None
    if scenes_objs and grasps:
        hand = _hand()
        scenes = {
            oid: (hand, obj, {g.grasp_id: g for g in grasps if g.object_id == oid}) for oid, obj in scenes_objs.items()
        }
    return report.write_report(
        results, out, poses=poses, scenes=scenes, parameters=params, lift=report.lift_dir_of(run)
    )


# ---------------------------------------------------------------------------
# the commands


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="pfc_rs", prog_name="pfc")
def cli() -> None:
    """Pose-error robustness of preplanned Barrett grasps: rank grasps by P(fc), the
    probability of force closure under object pose error (Weisz & Allen, ICRA 2012)."""


_quiet = click.option("--quiet", "-q", is_flag=True, help="No progress output.")
_planner_opt = click.option(
    "--planner",
    "planner",
    type=click.Choice(["eigengrasp", "sampling"]),
    default="eigengrasp",
    show_default=True,
    help="Grasp planner: GraspIt!'s Eigengrasp planner (the CGDB's) or the sampling planner.",
)
_runs_opt = click.option(
    "--planner-runs",
    "planner_runs",
    type=click.IntRange(1, 64),
    default=1,
    show_default=True,
    help="Independent annealing runs per object (Eigengrasp planner; GraspIt!'s: 1). On a table "
    "more runs find grasps on more flat objects.",
)
_table_opt = click.option(
    "--table",
    "table",
    is_flag=True,
    help="Plan on a table: the object rests on its support plane (normal --up, else its most "
    "probable stable pose), the hand may not reach below it, and every later step (grid, "
    "replay, lift) uses the same table (recorded in each grasp).",
)
_grid_opt = click.option(
    "--grid",
    nargs=4,
    type=float,
    default=None,
    metavar="XY_HALF_MM XY_STEP_MM TH_HALF_DEG TH_STEP_DEG",
    help="A symmetric grid instead of the default (e.g. 10 2 20 4); each step must divide its half-range.",
)


def _mesh_opts(recorded: bool):
    """--units/--scale/--up and --allow-open/--allow-any-size, for commands that load meshes.
    ``recorded``: the defaults come from the grasp database (evaluate, show)."""
    default = "as recorded by `pfc plan`, else " if recorded else ""
    opts = [
        click.option(
            "--units",
            type=click.Choice(["m", "cm", "mm", "in"]),
            default=None,
            help=f"Units of the mesh files (default: {default}m).",
        ),
        click.option(
            "--scale",
            type=click.FloatRange(min=0, min_open=True),
            default=None,
            metavar="FACTOR",
            help="Any factor from file units to metres, e.g. 0.05 (instead of --units).",
        ),
        click.option(
            "--up",
            nargs=3,
            type=float,
            default=None,
            metavar="X Y Z",
            help=f"Support-surface normal in the mesh frame (default: {default}its most probable stable pose).",
        ),
        click.option(
            "--allow-open",
            is_flag=True,
            help="Use meshes that are not watertight (inside/outside tests off; CoG of the faces present).",
        ),
        click.option(
            "--allow-any-size",
            is_flag=True,
            help="Accept objects outside the hand's size range (about 10-350 mm; usually a unit mistake).",
        ),
    ]
    if recorded:
        opts.append(
            click.option(
                "--allow-mesh-mismatch",
                "allow_mismatch",
                is_flag=True,
                help="Warn instead of refusing when a mesh is not the one the grasps were planned on.",
            )
        )

    def deco(f):
        for o in reversed(opts):
            f = o(f)
        return f

    return deco


@cli.command()
@_hand_opt
@click.option(
    "--out",
    "out",
    type=click.Path(path_type=Path),
    default=Path("out/demo"),
    show_default=True,
    help="Output directory (created).",
)
@click.option(
    "-k",
    "--grasps",
    "k",
    type=click.IntRange(1, 50),
    default=5,
    show_default=True,
    help="Grasps planned per object (the paper: top 5 by epsilon).",
)
@click.option(
    "--n-objects",
    "n_objects",
    type=click.IntRange(1, 6),
    default=6,
    show_default=True,
    help="How many of the built-in default objects.",
)
@click.option("--full", is_flag=True, help="The paper's 21 x 21 x 41 grid (18,081 poses) instead of 5 x 5 x 9.")
@_grid_opt
@click.option("--seed", type=int, default=0, show_default=True, help="Planner seed.")
@_planner_opt
@_runs_opt
@_table_opt
@_quiet
def demo(
    out: Path,
    k: int,
    n_objects: int,
    full: bool,
    grid,
    seed: int,
    planner: str,
    planner_runs: int,
    table: bool,
    quiet: bool,
) -> None:
    """The paper's study in miniature on the built-in objects: plan, evaluate, rank, report."""
    from pfc_rs import analysis, datasets
    from pfc_rs.pipeline import GraspObject

    t0 = time.perf_counter()
    model = _error_model(full, grid)
    objs = {b.name: GraspObject.from_mesh(b.mesh, b.name, up=b.up) for b in datasets.default_objects()[:n_objects]}
    grasps = _stamp(_plan(objs, k, seed, quiet, planner, table=table, runs=planner_runs), objs)
    if not grasps:
        raise PfcError("the planner found no force-closure grasp on the built-in objects")
    out.mkdir(parents=True, exist_ok=True)
    _atomic_db(out / "grasps.parquet", grasps)
    run = out / "run"
    res = _evaluate(
        grasps,
        objs,
        run,
        model,
        "fc",
        quiet,
        {
            "database": str((out / "grasps.parquet").resolve()),
            "objects": "built-in",
            "planner": planner,
            "planner_seed": seed,
            "k": k,
            **({"table": True} if table else {}),
            **({"planner_runs": planner_runs} if planner_runs != 1 else {}),
        },
        fresh_on_other_db=True,
    )
    ranked = analysis.rank(res, "pfc")
    ranked.write_csv(out / "grasps.csv")
    best = analysis.best_choices(res)
    best.write_csv(out / "summary.csv")
    _print_table(ranked)
    click.echo(analysis.format_statistics(analysis.statistics(res)))
    _report(res, out / "report", run, objs, grasps, quiet)
    click.echo(
        f"{len(res)} grasps x {len(model)} poses in {time.perf_counter() - t0:.0f} s. Outputs in {out}/: "
        f"grasps.parquet (database), run/ (per-pose results), grasps.csv, summary.csv, "
        f"report/report.html, report/report.md"
    )


@cli.command()
@_hand_opt
@click.option(
    "--out",
    "out",
    type=click.Path(path_type=Path),
    default=Path("out/study"),
    show_default=True,
    help="Output directory (created; rerun to resume).",
)
@click.option(
    "--n-objects",
    "n_objects",
    type=click.IntRange(1, 10_000),
    default=96,
    show_default=True,
    help="How many built-in tools (datasets.tools; the paper: 96 PSB tools).",
)
@click.option(
    "-k",
    "--grasps",
    "k",
    type=click.IntRange(1, 50),
    default=5,
    show_default=True,
    help="Grasps per object (the paper: the top 5 by epsilon).",
)
@_grid_opt
@click.option("--seed", type=int, default=0, show_default=True, help="Planner and object-set seed.")
@_planner_opt
@_runs_opt
@click.option(
    "--ray",
    "ray_address",
    default=None,
    is_flag=False,
    flag_value="",
    metavar="[ADDRESS]",
    help="Evaluate on a Ray cluster (ADDRESS host:port, 'auto', or nothing for Ray's default).",
)
@click.option("--cpus-per-task", type=click.IntRange(1, 1024), default=1, show_default=True, help="CPUs per Ray task.")
@_table_opt
@_quiet
def study(
    out: Path,
    n_objects: int,
    k: int,
    grid,
    seed: int,
    planner: str,
    planner_runs: int,
    ray_address: str | None,
    cpus_per_task: int,
    table: bool,
    quiet: bool,
) -> None:
    """The paper's experiment at full scale: the top K grasps of each of N tools by the
    Eigengrasp planner, every grasp over the paper's 18,081-pose grid (--grid for another),
    ranked by epsilon and by P(fc); statistics beside the paper's, with the distributions
    behind them, in report/. Resumable: rerun to continue."""
    from pfc_rs import analysis, datasets
    from pfc_rs.pipeline import GraspObject

    t0, c0 = time.perf_counter(), time.process_time()
    model = _error_model(not grid, grid)
    tools = datasets.tools(n_objects, seed=seed)
    objs = {b.name: GraspObject.from_mesh(b.mesh, b.name, up=b.up) for b in tools}
    out.mkdir(parents=True, exist_ok=True)
    grasps = _stamp(_plan(objs, k, seed, quiet, planner, cache=out / "plan", table=table, runs=planner_runs), objs)
    t_plan = time.perf_counter() - t0
    if not grasps:
        raise PfcError("the planner found no force-closure grasp on any object")
    _atomic_db(out / "grasps.parquet", grasps)
    missing = [oid for oid in objs if not any(g.object_id == oid for g in grasps)]
    res = _evaluate(
        grasps,
        objs,
        out / "run",
        model,
        "fc",
        quiet,
        {
            "database": str((out / "grasps.parquet").resolve()),
            "objects": f"datasets.tools({n_objects}, seed={seed})",
            "planner": planner,
            "planner_seed": seed,
            "k": k,
            **({"table": True} if table else {}),
            **({"planner_runs": planner_runs} if planner_runs != 1 else {}),
        },
        ray_address=ray_address,
        cpus_per_task=cpus_per_task,
    )
    t_eval = time.perf_counter() - t0 - t_plan
    analysis.rank(res, "pfc").write_csv(out / "grasps.csv")
    poses = _run_poses(out / "run")
    analysis.choice_uncertainty(res, poses).write_csv(out / "summary.csv")
    sst = analysis.study_statistics(res, poses)
    click.echo(analysis.format_study(sst))
    if missing:
        _say(
            f"no force-closure grasp planned on {len(missing)} objects: {', '.join(missing[:10])}"
            + (" ..." if len(missing) > 10 else "")
        )
    params = _read_json(out / "run" / RUN_FILE)
    import resource

    peak_mib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    timing = {
        "wall_s": round(time.perf_counter() - t0, 1),
        "plan_wall_s": round(t_plan, 1),
        "evaluate_wall_s": round(t_eval, 1),
        "cpu_s": round(time.process_time() - c0, 1),
        "peak_rss_mib": round(peak_mib, 1),
        "simulations": int(res["n_poses"].sum()),
        "objects_without_grasps": missing,
    }
    # One entry per invocation: a resumed run's time is only what it had left to do.
    history = _read_json(out / "timing.json").get("invocations", []) if (out / "timing.json").exists() else []
    history.append(dict(timing, date=time.strftime("%Y-%m-%d %H:%M:%S"), cpus=os.cpu_count()))
    params["timing"] = history
    from pfc_rs import report

    report.write_report(
        res,
        out / "report",
        poses=poses,
        parameters=params,
        title=STUDY_TITLE,
        study=True,
        lift=report.lift_dir_of(out / "run"),
    )
    tmp = out / "timing.json.tmp"
    tmp.write_text(json.dumps({"invocations": history}, indent=2))
    os.replace(tmp, out / "timing.json")
    click.echo(
        f"{res.height} grasps on {res['object'].n_unique()} objects x {len(model)} poses in {timing['wall_s']:.0f} s "
        f"(planning {t_plan:.0f} s, CPU {timing['cpu_s']:.0f} s, peak RSS {peak_mib:.0f} MiB). Outputs in {out}/: "
        f"grasps.parquet, run/, grasps.csv, summary.csv, timing.json, report/report.html"
    )


@cli.command()
@_hand_opt
@click.argument("meshes", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option(
    "--out", "out", type=click.Path(path_type=Path), required=True, help="Grasp database to write (.parquet)."
)
@_mesh_opts(recorded=False)
@click.option(
    "-k", "--grasps", "k", type=click.IntRange(1, 100), default=5, show_default=True, help="Grasps per object."
)
@click.option("--seed", type=int, default=0, show_default=True, help="Planner seed (results are reproducible).")
@_planner_opt
@_runs_opt
@_table_opt
@_quiet
def plan(
    meshes: tuple[Path, ...],
    out: Path,
    units: str | None,
    scale: float | None,
    up,
    allow_open: bool,
    allow_any_size: bool,
    k: int,
    seed: int,
    planner: str,
    planner_runs: int,
    table: bool,
    quiet: bool,
) -> None:
    """Plan the top K force-closure grasps of each MESH into a grasp database.

    The object id of each grasp is the mesh file's stem (mug.stl -> mug); `pfc evaluate
    --objects DIR` finds the mesh again by that name. A MESH may also be a built-in
    object's name (e.g. hammer). Each grasp records the object's fingerprint (content
    hash, units, size, CoG, torque radius, up), so later commands can tell its mesh."""
    from pfc_rs import datasets

    opts = _mesh_options(units, scale, up, allow_open, allow_any_size)
    objs: dict[str, Any] = {}
    paths: dict[str, Path] = {}
    for m in meshes:
        if m.exists():
            if m.stem in paths:
                raise PfcError(
                    f"two meshes with object id {m.stem!r}: {paths[m.stem]} and {m}; object ids "
                    "(file stems) must be unique"
                )
            paths[m.stem] = m
            objs[m.stem] = _mesh_object(m, opts.units or "m", opts.scale, opts.up, opts=opts)
            _check_size(objs[m.stem], opts)
        elif str(m) in datasets.KINDS:
            objs[str(m)] = _builtin(str(m))
        else:
            raise PfcError(f"mesh {m}: no such file (nor a built-in object name)")
    grasps = _stamp(_plan(objs, k, seed, quiet, planner, table=table, runs=planner_runs), objs)
    if not grasps:
        raise PfcError("the planner found no force-closure grasp; nothing written")
    _atomic_db(out, grasps)
    click.echo(f"wrote {len(grasps)} grasps of {len(objs)} objects to {out}")


@cli.command()
@_hand_opt
@_graspit_contacts_opt
@click.argument("db", type=click.Path(path_type=Path))
@click.option(
    "--objects",
    "objects_dir",
    type=click.Path(path_type=Path),
    default=None,
    help="Directory of the object meshes (<object_id>.stl/.obj/...); default: built-in objects.",
)
@click.option(
    "--out",
    "out",
    type=click.Path(path_type=Path),
    required=True,
    help="Run directory (created; a rerun resumes; one writer at a time).",
)
@_mesh_opts(recorded=True)
@click.option("--full", is_flag=True, help="The paper's 18,081-pose grid (the default is 5 x 5 x 9 = 225 poses).")
@_grid_opt
@click.option(
    "--mode",
    type=click.Choice(["fc", "epsilon"]),
    default="fc",
    show_default=True,
    help="fc: force-closure test per pose (fast); epsilon: exact epsilon per pose.",
)
@click.option(
    "--ray",
    "ray_address",
    is_flag=False,
    flag_value="",
    default=None,
    metavar="[ADDRESS]",
    help="Run on a Ray cluster: one task per grasp. ADDRESS: host:port, auto or ray://...; "
    "without it, Ray's default (RAY_ADDRESS, else a cluster on this machine, else a new local one).",
)
@click.option(
    "--cpus-per-task",
    type=click.IntRange(1),
    default=1,
    show_default=True,
    help="With --ray: CPUs (evaluator threads) per task.",
)
@_quiet
def evaluate(
    db: Path,
    objects_dir: Path | None,
    out: Path,
    units: str | None,
    scale: float | None,
    up,
    allow_open: bool,
    allow_any_size: bool,
    allow_mismatch: bool,
    full: bool,
    grid,
    mode: str,
    ray_address: str | None,
    cpus_per_task: int,
    quiet: bool,
) -> None:
    """P(fc) of every grasp in DB over the pose-error grid; writes OUT/results.parquet.

    Each mesh must be the one its grasps were planned on (their stored fingerprint), and
    each grasp's unperturbed replay must reproduce its stored epsilon: a grasp that does
    not is named on stderr and has replay_ok = false in results.parquet."""
    from pfc_rs import graspdb
    from pfc_rs import grid as grid_mod

    opts = _mesh_options(units, scale, up, allow_open, allow_any_size, allow_mismatch)
    model = _error_model(full, grid)
    grasps = _read_db(db)
    ids = list(dict.fromkeys(g.object_id for g in grasps))
    units_of = {g.object_id: g.metadata.get("units", "m") for g in grasps}
    objs = _resolve_objects(ids, objects_dir, units_of, opts, graspdb.object_fingerprints(grasps))
    t0 = time.perf_counter()
    res = _evaluate(
        grasps,
        objs,
        out,
        model,
        mode,
        quiet,
        {
            "database": str(db.resolve()),
            "objects": str(objects_dir.resolve()) if objects_dir else "built-in",
            "units": units,
            "scale": scale,
            "up": list(up) if up else None,
            "allow_open": allow_open,
            "allow_any_size": allow_any_size,
            "allow_mesh_mismatch": allow_mismatch,
        },
        ray_address,
        cpus_per_task,
    )
    reused = grid_mod.last_run.get("reused", 0)
    again = f" ({reused} reused from the earlier run in {out}, {len(res) - reused} computed)" if reused else ""
    click.echo(
        f"evaluated {len(res)} grasps x {len(model)} poses in {time.perf_counter() - t0:.1f} s{again}; "
        f"results in {out / RESULTS_FILE}"
    )


@cli.command()
@click.argument("results", type=click.Path(path_type=Path))
@click.option(
    "--by", type=click.Choice(["pfc", "epsilon", "radius"]), default="pfc", show_default=True, help="Ranking key."
)
@click.option("--top", type=click.IntRange(1), default=None, help="Only the best N grasps per object.")
@click.option(
    "--csv", "csv_out", type=click.Path(path_type=Path), default=None, help="Also write the ranked table as CSV."
)
def rank(results: Path, by: str, top: int | None, csv_out: Path | None) -> None:
    """Rank the grasps of each object in RESULTS (a run directory or results file) and print
    the paper's statistics.

    radius is the robustness radius: the smallest normalised pose error ||(dx/10 mm,
    dy/10 mm, dtheta/20 deg)|| among the evaluated poses that are not force closure;
    inf = no evaluated pose fails."""
    import polars as pl

    from pfc_rs import analysis

    df = _load_results(results)
    _warn_replays(df, results)
    if by == "radius" and "radius" not in df.columns:
        raise PfcError(f"results {results}: no radius column; rank by pfc or epsilon")
    r = analysis.rank(df, by)
    if top:
        r = r.filter(pl.col("rank") <= top)
    _print_table(r)
    click.echo(analysis.format_statistics(analysis.statistics(df)))
    if csv_out is not None:
        csv_out.parent.mkdir(parents=True, exist_ok=True)
        tmp = csv_out.with_name(csv_out.name + ".tmp")
        r.write_csv(tmp)
        os.replace(tmp, csv_out)


def _warn_replays(df, where) -> None:
    """Say so when results hold grasps whose replay did not reproduce their stored epsilon."""
    import polars as pl

    if "replay_ok" not in df.columns:
        return
    bad = df.filter(pl.col("replay_ok") == False)  # noqa: E712
    if bad.height:
        ids = ", ".join(bad["grasp_id"].head(5).to_list()) + (", ..." if bad.height > 5 else "")
        _warn(
            f"{where}: {bad.height} of {df.height} grasps did not reproduce their stored epsilon when replayed "
            f"({ids}; column replay_ok): their P(fc) may be for another mesh"
        )


@cli.command()
@click.argument("results", type=click.Path(path_type=Path))
@click.option("--out", "out", type=click.Path(path_type=Path), required=True, help="Report directory (created).")
@click.option(
    "--db",
    "db",
    type=click.Path(path_type=Path),
    default=None,
    help="Grasp database for renderings (default: the run's, if recorded).",
)
@click.option(
    "--objects",
    "objects_dir",
    type=click.Path(path_type=Path),
    default=None,
    help="Object meshes for renderings (default: the run's).",
)
@_quiet
def report(results: Path, out: Path, db: Path | None, objects_dir: Path | None, quiet: bool) -> None:
    """Write OUT/report.html (self-contained) and OUT/report.md with tables and figures."""
    from pfc_rs import graspdb

    df = _load_results(results)
    _warn_replays(df, results)
    run = results if results.is_dir() else None
    meta = _read_json(run / RUN_FILE) if run is not None and (run / RUN_FILE).exists() else {}
    db = db or (Path(meta["database"]) if meta.get("database") else None)
    objs = grasps = None
    if db is not None and db.exists():
        grasps = _read_db(db)
        if objects_dir is None and meta.get("objects") not in (None, "built-in"):
            objects_dir = Path(meta["objects"])
        ids = [o for o in dict.fromkeys(g.object_id for g in grasps) if o in set(df["object"].to_list())]
        # The meshes as the run read them (its --units/--scale/--up and --allow-* choices); renderings only.
        opts = MeshOptions(
            meta.get("units"),
            meta.get("scale"),
            tuple(meta["up"]) if meta.get("up") else None,
            True,
            True,
            bool(meta.get("allow_mesh_mismatch")),
        )
        objs = _resolve_objects(
            ids,
            objects_dir,
            {g.object_id: g.metadata.get("units", "m") for g in grasps},
            opts,
            graspdb.object_fingerprints(grasps),
            refuse_open=False,
        )
    paths = _report(df, out, run, objs, grasps, quiet)
    click.echo(f"wrote {paths['html']} (self-contained) and {paths['markdown']}")


@cli.command()
@_hand_opt
@click.argument("grasp_id")
@click.option("--db", "db", type=click.Path(path_type=Path), required=True, help="Grasp database.")
@click.option(
    "--objects",
    "objects_dir",
    type=click.Path(path_type=Path),
    default=None,
    help="Object meshes (default: built-in objects).",
)
@click.option("--out", "out", type=click.Path(path_type=Path), required=True, help="PNG to write.")
@_mesh_opts(recorded=True)
@click.option("--dx", "dx_mm", type=float, default=10.0, show_default=True, help="Perturbation dx (mm), right panel.")
@click.option("--dy", "dy_mm", type=float, default=0.0, show_default=True, help="Perturbation dy (mm).")
@click.option("--dtheta", "dtheta_deg", type=float, default=20.0, show_default=True, help="Perturbation theta (deg).")
@click.option(
    "--html",
    "html_out",
    type=click.Path(path_type=Path),
    default=None,
    help="Also write an interactive, self-contained 3-D view (HTML).",
)
def show(
    grasp_id: str,
    db: Path,
    objects_dir: Path | None,
    out: Path,
    units: str | None,
    scale: float | None,
    up,
    allow_open: bool,
    allow_any_size: bool,
    allow_mismatch: bool,
    dx_mm: float,
    dy_mm: float,
    dtheta_deg: float,
    html_out: Path | None,
) -> None:
    """Render grasp GRASP_ID as planned and perturbed (the paper's Fig. 1) to a PNG."""
    import numpy as np

    from pfc_rs import figures, graspdb
    from pfc_rs.planner import replay

    opts = _mesh_options(units, scale, up, allow_open, allow_any_size, allow_mismatch)
    grasps = _read_db(db)
    g = next((x for x in grasps if x.grasp_id == grasp_id), None)
    if g is None:
        raise PfcError(f"grasp {grasp_id!r} is not in {db} (it has {', '.join(x.grasp_id for x in grasps[:5])}...)")
    _check_hand([g])
    mates = [x for x in grasps if x.object_id == g.object_id]
    obj = _resolve_objects(
        [g.object_id],
        objects_dir,
        {g.object_id: g.metadata.get("units", "m")},
        opts,
        graspdb.object_fingerprints(mates),
        refuse_open=False,
    )[g.object_id]
    eps = replay(_hand(), obj, g)["epsilon"]
    if graspdb.replay_matches(eps, g.planned_epsilon) is False:
        _warn(
            f"grasp {g.grasp_id}: its unperturbed replay gives epsilon {eps:.6g}, the database stores "
            f"{g.planned_epsilon:.6g}: the rendering may not show the grasp as planned"
        )
    p = (dx_mm * 1e-3, dy_mm * 1e-3, float(np.radians(dtheta_deg)))
    figures.render_grasp(_hand(), obj, g, out, perturbation=p)
    msg = f"wrote {out}"
    if html_out is not None:
        figures.grasp_html(_hand(), obj, g, html_out)
        msg += f" and {html_out}"
    click.echo(msg)


STUDY_TITLE = "P(fc) study at the paper's scale"


def _rewrite_run_report(run: Path, results, objs: dict, grasps: list, quiet: bool) -> Path | None:
    """Rewrite the report a demo or study wrote beside ``run`` (``run/../report``), now with
    the lift section; None when there is none (a run from ``pfc evaluate``: use ``pfc report``)."""
    from pfc_rs import report

    rep = run.parent / "report"
    if not (rep / "report.html").exists():
        return None
    if (run.parent / "timing.json").exists():  # pfc study's layout
        poses = _run_poses(run)
        params = _read_json(run / RUN_FILE)
        params["timing"] = _read_json(run.parent / "timing.json").get("invocations", [])
        report.write_report(
            results, rep, poses=poses, parameters=params, title=STUDY_TITLE, study=True, lift=report.lift_dir_of(run)
        )
    else:
        _report(results, rep, run, objs, grasps, quiet)
    return rep / "report.html"


@cli.command("lift")
@click.argument("source", type=click.Path(path_type=Path))
@click.option(
    "--objects",
    "objects_dir",
    type=click.Path(path_type=Path),
    default=None,
    help="Object meshes (default: the run's, else built-in objects).",
)
@click.option(
    "--out",
    "out",
    type=click.Path(path_type=Path),
    default=None,
    help="Lift directory (default: RUN/lift; for a database, <db stem>_lift beside it). A rerun resumes.",
)
@click.option(
    "--trials",
    "n_trials",
    type=click.IntRange(1, 1000),
    default=10,
    show_default=True,
    help="Trials per grasp (the paper: up to 10).",
)
@click.option(
    "--grasps",
    "which",
    type=click.Choice(["best", "all"]),
    default=None,
    help="best: each object's epsilon-best and P(fc)-best grasp (the default for a run); all: every grasp "
    "(the default for a database).",
)
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the pose errors.")
@click.option("--workers", type=click.IntRange(1), default=None, help="Processes (default: the CPU count).")
@click.option(
    "--density",
    type=click.FloatRange(min=0, min_open=True),
    default=None,
    help="Object density in kg/m^3 (default: LiftOptions.density_kg_m3, 500).",
)
@click.option(
    "--render/--no-render",
    "render",
    default=True,
    show_default=True,
    help="Render a held and a failed trial (headless; skipped with a message without OpenGL).",
)
@click.option(
    "--ray",
    "ray_address",
    default=None,
    is_flag=False,
    flag_value="",
    metavar="[ADDRESS]",
    help="Run the trials on a Ray cluster, one grasp per task (ADDRESS host:port, 'auto', or nothing for "
    "Ray's default); the same results as local processes.",
)
@_quiet
def lift_cmd(
    source: Path,
    objects_dir: Path | None,
    out: Path | None,
    n_trials: int,
    which: str | None,
    seed: int,
    workers: int | None,
    density: float | None,
    render: bool,
    ray_address: str | None,
    quiet: bool,
) -> None:
    """The paper's lift test (Sec. IV) in MuJoCo, on a P(fc) run (RUN) or a grasp database (DB).

    Each grasp is executed in physics on its object resting on a table under pose errors
    drawn from the error model, lifted 15 cm and held 2 s (pfc_rs.lift; needs the `lift`
    extra). Writes trials.parquet, grasps.parquet, report.md/.html (Table I from physics)
    into the lift directory."""
    from pfc_rs import graspdb
    from pfc_rs import lift as lifting

    results, meta = None, {}
    if source.is_dir():
        results = _load_results(source)
        meta = _read_json(source / RUN_FILE) if (source / RUN_FILE).exists() else {}
        if not meta.get("database"):
            raise PfcError(f"{source}: the run records no grasp database ({RUN_FILE})")
        db, out = Path(meta["database"]), out or source / "lift"
        if (
            objects_dir is None
            and meta.get("objects") not in (None, "built-in")
            and Path(str(meta["objects"])).is_dir()
        ):
            objects_dir = Path(meta["objects"])
    else:
        db, out = source, out or source.with_name(source.stem + "_lift")
    grasps = _read_db(db)
    if results is not None:
        grasps = [g for g in grasps if g.grasp_id in set(results["grasp_id"].to_list())]
    ids = list(dict.fromkeys(g.object_id for g in grasps))
    opts = MeshOptions(
        meta.get("units"),
        meta.get("scale"),
        tuple(meta["up"]) if meta.get("up") else None,
        bool(meta.get("allow_open")),
        bool(meta.get("allow_any_size")),
        bool(meta.get("allow_mesh_mismatch")),
    )
    objs = _resolve_objects(
        ids,
        objects_dir,
        {g.object_id: g.metadata.get("units", "m") for g in grasps},
        opts,
        graspdb.object_fingerprints(grasps),
    )
    options = lifting.LiftOptions() if density is None else lifting.LiftOptions(density_kg_m3=density)
    t0 = time.perf_counter()
    try:
        trials, _ = lifting.run_lift(
            grasps,
            objs,
            out,
            results=results,
            which=which or ("best" if results is not None else "all"),
            options=options,
            n_trials=n_trials,
            seed=seed,
            workers=workers,
            progress=False if quiet else None,
            meta={"source": str(source.resolve()), "database": str(db.resolve())},
            **({} if ray_address is None else {"executor": "ray", "address": ray_address or None}),
        )
    except ImportError as e:
        raise PfcError(f'{e} (pip install "pfc_rs[lift]")') from None
    wall = time.perf_counter() - t0
    renders = []
    if render:
        paths, msg = lifting.render_examples(trials, objs, grasps, out / "figures", options=options)
        renders = [p for p in paths if p is not None and str(p).endswith(".png")]
        _say(f"pfc: {msg}")
    sec = lifting.write_report(out, renders=renders)
    for line in sec["lines"]:
        click.echo(line)
    if results is not None and out.resolve() == (source / "lift").resolve():
        rewritten = _rewrite_run_report(source, results, objs, grasps, quiet)
        if rewritten is not None:
            _say(f"pfc: added the lift test to {rewritten}")
    click.echo(
        f"{trials.height} trials of {trials['grasp_id'].n_unique()} grasps in {wall:.0f} s "
        f"({trials['wall_s'].sum() / max(trials.height, 1):.2f} core-s per trial); outputs in {out}/: trials.parquet, "
        f"grasps.parquet, report.md, report.html"
    )


@cli.command("import-graspit")
@click.argument("files", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option(
    "--out", "out", type=click.Path(path_type=Path), required=True, help="Grasp database to write (.parquet)."
)
@click.option("--allow-other-hands", is_flag=True, help="Accept non-Barrett robots (world files and CSV records).")
def import_graspit(files: tuple[Path, ...], out: Path, allow_other_hands: bool) -> None:
    """Import GraspIt! world files (.xml) and CGDB-style CSV files into a grasp database."""
    from pfc_rs import graspit_io

    grasps = []
    for f in files:
        if not f.exists():
            raise PfcError(f"{f}: no such file")
        if f.suffix.lower() == ".csv":
            grasps += graspit_io.read_cgdb_csv(f, allow_other_hands=allow_other_hands)
        else:
            grasps.append(graspit_io.read_world(f, allow_other_hands=allow_other_hands))
    if not grasps:
        raise PfcError("no grasps in the input files; nothing written")
    _atomic_db(out, grasps)
    click.echo(f"wrote {len(grasps)} grasps to {out}")


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``pfc`` and ``python -m pfc_rs``: returns the exit code."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("default")
            warnings.showwarning = lambda message, *a, **k: _warn(str(message).removeprefix("pfc_rs.grid: "))
            rv = cli.main(args=argv, prog_name="pfc", standalone_mode=False)
        return rv if isinstance(rv, int) else 0
    except click.exceptions.Exit as e:
        return e.exit_code
    except click.ClickException as e:
        _say(f"pfc: error: {' '.join(e.format_message().split())}")
        return e.exit_code
    except click.exceptions.Abort:
        _say("pfc: interrupted (finished grasps of a run are kept; rerun to resume)")
        return 130
    except KeyboardInterrupt:
        _say("pfc: interrupted (finished grasps of a run are kept; rerun to resume)")
        return 130
    except (ValueError, OSError, KeyError) as e:
        msg = " ".join(str(e).split()) or type(e).__name__
        _say(f"pfc: error: {msg}")
        return 1
    except Exception as e:  # noqa: BLE001 - a bug: still one line, the traceback on request
        if os.environ.get("PFC_DEBUG"):
            raise
        _say(f"pfc: internal error: {type(e).__name__}: {' '.join(str(e).split())} (PFC_DEBUG=1 for the traceback)")
        return 3


if __name__ == "__main__":
    sys.exit(main())
