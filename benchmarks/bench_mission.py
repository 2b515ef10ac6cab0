"""A 20-robot eq. 47 tracking mission end to end (construction + run + metrics), and the
same mission stepped through Mesa's event loop, against an earlier revision in one run.

Run: .venv/bin/python benchmarks/bench_mission.py [--baseline REV] [--rounds 5]

The baseline's ``abm`` and ``models`` are extracted (``git archive``) into
``benchmarks/.baseline/REV`` (ignored by git; its numba cache is kept there, so only the
first run compiles it). Each round times the baseline and this tree in fresh processes,
alternately (B, C, B, C, ...), each process reporting medians over its missions; the
script prints the medians over rounds and the ratio this / baseline. Times are the process's
CPU time (``time.process_time``), which other processes on a shared machine disturb less
than the wall clock; still, only the ratios measured in one run mean something.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tarfile
from io import BytesIO
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: main when the third performance round (issue 20) started.
DEFAULT_BASELINE = "37626cd"

WORKER = r"""
import json, statistics, sys, time
from models.tracking import TargetTrackingModel as M

runs = int(sys.argv[1])
kw = dict(n_robots=20, shot_model="eq47")


def by_run(seed, every):
    return M(rng=seed, collect_every=every, **kw).run()


def by_step(seed, every):
    m = M(rng=seed, collect_every=every, **kw)
    while m.running and m.steps < m.default_max_steps:
        m.step()
    return m.metrics()


def times_us(fn, every):
    times = []
    for seed in range(runs):
        t = time.process_time()
        fn(seed, every)
        times.append(time.process_time() - t)
    return statistics.median(times) * 1e6, statistics.mean(times) * 1e6


for seed in range(10):  # the kernels loaded (or compiled) before timing
    by_run(seed, 1), by_step(seed, 1)
out = {}
for name, fn, every in (
    ("run, collection off", by_run, 0),
    ("run, every step collected", by_run, 1),
    ("step(), every step collected", by_step, 1),
):
    out[name + " (median)"], out[name + " (mean)"] = times_us(fn, every)
# The construction alone (the model, its 20 Mesa agents, the swarm's arrays, the collector)
out["construction (median)"], out["construction (mean)"] = times_us(
    lambda seed, every: M(rng=seed, collect_every=every, **kw), 0
)
out["step() / run() (medians)"] = (
    out["step(), every step collected (median)"] / out["run, every step collected (median)"]
)
# The step path's floor: Mesa's own event loop (a model whose step does nothing), as many
# steps as the missions take, on top of the run() mission (construction, kernel, metrics).
import mesa


class Bare(mesa.Model):
    def step(self):
        pass


steps = statistics.median(M(rng=seed, **kw).run()["total_time"] for seed in range(runs))
# what a step by step() costs beyond the same step in run() (Python, dispatch, collection)
out["step() extra per step over run()"] = (
    out["step(), every step collected (median)"] - out["run, every step collected (median)"]
) / steps
bare = Bare(rng=0)
t = time.process_time()
for _ in range(20_000):
    bare.step()
mesa_step = (time.process_time() - t) / 20_000 * 1e6
out["Mesa's bare step (us)"] = mesa_step
out["step() / run() floor"] = 1 + steps * mesa_step / out["run, every step collected (median)"]
print(json.dumps(out))
"""


def baseline_tree(rev: str) -> Path:
    """The baseline's abm/ and models/ in benchmarks/.baseline/REV (extracted once)."""
    sha = subprocess.run(
        ["git", "rev-parse", "--short=12", rev], cwd=ROOT, capture_output=True, text=True,
        check=True,
    ).stdout.strip()  # fmt: skip
    tree = ROOT / "benchmarks" / ".baseline" / sha
    if not (tree / "models" / "tracking" / "model.py").exists():
        data = subprocess.run(
            ["git", "archive", "--format=tar", sha, "abm", "models"], cwd=ROOT,
            capture_output=True, check=True,
        ).stdout  # fmt: skip
        tree.mkdir(parents=True, exist_ok=True)
        with tarfile.open(fileobj=BytesIO(data)) as tar:
            tar.extractall(tree, filter="data")
    return tree


def measure(tree: Path, runs: int) -> dict[str, float]:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    out = subprocess.run(
        [sys.executable, "-c", WORKER, str(runs)], cwd=tree, env=env, capture_output=True,
        text=True, check=True,
    ).stdout  # fmt: skip
    return json.loads(out.splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", default=DEFAULT_BASELINE, help="git revision to compare")
    parser.add_argument("--rounds", type=int, default=5, help="alternations (default 5)")
    parser.add_argument("--runs", type=int, default=200, help="missions per process")
    parser.add_argument("--tree", type=Path, default=ROOT, help="tree to time (default: this)")
    args = parser.parse_args()
    trees = {"baseline": baseline_tree(args.baseline), "this tree": args.tree}
    results: dict[str, list[dict[str, float]]] = {name: [] for name in trees}
    for _ in range(args.rounds):
        for name, tree in trees.items():
            results[name].append(measure(tree, args.runs))
    print(
        f"20-robot eq47 mission, medians of {args.rounds} rounds x {args.runs} missions "
        f"(baseline {args.baseline}); CPU us per mission, construction and metrics included"
    )
    for key in results["this tree"][0]:
        base = statistics.median(r[key] for r in results["baseline"])
        this = statistics.median(r[key] for r in results["this tree"])
        ratios = [c[key] / b[key] for b, c in zip(*results.values(), strict=True)]
        unit = "" if "/" in key else " us"
        print(f"  {key:40s} baseline {base:8.2f}{unit}  this {this:8.2f}{unit}  "
              f"this/baseline {statistics.median(ratios):.2f} (rounds {min(ratios):.2f}-"
              f"{max(ratios):.2f})")  # fmt: skip


if __name__ == "__main__":
    main()
