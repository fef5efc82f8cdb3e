"""Figures of a P(fc) study (matplotlib, headless Agg backend) and a self-contained 3-D view.

- :func:`fig4`: planned epsilon against P(fc), every grasp (the paper's Fig. 4).
- :func:`fc_maps`: one grasp's force closure over (dx, dy) at a few theta slices, and
  P(fc) as a function of theta (needs the per-pose table).
- :func:`render_grasp`: object and hand at the planned pose and at a perturbed pose,
  contacts marked (the paper's Fig. 1).
- :func:`grasp_html`: an interactive 3-D view (object, hand, contacts, friction cones) as
  one HTML file with the geometry and a small canvas viewer inline: no CDN, no network.
  (trimesh 4's ``viewer.notebook.scene_to_html`` is self-contained too, but inlines 0.7 MB
  of three.js per file and has no line primitives for the friction cones.)

Every function writes the file atomically (temporary name, then rename) and returns its path.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # headless: no display needed, ever
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import polars as pl  # noqa: E402

from pfc_rs import _core, analysis  # noqa: E402
from pfc_rs.pipeline import simulate  # noqa: E402


def _save(fig, path) -> Path:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(p.name + ".tmp")
    try:
        fig.savefig(tmp, format="png", dpi=110, bbox_inches="tight")
        os.replace(tmp, p)
    finally:
        plt.close(fig)
        if tmp.exists():
            tmp.unlink()
    return p


def fig4(results: pl.DataFrame, path, high_epsilon: float = analysis.HIGH_EPSILON) -> Path:
    """Planned epsilon (x) against P(fc) (y) for every grasp, one colour per object; the
    epsilon-best grasp of each object ringed, the P(fc)-best starred."""
    df = analysis._check(results)
    best = analysis.best_choices(df)
    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    objs = df["object"].unique(maintain_order=True).to_list()
    cmap = plt.get_cmap("tab10" if len(objs) <= 10 else "tab20")
    for i, o in enumerate(objs):
        d = df.filter(pl.col("object") == o)
        ax.scatter(d["planned_epsilon"], d["p_fc"], s=22, color=cmap(i % cmap.N), label=o if len(objs) <= 12 else None)
    e = df.join(best.select("object", pl.col("best_by_epsilon").alias("grasp_id")), on=["object", "grasp_id"])
    b = df.join(best.select("object", pl.col("best_by_pfc").alias("grasp_id")), on=["object", "grasp_id"])
    ax.scatter(
        e["planned_epsilon"],
        e["p_fc"],
        s=90,
        facecolors="none",
        edgecolors="k",
        linewidths=1.0,
        label="best by epsilon",
    )
    ax.scatter(b["planned_epsilon"], b["p_fc"], s=60, marker="*", color="k", label="best by P(fc)")
    ax.axvline(high_epsilon, color="0.6", ls="--", lw=0.8)
    ax.set_xlabel("planned epsilon (GWS, L1)")
    ax.set_ylabel("P(fc)")
    ax.set_ylim(-0.03, 1.03)
    ax.set_title(f"Planned epsilon vs P(fc): {df.height} grasps, {len(objs)} objects")
    ax.legend(fontsize=7, loc="best", ncol=2)
    ax.grid(alpha=0.3)
    return _save(fig, path)


def fc_maps(
    poses: pl.DataFrame | pl.LazyFrame, grasp_id: Any, path, thetas_deg=(-20.0, -10.0, 0.0, 10.0, 20.0)
) -> Path:
    """Force closure over (dx, dy) at the theta slices nearest ``thetas_deg`` (green: force
    closure, red: not, white: no pose evaluated there; a legend says so), and P(fc) against
    theta, for one grasp of a grid run."""
    lf = poses.lazy() if isinstance(poses, pl.DataFrame) else poses
    d = lf.filter(pl.col("grasp_id") == grasp_id).collect()
    if d.height == 0:
        raise ValueError(f"fc_maps: no per-pose rows for grasp {grasp_id!r}")
    have = np.unique(d["dtheta_deg"].to_numpy())
    slices = list(dict.fromkeys(float(have[np.argmin(np.abs(have - t))]) for t in thetas_deg))
    xs = np.unique(d["dx_mm"].to_numpy())
    ys = np.unique(d["dy_mm"].to_numpy())
    fig, axes = plt.subplots(
        1,
        len(slices) + 1,
        figsize=(2.6 * (len(slices) + 1) + 0.6, 2.9),
        layout="constrained",
        gridspec_kw={"width_ratios": [1] * len(slices) + [1.4]},
    )
    from matplotlib.colors import ListedColormap

    colours = {"force closure": "#5cb85c", "not force closure": "#d9534f"}
    cm = ListedColormap([colours["not force closure"], colours["force closure"]])
    unevaluated = False
    for ax, t in zip(axes, slices):
        s = d.filter(pl.col("dtheta_deg") == t)
        img = np.full((len(ys), len(xs)), np.nan)
        ix = np.searchsorted(xs, s["dx_mm"].to_numpy())
        iy = np.searchsorted(ys, s["dy_mm"].to_numpy())
        img[iy, ix] = s["fc"].cast(pl.Float64).to_numpy()
        unevaluated |= bool(np.isnan(img).any())
        ext = [xs[0] - 0.5 * _step(xs), xs[-1] + 0.5 * _step(xs), ys[0] - 0.5 * _step(ys), ys[-1] + 0.5 * _step(ys)]
        ax.imshow(img, origin="lower", extent=ext, cmap=cm, vmin=0, vmax=1, interpolation="nearest")
        ax.set_title(f"theta {t:+g} deg, P(fc) {np.nanmean(img):.2f}", fontsize=8)
        ax.set_xlabel("dx (mm)", fontsize=8)
        ax.tick_params(labelsize=7)
    axes[0].set_ylabel("dy (mm)", fontsize=8)
    th = d.group_by("dtheta_deg").agg(pl.col("fc").mean().alias("p")).sort("dtheta_deg")
    ax = axes[-1]
    ax.plot(th["dtheta_deg"], th["p"], "o-", ms=3)
    ax.set_ylim(-0.03, 1.03)
    ax.set_xlabel("theta (deg)", fontsize=8)
    ax.set_ylabel("P(fc | theta)", fontsize=8)
    ax.set_title(f"{grasp_id}: P(fc) {d['fc'].mean():.3f}", fontsize=8)
    ax.grid(alpha=0.3)
    ax.tick_params(labelsize=7)
    from matplotlib.patches import Patch

    handles = [Patch(facecolor=c, label=name) for name, c in colours.items()]
    if unevaluated:
        handles.append(Patch(facecolor="white", edgecolor="0.5", label="not evaluated"))
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=8, frameon=False)
    return _save(fig, path)


def _step(v: np.ndarray) -> float:
    return float(np.min(np.diff(v))) if len(v) > 1 else 1.0


def _shaded(mesh, rgba) -> np.ndarray:
    """Per-face colours, Lambert-shaded from a fixed light (two-sided)."""
    tri = mesh.vertices[mesh.faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    light = np.array([0.4, -0.5, 0.77])
    k = 0.35 + 0.65 * np.abs(n @ (light / np.linalg.norm(light)))
    out = np.empty((len(tri), 4))
    out[:, :3] = np.clip(np.asarray(rgba[:3])[None, :] * k[:, None], 0, 1)
    out[:, 3] = rgba[3]
    return out


def record_table(grasp, obj) -> tuple[tuple[np.ndarray, float] | None, dict | None]:
    """The table a record was planned on (``(up, offset_m)``, :func:`pfc_rs.graspdb.support_plane`)
    and the simulation options that put it under ``obj`` (None, None without one), so a
    rendering shows the grasp as the grid and the lift test simulate it. A ValueError when
    the record's table is not ``obj``'s support plane (another ``up``)."""
    from pfc_rs import graspdb

    table = graspdb.support_plane(grasp)
    if table is None:
        return None, None
    graspdb.common_support_plane([grasp], obj.up)
    return table, {"support_plane": True}


def table_quad(up, offset_m: float, center, half_m: float) -> np.ndarray:
    """(4, 3) corners of the square of half-width ``half_m`` in the plane ``up . x = offset_m``,
    centred on ``center`` projected onto it (for drawing a table under the object)."""
    u = np.asarray(up, dtype=np.float64)
    u = u / np.linalg.norm(u)
    a = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(u, a)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(u, e1)
    c = np.asarray(center, dtype=np.float64)
    c = c - (c @ u - offset_m) * u
    return np.array([c + half_m * (s1 * e1 + s2 * e2) for s1, s2 in ((-1, -1), (1, -1), (1, 1), (-1, 1))])


def _draw_scene(ax, obj_mesh, hand_mesh, contacts, title: str, table=None) -> None:
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    ax.add_collection3d(
        Poly3DCollection(
            obj_mesh.vertices[obj_mesh.faces], facecolors=_shaded(obj_mesh, (0.56, 0.70, 0.85, 0.6)), edgecolors="none"
        )
    )
    if hand_mesh is not None and len(hand_mesh.faces):
        ax.add_collection3d(
            Poly3DCollection(
                hand_mesh.vertices[hand_mesh.faces],
                facecolors=_shaded(hand_mesh, (0.7, 0.7, 0.7, 0.9)),
                edgecolors="none",
            )
        )
    pts = np.asarray(contacts, dtype=np.float64).reshape(-1, 3)
    if len(pts):
        ax.scatter(pts[:, 0], pts[:, 1], pts[:, 2], color="red", s=45, depthshade=False, zorder=10)
    allv = np.vstack(
        [obj_mesh.vertices] + ([hand_mesh.vertices] if hand_mesh is not None and len(hand_mesh.vertices) else [])
    )
    c = 0.5 * (allv.min(0) + allv.max(0))
    r = 0.5 * float((allv.max(0) - allv.min(0)).max())
    if table is not None:
        quad = table_quad(table[0], table[1], c, r)
        ax.add_collection3d(Poly3DCollection([quad], facecolors=[(0.62, 0.5, 0.38, 0.35)], edgecolors="none"))
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)
    ax.set_box_aspect((1, 1, 1))
    ax.set_title(title, fontsize=9)
    ax.set_axis_off()


def render_grasp(hand, obj, grasp, path, perturbation=(0.01, 0.0, np.radians(20.0))) -> Path:  # noqa: B008
    """The paper's Fig. 1 for a grasp-database record: the grasp as planned (left) and after
    the object pose error ``perturbation`` = (dx_m, dy_m, dtheta_rad) (right), object frame,
    contacts in red, epsilon and force closure in the titles. A record planned on a table
    (:func:`record_table`) is simulated and drawn on it (brown), as the grid evaluates it."""
    table, opts = record_table(grasp, obj)
    fig = plt.figure(figsize=(9, 4.5))
    for k, p in enumerate(((0.0, 0.0, 0.0), tuple(perturbation)), start=1):
        r = simulate(hand, obj, grasp, p, options=opts)
        hm = hand.hand_mesh(joints=r.joints, palm_pose=r.palm_pose) if r.palm_pose is not None else None
        ax = fig.add_subplot(1, 2, k, projection="3d")
        head = (
            "planned"
            if k == 1
            else f"dx {p[0] * 1e3:+.0f} mm, dy {p[1] * 1e3:+.0f} mm, theta {np.degrees(p[2]):+.0f} deg"
        )
        verdict = "force closure" if r.force_closure else "NOT force closure"
        eps = "" if not np.isfinite(r.epsilon) else f", eps {r.epsilon:.3f}"
        _draw_scene(ax, obj.mesh, hm, r.contacts["points"], f"{head}\n{r.status}: {verdict}{eps}", table)
        ax.view_init(elev=25, azim=-60)
    fig.suptitle(str(grasp.grasp_id) + (" (on its table)" if table is not None else ""), fontsize=10)
    return _save(fig, path)


_VIEWER_JS = r"""
(function(){
const D = JSON.parse(document.getElementById('scene-data').textContent);
const cv = document.getElementById('view'), g = cv.getContext('2d');
let yaw = -0.9, pitch = 0.45, zoom = 1.0, drag = null;
const tris = [];
for (const m of D.meshes) { const v = m.v, f = m.f;
  for (let i = 0; i < f.length; i += 3) tris.push([v.slice(3*f[i],3*f[i]+3), v.slice(3*f[i+1],3*f[i+1]+3), v.slice(3*f[i+2],3*f[i+2]+3), m.color]); }
function rot(p){ const cy=Math.cos(yaw), sy=Math.sin(yaw), cp=Math.cos(pitch), sp=Math.sin(pitch);
  const x=p[0]-D.c[0], y=p[1]-D.c[1], z=p[2]-D.c[2];
  const x1=cy*x-sy*y, y1=sy*x+cy*y; return [x1, cp*y1-sp*z, sp*y1+cp*z]; }
function proj(q){ const s = 0.45*Math.min(cv.width,cv.height)*zoom/D.r; return [cv.width/2+s*q[0], cv.height/2-s*q[2], q[1]]; }
function draw(){ g.fillStyle='#fff'; g.fillRect(0,0,cv.width,cv.height);
  const L=[0.4,-0.6,0.7]; const items=[];
  for (const t of tris){ const a=rot(t[0]), b=rot(t[1]), c=rot(t[2]);
    const u=[b[0]-a[0],b[1]-a[1],b[2]-a[2]], w=[c[0]-a[0],c[1]-a[1],c[2]-a[2]];
    const n=[u[1]*w[2]-u[2]*w[1], u[2]*w[0]-u[0]*w[2], u[0]*w[1]-u[1]*w[0]]; const nn=Math.hypot(n[0],n[1],n[2])||1;
    const sh=0.35+0.65*Math.abs((n[0]*L[0]+n[1]*L[1]+n[2]*L[2])/nn);
    items.push([(a[1]+b[1]+c[1])/3, proj(a), proj(b), proj(c), t[3], sh]); }
  items.sort((p,q)=>q[0]-p[0]);
  for (const it of items){ const col=it[4], s=it[5]; g.fillStyle='rgba('+Math.round(col[0]*s)+','+Math.round(col[1]*s)+','+Math.round(col[2]*s)+','+col[3]+')';
    g.beginPath(); g.moveTo(it[1][0],it[1][1]); g.lineTo(it[2][0],it[2][1]); g.lineTo(it[3][0],it[3][1]); g.closePath(); g.fill(); }
  g.lineWidth=1.5;
  for (const l of D.lines){ const a=proj(rot(l[0])), b=proj(rot(l[1])); g.strokeStyle=l[2]; g.beginPath(); g.moveTo(a[0],a[1]); g.lineTo(b[0],b[1]); g.stroke(); }
  for (const p of D.points){ const a=proj(rot(p)); g.fillStyle='#d00'; g.beginPath(); g.arc(a[0],a[1],4,0,7); g.fill(); } }
cv.onmousedown=e=>{drag=[e.clientX,e.clientY];}; window.onmouseup=()=>{drag=null;};
window.onmousemove=e=>{ if(!drag) return; yaw+=(e.clientX-drag[0])*0.01; pitch+=(e.clientY-drag[1])*0.01; drag=[e.clientX,e.clientY]; draw(); };
cv.onwheel=e=>{ e.preventDefault(); zoom*=Math.exp(-e.deltaY*0.001); draw(); };
draw();
})();
"""


def _cone_lines(points, normals, mu: float, length: float, edges: int = _core.CONE_EDGES) -> list:
    """Line segments of linearised friction cones (apex at the contact, opening outward)."""
    out = []
    for p, n in zip(points, normals):
        n = np.asarray(n, float) / (np.linalg.norm(n) or 1.0)
        a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        tx = np.cross(n, a)
        tx /= np.linalg.norm(tx)
        ty = np.cross(n, tx)
        half = np.arctan(mu)
        for j in range(edges):
            ang = 2 * np.pi * j / edges
            d = -(np.cos(half) * n) + np.sin(half) * (np.cos(ang) * tx + np.sin(ang) * ty)
            out.append([list(map(float, p)), list(map(float, p + length * d)), "#e08000"])
        out.append([list(map(float, p)), list(map(float, p - 1.5 * length * n)), "#c00000"])
    return out


def grasp_html(hand, obj, grasp, path, perturbation=(0.0, 0.0, 0.0), mu: float = _core.MU) -> Path:
    """A self-contained interactive 3-D view of a grasp: object (blue), hand (grey), contacts
    (red dots), friction cones (orange; default mu the simulation's, 2.0) and contact normals (red).
    Drag to rotate, wheel to zoom. Geometry is embedded as JSON with an inline canvas
    renderer: no network access needed to open it. A record planned on a table is simulated
    and drawn on it (brown square), as in :func:`render_grasp`."""
    table, opts = record_table(grasp, obj)
    r = simulate(hand, obj, grasp, perturbation, options=opts)
    om = obj.mesh
    meshes = [
        {"v": np.round(om.vertices, 5).ravel().tolist(), "f": om.faces.ravel().tolist(), "color": [120, 160, 210, 0.9]}
    ]
    allv = [om.vertices]
    if r.palm_pose is not None:
        hm = hand.hand_mesh(joints=r.joints, palm_pose=r.palm_pose)
        meshes.append(
            {
                "v": np.round(hm.vertices, 5).ravel().tolist(),
                "f": hm.faces.ravel().tolist(),
                "color": [170, 170, 170, 1.0],
            }
        )
        allv.append(hm.vertices)
    allv = np.vstack(allv)
    c = 0.5 * (allv.min(0) + allv.max(0))
    rad = 0.5 * float(np.linalg.norm(allv.max(0) - allv.min(0)))
    if table is not None:
        quad = table_quad(table[0], table[1], c, rad)
        meshes.append({"v": np.round(quad, 5).ravel().tolist(), "f": [0, 1, 2, 0, 2, 3], "color": [158, 128, 97, 0.45]})
    pts = np.asarray(r.contacts["points"], dtype=np.float64).reshape(-1, 3)
    nrm = np.asarray(r.contacts["normals"], dtype=np.float64).reshape(-1, 3)
    data = {
        "meshes": meshes,
        "c": c.tolist(),
        "r": rad,
        "points": pts.tolist(),
        "lines": _cone_lines(pts, nrm, mu, 0.015),
    }
    title = f"{grasp.grasp_id}: {r.status}, {'force closure' if r.force_closure else 'not force closure'}" + (
        " (on its table)" if table is not None else ""
    )
    html = (
        f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{title}</title></head><body style='font-family:sans-serif'>"
        f"<h3>{title}</h3><p>Object blue, hand grey, contacts red, friction cones orange (mu {mu:g})"
        + (", table brown" if table is not None else "")
        + ". "
        "Drag to rotate, mouse wheel to zoom.</p><canvas id='view' width='800' height='600' style='border:1px solid #ccc'></canvas>"
        f"<script type='application/json' id='scene-data'>{json.dumps(data, separators=(',', ':'))}</script>"
        f"<script>{_VIEWER_JS}</script></body></html>"
    )
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(p.name + ".tmp")
    tmp.write_text(html)
    os.replace(tmp, p)
    return p


def study_distributions(results: pl.DataFrame, path, high_epsilon: float = analysis.HIGH_EPSILON) -> Path:
    """The distributions behind a study's statistics, 2 x 2: planned epsilon (the paper's
    0.2 marked), P(fc), planned contacts per grasp, and P(fc) by grasp type (fingertip or
    not; needs the ``fingertip`` column)."""
    df = analysis._check(results)
    fig, axes = plt.subplots(2, 2, figsize=(9.0, 6.4))
    eps = df["planned_epsilon"].to_numpy()
    ax = axes[0, 0]
    ax.hist(eps[np.isfinite(eps)], bins=30, color="#4c72b0")
    ax.axvline(high_epsilon, color="k", ls="--", lw=1)
    share = float(np.mean(eps < high_epsilon))
    ax.set(
        xlabel="planned epsilon", ylabel="grasps", title=f"planned epsilon ({100 * share:.0f}% below {high_epsilon:g})"
    )
    ax = axes[0, 1]
    ax.hist(df["p_fc"].to_numpy(), bins=np.linspace(0, 1, 21), color="#55a868")
    ax.set(xlabel="P(fc)", ylabel="grasps", title="P(fc)")
    ax = axes[1, 0]
    if "n_planned_contacts" in df.columns:
        n = df["n_planned_contacts"].to_numpy()
        vals, counts = np.unique(n, return_counts=True)
        ax.bar(vals, counts, color="#c44e52")
        ax.set(xlabel="planned contacts", ylabel="grasps", title="contacts per grasp")
    else:
        ax.axis("off")
    ax = axes[1, 1]
    if "fingertip" in df.columns:
        groups = [
            (lbl, df.filter(pl.col("fingertip") == t)["p_fc"].to_numpy())
            for t, lbl in ((True, "fingertip"), (False, "non-fingertip"))
        ]
        groups = [(lbl, v) for lbl, v in groups if len(v)]
        ax.boxplot([v for _, v in groups])
        ax.set_xticks(range(1, len(groups) + 1), [f"{lbl}\n(n={len(v)})" for lbl, v in groups])
        ax.set(ylabel="P(fc)", title="P(fc) by grasp type")
    else:
        ax.axis("off")
    fig.tight_layout()
    return _save(fig, path)
