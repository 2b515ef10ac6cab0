"""``abm check``: a study's verdicts checked by simulation (:mod:`abm.studies.check`)."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from abm.cli.common import (
    MAX_REPLICATIONS,
    _add_engine_options,
    _bounded,
    _path,
    _seed,
    check_out_writable,
)
from abm.core.errors import UsageError
from abm.core.params import parse_params


def add_parser(sub: Any) -> None:
    ck = sub.add_parser(
        "check",
        help="check a study's verdicts by simulation: truths drawn, synthetic papers made, the "
        "study run as a user runs it (size, power, reliability, with exact intervals)",
        description="Simulation-based calibration (docs/check.md): each replicate draws a "
        "truth from the scenario's reading space, makes a synthetic paper from one run of it "
        "per condition on fresh seeds, runs abm explore against it on fresh seeds and records "
        "the verdicts; OUT/check.csv (one row per replicate, resumable), OUT/check.md (the "
        "table, Clopper-Pearson 95% intervals, a verdict line per statistic), OUT/check.png.",
    )
    ck.add_argument(
        "scenario", help="a scenario (with a reading space for explore) or package.module:Class"
    )
    ck.add_argument(
        "--study",
        required=True,
        help="the study to check: explore, calibrate, sensitivity or search (the pruner's "
        "wrong drops)",
    )
    ck.add_argument("--out", type=_path, required=True, help="results folder")
    ck.add_argument(
        "--truths",
        type=_bounded(1, 100_000),
        default=None,
        help="replicates (default 20; 4 for calibrate, each a whole calibration)",
    )
    ck.add_argument(
        "--truth",
        type=_bounded(0, 10**9),
        default=None,
        metavar="INDEX",
        help="fix the truth to this reading (default: every reading in turn when --truths "
        "covers the space, else drawn)",
    )
    ck.add_argument(
        "--replications",
        "-r",
        type=_bounded(1, MAX_REPLICATIONS),
        default=None,
        help="explore: runs per reading and condition (default: the spec's; with --quick "
        "the quick report's, half the quick spec's and at least 2); sensitivity: seeds per "
        "sample point (default 4, the report's)",
    )
    ck.add_argument(
        "--param",
        "-p",
        action="append",
        default=None,
        metavar="NAME=LOW:HIGH",
        help="sensitivity: a factor and its range, as abm sensitivity takes it (repeatable)",
    )
    ck.add_argument("--log", action="append", default=[], metavar="NAME", help="calibrate")
    ck.add_argument("--readings", default=None, help="calibrate: as abm calibrate --readings")
    ck.add_argument("--missions", type=_bounded(1, 1000), default=3, help="calibrate (3)")
    ck.add_argument("--population", type=_bounded(2, 100_000), default=50, help="calibrate (50)")
    ck.add_argument("--generations", type=_bounded(1, 1000), default=8, help="calibrate (8)")
    ck.add_argument("--min-eps", type=float, default=1.0, help="calibrate (1)")
    ck.add_argument(
        "--acceptor",
        choices=("stochastic", "distance"),
        default="stochastic",
        help="calibrate: as abm calibrate --acceptor (stochastic: the paper's noise model)",
    )
    screen = "explore: a screening subset of this many readings, as abm explore --screen"
    ck.add_argument("--screen", type=_bounded(1, 10**6), default=None, help=screen)
    ck.add_argument("--screen-seed", type=_bounded(0, 2**63 - 1), default=0,
                    help="explore: the screening subset's seed (0)")  # fmt: skip
    ck.add_argument(
        "--rank-draws",
        type=_bounded(1, 10_000),
        default=19,
        help="calibrate: posterior draws each truth is ranked among (SBC; default 19)",
    )
    ck.add_argument("--method", default="morris", help="sensitivity: morris (default) or sobol")
    ck.add_argument(
        "--samples", type=_bounded(1, 10**6), default=10, help="sensitivity: as abm sensitivity"
    )
    ck.add_argument("--levels", type=_bounded(2, 100), default=4, help="sensitivity: Morris")
    ck.add_argument("--set", action="append", metavar="NAME=VALUE", help="sensitivity: fixed")
    ck.add_argument("--metric", action="append", default=None, help="sensitivity: a metric")
    ck.add_argument("--quick", action="store_true", help="the reduced reading space")
    ck.add_argument(
        "--se",
        default="targets",
        help="the synthetic paper's se: targets (the spec's, default) or reference (the sd "
        "of --reference-runs runs of the truth)",
    )
    ck.add_argument("--reference-runs", type=_bounded(2, 100_000), default=20)
    ck.add_argument("--race", action="store_true", help="race as abm explore --confidence does")
    ck.add_argument("--confidence", type=float, default=None, help="the race's (default 0.95)")
    ck.add_argument(
        "--budget",
        type=_bounded(1, 10**8),
        default=None,
        help="the race's budget; search: trials per search (default 30)",
    )
    ck.add_argument("--min-missions", type=_bounded(1, 1000), default=2, help="search (2)")
    ck.add_argument("--max-missions", type=_bounded(1, 1000), default=8, help="search (8)")
    ck.add_argument("--objectives", choices=("tables", "combined"), default="combined",
                    help="search: the searches' objectives (combined)")  # fmt: skip
    ck.add_argument("--alpha", type=float, default=0.05, help="the tests' level (0.05)")
    ck.add_argument(
        "--seed", type=_seed, default=None, help="root seed (default: the folder's, else 0)"
    )
    _add_engine_options(ck)
    ck.set_defaults(func=cmd_check)


def cmd_check(args: argparse.Namespace) -> int:
    import json

    from abm.studies.check import CHECK_JSON, CHECK_MD, STUDIES, ExploreCheck, run_check
    from abm.studies.check.calibrate import CalibrateCheck
    from abm.studies.check.search import SearchCheck
    from abm.studies.check.sensitivity import SensitivityCheck

    if args.study not in STUDIES:
        raise UsageError(f"--study must be one of {', '.join(STUDIES)}; got {args.study!r}")
    if args.param and args.study == "explore":
        raise UsageError("--param is for --study calibrate or sensitivity, not explore")
    if args.study in ("calibrate", "sensitivity") and not args.param:
        raise UsageError(f"--study {args.study} needs at least one --param NAME=LOW:HIGH")
    truths = args.truths or (4 if args.study == "calibrate" else 20)
    if args.address is not None and args.engine != "dask":
        raise UsageError("--address is only used with --engine dask")
    seed = args.seed
    if seed is None:
        try:
            seed = int(json.loads((args.out / CHECK_JSON).read_text())["seed"])
        except (OSError, ValueError, KeyError, TypeError):
            seed = 0
    config: Any
    if args.study == "sensitivity":
        from abm.studies.sensitivity import parse_factor

        factors = tuple((f.name, f.low, f.high) for f in map(parse_factor, args.param))
        fixed = tuple(parse_params(args.set, option="--set").items())
        config = SensitivityCheck(
            args.scenario, factors, method=args.method, samples=args.samples,
            replications=args.replications or 4, levels=args.levels,
            metrics=tuple(args.metric) if args.metric else None, fixed=fixed,
            truths=truths, seed=seed,
        )  # fmt: skip
    elif args.study == "search":
        config = SearchCheck(
            args.scenario, tuple(args.param or ()), log=tuple(args.log), quick=args.quick,
            budget=args.budget or 30, min_missions=args.min_missions,
            max_missions=args.max_missions, truths=truths, seed=seed, alpha=args.alpha,
            objectives=args.objectives,
        )  # fmt: skip
    elif args.study == "calibrate":
        config = CalibrateCheck(
            args.scenario, tuple(args.param), log=tuple(args.log), readings=args.readings,
            quick=args.quick, missions=args.missions, population=args.population,
            generations=args.generations, min_eps=args.min_eps, rank_draws=args.rank_draws,
            acceptor=args.acceptor, truths=truths, seed=seed,
        )  # fmt: skip
    else:
        config = ExploreCheck(
            args.scenario, truths=truths, replications=args.replications,
            quick=args.quick, truth=args.truth, se=args.se,
            reference_runs=args.reference_runs, race=args.race, confidence=args.confidence,
            budget=args.budget, seed=seed, alpha=args.alpha, screen=args.screen,
            screen_seed=args.screen_seed,
        )  # fmt: skip
    check_out_writable(args.out)
    bar: Any = None

    def progress(done: int, total: int) -> None:  # the bar starts with the first replicate
        nonlocal bar
        if args.no_progress:
            return
        if bar is None:
            from tqdm import tqdm

            bar = tqdm(total=total, desc="abm check", unit="truth", file=sys.stderr)
        bar.n = done
        bar.refresh()

    try:
        run_check(
            config, args.out, engine=args.engine, workers=args.workers, address=args.address,
            progress=progress,
        )  # fmt: skip
    except KeyboardInterrupt:
        print(
            f"abm check: interrupted; re-run the same command to resume (root seed {seed})",
            file=sys.stderr,
        )
        return 130
    finally:
        if bar is not None:
            bar.close()
    text = (args.out / CHECK_MD).read_text()
    print("\n".join(line for line in text.splitlines() if line.startswith("- ")))
    where = args.out / CHECK_MD
    print(f"abm check: {truths} replicate(s); root seed {seed}; table in {where}")
    return 0
