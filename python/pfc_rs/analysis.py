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
RADIUS_DEFINITION = (f"radius: robustness radius, the smallest normalised pose error ||(dx/{RADIUS_SCALE_MM:g} mm, "
                     f"dy/{RADIUS_SCALE_MM:g} mm, dtheta/{RADIUS_SCALE_DEG:g} deg)|| among the evaluated poses that are "
                     "not force closure (1 = a full-range error on one axis); inf = no evaluated pose fails")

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
    df = df.sort(["object", name, "planned_epsilon", "grasp_id"], descending=[False, True, True, False],
                 nulls_last=True)
    return df.with_columns(pl.int_range(1, pl.len() + 1).over("object").cast(pl.UInt32).alias("rank")).select(
        ["object", "rank"] + [c for c in df.columns if c not in ("object", "rank")])


def best_choices(results: pl.DataFrame) -> pl.DataFrame:
    """Per object: the epsilon-best and the P(fc)-best grasp.

    Columns: ``object, n_grasps, best_by_epsilon, its_planned_epsilon, its_p_fc,
    best_by_pfc, best_p_fc, gain`` (best_p_fc - its_p_fc, >= 0), ``differ`` (bool).
    Sorted by object.
    """
    df = _check(results)
    by_eps = rank(df, "epsilon").filter(pl.col("rank") == 1).select(
        "object", pl.col("grasp_id").alias("best_by_epsilon"), pl.col("planned_epsilon").alias("its_planned_epsilon"),
        pl.col("p_fc").alias("its_p_fc"))
    by_pfc = rank(df, "pfc").filter(pl.col("rank") == 1).select(
        "object", pl.col("grasp_id").alias("best_by_pfc"), pl.col("p_fc").alias("best_p_fc"))
    n = df.group_by("object").agg(pl.len().cast(pl.UInt32).alias("n_grasps"))
    out = n.join(by_eps, on="object").join(by_pfc, on="object").sort("object")
    # On equal P(fc) the epsilon choice is as good: count it as the same choice.
    return out.with_columns(
        (pl.col("best_p_fc") - pl.col("its_p_fc")).alias("gain"),
        ((pl.col("best_by_epsilon") != pl.col("best_by_pfc")) & (pl.col("best_p_fc") > pl.col("its_p_fc"))).alias("differ"),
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
    norm = ((pl.col("dx_mm") / RADIUS_SCALE_MM) ** 2 + (pl.col("dy_mm") / RADIUS_SCALE_MM) ** 2
            + (pl.col("dtheta_deg") / RADIUS_SCALE_DEG) ** 2).sqrt()
    return (lf.group_by("grasp_id", maintain_order=True)
            .agg(norm.filter(~pl.col("fc")).min().fill_null(float("inf")).alias("radius"))
            .collect())


def format_statistics(s: dict) -> str:
    """The statistics as a few lines of text, next to the paper's values."""

    def f(v, fmt=".3f"):
        return "n/a" if v is None else format(v, fmt)

    return "\n".join([
        f"objects: {s['n_objects']}, grasps: {s['n_grasps']}",
        f"mean P(fc) gain of the P(fc)-best over the epsilon-best grasp: {f(s['mean_gain'])} (paper: 0.19)",
        f"objects where the two choices differ: {s['n_differ']} of {s['n_objects']} (paper: 72 of 96)",
        f"Spearman rho(planned epsilon, P(fc)): {f(s['spearman_rho'])} (p = {f(s['spearman_p'], '.3g')})",
        f"  planned epsilon > {s['high_epsilon']:g}: {s['n_high']} grasps on {s['n_objects_high']} objects, "
        f"rho {f(s['spearman_rho_high'])} (p = {f(s['spearman_p_high'], '.3g')})",
    ])
