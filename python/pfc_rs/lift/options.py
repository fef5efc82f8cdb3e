"""Every setting of the lift test, in one frozen dataclass (one source of truth)."""

from __future__ import annotations

import dataclasses
import hashlib
import json

from pfc_rs import _core

#: Bumped when the physics or the controller changes, so resumed runs do not mix versions.
#: 2: stopped finger joints are not backdrivable (worm drives; ``lift.trial._Sim.lock``).
LIFT_OPTIONS_VERSION = 2


@dataclasses.dataclass(frozen=True)
class LiftOptions:
    """Settings of the MuJoCo lift test (SI units: metres, seconds, radians, N m, kg).

    Physics
    -------
    timestep_s : 2 ms; stable with the servo gains below and fast (a trial is ~7 s simulated).
    mu : hand-object friction, the kinematic run's ``pfc_rs._core.MU`` (2.0, rubber on
        rubber as in the paper's Sec. III; the paper lined the real hand with shelf liner).
    table_mu : friction of anything on the table (0.5, wood or laminate; it only matters for
        the object being pushed before it is lifted).
    impratio : 10, elliptic-cone friction made stiffer than the normal (MuJoCo's advice for
        grasping: less creep of held objects).
    solver_iterations, solver_tolerance : Newton solver limits.
    contact_solref : (time constant, damping ratio) of contacts; 10 ms (5 x the time step) is
        stiff enough to keep penetration below about a millimetre at the stall torques.
    weld_solref : the hand weld's; 10 ms.
    density_kg_m3 : 500 (a hollow plastic or wooden object; the paper's tools and household
        objects); ``mass_kg`` overrides the mass (the inertia is scaled with it).
    coacd_threshold, coacd_max_hulls : CoACD's concavity threshold and hull cap.

    Hand (Barrett BH8-280; Barrett Technology's public BH8-280 wiki pages: the finger drive
    reduces the motor 125:1 to the proximal and 93.75:1 to the distal joint, the fingertip
    torque sensor spans +-1 N m, "2 kg at the finger tip is about 20 N at 5 cm", and a finger
    is rated for 2 kg; the joints are non-backdrivable worm drives)
    -----------------------------------------------------------------
    distal_stall_torque_nm : 1.0 (20 N at 5 cm).
    proximal_stall_torque_nm : 1.33 = 1.0 x 125 / 93.75 (the same motor through the
        proximal reduction).
    spread_torque_nm : 2.0, stiff: the spread must hold its pre-grasp value while closing.
    servo_lag_rad : a joint's servo saturates at its stall torque this far behind its command.
    stall_lag_rad : a joint lagging its command this much has stalled (70 % of the torque).
    joint_armature, joint_damping : reflected rotor inertia (kg m^2) and viscous damping
        (N m s/rad) of each finger joint; they keep the servos stable at the time step.
    link_mass_kg : palm, knuckle, proximal and distal link masses (the BH8-280 weighs about
        1.2 kg); gravity is compensated on the hand.

    Motion (the paper moved slowly, "to simulate quasi-static conditions"; these are slow
    enough for that and short enough for a study)
    ------
    approach_speed_m_s : 0.2 in free space; contact_speed_m_s : 0.05 within
        ``slow_zone_m`` of the pre-grasp and in phase 2b.
    preshape_speed_rad_s, close_speed_rad_s : finger DOF speeds (the BH8 closes in about 1 s
        at full speed, 2.5 rad/s; the paper used 10 % to 50 %).
    close_timeout_s : phase 3 ends at the latest after this; settle_s : then the fingers
        settle.
    lift_height_m : 0.15 (the paper lifted 3 cm; 15 cm separates held from dropped clearly);
        lift_speed_m_s : 0.1; hold_s : 2 s held still at the top.
    max_slip_m : 2 cm: the largest motion of the object relative to the palm (from the end of
        closing) that still counts as held.
    """

    timestep_s: float = 0.002
    mu: float = float(_core.MU)
    table_mu: float = 0.5
    impratio: float = 10.0
    solver_iterations: int = 50
    solver_tolerance: float = 1e-8
    contact_solref: tuple[float, float] = (0.01, 1.0)
    weld_solref: tuple[float, float] = (0.01, 1.0)
    density_kg_m3: float = 500.0
    mass_kg: float | None = None
    coacd_threshold: float = 0.05
    coacd_max_hulls: int = 32

    distal_stall_torque_nm: float = 1.0
    proximal_stall_torque_nm: float = 1.0 * 125.0 / 93.75
    spread_torque_nm: float = 2.0
    servo_lag_rad: float = 0.1
    stall_lag_rad: float = 0.07
    joint_armature: float = 0.005
    joint_damping: float = 0.3
    link_mass_kg: tuple[float, float, float, float] = (0.8, 0.05, 0.07, 0.04)

    approach_speed_m_s: float = 0.2
    contact_speed_m_s: float = 0.05
    slow_zone_m: float = 0.02
    preshape_speed_rad_s: float = 1.0
    close_speed_rad_s: float = 1.0
    close_timeout_s: float = 3.0
    settle_s: float = 0.3
    lift_height_m: float = 0.15
    lift_speed_m_s: float = 0.1
    hold_s: float = 2.0
    max_slip_m: float = 0.02

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            vals = v if isinstance(v, tuple) else (v,)
            if f.name == "mass_kg" and v is None:
                continue
            for x in vals:
                if not isinstance(x, (int, float)) or not (x == x) or x in (float("inf"), float("-inf")):
                    raise ValueError(f"LiftOptions.{f.name} must be finite numbers, got {v!r}")
                if x <= 0 and f.name not in ("joint_damping",):
                    raise ValueError(f"LiftOptions.{f.name} must be > 0, got {v!r}")
        if self.stall_lag_rad >= self.servo_lag_rad:
            raise ValueError(
                "LiftOptions.stall_lag_rad must be below servo_lag_rad (a stall is detected before saturation)"
            )
        if self.contact_solref[0] < 2 * self.timestep_s or self.weld_solref[0] < 2 * self.timestep_s:
            raise ValueError(
                "LiftOptions: solref time constants must be at least 2 x timestep_s (MuJoCo's stability limit)"
            )

    def to_dict(self) -> dict:
        return dict(dataclasses.asdict(self), version=LIFT_OPTIONS_VERSION)

    def digest(self) -> str:
        """SHA-256 of the settings (with the version): part of every trial's key."""
        return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()
