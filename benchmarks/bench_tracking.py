"""Speed of the target-tracking model (Algorithm 4): robot-steps, full steps, missions.

Run: .venv/bin/python benchmarks/bench_tracking.py
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "models"))

from tracking_reference import ReferenceTracking  # noqa: E402

from models.tracking import TargetTrackingModel  # noqa: E402


def swarm(n: int, seed: int = 0) -> TargetTrackingModel:
    """A model with all n robots already out, scattered near the base (no collection)."""
    model = TargetTrackingModel(n_robots=n, shot_model="eq46", rng=seed, collect_every=0)
    for robot in model.robots:  # all out at once (their launch events then do nothing)
        robot.launch()
    scatter = np.random.default_rng(seed).normal(scale=3.0, size=(n, 2))
    model.space.agent_positions[:] = scatter
    return model


def per_robot_step_us(n: int, steps: int) -> tuple[float, float]:
    model = swarm(n)
    model.step()  # warm up
    active = int(model._active.sum())
    t = time.perf_counter()
    for _ in range(steps):
        model.step()
    dt = (time.perf_counter() - t) / steps
    return dt / active * 1e6, dt * 1e3


def missions_per_second(n: int, runs: int, collect_every: int) -> float:
    t = time.perf_counter()
    for seed in range(runs):
        TargetTrackingModel(
            n_robots=n, shot_model="eq47", rng=seed, collect_every=collect_every
        ).run()
    return runs / (time.perf_counter() - t)


def reference_speedup(n: int, steps: int) -> tuple[float, float]:
    model = swarm(n)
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


def main() -> None:
    print("TargetTrackingModel benchmarks (calibrated reading, one core)")
    for n, steps in ((20, 400), (200, 40), (1000, 10)):
        us, ms = per_robot_step_us(n, steps)
        print(f"  N={n:5d}: {us:6.1f} us per robot-step   ({ms:7.2f} ms per full step)")
    print("  targets: <= 20 us per robot-step at N=20; <= 20 ms per step at 1000 active")
    for n in (10, 20, 50):
        fast = missions_per_second(n, 20, 0)
        full = missions_per_second(n, 10, 1)
        print(
            f"  Table 7 setup (eq47) N={n}: {fast:6.1f} missions/s without collection, "
            f"{full:6.1f} with per-step DataCollector"
        )
    ref_ms, speedup = reference_speedup(200, 5)
    print(
        f"  N=200: reference {ref_ms:.1f} ms per step, model {speedup:.0f}x faster (target >= 10x)"
    )


if __name__ == "__main__":
    main()
