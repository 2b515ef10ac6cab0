"""``abm reproduce`` end to end: where its wall time goes, per section and outside them.

Run: .venv/bin/python benchmarks/bench_report.py [--runs 3] [--full] [--profile FILE]

Each run is a fresh ``python -m abm.cli reproduce [--quick] --no-progress`` process (as a
user types it), timed from start to exit; its process tree's CPU time is summed by polling
it with psutil (every pid's last reading, workers included). The report writes
``timings.json`` beside report.md: each section's wall and CPU seconds (in the worker that
ran it), each worker's CPU seconds (how evenly the sections were packed), the time to
load the sections, and the report's own wall time; "outside" is the
end-to-end time minus the report's (Python's start, the ``abm`` command's imports, exit).
Printed: medians over the runs (quick: default 3 runs; ``--full``: the full report, default
1 run) and the load average before and after, since other work on the machine slows
everything. ``--profile FILE`` instead runs one report in this process under cProfile and
prints the parent's 25 most costly calls by cumulative time (the sections' own work is in
their worker processes: ``--engine serial`` profiles it all in this process).
``--source DIR`` runs another source tree's report instead (e.g. an earlier revision
extracted with ``git archive``, its numba cache warmed), for a comparison in one session:
end to end and the process tree's CPU (a tree without timings.json gives no sections).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def one_run(quick: bool, out: Path, engine: str, source: Path = ROOT) -> dict:
    import psutil

    cmd = [sys.executable, "-m", "abm.cli", "reproduce", "--out", str(out), "--no-progress"]
    cmd += ["--quick"] if quick else []
    env = {**os.environ, "PYTHONPATH": str(source)}
    if engine != "processes":
        cmd = [sys.executable, "-c", _SERIAL, str(out), str(quick), engine]
    start = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=source, env=env, stdout=subprocess.DEVNULL)
    cpu: dict[int, float] = {}
    root = psutil.Process(proc.pid)
    while proc.poll() is None:
        try:
            for p in [root, *root.children(recursive=True)]:
                with _gone():
                    t = p.cpu_times()
                    cpu[p.pid] = t.user + t.system
        except psutil.Error:
            pass
        time.sleep(0.1)
    wall = time.perf_counter() - start
    if proc.returncode:
        raise SystemExit(f"the report failed (exit {proc.returncode})")
    if not (out / "timings.json").exists():  # a source tree before timings.json
        return {"end_to_end": wall, "tree_cpu": sum(cpu.values())}
    timings = json.loads((out / "timings.json").read_text())
    return {"end_to_end": wall, "tree_cpu": sum(cpu.values()), **timings}


_SERIAL = """
import sys
from abm.report import run_reproduce
run_reproduce(sys.argv[1], quick=sys.argv[2] == "True", progress=False, engine=sys.argv[3])
"""


class _gone:
    def __enter__(self):
        return self

    def __exit__(self, kind, exc, tb):
        import psutil

        return kind is not None and issubclass(kind, psutil.Error)


def profile(quick: bool, engine: str, path: str) -> None:
    import cProfile
    import pstats

    from abm.report import run_reproduce

    with tempfile.TemporaryDirectory() as tmp:
        prof = cProfile.Profile()
        prof.runcall(run_reproduce, tmp, quick=quick, progress=False, engine=engine)
    prof.dump_stats(path)
    pstats.Stats(path).sort_stats("cumulative").print_stats(25)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--full", action="store_true", help="the full report (default: --quick)")
    ap.add_argument("--runs", type=int, default=None, help="runs (default 3 quick, 1 full)")
    ap.add_argument("--engine", default="processes", help="processes (default) or serial")
    ap.add_argument("--profile", metavar="FILE", help="one run in this process under cProfile")
    ap.add_argument(
        "--out", type=Path, help="write the runs' report here (default: a temporary folder)"
    )
    ap.add_argument(
        "--source", type=Path, default=ROOT, help="the source tree to run (default: this one)"
    )
    args = ap.parse_args()
    quick = not args.full
    if args.profile:
        profile(quick, args.engine, args.profile)
        return
    runs = args.runs or (3 if quick else 1)
    load = os.getloadavg()[0]
    results = []
    for _ in range(runs):
        with tempfile.TemporaryDirectory() as tmp:
            results.append(one_run(quick, args.out or Path(tmp), args.engine, args.source))
    med = statistics.median
    mode = "--quick" if quick else "(full)"
    after = os.getloadavg()[0]
    print(
        f"abm reproduce {mode}, engine {args.engine}, {runs} run(s), {os.cpu_count()} cores, "
        f"load average {load:.1f} before, {after:.1f} after"
    )
    e2e = med(r["end_to_end"] for r in results)
    cpu = med(r["tree_cpu"] for r in results)
    if "wall" not in results[0]:
        print(f"end to end {e2e:.1f} s; CPU of the process tree {cpu:.1f} s ({args.source})")
        return
    wall = med(r["wall"] for r in results)
    each = ", ".join(f"{r['end_to_end']:.1f}" for r in results)
    loading = med(r["load"] for r in results)
    outside = e2e - wall
    print(
        f"end to end {e2e:.1f} s (runs: {each}); the report {wall:.1f} s, of which loading "
        f"the sections {loading:.1f} s; outside it (start, imports, exit) {outside:.1f} s"
    )
    print(f"CPU of the process tree {cpu:.1f} s")
    if results[0].get("workers"):
        busiest = med(r["workers"][0] for r in results)
        least = med(r["workers"][-1] for r in results)
        print(f"sections' CPU per worker: busiest {busiest:.1f} s, least busy {least:.1f} s")
    print(f"{'section':<18}{'wall s':>8}{'CPU s':>8}")
    for name in results[0]["sections"]:
        w = med(r["sections"][name] for r in results)
        c = med(r["cpu"][name] for r in results)
        print(f"{name:<18}{w:>8.1f}{c:>8.1f}")
    sums = [sum(r["sections"].values()) for r in results], [sum(r["cpu"].values()) for r in results]
    print(f"{'sections in all':<18}{med(sums[0]):>8.1f}{med(sums[1]):>8.1f}")


if __name__ == "__main__":
    main()
