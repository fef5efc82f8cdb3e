"""Grid throughput vs mesh size, and peak RSS of streamed database runs.

    python benches/bench_grid.py [--poses-grid XY_HALF XY_STEP TH_HALF TH_STEP] [--skip-rss]

1. poses/s (fc and epsilon mode) of one Barrett grasp on a tool handle (superellipsoid,
   semi-axes 120 x 18 x 25 mm) tessellated to ~1k, ~10k and ~100k triangles;
2. peak RSS of a database run streamed to Parquet (``out_dir``) with 10 and 100 grasps on
   the ~100k-triangle handle, each in a fresh subprocess (ru_maxrss of the child).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np


def handle(nu: int, nv: int):
    """Vertices, faces of the handle (as in benches/pipeline.rs): 2 nu (nv - 1) triangles."""
    a, b, c = 0.12, 0.018, 0.025
    se = lambda t, e: np.sign(t) * np.abs(t) ** e  # noqa: E731
    v = [[-a, 0.0, 0.0]]
    for j in range(1, nv):
        th = np.pi * j / nv
        r = se(np.sin(th), 0.6)
        for i in range(nu):
            ph = 2 * np.pi * i / nu
            v.append([-a * se(np.cos(th), 0.8), b * r * se(np.cos(ph), 0.6), c * r * se(np.sin(ph), 0.6)])
    v.append([a, 0.0, 0.0])
    last = len(v) - 1
    idx = lambda j, i: 1 + (j - 1) * nu + i % nu  # noqa: E731
    f = []
    for i in range(nu):
        f.append([0, idx(1, i + 1), idx(1, i)])
        f.append([last, idx(nv - 1, i), idx(nv - 1, i + 1)])
    for j in range(1, nv - 1):
        for i in range(nu):
            f.append([idx(j, i), idx(j, i + 1), idx(j + 1, i + 1)])
            f.append([idx(j, i), idx(j + 1, i + 1), idx(j + 1, i)])
    return np.array(v), np.array(f, dtype=np.int64)


SIZES = {"1k": (32, 17), "10k": (100, 51), "100k": (316, 159)}
DOWN = [0.0, 1.0, 0.0, 0.0]


def grasp(k: int = 0, n: int = 1):
    from pfc_rs.graspdb import Grasp

    x = 0.01 if n == 1 else -0.08 + 0.16 * k / (n - 1)
    return Grasp.from_pose(
        grasp_id=str(k),
        position_m=[x, 0.0, 0.065],
        quaternion_wxyz=DOWN,
        dofs=[0.0, 0.3, 0.3, 0.3],
        contacts_m=[[x, 0.0, 0.025], [x + 0.025, -0.018, 0.0], [x - 0.025, -0.018, 0.0], [x, 0.018, 0.0]],
        contact_links=[0, 3, 6, 8],
    )


def throughput(model_args) -> None:
    from pfc_rs.grid import ErrorModel, evaluate, scene

    model = ErrorModel.grid(*model_args)
    print(f"poses/s, one grasp, {len(model)} poses, all cores:")
    for name, (nu, nv) in SIZES.items():
        v, f = handle(nu, nv)
        t0 = time.perf_counter()
        sc = scene("barrett", (v, f))
        build = time.perf_counter() - t0
        for mode in ("fc", "epsilon"):
            t = time.perf_counter()
            s = evaluate("barrett", sc, [grasp()], model, mode=mode, progress=False)
            dt = time.perf_counter() - t
            print(
                f"  {name:>5} ({len(f):6d} tris, BVH {build * 1e3:6.1f} ms) {mode:>7}: {dt:6.2f} s, "
                f"{len(model) / dt:7.0f} poses/s, P(fc) {s['p_fc'][0]:.3f}",
                flush=True,
            )


def rss_child(n_grasps: int, model_args, out_dir: str) -> None:
    import resource

    from pfc_rs.grid import ErrorModel, evaluate

    v, f = handle(*SIZES["100k"])
    model = ErrorModel.grid(*model_args)
    t = time.perf_counter()
    s = evaluate(
        "barrett", (v, f), [grasp(k, n_grasps) for k in range(n_grasps)], model, out_dir=out_dir, progress=False
    )
    dt = time.perf_counter() - t
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(
        json.dumps(
            {"grasps": n_grasps, "poses": len(model), "wall_s": dt, "peak_rss_mib": rss, "mean_pfc": s["p_fc"].mean()}
        )
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument(
        "--poses-grid",
        nargs=4,
        type=float,
        default=[10, 2, 20, 4],
        metavar=("XY_HALF", "XY_STEP", "TH_HALF", "TH_STEP"),
    )
    ap.add_argument("--rss-grid", nargs=4, type=float, default=[10, 5, 20, 10])
    ap.add_argument("--skip-rss", action="store_true")
    ap.add_argument("--skip-throughput", action="store_true")
    ap.add_argument("--_child", nargs=2)
    a = ap.parse_args()
    if a._child:
        return rss_child(int(a._child[0]), a.rss_grid, a._child[1])
    if not a.skip_throughput:
        throughput(a.poses_grid)
    if not a.skip_rss:
        print("peak RSS of streamed database runs (100k-triangle handle), fresh process each:")
        for n in (10, 100):
            with tempfile.TemporaryDirectory() as d:
                out = subprocess.run(
                    [
                        sys.executable,
                        __file__,
                        "--rss-grid",
                        *map(str, a.rss_grid),
                        "--_child",
                        str(n),
                        os.path.join(d, "run"),
                    ],
                    capture_output=True,
                    text=True,
                    check=True,
                )
                r = json.loads(out.stdout.strip().splitlines()[-1])
                print(
                    f"  {n:4d} grasps x {r['poses']} poses: {r['wall_s']:6.1f} s, peak RSS {r['peak_rss_mib']:7.1f} MiB, mean P(fc) {r['mean_pfc']:.3f}",
                    flush=True,
                )


if __name__ == "__main__":
    main()
