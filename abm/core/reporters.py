"""Standard DataCollector reporters for personality-trait swarms.

Model level ``mean_<trait>`` and ``std_<trait>`` (population spread, ddof = 0); agent
level ``<trait>``. The names never collide, which matters because ``mesa.batch_run``
merges model and agent reporters into one dict per row.

Every reporter made here pickles and deep-copies (a partial of a module-level function or
a small class, never a closure), so a model holding its DataCollector does too.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from typing import Any

import mesa
import numpy as np

from abm.core.agent import PersonalityAgent


def _swarm_traits(model: mesa.Model, name: str, agents: Callable | None) -> np.ndarray:
    group = model.agents if agents is None else agents(model)
    return np.array(
        [a.trait(name) for a in group if isinstance(a, PersonalityAgent) and name in a.trait_names]
    )


def _n_bearers(model: mesa.Model, name: str) -> int:
    """How many of the model's agents carry the trait ``name`` (one look per agent type)."""
    n = 0
    for kind, group in model.agents_by_type.items():
        if not issubclass(kind, PersonalityAgent) or not len(group):
            continue
        names = kind.trait_names or next(iter(group)).trait_names
        n += len(group) if name in names else 0
    return n


def _live_rows(model: mesa.Model, data: np.ndarray, array: str, name: str) -> np.ndarray:
    """The rows of ``data`` that the model's agents carrying ``name`` view (bind_traits),
    in row order; ValueError if one of them reads no row of it (so cannot be counted)."""
    rows = []
    base = data.__array_interface__["data"][0]
    for agent in model.agents:
        if not isinstance(agent, PersonalityAgent) or name not in agent.trait_names:
            continue
        view = agent._traits
        offset = view.__array_interface__["data"][0] - base
        row, rest = divmod(offset, data.strides[0]) if data.strides[0] else (-1, 1)
        if rest or not 0 <= row < len(data) or not np.shares_memory(view, data):
            raise ValueError(
                f"trait reporters: agent {agent.unique_id} carries {name!r} but reads no row "
                f"of model.{array} (bind it with agent.bind_traits(model.{array}[i]))"
            )
        rows.append(row)
    return np.sort(np.asarray(rows, dtype=np.intp))


def _array_values(model: mesa.Model, array: str, column: int, name: str) -> np.ndarray:
    """Column ``column`` of the model's trait array over its live agents' rows: the whole
    column while every row has its agent (the one vectorised read), else only the rows
    the model's agents still view (a removed agent's row is left out)."""
    data = np.asarray(getattr(model, array))
    if data.ndim != 2:
        raise ValueError(f"trait reporters: model.{array} must be an (N, n) array")
    if _n_bearers(model, name) == len(data):
        return data[:, column]
    return data[_live_rows(model, data, array, name), column]


def trait_statistic(
    model: mesa.Model,
    *,
    name: str,
    column: int,
    agents: Callable | None = None,
    array: str | None = None,
    how: str = "mean",
) -> float:
    """The mean or the population standard deviation (ddof = 0) of the trait ``name`` over
    the model's PersonalityAgents (or the group ``agents`` picks, or column ``column`` of
    the trait array ``model.<array>``); NaN for an empty group.

    The standard model reporters are this function with the keywords bound
    (``functools.partial``): Mesa's DataCollector calls a partial with the model (any
    other callable object it calls with no argument, as a bound method), and a partial of
    a module-level function pickles, so a model holding the collector pickles and
    deep-copies (``agents``, if given, must pickle too: a module-level function).
    """
    if array is not None:
        values = _array_values(model, array, column, name)
    else:
        values = _swarm_traits(model, name, agents)
    if not values.size:
        return math.nan
    return float(values.mean() if how == "mean" else values.std())


class AgentTrait:
    """Agent reporter: the agent's value of one trait (NaN for an agent without it, of
    another type or a player without traits); picklable, unlike a closure."""

    def __init__(self, name: str) -> None:
        self.name = name

    def __call__(self, agent: Any) -> float:
        try:
            return agent.trait(self.name)
        except (AttributeError, ValueError):  # an agent without it (other type or player)
            return math.nan

    def __repr__(self) -> str:
        return f"AgentTrait({self.name!r})"


class AgentAttribute:
    """Agent reporter: the agent's attribute ``name``, as Mesa reads a reporter given as a
    string, but picklable (Mesa's DataCollector wraps a string agent reporter in a
    closure, which neither pickles nor deep-copies).

    :func:`trait_reporters` turns a scenario's string agent reporters into these.
    """

    def __init__(self, name: str, reporter: str | None = None) -> None:
        self.name = name
        #: the reporter's name in the collector (for the error message)
        self.reporter = name if reporter is None else reporter

    def __call__(self, agent: Any) -> Any:
        try:
            return getattr(agent, self.name)
        except AttributeError as exc:
            raise AttributeError(
                f"Agent {agent.unique_id} of type {type(agent).__name__} has no attribute "
                f"{self.name!r} (reporter: {self.reporter!r})"
            ) from exc

    def __repr__(self) -> str:
        return f"AgentAttribute({self.name!r}, reporter={self.reporter!r})"


def trait_model_reporters(
    trait_names: Sequence[str],
    *,
    agents: Callable[[mesa.Model], Any] | None = None,
    array: str | None = None,
) -> dict[str, Callable[[mesa.Model], float]]:
    """``{"mean_<t>": ..., "std_<t>": ...}`` over the model's PersonalityAgents.

    ``agents`` (``model -> iterable``) narrows the group, e.g. to the robots still
    active; agents without a trait are left out of its mean. An empty group gives NaN.
    ``array`` instead names a model attribute holding the swarm's ``(N, n)`` trait array
    (columns in ``trait_names`` order), whose rows the agents view
    (:meth:`~abm.agent.PersonalityAgent.bind_traits`): one vectorised read, for large
    swarms, while the array has one row per agent carrying the trait. When it has more
    (an agent was removed: ``agent.remove()`` leaves its row in the array) only the rows
    the model's agents still view are counted, found through their views (one pass over
    the agents); an agent carrying the trait that views no row of the array is a
    ValueError. The count is by agent type, so a removal together with an addition of an
    agent that does not view the array is not seen: bind every agent that carries the
    traits to a row.
    """
    if agents is not None and array is not None:
        raise ValueError("trait reporters take agents= or array=, not both")
    out: dict[str, Callable[[mesa.Model], float]] = {}
    for k, name in enumerate(trait_names):
        for how in ("mean", "std"):
            out[f"{how}_{name}"] = functools.partial(
                trait_statistic, name=name, column=k, agents=agents, array=array, how=how
            )
    return out


def trait_agent_reporters(trait_names: Sequence[str]) -> dict[str, Callable[[Any], float]]:
    """``{"<t>": ...}``: each agent's trait value (NaN for an agent without it)."""
    return {name: AgentTrait(name) for name in trait_names}


def trait_reporters(
    trait_names: Sequence[str],
    *,
    model_reporters: dict[str, Any] | None = None,
    agent_reporters: dict[str, Any] | None = None,
    agents: Callable[[mesa.Model], Any] | None = None,
    array: str | None = None,
) -> dict[str, dict[str, Any]]:
    """Keyword arguments for ``mesa.DataCollector``: the standard trait reporters merged
    with a scenario's own, refusing any name used twice (in either dict or across them).

    Every reporter made here pickles (a model holding the collector can be pickled,
    deep-copied or sent to a worker): a scenario's agent reporter given as an attribute
    name becomes an :class:`AgentAttribute`; its own callables must be module-level
    functions or picklable objects (not lambdas) for the model to pickle.

    >>> dc = mesa.DataCollector(**trait_reporters(["bold"], model_reporters={"food": "food"}))
    """
    model_out = trait_model_reporters(trait_names, agents=agents, array=array)
    agent_out = trait_agent_reporters(trait_names)
    for own, std in ((model_reporters or {}, model_out), (agent_reporters or {}, agent_out)):
        for key, reporter in own.items():
            if key in std:
                raise ValueError(f"reporter name {key!r} is already a standard trait reporter")
            if std is agent_out and isinstance(reporter, str):
                reporter = AgentAttribute(reporter, key)  # Mesa's own form is a closure
            std[key] = reporter
    clash = sorted(set(model_out) & set(agent_out))
    if clash:
        raise ValueError(
            f"reporter names must differ between model and agent level "
            f"(mesa.batch_run merges them); both have {clash}"
        )
    return {"model_reporters": model_out, "agent_reporters": agent_out}
