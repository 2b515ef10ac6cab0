"""The ``abm`` command line: run a scenario, reproduce the paper's tables and figures.

Every bad input (unknown scenario, unknown parameter, a value out of range, an output
that cannot be written: a :class:`~abm.errors.UsageError`) prints one line naming the
problem and exits with code 2, never a traceback. Exit code 1: runs failed (stored failures
included, see :func:`study_exit`), readings ``abm explore`` left unranked (a metric missing
in all their runs), results could not be written (a full disk: one line), or a model raised
(one line naming the model and the step; ``--traceback`` or ``ABM_TRACEBACK=1`` shows the
whole traceback; docs/errors.md). A refused command makes no output folder, and
a results folder has one writer at a time (:mod:`abm.lock`).
"""

from __future__ import annotations

import argparse
import errno
import os
import shlex
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from abm.atomic import OutputError, write_atomic
from abm.errors import TRACEBACK_VARIABLE, ModelError, UsageError, traceback_wanted
from abm.params import parse_params
from abm.scenarios import (
    check_parameters,
    load_scenario,
    model_parameters,
    resolve_model,
    scenario_names,
)
from abm.validation import MAX_SEED

if TYPE_CHECKING:
    from abm.sweep import SweepSummary

EXIT_USAGE = 2
EXIT_FAILED = 1
#: Upper bounds of the command line's own sizes (a typo must not run for days).
MAX_STEPS = 10**8
MAX_REPLICATIONS = 10**6


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line (no usage block) and exit code 2."""

    def error(self, message: str):
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer; got {text!r}") from None
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"must be in [0, 2**63 - 1]; got {value}")
    return value


def _path(text: str) -> Path:
    if not text.strip() or "\0" in text:
        raise argparse.ArgumentTypeError(f"must be a path; got {text!r}")
    return Path(text)


def _bounded(low: int, high: int):
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer; got {text!r}") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"must be in [{low}, {high}]; got {value}")
        return value

    parse.__name__ = "integer"
    return parse


def _add_common_run_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--param",
        "-p",
        action="append",
        metavar="NAME=VALUE",
        help="a model parameter (repeatable), e.g. --param eta=0.1",
    )
    p.add_argument(
        "--seed",
        type=_seed,
        default=None,
        help="seed of the model's generators (default: drawn, printed and stored)",
    )


#: What ``abm run`` / ``abm sweep`` / ``abm list`` say a plain ``mesa.Model`` gets.
PLAIN_MODEL_HELP = (
    "package.module:Class may name any mesa.Model subclass (Mesa's examples, a tutorial "
    "model), run as mesa.batch_run runs it: step() until running is False or the step "
    "limit (default 1000), its DataCollector's model variables at the last collect() as "
    "the metrics (steps without one), the seed as rng= (or seed=, or a Mesa Scenario's)."
)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="abm", description="Personality-trait swarm models (Givigi & Schwartz) on Mesa."
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    run = sub.add_parser(
        "run", help="run one scenario and print its summary", epilog=PLAIN_MODEL_HELP
    )
    run.add_argument("scenario", help="scenario name (see `abm list`) or package.module:Class")
    _add_common_run_options(run)
    run.add_argument(
        "--steps", type=_bounded(1, MAX_STEPS), default=None, help="stop after this many steps"
    )
    run.add_argument(
        "--out",
        type=_path,
        default=None,
        help="write the DataCollector's model rows (one per collect(), with a seed column) to "
        "this .csv or .parquet file, and its agent rows (one per collect() and agent) to "
        "<name>_agents.<suffix> beside it; checked before the run, never overwritten "
        "unless --overwrite",
    )
    run.add_argument("--overwrite", action="store_true", help="replace existing --out files")
    run.add_argument(
        "--stream",
        action="store_true",
        help="write the rows to the .parquet --out files in chunks while the model runs, "
        "instead of building the frames at the end (for big missions; the files read back "
        "as the same frames)",
    )
    run.add_argument(
        "--chunk-rows",
        type=_bounded(1, 10**9),
        default=250_000,
        help="with --stream: agent rows per chunk (Parquet row group; default 250000)",
    )
    run.set_defaults(func=cmd_run)

    rep = sub.add_parser("reproduce", help="reproduce the paper's tables and figures")
    rep.add_argument("--out", type=_path, default=Path("report"), help="output folder")
    rep.add_argument("--quick", action="store_true", help="fewer replications (< 1 minute)")
    rep.add_argument(
        "--only", action="append", default=None, help="run only sections matching this name"
    )
    rep.add_argument("--no-progress", action="store_true", help="hide progress bars")
    rep.set_defaults(func=cmd_reproduce)

    lst = sub.add_parser("list", help="list the installed scenarios and their parameters")
    lst.set_defaults(func=cmd_list)

    viz = sub.add_parser("viz", help="explore a scenario in the browser (Solara)")
    viz.add_argument("scenario", help="scenario name (see `abm list`) or package.module:Class")
    viz.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
    viz.add_argument("--port", type=int, default=8765, help="port to listen on (default 8765)")
    viz.add_argument(
        "--generic",
        action="store_true",
        help="serve the framework's generic page even where the model ships an app.py "
        "(Mesa's own examples do)",
    )
    viz.add_argument(
        "--dry-run", action="store_true", help="check the address and print the command only"
    )
    viz.set_defaults(func=cmd_viz)
    _add_sweep_parser(sub)
    _add_study_parsers(sub)
    _add_new_parser(sub)
    _add_calibration_parsers(sub)
    _add_check_parser(sub)
    _add_search_parser(sub)
    _add_folder_parser(sub)
    _add_traceback_option(parser, sub.choices.values())  # last: every command takes it
    return parser


TRACEBACK_HINT = f"--traceback or {TRACEBACK_VARIABLE}=1 for the traceback"


def _add_traceback_option(parser: argparse.ArgumentParser, commands: Any) -> None:
    """``--traceback`` before the command (``abm --traceback run``) or among its options."""
    text = f"on an error in a model or in abm, show the whole traceback (or {TRACEBACK_VARIABLE}=1)"
    parser.add_argument("--traceback", action="store_true", help=text)
    for command in commands:  # not given here: the value given before the command stands
        command.add_argument(
            "--traceback", action="store_true", default=argparse.SUPPRESS, help=text
        )


def _add_engine_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--engine", default="processes", help="processes (default), dask or serial")
    p.add_argument("--address", default=None, help="dask scheduler to join (tcp://host:8786)")
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: cores)")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def _add_study_parsers(sub: Any) -> None:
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
    sa.add_argument("--out", type=_path, required=True, help="output folder")
    sa.add_argument(
        "--seed", type=_seed, default=None, help="root seed (default: the folder's, else drawn)"
    )
    _add_study_options(sa, "OUT/indices.* of another analysis (OUT/problem.json)")
    _add_engine_options(sa)
    sa.set_defaults(func=cmd_sensitivity)


def _add_study_options(p: argparse.ArgumentParser, replaced: str | None = None) -> None:
    """The options of the failure contract every study command keeps (see study_exit),
    and ``--overwrite`` for a command whose outputs ``replaced`` describes."""
    p.add_argument(
        "--retry-failed",
        action="store_true",
        help="run again the runs stored as failed (with the chunks that hold them)",
    )
    if replaced is not None:
        p.add_argument("--overwrite", action="store_true", help=f"replace {replaced}")


def study_exit(
    command: str, seed: int, out: Path, run: Callable[[], tuple[SweepSummary, str]]
) -> int:
    """Run a study command's work under the contract every study command keeps.

    ``run()`` runs the study into ``out`` (printing what it found) and returns its sweep's
    summary and a note on what it wrote. The last line names this call's runs, the runs the folder
    already held, and every failed run, stored ones included, with the first error; the
    exit code is 1 while any run of the folder is failed (``--retry-failed`` runs them
    again) or could not run, else 0. Ctrl+C says how to resume (exit 130).
    """
    from abm.sweep import IncompleteSweep

    try:
        summary, where = run()
    except KeyboardInterrupt:
        print(
            f"abm {command}: interrupted; re-run the same command to resume (root seed {seed})",
            file=sys.stderr,
        )
        return 130
    except IncompleteSweep as exc:
        print(f"abm {command}: {exc}; root seed {seed}; results in {out}", file=sys.stderr)
        return EXIT_FAILED
    print(f"abm {command}: {summary.line()}; root seed {seed}; {where}")
    return 0 if summary.ok else EXIT_FAILED


def _study_seed(seed: int | None, out: Path) -> int:
    """The given seed, else the one a previous run stored in ``out/runs``, else drawn."""
    import numpy as np

    from abm.sweep import resume_seed

    if seed is not None:
        return seed
    stored = resume_seed(out / "runs") if (out / "runs").exists() else None
    return stored if stored is not None else int(np.random.SeedSequence().entropy % 2**63)


def cmd_explore(args: argparse.Namespace) -> int:
    from abm.explore import (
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


def cmd_sensitivity(args: argparse.Namespace) -> int:
    import warnings

    from abm.sensitivity import SensitivityWarning, parse_factor, run_sensitivity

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
                metrics_option="--metric", seeds=args.seeds,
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


def _add_calibration_parsers(sub: Any) -> None:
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

    di = sub.add_parser(
        "discover",
        help="PRIM scenario discovery (EMA Workbench) over an explore, sensitivity or "
        "calibrate folder",
        description="The boxes of parameters and readings where a condition holds (PRIM, "
        "ema_workbench.analysis.prim), with coverage and density; writes FOLDER/"
        "discover_boxes.csv, FOLDER/discover_tradeoff.csv and FOLDER/discover.png.",
    )
    di.add_argument("folder", type=_path, help="an abm explore, sensitivity or calibrate folder")
    di.add_argument(
        "--condition", default=None,
        help="true for a case of interest: comparisons of the folder's columns (a name, or "
        "`a name` in backquotes) with numbers, strings or True/False (== != < <= > >=, "
        "in [...], not in [...]) joined by and, or, not and parentheses; never evaluated as "
        "Python (default: every table consistent with the paper, p_<table> >= 0.05)",
    )  # fmt: skip
    di.add_argument("--boxes", type=_bounded(1, 20), default=3, help="boxes to find (default 3)")
    di.add_argument("--min-coverage", type=float, default=0.5,
                    help="each box: the densest step of the trade-off with at least this "
                    "coverage (default 0.5)")  # fmt: skip
    di.set_defaults(func=cmd_discover)


def cmd_calibrate(args: argparse.Namespace) -> int:
    from abm.calibrate import CONFIG, PilotFailed, run_calibrate
    from abm.explore import load_spec, read_targets
    from abm.sweep.executors import ENGINES
    from abm.validation import check_choice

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
            acceptor=args.acceptor, pilot=args.pilot,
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
        print(f"    reading {int(row.reading)} {row.name} ({row.prior}): median {row.q50:.4g}, "
              f"90 % [{row.q05:.4g}, {row.q95:.4g}], {row.vs_prior:.0%} of the prior's"
              f"{edge}")  # fmt: skip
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


def _stored_calibration_seed(config: Path) -> int:
    """The seed a previous calibration stored in ``config``, else one drawn."""
    import json

    import numpy as np

    try:
        return int(json.loads(config.read_text())["seed"])
    except (OSError, ValueError, KeyError, TypeError):
        return int(np.random.SeedSequence().entropy % 2**63)


def cmd_discover(args: argparse.Namespace) -> int:
    from abm.discover import run_discover

    res = run_discover(args.folder, condition=args.condition, boxes=args.boxes,
                       min_coverage=args.min_coverage)  # fmt: skip
    if len(res.boxes):
        print(res.boxes.to_string(index=False, float_format="{:.3g}".format))
    else:
        print(
            "  no box: "
            + (
                "no case satisfies the condition"
                if not res.n_interest
                else "PRIM restricts nothing (every case is of interest)"
                if res.n_interest == res.n_cases
                else f"no peel of PRIM raises the density above the whole set's "
                f"({res.n_interest / res.n_cases:.3g})"
            )
        )
    print(
        f"abm discover: {len(res.boxes_found)} box(es) over {res.n_cases} cases "
        f"({res.n_interest} of interest: {res.condition}); written to {res.files[0]}, "
        f"{res.files[1]} and {res.files[2]}"
    )
    return 0


def _add_sweep_parser(sub: Any) -> None:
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
        "--max-steps", type=_bounded(1, MAX_STEPS), default=None, help="stop each run after N steps"
    )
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
    from abm.params import parse_sweep_param
    from abm.sweep import Sweep, resume_seed, run_sweep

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


def _check_out_folder(out: Path, option: str = "--out") -> None:
    if out.exists() and not out.is_dir():
        raise UsageError(f"{option} {str(out)!r} is a file, not a folder")
    parent = _existing_parent(out)
    if not parent.is_dir():
        raise UsageError(f"{option} {str(out)!r}: {str(parent)!r} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise UsageError(f"{option} {str(out)!r}: {str(parent)!r} is not writable")


def prepare_out_folder(out: Path, option: str = "--out") -> None:
    """Check an output folder before any work: make it and write a file in it.

    Permission bits do not stop root, so the folder is really made and a temporary file
    written (and removed): a folder that cannot be made (``/proc/x``, a path under a
    file) or written (read-only) is refused with one line.
    """
    import tempfile

    _check_out_folder(out, option)
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out):
            pass
    except OSError as exc:
        raise UsageError(f"{option} {str(out)!r} cannot be written: {exc.strerror}") from None


def check_out_writable(out: Path, option: str = "--out") -> None:
    """Check an output folder before any work, making nothing: the folder (or, when it does
    not exist yet, its nearest existing parent) gets a temporary file or folder, removed at
    once, so a folder that cannot be made (``/proc/x``, a path under a file) or written
    (read-only) is refused with one line and a refused command leaves no folder behind."""
    import tempfile

    _check_out_folder(out, option)
    try:
        if out.is_dir():
            with tempfile.TemporaryFile(dir=out):
                pass
        else:
            os.rmdir(tempfile.mkdtemp(prefix=".abm-probe-", dir=_existing_parent(out)))
    except OSError as exc:
        raise UsageError(f"{option} {str(out)!r} cannot be written: {exc.strerror}") from None


def _existing_parent(path: Path) -> Path:
    path = path.absolute()
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def cmd_run(args: argparse.Namespace) -> int:
    import numpy as np

    from abm.model import build_model, run_model

    model_cls = resolve_model(args.scenario)
    params = parse_params(args.param)
    check_parameters(model_cls, params)
    outputs = _check_run_out(model_cls, args.out, args.overwrite)
    if args.stream and (args.out is None or args.out.suffix != ".parquet"):
        raise UsageError("--stream needs --out ending in .parquet")
    seed = args.seed if args.seed is not None else int(np.random.SeedSequence().entropy % 2**63)
    model = build_model(model_cls, params, seed)
    if outputs and getattr(model, "datacollector", None) is None:
        raise UsageError(
            f"--out: {model_cls.__name__} has no datacollector, so a run has no frames to "
            "write (its metrics are printed)"
        )
    written: list[Path] = []
    if args.stream:
        metrics, written = _run_streaming(model, args, seed)
        outputs = []
    else:
        metrics = run_model(model, args.steps)
    print(f"{args.scenario}: {model.steps} steps (seed {seed})")
    width = max((len(k) for k in metrics), default=0)
    for key, value in metrics.items():
        print(f"  {key:<{width}}  {_show(value)}")
    if outputs:
        written = write_collected(model, outputs[0], seed=seed)
    for path in written:
        print(f"wrote {path}")
    return 0


def _run_streaming(
    model: Any, args: argparse.Namespace, seed: int
) -> tuple[dict[str, Any], list[Path]]:
    """``run_model`` with its collector's rows streamed to the ``--out`` files (returned)."""
    from abm.collect import ArrayCollector, ParquetSink
    from abm.model import run_model

    dc = getattr(model, "datacollector", None)
    if not isinstance(dc, ArrayCollector):
        raise UsageError(
            f"--stream needs a model whose datacollector is an abm.collect.ArrayCollector; "
            f"{type(model).__name__} has {type(dc).__name__}"
        )
    sink = ParquetSink(
        args.out, agents_path(args.out), chunk_rows=args.chunk_rows, constants={"seed": seed}
    )
    try:
        args.out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"--out {str(args.out)!r}: {exc.strerror}") from None
    with dc.stream(sink):
        metrics = run_model(model, args.steps)
    return metrics, [args.out, *([sink.agents_path] if dc.agent_reporters else [])]


def _check_run_out(model_cls: type, out: Path | None, overwrite: bool) -> list[Path]:
    """The files ``abm run --out`` will write, checked before any work is done."""
    if out is None:
        return []
    if out.suffix not in (".csv", ".parquet"):
        raise UsageError(f"--out must end in .csv or .parquet; got {str(out)!r}")
    paths = [out, agents_path(out)]
    for path in paths:
        if path.is_dir():
            raise UsageError(f"--out {str(path)!r} is a folder, not a file")
        if path.exists() and not overwrite:
            raise UsageError(f"--out {str(path)!r} exists; give --overwrite to replace it")
    parent = _existing_parent(out.parent)
    if not parent.is_dir():
        raise UsageError(f"--out {str(out)!r}: {str(parent)!r} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK) or (out.exists() and not os.access(out, os.W_OK)):
        raise UsageError(f"--out {str(out)!r} is not writable")
    return paths


def agents_path(out: Path) -> Path:
    """Where ``abm run --out`` writes the agent rows: ``<name>_agents<suffix>`` beside it."""
    return out.with_name(f"{out.stem}_agents{out.suffix}")


def write_collected(model: Any, out: Path, seed: int | None = None) -> list[Path]:
    """Write a model's DataCollector frames: model rows to ``out``, agent rows beside it
    (``<name>_agents<suffix>``), each with a ``seed`` column when ``seed`` is given."""
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"--out {str(out)!r}: {exc.strerror}") from None
    dc = model.datacollector
    frames = [(out, dc.get_model_vars_dataframe())]
    if dc.agent_reporters:
        frames.append((agents_path(out), dc.get_agent_vars_dataframe()))
    written = []
    for path, df in frames:
        df = df.map(lambda v: str(v) if isinstance(v, list | tuple) else v)
        if seed is not None:
            df.insert(0, "seed", seed)
        if path.suffix == ".parquet":
            write_atomic(path, df.to_parquet)
        else:
            write_atomic(path, df.to_csv)
        written.append(path)
    return written


def cmd_reproduce(args: argparse.Namespace) -> int:
    from abm.report import run_reproduce

    if any(not name.strip() for name in args.only or []):
        raise UsageError("--only must name a report section; got an empty name")
    prepare_out_folder(args.out)
    path = run_reproduce(args.out, quick=args.quick, only=args.only, progress=not args.no_progress)
    print(f"wrote {path}")
    return 0


def cmd_list(args: argparse.Namespace) -> int:
    for name in scenario_names():
        cls = load_scenario(name)
        params = ", ".join(f"{k}={_show(v)}" for k, v in model_parameters(cls).items())
        print(f"{name}: {cls.__name__}({params})")
    print(
        "\nalso: package.module:Class, any mesa.Model subclass (abm run --help says how it "
        "runs; explore and calibrate also need its explore_spec)"
    )
    return 0


def scenario_app(name: str) -> Path | None:
    """The scenario's own SolaraViz page, ``app.py`` beside its Model's module, or None:
    then ``abm viz`` serves the framework's generic page (abm/viz_page.py) of the model,
    built in memory by the module ``abm.viz_app`` (no file is written)."""
    import importlib.util

    package = resolve_model(name).__module__.rpartition(".")[0]
    spec = importlib.util.find_spec(package) if package else None
    folders = list(spec.submodule_search_locations or []) if spec else []
    for folder in folders:
        app = Path(folder) / "app.py"
        if app.is_file():
            return app
    return None


#: The module ``solara run`` serves for a scenario without an app.py (abm/viz_app.py).
GENERIC_APP = "abm.viz_app"


def viz_command(app: Path | str, host: str, port: int) -> list[str]:
    """The ``solara run`` command line that serves ``app`` (a file or a module) on
    ``host:port``."""
    return [
        *(sys.executable, "-m", "solara", "run", str(app)),
        *("--host", host, "--port", str(port), "--no-open", "--production"),
    ]


def viz_environment() -> dict[str, str]:
    """The environment of ``solara run``: nothing reported, nothing fetched from outside.

    Solara's assets proxy (``/_solara/cdn/...``) fetches any file missing from its cache
    from a public CDN; it is turned off (``SOLARA_ASSETS_PROXY``) and the page's CDN is
    pointed at the files solara-assets installed, served as static assets: an unknown
    file is a 404 at once. Solara's "This website runs on Solara" banner is switched off
    (``SOLARA_THEME_SHOW_BANNER``): it is pinned to the window's bottom right corner, over
    whichever chart scrolls under it.
    """
    import solara.server.settings as settings

    from abm.viz import server_settings

    cache = Path(settings.assets.proxy_cache_dir)  # <venv>/share/solara/cdn
    return {
        **os.environ,
        **server_settings(os.environ),  # abandoned sessions culled (abm.viz.CULL_TIMEOUT)
        "SOLARA_TELEMETRY_MIXPANEL_ENABLE": "False",
        "SOLARA_ASSETS_PROXY": "False",
        "SOLARA_ASSETS_CDN": "/static/assets/cdn/",
        "SOLARA_ASSETS_EXTRA_LOCATIONS": str(cache.parent),
        "SOLARA_THEME_SHOW_BANNER": "False",
    }


def check_address(host: str, port: int) -> None:
    """Refuse an address the server could not listen on (one line, before any URL)."""
    import socket

    if not 0 < port < 65536:
        raise UsageError(f"--port must be between 1 and 65535; got {port}")
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except (socket.gaierror, UnicodeError) as exc:
        raise UsageError(f"--host {host!r} is not an address of this machine: {exc}") from None
    family, kind, proto, _, address = infos[0]
    with socket.socket(family, kind, proto) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind(address)
        except OSError as exc:
            what = "in use" if exc.errno == errno.EADDRINUSE else exc.strerror
            raise UsageError(f"--port {port} on --host {host!r} cannot be used: {what}") from None


def check_generic_page(scenario: str) -> None:
    """Refuse, in one line before any address is printed, a model the generic page cannot
    open: it builds the model with its defaults and the page's seed, as the page does."""
    from abm.model import build_model
    from abm.viz import SEED, page_color_of

    model_cls = resolve_model(scenario)
    try:
        model = build_model(model_cls, {}, SEED["value"])
    except Exception as exc:
        raise UsageError(
            f"the generic page opens {scenario} with its defaults and the seed {SEED['value']}, "
            f"which fails: {type(exc).__name__}: {exc} (give every parameter a default)"
        ) from None
    try:
        page_color_of(model)
    except ValueError as exc:
        raise UsageError(f"{model_cls.__name__}.{exc}") from None


def cmd_viz(args: argparse.Namespace) -> int:
    import importlib.util

    from abm.viz import SCENARIO_VARIABLE, exposure_warning, page_address, run_server

    check_address(args.host, args.port)
    if warning := exposure_warning(args.host):
        print(warning, file=sys.stderr)
    app = scenario_app(args.scenario)  # a bad name: one line, before any address is printed
    if args.generic:
        app = None
    for module, package in (("solara", "solara"), ("solara_assets", "solara-assets")):
        if importlib.util.find_spec(module) is None:
            raise UsageError(f"abm viz needs {package}: pip install -e '.[viz]'")
    cmd, env = viz_command(app or GENERIC_APP, args.host, args.port), viz_environment()
    if app is None:  # the server resolves the name as here (from the same folder)
        check_generic_page(args.scenario)
        env[SCENARIO_VARIABLE] = args.scenario
    if args.dry_run:
        setting = f"{SCENARIO_VARIABLE}={shlex.quote(args.scenario)} " if app is None else ""
        print(setting + " ".join(cmd))
        return 0
    address = page_address(args.host, args.port)
    sys.stdout.flush()
    sys.stderr.flush()
    # the server as a child, stopped with abm viz; its address printed once it answers
    announce = f"abm viz: {args.scenario} at {address} (Ctrl+C stops)"
    return run_server(cmd, env, args.host, args.port, announce)


def _add_new_parser(sub: Any) -> None:
    from abm.scaffold import SPACES, TEMPLATES

    new = sub.add_parser(
        "new",
        help="write a ready scenario package (pyproject, model, agents, tests) into ./NAME",
        description="A scenario package of your own, outside this repository: its "
        "pyproject.toml registers the model (abm.scenarios) and its report section "
        "(abm.reproduce); `pip install -e NAME` makes every abm command know it.",
    )
    new.add_argument(
        "name",
        help="the scenario's name: ASCII letters, digits, '_' and '-', starting with a letter "
        "and ending in a letter or digit, not a Python keyword (the package is the name with "
        "'-' as '_': my-swarm gives my_swarm)",
    )
    new.add_argument(
        "--template",
        choices=TEMPLATES,
        default="game",
        help="the model: game (default), a prisoner's dilemma whose players' traits learn "
        "from their payoffs; grid, grazers moving on an OrthogonalMooreGrid whose grass (a "
        "PropertyLayer) regrows; swarm, a swarm in a ContinuousSpace whose traits learn "
        "whether company pays",
    )
    new.add_argument(
        "--space",
        choices=SPACES,
        default=None,
        help="the Mesa space of the game template: an OrthogonalMooreGrid (default), a "
        "ContinuousSpace or a Network",
    )
    new.set_defaults(func=cmd_new)


def cmd_new(args: argparse.Namespace) -> int:
    from abm.scaffold import write_package

    try:
        target = write_package(
            args.name, space=args.space, template=args.template, where=Path.cwd()
        )
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    kind = f"game, {args.space or 'grid'}" if args.template == "game" else args.template
    print(f"abm new: wrote the scenario {args.name!r} ({kind}) in {target}")
    print(f"  pip install -e {target}   # then: abm list, abm run {args.name}, abm viz {args.name}")
    return 0


def _show(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    text = repr(value) if not isinstance(value, str) else value
    return text if len(text) <= 70 else text[:67] + "..."


def _add_check_parser(sub: Any) -> None:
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
    ck.add_argument("--alpha", type=float, default=0.05, help="the tests' level (0.05)")
    ck.add_argument(
        "--seed", type=_seed, default=None, help="root seed (default: the folder's, else 0)"
    )
    _add_engine_options(ck)
    ck.set_defaults(func=cmd_check)


def cmd_check(args: argparse.Namespace) -> int:
    import json

    from abm.check import CHECK_JSON, CHECK_MD, STUDIES, ExploreCheck, run_check
    from abm.check_calibrate import CalibrateCheck
    from abm.check_search import SearchCheck
    from abm.check_sensitivity import SensitivityCheck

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
        from abm.sensitivity import parse_factor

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
        )  # fmt: skip
    elif args.study == "calibrate":
        config = CalibrateCheck(
            args.scenario, tuple(args.param), log=tuple(args.log), readings=args.readings,
            quick=args.quick, missions=args.missions, population=args.population,
            generations=args.generations, min_eps=args.min_eps, rank_draws=args.rank_draws,
            truths=truths, seed=seed,
        )  # fmt: skip
    else:
        config = ExploreCheck(
            args.scenario, truths=truths, replications=args.replications,
            quick=args.quick, truth=args.truth, se=args.se,
            reference_runs=args.reference_runs, race=args.race, confidence=args.confidence,
            budget=args.budget, seed=seed, alpha=args.alpha,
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


# --------------------------------------------------------------------------- abm search


def _add_search_parser(sub: Any) -> None:
    se = sub.add_parser(
        "search",
        help="search the whole reading space and loose numbers on Optuna (resumable)",
        description="Optuna over every reading choice of the scenario and each --param: "
        "trials scored by the explorer's test per table (both errors; the sampler minimises "
        "its distance d' V^-1 d per number); one objective "
        "per table (multi-objective TPE: the Pareto front) or --objectives combined (TPE, "
        "missions by successive halving). Writes OUT/search.csv, OUT/front.csv, "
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
    se.set_defaults(func=cmd_search)


def cmd_search(args: argparse.Namespace) -> int:
    from abm.explore import load_spec, read_targets
    from abm.search import CONFIG, run_search
    from abm.sweep.executors import ENGINES
    from abm.validation import check_choice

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
    from abm.search_repeats import REPEATS_JSON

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
        )  # fmt: skip
        from abm.search import summary_lines

        for line in summary_lines(res)[2:]:
            print(line)
        why = "the stopping rule" if res.stopped == "patience" else "the budget"
        where = f"{len(res.table)} trials, stopped by {why}; trials in {args.out / 'search.csv'}"
        return res.summary, where

    return study_exit("search", seed, args.out, run)


def _repeats(args: argparse.Namespace, spec: Any, targets: Any, seed: int) -> tuple[Any, str]:
    """``abm search --repeats K``: the K searches and the importances' spread."""
    from abm.search_repeats import repeats_lines, run_repeats

    res = run_repeats(
        args.scenario, args.out, repeats=args.repeats, seed=seed, params=args.param,
        log=args.log, budget=args.budget, objectives=args.objectives, engine=args.engine,
        workers=args.workers, address=args.address, patience=args.patience,
        min_missions=args.min_missions, max_missions=args.max_missions, targets=targets,
        quick=args.quick, spec=spec, progress=not args.no_progress,
    )  # fmt: skip
    for line in repeats_lines(res, seed)[2:]:
        print(line)
    return res.summary, f"{args.repeats} searches; importances in {args.out / 'importances.csv'}"


def _add_folder_parser(sub: Any) -> None:
    fo = sub.add_parser(
        "folder",
        help="say which layout a results folder holds; --migrate rewrites an old one",
        description="Print the study kind of a results folder (sweep, explore, sensitivity, "
        "calibrate) and, for each of its sweep folders, its layout, runs and chunks. "
        "--migrate rewrites a layout-1 folder (dataclass values keyed by repr) to layout 2 "
        "(keyed by value) in place, atomically (docs/results-folder.md).",
    )
    fo.add_argument("folder", type=_path, help="a results folder (sweep or study)")
    fo.add_argument("--migrate", action="store_true", help="rewrite layout 1 to layout 2")
    fo.set_defaults(func=cmd_folder)


def cmd_folder(args: argparse.Namespace) -> int:
    from abm.sweep.layout import describe, migrate, study_kind, sweep_folders
    from abm.sweep.storage import folder_path

    out = folder_path(args.folder, "folder")
    if not out.is_dir():
        raise UsageError(f"folder {str(out)!r} does not exist")
    kind = study_kind(out)
    folders = sweep_folders(out)
    print(f"{out}: {kind}" + ("" if kind == "sweep" else f" study, {len(folders)} sweep folder(s)"))
    for folder in folders:
        if args.migrate:
            n = migrate(folder)
            print(f"{folder}: migrated {n} runs file(s) to layout 2" if n else f"{folder}: ok")
        print(describe(folder).line())
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """The ``abm`` command: its exit code. Ctrl+C at any point is one line and exit code 130
    (while the command starts, too: abm.exits); as the command, it ends once its work is
    done even if a model left threads running (one line names them)."""
    from abm import exits

    exits.started()
    try:
        try:
            code = _command(argv)
        except KeyboardInterrupt:  # while the parser is built (its imports)
            print(exits.INTERRUPTED, file=sys.stderr)
            code = exits.EXIT_INTERRUPTED
        except Exception:  # a bug: the traceback and exit code 1 Python gives, past any threads
            if not exits.started_as_command():
                raise
            import traceback

            traceback.print_exc()
            code = EXIT_FAILED
    except KeyboardInterrupt:  # Ctrl+C as the line above was printed
        code = exits.EXIT_INTERRUPTED
    if exits.started_as_command():
        return exits.finish(code)
    return code


def _command(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2), already printed
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    given = os.environ.get(TRACEBACK_VARIABLE)
    if args.traceback:  # for the runs of this command, in worker processes too
        os.environ[TRACEBACK_VARIABLE] = "1"
    try:
        return args.func(args)
    except UsageError as exc:  # what the user typed: one line, exit 2
        print(f"abm: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("abm: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader went away (`abm run ... | head`): stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OutputError as exc:  # a full disk while writing results: one line, exit 1
        print(f"abm: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_FAILED
    except Exception as exc:  # a model's exception, or a bug: one line (or all), exit 1
        return _failure(args.command, exc, traceback_wanted())
    finally:
        if given is None:
            os.environ.pop(TRACEBACK_VARIABLE, None)
        else:
            os.environ[TRACEBACK_VARIABLE] = given


def _failure(command: str, exc: Exception, show_traceback: bool = False) -> int:
    """Report an exception of a model (a :class:`ModelError`: the model and the step named)
    or of abm itself in one line, after its whole traceback when ``show_traceback``; exit 1."""
    if show_traceback:
        import traceback

        traceback.print_exception(exc.error if isinstance(exc, ModelError) else exc)
    text = str(exc) if isinstance(exc, ModelError) else f"{type(exc).__name__}: {exc}"
    hint = "" if show_traceback else f" ({TRACEBACK_HINT})"
    print(f"abm {command}: {_one_line(text)}{hint}", file=sys.stderr)
    return EXIT_FAILED


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text if len(text) <= 400 else text[:397] + "..."


if __name__ == "__main__":
    sys.exit(main())
