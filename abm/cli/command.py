"""The ``abm`` command: its parser, made of one module's parser per subcommand, and
:func:`main`, which runs a command under the exit-code contract of :mod:`abm.cli`."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from abm.cli import (
    calibrate,
    check,
    discover,
    explore,
    folder,
    listing,
    new,
    reproduce,
    run,
    search,
    sensitivity,
    sweep,
    viz,
)
from abm.cli.common import EXIT_FAILED, EXIT_USAGE, TRACEBACK_HINT, _add_traceback_option, _Parser
from abm.core.atomic import OutputError
from abm.core.errors import (
    TRACEBACK_VARIABLE,
    ModelError,
    UsageError,
    interrupt_within,
    traceback_wanted,
)

#: The subcommands, each a module with ``add_parser(sub)`` (its ``cmd_<name>`` set as
#: the parser's ``func``), in the order ``abm --help`` lists them.
COMMANDS = (run, reproduce, listing, viz, sweep, explore, sensitivity, new, calibrate,
            discover, check, search, folder)  # fmt: skip


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="abm", description="Personality-trait swarm models (Givigi & Schwartz) on Mesa."
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for command in COMMANDS:  # in the order `abm --help` lists them
        command.add_parser(sub)
    _add_traceback_option(parser, sub.choices.values())  # last: every command takes it
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """The ``abm`` command: its exit code. Ctrl+C at any point is one line and exit code 130
    (while the command starts, too: abm.exits); as the command, it ends once its work is
    done even if a model left threads running (one line names them)."""
    from abm.core import exits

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
        if interrupt_within(exc) is not None:  # Ctrl+C inside an import it made
            print("abm: interrupted", file=sys.stderr)
            return 130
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
