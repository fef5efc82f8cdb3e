"""Fuzzing the Python layer (issue 11): hypothesis strategies for wrench sets, contacts,
meshes, grasp records (JSON, Parquet, GraspIt! world files, CGDB CSV, with mutated text)
and error models. Properties: no exception other than the documented ones (ValueError,
TypeError, FileNotFoundError), finite results where finite ones are documented, and epsilon
equal to scipy's qhull where the set is full-dimensional. The Rust side is fuzzed with
cargo fuzz (fuzz/, RELIABILITY.md). Examples are bounded so the file runs in seconds.
"""

import math
from pathlib import Path

import numpy as np
import pfc_rs
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from pfc_rs import _core, graspdb, graspit_io
from scipy.spatial import ConvexHull, QhullError

DATA = Path(__file__).parent / "data"
DOCUMENTED = (ValueError, TypeError, FileNotFoundError)
FAST = settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture]
)

# Floats as callers pass them: ordinary, lattice, tiny, huge, and the specials.
any_float = st.one_of(
    st.floats(-1.0, 1.0),
    st.integers(-2, 2).map(float),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 5e-324, 1e-300, 1e300, -1e300, math.nan, math.inf]),
)


@st.composite
def wrench_sets(draw, specials=True):
    kind = draw(
        st.sampled_from(["lattice", "random", "low_rank", "raw"] if specials else ["lattice", "random", "low_rank"])
    )
    n = draw(st.integers(0, 40))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    if kind == "lattice":
        w = rng.integers(-2, 3, size=(n, 6)).astype(float)
    elif kind == "random":
        w = rng.normal(size=(n, 6))
    elif kind == "low_rank":
        d = draw(st.integers(1, 5))
        w = rng.normal(size=(n, d)) @ rng.normal(size=(d, 6))
    else:
        w = np.array(draw(st.lists(any_float, min_size=6 * n, max_size=6 * n)), dtype=float).reshape(n, 6)
    with np.errstate(over="ignore", invalid="ignore"):
        return w * 2.0 ** draw(st.integers(-60, 60))


@FAST
@given(wrench_sets())
def test_epsilon_is_finite_or_a_documented_error(w):
    try:
        q = pfc_rs.grasp_quality(w)
    except DOCUMENTED:
        return
    if len(w) == 0:
        assert q.epsilon == -math.inf
        return
    assert np.all(np.isfinite(w)), "a non-finite set was accepted"
    assert math.isfinite(q.epsilon) and math.isfinite(q.lower) and math.isfinite(q.upper)
    assert q.lower <= q.epsilon + 1e-9 * np.abs(w).max() <= q.upper + 2e-9 * np.abs(w).max()
    assert pfc_rs.fc(w) == (q.epsilon > pfc_rs.FC_DELTA) or abs(q.epsilon - pfc_rs.FC_DELTA) < 1e-9 * np.abs(w).max()


def _qhull_epsilon(w):
    hull = ConvexHull(w)
    return float(np.min(-hull.equations[:, -1]))


@settings(max_examples=80, deadline=None)
@given(wrench_sets(specials=False))
def test_epsilon_agrees_with_scipy_qhull_where_full_dimensional(w):
    assume(len(w) >= 7)
    scale = np.linalg.norm(w, axis=1).max()
    try:
        ref = _qhull_epsilon(w)
    except (QhullError, ValueError):
        return  # lower dimensional: qhull has no answer to compare
    q = pfc_rs.grasp_quality(w)
    if ref > 1e-6 * scale:
        assert q.force_closure
        assert abs(q.epsilon - ref) <= 1e-8 * scale, (q.epsilon, ref)
    elif ref < -1e-6 * scale:
        assert not q.force_closure


@FAST
@given(st.integers(0, 6), st.data())
def test_contact_wrenches_finite_or_value_error(n, data):
    pts = np.array(data.draw(st.lists(any_float, min_size=3 * n, max_size=3 * n)), dtype=float).reshape(n, 3)
    nrm = np.array(data.draw(st.lists(any_float, min_size=3 * n, max_size=3 * n)), dtype=float).reshape(n, 3)
    mu = data.draw(st.one_of(any_float, st.floats(0, 3)))
    edges = data.draw(st.one_of(st.integers(-2, 2000), st.sampled_from([1, 4, 8])))
    radius = data.draw(st.one_of(any_float, st.floats(1e-3, 1.0)))
    try:
        w = pfc_rs.contact_wrenches(pts, nrm, mu=mu, cone_edges=edges, center=np.zeros(3), radius=radius)
    except DOCUMENTED:
        return
    assert w.shape == (n * edges, 6)
    assert np.all(np.isfinite(w)), "finite input gave non-finite wrenches"


def test_contact_wrenches_huge_normal_is_normalised():
    # Found by cargo fuzz: normals with |n|^2 overflowing became zero vectors, then NaN wrenches.
    w = pfc_rs.contact_wrenches(np.array([[0.05, 0.0, 0.0]]), np.array([[-1e200, 1e180, 0.0]]), radius=0.05)
    assert np.all(np.isfinite(w))


@st.composite
def meshes(draw):
    kind = draw(st.sampled_from(["box", "soup", "flat", "raw"]))
    s = 10.0 ** draw(st.integers(-6, 3))
    if kind in ("box", "flat"):
        import trimesh

        ext = [s, s, s * (1e-7 if kind == "flat" else 1.0)]
        m = trimesh.creation.box(extents=ext)
        v, f = np.asarray(m.vertices, float), np.asarray(m.faces, np.int64)
        drop = draw(st.integers(0, 3))
        return v, f[drop:]
    n = draw(st.integers(0, 12))
    if kind == "soup":
        v = np.random.default_rng(draw(st.integers(0, 2**16))).normal(size=(n, 3)) * s
    else:
        v = np.array(draw(st.lists(any_float, min_size=3 * n, max_size=3 * n)), dtype=float).reshape(n, 3)
    m = draw(st.integers(0, 12))
    f = np.array(draw(st.lists(st.integers(-1, n + 1), min_size=3 * m, max_size=3 * m)), dtype=np.int64).reshape(m, 3)
    return v, f


@FAST
@given(meshes(), st.one_of(st.none(), any_float), st.one_of(st.none(), any_float))
def test_object_mesh_valid_or_value_error(mesh, merge, radius):
    v, f = mesh
    try:
        o = _core.Object(v, f, merge, None, radius)
    except DOCUMENTED:
        return
    assert math.isfinite(o.max_radius_m) and o.max_radius_m > 0
    assert np.all(np.isfinite(o.cog))


# ---------------------------------------------------------------------------
# grasp records and their file formats


def _valid_grasp(draw):
    q = np.array(draw(st.lists(st.floats(-1, 1), min_size=4, max_size=4)))
    assume(np.linalg.norm(q) > 0.1)
    q = q / np.linalg.norm(q)
    return graspdb.Grasp(
        grasp_id=draw(st.text(min_size=1, max_size=8)),
        object_id=draw(st.text(min_size=1, max_size=8)),
        hand="barrett",
        pregrasp_position_m=tuple(draw(st.lists(st.floats(-1, 1), min_size=3, max_size=3))),
        pregrasp_quaternion_wxyz=tuple(q),
        pregrasp_dofs=(draw(st.floats(0, math.pi)), 0.0, 0.0, 0.0),
        planned_epsilon=draw(st.one_of(st.none(), st.floats(-1, 1))),
    )


@st.composite
def grasps(draw):
    return _valid_grasp(draw)


@FAST
@given(grasps())
def test_grasp_json_round_trip(g):
    assert graspdb.grasp_from_json(graspdb.grasp_to_json(g)) == g


def _mutate(text: str, data) -> str:
    """Delete, duplicate, replace or insert a few characters (or whole tokens)."""
    for _ in range(data.draw(st.integers(1, 4))):
        if not text:
            break
        i = data.draw(st.integers(0, len(text) - 1))
        j = min(len(text), i + data.draw(st.integers(0, 12)))
        op = data.draw(st.sampled_from(["del", "dup", "rep", "ins"]))
        ins = data.draw(
            st.sampled_from(["", "nan", "-inf", "1e400", "-", "{", "}", ",", '"', "<", ">", "0", "1e-320", "\x00", "é"])
        )
        if op == "del":
            text = text[:i] + text[j:]
        elif op == "dup":
            text = text[:j] + text[i:j] + text[j:]
        elif op == "rep":
            text = text[:i] + ins + text[j:]
        else:
            text = text[:i] + ins + text[i:]
    return text


@FAST
@given(grasps(), st.data())
def test_grasp_json_mutated_is_a_grasp_or_value_error(g, data):
    text = _mutate(graspdb.grasp_to_json(g), data)
    try:
        g2 = graspdb.grasp_from_json(text)
    except DOCUMENTED:
        return
    assert isinstance(g2, graspdb.Grasp)
    assert all(math.isfinite(x) for x in g2.pregrasp_position_m + g2.pregrasp_quaternion_wxyz + g2.pregrasp_dofs)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(grasps(), min_size=1, max_size=4, unique_by=lambda g: g.grasp_id), st.data())
def test_parquet_round_trip_and_corruption(tmp_path, gs, data):
    p = tmp_path / "db.parquet"
    graspdb.write_database(p, gs)
    assert graspdb.read_database(p) == gs
    raw = bytearray(p.read_bytes())
    for _ in range(data.draw(st.integers(1, 8))):
        raw[data.draw(st.integers(0, len(raw) - 1))] = data.draw(st.integers(0, 255))
    cut = data.draw(st.integers(0, len(raw)))
    q = tmp_path / "bad.parquet"
    q.write_bytes(bytes(raw[: cut if data.draw(st.booleans()) else len(raw)]))
    try:
        out = graspdb.read_database(q)
    except DOCUMENTED:
        return
    assert all(isinstance(x, graspdb.Grasp) for x in out)


WORLD_FILES = sorted((DATA / "graspit").glob("*.xml"))


@FAST
@given(st.sampled_from(WORLD_FILES), st.data())
def test_graspit_world_mutated_is_a_grasp_or_value_error(tmp_path, src, data):
    p = tmp_path / "w.xml"
    p.write_text(_mutate(src.read_text(), data), encoding="utf-8")
    try:
        g = graspit_io.read_world(p, allow_other_hands=data.draw(st.booleans()))
    except DOCUMENTED:
        return
    assert isinstance(g, graspdb.Grasp)
    assert all(math.isfinite(x) for x in g.pregrasp_position_m + g.pregrasp_quaternion_wxyz + g.pregrasp_dofs)


@FAST
@given(st.data())
def test_cgdb_csv_mutated_is_grasps_or_value_error(tmp_path, data):
    src = (DATA / "cgdb" / "barrett_records.csv").read_text()
    p = tmp_path / "c.csv"
    p.write_text(_mutate(src, data), encoding="utf-8")
    try:
        out = graspit_io.read_cgdb_csv(p)
    except DOCUMENTED:
        return
    for g in out:
        assert all(math.isfinite(x) for x in g.pregrasp_position_m + g.pregrasp_quaternion_wxyz + g.pregrasp_dofs)


def test_missing_files_are_documented_errors(tmp_path):
    for read in (graspdb.read_database, graspit_io.read_world, graspit_io.read_cgdb_csv):
        with pytest.raises(DOCUMENTED):
            read(tmp_path / "nope")


# ---------------------------------------------------------------------------
# error models

axis = st.tuples(any_float, any_float, any_float)


@FAST
@given(axis, axis, axis, st.sampled_from(["grid", "uniform", "gaussian"]), st.integers(-5, 10**9), any_float)
def test_error_model_len_or_value_error(x, y, t, sampling, n, sigma):
    m = pfc_rs.ErrorModel(x_mm=x, y_mm=y, theta_deg=t, sampling=sampling, n=n, sigma_xy_mm=sigma)
    try:
        k = len(m)
    except DOCUMENTED + (OverflowError,):
        return
    assert 1 <= k <= _core.MAX_POSES
    if k <= 5000:
        poses = m.poses()
        assert len(poses) == k
        assert np.all(np.isfinite(poses.to_numpy()))


def test_error_model_huge_axis_is_refused():
    # Found by cargo fuzz: the lattice length overflowed i64 (a panic in debug builds, a
    # wrapped count in release) for ranges of more than 2^63 steps.
    with pytest.raises(ValueError):
        len(pfc_rs.ErrorModel(x_mm=(-1e300, 1e300, 1e-300)))
