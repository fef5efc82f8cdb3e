"""The Eigengrasp planner: seconds per object, state evaluations per second, and how the
best grasp's epsilon grows with the annealing budget.

    python benches/bench_planner.py [--objects mug hammer drill ...] [--seeds 0 1 2]
        [--budgets 70000 ...] [--json out.json]

Objects: built-in names, or the hard cases of ``bench_suite.py`` (``mallet_strips_37k``: the
mallet meshed as CAD exports mesh round parts, 400 full-length strips).

For each object and seed: one planning call with K = 5 at each budget (the run's last step;
every run starts at step 30,000, so 70,000 is GraspIt!'s default of 40,000 steps), single
threaded (one annealing run). Reported per budget: median seconds per object, states analysed
per second (legal or not), and the median over objects and seeds of the best final epsilon,
the 5th grasp's epsilon and the number of force-closure grasps found (of K = 5).
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np
from pfc_rs import _core, datasets
from pfc_rs.pipeline import GraspObject, Hand
from pfc_rs.planner import EigengraspOptions, plan

BUDGETS = (32_000, 35_000, 40_000, 50_000, 70_000)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", nargs="+", default=["mug", "hammer", "drill", "screwdriver", "wrench", "box"])
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1])
    ap.add_argument("--budgets", nargs="+", type=int, default=list(BUDGETS))
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    hand = Hand.barrett()
    hard = {}
    if set(args.objects) - set(datasets.KINDS):
        from bench_suite import hard_cases

        hard = hard_cases()

    def load(n: str) -> GraspObject:
        if n in hard:
            return GraspObject.from_mesh(hard[n], n)
        return GraspObject.from_mesh(datasets.get(n).mesh, n, up=datasets.get(n).up)

    objs = {n: load(n) for n in args.objects}
    rows = []
    for budget in args.budgets:
        secs, rates, best, fifth, found = [], [], [], [], []
        for _name, obj in objs.items():
            for seed in args.seeds:
                t = time.perf_counter()
                out = _core.plan_eigengrasp(hand._core, obj._core, budget, 1, seed)
                dt_core = time.perf_counter() - t
                gs = plan(hand, obj, 5, seed=seed, options=EigengraspOptions(max_steps=budget), quiet=True)
                secs.append(dt_core)
                rates.append(out["stats"]["evaluations"] / dt_core)
                eps = [g.planned_epsilon for g in gs]
                best.append(eps[0] if eps else float("nan"))
                fifth.append(eps[4] if len(eps) >= 5 else float("nan"))
                found.append(len(eps))
        rows.append(
            {
                "max_steps": budget,
                "steps": budget - _core.PLANNER_FIRST_STEP,
                "median_s_per_object": float(np.median(secs)),
                "max_s_per_object": float(np.max(secs)),
                "states_per_s": float(np.median(rates)),
                "median_best_epsilon": float(np.nanmedian(best)),
                "median_5th_epsilon": float(np.nanmedian(fifth)),
                "median_grasps_found": float(np.median(found)),
            }
        )
        r = rows[-1]
        print(
            f"steps {r['steps']:6d}: {r['median_s_per_object']:.2f} s/object (max {r['max_s_per_object']:.2f}), "
            f"{r['states_per_s']:.0f} states/s, best epsilon {r['median_best_epsilon']:.3f}, "
            f"5th {r['median_5th_epsilon']:.3f}, grasps {r['median_grasps_found']:.0f}/5",
            flush=True,
        )
    meta = {
        "date": time.strftime("%Y-%m-%d"),
        "machine": platform.platform(),
        "objects": args.objects,
        "seeds": args.seeds,
    }
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"meta": meta, "rows": rows}, f, indent=2)


if __name__ == "__main__":
    main()
