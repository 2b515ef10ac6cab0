"""Report section "Searching the whole reading space": budgeted Optuna searches of the
tracking readings (``abm search --repeats``), their fronts confirmed on fresh seeds.

The searches' own verdicts rest on the few missions each trial ran and on readings picked
for scoring well on them (the best of many is optimistic), so the readings they put on a
front or first per table are run again on fresh seeds at the paper's 10 missions per
condition and scored by the explorer (:func:`abm.explore.run_explore`); the section's
verdicts are those.
"""

from __future__ import annotations

import shutil
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from abm.explore import ALPHA, CONSISTENT, _slug, load_spec, run_explore
from abm.report import DIFFERS, REPRODUCED, Report
from abm.search import is_null, search_space
from abm.search_repeats import distinct_readings, importance_sentences, run_repeats, spread_figure
from analysis.check_table import Quote, check_cell, check_sentence, confirm_sizes_text, quote
from analysis.explore_report import ROOT_SEED

SCENARIO = "tracking"
#: (searches, trials per search, missions per condition of a trial): full and quick
FULL_SEARCH = (3, 40, 2)
QUICK_SEARCH = (2, 6, 1)
#: missions per condition of the confirmation on fresh seeds: full and quick (quick at 5, as
#: the quick explore: at 2 the check read Table 7 104 and both tables 98 of 120, NOT)
FULL_CONFIRM, QUICK_CONFIRM = 10, 5
#: spawn key of the confirmation's root seed (fresh: no search's trial seed)
_CONFIRM_KEY = 0xC0F1
#: readings screened by the check of the confirmation (analysis.checks): the truths are
#: drawn among them, each truth's test run beside the others as the confirmation runs its
#: readings (fewer than the confirmation's 20, for the check's cost)
CONFIRM_SCREEN = 8
#: importances shown per table (the null choices' rows besides)
SHOWN = 6


def confirm_seed(seed: int = ROOT_SEED) -> int:
    """The root seed of the confirmation's missions."""
    ss = np.random.SeedSequence(seed, spawn_key=(_CONFIRM_KEY,))
    return int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))


def reproduce_search(report: Report) -> None:
    """Section "Searching the whole reading space (abm search, tracking)"."""
    sec = report.section("Searching the whole reading space (abm search, tracking)")
    quick = report.quick
    repeats, budget, missions = QUICK_SEARCH if quick else FULL_SEARCH
    size = load_spec(SCENARIO).size()
    spec = load_spec(SCENARIO, quick=quick)
    out = report.out_dir / "sweeps" / f"search-{SCENARIO}"
    shutil.rmtree(out, ignore_errors=True)  # a report is regenerated, never resumed
    res, candidates, conf = search_and_confirm(
        spec, out, ROOT_SEED, confirm_seed(), quick, report.engine
    )
    preset = spec.reading(0)
    tried = set().union(*(distinct_readings(r) for r in res.searches))
    trials = sum(len(r.table) for r in res.searches)
    n_cond = len(spec.conditions())
    sec.text(
        f"{repeats} independent searches (`abm search {SCENARIO} --repeats {repeats}`: Optuna's "
        "multi-objective TPE, one objective per table, Table 7 and Table 6, each the "
        "explorer's distance d' V^-1 d per number with both errors) of the tracking reading "
        f"space ({spec.size():,} readings"
        + (
            f"; quick: the reduced space, not the whole {size:,}: the full report searches that"
            if quick
            else ": every choice of `abm explore tracking`"
        )
        + f"), each {budget} trials at {_missions(missions)} per condition ({missions * n_cond} "
        f"a trial; a reading TPE proposes again reuses its stored missions), seeds from the "
        f"root seed {ROOT_SEED}; each search also draws null choices (as many options as a "
        "real choice, seen by no model: the importances' noise reference). In all "
        f"{trials} trials tried "
        f"{len(tried)} distinct readings ({len(tried) / spec.size():.2g} of the space), "
        f"{sum(r.summary.ran + r.summary.already_done for r in res.searches)} missions, "
        f"stored in `sweeps/search-{SCENARIO}/`. Readings below are given by the choices "
        "in which they differ from the calibrated preset; the searches' own p are at their "
        "few missions, on the missions that picked them."
    )
    sec.table(_searches_table(res), floatfmt=".3g")
    reps = QUICK_CONFIRM if quick else FULL_CONFIRM
    why = f"quick: the {spec.size()}-reading reduced space, {_missions(reps)}" if quick else ""
    _confirmation(sec, conf, preset, reps, len(candidates), why, quick)
    _importances(sec, res, report)


def search_and_confirm(
    spec: Any,
    out: Any,
    seed: int,
    confirm: int,
    quick: bool,
    engine: str = "processes",
    targets: Any = None,
) -> tuple[Any, list[dict[str, Any]], Any]:
    """The section's procedure: the budgeted searches (:data:`FULL_SEARCH` or
    :data:`QUICK_SEARCH`) from root seed ``seed`` into ``out``, then the distinct readings on
    their fronts or first per table run again at the confirmation's missions per condition
    on root seed ``confirm``, scored by the explorer against ``targets`` (default the
    paper's). Returns the searches, those readings and the confirming explore
    (analysis/search_power.py runs the same procedure against planted truths)."""
    repeats, budget, missions = QUICK_SEARCH if quick else FULL_SEARCH
    res = run_repeats(
        SCENARIO, out, repeats=repeats, seed=seed, spec=spec, quick=quick,
        budget=budget, patience=10**6, min_missions=missions, max_missions=missions,
        engine=engine, importance_seeds=2, figures=False, targets=targets,
    )  # fmt: skip
    candidates = _candidates(res)
    conf = run_explore(
        SCENARIO, out / "confirm", spec=replace(spec, subset=tuple(candidates)),
        replications=QUICK_CONFIRM if quick else FULL_CONFIRM, seed=confirm, engine=engine,
        progress=False, targets=targets,
    )  # fmt: skip
    return res, candidates, conf


def _missions(n: int) -> str:
    return f"{n} mission" + ("" if n == 1 else "s")


def _diff(reading: Any, preset: dict[str, Any]) -> str:
    """The choices in which ``reading`` differs from the preset."""
    shown = {c: _plain(reading[c]) for c in preset}
    changed = [f"{c}={shown[c]}" for c in preset if str(shown[c]) != str(preset[c])]
    return ", ".join(changed) or "the preset"


def _plain(v: Any) -> Any:
    return None if isinstance(v, float) and np.isnan(v) else v


def _searches_table(res: Any) -> list[dict[str, Any]]:
    """Per search: its trials, distinct readings, front and the best per ranked table (its
    p at the search's missions and its P(rank 1) among the search's 3 best)."""
    rows = []
    for k, r in enumerate(res.searches):
        row: dict[str, Any] = {"search": k, "seed": res.seeds[k], "trials": len(r.table),
                               "distinct readings": len(distinct_readings(r)),
                               "front": len(r.front)}  # fmt: skip
        missions = int(r.table.missions.max()) if len(r.table) else 0
        for table in ("Table 7", "Table 6", "combined"):
            best = r.best[r.best.table == table]
            if len(best):
                row[f"best p, {table} ({_missions(missions)})"] = float(best.p.iloc[0])
                row[f"its P(rank 1) of 3, {table}"] = float(best.p_rank1.iloc[0])
        rows.append(row)
    return rows


def _candidates(res: Any) -> list[dict[str, Any]]:
    """The distinct readings on the searches' fronts and first per table, in order."""
    out: dict[str, dict[str, Any]] = {}
    for r in res.searches:
        space = search_space(r.spec, ())
        for row in [*r.front.to_dict("records"), *r.best[r.best["rank"] == 1].to_dict("records")]:
            reading = space.reading_of(row)
            out.setdefault(repr(sorted((c, str(v)) for c, v in reading.items())), reading)
    return list(out.values())


def confirm_check(quick: bool, reps: int, what: str) -> list[Quote]:
    """The check of the confirmation's test for one table (or ``combined``): its size at
    the confirmation's missions per condition (analysis.checks' confirm job)."""
    sizes = confirm_sizes_text(reps, CONFIRM_SCREEN)
    return quote(SCENARIO, "explore", quick, sizes, "size", what)


def _confirmation(
    sec: Any,
    conf: Any,
    preset: dict[str, Any],
    reps: int,
    n: int,
    why: str = "",
    quick: bool = False,
) -> None:
    t = conf.table
    slugs = [_slug(x) for x in conf.tables]
    sec.text(
        f"**Confirmed on fresh seeds.** The {n} distinct readings on the searches' fronts or "
        f"first per table, run again at {reps} missions per condition on fresh seeds "
        f"({conf.n_runs} missions, {conf.failed} failed) and scored by the explorer's test "
        "(per table p, both errors; P(rank 1) among these readings by its bootstrap). The "
        f"p-values are per reading: among {n} readings that do not reproduce a table about "
        f"{n * ALPHA:.1f} consistent verdicts are expected by chance."
    )
    rows = []
    for _, r in t.iterrows():
        row: dict[str, Any] = {"rank": r["rank"], "reading": _diff(r, preset)}
        for table, s in zip(conf.tables, slugs, strict=True):
            row[f"p {table}"] = float(r[f"p_{s}"])
            row[f"verdict {table}"] = r[f"verdict_{s}"]
        row.update(p=float(r.p), p_rank1=float(r.p_rank1))
        rows.append(row)
    sec.table(rows, floatfmt=".3g")
    ranked = [_slug(x) for x in conf.spec.combined or conf.tables]
    fresh = f"p >= {ALPHA:g} on fresh seeds ({_missions(reps)} per condition)"
    checks = {}
    for table, s in zip(conf.tables, slugs, strict=True):
        n_ok = int((t[f"verdict_{s}"] == CONSISTENT).sum())
        checks[table] = check_cell(confirm_check(quick, reps, s), REPRODUCED if n_ok else DIFFERS)
        top = t.loc[(t[f"chi2_{s}"] / t[f"dof_{s}"]).idxmin()]
        ours = f"{n_ok} of {len(t)} confirmed readings; best p = {top[f'p_{s}']:.2g}"
        item = f"tracking, searched: some reading is consistent with {table}"
        sec.verdict(item, fresh, f"{ours} ({_diff(top, preset)})", n_ok > 0, why,
                    **checks[table])  # fmt: skip
    together = (t[[f"verdict_{s}" for s in ranked]] == CONSISTENT).all(axis=1)
    best = t.iloc[0]
    combined = confirm_check(quick, reps, "combined")
    sec.verdict(
        "tracking, searched: one reading is consistent with Tables 7 and 6 together",
        "the paper's claims hold together",
        f"{int(together.sum())} of {len(t)} confirmed readings; best combined p = "
        f"{best.p:.2g} ({_diff(best, preset)})",
        bool(together.any()),
        why,
        **check_cell(combined, REPRODUCED if together.any() else DIFFERS),
    )
    sec.text(supported_sentence(conf, together, reps, combined, power_quote(quick)))


def supported_sentence(
    conf: Any,
    together: pd.Series,
    reps: int,
    check: list[Quote] | None = None,
    power: str | None = None,
) -> str:
    """What the search supports about Tables 7 and 6 together, from the confirmation, with
    the check of the combined test at the confirmation's size beside it and, where none is
    found, ``power``: how often this procedure finds a reading when one made the paper
    (:func:`power_quote`; None: not measured at these settings)."""
    t = conf.table
    best = t.iloc[0]
    quotes = check or []
    checked = check_sentence(f"the combined test at {reps} missions per condition", quotes)
    if any(q.not_calibrated for q in quotes):
        return (
            f"**What the search supports:** nothing yet about Tables 7 and 6 together: the "
            f"combined test is not calibrated at the confirmation's {reps} missions per "
            f"condition, so its {int(together.sum())} of {len(t)} consistent readings (best "
            f"combined p = {best.p:.2g}) are not read as a verdict. {checked}"
        )
    if together.any():
        return (
            f"**What the search supports:** {int(together.sum())} of the {len(t)} readings it "
            f"found are consistent with Tables 7 and 6 together on fresh seeds ({reps} "
            f"missions per condition; the best at combined p = {best.p:.2g}, first in "
            f"{best.p_rank1:.0%} of the resamples). {checked}"
        )
    return (
        "**What the search supports:** no reading it found is consistent with Tables 7 and "
        f"6 together on fresh seeds: of {len(t)} readings on its fronts or first per table, "
        f"the best scores combined p = {best.p:.2g} at {reps} missions per condition. The "
        "searches sampled a small part of the space; this says that TPE, steered by both "
        f"tables, found no such reading, not that none exists. {checked} "
        + (power or "How often this procedure finds a reading when one made the paper is not "
           "measured at these settings (`python -m analysis.search_power`).")
    )  # fmt: skip


def _importances(sec: Any, res: Any, report: Report) -> None:
    imps = res.importances
    k = len(res.searches)
    sec.text(
        f"**Which choices matter per table**: each search's fANOVA importances (Optuna's "
        f"FanovaImportanceEvaluator over its complete trials, mean of 2 evaluator seeds), "
        f"their mean, sd and range over the {k} searches. A choice is said to matter for a "
        "table only when its smallest importance is above the largest of its null (the null "
        "choice with as many options: fANOVA sums a choice's one-hot columns, so more options "
        "give more chance splits), and "
        "to stand out when it is above every other choice's largest as well. fANOVA reads "
        "trials TPE chose, not a balanced design: a choice that travels with a good one in "
        "the chosen trials can borrow its importance."
    )
    if not len(imps):
        sec.text("Too few complete trials for importances.")
        return
    parts = []
    for _, d in imps.groupby("objective", sort=False):
        null = d.parameter.map(is_null)
        parts.append(pd.concat([d[~null].head(SHOWN), d[null]]))
    shown = pd.concat(parts)
    cols = ["objective", "parameter", "mean", "sd", "min", "max", "null", "matters",
            "stands_out"]  # fmt: skip
    sec.table(shown[cols], floatfmt=".3f")
    sec.figure(
        spread_figure(imps), "search-importances",
        f"fANOVA importance per table over {k} searches (bar: mean; whisker: range; grey: "
        "the null choices)",
    )  # fmt: skip
    sec.text("\n".join(f"- {s}" for s in importance_sentences(imps)))


#: the planted-truth detection rates of this section's procedure (analysis/search_power.py)
POWER_ARTIFACT = Path(__file__).parent / "checks" / "search_power.csv"
#: the tables the section's verdicts name, and "combined" (both together)
POWER_VERDICTS = ("table_7", "table_6", "combined")


def power_settings(quick: bool = False) -> str:
    """The report's search settings, as the artifact's rows state them."""
    repeats, budget, missions = QUICK_SEARCH if quick else FULL_SEARCH
    confirm = QUICK_CONFIRM if quick else FULL_CONFIRM
    return (
        f"{repeats} searches x {budget} trials at {missions} missions per condition, "
        f"confirmed at {confirm}"
    )


def power_rates(df: pd.DataFrame) -> pd.DataFrame:
    """Per verdict: the replicates in which the confirmation found a consistent reading,
    and the searches that tried the truth's own reading, each with its 95 % interval."""
    from abm.studies.check.common import _rate

    what = "some reading consistent with"
    out = [_rate("detection", f"{what} {s}", int(df[f"found_{s}"].sum()), len(df), None)
           for s in POWER_VERDICTS]  # fmt: skip
    out.append(_rate("detection", "the truth's own reading tried", int(df.truth_tried.sum()),
                     len(df), None))  # fmt: skip
    return pd.DataFrame(out)


def power_quote(quick: bool, path: Path | None = None) -> str | None:
    """The sentence the report's search section prints beside "none found": the detection
    rate of both tables together from the artifact, when its settings are the report's
    (``None`` when there is no such artifact)."""
    path = POWER_ARTIFACT if path is None else path
    if not path.exists():
        return None
    df = pd.read_csv(path)
    df = df[df.settings == power_settings(quick)]
    if not len(df):
        return None
    rows = power_rates(df)
    r, tried = rows.iloc[2], rows.iloc[3]  # both tables together; the truth's reading tried
    return (
        f"Against papers made by a reading of the space (planted truths, {len(df)} of them, "
        f"`python -m analysis.search_power`), this very procedure found a reading "
        f"consistent with both tables in {int(r.k)} of {int(r.n)} ({r.rate:.2f} "
        f"[{r.low:.2f}, {r.high:.2f}]), and its searches tried the truth's own reading in "
        f'{int(tried.k)} of {int(tried.n)}: had some reading made the paper, "none found" '
        f"would still have been the outcome about {1 - r.rate:.0%} of the time."
    )


#: expected seconds (quick, full), measured; they only order abm.report's work
reproduce_search.cost = (15.0, 60.0)  # type: ignore[attr-defined]
