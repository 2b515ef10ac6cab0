"""The leaving-room robots' array state and Algorithm 3 compiled (sec. 4.4, lines 5-20).

:class:`Room` is the one object holding every array of the three robots (positions, traits,
chosen and last actions, in-room flags, exit times, action lists, finished games); the model
owns it, each robot reads and writes its row, and :func:`play_seconds` plays whole seconds
over it in compiled code: the draws of line 5, lines 6-20 in the robots' order (or all at
once), one collection row, and the end of a game. Every operation is the one the plain
Python model performed, in the same order, so the numbers are the same to the last bit.
The functions of a second are compiled without numba's reference counts
(``abm.kernels.NO_REFCOUNTS``: they allocate nothing; the one second's draws go into the
room's ``draws``), the allocating ones keep numba's runtime (``KEEPS_RUNTIME``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, objmode

from abm.bitgen import next_double, next_double_address
from abm.choice import LogisticRule
from abm.kernels import KEEPS_RUNTIME, NO_REFCOUNTS

#: Action indices: rows and columns of the payoff matrices M1, M2 (eq. 30-31).
WALK, WAIT = 0, 1
#: The choice rule of eq. (32): eq. (28) with k = e, T = 1 over the two traits.
CHOICE = LogisticRule()

#: The door centre (3, 8), the robot diameter and speed (units, units per second).
DOOR_X, DOOR_Y = 3.0, 8.0
DIAMETER, SPEED = 1.0, 1.0
#: Distances below this count as zero (float round-off along the diagonal paths).
TOL = 1e-6
N_ROBOTS = 3
#: Game outcomes (Room.games[:, G_OUTCOME]).
EVACUATED, CAPPED = 0, 1
CONFLICT_CODES = {"all": 0, "colliding": 1, "pairs": 2}
#: Eq. (32) is computed here with libm's tanh, which can differ from numpy's in the last bit;
#: a draw this close to the probability is decided by numpy's own value (see choose_action).
DRAW_GUARD = 1e-12

# ---- the parameters (Room.params): one named record in a one-element array, the fields of
# models/leaving_room/reading.py's options and the model's (leaving_room.model.PARAMS) ------
# ---- per-robot integers (Room.ints): columns -----------------------------------------------
I_CHOSEN, I_LAST, I_IN_ROOM, I_EXIT, I_LOG_START, I_LOG_END = range(6)
N_INTS = 6
# ---- the clock (Room.clock) ----------------------------------------------------------------
C_GAME, C_SECOND, C_RUNNING, C_N_FINISHED = range(4)
# ---- a finished game (Room.games): columns, three per robot from G_EXIT on -----------------
G_GAME, G_OUTCOME, G_SECONDS = 0, 1, 2
G_EXIT, G_LOG_START, G_LOG_END, G_WALK, G_WAIT = 3, 6, 9, 12, 15  # + the robot's index
N_GAME_COLUMNS = 18
# ---- one collection: model columns and agent columns, in the DataCollector's order ----------
MODEL_COLUMNS = {
    "mean_walk": "float",
    "std_walk": "float",
    "mean_wait": "float",
    "std_wait": "float",
    "game": "int",
    "second": "int",
    "n_in_room": "int",
    "walk_trait_1": "float",
    "walk_trait_2": "float",
    "walk_trait_3": "float",
}
#: "action" is the last action's trait name, or None before the robot's first action.
AGENT_COLUMNS = {
    "walk": "float",
    "wait": "float",
    "number": "int",
    "x": "float",
    "y": "float",
    "in_room": "bool",
    "action": (None, "walk", "wait"),
}


class Room:
    """The arrays of the three robots, shared by the model, its robots and the kernel.

    ``positions`` is the Mesa space's ``(3, 2)`` ``agent_positions`` (set once the robots are
    placed); ``traits`` the ``(3, 2)`` [walk, wait] traits; ``ints`` one row of integers per
    robot (column constants ``I_*``: -1 means "none" for the last action and exit time);
    ``clock`` the game, the second, running (0/1) and the number of finished games;
    ``log`` each robot's actions, one per second it spent in a room, over the whole run
    (its current game's are ``log[i, ints[i, I_LOG_START]:ints[i, I_LOG_END]]``);
    ``games`` one row per finished game (columns ``G_*``).
    """

    def __init__(
        self,
        *,
        start: np.ndarray,
        traits: np.ndarray,
        payoffs: np.ndarray,
        params: np.ndarray,
        capacity: int,
    ) -> None:
        self.start = np.ascontiguousarray(start, dtype=float)
        self.initial_traits = np.array(traits, dtype=float)
        self.traits = self.initial_traits.copy()
        self.payoffs = np.ascontiguousarray(payoffs, dtype=float)
        self.params = params
        self.positions = self.start.copy()  # replaced by the space's array once placed
        self.ints = np.zeros((N_ROBOTS, N_INTS), dtype=np.int64)
        self.ints[:, I_LAST] = -1
        self.ints[:, I_EXIT] = -1
        self.ints[:, I_IN_ROOM] = 1
        self.clock = np.array([1, 0, 1, 0], dtype=np.int64)
        self.log = np.empty((N_ROBOTS, max(1, capacity)), dtype=np.int8)
        self.games = np.empty((max(1, capacity // 8), N_GAME_COLUMNS))
        self.draws = np.empty(N_ROBOTS)  # play_seconds' work space: one second's draws

    def ensure_room(self) -> None:
        """Grow the action log and the games table so that one more second fits."""
        if self.ints[:, I_LOG_END].max() >= self.log.shape[1]:
            log = np.empty((N_ROBOTS, 2 * self.log.shape[1]), dtype=np.int8)
            log[:, : self.log.shape[1]] = self.log
            self.log = log
        if self.clock[C_N_FINISHED] >= len(self.games):
            games = np.empty((2 * len(self.games), N_GAME_COLUMNS))
            games[: len(self.games)] = self.games
            self.games = games

    def actions(self, i: int) -> np.ndarray:
        """Robot ``i``'s actions of the current game (line 17), a view of the log."""
        return self.log[i, self.ints[i, I_LOG_START] : self.ints[i, I_LOG_END]]

    def play_second(self) -> None:
        """Lines 6-20 with the actions in ``ints[:, I_CHOSEN]`` (no draw, no game end)."""
        self.ensure_room()
        play_second(
            self.positions, self.traits, self.payoffs, self.params, self.ints, self.clock, self.log
        )

    def play(
        self,
        rng: np.random.Generator,
        n_seconds: int,
        model_rows: np.ndarray,
        agents: np.ndarray,
        step: int = 0,
    ) -> tuple[int, int]:
        """Up to ``n_seconds`` whole seconds after the run's ``step``-th, collecting the
        seconds of the collection period (and the run's last) into the given rows in turn;
        stops early when the run ends or a buffer is full (grow and call again). Returns the
        seconds played and the rows filled."""
        self.ensure_room()
        fn, state = next_double_address(rng)  # its BitGenerator's draws, without typing rng
        return play_seconds(
            fn, state, self.positions, self.traits, self.start, self.initial_traits,
            self.payoffs, self.params, self.ints, self.clock, self.log, self.games, model_rows,
            agents, n_seconds, step, self.draws,
        )  # fmt: skip

    def play_drawn(
        self, draws: np.ndarray, model_row: np.ndarray, agents: np.ndarray, step: int = 0
    ) -> bool:
        """The run's ``step``-th second with ``draws`` (one uniform per robot in the room, in
        order); returns whether it was collected into the given row and agent block."""
        self.ensure_room()
        return play_drawn_second(
            draws, self.positions, self.traits, self.start, self.initial_traits, self.payoffs,
            self.params, self.ints, self.clock, self.log, self.games, model_row, agents, step,
        )  # fmt: skip


# ---- geometry ---------------------------------------------------------------------------
@njit(cache=True, inline="always")
def _dist(ax: float, ay: float, bx: float, by: float) -> float:
    return math.hypot(ax - bx, ay - by)  # the same libm hypot as numpy's


@njit(cache=True, inline="always")
def _at_door(x: float, y: float) -> bool:
    return _dist(DOOR_X, DOOR_Y, x, y) <= TOL


@njit(cache=True, inline="always")
def _walk_target(x: float, y: float) -> tuple[float, float]:
    """Where one second of walking at 1 unit/s toward the door centre leads (line 18)."""
    gx, gy = DOOR_X - x, DOOR_Y - y
    dist = math.hypot(gx, gy)
    if dist <= SPEED + TOL:
        return DOOR_X, DOOR_Y
    step = SPEED / dist
    return x + gx * step, y + gy * step


@njit(**NO_REFCOUNTS)
def _would_overlap(pos: np.ndarray, ints: np.ndarray, i: int, tx: float, ty: float) -> bool:
    """A robot centred at (tx, ty) would overlap another robot in the room (touching is
    allowed)."""
    for j in range(N_ROBOTS):
        if j != i and ints[j, I_IN_ROOM] and _dist(pos[j, 0], pos[j, 1], tx, ty) < DIAMETER - TOL:
            return True
    return False


@njit(**NO_REFCOUNTS)
def _in_conflict(pos: np.ndarray, conflict: int, i: int, j: int) -> bool:
    """Whether robot i learns from robot j this second (lines 11-13): always under "all";
    under "colliding"/"pairs" if i's walk would overlap j standing, j's walk i standing,
    or both walks each other (a walk that reaches the door overlaps nothing)."""
    if conflict == 0:
        return True
    px, py, qx, qy = pos[i, 0], pos[i, 1], pos[j, 0], pos[j, 1]
    tpx, tpy = _walk_target(px, py)
    tqx, tqy = _walk_target(qx, qy)
    p_out, q_out = _at_door(tpx, tpy), _at_door(tqx, tqy)
    near = DIAMETER - TOL
    if not p_out and _dist(tpx, tpy, qx, qy) < near:
        return True
    if not q_out and _dist(px, py, tqx, tqy) < near:
        return True
    return not p_out and not q_out and _dist(tpx, tpy, tqx, tqy) < near


# ---- lines 5-17 ----------------------------------------------------------------------------
@njit(cache=True, **KEEPS_RUNTIME)  # object mode
def choose_action(u: float, walk: float, wait: float, scale: float) -> int:
    """Walk (0) if the uniform draw u < P(Walk), else Wait (1) (line 5).  # eq. (32)

    P(Walk) = 1 / (1 + e^(wait - walk)) in the logistic form of abm.choice.LogisticRule.
    libm's tanh and numpy's SIMD tanh can differ in the last bit; a draw within
    DRAW_GUARD of the probability is decided by numpy's value, so that the choice is
    always the one the numpy rule makes.
    """
    p = 0.5 * (1.0 + math.tanh(0.5 * ((walk - wait) * scale)))
    if abs(u - p) <= DRAW_GUARD:
        with objmode(p="float64"):
            p = float(CHOICE.probability(walk, wait))
    return WALK if u < p else WAIT


@njit(cache=True, inline="always")
def _learn(traits, payoffs, params, ints, pos, i: int) -> None:
    """Add eta * sum_j M(A_i, A_j) to the chosen action's trait, over the robots j in the
    room that i is in conflict with, then clip at 0 and renormalise (lines 11-15)."""
    conflict = params[0].conflict
    a = ints[i, I_CHOSEN]
    reward, any_opponent = 0.0, False  # Python's sum(): 0 + M(A_i, A_j) + ...
    for j in range(N_ROBOTS):
        if j != i and ints[j, I_IN_ROOM] and _in_conflict(pos, conflict, i, j):
            reward += payoffs[i, a, ints[j, I_CHOSEN]]
            any_opponent = True
    if not any_opponent:
        return
    eta = params[0].eta
    g0 = traits[i, 0] + eta * (reward if a == 0 else 0.0)  # eq. (5) with F = E
    g1 = traits[i, 1] + eta * (reward if a == 1 else 0.0)
    g0, g1 = _normalize(g0, g1)  # eq. (4)
    if not (g0 >= 0.0 and g1 >= 0.0 and abs((g0 + g1) - 1.0) <= 1e-12):
        g0, g1 = _normalize(g0, g1)  # abm.agent.SIMPLEX_TOL: stored as given when on it
    traits[i, 0], traits[i, 1] = g0, g1


@njit(cache=True, inline="always")
def _normalize(g0: float, g1: float) -> tuple[float, float]:
    """Clip at zero and scale to sum 1 (uniform if both are zero).  # eq. (4)"""
    g0 = 0.0 if g0 < 0.0 else g0
    g1 = 0.0 if g1 < 0.0 else g1
    total = g0 + g1
    if total > 0:
        return g0 / total, g1 / total
    return 0.5, 0.5


@njit(cache=True, inline="always")
def _decide(traits, payoffs, params, ints, pos, log, i: int) -> None:
    """Lines 7-17: walk if alone (or, under "pairs", in no conflicting pair), else learn
    from the game against the others; record the action."""
    conflict = params[0].conflict
    others, conflicting = False, False
    for j in range(N_ROBOTS):
        if j != i and ints[j, I_IN_ROOM]:
            others = True
            if conflict != 2 or _in_conflict(pos, conflict, i, j):
                conflicting = True
    if not others or not conflicting:
        ints[i, I_CHOSEN] = WALK  # line 8: no conflict, walk
    elif params[0].learn:
        _learn(traits, payoffs, params, ints, pos, i)  # lines 10-15
    ints[i, I_LAST] = ints[i, I_CHOSEN]
    log[i, ints[i, I_LOG_END]] = ints[i, I_CHOSEN]  # line 17
    ints[i, I_LOG_END] += 1


@njit(**NO_REFCOUNTS)
def _leave_if_at_door(pos, ints, clock, i: int) -> None:
    if _at_door(pos[i, 0], pos[i, 1]):
        ints[i, I_IN_ROOM] = 0  # line 19: the robot at the door leaves at once
        ints[i, I_EXIT] = clock[C_SECOND]


# ---- lines 6-20 ----------------------------------------------------------------------------
@njit(**NO_REFCOUNTS)
def play_second(pos, traits, payoffs, params, ints, clock, log) -> None:
    """Lines 6-20 for the robots in the room, with the actions in ints[:, I_CHOSEN]."""
    clock[C_SECOND] += 1
    playing = 0  # bit i: robot i is in the room at the second's start (no array per second)
    for i in range(N_ROBOTS):
        if ints[i, I_IN_ROOM]:
            playing |= 1 << i
    if not params[0].simultaneous:
        for i in range(N_ROBOTS):  # robots 1, 2, 3 in turn, each seeing the moves before it
            if _has(playing, i):
                _decide(traits, payoffs, params, ints, pos, log, i)
                if ints[i, I_CHOSEN] == WALK:
                    tx, ty = _walk_target(pos[i, 0], pos[i, 1])
                    if not _would_overlap(pos, ints, i, tx, ty):
                        pos[i, 0], pos[i, 1] = tx, ty  # line 18
                _leave_if_at_door(pos, ints, clock, i)
        return
    for i in range(N_ROBOTS):  # every robot decides on the positions at the second's start
        if _has(playing, i):
            _decide(traits, payoffs, params, ints, pos, log, i)
    _move_all(pos, ints, clock, playing)


@njit(cache=True, inline="always")
def _has(playing: int, i: int) -> bool:
    """Whether bit i of the in-room mask is set."""
    return (playing >> i) & 1 != 0


@njit(cache=True, **KEEPS_RUNTIME)  # its work arrays are allocated
def _move_all(pos, ints, clock, playing) -> None:
    """Simultaneous moves: each walk ends at its target unless that overlaps a robot that
    stays or another walk's target (a walk that reaches the door blocks nothing); then the
    robots at the door leave."""
    walks = np.zeros(N_ROBOTS, dtype=np.bool_)
    ends = np.zeros(N_ROBOTS, dtype=np.bool_)  # walks whose target is not the door
    target = np.empty((N_ROBOTS, 2))
    for i in range(N_ROBOTS):
        if _has(playing, i) and ints[i, I_CHOSEN] == WALK:
            walks[i] = True
            target[i, 0], target[i, 1] = _walk_target(pos[i, 0], pos[i, 1])
            ends[i] = not _at_door(target[i, 0], target[i, 1])
    start = pos.copy()
    for i in range(N_ROBOTS):
        if not walks[i]:
            continue
        if ends[i]:
            blocked = False
            for j in range(N_ROBOTS):
                if j == i:
                    continue
                if _has(playing, j) and not walks[j]:
                    d = _dist(target[i, 0], target[i, 1], start[j, 0], start[j, 1])
                elif ends[j]:
                    d = _dist(target[i, 0], target[i, 1], target[j, 0], target[j, 1])
                else:
                    continue
                if d < DIAMETER - TOL:
                    blocked = True
            if blocked:
                continue  # stays this second
        pos[i, 0], pos[i, 1] = target[i, 0], target[i, 1]
    for i in range(N_ROBOTS):
        if _has(playing, i):
            _leave_if_at_door(pos, ints, clock, i)


# ---- whole seconds: draw, play, collect, end a game ------------------------------------
@njit(**NO_REFCOUNTS)
def observe(pos, traits, ints, clock, row, block) -> None:
    """One collection: the model row (MODEL_COLUMNS) and one agent row per robot."""
    for k in range(2):  # mean and std (ddof 0) as numpy computes them for 3 values
        a, b, c = traits[0, k], traits[1, k], traits[2, k]
        mean = ((a + b) + c) / 3
        da, db, dc = a - mean, b - mean, c - mean
        row[2 * k] = mean
        row[2 * k + 1] = math.sqrt(((da * da + db * db) + dc * dc) / 3)
    n_in = 0
    for i in range(N_ROBOTS):
        n_in += ints[i, I_IN_ROOM]
        row[7 + i] = traits[i, WALK]
        block[i, 0], block[i, 1] = traits[i, WALK], traits[i, WAIT]
        block[i, 2] = i + 1
        block[i, 3], block[i, 4] = pos[i, 0], pos[i, 1]
        block[i, 5] = ints[i, I_IN_ROOM]
        block[i, 6] = ints[i, I_LAST] + 1
    row[4], row[5], row[6] = clock[C_GAME], clock[C_SECOND], n_in


@njit(**NO_REFCOUNTS)
def _end_game(pos, traits, start, initial, params, ints, clock, games, outcome: int) -> None:
    """Record the finished game; then stop after the last, or put the robots back at the
    start (traits carried or reset) for the next."""
    g = games[clock[C_N_FINISHED]]
    g[G_GAME], g[G_OUTCOME], g[G_SECONDS] = clock[C_GAME], outcome, clock[C_SECOND]
    for i in range(N_ROBOTS):
        g[G_EXIT + i] = np.nan if ints[i, I_EXIT] < 0 else ints[i, I_EXIT]
        g[G_LOG_START + i], g[G_LOG_END + i] = ints[i, I_LOG_START], ints[i, I_LOG_END]
        g[G_WALK + i], g[G_WAIT + i] = traits[i, WALK], traits[i, WAIT]
    clock[C_N_FINISHED] += 1
    if clock[C_GAME] >= params[0].n_games:
        clock[C_RUNNING] = 0
        return
    clock[C_GAME] += 1
    clock[C_SECOND] = 0
    if not params[0].carry:
        for i in range(N_ROBOTS):  # an element at a time: a slice assignment may allocate
            traits[i, WALK], traits[i, WAIT] = initial[i, WALK], initial[i, WAIT]
    for i in range(N_ROBOTS):
        pos[i, 0], pos[i, 1] = start[i, 0], start[i, 1]
        ints[i, I_IN_ROOM], ints[i, I_EXIT], ints[i, I_LAST] = 1, -1, -1
        ints[i, I_LOG_START] = ints[i, I_LOG_END]


@njit(cache=True, inline="always")
def _whole_second(
    draws, pos, traits, start, initial, payoffs, params, ints, clock, log, games, row, block, step
) -> bool:
    """One second, the run's ``step``-th: actions drawn from ``draws`` (one per robot in the
    room, in order), lines 6-20, one collection into row and block if ``step`` is a
    multiple of the collection period or the second ends the run, and the end of the game
    if it is over. Returns whether it was collected."""
    k = 0
    for i in range(N_ROBOTS):  # line 5, robots 1, 2, 3 in the room
        if ints[i, I_IN_ROOM]:
            ints[i, I_CHOSEN] = choose_action(
                draws[k], traits[i, WALK], traits[i, WAIT], params[0].scale
            )
            k += 1
    play_second(pos, traits, payoffs, params, ints, clock, log)
    n_in = ints[0, I_IN_ROOM] + ints[1, I_IN_ROOM] + ints[2, I_IN_ROOM]
    ends = n_in == 0 or clock[C_SECOND] >= params[0].max_seconds
    collected = (ends and clock[C_GAME] >= params[0].n_games) or (
        step % params[0].collect_every == 0
    )
    if collected:
        observe(pos, traits, ints, clock, row, block)
    if ends:
        outcome = EVACUATED if n_in == 0 else CAPPED
        _end_game(pos, traits, start, initial, params, ints, clock, games, outcome)
    return collected


@njit(**NO_REFCOUNTS)
def play_drawn_second(
    draws, pos, traits, start, initial, payoffs, params, ints, clock, log, games, row, block, step
) -> bool:
    """One second, the run's ``step``-th, with the given draws (the caller made room in log
    and games); returns whether it was collected into row and block."""
    return _whole_second(
        draws, pos, traits, start, initial, payoffs, params, ints, clock, log, games, row, block,
        step,
    )  # fmt: skip


@njit(**NO_REFCOUNTS)
def play_seconds(
    fn, state, pos, traits, start, initial, payoffs, params, ints, clock, log, games, rows,
    blocks, n, step, draws,
) -> tuple[int, int]:  # fmt: skip
    """Up to n seconds of Algorithm 3 (lines 5-20) after the run's ``step``-th, a game ending
    when the room is empty or at max_seconds; the collected seconds (see _whole_second) go
    into rows[k], blocks[k], k = 0, 1, ... Stops early when the run ends, or when rows, the
    log or the games table is full. Returns the seconds played and the rows filled.
    ``draws`` (N_ROBOTS long) is work space for a second's draws; ``fn`` and ``state`` are
    the model Generator's next_double and its state (``abm.bitgen.next_double_address``)."""
    done, filled = 0, 0
    while done < n and clock[C_RUNNING]:
        if filled == len(rows) or clock[C_N_FINISHED] == len(games):
            break
        full = False
        for i in range(N_ROBOTS):
            full = full or ints[i, I_LOG_END] >= log.shape[1]
        if full:
            break
        k = 0
        for i in range(N_ROBOTS):
            if ints[i, I_IN_ROOM]:
                draws[k] = next_double(fn, state)  # model.rng's stream, as rng.random()
                k += 1
        done += 1
        if _whole_second(
            draws, pos, traits, start, initial, payoffs, params, ints, clock, log, games,
            rows[filled], blocks[filled], step + done,
        ):  # fmt: skip
            filled += 1
    return done, filled


# ---- the metrics ---------------------------------------------------------------------------
#: summarize_games' output: counts, the evacuated games' total times, each robot's exit times
S_EVACUATED, S_CAPPED, S_SUM, S_MIN, S_MAX, S_BEST = 0, 1, 2, 3, 4, 5
S_EXIT_SUM, S_EXIT_N = 6, 9  # + the robot's index
N_SUMMARY = 12


@njit(cache=True)
def summarize_games(games: np.ndarray, best: float) -> tuple[np.ndarray, np.ndarray]:
    """One pass over the finished games' rows: the number evacuated and capped, the sum,
    minimum and maximum of the evacuated games' seconds and how many equal ``best``, and
    per robot the sum and number of its exit times (NaN, a capped robot, skipped); and the
    evacuated games' seconds, in order. The values are whole seconds, so the sums are exact
    in any order."""
    out = np.zeros(N_SUMMARY)
    times = np.empty(games.shape[0])
    out[S_MIN], out[S_MAX] = np.inf, -np.inf
    for g in range(games.shape[0]):
        if games[g, G_OUTCOME] == EVACUATED:
            s = games[g, G_SECONDS]
            times[int(out[S_EVACUATED])] = s
            out[S_EVACUATED] += 1
            out[S_SUM] += s
            out[S_MIN] = min(out[S_MIN], s)
            out[S_MAX] = max(out[S_MAX], s)
            out[S_BEST] += s == best
        elif games[g, G_OUTCOME] == CAPPED:
            out[S_CAPPED] += 1
        for i in range(N_ROBOTS):
            t = games[g, G_EXIT + i]
            if not np.isnan(t):
                out[S_EXIT_SUM + i] += t
                out[S_EXIT_N + i] += 1
    return out, times[: int(out[S_EVACUATED])]


# ---- the games table -----------------------------------------------------------------------
@njit(cache=True)
def game_table(games, log, float_fields, letters, names, name_starts, name_lengths):
    """The finished games' rows as the games table's columns, in one pass: the game and its
    seconds (``ints``, int64), the total time (the seconds of an evacuated game, else NaN)
    and the row fields ``float_fields`` (``floats``); and the text columns as bytes, row 0
    each game's outcome name (``names[name_starts[o]:][:name_lengths[o]]``), row 1 + i robot
    i's actions of each game as ``letters[action]``: column k's text of game g is
    ``text[k, offsets[k, g]:offsets[k, g + 1]]``."""
    n = games.shape[0]
    ints = np.empty((2, n), np.int64)
    floats = np.empty((1 + len(float_fields), n))
    offsets = np.zeros((1 + N_ROBOTS, n + 1), np.int64)
    for g in range(n):
        offsets[0, g + 1] = offsets[0, g] + name_lengths[int(games[g, G_OUTCOME])]
        for i in range(N_ROBOTS):
            played = int(games[g, G_LOG_END + i]) - int(games[g, G_LOG_START + i])
            offsets[1 + i, g + 1] = offsets[1 + i, g] + played
    text = np.empty((1 + N_ROBOTS, max(1, offsets[:, n].max())), np.uint8)
    for g in range(n):
        outcome, seconds = int(games[g, G_OUTCOME]), int(games[g, G_SECONDS])
        ints[0, g], ints[1, g] = int(games[g, G_GAME]), seconds
        floats[0, g] = seconds if outcome == EVACUATED else np.nan
        for k in range(len(float_fields)):
            floats[1 + k, g] = games[g, float_fields[k]]
        at = offsets[0, g]
        for c in range(name_lengths[outcome]):
            text[0, at + c] = names[name_starts[outcome] + c]
        for i in range(N_ROBOTS):
            at, first = offsets[1 + i, g], int(games[g, G_LOG_START + i])
            for c in range(offsets[1 + i, g + 1] - at):
                text[1 + i, at + c] = letters[log[i, first + c]]
    return ints, floats, text, offsets
