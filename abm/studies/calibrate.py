"""Which region of a scenario's loose numeric parameters reproduces the paper's tables:
approximate Bayesian computation by sequential Monte Carlo (pyabc's ABCSMC), readings as
competing models.

A calibration is over the scenario's reading space (its :class:`abm.studies.explore.ExploreSpec`,
found by :func:`abm.studies.explore.load_spec`): each reading given is one pyabc model (so the
output has posterior model probabilities: which reading the tables favour), each
``--param name=low:high`` one parameter with a uniform prior on [low, high], or a
log-uniform one for a scale parameter given with ``--log`` (sampled uniformly in log10).

**Distance = the explorer's score.** A particle (reading, parameters) runs ``missions``
runs at every condition of the targets and is scored exactly as ``abm explore`` scores a
reading (:func:`abm.studies.explore.score`: implausibility with both variances, a chi-square per
table): its distance is the combined reduced chi-square ``chi2 / dof`` (about 1 for a
reading that could have produced the numbers), so calibrate and explore agree on
"reproduces". The summary statistics kept per particle are the explorer's: every target's
mean and our se, every table's chi2 and p.

**Seeds.** pyabc's samplers reseed numpy from the operating system in every worker, so
its own randomness is not reproducible. :class:`SeededSampler` (pyabc's MappingSampler
over any ``concurrent.futures`` executor: the project's process pool or a dask cluster)
gives job ``j`` of generation ``t`` the seed ``SeedSequence(seed, spawn_key=(t + 1, j))``
for pyabc's proposals, and every simulation draws its runs' seeds from its particle
alone (the reading's index and the parameters' bits), never from global state. The result
does not depend on the number of workers or on timing; a killed run resumes from pyabc's
History (``DIR/abc.db``, written after every generation) and ends with the posterior an
uninterrupted run gives.

**What a posterior from ABC does and does not prove.** It says which parameter values
(and readings), inside the prior's ranges, give simulated tables within ``epsilon`` of the
paper's, weighted by how often. It is conditional on the model, the ranges, the
summaries and the threshold: mass piled at a range's edge says the range is too narrow,
not where the truth is; an epsilon that stays well above 1 says no region inside the
ranges reproduces the tables; a reading's posterior probability compares only the
readings given, and is reliable only as far as the populations are large enough to not
lose a reading by chance.
"""

from __future__ import annotations

import functools
import json
import math
import random
import shutil
import sys
import textwrap
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from abm.core.atomic import write_atomic
from abm.core.errors import UsageError, model_cause, refused
from abm.core.lock import writing
from abm.core.model import build_model
from abm.core.validation import check_int, check_number
from abm.studies import calibrate_noise as cn
from abm.studies.explore import ALPHA, ExploreSpec, ReadingSpace, Target, _slug, load_spec, score
from abm.studies.sensitivity import Factor, parse_factor, points, typed_factors

DB = "abc.db"
CONFIG = "calibrate.json"
POSTERIOR = "posterior.csv"
SUMMARY = "summary.csv"
GENERATIONS = "generations.csv"
NOISE = "noise.json"
PREDICTIVE = "predictive.csv"
SIMULATIONS = "simulations"
DENSITY_FIGURE = "posterior.png"
PREDICTIVE_FIGURE = "predictive.png"
#: spawn key of the posterior predictive draws (generations use t + 1 >= 0)
_PPC_KEY = 2**31 - 1
#: spawn key of the pilot that estimates our own noise (synthetic targets use _PPC_KEY - 1)
_PILOT_KEY = _PPC_KEY - 2
#: a job (one accepted particle) gives up after this many simulations
MAX_TRIES = 10_000
#: a posterior median within this fraction of its range from an end "piles at the edge"
EDGE = 0.1
#: the last generation "still moved" when a median moved by more than this fraction of
#: its 90 % interval, or a reading's probability by more than this
MOVED = 0.1


# --------------------------------------------------------------------------- priors


@dataclass(frozen=True)
class Prior:
    """One calibrated parameter: uniform on [low, high], or log-uniform (``log``: uniform in
    log10) for a scale parameter. A dotted name sets a field of a dict parameter."""

    factor: Factor
    log: bool = False

    @property
    def name(self) -> str:
        return self.factor.name

    @property
    def bounds(self) -> tuple[float, float]:
        """The range pyabc samples (log10 of the parameter's for a log prior)."""
        lo, hi = self.factor.low, self.factor.high
        return (math.log10(lo), math.log10(hi)) if self.log else (lo, hi)

    def value(self, u: float) -> float | int:
        """The parameter value for pyabc's coordinate ``u``."""
        return self.factor.value(10.0**u if self.log else u)

    def coordinate(self, value: float) -> float:
        return math.log10(value) if self.log else float(value)

    def describe(self) -> str:
        f = self.factor
        kind = "log-uniform (uniform in log10)" if self.log else "uniform"
        return f"{kind} on [{f.low:g}, {f.high:g}]"


def make_priors(model_cls: type, params: Sequence[str], log: Sequence[str] = ()) -> list[Prior]:
    """Priors from ``name=low:high`` texts, checked against the model (names, ranges, both
    ends accepted by its constructor) before any simulation; ``log`` names log-uniform ones."""
    if not params:
        raise UsageError("give at least one --param name=low:high to calibrate")
    factors = typed_factors(model_cls, [parse_factor(p) for p in params])
    names = [f.name for f in factors]
    if len(set(names)) != len(names):
        raise UsageError(f"--param: each parameter may be given once; got {names}")
    for name in log:
        if list(log).count(name) > 1:
            raise UsageError(f"--log {name}: given {list(log).count(name)} times; give it once")
        if name not in names:
            raise UsageError(f"--log {name}: not one of the --param names {names}")
    priors = []
    for f in factors:
        if f.name in log and f.low <= 0:
            raise UsageError(
                f"--log {f.name}: a log-uniform prior needs low > 0; got {f.low:g}:{f.high:g}"
            )
        priors.append(Prior(f, f.name in log))
    return priors


def check_ends(
    spec: ExploreSpec, model_cls: type, priors: Sequence[Prior], readings: Sequence[dict]
) -> None:
    """Build (not run) the model at both ends of every range, so that a value the model
    refuses is one line before any simulation."""
    for prior in priors:
        for end in (prior.factor.low, prior.factor.high):
            values = [p.factor.value(end if p is prior else p.factor.low) for p in priors]
            for reading in readings:
                for point in _points(spec, reading, priors, values):
                    try:
                        build_model(model_cls, point, 0)
                    except Exception as exc:
                        if not refused(exc):
                            raise
                        raise UsageError(
                            f"--param {prior.name}={prior.factor.low:g}:{prior.factor.high:g}: "
                            f"the model refuses {prior.name}={end:g} ({model_cause(exc)})"
                        ) from None


# --------------------------------------------------------------------------- readings


def reading_space(spec: ExploreSpec, priors: Sequence[Prior]) -> Sequence[dict[str, Any]]:
    """The spec's readings without the choices a prior calibrates (``eta`` of zero-sum,
    ``reading.shielding`` of tracking): those are set by the prior instead."""
    calibrated = {p.name for p in priors} | {p.name.partition(".")[2] for p in priors}
    if not calibrated & set(spec.choices):
        return ReadingSpace(spec)  # (a space of millions is indexed, not listed)
    rest = {k: v for k, v in spec.choices.items() if k not in calibrated}
    sub = ExploreSpec(spec.scenario, rest, spec.to_params, spec.targets)
    return ReadingSpace(sub)


def reading_label(reading: Mapping[str, Any]) -> str:
    return ", ".join(f"{k}={v}" for k, v in reading.items()) or "the model's defaults"


def choose_readings(spec: ExploreSpec, space: list[dict], text: str | None) -> list[int]:
    """Indices into ``space`` from ``--readings``: None (the first reading), ``all`` or
    comma-separated indices (as ``abm explore``'s ``reading`` column numbers them)."""
    if text is None:
        return [0]
    if text.strip() == "all":
        return list(range(len(space)))
    out = []
    for part in text.split(","):
        try:
            i = int(part)
        except ValueError:
            i = -1
        if not 0 <= i < len(space):
            shown = "; ".join(f"{j} = {reading_label(r)}" for j, r in enumerate(space[:4]))
            raise UsageError(
                f"--readings: {part.strip()!r} is not a reading index; {spec.scenario} has "
                f"{len(space)} readings, 0-{len(space) - 1} ({shown}"
                f"{'; ...' if len(space) > 4 else ''}) or 'all'"
            )
        if i in out:
            raise UsageError(f"--readings: reading {i} given twice")
        out.append(i)
    return out


# --------------------------------------------------------------------------- one particle


def _to_params(spec: ExploreSpec, priors: Sequence[Prior], values: Sequence[float], reading):
    params = spec.to_params(dict(reading))
    return points([p.factor for p in priors], np.array([values], dtype=float), params)[0]


def _one_reading_spec(
    spec: ExploreSpec, reading: Mapping[str, Any], priors: Sequence[Prior], values: Sequence[float]
) -> ExploreSpec:
    """The spec of one reading at one parameter point (its points are the conditions)."""
    return ExploreSpec(
        scenario=spec.scenario,
        choices={k: [v] for k, v in reading.items()},
        to_params=functools.partial(_to_params, spec, tuple(priors), tuple(values)),
        targets=spec.targets,
        fixed=spec.fixed,
        max_steps=spec.max_steps,
        derive=spec.derive,
        combined=spec.combined,
    )


def _points(spec, reading, priors, values) -> list[dict[str, Any]]:
    return _one_reading_spec(spec, reading, priors, values).points()[0]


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
) -> dict[str, float]:
    """Run ``missions`` runs per condition at one particle and score them as the explorer
    does: ``score`` (chi2 / dof over the spec's combined tables, the distance), ``chi2``,
    ``dof``, ``p``, per table ``chi2_/dof_/p_<table>``, per target its mean and ``se_``,
    the parameter values (``param.<name>``) and ``failed`` (runs that raised; the first
    one's error line appended to ``errors`` when given)."""
    from abm.studies.sweep import Run, execute

    sub = _one_reading_spec(spec, reading, priors, values)
    pts, _ = sub.points()
    children = seeds.spawn(len(pts) * missions)
    rows = []
    for i, ss in enumerate(children):  # replications outermost, as score() expects
        seed = int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))
        row, _ = execute(model_cls, Run(i, i // len(pts), seed, pts[i % len(pts)]), sub.max_steps)
        rows.append(row)
    runs = pd.DataFrame(rows)
    failed = int((runs.status != "ok").sum())
    if failed and errors is not None:
        errors.append(str(runs.error[runs.status != "ok"].iloc[0]))
    stats: dict[str, float] = {
        f"param.{p.name}": float(v) for p, v in zip(priors, values, strict=True)
    }
    stats["failed"] = float(failed)
    if failed == len(runs):
        stats.update(score=math.inf, chi2=math.inf, dof=0.0, p=0.0)
        stats.update({t.label: math.nan for t in targets})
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
            seeds, errors,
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


# --------------------------------------------------------------------------- the sampler


def _make_sampler(executor: Any, seed: int, progress: bool, out: Path):
    from pyabc.sampler import MappingSampler

    class SeededSampler(MappingSampler):
        """pyabc's MappingSampler with seeded jobs: job ``j`` of generation ``t`` seeds
        numpy and random from ``SeedSequence(seed, spawn_key=(t + 1, j))`` (pyabc's own
        samplers reseed from the operating system), keeps every simulation it makes (for
        ``abm discover``) and gives up a job after :data:`MAX_TRIES` simulations or the
        remaining budget (the generation is then incomplete and pyabc stops). Each
        round's simulations are written to ``out/simulations/`` as soon as it is sampled."""

        def __init__(self) -> None:
            super().__init__(map_=executor.map if executor is not None else map)
            self.seed = seed
            self.progress = progress
            self.records: list[dict[str, Any]] = []
            self.exhausted = False
            self.sample_factory.record_rejected(True)

        def sample_until_n_accepted(
            self, n, simulate_one, t, *, max_eval=np.inf, all_accepted=False, ana_vars=None
        ):
            start = time.perf_counter()
            cap = MAX_TRIES if not math.isfinite(max_eval) else max(1, min(MAX_TRIES, max_eval))
            jobs = [((t + 1, j), int(cap)) for j in range(n)]
            fn = functools.partial(_job, self.pickle(simulate_one), self.seed)
            results = list(self.map_(fn, jobs))
            sample = self._create_empty_sample()
            evals, ok = 0, True
            for part, count, accepted in results:
                sample += part
                evals += count
                ok = ok and accepted
            self.nr_evaluations_ = evals
            self.exhausted = not ok
            sample.ok = ok
            seconds = time.perf_counter() - start
            record = {"t": t, "particles": sample.all_particles, "seconds": seconds,
                      "simulations": evals}  # fmt: skip
            _store_generation(out, record)
            self.records.append(record)
            if self.progress:
                what = "prior sample (epsilon)" if t < 0 else f"generation {t}"
                eps = ""
                if t >= 0 and ana_vars is not None:
                    try:
                        eps = f", epsilon {ana_vars.eps(t):.3g}"
                    except (KeyError, TypeError, AttributeError):
                        eps = ""
                print(
                    f"abm calibrate: {what}: {sample.n_accepted} accepted of {evals} "
                    f"simulations{eps} ({seconds:.1f} s)",
                    file=sys.stderr,
                    flush=True,
                )
            return sample

    return SeededSampler()


def _job(simulate_one: bytes, seed: int, job: tuple[tuple[int, int], int]):
    """One job of :class:`SeededSampler` (in a worker): seed numpy and random from
    ``SeedSequence(seed, spawn_key=key)``, simulate until one particle is accepted or
    ``cap`` simulations; returns (sample, simulations, accepted)."""
    import cloudpickle

    key, cap = job
    simulate_one = cloudpickle.loads(simulate_one)
    ss = np.random.SeedSequence(seed, spawn_key=key)
    np.random.seed(ss.generate_state(4))  # noqa: NPY002 (pyabc draws from the global state)
    random.seed(int(ss.generate_state(1, np.uint64)[0]))
    from pyabc.population import Sample

    sample = Sample(record_rejected=True)
    for n in range(1, cap + 1):
        particle = simulate_one()
        sample.append(particle)
        if particle.accepted:
            return sample, n, True
    return sample, cap, False


# --------------------------------------------------------------------------- the run


@dataclass
class CalibrationResult:
    out: Path
    scenario: str
    priors: list[Prior]
    readings: list[dict[str, Any]]
    #: indices of the readings in the scenario's reading space
    reading_ids: list[int]
    posterior: pd.DataFrame
    summary: pd.DataFrame
    generations: pd.DataFrame
    predictive: pd.DataFrame
    stopped_by: list[str]
    still_moving: bool
    targets: list[Target]
    #: this call's sampling rounds: (generation, -1 the prior sample), simulations, seconds
    timings: list[tuple[int, int, float]] = field(default_factory=list)
    #: where the targets come from: "paper" (the spec's own), or a targets file's name
    source: str = "paper"
    #: the posterior predictive check (None without predictive draws)
    check: cn.PredictiveCheck | None = None
    #: "stochastic" (epsilon is the temperature) or "distance"
    acceptor: str = "stochastic"
    #: this call's runs that raised in the particles' simulations, and the first's error
    failed: int = 0
    first_error: str = ""

    @property
    def settled(self) -> bool:
        """The last generations agree and the posterior predictive check agrees."""
        return not self.still_moving and self.check is not None and self.check.passed

    def settled_sentence(self) -> str:
        """The verdict: "settled", or "not settled: ..." with the reason."""
        if self.check is None:
            return "not settled: no predictive check (no predictive draws)"
        if not self.check.passed:
            return self.check.sentence()
        if self.still_moving:
            return "not settled: the last generation still moved the posterior"
        return f"settled ({self.check.sentence()})"

    @property
    def probabilities(self) -> dict[int, float]:
        """Posterior probability of each reading (its index in the reading space)."""
        rows = self.summary[self.summary.kind == "reading"]
        return {int(r.reading): float(r.mean) for r in rows.itertuples()}

    def interval(self, name: str, reading: int | None = None) -> tuple[float, float]:
        """The 90 % posterior interval (q05, q95) of a parameter (of one reading, default
        the most probable)."""
        if reading is None:
            reading = max(self.probabilities, key=self.probabilities.get)
        rows = self.summary[
            (self.summary.kind == "parameter")
            & (self.summary.name == name)
            & (self.summary.reading == reading)
        ]
        if rows.empty:
            raise KeyError(f"no posterior for {name} under reading {reading}")
        return float(rows.q05.iloc[0]), float(rows.q95.iloc[0])

    @property
    def final_epsilon(self) -> float:
        return float(self.generations.epsilon.iloc[-1]) if len(self.generations) else math.inf


def run_calibrate(
    scenario: str,
    out: str | Path,
    params: Sequence[str],
    *,
    log: Sequence[str] = (),
    readings: str | None = None,
    targets: Sequence[Target] | None = None,
    quick: bool = False,
    missions: int = 3,
    population: int = 50,
    generations: int = 8,
    min_eps: float = 1.0,
    max_sims: int | None = None,
    seed: int = 0,
    engine: str = "processes",
    workers: int | None = None,
    address: str | None = None,
    progress: bool = True,
    overwrite: bool = False,
    predictive_draws: int = 20,
    spec: ExploreSpec | None = None,
    figures: bool = True,
    source: str | None = None,
    acceptor: str = "stochastic",
    pilot: int = 20,
) -> CalibrationResult:
    """ABC-SMC of ``params`` (``name=low:high``) under the chosen readings; resumable.

    Stopping rule: the first of ``min_eps`` (the last generation's epsilon at or below it),
    ``max_sims`` (simulations over all generations) and ``generations``. Everything is
    checked before any simulation. Writes ``out/abc.db`` (pyabc's History), ``out/
    calibrate.json`` (the settings a resume must match), ``out/simulations/`` (every
    simulation: parameters, reading, score, per-table p), and the outputs named in the
    module's constants (the figures only with ``figures``: the quick report, which does not
    show them, draws none). ``source`` names where ``targets`` come from (a targets file's
    name; default "targets", or "paper" for the spec's own): ``predictive.csv``'s ``source``
    column and the predictive figure say it.

    ``acceptor``: ``"stochastic"`` (pyabc's StochasticAcceptor, IndependentNormalKernel and
    Temperature: exact inference under the paper's Gaussian noise; it stops when the
    temperature reaches 1, ``min_eps`` unused) or ``"distance"`` (chi2 / dof under the same
    noise model, MedianEpsilon down to ``min_eps``). ``pilot`` missions per reading at the
    prior's centre estimate our own noise (:mod:`abm.studies.calibrate_noise`). The summary's
    ``settled`` row says whether the posterior predictive check agrees.
    """
    import pyabc

    from abm.core.scenarios import resolve_model
    from abm.studies.sweep.executors import open_executor

    given = spec
    spec = spec or load_spec(scenario, quick=quick)
    model_cls = resolve_model(spec.scenario)
    priors = make_priors(model_cls, params, log)
    space = reading_space(spec, priors)
    ids = choose_readings(spec, space, readings)
    chosen = [space[i] for i in ids]
    source = "paper" if targets is None else str(source or "targets")
    targets = list(spec.targets if targets is None else targets)
    missions = check_int("missions", missions, low=1, high=1000)
    population = check_int("population", population, low=2, high=100_000)
    generations = check_int("generations", generations, low=1, high=1000)
    min_eps = check_number("min_eps", min_eps, low=0.0)
    if max_sims is not None:
        max_sims = check_int("max_sims", max_sims, low=1, high=10**9)
    predictive_draws = check_int("predictive_draws", predictive_draws, low=0, high=10_000)
    pilot = check_int("pilot", pilot, low=2, high=10_000)
    if acceptor not in cn.ACCEPTORS:
        raise UsageError(f"acceptor: must be one of {list(cn.ACCEPTORS)}; got {acceptor!r}")
    kept = cn.kept_targets(spec, targets)
    if not kept:
        raise UsageError("targets: every target is declared dependent; none is left to score")
    stochastic = acceptor == "stochastic"
    if stochastic:
        min_eps = 1.0  # the temperature: 1 is exact inference
    check_ends(spec, model_cls, priors, chosen)
    out = Path(out)
    config = {
        "scenario": scenario,
        "quick": quick,
        "params": [[p.name, p.factor.low, p.factor.high, p.log] for p in priors],
        "readings": [[i, reading_label(r)] for i, r in zip(ids, chosen, strict=True)],
        "targets": [[t.table, t.label, t.paper, t.se] for t in targets],
        "missions": missions,
        "population": population,
        "seed": seed,
        "acceptor": acceptor,
        "pilot": pilot,
    }
    _check_config(out, config, overwrite, clear=False)  # refused before anything is made
    models = [
        Simulator(scenario, quick, k, dict(r), tuple(priors), tuple(targets), missions, seed, given)
        for k, r in enumerate(chosen)
    ]
    prior = pyabc.Distribution(
        **{
            f"p{i}": pyabc.RV("uniform", p.bounds[0], p.bounds[1] - p.bounds[0])
            for i, p in enumerate(priors)
        }
    )
    _quiet_pyabc()
    url = f"sqlite:///{out / DB}"
    with open_executor(engine, workers=workers, address=address, model_ref=None) as (
        executor,
        _slots,
    ):
        # the engine is up: the run starts; one writer at a time (abc.db is not shared)
        with writing(out, "calibration"):
            _check_config(out, config, overwrite, clear=True)  # as it is now, under the lock
            write_atomic(
                out / CONFIG, lambda tmp: Path(tmp).write_text(json.dumps(config, indent=1))
            )
            mapper = executor.map if engine != "serial" else map
            noise = pilot_noise(models, kept, pilot, seed, mapper)
            write_atomic(
                out / NOISE,
                lambda tmp: Path(tmp).write_text(
                    json.dumps({"acceptor": acceptor, "pilot": pilot, **noise.as_json()}, indent=1)
                ),
            )
            for m in models:
                m.noise = noise
            sampler = _make_sampler(executor if engine != "serial" else None, seed, progress, out)
            if stochastic:
                kw = {"acceptor": cn.acceptor(), "eps": cn.temperature(generations)}
                dist, x0 = cn.kernel(noise), dict(zip(noise.labels, noise.paper, strict=True))
            else:
                kw, dist, x0 = {"eps": pyabc.MedianEpsilon()}, distance, {"score": 0.0}
            abc = pyabc.ABCSMC(
                models, [prior] * len(models), dist, population_size=population,
                sampler=sampler, **kw,
            )  # fmt: skip
            done, history = _open_history(abc, url, x0)
            if stochastic and done:
                kw["eps"].restore(history)
            if not _finished(history, done, generations, min_eps, max_sims):
                abc.run(
                    minimum_epsilon=min_eps,
                    max_nr_populations=generations - done,
                    max_total_nr_simulations=math.inf if max_sims is None else max_sims,
                )
            history = abc.history
            result = _results(
                out, scenario, priors, ids, chosen, targets, history, generations, min_eps,
                max_sims, sampler.exhausted, stochastic,
            )  # fmt: skip
            result.timings = [(r["t"], r["simulations"], r["seconds"]) for r in sampler.records]
            result.failed = failed_runs(sampler.records)
            if result.failed:
                result.first_error = first_failure(models, sampler.records)
            result.source = source
            draws = _predictive_draws(result.posterior, priors, predictive_draws, seed)
            fn = functools.partial(_predict, models, ids)
            jobs = [(m, values, np.random.SeedSequence(seed, spawn_key=(_PPC_KEY, i)))
                    for i, (m, values) in enumerate(draws)]  # fmt: skip
            predicted = list(mapper(fn, jobs))
            result.predictive = predictive_table(targets, predicted, source)
            ours = dict(zip(noise.labels, np.asarray(noise.var_one) / missions, strict=True))
            result.predictive["noise_var"] = [ours.get(t.label, math.nan) for t in targets]
            write_atomic(out / PREDICTIVE, lambda tmp: result.predictive.to_csv(tmp, index=False))
            result.check = cn.predictive_check(result.predictive, noise.labels)
            _add_check(out, result)
            if figures:
                _figures(result)
    return result


def _quiet_pyabc() -> None:
    import logging

    for name in ("ABC", "pyabc", "Sampler", "History", "Epsilon", "Distance", "Acceptor"):
        logging.getLogger(name).setLevel(logging.WARNING)


def _check_config(out: Path, config: dict[str, Any], overwrite: bool, *, clear: bool) -> None:
    """Refuse a folder holding a calibration with other settings (unless ``overwrite``;
    then, with ``clear``, remove its files)."""
    path = out / CONFIG
    if not path.exists() and not (out / DB).exists():
        return
    old = None
    try:
        old = json.loads(path.read_text())
    except (OSError, ValueError):
        old = None
    if old == json.loads(json.dumps(config)):
        return
    if not overwrite:
        differ = sorted(k for k in config if old is None or old.get(k) != config[k])
        raise UsageError(
            f"out {str(out)!r} holds a calibration with other settings ({', '.join(differ)} "
            "differ); give the same ones to resume it, --overwrite to replace it, or another "
            "folder"
        )
    if not clear:
        return
    for name in (DB, CONFIG, POSTERIOR, SUMMARY, GENERATIONS, PREDICTIVE):
        (out / name).unlink(missing_ok=True)
    shutil.rmtree(out / SIMULATIONS, ignore_errors=True)


def _open_history(abc: Any, url: str, x0: dict[str, float]) -> tuple[int, Any]:
    """Load the stored run (resume) or start a new one; the number of generations done."""
    import pyabc

    path = Path(url.removeprefix("sqlite:///"))
    if path.exists():
        history = pyabc.History(url)
        if len(history.all_runs()) >= 1:
            abc.load(url, 1)
            return history.max_t + 1, history
        path.unlink()
    abc.new(url, x0)
    return 0, abc.history


def _finished(history, done: int, generations: int, min_eps: float, max_sims) -> bool:
    if done == 0:
        return False
    if done >= generations:
        return True
    pops = history.get_all_populations()
    last = pops[pops.t >= 0].iloc[-1]
    if float(last.epsilon) <= min_eps:
        return True
    return max_sims is not None and history.total_nr_simulations >= max_sims


def _store_generation(out: Path, rec: dict[str, Any]) -> None:
    """One sampling round's simulations, written as soon as it is sampled
    (``simulations/t<t>.csv``, ``prior.csv`` for the sample that sets the first epsilon):
    reading (model index), accepted, distance and the summary statistics. A round a kill
    interrupts before pyabc stores it is sampled again on resume with the same seeds, so its
    file is written again with the same rows; the folder holds every round of every call."""
    folder = out / SIMULATIONS
    folder.mkdir(exist_ok=True)
    rows = []
    for p in rec["particles"]:
        stats = {k: v for k, v in p.sum_stat.items() if np.ndim(v) == 0}
        rows.append({"model": p.m, "accepted": bool(p.accepted), "distance": p.distance,
                     **stats})  # fmt: skip
    df = pd.DataFrame(rows)
    name = "prior" if rec["t"] < 0 else f"t{rec['t']:03d}"
    write_atomic(folder / f"{name}.csv", lambda tmp: df.to_csv(tmp, index=False))


# --------------------------------------------------------------------------- outputs


def _results(
    out, scenario, priors, ids, chosen, targets, history, generations, min_eps, max_sims,
    exhausted, stochastic=False,
) -> CalibrationResult:  # fmt: skip
    from pyabc.weighted_statistics import weighted_quantile

    pops = history.get_all_populations()
    pops = pops[pops.t >= 0].reset_index(drop=True)
    gen_rows = []
    for rec in pops.itertuples():
        probs = history.get_model_probabilities(int(rec.t))
        row = {
            "generation": int(rec.t),
            "epsilon": float(rec.epsilon),
            "simulations": int(rec.samples),
            "accepted": int(rec.particles),
            "acceptance_rate": int(rec.particles) / max(int(rec.samples), 1),
        }
        for k, i in enumerate(ids):
            row[f"p_reading_{i}"] = float(probs.loc[k, "p"]) if k in probs.index else 0.0
        gen_rows.append(row)
    gens = pd.DataFrame(gen_rows)
    posterior = pd.DataFrame()
    if len(pops):
        population = history.get_population(t=int(pops.t.iloc[-1]))
        rows = []
        for p in population.particles:
            r = {"reading": ids[p.m], "reading_label": reading_label(chosen[p.m])}
            for i, prior in enumerate(priors):
                r[prior.name] = prior.value(float(p.parameter[f"p{i}"]))
            r["weight"] = float(p.weight)
            r["distance"] = float(p.distance)
            for k, v in p.sum_stat.items():
                if k.startswith("p_") or k in ("chi2", "p", "dof", "score", "log_density"):
                    r[k] = float(v)
            rows.append(r)
        posterior = pd.DataFrame(rows)
        posterior["weight"] /= posterior["weight"].sum()
    summary_rows: list[dict[str, Any]] = []
    moved = False
    prev = None
    if len(pops) >= 2:
        prev = history.get_population(t=int(pops.t.iloc[-2]))
    for k, i in enumerate(ids):
        sel = posterior[posterior.reading == i] if len(posterior) else posterior
        prob = float(sel.weight.sum()) if len(sel) else 0.0
        summary_rows.append({"kind": "reading", "reading": i, "name": reading_label(chosen[k]),
                             "prior": f"1/{len(ids)}", "mean": prob,
                             "particles": len(sel)})  # fmt: skip
        if len(gens) >= 2 and abs(prob - gens[f"p_reading_{i}"].iloc[-2]) > MOVED:
            moved = True
        if not len(sel):
            continue
        w = sel.weight.to_numpy() / sel.weight.sum()
        for prior in priors:
            x = sel[prior.name].to_numpy(dtype=float)
            q05, q50, q95 = (float(weighted_quantile(x, w, alpha=a)) for a in (0.05, 0.5, 0.95))
            lo, hi = prior.bounds
            c = prior.coordinate(q50)
            edge = min(c - lo, hi - c) < EDGE * (hi - lo)
            summary_rows.append({
                "kind": "parameter", "reading": i, "name": prior.name,
                "prior": prior.describe(), "mean": float(np.sum(w * x)),
                "q05": q05, "q50": q50, "q95": q95, "at_edge": bool(edge),
                "vs_prior": (prior.coordinate(q95) - prior.coordinate(q05)) / (0.9 * (hi - lo)),
                "particles": len(sel),
            })  # fmt: skip
            if prev is not None:
                old = [(prior.value(float(p.parameter[f"p{priors.index(prior)}"])), p.weight)
                       for p in prev.particles if p.m == k]  # fmt: skip
                if old:
                    xo, wo = np.array(old).T
                    shift = abs(float(weighted_quantile(xo, wo / wo.sum(), alpha=0.5)) - q50)
                    if shift > MOVED * max(q95 - q05, 1e-300):
                        moved = True
    stopped = _stopped_by(gens, generations, min_eps, max_sims, exhausted, stochastic)
    total = int(gens.simulations.sum()) if len(gens) else 0
    for name, value, note in (
        ("stopped_by", math.nan, " and ".join(stopped)),
        ("generations", float(len(gens)), f"of at most {generations}"),
        ("simulations", float(total), "budget " + ("none" if max_sims is None else str(max_sims))),
        ("final_epsilon", float(gens.epsilon.iloc[-1]) if len(gens) else math.nan,
         "the temperature (1: exact under the noise model)" if stochastic
         else f"minimum epsilon {min_eps:g}"),
        ("still_moving", float(moved),
         "the last generation moved a median by more than "
         f"{MOVED:g} of its 90 % interval or a reading's probability by more than {MOVED:g}"
         if moved else "the last two generations agree"),
    ):  # fmt: skip
        summary_rows.append({"kind": "stop", "name": name, "mean": value, "prior": note})
    summary = pd.DataFrame(summary_rows)
    write_atomic(out / GENERATIONS, lambda tmp: gens.to_csv(tmp, index=False))
    write_atomic(out / POSTERIOR, lambda tmp: posterior.to_csv(tmp, index=False))
    write_atomic(out / SUMMARY, lambda tmp: summary.to_csv(tmp, index=False))
    return CalibrationResult(
        out, scenario, list(priors), list(chosen), list(ids), posterior, summary, gens,
        pd.DataFrame(), stopped, moved, list(targets),
        acceptor="stochastic" if stochastic else "distance",
    )  # fmt: skip


def _add_check(out: Path, result: CalibrationResult) -> None:
    """The predictive check's and the verdict's rows at the end of ``summary.csv``."""
    check = result.check
    rows = [
        {"kind": "stop", "name": "predictive_check", "mean": check.p,
         "prior": check.sentence()},
        {"kind": "stop", "name": "settled", "mean": float(result.settled),
         "prior": result.settled_sentence()},
    ]  # fmt: skip
    result.summary = pd.concat([result.summary, pd.DataFrame(rows)], ignore_index=True)
    write_atomic(out / SUMMARY, lambda tmp: result.summary.to_csv(tmp, index=False))


def _stopped_by(gens, generations, min_eps, max_sims, exhausted, stochastic=False) -> list[str]:
    if exhausted:
        return [f"a particle found no acceptance within {MAX_TRIES} simulations or the budget"]
    out = []
    if stochastic and len(gens) and gens.epsilon.iloc[-1] <= 1.0:
        out.append("temperature 1 reached (exact under the noise model)")
    elif len(gens) and gens.epsilon.iloc[-1] <= min_eps:
        out.append(f"minimum epsilon ({gens.epsilon.iloc[-1]:.3g} <= {min_eps:g})")
    if max_sims is not None and len(gens) and gens.simulations.sum() >= max_sims:
        out.append(f"simulation budget ({int(gens.simulations.sum())} >= {max_sims})")
    if len(gens) >= generations:
        out.append(f"generation count ({generations})")
    return out or ["not stopped (no generation yet)"]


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
    point q), pooled over points and readings (:mod:`abm.studies.calibrate_noise`).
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


def posterior_figure(result: CalibrationResult) -> Any:
    """The posterior's marginals (diagonal) and pairs of the last generation, one colour per
    reading; the title wrapped to the figure's width (a figure of one parameter is narrow)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    post, priors = result.posterior, result.priors
    k = len(priors)
    fig, axes = plt.subplots(k, k, figsize=(2.6 * k + 1, 2.6 * k), squeeze=False)
    for (reading, sel), colour in zip(post.groupby("reading"), plt.cm.tab10.colors, strict=False):
        w = sel.weight.to_numpy()
        for a in range(k):
            for b in range(k):
                ax = axes[a][b]
                xa, xb = sel[priors[b].name], sel[priors[a].name]
                if a == b:
                    bins = np.linspace(*_range(priors[a]), 21)
                    if priors[a].log:
                        bins = np.logspace(*priors[a].bounds, 21)
                    ax.hist(xa, bins=bins, weights=w, alpha=0.5, color=colour,
                            label=f"reading {reading}")  # fmt: skip
                else:
                    ax.scatter(xa, xb, s=60 * w / w.max(), alpha=0.5, color=colour)
                ax.set_xlim(*_range(priors[b]))
                if a != b:
                    ax.set_ylim(*_range(priors[a]))
                if priors[b].log:
                    ax.set_xscale("log")
                if a != b and priors[a].log:
                    ax.set_yscale("log")
                if a == k - 1:
                    ax.set_xlabel(priors[b].name)
                if b == 0:
                    ax.set_ylabel(priors[a].name if a else "weight")
    axes[0][0].legend(fontsize=7)
    what = "marginals, pairs" if k > 1 else "marginal"
    title = f"{result.scenario}: posterior ({what}; last generation)"
    # wrapped to the figure's width (about 11 characters of the title's font per inch)
    fig.suptitle(textwrap.fill(title, width=max(20, int(11 * fig.get_figwidth()))))
    fig.tight_layout()
    return fig


def _figures(result: CalibrationResult) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from abm.core.atomic import save_figure

    if len(result.posterior):
        fig = posterior_figure(result)
        save_figure(fig, result.out / DENSITY_FIGURE, dpi=100)
        plt.close(fig)
    pred = result.predictive
    if len(pred) and pred["draws"].sum():
        fig, ax = plt.subplots(figsize=(7, 0.28 * len(pred) + 1.5))
        z = (pred["mean"] - pred.target) / pred.se
        lo, hi = (pred.q05 - pred.target) / pred.se, (pred.q95 - pred.target) / pred.se
        what = "paper" if result.source == "paper" else "target"
        y = np.arange(len(pred))
        ax.errorbar(z, y, xerr=[z - lo, hi - z], fmt="o", capsize=2, label="posterior draws")
        ax.axvspan(-2, 2, color="0.9", label=f"{what} +- 2 se")
        ax.set_yticks(y, pred.name, fontsize=7)
        ax.set_xlabel(f"(simulated - {what}) / {what}'s se")
        ax.legend(fontsize=7)
        shown = "the paper" if result.source == "paper" else result.source
        ax.set_title(f"posterior predictive check against {shown}")
        fig.tight_layout()
        save_figure(fig, result.out / PREDICTIVE_FIGURE, dpi=100)
        plt.close(fig)


def _range(prior: Prior) -> tuple[float, float]:
    return prior.factor.low, prior.factor.high
