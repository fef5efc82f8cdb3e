"""Database-scale pose-error grids on a Ray cluster (``pfc_rs.grid.evaluate(..., executor="ray")``).

The paper notes that with cluster computing the analysis can cover a whole grasp database
off-line. Here one Ray task evaluates one grasp's grid (or one chunk of the poses of a very
large grid) with the same Rust evaluator as a local run, on as many threads as the task
reserved CPUs. Results come back to the driver, which alone writes the part files and the
manifest, so the Parquet layout, the resume logic and the values are exactly those of a
local run.

- Meshes travel once per node: each object's ``(vertices, faces)`` is put in Ray's object
  store once; a worker process fetches it and builds the BVH only on its first task for
  that object, then keeps the scene in a small cache.
- Faults: a task whose worker process or node dies is retried by Ray (``MAX_RETRIES``);
  the driver records each grasp once, when its last chunk arrives, so nothing is lost or
  counted twice. Ctrl-C cancels the tasks in flight and keeps every finished grasp.
- Backpressure: at most ``IN_FLIGHT_PER_CPU`` tasks per cluster CPU are submitted at a time,
  so a database of any size holds only a window of results in the driver.

Workers need the same ``pfc_rs`` version as the driver (install the wheel on every node,
or pass a Ray ``runtime_env``): the driver checks it on every result.
"""

from __future__ import annotations

import collections
import logging
import math
import os
from collections.abc import Callable
from typing import Any

import numpy as np

from pfc_rs import _core, grid

#: Poses per task: grids up to this size are one task per grasp (the paper's 18,081-pose
#: grid is ~5 s of work for one core, well above Ray's per-task overhead); larger grids
#: are split into chunks of this many poses.
POSES_PER_TASK = 32_768
#: Retries of a task whose worker died (Ray's ``max_retries``).
MAX_RETRIES = 5
#: Tasks submitted per cluster CPU at a time (keeps every worker busy between results).
IN_FLIGHT_PER_CPU = 2
#: Scenes (object BVHs) a worker process keeps.
SCENE_CACHE_SIZE = 4

# Worker-process cache: (mesh SHA-256, hand key) -> GridScene, least recently used first.
_SCENES: collections.OrderedDict[tuple[str, str], Any] = collections.OrderedDict()

#: What the last :func:`run` in this process did: ``tasks`` (results received),
#: ``worker_pids`` (worker processes that returned them), ``scene_builds`` (BVHs built by
#: those workers: at most one per worker and object when the cache works).
last_run: dict[str, Any] = {}


def _scene(mesh_key: str, hand: tuple[str, dict | None], mesh_box: list) -> tuple[Any, bool]:
    """The worker's scene for a mesh and hand: built on the first task that needs it, then
    reused. ``mesh_box`` holds the mesh's ObjectRef inside a list so Ray does not fetch it
    for tasks that find the scene cached. ``hand`` is ``(key, description)``: the built-in
    Barrett travels by name, any other hand as its description (rebuilt here, the same
    model bit for bit)."""
    import ray

    hand_key, description = hand
    key = (mesh_key, hand_key)
    sc = _SCENES.get(key)
    built = sc is None
    if built:
        v, f, overrides = ray.get(mesh_box[0])
        core_hand = "barrett" if description is None else _core.Hand.from_dict(description)
        sc = _core.GridScene(v, f, core_hand, **overrides)
        _SCENES[key] = sc
        while len(_SCENES) > SCENE_CACHE_SIZE:
            _SCENES.popitem(last=False)
    _SCENES.move_to_end(key)
    return sc, built


def _grid_task(
    mesh_key: str,
    hand: tuple[str, dict | None],
    mesh_box: list,
    grasp: dict,
    model: dict,
    options: dict,
    pose_range: tuple[int, int],
    detail: bool = False,
) -> tuple[dict, dict, dict]:
    """One Ray task: the poses ``pose_range`` of one grasp, on the task's CPUs. Returns the
    columns, the summary and facts about the worker (pfc_rs version, pid, BVH built)."""
    import ray

    cpus = ray.get_runtime_context().get_assigned_resources().get("CPU", 1.0)
    threads = max(1, int(math.floor(cpus)))
    sc, built = _scene(mesh_key, hand, mesh_box)
    cols, s = _core.grid_evaluate(sc, grasp, model, options, threads, 2048, None, pose_range, detail)
    return cols, s, {"version": _core.__version__, "pid": os.getpid(), "built": built}


def _ranges(n: int, per_task: int) -> list[tuple[int, int]]:
    return [(lo, min(lo + per_task, n)) for lo in range(0, n, per_task)] or [(0, 0)]


def _merge(parts: list[tuple[dict, dict]]) -> tuple[dict, dict]:
    """One grasp's chunks (in pose order) as one evaluation: columns concatenated and the
    pose statistics recomputed by the core, so the values are those of a single task."""
    if len(parts) == 1:
        return parts[0]
    cols = {
        k: ([x for c, _ in parts for x in c[k]] if k == "detail" else np.concatenate([c[k] for c, _ in parts]))
        for k in parts[0][0]
    }
    stats = _core.grid_summarize({k: v for k, v in cols.items() if k != "detail"})
    return cols, dict(parts[0][1], **stats)


def _cluster_cpus(ray) -> int:
    return max(1, int(ray.cluster_resources().get("CPU", 1)))


def run(
    jobs: list[grid._Job],
    advance: Callable[[int], None],
    *,
    address: str | None = None,
    cpus_per_task: int = 1,
    poses_per_task: int | None = None,
    **_local,
) -> None:
    """Evaluates every unfinished grasp of ``jobs`` on a Ray cluster, recording each in its
    job as it completes. Connects to ``address`` (None: Ray's default) unless Ray is already
    initialised in this process; disconnects afterwards only if it connected."""
    try:
        import ray
    except ImportError:
        raise ImportError('executor="ray" needs Ray: pip install "pfc_rs[ray]" (or ray>=2.40)') from None
    if int(cpus_per_task) < 1:
        raise ValueError(f"cpus_per_task must be >= 1, got {cpus_per_task}")
    per_task = POSES_PER_TASK if poses_per_task is None else int(poses_per_task)
    if per_task < 1:
        raise ValueError(f"poses_per_task must be >= 1 or None, got {poses_per_task}")
    units = [(j, gid, g) for j in jobs for gid, g in j.todo]
    if not units:
        return
    for j in jobs:
        if j.todo:
            j.mesh()  # refuse a scene without its mesh before touching any cluster
    connected = not ray.is_initialized()
    if connected:
        try:
            ray.init(address=address, logging_level=logging.WARNING)
        except ConnectionError:
            # Ray's own message speaks of its `--address` flag, which pfc does not have.
            where = f"at {address!r}" if address not in (None, "auto") else "running on this machine"
            raise ConnectionError(
                f"no Ray cluster {where}: start one (`ray start --head`), give its address "
                "(--ray HOST:PORT, executor address=), or give --ray without an address "
                "to start a local one"
            ) from None
    try:
        _drive(ray, jobs, units, advance, int(cpus_per_task), per_task)
    finally:
        if connected:
            ray.shutdown()


def _drive(ray, jobs, units, advance, cpus_per_task: int, per_task: int) -> None:
    task = ray.remote(_grid_task).options(num_cpus=cpus_per_task, max_retries=MAX_RETRIES, retry_exceptions=False)
    meshes: dict[int, tuple[str, list]] = {}
    hands: dict[int, tuple[str, dict | None]] = {}
    for j in jobs:
        if j.todo:
            meshes[id(j)] = (j.fingerprint(), [ray.put(j.mesh())])
            hands[id(j)] = (j.hand_key, j.hand_description)

    # Work items in submission order: (job, grasp id, grasp, chunk index, pose range).
    queue = collections.deque()
    n_chunks: dict[tuple[int, str], int] = {}
    for j, gid, g in units:
        rs = _ranges(len(j.model), per_task)
        n_chunks[(id(j), repr(gid))] = len(rs)
        queue.extend((j, gid, g, k, r) for k, r in enumerate(rs))
    window = max(2, IN_FLIGHT_PER_CPU * _cluster_cpus(ray) // cpus_per_task)
    pending: dict[Any, tuple] = {}
    chunks: dict[tuple[int, str], dict[int, tuple[dict, dict]]] = {}
    last_run.clear()
    last_run.update(tasks=0, worker_pids=set(), scene_builds=0)
    try:
        while queue or pending:
            while queue and len(pending) < window:
                j, gid, g, k, r = item = queue.popleft()
                key, box = meshes[id(j)]
                pending[task.remote(key, hands[id(j)], box, g, j.model_dict, j.opts, r, j.detail)] = item
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                j, gid, g, k, r = pending.pop(ref)
                try:
                    cols, s, worker = ray.get(ref)
                except ray.exceptions.RayTaskError as e:
                    cause = getattr(e, "cause", None)
                    raise (cause if isinstance(cause, Exception) else e) from None
                if worker["version"] != _core.__version__:
                    raise RuntimeError(
                        f"a Ray worker runs pfc_rs {worker['version']}, this driver {_core.__version__}:"
                        " install the same version on every node"
                    )
                last_run["tasks"] += 1
                last_run["worker_pids"].add(worker["pid"])
                last_run["scene_builds"] += worker["built"]
                gk = (id(j), repr(gid))
                got = chunks.setdefault(gk, {})
                got[k] = (cols, s)
                if len(got) == n_chunks[gk]:
                    j.record(gid, *_merge([got[i] for i in range(len(got))]))
                    del chunks[gk]
                advance(r[1] - r[0])  # after recording: a callback that stops the run keeps this grasp
    finally:
        for ref in pending:
            ray.cancel(ref, force=True)


grid.register_executor("ray", run)
