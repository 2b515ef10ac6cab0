"""Algorithm 4, steps 5-16, compiled: one robot's pass (fields, risk, rewards, utilities,
choice, move, shot), the legs home, the trait law, and :func:`tracking_step` over all robots.

``par`` is the kernel's named record (models/tracking/params.py), read by field name.
"""

from __future__ import annotations

import math

from numba import njit

from abm.kernels import NO_REFCOUNTS
from models.tracking.layout import (
    ACTIVE,
    C_EST_X,
    C_EST_Y,
    C_FMAX,
    C_PHIGH,
    C_PREV,
    C_PUP,
    C_REWARD,
    C_TRAITS,
    C_UTILITY,
    DOWNHILL,
    F_ACTED,
    F_ACTION,
    F_ADAPTIVE,
    F_ARRIVED,
    F_HAS_PREV,
    F_MOVED,
    F_SHOT,
    F_STATE,
    HOME,
    HOME_TOL,
    RETURNING,
    UPHILL,
)  # fmt: skip
from models.tracking.reading import E3_DOT, E3_NORM
from models.tracking.sums import (
    cooperation_forms,
    cooperation_sums,
    count_near,
    fixed_sum,
    neighbour_gradient,
    vexp,
)  # fmt: skip


# ---- one robot ----------------------------------------------------------------------------------
@njit(error_model="numpy", **NO_REFCOUNTS)
def target_field(par, px, py):
    """T and grad T at (px, py).  # eq. (37)"""
    dx = par.tx - px
    dy = par.ty - py
    t = par.tk * vexp(-(dx * dx + dy * dy) * par.kt)
    c = t * 2.0 * par.kt
    return t, dx * c, dy * c


@njit(error_model="numpy", **NO_REFCOUNTS)
def shot_probability(par, near, flags, i, px, py, tgx, tgy, rgx, rgy, f_max):
    """P(shot) at (px, py): f T/K ("field") or eq. (46)-(47) ("gradient"), shielded.

    ``rgx, rgy`` is sum_j grad R_j at the point. Shielding divides by 1 + s n_near, n_near
    the other active robots within 2 sigma_R of the point (Reading.shielding).
    """
    if not par.shot_gradient:
        dx = par.tx - px
        dy = par.ty - py
        p = par.shot_f * vexp(-(dx * dx + dy * dy) * par.kt)
    elif f_max <= 0.0:
        return 0.0
    else:  # eq. (46)-(47)
        c = par.shot_c
        p = par.shot_f * math.hypot(tgx - c * rgx, tgy - c * rgy) / f_max
    if par.shield > 0.0:
        p = p / (1.0 + par.shield * count_near(near, flags, i, px, py, par.near2))
    return p


@njit(error_model="numpy", **NO_REFCOUNTS)
def expected_utilities(par, p1, j_up, j_down):
    """(U(alpha1), U(alpha2)): Table 5's expected payoff against nature, P(theta1) = p1,
    times J ("product", as eq. 35 is written) or plus J (Reading.utility_form
    "additive").  # eq. (35)"""
    pay_up = par.a11 * p1 + par.a12 * (1.0 - p1)
    pay_down = par.a21 * p1 + par.a22 * (1.0 - p1)
    if par.additive:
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
def explore(par, pos, near, src, table, flags, draws, track, track_len, i, w, pool=None):
    """One pass of Algorithm 4, steps 6-11 and 14-15, for active robot i.

    Leaves the rewards of the chosen action in the table (the traits adapt after all robots
    moved, :func:`adapt_traits`), moves the robot, and flags it when shot. The neighbour
    sums and the shielding count read ``src``: ``near`` itself (sequential updates, the
    others' positions as moved so far) or the step's starting copy of it (synchronous).
    ``pool``: None (one thread) or the arrays of the pair terms' thread pool
    (models/tracking/sums.py).
    """
    px = near[0, i]
    py = near[1, i]
    g1 = table[i, C_TRAITS]
    g2 = table[i, C_TRAITS + 1]
    g3 = table[i, C_TRAITS + 2]
    raw = par.raw

    # Steps 6-7: the target's gradient and the sum of the others' (eq. 37-38).
    t, tgx, tgy = target_field(par, px, py)
    f_max = max(table[i, C_FMAX], t)
    table[i, C_FMAX] = f_max
    kr = par.kr
    sync = par.sync
    src[2, i] = 0.0  # a robot is not its own neighbour
    sx, sy = neighbour_gradient(src, px, py, kr, w, pool)
    rgx = sx * par.cgrad
    rgy = sy * par.cgrad
    if par.fmax_total:  # F_max of the total field T + sum_j R_j (eq. 37-38)
        f_max = max(f_max, t + par.ar * fixed_sum(w[0]))
        table[i, C_FMAX] = f_max

    # Step 11 (needed by step 9): uphill and downhill unit vectors (eq. 39-40).
    vx = tgx + par.dir_sign * rgx  # the sign is 1 as eq. (39) is written
    vy = tgy + par.dir_sign * rgy
    nv = math.hypot(vx, vy)
    moving = nv > par.floor_r
    ux = vx / nv if moving else 0.0
    uy = vy / nv if moving else 0.0

    # Step 8: probability of the high-risk state (eq. 41-42, or the field ratio of eq. 33),
    # truncated to [0, 1]; the robots' sign is -1 as eq. (41) is written.
    if f_max <= 0.0:
        ratio = 0.0
    elif par.phigh_field:
        ratio = t / f_max  # eq. (33)
    else:
        ratio = math.hypot(tgx - par.ratio_sign * rgx, tgy - par.ratio_sign * rgy) / f_max
    p1 = min(max(ratio - g1 + g2 + g3, 0.0), 1.0)

    # Step 9: rewards of each trait for each action.
    e1 = _project(tgx, tgy, ux, uy, raw, par.floor_t)
    e2 = _project(rgx, rgy, ux, uy, raw, par.floor_r)
    e3_up = 0.0
    e3_down = 0.0
    if moving and par.e3_form == E3_DOT:  # sum_j grad R_j(p +- u) . (+-u)
        up, down = cooperation_sums(src, px, py, ux, uy, kr, w, pool)
        c = par.cgrad * par.e3scale / (2.0 * kr)
        e3_up = up * c
        e3_down = down * c
    elif moving:  # |sum_j grad R_j(p +- u)| or sum_j R_j(p +- u)
        norm = par.e3_form == E3_NORM
        up, down = cooperation_forms(src, px, py, ux, uy, kr, norm, w, pool)
        e3_up = up * par.e3c
        e3_down = down * par.e3c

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
    if not par.after_move:
        if draw_shot < shot_probability(par, src, flags, i, px, py, tgx, tgy, rgx, rgy, f_max):
            _shoot(near, table, flags, i, px, py)
            if sync:  # seen where it stood at the step's start by the robots after it
                src[2, i] = 1.0
            return
    nx = px + sign * ux * par.speed  # speed 1 unit per step
    ny = py + sign * uy * par.speed
    _place(pos, near, i, nx, ny)
    flags[i, F_MOVED] = 1
    if not par.straight:  # "retrace": remember the outward track
        k = track_len[i]
        track[i, k, 0] = nx
        track[i, k, 1] = ny
        track_len[i] = k + 1
    if par.after_move:
        if par.shot_gradient:  # eq. (46)-(47) at the new point
            t2, tgx, tgy = target_field(par, nx, ny)
            f_max = max(f_max, t2)
            table[i, C_FMAX] = f_max
            sx, sy = neighbour_gradient(src, nx, ny, kr, w, pool)
            rgx = sx * par.cgrad
            rgy = sy * par.cgrad
            if par.fmax_total:
                f_max = max(f_max, t2 + par.ar * fixed_sum(w[0]))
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
    speed = par.speed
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
    if math.hypot(x, y) <= HOME_TOL * par.speed:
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
    eta = par.eta
    tol = par.tol
    clip = par.clip
    for i in range(table.shape[0]):
        if flags[i, F_ACTED] == 0:
            continue
        update = flags[i, F_ADAPTIVE] != 0 and (not par.skip_first or flags[i, F_HAS_PREV] != 0)
        if update:
            d0 = table[i, C_REWARD] - table[i, C_PREV]
            d1 = table[i, C_REWARD + 1] - table[i, C_PREV + 1]
            d2 = table[i, C_REWARD + 2] - table[i, C_PREV + 2]
            if par.delta_den:  # eq. (26)
                den = d0 + d1 + d2
            else:  # eq. (45)
                den = table[i, C_REWARD] + table[i, C_REWARD + 1] + table[i, C_REWARD + 2]
            ok = abs(den) >= tol
            s0 = min(max(d0 / den if ok else 0.0, -clip), clip)
            s1 = min(max(d1 / den if ok else 0.0, -clip), clip)
            s2 = min(max(d2 / den if ok else 0.0, -clip), clip)
            if par.renorm:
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
def tracking_step(par, pos, near, table, flags, draws, track, track_len, work, pool=None):
    """Algorithm 4, steps 5-16: every robot in turn, then the traits adapt.

    Active robots explore; returning robots head home, in a straight line or back along
    their track (Reading.return_path). Returns (robots shot, arrived home, active).
    ``pool``: None, or the thread pool of each robot's pair terms (the same bits).
    """
    n = pos.shape[0]
    w = work[0]  # work rows of the neighbour sums
    for j in range(n):  # positions set between steps are seen
        near[0, j] = pos[j, 0]
        near[1, j] = pos[j, 1]
    src = near  # what the sums read: near itself, or its copy at the step's start
    if par.sync:
        src = work[1]
        for r in range(3):
            for j in range(n):
                src[r, j] = near[r, j]
    straight = par.straight
    for i in range(n):
        flags[i, F_ACTED] = 0
        flags[i, F_SHOT] = 0
        flags[i, F_ARRIVED] = 0
        flags[i, F_MOVED] = 0
    for i in range(n):
        s = flags[i, F_STATE]
        if s == ACTIVE:
            explore(par, pos, near, src, table, flags, draws, track, track_len, i, w, pool)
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


@njit(error_model="numpy", **NO_REFCOUNTS)
def swarm_step(params, pos, near, table, flags, draws, track, track_len, work, pool=None):
    """:func:`tracking_step` with the kernel's record as the one-element array holding it
    (what ``Swarm.step`` hands over: numba types an array faster than a record)."""
    par = params[0]
    return tracking_step(par, pos, near, table, flags, draws, track, track_len, work, pool)
