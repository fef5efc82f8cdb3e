"""Bad input across the API: a clear exception naming the problem or a per-row status, never
an abort, a hang, a silent reshape or a wrong number reported as fine."""

import json
import signal
import warnings

import numpy as np
import pfc_rs
import pytest
import trimesh
from pfc_rs import _core
from pfc_rs.cli import main
from pfc_rs.graspdb import Grasp
from pfc_rs.grid import ErrorModel, evaluate, read_run
from pfc_rs.objects import prepare
from pfc_rs.pipeline import GraspObject, Hand, simulate, simulate_many

DOWN = [0.0, 1.0, 0.0, 0.0]
TINY = ErrorModel.grid(10, 10, 20, 20)  # 27 poses


@pytest.fixture(scope="module")
def box():
    b = trimesh.creation.box((0.06, 0.06, 0.12))
    b.apply_translation((0.0, 0.0, -0.06))
    return b


@pytest.fixture(scope="module")
def box_obj(box):
    return GraspObject.from_mesh(box, "box", up=[0, 0, 1])


def top_grasp(**kw):
    pose = np.diag([1.0, -1.0, -1.0, 1.0])  # palm looking down
    pose[:3, 3] = [0.0, 0.0, 0.05]
    return Grasp.from_pose(pose, np.zeros(4), **kw)


def box_contacts():
    """Six contacts, one at the centre of each face of a 60 mm cube, normals inward: force
    closure with mu = 0.5."""
    p = np.vstack([np.eye(3), -np.eye(3)]) * 0.03
    return p, -p / 0.03


def test_cone_edges_and_iteration_counts_are_bounded_integers():
    p, n = box_contacts()
    big = _core.MAX_CONE_EDGES + 1
    for bad in (big, 10**12, 0, -1, 2.7, True):
        with pytest.raises(ValueError, match="cone_edges"):
            pfc_rs.contact_wrenches(p, n, cone_edges=bad, radius=0.05)
        with pytest.raises(ValueError, match="cone_edges"):
            pfc_rs.contact_quality(p, n, mu=0.5, cone_edges=bad, radius=0.05)
    for bad in (0, -1, 1.5):
        with pytest.raises(ValueError, match="max_iterations"):
            pfc_rs.contact_quality(p, n, mu=0.5, radius=0.05, cone="exact", max_iterations=bad)
    assert pfc_rs.contact_wrenches(p, n, cone_edges=_core.MAX_CONE_EDGES, radius=0.05).shape == (
        len(p) * _core.MAX_CONE_EDGES,
        6,
    )


def test_wrench_magnitudes_that_would_overflow_are_refused_not_misreported():
    p, n = box_contacts()
    w = pfc_rs.contact_wrenches(p, n, mu=0.5, radius=0.05)
    eps = pfc_rs.epsilon(w)
    assert eps > 0
    for s in (1e155, 1e-160):
        with pytest.raises(ValueError, match="wrench norm"):
            pfc_rs.grasp_quality(w * s)
        with pytest.raises(ValueError, match="wrench norm"):
            pfc_rs.fc(w * s)
    # Inside the range epsilon scales linearly: no silent precision loss short of the limits.
    for s in (1e90, 1e-90):
        assert pfc_rs.epsilon(w * s) == pytest.approx(eps * s, rel=1e-9)
    with pytest.raises(ValueError, match="wrench norm"):
        pfc_rs.contact_quality(p, n, mu=1e200, radius=0.05)
    with pytest.raises(ValueError, match="wrench norm"):
        pfc_rs.contact_quality(p, n, mu=1e200, radius=0.05, cone="exact")


def test_sample_counts_are_capped_like_grids(box):
    for model in (ErrorModel.uniform(10**13), ErrorModel.gaussian(_core.MAX_POSES + 1)):
        with pytest.raises(ValueError, match="poses"):
            len(model)
        with pytest.raises(ValueError, match="poses"):
            evaluate(
                "barrett", box, [Grasp.from_pose(position_m=[0, 0, 0.05], quaternion_wxyz=DOWN, dofs=[0] * 4)], model
            )
    assert len(ErrorModel.uniform(1000)) == 1000 and len(ErrorModel()) == 18081


def test_flat_mesh_without_up_is_refused_quickly():
    flat = trimesh.Trimesh([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0.1, 0.1, 0]], [[0, 1, 2], [1, 3, 2]], process=False)
    one = trimesh.Trimesh([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0]], [[0, 1, 2]], process=False)

    def hang(*_):
        raise TimeoutError("prepare hung on a flat mesh")

    old = signal.signal(signal.SIGALRM, hang)
    signal.alarm(30)
    try:
        for m in (flat, one):
            with pytest.raises(ValueError, match="flat.*up="):
                prepare(m, "sheet")
            assert prepare(m, "sheet", up=[0, 0, 1]).up.tolist() == [0.0, 0.0, 1.0]
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


@pytest.mark.parametrize("block", [np.diag([2.0, -2.0, -2.0]), np.zeros((3, 3)), np.diag([1.0, -1.0, 1.0])])
def test_grid_refuses_pose_matrices_that_are_not_rotations(box, block):
    pose = np.eye(4)
    pose[:3, :3] = block
    pose[:3, 3] = [0, 0, 0.05]
    with pytest.raises(ValueError, match=r"pose.*not a rotation"):
        Grasp.from_pose(pose=pose, dofs=[0] * 4)


def test_homogeneous_last_row_is_checked(box, box_obj):
    bad = top_grasp().pregrasp_pose.copy()
    bad[3] = [1, 1, 1, 1]
    with pytest.raises(ValueError, match="last row"):
        Grasp.from_pose(bad, np.zeros(4))


def test_wrong_shapes_raise_instead_of_being_reshaped(box, box_obj):
    hand = Hand.barrett()
    with pytest.raises(ValueError, match="planned_contacts_m"):
        top_grasp(contacts_m=np.zeros((3, 2)))
    for ps in (np.zeros((3, 2)), np.zeros((3, 4)), np.zeros((2, 2, 3))):
        with pytest.raises(ValueError, match="perturbations must have shape"):
            simulate_many(hand, box_obj, top_grasp(), ps)
    with pytest.raises(ValueError, match="center must have shape"):
        simulate(hand, box_obj, top_grasp(), center=[0.0, 0.0])
    base = dict(position_m=[0, 0, 0.05], quaternion_wxyz=DOWN, dofs=[0] * 4)
    for k, field, v in (
        ("contacts_m", "planned_contacts_m", np.zeros((3, 2))),
        ("quaternion_wxyz", "pregrasp_quaternion_wxyz", np.zeros((2, 2))),
        ("position_m", "pregrasp_position_m", [0, 0]),
    ):
        with pytest.raises(ValueError, match=field):
            Grasp.from_pose(**{**base, k: v})
    # One perturbation may still be given as a plain (3,) row.
    assert simulate_many(hand, box_obj, top_grasp(), [0.0, 0.0, 0.0])["status"] == ["ok"]


def test_simulation_options_are_checked_and_named(box_obj):
    hand = Hand.barrett()
    for opts in ({"fc_delta": float("nan")}, {"fc_delta": float("inf")}, {"cone_edges": 10**9}):
        r = simulate(hand, box_obj, top_grasp(), options=opts)
        assert r.status == "invalid_input" and not r.force_closure, opts
        assert (
            simulate_many(hand, box_obj, top_grasp(), np.zeros((2, 3)), options=opts)["status"] == ["invalid_input"] * 2
        )
    for key, v in (("mu", "a"), ("support_plane", "yes"), ("cone_edges", -1)):
        with pytest.raises(ValueError, match=rf'options\["{key}"\]'):
            simulate(hand, box_obj, top_grasp(), options={key: v})


def test_read_run_refuses_what_is_not_a_run(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such directory"):
        read_run(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match="not a run directory"):
        read_run(tmp_path / "empty")


def test_manifest_lines_that_are_not_entries_are_ignored(box, tmp_path):
    out = tmp_path / "run"
    gs = [
        Grasp.from_pose(grasp_id=f"g{k}", position_m=[0.004 * k, 0, 0.05], quaternion_wxyz=DOWN, dofs=[0] * 4)
        for k in range(2)
    ]
    full = evaluate("barrett", box, gs, TINY, out_dir=out)
    with open(out / "manifest.jsonl", "ab") as fh:
        for junk in (
            "[]",
            "1",
            json.dumps({"file": "x"}),
            json.dumps({"key": "k", "file": None}),
            json.dumps({"key": "k", "file": "../../etc", "sha256": "0", "rows": 1, "summary": {}}),
        ):
            fh.write(junk.encode() + b"\n")
        fh.write(b"\xff\xfe not utf-8\n")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        summary, _ = read_run(out)
        again = evaluate("barrett", box, gs, TINY, out_dir=out)
    assert any("not a manifest entry" in str(w.message) for w in caught)
    assert sorted(summary["grasp_id"]) == ["g0", "g1"]
    assert again.sort("grasp_id").equals(full.sort("grasp_id"))


def test_cli_names_the_unreadable_file(tmp_path, capsys):
    csv = tmp_path / "cgdb.csv"
    csv.write_bytes(b"\xff\xfe\x00\x01binary")
    assert main(["import-graspit", str(csv), "--out", str(tmp_path / "db.parquet")]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("pfc: error:") and str(csv) in err and len(err.splitlines()) == 1
