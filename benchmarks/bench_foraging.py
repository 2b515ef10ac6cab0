"""The report's foraging section (analysis/foraging.py, "50-foraging") on the plain and the
compiled model, in one process.

Runs the section itself (4 risks x learning on/off x 10 seeds of 200 steps, 30 robots; or
``--quick``: 3 seeds) on a serial Report, once with ``ForagingModel`` (the section before
this change) and once with ``FastForagingModel`` (the section now), alternating so that
both see the same load; prints the median seconds of each, their ratio and whether the two
sections' tables are identical::

    .venv/bin/python benchmarks/bench_foraging.py [--quick] [--repeat 3]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from unittest import mock

import analysis.foraging
from abm.report import Report
from models.foraging import ForagingModel
from models.foraging.fast import FastForagingModel


def section(cls: type, quick: bool) -> tuple[float, str]:
    """(seconds, rendered text) of the foraging section run on ``cls``."""
    with (
        tempfile.TemporaryDirectory() as out,
        mock.patch.object(analysis.foraging, "FastForagingModel", cls),
    ):
        report = Report(out, quick=quick, progress=False, engine="serial")
        start = time.perf_counter()
        analysis.foraging.reproduce(report)
        return time.perf_counter() - start, report.sections[0].render()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="3 seeds instead of 10")
    parser.add_argument("--repeat", type=int, default=3, help="sections per model (median)")
    args = parser.parse_args()
    FastForagingModel(n_steps=2, rng=0).run()  # compile (or load the cache) first
    seconds: dict[str, list[float]] = {"plain": [], "fast": []}
    texts: dict[str, set[str]] = {"plain": set(), "fast": set()}
    for _ in range(args.repeat):
        for name, cls in (("plain", ForagingModel), ("fast", FastForagingModel)):
            took, text = section(cls, args.quick)
            seconds[name].append(took)
            texts[name].add(text)
    plain, fast = statistics.median(seconds["plain"]), statistics.median(seconds["fast"])
    runs = 4 * 2 * (3 if args.quick else 10)
    print(f"foraging section ({runs} runs), serial, median of {args.repeat}, one process:")
    print(f"  on ForagingModel (before)      {plain:8.3f} s")
    print(f"  on FastForagingModel (now)     {fast:8.3f} s")
    print(f"  ratio                          {plain / fast:8.1f} x")
    print(f"  the same table: {texts['plain'] == texts['fast'] and len(texts['fast']) == 1}")


if __name__ == "__main__":
    main()
