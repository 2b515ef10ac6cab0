"""Report section "Where the paper's numbers can come from": small ABC-SMC calibrations
(``abm calibrate``) of the room and of tracking (Tables 6 and 7 together) over their
leading readings under the paper's noise model, with the posterior model probabilities, the
parameter intervals, a posterior predictive table and the predictive check's verdict; every
sentence is computed from the numbers printed beside it.
"""

from __future__ import annotations

import math
import shutil
from dataclasses import dataclass
from typing import Any

import pandas as pd
from scipy.stats import chi2 as chi2_dist

from abm.calibrate import INTERVAL_MIN_PARTICLES, CalibrationResult, run_calibrate
from abm.explore import ALPHA
from abm.report import DIFFERS, REPRODUCED, Report, Section, Verdict
from abm.studies.check import clopper_pearson
from analysis.check_table import Quote, calibrate_sizes_text, check_cell, quote

ROOT_SEED = 65_000


@dataclass(frozen=True)
class Case:
    scenario: str
    title: str
    params: tuple[str, ...]
    log: tuple[str, ...]
    #: reading indices (the scenario's reading space without the calibrated choices)
    readings: str
    why: str


CASES = (
    Case(
        "leaving-room",
        "Leaving the room: times and end pattern",
        ("eta=0.001:0.5",),
        ("eta",),
        "0,8,9,11",
        "the learning rate eta (the paper gives none for the room; the model refuses "
        "eta >= 1) under the literal reading (0: every robot plays, sequential, traits "
        "carried) and the three per-pair readings closest to the paper's times (8: "
        "sequential, carried; 9: sequential, reset; 11: simultaneous, reset)",
    ),
    Case(
        "tracking",
        "Tracking: Tables 6 and 7 together",
        ("reading.robot_sigma=2:8", "reading.shielding=0:1"),
        (),
        "0,1,16",
        "the robots' field width sigma_R (`reading.robot_sigma`, uniform on 2-8, the paper "
        "gives none) and the neighbour shielding strength s (`reading.shielding`, uniform "
        "on 0-1) under the calibrated preset (0), with a retraced homecoming (1) and with "
        "the reward as the trait step's denominator (16)",
    ),
)
#: (population, generations, missions per condition) for --quick and the full report
BUDGET = {True: (8, 1, 1), False: (16, 2, 1)}
#: the route of acceptance: the full report's is the exact one under the paper's noise; at
#: temperature 1 pyabc accepts about 1 particle in 450 here (3,635 simulations for 8
#: particles, 50 s of the quick report's CPU), so the quick report accepts by distance under
#: the same variances (about 100 simulations, as before the noise model)
ACCEPTOR = {True: "distance", False: "stochastic"}
#: the quick report's 4 draws are too few for the predictive check (it says so); the full
#: report's are as many as the check needs
PREDICTIVE_DRAWS = {True: 4, False: 10}
#: --acceptor distance's minimum epsilon (the stochastic route stops at temperature 1), and
#: the yardstick of a result without degrees of freedom
THRESHOLD = 1.0
#: a 90 % interval at least this fraction of the prior's central 90 % "is not narrowed"
WIDE = 0.8
#: a reading's interval needs at least this many particles to be read as one
MIN_PARTICLES = 5


#: expected (quick, full) seconds of each case, which only order the report's work
CASE_COST = {"leaving-room": (3.0, 8.0), "tracking": (6.0, 20.0)}
#: the cases the quick report runs: the room's (its fixed costs, pyabc's, are the quick
#: report's longest task already; tracking's case runs in the full report)
QUICK_CASES = ("leaving-room",)


def reproduce(report: Report, part: str | None = None) -> None:
    """The section; one case of it (a scenario of :data:`CASES`) if ``part`` is given."""
    sec = report.section("Where the paper's numbers can come from (abm calibrate)")
    population, generations, missions = BUDGET[report.quick]
    cases = [c for c in CASES if part in (None, c.scenario)]
    if not cases:
        raise ValueError(f"part must be one of {[c.scenario for c in CASES]}; got {part!r}")
    if cases[0] is CASES[0]:
        _intro(sec, population, generations, missions, report.quick)
    if report.quick:
        cases = [c for c in cases if c.scenario in QUICK_CASES]
    engine = "processes" if report.engine == "processes" else "serial"
    for case in cases:
        out = report.out_dir / "calibration" / case.scenario
        shutil.rmtree(out, ignore_errors=True)
        res = run_calibrate(
            case.scenario, out, list(case.params), log=list(case.log), readings=case.readings,
            population=population, generations=generations, missions=missions,
            min_eps=THRESHOLD, seed=ROOT_SEED, engine=engine, progress=False,
            acceptor=ACCEPTOR[report.quick],
            predictive_draws=PREDICTIVE_DRAWS[report.quick], figures=not report.quick,
        )  # fmt: skip
        sizes = calibrate_sizes_text(population, generations, missions, ACCEPTOR[report.quick])
        coverage = quote(case.scenario, "calibrate", report.quick, sizes, "coverage")
        _describe(sec, case, res, coverage=coverage)


def _parts(quick: bool) -> list[tuple[str | None, tuple[float, float]]]:
    """The full report's cases are two tasks (their workers share pyabc, imported before
    the fork: :data:`abm.report.PRELOAD`); the quick report runs :data:`QUICK_CASES` as one
    task, whose worker alone imports pyabc (about 2 s of CPU) while the other worker computes."""
    if quick:
        return [(None, tuple(sum(CASE_COST[c][i] for c in QUICK_CASES) for i in (0, 1)))]
    return [(c.scenario, CASE_COST[c.scenario]) for c in CASES]


def _preload(quick: bool) -> tuple[str, ...]:
    return () if quick else ("pyabc",)


reproduce.parts = _parts  # type: ignore[attr-defined]
reproduce.preload = _preload  # type: ignore[attr-defined]


def _intro(sec: Section, population: int, generations: int, missions: int, quick: bool) -> None:
    sec.text(
        "Approximate Bayesian computation by sequential Monte Carlo (pyabc, `abm calibrate`): "
        "each reading is a model, each loose numeric parameter a prior over its range. The "
        "paper's numbers are read as the model's output plus Gaussian noise with their se: a "
        "particle runs the scenario at every condition of the tables, and pyabc's "
        "StochasticAcceptor accepts it with the likelihood of an IndependentNormalKernel "
        "(variance per number: the paper's se^2 plus our own variance of the particle's mean, "
        "estimated once from a pilot of 20 missions at the prior's quartiles and centre), "
        "tempered by pyabc's Temperature down to 1, at which the posterior is exact under "
        "that noise (Wilkinson 2013). A particle's chi2 / dof under the same variances is "
        "about 1 for a model that made the numbers, at any number of missions. Budget here: "
        f"{population} particles, {generations} generation(s), {missions} mission(s) per "
        f"condition and particle (root seed {ROOT_SEED}): a coarse look, not a converged "
        "posterior; `abm calibrate` with larger --population and --generations refines it."
    )
    if quick:
        sec.text(
            "The quick report accepts by distance instead (`--acceptor distance`: a particle "
            "whose chi2 / dof under the same variances is within epsilon, epsilon falling "
            f"towards {THRESHOLD:g}): the same yardstick at a small part of the cost, but not "
            "exact under the noise model; the full report runs the noise model."
        )
        ran = ", ".join(f'"{c.title}"' for c in CASES if c.scenario in QUICK_CASES)
        skipped = ", ".join(f'"{c.title}"' for c in CASES if c.scenario not in QUICK_CASES)
        sec.text(
            f"The quick report runs the case {ran} only; {skipped} runs in the full report "
            "(`abm reproduce`): nothing here speaks for it."
        )


def _describe(
    sec: Section, case: Case, res: CalibrationResult, coverage: list[Quote] | None = None
) -> None:
    """One case's text, tables and verdicts; ``coverage``: the check of its intervals at
    this budget (analysis/checks/report_checks.csv), quoted beside each verdict, which is
    withheld where the check says NOT calibrated (None: unchecked, no check column)."""
    sims = int(res.generations.simulations.sum()) if len(res.generations) else 0
    eps = res.final_epsilon
    what = "temperature" if res.acceptor == "stochastic" else "epsilon"
    sec.text(f"### {case.title}\n\nCalibrated: {case.why}.")
    probs = res.summary[res.summary.kind == "reading"]
    sec.table(
        [{"reading": int(r.reading), "choices": _differing(res, int(r.reading)),
          "prior": r.prior, "posterior probability": r.mean, "particles": int(r.particles)}
         for r in probs.itertuples()],
        floatfmt=".3f",
    )  # fmt: skip
    params = res.summary[res.summary.kind == "parameter"]
    if len(params):
        sec.table(
            [{"reading": int(r.reading), "parameter": r.name, "prior": r.prior,
              "particles": int(r.particles), "median": r.q50, "q05": r.q05, "q95": r.q95,
              "90 % interval / prior's": getattr(r, "vs_prior", math.nan),
              "at the range's edge": "yes" if r.at_edge else "no"}
             for r in params.itertuples()],
            floatfmt=".4g",
        )  # fmt: skip
    post = res.posterior
    column = "score" if "score" in post else "distance"
    best = post[column].min() if len(post) else math.inf
    dof = int(post.dof.max()) if "dof" in post and len(post) else 0
    # a chi2 / dof the truth exceeds 5 % of the time (chi2 / dof = 1 without a dof)
    limit = chi2_dist.ppf(1 - ALPHA, dof) / dof if dof else THRESHOLD
    lines = [
        f"{len(res.generations)} generation(s), {sims} simulations; stopped by "
        f"{' and '.join(res.stopped_by)}; last {what} {eps:.3g}; the best posterior "
        f"particle's chi2 / dof {best:.3g} on {dof} numbers (a model that made the tables "
        f"stays below {limit:.3g} 95 % of the time)."
    ]
    if best > limit:
        lines.append(
            f"No posterior particle is within the paper's noise (chi2 / dof <= {limit:.3g}): in "
            f"this budget no region inside these ranges, under these readings, reproduces "
            f"{case.title.split(': ')[1]}."
        )
    top = probs.sort_values("mean", ascending=False)
    if len(top) > 1:
        first, second = top.iloc[0], top.iloc[1]
        lines.append(
            f"Reading {int(first.reading)} carries the most posterior mass ({first['mean']:.2f}, "
            f"next {int(second.reading)} at {second['mean']:.2f}; {len(res.posterior)} particles, "
            "so a difference of a few particles is noise)."
        )
    few = params[params.particles < MIN_PARTICLES].reading.unique()
    if len(few):
        lines.append(
            f"Reading(s) {', '.join(str(int(r)) for r in few)} kept fewer than {MIN_PARTICLES} "
            "particles: their intervals are not estimates."
        )
    read = params[params.particles >= MIN_PARTICLES]
    for r in read[read.at_edge.astype(bool)].itertuples():
        lines.append(
            f"Under reading {int(r.reading)} the posterior of {r.name} piles at its range's "
            f"edge (median {r.q50:.3g} within 10 % of an end): the range, not the data, "
            "bounds it."
        )
    whole = read.whole_prior.astype(bool) if "whole_prior" in read else read.reading < 0
    for r in read[whole].itertuples():
        lines.append(
            f"Under reading {int(r.reading)} the 90 % interval of {r.name} is the prior's range: "
            f"{r.effective:.3g} effective particles are too few for one inside it "
            f"({INTERVAL_MIN_PARTICLES} needed)."
        )
    if "vs_prior" in read:
        for r in read[~whole & (read.vs_prior >= WIDE)].itertuples():
            lines.append(
                f"Under reading {int(r.reading)} the 90 % interval of {r.name} is "
                f"{r.vs_prior:.0%} of the prior's: the tables do not narrow it at this budget."
            )
    if res.still_moving:
        lines.append("The last generation still moved the posterior: it is not settled.")
    if res.check is not None:
        lines.append(f"Verdict: {res.settled_sentence()}.")
    sec.text(" ".join(lines))
    pred = res.predictive
    if len(pred):
        sec.text("Posterior predictive check (the tables simulated at posterior draws):")
        sec.table(_predictive(pred), floatfmt=".3g")
        checks: dict[str, Any] = {}
        if coverage is not None:
            checks = check_cell(coverage)
        for table, d in pred.groupby("table", sort=False):
            n = int(d.draws.iloc[0])
            k = round(float(d.table_consistent.iloc[0]) * n)
            low, high = clopper_pearson(k, n)
            mark = f"(quick: {n} posterior draws) " if sec.report.quick else ""
            sec.checked(Verdict(
                f"{case.scenario}: {table}",
                "published",
                f"{k} of {n} posterior draws consistent (p >= 0.05): {k / n:.0%} "
                f"[{low:.0%}, {high:.0%}]",
                _posterior_word(low, high),
                mark + f"reproduced when the posterior's share of consistent draws is shown "
                f"above 50 % (Clopper-Pearson 95 %), differs when shown below; calibration "
                f"budget {sims} simulations, {what} {eps:.3g}",
            ), **checks)  # fmt: skip


#: a posterior whose share of consistent draws is neither shown above nor below one half
UNSETTLED_POSTERIOR = "unsettled (too few posterior draws to tell)"


def _posterior_word(low: float, high: float) -> str:
    """The verdict from the interval of the posterior's share of consistent draws."""
    if low > 0.5:
        return REPRODUCED
    return DIFFERS if high < 0.5 else UNSETTLED_POSTERIOR


def _differing(res: CalibrationResult, reading: int) -> str:
    """The choices of a reading that differ between the calibrated readings."""
    chosen = dict(zip(res.reading_ids, res.readings, strict=True))
    keys = [k for k in chosen[reading] if len({repr(r[k]) for r in chosen.values()}) > 1]
    return ", ".join(f"{k}={chosen[reading][k]}" for k in keys) or "(one reading)"


def _predictive(pred: pd.DataFrame) -> list[dict[str, Any]]:
    return [
        {"table": r.table, "number": r.name, "paper": r.target, "se": r.se,
         "posterior draws: mean": r.mean, "q05": r.q05, "q95": r.q95}
        for r in pred.itertuples()
    ]  # fmt: skip
