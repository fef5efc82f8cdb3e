"""The pfc command end to end, the paper's statistics on hand-made tables, figures, bad input."""

import dataclasses
import json
import subprocess
import sys

import numpy as np
import polars as pl
import pytest
from pfc_rs import analysis, datasets, graspdb
from pfc_rs.cli import main

# ---------------------------------------------------------------------------
# statistics on hand-made tables

# A: the P(fc)-best (a2) is not the epsilon-best (a1): gain 0.6. B: the same grasp. C: a P(fc)
# tie, broken by planned epsilon, so the same grasp (gain 0).
TABLE = pl.DataFrame(
    {
        "object": ["A", "A", "B", "B", "C", "C"],
        "grasp_id": ["a1", "a2", "b1", "b2", "c1", "c2"],
        "planned_epsilon": [0.30, 0.10, 0.25, 0.05, 0.15, 0.12],
        "p_fc": [0.20, 0.80, 0.90, 0.50, 0.40, 0.40],
        "radius": [0.1, 0.9, 0.5, 0.7, 0.2, 0.3],
    }
)


def test_best_choices_gain_and_differ():
    b = analysis.best_choices(TABLE)
    assert b["object"].to_list() == ["A", "B", "C"]
    assert b["best_by_epsilon"].to_list() == ["a1", "b1", "c1"]
    assert b["best_by_pfc"].to_list() == ["a2", "b1", "c1"]
    assert b["gain"].to_list() == pytest.approx([0.6, 0.0, 0.0])
    assert b["differ"].to_list() == [True, False, False]
    s = analysis.statistics(TABLE)
    assert s["mean_gain"] == pytest.approx(0.2)
    assert s["n_differ"] == 1 and s["n_objects"] == 3 and s["n_grasps"] == 6


def test_spearman_against_hand_computed_ranks():
    # Ranks by hand: epsilon .05<.10<.12<.15<.25<.30; P(fc) .2<.4=.4<.5<.8<.9 (ties: mean rank 2.5).
    r_eps = np.array([6, 2, 5, 1, 4, 3], float)
    r_pfc = np.array([1, 5, 6, 4, 2.5, 2.5])
    a, b = r_eps - r_eps.mean(), r_pfc - r_pfc.mean()
    rho = (a @ b) / np.sqrt((a @ a) * (b @ b))
    s = analysis.statistics(TABLE)
    assert s["spearman_rho"] == pytest.approx(rho, abs=1e-12)
    # p-value: the t test with n - 2 degrees of freedom (scipy's definition).
    from scipy import stats

    t = rho * np.sqrt(4 / (1 - rho**2))
    assert s["spearman_p"] == pytest.approx(2 * stats.t.sf(abs(t), 4), rel=1e-9)
    # Only two grasps above 0.2: no correlation there.
    assert s["n_high"] == 2 and s["spearman_rho_high"] is None


def test_spearman_high_region_perfect_order():
    df = pl.DataFrame(
        {
            "object": ["A"] * 5,
            "grasp_id": list("abcde"),
            "planned_epsilon": [0.21, 0.3, 0.4, 0.1, 0.05],
            "p_fc": [0.5, 0.6, 0.9, 0.95, 0.1],
        }
    )
    s = analysis.statistics(df)
    assert s["n_high"] == 3 and s["spearman_rho_high"] == pytest.approx(1.0)


def test_rank_by_keys_and_expression():
    r = analysis.rank(TABLE, "pfc")
    assert r.filter(pl.col("object") == "A")["grasp_id"].to_list() == ["a2", "a1"]
    assert r["rank"].to_list() == [1, 2, 1, 2, 1, 2]
    assert analysis.rank(TABLE, "epsilon").filter(pl.col("rank") == 1)["grasp_id"].to_list() == ["a1", "b1", "c1"]
    assert analysis.rank(TABLE, "radius").filter(pl.col("rank") == 1)["grasp_id"].to_list() == ["a2", "b2", "c2"]
    e = analysis.rank(TABLE, -pl.col("planned_epsilon"))
    assert e.filter(pl.col("rank") == 1)["grasp_id"].to_list() == ["a2", "b2", "c2"]
    with pytest.raises(ValueError, match="by must be"):
        analysis.rank(TABLE, "nope")
    with pytest.raises(ValueError, match="missing"):
        analysis.rank(TABLE.drop("p_fc"))


def test_radius_from_poses():
    poses = pl.DataFrame(
        {
            "grasp_id": ["g"] * 4 + ["h"] * 2,
            "dx_mm": [0.0, 10, 0, 5, 0, 10],
            "dy_mm": [0.0, 0, 10, 0, 0, 0],
            "dtheta_deg": [0.0, 0, 20, 10, 0, 0],
            "fc": [True, False, False, True, True, True],
        }
    )
    r = analysis.radius_from_poses(poses).sort("grasp_id")
    assert r["radius"].to_list()[0] == pytest.approx(1.0)
    assert r["radius"].to_list()[1] == float("inf")


# ---------------------------------------------------------------------------
# figures


def _png_ok(path):
    import matplotlib.image as mpimg

    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    img = mpimg.imread(path)
    assert img.ndim == 3 and img.shape[0] > 100 and img.shape[1] > 100
    assert float(img[..., :3].var()) > 1e-3  # not blank


def test_fig4_and_fc_maps_are_real_pngs(tmp_path):
    from pfc_rs import figures

    _png_ok(figures.fig4(TABLE, tmp_path / "f4.png"))
    xs = np.arange(-10, 11, 5.0)
    ts = np.arange(-20, 21, 10.0)
    g = np.array([(x, y, t) for x in xs for y in xs for t in ts])
    poses = pl.DataFrame(
        {
            "grasp_id": "a1",
            "dx_mm": g[:, 0],
            "dy_mm": g[:, 1],
            "dtheta_deg": g[:, 2],
            "fc": (np.abs(g[:, 0]) + np.abs(g[:, 2]) / 2) < 12,
        }
    )
    _png_ok(figures.fc_maps(poses, "a1", tmp_path / "m.png"))
    assert not list(tmp_path.glob("*.tmp"))


# ---------------------------------------------------------------------------
# the command end to end on a tiny dataset


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """plan -> evaluate on one small built-in object saved as a mesh file, 27 poses."""
    d = tmp_path_factory.mktemp("study")
    (d / "objects").mkdir()
    mug = datasets.get("mug")
    mug.mesh.export(d / "objects" / "mug.ply")
    assert (
        main(["plan", str(d / "objects" / "mug.ply"), "--out", str(d / "db.parquet"), "-k", "3", "--seed", "1", "-q"])
        == 0
    )
    assert (
        main(
            [
                "evaluate",
                str(d / "db.parquet"),
                "--objects",
                str(d / "objects"),
                "--out",
                str(d / "run"),
                "--grid",
                "10",
                "10",
                "20",
                "20",
                "-q",
            ]
        )
        == 0
    )
    return d


def test_plan_and_evaluate_outputs(study):
    grasps = graspdb.read_database(study / "db.parquet")
    assert 1 <= len(grasps) <= 3 and all(g.object_id == "mug" for g in grasps)
    res = pl.read_parquet(study / "run" / "results.parquet")
    assert sorted(res["grasp_id"].to_list()) == sorted(g.grasp_id for g in grasps)
    assert res["p_fc"].is_between(0, 1).all() and (res["n_poses"] == 27).all()
    assert (res["object"] == "mug").all() and "radius" in res.columns
    run = json.loads((study / "run" / "run.json").read_text())
    assert run["n_poses"] == 27 and run["mode"] == "fc"


def test_evaluate_resumes(study, capsys):
    manifest = study / "run" / "grid" / "mug" / "manifest.jsonl"
    before = manifest.read_text()
    assert (
        main(
            [
                "evaluate",
                str(study / "db.parquet"),
                "--objects",
                str(study / "objects"),
                "--out",
                str(study / "run"),
                "--grid",
                "10",
                "10",
                "20",
                "20",
                "-q",
            ]
        )
        == 0
    )
    assert manifest.read_text() == before  # nothing recomputed
    results = (study / "run" / "results.parquet").read_bytes()
    assert (
        main(
            [
                "evaluate",
                str(study / "db.parquet"),
                "--objects",
                str(study / "objects"),
                "--out",
                str(study / "run"),
                "--grid",
                "10",
                "5",
                "20",
                "20",
                "-q",
            ]
        )
        == 1
    )  # another grid: refused, run untouched
    assert "another error model" in capsys.readouterr().err
    assert (study / "run" / "results.parquet").read_bytes() == results and manifest.read_text() == before


def test_rank_prints_grasps_and_statistics(study, capsys):
    capsys.readouterr()
    assert main(["rank", str(study / "run"), "--by", "epsilon", "--csv", str(study / "ranked.csv")]) == 0
    out = capsys.readouterr().out
    for gid in pl.read_parquet(study / "run" / "results.parquet")["grasp_id"]:
        assert gid in out
    assert "Spearman" in out and "paper: 0.19" in out
    r = pl.read_csv(study / "ranked.csv")
    assert r["rank"].min() == 1 and r["planned_epsilon"].is_sorted(descending=True)
    assert main(["rank", str(study / "run"), "--by", "radius"]) == 0


def test_report_is_self_contained(study):
    assert main(["report", str(study / "run"), "--out", str(study / "rep"), "-q"]) == 0
    html = (study / "rep" / "report.html").read_text()
    assert html.count("data:image/png;base64,") >= 3  # Fig. 4, a force-closure map, a rendering
    assert "src='http" not in html and 'src="http' not in html
    for gid in pl.read_parquet(study / "run" / "results.parquet")["grasp_id"]:
        assert gid in html
    md = (study / "rep" / "report.md").read_text()
    assert "Spearman" in md and "figures/fig4_epsilon_vs_pfc.png" in md and "## Software" in md
    for png in (study / "rep" / "figures").glob("*.png"):
        _png_ok(png)
    views = list((study / "rep" / "views").glob("*.html"))
    assert views and "http" not in views[0].read_text().split("<script>")[1]
    assert not list((study / "rep").glob(".report-*"))


def test_show_renders_png_and_html(study):
    gid = graspdb.read_database(study / "db.parquet")[0].grasp_id
    png, html = study / "show" / "g.png", study / "show" / "g.html"
    assert (
        main(
            [
                "show",
                gid,
                "--db",
                str(study / "db.parquet"),
                "--objects",
                str(study / "objects"),
                "--out",
                str(png),
                "--html",
                str(html),
            ]
        )
        == 0
    )
    _png_ok(png)
    assert "scene-data" in html.read_text()


def test_import_graspit_roundtrip(study, tmp_path):
    from pfc_rs import graspit_io

    g = graspdb.read_database(study / "db.parquet")[0]
    graspit_io.write_world(tmp_path / "w.xml", g, "models/objects/mug.xml")
    assert main(["import-graspit", str(tmp_path / "w.xml"), "--out", str(tmp_path / "imp.parquet")]) == 0
    (h,) = graspdb.read_database(tmp_path / "imp.parquet")
    assert h.object_id == "mug" and np.allclose(h.pregrasp_position_m, g.pregrasp_position_m, atol=1e-9)


def test_import_cgdb_csv_through_the_command(tmp_path, capsys):
    """CGDB records (mm, PostgreSQL arrays) and a world file in one call: one database, metres."""
    from pathlib import Path

    from pfc_rs import graspit_io

    csv_file = Path(__file__).parent / "data" / "cgdb" / "barrett_records.csv"
    g = graspit_io.read_cgdb_csv(csv_file)[0]
    graspit_io.write_world(tmp_path / "w.xml", dataclasses.replace(g, grasp_id="from_world"), "models/objects/mug.xml")
    assert main(["import-graspit", str(csv_file), str(tmp_path / "w.xml"), "--out", str(tmp_path / "db.parquet")]) == 0
    assert "wrote 3 grasps" in capsys.readouterr().out
    gs = graspdb.read_database(tmp_path / "db.parquet")
    assert [x.grasp_id for x in gs][:2] == ["1129853", "1129854"]
    assert gs[0].pregrasp_position_m == (0.01, -0.02, 0.15)  # 10, -20, 150 mm in the CSV
    assert np.allclose(gs[2].pregrasp_position_m, g.pregrasp_position_m, atol=1e-9)


def test_help_everywhere(capsys):
    for cmd in ([], ["demo"], ["plan"], ["evaluate"], ["rank"], ["report"], ["show"], ["import-graspit"]):
        assert main(cmd + ["--help"]) == 0
        assert "Usage" in capsys.readouterr().out
    r = subprocess.run([sys.executable, "-m", "pfc_rs", "--help"], capture_output=True, text=True)
    assert r.returncode == 0 and "demo" in r.stdout


# ---------------------------------------------------------------------------
# bad input: one error line, non-zero exit, nothing half-written


def _fails(capsys, argv, *, created=()):
    capsys.readouterr()
    rc = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc != 0, argv
    assert len(err) == 1 and err[0].startswith("pfc: error:"), err
    for p in created:
        assert not p.exists(), p
    return err[0]


def test_bad_input(capsys, tmp_path, study):
    out = tmp_path / "o"
    assert "no such file" in _fails(
        capsys, ["evaluate", str(tmp_path / "nope.parquet"), "--out", str(out)], created=[out]
    )
    txt = tmp_path / "db.txt"
    txt.write_text("hello")
    assert "not a valid grasp database" in _fails(capsys, ["evaluate", str(txt), "--out", str(out)], created=[out])
    empty = tmp_path / "empty.parquet"
    graspdb.write_database(empty, [])
    assert "empty" in _fails(capsys, ["evaluate", str(empty), "--out", str(out)], created=[out])
    _fails(
        capsys, ["evaluate", str(study / "db.parquet"), "--objects", str(tmp_path), "--out", str(out)], created=[out]
    )
    assert "not both" in _fails(
        capsys,
        ["evaluate", str(study / "db.parquet"), "--full", "--grid", "10", "5", "20", "5", "--out", str(out)],
        created=[out],
    )
    assert "not both" in _fails(
        capsys, ["demo", "--full", "--grid", "10", "5", "20", "5", "--out", str(out)], created=[out]
    )
    _fails(
        capsys,
        ["plan", str(tmp_path / "none.stl"), "--out", str(tmp_path / "x.parquet")],
        created=[tmp_path / "x.parquet"],
    )
    bad = tmp_path / "bad.stl"
    bad.write_text("not a mesh")
    _fails(capsys, ["plan", str(bad), "--out", str(tmp_path / "x.parquet")], created=[tmp_path / "x.parquet"])
    _fails(capsys, ["rank", str(tmp_path / "norun")])
    _fails(capsys, ["rank", str(txt)])
    _fails(capsys, ["report", str(tmp_path / "norun"), "--out", str(out)], created=[out])
    _fails(
        capsys,
        ["show", "nope", "--db", str(study / "db.parquet"), "--out", str(tmp_path / "s.png")],
        created=[tmp_path / "s.png"],
    )
    _fails(capsys, ["import-graspit", str(txt), "--out", str(tmp_path / "i.parquet")], created=[tmp_path / "i.parquet"])
    _fails(capsys, ["rank", str(study / "run"), "--by", "nonsense"])  # usage error: still one line
    _fails(capsys, ["nonsense"])
    assert not list(tmp_path.glob("*.tmp"))


def test_demo_small(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--n-objects", "1", "-k", "2", "--grid", "10", "10", "20", "20", "-q"]) == 0
    text = capsys.readouterr().out
    assert f"Outputs in {out}" in text and "hammer_000" in text and "Spearman" in text
    ranked = pl.read_csv(out / "grasps.csv")
    assert ranked.height == 2 and ranked["p_fc"].is_between(0, 1).all()
    assert pl.read_csv(out / "summary.csv")["object"].to_list() == ["hammer"]
    assert "data:image/png;base64," in (out / "report" / "report.html").read_text()
    assert len(graspdb.read_database(out / "grasps.parquet")) == 2


def test_corrupt_run_file_is_named(study, tmp_path, capsys):
    import shutil

    run = tmp_path / "run"
    shutil.copytree(study / "run", run)
    (run / "run.json").write_text("{not json")
    capsys.readouterr()
    assert (
        main(
            [
                "evaluate",
                str(study / "db.parquet"),
                "--objects",
                str(study / "objects"),
                "--out",
                str(run),
                "--grid",
                "10",
                "10",
                "20",
                "20",
                "-q",
            ]
        )
        == 1
    )
    *report, err = capsys.readouterr().err.strip().splitlines()  # the mesh's repair report, then the error
    assert all(line.startswith("pfc: mesh ") for line in report)
    assert err.startswith("pfc: error:") and str(run / "run.json") in err


def test_fc_maps_have_a_colour_legend(tmp_path, monkeypatch):
    from pfc_rs import figures

    seen = []
    real = figures._save
    monkeypatch.setattr(
        figures,
        "_save",
        lambda fig, path: (
            seen.append([t.get_text() for leg in fig.legends for t in leg.get_texts()]),
            real(fig, path),
        )[1],
    )
    xs = np.arange(-10, 11, 5.0)
    g = np.array([(x, y, t) for x in xs for y in xs for t in (-20.0, 0.0, 20.0)])
    poses = pl.DataFrame(
        {"grasp_id": "a", "dx_mm": g[:, 0], "dy_mm": g[:, 1], "dtheta_deg": g[:, 2], "fc": g[:, 0] < 3}
    )
    _png_ok(figures.fc_maps(poses, "a", tmp_path / "m.png"))
    assert seen == [["force closure", "not force closure"]]
    hole = (pl.col("dx_mm") == 0) & (pl.col("dy_mm") == 0) & (pl.col("dtheta_deg") == 0)
    _png_ok(figures.fc_maps(poses.filter(~hole), "a", tmp_path / "m2.png"))  # a pose missing from the grid
    assert seen[-1] == ["force closure", "not force closure", "not evaluated"]
