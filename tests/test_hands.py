"""Hands as data: descriptions built in Python, saved and loaded, used by every call."""

import json

import numpy as np
import pytest
import trimesh
from conftest import reference_wrenches
from pfc_rs import grid, hands, planner
from pfc_rs.graspdb import HAND_SHA256_KEY, Grasp, hand_mismatch
from pfc_rs.pipeline import GraspObject, Hand, look_at_grasp, simulate
from scipy.spatial import ConvexHull


def two_finger(name="pincer", material=None, mu=2.0):
    """A palm plate and two opposed one-joint fingers (DH a = 60 mm), closing toward the
    approach axis: finger i sits at x = +-40 mm and swings about the palm's y axis."""
    palm = hands.link("palm", [hands.box((0.05, 0.02, 0.005), hands.pose((0, 0, -0.005)))], material)
    chains = []
    for i, (x, rot) in enumerate(((0.04, [0.5, 0.5, -0.5, 0.5]), (-0.04, [0.5, -0.5, -0.5, -0.5]))):
        # base frame: z = joint axis (palm -y / +y), x = along the finger (palm +z) at q = 0
        finger = hands.link(f"finger{i}", [hands.box((0.03, 0.006, 0.01), hands.pose((-0.03, 0.0, 0.0)))], material)
        chains.append(
            hands.chain(
                f"finger{i}",
                [hands.revolute(i, a_m=0.06, limits_rad=(0.0, 1.5))],
                [finger],
                hands.pose((x, 0.0, 0.0), rot),
            )
        )
    dofs = [hands.dof("f0", 0.0, 1.5), hands.dof("f1", 0.0, 1.5)]
    return hands.description(name, palm, chains, dofs, mu=mu)


def box_object(size=(0.05, 0.04, 0.04), z=0.04):
    return GraspObject.from_mesh(trimesh.creation.box(size).apply_translation((0, 0, z)), "box", up=[0, 1, 0])


def dh(theta, d, a, alpha):
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1]])


def quat_matrix(q):
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def test_barrett_description_round_trips_to_the_identical_model(tmp_path):
    b = Hand.barrett()
    d = hands.barrett_description()
    path = hands.save_hand(b, tmp_path / "barrett.json")
    again = hands.load_hand(path)
    assert again.to_dict() == b.to_dict()
    assert Hand.from_description(d).to_dict() == b.to_dict()
    assert again.sha256 == b.sha256 and again.record_name == "barrett_bh8_280"
    # bit-identical simulation, link meshes and virtual contacts
    obj = box_object((0.06, 0.06, 0.12), 0.0)
    g = look_at_grasp([0, 0, 0], [0, 0, 1], standoff_m=0.1, dofs=[0.3, 0, 0, 0])
    r1, r2 = simulate(b, obj, g), simulate(again, obj, g)
    assert r1.status == "ok" and r1.epsilon == r2.epsilon
    assert np.array_equal(r1.contacts["points"], r2.contacts["points"])
    assert np.array_equal(b.hand_mesh([0.2, 0.5, 0.5, 0.5]).vertices, again.hand_mesh([0.2, 0.5, 0.5, 0.5]).vertices)
    # the file is plain JSON of the documented format
    j = json.loads(path.read_text())
    assert j["format"] == "pfc_rs.hand" and j["version"] == 1 and len(j["chains"]) == 3
    assert len(j["virtual_contacts"]) == 19 and len(j["eigengrasps"]["directions"]) == 2


def test_custom_hand_kinematics_follow_its_dh_description():
    d = two_finger()
    h = Hand.from_description(d)
    assert h.dof_names == ["f0", "f1"] and h.link_names == ["palm", "finger0", "finger1"]
    for q in ([0.0, 0.0], [0.4, 1.1]):
        poses = h.fk(q)
        for i, ch in enumerate(d["chains"]):
            base = np.eye(4)
            base[:3, :3] = quat_matrix(ch["base"]["quaternion_wxyz"])
            base[:3, 3] = ch["base"]["position_m"]
            j = ch["joints"][0]["dh"]
            want = base @ dh(q[i] + j["theta_offset_rad"], j["d_m"], j["a_m"], j["alpha_rad"])
            assert np.allclose(poses[1 + i], want, atol=1e-12)
    # at q = 0 the fingers point along the approach (+z), 60 mm long
    tips = h.fk([0.0, 0.0])[1:, :3, 3]
    assert np.allclose(tips, [[0.04, 0, 0.06], [-0.04, 0, 0.06]], atol=1e-12)


def test_custom_hand_simulates_and_its_epsilon_is_qhulls():
    h = Hand.from_description(two_finger())
    obj = box_object()
    g = Grasp.from_pose(np.eye(4), np.zeros(2), hand=h)
    r = simulate(h, obj, g, options={"phase2b": "never"})
    assert r.status == "ok"
    links = set(int(k) for k in r.contacts["links"])
    assert links == {1, 2}  # both fingers stopped on the box
    assert r.raw["contacts"]["gaps_m"].max() <= 1e-4
    # epsilon from the contacts, independently: qhull on GraspIt!'s L1 wrenches
    p, n = r.contacts["points"], r.contacts["normals"]
    w = reference_wrenches(p, n, 2.0, 8, obj.center_of_gravity, obj.max_radius_m)
    hull = ConvexHull(w)
    eps = -hull.equations[:, -1].max()
    assert r.epsilon == pytest.approx(eps, rel=1e-9, abs=1e-12)


def test_friction_from_materials_uses_graspits_table():
    h = Hand.from_description(two_finger(material="wood"))
    assert h.link_materials == ["wood", "wood", "wood"]
    obj = box_object()
    obj.material = "glass"
    g = Grasp.from_pose(np.eye(4), np.zeros(2), hand=h)
    r_mat = simulate(h, obj, g, options={"phase2b": "never", "friction": "materials"})
    r_mu = simulate(h, obj, g, options={"phase2b": "never", "mu": hands.friction("wood", "glass")})
    assert hands.friction("wood", "glass") == 0.3 and hands.FRICTION_TABLE["rubber"]["rubber"] == 2.0
    assert r_mat.epsilon == r_mu.epsilon and r_mat.epsilon != simulate(h, obj, g, options={"phase2b": "never"}).epsilon
    with pytest.raises(ValueError, match="no material"):
        simulate(Hand.from_description(two_finger()), obj, g, options={"friction": "materials"})
    obj.material = None
    with pytest.raises(ValueError, match="object's material"):
        simulate(h, obj, g, options={"friction": "materials"})


def test_contact_threshold_option_widens_contacts():
    h = Hand.from_description(two_finger())
    obj = box_object()
    g = Grasp.from_pose(np.eye(4), np.zeros(2), hand=h)
    r = simulate(h, obj, g, options={"phase2b": "never", "threshold_m": hands.GRASPIT_CONTACT_THRESHOLD_M})
    gaps = r.raw["contacts"]["gaps_m"]
    assert hands.GRASPIT_CONTACT_THRESHOLD_M == 2e-4
    assert r.status == "ok" and gaps.max() <= 2e-4 and gaps.min() >= 0


@pytest.mark.parametrize(
    "edit, msg",
    [
        (lambda d: d.pop("dofs"), r"hand\.dofs: missing"),
        (lambda d: d["chains"][0]["joints"][0].update(dof=5), "DOF 5"),
        (
            lambda d: d["chains"][1]["links"][0].update(material="velvet"),
            r"hand\.chains\[1\]\.links\[0\]\.material.*velvet",
        ),
        (lambda d: d["palm"]["parts"][0].update(shape="torus"), r"hand\.palm\.parts\[0\]\.shape.*torus"),
        (
            lambda d: d["chains"][0]["base"].update(quaternion_wxyz=[1, 1, 0, 0]),
            r"hand\.chains\[0\]\.base\.quaternion_wxyz",
        ),
        (lambda d: d["chains"][0]["joints"][0]["dh"].update(a_m="long"), r"hand\.chains\[0\]\.joints\[0\]\.dh\.a_m"),
        (lambda d: d["chains"][0]["joints"][0].update(limits_rad=[1.0, 0.0]), "limits"),
        (lambda d: d.update(version=7), "version 7"),
        (lambda d: d.update(colour="red"), "colour"),
        (lambda d: d["palm"]["parts"][0].update(half_extents_m=[0.1, 0.0, 0.1]), "half extent"),
    ],
)
def test_bad_descriptions_name_the_field(edit, msg):
    d = two_finger()
    edit(d)
    with pytest.raises(ValueError, match=msg):
        Hand.from_description(d)


def test_bad_hand_file_names_the_file(tmp_path):
    p = tmp_path / "h.json"
    p.write_text("{not json")
    with pytest.raises(ValueError, match="h.json"):
        hands.load_hand(p)


def test_mesh_parts_become_their_convex_hull():
    d = two_finger()
    m = trimesh.creation.icosphere(radius=0.01)
    d["palm"]["parts"] = [{"shape": "mesh", "vertices_m": m.vertices.tolist(), "faces": m.faces.tolist()}]
    h = Hand.from_description(d)
    v = h.link_meshes([0.0, 0.0])[0].vertices
    assert np.linalg.norm(v, axis=1).max() == pytest.approx(0.01, rel=1e-9)
    assert h.to_dict()["palm"]["parts"][0]["shape"] == "convex_hull"


def test_grid_with_a_custom_hand_matches_simulate_and_its_description_rebuilds_it():
    from pfc_rs import _core

    h = Hand.from_description(two_finger())
    obj = box_object()
    g = Grasp.from_pose(np.eye(4), [0.0, 0.0], hand=h, grasp_id="g")
    model = grid.ErrorModel.grid(4, 2, 10, 10)
    s, poses = grid.evaluate(
        h, obj, [g], model, mode="epsilon", per_pose=True, sim_options={"phase2b": "never"}, progress=False
    )
    # each pose equals a direct simulation at that perturbation
    c = grid.rotation_center(h, obj, g, sim_options={"phase2b": "never"})
    assert c["source"] == "simulated_contacts"
    pg = Grasp.from_pose(np.eye(4), np.zeros(2), hand=h)
    for row in poses.head(5).iter_rows(named=True):
        r = simulate(
            h,
            obj,
            pg,
            (row["dx_mm"] * 1e-3, row["dy_mm"] * 1e-3, np.radians(row["dtheta_deg"])),
            center=c["center_m"],
            options={"phase2b": "never"},
        )
        assert r.epsilon == row["epsilon"]
    # the hand's description (what a Ray worker gets) rebuilds the same scene
    key, desc = grid._hand_identity(h)
    assert key == "sha256:" + h.sha256 and desc == h.to_dict()
    sc = _core.GridScene(
        obj.loaded.vertices,
        obj.loaded.faces,
        _core.Hand.from_dict(desc),
        cog=list(obj.center_of_gravity),
        max_radius_m=obj.max_radius_m,
    )
    opts = grid._options("epsilon", [0.0, 1.0, 0.0], None, {"phase2b": "never"})
    ((_, gd),) = grid._grasp_list([g])
    cols, s2 = _core.grid_evaluate(sc, gd, model.to_dict(), opts)
    assert np.array_equal(cols["epsilon"], poses["epsilon"].to_numpy()) and s2["p_fc"] == s["p_fc"][0]
    assert grid._hand_identity("barrett") == ("barrett", None) == grid._hand_identity(Hand.barrett())


def test_grid_detail_columns_explain_each_pose():
    b = Hand.barrett()
    obj = box_object((0.06, 0.06, 0.12), -0.06)
    g = Grasp.from_pose(position_m=[0, 0, 0.05], quaternion_wxyz=[0, 1, 0, 0], dofs=[0, 0, 0, 0], grasp_id="0")
    model = grid.ErrorModel.grid(10, 10, 20, 20)
    s, poses = grid.evaluate(b, obj, [g], model, per_pose=True, detail=True, progress=False)
    assert set(grid.DETAIL_COLUMNS) <= set(poses.columns)
    c = grid.rotation_center(b, obj, g)
    pg = g
    for row in poses.iter_rows(named=True):
        r = simulate(
            b, obj, pg, (row["dx_mm"] * 1e-3, row["dy_mm"] * 1e-3, np.radians(row["dtheta_deg"])), center=c["center_m"]
        )
        assert row["contact_links"] == [int(k) for k in r.contacts["links"]]
        assert np.array_equal(np.asarray(row["contact_points_m"]).reshape(-1, 3), r.contacts["points"])
        assert row["links_touched"] == sorted(set(row["contact_links"])) and row["n_contacts"] == r.n_contacts
        assert row["phase2b_travel_mm"] == 1e3 * r.raw["phase2b_travel_m"]
        assert row["breakaway_rad"] == [f["breakaway_rad"] for f in r.fingers]
    with pytest.raises(ValueError, match="per_pose"):
        grid.evaluate(b, obj, [g], model, detail=True)


def test_rotation_center_is_the_planned_contacts_centroid():
    b = Hand.barrett()
    obj = box_object((0.06, 0.06, 0.12), -0.06)
    pts = [[0.03, 0, -0.02], [-0.03, 0, -0.02], [0, 0.03, -0.05]]
    g = Grasp.from_pose(
        position_m=[0, 0, 0.05],
        quaternion_wxyz=[0, 1, 0, 0],
        dofs=[0, 0, 0, 0],
        contacts_m=pts,
        contact_links=[3, 6, 8],
    )
    c = grid.rotation_center(b, obj, g)
    assert c["source"] == "planned_contacts" and np.allclose(c["center_m"], np.mean(pts, axis=0), atol=1e-15)
    assert grid.rotation_center(b, obj, g, center=[0.01, 0, 0])["source"] == "option"


def test_sampling_planner_plans_with_a_custom_hand_and_records_it():
    h = Hand.from_description(two_finger())
    obj = box_object((0.05, 0.04, 0.04), 0.0)
    db = planner.plan(
        h, obj, n_grasps=2, seed=0, method="sampling", options=planner.PlannerOptions(samples=60, refine_rounds=2)
    )
    assert db, "the pincer should find a force-closure grasp on a small box"
    for g in db:
        assert g.hand == "pincer" and g.metadata[HAND_SHA256_KEY] == h.sha256 and len(g.pregrasp_dofs) == 2
        assert hand_mismatch(g, h) is None
        assert "planned with hand 'pincer'" in hand_mismatch(g, Hand.barrett())
        other = Hand.from_description(two_finger(mu=1.0))  # same name, another model
        assert "another model" in hand_mismatch(g, other)
        assert planner.replay(h, obj, g)["epsilon"] == g.planned_epsilon


def test_eigengrasp_planner_needs_eigengrasps():
    h = Hand.from_description(two_finger())
    with pytest.raises(ValueError, match="eigengrasp|virtual"):
        planner.plan(h, box_object(), n_grasps=1, options=planner.EigengraspOptions(max_steps=30_100))
