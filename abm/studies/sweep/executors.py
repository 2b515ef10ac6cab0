"""Executors: where runs execute (this process, a local process pool, a dask cluster), and
the worker side of a run (one run never raises; a chunk of runs is one task).

Pool workers watch the process that started them and exit as soon as it is gone, so no
worker outlives an ``abm sweep`` killed by any signal (SIGKILL included).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import functools
import gc
import logging
import multiprocessing
import os
import select
import sys
import threading
import time
import traceback
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from abm.core.errors import ModelError, UsageError, model_cause, traceback_wanted
from abm.core.exits import end_workers_past_threads
from abm.core.mesa_compat import collection_times
from abm.core.model import build_model, run_model
from abm.core.scenarios import import_object, model_parameters
from abm.core.validation import check_choice, check_int
from abm.studies.sweep.codec import ERROR, LAYOUT, OK, metric_cell, param_cell
from abm.studies.sweep.design import Run

ENGINES = ("serial", "processes", "dask")
#: How often a worker without pidfd support checks that its parent is alive (s).
_POLL = 0.5


# --------------------------------------------------------------------------- one run


def execute(
    model_cls: type, run: Run, max_steps: int | None = None, layout: int = LAYOUT
) -> tuple[dict, Any]:
    """Run one run of a design; never raises. Returns ``(row, model)``.

    An exception inside the model is recorded in the row (``status="error"`` and
    :func:`error_line`: the exception, the model, its step and the line that raised)
    instead of propagating; ``model`` is
    then whatever was built (or None). So is a metric that can never be stored (a name
    that is not a string, a value that cannot be turned into a cell): the run is an
    error naming it, never its chunk. A metric whose name is taken by a model parameter
    or a bookkeeping column is stored as ``metric_<name>``.
    """
    row: dict[str, Any] = {
        "run_id": run.run_id,
        "replication": run.replication,
        "seed": run.seed,
        **{k: param_cell(v, layout) for k, v in run.params.items()},
    }
    start = time.perf_counter()
    model = None
    try:
        model = build_model(model_cls, run.params, run.seed)
        metrics = storable_metrics(run_model(model, max_steps))
        status, error = OK, None
    except Exception as exc:
        metrics, status = {}, ERROR
        error = error_line(exc)
        if traceback_wanted():  # --traceback: every failed run's, where it ran
            print(f"abm: run {run.run_id} failed:", file=sys.stderr)
            traceback.print_exception(model_cause(exc))
    row.update(
        status=status,
        error=error,
        wall_time=time.perf_counter() - start,
        model_steps=getattr(model, "steps", None),
    )
    taken = row.keys() | _parameter_names(model_cls)
    for k, v in metrics.items():
        row[f"metric_{k}" if k in taken else k] = v
    return row, model


def error_line(exc: Exception) -> str:
    """A failed run's stored error: the exception, then where it was raised: the model and
    its step for a :class:`~abm.core.errors.ModelError`, and the file and line that raised, as
    ``ValueError: ... (Model at step 12, model.py:40)``."""
    cause = model_cause(exc)
    where = [f"{exc.model} {exc.where()}"] if isinstance(exc, ModelError) else []
    last = traceback.extract_tb(cause.__traceback__)[-1:]
    where += [f"{Path(last[0].filename).name}:{last[0].lineno}"] if last else []
    text = f"{type(cause).__name__}: {str(cause).strip()}"
    return text + (f" ({', '.join(where)})" if where else "")


def storable_metrics(metrics: Any) -> dict[str, Any]:
    """``run()``'s metrics as cells (:func:`metric_cell`), or TypeError / ValueError naming
    the metric that can never be stored (every cell can: a column whose types disagree,
    or that holds lists, is stored as JSON)."""
    if not isinstance(metrics, dict):
        raise TypeError(f"run() must return a dict of metrics; got {type(metrics).__name__}")
    out = {}
    for k, v in metrics.items():
        if not isinstance(k, str):
            raise TypeError(f"run() returned a metric named {k!r:.60}; names must be strings")
        try:
            k.encode()
            out[k] = metric_cell(v)
        except Exception as exc:
            raise ValueError(
                f"metric {k!r:.60} cannot be stored: {type(exc).__name__}: {exc}"
            ) from None
    return out


@functools.cache
def _parameter_names(model_cls: type) -> frozenset[str]:
    return frozenset(model_parameters(model_cls))


def _frames(model: Any, run_id: int) -> tuple[pd.DataFrame | None, pd.DataFrame | None]:
    dc = model.datacollector
    steps = agents = None
    if dc.model_reporters:
        df = dc.get_model_vars_dataframe().reset_index(drop=True)
        times = collection_times(dc)  # model.time at each collect()
        if times is not None and len(times) == len(df):
            df.insert(0, "time", np.asarray(times, dtype=float))
        df.insert(0, "collection", np.arange(len(df)))
        df.insert(0, "run_id", run_id)
        steps = _flatten(df)
    if dc.agent_reporters:
        df = dc.get_agent_vars_dataframe().reset_index()
        df.insert(0, "run_id", run_id)
        agents = _flatten(df)
    return steps, agents


def run_chunk(
    model_cls: type,
    runs: Sequence[Run],
    max_steps: int | None,
    frames: bool,
    layout: int = LAYOUT,
):
    """Worker side: run a chunk; returns (rows, model frames or None, agent frames or None)."""
    rows, steps, agents = [], [], []
    for run in runs:
        row, model = execute(model_cls, run, max_steps, layout)
        rows.append(row)
        if frames and getattr(model, "datacollector", None) is not None:
            s, a = _frames(model, run.run_id)
            steps += [s] if s is not None else []
            agents += [a] if a is not None else []
    return rows, _concat(steps), _concat(agents)


def _concat(frames: list[pd.DataFrame]) -> pd.DataFrame | None:
    return pd.concat(frames, ignore_index=True) if frames else None


def _flatten(df: pd.DataFrame) -> pd.DataFrame:
    """Containers in cells as their repr (Parquet cells are scalars). Only object columns
    can hold them, so numeric and string columns are left alone (most of a frame, and the
    costly part)."""
    for col in [c for c, t in df.dtypes.items() if t == np.dtype(object)]:
        values = df[col].tolist()
        if any(isinstance(v, list | tuple | dict) for v in values):
            df[col] = [repr(v) if isinstance(v, list | tuple | dict) else v for v in values]
    return df


# --------------------------------------------------------------------------- workers


def watch_parent(parent_pid: int, model_ref: str | None = None) -> None:
    """Pool worker initializer: exit when ``parent_pid`` ends; import the model once.

    Linux: ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` when the worker's own parent is the
    sweep (``fork``), and in every case a daemon thread blocked on a pidfd of the sweep
    process (or polling it where pidfds do not exist), so a worker of a forkserver also
    goes when the sweep is killed.
    """
    if sys.platform.startswith("linux") and os.getppid() == parent_pid:
        with contextlib.suppress(OSError, AttributeError):
            import ctypes
            import signal

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    try:
        fd = os.pidfd_open(parent_pid)
    except ProcessLookupError:
        os._exit(1)  # the sweep is already gone
    except (AttributeError, OSError):
        fd = None
    threading.Thread(target=_wait_for_exit, args=(parent_pid, fd), daemon=True).start()
    end_workers_past_threads()  # a model's non-daemon threads do not keep the pool open
    if model_ref is not None:
        with contextlib.suppress(ValueError):
            import_object(model_ref)  # imports (and any compilation) once per worker
    # The imports' objects (numba, pandas, Mesa: ~10^5) live as long as the worker: out of
    # the garbage collector's sight, its full collections, which each run's Mesa model (a
    # web of cycles) triggers, scan only the runs' objects (500 20-robot tracking missions
    # in one process after importing the model, loaded machine: mean CPU time per mission
    # 3.59 ms, 2.53 ms once frozen; the medians, 2.51 and 2.48 ms, barely move).
    gc.freeze()


def _wait_for_exit(pid: int, fd: int | None) -> None:
    if fd is not None:
        select.select([fd], [], [])
    else:
        while _alive(pid):
            time.sleep(_POLL)
    os._exit(1)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


# --------------------------------------------------------------------------- engines


class SerialExecutor(cf.Executor):
    """An Executor that runs each call at submit time, in this process."""

    def submit(self, fn, /, *args, **kwargs):
        fut: cf.Future = cf.Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except BaseException as exc:
            if isinstance(exc, KeyboardInterrupt):
                raise
            fut.set_exception(exc)
        return fut


#: (workers, start method) -> the pool kept by an open reuse_pool() (None: none open).
_SHARED_POOLS: dict[tuple[int, str], cf.ProcessPoolExecutor] | None = None


@contextlib.contextmanager
def reuse_pool() -> Iterator[None]:
    """Within this block, sweeps on the processes engine with the same number of workers
    and start method share one pool, started by the first and shut down when the block
    ends: a program that runs many short sweeps (``abm reproduce``) starts its workers,
    and loads their compiled kernels, once. Nested blocks are the outer one."""
    global _SHARED_POOLS
    if _SHARED_POOLS is not None:
        yield
        return
    _SHARED_POOLS = {}
    try:
        yield
    finally:
        pools, _SHARED_POOLS = _SHARED_POOLS, None
        for pool in pools.values():
            pool.shutdown(wait=True, cancel_futures=True)


@contextlib.contextmanager
def open_executor(
    engine: str = "processes",
    *,
    workers: int | None = None,
    address: str | None = None,
    start_method: str | None = None,
    model_ref: str | None = None,
) -> Iterator[tuple[cf.Executor, int]]:
    """An Executor for ``engine`` and its number of parallel slots; shut down on exit.

    ``processes`` starts its pool with ``start_method``: by default ``forkserver``
    (``spawn`` where there is none), not ``fork``, because the parent may hold threads
    (tqdm, dask, pyarrow); ``"fork"`` starts about a second faster. Its workers import
    ``model_ref`` once when they start and exit when this process ends. ``dask`` starts a
    LocalCluster of ``workers`` single-threaded worker processes, or joins the scheduler
    at ``address``.
    """
    check_choice("engine", engine, ENGINES)
    if address is not None and engine != "dask":
        raise UsageError(f"address is only used with engine 'dask'; got engine {engine!r}")
    if workers is not None:
        workers = check_int("workers", workers, low=1, high=1024)
    if engine == "serial":
        yield SerialExecutor(), 1
    elif engine == "processes":
        n = workers or os.cpu_count() or 1
        methods = multiprocessing.get_all_start_methods()
        default = "forkserver" if "forkserver" in methods else "spawn"
        ctx = multiprocessing.get_context(
            check_choice("start_method", start_method or default, methods)
        )
        key = (n, ctx.get_start_method())
        shared = _SHARED_POOLS.get(key) if _SHARED_POOLS is not None else None
        if shared is not None and not getattr(shared, "_broken", False):
            yield shared, n  # reuse_pool(): warm workers, shut down when it closes
            return
        pool = cf.ProcessPoolExecutor(
            max_workers=n,
            mp_context=ctx,
            initializer=watch_parent,
            initargs=(os.getpid(), model_ref),
        )
        if _SHARED_POOLS is not None:
            _SHARED_POOLS[key] = pool
            yield pool, n
            return
        try:
            yield pool, n
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
    else:
        with _dask_client(workers, address) as client:
            slots = sum(client.nthreads().values()) or 1
            yield client.get_executor(pure=False), slots


@contextlib.contextmanager
def _dask_client(workers: int | None, address: str | None):
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise UsageError(
            "engine 'dask' needs dask.distributed: pip install 'personality-swarm[dask]'"
        ) from None
    if address is not None:
        try:
            client = Client(address, timeout="10s")
        except (OSError, TimeoutError) as exc:
            raise UsageError(f"cannot reach the dask scheduler at {address!r}: {exc}") from None
        with client:
            yield client
        return
    n = workers or os.cpu_count() or 1
    with warnings.catch_warnings():  # the scheduler's HTTP port moves if 8787 is taken
        warnings.filterwarnings("ignore", message="Port .* is already in use")
        cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=logging.ERROR,
        )
    with cluster, Client(cluster) as client:
        yield client
