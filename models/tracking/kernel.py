"""The target-tracking swarm's array state and its compiled step (Algorithm 4, steps 5-16).

:class:`Swarm` is the one object holding every per-robot array of the mission (positions,
traits, rewards, masks, states); the model owns it, the robots read and write their rows of
it, and :func:`tracking_step` advances all robots by one step over it in compiled code, in
the paper's order: robots in turn, each seeing the others' new positions (or, with
Reading.robot_updates "synchronous", all on the positions of the step's start).
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
from llvmlite import ir
from numba import carray, njit, types
from numba.extending import intrinsic

from abm.bitgen import fill_uniform
from abm.kernels import KEEPS_RUNTIME, NO_REFCOUNTS, pairwise_sum_range
from abm.swarm import COHESION_MEASURES, cohesion_measures

# ---- robot states (Swarm.state) ------------------------------------------------------------
WAITING, ACTIVE, RETURNING, HOME = 0, 1, 2, 3
STATE_NAMES = ("waiting", "active", "returning", "home")
#: Swarm.action: no action yet, or the action of the last step.
NO_ACTION, UPHILL, DOWNHILL = 0, 1, 2

#: A returning robot within speed * (1 + HOME_TOL) of the base arrives there (see
#: docs/paper-notes.md, "homecoming tolerance"): outward and homeward legs at unit speed make
#: the distance a whole number up to rounding, so an exact ``dist <= speed`` would move the
#: homecoming by a step on a last-digit difference.
HOME_TOL = 1e-9

# ---- the parameter vector of the kernel (Swarm.params) -------------------------------------
P_TX, P_TY, P_TK, P_KT = 0, 1, 2, 3  # target position, amplitude K, 1 / (2 sigma_T^2)
P_KR, P_CGRAD, P_E3SCALE = 4, 5, 6  # 1 / (2 sigma_R^2), A_R / sigma_R^2, 1 / g_peak or 1
P_FLOOR_R, P_FLOOR_T = 7, 8  # gradient floors (Reading.gradient_floor x peak gradient)
P_RAW, P_SHOT_GRADIENT, P_AFTER_MOVE, P_STRAIGHT = 9, 10, 11, 12  # 0/1 flags of the reading
P_SPEED, P_SHOT_F, P_SHOT_C, P_SHIELD, P_NEAR2 = 13, 14, 15, 16, 17  # shot model, shielding
P_ETA, P_TOL, P_CLIP, P_SKIP_FIRST, P_DELTA_DEN = 18, 19, 20, 21, 22  # trait law
P_PAYOFF = 23  # Table 5: a11, a12, a21, a22 at 23..26
P_PHIGH_FIELD, P_DIR_SIGN, P_RATIO_SIGN = 27, 28, 29  # Reading.p_high_form, robot_sign
P_FMAX_TOTAL, P_AR = 30, 31  # Reading.f_max_field == "total"; the robots' amplitude A_R
P_SYNC = 32  # Reading.robot_updates == "synchronous"
P_E3FORM, P_E3C = 33, 34  # Reading.e3_form (E3_DOT, E3_NORM, E3_FIELD) and its scale
P_ADDITIVE, P_RENORM = 35, 36  # Reading.utility_form == "additive", Reading.renormalise
N_PARAMS = 37
#: Reading.e3_form as the kernel reads it (P_E3FORM)
E3_DOT, E3_NORM, E3_FIELD = 0.0, 1.0, 2.0

# ---- columns of the per-robot float table (Swarm.table) ------------------------------------
C_TRAITS, C_REWARD, C_PREV = 0, 3, 6  # three columns each
C_FMAX, C_PUP, C_PHIGH, C_UTILITY, C_EST_X, C_EST_Y = 9, 10, 11, 12, 13, 14
N_COLUMNS = 15
# ---- columns of the per-robot integer table (Swarm.flags) ----------------------------------
F_STATE, F_ADAPTIVE, F_HAS_PREV, F_ACTED, F_ACTION, F_SHOT, F_ARRIVED, F_MOVED = range(8)
N_FLAGS = 8
# ---- columns of the per-robot mission log (Swarm.log): steps, -1 for none -------------------
L_LAUNCH, L_HOME, L_SHOT, L_CAPPED = range(4)
N_LOG = 4
# ---- the mission's counters, as run_mission reads and leaves them (one int64 vector) -------
M_STEPS, M_LAUNCHED, M_HOME, M_ACTIVE, M_RUNNING, M_TOTAL_TIME = range(6)
M_NEXT_LAUNCH, M_N_LAUNCH, M_MAX_SECONDS, M_COLLECT_EVERY = range(6, 10)
N_MISSION = 10
#: Why run_mission returned: the mission ended or reached the step limit, a retraced track
#: needs more room, or the collector's arrays are full.
RUN_DONE, RUN_TRACK_FULL, RUN_COLLECTOR_FULL = 0, 1, 2


def _view(array: str, columns: int | slice) -> functools.cached_property:
    """A named view of some columns of a Swarm's array, made when first read."""

    def view(self: Swarm) -> np.ndarray:
        return getattr(self, array)[:, columns]

    return functools.cached_property(view)


class Swarm:
    """The arrays of one swarm, shared by the model, its robots and the kernels.

    ``positions`` is the Mesa space's ``(n, 2)`` ``agent_positions`` (the kernel writes it);
    ``near`` holds contiguous copies of its columns and the neighbour mask, the rows the
    O(N) sums read; ``table`` and ``flags`` hold one row per robot (column constants above),
    exposed through the named views below.
    """

    def __init__(self, positions: np.ndarray | int, neighbours_waiting: bool) -> None:
        # positions: the space's agent_positions, or the number of robots n when the
        # robots are made after the swarm (then :meth:`bind_positions` once they are in)
        n = positions if isinstance(positions, int) else len(positions)
        self.n = n
        self.positions = np.zeros((n, 2)) if isinstance(positions, int) else positions
        #: rows: x, y, neighbour weight (1 for robots whose field the others sense).
        self.near = np.zeros((3, n))
        if neighbours_waiting:
            self.near[2] = 1.0
        self.table = np.zeros((n, N_COLUMNS))
        for column in (C_PUP, C_PHIGH, C_UTILITY):  # (one column at a time: cheaper)
            self.table[:, column] = math.nan
        self.flags = np.zeros((n, N_FLAGS), dtype=np.int64)
        self.params = np.zeros(N_PARAMS)
        self.draws = np.zeros((n, 2))
        #: The "retrace" return path's outward tracks: robot i's points are
        #: track[i, :track_len[i]] (grown by :meth:`reserve_track`; one point otherwise).
        self.track = np.zeros((n, 1, 2))
        self.track_len = np.zeros(n, dtype=np.int64)
        #: The step's work rows: the neighbour sums' (work[0]) and, for synchronous updates,
        #: the copy of ``near`` the sums read (work[1, :3]).
        self.work = np.empty((2, 4, n))
        #: Per-robot steps of launch, homecoming and shot (-1: not yet) and the cap flag.
        self.log = np.empty((n, N_LOG), dtype=np.int64)
        self.log.fill(-1)  # (np.full costs several times more on small arrays)
        self.log[:, L_CAPPED] = 0
        #: Traits logged with each shot, before the fear bump (NaN rows: not shot).
        self.shot_traits = np.empty((n, 3))
        self.shot_traits.fill(math.nan)
        #: Mean courage of the active robots when k were left (index k; NaN: not seen).
        self.courage_left = np.empty(n + 1)
        self.courage_left.fill(math.nan)
        self._bind_views()

    def _bind_views(self) -> None:
        self.traits = self.table[:, C_TRAITS : C_TRAITS + 3]
        self.mask = self.near[2]
        self.state = self.flags[:, F_STATE]
        self.adaptive = self.flags[:, F_ADAPTIVE]
        self.action = self.flags[:, F_ACTION]

    #: Attributes that are views of the swarm's arrays (the named views below included).
    _VIEWS = ("traits", "mask", "state", "adaptive", "action", "rewards", "prev_rewards",
              "f_max", "p_uphill", "p_high_risk", "utility", "estimate")  # fmt: skip

    def __getstate__(self) -> dict[str, Any]:
        # numpy pickles (and deep-copies) a view as an array of its own: the views are
        # left out and made again of the loaded arrays
        return {k: v for k, v in self.__dict__.items() if k not in self._VIEWS}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._bind_views()

    # The other named views of the table, made when first read (the kernels read the table).
    rewards = _view("table", slice(C_REWARD, C_REWARD + 3))
    prev_rewards = _view("table", slice(C_PREV, C_PREV + 3))
    f_max = _view("table", C_FMAX)
    p_uphill = _view("table", C_PUP)
    p_high_risk = _view("table", C_PHIGH)
    utility = _view("table", C_UTILITY)
    estimate = _view("table", slice(C_EST_X, C_EST_Y + 1))

    def bind_positions(self, positions: np.ndarray) -> None:
        """Make ``positions`` (the space's ``(n, 2)`` agent_positions) the swarm's."""
        if positions.shape != (self.n, 2):
            raise ValueError(f"positions must have shape ({self.n}, 2); got {positions.shape}")
        self.positions = positions

    @property
    def active(self) -> np.ndarray:
        """Boolean mask of the robots out looking for the target."""
        return self.state == ACTIVE

    def reserve_track(self, points: int) -> None:
        """Room for ``points`` track points per robot (doubling, contents kept)."""
        cap = self.track.shape[1]
        if points > cap:
            track = np.zeros((self.n, max(points, 2 * cap), 2))
            track[:, :cap] = self.track
            self.track = track

    def step(self) -> tuple[int, int, int]:
        """One compiled step over the current draws: (robots shot, arrived home, active)."""
        if self.params[P_STRAIGHT] == 0.0:  # a track may grow by one point in this step
            self.reserve_track(int(self.track_len.max()) + 1)
        return tracking_step(
            self.params,
            self.positions,
            self.near,
            self.table,
            self.flags,
            self.draws,
            self.track,
            self.track_len,
            self.work,
        )


# ---- a vectorisable exponential ------------------------------------------------------------
@intrinsic
def _float_from_bits(typingctx, bits):
    """Reinterpret an int64 as the float64 with the same bits."""
    sig = types.float64(types.int64)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return sig, codegen


_LOG2E = 1.4426950408889634
_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10


@njit(inline="always", cache=True, error_model="numpy")
def vexp(x: float) -> float:
    """e^x in plain arithmetic (about 2 ulp), 0 below -708 and capped at e^709.

    llvmlite has no vector math library, so ``math.exp`` stays a scalar call; this one
    (range reduction by ln 2, Taylor polynomial of degree 13 on |r| <= ln2 / 2, exponent
    built from bits) lets LLVM vectorise the pair loops. It is also used for every scalar
    exponential of the kernel: glibc's ``exp`` picks an FMA or a plain build per CPU, which
    can differ in the last bit; this arithmetic is the same everywhere.
    """
    xc = min(max(x, -708.0), 709.0)
    k = math.floor(xc * _LOG2E + 0.5)
    r = xc - k * _LN2_HI - k * _LN2_LO
    p = 1.0 / 6227020800.0
    p = p * r + 1.0 / 479001600.0
    p = p * r + 1.0 / 39916800.0
    p = p * r + 1.0 / 3628800.0
    p = p * r + 1.0 / 362880.0
    p = p * r + 1.0 / 40320.0
    p = p * r + 1.0 / 5040.0
    p = p * r + 1.0 / 720.0
    p = p * r + 1.0 / 120.0
    p = p * r + 1.0 / 24.0
    p = p * r + 1.0 / 6.0
    p = p * r + 0.5
    p = p * r + 1.0
    p = p * r + 1.0
    scale = _float_from_bits((np.int64(k) + 1023) << 52)
    return p * scale if x >= -708.0 else 0.0


#: Largest 1 / (2 sigma_R^2) for which cooperation_sums shares one exponential per pair.
KR_SHARED_EXP = 160.0


# ---- the O(N) neighbour sums ------------------------------------------------------------------
# Each sum is two passes: the pair terms, one per robot, into work rows (a loop without a
# reduction, which LLVM vectorises as it is), then :func:`fixed_sum` over them. No fastmath
# (no reassociation, no fused multiply-add), so a sum has the same bits on every x86-64 CPU
# and numba target (NUMBA_CPU_NAME=generic included), whatever the SIMD width.
@njit(error_model="numpy", **NO_REFCOUNTS)
def fixed_sum(a):
    """sum(a) in four interleaved partial sums, lane j % 4, added as ((0 + 1) + (2 + 3)),
    then the last len(a) % 4 terms in order: a fixed order on every CPU."""
    n = a.shape[0]
    body = n - n % 4
    s0 = s1 = s2 = s3 = 0.0
    for j in range(0, body, 4):
        s0 += a[j]
        s1 += a[j + 1]
        s2 += a[j + 2]
        s3 += a[j + 3]
    total = (s0 + s1) + (s2 + s3)
    for j in range(body, n):
        total += a[j]
    return total


@njit(error_model="numpy", **NO_REFCOUNTS)
def neighbour_gradient(near, px, py, kr, w):
    """sum_j w_j (p_j - p) with w_j = mask_j e^{-kr |p_j - p|^2}.  # eq. (38)

    Times A_R / sigma_R^2 the sum is sum_j grad R_j(p). The weights are left in ``w[0]`` for
    :func:`cooperation_sums`; ``w[1]``, ``w[2]`` are work rows. The caller has zeroed its
    own mask entry.
    """
    xs, ys, mask = near[0], near[1], near[2]
    weight, tx, ty = w[0], w[1], w[2]
    for j in range(xs.shape[0]):
        dx = xs[j] - px
        dy = ys[j] - py
        wj = vexp(-kr * (dx * dx + dy * dy)) * mask[j]
        weight[j] = wj
        tx[j] = wj * dx
        ty[j] = wj * dy
    return fixed_sum(tx), fixed_sum(ty)


@njit(error_model="numpy", **NO_REFCOUNTS)
def cooperation_sums(near, px, py, ux, uy, kr, w):
    """E3 sums for uphill and downhill: sum_j grad R_j(p +- u) . (+-u), unscaled.

    With d_j = p_j - p, s_j = d_j . u and b_j = 2 kr s_j, the weight at p +- u is
    e^{-kr |d_j -+ u|^2} = w_j e^{+-b_j} e^{-kr |u|^2} (w_j the weight at p, left in ``w[0]``
    by :func:`neighbour_gradient`), and grad R_j(p +- u) . (+-u) is proportional to it
    times (+-s_j - |u|^2). Returns sum_j (weight at p + u) (b_j - q) and
    -sum_j (weight at p - u) (b_j + q), q = 2 kr |u|^2; times A_R / (sigma_R^2 2 kr)
    they are the two E3 of eq. (38).
    """
    xs, ys, mask = near[0], near[1], near[2]
    weight, up, down = w[0], w[1], w[2]
    k2 = 2.0 * kr
    uu = ux * ux + uy * uy
    q = k2 * uu
    if kr <= KR_SHARED_EXP:
        # the weights w_j of neighbour_gradient times e^{+-b_j}, and the common factor
        # e^{-kr |u|^2} outside the sums: one more exponential per pair. Exact while
        # |b| <= 700 wherever w_j is not negligible, i.e. 2 sqrt(745 kr) < 700
        for j in range(xs.shape[0]):
            b = k2 * ((xs[j] - px) * ux + (ys[j] - py) * uy)
            e = vexp(min(max(b, -700.0), 700.0))
            up[j] = weight[j] * e * (b - q)
            down[j] = weight[j] / e * (b + q)
        c = vexp(-kr * uu)
        return fixed_sum(up) * c, -(fixed_sum(down) * c)
    for j in range(xs.shape[0]):  # sharp robot fields (sigma_R < 0.055): own exponents
        dx = xs[j] - px
        dy = ys[j] - py
        a = -kr * (dx * dx + dy * dy + uu)
        b = k2 * (dx * ux + dy * uy)
        up[j] = mask[j] * vexp(a + b) * (b - q)
        down[j] = mask[j] * vexp(a - b) * (b + q)
    return fixed_sum(up), -fixed_sum(down)


@njit(error_model="numpy", **NO_REFCOUNTS)
def cooperation_forms(near, px, py, ux, uy, kr, norm, w):
    """E3 read off the neighbours' fields at p + u and p - u without the dot product:
    (|sum_j w_j+ (p_j - p - u)|, |sum_j w_j- (p_j - p + u)|) with ``norm``, times
    A_R / sigma_R^2 the norms |sum_j grad R_j(p +- u)|; else (sum_j w_j+, sum_j w_j-), times
    A_R the fields sum_j R_j(p +- u), w_j+- = mask_j e^{-kr |p_j - p -+ u|^2}.  # eq. (38)

    Work rows ``w[0..3]``; own exponentials (two per pair): only the non-default
    Reading.e3_form take this path.
    """
    xs, ys, mask = near[0], near[1], near[2]
    n = xs.shape[0]
    ax, ay, bx, by = px + ux, py + uy, px - ux, py - uy
    if norm:
        for j in range(n):
            dx = xs[j] - ax
            dy = ys[j] - ay
            wu = mask[j] * vexp(-kr * (dx * dx + dy * dy))
            w[0, j] = wu * dx
            w[1, j] = wu * dy
            dx = xs[j] - bx
            dy = ys[j] - by
            wd = mask[j] * vexp(-kr * (dx * dx + dy * dy))
            w[2, j] = wd * dx
            w[3, j] = wd * dy
        up = math.hypot(fixed_sum(w[0]), fixed_sum(w[1]))
        return up, math.hypot(fixed_sum(w[2]), fixed_sum(w[3]))
    for j in range(n):
        dx = xs[j] - ax
        dy = ys[j] - ay
        w[0, j] = mask[j] * vexp(-kr * (dx * dx + dy * dy))
        dx = xs[j] - bx
        dy = ys[j] - by
        w[1, j] = mask[j] * vexp(-kr * (dx * dx + dy * dy))
    return fixed_sum(w[0]), fixed_sum(w[1])


@njit(error_model="numpy", **NO_REFCOUNTS)
def count_near(near, flags, i, px, py, r2):
    """Other active robots closer than sqrt(r2) to (px, py) (the shielding count)."""
    xs, ys = near[0], near[1]
    count = 0
    for j in range(xs.shape[0]):
        if j != i and flags[j, F_STATE] == ACTIVE:
            dx = xs[j] - px
            dy = ys[j] - py
            if dx * dx + dy * dy < r2:
                count += 1
    return count


# ---- one robot ----------------------------------------------------------------------------------
@njit(error_model="numpy", **NO_REFCOUNTS)
def target_field(par, px, py):
    """T and grad T at (px, py).  # eq. (37)"""
    dx = par[P_TX] - px
    dy = par[P_TY] - py
    t = par[P_TK] * vexp(-(dx * dx + dy * dy) * par[P_KT])
    c = t * 2.0 * par[P_KT]
    return t, dx * c, dy * c


@njit(error_model="numpy", **NO_REFCOUNTS)
def shot_probability(par, near, flags, i, px, py, tgx, tgy, rgx, rgy, f_max):
    """P(shot) at (px, py): f T/K ("field") or eq. (46)-(47) ("gradient"), shielded.

    ``rgx, rgy`` is sum_j grad R_j at the point. Shielding divides by 1 + s n_near, n_near
    the other active robots within 2 sigma_R of the point (Reading.shielding).
    """
    if par[P_SHOT_GRADIENT] == 0.0:
        dx = par[P_TX] - px
        dy = par[P_TY] - py
        p = par[P_SHOT_F] * vexp(-(dx * dx + dy * dy) * par[P_KT])
    elif f_max <= 0.0:
        return 0.0
    else:  # eq. (46)-(47)
        c = par[P_SHOT_C]
        p = par[P_SHOT_F] * math.hypot(tgx - c * rgx, tgy - c * rgy) / f_max
    if par[P_SHIELD] > 0.0:
        p = p / (1.0 + par[P_SHIELD] * count_near(near, flags, i, px, py, par[P_NEAR2]))
    return p


@njit(error_model="numpy", **NO_REFCOUNTS)
def expected_utilities(par, p1, j_up, j_down):
    """(U(alpha1), U(alpha2)): Table 5's expected payoff against nature, P(theta1) = p1,
    times J ("product", as eq. 35 is written) or plus J (Reading.utility_form
    "additive").  # eq. (35)"""
    pay_up = par[P_PAYOFF] * p1 + par[P_PAYOFF + 1] * (1.0 - p1)
    pay_down = par[P_PAYOFF + 2] * p1 + par[P_PAYOFF + 3] * (1.0 - p1)
    if par[P_ADDITIVE] != 0.0:
        return pay_up + j_up, pay_down + j_down
    return pay_up * j_up, pay_down * j_down


@njit(error_model="numpy", **NO_REFCOUNTS)
def _project(gx, gy, ux, uy, raw, floor):
    """g . u, as a direction cosine (g / |g|) . u or raw; 0 when |g| <= floor."""
    dot = gx * ux + gy * uy
    if raw:
        return dot
    n = math.hypot(gx, gy)
    return dot / n if n > floor else 0.0


@njit(error_model="numpy", **NO_REFCOUNTS)
def explore(par, pos, near, src, table, flags, draws, track, track_len, i, w):
    """One pass of Algorithm 4, steps 6-11 and 14-15, for active robot i.

    Leaves the rewards of the chosen action in the table (the traits adapt after all robots
    moved, :func:`adapt_traits`), moves the robot, and flags it when shot. The neighbour
    sums and the shielding count read ``src``: ``near`` itself (sequential updates, the
    others' positions as moved so far) or the step's starting copy of it (synchronous).
    """
    px = near[0, i]
    py = near[1, i]
    g1 = table[i, C_TRAITS]
    g2 = table[i, C_TRAITS + 1]
    g3 = table[i, C_TRAITS + 2]
    raw = par[P_RAW] != 0.0

    # Steps 6-7: the target's gradient and the sum of the others' (eq. 37-38).
    t, tgx, tgy = target_field(par, px, py)
    f_max = max(table[i, C_FMAX], t)
    table[i, C_FMAX] = f_max
    kr = par[P_KR]
    sync = par[P_SYNC] != 0.0
    src[2, i] = 0.0  # a robot is not its own neighbour
    sx, sy = neighbour_gradient(src, px, py, kr, w)
    rgx = sx * par[P_CGRAD]
    rgy = sy * par[P_CGRAD]
    if par[P_FMAX_TOTAL] != 0.0:  # F_max of the total field T + sum_j R_j (eq. 37-38)
        f_max = max(f_max, t + par[P_AR] * fixed_sum(w[0]))
        table[i, C_FMAX] = f_max

    # Step 11 (needed by step 9): uphill and downhill unit vectors (eq. 39-40).
    vx = tgx + par[P_DIR_SIGN] * rgx  # the sign is 1 as eq. (39) is written
    vy = tgy + par[P_DIR_SIGN] * rgy
    nv = math.hypot(vx, vy)
    moving = nv > par[P_FLOOR_R]
    ux = vx / nv if moving else 0.0
    uy = vy / nv if moving else 0.0

    # Step 8: probability of the high-risk state (eq. 41-42, or the field ratio of eq. 33),
    # truncated to [0, 1]; the robots' sign is -1 as eq. (41) is written.
    if f_max <= 0.0:
        ratio = 0.0
    elif par[P_PHIGH_FIELD] != 0.0:
        ratio = t / f_max  # eq. (33)
    else:
        ratio = math.hypot(tgx - par[P_RATIO_SIGN] * rgx, tgy - par[P_RATIO_SIGN] * rgy) / f_max
    p1 = min(max(ratio - g1 + g2 + g3, 0.0), 1.0)

    # Step 9: rewards of each trait for each action.
    e1 = _project(tgx, tgy, ux, uy, raw, par[P_FLOOR_T])
    e2 = _project(rgx, rgy, ux, uy, raw, par[P_FLOOR_R])
    e3_up = 0.0
    e3_down = 0.0
    if moving and par[P_E3FORM] == E3_DOT:  # sum_j grad R_j(p +- u) . (+-u)
        up, down = cooperation_sums(src, px, py, ux, uy, kr, w)
        c = par[P_CGRAD] * par[P_E3SCALE] / (2.0 * kr)
        e3_up = up * c
        e3_down = down * c
    elif moving:  # |sum_j grad R_j(p +- u)| or sum_j R_j(p +- u)
        up, down = cooperation_forms(src, px, py, ux, uy, kr, par[P_E3FORM] == E3_NORM, w)
        e3_up = up * par[P_E3C]
        e3_down = down * par[P_E3C]

    # Step 10: utilities, eq. (35) with Table 5; eq. (3) inside.
    j_up = g1 * e1 + g2 * e2 + g3 * e3_up
    j_down = -g1 * e1 - g2 * e2 + g3 * e3_down
    u_up, u_down = expected_utilities(par, p1, j_up, j_down)

    # Step 11: P(uphill) by eq. (43) (the logistic form of abm.choice), then draw.
    p_up = 0.5 * (1.0 + math.tanh(0.5 * (u_up - u_down)))
    uphill = draws[i, 0] < p_up
    table[i, C_PHIGH] = p1
    table[i, C_PUP] = p_up
    flags[i, F_ACTION] = UPHILL if uphill else DOWNHILL
    table[i, C_UTILITY] = u_up if uphill else u_down
    sign = 1.0 if uphill else -1.0
    table[i, C_REWARD] = sign * e1
    table[i, C_REWARD + 1] = sign * e2
    table[i, C_REWARD + 2] = e3_up if uphill else e3_down
    flags[i, F_ACTED] = 1

    # Steps 14-15: the enemy shoots (eq. 46-47 as read), before or after the move.
    draw_shot = draws[i, 1]
    if par[P_AFTER_MOVE] == 0.0:
        if draw_shot < shot_probability(par, src, flags, i, px, py, tgx, tgy, rgx, rgy, f_max):
            _shoot(near, table, flags, i, px, py)
            if sync:  # seen where it stood at the step's start by the robots after it
                src[2, i] = 1.0
            return
    nx = px + sign * ux * par[P_SPEED]  # speed 1 unit per step
    ny = py + sign * uy * par[P_SPEED]
    _place(pos, near, i, nx, ny)
    flags[i, F_MOVED] = 1
    if par[P_STRAIGHT] == 0.0:  # "retrace": remember the outward track
        k = track_len[i]
        track[i, k, 0] = nx
        track[i, k, 1] = ny
        track_len[i] = k + 1
    if par[P_AFTER_MOVE] != 0.0:
        if par[P_SHOT_GRADIENT] != 0.0:  # eq. (46)-(47) at the new point
            t2, tgx, tgy = target_field(par, nx, ny)
            f_max = max(f_max, t2)
            table[i, C_FMAX] = f_max
            sx, sy = neighbour_gradient(src, nx, ny, kr, w)
            rgx = sx * par[P_CGRAD]
            rgy = sy * par[P_CGRAD]
            if par[P_FMAX_TOTAL] != 0.0:
                f_max = max(f_max, t2 + par[P_AR] * fixed_sum(w[0]))
                table[i, C_FMAX] = f_max
        if draw_shot < shot_probability(par, src, flags, i, nx, ny, tgx, tgy, rgx, rgy, f_max):
            _shoot(near, table, flags, i, nx, ny)
            if sync:
                src[2, i] = 1.0
            return
    near[2, i] = 1.0  # a neighbour again for the robots after it
    src[2, i] = 1.0


@njit(error_model="numpy", **NO_REFCOUNTS)
def _place(pos, near, i, x, y):
    pos[i, 0] = x
    pos[i, 1] = y
    near[0, i] = x
    near[1, i] = y


@njit(error_model="numpy", **NO_REFCOUNTS)
def _shoot(near, table, flags, i, x, y):
    """Shot at (x, y): its estimate; it heads home and no longer counts as a neighbour."""
    flags[i, F_STATE] = RETURNING
    flags[i, F_SHOT] = 1
    near[2, i] = 0.0
    table[i, C_EST_X] = x
    table[i, C_EST_Y] = y


@njit(error_model="numpy", **NO_REFCOUNTS)
def head_home_straight(par, pos, near, flags, i):
    """A straight leg home at speed 1, arriving within HOME_TOL of one step."""
    x = near[0, i]
    y = near[1, i]
    dist = math.hypot(x, y)
    speed = par[P_SPEED]
    if dist <= speed * (1.0 + HOME_TOL):
        _place(pos, near, i, 0.0, 0.0)
        flags[i, F_STATE] = HOME
        flags[i, F_ARRIVED] = 1
    else:
        _place(pos, near, i, x - x * (speed / dist), y - y * (speed / dist))


@njit(error_model="numpy", **NO_REFCOUNTS)
def head_home_retrace(par, pos, near, flags, track, track_len, i):
    """Step back to the previous point of the outward track (the base when none is left);
    a track point within HOME_TOL of one step from the base is the base."""
    k = track_len[i] - 1
    x = track[i, k - 1, 0] if k > 0 else 0.0
    y = track[i, k - 1, 1] if k > 0 else 0.0
    if math.hypot(x, y) <= HOME_TOL * par[P_SPEED]:
        x = 0.0
        y = 0.0
    _place(pos, near, i, x, y)
    track_len[i] = max(k, 0)
    if x == 0.0 and y == 0.0:
        track_len[i] = 0
        flags[i, F_STATE] = HOME
        flags[i, F_ARRIVED] = 1


@njit(error_model="numpy", **NO_REFCOUNTS)
def set_on_simplex(table, i, g0, g1, g2):
    """Robot i's traits g / sum(g) for non-negative g (uniform if all zero).  # eq. (4)"""
    total = g0 + g1 + g2
    if total > 0.0:
        table[i, C_TRAITS] = g0 / total
        table[i, C_TRAITS + 1] = g1 / total
        table[i, C_TRAITS + 2] = g2 / total
    else:
        for k in range(3):
            table[i, C_TRAITS + k] = 1.0 / 3.0


@njit(error_model="numpy", **NO_REFCOUNTS)
def adapt_traits(par, table, flags):
    """Steps 12-13 for every robot that moved: eq. (26) or (45), then eq. (44) and (4)
    (clip at 0, renormalise; eq. 44 alone with Reading.renormalise off).

        A robot's traits are read by no one but itself, so adapting them all after the
        sequential moves gives exactly what adapting each in its own turn gives.
    """
    eta = par[P_ETA]
    tol = par[P_TOL]
    clip = par[P_CLIP]
    for i in range(table.shape[0]):
        if flags[i, F_ACTED] == 0:
            continue
        update = flags[i, F_ADAPTIVE] != 0 and (
            par[P_SKIP_FIRST] == 0.0 or flags[i, F_HAS_PREV] != 0
        )
        if update:
            d0 = table[i, C_REWARD] - table[i, C_PREV]
            d1 = table[i, C_REWARD + 1] - table[i, C_PREV + 1]
            d2 = table[i, C_REWARD + 2] - table[i, C_PREV + 2]
            if par[P_DELTA_DEN] != 0.0:  # eq. (26)
                den = d0 + d1 + d2
            else:  # eq. (45)
                den = table[i, C_REWARD] + table[i, C_REWARD + 1] + table[i, C_REWARD + 2]
            ok = abs(den) >= tol
            s0 = min(max(d0 / den if ok else 0.0, -clip), clip)
            s1 = min(max(d1 / den if ok else 0.0, -clip), clip)
            s2 = min(max(d2 / den if ok else 0.0, -clip), clip)
            if par[P_RENORM] != 0.0:
                g0 = max(table[i, C_TRAITS] + eta * s0, 0.0)  # eq. (44), then eq. (4)
                g1 = max(table[i, C_TRAITS + 1] + eta * s1, 0.0)
                g2 = max(table[i, C_TRAITS + 2] + eta * s2, 0.0)
                set_on_simplex(table, i, g0, g1, g2)
            else:  # eq. (44) alone
                table[i, C_TRAITS] += eta * s0
                table[i, C_TRAITS + 1] += eta * s1
                table[i, C_TRAITS + 2] += eta * s2
        for k in range(3):
            table[i, C_PREV + k] = table[i, C_REWARD + k]
        flags[i, F_HAS_PREV] = 1


@njit(error_model="numpy", **NO_REFCOUNTS)
def tracking_step(par, pos, near, table, flags, draws, track, track_len, work):
    """Algorithm 4, steps 5-16: every robot in turn, then the traits adapt.

    Active robots explore; returning robots head home, in a straight line or back along
    their track (Reading.return_path). Returns (robots shot, arrived home, active).
    """
    n = pos.shape[0]
    w = work[0]  # work rows of the neighbour sums
    for j in range(n):  # positions set between steps are seen
        near[0, j] = pos[j, 0]
        near[1, j] = pos[j, 1]
    src = near  # what the sums read: near itself, or its copy at the step's start
    if par[P_SYNC] != 0.0:
        src = work[1]
        for r in range(3):
            for j in range(n):
                src[r, j] = near[r, j]
    straight = par[P_STRAIGHT] != 0.0
    for i in range(n):
        flags[i, F_ACTED] = 0
        flags[i, F_SHOT] = 0
        flags[i, F_ARRIVED] = 0
        flags[i, F_MOVED] = 0
    for i in range(n):
        s = flags[i, F_STATE]
        if s == ACTIVE:
            explore(par, pos, near, src, table, flags, draws, track, track_len, i, w)
        elif s == RETURNING:
            if straight:
                head_home_straight(par, pos, near, flags, i)
            else:
                head_home_retrace(par, pos, near, flags, track, track_len, i)
    adapt_traits(par, table, flags)
    shot = arrived = active = 0
    for i in range(n):
        shot += flags[i, F_SHOT]
        arrived += flags[i, F_ARRIVED]
        active += flags[i, F_STATE] == ACTIVE
    return shot, arrived, active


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
    if par[P_STRAIGHT] == 0.0:  # "retrace": the track starts at the base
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
    n_shots, draw_fn, draw_state,
):  # fmt: skip
    """One step of :func:`run_mission`: the step's ``draws`` (drawn here from the model's
    Generator as ``rng.random(out=draws)`` would, through the ``draw_fn`` and ``draw_state``
    of :func:`abm.bitgen.next_double_address`; given, when ``draw_fn`` is 0), then
    :func:`tracking_step` and this time's events in Mesa's order (the shot robots' and
    homecomings' steps, the courage with k robots left, the launch event at this time, the
    step cap, each shot logged after the adaptation with its fear bump, the end when all are
    home) and the collection into ``rows[k_row]`` and ``blocks[k_block]`` when due. The
    model's step path calls it once per ``step()``, with the collector's arrays.

    Returns (shots logged in ``shots`` so far, whether it collected).
    """
    n = pos.shape[0]
    every = mission[M_COLLECT_EVERY]
    if draw_fn != 0:
        fill_uniform(draws, draw_fn, draw_state)
    n_shot, _, n_active = tracking_step(par, pos, near, table, flags, draws, track, track_len, work)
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
                    bump_fear(table, i, fear_bump, par[P_RENORM] != 0.0)
    if mission[M_HOME] == n:
        end_mission(flags, log, mission)
    if (every != 0 and t % every == 0) or last:
        observe_swarm(pos, table, flags, mission[M_HOME], radius, rows[k_row], blocks[k_block])
        return n_shots, True
    return n_shots, False


@njit(error_model="numpy", **NO_REFCOUNTS)
def counted_step(
    par, pos, near, table, flags, draws, track, track_len, work, log, shot_traits,
    courage_left, courageous, mission, fear_bump, radius, rows, blocks, k_row, k_block, shots,
    n_shots, draw_fn, draw_state, steps, launched, home, active, next_launch, every,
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
        par, pos, near, table, flags, draws, track, track_len, work, log, shot_traits,
        courage_left, courageous, mission, fear_bump, radius, rows, blocks, k_row, k_block,
        shots, n_shots, draw_fn, draw_state,
    )  # fmt: skip
    return (
        n_shots, collected, mission[M_LAUNCHED], mission[M_HOME], mission[M_ACTIVE],
        mission[M_RUNNING], mission[M_TOTAL_TIME], mission[M_NEXT_LAUNCH],
    )  # fmt: skip


#: The dtype and ndim of each array counted_step takes first (the model's _step_arrays).
_STEP_ARRAYS = (
    (np.float64, 1), (np.float64, 2), (np.float64, 2), (np.float64, 2), (np.int64, 2),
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
    par, pos, near, table, flags, draws, track, track_len, work, log, shot_traits,
    courage_left, courageous, mission, out,
):  # fmt: skip
    """step_table's vector into ``out`` if the shapes are counted_step's (else False)."""
    n, points = pos.shape[0], track.shape[1]
    if not (
        par.shape[0] == N_PARAMS and pos.shape[1] == 2 and near.shape == (3, n)
        and table.shape == (n, N_COLUMNS) and flags.shape == (n, N_FLAGS)
        and draws.shape == (n, 2) and track.shape == (n, points, 2)
        and track_len.shape[0] == n and work.shape == (2, 4, n) and log.shape == (n, N_LOG)
        and shot_traits.shape == (n, 3) and courage_left.shape[0] == n + 1
        and courageous.shape[0] == n and mission.shape[0] == N_MISSION
    ):  # fmt: skip
        return False
    out[0], out[1] = n, points
    out[2], out[3], out[4] = par.ctypes.data, pos.ctypes.data, near.ctypes.data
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
    draw_state, steps, launched, home, active, next_launch, every,
):  # fmt: skip
    """:func:`counted_step` with its first 14 arrays given by :func:`step_table`: numba's
    dispatcher types and unboxes one array instead of 14 (a step by ``model.step()`` pays
    that on every call)."""
    n, points = table[0], table[1]
    return counted_step(
        carray(_address(table[2]), (N_PARAMS,), np.float64),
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
        steps, launched, home, active, next_launch, every,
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
    par, pos, near, table, flags, draws, track, track_len, work, log, shot_traits,
    courage_left, courageous, draw_fn, draw_state, mission, limit, fear_bump, radius, rows,
    blocks, times, shots, n_shots,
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
    done yet).
    """
    straight = par[P_STRAIGHT] != 0.0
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
            n_shots, draw_fn, draw_state,
        )  # fmt: skip
        if collected:
            times[k] = mission[M_STEPS]
            k += 1
    return RUN_DONE, k, n_shots


# ---- the end-of-mission summary, compiled ---------------------------------------------------
#: Float entries of :func:`mission_summary`'s output, in order (the model names them).
S_BEST, S_MEAN_ERR = 0, 1
S_TRAITS = 2  # mean, std of courage, fear, cooperation at 2..7
S_COHESION = 8  # means of the four cohesion measures at 8..11
S_N_CAPPED, S_N_LAUNCHED = 12, 13
N_SUMMARY = 14


@njit(cache=True, error_model="numpy", **KEEPS_RUNTIME)
def _mean_std(values, n):
    """numpy's ``mean`` and ``std`` of values[:n] to the last bit (pairwise sums of the
    values and of the squared deviations, each divided by n)."""
    if n == 0:
        return math.nan, math.nan
    mean = pairwise_sum_range(values, 0, n) / n
    sq = np.empty(n)
    for i in range(n):
        d = values[i] - mean
        sq[i] = d * d
    return mean, math.sqrt(pairwise_sum_range(sq, 0, n) / n)


@njit(cache=True, error_model="numpy", **KEEPS_RUNTIME)
def mission_summary(table, log, shot_traits, shots, n_shots, tx, ty, rows, active, cohesion, out):
    """The end-of-mission numbers of ``TargetTrackingModel.mission_metrics`` into ``out``
    (S_* entries), as its numpy code computed them: the shots' location errors |estimate -
    target| (their best and mean), the mean and standard deviation of each trait over the
    launched robots (the traits logged with a shot, else the current ones), the mean of each
    cohesion column over the collections with two robots or more out (the collector's model
    ``rows``, read in place: ``active`` the index of its n_active column, ``cohesion`` those
    of the four cohesion columns), the capped and launched counts."""
    errors = np.empty(max(n_shots, 1))
    best = math.inf
    for s in range(n_shots):
        i = shots[s, 0]
        e = math.hypot(table[i, C_EST_X] - tx, table[i, C_EST_Y] - ty)  # abs of a complex
        errors[s] = e
        best = min(best, e)
    out[S_BEST] = best if n_shots else math.nan
    out[S_MEAN_ERR] = pairwise_sum_range(errors, 0, n_shots) / n_shots if n_shots else math.nan
    n = table.shape[0]
    col = np.empty(n)
    for k in range(3):
        m = 0
        for i in range(n):
            if log[i, L_LAUNCH] >= 0:
                logged = not math.isnan(shot_traits[i, 0])
                col[m] = shot_traits[i, k] if logged else table[i, C_TRAITS + k]
                m += 1
        out[S_TRAITS + 2 * k], out[S_TRAITS + 2 * k + 1] = _mean_std(col, m)
    n_rows = rows.shape[0]
    vals = np.empty(max(n_rows, 1))
    for c in range(cohesion.shape[0]):
        j = cohesion[c]
        m = 0
        for r in range(n_rows):
            if rows[r, active] >= 2:
                vals[m] = rows[r, j]
                m += 1
        out[S_COHESION + c] = pairwise_sum_range(vals, 0, m) / m if m else math.nan
    capped = 0
    launched = 0
    for i in range(n):
        capped += log[i, L_CAPPED]
        launched += log[i, L_LAUNCH] >= 0
    out[S_N_CAPPED] = capped
    out[S_N_LAUNCHED] = launched
