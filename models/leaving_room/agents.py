"""The robots of scenario 2 (sec. 4.4): three robots that either walk straight to the door
or wait, choosing by two personality traits [walk, wait] (eq. 32, Algorithm 3)."""

from __future__ import annotations

import numpy as np
from mesa.experimental.continuous_space import ContinuousSpace, ContinuousSpaceAgent

from abm.agent import PersonalityAgent
from abm.choice import LogisticRule

#: Action indices: rows and columns of the payoff matrices M1, M2 (eq. 30-31).
WALK, WAIT = 0, 1
#: The traits gamma_1 (walk) and gamma_2 (wait) of Algorithm 3, line 1.
TRAIT_NAMES = ("walk", "wait")
#: One letter per action in the recorded action lists (line 17): "W" walk, "-" wait.
ACTION_LETTERS = ("W", "-")
#: The choice rule of eq. (32): eq. (28) with k = e, T = 1 over the two traits.
CHOICE = LogisticRule()


def walk_probability(traits: np.ndarray) -> np.ndarray:
    """P(Walk) = e^gamma_1 / (e^gamma_1 + e^gamma_2), along the last axis.  # eq. (32)"""
    traits = np.asarray(traits, dtype=float)
    return CHOICE.probability(traits[..., WALK], traits[..., WAIT])


def payoff_matrix(x: float, y: float) -> np.ndarray:
    """Table 4's payoffs of the row robot: rows own Walk/Wait, columns the other's.  # Table 4

    M = [[-1, X], [Y, 0]]: both walking collide (-1), walking past a waiting robot earns
    X > 0, waiting for a walking robot costs Y < 0, both waiting earns nothing (eq. 29).
    """
    return np.array([[-1.0, x], [y, 0.0]])


class RoomRobot(PersonalityAgent, ContinuousSpaceAgent):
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

    def learn_from(self, others: list[RoomRobot]) -> None:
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
