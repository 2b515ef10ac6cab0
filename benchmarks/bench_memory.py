"""Memory: what importing costs, a big mission's rows in memory against streamed to Parquet,
and the peak of ``abm reproduce`` over its whole process tree.

    .venv/bin/python benchmarks/bench_memory.py imports
    .venv/bin/python benchmarks/bench_memory.py stream [--robots 5000] [--steps 1000] [--repeat 1]
    .venv/bin/python benchmarks/bench_memory.py reproduce [--full] [--repeat 1]

``imports``: the peak RSS of a fresh interpreter after each import (``ru_maxrss``), so
the cost of each library is the difference between lines.

``stream``: ``abm run tracking -p n_robots=R --steps S --out F.parquet`` with and without
``--stream``, each in a fresh process: its peak RSS (``ru_maxrss`` of the child, from
``os.wait4``) and wall time, medians over ``--repeat``.

``reproduce``: ``abm reproduce [--quick]`` into a temporary folder, the process tree
sampled every 50 ms with psutil: the peak of the summed RSS (what ``top`` adds up: the
library code every process maps, the same pages, counted once per process), of the
summed PSS (each shared page split between all the processes that map it, those outside
the tree too: on a busy machine it reads low), and of the "tree" figure, the summed USS
(pages of one process only) plus the largest process's shared pages (RSS - USS): the
tree's own memory, the shared library pages counted once (an estimate: it assumes every
process maps the libraries the largest one maps, true of the report and its workers).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import psutil

ROOT = Path(__file__).resolve().parents[1]
IMPORTS = [
    "pass",
    "import numpy",
    "import pyarrow",
    "import pandas",
    "import scipy.optimize",
    "import numba",
    "import matplotlib.pyplot",
    "import mesa",
    "import abm",
    "import abm.cli",
    "import models.tracking",
    "import models.zero_sum.model, models.leaving_room.model, models.foraging.model",
]
MB = 1024 * 1024


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


def bench_imports() -> None:
    print(f"{'peak RSS':>9}  modules  statement")
    probe = (
        "import resource, sys; print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, "
        "len(sys.modules))"
    )
    for statement in IMPORTS:
        out = subprocess.run(
            [sys.executable, "-c", f"{statement}\n{probe}"],
            capture_output=True, text=True, check=True, env=_env(),
        ).stdout.split()  # fmt: skip
        print(f"{int(out[0]) / 1024:7.1f} MB  {int(out[1]):7d}  {statement}")


def _run_child(args: list[str]) -> tuple[float, float]:
    """(wall seconds, peak RSS in MB) of one child process."""
    start = time.perf_counter()
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, env=_env())
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode:
        raise SystemExit(f"{' '.join(args)} failed with exit code {proc.returncode}")
    return time.perf_counter() - start, usage.ru_maxrss / 1024


def bench_stream(robots: int, steps: int, repeat: int, chunk_rows: int) -> None:
    cmd = [sys.executable, "-m", "abm.cli", "run", "tracking", "-p", f"n_robots={robots}",
           "-p", f"max_seconds={steps}", "--seed", "1", "--overwrite"]  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "mission.parquet"
        ways = {
            "in memory": [*cmd, "--out", str(out)],
            "streamed": [*cmd, "--out", str(out), "--stream", "--chunk-rows", str(chunk_rows)],
        }
        results: dict[str, list[tuple[float, float]]] = {name: [] for name in ways}
        for _ in range(repeat):
            for name, args in ways.items():  # alternately, so that load hits both alike
                results[name].append(_run_child(args))
        agents = out.with_name("mission_agents.parquet")
        size = agents.stat().st_size / MB
    rows = robots * (steps + 1)
    print(f"tracking, {robots} robots, {steps} steps, agent rows collected every step "
          f"({rows:,} rows; agents file {size:.0f} MB); medians of {repeat}:")  # fmt: skip
    for name, runs in results.items():
        wall = statistics.median(r[0] for r in runs)
        rss = statistics.median(r[1] for r in runs)
        print(f"  {name:<10} peak RSS {rss:7.0f} MB   wall {wall:6.1f} s")


def _tree(root: psutil.Process) -> list[psutil.Process]:
    try:
        return [root, *root.children(recursive=True)]
    except psutil.NoSuchProcess:
        return []


def _role(p: psutil.Process, root: psutil.Process) -> str:
    """The report itself, a worker (its pid; forked by the forkserver, whose command line
    it keeps), or one of multiprocessing's helpers (its name)."""
    if p.pid == root.pid:
        return "report"
    cmd = " ".join(p.cmdline())
    if "resource_tracker" in cmd:
        return "resource_tracker"
    if "forkserver" in cmd and p.ppid() == root.pid:
        return "forkserver"
    return f"worker {p.pid}"


def _sample(root: psutil.Process, stop: threading.Event, peak: dict[str, float]) -> None:
    while not stop.is_set():
        rss = pss = uss = shared = 0
        procs = _tree(root)
        for p in procs:
            try:
                info = p.memory_full_info()
                role = _role(p, root)
            except (psutil.NoSuchProcess, psutil.AccessDenied):
                continue
            rss += info.rss
            pss += info.pss
            uss += info.uss
            shared = max(shared, info.rss - info.uss)
            old = peak["each"].get(role, (0.0, 0.0))
            peak["each"][role] = (max(old[0], info.rss / MB), max(old[1], info.pss / MB))
        peak["rss"] = max(peak["rss"], rss / MB)
        peak["pss"] = max(peak["pss"], pss / MB)
        peak["tree"] = max(peak["tree"], (uss + shared) / MB)
        peak["procs"] = max(peak["procs"], len(procs))
        stop.wait(0.05)


def bench_reproduce(full: bool, repeat: int) -> None:
    rows = []
    for _ in range(repeat):
        with tempfile.TemporaryDirectory() as tmp:
            args = [sys.executable, "-m", "abm.cli", "reproduce", "--out", tmp, "--no-progress"]
            if not full:
                args.append("--quick")
            start = time.perf_counter()
            proc = psutil.Popen(args, stdout=subprocess.DEVNULL, env=_env())
            peak: dict[str, Any] = {"rss": 0.0, "pss": 0.0, "tree": 0.0, "procs": 0, "each": {}}
            stop = threading.Event()
            sampler = threading.Thread(target=_sample, args=(proc, stop, peak))
            sampler.start()
            code = proc.wait()
            stop.set()
            sampler.join()
            if code:
                raise SystemExit(f"abm reproduce failed with exit code {code}")
            rows.append((time.perf_counter() - start, peak))
    name = "full" if full else "--quick"
    print(f"abm reproduce {name} (medians of {repeat}; process tree sampled every 50 ms):")
    print(f"  peak summed RSS {statistics.median(r[1]['rss'] for r in rows):6.0f} MB, "
          f"peak summed PSS {statistics.median(r[1]['pss'] for r in rows):6.0f} MB, "
          f"peak tree {statistics.median(r[1]['tree'] for r in rows):6.0f} MB, "
          f"up to {max(r[1]['procs'] for r in rows)} processes, "
          f"wall {statistics.median(r[0] for r in rows):5.1f} s")  # fmt: skip
    each = rows[-1][1]["each"]
    print("  peak RSS / PSS of each process (last run): "
          + ", ".join(f"{role} {rss:.0f} / {pss:.0f} MB"
                      for role, (rss, pss) in sorted(each.items())))  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="what", required=True)
    sub.add_parser("imports")
    st = sub.add_parser("stream")
    st.add_argument("--robots", type=int, default=5000)
    st.add_argument("--steps", type=int, default=1000)
    st.add_argument("--chunk-rows", type=int, default=250_000)
    st.add_argument("--repeat", type=int, default=1)
    rp = sub.add_parser("reproduce")
    rp.add_argument("--full", action="store_true")
    rp.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args()
    if args.what == "imports":
        bench_imports()
    elif args.what == "stream":
        bench_stream(args.robots, args.steps, args.repeat, args.chunk_rows)
    else:
        bench_reproduce(args.full, args.repeat)


if __name__ == "__main__":
    main()
