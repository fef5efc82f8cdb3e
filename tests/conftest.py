"""Shared generators of grasp-like contact sets (independent of the package's own code)."""

import numpy as np
import pytest


def tangents(n):
    """GraspIt!'s tangent rule, written out independently of the Rust core."""
    x = np.array([1.0, 0.0, 0.0])
    axis = np.array([0.0, 0.0, 1.0]) if abs(n @ x) > 1 - 1e-9 else x
    tx = np.cross(n, axis)
    tx /= np.linalg.norm(tx)
    ty = np.cross(n, tx)
    ty /= np.linalg.norm(ty)
    return tx, ty


def reference_wrenches(points, normals, mu, edges, center, radius):
    out = []
    for p, n in zip(points, normals):
        n = n / np.linalg.norm(n)
        tx, ty = tangents(n)
        for j in range(edges):
            a = 2 * np.pi * j / edges
            f = n + mu * (np.cos(a) * tx + np.sin(a) * ty)
            out.append(np.concatenate([f, np.cross(p - center, f) / radius]))
    return np.array(out).reshape(-1, 6)


def ellipsoid_contacts(rng, k):
    """k contacts on a random ellipsoid (metres), inward normals; centre 0, radius = max axis."""
    ax = rng.uniform(0.02, 0.1, 3)
    d = rng.normal(size=(k, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    p = d * ax
    g = p / ax**2
    n = -g / np.linalg.norm(g, axis=1)[:, None]
    return p, n, np.zeros(3), float(ax.max())


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
