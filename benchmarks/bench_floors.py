"""The zero-sum game against the arithmetic floor of its iteration, in one process.

Run: .venv/bin/python benchmarks/bench_floors.py [--iterations 5000] [--repeats 15]

The floor is a minimal compiled loop doing the arithmetic one iteration of Algorithm 2
cannot avoid, for the model's own game and mappings: both players' draws by inverse CDF,
the payoff, each player's best response to its counts (M c, argmax, eq. 10-11), the trait
step (eq. 16) and the strategy q = A gamma clipped and renormalised (eq. 13), then the
running beliefs and frequencies (eq. 12). It keeps the data in a few flat arrays and sums
plainly (no pairwise order, no per-player array tuples, no collection), compiled without
fastmath as the model's kernel is (fastmath is not an option for a run whose bits are
pinned). Timed: the floor loop, the kernel's ``play`` over the same draws (state reset
each time), and the whole model run (construction, draws and metrics included), all per
iteration; CPU time (``time.process_time``), medians; the ratios are what to compare.

What separated the kernel from the floor (issue 20, measured with numba's inspect_llvm and
this script): not the arithmetic, nor the pairwise sum (below 8 terms it is the plain sum;
up to 128 one block), but numba's calls and reference counts. Each helper was a separate
compiled function (LLVM did not inline across them), every call bound its arrays to new
names (an NRT_incref/NRT_decref pair, an atomic add each, per array), ``m[i]`` built a view
per row, and ``p[TRAITS]`` took a tuple item per use: 10x the floor. The helpers are now
compiled into ``play`` (``inline="always"``, the same operations in the same order, so the
same bits), the players' tuples unpacked once, the trait step inlined once: 3.8-4.5x. What
is left is the same reference counting at the inlined helpers' boundaries (98 incref sites
in ``play``'s compiled body; the floor, one flat loop, has almost none): removing it means
writing the iteration as one flat function, which the per-player arrays and the shared
helpers (``record``, the tests' ``best_response``) would then no longer share.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from numba import njit

from models.zero_sum import ZeroSumGameModel
from models.zero_sum import kernel as K


@njit(cache=True, error_model="numpy")
def _sample(u, p):
    total = 0.0
    for i in range(p.shape[0]):
        total += p[i]
    x = u * total
    acc = 0.0
    for i in range(p.shape[0]):
        acc += p[i]
        if acc > x:
            return i
    return p.shape[0] - 1


@njit(cache=True, error_model="numpy")
def _adapt(payoff, seen, mapping, reward_map, traits, strategy, eta):
    best, best_v = 0, -np.inf
    for i in range(payoff.shape[0]):  # M c, argmax (eq. 10-11)
        v = 0.0
        for j in range(payoff.shape[1]):
            v += payoff[i, j] * seen[j]
        if v > best_v:
            best, best_v = i, v
    for k in range(traits.shape[0]):  # eq. (16)
        traits[k] += eta * (reward_map[k, best] - traits[k])
    total = 0.0
    for i in range(mapping.shape[0]):  # q = A gamma, clipped (eq. 13)
        q = 0.0
        for k in range(mapping.shape[1]):
            q += mapping[i, k] * traits[k]
        strategy[i] = max(q, 0.0)
        total += strategy[i]
    for i in range(strategy.shape[0]):
        strategy[i] = strategy[i] / total if total > 0 else 1.0 / strategy.shape[0]


@njit(cache=True, error_model="numpy")
def floor_loop(uniforms, eta, pay_a, pay_b, map_a, map_b, rmap_a, rmap_b, tr_a, tr_b):
    """The floor: len(uniforms) iterations in the paper's order (adapt, then observe)."""
    n_a, n_b = pay_a.shape
    s_a, s_b = np.full(n_a, 1.0 / n_a), np.full(n_b, 1.0 / n_b)
    seen_a, seen_b = np.zeros(n_b), np.zeros(n_a)  # each player's counts of the other
    bel_a, bel_b = np.zeros(n_b), np.zeros(n_a)
    cnt_a, cnt_b = np.zeros(n_a), np.zeros(n_b)
    total_b = 0.0
    for t in range(uniforms.shape[0]):
        a = _sample(uniforms[t, 0], s_a)
        b = _sample(uniforms[t, 1], s_b)
        total_b -= pay_a[a, b]
        _adapt(pay_a, seen_a, map_a, rmap_a, tr_a, s_a, eta)
        _adapt(pay_b, seen_b, map_b, rmap_b, tr_b, s_b, eta)
        n = t + 1.0
        seen_a[b] += 1.0
        seen_b[a] += 1.0
        for j in range(n_b):  # eq. (12)
            bel_a[j] += ((j == b) - bel_a[j]) / n
        for j in range(n_a):
            bel_b[j] += ((j == a) - bel_b[j]) / n
        cnt_a[a] += 1.0
        cnt_b[b] += 1.0
    return total_b + bel_a[0] + bel_b[0] + cnt_a[0] + cnt_b[0]


def _cpu_median(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t = time.process_time()
        fn()
        times.append(time.process_time() - t)
    return statistics.median(times)


def zero_sum(iterations: int, repeats: int) -> None:
    model = ZeroSumGameModel(n_iterations=iterations, collect_every=10**8, rng=1)
    g, pa, pb = model.game, model.game.a, model.game.b
    uniforms = np.random.default_rng(1).random((iterations, 2))
    floor_args = (model.eta, pa.payoff, pb.payoff, pa.mapping, pb.mapping)
    floor_args += (pa.reward_map, pb.reward_map)

    def floor():
        floor_loop(uniforms, *floor_args, pa.traits.copy(), pb.traits.copy())

    saved = [a.copy() for a in (*pa.arrays, *pb.arrays, g.ints, g.floats)]
    rows, blocks = model.datacollector.reserve(1)

    def kernel():  # the same draws, from the initial state each time
        for dst, src in zip((*pa.arrays, *pb.arrays, g.ints, g.floats), saved, strict=True):
            dst[...] = src
        K.play(
            uniforms, model.eta, False, 10**12, 10**12, g.ints, g.floats, model.payoff,
            pa.arrays, pb.arrays, rows, blocks,
        )  # fmt: skip

    def whole():
        ZeroSumGameModel(n_iterations=iterations, collect_every=10**8, rng=2).run()

    for fn in (floor, kernel, whole):
        fn()  # compiled or loaded before timing
    t_floor = _cpu_median(floor, repeats) / iterations * 1e6
    t_kernel = _cpu_median(kernel, repeats) / iterations * 1e6
    t_whole = _cpu_median(whole, repeats) / iterations * 1e6
    print(f"zero-sum, {iterations} iterations, collection off; CPU us per iteration (medians)")
    print(f"  floor loop        {t_floor:7.3f}")
    print(f"  kernel play()     {t_kernel:7.3f}   {t_kernel / t_floor:5.1f}x the floor")
    print(f"  model run()       {t_whole:7.3f}   {t_whole / t_floor:5.1f}x the floor "
          "(construction, draws, metrics)")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=5000)
    parser.add_argument("--repeats", type=int, default=15)
    args = parser.parse_args()
    zero_sum(args.iterations, args.repeats)


if __name__ == "__main__":
    main()
