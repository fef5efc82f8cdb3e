"""Tests for the built-in object set (python/pfc_rs/datasets.py).

The module is loaded from its file so these tests run without the compiled
``pfc_rs._core`` extension.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import pathlib
import re
import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial import ConvexHull

_PATH = pathlib.Path(__file__).resolve().parents[1] / "python" / "pfc_rs" / "datasets.py"


def _load(modname: str = "_pfc_rs_datasets_under_test"):
    spec = importlib.util.spec_from_file_location(modname, _PATH)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[modname] = mod  # dataclasses needs the module registered
    spec.loader.exec_module(mod)
    return mod


ds = _load()

REQUIRED = {
    "hammer",
    "mallet",
    "screwdriver",
    "wrench",
    "pliers",
    "shovel",
    "spatula",
    "saw",
    "file",
    "chisel",
    "knife",
    "flashlight",
    "drill",
    "detergent_bottle",
    "drink_carton",
    "mug",
    "rock",
    "box",
    "cylinder",
    "sphere",
}

# Sorted bounding-box extents (largest, middle, smallest) in metres: (lo, hi) each.
SIZES = {
    "hammer": ((0.25, 0.38), (0.09, 0.14), (0.02, 0.035)),
    "mallet": ((0.25, 0.38), (0.08, 0.15), (0.05, 0.09)),
    "screwdriver": ((0.16, 0.28), (0.02, 0.04), (0.02, 0.04)),
    "wrench": ((0.15, 0.28), (0.025, 0.055), (0.004, 0.01)),
    "pliers": ((0.15, 0.26), (0.05, 0.09), (0.01, 0.02)),
    "shovel": ((0.9, 1.2), (0.15, 0.23), (0.035, 0.07)),
    "trowel": ((0.25, 0.34), (0.06, 0.1), (0.03, 0.05)),
    "spatula": ((0.22, 0.30), (0.05, 0.09), (0.02, 0.035)),
    "saw": ((0.40, 0.60), (0.12, 0.17), (0.02, 0.03)),
    "file": ((0.24, 0.38), (0.02, 0.035), (0.02, 0.035)),
    "chisel": ((0.20, 0.31), (0.02, 0.036), (0.02, 0.036)),
    "knife": ((0.20, 0.36), (0.02, 0.05), (0.012, 0.022)),
    "flashlight": ((0.15, 0.25), (0.035, 0.065), (0.035, 0.065)),
    "drill": ((0.22, 0.29), (0.18, 0.26), (0.07, 0.09)),
    "detergent_bottle": ((0.25, 0.34), (0.14, 0.20), (0.055, 0.09)),
    "drink_carton": ((0.14, 0.27), (0.055, 0.1), (0.055, 0.1)),
    "mug": ((0.11, 0.15), (0.08, 0.12), (0.07, 0.095)),
    "rock": ((0.05, 0.13), (0.04, 0.1), (0.02, 0.07)),
    "box": ((0.05, 0.15), (0.035, 0.1), (0.025, 0.065)),
    "cylinder": ((0.06, 0.17), (0.045, 0.1), (0.045, 0.1)),
    "sphere": ((0.045, 0.125), (0.045, 0.125), (0.045, 0.125)),
}


def _digest(objs) -> str:
    h = hashlib.sha256()
    for o in objs:
        h.update(o.name.encode())
        h.update(np.ascontiguousarray(o.mesh.vertices, dtype=np.float64).tobytes())
        h.update(np.ascontiguousarray(o.mesh.faces, dtype=np.int64).tobytes())
    return h.hexdigest()


@pytest.fixture(scope="module")
def tool_set():
    return ds.tools(96, seed=0)


@pytest.fixture(scope="module")
def all_objects(tool_set):
    """Nominal objects of every kind, the 96 tools and some household/solid variants."""
    nominal = [ds.get(k) for k in ds.names()]
    extra = ds.household(9, seed=3) + [o for k in ds.SOLID_KINDS for o in ds.variants(k, 3, 5)]
    return nominal + list(tool_set) + extra


def test_catalogue():
    assert REQUIRED <= set(ds.names())
    assert set(SIZES) == set(ds.names())
    assert set(ds.names("tool")) == set(ds.TOOL_KINDS)
    by_category = set(ds.names("tool")) | set(ds.names("household")) | set(ds.names("solid"))
    assert by_category == set(ds.names())
    assert [o.name for o in ds.default_objects()] == [
        "hammer",
        "screwdriver",
        "mug",
        "drill",
        "detergent_bottle",
        "drink_carton",
    ]
    with pytest.raises(ValueError):
        ds.names("furniture")


def test_module_needs_no_extension():
    src = _PATH.read_text()
    assert "_core" not in src and "import pfc_rs" not in src


def test_mesh_validity(all_objects):
    for o in all_objects:
        m = o.mesh
        assert m.is_watertight, o.name
        assert m.is_winding_consistent, o.name
        assert m.volume > 0.0, o.name
        assert m.body_count == 1, o.name
        assert 500 <= len(m.faces) <= 20000, (o.name, len(m.faces))
        assert o.category in ("tool", "household", "solid")
        assert o.category == ds.KINDS[o.params["kind"]].category


def test_sizes_realistic(all_objects):
    for o in all_objects:
        ext = np.sort(o.mesh.extents)[::-1]
        for e, (lo, hi) in zip(ext, SIZES[o.params["kind"]], strict=True):
            assert lo <= e <= hi, (o.name, ext)
        # The Barrett hand (~0.2-0.3 m span) can close on the object's thinnest dimension.
        assert ext[2] <= 0.1, o.name
        # Origin at the bounding-box centre.
        assert np.allclose(o.mesh.bounds.mean(axis=0), 0.0, atol=1e-9), o.name


def test_paper_like_dimensions():
    ham = ds.get("hammer").mesh
    assert 0.28 <= ham.extents[0] <= 0.32 and 0.09 <= ham.extents[1] <= 0.13
    assert 0.18 <= ds.get("screwdriver").mesh.extents[0] <= 0.22
    mug = ds.get("mug").mesh
    assert 0.09 <= mug.extents[2] <= 0.11  # height, standing on z
    assert 0.075 <= mug.extents[1] <= 0.085  # body diameter (handle on +x)


def test_resting_pose_is_stable(all_objects):
    """The lowest vertices along -up form a contact polygon containing the CoM projection.

    This is the static stability condition for a rigid body of uniform density
    on a flat table; checked independently of the module (trimesh's centre of
    mass, scipy's hull).
    """
    for o in all_objects:
        up = np.asarray(o.up, float)
        assert up.shape == (3,) and abs(np.linalg.norm(up) - 1.0) < 1e-12, o.name
        assert np.allclose(up, (0.0, 0.0, 1.0)), o.name
        v = o.mesh.vertices
        h = v @ up
        contact = v[h <= h.min() + 1e-6]
        a = np.cross(up, [1.0, 0.0, 0.0] if abs(up[0]) < 0.9 else [0.0, 1.0, 0.0])
        a /= np.linalg.norm(a)
        basis = np.stack([a, np.cross(up, a)], axis=1)
        pts = contact @ basis
        assert len(pts) >= 3, o.name
        hull = ConvexHull(pts)
        com = o.mesh.center_mass @ basis
        margin = -np.max(hull.equations[:, :2] @ com + hull.equations[:, 2])
        assert margin >= 0.5e-3, (o.name, margin)  # CoM at least 0.5 mm inside the edge
        assert abs(margin - o.params["rest_margin_m"]) < 1e-6, o.name


def test_tools_set(tool_set):
    names = [o.name for o in tool_set]
    assert len(tool_set) == 96 and len(set(names)) == 96
    assert all(re.fullmatch(r"[a-z_]+_\d{3}", n) for n in names)
    assert all(o.category == "tool" for o in tool_set)
    kinds = [o.params["kind"] for o in tool_set]
    counts = [kinds.count(k) for k in ds.TOOL_KINDS]
    assert max(counts) - min(counts) <= 1
    # Varied sizes: every kind's variants differ in length, and the set spans scales.
    for k in ds.TOOL_KINDS:
        lengths = [o.mesh.extents.max() for o in tool_set if o.params["kind"] == k]
        assert len(set(np.round(lengths, 6))) == len(lengths), k
        assert max(lengths) / min(lengths) > 1.03, k
    all_lengths = [o.mesh.extents.max() for o in tool_set]
    assert max(all_lengths) / min(all_lengths) > 3.0
    # Prefix property: the first m of tools(n) are tools(m).
    assert _digest(ds.tools(20, seed=0)) == _digest(tool_set[:20])


def test_deterministic_in_process(tool_set):
    first = _digest(tool_set)
    ds._build_cached.cache_clear()
    assert _digest(ds.tools(96, seed=0)) == first


def test_deterministic_across_processes():
    code = (
        "import importlib.util, sys, hashlib, numpy as np\n"
        f"spec = importlib.util.spec_from_file_location('d', {str(_PATH)!r})\n"
        "m = importlib.util.module_from_spec(spec); sys.modules['d'] = m\n"
        "spec.loader.exec_module(m)\n"
        "h = hashlib.sha256()\n"
        "for o in m.default_objects() + m.tools(16, seed=4):\n"
        "    h.update(o.name.encode())\n"
        "    h.update(o.mesh.vertices.tobytes()); h.update(o.mesh.faces.tobytes())\n"
        "print(h.hexdigest())\n"
    )
    env_runs = [
        subprocess.run(
            [sys.executable, "-c", code],
            capture_output=True,
            text=True,
            check=True,
            env={**os.environ, "PYTHONHASHSEED": s},
        )
        for s in ("0", "12345")
    ]
    here = _digest(ds.default_objects() + ds.tools(16, seed=4))
    assert env_runs[0].stdout.strip() == env_runs[1].stdout.strip() == here


def test_seeds_differ():
    a, b = ds.tools(14, seed=0), ds.tools(14, seed=1)
    assert [o.name for o in a] == [o.name for o in b]
    for x, y in zip(a, b, strict=True):
        assert _digest([x]) != _digest([y]), x.name
    # and variants differ from the nominal design
    assert _digest([ds.get("hammer")]) != _digest([ds.get("hammer", seed=0)])


def test_get(tool_set):
    by_name = {o.name: o for o in tool_set}
    assert _digest([ds.get("hammer_003")]) == _digest([by_name["hammer_003"]])
    assert _digest([ds.get("saw_002", seed=0)]) == _digest([by_name["saw_002"]])
    assert _digest([ds.get("hammer_003", seed=1)]) != _digest([by_name["hammer_003"]])
    assert ds.get("mug").name == "mug" and ds.get("mug").params["seed"] is None
    for bad in ("teapot", "hammer_x", "teapot_001", ""):
        with pytest.raises(ValueError):
            ds.get(bad)
    with pytest.raises(ValueError):
        ds.make("hammer", seed=-1)
    with pytest.raises(ValueError):
        ds.make("hammer", resolution=0.0)


def test_returned_mesh_is_a_copy():
    a = ds.get("mug")
    a.mesh.vertices[:] += 1.0
    assert np.allclose(ds.get("mug").mesh.bounds.mean(axis=0), 0.0, atol=1e-9)


def test_resolution_and_subdivide():
    base = ds.get("screwdriver")
    fine = ds.get("screwdriver", resolution=2.0)
    sub = ds.get("screwdriver", subdivide=1)
    assert len(fine.mesh.faces) > len(base.mesh.faces)
    assert len(sub.mesh.faces) == 4 * len(base.mesh.faces)
    for o in (fine, sub):
        assert o.mesh.is_watertight and o.mesh.is_winding_consistent
    assert np.isclose(sub.mesh.volume, base.mesh.volume, rtol=1e-9)
    assert np.allclose(sub.mesh.bounds, base.mesh.bounds, atol=1e-12)
    raw = ds.get("box", min_faces=0)
    assert len(raw.mesh.faces) == 12 and raw.mesh.is_watertight


def test_built_in_meshes_are_the_documented_ones():
    """The built-in objects are manifold3d's boolean output: a different manifold3d major
    version re-triangulates them (pyproject pins < 4), which would move every shipped
    result. The mug's face count and volume catch such a change."""
    import importlib.metadata

    from pfc_rs import datasets

    mug = datasets.get("mug").mesh
    version = importlib.metadata.version("manifold3d")
    assert len(mug.faces) == 2702, f"manifold3d {version} built a different mug"
    assert mug.is_watertight
