"""A Mesa DataCollector whose records are rows of preallocated arrays.

A model that keeps its state in arrays fills one row per collection (model values) and one
block (a value per agent and column) with array copies or a compiled kernel, instead of
calling one reporter per value; the collector builds the same frames and records as
``mesa.DataCollector`` from them, so that ``get_model_vars_dataframe``,
``get_agent_vars_dataframe``, ``model_vars`` and ``mesa.batch_run`` see what they always did.

A page steps the model in one thread (Play) while another reads the collector to draw:
every write publishes under a lock, and every read takes one snapshot under the same lock,
so a frame never mixes two collections (rows of one length, an index of another).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import mesa
import numpy as np
import pandas as pd

#: Kinds of agent column: real values ("float", NaN meaning "none yet", read back as None),
#: integers ("int", NaN for none), flags ("bool", 0 or 1), or a tuple of labels indexed by
#: the stored code. Model columns are "float" (the default) or "int".
ColumnKind = str | tuple[str, ...]

#: fill(model_row, agent_block): write one collection into a (n_model_columns,) row and an
#: (n_agents, n_agent_columns) block, both float64.
Fill = Callable[[np.ndarray, np.ndarray], None]


class ArrayCollector(mesa.DataCollector):
    """DataCollector over preallocated float arrays, filled by the model.

    Parameters:
        model_columns: names of the model-level values (the frame's columns, in order),
            or name -> kind ("float" or "int", read back and framed as integers).
        agent_columns: name -> kind of the per-agent values (see ColumnKind).
        agent_ids: the agents' unique_id, in the order of the agent block's rows.
        fill: called by :meth:`collect` with the row and block to write (a model that
            writes many collections at once uses :meth:`reserve` and :meth:`commit`).
        capacity: collections to allocate at first (doubled when full).

    As in Mesa, agent records are keyed by ``model.time``: two collections at one time give
    two model rows but one set of agent rows (the later).

    Safe to read from one thread while another collects: a read sees whole collections only.
    """

    def __init__(
        self,
        model_columns: Sequence[str] | Mapping[str, str],
        agent_columns: Mapping[str, ColumnKind],
        agent_ids: Sequence[int],
        fill: Fill | None = None,
        capacity: int = 64,
    ) -> None:
        self._lock = threading.RLock()
        super().__init__()
        self.model_reporters = {name: name for name in model_columns}
        kinds = model_columns if isinstance(model_columns, Mapping) else {}
        self._int_columns = [k for k, name in enumerate(model_columns) if kinds.get(name) == "int"]
        self.agent_reporters = {name: name for name in agent_columns}
        self._kinds = dict(agent_columns)
        self._ids = np.asarray(agent_ids, dtype=np.int64)
        self._fill = fill
        capacity = max(1, int(capacity))
        self._model = np.empty((capacity, len(self.model_reporters)))
        self._agents = np.empty((capacity, len(self._ids), len(self._kinds)))
        self._n_model = 0
        self._agent_times: list[float] = []
        #: Mesa's dicts built from the arrays, with the number of collections they hold
        #: (mesa.batch_run reads them once per collected step).
        self._built: dict[str, tuple[int, Any]] = {}

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        del state["_lock"]  # a lock does not pickle (a model sent to a worker process)
        state["_built"] = {}
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._lock = threading.RLock()

    def _snapshot(self, agents: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(model rows, agent times, agent blocks) of the collections published so far,
        copied under the lock: one consistent state however the writer moves on (without
        ``agents``, the blocks are left out: an empty array)."""
        with self._lock:
            n_times = len(self._agent_times)
            blocks = self._agents[:n_times] if agents else self._agents[:0]
            return (
                self._model[: self._n_model].copy(),
                np.array(self._agent_times, dtype=float),
                blocks.copy(),
            )

    def _cached(self, name: str, build: Callable[..., Any], agents: bool) -> Any:
        """``build(*snapshot)``, kept until the next collection."""
        with self._lock:
            hit = self._built.get(name)
            if hit is not None and hit[0] == self._n_model:
                return hit[1]
            n_model, snapshot = self._n_model, self._snapshot(agents)
        value = build(*snapshot)  # outside the lock: the writer is not held up
        with self._lock:
            self._built[name] = (n_model, value)
        return value

    # Mesa's __init__ assigns these; here they are derived from the arrays.
    @property
    def model_vars(self) -> dict[str, list[Any]]:
        """Mesa's ``{reporter: [value per collection]}``."""
        return self._cached("model_vars", self._build_model_vars, agents=False)

    def _build_model_vars(self, rows: np.ndarray, *_) -> dict[str, list[Any]]:
        out = {name: rows[:, k].tolist() for k, name in enumerate(self.model_reporters)}
        for k in self._int_columns:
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
        return self._cached("agent_records", self._build_agent_records, agents=True)

    def _build_agent_records(
        self, _rows: np.ndarray, times: np.ndarray, blocks: np.ndarray
    ) -> dict[float, list[tuple]]:
        out = {}
        ids = self._ids.tolist()
        for k, time in enumerate(times.tolist()):
            columns = [self._python_values(c, blocks[k, :, c]) for c in range(len(self._kinds))]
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
        if kind == "bool":
            return [bool(v) for v in values]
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
        with self._lock:  # a same-time collection rewrites a block readers may see
            if self._n_model == len(self._model) or len(self._agent_times) == len(self._agents):
                self._grow()
            time = model.time
            same_time = bool(self._agent_times) and self._agent_times[-1] == time
            # same time: the agent rows are replaced
            block = len(self._agent_times) - 1 if same_time else len(self._agent_times)
            self._fill(self._model[self._n_model], self._agents[block])
            if not same_time:
                self._agent_times.append(time)
            self._collection_steps.append(time)
            self._n_model += 1

    def reserve(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Views of the next ``n`` model rows and agent blocks, for a kernel to fill before
        :meth:`commit` (grown as needed; a later reserve may move them). Readers see them only
        once committed."""
        with self._lock:
            while self._n_model + n > len(self._model) or len(self._agent_times) + n > len(
                self._agents
            ):
                self._grow()
            k = len(self._agent_times)
            return self._model[self._n_model : self._n_model + n], self._agents[k : k + n]

    def commit(self, times: Sequence[float]) -> None:
        """Record the first ``len(times)`` reserved rows as collections at ``times``
        (increasing, each later than the last collection)."""
        times = [float(t) for t in times]
        with self._lock:
            if times and self._agent_times and times[0] <= self._agent_times[-1]:
                raise ValueError(
                    f"commit times must follow the last collection at {self._agent_times[-1]}; "
                    f"got {times[0]}"
                )
            self._agent_times += times
            self._collection_steps += times
            self._n_model += len(times)

    def model_column(self, name: str) -> np.ndarray:
        """The collected values of one model column (a read-only view, no frame built)."""
        k = list(self.model_reporters).index(name)
        with self._lock:
            view = self._model[: self._n_model, k]
        view.flags.writeable = False
        return view

    def get_model_vars_dataframe(self) -> pd.DataFrame:
        """One row per collection, one column per model value (as mesa.DataCollector)."""
        rows, _, _ = self._snapshot(agents=False)
        frame = pd.DataFrame(rows, columns=list(self.model_reporters))
        for k in self._int_columns:
            frame.isetitem(k, frame.iloc[:, k].astype(np.int64))
        return frame

    def get_agent_vars_dataframe(self) -> pd.DataFrame:
        """Rows indexed by (Step, AgentID), one column per agent value (as mesa's)."""
        _, times, blocks = self._snapshot()
        n_times, n_agents = len(times), len(self._ids)
        block = blocks.reshape(n_times * n_agents, len(self._kinds))
        data: dict[str, Any] = {}
        for c, (name, kind) in enumerate(self._kinds.items()):
            col = block[:, c]
            if isinstance(kind, tuple):
                data[name] = np.array(kind, dtype=object)[col.astype(np.int64)]
            elif kind == "int" and not np.isnan(col).any():
                data[name] = col.astype(np.int64)
            elif kind == "bool":
                data[name] = col.astype(bool)
            else:
                data[name] = col
        index = pd.MultiIndex.from_arrays(
            [np.repeat(times, n_agents),
             np.tile(self._ids, n_times)],
            names=["Step", "AgentID"],
        )  # fmt: skip
        return pd.DataFrame(data, index=index)
