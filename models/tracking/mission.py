"""The tracking mission compiled: an observation of the swarm, the mission's events (launch,
end, fear bump) and its loop, step by step (:func:`mission_step`, :func:`counted_step`,
called through one table of array addresses by ``model.step()``) or whole
(:func:`run_mission`, by ``model.run()``)."""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import carray, njit, types
from numba.extending import intrinsic

from abm.bitgen import fill_uniform
from abm.kernels import KEEPS_RUNTIME, NO_REFCOUNTS, pairwise_sum_range
from abm.swarm import COHESION_MEASURES, cohesion_measures
from models.tracking.layout import (
    ACTIVE,
    C_TRAITS,
    C_UTILITY,
    F_ACTION,
    F_ARRIVED,
    F_SHOT,
    F_STATE,
    HOME,
    L_CAPPED,
    L_HOME,
    L_LAUNCH,
    L_SHOT,
    M_ACTIVE,
    M_COLLECT_EVERY,
    M_HOME,
    M_LAUNCHED,
    M_MAX_SECONDS,
    M_N_LAUNCH,
    M_NEXT_LAUNCH,
    M_RUNNING,
    M_STEPS,
    M_TOTAL_TIME,
    N_COLUMNS,
    N_FLAGS,
    N_LOG,
    N_MISSION,
    NO_ACTION,
    RUN_COLLECTOR_FULL,
    RUN_DONE,
    RUN_TRACK_FULL,
    WAITING,
)  # fmt: skip
from models.tracking.params import PARAMS
from models.tracking.step import set_on_simplex, tracking_step

# ---- observation -------------------------------------------------------------------------------
#: Model-level values of one observation, in the order observe_swarm writes them.
OBSERVED = (
    "n_waiting",
    "n_active",
    "n_returning",
    "n_home",
    "mean_courage",
    "mean_fear",
    "mean_cooperation",
    *COHESION_MEASURES,
)
#: Per-robot values of one observation (columns of the agent block), in order.
AGENT_VALUES = ("courage", "fear", "cooperation", "state", "x", "y", "utility", "action")


@njit(cache=True, error_model="numpy", **KEEPS_RUNTIME)
def observe_swarm(pos, table, flags, n_home, radius, row, block):
    """One observation: counts by state, mean traits and cohesion of the active robots
    (abm.swarm.cohesion_measures, robots linked closer than ``radius``) into ``row``, and
    each robot's traits, state, position, utility and action into ``block``. ``n_home``
    counts the robots that came home (robots stopped by the cap are home but not counted).
    """
    n = pos.shape[0]
    counts = np.zeros(4)
    means = np.zeros(3)
    active = np.empty((n, 2))
    m = 0
    for i in range(n):
        s = flags[i, F_STATE]
        counts[s] += 1.0
        if s == ACTIVE:
            active[m, 0] = pos[i, 0]
            active[m, 1] = pos[i, 1]
            m += 1
            for k in range(3):
                means[k] += table[i, C_TRAITS + k]
        for k in range(3):
            block[i, k] = table[i, C_TRAITS + k]
        block[i, 3] = s
        block[i, 4] = pos[i, 0]
        block[i, 5] = pos[i, 1]
        block[i, 6] = table[i, C_UTILITY]
        a = flags[i, F_ACTION]
        block[i, 7] = math.nan if a == NO_ACTION else a
    for k in range(3):
        row[k] = counts[k]
    row[3] = n_home
    for k in range(3):
        row[4 + k] = means[k] / m if m > 0 else math.nan
    coh = cohesion_measures(active[:m], radius)
    for k in range(4):
        row[7 + k] = coh[k]


# ---- the mission's events and the whole mission loop ------------------------------------------
@njit(cache=True, error_model="numpy", **KEEPS_RUNTIME)
def active_courage_mean(table, flags):
    """Mean courage of the active robots, as numpy's mean of them (NaN when none)."""
    values = np.empty(table.shape[0])
    m = 0
    for i in range(table.shape[0]):
        if flags[i, F_STATE] == ACTIVE:
            values[m] = table[i, C_TRAITS]
            m += 1
    return pairwise_sum_range(values, 0, m) / m if m > 0 else math.nan


@njit(error_model="numpy", **NO_REFCOUNTS)
def launch_robot(par, pos, flags, near, track, track_len, log, mission, i):
    """Robot i leaves the base (if still waiting): the launch event after step i."""
    if flags[i, F_STATE] != WAITING:
        return
    mission[M_LAUNCHED] += 1
    flags[i, F_STATE] = ACTIVE
    log[i, L_LAUNCH] = mission[M_STEPS] + 1
    near[2, i] = 1.0
    if not par.straight:  # "retrace": the track starts at the base
        track[i, 0, 0] = pos[i, 0]
        track[i, 0, 1] = pos[i, 1]
        track_len[i] = 1


@njit(error_model="numpy", **NO_REFCOUNTS)
def end_mission(flags, log, mission):
    """All robots home, or the step cap: robots still out go home unrecorded."""
    if mission[M_RUNNING] == 0:
        return
    mission[M_RUNNING] = 0
    mission[M_TOTAL_TIME] = mission[M_STEPS]
    for i in range(flags.shape[0]):
        if flags[i, F_STATE] == ACTIVE:
            log[i, L_CAPPED] = 1
            flags[i, F_STATE] = HOME
    mission[M_ACTIVE] = 0


@njit(error_model="numpy", **NO_REFCOUNTS)
def bump_fear(table, i, bump, renormalise=True):
    """Fear + bump, then back onto the simplex (only the bump with ``renormalise`` off,
    Reading.renormalise).  # eq. (4)"""
    if not renormalise:
        table[i, C_TRAITS + 1] += bump
        return
    g0 = max(table[i, C_TRAITS], 0.0)
    g1 = max(table[i, C_TRAITS + 1] + bump, 0.0)
    g2 = max(table[i, C_TRAITS + 2], 0.0)
    set_on_simplex(table, i, g0, g1, g2)


@njit(error_model="numpy", **NO_REFCOUNTS)
def mission_step(
    par, pos, near, table, flags, draws, track, track_len, work, log, shot_traits,
    courage_left, courageous, mission, fear_bump, radius, rows, blocks, k_row, k_block, shots,
    n_shots, draw_fn, draw_state, pool=None,
):  # fmt: skip
    """One step of :func:`run_mission`: the step's ``draws`` (drawn here from the model's
    Generator as ``rng.random(out=draws)`` would, through the ``draw_fn`` and ``draw_state``
    of :func:`abm.bitgen.next_double_address`; given, when ``draw_fn`` is 0), then
    :func:`tracking_step` and this time's events in Mesa's order (the shot robots' and
    homecomings' steps, the courage with k robots left, the launch event at this time, the
    step cap, each shot logged after the adaptation with its fear bump, the end when all are
    home) and the collection into ``rows[k_row]`` and ``blocks[k_block]`` when due. The
    model's step path calls it once per ``step()``, with the collector's arrays. ``pool``:
    None, or the thread pool of each robot's pair terms (models/tracking/sums.py; the same bits).

    Returns (shots logged in ``shots`` so far, whether it collected).
    """
    n = pos.shape[0]
    every = mission[M_COLLECT_EVERY]
    if draw_fn != 0:
        fill_uniform(draws, draw_fn, draw_state)
    n_shot, _, n_active = tracking_step(
        par, pos, near, table, flags, draws, track, track_len, work, pool
    )
    t = mission[M_STEPS] + 1
    mission[M_STEPS] = t
    mission[M_ACTIVE] = n_active
    for i in range(n):
        if flags[i, F_SHOT] != 0:
            log[i, L_SHOT] = t
        if flags[i, F_ARRIVED] != 0:
            log[i, L_HOME] = t
            mission[M_HOME] += 1
    if mission[M_LAUNCHED] >= n and n_active > 0 and math.isnan(courage_left[n_active]):
        courage_left[n_active] = active_courage_mean(table, flags)
    last = mission[M_HOME] == n or t >= mission[M_MAX_SECONDS]
    # the events at this time, in Mesa's order
    if mission[M_NEXT_LAUNCH] == t and t < mission[M_N_LAUNCH]:
        launch_robot(par, pos, flags, near, track, track_len, log, mission, t)
        mission[M_NEXT_LAUNCH] += 1
    if t == mission[M_MAX_SECONDS]:
        end_mission(flags, log, mission)
    if n_shot:
        for i in range(n):
            if flags[i, F_SHOT] != 0:
                for c in range(3):
                    shot_traits[i, c] = table[i, C_TRAITS + c]
                active = 0
                for j in range(n):
                    active += flags[j, F_STATE] == ACTIVE
                shots[n_shots, 0] = i
                shots[n_shots, 1] = t
                shots[n_shots, 2] = active
                n_shots += 1
                if courageous[i] == 0:
                    bump_fear(table, i, fear_bump, par.renorm)
    if mission[M_HOME] == n:
        end_mission(flags, log, mission)
    if (every != 0 and t % every == 0) or last:
        observe_swarm(pos, table, flags, mission[M_HOME], radius, rows[k_row], blocks[k_block])
        return n_shots, True
    return n_shots, False


@njit(error_model="numpy", **NO_REFCOUNTS)
def counted_step(
    params, pos, near, table, flags, draws, track, track_len, work, log, shot_traits,
    courage_left, courageous, mission, fear_bump, radius, rows, blocks, k_row, k_block, shots,
    n_shots, draw_fn, draw_state, steps, launched, home, active, next_launch, every,
    pool=None,
):  # fmt: skip
    """:func:`mission_step` with the model's counters as numbers (its step count, robots
    launched, home and active, the next launch, the collection period), written into
    ``mission`` (whose launch count and step cap are set), and back as numbers: (shots
    logged so far, whether it collected, launched, home, active, running, total time, next
    launch). A model stepped from Python passes no vector to fill or read back."""
    mission[M_STEPS] = steps
    mission[M_LAUNCHED] = launched
    mission[M_HOME] = home
    mission[M_ACTIVE] = active
    mission[M_RUNNING] = 1
    mission[M_NEXT_LAUNCH] = next_launch
    mission[M_COLLECT_EVERY] = every
    n_shots, collected = mission_step(
        params[0], pos, near, table, flags, draws, track, track_len, work, log, shot_traits,
        courage_left, courageous, mission, fear_bump, radius, rows, blocks, k_row, k_block,
        shots, n_shots, draw_fn, draw_state, pool,
    )  # fmt: skip
    return (
        n_shots, collected, mission[M_LAUNCHED], mission[M_HOME], mission[M_ACTIVE],
        mission[M_RUNNING], mission[M_TOTAL_TIME], mission[M_NEXT_LAUNCH],
    )  # fmt: skip


#: The dtype and ndim of each array counted_step takes first (the model's _step_arrays).
_STEP_ARRAYS = (
    (PARAMS, 1), (np.float64, 2), (np.float64, 2), (np.float64, 2), (np.int64, 2),
    (np.float64, 2), (np.float64, 3), (np.int64, 1), (np.float64, 3), (np.int64, 2),
    (np.float64, 2), (np.float64, 1), (np.int64, 1), (np.int64, 1),
)  # fmt: skip


def step_table(arrays: tuple[np.ndarray, ...]) -> np.ndarray | None:
    """counted_step's first 14 arrays as one int64 vector for :func:`counted_step_at`: the
    robots n, the track's points L, then each array's data address; None when one of them is
    not the C-contiguous, writeable array of the dtype and shape counted_step reads (then
    call counted_step itself). The caller keeps ``arrays`` alive while it uses the table."""
    if len(arrays) != len(_STEP_ARRAYS):
        return None
    for a, (dtype, ndim) in zip(arrays, _STEP_ARRAYS, strict=True):
        if not (
            type(a) is np.ndarray and a.dtype == dtype and a.ndim == ndim
            and a.flags.c_contiguous and a.flags.writeable
        ):  # fmt: skip
            return None
    table = np.empty(2 + len(arrays), dtype=np.int64)
    return table if _step_addresses(*arrays, table) else None


@njit(error_model="numpy", **NO_REFCOUNTS)
def _step_addresses(
    params, pos, near, table, flags, draws, track, track_len, work, log, shot_traits,
    courage_left, courageous, mission, out,
):  # fmt: skip
    """step_table's vector into ``out`` if the shapes are counted_step's (else False)."""
    n, points = pos.shape[0], track.shape[1]
    if not (
        params.shape[0] == 1 and pos.shape[1] == 2 and near.shape == (3, n)
        and table.shape == (n, N_COLUMNS) and flags.shape == (n, N_FLAGS)
        and draws.shape == (n, 2) and track.shape == (n, points, 2)
        and track_len.shape[0] == n and work.shape == (2, 4, n) and log.shape == (n, N_LOG)
        and shot_traits.shape == (n, 3) and courage_left.shape[0] == n + 1
        and courageous.shape[0] == n and mission.shape[0] == N_MISSION
    ):  # fmt: skip
        return False
    out[0], out[1] = n, points
    out[2], out[3], out[4] = params.ctypes.data, pos.ctypes.data, near.ctypes.data
    out[5], out[6], out[7] = table.ctypes.data, flags.ctypes.data, draws.ctypes.data
    out[8], out[9], out[10] = track.ctypes.data, track_len.ctypes.data, work.ctypes.data
    out[11], out[12] = log.ctypes.data, shot_traits.ctypes.data
    out[13], out[14] = courage_left.ctypes.data, courageous.ctypes.data
    out[15] = mission.ctypes.data
    return True


@intrinsic
def _address(typingctx, address):
    """The integer ``address`` as a ``void *``."""
    sig = types.voidptr(types.intp)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], ir.IntType(8).as_pointer())

    return sig, codegen


@njit(cache=True, error_model="numpy")  # (numba's carray views need its runtime on)
def counted_step_at(
    table, fear_bump, radius, rows, blocks, k_row, k_block, shots, n_shots, draw_fn,
    draw_state, steps, launched, home, active, next_launch, every, pool=None,
):  # fmt: skip
    """:func:`counted_step` with its first 14 arrays given by :func:`step_table`: numba's
    dispatcher types and unboxes one array instead of 14 (a step by ``model.step()`` pays
    that on every call)."""
    n, points = table[0], table[1]
    return counted_step(
        carray(_address(table[2]), (1,), PARAMS),
        carray(_address(table[3]), (n, 2), np.float64),
        carray(_address(table[4]), (3, n), np.float64),
        carray(_address(table[5]), (n, N_COLUMNS), np.float64),
        carray(_address(table[6]), (n, N_FLAGS), np.int64),
        carray(_address(table[7]), (n, 2), np.float64),
        carray(_address(table[8]), (n, points, 2), np.float64),
        carray(_address(table[9]), (n,), np.int64),
        carray(_address(table[10]), (2, 4, n), np.float64),
        carray(_address(table[11]), (n, N_LOG), np.int64),
        carray(_address(table[12]), (n, 3), np.float64),
        carray(_address(table[13]), (n + 1,), np.float64),
        carray(_address(table[14]), (n,), np.int64),
        carray(_address(table[15]), (N_MISSION,), np.int64),
        fear_bump, radius, rows, blocks, k_row, k_block, shots, n_shots, draw_fn, draw_state,
        steps, launched, home, active, next_launch, every, pool,
    )  # fmt: skip


@njit(error_model="numpy", **NO_REFCOUNTS)
def _longest(track_len):
    """track_len.max() (numba's max allocates), 0 for no robots."""
    m = 0
    for i in range(track_len.shape[0]):
        m = max(m, track_len[i])
    return m


@njit(error_model="numpy", **NO_REFCOUNTS)
def run_mission(
    params, pos, near, table, flags, draws, track, track_len, work, log, shot_traits,
    courage_left, courageous, draw_fn, draw_state, mission, limit, fear_bump, radius, rows,
    blocks, times, shots, n_shots, pool=None,
):  # fmt: skip
    """Steps of Algorithm 4 with the mission's events, until it ends or ``limit`` steps.

    Each step is what the model's step and its Mesa events do, in their order: the draws
    (as ``rng.random(out=draws)``, through the ``draw_fn`` and ``draw_state`` of
    :func:`abm.bitgen.next_double_address`) and :func:`tracking_step`; the shot robots'
    and homecomings' steps; the courage with k robots left; the launch event at this time;
    the step cap; each shot logged with the traits after the adaptation, then its fear
    bump; the end when all are home; the collection (every ``mission[M_COLLECT_EVERY]``
    steps and at the last) into ``rows``, ``blocks`` and ``times``. Logged shots go to
    ``shots`` as (robot, step, robots active) rows after its first ``n_shots`` (the
    model's shot log itself).

    Returns (status, collections written, rows of ``shots`` now logged); status
    RUN_TRACK_FULL or RUN_COLLECTOR_FULL asks for room before the next step (nothing of it
    done yet). ``pool``: None, or the thread pool of each robot's pair terms (the same bits).
    """
    par = params[0]  # the kernel's record (a view of params)
    straight = par.straight
    k = 0
    while mission[M_RUNNING] != 0 and mission[M_STEPS] < limit:
        # launch events due before this step (the one at time 0, or after a resume)
        nxt = mission[M_NEXT_LAUNCH]
        while nxt < mission[M_N_LAUNCH] and nxt <= mission[M_STEPS]:
            launch_robot(par, pos, flags, near, track, track_len, log, mission, nxt)
            nxt += 1
            mission[M_NEXT_LAUNCH] = nxt
        if not straight and _longest(track_len) + 1 > track.shape[1]:
            return RUN_TRACK_FULL, k, n_shots
        if k == rows.shape[0]:
            return RUN_COLLECTOR_FULL, k, n_shots
        n_shots, collected = mission_step(  # the draws as rng.random(out=draws) (draw_fn)
            par, pos, near, table, flags, draws, track, track_len, work, log, shot_traits,
            courage_left, courageous, mission, fear_bump, radius, rows, blocks, k, k, shots,
            n_shots, draw_fn, draw_state, pool,
        )  # fmt: skip
        if collected:
            times[k] = mission[M_STEPS]
            k += 1
    return RUN_DONE, k, n_shots
