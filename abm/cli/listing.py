"""``abm list``: the installed scenarios and their parameters."""

from __future__ import annotations

import argparse
from typing import Any

from abm.cli.common import _show
from abm.core.scenarios import load_scenario, model_parameters, scenario_names


def add_parser(sub: Any) -> None:
    lst = sub.add_parser("list", help="list the installed scenarios and their parameters")
    lst.set_defaults(func=cmd_list)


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
