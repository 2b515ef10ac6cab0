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
from abm.traits import normalize_traits

if TYPE_CHECKING:
    from models.tracking.model import TargetTrackingModel

TRAIT_NAMES = ("courage", "fear", "cooperation")
UPHILL, DOWNHILL = 1, 2


class RobotState(StrEnum):
    """Where a robot is in its mission."""

    WAITING = "waiting"  # at the base, not launched yet
    ACTIVE = "active"  # looking for the target
    RETURNING = "returning"  # shot, heading home with its estimate
    HOME = "home"  # back at the base (or stopped by the step cap)


class Robot(ContinuousSpaceAgent, PersonalityAgent):
    """One robot: a point in the plane with traits [courage, fear, cooperation].

    Positions live in the space's ``agent_positions`` array and traits in the model's
    ``(N, 3)`` array (``traits`` is a row view); the robot's step is plain per-robot
    logic, and the O(N) neighbour sums are one vectorised call on the model.
    """

    def __init__(
        self,
        space: ContinuousSpace,
        model: TargetTrackingModel,
        traits: np.ndarray,
        *,
        courageous: bool = False,
    ) -> None:
        # PersonalityAgent.__init__ reaches mesa.Agent through the MRO; then join the space
        # as ContinuousSpaceAgent.__init__ does (it would pass no traits up the chain).
        PersonalityAgent.__init__(self, model, traits, trait_names=TRAIT_NAMES)
        self.space = space
        self.index = space._add_agent(self)
        #: Fixed at [1, 0, 0] and never adapting (the "courageous" robots of Figures 6-8).
        self.courageous = courageous
        self.state = RobotState.WAITING
        self.launch_step: int | None = None
        self.home_step: int | None = None
        #: Largest target field value sensed so far (F_max of eq. 41).
        self.f_max = 0.0
        self.p_uphill = math.nan
        self.p_high_risk = math.nan
        #: Where the robot was shot: its estimate of the target position.
        self.estimate: complex | None = None
        self.shot_step: int | None = None
        self.traits_at_shot: np.ndarray | None = None
        self.capped = False
        self._track: list[complex] = []

    # ---- readable views -------------------------------------------------------------
    @property
    def courage(self) -> float:
        return float(self.traits[0])

    @property
    def fear(self) -> float:
        return float(self.traits[1])

    @property
    def cooperation(self) -> float:
        return float(self.traits[2])

    @property
    def z(self) -> complex:
        """The position as a complex number x + iy."""
        return complex(self.model._z[self.index])

    @property
    def x(self) -> float:
        return float(self.model._z[self.index].real)

    @property
    def y(self) -> float:
        return float(self.model._z[self.index].imag)

    @property
    def state_name(self) -> str:
        return str(self.state)

    # ---- events ------------------------------------------------------------------------
    def launch(self) -> None:
        """Leave the base (an event: robot i leaves after step i - 1, moves in step i)."""
        if self.state is not RobotState.WAITING:
            return
        m = self.model
        m._n_launched += 1
        m._active[self.index] = True
        self.state = RobotState.ACTIVE
        self.launch_step = m.steps + 1
        m._mask[self.index] = 1.0
        if m.reading.return_path == "retrace":
            self._track = [self.z]

    def record_shot(self) -> None:
        """After the step's trait adaptation: log the shot and its traits, then the fear bump."""
        m = self.model
        self.traits_at_shot = self.traits.copy()
        m.shots.append(
            {
                "robot": self.unique_id,
                "step": self.shot_step,
                "x": self.estimate.real,
                "y": self.estimate.imag,
                "error": abs(self.estimate - m.target),
                **self.trait_dict(),
                "robots_active": int(m._active.sum()),
            }
        )
        if not self.courageous:
            bumped = self.traits.copy()
            bumped[1] += self.model.reading.fear_bump
            self.set_traits(normalize_traits(bumped))  # eq. (4)

    # ---- the step --------------------------------------------------------------------
    def step(self) -> None:
        if self.state is RobotState.ACTIVE:
            self.explore()
        elif self.state is RobotState.RETURNING:
            self.head_home()

    def explore(self) -> None:
        """One pass of Algorithm 4, steps 6-15, for this robot."""
        m = self.model
        rd = m.reading
        i = self.index
        z = complex(m._z[i])
        g1, g2, g3 = self.traits.tolist()
        draw_action, draw_shot = m._draws[i]

        # Steps 6-7: the target's gradient and the sum of the others' (eq. 37-38).
        t_val, g_t = m.target_field(z)
        self.f_max = max(self.f_max, t_val)
        m._mask[i] = 0.0  # a robot is not its own neighbour
        g_r, delta, w = m.neighbour_gradient(z)

        # Step 11 (needed by step 9): uphill and downhill unit vectors (eq. 39-40).
        v = g_t + g_r
        norm_v = abs(v)
        u = v / norm_v if norm_v > m._floor_r else 0j

        # Step 8: probability of the high-risk state (eq. 41-42), truncated to [0, 1].
        ratio = abs(g_t - g_r) / self.f_max if self.f_max > 0 else 0.0
        p1 = min(max(ratio - g1 + g2 + g3, 0.0), 1.0)

        # Step 9: rewards of each trait for each action.
        e1 = _project(g_t, u, rd.reward_scale, m._floor_t)
        e2 = _project(g_r, u, rd.reward_scale, m._floor_r)
        e3_up, e3_down = m.cooperation_rewards(delta, w, u)

        # Step 10: utilities, eq. (35) with Table 5; eq. (3) inside.
        (a11, a12), (a21, a22) = m.payoffs
        j_up = g1 * e1 + g2 * e2 + g3 * e3_up
        j_down = -g1 * e1 - g2 * e2 + g3 * e3_down
        u_up = (a11 * p1 + a12 * (1.0 - p1)) * j_up
        u_down = (a21 * p1 + a22 * (1.0 - p1)) * j_down

        # Step 11: P(uphill) by eq. (43) (the logistic form of abm.choice), then draw.
        p_up = 0.5 * (1.0 + math.tanh(0.5 * (u_up - u_down)))
        uphill = draw_action < p_up
        self.p_high_risk, self.p_uphill = p1, p_up
        self.last_action = UPHILL if uphill else DOWNHILL
        self.last_utility = u_up if uphill else u_down
        m._rewards[i] = (e1, e2, e3_up) if uphill else (-e1, -e2, e3_down)
        m._acted[i] = True

        # Steps 14-15: the enemy shoots (eq. 46-47 as read), before or after the move.
        if not rd.shot_after_move and draw_shot < m.shot_probability(self, z, g_t, g_r):
            self.shot_down(z)
            return
        z_new = z + u * rd.speed if uphill else z - u * rd.speed  # speed 1 unit per step
        m.place(i, z_new)
        if self._track:
            self._track.append(z_new)
        if rd.shot_after_move and draw_shot < m.shot_probability(self, z_new):
            self.shot_down(z_new)
            return
        m._mask[i] = 1.0  # traits adapt after all robots moved (model._adapt_traits)

    def shot_down(self, where: complex) -> None:
        """Record the estimate and head home; traits are kept after this step's adaptation."""
        m = self.model
        self.state = RobotState.RETURNING
        self.estimate = where
        self.shot_step = m.steps
        m._mask[self.index] = 0.0
        m._active[self.index] = False
        m.schedule_event(self.record_shot, at=m.time, priority=Priority.LOW)

    def head_home(self) -> None:
        """Return to the base at speed 1 (a straight line, or back along the track)."""
        m = self.model
        i = self.index
        if self._track:  # retrace: step back to the previous point of the track
            self._track.pop()
            z_new = self._track[-1] if self._track else m.base
        else:
            z = complex(m._z[i])
            d = m.base - z
            dist = abs(d)
            speed = m.reading.speed
            z_new = m.base if dist <= speed else z + d * (speed / dist)
        m.place(i, z_new)
        if z_new == m.base:
            self._track = []
            self.state = RobotState.HOME
            self.home_step = m.steps
            m.robot_home(self)


def _project(g: complex, u: complex, scale: str, floor: float) -> float:
    """g . u, as a direction cosine (g / |g|) . u or raw; 0 when |g| <= floor."""
    dot = g.real * u.real + g.imag * u.imag
    if scale == "raw":
        return dot
    n = abs(g)
    return dot / n if n > floor else 0.0
