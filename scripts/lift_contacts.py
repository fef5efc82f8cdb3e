"""One lift trial with its contacts printed beside the kinematic pipeline's at the same pose.

    python scripts/lift_contacts.py DB.parquet GRASP_ID [TRIAL] [--object-seed S] [--mass-kg M] [--every N]

DB: a grasp database of one built-in object (``graspdb.write_database``; the object is
``datasets.get(object_id, object_seed)``). TRIAL: which of the object's pose errors
(``lift.perturbations(object_id, 10, seed)``, as ``pfc lift`` draws them). Prints the object's
mass, the kinematic contacts (world frame, normals into the object) and finger stops, then
every ``--every`` steps and at each phase change the MuJoCo contacts: (kind1, kind2) (hand link
index, -1 object, -2 table), position, normal (geom 1 to geom 2), normal force and tangential
force (N), distance (mm, negative = penetration), and the net force of the hand and of the
table on the object (N, world frame); then the trial's record. Used for
docs/lift_diagnosis.md.
"""

from __future__ import annotations

import argparse
import math

import mujoco
import numpy as np
from pfc_rs import datasets, graspdb, lift
from pfc_rs.lift.scene import OBJECT, TABLE
from pfc_rs.lift.study import perturbations
from pfc_rs.lift.trial import _table_options, object_motion
from pfc_rs.pipeline import GraspObject, Hand, simulate


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("db")
    ap.add_argument("grasp_id")
    ap.add_argument("trial", nargs="?", type=int, default=0)
    ap.add_argument("--seed", type=int, default=0, help="the lift's pose-error seed (pfc lift --seed)")
    ap.add_argument("--object-seed", type=int, default=None, help="built-in object seed (pfc study: 0; pfc demo: none)")
    ap.add_argument("--mass-kg", type=float, default=None)
    ap.add_argument("--every", type=int, default=50, help="print contacts every N steps (2 ms each)")
    a = ap.parse_args()
    grasps = {g.grasp_id: g for g in graspdb.read_database(a.db)}
    g = grasps[a.grasp_id]
    b = datasets.get(g.object_id, seed=a.object_seed)
    obj = GraspObject.from_mesh(b.mesh, b.name, up=b.up)
    hand = Hand.barrett()
    opts = lift.LiftOptions(mass_kg=a.mass_kg)
    sc = lift.build_scene(hand, obj, opts)
    e = perturbations(g.object_id, max(10, a.trial + 1), a.seed)[a.trial]
    p = (e[0] * 1e-3, e[1] * 1e-3, math.radians(e[2]))
    print(f"{a.grasp_id} trial {a.trial}: dx {e[0]:.2f} mm, dy {e[1]:.2f} mm, dtheta {e[2]:.2f} deg")
    print(f"object mass {sc.object_mass_kg:.4f} kg (weight {sc.object_mass_kg * 9.81:.3f} N)")
    kin = simulate(hand, obj, g, p, options=_table_options(g))
    w = sc.world_from_object @ object_motion(obj, g, p)
    print(
        f"kinematic: {kin.status}, force closure {kin.force_closure}, epsilon {kin.epsilon:.4f}, dofs {np.round(kin.dofs, 3)}"
    )
    for f in kin.fingers:
        print(
            f"  {f['name']}: stop {f['stop']}, preshape fraction {f['preshape_fraction']:.3f}, contacts {f['contact_links']}"
        )
    for x, n, k in zip(kin.contacts["points"], kin.contacts["normals"], kin.contacts["links"]):
        print(f"  link {k}: point {np.round(w[:3, :3] @ x + w[:3, 3], 4)} normal {np.round(w[:3, :3] @ n, 3)}")
    last = {"phase": None}
    f6 = np.zeros(6)

    def cb(s, phase, t):
        m, d = s.model, s.data
        if phase == last["phase"] and not (a.every and s.data.time * 1000 % (2 * a.every) < 2.0001):
            return
        last["phase"] = phase
        q = d.qpos[s.joint_qpos]
        print(f"[{phase} t={t:.3f}] object com {np.round(d.xipos[s.object_body], 4)} joints {np.round(q, 3)}")
        net = {"hand": np.zeros(3), "table": np.zeros(3)}
        for i in range(d.ncon):
            c = d.contact[i]
            mujoco.mj_contactForce(m, d, i, f6)
            kinds = (int(s.geom_kind[c.geom1]), int(s.geom_kind[c.geom2]))
            if OBJECT in kinds:  # the force on the object, world frame (MuJoCo's acts on geom2)
                other = kinds[0] if kinds[1] == OBJECT else kinds[1]
                fw = c.frame.reshape(3, 3).T @ f6[:3] * (1.0 if kinds[1] == OBJECT else -1.0)
                net["table" if other == TABLE else "hand"] += fw
            print(
                f"    {kinds} pos {np.round(c.pos, 4)} normal {np.round(c.frame[:3], 3)} "
                f"fn {f6[0]:.2f} ft {math.hypot(f6[1], f6[2]):.2f} dist {c.dist * 1000:.2f}"
            )
        print(f"    net force on the object: hand {np.round(net['hand'], 2)} N, table {np.round(net['table'], 2)} N")

    r = lift.run_trial(sc, hand, obj, g, p, frame_callback=cb, frame_every=1)
    keys = ("status", "slip_m", "height_gain_m", "t_loss_s", "n_contacts_closed", "n_contacts", "max_penetration_m")
    print({k: r[k] for k in keys})


if __name__ == "__main__":
    main()
