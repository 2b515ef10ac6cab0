"""Report sections beyond the paper: which readings reproduce which table (``abm explore``)
and what the tracking results depend on (``abm sensitivity``, Morris screening)."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import pandas as pd

from abm.explore import ExploreResult, _slug, load_spec, paper_row, run_explore
from abm.report import Report
from abm.sensitivity import Factor, indices_figure, run_sensitivity
from abm.sweep import read_results, read_steps

#: A table counts as reproduced by a reading when its score (RMS of |ours - paper| in the
#: paper's standard errors) is below this.
REPRODUCED_BELOW = 2.0
SCENARIOS = ("zero-sum", "leaving-room", "tracking")
ROOT_SEED = 50_000

#: The tracking factors of "What the results depend on" and their ranges.
FACTORS = (
    Factor("eta", 0.001, 0.05),
    Factor("reading.robot_sigma", 2.0, 8.0),
    Factor("reading.fear_bump", 0.0, 0.5),
    Factor("shot_factor", 0.02, 0.2),
    Factor("reading.shielding", 0.0, 1.0),
)
COHESION_STEP = 60
SENSITIVITY_METRICS = (
    "best_location_error",
    "mean_location_error",
    "total_time",
    "cooperation_mean",
    f"nn_distance@{COHESION_STEP}",
    f"largest_cluster_fraction@{COHESION_STEP}",
)


def reproduce_readings(report: Report) -> None:
    """Section "Which readings reproduce the paper": every scenario's explore, ranked."""
    sec = report.section("Which readings reproduce the paper (abm explore)")
    sec.text(
        "Each scenario's documented reading choices are run as a full factorial (the sweep "
        "engine, `abm explore <scenario>`), and each reading is scored per published number "
        "by z = |ours - paper| / se, se being the standard error of the paper's own number "
        "(its sd over its runs / sqrt(runs); `analysis/readings.py` says which for each "
        "number). A table's score is the RMS of its z, the combined score the mean of the "
        f"table scores; a table counts as reproduced below {REPRODUCED_BELOW:g}."
        + (" Quick mode: fewer choices and replications." if report.quick else "")
    )
    for scenario in SCENARIOS:
        spec = load_spec(scenario, quick=True)
        out = report.out_dir / "sweeps" / f"explore-{scenario}"
        shutil.rmtree(out, ignore_errors=True)  # a report is regenerated, never resumed
        reps = max(2, spec.replications // 2) if report.quick else spec.replications
        res = run_explore(
            scenario, out, spec=spec, replications=reps, seed=ROOT_SEED,
            progress=report.show_progress,
        )  # fmt: skip
        _explore_block(sec, res)


def _explore_block(sec: Any, res: ExploreResult) -> None:
    spec, t = res.spec, res.table
    choices = list(spec.choices)
    sec.text(
        f"**{spec.scenario}**: {len(t)} readings x {len(spec.conditions())} condition(s), "
        f"{res.n_runs} runs ({res.failed} failed), stored in `sweeps/explore-{spec.scenario}/`."
    )
    score_cols = [f"score_{_slug(tb)}" for tb in res.tables]
    shown = t[["rank", *choices, *score_cols, "score"]].head(5)
    sec.table(shown, floatfmt=".2f")
    best = t.iloc[0]
    paper = paper_row(spec)
    sec.table(
        [
            {"number": label, "paper": value, "best reading": best[label],
             "z": abs(best[label] - value) / tg.se}
            for (label, value), tg in zip(paper.items(), spec.targets, strict=True)
        ],
        floatfmt=".3f",
    )  # fmt: skip
    for table, col in zip(res.tables, score_cols, strict=True):
        top = t.sort_values(col, kind="stable").iloc[0]
        sec.verdict(
            f"{spec.scenario}: some reading reproduces {table}",
            f"score < {REPRODUCED_BELOW:g}",
            f"best {top[col]:.2f} ({_reading(top, choices)})",
            bool(top[col] < REPRODUCED_BELOW),
        )
    together = (t[score_cols] < REPRODUCED_BELOW).all(axis=1)
    sec.verdict(
        f"{spec.scenario}: one reading reproduces every table",
        "the paper's claims hold together",
        f"{int(together.sum())} of {len(t)} readings"
        + (f" (best: {_reading(t[together].iloc[0], choices)})" if together.any() else ""),
        bool(together.any()),
    )


def cohesion_at_step(folder: Path, step: int = COHESION_STEP) -> pd.DataFrame:
    """The runs table of a sweep folder with the cohesion measures read at ``step``."""
    runs = read_results(folder)
    at = read_steps(folder)
    at = at[at["time"] == float(step)].set_index("run_id")
    for key in ("nn_distance", "largest_cluster_fraction", "spread"):
        runs[f"{key}@{step}"] = runs["run_id"].map(at[key])
    return runs


def _reading(row: pd.Series, choices: list[str]) -> str:
    return ", ".join(f"{c}={row[c]}" for c in choices)


def reproduce_sensitivity(report: Report) -> None:
    """Section "What the results depend on": Morris screening of the tracking mission."""
    sec = report.section("What the results depend on (abm sensitivity, tracking)")
    samples, reps = (4, 2) if report.quick else (10, 4)
    out = report.out_dir / "sweeps" / "sensitivity-tracking"
    shutil.rmtree(out, ignore_errors=True)
    res = run_sensitivity(
        "tracking", "morris", FACTORS, out, samples=samples, replications=reps,
        seed=ROOT_SEED, fixed={"n_robots": 20, "shot_model": "eq47", "collect_every": 10},
        metrics=SENSITIVITY_METRICS, collect_steps=True, derive=cohesion_at_step,
        progress=report.show_progress,
    )  # fmt: skip
    sec.text(
        f"Morris screening (SALib; {samples} trajectories of {len(FACTORS) + 1} points, "
        f"{reps} seeds per point, {res.n_runs} missions of 20 robots under eq. 47, "
        f"{res.failed} failed). Factors: "
        + ", ".join(f"{f.name} in [{f.low:g}, {f.high:g}]" for f in FACTORS)
        + ". mu* is the mean absolute elementary effect with its bootstrap 95% interval, in "
        "the metric's units per factor range (SALib scales each factor to [0, 1]: for a "
        "linear response mu* is the change across the whole range); sigma large against mu* "
        "means interactions or non-linearity. Cohesion is read at step "
        f"{COHESION_STEP} (nearest-neighbour distance and largest-cluster fraction of the "
        "active robots; a point whose seeds all had fewer than two robots out is undefined)."
        + (f" Notes: {'; '.join(res.skipped)}." if res.skipped else "")
    )
    idx = res.indices.copy()
    idx["rank"] = idx.groupby("metric").mu_star.rank(ascending=False).astype(int)
    sec.table(idx.sort_values(["metric", "rank"]), floatfmt=".3f")
    sec.figure(
        indices_figure(res.indices, "morris"),
        "sensitivity-tracking",
        "Morris mu* per metric (tracking)",
    )
    for metric in SENSITIVITY_METRICS:
        d = idx[idx.metric == metric].sort_values("mu_star", ascending=False)
        if len(d) < 2:
            continue
        first, second = d.iloc[0], d.iloc[1]
        clear = first.mu_star - first.mu_star_conf > second.mu_star + second.mu_star_conf
        sec.text(
            f"- **{metric}**: {first.parameter} dominates (mu* {first.mu_star:.3g} "
            f"+- {first.mu_star_conf:.2g}), then {second.parameter} ({second.mu_star:.3g} "
            f"+- {second.mu_star_conf:.2g}); "
            + ("the intervals separate them." if clear else "their intervals overlap.")
        )
