"""How many threads a compiled kernel may use: every core for one big job in the main
process, one in a worker process of a sweep (whose processes already share the cores).

A kernel whose parallel path gives the same bits as its serial one (the tracking step's
pair sums on a spin pool, models/tracking/sums.py and :mod:`abm.core.spin`) asks
:func:`kernel_threads` once per model; numba's ``NUMBA_NUM_THREADS`` caps it
(``NUMBA_NUM_THREADS=1``: every kernel serial).
"""

from __future__ import annotations

import multiprocessing
import os

import numba

from abm.core.validation import check_int


def available_threads() -> int:
    """The threads numba's parallel kernels may use in this process (NUMBA_NUM_THREADS,
    by default the machine's cores)."""
    return int(numba.config.NUMBA_NUM_THREADS)


def in_worker_process() -> bool:
    """Whether this process was started by :mod:`multiprocessing` (a pool's or dask's worker,
    a report's forked section): its siblings share the cores with it."""
    return multiprocessing.parent_process() is not None


def cores_to_spare() -> bool:
    """Whether the machine's 1-minute load average (this process's own work included)
    stays half a core below the available threads: a parallel kernel whose threads meet at
    every robot waits for any thread other processes hold off its core (measured: 30x
    slower at load 7 on 2 cores, docs/performance.md)."""
    return os.getloadavg()[0] < available_threads() - 0.5


def kernel_threads(threads: int | None, size: int, min_size: int | None) -> int:
    """The threads of one model's kernel: ``threads`` itself when given (1 to
    :func:`available_threads`), else every available core when ``size`` (its robots) is at
    least ``min_size``, this is not a worker process and the machine has cores to spare
    (:func:`cores_to_spare`), else 1; ``min_size`` None: 1 (the kernel's threads only
    when asked for)."""
    if threads is not None:
        return check_int("threads", threads, low=1, high=available_threads())
    if min_size is None or size < min_size or available_threads() < 2 or in_worker_process():
        return 1
    return available_threads() if cores_to_spare() else 1
