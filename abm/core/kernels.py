"""Compiled helpers for a kernel over a swarm's arrays (:mod:`abm.arrays`), in numba.

They repeat numpy's arithmetic in numpy's order, so that a compiled loop draws what the
numpy code draws from the same uniforms: :func:`pairwise_sum` is numpy's sum of a 1-D
array, :func:`boltzmann_index` is ``BoltzmannRule.choose`` given the uniform it would have
drawn. Call them from your own ``@njit`` function. :data:`NO_REFCOUNTS` and
:data:`KEEPS_RUNTIME` are the compile options of a hot loop that allocates nothing and of a
helper of it that does.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: Compile options of a kernel's hot functions: cached, and no reference counting (numba's
#: ``_nrt=False``). A kernel that allocates nothing, and whose arrays belong to the Python
#: caller for the whole call, gains nothing from the counts of numba's runtime (NRT), while
#: they can cost most of its time: an atomic increment and decrement wherever a function, or
#: an inlined helper, binds an array to a name (measured in benchmarks/bench_floors.py). A
#: function that needs the runtime (an allocation) then fails to compile, loudly; a helper
#: it calls rather than inlines keeps its runtime only if it says so (KEEPS_RUNTIME).
#: ``_nrt`` is numba's own option (``numba.core.options``), not in its public docs.
NO_REFCOUNTS = {"cache": True, "_nrt": False}
#: The option of a function that allocates and may be called from a NO_REFCOUNTS one: numba
#: compiles a callee with its caller's ``_nrt`` unless the callee sets its own, so without
#: it the callee would fail to compile, or not, depending on which caller compiled it first.
KEEPS_RUNTIME = {"_nrt": True}

#: numpy's pairwise summation: blocks of up to this many values are summed with 8
#: accumulators, longer runs are split in halves (a multiple of 8 on the left).
PAIRWISE_BLOCK = 128


@njit(cache=True, error_model="numpy", inline="always")
def block_sum_inline(a, lo, n):
    """sum(a[lo:lo + n]) for n <= PAIRWISE_BLOCK in numpy's order, compiled into its caller
    (numba's ``inline="always"``): a hot loop summing short vectors pays no call and no
    reference counting of the array."""
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    while i < n - (n % 8):
        j = lo + i
        r0 += a[j]
        r1 += a[j + 1]
        r2 += a[j + 2]
        r3 += a[j + 3]
        r4 += a[j + 4]
        r5 += a[j + 5]
        r6 += a[j + 6]
        r7 += a[j + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@njit(cache=True, error_model="numpy")
def block_sum(a, lo, n):
    """sum(a[lo:lo + n]) for n <= PAIRWISE_BLOCK in numpy's order."""
    return block_sum_inline(a, lo, n)


@njit(cache=True, error_model="numpy", **KEEPS_RUNTIME)  # its stack is allocated
def pairwise_sum_range(a, lo, n):
    """sum(a[lo:lo + n]) in numpy's pairwise order, so that it equals ``a.sum()`` bit for bit.

    numpy recurses on halves above PAIRWISE_BLOCK; numba's cache cannot hold a recursive
    function (loading it crashes), so the halves are walked with an explicit stack.
    """
    if n <= PAIRWISE_BLOCK:
        return block_sum(a, lo, n)
    los = np.empty(64, np.int64)
    ns = np.empty(64, np.int64)
    stage = np.zeros(64, np.int64)  # 0: start, 1: left half summed, 2: both summed
    left = np.empty(64)
    sp = 0
    los[0], ns[0] = lo, n
    ret = 0.0
    while True:
        start, m = los[sp], ns[sp]
        if m <= PAIRWISE_BLOCK:
            ret = block_sum(a, start, m)
            sp -= 1
        else:
            half = m // 2
            half -= half % 8
            if stage[sp] == 0:
                stage[sp] = 1
                sp += 1
                los[sp], ns[sp], stage[sp] = start, half, 0
                continue
            if stage[sp] == 1:
                left[sp] = ret
                stage[sp] = 2
                sp += 1
                los[sp], ns[sp], stage[sp] = start + half, m - half, 0
                continue
            ret = left[sp] + ret
            sp -= 1
        if sp < 0:
            return ret


@njit(cache=True, error_model="numpy")
def pairwise_sum(a: np.ndarray) -> float:
    """sum(a) of a 1-D float array in numpy's own order (its pairwise sum: below 8 terms in
    order; up to 128 in 8 interleaved partial sums added as ((0+1)+(2+3))+((4+5)+(6+7)),
    then the rest in order; longer arrays split in two at a multiple of 8)."""
    return pairwise_sum_range(a, 0, a.shape[0])


@njit(cache=True, error_model="numpy")
def boltzmann_index(utilities: np.ndarray, scale: float, uniform: float) -> int:
    """The action eq. (28) picks for one uniform draw in [0, 1).  # eq. (28)

    P(a_i) = exp(scale U_i) / sum_j exp(scale U_j) with ``scale = ln(k) / T``
    (``BoltzmannRule(...).scale``), shifted by the maximum, then the inverse CDF at
    ``uniform * cdf[-1]``: the arithmetic of ``BoltzmannRule.choose``, which draws
    ``uniform`` as ``rng.random()``. The exponential is the C library's, numpy's may be
    its own SIMD code: the probabilities can differ in the last bit, which changes the
    pick only if the uniform falls within that bit of a boundary (about 1e-16 a draw).
    """
    m = utilities.shape[0]
    z = np.empty(m)
    top = -math.inf
    for j in range(m):
        z[j] = utilities[j] * scale
        top = max(top, z[j])
    for j in range(m):
        z[j] = math.exp(z[j] - top)
    total = pairwise_sum(z)
    cdf = 0.0
    for j in range(m):  # the probabilities, then their cumulative sum in place
        cdf += z[j] / total
        z[j] = cdf
    u = uniform * z[m - 1]
    for j in range(m):
        if z[j] > u:
            return j
    return m - 1


@njit(cache=True, error_model="numpy")
def mean_std(a: np.ndarray) -> tuple[float, float]:
    """(a.mean(), a.std()) of a 1-D float array, with numpy's bits (std with ddof = 0)."""
    n = a.shape[0]
    if n == 0:
        return math.nan, math.nan
    mean = pairwise_sum(a) / n
    d = np.empty(n)
    for i in range(n):
        d[i] = (a[i] - mean) * (a[i] - mean)
    return mean, math.sqrt(pairwise_sum(d) / n)


@njit(cache=True, error_model="numpy")
def reward_drift_update(traits: np.ndarray, rewards: np.ndarray, eta: float) -> None:
    """gamma += eta E per row, clipped at zero and renormalised, in place.  # eq. (5), (4)

    ``DriftLaw(eta=eta, drift="reward", normalize=True).update(traits, rewards)`` for an
    ``(N, n)`` array, compiled, with the same bits (a row whose clipped sum is zero becomes
    uniform, as :func:`abm.traits.normalize_traits` makes it).
    """
    n = traits.shape[1]
    g = np.empty(n)
    for i in range(traits.shape[0]):
        for j in range(n):
            g[j] = max(traits[i, j] + eta * rewards[i, j], 0.0)  # eq. (5), clipped (eq. 4)
        total = pairwise_sum(g)
        for j in range(n):
            traits[i, j] = g[j] / total if total > 0 else 1.0 / n  # eq. (4)
