"""The array layer: a swarm's per-agent state as named numpy arrays, agents as row views.

A model that wants speed keeps what its agents know in one :class:`SwarmArrays` (one row
per agent, one named array per quantity), hands each agent its row (:meth:`SwarmArrays.bind`:
``agent.index``, ``agent.swarm`` and, for a ``PersonalityAgent``, its traits as a row of
``swarm.traits``) and declares the per-agent attributes it reads through the arrays with
:class:`SwarmRow`. The agents stay Mesa agents (reporters, pages, ``batch_run`` see them),
while the model's step works on the whole arrays at once: a law's ``update`` over
``swarm.traits`` (:mod:`abm.laws`), ``BoltzmannRule.choose_many`` over an ``(N, m)`` array
of utilities, or a compiled loop (numba) over ``swarm.arrays``, a named tuple numba takes
as one argument; :mod:`abm.kernels` has compiled helpers for such a loop.

Nothing here imports numba: ``import abm`` stays light.
"""

from __future__ import annotations

from collections import namedtuple
from collections.abc import Iterable
from typing import Any

import numpy as np

from abm.core.validation import check_int


class SwarmArrays:
    """Named per-agent arrays of one swarm: ``swarm.<name>`` has one row per agent.

    Args:
        n: number of agents (rows), >= 0.
        **columns: name -> ``width`` (``0`` or ``()`` for one value per agent, an int
            ``k`` for ``k`` values per agent) or ``(width, dtype)``; float64 by default.
            Every array starts at zero (False for bool).

    >>> swarm = SwarmArrays(3, traits=2, rewards=2, cell=(0, np.int64), hit=(0, bool))
    >>> swarm.traits.shape, swarm.cell.dtype.name, swarm.names
    ((3, 2), 'int64', ('traits', 'rewards', 'cell', 'hit'))
    """

    def __init__(self, n: int, **columns: Any) -> None:
        self.n = check_int("n", n, low=0)
        if not columns:
            raise ValueError("SwarmArrays needs at least one column (name=width)")
        self._arrays: dict[str, np.ndarray] = {}
        for name, spec in columns.items():
            width, dtype = spec if isinstance(spec, tuple) and len(spec) == 2 else (spec, float)
            shape = (self.n,) if width in (0, ()) else (self.n, check_int(name, width, low=1))
            self._arrays[name] = np.zeros(shape, dtype=dtype)
        self._tuple()

    def _tuple(self) -> None:
        #: The arrays as one named tuple (the same objects, in column order): unpack it into
        #: a kernel's arguments (``kernel(*swarm.arrays, ...)``).
        self.arrays = namedtuple("Arrays", self._arrays)(**self._arrays)

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        del state["arrays"]  # a class made here does not pickle; rebuilt on loading
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._tuple()

    @property
    def names(self) -> tuple[str, ...]:
        """The column names, in the order given."""
        return tuple(self._arrays)

    def __getattr__(self, name: str) -> np.ndarray:
        arrays = self.__dict__.get("_arrays", {})
        if name in arrays:
            return arrays[name]
        raise AttributeError(f"swarm has no array {name!r}; its arrays are {tuple(arrays)}")

    def __contains__(self, name: str) -> bool:
        return name in self._arrays

    def __len__(self) -> int:
        return self.n

    def __repr__(self) -> str:
        cols = ", ".join(f"{k}{list(v.shape[1:])}" for k, v in self._arrays.items())
        return f"SwarmArrays(n={self.n}: {cols})"

    def bind(self, agents: Iterable[Any]) -> None:
        """Give the agents rows 0, 1, ... in order: ``agent.index`` and ``agent.swarm``,
        and (for agents with ``bind_traits``, if the swarm has a ``traits`` array) their
        current traits copied into their row, which they view from then on."""
        agents = list(agents)
        if len(agents) != self.n:
            raise ValueError(f"bind needs one agent per row ({self.n}); got {len(agents)}")
        traits = self._arrays.get("traits")
        for i, agent in enumerate(agents):
            agent.index = i
            agent.swarm = self
            if traits is not None and hasattr(agent, "bind_traits"):
                agent.bind_traits(traits[i])


class SwarmRow:
    """An agent attribute stored in its row of ``agent.swarm``: declare it on the class.

    ``eaten = SwarmRow()`` makes ``agent.eaten`` read ``agent.swarm.eaten[agent.index]`` (a
    Python scalar for a one-value column, a read-only view of the row otherwise) and
    ``agent.eaten = v`` write it. ``SwarmRow("other_name")`` reads another column.
    """

    def __init__(self, column: str | None = None) -> None:
        self.column = column

    def __set_name__(self, owner: type, name: str) -> None:
        self.column = self.column or name

    def __get__(self, agent: Any, owner: type | None = None) -> Any:
        if agent is None:
            return self
        row = getattr(agent.swarm, self.column)[agent.index]
        if isinstance(row, np.ndarray):
            view = row.view()
            view.flags.writeable = False
            return view
        return row.item()

    def __set__(self, agent: Any, value: Any) -> None:
        getattr(agent.swarm, self.column)[agent.index] = value
