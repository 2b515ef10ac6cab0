"""Replicated parameter sweeps: a full factorial design run on one core, local processes or a
dask cluster, streamed to a Parquet dataset chunk by chunk and resumable after a kill.

A sweep is data (as in Mesa's ``batch_run``, NetLogo's BehaviorSpace and Agents.jl's
``paramscan``): a model class or scenario name, a dict of parameter -> value or list of
values, a number of replications and one root seed. Run ``i`` of the design gets the seed
``SeedSequence(root).spawn(...)[i]`` turned into an integer, so ``Model(**params, rng=seed)``
alone reproduces it (:func:`rerun`).

Run ids put the replication outermost (``run_id = replication * n_points + point``), so a
sweep resumed with more replications keeps every run, and every seed, it already has.

Layout of an output folder::

    sweep.json                 what was swept (checked on resume)
    runs/chunk-A-B.parquet     one tidy row per run, runs A..B of a chunk
    steps/chunk-A-B.parquet    optional: the DataCollector's model rows of those runs
    agents/chunk-A-B.parquet   optional: the DataCollector's agent rows of those runs

A chunk's ``runs`` file is written last and atomically (write then rename): it marks the
chunk as done. Re-running into the same folder skips the runs already stored.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import functools
import itertools
import json
import logging
import math
import multiprocessing
import os
import time
import traceback
import warnings
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import import_module
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from abm.scenarios import check_parameters, load_scenario, model_parameters
from abm.validation import check_choice, check_int

ENGINES = ("serial", "processes", "dask")
#: The bookkeeping columns of every row: these, then the parameters, then
#: STATUS_COLUMNS, then the model's metrics.
ID_COLUMNS = ("run_id", "replication", "seed")
STATUS_COLUMNS = ("status", "error", "wall_time", "model_steps")
OK, ERROR = "ok", "error"
MANIFEST = "sweep.json"
#: Default chunking: about this many seconds of runs per task (few files, little lost to a
#: kill), at most MAX_CHUNK runs.
CHUNK_SECONDS = 2.0
MAX_CHUNK = 1000
#: Manifest entries that may differ on resume (a model given by class or by name is one).
_EXTENSIBLE = ("replications", "scenario")
_FORMAT = 1


# --------------------------------------------------------------------------- the design


@dataclass(frozen=True)
class Run:
    """One run of a design: ``model_cls(**params, rng=seed).run(max_steps)``."""

    run_id: int
    replication: int
    seed: int
    params: dict[str, Any]


@dataclass
class Sweep:
    """A full factorial sweep: every combination of ``params`` values, ``replications`` times.

    ``model`` is a Model class (importable by module path, for the parallel engines), an
    installed scenario name (``abm list``) or ``"package.module:ClassName"``. A value in
    ``params`` that is a list (or a range) is the list of values to sweep; anything else
    is held fixed. To hold a list-valued parameter fixed, wrap it in a list:
    ``{"payoff": [[[1, -1], [-1, 1]]]}``.
    ``seed`` is the root seed; ``None`` draws fresh entropy, recorded so that the sweep can
    be repeated. ``max_steps`` is passed to ``model.run``. ``collect_steps`` and
    ``collect_agents`` also store every run's DataCollector model and agent rows.
    """

    model: type | str
    params: Mapping[str, Any] = field(default_factory=dict)
    replications: int = 1
    seed: int | None = None
    max_steps: int | None = None
    collect_steps: bool = False
    collect_agents: bool = False

    def __post_init__(self) -> None:
        self.replications = check_int("replications", self.replications, low=1)
        if self.max_steps is not None:
            self.max_steps = check_int("max_steps", self.max_steps, low=1)
        if self.seed is None:
            self.seed = int(np.random.SeedSequence().entropy)
        self.seed = check_int("seed", self.seed, low=0)
        self.params = {name: _as_values(v) for name, v in dict(self.params).items()}
        if "rng" in self.params:
            raise ValueError("rng is set for each run from the root seed; give seed= instead")
        check_parameters(self.model_cls, self.params)

    @functools.cached_property
    def model_cls(self) -> type:
        if isinstance(self.model, str) and ":" in self.model:
            return _import_object(self.model)
        if isinstance(self.model, str):
            return load_scenario(self.model)
        return self.model

    @property
    def n_points(self) -> int:
        return math.prod(len(v) for v in self.params.values())

    @property
    def n_runs(self) -> int:
        return self.n_points * self.replications

    def point(self, index: int) -> dict[str, Any]:
        """The parameters of design point ``index`` (last parameter varies fastest)."""
        out = {}
        for name, values in reversed(self.params.items()):
            index, k = divmod(index, len(values))
            out[name] = values[k]
        return dict(reversed(out.items()))

    def run(self, run_id: int) -> Run:
        """Run ``run_id`` of the design, with its seed; O(1), no other run is needed."""
        run_id = check_int("run_id", run_id, low=0, high=self.n_runs - 1)
        replication, index = divmod(run_id, self.n_points)
        return Run(run_id, replication, run_seed(self.seed, run_id), self.point(index))

    def runs(self) -> Iterator[Run]:
        """Every run of the design, in run-id order."""
        return (self.run(i) for i in range(self.n_runs))

    def manifest(self) -> dict[str, Any]:
        cls = self.model_cls
        return {
            "format": _FORMAT,
            "model": f"{cls.__module__}:{cls.__qualname__}",
            "scenario": self.model if isinstance(self.model, str) else None,
            "params": _jsonable(self.params),
            "replications": self.replications,
            "seed": self.seed,
            "max_steps": self.max_steps,
            "collect_steps": self.collect_steps,
            "collect_agents": self.collect_agents,
        }

    @classmethod
    def from_folder(cls, out: str | Path) -> Sweep:
        """The sweep stored in ``out/sweep.json`` (params as JSON gives them back)."""
        m = _read_manifest(Path(out))
        if m is None:
            raise ValueError(f"{str(out)!r} holds no sweep ({MANIFEST} not found)")
        return cls(
            model=m["scenario"] or m["model"],
            params=m["params"],
            replications=m["replications"],
            seed=m["seed"],
            max_steps=m["max_steps"],
            collect_steps=m["collect_steps"],
            collect_agents=m["collect_agents"],
        )


def _as_values(v: Any) -> list[Any]:
    """A list (or range, or 1-D array) is the values to sweep; anything else is held fixed."""
    if isinstance(v, range | np.ndarray) and np.ndim(v) == 1:
        v = list(v.tolist() if isinstance(v, np.ndarray) else v)
    if isinstance(v, list):
        if not v:
            raise ValueError("a swept parameter needs at least one value; got []")
        return list(v)
    return [v]


def run_seed(root: int, run_id: int) -> int:
    """The integer seed of run ``run_id``: child ``run_id`` of ``SeedSequence(root)``.

    ``SeedSequence(root, spawn_key=(i,))`` is exactly ``SeedSequence(root).spawn(n)[i]``,
    so a run's seed needs no other run. 63 bits, so it fits a Parquet int64.
    """
    child = np.random.SeedSequence(root, spawn_key=(run_id,))
    return int(child.generate_state(1, np.uint64)[0] >> np.uint64(1))


# --------------------------------------------------------------------------- one run


def execute(model_cls: type, run: Run, max_steps: int | None = None) -> tuple[dict, Any]:
    """Run one run of a design; never raises. Returns ``(row, model)``.

    An exception inside the model is recorded in the row (``status="error"`` and the
    exception's message with the line that raised) instead of propagating; ``model`` is
    then whatever was built (or None). A metric whose name is taken by a model parameter
    or a bookkeeping column is stored as ``metric_<name>``.
    """
    row: dict[str, Any] = {
        "run_id": run.run_id,
        "replication": run.replication,
        "seed": run.seed,
        **{k: _cell(v) for k, v in run.params.items()},
    }
    start = time.perf_counter()
    model = None
    try:
        model = model_cls(**run.params, rng=run.seed)
        metrics = model.run(max_steps=max_steps)
        status, error = OK, None
    except Exception as exc:
        metrics, status = {}, ERROR
        error = f"{type(exc).__name__}: {exc}"
        last = traceback.extract_tb(exc.__traceback__)[-1:]
        if last:
            error += f" ({Path(last[0].filename).name}:{last[0].lineno})"
    row.update(
        status=status,
        error=error,
        wall_time=time.perf_counter() - start,
        model_steps=getattr(model, "steps", None),
    )
    taken = row.keys() | _parameter_names(model_cls)
    for k, v in metrics.items():
        row[f"metric_{k}" if k in taken else k] = _cell(v)
    return row, model


@functools.cache
def _parameter_names(model_cls: type) -> frozenset[str]:
    return frozenset(model_parameters(model_cls))


def _frames(model: Any, run_id: int) -> tuple[pd.DataFrame | None, pd.DataFrame | None]:
    dc = model.datacollector
    steps = agents = None
    if dc.model_reporters:
        df = dc.get_model_vars_dataframe().reset_index(drop=True)
        times = getattr(dc, "_collection_steps", None)  # model.time at each collect()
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


def run_chunk(model_cls: type, runs: Sequence[Run], max_steps: int | None, frames: bool):
    """Worker side: run a chunk; returns (rows, model frames or None, agent frames or None)."""
    rows, steps, agents = [], [], []
    for run in runs:
        row, model = execute(model_cls, run, max_steps)
        rows.append(row)
        if frames and getattr(model, "datacollector", None) is not None:
            s, a = _frames(model, run.run_id)
            steps += [s] if s is not None else []
            agents += [a] if a is not None else []
    return rows, _concat(steps), _concat(agents)


def _concat(frames: list[pd.DataFrame]) -> pd.DataFrame | None:
    return pd.concat(frames, ignore_index=True) if frames else None


def rerun(sweep: Sweep | str | Path, run_id: int) -> tuple[dict[str, Any], Any]:
    """Re-run one run of a sweep (or of the sweep stored in a folder) alone.

    Returns ``(row, model)``: the row as the sweep stores it (wall time aside) and the
    finished model, for inspection (its DataCollector included). The same run by hand is
    ``model_cls(**run.params, rng=run.seed).run(max_steps)`` with ``run = sweep.run(run_id)``.
    """
    if not isinstance(sweep, Sweep):
        sweep = Sweep.from_folder(sweep)
    return execute(sweep.model_cls, sweep.run(run_id), sweep.max_steps)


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


@contextlib.contextmanager
def open_executor(
    engine: str = "processes",
    *,
    workers: int | None = None,
    address: str | None = None,
    start_method: str | None = None,
) -> Iterator[tuple[cf.Executor, int]]:
    """An Executor for ``engine`` and its number of parallel slots; shut down on exit.

    ``processes`` starts its pool with ``start_method``: by default ``forkserver``
    (``spawn`` where there is none), not ``fork``, because the parent may hold threads
    (tqdm, dask, pyarrow); ``"fork"`` starts about a second faster. ``dask`` starts a
    LocalCluster of ``workers`` single-threaded worker processes, or joins the scheduler
    at ``address``.
    """
    check_choice("engine", engine, ENGINES)
    if address is not None and engine != "dask":
        raise ValueError(f"address is only used with engine 'dask'; got engine {engine!r}")
    if workers is not None:
        workers = check_int("workers", workers, low=1)
    if engine == "serial":
        yield SerialExecutor(), 1
    elif engine == "processes":
        n = workers or os.cpu_count() or 1
        methods = multiprocessing.get_all_start_methods()
        default = "forkserver" if "forkserver" in methods else "spawn"
        ctx = multiprocessing.get_context(
            check_choice("start_method", start_method or default, methods)
        )
        pool = cf.ProcessPoolExecutor(max_workers=n, mp_context=ctx)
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
        raise ValueError(
            "engine 'dask' needs dask.distributed: pip install 'personality-swarm[dask]'"
        ) from None
    if address is not None:
        try:
            client = Client(address, timeout="10s")
        except (OSError, TimeoutError) as exc:
            raise ValueError(f"cannot reach the dask scheduler at {address!r}: {exc}") from None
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


# --------------------------------------------------------------------------- the sweep


@dataclass
class SweepSummary:
    """What :func:`run_sweep` did. ``missing`` runs were lost to a broken worker or pool."""

    out: Path
    total: int
    already_done: int
    ran: int
    failed: int
    missing: int
    first_error: str | None = None
    lost_because: str | None = None

    @property
    def complete(self) -> bool:
        return self.missing == 0

    @property
    def ok(self) -> bool:
        return self.complete and self.failed == 0

    def line(self) -> str:
        text = (
            f"{self.ran} run(s) done, {self.already_done} already stored, "
            f"{self.total} in the sweep; {self.failed} failed"
        )
        if self.first_error:
            text += f" (first: {self.first_error})"
        if self.missing:
            text += (
                f"; {self.missing} not run ({self.lost_because}; re-run the same sweep to resume)"
            )
        return text


def run_sweep(
    sweep: Sweep,
    out: str | Path,
    *,
    engine: str | cf.Executor = "processes",
    workers: int | None = None,
    address: str | None = None,
    chunk_size: int | None = None,
    progress: bool = True,
    check_values: bool = True,
    start_method: str | None = None,
) -> SweepSummary:
    """Run ``sweep`` into the folder ``out``, skipping the runs already stored there.

    ``engine`` is ``"serial"``, ``"processes"`` (default; ``workers`` = cores), ``"dask"``
    (a LocalCluster, or the scheduler at ``address``), or any ``concurrent.futures``
    Executor. Runs go to workers in chunks of ``chunk_size`` runs (default: chunks of
    about ``CHUNK_SECONDS`` of work, sized from the runs done so far); each finished chunk is
    written before the next result is awaited, and at most two chunks per worker are in
    flight, so memory stays bounded and a kill loses at most those. ``check_values`` first
    builds the model once for each value of each parameter, so that a bad value is
    reported at once (ValueError) instead of in every run.

    A run that raises is stored with ``status="error"``; the sweep goes on. A chunk lost
    to a broken pool or dead worker is not stored and counted in ``missing``.
    """
    out = Path(out)
    if chunk_size is not None:
        chunk_size = check_int("chunk_size", chunk_size, low=1)
    model_cls = sweep.model_cls
    if engine != "serial" and "<locals>" in model_cls.__qualname__:
        raise ValueError(
            f"{model_cls.__qualname__} is defined inside a function; parallel engines need a "
            "model class importable by module path"
        )
    if not isinstance(engine, cf.Executor):
        check_choice("engine", engine, ENGINES)
        if address is not None and engine != "dask":
            raise ValueError(f"address is only used with engine 'dask'; got engine {engine!r}")
    if workers is not None:
        workers = check_int("workers", workers, low=1)
    if check_values:
        _check_values(sweep)
    with _folder_lock(out):
        _adopt_manifest(sweep, out)
        done = _prepare_folder(out)
        pending = [r for r in sweep.runs() if r.run_id not in done]
        already = sweep.n_runs - len(pending)
        summary = SweepSummary(out, sweep.n_runs, already, 0, 0, 0)

        from tqdm.auto import tqdm

        bar = tqdm(
            total=sweep.n_runs,
            initial=already,
            unit="run",
            desc=f"sweep {model_cls.__name__}",
            disable=not progress,
            dynamic_ncols=True,
        )
        if isinstance(engine, cf.Executor):
            ctx = contextlib.nullcontext((engine, workers or os.cpu_count() or 1))
        else:
            ctx = open_executor(engine, workers=workers, address=address, start_method=start_method)
        try:
            if pending:
                with ctx as (executor, slots):
                    _drive(executor, slots, sweep, pending, out, chunk_size, summary, bar)
        finally:
            bar.close()
        return summary


def _drive(executor, slots, sweep, pending, out, chunk_size, summary, bar) -> None:
    """Keep two chunks per slot in flight; store each as it finishes; fill ``summary``."""
    model_cls = sweep.model_cls
    frames = sweep.collect_steps or sweep.collect_agents
    chunks = _Chunker(pending, chunk_size, slots)
    in_flight: dict[cf.Future, list[Run]] = {}
    first_failed: tuple[float, str | None] = (math.inf, None)
    broken = False

    def submit_next() -> bool:
        chunk = chunks.next()
        if chunk is not None:
            in_flight[executor.submit(run_chunk, model_cls, chunk, sweep.max_steps, frames)] = chunk
        return chunk is not None

    while len(in_flight) < 2 * slots and submit_next():
        pass
    while in_flight:
        finished, _ = cf.wait(in_flight, return_when=cf.FIRST_COMPLETED)
        for fut in finished:
            chunk = in_flight.pop(fut)
            try:
                rows, steps, agents = fut.result()
            except Exception as exc:  # a worker or the pool died: these runs are not stored
                summary.missing += len(chunk)
                summary.lost_because = summary.lost_because or f"{type(exc).__name__}: {exc}"
                broken = broken or isinstance(exc, cf.process.BrokenProcessPool)
                continue
            _write_chunk(out, chunk, rows, steps, agents, sweep)
            chunks.observe(rows)
            failed = [r for r in rows if r["status"] != OK]
            summary.ran += len(rows)
            summary.failed += len(failed)
            if failed and failed[0]["run_id"] < first_failed[0]:
                first_failed = (failed[0]["run_id"], failed[0]["error"])
            bar.update(len(rows))
            if summary.failed:
                bar.set_postfix(failed=summary.failed, refresh=False)
            if not broken:
                submit_next()
    if broken:  # a broken pool takes no more work
        summary.missing += chunks.left
    if first_failed[1] is not None:
        summary.first_error = f"run {first_failed[0]}: {first_failed[1]}"


def sweep(
    model: type | str,
    params: Mapping[str, Any],
    out: str | Path,
    *,
    replications: int = 1,
    seed: int | None = None,
    max_steps: int | None = None,
    collect_steps: bool = False,
    **run_options: Any,
) -> pd.DataFrame:
    """One call: define a sweep, run it into ``out`` (resuming) and return its rows."""
    s = Sweep(model, params, replications, seed, max_steps, collect_steps)
    run_sweep(s, out, **run_options)
    return read_results(out)


class _Chunker:
    """Cuts the pending runs into chunks: of ``size`` runs, or (``size`` None) of about
    ``CHUNK_SECONDS`` of work each, judged from the runs done so far (the first chunks
    hold one run), and never so large near the end that a worker would sit idle."""

    def __init__(self, runs: list[Run], size: int | None, slots: int):
        self.runs, self.size, self.slots = runs, size, slots
        self.pos, self.seconds, self.done = 0, 0.0, 0

    @property
    def left(self) -> int:
        return len(self.runs) - self.pos

    def observe(self, rows: list[dict]) -> None:
        self.seconds += sum(r["wall_time"] for r in rows)
        self.done += len(rows)

    def next(self) -> list[Run] | None:
        if not self.left:
            return None
        size = self.size
        if size is None:
            per_run = max(self.seconds / self.done, 1e-6) if self.done else math.inf
            fair = math.ceil(self.left / (2 * self.slots))
            size = max(1, min(int(CHUNK_SECONDS / per_run), MAX_CHUNK, fair))
        chunk = self.runs[self.pos : self.pos + size]
        self.pos += len(chunk)
        return chunk


def _check_values(sweep: Sweep, tries: int = 20) -> None:
    """Build the model for each value of each parameter; raise if a value never builds.

    A value counts as bad when the constructor raises ValueError or TypeError at every
    one of the first ``tries`` design points holding it (so a value that is only invalid
    with some other parameter's value, such as n_courageous > n_robots, passes and those
    runs record the error).
    """
    cls = sweep.model_cls
    built: set[str] = set()
    for name, values in sweep.params.items():
        others = {k: v for k, v in sweep.params.items() if k != name}
        for value in values:
            first: Exception | None = None
            for combo in itertools.islice(itertools.product(*others.values()), tries):
                params = {**dict(zip(others, combo, strict=True)), name: value}
                key = repr(sorted(params.items()))
                if key not in built:
                    try:
                        cls(**params, rng=0)
                    except (ValueError, TypeError) as exc:
                        first = first or exc
                        continue
                    except Exception:
                        pass  # not a bad value as such: the run will record it
                    built.add(key)
                first = None
                break
            if first is not None:
                raise ValueError(f"{name}={value!r}: {first}")


# --------------------------------------------------------------------------- storage


@contextlib.contextmanager
def _folder_lock(out: Path) -> Iterator[None]:
    """Hold ``out/.lock`` while a sweep writes there (released by the OS if killed)."""
    out.mkdir(parents=True, exist_ok=True)
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock
        yield
        return
    with open(out / ".lock", "w") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ValueError(f"another sweep is writing to {str(out)!r}") from None
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _prepare_folder(out: Path) -> set[int]:
    """Create the folder, drop half-written files, return the run ids already stored."""
    import pyarrow.parquet as pq

    for sub in ("runs", "steps", "agents"):
        (out / sub).mkdir(parents=True, exist_ok=True)
        for tmp in (out / sub).glob(".tmp-*"):
            tmp.unlink(missing_ok=True)
    done: set[int] = set()
    stored = set()
    for path in sorted((out / "runs").glob("chunk-*.parquet")):
        try:
            ids = pq.read_table(path, columns=["run_id"]).column("run_id").to_pylist()
        except Exception:  # unreadable: not finished; keep it aside for inspection
            path.rename(path.with_suffix(".corrupt"))
            continue
        done.update(ids)
        stored.add(path.name)
    for sub in ("steps", "agents"):  # frames of a chunk whose runs file never landed
        for path in (out / sub).glob("chunk-*.parquet"):
            if path.name not in stored:
                path.unlink()
    return done


def _write_chunk(out: Path, chunk: list[Run], rows, steps, agents, sweep: Sweep) -> None:
    name = f"chunk-{chunk[0].run_id:08d}-{chunk[-1].run_id:08d}.parquet"
    if sweep.collect_steps and steps is not None:
        _write_atomic(steps, out / "steps" / name)
    if sweep.collect_agents and agents is not None:
        _write_atomic(agents, out / "agents" / name)
    _write_atomic(pd.DataFrame(rows), out / "runs" / name)  # last: marks the chunk done


def _write_atomic(df: pd.DataFrame, path: Path) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    tmp = path.with_name(f".tmp-{os.getpid()}-{path.name}")
    pq.write_table(pa.Table.from_pandas(df, preserve_index=False), tmp)
    os.replace(tmp, path)


def _adopt_manifest(sweep: Sweep, out: Path) -> None:
    """Write ``sweep.json``, or check the one there describes this sweep.

    A sweep with more replications than the stored one extends it; anything else that
    differs is an error (a different sweep wants a different folder).
    """
    new = sweep.manifest()
    old = _read_manifest(out)
    if old is not None:
        diff = [k for k in new if k not in _EXTENSIBLE and new[k] != old.get(k)]
        if diff:
            shown = ", ".join(f"{k}: {old.get(k)!r} stored, {new[k]!r} asked" for k in diff)
            raise ValueError(f"{str(out)!r} holds a different sweep ({shown}); use a new folder")
        if new["replications"] < old["replications"]:
            raise ValueError(
                f"{str(out)!r} holds {old['replications']} replications; asked for "
                f"{new['replications']} (a sweep can be extended, not shrunk)"
            )
    out.mkdir(parents=True, exist_ok=True)
    tmp = out / f".tmp-{os.getpid()}-{MANIFEST}"
    tmp.write_text(json.dumps(new, indent=2) + "\n")
    os.replace(tmp, out / MANIFEST)


def _read_manifest(out: Path) -> dict[str, Any] | None:
    path = out / MANIFEST
    return json.loads(path.read_text()) if path.exists() else None


def resume_seed(out: str | Path) -> int | None:
    """The root seed stored in ``out``, if a sweep was started there."""
    m = _read_manifest(Path(out))
    return None if m is None else m["seed"]


def read_results(out: str | Path) -> pd.DataFrame:
    """The tidy table of a sweep folder: one row per stored run, sorted by run id."""
    return _read_dir(Path(out) / "runs", ["run_id"])


def read_steps(out: str | Path) -> pd.DataFrame:
    """The DataCollector model frames of a sweep folder (``collect_steps=True``): one row
    per run and ``collect()`` call, numbered by ``collection``, with the model ``time`` of
    that call (equal to the step count for step-driven models)."""
    return _read_dir(Path(out) / "steps", ["run_id", "collection"])


def read_agents(out: str | Path) -> pd.DataFrame:
    """The per-step agent frames of a sweep folder (``collect_agents=True``)."""
    return _read_dir(Path(out) / "agents", ["run_id"])


def _read_dir(folder: Path, order: list[str]) -> pd.DataFrame:
    files = sorted(folder.glob("chunk-*.parquet"))
    if not files:
        return pd.DataFrame()
    df = pd.concat([pd.read_parquet(f) for f in files], ignore_index=True)
    return df.sort_values(order, kind="stable", ignore_index=True)


# --------------------------------------------------------------------------- helpers


def _cell(v: Any) -> Any:
    """A value as a Parquet cell: numpy scalars unboxed, containers as their repr."""
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, list | tuple | dict | set | np.ndarray):
        return repr(v.tolist() if isinstance(v, np.ndarray) else v)
    return v


def _flatten(df: pd.DataFrame) -> pd.DataFrame:
    return df.map(lambda v: repr(v) if isinstance(v, list | tuple | dict) else v)


def _jsonable(params: Mapping[str, list[Any]]) -> dict[str, Any]:
    return json.loads(json.dumps(params, default=repr))


def _import_object(ref: str) -> Any:
    """``"package.module:Name"`` -> the object (ValueError naming ``ref`` if it fails)."""
    module, _, qualname = ref.partition(":")
    try:
        obj = import_module(module)
        for part in qualname.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError) as exc:
        raise ValueError(f"cannot import the model {ref!r}: {exc}") from None
    return obj
