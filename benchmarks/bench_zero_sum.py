"""Speed of the zero-sum game (Algorithm 2): the compiled model against the plain per-agent
reference (the round-1 model, tests/models/zero_sum_reference.py), one process.

Run: .venv/bin/python benchmarks/bench_zero_sum.py [--repeats 5] [--full-reference]

Medians of repeated timings in one process (the machine is shared: compare ratios within a
run). Measured: a 5000-iteration run with collect_every=1, 10 and collection off
(construction included, frames built), one step(), the model runs of the report's zero-sum
section (quick: 2 readings x 5 seeds x 5000 iterations collected every 10, plus 3 seeds x
10,000 collected every 100; full: 20 seeds and 3 x 50,000, the reference only with
``--full-reference``, ~40 s), the whole section as ``abm reproduce --only zero`` runs it
(figures included), and a fresh process's first run (the cached kernels loaded).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "models"))

from zero_sum_reference import ReferenceGame  # noqa: E402

import analysis.zero_sum as section  # noqa: E402
from abm.report import Report  # noqa: E402
from models.zero_sum import ZeroSumGameModel  # noqa: E402


def compiled_run(seed: int, **params) -> ZeroSumGameModel:
    model = ZeroSumGameModel(**params, rng=seed)
    model.run()
    model.datacollector.get_model_vars_dataframe()
    return model


def reference_run(seed: int, **params) -> ReferenceGame:
    model = ReferenceGame.like(ZeroSumGameModel(**params, rng=seed), seed)
    model.run()
    model.datacollector.get_model_vars_dataframe()
    return model


def median_s(fn, repeats: int) -> float:
    times = []
    for i in range(repeats):
        t = time.perf_counter()
        fn(i)
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def report_runs(quick: bool) -> list[tuple[int, dict]]:
    """The (seed, parameters) of every model run of the report's zero-sum section."""
    n_seeds = 5 if quick else 20
    long_iters = 10_000 if quick else 50_000
    runs = [
        (seed, {**reading, "n_iterations": 5000, "collect_every": 10})
        for reading in section.READINGS.values()
        for seed in range(n_seeds)
    ]
    long = section.READINGS["literal (eta=0.1, paper order)"]
    runs += [
        (seed, {**long, "n_iterations": long_iters, "collect_every": 100}) for seed in range(3)
    ]
    return runs


def workload_s(run, runs) -> float:
    t = time.perf_counter()
    for seed, params in runs:
        run(seed, **params)
    return time.perf_counter() - t


def section_s(quick: bool, repeats: int) -> float:
    def once(_):
        with tempfile.TemporaryDirectory() as out:
            section.reproduce(Report(out, quick=quick, progress=False))

    return median_s(once, repeats)


def fresh_process_s() -> tuple[float, float]:
    """A fresh process: (importing mesa, pandas, scipy and numba; then importing the model,
    building and running its first 5000 iterations, the kernels loaded from numba's cache)."""
    code = (
        "import time; t0 = time.perf_counter();"
        "import mesa, pandas, scipy.optimize, numba; t1 = time.perf_counter();"
        "from models.zero_sum import ZeroSumGameModel as Z; Z(rng=1).run();"
        "print(t1 - t0, time.perf_counter() - t1)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT
    )
    deps, first = out.stdout.split()
    return float(deps), float(first)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="timings per median (5)")
    parser.add_argument(
        "--full-reference", action="store_true", help="time the full workload's reference too"
    )
    args = parser.parse_args()
    r = args.repeats
    compiled_run(0, n_iterations=10)  # compile or load the kernels

    print("5000-iteration run (paper defaults), median ms   reference  compiled  ratio")
    for every in (1, 10, 10**8):
        ref = median_s(lambda i, e=every: reference_run(i, collect_every=e), r)
        new = median_s(lambda i, e=every: compiled_run(i, collect_every=e), 4 * r)
        label = "off" if every == 10**8 else str(every)
        print(f"  collect_every={label:<4} {ref * 1e3:29.1f} {new * 1e3:9.2f} {ref / new:6.0f}x")
        if every == 10**8:
            print(f"  per iteration, collection off: {ref / 5000 * 1e6:.1f} us -> "
                  f"{new / 5000 * 1e6:.2f} us (construction included)")  # fmt: skip

    ref_model = ReferenceGame.like(ZeroSumGameModel(rng=0), 0)
    new_model = ZeroSumGameModel(rng=0)
    n = 2000
    t = time.perf_counter()
    for _ in range(n):
        ref_model.step()
    ref_step = (time.perf_counter() - t) / n
    t = time.perf_counter()
    for _ in range(n):
        new_model.step()
    new_step = (time.perf_counter() - t) / n
    print(f"one step(), collected: {ref_step * 1e6:.1f} us -> {new_step * 1e6:.1f} us")

    for quick in (True, False):
        runs = report_runs(quick)
        iters = sum(p["n_iterations"] for _, p in runs)
        name = "quick" if quick else "full"
        new = statistics.median(workload_s(compiled_run, runs) for _ in range(3))
        if quick or args.full_reference:
            ref = workload_s(reference_run, runs)
            print(f"report model runs, {name} ({len(runs)} runs, {iters} iterations): "
                  f"{ref:.2f} s -> {new:.3f} s ({ref / new:.0f}x)")  # fmt: skip
        else:
            print(f"report model runs, {name} ({len(runs)} runs, {iters} iterations): "
                  f"{new:.3f} s (reference: --full-reference)")  # fmt: skip
        print(f"  the whole section, figures included ({name}): {section_s(quick, 3):.2f} s")
    deps, first = fresh_process_s()
    print(f"fresh process: imports {deps:.2f} s, then the first 5000-iteration run {first:.2f} s")


if __name__ == "__main__":
    main()
