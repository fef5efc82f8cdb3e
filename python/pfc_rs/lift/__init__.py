"""The paper's lift test (Weisz & Allen 2012, Sec. IV, Fig. 5/6) in a physics engine, MuJoCo.

P(fc) and epsilon are both predictions; this module is the ground truth they are judged
against: each grasp is executed in MuJoCo on the object resting on a table, placed with a
pose error drawn from the error model, then lifted and held. Needs the ``lift`` extra
(``pip install "pfc_rs[lift]"``: ``mujoco``, ``coacd``); MuJoCo runs headless, rendering is
optional (:mod:`pfc_rs.lift.render`).

- :class:`LiftOptions`: every physical and procedural setting, with its reason.
- :func:`build_scene` (:mod:`.scene`): the MuJoCo model of the hand (from
  :meth:`pfc_rs.pipeline.Hand.describe`, the description the kinematic pipeline uses), the
  object (convex decomposition by CoACD, cached per mesh content hash) and the table.
- :func:`run_trial` (:mod:`.trial`): one trial through the paper's phases, a record.
- :func:`lift_grasps` / :func:`run_lift` (:mod:`.study`): many trials, in parallel across
  processes, resumable Parquet parts next to a P(fc) run.
- :func:`summarize`, :func:`table_one`, :func:`prediction`, :func:`report_section`
  (:mod:`.analysis`): success rates side by side with Wilson intervals and McNemar's paired
  test, Spearman and ROC AUC of planned epsilon and of P(fc) as predictors, a table shaped
  like the paper's Table I (Fig. 5/6) and its figure.

The physics model and why (all settings are fields of :class:`LiftOptions`):

World. The object's support plane is the table, z = 0, up = +z (the object's ``up`` axis is
turned onto +z). The object rests on its lowest collision vertex, moved by the error-model
sample (dx, dy along the object's x, y projected onto the table; dtheta about up through the
planned contacts' centroid, else the centre of gravity: the same error frame as
``rust/src/pipeline/grasp.rs``). The hand follows the plan made for the unperturbed object.
A grasp planned on a table (``plan(..., support_plane=True)``, ``--table``) was planned
against this plane (its record's table must have the object's ``up``); its kinematic
reference runs on the same table.

Hand. A free body (the palm, with the fingers as hinge chains built from the DH chains,
limits and convex parts of ``Hand.describe()``), welded to a mocap body whose pose the
controller sets each step: the hand is driven kinematically, as the arm did in the paper,
with the weld's compliance (solref ``weld_solref``) between plan and palm. Gravity is
compensated on the hand (``gravcomp``), as an arm would. Each joint has a position servo
whose force saturates at the BH8-280's stall torque (``*_stall_torque_nm``, from Barrett's
public BH8-280 documentation; see :class:`LiftOptions`); its gain puts saturation at a lag
of ``servo_lag_rad``. A finger's closing DOF drives its joints at their coupling ratios
(distal = proximal / 3); a joint *stalls* when it lags its command by ``stall_lag_rad``.
Breakaway is modelled as in the kinematic pipeline (``rust/src/pipeline/close.rs``): when a
joint stalls, the finger's joints up to its most distal link in contact stop (their commands
freeze, so they keep pressing with about the stall torque), non-breakaway joints beyond stop too, and breakaway joints (the distal joint after a
proximal contact: Barrett's TorqueSwitch) keep closing alone until they stall or reach
their limit. A stopped joint is not backdrivable (the BH8-280's worm drives; since
``LIFT_OPTIONS_VERSION`` 2): its opening limit follows it, so it may close further but no load
on the object opens it (a position servo alone would yield at the stall torque: a 2 kg cube
opened the fingers by 0.06 rad). The spread is a stiff servo that holds its pre-grasp value. No hand
self-collision (neither the kinematic pipeline nor GraspIt! has it).

Object. Mass from ``density_kg_m3`` (or ``mass_kg``), centre of mass and inertia tensor from
the watertight mesh (trimesh), collision through CoACD's convex decomposition (a convex mesh
is used as is). Friction mu = 2.0 (``pfc_rs._core.MU``, the kinematic run's) between hand and
object; the table's own ``table_mu`` for everything on the table. Point contacts with
friction (condim 3), MuJoCo's elliptic cones with ``impratio`` (harder friction, less creep),
Newton solver, ``timestep_s``, implicit-fast integration.

Phases (paper Sec. II-A, and Sec. IV for the lift). 1a the hand backed off along its
approach as the kinematic pipeline does (``backoff_m``), fingers at the initial posture; 1b
approach to the pre-grasp, stopping at the first contact; 2a pre-shape (each finger stops at
contact); 2b non-fingertip grasps with no contact yet approach on until contact; 3 close
with breakaway until every joint stalls or reaches its limit, then settle; 4 lift
``lift_height_m`` at ``lift_speed_m_s`` and hold ``hold_s``.

Outcome. Success = at the end the object is off the table (no object-table contact, height
gain at least ``lift_height_m - max_slip_m``) and has moved at most ``max_slip_m`` relative
to the palm since the end of closing. Each trial records outcome, status, slip, height gain,
contact count, time of loss (first time the slip exceeded ``max_slip_m``, from the start of
the lift), the deepest penetration and the simulated and wall time. A trial is a pure
function of (hand, object, grasp, pose error, options): deterministic for a seed.
"""

from __future__ import annotations

from pfc_rs.lift.analysis import figure, prediction, report_section, summarize, table_one, write_report
from pfc_rs.lift.options import LIFT_OPTIONS_VERSION, LiftOptions
from pfc_rs.lift.render import render_examples, render_trial
from pfc_rs.lift.scene import Scene, build_scene, decompose
from pfc_rs.lift.study import lift_grasps, perturbations, read_lift, run_lift
from pfc_rs.lift.trial import drop_test, run_trial

__all__ = [
    "LiftOptions",
    "LIFT_OPTIONS_VERSION",
    "Scene",
    "build_scene",
    "decompose",
    "run_trial",
    "drop_test",
    "lift_grasps",
    "run_lift",
    "perturbations",
    "read_lift",
    "summarize",
    "table_one",
    "prediction",
    "figure",
    "report_section",
    "write_report",
    "render_trial",
    "render_examples",
]
