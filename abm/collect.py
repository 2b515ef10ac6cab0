"""A Mesa DataCollector whose records are rows of preallocated arrays.

A model that keeps its state in arrays fills one row per collection (model values) and one
block (a value per agent and column) with array copies or a compiled kernel, instead of
calling one reporter per value; the collector builds the same frames and records as
``mesa.DataCollector`` from them, so that ``get_model_vars_dataframe``,
``get_agent_vars_dataframe``, ``model_vars`` and ``mesa.batch_run`` see what they always did.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import mesa
import numpy as np
import pandas as pd

#: Kinds of agent column: real values ("float", NaN meaning "none yet", read back as None),
#: integers ("int", NaN for none), or a tuple of labels indexed by the stored code.
ColumnKind = str | tuple[str, ...]

#: fill(model_row, agent_block): write one collection into a (n_model_columns,) row and an
#: (n_agents, n_agent_columns) block, both float64.
Fill = Callable[[np.ndarray, np.ndarray], None]


class ArrayCollector(mesa.DataCollector):
    """DataCollector over preallocated float arrays, filled by the model.

    Parameters:
        model_columns: names of the model-level values (the frame's columns, in order).
        agent_columns: name -> kind of the per-agent values (see ColumnKind).
        agent_ids: the agents' unique_id, in the order of the agent block's rows.
        fill: called by :meth:`collect` with the row and block to write.
        capacity: collections to allocate at first (doubled when full).
        integer_columns: model columns holding whole numbers (a step count): int64 in the
            frame and ints in ``model_vars``, as Mesa gives an integer reporter.

    As in Mesa, agent records are keyed by ``model.time``: two collections at one time give
    two model rows but one set of agent rows (the later).
    """

    def __init__(
        self,
        model_columns: Sequence[str],
        agent_columns: Mapping[str, ColumnKind],
        agent_ids: Sequence[int],
        fill: Fill,
        capacity: int = 64,
        integer_columns: Sequence[str] = (),
    ) -> None:
        super().__init__()
        self.model_reporters = {name: name for name in model_columns}
        self.agent_reporters = {name: name for name in agent_columns}
        self._kinds = dict(agent_columns)
        self._integer = [k for k, name in enumerate(model_columns) if name in integer_columns]
        self._ids = np.asarray(agent_ids, dtype=np.int64)
        self._fill = fill
        capacity = max(1, int(capacity))
        self._model = np.empty((capacity, len(self.model_reporters)))
        self._agents = np.empty((capacity, len(self._ids), len(self._kinds)))
        self._n_model = 0
        self._agent_times: list[float] = []

    # Mesa's __init__ assigns these; here they are derived from the arrays.
    @property
    def model_vars(self) -> dict[str, list[Any]]:
        """Mesa's ``{reporter: [value per collection]}``."""
        rows = self._model[: self._n_model]
        out = {name: rows[:, k].tolist() for k, name in enumerate(self.model_reporters)}
        for k in self._integer:
            name = list(self.model_reporters)[k]
            out[name] = [int(v) for v in out[name]]
        return out

    @model_vars.setter
    def model_vars(self, value: dict) -> None:
        if value:
            raise AttributeError("ArrayCollector.model_vars is read from its arrays")

    @property
    def _agent_records(self) -> dict[float, list[tuple]]:
        """Mesa's ``{time: [(time, unique_id, value, ...) per agent]}``."""
        out = {}
        ids = self._ids.tolist()
        for k, time in enumerate(self._agent_times):
            columns = [
                self._python_values(c, self._agents[k, :, c]) for c in range(len(self._kinds))
            ]
            out[time] = [(time, ids[a], *(col[a] for col in columns)) for a in range(len(ids))]
        return out

    @_agent_records.setter
    def _agent_records(self, value: dict) -> None:
        if value:
            raise AttributeError("ArrayCollector._agent_records is read from its arrays")

    def _python_values(self, c: int, values: np.ndarray) -> list[Any]:
        kind = list(self._kinds.values())[c]
        if isinstance(kind, tuple):
            return [kind[int(v)] for v in values]
        if kind == "int":
            return [None if math.isnan(v) else int(v) for v in values]
        return [None if math.isnan(v) else v for v in values.tolist()]

    def _grow(self) -> None:
        cap = 2 * len(self._model)
        model = np.empty((cap, self._model.shape[1]))
        model[: len(self._model)] = self._model
        agents = np.empty((cap, *self._agents.shape[1:]))
        agents[: len(self._agents)] = self._agents
        self._model, self._agents = model, agents

    def collect(self, model: mesa.Model) -> None:
        """One collection at ``model.time``: the fill writes a new row and agent block."""
        if self._n_model == len(self._model) or len(self._agent_times) == len(self._agents):
            self._grow()
        time = model.time
        if self._agent_times and self._agent_times[-1] == time:
            block = len(self._agent_times) - 1  # same time: the agent rows are replaced
        else:
            block = len(self._agent_times)
            self._agent_times.append(time)
        self._collection_steps.append(time)
        self._fill(self._model[self._n_model], self._agents[block])
        self._n_model += 1

    def reserve(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Room for ``n`` more collections written at once (by a compiled kernel): the next
        ``n`` model rows and agent blocks, to be recorded with :meth:`commit`."""
        while self._n_model + n > len(self._model) or len(self._agent_times) + n > len(
            self._agents
        ):
            self._grow()
        start = len(self._agent_times)
        return self._model[self._n_model : self._n_model + n], self._agents[start : start + n]

    def commit(self, times: Sequence[float]) -> None:
        """Record the first ``len(times)`` reserved collections, taken at these model times
        (increasing, each later than the last collection)."""
        times = [float(t) for t in times]
        self._agent_times.extend(times)
        self._collection_steps.extend(times)
        self._n_model += len(times)

    def model_column(self, name: str) -> np.ndarray:
        """The collected values of one model column (a read-only view, no frame built)."""
        k = list(self.model_reporters).index(name)
        view = self._model[: self._n_model, k]
        view.flags.writeable = False
        return view

    def get_model_vars_dataframe(self) -> pd.DataFrame:
        """One row per collection, one column per model value (as mesa.DataCollector)."""
        frame = pd.DataFrame(
            self._model[: self._n_model].copy(), columns=list(self.model_reporters)
        )
        for k in self._integer:
            name = frame.columns[k]
            frame[name] = frame[name].astype(np.int64)
        return frame

    def get_agent_vars_dataframe(self) -> pd.DataFrame:
        """Rows indexed by (Step, AgentID), one column per agent value (as mesa's)."""
        n_times, n_agents = len(self._agent_times), len(self._ids)
        block = self._agents[:n_times].reshape(n_times * n_agents, len(self._kinds))
        data: dict[str, Any] = {}
        for c, (name, kind) in enumerate(self._kinds.items()):
            col = block[:, c]
            if isinstance(kind, tuple):
                data[name] = np.array(kind, dtype=object)[col.astype(np.int64)]
            elif kind == "int" and not np.isnan(col).any():
                data[name] = col.astype(np.int64)
            else:
                data[name] = col.copy()
        index = pd.MultiIndex.from_arrays(
            [np.repeat(np.asarray(self._agent_times, dtype=float), n_agents),
             np.tile(self._ids, n_times)],
            names=["Step", "AgentID"],
        )  # fmt: skip
        return pd.DataFrame(data, index=index)
