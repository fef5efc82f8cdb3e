"""pfc_rs.grid: P(fc) over pose-error grids, invariance, determinism, Parquet runs and resume."""

import math
import os
import warnings

import numpy as np
import polars as pl
import pytest
import trimesh
from pfc_rs import _core, grid
from pfc_rs.graspdb import Grasp
from pfc_rs.grid import STATUS_NAMES, ErrorModel, evaluate, read_run, robustness_radius
from polars.testing import assert_frame_equal

# Palm looking down (-z) from above: a rotation of pi about x, quaternion (w, x, y, z) = (0, 1, 0, 0).
DOWN = [0.0, 1.0, 0.0, 0.0]
COARSE = ErrorModel.grid(20, 10, 40, 20)  # 5 x 5 x 5 = 125 poses


@pytest.fixture(scope="module")
def box():
    """A 60 x 60 x 120 mm box, top face at z = 0."""
    b = trimesh.creation.box((0.06, 0.06, 0.12))
    b.apply_translation((0.0, 0.0, -0.06))
    return b


def box_grasps(n=3):
    return [
        Grasp.from_pose(
            grasp_id=f"g{k}", position_m=[0.004 * k, 0.0, 0.05], quaternion_wxyz=DOWN, dofs=[0.0, 0.1 * k, 0.1 * k, 0.0]
        )
        for k in range(n)
    ]


def test_grid_defaults_are_the_papers():
    m = ErrorModel()
    assert len(m) == 18_081 == 21 * 21 * 41
    p = m.poses()
    for col, half in (("dx_mm", 10), ("dy_mm", 10), ("dtheta_deg", 20)):
        vals = np.unique(p[col].to_numpy())
        np.testing.assert_array_equal(vals, np.arange(-half, half + 1, dtype=float))  # exact integers
    assert p.filter((pl.col("dx_mm") == 0) & (pl.col("dy_mm") == 0) & (pl.col("dtheta_deg") == 0)).height == 1
    assert m.x_mm == (-_core.GRID_XY_HALF_RANGE_MM, _core.GRID_XY_HALF_RANGE_MM, _core.GRID_XY_STEP_MM)
    g = ErrorModel.gaussian(50, seed=4)
    assert_frame_equal(g.poses(), ErrorModel.gaussian(50, seed=4).poses())
    with pytest.raises(ValueError, match="step"):
        len(ErrorModel(x_mm=(-1.0, 1.0, 0.0)))


def test_grid_pfc_in_unit_interval_and_equals_per_pose_mean(box):
    summary, poses = evaluate("barrett", box, box_grasps(2), COARSE, mode="epsilon", per_pose=True, progress=False)
    assert summary.height == 2 and poses.height == 2 * len(COARSE)
    assert list(poses.columns) == ["grasp_id", "dx_mm", "dy_mm", "dtheta_deg", "epsilon", "fc", "n_contacts", "status"]
    per = poses.group_by("grasp_id", maintain_order=True).agg(pl.col("fc").mean().alias("mean_fc"))
    joined = summary.join(per, on="grasp_id")
    assert ((joined["p_fc"] >= 0) & (joined["p_fc"] <= 1)).all()
    np.testing.assert_array_equal(joined["p_fc"].to_numpy(), joined["mean_fc"].to_numpy())
    # fc is epsilon > delta pose by pose; shares sum to 1; the unperturbed pose is the planned one.
    assert (poses["fc"] == (poses["epsilon"] > _core.FC_DELTA)).all()
    shares = summary.select([f"share_{s}" for s in STATUS_NAMES]).sum_horizontal()
    np.testing.assert_allclose(shares.to_numpy(), 1.0)
    zero = poses.filter((pl.col("dx_mm") == 0) & (pl.col("dy_mm") == 0) & (pl.col("dtheta_deg") == 0))
    assert zero["epsilon"].to_list() == summary["planned_epsilon"].to_list()
    q = summary.select("epsilon_q05", "epsilon_q25", "epsilon_q50", "epsilon_q75", "epsilon_q95").to_numpy()
    assert (np.diff(q, axis=1) >= 0).all()
    # fc mode: same fc column, epsilon not computed (null) except -inf without contacts.
    s_fc, p_fc = evaluate("barrett", box, box_grasps(2), COARSE, mode="fc", per_pose=True, progress=False)
    assert_frame_equal(p_fc.drop("epsilon"), poses.drop("epsilon"))
    assert p_fc.filter(pl.col("status") == "ok")["epsilon"].null_count() == p_fc.filter(pl.col("status") == "ok").height
    assert s_fc["p_fc"].to_list() == summary["p_fc"].to_list()


def test_grid_deterministic_across_threads(box):
    a = evaluate("barrett", box, box_grasps(1), COARSE, mode="epsilon", per_pose=True, threads=1, progress=False)
    b = evaluate(
        "barrett", box, box_grasps(1), COARSE, mode="epsilon", per_pose=True, threads=2, progress=False, chunk=7
    )
    assert_frame_equal(a[0], b[0])
    assert_frame_equal(a[1], b[1])


def test_grid_sphere_outcome_independent_of_theta():
    """A sphere turned about its own centre is the same sphere: at a given (dx, dy) every theta
    must give the same outcome. Only the tessellation breaks the symmetry: on a level-5
    icosphere (20,480 faces, r = 40 mm) facet normals are within ~1.2 deg of the sphere's and
    the faceted surface within 0.01 mm of it, which moves each contact wrench by ~2% of its
    norm; the discrete contact selection (3 mm per-link merge, stop band of the contact
    threshold) adds jumps between nearby contact sets. Measured spread of epsilon over theta
    is <= 0.10 (epsilon up to 1.5 here); we allow 0.15, and allow fc to differ only where
    epsilon is within that band of delta."""
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=0.04)
    grasp = Grasp.from_pose(position_m=[0.0, 0.0, 0.1], quaternion_wxyz=DOWN, dofs=[0.0] * 4)
    model = ErrorModel(x_mm=(0.0, 50.0, 10.0), y_mm=(0.0, 50.0, 10.0), theta_deg=(-40.0, 40.0, 20.0))
    _, poses = evaluate(
        "barrett", sphere, [grasp], model, mode="epsilon", per_pose=True, center=(0, 0, 0), progress=False
    )
    band = 0.15
    agg = poses.group_by("dx_mm", "dy_mm").agg(
        pl.col("fc").n_unique().alias("n_outcomes"),
        (pl.col("epsilon").max() - pl.col("epsilon").min()).alias("spread"),
        (pl.col("epsilon") - _core.FC_DELTA).abs().min().alias("margin"),
        pl.col("status").n_unique().alias("n_status"),
    )
    assert (agg["n_status"] == 1).all()
    assert agg["spread"].max() <= band, agg.sort("spread").tail(3)
    flips = agg.filter(pl.col("n_outcomes") > 1)
    assert (flips["margin"] < band).all(), flips
    # Both outcomes occur across (dx, dy): the test is not vacuous.
    assert 0 < poses["fc"].mean() < 1


def test_grid_robustness_radius_matches_scan(box):
    model = ErrorModel.grid(30, 10, 60, 20)
    r = robustness_radius("barrett", box, box_grasps(1), model, batch=5)
    _, poses = evaluate("barrett", box, box_grasps(1), model, per_pose=True, progress=False)
    norm = ((pl.col("dx_mm") / 10) ** 2 + (pl.col("dy_mm") / 10) ** 2 + (pl.col("dtheta_deg") / 20) ** 2).sqrt()
    fails = poses.with_row_index("k").with_columns(norm.alias("norm")).filter(~pl.col("fc")).sort("norm", "k")
    assert fails.height > 0
    assert r["radius"][0] == pytest.approx(fails["norm"][0], rel=0, abs=1e-12)
    assert (r["fail_dx_mm"][0], r["fail_dy_mm"][0], r["fail_dtheta_deg"][0]) == (
        fails["dx_mm"][0],
        fails["dy_mm"][0],
        fails["dtheta_deg"][0],
    )


def test_grid_resume_after_interruption_equals_full_run(box, tmp_path):
    grasps = box_grasps(3)
    full, full_poses = evaluate(
        "barrett", box, grasps, COARSE, out_dir=tmp_path / "full", per_pose=True, progress=False
    )
    n = len(COARSE)

    class Stop(Exception):
        pass

    def interrupt(done, total):
        if done > 1.5 * n:  # grasp 0 written, grasp 1 half done
            raise Stop

    with pytest.raises(Stop):
        evaluate("barrett", box, grasps, COARSE, out_dir=tmp_path / "run", progress=interrupt, chunk=10)
    parts = os.listdir(tmp_path / "run" / "parts")
    assert len([p for p in parts if p.endswith(".parquet")]) == 1
    partial, _ = read_run(tmp_path / "run")
    assert partial["grasp_id"].to_list() == ["g0"]
    totals = []
    resumed, resumed_poses = evaluate(
        "barrett", box, grasps, COARSE, out_dir=tmp_path / "run", per_pose=True, progress=lambda d, t: totals.append(t)
    )
    assert set(totals) == {2 * n}  # only the two unfinished grasps were simulated
    assert_frame_equal(resumed, full)
    assert_frame_equal(resumed_poses.collect(), full_poses.collect())
    # A finished run resumes to a no-op.
    again = evaluate(
        "barrett", box, grasps, COARSE, out_dir=tmp_path / "run", progress=lambda d, t: pytest.fail("recomputed")
    )
    assert_frame_equal(again, full)
    with pytest.raises(ValueError, match="different configuration"):
        evaluate("barrett", box, grasps, COARSE, mode="epsilon", out_dir=tmp_path / "run", progress=False)


@pytest.mark.parametrize("damage", ["truncate", "flip"])
def test_grid_corrupted_part_is_detected_and_recomputed(box, tmp_path, damage):
    grasps = box_grasps(2)
    full = evaluate("barrett", box, grasps, COARSE, out_dir=tmp_path, progress=False)
    part = sorted((tmp_path / "parts").glob("*.parquet"))[0]
    data = bytearray(part.read_bytes())
    if damage == "truncate":
        data = data[: len(data) // 2]
    else:
        data[len(data) // 2] ^= 0xFF
    part.write_bytes(bytes(data))
    totals = []
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        again = evaluate("barrett", box, grasps, COARSE, out_dir=tmp_path, progress=lambda d, t: totals.append(t))
    assert any("corrupted" in str(x.message) for x in w)
    assert set(totals) == {len(COARSE)}  # exactly one grasp recomputed
    assert_frame_equal(again, full)
    assert pl.read_parquet(part).height == len(COARSE)


def test_grid_bad_arguments_name_the_argument(box):
    with pytest.raises(ValueError, match="mode"):
        evaluate("barrett", box, box_grasps(1), COARSE, mode="fast")
    with pytest.raises(ValueError, match="quaternion_wxyz"):
        evaluate("barrett", box, [Grasp.from_pose(position_m=[0, 0, 0.1], dofs=[0.0] * 4)], COARSE)
    with pytest.raises(ValueError, match="hand"):
        evaluate("shadow", box, box_grasps(1), COARSE)
    with pytest.raises(ValueError, match="unique"):
        evaluate("barrett", box, box_grasps(1) * 2, COARSE)
    assert math.isinf(robustness_radius("barrett", box, box_grasps(1), ErrorModel.grid(0, 1, 0, 1))["radius"][0])


def test_grid_torn_manifest_line_is_ignored(box, tmp_path):
    grasps = box_grasps(2)
    full = evaluate("barrett", box, grasps, COARSE, out_dir=tmp_path, progress=False)
    m = tmp_path / "manifest.jsonl"
    lines = m.read_text().splitlines()
    m.write_text(lines[0] + "\n" + lines[1][: len(lines[1]) // 2])  # killed mid-append
    totals = []
    again = evaluate("barrett", box, grasps, COARSE, out_dir=tmp_path, progress=lambda d, t: totals.append(t))
    assert set(totals) == {len(COARSE)}
    assert_frame_equal(again, full)
    assert len(read_run(tmp_path)[0]) == 2


def test_grid_takes_one_grasp_type_and_refuses_plain_dicts(box):
    a = evaluate("barrett", box, box_grasps(1), COARSE, per_pose=True, progress=False)[1]
    pose = np.eye(4)
    pose[:3, :3] = np.diag([1.0, -1.0, -1.0])  # rotation of pi about x
    pose[:3, 3] = [0.0, 0.0, 0.05]
    g = Grasp.from_pose(pose, [0.0] * 4, grasp_id="g0")
    b = evaluate("barrett", box, [g], COARSE, per_pose=True, progress=False)[1]
    assert_frame_equal(a, b)
    with pytest.raises(TypeError, match=r"grasps\[0\] must be a pfc_rs.graspdb.Grasp"):
        evaluate("barrett", box, [{"grasp_id": "g0", "pose": pose, "dofs": [0.0] * 4}], COARSE, progress=False)
    with pytest.raises(TypeError, match="Grasp records"):
        evaluate("barrett", box, {"grasp_id": "g0"}, COARSE, progress=False)


def test_grid_monte_carlo_interval_covers_the_grid_value(box):
    model = ErrorModel(x_mm=(-40.0, 40.0, 10.0), y_mm=(-40.0, 40.0, 10.0), theta_deg=(-60.0, 60.0, 30.0))
    exact = evaluate("barrett", box, box_grasps(1), model, progress=False)
    assert exact["p_fc_ci95_low"].is_null().all()
    mc = evaluate(
        "barrett",
        box,
        box_grasps(1),
        ErrorModel(x_mm=model.x_mm, y_mm=model.y_mm, theta_deg=model.theta_deg, sampling="uniform", n=400, seed=1),
        progress=False,
    )
    lo, hi, p = mc["p_fc_ci95_low"][0], mc["p_fc_ci95_high"][0], mc["p_fc"][0]
    assert 0 <= lo <= p <= hi <= 1 and hi - lo < 0.12
    # The uniform continuous box and the grid are different models, but close: a loose check.
    assert abs(exact["p_fc"][0] - p) < 0.15


_RUNNER = """
import sys, trimesh
from pfc_rs.graspdb import Grasp
from pfc_rs.grid import ErrorModel, evaluate
box = trimesh.creation.box((0.06, 0.06, 0.12)); box.apply_translation((0.0, 0.0, -0.06))
grasps = [Grasp.from_pose(position_m=[0.0005 * k, 0.0, 0.05], quaternion_wxyz=[0.0, 1.0, 0.0, 0.0], dofs=[0.0] * 4,
                          grasp_id=f"g{k}") for k in range(int(sys.argv[2]))]
evaluate("barrett", box, grasps, ErrorModel.grid(20, 10, 40, 20), out_dir=sys.argv[1], progress=False, chunk=16)
"""


@pytest.mark.parametrize("sig", ["SIGINT", "SIGKILL"])
def test_grid_killed_run_keeps_finished_grasps_and_resumes(tmp_path, sig):
    """A real Ctrl-C (SIGINT) or kill -9 of a database run in another process: the grasps it
    finished stay on disk and verified, and the resumed run equals an uninterrupted one."""
    import signal
    import subprocess
    import sys
    import time

    n = 40
    out = tmp_path / "run"
    env = dict(os.environ)
    proc = subprocess.Popen([sys.executable, "-c", _RUNNER, str(out), str(n)], env=env, stderr=subprocess.PIPE)
    manifest = out / "manifest.jsonl"
    deadline = time.time() + 60
    while time.time() < deadline and not (manifest.exists() and len(manifest.read_text().splitlines()) >= 2):
        time.sleep(0.02)
    proc.send_signal(getattr(signal, sig))
    _, err = proc.communicate(timeout=60)
    assert proc.returncode != 0, "the run finished before it was interrupted: make it longer"
    if sig == "SIGINT":
        assert b"KeyboardInterrupt" in err
    done, _ = read_run(out)
    assert 2 <= done.height < n
    subprocess.run([sys.executable, "-c", _RUNNER, str(out), str(n)], env=env, check=True)
    subprocess.run([sys.executable, "-c", _RUNNER, str(tmp_path / "full"), str(n)], env=env, check=True)
    a, pa = read_run(out)
    b, pb = read_run(tmp_path / "full")
    assert_frame_equal(a.sort("grasp_id"), b.sort("grasp_id"))
    assert_frame_equal(
        pa.collect().sort("grasp_id", maintain_order=True), pb.collect().sort("grasp_id", maintain_order=True)
    )


def test_grasps_from_a_pose_a_record_and_a_database_frame_agree(tmp_path):
    """One grasp type: a grasp built from a pose, the same record built field by field, and
    the row of a grasp-database file holding it give one table."""
    from pfc_rs import datasets, graspdb
    from pfc_rs.pipeline import GraspObject, Hand, look_at_grasp

    mug = datasets.get("mug")
    obj = GraspObject.from_mesh(mug.mesh, "mug", up=mug.up)
    g = look_at_grasp([0, 0, 0], [0, 0, 1], 0.0, 0.12, [0.3, 0, 0, 0], grasp_id="top")
    from pfc_rs.pipeline import quaternion_wxyz

    pose = g.pregrasp_pose
    q = quaternion_wxyz(pose[:3, :3])
    rec = graspdb.Grasp(
        grasp_id="top",
        object_id="mug",
        hand=graspdb.BARRETT,
        pregrasp_position_m=list(pose[:3, 3]),
        pregrasp_quaternion_wxyz=q,
        pregrasp_dofs=[0.3, 0.0, 0.0, 0.0],
        source="test",
    )
    graspdb.write_database(tmp_path / "db.parquet", [rec])
    frame = graspdb.read_database_frame(tmp_path / "db.parquet")
    em = grid.ErrorModel.grid(10, 5, 20, 10)
    tables = [grid.evaluate(Hand.barrett(), obj, x, em) for x in ([g], [rec], frame)]
    assert tables[0].equals(tables[1]) and tables[1].equals(tables[2])


def test_grid_uses_the_objects_given_centre_of_gravity_and_radius():
    """A GraspObject with a given CoG / torque radius: the grid's planned (unperturbed) epsilon
    is simulate's epsilon on that object, differs from the default object's, and a scene
    rebuilt from the shipped ``(vertices, faces, overrides)`` (as cluster workers do) agrees."""
    from pfc_rs import datasets
    from pfc_rs.pipeline import GraspObject, Hand, look_at_grasp, simulate

    mug = datasets.get("mug")
    hand = Hand.barrett()
    plain = GraspObject.from_mesh(mug.mesh, "mug", up=mug.up)
    moved = GraspObject.from_mesh(
        mug.mesh,
        "mug",
        up=mug.up,
        center_of_gravity=plain.center_of_gravity + [0.02, 0, 0],
        max_radius_m=0.5 * plain.max_radius_m,
    )
    assert moved.max_radius_m == pytest.approx(0.5 * plain.max_radius_m)
    g = look_at_grasp([0, 0, 0.04], [1, 0, 0], 0.0, 0.12, [0.0, 0, 0, 0], grasp_id="side")
    sims = {k: simulate(hand, o, g) for k, o in (("plain", plain), ("moved", moved))}
    assert sims["moved"].status == "ok" and sims["moved"].epsilon > 0
    assert abs(sims["moved"].epsilon - sims["plain"].epsilon) > 1e-6

    em = ErrorModel.grid(2, 2, 4, 4)
    for k, o in (("plain", plain), ("moved", moved)):
        t = evaluate(hand, o, [g], em)
        assert t["planned_epsilon"][0] == sims[k].epsilon

    job = grid._job(hand, moved, [g], em, "fc", False, None, None, None, None)
    v, f, ov = job.mesh()
    rebuilt = _core.GridScene(v, f, "barrett", **ov)
    assert rebuilt.max_radius_m == grid.scene(hand, moved).max_radius_m == moved.max_radius_m
    assert evaluate(hand, rebuilt, [g], em, up=moved.up)["planned_epsilon"][0] == sims["moved"].epsilon


def test_grid_step_must_divide_the_half_range():
    with pytest.raises(
        ValueError, match=r"xy step 3 mm does not divide the half-range 10 mm \(the grid would stop at \+-9 mm\)"
    ):
        ErrorModel.grid(10, 3, 20, 4)
    with pytest.raises(ValueError, match="theta step 3 deg does not divide"):
        ErrorModel.grid(10, 2, 20, 3)
    with pytest.raises(ValueError, match="step > 0"):
        ErrorModel.grid(10, 0, 20, 4)
    m = ErrorModel.grid(10, 2.5, 0.3, 0.1)  # divides, up to rounding of 0.3 / 0.1
    p = m.poses()
    assert p["dx_mm"].max() == 10 and p["dtheta_deg"].max() == pytest.approx(0.3)
    assert len(m) == 9 * 9 * 7


HOLD_LOCK = """
import sys, time
from pfc_rs import grid
with grid.run_lock(sys.argv[1]):
    print("locked", flush=True)
    time.sleep(60)
"""


def test_grid_run_directory_has_one_writer(box, tmp_path):
    import subprocess
    import sys

    holder = subprocess.Popen([sys.executable, "-c", HOLD_LOCK, str(tmp_path)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(grid.RunInUseError, match=f"pid {holder.pid}"):
            evaluate("barrett", box, box_grasps(1), COARSE, out_dir=tmp_path, progress=False)
        assert not (tmp_path / "manifest.jsonl").exists()
    finally:
        holder.kill()
        holder.wait()
    with pytest.warns(UserWarning, match=f"stale lock of pid {holder.pid}"):
        evaluate("barrett", box, box_grasps(2), COARSE, out_dir=tmp_path, progress=False)
    assert grid.last_run == {"reused": 0, "computed": 2}
    assert (tmp_path / ".lock").read_text() == ""  # released cleanly: nothing stale left
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no takeover warning after a clean release
        evaluate("barrett", box, box_grasps(3), COARSE, out_dir=tmp_path, progress=False)
    assert grid.last_run == {"reused": 2, "computed": 1}


def test_grasps_as_a_generator_are_read_once_and_give_the_list_result(box):
    """The grid normalises its grasps once (records, table, hand check all see the same list):
    a generator gives the list's table."""
    a = evaluate("barrett", box, box_grasps(2), COARSE, progress=False)
    b = evaluate("barrett", box, (g for g in box_grasps(2)), COARSE, progress=False)
    assert a.equals(b)
