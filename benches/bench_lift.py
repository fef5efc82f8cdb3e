"""The MuJoCo lift test: trials per second per core on typical objects, and an estimate for
the paper-scale lift study (96 objects x 2 grasps x 10 trials).

    python benches/bench_lift.py [--objects drill mug hammer] [--grasps 2] [--trials 5] [--json out.json]

For each object: ``--grasps`` grasps planned on the table (the Eigengrasp planner with
``support_plane=True``, ``--planner-runs`` runs; top-down grasps over the object's centre at
rolls 0, 90, 45 deg, palm 3 cm above its top, fill in when it finds fewer), then
``--trials`` pose errors per grasp, one process (single core). Reported: CoACD time (first
decomposition, not cached: a temporary cache), convex parts, scene build time, per trial
wall time, simulated time, steps per second, contacts at the end, successes; and the
study estimate ``96 x 2 x 10 x median trial time / cores``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import tempfile
import time

import numpy as np
from pfc_rs import datasets, lift
from pfc_rs.lift.scene import decompose
from pfc_rs.lift.trial import table_reachable
from pfc_rs.pipeline import GraspObject, Hand, look_at_grasp
from pfc_rs.planner import EigengraspOptions, plan


def top_grasps(obj, name: str, n: int) -> list:
    """Top-down grasps over the bounding box's centre, palm 3 cm above the top."""
    lo, hi = obj.mesh.bounds
    c = 0.5 * (lo + hi)
    out = []
    for k, roll in enumerate((0.0, math.pi / 2, math.pi / 4)[:n]):
        out.append(
            look_at_grasp(
                [c[0], c[1], hi[2]],
                [0, 0, 1],
                roll_rad=roll,
                standoff_m=0.03,
                grasp_id=f"{name}_top{k}",
                object_id=name,
            )
        )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", nargs="+", default=["drill", "mug", "hammer"])
    ap.add_argument("--grasps", type=int, default=2)
    ap.add_argument("--trials", type=int, default=5)
    ap.add_argument("--planner-runs", type=int, default=4)
    ap.add_argument("--json", default=None)
    ap.add_argument("--cache", default=None, help="CoACD cache (default: a temporary one, so CoACD is timed)")
    args = ap.parse_args()
    hand = Hand.barrett()
    rows, per_trial, cpus = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        cache = args.cache or tmp
        for name in args.objects:
            b = datasets.get(name)
            obj = GraspObject.from_mesh(b.mesh, name, up=b.up)
            t = time.perf_counter()
            parts = decompose(obj.loaded.mesh, cache=cache)
            t_coacd = time.perf_counter() - t
            t = time.perf_counter()
            scene = lift.build_scene(hand, obj, cache=cache)
            t_build = time.perf_counter() - t
            planned = plan(
                hand,
                obj,
                5,
                seed=0,
                object_id=name,
                quiet=True,
                support_plane=True,
                options=EigengraspOptions(runs=args.planner_runs),
            )
            grasps = [g for g in planned if table_reachable(scene, hand, obj, g)][: args.grasps]
            n_planned_ok = len(grasps)
            grasps += top_grasps(obj, name, args.grasps - len(grasps))
            errs = lift.perturbations(name, args.trials, seed=0)
            recs = []
            c0 = time.process_time()
            for g in grasps:
                for dx, dy, dt in errs:
                    recs.append(lift.run_trial(scene, hand, obj, g, (dx * 1e-3, dy * 1e-3, math.radians(dt))))
            cpu = (time.process_time() - c0) / max(len(recs), 1)
            walls = [r["wall_s"] for r in recs]
            per_trial += walls
            cpus.append(cpu)
            row = {
                "object": name,
                "planned_reachable": n_planned_ok,
                "triangles": int(len(obj.loaded.faces)),
                "convex_parts": len(parts),
                "coacd_s": t_coacd,
                "build_s": t_build,
                "trials": len(recs),
                "median_trial_s": float(np.median(walls)),
                "mean_trial_s": float(np.mean(walls)),
                "cpu_s_per_trial": cpu,
                "sim_s_per_trial": float(np.mean([r["sim_time_s"] for r in recs])),
                "steps_per_s": float(sum(r["steps"] for r in recs) / sum(walls)),
                "mean_contacts_end": float(np.mean([r["n_contacts"] for r in recs])),
                "scene_geoms": int(scene.model.ngeom),
                "successes": int(sum(r["success"] for r in recs)),
            }
            rows.append(row)
            print(
                f"{name}: {row['triangles']} triangles, {row['convex_parts']} convex parts (CoACD {t_coacd:.1f} s, "
                f"build {t_build:.2f} s); {row['trials']} trials, median {row['median_trial_s']:.2f} s "
                f"({1 / row['median_trial_s']:.2f} trials/s/core; CPU {cpu:.2f} s/trial), "
                f"{row['sim_s_per_trial']:.1f} s simulated, "
                f"{row['steps_per_s']:.0f} steps/s, {row['mean_contacts_end']:.1f} contacts at the end, "
                f"{row['successes']}/{row['trials']} held ({n_planned_ok} table-aware planned grasps used)",
                flush=True,
            )
    med = float(np.median(per_trial))
    print(f"CPU per trial (process time, includes the kinematic reference runs): {np.mean(cpus):.2f} s")
    cores = os.cpu_count() or 1
    study = 96 * 2 * 10 * med
    print(
        f"all: median {med:.2f} s per trial = {1 / med:.2f} trials/s/core; the 96-object study (96 x 2 grasps x 10 "
        f"trials) = {study / 3600:.2f} core-hours, {study / cores / 60:.0f} min on {cores} cores "
        f"(+ CoACD once per object, cached)"
    )
    meta = {"date": time.strftime("%Y-%m-%d"), "machine": platform.platform(), "cores": cores, "args": vars(args)}
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"meta": meta, "rows": rows, "median_trial_s": med, "study_core_s": study}, f, indent=2)


if __name__ == "__main__":
    main()
