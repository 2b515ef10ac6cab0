"""Scenario 3: robots with courage, fear and cooperation locate a target (sec. 4.5, Algorithm 4).

The target irradiates a Gaussian field, each robot a small one; robots leave the base one
per step, move one unit up or down the combined gradient, and go home when shot.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields, replace
from functools import partial
from typing import Any

import mesa
import numpy as np
import pandas as pd
from mesa.experimental.continuous_space import ContinuousSpace
from mesa.time import Priority

from abm.fields import max_gradient_norm, robot_amplitude, target_amplitude
from abm.model import ScenarioModel
from abm.swarm import cohesion
from abm.traits import (
    DENOMINATOR_TOL,
    adapt_traits,
    delta_over_reward_step,
    normalize_traits,
    relative_reward_step,
)
from abm.validation import check_bool, check_choice, check_int, check_number
from models.tracking.agents import TRAIT_NAMES, Robot, RobotState

#: shot_model -> (factor f, weight c of the neighbours' gradient sum in eq. 46-47).
SHOT_MODELS: dict[str, tuple[float, float]] = {
    "eq46": (0.01, 1.0),  # eq. (46)
    "eq47": (0.1, 10.0),  # eq. (47)
    "eq47-10pct": (0.01, 10.0),  # "10% of the value in (47)", Figures 6-8
}

#: Table 5: rows are actions (uphill, downhill), columns states (high risk, low risk).
TABLE5 = ((-1.0, 5.0), (4.0, -2.0))


@dataclass(frozen=True)
class Reading:
    """Every choice where the paper leaves a gap (see docs/paper-notes.md, Scenario 3)."""

    #: Whose fields a robot sums: "active" (out and not shot) or "unshot" (also those
    #: still waiting at the base, the literal "j in Robots" of Algorithm 4).
    neighbours: str = "active"
    #: "direction-cosine": E1, E2 use unit gradients and E3 is divided by the largest
    #: single-robot gradient; "raw": the paper's unscaled dot products.
    reward_scale: str = "direction-cosine"
    #: "delta-reward": Delta E_i / sum Delta E_j (eq. 26); "reward": / sum E_j (eq. 45).
    trait_denominator: str = "delta-reward"
    #: A gradient (or sum of gradients) weaker than this fraction of one source's peak
    #: gradient counts as none: its direction cosine is 0 and a robot with a weaker
    #: combined gradient does not move. Without it, rounding noise in exactly cancelling
    #: sums (robots symmetric about one another) would pick a random direction.
    gradient_floor: float = 1e-9
    #: Below this |denominator| the trait step is zero.
    trait_tol: float = DENOMINATOR_TOL
    #: Each component of Delta gamma clipped to [-clip, clip] (None: no clipping).
    trait_clip: float | None = 1.0
    #: No trait update on a robot's first step (it has no previous reward).
    skip_first_update: bool = True
    #: "field": P(shot) = f T(p) / K; "gradient": f |grad T - c sum grad R| / F_max (eq. 46-47).
    shot_form: str = "field"
    #: Shoot at the position after the move (else before it, where the gradients were taken).
    shot_after_move: bool = True
    #: Home "straight" at speed 1, or "retrace" the outward track.
    return_path: str = "straight"
    #: Added to fear when shot, before renormalising.
    fear_bump: float = 0.2
    #: Standard deviation of a robot's field (Algorithm 4, step 2).
    robot_sigma: float = 4.0
    #: Distance moved per step (|v| = 1 unit/s).
    speed: float = 1.0
    #: Which robots are the fixed courageous ones: "random" ids or the "first" to leave.
    courageous_pick: str = "random"

    def __post_init__(self) -> None:
        check_choice("reading.neighbours", self.neighbours, ("active", "unshot"))
        check_choice("reading.reward_scale", self.reward_scale, ("direction-cosine", "raw"))
        check_choice(
            "reading.trait_denominator", self.trait_denominator, ("delta-reward", "reward")
        )
        check_number("reading.gradient_floor", self.gradient_floor, low=0)
        check_number("reading.trait_tol", self.trait_tol, low=0)
        if self.trait_clip is not None:
            check_number("reading.trait_clip", self.trait_clip, low=0, low_inclusive=False)
        check_bool("reading.skip_first_update", self.skip_first_update)
        check_choice("reading.shot_form", self.shot_form, ("field", "gradient"))
        check_bool("reading.shot_after_move", self.shot_after_move)
        check_choice("reading.return_path", self.return_path, ("straight", "retrace"))
        check_number("reading.fear_bump", self.fear_bump, low=0)
        check_number("reading.robot_sigma", self.robot_sigma, low=0, low_inclusive=False)
        check_number("reading.speed", self.speed, low=0, low_inclusive=False)
        check_choice("reading.courageous_pick", self.courageous_pick, ("random", "first"))


READINGS: dict[str, Reading] = {
    "calibrated": Reading(),
    "literal": Reading(
        neighbours="unshot",
        reward_scale="raw",
        trait_denominator="reward",
        trait_clip=None,
        shot_form="gradient",
        shot_after_move=False,
        return_path="retrace",
    ),
}


def reading_from(spec: Mapping[str, Any]) -> Reading:
    """A Reading from a plain dict (what a sweep or the command line can hold): the fields
    given, on top of the preset named by ``"preset"`` (default "calibrated")."""
    spec = dict(spec)
    preset = spec.pop("preset", "calibrated")
    base = READINGS[check_choice("reading preset", preset, READINGS)]
    known = {f.name for f in fields(Reading)}
    unknown = sorted(set(spec) - known)
    if unknown:
        raise ValueError(
            f"reading has no field(s) {unknown}; accepted: preset, {', '.join(sorted(known))}"
        )
    return replace(base, **spec)


def _check_range(name: str, value: Any, *, positive: bool) -> tuple[float, float]:
    try:
        lo, hi = value
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (low, high); got {value!r}") from None
    lo = check_number(f"{name}[0]", lo, low=0, low_inclusive=not positive)
    hi = check_number(f"{name}[1]", hi, low=lo)
    return lo, hi


class TargetTrackingModel(ScenarioModel):
    """Algorithm 4: a swarm locating a target, robots updating in turn.

    Parameters:
        n_robots: robots in the swarm (all start at the base, one leaves per step).
        n_courageous: of those, robots fixed at traits [1, 0, 0] that never adapt.
        eta: learning rate of the traits (eq. 44).
        shot_model: "eq46", "eq47" or "eq47-10pct" (Figures 6-8): the enemy's accuracy.
        shot_factor: the factor f of eq. (46)-(47) (0.01, 0.1, 0.01), set directly; None
            takes the shot model's.
        target_distance: (low, high) of the uniform distance of the target from the base.
        target_sigma: (low, high) of the uniform standard deviation of the target's field.
        max_steps: cap; robots still out then go home without an estimate.
        reading: "calibrated", "literal", a :class:`Reading`, or a dict of Reading fields
            on top of a preset (``{"preset": "literal", "robot_sigma": 3.0}``).
        collect_every: DataCollector period in steps (0: only at the start and the end).
        rng: seed (or Generator) of all randomness.
    """

    default_max_steps = 1000

    def __init__(
        self,
        n_robots: int = 20,
        n_courageous: int = 0,
        eta: float = 0.01,
        shot_model: str = "eq46",
        shot_factor: float | None = None,
        target_distance: tuple[float, float] = (10.0, 40.0),
        target_sigma: tuple[float, float] = (15.0, 25.0),
        max_steps: int = 1000,
        reading: str | Reading = "calibrated",
        collect_every: int = 1,
        rng: Any = None,
    ) -> None:
        super().__init__(rng=rng)
        self.n_robots = n = check_int("n_robots", n_robots, low=1)
        self.n_courageous = check_int("n_courageous", n_courageous, low=0, high=n)
        self.eta = check_number("eta", eta, low=0, high=1, low_inclusive=False)
        self.shot_model = check_choice("shot_model", shot_model, SHOT_MODELS)
        self.shot_factor, self.shot_neighbour_weight = SHOT_MODELS[shot_model]
        if shot_factor is not None:  # the f of eq. (46)-(47), in place of the shot model's
            self.shot_factor = check_number("shot_factor", shot_factor, low=0, high=1)
        d_lo, d_hi = _check_range("target_distance", target_distance, positive=False)
        s_lo, s_hi = _check_range("target_sigma", target_sigma, positive=True)
        self.max_steps = check_int("max_steps", max_steps, low=1)
        if isinstance(reading, str):
            reading = READINGS[check_choice("reading", reading, READINGS)]
        elif isinstance(reading, Mapping):
            reading = reading_from(reading)
        elif not isinstance(reading, Reading):
            raise ValueError(
                f"reading must be one of {sorted(READINGS)} or a Reading; got {reading!r}"
            )
        self.reading = rd = reading
        self.collect_every = check_int("collect_every", collect_every, low=0)
        self.default_max_steps = self.max_steps
        self.payoffs = TABLE5

        # Algorithm 4, step 1: base, target, traits (in this order of random draws).
        self.base = 0j
        distance = float(self.rng.uniform(d_lo, d_hi))
        angle = float(self.rng.uniform(0.0, 2.0 * math.pi))
        self.target_sigma = float(self.rng.uniform(s_lo, s_hi))
        self.target = complex(distance * math.cos(angle), distance * math.sin(angle))
        self.target_K = target_amplitude(self.target_sigma)
        initial = normalize_traits(self.rng.random((n, 3)))
        if rd.courageous_pick == "random":
            brave = set(self.rng.choice(n, self.n_courageous, replace=False).tolist())
        else:
            brave = set(range(self.n_courageous))
        initial[sorted(brave)] = (1.0, 0.0, 0.0)

        # Field constants (eq. 37-38).
        self._kt = 1.0 / (2.0 * self.target_sigma**2)
        s_r = rd.robot_sigma
        self._kr = 1.0 / (2.0 * s_r**2)
        self._neg_kr = -self._kr
        self._two_kr = 2.0 * self._kr
        amp = robot_amplitude(s_r)
        self._c_grad = amp / s_r**2
        g_peak = max_gradient_norm(amp, s_r)
        self._e3_scale = 1.0 / g_peak if rd.reward_scale != "raw" else 1.0
        self._floor_r = rd.gradient_floor * g_peak
        self._floor_t = rd.gradient_floor * max_gradient_norm(self.target_K, self.target_sigma)

        # An open plane: no robot can get further than max_steps * speed from the base.
        bound = self.max_steps * rd.speed + 1.0
        self.space = ContinuousSpace(
            [[-bound, bound], [-bound, bound]], torus=False, random=self.random, n_agents=n
        )
        self.traits = np.empty((n, 3))
        self.robots: list[Robot] = [
            Robot(self.space, self, initial[i], courageous=i in brave) for i in range(n)
        ]
        for robot in self.robots:
            robot.bind_traits(self.traits[robot.index])
        #: Positions as complex numbers: a view of the space's (n, 2) position array.
        self._z = self.space.agent_positions.view(np.complex128)[:, 0]
        self._z[:] = self.base
        self._xs = np.full(n, self.base.real)
        self._ys = np.full(n, self.base.imag)

        # Swarm-wide arrays seen whole by numpy.
        self._mask = np.full(n, 1.0 if rd.neighbours == "unshot" else 0.0)
        self._active = np.zeros(n, dtype=bool)
        self._adaptive = np.array([not r.courageous for r in self.robots])
        self._rewards = np.zeros((n, 3))
        self._prev_rewards = np.zeros((n, 3))
        self._has_prev = np.zeros(n, dtype=bool)
        self._acted = np.zeros(n, dtype=bool)
        self._draws: list[list[float]] = []

        self.shots: list[dict[str, Any]] = []
        self.courage_by_robots_left: dict[int, float] = {}
        self.total_time: int | None = None
        self._n_launched = 0
        self._n_home = 0
        self._cohesion_log: list[dict[str, float]] = []
        self._obs: dict[str, float] = {}

        # Events: robot i (0-based) leaves after step i, so it first moves in step i + 1.
        for robot in self.robots[: self.max_steps]:
            self.schedule_event(robot.launch, at=robot.index, priority=Priority.LOW)
        self._cap_event = self.schedule_event(
            self.end_mission, at=self.max_steps, priority=Priority.LOW
        )

        self.datacollector = mesa.DataCollector(
            model_reporters={k: partial(_observed, k) for k in MODEL_REPORTERS},
            agent_reporters={
                "courage": "courage",
                "fear": "fear",
                "cooperation": "cooperation",
                "state": "state_name",
                "x": "x",
                "y": "y",
                "utility": "last_utility",
                "action": "last_action",
            },
        )
        self.running = True
        self._collect()

    # ---- events --------------------------------------------------------------------
    def robot_home(self, robot: Robot) -> None:
        """A robot reached the base; when all are home the mission ends."""
        self._n_home += 1
        if self._n_home == self.n_robots:
            self.schedule_event(self.end_mission, at=self.time, priority=Priority.LOW)

    def end_mission(self) -> None:
        """All robots home, or the step cap: robots still out go home unrecorded."""
        if not self.running:
            return
        self.running = False
        self.total_time = self.steps
        self._cap_event.cancel()
        for robot in self.robots:
            if robot.state is RobotState.ACTIVE:
                robot.capped = True
                robot.state = RobotState.HOME
                self._active[robot.index] = False

    # ---- the step --------------------------------------------------------------------
    def step(self) -> None:
        """Every robot in turn (Algorithm 4, steps 5-16), then the traits adapt."""
        self._draws = self.rng.random((self.n_robots, 2)).tolist()
        self._acted[:] = False
        # contiguous copies of the position columns for the O(N) sums, kept in step by
        # place(); refreshed here so that positions set between steps are seen
        pos = self.space.agent_positions
        np.copyto(self._xs, pos[:, 0])
        np.copyto(self._ys, pos[:, 1])
        for robot in self.robots:
            robot.step()
        self._adapt_traits()
        self._note_robots_left()
        if self.collect_every and self.steps % self.collect_every == 0:
            self.schedule_event(self._collect, at=self.time, priority=Priority.LOW)
        elif not self.running or self._n_home == self.n_robots or self.steps >= self.max_steps:
            self.schedule_event(self._collect, at=self.time, priority=Priority.LOW)

    def _adapt_traits(self) -> None:
        """Steps 12-13 for every robot that moved (eq. 26 or 45, then eq. 44).

        A robot's traits are read by no one but itself, so adapting them all after the
        sequential moves gives exactly what adapting each in its own turn gives.
        """
        rd = self.reading
        acted = self._acted
        update = acted & self._adaptive
        if rd.skip_first_update:
            update &= self._has_prev
        if update.any():
            reward = self._rewards[update]
            delta = reward - self._prev_rewards[update]
            if rd.trait_denominator == "delta-reward":
                step = relative_reward_step(delta, tol=rd.trait_tol, clip=rd.trait_clip)
            else:
                step = delta_over_reward_step(delta, reward, tol=rd.trait_tol, clip=rd.trait_clip)
            self.traits[update] = adapt_traits(self.traits[update], step, self.eta)
        self._prev_rewards[acted] = self._rewards[acted]
        self._has_prev |= acted

    def _note_robots_left(self) -> None:
        if self._n_launched < self.n_robots:
            return
        left = int(self._active.sum())
        if left and left not in self.courage_by_robots_left:
            self.courage_by_robots_left[left] = float(self.traits[self._active, 0].mean())

    def place(self, index: int, z: complex) -> None:
        """Move robot ``index`` to ``z`` (the space's array and the contiguous copies)."""
        self._z[index] = z
        self._xs[index] = z.real
        self._ys[index] = z.imag

    # ---- the fields, vectorised over the swarm -----------------------------------------
    def target_field(self, z: complex) -> tuple[float, complex]:
        """T and grad T at z (eq. 37)."""
        d = self.target - z
        t = self.target_K * math.exp(-(d.real * d.real + d.imag * d.imag) * self._kt)
        return t, d * (t * 2.0 * self._kt)

    def neighbour_gradient(
        self, z: complex
    ) -> tuple[complex, tuple[np.ndarray, np.ndarray], np.ndarray]:
        """sum_j grad R_j(z) over the current neighbours (eq. 38), one O(N) pass.

        Returns the sum and the arrays reused by :meth:`cooperation_rewards`: the offsets
        (x_j - x, y_j - y) and the masked weights e^{-|p_j - p|^2 / 2 sigma^2}. Real
        arithmetic on contiguous copies of the position columns, in place where it can be.
        """
        dx = self._xs - z.real
        dy = self._ys - z.imag
        w = dx * dx
        w += dy * dy
        w *= self._neg_kr
        np.exp(w, out=w)
        w *= self._mask
        g = complex(float(w @ dx), float(w @ dy)) * self._c_grad
        return g, (dx, dy), w

    def cooperation_rewards(
        self, delta: tuple[np.ndarray, np.ndarray], w: np.ndarray, u: complex
    ) -> tuple[float, float]:
        """E3 for uphill and downhill: (sum_j grad R_j at p +- u) . (+-u), scaled.

        Uses |p_j - p -+ u|^2 = |p_j - p|^2 -+ 2 s_j + |u|^2 with s_j = (p_j - p) . u, so
        the weights at both future points are w e^{+-2 k s_j} e^{-k |u|^2}: one
        exponential of the swarm for both, the last factor a scalar.
        """
        if u == 0:
            return 0.0, 0.0
        dx, dy = delta
        k2 = self._two_kr
        b = dx * (k2 * u.real)  # b_j = 2 k s_j, s_j = (p_j - p) . u
        b += dy * (k2 * u.imag)
        e = np.exp(b)
        uu = u.real * u.real + u.imag * u.imag
        q = k2 * uu
        # up: sum_j w_j e^{b_j} (s_j - |u|^2); down: -sum_j w_j e^{-b_j} (s_j + |u|^2)
        c = self._c_grad * self._e3_scale * math.exp(-self._kr * uu) / k2
        up = float((w * e) @ (b - q)) * c
        down = -float((w / e) @ (b + q)) * c
        return up, down

    def shot_probability(
        self, robot: Robot, z: complex, g_t: complex | None = None, g_r: complex | None = None
    ) -> float:
        """P(shot) at z: f T(z)/K ("field"), or eq. (46)-(47) ("gradient")."""
        if self.reading.shot_form == "field":
            d = self.target - z
            return self.shot_factor * math.exp(-(d.real * d.real + d.imag * d.imag) * self._kt)
        if g_t is None:
            t, g_t = self.target_field(z)
            robot.f_max = max(robot.f_max, t)
            g_r = self.neighbour_gradient(z)[0]
        if robot.f_max <= 0:
            return 0.0
        return self.shot_factor * abs(g_t - self.shot_neighbour_weight * g_r) / robot.f_max

    # ---- observation -----------------------------------------------------------------
    def _collect(self) -> None:
        active = self._active
        pos = self.space.agent_positions[active]
        obs = {
            "n_waiting": float(sum(r.state is RobotState.WAITING for r in self.robots)),
            "n_active": float(active.sum()),
            "n_returning": float(sum(r.state is RobotState.RETURNING for r in self.robots)),
            "n_home": float(self._n_home),
        }
        for k, name in enumerate(TRAIT_NAMES):
            obs[name] = float(self.traits[active, k].mean()) if active.any() else math.nan
        coh = cohesion(pos, 2.0 * self.reading.robot_sigma)
        obs.update(coh)
        if len(pos) >= 2:
            self._cohesion_log.append(coh)
        self._obs = obs
        self.datacollector.collect(self)

    def mission_metrics(self) -> dict[str, Any]:
        """The end-of-mission results (Tables 6-7, cohesion, counts), one flat dict."""
        errors = [abs(s["x"] + 1j * s["y"] - self.target) for s in self.shots]
        launched = [r for r in self.robots if r.launch_step is not None]
        rows = np.array(
            [r.traits_at_shot if r.traits_at_shot is not None else r.traits for r in launched]
        ).reshape(-1, 3)
        out: dict[str, Any] = {
            "best_location_error": min(errors) if errors else math.nan,
            "mean_location_error": float(np.mean(errors)) if errors else math.nan,
            "total_time": self.total_time if self.total_time is not None else self.steps,
        }
        for k, name in enumerate(TRAIT_NAMES):
            col = rows[:, k]
            out[f"{name}_mean"] = float(col.mean()) if len(col) else math.nan
            out[f"{name}_std"] = float(col.std()) if len(col) else math.nan
        for key in ("n_clusters", "largest_cluster_fraction", "nn_distance", "spread"):
            vals = [c[key] for c in self._cohesion_log]
            out[f"{key}_mean"] = float(np.mean(vals)) if vals else math.nan
        out["n_shot"] = len(self.shots)
        out["n_capped"] = sum(r.capped for r in self.robots)
        out["n_never_launched"] = self.n_robots - len(launched)
        for left in (1, 2, 10):
            out[f"courage_left_{left}"] = self.courage_by_robots_left.get(left, math.nan)
        out["target_distance"] = abs(self.target - self.base)
        out["target_sigma"] = self.target_sigma
        return out

    def metrics(self) -> dict[str, Any]:
        return self.mission_metrics()

    def snapshot(self) -> pd.DataFrame:
        """One row per robot now: id, position, state, traits, flags (Figure 5-8 data)."""
        return pd.DataFrame(
            [
                {
                    "robot": r.unique_id,
                    "x": r.x,
                    "y": r.y,
                    "state": str(r.state),
                    **r.trait_dict(),
                    "courageous": r.courageous,
                    "capped": r.capped,
                }
                for r in self.robots
            ]
        )

    def robot_history(self, robot: int) -> pd.DataFrame:
        """One robot's collected rows (traits, state, position, utility) by step (Figure 4)."""
        df = self.datacollector.get_agent_vars_dataframe()
        return df.xs(robot, level="AgentID")

    def reading_dict(self) -> dict[str, Any]:
        """The reading in use as a plain dict."""
        return asdict(self.reading)


MODEL_REPORTERS = (
    "n_waiting",
    "n_active",
    "n_returning",
    "n_home",
    *TRAIT_NAMES,
    "n_clusters",
    "largest_cluster_fraction",
    "nn_distance",
    "spread",
)


def _observed(key: str, model: TargetTrackingModel) -> float:
    """Model reporter: one value of the model's last observation."""
    return model._obs[key]
