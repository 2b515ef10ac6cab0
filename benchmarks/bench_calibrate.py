"""The tracking calibration (``abm calibrate tracking``, Tables 6 and 7 together, the
report's readings and priors): simulations, generations and wall time on this machine, and
an estimate for a 64-core dask cluster.

    .venv/bin/python benchmarks/bench_calibrate.py [--population 32] [--generations 3]
        [--missions 1] [--workers 2] [--engine processes]

How the other numbers of workers are estimated: from this run, the cost of one
simulation ``t_sim = seconds x workers / simulations`` over the generations (the prior
sample, which also starts the workers and imports pyabc in them, left out) and, per
generation, the simulations each particle took until its acceptance (which do not depend on
the workers). Each sampler's schedule of those is then replayed for ``c`` workers
(:func:`abm.studies.calibrate.run.scheduled`): the jobs sampler gives each particle's
simulations to one worker, in order, so a generation is as long as its busiest worker's
and uses at most ``population`` workers; the streams sampler runs each particle's attempts
side by side in waves, speculative attempts included. The replay takes every simulation
as ``t_sim`` long and leaves out the engine's own overhead (about a millisecond a task on
dask); both samplers' particles come out the same way (the first acceptance of a stream of
independent attempts), so one run's attempts stand for either.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from abm.calibrate import run_calibrate
from abm.studies.calibrate.run import scheduled
from analysis.calibration_report import CASES

CORES = 64


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--population", type=int, default=32)
    ap.add_argument("--generations", type=int, default=3)
    ap.add_argument("--missions", type=int, default=1)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--engine", default="processes")
    ap.add_argument("--sampler", default="jobs", choices=("jobs", "streams"))
    args = ap.parse_args()
    case = next(c for c in CASES if c.scenario == "tracking")
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        res = run_calibrate(
            "tracking", Path(tmp) / "cal", list(case.params), log=list(case.log),
            readings=case.readings, population=args.population, generations=args.generations,
            missions=args.missions, seed=1, engine=args.engine, workers=args.workers,
            progress=True, predictive_draws=0, sampler=args.sampler,
        )  # fmt: skip
        wall = time.perf_counter() - start
    gens = res.generations
    sims = int(gens.simulations.sum()) + args.population  # + the prior sample (epsilon)
    rounds_run = [(n, sec) for t, n, sec in res.timings if t >= 0]
    t_sim = sum(sec for _, sec in rounds_run) * args.workers / sum(n for n, _ in rounds_run)
    first = next((sec for t, _, sec in res.timings if t < 0), float("nan"))
    print(
        f"tracking calibration: {len(gens)} generations, {sims} simulations (prior sample "
        f"of {args.population} included), {args.missions} mission(s) per condition; "
        f"wall {wall:.1f} s on {args.workers} workers ({args.engine}), of which the prior "
        f"sample (workers starting, pyabc imported) {first:.1f} s; "
        f"{t_sim * 1000:.0f} ms per simulation and worker in the generations"
    )
    print(gens.to_string(index=False, float_format="{:.3g}".format))
    gens_attempts = [a for t, a, _ in res.attempts if t >= 0]
    print(
        f"seconds for the {len(gens_attempts)} generations at {t_sim * 1000:.0f} ms a "
        "simulation, replayed for other numbers of workers (simulations run in brackets):"
    )
    for cores in (args.workers, 8, CORES):
        cells = []
        for sampler in ("jobs", "streams"):
            length = run = 0
            for attempts in gens_attempts:
                a, b = scheduled(attempts, cores, sampler)
                length, run = length + a, run + b
            cells.append(f"{sampler} {length * t_sim:.1f} s ({run})")
        ideal = sum(map(sum, gens_attempts)) * t_sim / cores
        print(f"  {cores:3d} workers: {', '.join(cells)}; perfectly balanced {ideal:.1f} s")


if __name__ == "__main__":
    main()
