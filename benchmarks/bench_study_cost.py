"""A study's CPU against a plain loop over the same missions (issue 31, goal 4).

Run: .venv/bin/python benchmarks/bench_study_cost.py [--study explore-tracking ...]
[--repeats 5] [--compare DIR]

Each study runs as a user runs it (``abm ...`` in a fresh process, the serial engine, a new
folder each time), then the benchmark reads the runs it stored (parameters and seeds) and
times a fresh process doing only this, over the same runs::

    import the model class
    for params, seed in runs: Model(**params, rng=seed).run()

(``run()`` returns the run's metrics, so the plain loop computes what the study stores).
The two are timed in turn in each repeat, as the CPU of the child process (user + system,
``resource.getrusage``), imports included in both; the ratio printed is the median of the
per-repeat ratios. ``--compare DIR`` also runs each study in another tree (an earlier
revision, e.g. ``git archive REV | tar -x -C DIR``) in the same repeats, so that a change's
effect is a ratio taken in one session. What the study pays beyond its missions is the
difference: its imports (pyarrow, scipy.optimize, the study's modules), the values probe,
the sweep folder (Parquet chunks, hashes, the lock), the scoring and its outputs.
"""

from __future__ import annotations

import argparse
import ast
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ABM = [sys.executable, "-m", "abm"]

#: name -> (the command's arguments after ``abm`` but --out, the model class)
STUDIES = {
    "explore-tracking": (
        ["explore", "tracking", "--quick", "-r", "5"],
        "models.tracking.model:TargetTrackingModel",
    ),
    "explore-zero-sum": (
        ["explore", "zero-sum", "--quick", "-r", "30"],
        "models.zero_sum.model:ZeroSumGameModel",
    ),
    "explore-leaving-room": (
        ["explore", "leaving-room", "--quick", "-r", "20"],
        "models.leaving_room.model:LeavingRoomModel",
    ),
    "sensitivity-tracking": (
        "sensitivity tracking --method morris --samples 10 -p reading.robot_sigma=0.1:1.0"
        " -p n_courageous=0:10 --set n_robots=20 --set shot_model=eq47 -r 8".split(),
        "models.tracking.model:TargetTrackingModel",
    ),
}

PLAIN = """
import json, sys
from abm.core.scenarios import import_object
cls = import_object(sys.argv[1])
for params, seed in json.load(open(sys.argv[2])):
    cls(**params, rng=seed).run()
"""


def child_cpu(cmd: list[str], cwd: Path = ROOT) -> float:
    """CPU seconds (user + system) of one child process run to its end, in ``cwd``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run(cmd, cwd=cwd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def _value(cell):
    if isinstance(cell, str) and cell[:1] in "{[(":
        try:
            return json.loads(cell)
        except ValueError:
            return ast.literal_eval(cell)
    return cell.item() if hasattr(cell, "item") else cell


def stored_runs(folder: Path, model_path: str) -> list:
    """(params, seed) of every run stored in a study's sweep folder, in run order."""
    import pandas as pd

    from abm.core.scenarios import import_object, model_parameters

    runs = folder / "runs" if (folder / "runs" / "sweep.json").exists() else folder
    frame = pd.read_parquet(runs / "runs").sort_values("run_id")
    names = set(model_parameters(import_object(model_path)))
    cols = [c for c in frame.columns if c in names]
    out = []
    for row in frame.itertuples(index=False):
        d = row._asdict()
        params = {c: _value(d[c]) for c in cols if d[c] is not None}
        out.append((params, int(d["seed"])))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", action="append", choices=list(STUDIES))
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--compare", type=Path, help="another tree whose study to time alongside")
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f}; serial engine; medians of {args.repeats}")
    for name in args.study or list(STUDIES):
        cmd, model = STUDIES[name]
        with tempfile.TemporaryDirectory() as tmp:
            tmp = Path(tmp)
            study = [*ABM, *cmd, "--engine", "serial", "--no-progress"]
            child_cpu([*study, "--out", str(tmp / "first")])  # warm: the kernels loaded once
            if args.compare:
                child_cpu([*study, "--out", str(tmp / "other-first")], args.compare)
            runs = stored_runs(tmp / "first", model)
            missions = tmp / "missions.json"
            missions.write_text(json.dumps(runs))
            plain = [sys.executable, "-c", PLAIN, model, str(missions)]
            studies, plains, ratios, others, changes = [], [], [], [], []
            for k in range(args.repeats):
                s = child_cpu([*study, "--out", str(tmp / f"r{k}")])
                p = child_cpu(plain)
                studies.append(s)
                plains.append(p)
                ratios.append(s / p)
                if args.compare:
                    o = child_cpu([*study, "--out", str(tmp / f"o{k}")], args.compare)
                    others.append(o)
                    changes.append(s / o)
        print(
            f"{name}: {len(runs)} missions; study {statistics.median(studies):.2f} s CPU, "
            f"plain loop {statistics.median(plains):.2f} s; ratio "
            f"{statistics.median(ratios):.2f} (repeats {min(ratios):.2f}-{max(ratios):.2f}); "
            f"load {os.getloadavg()[0]:.2f}",
            flush=True,
        )
        if args.compare:
            print(
                f"  {args.compare}: study {statistics.median(others):.2f} s CPU, "
                f"{statistics.median(others) / statistics.median(plains):.2f}x the plain loop; "
                f"this tree / that one {statistics.median(changes):.2f} "
                f"(repeats {min(changes):.2f}-{max(changes):.2f})",
                flush=True,
            )


if __name__ == "__main__":
    main()
