"""The tracking model's steps off Mesa's event list: ``model.step()`` as one compiled call
per step and ``model.run()``'s whole mission compiled, with Mesa's step generator paused
and the model's launch chain and step cap owed to the event list until it is used.

:class:`DirectSteps` is a mixin of :class:`~models.tracking.model.TargetTrackingModel`
(which says when the compiled steps apply, ``_compiled_run_applies``); it talks to Mesa's
event list only through abm.mesa_compat.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from mesa.time import Priority

from abm.bitgen import next_double_address
from abm.mesa_compat import mesa_step, pause_steps, resume_steps, user_step
from models.tracking import kernel as K


class DirectSteps:
    """The compiled step path and mission of the tracking model (a mixin: the model's
    attributes are its own)."""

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
                *self._step_arrays[:13], draw_fn, draw_state, mission, limit,
                self._fear_bump, self._link_radius, rows, blocks, times, self._shot_log,
                self._n_shots, sw.kernel_pool(),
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
            self._n_active, self._next_launch, self.collect_every, sw.kernel_pool(),
        )  # fmt: skip
        if self._step_table_of is not self._step_arrays:  # new arrays (or a copy's own)
            # their addresses for counted_step_at (None: one is not as the kernel reads it);
            # the tuple keeps the arrays alive while the table is used
            self._step_table = K.step_table(self._step_arrays)
            self._step_table_of = self._step_arrays
        out = self._counted_step(counts)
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

    def _counted_step(self, counts: tuple) -> tuple:
        if self._step_table is not None:  # the swarm's arrays by their addresses (one argument)
            return K.counted_step_at(self._step_table, *counts)
        return K.counted_step(*self._step_arrays, *counts)

    def _swarm_arrays(self) -> tuple[np.ndarray, ...]:
        """The arrays the compiled step takes first (those of :meth:`_run_compiled`)."""
        sw = self.swarm
        return (
            sw.param_array, sw.positions, sw.near, sw.table, sw.flags, sw.draws, sw.track,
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
