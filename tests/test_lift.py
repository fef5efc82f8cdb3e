"""The MuJoCo lift test (pfc_rs.lift) checked on physical properties: an unsupported object
falls to the table and stays; a cube in a centred power grasp lifts in every trial; a grasp
that touches nothing lifts nothing; penetration and energy stay sane; a trial is a pure
function of its inputs; the MuJoCo hand is the core's hand (forward kinematics agree)."""

import json
import math

import numpy as np
import polars as pl
import pytest
import trimesh

mujoco = pytest.importorskip("mujoco")
pytest.importorskip("coacd")

from pfc_rs import graspdb, lift  # noqa: E402
from pfc_rs.lift.scene import OBJECT, TABLE  # noqa: E402
from pfc_rs.lift.trial import object_motion  # noqa: E402
from pfc_rs.pipeline import GraspObject, Hand, look_at_grasp, quaternion_wxyz  # noqa: E402

#: An 8 cm cube. On a table the Barrett (finger bases 100 mm apart, 127 mm fingers, palm
#: 89 x 53 mm on a 45 mm wrist) cannot put its palm on a small cube's side or top and still
#: close around it: the fingers meet the table or the cube's edges first. It wraps the cube
#: from above with the palm 4 cm over the top (as a person grasps a box from a table).
CUBE_M = 0.08


@pytest.fixture(scope="module")
def hand():
    return Hand.barrett()


@pytest.fixture(scope="module")
def cube(hand, tmp_path_factory):
    obj = GraspObject.from_mesh(trimesh.creation.box((CUBE_M, CUBE_M, CUBE_M)), "cube", up=(0, 0, 1))
    cache = tmp_path_factory.mktemp("coacd")
    return obj, lift.build_scene(hand, obj, cache=cache), cache


def record(gid, pose, dofs, contacts=None, links=None, obj="cube"):
    return graspdb.Grasp(
        grasp_id=gid,
        object_id=obj,
        hand=graspdb.BARRETT,
        pregrasp_position_m=tuple(pose[:3, 3]),
        pregrasp_quaternion_wxyz=tuple(quaternion_wxyz(pose[:3, :3])),
        pregrasp_dofs=tuple(dofs),
        planned_contacts_m=None if contacts is None else tuple(map(tuple, contacts)),
        planned_contact_links=None if links is None else tuple(links),
    )


def power_grasp(sign: float = 1.0, h: float = CUBE_M / 2):
    """Centred over the cube, palm down 4 cm above its top, fingers open: the three fingers
    close around its sides (planned contacts on the fingertips: no phase 2b). ``sign``: the
    object's up is +z (1) or -z (-1)."""
    g = look_at_grasp([0, 0, sign * h], [0, 0, sign], standoff_m=0.04, dofs=[0, 0, 0, 0])
    return record("power", g.pregrasp_pose, [0, 0, 0, 0], [[0.025, h, 0], [-0.025, h, 0], [0, -h, 0]], [3, 6, 8])


def air_grasp(sign: float = 1.0, h: float = CUBE_M / 2):
    """A fingertip grasp planned 25 cm above the cube: it closes on air."""
    g = look_at_grasp([0, 0, sign * h], [0, 0, sign], standoff_m=0.25, dofs=[0, 0.5, 0.5, 0.5])
    return record("air", g.pregrasp_pose, [0, 0.5, 0.5, 0.5], [[0, 0.03, sign * 0.04], [0, -0.03, sign * 0.04]], [3, 8])


def test_hand_in_mujoco_is_the_core_hand(hand, cube):
    """Every link frame of the MuJoCo hand (body frame times the DH remainder) equals the
    core's forward kinematics at random joint values, and joint ranges are the core's."""
    _, scene, _ = cube
    m, d = scene.model, scene.data
    desc = hand.describe()
    rng = np.random.default_rng(3)
    lo = np.array([j["min"] for c in desc["chains"] for j in c["joints"]])
    hi = np.array([j["max"] for c in desc["chains"] for j in c["joints"]])
    after = {}
    for c in desc["chains"]:
        for j, ln in zip(c["joints"], c["links"]):
            a = np.eye(4)
            ca, sa = math.cos(j["alpha"]), math.sin(j["alpha"])
            a[1:3, 1:3] = [[ca, -sa], [sa, ca]]
            a[0, 3], a[2, 3] = j["a"], j["d"]
            after[ln["index"]] = a
    for _ in range(5):
        q = rng.uniform(lo, hi)
        mujoco.mj_resetData(m, d)
        d.qpos[scene.joint_qpos] = q
        mujoco.mj_kinematics(m, d)
        palm = np.eye(4)
        palm[:3, :3], palm[:3, 3] = d.xmat[scene.palm_body].reshape(3, 3), d.xpos[scene.palm_body]
        core = hand.fk(joints=q)
        for link in range(1, len(scene.link_body)):
            b = scene.link_body[link]
            t = np.eye(4)
            t[:3, :3], t[:3, 3] = d.xmat[b].reshape(3, 3), d.xpos[b]
            mj = np.linalg.inv(palm) @ t @ after[link]
            assert np.abs(mj - core[link]).max() < 1e-9, link
    for i, (a, b) in enumerate(zip(lo, hi)):
        jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"hand_j{i}")
        assert tuple(m.jnt_range[jid]) == pytest.approx((a, b))
    assert (scene.geom_kind == OBJECT).sum() >= 1 and (scene.geom_kind == TABLE).sum() == 1
    assert m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC


def test_object_without_grasp_falls_to_the_table_and_stays(hand, tmp_path):
    """A non-convex object (CoACD parts) released 3 cm up lands on the table and rests: no
    sinking, no bouncing away, energy only lost, penetration below 3 mm at the landing and 0.5 mm at rest."""
    ell = trimesh.boolean.union(
        [
            trimesh.creation.box((0.12, 0.04, 0.04)),
            trimesh.creation.box((0.04, 0.04, 0.10)).apply_translation((0.04, 0, 0.06)),
        ]
    )
    obj = GraspObject.from_mesh(ell, "ell", up=(0, 0, 1))  # on its long bar: stable
    scene = lift.build_scene(hand, obj, cache=tmp_path)
    assert len(scene.object_parts) >= 2  # decomposed
    r = lift.drop_test(scene, height_m=0.03, duration_s=1.5)
    assert not r["unstable"]
    assert abs(r["rest_offset_m"]) < 2e-3
    assert abs(r["min_z_m"]) < 2e-3
    assert r["speed_m_s"] < 1e-2 and r["kinetic_j"] < 1e-4
    assert r["max_penetration_m"] < 3e-3 and r["final_penetration_m"] < 5e-4  # landing at 0.77 m/s, then at rest
    e0, e1 = r["energy"]
    assert e1 <= e0 + 1e-6
    # The cache holds the decomposition: a second build reads it.
    assert any((tmp_path / "coacd").iterdir())
    assert len(lift.build_scene(hand, obj, cache=tmp_path).object_parts) == len(scene.object_parts)


def test_cube_power_grasp_lifts_in_every_trial(hand, cube):
    obj, scene, _ = cube
    g = power_grasp()
    errs = lift.perturbations("cube", 3, seed=0)
    for dx, dy, dt in [(0, 0, 0)] + [tuple(e) for e in errs]:
        r = lift.run_trial(scene, hand, obj, g, (dx * 1e-3, dy * 1e-3, math.radians(dt)))
        assert r["status"] == "held" and r["success"], (dx, dy, dt, r)
        assert r["height_gain_m"] > scene.options.lift_height_m - scene.options.max_slip_m
        assert r["slip_m"] < scene.options.max_slip_m and r["t_loss_s"] is None
        assert r["n_contact_links"] >= 3 and not r["phase2b_ran"]
        assert r["max_penetration_m"] < 3e-3


def test_grasp_without_contact_fails(hand, cube):
    obj, scene, _ = cube
    r = lift.run_trial(scene, hand, obj, air_grasp())
    assert r["status"] == "not_held" and not r["success"]
    assert r["n_contacts"] == 0 and r["n_contacts_closed"] == 0 and not r["phase2b_ran"]
    assert abs(r["height_gain_m"]) < 1e-3  # the cube stayed on the table
    assert r["t_loss_s"] is not None and r["t_loss_s"] < 1.0


def test_trial_is_deterministic(hand, cube):
    obj, scene, _ = cube
    p = (0.004, -0.003, math.radians(7))
    a = lift.run_trial(scene, hand, obj, power_grasp(), p)
    b = lift.run_trial(scene, hand, obj, power_grasp(), p)
    a.pop("wall_s"), b.pop("wall_s")
    assert a == b


def test_error_model_motion_turns_about_the_contact_centroid(cube):
    obj, _, _ = cube
    g = power_grasp()
    m = object_motion(obj, g, (0.0, 0.0, math.radians(30)))
    c = np.mean(g.planned_contacts_m, axis=0)
    assert np.allclose(m[:3, :3] @ c + m[:3, 3], c)
    assert np.allclose(m[:3, :3] @ [0, 0, 1], [0, 0, 1])
    m = object_motion(obj, g, (0.01, -0.002, 0.0))
    assert np.allclose(m[:3, 3], [0.01, -0.002, 0])


def test_study_parallel_resumable_and_analysis(hand, cube, tmp_path):
    """Two processes give the trials one process gives; a rerun reuses every part; the
    analysis builds Table I, the paired test and the predictors from them."""
    obj, _, cache = cube
    grasps = [power_grasp(), air_grasp()]
    items = [("cube", obj, grasps)]
    par = lift.lift_grasps(items, n_trials=2, seed=1, out_dir=tmp_path / "l", workers=2, progress=False, cache=cache)
    parts = sorted((tmp_path / "l" / "parts").iterdir())
    assert len(parts) == 2 and par.height == 4
    stamp = [p.stat().st_mtime_ns for p in parts]
    again = lift.lift_grasps(items, n_trials=2, seed=1, out_dir=tmp_path / "l", workers=2, progress=False, cache=cache)
    assert [p.stat().st_mtime_ns for p in parts] == stamp
    assert again.drop("wall_s").equals(par.drop("wall_s"))
    one = lift.lift_grasps(items, n_trials=2, seed=1, workers=1, progress=False, cache=cache)
    assert one.drop("wall_s").equals(par.drop("wall_s"))
    assert par.filter(pl.col("grasp_id") == "power")["success"].all()
    assert not par.filter(pl.col("grasp_id") == "air")["success"].any()
    # Same pose errors for both grasps of an object (paper Sec. IV).
    a, b = (par.filter(pl.col("grasp_id") == k).select("dx_mm", "dy_mm", "dtheta_deg") for k in ("power", "air"))
    assert a.equals(b)

    results = pl.DataFrame(
        {"object": ["cube", "cube"], "grasp_id": ["power", "air"], "planned_epsilon": [0.1, 0.3], "p_fc": [0.95, 0.2]}
    )
    _, roles = lift.study.select_grasps(grasps, results, "best")
    assert roles == {"power": "pfc_best", "air": "epsilon_best"}
    summary = lift.summarize(par, results, roles)
    table, totals = lift.table_one(summary, par)
    assert table.height == 1 and table["pfc_lift"][0] == "2/2" and table["eps_lift"][0] == "0/2"
    assert totals["mcnemar"] == {"b01": 2, "b10": 0, "p": 0.5}
    pred = lift.prediction(summary, par)
    assert pred["auc_pfc"] == 1.0 and pred["auc_epsilon"] == 0.0
    sec = lift.report_section((par, summary), tmp_path / "rep" / "figures")
    assert "Table I" in sec["markdown"] and "<table>" in sec["html"] and sec["figures"][0].exists()
    assert "2 of 2 trials" in sec["markdown"]


def test_render_or_clear_skip(hand, cube, tmp_path):
    obj, _, cache = cube
    r = lift.render_trial(
        obj.loaded, air_grasp(), (0, 0, 0), tmp_path / "a.png", options=lift.LiftOptions(hold_s=0.2), cache=cache
    )
    if "error" in r:
        assert "no OpenGL backend" in r["error"] and "libosmesa6" in r["error"]
    else:
        assert r["png"].stat().st_size > 1000 and r["record"]["status"] == "not_held"


def test_mcnemar_and_auc_known_values():
    from pfc_rs.lift.analysis import _auc, mcnemar

    a = np.array([1, 1, 0, 0, 1, 0], bool)
    b = np.array([1, 1, 1, 1, 1, 1], bool)
    assert mcnemar(a, b) == {"b01": 3, "b10": 0, "p": 0.25}
    assert _auc([0.1, 0.4, 0.35, 0.8], [0, 0, 1, 1]) == 0.75
    assert _auc([1, 1], [1, 1]) is None


def test_options_are_validated():
    with pytest.raises(ValueError, match="stall_lag_rad"):
        lift.LiftOptions(stall_lag_rad=0.2)
    with pytest.raises(ValueError, match="timestep"):
        lift.LiftOptions(contact_solref=(0.001, 1.0))
    assert lift.LiftOptions().digest() != lift.LiftOptions(mu=1.0).digest()


def test_pfc_lift_on_a_database_and_on_a_run(tmp_path):
    """`pfc lift DB` lifts every grasp; `pfc lift RUN` the epsilon-best and the P(fc)-best of
    each object, next to the run, resumably, with the Table I report."""
    from pfc_rs.cli import main

    objs = tmp_path / "objs"
    objs.mkdir()
    # Flatter than a cube, so its stable pose (the CLI's default up) is +-z; grasps from above.
    trimesh.creation.box((CUBE_M, CUBE_M, 0.06)).export(objs / "cube.stl")
    from pfc_rs import objects

    sign = float(np.sign(objects.load_object(objs / "cube.stl").up[2]))
    db = tmp_path / "db.parquet"
    graspdb.write_database(db, [power_grasp(sign, 0.03), air_grasp(sign, 0.03)])
    assert main(["lift", str(db), "--objects", str(objs), "--trials", "1", "--workers", "1", "--no-render", "-q"]) == 0
    out = tmp_path / "db_lift"
    t = pl.read_parquet(out / "trials.parquet")
    assert sorted(t["grasp_id"]) == ["air", "power"] and (out / "report.html").exists()
    run = tmp_path / "run"
    assert (
        main(["evaluate", str(db), "--objects", str(objs), "--out", str(run), "--grid", "10", "10", "20", "20", "-q"])
        == 0
    )
    assert main(["lift", str(run), "--trials", "1", "--workers", "1", "--no-render", "-q"]) == 0
    s = pl.read_parquet(run / "lift" / "grasps.parquet")
    assert set(s["role"]) <= {"epsilon_best", "pfc_best", "both"} and s.height >= 1
    assert "p_fc" in s.columns and "Table I" in (run / "lift" / "report.md").read_text()


def test_grasps_through_the_table_are_unreachable_and_fail(hand, cube):
    """A grasp planned from below (the planner knows no table) cannot be executed: it is
    not table-reachable, and its trial fails at once as an initial collision."""
    from pfc_rs.lift.trial import table_reachable

    obj, scene, _ = cube
    h = CUBE_M / 2
    g = look_at_grasp([0, 0, -h], [0, 0, -1], standoff_m=0.01)
    below = record("below", g.pregrasp_pose, [0, 0, 0, 0], [[0, 0, -h]], [0])
    assert table_reachable(scene, hand, obj, power_grasp()) and not table_reachable(scene, hand, obj, below)
    r = lift.run_trial(scene, hand, obj, below)
    assert r["status"] == "initial_collision" and not r["success"]


def test_demo_on_the_table_then_lift_fills_the_report(tmp_path):
    """`pfc demo --table`: every planned grasp clears MuJoCo's table; `pfc lift RUN` then adds
    the physics Table I to the demo's report, and `pfc report RUN` includes it too."""
    from pfc_rs.cli import main

    out = tmp_path / "demo"
    assert (
        main(
            [
                "demo",
                "--table",
                "--out",
                str(out),
                "--n-objects",
                "3",
                "-k",
                "2",
                "--grid",
                "10",
                "10",
                "20",
                "20",
                "-q",
            ]
        )
        == 0
    )
    grasps = graspdb.read_database(out / "grasps.parquet")
    assert grasps and all(graspdb.support_plane(g) is not None for g in grasps)
    assert main(["lift", str(out / "run"), "--trials", "1", "--workers", "1", "--no-render", "-q"]) == 0
    cfg = json.loads((out / "run" / "lift" / "lift.json").read_text())
    assert cfg["n_grasps_unreachable"] == 0 and cfg["objects_planned_on_table"]
    s = pl.read_parquet(out / "run" / "lift" / "grasps.parquet")
    assert s["table_reachable"].all()
    assert "Lift test in physics" in (out / "report" / "report.html").read_text()
    assert main(["report", str(out / "run"), "--out", str(tmp_path / "rep"), "-q"]) == 0
    md = (tmp_path / "rep" / "report.md").read_text()
    assert (
        "Lift test in physics" in md
        and "figures/lift.png" in md
        and (tmp_path / "rep" / "figures" / "lift.png").exists()
    )


def test_stalled_fingers_are_not_backdriven(hand, cube):
    """The BH8-280's finger joints are worm drives: once a finger has stalled on the object, a
    load on the object does not open it (without the lock a 2 kg cube opens the stalled
    joints' position servos by about 0.06 rad). The trial leaves the scene's joint limits as
    it found them."""
    obj, _, cache = cube
    scene = lift.build_scene(hand, obj, lift.LiftOptions(mass_kg=2.0), cache=cache)
    closers = [j for ch in scene.chains for j, c in zip(ch["joints"], ch["closes"]) if c]
    ranges = scene.model.jnt_range.copy()
    seen = {"open": 0.0}

    def cb(s, phase, t):
        q = s.data.qpos[s.joint_qpos[closers]].copy()
        if phase == "settle":
            seen["q0"] = q
        elif phase in ("lift", "hold"):
            seen["open"] = max(seen["open"], float((seen["q0"] - q).max()))

    r = lift.run_trial(scene, hand, obj, power_grasp(), frame_callback=cb, frame_every=1)
    assert r["status"] == "held", r
    assert seen["open"] < 0.01, seen["open"]  # MuJoCo's soft joint limit: a few mrad under 20 N
    assert np.array_equal(scene.model.jnt_range, ranges)
