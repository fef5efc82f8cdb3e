"""Ray executor overhead against the in-process run, same machine, same database.

    python benches/bench_ray.py [--grasps 6] [--grid XY_HALF XY_STEP TH_HALF TH_STEP] [--reps 3]

A small database (Barrett grasps along the ~10k-triangle tool handle of bench_grid.py, each
grid >= 1 s of work for one core) is evaluated alternately in-process (rayon, all cores) and
on a local Ray cluster with the same CPUs (one task per grasp, one CPU each), ``--reps``
times; results are checked identical. Prints wall times (median), the overhead, cluster
start-up time, and simulations per second per core. Re-runs itself inside a loopback-only
network namespace (scripts/loopback_netns.sh, needs root) so Ray binds only 127.0.0.1.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--grasps", type=int, default=6)
    ap.add_argument(
        "--grid", nargs=4, type=float, default=[10, 1, 20, 5], metavar=("XY_HALF", "XY_STEP", "TH_HALF", "TH_STEP")
    )
    ap.add_argument("--reps", type=int, default=3)
    args = ap.parse_args()
    if os.environ.get("PFC_BENCH_NETNS") != "1":
        env = dict(os.environ, PFC_BENCH_NETNS="1")
        sys.exit(
            subprocess.run(
                ["bash", str(ROOT / "scripts" / "loopback_netns.sh"), sys.executable, *sys.argv], env=env
            ).returncode
        )

    import secrets

    os.environ.setdefault("RAY_AUTH_TOKEN", secrets.token_hex(32))
    os.environ["RAY_USAGE_STATS_ENABLED"] = "0"
    import ray
    from polars.testing import assert_frame_equal

    sys.path.insert(0, str(ROOT / "benches"))
    from bench_grid import SIZES, grasp, handle
    from pfc_rs.grid import ErrorModel, evaluate

    cpus = os.cpu_count() or 1
    v, f = handle(*SIZES["10k"])
    grasps = [grasp(k, args.grasps) for k in range(args.grasps)]
    model = ErrorModel.grid(*args.grid)
    n_sims = len(model) * len(grasps)

    t = time.perf_counter()
    ray.init(num_cpus=cpus, include_dashboard=False, logging_level="ERROR")
    startup_s = time.perf_counter() - t
    evaluate(
        "barrett", (v, f), grasps[:1], ErrorModel.grid(2, 2, 4, 4), executor="ray", progress=False
    )  # warm the workers

    local, on_ray, ref = [], [], None
    for _ in range(args.reps):
        t = time.perf_counter()
        a = evaluate("barrett", (v, f), grasps, model, progress=False)
        local.append(time.perf_counter() - t)
        t = time.perf_counter()
        b = evaluate("barrett", (v, f), grasps, model, executor="ray", cpus_per_task=1, progress=False)
        on_ray.append(time.perf_counter() - t)
        assert_frame_equal(a, b)
        ref = a
    ray.shutdown()
    lo, ra = statistics.median(local), statistics.median(on_ray)
    load = os.getloadavg()
    print(f"machine: {platform.machine()}, {cpus} cores, load average {load[0]:.2f}; {time.strftime('%Y-%m-%d %H:%M')}")
    print(
        f"database: {len(grasps)} grasps x {len(model)} poses = {n_sims} simulations, 10k-triangle handle, fc mode;"
        f" P(fc) {', '.join(f'{p:.3f}' for p in ref['p_fc'])}"
    )
    print(f"work per grasp: {lo * cpus / len(grasps):.2f} core-s")
    print(f"in-process (rayon, {cpus} threads): median {lo:.2f} s  runs {', '.join(f'{x:.2f}' for x in local)}")
    print(f"Ray ({cpus} CPUs, 1 per task):       median {ra:.2f} s  runs {', '.join(f'{x:.2f}' for x in on_ray)}")
    print(f"Ray overhead: {100 * (ra / lo - 1):+.1f} %  (cluster start-up, not included: {startup_s:.1f} s)")
    print(f"simulations per second per core: in-process {n_sims / lo / cpus:.0f}, Ray {n_sims / ra / cpus:.0f}")


if __name__ == "__main__":
    main()
