"""The calibration as ``abm calibrate`` runs it (:func:`run_calibrate`): pyabc's sampler on
our executors, generation by generation into a results folder, resumed after a kill."""

from __future__ import annotations

import functools
import json
import math
import random
import shutil
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from abm.core.atomic import write_atomic
from abm.core.errors import UsageError
from abm.core.lock import writing
from abm.core.validation import check_int, check_number
from abm.studies.calibrate import noise_model as cn
from abm.studies.calibrate.prior import (
    _PPC_KEY,
    CONFIG,
    DB,
    GENERATIONS,
    MAX_TRIES,
    NOISE,
    POSTERIOR,
    PREDICTIVE,
    SIMULATIONS,
    SUMMARY,
    check_ends,
    choose_readings,
    make_priors,
    reading_label,
    reading_space,
)
from abm.studies.calibrate.results import CalibrationResult, _add_check, _figures, _results
from abm.studies.calibrate.simulator import (
    Simulator,
    _predict,
    _predictive_draws,
    distance,
    failed_runs,
    first_failure,
    pilot_noise,
    predictive_table,
)
from abm.studies.explore import ExploreSpec, Target, load_spec

# --------------------------------------------------------------------------- the sampler


#: ``run_calibrate(sampler=...)``: one job per particle (the default), or attempt streams
SAMPLERS = ("jobs", "streams")


def _make_sampler(
    executor: Any, seed: int, progress: bool, out: Path, sampler: str = "jobs", slots: int = 1
):
    from pyabc.sampler import MappingSampler

    class SeededSampler(MappingSampler):
        """pyabc's MappingSampler with seeded jobs: job ``j`` of generation ``t`` seeds
        numpy and random from ``SeedSequence(seed, spawn_key=(t + 1, j))`` (pyabc's own
        samplers reseed from the operating system), keeps every simulation it makes (for
        ``abm discover``) and gives up a job after :data:`MAX_TRIES` simulations or the
        remaining budget (the generation is then incomplete and pyabc stops). Each
        round's simulations are written to ``out/simulations/`` as soon as it is sampled.
        With ``sampler="streams"`` particle ``j`` is the first accepted of its own stream of
        attempts instead, attempt ``k`` seeded from ``SeedSequence(seed, spawn_key=(t + 1,
        j, k))`` alone (:func:`_stream_attempts`), so that attempts of one particle can run
        side by side and every worker is kept busy."""

        def __init__(self) -> None:
            super().__init__(map_=executor.map if executor is not None else map)
            self.streams = sampler == "streams"
            self.slots = slots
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
            if self.streams:
                results, waves = _streams(self.map_, self.pickle(simulate_one), self.seed, t, n,
                                          int(cap), self.slots)  # fmt: skip
            else:
                jobs = [((t + 1, j), int(cap)) for j in range(n)]
                fn = functools.partial(_job, self.pickle(simulate_one), self.seed)
                results, waves = list(self.map_(fn, jobs)), 1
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
                      "simulations": evals, "attempts": [c for _, c, _ in results],
                      "waves": waves}  # fmt: skip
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


def _streams(map_, simulate_one: bytes, seed: int, t: int, n: int, cap: int, slots: int):
    """The ``streams`` sampler's generation: particle ``j`` is the first accepted attempt of
    its stream ``(t + 1, j, k)``, ``k = 0, 1, ...`` (at most ``cap``). Each wave gives every
    particle still without one ``ceil(max(slots, active) / active)`` attempts of its stream,
    dealt into one task a worker (``slots`` tasks); attempts after a
    particle's first acceptance are left out and not counted, so the result is the same for
    any ``slots``. Returns per particle (its attempts' sample, their count, accepted) and
    the waves run."""
    from pyabc.population import Sample

    fn = functools.partial(_stream_attempts, simulate_one, seed, t)
    tried: list[list[Any]] = [[] for _ in range(n)]  # each particle's attempts 0, 1, ...
    first: dict[int, int] = {}  # particle -> its first accepted attempt
    active, waves = list(range(n)), 0
    while active:
        width = -(-max(slots, len(active)) // len(active))
        tasks = [(j, k) for j in active for k in range(len(tried[j]), len(tried[j]) + width)
                 if k < cap]  # fmt: skip
        chunks = [tasks[i::slots] for i in range(min(slots, len(tasks)))]  # one a worker
        finished = sorted(r for chunk in map_(fn, chunks) for r in chunk)
        for j, k, particle in finished:
            if len(tried[j]) == k and j not in first:  # in order; none after an acceptance
                tried[j].append(particle)
                if particle.accepted:
                    first[j] = k
        waves += 1
        active = [j for j in active if j not in first and len(tried[j]) < cap]
    out = []
    for j in range(n):
        sample = Sample(record_rejected=True)
        for particle in tried[j]:
            sample.append(particle)
        out.append((sample, len(tried[j]), j in first))
    return out, waves


def _stream_attempts(simulate_one: bytes, seed: int, t: int, tasks: list[tuple[int, int]]):
    """Attempts of the ``streams`` sampler (in a worker), each ``(j, k)`` seeding numpy and
    random from ``SeedSequence(seed, spawn_key=(t + 1, j, k))`` and simulating once;
    returns their (j, k, particle). The unpickled ``simulate_one`` is kept for the
    generation's other attempts."""
    fn = _loaded(simulate_one)
    out = []
    for j, k in tasks:
        ss = np.random.SeedSequence(seed, spawn_key=(t + 1, j, k))
        np.random.seed(ss.generate_state(4))  # noqa: NPY002 (pyabc draws from the global state)
        random.seed(int(ss.generate_state(1, np.uint64)[0]))
        out.append((j, k, fn()))
    return out


def scheduled(attempts: Sequence[int], workers: int, sampler: str) -> tuple[int, int]:
    """What one generation whose particles took ``attempts`` simulations each would take on
    ``workers`` workers, in simulations of equal cost: (its length, the simulations run).
    ``jobs``: each particle a job, given in order to the first free worker (the executors'
    maps do), so the length is the busiest worker's; ``streams``: the waves of
    :func:`_streams`, each as long as its tasks over the workers, its speculative attempts
    after an acceptance run too."""
    import heapq

    workers = check_int("workers", workers, low=1, high=10**6)
    if sampler == "jobs":
        loads = [0] * workers
        for n in attempts:
            heapq.heappush(loads, heapq.heappop(loads) + n)
        return max(loads), sum(attempts)
    done = [0] * len(attempts)
    active = [j for j, n in enumerate(attempts) if n > 0]
    length = run = 0
    while active:
        width = -(-max(workers, len(active)) // len(active))
        tasks = len(active) * width
        length, run = length + -(-tasks // workers), run + tasks
        for j in active:
            done[j] += width
        active = [j for j in active if done[j] < attempts[j]]
    return length, run


_LOADED: dict[bytes, Any] = {}


def _loaded(simulate_one: bytes) -> Any:
    """``simulate_one`` unpickled once per worker and generation (keyed by its digest)."""
    import hashlib

    import cloudpickle

    key = hashlib.blake2b(simulate_one, digest_size=16).digest()
    if key not in _LOADED:
        _LOADED.clear()
        _LOADED[key] = cloudpickle.loads(simulate_one)
    return _LOADED[key]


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
    sampler: str = "jobs",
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
    prior's centre estimate our own noise (:mod:`~abm.studies.calibrate.noise_model`). The summary's
    ``settled`` row says whether the posterior predictive check agrees.

    ``sampler``: ``"jobs"`` (one job per particle, simulating until it is accepted: a
    generation uses at most ``population`` workers and waits for its slowest job) or
    ``"streams"`` (each particle's attempts seeded one by one, run side by side so that
    every worker is busy, as many workers as the engine has). Each gives the same posterior
    on any number of workers; the two differ from each other (other draws).
    """
    import pyabc

    from abm.core.scenarios import resolve_model
    from abm.studies.calibrate.pyabc_parts import ArrayNormalTransition, model_kernel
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
    if sampler not in SAMPLERS:
        raise UsageError(f"sampler: must be one of {list(SAMPLERS)}; got {sampler!r}")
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
        **({} if sampler == "jobs" else {"sampler": sampler}),  # older folders: jobs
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
        slots,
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
            sampler = _make_sampler(
                executor if engine != "serial" else None, seed, progress, out, sampler, slots
            )
            if stochastic:
                kw = {"acceptor": cn.acceptor(), "eps": cn.temperature(generations)}
                dist, x0 = cn.kernel(noise), dict(zip(noise.labels, noise.paper, strict=True))
            else:
                kw, dist, x0 = {"eps": pyabc.MedianEpsilon()}, distance, {"score": 0.0}
            abc = pyabc.ABCSMC(
                models, [prior] * len(models), dist, population_size=population,
                sampler=sampler, model_perturbation_kernel=model_kernel(len(models)),
                transitions=[ArrayNormalTransition() for _ in models], **kw,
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
            result.attempts = [(r["t"], r["attempts"], r["waves"]) for r in sampler.records]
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
