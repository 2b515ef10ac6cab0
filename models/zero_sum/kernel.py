"""The zero-sum game's array state and its compiled iteration (Algorithm 2, lines 8-15).

:class:`PlayerArrays` holds one player's vectors (traits, strategy, belief, counts) and
matrices; :class:`GameArrays` holds both players and the round's scalars. The model owns
it, each PlayerAgent views its player's arrays, and :func:`play` runs any number of
iterations over it in compiled code, writing the collected rows into the collector's
preallocated arrays.

Every operation repeats the plain numpy code's arithmetic in the same order, so the compiled
run is bit for bit the per-agent Python run (tests/models/zero_sum_reference.py), and the
same on every CPU: no product goes through BLAS (whose kernel, and so its rounding, OpenBLAS
picks per CPU at run time). A matrix-vector product is elementwise products summed in
numpy's pairwise order (``abm.games.matvec`` on the Python side), numba compiles without
fastmath (no fused multiply-add), and the draws are the model's own Generator's, drawn in
blocks (``rng.random((k, 2))`` gives the same numbers as 2k calls of ``rng.random()``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from abm.kernels import NO_REFCOUNTS, PAIRWISE_BLOCK, block_sum_inline, pairwise_sum_range
from abm.traits import shared_right_pseudo_inverse

# ---- the round's integers (GameArrays.ints) and floats (GameArrays.floats) ---------------
I_STEPS, I_OBSERVED, I_ACTION_A, I_ACTION_B = 0, 1, 2, 3
F_PAYOFF_B, F_TOTAL_B = 0, 1
#: Model columns before the per-strategy ones: iteration, payoff_b, mean_payoff_b,
#: exploitability, exploitability_q; then q and freq of each strategy of A, then of B.
N_LEAD_COLUMNS = 5
#: Agent columns: player (0 = A, 1 = B), action, reward, then the traits g1, g2, ...
N_AGENT_LEAD_COLUMNS = 3
NO_ACTION = -1
#: Positions of a player's arrays in the tuple the kernel takes (PlayerArrays.arrays).
TRAITS, MAPPING, REWARD_MAP, PAYOFF, RAW, STRATEGY, BELIEF = 0, 1, 2, 3, 4, 5, 6
COUNTS, FREQUENCY, VALUES, CDF, PRODUCTS, SEEN = 7, 8, 9, 10, 11, 12


class PlayerArrays:
    """One player's state as arrays, shared by its PlayerAgent and the kernel.

    ``payoff`` is the player's own payoff matrix (own strategies x the opponent's),
    ``mapping`` the matrix A of eq. (13), ``reward_map`` its right pseudo-inverse
    (eq. 14-15); ``raw_strategy`` is q = A gamma and ``strategy`` the distribution played.
    """

    def __init__(self, payoff: np.ndarray, mapping: np.ndarray, traits: np.ndarray) -> None:
        n_own, n_opp = payoff.shape
        self.payoff = payoff
        self.mapping = np.ascontiguousarray(mapping, dtype=float)
        # eq. (14)-(15), solved once per mapping in a process (abm.traits)
        self.reward_map = shared_right_pseudo_inverse(self.mapping)
        self.traits = np.array(traits, dtype=float)
        self.raw_strategy = np.zeros(n_own)
        self.strategy = np.zeros(n_own)
        self.belief = np.zeros(n_opp)  # empirical frequency of the opponent, eq. (12)
        self.seen = np.zeros(n_opp)  # how often each opponent action was seen (belief * n)
        self.action_counts = np.zeros(n_own)
        self.empirical_frequency = np.zeros(n_own)  # own actions so far (Table 3)
        #: work space of the kernel: M y or x^T M (best responses, exploitability), the CDF,
        #: the elementwise products of one row of a matrix-vector product
        self.values = np.zeros(n_own)
        self.cdf = np.zeros(n_own)
        self.products = np.zeros(max(n_own, n_opp, self.mapping.shape[1]))
        self.refresh_strategy()

    @property
    def arrays(self) -> tuple[np.ndarray, ...]:
        """The arrays in the order the kernel takes them (TRAITS, MAPPING, ... SEEN)."""
        return (
            self.traits,
            self.mapping,
            self.reward_map,
            self.payoff,
            self.raw_strategy,
            self.strategy,
            self.belief,
            self.action_counts,
            self.empirical_frequency,
            self.values,
            self.cdf,
            self.products,
            self.seen,
        )

    def refresh_strategy(self) -> None:
        """Recompute q = A gamma and the strategy played after the traits changed."""
        refresh_strategy(self.mapping, self.traits, self.raw_strategy, self.strategy, self.products)


class GameArrays:
    """Both players' arrays and the round's scalars: steps played, rounds observed, the
    last actions (``ints``), B's last payoff and its running total (``floats``)."""

    def __init__(self, a: PlayerArrays, b: PlayerArrays) -> None:
        self.a, self.b = a, b
        self.ints = np.array([0, 0, NO_ACTION, NO_ACTION], dtype=np.int64)
        self.floats = np.array([math.nan, 0.0])


# ---- one player's arithmetic --------------------------------------------------------------


@njit(cache=True, error_model="numpy", inline="always")
def row_dot(m, i, v, products):
    """Row i of M v (as abm.fixedmath.matvec), :func:`vec_dot`'s arithmetic on that row."""
    n = m.shape[1]
    if n < 8:  # numpy's pairwise sum of fewer than 8 is the plain sum from 0.0
        total = 0.0
        for k in range(n):
            total += m[i, k] * v[k]
        return total
    for k in range(n):
        products[k] = m[i, k] * v[k]
    return fixed_sum(products, n)


@njit(cache=True, error_model="numpy", inline="always")
def col_dot(v, m, j, products):
    """Column j of v^T M (as abm.fixedmath.vecmat): :func:`vec_dot` of that column (a view,
    off the iteration's path: only the collection's exploitability uses it)."""
    return vec_dot(m[:, j], v, products)


@njit(cache=True, error_model="numpy", inline="always")
def vec_dot(u, v, products):
    """u . v: the products u_i v_i summed in numpy's pairwise order (as
    abm.fixedmath.fixed_dot), the same bits on every CPU; ``products`` is work space."""
    n = u.shape[0]
    if n < 8:  # numpy's pairwise sum of fewer than 8 is the plain sum from 0.0
        total = 0.0
        for i in range(n):
            total += u[i] * v[i]
        return total
    for i in range(n):
        products[i] = u[i] * v[i]
    return fixed_sum(products, n)


@njit(cache=True, error_model="numpy", inline="always")
def fixed_sum(a, n):
    """sum(a[:n]) in numpy's pairwise order; a single block (n <= 128) compiled in place."""
    if n <= PAIRWISE_BLOCK:
        return block_sum_inline(a, 0, n)
    return pairwise_sum_range(a, 0, n)


@njit(cache=True, error_model="numpy", inline="always")
def matvec(m, v, out, products):
    """out = M v, row by row (:func:`row_dot`)."""
    for i in range(m.shape[0]):
        out[i] = row_dot(m, i, v, products)


@njit(cache=True, error_model="numpy", inline="always")
def refresh_strategy(mapping, traits, raw, strategy, products):
    """q = A gamma, then the strategy played: q clipped at zero and renormalised.  # eq. (13)

    All-zero clipped weights give the uniform distribution (abm.choice.as_distribution).
    """
    matvec(mapping, traits, raw, products)  # eq. (13)
    n = raw.shape[0]
    for i in range(n):
        strategy[i] = max(raw[i], 0.0)
    total = fixed_sum(strategy, n)
    for i in range(n):
        strategy[i] = strategy[i] / total if total > 0 else 1.0 / n


@njit(cache=True, error_model="numpy", inline="always")
def sample_index(uniform, probabilities, cdf):
    """One index drawn by inverse CDF from a uniform draw in [0, 1), as
    abm.choice.sample_index does with one ``rng.random()``.

    ``cdf`` receives the cumulative sums (numpy.cumsum's sequential order).
    """
    n = probabilities.shape[0]
    total = 0.0
    for i in range(n):
        total += probabilities[i]
        cdf[i] = total
    u = uniform * cdf[n - 1]
    i = 0
    while i < n and cdf[i] <= u:  # searchsorted(cdf, u, side="right")
        i += 1
    return min(i, n - 1)


@njit(cache=True, error_model="numpy", inline="always")
def best_response(payoff, seen, values, products):
    """Index of the pure best response to the belief, argmax M y.  # eq. (10)-(11)

    Taken over the opponent's action counts c = n y (the same argmax): with integer payoffs
    M c is exact, so exact ties, frequent in fictitious play, go to the lowest index instead
    of to rounding (docs/paper-notes.md). As numpy.argmax of abm.fixedmath.matvec(M, c), the
    Python side's best_response_row; ``values`` receives M c, ``products`` is work space.
    """
    matvec(payoff, seen, values, products)
    return first_argmax(values)


@njit(cache=True, error_model="numpy", inline="always")
def first_argmax(values):
    """numpy.argmax of a NaN-free vector: the first index of the maximum."""
    best = 0
    for i in range(1, values.shape[0]):
        if values[i] > values[best]:
            best = i
    return best


@njit(cache=True, error_model="numpy", inline="always")
def update_traits(traits, mapping, reward_map, payoff, raw, strategy, seen, values, products, eta):
    """gamma += eta (A^T (A A^T)^-1 beta - gamma), then the new strategy.  # eq. (5), (14)-(16)

    beta is the vertex of the best response, so A^T (A A^T)^-1 beta is that column of the
    reward map exactly (every other product is an exact zero).
    """
    br = best_response(payoff, seen, values, products)  # eq. (10)-(11)
    for k in range(traits.shape[0]):
        traits[k] = traits[k] + eta * (reward_map[k, br] - traits[k])  # eq. (5), (16)
    refresh_strategy(mapping, traits, raw, strategy, products)  # eq. (13)


@njit(cache=True, error_model="numpy", inline="always")
def observe(belief, seen, counts, frequency, n_observed, own_action, opponent_action):
    """Running average of the opponent's actions, their counts, the own counts.  # eq. (12)"""
    seen[opponent_action] += 1.0
    for j in range(belief.shape[0]):
        vertex = 1.0 if j == opponent_action else 0.0
        belief[j] += (vertex - belief[j]) / n_observed  # eq. (12)
    counts[own_action] += 1.0
    for i in range(counts.shape[0]):
        frequency[i] = counts[i] / n_observed


@njit(error_model="numpy", inline="always", **NO_REFCOUNTS)
def exploitability(payoff, x, y, my, xm, products):
    """V12 = V1 + V2 of Theorem 1 at strategies x (rows) and y (columns).  # eq. (22)-(25)

    ``my`` and ``xm`` receive M y and x^T M; ``products`` (at least max(m, n) long) is work
    space. The same arithmetic as abm.games.exploitability, bit for bit.
    """
    matvec(payoff, y, my, products)
    v1 = extreme(my, 1.0) - vec_dot(x, my, products)  # eq. (22)-(24)
    for j in range(xm.shape[0]):
        xm[j] = col_dot(x, payoff, j, products)
    v2 = vec_dot(y, xm, products) + extreme(xm, -1.0)  # eq. (25): ... - min(xm)
    return v1 + v2


@njit(cache=True, error_model="numpy", inline="always")
def extreme(values, sign):
    """values.max() for sign 1, -values.min() for sign -1 (numpy's: NaN if any is NaN)."""
    best = sign * values[0]
    for i in range(1, values.shape[0]):
        v = sign * values[i]
        if v > best or v != v:
            best = v
            if v != v:
                break
    return best


# ---- collection and the iteration ---------------------------------------------------------
@njit(error_model="numpy", inline="always", **NO_REFCOUNTS)
def record(ints, floats, payoff, pa, pb, row, block):
    """One collection: the model row and the two players' agent rows.

    Columns as the model's reporters: iteration, payoff_b, mean_payoff_b, exploitability
    (at the empirical frequencies, NaN before the first iteration), exploitability_q (at
    the strategies), q and freq of each strategy; per player: player, action, reward, traits.
    """
    steps = ints[I_STEPS]
    played = steps > 0
    row[0] = steps
    row[1] = floats[F_PAYOFF_B]
    row[2] = floats[F_TOTAL_B] / steps if played else math.nan
    my, xm, work = pa[VALUES], pb[VALUES], pa[PRODUCTS]
    row[3] = (
        exploitability(payoff, pa[FREQUENCY], pb[FREQUENCY], my, xm, work) if played else math.nan
    )
    row[4] = exploitability(payoff, pa[STRATEGY], pb[STRATEGY], my, xm, work)
    block[:] = math.nan
    col = record_player(pa, 0, ints, row, N_LEAD_COLUMNS, block[0])
    record_player(pb, 1, ints, row, col, block[1])


@njit(error_model="numpy", inline="always", **NO_REFCOUNTS)
def record_player(p, who, ints, row, col, agent_row):
    """A player's q and freq columns from ``col`` on, and its agent row; the next column."""
    strategy, frequency = p[STRATEGY], p[FREQUENCY]
    for i in range(strategy.shape[0]):
        row[col] = strategy[i]
        row[col + 1] = frequency[i]
        col += 2
    agent_row[0] = who
    if ints[I_STEPS] > 0:
        action, other = ints[I_ACTION_A + who], ints[I_ACTION_B - who]
        agent_row[1] = action
        agent_row[2] = p[PAYOFF][action, other]
    traits = p[TRAITS]
    for k in range(traits.shape[0]):
        agent_row[N_AGENT_LEAD_COLUMNS + k] = traits[k]
    return col


@njit(error_model="numpy", **NO_REFCOUNTS)
def play(
    uniforms, eta, beliefs_first, n_iterations, every, ints, floats, payoff, pa, pb, rows, blocks
):
    """len(uniforms) iterations of Algorithm 2, row i of ``uniforms`` holding the draws of
    A and B; collect after each iteration t with t % every == 0 or t == n_iterations into
    the next rows and blocks. Returns the number collected.

    The players' tuples are unpacked once (in the order TRAITS ... SEEN), the helpers are
    compiled into the loop (``inline="always"``) and nothing is reference counted
    (``abm.kernels.NO_REFCOUNTS``): each array an inlined helper binds would otherwise cost an
    atomic count up and down, most of an iteration (see bench_floors.py).
    """
    ta, ma, rma, ya, qa, sa, bela, cnta, fra, va, cdfa, wa, seena = pa
    tb, mb, rmb, yb, qb, sb, belb, cntb, frb, vb, cdfb, wb, seenb = pb
    n_rows = 0
    for i in range(uniforms.shape[0]):  # one iteration: A first, then B, in each phase
        a = sample_index(uniforms[i, 0], sa, cdfa)  # lines 8-10
        b = sample_index(uniforms[i, 1], sb, cdfb)
        ints[I_ACTION_A], ints[I_ACTION_B] = a, b
        floats[F_PAYOFF_B] = -payoff[a, b]  # line 11
        floats[F_TOTAL_B] += floats[F_PAYOFF_B]  # line 15
        if beliefs_first:  # lines 13-14 before line 12
            ints[I_OBSERVED] += 1
            observe(bela, seena, cnta, fra, ints[I_OBSERVED], a, b)
            observe(belb, seenb, cntb, frb, ints[I_OBSERVED], b, a)
        # line 12 (once in the compiled code: each inlined copy costs compile time)
        update_traits(ta, ma, rma, ya, qa, sa, seena, va, wa, eta)
        update_traits(tb, mb, rmb, yb, qb, sb, seenb, vb, wb, eta)
        if not beliefs_first:  # lines 13-14
            ints[I_OBSERVED] += 1
            observe(bela, seena, cnta, fra, ints[I_OBSERVED], a, b)
            observe(belb, seenb, cntb, frb, ints[I_OBSERVED], b, a)
        ints[I_STEPS] += 1
        t = ints[I_STEPS]
        if t % every == 0 or t == n_iterations:
            record(ints, floats, payoff, pa, pb, rows[n_rows], blocks[n_rows])
            n_rows += 1
    return n_rows
