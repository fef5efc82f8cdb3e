"""pfc_rs on a real Ray cluster: a head and a worker node (separate processes, one CPU each)
on 127.0.0.1 inside a loopback-only network namespace, compared with in-process runs.

Ray binds the machine's non-loopback address even when told 127.0.0.1, so the cluster, its
driver and its workers run in a network namespace with only `lo` (scripts/loopback_netns.sh,
which also stops every process left in it). Without root or `ip netns` the tests skip.
"""

import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import polars as pl
import pytest
from polars.testing import assert_frame_equal

pytest.importorskip("ray")

from pfc_rs import datasets, graspdb, grid  # noqa: E402
from pfc_rs.cli import main  # noqa: E402
from pfc_rs.grid import evaluate, read_run  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
import ray_scenarios as sc  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
NETNS = ROOT / "scripts" / "loopback_netns.sh"
CLI_GRID = ["--grid", "10", "5", "20", "10"]


def _netns_unavailable() -> str | None:
    if os.geteuid() != 0:
        return "needs root to create a network namespace (ip netns add)"
    if shutil.which("ip") is None:
        return "needs iproute2's ip"
    probe = subprocess.run(["bash", str(NETNS), "true"], capture_output=True, text=True)
    if probe.returncode != 0:
        return f"cannot create a loopback-only network namespace: {probe.stderr.strip()[:200]}"
    return None


@pytest.fixture(scope="module")
def database(tmp_path_factory):
    """Two built-in objects, two planned grasps each."""
    from pfc_rs.pipeline import GraspObject, Hand
    from pfc_rs.planner import plan

    d = tmp_path_factory.mktemp("raydb")
    grasps = []
    for name in ("mug", "box"):
        b = datasets.get(name)
        grasps += plan(
            Hand.barrett(), GraspObject.from_mesh(b.mesh, b.name, up=b.up), 2, seed=3, object_id=name, quiet=True
        )
    graspdb.write_database(d / "db.parquet", grasps)
    return d / "db.parquet"


@pytest.fixture(scope="module")
def cluster_runs(tmp_path_factory, database):
    """Runs tests/ray_scenarios.py in the namespace; returns its output directory."""
    reason = _netns_unavailable()
    if reason:
        pytest.skip(reason)
    out = tmp_path_factory.mktemp("rayruns")
    proc = subprocess.Popen(
        ["bash", str(NETNS), sys.executable, str(ROOT / "tests" / "ray_scenarios.py"), str(out), str(database)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        log, _ = proc.communicate(timeout=600)
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGTERM)  # the wrapper then stops the cluster and deletes the namespace
        log, _ = proc.communicate(timeout=60)
        pytest.fail(f"the Ray scenarios did not finish in 10 minutes:\n{log[-4000:]}")
    assert proc.returncode == 0, f"ray_scenarios.py failed:\n{log[-6000:]}"
    return out


@pytest.fixture(scope="module")
def local_box(tmp_path_factory):
    """The box database evaluated in this process (rayon), as the reference."""
    out = tmp_path_factory.mktemp("local") / "box"
    evaluate("barrett", sc.box(), sc.box_grasps(), sc.BOX_MODEL, out_dir=out, progress=False)
    return out


def _manifest(run: Path) -> list[dict]:
    return [json.loads(line) for line in (run / "manifest.jsonl").read_text().splitlines() if line.strip()]


def _assert_same_run(ray_run: Path, local_run: Path) -> None:
    """Same grasps, each recorded once, same part files byte for byte, same tables."""
    mr, ml = _manifest(ray_run), _manifest(local_run)
    assert sorted(e["key"] for e in mr) == sorted(e["key"] for e in ml)
    assert len({e["key"] for e in mr}) == len(mr), "a grasp was recorded twice"
    assert {e["file"]: e["sha256"] for e in mr} == {e["file"]: e["sha256"] for e in ml}
    sr, pr = read_run(ray_run)
    sl, pl_ = read_run(local_run)
    assert_frame_equal(sr.sort("grasp_id"), sl.sort("grasp_id"))
    assert_frame_equal(
        pr.collect().sort("grasp_id", maintain_order=True), pl_.collect().sort("grasp_id", maintain_order=True)
    )
    assert (ray_run / "summary.parquet").read_bytes() == (local_run / "summary.parquet").read_bytes()


def test_cluster_is_two_nodes_on_loopback(cluster_runs):
    rep = json.loads((cluster_runs / "report.json").read_text())
    assert [n["ip"] for n in rep["nodes"]] == ["127.0.0.1", "127.0.0.1"]
    assert [n["cpus"] for n in rep["nodes"]] == [1.0, 1.0]


def test_ray_run_equals_in_process_run(cluster_runs, local_box):
    _assert_same_run(cluster_runs / "plain", local_box)
    stats = json.loads((cluster_runs / "report.json").read_text())["plain_stats"]
    # One task per grasp; each worker process built the box's BVH once, then reused it.
    assert stats["tasks"] == sc.N_BOX_GRASPS
    assert stats["scene_builds"] == stats["worker_pids"] <= sc.N_BOX_GRASPS


def test_bad_grasp_on_the_cluster_raises_the_local_error(cluster_runs, tmp_path):
    bad = sc.bad_grasps()
    with pytest.raises(Exception) as local:
        evaluate("barrett", sc.box(), bad, sc.BOX_MODEL, out_dir=tmp_path / "bad", progress=False)
    rep = json.loads((cluster_runs / "report.json").read_text())
    assert rep["bad_grasp_error"] == [type(local.value).__name__, str(local.value)]
    assert type(local.value) is ValueError and "quaternion" in str(local.value)


def test_killed_worker_is_retried_and_nothing_lost_or_doubled(cluster_runs, local_box):
    rep = json.loads((cluster_runs / "report.json").read_text())
    assert len(rep["killed_pids"]) == 1, "no busy worker was found to kill"
    _assert_same_run(cluster_runs / "killed", local_box)


def test_interrupted_ray_run_resumes_to_the_same_result(cluster_runs, local_box):
    rep = json.loads((cluster_runs / "report.json").read_text())
    assert rep["interrupted"] and 2 <= rep["done_before_resume"] < sc.N_BOX_GRASPS
    _assert_same_run(cluster_runs / "resumed", local_box)


def test_sigint_of_a_ray_driver_frees_the_cluster_and_resumes(cluster_runs, local_box):
    rep = json.loads((cluster_runs / "report.json").read_text())
    # The driver stops with KeyboardInterrupt or, rarely, Ray's core aborts during the cancel
    # (a Ray bug, see ray_scenarios.py); either way what matters is asserted below: finished
    # grasps kept, no task left running, and the resumed run identical.
    assert rep["sigint_rc"] != 0 and (rep["sigint_keyboard_interrupt"] or rep["sigint_ray_core_abort"]), (
        "the driver was not interrupted by SIGINT; its stderr ends: " + rep.get("sigint_stderr_tail", "")
    )
    assert 1 <= rep["sigint_done"] < sc.N_BOX_GRASPS
    assert rep["sigint_busy_after"] == 0, "tasks of the interrupted run kept running"
    _assert_same_run(cluster_runs / "sigint", local_box)


def test_run_started_in_process_finishes_on_the_cluster(cluster_runs, local_box):
    rep = json.loads((cluster_runs / "report.json").read_text())
    assert rep["mixed_ray_tasks"] == sc.N_BOX_GRASPS - sc.N_BOX_GRASPS // 2  # only the missing grasps
    _assert_same_run(cluster_runs / "mixed", local_box)


def test_cli_ray_run_equals_local_cli_run(cluster_runs, database, tmp_path):
    assert main(["evaluate", str(database), "--out", str(tmp_path / "cli"), *CLI_GRID, "-q"]) == 0
    ray_res = pl.read_parquet(cluster_runs / "cli" / "results.parquet")
    local_res = pl.read_parquet(tmp_path / "cli" / "results.parquet")
    rep = json.loads((cluster_runs / "report.json").read_text())
    assert ray_res.height == rep["n_grasps_db"] == 4
    assert rep["cli_rerun_unchanged"], "a rerun with a bare --ray recomputed finished grasps"
    assert_frame_equal(ray_res, local_res)
    for obj in ("mug", "box"):
        _assert_same_run(cluster_runs / "cli" / "grid" / obj, tmp_path / "cli" / "grid" / obj)


def test_chunked_grid_merges_to_the_single_task_summary(local_box):
    """Chunks of a grasp's poses, concatenated and re-summarised by the core, give the
    summary of one evaluation bit for bit (the Ray executor's merge), here in-process."""
    import numpy as np
    from pfc_rs import _core, ray_executor

    g = grid._grasp_list(sc.box_grasps())[3][1]
    scene = grid.scene("barrett", sc.box())
    opts = grid._options("epsilon", [0.0, 0.0, 1.0], None, None)
    m = sc.BOX_MODEL.to_dict()
    whole = _core.grid_evaluate(scene, g, m, opts, 2)
    parts = [
        _core.grid_evaluate(scene, g, m, opts, 1, 2048, None, r) for r in ray_executor._ranges(len(sc.BOX_MODEL), 300)
    ]
    cols, s = ray_executor._merge(parts)
    assert list(s) == list(whole[1]) and s.keys() == whole[1].keys()
    for k, v in whole[1].items():
        same = s[k] == v or (isinstance(v, float) and np.isnan(v) and np.isnan(s[k]))
        assert same, (k, s[k], v)
    for k, v in whole[0].items():
        assert np.array_equal(cols[k], v, equal_nan=True), k
    assert np.isfinite(s["mean_epsilon"])
    with pytest.raises(ValueError, match="pose_range"):
        _core.grid_evaluate(scene, g, m, opts, 1, 2048, None, (0, len(sc.BOX_MODEL) + 1))


def test_ray_executor_arguments_are_checked(local_box):
    with pytest.raises(ValueError, match="executor"):
        evaluate("barrett", sc.box(), sc.box_grasps(1), sc.BOX_MODEL, executor="dask")
    with pytest.raises(ValueError, match="GridScene"):
        evaluate(
            "barrett", grid.scene("barrett", sc.box()), sc.box_grasps(1), sc.BOX_MODEL, executor="ray", progress=False
        )


def test_lift_on_the_cluster_equals_local_processes(cluster_runs, tmp_path):
    """The MuJoCo lift trials, one grasp per Ray task over two nodes, are the local run's
    (every column but the wall time)."""
    rep = json.loads((cluster_runs / "report.json").read_text())
    if "lift_skipped" in rep:
        pytest.skip(rep["lift_skipped"])
    from pfc_rs import lift

    local = lift.lift_grasps(sc.lift_items(), n_trials=sc.LIFT_TRIALS, workers=1, progress=False, cache=tmp_path)
    remote = pl.read_parquet(cluster_runs / "lift" / "trials.parquet")
    assert remote.height == 2 * sc.LIFT_TRIALS
    assert_frame_equal(remote.drop("wall_s"), local.drop("wall_s"))
