"""What P(truth)'s held-out temperature costs a scoring: ``abm.explore.score`` on one
explore's runs with the temperature fitted and with it off (the one-run blocks left out of
the fit, so ``lambda = 1``), interleaved, medians of the repeats.

    .venv/bin/python benchmarks/bench_ptruth.py [--repeats 21]

Each scenario's explore runs once (serial, into a temporary folder) at the report's first
round (zero-sum r = 4 over its 16 readings, the room r = 10 over its 12); then the score is
timed on those runs.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from abm.explore import load_spec, run_explore, score
from abm.studies.explore import posterior
from abm.studies.sweep import read_results

SIZES = {"zero-sum": 4, "leaving-room": 10}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=21)
    args = ap.parse_args()
    blocks = posterior.one_run_blocks
    print(f"{'scenario':<14}{'runs':>6}{'lambda':>8}{'with ms':>9}{'without ms':>12}{'ratio':>7}")
    for scenario, reps in SIZES.items():
        spec = load_spec(scenario)
        with tempfile.TemporaryDirectory() as tmp:
            run_explore(scenario, Path(tmp) / "ex", spec=spec, replications=reps,
                        engine="serial", progress=False, seed=1)  # fmt: skip
            runs, n_points = read_results(Path(tmp) / "ex" / "runs"), len(spec.points()[0])
        times: dict[bool, list[float]] = {True: [], False: []}
        lam = float(score(spec, runs, n_points).temperature.iloc[0])
        for _ in range(args.repeats):
            for on in (True, False):
                posterior.one_run_blocks = blocks if on else (lambda prep: [])
                t = time.perf_counter()
                score(spec, runs, n_points)
                times[on].append(time.perf_counter() - t)
        posterior.one_run_blocks = blocks
        w, wo = (statistics.median(times[k]) * 1e3 for k in (True, False))
        print(f"{scenario:<14}{len(runs):>6}{lam:>8.2f}{w:>9.1f}{wo:>12.1f}{w / wo:>7.2f}")


if __name__ == "__main__":
    main()
