"""``abm check --study search``: how often the search's pruner drops a reading the explorer's
test cannot tell from the truth.

Each replicate plants a truth: a reading that is not the preset (drawn from the replicate's
generator over the factorial's readings 1..size-1) and, with ``--param``, values drawn
uniformly from the priors; makes a synthetic paper from ``paper_runs`` runs of it per
condition on fresh seeds (:func:`abm.studies.calibrate.synthetic_targets`); runs
:func:`abm.studies.search.run_search` against it as ``abm search --objectives combined`` (or
``tables``) would (successive halving from ``min_missions`` to ``max_missions`` per
condition; by domination with ``tables``); then runs
every pruned trial on to ``max_missions`` (its stored missions extended: the same missions
it would have had) and scores it as the complete ones were. A trial the test cannot tell
from the truth has combined p >= alpha at ``max_missions``; the pruner dropped it wrongly
when it was pruned. Per replicate the row counts those trials, the truth's own reading's
trials, and whether the search kept (completed) a reading consistent with the truth.
Seeds: replicate ``b`` from ``SeedSequence(seed, spawn_key=(b,))`` alone.
"""

from __future__ import annotations

import math
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from abm.core.errors import UsageError
from abm.core.validation import check_int, check_number

#: runs of the truth per condition behind a synthetic paper (the paper's 10 missions)
PAPER_RUNS = 10


@dataclass(frozen=True)
class SearchCheck:
    """What a search check runs (stored in ``check.json``; a resume must match it)."""

    scenario: str
    params: tuple[str, ...] = ()
    log: tuple[str, ...] = ()
    quick: bool = False
    budget: int = 30
    min_missions: int = 2
    max_missions: int = 8
    startup: int = 10
    paper_runs: int = PAPER_RUNS
    truths: int = 20
    seed: int = 0
    alpha: float = 0.05
    #: the search's objectives: "combined" (Optuna's halving) or "tables" (one per table,
    #: the Pareto front, halving by domination: abm.studies.search.dominated_out)
    objectives: str = "combined"
    study: str = "search"

    def checked(self) -> SearchCheck:
        """The same settings, each checked (one line naming the field on a bad value)."""
        check_int("budget", self.budget, low=1, high=10**6)
        check_int("truths", self.truths, low=1, high=100_000)
        check_int("min_missions", self.min_missions, low=1, high=1000)
        check_int("max_missions", self.max_missions, low=1, high=1000)
        if self.max_missions <= self.min_missions:
            raise UsageError(
                f"max_missions must be above min_missions {self.min_missions} (else nothing "
                f"is pruned); got {self.max_missions}"
            )
        check_int("startup", self.startup, low=1, high=10**6)
        check_int("paper_runs", self.paper_runs, low=2, high=100_000)
        check_int("seed", self.seed, low=0, high=2**63 - 1)
        check_number("alpha", self.alpha, low=0, high=1, low_inclusive=False, high_inclusive=False)
        from abm.core.validation import check_choice
        from abm.studies.search import OBJECTIVES

        check_choice("objectives", self.objectives, OBJECTIVES)
        from abm.core.scenarios import resolve_model
        from abm.studies.calibrate import make_priors
        from abm.studies.explore import load_spec

        spec = load_spec(self.scenario, quick=self.quick)
        if spec.size() < 2:
            raise UsageError(f"{self.scenario} has one reading: nothing to search")
        if self.params:
            make_priors(resolve_model(spec.scenario), list(self.params), list(self.log))
        return self


def plant_truth(config: SearchCheck, spec: Any, priors: Any, ss: np.random.SeedSequence):
    """The replicate's truth: a reading other than the preset (index 1..size-1 of the
    factorial or of the spec's listed readings) and a value per prior."""
    rng = np.random.default_rng(ss)
    listed = spec.subset is not None or spec.keep is not None
    size = len(spec.readings()) if listed else spec.factorial_size()
    i = int(rng.integers(1, size))
    reading = spec.readings()[i] if listed else spec.reading(i)
    values = [p.value(float(rng.uniform(*p.bounds))) for p in priors]
    return dict(reading), values


def search_replicate(config: SearchCheck, replicate: int, work: str | Path) -> dict[str, Any]:
    """One replicate (see the module): one row of ``check.csv``."""
    from abm.core.scenarios import resolve_model
    from abm.studies.calibrate import make_priors, synthetic_targets
    from abm.studies.check.common import _int_seed, replicate_seed
    from abm.studies.explore import load_spec
    from abm.studies.search import _Missions, run_search, search_space

    spec = load_spec(config.scenario, quick=config.quick)
    model_cls = resolve_model(spec.scenario)
    priors = make_priors(model_cls, list(config.params), list(config.log)) if config.params else []
    truth_ss, paper_ss, run_ss = replicate_seed(config.seed, replicate).spawn(3)
    truth, values = plant_truth(config, spec, priors, truth_ss)
    targets = synthetic_targets(spec, truth, priors, values, config.paper_runs,
                                _int_seed(paper_ss))  # fmt: skip
    seed = _int_seed(run_ss)
    work = Path(work)
    shutil.rmtree(work, ignore_errors=True)
    try:
        res = run_search(
            config.scenario, work, params=list(config.params), log=list(config.log),
            budget=config.budget, objectives=config.objectives, seed=seed, engine="serial",
            patience=10**6, min_missions=config.min_missions,
            max_missions=config.max_missions, targets=targets, quick=config.quick,
            spec=spec, figures=False, startup=config.startup, importance_seeds=2,
        )  # fmt: skip
        space = search_space(spec, priors)
        missions = _Missions(space, targets, work, "serial", config.max_missions, False)
        t = res.table
        full_p = t.p.to_numpy(dtype=float).copy()
        for i in np.flatnonzero((t.state == "pruned").to_numpy()):
            row = t.iloc[i]
            vals = [float(row[f"param.{p.name}"]) for p in priors]
            full = missions.evaluate(space.reading_of(row), vals, int(row.seed),
                                     config.max_missions)  # fmt: skip
            full_p[i] = full["p"]
    finally:
        shutil.rmtree(work, ignore_errors=True)
    ran = (t.state != "fail").to_numpy()
    pruned = (t.state == "pruned").to_numpy()
    equiv = ran & (full_p >= config.alpha)
    is_truth = np.ones(len(t), dtype=bool)
    for c in space.choices:
        is_truth &= np.array([space.option(c, v) == truth[c] for v in t[c]], dtype=bool)
    truth_trials = is_truth & ran
    complete = (t.state == "complete").to_numpy()
    return {
        "replicate": replicate,
        "truth": ";".join(f"{c}={truth[c]}" for c in space.choices),
        "values": ";".join(f"{v:.6g}" for v in values),
        "seed": seed,
        "trials": int(ran.sum()),
        "pruned": int(pruned.sum()),
        "equivalent": int(equiv.sum()),
        "equivalent_pruned": int((equiv & pruned).sum()),
        "truth_trials": int(truth_trials.sum()),
        "truth_pruned": int((truth_trials & pruned).sum()),
        "truth_tried": float(truth_trials.any()),
        "truth_lost": float(truth_trials.any() and not (truth_trials & complete).any())
        if truth_trials.any()
        else math.nan,
        "found": float((equiv & complete).any()),
    }


def summarize_search(df: pd.DataFrame, config: SearchCheck) -> pd.DataFrame:
    """The pruner's rates, each with its Clopper-Pearson interval (no nominal: a pruner
    has no target rate, the numbers are what it costs): trials the test cannot tell from
    the truth that were pruned (pooled over replicates; a reading proposed again shares its
    missions, so the trials are not independent), the truth's own trials pruned, searches
    in which every trial of the truth's reading was pruned (of those that tried it), and
    searches that kept a reading consistent with the truth."""
    from abm.studies.check.common import _rate

    lost = df.truth_lost.dropna()
    return pd.DataFrame([
        _rate("pruner", "trials the test cannot tell from the truth, pruned",
              int(df.equivalent_pruned.sum()), int(df.equivalent.sum()), None),
        _rate("pruner", "trials at the truth's reading, pruned", int(df.truth_pruned.sum()),
              int(df.truth_trials.sum()), None),
        _rate("pruner", "searches that pruned every trial of the truth's reading",
              int(lost.sum()), len(lost), None),
        _rate("pruner", "searches that kept a reading consistent with the truth",
              int(df.found.sum()), len(df), None),
    ])  # fmt: skip
