"""A Mesa DataCollector whose records are rows of preallocated arrays.

A model that keeps its state in arrays fills one row per collection (model values) and one
block (a value per agent and column) with array copies or a compiled kernel, instead of
calling one reporter per value; the collector builds the same frames and records as
``mesa.DataCollector`` from them, so that ``get_model_vars_dataframe``,
``get_agent_vars_dataframe``, ``model_vars`` and ``mesa.batch_run`` see what they always did.

A page steps the model in one thread (Play) while another reads the collector to draw:
every write publishes under a lock, and every read takes one snapshot under the same lock,
so a frame never mixes two collections (rows of one length, an index of another).

A big mission (thousands of agents, thousands of collections) need not hold its agent rows:
:meth:`ArrayCollector.stream` sends the collections to a :class:`ParquetSink` in chunks of
about ``chunk_rows`` agent rows (one Parquet row group each), keeping only the chunk being
filled; the files are renamed into place when the stream ends well, so a killed run leaves
only a hidden temporary file, never one that reads as complete.
"""

from __future__ import annotations

import contextlib
import functools
import math
import threading
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import mesa
import numpy as np
import pandas as pd
from pandas.api.internals import create_dataframe_from_blocks

from abm.core.atomic import OutputError, atomic_path
from abm.core.errors import UsageError
from abm.core.mesa_compat import DerivedRecordsCollector, collection_times

if TYPE_CHECKING:
    import pyarrow as pa

#: Kinds of agent column: real values ("float", NaN meaning "none yet", read back as None),
#: integers ("int", NaN for none), flags ("bool", 0 or 1), or a tuple of labels indexed by
#: the stored code. Model columns are "float" (the default) or "int".
ColumnKind = str | tuple[str, ...]

#: fill(model_row, agent_block): write one collection into a (n_model_columns,) row and an
#: (n_agents, n_agent_columns) block, both float64.
Fill = Callable[[np.ndarray, np.ndarray], None]


class ArrayCollector(DerivedRecordsCollector):
    """DataCollector over preallocated float arrays, filled by the model.

    Parameters:
        model_columns: names of the model-level values (the frame's columns, in order),
            or name -> kind ("float" or "int", read back and framed as integers).
        agent_columns: name -> kind of the per-agent values (see ColumnKind).
        agent_ids: the agents' unique_id, in the order of the agent block's rows.
        fill: called by :meth:`collect` with the row and block to write (a model that
            writes many collections at once uses :meth:`reserve` and :meth:`commit`).
        capacity: collections to allocate at first (doubled when full).
        columns_first: store the model rows a column at a time (each column contiguous; the
            rows a kernel fills are then strided views): the model frame's float columns,
            when they are side by side, are views of these arrays instead of a copy.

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
        columns_first: bool = False,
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
        self._columns_first = columns_first
        n_columns = len(self.model_reporters)
        self._model = (
            np.empty((n_columns, capacity)).T if columns_first else np.empty((capacity, n_columns))
        )
        self._agents = np.empty((capacity, len(self._ids), len(self._kinds)))
        self._n_model = 0
        self._agent_times: list[float] = []
        #: Streaming (see :meth:`stream`): the sink, the collections written to it so far
        #: (agent blocks leave the array when written; model rows stay, for the metrics).
        self._sink: ParquetSink | None = None
        self._blocks_out = 0
        self._rows_out = 0
        self._streamed_to: Path | None = None
        #: Mesa's dicts built from the arrays, with the number of collections they hold
        #: (mesa.batch_run reads them once per collected step).
        self._built: dict[str, tuple[int, Any]] = {}

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        del state["_lock"]  # a lock does not pickle (a model sent to a worker process)
        state["_built"] = {}
        if state["_sink"] is not None:
            raise TypeError("an ArrayCollector that streams to a file cannot be pickled")
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self.__dict__.setdefault("_columns_first", False)  # pickled before the option
        self._lock = threading.RLock()

    def _snapshot(self, agents: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(model rows, agent times, agent blocks) of the collections published so far,
        copied under the lock: one consistent state however the writer moves on (without
        ``agents``, the blocks are left out: an empty array)."""
        with self._lock:
            n_times = len(self._agent_times)
            if agents and self._blocks_out:
                raise RuntimeError(
                    f"the agent rows were streamed to {str(self._streamed_to)!r}: read them "
                    "with pandas.read_parquet"
                )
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

    def agent_records(self) -> dict[float, list[tuple]]:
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

    def _python_values(self, c: int, values: np.ndarray) -> list[Any]:
        kind = list(self._kinds.values())[c]
        if isinstance(kind, tuple):
            return [kind[int(v)] for v in values]
        if kind == "int":
            return [None if math.isnan(v) else int(v) for v in values]
        if kind == "bool":
            return [bool(v) for v in values]
        return [None if math.isnan(v) else v for v in values.tolist()]

    def _room(self, n: int) -> None:
        """Room for ``n`` more model rows and agent blocks (each array doubled as needed)."""
        while self._n_model + n > len(self._model):
            self._model = _doubled(self._model, self._columns_first)
        while self._n_blocks + n > len(self._agents):
            self._agents = _doubled(self._agents)

    @property
    def _n_blocks(self) -> int:
        """Agent blocks held in the array (those not streamed out yet)."""
        return len(self._agent_times) - self._blocks_out

    def collect(self, model: mesa.Model) -> None:
        """One collection at ``model.time``: the fill writes a new row and agent block."""
        with self._lock:  # a same-time collection rewrites a block readers may see
            self._room(1)
            time = model.time
            same_time = bool(self._agent_times) and self._agent_times[-1] == time
            # same time: the agent rows are replaced
            block = self._n_blocks - 1 if same_time else self._n_blocks
            self._fill(self._model[self._n_model], self._agents[block])
            if not same_time:
                self._agent_times.append(time)
            collection_times(self).append(time)
            self._n_model += 1
            self._stream_out()

    def reserve(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Views of the next ``n`` model rows and agent blocks, for a kernel to fill before
        :meth:`commit` (grown as needed; a later reserve may move them). Readers see them only
        once committed."""
        with self._lock:
            self._room(n)
            k = self._n_blocks
            return self._model[self._n_model : self._n_model + n], self._agents[k : k + n]

    def commit(self, times: Sequence[float]) -> None:
        """Record the first ``len(times)`` reserved rows as collections at ``times``
        (increasing, each later than the last collection; a float array is read in one
        ``tolist``)."""
        if isinstance(times, np.ndarray) and times.dtype == np.float64:
            times = times.tolist()
        else:
            times = [float(t) for t in times]
        with self._lock:
            if times and self._agent_times and times[0] <= self._agent_times[-1]:
                raise ValueError(
                    f"commit times must follow the last collection at {self._agent_times[-1]}; "
                    f"got {times[0]}"
                )
            self._agent_times += times
            collection_times(self).extend(times)
            self._n_model += len(times)
            self._stream_out()

    def slot(self) -> tuple[np.ndarray, np.ndarray, int, int]:
        """Where the next collection goes, for a kernel to fill before :meth:`commit_one`:
        the model rows and agent blocks arrays (room made) and the indices of its row and
        block in them (:meth:`reserve` for one collection, as a model that collects step by
        step needs it: no views made; the arrays move when a later call makes room)."""
        i, j = self._n_model, len(self._agent_times) - self._blocks_out  # the writer's own
        if i >= len(self._model) or j >= len(self._agents):
            with self._lock:
                self._room(1)
        return self._model, self._agents, i, j

    def commit_one(self, time: float) -> None:
        """Record the :meth:`slot` filled as one collection at ``time`` (later than the last
        collection): :meth:`commit` for one time, without building a list."""
        with self._lock:
            times = self._agent_times
            if times and time <= times[-1]:
                raise ValueError(
                    f"commit times must follow the last collection at {times[-1]}; got {time}"
                )
            times.append(time)
            collection_times(self).append(time)
            self._n_model += 1
            if self._sink is not None:
                self._stream_out()

    # ---- streaming ---------------------------------------------------------------------
    @contextlib.contextmanager
    def stream(self, sink: ParquetSink) -> Iterator[ParquetSink]:
        """Send the collections, those made so far included, to ``sink`` in chunks.

        >>> with model.datacollector.stream(ParquetSink("mission.parquet")):  # doctest: +SKIP
        ...     model.run()

        When the block ends well the last rows are written and the files renamed into place;
        if it raises, the temporary files are removed and nothing is left. The model rows
        stay in memory (the metrics read them); the agent rows leave it once written, and
        ``get_agent_vars_dataframe`` then says where they are. The files read back
        (``pandas.read_parquet``) as the frames of the in-memory path.
        """
        with self._lock:
            if self._sink is not None or self._blocks_out:
                raise RuntimeError("this ArrayCollector streams (or streamed) already")
            sink._open(self)
            self._sink, self._streamed_to = sink, sink.agents_path
            # hold about a chunk of agent blocks, not the capacity asked for a whole run
            cap = max(self._n_blocks + 1, -(-sink.chunk_rows // max(1, len(self._ids))) + 1)
            if cap < len(self._agents):
                self._agents = self._agents[:cap].copy()
        try:
            yield sink
            with self._lock:
                self._stream_out(final=True)
            sink._close()
        except BaseException:
            sink._abort()
            raise
        finally:
            with self._lock:
                self._sink = None

    def _stream_out(self, final: bool = False) -> None:
        """Write the model rows and the agent blocks that are final to the sink, once a chunk
        is full (or all, ``final``). The last block is final only at the end: a collection at
        the same time would replace it."""
        sink = self._sink
        if sink is None:
            return
        n_agents = max(1, len(self._ids))
        ready = self._n_blocks if final else self._n_blocks - 1
        if not final and ready * n_agents < sink.chunk_rows:
            return
        rows = self._model[self._rows_out : self._n_model]
        if len(rows) or final:
            sink._write_model(self._model_frame(rows))
            self._rows_out = self._n_model
        if self._kinds and (ready > 0 or final):
            first = self._blocks_out
            times = np.array(self._agent_times[first : first + ready], dtype=float)
            sink._write_agents(self._agent_table(times, self._agents[:ready]))
        self._agents[: self._n_blocks - ready] = self._agents[ready : self._n_blocks]
        self._blocks_out += ready

    def _agent_table(self, times: np.ndarray, blocks: np.ndarray) -> pa.Table:
        """Arrow columns of :meth:`get_agent_vars_dataframe`'s frame of these collections
        (an "int" column as int64 with nulls for NaN: pandas reads it back as the frame
        does, int64 if no value is missing, else float64)."""
        import pyarrow as pa

        n_times, n_agents = len(times), len(self._ids)
        block = blocks.reshape(n_times * n_agents, len(self._kinds))
        arrays, names = [], []
        for c, (name, kind) in enumerate(self._kinds.items()):
            col = block[:, c]
            if isinstance(kind, tuple):
                array = pa.array(np.array(kind, dtype=object)[col.astype(np.int64)], pa.string())
            elif kind == "int":
                missing = np.isnan(col)
                array = pa.array(np.where(missing, 0, col).astype(np.int64), mask=missing)
            elif kind == "bool":
                array = pa.array(col.astype(bool))
            else:
                array = pa.array(col)
            arrays.append(array)
            names.append(name)
        arrays += [pa.array(np.repeat(times, n_agents)), pa.array(np.tile(self._ids, n_times))]
        return pa.Table.from_arrays(arrays, names=[*names, "Step", "AgentID"])

    def model_rows(self) -> np.ndarray:
        """The collected model rows, one column per model value (a read-only view)."""
        with self._lock:
            view = self._model[: self._n_model]
        view.flags.writeable = False
        return view

    def model_column(self, name: str) -> np.ndarray:
        """The collected values of one model column (a read-only view, no frame built)."""
        k = list(self.model_reporters).index(name)
        with self._lock:
            view = self._model[: self._n_model, k]
        view.flags.writeable = False
        return view

    def get_model_vars_dataframe(self) -> pd.DataFrame:
        """One row per collection, one column per model value (as mesa.DataCollector).

        Built once per collection count and kept until the next collection; each call
        returns a shallow copy (pandas' copy-on-write: writing to it leaves the kept frame
        and the arrays as they are)."""
        with self._lock:
            n, hit = self._n_model, self._built.get("model_frame")
            if hit is None or hit[0] != n:
                hit = self._built["model_frame"] = (n, self._model_frame(self._model[:n]))
        return hit[1].copy(deep=False)

    def _model_frame(self, rows: np.ndarray) -> pd.DataFrame:
        """The frame of these model rows: the float columns copied once into one block, the
        "int" columns into another (the frame ``pd.DataFrame(rows)`` with those columns cast
        to int64 gives: the same columns, dtypes, index and values)."""
        names = list(self.model_reporters)
        ints = self._int_columns
        floats = [k for k in range(len(names)) if k not in ints]
        blocks = []
        if floats:
            side_by_side = floats == list(range(floats[0], floats[-1] + 1))
            if self._columns_first and side_by_side and rows.strides[0] == rows.itemsize:
                # stored a column at a time: the float columns as a view (rows before
                # n_model are never written again; pandas' copy-on-write guards the frame)
                values = rows.T[floats[0] : floats[-1] + 1]
            else:
                values = np.ascontiguousarray(rows[:, floats].T)
            blocks.append((values, np.array(floats, dtype=np.intp)))
        if ints:
            values = np.ascontiguousarray(rows[:, ints].T.astype(np.int64))
            blocks.append((values, np.array(ints, dtype=np.intp)))
        if not blocks:
            return pd.DataFrame(index=pd.RangeIndex(len(rows)))
        columns = _column_index(tuple(names)).view()  # its own object: a name set stays in it
        return create_dataframe_from_blocks(blocks, pd.RangeIndex(len(rows)), columns)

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


@functools.lru_cache(maxsize=256)
def _column_index(names: tuple[str, ...]) -> pd.Index:
    """The frame's column labels, built once per process for each list of names (a pandas
    Index of str is an Arrow array: about half the cost of a small frame)."""
    return pd.Index(list(names))


def _doubled(array: np.ndarray, columns_first: bool = False) -> np.ndarray:
    """The array with twice the rows, the first half copied (stored row by row, or a column
    at a time)."""
    out = np.empty((2 * len(array), *array.shape[1:]), order="F" if columns_first else "C")
    out[: len(array)] = array
    return out


class ParquetSink:
    """Where :meth:`ArrayCollector.stream` writes: model rows to ``path``, agent rows to
    ``agents_path`` (default ``<name>_agents.parquet`` beside it), as ``abm run --out``
    names them.

    Parameters:
        path: the model rows' file (``.parquet``).
        agents_path: the agent rows' file.
        chunk_rows: agent rows per write (a Parquet row group): the memory a stream holds is
            about this many rows (at least two collections' worth).
        constants: columns of one value put first in every row (``{"seed": 42}``).

    Each file is written into a hidden temporary file beside it (``.<name>.*.tmp``) and
    renamed when the stream ends well: a reader sees the previous file or the whole new
    one, never a partial one.
    """

    def __init__(
        self,
        path: str | Path,
        agents_path: str | Path | None = None,
        chunk_rows: int = 250_000,
        constants: Mapping[str, int | float | str] | None = None,
    ) -> None:
        from abm.core.validation import check_int

        self.path = Path(path)
        if self.path.suffix != ".parquet":
            raise UsageError(f"path must end in .parquet; got {str(path)!r}")
        self.agents_path = (
            self.path.with_name(f"{self.path.stem}_agents.parquet")
            if agents_path is None
            else Path(agents_path)
        )
        self.chunk_rows = check_int("chunk_rows", chunk_rows, low=1, high=10**9)
        self.constants = dict(constants or {})
        #: (path, writer, temporary path, its context) per open file, by role.
        self._files: dict[str, tuple[Any, Path, contextlib.ExitStack]] = {}

    def _open(self, collector: ArrayCollector) -> None:
        if self._files:
            raise RuntimeError("a ParquetSink takes one stream")
        self._roles = {"model": self.path}
        if collector._kinds:
            self._roles["agents"] = self.agents_path

    def _writer(self, role: str, table: pa.Table) -> Any:
        """The role's ParquetWriter, opened on its first table's schema."""
        import pyarrow.parquet as pq

        if role not in self._files:
            stack = contextlib.ExitStack()
            tmp = stack.enter_context(atomic_path(self._roles[role]))
            try:
                self._files[role] = (pq.ParquetWriter(tmp, table.schema), tmp, stack)
            except OSError as exc:
                stack.close()
                raise OutputError.of(self._roles[role], exc) from None
        return self._files[role][0]

    def _write(self, role: str, table: pa.Table, row_group_size: int | None = None) -> None:
        writer = self._writer(role, table)
        table = table.select(writer.schema.names).cast(writer.schema)
        try:  # a full disk: one line naming the output (abm run exits 1)
            writer.write_table(table, row_group_size)
        except OSError as exc:
            raise OutputError.of(self._roles[role], exc) from None

    def _with_constants(self, table: pa.Table) -> pa.Table:
        import pyarrow as pa

        for k, (name, value) in enumerate(self.constants.items()):
            table = table.add_column(k, name, pa.array([value] * len(table)))
        return table

    def _write_model(self, frame: pd.DataFrame) -> None:
        import pyarrow as pa

        for k, (name, value) in enumerate(self.constants.items()):
            frame.insert(k, name, value)
        self._write("model", pa.Table.from_pandas(frame, preserve_index=False))

    def _write_agents(self, table: pa.Table) -> None:
        import pyarrow as pa

        table = self._with_constants(table)
        if "agents" not in self._files:
            # the schema of the in-memory frame: (Step, AgentID) its index, read back as such
            empty = table.slice(0, 0).to_pandas().set_index(["Step", "AgentID"])
            schema = pa.Schema.from_pandas(empty, preserve_index=True)
            fields = [schema.field(name).with_type(table.schema.field(name).type)
                      for name in schema.names]  # fmt: skip
            schema = pa.schema(fields, metadata=schema.metadata)
            self._writer("agents", table.select(schema.names).cast(schema))
        self._write("agents", table, self.chunk_rows)

    def _close(self) -> None:
        """Close every writer and rename its file into place."""
        try:
            for writer, _, _ in self._files.values():
                writer.close()
        except BaseException:
            self._abort()
            raise
        for _, _, stack in self._files.values():
            stack.close()

    def _abort(self) -> None:
        """Close every writer and remove its temporary file; the outputs are left as they were."""
        for writer, _, stack in self._files.values():
            with contextlib.suppress(Exception):
                writer.close()
            with contextlib.suppress(Exception):
                stack.__exit__(RuntimeError, RuntimeError("stream aborted"), None)
