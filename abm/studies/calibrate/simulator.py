"""One particle: a reading and parameter values run as missions (:class:`Simulator`,
:func:`simulate`), its distance to the paper's numbers, our own noise from a pilot
(:func:`pilot_noise`) and the posterior predictive draws."""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from abm.core.columns import ColumnDerive
from abm.studies.calibrate import noise_model as cn
from abm.studies.calibrate.prior import _PILOT_KEY, _PPC_KEY, Prior, _one_reading_spec
from abm.studies.explore import ALPHA, ExploreSpec, Target, _slug, load_spec, score
from abm.studies.explore.statistic import _metric


def particle_seed(seed: int, model: int, values: Sequence[float]) -> np.random.SeedSequence:
    """The seeds of a particle's runs: from the root seed, the reading's index and the
    parameters' bits alone (the same particle gets the same runs in any process)."""
    words = np.asarray(values, dtype=np.float64).view(np.uint32).tolist()
    return np.random.SeedSequence(seed, spawn_key=(model, *words))


def simulate(
    spec: ExploreSpec,
    model_cls: type,
    reading: Mapping[str, Any],
    priors: Sequence[Prior],
    values: Sequence[float],
    targets: Sequence[Target],
    missions: int,
    seeds: np.random.SeedSequence,
    errors: list[str] | None = None,
    means_only: bool = False,
) -> dict[str, float]:
    """Run ``missions`` runs per condition at one particle and score them as the explorer
    does: ``score`` (chi2 / dof over the spec's combined tables, the distance), ``chi2``,
    ``dof``, ``p``, per table ``chi2_/dof_/p_<table>``, per target its mean and ``se_``,
    the parameter values (``param.<name>``) and ``failed`` (runs that raised; the first
    one's error line appended to ``errors`` when given). ``means_only``: per target its
    mean alone (the explorer's, the same bits: :func:`target_means`, or :func:`row_means`
    without a frame where the spec's ``derive`` allows), for the noise model, which scores
    the means itself; the explorer's score was about 3/4 of a room simulation's cost."""
    from abm.studies.sweep import Run, execute

    sub = _one_reading_spec(spec, reading, priors, values)
    pts, _ = sub.points()
    children = seeds.spawn(len(pts) * missions)
    rows = []
    for i, ss in enumerate(children):  # replications outermost, as score() expects
        seed = int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))
        row, _ = execute(model_cls, Run(i, i // len(pts), seed, pts[i % len(pts)]), sub.max_steps)
        rows.append(row)
    bad = [r for r in rows if r["status"] != "ok"]
    if bad and errors is not None:
        errors.append(str(bad[0]["error"]))
    stats: dict[str, float] = {
        f"param.{p.name}": float(v) for p, v in zip(priors, values, strict=True)
    }
    stats["failed"] = float(len(bad))
    if len(bad) == len(rows):
        stats.update(score=math.inf, chi2=math.inf, dof=0.0, p=0.0)
        stats.update({t.label: math.nan for t in targets})
        return stats
    if means_only and derives_on_rows(sub):
        stats.update(row_means(sub, rows, len(pts), targets))
        return stats
    runs = pd.DataFrame(rows)
    if means_only:
        stats.update(target_means(sub, runs, len(pts), targets))
        return stats
    row = score(sub, runs, len(pts), targets=targets).iloc[0]
    for key in ("score", "chi2", "dof", "p"):
        stats[key] = float(row[key])
    for table in dict.fromkeys(t.table for t in targets):
        slug = _slug(table)
        for key in ("chi2", "dof", "p"):
            stats[f"{key}_{slug}"] = float(row[f"{key}_{slug}"])
    for t in targets:
        stats[t.label] = float(row[t.label])
        stats[f"se_{t.label}"] = float(row[f"se_{t.label}"])
    if not math.isfinite(stats["score"]):
        stats["score"] = math.inf
    return stats


def target_means(
    spec: ExploreSpec, runs: pd.DataFrame, n_points: int, targets: Sequence[Target]
) -> dict[str, float]:
    """Per target its mean (``<label>``) and se (``se_<label>``) over the ok runs at its
    condition, as :func:`~abm.studies.explore.score` takes and gives them for a spec of
    one reading (the same runs in the same order, the same bits; with one reading there
    is no variance prior, so the se is the runs' sd / sqrt(n), 0 from one run); NaN where
    no run measures a target. The scores' keys come first as NaN, in score's order, for
    the noise model to fill (:func:`~abm.studies.calibrate.noise_model.noise_scores`), so
    a particle's statistics keep their layout. Run ``i`` is design point ``i % n_points``
    of ``spec`` (its points are its conditions)."""
    good = (runs.status == "ok").to_numpy()
    ok = runs if good.all() else runs[good]  # the same rows, without a copy when all ran
    if spec.derive is not None and len(ok):
        ok = spec.derive(ok)

    def values(metric: str) -> np.ndarray:
        col = ok[metric] if metric in ok else None
        if col is not None and col.dtype == np.float64:  # as it is (to_numeric: other kinds)
            return col.to_numpy(dtype=float)
        return _metric(ok, metric)

    return _means(spec, (ok.run_id % n_points).to_numpy(), targets, values)


def row_means(
    spec: ExploreSpec, rows: Sequence[Mapping[str, Any]], n_points: int, targets: Sequence[Target]
) -> dict[str, float]:
    """:func:`target_means` of ``pd.DataFrame(rows)`` without the frame, for a spec with no
    ``derive`` or a :class:`~abm.core.columns.ColumnDerive` (the same bits: a column of
    floats as it is, any other through pandas' ``to_numeric`` as the explorer reads it). A
    room particle's one mission costs about 1 ms; its frame and the end pattern derived on
    it cost 1.2 ms more."""
    ok = [r for r in rows if r["status"] == "ok"]
    cols = _RowColumns(ok)
    extra = dict(spec.derive.columns(cols)) if spec.derive is not None and ok else {}

    def values(metric: str) -> np.ndarray:
        if metric in extra:
            return _floats(extra[metric])
        return _floats(cols.values(metric))

    run_id = np.array([r["run_id"] for r in ok], dtype=np.int64)
    return _means(spec, run_id % n_points, targets, values)


def derives_on_rows(spec: ExploreSpec) -> bool:
    """Whether :func:`row_means` can score ``spec``'s particles (no frame-only ``derive``)."""
    return spec.derive is None or isinstance(spec.derive, ColumnDerive)


class _RowColumns(Mapping):
    """Runs' rows read as columns, as a frame of them reads (``cols[name]``: a numpy array,
    one value per run, None where a row lacks it; a name no row has: KeyError), each
    built on first use."""

    def __init__(self, rows: Sequence[Mapping[str, Any]]) -> None:
        self._rows = rows
        self._names = list(dict.fromkeys(k for r in rows for k in r))
        self._cache: dict[str, np.ndarray] = {}

    def values(self, name: str) -> list[Any]:
        return [r.get(name) for r in self._rows]

    def __getitem__(self, name: str) -> np.ndarray:
        if name not in self._names:
            raise KeyError(name)
        if name not in self._cache:
            values = self.values(name)
            floats = all(type(v) is float for v in values)
            self._cache[name] = np.array(values) if floats else pd.Series(values).to_numpy()
        return self._cache[name]

    def __iter__(self):
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)


def _floats(values: Any) -> np.ndarray:
    """A column's values as the explorer reads a frame's: floats as they are, anything else
    through ``pd.to_numeric(..., errors="coerce")`` (NaN where not a number)."""
    if isinstance(values, np.ndarray) and values.dtype == np.float64:
        return values
    if isinstance(values, list) and all(type(v) is float for v in values):
        return np.array(values, dtype=float)
    if isinstance(values, list) and all(type(v) is int and abs(v) < 2**53 for v in values):
        return np.array(values, dtype=float)  # exact, as an int64 column cast to float
    if isinstance(values, pd.Series) and values.dtype == np.float64:
        return values.to_numpy(dtype=float)
    return pd.to_numeric(pd.Series(values), errors="coerce").to_numpy(dtype=float)


def _means(
    spec: ExploreSpec,
    point: np.ndarray,
    targets: Sequence[Target],
    values: Callable[[str], np.ndarray],
) -> dict[str, float]:
    """:func:`target_means`' statistics from each ok run's design point and its metrics."""
    from abm.studies.explore.statistic import moderated_se

    _, index = spec.points()
    conditions = spec.conditions()
    cond_of = np.array([c for _, c in index])[point]
    out = dict.fromkeys(("score", "chi2", "dof", "p"), math.nan)
    for slug in map(_slug, dict.fromkeys(t.table for t in targets)):
        out.update(dict.fromkeys((f"{k}_{slug}" for k in ("chi2", "dof", "p")), math.nan))
    means, sd, n = (np.full(len(targets), math.nan), np.zeros(len(targets)),
                    np.zeros(len(targets)))  # fmt: skip
    for i, t in enumerate(targets):
        v = values(t.metric)[cond_of == conditions.index(dict(t.condition))]
        v = v[np.isfinite(v)]
        n[i] = len(v)
        if len(v):
            means[i] = float(v.mean())
        if len(v) > 1:
            sd[i] = float(v.std(ddof=1))
    zero = np.zeros(len(targets))
    se, _ = moderated_se(sd, n, zero, zero)
    for i, t in enumerate(targets):
        out[t.label], out[f"se_{t.label}"] = float(means[i]), float(se[i])
    return out


def synthetic_targets(
    spec: ExploreSpec,
    reading: Mapping[str, Any],
    priors: Sequence[Prior],
    values: Sequence[float],
    runs: int,
    seed: int,
) -> list[Target]:
    """A synthetic "paper" made by the model itself at a known reading and parameter point:
    every spec target's metric averaged over ``runs`` runs (seeds from ``seed``), its se
    the runs' sd / sqrt(runs). A number with no spread among the runs (a converged game,
    or ``runs=1``) takes the se its spec target declares (the paper's), as ``abm check``'s
    synthetic papers do: a zero or floored se would make it a hard constraint. For
    recovery tests."""
    from abm.core.scenarios import resolve_model

    model_cls = resolve_model(spec.scenario)
    ss = np.random.SeedSequence(seed, spawn_key=(_PPC_KEY - 1,))
    stats = simulate(spec, model_cls, reading, priors, values, spec.targets, runs, ss)
    se = {t.label: stats[f"se_{t.label}"] for t in spec.targets}
    return [
        Target(t.table, t.label, t.metric, stats[t.label],
               se[t.label] if se[t.label] > 0 else t.se, t.condition)
        for t in spec.targets
    ]  # fmt: skip


@dataclass
class Simulator:
    """A pyabc model: one reading of a scenario. Pickled to the workers, where it loads
    the scenario's spec once (by name, so no closure travels)."""

    scenario: str
    quick: bool
    index: int
    reading: dict[str, Any]
    priors: tuple[Prior, ...]
    targets: tuple[Target, ...]
    missions: int
    seed: int
    #: a spec given to run_calibrate directly (else the scenario's, loaded by name)
    spec: ExploreSpec | None = None
    #: the noise model (pooled pilot variance, kept targets): it sets the score
    noise: cn.Noise | None = None
    _cache: Any = field(default=None, repr=False, compare=False)

    def __getstate__(self) -> dict[str, Any]:
        return {**self.__dict__, "_cache": None}

    def _loaded(self) -> tuple[ExploreSpec, type]:
        if self._cache is None:
            if self.spec is not None:
                from abm.core.scenarios import resolve_model

                self._cache = (self.spec, resolve_model(self.spec.scenario))
            else:
                self._cache = loaded_spec(self.scenario, self.quick)
        return self._cache

    def _noise_scores_all(self) -> bool:
        """The noise model is set and scores every table of the targets (it overwrites
        every score the explorer would give, so only the means are needed)."""
        return self.noise is not None and {t.table for t in self.targets} <= set(self.noise.tables)

    def values(self, pars: Mapping[str, float]) -> list[float]:
        return [p.value(float(pars[f"p{i}"])) for i, p in enumerate(self.priors)]

    def __call__(self, pars: Mapping[str, float]) -> dict[str, float]:
        values = self.values(pars)
        return self.run(values, particle_seed(self.seed, self.index, values))

    def run(
        self,
        values: Sequence[float],
        seeds: np.random.SeedSequence,
        errors: list[str] | None = None,
    ) -> dict[str, float]:
        """One particle's statistics: :func:`simulate`'s, scored under the noise model
        (``score``, ``chi2``, ``p`` and per table; ``log_density``) when it is set."""
        spec, model_cls = self._loaded()
        stats = simulate(
            spec, model_cls, self.reading, self.priors, values, self.targets, self.missions,
            seeds, errors, means_only=self._noise_scores_all(),
        )  # fmt: skip
        if stats["failed"] and all(math.isnan(stats[t.label]) for t in self.targets):
            # every run raised: pyabc's kernel gives density 0 (rejected), not NaN weights
            stats.update({t.label: math.inf for t in self.targets})
        if self.noise is not None:
            stats.update(cn.noise_scores(stats, self.noise))
            stats["log_density"] = cn.log_density(stats, self.noise)
        return stats


_SPECS: dict[tuple[str, bool], tuple[ExploreSpec, type]] = {}


def loaded_spec(scenario: str, quick: bool) -> tuple[ExploreSpec, type]:
    """The scenario's spec and model class, loaded once per process (entry points are slow
    to scan)."""
    key = (scenario, quick)
    if key not in _SPECS:
        from abm.core.scenarios import resolve_model

        spec = load_spec(scenario, quick=quick)
        _SPECS[key] = (spec, resolve_model(spec.scenario))
    return _SPECS[key]


def distance(x: Mapping[str, float], x0: Mapping[str, float]) -> float:
    """The explorer's combined reduced chi-square of a particle (the paper is x0)."""
    return float(x["score"])


def _predictive_draws(posterior: pd.DataFrame, priors, n: int, seed: int):
    """``n`` particles drawn by weight from the posterior (seeded): (model, values)."""
    if not len(posterior) or n == 0:
        return []
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(_PPC_KEY,)))
    picks = rng.choice(len(posterior), size=n, p=posterior.weight.to_numpy())
    return [
        (int(posterior.reading.iloc[j]), [float(posterior[p.name].iloc[j]) for p in priors])
        for j in picks
    ]


def _predict(models: Sequence[Simulator], ids: Sequence[int], job) -> dict[str, float]:
    """One posterior predictive simulation (in a worker): a draw's reading and values."""
    reading_id, values, seeds = job
    return models[ids.index(reading_id)].run(values, seeds)


def _pilot(runs: int, job) -> tuple[dict[str, float], list[str]]:
    """The pilot of one reading (in a worker): ``runs`` missions at the prior's centre, and
    the first failed run's error line (if one failed)."""
    model, values, seeds = job
    spec, model_cls = model._loaded()
    errors: list[str] = []
    stats = simulate(spec, model_cls, model.reading, model.priors, values, model.targets, runs,
                     seeds, errors)  # fmt: skip
    return stats, errors


class PilotFailed(RuntimeError):
    """Runs of the pilot raised (a model that fails at the prior's centre or quartiles):
    nothing is calibrated, and the message names the first error."""


def failed_runs(records: Sequence[Mapping[str, Any]]) -> int:
    """The runs that raised in the particles of a sampler's rounds (``failed`` of each
    particle's statistics, :func:`simulate`)."""
    return sum(int(p.sum_stat.get("failed", 0)) for rec in records for p in rec["particles"])


def first_failure(models: Sequence[Simulator], records: Sequence[Mapping[str, Any]]) -> str:
    """The error line of the first failed run of the first particle with one: that particle
    simulated again here (its seeds are a function of its values: the same failure)."""
    for rec in records:
        for p in rec["particles"]:
            if p.sum_stat.get("failed", 0):
                model = models[p.m]
                values = model.values(p.parameter)
                errors: list[str] = []
                model.run(values, particle_seed(model.seed, model.index, values), errors)
                return errors[0] if errors else "it did not fail again"
    return ""


def pilot_noise(
    models: Sequence[Simulator], kept: Sequence[Target], runs: int, seed: int, mapper=map
) -> cn.Noise:
    """Our own noise from a pilot of ``runs`` missions per reading at the prior's quartiles
    and centre (seeds ``SeedSequence(seed, spawn_key=(_PILOT_KEY, k, q))`` for reading k at
    point q), pooled over points and readings (:mod:`~abm.studies.calibrate.noise_model`).
    :class:`PilotFailed` when any of its runs raised (the first one's error named)."""
    priors = models[0].priors
    where = [[p.value(p.bounds[0] + f * (p.bounds[1] - p.bounds[0])) for p in priors]
             for f in (0.25, 0.5, 0.75)]  # fmt: skip
    jobs = [(m, values, np.random.SeedSequence(seed, spawn_key=(_PILOT_KEY, m.index, q)))
            for m in models for q, values in enumerate(where)]  # fmt: skip
    done = list(mapper(functools.partial(_pilot, runs), jobs))
    pilots = [stats for stats, _ in done]
    failed = sum(int(stats["failed"]) for stats in pilots)
    if failed:
        first = next(errors[0] for _, errors in done if errors)
        raise PilotFailed(
            f"{failed} of the pilot's runs failed (first: {first}); nothing was calibrated"
        )
    return cn.make_noise(kept, pilots, runs, models[0].missions)


def predictive_table(
    targets: Sequence[Target], predicted: Sequence[dict], source: str = "paper"
) -> pd.DataFrame:
    """Per target: its ``source`` ("paper", or a targets file's name), its value
    (``target``) and se beside the means simulated at posterior draws (mean, sd, q05, q95 over
    draws), and per table the fraction of draws consistent with it."""
    rows = []
    for t in targets:
        v = np.array([d.get(t.label, math.nan) for d in predicted], dtype=float)
        v = v[np.isfinite(v)]
        p = np.array([d.get(f"p_{_slug(t.table)}", 0.0) for d in predicted], dtype=float)
        rows.append({
            "table": t.table, "name": t.label, "source": source, "target": t.paper,
            "se": t.se,
            "mean": float(v.mean()) if len(v) else math.nan,
            "sd": float(v.std(ddof=1)) if len(v) > 1 else math.nan,
            "q05": float(np.quantile(v, 0.05)) if len(v) else math.nan,
            "q95": float(np.quantile(v, 0.95)) if len(v) else math.nan,
            "draws": len(v),
            "table_consistent": float(np.mean(p >= ALPHA)) if len(p) else math.nan,
        })  # fmt: skip
    return pd.DataFrame(rows)
