"""Threads that meet in microseconds: a pool of spinning workers for compiled kernels.

A kernel whose work per call is tens of microseconds (the O(N) pair terms of one robot's
turn) cannot pay a fork and join per call: numba's ``prange`` launch costs about as much as
the work itself. A :class:`SpinPool` starts its workers once; each runs a compiled loop
(``nogil``) that spins on a generation counter in a shared ``int64`` array, does its part of
the task the caller posted, and says so with a counter of its own. The caller posts, does
part 0 itself and spins until every worker is done: a meeting costs a few cache-line
transfers, not a system call.

The protocol, all in the control array ``ctrl`` (each field on its own cache line):

- the caller writes the task's inputs, then :func:`post` (a release store of the next
  generation); a worker's :func:`next_task` sees it with an acquire load, so the inputs are
  visible to it; the worker writes its results, then :func:`finish` (a release store); the
  caller's :func:`wait` (acquire loads) then sees them. No lock, no fastmath: what a worker
  computes is what the caller would have computed.
- A worker idle for a while backs off (``sched_yield``, then ``usleep``), so an idle pool
  costs almost no CPU; the first task after a long idle waits at most :data:`LONG_NAP_US`.
- Spinning threads suit an idle machine only: a worker whose core another process holds
  makes every meeting wait for the scheduler (the policy in :mod:`abm.core.threads` asks for
  threads only with cores to spare).

The workers are daemon threads holding no GIL while they run; :meth:`SpinPool.close` (also
called when the pool is garbage-collected and at exit) stops them. They do not survive a
``fork()``: :meth:`SpinPool.alive` says whether this process's pool still has its workers.
"""

from __future__ import annotations

import os
import threading
import time
import weakref
from collections.abc import Callable

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

#: Slots of the control array, one cache line (8 int64) apart.
GEN, STOP, THREADS = 0, 8, 16
#: The task's own integers (kind, flags, addresses) live beside GEN: slots 1-7.
TASK = 1
#: Pause instructions before a worker starts yielding its core, and yields before it naps.
SPINS, YIELDS = 1 << 16, 1 << 12
#: A napping worker's sleep per look, in microseconds: NAP_US for its first NAPS looks (0.1 s),
#: then LONG_NAP_US (an idle pool, say a model left in a notebook, then costs ~500 wake-ups
#: a second; the first task after that waits at most 2 ms).
NAP_US, NAPS, LONG_NAP_US = 200, 500, 2000


def done_slot(part: int) -> int:
    """The slot where worker ``part`` (1, 2, ...) counts the tasks it has finished."""
    return 24 + 8 * part


def line_aligned_zeros(shape: int | tuple[int, ...], dtype: type = np.float64) -> np.ndarray:
    """A zeroed C array whose data starts on a cache line (64 bytes) and is followed by a
    line of padding, so that no other object's bytes share its lines (a thread writing
    beside a pool's arrays would otherwise slow every meeting: false sharing)."""
    dt = np.dtype(dtype)
    count = int(np.prod(shape))
    raw = np.zeros(count * dt.itemsize + 3 * 64, dtype=np.uint8)
    start = (-raw.ctypes.data) % 64 + 64
    return raw[start : start + count * dt.itemsize].view(dt).reshape(shape)


def control_array(threads: int) -> np.ndarray:
    """A zeroed control array for a pool of ``threads`` (the caller's included), each slot
    group on its own cache line."""
    ctrl = line_aligned_zeros(done_slot(threads) + 8, np.int64)
    ctrl[THREADS] = threads
    return ctrl


def _item_pointer(context, builder, signature, args):
    aty = signature.args[0]
    ary = context.make_array(aty)(context, builder, args[0])
    return cgutils.get_item_pointer(context, builder, aty, ary, [args[1]])


@intrinsic
def load_acquire(typingctx, arr, index):
    """``arr[index]`` (an int64 array) read with acquire ordering."""
    sig = types.int64(arr, index)

    def codegen(context, builder, signature, args):
        return builder.load_atomic(_item_pointer(context, builder, signature, args), "acquire", 8)

    return sig, codegen


@intrinsic
def store_release(typingctx, arr, index, value):
    """``arr[index] = value`` (an int64 array) written with release ordering."""
    sig = types.void(arr, index, types.int64)

    def codegen(context, builder, signature, args):
        ptr = _item_pointer(context, builder, signature, args)
        builder.store_atomic(args[2], ptr, "release", 8)
        return context.get_dummy_value()

    return sig, codegen


def _call_void(builder, name: str, argtypes: list, args: list) -> None:
    fnty = ir.FunctionType(ir.IntType(32), argtypes)
    builder.call(cgutils.get_or_insert_function(builder.module, fnty, name), args)


@intrinsic
def cpu_pause(typingctx):
    """The x86 ``pause`` instruction: a spin-wait hint."""
    sig = types.void()

    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.VoidType(), [])
        pause = cgutils.get_or_insert_function(builder.module, fnty, "llvm.x86.sse2.pause")
        builder.call(pause, [])
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def os_yield(typingctx):
    """libc's ``sched_yield()``: the core to any other runnable thread."""
    sig = types.void()

    def codegen(context, builder, signature, args):
        _call_void(builder, "sched_yield", [], [])
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def os_nap(typingctx, microseconds):
    """libc's ``usleep(microseconds)``."""
    sig = types.void(types.int64)

    def codegen(context, builder, signature, args):
        us = builder.trunc(args[0], ir.IntType(32))
        _call_void(builder, "usleep", [ir.IntType(32)], [us])
        return context.get_dummy_value()

    return sig, codegen


@njit(nogil=True, cache=True)
def post(ctrl):
    """Publish the task whose inputs the caller has written; its generation."""
    gen = ctrl[GEN] + 1
    store_release(ctrl, GEN, gen)
    return gen


@njit(nogil=True, cache=True)
def wait(ctrl, gen):
    """Spin until every worker has finished task ``gen`` (yielding the core after
    :data:`SPINS` pauses: a worker that another process holds off its core needs it)."""
    for part in range(1, ctrl[THREADS]):
        slot = 24 + 8 * part
        idle = 0
        while load_acquire(ctrl, slot) != gen:
            idle += 1
            if idle < SPINS:
                cpu_pause()
            else:
                os_yield()


@njit(nogil=True, cache=True)
def next_task(ctrl, seen):
    """A worker's wait for a generation other than ``seen``: it, or -1 when told to stop.
    Spins, then yields its core, then naps (:data:`SPINS`, :data:`YIELDS`, :data:`NAP_US`,
    then :data:`LONG_NAP_US`)."""
    idle = 0
    while True:
        gen = load_acquire(ctrl, GEN)
        if gen != seen:
            return gen
        if load_acquire(ctrl, STOP) != 0:
            return -1
        idle += 1
        if idle < SPINS:
            cpu_pause()
        elif idle < SPINS + YIELDS:
            os_yield()
        elif idle < SPINS + YIELDS + NAPS:
            os_nap(NAP_US)
        else:
            os_nap(LONG_NAP_US)


@njit(nogil=True, cache=True)
def finish(ctrl, part, gen):
    """Worker ``part`` has finished task ``gen`` (its results are written)."""
    store_release(ctrl, 24 + 8 * part, gen)


@njit(nogil=True, cache=True)
def started(ctrl, part):
    """Worker ``part`` is in its loop (holding no GIL): the generation it starts from."""
    store_release(ctrl, 24 + 8 * part, -1)
    return load_acquire(ctrl, GEN)


def _stop(ctrl: np.ndarray, workers: list[threading.Thread]) -> None:
    ctrl[STOP] = 1
    for t in workers:
        t.join(timeout=5.0)


class SpinPool:
    """``threads - 1`` daemon threads, each running ``worker(ctrl, part, *args)`` (a compiled
    ``nogil`` loop: :func:`started`, then :func:`next_task` / its part / :func:`finish` until
    :func:`next_task` says -1), part 1 to ``threads - 1``; the caller is part 0.

    The pool is ready when every worker is in its loop: a caller that holds the GIL while
    it spins (any compiled kernel called from Python) would otherwise wait for a worker
    that waits for the GIL.
    """

    def __init__(self, worker: Callable, args: tuple, threads: int, timeout: float = 900.0):
        if threads < 2:
            raise ValueError(f"threads must be at least 2 for a pool; got {threads}")
        self.threads = threads
        self.args = args
        self.ctrl = ctrl = control_array(threads)
        self.pid = os.getpid()
        self.workers = [
            threading.Thread(
                target=worker, args=(ctrl, part, *args), daemon=True, name=f"abm-spin-{part}"
            )
            for part in range(1, threads)
        ]
        self._finalizer = weakref.finalize(self, _stop, ctrl, self.workers)
        for t in self.workers:
            t.start()
        end = time.monotonic() + timeout  # (a worker's first call may load its kernel)
        for part, t in enumerate(self.workers, start=1):
            while ctrl[done_slot(part)] != -1:
                if not t.is_alive() or time.monotonic() > end:
                    self.close()
                    raise RuntimeError(f"worker {part} of a spin pool did not start")
                time.sleep(0.0005)
            ctrl[done_slot(part)] = 0

    def alive(self) -> bool:
        """Whether this process's workers are running (False in a forked child, or closed)."""
        return (
            self.pid == os.getpid()
            and self.ctrl[STOP] == 0
            and all(t.is_alive() for t in self.workers)
        )

    def close(self) -> None:
        """Stop the workers (idempotent)."""
        self._finalizer()
