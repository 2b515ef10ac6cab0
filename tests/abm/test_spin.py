"""abm.core.spin: a pool of spinning workers for compiled kernels. Each task posted is done
by every worker once, its results visible to the caller after the wait; an idle pool costs
almost no CPU; close() stops the workers; a forked child's pool is not alive."""

import os
import time

import numpy as np
import pytest
from numba import njit

from abm.core import spin


@njit(nogil=True)
def _adder(ctrl, part, data, out):
    """Worker ``part``: adds its slice of ``data`` into ``out[part]`` for every task."""
    seen = spin.started(ctrl, part)
    threads = ctrl[spin.THREADS]
    while True:
        gen = spin.next_task(ctrl, seen)
        if gen < 0:
            return
        seen = gen
        n = data.shape[0]
        total = 0.0
        for j in range(n * part // threads, n * (part + 1) // threads):
            total += data[j] * ctrl[spin.TASK]  # the task's own integer, written beside GEN
        out[part] = total
        spin.finish(ctrl, part, gen)


@njit
def _tasks(ctrl, data, out, count):
    """``count`` tasks with factors 1..count; the caller does part 0 of each."""
    threads = ctrl[spin.THREADS]
    n = data.shape[0]
    totals = np.zeros(count)
    for k in range(count):
        ctrl[spin.TASK] = k + 1
        gen = spin.post(ctrl)
        mine = 0.0
        for j in range(0, n // threads):
            mine += data[j] * (k + 1)
        spin.wait(ctrl, gen)
        total = mine
        for part in range(1, threads):
            total += out[part]
        totals[k] = total
    return totals


@pytest.mark.parametrize("threads", [2, 3])
def test_every_task_is_done_by_every_worker_and_seen_by_the_caller(threads):
    data = np.arange(1000, dtype=np.float64)
    out = np.zeros(threads)
    pool = spin.SpinPool(_adder, (data, out), threads)
    try:
        totals = _tasks(pool.ctrl, data, out, 200)
    finally:
        pool.close()
    assert totals.tolist() == [data.sum() * (k + 1) for k in range(200)]
    assert not any(t.is_alive() for t in pool.workers) and not pool.alive()


def test_an_idle_pool_costs_almost_no_cpu():
    data, out = np.zeros(8), np.zeros(2)
    pool = spin.SpinPool(_adder, (data, out), 2)
    try:
        time.sleep(0.3)  # past the spins and the yields
        cpu, wall = time.process_time(), time.perf_counter()
        time.sleep(1.0)
        used = (time.process_time() - cpu) / (time.perf_counter() - wall)
    finally:
        pool.close()
    assert used < 0.1  # a spinning worker would use about 1.0


def test_a_pool_needs_two_threads():
    with pytest.raises(ValueError, match="threads must be at least 2"):
        spin.SpinPool(_adder, (np.zeros(1), np.zeros(1)), 1)


def test_a_forked_child_sees_its_pool_dead():
    pool = spin.SpinPool(_adder, (np.zeros(8), np.zeros(2)), 2)
    try:
        pid = os.fork()
        if pid == 0:
            os._exit(0 if not pool.alive() else 1)
        _, status = os.waitpid(pid, 0)
        assert os.waitstatus_to_exitcode(status) == 0 and pool.alive()
    finally:
        pool.close()
