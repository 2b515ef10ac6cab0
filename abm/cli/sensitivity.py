"""``abm sensitivity``: global sensitivity analysis of every run metric
(:mod:`abm.studies.sensitivity`)."""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING, Any

from abm.cli.common import (
    EXIT_FAILED,
    MAX_REPLICATIONS,
    MAX_STEPS,
    _add_engine_options,
    _add_study_options,
    _bounded,
    _path,
    _seed,
    _study_seed,
    check_out_writable,
    study_exit,
)
from abm.core.params import parse_params
from abm.core.scenarios import check_parameters, resolve_model

if TYPE_CHECKING:
    from abm.studies.sweep import SweepSummary


def add_parser(sub: Any) -> None:
    sa = sub.add_parser(
        "sensitivity",
        help="global sensitivity analysis (SALib Morris or Sobol) of every run metric",
        description="Samples the factors with SALib, runs every point through the sweep "
        "engine (replicated, resumable), and writes OUT/indices.csv, OUT/indices.png and "
        "OUT/runs. A factor is a numeric parameter or a field of a dict parameter "
        "(reading.robot_sigma). Every analysis also samples the null factor, (null), which "
        "changes each point's random stream and nothing else: above_noise compares each "
        "factor's interval with its own. Below the calibrated number of samples (Morris "
        "trajectories or Sobol base samples at which a factor that only shifts the random "
        "stream is above noise in at most 5 % of analyses) it warns in one line.",
    )
    sa.add_argument("scenario", help="scenario name (see `abm list`) or package.module:Class")
    sa.add_argument("--method", required=True, help="morris or sobol")
    sa.add_argument(
        "--param",
        "-p",
        action="append",
        required=True,
        metavar="NAME=LOW:HIGH",
        help="a factor and its range (repeatable; integers on both ends: an integer factor)",
    )
    sa.add_argument(
        "--samples",
        type=_bounded(2, 1_000_000),
        required=True,
        help="Morris trajectories, or Sobol base samples (a power of two)",
    )
    sa.add_argument(
        "--set",
        action="append",
        metavar="NAME=VALUE",
        help="a parameter held fixed for every run (repeatable)",
    )
    sa.add_argument(
        "--metric",
        action="append",
        help="analyse only this metric (repeatable; default: every numeric one); checked "
        "before any run against a one-step probe run of the first point",
    )
    sa.add_argument("--levels", type=_bounded(2, 100), default=4, help="Morris grid levels")
    sa.add_argument(
        "--replications", "-r", type=_bounded(1, MAX_REPLICATIONS), default=1,
        help="seeds per sample point (their mean is analysed)",
    )  # fmt: skip
    sa.add_argument(
        "--seeds", choices=("common", "independent"), default="common",
        help="common: replication r runs every point with one seed (common random numbers, "
        "the default); independent: a seed per run",
    )  # fmt: skip
    sa.add_argument(
        "--max-steps", "--steps", dest="max_steps", type=_bounded(1, MAX_STEPS), default=None,
        help="stop each run after N steps (a plain mesa.Model runs 1000 by default, as in "
        "mesa.batch_run)",
    )  # fmt: skip
    sa.add_argument("--out", type=_path, required=True, help="output folder")
    sa.add_argument(
        "--seed", type=_seed, default=None, help="root seed (default: the folder's, else drawn)"
    )
    _add_study_options(sa, "OUT/indices.* of another analysis (OUT/problem.json)")
    _add_engine_options(sa)
    sa.set_defaults(func=cmd_sensitivity)


def cmd_sensitivity(args: argparse.Namespace) -> int:
    import warnings

    from abm.studies.sensitivity import SensitivityWarning, parse_factor, run_sensitivity

    model_cls = resolve_model(args.scenario)
    factors = [parse_factor(p) for p in args.param]
    fixed = parse_params(args.set, option="--set")
    check_parameters(model_cls, fixed)
    check_parameters(model_cls, {f.name.partition(".")[0]: None for f in factors})
    check_out_writable(args.out)
    seed = _study_seed(args.seed, args.out)
    analysed = False

    def run() -> tuple[SweepSummary, str]:
        nonlocal analysed
        with warnings.catch_warnings():  # printed once below, as one line
            warnings.simplefilter("ignore", SensitivityWarning)
            res = run_sensitivity(
                model_cls, args.method, factors, args.out, samples=args.samples,
                replications=args.replications, seed=seed, fixed=fixed, metrics=args.metric,
                levels=args.levels, engine=args.engine, workers=args.workers,
                address=args.address, progress=not args.no_progress,
                retry_failed=args.retry_failed, overwrite=args.overwrite,
                metrics_option="--metric", seeds=args.seeds, max_steps=args.max_steps,
            )  # fmt: skip
        if res.warning:
            print(f"abm sensitivity: warning: {res.warning}", file=sys.stderr)
        key = "mu_star" if res.method == "morris" else "ST"
        for metric, d in res.indices.groupby("metric", sort=False):
            ranked = d.sort_values(key, ascending=False)
            shown = ", ".join(f"{r.parameter} {getattr(r, key):.3g}" for r in ranked.itertuples())
            print(f"  {metric}: {key} {shown}")
            print(f"    {res.describe(metric)}")
        if res.skipped:
            print(f"  not analysed: {'; '.join(res.skipped)}")
        analysed = not res.indices.empty
        if not analysed:
            print("abm sensitivity: no metric could be analysed (see above)", file=sys.stderr)
        where = (
            f"{res.method}, {res.n_points} points x {args.replications} {args.seeds} seeds; "
            f"indices in {args.out / 'indices.csv'}"
        )
        return res.summary, where

    code = study_exit("sensitivity", seed, args.out, run)
    return EXIT_FAILED if code == 0 and not analysed else code
