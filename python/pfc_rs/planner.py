"""A grasp planner that builds a preplanned grasp database for any mesh.

In the spirit of the Eigengrasp planner behind the Columbia Grasp Database (Ciocarlie et
al.): sample approach poses (palm normal toward the object, roll, spread), run the
grasping pipeline unperturbed, score by epsilon, refine the best by a seeded hill climb over
pose and spread, and keep the top K distinct force-closure grasps. Every kept grasp is
re-simulated from its stored record (position + quaternion, DOFs, planned contacts), so a fresh simulation of the
record reproduces its stored epsilon exactly. The planned contacts are those of the first
unperturbed simulation (they decide phase 2b and the error model's rotation centre); the
stored epsilon and final DOFs are those of the simulation that uses them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pfc_rs import _core
from pfc_rs.graspdb import BARRETT, Grasp
from pfc_rs.pipeline import GraspObject, Hand, look_at_grasp, quaternion_wxyz
from pfc_rs.progress import Progress


@dataclass(frozen=True)
class PlannerOptions:
    """Search settings. Distances in metres, angles in radians."""

    samples: int = 240
    refine_rounds: int = 12
    refine_keep: int = 12
    step_m: float = 0.006
    step_rad: float = 0.2
    min_separation_m: float = 0.01
    min_separation_rad: float = 0.35
    standoff_m: float = 0.02


def _candidate(obj: GraspObject, rng: np.random.Generator, opts: PlannerOptions):
    up = obj.up
    while True:
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        if d @ up > -0.2:  # not from under the table
            break
    ext = obj.mesh.extents
    target = obj.mesh.bounds.mean(axis=0) + rng.uniform(-0.3, 0.3, 3) * ext
    reach = 0.5 * float(np.linalg.norm(ext)) + opts.standoff_m
    return dict(target=target, direction=d, roll=float(rng.uniform(0, 2 * np.pi)), spread=float(rng.uniform(0, np.pi / 2)),
                reach=reach)


def _grasp_of(c: dict):
    return look_at_grasp(c["target"], c["direction"], c["roll"], c["reach"], [c["spread"], 0.0, 0.0, 0.0])


def _record_dict(c: dict) -> tuple[dict, list[float], list[float]]:
    """The core grasp dict from the stored representation (position + unit quaternion)."""
    pose = _grasp_of(c).pose
    pos = [float(x) for x in pose[:3, 3]]
    q = quaternion_wxyz(pose[:3, :3])
    return {"position": pos, "quaternion": q, "dofs": [c["spread"], 0.0, 0.0, 0.0]}, pos, q


def _score(results) -> np.ndarray:
    return np.array([r["epsilon"] if r["status"] == "ok" and r["force_closure"] else -np.inf for r in results])


def _neighbour(c: dict, rng: np.random.Generator, opts: PlannerOptions) -> dict:
    d = c["direction"] + rng.normal(scale=opts.step_rad, size=3)
    d /= np.linalg.norm(d)
    spread = float(np.clip(c["spread"] + rng.normal(scale=opts.step_rad), 0.0, np.pi))
    return dict(target=c["target"] + rng.normal(scale=opts.step_m, size=3), direction=d,
                roll=c["roll"] + float(rng.normal(scale=opts.step_rad)), spread=spread, reach=c["reach"])


def _distinct(a: dict, b: dict, opts: PlannerOptions) -> bool:
    pa, pb = _grasp_of(a).pose, _grasp_of(b).pose
    ang = np.arccos(np.clip((np.trace(pa[:3, :3].T @ pb[:3, :3]) - 1) / 2, -1, 1))
    return (np.linalg.norm(pa[:3, 3] - pb[:3, 3]) > opts.min_separation_m or ang > opts.min_separation_rad
            or abs(a["spread"] - b["spread"]) > opts.min_separation_rad)


def plan(hand: Hand, obj: GraspObject, n_grasps: int = 5, *, seed: int = 0, options: PlannerOptions | None = None,
         object_id: str | None = None, quiet: bool | None = None) -> list[Grasp]:
    """Plan ``n_grasps`` distinct force-closure grasps of ``obj``, best epsilon first.

    Deterministic for a seed: candidates come from ``numpy.random.default_rng(seed)`` and are
    simulated in parallel (rayon) with results in input order. Returns grasp-database
    records (:class:`pfc_rs.graspdb.Grasp`) with pre-grasp pose, DOFs, final DOFs, planned
    contacts and their links, and the planned epsilon. Fewer than ``n_grasps`` come back
    only when the object has no more distinct force-closure grasps in the search.
    """
    opts = options or PlannerOptions()
    if n_grasps < 1:
        raise ValueError(f"n_grasps must be >= 1, got {n_grasps}")
    rng = np.random.default_rng(seed)
    core_hand, core_obj = hand._core, obj._core
    with Progress(1 + opts.refine_rounds + 1, "planner rounds", quiet=quiet) as bar:
        cands = [_candidate(obj, rng, opts) for _ in range(opts.samples)]
        scores = _score(_core.simulate_grasps(core_hand, core_obj, [_grasp_of(c).to_core() for c in cands]))
        bar.update()
        # Hill climb: the best few each try one neighbour per round and keep it if better.
        order = np.argsort(-scores, kind="stable")[: opts.refine_keep]
        elite = [(float(scores[i]), cands[i]) for i in order if np.isfinite(scores[i])]
        for _ in range(opts.refine_rounds):
            props = [_neighbour(c, rng, opts) for _, c in elite]
            ps = _score(_core.simulate_grasps(core_hand, core_obj, [_grasp_of(c).to_core() for c in props]))
            elite = [(float(s), p) if s > e else (e, c) for (e, c), p, s in zip(elite, props, ps)]
            bar.update()
        pool = sorted(elite + [(float(scores[i]), cands[i]) for i in range(len(cands)) if np.isfinite(scores[i])],
                      key=lambda t: -t[0])
        kept: list[dict] = []
        for _, c in pool:
            if all(_distinct(c, k, opts) for k in kept):
                kept.append(c)
            if len(kept) >= 2 * n_grasps:
                break
        # Re-simulate from the stored representation: what the database holds is what runs.
        recs = [_record_dict(c) for c in kept]
        first = _core.simulate_grasps(core_hand, core_obj, [r[0] for r in recs])
        for (d, _, _), r in zip(recs, first):
            d["contacts"] = np.ascontiguousarray(r["contacts"]["points"], dtype=np.float64).reshape(-1, 3)
            d["contact_links"] = [int(k) for k in r["contacts"]["links"]]
        results = _core.simulate_grasps(core_hand, core_obj, [r[0] for r in recs])
        bar.update()
    out: list[Grasp] = []
    ranked = sorted(zip(recs, results), key=lambda t: -(t[1]["epsilon"] if t[1]["force_closure"] else -np.inf))
    for (d, pos, q), r in ranked:
        if r["status"] != "ok" or not r["force_closure"] or len(d["contact_links"]) == 0 or len(out) >= n_grasps:
            continue
        out.append(Grasp(
            grasp_id=f"{object_id or obj.name}_{len(out):03d}",
            object_id=object_id or obj.name,
            hand=BARRETT,
            pregrasp_position_m=pos,
            pregrasp_quaternion_wxyz=q,
            pregrasp_dofs=[float(x) for x in d["dofs"]],
            final_dofs=[float(x) for x in r["dofs"]],
            planned_contacts_m=[[float(v) for v in p] for p in d["contacts"]],
            planned_contact_links=list(d["contact_links"]),
            planned_epsilon=float(r["epsilon"]),
            source=f"pfc_rs.plan(seed={seed})",
        ))
    return out


def replay(hand: Hand, obj: GraspObject, grasp: Grasp) -> dict:
    """Simulate a stored record unperturbed (as the planner did) and return the raw result."""
    d = {"position": list(grasp.pregrasp_position_m), "quaternion": list(grasp.pregrasp_quaternion_wxyz),
         "dofs": list(grasp.pregrasp_dofs)}
    if grasp.planned_contacts_m:
        d["contacts"] = np.asarray(grasp.planned_contacts_m, dtype=np.float64).reshape(-1, 3)
        d["contact_links"] = [int(k) for k in (grasp.planned_contact_links or [-1] * len(grasp.planned_contacts_m))]
    return _core.simulate_grasps(hand._core, obj._core, [d])[0]
