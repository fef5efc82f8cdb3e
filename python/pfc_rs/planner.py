"""Grasp planners that build a preplanned grasp database for any mesh.

Two methods, ``plan(..., method=...)``:

``"eigengrasp"`` (the default): the Eigengrasp planner behind the Columbia Grasp Database
(Ciocarlie & Allen, IJRR 2009), reimplemented in Rust from GraspIt!'s published algorithm
(``rust/src/planner``): simulated annealing (GraspIt!'s ``ANNEAL_DEFAULT`` schedule, steps
30,000 to 70,000 as its planner dialog runs it) over the palm pose relative to the object
(GraspIt!'s axis-angle parametrisation and ranges) and the Barrett's two eigengrasp
amplitudes, minimising the guided potential-quality energy measured at the hand's 19
virtual contacts; interpenetrating states are rejected. Each run keeps its 20 best distinct
pre-grasps (GraspIt!'s list, distance 0.2). Every pre-grasp is then closed (phase 3 with
breakaway, GraspIt!'s autoGrasp) to its final grasp, as the CGDB made its final grasps; the
top K force-closure final grasps by epsilon are the database records. A record stores the
pre-grasp (palm pose, DOFs), the final grasp (palm pose, DOFs, contacts and their links,
epsilon) and its annealing energy; whether it is a fingertip grasp follows from its contact
links, so the pose-error pipeline's phase 2b follows the paper's rule. :func:`replay`
reproduces the stored epsilon bit for bit.

``"sampling"``: the earlier planner, in the spirit of the Eigengrasp planner but not it:
sampled approach poses (palm normal toward the object, roll, spread), the whole pipeline
unperturbed, a seeded hill climb over pose and spread; it finds power grasps (the palm
approaches to contact) and is kept for comparison. Its records replay through the whole
pipeline.

Both are deterministic for a seed and any thread count.

On a table (``plan(..., support_plane=True)``, ``pfc plan --table``): the object rests on a
support plane in its stable pose (normal ``obj.up``, the plane through its lowest vertex)
and the table is an obstacle, as a table body in a GraspIt! world is (GraspIt!'s
``SearchEnergy::legal`` is ``World::noCollision(hand)``: a hand touching any body is
illegal; its energies are measured to the target object only). The Eigengrasp search
rejects every state with a link below the plane; the final grasps close with the pipeline's
support plane (fingers stop on it; its contacts are not grasp contacts); and a grasp is
kept only when the whole pipeline can start it: the hand at phase 1a's initial pose clears
the table too (GraspIt! checks only the states it visits; the pose-error pipeline starts
backed off along the approach, and the error model's in-plane motions keep every height, so
one check holds for every pose of the grid). The sampling planner runs every simulation on
the table and rejects pre-grasps below it. Each record stores the table (:data:`pfc_rs.graspdb.SUPPORT_PLANE_KEY`), so the
grid, :func:`replay` and the lift test use the same one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pfc_rs import _core
from pfc_rs.graspdb import HAND_SHA256_KEY, SUPPORT_PLANE_KEY, Grasp
from pfc_rs.graspdb import support_plane as record_support_plane
from pfc_rs.pipeline import GraspObject, Hand, look_at_grasp, look_at_pose, pose_matrix, quaternion_wxyz
from pfc_rs.progress import Progress

#: The planners, ``plan(..., method=...)``; the first is the default.
METHODS = ("eigengrasp", "sampling")
#: How an Eigengrasp record's final grasp was made (its ``metadata["final"]``).
FINAL_FROM_PREGRASP = "autograsp_from_pregrasp"


@dataclass(frozen=True)
class EigengraspOptions:
    """Eigengrasp planner settings (defaults: GraspIt!'s planner dialog; see the module doc).

    ``max_steps``: the annealing step a run ends at (runs start at step 30,000, so the
    default is 40,000 steps); ``runs``: independent annealing runs, each with its own seed,
    run in parallel (GraspIt!'s planner makes one); ``energy``: ``guided_potential_quality``
    (GraspIt!'s default), ``potential_quality`` or ``contact``.
    """

    max_steps: int = _core.PLANNER_MAX_STEPS
    runs: int = 1
    energy: str = "guided_potential_quality"


@dataclass(frozen=True)
class PlannerOptions:
    """Sampling planner settings. Distances in metres, angles in radians."""

    samples: int = 240
    refine_rounds: int = 12
    refine_keep: int = 12
    step_m: float = 0.006
    step_rad: float = 0.2
    min_separation_m: float = 0.01
    min_separation_rad: float = 0.35
    standoff_m: float = 0.02


def _held_dofs(hand: Hand) -> list[int]:
    """DOFs the sampling planner samples (those the hand holds while closing: the Barrett
    spread); the closing DOFs start at their minimum."""
    return [i for i, c in enumerate(hand._core.dof_closes) if not c]


def _dofs_of(hand: Hand, held: list[float]) -> list[float]:
    lim = np.asarray(hand.dof_limits)
    d = [float(lo) for lo in lim[:, 0]]
    for i, v in zip(_held_dofs(hand), held):
        d[i] = float(v)
    return d


def _candidate(obj: GraspObject, rng: np.random.Generator, opts: PlannerOptions, hand: Hand):
    up = obj.up
    while True:
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        if d @ up > -0.2:  # not from under the table
            break
    ext = obj.mesh.extents
    target = obj.mesh.bounds.mean(axis=0) + rng.uniform(-0.3, 0.3, 3) * ext
    reach = 0.5 * float(np.linalg.norm(ext)) + opts.standoff_m
    roll = float(rng.uniform(0, 2 * np.pi))
    lim = np.asarray(hand.dof_limits)
    # held DOFs (the Barrett spread) over the lower half of their range
    held = [float(rng.uniform(lim[i, 0], lim[i, 0] + 0.5 * (lim[i, 1] - lim[i, 0]))) for i in _held_dofs(hand)]
    return dict(target=target, direction=d, roll=roll, spread=held, reach=reach, dofs=_dofs_of(hand, held))


def _pose_of(c: dict) -> np.ndarray:
    return look_at_pose(c["target"], c["direction"], c["roll"], c["reach"])


def _record_dict(c: dict, hand: Hand) -> tuple[dict, list[float], list[float]]:
    """The core grasp dict from the stored representation (position + unit quaternion)."""
    g = look_at_grasp(c["target"], c["direction"], c["roll"], c["reach"], c["dofs"], hand=hand)
    return g.to_core(), list(g.pregrasp_position_m), list(g.pregrasp_quaternion_wxyz)


def _score(results) -> np.ndarray:
    return np.array([r["epsilon"] if r["status"] == "ok" and r["force_closure"] else -np.inf for r in results])


def _neighbour(c: dict, rng: np.random.Generator, opts: PlannerOptions, hand: Hand) -> dict:
    d = c["direction"] + rng.normal(scale=opts.step_rad, size=3)
    d /= np.linalg.norm(d)
    lim = np.asarray(hand.dof_limits)
    held = [
        float(np.clip(v + rng.normal(scale=opts.step_rad), lim[i, 0], lim[i, 1]))
        for i, v in zip(_held_dofs(hand), c["spread"])
    ]
    return dict(
        target=c["target"] + rng.normal(scale=opts.step_m, size=3),
        direction=d,
        roll=c["roll"] + float(rng.normal(scale=opts.step_rad)),
        spread=held,
        reach=c["reach"],
        dofs=_dofs_of(hand, held),
    )


def _distinct(a: dict, b: dict, opts: PlannerOptions) -> bool:
    pa, pb = _pose_of(a), _pose_of(b)
    ang = np.arccos(np.clip((np.trace(pa[:3, :3].T @ pb[:3, :3]) - 1) / 2, -1, 1))
    return (
        np.linalg.norm(pa[:3, 3] - pb[:3, 3]) > opts.min_separation_m
        or ang > opts.min_separation_rad
        or any(abs(x - y) > opts.min_separation_rad for x, y in zip(a["spread"], b["spread"]))
    )


def table_up(obj: GraspObject, support_plane) -> list[float] | None:
    """The unit table normal of ``plan(..., support_plane=...)``: None for None/False (no
    table), ``obj.up`` for True, else the given 3-vector (object frame)."""
    if support_plane is None or support_plane is False:
        return None
    try:
        u = np.asarray(obj.up if support_plane is True else support_plane, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        u = np.zeros(0)
    if u.shape != (3,) or not np.isfinite(u).all() or not np.linalg.norm(u) > 0:
        raise ValueError(
            f"support_plane must be True, False or a non-zero finite 3-vector (the table's normal), "
            f"got {support_plane!r}"
        )
    return [float(x) for x in u / np.linalg.norm(u)]


def _table_meta(obj: GraspObject, up: list[float] | None) -> dict:
    if up is None:
        return {}
    u, off = _core.support_plane_under(obj._core, up)
    return {SUPPORT_PLANE_KEY: {"up": [float(x) for x in u], "offset_m": float(off)}}


def _table_options(up: list[float] | None, **kw) -> dict | None:
    d = dict(kw, support_plane=True) if up is not None else dict(kw)
    return d or None


def plan(
    hand: Hand,
    obj: GraspObject,
    n_grasps: int = 5,
    *,
    seed: int = 0,
    method: str = METHODS[0],
    options: EigengraspOptions | PlannerOptions | None = None,
    object_id: str | None = None,
    quiet: bool | None = None,
    support_plane=None,
) -> list[Grasp]:
    """Plan ``n_grasps`` distinct force-closure grasps of ``obj``, best epsilon first.

    ``method``: ``"eigengrasp"`` (default; ``options``: :class:`EigengraspOptions`) or
    ``"sampling"`` (:class:`PlannerOptions`); see the module doc. ``support_plane``: True
    plans on a table under the object resting with normal ``obj.up`` (a 3-vector: that
    normal instead; None/False: no table, as the CGDB); see the module doc. Returns grasp-database
    records (:class:`pfc_rs.graspdb.Grasp`) with pre-grasp pose and DOFs, final DOFs, planned
    contacts and their links, and the planned epsilon. Fewer than ``n_grasps`` come back
    only when the search found no more distinct force-closure grasps. Deterministic for a
    seed and any thread count.
    """
    if n_grasps < 1:
        raise ValueError(f"n_grasps must be >= 1, got {n_grasps}")
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    up = table_up(obj, support_plane)
    if method == "eigengrasp":
        opts = options or EigengraspOptions()
        if not isinstance(opts, EigengraspOptions):
            raise TypeError(f"method 'eigengrasp' takes EigengraspOptions, got {type(opts).__name__}")
        return _plan_eigengrasp(hand, obj, n_grasps, seed, opts, object_id, quiet, up)
    opts = options or PlannerOptions()
    if not isinstance(opts, PlannerOptions):
        raise TypeError(f"method 'sampling' takes PlannerOptions, got {type(opts).__name__}")
    return _plan_sampling(hand, obj, n_grasps, seed, opts, object_id, quiet, up)


def _state_distance(a: np.ndarray, b: np.ndarray, max_radius_m: float) -> float:
    """GraspIt!'s state distance of two palm poses: max(translation / max radius,
    0.5 * rotation angle / pi)."""
    d = float(np.linalg.norm(a[:3, 3] - b[:3, 3])) / max_radius_m
    ang = float(np.arccos(np.clip((np.trace(a[:3, :3].T @ b[:3, :3]) - 1) / 2, -1, 1)))
    return max(d, 0.5 * ang / np.pi)


def is_fingertip_grasp(hand: Hand, contact_links) -> bool:
    """True when every contact is on a fingertip (most distal) link: no phase 2b (the
    paper's rule). False without contacts."""
    tips = set(hand._core.fingertips)
    links = [int(k) for k in contact_links]
    return bool(links) and all(k in tips for k in links)


def _plan_eigengrasp(
    hand: Hand,
    obj: GraspObject,
    n_grasps: int,
    seed: int,
    opts: EigengraspOptions,
    object_id: str | None,
    quiet: bool | None,
    up: list[float] | None = None,
) -> list[Grasp]:
    if not (isinstance(opts.runs, int) and opts.runs >= 1):
        raise ValueError(f"EigengraspOptions.runs must be an integer >= 1, got {opts.runs!r}")
    d = hand.to_dict()
    missing = [
        what
        for what, key in (("eigengrasps", "eigengrasps"), ("virtual contacts", "virtual_contacts"))
        if not d.get(key)
    ]
    if missing:
        # URDF and MJCF hands (grippers among them) carry neither; GraspIt! robots and the Barrett do.
        raise ValueError(
            f"hand {hand.name!r} has no {' and no '.join(missing)}: the Eigengrasp planner searches "
            "eigengrasp amplitudes scored at virtual contacts; give them in the hand description "
            "(pfc_rs.hands) or plan with method='sampling' (pfc plan --planner sampling)"
        )
    with Progress(1, "eigengrasp planner", quiet=quiet) as bar:
        out = _core.plan_eigengrasp(
            hand._core, obj._core, int(opts.max_steps), int(opts.runs), int(seed), opts.energy, None, up
        )
        bar.update()
    oid = object_id or obj.name
    # Close from the stored representation (position + unit quaternion): what the database
    # holds is what replays, bit for bit.
    recs = []
    for s in out["solutions"]:
        pre = np.asarray(s["palm_pose"])
        pos, q = [float(x) for x in pre[:3, 3]], quaternion_wxyz(pre[:3, :3])
        recs.append(
            (s, pos, q, {"position_m": pos, "quaternion_wxyz": q, "pregrasp_dofs": [float(x) for x in s["dofs"]]})
        )
    grasps = [r[3] for r in recs]
    finals = (
        _core.simulate_grasps(hand._core, obj._core, grasps, _table_options(up, from_pregrasp=True), up) if recs else []
    )
    # On a table: the whole pipeline must be able to start the grasp (phase 1a's initial pose
    # clears the table; see the module doc).
    starts = (
        [
            r["status"] != "initial_pose_in_collision"
            for r in _core.simulate_grasps(hand._core, obj._core, grasps, _table_options(up), up)
        ]
        if recs and up is not None
        else [True] * len(recs)
    )
    cands = []
    for i, (rec, f) in enumerate(zip(recs, finals)):
        if f["status"] != "ok" or not f["force_closure"] or len(f["contacts"]["links"]) == 0 or not starts[i]:
            continue
        cands.append((-float(f["epsilon"]), float(rec[0]["energy"]), i, rec, f))
    cands.sort(key=lambda t: t[:3])
    radius = obj.max_radius_m
    kept: list[tuple] = []
    for *_, rec, f in cands:
        pose = np.asarray(rec[0]["palm_pose"])
        if all(
            _state_distance(pose, np.asarray(k[0]["palm_pose"]), radius) >= _core.PLANNER_UNIQUE_DISTANCE
            for k, _ in kept
        ):
            kept.append((rec, f))
        if len(kept) == n_grasps:
            break
    records = []
    table = _table_meta(obj, up)
    for (s, pos, q, _), f in kept:
        fin = np.asarray(f["palm_pose"])
        links = [int(k) for k in f["contacts"]["links"]]
        records.append(
            Grasp(
                grasp_id=f"{oid}_{len(records):03d}",
                object_id=oid,
                hand=hand.record_name,
                pregrasp_position_m=pos,
                pregrasp_quaternion_wxyz=q,
                pregrasp_dofs=[float(x) for x in s["dofs"]],
                final_dofs=[float(x) for x in f["dofs"]],
                final_position_m=[float(x) for x in fin[:3, 3]],
                final_quaternion_wxyz=quaternion_wxyz(fin[:3, :3]),
                planned_contacts_m=[[float(v) for v in p] for p in f["contacts"]["points"]],
                planned_contact_links=links,
                planned_epsilon=float(f["epsilon"]),
                energy=float(s["energy"]),
                source=f"pfc_rs.plan(method=eigengrasp, seed={seed})",
                metadata={
                    "planner": "eigengrasp",
                    "final": FINAL_FROM_PREGRASP,
                    "energy_type": out["energy"],
                    "max_steps": int(opts.max_steps),
                    "runs": int(opts.runs),
                    "seed": int(seed),
                    "annealing_step": int(s["step"]),
                    "run": int(s["run"]),
                    "amplitudes": [float(a) for a in s["amplitudes"]],
                    "fingertip": is_fingertip_grasp(hand, links),
                    HAND_SHA256_KEY: hand.sha256,
                    "final_joints": [float(x) for x in f["joints"]],
                    **table,
                },
            )
        )
    return records


def _plan_sampling(
    hand: Hand,
    obj: GraspObject,
    n_grasps: int,
    seed: int,
    opts: PlannerOptions,
    object_id: str | None,
    quiet: bool | None,
    up: list[float] | None = None,
) -> list[Grasp]:
    rng = np.random.default_rng(seed)
    core_hand, core_obj = hand._core, obj._core
    sim_opts, table = _table_options(up), _table_meta(obj, up)

    def simulate_all(grasps):
        results = _core.simulate_grasps(core_hand, core_obj, grasps, sim_opts, up)
        if up is None:
            return results
        # On a table a pre-grasp below it is illegal, as in the Eigengrasp search (the
        # pipeline would stop on the table short of it; the record would hold a pose no hand
        # can take).
        out = []
        for g, r in zip(grasps, results):
            pose = pose_matrix(g["position_m"], g["quaternion_wxyz"])
            joints = core_hand.joint_values(np.asarray(g["pregrasp_dofs"], dtype=np.float64))
            below = not _core.hand_clearance(core_hand, core_obj, up, pose, np.asarray(joints)) >= 0.0
            out.append(dict(r, status="pregrasp_below_table", force_closure=False) if below else r)
        return out

    with Progress(1 + opts.refine_rounds + 1, "planner rounds", quiet=quiet) as bar:
        cands = [_candidate(obj, rng, opts, hand) for _ in range(opts.samples)]
        scores = _score(simulate_all([_record_dict(c, hand)[0] for c in cands]))
        bar.update()
        # Hill climb: the best few each try one neighbour per round and keep it if better.
        order = np.argsort(-scores, kind="stable")[: opts.refine_keep]
        elite = [(float(scores[i]), cands[i]) for i in order if np.isfinite(scores[i])]
        for _ in range(opts.refine_rounds):
            props = [_neighbour(c, rng, opts, hand) for _, c in elite]
            ps = _score(simulate_all([_record_dict(c, hand)[0] for c in props]))
            elite = [(float(s), p) if s > e else (e, c) for (e, c), p, s in zip(elite, props, ps)]
            bar.update()
        pool = sorted(
            elite + [(float(scores[i]), cands[i]) for i in range(len(cands)) if np.isfinite(scores[i])],
            key=lambda t: -t[0],
        )
        kept: list[dict] = []
        for _, c in pool:
            if all(_distinct(c, k, opts) for k in kept):
                kept.append(c)
            if len(kept) >= 2 * n_grasps:
                break
        # Re-simulate from the stored representation: what the database holds is what runs.
        recs = [_record_dict(c, hand) for c in kept]
        first = simulate_all([r[0] for r in recs])
        for (d, _, _), r in zip(recs, first):
            d["contact_points_m"] = [[float(v) for v in p] for p in r["contacts"]["points"]]
            d["contact_links"] = [int(k) for k in r["contacts"]["links"]]
        results = simulate_all([r[0] for r in recs])
        bar.update()
    out: list[Grasp] = []
    ranked = sorted(zip(recs, results), key=lambda t: -(t[1]["epsilon"] if t[1]["force_closure"] else -np.inf))
    for (d, pos, q), r in ranked:
        if r["status"] != "ok" or not r["force_closure"] or len(d["contact_links"]) == 0 or len(out) >= n_grasps:
            continue
        out.append(
            Grasp(
                grasp_id=f"{object_id or obj.name}_{len(out):03d}",
                object_id=object_id or obj.name,
                hand=hand.record_name,
                pregrasp_position_m=pos,
                pregrasp_quaternion_wxyz=q,
                pregrasp_dofs=[float(x) for x in d["pregrasp_dofs"]],
                final_dofs=[float(x) for x in r["dofs"]],
                final_position_m=[float(x) for x in np.asarray(r["palm_pose"])[:3, 3]],
                final_quaternion_wxyz=quaternion_wxyz(np.asarray(r["palm_pose"])[:3, :3]),
                planned_contacts_m=d["contact_points_m"],
                planned_contact_links=list(d["contact_links"]),
                planned_epsilon=float(r["epsilon"]),
                source=f"pfc_rs.plan(method=sampling, seed={seed})",
                metadata={
                    "planner": "sampling",
                    "fingertip": is_fingertip_grasp(hand, d["contact_links"]),
                    HAND_SHA256_KEY: hand.sha256,
                    "final_joints": [float(x) for x in r["joints"]],
                    **table,
                },
            )
        )
    return out


def replay(hand: Hand, obj: GraspObject, grasp: Grasp) -> dict:
    """Simulate a stored record unperturbed, as its planner made its final grasp, and return
    the raw result: an Eigengrasp record closes from its pre-grasp (``metadata["final"]``),
    any other runs the whole pipeline; a record planned on a table replays on it."""
    d = grasp.to_core()
    table = record_support_plane(grasp)
    up = None if table is None else [float(x) for x in table[0]]
    opts = _table_options(up, **({"from_pregrasp": True} if grasp.metadata.get("final") == FINAL_FROM_PREGRASP else {}))
    return _core.simulate_grasps(hand._core, obj._core, [d], opts, up)[0]
