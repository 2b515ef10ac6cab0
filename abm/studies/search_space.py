"""The search's space and one trial: a search's file names and constants, its space of
readings and parameters (:class:`Space`, the null choices), the trials' seeds and samplers,
and a trial's missions run and scored (``_Missions``)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from abm.core.validation import MAX_SEED
from abm.studies.calibrate import Prior, _one_reading_spec
from abm.studies.explore import (
    ExploreSpec,
    Target,
    _add_summary,
    _slug,
    score,
)

JOURNAL = "search.journal"
CONFIG = "search.json"
SEARCH = "search.csv"
FRONT = "front.csv"
BEST = "best.csv"
IMPORTANCES = "importances.csv"
REPORT = "search.md"
FIGURE = "search.png"
TRIALS = "trials"
STUDY = "search"
OBJECTIVES = ("tables", "combined")
#: the importances are "stable" when no parameter's moved by more than this over the last
#: ``patience`` trials
IMPORTANCE_TOL = 0.1
#: evaluator seeds behind each importance's spread
IMPORTANCE_SEEDS = 3
#: readings per table whose P(rank 1) the bootstrap compares
BEST_N = 3
#: spawn keys: the samplers' and the trials' seeds
_SAMPLER_KEY, _TRIAL_KEY = 0x5EA4C4, 0x7121A1
#: how the search ended
AT_PATIENCE, AT_BUDGET = "patience", "budget"
#: the null choices (``null=True``): ``"(null k)"`` with k options for each number of
#: options k a choice of the space has, suggested last, given to no model; the importance
#: of the null with k options is what a choice of k options gets that does nothing (the
#: noise reference: fANOVA counts a categorical's one-hot columns, more options more splits)
NULL = "(null"


def null_name(options: int) -> str:
    """The null choice with ``options`` options."""
    return f"{NULL} {options})"


def is_null(name: str) -> bool:
    return name.startswith(NULL)


_PRIMITIVE = (str, int, float, bool, type(None))


# --------------------------------------------------------------------------- the space


@dataclass(frozen=True)
class Space:
    """The search space: the spec's choices (those no prior calibrates) and the priors;
    with ``null`` the null choices (:func:`null_name`) that no model sees."""

    spec: ExploreSpec
    choices: Mapping[str, Sequence[Any]]
    priors: tuple[Prior, ...]
    null: bool = False

    def labels(self, name: str) -> list[Any]:
        """Optuna's categorical choices for a reading choice: its options when they are
        plain values (str, int, float, bool, None), else their ``str``."""
        opts = list(self.choices[name])
        return opts if all(isinstance(o, _PRIMITIVE) for o in opts) else [str(o) for o in opts]

    def suggest(self, trial: Any) -> tuple[dict[str, Any], list[float]]:
        """A trial's reading and parameter values."""
        reading = {}
        for name, opts in self.choices.items():
            labels = self.labels(name)
            reading[name] = opts[labels.index(trial.suggest_categorical(name, labels))]
        values = [
            float(
                p.factor.value(trial.suggest_float(p.name, p.factor.low, p.factor.high, log=p.log))
            )
            for p in self.priors
        ]
        if self.null:  # last: independent TPE draws the other choices as without it
            for k in self.null_sizes():
                trial.suggest_categorical(null_name(k), list(range(k)))
        return reading, values

    def null_sizes(self) -> list[int]:
        """The numbers of options of the null choices: each the choices have (2 if none)."""
        return sorted({max(2, len(o)) for o in self.choices.values()} or {2})

    def option(self, name: str, shown: Any) -> Any:
        """The option of choice ``name`` that a results table shows as ``shown`` (plain
        values or their ``str``; None is NaN in a float column)."""
        opts = list(self.choices[name])
        if shown is None or (isinstance(shown, float) and math.isnan(shown)):
            return next(o for o in opts if o is None)
        return next(o for o in opts if str(o) == str(shown) or o == shown)

    def reading_of(self, row: Mapping[str, Any]) -> dict[str, Any]:
        """The reading of a row of ``search.csv`` (or of the front, or of ``best.csv``)."""
        return {name: self.option(name, row[name]) for name in self.choices}

    def index(self, reading: Mapping[str, Any]) -> int:
        """The reading's index in the choices' factorial (last choice fastest)."""
        i = 0
        for name, opts in self.choices.items():
            i = i * len(opts) + list(opts).index(reading[name])
        return i


def search_space(spec: ExploreSpec, priors: Sequence[Prior], null: bool = False) -> Space:
    """The space a search of ``spec`` with ``priors`` runs over: the spec's choices but
    those a prior calibrates (a ``reading.<field>`` prior replaces that choice)."""
    calibrated = {p.name for p in priors} | {p.name.partition(".")[2] for p in priors}
    choices = {k: v for k, v in spec.choices.items() if k not in calibrated}
    return Space(spec, choices, tuple(priors), null)


def trial_seed(seed: int, reading_index: int, values: Sequence[float]) -> int:
    """The root seed of a trial's missions: from the search's seed, the reading's index and
    the parameters' float64 bits alone (the same trial has the same missions anywhere)."""
    words = np.asarray(values, dtype=np.float64).view(np.uint32).tolist()
    hi, lo = divmod(reading_index, 2**32)
    ss = np.random.SeedSequence(seed, spawn_key=(_TRIAL_KEY, hi, lo, *words))
    return int(ss.generate_state(1, np.uint64)[0]) % (MAX_SEED + 1)


def _sampler(seed: int, k: int, n_startup: int) -> Any:
    """The TPE sampler of the search's trial ``k``."""
    import optuna

    ss = np.random.SeedSequence(seed, spawn_key=(_SAMPLER_KEY, k))
    return optuna.samplers.TPESampler(seed=int(ss.generate_state(1)[0]), n_startup_trials=n_startup)


# --------------------------------------------------------------------------- one trial


@dataclass
class _Missions:
    """Runs a trial's missions through the sweep engine and scores them."""

    space: Space
    targets: list[Target]
    out: Path
    engine: Any
    max_missions: int
    progress: bool
    total: Any = None
    #: the trial seeds whose stored failed missions run again (``retry_failed``)
    retry: set[int] = field(default_factory=set)
    #: the trial seeds this call evaluated (their failures are in ``total``)
    seen: set[int] = field(default_factory=set)

    def __post_init__(self) -> None:
        from abm.studies.sweep import SweepSummary

        self.total = SweepSummary(self.out / TRIALS, 0, 0, 0, 0, 0)

    def sub_spec(self, reading: Mapping[str, Any], values: Sequence[float]) -> ExploreSpec:
        return _one_reading_spec(self.space.spec, reading, self.space.priors, values)

    def run(self, reading, values, seed: int, missions: int) -> tuple[pd.DataFrame, int, Any]:
        """The trial's first ``missions`` missions per condition (run where not stored):
        its runs table, its number of design points and the sweep's summary."""
        from abm.studies.sweep import Sweep, read_results, run_sweep

        sub = self.sub_spec(reading, values)
        pts, _ = sub.points()
        design = Sweep(
            sub.scenario, {}, points=pts, replications=self.max_missions, seed=seed,
            max_steps=sub.max_steps,
        )  # fmt: skip
        folder = self.out / TRIALS / f"{seed:016x}"
        summary = run_sweep(
            design, folder, engine=self.engine, progress=False, check_values=False,
            run_ids=range(missions * len(pts)), retry_failed=seed in self.retry,
        )  # fmt: skip
        self.seen.add(seed)
        runs = read_results(folder)
        return runs[runs.run_id < missions * len(pts)], len(pts), summary

    def evaluate(self, reading, values, seed: int, missions: int) -> dict[str, Any]:
        """The explorer's scores of the trial at ``missions`` missions per condition."""
        runs, n_points, summary = self.run(reading, values, seed, missions)
        sub = self.sub_spec(reading, values)
        row = score(sub, runs, n_points, targets=self.targets).iloc[0]
        out: dict[str, Any] = {
            "missions": missions,
            "failed": int((runs.status != "ok").sum()),
            "score": _finite(row["score"]),
            "chi2": _finite(row["chi2"]),
            "dof": int(row["dof"]),
            "p": float(row["p"]),
            "unranked": str(row["unranked"]),
        }
        if out["failed"]:  # said again by every later call until retried
            out["first_error"] = summary.first_error
        for table in dict.fromkeys(t.table for t in self.targets):
            s = _slug(table)
            out[f"chi2_{s}"], out[f"dof_{s}"] = _finite(row[f"chi2_{s}"]), int(row[f"dof_{s}"])
            out[f"p_{s}"] = float(row[f"p_{s}"])
            out[f"stat_{s}"] = _finite(row[f"stat_{s}"])
        combined = self.space.spec.combined or list(dict.fromkeys(t.table for t in self.targets))
        raw = [out[f"stat_{_slug(t)}"] for t in combined]
        out["distance"] = sum(raw) / max(sum(out[f"dof_{_slug(t)}"] for t in combined), 1)
        _add_summary(self.total, summary)
        return out


def _finite(x: Any) -> float:
    """A statistic as a float (NaN stays NaN: unranked)."""
    return float(x)


def _qualname(cls: type) -> str:
    return f"{cls.__module__}:{cls.__qualname__}"


def _plain(x: Any) -> Any:
    x = x.item() if isinstance(x, np.generic) else x
    return x if isinstance(x, _PRIMITIVE) else str(x)
