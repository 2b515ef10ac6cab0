"""The tracking step on threads (models/tracking/sums.py): the same bits as the serial kernel
on any number of threads, and the policy that picks the threads (abm/core/threads.py)."""

import multiprocessing
import os
import subprocess
import sys

import numba
import numpy as np
import pytest

from abm.core import threads as T
from abm.errors import UsageError
from models.tracking import TargetTrackingModel
from models.tracking.model import PARALLEL_MIN_ROBOTS

TWO = numba.config.NUMBA_NUM_THREADS >= 2
needs_two = pytest.mark.skipif(not TWO, reason="one numba thread (NUMBA_NUM_THREADS)")


def mission(pair_threads: int | None, numba_threads: int, n: int = 2500, **kw):
    """A short mission's end state with the step's pair terms in ``pair_threads`` blocks
    (None: the serial kernel), numba running ``numba_threads`` threads."""
    model = TargetTrackingModel(n_robots=n, rng=11, threads=1, max_seconds=14, **kw)
    model.swarm.threads = pair_threads
    before = numba.get_num_threads()
    numba.set_num_threads(numba_threads)
    try:
        metrics = model.run()
    finally:
        numba.set_num_threads(before)
    frame = model.datacollector.get_model_vars_dataframe().to_numpy(float)
    sw = model.swarm
    return metrics, (frame, sw.positions.copy(), sw.table.copy(), sw.flags.copy(), sw.log.copy())


def assert_same_bits(a, b):
    for x, y in zip(a, b, strict=True):
        assert x.tobytes() == y.tobytes()


@needs_two
def test_a_big_mission_has_the_serial_kernels_bits_on_one_and_two_threads():
    metrics, serial = mission(None, 1)
    assert metrics["n_never_launched"] == 2500 - 14  # one out per step; sums over all 2,500
    _, one = mission(1, 1)
    _, two = mission(2, 2)
    _, two_on_one = mission(2, 1)  # two blocks, one thread
    for other in (one, two, two_on_one):
        assert_same_bits(serial, other)


def huddled_step(pair_threads, reading, n=400):
    """One step of n robots all out in a huddle, under ``reading`` (a dict on calibrated)."""
    model = TargetTrackingModel(
        n_robots=n, rng=2, threads=1, collect_every=0, reading={"preset": "calibrated", **reading}
    )
    for robot in model.robots:
        robot.launch()
    scale = 0.3 * np.sqrt(n) / 2.0
    model.space.agent_positions[:] = np.random.default_rng(2).normal(scale=scale, size=(n, 2))
    model.swarm.threads = pair_threads
    with T.numba_threads(pair_threads):
        model.step()
    sw = model.swarm
    assert sw.flags[:, 4].any()  # they acted
    return sw.positions.copy(), sw.table.copy(), sw.flags.copy()


@needs_two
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
    serial = huddled_step(None, reading)
    assert_same_bits(serial, huddled_step(2, reading))
    assert_same_bits(serial, huddled_step(1, reading))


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
    # spawned (GNU OpenMP's threads, once started, do not survive a fork)
    with multiprocessing.get_context("spawn").Pool(1) as pool:
        assert pool.apply(T.in_worker_process) is True
        assert pool.apply(T.kernel_threads, (None, 10**6, 1)) == 1


def test_the_model_takes_its_threads_and_says_which_it_runs(monkeypatch):
    model = TargetTrackingModel(n_robots=30, rng=0, threads=1)
    assert (model.threads, model.swarm.threads) == (1, None)
    assert TargetTrackingModel(n_robots=30, rng=0).threads == 1  # below the threshold
    monkeypatch.setattr(T, "cores_to_spare", lambda: True)
    # the tracking kernel's threads are slower than its serial loop on these machines
    # (docs/parallel.md): a big swarm keeps the serial kernel unless asked
    assert PARALLEL_MIN_ROBOTS is None
    big = TargetTrackingModel(n_robots=5_000, rng=0, max_seconds=2)
    assert (big.threads, big.swarm.threads) == (1, None)
    high = T.available_threads()
    asked = TargetTrackingModel(n_robots=30, rng=0, max_seconds=2, threads=high)
    assert asked.threads == high
    assert asked.swarm.threads == (None if high == 1 else high)


@pytest.mark.parametrize("bad", [0, -1, 1.5, "two", 10**6])
def test_bad_threads_name_themselves_and_the_range(bad):
    with pytest.raises(UsageError, match=r"threads must be an integer"):
        TargetTrackingModel(n_robots=5, threads=bad)


SERIAL_ONLY = """
import numba.np.ufunc.parallel as P
from models.tracking import TargetTrackingModel as M
from models.tracking.sums import pair_terms_parallel
M(n_robots=20, rng=0).run()
m = M(n_robots=20, rng=0)
for _ in range(3):
    m.step()
print(len(pair_terms_parallel.signatures), P._is_initialized)
"""


def test_a_serial_mission_neither_compiles_nor_loads_the_parallel_kernel():
    """run() and step() of a small swarm: numba's threads never start (the report's and the
    sweeps' missions pay nothing for the parallel path)."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    out = subprocess.run([sys.executable, "-c", SERIAL_ONLY], capture_output=True, text=True,
                         check=True, env=env)  # fmt: skip
    assert out.stdout.split() == ["0", "False"]
