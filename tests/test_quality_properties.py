"""Properties of epsilon (hypothesis), degenerate sets, bad input, and the exact cones."""

import numpy as np
import pfc_rs
import pytest
from conftest import ellipsoid_contacts
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

TOL = 1e-9


@st.composite
def grasps(draw):
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    k = draw(st.integers(2, 8))
    mu = draw(st.floats(0.2, 2.0))
    p, n, c, r = ellipsoid_contacts(rng, k)
    return pfc_rs.contact_wrenches(p, n, mu=mu, center=c, radius=r), rng


SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@SETTINGS
@given(grasps())
def test_permutation_invariant(g):
    w, rng = g
    e = pfc_rs.epsilon(w)
    assert abs(pfc_rs.epsilon(w[rng.permutation(len(w))]) - e) <= TOL


@SETTINGS
@given(grasps())
def test_orthogonal_transform_invariant(g):
    w, rng = g
    q, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    assert abs(pfc_rs.epsilon(w @ q.T) - pfc_rs.epsilon(w)) <= TOL


@SETTINGS
@given(grasps(), st.floats(0.01, 100.0))
def test_positive_scale_is_linear(g, s):
    w, _ = g
    assert abs(pfc_rs.epsilon(s * w) - s * pfc_rs.epsilon(w)) <= TOL * max(1.0, s)


@SETTINGS
@given(grasps())
def test_adding_a_point_never_lowers_epsilon(g):
    w, rng = g
    extra = rng.normal(size=(1, 6)) * rng.uniform(0.1, 3.0)
    assert pfc_rs.epsilon(np.vstack([w, extra])) >= pfc_rs.epsilon(w) - TOL


@SETTINGS
@given(grasps())
def test_adding_an_interior_point_changes_nothing(g):
    w, rng = g
    q = pfc_rs.grasp_quality(w)
    if q.status not in ("force_closure", "origin_outside"):
        return  # full-dimensional hulls only: the centroid is then interior
    t = rng.uniform(0.05, 0.95)
    inside = t * w[rng.integers(len(w))] + (1 - t) * w.mean(axis=0)
    assert abs(pfc_rs.epsilon(np.vstack([w, inside])) - q.epsilon) <= TOL


def W(points, normals, mu=1.0, radius=None):
    p = np.asarray(points, float)
    return pfc_rs.contact_wrenches(p, normals, mu=mu, radius=radius or float(np.linalg.norm(p, axis=1).max()))


AXES = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)


def test_degenerate_sets_have_documented_answers():
    # one contact: its disc lies at normal component 1, so the hull is 1 away and 3-D
    q = pfc_rs.grasp_quality(W([[0.05, 0, 0]], [[-1, 0, 0]]))
    assert q.status == "lower_dimensional" and q.epsilon == pytest.approx(-1.0, abs=1e-12)
    # two antipodal contacts: a 5-D hull through the origin (no torsion about their line)
    q = pfc_rs.grasp_quality(W([[0.05, 0, 0], [-0.05, 0, 0]], [[-1, 0, 0], [1, 0, 0]]))
    assert q.status == "lower_dimensional" and q.epsilon == 0.0 and not q.force_closure
    # zero friction: six axis contacts at the face centres of a cube push but cannot twist
    q = pfc_rs.grasp_quality(W(0.05 * AXES, -AXES, mu=0.0))
    assert q.status == "lower_dimensional" and q.epsilon == 0.0
    # collinear contacts with parallel normals: a lower-dimensional hull off the origin
    q = pfc_rs.grasp_quality(W([[0.01 * i, 0, 0] for i in range(1, 5)], [[0, 0, 1]] * 4))
    assert q.status == "lower_dimensional" and q.epsilon < 0
    # coplanar contacts (a ring in z = 0), duplicated contacts: force closure, exact
    from test_quality import qhull_epsilon

    a = np.linspace(0, 2 * np.pi, 7)[:-1]
    ring = np.c_[np.cos(a), np.sin(a), np.zeros(6)]
    w = W(0.05 * ring, -ring)
    assert pfc_rs.grasp_quality(w).epsilon == pytest.approx(qhull_epsilon(w), abs=1e-12)
    tri = W(
        [[0.05, 0, 0], [0.05, 0, 0], [-0.025, 0.0433, 0], [-0.025, -0.0433, 0]],
        [[-1, 0, 0], [-1, 0, 0], [0.5, -0.866, 0], [0.5, 0.866, 0]],
    )
    assert pfc_rs.grasp_quality(tri).epsilon == pytest.approx(qhull_epsilon(tri), abs=1e-12)
    # a face-on box grip: many coplanar wrenches on each face
    box = W(
        [[0.03, 0.01, 0.01], [0.03, -0.01, -0.01], [-0.03, 0.01, -0.01], [-0.03, -0.01, 0.01]],
        [[-1, 0, 0]] * 2 + [[1, 0, 0]] * 2,
    )
    assert pfc_rs.grasp_quality(box).epsilon == pytest.approx(qhull_epsilon(box), abs=1e-12)
    # empty
    q = pfc_rs.grasp_quality(np.zeros((0, 6)))
    assert q.status == "empty" and q.epsilon == -np.inf and not pfc_rs.fc(np.zeros((0, 6)))


def test_bad_input_raises_value_error():
    w = W(0.05 * AXES, -AXES)
    for bad in (np.full((4, 6), np.nan), np.r_[w, [[np.inf] * 6]]):
        with pytest.raises(ValueError, match="NaN or Inf"):
            pfc_rs.epsilon(bad)
    with pytest.raises(ValueError, match=r"shape \(n, 6\)"):
        pfc_rs.epsilon(np.zeros((4, 5)))
    with pytest.raises(ValueError, match=r"shape \(n, 6\)"):
        pfc_rs.fc(np.zeros((2, 3, 6)))
    with pytest.raises(ValueError, match="numeric"):
        pfc_rs.epsilon([["a"] * 6])
    with pytest.raises(ValueError, match="rows"):
        pfc_rs.contact_wrenches(np.zeros((2, 3)), np.ones((3, 3)), radius=1.0)
    with pytest.raises(ValueError, match="radius"):
        pfc_rs.contact_wrenches(np.zeros((2, 3)), np.ones((2, 3)))
    with pytest.raises(ValueError, match="zero normal"):
        pfc_rs.contact_wrenches(np.zeros((1, 3)), np.zeros((1, 3)), radius=1.0)
    with pytest.raises(ValueError, match="delta"):
        pfc_rs.fc(w, float("nan"))
    with pytest.raises(ValueError, match="delta"):
        pfc_rs.fc_batch([w], float("-inf"))
    with pytest.raises(TypeError):
        pfc_rs.fc(w, "0.001")
    assert pfc_rs.fc(w, np.float32(0.001)) == pfc_rs.fc(w, 0.001)
    # accepted and converted: float32, non-contiguous, lists
    e = pfc_rs.epsilon(w)
    assert pfc_rs.epsilon(w.astype(np.float32)) == pytest.approx(e, abs=1e-6)
    wide = np.zeros((len(w), 12))
    wide[:, ::2] = w
    assert pfc_rs.epsilon(wide[:, ::2]) == e
    assert pfc_rs.epsilon(w.tolist()) == e


def test_exact_cone_bounds_and_convergence():
    rng = np.random.default_rng(99)
    seen = 0
    for _ in range(60):
        p, n, c, r = ellipsoid_contacts(rng, int(rng.integers(3, 7)))
        mu = float(rng.uniform(0.3, 1.5))
        exact = pfc_rs.contact_quality(p, n, mu=mu, cone="exact", center=c, radius=r)
        lin = [pfc_rs.contact_quality(p, n, mu=mu, cone_edges=m, center=c, radius=r).epsilon for m in (8, 16, 32, 64)]
        if not exact.force_closure:
            continue
        seen += 1
        assert exact.upper - exact.lower <= 1e-9
        # inscribed polygons are nested (8 | 16 | 32 | 64), so epsilon grows toward the exact one
        assert all(a <= b + 1e-12 for a, b in zip(lin, lin[1:]))
        assert lin[-1] <= exact.epsilon + 1e-9
        # The m-gon is within mu (1 - cos(pi/m)) |G_t| of each disc (|G_t| <= 2 here, as every
        # contact lies within the torque radius), so the gap closes like 1 - cos(pi/m).
        for m, e in zip((8, 16, 32, 64), lin):
            assert exact.epsilon - e <= 2 * mu * (1 - np.cos(np.pi / m)) + 1e-9
        # Clarabel's exact-cone force-closure test agrees
        assert pfc_rs.exact_cone_fc(p, n, mu=mu, center=c, radius=r)["force_closure"]
    assert seen >= 20


def test_exact_cone_distance_matches_clarabel():
    rng = np.random.default_rng(4)
    seen = 0
    for _ in range(200):
        p, n, c, r = ellipsoid_contacts(rng, int(rng.integers(1, 4)))
        p[:, 0] = np.abs(p[:, 0])
        mu = float(rng.uniform(0.1, 0.6))
        q = pfc_rs.contact_quality(p, n, mu=mu, cone="exact", center=c, radius=r, max_iterations=4000)
        if q.force_closure:
            continue
        d = pfc_rs.exact_cone_distance(p, n, mu=mu, center=c, radius=r)
        assert -q.epsilon == pytest.approx(d["distance"], abs=1e-6)
        seen += 1
    assert seen >= 50
