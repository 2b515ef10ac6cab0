"""What the ``abm`` subcommands share: exit codes and size bounds, argument types, the
options several commands take, the output-folder checks made before any work, and the
failure contract every study command keeps (:func:`study_exit`). The helpers keep the
names they had in the one-file ``abm/cli.py``.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from abm.core.errors import TRACEBACK_VARIABLE, UsageError
from abm.core.validation import MAX_SEED

if TYPE_CHECKING:
    from abm.studies.sweep import SweepSummary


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
    from abm.studies.sweep import IncompleteSweep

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

    from abm.studies.sweep import resume_seed

    if seed is not None:
        return seed
    stored = resume_seed(out / "runs") if (out / "runs").exists() else None
    return stored if stored is not None else int(np.random.SeedSequence().entropy % 2**63)


def _stored_calibration_seed(config: Path) -> int:
    """The seed a previous calibration stored in ``config``, else one drawn."""
    import json

    import numpy as np

    try:
        return int(json.loads(config.read_text())["seed"])
    except (OSError, ValueError, KeyError, TypeError):
        return int(np.random.SeedSequence().entropy % 2**63)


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


def _show(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    text = repr(value) if not isinstance(value, str) else value
    return text if len(text) <= 70 else text[:67] + "..."
