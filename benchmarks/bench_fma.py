"""Issue 31, goal 1, measured before it is built: what explicit fused multiply-adds would buy
one neighbour sum of the tracking kernel, and whether they keep the same bits on every CPU.

Run: .venv/bin/python benchmarks/bench_fma.py [--sizes 200,1000,5000] [--repeats 9]
[--no-generic]

One sum, eq. (38)'s neighbour gradient (``sum_j w_j (p_j - p)``, ``w_j = e^{-kr |p_j -
p|^2}``), at every robot of a huddle in turn (a robot's own mask 0 for its sum), four ways,
timed in turn in each repeat (ns per pair, medians, and each over the floor):

- **kernel**: the model's own chunk (models/tracking/sums.py ``_gradient_chunk``: the terms
  into work rows, then four fixed lanes), no contraction: today's bits;
- **fma**: the same two passes with every ``a * b + c`` of the terms and of the exponential
  (its Horner steps, the range reduction) an explicit ``llvm.fma.f64`` (:func:`fma`): one
  rounding instead of two, so different bits from the kernel's, but an IEEE fused
  multiply-add is exactly specified: a CPU without FMA computes it in software (glibc's
  ``fma``), to the same bits;
- **fma, fused 4 lanes**: one pass, four explicit partial sums (the floor's shape with a
  fixed order);
- **floor**: one fused pass compiled with ``fastmath`` (contraction and reassociation as
  LLVM likes for this CPU): the arithmetic floor, whose bits depend on the CPU.

With ``--generic`` left on, the script runs itself again under ``NUMBA_CPU_NAME=generic``
(no AVX, no FMA: the CPU-independent tests' target) and compares every variant's bits, sum
by sum, with this CPU's: the kernel and the fma variants must agree, the floor need not.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from models.tracking.sums import (  # noqa: E402
    _LN2_HI,
    _LN2_LO,
    _LOG2E,
    _float_from_bits,
    _gradient_chunk,
    _lanes,
    vexp,
)

VARIANTS = ("kernel", "fma", "fma, fused 4 lanes", "floor")


@intrinsic
def fma(typingctx, a, b, c):
    """a * b + c with one rounding (LLVM's ``llvm.fma.f64``: an FMA instruction where the CPU
    has one, glibc's exact ``fma`` where it has not)."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        d = ir.DoubleType()
        fn = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(d, [d, d, d]), "llvm.fma.f64"
        )
        return builder.call(fn, args)

    return sig, codegen


@njit(inline="always", error_model="numpy")
def vexp_fma(x):
    """The kernel's ``vexp`` (the same range reduction and degree-13 polynomial) with every
    multiply-add fused."""
    xc = min(max(x, -708.0), 709.0)
    k = math.floor(xc * _LOG2E + 0.5)
    r = fma(-k, _LN2_HI, xc)
    r = fma(-k, _LN2_LO, r)
    p = 1.0 / 6227020800.0
    for c in (
        1.0 / 479001600.0, 1.0 / 39916800.0, 1.0 / 3628800.0, 1.0 / 362880.0, 1.0 / 40320.0,
        1.0 / 5040.0, 1.0 / 720.0, 1.0 / 120.0, 1.0 / 24.0, 1.0 / 6.0, 0.5, 1.0, 1.0,
    ):  # fmt: skip
        p = fma(p, r, c)
    return p * _float_from_bits((np.int64(k) + 1023) << 52) if x >= -708.0 else 0.0


@njit(error_model="numpy")
def _gradient_fma(xs, ys, mask, px, py, kr, w1, w2):
    for j in range(xs.shape[0]):
        dx = xs[j] - px
        dy = ys[j] - py
        wj = vexp_fma(-kr * fma(dx, dx, dy * dy)) * mask[j]
        w1[j] = wj * dx
        w2[j] = wj * dy
    return _lanes(w1), _lanes(w2)


@njit(inline="always", error_model="numpy")
def _term(xs, ys, mask, px, py, kr, j):
    dx = xs[j] - px
    dy = ys[j] - py
    return vexp_fma(-kr * fma(dx, dx, dy * dy)) * mask[j], dx, dy


@njit(error_model="numpy")
def _gradient_fused(xs, ys, mask, px, py, kr):
    n = xs.shape[0]
    body = n - n % 4
    a0 = a1 = a2 = a3 = b0 = b1 = b2 = b3 = 0.0
    for j in range(0, body, 4):
        w, dx, dy = _term(xs, ys, mask, px, py, kr, j)
        a0, b0 = fma(w, dx, a0), fma(w, dy, b0)
        w, dx, dy = _term(xs, ys, mask, px, py, kr, j + 1)
        a1, b1 = fma(w, dx, a1), fma(w, dy, b1)
        w, dx, dy = _term(xs, ys, mask, px, py, kr, j + 2)
        a2, b2 = fma(w, dx, a2), fma(w, dy, b2)
        w, dx, dy = _term(xs, ys, mask, px, py, kr, j + 3)
        a3, b3 = fma(w, dx, a3), fma(w, dy, b3)
    sa, sb = (a0 + a1) + (a2 + a3), (b0 + b1) + (b2 + b3)
    for j in range(body, n):
        w, dx, dy = _term(xs, ys, mask, px, py, kr, j)
        sa, sb = fma(w, dx, sa), fma(w, dy, sb)
    return sa, sb


@njit(fastmath=True, error_model="numpy")
def _gradient_floor(xs, ys, mask, px, py, kr):
    sx = sy = 0.0
    for j in range(xs.shape[0]):
        dx = xs[j] - px
        dy = ys[j] - py
        wj = vexp(-kr * (dx * dx + dy * dy)) * mask[j]
        sx += wj * dx
        sy += wj * dy
    return sx, sy


@njit(error_model="numpy")
def sweep(kind, xs, ys, mask, kr, w, out):
    """Every robot's sum in turn (its own mask 0 for it) into ``out`` (2, n)."""
    for i in range(xs.shape[0]):
        px, py = xs[i], ys[i]
        mask[i] = 0.0
        if kind == 0:
            a, b, _, _ = _gradient_chunk(xs, ys, mask, px, py, kr, w[0], w[1], w[2])
        elif kind == 1:
            a, b = _gradient_fma(xs, ys, mask, px, py, kr, w[1], w[2])
        elif kind == 2:
            a, b = _gradient_fused(xs, ys, mask, px, py, kr)
        else:
            a, b = _gradient_floor(xs, ys, mask, px, py, kr)
        mask[i] = 1.0
        out[0, i], out[1, i] = a, b


def huddle(n: int):
    """bench_tracking's huddle: n robots in a Gaussian, mean nearest-neighbour distance ~0.3
    (a chunk of the kernel is at most 512 robots: larger rows are cut into chunks here too,
    as the kernel cuts them)."""
    xs, ys = np.random.default_rng(n).normal(scale=0.3 * math.sqrt(n) / 2.0, size=(2, n))
    return xs, ys, np.ones(n)


def digests(sizes) -> dict:
    """Each variant's sums at each size, as a sha1 of their bytes."""
    out = {}
    for n in sizes:
        xs, ys, mask = huddle(min(n, 512))
        w, res = np.zeros((3, len(xs))), np.zeros((2, len(xs)))
        for k, name in enumerate(VARIANTS):
            sweep(k, xs, ys, mask, 1 / (2 * 0.6**2), w, res)
            out[f"{name} @ {n}"] = hashlib.sha1(res.tobytes()).hexdigest()[:12]
    return out


def timings(sizes, repeats: int) -> None:
    print("ns per pair (medians), and over the floor:")
    for n in sizes:
        xs, ys, mask = huddle(min(n, 512))  # the chunk the kernel sums at a time
        m = len(xs)
        w, res = np.zeros((3, m)), np.zeros((2, m))
        kr = 1 / (2 * 0.6**2)
        reps = max(3, int(2e7 / m**2))
        times = {k: [] for k in range(len(VARIANTS))}
        for k in times:
            sweep(k, xs, ys, mask, kr, w, res)
        for _ in range(repeats):
            for k in times:
                t = time.perf_counter()
                for _ in range(reps):
                    sweep(k, xs, ys, mask, kr, w, res)
                times[k].append((time.perf_counter() - t) / reps / m**2 * 1e9)
        med = [statistics.median(times[k]) for k in times]
        cells = ", ".join(
            f"{name} {t:.2f} ({t / med[-1]:.2f}x)" for name, t in zip(VARIANTS, med, strict=True)
        )
        print(f"  chunk of {m} robots: {cells}; load {os.getloadavg()[0]:.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="200,512", help="robots per chunk (at most 512)")
    parser.add_argument("--repeats", type=int, default=9)
    parser.add_argument("--no-generic", action="store_true", help="skip the generic-CPU run")
    parser.add_argument("--digests", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    if args.digests:
        print(json.dumps(digests(sizes)))
        return
    here = digests(sizes)
    timings(sizes, args.repeats)
    if args.no_generic:
        return
    env = {**os.environ, "NUMBA_CPU_NAME": "generic", "OPENBLAS_CORETYPE": "Prescott"}
    run = subprocess.run(
        [sys.executable, __file__, "--digests", "--sizes", args.sizes],
        env=env, capture_output=True, text=True, check=True,
    )  # fmt: skip
    generic = json.loads(run.stdout.strip().splitlines()[-1])
    print("the same bits under NUMBA_CPU_NAME=generic (no AVX, no FMA) as on this CPU:")
    for name in VARIANTS:
        same = all(here[f"{name} @ {n}"] == generic[f"{name} @ {n}"] for n in sizes)
        print(f"  {name}: {'yes' if same else 'NO'}")


if __name__ == "__main__":
    main()
