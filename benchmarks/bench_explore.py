"""The full reading explorer of each scenario (``abm explore``): design points, runs and
wall time on this machine, on the processes engine (one worker per core).

    .venv/bin/python benchmarks/bench_explore.py [--scenario tracking ...] [--quick]
        [--replications N] [--engine processes]

``--quick`` times the reduced spaces the report uses. Each explore runs into a fresh
temporary folder (nothing is resumed); the ranked table's first rows are printed.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from abm.explore import load_spec, run_explore

SCENARIOS = ("zero-sum", "leaving-room", "tracking")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", action="append", choices=SCENARIOS)
    ap.add_argument("--quick", action="store_true", help="the reduced reading spaces")
    ap.add_argument("--replications", type=int, default=None)
    ap.add_argument("--engine", default="processes")
    args = ap.parse_args()
    print(f"cores: {os.cpu_count()}; engine: {args.engine}; quick: {args.quick}")
    print(f"{'scenario':<14}{'readings':>9}{'points':>8}{'runs':>8}{'wall s':>9}{'runs/s':>9}")
    for scenario in args.scenario or SCENARIOS:
        spec = load_spec(scenario, quick=args.quick)
        with tempfile.TemporaryDirectory() as tmp:
            start = time.perf_counter()
            res = run_explore(
                scenario, Path(tmp) / "ex", spec=spec, replications=args.replications,
                engine=args.engine, progress=False,
            )  # fmt: skip
            wall = time.perf_counter() - start
        n_points = len(spec.points()[0])
        print(
            f"{scenario:<14}{len(res.table):>9}{n_points:>8}{res.n_runs:>8}"
            f"{wall:>9.1f}{res.n_runs / wall:>9.1f}"
        )
        cols = ["rank", *spec.choices, "score"]
        print(res.table[cols].head(3).to_string(index=False))


if __name__ == "__main__":
    main()
