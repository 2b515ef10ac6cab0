"""``abm new``: a ready scenario package of one's own (:mod:`abm.scaffold`)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from abm.core.errors import UsageError


def add_parser(sub: Any) -> None:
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
