"""A benchmark suite of what users run: per-phase cost of one simulation and grid throughput
on every built-in object kind plus generated hard cases, for several grasp types.

    python benches/bench_suite.py [--poses 400] [--mode fc|epsilon] [--grid] [--objects KIND ...] [--json out.json]
        [--grasps grasps.json]

Objects: every kind of ``pfc_rs.datasets`` (21) plus a torus (9.2k triangles), the built-in
mallet subdivided twice (19k triangles), a thin plate, the mallet meshed as long strips
(37k triangles, the mallet's grasps), a torus knot (17k), a bumpy ball (82k small triangles)
and an ellipsoid of long tilted bands (34k). Grasp types per object: the
Eigengrasp planner's best (usually fingertip), the sampling planner's best (power grasp),
and an oblique grasp (the sampling planner's best turned 35 deg about the palm's x axis and
re-aimed at the object centre). For each grasp: ``--poses`` simulations at poses drawn from
the paper's error ranges (seeded), single-threaded, with per-phase wall times from the
simulator (closing casts = phases 1a-3, contacts, quality); median and worst over the suite
per phase. Quality: ``--mode epsilon`` (default) the simulator's exact epsilon; ``--mode fc``
the grid's fc test instead, timed from Python (contact wrenches + ``pfc_rs.fc``, so a few us
of call overhead are included). ``--grid``: also one full 18,081-pose fc grid per grasp on all cores (wall
seconds), the issue's <= 5 s goal.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np
import pfc_rs
import trimesh
from pfc_rs import _core, datasets, grid
from pfc_rs.graspdb import Grasp
from pfc_rs.pipeline import GraspObject, Hand
from pfc_rs.planner import EigengraspOptions, PlannerOptions, plan


def torus_knot(p: int = 2, q: int = 3, n: int = 360, m: int = 24) -> trimesh.Trimesh:
    """A (p, q) torus knot (ring 50 mm, swing 20 mm) as a tube of radius 9 mm: curved, closed,
    passing near itself."""
    big, small, tube = 0.05, 0.02, 0.009
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)

    def curve(t):
        r = big + small * np.cos(q * t)
        return np.stack([r * np.cos(p * t), r * np.sin(p * t), small * np.sin(q * t)], -1)

    c = curve(t)
    tangent = curve(t + 1e-4) - curve(t - 1e-4)
    tangent /= np.linalg.norm(tangent, axis=1)[:, None]
    normal = np.cross(tangent, [0.0, 0.0, 1.0])
    normal /= np.linalg.norm(normal, axis=1)[:, None]
    binormal = np.cross(tangent, normal)
    a = np.linspace(0, 2 * np.pi, m, endpoint=False)
    ring = np.cos(a)[None, :, None] * normal[:, None, :] + np.sin(a)[None, :, None] * binormal[:, None, :]
    v = (c[:, None, :] + tube * ring).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(n), np.arange(m), indexing="ij")
    a0, a1 = i * m + j, i * m + (j + 1) % m
    b0, b1 = ((i + 1) % n) * m + j, ((i + 1) % n) * m + (j + 1) % m
    f = np.concatenate([np.stack([a0, b0, a1], -1).reshape(-1, 3), np.stack([a1, b0, b1], -1).reshape(-1, 3)])
    mesh = trimesh.Trimesh(v, f, process=True)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def bumpy_ball(subdivisions: int = 6) -> trimesh.Trimesh:
    """A 45 mm ball with +-10 % bumps, finely meshed (82k triangles of ~1 mm at 6 subdivisions)."""
    s = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
    v = s.vertices
    theta, phi = np.arccos(np.clip(v[:, 2], -1, 1)), np.arctan2(v[:, 1], v[:, 0])
    r = 0.045 * (1 + 0.10 * np.sin(5 * theta) * np.sin(4 * phi))
    return trimesh.Trimesh(v * r[:, None], s.faces)


def hard_cases() -> dict[str, trimesh.Trimesh]:
    torus = trimesh.creation.torus(major_radius=0.06, minor_radius=0.018, major_sections=96, minor_sections=48)
    mallet = datasets.get("mallet").mesh.subdivide().subdivide()
    plate = trimesh.creation.box(extents=[0.16, 0.10, 0.006])
    # The mallet meshed as CAD exports mesh round parts: 12.5x the segments around, so its
    # handle and head are 400 strips as long as they are (222 mm by 0.24 mm).
    strips = datasets.make("mallet", resolution=12.5).mesh
    # An ellipsoid (30 x 50 x 80 mm) of 16 bands by 600 sectors: long thin triangles that no
    # triangle is much longer than (so none is split), tilted off the axes all around.
    band = trimesh.creation.uv_sphere(radius=1.0, count=[16, 600])
    ellipsoid = trimesh.Trimesh(band.vertices * [0.03, 0.05, 0.08], band.faces)
    knot, bumpy = torus_knot(), bumpy_ball()
    return {
        "torus_9k": torus,
        f"mallet_{len(mallet.faces) // 1000}k": mallet,
        "thin_plate": plate,
        f"mallet_strips_{len(strips.faces) // 1000}k": strips,
        f"knot_{len(knot.faces) // 1000}k": knot,
        f"bumpy_{len(bumpy.faces) // 1000}k": bumpy,
        f"ellipsoid_strips_{len(ellipsoid.faces) // 1000}k": ellipsoid,
    }


# Hard cases that take the grasps planned on another suite object of the same geometry (the
# planners are slow on meshes of long strips, and the grasps are the same).
GRASPS_FROM = {"mallet_strips_37k": "mallet"}


def suite_grasps(hand, name: str, obj: GraspObject, planned: dict) -> dict:
    """The suite's grasps of one object: the Eigengrasp planner's best, the sampling planner's
    best (power) and its oblique turn; ``planned`` holds those of the objects before it."""
    if name in GRASPS_FROM:
        return planned[GRASPS_FROM[name]]
    grasps = {}
    eg = plan(hand, obj, 1, seed=0, options=EigengraspOptions(), quiet=True)
    if eg:
        grasps["eigengrasp"] = eg[0]
    sp = plan(hand, obj, 1, seed=0, method="sampling", options=PlannerOptions(), quiet=True)
    if sp:
        grasps["power"] = sp[0]
        grasps["oblique"] = oblique(sp[0], obj)
    planned[name] = grasps
    return grasps


def oblique(g, obj: GraspObject):
    """The grasp turned 35 deg about the palm's x axis through the object's box centre."""
    p = g.pregrasp_pose
    c = obj.mesh.bounds.mean(axis=0)
    r = trimesh.transformations.rotation_matrix(np.radians(35.0), p[:3, 0], point=c)
    return type(g).from_pose(
        r @ p, g.pregrasp_dofs, hand=g.hand, grasp_id=g.grasp_id + "_oblique", object_id=g.object_id
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, default=400)
    ap.add_argument("--mode", choices=["epsilon", "fc"], default="epsilon")
    ap.add_argument("--grid", action="store_true")
    ap.add_argument("--objects", nargs="*", default=None)
    ap.add_argument("--json", default=None)
    ap.add_argument(
        "--grasps",
        default=None,
        help="JSON file of the suite's grasps: read when it exists (two builds then evaluate the "
        "same grasps, whatever their planners make), else written after planning",
    )
    args = ap.parse_args()
    hand = Hand.barrett()
    hand_mu = 2.0  # the Barrett's friction on every link (Friction::Hand), as the grid uses it
    meshes = {n: datasets.get(n) for n in datasets.names()}
    objs = {n: GraspObject.from_mesh(b.mesh, n, up=b.up) for n, b in meshes.items()}
    for n, m in hard_cases().items():
        objs[n] = GraspObject.from_mesh(m, n, up=[0, 0, 1])
    if args.objects:
        keep = set(args.objects) | {GRASPS_FROM[n] for n in args.objects if n in GRASPS_FROM}
        objs = {n: o for n, o in objs.items() if n in keep}
    rng = np.random.default_rng(0)
    lim = np.array(
        [
            _core.GRID_XY_HALF_RANGE_MM * 1e-3,
            _core.GRID_XY_HALF_RANGE_MM * 1e-3,
            np.radians(_core.GRID_THETA_HALF_RANGE_DEG),
        ]
    )
    perts = rng.uniform(-1, 1, size=(args.poses, 3)) * lim
    rows = []
    planned: dict = {}
    stored = None
    if args.grasps and os.path.exists(args.grasps):
        with open(args.grasps) as f:
            stored = {n: {k: Grasp.from_dict(d) for k, d in gs.items()} for n, gs in json.load(f).items()}
    for name, obj in objs.items():
        grasps = stored[name] if stored and name in stored else suite_grasps(hand, name, obj, planned)
        planned[name] = grasps
        if args.objects and name not in args.objects:
            continue
        for kind, g in grasps.items():
            t = {k: [] for k in ("closing", "contacts", "quality", "total")}
            for p in perts:
                r = _core.simulate(
                    hand._core,
                    obj._core,
                    g.to_core(),
                    tuple(p),
                    up=[float(u) for u in obj.up],
                    options={"timing": True, "compute_quality": args.mode == "epsilon"},
                )
                ts = dict(r["times"])
                if args.mode == "fc" and r["status"] == "ok":
                    t0 = time.perf_counter()
                    c = r["contacts"]
                    w = pfc_rs.contact_wrenches(
                        c["points"],
                        c["normals"],
                        mu=hand_mu,
                        center=obj._core.cog,
                        radius=float(obj._core.max_radius_m),
                    )
                    pfc_rs.fc(w)
                    ts["quality_ns"] = (time.perf_counter() - t0) * 1e9
                closing = sum(ts[k] for k in ("phase1a_ns", "phase1b_ns", "phase2a_ns", "phase2b_ns", "phase3_ns"))
                t["closing"].append(closing / 1e3)
                t["contacts"].append(ts["contacts_ns"] / 1e3)
                t["quality"].append(ts["quality_ns"] / 1e3)
                t["total"].append((closing + ts["contacts_ns"] + ts["quality_ns"]) / 1e3)
            row = {"object": name, "grasp": kind, "triangles": int(len(obj.mesh.faces))}
            row.update({f"{k}_us": float(np.median(v)) for k, v in t.items()})
            if args.grid:
                t0 = time.perf_counter()
                grid.evaluate(hand, obj, [g], grid.ErrorModel(), progress=False)
                row["grid_fc_s"] = time.perf_counter() - t0
            rows.append(row)
            print(json.dumps(row), flush=True)
    if args.grasps and stored is None:
        with open(args.grasps, "w") as f:
            json.dump({n: {k: g.to_dict() for k, g in gs.items()} for n, gs in planned.items()}, f)
    tot = np.array([r["total_us"] for r in rows])
    print(
        f"simulation (median over poses, {args.mode} mode): median {np.median(tot):.0f} us, worst {tot.max():.0f} us "
        f"({rows[int(tot.argmax())]['object']} / {rows[int(tot.argmax())]['grasp']})"
    )
    for k in ("closing_us", "contacts_us", "quality_us"):
        v = np.array([r[k] for r in rows])
        print(f"  {k}: median {np.median(v):.0f}, worst {v.max():.0f}")
    if args.grid:
        gs = np.array([r["grid_fc_s"] for r in rows])
        print(f"18,081-pose fc grid: median {np.median(gs):.2f} s, worst {gs.max():.2f} s")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(
                {
                    "meta": {
                        "date": time.strftime("%Y-%m-%d %H:%M"),
                        "machine": platform.platform(),
                        "poses": args.poses,
                        "mode": args.mode,
                    },
                    "rows": rows,
                },
                f,
                indent=2,
            )


if __name__ == "__main__":
    main()
