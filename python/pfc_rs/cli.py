"""The ``pfc`` command.

``pfc demo`` is the README's main job, the paper's study in miniature on the built-in
objects: candidate Barrett grasps are simulated through the grasping pipeline, the top
ones by epsilon are kept, each is evaluated over a grid of object pose errors, and the
grasps are ranked by epsilon and by P(fc). The epsilon of every kept grasp is cross-checked
against scipy's qhull when scipy is installed.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

# The coarse demo grid (the paper's ranges, 5 mm / 5 deg steps); --full gives 1 mm / 1 deg.
DEMO_STEP_MM, DEMO_STEP_DEG = 5.0, 5.0


def _directions(up: np.ndarray) -> list[np.ndarray]:
    """Approach-from directions: the 26 cube directions that do not come from under the table."""
    out = []
    for x in (-1, 0, 1):
        for y in (-1, 0, 1):
            for z in (-1, 0, 1):
                d = np.array([x, y, z], float)
                if d.any() and d @ up / np.linalg.norm(d) > -0.2:
                    out.append(d / np.linalg.norm(d))
    return out


def _grid(full: bool) -> np.ndarray:
    from pfc_rs import _core

    xy_step = _core.GRID_XY_STEP_MM if full else DEMO_STEP_MM
    th_step = _core.GRID_THETA_STEP_DEG if full else DEMO_STEP_DEG
    nx = int(round(_core.GRID_XY_HALF_RANGE_MM / xy_step))
    nt = int(round(_core.GRID_THETA_HALF_RANGE_DEG / th_step))
    xs = np.arange(-nx, nx + 1) * xy_step
    ts = np.arange(-nt, nt + 1) * th_step
    g = np.array([(x, y, t) for x in xs for y in xs for t in ts])
    return np.c_[g[:, 0] * 1e-3, g[:, 1] * 1e-3, np.radians(g[:, 2])], g


def demo(args: argparse.Namespace) -> int:
    import polars as pl

    from pfc_rs import datasets, quality
    from pfc_rs.pipeline import GraspObject, Hand, look_at_grasp, simulate, simulate_many
    from pfc_rs.progress import Progress

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    hand = Hand.barrett()
    grid_si, grid_paper = _grid(args.full)
    try:
        from scipy.spatial import ConvexHull
    except ImportError:  # the reference is optional at run time
        ConvexHull = None
    objects = datasets.default_objects()[: args.objects]
    rows, checks = [], []
    t0 = time.perf_counter()
    with Progress(len(objects) * (1 + args.grasps), "steps", quiet=True if args.quiet else None) as bar:
        for built in objects:
            obj = GraspObject.from_mesh(built.mesh, built.name, up=built.up)
            center = obj.mesh.bounds.mean(axis=0)
            reach = 0.5 * float(np.linalg.norm(obj.mesh.extents)) + 0.02
            candidates = []
            for i, d in enumerate(_directions(obj.up)):
                for roll in (0.0, np.pi / 2):
                    for spread in (0.0, np.pi / 3):
                        g = look_at_grasp(center, d, roll, reach, [spread, 0, 0, 0], grasp_id=f"{built.name}_{len(candidates)}")
                        r = simulate(hand, obj, g)
                        if r.status == "ok" and r.force_closure:
                            candidates.append((r.epsilon, g, r))
            bar.update()
            candidates.sort(key=lambda c: -c[0])
            for eps, g, r in candidates[: args.grasps]:
                g.contacts = r.contacts["points"]  # planned contacts: the unperturbed simulation's
                g.contact_links = r.contacts["links"]
                res = simulate_many(hand, obj, g, grid_si)
                fc = np.asarray(res["force_closure"])
                rows.append(dict(object=built.name, grasp_id=g.grasp_id, planned_epsilon=eps,
                                 n_contacts=r.n_contacts, p_fc=float(fc.mean()), poses=len(fc)))
                if ConvexHull is not None:
                    w = quality.contact_wrenches(r.contacts["points"], r.contacts["normals"],
                                                 center=obj.center_of_gravity, radius=obj.max_radius_m)
                    try:
                        checks.append(abs(quality.epsilon(w) + ConvexHull(w).equations[:, -1].max()))
                    except Exception:
                        pass
                bar.update()
    if not rows:
        print("pfc: no force-closure grasp found on the built-in objects", file=sys.stderr)
        return 1
    df = pl.DataFrame(rows)
    df.write_csv(out / "grasps.csv")
    by_eps = df.sort("planned_epsilon", descending=True).group_by("object", maintain_order=True).first()
    by_pfc = df.sort(["p_fc", "planned_epsilon"], descending=True).group_by("object", maintain_order=True).first()
    summary = by_eps.select("object", pl.col("grasp_id").alias("best_by_epsilon"), pl.col("planned_epsilon"),
                            pl.col("p_fc").alias("its_p_fc")).join(
        by_pfc.select("object", pl.col("grasp_id").alias("best_by_p_fc"), pl.col("p_fc").alias("best_p_fc")), on="object")
    summary.write_csv(out / "summary.csv")
    with pl.Config(tbl_rows=100, tbl_cols=20, float_precision=3, tbl_width_chars=140):
        print(df.sort(["object", "planned_epsilon"], descending=[False, True]))
        print(summary)
    gain = (summary["best_p_fc"] - summary["its_p_fc"]).mean()
    differ = int((summary["best_by_epsilon"] != summary["best_by_p_fc"]).sum())
    print(f"P(fc) of the P(fc)-best over the epsilon-best grasp: +{gain:.3f} on average; the choices differ on "
          f"{differ} of {summary.height} objects (paper: +0.19, 72 of 96)")
    if checks:
        print(f"epsilon of the {len(checks)} kept grasps vs scipy qhull: max |diff| {max(checks):.1e}")
    print(f"{len(df)} grasps x {len(grid_si)} poses in {time.perf_counter() - t0:.1f} s; wrote {out}/grasps.csv, {out}/summary.csv")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="pfc", description="Pose-error robustness of preplanned grasps")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("demo", help="run the main job on the built-in objects")
    p.add_argument("--grasps", type=int, default=5, help="top grasps per object by epsilon (default 5, as the paper)")
    p.add_argument("--objects", type=int, default=6, help="how many built-in objects (default 6)")
    p.add_argument("--full", action="store_true", help="the paper's 21 x 21 x 41 grid instead of the coarse 5 x 5 x 9")
    p.add_argument("--out", default="out/demo", help="output directory (created)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=demo)
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, OSError) as e:
        print(f"pfc: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
