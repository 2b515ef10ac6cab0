"""Zero-sum and leaving-room against the arithmetic floors of their runs, in one process.

Run: .venv/bin/python benchmarks/bench_floors.py [--iterations 5000] [--repeats 15]
[--games 100] [--only zero-sum|leaving-room]

Zero-sum:
The floor is a minimal compiled loop doing the arithmetic one iteration of Algorithm 2
cannot avoid, for the model's own game and mappings: both players' draws by inverse CDF,
the payoff, each player's best response to its counts (M c, argmax, eq. 10-11), the trait
step (eq. 16) and the strategy q = A gamma clipped and renormalised (eq. 13), then the
running beliefs and frequencies (eq. 12). It keeps the data in a few flat arrays and sums
plainly (no pairwise order, no per-player array tuples, no collection), compiled without
fastmath as the model's kernel is (fastmath is not an option for a run whose bits are
pinned). Timed: the floor loop, the kernel's ``play`` over the same draws (state reset
each time), and the whole model run (construction, draws and metrics included), all per
iteration; CPU time (``time.process_time``), the three timed in turn in each repeat, medians
of the per-repeat ratios to the floor; the ratios are what to compare.
Also timed in turn with them (issue 31, runs whose fixed costs vanish): ``run()`` with the
default collection (every iteration), that plus the model frame read once
(``datacollector.get_model_vars_dataframe()``), the construction alone and Mesa's own
``mesa.Model.__init__`` alone (the floor of any construction); docs/fixed-costs.md.

What separated the kernel from the floor (issue 20, measured with numba's inspect_llvm and
this script): not the arithmetic, nor the pairwise sum (below 8 terms it is the plain sum;
up to 128 one block), but numba's calls and reference counts. Each helper was a separate
compiled function (LLVM did not inline across them), every call bound its arrays to new
names (an NRT_incref/NRT_decref pair, an atomic add each, per array), ``m[i]`` built a view
per row, and ``p[TRAITS]`` took a tuple item per use: 10x the floor. Round 3 compiled the
helpers into ``play`` (``inline="always"``), unpacked the players' tuples once and inlined
the trait step once: 3.8-4.5x, with 98 incref sites left at the inlined helpers'
boundaries (an inlined helper's argument is a new name for the caller's array, counted up
where it is bound and down where it dies, in other blocks than the pruning pass pairs).
Round 4 compiles ``play``, ``record`` and ``exploitability`` without numba's runtime
(``kernel.NO_REFCOUNTS``: they allocate nothing, and the arrays they are handed belong to
the caller for the whole call), which removes every count and leaves the helpers as they
are: 1.1-1.2x, the same bits. The rest was not broken down further; the kernel does more
than the floor (B's 10-term rows summed in numpy's pairwise order through a work array, the
raw q, beliefs and frequencies kept in the state's arrays, the collection's test each
iteration).

Leaving-room: the floor is a minimal compiled loop of a whole ``n_games`` run of Algorithm 3
(the literal reading: sequential moves, every robot in the room a player, traits carried):
per second, one uniform per robot in the room from the same numpy Generator (line 5) and
the walk/wait choice (eq. 32), then robots 1, 2, 3 in turn: the conflict game's reward
against the others in the room and the trait step (eq. 5, clipped and renormalised, eq. 4),
the walk toward the door unless it overlaps a robot (line 18), and leaving at the door;
a game ends when the room is empty and the robots go back to the start. No Mesa, no
collection, no games table, no action log. With the model's seed it plays the model's very
games (checked: the same seconds per game), so the two do the same arithmetic. Timed per
robot-second (one robot in the room for one second): the floor, the kernel's ``play`` over
a fresh model (collection into preallocated rows included), ``LeavingRoomModel(...).run()``
(construction, run, metrics), that plus the ``games`` DataFrame (and that first read of
``games`` alone), and ``run()`` collecting only the first and last seconds
(``collect_every=10**6``), ``run()`` plus the model frame read once, the construction alone
and ``mesa.Model.__init__`` alone; CPU time, medians of the per-repeat ratios to the floor
(floor and model timed alternately in each repeat).

The room's kernel is compiled as zero-sum's, without reference counts (issue 20, third
pass): ``play`` went from 2.2x its floor to 1.6x, with the same bits.

The games frame (issue 20): it was pandas' ``DataFrame`` of 16 columns built from the
room's arrays with numpy calls per column and per robot, about 4 floors. It is now one
compiled pass over the finished games' rows (``kernel.game_table``: the integer and float
columns as two 2-D arrays, the outcome names and action letters as byte buffers with their
offsets), an Arrow string array over each buffer, and the frame made from those blocks
(``pandas.api.internals.create_dataframe_from_blocks``: no inference, no copy); it is kept
until another game finishes and each read returns a shallow copy (copy-on-write keeps the
kept frame as built). What is left is pandas' per-object cost: the four string arrays, the
frame's six blocks and the shallow copy.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import mesa
import numpy as np
from numba import njit

from abm.bitgen import next_double, next_double_address
from models.leaving_room import LeavingRoomModel
from models.leaving_room import kernel as RK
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


@njit(cache=True, error_model="numpy")
def room_floor_loop(fn, state, n_games, eta, start, traits, payoffs, seconds):
    """The room's floor: n_games evacuations of Algorithm 3, seconds[g] = game g's length;
    returns the robot-seconds played (traits updated in place). The draws are a Generator's,
    through its next_double (``fn``, ``state``: abm.bitgen.next_double_address, as the
    model's kernel draws them: no Generator to type and unbox at the call)."""
    pos = start.copy()
    inside = np.ones(3, dtype=np.bool_)
    chosen = np.zeros(3, dtype=np.int64)
    robot_seconds = 0
    for g in range(n_games):
        for i in range(3):
            pos[i, 0], pos[i, 1] = start[i, 0], start[i, 1]
            inside[i] = True
        sec, n_in = 0, 3
        while n_in > 0:
            sec += 1
            robot_seconds += n_in
            for i in range(3):  # line 5, eq. (32)
                if inside[i]:
                    p = 0.5 * (1.0 + math.tanh(0.5 * (traits[i, 0] - traits[i, 1])))
                    chosen[i] = 0 if next_double(fn, state) < p else 1
            for i in range(3):  # robots 1, 2, 3 in turn
                if not inside[i]:
                    continue
                reward, others = 0.0, False
                for j in range(3):  # the game against the others in the room
                    if j != i and inside[j]:
                        reward += payoffs[i, chosen[i], chosen[j]]
                        others = True
                if not others:
                    chosen[i] = 0  # line 8: alone, walk
                else:  # eq. (5), then clip and renormalise, eq. (4)
                    a = chosen[i]
                    g0 = traits[i, 0] + eta * (reward if a == 0 else 0.0)
                    g1 = traits[i, 1] + eta * (reward if a == 1 else 0.0)
                    g0, g1 = max(g0, 0.0), max(g1, 0.0)
                    total = g0 + g1
                    if total > 0:
                        traits[i, 0], traits[i, 1] = g0 / total, g1 / total
                    else:
                        traits[i, 0], traits[i, 1] = 0.5, 0.5
                if chosen[i] == 0:  # line 18: one unit toward the door unless that overlaps
                    gx, gy = RK.DOOR_X - pos[i, 0], RK.DOOR_Y - pos[i, 1]
                    dist = math.hypot(gx, gy)
                    if dist <= RK.SPEED + RK.TOL:
                        tx, ty = RK.DOOR_X, RK.DOOR_Y
                    else:
                        step = RK.SPEED / dist
                        tx, ty = pos[i, 0] + gx * step, pos[i, 1] + gy * step
                    free = True
                    for j in range(3):
                        if j != i and inside[j]:
                            if math.hypot(pos[j, 0] - tx, pos[j, 1] - ty) < RK.DIAMETER - RK.TOL:
                                free = False
                    if free:
                        pos[i, 0], pos[i, 1] = tx, ty
                if math.hypot(RK.DOOR_X - pos[i, 0], RK.DOOR_Y - pos[i, 1]) <= RK.TOL:
                    inside[i] = False  # line 19: leaves at the door
                    n_in -= 1
        seconds[g] = sec
    return robot_seconds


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

    def default_run():  # the default collection (every iteration), construction included
        ZeroSumGameModel(n_iterations=iterations, rng=2).run()

    def default_frame():  # ... and the model frame read once, as a user reads it
        m = ZeroSumGameModel(n_iterations=iterations, rng=2)
        m.run()
        m.datacollector.get_model_vars_dataframe()

    def construction():
        ZeroSumGameModel(n_iterations=iterations, rng=2)

    def mesa_init():  # Mesa's own Model.__init__, the floor of any construction
        mesa.Model(rng=2)

    timed = {
        "floor": floor, "kernel": kernel, "whole": whole, "default": default_run,
        "frame": default_frame, "construction": construction, "mesa": mesa_init,
    }  # fmt: skip
    for fn in timed.values():
        fn()  # compiled or loaded before timing
    times: dict[str, list[float]] = {name: [] for name in timed}
    for _ in range(repeats):  # alternately, so that a load change hits every one
        for name, fn in timed.items():
            times[name].append(_cpu_median(fn, 1))
    t_floor = statistics.median(times["floor"]) / iterations * 1e6
    floors = times["floor"]
    print(f"zero-sum, {iterations} iterations; CPU us per iteration, medians "
          f"of {repeats} (ratios per repeat)")  # fmt: skip
    print(f"  floor loop                  {t_floor:7.3f}")
    labels = {
        "kernel": "kernel play(), no collection",
        "whole": "run(), no collection",
        "default": "run(), default collection",
        "frame": "run() + model frame",
        "construction": "construction alone",
        "mesa": "mesa.Model.__init__ alone",
    }
    for name, label in labels.items():
        x = statistics.median([t / f for t, f in zip(times[name], floors, strict=True)])
        print(f"  {label:28s}{t_floor * x:7.3f}   {x:5.2f}x the floor")
    print("  (run(): construction, draws, metrics included; + model frame: "
          "datacollector.get_model_vars_dataframe() once)")  # fmt: skip


def leaving_room(games: int, repeats: int) -> None:
    seed = 1
    model = LeavingRoomModel(n_games=games, rng=seed)
    model.run()
    expected = model.games["seconds"].to_numpy()
    robot_seconds = int(model.room.ints[:, RK.I_LOG_END].sum())  # one action per robot-second
    room = model.room
    seconds = np.zeros(games, dtype=np.int64)

    def floor():
        rng = np.random.default_rng(seed)  # model.rng's stream for this seed
        t = time.process_time()
        n = room_floor_loop(*next_double_address(rng), games, model.eta, room.start,
                            room.initial_traits.copy(), room.payoffs, seconds)  # fmt: skip
        return time.process_time() - t, n

    # rows for every second of the run, allocated once (a collector grown to them on every
    # repeat would churn megabytes of memory between the timings)
    rows = np.empty((model.default_max_steps, len(RK.MODEL_COLUMNS)))
    blocks = np.empty((model.default_max_steps, RK.N_ROBOTS, len(RK.AGENT_COLUMNS)))

    def kernel():  # a fresh model's whole run in one kernel call, collection included
        m = LeavingRoomModel(n_games=games, rng=seed)
        t = time.process_time()
        m.room.play(m.rng, m.default_max_steps, rows, blocks)
        return time.process_time() - t

    def whole(with_games: bool, every: int = 1):
        t = time.process_time()
        m = LeavingRoomModel(n_games=games, collect_every=every, rng=seed)
        m.run()
        if not with_games:
            return time.process_time() - t
        t_games = time.process_time()
        _ = m.games
        end = time.process_time()
        return end - t, end - t_games

    def with_model_frame():  # construction, run() and the model frame read once
        t = time.process_time()
        m = LeavingRoomModel(n_games=games, rng=seed)
        m.run()
        m.datacollector.get_model_vars_dataframe()
        return time.process_time() - t

    def construction():
        t = time.process_time()
        LeavingRoomModel(n_games=games, rng=seed)
        return time.process_time() - t

    def mesa_init():
        t = time.process_time()
        mesa.Model(rng=seed)
        return time.process_time() - t

    _, n = floor()  # compiled or loaded before timing
    if n != robot_seconds or not np.array_equal(seconds, expected):
        raise RuntimeError("the floor loop does not play the model's games")
    kernel()
    keys = ("kernel", "run", "games", "frame", "thin", "model_frame", "construction", "mesa")
    ratios: dict[str, list[float]] = {k: [] for k in keys}
    floors = []
    for _ in range(repeats):  # alternately, so that a load change hits both sides
        t_floor = floor()[0]
        floors.append(t_floor)
        ratios["kernel"].append(kernel() / t_floor)
        ratios["run"].append(whole(False) / t_floor)
        t_whole, t_games = whole(True)
        ratios["games"].append(t_whole / t_floor)
        ratios["frame"].append(t_games / t_floor)
        ratios["thin"].append(whole(False, 10**6) / t_floor)
        ratios["model_frame"].append(with_model_frame() / t_floor)
        ratios["construction"].append(construction() / t_floor)
        ratios["mesa"].append(mesa_init() / t_floor)
    per = statistics.median(floors) / robot_seconds * 1e6
    print(f"leaving-room, {games} games (seed {seed}: {int(seconds.sum())} seconds, "
          f"{robot_seconds} robot-seconds); CPU, medians of {repeats}")  # fmt: skip
    print(f"  floor loop          {per:7.3f} us per robot-second")
    labels = {
        "kernel": "kernel play()",
        "run": "model run()",
        "games": "run() + games",
        "frame": "the games alone",
        "thin": "run(), no frames",
        "model_frame": "run() + model frame",
        "construction": "construction alone",
        "mesa": "mesa.Model() alone",
    }
    for key, label in labels.items():
        r = statistics.median(ratios[key])
        print(f"  {label:20s}  {per * r:7.3f} us per robot-second  {r:5.2f}x the floor")
    print("  (run(): construction, the run with its collection, metrics; + games: the DataFrame,")
    print("   the games alone: reading model.games after that run, built on that first access;")
    print("   no frames: collect_every=10**6, only the first and last rows collected)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=5000)
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--games", type=int, default=100)
    parser.add_argument("--only", choices=("zero-sum", "leaving-room"))
    args = parser.parse_args()
    if args.only != "leaving-room":
        zero_sum(args.iterations, args.repeats)
    if args.only != "zero-sum":
        leaving_room(args.games, args.repeats)


if __name__ == "__main__":
    main()
