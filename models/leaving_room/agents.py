"""The robots of scenario 2 (sec. 4.4): three robots that either walk straight to the door
or wait, choosing by two personality traits [walk, wait] (eq. 32, Algorithm 3)."""

from __future__ import annotations

import numpy as np
from mesa.experimental.continuous_space import ContinuousSpace, ContinuousSpaceAgent

from abm.agent import PersonalityAgent
from models.leaving_room.kernel import (
    CHOICE,
    I_CHOSEN,
    I_EXIT,
    I_IN_ROOM,
    I_LAST,
    I_LOG_END,
    I_LOG_START,
    WAIT,
    WALK,
)

#: The traits gamma_1 (walk) and gamma_2 (wait) of Algorithm 3, line 1.
TRAIT_NAMES = ("walk", "wait")
#: One letter per action in the recorded action lists (line 17): "W" walk, "-" wait.
ACTION_LETTERS = ("W", "-")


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

    The robot's state is its row of the model's :class:`~models.leaving_room.kernel.Room`
    (``model.room``), which the compiled Algorithm 3 plays: ``position`` (the space's row),
    the traits, ``chosen`` (this second's action), ``last_action``, ``in_room``,
    ``exit_time`` and ``actions`` (this game's, line 17) read and write it.

    ``traits`` (checked, copied) or ``trait_row`` (a row of an array already checked and on
    the simplex, viewed: the model passes its rows of ``room.traits``) give the traits.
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
        traits: np.ndarray | None = None,
        trait_row: np.ndarray | None = None,
    ) -> None:
        self.index = number - 1
        self._ints = model.room.ints[self.index]  # I_* columns of this robot
        # The traits come on the simplex (the model normalised all three rows at once, eq. 4):
        # stored as given, then kept there (normalized) like any normalised agent's.
        super().__init__(space, model, traits=traits, trait_row=trait_row, normalized=False)
        self.normalized = True
        self.number = number
        self.payoff = np.asarray(payoff, dtype=float)
        self.start = np.array(start, dtype=float)
        # its position, row ``index`` of space.agent_positions, is set by the model, which
        # places the three robots at once (the setter's bounds check is one per robot)

    def reset_for_game(self) -> None:
        """Back at the start position, in the room, with an empty action list."""
        self.position = self.start.copy()
        self.in_room = True
        self.exit_time = None
        self.last_action = None
        self._ints[I_LOG_START] = self._ints[I_LOG_END]

    @property
    def chosen(self) -> int:
        """This second's action, WALK (0) or WAIT (1): drawn at line 5, or set to walk."""
        return int(self._ints[I_CHOSEN])

    @chosen.setter
    def chosen(self, value: int) -> None:
        self._ints[I_CHOSEN] = value

    @property
    def last_action(self) -> int | None:
        """The action of the robot's last second in the room this game (None before)."""
        a = int(self._ints[I_LAST])
        return None if a < 0 else a

    @last_action.setter
    def last_action(self, value: int | None) -> None:
        self._ints[I_LAST] = -1 if value is None else value

    @property
    def in_room(self) -> bool:
        return bool(self._ints[I_IN_ROOM])

    @in_room.setter
    def in_room(self, value: bool) -> None:
        self._ints[I_IN_ROOM] = bool(value)

    @property
    def exit_time(self) -> int | None:
        """The second of this game at which the robot left (None while inside)."""
        t = int(self._ints[I_EXIT])
        return None if t < 0 else t

    @exit_time.setter
    def exit_time(self, value: int | None) -> None:
        self._ints[I_EXIT] = -1 if value is None else value

    @property
    def actions(self) -> list[int]:
        """This game's actions, one per second in the room (line 17)."""
        return self.model.room.actions(self.index).tolist()

    @property
    def action_name(self) -> str | None:
        return None if self.last_action is None else TRAIT_NAMES[self.last_action]
