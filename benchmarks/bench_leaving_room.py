"""Speed of the leaving-room model (Algorithm 3): one run, one step, the report's and the
reading explorer's workloads, compiled against the plain reference it replaced.

Run: .venv/bin/python benchmarks/bench_leaving_room.py [--repeats 5]

Medians of repeated timings in one process (the machine is shared: compare the ratios of
one run). "before" is tests/models/leaving_room_reference.py, the plain Python model the
kernel replaced (same frames, pinned by tests/models/test_leaving_room_kernel.py); "after"
is models.leaving_room.LeavingRoomModel. A fresh process's kernel load (numba cache) is
timed on its own.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from itertools import product
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "models"))

from leaving_room_reference import ReferenceRoomModel  # noqa: E402

from analysis.leaving_room import READINGS  # noqa: E402
from models.leaving_room import LeavingRoomModel  # noqa: E402

MODELS = {"before": ReferenceRoomModel, "after": LeavingRoomModel}
#: The explorer's choices for the room (analysis/readings.py), 100 games per run.
EXPLORER = [
    {"conflict": c, "moves": m, "carry_traits": carry}
    for c, m, carry in product(
        ("all", "colliding", "pairs"), ("sequential", "simultaneous"), (True, False)
    )
]


def median_s(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def one_run(cls) -> None:
    """One 100-game run of the literal reading (seed 1), its metrics and games table."""
    m = cls(rng=1)
    m.run()
    return m.games


def steps(cls, n: int = 200) -> None:
    """n seconds through step() (Mesa's event loop), as the page and mesa.batch_run do."""
    m = cls(rng=1)
    for _ in range(n):
        m.step()


def report_section(cls, seeds: int) -> None:
    """The runs of the report's leaving-room section (analysis/leaving_room.py): every
    reading over the seeds, 100 games each, metrics and games table."""
    for params in READINGS.values():
        for seed in range(seeds):
            m = cls(**params, rng=seed)
            m.run()
            _ = m.games


def explorer(cls, replications: int) -> None:
    """The reading explorer's room runs: 12 readings x replications, 100 games, metrics."""
    for params in EXPLORER:
        for seed in range(replications):
            cls(**params, rng=seed).run()


def fresh_process_s() -> float:
    """A new interpreter: import the model, load the compiled kernel from cache, one game."""
    code = (
        "import time;t=time.perf_counter();from models.leaving_room import LeavingRoomModel;"
        "LeavingRoomModel(n_games=1,rng=0).run();print(time.perf_counter()-t)"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    return float(out.stdout.strip())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    r = args.repeats
    one_run(LeavingRoomModel)  # compile or load once
    rows = []
    for label, fn, reps in (
        ("one run (100 games, ~1000 s)", one_run, r),
        ("200 steps via step()", steps, r),
        (
            "report section, --quick (6 readings x 4 seeds)",
            lambda c: report_section(c, 4),
            max(1, r // 2),
        ),
        ("explorer, --quick (12 readings x 3 seeds)", lambda c: explorer(c, 3), max(1, r // 2)),
    ):
        t = {k: median_s(lambda c=cls, f=fn: f(c), reps) for k, cls in MODELS.items()}
        rows.append((label, t["before"], t["after"]))
    print(f"{'workload':<50} {'before':>10} {'after':>10} {'speed-up':>9}")
    for label, before, after in rows:
        print(f"{label:<50} {before * 1e3:>8.1f}ms {after * 1e3:>8.2f}ms {before / after:>8.1f}x")
    steps_before, steps_after = rows[1][1] / 200, rows[1][2] / 200
    m = LeavingRoomModel(rng=1)
    per_second = median_s(m.run, 1) / m.steps
    print(
        f"per second: step() {steps_before * 1e6:.0f} -> {steps_after * 1e6:.1f} us; "
        f"inside run() {per_second * 1e6:.2f} us (run incl. metrics / {m.steps} s)"
    )
    print(f"fresh process, import + kernel from cache + 1 game: {fresh_process_s():.2f} s")


if __name__ == "__main__":
    main()
