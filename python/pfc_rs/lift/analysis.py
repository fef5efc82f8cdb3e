"""The lift test's analysis (paper Sec. IV, Fig. 5/6): success rates of the epsilon-best and
the P(fc)-best grasp side by side with Wilson intervals and McNemar's exact paired test; how
planned epsilon and P(fc) each predict lift success (Spearman over grasps, ROC AUC over
trials); a table shaped like the paper's Table I; its figure; a report section.
"""

from __future__ import annotations

import html
import math
from pathlib import Path

import numpy as np
import polars as pl

#: The paper's lift results (Weisz & Allen 2012, Fig. 5 / Sec. IV): successes / trials of the
#: epsilon-best and the P(fc)-best grasp on the five larger objects, and the totals.
PAPER_TABLE = [
    ("Flashlight", 0.18, 0.75, 0, 10, 0.15, 0.99, 10, 10),
    ("Drill", 0.13, 0.62, 6, 10, 0.12, 0.95, 8, 10),
    ("Detergent Bottle", 0.33, 0.79, 2, 10, 0.31, 0.97, 5, 10),
    ("Drink Carton", 0.38, 0.86, 8, 10, 0.37, 1.00, 10, 10),
    ("False Rock", 0.35, 0.75, 0, 3, 0.319, 0.98, 2, 3),
]
PAPER_TOTALS = {"five larger objects": (16, 43, 35, 43), "all ten objects": (63, 93, 85, 93)}


def _wilson(k: int, n: int) -> tuple[float, float]:
    from pfc_rs.grid import wilson_interval

    return wilson_interval(int(k), int(n))


def summarize(trials: pl.DataFrame, results: pl.DataFrame | None = None, roles: dict | None = None) -> pl.DataFrame:
    """One row per lifted grasp: ``object, grasp_id, role`` (epsilon_best / pfc_best / both /
    ""), ``n_trials, successes, success_rate, ci_low, ci_high`` (Wilson 95 %), ``mean_slip_m,
    mean_contacts, kinematic_fc_rate`` (the kinematic pipeline's force closure at the same
    poses), statuses, and from ``results`` ``planned_epsilon, p_fc`` when given."""
    g = trials.group_by(["object", "grasp_id"], maintain_order=True).agg(
        pl.len().alias("n_trials"),
        pl.col("success").sum().cast(pl.Int64).alias("successes"),
        pl.col("slip_m").mean().alias("mean_slip_m"),
        pl.col("n_contacts").mean().alias("mean_contacts"),
        pl.col("kinematic_fc").cast(pl.Float64).mean().alias("kinematic_fc_rate"),
        (pl.col("status") == "not_held").sum().alias("n_not_held"),
        (pl.col("status") == "slipped").sum().alias("n_slipped"),
        pl.col("status").is_in(["initial_collision", "unstable"]).sum().alias("n_other"),
        pl.col("wall_s").sum().alias("wall_s"),
    )
    lo, hi = zip(*[_wilson(k, n) for k, n in zip(g["successes"], g["n_trials"])]) if g.height else ((), ())
    g = g.with_columns(
        (pl.col("successes") / pl.col("n_trials")).alias("success_rate"),
        pl.Series("ci_low", list(lo), dtype=pl.Float64),
        pl.Series("ci_high", list(hi), dtype=pl.Float64),
        pl.Series("role", [(roles or {}).get(x, "") for x in g["grasp_id"]], dtype=pl.String),
    )
    if results is not None:
        cols = [c for c in ("planned_epsilon", "p_fc") if c in results.columns]
        g = g.join(results.select(["grasp_id"] + cols), on="grasp_id", how="left")
    first = ["object", "grasp_id", "role", "n_trials", "successes", "success_rate", "ci_low", "ci_high"]
    return g.select(first + [c for c in g.columns if c not in first])


def mcnemar(a: np.ndarray, b: np.ndarray) -> dict:
    """McNemar's exact test of paired successes ``a``, ``b`` (bool arrays, same pose errors):
    b01 (a failed, b held), b10, and the two-sided binomial p-value on the discordant pairs
    (1.0 without any)."""
    from scipy import stats

    a, b = np.asarray(a, dtype=bool), np.asarray(b, dtype=bool)
    b01, b10 = int((~a & b).sum()), int((a & ~b).sum())
    p = float(stats.binomtest(b01, b01 + b10, 0.5).pvalue) if b01 + b10 else 1.0
    return {"b01": b01, "b10": b10, "p": p}


def _pair_success(trials: pl.DataFrame, obj: str, gid: str) -> np.ndarray:
    t = trials.filter((pl.col("object") == obj) & (pl.col("grasp_id") == gid)).sort("trial")
    return t["success"].to_numpy().astype(bool)


def table_one(summary: pl.DataFrame, trials: pl.DataFrame) -> tuple[pl.DataFrame, dict]:
    """The paper's Table I (Fig. 5/6) from physics: per object the epsilon-best and the
    P(fc)-best grasp (ids, planned epsilon, P(fc), lift successes / trials) and McNemar's
    paired p; plus totals over objects with both grasps lifted: successes of each choice,
    their Wilson intervals, and the pooled paired test over every (object, trial) pair.
    An object whose two choices are one grasp counts it in both columns (as the paper's
    totals do)."""
    rows = []
    pooled_a, pooled_b = [], []
    for obj in summary["object"].unique(maintain_order=True).to_list():
        s = summary.filter(pl.col("object") == obj)
        pick = {}
        for r in s.iter_rows(named=True):
            if r["role"] in ("epsilon_best", "both"):
                pick["eps"] = r
            if r["role"] in ("pfc_best", "both"):
                pick["pfc"] = r
        if len(pick) < 2:
            continue
        a = _pair_success(trials, obj, pick["eps"]["grasp_id"])
        b = _pair_success(trials, obj, pick["pfc"]["grasp_id"])
        n = min(len(a), len(b))
        a, b = a[:n], b[:n]
        pooled_a.append(a)
        pooled_b.append(b)
        e, p = pick["eps"], pick["pfc"]
        rows.append(
            {
                "object": obj,
                "eps_grasp": e["grasp_id"],
                "eps_planned_epsilon": e.get("planned_epsilon"),
                "eps_p_fc": e.get("p_fc"),
                "eps_lift": f"{int(a.sum())}/{n}",
                "pfc_grasp": p["grasp_id"],
                "pfc_planned_epsilon": p.get("planned_epsilon"),
                "pfc_p_fc": p.get("p_fc"),
                "pfc_lift": f"{int(b.sum())}/{n}",
                "same_grasp": e["grasp_id"] == p["grasp_id"],
                "mcnemar_p": mcnemar(a, b)["p"],
            }
        )
    table = pl.DataFrame(rows) if rows else pl.DataFrame()
    totals: dict = {"n_objects": len(rows)}
    if rows:
        a, b = np.concatenate(pooled_a), np.concatenate(pooled_b)
        totals.update(
            {
                "eps_successes": int(a.sum()),
                "pfc_successes": int(b.sum()),
                "n_trials": int(len(a)),
                "eps_ci": _wilson(a.sum(), len(a)),
                "pfc_ci": _wilson(b.sum(), len(b)),
                "mcnemar": mcnemar(a, b),
                "n_objects_differ": int((~table["same_grasp"]).sum()),
            }
        )
    return table, totals


def _auc(score, label) -> float | None:
    """ROC AUC of ``score`` for the binary ``label`` (Mann-Whitney, ties count half); None
    when one class is empty."""
    from scipy import stats

    s, y = np.asarray(score, dtype=np.float64), np.asarray(label, dtype=bool)
    ok = np.isfinite(s)
    s, y = s[ok], y[ok]
    if y.all() or not y.any():
        return None
    u = stats.mannwhitneyu(s[y], s[~y], alternative="two-sided").statistic
    return float(u) / (y.sum() * (~y).sum())


def prediction(summary: pl.DataFrame, trials: pl.DataFrame) -> dict:
    """How planned epsilon and P(fc) each predict lift success over every lifted grasp:
    Spearman's rho (and p) of each against the grasp's success rate, and the ROC AUC of each
    as a score for single-trial success (every trial labelled by its grasp's value); the
    kinematic verdict at the trial's own pose (``kinematic_fc``) as a reference. Values are
    None where undefined (fewer than 3 grasps, a constant column, one outcome only)."""
    from pfc_rs.analysis import spearman

    out: dict = {"n_grasps": summary.height, "n_trials": trials.height}
    t = trials.join(
        summary.select(["grasp_id"] + [c for c in ("planned_epsilon", "p_fc") if c in summary.columns]),
        on="grasp_id",
        how="left",
    )
    for col, name in (("planned_epsilon", "epsilon"), ("p_fc", "pfc")):
        if col in summary.columns:
            rho, p = spearman(summary[col], summary["success_rate"])
            out[f"spearman_{name}"], out[f"spearman_{name}_p"] = rho, p
            out[f"auc_{name}"] = _auc(t[col], t["success"])
        else:
            out[f"spearman_{name}"] = out[f"spearman_{name}_p"] = out[f"auc_{name}"] = None
    out["auc_kinematic_fc"] = _auc(trials["kinematic_fc"].cast(pl.Float64), trials["success"])
    return out


def figure(summary: pl.DataFrame, path) -> Path:
    """Left: per object, the lift success rate of the epsilon-best and the P(fc)-best grasp
    with Wilson 95 % intervals (the paper's Fig. 5/6 as bars). Right: every lifted grasp's
    success rate against its P(fc) and its planned epsilon."""
    from pfc_rs.figures import _save, plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.2), gridspec_kw={"width_ratios": [1.6, 1]})
    objs = summary["object"].unique(maintain_order=True).to_list()
    x = np.arange(len(objs))
    for off, roles, label, colour in (
        (-0.2, ("epsilon_best", "both"), "epsilon-best", "#d95f02"),
        (0.2, ("pfc_best", "both"), "P(fc)-best", "#1b9e77"),
    ):
        rate, lo, hi = [], [], []
        for o in objs:
            r = summary.filter((pl.col("object") == o) & pl.col("role").is_in(list(roles)))
            if r.height:
                rate.append(r["success_rate"][0])
                lo.append(max(0.0, r["success_rate"][0] - r["ci_low"][0]))
                hi.append(max(0.0, r["ci_high"][0] - r["success_rate"][0]))
            else:
                rate.append(np.nan), lo.append(0), hi.append(0)
        ax.bar(x + off, rate, 0.38, yerr=[lo, hi], capsize=2, label=label, color=colour, alpha=0.85)
    ax.set_xticks(x, objs, rotation=60 if len(objs) > 8 else 30, ha="right", fontsize=7 if len(objs) > 20 else 9)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("lift success rate")
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title("Lift test in MuJoCo: the two choices per object")
    if "p_fc" in summary.columns:
        bx.scatter(summary["p_fc"], summary["success_rate"], s=18, label="P(fc)", color="#1b9e77")
    if "planned_epsilon" in summary.columns:
        bx.scatter(
            summary["planned_epsilon"],
            summary["success_rate"],
            s=18,
            marker="x",
            label="planned epsilon",
            color="#d95f02",
        )
    bx.set_xlabel("P(fc) or planned epsilon")
    bx.set_ylabel("lift success rate")
    bx.set_ylim(-0.05, 1.05)
    bx.legend(fontsize=8)
    bx.set_title("Every lifted grasp")
    fig.tight_layout()
    return _save(fig, path)


def _f(v, fmt=".3f") -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "n/a"
    return format(v, fmt) if isinstance(v, float) else str(v)


def _md(df: pl.DataFrame) -> str:
    lines = ["| " + " | ".join(df.columns) + " |", "|" + "---|" * len(df.columns)]
    lines += ["| " + " | ".join(_f(v) for v in row) + " |" for row in df.iter_rows()]
    return "\n".join(lines)


def _html(df: pl.DataFrame) -> str:
    head = "".join(f"<th>{html.escape(c)}</th>" for c in df.columns)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(_f(v))}</td>" for v in r) + "</tr>" for r in df.iter_rows())
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def paper_table() -> pl.DataFrame:
    """The paper's Fig. 5 values as a table (for side-by-side display)."""
    return pl.DataFrame(
        [
            {
                "object": o,
                "eps_planned_epsilon": e1,
                "eps_p_fc": p1,
                "eps_lift": f"{k1}/{n1}",
                "pfc_planned_epsilon": e2,
                "pfc_p_fc": p2,
                "pfc_lift": f"{k2}/{n2}",
            }
            for o, e1, p1, k1, n1, e2, p2, k2, n2 in PAPER_TABLE
        ]
    )


def report_section(lift, figdir, *, renders: list | None = None, level: int = 2) -> dict:
    """The lift test as a report section: ``{"markdown": str, "html": str, "figures": [Path]}``.

    ``lift``: a lift directory (``RUN/lift``) or a ``(trials, grasp summary)`` pair.
    ``figdir``: where the figure goes (the Markdown links it by file name relative to
    ``figdir``'s parent, i.e. ``figures/lift.png`` when figdir is ``report/figures``; the
    HTML inlines it). ``renders``: extra image paths (rendered trials) to show.
    """
    import base64

    from pfc_rs.lift.study import read_lift

    if isinstance(lift, (str, Path)):
        trials, summary, config = read_lift(lift)
    else:
        (trials, summary), config = lift, {}
    figdir = Path(figdir)
    table, totals = table_one(summary, trials)
    pred = prediction(summary, trials)
    fig = figure(summary, figdir / "lift.png")
    h = "#" * level
    opts = config.get("options", {})
    setup = (
        f"{config.get('n_trials', '?')} trials per grasp under pose errors drawn uniformly from the paper's box "
        f"(seed {config.get('seed', '?')}; the same errors for both grasps of an object); success = held "
        f"{_f(opts.get('lift_height_m'), 'g')} m above the table after a {_f(opts.get('hold_s'), 'g')} s hold, slip at "
        f"most {_f(opts.get('max_slip_m'), 'g')} m; mu {_f(opts.get('mu'), 'g')}, density "
        f"{_f(opts.get('density_kg_m3'), 'g')} kg/m^3. Physics model: `pfc_rs.lift` (README)."
    )
    if config.get("n_grasps_checked"):
        on_table = config.get("objects_planned_on_table") or []
        why = (
            f"the grasps of {len(on_table)} objects were planned on this table, plan --table"
            if on_table
            else "the planner knew no table: plan without --table"
        )
        setup += (
            f" {config['n_grasps_unreachable']} of {config['n_grasps_checked']} planned grasps would put the hand "
            f"through the table ({why}); with --grasps best the two choices are made among "
            f"the others, and {len(config.get('objects_without_reachable_grasp', []))} objects have none."
        )
    lines = []
    if totals.get("n_objects"):
        mc = totals["mcnemar"]
        n = totals["n_trials"]
        lines.append(
            f"P(fc)-best grasps held the object in {totals['pfc_successes']} of {n} trials "
            f"({100 * totals['pfc_successes'] / n:.0f}%, 95% interval {100 * totals['pfc_ci'][0]:.0f}-"
            f"{100 * totals['pfc_ci'][1]:.0f}%), epsilon-best grasps in {totals['eps_successes']} of {n} "
            f"({100 * totals['eps_successes'] / n:.0f}%, {100 * totals['eps_ci'][0]:.0f}-"
            f"{100 * totals['eps_ci'][1]:.0f}%) on {totals['n_objects']} objects ({totals['n_objects_differ']} "
            f"with two different choices); paper: 85 of 93 against 63 of 93 (35/43 against 16/43 on its five "
            f"larger objects)."
        )
        lines.append(
            f"Paired (McNemar, exact): {mc['b01']} pose errors held only by the P(fc)-best grasp, {mc['b10']} only "
            f"by the epsilon-best; p = {mc['p']:.3g}."
        )
    lines.append(
        f"Prediction over {pred['n_grasps']} lifted grasps ({pred['n_trials']} trials): Spearman rho of success "
        f"rate with P(fc) {_f(pred['spearman_pfc'])} (p {_f(pred['spearman_pfc_p'], '.3g')}), with planned "
        f"epsilon {_f(pred['spearman_epsilon'])} (p {_f(pred['spearman_epsilon_p'], '.3g')}); ROC AUC for trial "
        f"success: P(fc) {_f(pred['auc_pfc'])}, planned epsilon {_f(pred['auc_epsilon'])}, the kinematic "
        f"pipeline's force closure at the trial's own pose {_f(pred['auc_kinematic_fc'])}."
    )
    md = [f"{h} Lift test in physics (MuJoCo): the paper's Table I", "", setup, ""] + [f"- {x}" for x in lines] + [""]
    ht = [
        f"<h{level}>Lift test in physics (MuJoCo): the paper's Table I</h{level}>",
        f"<p>{html.escape(setup)}</p><ul>",
    ]
    ht += [f"<li>{html.escape(x)}</li>" for x in lines] + ["</ul>"]
    if table.height:
        md += [
            "Per object (eps_: the epsilon-best grasp, pfc_: the P(fc)-best; lift: held / trials):",
            "",
            _md(table),
            "",
        ]
        ht += [
            "<p>Per object (eps_: the epsilon-best grasp, pfc_: the P(fc)-best; lift: held / trials):</p>",
            _html(table),
        ]
    pt = paper_table()
    md += ["The paper's Fig. 5 (real Barrett hand, 3 cm lift):", "", _md(pt), ""]
    ht += ["<p>The paper's Fig. 5 (real Barrett hand, 3 cm lift):</p>", _html(pt)]
    figs = [fig] + [Path(r) for r in (renders or [])]
    for p in figs:
        rel = f"{figdir.name}/{p.name}"
        md += [f"![{p.stem}]({rel})", ""]
        data = base64.b64encode(p.read_bytes()).decode()
        mime = "image/gif" if p.suffix.lower() == ".gif" else "image/png"
        ht.append(
            f'<figure><img src="data:{mime};base64,{data}" style="max-width:100%"><figcaption>'
            f"{html.escape(p.stem)}</figcaption></figure>"
        )
    return {
        "markdown": "\n".join(md),
        "html": "\n".join(ht),
        "figures": figs,
        "totals": totals,
        "prediction": pred,
        "lines": lines,
        "table": table,
    }


def write_report(lift_dir, renders: list | None = None) -> dict:
    """``report.md`` (with ``figures/``) and a self-contained ``report.html`` in the lift
    directory, from :func:`report_section`. Returns the section dict plus their paths."""
    d = Path(lift_dir)
    sec = report_section(d, d / "figures", renders=renders, level=1)
    (d / "report.md").write_text(sec["markdown"] + "\n")
    (d / "report.html").write_text(
        "<!doctype html><html><head><meta charset='utf-8'><title>Lift test</title>"
        "<style>body{font-family:sans-serif;max-width:1100px;margin:auto}table{border-collapse:"
        "collapse;font-size:12px}td,th{border:1px solid #ccc;padding:2px 5px}</style></head><body>"
        + sec["html"]
        + "</body></html>\n"
    )
    return dict(sec, md_path=d / "report.md", html_path=d / "report.html")
