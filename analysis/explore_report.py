"""Report sections beyond the paper: which readings reproduce which table (``abm explore``)
and what the tracking results depend on (``abm sensitivity``, Morris screening)."""

from __future__ import annotations

import shutil
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from abm.explore import (
    ALPHA,
    AT_CONFIDENCE,
    CONFIDENCE,
    CONSISTENT,
    RESAMPLES,
    ExploreResult,
    _slug,
    load_spec,
    run_explore,
    screened,
)
from abm.report import DIFFERS, REPRODUCED, Report
from abm.sensitivity import (
    CALIBRATED_SAMPLES,
    CONF_LEVEL,
    NULL,
    Factor,
    SensitivityWarning,
    describe,
    run_sensitivity,
)
from abm.sensitivity import RESAMPLES as SA_RESAMPLES
from abm.sweep import read_results, read_steps
from abm.validation import check_choice
from analysis.check_table import (
    Quote,
    check_cell,
    check_sentence,
    explore_sizes_text,
    power_sentence,
    quote,
    sensitivity_sizes_text,
)

SCENARIOS = ("zero-sum", "leaving-room", "tracking")
ROOT_SEED = 50_000
#: full mode, per scenario: missions per condition of the first round, the racing's budget
#: of missions, and how many readings a screening design keeps (None: the whole space)
FULL_RACE = {
    "zero-sum": (4, 200, None),
    "leaving-room": (10, 480, None),
    "tracking": (2, 960, 40),
}

#: The tracking factors of "What the results depend on" and their ranges.
FACTORS = (
    Factor("eta", 0.001, 0.05),
    Factor("reading.robot_sigma", 2.0, 8.0),
    Factor("reading.fear_bump", 0.0, 0.5),
    Factor("shot_factor", 0.02, 0.2),
    Factor("reading.shielding", 0.0, 1.0),
)
#: Morris trajectories and seeds per point of "What the results depend on", by quick
SENSITIVITY_SIZES = {True: (4, 2), False: (10, 4)}
#: the sensitivity section's fixed parameters of every mission
SENSITIVITY_FIXED = {"n_robots": 20, "shot_model": "eq47", "collect_every": 10}
COHESION_STEP = 60
SENSITIVITY_METRICS = (
    "best_location_error",
    "mean_location_error",
    "total_time",
    "cooperation_mean",
    f"nn_distance@{COHESION_STEP}",
    f"largest_cluster_fraction@{COHESION_STEP}",
)


#: The readings section's parts (abm.report runs them concurrently) and their expected
#: (quick, full) seconds, which only order the work.
READINGS_PARTS = {
    "zero-sum": (1.0, 3.0),
    "leaving-room": (1.5, 5.0),
    "tracking": (3.0, 14.0),
}


def reproduce_readings(report: Report, part: str | None = None) -> None:
    """Section "Which readings reproduce the paper": every scenario's explore, ranked, each
    verdict beside its check at the sizes run; one ``part`` of it (:data:`READINGS_PARTS`)
    if given."""
    sec = report.section("Which readings reproduce the paper (abm explore)")
    parts = list(READINGS_PARTS) if part is None else [check_choice("part", part, READINGS_PARTS)]
    if parts[0] == next(iter(READINGS_PARTS)):
        _readings_intro(sec, report.quick)
    for scenario in parts:
        _explore_scenario(sec, report, scenario)


def _readings_parts(quick: bool) -> list[tuple[str, tuple[float, float]]]:
    return list(READINGS_PARTS.items())


reproduce_readings.parts = _readings_parts  # type: ignore[attr-defined]
reproduce_readings.preload = lambda quick: ("scipy.stats",)  # type: ignore[attr-defined]


def _readings_intro(sec: Any, quick: bool) -> None:
    sec.text(
        "Each scenario's documented reading choices are run as a full factorial (the sweep "
        "engine, `abm explore <scenario>`) and each reading is tested against the published "
        "numbers with both errors: per number the implausibility |mean ours - paper| / "
        "sqrt(se_paper^2 + se_ours^2), se_paper the paper's standard error "
        "(`analysis/readings.py` says how for each number), se_ours the sd of the "
        "reading's own runs, moderated over the readings (Smyth 2004), / sqrt(their number). "
        "Per table d' V^-1 d over its numbers, V the sum of both sides' covariances (the "
        "numbers measured on the same runs correlated as our runs are, pooled within "
        "readings and shrunk by Ledoit-Wolf; the last of a declared group summing to 1, "
        "traits or frequencies, left out), referred to F with the degrees of freedom of our "
        "estimated variances (docs/explore-test.md) and carried as the chi-square of the "
        f"same p-value (scipy.stats); a table is consistent with a reading at p >= "
        f"{ALPHA:g}, else rejected. Readings are ranked by the combined chi2 / dof. The "
        "p-values are per reading, not corrected for the number of readings compared: "
        "with N readings, about N x 0.05 consistent verdicts are expected by chance among "
        "readings that do not reproduce the table, and the best of many is optimistic. "
        "How sure the ranking is: P(rank 1), the share of "
        f"{RESAMPLES} bootstrap resamples (each reading's missions resampled per table row, "
        "the paper's numbers drawn from their se, every reading re-scored) in which a "
        "reading ranks first: how stable the ranking is, not the probability that a reading "
        "made the paper's numbers. That is P(truth), the posterior under a uniform prior over "
        "the readings (each reading's predictive density of the paper's numbers, its means "
        "pooled over the reading space by a random-effects model; docs/explore-test.md). "
        "The explorer races: after "
        "a first round it doubles the missions of every reading still in contention "
        "(P(truth) at least (1 - confidence) / readings, P(rank 1) > 0, or a bootstrap 95% "
        "score interval reaching the leader's) until the most probable reading's P(truth) "
        f"reaches {CONFIDENCE:g} or the next doubling would exceed the "
        "mission budget, and says which ended it."
        + (
            " Quick mode: the reduced reading spaces and one round of missions, no racing: "
            "se_ours and P(rank 1) rest on the first round's missions per reading alone, "
            "enough to tell readings far apart, not to rank close ones (the full report "
            "races)."
            if quick
            else " A reading space too large for the budget (tracking) is screened first: a "
            "random Latin-hypercube subset of its factorial (every option of every choice "
            "equally often, the calibrated preset always in), raced in the same way."
        )
    )
    sec.text(
        "**The checks behind the verdicts.** Each verdict's Check column quotes `abm check` "
        "run at exactly this report's sizes (`python -m analysis.checks`, the table "
        "`analysis/checks/report_checks.csv`, docs/check.md): truths drawn from the reading "
        "space, a synthetic paper made from each (per condition the mean of as many runs "
        "as the paper's number averages, the spec's se), "
        "the explore run as here against it. Size: the share of truths found consistent "
        f"(nominal {1 - ALPHA:g}), with its Clopper-Pearson 95 % interval over the truths; "
        "calibrated when the interval holds the nominal and is at most 0.2 wide, undecided "
        "when it holds it but is wider, NOT calibrated when it excludes it. A verdict whose "
        "check says NOT calibrated is not drawn: at that size the test rejects (or keeps) "
        "its own truth at another rate than it claims, so neither word would mean what it "
        "says. Below each block, the same check of the leader's P(rank 1) (how often a "
        "leader stated in that bin is the truth) and of a race's stop at the confidence."
    )


def explore_sizes(scenario: str, quick: bool) -> tuple[int, int, int | None]:
    """The report's explore of ``scenario``: missions per condition in the first round, the
    racing's budget of missions and the screened readings (None: the whole space). Quick:
    half the quick spec's replications (at least 2) and a budget of that one round."""
    if not quick:
        return FULL_RACE[scenario]
    spec = load_spec(scenario, quick=True)
    reps = max(2, spec.replications // 2)
    return reps, spec.size() * len(spec.conditions()) * reps, None


def _explore_scenario(sec: Any, report: Report, scenario: str) -> None:
    full = load_spec(scenario, quick=report.quick)
    reps, budget, n_screen = explore_sizes(scenario, report.quick)
    spec = full if n_screen is None else screened(full, n_screen, seed=ROOT_SEED)
    out = report.out_dir / "sweeps" / f"explore-{scenario}"
    shutil.rmtree(out, ignore_errors=True)  # a report is regenerated, never resumed
    res = run_explore(
        scenario, out, spec=spec, replications=reps, seed=ROOT_SEED,
        confidence=CONFIDENCE, budget=budget, progress=report.show_progress,
        engine=report.engine,
    )  # fmt: skip
    sizes = explore_sizes_text(reps, budget, CONFIDENCE, n_screen)
    _explore_block(sec, res, full.size(), checked=(report.quick, sizes))


def _explore_block(
    sec: Any, res: ExploreResult, n_space: int, checked: tuple[bool, str] | None = None
) -> None:
    """The block of one explore; ``checked`` (quick, the sizes run) quotes the checks of
    its verdicts at those sizes (analysis/checks/report_checks.csv) beside them."""
    spec, t, m = res.spec, res.table, res.meta

    def check(statistic: str, what: str | None = None) -> list[Quote]:
        if checked is None:
            return []
        return quote(spec.scenario, "explore", checked[0], checked[1], statistic, what)

    choices = list(spec.choices)
    slugs = [_slug(tb) for tb in res.tables]
    lead_p = m["leader_p_rank1"]
    why = (
        f"the most probable reading's P(truth) reached {m['confidence']:g}"
        if res.stopped == AT_CONFIDENCE
        else f"the budget of {m['budget']} missions ended it before the most probable "
        f"reading's P(truth) reached {m['confidence']:g}"
    )
    sec.text(
        f"**{spec.scenario}**: {len(t)} of the {n_space} readings"
        + (" (screened)" if len(t) < n_space else "")
        + f" x {len(spec.conditions())} condition(s), {m['replications']} missions per "
        f"condition each in the first round, {res.n_runs} missions in {m['rounds']} "
        f"round(s) ({res.failed} failed; {int(t.runs.min())} to {int(t.runs.max())} per "
        f"reading), stored in `sweeps/explore-{spec.scenario}/`. Ranked by chi2 / dof over "
        + ", ".join(spec.combined or res.tables)
        + f". The racing stopped because {why}: the leader ranks first in {lead_p:.0%} of "
        f"the resamples, the most probable reading's P(truth) is {m['p_truth']:.0%}"
        + (
            f" (its one-run tables' densities tempered by {m['temperature']:.2f}, fitted on "
            f"our runs held out one at a time)"
            if m.get("temperature", 1.0) < 1
            else ""
        )
        + ", "
        f"{m['in_contention']} reading(s) still in contention."
        + _tied_sentence(m.get("indistinguishable", {}))
    )
    if checked is not None:
        sec.text(
            _race_checks(check, m["p_truth"], res.stopped == AT_CONFIDENCE)
            + power_sentence(check("power"))
        )
    cols = [c for s in slugs for c in (f"chi2_{s}", f"dof_{s}", f"p_{s}", f"verdict_{s}")]
    shown = ["rank", *choices, *cols, "chi2", "dof", "p", "p_rank1", "p_truth", "runs"]
    sec.table(t[shown].head(5), floatfmt=".3g")
    best = t.iloc[0]
    sec.table(
        [
            {"number": tg.label, "paper": tg.paper,
             "se paper": best.get(f"se_paper_{tg.label}", tg.se),
             "best reading": best[tg.label], "se ours": best[f"se_{tg.label}"],
             "implausibility": best[f"imp_{tg.label}"], "z (paper se only)":
             abs(best[tg.label] - tg.paper) / best.get(f"se_paper_{tg.label}", tg.se)}
            for tg in res.targets
        ],
        floatfmt=".3g",
    )  # fmt: skip
    for table, slug in zip(res.tables, slugs, strict=True):
        ok = t[t[f"verdict_{slug}"] == CONSISTENT]
        top = t.loc[(t[f"chi2_{slug}"] / t[f"dof_{slug}"]).idxmin()]
        sec.verdict(
            f"{spec.scenario}: some reading is consistent with {table}",
            f"chi-square p >= {ALPHA:g} (per reading, {len(t)} compared)",
            f"{len(ok)} of {len(t)} readings; best chi2 {top[f'chi2_{slug}']:.1f} on "
            f"{int(top[f'dof_{slug}'])} dof, p = {top[f'p_{slug}']:.2g} "
            f"({_reading(top, choices)})",
            bool(len(ok)),
            **_check_args(checked, check("size", slug), bool(len(ok))),
        )
    ranked = [s for s in slugs if s in {_slug(x) for x in (spec.combined or res.tables)}]
    together = (t[[f"verdict_{s}" for s in ranked]] == CONSISTENT).all(axis=1)
    sec.verdict(
        f"{spec.scenario}: one reading is consistent with every ranked table",
        "the paper's claims hold together",
        f"{int(together.sum())} of {len(t)} readings; best combined chi2 {best['chi2']:.1f} "
        f"on {int(best['dof'])} dof, p = {best['p']:.2g} ({_reading(best, choices)})",
        bool(together.any()),
        **_check_args(checked, check("size", "combined"), bool(together.any())),
    )


def _tied_sentence(tied: dict[str, float]) -> str:
    """The readings the paper's noise cannot separate from the leader (those ranking first
    in some resample of the paper's numbers alone), named rather than a leader alone."""
    if not tied:
        return ""
    shown = ", ".join(f"{r} ({p:.0%} of the paper's resamples)" for r, p in list(tied.items())[:5])
    more = f" and {len(tied) - 5} more" if len(tied) > 5 else ""
    return (
        f" The paper's own noise cannot separate the leader from reading(s) {shown}{more}: "
        "indistinguishable from the leader."
    )


def _check_args(
    checked: tuple[bool, str] | None, quotes: list[Quote], reproduced: bool
) -> dict[str, Any]:
    """A verdict's check and whether to withhold it (none when the block is unchecked)."""
    if checked is None:
        return {}
    return check_cell(quotes, REPRODUCED if reproduced else DIFFERS)


def _race_checks(check: Any, p_truth: float, at_confidence: bool) -> str:
    """The checks of the racing's statements: the reliability of the most probable
    reading's stated P(truth) (the bin holding it) and, when the race stopped at the
    confidence, how often such a stop is on a wrong reading."""
    bins = [q for q in check("reliability") if _in_bin(q.what, p_truth)]
    text = check_sentence(
        f"the most probable reading's P(truth) = {p_truth:.2f} (how often a reading stated "
        "in its bin is the truth)",
        bins,
    )
    if at_confidence:
        text += " " + check_sentence("a stop at the confidence", check("wrong_leader"))
    return text


def _in_bin(what: str, p: float) -> bool:
    """Whether ``p`` lies in a reliability bin named ``P(truth) in [low, high]`` (the
    last bin holds its upper end)."""
    low, high = (float(x) for x in what.split("[", 1)[1].rstrip("]").split(","))
    return low <= p < high or (high >= 1.0 and p == 1.0)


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
    """Section "What the results depend on": Morris screening of the tracking mission, with
    common seeds, the null factor as the noise reference and sentences written from the
    intervals printed beside them (and marked when the sample is below the calibrated size)."""
    sec = report.section("What the results depend on (abm sensitivity, tracking)")
    samples, reps = SENSITIVITY_SIZES[report.quick]
    out = report.out_dir / "sweeps" / "sensitivity-tracking"
    shutil.rmtree(out, ignore_errors=True)
    with warnings.catch_warnings():  # said in the section's text instead
        warnings.simplefilter("ignore", SensitivityWarning)
        res = run_sensitivity(
            "tracking", "morris", FACTORS, out, samples=samples, replications=reps,
            seed=ROOT_SEED, fixed=SENSITIVITY_FIXED,
            metrics=SENSITIVITY_METRICS, collect_steps=True, derive=cohesion_at_step,
            progress=report.show_progress, engine=report.engine,
        )  # fmt: skip
    calibrated = CALIBRATED_SAMPLES["morris"]
    sec.text(
        f"Morris screening (SALib; {samples} trajectories of {len(FACTORS) + 2} points: the "
        f"{len(FACTORS)} factors and the null factor, {reps} seeds per point, {res.n_runs} "
        f"missions of 20 robots under eq. 47, {res.failed} failed). Factors: "
        + ", ".join(f"{f.name} in [{f.low:g}, {f.high:g}]" for f in FACTORS)
        + f". The seeds are common random numbers within a random stream: replicate r flies "
        f"every point of one stream with the same seed, so two such points differ by their "
        f"factors, not by the noise, and each point's output is the mean of its {reps} "
        f"missions; the indices describe the mission averaged over those {reps} seeds. The "
        f"null factor ({NULL}) is sampled like a factor and never given to the model: it "
        "picks each point's random stream (a trajectory's step that moves it flies the "
        "missions with other seeds), so its mu* is what a factor gets that does nothing but "
        "send the missions down other random paths. mu* is the mean "
        "absolute elementary effect in the metric's units per factor range (SALib scales "
        "each factor to [0, 1]: for a linear response mu* is the change across the whole "
        f"range), +- the half-width of its bootstrap {CONF_LEVEL:.0%} interval ({SA_RESAMPLES} "
        "resamples over the trajectories, the seeds held); above_noise: the interval lies "
        "wholly above the null factor's. A factor is said to stand out only when its "
        "interval clears every other factor's and the null factor's. sigma large against "
        f"mu* means interactions or non-linearity. Cohesion is read at step {COHESION_STEP} "
        "(nearest-neighbour distance and largest-cluster fraction of the active robots; a "
        "point whose seeds all had fewer than two robots out is undefined)."
        + (f" Notes: {'; '.join(res.skipped)}." if res.skipped else "")
    )
    sec.text(calibration_sentence(samples, calibrated))
    sizes = sensitivity_sizes_text(samples, reps)
    nulls = quote("tracking", "sensitivity", report.quick, sizes, "false_positive")
    sec.text(
        check_sentence(
            "above_noise (how often a factor that only moves the random stream is above noise "
            "at these sizes, per metric the check can read; nominal at most 0.05)",
            nulls,
        )
    )
    idx = res.indices.copy()
    idx["rank"] = idx.groupby("metric").mu_star.rank(ascending=False, method="min").astype(int)
    sec.table(idx.sort_values(["metric", "rank"]), floatfmt=".3g")
    sec.image(
        res.figure,  # the one run_sensitivity drew
        "sensitivity-tracking",
        "Morris mu* per metric (tracking); dotted: the null factor's upper bound",
    )
    sec.text(sensitivity_sentences(idx, SENSITIVITY_METRICS))


def calibration_sentence(samples: int, calibrated: int) -> str:
    """Whether ``samples`` trajectories reach the size at which above_noise is calibrated."""
    measured = (
        "(benchmarks/check_sensitivity.py: a factor that only shifts the random stream is "
        "above noise in at most 5 % of analyses, the upper Clopper-Pearson bound, from "
        f"{calibrated} trajectories on)"
    )
    if samples >= calibrated:
        return f"{samples} trajectories: at or above the calibrated size {measured}."
    return (
        f"**{samples} trajectories is below the calibrated size** {measured}: above_noise "
        "and any factor named below are indicative only."
    )


def sensitivity_sentences(indices: pd.DataFrame, metrics: Sequence[str]) -> str:
    """One bullet per analysed metric, each written from the intervals (:func:`describe`)."""
    lines = []
    for metric in metrics:
        if (indices.metric == metric).any():
            name, _, sentence = describe(indices, metric).partition(": ")
            lines.append(f"- **{name}**: {sentence}")
    return "\n".join(lines)


#: expected seconds (quick, full), measured; they only order abm.report's work
reproduce_sensitivity.cost = (4.0, 8.5)  # type: ignore[attr-defined]
