"""The ``abm`` command line: run a scenario, reproduce the paper's tables and figures.

Every bad input (unknown scenario, unknown parameter, a value out of range) prints one
line naming the problem and exits with code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from abm.params import parse_params
from abm.scenarios import check_parameters, load_scenario, model_parameters, scenario_names

EXIT_USAGE = 2


class UsageError(ValueError):
    """A problem with what the user typed (reported in one line, exit code 2)."""


def _add_common_run_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--param",
        "-p",
        action="append",
        metavar="NAME=VALUE",
        help="a model parameter (repeatable), e.g. --param eta=0.1",
    )
    p.add_argument("--seed", type=int, default=None, help="seed of the model's generators")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="abm", description="Personality-trait swarm models (Givigi & Schwartz) on Mesa."
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    run = sub.add_parser("run", help="run one scenario and print its summary")
    run.add_argument("scenario", help="scenario name (see `abm list`)")
    _add_common_run_options(run)
    run.add_argument("--steps", type=int, default=None, help="stop after this many steps")
    run.add_argument(
        "--out", type=Path, default=None, help="write the collected data to this .csv or .parquet"
    )
    run.set_defaults(func=cmd_run)

    rep = sub.add_parser("reproduce", help="reproduce the paper's tables and figures")
    rep.add_argument("--out", type=Path, default=Path("report"), help="output folder")
    rep.add_argument("--quick", action="store_true", help="fewer replications (< 1 minute)")
    rep.add_argument(
        "--only", action="append", default=None, help="run only sections matching this name"
    )
    rep.add_argument("--no-progress", action="store_true", help="hide progress bars")
    rep.set_defaults(func=cmd_reproduce)

    lst = sub.add_parser("list", help="list the installed scenarios and their parameters")
    lst.set_defaults(func=cmd_list)

    viz = sub.add_parser("viz", help="explore a scenario in the browser (Solara)")
    viz.add_argument("scenario", help="scenario name (see `abm list`)")
    viz.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
    viz.add_argument("--port", type=int, default=8765, help="port to listen on (default 8765)")
    viz.set_defaults(func=cmd_viz)
    _add_sweep_parser(sub)
    return parser


def _add_sweep_parser(sub: Any) -> None:
    sw = sub.add_parser(
        "sweep",
        help="run a replicated parameter sweep into a Parquet folder (resumable)",
        description="Full factorial sweep; re-running into the same --out resumes it.",
    )
    sw.add_argument("scenario", help="scenario name (see `abm list`) or package.module:Class")
    sw.add_argument(
        "--param",
        "-p",
        action="append",
        metavar="NAME=VALUES",
        help="a parameter (repeatable): a range 0:20[:step], a list a,b,c or one value",
    )
    sw.add_argument("--replications", "-r", type=int, default=1, help="runs per design point")
    sw.add_argument("--out", type=Path, required=True, help="output folder (Parquet dataset)")
    sw.add_argument("--engine", default="processes", help="processes (default), dask or serial")
    sw.add_argument("--address", default=None, help="dask scheduler to join (tcp://host:8786)")
    sw.add_argument(
        "--seed", type=int, default=None, help="root seed (default: the folder's, else fresh)"
    )
    sw.add_argument("--max-steps", type=int, default=None, help="stop each run after N steps")
    sw.add_argument("--chunk-size", type=int, default=None, help="runs per task")
    sw.add_argument("--workers", type=int, default=None, help="worker processes (default: cores)")
    sw.add_argument(
        "--collect-steps", action="store_true", help="also store per-step DataCollector frames"
    )
    sw.add_argument("--no-progress", action="store_true", help="hide the progress bar")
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
    seed = args.seed if args.seed is not None else resume_seed(args.out)
    sweep = Sweep(
        args.scenario,
        params,
        replications=args.replications,
        seed=seed,
        max_steps=args.max_steps,
        collect_steps=args.collect_steps,
    )
    try:
        summary = run_sweep(
            sweep,
            args.out,
            engine=args.engine,
            workers=args.workers,
            address=args.address,
            chunk_size=args.chunk_size,
            progress=not args.no_progress,
        )
    except KeyboardInterrupt:
        print("abm sweep: interrupted; re-run the same command to resume", file=sys.stderr)
        return 130
    print(f"abm sweep: {summary.line()}; root seed {sweep.seed}; results in {args.out}")
    return 0 if summary.ok else 1


def cmd_run(args: argparse.Namespace) -> int:
    model_cls = load_scenario(args.scenario)
    params = parse_params(args.param)
    check_parameters(model_cls, params)
    if args.steps is not None and args.steps < 1:
        raise UsageError(f"--steps must be a positive integer; got {args.steps}")
    if args.out is not None and args.out.suffix not in (".csv", ".parquet"):
        raise UsageError(f"--out must end in .csv or .parquet; got {str(args.out)!r}")
    model = model_cls(**params, rng=args.seed)
    metrics = model.run(max_steps=args.steps)
    print(f"{args.scenario}: {model.steps} steps (seed {args.seed})")
    width = max((len(k) for k in metrics), default=0)
    for key, value in metrics.items():
        print(f"  {key:<{width}}  {_show(value)}")
    if args.out is not None:
        for path in write_collected(model, args.out):
            print(f"wrote {path}")
    return 0


def write_collected(model: Any, out: Path) -> list[Path]:
    """Write a model's DataCollector frames: model rows to ``out``, agent rows beside it."""
    out.parent.mkdir(parents=True, exist_ok=True)
    dc = model.datacollector
    frames = [(out, dc.get_model_vars_dataframe())]
    if dc.agent_reporters:
        agents = out.with_name(f"{out.stem}_agents{out.suffix}")
        frames.append((agents, dc.get_agent_vars_dataframe()))
    written = []
    for path, df in frames:
        df = df.map(lambda v: str(v) if isinstance(v, list | tuple) else v)
        if path.suffix == ".parquet":
            df.to_parquet(path)
        else:
            df.to_csv(path)
        written.append(path)
    return written


def cmd_reproduce(args: argparse.Namespace) -> int:
    from abm.report import run_reproduce

    path = run_reproduce(args.out, quick=args.quick, only=args.only, progress=not args.no_progress)
    print(f"wrote {path}")
    return 0


def cmd_list(args: argparse.Namespace) -> int:
    for name in scenario_names():
        cls = load_scenario(name)
        params = ", ".join(f"{k}={_show(v)}" for k, v in model_parameters(cls).items())
        print(f"{name}: {cls.__name__}({params})")
    return 0


def scenario_app(name: str) -> Path:
    """The SolaraViz page of a scenario: ``app.py`` beside its Model's module, else the
    framework's generic page (abm/viz.py), written as a one-line app to a temp folder."""
    import importlib.util
    import tempfile

    from abm.viz import app_source

    package = load_scenario(name).__module__.rpartition(".")[0]
    spec = importlib.util.find_spec(package) if package else None
    folders = list(spec.submodule_search_locations or []) if spec else []
    for folder in folders:
        app = Path(folder) / "app.py"
        if app.is_file():
            return app
    safe = "".join(c if c.isalnum() else "_" for c in name)
    app = Path(tempfile.gettempdir()) / "abm-viz" / f"{safe}_app.py"
    app.parent.mkdir(parents=True, exist_ok=True)
    app.write_text(app_source(name))
    return app


def viz_command(app: Path, host: str, port: int) -> list[str]:
    """The ``solara run`` command line that serves ``app`` on ``host:port``."""
    return [
        *(sys.executable, "-m", "solara", "run", str(app)),
        *("--host", host, "--port", str(port), "--no-open", "--production"),
    ]


def cmd_viz(args: argparse.Namespace) -> int:
    import importlib.util
    import os
    import subprocess

    if not 0 < args.port < 65536:
        raise UsageError(f"--port must be between 1 and 65535; got {args.port}")
    app = scenario_app(args.scenario)
    for module, package in (("solara", "solara"), ("solara_assets", "solara-assets")):
        if importlib.util.find_spec(module) is None:
            raise UsageError(f"abm viz needs {package}: pip install -e '.[viz]'")
    # Solara's assets come from solara-assets in the venv; nothing is fetched or reported.
    env = {**os.environ, "SOLARA_TELEMETRY_MIXPANEL_ENABLE": "False"}
    print(f"abm viz: {args.scenario} at http://{args.host}:{args.port}/ (Ctrl+C stops)")
    sys.stdout.flush()
    return subprocess.call(viz_command(app, args.host, args.port), env=env)


def _show(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    text = repr(value) if not isinstance(value, str) else value
    return text if len(text) <= 70 else text[:67] + "..."


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except ValueError as exc:  # bad input: one line, exit 2
        print(f"abm: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("abm: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
