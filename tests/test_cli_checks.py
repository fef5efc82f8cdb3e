"""Issue 11: the command never exits 0 on a mesh/grasp mismatch, a unit mistake, a broken mesh
or a run directory in use, and its messages match its options."""

import json
import os
import shutil
import subprocess
import sys
import textwrap

import numpy as np
import polars as pl
import pytest
import trimesh
from pfc_rs import datasets, graspdb
from pfc_rs.cli import main

GRID = ["--grid", "10", "10", "20", "20"]  # 27 poses


def run(capsys, argv):
    """(exit code, stdout, stderr lines) of one pfc command."""
    capsys.readouterr()
    rc = main([str(a) for a in argv])
    c = capsys.readouterr()
    return rc, c.out, c.err.strip().splitlines()


def error_line(err):
    assert err and err[-1].startswith("pfc: error:"), err
    return err[-1]


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """The built-in mug as a metre PLY, two planned grasps, one tiny evaluated run."""
    d = tmp_path_factory.mktemp("checks")
    (d / "objects").mkdir()
    mug = datasets.get("mug").mesh
    mug.export(d / "objects" / "mug.ply")
    assert main(["plan", str(d / "objects" / "mug.ply"), "--out", str(d / "db.parquet"), "-k", "2", "-q"]) == 0
    assert (
        main(["evaluate", str(d / "db.parquet"), "--objects", str(d / "objects"), "--out", str(d / "run"), *GRID, "-q"])
        == 0
    )
    return d


def evaluate(study, out, *extra, objects=None, db=None):
    return [
        "evaluate",
        db or study / "db.parquet",
        "--objects",
        objects or study / "objects",
        "--out",
        out,
        *GRID,
        "-q",
        *extra,
    ]


# ---------------------------------------------------------------------------
# object identity


def test_plan_stores_the_object_fingerprint(study):
    gs = graspdb.read_database(study / "db.parquet")
    mesh = trimesh.load(study / "objects" / "mug.ply", process=False)
    for g in gs:
        fp = g.metadata[graspdb.OBJECT_FINGERPRINT_KEY]
        assert len(fp["sha256"]) == 64 and fp["units"] == "m" and fp["scale_to_m"] == 1.0
        # Independent references: trimesh's bounds of the file, its area-weighted surface centroid.
        np.testing.assert_allclose(fp["bbox_min_m"], mesh.bounds[0], atol=1e-12)
        np.testing.assert_allclose(fp["bbox_max_m"], mesh.bounds[1], atol=1e-12)
        cog = (mesh.triangles_center * mesh.area_faces[:, None]).sum(0) / mesh.area
        np.testing.assert_allclose(fp["cog_m"], cog, atol=1e-6)
        assert fp["max_radius_m"] == pytest.approx(np.linalg.norm(mesh.vertices - fp["cog_m"], axis=1).max(), rel=1e-9)
        assert fp["watertight"] and g.metadata["units"] == "m"
    res = pl.read_parquet(study / "run" / "results.parquet")
    assert res["replay_ok"].to_list() == [True] * res.height  # planned here: replays reproduce epsilon
    assert res["stored_epsilon"].to_list() == [g.planned_epsilon for g in gs]


def test_same_mesh_with_faces_reordered_matches(study, tmp_path, capsys):
    mug = trimesh.load(study / "objects" / "mug.ply", process=False)
    faces = mug.faces[np.random.default_rng(0).permutation(len(mug.faces))]
    faces = np.roll(faces, 1, axis=1)  # each triangle starts at another corner, same orientation
    (tmp_path / "o").mkdir()
    trimesh.Trimesh(mug.vertices, faces, process=False).export(tmp_path / "o" / "mug.ply")
    rc, _, err = run(capsys, evaluate(study, tmp_path / "run", objects=tmp_path / "o"))
    assert rc == 0, err
    assert not any("warning" in e for e in err), err
    # Rounded coordinates (an OBJ with 6 decimals) are another mesh, said so.
    trimesh.Trimesh(np.round(mug.vertices, 6), mug.faces, process=False).export(tmp_path / "o" / "mug.ply")
    rc, _, err = run(capsys, evaluate(study, tmp_path / "run2", objects=tmp_path / "o"))
    assert rc == 1 and "is not the mesh its grasps were planned on" in error_line(err)


def test_changed_mesh_is_refused_then_allowed_with_replay_flags(study, tmp_path, capsys):
    (tmp_path / "o").mkdir()
    datasets.get("mug").mesh.apply_scale(1.1).export(tmp_path / "o" / "mug.stl")
    rc, _, err = run(capsys, evaluate(study, tmp_path / "run", objects=tmp_path / "o"))
    e = error_line(err)
    assert rc == 1 and str(tmp_path / "o" / "mug.stl") in e and "--allow-mesh-mismatch" in e and "size" in e
    assert not (tmp_path / "run" / "results.parquet").exists()
    rc, _, err = run(capsys, evaluate(study, tmp_path / "run", "--allow-mesh-mismatch", objects=tmp_path / "o"))
    assert rc == 0, err
    res = pl.read_parquet(tmp_path / "run" / "results.parquet")
    bad = res.filter(~pl.col("replay_ok"))["grasp_id"].to_list()
    assert bad, "a 10 % larger mug must not replay the planned epsilons"
    for gid in bad:  # loudly, per grasp
        assert any(line.startswith(f"pfc: warning: grasp {gid} ") for line in err), err
    rc, out, err = run(capsys, ["rank", tmp_path / "run"])
    assert rc == 0 and any("did not reproduce their stored epsilon" in e for e in err) and "replay_ok" in out


def test_two_files_for_one_object_name_both(study, tmp_path, capsys):
    (tmp_path / "o").mkdir()
    mug = datasets.get("mug").mesh
    mug.export(tmp_path / "o" / "mug.obj")
    mug.apply_scale(1000.0).export(tmp_path / "o" / "mug.stl")
    rc, _, err = run(capsys, evaluate(study, tmp_path / "run", objects=tmp_path / "o"))
    e = error_line(err)
    assert rc == 1 and str(tmp_path / "o" / "mug.obj") in e and str(tmp_path / "o" / "mug.stl") in e


def test_old_database_without_fingerprint_warns(study, tmp_path, capsys):
    old = [
        g.__class__(**{**g.__dict__, "metadata": {"units": "m"}}) for g in graspdb.read_database(study / "db.parquet")
    ]
    graspdb.write_database(tmp_path / "old.parquet", old)
    rc, _, err = run(capsys, evaluate(study, tmp_path / "run", db=tmp_path / "old.parquet"))
    assert rc == 0 and any("records no fingerprint" in e for e in err), err


# ---------------------------------------------------------------------------
# units


def test_unit_mistakes_are_errors(study, tmp_path, capsys):
    mm = tmp_path / "mm"
    mm.mkdir()
    datasets.get("mug").mesh.apply_scale(1000.0).export(mm / "mug.ply")  # a millimetre file
    rc, _, err = run(capsys, ["plan", mm / "mug.ply", "--out", tmp_path / "x.parquet", "-q"])
    e = error_line(err)
    assert rc == 1 and "127 m across" in e and "--units mm" in e and not (tmp_path / "x.parquet").exists()
    rc, _, err = run(capsys, ["plan", study / "objects" / "mug.ply", "--units", "mm", "--out", tmp_path / "x.parquet"])
    e = error_line(err)
    assert rc == 1 and "0.127 mm across" in e and "--units m" in e
    # Planned in mm, evaluated as metres: the fingerprint catches it (no silent P(fc) 0).
    assert (
        run(capsys, ["plan", mm / "mug.ply", "--units", "mm", "--out", tmp_path / "mm.parquet", "-k", "1", "-q"])[0]
        == 0
    )
    rc, _, err = run(capsys, evaluate(study, tmp_path / "run", "--units", "m", objects=mm, db=tmp_path / "mm.parquet"))
    e = error_line(err)
    assert rc == 1 and "read as m, planned as mm" in e and "1000x" in e
    # Without --units the recorded mm are used.
    rc, _, err = run(capsys, evaluate(study, tmp_path / "run", objects=mm, db=tmp_path / "mm.parquet"))
    assert rc == 0, err
    assert pl.read_parquet(tmp_path / "run" / "results.parquet")["replay_ok"].all()


def test_any_scale_factor_and_size_override(study, tmp_path, capsys):
    d = tmp_path / "o"
    d.mkdir()
    datasets.get("mug").mesh.apply_scale(20.0).export(d / "mug.ply")  # a URDF-style mesh with scale 0.05
    assert (
        run(capsys, ["plan", d / "mug.ply", "--scale", "0.05", "--out", tmp_path / "s.parquet", "-k", "1", "-q"])[0]
        == 0
    )
    (g,) = graspdb.read_database(tmp_path / "s.parquet")
    fp = g.metadata[graspdb.OBJECT_FINGERPRINT_KEY]
    assert fp["scale_to_m"] == 0.05 and fp["units"] is None
    planned = graspdb.read_database(study / "db.parquet")[0].metadata["object_fingerprint"]
    np.testing.assert_allclose(fp["bbox_max_m"], planned["bbox_max_m"], rtol=1e-6)  # the metre mug (PLY: float32)
    rc, _, err = run(capsys, evaluate(study, tmp_path / "run", objects=d, db=tmp_path / "s.parquet"))
    assert rc == 0 and pl.read_parquet(tmp_path / "run" / "results.parquet")["replay_ok"].all(), (
        err
    )  # scale as recorded
    big = tmp_path / "big.stl"
    trimesh.creation.box((2.0, 0.05, 0.05)).export(big)  # a 2 m pole
    rc, _, err = run(capsys, ["plan", big, "--out", tmp_path / "b.parquet", "-q"])
    e = error_line(err)
    assert rc == 1 and "2 m across" in e and "--allow-any-size" in e and "--scale" in e
    rc, _, err = run(capsys, ["plan", big, "--out", tmp_path / "b.parquet", "-q", "-k", "1", "--allow-any-size"])
    assert any("allowed: --allow-any-size" in e for e in err), err


# ---------------------------------------------------------------------------
# broken meshes


def test_open_mesh_refused_unless_allowed(tmp_path, capsys):
    mug = datasets.get("mug").mesh
    keep = np.ones(len(mug.faces), bool)
    keep[::3] = False  # a third of the faces deleted
    holed = tmp_path / "holed.stl"
    trimesh.Trimesh(mug.vertices, mug.faces[keep], process=False).export(holed)
    rc, _, err = run(capsys, ["plan", holed, "--out", tmp_path / "x.parquet", "-q", "--up", "0", "0", "1"])
    assert err[0].startswith(f"pfc: mesh {holed}") and "NOT watertight" in err[0]
    e = error_line(err)
    assert rc == 1 and "not watertight" in e and "inside/outside" in e and "--allow-open" in e
    rc, _, err = run(
        capsys, ["plan", holed, "--out", tmp_path / "x.parquet", "-q", "-k", "1", "--up", "0", "0", "1", "--allow-open"]
    )
    assert any(e.startswith("pfc: warning:") and "not watertight" in e for e in err), err


def test_repair_report_on_every_mesh_load(study, tmp_path, capsys):
    rc, _, err = run(capsys, evaluate(study, tmp_path / "run"))
    assert rc == 0
    (line,) = [e for e in err if e.startswith("pfc: mesh ")]
    assert (
        str(study / "objects" / "mug.ply") in line
        and "merged" in line
        and "dropped" in line
        and line.endswith("watertight")
    )
    gid = graspdb.read_database(study / "db.parquet")[0].grasp_id
    rc, _, err = run(
        capsys, ["show", gid, "--db", study / "db.parquet", "--objects", study / "objects", "--out", tmp_path / "s.png"]
    )
    assert rc == 0 and any(e.startswith("pfc: mesh ") for e in err)


# ---------------------------------------------------------------------------
# run directories

HOLD = textwrap.dedent("""
    import sys, time
    from pfc_rs import grid
    with grid.run_lock(sys.argv[1]):
        print("locked", flush=True)
        time.sleep(60)
""")


def test_a_run_directory_has_one_writer(study, tmp_path, capsys):
    out = tmp_path / "run"
    holder = subprocess.Popen([sys.executable, "-c", HOLD, str(out)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        rc, _, err = run(capsys, evaluate(study, out))
        e = error_line(err)
        assert rc == 1 and f"pid {holder.pid}" in e and "in use" in e
        assert not (out / "results.parquet").exists()
    finally:
        holder.kill()
        holder.wait()
    # The holder died without releasing: its pid stays in the file, a stale lock taken over.
    assert (out / ".lock").read_text() == str(holder.pid)
    rc, _, err = run(capsys, evaluate(study, out))
    assert rc == 0 and any(f"stale lock of pid {holder.pid}" in e for e in err), err


def test_other_database_on_an_existing_run_is_refused(study, tmp_path, capsys):
    out = tmp_path / "run"
    shutil.copytree(study / "run", out)
    gs = graspdb.read_database(study / "db.parquet")[:1]
    graspdb.write_database(tmp_path / "one.parquet", gs)
    before = (out / "results.parquet").read_bytes()
    rc, _, err = run(capsys, evaluate(study, out, db=tmp_path / "one.parquet"))
    e = error_line(err)
    assert rc == 1 and "another grasp database" in e and (out / "results.parquet").read_bytes() == before


def test_partial_run_is_named_and_resumes(study, tmp_path, capsys):
    out = tmp_path / "run"
    shutil.copytree(study / "run", out)
    # As after a kill: no results yet, one grasp's manifest line missing.
    (out / "results.parquet").unlink()
    info = json.loads((out / "run.json").read_text())
    (out / "run.json").write_text(json.dumps(dict(info, status="partial")))
    manifest = out / "grid" / "mug" / "manifest.jsonl"
    lines = manifest.read_text().splitlines()
    manifest.write_text(lines[0] + "\n")
    for cmd in (["rank", out], ["report", out, "--out", tmp_path / "rep"]):
        rc, _, err = run(capsys, cmd)
        e = error_line(err)
        assert rc == 1 and "unfinished run" in e and "1 of 2 grasps" in e and "rerun `pfc evaluate`" in e
        assert "not a run directory" not in e
    rc, out_text, err = run(capsys, evaluate(study, out))
    assert rc == 0 and "1 reused from the earlier run" in out_text and "1 computed" in out_text
    assert json.loads((out / "run.json").read_text())["status"] == "complete"


# ---------------------------------------------------------------------------
# messages that match the command line


def test_flat_mesh_error_names_up(tmp_path, capsys):
    flat = tmp_path / "plate.obj"
    trimesh.Trimesh([[0, 0, 0], [0.1, 0, 0], [0.1, 0.1, 0], [0, 0.1, 0]], [[0, 1, 2], [0, 2, 3]]).export(flat)
    rc, _, err = run(capsys, ["plan", flat, "--out", tmp_path / "x.parquet", "-q"])
    e = error_line(err)
    assert rc == 1 and "--up X Y Z" in e and str(flat) in e
    rc, _, err = run(capsys, ["plan", flat, "--out", tmp_path / "x.parquet", "-q", "--up", "0", "0", "1"])
    assert "not watertight" in error_line(err)  # past the up axis: an open plate


def test_bad_command_lines_exit_2(study, tmp_path, capsys):
    db, objs = study / "db.parquet", study / "objects"
    for argv, words in [
        (["evaluate", db, "--out", tmp_path / "r", "--full", "--grid", "10", "5", "20", "5"], "not both"),
        (["evaluate", db, "--out", tmp_path / "r", "--grid", "10", "3", "20", "4"], "does not divide"),
        (["evaluate", db, "--objects", objs, "--out", tmp_path / "r", "--units", "mm", "--scale", "0.1"], "not both"),
        (["demo", "--grid", "10", "5", "20", "3", "--out", tmp_path / "d"], "does not divide"),
        (["plan", objs / "mug.ply", "--out", tmp_path / "x.parquet", "--scale", "-1"], "--scale"),
        (["rank", study / "run", "--by", "nonsense"], "--by"),
        (["nonsense"], "No such command"),
    ]:
        rc, _, err = run(capsys, argv)
        assert rc == 2, (argv, err)
        assert len(err) == 1 and words in err[0], err
    assert not (tmp_path / "r").exists() and not (tmp_path / "d").exists()
    r = subprocess.run([sys.executable, "-m", "pfc_rs", "evaluate"], capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.startswith("pfc: error:")


def test_ray_without_a_cluster_is_our_error(study, tmp_path, capsys):
    pytest.importorskip("ray")
    env = {k: v for k, v in os.environ.items() if k != "RAY_ADDRESS"}
    r = subprocess.run(
        [sys.executable, "-m", "pfc_rs", *map(str, evaluate(study, tmp_path / "run", "--ray", "auto"))],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert r.returncode == 1, r.stderr
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith("pfc: error: no Ray cluster") and "ray start --head" in last
    assert "--address" not in r.stderr and "RAY_ADDRESS" not in r.stderr


def test_errors_name_files_by_path(tmp_path, capsys):
    for sub in ("a", "b"):
        (tmp_path / sub).mkdir()
        (tmp_path / sub / "empty.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n")  # vertices, no faces
    rc, _, err = run(capsys, ["plan", tmp_path / "b" / "empty.obj", "--out", tmp_path / "x.parquet"])
    assert rc == 1 and str(tmp_path / "b" / "empty.obj") in error_line(err)


# ---------------------------------------------------------------------------
# the robustness radius, defined where shown


def test_radius_is_defined_where_shown(study, tmp_path, capsys):
    rc, out, _ = run(capsys, ["rank", study / "run", "--by", "radius"])
    assert rc == 0 and "radius: robustness radius" in out and "dx/10 mm, dy/10 mm, dtheta/20 deg" in out
    assert "inf = no evaluated pose fails" in out
    assert main(["report", str(study / "run"), "--out", str(tmp_path / "rep"), "-q"]) == 0
    for f in ("report.md", "report.html"):
        assert "dx/10 mm, dy/10 mm, dtheta/20 deg" in (tmp_path / "rep" / f).read_text()
