"""The ``pfc`` command.

``pfc demo`` is the README's main job: on the built-in objects it samples grasp-like
contact sets, computes their exact epsilon and force closure, checks them against scipy's
qhull when scipy is installed, and writes a table. (It grows into the full P(fc) study as
the grasping pipeline lands; the command name stays.)
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np


def _sample_contacts(mesh, k: int, rng: np.random.Generator):
    idx = rng.choice(len(mesh.faces), size=k, p=mesh.area_faces / mesh.area_faces.sum())
    bary = rng.dirichlet(np.ones(3), size=k)
    pts = (mesh.triangles[idx] * bary[:, :, None]).sum(axis=1)
    normals = -mesh.face_normals[idx]  # into the object
    return pts, normals


def demo(args: argparse.Namespace) -> int:
    import polars as pl

    from pfc_rs import datasets, quality
    from pfc_rs.progress import Progress

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(args.seed)
    objects = datasets.default_objects()
    try:
        from scipy.spatial import ConvexHull
    except ImportError:  # the reference is optional at run time
        ConvexHull = None
    rows = []
    total = len(objects) * args.grasps
    with Progress(total, "grasps", quiet=True if args.quiet else None) as bar:
        for obj in objects:
            center, radius = quality.torque_scale(obj.mesh)
            for g in range(args.grasps):
                k = int(rng.integers(3, 9))
                pts, nrm = _sample_contacts(obj.mesh, k, rng)
                w = quality.contact_wrenches(pts, nrm, center=center, radius=radius)
                t0 = time.perf_counter()
                q = quality.grasp_quality(w)
                t1 = time.perf_counter()
                is_fc = quality.fc(w)
                t2 = time.perf_counter()
                ref = None
                t_ref = None
                if ConvexHull is not None:
                    try:
                        h = ConvexHull(w)
                        ref = float(-h.equations[:, -1].max())
                    except Exception:
                        ref = None
                    t_ref = time.perf_counter() - t2
                rows.append(
                    dict(
                        object=obj.name,
                        grasp=g,
                        n_contacts=k,
                        epsilon=q.epsilon,
                        status=q.status,
                        fc=is_fc,
                        qhull_epsilon=ref,
                        epsilon_us=(t1 - t0) * 1e6,
                        fc_us=(t2 - t1) * 1e6,
                        qhull_us=None if t_ref is None else t_ref * 1e6,
                    )
                )
                bar.update()
    df = pl.DataFrame(rows)
    path = out / "quality_demo.csv"
    df.write_csv(path)
    summary = df.group_by("object", maintain_order=True).agg(
        pl.len().alias("grasps"),
        pl.col("fc").mean().alias("share_fc"),
        pl.col("epsilon").filter(pl.col("epsilon") > 0).max().alias("best_epsilon"),
        pl.col("epsilon_us").median().alias("epsilon_us_median"),
        pl.col("fc_us").median().alias("fc_us_median"),
    )
    with pl.Config(tbl_rows=50, tbl_cols=20, float_precision=4):
        print(summary)
    fc_rows = df.filter(pl.col("qhull_epsilon").is_not_null() & (pl.col("qhull_epsilon") > 0))
    if fc_rows.height:
        err = (fc_rows["epsilon"] - fc_rows["qhull_epsilon"]).abs().max()
        ratio = fc_rows["qhull_us"].median() / fc_rows["epsilon_us"].median()
        print(f"exact epsilon vs scipy qhull on {fc_rows.height} force-closure sets: max |diff| {err:.2e}, "
              f"median speed-up {ratio:.0f}x (including Python call overhead)")
    print(f"wrote {path}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="pfc", description="Pose-error robustness of preplanned grasps")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("demo", help="run the main job on the built-in objects")
    p.add_argument("--grasps", type=int, default=200, help="contact sets per object (default 200)")
    p.add_argument("--seed", type=int, default=0)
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
