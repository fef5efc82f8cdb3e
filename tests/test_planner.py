"""The planner: every built-in object gets K distinct force-closure grasps whose stored
epsilon a fresh simulation reproduces exactly, also after a database round trip."""

import numpy as np
import pytest

from pfc_rs import datasets, graspdb, grid
from pfc_rs.pipeline import GraspObject, Hand
from pfc_rs.planner import PlannerOptions, plan, replay

K = 5


@pytest.fixture(scope="module")
def hand():
    return Hand.barrett()


@pytest.mark.parametrize("name", datasets.names())
def test_every_builtin_object_gets_k_reproducible_grasps(hand, name):
    built = datasets.get(name)
    obj = GraspObject.from_mesh(built.mesh, name, up=built.up)
    grasps = plan(hand, obj, K, seed=0, quiet=True)
    assert len(grasps) >= K, f"{name}: only {len(grasps)} grasps"
    eps = [g.planned_epsilon for g in grasps]
    assert eps == sorted(eps, reverse=True) and min(eps) > 0
    for g in grasps:
        g.validate()
        r = replay(hand, obj, g)
        assert r["status"] == "ok" and r["force_closure"]
        assert r["epsilon"] == g.planned_epsilon  # bit for bit
    # distinct: no two kept grasps share position, orientation and spread
    from pfc_rs.pipeline import pose_matrix

    poses = [pose_matrix(g.pregrasp_position_m, g.pregrasp_quaternion_wxyz) for g in grasps]
    for i in range(K):
        for j in range(i):
            ang = np.arccos(np.clip((np.trace(poses[i][:3, :3].T @ poses[j][:3, :3]) - 1) / 2, -1, 1))
            sep = np.linalg.norm(poses[i][:3, 3] - poses[j][:3, 3])
            dspread = abs(grasps[i].pregrasp_dofs[0] - grasps[j].pregrasp_dofs[0])
            assert sep > 0.01 or ang > 0.35 or dspread > 0.35


def test_seeded_database_round_trip_and_grid_agree(hand, tmp_path):
    built = datasets.get("drill")
    obj = GraspObject.from_mesh(built.mesh, "drill", up=built.up)
    a = plan(hand, obj, 3, seed=7, quiet=True)
    b = plan(hand, obj, 3, seed=7, quiet=True)
    c = plan(hand, obj, 3, seed=8, quiet=True)
    assert [g.to_dict() for g in a] == [g.to_dict() for g in b]
    assert [g.to_dict() for g in a] != [g.to_dict() for g in c]
    path = tmp_path / "db.parquet"
    graspdb.write_database(path, a)
    back = graspdb.read_database(path)
    assert [g.to_dict() for g in back] == [g.to_dict() for g in a]
    for g in back:
        assert replay(hand, obj, g)["epsilon"] == g.planned_epsilon
    # the grid's unperturbed pose is the planned simulation
    em = grid.ErrorModel.grid(0.0, 1.0, 0.0, 1.0)
    table = grid.evaluate(hand, obj, back, em, mode="epsilon")
    assert table["planned_epsilon"].to_list() == [g.planned_epsilon for g in back]


def test_bad_arguments(hand):
    built = datasets.get("box")
    obj = GraspObject.from_mesh(built.mesh, "box", up=built.up)
    with pytest.raises(ValueError):
        plan(hand, obj, 0)
    few = plan(hand, obj, 2, seed=1, options=PlannerOptions(samples=20, refine_rounds=1), quiet=True)
    assert 1 <= len(few) <= 2
