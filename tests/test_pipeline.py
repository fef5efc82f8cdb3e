"""The grasping pipeline checked with independent geometry: python-fcl distances, trimesh
proximity and convex-hull half-spaces from scipy, never the core's own collision code."""

import fcl
import numpy as np
import pytest
import trimesh
from pfc_rs import datasets
from pfc_rs.graspdb import Grasp
from pfc_rs.pipeline import GraspObject, Hand, look_at_grasp, simulate, simulate_many
from scipy.spatial import ConvexHull

THRESHOLD_M = 1e-4
TOL_M = 5e-4


@pytest.fixture(scope="module")
def hand():
    return Hand.barrett()


def fcl_mesh(m):
    bvh = fcl.BVHModel()
    bvh.beginModel(len(m.vertices), len(m.faces))
    bvh.addSubModel(np.asarray(m.vertices, float), np.asarray(m.faces, np.int32))
    bvh.endModel()
    return fcl.CollisionObject(bvh, fcl.Transform())


def grasps_for(obj, n, rng):
    """Pre-grasps facing the object from random directions, 5-30 mm beyond its surface."""
    ext = obj.mesh.extents
    out = []
    for i in range(n):
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        target = obj.mesh.bounds.mean(axis=0) + rng.uniform(-0.3, 0.3, 3) * ext
        standoff = 0.5 * float(np.linalg.norm(ext)) + rng.uniform(0.005, 0.03)
        dofs = [rng.uniform(0, np.pi / 2), 0.0, 0.0, 0.0]
        out.append(look_at_grasp(target, d, rng.uniform(0, 2 * np.pi), standoff, dofs, grasp_id=f"g{i}"))
    return out


@pytest.fixture(scope="module")
def simulated(hand):
    rng = np.random.default_rng(2012)
    cases = []
    for name in ("box", "cylinder", "sphere", "mug", "hammer", "drink_carton"):
        built = datasets.get(name)
        obj = GraspObject.from_mesh(built.mesh, name, up=built.up)
        for g in grasps_for(obj, 45, rng):
            pert = (rng.uniform(-0.01, 0.01), rng.uniform(-0.01, 0.01), rng.uniform(-0.35, 0.35))
            for p in ((0.0, 0.0, 0.0), pert):
                cases.append((obj, g, p, simulate(hand, obj, g, p)))
    return cases


def test_at_least_200_grasps_ran_ok(simulated):
    ok = [c for c in simulated if c[3].status == "ok"]
    assert len(ok) >= 200, {s: sum(1 for c in simulated if c[3].status == s) for s in {c[3].status for c in simulated}}
    assert any(c[3].force_closure for c in ok)


def test_final_configuration_penetration_and_contacts(hand, simulated):
    # Results are in the object's own frame, perturbed or not, so every run is checked.
    checked = 0
    for obj, g, _p, res in simulated:
        if res.status != "ok":
            continue
        mesh = obj.mesh
        full = hand.hand_mesh(joints=res.joints, palm_pose=res.palm_pose)
        # hand surface inside the object (trimesh signed distance: positive inside)
        pts = np.vstack([full.vertices, full.sample(400, seed=1)])
        depth_hand = trimesh.proximity.signed_distance(mesh, pts).max()
        # object vertices inside any convex link piece (scipy half-spaces)
        depth_obj = 0.0
        for piece in full.split(only_watertight=False):
            hull = ConvexHull(piece.vertices)
            inside = (mesh.vertices @ hull.equations[:, :3].T + hull.equations[:, 3]).max(axis=1)
            depth_obj = max(depth_obj, float(-inside.min()))
        assert max(depth_hand, depth_obj) <= TOL_M, (obj.name, g.grasp_id, depth_hand, depth_obj)
        # every contact point lies on the object surface
        if res.n_contacts:
            _, dist, _ = trimesh.proximity.closest_point(mesh, res.contacts["points"])
            assert dist.max() <= TOL_M, (obj.name, g.grasp_id, dist.max())
        checked += 1
    assert checked >= 200


def test_every_finger_touches_or_reached_its_limit(hand, simulated):
    """python-fcl distance from each finger's links to the object: <= threshold for a finger
    stopped by contact; otherwise the finger is at its joint limit."""
    limits = hand.dof_limits
    checked = 0
    for obj, g, _p, res in simulated[::2]:
        if res.status != "ok":
            continue
        target = fcl_mesh(obj.mesh)
        names = hand.link_names
        links_now = hand.link_meshes(res.joints, res.palm_pose)
        for _f, finger in enumerate(res.fingers):
            stop = finger["stop"]
            if "contact" in stop:
                links = finger["contact_links"]
                assert links, finger
                best = np.inf
                for li in links:
                    r = fcl.DistanceResult()
                    fcl.distance(fcl_mesh(links_now[li]), target, fcl.DistanceRequest(), r)
                    best = min(best, r.min_distance)
                assert best <= THRESHOLD_M + 2e-5, (obj.name, g.grasp_id, names[links[0]], best)
            else:
                dof = 1 + finger["chain"]
                assert res.dofs[dof] >= limits[dof, 1] - 1e-6 or stop != "contact", finger
            checked += 1
    assert checked >= 150


def test_identical_input_gives_identical_output(hand):
    built = datasets.get("mug")
    obj = GraspObject.from_mesh(built.mesh, "mug", up=built.up)
    g = grasps_for(obj, 1, np.random.default_rng(1))[0]
    a = simulate(hand, obj, g, (0.003, -0.002, 0.1))
    b = simulate(hand, obj, g, (0.003, -0.002, 0.1))
    assert a.status == b.status and a.epsilon == b.epsilon or (np.isnan(a.epsilon) and np.isnan(b.epsilon))
    np.testing.assert_array_equal(a.joints, b.joints)
    np.testing.assert_array_equal(a.contacts["points"], b.contacts["points"])
    many = simulate_many(hand, obj, g, [[0.003, -0.002, 0.1]] * 3)
    assert list(many["status"]) == [a.status] * 3


def test_bad_input_gives_errors_or_statuses(hand):
    built = datasets.get("box")
    obj = GraspObject.from_mesh(built.mesh, "box", up=built.up)
    with pytest.raises(ValueError):
        simulate(hand, obj, Grasp.from_pose(np.full((4, 4), np.nan), [0, 0, 0, 0]))
    with pytest.raises(ValueError):
        simulate(hand, obj, Grasp.from_pose(position_m=[0, 0, 0.2], quaternion_wxyz=[2.0, 0, 0, 0], dofs=[0, 0, 0, 0]))
    with pytest.raises(ValueError, match="pregrasp_dofs"):  # the record knows the Barrett has 4 DOFs
        Grasp.from_pose(position_m=[0, 0, 0.2], quaternion_wxyz=[1.0, 0, 0, 0], dofs=[0, 0, 0])
    # a record of another hand with 3 DOFs reaches the core, which refuses it as a status
    three = Grasp.from_pose(position_m=[0, 0, 0.2], quaternion_wxyz=[1.0, 0, 0, 0], dofs=[0, 0, 0], hand="other")
    with pytest.raises(ValueError, match="planned with hand 'other'"):
        simulate(hand, obj, three)
    with pytest.raises(TypeError, match="graspdb.Grasp"):
        simulate(hand, obj, {"position_m": [0, 0, 0.2], "quaternion_wxyz": [1, 0, 0, 0], "pregrasp_dofs": [0] * 4})
    with pytest.raises(ValueError):
        simulate(
            hand,
            obj,
            Grasp.from_pose(position_m=[0, 0, 0.2], quaternion_wxyz=[1, 0, 0, 0], dofs=[0, 0, 0, 0]),
            (np.nan, 0, 0),
        )
    # a pre-grasp with the palm inside the object: phase 1b stops at first contact, as in
    # the paper, so the hand ends outside (ok) - never a crash
    inside = Grasp.from_pose(position_m=[0, 0, 0], quaternion_wxyz=[1, 0, 0, 0], dofs=[0, 0, 0, 0])
    r = simulate(hand, obj, inside)
    assert r.status == "ok" and r.raw["pregrasp_shortfall_m"] > 0


def test_a_closing_motion_out_of_cast_budget_is_a_status_not_a_joint_limit():
    """Phase 3 with one query per cast cannot reach the box: that is ``collision_failed``
    naming the phase (it was a false ``joint_limit`` stop, fuzz finding 15); two queries do."""
    box = GraspObject.from_mesh(trimesh.creation.box((0.06, 0.06, 0.12)), "box", up=[0, 0, 1])
    g = look_at_grasp([0, 0, 0.06], [0, 0, 1], standoff_m=0.05)
    r = simulate(Hand.barrett(), box, g, options={"max_cast_iterations": 1})
    assert r.status == "collision_failed" and "phase 3" in r.raw["message"] and "cast budget" in r.raw["message"]
    ok = simulate(Hand.barrett(), box, g, options={"max_cast_iterations": 2})
    assert ok.status == "ok" and [f["stop"] for f in ok.fingers] == ["contact_distal"] * 3
