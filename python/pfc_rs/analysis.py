"""The paper's analysis of a P(fc) study (Weisz & Allen 2012, Sec. III), in polars.

A *results* table has one row per grasp with at least the columns ``object`` (str),
``grasp_id``, ``planned_epsilon`` (the unperturbed simulation's epsilon) and ``p_fc``
(P(fc) over the error model, in [0, 1]); ``radius`` (the robustness radius, see
:data:`RADIUS_DEFINITION` and :func:`radius_from_poses`) is optional. ``pfc evaluate`` adds
``stored_epsilon`` (the database's) and ``replay_ok`` (the unperturbed replay reproduced it,
:func:`pfc_rs.graspdb.replay_matches`; null without a stored epsilon). ``pfc evaluate`` writes such a table to
``RUN/results.parquet``.

- :func:`best_choices`: per object, the best grasp by planned epsilon and by P(fc).
- :func:`statistics`: the paper's numbers: mean P(fc) gain of the P(fc)-best over the
  epsilon-best grasp (paper: 0.19), objects where the two choices differ (paper: 72 of
  96), Spearman rank correlation of planned epsilon and P(fc) with its p-value, overall and
  for planned epsilon > 0.2 (the paper's one region of correlation).
- :func:`rank`: re-rank grasps within each object by P(fc), epsilon, radius or any polars
  expression.

Ties: the P(fc)-best grasp is the one with the highest P(fc), then the highest planned
epsilon, then the smallest grasp_id; the epsilon-best, the highest planned epsilon, then
the smallest grasp_id. So on equal P(fc) the epsilon choice is kept and counts as "same".
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import polars as pl

from pfc_rs import _core

#: The paper's region of correlation: planned epsilon above this (Sec. III, Fig. 4).
HIGH_EPSILON = 0.2
#: Normalisation of the robustness radius: the paper's half-ranges (10 mm, 20 deg), as in Rust.
RADIUS_SCALE_MM, RADIUS_SCALE_DEG = _core.GRID_XY_HALF_RANGE_MM, _core.GRID_THETA_HALF_RANGE_DEG
#: What the ``radius`` column is, in one line: printed under tables that show it.
RADIUS_DEFINITION = (
    f"radius: robustness radius, the smallest normalised pose error ||(dx/{RADIUS_SCALE_MM:g} mm, "
    f"dy/{RADIUS_SCALE_MM:g} mm, dtheta/{RADIUS_SCALE_DEG:g} deg)|| among the evaluated poses that are "
    "not force closure (1 = a full-range error on one axis); inf = no evaluated pose fails"
)

_REQUIRED = ("object", "grasp_id", "planned_epsilon", "p_fc")


def _check(results: pl.DataFrame, extra: tuple[str, ...] = ()) -> pl.DataFrame:
    if isinstance(results, pl.LazyFrame):
        results = results.collect()
    if not isinstance(results, pl.DataFrame):
        raise ValueError(f"results must be a polars DataFrame, got {type(results).__name__}")
    missing = [c for c in _REQUIRED + extra if c not in results.columns]
    if missing:
        raise ValueError(f"results: column(s) {missing} missing (have {results.columns})")
    if results.height == 0:
        raise ValueError("results: no grasps (empty table)")
    return results


def _order(by: Any) -> tuple[pl.Expr, str]:
    """Sort key (descending = better) and its column name for ``rank``."""
    if isinstance(by, pl.Expr):
        return by, "score"
    if by in ("pfc", "p_fc"):
        return pl.col("p_fc"), "p_fc"
    if by == "epsilon":
        return pl.col("planned_epsilon"), "planned_epsilon"
    if by == "radius":
        return pl.col("radius"), "radius"
    raise ValueError(f'by must be "pfc", "epsilon", "radius" or a polars expression, got {by!r}')


def rank(results: pl.DataFrame, by: Any = "pfc") -> pl.DataFrame:
    """The grasps of each object ranked best first by ``by``.

    ``by``: ``"pfc"`` (P(fc), ties by planned epsilon), ``"epsilon"`` (planned epsilon),
    ``"radius"`` (robustness radius; needs a ``radius`` column) or a polars expression
    (higher is better). Returns the table sorted by object then rank, with a ``rank``
    column (1 = best, per object) and, for an expression, its value as ``score``.
    Ties are broken by planned epsilon, then grasp_id (see the module doc).
    """
    df = _check(results, ("radius",) if isinstance(by, str) and by == "radius" else ())
    key, name = _order(by)
    if isinstance(by, pl.Expr):
        df = df.with_columns(key.alias("score"))
        key = pl.col("score")
    df = df.sort(
        ["object", name, "planned_epsilon", "grasp_id"], descending=[False, True, True, False], nulls_last=True
    )
    return df.with_columns(pl.int_range(1, pl.len() + 1).over("object").cast(pl.UInt32).alias("rank")).select(
        ["object", "rank"] + [c for c in df.columns if c not in ("object", "rank")]
    )


def best_choices(results: pl.DataFrame) -> pl.DataFrame:
    """Per object: the epsilon-best and the P(fc)-best grasp.

    Columns: ``object, n_grasps, best_by_epsilon, its_planned_epsilon, its_p_fc,
    best_by_pfc, best_p_fc, gain`` (best_p_fc - its_p_fc, >= 0), ``differ`` (bool).
    Sorted by object.
    """
    df = _check(results)
    by_eps = (
        rank(df, "epsilon")
        .filter(pl.col("rank") == 1)
        .select(
            "object",
            pl.col("grasp_id").alias("best_by_epsilon"),
            pl.col("planned_epsilon").alias("its_planned_epsilon"),
            pl.col("p_fc").alias("its_p_fc"),
        )
    )
    by_pfc = (
        rank(df, "pfc")
        .filter(pl.col("rank") == 1)
        .select("object", pl.col("grasp_id").alias("best_by_pfc"), pl.col("p_fc").alias("best_p_fc"))
    )
    n = df.group_by("object").agg(pl.len().cast(pl.UInt32).alias("n_grasps"))
    out = n.join(by_eps, on="object").join(by_pfc, on="object").sort("object")
    # On equal P(fc) the epsilon choice is as good: count it as the same choice.
    return out.with_columns(
        (pl.col("best_p_fc") - pl.col("its_p_fc")).alias("gain"),
        ((pl.col("best_by_epsilon") != pl.col("best_by_pfc")) & (pl.col("best_p_fc") > pl.col("its_p_fc"))).alias(
            "differ"
        ),
    )


def spearman(x, y) -> tuple[float | None, float | None]:
    """Spearman's rho and its two-sided p-value (scipy.stats.spearmanr, average ranks for
    ties); ``(None, None)`` with fewer than 3 points or a constant input."""
    from scipy import stats

    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if len(x) < 3 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return None, None
    r = stats.spearmanr(x, y)
    rho, p = float(r.statistic if hasattr(r, "statistic") else r[0]), float(r.pvalue if hasattr(r, "pvalue") else r[1])
    return (None if math.isnan(rho) else rho), (None if math.isnan(p) else p)


def statistics(results: pl.DataFrame, high_epsilon: float = HIGH_EPSILON) -> dict:
    """The paper's statistics of a study (Sec. III).

    Returns a dict: ``n_objects, n_grasps, mean_gain`` (mean over objects of the P(fc)-best
    grasp's P(fc) minus the epsilon-best's; paper 0.19), ``n_differ`` (objects whose two
    choices differ; paper 72 of 96), ``spearman_rho, spearman_p`` (planned epsilon vs
    P(fc), every grasp), ``high_epsilon, n_high, n_objects_high, spearman_rho_high,
    spearman_p_high`` (grasps with planned epsilon > high_epsilon). Correlations are None
    where undefined (< 3 grasps or a constant column).
    """
    df = _check(results)
    best = best_choices(df)
    rho, p = spearman(df["planned_epsilon"], df["p_fc"])
    hi = df.filter(pl.col("planned_epsilon") > high_epsilon)
    rho_h, p_h = spearman(hi["planned_epsilon"], hi["p_fc"]) if hi.height else (None, None)
    return {
        "n_objects": best.height,
        "n_grasps": df.height,
        "mean_gain": float(best["gain"].mean()),
        "n_differ": int(best["differ"].sum()),
        "spearman_rho": rho,
        "spearman_p": p,
        "high_epsilon": float(high_epsilon),
        "n_high": hi.height,
        "n_objects_high": hi["object"].n_unique() if hi.height else 0,
        "spearman_rho_high": rho_h,
        "spearman_p_high": p_h,
    }


def radius_from_poses(poses: pl.DataFrame | pl.LazyFrame) -> pl.DataFrame:
    """The robustness radius of each grasp from its per-pose table: the smallest normalised
    error ``||(dx / 10 mm, dy / 10 mm, dtheta / 20 deg)||`` among the poses that are not
    force closure (the same definition as :func:`pfc_rs.grid.robustness_radius`, over the
    evaluated poses); +inf when every pose is. Columns: grasp_id, radius."""
    lf = poses.lazy() if isinstance(poses, pl.DataFrame) else poses
    norm = (
        (pl.col("dx_mm") / RADIUS_SCALE_MM) ** 2
        + (pl.col("dy_mm") / RADIUS_SCALE_MM) ** 2
        + (pl.col("dtheta_deg") / RADIUS_SCALE_DEG) ** 2
    ).sqrt()
    return (
        lf.group_by("grasp_id", maintain_order=True)
        .agg(norm.filter(~pl.col("fc")).min().fill_null(float("inf")).alias("radius"))
        .collect()
    )


def format_statistics(s: dict) -> str:
    """The statistics as a few lines of text, next to the paper's values."""

    def f(v, fmt=".3f"):
        return "n/a" if v is None else format(v, fmt)

    return "\n".join(
        [
            f"objects: {s['n_objects']}, grasps: {s['n_grasps']}",
            f"mean P(fc) gain of the P(fc)-best over the epsilon-best grasp: {f(s['mean_gain'])} (paper: 0.19)",
            f"objects where the two choices differ: {s['n_differ']} of {s['n_objects']} (paper: 72 of 96)",
            f"Spearman rho(planned epsilon, P(fc)): {f(s['spearman_rho'])} (p = {f(s['spearman_p'], '.3g')})",
            f"  planned epsilon > {s['high_epsilon']:g}: {s['n_high']} grasps on {s['n_objects_high']} objects, "
            f"rho {f(s['spearman_rho_high'])} (p = {f(s['spearman_p_high'], '.3g')})",
        ]
    )


# ---------------------------------------------------------------------------
# The paper-scale study: our statistics beside the paper's, with their uncertainty

#: The paper's numbers (Weisz & Allen 2012, Sec. III and Fig. 4): 480 grasps, the top 5 by
#: epsilon on 96 PSB tools in the CGDB; mean P(fc) gain 0.19; the choices differ on 72
#: objects; only 5 objects have a grasp with planned epsilon above 0.2.
PAPER = {"n_objects": 96, "n_grasps": 480, "mean_gain": 0.19, "n_differ": 72, "n_objects_high": 5}
#: Two-sided 95 % normal quantile for the "beyond sampling uncertainty" test.
Z95 = 1.959963984540054


def choice_uncertainty(results: pl.DataFrame, poses: pl.DataFrame | pl.LazyFrame | None = None) -> pl.DataFrame:
    """:func:`best_choices` with the sampling uncertainty of each object's gain.

    The evaluated poses are taken as a sample of the error model's distribution. With the
    per-pose table (columns ``grasp_id, dx_mm, dy_mm, dtheta_deg, fc``) the standard error of
    the gain is the paired one, ``sd(fc_best - fc_eps) / sqrt(n)`` over the common poses;
    without it, the unpaired binomial ``sqrt(p1 (1 - p1) / n + p2 (1 - p2) / n)``. Adds
    ``gain_se``, ``gain_low`` (gain - 1.96 se) and ``differ_beyond`` (the choices differ and
    the gain exceeds 1.96 standard errors).
    """
    df = _check(results)
    best = best_choices(df)
    n_of = dict(
        zip(
            df["grasp_id"].to_list(),
            (df["n_poses"] if "n_poses" in df.columns else pl.Series([None] * df.height)).to_list(),
        )
    )
    se: dict[str, float] = {}
    lf = None if poses is None else (poses.lazy() if isinstance(poses, pl.DataFrame) else poses)
    pairs = [(r["object"], r["best_by_pfc"], r["best_by_epsilon"]) for r in best.iter_rows(named=True)]
    if lf is not None:
        wanted = sorted({g for _, a, b in pairs if a != b for g in (a, b)})
        key = ["dx_mm", "dy_mm", "dtheta_deg"]
        sub = (
            lf.filter(pl.col("grasp_id").is_in(wanted)).select(["grasp_id"] + key + ["fc"]).collect()
            if wanted
            else None
        )
        for o, a, b in pairs:
            if a == b or sub is None:
                continue
            pa = sub.filter(pl.col("grasp_id") == a).select(key + [pl.col("fc").cast(pl.Float64).alias("fa")])
            pb = sub.filter(pl.col("grasp_id") == b).select(key + [pl.col("fc").cast(pl.Float64).alias("fb")])
            j = pa.join(pb, on=key)
            if j.height >= 2:
                d = (j["fa"] - j["fb"]).to_numpy()
                se[o] = float(np.std(d, ddof=1) / math.sqrt(len(d)))
    rows = []
    for r in best.iter_rows(named=True):
        o = r["object"]
        if r["best_by_pfc"] == r["best_by_epsilon"]:
            s = 0.0
        elif o in se:
            s = se[o]
        else:
            n = n_of.get(r["best_by_pfc"]) or 0
            p1, p2 = r["best_p_fc"], r["its_p_fc"]
            s = math.sqrt(p1 * (1 - p1) / n + p2 * (1 - p2) / n) if n else float("nan")
        rows.append(s)
    out = best.with_columns(pl.Series("gain_se", rows, dtype=pl.Float64))
    return out.with_columns(
        (pl.col("gain") - Z95 * pl.col("gain_se")).alias("gain_low"),
        (pl.col("differ") & (pl.col("gain") > Z95 * pl.col("gain_se"))).alias("differ_beyond"),
    )


def grasp_types(results: pl.DataFrame) -> pl.DataFrame:
    """Statistics split by grasp type (``fingertip`` column: every planned contact on a
    fingertip link, no phase 2b): grasps, share, median planned epsilon, mean and median
    P(fc), share with P(fc) < 0.9, mean planned contacts, Spearman of epsilon and P(fc)."""
    df = _check(results, ("fingertip",))
    out = []
    for t in (True, False):
        d = df.filter(pl.col("fingertip") == t)
        if d.height == 0:
            continue
        rho, _ = spearman(d["planned_epsilon"], d["p_fc"])
        out.append(
            {
                "grasp_type": "fingertip" if t else "non-fingertip (phase 2b)",
                "n_grasps": d.height,
                "share": d.height / df.height,
                "median_planned_epsilon": float(d["planned_epsilon"].median()),
                "mean_p_fc": float(d["p_fc"].mean()),
                "median_p_fc": float(d["p_fc"].median()),
                "share_p_fc_below_0.9": float((d["p_fc"] < 0.9).mean()),
                "mean_contacts": float(d["n_planned_contacts"].mean()) if "n_planned_contacts" in d.columns else None,
                "spearman_rho": rho,
            }
        )
    return pl.DataFrame(out)


def study_statistics(
    results: pl.DataFrame, poses: pl.DataFrame | pl.LazyFrame | None = None, high_epsilon: float = HIGH_EPSILON
) -> dict:
    """:func:`statistics` plus what the paper-scale comparison needs: the mean gain's 95 %
    interval over objects (mean +- 1.96 sd / sqrt(objects)), the objects that differ beyond
    the sampling uncertainty of their gain (:func:`choice_uncertainty`) next to the raw
    count, objects whose every grasp has P(fc) >= 0.99 (where no choice can gain), the share
    of grasps below planned epsilon 0.2, and, with the columns, the share of fingertip grasps
    and the contacts per grasp."""
    df = _check(results)
    s = statistics(df, high_epsilon)
    cu = choice_uncertainty(df, poses)
    gains = cu["gain"].to_numpy()
    sd = float(np.std(gains, ddof=1)) if len(gains) > 1 else float("nan")
    half = Z95 * sd / math.sqrt(len(gains)) if len(gains) > 1 else float("nan")
    saturated = df.group_by("object").agg((pl.col("p_fc") >= 0.99).all().alias("all")).filter(pl.col("all")).height
    lo_ = df.filter(pl.col("planned_epsilon") <= high_epsilon)
    rho_l, p_l = spearman(lo_["planned_epsilon"], lo_["p_fc"]) if lo_.height else (None, None)
    s.update(
        {
            "spearman_rho_low": rho_l,
            "spearman_p_low": p_l,
            "mean_gain_ci95": (s["mean_gain"] - half, s["mean_gain"] + half),
            "n_differ_beyond": int(cu["differ_beyond"].sum()),
            "n_objects_saturated": saturated,
            "share_epsilon_below_high": float((df["planned_epsilon"] < high_epsilon).mean()),
            "median_planned_epsilon": float(df["planned_epsilon"].median()),
            "median_p_fc": float(df["p_fc"].median()),
            "share_p_fc_below_0.9": float((df["p_fc"] < 0.9).mean()),
        }
    )
    if "fingertip" in df.columns:
        s["share_fingertip"] = float(df["fingertip"].cast(pl.Float64).mean())
    if "n_planned_contacts" in df.columns:
        s["mean_contacts"] = float(df["n_planned_contacts"].mean())
    return s


def format_study(s: dict) -> str:
    """The study's statistics as text lines, each beside the paper's value."""

    def f(v, fmt=".3f"):
        return "n/a" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, fmt)

    lo, hi = s.get("mean_gain_ci95", (None, None))
    lines = [
        f"objects: {s['n_objects']} (paper: {PAPER['n_objects']}), grasps: {s['n_grasps']} (paper: {PAPER['n_grasps']})",
        f"mean P(fc) gain of the P(fc)-best over the epsilon-best grasp: {f(s['mean_gain'])} "
        f"(95% interval over objects {f(lo)} to {f(hi)}; paper: {PAPER['mean_gain']})",
        f"objects where the two choices differ: {s['n_differ']} of {s['n_objects']} raw, "
        f"{s.get('n_differ_beyond', 'n/a')} beyond the sampling uncertainty of their gain "
        f"(paper: {PAPER['n_differ']} of {PAPER['n_objects']})",
        f"objects with every grasp at P(fc) >= 0.99 (no choice can gain): {s.get('n_objects_saturated', 'n/a')}",
        f"Spearman rho(planned epsilon, P(fc)): {f(s['spearman_rho'])} (p = {f(s['spearman_p'], '.3g')}); "
        f"at planned epsilon <= {s['high_epsilon']:g}: {f(s.get('spearman_rho_low'))} (p = {f(s.get('spearman_p_low'), '.3g')}); "
        f"paper: no correlation below {s['high_epsilon']:g}",
        f"  planned epsilon > {s['high_epsilon']:g}: {s['n_high']} grasps on {s['n_objects_high']} objects "
        f"(paper: {PAPER['n_objects_high']} objects), rho {f(s['spearman_rho_high'])}",
        f"planned epsilon: median {f(s.get('median_planned_epsilon'))}, "
        f"{f(100 * s.get('share_epsilon_below_high', float('nan')), '.0f')}% below {s['high_epsilon']:g}",
        f"P(fc): median {f(s.get('median_p_fc'))}, {f(100 * s.get('share_p_fc_below_0.9', float('nan')), '.0f')}% below 0.9",
    ]
    if "share_fingertip" in s:
        lines.append(
            f"fingertip grasps: {f(100 * s['share_fingertip'], '.0f')}%; "
            f"planned contacts per grasp: {f(s.get('mean_contacts'), '.2f')} on average"
        )
    return "\n".join(lines)


def why_they_differ(results: pl.DataFrame, s: dict | None = None) -> list[str]:
    """Short, data-driven reasons why a study's statistics differ from the paper's: the grasp
    population (epsilon, grasp types), saturation of P(fc), the split by grasp type, and the
    fixed differences of the setup (objects, link shapes). One sentence per item."""
    df = _check(results)
    s = s or study_statistics(df)
    out = []
    share_hi_objects = s["n_objects_high"] / s["n_objects"] if s["n_objects"] else float("nan")
    out.append(
        f"Planned epsilon: median {s['median_planned_epsilon']:.3f}, {100 * s['share_epsilon_below_high']:.0f}% of grasps "
        f"below {s['high_epsilon']:g}; {s['n_objects_high']} of {s['n_objects']} objects ({100 * share_hi_objects:.0f}%) have a "
        f"grasp above it, against {PAPER['n_objects_high']} of {PAPER['n_objects']} (5%) in the paper's CGDB grasps."
    )
    if "fingertip" in df.columns:
        t = grasp_types(df)
        rows = {r["grasp_type"]: r for r in t.iter_rows(named=True)}
        ft, nf = rows.get("fingertip"), rows.get("non-fingertip (phase 2b)")
        msg = f"{100 * s['share_fingertip']:.0f}% of the grasps are fingertip grasps (no phase 2b under pose error)."
        if ft and nf:
            msg += (
                f" Their mean P(fc) is {ft['mean_p_fc']:.3f} ({100 * ft['share_p_fc_below_0.9']:.0f}% below 0.9) against "
                f"{nf['mean_p_fc']:.3f} ({100 * nf['share_p_fc_below_0.9']:.0f}%) for grasps that approach on to contact."
            )
        elif ft:
            msg += f" Their mean P(fc) is {ft['mean_p_fc']:.3f}, {100 * ft['share_p_fc_below_0.9']:.0f}% below 0.9."
        out.append(msg)
    counts = df.group_by("object").len()["len"]
    short = int((counts < counts.max()).sum())
    if short:
        out.append(
            f"{short} of {s['n_objects']} objects have fewer than {counts.max()} grasps (the planner found fewer "
            f"distinct force-closure final grasps), so fewer choices and less room for a gain there."
        )
    out.append(
        f"{s['n_objects_saturated']} of {s['n_objects']} objects have every grasp at P(fc) >= 0.99, where no choice can gain; "
        f"median P(fc) is {s['median_p_fc']:.3f} and {100 * s['share_p_fc_below_0.9']:.0f}% of grasps are below 0.9."
    )
    if "nominal_epsilon" in df.columns:
        same = (df["nominal_epsilon"] - df["planned_epsilon"]).abs() <= 1e-6
        out.append(
            f"The pipeline's unperturbed simulation (approach from the initial pose, pre-shape, close) reproduces the "
            f"planner's final grasp (closed from the pre-grasp) within 1e-6 in epsilon on {100 * float(same.mean()):.0f}% of "
            f"grasps; the rest touch during the approach or pre-shape, as a pipeline run from a CGDB pre-grasp does."
        )
    out.append(
        f"The choices differ on {s['n_differ']} objects, {s['n_differ_beyond']} of them beyond the sampling uncertainty of the "
        f"gain (1.96 standard errors over the evaluated poses); ties in P(fc) count as the same choice."
    )
    out.append(
        "The objects are procedural stand-ins for the paper's 96 Princeton Shape Benchmark tools (which cannot be "
        "downloaded here: `pfc_rs.datasets`), so shapes and sizes differ from the paper's set."
    )
    out.append(
        "The built-in Barrett's convex link shapes differ from GraspIt!'s link meshes (knuckle width, proximal-link "
        "section); side by side with GraspIt! on its mug, per-pose force-closure verdicts agree on 99.3% of poses at mu = 2 "
        "(shared/notes/peer-measurements.md)."
    )
    return out
