"""The tracking calibration (``abm calibrate tracking``, Tables 6 and 7 together, the
report's readings and priors): simulations, generations and wall time on this machine, and
an estimate for a 64-core dask cluster.

    .venv/bin/python benchmarks/bench_calibrate.py [--population 32] [--generations 3]
        [--missions 1] [--workers 2] [--engine processes]

How the 64-core figure is estimated: from this run, the cost of one simulation
``t_sim = seconds x workers / simulations`` over the generations (the prior sample, which
also starts the workers and imports pyabc in them, left out) and each generation's
acceptance rate ``a``. pyabc's MappingSampler runs one
job per particle, each simulating until it is accepted, so a generation on ``c`` cores
takes at least ``simulations x t_sim / min(c, population)`` (perfect balance) and about
``ceil(population / c) x t_sim x H(min(c, population)) / a`` where the slowest of the
parallel jobs sets the pace (H the harmonic number: the expected maximum of that many
geometric waiting times is about H / a draws). Both are printed; dask's own overhead
(about a millisecond per task) is left out.
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
import time
from pathlib import Path

from abm.calibrate import run_calibrate
from analysis.calibration_report import CASES

CORES = 64


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--population", type=int, default=32)
    ap.add_argument("--generations", type=int, default=3)
    ap.add_argument("--missions", type=int, default=1)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--engine", default="processes")
    args = ap.parse_args()
    case = next(c for c in CASES if c.scenario == "tracking")
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        res = run_calibrate(
            "tracking", Path(tmp) / "cal", list(case.params), log=list(case.log),
            readings=case.readings, population=args.population, generations=args.generations,
            missions=args.missions, seed=1, engine=args.engine, workers=args.workers,
            progress=True, predictive_draws=0,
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
    c = min(CORES, args.population)
    ideal = sims * t_sim / c  # the prior sample included, at the generations' speed
    rounds = math.ceil(args.population / CORES)
    harmonic = sum(1 / k for k in range(1, c + 1))
    paced = t_sim * rounds * (1 + sum(harmonic / max(a, 1e-9) for a in gens.acceptance_rate))
    print(
        f"estimate on {CORES} dask cores: {ideal:.1f} s if perfectly balanced, about "
        f"{paced:.1f} s paced by the slowest job of each generation"
    )


if __name__ == "__main__":
    main()
