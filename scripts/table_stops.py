"""Fingers that the kinematic pipeline stops on the table at zero pose error, and how far the
rest of their path would really enter it.

    python scripts/table_stops.py DB.parquet [DB.parquet ...] [--object-seed 0]

For every grasp planned on a table (built-in objects, ``datasets.get(object_id, seed)``) the
unperturbed pipeline runs on its table; for each finger whose stop is ``support_plane`` its
DOF is swept (the others held) from where it stopped to 0.3 rad past its pre-grasp value,
and the deepest point of its links below the table is printed (0: the motion never enters
the table; the finger was stopped because it started within the contact threshold of it).
Used for docs/lift_diagnosis.md.
"""

from __future__ import annotations

import argparse

import numpy as np
from pfc_rs import datasets, graspdb
from pfc_rs.pipeline import GraspObject, Hand, simulate


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("db", nargs="+")
    ap.add_argument("--object-seed", type=int, default=None)
    a = ap.parse_args()
    hand = Hand.barrett()
    n, no_fc, depths = 0, 0, []
    for path in a.db:
        grasps = [g for g in graspdb.read_database(path) if graspdb.support_plane(g) is not None]
        objs = {}
        for g in grasps:
            if g.object_id not in objs:
                b = datasets.get(g.object_id, seed=a.object_seed)
                objs[g.object_id] = GraspObject.from_mesh(b.mesh, b.name, up=b.up)
            r = simulate(hand, objs[g.object_id], g, options={"support_plane": True})
            n += 1
            no_fc += not r.force_closure
            up, off = graspdb.support_plane(g)
            pre = np.asarray(g.pregrasp_dofs, dtype=np.float64)
            d0 = np.asarray(r.dofs, dtype=np.float64)
            for k, f in enumerate(r.fingers):
                if f["stop"] != "support_plane":
                    continue
                dof = hand.num_dofs - len(r.fingers) + k
                worst = 0.0
                for v in np.linspace(d0[dof], max(pre[dof], d0[dof]) + 0.3, 60):
                    d = d0.copy()
                    d[dof] = v
                    ms = hand.link_meshes(hand._core.joint_values(d), palm_pose=r.palm_pose)
                    worst = min([worst] + [float((m.vertices @ up).min() - off) for m in ms[1:] if len(m.vertices)])
                depths.append(-worst)
                print(
                    f"{g.grasp_id} {f['name']}: preshape fraction {f['preshape_fraction']:.3f}, "
                    f"force closure {r.force_closure}, deepest {-worst * 1000:.2f} mm"
                )
    d = np.asarray(depths) * 1000
    print(
        f"{n} table grasps, {no_fc} without force closure at zero error; {len(d)} fingers stopped on the table: "
        f"deepest <= 0.05 mm {int((d <= 0.05).sum())}, <= 0.5 mm {int((d <= 0.5).sum())}, <= 1 mm {int((d <= 1).sum())}, "
        f"<= 2 mm {int((d <= 2).sum())}, > 5 mm {int((d > 5).sum())}"
    )


if __name__ == "__main__":
    main()
