"""The tracking kernel's arithmetic: a vectorisable exponential and the O(N) neighbour sums
(eq. 38), each with the same bits on every x86-64 CPU and on any number of threads."""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import njit, prange, types
from numba.extending import intrinsic

from abm.kernels import KEEPS_RUNTIME, NO_REFCOUNTS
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


# A sum's threads: with ``threads`` None (the serial kernel) the pair terms are one loop; with
# an int, :func:`pair_terms_parallel` computes them in that many blocks of robots, one thread
# each (numba's prange). A term is the same arithmetic in either loop and the sums stay the
# serial :func:`fixed_sum` over all robots, so the bits do not depend on the threads. numba
# prunes the branch not taken (``threads is None`` is known from its type), so the serial
# kernel neither compiles nor loads the parallel one.
GRADIENT, SHARED_EXP, OWN_EXP, NORM_FORM, FIELD_FORM = range(5)


@njit(inline="always", error_model="numpy", cache=True)
def _gradient_terms(xs, ys, mask, px, py, kr, weight, tx, ty, lo, hi):
    """w_j = mask_j e^{-kr |p_j - p|^2} and w_j (p_j - p) for j in [lo, hi).  # eq. (38)"""
    for j in range(lo, hi):
        dx = xs[j] - px
        dy = ys[j] - py
        wj = vexp(-kr * (dx * dx + dy * dy)) * mask[j]
        weight[j] = wj
        tx[j] = wj * dx
        ty[j] = wj * dy


@njit(inline="always", error_model="numpy", cache=True)
def _shared_exp_terms(xs, ys, weight, px, py, ux, uy, kr, up, down, lo, hi):
    """:func:`cooperation_sums`' terms from the weights w_j, for j in [lo, hi)."""
    k2 = 2.0 * kr
    q = k2 * (ux * ux + uy * uy)
    for j in range(lo, hi):
        b = k2 * ((xs[j] - px) * ux + (ys[j] - py) * uy)
        e = vexp(min(max(b, -700.0), 700.0))
        up[j] = weight[j] * e * (b - q)
        down[j] = weight[j] / e * (b + q)


@njit(inline="always", error_model="numpy", cache=True)
def _own_exp_terms(xs, ys, mask, px, py, ux, uy, kr, up, down, lo, hi):
    """:func:`cooperation_sums`' terms with their own exponents, for j in [lo, hi)."""
    k2 = 2.0 * kr
    uu = ux * ux + uy * uy
    q = k2 * uu
    for j in range(lo, hi):
        dx = xs[j] - px
        dy = ys[j] - py
        a = -kr * (dx * dx + dy * dy + uu)
        b = k2 * (dx * ux + dy * uy)
        up[j] = mask[j] * vexp(a + b) * (b - q)
        down[j] = mask[j] * vexp(a - b) * (b + q)


@njit(inline="always", error_model="numpy", cache=True)
def _form_terms(xs, ys, mask, px, py, ux, uy, kr, norm, w, lo, hi):
    """:func:`cooperation_forms`' terms for j in [lo, hi): the weights at p + u and p - u,
    times p_j - (p +- u) with ``norm`` (w[0..3]), else alone (w[0], w[1])."""
    ax, ay, bx, by = px + ux, py + uy, px - ux, py - uy
    for j in range(lo, hi):
        dx = xs[j] - ax
        dy = ys[j] - ay
        wu = mask[j] * vexp(-kr * (dx * dx + dy * dy))
        ex = xs[j] - bx
        ey = ys[j] - by
        wd = mask[j] * vexp(-kr * (ex * ex + ey * ey))
        if norm:
            w[0, j] = wu * dx
            w[1, j] = wu * dy
            w[2, j] = wd * ex
            w[3, j] = wd * ey
        else:
            w[0, j] = wu
            w[1, j] = wd


@njit(parallel=True, error_model="numpy", cache=True, **KEEPS_RUNTIME)
def pair_terms_parallel(kind, near, px, py, ux, uy, kr, w, blocks):
    """The pair terms of one neighbour sum (``kind``: GRADIENT, SHARED_EXP, OWN_EXP,
    NORM_FORM or FIELD_FORM) in ``blocks`` blocks of robots, one thread each."""
    xs, ys, mask = near[0], near[1], near[2]
    n = xs.shape[0]
    for b in prange(blocks):
        lo = n * b // blocks
        hi = n * (b + 1) // blocks
        if kind == GRADIENT:
            _gradient_terms(xs, ys, mask, px, py, kr, w[0], w[1], w[2], lo, hi)
        elif kind == SHARED_EXP:
            _shared_exp_terms(xs, ys, w[0], px, py, ux, uy, kr, w[1], w[2], lo, hi)
        elif kind == OWN_EXP:
            _own_exp_terms(xs, ys, mask, px, py, ux, uy, kr, w[1], w[2], lo, hi)
        else:
            _form_terms(xs, ys, mask, px, py, ux, uy, kr, kind == NORM_FORM, w, lo, hi)


@njit(error_model="numpy", **NO_REFCOUNTS)
def neighbour_gradient(near, px, py, kr, w, threads=None):
    """sum_j w_j (p_j - p) with w_j = mask_j e^{-kr |p_j - p|^2}.  # eq. (38)

    Times A_R / sigma_R^2 the sum is sum_j grad R_j(p). The weights are left in ``w[0]`` for
    :func:`cooperation_sums`; ``w[1]``, ``w[2]`` are work rows. The caller has zeroed its
    own mask entry. ``threads``: None, or the blocks of the parallel pair terms.
    """
    xs, ys, mask = near[0], near[1], near[2]
    if threads is None:
        _gradient_terms(xs, ys, mask, px, py, kr, w[0], w[1], w[2], 0, xs.shape[0])
    else:
        pair_terms_parallel(GRADIENT, near, px, py, 0.0, 0.0, kr, w, threads)
    return fixed_sum(w[1]), fixed_sum(w[2])


@njit(error_model="numpy", **NO_REFCOUNTS)
def cooperation_sums(near, px, py, ux, uy, kr, w, threads=None):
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
        if threads is None:
            _shared_exp_terms(xs, ys, w[0], px, py, ux, uy, kr, w[1], w[2], 0, n)
        else:
            pair_terms_parallel(SHARED_EXP, near, px, py, ux, uy, kr, w, threads)
        c = vexp(-kr * (ux * ux + uy * uy))
        return fixed_sum(w[1]) * c, -(fixed_sum(w[2]) * c)
    # sharp robot fields (sigma_R < 0.055): own exponents
    if threads is None:
        _own_exp_terms(xs, ys, mask, px, py, ux, uy, kr, w[1], w[2], 0, n)
    else:
        pair_terms_parallel(OWN_EXP, near, px, py, ux, uy, kr, w, threads)
    return fixed_sum(w[1]), -fixed_sum(w[2])


@njit(error_model="numpy", **NO_REFCOUNTS)
def cooperation_forms(near, px, py, ux, uy, kr, norm, w, threads=None):
    """E3 read off the neighbours' fields at p + u and p - u without the dot product:
    (|sum_j w_j+ (p_j - p - u)|, |sum_j w_j- (p_j - p + u)|) with ``norm``, times
    A_R / sigma_R^2 the norms |sum_j grad R_j(p +- u)|; else (sum_j w_j+, sum_j w_j-), times
    A_R the fields sum_j R_j(p +- u), w_j+- = mask_j e^{-kr |p_j - p -+ u|^2}.  # eq. (38)

    Work rows ``w[0..3]``; own exponentials (two per pair): only the non-default
    Reading.e3_form take this path.
    """
    xs, ys, mask = near[0], near[1], near[2]
    if threads is None:
        _form_terms(xs, ys, mask, px, py, ux, uy, kr, norm, w, 0, xs.shape[0])
    else:
        kind = NORM_FORM if norm else FIELD_FORM
        pair_terms_parallel(kind, near, px, py, ux, uy, kr, w, threads)
    if norm:
        up = math.hypot(fixed_sum(w[0]), fixed_sum(w[1]))
        return up, math.hypot(fixed_sum(w[2]), fixed_sum(w[3]))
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
