"""Compile the scenarios' numba kernels into numba's cache: ``python -m abm.warmup``.

``scripts/bootstrap.sh`` runs it, so that the first ``abm reproduce`` (or sweep, or test
run) of a fresh clone loads its kernels from ``__pycache__`` instead of compiling them.
A kernel is compiled for the argument types of its first call, together with every
compiled function it calls, whatever branches a run takes; so one short run of each
registered scenario, stepped and run (and the results its class names in ``warmup_reads``
read), compiles what later runs of it load. Scenarios are
warmed in parallel processes (``--jobs``, default one per core); nothing is written but
numba's cache files.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor

from abm.core.scenarios import load_scenario, scenario_names

#: Steps each warm-up run makes at most (by step(), then by run()).
STEPS = 3


def warm(name: str) -> tuple[str, float]:
    """One scenario: its model with the default parameters, stepped, run and summarised
    (seconds taken: mostly compiling, or loading from the cache)."""
    start = time.perf_counter()
    model = load_scenario(name)(rng=0)
    for _ in range(STEPS):
        if model.running:
            model.step()
    model.run(max_steps=model.steps + STEPS)
    model.metrics()
    for attribute in getattr(type(model), "warmup_reads", ()):
        getattr(model, attribute)  # results a compiled function builds on their first read
    # the compiled whole-run path, where a scenario has one (a fresh model: nothing stepped)
    load_scenario(name)(rng=0).run(max_steps=STEPS)
    return name, time.perf_counter() - start


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m abm.warmup", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="processes")
    parser.add_argument("scenarios", nargs="*", help="registered names (default: all)")
    args = parser.parse_args(argv)
    names = args.scenarios or scenario_names()
    unknown = sorted(set(names) - set(scenario_names()))
    if unknown:
        print(f"abm.warmup: unknown scenario(s) {unknown}; installed: {scenario_names()}")
        return 2
    start = time.perf_counter()
    try:
        if args.jobs > 1 and len(names) > 1:
            with ProcessPoolExecutor(min(args.jobs, len(names))) as pool:
                done = list(pool.map(warm, names))
        else:
            done = [warm(name) for name in names]
    except Exception as exc:  # a kernel that does not compile: one line, exit 1
        print(f"abm.warmup: failed: {type(exc).__name__}: {exc}")
        return 1
    took = ", ".join(f"{name} {seconds:.1f} s" for name, seconds in done)
    print(f"abm.warmup: kernels compiled or loaded in {time.perf_counter() - start:.1f} s ({took})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
