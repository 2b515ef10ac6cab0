"""The checks behind the report: ``abm check`` at exactly the sizes ``abm reproduce`` uses
(full and quick), written to one checked-in table the report quotes beside its verdicts.

    PYTHONPATH=. .venv/bin/python -m analysis.checks [--workers 2] [--only tracking]

The sizes come from the report's own constants (``analysis.explore_report.explore_sizes``,
``SENSITIVITY_SIZES``, ``analysis.calibration_report.BUDGET``), so they cannot drift; a test
compares the artifact's sizes and test versions with the current ones. Each check runs in
its own folder under ``--work`` and resumes there (``abm.check.run_check``); a folder
checked on another version of the test is started afresh.
"""

from __future__ import annotations

import argparse
import ast
import hashlib
import importlib.util
import json
import shutil
import subprocess
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from analysis.check_table import (
    ARTIFACT,
    COLUMNS,
    calibrate_sizes_text,
    confirm_sizes_text,
    explore_sizes_text,
    mode_of,
    sensitivity_sizes_text,
)

#: root seed of every check (fresh: the report's own runs use 50_000 and 65_000)
SEED = 11
#: replicates per check, by study: truths for an explore, analyses for sensitivity, whole
#: calibrations for calibrate (each one costs a calibration)
TRUTHS = {"explore": 40, "calibrate": 40, "sensitivity": 40}
#: checks run at more replicates than their study's default (while that default is kept):
#: 40 truths give a size's interval about 0.2 wide, 120 about 0.12, enough to tell a test
#: that keeps its truth 87 % of the time from one that keeps it 95 % (tracking's tables:
#: 40 truths said undecided, 80-120 fresh ones NOT calibrated; docs/explore-test.md)
JOB_TRUTHS = {
    f"explore-tracking-{mode}{tag}": 120 for mode in ("quick", "full") for tag in ("", "-confirm")
}
#: the modules of abm.studies.check that every study's check runs through (abm check's
#: replicates, rates and verdicts; its explore check)
CHECK = ("abm.studies.check.common", "abm.studies.check.explore", "abm.studies.check.run")
#: the modules whose code a study's verdicts (and its check) depend on: a change to any of
#: them changes :func:`study_version`. Each is named by its real path, never by an old one:
#: an old path's file (abm/explore.py) is a three-line alias, not the code
TESTED = {
    "explore": ("abm.studies.explore", *CHECK),
    "calibrate": ("abm.studies.calibrate", "abm.studies.check.calibrate", *CHECK),
    "sensitivity": ("abm.studies.sensitivity", "abm.studies.check.sensitivity", *CHECK),
}
VERSION_FILE = "study_version.txt"
WALL_FILE = "wall_s.txt"


@dataclass(frozen=True)
class Job:
    """One check: a study of a scenario at one mode's sizes."""

    scenario: str
    study: str
    quick: bool
    sizes: str
    config: Any
    #: tells apart two checks of one study, scenario and mode at other sizes
    tag: str = ""

    @property
    def name(self) -> str:
        return f"{self.study}-{self.scenario}-{mode_of(self.quick)}" + (
            f"-{self.tag}" if self.tag else ""
        )


def _files(module: str) -> list[Path]:
    spec = importlib.util.find_spec(module)
    if spec is None or spec.origin is None:
        raise ValueError(f"module {module!r} not found")
    if spec.submodule_search_locations:  # a package: every module in it
        return sorted(p for d in spec.submodule_search_locations for p in Path(d).rglob("*.py"))
    return [Path(spec.origin)]


def _code_tokens(source: str) -> str:
    """The code of a module without its comments, docstrings and layout: node types and
    their literal fields in walk order (the same code on any Python >= 3.12 gives one)."""
    tree = ast.parse(source)
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (
            isinstance(body, list) and body and isinstance(body[0], ast.Expr)
            and isinstance(body[0].value, ast.Constant) and isinstance(body[0].value.value, str)
        ):  # fmt: skip
            node.body = body[1:] or [ast.Pass()]
    out = []
    for node in ast.walk(tree):
        out.append(type(node).__name__)
        for name, value in ast.iter_fields(node):
            if isinstance(value, str | int | float | complex | bytes | bool) or value is None:
                out.append(f"{name}={value!r}")
    return "\n".join(out)


def spec_tokens(scenario: str) -> str:
    """What an explore check's verdicts read from a scenario's spec, quick and full: its
    choices, targets (numbers, se, conditions, the paper's noise declared), replications and
    fixed parameters (the spec's data, not the code that builds it: a refactor that keeps
    it keeps the version)."""
    from abm.explore import load_spec

    out = []
    for quick in (True, False):
        spec = load_spec(scenario, quick=quick)
        out.append(repr({k: list(v) for k, v in spec.choices.items()}))
        out += [repr((t.table, t.label, t.metric, t.paper, t.se, dict(t.condition),
                      t.paper_runs, t.resolution, t.se_dof, t.averages))
                for t in spec.targets]  # fmt: skip
        out.append(repr((spec.replications, sorted(spec.fixed.items()), spec.combined)))
    return "\n".join(out)


def study_version(study: str) -> str:
    """A fingerprint of what the study's verdicts rest on: the code of its modules
    (:data:`TESTED`) and, for explore, the scenarios' specs (:func:`spec_tokens`); 12 hex
    digits, changed by any change to those and by nothing else."""
    from analysis.explore_report import SCENARIOS

    h = hashlib.sha256()
    for module in TESTED[study]:
        for path in _files(module):
            h.update(_code_tokens(path.read_text()).encode())
    if study == "explore":
        for scenario in SCENARIOS:
            h.update(spec_tokens(scenario).encode())
    return h.hexdigest()[:12]


def jobs(truths: dict[str, int] | None = None) -> list[Job]:
    """Every check the report's verdicts quote, at the report's sizes, cheapest first."""
    from abm.check import ExploreCheck
    from abm.check_calibrate import CalibrateCheck
    from abm.check_sensitivity import SensitivityCheck
    from abm.explore import CONFIDENCE
    from analysis import calibration_report as cr
    from analysis import explore_report as er

    n = {**TRUTHS, **(truths or {})}
    out = []
    for quick in (True, False):
        for scenario in er.SCENARIOS:
            reps, budget, screen = er.explore_sizes(scenario, quick)
            config = ExploreCheck(
                scenario, truths=n["explore"], replications=reps, quick=quick, race=True,
                confidence=CONFIDENCE, budget=budget, seed=SEED, screen=screen,
                screen_seed=er.ROOT_SEED,
            )  # fmt: skip
            sizes = explore_sizes_text(reps, budget, CONFIDENCE, screen)
            out.append(Job(scenario, "explore", quick, sizes, config))
        out.append(confirm_job(quick, n["explore"]))
        samples, reps = er.SENSITIVITY_SIZES[quick]
        config = SensitivityCheck(
            "tracking", tuple((f.name, f.low, f.high) for f in er.FACTORS), samples=samples,
            replications=reps, metrics=checked_metrics(), fixed=tuple(er.SENSITIVITY_FIXED.items()),
            truths=n["sensitivity"], seed=SEED,
        )  # fmt: skip
        out.append(
            Job("tracking", "sensitivity", quick, sensitivity_sizes_text(samples, reps), config)
        )
    for quick in (True, False):
        population, generations, missions = cr.BUDGET[quick]
        for case in cr.CASES:
            if quick and case.scenario not in cr.QUICK_CASES:
                continue
            config = CalibrateCheck(
                case.scenario, case.params, log=case.log, readings=case.readings,
                missions=missions, population=population, generations=generations,
                min_eps=cr.THRESHOLD, acceptor=cr.ACCEPTOR[quick], truths=n["calibrate"],
                seed=SEED,
            )  # fmt: skip
            sizes = calibrate_sizes_text(population, generations, missions, cr.ACCEPTOR[quick])
            out.append(Job(case.scenario, "calibrate", quick, sizes, config))
    return [_more_truths(j, n) for j in out]


def _more_truths(job: Job, n: dict[str, int]) -> Job:
    """The job at :data:`JOB_TRUTHS`' replicates when its study runs at the default."""
    from dataclasses import replace

    if job.name not in JOB_TRUTHS or n[job.study] != TRUTHS[job.study]:
        return job
    return replace(job, config=replace(job.config, truths=JOB_TRUTHS[job.name]))


def confirm_job(quick: bool, truths: int) -> Job:
    """The check of the search section's confirmation: the explorer's test, unraced, at the
    confirmation's missions per condition, on tracking's spec (quick: its reduced space)."""
    from abm.check import ExploreCheck
    from analysis import search_report as sr

    reps = sr.QUICK_CONFIRM if quick else sr.FULL_CONFIRM
    config = ExploreCheck(
        sr.SCENARIO, truths=truths, replications=reps, quick=quick, seed=SEED,
        screen=sr.CONFIRM_SCREEN, screen_seed=sr.ROOT_SEED,
    )  # fmt: skip
    return Job(sr.SCENARIO, "explore", quick, confirm_sizes_text(reps, sr.CONFIRM_SCREEN), config,
               tag="confirm")  # fmt: skip


def checked_metrics() -> tuple[str, ...]:
    """The sensitivity section's metrics the check can name: those a run reports (the
    cohesion read at a step is derived from the steps table, which the check does not keep)."""
    from analysis.explore_report import SENSITIVITY_METRICS

    return tuple(m for m in SENSITIVITY_METRICS if "@" not in m)


def verdict_word(line: str) -> str:
    """calibrated / undecided / NOT calibrated from an ``abm.check.verdict`` line."""
    for word in ("NOT calibrated", "undecided", "calibrated"):
        if line.startswith(word):
            return word
    return "no replicates" if line.endswith("no replicates") else "no nominal"


def _commit() -> str:
    root = Path(__file__).parents[1]
    try:
        sha = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "--short=12", "HEAD"],
            capture_output=True, text=True, check=True,
        ).stdout.strip()  # fmt: skip
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--", "abm", "analysis", "models",
             f":!{ARTIFACT.relative_to(root)}"],
            capture_output=True, text=True, check=True,
        ).stdout.strip()  # fmt: skip
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return sha + ("+dirty" if dirty else "")


def run_job(job: Job, work: Path, workers: int, commit: str) -> pd.DataFrame:
    """Run (or resume) one check in ``work / job.name``; its artifact rows."""
    from abm.check import run_check, verdict

    folder = work / job.name
    version = study_version(job.study)
    stamp = folder / VERSION_FILE
    if folder.exists() and (not stamp.is_file() or stamp.read_text().strip() != version):
        shutil.rmtree(folder)  # checked on another test: start afresh
    folder.mkdir(parents=True, exist_ok=True)
    stamp.write_text(version + "\n")
    wall_file = folder / WALL_FILE
    before = float(wall_file.read_text()) if wall_file.is_file() else 0.0
    start = time.perf_counter()
    summary = run_check(job.config, folder, engine="processes", workers=workers, figure=False)
    wall = before + time.perf_counter() - start
    wall_file.write_text(f"{wall:.1f}\n")
    rows = []
    for _, r in summary.iterrows():
        rows.append(
            {"scenario": job.scenario, "study": job.study, "mode": mode_of(job.quick),
             "sizes": job.sizes, "statistic": r.statistic, "what": r.what, "k": int(r.k),
             "n": int(r.n), "rate": r.rate, "low": r.low, "high": r.high,
             "nominal": r.nominal, "verdict": verdict_word(verdict(r, job.sizes)),
             "seed": job.config.seed, "commit": commit, "test_version": version,
             "wall_s": round(wall, 1), "detail": _detail(r)}
        )  # fmt: skip
    return pd.DataFrame(rows, columns=list(COLUMNS))


def _detail(row: pd.Series) -> str:
    """What a row carries besides its rate: a coverage row's SBC rank histogram."""
    ranks = row.get("ranks")
    if isinstance(ranks, str) and ranks:
        return f"SBC ranks {ranks} (uniformity p = {float(row.rank_p):.2g})"
    return ""


def write_artifact(
    frames: list[pd.DataFrame], path: Path, current: set[tuple[str, ...]] | None = None
) -> None:
    """The artifact, rows of checks not rerun kept from the old one (only those of a check
    in ``current``, (scenario, study, mode, sizes), when given: no stale sizes)."""
    from abm.atomic import write_atomic

    new = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=list(COLUMNS))
    if path.is_file():
        old = pd.read_csv(path)
        key = ["scenario", "study", "mode", "sizes"]
        rerun = set(map(tuple, new[key].astype(str).to_numpy()))
        keep = [
            tuple(x) not in rerun and (current is None or tuple(x) in current)
            for x in old[key].astype(str).to_numpy()
        ]
        new = pd.concat([old[keep], new], ignore_index=True)
    new = new.sort_values(["study", "scenario", "mode"], kind="stable", ignore_index=True)
    rates = ["rate", "low", "high", "nominal"]
    new[rates] = new[rates].astype(float).round(4)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, lambda p: new.to_csv(p, index=False))


def markdown(path: Path = ARTIFACT) -> str:
    """The artifact as the Markdown table docs/check.md shows."""
    df = pd.read_csv(path, keep_default_na=False, na_values=[""])
    lines = [
        "| check | sizes | statistic | k of n | rate [95 % interval] | nominal | verdict |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in df.itertuples(index=False):
        nominal = "" if pd.isna(r.nominal) else f"{r.nominal:.3f}"
        lines.append(
            f"| {r.study} {r.scenario} {r.mode} | {r.sizes} | {r.statistic} ({r.what}) | "
            f"{r.k} of {r.n} | {r.rate:.3f} [{r.low:.3f}, {r.high:.3f}] | {nominal} | "
            f"{r.verdict} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m analysis.checks", description=__doc__.split("\n\n")[0]
    )
    ap.add_argument("--out", type=Path, default=ARTIFACT, help="the artifact (CSV)")
    ap.add_argument("--work", type=Path, default=Path("results/report-checks"),
                    help="the check folders (resumed on a rerun)")  # fmt: skip
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--only", action="append", default=[],
                    help="only the checks whose name (study-scenario-mode) holds this")  # fmt: skip
    for study, n in TRUTHS.items():
        ap.add_argument(f"--{study}-truths", type=int, default=n,
                        help=f"replicates per {study} check (default {n})")  # fmt: skip
    ap.add_argument("--list", action="store_true", help="list the checks and exit")
    ap.add_argument("--markdown", action="store_true", help="print the artifact as a table")
    args = ap.parse_args(argv)
    from abm.sensitivity import SensitivityWarning

    truths = {s: getattr(args, f"{s}_truths") for s in TRUTHS}
    todo = [j for j in jobs(truths) if not args.only or any(o in j.name for o in args.only)]
    if args.markdown:
        print(markdown(args.out))
        return 0
    if args.list:
        for j in todo:
            version = study_version(j.study)
            print(f"{j.name}: {j.sizes}, {j.config.truths} replicates, version {version}")
        return 0
    # each check's sizes are the report's: the report says where they are below the
    # calibrated size, so the analyses' own warning of it is not repeated per replicate
    warnings.simplefilter("ignore", SensitivityWarning)
    commit = _commit()
    current = {(j.scenario, j.study, mode_of(j.quick), j.sizes) for j in jobs(truths)}
    frames = []
    for job in todo:
        start = time.perf_counter()
        frames.append(run_job(job, args.work, args.workers, commit))
        write_artifact(frames, args.out, current)  # after each check: a killed run keeps the rest
        print(f"{job.name}: {time.perf_counter() - start:.0f} s", file=sys.stderr, flush=True)
    print(json.dumps({"artifact": str(args.out), "checks": len(frames)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
