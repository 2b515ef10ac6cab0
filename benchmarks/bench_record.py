"""The kernels' parameters as a named record (issue 29) against the numbered float vector of
an earlier revision, in one process, timing by timing interleaved.

Run: .venv/bin/python benchmarks/bench_record.py [--baseline REV] [--reps 300]

The baseline's ``models/tracking`` and ``models/leaving_room`` are extracted (``git
archive``) into ``benchmarks/.baseline/record-REV`` under the package names
``old_tracking`` and ``old_room`` (their imports renamed), so that both kernels load in one
interpreter; each timing alternates old and new (old first in even repetitions). Printed:
the minimum (the least disturbed on a shared machine) and the median of each, and their
ratios new / old: a 20-robot eq. 47 mission (``run()``; ``step()`` to the end), one step of
1,000 huddled robots, the mission's construction, compiled run and metrics apart, and 20
games of the leaving room.
"""

from __future__ import annotations

import argparse
import importlib
import statistics
import subprocess
import sys
import tarfile
import time
from io import BytesIO
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_BASELINE = "a908e4e"  # main when issue 29's round began
PACKAGES = {"models/tracking": "old_tracking", "models/leaving_room": "old_room"}


def extract(rev: str) -> Path:
    """The baseline's two scenario packages, renamed, in benchmarks/.baseline/record-REV."""
    out = ROOT / "benchmarks" / ".baseline" / f"record-{rev}"
    if not (out / "old_room" / "kernel.py").exists():
        data = subprocess.run(
            ["git", "archive", rev, *PACKAGES], cwd=ROOT, capture_output=True, check=True
        ).stdout
        with tarfile.open(fileobj=BytesIO(data)) as tar:
            for member in tar.getmembers():
                if not member.isfile() or not member.name.endswith(".py"):
                    continue
                folder = next(p for p in PACKAGES if member.name.startswith(p + "/"))
                text = tar.extractfile(member).read().decode()
                for old, new in PACKAGES.items():
                    text = text.replace(old.replace("/", "."), new)
                path = out / PACKAGES[folder] / member.name[len(folder) + 1 :]
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_text(text)
    return out


def huddled_step(model_module, n: int):
    model = model_module.TargetTrackingModel(n_robots=n, shot_model="eq46", rng=0, collect_every=0)
    for robot in model.robots:
        robot.launch()
    scale = 0.3 * np.sqrt(n) / 2.0
    model.space.agent_positions[:] = np.random.default_rng(0).normal(scale=scale, size=(n, 2))
    sw = model.swarm
    saved = sw.positions.copy(), sw.table.copy(), sw.flags.copy(), sw.near.copy()

    def step() -> float:
        sw.positions[:], sw.table[:], sw.flags[:], sw.near[:] = saved
        model.rng.random(out=sw.draws)
        t = time.perf_counter()
        sw.step()
        return time.perf_counter() - t

    return step


def mission_parts(model_module, seed: int) -> tuple[float, ...]:
    """(construction, compiled run, metrics, stepped mission) seconds."""
    t0 = time.perf_counter()
    m = model_module.TargetTrackingModel(n_robots=20, shot_model="eq47", rng=seed)
    t1 = time.perf_counter()
    m.run()
    t2 = time.perf_counter()
    m.mission_metrics()
    t3 = time.perf_counter()
    s = model_module.TargetTrackingModel(n_robots=20, shot_model="eq47", rng=seed)
    while s.running:
        s.step()
    return t1 - t0, t2 - t1, t3 - t2, time.perf_counter() - t3


def room_games(room_module, seed: int) -> float:
    t = time.perf_counter()
    room_module.LeavingRoomModel(n_games=20, rng=seed).run()
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", default=DEFAULT_BASELINE)
    ap.add_argument("--reps", type=int, default=300)
    args = ap.parse_args()
    sys.path.insert(0, str(extract(args.baseline)))
    sides = {
        "old": (importlib.import_module("old_tracking.model"), importlib.import_module("old_room")),
        "new": (importlib.import_module("models.tracking.model"),
                importlib.import_module("models.leaving_room")),
    }  # fmt: skip
    steps = {tag: huddled_step(track, 1000) for tag, (track, _) in sides.items()}
    for tag, (track, room) in sides.items():  # compiled (or loaded) before timing
        mission_parts(track, 0), room_games(room, 0), steps[tag]()
    names = ("construction", "compiled run()", "metrics", "step() to the end",
             "whole mission (construction + run + metrics)", "huddled step, N = 1000",
             "leaving room, 20 games")  # fmt: skip
    times: dict[str, dict[str, list[float]]] = {n: {"old": [], "new": []} for n in names}
    for rep in range(args.reps):
        for tag in ("old", "new") if rep % 2 == 0 else ("new", "old"):
            track, room = sides[tag]
            parts = mission_parts(track, rep % 10)
            for name, value in zip(names, (*parts, sum(parts[:3])), strict=False):
                times[name][tag].append(value)
            times["huddled step, N = 1000"][tag].append(steps[tag]())
            times["leaving room, 20 games"][tag].append(room_games(room, rep % 10))
    for name, t in times.items():
        o, n = t["old"], t["new"]
        print(
            f"{name}: min {min(o) * 1e6:.0f} -> {min(n) * 1e6:.0f} us ({min(n) / min(o):.3f}), "
            f"median {statistics.median(o) * 1e6:.0f} -> {statistics.median(n) * 1e6:.0f} us "
            f"({statistics.median(n) / statistics.median(o):.3f})"
        )


if __name__ == "__main__":
    main()
