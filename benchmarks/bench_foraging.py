"""The report's foraging section (analysis/foraging.py) on the plain and the fast model.

Runs the section's points (4 risks x learning on/off x 10 seeds, 200 steps, 30 robots; or
``--quick``: 3 seeds) one after the other in this process with each model class, in
alternation (so that both see the same load), and prints the whole batch's seconds, the
median run, their ratio and whether every run's metrics are identical::

    .venv/bin/python benchmarks/bench_foraging.py [--quick] [--repeat 3]

Then times ``abm reproduce --only foraging`` as the report runs it (its own pool and
overheads), unless ``--no-report``.
"""

from __future__ import annotations

import argparse
import itertools
import statistics
import tempfile
import time

from analysis.foraging import RISKS
from models.foraging import ForagingModel
from models.foraging.fast import FastForagingModel


def batch(cls: type, points: list) -> tuple[float, list[float], list[dict]]:
    """(total seconds, seconds per run, metrics per run) of the section's runs."""
    times, results = [], []
    start = time.perf_counter()
    for risk, learn, seed in points:
        t = time.perf_counter()
        results.append(cls(risk=risk, learn=learn, rng=seed).run())
        times.append(time.perf_counter() - t)
    return time.perf_counter() - start, times, results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="3 seeds instead of 10")
    parser.add_argument("--repeat", type=int, default=3, help="batches per model (median)")
    parser.add_argument("--no-report", action="store_true", help="skip abm reproduce")
    args = parser.parse_args()
    seeds = range(3 if args.quick else 10)
    points = list(itertools.product(RISKS, (True, False), seeds))
    FastForagingModel(n_steps=2, rng=0).run()  # compile (or load the cache) first
    totals: dict[str, list[float]] = {"plain": [], "fast": []}
    runs: dict[str, list[float]] = {"plain": [], "fast": []}
    same = True
    for _ in range(args.repeat):
        out = {}
        for name, cls in (("plain", ForagingModel), ("fast", FastForagingModel)):
            total, per_run, out[name] = batch(cls, points)
            totals[name].append(total)
            runs[name] += per_run
        same &= out["plain"] == out["fast"]
    plain, fast = statistics.median(totals["plain"]), statistics.median(totals["fast"])
    run_p, run_f = statistics.median(runs["plain"]), statistics.median(runs["fast"])
    print(f"{len(points)} runs, median of {args.repeat} batches, one process:")
    print(f"  plain ForagingModel     {plain:8.3f} s   (median run {1e3 * run_p:7.2f} ms)")
    print(f"  fast FastForagingModel  {fast:8.3f} s   (median run {1e3 * run_f:7.2f} ms)")
    print(f"  ratio plain / fast      {plain / fast:8.1f} x  (runs {run_p / run_f:.1f} x)")
    print(f"  same metrics in every run: {same}")
    if not args.no_report:
        from abm.report import run_reproduce

        with tempfile.TemporaryDirectory() as out:
            t = time.perf_counter()
            run_reproduce(out, quick=args.quick, only=["foraging"], progress=False)
            print(f"  abm reproduce --only foraging: {time.perf_counter() - t:.2f} s")


if __name__ == "__main__":
    main()
