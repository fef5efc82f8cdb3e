"""Tests for the grasp database (python/pfc_rs/graspdb.py) and GraspIt!/CGDB interop
(python/pfc_rs/graspit_io.py).

Both modules are loaded from their files so these tests run without the compiled
``pfc_rs._core`` extension. The world files under tests/data/graspit/ are written by hand
in the format of GraspIt!'s own worlds/*.xml (graspit-simulator/graspit).
"""

from __future__ import annotations

import importlib.util
import json
import math
import pathlib
import re
import sys

import numpy as np
import pytest

_PKG = pathlib.Path(__file__).resolve().parents[1] / "python" / "pfc_rs"
DATA = pathlib.Path(__file__).resolve().parent / "data"


def _load(filename: str, modname: str):
    if modname in sys.modules:
        return sys.modules[modname]
    spec = importlib.util.spec_from_file_location(modname, _PKG / filename)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[modname] = mod  # dataclasses needs the module registered
    spec.loader.exec_module(mod)
    return mod


# graspit_io loads its sibling graspdb.py under this name; share it so Grasp is one class.
gdb = _load("graspdb.py", "_pfc_rs_graspdb")
gio = _load("graspit_io.py", "_pfc_rs_graspit_io_under_test")
Grasp = gdb.Grasp
assert gio.Grasp is Grasp

S = math.sqrt(0.5)


def _full_grasp(i: int = 0) -> Grasp:
    rng = np.random.default_rng(i)
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    fq = rng.normal(size=4)
    fq /= np.linalg.norm(fq)
    return Grasp(
        grasp_id=f"g{i}",
        object_id="mug",
        hand=gdb.BARRETT,
        pregrasp_position_m=rng.normal(size=3) * 0.1,
        pregrasp_quaternion_wxyz=q,
        pregrasp_dofs=[0.1 * i, 0.3, 1 / 3, math.pi / 7],
        source="planner:test",
        final_dofs=[0.1 * i, 1.2, 1.3, 1.4],
        final_position_m=rng.normal(size=3) * 0.1,
        final_quaternion_wxyz=fq,
        planned_contacts_m=rng.normal(size=(5, 3)) * 0.05,
        planned_contact_links=[0, 2, 3, 5, 8],
        planned_epsilon=0.123456789012345,
        volume=1e-3 / 3,
        energy=-41.25,
        metadata={"seed": i, "note": "é", "nested": {"a": [1, 2.5, None]}},
    )


def _minimal_grasp(gid: str = "m0") -> Grasp:
    return Grasp(gid, "box", gdb.BARRETT, (0.0, 0.0, 0.2), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0))


def _assert_same(a: Grasp, b: Grasp):
    for f in gdb.FIELDS:
        assert getattr(a, f) == getattr(b, f), f
    assert a == b


# -- record ----------------------------------------------------------------------------
def test_schema_version_and_fields():
    assert gdb.SCHEMA_VERSION == 1
    assert set(gdb.FIELDS) == {f.name for f in __import__("dataclasses").fields(Grasp)}
    assert set(gdb.database_schema()) == (set(gdb.FIELDS) - {"metadata"}) | {"metadata_json", "schema_version"}


def test_constructor_normalises_types():
    g = _full_grasp(1)
    assert isinstance(g.pregrasp_position_m, tuple)
    assert all(type(x) is float for x in g.pregrasp_position_m)
    assert isinstance(g.planned_contacts_m[0], tuple) and len(g.planned_contacts_m) == 5
    assert g.planned_contact_links == (0, 2, 3, 5, 8)
    assert g.metadata["nested"] == {"a": [1, 2.5, None]}


def test_dict_round_trip_exact():
    g = _full_grasp(2)
    _assert_same(Grasp.from_dict(g.to_dict()), g)
    _assert_same(Grasp.from_dict(_minimal_grasp().to_dict()), _minimal_grasp())


def test_json_round_trip_exact():
    for g in (_full_grasp(3), _minimal_grasp()):
        text = gdb.grasp_to_json(g)
        assert json.loads(text)["schema_version"] == 1
        _assert_same(gdb.grasp_from_json(text), g)


def test_quaternion_validation():
    base = dict(
        grasp_id="q", object_id="o", hand=gdb.BARRETT, pregrasp_position_m=(0, 0, 0), pregrasp_dofs=(0, 0, 0, 0)
    )
    # exactly unit: kept bit for bit
    q = (S, 0.0, 0.0, S)
    assert Grasp(pregrasp_quaternion_wxyz=q, **base).pregrasp_quaternion_wxyz == q
    # within 1e-6: silently renormalised, and renormalising again changes nothing
    g = Grasp(pregrasp_quaternion_wxyz=(1 + 5e-7, 0, 0, 0), **base)
    assert g.pregrasp_quaternion_wxyz == (1.0, 0.0, 0.0, 0.0)
    g2 = Grasp(pregrasp_quaternion_wxyz=(0.5 + 2e-7, 0.5, 0.5, 0.5), **base)
    assert Grasp(pregrasp_quaternion_wxyz=g2.pregrasp_quaternion_wxyz, **base) == g2
    # beyond 1e-6, zero, wrong length, non-finite: errors naming the field
    for bad in [(1 + 2e-6, 0, 0, 0), (0, 0, 0, 0), (1, 0, 0), (float("nan"), 0, 0, 0)]:
        with pytest.raises(ValueError, match="pregrasp_quaternion_wxyz"):
            Grasp(pregrasp_quaternion_wxyz=bad, **base)
    with pytest.raises(ValueError, match="final_quaternion_wxyz.*unit"):
        Grasp(pregrasp_quaternion_wxyz=q, final_position_m=(0, 0, 0), final_quaternion_wxyz=(2, 0, 0, 0), **base)


@pytest.mark.parametrize(
    "change, field",
    [
        ({"pregrasp_position_m": (0, 0)}, "pregrasp_position_m"),
        ({"pregrasp_position_m": (0, 0, float("inf"))}, "pregrasp_position_m"),
        ({"pregrasp_position_m": (0, 0, "1")}, "pregrasp_position_m"),
        ({"pregrasp_dofs": (0, 0, 0)}, "pregrasp_dofs"),
        ({"final_dofs": (0, 0)}, "final_dofs"),
        ({"final_position_m": (0, 0, 0)}, "final_quaternion_wxyz"),
        ({"planned_contacts_m": [(0, 0, 0), (1, 2)]}, "planned_contacts_m"),
        ({"planned_contact_links": [1]}, "planned_contact_links"),
        ({"planned_contacts_m": [(0, 0, 0)], "planned_contact_links": [1.5]}, "planned_contact_links"),
        ({"planned_epsilon": float("nan")}, "planned_epsilon"),
        ({"volume": True}, "volume"),
        ({"grasp_id": ""}, "grasp_id"),
        ({"hand": 3}, "hand"),
        ({"metadata": {"x": object()}}, "metadata"),
        ({"metadata": {1: 2}}, "metadata"),
    ],
)
def test_malformed_fields_named(change, field):
    d = _minimal_grasp().to_dict()
    d.update(change)
    with pytest.raises(ValueError, match=f"'{field}'"):
        Grasp.from_dict(d)


def test_missing_and_unknown_fields_named():
    for f in ("grasp_id", "object_id", "hand", "pregrasp_position_m", "pregrasp_quaternion_wxyz", "pregrasp_dofs"):
        d = _minimal_grasp().to_dict()
        del d[f]
        with pytest.raises(ValueError, match=f"'{f}'.*missing"):
            Grasp.from_dict(d)
    d = _minimal_grasp().to_dict()
    d["planned_epsilom"] = 0.1
    with pytest.raises(ValueError, match="planned_epsilom"):
        Grasp.from_dict(d)


def test_json_errors():
    with pytest.raises(ValueError, match="not a valid grasp JSON"):
        gdb.grasp_from_json('{"grasp_id": ')
    d = json.loads(gdb.grasp_to_json(_minimal_grasp()))
    del d["schema_version"]
    with pytest.raises(ValueError, match="schema_version"):
        gdb.grasp_from_json(json.dumps(d))
    d["schema_version"] = 2
    with pytest.raises(ValueError, match="schema_version 2 is not supported"):
        gdb.grasp_from_json(json.dumps(d))
    d["schema_version"] = 1
    del d["pregrasp_dofs"]
    with pytest.raises(ValueError, match="'pregrasp_dofs'.*grasp_id 'm0'.*|'pregrasp_dofs'"):
        gdb.grasp_from_json(json.dumps(d))


# -- Parquet ---------------------------------------------------------------------------
def test_parquet_round_trip_exact(tmp_path):
    grasps = [_full_grasp(i) for i in range(6)] + [_minimal_grasp("m0"), _minimal_grasp("m1")]
    p = tmp_path / "db.parquet"
    gdb.write_database(p, grasps)
    back = gdb.read_database(p)
    assert len(back) == len(grasps)
    for a, b in zip(back, grasps):
        _assert_same(a, b)
    df = gdb.read_database_frame(p)
    assert df.height == len(grasps)
    assert df["schema_version"].to_list() == [1] * len(grasps)
    assert df["grasp_id"].to_list() == [g.grasp_id for g in grasps]
    import polars as pl

    assert pl.read_parquet_metadata(p).get("pfc_rs.graspdb.schema_version") == "1"


def test_parquet_empty_database(tmp_path):
    p = tmp_path / "empty.parquet"
    gdb.write_database(p, [])
    assert gdb.read_database(p) == []


def test_parquet_duplicate_ids_rejected(tmp_path):
    with pytest.raises(ValueError, match="duplicate grasp_id 'm0'"):
        gdb.write_database(tmp_path / "d.parquet", [_minimal_grasp(), _minimal_grasp()])


def test_truncated_and_non_parquet(tmp_path):
    good = tmp_path / "db.parquet"
    gdb.write_database(good, [_full_grasp(i) for i in range(3)])
    raw = good.read_bytes()
    for n in (len(raw) // 2, len(raw) - 1, 10, 0):
        bad = tmp_path / f"trunc{n}.parquet"
        bad.write_bytes(raw[:n])
        with pytest.raises(ValueError, match="not a valid grasp database"):
            gdb.read_database(bad)
    txt = tmp_path / "notes.parquet"
    txt.write_text("grasp_id,object_id\n1,2\n")
    with pytest.raises(ValueError, match="not a valid grasp database.*not a Parquet file"):
        gdb.read_database(txt)
    # intact header and footer, corrupted middle
    mid = bytearray(raw)
    mid[8 : len(raw) // 2] = b"\xff" * (len(raw) // 2 - 8)
    cor = tmp_path / "corrupt.parquet"
    cor.write_bytes(bytes(mid))
    with pytest.raises(ValueError, match="not a valid grasp database"):
        gdb.read_database(cor)
    with pytest.raises(ValueError, match="not a valid grasp database"):
        gdb.read_database(tmp_path / "missing.parquet")


def test_corrupt_parquet_footer_is_a_value_error(tmp_path):
    """Single zeroed bytes at the start of the Parquet footer (the file metadata): polars
    2.2 panics on some of them (a Rust panic, pyo3's PanicException, not an Exception);
    every one must be the documented ValueError."""
    good = tmp_path / "db.parquet"
    gdb.write_database(good, [_full_grasp(i) for i in range(3)])
    raw = good.read_bytes()
    start = len(raw) - 8 - int.from_bytes(raw[-8:-4], "little")
    bad = tmp_path / "bad.parquet"
    for pos in range(start, start + 64):
        b = bytearray(raw)
        b[pos] = 0
        bad.write_bytes(bytes(b))
        try:
            gdb.read_database(bad)
        except ValueError:
            pass


def test_a_parquet_file_that_ends_polars_is_a_value_error(tmp_path, monkeypatch):
    """A grasp database with one byte of a page header changed (tests/data/corrupt, written by
    write_database, byte 38 set to 53): polars 2.2 asks for 2^61 bytes and aborts the process
    (found by test_fuzz_properties in CI). read_database reads it in a child process first, so
    this is the documented ValueError; a reader that crashes or hangs there is one too."""
    bad = DATA / "corrupt" / "polars_alloc_abort.parquet"
    with pytest.raises(ValueError, match="not a valid grasp database"):
        gdb.read_database(bad)
    good = tmp_path / "db.parquet"
    gdb.write_database(good, [_full_grasp(i) for i in range(3)])
    assert len(gdb.read_database(good)) == 3
    monkeypatch.setattr(gdb, "_PARQUET_PROBE", "import os; os.abort()")
    with pytest.raises(ValueError, match="crashed"):
        gdb.read_database(good)
    monkeypatch.setattr(gdb, "_PARQUET_PROBE", "import time; time.sleep(30)")
    monkeypatch.setattr(gdb, "PARQUET_PROBE_TIMEOUT_S", 0.5)
    with pytest.raises(ValueError, match="did not finish"):
        gdb.read_database(good)


def test_parquet_bad_rows_named(tmp_path):
    import polars as pl

    p = tmp_path / "db.parquet"
    gdb.write_database(p, [_full_grasp(0), _full_grasp(1)])
    df = pl.read_parquet(p)
    # a missing column
    df.drop("pregrasp_dofs").write_parquet(tmp_path / "nocol.parquet")
    with pytest.raises(ValueError, match="column 'pregrasp_dofs' missing"):
        gdb.read_database(tmp_path / "nocol.parquet")
    # a null in a required field of row 1
    df.with_columns(
        pl.when(pl.int_range(pl.len()) == 1)
        .then(None)
        .otherwise(pl.col("pregrasp_position_m"))
        .alias("pregrasp_position_m")
    ).write_parquet(tmp_path / "null.parquet")
    with pytest.raises(ValueError, match=r"'pregrasp_position_m' \(row 1, grasp_id 'g1'\).*missing"):
        gdb.read_database(tmp_path / "null.parquet")
    # a malformed quaternion in row 0
    df.with_columns(
        pl.when(pl.int_range(pl.len()) == 0)
        .then(pl.lit([2.0, 0.0, 0.0, 0.0]))
        .otherwise(pl.col("pregrasp_quaternion_wxyz"))
        .alias("pregrasp_quaternion_wxyz")
    ).write_parquet(tmp_path / "quat.parquet")
    with pytest.raises(ValueError, match=r"'pregrasp_quaternion_wxyz' \(row 0, grasp_id 'g0'\)"):
        gdb.read_database(tmp_path / "quat.parquet")
    # a wrong column type
    df.with_columns(pl.col("planned_epsilon").cast(pl.String)).write_parquet(tmp_path / "type.parquet")
    with pytest.raises(ValueError, match="column 'planned_epsilon' has type"):
        gdb.read_database(tmp_path / "type.parquet")
    # a future schema version
    df.with_columns(pl.lit(2, dtype=pl.Int32).alias("schema_version")).write_parquet(tmp_path / "v2.parquet")
    with pytest.raises(ValueError, match="schema_version 2 is not supported"):
        gdb.read_database(tmp_path / "v2.parquet")


# -- GraspIt! world files --------------------------------------------------------------
def test_full_transform_syntax():
    q, t = gio.parse_full_transform("(+1 +0 +0 +0)[+8.37264e-06 +0.781957 +105.818]")
    assert q.tolist() == [1.0, 0.0, 0.0, 0.0]
    assert t.tolist() == [8.37264e-06, 0.781957, 105.818]
    q, t = gio.parse_full_transform(" ( 0.5, -0.5, 0.5, -0.5 ) [ 1, 2, 3 ] ")
    assert q.tolist() == [0.5, -0.5, 0.5, -0.5] and t.tolist() == [1, 2, 3]
    s = gio.format_full_transform((1.0, 0.0, -0.0, 0.0), (1 / 3, -2.5, 0.0))
    assert s == "(+1.0 +0.0 -0.0 +0.0)[+0.3333333333333333 -2.5 +0.0]"
    q, t = gio.parse_full_transform(s)
    assert t[0] == 1 / 3
    for bad in ("(1 0 0)[0 0 0]", "[0 0 0](1 0 0 0)", "(1 0 0 0)", "(a 0 0 0)[0 0 0]"):
        with pytest.raises(ValueError, match="fullTransform"):
            gio.parse_full_transform(bad)


def test_read_world_hand_computed():
    # Object: 90 deg about z at (100, 0, 50) mm; robot: same rotation at (100, 200, 50) mm.
    # In the object frame: identity rotation, translation R_z(-90) (0, 200, 0) = (200, 0, 0) mm.
    g = gio.read_world(DATA / "graspit" / "barrett_mug.xml")
    assert g.hand == gdb.BARRETT
    assert g.grasp_id == "barrett_mug" and g.object_id == "mug"
    np.testing.assert_allclose(g.pregrasp_position_m, (0.2, 0.0, 0.0), atol=1e-12)
    np.testing.assert_allclose(g.pregrasp_quaternion_wxyz, (1, 0, 0, 0), atol=1e-12)
    # dofValues "+0.5 +1.1 +0 +0 +1.2 +0 +1 +0.9 +0.75 +0 +0": spread, then per finger
    # value + break-away flags (finger 2's distal joint in break-away at 0.9).
    assert g.pregrasp_dofs == (0.5, 1.1, 1.2, 0.75)
    assert g.metadata["graspit_breakaway_values"] == [[], [None, None], [None, 0.9], [None, None]]
    assert g.metadata["graspit_robot_file"] == "models/robots/Barrett/Barrett.xml"
    assert g.metadata["graspit_object_file"] == "models/objects/mug.xml"


def _pose_matrix(q, t):
    w, x, y, z = q
    R = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return T


def test_read_world_tilted_matches_matrix_algebra():
    path = DATA / "graspit" / "barrett_tilted.xml"
    g = gio.read_world(path)
    assert g.object_id == "glass" and g.pregrasp_dofs == (0.0, 1.11094, 1.16656, 1.17531)
    qo = np.array([0.682159, 0.680408, -0.188618, -0.190073])
    qr = np.array([0.732537, 0.163646, -0.144061, 0.644869])
    To = _pose_matrix(qo / np.linalg.norm(qo), [-82.1495, 66.4282, -214.414])
    Tr = _pose_matrix(qr / np.linalg.norm(qr), [-88.0642, -163.578, 1100.65])
    Trel = np.linalg.inv(To) @ Tr
    Tg = _pose_matrix(g.pregrasp_quaternion_wxyz, np.array(g.pregrasp_position_m) * 1000)
    np.testing.assert_allclose(Tg, Trel, atol=1e-9)


@pytest.mark.parametrize("name", ["barrett_mug.xml", "barrett_tilted.xml"])
def test_world_round_trip(tmp_path, name):
    g = gio.read_world(DATA / "graspit" / name)
    obj = g.metadata["graspit_object_file"]
    poses = [
        None,
        ((0.5, 0.5, -0.5, 0.5), (12.5, -300.0, 77.0)),
        (tuple(np.array([0.3, -0.2, 0.9, 0.1]) / np.linalg.norm([0.3, -0.2, 0.9, 0.1])), (1000.0, 2000.0, -3000.0)),
    ]
    for k, pose in enumerate(poses):
        out = tmp_path / f"rt{k}.xml"
        gio.write_world(out, g, obj, object_pose_mm=pose)
        h = gio.read_world(out, grasp_id=g.grasp_id, source=g.source)
        assert h.pregrasp_dofs == g.pregrasp_dofs  # exact
        assert np.max(np.abs(np.subtract(h.pregrasp_position_m, g.pregrasp_position_m))) < 1e-9
        Tg = _pose_matrix(g.pregrasp_quaternion_wxyz, g.pregrasp_position_m)
        Th = _pose_matrix(h.pregrasp_quaternion_wxyz, h.pregrasp_position_m)
        np.testing.assert_allclose(Th[:3, :3], Tg[:3, :3], atol=1e-12)
        if pose is None:  # the default placement (1 m away, not rotated): the rotation passes through untouched
            assert h.pregrasp_quaternion_wxyz == g.pregrasp_quaternion_wxyz
            np.testing.assert_allclose(h.pregrasp_position_m, g.pregrasp_position_m, rtol=0, atol=1e-15)


def test_written_world_structure(tmp_path):
    g = _full_grasp(4)
    out = tmp_path / "w.xml"
    gio.write_world(out, g, "models/objects/mug.xml")
    import xml.etree.ElementTree as ET

    root = ET.parse(out).getroot()
    assert root.tag == "world"
    assert [c.tag for c in root] == ["graspableBody", "robot", "camera"]
    gb, rb, cam = list(root)
    assert [c.tag for c in gb] == ["filename", "transform"]
    assert [c.tag for c in gb.find("transform")] == ["fullTransform"]
    assert [c.tag for c in rb] == ["filename", "dofValues", "transform"]
    assert rb.find("filename").text == "models/robots/Barrett/Barrett.xml"
    assert [c.tag for c in cam] == ["position", "orientation", "focalDistance"]
    # GraspIt!'s per-DOF stream: rigid spread, then value + two 0 flags per finger
    toks = rb.find("dofValues").text.split()
    assert len(toks) == 10 and toks[2:4] == toks[5:7] == toks[8:10] == ["+0", "+0"]
    assert rb.find("dofValues").text.endswith(" ")  # like GraspIt!'s own writer
    assert [float(toks[i]) for i in (0, 1, 4, 7)] == list(g.pregrasp_dofs)
    # final state
    gio.write_world(out, g, "models/objects/mug.xml", state="final")
    h = gio.read_world(out)
    assert h.pregrasp_dofs == g.final_dofs
    np.testing.assert_allclose(h.pregrasp_position_m, g.final_position_m, atol=1e-12)


def test_world_other_robot_refused():
    path = DATA / "graspit" / "human_hand.xml"
    with pytest.raises(ValueError, match="HumanHand20DOF.xml.*not a Barrett"):
        gio.read_world(path)
    g = gio.read_world(path, allow_other_hands=True)
    assert g.hand == "humanhand20dof" and len(g.pregrasp_dofs) == 20
    np.testing.assert_allclose(g.pregrasp_position_m, (0, 0, 0.15), atol=1e-15)
    with pytest.raises(ValueError, match="humanhand20dof"):
        gio.world_xml(g, "models/objects/mug.xml", "models/robots/HumanHand/HumanHand20DOF.xml")


def test_world_missing_and_malformed(tmp_path):
    src = (DATA / "graspit" / "barrett_mug.xml").read_text()
    cases = {
        "dofValues": (re.sub(r"<dofValues>.*</dofValues>", "", src), r"robot\[0\]: <dofValues> missing"),
        "robotfile": (
            src.replace("<filename>models/robots/Barrett/Barrett.xml</filename>", ""),
            r"robot\[0\]: <filename> missing",
        ),
        "body": (src.replace("graspableBody", "obstacle"), r"<graspableBody> number 0 missing"),
        "fullTransform": (
            src.replace("[+100 +200 +50]", "[+100 +200]"),
            r"robot\[0\]/transform/fullTransform: cannot parse",
        ),
        "shortdofs": (src.replace("+0.75 +0 +0 </dofValues>", "+0.75 +0 </dofValues>"), r"dofValues: DOF 3 joint 1"),
        "quat": (
            src.replace("(+0.707107 +0 +0 +0.707107)[+100 +0", "(+0.9 +0 +0 +0.707107)[+100 +0"),
            r"graspableBody\[0\]/transform/fullTransform: quaternion .* not unit",
        ),
        "xml": (src[: len(src) // 2], r"not a valid GraspIt! world file"),
        "root": (src.replace("world>", "scene>"), r"root element is <scene>"),
    }
    for name, (text, pat) in cases.items():
        p = tmp_path / f"{name}.xml"
        p.write_text(text)
        with pytest.raises(ValueError, match=pat):
            gio.read_world(p)


def test_plain_four_dof_values_accepted(tmp_path):
    src = (DATA / "graspit" / "barrett_mug.xml").read_text()
    p = tmp_path / "plain.xml"
    p.write_text(src.replace("+0.5 +1.1 +0 +0 +1.2 +0 +1 +0.9 +0.75 +0 +0 ", "0.5 1.1 1.2 0.75"))
    assert gio.read_world(p).pregrasp_dofs == (0.5, 1.1, 1.2, 0.75)


# -- CGDB records ----------------------------------------------------------------------
def test_cgdb_record_hand_computed():
    rec = {
        "grasp_id": 1129853,
        "scaled_model_id": 18744,
        "hand_name": "BARRETT_RUBBER",
        "grasp_pregrasp_joints": [0.5, 0.0, 0.0, 0.0],
        "grasp_grasp_joints": [0.5, 1.2, 1.3, 1.4],
        # [Tx, Ty, Tz] mm then [Qw, Qx, Qy, Qz] (90 deg about x, as floats)
        "grasp_pregrasp_position": [10.0, -20.0, 150.0, 0.7071068, 0.7071068, 0.0, 0.0],
        "grasp_grasp_position": [10.0, -20.0, 120.0, 1.0, 0.0, 0.0, 0.0],
        "grasp_epsilon_quality": 0.125,
        "grasp_volume_quality": 0.0375,
        "grasp_contacts": [1.0, 2.0, 3.0, -4.0, -5.0, -6.0],
        "grasp_source_name": "EIGENGRASPS",
        "grasp_energy": -43.5,
        "grasp_pregrasp_clearance": 2.5,
    }
    g = gio.cgdb_record_to_grasp(rec)
    assert g.grasp_id == "1129853" and g.object_id == "18744" and g.hand == gdb.BARRETT
    assert g.pregrasp_position_m == (0.01, -0.02, 0.15)
    np.testing.assert_allclose(g.pregrasp_quaternion_wxyz, (S, S, 0, 0), atol=1e-15)
    assert abs(np.linalg.norm(g.pregrasp_quaternion_wxyz) - 1) < 1e-15
    assert g.final_position_m == (0.01, -0.02, 0.12)
    assert g.final_quaternion_wxyz == (1.0, 0.0, 0.0, 0.0)
    assert g.pregrasp_dofs == (0.5, 0.0, 0.0, 0.0) and g.final_dofs == (0.5, 1.2, 1.3, 1.4)
    assert g.planned_contacts_m == ((0.001, 0.002, 0.003), (-0.004, -0.005, -0.006))
    assert (g.planned_epsilon, g.volume, g.energy) == (0.125, 0.0375, -43.5)
    assert g.source == "EIGENGRASPS"
    assert g.metadata == {"cgdb_hand_name": "BARRETT_RUBBER", "cgdb_pregrasp_clearance": 2.5}
    # back to a record and again
    _assert_same(gio.cgdb_record_to_grasp(gio.grasp_to_cgdb_record(g)), g)
    # metres in, no scaling
    gm = gio.cgdb_record_to_grasp(rec, length_unit="m")
    assert gm.pregrasp_position_m == (10.0, -20.0, 150.0)


def test_cgdb_sql_arrays_and_strings():
    rec = {
        "grasp_id": "7",
        "hand_name": "Barrett",
        "object_id": "mug",
        "grasp_pregrasp_joints": "{5, 0.1, 0.2, 0.3, 0.4}",
        "grasp_pregrasp_position": "{0, 1, 2, 3, 1, 0, 0, 0}",
        "grasp_contacts": "{1000, 0, 0}",
    }
    g = gio.cgdb_record_to_grasp(rec, sql_arrays=True)
    assert g.pregrasp_dofs == (0.1, 0.2, 0.3, 0.4)
    assert g.pregrasp_position_m == (0.001, 0.002, 0.003)
    assert g.planned_contacts_m == ((1.0, 0.0, 0.0),)  # contacts carry no leading element
    assert g.source == "cgdb"


def test_cgdb_csv():
    gs = gio.read_cgdb_csv(DATA / "cgdb" / "barrett_records.csv")
    assert [g.grasp_id for g in gs] == ["1129853", "1129854"]
    a, b = gs
    assert a.pregrasp_position_m == (0.01, -0.02, 0.15)
    assert a.planned_contacts_m == ((0.001, 0.002, 0.003), (-0.004, -0.005, -0.006), (0.0075, 0.008, 0.009))
    assert a.metadata["cgdb_pregrasp_clearance"] == 2.5 and "cgdb_grasp_clearance" not in a.metadata
    assert b.final_dofs is None and b.final_position_m is None and b.planned_contacts_m is None
    assert b.planned_epsilon == -1.0 and b.energy is None
    assert b.pregrasp_quaternion_wxyz == (0.5, 0.5, 0.5, 0.5)
    assert b.pregrasp_position_m == (0.0, 0.0, 0.2)


def test_cgdb_errors_named():
    base = {
        "grasp_id": 3,
        "hand_name": "BARRETT_RUBBER",
        "scaled_model_id": 1,
        "grasp_pregrasp_joints": [0, 0, 0, 0],
        "grasp_pregrasp_position": [0, 0, 0, 1, 0, 0, 0],
    }
    gio.cgdb_record_to_grasp(base)
    for k in ("grasp_pregrasp_position", "grasp_pregrasp_joints", "hand_name", "grasp_id"):
        rec = dict(base)
        del rec[k]
        with pytest.raises(ValueError, match=f"'{k}' missing"):
            gio.cgdb_record_to_grasp(rec)
    with pytest.raises(ValueError, match="'grasp_pregrasp_position': expected 7 numbers"):
        gio.cgdb_record_to_grasp({**base, "grasp_pregrasp_position": [0, 0, 0, 1, 0, 0]})
    with pytest.raises(ValueError, match="'grasp_pregrasp_position'.*not unit"):
        gio.cgdb_record_to_grasp({**base, "grasp_pregrasp_position": [0, 0, 0, 1, 1, 0, 0]})
    with pytest.raises(ValueError, match="'grasp_contacts'.*multiple of 3"):
        gio.cgdb_record_to_grasp({**base, "grasp_contacts": [1, 2]})
    with pytest.raises(ValueError, match="'hand_name' is 'HUMAN_HAND'"):
        gio.cgdb_record_to_grasp({**base, "hand_name": "HUMAN_HAND"})
    with pytest.raises(ValueError, match="'pregrasp_dofs'.*expected 4"):
        gio.cgdb_record_to_grasp({**base, "grasp_pregrasp_joints": [0, 0, 0]})
    with pytest.raises(ValueError, match="unknown field.*grasp_epsilon"):
        gio.cgdb_record_to_grasp({**base, "grasp_epsilon": 0.1})
    with pytest.raises(ValueError, match="no object"):
        gio.cgdb_record_to_grasp({k: v for k, v in base.items() if k != "scaled_model_id"})


def test_cgdb_to_database_round_trip(tmp_path):
    gs = gio.read_cgdb_csv(DATA / "cgdb" / "barrett_records.csv")
    p = tmp_path / "cgdb.parquet"
    gdb.write_database(p, gs)
    assert gdb.read_database(p) == gs
