"""Scenario 2 (sec. 4.4, Algorithm 3): three robots leave an 8 x 8 room through a door that
lets one through, learning from game to game whether to walk or to wait."""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from itertools import product
from typing import Any

import mesa
import numpy as np
import pandas as pd
from mesa.experimental.continuous_space import ContinuousSpace

from abm.laws import DriftLaw
from abm.model import ScenarioModel
from abm.reporters import trait_reporters
from abm.validation import (
    check_bool,
    check_choice,
    check_int,
    check_matrix,
    check_number,
    check_vector,
)
from models.leaving_room.agents import (
    ACTION_LETTERS,
    TRAIT_NAMES,
    WAIT,
    WALK,
    RoomRobot,
    payoff_matrix,
)

#: The room's corners (0, 0) and (8, 8).
ROOM = np.array([[0.0, 8.0], [0.0, 8.0]])
#: The centre of the door, on the top wall.
DOOR = np.array([3.0, 8.0])
#: Robot diameter (units) and walking speed (units per second, one step = one second).
DIAMETER = 1.0
SPEED = 1.0
#: Distances below this count as zero (float round-off along the diagonal paths).
TOL = 1e-6
N_ROBOTS = 3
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
CONFLICT_RULES = ("all", "colliding", "pairs")
MOVE_RULES = ("sequential", "simultaneous")
EVACUATED, CAPPED = "evacuated", "capped"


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
    """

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
        rng: Any = None,
    ) -> None:
        super().__init__(rng=rng)
        self.n_games = check_int("n_games", n_games, low=1, high=MAX_GAMES)
        self.eta = check_number("eta", eta, low=0, high=1, high_inclusive=False)
        x = check_vector("payoff_x", payoff_x, length=N_ROBOTS, max_abs=MAX_PAYOFF)
        y = check_vector("payoff_y", payoff_y, length=N_ROBOTS, max_abs=MAX_PAYOFF)
        if np.any(x <= 0):  # eq. (29)
            raise ValueError(f"payoff_x must be > 0 for every robot (eq. 29); got {x.tolist()}")
        if np.any(y >= 0):  # eq. (29)
            raise ValueError(f"payoff_y must be < 0 for every robot (eq. 29); got {y.tolist()}")
        self.learn = check_bool("learn", learn)
        self.carry_traits = check_bool("carry_traits", carry_traits)
        self.conflict = check_choice("conflict", conflict, CONFLICT_RULES)
        self.moves = check_choice("moves", moves, MOVE_RULES)
        self.max_seconds = check_int("max_seconds", max_seconds, low=1, high=MAX_SECONDS)
        self.initial_traits = _check_traits(initial_traits)
        self.start_positions = _check_start(start_positions)
        self.default_max_steps = self.n_games * self.max_seconds
        #: Lines 13-15: gamma_l += eta M(A_l, A_j), clipped and renormalised.  # eq. (5), (4)
        self.law = DriftLaw(eta=self.eta, drift="reward", normalize=True)

        # The space holds the room and every start position (the paper's robot 3 starts
        # outside the walls, at x = 3 - 3 sqrt(2) < 0; walls play no part in Algorithm 3).
        lo = np.minimum(ROOM[:, 0], self.start_positions.min(axis=0) - DIAMETER)
        hi = np.maximum(ROOM[:, 1], self.start_positions.max(axis=0) + DIAMETER)
        self.space = ContinuousSpace(
            np.column_stack([lo, hi]), torus=False, random=self.random, n_agents=N_ROBOTS
        )
        #: The swarm's traits, one [walk, wait] row per robot; each robot views its row.
        self.traits = self.initial_traits.copy()
        #: The robots as an AgentSet (in the order 1, 2, 3) and as a plain list.
        self.swarm = RoomRobot.create_agents(
            self,
            N_ROBOTS,
            self.space,
            [1, 2, 3],
            [payoff_matrix(xi, yi) for xi, yi in zip(x, y, strict=True)],
            list(self.start_positions),
            traits=list(self.initial_traits),
        )
        self.robots: list[RoomRobot] = self.swarm.to_list()
        for robot, row in zip(self.robots, self.traits, strict=True):
            robot.bind_traits(row)

        self.game = 1
        self.second = 0
        self._finished: list[dict[str, Any]] = []
        reporters: dict[str, Any] = {"game": "game", "second": "second", "n_in_room": "n_in_room"}
        for i in range(N_ROBOTS):
            reporters[f"walk_trait_{i + 1}"] = [self.walk_trait_of, [i]]
        agent_reporters = {
            "number": "number",
            "x": _coordinate(0),
            "y": _coordinate(1),
            "in_room": "in_room",
            "action": "action_name",
        }
        self.datacollector = mesa.DataCollector(
            **trait_reporters(
                TRAIT_NAMES,
                array="traits",
                model_reporters=reporters,
                agent_reporters=agent_reporters,
            ),
            tables={"games": _game_columns()},
        )
        self.datacollector.collect(self)

    # --- Algorithm 3 --------------------------------------------------------------
    def step(self) -> None:
        """One second: draw every action (line 5), play lines 6-20, then book-keep."""
        self.robots_in_room().do("choose_action")
        self.play_second()
        self.datacollector.collect(self)
        if self.n_in_room == 0:
            self._end_game(EVACUATED)
        elif self.second >= self.max_seconds:
            self._end_game(CAPPED)

    def play_second(self, actions: Sequence[int] | None = None) -> None:
        """Lines 6-20 for robots 1, 2, 3 in order, with the drawn (or given) actions.

        ``actions`` (one per robot 1..3, WALK=0 / WAIT=1) overrides the draw of line 5;
        the exhaustive search of :func:`fastest_evacuation` uses it.
        """
        self.second += 1
        playing = self.robots_in_room()
        if actions is not None:
            for robot in playing:
                robot.chosen = int(actions[robot.number - 1])
        if self.moves == "sequential":
            playing.do("play")
            return
        playing.do("decide")  # every robot on the positions at the start of the second
        self.move_all(playing.to_list())

    def move_all(self, robots: list[RoomRobot]) -> None:
        """Simultaneous moves: each walk ends at its target unless that overlaps a robot
        that stays or another walk's target (a walk that reaches the door leaves and
        blocks nothing); then the robots at the door leave."""
        walks = {r: self.walk_target(r.position) for r in robots if r.chosen == WALK}
        stays = [r.position.copy() for r in robots if r not in walks]
        ends = [t for t in walks.values() if not self.at_door(t)]
        for r, target in walks.items():
            if not self.at_door(target):
                others = stays + [t for t in ends if t is not target]
                if any(float(np.hypot(*(target - o))) < DIAMETER - TOL for o in others):
                    continue  # blocked: stays this second
            r.position = target
        for r in robots:
            if self.at_door(r.position):
                self.robot_leaves(r)

    def robots_in_room(self) -> mesa.agent.AgentSet:
        """The robots still in the room, in the order 1, 2, 3 (line 3's list)."""
        return self.swarm.select(lambda r: r.in_room)

    @property
    def n_in_room(self) -> int:
        return sum(r.in_room for r in self.robots)

    def walk_trait_of(self, i: int) -> float:
        """The walk trait of robot ``i + 1``."""
        return float(self.traits[i, WALK])

    def others_in_room(self, robot: RoomRobot) -> list[RoomRobot]:
        return [r for r in self.robots if r.in_room and r is not robot]

    def walk_target(self, position: np.ndarray) -> np.ndarray:
        """Where one second of walking at 1 unit/s toward the door centre leads."""
        gap = DOOR - position
        dist = float(np.hypot(*gap))
        if dist <= SPEED + TOL:
            return DOOR.copy()
        return position + gap * (SPEED / dist)

    def at_door(self, position: np.ndarray) -> bool:
        return float(np.hypot(*(DOOR - position))) <= TOL

    def would_overlap(self, robot: RoomRobot, target: np.ndarray) -> bool:
        """True if a robot centred at ``target`` would overlap another robot in the room
        (centre distance < diameter; touching is allowed)."""
        others = self.others_in_room(robot)
        if not others:
            return False
        pos = np.array([r.position for r in others])
        return bool(np.any(np.hypot(*(pos - target).T) < DIAMETER - TOL))

    def has_conflict(self, robot: RoomRobot, others: list[RoomRobot]) -> bool:
        """Line 7: whether ``robot`` plays the game this second. Always, with another robot
        in the room, except under ``conflict="pairs"``, where it needs one it collides with."""
        return self.conflict != "pairs" or any(self.in_conflict(robot, o) for o in others)

    def in_conflict(self, robot: RoomRobot, other: RoomRobot) -> bool:
        """Whether ``robot`` learns from ``other`` this second (lines 11-13).

        Under ``conflict="all"`` every other robot in the room counts. Under
        ``"colliding"`` only one that it would bump into: its walk would overlap the
        other standing, the other's walk would overlap it standing, or both walks would
        overlap each other (a walk that reaches the door leaves and overlaps nothing).
        """
        if self.conflict == "all":
            return True  # "colliding" and "pairs" look at the moves
        p, q = robot.position, other.position
        tp, tq = self.walk_target(p), self.walk_target(q)
        pairs = []
        if not self.at_door(tp):
            pairs.append((tp, q))
        if not self.at_door(tq):
            pairs.append((p, tq))
        if not self.at_door(tp) and not self.at_door(tq):
            pairs.append((tp, tq))
        return any(float(np.hypot(*(a - b))) < DIAMETER - TOL for a, b in pairs)

    def robot_leaves(self, robot: RoomRobot) -> None:
        """Line 19: the robot at the door leaves the room at once."""
        robot.in_room = False
        robot.exit_time = self.second

    def _end_game(self, outcome: str) -> None:
        row: dict[str, Any] = {
            "game": self.game,
            "outcome": outcome,
            "seconds": self.second,
            "total_time": float(self.second) if outcome == EVACUATED else np.nan,
        }
        for r in self.robots:
            n = r.number
            row[f"exit_time_{n}"] = np.nan if r.exit_time is None else float(r.exit_time)
            row[f"actions_{n}"] = "".join(ACTION_LETTERS[a] for a in r.actions)
            row[f"walk_trait_{n}"] = float(r.traits[WALK])
            row[f"wait_trait_{n}"] = float(r.traits[WAIT])
        self.datacollector.add_table_row("games", row)
        self._finished.append(row)
        if self.game >= self.n_games:
            self.running = False
            return
        self.game += 1
        self.second = 0
        if not self.carry_traits:
            self.traits[...] = self.initial_traits
        for r in self.robots:
            r.reset_for_game()

    # --- results ------------------------------------------------------------------
    @property
    def games(self) -> pd.DataFrame:
        """One row per finished game: outcome, total time, exit times, action lists
        ("W" walk, "-" wait, line 17) and the traits after the game."""
        return pd.DataFrame(self._finished, columns=_game_columns())

    def metrics(self) -> dict[str, Any]:
        """End-of-run summary over the finished games (total time = last robot's exit)."""
        g = self.games
        times = g["total_time"].dropna().to_numpy()
        out: dict[str, Any] = {
            "games_played": len(g),
            "n_evacuated": len(times),
            "n_capped": int((g["outcome"] == CAPPED).sum()),
            "mean_total_time": float(times.mean()) if len(times) else np.nan,
            "std_total_time": float(times.std(ddof=1)) if len(times) > 1 else np.nan,
            "min_total_time": float(times.min()) if len(times) else np.nan,
            "max_total_time": float(times.max()) if len(times) else np.nan,
            "n_best_games": int((times == BEST_TOTAL_TIME).sum()),
        }
        for i in range(N_ROBOTS):
            out[f"mean_exit_time_{i + 1}"] = float(g[f"exit_time_{i + 1}"].mean())
        for i, name in product(range(N_ROBOTS), TRAIT_NAMES):
            out[f"final_{name}_trait_{i + 1}"] = float(self.traits[i, TRAIT_NAMES.index(name)])
        return out


def fastest_evacuation(**params: Any) -> tuple[int, list[tuple[int, int, int]]]:
    """Shortest total time over every sequence of Walk/Wait choices, by breadth-first
    search over the robots' positions, using the model's own rules (lines 6-20).

    Returns the time in seconds and one optimal list of (A_1, A_2, A_3) per second.
    ``params`` go to :class:`LeavingRoomModel` (e.g. ``start_positions``).
    """
    model = LeavingRoomModel(n_games=1, learn=False, **params, rng=0)

    def state() -> tuple[tuple, np.ndarray, np.ndarray]:
        inside = np.array([r.in_room for r in model.robots])
        pos = np.array([r.position for r in model.robots])
        return (tuple(inside), *np.round(pos, 6).ravel().tolist()), inside, pos

    def place(inside: np.ndarray, pos: np.ndarray) -> None:
        for r, flag, p in zip(model.robots, inside, pos, strict=True):
            r.position = p.copy()
            r.in_room = bool(flag)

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


def _coordinate(axis: int):
    def reporter(robot: RoomRobot) -> float:
        return float(robot.position[axis])

    return reporter


def _game_columns() -> list[str]:
    cols = ["game", "outcome", "seconds", "total_time"]
    for field in ("exit_time", "actions", "walk_trait", "wait_trait"):
        cols += [f"{field}_{i + 1}" for i in range(N_ROBOTS)]
    return cols


def _check_traits(value: Any) -> np.ndarray:
    if value is None:
        return np.full((N_ROBOTS, len(TRAIT_NAMES)), 0.5)  # line 1
    arr = check_matrix(
        "initial_traits", value, shape=(N_ROBOTS, len(TRAIT_NAMES)), nonnegative=True
    )
    if np.any(arr.max(axis=1) <= 0):
        raise ValueError("initial_traits must have a positive sum in every row")
    arr = arr / arr.max(axis=1, keepdims=True)  # huge rows would overflow the sum
    return arr / arr.sum(axis=1, keepdims=True)  # eq. (4)


def _check_start(value: Any) -> np.ndarray:
    if value is None:
        return PAPER_START.copy()
    arr = check_matrix("start_positions", value, shape=(N_ROBOTS, 2), max_abs=MAX_START)
    for i, j in ((0, 1), (0, 2), (1, 2)):
        if np.hypot(*(arr[i] - arr[j])) < DIAMETER - TOL:
            raise ValueError(
                f"start_positions must not overlap (centre distance >= {DIAMETER:g}); "
                f"robots {i + 1} and {j + 1} are {np.hypot(*(arr[i] - arr[j])):.3g} apart"
            )
    if np.any(np.hypot(*(arr - DOOR).T) <= TOL):
        raise ValueError("start_positions must not be at the door centre")
    return arr
