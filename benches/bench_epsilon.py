"""pfc_rs.epsilon / pfc_rs.fc against scipy's qhull on the same wrench sets, in one run.

    .venv/bin/python benches/bench_epsilon.py [--sets 200]

Sets: Barrett-like grasps (3, 6, 8, 12 contacts on random ellipsoids, 8 cone edges,
mu = 2.0), force-closure ones only, so every method solves to the end. Prints a Markdown
table of median microseconds per set, as called from Python.
"""

import argparse
import platform
import time

import numpy as np
from scipy.spatial import ConvexHull

import pfc_rs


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
    args = ap.parse_args()
    rng = np.random.default_rng(2012)
    print(f"machine: {platform.processor() or platform.machine()}, {platform.python_version()}, pfc_rs {pfc_rs.__version__}")
    print("| wrenches | qhull (scipy) us | pfc_rs.epsilon us | speed-up | pfc_rs.fc us | epsilon / fc | max abs diff |")
    print("|---:|---:|---:|---:|---:|---:|---:|")
    for contacts in (3, 6, 8, 12):
        sets = sets_with(contacts, args.sets, rng)
        q = median_us(lambda w: -ConvexHull(w).equations[:, -1].max(), sets)
        e = median_us(pfc_rs.epsilon, sets)
        f = median_us(pfc_rs.fc, sets)
        diff = max(abs(pfc_rs.epsilon(w) + ConvexHull(w).equations[:, -1].max()) for w in sets)
        print(f"| {contacts * 8} | {q:.0f} | {e:.1f} | {q / e:.0f}x | {f:.1f} | {e / f:.1f}x | {diff:.1e} |")


if __name__ == "__main__":
    main()
