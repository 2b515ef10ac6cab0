"""``abm search``: the whole reading space and loose numbers searched on Optuna
(:mod:`abm.studies.search`)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

from abm.cli.common import (
    _add_engine_options,
    _add_study_options,
    _bounded,
    _path,
    _seed,
    _stored_calibration_seed,
    check_out_writable,
    study_exit,
)
from abm.core.errors import UsageError

if TYPE_CHECKING:
    from abm.studies.sweep import SweepSummary


def add_parser(sub: Any) -> None:
    se = sub.add_parser(
        "search",
        help="search the whole reading space and loose numbers on Optuna (resumable)",
        description="Optuna over every reading choice of the scenario and each --param: "
        "trials scored by the explorer's test per table (both errors; the sampler minimises "
        "its distance d' V^-1 d per number); one objective "
        "per table (multi-objective TPE: the Pareto front; halving by domination) or "
        "--objectives combined (TPE; Optuna's successive halving): a trial's missions "
        "double from --min-missions while it is promising. Writes OUT/search.csv, OUT/front.csv, "
        "OUT/best.csv, OUT/importances.csv (fANOVA), OUT/search.md and OUT/search.png; "
        "the study is OUT/search.journal (or --storage URL), so a killed search resumes "
        "with the same command.",
    )
    se.add_argument("scenario", help="a scenario with a reading space, or package.module:Class")
    se.add_argument(
        "--param", "-p", action="append", default=[], metavar="NAME=LOW:HIGH",
        help="a loose number searched on [LOW, HIGH] with the readings (repeatable)",
    )  # fmt: skip
    se.add_argument("--log", action="append", default=[], metavar="NAME",
                    help="search this --param on a log scale (repeatable)")  # fmt: skip
    se.add_argument("--budget", type=_bounded(1, 10**6), default=100,
                    help="stop after this many trials (default 100)")  # fmt: skip
    se.add_argument("--patience", type=_bounded(1, 10**6), default=20,
                    help="stop earlier once this many trials in a row have not improved the "
                    "front and the importances are stable (default 20)")  # fmt: skip
    se.add_argument("--objectives", choices=("tables", "combined"), default="tables",
                    help="tables (default): one chi2/dof per table, the Pareto front; "
                    "combined: the explorer's combined chi2/dof")  # fmt: skip
    se.add_argument("--min-missions", type=_bounded(1, 1000), default=2,
                    help="missions per condition at the first rung (default 2)")  # fmt: skip
    se.add_argument(
        "--max-missions",
        type=_bounded(1, 1000),
        default=8,
        help="missions per condition of a trial kept to the end (default 8)",
    )
    se.add_argument("--storage", default=None, metavar="URL",
                    help="an RDB URL (postgresql://user:pass@host/db) holding the study, "
                    "shared by workers anywhere (default: OUT/search.journal)")  # fmt: skip
    se.add_argument("--targets", type=Path, default=None, metavar="FILE",
                    help="targets CSV as for abm explore (default: the paper's)")  # fmt: skip
    se.add_argument("--out", type=_path, required=True, help="output folder")
    se.add_argument("--quick", action="store_true", help="the scenario's reduced reading space")
    se.add_argument("--seed", type=_seed, default=None,
                    help="root seed (default: the folder's, else drawn)")  # fmt: skip
    se.add_argument("--repeats", type=_bounded(1, 1000), default=1,
                    help="run this many independent searches (OUT/repeat-<k>/, seeds from the "
                    "root seed, null choices added) and report each choice's importance "
                    "with its spread over them in OUT/importances.csv, OUT/search.md and "
                    "OUT/search.png (default 1: one search)")  # fmt: skip
    _add_engine_options(se)
    _add_study_options(se)
    se.set_defaults(func=cmd_search)


def cmd_search(args: argparse.Namespace) -> int:
    from abm.core.validation import check_choice
    from abm.studies.explore import load_spec, read_targets
    from abm.studies.search import CONFIG, run_search
    from abm.studies.sweep.executors import ENGINES

    check_choice("--engine", args.engine, ENGINES)
    if args.address is not None and args.engine != "dask":
        raise UsageError("--address is only used with --engine dask")
    if args.min_missions > args.max_missions:
        raise UsageError(
            f"--min-missions {args.min_missions} is above --max-missions {args.max_missions}"
        )
    if args.repeats > 1 and args.storage is not None:
        raise UsageError("--storage holds one study: give --repeats 1 with it, or no --storage")
    spec = load_spec(args.scenario, quick=args.quick)
    targets = None if args.targets is None else read_targets(spec, args.targets)
    from abm.studies.search_repeats import REPEATS_JSON

    stored = args.out / (CONFIG if args.repeats == 1 else REPEATS_JSON)
    seed = args.seed if args.seed is not None else _stored_calibration_seed(stored)
    check_out_writable(args.out)
    if args.repeats > 1:
        return study_exit("search", seed, args.out, lambda: _repeats(args, spec, targets, seed))

    def run() -> tuple[SweepSummary, str]:
        res = run_search(
            args.scenario, args.out, params=args.param, log=args.log, budget=args.budget,
            objectives=args.objectives, seed=seed, engine=args.engine, workers=args.workers,
            address=args.address, storage=args.storage, patience=args.patience,
            min_missions=args.min_missions, max_missions=args.max_missions,
            targets=targets, quick=args.quick, spec=spec, progress=not args.no_progress,
            retry_failed=args.retry_failed,
        )  # fmt: skip
        from abm.studies.search import summary_lines

        for line in summary_lines(res)[2:]:
            print(line)
        why = "the stopping rule" if res.stopped == "patience" else "the budget"
        where = f"{len(res.table)} trials, stopped by {why}; trials in {args.out / 'search.csv'}"
        return res.summary, where

    return study_exit("search", seed, args.out, run)


def _repeats(args: argparse.Namespace, spec: Any, targets: Any, seed: int) -> tuple[Any, str]:
    """``abm search --repeats K``: the K searches and the importances' spread."""
    from abm.studies.search_repeats import repeats_lines, run_repeats

    res = run_repeats(
        args.scenario, args.out, repeats=args.repeats, seed=seed, params=args.param,
        log=args.log, budget=args.budget, objectives=args.objectives, engine=args.engine,
        workers=args.workers, address=args.address, patience=args.patience,
        min_missions=args.min_missions, max_missions=args.max_missions, targets=targets,
        quick=args.quick, spec=spec, progress=not args.no_progress,
        retry_failed=args.retry_failed,
    )  # fmt: skip
    for line in repeats_lines(res, seed)[2:]:
        print(line)
    return res.summary, f"{args.repeats} searches; importances in {args.out / 'importances.csv'}"
