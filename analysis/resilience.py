"""The resilience study (sec. 4.5, Figures 6-8): how many fixed-courageous robots a swarm of
20 takes before its group behaviour changes, from a replicated sweep of 0..20 of them.

The sweep runs through :mod:`abm.sweep` (the same as ``abm sweep tracking --param
n_courageous=0:20 --param n_robots=20 --param shot_model=eq47-10pct --param
collect_every=10 --replications 30 --collect-steps``); :func:`summarise` reads any such
folder back, so the study can be re-drawn from a sweep run elsewhere (a dask cluster).
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from abm.report import Report, subplots
from abm.sweep import Sweep, read_results, read_steps, run_sweep
from analysis.check_table import DESCRIPTIVE

N_ROBOTS = 20
SHOT_MODEL = "eq47-10pct"
COLLECT_EVERY = 10
#: The snapshot time of Figures 6-8, and an earlier one (all robots out by step 20).
TIMES = (30, 60)
ROOT_SEED = 40_000
PAPER_CLAIM = "it takes up to half of the swarm to change the arising group behaviour"

#: (column, label) of the measures drawn; "@t" columns are read at model time t.
COHESION = [
    ("largest_cluster_fraction@60", "largest-cluster fraction, step 60"),
    ("n_clusters@60", "clusters, step 60"),
    ("spread@60", "spread (mean distance to centroid), step 60"),
    ("nn_distance@60", "nearest-neighbour distance, step 60"),
    ("spread@30", "spread, step 30"),
    ("largest_cluster_fraction_mean", "largest-cluster fraction, mission mean"),
    ("spread_mean", "spread, mission mean"),
    ("adaptive_courage", "courage of the adaptive robots"),
    ("best_location_error", "best location error"),
    ("total_time", "mission time (steps)"),
]
#: The measure whose change point answers the paper's claim, and the one that says broken.
PRIMARY = "spread@60"
BROKEN = "largest_cluster_fraction@60"


def design(replications: int, courageous: list[int], seed: int = ROOT_SEED) -> Sweep:
    """The resilience sweep: ``courageous`` of 20 robots fixed courageous, eq. 47 x 10%."""
    params = {
        "n_robots": N_ROBOTS,
        "n_courageous": list(courageous),
        "shot_model": SHOT_MODEL,
        "collect_every": COLLECT_EVERY,
    }
    return Sweep("tracking", params, replications, seed=seed, collect_steps=True)


def per_run(out: str | Path) -> pd.DataFrame:
    """One row per finished run: mission metrics, cohesion at TIMES, adaptive courage."""
    runs = read_results(out)
    runs = runs[runs["status"] == "ok"].copy()
    steps = read_steps(out)
    for t in TIMES:
        at = steps[steps["time"] == float(t)].set_index("run_id")
        for key in ("n_active", "n_clusters", "largest_cluster_fraction", "nn_distance", "spread"):
            runs[f"{key}@{t}"] = runs["run_id"].map(at[key])
    # courage_mean is over launched robots, fixed ones (courage 1) included
    launched = runs["n_robots"] - runs["n_never_launched"]
    adaptive = launched - runs["n_courageous"]
    value = (runs["courage_mean"] * launched - runs["n_courageous"]) / adaptive
    runs["adaptive_courage"] = value.where((runs["n_never_launched"] == 0) & (adaptive > 0))
    return runs


def mean_ci(values: pd.Series, level: float = 0.95) -> tuple[float, float, int]:
    """Mean and the half-width of its Student-t confidence interval (NaNs dropped)."""
    from scipy import stats  # here: the report's workers import this module, never call it

    v = values.dropna().to_numpy(dtype=float)
    if len(v) < 2:
        return (float(v.mean()) if len(v) else np.nan), np.nan, len(v)
    half = stats.t.ppf(0.5 + level / 2, len(v) - 1) * v.std(ddof=1) / np.sqrt(len(v))
    return float(v.mean()), float(half), len(v)


def summarise(runs: pd.DataFrame, columns: list[str]) -> pd.DataFrame:
    """Per number of courageous robots: mean, 95% CI half-width and n of each column."""
    rows = []
    for k, group in runs.groupby("n_courageous"):
        row: dict[str, Any] = {"n_courageous": int(k), "runs": len(group)}
        for col in columns:
            m, h, n = mean_ci(group[col])
            row.update({col: m, f"{col} ci": h, f"{col} n": n})
        rows.append(row)
    return pd.DataFrame(rows)


def change_point(runs: pd.DataFrame, column: str) -> int | None:
    """The smallest k > 0 whose ``column`` differs from k = 0 at the 5% level (Welch's
    t-test), or None if no k does."""
    from scipy import stats

    base = runs.loc[runs["n_courageous"] == 0, column].dropna()
    for k in sorted(runs["n_courageous"].unique()):
        if k == 0:
            continue
        other = runs.loc[runs["n_courageous"] == k, column].dropna()
        if len(base) >= 2 and len(other) >= 2:
            p = stats.ttest_ind(base, other, equal_var=False).pvalue
            if p < 0.05:
                return int(k)
    return None


def reproduce(report: Report) -> None:
    """Add the resilience section to the report (a sweep of 0..20 courageous robots)."""
    sec = report.section("Resilience: 0..20 fixed-courageous robots of 20 (sec. 4.5, Figures 6-8)")
    if report.quick:
        replications, courageous = 6, [0, 1, 2, 5, 10, 15, 20]
    else:
        replications, courageous = 30, list(range(N_ROBOTS + 1))
    sweep = design(replications, courageous)
    out = report.out_dir / "sweeps" / "resilience"
    shutil.rmtree(out, ignore_errors=True)  # a report is regenerated, never resumed
    summary = run_sweep(sweep, out, engine=report.engine, progress=report.show_progress)
    runs = per_run(out)
    columns = [c for c, _ in COHESION]
    table = summarise(runs, columns)

    sec.text(
        f"A sweep (`abm.sweep`, {sweep.n_runs} missions: n_courageous = "
        f"{_values(courageous)} of {N_ROBOTS}, {replications} replications each, shot model "
        f"10% of eq. 47, root seed {ROOT_SEED}; {summary.failed} failed). Cohesion is read "
        f"from the DataCollector every {COLLECT_EVERY} steps (robots within 2 sigma_R = 8 "
        "linked into clusters); *adaptive courage* is the mean courage of the robots that "
        "are not fixed, at their last update. Means with 95% t confidence intervals. "
        f"The missions are stored as Parquet in `sweeps/resilience/`."
    )
    shown = ["n_courageous", "runs"]
    for col in ("largest_cluster_fraction@60", "n_clusters@60", "spread@60", "nn_distance@60",
                "adaptive_courage", "total_time"):  # fmt: skip
        table[f"{col} (95% CI)"] = [
            f"{m:.2f} ± {h:.2f}" if np.isfinite(h) else f"{m:.2f}"
            for m, h in zip(table[col], table[f"{col} ci"], strict=True)
        ]
        shown.append(f"{col} (95% CI)")
    sec.table(table[shown])
    sec.figure(
        _figure(table),
        "resilience",
        f"Cohesion and mission measures against the number of fixed-courageous robots "
        f"(of {N_ROBOTS}, 10% of eq. 47), means with 95% confidence intervals.",
    )

    change = change_point(runs, PRIMARY)
    frac = table.set_index("n_courageous")[BROKEN]
    spread = table.set_index("n_courageous")[PRIMARY]
    worst = int(frac.idxmin())
    split = frac[frac < 0.9].index.tolist()
    # the smallest k after the worst from which every larger k holds 97% or more again
    whole = [k for k in frac.index if k > worst and (frac[frac.index >= k] >= 0.97).all()]
    sec.text(
        f"**Where the group breaks.** The spread at step 60 first differs from the "
        f"all-adaptive swarm (Welch's t-test, 5%) at {_k(change)} (spread {spread.iloc[0]:.2f} "
        f"with none). The largest cluster is smallest at {worst} courageous: "
        f"{frac[worst]:.2f} of the robots out"
        + (f"; under 90% of them at k = {', '.join(map(str, split))}" if split else "")
        + (
            f". From k = {whole[0]} on it holds 97% or more again: "
            if whole
            else ". It does not re-form: "
        )
        + "the courageous robots split a group off while they are few, and lead the whole "
        f'swarm once they are many. The paper: "{PAPER_CLAIM}" (Figures 6-8 show 2, 5 and '
        "10 of 20)."
    )
    sec.verdict(
        "Figures 6-8: up to half of the swarm changes the group behaviour",
        "a change with at most 10 of 20 courageous",
        f"spread at step 60 changes from {_k(change)}",
        change is not None and change <= N_ROBOTS // 2,
        "reproduced if the spread at step 60 differs from the all-adaptive swarm "
        "(Welch 5%) at some k <= 10: the claim is an upper bound",
        **DESCRIPTIVE,
    )
    sec.verdict(
        "Figures 6-8: the group breaks more as courageous robots are added, up to 10 of 20",
        "intact at 2, breaking at 5, broken at 10",
        f"largest cluster at step 60: {frac.get(2, np.nan):.2f} / {frac.get(5, np.nan):.2f} / "
        f"{frac.get(10, np.nan):.2f} at 2 / 5 / 10; lowest at {worst}",
        worst >= N_ROBOTS // 2,
        "reproduced if the largest-cluster fraction keeps falling up to k = 10 (its minimum "
        "at k >= 10)",
        **DESCRIPTIVE,
    )


def _values(ks: list[int]) -> str:
    if ks == list(range(ks[0], ks[-1] + 1)):
        return f"{ks[0]}..{ks[-1]}"
    return ", ".join(map(str, ks))


def _k(k: int | None) -> str:
    return "no k" if k is None else f"k = {k}"


def _figure(table: pd.DataFrame):
    n = len(COHESION)
    cols = 5
    fig, axes = subplots(-(-n // cols), cols, figsize=(3.4 * cols, 3.0 * -(-n // cols)))
    for ax, (col, label) in zip(axes.ravel(), COHESION, strict=False):
        x = table["n_courageous"]
        ax.errorbar(x, table[col], yerr=table[f"{col} ci"], fmt="o-", ms=3, capsize=2)
        ax.axvline(N_ROBOTS / 2, color="grey", ls=":", lw=1)
        ax.set_title(label, fontsize=9)
        ax.set_xlabel("fixed-courageous robots", fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    fig.tight_layout()
    return fig


#: expected seconds (quick, full), measured; they only order abm.report's work
reproduce.cost = (3.3, 13.0)  # type: ignore[attr-defined]
reproduce.preload = lambda quick: ("scipy.stats",)  # type: ignore[attr-defined]
