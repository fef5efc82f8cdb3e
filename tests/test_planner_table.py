"""Table-aware planning (``plan(..., support_plane=True)``): the hand never goes below the
object's support plane, table contacts are not grasp contacts, and the table a record was
planned on travels with it (database round trip, replay, grid, lift).

Geometry is checked independently: the table height from trimesh's vertices of the object
mesh, the hand's lowest point from its collision mesh (``Hand.hand_mesh``) at the pre-grasp,
at phase 1a's initial pose and at the final grasp.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import trimesh
from pfc_rs import _core, datasets, graspdb, grid
from pfc_rs.pipeline import GraspObject, Hand, pose_matrix
from pfc_rs.planner import EigengraspOptions, PlannerOptions, plan, replay

#: A short annealing run (10,000 steps from the schedule's 30,000).
SHORT = EigengraspOptions(max_steps=40_000, runs=2)


@pytest.fixture(scope="module")
def hand():
    return Hand.barrett()


@pytest.fixture(scope="module")
def mug():
    b = datasets.get("mug")
    return GraspObject.from_mesh(b.mesh, "mug", up=b.up)


@pytest.fixture(scope="module")
def mug_table(hand, mug):
    return plan(hand, mug, 4, seed=3, options=SHORT, quiet=True, support_plane=True)


def _unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def _lowest(hand, pose, joints, up) -> float:
    """The hand's lowest collision-mesh vertex along ``up`` (trimesh geometry)."""
    m = hand.hand_mesh(joints=np.asarray(joints, dtype=np.float64), palm_pose=np.asarray(pose, dtype=np.float64))
    return float((np.asarray(m.vertices) @ up).min())


def test_table_record_and_geometry(hand, mug, mug_table):
    assert mug_table, "no grasp of the mug clears the table"
    up = _unit(mug.up)
    # The table is through the mesh's lowest vertex along up (trimesh's own vertices).
    offset = float((np.asarray(mug.mesh.vertices) @ up).min())
    approach = np.asarray(hand.describe()["approach"], dtype=np.float64)
    for g in mug_table:
        u, off = graspdb.support_plane(g)
        assert np.allclose(u, up, atol=1e-12) and off == pytest.approx(offset, abs=1e-12)
        pre = pose_matrix(g.pregrasp_position_m, g.pregrasp_quaternion_wxyz)
        pre_joints = hand._core.joint_values(np.asarray(g.pregrasp_dofs))
        assert _lowest(hand, pre, pre_joints, up) >= offset - 1e-9, f"{g.grasp_id}: pre-grasp below the table"
        # Phase 1a's initial pose (backed off along the approach) clears it too.
        r = _core.simulate(
            hand._core, mug._core, g.to_core(), (0.0, 0.0, 0.0), up=list(up), options={"support_plane": True}
        )
        assert r["status"] != "initial_pose_in_collision"
        init = pre.copy()
        init[:3, 3] -= pre[:3, :3] @ approach * r["backoff_m"]
        init_joints = hand._core.joint_values(np.asarray(r["initial_dofs"]))
        assert _lowest(hand, init, init_joints, up) >= offset - 1e-9, f"{g.grasp_id}: initial pose below the table"
        # The final grasp closed on the table at most touches it (motions stop at a gap).
        fin = pose_matrix(g.final_position_m, g.final_quaternion_wxyz)
        assert _lowest(hand, fin, g.metadata["final_joints"], up) >= offset - 1e-6
        # Every planned contact is on the object's surface.
        _, dist, _ = trimesh.proximity.closest_point(mug.mesh, np.asarray(g.planned_contacts_m))
        assert dist.max() < 1e-3


def test_without_the_table_the_planner_goes_below_it(hand, mug):
    """The check above has teeth: the same search without a table plans pre-grasps that a
    table would cut (the mug stands upright; the CGDB's planner approaches from anywhere)."""
    up = _unit(mug.up)
    offset = float((np.asarray(mug.mesh.vertices) @ up).min())
    free = plan(hand, mug, 8, seed=3, options=SHORT, quiet=True)
    assert all(graspdb.support_plane(g) is None for g in free)
    low = [
        _lowest(
            hand,
            pose_matrix(g.pregrasp_position_m, g.pregrasp_quaternion_wxyz),
            hand._core.joint_values(np.asarray(g.pregrasp_dofs)),
            up,
        )
        for g in free
    ]
    assert min(low) < offset, low
    # The energy call agrees: such a configuration is legal alone, illegal on the table.
    i = int(np.argmin(low))
    g = free[i]
    pose = pose_matrix(g.pregrasp_position_m, g.pregrasp_quaternion_wxyz)
    dofs = np.asarray(g.pregrasp_dofs)
    assert _core.planner_energy(hand._core, mug._core, pose, dofs) is not None
    assert _core.planner_energy(hand._core, mug._core, pose, dofs, list(up)) is None
    # The core's exact clearance of the convex parts and trimesh's of their tessellation
    # (inscribed in the rounded parts, so it lies a little higher) agree to 0.2 mm.
    exact = _core.hand_clearance(hand._core, mug._core, list(up), pose, hand._core.joint_values(dofs))
    assert exact <= low[i] - offset + 1e-12 and exact == pytest.approx(low[i] - offset, abs=2e-4)


def test_table_round_trips_and_drives_replay_and_grid(hand, mug, mug_table, tmp_path):
    path = tmp_path / "db.parquet"
    graspdb.write_database(path, mug_table)
    back = graspdb.read_database(path)
    assert [g.to_dict() for g in back] == [g.to_dict() for g in mug_table]
    js = graspdb.grasp_from_json(graspdb.grasp_to_json(mug_table[0]))
    (u1, o1), (u0, o0) = graspdb.support_plane(js), graspdb.support_plane(mug_table[0])
    assert u1.tolist() == u0.tolist() and o1 == o0  # exact through JSON
    for g in back:
        assert replay(hand, mug, g)["epsilon"] == g.planned_epsilon  # bit for bit, on the table
    em = grid.ErrorModel.grid(5.0, 5.0, 10.0, 10.0)
    auto = grid.evaluate(hand, mug, back, em, mode="epsilon")
    on = grid.evaluate(hand, mug, back, em, mode="epsilon", sim_options={"support_plane": True})
    off = grid.evaluate(hand, mug, back, em, mode="epsilon", sim_options={"support_plane": False})
    assert auto["p_fc"].to_list() == on["p_fc"].to_list()
    assert auto["mean_epsilon"].to_list() == on["mean_epsilon"].to_list()
    assert off.height == auto.height
    # A record's table must be the object's: another up is refused.
    with pytest.raises(ValueError, match="planned on a table"):
        grid.evaluate(hand, mug, back, em, up=[1.0, 0.0, 0.0])
    mixed = [back[0], dataclasses.replace(back[1], metadata={})]
    with pytest.raises(ValueError, match="with and without a table"):
        grid.evaluate(hand, mug, mixed, em)


def test_sampling_planner_on_a_table(hand, mug):
    up = _unit(mug.up)
    offset = float((np.asarray(mug.mesh.vertices) @ up).min())
    opts = PlannerOptions(samples=80, refine_rounds=3, refine_keep=6)
    gs = plan(hand, mug, 2, seed=1, method="sampling", options=opts, quiet=True, support_plane=True)
    assert gs
    for g in gs:
        assert graspdb.support_plane(g) is not None
        pre = pose_matrix(g.pregrasp_position_m, g.pregrasp_quaternion_wxyz)
        assert _lowest(hand, pre, hand._core.joint_values(np.asarray(g.pregrasp_dofs)), up) >= offset - 1e-9
        fin = pose_matrix(g.final_position_m, g.final_quaternion_wxyz)
        assert _lowest(hand, fin, g.metadata["final_joints"], up) >= offset - 1e-6
        r = replay(hand, mug, g)
        assert r["status"] == "ok" and r["epsilon"] == g.planned_epsilon


def test_bad_support_plane(hand, mug):
    with pytest.raises(ValueError, match="support_plane"):
        plan(hand, mug, 1, options=SHORT, support_plane=[0.0, 0.0, 0.0], quiet=True)
    with pytest.raises(ValueError, match="support_plane"):
        plan(hand, mug, 1, options=SHORT, support_plane="yes", quiet=True)
    bad = graspdb.Grasp(
        grasp_id="g",
        object_id="o",
        hand="barrett_bh8_280",
        pregrasp_position_m=(0, 0, 0.2),
        pregrasp_quaternion_wxyz=(1, 0, 0, 0),
        pregrasp_dofs=(0, 0, 0, 0),
        metadata={graspdb.SUPPORT_PLANE_KEY: {"up": [0, 0, 2], "offset_m": 0.0}},
    )
    with pytest.raises(ValueError, match="unit up"):
        graspdb.support_plane(bad)


def test_lift_scene_finds_table_grasps_reachable(hand, mug, mug_table):
    pytest.importorskip("mujoco")
    from pfc_rs.lift.study import reachability

    reach = reachability(mug_table, {"mug": mug})
    assert all(reach.values()), reach


def _plan_on_table_subprocess(threads: int) -> str:
    import os
    import subprocess
    import sys

    code = (
        "import json; from pfc_rs import datasets; from pfc_rs.pipeline import GraspObject, Hand;"
        "from pfc_rs.planner import plan, EigengraspOptions;"
        "b = datasets.get('mug'); o = GraspObject.from_mesh(b.mesh, 'mug', up=b.up);"
        "gs = plan(Hand.barrett(), o, 3, seed=4, options=EigengraspOptions(max_steps=34000, runs=3), quiet=True,"
        " support_plane=True);"
        "print(json.dumps([g.to_dict() for g in gs]))"
    )
    env = dict(os.environ, RAYON_NUM_THREADS=str(threads))
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True).stdout


def test_table_planning_is_deterministic_for_any_thread_count():
    import json

    one, two = _plan_on_table_subprocess(1), _plan_on_table_subprocess(2)
    assert one == two and json.loads(one)
