"""The report of a P(fc) study: one self-contained HTML file (figures inlined as base64 PNG)
and the same content as Markdown (figures as files next to it).

Contents: the paper's statistics (:func:`pfc_rs.analysis.statistics`), the per-object
choice table, every grasp ranked by P(fc), Fig. 4, per-grasp force-closure maps, grasp
renderings (Fig. 1) and interactive 3-D views when the objects are available, the run's
parameters and software versions.
"""

from __future__ import annotations

import base64
import html
import json
import os
import platform
import shutil
import tempfile
from pathlib import Path
from typing import Any

import polars as pl

from pfc_rs import analysis


def versions() -> dict[str, str]:
    """Versions of Python, pfc_rs and the libraries the study depends on."""
    import importlib.metadata as md

    out = {"python": platform.python_version(), "platform": platform.platform()}
    for name in ("pfc_rs", "numpy", "polars", "scipy", "trimesh", "matplotlib", "click"):
        try:
            out[name] = md.version(name)
        except md.PackageNotFoundError:
            out[name] = "not installed"
    return out


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4f}" if abs(v) < 1e4 else f"{v:.4g}"
    return "" if v is None else str(v)


def _md_table(df: pl.DataFrame) -> str:
    cols = df.columns
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for row in df.iter_rows():
        lines.append("| " + " | ".join(_fmt(v) for v in row) + " |")
    return "\n".join(lines)


def _html_table(df: pl.DataFrame) -> str:
    head = "".join(f"<th>{html.escape(c)}</th>" for c in df.columns)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(_fmt(v))}</td>" for v in row) + "</tr>" for row in df.iter_rows()
    )
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


_TABLE_COLS = (
    "object",
    "rank",
    "grasp_id",
    "p_fc",
    "planned_epsilon",
    "radius",
    "n_poses",
    "planned_n_contacts",
    "replay_ok",
)


def write_report(
    results: pl.DataFrame,
    out_dir,
    *,
    poses: pl.LazyFrame | None = None,
    scenes: dict | None = None,
    parameters: dict | None = None,
    max_maps: int = 12,
    title: str = "P(fc) study",
    study: bool = False,
    lift=None,
) -> dict[str, Path]:
    """Write ``report.html`` (self-contained) and ``report.md`` (+ ``figures/``) to ``out_dir``.

    ``results``: the results table (see :mod:`pfc_rs.analysis`). ``poses``: the per-pose
    table (LazyFrame) for force-closure maps of the P(fc)-best and epsilon-best grasps,
    at most ``max_maps``. ``scenes``: ``{object: (hand, GraspObject, {grasp_id: Grasp})}``
    for renderings and 3-D views of each object's two chosen grasps. ``parameters``: shown
    as given. ``study``: add the paper-scale comparison (our statistics beside the paper's,
    their uncertainty, the distributions behind them, statistics by grasp type and the
    reasons for the differences computed from the data). ``lift``: a finished lift directory
    (``pfc lift RUN`` writes ``RUN/lift``; :func:`lift_dir_of`): adds the lift test in
    physics, the paper's Table I from MuJoCo trials (:func:`pfc_rs.lift.report_section`), with
    its rendered trials. Built in a temporary directory and
    moved into place, so a failure leaves no half-written report. Returns the paths written.
    """
    from pfc_rs import figures

    results = analysis._check(results)
    stats = analysis.statistics(results)
    best = analysis.best_choices(results)
    ranked = analysis.rank(results, "pfc")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=".report-", dir=out))
    try:
        figdir = work / "figures"
        figs: list[tuple[str, str, Path]] = []  # (section, caption, png)
        figs.append(
            (
                "Fig. 4",
                "Planned epsilon against P(fc), every grasp (paper's Fig. 4).",
                figures.fig4(results, figdir / "fig4_epsilon_vs_pfc.png"),
            )
        )
        study_md: list[str] = []
        study_html: list[str] = []
        if study:
            sst = analysis.study_statistics(results, poses)
            best = analysis.choice_uncertainty(results, poses)
            figs.append(
                (
                    "Distributions",
                    "Planned epsilon, P(fc), contacts per grasp and P(fc) by grasp type.",
                    figures.study_distributions(results, figdir / "study_distributions.png"),
                )
            )
            stext = analysis.format_study(sst)
            why = analysis.why_they_differ(results, sst)
            study_md = ["## The paper's experiment: our statistics beside the paper's", "", "```", stext, "```", ""]
            study_html = [
                "<h2>The paper's experiment: our statistics beside the paper's</h2>",
                f"<pre>{html.escape(stext)}</pre>",
            ]
            if "fingertip" in results.columns:
                types = analysis.grasp_types(results)
                study_md += ["### By grasp type", "", _md_table(types), ""]
                study_html += ["<h3>By grasp type</h3>", _html_table(types)]
            study_md += ["### Why they differ (computed from the data)", ""] + [f"- {w}" for w in why] + [""]
            study_html += (
                ["<h3>Why they differ (computed from the data)</h3><ul>"]
                + [f"<li>{html.escape(w)}</li>" for w in why]
                + ["</ul>"]
            )
        lift_md: list[str] = []
        lift_html: list[str] = []
        if lift is not None:
            from pfc_rs.lift.analysis import report_section

            figdir.mkdir(parents=True, exist_ok=True)
            renders = []
            for name in ("lift_success.png", "lift_failure.png"):
                src = Path(lift) / "figures" / name
                if src.exists():
                    shutil.copyfile(src, figdir / name)
                    renders.append(figdir / name)
            sec = report_section(lift, figdir, renders=renders, level=2)
            lift_md, lift_html = [sec["markdown"], ""], [sec["html"]]
        # The least robust grasp first (the most telling maps), then each object's two choices.
        worst = results.sort(["p_fc", "planned_epsilon"]).row(0, named=True)
        chosen = [(worst["object"], worst["grasp_id"])]
        for row in best.iter_rows(named=True):
            for gid in dict.fromkeys((row["best_by_pfc"], row["best_by_epsilon"])):
                if (row["object"], gid) not in chosen:
                    chosen.append((row["object"], gid))
        if poses is not None:
            for obj_name, gid in chosen[:max_maps]:
                safe = _safe(f"{gid}")
                figs.append(
                    (
                        "Force-closure maps",
                        f"{obj_name} / {gid}: force closure over (dx, dy) at theta slices (green: force closure, red: not), P(fc) vs theta.",
                        figures.fc_maps(poses, gid, figdir / f"fcmap_{safe}.png"),
                    )
                )
        views: list[tuple[str, str]] = []
        for obj_name, gid in chosen[:max_maps]:
            if not scenes or obj_name not in scenes:
                continue
            hand, obj, grasps = scenes[obj_name]
            g = grasps.get(gid)
            if g is None:
                continue
            safe = _safe(f"{gid}")
            figs.append(
                (
                    "Grasp renderings",
                    f"{obj_name} / {gid}: planned (left) and after a 10 mm, 20 deg pose error (right); contacts red.",
                    figures.render_grasp(hand, obj, g, figdir / f"grasp_{safe}.png"),
                )
            )
            figures.grasp_html(hand, obj, g, work / "views" / f"{safe}.html")
            views.append((gid, f"views/{safe}.html"))

        table = ranked.select([c for c in _TABLE_COLS if c in ranked.columns])
        params = dict(parameters or {})
        vers = versions()
        stat_text = analysis.format_statistics(stats)

        note = analysis.RADIUS_DEFINITION if "radius" in table.columns else ""
        md = (
            [f"# {title}", "", "## Statistics (Weisz & Allen 2012, Sec. III)", "", "```", stat_text, "```", ""]
            + study_md
            + lift_md
            + [
                "## Best grasp per object: by planned epsilon vs by P(fc)",
                "",
                _md_table(best),
                "",
                "## Every grasp, ranked by P(fc) within its object",
                "",
                _md_table(table),
                "",
                note,
                "",
            ]
        )
        sections: dict[str, list] = {}
        for sec, cap, png in figs:
            sections.setdefault(sec, []).append((cap, png))
        for sec, items in sections.items():
            md += [f"## {sec}", ""]
            for cap, png in items:
                md += [f"![{cap}](figures/{png.name})", "", cap, ""]
        if views:
            md += ["## Interactive 3-D views (self-contained HTML)", ""] + [f"- [{g}]({p})" for g, p in views] + [""]
        md += [
            "## Parameters",
            "",
            "```json",
            json.dumps(params, indent=2, default=str),
            "```",
            "",
            "## Software",
            "",
            _md_table(pl.DataFrame({"package": list(vers), "version": list(vers.values())})),
            "",
        ]
        (work / "report.md").write_text("\n".join(md))

        h = (
            [
                f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>",
                "<style>body{font-family:sans-serif;max-width:1100px;margin:auto;padding:1em}table{border-collapse:collapse;"
                "font-size:12px;margin:0.5em 0}td,th{border:1px solid #ccc;padding:2px 6px;text-align:right}"
                "th{background:#eee}img{max-width:100%}pre{background:#f6f6f6;padding:0.5em}</style></head><body>",
                f"<h1>{html.escape(title)}</h1>",
                "<h2>Statistics (Weisz &amp; Allen 2012, Sec. III)</h2>",
                f"<pre>{html.escape(stat_text)}</pre>",
            ]
            + study_html
            + lift_html
            + [
                "<h2>Best grasp per object: by planned epsilon vs by P(fc)</h2>",
                _html_table(best),
                "<h2>Every grasp, ranked by P(fc) within its object</h2>",
                _html_table(table),
                f"<p>{html.escape(note)}</p>",
            ]
        )
        for sec, items in sections.items():
            h.append(f"<h2>{html.escape(sec)}</h2>")
            for cap, png in items:
                b64 = base64.b64encode(png.read_bytes()).decode("ascii")
                h.append(
                    f"<figure><img alt='{html.escape(cap)}' src='data:image/png;base64,{b64}'>"
                    f"<figcaption>{html.escape(cap)}</figcaption></figure>"
                )
        if views:
            h.append(
                "<h2>Interactive 3-D views</h2><p>Self-contained HTML files next to this report (no network needed):</p><ul>"
            )
            h += [f"<li><a href='{html.escape(p)}'>{html.escape(str(g))}</a></li>" for g, p in views]
            h.append("</ul>")
        h += [
            "<h2>Parameters</h2>",
            f"<pre>{html.escape(json.dumps(params, indent=2, default=str))}</pre>",
            "<h2>Software</h2>",
            _html_table(pl.DataFrame({"package": list(vers), "version": list(vers.values())})),
            "</body></html>",
        ]
        (work / "report.html").write_text("\n".join(h))

        # Move into place: figures and views first, the two reports last.
        for sub in ("figures", "views"):
            if (work / sub).exists():
                if (out / sub).exists():
                    shutil.rmtree(out / sub)
                os.replace(work / sub, out / sub)
        for name in ("report.md", "report.html"):
            os.replace(work / name, out / name)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    paths = {"html": out / "report.html", "markdown": out / "report.md", "figures": out / "figures"}
    if views:
        paths["views"] = out / "views"
    return paths


def lift_dir_of(run) -> Path | None:
    """``RUN/lift`` when it holds a finished lift run (``pfc lift RUN``), else None."""
    if run is None:
        return None
    d = Path(run) / "lift"
    return d if all((d / f).exists() for f in ("trials.parquet", "grasps.parquet", "lift.json")) else None


def _safe(s: str) -> str:
    import re

    return re.sub(r"[^A-Za-z0-9_.-]", "_", s)[:80]
