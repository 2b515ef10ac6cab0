"""The robots of the target-tracking swarm (Algorithm 4): courage, fear and cooperation.

A robot senses the target's field and its active neighbours' fields, weighs the two
actions "uphill" and "downhill" by its traits, moves one unit, and may be shot.
"""

from __future__ import annotations

import math
from enum import StrEnum
from typing import TYPE_CHECKING

import numpy as np
from mesa.experimental.continuous_space import ContinuousSpace, ContinuousSpaceAgent
from mesa.time import Priority

from abm.agent import PersonalityAgent
from models.tracking.kernel import (
    L_CAPPED,
    L_HOME,
    L_LAUNCH,
    L_SHOT,
    NO_ACTION,
    STATE_NAMES,
    bump_fear,
)

if TYPE_CHECKING:
    from models.tracking.kernel import Swarm
    from models.tracking.model import TargetTrackingModel

TRAIT_NAMES = ("courage", "fear", "cooperation")


class RobotState(StrEnum):
    """Where a robot is in its mission."""

    WAITING = "waiting"  # at the base, not launched yet
    ACTIVE = "active"  # looking for the target
    RETURNING = "returning"  # shot, heading home with its estimate
    HOME = "home"  # back at the base (or stopped by the step cap)


class Robot(PersonalityAgent, ContinuousSpaceAgent):
    """One robot: a point in the plane with traits [courage, fear, cooperation].

    Its position, traits and per-step results are rows of the model's
    :class:`~models.tracking.kernel.Swarm` (``traits`` is a row view of ``swarm.traits``,
    ``position`` of the space's ``agent_positions``); the compiled step moves it, and the
    robot handles its own events (launch, shot, homecoming).
    """

    trait_names = TRAIT_NAMES  # robot.courage, robot.fear, robot.cooperation

    #: Fixed at [1, 0, 0] and never adapting (the "courageous" robots of Figures 6-8).
    courageous: bool = False

    def __init__(
        self,
        space: ContinuousSpace,
        model: TargetTrackingModel,
        traits: np.ndarray | None = None,
        *,
        index: int,
        courageous: bool = False,
        swarm: Swarm | None = None,
    ) -> None:
        if swarm is None:  # traits checked and copied; bind_swarm later
            super().__init__(space, model, traits=traits)
        else:  # made in bulk: the row of swarm.traits the model checked once, as it is
            super().__init__(space, model, traits=traits, trait_row=swarm.traits[index])
            self.swarm = swarm
        #: This robot's row of the space's agent_positions and of model.swarm (robots are
        #: made in this order and never removed).
        self.index = index
        if courageous:
            self.courageous = True

    def bind_swarm(self, swarm: Swarm) -> None:
        """Make this robot's traits and results rows of the swarm's arrays."""
        self.swarm = swarm
        self.bind_traits(swarm.traits[self.index])

    # ---- readable views of the swarm's rows -------------------------------------------
    @property
    def z(self) -> complex:
        """The position as a complex number x + iy."""
        x, y = self.swarm.positions[self.index]
        return complex(x, y)

    @property
    def x(self) -> float:
        return float(self.swarm.positions[self.index, 0])

    @property
    def y(self) -> float:
        return float(self.swarm.positions[self.index, 1])

    @property
    def state(self) -> RobotState:
        return STATES[self.swarm.state[self.index]]

    @state.setter
    def state(self, value: RobotState) -> None:
        self.swarm.state[self.index] = STATES.index(value)

    @property
    def track(self) -> list[complex]:
        """The outward track still to retrace ("retrace" return path; else empty)."""
        pts = self.swarm.track[self.index, : self.swarm.track_len[self.index]]
        return [complex(x, y) for x, y in pts.tolist()]

    @property
    def state_name(self) -> str:
        return str(self.state)

    @property
    def f_max(self) -> float:
        """Largest target field value sensed so far (F_max of eq. 41)."""
        return float(self.swarm.f_max[self.index])

    @property
    def p_uphill(self) -> float:
        return float(self.swarm.p_uphill[self.index])

    @property
    def p_high_risk(self) -> float:
        return float(self.swarm.p_high_risk[self.index])

    # ---- the mission log (swarm.log, swarm.shot_traits), as the events and kernel left it
    def _logged(self, column: int) -> int | None:
        step = int(self.swarm.log[self.index, column])
        return None if step < 0 else step

    @property
    def launch_step(self) -> int | None:
        """The first step the robot moved in (None: still at the base)."""
        return self._logged(L_LAUNCH)

    @property
    def home_step(self) -> int | None:
        """The step it arrived back at the base (None: not back, or stopped by the cap)."""
        return self._logged(L_HOME)

    @property
    def shot_step(self) -> int | None:
        return self._logged(L_SHOT)

    @property
    def estimate(self) -> complex | None:
        """Where the robot was shot: its estimate of the target position."""
        if self.shot_step is None:
            return None
        x, y = self.swarm.estimate[self.index]
        return complex(x, y)

    @property
    def traits_at_shot(self) -> np.ndarray | None:
        """The traits logged with the shot (after that step's adaptation, before the bump)."""
        row = self.swarm.shot_traits[self.index]
        return None if math.isnan(row[0]) else row.copy()

    @property
    def capped(self) -> bool:
        """Still out when the step cap ended the mission (sent home unrecorded)."""
        return bool(self.swarm.log[self.index, L_CAPPED])

    @capped.setter
    def capped(self, value: bool) -> None:
        self.swarm.log[self.index, L_CAPPED] = int(bool(value))

    # last_action / last_utility: PersonalityAgent.__init__ sets them to None before the
    # robot has a swarm row; until its first step the row says the same (no action, NaN).
    @property
    def last_action(self) -> int | None:
        action = int(self.swarm.action[self.index]) if "swarm" in self.__dict__ else NO_ACTION
        return None if action == NO_ACTION else action

    @last_action.setter
    def last_action(self, value: int | None) -> None:
        if "swarm" in self.__dict__:
            self.swarm.action[self.index] = NO_ACTION if value is None else value

    @property
    def last_utility(self) -> float | None:
        u = float(self.swarm.utility[self.index]) if "swarm" in self.__dict__ else math.nan
        return None if math.isnan(u) else u

    @last_utility.setter
    def last_utility(self, value: float | None) -> None:
        if "swarm" in self.__dict__:
            self.swarm.utility[self.index] = math.nan if value is None else value

    # ---- events ------------------------------------------------------------------------
    def launch(self) -> None:
        """Leave the base (an event: robot i leaves after step i - 1, moves in step i)."""
        if self.state is not RobotState.WAITING:
            return
        m = self.model
        m._n_launched += 1
        self.state = RobotState.ACTIVE
        self.swarm.log[self.index, L_LAUNCH] = m.steps + 1
        self.swarm.mask[self.index] = 1.0
        if m.reading.return_path == "retrace":  # the track starts at the base
            self.swarm.reserve_track(1)
            self.swarm.track[self.index, 0] = self.swarm.positions[self.index]
            self.swarm.track_len[self.index] = 1

    def shot_down(self) -> None:
        """Shot in this step (the kernel left the estimate): log it after the adaptation."""
        m = self.model
        self.swarm.log[self.index, L_SHOT] = m.steps
        m.schedule_event(self.record_shot, at=m.time, priority=Priority.LOW)

    def record_shot(self) -> None:
        """After the step's trait adaptation: log the shot and its traits, then the fear bump."""
        m = self.model
        self.swarm.shot_traits[self.index] = self.traits
        active = np.count_nonzero(self.swarm.active)
        m._log_shots(np.array([[self.index, m.steps, active]]))
        if not self.courageous:
            bump_fear(self.swarm.table, self.index, m.reading.fear_bump, m.reading.renormalise)

    def arrived_home(self) -> None:
        """Back at the base (the kernel's straight leg or the end of the retraced track)."""
        self.swarm.log[self.index, L_HOME] = self.model.steps
        self.model.robot_home(self)


#: RobotState by the swarm's state code (models.tracking.kernel.WAITING ...).
STATES = tuple(RobotState(name) for name in STATE_NAMES)
