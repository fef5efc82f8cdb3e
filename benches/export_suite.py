"""Writes the cases of ``bench_suite.py`` (mesh, grasp, up axis, poses) to a text file that
the Rust driver ``rust/examples/profile_suite.rs`` replays, so the suite can be profiled by
instruction counts (callgrind) without Python:

    .venv/bin/python benches/export_suite.py [--poses 200] [--out /tmp/suite_cases.txt] [--grasps FILE]

Same objects, grasp types and seeded poses as ``bench_suite.py``; with ``--grasps``, the grasps
of the JSON file ``bench_suite.py --grasps`` wrote (the planners' grasps move with their code).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_suite as bs  # noqa: E402
from pfc_rs import _core, datasets  # noqa: E402
from pfc_rs.graspdb import Grasp  # noqa: E402
from pfc_rs.pipeline import GraspObject, Hand  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, default=200)
    ap.add_argument("--out", default="/tmp/suite_cases.txt")
    ap.add_argument("--grasps", default=None, help="JSON file of the suite's grasps (bench_suite.py --grasps)")
    ap.add_argument("--objects", nargs="*", default=None, help="only these objects")
    args = ap.parse_args()
    stored = None
    if args.grasps:
        with open(args.grasps) as fh:
            stored = {n: {k: Grasp.from_dict(d) for k, d in gs.items()} for n, gs in json.load(fh).items()}
    hand = Hand.barrett()
    objs = {n: GraspObject.from_mesh(b.mesh, n, up=b.up) for n, b in ((n, datasets.get(n)) for n in datasets.names())}
    for n, m in bs.hard_cases().items():
        objs[n] = GraspObject.from_mesh(m, n, up=[0, 0, 1])
    rng = np.random.default_rng(0)
    lim = np.array(
        [
            _core.GRID_XY_HALF_RANGE_MM * 1e-3,
            _core.GRID_XY_HALF_RANGE_MM * 1e-3,
            np.radians(_core.GRID_THETA_HALF_RANGE_DEG),
        ]
    )
    perts = rng.uniform(-1, 1, size=(args.poses, 3)) * lim
    f = lambda xs: " ".join(repr(float(x)) for x in xs)  # noqa: E731
    with open(args.out, "w") as out:
        out.write(f"poses {len(perts)}\n")
        for p in perts:
            out.write(f(p) + "\n")
        planned: dict = {}
        for name, obj in objs.items():
            grasps = stored[name] if stored and name in stored else bs.suite_grasps(hand, name, obj, planned)
            planned[name] = grasps
            if args.objects and name not in args.objects:
                continue
            v = np.asarray(obj.loaded.vertices, dtype=np.float64)
            t = np.asarray(obj.loaded.faces, dtype=np.int64)
            out.write(f"object {name} {len(v)} {len(t)}\n{f(obj.up)}\n")
            for row in v:
                out.write(f(row) + "\n")
            for row in t:
                out.write(" ".join(str(int(i)) for i in row) + "\n")
            for kind, g in grasps.items():
                cs = np.asarray(g.planned_contacts_m or np.zeros((0, 3)), dtype=np.float64).reshape(-1, 3)
                links = g.planned_contact_links or []
                out.write(f"grasp {kind} {len(g.pregrasp_dofs)} {len(cs)}\n")
                out.write(
                    f(g.pregrasp_position_m) + "\n" + f(g.pregrasp_quaternion_wxyz) + "\n" + f(g.pregrasp_dofs) + "\n"
                )
                for c, link in zip(cs, links):
                    out.write(f(c) + f" {int(link)}\n")
            print(name, list(grasps), flush=True)


if __name__ == "__main__":
    main()
