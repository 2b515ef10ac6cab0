"""``abm reproduce``: the paper's tables and figures (:mod:`abm.studies.report`)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from abm.cli.common import _path, prepare_out_folder
from abm.core.errors import UsageError


def add_parser(sub: Any) -> None:
    rep = sub.add_parser("reproduce", help="reproduce the paper's tables and figures")
    rep.add_argument("--out", type=_path, default=Path("report"), help="output folder")
    rep.add_argument("--quick", action="store_true", help="fewer replications (< 1 minute)")
    rep.add_argument(
        "--only", action="append", default=None, help="run only sections matching this name"
    )
    rep.add_argument("--no-progress", action="store_true", help="hide progress bars")
    rep.set_defaults(func=cmd_reproduce)


def cmd_reproduce(args: argparse.Namespace) -> int:
    from abm.studies.report import run_reproduce

    if any(not name.strip() for name in args.only or []):
        raise UsageError("--only must name a report section; got an empty name")
    prepare_out_folder(args.out)
    path = run_reproduce(args.out, quick=args.quick, only=args.only, progress=not args.no_progress)
    print(f"wrote {path}")
    return 0
