"""Loading object meshes: formats, units, repair, refusal of unusable meshes."""

import numpy as np
import pytest
import trimesh

from pfc_rs.objects import load_object, prepare


@pytest.mark.parametrize("ext", ["obj", "stl", "ply", "off", "glb"])
def test_every_format_loads_in_metres(tmp_path, ext):
    box = trimesh.creation.box((40.0, 20.0, 10.0))  # millimetres, as PSB/GraspIt! files
    path = tmp_path / f"box.{ext}"
    box.export(path)
    obj = load_object(path, units="mm", up=[0, 0, 1])
    np.testing.assert_allclose(np.ptp(obj.vertices, axis=0), [0.04, 0.02, 0.01], atol=1e-12)
    assert obj.repairs["watertight"]
    # GraspIt!'s frame data: surface centroid at the box centre, radius to a corner
    np.testing.assert_allclose(obj.center_of_gravity, 0.0, atol=1e-12)
    assert obj.max_radius_m == pytest.approx(np.linalg.norm([0.02, 0.01, 0.005]))


def test_repairs_are_reported():
    box = trimesh.creation.box((1.0, 1.0, 1.0))
    tri = box.vertices[box.faces].reshape(-1, 3)  # STL-style soup: every vertex repeated
    faces = np.arange(len(tri)).reshape(-1, 3)
    faces = np.vstack([faces, [[0, 0, 1]], faces[:1]])  # a degenerate and a duplicate face
    soup = trimesh.Trimesh(tri, faces, process=False)
    obj = prepare(soup, up=[0, 0, 1])
    assert obj.repairs["merged_vertices"] == len(tri) - 8
    assert obj.repairs["degenerate_faces_dropped"] == 1
    assert obj.repairs["duplicate_faces_dropped"] == 1
    assert len(obj.faces) == 12 and obj.repairs["watertight"]


def test_up_axis_from_stable_pose():
    # a flat slab rests on its large face
    slab = trimesh.creation.box((0.2, 0.1, 0.01))
    obj = prepare(slab)
    assert abs(abs(obj.up[2]) - 1.0) < 1e-6


def test_unusable_meshes_are_refused(tmp_path):
    with pytest.raises(FileNotFoundError):
        load_object(tmp_path / "missing.obj")
    bad = tmp_path / "bad.obj"
    bad.write_text("this is not a mesh\n")
    with pytest.raises(ValueError):
        load_object(bad)
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]])
    with pytest.raises(ValueError, match="no faces"):
        prepare(trimesh.Trimesh(v, np.zeros((0, 3), int), process=False))
    with pytest.raises(ValueError, match="NaN"):
        prepare(trimesh.Trimesh(np.array([[np.nan, 0, 0], [1, 0, 0], [0, 1, 0]]), [[0, 1, 2]], process=False))
    with pytest.raises(ValueError, match="units"):
        prepare(trimesh.creation.box(), units="furlong")
