"""``abm folder``: which layout a results folder holds; ``--migrate`` rewrites an old one."""

from __future__ import annotations

import argparse
from typing import Any

from abm.cli.common import _path
from abm.core.errors import UsageError


def add_parser(sub: Any) -> None:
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
    from abm.studies.sweep.layout import describe, migrate, study_kind, sweep_folders
    from abm.studies.sweep.storage import folder_path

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
