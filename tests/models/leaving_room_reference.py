"""The leaving-room model as it was before the compiled kernel (round 1-2 code, kept verbatim
as a plain reference): every reading of the compiled model must give the same frames."""

from __future__ import annotations

from collections.abc import Sequence
from itertools import product
from typing import Any

import mesa
import numpy as np
import pandas as pd
from mesa.experimental.continuous_space import ContinuousSpace, ContinuousSpaceAgent

from abm.agent import PersonalityAgent
from abm.model import ScenarioModel
from abm.reporters import trait_reporters
from models.leaving_room.agents import (
    ACTION_LETTERS,
    CHOICE,
    TRAIT_NAMES,
    WAIT,
    WALK,
    payoff_matrix,
)
from models.leaving_room.model import (
    BEST_TOTAL_TIME,
    CAPPED,
    DIAMETER,
    DOOR,
    EVACUATED,
    N_ROBOTS,
    PAPER_X,
    PAPER_Y,
    ROOM,
    SPEED,
    TOL,
    LeavingRoomModel,
    _game_columns,
)


def _coordinate(axis: int):
    def reporter(robot: ReferenceRobot) -> float:
        return float(robot.position[axis])

    return reporter


class ReferenceRobot(PersonalityAgent, ContinuousSpaceAgent):
    """A robot of diameter 1 that walks toward the door at 1 unit/s or waits (Algorithm 3).

    ``number`` is the robot's id in the paper (1 and 3 on the sides, 2 in the middle);
    ``payoff`` its 2 x 2 matrix (M1 or M2, eq. 30-31). The robot stays an agent of the
    model from game to game: between games it is put back at ``start``. Its traits
    ``walk`` and ``wait`` are attributes (``robot.walk``), kept on the simplex (eq. 4).
    """

    trait_names = TRAIT_NAMES

    def __init__(
        self,
        model,
        space: ContinuousSpace,
        number: int,
        payoff: np.ndarray,
        start: np.ndarray,
        *,
        traits: np.ndarray,
    ) -> None:
        super().__init__(space, model, traits=traits, normalized=True)
        self.number = number
        self.payoff = np.asarray(payoff, dtype=float)
        self.start = np.array(start, dtype=float)
        self.chosen: int = WALK
        self.reset_for_game()

    def reset_for_game(self) -> None:
        """Back at the start position, in the room, with an empty action list."""
        self.position = self.start.copy()
        self.in_room = True
        self.exit_time: int | None = None
        self.actions: list[int] = []
        self.last_action = None

    @property
    def action_name(self) -> str | None:
        return None if self.last_action is None else TRAIT_NAMES[self.last_action]

    def choose_action(self) -> None:
        """Draw Walk or Wait with the probability of eq. (32) (Algorithm 3, line 5)."""
        self.chosen = CHOICE.choose(self.model.rng, self.walk, self.wait)  # WALK = 0

    def play(self) -> None:
        """Lines 7-19 of Algorithm 3 for this robot, in the current second."""
        self.decide()
        self.move()

    def decide(self) -> None:
        """Lines 7-17: walk if alone (or, under ``conflict="pairs"``, in no conflicting
        pair), else learn from the game against the others; record the action."""
        others = self.model.others_in_room(self)
        if not others or not self.model.has_conflict(self, others):
            self.chosen = WALK  # line 8: no conflict, walk
        elif self.model.learn:
            self.learn_from(others)  # lines 10-15
        self.last_action = self.chosen
        self.actions.append(self.chosen)  # line 17

    def move(self) -> None:
        """Lines 18-19: walk unless blocked, and leave at the door."""
        if self.chosen == WALK:
            self.move_toward_door()  # line 18
        if self.model.at_door(self.position):
            self.model.robot_leaves(self)  # line 19

    def learn_from(self, others: list[ReferenceRobot]) -> None:
        """Add eta * M(A_l, A_j) to the chosen action's trait for each other robot j still
        in the room, then clip at 0 and renormalise (lines 11-15).  # eq. (5), eq. (4)"""
        opponents = [j for j in others if self.model.in_conflict(self, j)]
        if not opponents:
            return
        reward = np.zeros(len(TRAIT_NAMES))
        reward[self.chosen] = sum(self.payoff[self.chosen, j.chosen] for j in opponents)
        self.adapt(self.model.law, reward)  # eq. (5) with F = E, then eq. (4)

    def move_toward_door(self) -> None:
        """Move one second toward the door unless that would overlap a robot (line 18)."""
        target = self.model.walk_target(self.position)
        if not self.model.would_overlap(self, target):
            self.position = target


class ReferenceRoomModel(ScenarioModel):
    """The per-agent Algorithm 3 that LeavingRoomModel replaced, kept as the compiled
    model's oracle; its parameters are LeavingRoomModel's (see its docstring)."""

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
        x, y = LeavingRoomModel._set_parameters(
            self, n_games, eta, payoff_x, payoff_y, initial_traits, learn, carry_traits,
            conflict, moves, max_seconds, start_positions,
        )  # fmt: skip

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
        self.swarm = ReferenceRobot.create_agents(
            self,
            N_ROBOTS,
            self.space,
            [1, 2, 3],
            [payoff_matrix(xi, yi) for xi, yi in zip(x, y, strict=True)],
            list(self.start_positions),
            traits=list(self.initial_traits),
        )
        self.robots: list[ReferenceRobot] = self.swarm.to_list()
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

    def move_all(self, robots: list[ReferenceRobot]) -> None:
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

    def others_in_room(self, robot: ReferenceRobot) -> list[ReferenceRobot]:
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

    def would_overlap(self, robot: ReferenceRobot, target: np.ndarray) -> bool:
        """True if a robot centred at ``target`` would overlap another robot in the room
        (centre distance < diameter; touching is allowed)."""
        others = self.others_in_room(robot)
        if not others:
            return False
        pos = np.array([r.position for r in others])
        return bool(np.any(np.hypot(*(pos - target).T) < DIAMETER - TOL))

    def has_conflict(self, robot: ReferenceRobot, others: list[ReferenceRobot]) -> bool:
        """Line 7: whether ``robot`` plays the game this second. Always, with another robot
        in the room, except under ``conflict="pairs"``, where it needs one it collides with."""
        return self.conflict != "pairs" or any(self.in_conflict(robot, o) for o in others)

    def in_conflict(self, robot: ReferenceRobot, other: ReferenceRobot) -> bool:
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

    def robot_leaves(self, robot: ReferenceRobot) -> None:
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
