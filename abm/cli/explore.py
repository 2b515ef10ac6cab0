"""``abm explore``: every reading of the paper scored against its published numbers
(:mod:`abm.studies.explore`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from abm.cli.common import (
    EXIT_FAILED,
    MAX_REPLICATIONS,
    _add_engine_options,
    _add_study_options,
    _bounded,
    _path,
    _seed,
    _study_seed,
    check_out_writable,
    study_exit,
)
from abm.core.errors import UsageError

if TYPE_CHECKING:
    from abm.studies.sweep import SweepSummary


def add_parser(sub: Any) -> None:
    ex = sub.add_parser(
        "explore",
        help="score every reading of the paper against its published numbers (resumable)",
        description="A full factorial over the scenario's documented reading choices, each "
        "reading tested per table by a chi-square of |ours - paper| against both standard "
        "errors (the paper's and our runs'); writes OUT/runs (a sweep folder) and "
        "OUT/explore.csv, ranked by chi2 / dof.",
    )
    ex.add_argument(
        "scenario",
        help="a scenario with a reading space (zero-sum, ...) or package.module:Class whose "
        "class declares one (a classmethod explore_spec)",
    )
    ex.add_argument("--out", type=_path, default=None, help="output folder (required to run)")
    ex.add_argument(
        "--targets",
        type=Path,
        default=None,
        metavar="FILE",
        help="score against this CSV (table,name,value,se or sd and n instead of se; names "
        "as --print-targets writes them) instead of the paper's numbers",
    )
    ex.add_argument(
        "--print-targets",
        action="store_true",
        help="write the paper's targets in the --targets format to stdout and exit",
    )
    ex.add_argument("--quick", action="store_true", help="the reduced reading space")
    ex.add_argument(
        "--screen",
        type=_bounded(1, 10**6),
        default=None,
        metavar="N",
        help="run a screening subset of N readings (a balanced random Latin-hypercube design "
        "over the choices, the scenario's preset always in, drawn from the root seed); "
        "needed for a space too large to run whole (tracking)",
    )
    ex.add_argument(
        "--replications",
        "-r",
        type=_bounded(1, MAX_REPLICATIONS),
        default=None,
        help="runs per reading and condition (default: the scenario's)",
    )
    ex.add_argument(
        "--seed", type=_seed, default=None, help="root seed (default: the folder's, else drawn)"
    )
    ex.add_argument("--top", type=_bounded(1, 10_000), default=5, help="readings to print")
    ex.add_argument(
        "--confidence",
        type=float,
        default=None,
        help="race: add missions to the readings in contention until the most probable "
        "reading's P(truth) (the posterior probability that it made the paper's numbers) "
        "reaches this (0 < c <= 1; 0.95 when only --budget is given)",
    )
    ex.add_argument(
        "--budget",
        type=_bounded(1, 10**8),
        default=None,
        metavar="N",
        help="race within N missions in all, the first round's included (default with "
        "--confidence: ten times the first round's)",
    )
    ex.add_argument(
        "--step",
        type=_bounded(1, MAX_REPLICATIONS),
        default=None,
        help="replications added per round to each contender (default: double its own)",
    )
    _add_study_options(ex, "OUT/explore.csv without a sweep in OUT/runs")
    _add_engine_options(ex)
    ex.set_defaults(func=cmd_explore)


def cmd_explore(args: argparse.Namespace) -> int:
    from abm.studies.explore import (
        explore_line,
        load_spec,
        race_settings,
        read_targets,
        run_explore,
        screened,
        write_targets,
    )

    spec = load_spec(args.scenario, quick=args.quick)
    if args.print_targets:
        sys.stdout.write(write_targets(spec))
        return 0
    if args.out is None:
        raise UsageError("--out is required (or give --print-targets)")
    targets = None if args.targets is None else read_targets(spec, args.targets)
    check_out_writable(args.out)
    seed = _study_seed(args.seed, args.out)
    if args.screen is not None:  # the same seed (a resume's) draws the same subset
        # the race's budget checked from the screen's size before the screen is drawn
        reps = spec.replications if args.replications is None else args.replications
        n_read = min(args.screen, spec.size())  # (arithmetic: a factorial is not listed)
        race_settings(n_read, len(spec.conditions()), reps, args.confidence, args.budget, None)
        spec = screened(spec, args.screen, seed=seed)

    def run() -> tuple[SweepSummary, str]:
        res = run_explore(
            args.scenario, args.out, spec=spec, replications=args.replications, seed=seed,
            engine=args.engine, workers=args.workers, address=args.address,
            progress=not args.no_progress, retry_failed=args.retry_failed,
            overwrite=args.overwrite, targets=targets, confidence=args.confidence,
            budget=args.budget, step=args.step,
        )  # fmt: skip
        shown = ("p_", "verdict_")  # (a choice named p_... is shown once, as a choice)
        tests = [c for c in res.table if c.startswith(shown) and c not in spec.choices]
        cols = ["rank", *spec.choices, *tests, "chi2", "dof", "p", "score", "runs"]
        print(res.table[cols].head(args.top).to_string(index=False, float_format="{:.3g}".format))
        print(explore_line(res))
        unranked.extend(res.unranked.itertuples(index=False))
        for row in unranked[:5]:
            print(f"abm explore: reading {row.reading} unranked: {row.unranked}", file=sys.stderr)
        ranked = len(res.table) - len(unranked)
        where = f"{ranked} readings ranked in {args.out / 'explore.csv'}"
        return res.summary, where + (f", {len(unranked)} unranked" if unranked else "")

    unranked: list[Any] = []
    code = study_exit("explore", seed, args.out, run)
    return EXIT_FAILED if code == 0 and unranked else code
