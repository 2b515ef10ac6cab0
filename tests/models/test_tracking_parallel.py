"""The tracking step on threads (models/tracking/sums.py): the same bits as the serial kernel
on any number of threads, and the policy that picks the threads (abm/core/threads.py)."""

import multiprocessing
import os
import pickle
import subprocess
import sys

import numpy as np
import pytest

from abm.core import threads as T
from abm.errors import UsageError
from models.tracking import TargetTrackingModel
from models.tracking.model import PARALLEL_MIN_ROBOTS
from models.tracking.sums import CHUNK, _lanes, fixed_sum


def mission(pair_threads: int | None, n: int = 2500, **kw):
    """A short mission's end state with the step's pair terms on ``pair_threads`` threads
    (None: the serial kernel)."""
    model = TargetTrackingModel(n_robots=n, rng=11, threads=1, max_seconds=14, **kw)
    model.swarm.threads = pair_threads
    try:
        metrics = model.run()
    finally:
        model.swarm.close_pool()
    frame = model.datacollector.get_model_vars_dataframe().to_numpy(float)
    sw = model.swarm
    return metrics, (frame, sw.positions.copy(), sw.table.copy(), sw.flags.copy(), sw.log.copy())


def assert_same_bits(a, b):
    for x, y in zip(a, b, strict=True):
        assert x.tobytes() == y.tobytes()


def test_a_big_mission_has_the_serial_kernels_bits_on_two_and_three_threads():
    metrics, serial = mission(None)
    assert metrics["n_never_launched"] == 2500 - 14  # one out per step; sums over all 2,500
    # 2,500 robots are 5 chunks: parts of 3 + 2 chunks on two threads, 1 + 2 + 2 on three
    # (more threads than cores: the same bits, only slower)
    for threads in (2, 3):
        _, other = mission(threads)
        assert_same_bits(serial, other)


def huddled_step(pair_threads, reading, n=1100):
    """One step of n robots (3 chunks of the sums) all out in a huddle, under ``reading``
    (a dict on calibrated)."""
    model = TargetTrackingModel(
        n_robots=n, rng=2, threads=1, collect_every=0, reading={"preset": "calibrated", **reading}
    )
    for robot in model.robots:
        robot.launch()
    scale = 0.3 * np.sqrt(n) / 2.0
    model.space.agent_positions[:] = np.random.default_rng(2).normal(scale=scale, size=(n, 2))
    model.swarm.threads = pair_threads
    try:
        model.step()
    finally:
        model.swarm.close_pool()
    sw = model.swarm
    assert sw.flags[:, 4].any()  # they acted
    return sw.positions.copy(), sw.table.copy(), sw.flags.copy()


@pytest.mark.parametrize(
    "reading",
    [
        {},  # the E3 dot product with one shared exponential per pair
        {"robot_sigma": 0.05},  # sharp fields: own exponentials (kr > KR_SHARED_EXP)
        {"e3_form": "norm"},
        {"e3_form": "field", "f_max_field": "total"},
        {"shot_form": "gradient"},  # the gradient again at the new point
        {"robot_updates": "synchronous", "shot_form": "gradient", "shot_after_move": False},
    ],
)
def test_every_pair_sum_has_the_serial_bits_on_threads(reading):
    # two threads: each branch split 1 + 2 chunks. Three threads (more than these 2 cores)
    # are tested on the big mission above; on this huddle they take about 15 s a branch.
    serial = huddled_step(None, reading)
    assert_same_bits(serial, huddled_step(2, reading))


def test_a_sum_is_one_chunk_up_to_chunk_robots_and_chunk_totals_in_order_above():
    """fixed_sum's order: up to CHUNK terms the four lanes of every swarm the report and the
    pinned runs use (so their bits did not move), above it the chunks' totals in order."""
    rng = np.random.default_rng(5)
    for n in (1, 3, 4, 7, 100, CHUNK - 1, CHUNK):
        a = rng.normal(size=n) * 10.0 ** rng.integers(-8, 8, size=n)
        assert fixed_sum(a) == _lanes(a) == four_lanes(a)
    a = rng.normal(size=3 * CHUNK + 17) * 10.0 ** rng.integers(-8, 8, size=3 * CHUNK + 17)
    chunks = [four_lanes(a[lo : lo + CHUNK]) for lo in range(0, len(a), CHUNK)]
    expect = chunks[0]
    for t in chunks[1:]:
        expect += t
    assert fixed_sum(a) == expect


def four_lanes(a):
    """The four interleaved partial sums, in Python (the order fixed_sum keeps per chunk)."""
    s = [0.0, 0.0, 0.0, 0.0]
    body = len(a) - len(a) % 4
    for j in range(body):
        s[j % 4] += float(a[j])
    total = (s[0] + s[1]) + (s[2] + s[3])
    for j in range(body, len(a)):
        total += float(a[j])
    return total


def test_a_pool_is_made_again_for_new_threads_a_copy_and_after_close():
    model = TargetTrackingModel(n_robots=1100, rng=3, threads=1, collect_every=0, max_seconds=3)
    sw = model.swarm
    assert sw.kernel_pool() is None  # the serial kernel: no pool, no thread
    sw.threads = 2
    ctrl, _ = sw.kernel_pool()
    assert sw.kernel_pool()[0] is ctrl  # kept while it serves
    workers = sw._pool.workers
    assert all(t.is_alive() for t in workers)
    sw.threads = 3
    assert sw.kernel_pool()[0] is not ctrl  # three threads: a new pool, the old one stopped
    assert not any(t.is_alive() for t in workers)
    copy = pickle.loads(pickle.dumps(sw))
    assert copy._pool is None and copy.kernel_pool()[0] is not sw.kernel_pool()[0]
    for s in (sw, copy):
        threads = s._pool.workers
        s.close_pool()
        assert s._pool is None and not any(t.is_alive() for t in threads)


def test_a_forked_child_starts_its_own_pool():
    """The workers do not survive a fork: a child stepping its parent's swarm makes its own
    pool (else it would wait for threads that are not there)."""
    model = TargetTrackingModel(n_robots=1100, rng=3, threads=1, collect_every=0, max_seconds=3)
    model.swarm.threads = 2
    model.swarm.kernel_pool()
    ctx = multiprocessing.get_context("fork")
    with ctx.Pool(1) as pool:
        child = pool.apply(_step_in_child, (model,))  # pickled: the child's copy
    assert child == 2
    pid = os.fork()
    if pid == 0:  # the forked child steps the very swarm it inherited
        code = 0
        try:
            assert not model.swarm._pool.alive()
            model.step()
            assert model.swarm._pool.alive()
        except BaseException:
            code = 1
        os._exit(code)
    _, status = os.waitpid(pid, 0)
    model.swarm.close_pool()
    assert os.waitstatus_to_exitcode(status) == 0


def _step_in_child(model):
    model.step()
    threads = model.swarm._pool.threads
    model.swarm.close_pool()
    return threads


def test_the_serial_kernel_is_the_default_below_the_threshold_and_in_workers(monkeypatch):
    monkeypatch.setattr(T, "cores_to_spare", lambda: True)
    high, size = T.available_threads(), 2_000  # a kernel that declares a threshold
    assert T.kernel_threads(None, size - 1, size) == 1
    assert T.kernel_threads(None, size, size) == high
    monkeypatch.setattr(T, "cores_to_spare", lambda: False)  # a loaded machine
    assert T.kernel_threads(None, size, size) == 1
    monkeypatch.setattr(T, "cores_to_spare", lambda: True)
    monkeypatch.setattr(T, "in_worker_process", lambda: True)
    assert T.kernel_threads(None, 10**6, size) == 1
    assert T.kernel_threads(high, 10, size) == high  # asked for: given
    monkeypatch.setattr(T, "in_worker_process", lambda: False)
    assert T.kernel_threads(None, 10**6, None) == 1  # no threshold: only when asked for


def test_a_pool_worker_knows_it_is_one_and_keeps_one_thread():
    assert not T.in_worker_process()
    with multiprocessing.get_context("spawn").Pool(1) as pool:
        assert pool.apply(T.in_worker_process) is True
        assert pool.apply(T.kernel_threads, (None, 10**6, 1)) == 1


def test_the_model_takes_its_threads_and_says_which_it_runs(monkeypatch):
    model = TargetTrackingModel(n_robots=30, rng=0, threads=1)
    assert (model.threads, model.swarm.threads) == (1, None)
    assert TargetTrackingModel(n_robots=30, rng=0).threads == 1  # below the threshold
    high = T.available_threads()
    monkeypatch.setattr(T, "cores_to_spare", lambda: True)  # an idle machine
    big = TargetTrackingModel(n_robots=PARALLEL_MIN_ROBOTS, rng=0, max_seconds=2)
    assert (big.threads, big.swarm.threads) == (high, None if high == 1 else high)
    assert TargetTrackingModel(n_robots=PARALLEL_MIN_ROBOTS - 1, rng=0).threads == 1
    monkeypatch.setattr(T, "cores_to_spare", lambda: False)  # a loaded one
    assert TargetTrackingModel(n_robots=PARALLEL_MIN_ROBOTS, rng=0).threads == 1
    # many cores: about 1,000 robots (two chunks of the sums) per thread at least
    monkeypatch.setattr(T, "cores_to_spare", lambda: True)
    monkeypatch.setattr(T, "available_threads", lambda: 8)
    for n, expect in ((2_000, 2), (5_500, 5), (9_000, 8)):
        assert TargetTrackingModel(n_robots=n, rng=0, max_seconds=2).threads == expect
    asked = TargetTrackingModel(n_robots=30, rng=0, max_seconds=2, threads=high)
    assert asked.threads == high
    assert asked.swarm.threads == (None if high == 1 else high)


@pytest.mark.parametrize("bad", [0, -1, 1.5, "two", 10**6])
def test_bad_threads_name_themselves_and_the_range(bad):
    with pytest.raises(UsageError, match=r"threads must be an integer"):
        TargetTrackingModel(n_robots=5, threads=bad)


SERIAL_ONLY = """
import threading
from models.tracking import TargetTrackingModel as M
from models.tracking.sums import pair_worker, pooled_sums
M(n_robots=20, rng=0).run()
m = M(n_robots=20, rng=0)
for _ in range(3):
    m.step()
print(len(pair_worker.signatures), len(pooled_sums.signatures), threading.active_count())
"""


def test_a_serial_mission_neither_compiles_nor_starts_the_pool():
    """run() and step() of a small swarm: no pool thread starts and the pooled kernels are
    neither compiled nor loaded (the report's and the sweeps' missions pay nothing)."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    out = subprocess.run([sys.executable, "-c", SERIAL_ONLY], capture_output=True, text=True,
                         check=True, env=env)  # fmt: skip
    assert out.stdout.split() == ["0", "0", "1"]
