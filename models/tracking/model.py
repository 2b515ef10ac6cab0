"""Scenario 3: robots with courage, fear and cooperation locate a target (sec. 4.5, Algorithm 4).

The target irradiates a Gaussian field, each robot a small one; robots leave the base one
per step, move one unit up or down the combined gradient, and go home when shot.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

import numpy as np
import pandas as pd
from mesa.experimental.continuous_space import ContinuousSpace
from mesa.time import Priority

from abm.bitgen import next_double_address
from abm.collect import ArrayCollector
from abm.errors import UsageError
from abm.fields import max_gradient_norm, robot_amplitude, target_amplitude
from abm.laws import RelativeRewardLaw, RewardNormalisedLaw
from abm.mesa_compat import (
    BeforeEventLoop,
    count_events,
    count_generators,
    mesa_step,
    pause_steps,
    resume_steps,
    steps_active,
    user_step,
)
from abm.model import ScenarioModel
from abm.scenarios import register_dataclass
from abm.swarm import COHESION_MEASURES
from abm.traits import DENOMINATOR_TOL
from abm.validation import (
    CheckedSets,
    check_bool,
    check_choice,
    check_int,
    check_number,
    frozen_key,
)
from models.tracking import kernel as K
from models.tracking.agents import TRAIT_NAMES, Robot, RobotState
from models.tracking.kernel import Swarm

#: shot_model -> (factor f, weight c of the neighbours' gradient sum in eq. 46-47).
SHOT_MODELS: dict[str, tuple[float, float]] = {
    "eq46": (0.01, 1.0),  # eq. (46)
    "eq47": (0.1, 10.0),  # eq. (47)
    "eq47-10pct": (0.01, 10.0),  # "10% of the value in (47)", Figures 6-8
}

#: Table 5: rows are actions (uphill, downhill), columns states (high risk, low risk).
TABLE5 = ((-1.0, 5.0), (4.0, -2.0))


@register_dataclass  # a sweep over readings can be read back from its folder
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
    #: Neighbour shielding: P(shot) divided by 1 + shielding * n_near, n_near the other
    #: active robots within 2 robot_sigma of the shot point (0: none, the paper's text).
    shielding: float = 0.0
    #: P(high risk) from "gradient": |grad T - sum grad R_j| / F_max (eq. 41, Algorithm 4
    #: step 8), or "field": the field ratio T / F_max (eq. 33); minus the traits either way.
    p_high_form: str = "gradient"
    #: The sign of the robots' term: "as-written" (+ in the direction, eq. 39; - in the
    #: risk, eq. 41), "plus" (+ in both) or "minus" (- in both: the swarm repels).
    robot_sign: str = "as-written"
    #: F_max ("the maximum field found so far", eq. 41) of the "target" field alone, or of
    #: the "total" field the robot senses, T plus the other robots' sum_j R_j.
    f_max_field: str = "target"
    #: "sequential": robots in turn, each seeing the others' positions already moved this
    #: step (Algorithm 4's "for i in Robots"); "synchronous": all on the step's start.
    robot_updates: str = "sequential"
    #: E3 = sum_j grad R_j at the new point p +- u: "dot" with the direction moved, its
    #: "norm", or the "field" sum_j R_j there (scaled by A_R with "direction-cosine").
    e3_form: str = "dot"
    #: eq. (35): U = expected payoff x J ("product", as written) or payoff + J ("additive").
    utility_form: str = "product"
    #: Clip at 0 and renormalise the traits after step 13 and the fear bump (eq. 4); off:
    #: eq. (44) alone, the traits' sum drifts.
    renormalise: bool = True
    #: The shielding radius in robot_sigma: the neighbours within shield_radius x
    #: robot_sigma of the shot point count as n_near (only with shielding > 0).
    shield_radius: float = 2.0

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
        check_number("reading.robot_sigma", self.robot_sigma, low=1e-3, high=1e6)
        check_number("reading.speed", self.speed, low=1e-3, high=1e6)
        check_choice("reading.courageous_pick", self.courageous_pick, ("random", "first"))
        check_number("reading.shielding", self.shielding, low=0, high=1e6)
        check_choice("reading.p_high_form", self.p_high_form, ("gradient", "field"))
        check_choice("reading.robot_sign", self.robot_sign, ROBOT_SIGNS)
        check_choice("reading.f_max_field", self.f_max_field, ("target", "total"))
        check_choice("reading.robot_updates", self.robot_updates, ("sequential", "synchronous"))
        check_choice("reading.e3_form", self.e3_form, E3_FORMS)
        check_choice("reading.utility_form", self.utility_form, ("product", "additive"))
        check_bool("reading.renormalise", self.renormalise)
        check_number("reading.shield_radius", self.shield_radius, low=0, high=1e6)


#: Reading.e3_form -> the kernel's code for it
E3_FORMS = {"dot": K.E3_DOT, "norm": K.E3_NORM, "field": K.E3_FIELD}
#: Reading.robot_sign -> the sign of sum grad R_j in the direction (eq. 39) and the risk (eq. 41)
ROBOT_SIGNS = {"as-written": (1.0, 1.0), "plus": (1.0, -1.0), "minus": (-1.0, 1.0)}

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


#: Largest swarm the model accepts: the kernel's tables take ~200 bytes per robot, but a
#: step is O(N^2) (10,000 robots: ~0.3 s per step) and a collected step O(N^2) too.
MAX_ROBOTS = 10_000
#: Longest mission (steps of one second), also the longest collection period.
MAX_SECONDS = 10**7
#: Accepted range of every length scale (sigmas, distances, speed), so that no field
#: constant overflows or vanishes: 1 / (2 sigma^2) and A / sigma^2 stay finite and non-zero.
MIN_LENGTH, MAX_LENGTH = 1e-3, 1e6


def reading_from(spec: Mapping[str, Any]) -> Reading:
    """A Reading from a plain dict (what a sweep or the command line can hold): the fields
    given, on top of the preset named by ``"preset"`` (default "calibrated")."""
    spec = dict(spec)
    preset = spec.pop("preset", "calibrated")
    base = READINGS[check_choice("reading preset", preset, READINGS)]
    known = {f.name for f in fields(Reading)}
    unknown = sorted(set(spec) - known)
    if unknown:
        raise UsageError(
            f"reading has no field(s) {unknown}; accepted: preset, {', '.join(sorted(known))}"
        )
    return replace(base, **spec)


def trait_law(reading: Reading, eta: float) -> RelativeRewardLaw | RewardNormalisedLaw:
    """The reading's adaptation law: eq. (26) ("delta-reward") or eq. (45) ("reward")."""
    cls = RelativeRewardLaw if reading.trait_denominator == "delta-reward" else RewardNormalisedLaw
    return cls(
        eta=eta,
        tol=reading.trait_tol,
        clip=reading.trait_clip,
        skip_first=reading.skip_first_update,
        normalize=reading.renormalise,
    )


def _reading_params(
    rd: Reading, law: RelativeRewardLaw | RewardNormalisedLaw, f: float, c: float
) -> np.ndarray:
    """The kernel's parameter vector but the target's entries (TargetTrackingModel.
    _set_kernel_params): robot fields (eq. 37-38), shot model f, c and the trait law."""
    p = np.zeros(K.N_PARAMS)
    s_r = rd.robot_sigma
    amp = robot_amplitude(s_r)
    g_peak = max_gradient_norm(amp, s_r)
    p[K.P_KR] = 1.0 / (2.0 * s_r**2)
    p[K.P_CGRAD] = amp / s_r**2
    p[K.P_E3SCALE] = 1.0 / g_peak if rd.reward_scale != "raw" else 1.0
    p[K.P_FLOOR_R] = rd.gradient_floor * g_peak
    p[K.P_RAW] = rd.reward_scale == "raw"
    p[K.P_SHOT_GRADIENT] = rd.shot_form == "gradient"
    p[K.P_AFTER_MOVE] = rd.shot_after_move
    p[K.P_STRAIGHT] = rd.return_path == "straight"
    p[K.P_SPEED] = rd.speed
    p[K.P_SHOT_F], p[K.P_SHOT_C] = f, c
    p[K.P_SHIELD] = rd.shielding
    p[K.P_NEAR2] = (rd.shield_radius * s_r) ** 2
    p[K.P_PHIGH_FIELD] = rd.p_high_form == "field"
    p[K.P_DIR_SIGN], p[K.P_RATIO_SIGN] = ROBOT_SIGNS[rd.robot_sign]
    p[K.P_FMAX_TOTAL], p[K.P_AR] = rd.f_max_field == "total", amp
    p[K.P_SYNC] = rd.robot_updates == "synchronous"
    p[K.P_E3FORM] = E3_FORMS[rd.e3_form]
    scaled = rd.reward_scale != "raw"  # E3 over one robot's peak gradient, or field A_R
    if rd.e3_form == "norm":
        p[K.P_E3C] = amp / s_r**2 / g_peak if scaled else amp / s_r**2
    else:
        p[K.P_E3C] = 1.0 if scaled else amp
    p[K.P_ADDITIVE] = rd.utility_form == "additive"
    p[K.P_RENORM] = rd.renormalise
    p[K.P_ETA] = law.eta  # the kernel runs this law (steps 12-13), compiled
    p[K.P_TOL] = law.tol
    p[K.P_CLIP] = math.inf if law.clip is None else law.clip
    p[K.P_SKIP_FIRST] = law.skip_first
    p[K.P_DELTA_DEN] = isinstance(law, RelativeRewardLaw)
    p[K.P_PAYOFF : K.P_PAYOFF + 4] = np.ravel(TABLE5)
    return p


def _check(
    n_robots: Any, n_courageous: Any, eta: Any, shot_model: Any, shot_factor: Any,
    target_distance: Any, target_sigma: Any, max_seconds: Any, collect_every: Any,
    reading: Any,
) -> tuple:  # fmt: skip
    """TargetTrackingModel's parameters checked at the boundary, in its order, with the
    kernel's parameter vector but the target's entries (kept in _CHECKED)."""
    n = check_int("n_robots", n_robots, low=1, high=MAX_ROBOTS)
    n_brave = check_int("n_courageous", n_courageous, low=0, high=n)
    eta = check_number("eta", eta, low=0, high=1, low_inclusive=False)
    shot_model = check_choice("shot_model", shot_model, SHOT_MODELS)
    f, c = SHOT_MODELS[shot_model]
    if shot_factor is not None:  # the f of eq. (46)-(47), in place of the shot model's
        f = check_number("shot_factor", shot_factor, low=0, high=1)
    distance = _check_range("target_distance", target_distance, positive=False)
    sigma = _check_range("target_sigma", target_sigma, positive=True)
    max_seconds = check_int("max_seconds", max_seconds, low=1, high=MAX_SECONDS)
    if isinstance(reading, str):
        reading = READINGS[check_choice("reading", reading, READINGS)]
    elif isinstance(reading, Mapping):
        reading = reading_from(reading)
    elif not isinstance(reading, Reading):
        raise UsageError(f"reading must be one of {sorted(READINGS)} or a Reading; got {reading!r}")
    collect_every = check_int("collect_every", collect_every, low=0, high=MAX_SECONDS)
    params = _reading_params(reading, trait_law(reading, eta), f, c)
    params.flags.writeable = False  # shared by the models of this set: they copy it
    return (n, n_brave, eta, shot_model, f, c, distance, sigma, max_seconds, collect_every,
            reading, params)  # fmt: skip


def _parameters_key(args: tuple, reading: Any) -> tuple | None:
    """The _CHECKED key of a parameter set: its plain values (frozen_key), the reading by
    preset name, by its items (a dict of plain values) or by the Reading object itself
    (kept alive by the cache, so its id stays its own); None: check it every time."""
    if isinstance(reading, str):
        reading_key: tuple | None = ("preset", reading)
    elif type(reading) is Reading:
        reading_key = ("object", id(reading))
    elif type(reading) is dict and all(type(name) is str for name in reading):
        reading_key = frozen_key(tuple(sorted(reading.items())))
    else:
        return None
    key = frozen_key(args)
    return None if key is None or reading_key is None else (key, reading_key)


#: Checked parameter sets (TargetTrackingModel.__init__): sweeps and the report build
#: thousands of missions from a few sets.
_CHECKED = CheckedSets()


def _check_range(name: str, value: Any, *, positive: bool) -> tuple[float, float]:
    try:
        lo, hi = value
    except (TypeError, ValueError):
        raise UsageError(f"{name} must be a pair (low, high); got {value!r}") from None
    low = MIN_LENGTH if positive else 0.0
    lo = check_number(f"{name}[0]", lo, low=low, high=MAX_LENGTH)
    hi = check_number(f"{name}[1]", hi, low=lo, high=MAX_LENGTH)
    return lo, hi


class TargetTrackingModel(BeforeEventLoop, ScenarioModel):
    """Algorithm 4: a swarm locating a target, robots updating in turn.

    The swarm's arrays are one :class:`~models.tracking.kernel.Swarm` (``model.swarm``);
    a step is one call of the compiled :func:`~models.tracking.kernel.tracking_step`, for
    every reading and shot model.

    Parameters:
        n_robots: robots in the swarm (all start at the base, one leaves per step), at most
            MAX_ROBOTS.
        n_courageous: of those, robots fixed at traits [1, 0, 0] that never adapt.
        eta: learning rate of the traits (eq. 44).
        shot_model: "eq46", "eq47" or "eq47-10pct" (Figures 6-8): the enemy's accuracy.
        shot_factor: the factor f of eq. (46)-(47) (0.01, 0.1, 0.01), set directly; None
            takes the shot model's.
        target_distance: (low, high) of the uniform distance of the target from the base.
        target_sigma: (low, high) of the uniform standard deviation of the target's field.
        max_seconds: the mission's step cap (one step is one second at unit speed); robots
            still out then go home without an estimate.
        reading: "calibrated", "literal", a :class:`Reading`, or a dict of Reading fields
            on top of a preset (``{"preset": "literal", "robot_sigma": 3.0}``).
        collect_every: DataCollector period in steps (0: only at the start and the end).
        rng: seed (or Generator) of all randomness.
    """

    default_max_steps = 1000

    def __init__(
        self,
        *,
        n_robots: int = 20,
        n_courageous: int = 0,
        eta: float = 0.01,
        shot_model: str = "eq46",
        shot_factor: float | None = None,
        target_distance: tuple[float, float] = (10.0, 40.0),
        target_sigma: tuple[float, float] = (15.0, 25.0),
        max_seconds: int = 1000,
        reading: str | Reading = "calibrated",
        collect_every: int = 1,
        rng: Any = None,
    ) -> None:
        super().__init__(rng=rng)
        #: Steps when model.step() began stepping without Mesa's event list (None: with it).
        self._direct_from: int | None = None
        self._same_time: list[Any] | None = None  # this time's LOW events, in direct steps
        self._mesa_after_step = False
        self._draws_from: np.random.Generator | None = None  # (see _draw_address)
        self.step = self._step_path  # in place of Mesa's wrapper (``_user_step`` is step)
        args = (n_robots, n_courageous, eta, shot_model, shot_factor, target_distance,
                target_sigma, max_seconds, collect_every)  # fmt: skip
        checked = _CHECKED.get(_parameters_key(args, reading), lambda: _check(*args, reading))
        (self.n_robots, self.n_courageous, self.eta, self.shot_model, self.shot_factor,
         self.shot_neighbour_weight, (d_lo, d_hi), (s_lo, s_hi), self.max_seconds,
         self.collect_every, rd, params) = checked  # fmt: skip
        n = self.n_robots
        self.reading = rd
        self.default_max_steps = self.max_seconds
        self.payoffs = TABLE5

        # Algorithm 4, step 1: base, target, traits (in this order of random draws), in one
        # draw: rng.uniform(lo, hi) is lo + (hi - lo) * rng.random(), the same double.
        self.base = 0j
        drawn = self.rng.random(3 + 3 * n)
        u_distance, u_angle, u_sigma = drawn[:3].tolist()
        distance = d_lo + (d_hi - d_lo) * u_distance
        angle = 2.0 * math.pi * u_angle
        self.target_sigma = s_lo + (s_hi - s_lo) * u_sigma
        self.target = complex(distance * math.cos(angle), distance * math.sin(angle))
        self.target_K = target_amplitude(self.target_sigma)
        initial = drawn[3:].reshape(n, 3)  # eq. (4): positive draws, then sum 1 (below)
        if not self.n_courageous:  # (choosing none draws nothing)
            brave: set[int] = set()
        elif rd.courageous_pick == "random":
            brave = set(self.rng.choice(n, self.n_courageous, replace=False).tolist())
        else:
            brave = set(range(self.n_courageous))

        # An open plane: no robot can get further than max_seconds * speed from the base.
        bound = self.max_seconds * rd.speed + 1.0
        self.space = ContinuousSpace(
            [[-bound, bound], [-bound, bound]], torus=False, random=self.random, n_agents=n
        )
        #: The swarm's arrays (positions are the space's agent_positions), for the kernel.
        self.swarm = swarm = Swarm(n, rd.neighbours == "unshot")
        # the draws normalised into the swarm's traits (in [0, 1): finite, no check needed)
        np.divide(initial, initial.sum(axis=1, keepdims=True), out=swarm.traits)
        if brave:
            swarm.traits[sorted(brave)] = (1.0, 0.0, 0.0)
        # The robots, made in bulk: each takes its row of swarm.traits as it is (a view).
        self.robots: list[Robot] = [
            Robot(self.space, self, index=i, courageous=i in brave, swarm=swarm)
            for i in range(n)
        ]  # fmt: skip
        swarm.bind_positions(self.space.agent_positions)
        swarm.positions[:] = (self.base.real, self.base.imag)
        swarm.adaptive[:] = 1
        if brave:
            swarm.adaptive[sorted(brave)] = 0
        swarm.params[:] = params
        self._set_kernel_params()

        #: The shot log as the kernel writes it: (robot index, step, robots active) rows in
        #: the order of the shots (the first ``_n_shots``); ``shots`` reads it as dicts.
        self._shot_log = np.empty((n, 3), dtype=np.int64)
        self._n_shots = 0
        self._shots_read: list[dict[str, Any]] = []
        self.total_time: int | None = None
        self._n_launched = 0
        self._n_home = 0
        self._n_active = 0

        # Events: robot i (0-based) leaves after step i, so it first moves in step i + 1;
        # each launch event schedules the next (one pending at a time). The launch chain and
        # the step cap go into Mesa's event list when its loop first runs or anything else
        # uses it (_resume_mesa); run() and direct steps do their work without them.
        self._n_launch_events = min(n, self.max_seconds)
        self._next_launch = 0
        self._launch_event: Any = None
        self._cap_event: Any = None
        self._launch_owed = self._cap_owed = True

        #: Per-step records in preallocated arrays, filled by the compiled observe_swarm.
        self.datacollector = ArrayCollector(
            MODEL_REPORTERS,
            AGENT_REPORTERS,
            [r.unique_id for r in self.robots],
            self._observe_into,
            capacity=self._expected_collections(),
        )
        self.running = True
        self._collect()

    @functools.cached_property
    def law(self) -> RelativeRewardLaw | RewardNormalisedLaw:
        """The adaptation law of steps 12-13 (eq. 26 or eq. 45, then eq. 44 and eq. 4), as
        the framework's object (made when first read); the compiled step runs it from its
        parameters (tests: against law.step)."""
        return trait_law(self.reading, self.eta)

    def _set_kernel_params(self) -> None:
        """The target's field constants (eq. 37-38), as the kernel reads them (the rest of
        ``swarm.params`` depends on the parameters only: :func:`_reading_params`)."""
        p = self.swarm.params
        p[K.P_TX], p[K.P_TY] = self.target.real, self.target.imag
        p[K.P_TK] = self.target_K
        p[K.P_KT] = 1.0 / (2.0 * self.target_sigma**2)
        floor = self.reading.gradient_floor
        p[K.P_FLOOR_T] = floor * max_gradient_norm(self.target_K, self.target_sigma)

    @property
    def traits(self) -> np.ndarray:
        """The swarm's (N, 3) traits [courage, fear, cooperation] (a view of model.swarm)."""
        return self.swarm.traits

    @property
    def courage_by_robots_left(self) -> dict[int, float]:
        """Mean courage of the active robots when k were left, {k: value} (k falling)."""
        left = self.swarm.courage_left
        return {k: float(left[k]) for k in range(len(left) - 1, 0, -1) if not math.isnan(left[k])}

    # ---- events --------------------------------------------------------------------
    def _launch_next(self) -> None:
        """The launch event at this time: robot ``time`` leaves; the next one is scheduled."""
        i = self._next_launch
        self._next_launch = i + 1
        self.robots[i].launch()
        if self._next_launch < self._n_launch_events:
            self._launch_event = self.schedule_event(
                self._launch_next, at=self._next_launch, priority=Priority.LOW
            )
        else:
            self._launch_event = None

    @property
    def shots(self) -> list[dict[str, Any]]:
        """The mission's shots in their order, one dict each: robot (unique_id), step, the
        estimate x, y, its error |estimate - target|, the traits logged with the shot and
        the robots active then (built from the shot log when read)."""
        done = len(self._shots_read)
        if done < self._n_shots:
            log = self._shot_log[done : self._n_shots]
            self._shots_read += self.shot_entries(log[:, 0], log[:, 2])
        return self._shots_read

    def _log_shots(self, log: np.ndarray) -> None:
        """Append (robot index, step, robots active) rows to the shot log."""
        k = self._n_shots
        self._shot_log[k : k + len(log)] = log
        self._n_shots = k + len(log)

    def shot_entries(self, robots: np.ndarray, robots_active: np.ndarray) -> list[dict[str, Any]]:
        """The logs of these robots' shots (rows of ``model.shots``): step, estimate, its
        error, the traits logged with it and the robots active then."""
        sw = self.swarm
        out = []
        for i, active, step, (x, y), traits in zip(
            robots.tolist(),
            robots_active.tolist(),
            sw.log[robots, K.L_SHOT].tolist(),
            sw.estimate[robots].tolist(),
            sw.shot_traits[robots].tolist(),
            strict=True,
        ):
            entry = {"robot": self.robots[i].unique_id, "step": step, "x": x, "y": y}
            entry["error"] = abs(complex(x, y) - self.target)
            entry.update(zip(TRAIT_NAMES, traits, strict=True))
            entry["robots_active"] = active
            out.append(entry)
        return out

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
        self._cancel_cap()
        for robot in self.robots:
            if robot.state is RobotState.ACTIVE:
                robot.capped = True
                robot.state = RobotState.HOME
        self._n_active = 0

    # ---- the step --------------------------------------------------------------------
    def step(self) -> None:
        """Every robot in turn (Algorithm 4, steps 5-16), then the traits adapt."""
        swarm = self.swarm
        self.rng.random(out=swarm.draws)  # (action, shot) draws of every robot
        n_shot, n_arrived, self._n_active = swarm.step()
        if n_shot:
            for i in np.flatnonzero(swarm.flags[:, K.F_SHOT]).tolist():
                self.robots[i].shot_down()
        if n_arrived:
            for i in np.flatnonzero(swarm.flags[:, K.F_ARRIVED]).tolist():
                self.robots[i].arrived_home()
        self._note_robots_left()
        last = not self.running or self._n_home == self.n_robots or self.steps >= self.max_seconds
        if (self.collect_every and self.steps % self.collect_every == 0) or last:
            # after this time's launch, shot and end-of-mission events; with none pending
            # now, collecting at once is the same and saves scheduling an event
            if n_shot or last or self.steps < self._n_launch_events:
                self.schedule_event(self._collect, at=self.time, priority=Priority.LOW)
            else:
                self._collect()

    # ---- the whole mission compiled ------------------------------------------------------------
    def run(self, max_steps: int | None = None) -> dict[str, Any]:
        """Run the mission until it ends or ``max_steps`` steps; return its metrics.

        When nothing but the model itself acts between steps (its own step, events and
        collector, no other scheduled event), the steps run in one compiled loop,
        :func:`~models.tracking.kernel.run_mission`, which does what step() and the events
        do in the same order: the same run, draw for draw, without Mesa's per-step calls.
        Anything else (a subclass's step or events, another collector, an event a user
        scheduled) runs step by step, as :meth:`ScenarioModel.run` does.
        """
        self._resume_mesa(events=False)  # (after direct steps: Mesa's clock, for the check)
        limit = self.default_max_steps if max_steps is None else max_steps
        if self.running and self.steps < limit and self._compiled_run_applies():
            self._run_compiled(limit)
        return super().run(max_steps)

    #: Methods the compiled mission loop stands for (a subclass overriding one runs step
    #: by step).
    _COMPILED_MODEL_METHODS = (
        "end_mission", "robot_home", "_launch_next", "_note_robots_left", "_collect",
        "_observe_into",
    )  # fmt: skip
    _COMPILED_MODEL_NAMES = frozenset(_COMPILED_MODEL_METHODS)
    _COMPILED_ROBOT_METHODS = frozenset(("launch", "shot_down", "record_shot", "arrived_home"))

    def _compiled_run_applies(self) -> bool:
        """Whether the model's own step, events and collector are all that acts: no method
        the compiled loop stands for overridden by a subclass or replaced on the instance
        (the model or a robot), the collector an ArrayCollector filled by the model, and no
        event but the step, launch and step cap pending."""
        base = TargetTrackingModel
        cls = type(self)
        methods = self._COMPILED_MODEL_METHODS
        if getattr(user_step(self), "__func__", None) is not base.step or not (
            cls is base or all(getattr(cls, m) is getattr(base, m) for m in methods)
        ):
            return False
        if not self._COMPILED_MODEL_NAMES.isdisjoint(self.__dict__):  # replaced on the model
            return False
        dc = self.datacollector
        if not (
            type(dc) is ArrayCollector
            and dc._fill == self._observe_into
            and self.time == self.steps
            and count_generators(self) == 1
            and steps_active(self)
            # the step generator's next step, the launch and the cap when scheduled
            and count_events(self)
            == 1 + (self._launch_event is not None) + (self._cap_event is not None)
        ):
            return False
        names = self._COMPILED_ROBOT_METHODS
        for r in self.robots:
            rcls = type(r)
            if rcls is not Robot and any(getattr(rcls, m) is not getattr(Robot, m) for m in names):
                return False
            if not names.isdisjoint(r.__dict__):  # replaced on the robot
                return False
        return True

    def _run_compiled(self, limit: int) -> None:
        """The steps up to ``limit`` in run_mission, off Mesa's event list (as direct steps).

        Mesa 3.5 has no public call to advance its clock past steps run elsewhere, so this
        pauses the model's step generator (``abm.mesa_compat.pause_steps``) and sets ``steps`` and
        ``time``; the generator resumes, and the launch chain and step cap are scheduled,
        only when Mesa's loop or anything else uses the event list (:meth:`_resume_mesa`),
        and :meth:`_compiled_run_applies` reads the list's length. The tests step such a
        model on and compare it with one stepped throughout (mesa is pinned to 3.5.x)."""
        self._enter_direct()
        sw, dc = self.swarm, self.datacollector
        mission = self._mission
        mission[K.M_STEPS] = self.steps
        mission[K.M_LAUNCHED] = self._n_launched
        mission[K.M_HOME] = self._n_home
        mission[K.M_ACTIVE] = self._n_active
        mission[K.M_RUNNING] = 1
        mission[K.M_NEXT_LAUNCH] = self._next_launch
        mission[K.M_COLLECT_EVERY] = self.collect_every
        draw_fn, draw_state = self._draw_address()
        status = K.RUN_TRACK_FULL
        while status != K.RUN_DONE:
            if status == K.RUN_TRACK_FULL:
                sw.reserve_track(int(sw.track_len.max()) + 1)
                self._step_arrays = self._swarm_arrays()  # (the track may have moved)
            # room for the collections of up to 256 steps (the kernel asks for more)
            rows, blocks = dc.reserve(256 if self.collect_every else 1)
            times = np.empty(len(rows))
            status, k, self._n_shots = K.run_mission(
                *self._step_arrays[:13], draw_fn, draw_state, mission, limit, self._fear_bump,
                self._link_radius, rows, blocks, times, self._shot_log, self._n_shots,
            )  # fmt: skip
            dc.commit(times[:k])
        self.steps = int(mission[K.M_STEPS])
        self.time = float(self.steps)
        self._n_launched = int(mission[K.M_LAUNCHED])
        self._n_home = int(mission[K.M_HOME])
        self._n_active = int(mission[K.M_ACTIVE])
        self._next_launch = int(mission[K.M_NEXT_LAUNCH])
        if not mission[K.M_RUNNING]:
            self.running = False
            self.total_time = int(mission[K.M_TOTAL_TIME])
            self._cancel_cap()

    def _enter_direct(self) -> None:
        """Off Mesa's event list (:meth:`run` and direct steps): its step generator paused
        and the launch chain owed until :meth:`_resume_mesa`; what the compiled steps read
        besides the swarm."""
        self._direct_from = self.steps
        pause_steps(self)
        if self._launch_event is not None:
            self._launch_event.cancel()
            self._launch_event = None
        self._launch_owed = True
        self._courageous = np.array([r.courageous for r in self.robots], dtype=np.int64)
        self._mission = np.zeros(K.N_MISSION, dtype=np.int64)  # the model's counters
        self._mission[K.M_N_LAUNCH] = self._n_launch_events
        self._mission[K.M_MAX_SECONDS] = self.max_seconds
        rd = self.reading
        self._retrace = rd.return_path == "retrace"
        self._fear_bump, self._link_radius = rd.fear_bump, 2.0 * rd.robot_sigma
        self._step_arrays = self._swarm_arrays()
        self._step_table_of = None  # (step_table, made by the first direct step)

    # ---- model.step(): the step path ------------------------------------------------------
    def _step_path(self) -> None:
        """``model.step()``: one time unit, as Mesa's wrapper (``_advance_time``) does it, but,
        when :meth:`run` would compile the mission (nothing but the model's own step, events
        and collector), without Mesa's event list: the step and this time's events in Mesa's
        order (the launch and step cap scheduled before this time, then those the step
        schedules) in one compiled call, :meth:`_mission_step`, as :meth:`run` does each
        step. (A mission ended from outside between two such steps steps in Python: the
        model's step, then this time's low priority events, called directly.)

        The first such step pauses Mesa's step generator and the launch chain (as :meth:`run`
        does); they resume, and the launch chain and step cap the model owes the event list
        from its construction are scheduled, when the mission ends or before anything else
        uses the schedule (``schedule_event`` from outside a step, ``schedule_recurring``,
        ``run_for``, ``run_until``, Mesa's own loop in ``_advance_time``, :meth:`run`). Tests
        compare it, step for step, with Mesa's loop."""
        if self._direct_from is None:
            if not (self.running and self._compiled_run_applies()):
                mesa_step(self)
                return
            self._enter_direct()
        t = self.steps + 1
        while self._next_launch < t and self._next_launch < self._n_launch_events:
            self._launch_direct()  # launches before time t
        self.time = float(t)
        self.steps = t
        if self.running:
            self._mission_step(t)
            if not self.running:
                self._resume_mesa()
            return
        self._same_time = events = []  # (a mission ended from outside: the steps in Python)
        try:
            user_step(self)()
            if t == self.max_seconds:  # the cap, scheduled first
                self.end_mission()
            if self._next_launch == t and t < self._n_launch_events:  # scheduled at t - 1
                self._launch_direct()
            for event in events:  # the step's events (the list grows as they run)
                event()
        finally:
            self._same_time = None
        if not self.running or self._mesa_after_step:
            self._mesa_after_step = False
            self._resume_mesa()

    def _mission_step(self, t: int) -> None:
        """The step at time ``t`` and this time's events in one compiled call,
        :func:`~models.tracking.kernel.mission_step` (what :meth:`run` does for each step):
        the model's counters go in and come back as numbers."""
        sw = self.swarm
        if self._retrace:  # a retraced track may grow by one point
            sw.reserve_track(int(sw.track_len.max()) + 1)
            if sw.track is not self._step_arrays[6]:
                self._step_arrays = self._swarm_arrays()
        draw_fn, draw_state = self._draw_address()  # (action, shot) draws of every robot
        dc = self.datacollector
        rows, blocks, k_row, k_block = dc.slot()
        counts = (
            self._fear_bump, self._link_radius, rows, blocks, k_row, k_block, self._shot_log,
            self._n_shots, draw_fn, draw_state, t - 1, self._n_launched, self._n_home,
            self._n_active, self._next_launch, self.collect_every,
        )  # fmt: skip
        if self._step_table_of is not self._step_arrays:  # new arrays (or a copy's own)
            # their addresses for counted_step_at (None: one is not as the kernel reads it);
            # the tuple keeps the arrays alive while the table is used
            self._step_table = K.step_table(self._step_arrays)
            self._step_table_of = self._step_arrays
        if self._step_table is not None:  # the swarm's arrays by their addresses (one argument)
            out = K.counted_step_at(self._step_table, *counts)
        else:
            out = K.counted_step(*self._step_arrays, *counts)
        (
            self._n_shots,
            collected,
            self._n_launched,
            self._n_home,
            self._n_active,
            running,
            total,
            self._next_launch,
        ) = out
        if collected:
            dc.commit_one(float(t))  # model.time (read without its Observable)
        if not running:
            self.running = False
            self.total_time = total
            self._cancel_cap()

    def _draw_address(self) -> tuple[int, int]:
        """model.rng's BitGenerator's next_double and state addresses, for the compiled
        draws (no Generator to type and unbox), kept while model.rng is the same object."""
        if self.rng is not self._draws_from:
            self._draws_from = self.rng
            self._draw_addresses = next_double_address(self.rng)
        return self._draw_addresses

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_draws_from"] = None  # the draws' addresses belong to this Generator object
        state["_step_table"] = state["_step_table_of"] = None  # and these to these arrays
        return state

    def _swarm_arrays(self) -> tuple[np.ndarray, ...]:
        """The arrays the compiled step takes first (those of :meth:`_run_compiled`)."""
        sw = self.swarm
        return (
            sw.params, sw.positions, sw.near, sw.table, sw.flags, sw.draws, sw.track,
            sw.track_len, sw.work, sw.log, sw.shot_traits, sw.courage_left, self._courageous,
            self._mission,
        )  # fmt: skip

    def _launch_direct(self) -> None:
        """The launch event's work (:meth:`_launch_next`) without scheduling the next one."""
        i = self._next_launch
        self._next_launch = i + 1
        self.robots[i].launch()

    def _resume_mesa(self, events: bool = True) -> None:
        """Back to Mesa's event list after direct steps (or :meth:`run`): its step generator;
        with ``events``, the launch chain's next event and the step cap, which the model owes
        the list from its construction (or its direct steps) until they are needed: before
        Mesa's loop runs or anything else is scheduled."""
        if self._direct_from is not None:
            steps_run, self._direct_from = self.steps - self._direct_from, None
            resume_steps(self, steps_run)  # the next step at time + 1
        if events and (self._launch_owed or self._cap_owed):
            launch, cap = self._launch_owed, self._cap_owed
            self._launch_owed = self._cap_owed = False
            if launch and self.running and self._next_launch < self._n_launch_events:
                self._launch_event = self.schedule_event(
                    self._launch_next, at=self._next_launch, priority=Priority.LOW
                )
            if cap and self.running:
                self._cap_event = self.schedule_event(
                    self.end_mission, at=self.max_seconds, priority=Priority.LOW
                )

    def _cancel_cap(self) -> None:
        """The mission ended: its step cap leaves the event list (or is no longer owed)."""
        self._cap_owed = False
        if self._cap_event is not None:
            self._cap_event.cancel()
            self._cap_event = None

    def before_event_loop(self) -> None:
        # Mesa's loop (step(), run_for, run_until, a simulator): the model's events first
        self._resume_mesa()

    def schedule_event(self, function: Any, *args: Any, **kwargs: Any) -> Any:
        at, priority = kwargs.get("at"), kwargs.get("priority")
        if self._same_time is not None and at == self.time and priority is Priority.LOW:
            self._same_time.append(function)  # a direct step's own event at this time
            return None
        if self._same_time is None:
            self._resume_mesa()
        else:  # anything else scheduled in a direct step: Mesa's events resume after it
            self._mesa_after_step = True
        return super().schedule_event(function, *args, **kwargs)

    def schedule_recurring(self, *args: Any, **kwargs: Any) -> Any:
        self._resume_mesa()
        return super().schedule_recurring(*args, **kwargs)

    def run_for(self, duration: float | int) -> None:
        self._resume_mesa()
        super().run_for(duration)

    def run_until(self, end_time: float | int) -> None:
        self._resume_mesa()
        super().run_until(end_time)

    def _note_robots_left(self) -> None:
        if self._n_launched < self.n_robots:
            return
        left = self._n_active
        if left and math.isnan(self.swarm.courage_left[left]):
            sw = self.swarm
            sw.courage_left[left] = K.active_courage_mean(sw.table, sw.flags)

    # ---- observation -----------------------------------------------------------------
    def _observe_into(self, row: np.ndarray, block: np.ndarray) -> None:
        sw = self.swarm
        K.observe_swarm(
            sw.positions, sw.table, sw.flags, self._n_home, 2.0 * self.reading.robot_sigma,
            row, block,
        )  # fmt: skip

    def observe(self) -> dict[str, float]:
        """The model reporters' values now: robot counts, mean traits of the active robots
        and the cohesion measures of their positions (``mean_*`` columns of the collector)."""
        row = np.empty(len(MODEL_REPORTERS))
        self._observe_into(row, np.empty((self.n_robots, len(AGENT_REPORTERS))))
        return dict(zip(MODEL_REPORTERS, row.tolist(), strict=True))

    def _expected_collections(self) -> int:
        """Collections a typical mission makes (the collector grows past it if needed)."""
        steps = min(self.max_seconds, 8 * self.n_robots + 200)
        return 2 + (steps // self.collect_every if self.collect_every else 0)

    def _collect(self) -> None:
        self.datacollector.collect(self)

    def mission_metrics(self) -> dict[str, Any]:
        """The end-of-mission results (Tables 6-7, cohesion, counts), one flat dict.

        The numbers are one compiled pass, :func:`~models.tracking.kernel.mission_summary`,
        over the shot log, the swarm's arrays and the collector's columns (the same values,
        to the last bit, as numpy's mean and std of them)."""
        sw, dc = self.swarm, self.datacollector
        s = np.empty(K.N_SUMMARY)
        names = tuple(dc.model_reporters)
        if names == MODEL_REPORTERS:  # (the model's own columns)
            active, cohesion = _I_ACTIVE, _I_COHESION
        else:
            active = names.index("n_active")
            cohesion = np.array([names.index(key) for key in COHESION_MEASURES], dtype=np.int64)
        K.mission_summary(
            sw.table, sw.log, sw.shot_traits, self._shot_log, self._n_shots,
            self.target.real, self.target.imag, dc.model_rows(), active, cohesion, s,
        )  # fmt: skip
        v = s.tolist()
        left = sw.courage_left
        n = self.n_robots
        values = [
            *v[: K.S_TRAITS],
            self.total_time if self.total_time is not None else self.steps,
            *v[K.S_TRAITS : K.S_N_CAPPED],
            self._n_shots,
            int(v[K.S_N_CAPPED]),
            n - int(v[K.S_N_LAUNCHED]),
            *(float(left[k]) if k <= n else math.nan for k in (1, 2, 10)),
            abs(self.target - self.base),
            self.target_sigma,
        ]
        return dict(zip(_METRIC_NAMES, values, strict=True))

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


#: Names of mission_summary's entries, in mission_metrics' order.
_SUMMARY_HEAD = ("best_location_error", "mean_location_error")
_SUMMARY_TRAITS = tuple(f"{name}_{stat}" for name in TRAIT_NAMES for stat in ("mean", "std"))
_SUMMARY_COHESION = tuple(f"{key}_mean" for key in COHESION_MEASURES)
#: mission_metrics' keys, in order.
_METRIC_NAMES = (
    *_SUMMARY_HEAD, "total_time", *_SUMMARY_TRAITS, *_SUMMARY_COHESION, "n_shot", "n_capped",
    "n_never_launched", "courage_left_1", "courage_left_2", "courage_left_10",
    "target_distance", "target_sigma",
)  # fmt: skip

#: Model-level columns of the collector (kernel.OBSERVED: counts, mean_* traits, cohesion).
MODEL_REPORTERS = K.OBSERVED
#: Where mission_summary finds n_active and the cohesion measures in the collector's rows.
_I_ACTIVE = MODEL_REPORTERS.index("n_active")
_I_COHESION = np.array([MODEL_REPORTERS.index(key) for key in COHESION_MEASURES], dtype=np.int64)
#: Agent-level columns (the robots' rows of the kernel's agent block) and their kinds.
AGENT_REPORTERS = {
    "courage": "float",
    "fear": "float",
    "cooperation": "float",
    "state": K.STATE_NAMES,
    "x": "float",
    "y": "float",
    "utility": "float",
    "action": "int",
}
