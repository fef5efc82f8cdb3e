"""One lift trial: the paper's pipeline phases executed in MuJoCo, then lift and hold.

The controller is deliberately simple and stated in :mod:`pfc_rs.lift` (phases, servos,
breakaway); everything it does is a pure function of the scene, the grasp, the pose error
and the options, so a trial is deterministic.
"""

from __future__ import annotations

import math
import time

import numpy as np

from pfc_rs.lift.scene import OBJECT, TABLE, Scene

#: A joint whose command is at its limit and which lags less than this (rad) is done.
_AT_LIMIT_RAD = 0.01
#: Past this slip (fraction of the lift height) the object is lost for sure: stop early.
_LOST_FRACTION = 0.5

STATUSES = ("held", "slipped", "not_held", "initial_collision", "unstable")


def grasp_parts(grasp) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, list | None]:
    """(pre-grasp palm pose 4x4 in the object frame, pre-grasp DOFs, planned contacts (k, 3)
    or None, their links or None) of a grasp record (``pfc_rs.graspdb.Grasp``)."""
    c = grasp.planned_contacts_m
    links = grasp.planned_contact_links
    return (
        grasp.pregrasp_pose,
        np.asarray(grasp.pregrasp_dofs, dtype=np.float64),
        (np.asarray(c, dtype=np.float64).reshape(-1, 3) if c else None),
        (list(links) if links else None),
    )


def object_motion(obj, grasp, perturbation) -> np.ndarray:
    """The error model's object motion (4x4, object frame): turn by dtheta about ``up``
    through the planned contacts' centroid (else the centre of gravity), then move by
    (dx, dy) along the object's x, y projected onto the support plane (as
    ``rust/src/pipeline/grasp.rs``). ``perturbation`` = (dx_m, dy_m, dtheta_rad)."""
    dx, dy, dt = (float(v) for v in perturbation)
    up = np.asarray(obj.up, dtype=np.float64)
    up = up / np.linalg.norm(up)
    x = np.array([1.0, 0.0, 0.0]) - up * up[0]
    if np.linalg.norm(x) <= 1e-6:
        x = np.array([0.0, 1.0, 0.0]) - up * up[1]
    x /= np.linalg.norm(x)
    y = np.cross(up, x)
    _, _, c, _ = grasp_parts(grasp)
    center = c.mean(axis=0) if c is not None else np.asarray(obj.center_of_gravity, dtype=np.float64)
    k = np.array([[0, -up[2], up[1]], [up[2], 0, -up[0]], [-up[1], up[0], 0]])
    r = np.eye(3) + math.sin(dt) * k + (1 - math.cos(dt)) * k @ k
    m = np.eye(4)
    m[:3, :3] = r
    m[:3, 3] = center - r @ center + dx * x + dy * y
    return m


def _table_options(grasp) -> dict | None:
    from pfc_rs.graspdb import support_plane

    return {"support_plane": True} if support_plane(grasp) is not None else None


def wants_phase2b(hand, links) -> bool:
    """The paper's rule (as ``Phase2b::Auto``): approach on to contact unless every planned
    contact is on a fingertip; with no planned contacts or unknown links, approach on."""
    if not links or any(int(k) < 0 for k in links):
        return True
    tips = set(hand._core.fingertips)
    return not all(int(k) in tips for k in links)


class _Sim:
    """Stepping, contact queries and bookkeeping shared by the phases."""

    def __init__(self, scene: Scene, frame_callback=None, frame_every: int = 0):
        import mujoco

        self.mj = mujoco
        self.s = scene
        self.m, self.d = scene.model, scene.data
        self.dt = scene.options.timestep_s
        self.t = 0.0
        self.max_pen = 0.0
        self.steps = 0
        self.cb, self.every = frame_callback, frame_every
        self.phase = "init"
        self.hand_links = scene.geom_kind >= 0
        # Stalled joints (worm drives: not backdrivable): their MuJoCo joint ids and closing
        # sign; each step their opening limit follows them (see lock()).
        self.locked_jnt = np.zeros(0, dtype=np.int64)
        self.locked_qpos = np.zeros(0, dtype=np.int64)
        self.locked_sign = np.zeros(0)

    def lock(self, joints, signs) -> None:
        """Make hand joints ``joints`` (global indices) non-backdrivable from now on: a joint
        closing with ``sign`` > 0 (q grows) can still close but never open past the furthest
        closed value it has reached (its lower limit follows it), and the reverse for < 0.
        The BH8-280's finger joints are worm drives: a stalled finger keeps pressing with its
        servo (at most the stall torque) and no load on the object opens it."""
        mj = self.mj
        ids = [mj.mj_name2id(self.m, mj.mjtObj.mjOBJ_JOINT, f"hand_j{int(j)}") for j in joints]
        self.locked_jnt = np.concatenate([self.locked_jnt, np.asarray(ids, dtype=np.int64)])
        self.locked_qpos = np.concatenate([self.locked_qpos, self.s.joint_qpos[np.asarray(joints, dtype=np.int64)]])
        self.locked_sign = np.concatenate([self.locked_sign, np.asarray(signs, dtype=np.float64)])
        self._ratchet()

    def _ratchet(self) -> None:
        if not len(self.locked_jnt):
            return
        q = self.d.qpos[self.locked_qpos]
        r = self.m.jnt_range
        up = self.locked_sign > 0
        lo, hi = self.locked_jnt[up], self.locked_jnt[~up]
        r[lo, 0] = np.minimum(np.maximum(r[lo, 0], q[up]), r[lo, 1])
        r[hi, 1] = np.maximum(np.minimum(r[hi, 1], q[~up]), r[hi, 0])

    def contacts(self):
        """(hand links touching the object, hand links touching the table, number of
        hand-object contacts, object touches table) at the current state."""
        d, kind = self.d, self.s.geom_kind
        n = d.ncon
        if n == 0:
            return set(), set(), 0, False
        c = d.contact
        g = np.stack([c.geom1[:n], c.geom2[:n]], axis=1) if hasattr(c, "geom1") else np.asarray(c.geom)[:n]
        k = kind[g]
        obj = (k == OBJECT).any(axis=1)
        table = (k == TABLE).any(axis=1)
        hand = k.max(axis=1)  # the link index when one side is the hand
        on_obj = obj & (hand >= 0)
        on_table = table & (hand >= 0)
        return (set(hand[on_obj].tolist()), set(hand[on_table].tolist()), int(on_obj.sum()), bool((obj & table).any()))

    def step(self, n: int = 1) -> None:
        mj, m, d = self.mj, self.m, self.d
        for _ in range(n):
            mj.mj_step(m, d)
            self._ratchet()
            self.t += self.dt
            self.steps += 1
            if d.ncon:
                dist = d.contact.dist[: d.ncon]
                self.max_pen = max(self.max_pen, float(-dist.min()))
            if self.cb is not None and self.every and self.steps % self.every == 0:
                self.cb(self.s, self.phase, self.t)

    def unstable(self) -> bool:
        w = self.d.warning
        bad = (self.mj.mjtWarning.mjWARN_BADQACC, self.mj.mjtWarning.mjWARN_BADQPOS, self.mj.mjtWarning.mjWARN_BADQVEL)
        return any(w[int(b)].number > 0 for b in bad) or not np.isfinite(self.d.qpos).all()

    def palm(self):
        return self.d.xpos[self.s.palm_body].copy(), self.d.xmat[self.s.palm_body].reshape(3, 3).copy()

    def object_com(self) -> np.ndarray:
        return self.d.xipos[self.s.object_body].copy()

    def q(self) -> np.ndarray:
        return self.d.qpos[self.s.joint_qpos].copy()


def _set_free(d, adr: int, pose: np.ndarray) -> None:
    from pfc_rs.pipeline import quaternion_wxyz

    d.qpos[adr : adr + 3] = pose[:3, 3]
    d.qpos[adr + 3 : adr + 7] = quaternion_wxyz(pose[:3, :3])


def _record(**kw) -> dict:
    base = {
        "status": "",
        "success": False,
        "slip_m": float("nan"),
        "height_gain_m": float("nan"),
        "n_contacts": 0,
        "n_contact_links": 0,
        "n_contacts_closed": 0,
        "t_loss_s": None,
        "max_penetration_m": 0.0,
        "approach_contact": False,
        "phase2b_ran": False,
        "close_time_s": float("nan"),
        "sim_time_s": 0.0,
        "steps": 0,
        "wall_s": 0.0,
        "kinematic_fc": None,
        "kinematic_epsilon": None,
        "kinematic_status": "",
    }
    base.update(kw)
    return base


def run_trial(
    scene: Scene, hand, obj, grasp, perturbation=(0.0, 0.0, 0.0), *, frame_callback=None, frame_every: int = 0
) -> dict:
    """One lift trial of ``grasp`` (a grasp record, ``pfc_rs.graspdb.Grasp``, object frame)
    on ``obj`` (the :class:`pfc_rs.pipeline.GraspObject` the scene was built from) with the
    object moved by ``perturbation`` = (dx_m, dy_m, dtheta_rad) (the error model's sample).

    Returns a dict: ``status`` (one of :data:`STATUSES`), ``success``, ``slip_m`` (object motion
    relative to the palm from the end of closing to the end), ``height_gain_m`` (of its centre
    of mass), ``n_contacts`` / ``n_contact_links`` (hand-object contacts and links touching at
    the end), ``n_contacts_closed`` (at the end of closing), ``t_loss_s`` (first time the slip
    exceeded ``max_slip_m``, from the start of the lift; None if never), ``max_penetration_m``,
    ``approach_contact``, ``phase2b_ran``, ``close_time_s``, ``sim_time_s``, ``steps``,
    ``wall_s``, and the kinematic pipeline's verdict at the same pose (``kinematic_fc``,
    ``kinematic_epsilon``, ``kinematic_status``). ``frame_callback(scene, phase, t)`` is called
    every ``frame_every`` steps (rendering)."""
    ranges = scene.model.jnt_range.copy()  # stalled joints' limits move during a trial
    try:
        return _run_trial(scene, hand, obj, grasp, perturbation, frame_callback, frame_every)
    finally:
        scene.model.jnt_range[:] = ranges


def _run_trial(scene: Scene, hand, obj, grasp, perturbation, frame_callback, frame_every: int) -> dict:
    import mujoco

    from pfc_rs.pipeline import simulate

    wall0 = time.perf_counter()
    o = scene.options
    m, d = scene.model, scene.data
    mujoco.mj_resetData(m, d)
    sim = _Sim(scene, frame_callback, frame_every)
    pose_obj, pre_dofs, _, links = grasp_parts(grasp)
    planned = grasp
    kin0 = simulate(hand, obj, planned)  # phase 1a of the kinematic pipeline: backoff, posture
    # The kinematic verdict on the grasp's own table, when it was planned on one.
    kin = simulate(hand, obj, planned, perturbation, options=_table_options(grasp))
    kin_fields = {
        "kinematic_fc": bool(kin.force_closure),
        "kinematic_epsilon": float(kin.epsilon),
        "kinematic_status": kin.status,
    }
    init_dofs = np.asarray(kin0.raw["initial_dofs"], dtype=np.float64)
    backoff = float(kin0.raw["backoff_m"])
    if not np.isfinite(backoff):
        backoff = 0.3
    w = scene.world_from_object
    plan = w @ pose_obj
    a = plan[:3, :3] @ np.asarray(scene.hand_desc["approach"], dtype=np.float64)
    init = plan.copy()
    init[:3, 3] -= a * backoff
    _set_free(d, scene.object_qpos, w @ object_motion(obj, grasp, perturbation))
    _set_free(d, scene.palm_qpos, init)
    d.mocap_pos[scene.mocap] = init[:3, 3]
    d.mocap_quat[scene.mocap] = d.qpos[scene.palm_qpos + 3 : scene.palm_qpos + 7]
    q_init = np.asarray(hand._core.joint_values(init_dofs))
    q_pre = np.asarray(hand._core.joint_values(pre_dofs))
    d.qpos[scene.joint_qpos] = q_init
    d.ctrl[scene.actuator] = q_init
    mujoco.mj_forward(m, d)

    def done(status, **kw):
        return _record(
            status=status,
            max_penetration_m=sim.max_pen,
            sim_time_s=sim.t,
            steps=sim.steps,
            wall_s=time.perf_counter() - wall0,
            **kin_fields,
            **kw,
        )

    if frame_callback is not None:
        frame_callback(scene, "init", 0.0)
    on_obj, on_table, _, _ = sim.contacts()
    if on_obj or on_table:
        return done("initial_collision")

    # 1b: approach to the pre-grasp, stopping at the first contact.
    sim.phase = "approach"
    touched = False
    s = 0.0
    while s < backoff:
        v = o.approach_speed_m_s if backoff - s > o.slow_zone_m else o.contact_speed_m_s
        s = min(backoff, s + v * sim.dt)
        d.mocap_pos[scene.mocap] = init[:3, 3] + a * s
        sim.step()
        on_obj, on_table, _, _ = sim.contacts()
        if on_obj or on_table:
            touched = True
            d.mocap_pos[scene.mocap] = sim.palm()[0]
            break
    approach_contact = touched

    # 2a: pre-shape, each finger stopping at its first contact.
    sim.phase = "preshape"
    frozen = [False] * len(scene.chains)
    span = float(np.max(np.abs(pre_dofs - init_dofs))) if len(pre_dofs) else 0.0
    n = max(1, int(math.ceil(span / o.preshape_speed_rad_s / sim.dt)))
    for i in range(1, n + 1):
        f = i / n
        for c, ch in enumerate(scene.chains):
            if not frozen[c]:
                js = ch["joints"]
                d.ctrl[scene.actuator[js]] = q_init[js] + f * (q_pre[js] - q_init[js])
        sim.step()
        on_obj, on_table, _, _ = sim.contacts()
        hit = on_obj | on_table
        for c, ch in enumerate(scene.chains):
            if not frozen[c] and hit.intersection(ch["links"]):
                frozen[c] = touched = True
                js = ch["joints"]
                d.ctrl[scene.actuator[js]] = d.qpos[scene.joint_qpos[js]]
        if hit:
            touched = True

    # 2b: non-fingertip grasps approach on until contact if nothing touched yet.
    ran_2b = False
    if not touched and wants_phase2b(hand, links):
        ran_2b = True
        sim.phase = "approach2b"
        verts = np.concatenate(scene.object_parts)
        xo = sim.d.xpos[scene.object_body]
        ro = sim.d.xmat[scene.object_body].reshape(3, 3)
        vw = verts @ ro.T + xo
        lo, hi = vw.min(axis=0), vw.max(axis=0)
        start = d.mocap_pos[scene.mocap].copy()
        far = max(0.0, float((0.5 * (lo + hi) - start) @ a) + 0.5 * float(np.linalg.norm(hi - lo)))
        s = 0.0
        while s < far:
            s = min(far, s + o.contact_speed_m_s * sim.dt)
            d.mocap_pos[scene.mocap] = start + a * s
            sim.step()
            on_obj, on_table, _, _ = sim.contacts()
            if on_obj or on_table:
                d.mocap_pos[scene.mocap] = sim.palm()[0]
                break

    # 3: close with breakaway until every joint has stalled or reached its limit.
    sim.phase = "close"
    t_close0 = sim.t
    cmd = d.ctrl[scene.actuator].astype(np.float64).copy()
    active = np.zeros(scene.n_joints, dtype=bool)
    target = np.zeros(scene.n_joints)
    rate = np.zeros(scene.n_joints)
    for ch in scene.chains:
        for j, r, lim, closes in zip(ch["joints"], ch["ratio"], ch["limits"], ch["closes"]):
            if closes and r != 0:
                target[j] = lim[1] if r > 0 else lim[0]
                rate[j] = r * o.close_speed_rad_s
                active[j] = abs(target[j] - cmd[j]) > 0
    closing = active.copy()
    while active.any() and sim.t - t_close0 < o.close_timeout_s:
        step_cmd = cmd + rate * sim.dt
        cmd = np.where(active, np.where(rate > 0, np.minimum(step_cmd, target), np.maximum(step_cmd, target)), cmd)
        d.ctrl[scene.actuator] = cmd
        sim.step()
        q = sim.q()
        lag = np.where(rate >= 0, cmd - q, q - cmd)
        on_obj, on_table, _, _ = sim.contacts()
        hit = on_obj | on_table
        for ch in scene.chains:
            js = ch["joints"]
            stalled = [i for i, j in enumerate(js) if active[j] and lag[j] > o.stall_lag_rad]
            if stalled:
                i = stalled[0]
                k = max([i] + [t for t, link in enumerate(ch["links"]) if link in hit])
                dofs_before = {ch["dof"][t] for t in range(k + 1)}
                for t, j in enumerate(js):
                    if t <= k or (not ch["breakaway"][t] and ch["dof"][t] in dofs_before):
                        active[j] = False
            for j in js:
                if active[j] and cmd[j] == target[j] and abs(lag[j]) < _AT_LIMIT_RAD:
                    active[j] = False
        stopped = np.flatnonzero(closing & ~active)
        if len(stopped):
            sim.lock(stopped, np.sign(rate[stopped]))
            closing[stopped] = False
        if sim.unstable():
            return done("unstable", approach_contact=approach_contact, phase2b_ran=ran_2b)
    close_time = sim.t - t_close0
    sim.phase = "settle"
    sim.step(int(round(o.settle_s / sim.dt)))
    on_obj, _, n_closed, _ = sim.contacts()
    p0, r0 = sim.palm()
    rel0 = r0.T @ (sim.object_com() - p0)
    z0 = sim.object_com()[2]

    # 4: lift, then hold.
    sim.phase = "lift"
    t_lift0 = sim.t
    start = d.mocap_pos[scene.mocap].copy()
    n_lift = int(round(o.lift_height_m / o.lift_speed_m_s / sim.dt))
    n_hold = int(round(o.hold_s / sim.dt))
    t_loss = None
    slip = 0.0
    lost = False
    for i in range(1, n_lift + n_hold + 1):
        if i <= n_lift:
            d.mocap_pos[scene.mocap] = start + np.array([0.0, 0.0, o.lift_height_m * i / n_lift])
        elif i == n_lift + 1:
            sim.phase = "hold"
        sim.step()
        p, r = sim.palm()
        slip = float(np.linalg.norm(r.T @ (sim.object_com() - p) - rel0))
        if t_loss is None and slip > o.max_slip_m:
            t_loss = sim.t - t_lift0
        if slip > _LOST_FRACTION * o.lift_height_m:
            lost = True
            break
    if sim.unstable():
        return done("unstable", approach_contact=approach_contact, phase2b_ran=ran_2b)
    on_obj, _, n_end, obj_table = sim.contacts()
    gain = float(sim.object_com()[2] - z0)
    off_table = not obj_table and gain >= o.lift_height_m - o.max_slip_m
    if lost or not off_table:
        status = "not_held"
    elif slip > o.max_slip_m:
        status = "slipped"
    else:
        status = "held"
    return done(
        status,
        success=status == "held",
        slip_m=slip,
        height_gain_m=gain,
        n_contacts=n_end,
        n_contact_links=len(on_obj),
        n_contacts_closed=n_closed,
        t_loss_s=t_loss,
        approach_contact=approach_contact,
        phase2b_ran=ran_2b,
        close_time_s=close_time,
    )


def table_reachable(scene: Scene, hand, obj, grasp) -> bool:
    """Whether the planned motion clears the table: the hand at the initial pose (initial
    posture) and at the pre-grasp (pre-grasp DOFs), the object unperturbed, touches no table.
    Planners that know no table (GraspIt!'s, ours, as the CGDB's) also plan grasps from
    below or beside a flat object that no hand could execute on a table."""
    import mujoco

    from pfc_rs.pipeline import simulate

    m, d = scene.model, scene.data
    pose_obj, pre_dofs, _, _ = grasp_parts(grasp)
    kin0 = simulate(hand, obj, grasp)
    backoff = float(kin0.raw["backoff_m"]) if np.isfinite(kin0.raw["backoff_m"]) else 0.0
    w = scene.world_from_object
    plan = w @ pose_obj
    a = plan[:3, :3] @ np.asarray(scene.hand_desc["approach"], dtype=np.float64)
    init = plan.copy()
    init[:3, 3] -= a * backoff
    sim = _Sim(scene)
    for pose, dofs in ((init, np.asarray(kin0.raw["initial_dofs"], dtype=np.float64)), (plan, pre_dofs)):
        mujoco.mj_resetData(m, d)
        _set_free(d, scene.object_qpos, w)
        _set_free(d, scene.palm_qpos, pose)
        d.qpos[scene.joint_qpos] = np.asarray(hand._core.joint_values(dofs))
        mujoco.mj_forward(m, d)
        if sim.contacts()[1]:
            return False
    return True


def drop_test(scene: Scene, height_m: float = 0.03, duration_s: float = 1.5) -> dict:
    """The object alone (the hand parked 1 m above the table), released ``height_m`` above
    its resting pose: it must fall to the table and stay. Returns ``rest_offset_m`` (centre
    of mass height at the end minus at rest), ``speed_m_s`` (at the end), ``kinetic_j`` (max
    kinetic energy over the last 0.5 s), ``max_penetration_m`` (deepest, the landing included),
    ``final_penetration_m`` (at rest), ``energy`` (potential +
    kinetic at the start and the end, J) and ``min_z_m`` (lowest collision vertex at the
    end)."""
    import mujoco

    m, d = scene.model, scene.data
    mujoco.mj_resetData(m, d)
    sim = _Sim(scene)
    rest = scene.world_from_object.copy()
    lifted = rest.copy()
    lifted[2, 3] += height_m
    _set_free(d, scene.object_qpos, lifted)
    park = np.eye(4)
    park[2, 3] = 1.0
    _set_free(d, scene.palm_qpos, park)
    d.mocap_pos[scene.mocap] = park[:3, 3]
    d.mocap_quat[scene.mocap] = [1, 0, 0, 0]
    mujoco.mj_forward(m, d)
    com_rest = rest[:3, :3] @ scene.object_com + rest[:3, 3]
    e0 = float(d.energy[0] + d.energy[1])
    n = int(round(duration_s / sim.dt))
    tail = int(round(0.5 / sim.dt))
    ke = 0.0
    for i in range(n):
        sim.step()
        if i >= n - tail:
            ke = max(ke, float(d.energy[1]))
    v = d.qvel[m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "object_root")] :][:3]
    xo, ro = d.xpos[scene.object_body], d.xmat[scene.object_body].reshape(3, 3)
    zmin = float(min((p @ ro.T + xo)[:, 2].min() for p in scene.object_parts))
    pen = float(-d.contact.dist[: d.ncon].min()) if d.ncon else 0.0
    return {
        "rest_offset_m": float(sim.object_com()[2] - com_rest[2]),
        "speed_m_s": float(np.linalg.norm(v)),
        "final_penetration_m": pen,
        "kinetic_j": ke,
        "max_penetration_m": sim.max_pen,
        "energy": (e0, float(d.energy[0] + d.energy[1])),
        "min_z_m": zmin,
        "unstable": sim.unstable(),
    }
