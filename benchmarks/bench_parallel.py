"""One big tracking mission on every core: the step's pair terms on threads against the serial
kernel, the scaling of a step with N, memory per robot, and the parallel kernel's compile.

Run: .venv/bin/python benchmarks/bench_parallel.py [--sizes 10,100,1000,5000,20000]
[--repeats 7] [--speedup-only] [--no-compile] [--no-rss]

- the host's ceiling, in the same repeats as the speed-up: two independent halves of
  compiled work on two threads against one (:class:`HostCeiling`: nothing shared, no
  meeting), and the step's speed-up as a fraction of it;
- the speed-up: one huddled step (benchmarks/bench_tracking.py's huddle: all N robots out,
  mean nearest-neighbour distance ~0.3), the serial kernel and the parallel one
  (``swarm.threads``) timed in turn in each repeat on the same state, wall time; the ratio
  is the median of the per-repeat ratios (what to compare: the machine is shared);
- the scaling curve: the median step time of each path at each N;
- memory per robot: the bytes of the swarm's arrays (``Swarm``) over N, and what a fresh
  process's resident memory grows by when it makes and runs a 30-step mission at a few N up
  to MAX_ROBOTS with collection off (the model held; the imports' peak does not hide it);
- the first compile of the parallel kernel: a fresh process with an empty numba cache runs
  one short mission on the serial path, then one on the parallel path (the second's time
  is the parallel kernel's compile and load, the first's the serial one's).

Every result is printed with the load average (``os.getloadavg``): with other work on the
cores, the threads wait for each other at every robot and the speed-up falls (below 1
under heavy load).
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_tracking import huddle  # noqa: E402

from abm.core.threads import available_threads  # noqa: E402
from models.tracking import model as tracking_model  # noqa: E402
from models.tracking.kernel import Swarm  # noqa: E402

SIZES = (10, 20, 50, 100, 200, 500, 1000, 2000, 5000, 10000, 20000)


def load() -> str:
    return "load {:.2f} {:.2f} {:.2f}".format(*os.getloadavg())


def big_huddle(n: int):
    """bench_tracking's huddle, also above the model's MAX_ROBOTS (lifted for the call: the
    kernel itself has no cap)."""
    cap = tracking_model.MAX_ROBOTS
    tracking_model.MAX_ROBOTS = max(cap, n)
    try:
        return huddle(n)
    finally:
        tracking_model.MAX_ROBOTS = cap


def step_times(
    n: int, repeats: int, threads: int, budget: float = 20.0, each=None
) -> tuple[list[float], list[float]]:
    """Wall seconds of one huddled step, serial then parallel in each repeat (same state);
    fewer repeats (3 at least) once they took ``budget`` seconds (a loaded machine).
    ``each``: called once in each timed repeat, between the two paths."""
    model = big_huddle(n)
    sw = model.swarm
    saved = sw.positions.copy(), sw.table.copy(), sw.flags.copy(), sw.near.copy()
    model.rng.random(out=sw.draws)
    serial, parallel = [], []
    start = time.perf_counter()
    paths = ((None, serial), (threads, parallel)) if threads else ((None, serial),)
    for k in range(repeats + 1):  # the first repeat loads the kernels (not counted)
        if k > 3 and time.perf_counter() - start > budget:
            break
        for path, times in paths:
            if k and each is not None and times is parallel:
                each()
            sw.positions[:], sw.table[:], sw.flags[:], sw.near[:] = saved
            sw.threads = path
            t = time.perf_counter()
            sw.step()
            if k:
                times.append(time.perf_counter() - t)
    return serial, parallel


def speedup(
    n: int, repeats: int, threads: int, each=None
) -> tuple[float, float, float, int, float, float]:
    """(median ratio, its min, max, repeats, serial ms, parallel ms) of one huddled step."""
    serial, parallel = step_times(n, repeats, threads, each=each)
    if not parallel:  # the serial kernel alone (threads 0)
        return math.nan, math.nan, math.nan, len(serial), statistics.median(serial) * 1e3, math.nan
    ratios = [s / p for s, p in zip(serial, parallel, strict=True)]
    return (statistics.median(ratios), min(ratios), max(ratios), len(ratios),
            statistics.median(serial) * 1e3, statistics.median(parallel) * 1e3)  # fmt: skip


def sums_speedup(n: int, repeats: int = 7, turns: int = 3000) -> tuple[float, float, float]:
    """(serial us, pooled us, ratio) of a robot's two sums alone (``neighbour_gradient`` then
    ``cooperation_sums`` at each robot of a huddle in turn), medians of ``repeats``: the
    sums without the rest of a step."""
    from numba import njit

    from abm.core.spin import SpinPool
    from models.tracking import sums as S

    model = big_huddle(n)
    sw = model.swarm
    near = np.ascontiguousarray(np.vstack([sw.positions.T, np.ones((1, n))]))
    work = np.zeros((2, 4, n))
    kr = float(sw.params["kr"])
    pool = SpinPool(S.pair_worker, (S.pool_totals(n, 2), near, work), 2)
    arrays = (pool.ctrl, pool.args[0])

    @njit
    def turns_of(near, w, kr, turns, pool):
        acc = 0.0
        for r in range(turns):
            i = r % near.shape[1]
            near[2, i] = 0.0
            if pool is None:
                sx, sy = S.neighbour_gradient(near, near[0, i], near[1, i], kr, w)
                up, down = S.cooperation_sums(near, near[0, i], near[1, i], 0.6, 0.8, kr, w)
            else:
                sx, sy = S.neighbour_gradient(near, near[0, i], near[1, i], kr, w, pool)
                up, down = S.cooperation_sums(near, near[0, i], near[1, i], 0.6, 0.8, kr, w,
                                              pool)  # fmt: skip
            near[2, i] = 1.0
            acc += sx + sy + up + down
        return acc

    try:
        assert turns_of(near, work[0], kr, 50, None) == turns_of(near, work[0], kr, 50, arrays)
        serial, pooled = [], []
        for _ in range(repeats):
            for path, times in ((None, serial), (arrays, pooled)):
                t = time.perf_counter()
                turns_of(near, work[0], kr, turns, path)
                times.append((time.perf_counter() - t) / turns * 1e6)
    finally:
        pool.close()
    s_us, p_us = statistics.median(serial), statistics.median(pooled)
    return s_us, p_us, s_us / p_us


class HostCeiling:
    """What the host itself allows two threads at a moment: two independent halves of
    compiled work (the step's exponential over a row of ``n`` in cache, ``reps`` times), one
    thread each, against both on one thread. Nothing shared and no meeting, so the ratio is
    the ceiling of any step on this host (turbo, a sibling's load, steal), and it moves
    from minute to minute on these shared machines."""

    def __init__(self, n: int = 2500, reps: int = 2000):
        from numba import njit

        from models.tracking.sums import vexp

        @njit(nogil=True, error_model="numpy")
        def work(a, out, reps):
            for _ in range(reps):
                for j in range(a.shape[0]):
                    out[j] = vexp(-a[j] * a[j]) * a[j]

        self.work, self.reps = work, reps
        self.a = [np.random.default_rng(k).random(n) for k in (0, 1)]
        self.out = [np.zeros(n), np.zeros(n)]
        work(self.a[0], self.out[0], 1)

    def ratio(self) -> float:
        import threading

        work, a, out, reps = self.work, self.a, self.out, self.reps
        t = time.perf_counter()
        work(a[0], out[0], reps)
        work(a[1], out[1], reps)
        one = time.perf_counter() - t
        t = time.perf_counter()
        other = threading.Thread(target=work, args=(a[1], out[1], reps))
        other.start()
        work(a[0], out[0], reps)
        other.join()
        return one / (time.perf_counter() - t)


def bytes_per_robot(n: int = 1000) -> float:
    """The swarm's arrays (positions, near, table, flags, draws, a one-point track, work,
    log, shot traits, courage by robots left) in bytes per robot."""
    sw = Swarm(n, True)
    arrays = (sw.positions, sw.near, sw.table, sw.flags, sw.draws, sw.track, sw.track_len,
              sw.work, sw.log, sw.shot_traits, sw.courage_left)  # fmt: skip
    return sum(a.nbytes for a in arrays) / n


_RSS = """
import sys
from models.tracking import TargetTrackingModel


def rss():
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("VmRSS"))


n = int(sys.argv[1])
TargetTrackingModel(n_robots=10, rng=0, collect_every=0, max_seconds=3, threads=1).run()
before = rss()  # the imports and the kernels loaded
model = TargetTrackingModel(n_robots=n, rng=0, collect_every=0, max_seconds=30, threads=1)
model.run()
print(before, rss())
"""


def rss_mb(n: int) -> tuple[float, float]:
    """(resident MB before the mission, after it) of a fresh process running one 30-step
    mission of ``n`` robots with collection off, its model still held: the difference is
    what the model itself holds (its Mesa agents, the space, the swarm's arrays)."""
    out = subprocess.run([sys.executable, "-c", _RSS, str(n)], capture_output=True, text=True,
                         check=True, cwd=ROOT)  # fmt: skip
    before, after = map(int, out.stdout.split()[-2:])
    return before / 1024, after / 1024


_COMPILE = """
import time
t = time.perf_counter()
from models.tracking import TargetTrackingModel
for threads in (1, 2):
    t = time.perf_counter()
    TargetTrackingModel(n_robots=40, rng=0, collect_every=0, max_seconds=5, threads=threads).run()
    print(time.perf_counter() - t)
"""


def compile_seconds() -> tuple[float, float]:
    """(serial, parallel) first-mission seconds in a fresh process with an empty cache."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache, "PYTHONPATH": str(ROOT)}
        out = subprocess.run([sys.executable, "-c", _COMPILE], capture_output=True, text=True,
                             check=True, cwd=ROOT, env=env)  # fmt: skip
    serial, parallel = map(float, out.stdout.split())
    return serial, parallel


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default=",".join(map(str, SIZES)))
    parser.add_argument("--repeats", type=int, default=7, help="timed steps at N = 5,000")
    parser.add_argument("--speedup-only", action="store_true", help="N = 5,000 only")
    parser.add_argument("--no-compile", action="store_true", help="skip the compile timing")
    parser.add_argument("--no-rss", action="store_true", help="skip the peak RSS runs")
    more = "above this N time the serial kernel alone (a loaded machine)"
    parser.add_argument("--parallel-up-to", type=int, default=10**9, help=more)
    parser.add_argument("--skip-speedup", action="store_true", help="no N = 5,000 line")
    args = parser.parse_args()
    threads = available_threads()
    print(f"threads {threads}; {load()}")
    if threads < 2:
        sys.exit("one thread available (NUMBA_NUM_THREADS): nothing to compare")
    if not args.skip_speedup:
        host, ceilings = HostCeiling(), []
        ratio, lo, hi, k, s_ms, p_ms = speedup(
            5000, args.repeats, threads, each=lambda: ceilings.append(host.ratio())
        )
        print(
            f"N = 5,000, one huddled step: serial {s_ms:.1f} ms, {threads} threads {p_ms:.1f} ms,"
            f" speed-up {ratio:.2f}x (repeats {lo:.2f}-{hi:.2f}, {k}); {load()}"
        )
        c = statistics.median(ceilings)
        print(
            f"  the host's ceiling in the same repeats (two independent halves of compiled work"
            f" on 2 threads): {c:.2f}x ({min(ceilings):.2f}-{max(ceilings):.2f}); the step"
            f" reached {ratio / c:.2f} of it"
        )
        s_us, p_us, r = sums_speedup(5000)
        print(
            f"N = 5,000, a robot's two sums alone: serial {s_us:.2f} us, pooled on 2 threads"
            f" {p_us:.2f} us, speed-up {r:.2f}x; {load()}"
        )
    if args.speedup_only:
        return
    print("step time against N (medians; ms): N, serial, parallel, speed-up")
    for n in map(int, args.sizes.split(",")):
        repeats = max(3, min(300, 2 * 10**8 // (n * n)))
        on = threads if n <= args.parallel_up_to else 0
        ratio, lo, hi, k, s_ms, p_ms = speedup(n, repeats, on)
        print(
            f"  {n:6d} {s_ms:10.3f} {p_ms:10.3f} {ratio:6.2f}x ({lo:.2f}-{hi:.2f}, {k})  {load()}"
        )
    print(f"swarm arrays: {bytes_per_robot():.0f} bytes per robot")
    if not args.no_rss:
        grown = {}
        for n in (100, 1000, 5000, 10000):
            before, after = rss_mb(n)
            grown[n] = after - before
            print(f"  RSS of a 30-step mission, N = {n}: {before:.0f} MB before, {after:.0f} after")
        per = (grown[10000] - grown[100]) * 2**20 / 9900
        print(f"  the model's resident bytes per robot (N = 100 -> 10,000): {per:.0f}")
    if not args.no_compile:
        serial, parallel = compile_seconds()
        print(
            f"first mission, empty cache: serial {serial:.1f} s, then parallel {parallel:.1f} s"
            f"  {load()}"
        )
    print(load())


if __name__ == "__main__":
    main()
