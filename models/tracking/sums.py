"""The tracking kernel's arithmetic: a vectorisable exponential and the O(N) neighbour sums
(eq. 38), each with the same bits on every x86-64 CPU and on any number of threads."""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from abm.core.spin import (
    TASK,
    THREADS,
    finish,
    line_aligned_zeros,
    next_task,
    post,
    started,
    wait,
)
from abm.kernels import NO_REFCOUNTS
from models.tracking.layout import ACTIVE, F_STATE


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

#: Robots per chunk of a sum: each chunk is summed on its own (:func:`_lanes`) and the chunk
#: totals are added in order, so a thread can sum whole chunks of its own (up to CHUNK
#: robots the sum is one chunk: the order of every swarm the report and the pinned runs use).
CHUNK = 512
#: Columns between two threads' chunk totals (a cache line of float64).
GAP = 8


@njit(inline="always", error_model="numpy", cache=True)
def _lanes(a):
    """sum(a) in four interleaved partial sums, lane j % 4, added as ((0 + 1) + (2 + 3)),
    then the last len(a) % 4 terms in order."""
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
def fixed_sum(a):
    """sum(a) in a fixed order on every CPU and any number of threads: each chunk of
    :data:`CHUNK` terms by :func:`_lanes`, the chunk totals added left to right."""
    n = a.shape[0]
    total = _lanes(a[: min(n, CHUNK)])
    for lo in range(CHUNK, n, CHUNK):
        total += _lanes(a[lo : min(n, lo + CHUNK)])
    return total


# A sum's threads: with ``pool`` None (the serial kernel) the pair terms are one loop; with a
# pool's arrays, :func:`pooled_sums` splits the sum's chunks between the caller and the pool's
# spinning workers (abm.core.spin), each chunk's terms and total computed by one thread, the
# totals then added in chunk order. A term is the same arithmetic in either loop and a chunk's
# total the same :func:`_lanes`, so the bits do not depend on the threads. numba prunes the
# branch not taken (``pool is None`` is known from its type), so the serial kernel neither
# compiles nor loads the pooled one.
GRADIENT, SHARED_EXP, OWN_EXP, NORM_FORM, FIELD_FORM = range(5)


@njit(inline="always", error_model="numpy", cache=True)
def _gradient_terms(xs, ys, mask, px, py, kr, weight, tx, ty):
    """w_j = mask_j e^{-kr |p_j - p|^2} and w_j (p_j - p).  # eq. (38)"""
    for j in range(xs.shape[0]):
        dx = xs[j] - px
        dy = ys[j] - py
        wj = vexp(-kr * (dx * dx + dy * dy)) * mask[j]
        weight[j] = wj
        tx[j] = wj * dx
        ty[j] = wj * dy


@njit(inline="always", error_model="numpy", cache=True)
def _shared_exp_terms(xs, ys, weight, px, py, ux, uy, kr, up, down):
    """:func:`cooperation_sums`' terms from the weights w_j,."""
    k2 = 2.0 * kr
    q = k2 * (ux * ux + uy * uy)
    for j in range(xs.shape[0]):
        b = k2 * ((xs[j] - px) * ux + (ys[j] - py) * uy)
        e = vexp(min(max(b, -700.0), 700.0))
        up[j] = weight[j] * e * (b - q)
        down[j] = weight[j] / e * (b + q)


@njit(inline="always", error_model="numpy", cache=True)
def _own_exp_terms(xs, ys, mask, px, py, ux, uy, kr, up, down):
    """:func:`cooperation_sums`' terms with their own exponents,."""
    k2 = 2.0 * kr
    uu = ux * ux + uy * uy
    q = k2 * uu
    for j in range(xs.shape[0]):
        dx = xs[j] - px
        dy = ys[j] - py
        a = -kr * (dx * dx + dy * dy + uu)
        b = k2 * (dx * ux + dy * uy)
        up[j] = mask[j] * vexp(a + b) * (b - q)
        down[j] = mask[j] * vexp(a - b) * (b + q)


@njit(inline="always", error_model="numpy", cache=True)
def _form_terms(xs, ys, mask, px, py, ux, uy, kr, norm, w0, w1, w2, w3):
    """:func:`cooperation_forms`' terms: the weights at p + u and p - u,
    times p_j - (p +- u) with ``norm`` (w0..w3), else alone (w0, w1)."""
    ax, ay, bx, by = px + ux, py + uy, px - ux, py - uy
    for j in range(xs.shape[0]):
        dx = xs[j] - ax
        dy = ys[j] - ay
        wu = mask[j] * vexp(-kr * (dx * dx + dy * dy))
        ex = xs[j] - bx
        ey = ys[j] - by
        wd = mask[j] * vexp(-kr * (ex * ex + ey * ey))
        if norm:
            w0[j] = wu * dx
            w1[j] = wu * dy
            w2[j] = wd * ex
            w3[j] = wd * ey
        else:
            w0[j] = wu
            w1[j] = wd


# One chunk of each sum, compiled on its own (inlined into one function with the others,
# LLVM left some of their loops scalar: 5-10x slower), returning the chunk's totals.
@njit(error_model="numpy", **NO_REFCOUNTS)
def _gradient_chunk(xs, ys, mask, px, py, kr, w0, w1, w2):
    _gradient_terms(xs, ys, mask, px, py, kr, w0, w1, w2)
    return _lanes(w1), _lanes(w2), 0.0, 0.0


@njit(error_model="numpy", **NO_REFCOUNTS)
def _shared_exp_chunk(xs, ys, w0, px, py, ux, uy, kr, w1, w2):
    _shared_exp_terms(xs, ys, w0, px, py, ux, uy, kr, w1, w2)
    return _lanes(w1), _lanes(w2), 0.0, 0.0


@njit(error_model="numpy", **NO_REFCOUNTS)
def _own_exp_chunk(xs, ys, mask, px, py, ux, uy, kr, w1, w2):
    _own_exp_terms(xs, ys, mask, px, py, ux, uy, kr, w1, w2)
    return _lanes(w1), _lanes(w2), 0.0, 0.0


@njit(error_model="numpy", **NO_REFCOUNTS)
def _form_chunk(xs, ys, mask, px, py, ux, uy, kr, norm, w0, w1, w2, w3):
    _form_terms(xs, ys, mask, px, py, ux, uy, kr, norm, w0, w1, w2, w3)
    if norm:
        return _lanes(w0), _lanes(w1), _lanes(w2), _lanes(w3)
    return _lanes(w0), _lanes(w1), 0.0, 0.0


@njit(error_model="numpy", **NO_REFCOUNTS)
def _chunk_sums(kind, src, w, tot, px, py, ux, uy, kr, c0, c1, gap):
    """The pair terms of chunks [c0, c1) of one neighbour sum (``kind``: GRADIENT,
    SHARED_EXP, OWN_EXP, NORM_FORM or FIELD_FORM) into the work rows ``w``, and each chunk's
    totals into ``tot[:4, c + gap]`` (:func:`_lanes`: what :func:`fixed_sum` adds; ``gap``
    keeps each thread's totals on cache lines of their own)."""
    n = src.shape[1]
    x_row, y_row, mask_row = src[0], src[1], src[2]  # (rows, then slices: contiguous)
    r0, r1, r2, r3 = w[0], w[1], w[2], w[3]
    for c in range(c0, c1):
        lo = c * CHUNK
        hi = min(n, lo + CHUNK)
        xs, ys, mask = x_row[lo:hi], y_row[lo:hi], mask_row[lo:hi]
        w0, w1, w2, w3 = r0[lo:hi], r1[lo:hi], r2[lo:hi], r3[lo:hi]
        if kind == GRADIENT:
            t = _gradient_chunk(xs, ys, mask, px, py, kr, w0, w1, w2)
        elif kind == SHARED_EXP:
            t = _shared_exp_chunk(xs, ys, w0, px, py, ux, uy, kr, w1, w2)
        elif kind == OWN_EXP:
            t = _own_exp_chunk(xs, ys, mask, px, py, ux, uy, kr, w1, w2)
        else:
            t = _form_chunk(xs, ys, mask, px, py, ux, uy, kr, kind == NORM_FORM, w0, w1, w2, w3)
        k = c + gap
        tot[0, k], tot[1, k], tot[2, k], tot[3, k] = t


@njit(error_model="numpy", **NO_REFCOUNTS)
def _pool_total(pool, row, n):
    """A pooled sum of ``n`` terms: its chunks' totals (``pool[1][row]``) added left to right,
    as :func:`fixed_sum` adds them."""
    ctrl, tot = pool
    threads = ctrl[THREADS]
    nc = -(-n // CHUNK)
    total = 0.0
    for part in range(threads):
        for c in range(_part(nc, part, threads), _part(nc, part + 1, threads)):
            v = tot[row, c + GAP * part]
            total = v if c == 0 else total + v
    return total


@njit(error_model="numpy", **NO_REFCOUNTS)
def _part(c, part, threads):
    """The first chunk of ``part`` of ``threads`` parts of ``c`` chunks (the last: c)."""
    return c * part // threads


@njit(error_model="numpy", **NO_REFCOUNTS)
def pooled_sums(kind, src, w, px, py, ux, uy, kr, pool):
    """One neighbour sum's chunks on the pool's threads (:mod:`abm.core.spin`): the task
    written beside the pool's generation counter (one cache line: the kind, what the sum
    reads, the five numbers), posted, part 0 done here, then the wait; the chunk totals are
    in ``pool[1]`` (:func:`_pool_total`)."""
    ctrl, tot = pool
    f = ctrl.view(np.float64)
    ctrl[TASK] = kind
    ctrl[TASK + 1] = src.ctypes.data
    f[TASK + 2], f[TASK + 3], f[TASK + 4], f[TASK + 5], f[TASK + 6] = px, py, ux, uy, kr
    gen = post(ctrl)
    nc = -(-src.shape[1] // CHUNK)
    _chunk_sums(kind, src, w, tot, px, py, ux, uy, kr, 0, _part(nc, 1, ctrl[THREADS]), 0)
    wait(ctrl, gen)


@njit(nogil=True, error_model="numpy", cache=True)
def pair_worker(ctrl, part, tot, near, work):
    """Worker ``part`` of a pool (abm.core.spin.SpinPool): its chunks of every posted sum,
    read from ``near`` or (synchronous updates) ``work[1]``, into ``work[0]`` and ``tot``."""
    seen = started(ctrl, part)
    f = ctrl.view(np.float64)
    nc = -(-near.shape[1] // CHUNK)
    while True:
        gen = next_task(ctrl, seen)
        if gen < 0:
            return
        seen = gen
        threads = ctrl[THREADS]
        src = near if ctrl[TASK + 1] == near.ctypes.data else work[1]
        c0, c1 = _part(nc, part, threads), _part(nc, part + 1, threads)
        _chunk_sums(ctrl[TASK], src, work[0], tot, f[TASK + 2], f[TASK + 3], f[TASK + 4],
                    f[TASK + 5], f[TASK + 6], c0, c1, GAP * part)  # fmt: skip
        finish(ctrl, part, gen)


def pool_totals(n: int, threads: int) -> np.ndarray:
    """The chunk totals of a pool of ``threads`` serving a swarm of ``n`` robots: four rows,
    chunk c of part p in column c + GAP p."""
    return line_aligned_zeros((4, -(-n // CHUNK) + GAP * threads))


@njit(error_model="numpy", **NO_REFCOUNTS)
def neighbour_gradient(near, px, py, kr, w, pool=None):
    """sum_j w_j (p_j - p) with w_j = mask_j e^{-kr |p_j - p|^2}.  # eq. (38)

    Times A_R / sigma_R^2 the sum is sum_j grad R_j(p). The weights are left in ``w[0]`` for
    :func:`cooperation_sums`; ``w[1]``, ``w[2]`` are work rows. The caller has zeroed its
    own mask entry. ``pool``: None (one thread), or a pool's arrays (:func:`pooled_sums`).
    """
    xs, ys, mask = near[0], near[1], near[2]
    if pool is None:
        _gradient_terms(xs, ys, mask, px, py, kr, w[0], w[1], w[2])
        return fixed_sum(w[1]), fixed_sum(w[2])
    pooled_sums(GRADIENT, near, w, px, py, 0.0, 0.0, kr, pool)
    n = xs.shape[0]
    return _pool_total(pool, 0, n), _pool_total(pool, 1, n)


@njit(error_model="numpy", **NO_REFCOUNTS)
def cooperation_sums(near, px, py, ux, uy, kr, w, pool=None):
    """E3 sums for uphill and downhill: sum_j grad R_j(p +- u) . (+-u), unscaled.

    With d_j = p_j - p, s_j = d_j . u and b_j = 2 kr s_j, the weight at p +- u is
    e^{-kr |d_j -+ u|^2} = w_j e^{+-b_j} e^{-kr |u|^2} (w_j the weight at p, left in ``w[0]``
    by :func:`neighbour_gradient`), and grad R_j(p +- u) . (+-u) is proportional to it
    times (+-s_j - |u|^2). Returns sum_j (weight at p + u) (b_j - q) and
    -sum_j (weight at p - u) (b_j + q), q = 2 kr |u|^2; times A_R / (sigma_R^2 2 kr)
    they are the two E3 of eq. (38).
    """
    xs, ys, mask = near[0], near[1], near[2]
    n = xs.shape[0]
    if kr <= KR_SHARED_EXP:
        # the weights w_j of neighbour_gradient times e^{+-b_j}, and the common factor
        # e^{-kr |u|^2} outside the sums: one more exponential per pair. Exact while
        # |b| <= 700 wherever w_j is not negligible, i.e. 2 sqrt(745 kr) < 700
        c = vexp(-kr * (ux * ux + uy * uy))
        if pool is None:
            _shared_exp_terms(xs, ys, w[0], px, py, ux, uy, kr, w[1], w[2])
            return fixed_sum(w[1]) * c, -(fixed_sum(w[2]) * c)
        pooled_sums(SHARED_EXP, near, w, px, py, ux, uy, kr, pool)
        return _pool_total(pool, 0, n) * c, -(_pool_total(pool, 1, n) * c)
    # sharp robot fields (sigma_R < 0.055): own exponents
    if pool is None:
        _own_exp_terms(xs, ys, mask, px, py, ux, uy, kr, w[1], w[2])
        return fixed_sum(w[1]), -fixed_sum(w[2])
    pooled_sums(OWN_EXP, near, w, px, py, ux, uy, kr, pool)
    return _pool_total(pool, 0, n), -_pool_total(pool, 1, n)


@njit(error_model="numpy", **NO_REFCOUNTS)
def cooperation_forms(near, px, py, ux, uy, kr, norm, w, pool=None):
    """E3 read off the neighbours' fields at p + u and p - u without the dot product:
    (|sum_j w_j+ (p_j - p - u)|, |sum_j w_j- (p_j - p + u)|) with ``norm``, times
    A_R / sigma_R^2 the norms |sum_j grad R_j(p +- u)|; else (sum_j w_j+, sum_j w_j-), times
    A_R the fields sum_j R_j(p +- u), w_j+- = mask_j e^{-kr |p_j - p -+ u|^2}.  # eq. (38)

    Work rows ``w[0..3]``; own exponentials (two per pair): only the non-default
    Reading.e3_form take this path.
    """
    xs, ys, mask = near[0], near[1], near[2]
    if pool is None:
        _form_terms(xs, ys, mask, px, py, ux, uy, kr, norm, w[0], w[1], w[2], w[3])
        s0, s1 = fixed_sum(w[0]), fixed_sum(w[1])
        if not norm:
            return s0, s1
        return math.hypot(s0, s1), math.hypot(fixed_sum(w[2]), fixed_sum(w[3]))
    pooled_sums(NORM_FORM if norm else FIELD_FORM, near, w, px, py, ux, uy, kr, pool)
    n = xs.shape[0]
    s0, s1 = _pool_total(pool, 0, n), _pool_total(pool, 1, n)
    if not norm:
        return s0, s1
    return math.hypot(s0, s1), math.hypot(_pool_total(pool, 2, n), _pool_total(pool, 3, n))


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
