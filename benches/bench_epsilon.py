"""pfc_rs.epsilon / pfc_rs.fc against scipy's qhull on the same wrench sets, in one run.

    .venv/bin/python benches/bench_epsilon.py [--sets 200] [--sim OBJECT ...]

Sets: Barrett-like grasps (3, 6, 8, 12 contacts on random ellipsoids, 8 cone edges,
mu = 2.0), force-closure ones only, so every method solves to the end. ``--sim``: also one
family per named object (``pfc_rs.datasets`` kinds, or ``torus_9k`` / ``mallet_19k`` /
``thin_plate`` of ``bench_suite.py``) drawn from the simulations themselves: the sampling
planner's power grasp simulated at poses of the paper's error ranges, and from each
simulation's contacts a random subset of 3, 6, 8, 12 or 16 contacts (24-128 wrenches) whose
set is force closure. Prints a Markdown table of median microseconds per set, as called
from Python, and the smallest and median speed-up at 48 wrenches over the families.
``--export FILE`` also writes every set to FILE (one line per set: family, wrench count, then
the 6 m numbers row by row) for ``cargo run --release --example profile_epsilon -- FILE``.
"""

import argparse
import platform
import time

import numpy as np
import pfc_rs
from scipy.spatial import ConvexHull


def sets_with(contacts, n, rng):
    out = []
    while len(out) < n:
        ax = rng.uniform(0.02, 0.1, 3)
        d = rng.normal(size=(contacts, 3))
        d /= np.linalg.norm(d, axis=1)[:, None]
        p = d * ax
        g = p / ax**2
        w = pfc_rs.contact_wrenches(p, -g / np.linalg.norm(g, axis=1)[:, None], mu=2.0, radius=float(ax.max()))
        if pfc_rs.epsilon(w) > 1e-6:
            out.append(w)
    return out


def sim_sets(name, contacts, n, rng, cache={}):  # noqa: B006 - a memo shared across calls
    """Force-closure wrench sets of `contacts` contacts drawn from simulations of `name`."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import bench_suite as bs
    from pfc_rs import _core, datasets
    from pfc_rs.pipeline import GraspObject, Hand
    from pfc_rs.planner import PlannerOptions, plan

    if name not in cache:
        hard = bs.hard_cases()
        mesh, up = (hard[name], [0, 0, 1]) if name in hard else (datasets.get(name).mesh, datasets.get(name).up)
        obj = GraspObject.from_mesh(mesh, name, up=up)
        hand = Hand.barrett()
        g = plan(hand, obj, 1, seed=0, method="sampling", options=PlannerOptions(), quiet=True)[0]
        lim = np.array([0.01, 0.01, np.radians(20.0)])
        found = []
        for p in np.random.default_rng(7).uniform(-1, 1, size=(200, 3)) * lim:
            r = _core.simulate(
                hand._core,
                obj._core,
                g.to_core(),
                tuple(p),
                up=[float(u) for u in obj.up],
                options={"compute_quality": False},
            )
            c = r["contacts"]
            if len(c["points"]):
                found.append((np.asarray(c["points"]), np.asarray(c["normals"])))
        cache[name] = (found, obj._core.cog, obj._core.max_radius_m)
    found, cog, radius = cache[name]
    out, tries = [], 0
    pool = [f for f in found if len(f[0]) >= contacts]
    while pool and len(out) < n and tries < 50 * n:
        tries += 1
        pts, nrm = pool[rng.integers(len(pool))]
        k = rng.choice(len(pts), contacts, replace=False)
        w = pfc_rs.contact_wrenches(pts[k], nrm[k], mu=2.0, center=cog, radius=float(radius))
        if pfc_rs.epsilon(w) > 1e-6 and qhull_ok(w):
            out.append(w)
    return out


def qhull_ok(w) -> bool:
    """scipy's qhull refuses some nearly degenerate simulation sets (e.g. coplanar contacts:
    "wide merge error"); those are left out of the comparison (and counted)."""
    try:
        ConvexHull(w)
        return True
    except Exception:
        qhull_ok.refused += 1
        return False


qhull_ok.refused = 0


def median_us(fn, sets, repeat=3):
    best = []
    for w in sets:
        ts = []
        for _ in range(repeat):
            t = time.perf_counter()
            fn(w)
            ts.append(time.perf_counter() - t)
        best.append(min(ts))
    return float(np.median(best) * 1e6)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sets", type=int, default=200)
    ap.add_argument("--sim", nargs="*", default=[])
    ap.add_argument("--export", default=None, help="also write every set to this file")
    args = ap.parse_args()
    export = open(args.export, "w") if args.export else None
    rng = np.random.default_rng(2012)
    print(
        f"machine: {platform.processor() or platform.machine()}, {platform.python_version()}, pfc_rs {pfc_rs.__version__}"
    )
    print(
        "| family | wrenches | sets | qhull (scipy) us | pfc_rs.epsilon us | speed-up | pfc_rs.fc us | epsilon / fc | max abs diff |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    at48 = []
    families = [("ellipsoids", None, (3, 6, 8, 12))] + [(f"sim: {n}", n, (3, 6, 8, 12, 16)) for n in args.sim]
    for fam, name, counts in families:
        for contacts in counts:
            sets = sets_with(contacts, args.sets, rng) if name is None else sim_sets(name, contacts, args.sets, rng)
            if not sets:
                print(f"| {fam} | {contacts * 8} | 0 | - | - | - | - | - | - |")
                continue
            if export:
                for w in sets:
                    export.write(f"{fam.replace('sim: ', '').replace(' ', '_')} {len(w)} ")
                    export.write(" ".join(repr(float(x)) for x in np.asarray(w).ravel()) + "\n")
            q = median_us(lambda w: -ConvexHull(w).equations[:, -1].max(), sets)
            e = median_us(pfc_rs.epsilon, sets)
            f = median_us(pfc_rs.fc, sets)
            diff = max(abs(pfc_rs.epsilon(w) + ConvexHull(w).equations[:, -1].max()) for w in sets)
            print(
                f"| {fam} | {contacts * 8} | {len(sets)} | {q:.0f} | {e:.1f} | {q / e:.0f}x | {f:.1f} | {e / f:.1f}x | {diff:.1e} |",
                flush=True,
            )
            if contacts == 6:
                at48.append(q / e)
    print(f"sets refused by qhull (left out): {qhull_ok.refused}")
    print(f"48 wrenches: smallest speed-up {min(at48):.0f}x, median {np.median(at48):.0f}x over {len(at48)} families")


if __name__ == "__main__":
    main()
