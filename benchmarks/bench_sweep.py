"""Sweep throughput: runs per second of one design on the serial engine, a pool of 2
processes and a dask LocalCluster of 2 workers; speedup over serial; per-run overhead.

    .venv/bin/python benchmarks/bench_sweep.py [--runs 120] [--n-iterations 1000] [--quick]
    .venv/bin/python benchmarks/bench_sweep.py --spin-ms 1 [--runs 4000] [--repeats 3]

``--spin-ms`` times a synthetic model whose run takes that many milliseconds of CPU (a
busy loop; :class:`SpinModel`), where per-run overhead decides the speedup: serial vs a
warm pool of 2 processes and a warm dask LocalCluster of 2 workers (``--no-dask``: none),
``--repeats`` times each, interleaved, medians reported, and dask's per-run cost over the
processes' (the wall each adds beyond the runs themselves).

The design is the zero-sum model (Algorithm 2) with ``n_iterations`` iterations per run.
Each engine is timed twice: end to end (starting its workers included) and warm (workers
already started, as in a long sweep).
Per-run overhead is the wall time the engine adds to each run beyond the model's own:
``(wall x workers - sum of run times) / runs``. The machine is shared: numbers vary, so
serial is timed first and last and the speedups are against the mean of the two.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import statistics
import tempfile
import time
import warnings
from pathlib import Path

from abm.model import ScenarioModel
from abm.scenarios import scenario_names
from abm.sweep import Sweep, open_executor, read_results, run_sweep


class SpinModel(ScenarioModel):
    """A run of ``ms`` milliseconds of CPU work in one step: a busy loop on this process's
    CPU clock, so a run costs the same CPU whatever else shares the machine."""

    def __init__(self, ms: float = 1.0, x: int = 0, rng=None):
        super().__init__(rng=rng)
        self.ms, self.x = ms, x

    def step(self):
        end = time.process_time() + self.ms / 1000
        while time.process_time() < end:
            pass
        self.running = False

    def metrics(self):
        return {"u": self.random.random()}


def spin(runs: int, ms: float, repeats: int, with_dask: bool = True) -> None:
    """Serial vs a warm pool of 2 processes (and a warm dask LocalCluster of 2 workers) on
    ``runs`` runs of ``ms`` ms, interleaved; medians."""
    sweep = Sweep("bench_sweep:SpinModel", {"ms": ms, "x": list(range(runs))}, seed=1)
    names = ["serial", "processes (2)"] + (["dask (2)"] if with_dask else [])
    walls: dict[str, list[float]] = {k: [] for k in names}
    parent_cpu: dict[str, list[float]] = {k: [] for k in names}
    overheads: dict[str, list[float]] = {k: [] for k in names}
    warm = Sweep(sweep.model, {"ms": ms, "x": [0, 1]}, seed=0)
    with contextlib.ExitStack() as stack:
        engines = {"serial": "serial"}
        engines["processes (2)"] = stack.enter_context(
            open_executor("processes", workers=2, model_ref=sweep.model_ref)
        )[0]
        if with_dask:
            logging.getLogger("distributed").setLevel(logging.ERROR)
            engines["dask (2)"] = stack.enter_context(open_executor("dask", workers=2))[0]
        for name in names[1:]:  # start the workers (imports included) before timing
            with tempfile.TemporaryDirectory() as tmp:
                run_sweep(warm, Path(tmp), engine=engines[name], workers=2, progress=False)
        for _ in range(repeats):  # interleaved, so drift on a shared machine hits all
            for name in names:
                with tempfile.TemporaryDirectory() as tmp:
                    start, cpu = time.perf_counter(), time.process_time()
                    summary = run_sweep(
                        sweep, Path(tmp), engine=engines[name], workers=2, progress=False
                    )
                    walls[name].append(time.perf_counter() - start)
                    parent_cpu[name].append((time.process_time() - cpu) / runs)
                    assert summary.ok, summary.line()
                    model_s = read_results(Path(tmp))["wall_time"].sum()
                    n_chunks = len(list((Path(tmp) / "runs").glob("chunk-*")))
                slots = 1 if name == "serial" else 2
                overheads[name].append((walls[name][-1] * slots - model_s) / runs)
                print(
                    f"  {name:<14} {walls[name][-1]:6.2f} s  {runs / walls[name][-1]:7.0f} runs/s"
                    f"  run {1000 * model_s / runs:.3f} ms (wall)  overhead "
                    f"{1000 * overheads[name][-1]:.3f} ms/run  parent CPU "
                    f"{1000 * parent_cpu[name][-1]:.3f} ms/run  {n_chunks} chunks  "
                    f"load {os.getloadavg()[0]:.1f}",
                    flush=True,
                )
    med = {k: statistics.median(walls[k]) for k in names}
    serial = med["serial"]
    print(f"\n| {ms:g} ms runs x {runs} | median wall (s) | runs/s | speedup | "
          "overhead (ms/run) | parent CPU (ms/run) |")  # fmt: skip
    print("|---|---|---|---|---|---|")
    for k in names:
        print(
            f"| {k}{', warm' if k != 'serial' else ''} | {med[k]:.2f} | {runs / med[k]:.0f} | "
            f"{serial / med[k]:.2f}x | {1000 * statistics.median(overheads[k]):.3f} | "
            f"{1000 * statistics.median(parent_cpu[k]):.3f} |"
        )
    if with_dask:
        ratio = statistics.median(
            (d * 2 - runs * ms / 1000) / max(p * 2 - runs * ms / 1000, 1e-9)
            for d, p in zip(walls["dask (2)"], walls["processes (2)"], strict=True)
        )
        print(
            f"dask's per-run cost over processes' (the wall both add beyond the runs' "
            f"{ms:g} ms, per repeat, median): {ratio:.2f}x"
        )


def design(runs: int, n_iterations: int, seed: int = 2026) -> Sweep:
    if "zero-sum" not in scenario_names():
        raise SystemExit("the zero-sum scenario is not installed; nothing to time")
    etas = [0.05, 0.1, 0.2, 0.5, 1.0]
    params = {"eta": etas, "n_iterations": n_iterations, "collect_every": 100}
    return Sweep("zero-sum", params, replications=max(1, runs // len(etas)), seed=seed)


def timed(sweep: Sweep, engine: str, workers: int, warm: bool) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "sweep"
        start = time.perf_counter()
        if warm:
            with open_executor(engine, workers=workers) as (executor, _):
                # start every worker (imports and kernels loaded) on throwaway runs: 8 per
                # worker, as one run per worker may all go to one of dask's workers
                warmup = Sweep(sweep.model, {"n_iterations": 1}, replications=8 * workers, seed=0)
                run_sweep(warmup, Path(tmp) / "warmup", engine=executor, progress=False)
                start = time.perf_counter()
                summary = run_sweep(sweep, out, engine=executor, workers=workers, progress=False)
                wall = time.perf_counter() - start
        else:
            summary = run_sweep(sweep, out, engine=engine, workers=workers, progress=False)
            wall = time.perf_counter() - start
        assert summary.ok, summary.line()
        model_time = read_results(out)["wall_time"].sum()
    n = sweep.n_runs
    return {
        "engine": f"{engine} ({workers})",
        "timing": "warm" if warm else "end to end",
        "runs": n,
        "wall_s": wall,
        "runs_per_s": n / wall,
        "overhead_ms_per_run": 1000 * (wall * workers - model_time) / n,
        "load": os.getloadavg()[0],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=120, help="runs in the design")
    parser.add_argument("--n-iterations", type=int, default=1000, help="zero-sum iterations")
    parser.add_argument("--quick", action="store_true", help="30 runs of 300 iterations")
    parser.add_argument("--spin-ms", type=float, default=None, help="time SpinModel runs")
    parser.add_argument("--repeats", type=int, default=3, help="repeats (with --spin-ms)")
    parser.add_argument("--no-dask", action="store_true", help="with --spin-ms: no dask")
    args = parser.parse_args()
    if args.spin_ms is not None:
        spin(args.runs if args.runs != 120 else 4000, args.spin_ms, args.repeats, not args.no_dask)
        return
    if args.quick:
        args.runs, args.n_iterations = 30, 300
    logging.getLogger("distributed").setLevel(logging.ERROR)
    warnings.filterwarnings("ignore", message="Port .* is already in use")
    sweep = design(args.runs, args.n_iterations)
    print(
        f"design: {sweep.model} x {sweep.n_runs} runs, n_iterations={args.n_iterations}; "
        f"{os.cpu_count()} cores; load average {os.getloadavg()[0]:.2f}"
    )
    rows = []
    # serial is timed first and last: the machine is shared, and the two bracket the drift
    for engine, workers in [("serial", 1), ("processes", 2), ("dask", 2), ("serial", 1)]:
        for warm in (False, True) if engine != "serial" else (False,):
            rows.append(timed(sweep, engine, workers, warm))
            r = rows[-1]
            print(
                f"  {r['engine']:<14} {r['timing']:<11} {r['wall_s']:7.2f} s  "
                f"{r['runs_per_s']:7.1f} runs/s  overhead {r['overhead_ms_per_run']:6.2f} ms/run  "
                f"load {r['load']:.1f}",
                flush=True,
            )
    serial = (rows[0]["runs_per_s"] + rows[-1]["runs_per_s"]) / 2
    print(f"\nserial baseline: {serial:.1f} runs/s (mean of the first and last serial timing)")
    print("\n| engine | timing | runs/s | speedup vs serial | overhead (ms/run) | load |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['engine']} | {r['timing']} | {r['runs_per_s']:.1f} | "
            f"{r['runs_per_s'] / serial:.2f}x | {r['overhead_ms_per_run']:.2f} | {r['load']:.1f} |"
        )


if __name__ == "__main__":
    main()
