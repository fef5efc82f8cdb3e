"""URDF hands with revolute fingers (prismatic grippers: test_grippers.py): the DH
re-expression keeps the URDF's kinematics, and the hand evaluates P(fc) end to end. The URDF here is written by the test."""

import math

import numpy as np
import pytest
import trimesh
from pfc_rs import grid, hands
from pfc_rs.graspdb import Grasp
from pfc_rs.pipeline import GraspObject, Hand, pose_matrix, simulate

ANGLES = (0.0, 2 * math.pi / 3, 4 * math.pi / 3)


def urdf_text() -> str:
    """A three-finger hand: fingers on a 40 mm circle, each a proximal and a distal link
    (the distal joint mimics the proximal at half its angle), closing toward the palm axis;
    a mount fixed under the palm."""
    out = [
        '<?xml version="1.0"?>',
        '<robot name="tri">',
        '<link name="palm"><collision><origin xyz="0 0 -0.005"/><geometry><box size="0.1 0.1 0.01"/></geometry>'
        "</collision></link>",
    ]
    for i, a in enumerate(ANGLES):
        out += [
            f'<joint name="f{i}" type="revolute"><parent link="palm"/><child link="p{i}"/>'
            f'<origin xyz="{0.04 * math.cos(a)} {0.04 * math.sin(a)} 0" rpy="0 0 {a}"/><axis xyz="0 -1 0"/>'
            '<limit lower="0" upper="1.5" effort="1" velocity="1"/></joint>',
            f'<link name="p{i}"><collision><origin xyz="0 0 0.025"/><geometry><box size="0.012 0.02 0.05"/>'
            "</geometry></collision></link>",
            f'<joint name="d{i}" type="revolute"><parent link="p{i}"/><child link="t{i}"/>'
            '<origin xyz="0 0 0.05"/><axis xyz="0 -1 0"/><limit lower="0" upper="0.75" effort="1" velocity="1"/>'
            f'<mimic joint="f{i}" multiplier="0.5"/></joint>',
            f'<link name="t{i}"><collision><origin xyz="0 0 0.02"/><geometry><box size="0.01 0.018 0.04"/>'
            '</geometry></collision><collision><origin xyz="0 0 0.04"/><geometry><sphere radius="0.006"/>'
            "</geometry></collision></link>",
        ]
    out += [
        '<joint name="mount" type="fixed"><parent link="palm"/><child link="mount"/><origin xyz="0 0 -0.025"/></joint>',
        '<link name="mount"><collision><geometry><box size="0.03 0.03 0.03"/></geometry></collision></link>',
        "</robot>",
    ]
    return "\n".join(out)


def rot(axis, q):
    x, y, z = np.asarray(axis, float) / np.linalg.norm(axis)
    c, s, C = math.cos(q), math.sin(q), 1 - math.cos(q)
    m = np.eye(4)
    m[:3, :3] = [
        [c + x * x * C, x * y * C - z * s, x * z * C + y * s],
        [y * x * C + z * s, c + y * y * C, y * z * C - x * s],
        [z * x * C - y * s, z * y * C + x * s, c + z * z * C],
    ]
    return m


def tr(x, y, z):
    m = np.eye(4)
    m[:3, 3] = x, y, z
    return m


def box_corners(m, size):
    h = np.asarray(size) / 2
    c = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
    return (np.c_[c, np.ones(8)] @ m.T)[:, :3]


@pytest.fixture
def hand(tmp_path):
    p = tmp_path / "tri.urdf"
    p.write_text(urdf_text())
    return Hand.load(p)


def test_urdf_kinematics_are_the_urdfs(hand):
    assert hand.dof_names == ["f0", "f1", "f2"] and hand.num_dofs == 3
    assert np.allclose(hand.dof_limits, [[0, 1.5]] * 3)
    d = hand.to_dict()
    assert [j["ratio"] for j in d["chains"][0]["joints"]] == [1.0, 0.5]
    for q in ([0.0, 0.0, 0.0], [0.3, 0.9, 1.4]):
        fk = hand.fk(q)
        for i, a in enumerate(ANGLES):
            # the URDF's own forward kinematics, written out
            J = tr(0.04 * math.cos(a), 0.04 * math.sin(a), 0) @ rot([0, 0, 1], a)
            P = J @ rot([0, -1, 0], q[i])
            T = P @ tr(0, 0, 0.05) @ rot([0, -1, 0], 0.5 * q[i])
            for k, (L, size, z) in enumerate(((P, (0.012, 0.02, 0.05), 0.025), (T, (0.01, 0.018, 0.04), 0.02))):
                want = box_corners(L @ tr(0, 0, z), size)
                part = d["chains"][i]["links"][k]["parts"][0]

                got = box_corners(
                    fk[1 + 2 * i + k] @ pose_matrix(part["pose"]["position_m"], part["pose"]["quaternion_wxyz"]),
                    2 * np.asarray(part["half_extents_m"]),
                )
                assert np.allclose(np.sort(got, axis=0), np.sort(want, axis=0), atol=1e-12)
    # the fixed mount merged into the palm
    assert len(d["palm"]["parts"]) == 2


def test_urdf_hand_evaluates_pfc_end_to_end(hand):
    ball = trimesh.creation.icosphere(subdivisions=3, radius=0.025).apply_translation((0, 0, 0.045))
    obj = GraspObject.from_mesh(ball, "ball", up=[0, 0, 1])
    r = simulate(hand, obj, Grasp.from_pose(np.eye(4), np.zeros(3), hand=hand))
    assert r.status == "ok" and r.n_contacts >= 3
    d = np.linalg.norm(r.contacts["points"] - [0, 0, 0.045], axis=1)
    assert np.all(np.abs(d - 0.025) < 1e-3)  # on the (faceted) ball
    inward = np.einsum("ij,ij->i", r.contacts["normals"], [0, 0, 0.045] - r.contacts["points"])
    assert np.all(inward > 0)
    g = Grasp.from_pose(grasp_id="top", position_m=[0, 0, 0], quaternion_wxyz=[1, 0, 0, 0], dofs=[0, 0, 0], hand=hand)
    s = grid.evaluate(hand, obj, [g], grid.ErrorModel.grid(4, 2, 10, 10), mode="epsilon", progress=False)
    assert s["n_poses"][0] == 75 and 0 <= s["p_fc"][0] <= 1 and s["planned_status"][0] == "ok"
    assert s["planned_epsilon"][0] == r.epsilon


def test_urdf_unsupported_joint_is_named(tmp_path):
    p = tmp_path / "jaw.urdf"
    p.write_text(
        '<robot name="jaw"><link name="palm"/><link name="a"/>'
        '<joint name="slide" type="planar"><parent link="palm"/><child link="a"/><axis xyz="1 0 0"/>'
        '<limit lower="0" upper="0.04"/></joint></robot>'
    )
    with pytest.raises(ValueError, match="slide.*planar"):
        hands.load_hand(p)
