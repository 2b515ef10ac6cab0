"""Scenario 3: robots with courage, fear and cooperation locate a target (sec. 4.5, Algorithm 4).

The target irradiates a Gaussian field, each robot a small one; robots leave the base one
per step, move one unit up or down the combined gradient, and go home when shot.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import asdict
from typing import Any

import numpy as np
import pandas as pd
from mesa.experimental.continuous_space import ContinuousSpace
from mesa.time import Priority

from abm.collect import ArrayCollector
from abm.core.threads import available_threads, kernel_threads
from abm.errors import UsageError
from abm.fields import target_amplitude
from abm.laws import RelativeRewardLaw, RewardNormalisedLaw
from abm.mesa_compat import (
    BeforeEventLoop,
    count_events,
    count_generators,
    steps_active,
    user_step,
)
from abm.model import ScenarioModel
from abm.swarm import COHESION_MEASURES
from abm.validation import CheckedSets, check_choice, check_int, check_number, frozen_key
from models.tracking import kernel as K
from models.tracking.agents import TRAIT_NAMES, Robot, RobotState
from models.tracking.direct import DirectSteps
from models.tracking.kernel import Swarm
from models.tracking.params import reading_params, set_target
from models.tracking.reading import (
    E3_FORMS,
    READINGS,
    ROBOT_SIGNS,
    SHOT_MODELS,
    TABLE5,
    Reading,
    reading_from,
    trait_law,
)
from models.tracking.sums import CHUNK

__all__ = [
    "E3_FORMS", "MAX_ROBOTS", "MAX_SECONDS", "PARALLEL_MIN_ROBOTS", "READINGS",
    "ROBOTS_PER_THREAD", "ROBOT_SIGNS", "SHOT_MODELS", "TABLE5", "Reading",
    "TargetTrackingModel", "reading_from", "trait_law",
]  # fmt: skip

#: Largest swarm the model accepts: the kernel's tables take ~200 bytes per robot, but a
#: step is O(N^2) (measured in docs/performance.md) and a collected step O(N^2) too.
MAX_ROBOTS = 10_000
#: Smallest swarm whose step runs on every core by default (threads=None), on an idle
#: machine in a process that is not a sweep's worker (abm.core.threads.kernel_threads):
#: measured on the 2-core machines, the pooled pair sums pay from about 2,000 robots
#: (benchmarks/bench_parallel.py, docs/parallel.md).
PARALLEL_MIN_ROBOTS: int | None = 2_000
#: Robots per thread the default gives at least (threads=None on a machine of many cores):
#: about two of the sums' chunks each (models/tracking/sums.py CHUNK), so that no thread
#: waits at every meeting with nothing to do.
ROBOTS_PER_THREAD = 1_000
#: Longest mission (steps of one second), also the longest collection period.
MAX_SECONDS = 10**7
#: Accepted range of every length scale (sigmas, distances, speed), so that no field
#: constant overflows or vanishes: 1 / (2 sigma^2) and A / sigma^2 stay finite and non-zero.
MIN_LENGTH, MAX_LENGTH = 1e-3, 1e6


def _check(
    n_robots: Any, n_courageous: Any, eta: Any, shot_model: Any, shot_factor: Any,
    target_distance: Any, target_sigma: Any, max_seconds: Any, collect_every: Any,
    reading: Any,
) -> tuple:  # fmt: skip
    """TargetTrackingModel's parameters checked at the boundary, in its order, with the
    kernel's record but the target's fields (kept in _CHECKED)."""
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
    params = reading_params(reading, trait_law(reading, eta).eta, f, c)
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


class TargetTrackingModel(DirectSteps, BeforeEventLoop, ScenarioModel):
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
        threads: threads of each step's pair terms, 1 to numba's NUMBA_NUM_THREADS; None:
            every core from PARALLEL_MIN_ROBOTS robots on an idle machine outside a sweep's
            workers (at most one per ROBOTS_PER_THREAD robots), else 1. The same bits on
            any number (docs/parallel.md).
    """

    default_max_steps = 1000

    @staticmethod
    def warmup_params() -> tuple[dict[str, Any], ...]:
        """What ``python -m abm.warmup`` runs besides the defaults: a swarm of three chunks
        on two threads, so that the pooled kernels (docs/parallel.md) are compiled by the
        bootstrap rather than by a machine's first big mission (none with one thread)."""
        if available_threads() < 2:
            return ()
        return ({"n_robots": 3 * CHUNK - 100, "threads": 2, "max_seconds": 3},)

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
        threads: int | None = None,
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
        self.swarm = swarm = Swarm(n, rd.neighbours == "unshot", params)
        #: Threads of the step's pair terms (1: the serial kernel).
        self.threads = kernel_threads(threads, n, PARALLEL_MIN_ROBOTS)
        if threads is None:
            self.threads = max(1, min(self.threads, n // ROBOTS_PER_THREAD))
        swarm.threads = None if self.threads == 1 else self.threads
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
        """The target's field constants (eq. 37-38) into the kernel's record (the rest of
        ``swarm.params`` depends on the parameters only: params.reading_params)."""
        t = self.target
        floor = self.reading.gradient_floor
        set_target(self.swarm.params, t.real, t.imag, self.target_K, self.target_sigma, floor)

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
