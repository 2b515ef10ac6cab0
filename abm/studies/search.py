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
pruner keeps it, up to ``max_missions``; a trial the test calls consistent at a rung (its
combined p >= alpha) is never pruned there, whatever its rank. Multi-objective studies cannot report
intermediate values in Optuna 4, so their halving is ours (:func:`dominated_out`): a trial
is pruned at a rung when at least half the trials that reached it dominate it there (every
table's distance at most its, one below), unless some table's test cannot yet reject it.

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

import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from abm.core.atomic import write_atomic
from abm.core.errors import UsageError
from abm.core.lock import writing
from abm.core.validation import check_bool, check_choice, check_int, check_seed
from abm.studies.calibrate import check_ends, make_priors
from abm.studies.explore import (
    ALPHA,
    ExploreSpec,
    Target,
    _slug,
    load_spec,
)
from abm.studies.search_front import (
    _counted,
    _settled,
    _values,
    importances,
    improved_front,
    on_front,
)
from abm.studies.search_results import SearchResult, _results, _write, search_figure, summary_lines
from abm.studies.search_space import (
    AT_BUDGET,
    AT_PATIENCE,
    BEST,
    BEST_N,
    CONFIG,
    FIGURE,
    FRONT,
    IMPORTANCE_SEEDS,
    IMPORTANCE_TOL,
    IMPORTANCES,
    JOURNAL,
    NULL,
    OBJECTIVES,
    REPORT,
    SEARCH,
    STUDY,
    TRIALS,
    Space,
    _Missions,
    _plain,
    _qualname,
    _sampler,
    is_null,
    null_name,
    search_space,
    trial_seed,
)

__all__ = [
    "AT_BUDGET",
    "AT_PATIENCE",
    "BEST",
    "BEST_N",
    "CONFIG",
    "FIGURE",
    "FRONT",
    "IMPORTANCES",
    "IMPORTANCE_SEEDS",
    "IMPORTANCE_TOL",
    "JOURNAL",
    "NULL",
    "OBJECTIVES",
    "REPORT",
    "SEARCH",
    "STUDY",
    "TRIALS",
    "SearchResult",
    "Space",
    "counted_halving",
    "dominated_out",
    "importances",
    "improved_front",
    "is_null",
    "null_name",
    "on_front",
    "run_search",
    "search_figure",
    "search_space",
    "summary_lines",
    "trial_seed",
]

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
    retry_failed: bool = False,
) -> SearchResult:
    """Search the scenario's readings and ``params`` (``NAME=LOW:HIGH``) on Optuna; see the
    module's docstring. Resumable: the same call on the same ``out`` continues the study
    (``budget`` and ``patience`` may grow; the other settings must match ``search.json``).
    ``startup`` trials are drawn at random (seeded) before TPE models the space; the
    importances' spread is over ``importance_seeds`` fANOVA evaluator seeds. ``null`` adds
    the null choices (:func:`null_name`: the importances' noise reference; the readings, missions
    and scores are those of the same search without it). Failed missions are stored in their
    trial's folder and counted in ``result.summary`` by every later call (its ``ok`` False)
    until ``retry_failed=True`` runs every trial holding them again, its failed missions
    rerun, in the place of the old trial."""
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
    retry_failed = check_bool("retry_failed", retry_failed)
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
            if retry_failed:
                _requeue_failed(study, missions)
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
        result.summary = _with_stored_failures(missions, study)
        _write(result, figures)
    return result


def _is_rdb_url(url: str) -> bool:
    return isinstance(url, str) and url.split(":", 1)[0].split("+")[0] in {
        "postgresql", "mysql", "sqlite", "oracle", "mssql",
    }  # fmt: skip


def _check_config(out: Path, config: dict[str, Any]) -> None:
    """Refuse a folder holding another search (other settings) or another study."""
    from abm.studies.sweep.layout import STUDIES

    for name, kind in STUDIES.items():
        if kind != "search" and (out / name).is_file():
            raise UsageError(
                f"out {str(out)!r} holds {'an' if kind[0] in 'aeiou' else 'a'} {kind} study "
                f"({name}), not a search; give another folder"
            )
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
    import time

    from optuna.storages import RDBStorage

    for attempt in range(3):
        try:  # a server that does not answer, a driver not installed: one line
            return RDBStorage(storage)
        except Exception as exc:  # SQLAlchemy's and the drivers' errors
            first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
            if attempt < 2:  # two workers making its tables at once: "table studies already
                time.sleep(0.2 * (attempt + 1))  # exists", "UNIQUE constraint failed:
                continue  # alembic_version...": the loser opens it once they are made
            raise UsageError(f"storage {storage!r} cannot be opened: {first}") from None


def _open_study(out: Path, store: Any, names: list[str], min_missions: int) -> Any:
    """The folder's study (made on the first call). The journal's path is absolute: Optuna's
    lock is a symlink to it, which a relative path would leave dangling (its stale-lock
    check then spins forever). A lock left by a killed search is removed first: the folder's
    own lock (held here) makes this call the journal's only writer. A file that is not a
    journal (or is damaged inside) is refused in one line naming it."""
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    if store is None:
        path = (out / JOURNAL).resolve()
        stale = path.with_name(path.name + ".lock")  # JournalFileSymlinkLock's file
        if stale.is_symlink() or stale.exists():
            stale.unlink()
        try:
            store = JournalStorage(JournalFileBackend(str(path)))
        except (ValueError, KeyError, TypeError) as exc:  # json's errors, a record's keys
            first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
            raise UsageError(
                f"{str(path)!r} is not a readable search journal ({first}); give another folder"
            ) from None
    pruner = None
    if len(names) == 1:
        pruner = counted_halving(min_missions)
    return optuna.create_study(
        storage=store, study_name=STUDY, directions=["minimize"] * len(names),
        load_if_exists=True, pruner=pruner,
    )  # fmt: skip


def _requeue_failed(study: Any, missions: _Missions) -> None:
    """``retry_failed``: every counted finished trial with failed missions is set aside
    (``retried_<number>``) and its parameters enqueued first, in order; its missions' failed
    runs run again when the enqueued trial is evaluated (its seed in ``missions.retry``)."""
    for t in _counted(study):
        if t.state.is_finished() and t.user_attrs.get("stats", {}).get("failed"):
            study.set_user_attr(f"retried_{t.number}", True)
            study.enqueue_trial(t.params, user_attrs={"resumes": t.number})
            missions.retry.add(int(t.user_attrs["seed"]))


def _with_stored_failures(missions: _Missions, study: Any) -> Any:
    """This call's sweep summary, with the failed missions of the trials it did not evaluate
    (stored by earlier calls) counted as stored failures, the first of their errors named."""
    total = missions.total
    for t in _counted(study):
        stats = t.user_attrs.get("stats", {})
        if stats.get("failed") and t.user_attrs.get("seed") not in missions.seen:
            total.stored_failed += int(stats["failed"])
            total.first_error = total.first_error or stats.get("first_error")
    return total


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
    ``min_missions``) over the search's counted trials, guarded by the test: a trial whose
    combined p at the rung (its ``stats`` user attribute) is at least alpha, so the test
    cannot yet tell it from the paper, is kept whatever its rank (the halving's rung
    bookkeeping still counts it)."""
    import optuna

    class _Halving(optuna.pruners.SuccessiveHalvingPruner):
        def prune(self, study: Any, trial: Any) -> bool:
            pruned = super().prune(_CountedStudy(study), trial)
            return pruned and trial.user_attrs.get("stats", {}).get("p", 0.0) < ALPHA

    return _Halving(min_resource=min_missions, reduction_factor=2)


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
        # other workers' running trials count (a shared RDB study; the journal has none here)
        if len(finished) + sum(t.state == TrialState.RUNNING for t in counted) >= budget:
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
        rungs = _rungs(m0, m_max)
        state, res = TrialState.COMPLETE, {}
        for m in rungs:
            res = missions.evaluate(reading, values, tseed, m)
            trial.set_user_attr("stats", res)
            if res["unranked"] or (res["failed"] and not math.isfinite(res["score"])):
                state = TrialState.FAIL
                break
            if m == rungs[-1]:
                continue
            if len(names) == 1:
                trial.report(res["distance"], step=m)
                pruned = trial.should_prune()
            else:
                pruned = dominated_out(study, trial, res, names, m)
            if pruned:
                state = TrialState.PRUNED
                break
        if state == TrialState.COMPLETE:
            study.tell(trial, _values(res, names))
        else:
            study.tell(trial, state=state)


def dominated_out(study: Any, trial: Any, res: dict[str, Any], names: list[str], m: int) -> bool:
    """Successive halving of a multi-objective trial at its rung of ``m`` missions per
    condition (reduction factor 2, as :func:`counted_halving`'s): its objectives at the rung
    (``rung_<m>``, a user attribute) against those of every counted trial that reached the
    rung before it; it is promoted while fewer than ``max(1, n // 2)`` of them dominate it
    (``n`` the competitors, itself included: the first trial at a rung is always promoted,
    as Optuna's halving promotes the best of its first ones), and a trial that some table's
    test cannot yet reject at the rung (its p >= alpha) is never pruned, whatever its rank."""
    own, ps = _values(res, names), [res[f"p_{_slug(t)}"] for t in names]
    trial.set_user_attr(f"rung_{m}", own)
    trial.set_user_attr(f"rung_{m}_p", ps)
    if any(p >= ALPHA for p in ps):
        return False
    key = f"rung_{m}"
    others = [t.user_attrs[key] for t in _counted(study)
              if t.number != trial.number and key in t.user_attrs]  # fmt: skip
    beaten = sum(
        all(o <= v for o, v in zip(other, own, strict=True)) and other != own for other in others
    )
    return beaten >= max(1, (len(others) + 1) // 2)


def _rungs(m0: int, m_max: int) -> list[int]:
    """Missions per condition at each rung: m0, 2 m0, 4 m0, ... and m_max."""
    out = [m0]
    while out[-1] * 2 < m_max:
        out.append(out[-1] * 2)
    return out + ([m_max] if out[-1] != m_max else [])
