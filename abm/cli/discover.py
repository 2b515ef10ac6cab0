"""``abm discover``: PRIM scenario discovery over a study's folder (:mod:`abm.studies.discover`)."""

from __future__ import annotations

import argparse
from typing import Any

from abm.cli.common import _bounded, _path


def add_parser(sub: Any) -> None:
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


def cmd_discover(args: argparse.Namespace) -> int:
    from abm.studies.discover import run_discover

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
