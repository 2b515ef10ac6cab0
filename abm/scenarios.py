"""Scenario discovery through the ``abm.scenarios`` entry-point group.

The framework never imports a scenario module by name: each scenario package
advertises its Model class in ``pyproject.toml``, and this registry loads it on demand.
"""

from __future__ import annotations

import inspect
from importlib.metadata import entry_points
from typing import Any

GROUP = "abm.scenarios"


def scenario_names() -> list[str]:
    """Names of the installed scenarios, sorted."""
    return sorted(ep.name for ep in entry_points(group=GROUP))


def load_scenario(name: str) -> type:
    """The Model class registered under ``name``."""
    eps = {ep.name: ep for ep in entry_points(group=GROUP)}
    if name not in eps:
        accepted = ", ".join(sorted(eps)) or "(none installed)"
        raise ValueError(f"scenario must be one of {accepted}; got {name!r}")
    return eps[name].load()


def model_parameters(model_cls: type) -> dict[str, Any]:
    """The keyword parameters of a model's ``__init__`` with their defaults."""
    sig = inspect.signature(model_cls.__init__)
    return {
        p.name: p.default
        for p in sig.parameters.values()
        if p.name != "self" and p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)
    }


def check_parameters(model_cls: type, params: dict[str, Any]) -> None:
    """Raise ValueError if ``params`` names a parameter the model does not take."""
    known = model_parameters(model_cls)
    for name in params:
        if name not in known:
            accepted = ", ".join(sorted(known))
            raise ValueError(
                f"{model_cls.__name__} has no parameter {name!r}; accepted: {accepted}"
            )
