"""The planners. Eigengrasp: every built-in object gets force-closure grasps whose stored
final epsilon a fresh closing from the stored pre-grasp reproduces bit for bit; pre-grasps
are collision-free by python-fcl and trimesh; the energy of a hand-placed configuration
equals GraspIt!'s formula with distances from trimesh; results do not depend on the thread
count. Sampling: the earlier planner still replays through the whole pipeline."""

import concurrent.futures as cf
import json
import os
import subprocess
import sys

import fcl
import numpy as np
import pytest
import trimesh
from pfc_rs import _core, datasets, graspdb, grid
from pfc_rs.pipeline import GraspObject, Hand, pose_matrix
from pfc_rs.planner import EigengraspOptions, PlannerOptions, is_fingertip_grasp, plan, replay

K = 5


@pytest.fixture(scope="module")
def hand():
    return Hand.barrett()


def _obj(name):
    b = datasets.get(name)
    return GraspObject.from_mesh(b.mesh, name, up=b.up)


@pytest.fixture(scope="module")
def eigengrasp_db(hand):
    """The Eigengrasp planner's top K on every built-in object, at GraspIt!'s default budget
    (two objects at a time: one annealing run each)."""
    names = datasets.names()
    objs = {n: _obj(n) for n in names}
    with cf.ThreadPoolExecutor(2) as pool:
        dbs = dict(zip(names, pool.map(lambda n: plan(hand, objs[n], K, seed=0, quiet=True), names)))
    return objs, dbs


def _fcl_mesh(v, f):
    m = fcl.BVHModel()
    m.beginModel(len(v), len(f))
    m.addSubModel(np.asarray(v, dtype=np.float64), np.asarray(f, dtype=np.int32))
    m.endModel()
    return fcl.CollisionObject(m, fcl.Transform())


def test_eigengrasp_plans_every_builtin_object(hand, eigengrasp_db):
    objs, dbs = eigengrasp_db
    fingertip = n = 0
    for name, grasps in dbs.items():
        assert 1 <= len(grasps) <= K, f"{name}: {len(grasps)} grasps"
        eps = [g.planned_epsilon for g in grasps]
        assert eps == sorted(eps, reverse=True) and min(eps) > _core.FC_DELTA
        for g in grasps:
            g.validate()
            assert g.metadata["planner"] == "eigengrasp" and g.energy is not None
            assert g.metadata["fingertip"] == is_fingertip_grasp(hand, g.planned_contact_links)
            r = replay(hand, objs[name], g)
            assert r["status"] == "ok" and r["force_closure"]
            assert r["epsilon"] == g.planned_epsilon  # bit for bit
            assert [int(k) for k in r["contacts"]["links"]] == list(g.planned_contact_links)
            fingertip += g.metadata["fingertip"]
            n += 1
    # The Eigengrasp planner's pre-grasps are mostly fingertip grasps (GraspIt!'s own: 48 of 50).
    assert fingertip / n > 0.5, f"{fingertip} of {n} fingertip grasps"


def test_eigengrasp_pregrasps_are_collision_free(hand, eigengrasp_db):
    """Independent check: python-fcl finds no hand-object triangle intersection at any
    pre-grasp, and trimesh finds no hand vertex inside the object."""
    objs, dbs = eigengrasp_db
    for name, grasps in dbs.items():
        mesh = datasets.get(name).mesh
        obj_co = _fcl_mesh(mesh.vertices, mesh.faces)
        for g in grasps:
            pose = pose_matrix(g.pregrasp_position_m, g.pregrasp_quaternion_wxyz)
            joints = hand._core.joint_values(np.asarray(g.pregrasp_dofs))
            hm = hand.hand_mesh(joints=joints, palm_pose=pose)
            res = fcl.CollisionResult()
            fcl.collide(_fcl_mesh(hm.vertices, hm.faces), obj_co, fcl.CollisionRequest(), res)
            assert not res.is_collision, f"{g.grasp_id}: pre-grasp interpenetrates the object"
            assert not mesh.contains(hm.vertices).any(), f"{g.grasp_id}: a hand vertex inside the object"


def test_eigengrasp_database_round_trip_and_grid(hand, eigengrasp_db, tmp_path):
    objs, dbs = eigengrasp_db
    grasps = dbs["drill"]
    path = tmp_path / "db.parquet"
    graspdb.write_database(path, grasps)
    back = graspdb.read_database(path)
    assert [g.to_dict() for g in back] == [g.to_dict() for g in grasps]
    for g in back:
        assert replay(hand, objs["drill"], g)["epsilon"] == g.planned_epsilon
    # The grid runs the whole pipeline; fingertip grasps get no phase 2b there.
    em = grid.ErrorModel.grid(5.0, 5.0, 0.0, 1.0)
    summary, poses = grid.evaluate(hand, objs["drill"], back, em, mode="epsilon", per_pose=True)
    assert summary.height == len(back) and poses.height == len(back) * len(em)


def test_energy_of_a_hand_placed_configuration(hand):
    """Palm facing a post's top face 20 mm away, fingers clear: the palm's four virtual
    contacts measure 20 mm (trimesh's distance), aligned, and the energies follow GraspIt!'s
    formulas."""
    box = trimesh.creation.box(extents=[0.044, 0.06, 0.2])
    box.apply_translation([0, 0, -0.1])
    obj = GraspObject.from_mesh(box, "post", up=[0, 0, 1])
    palm = np.eye(4)
    palm[:3, :3] = trimesh.transformations.rotation_matrix(np.pi, [1, 0, 0])[:3, :3]
    palm[:3, 3] = [0, 0, 0.02]
    dofs = np.zeros(4)
    e = _core.planner_energy(hand._core, obj._core, palm, dofs)
    assert e is not None
    vc = _core.virtual_contacts(hand._core)
    links = np.asarray(vc["links"])
    poses = hand.fk(dofs)
    pts = []
    for link, p, _n in zip(links, vc["points"], vc["normals"]):
        m = palm @ poses[link]
        pts.append(m[:3, :3] @ p + m[:3, 3])
    closest, dist, _ = trimesh.proximity.closest_point(box, np.asarray(pts))
    np.testing.assert_allclose(e["distance_mm"], dist * 1e3, atol=1e-6)
    palm_rows = links == 0
    np.testing.assert_allclose(e["distance_mm"][palm_rows], 20.0, atol=1e-9)
    np.testing.assert_allclose(e["cos_theta"][palm_rows], 1.0, atol=1e-12)
    np.testing.assert_allclose(e["factor"][palm_rows], np.cos(3.14 * 20.0 / 50.0) + 1.0, atol=1e-12)
    ce = np.mean(e["distance_mm"] + 50.0 * (1.0 - e["cos_theta"]))
    assert e["CONTACT_ENERGY"] == pytest.approx(ce, abs=1e-9)
    assert e["marked"] == 4
    # Four palm contacts pushing one way, the other 15 scaled to zero (the zero wrench is in
    # the set): the origin lies on the hull, quality 0 (GraspIt!'s joggled qhull: about +1e-11),
    # and the guided energy is the potential-quality energy, 0.
    assert e["potential_quality"] == 0.0 and e["GUIDED_POTENTIAL_QUALITY_ENERGY"] == 0.0
    assert e["POTENTIAL_QUALITY_ENERGY"] == 0.0
    # Into the post: illegal.
    palm[2, 3] = -0.005
    assert _core.planner_energy(hand._core, obj._core, palm, dofs) is None


def _plan_subprocess(threads: int) -> str:
    code = (
        "import json; from pfc_rs import datasets; from pfc_rs.pipeline import GraspObject, Hand;"
        "from pfc_rs.planner import plan, EigengraspOptions;"
        "b = datasets.get('mug'); o = GraspObject.from_mesh(b.mesh, 'mug', up=b.up);"
        "gs = plan(Hand.barrett(), o, 3, seed=4, options=EigengraspOptions(max_steps=34000, runs=3), quiet=True);"
        "print(json.dumps([g.to_dict() for g in gs]))"
    )
    env = dict(os.environ, RAYON_NUM_THREADS=str(threads))
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True).stdout


def test_eigengrasp_is_deterministic_for_any_thread_count():
    one, two = _plan_subprocess(1), _plan_subprocess(2)
    assert one == two and json.loads(one)


def test_planner_finds_force_closure_on_simple_shapes(hand):
    for name in ("sphere", "box"):
        gs = plan(hand, _obj(name), 3, seed=2, options=EigengraspOptions(max_steps=40_000), quiet=True)
        assert gs and all(g.planned_epsilon > _core.FC_DELTA for g in gs)


def test_sampling_planner_replays_through_the_pipeline(hand, tmp_path):
    obj = _obj("drill")
    a = plan(hand, obj, 3, seed=7, method="sampling", quiet=True)
    b = plan(hand, obj, 3, seed=7, method="sampling", quiet=True)
    c = plan(hand, obj, 3, seed=8, method="sampling", quiet=True)
    assert [g.to_dict() for g in a] == [g.to_dict() for g in b] != [g.to_dict() for g in c]
    assert len(a) == 3
    for g in a:
        r = replay(hand, obj, g)
        assert r["status"] == "ok" and r["force_closure"] and r["epsilon"] == g.planned_epsilon
    # the grid's unperturbed pose is the planned simulation
    table = grid.evaluate(hand, obj, a, grid.ErrorModel.grid(0.0, 1.0, 0.0, 1.0), mode="epsilon")
    assert table["planned_epsilon"].to_list() == [g.planned_epsilon for g in a]


def test_bad_arguments(hand):
    obj = _obj("box")
    with pytest.raises(ValueError):
        plan(hand, obj, 0)
    with pytest.raises(ValueError, match="method"):
        plan(hand, obj, 1, method="random")
    with pytest.raises(TypeError):
        plan(hand, obj, 1, method="eigengrasp", options=PlannerOptions())
    with pytest.raises(ValueError, match="runs"):
        plan(hand, obj, 1, options=EigengraspOptions(runs=0))
    with pytest.raises(ValueError, match="max_steps"):
        plan(hand, obj, 1, options=EigengraspOptions(max_steps=100))
    few = plan(hand, obj, 2, seed=1, method="sampling", options=PlannerOptions(samples=20, refine_rounds=1), quiet=True)
    assert 1 <= len(few) <= 2
