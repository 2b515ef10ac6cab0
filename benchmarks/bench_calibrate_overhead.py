"""What one calibration simulation costs beside its missions (issue 31, goal 4): a
particle's missions alone, the particle scored for the noise model (its means only, as
``abm calibrate`` does under the paper's noise model), and the explorer's whole score of
the same runs (what it did before), interleaved in one process, medians per simulation.

    .venv/bin/python benchmarks/bench_calibrate_overhead.py [--repeats 41] [--scenario NAME]
        [--whole]

Each repeat runs the three for one particle of the report's calibration case (its
second-last reading, the room's 9 and tracking's 1, at the prior's centre), 1 mission per
condition, with that particle's own seeds; the ratio of each to the missions alone is taken
per repeat and its median printed (so the machine's load moves all three together).
pyabc's own cost per simulation (its proposal, kernel and database) is outside these.
``--whole`` measures it: the report's full calibration of each case (its population,
generations and acceptor, no figures) run serially in this process, pyabc imported first,
with the CPU inside the missions (every ``execute``) summed apart from the rest (pyabc and
the scoring); the pilot and the predictive draws are missions too.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np


def bench_case(case, repeats: int) -> None:
    """One case's three timings, interleaved, and their medians."""
    from abm.calibrate import make_priors, reading_space
    from abm.explore import load_spec
    from abm.scenarios import resolve_model
    from abm.studies.calibrate.prior import _one_reading_spec
    from abm.studies.calibrate.simulator import particle_seed, simulate
    from abm.studies.sweep import Run, execute

    spec = load_spec(case.scenario)
    model_cls = resolve_model(spec.scenario)
    priors = make_priors(model_cls, list(case.params), list(case.log))
    space = reading_space(spec, priors)
    reading = space[int(case.readings.split(",")[-2 if "," in case.readings else 0])]
    values = [p.value(sum(p.bounds) / 2) for p in priors]
    seeds = particle_seed(1, 0, values)
    sub = _one_reading_spec(spec, reading, priors, values)
    pts, _ = sub.points()

    def missions() -> None:
        for i, ss in enumerate(seeds.spawn(len(pts))):
            seed = int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))
            execute(model_cls, Run(i, 0, seed, pts[i]), sub.max_steps)

    def scored(means_only: bool):
        return lambda: simulate(
            spec, model_cls, reading, priors, values, spec.targets, 1, seeds,
            means_only=means_only,
        )  # fmt: skip

    jobs = {"missions": missions, "means only": scored(True), "explorer's score": scored(False)}
    for job in jobs.values():  # warm: kernels loaded, imports done
        job()
    times: dict[str, list[float]] = {k: [] for k in jobs}
    for _ in range(repeats):
        for name, job in jobs.items():
            start = time.perf_counter()
            job()
            times[name].append(time.perf_counter() - start)
    base = times["missions"]
    print(f"{case.scenario}: one simulation ({len(pts)} condition(s) x 1 mission), medians "
          f"of {repeats} interleaved repeats")  # fmt: skip
    for name, t in times.items():
        ratio = statistics.median(x / b for x, b in zip(t, base, strict=True))
        print(f"  {name:18s} {statistics.median(t) * 1000:8.2f} ms  {ratio:5.2f}x the missions")


def whole(case) -> None:
    """The report's full calibration of ``case``, serially here: CPU in missions and beside."""
    import tempfile

    import pyabc  # noqa: F401  (imported before the timing)

    import abm.studies.sweep as sweep
    from abm.calibrate import run_calibrate
    from analysis import calibration_report as cr

    inner, count = [0.0], [0]
    execute = sweep.execute

    def timed(*a, **k):
        start = time.process_time()
        try:
            return execute(*a, **k)
        finally:
            inner[0] += time.process_time() - start
            count[0] += 1

    population, generations, missions = cr.BUDGET[False]
    sweep.execute = timed
    try:
        with tempfile.TemporaryDirectory() as tmp:
            start = time.process_time()
            res = run_calibrate(
                case.scenario, Path(tmp) / "c", list(case.params), log=list(case.log),
                readings=case.readings, population=population, generations=generations,
                missions=missions, min_eps=cr.THRESHOLD, seed=cr.ROOT_SEED, engine="serial",
                progress=False, acceptor=cr.ACCEPTOR[False],
                predictive_draws=cr.PREDICTIVE_DRAWS[False], figures=False,
            )  # fmt: skip
            total = time.process_time() - start
    finally:
        sweep.execute = execute
    sims = sum(n for _, n, _ in res.timings)
    rest = total - inner[0]
    print(f"{case.scenario}: the report's full calibration, serial: {sims} simulations, "
          f"{count[0]} missions; CPU {total:.2f} s, in the missions {inner[0]:.2f} s, beside "
          f"them {rest:.2f} s ({rest / inner[0]:.2f}x the missions; "
          f"{rest / max(sims, 1) * 1000:.2f} ms a simulation)")  # fmt: skip


def main() -> None:
    from analysis.calibration_report import CASES

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=41)
    ap.add_argument("--scenario", action="append", default=[])
    ap.add_argument("--whole", action="store_true", help="the report's whole calibrations")
    args = ap.parse_args()
    for case in CASES:
        if not args.scenario or case.scenario in args.scenario:
            whole(case) if args.whole else bench_case(case, args.repeats)


if __name__ == "__main__":
    main()
