"""The ``abm`` command line: run a scenario, reproduce the paper's tables and figures.

Every bad input (unknown scenario, unknown parameter, a value out of range, an output
that cannot be written: a :class:`~abm.core.errors.UsageError`) prints one line naming the
problem and exits with code 2, never a traceback. Exit code 1: runs failed (stored failures
included, see :func:`study_exit`), readings ``abm explore`` left unranked (a metric missing
in all their runs), results could not be written (a full disk: one line), or a model raised
(one line naming the model and the step; ``--traceback`` or ``ABM_TRACEBACK=1`` shows the
whole traceback; docs/errors.md). A refused command makes no output folder, and
a results folder has one writer at a time (:mod:`abm.core.lock`).

The command is a package, one module per subcommand (:mod:`abm.cli.run`, :mod:`abm.cli.sweep`,
...: each an ``add_parser(sub)`` and its ``cmd_<name>``), the parser and :func:`main` in
:mod:`abm.cli.command`, what they share in :mod:`abm.cli.common`. The names the one-file
``abm/cli.py`` had are importable from here as before.
"""

from __future__ import annotations

from abm.cli.calibrate import cmd_calibrate
from abm.cli.check import cmd_check
from abm.cli.command import build_parser, main
from abm.cli.common import (
    EXIT_FAILED,
    EXIT_USAGE,
    MAX_REPLICATIONS,
    MAX_STEPS,
    PLAIN_MODEL_HELP,
    TRACEBACK_HINT,
    check_out_writable,
    prepare_out_folder,
    study_exit,
)
from abm.cli.discover import cmd_discover
from abm.cli.explore import cmd_explore
from abm.cli.folder import cmd_folder
from abm.cli.listing import cmd_list
from abm.cli.new import cmd_new
from abm.cli.reproduce import cmd_reproduce
from abm.cli.run import agents_path, cmd_run, write_collected
from abm.cli.search import cmd_search
from abm.cli.sensitivity import cmd_sensitivity
from abm.cli.sweep import cmd_sweep
from abm.cli.viz import (
    GENERIC_APP,
    check_address,
    check_generic_page,
    cmd_viz,
    scenario_app,
    viz_command,
    viz_environment,
)

__all__ = [
    "EXIT_FAILED",
    "EXIT_USAGE",
    "GENERIC_APP",
    "MAX_REPLICATIONS",
    "MAX_STEPS",
    "PLAIN_MODEL_HELP",
    "TRACEBACK_HINT",
    "agents_path",
    "build_parser",
    "check_address",
    "check_generic_page",
    "check_out_writable",
    "cmd_calibrate",
    "cmd_check",
    "cmd_discover",
    "cmd_explore",
    "cmd_folder",
    "cmd_list",
    "cmd_new",
    "cmd_reproduce",
    "cmd_run",
    "cmd_search",
    "cmd_sensitivity",
    "cmd_sweep",
    "cmd_viz",
    "main",
    "prepare_out_folder",
    "scenario_app",
    "study_exit",
    "viz_command",
    "viz_environment",
    "write_collected",
]
