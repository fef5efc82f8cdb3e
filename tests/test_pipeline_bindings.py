"""The grasping pipeline through the compiled extension (rust/bindings/src/pipeline.rs)."""

from __future__ import annotations

import numpy as np
import pytest
from pfc_rs import _core as core


def cube(side=0.06):
    v = np.array([[x, y, z] for z in (-1, 1) for y in (-1, 1) for x in (-1, 1)], float) * side / 2
    quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]
    f = np.array([t for q in quads for t in ([q[0], q[1], q[2]], [q[0], q[2], q[3]])], np.int32)
    return v, f


def from_above(z, dofs=(0.0, 0.0, 0.0, 0.0)):
    """The core's grasp dict (every binding's one format, ``graspdb.Grasp.to_core``): palm
    looking down (-z) from height z, a rotation by 180 deg about x."""
    return {"position_m": [0.0, 0.0, z], "quaternion_wxyz": [0.0, 1.0, 0.0, 0.0], "pregrasp_dofs": list(dofs)}


def test_hand_model():
    h = core.Hand.barrett()
    assert h.dof_names == ["spread", "finger1", "finger2", "finger3"]
    assert h.dof_limits.shape == (4, 2)
    assert h.fingertips == [3, 6, 8]
    assert h.mu == 2.0
    assert h.fk(np.zeros(4)).shape == (9, 4, 4)
    v, f = h.hand_mesh(np.zeros(4), np.eye(4))
    assert v.shape[1] == 3 and f.shape[1] == 3 and f.max() < len(v)
    # Phase 1a opens a curled pre-grasp.
    assert np.all(h.initial_posture(np.array([0.0, 1.5, 1.5, 1.5]))[1:] < 1.4)


def test_object_and_simulate_cube():
    h = core.Hand.barrett()
    o = core.Object(*cube())
    assert o.repair_report["is_clean"] and o.is_watertight
    assert np.allclose(o.cog, 0.0) and o.max_radius_m == pytest.approx(np.sqrt(3) * 0.03)
    r = core.simulate(h, o, from_above(0.1), options={"check_penetration": True})
    assert r["status"] == "ok" and r["force_closure"] and r["epsilon"] > 0
    assert r["max_penetration_m"] <= 5e-4
    pts = r["contacts"]["points"]
    assert pts.shape[1] == 3 and len(pts) == len(r["contacts"]["links"]) >= 3
    assert np.allclose(np.abs(pts).max(axis=1), 0.03, atol=1e-6)
    again = core.simulate(h, o, from_above(0.1), options={"check_penetration": True})
    assert np.array_equal(again["contacts"]["points"], pts) and again["epsilon"] == r["epsilon"]


def test_bad_input():
    h = core.Hand.barrett()
    o = core.Object(*cube())
    with pytest.raises(ValueError):
        core.simulate(h, o, {"position_m": [0, 0, 0.1], "quaternion_wxyz": [0, 1.1, 0, 0], "pregrasp_dofs": [0] * 4})
    r = core.simulate(h, o, from_above(0.1, [0, 0, 0]))
    assert r["status"] == "invalid_input" and "DOF" in r["message"]
    with pytest.raises(ValueError):
        core.Object(np.zeros((0, 3)), np.zeros((0, 3), np.int64))


def test_simulate_many():
    h = core.Hand.barrett()
    o = core.Object(*cube())
    p = np.array([[dx, 0.0, th] for dx in (-0.01, 0.0, 0.01) for th in (-0.3, 0.0, 0.3)])
    m = core.simulate_many(h, o, from_above(0.1), p)
    assert m["epsilon"].shape == (9,) and m["force_closure"].dtype == bool and len(m["status"]) == 9


def test_type_stubs_list_every_name_of_the_extension():
    """python/pfc_rs/_core.pyi declares exactly the public names the compiled module has."""
    import ast
    from pathlib import Path

    from pfc_rs import _core

    tree = ast.parse((Path(_core.__file__).parent / "_core.pyi").read_text())
    stub = set()
    for n in tree.body:
        if isinstance(n, (ast.FunctionDef, ast.ClassDef)):
            stub.add(n.name)
        elif isinstance(n, ast.AnnAssign):
            stub.add(n.target.id)
    assert {n for n in stub if not n.startswith("_")} == {n for n in dir(_core) if not n.startswith("_")}
