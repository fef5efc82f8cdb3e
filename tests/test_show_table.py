"""`pfc show` of a grasp planned on a table (figures.render_grasp / grasp_html): the grasp is
simulated on the record's table, as the grid and the lift test simulate it, and the table is
drawn. The reference geometry is trimesh's: the table is the plane through the box's lowest
vertex; a palm-down grasp of a flat box closes its fingers below that plane without a table
(force closure) and on to it with one (no contact)."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
import trimesh
from pfc_rs import figures, graspdb
from pfc_rs.pipeline import GraspObject, Hand, look_at_grasp

SIZE = (0.05, 0.05, 0.03)


@pytest.fixture(scope="module")
def hand():
    return Hand.barrett()


@pytest.fixture(scope="module")
def box():
    return GraspObject.from_mesh(trimesh.creation.box(SIZE), "box", up=[0, 0, 1])


def _offset(box) -> float:
    return float(np.asarray(box.mesh.vertices)[:, 2].min())  # trimesh's lowest vertex


def _grasp(box, table: bool):
    meta = {graspdb.SUPPORT_PLANE_KEY: {"up": [0.0, 0.0, 1.0], "offset_m": _offset(box)}} if table else {}
    return look_at_grasp([0, 0, SIZE[2] / 2], [0, 0, 1], standoff_m=0.02, grasp_id="top", metadata=meta)


def _scene(path):
    html = path.read_text()
    data = json.loads(re.search(r"id='scene-data'>(.*?)</script>", html, re.S).group(1))
    title = re.search(r"<h3>(.*?)</h3>", html).group(1)
    return data, title


def test_show_simulates_and_draws_the_records_table(hand, box, tmp_path):
    g = _grasp(box, table=True)
    data, title = _scene(figures.grasp_html(hand, box, g, tmp_path / "t.html"))
    # On the table the fingers stop on it: no grasp contact, as the grid evaluates the record.
    assert "not force closure" in title and "on its table" in title, title
    assert not data["points"]
    assert len(data["meshes"]) == 3
    quad = np.asarray(data["meshes"][2]["v"]).reshape(-1, 3)
    assert np.allclose(quad[:, 2], _offset(box), atol=1e-5)
    # The square covers the object's footprint.
    lo, hi = np.asarray(box.mesh.vertices).min(0), np.asarray(box.mesh.vertices).max(0)
    assert (quad[:, :2].min(0) <= lo[:2]).all() and (quad[:, :2].max(0) >= hi[:2]).all()
    png = figures.render_grasp(hand, box, g, tmp_path / "t.png")
    assert png.exists() and png.stat().st_size > 0


def test_show_without_a_table_is_unchanged(hand, box, tmp_path):
    data, title = _scene(figures.grasp_html(hand, box, _grasp(box, table=False), tmp_path / "f.html"))
    # The same grasp without the table: the fingers close under the box's bottom.
    assert "not force closure" not in title and "force closure" in title and "table" not in title
    assert len(data["meshes"]) == 2 and len(data["points"]) >= 3
    assert np.asarray(data["points"])[:, 2].min() < _offset(box) + 1e-3


def test_table_quad_geometry():
    up = np.array([0.0, 0.6, 0.8])
    q = figures.table_quad(up, -0.02, [0.1, 0.2, 0.3], 0.05)
    assert np.allclose(q @ up, -0.02)
    c = np.array([0.1, 0.2, 0.3])
    assert np.allclose(q.mean(0), c - (c @ up + 0.02) * up)
    sides = np.linalg.norm(np.roll(q, -1, axis=0) - q, axis=1)
    assert np.allclose(sides, 0.1)


def test_a_table_that_is_not_the_objects_support_plane_is_refused(hand, box, tmp_path):
    g = look_at_grasp(
        [0, 0, SIZE[2] / 2],
        [0, 0, 1],
        standoff_m=0.02,
        metadata={graspdb.SUPPORT_PLANE_KEY: {"up": [1.0, 0.0, 0.0], "offset_m": -0.025}},
    )
    with pytest.raises(ValueError):
        figures.grasp_html(hand, box, g, tmp_path / "x.html")
