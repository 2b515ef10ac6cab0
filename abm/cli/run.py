"""``abm run``: one run of a scenario, its summary printed and its collector's
rows written (``--out``, streamed with ``--stream``)."""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any

from abm.cli.common import (
    MAX_STEPS,
    PLAIN_MODEL_HELP,
    _add_common_run_options,
    _bounded,
    _existing_parent,
    _path,
    _show,
)
from abm.core.atomic import write_atomic
from abm.core.errors import UsageError
from abm.core.params import parse_params
from abm.core.scenarios import check_parameters, resolve_model


def add_parser(sub: Any) -> None:
    run = sub.add_parser(
        "run", help="run one scenario and print its summary", epilog=PLAIN_MODEL_HELP
    )
    run.add_argument("scenario", help="scenario name (see `abm list`) or package.module:Class")
    _add_common_run_options(run)
    run.add_argument(
        "--steps", "--max-steps", dest="steps", type=_bounded(1, MAX_STEPS), default=None,
        help="stop after this many steps (--max-steps as abm sweep spells it)",
    )  # fmt: skip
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


def cmd_run(args: argparse.Namespace) -> int:
    import numpy as np

    from abm.core.model import build_model, run_model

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
    from abm.core.collect import ArrayCollector, ParquetSink
    from abm.core.model import run_model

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
