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


def test_the_core_refuses_coordinates_whose_areas_overflow():
    from pfc_rs import _core

    tet = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    faces = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    # |cross|^2 of 2.6e93 m edges overflows: before, an accepted object of area +inf
    with pytest.raises(ValueError, match="vertex 1 .*limit"):
        _core.Object(tet * 2.6e93, faces)
    o = _core.Object(tet * 1e49, faces)
    assert np.isfinite(o.cog).all() and np.isfinite(o.max_radius_m)


# ---------------------------------------------------------------------------
# issue 11: repair that keeps closed meshes closed, fingerprints, size against the hand


def _open_edges(faces):
    """Edges used by exactly one face, counted independently of trimesh."""
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    _, n = np.unique(e, axis=0, return_counts=True)
    return int((n == 1).sum())


def test_repair_keeps_a_closed_mesh_closed():
    from pfc_rs import datasets

    # A tetrahedron whose edge AB is split at its midpoint M on one side only: the T-junction
    # is stitched by the zero-area sliver (A, M, B), as on a boolean union's seam; vertex D
    # is given twice. Dropping the sliver would open the mesh.
    A, B, C, D, M = [0, 0, 0], [0.08, 0, 0], [0.04, 0.07, 0], [0.04, 0.025, 0.06], [0.04, 0, 0]
    v = np.array([A, B, C, D, M, D], dtype=np.float64)
    f = np.array([[0, 2, 4], [4, 2, 1], [0, 1, 5], [1, 2, 3], [2, 0, 3], [0, 4, 1]])
    assert _open_edges(np.where(f == 5, 3, f)) == 0  # closed once D is one vertex
    obj = prepare(trimesh.Trimesh(v, f, process=False), up=[0, 0, 1])
    assert _open_edges(obj.faces) == 0 and obj.repairs["watertight"] and obj.repairs["open_edges"] == 0
    assert obj.repairs["merged_vertices"] == 1 and obj.repairs["slivers_kept"] == 1
    assert obj.mesh.volume == pytest.approx(
        trimesh.Trimesh([A, B, C, D], [[0, 2, 1], [0, 1, 3], [1, 2, 3], [2, 0, 3]]).volume
    )
    for kind in datasets.KINDS:  # every built-in stays closed through the repair
        assert _open_edges(prepare(datasets.get(kind).mesh, up=[0, 0, 1]).faces) == 0, kind


def test_open_mesh_is_reported():
    from pfc_rs.objects import repair_summary

    box = trimesh.creation.box((0.05, 0.05, 0.05))
    obj = prepare(trimesh.Trimesh(box.vertices, box.faces[1:], process=False), up=[0, 0, 1], source="dir/box.stl")
    assert not obj.repairs["watertight"] and obj.repairs["open_edges"] == _open_edges(obj.faces) == 3
    s = repair_summary(obj)
    assert (
        s.startswith("dir/box.stl (m): 8 vertices, 11 faces, 50 x 50 x 50 mm") and "NOT watertight (3 open edges)" in s
    )


def test_fingerprint_identity_and_differences():
    from pfc_rs.objects import fingerprint, fingerprint_mismatch

    box = trimesh.creation.box((0.04, 0.02, 0.01))
    a = fingerprint(prepare(box, up=[0, 0, 1]))
    rng = np.random.default_rng(1)
    shuffled = trimesh.Trimesh(box.vertices, np.roll(box.faces[rng.permutation(12)], 1, axis=1), process=False)
    assert fingerprint_mismatch(a, fingerprint(prepare(shuffled, up=[0, 0, 1]))) is None  # face order is not identity
    mm = fingerprint(prepare(box.copy().apply_scale(1000.0), units="m", up=[0, 0, 1]))
    why = fingerprint_mismatch(a, mm)
    assert "1000x" in why and "check --units/--scale" in why
    np.testing.assert_allclose(np.subtract(a["bbox_max_m"], a["bbox_min_m"]), [0.04, 0.02, 0.01], atol=1e-15)
    assert a["max_radius_m"] == pytest.approx(np.linalg.norm([0.02, 0.01, 0.005]))
    assert fingerprint_mismatch(a, fingerprint(prepare(box, scale=0.999999, up=[0, 0, 1])))


def test_size_checked_against_the_hand():
    from pfc_rs.objects import HAND_OBJECT_SIZE_M, check_size

    mug = trimesh.creation.cylinder(radius=0.04, height=0.1)
    check_size(prepare(mug, up=[0, 0, 1]))
    with pytest.raises(ValueError, match=r"100 m across .*read as m.*--units mm"):
        check_size(prepare(mug.copy().apply_scale(1000.0), up=[0, 0, 1]))
    with pytest.raises(ValueError, match=r"0.1 mm across .*--units m"):
        check_size(prepare(mug, units="mm", up=[0, 0, 1]))
    assert HAND_OBJECT_SIZE_M[0] <= 0.0101 and HAND_OBJECT_SIZE_M[1] >= 0.30  # the Barrett's roughly 10-300 mm


def test_any_scale_factor():
    box = trimesh.creation.box((1.0, 0.5, 0.25))  # URDF mesh with <mesh scale="0.05 ...">
    obj = prepare(box, scale=0.05, up=[0, 0, 1])
    np.testing.assert_allclose(np.ptp(obj.vertices, axis=0), [0.05, 0.025, 0.0125], atol=1e-15)
    assert obj.repairs["scale_to_m"] == 0.05 and obj.repairs["units"] is None
    with pytest.raises(ValueError, match="scale"):
        prepare(box, scale="big")


def test_errors_name_the_path(tmp_path):
    (tmp_path / "a").mkdir()
    p = tmp_path / "a" / "empty.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 0 0 1\n")
    with pytest.raises(ValueError) as e:
        load_object(p)
    assert str(p) in str(e.value)
    flat = tmp_path / "a" / "flat.obj"
    trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]]).export(flat)
    with pytest.raises(ValueError, match="--up X Y Z") as e:
        load_object(flat)
    assert str(flat) in str(e.value)
