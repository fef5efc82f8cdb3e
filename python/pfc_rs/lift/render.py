"""Headless renders of lift trials with MuJoCo's offscreen renderer: a 4-frame strip (PNG)
and a short clip (GIF) of one trial.

MuJoCo picks its OpenGL backend when it is first imported (``MUJOCO_GL``), so each render
runs in a fresh Python process (``python -m pfc_rs.lift.render JOB``), trying ``MUJOCO_GL``
if set, else EGL then OSMesa. Never a display. Without a working backend the render is
skipped with a message saying what to install (Debian: ``libegl1`` or ``libosmesa6``).
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import tempfile
from pathlib import Path

#: Backends tried in order when MUJOCO_GL is not set.
BACKENDS = ("egl", "osmesa")
#: Frames per second of the clip (one frame every 1/FPS s of simulated time).
FPS = 10


def render_trial(
    loaded, grasp, perturbation, png, gif=None, *, options=None, cache=None, title: str = "", timeout_s: float = 900.0
) -> dict:
    """Render one trial of ``grasp`` on the object ``loaded`` (a
    :class:`pfc_rs.objects.LoadedObject`) at ``perturbation`` = (dx_m, dy_m, dtheta_rad) to a
    4-frame strip ``png`` (end of approach, closed, mid-lift, end of hold) and, optionally,
    a clip ``gif``. Returns ``{"png", "gif", "record", "backend"}`` or ``{"error": message}``
    when no OpenGL backend works (then nothing is written)."""
    from pfc_rs.lift.options import LiftOptions

    job = {
        "loaded": loaded,
        "grasp": grasp,
        "perturbation": tuple(float(x) for x in perturbation),
        "png": str(png),
        "gif": None if gif is None else str(gif),
        "options": options or LiftOptions(),
        "cache": None if cache is None else str(cache),
        "title": title,
    }
    backends = [os.environ["MUJOCO_GL"]] if os.environ.get("MUJOCO_GL") else list(BACKENDS)
    errors = []
    with tempfile.TemporaryDirectory(prefix="pfc-render-") as tmp:
        jf, rf = Path(tmp) / "job.pkl", Path(tmp) / "result.pkl"
        jf.write_bytes(pickle.dumps(job))
        for b in backends:
            env = dict(os.environ, MUJOCO_GL=b, PYOPENGL_PLATFORM=b)
            try:
                p = subprocess.run(
                    [sys.executable, "-m", "pfc_rs.lift.render", str(jf), str(rf)],
                    env=env,
                    capture_output=True,
                    text=True,
                    timeout=timeout_s,
                )
            except subprocess.TimeoutExpired:
                errors.append(f"{b}: timed out")
                continue
            if p.returncode == 0 and rf.exists():
                out = pickle.loads(rf.read_bytes())
                out["backend"] = b
                return out
            last = (p.stderr.strip().splitlines() or ["failed"])[-1]
            errors.append(f"{b}: {last}")
    return {
        "error": "no OpenGL backend for headless rendering worked (" + "; ".join(errors) + "); install one "
        "(Debian: apt-get install libegl1 or libosmesa6) or set MUJOCO_GL; renders skipped"
    }


def render_examples(trials, objects: dict, grasps: list, out_dir, *, options=None, cache=None) -> tuple[list, str]:
    """Render the first held and the first failed trial of ``trials`` (a lift trials table)
    into ``out_dir`` (``lift_success.png/.gif``, ``lift_failure.png/.gif``). ``objects``:
    ``{object_id: GraspObject}``; ``grasps``: the records. Returns (PNG and GIF paths
    written, a message: what was rendered, or why nothing was)."""
    import math

    import polars as pl

    by_id = {g.grasp_id: g for g in grasps}
    out, said = [], []
    ran = ~pl.col("status").is_in(["initial_collision", "unstable"])
    for name, cond in (("success", pl.col("success")), ("failure", ~pl.col("success") & ran)):
        rows = trials.filter(cond)
        if rows.height == 0:
            said.append(f"no {name} to render")
            continue
        r = rows.row(0, named=True)
        res = render_trial(
            objects[r["object"]].loaded,
            by_id[r["grasp_id"]],
            (r["dx_mm"] * 1e-3, r["dy_mm"] * 1e-3, math.radians(r["dtheta_deg"])),
            Path(out_dir) / f"lift_{name}.png",
            Path(out_dir) / f"lift_{name}.gif",
            options=options,
            cache=cache,
            title=f"{r['object']} / {r['grasp_id']} trial {r['trial']}",
        )
        if "error" in res:
            return out, res["error"]
        out += [res["png"], res["gif"]]
        said.append(f"{name}: {r['object']} / {r['grasp_id']} trial {r['trial']} ({res['backend']})")
    return out, "rendered " + "; ".join(said)


def _label(img, text: str):
    from PIL import ImageDraw

    ImageDraw.Draw(img).text((8, 6), text, fill=(20, 20, 20))
    return img


def _job(job: dict) -> dict:
    import mujoco
    import numpy as np
    from PIL import Image

    from pfc_rs.lift.scene import build_scene
    from pfc_rs.lift.trial import run_trial
    from pfc_rs.pipeline import GraspObject, Hand

    hand, obj = Hand.barrett(), GraspObject(job["loaded"])
    scene = build_scene(hand, obj, job["options"], cache=job["cache"])
    renderer = mujoco.Renderer(scene.model, height=360, width=480)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.distance, cam.azimuth, cam.elevation = 0.75, 135.0, -22.0
    frames: list = []

    def grab(sc, phase, t):
        if not frames:
            cam.lookat[:] = sc.data.xipos[sc.object_body] + np.array([0.0, 0.0, 0.06])
        renderer.update_scene(sc.data, camera=cam)
        frames.append((phase, t, renderer.render().copy()))

    every = max(1, int(round(1.0 / FPS / job["options"].timestep_s)))
    rec = run_trial(scene, hand, obj, job["grasp"], job["perturbation"], frame_callback=grab, frame_every=every)
    if not frames:
        raise RuntimeError("the trial ended before the first frame")

    def last(phases):
        idx = [i for i, f in enumerate(frames) if f[0] in phases]
        return idx[-1] if idx else None

    lift = [i for i, f in enumerate(frames) if f[0] == "lift"]
    picks = [
        last({"init", "approach", "preshape", "approach2b"}),
        last({"close", "settle"}),
        lift[len(lift) // 2] if lift else None,
        len(frames) - 1,
    ]
    names = ["approach", "closed", "lifting", "end"]
    imgs = [
        _label(Image.fromarray(frames[i][2]), f"{n}  t = {frames[i][1]:.1f} s")
        for i, n in zip(picks, names)
        if i is not None
    ]
    strip = Image.new("RGB", (sum(i.width for i in imgs), imgs[0].height), "white")
    x = 0
    for im in imgs:
        strip.paste(im, (x, 0))
        x += im.width
    if job["title"]:
        _label(strip, job["title"] + f" -> {rec['status']}")
    png = Path(job["png"])
    png.parent.mkdir(parents=True, exist_ok=True)
    strip.save(png)
    out = {"png": png, "gif": None, "record": rec}
    if job["gif"]:
        gif = Path(job["gif"])
        clip = [Image.fromarray(f[2]).convert("P", palette=Image.ADAPTIVE) for f in frames]
        clip[0].save(gif, save_all=True, append_images=clip[1:], duration=int(1000 / FPS), loop=0)
        out["gif"] = gif
    return out


def main(argv: list[str]) -> int:
    job = pickle.loads(Path(argv[0]).read_bytes())
    out = _job(job)
    Path(argv[1]).write_bytes(pickle.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
