"""Speed of the target-tracking model (Algorithm 4): missions, single steps against N, the
compiled kernel's cache, and the plain reference.

Run: .venv/bin/python benchmarks/bench_tracking.py [--plot docs/tracking-step-time.png]

Medians of repeated timings in one process (the machine is shared: compare ratios within a
run). The O(N^2) floor is the measured cost of the arithmetic a step cannot avoid: for each
of the N^2 ordered robot pairs, the two exponentials of the neighbour sums (eq. 38 at p and
the E3 sums at p +- u), timed as a bare compiled loop.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from numba import njit

from models.tracking import TargetTrackingModel
from models.tracking.kernel import vexp
from models.tracking.reference import ReferenceTracking

ROOT = Path(__file__).resolve().parents[1]

STEP_SIZES = (20, 50, 100, 200, 500, 1000, 2000, 5000)


def huddle(n: int, seed: int = 0) -> TargetTrackingModel:
    """All n robots out, in a Gaussian huddle with mean nearest-neighbour distance ~0.3."""
    model = TargetTrackingModel(n_robots=n, shot_model="eq46", rng=seed, collect_every=0)
    for robot in model.robots:  # all out at once (their launch events then do nothing)
        robot.launch()
    scale = 0.3 * np.sqrt(n) / 2.0
    model.space.agent_positions[:] = np.random.default_rng(seed).normal(scale=scale, size=(n, 2))
    return model


def step_ms(n: int, repeats: int) -> float:
    """Median time of one compiled step of n huddled active robots, state reset each time."""
    model = huddle(n)
    sw = model.swarm
    saved = sw.positions.copy(), sw.table.copy(), sw.flags.copy(), sw.near.copy()
    times = []
    for _ in range(repeats):
        sw.positions[:], sw.table[:], sw.flags[:], sw.near[:] = saved
        model.rng.random(out=sw.draws)
        t = time.perf_counter()
        sw.step()
        times.append(time.perf_counter() - t)
    return statistics.median(times) * 1e3


@njit(cache=True, fastmath=True, error_model="numpy")
def _pair_floor(x: np.ndarray, y: np.ndarray) -> float:
    total = 0.0
    for i in range(x.shape[0]):
        for j in range(x.shape[0]):
            dx = x[j] - x[i]
            dy = y[j] - y[i]
            total += vexp(-0.03 * (dx * dx + dy * dy)) + vexp(0.06 * (dx * 0.6 + dy * 0.8))
    return total


def floor_ns_per_pair(n: int = 1000) -> float:
    x, y = np.random.default_rng(0).normal(size=(2, n))
    _pair_floor(x, y)
    times = []
    for _ in range(7):
        t = time.perf_counter()
        _pair_floor(x, y)
        times.append(time.perf_counter() - t)
    return statistics.median(times) / n**2 * 1e9


def mission_ms(n: int, runs: int, collect_every: int, reading: str = "calibrated") -> float:
    times = []
    for seed in range(runs):
        t = time.perf_counter()
        TargetTrackingModel(
            n_robots=n, shot_model="eq47", rng=seed, collect_every=collect_every, reading=reading
        ).run()
        times.append(time.perf_counter() - t)
    return statistics.median(times) * 1e3


def fresh_process_s() -> tuple[float, float]:
    """(import, first 20-robot mission) seconds in a new interpreter, the kernels cached."""
    code = (
        "import time; t = time.perf_counter();"
        "from models.tracking import TargetTrackingModel as M; i = time.perf_counter() - t;"
        "t = time.perf_counter(); M(n_robots=20, shot_model='eq47', rng=0).run();"
        "print(i, time.perf_counter() - t)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT
    )
    imp, first = map(float, out.stdout.split())
    return imp, first


def reference_ratio(n: int, steps: int) -> tuple[float, float]:
    huddle(n).step()  # every kernel a step calls loaded (from numba's cache) before timing
    model = huddle(n)
    ref = ReferenceTracking(n_robots=n, shot_model="eq46", seed=0)
    t_model = t_ref = 0.0
    for _ in range(steps):
        ref.load_state(model)
        t = time.perf_counter()
        ref.step()
        t_ref += time.perf_counter() - t
        t = time.perf_counter()
        model.step()
        t_model += time.perf_counter() - t
    return t_ref / steps * 1e3, t_ref / t_model


def plot(sizes, ms, floor_ns, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = np.array(sizes, dtype=float)
    fig, ax = plt.subplots(figsize=(6, 4.2), layout="constrained")
    ax.loglog(n, ms, "o-", label="one compiled step (huddled, all active)")
    ax.loglog(n, floor_ns * n**2 * 1e-6, "k--", label=f"O(N^2) floor: N^2 x {floor_ns:.2f} ns")
    ax.set(xlabel="robots N", ylabel="ms per step", title="Tracking step time against N")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.savefig(path, dpi=120)
    print(f"  plot: {path}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plot", type=Path, help="save the step-time-vs-N plot here")
    args = parser.parse_args()

    imp, first = fresh_process_s()
    print("TargetTrackingModel benchmarks (compiled kernel, one core)")
    print(f"  fresh process: import {imp:.2f} s, first mission {first:.3f} s (target < 0.3 s)")
    mission_ms(20, 5, 0)  # warm up
    off, on = mission_ms(20, 60, 0), mission_ms(20, 60, 1)
    print(f"  20-robot eq47 mission: {off:.2f} ms collection off, {on:.2f} ms per-step collection")
    print("    (targets <= 1 ms and <= 2 ms)")
    lit = mission_ms(20, 30, 0, "literal")
    print(f"  same, literal reading (retraced homecoming, longer missions): {lit:.2f} ms")

    floor_ns = floor_ns_per_pair()
    sizes, ms = [], []
    for n in STEP_SIZES:
        ms.append(step_ms(n, repeats=max(5, min(400, 4_000_000 // n**2))))
        sizes.append(n)
        floor = floor_ns * n**2 * 1e-6
        print(f"  one step, N={n:5d}: {ms[-1]:9.3f} ms   (O(N^2) floor {floor:8.3f} ms)")
    print("    (targets: N=200 <= 0.2 ms, N=1000 <= 4 ms)")
    if args.plot:
        plot(sizes, ms, floor_ns, args.plot)

    ref_ms, ratio = reference_ratio(200, 3)
    print(f"  N=200: plain reference {ref_ms:.0f} ms per step, compiled model {ratio:.0f}x faster")


if __name__ == "__main__":
    main()
