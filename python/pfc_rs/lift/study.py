"""Many lift trials: pose errors per object, parallel processes, resumable Parquet parts.

Layout of a lift directory (by default ``RUN/lift/`` next to a P(fc) run)::

    lift.json          settings, seed, trials per grasp, which grasps, status
    parts/<key>.parquet  the trials of one grasp (key: SHA-256 of everything they depend on)
    trials.parquet     one row per trial (every grasp of this lift run, in order)
    grasps.parquet     one row per grasp: success counts and rates, the P(fc) run's columns

A rerun with the same settings reuses every part whose key matches (a changed grasp, mesh,
seed, trial count or setting gives a new key, so nothing stale is mixed in).
"""

from __future__ import annotations

import concurrent.futures as cf
import hashlib
import json
import os
import zlib
from pathlib import Path

import numpy as np
import polars as pl

from pfc_rs.graspdb import PARQUET_READ_ERRORS
from pfc_rs.lift.options import LiftOptions

TRIALS_FILE, GRASPS_FILE, CONFIG_FILE = "trials.parquet", "grasps.parquet", "lift.json"

_SCHEMA = {
    "object": pl.String,
    "grasp_id": pl.String,
    "trial": pl.Int64,
    "dx_mm": pl.Float64,
    "dy_mm": pl.Float64,
    "dtheta_deg": pl.Float64,
    "status": pl.String,
    "success": pl.Boolean,
    "slip_m": pl.Float64,
    "height_gain_m": pl.Float64,
    "n_contacts": pl.Int64,
    "n_contact_links": pl.Int64,
    "n_contacts_closed": pl.Int64,
    "t_loss_s": pl.Float64,
    "max_penetration_m": pl.Float64,
    "approach_contact": pl.Boolean,
    "phase2b_ran": pl.Boolean,
    "close_time_s": pl.Float64,
    "sim_time_s": pl.Float64,
    "steps": pl.Int64,
    "wall_s": pl.Float64,
    "kinematic_fc": pl.Boolean,
    "kinematic_epsilon": pl.Float64,
    "kinematic_status": pl.String,
}


def perturbations(object_id: str, n: int, seed: int = 0) -> np.ndarray:
    """The ``n`` pose errors (rows dx_mm, dy_mm, dtheta_deg) of an object's trials: uniform
    over the paper's box (:meth:`pfc_rs.grid.ErrorModel.uniform`), seeded by ``seed`` and the
    object id, so both grasps of an object see the same errors (as in the paper, Sec. IV)."""
    from pfc_rs.grid import ErrorModel

    s = zlib.crc32(f"{int(seed)}/{object_id}".encode())
    p = ErrorModel.uniform(int(n), seed=s).poses()
    return np.stack([p["dx_mm"].to_numpy(), p["dy_mm"].to_numpy(), p["dtheta_deg"].to_numpy()], axis=1)


def _grasp_json(g) -> str:
    from pfc_rs import graspdb

    return graspdb.grasp_to_json(g, indent=None)


def task_key(options: LiftOptions, loaded, grasp, errors: np.ndarray) -> str:
    """SHA-256 of everything a grasp's trials depend on."""
    from pfc_rs.lift.scene import mesh_digest

    h = hashlib.sha256()
    h.update(options.digest().encode())
    h.update(mesh_digest(loaded.vertices, loaded.faces).encode())
    h.update(np.asarray(loaded.up, dtype=np.float64).tobytes())
    h.update(_grasp_json(grasp).encode())
    h.update(np.ascontiguousarray(errors, dtype=np.float64).tobytes())
    return h.hexdigest()


# one scene per object and process
_SCENES: dict = {}


def _scene_for(loaded, options: LiftOptions, cache, parts=None):
    from pfc_rs.lift.scene import build_scene, mesh_digest
    from pfc_rs.pipeline import GraspObject, Hand

    key = (mesh_digest(loaded.vertices, loaded.faces), tuple(loaded.up), options.digest())
    if key not in _SCENES:
        _SCENES.clear()  # objects come in order: keep one
        hand, obj = Hand.barrett(), GraspObject(loaded)
        _SCENES[key] = (hand, obj, build_scene(hand, obj, options, cache=cache, parts=parts))
    return _SCENES[key]


def _run_task(loaded, object_id: str, grasp, errors: np.ndarray, options: LiftOptions, cache, parts=None) -> list[dict]:
    from pfc_rs.lift.trial import run_trial

    hand, obj, scene = _scene_for(loaded, options, cache, parts)
    rows = []
    for i, (dx, dy, dt) in enumerate(errors):
        r = run_trial(scene, hand, obj, grasp, (dx * 1e-3, dy * 1e-3, np.radians(dt)))
        rows.append(
            dict(
                r,
                object=object_id,
                grasp_id=grasp.grasp_id,
                trial=i,
                dx_mm=float(dx),
                dy_mm=float(dy),
                dtheta_deg=float(dt),
            )
        )
    return rows


def _frame(rows: list[dict]) -> pl.DataFrame:
    cols = {k: [r.get(k) for r in rows] for k in _SCHEMA}
    return pl.DataFrame(cols, schema=_SCHEMA)


def _write(path: Path, df: pl.DataFrame) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    df.write_parquet(tmp)
    os.replace(tmp, path)


#: Executors of :func:`lift_grasps`: processes on this machine, or tasks on a Ray cluster.
EXECUTORS = ("local", "ray")
#: Ray tasks in flight per cluster CPU (keeps every worker busy between results).
RAY_IN_FLIGHT_PER_CPU = 2


def _run_ray(todo: list, o: LiftOptions, cache, parts: dict, address: str | None, finish) -> None:
    """Every task of ``todo`` on a Ray cluster, one grasp per task (one CPU each): the
    object's mesh and convex parts are put in the object store once, so every node simulates
    the driver's decomposition, and results are recorded by the driver as they arrive (the
    same parts files as a local run). Connects to ``address`` (None: Ray's default) unless
    Ray is initialised already; disconnects afterwards only if it connected."""
    import logging

    try:
        import ray
    except ImportError:
        raise ImportError('executor="ray" needs Ray: pip install "pfc_rs[ray]" (or ray>=2.40)') from None
    connected = not ray.is_initialized()
    if connected:
        try:
            ray.init(address=address, logging_level=logging.WARNING)
        except ConnectionError:
            where = f"at {address!r}" if address not in (None, "auto") else "running on this machine"
            raise ConnectionError(
                f"no Ray cluster {where}: start one (`ray start --head`), give its address "
                "(--ray HOST:PORT), or give --ray without an address to start a local one"
            ) from None
    try:
        task = ray.remote(_run_task).options(num_cpus=1, max_retries=5, retry_exceptions=False)
        refs: dict[int, tuple] = {}
        for t in todo:
            k = id(t[2])
            if k not in refs:
                refs[k] = (ray.put(t[2].loaded), ray.put(parts[k]))
        window = RAY_IN_FLIGHT_PER_CPU * max(1, int(ray.cluster_resources().get("CPU", 1)))
        queue, pending = list(todo), {}
        try:
            while queue or pending:
                while queue and len(pending) < window:
                    t = queue.pop(0)
                    lo, pa = refs[id(t[2])]
                    pending[task.remote(lo, t[1], t[3], t[4], o, cache, pa)] = t
                ready, _ = ray.wait(list(pending), num_returns=1)
                for r in ready:
                    finish(pending.pop(r), ray.get(r))
        except BaseException:
            for r in pending:
                ray.cancel(r, force=True)
            raise
    finally:
        if connected:
            ray.shutdown()


def lift_grasps(
    items,
    options: LiftOptions | None = None,
    *,
    n_trials: int = 10,
    seed: int = 0,
    out_dir=None,
    workers: int | None = None,
    progress: bool | None = None,
    cache=None,
    executor: str = "local",
    address: str | None = None,
) -> pl.DataFrame:
    """Lift trials of many grasps; returns one row per trial (columns: object, grasp_id,
    trial, dx_mm, dy_mm, dtheta_deg, then :func:`pfc_rs.lift.run_trial`'s record).

    ``items``: ``[(object_id, GraspObject, [grasp records]), ...]`` (Barrett records of the
    grasp database). Each object gets ``n_trials`` pose errors from :func:`perturbations`
    (``seed``), shared by its grasps. ``workers`` processes (default: the CPU count; 1 runs
    in this process); each grasp's trials run in one process, in order, so results do not
    depend on ``workers``. ``out_dir``: write and reuse ``parts/`` there (resumable; see
    the module doc) and ``trials.parquet``. ``cache``: the CoACD cache directory
    (:func:`pfc_rs.lift.scene.cache_dir`). ``executor="ray"``: one task per grasp on a Ray
    cluster at ``address`` (None: Ray's default) instead of local processes; the same
    trials, bit for bit (every node gets this process's convex decomposition)."""
    from pfc_rs.lift.scene import decompose
    from pfc_rs.progress import Progress

    o = options or LiftOptions()
    out = None if out_dir is None else Path(out_dir)
    tasks = []
    for oid, obj, grasps in items:
        errs = perturbations(oid, n_trials, seed)
        for g in grasps:
            tasks.append((task_key(o, obj.loaded, g, errs), oid, obj, g, errs))
    done: dict[str, pl.DataFrame] = {}
    todo = []
    for t in tasks:
        p = None if out is None else out / "parts" / f"{t[0][:32]}.parquet"
        if p is not None and p.exists():
            try:
                done[t[0]] = pl.read_parquet(p)
                continue
            except PARQUET_READ_ERRORS:  # a damaged part is recomputed
                pass
        todo.append(t)
    if executor not in EXECUTORS:
        raise ValueError(f"executor must be one of {EXECUTORS}, got {executor!r}")
    parts: dict[int, list] = {}
    for _, _, obj, _, _ in todo:  # decompose once, here, so workers only read the cache
        if id(obj) not in parts:
            parts[id(obj)] = decompose(obj.loaded.mesh, o, cache)
    n_workers = max(1, min(workers or os.cpu_count() or 1, len(todo) or 1))
    with Progress(len(tasks) * n_trials, "trials", quiet=(not progress) if progress is not None else None) as bar:
        bar.update(len(done) * n_trials)

        def finish(t, rows):
            df = _frame(rows)
            if out is not None:
                _write(out / "parts" / f"{t[0][:32]}.parquet", df)
            done[t[0]] = df
            bar.update(n_trials)

        if executor == "ray" and todo:
            _run_ray(todo, o, cache, parts, address, finish)
        elif n_workers == 1:
            for t in todo:
                finish(t, _run_task(t[2].loaded, t[1], t[3], t[4], o, cache))
        else:
            import multiprocessing as mp

            with cf.ProcessPoolExecutor(max_workers=n_workers, mp_context=mp.get_context("spawn")) as pool:
                futs = {pool.submit(_run_task, t[2].loaded, t[1], t[3], t[4], o, cache): t for t in todo}
                for f in cf.as_completed(futs):
                    finish(futs[f], f.result())
    frames = [done[t[0]] for t in tasks]
    trials = pl.concat(frames, how="vertical_relaxed") if frames else _frame([])
    if out is not None:
        _write(out / TRIALS_FILE, trials)
    return trials


def reachability(grasps: list, objects: dict, options: LiftOptions | None = None, cache=None) -> dict[str, bool]:
    """``{grasp_id: the planned motion clears the table}`` (:func:`pfc_rs.lift.trial.table_reachable`)."""
    from pfc_rs.lift.scene import build_scene
    from pfc_rs.lift.trial import table_reachable
    from pfc_rs.pipeline import Hand

    hand, out, scenes = Hand.barrett(), {}, {}
    for g in grasps:
        if g.object_id not in scenes:
            # Only the hand against the table matters here: the convex hull spares CoACD.
            scenes[g.object_id] = build_scene(hand, objects[g.object_id], options, cache=cache, hull_only=True)
        out[g.grasp_id] = table_reachable(scenes[g.object_id], hand, objects[g.object_id], g)
    return out


def select_grasps(
    grasps: list, results: pl.DataFrame | None, which: str = "best", reachable: dict | None = None
) -> tuple[list, dict]:
    """The grasps to lift and each one's role: ``which="best"`` (needs P(fc) results): per
    object the epsilon-best and the P(fc)-best grasp (:func:`pfc_rs.analysis.best_choices`)
    among the grasps whose motion clears the table (``reachable``, when given: as the
    paper's experimenters could only try those); ``"all"``: every grasp. Roles:
    ``{grasp_id: "epsilon_best" | "pfc_best" | "both" | ""}``."""
    from pfc_rs import analysis

    role: dict[str, str] = {g.grasp_id: "" for g in grasps}
    if results is not None and reachable is not None:
        results = results.filter(pl.col("grasp_id").is_in([k for k, v in reachable.items() if v]))
    if results is not None and results.height:
        for r in analysis.best_choices(results).iter_rows(named=True):
            e, p = r["best_by_epsilon"], r["best_by_pfc"]
            if e == p:
                role[e] = "both"
            else:
                role[e], role[p] = "epsilon_best", "pfc_best"
    if which == "best":
        if results is None:
            raise ValueError(
                "lifting the epsilon-best and P(fc)-best grasps needs a P(fc) run (results); use which='all'"
            )
        chosen = [g for g in grasps if role.get(g.grasp_id)]
    elif which == "all":
        chosen = list(grasps)
    else:
        raise ValueError(f"which must be 'best' or 'all', got {which!r}")
    return chosen, role


def run_lift(
    grasps: list,
    objects: dict,
    out_dir,
    *,
    results: pl.DataFrame | None = None,
    which: str = "best",
    options: LiftOptions | None = None,
    n_trials: int = 10,
    seed: int = 0,
    workers: int | None = None,
    progress: bool | None = None,
    cache=None,
    meta: dict | None = None,
    executor: str = "local",
    address: str | None = None,
) -> tuple[pl.DataFrame, pl.DataFrame]:
    """The lift study of a grasp database (``grasps``, records) on ``objects``
    (``{object_id: GraspObject}``), optionally with its P(fc) ``results``: selects the grasps
    (:func:`select_grasps`), runs :func:`lift_grasps` into ``out_dir`` and writes
    ``grasps.parquet`` (per-grasp summary, :func:`pfc_rs.lift.summarize`) and ``lift.json``.
    ``executor``/``address``: as :func:`lift_grasps`. Returns (trials, grasp summary)."""
    from pfc_rs import graspdb
    from pfc_rs.lift.analysis import summarize

    o = options or LiftOptions()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    reach = reachability([g for g in grasps if g.object_id in objects], objects, o, cache)
    chosen, role = select_grasps(grasps, results, which, reach)
    if not chosen:
        raise ValueError("no grasp to lift (with --grasps best: no grasp whose motion clears the table)")
    by_obj: dict[str, list] = {}
    for g in chosen:
        if g.object_id not in objects:
            raise ValueError(f"grasp {g.grasp_id}: object {g.object_id!r} not given")
        by_obj.setdefault(g.object_id, []).append(g)
    planned_on_table = {}
    for oid, gs in by_obj.items():
        # MuJoCo's table is the object's support plane (normal obj.up): a grasp planned on
        # a table must have been planned on that one.
        planned_on_table[oid] = graspdb.common_support_plane(gs, objects[oid].up) is not None
    config = {
        "options": o.to_dict(),
        "n_trials": n_trials,
        "seed": seed,
        "which": which,
        "n_grasps": len(chosen),
        "objects": sorted(by_obj),
        "n_grasps_unreachable": sum(not v for v in reach.values()),
        "n_grasps_checked": len(reach),
        "objects_planned_on_table": sorted(k for k, v in planned_on_table.items() if v),
        "objects_without_reachable_grasp": sorted(
            {g.object_id for g in grasps if g.object_id in objects} - set(by_obj)
        ),
        **(meta or {}),
    }
    _write_json(out / CONFIG_FILE, dict(config, status="partial"))
    trials = lift_grasps(
        [(oid, objects[oid], gs) for oid, gs in by_obj.items()],
        o,
        n_trials=n_trials,
        seed=seed,
        out_dir=out,
        workers=workers,
        progress=progress,
        cache=cache,
        executor=executor,
        address=address,
    )
    # Without a P(fc) run the database's planned epsilon still goes beside each grasp.
    known = (
        results
        if results is not None
        else pl.DataFrame(
            {"grasp_id": [g.grasp_id for g in chosen], "planned_epsilon": [g.planned_epsilon for g in chosen]},
            schema={"grasp_id": pl.String, "planned_epsilon": pl.Float64},
        )
    )
    summary = summarize(trials, known, role)
    summary = summary.with_columns(
        pl.Series("table_reachable", [reach.get(g) for g in summary["grasp_id"]], dtype=pl.Boolean)
    )
    _write(out / GRASPS_FILE, summary)
    _write_json(out / CONFIG_FILE, dict(config, status="complete"))
    return trials, summary


def _write_json(path: Path, d: dict) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(d, indent=2, default=str))
    os.replace(tmp, path)


def read_lift(lift_dir) -> tuple[pl.DataFrame, pl.DataFrame, dict]:
    """(trials, grasp summary, lift.json) of a finished lift directory; a ValueError naming
    what is missing otherwise."""
    d = Path(lift_dir)
    missing = [f for f in (TRIALS_FILE, GRASPS_FILE, CONFIG_FILE) if not (d / f).exists()]
    if missing:
        raise ValueError(f"{d}: not a finished lift run ({', '.join(missing)} missing; rerun `pfc lift` to resume)")
    return pl.read_parquet(d / TRIALS_FILE), pl.read_parquet(d / GRASPS_FILE), json.loads((d / CONFIG_FILE).read_text())
