"""Scenario 2 (sec. 4.4, Algorithm 3): three robots leave an 8 x 8 room through a door that
lets one through, learning from game to game whether to walk or to wait.

The room's geometry and the parameters' checks are in :mod:`models.leaving_room.parameters`,
the games table and the DataCollector in :mod:`models.leaving_room.games` (their names are
importable from here as before).
"""

from __future__ import annotations

import copy
import math
from collections import deque
from collections.abc import Sequence
from itertools import product
from typing import Any

import mesa
import numpy as np
import pandas as pd
from mesa.experimental.continuous_space import ContinuousSpace
from pandas.api.internals import create_dataframe_from_blocks

from abm.mesa_compat import advance_clock, only_steps_pending
from abm.model import ScenarioModel
from abm.validation import check_int, frozen_key
from models.leaving_room import kernel as K
from models.leaving_room.agents import (
    CHOICE,
    TRAIT_NAMES,
    WAIT,
    WALK,
    RoomRobot,
)
from models.leaving_room.games import (  # noqa: F401 (also this module's names before the split)
    _ACTION_BYTES,
    _FLOAT_COLUMNS,
    _FLOAT_FIELDS,
    _FLOAT_PLACES,
    _GAMES_INDEX,
    _INT_COLUMNS,
    _INT_PLACES,
    _OUTCOME_BYTES,
    _OUTCOME_LENGTHS,
    _OUTCOME_STARTS,
    _STR_DTYPE,
    _TEXT_COLUMNS,
    _TEXT_PLACES,
    CAPPED,
    EVACUATED,
    OUTCOMES,
    RoomCollector,
    _game_columns,
    _object_column,
    _text_column,
)
from models.leaving_room.parameters import (  # noqa: F401 (also this module's names before the split)
    _CHECKED,
    _CHECKED_MAX,
    _S,
    BEST_TOTAL_TIME,
    CONFLICT_RULES,
    DIAMETER,
    DOOR,
    MAX_GAMES,
    MAX_PAYOFF,
    MAX_SECONDS,
    MAX_START,
    MOVE_RULES,
    N_ROBOTS,
    PAPER_START,
    PAPER_X,
    PAPER_Y,
    PARAMS,
    READING,
    ROOM,
    SPEED,
    TOL,
    _check_parameters,
    _check_start,
    _check_traits,
)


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
        #: The swarm's traits, one [walk, wait] row per robot; each robot views its row.
        self.traits = self.room.traits
        #: The robots as a plain list and as an AgentSet (in the order 1, 2, 3): made one
        #: by one (Mesa's ``create_agents`` would check the traits a second time and copy
        #: them before each robot's row is bound to the room's array)
        self.robots: list[RoomRobot] = [
            RoomRobot(self, self.space, k + 1, self.room.payoffs[k], self.start_positions[k],
                      trait_row=self.traits[k])
            for k in range(N_ROBOTS)
        ]  # fmt: skip
        self.swarm = mesa.agent.AgentSet(self.robots, random=self.random)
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
