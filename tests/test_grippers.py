"""Parallel-jaw grippers (prismatic fingers) through the whole pipeline, from URDF and MJCF.

The gripper is Franka-hand-like, written here from its public dimensions (fingers 58.4 mm
above the hand frame, each opening 0-40 mm along y, the second mimicking the first): a
palm box and two box fingers. References are independent of the pipeline: trimesh's
proximity and ray queries for the contacts, scipy's qhull for epsilon, MuJoCo's own forward
kinematics for the MJCF reader."""

import math

import numpy as np
import pfc_rs
import pytest
import trimesh
from pfc_rs import grid, hands, mjcf
from pfc_rs.graspdb import Grasp
from pfc_rs.pipeline import GraspObject, Hand, pose_matrix, simulate
from scipy.spatial import ConvexHull

FINGER_Z_M = 0.0584  # finger joints above the hand frame
FINGER = (0.02, 0.012, 0.054)  # x, y (thickness), z (length) of a finger box


def gripper_urdf(name: str = "jaw", mesh_file: str | None = None) -> str:
    """Hand box under the fingers; finger1 on +y opens along +y, finger2 mirrors it."""
    fx, fy, fz = FINGER
    geo = f'<mesh filename="{mesh_file}"/>' if mesh_file else f'<box size="{fx} {fy} {fz}"/>'
    fingers = []
    for i, (s, ax) in enumerate(((1, "0 1 0"), (-1, "0 -1 0")), start=1):
        mimic = '<mimic joint="finger_joint1" multiplier="1" offset="0"/>' if i == 2 else ""
        origin = f'<origin xyz="0 {s * fy / 2} {fz / 2}"/>' if not mesh_file else ""
        fingers += [
            f'<joint name="finger_joint{i}" type="prismatic"><parent link="hand"/><child link="finger{i}"/>'
            f'<origin xyz="0 0 {FINGER_Z_M}"/><axis xyz="{ax}"/><limit lower="0" upper="0.04" effort="20" '
            f'velocity="0.2"/>{mimic}</joint>',
            f'<link name="finger{i}"><collision>{origin}<geometry>{geo}</geometry></collision></link>',
        ]
    return "\n".join(
        [
            f'<robot name="{name}">',
            f'<link name="hand"><collision><origin xyz="0 0 {FINGER_Z_M / 2}"/><geometry>'
            f'<box size="0.05 0.2 {FINGER_Z_M}"/></geometry></collision></link>',
            *fingers,
            "</robot>",
        ]
    )


def gripper_mjcf() -> str:
    """The same gripper in MJCF: slide joints, half-size boxes, a joint equality."""
    fx, fy, fz = FINGER
    return f"""<mujoco model="jaw">
  <compiler angle="radian"/>
  <default><joint type="slide" range="0 0.04"/><default class="pad"><geom type="box"/></default></default>
  <worldbody>
    <body name="hand">
      <geom type="box" size="0.025 0.1 {FINGER_Z_M / 2}" pos="0 0 {FINGER_Z_M / 2}"/>
      <body name="finger1" pos="0 0 {FINGER_Z_M}" childclass="pad">
        <joint name="finger_joint1" axis="0 1 0"/>
        <geom size="{fx / 2} {fy / 2} {fz / 2}" pos="0 {fy / 2} {fz / 2}"/>
      </body>
      <body name="finger2" pos="0 0 {FINGER_Z_M}" childclass="pad">
        <joint name="finger_joint2" axis="0 -1 0"/>
        <geom size="{fx / 2} {fy / 2} {fz / 2}" pos="0 {-fy / 2} {fz / 2}"/>
        <site name="tip" pos="0 0 {fz}"/>
      </body>
    </body>
  </worldbody>
  <equality><joint joint1="finger_joint2" joint2="finger_joint1" polycoef="0 1 0 0 0"/></equality>
  <actuator><position joint="finger_joint1" kp="100"/></actuator>
</mujoco>
"""


BOX = (0.03, 0.04, 0.06)  # object extents (m): the jaws close across its 40 mm


@pytest.fixture
def gripper(tmp_path):
    p = tmp_path / "jaw.urdf"
    p.write_text(gripper_urdf())
    return Hand.load(p)


@pytest.fixture
def box():
    return trimesh.creation.box(extents=BOX)


def top_pose(z=0.1004, x=0.0) -> np.ndarray:
    """Palm above the box, approaching down (-z), the fingers straddling it along y."""
    pose = np.diag([1.0, -1.0, -1.0, 1.0])
    pose[:3, 3] = [x, 0.0, z]
    return pose


def top_grasp(hand, z=0.1004, x=0.0, **kw) -> Grasp:
    return Grasp.from_pose(top_pose(z, x), [-0.04], hand=hand, **kw)


def test_prismatic_urdf_loads_with_coupled_jaws(gripper):
    d = gripper.to_dict()
    assert gripper.num_dofs == 1 and gripper.dof_names == ["finger_joint1"]
    # finger1 opens along +y away from the approach axis: the DOF is the negated opening
    assert np.allclose(gripper.dof_limits, [[-0.04, 0.0]])
    assert d["dofs"][0].keys() >= {"min_m", "max_m"} and "min_rad" not in d["dofs"][0]
    joints = [ch["joints"][0] for ch in d["chains"]]
    assert all(j["type"] == "prismatic" and j["limits_m"] == [0.0, 0.04] for j in joints)
    assert [j["ratio"] for j in joints] == [-1.0, -1.0]
    # forward kinematics: each finger box slides along its URDF axis by the opening
    for q in (0.0, 0.013, 0.04):
        fk = gripper.fk([-q])
        for k, s in ((1, 1), (2, -1)):
            part = d["chains"][k - 1]["links"][0]["parts"][0]
            c = fk[k] @ pose_matrix(part["pose"]["position_m"], part["pose"]["quaternion_wxyz"])
            assert np.allclose(c[:3, 3], [0, s * (q + FINGER[1] / 2), FINGER_Z_M + FINGER[2] / 2], atol=1e-12)
    # the description round-trips through the hand file
    assert Hand.from_description(hands.canonical(gripper.description())).sha256 == gripper.sha256


def test_jaws_close_on_a_box_with_two_opposing_contacts(gripper, box):
    obj = GraspObject.from_mesh(box, "box", up=[0, 0, 1])
    r = simulate(gripper, obj, top_grasp(gripper), options={"phase2b": "never", "mu": 0.5})
    assert r.status == "ok" and [f["stop"] for f in r.fingers] == ["contact_distal"] * 2
    links, pts, nrm = r.contacts["links"], r.contacts["points"], r.contacts["normals"]
    assert set(links) == {1, 2}
    # each jaw stopped in the contact window (gap 25-50 um) off its box face
    q = -r.dofs[0]
    assert 0.02 + 25e-6 - 1e-9 <= q <= 0.02 + 50e-6 + 1e-9 and np.allclose(r.joints, [q, q])
    # palm y = -object y: finger1 (palm +y) presses the -y face, inward normal +y
    for link, s in ((1, -1), (2, 1)):
        m = links == link
        assert m.sum() >= 2
        assert np.allclose(nrm[m], [0, -s, 0], atol=1e-9)
        # independent reference: trimesh's closest points are the contacts themselves, and a
        # ray shot along the normal from just outside hits the box there, on a face whose
        # outward normal is the contact normal reversed
        closest, dist, _ = trimesh.proximity.closest_point(box, pts[m])
        assert np.allclose(closest, pts[m], atol=1e-9) and np.all(dist < 1e-9)
        hits, _, tri = box.ray.intersects_location(pts[m] - 0.01 * nrm[m], nrm[m], multiple_hits=False)
        assert len(hits) == m.sum()
        assert np.allclose(box.face_normals[tri], -nrm[m][0], atol=1e-12)
        # the contacts lie on the overlap of the finger face and the box face
        assert np.all(np.abs(pts[m][:, 0]) <= FINGER[0] / 2 + 1e-9)
        assert np.all((pts[m][:, 2] >= 0.1004 - FINGER_Z_M - FINGER[2] - 1e-9) & (pts[m][:, 2] <= BOX[2] / 2 + 1e-9))
    assert r.force_closure and r.epsilon > 0.001
    # epsilon is the qhull reference's on the same contact wrenches
    w = pfc_rs.contact_wrenches(pts, nrm, mu=0.5, center=obj.center_of_gravity, radius=obj.max_radius_m)
    h = ConvexHull(w)
    assert abs(r.epsilon - float(-h.equations[:, -1].max())) < 1e-9


def test_jaws_stop_at_their_limit_on_nothing(gripper, box):
    obj = GraspObject.from_mesh(box, "box", up=[0, 0, 1])
    far = top_grasp(gripper, x=0.5)  # beside the box: nothing between the jaws
    r = simulate(gripper, obj, far, options={"phase2b": "never"})
    assert r.status == "no_contact" and [f["stop"] for f in r.fingers] == ["joint_limit"] * 2
    assert r.dofs[0] == 0.0 and list(r.joints) == [0.0, 0.0]  # closed exactly onto the limit


def test_thin_plate_is_not_tunnelled(gripper):
    # a 1 mm plate between the open jaws: each jaw stops on it, none passes through
    plate = trimesh.creation.box(extents=(0.01, 0.001, 0.05))
    obj = GraspObject.from_mesh(plate, "plate", up=[0, 0, 1])
    r = simulate(gripper, obj, top_grasp(gripper, z=0.1), options={"phase2b": "never"})
    assert r.status == "ok" and set(r.contacts["links"]) == {1, 2}
    assert 0.0005 < -r.dofs[0] < 0.0006


def test_gripper_evaluates_pfc_end_to_end(gripper, box):
    obj = GraspObject.from_mesh(box, "box", up=[0, 0, 1])
    g = top_grasp(gripper, contacts_m=[[0, -0.02, 0.0], [0, 0.02, 0.0]], contact_links=[1, 2])  # fingertips: no 2b
    s = grid.evaluate(
        gripper, obj, [g], grid.ErrorModel.grid(4, 2, 10, 10), mode="epsilon", progress=False, sim_options={"mu": 0.5}
    )
    assert s["n_poses"][0] == 75 and s["planned_status"][0] == "ok" and 0 < s["p_fc"][0] <= 1


def test_sampling_planner_plans_gripper_grasps(gripper, box):
    from pfc_rs import planner

    obj = GraspObject.from_mesh(box, "box", up=[0, 0, 1])
    opts = planner.PlannerOptions(samples=24, refine_rounds=1)
    gs = planner.plan(gripper, obj, 2, seed=1, method="sampling", options=opts, quiet=True)
    assert gs and all(g.hand == "jaw" for g in gs)
    s = grid.evaluate(gripper, obj, gs, grid.ErrorModel.grid(2, 2, 5, 5), progress=False)
    assert (s["planned_status"] == "ok").all()
    # the Eigengrasp planner needs eigengrasps and virtual contacts, which the URDF lacks
    with pytest.raises(ValueError, match="no eigengrasps and no virtual contacts.*method=.sampling."):
        planner.plan(gripper, obj, 1, method="eigengrasp", quiet=True)


def test_urdf_and_mjcf_of_one_gripper_simulate_identically(tmp_path, gripper, box):
    p = tmp_path / "jaw.xml"
    p.write_text(gripper_mjcf())
    m = Hand.load(p)
    assert m.sha256 == gripper.sha256  # the same model (the file it came from aside)
    obj = GraspObject.from_mesh(box, "box", up=[0, 0, 1])
    for pert in ((0, 0, 0), (0.003, -0.002, 0.1)):
        a = simulate(gripper, obj, top_grasp(gripper), pert, options={"mu": 0.5})
        b = simulate(m, obj, top_grasp(m), pert, options={"mu": 0.5})
        assert a.epsilon == b.epsilon and np.array_equal(a.contacts["points"], b.contacts["points"])
        assert np.array_equal(a.joints, b.joints) and np.array_equal(a.palm_pose, b.palm_pose)


def test_mesh_fingers_from_stl(tmp_path, box):
    fx, fy, fz = FINGER
    finger = trimesh.creation.box(extents=FINGER).apply_translation((0, fy / 2, fz / 2))
    finger.export(tmp_path / "finger1.stl")
    text = gripper_urdf(mesh_file="finger1.stl").replace(  # finger2: the same mesh mirrored
        'finger2"><collision><geometry><mesh filename="finger1.stl"/>',
        'finger2"><collision><geometry><mesh filename="finger1.stl" scale="1 -1 1"/>',
    )
    (tmp_path / "mesh.urdf").write_text(text)
    h = Hand.load(tmp_path / "mesh.urdf")
    obj = GraspObject.from_mesh(box, "box", up=[0, 0, 1])
    r = simulate(h, obj, top_grasp(h), options={"phase2b": "never", "mu": 0.5})
    assert r.status == "ok" and set(r.contacts["links"]) == {1, 2} and r.force_closure


def test_mjcf_kinematics_match_mujoco(tmp_path):
    """A revolute two-joint finger and a slide, with euler/axisangle frames, joint positions
    off the body origin and degrees: every box's pose agrees with MuJoCo's own."""
    mujoco = pytest.importorskip("mujoco")
    xml = """<mujoco model="mix">
  <compiler angle="degree" eulerseq="xyz"/>
  <worldbody><body name="palm">
    <geom type="box" size="0.04 0.04 0.01"/>
    <body name="prox" pos="0.03 0 0.01" euler="0 -20 30">
      <joint name="j0" type="hinge" axis="0 1 0" pos="0 0 0.005" range="0 90"/>
      <geom type="box" size="0.006 0.01 0.025" pos="0 0 0.025"/>
      <body name="dist" pos="0 0 0.05" axisangle="1 0 0 15">
        <joint name="j1" axis="0 1 0" range="0 60"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.03" size="0.006"/>
        <geom type="box" size="0.005 0.008 0.01" pos="0 0 0.02" quat="0.9 0.1 0.2 0.1"/>
      </body>
    </body>
    <body name="jaw" pos="-0.03 0 0.01">
      <joint name="s0" type="slide" axis="-1 0 0.2" range="0 0.02"/>
      <geom type="box" size="0.004 0.01 0.02" pos="0 0 0.02"/>
    </body>
  </body></worldbody>
  <equality><joint joint1="j1" joint2="j0" polycoef="0.1 0.5 0 0 0"/></equality>
</mujoco>"""
    p = tmp_path / "mix.xml"
    p.write_text(xml)
    h = Hand.load(p)
    d = h.to_dict()
    assert h.dof_names == ["j0", "s0"]
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    for j0, s0 in ((0.0, 0.0), (0.7, 0.013), (1.4, 0.02)):
        data.qpos[:] = [j0, 0.1 + 0.5 * j0, s0]
        mujoco.mj_kinematics(model, data)
        dofs = [j0, s0 if h.dof_limits[1][1] > 0 else -s0]
        fk = h.fk(dofs)
        links = [d["chains"][0]["links"][0], d["chains"][0]["links"][1], d["chains"][1]["links"][0]]
        where = [1, 2, 3]
        gi = [1, 3, 4]  # MuJoCo geom ids of the boxes (0 = palm, 2 = capsule)
        for lk, li, g in zip(links, where, gi):
            part = [pp for pp in lk["parts"] if pp["shape"] == "box"][0]
            got = fk[li] @ pose_matrix(part["pose"]["position_m"], part["pose"]["quaternion_wxyz"])
            assert np.allclose(got[:3, 3], data.geom_xpos[g], atol=1e-12)
            # box axes agree up to the symmetry of a box (axis signs)
            assert np.allclose(np.abs(got[:3, :3].T @ data.geom_xmat[g].reshape(3, 3)), np.eye(3), atol=1e-9)
            assert np.allclose(part["half_extents_m"], model.geom_size[g], atol=1e-15)
        cap = [pp for pp in d["chains"][0]["links"][1]["parts"] if pp["shape"] == "capsule"][0]
        c = fk[2] @ pose_matrix(cap["pose"]["position_m"], cap["pose"]["quaternion_wxyz"])
        mid = c[:3, :3] @ (np.add(cap["a_m"], cap["b_m"]) / 2) + c[:3, 3]
        assert np.allclose(mid, data.geom_xpos[2], atol=1e-12) and cap["radius_m"] == model.geom_size[2][0]


@pytest.mark.parametrize(
    "bad, match",
    [
        (
            '<mujoco><worldbody><body name="p"><geom type="plane" size="1 1 1"/></body></worldbody></mujoco>',
            "geom type 'plane' is not supported",
        ),
        (
            '<mujoco><worldbody><body name="p"><geom type="box" size="1 1 1"/><body name="f"><joint name="b" type="ball"/>'
            '<geom type="sphere" size="0.1"/></body></body></worldbody></mujoco>',
            "type 'ball' is not supported",
        ),
        ('<mujoco><worldbody><body name="p"><freejoint/></body></worldbody></mujoco>', "freejoint"),
        (
            '<mujoco><worldbody><body name="p"><body name="f"><joint name="h"/><geom size="0.1"/></body></body>'
            "</worldbody></mujoco>",
            "'h'.*needs a range",
        ),
        (
            '<mujoco><tendon><fixed name="t"><joint joint="h" coef="1"/></fixed></tendon><worldbody><body name="p"/>'
            "</worldbody></mujoco>",
            "tendon",
        ),
        (
            '<mujoco><worldbody><body name="p"/></worldbody><equality><connect body1="p" anchor="0 0 0"/></equality>'
            "</mujoco>",
            "only joint equalities",
        ),
        (
            '<mujoco><worldbody><body name="p"><body name="f"><joint name="a" range="0 1"/><geom size="0.1"/></body>'
            '</body></worldbody><equality><joint joint1="a" joint2="a" polycoef="0 1 0.5 0 0"/></equality></mujoco>',
            "only linear couplings",
        ),
        ('<mujoco><include file="x.xml"/></mujoco>', "include"),
        (
            '<mujoco><worldbody><body name="p"><body name="f"><joint name="a" range="0 1"/><joint name="b" range="0 1"/>'
            "</body></body></worldbody></mujoco>",
            "2 joints in one body",
        ),
    ],
)
def test_bad_mjcf_is_a_clear_error(tmp_path, bad, match):
    p = tmp_path / "bad.mjcf"
    p.write_text(bad)
    with pytest.raises(ValueError, match=match):
        hands.load_hand(p)
    assert mjcf.is_mjcf(p)


@pytest.mark.parametrize(
    "edit, match",
    [
        (
            lambda t: t.replace('<limit lower="0" upper="0.04" effort="20" velocity="0.2"/><mimic', "<mimic"),
            "finger_joint2.*needs <limit",
        ),
        (lambda t: t.replace('lower="0" upper="0.04"', 'lower="0.05" upper="0.04"', 1), "finger_joint1.*ordered"),
        (
            lambda t: t.replace(
                'type="prismatic"><parent link="hand"/><child link="finger2"/>',
                'type="revolute"><parent link="hand"/><child link="finger2"/>',
            ),
            "revolute joint mimics",
        ),
        (lambda t: t.replace('type="prismatic"', 'type="planar"', 1), "planar.*not supported"),
    ],
)
def test_bad_gripper_urdf_is_a_clear_error(tmp_path, edit, match):
    p = tmp_path / "bad.urdf"
    p.write_text(edit(gripper_urdf()))
    with pytest.raises(ValueError, match=match):
        hands.load_hand(p)


def test_bad_prismatic_json_fields_are_named():
    d = hands.description(
        "j",
        hands.link("palm", [hands.box([0.01] * 3)]),
        [hands.chain("c", [hands.prismatic(0)], [hands.link("f", [hands.box([0.01] * 3)])])],
        [hands.dof("q", 0, 0.04, metres=True)],
    )
    Hand.from_description(d)
    bad = {**d, "chains": [{**d["chains"][0], "joints": [{**d["chains"][0]["joints"][0], "limits_rad": [0, 1]}]}]}
    with pytest.raises(ValueError, match="limits_rad.*prismatic joint gives its limits as limits_m"):
        Hand.from_description(bad)
    bad = {**d, "dofs": [{"name": "q", "min_m": 0, "max_rad": 1, "closes": True}]}
    with pytest.raises(ValueError, match="not both"):
        Hand.from_description(bad)
    bad = {**d, "chains": [{**d["chains"][0], "joints": [{**d["chains"][0]["joints"][0], "type": "screw"}]}]}
    with pytest.raises(ValueError, match="type.*screw"):
        Hand.from_description(bad)


def test_graspit_prismatic_dh_joint(tmp_path):
    from graspit_files import box_iv

    iv = tmp_path / "iv"
    iv.mkdir()
    (iv / "palm.xml").write_text(
        '<?xml version="1.0"?><root><material>plastic</material>'
        '<geometryFile type="Inventor">palm.iv</geometryFile></root>'
    )
    (iv / "palm.iv").write_text(box_iv((-25, -100, 0), (25, 100, 58)))
    (iv / "f.xml").write_text(
        '<?xml version="1.0"?><root><material>rubber</material><geometryFile type="Inventor">f.iv</geometryFile></root>'
    )
    (iv / "f.iv").write_text(box_iv((-10, -6, 0), (10, 6, 54)))
    chain = (
        "<chain><transform><translation>0 0 58.4</translation></transform>"
        '<joint type="Prismatic"><theta>0</theta><d>d0*-1+40</d><a>0</a><alpha>0</alpha>'
        "<minValue>0</minValue><maxValue>40</maxValue></joint>"
        '<link dynamicJointType="Prismatic">f.xml</link></chain>'
    )
    (tmp_path / "jaw.xml").write_text(
        f'<?xml version="1.0"?><robot type="Jaw"><palm>palm.xml</palm>'
        f'<dof type="r"><defaultVelocity>1</defaultVelocity></dof>{chain}</robot>'
    )
    h = Hand.load(tmp_path / "jaw.xml")
    j = h.to_dict()["chains"][0]["joints"][0]
    assert j["type"] == "prismatic" and j["ratio"] == -1.0 and j["dh"]["d_m"] == pytest.approx(0.04)
    assert np.allclose(h.dof_limits, [[-0.04, 0.0]])
    fk = h.fk([-0.01])  # d = 40 mm + 10 mm along the chain's z
    assert np.allclose(fk[1][:3, 3], [0, 0, 0.0584 + 0.05], atol=1e-12)
    assert math.isclose(h.to_dict()["dofs"][0]["max_m"], 0.0, abs_tol=0)


def test_cli_plans_and_evaluates_with_a_urdf_gripper(tmp_path, box):
    import polars as pl
    from pfc_rs import graspdb
    from pfc_rs.cli import main

    (tmp_path / "jaw.urdf").write_text(gripper_urdf())
    objs = tmp_path / "objects"
    objs.mkdir()
    box.export(objs / "box.stl")
    db, run = tmp_path / "db.parquet", tmp_path / "run"
    assert (
        main(
            [
                "plan",
                str(objs / "box.stl"),
                "--hand",
                str(tmp_path / "jaw.urdf"),
                "--planner",
                "sampling",
                "-k",
                "2",
                "--up",
                "0",
                "0",
                "1",
                "--out",
                str(db),
                "-q",
            ]
        )
        == 0
    )
    grasps = graspdb.read_database(db)
    assert grasps and all(g.hand == "jaw" for g in grasps)
    assert (
        main(
            [
                "evaluate",
                str(db),
                "--objects",
                str(objs),
                "--hand",
                str(tmp_path / "jaw.urdf"),
                "--out",
                str(run),
                "--grid",
                "4",
                "2",
                "10",
                "10",
                "-q",
            ]
        )
        == 0
    )
    res = pl.read_parquet(run / "results.parquet")
    assert res.height == len(grasps) and res["p_fc"].is_between(0, 1).all()


def test_revolute_then_prismatic_chain_does_not_penetrate():
    """Fingers that swing (revolute) and extend (prismatic) at once: the mixed motion is cast
    by conservative advancement with the slide's speed in the bound; each stops on the box in
    the contact window, never inside it."""
    # one DOF drives both: the swing at 1 rad and the extension at 20 mm per unit
    fingers, dofs = [], [hands.dof("close", 0, 1.2)]
    r2 = math.sqrt(0.5)
    for i, s in enumerate((1, -1)):
        # base z = the swing axis (palm +-x); at swing 0 the slide (z of the joint-1 frame)
        # points up, and the swing turns it toward the palm axis
        fingers.append(
            hands.chain(
                f"f{i}",
                [
                    hands.revolute(0, alpha_rad=-math.pi / 2, theta_offset_rad=s * math.pi / 2, limits_rad=(0, 1.2)),
                    hands.prismatic(0, d_m=0.02, ratio=0.02, limits_m=(0, 0.03)),
                ],
                [
                    hands.link(f"k{i}", []),
                    hands.link(f"t{i}", [hands.box([0.006, 0.006, 0.02], hands.pose([0, 0, 0.02]))]),
                ],
                base=hands.pose([0, s * 0.05, 0], [r2, 0, s * r2, 0]),
            )
        )
    d = hands.description(
        "swing", hands.link("palm", [hands.box([0.06, 0.06, 0.005], hands.pose([0, 0, -0.005]))]), fingers, dofs
    )
    h = Hand.from_description(d)
    tip = h.fk([0.0])
    assert np.allclose(tip[2][:3, 2], [0, 0, 1], atol=1e-12) and np.allclose(tip[4][:3, 2], [0, 0, 1], atol=1e-12)
    obj = GraspObject.from_mesh(
        trimesh.creation.box(extents=(0.04, 0.04, 0.04)).apply_translation((0, 0, 0.03)), "box", up=[0, 0, 1]
    )
    r = simulate(
        h, obj, Grasp.from_pose(np.eye(4), [0.0], hand=h), options={"phase2b": "never", "check_penetration": True}
    )
    assert r.status == "ok" and r.raw["max_penetration_m"] == 0.0
    assert [f["stop"] for f in r.fingers] == ["contact_distal"] * 2
    assert 0.1 < r.joints[0] < 1.2 and r.joints[1] == pytest.approx(0.02 * r.joints[0])  # mid-way, both moving
    for link in (2, 4):
        m = r.contacts["links"] == link
        assert m.any() and np.all(r.contacts["gaps_m"][m] <= 5e-5 + 1e-12)


def robotiq_like_urdf() -> str:
    """A Robotiq-2F-85-like linkage, our own dimensions: each side an outer knuckle (the
    driven joint, or its mirror mimic) carrying an inner finger that counter-rotates
    (mimic -1) so its pad stays parallel, plus an inner knuckle (mimic); the right side is
    listed first, mimicking a joint that comes later in the file."""
    out = [
        '<robot name="two_finger_85">',
        '<link name="base"><collision><origin xyz="0 0 0.025"/><geometry>'
        '<box size="0.06 0.09 0.05"/></geometry></collision></link>',
    ]
    for side, s in (("right", -1), ("left", 1)):
        drive = "" if side == "left" else '<mimic joint="finger_joint" multiplier="1"/>'
        name = "finger_joint" if side == "left" else "right_outer_knuckle_joint"
        ax = f"{s} 0 0"  # + x turns the left (+y) link toward -y
        out += [
            f'<joint name="{name}" type="revolute"><parent link="base"/><child link="{side}_outer"/>'
            f'<origin xyz="0 {s * 0.03} 0.055"/><axis xyz="{ax}"/><limit lower="0" upper="0.8"/>{drive}</joint>',
            f'<link name="{side}_outer"><collision><origin xyz="0 0 0.025"/><geometry><box size="0.02 0.008 0.05"/>'
            "</geometry></collision></link>",
            f'<joint name="{side}_inner_finger_joint" type="revolute"><parent link="{side}_outer"/>'
            f'<child link="{side}_inner_finger"/><origin xyz="0 0 0.05"/><axis xyz="{ax}"/>'
            '<limit lower="-0.8" upper="0"/><mimic joint="finger_joint" multiplier="-1"/></joint>',
            f'<link name="{side}_inner_finger"><collision><origin xyz="0 {-s * 0.006} 0.02"/><geometry>'
            '<box size="0.02 0.006 0.04"/></geometry></collision></link>',
            f'<joint name="{side}_inner_knuckle_joint" type="revolute"><parent link="base"/>'
            f'<child link="{side}_inner_knuckle"/><origin xyz="0 {s * 0.0127} 0.061"/><axis xyz="{ax}"/>'
            '<limit lower="0" upper="0.8"/><mimic joint="finger_joint" multiplier="1"/></joint>',
            f'<link name="{side}_inner_knuckle"><collision><origin xyz="0 0 0.015"/><geometry>'
            '<box size="0.02 0.006 0.03"/></geometry></collision></link>',
        ]
    return "\n".join(out + ["</robot>"])


def test_robotiq_like_linkage_keeps_its_pads_parallel_and_grasps(tmp_path):
    p = tmp_path / "r85.urdf"
    p.write_text(robotiq_like_urdf())
    h = Hand.load(p)
    assert h.dof_names == ["finger_joint"]  # one DOF; every other joint mimics it
    d = h.to_dict()
    assert [c["name"] for c in d["chains"]][0] == "finger_joint"  # the master's chain first
    names = h.link_names
    pads = [names.index("left_inner_finger"), names.index("right_inner_finger")]
    for q in (0.0, 0.3, 0.8):  # the pads stay parallel: their frames only translate
        fk = h.fk([q])
        for k in pads:
            assert np.allclose(fk[k][:3, :3], h.fk([0.0])[k][:3, :3], atol=1e-12)
        # left pad inner face at y = 0.021 - 0.05 sin q (the outer link's arc)
        part = d["chains"][[c["name"] for c in d["chains"]].index("finger_joint")]["links"][1]["parts"][0]
        c = fk[pads[0]] @ pose_matrix(part["pose"]["position_m"], part["pose"]["quaternion_wxyz"])
        assert c[1, 3] - 0.003 == pytest.approx(0.021 - 0.05 * math.sin(q), abs=1e-12)
    box = trimesh.creation.box(extents=(0.02, 0.02, 0.04)).apply_translation((0, 0, 0.12))
    obj = GraspObject.from_mesh(box, "box", up=[0, 0, 1])
    g = Grasp.from_pose(np.eye(4), [0.0], hand=h, contacts_m=[[0, 0.01, 0.12], [0, -0.01, 0.12]], contact_links=pads)
    r = simulate(h, obj, g, options={"mu": 0.5})
    assert r.status == "ok" and set(r.contacts["links"]) == set(pads) and r.force_closure
    assert np.allclose(np.abs(r.contacts["normals"][:, 1]), 1.0, atol=1e-9)  # flat pads on flat faces
    assert math.sin(r.dofs[0]) == pytest.approx(0.011 / 0.05, abs=1e-3)  # stopped where the pads meet the box
    s = grid.evaluate(h, obj, [g], grid.ErrorModel.grid(4, 2, 10, 10), progress=False, sim_options={"mu": 0.5})
    assert s["planned_status"][0] == "ok" and 0 < s["p_fc"][0] <= 1


def test_mjcf_mesh_fingers_match_the_urdf(tmp_path, box):
    """MJCF mesh assets (meshdir, scale) give the URDF's mesh gripper, model for model."""
    fx, fy, fz = FINGER
    (tmp_path / "meshes").mkdir()
    trimesh.creation.box(extents=FINGER).apply_translation((0, fy / 2, fz / 2)).export(tmp_path / "meshes" / "f.stl")
    urdf_text = gripper_urdf(mesh_file="meshes/f.stl").replace(
        'finger2"><collision><geometry><mesh filename="meshes/f.stl"/>',
        'finger2"><collision><geometry><mesh filename="meshes/f.stl" scale="1 -1 1"/>',
    )
    (tmp_path / "m.urdf").write_text(urdf_text)
    mj = gripper_mjcf().replace(
        '<compiler angle="radian"/>',
        '<compiler angle="radian" meshdir="meshes"/>'
        '<asset><mesh name="f1" file="f.stl"/><mesh name="f2" file="f.stl" scale="1 -1 1"/></asset>',
    )
    mj = mj.replace(
        f'<geom size="{fx / 2} {fy / 2} {fz / 2}" pos="0 {fy / 2} {fz / 2}"/>', '<geom type="mesh" mesh="f1"/>'
    )
    mj = mj.replace(
        f'<geom size="{fx / 2} {fy / 2} {fz / 2}" pos="0 {-fy / 2} {fz / 2}"/>', '<geom type="mesh" mesh="f2"/>'
    )
    (tmp_path / "m.xml").write_text(mj)
    a, b = Hand.load(tmp_path / "m.urdf"), Hand.load(tmp_path / "m.xml")
    assert a.sha256 == b.sha256
    obj = GraspObject.from_mesh(box, "box", up=[0, 0, 1])
    r = simulate(b, obj, top_grasp(b), options={"phase2b": "never", "mu": 0.5})
    assert r.status == "ok" and set(r.contacts["links"]) == {1, 2} and r.force_closure


def test_world_file_writes_prismatic_dofs_in_millimetres(gripper):
    """GraspIt! keeps prismatic DOFs in mm: a world file of a gripper grasp writes the jaw
    DOF times 1000, revolute DOFs (the Barrett's) stay radians."""
    import re

    from pfc_rs import graspit_io

    g = Grasp.from_pose(top_pose(), [-0.03], hand=gripper)
    text = graspit_io.world_xml(g, "box.xml", "jaw.xml", allow_other_hands=True, hand=gripper)
    values = [float(v) for v in re.search(r"<dofValues>(.*?)</dofValues>", text).group(1).split()]
    assert values == [-30.0]
