"""A sensitivity study's indices: SALib's analysis of the runs with bootstrap intervals, which
factor leads and which are above the null's noise, said in words, and the indices' figure."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from abm.core.errors import UsageError
from abm.core.validation import check_choice
from abm.studies.sensitivity.design import (
    CONF_LEVEL,
    INDEX_COLUMNS,
    METHODS,
    NULL,
    RESAMPLES,
    Factor,
    problem,
)


def analyze(
    method: str,
    factors: Sequence[Factor],
    x: np.ndarray,
    outputs: pd.DataFrame,
    *,
    seed: int,
    levels: int = 4,
    dummy: bool = False,
) -> tuple[pd.DataFrame, list[str]]:
    """Indices of every column of ``outputs`` (one row per sample row of ``x``).

    Returns the tidy table (``parameter``, ``metric``, the method's columns, with
    ``dummy`` the :data:`NULL` factor's rows and ``above_noise``) and notes on the metrics left
    out (constant, or undefined at some point) or analysed in part: under Morris a metric
    undefined at some points is analysed on the trajectories where it is defined
    throughout (its elementary effects need both ends), if at least two remain. Intervals:
    :data:`RESAMPLES` bootstrap resamples at level :data:`CONF_LEVEL`.
    """
    check_choice("method", method, METHODS)
    prob = problem(factors, dummy=dummy)
    x = np.asarray(x, dtype=float)
    rows, skipped = [], []
    for metric in outputs.columns:
        y = outputs[metric].to_numpy(dtype=float)
        xm = x
        if not np.all(np.isfinite(y)):
            bad = int((~np.isfinite(y)).sum())
            if bad == len(y):
                skipped.append(f"{metric} (undefined at every point: not analysed)")
                continue
            if method != "morris":
                skipped.append(f"{metric} (undefined at {bad} points)")
                continue
            size = prob["num_vars"] + 1  # one Morris trajectory
            whole = np.isfinite(y.reshape(-1, size)).all(axis=1)
            if whole.sum() < 2:
                skipped.append(f"{metric} (undefined at {bad} points)")
                continue
            xm = x.reshape(-1, size, x.shape[1])[whole].reshape(-1, x.shape[1])
            y = y.reshape(-1, size)[whole].ravel()
            skipped.append(
                f"{metric} (on {int(whole.sum())} of {len(whole)} trajectories: "
                "undefined on the others)"
            )
        if np.ptp(y) == 0:
            skipped.append(f"{metric} (constant)")
            continue
        if method == "morris":
            from SALib.analyze import morris

            res = morris.analyze(
                prob, xm, y, num_levels=levels, seed=seed,
                num_resamples=RESAMPLES, conf_level=CONF_LEVEL,
            )  # fmt: skip
        else:
            from SALib.analyze import sobol

            res = sobol.analyze(
                prob, y, calc_second_order=False, seed=seed,
                num_resamples=RESAMPLES, conf_level=CONF_LEVEL,
            )  # fmt: skip
        for i, name in enumerate(prob["names"]):
            rows.append(
                {
                    "parameter": name,
                    "metric": metric,
                    **{c: float(res[c][i]) for c in INDEX_COLUMNS[method]},
                }
            )
    cols = ["parameter", "metric", *INDEX_COLUMNS[method]]
    table = pd.DataFrame(rows, columns=cols)
    return (mark_above_noise(table) if dummy else table), skipped


def main_index(indices: pd.DataFrame) -> tuple[str, str]:
    """The main index of a table and its interval's column: mu* (Morris) or ST (Sobol)."""
    return ("mu_star", "mu_star_conf") if "mu_star" in indices else ("ST", "ST_conf")


def mark_above_noise(indices: pd.DataFrame) -> pd.DataFrame:
    """``indices`` with ``above_noise``: per metric, True where a factor's main index minus
    its conf exceeds the :data:`NULL` factor's plus its conf (False for the null itself)."""
    key, conf = main_index(indices)
    out = indices.copy()
    null = out[out.parameter == NULL]
    if null.metric.duplicated().any():
        raise ValueError(f"one {NULL} row per metric; got {len(null)}")
    null = null.set_index("metric")
    ceiling = out.metric.map(null[key] + null[conf])
    if out.metric.map(lambda m: m not in null.index).any():
        missing = sorted(set(out.metric[~out.metric.isin(null.index)]))
        raise ValueError(f"no {NULL} row for metric(s) {missing}")
    out["above_noise"] = (out[key] - out[conf] > ceiling) & (out.parameter != NULL)
    return out


def leader(indices: pd.DataFrame, metric: str) -> str | None:
    """The factor of ``metric`` whose interval's lower bound clears every other factor's
    upper bound and the :data:`NULL` factor's, or None: at most one can (its index is then
    the largest too), and none where an interval is undefined."""
    key, conf = main_index(indices)
    d = indices[indices.metric == metric]
    lower, upper = d[key] - d[conf], d[key] + d[conf]
    for i in d.index[d.parameter != NULL]:
        others = upper.drop(i)
        if len(others) and bool((lower[i] > others).all()):
            return str(d.parameter[i])
    return None


def describe(indices: pd.DataFrame, metric: str) -> str:
    """One sentence on ``metric`` from its rows' intervals (index +- conf) alone, each
    number to 3 significant digits (as the report's table prints them).

    A factor "stands out" only when its lower bound clears every other factor's upper
    bound and the null factor's (:func:`leader`); otherwise "no factor stands out", with
    every interval. Then which factors are above noise (lower bound above the null's upper
    bound, ``above_noise``) and which are not, with the null factor's interval.
    """
    key, conf = main_index(indices)
    label = "mu*" if key == "mu_star" else "ST"
    d = indices[indices.metric == metric]
    if d.empty:
        return f"{metric}: not analysed."
    d = mark_above_noise(d)  # (recomputed: the sentence rests on the intervals alone)
    null = d[d.parameter == NULL].iloc[0]
    d = d[d.parameter != NULL].sort_values(key, ascending=False)

    def show(r: Any) -> str:
        return f"{r.parameter} ({label} {r[key]:.3g} +- {r[conf]:.3g})"

    noise = f"the null factor's {label} {null[key]:.3g} +- {null[conf]:.3g}"
    above, below = list(d.parameter[d.above_noise]), list(d.parameter[~d.above_noise])
    if not above:
        rest = f"none is above noise ({noise})"
    elif not below:
        rest = f"every factor is above noise ({noise})"
    else:
        rest = f"above noise: {', '.join(above)}; not above noise ({noise}): {', '.join(below)}"
    top = leader(indices, metric)
    if top is None:
        shown = ", ".join(show(r) for _, r in d.iterrows())
        return f"{metric}: no factor stands out: {shown}; {rest}."
    first = d[d.parameter == top].iloc[0]
    others = ", ".join(show(r) for _, r in d[d.parameter != top].iterrows())
    then = f", then {others}" if others else ""
    return (
        f"{metric}: {show(first)} stands out (its interval clears every other factor's and "
        f"the null factor's){then}; {rest}."
    )


def _and(items: Sequence[str]) -> str:
    return items[0] if len(items) == 1 else f"{', '.join(items[:-1])} and {items[-1]}"


def _point_means(
    ok: pd.DataFrame, n_points: int, metrics: Sequence[str] | None, exclude: set[str]
) -> pd.DataFrame:
    """Per design point, the mean over its replications of each numeric metric."""
    numeric = [
        c
        for c in ok.columns
        if c not in exclude and pd.api.types.is_numeric_dtype(ok[c]) and ok[c].dtype != bool
    ]
    if metrics is not None:
        unknown = [m for m in metrics if m not in ok.columns]
        if unknown and len(ok):  # (checked before the runs unless the model's probe failed)
            raise UsageError(f"metrics {unknown} are not among the run's metrics {numeric}")
        numeric = list(metrics)
        ok = ok.reindex(columns=[*ok.columns, *unknown])  # no run ok: undefined (NaN)
    means = ok.groupby("point")[numeric].mean()
    return means.reindex(range(n_points))  # a point with no ok run is undefined (NaN)


def indices_figure(indices: pd.DataFrame, method: str, metrics: Sequence[str] | None = None):
    """One horizontal bar panel per metric: mu* (Morris) or S1 and ST (Sobol), with intervals;
    a dotted line at the null factor's upper bound (mu* or ST) where the table has it."""
    import matplotlib.pyplot as plt

    names = list(metrics or dict.fromkeys(indices.metric))
    n = max(len(names), 1)
    cols = min(n, 3)
    rows = math.ceil(n / cols)
    height = 0.6 + 0.4 * max(indices.parameter.nunique(), 2)
    fig, axes = plt.subplots(rows, cols, figsize=(4.4 * cols, height * rows), squeeze=False)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    for ax, metric in zip(axes.flat, names, strict=False):
        d = indices[indices.metric == metric]
        y = np.arange(len(d))
        key, conf = main_index(indices)
        noise = d[d.parameter == NULL]
        if len(noise):  # the null factor's upper bound: what noise and the estimator give
            ax.axvline(float(noise[key].iloc[0] + noise[conf].iloc[0]), color="grey", ls=":")
        if method == "morris":
            ax.barh(y, d.mu_star, xerr=d.mu_star_conf, color="tab:blue", capsize=3)
            ax.set_xlabel("mu* (mean |elementary effect|)")
        else:
            ax.barh(y - 0.2, d.S1, 0.4, xerr=d.S1_conf, label="S1 (first order)", capsize=3)
            ax.barh(y + 0.2, d.ST, 0.4, xerr=d.ST_conf, label="ST (total)", capsize=3)
            ax.set_xlabel("Sobol index")
            ax.legend(fontsize="small")
        ax.set_yticks(y, d.parameter)
        ax.set_title(metric, fontsize="medium")
    fig.tight_layout()
    return fig
