"""Search a scenario's whole reading space on Optuna: every categorical reading choice and
any loose numeric parameter together, each trial scored by the explorer's test.

A trial is one reading (an option per choice of the scenario's
:class:`abm.studies.explore.ExploreSpec`) and one value per ``--param NAME=LOW:HIGH`` (log-uniform
with ``--log``). Its missions run through the sweep engine into ``OUT/trials/<key>/`` (a
sweep folder per trial, so a resumed or repeated trial reuses its stored missions) and are
scored by :func:`abm.studies.explore.score` on that one reading: per table ``chi2``, ``dof`` and
``p`` with both errors (the paper's and our runs'), exactly as ``abm explore`` scores a
reading.

**Objectives.** ``objectives="tables"`` (default) minimises one distance per table of
the spec's ``combined`` tables with Optuna's multi-objective TPE sampler: the result is
the Pareto front ("Table 6 vs Table 7"), not one sum. ``"combined"`` minimises the
combined distance with the single-objective TPE sampler. A table's distance is the
explorer's raw statistic per number, ``stat_<table> / dof`` (``d' V^-1 d`` with both
errors); the verdicts, p and the best readings come from the explorer's small-sample test
(its ``chi2`` is the chi-square equivalent of that test's p, which explodes in the far
tail where a trial's few missions make it noisy: no objective for a sampler).

**Missions where a trial is promising.** Single objective: successive halving over
missions (Optuna's asynchronous SuccessiveHalvingPruner, reduction factor 2): a trial runs
``min_missions`` per condition, reports its score, and doubles its missions while the
pruner keeps it, up to ``max_missions``. Multi-objective studies cannot report
intermediate values in Optuna 4, so each trial runs ``max_missions`` at once.

**Seeds.** The sampler of trial ``k`` (counting the search's trials in order) is a fresh
``TPESampler(seed=SeedSequence(seed, spawn_key=(0x5EA4C4, k)))``: a search is one
deterministic sequence however often it is killed and resumed. A trial's missions are the
sweep ``Sweep(points, replications=max_missions, seed=trial_seed)`` whose root seed comes
from the search's seed, the reading's index in the factorial and the parameters' float64
bits alone (:func:`trial_seed`), so a trial's missions are the same on any machine.

**Storage and resume.** The study lives in ``OUT/search.journal`` (Optuna's
JournalStorage on a file) unless ``storage`` names an RDB URL (``postgresql://...``,
``sqlite:///...``) shared by workers started anywhere (a dead worker's trial then stays
RUNNING in the study: Optuna's heartbeat runs only inside ``Study.optimize``). With the
journal file the folder lock makes this the only writer, so a trial found RUNNING was
killed: it is marked failed (``killed``) and its parameters are enqueued first, so the
resumed search runs the same trials in the same order (its stored missions reused). With
many workers on one RDB study the trials depend on timing; each trial's missions do not.

**Stopping.** At ``budget`` trials, or earlier when the last ``patience`` trials have not
improved the front (no trial that no earlier complete trial weakly dominates) and the
fANOVA importances of every objective moved by at most :data:`IMPORTANCE_TOL` over those
trials. ``search.md`` says which.
"""

from __future__ import annotations

import functools
import json
import math
import sys
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from abm.core.atomic import write_atomic
from abm.core.errors import UsageError
from abm.core.lock import writing
from abm.core.validation import MAX_SEED, check_bool, check_choice, check_int, check_seed
from abm.studies.calibrate import Prior, _one_reading_spec, _to_params, check_ends, make_priors
from abm.studies.explore import (
    ALPHA,
    CONSISTENT,
    REJECTED,
    ExploreSpec,
    Target,
    _add_summary,
    _slug,
    load_spec,
    rank_probability,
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


@dataclass
class SearchResult:
    """What :func:`run_search` wrote: ``table`` is ``search.csv`` (every trial), ``front``
    the non-dominated complete trials, ``best`` the best trials per table with their
    verdicts and P(rank 1), ``importances`` fANOVA importances (mean and sd over evaluator
    seeds) per objective, ``meta`` what ``search.json`` records of the run."""

    out: Path
    spec: ExploreSpec
    objectives: list[str]
    table: pd.DataFrame
    front: pd.DataFrame
    best: pd.DataFrame
    importances: pd.DataFrame
    meta: dict[str, Any] = field(default_factory=dict)
    #: the missions this call ran, the stored ones it reused and the failed ones
    summary: Any = None

    @property
    def stopped(self) -> str:
        """``"patience"`` or ``"budget"``."""
        return self.meta["stopped"]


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
            run_ids=range(missions * len(pts)),
        )  # fmt: skip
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


# --------------------------------------------------------------------------- the search


def run_search(
    scenario: str | type,
    out: str | Path,
    *,
    params: Sequence[str] = (),
    log: Sequence[str] = (),
    budget: int = 100,
    objectives: str = "tables",
    seed: int = 0,
    engine: str = "processes",
    workers: int | None = None,
    address: str | None = None,
    storage: str | None = None,
    patience: int = 20,
    min_missions: int = 2,
    max_missions: int = 8,
    targets: Sequence[Target] | None = None,
    quick: bool = False,
    spec: ExploreSpec | None = None,
    progress: bool = False,
    figures: bool = True,
    startup: int = 10,
    importance_seeds: int = IMPORTANCE_SEEDS,
    null: bool = False,
) -> SearchResult:
    """Search the scenario's readings and ``params`` (``NAME=LOW:HIGH``) on Optuna; see the
    module's docstring. Resumable: the same call on the same ``out`` continues the study
    (``budget`` and ``patience`` may grow; the other settings must match ``search.json``).
    ``startup`` trials are drawn at random (seeded) before TPE models the space; the
    importances' spread is over ``importance_seeds`` fANOVA evaluator seeds. ``null`` adds
    the null choices (:func:`null_name`: the importances' noise reference; the readings, missions
    and scores are those of the same search without it)."""
    import optuna

    from abm.core.scenarios import resolve_model
    from abm.studies.sweep.executors import ENGINES, open_executor, reuse_pool

    spec = spec or load_spec(scenario, quick=quick)
    model_cls = resolve_model(spec.scenario)
    priors = tuple(make_priors(model_cls, params, log)) if params else ()
    space = search_space(spec, priors, check_bool("null", null))
    budget = check_int("budget", budget, low=1, high=10**6)
    patience = check_int("patience", patience, low=1, high=10**6)
    min_missions = check_int("min_missions", min_missions, low=1, high=1000)
    max_missions = check_int("max_missions", max_missions, low=min_missions, high=1000)
    startup = check_int("startup", startup, low=1, high=10**6)
    importance_seeds = check_int("importance_seeds", importance_seeds, low=2, high=100)
    objectives = check_choice("objectives", objectives, OBJECTIVES)
    seed = check_seed("seed", seed)
    check_choice("engine", engine, ENGINES)
    progress, figures = check_bool("progress", progress), check_bool("figures", figures)
    if address is not None and engine != "dask":
        raise UsageError(f"address is only used with engine 'dask'; got engine {engine!r}")
    if storage is not None and not _is_rdb_url(storage):
        raise UsageError(
            "storage must be an RDB URL (postgresql://user:pass@host/db, mysql://..., "
            f"sqlite:///path.db); got {storage!r}"
        )
    targets = list(spec.targets if targets is None else targets)
    tables = list(dict.fromkeys(t.table for t in targets))
    combined = [t for t in (spec.combined or tables) if t in tables] or tables
    names = combined if objectives == "tables" else ["combined"]
    if priors:
        check_ends(spec, model_cls, priors, [spec.reading(0) if spec.subset is None
                                             else dict(spec.subset[0])])  # fmt: skip
    out = Path(out)
    config = {
        "scenario": scenario if isinstance(scenario, str) else _qualname(scenario),
        "quick": quick,
        "choices": {k: [_plain(o) for o in v] for k, v in space.choices.items()},
        "params": [[p.name, p.factor.low, p.factor.high, p.log] for p in priors],
        "targets": [[t.table, t.label, t.paper, t.se] for t in targets],
        "objectives": names,
        "seed": seed,
        "min_missions": min_missions,
        "max_missions": max_missions,
        "startup": startup,
        "storage": "journal" if storage is None else "rdb",
    }
    if space.null:  # only when set: a folder from before the option resumes as it was
        config["null"] = True
    _check_config(out, config)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    store = None if storage is None else _rdb(storage)  # refused before the folder is made
    with writing(out, "search"):
        study = _open_study(out, store, names, min_missions)
        write_atomic(out / CONFIG, lambda tmp: Path(tmp).write_text(json.dumps(config, indent=1)))
        if storage is None:
            _requeue_killed(study)
        runner = engine
        with reuse_pool(), open_executor(engine, workers=workers, address=address) as (ex, _):
            if engine != "serial":
                runner = ex
            missions = _Missions(space, targets, out, runner, max_missions, progress)
            bar = None
            if progress:  # one bar over the trials (each trial's sweep runs without its own)
                from tqdm import tqdm

                bar = tqdm(total=budget, desc="abm search", unit="trial",
                           file=sys.stderr)  # fmt: skip
            try:
                stopped = _loop(study, space, missions, names, seed, budget, patience,
                                startup, min_missions, max_missions, bar)  # fmt: skip
            finally:
                if bar is not None:
                    bar.close()
        result = _results(
            out, study, space, missions, names, tables, stopped, budget, patience,
            importance_seeds,
        )  # fmt: skip
        result.meta.update(config=config)
        result.summary = missions.total
        _write(result, figures)
    return result


def _is_rdb_url(url: str) -> bool:
    return isinstance(url, str) and url.split(":", 1)[0].split("+")[0] in {
        "postgresql", "mysql", "sqlite", "oracle", "mssql",
    }  # fmt: skip


def _qualname(cls: type) -> str:
    return f"{cls.__module__}:{cls.__qualname__}"


def _plain(x: Any) -> Any:
    x = x.item() if isinstance(x, np.generic) else x
    return x if isinstance(x, _PRIMITIVE) else str(x)


def _check_config(out: Path, config: dict[str, Any]) -> None:
    """Refuse a folder holding another search (other settings) or something else."""
    path = out / CONFIG
    if not path.exists():
        if (out / JOURNAL).exists():
            raise UsageError(
                f"out {str(out)!r} holds {JOURNAL} but no {CONFIG}; give another folder"
            )
        return
    try:
        old = json.loads(path.read_text())
    except (OSError, ValueError):
        raise UsageError(
            f"out {str(out)!r}: {CONFIG} cannot be read; give another folder"
        ) from None
    if not isinstance(old, dict):
        raise UsageError(f"out {str(out)!r}: {CONFIG} is not a search's; give another folder")
    changed = [k for k in config if json.loads(json.dumps(config[k])) != old.get(k)]
    if changed:
        raise UsageError(
            f"out {str(out)!r} holds a search with other settings ({', '.join(changed)}); "
            "give the same settings to resume it, or another folder"
        )


def _rdb(storage: str) -> Any:
    """The RDB storage at ``storage`` (no heartbeat: Optuna records heartbeats only inside
    ``Study.optimize``, and the search asks and tells)."""
    from optuna.storages import RDBStorage

    try:  # a server that does not answer, a driver not installed: one line
        return RDBStorage(storage)
    except Exception as exc:  # SQLAlchemy's and the drivers' errors
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise UsageError(f"storage {storage!r} cannot be opened: {first}") from None


def _open_study(out: Path, store: Any, names: list[str], min_missions: int) -> Any:
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    if store is None:
        store = JournalStorage(JournalFileBackend(str(out / JOURNAL)))
    pruner = None
    if len(names) == 1:
        pruner = counted_halving(min_missions)
    return optuna.create_study(
        storage=store, study_name=STUDY, directions=["minimize"] * len(names),
        load_if_exists=True, pruner=pruner,
    )  # fmt: skip


def _requeue_killed(study: Any) -> None:
    """Trials left RUNNING by a killed search (the journal has one writer: this one) are
    marked failed and their parameters enqueued first, in order."""
    from optuna.trial import TrialState

    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        study.tell(t.number, state=TrialState.FAIL)
        study.set_user_attr(f"killed_{t.number}", True)
    # enqueued in order of the killed trials; the waiting ones are already queued
    for t in study.get_trials(deepcopy=False, states=(TrialState.FAIL,)):
        if study.user_attrs.get(f"killed_{t.number}") and not study.user_attrs.get(
            f"requeued_{t.number}"
        ):
            study.enqueue_trial(t.params, user_attrs={"resumes": t.number})
            study.set_user_attr(f"requeued_{t.number}", True)


class _CountedStudy:
    """A study as the pruner sees it: without the trials a kill interrupted (their rungs
    are the resumed trials' own, which would otherwise compete twice)."""

    def __init__(self, study: Any) -> None:
        self._study = study

    def get_trials(self, deepcopy: bool = True, states: Any = None) -> list[Any]:
        trials = _counted(self._study)
        return trials if states is None else [t for t in trials if t.state in states]

    def __getattr__(self, name: str) -> Any:
        return getattr(self._study, name)


def counted_halving(min_missions: int) -> Any:
    """Optuna's asynchronous SuccessiveHalvingPruner (reduction factor 2, first rung at
    ``min_missions``) over the search's counted trials."""
    import optuna

    class _Halving(optuna.pruners.SuccessiveHalvingPruner):
        def prune(self, study: Any, trial: Any) -> bool:
            return super().prune(_CountedStudy(study), trial)

    return _Halving(min_resource=min_missions, reduction_factor=2)


def _counted(study: Any) -> list[Any]:
    """The search's trials in order: every trial but those a kill interrupted."""
    killed = {k for k in study.user_attrs if k.startswith("killed_")}
    return [t for t in study.get_trials(deepcopy=False) if f"killed_{t.number}" not in killed]


def _loop(
    study, space, missions, names, seed, budget, patience, startup, m0, m_max, bar=None
) -> str:
    """Trials until the budget or the stopping rule; returns which stopped it (``bar``: a
    progress bar told the finished trials)."""
    from optuna.trial import TrialState

    checked = -patience  # the rule's importances are fitted every patience / 5 trials at most
    while True:
        counted = _counted(study)
        finished = [t for t in counted if t.state.is_finished()]
        if bar is not None:
            bar.n = min(len(finished), budget)
            bar.refresh()
        if len(finished) >= budget:
            return AT_BUDGET
        if len(finished) - checked >= max(1, patience // 5):
            settled = _settled(study, finished, names, patience)
            if settled:
                return AT_PATIENCE
            if settled is not None:
                checked = len(finished)
        study.sampler = _sampler(seed, len(counted), startup)
        trial = study.ask()
        reading, values = space.suggest(trial)
        tseed = trial_seed(seed, space.index(reading), values)
        trial.set_user_attr("seed", tseed)
        rungs = _rungs(m0, m_max) if len(names) == 1 else [m_max]
        state, res = TrialState.COMPLETE, {}
        for m in rungs:
            res = missions.evaluate(reading, values, tseed, m)
            trial.set_user_attr("stats", res)
            if res["unranked"] or (res["failed"] and not math.isfinite(res["score"])):
                state = TrialState.FAIL
                break
            if len(names) == 1 and m != rungs[-1]:
                trial.report(res["distance"], step=m)
                if trial.should_prune():
                    state = TrialState.PRUNED
                    break
        if state == TrialState.COMPLETE:
            study.tell(trial, _values(res, names))
        else:
            study.tell(trial, state=state)


def _rungs(m0: int, m_max: int) -> list[int]:
    """Missions per condition at each rung: m0, 2 m0, 4 m0, ... and m_max."""
    out = [m0]
    while out[-1] * 2 < m_max:
        out.append(out[-1] * 2)
    return out + ([m_max] if out[-1] != m_max else [])


def _values(res: Mapping[str, Any], names: list[str]) -> list[float]:
    """A trial's objectives: per table (or over the combined tables) the explorer's raw
    distance ``d' V^-1 d`` per number (``stat_<table> / dof``), not the chi-square
    equivalent of its small-sample p: that one explodes in the far tail, where its few
    degrees of freedom make it noisy, and would teach the sampler that noise. The verdicts
    still come from the p."""
    if names == ["combined"]:
        return [res["distance"]]
    return [res[f"stat_{_slug(t)}"] / max(res[f"dof_{_slug(t)}"], 1) for t in names]


def _objective_matrix(trials: Sequence[Any]) -> np.ndarray:
    if not trials:  # every trial pruned or failed
        return np.zeros((0, 1))
    return np.array([t.values for t in trials], dtype=float).reshape(len(trials), -1)


def improved_front(values: np.ndarray) -> np.ndarray:
    """For each row (a complete trial's objectives, in trial order): True when no earlier
    row weakly dominates it (is at most as large in every objective)."""
    out = np.ones(len(values), dtype=bool)
    for i in range(1, len(values)):
        out[i] = not (values[:i] <= values[i]).all(axis=1).any()
    return out


def on_front(values: np.ndarray) -> np.ndarray:
    """The rows no other row dominates (at most as large everywhere, smaller somewhere)."""
    le = (values[:, None, :] <= values[None, :, :]).all(axis=2)
    lt = (values[:, None, :] < values[None, :, :]).any(axis=2)
    return ~(le & lt).any(axis=0)


def _settled(study, finished, names, patience) -> bool | None:
    """The last ``patience`` trials did not improve the front and the importances moved by
    at most :data:`IMPORTANCE_TOL` over them (None: the front moved, or too few trials; no
    importances were fitted)."""
    from optuna.trial import TrialState

    done = [t for t in finished if t.state == TrialState.COMPLETE]
    if len(finished) < 2 * patience or len(done) < 4:
        return None
    improved = improved_front(_objective_matrix(done))
    last = max(t.number for t, up in zip(done, improved, strict=True) if up)
    since = sum(t.number > last for t in finished)
    if since < patience:
        return None
    cut = finished[-patience].number
    before = [t for t in done if t.number < cut]
    if len(before) < 4:
        return None
    return _importance_shift(study, done, before, names) <= IMPORTANCE_TOL


def importances(study: Any, trials: Sequence[Any], names: list[str], seeds: int) -> pd.DataFrame:
    """fANOVA importances (Optuna's FanovaImportanceEvaluator) of every parameter for each
    objective, over ``trials`` (complete ones), as mean and sd over ``seeds`` evaluator
    seeds. An objective equal on every trial (one reading proposed again and again) has no
    variance to share out: it gets no rows."""
    import optuna
    from optuna.importance import FanovaImportanceEvaluator

    copy = optuna.create_study(directions=study.directions)
    copy.add_trials(trials)
    rows = []
    for i, name in enumerate(names):
        if np.ptp([t.values[i] for t in trials]) == 0:  # fANOVA: "zero total variance"
            continue
        per_seed = []
        for s in range(seeds):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                per_seed.append(optuna.importance.get_param_importances(
                    copy, evaluator=FanovaImportanceEvaluator(seed=s),
                    target=lambda t, i=i: t.values[i], normalize=True,
                ))  # fmt: skip
        for param in per_seed[0]:
            v = np.array([d.get(param, 0.0) for d in per_seed])
            rows.append({"objective": name, "parameter": param, "importance": float(v.mean()),
                         "sd": float(v.std(ddof=1)) if len(v) > 1 else 0.0})  # fmt: skip
    df = pd.DataFrame(rows, columns=["objective", "parameter", "importance", "sd"])
    return df.sort_values(["objective", "importance"], ascending=[True, False], ignore_index=True)


def _importance_shift(study, now, before, names) -> float:
    a = importances(study, now, names, 1).set_index(["objective", "parameter"]).importance
    b = importances(study, before, names, 1).set_index(["objective", "parameter"]).importance
    both = a.index.union(b.index)
    return float((a.reindex(both, fill_value=0) - b.reindex(both, fill_value=0)).abs().max())


# --------------------------------------------------------------------------- results


def _results(out, study, space, missions, names, tables, stopped, budget, patience, seeds):
    from optuna.trial import TrialState

    counted = _counted(study)
    rows = []
    for k, t in enumerate(counted):
        stats = dict(t.user_attrs.get("stats", {}))
        reading, values = _trial_point(space, t)
        row: dict[str, Any] = {"trial": k, "number": t.number, "state": t.state.name.lower()}
        row.update({c: _plain(v) for c, v in reading.items()})
        row.update({f"param.{p.name}": v for p, v in zip(space.priors, values, strict=True)})
        row["missions"] = stats.get("missions", 0)
        for table in tables:
            s = _slug(table)
            for key in ("chi2", "dof", "p", "stat"):
                row[f"{key}_{s}"] = stats.get(f"{key}_{s}", math.nan)
        for key in ("chi2", "dof", "p", "score", "distance", "failed"):
            row[key] = stats.get(key, math.nan)
        row["seed"] = t.user_attrs.get("seed")
        rows.append(row)
    table = pd.DataFrame(rows)
    done = [t for t in counted if t.state == TrialState.COMPLETE]
    vals = _objective_matrix(done)
    pos = {t.number: k for k, t in enumerate(counted)}
    table["improved_front"] = False
    table["on_front"] = False
    if len(done):
        table.loc[[pos[t.number] for t in done], "improved_front"] = improved_front(vals)
        table.loc[[pos[t.number] for t in done], "on_front"] = on_front(vals)
    front = table[table.on_front].copy()
    for i, name in enumerate(names):
        front[f"objective_{_slug(name)}"] = vals[on_front(vals), i] if len(done) else []
    imps = importances(study, done, names, seeds) if len(done) >= 4 else pd.DataFrame(
        columns=["objective", "parameter", "importance", "sd"])  # fmt: skip
    best = _best(space, missions, table, counted, tables)
    n_state = table.state.value_counts().to_dict() if len(table) else {}
    last = int(table.trial[table.improved_front].max()) if table.improved_front.any() else None
    meta = {
        "stopped": stopped, "budget": budget, "patience": patience, "trials": len(table),
        "states": n_state, "missions": int((table.missions * len(space.spec.conditions())).sum()),
        "last_improved": last, "objectives": names, "importance_seeds": seeds,
    }  # fmt: skip
    return SearchResult(out, space.spec, names, table, front, best, imps, meta)


def _trial_point(space: Space, t: Any) -> tuple[dict[str, Any], list[float]]:
    reading = {}
    for name, opts in space.choices.items():
        reading[name] = opts[space.labels(name).index(t.params[name])]
    values = [float(p.factor.value(t.params[p.name])) for p in space.priors]
    return reading, values


def _best(space, missions, table, counted, tables, n: int = BEST_N) -> pd.DataFrame:
    """The ``n`` best complete trials per table (and combined) by chi2 / dof, their
    verdicts, and their P(rank 1) among those ``n`` (the explorer's bootstrap on their
    stored missions)."""
    done = table[table.state == "complete"]
    rows = []
    for table_name in [*tables, None]:
        key = done.score if table_name is None else (
            done[f"chi2_{_slug(table_name)}"] / done[f"dof_{_slug(table_name)}"])  # fmt: skip
        top = done.loc[key.sort_values(kind="stable").index].drop_duplicates("seed").head(n)
        if top.empty:
            continue
        runs, params_of, readings = [], {}, []
        for k, rec in enumerate(top.itertuples()):
            t = counted[int(rec.trial)]
            reading, values = _trial_point(space, t)
            r, n_points, _ = missions.run(reading, values, int(rec.seed), int(rec.missions))
            rep, c = np.divmod(r.run_id.to_numpy(), n_points)
            r = r.assign(run_id=rep * (len(top) * n_points) + k * n_points + c)
            runs.append(r)
            params_of[k] = _to_params(space.spec, space.priors, values, reading)
            readings.append((reading, values))
        spec = space.spec
        race = ExploreSpec(
            spec.scenario, {"trial": list(range(len(top)))},
            functools.partial(_params_of, params_of), spec.targets, fixed=spec.fixed,
            derive=spec.derive, combined=spec.combined if table_name is None else [table_name],
        )  # fmt: skip
        allruns = pd.concat(runs, ignore_index=True)
        n_pts = len(top) * n_points
        scored = score(race, allruns, n_pts, targets=missions.targets).set_index("reading")
        boot = rank_probability(race, allruns, n_pts, targets=missions.targets, seed=0)
        s = None if table_name is None else _slug(table_name)
        group = []
        for k, rec in enumerate(top.itertuples()):
            reading, values = readings[k]
            row = {"table": table_name or "combined", "rank": 0, "trial": int(rec.trial)}
            row.update({c: _plain(v) for c, v in reading.items()})
            row.update({f"param.{p.name}": v for p, v in zip(space.priors, values, strict=True)})
            if s is None:
                row.update(chi2=scored.chi2[k], dof=scored.dof[k], p=scored.p[k])
                row["verdict"] = CONSISTENT if scored.p[k] >= ALPHA else REJECTED
            else:
                row.update(chi2=scored[f"chi2_{s}"][k], dof=scored[f"dof_{s}"][k],
                           p=scored[f"p_{s}"][k], verdict=scored[f"verdict_{s}"][k])  # fmt: skip
            row["p_rank1"] = float(boot.p_rank1[k])
            group.append(row)
        # ranked as the explorer ranks them scored together (their pooled correlation)
        group.sort(key=lambda r: r["chi2"] / max(r["dof"], 1))
        for rank, row in enumerate(group, start=1):
            row["rank"] = rank
        rows.extend(group)
    return pd.DataFrame(rows)


def _params_of(params_of: Mapping[int, dict[str, Any]], reading: Mapping[str, Any]) -> dict:
    return dict(params_of[reading["trial"]])


# --------------------------------------------------------------------------- writing


def _write(res: SearchResult, figures: bool) -> None:
    out = res.out
    write_atomic(out / SEARCH, lambda tmp: res.table.to_csv(tmp, index=False))
    write_atomic(out / FRONT, lambda tmp: res.front.to_csv(tmp, index=False))
    write_atomic(out / BEST, lambda tmp: res.best.to_csv(tmp, index=False))
    write_atomic(out / IMPORTANCES, lambda tmp: res.importances.to_csv(tmp, index=False))
    text = "\n".join(summary_lines(res)) + "\n"
    write_atomic(out / REPORT, lambda tmp: Path(tmp).write_text(text))
    if figures:
        fig = search_figure(res)
        write_atomic(out / FIGURE, lambda tmp: fig.savefig(tmp, format="png", dpi=110))
        import matplotlib.pyplot as plt

        plt.close(fig)


def summary_lines(res: SearchResult) -> list[str]:
    """search.md: sentences made from the numbers."""
    m, t = res.meta, res.table
    states = ", ".join(f"{n} {s}" for s, n in sorted(m["states"].items()))
    name = res.spec.scenario
    lines = [f"# Search of {name if isinstance(name, str) else _qualname(name)}", ""]
    lines.append(
        f"- {m['trials']} trials ({states}), {m['missions']} missions; objectives: "
        f"{', '.join(res.objectives)} (each the explorer's distance d' V^-1 d per number; "
        "verdicts and the best readings by its test's p)."
    )
    if m["stopped"] == AT_PATIENCE:
        lines.append(
            f"- Stopped by the rule: the last {m['patience']} trials did not improve the front "
            f"(last improvement at trial {m['last_improved']}) and the importances moved by at "
            f"most {IMPORTANCE_TOL:g}."
        )
    else:
        last = m["last_improved"]
        lines.append(
            f"- Stopped at the budget of {m['budget']} trials; the front last improved at trial "
            f"{last} ({m['trials'] - 1 - last if last is not None else m['trials']} trials "
            "before the end), so the front may still move."
        )
    lines.append(f"- The front holds {len(res.front)} trial(s).")
    for table_name, d in res.best.groupby("table", sort=False) if len(res.best) else []:
        r = d.iloc[0]
        choice = ", ".join(f"{c}={r[c]}" for c in res.spec.choices if c in r) or "the defaults"
        pars = ", ".join(f"{c[6:]}={r[c]:.4g}" for c in d if c.startswith("param."))
        lines.append(
            f"- {table_name}: best trial {int(r.trial)} ({choice}{'; ' + pars if pars else ''}): "
            f"chi2 = {r.chi2:.3g} on {int(r.dof)} dof, p = {r.p:.3g}, {r.verdict}; it ranks "
            f"first in {r.p_rank1:.0%} of the bootstrap resamples among the {len(d)} best."
        )
    for obj, d in res.importances.groupby("objective", sort=False):
        top = ", ".join(
            f"{r.parameter} {r.importance:.2f} ± {r.sd:.2f}" for r in d.head(3).itertuples()
        )
        lines.append(
            f"- What matters for {obj} (fANOVA, mean ± sd over {m['importance_seeds']} evaluator "
            f"seeds): {top}."
        )
    if not len(t):
        lines.append("- No trial ran.")
    return lines


def search_figure(res: SearchResult) -> Any:
    """Left: the trials' objectives (the first two; or score by trial), the front marked;
    right: the importances per objective."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4))
    done = res.table[res.table.state == "complete"]
    if len(res.objectives) >= 2:
        x, y = (done[f"stat_{_slug(o)}"] / done[f"dof_{_slug(o)}"] for o in res.objectives[:2])
        ax.scatter(x, y, s=10, c="0.6", label="trials")
        f = done.on_front
        ax.scatter(x[f], y[f], s=20, c="C3", label="front")
        ax.set_xlabel(f"{res.objectives[0]} distance per number")
        ax.set_ylabel(f"{res.objectives[1]} distance per number")
        ax.set_xscale("log")
    else:
        ax.scatter(done.trial, done.distance, s=10, c="0.6", label="trials")
        ax.set_xlabel("trial")
        ax.set_ylabel("combined distance per number")
    ax.set_yscale("log")
    ax.legend()
    imp = res.importances
    if len(imp):
        piv = imp.pivot(index="parameter", columns="objective", values="importance").fillna(0)
        err = imp.pivot(index="parameter", columns="objective", values="sd").fillna(0)
        piv.plot.barh(ax=bx, xerr=err)
        bx.set_xlabel("fANOVA importance")
    fig.tight_layout()
    return fig
