"""``abm calibrate``: ABC-SMC of numeric parameters under readings as models
(:mod:`abm.studies.calibrate`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from abm.cli.common import (
    EXIT_FAILED,
    _add_engine_options,
    _bounded,
    _path,
    _seed,
    _stored_calibration_seed,
    check_out_writable,
)
from abm.core.errors import UsageError


def add_parser(sub: Any) -> None:
    ca = sub.add_parser(
        "calibrate",
        help="ABC-SMC (pyabc) of numeric parameters under readings as models (resumable)",
        description="Approximate Bayesian computation by sequential Monte Carlo (pyabc): "
        "uniform priors on the --param ranges (log-uniform with --log), the targets as the "
        "model's output plus Gaussian noise with their se (pyabc's StochasticAcceptor and "
        "Temperature; --acceptor distance: chi2 / dof under the same noise), our own noise "
        "from a --pilot at the prior's centre, the readings given as pyabc models "
        "(posterior model probabilities). Writes OUT/posterior.csv, OUT/summary.csv, "
        "OUT/generations.csv, OUT/predictive.csv and figures; OUT/abc.db lets a killed run "
        "resume with the same command.",
    )
    ca.add_argument("scenario", help="a scenario with a reading space, or package.module:Class")
    ca.add_argument(
        "--param", "-p", action="append", default=None, metavar="NAME=LOW:HIGH",
        help="a parameter and its prior range (repeatable); NAME.FIELD sets a field of a "
        "dict parameter (reading.shielding)",
    )  # fmt: skip
    ca.add_argument(
        "--log", action="append", default=[], metavar="NAME",
        help="give this --param a log-uniform prior (a scale parameter; repeatable)",
    )  # fmt: skip
    ca.add_argument(
        "--readings", default=None, metavar="I,J,...",
        help="reading indices (as `abm explore` numbers them, calibrated choices left out) "
        "calibrated together as pyabc models, or 'all' (default: reading 0)",
    )  # fmt: skip
    ca.add_argument("--targets", type=Path, default=None, metavar="FILE",
                    help="targets CSV as for abm explore (default: the paper's)")  # fmt: skip
    ca.add_argument("--out", type=_path, required=True, help="output folder")
    ca.add_argument("--quick", action="store_true", help="the scenario's reduced reading space")
    ca.add_argument("--missions", type=_bounded(1, 1000), default=3,
                    help="runs per condition and particle (default 3)")  # fmt: skip
    ca.add_argument("--population", type=_bounded(2, 100_000), default=50,
                    help="particles per generation (default 50)")  # fmt: skip
    ca.add_argument("--generations", type=_bounded(1, 1000), default=8,
                    help="stop after this many generations (default 8)")  # fmt: skip
    ca.add_argument("--min-eps", type=float, default=1.0,
                    help="--acceptor distance: stop once epsilon (chi2 / dof) is at most this "
                    "(default 1; the stochastic route stops at temperature 1)")  # fmt: skip
    ca.add_argument("--acceptor", choices=("stochastic", "distance"), default="stochastic",
                    help="stochastic (default): exact inference under the paper's noise; "
                    "distance: MedianEpsilon on chi2 / dof")  # fmt: skip
    ca.add_argument("--sampler", choices=("jobs", "streams"), default="jobs",
                    help="jobs (default): one job per particle; streams: each particle's "
                    "attempts seeded one by one and run side by side, every worker busy "
                    "(another posterior draw, the same on any number of workers)")  # fmt: skip
    ca.add_argument("--pilot", type=_bounded(2, 10_000), default=20,
                    help="missions per reading at the prior's centre that estimate our own "
                    "noise (default 20)")  # fmt: skip
    ca.add_argument("--max-sims", type=_bounded(1, 10**9), default=None,
                    help="stop after this many simulations (default: no budget)")  # fmt: skip
    ca.add_argument("--seed", type=_seed, default=None,
                    help="root seed (default: the folder's, else drawn)")  # fmt: skip
    ca.add_argument("--overwrite", action="store_true",
                    help="replace a calibration with other settings in OUT")  # fmt: skip
    _add_engine_options(ca)
    ca.set_defaults(func=cmd_calibrate)


def cmd_calibrate(args: argparse.Namespace) -> int:
    from abm.core.validation import check_choice
    from abm.studies.calibrate import CONFIG, INTERVAL_MIN_PARTICLES, PilotFailed, run_calibrate
    from abm.studies.explore import load_spec, read_targets
    from abm.studies.sweep.executors import ENGINES

    check_choice("--engine", args.engine, ENGINES)
    if args.address is not None and args.engine != "dask":
        raise UsageError("--address is only used with --engine dask")
    if args.param is None:
        raise UsageError("give at least one --param NAME=LOW:HIGH to calibrate")
    spec = load_spec(args.scenario, quick=args.quick)
    targets = None if args.targets is None else read_targets(spec, args.targets)
    seed = args.seed
    if seed is None:
        seed = _stored_calibration_seed(args.out / CONFIG)
    check_out_writable(args.out)
    try:
        res = run_calibrate(
            args.scenario, args.out, args.param, log=args.log, readings=args.readings,
            targets=targets, quick=args.quick, missions=args.missions,
            population=args.population, generations=args.generations, min_eps=args.min_eps,
            max_sims=args.max_sims, seed=seed, engine=args.engine, workers=args.workers,
            address=args.address, progress=not args.no_progress, overwrite=args.overwrite,
            source=None if args.targets is None else args.targets.name,
            acceptor=args.acceptor, pilot=args.pilot, sampler=args.sampler,
        )  # fmt: skip
    except KeyboardInterrupt:
        print(f"abm calibrate: interrupted; re-run the same command to resume (root seed "
              f"{seed})", file=sys.stderr)  # fmt: skip
        return 130
    except PilotFailed as exc:  # the model raised: one line naming it and the step, exit 1
        print(f"abm calibrate: {exc}; root seed {seed}; results in {args.out}", file=sys.stderr)
        return EXIT_FAILED
    summary = res.summary
    for row in summary[summary.kind == "reading"].itertuples():
        print(f"  reading {int(row.reading)} ({row.name}): P = {row.mean:.3f}")
    for row in summary[summary.kind == "parameter"].itertuples():
        edge = "  (piles at the range's edge)" if row.at_edge else ""
        share = (
            f"the prior's range: {row.effective:.3g} effective particles, a 90 % interval "
            f"inside it needs {INTERVAL_MIN_PARTICLES}"
            if row.whole_prior
            else f"{row.vs_prior:.0%} of the prior's"
        )
        print(f"    reading {int(row.reading)} {row.name} ({row.prior}): median {row.q50:.4g}, "
              f"90 % [{row.q05:.4g}, {row.q95:.4g}], {share}{edge}")  # fmt: skip
    moving = res.settled_sentence()
    if res.failed:
        moving += f"; {res.failed} run(s) failed (first: {res.first_error})"
    eps = "temperature" if res.acceptor == "stochastic" else "epsilon"
    print(
        f"abm calibrate: {len(res.generations)} generations, "
        f"{int(res.generations.simulations.sum()) if len(res.generations) else 0} simulations "
        f"(+ {args.population} in the prior sample that sets the first {eps}), final {eps} "
        f"{res.final_epsilon:.3g}; stopped by {' and '.join(res.stopped_by)}; "
        f"{moving}; root seed {seed}; results in {args.out}"
    )
    return EXIT_FAILED if res.failed else 0
