"""Scenario 2 (sec. 4.4, Algorithm 3): three robots leave an 8 x 8 room through a door that
lets one through, learning from game to game whether to walk or to wait."""

from __future__ import annotations

import copy
import math
from collections import deque
from collections.abc import Sequence
from itertools import pairwise, product
from typing import Any

import mesa
import numpy as np
import pandas as pd
from mesa.experimental.continuous_space import ContinuousSpace
from pandas.api.internals import create_dataframe_from_blocks

from abm.collect import ArrayCollector
from abm.errors import UsageError
from abm.laws import DriftLaw
from abm.mesa_compat import advance_clock, only_steps_pending
from abm.model import ScenarioModel
from abm.options import schema_of
from abm.validation import (
    CheckedSets,
    check_bool,
    check_int,
    check_matrix,
    check_number,
    check_vector,
    frozen_key,
)
from models.leaving_room import kernel as K
from models.leaving_room.agents import (
    ACTION_LETTERS,
    CHOICE,
    TRAIT_NAMES,
    WAIT,
    WALK,
    RoomRobot,
    payoff_matrix,
)
from models.leaving_room.reading import RoomReading

#: The room's corners (0, 0) and (8, 8).
ROOM = np.array([[0.0, 8.0], [0.0, 8.0]])
#: The centre of the door, on the top wall.
DOOR = np.array([K.DOOR_X, K.DOOR_Y])
#: Robot diameter (units) and walking speed (units per second, one step = one second).
DIAMETER = K.DIAMETER
SPEED = K.SPEED
#: Distances below this count as zero (float round-off along the diagonal paths).
TOL = K.TOL
N_ROBOTS = K.N_ROBOTS
#: Bounds on sizes and magnitudes (a typo must not run for days or overflow): games,
#: seconds per game, |payoff|, |start coordinate| (units; the room is 6 x 8).
MAX_GAMES, MAX_SECONDS, MAX_PAYOFF, MAX_START = 10**6, 10**6, 1e100, 1e3
_S = 3.0 * np.sqrt(2.0)
#: Start positions, 6 units from the door. The paper prints (3, 6) for robot 2, which is
#: 2 units away; (3, 2) is the point 6 units away (docs/paper-notes.md).
PAPER_START = np.array([[3.0 + _S, 8.0 - _S], [3.0, 2.0], [3.0 - _S, 8.0 - _S]])
#: Payoffs of Table 4 per robot: M1 for robots 1 and 3 (X = 1, Y = -1), M2 for robot 2
#: (X = 3, Y = -1), eq. (30)-(31).
PAPER_X = (1.0, 3.0, 1.0)
PAPER_Y = (-1.0, -1.0, -1.0)
#: The fastest possible evacuation of the paper's geometry, in seconds (proved by
#: :func:`fastest_evacuation`, pinned by tests/models/test_leaving_room.py).
BEST_TOTAL_TIME = 8
READING = schema_of(RoomReading)
CONFLICT_RULES = READING.by_name["conflict"].choices
MOVE_RULES = READING.by_name["moves"].choices
#: The kernel's parameters (Room.params): one record, the options' fields, then the
#: adaptation law's rate, eq. (32)'s scale, learning on or off, and the run's sizes.
PARAMS = READING.record_dtype(
    [("eta", "f8"), ("scale", "f8"), ("learn", "?"), ("n_games", "i8"), ("max_seconds", "i8"),
     ("collect_every", "i8")]
)  # fmt: skip
EVACUATED, CAPPED = "evacuated", "capped"
OUTCOMES = (EVACUATED, CAPPED)  # indexed by kernel.EVACUATED, kernel.CAPPED


class LeavingRoomModel(ScenarioModel):
    """Three personality robots play ``n_games`` evacuations back to back (Algorithm 3).

    One step is one second of Algorithm 3: every robot in the room draws Walk or Wait
    (eq. 32), then robots 1, 2, 3 in turn learn from the others still in the room, walk
    one unit toward the door unless that would overlap a robot, and leave on reaching it.
    A game ends when the room is empty (or after ``max_seconds``); the next starts from
    the start positions with the traits carried over (or reset). ``running`` turns False
    after the last game.

    Parameters
    ----------
    n_games:
        Number of evacuations played (the paper plays 100).
    eta:
        Learning rate of line 13, in [0, 1) (the paper uses 0.01).
    payoff_x, payoff_y:
        Table 4's X > 0 and Y < 0 for robots 1, 2, 3 (defaults: M1, M2, M1 of eq. 30-31).
    initial_traits:
        A 3 x 2 array of [walk, wait] traits at the start (default 1/2 each, line 1);
        each row is clipped and renormalised (eq. 4).
    learn:
        False keeps the traits fixed at ``initial_traits`` (no line 11-15 updates).
    carry_traits:
        True carries the traits from game to game; False resets them every game.
    conflict:
        Whom a robot learns from: ``"all"`` other robots in the room (line 11, literal),
        or only those it ``"colliding"`` with, i.e. whose one-second move and its own
        would overlap (docs/paper-notes.md), or ``"pairs"``: like ``"colliding"``, and a
        robot in no such pair has no conflict and walks without a game (line 8 read per
        pair: its draw is ignored and its traits are not updated).
    moves:
        ``"sequential"``: robots 1, 2, 3 play and move in turn, each seeing the moves
        made before it this second; ``"simultaneous"``: every robot decides on the
        positions at the start of the second, then all walks happen at once (a walk is
        blocked if it would overlap a robot that stays or another walk's end point).
    max_seconds:
        Cap on the length of one game, in seconds; a game that reaches it ends with
        outcome ``"capped"`` and no total time.
    start_positions:
        A 3 x 2 array of start positions (default: the paper's, corrected).
    collect_every:
        DataCollector period in seconds (steps), >= 1: the model and agent rows are
        collected at construction (time 0), at every ``collect_every``-th second of the run
        and at the run's last second (the end of the last game), whether or not it falls
        on the period. The games table and the metrics do not depend on it.

    The robots' state lives in one :class:`~models.leaving_room.kernel.Room` (``model.room``)
    that the compiled :func:`~models.leaving_room.kernel.play_seconds` plays, draws and
    collections included; :meth:`step` plays one second through Mesa's event loop, and
    :meth:`run` plays all remaining seconds in one call when no other event is scheduled,
    with the same numbers (tests/models/test_leaving_room_kernel.py).
    """

    #: Read by ``python -m abm.warmup`` after its run: the games table is built by a
    #: compiled function (kernel.game_table), compiled into the cache there.
    warmup_reads = ("games",)

    def __init__(
        self,
        *,
        n_games: int = 100,
        eta: float = 0.01,
        payoff_x: Sequence[float] = PAPER_X,
        payoff_y: Sequence[float] = PAPER_Y,
        initial_traits: Sequence[Sequence[float]] | None = None,
        learn: bool = True,
        carry_traits: bool = True,
        conflict: str = "all",
        moves: str = "sequential",
        max_seconds: int = 200,
        start_positions: Sequence[Sequence[float]] | None = None,
        collect_every: int = 1,
        rng: Any = None,
    ) -> None:
        super().__init__(rng=rng)
        LeavingRoomModel._set_parameters(
            self, n_games, eta, payoff_x, payoff_y, initial_traits, learn, carry_traits,
            conflict, moves, max_seconds, start_positions,
        )  # fmt: skip
        self.collect_every = check_int(
            "collect_every", collect_every, low=1, high=MAX_GAMES * MAX_SECONDS
        )

        payoffs, normalized, dimensions = self._derived
        # the kernel runs this law and eq. (32), compiled: the options' codes (conflict,
        # moves, carry_traits) and the model's fields, one record
        params = READING.record(self, PARAMS, {
            "eta": self.law.eta, "scale": CHOICE.scale, "learn": self.learn,
            "n_games": self.n_games, "max_seconds": self.max_seconds,
            "collect_every": self.collect_every,
        })  # fmt: skip
        # seconds of collection allocated at first (a game takes 8-20 s; grown when full)
        capacity = min(self.default_max_steps, 16 * self.n_games, 2**16) + 1
        #: The robots' arrays, played by the compiled Algorithm 3 (kernel.py).
        self.room = K.Room(
            start=self.start_positions,
            traits=self.initial_traits,
            payoffs=payoffs.copy(),
            params=params,
            capacity=capacity,
        )

        # The space holds the room and every start position (_check_parameters).
        self.space = ContinuousSpace(
            dimensions.copy(), torus=False, random=self.random, n_agents=N_ROBOTS
        )
        self.room.traits[...] = normalized  # eq. (4) once more (_check_parameters)
        #: The robots as an AgentSet (in the order 1, 2, 3) and as a plain list.
        self.swarm = RoomRobot.create_agents(
            self,
            N_ROBOTS,
            self.space,
            [1, 2, 3],
            list(self.room.payoffs),
            list(self.start_positions),
            traits=list(self.room.traits),
        )
        self.robots: list[RoomRobot] = self.swarm.to_list()
        #: The swarm's traits, one [walk, wait] row per robot; each robot views its row.
        self.traits = self.room.traits
        for robot, row in zip(self.robots, self.traits, strict=True):
            robot.bind_traits(row)
        self.room.positions = self.space.agent_positions  # row i is robot i + 1's position
        self.room.positions[...] = self.start_positions  # in the space's bounds, by their make
        if not all(
            np.shares_memory(r.position, self.room.positions[i]) for i, r in enumerate(self.robots)
        ):
            raise RuntimeError("the space must hold the robots' positions in the order 1, 2, 3")

        #: One model row and one block of agent rows per second, in preallocated arrays.
        rows_capacity = capacity // self.collect_every + 2
        self.datacollector = RoomCollector(self, rows_capacity)
        self._chunk = rows_capacity - 1  # rows reserved per kernel call: fit without growing
        rows, blocks = self.datacollector.reserve(1)
        K.observe(
            self.room.positions, self.traits, self.room.ints, self.room.clock, rows[0], blocks[0]
        )
        self.datacollector.commit([self.time])

    def _set_parameters(
        self, n_games, eta, payoff_x, payoff_y, initial_traits, learn, carry_traits,
        conflict, moves, max_seconds, start_positions,
    ) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
        """Validate the parameters at the boundary and set them; return payoff_x, payoff_y
        (also the test reference's constructor, tests/models/leaving_room_reference.py).

        A parameter set given as plain Python values (None, bool, int, float, str and
        tuples or lists of them) is validated once: its checked values are kept under a key
        of the values with their types (``True`` is not ``1``, ``-0.0`` not ``0.0``), and a
        later model with the same set gets copies of them (sweeps and the report build
        thousands of models from a few sets). Arrays and numpy scalars are checked each time.
        """
        args = (n_games, eta, payoff_x, payoff_y, initial_traits, learn, carry_traits,
                conflict, moves, max_seconds, start_positions)  # fmt: skip
        checked = _CHECKED.get(frozen_key(args), lambda: _check_parameters(*args))
        scalars, arrays, law, self._derived = checked
        (self.n_games, self.eta, self.learn, self.carry_traits, self.conflict, self.moves,
         self.max_seconds) = scalars  # fmt: skip
        x, y, self.initial_traits, self.start_positions = (a.copy() for a in arrays)
        self.default_max_steps = self.n_games * self.max_seconds
        #: Lines 13-15: gamma_l += eta M(A_l, A_j), clipped and renormalised.  # eq. (5), (4)
        self.law = copy.copy(law)
        return x, y

    # --- Algorithm 3 --------------------------------------------------------------
    @property
    def game(self) -> int:
        """The game being played (1-based; the last one once the run is over)."""
        return int(self.room.clock[K.C_GAME])

    @property
    def second(self) -> int:
        """Seconds played in the current game."""
        return int(self.room.clock[K.C_SECOND])

    def step(self) -> None:
        """One second: draw every action (line 5), play lines 6-20, collect, and end the
        game when the room is empty or at ``max_seconds``. After the last game (``running``
        False) a step plays nothing."""
        if not self.running:
            return
        draws = self.rng.random(self.n_in_room)  # line 5: one per robot in the room, in order
        rows, blocks = self.datacollector.reserve(1)
        if self.room.play_drawn(draws, rows[0], blocks[0], self.steps):  # Mesa counted it
            self.datacollector.commit([self.time])
        self.running = bool(self.room.clock[K.C_RUNNING])

    def run(self, max_steps: int | None = None) -> dict[str, Any]:
        """Play until the last game ends or ``max_steps`` steps; return :meth:`metrics`.

        With no event scheduled but the step itself, every remaining second is played in
        one compiled call, and ``steps`` and ``time`` advance as if ``step()`` had been
        called once per second; otherwise the seconds go through Mesa's event loop.
        """
        limit = self.default_max_steps if max_steps is None else max_steps
        if not (self.running and self.steps < limit):
            return self.metrics()
        if not only_steps_pending(self):
            return super().run(max_steps)
        played = self._play(limit - self.steps, self.time + 1)
        advance_clock(self, played)  # Mesa's clock as one step() per second played leaves it
        return self.metrics()

    def _play(self, n: int, first_time: float) -> int:
        """Up to ``n`` seconds in the compiled kernel, the steps after ``self.steps`` at times
        first_time, + 1, ...; the seconds of the collection period and the run's last are
        collected."""
        played, every = 0, self.collect_every
        while played < n and self.running:
            rows, blocks = self.datacollector.reserve(min(n - played, self._chunk))
            k, filled = self.room.play(self.rng, n - played, rows, blocks, self.steps + played)
            self.running = bool(self.room.clock[K.C_RUNNING])
            first = self.steps + played + 1  # the step of this call's first second
            steps = np.arange(-(-first // every) * every, first + k, every)
            if not self.running and (steps.size == 0 or steps[-1] != first + k - 1):
                steps = np.append(steps, first + k - 1)  # the run's last second
            if steps.size != filled:
                raise RuntimeError(f"the kernel collected {filled} rows, not {steps.size}")
            self.datacollector.commit(steps - first + (first_time + played))
            played += k
        return played

    def play_second(self, actions: Sequence[int] | None = None) -> None:
        """Lines 6-20 for robots 1, 2, 3 in order, with the drawn (or given) actions.

        ``actions`` (one per robot 1..3, WALK=0 / WAIT=1) overrides the draw of line 5;
        the exhaustive search of :func:`fastest_evacuation` uses it.
        """
        if actions is not None:
            for robot in self.robots:
                if robot.in_room:
                    robot.chosen = int(actions[robot.number - 1])
        self.room.play_second()

    def robots_in_room(self) -> mesa.agent.AgentSet:
        """The robots still in the room, in the order 1, 2, 3 (line 3's list)."""
        return self.swarm.select(lambda r: r.in_room)

    @property
    def n_in_room(self) -> int:
        return int(self.room.ints[:, K.I_IN_ROOM].sum())

    def walk_trait_of(self, i: int) -> float:
        """The walk trait of robot ``i + 1``."""
        return float(self.traits[i, WALK])

    # --- results ------------------------------------------------------------------
    @property
    def games(self) -> pd.DataFrame:
        """One row per finished game: outcome, total time, exit times, action lists
        ("W" walk, "-" wait, line 17) and the traits after the game.

        Built on first access from the room's arrays in one go and kept until another game
        finishes; each access returns a shallow copy (pandas' copy-on-write: writing to it
        leaves the kept frame, and the room, as they are)."""
        n = int(self.room.clock[K.C_N_FINISHED])
        kept = self.__dict__.get("_games_frame")
        if kept is None or kept[0] != n:
            kept = self._games_frame = (n, self._build_games())
        return kept[1].copy(deep=False)

    def _build_games(self) -> pd.DataFrame:
        """The games frame: pandas' ``DataFrame`` of :meth:`_game_columns`, the same
        columns, dtypes, index and values, built from its blocks (one 2-D array of the
        integer columns, one of the float ones, an Arrow string array per text column)."""
        ints, floats, texts = self._game_parts(text=_text_column)
        if not all(isinstance(t, pd.arrays.ArrowStringArray) for t in texts.values()):
            # no Arrow strings (pandas without pyarrow): pandas infers the text columns
            return pd.DataFrame(self._game_columns(text=_text_column), copy=False)
        blocks = [(ints, _INT_PLACES), (floats, _FLOAT_PLACES)]
        blocks += [(texts[name], np.array([k])) for k, name in _TEXT_PLACES]
        return create_dataframe_from_blocks(blocks, pd.RangeIndex(ints.shape[1]), _GAMES_INDEX)

    def game_columns(self) -> dict[str, np.ndarray]:
        """The finished games as ``{column: array}`` (the columns of :attr:`games`)."""
        return self._game_columns(text=_object_column)

    def _finished_games(self) -> np.ndarray:
        """The rows of the finished games (kernel.G_* columns), a view."""
        return self.room.games[: self.room.clock[K.C_N_FINISHED]]

    def _game_columns(self, text: Any) -> dict[str, Any]:
        """The games' columns, the text ones built by ``text(data, offsets)``."""
        ints, floats, texts = self._game_parts(text)
        out = dict(zip(_INT_COLUMNS, ints, strict=True))
        out.update(zip(_FLOAT_COLUMNS, floats, strict=True))
        out.update(texts)
        return {name: out[name] for name in _game_columns()}

    def _game_parts(self, text: Any) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
        """The games' integer columns (_INT_COLUMNS, one row each), float columns
        (_FLOAT_COLUMNS) and text columns by name, each built by ``text(data, offsets)``;
        new arrays, not views of the room's."""
        room = self.room
        ints, floats, data, offsets = K.game_table(
            self._finished_games(), room.log, _FLOAT_FIELDS, _ACTION_BYTES,
            _OUTCOME_BYTES, _OUTCOME_STARTS, _OUTCOME_LENGTHS,
        )  # fmt: skip
        texts = {}
        for k, name in enumerate(_TEXT_COLUMNS):
            texts[name] = text(data[k, : offsets[k, -1]].tobytes(), offsets[k])
        return ints, floats, texts

    def metrics(self) -> dict[str, Any]:
        """End-of-run summary over the finished games (total time = last robot's exit)."""
        # One compiled pass over the games' rows (kernel.summarize_games). Times are whole
        # seconds, so their sums are exact in any order and a mean is the one division numpy
        # and pandas make. The standard deviation is np.std(times, ddof=1)'s arithmetic
        # (numpy's _var: the deviations from the mean squared, numpy's pairwise sum, divided
        # by n - 1, the square root) without its Python wrapper, a third of the metrics' time.
        g = self._finished_games()
        summary, times = K.summarize_games(g, BEST_TOTAL_TIME)
        s = summary.tolist()
        n = int(s[K.S_EVACUATED])
        std = np.nan
        if n > 1:
            deviations = np.subtract(times, s[K.S_SUM] / n)
            std = math.sqrt(float(np.add.reduce(np.square(deviations, out=deviations))) / (n - 1))
        out: dict[str, Any] = {
            "games_played": len(g),
            "n_evacuated": n,
            "n_capped": int(s[K.S_CAPPED]),
            "mean_total_time": s[K.S_SUM] / n if n else np.nan,
            "std_total_time": std,
            "min_total_time": s[K.S_MIN] if n else np.nan,
            "max_total_time": s[K.S_MAX] if n else np.nan,
            "n_best_games": int(s[K.S_BEST]),
        }
        for i in range(N_ROBOTS):  # skipping NaN (capped games), as pandas' Series.mean
            k = int(s[K.S_EXIT_N + i])
            out[f"mean_exit_time_{i + 1}"] = s[K.S_EXIT_SUM + i] / k if k else np.nan
        traits = self.traits.tolist()
        for i, name in product(range(N_ROBOTS), TRAIT_NAMES):
            out[f"final_{name}_trait_{i + 1}"] = traits[i][TRAIT_NAMES.index(name)]
        return out


def fastest_evacuation(**params: Any) -> tuple[int, list[tuple[int, int, int]]]:
    """Shortest total time over every sequence of Walk/Wait choices, by breadth-first
    search over the robots' positions, using the model's own rules (lines 6-20).

    Returns the time in seconds and one optimal list of (A_1, A_2, A_3) per second.
    ``params`` go to :class:`LeavingRoomModel` (e.g. ``start_positions``).
    """
    model = LeavingRoomModel(n_games=1, learn=False, **params, rng=0)
    room = model.room  # the robots' rows: positions and in-room flags

    def state() -> tuple[tuple, np.ndarray, np.ndarray]:
        inside = room.ints[:, K.I_IN_ROOM] != 0
        pos = room.positions.copy()
        return (tuple(inside), *np.round(pos, 6).ravel().tolist()), inside, pos

    def place(inside: np.ndarray, pos: np.ndarray) -> None:
        room.positions[:] = pos
        room.ints[:, K.I_IN_ROOM] = inside

    key, inside, pos = state()
    paths: dict[tuple, list[tuple[int, int, int]]] = {key: []}
    queue = deque([(key, inside, pos)])
    while queue:
        key, inside, pos = queue.popleft()
        for actions in product((WALK, WAIT), repeat=N_ROBOTS):
            place(inside, pos)
            model.play_second(actions)
            nxt, nxt_inside, nxt_pos = state()
            if nxt in paths:
                continue
            paths[nxt] = [*paths[key], actions]
            if not nxt_inside.any():
                return len(paths[nxt]), paths[nxt]
            queue.append((nxt, nxt_inside, nxt_pos))
    raise RuntimeError("no sequence of actions empties the room")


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


def _check_parameters(
    n_games, eta, payoff_x, payoff_y, initial_traits, learn, carry_traits,
    conflict, moves, max_seconds, start_positions,
) -> tuple[tuple, tuple[np.ndarray, ...], DriftLaw, tuple[np.ndarray, ...]]:  # fmt: skip
    """The checked parameters: (n_games, eta, learn, carry_traits, conflict, moves,
    max_seconds), the arrays (payoff_x, payoff_y, initial_traits, start_positions), the
    learning law and the arrays the model derives from them (payoff matrices, normalised
    traits, space dimensions); a bad value raises ValueError naming it and its range."""
    n_games = check_int("n_games", n_games, low=1, high=MAX_GAMES)
    eta = check_number("eta", eta, low=0, high=1, high_inclusive=False)
    x = check_vector("payoff_x", payoff_x, length=N_ROBOTS, max_abs=MAX_PAYOFF)
    y = check_vector("payoff_y", payoff_y, length=N_ROBOTS, max_abs=MAX_PAYOFF)
    if np.any(x <= 0):  # eq. (29)
        raise UsageError(f"payoff_x must be > 0 for every robot (eq. 29); got {x.tolist()}")
    if np.any(y >= 0):  # eq. (29)
        raise UsageError(f"payoff_y must be < 0 for every robot (eq. 29); got {y.tolist()}")
    learn = check_bool("learn", learn)
    carry_traits = READING.by_name["carry_traits"].check(carry_traits)
    conflict = READING.by_name["conflict"].check(conflict)
    moves = READING.by_name["moves"].check(moves)
    max_seconds = check_int("max_seconds", max_seconds, low=1, high=MAX_SECONDS)
    arrays = (x, y, _check_traits(initial_traits), _check_start(start_positions))
    law = DriftLaw(eta=eta, drift="reward", normalize=True)
    x, y, traits, start = arrays
    # what the model builds from them: the payoff matrices (Table 4), the traits after
    # eq. (4) once more (as each normalised robot does on creation: the kernel's own
    # arithmetic on Python floats, numpy's for a row of two, without ufunc calls), and the
    # space's dimensions, which hold the room and every start position (the paper's robot 3
    # starts outside the walls, at x = 3 - 3 sqrt(2) < 0; walls play no part in Algorithm 3)
    payoffs = np.array([payoff_matrix(xi, yi) for xi, yi in zip(x, y, strict=True)])
    normalized = np.array([K._normalize.py_func(a, b) for a, b in traits.tolist()])
    lo = np.minimum(ROOM[:, 0], start.min(axis=0) - DIAMETER)
    hi = np.maximum(ROOM[:, 1], start.max(axis=0) + DIAMETER)
    derived = (payoffs, normalized, np.column_stack([lo, hi]))
    for a in (*arrays, *derived):
        a.flags.writeable = False  # kept for later models: each gets copies
    scalars = (n_games, eta, learn, carry_traits, conflict, moves, max_seconds)
    return scalars, arrays, law, derived


#: Checked parameter sets, by :func:`abm.validation.frozen_key` (thread-safe, bounded;
#: LeavingRoomModel._set_parameters).
_CHECKED_MAX = 256
_CHECKED = CheckedSets(_CHECKED_MAX)


def _check_traits(value: Any) -> np.ndarray:
    if value is None:
        return np.full((N_ROBOTS, len(TRAIT_NAMES)), 0.5)  # line 1
    arr = check_matrix(
        "initial_traits", value, shape=(N_ROBOTS, len(TRAIT_NAMES)), nonnegative=True
    )
    if np.any(arr.max(axis=1) <= 0):
        raise UsageError("initial_traits must have a positive sum in every row")
    arr = arr / arr.max(axis=1, keepdims=True)  # huge rows would overflow the sum
    return arr / arr.sum(axis=1, keepdims=True)  # eq. (4)


def _check_start(value: Any) -> np.ndarray:
    if value is None:
        return PAPER_START.copy()
    arr = check_matrix("start_positions", value, shape=(N_ROBOTS, 2), max_abs=MAX_START)
    for i, j in ((0, 1), (0, 2), (1, 2)):
        if np.hypot(*(arr[i] - arr[j])) < DIAMETER - TOL:
            raise UsageError(
                f"start_positions must not overlap (centre distance >= {DIAMETER:g}); "
                f"robots {i + 1} and {j + 1} are {np.hypot(*(arr[i] - arr[j])):.3g} apart"
            )
    if np.any(np.hypot(*(arr - DOOR).T) <= TOL):
        raise UsageError("start_positions must not be at the door centre")
    return arr
