"""The leaving room's results read from its arrays: the games table (one row per finished
game, built in one go) and the DataCollector whose ``games`` table it is."""

from __future__ import annotations

from itertools import pairwise
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from abm.collect import ArrayCollector
from models.leaving_room import kernel as K
from models.leaving_room.agents import ACTION_LETTERS
from models.leaving_room.parameters import N_ROBOTS

if TYPE_CHECKING:
    from models.leaving_room.model import LeavingRoomModel

EVACUATED, CAPPED = "evacuated", "capped"
OUTCOMES = (EVACUATED, CAPPED)  # indexed by kernel.EVACUATED, kernel.CAPPED


class RoomCollector(ArrayCollector):
    """The room's DataCollector: the frames of ``mesa.DataCollector`` with the model
    reporters ``mean/std_walk/wait``, ``game``, ``second``, ``n_in_room``, ``walk_trait_i``
    and the agent reporters ``walk``, ``wait``, ``number``, ``x``, ``y``, ``in_room``,
    ``action``, filled by the kernel; the ``games`` table is read from the room's arrays."""

    def __init__(self, model: LeavingRoomModel, capacity: int) -> None:
        super().__init__(
            K.MODEL_COLUMNS,
            K.AGENT_COLUMNS,
            [r.unique_id for r in model.robots],
            capacity=capacity,
        )
        self._room_model = model

    @property
    def tables(self) -> dict[str, dict[str, list]]:
        """Mesa's ``{"games": {column: [value per game]}}``."""
        if "_room_model" not in self.__dict__:
            return {}
        columns = self._room_model.game_columns()
        return {"games": {name: values.tolist() for name, values in columns.items()}}

    @tables.setter
    def tables(self, value: dict) -> None:
        if value:
            raise AttributeError("RoomCollector.tables is read from the room's arrays")


#: The dtype pandas gives a column of Python str (pandas 3: "str", stored in Arrow).
_STR_DTYPE = pd.Series(["W"]).dtype


def _object_column(data: bytes, offsets: np.ndarray) -> np.ndarray:
    """The strings ``data[offsets[k]:offsets[k + 1]]`` as an object array of str."""
    text = data.decode()
    return np.array([text[a:b] for a, b in pairwise(np.asarray(offsets).tolist())], dtype=object)


def _text_column(data: bytes, offsets: np.ndarray) -> Any:
    """The same strings as the column pandas infers from them, built in one go: where
    pandas stores str in Arrow, an Arrow array over ``data`` (no Python str per row); no
    rows give an empty object column, as pandas frames one."""
    arrow = isinstance(_STR_DTYPE, pd.StringDtype) and _STR_DTYPE.storage == "pyarrow"
    if not arrow or len(offsets) < 2:
        return _object_column(data, offsets)
    import pyarrow as pa

    cuts = np.asarray(offsets, dtype=np.int64) - int(offsets[0])
    array = pa.LargeStringArray.from_buffers(
        len(cuts) - 1, pa.py_buffer(cuts), pa.py_buffer(data[int(offsets[0]) :])
    )
    return pd.arrays.ArrowStringArray(array, dtype=_STR_DTYPE)


def _game_columns() -> list[str]:
    cols = ["game", "outcome", "seconds", "total_time"]
    for field in ("exit_time", "actions", "walk_trait", "wait_trait"):
        cols += [f"{field}_{i + 1}" for i in range(N_ROBOTS)]
    return cols


#: The games frame's columns by kind, and where each sits among _game_columns().
_INT_COLUMNS = ["game", "seconds"]
_FLOAT_COLUMNS = ["total_time"] + [
    f"{field}_{i + 1}"
    for field in ("exit_time", "walk_trait", "wait_trait")
    for i in range(N_ROBOTS)
]
_FLOAT_FIELDS = np.array([f + i for f in (K.G_EXIT, K.G_WALK, K.G_WAIT) for i in range(N_ROBOTS)])
_GAMES_INDEX = pd.Index(_game_columns())
_INT_PLACES = np.array([_GAMES_INDEX.get_loc(c) for c in _INT_COLUMNS])
_FLOAT_PLACES = np.array([_GAMES_INDEX.get_loc(c) for c in _FLOAT_COLUMNS])
_TEXT_COLUMNS = ["outcome"] + [f"actions_{i + 1}" for i in range(N_ROBOTS)]
_TEXT_PLACES = [(_GAMES_INDEX.get_loc(c), c) for c in _TEXT_COLUMNS]
#: The action letters (kernel.WALK, kernel.WAIT) and the outcomes' names in one buffer
#: (kernel.EVACUATED, kernel.CAPPED) with where each starts and how long it is, as bytes.
_ACTION_BYTES = np.frombuffer("".join(ACTION_LETTERS).encode(), dtype=np.uint8)
_OUTCOME_BYTES = np.frombuffer("".join(OUTCOMES).encode(), dtype=np.uint8)
_OUTCOME_LENGTHS = np.array([len(o.encode()) for o in OUTCOMES], dtype=np.int64)
_OUTCOME_STARTS = np.concatenate([[0], np.cumsum(_OUTCOME_LENGTHS)[:-1]])
