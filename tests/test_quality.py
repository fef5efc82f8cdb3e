"""Exact epsilon against independent references: scipy's qhull (force closure) and a
Clarabel second-order-cone program (distance when not force closure)."""

import os
import subprocess
import sys

import numpy as np
import pfc_rs
import pytest
from conftest import ellipsoid_contacts, reference_wrenches
from scipy.spatial import ConvexHull, QhullError


def qhull_epsilon(w):
    """min over facets of -offset, or None when qhull finds no full-dimensional hull."""
    try:
        h = ConvexHull(w)
    except (QhullError, ValueError):
        return None
    return float(-h.equations[:, -1].max())


def random_set(rng):
    k = int(rng.integers(2, 11))
    mu = float(rng.uniform(0.2, 2.0))
    p, n, c, r = ellipsoid_contacts(rng, k)
    return pfc_rs.contact_wrenches(p, n, mu=mu, center=c, radius=r)


def test_contact_wrenches_match_graspit_formula(rng):
    for _ in range(50):
        k = int(rng.integers(1, 8))
        p, n, c, r = ellipsoid_contacts(rng, k)
        n = n * rng.uniform(0.5, 2.0, (k, 1))  # renormalised by the API
        mu = float(rng.uniform(0, 2))
        edges = int(rng.integers(3, 17))
        got = pfc_rs.contact_wrenches(p, n, mu=mu, cone_edges=edges, center=c, radius=r)
        want = reference_wrenches(p, n, mu, edges, c, r)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-14)
    # the axis-parallel normal takes GraspIt!'s fallback tangent
    w = pfc_rs.contact_wrenches([[0, 0, 0]], [[1, 0, 0]], mu=1.0, cone_edges=4, radius=1.0)
    np.testing.assert_allclose(w[0, :3], [1.0, -1.0, 0.0], atol=1e-15)


def test_epsilon_matches_qhull_on_2000_force_closure_sets():
    rng = np.random.default_rng(2012)
    n_fc, worst, tried = 0, 0.0, 0
    while n_fc < 2000:
        tried += 1
        assert tried < 5000
        w = random_set(rng)
        ref = qhull_epsilon(w)
        if ref is None or ref <= 1e-9:
            continue
        q = pfc_rs.grasp_quality(w)
        assert q.force_closure and q.status == "force_closure"
        err = abs(q.epsilon - ref)
        worst = max(worst, err)
        assert err <= 1e-9, (ref, q)
        # the certificate: max_i n.w_i equals epsilon, and the bracket holds it
        assert abs((w @ q.normal).max() - q.epsilon) <= 1e-12
        assert q.lower - 1e-12 <= ref <= q.upper + 1e-12
        n_fc += 1
    print(f"worst |epsilon - qhull| over {n_fc} sets: {worst:.2e}")


def test_not_force_closure_sign_and_distance_match_clarabel():
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(3000):
        k = int(rng.integers(1, 5))
        p, n, c, r = ellipsoid_contacts(rng, k)
        # contacts on one side of the object rarely close: bias them
        p[:, 0] = np.abs(p[:, 0])
        mu = float(rng.uniform(0.1, 0.8))
        w = pfc_rs.contact_wrenches(p, n, mu=mu, center=c, radius=r)
        ref = qhull_epsilon(w)
        if ref is not None and ref > 1e-9:
            continue
        q = pfc_rs.grasp_quality(w)
        assert not q.force_closure
        assert q.epsilon <= 0
        d = pfc_rs.conic_distance(w)
        assert d["status"] in ("solved", "almost_solved")
        assert d["lower_bound"] - 1e-9 <= -q.epsilon <= d["distance"] + 1e-9, (q, d)
        if q.epsilon < 0:
            # the certificate direction separates the origin from the hull
            assert abs((w @ q.normal).max() - q.epsilon) <= 1e-9
        checked += 1
        if checked >= 300:
            break
    assert checked >= 300


def _assert_outside(w):
    """qhull puts the origin outside w: epsilon is minus Clarabel's distance and neither
    test says force closure."""
    q = pfc_rs.grasp_quality(w)
    assert not q.force_closure and q.epsilon < 0, q
    assert not pfc_rs.fc(w) and not pfc_rs.fc(w, 0.0)
    c = pfc_rs.conic_distance(w)
    assert c["status"] in ("solved", "almost_solved")
    assert c["lower_bound"] - 1e-9 <= -q.epsilon <= c["distance"] + 1e-9, (q, c)


def test_origin_outside_sets_are_not_force_closure():
    """Sets whose origin is outside the hull, where the search's upper bound turns negative
    (RELIABILITY.md, finding 20). First two lattice grasps whose cones only just fail to span
    the forces (force closure, epsilon 0.0212 and 0.0124, before the fix), then force-closure
    sets moved off the origin by 0.25-4x their epsilon."""
    corner = [-(3**-0.5)] * 3
    p = [[0.05, -0.05, -0.05]] + [[-0.05, -0.05, -0.05]] * 5 + [[-0.05, 0.05, -0.05]]
    n = [corner, [-0.6481350123004975, -0.3998024658008849, -0.6481350123004975]]
    n += [corner] * 4 + [[-0.5042506548882499, -0.2059332871789948, -0.8386434035252556]]
    lattice = [
        (p, n, 2.0, 1.0),
        (
            [[-0.05, 0.05, 0.0], [0.0, 0.05, 0.0], [-0.05, -0.05, 0.0]],
            [
                [-0.8308199869699842, -0.5238200908203559, -0.18801771646350102],
                [0.0, -1.0, 0.0],
                [-0.9070963420783458, -0.41802527668343764, -0.04930612783235259],
            ],
            0.2,
            1.0,
        ),
    ]
    for p, n, mu, radius in lattice:
        w = pfc_rs.contact_wrenches(p, n, mu=mu, center=[0, 0, 0], radius=radius)
        assert qhull_epsilon(w) < -1e-9
        _assert_outside(w)
    rng = np.random.default_rng(20)
    checked = 0
    while checked < 100:
        w = random_set(rng)
        ref = qhull_epsilon(w)
        if ref is None or ref <= 1e-6:
            continue
        d = rng.normal(size=6)
        w = w + rng.uniform(0.25, 4.0) * ref * d / np.linalg.norm(d)
        ref = qhull_epsilon(w)
        if ref is not None and ref < -1e-9:
            _assert_outside(w)
            checked += 1


def test_graspit_convention():
    rng = np.random.default_rng(3)
    for _ in range(200):
        w = random_set(rng)
        q = pfc_rs.grasp_quality(w)
        g = pfc_rs.epsilon(w, convention="graspit")
        assert g == (q.epsilon if q.force_closure else -1.0)
    with pytest.raises(ValueError, match="convention"):
        pfc_rs.epsilon(w, convention="qhull")


def test_fc_agrees_with_epsilon_and_delta():
    rng = np.random.default_rng(11)
    for _ in range(1500):
        w = random_set(rng)
        e = pfc_rs.epsilon(w)
        for delta in (pfc_rs.FC_DELTA, float(rng.uniform(-0.2, 0.5))):
            if abs(e - delta) < 1e-9:
                continue
            assert pfc_rs.fc(w, delta) == (e > delta), (e, delta)


def test_batch_equals_singles_and_is_thread_count_independent():
    rng = np.random.default_rng(5)
    sets = [random_set(rng) for _ in range(300)]
    eps = pfc_rs.epsilon_batch(sets)
    assert eps.tolist() == [pfc_rs.epsilon(w) for w in sets]
    assert pfc_rs.fc_batch(sets).tolist() == [pfc_rs.fc(w) for w in sets]
    code = (
        "import numpy as np, pfc_rs, sys;"
        "sets=[np.load(sys.argv[1])[i] for i in range(300)];"
        "print(pfc_rs.epsilon_batch(sets).tobytes().hex())"
    )
    padded = np.zeros((300, 80, 6))
    # pad with copies of the first row: a repeated point changes neither hull nor epsilon
    for i, w in enumerate(sets):
        padded[i, : len(w)] = w
        padded[i, len(w) :] = w[0]
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "sets.npy")
        np.save(path, padded)
        outs = []
        for threads in ("1", "2"):
            env = dict(os.environ, RAYON_NUM_THREADS=threads)
            r = subprocess.run([sys.executable, "-c", code, path], env=env, capture_output=True, text=True, check=True)
            outs.append(r.stdout)
    assert outs[0] == outs[1]
    np.testing.assert_allclose(np.frombuffer(bytes.fromhex(outs[0].strip())), eps, rtol=0, atol=1e-12)


def test_box_face_contacts_massively_coplanar():
    """Contacts on the faces of a box: parallel normals, coplanar points, repeated contacts,
    zero friction. Every force-closure set matches qhull; every other one Clarabel."""
    rng = np.random.default_rng(1)
    half = np.array([0.03, 0.02, 0.05])
    n_fc = n_out = 0
    for _ in range(600):
        k = int(rng.integers(2, 9))
        face = rng.integers(0, 6, k)
        p = rng.uniform(-1, 1, (k, 3)) * half
        if rng.random() < 0.5:
            p = np.round(p * 100) / 100  # grid-snapped: exact coincidences
        ax, sg = face // 2, np.where(face % 2 == 0, 1.0, -1.0)
        p[np.arange(k), ax] = sg * half[ax]
        nrm = np.zeros((k, 3))
        nrm[np.arange(k), ax] = -sg
        if rng.random() < 0.3:
            p, nrm = np.vstack([p, p[:1]]), np.vstack([nrm, nrm[:1]])
        mu = float(rng.choice([0.0, 0.2, 0.5, 1.0, 2.0]))
        w = pfc_rs.contact_wrenches(p, nrm, mu=mu, radius=float(np.linalg.norm(half)))
        q = pfc_rs.grasp_quality(w)
        ref = qhull_epsilon(w)
        if ref is not None and ref > 1e-9:
            assert q.force_closure and abs(q.epsilon - ref) <= 1e-9, (ref, q)
            n_fc += 1
        else:
            assert not q.force_closure
            if q.status == "origin_outside" and n_out < 150:
                d = pfc_rs.conic_distance(w)
                assert d["lower_bound"] - 1e-9 <= -q.epsilon <= d["distance"] + 1e-9
                n_out += 1
    assert n_fc > 150 and n_out > 50


def test_near_spherical_simulation_like_sets_match_qhull():
    """Contacts on a sphere with normals through its centre, the object's centre as torque
    origin (what a simulated grasp of a ball gives): the hull has many facets at nearly the
    same distance, the expanding polytope's hardest case (it builds most of the hull). Also
    slightly perturbed normals (a tessellated sphere) and 3-12 contacts (24-96 wrenches)."""
    rng = np.random.default_rng(14)
    radius = 0.04
    n_fc, worst = 0, 0.0
    for i in range(150):
        k = int(rng.integers(3, 13))
        d = rng.normal(size=(k, 3))
        d /= np.linalg.norm(d, axis=1)[:, None]
        p = radius * d
        nrm = -d
        if i % 2:
            nrm = nrm + rng.normal(scale=0.02, size=(k, 3))
        w = pfc_rs.contact_wrenches(p, nrm, mu=2.0, center=[0.0, 0.0, 0.0], radius=radius)
        ref = qhull_epsilon(w)
        q = pfc_rs.grasp_quality(w)
        if ref is None or ref <= 1e-9:
            assert not (q.force_closure and q.epsilon > 1e-9), (ref, q)
            continue
        assert q.force_closure, (ref, q)
        worst = max(worst, abs(q.epsilon - ref))
        assert abs(q.epsilon - ref) <= 1e-9, (ref, q)
        assert abs((w @ q.normal).max() - q.epsilon) <= 1e-12
        assert pfc_rs.fc(w) == (ref > pfc_rs.FC_DELTA)
        n_fc += 1
    assert n_fc > 100, n_fc
    print(f"worst |epsilon - qhull| over {n_fc} near-spherical sets: {worst:.2e}")
