"""``abm sweep``: a replicated parameter sweep into a results folder (:mod:`abm.studies.sweep`)."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any

from abm.cli.common import (
    MAX_REPLICATIONS,
    MAX_STEPS,
    PLAIN_MODEL_HELP,
    _add_engine_options,
    _add_study_options,
    _bounded,
    _check_out_folder,
    _path,
    _seed,
    study_exit,
)
from abm.core.errors import UsageError

if TYPE_CHECKING:
    from abm.studies.sweep import SweepSummary


def add_parser(sub: Any) -> None:
    sw = sub.add_parser(
        "sweep",
        help="run a replicated parameter sweep into a Parquet folder (resumable)",
        description="Full factorial sweep; re-running into the same --out resumes it. The "
        "folder holds the sweep's identity (sweep.json) and checksummed chunk files; a "
        "folder of another sweep is refused (docs/results-folder.md).",
        epilog=PLAIN_MODEL_HELP,
    )
    sw.add_argument("scenario", help="scenario name (see `abm list`) or package.module:Class")
    sw.add_argument(
        "--param",
        "-p",
        action="append",
        metavar="NAME=VALUES",
        help="a parameter (repeatable, any order): a range 0:20[:step], a list a,b,c or one value",
    )
    sw.add_argument(
        "--replications",
        "-r",
        type=_bounded(1, MAX_REPLICATIONS),
        default=1,
        help="runs per design point",
    )
    sw.add_argument("--out", type=_path, required=True, help="output folder (Parquet dataset)")
    sw.add_argument(
        "--seed",
        type=_seed,
        default=None,
        help="root seed (default: the folder's, else drawn; printed and stored)",
    )
    sw.add_argument(
        "--max-steps", "--steps", dest="max_steps", type=_bounded(1, MAX_STEPS), default=None,
        help="stop each run after N steps (--steps as abm run spells it)",
    )  # fmt: skip
    sw.add_argument("--chunk-size", type=int, default=None, help="runs per task")
    sw.add_argument(
        "--collect-steps",
        action="store_true",
        help="also store the DataCollector's model rows of every run (steps/: one row per run "
        "and collect() call)",
    )
    sw.add_argument(
        "--collect-agents",
        action="store_true",
        help="also store the DataCollector's agent rows of every run (agents/: one row per "
        "run, collect() call and agent)",
    )
    _add_study_options(sw)
    _add_engine_options(sw)
    sw.set_defaults(func=cmd_sweep)


def cmd_sweep(args: argparse.Namespace) -> int:
    from abm.core.params import parse_sweep_param
    from abm.studies.sweep import Sweep, resume_seed, run_sweep

    params: dict[str, Any] = {}
    for item in args.param or []:
        name, values = parse_sweep_param(item)
        if name in params:
            raise UsageError(f"--param {name} is given twice")
        params[name] = values
    _check_out_folder(args.out)
    seed = args.seed if args.seed is not None else resume_seed(args.out)
    sweep = Sweep(
        args.scenario,
        params,
        replications=args.replications,
        seed=seed,
        max_steps=args.max_steps,
        collect_steps=args.collect_steps,
        collect_agents=args.collect_agents,
    )

    def run() -> tuple[SweepSummary, str]:
        summary = run_sweep(
            sweep,
            args.out,
            engine=args.engine,
            workers=args.workers,
            address=args.address,
            chunk_size=args.chunk_size,
            progress=not args.no_progress,
            retry_failed=args.retry_failed,
        )
        return summary, f"results in {args.out}"

    return study_exit("sweep", sweep.seed, args.out, run)
