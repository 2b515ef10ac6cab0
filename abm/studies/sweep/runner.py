"""Running a sweep into a results folder: chunks of runs to an executor, each finished chunk
stored before the next result is awaited, stored runs skipped, stored failures reported."""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import itertools
import math
import os
from collections.abc import Mapping, Sequence
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from abm.core.errors import UsageError, model_cause, refused
from abm.core.model import build_model
from abm.core.validation import check_bool, check_choice, check_int
from abm.studies.sweep.codec import LAYOUT
from abm.studies.sweep.design import Design, Sweep
from abm.studies.sweep.executors import (
    ENGINES,
    OK,
    SerialExecutor,
    execute,
    open_executor,
    run_chunk,
)
from abm.studies.sweep.reading import read_results
from abm.studies.sweep.storage import (
    check_manifest,
    folder_layout,
    folder_lock,
    folder_path,
    pack_chunk,
    scan,
    write_files,
    write_manifest,
)

#: Default chunking: about this many seconds of runs per task (few files, little lost to a
#: kill), at most MAX_CHUNK runs.
CHUNK_SECONDS = 2.0
MAX_CHUNK = 1000
#: With one slot, a rest of at most this much work is one chunk (see _Chunker).
SMALL_REST_SECONDS = CHUNK_SECONDS / 4

GUARD_HINT = (
    'if this is a script, start the sweep under `if __name__ == "__main__":` '
    "(worker processes import the script that started them)"
)


@dataclass
class SweepSummary:
    """What :func:`run_sweep` did and what the folder holds.

    ``failed`` counts runs of this call that raised; ``stored_failed`` failed runs found
    stored (run again with ``retry_failed=True``); ``missing`` runs not stored, because
    ``lost_because`` (a broken worker or pool, a full disk, ...); ``resumable`` whether
    running the same sweep again can store them; ``set_aside`` damaged files renamed
    ``*.corrupt`` (their runs ran again).
    """

    out: Path
    total: int
    already_done: int
    ran: int
    failed: int
    missing: int
    first_error: str | None = None
    lost_because: str | None = None
    stored_failed: int = 0
    retried: int = 0
    set_aside: list[Path] = field(default_factory=list)
    resumable: bool = True

    def lose(self, n_runs: int, because: str, resumable: bool = True) -> None:
        """Count ``n_runs`` runs as not stored; the first cause is the one reported."""
        self.missing += n_runs
        if self.lost_because is None:
            self.lost_because, self.resumable = because, resumable

    @property
    def complete(self) -> bool:
        return self.missing == 0

    @property
    def ok(self) -> bool:
        return self.complete and self.failed == 0 and self.stored_failed == 0

    def line(self) -> str:
        text = (
            f"{self.ran} run(s) done, {self.already_done} already stored, "
            f"{self.total} in the sweep; {self.failed} failed"
        )
        if self.stored_failed:
            text += f", {self.stored_failed} stored as failed (--retry-failed runs them again)"
        if self.retried:
            text += f"; {self.retried} failed run(s) retried"
        if self.first_error:
            text += f" (first: {self.first_error})"
        if self.set_aside:
            text += f"; {len(self.set_aside)} damaged file(s) set aside as *.corrupt, re-run"
        if self.missing:
            then = (
                "re-run the same sweep to resume"
                if self.resumable
                else "not a lost worker: re-running the same sweep repeats it until the "
                "cause is fixed"
            )
            text += f"; {self.missing} not run ({self.lost_because}; {then})"
        return text


class IncompleteSweep(RuntimeError):
    """Some runs could not be run or stored (a worker or the pool died, the disk is full);
    what did run is stored."""

    def __init__(self, summary: SweepSummary, hint: str | None = None):
        self.summary = summary
        text = summary.line()
        super().__init__(f"{text}; {hint}" if hint else text)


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
    retry_failed: bool = False,
    run_ids: Sequence[int] | None = None,
) -> SweepSummary:
    """Run ``sweep`` into the folder ``out``, skipping the runs already stored there.

    ``run_ids`` runs only those runs of the design (default: all of them); the summary then
    counts only those (adaptive designs, e.g. :func:`abm.studies.explore.run_explore`'s racing).

    ``engine`` is ``"serial"``, ``"processes"`` (default; ``workers`` = cores), ``"dask"``
    (a LocalCluster, or the scheduler at ``address``), or any ``concurrent.futures``
    Executor. Runs go to workers in chunks of ``chunk_size`` runs (default: chunks of
    about ``CHUNK_SECONDS`` of work, sized from the runs done so far); each finished chunk is
    written before the next result is awaited, and at most two chunks per worker are in
    flight, so memory stays bounded and a kill loses at most those. ``check_values`` first
    builds the model once for each value of each parameter, so that a bad value is
    reported at once (ValueError) instead of in every run.

    The folder must hold this sweep (or nothing): its identity, every stored file's bytes
    and every stored row's parameters are checked first (see docs/results-folder.md).
    A run that raises is stored with ``status="error"``; the sweep goes on, and every
    later call reports it (``stored_failed``) until ``retry_failed=True`` runs it again.
    If runs could not execute at all (a broken pool, a dead worker) or could not be
    written (a full disk: the sweep stops there) this raises :class:`IncompleteSweep`
    after storing everything that did run.
    """
    out = folder_path(out)
    if not isinstance(sweep, Sweep):
        raise TypeError(f"sweep must be a Sweep; got {type(sweep).__name__}")
    if chunk_size is not None:
        chunk_size = check_int("chunk_size", chunk_size, low=1, high=1_000_000)
    retry_failed = check_bool("retry_failed", retry_failed)
    model_cls = sweep.model_cls
    if engine != "serial" and "<locals>" in model_cls.__qualname__:
        raise UsageError(
            f"{model_cls.__qualname__} is defined inside a function; parallel engines need a "
            "model class importable by module path"
        )
    if not isinstance(engine, cf.Executor):
        check_choice("engine", engine, ENGINES)
        if address is not None and engine != "dask":
            raise UsageError(f"address is only used with engine 'dask'; got engine {engine!r}")
    if workers is not None:
        workers = check_int("workers", workers, low=1, high=1024)
    if check_values:
        _check_values(sweep)
    with folder_lock(out):
        manifest = check_manifest(sweep, out)
        digest, layout = manifest["digest"], folder_layout(manifest)
        stored = scan(out, sweep, retry_failed, digest, layout)
        wanted = range(sweep.n_runs) if run_ids is None else _wanted(run_ids, sweep.n_runs)
        pending = [i for i in wanted if i not in stored.done]
        asked = set(wanted)
        failed_ids = [i for i in stored.failed if i in asked]
        summary = SweepSummary(
            out,
            len(wanted),
            len(wanted) - len(pending),
            0,
            0,
            0,
            stored_failed=len(failed_ids),
            retried=stored.retried,
            set_aside=stored.set_aside,
        )
        if failed_ids:
            rid = min(failed_ids)
            summary.first_error = f"run {rid}: {stored.failed[rid]}"
        try:
            write_manifest(out, manifest)
        except OSError as exc:
            summary.lose(len(pending), cannot_write(out, exc))
            raise IncompleteSweep(summary) from None

        from tqdm.auto import tqdm

        bar = tqdm(
            total=summary.total,
            initial=summary.already_done,
            unit="run",
            desc=f"sweep {model_cls.__name__}",
            disable=not progress,
            dynamic_ncols=True,
        )
        if isinstance(engine, cf.Executor):
            ctx = contextlib.nullcontext((engine, workers or os.cpu_count() or 1))
        else:
            ctx = open_executor(
                engine,
                workers=workers,
                address=address,
                start_method=start_method,
                model_ref=sweep.model_ref,
            )
        try:
            if pending:
                with ctx as (executor, slots):
                    where = (out, digest, layout)
                    _drive(executor, slots, sweep, pending, where, chunk_size, summary, bar)
        finally:
            bar.close()
    if summary.missing:
        broken = summary.ran == 0 and "BrokenProcessPool" in (summary.lost_because or "")
        raise IncompleteSweep(summary, GUARD_HINT if broken else None)
    return summary


def _wanted(run_ids: Sequence[int], n_runs: int) -> list[int]:
    """``run_ids`` checked (each a run of the design), sorted, without repeats."""
    return sorted({check_int("run_ids[]", i, low=0, high=n_runs - 1) for i in run_ids})


@dataclass(frozen=True)
class ChunkTask:
    """What a worker needs to run and pack chunks of a sweep: its model, its options and
    no more of its design than the points of those chunks (:meth:`Design.only`)."""

    model_cls: type
    design: Design
    max_steps: int | None
    collect_steps: bool
    collect_agents: bool
    digest: str
    layout: int = LAYOUT

    @classmethod
    def of(cls, sweep: Sweep, run_ids: list[int], digest: str, layout: int = LAYOUT) -> ChunkTask:
        return cls(
            sweep.model_cls,
            sweep.design.only(run_ids),
            sweep.max_steps,
            sweep.collect_steps,
            sweep.collect_agents,
            digest,
            layout,
        )


def run_and_pack(task: ChunkTask, run_ids: list[int]):
    """Worker side: run ``run_ids`` of ``task`` and pack them as chunk files.

    The runs (seeds included) are made here and the Parquet bytes encoded and hashed
    here, so the parent only writes bytes: with ~1 ms runs its share of the work stays
    small. Returns ``(files, n_rows, failed [(run_id, error)], seconds of runs)``.
    """
    runs = [task.design.run(i) for i in run_ids]
    frames = task.collect_steps or task.collect_agents
    rows, steps, agents = run_chunk(task.model_cls, runs, task.max_steps, frames, task.layout)
    steps = steps if task.collect_steps else None
    agents = agents if task.collect_agents else None
    first, last = run_ids[0], run_ids[-1]
    files = pack_chunk(first, last, rows, steps, agents, task.digest, task.layout)
    failed = [(r["run_id"], r["error"]) for r in rows if r["status"] != OK]
    return files, len(rows), failed, sum(r["wall_time"] for r in rows)


def _drive(executor, slots, sweep, pending, where, chunk_size, summary, bar) -> None:
    """Keep two chunks per slot in flight (one on the serial engine, which runs a chunk as
    it is handed out: a second one would be cut before the first is timed); store each as
    it finishes; fill ``summary``.
    A chunk that cannot be written (a full disk) stops the sweep: the rest is not run.
    ``where``: the folder, its digest and its layout."""
    out, digest, layout = where
    chunks = _Chunker(pending, chunk_size, slots)
    in_flight: dict[cf.Future, list[int]] = {}
    first_failed: tuple[float, str | None] = (math.inf, None)
    broken = False

    def submit_next() -> bool:
        nonlocal broken
        chunk = chunks.next()
        if chunk is None:
            return False
        try:
            task = ChunkTask.of(sweep, chunk, digest, layout)
            in_flight[executor.submit(run_and_pack, task, chunk)] = chunk
        except BrokenProcessPool as exc:  # it broke while work was handed out
            summary.lose(len(chunk), f"{type(exc).__name__}: {exc}")
            broken = True
            return False
        return True

    try:
        ahead = 1 if isinstance(executor, SerialExecutor) else 2 * slots
        while len(in_flight) < ahead and submit_next():
            pass
        while in_flight:
            finished, _ = cf.wait(in_flight, return_when=cf.FIRST_COMPLETED)
            for fut in finished:
                chunk = in_flight.pop(fut)
                try:
                    files, n_rows, failed, seconds = fut.result()
                except Exception as exc:  # these runs are not stored
                    summary.lose(len(chunk), f"{type(exc).__name__}: {exc}", _lost_worker(exc))
                    broken = broken or isinstance(exc, BrokenProcessPool)
                    continue
                try:
                    write_files(out, files, digest)
                except OSError as exc:  # a full disk: stop, keep what is stored
                    rest = len(chunk) + sum(map(len, in_flight.values())) + chunks.left
                    summary.lose(rest, cannot_write(out, exc))
                    for other in in_flight:
                        other.cancel()
                    return
                chunks.observe(n_rows, seconds)
                summary.ran += n_rows
                summary.failed += len(failed)
                if failed and failed[0][0] < first_failed[0]:
                    first_failed = failed[0]
                bar.update(n_rows)
                if summary.failed:
                    bar.set_postfix(failed=summary.failed, refresh=False)
                if not broken:
                    submit_next()
        if broken:  # a broken pool takes no more work
            summary.missing += chunks.left
    finally:
        if first_failed[1] is not None and summary.first_error is None:
            summary.first_error = f"run {first_failed[0]}: {first_failed[1]}"


def cannot_write(out: Path, exc: OSError) -> str:
    """Why runs are not stored when writing to ``out`` fails (one line)."""
    return f"cannot write to {str(out)!r}: {exc.strerror or exc}"


def _lost_worker(exc: BaseException) -> bool:
    """Whether a task failed because its worker or the pool went away (running it again
    can succeed), rather than because of what it ran."""
    if isinstance(exc, BrokenProcessPool | cf.CancelledError | OSError):
        return True
    return type(exc).__name__ in ("KilledWorker", "CommClosedError", "FutureCancelledError")


class _Chunker:
    """Cuts the pending runs into chunks: of ``size`` runs, or (``size`` None) of about
    ``CHUNK_SECONDS`` of work each, judged from the runs done so far (the first chunks
    hold one run), and never so large near the end that a worker would sit idle. With one
    slot no worker can, but halving keeps a big sweep's chunks, and the memory they hold
    while packed, small; a rest of at most ``SMALL_REST_SECONDS`` of work is one chunk (a
    sweep of 12 quick missions: 6 -> 2 Parquet chunks, each packed and read back)."""

    def __init__(self, runs: list[int], size: int | None, slots: int):
        self.runs, self.size, self.slots = runs, size, slots
        self.pos, self.seconds, self.done = 0, 0.0, 0

    @property
    def left(self) -> int:
        return len(self.runs) - self.pos

    def observe(self, n_runs: int, seconds: float) -> None:
        self.seconds += seconds
        self.done += n_runs

    def next(self) -> list[int] | None:
        if not self.left:
            return None
        size = self.size
        if size is None:
            per_run = max(self.seconds / self.done, 1e-6) if self.done else math.inf
            fair = math.ceil(self.left / (2 * self.slots))
            if self.slots == 1 and self.left * per_run <= SMALL_REST_SECONDS:
                fair = self.left  # one more chunk would cost more than halving buys
            size = max(1, min(int(CHUNK_SECONDS / per_run), MAX_CHUNK, fair))
        chunk = self.runs[self.pos : self.pos + size]
        self.pos += len(chunk)
        return chunk


def _check_values(sweep: Sweep, tries: int = 20, most: int = 50) -> None:
    """Build the model for each value of each parameter; raise if a value never builds.

    Of a parameter with more than ``most`` values, the first and last ``most // 2`` are
    built (so the check costs little next to a sweep of quick runs; a bad value in the
    middle is recorded by its runs instead).

    A value counts as bad when the constructor raises ValueError or TypeError at every
    one of the first ``tries`` design points holding it (so a value that is only invalid
    with some other parameter's value, such as n_courageous > n_robots, passes and those
    runs record the error). For a design of explicit points, each of the first
    ``tries`` points is built: a point that does not build is refused.
    """
    cls = sweep.model_cls
    if sweep.points is not None:
        for i in range(min(sweep.n_points, tries)):
            try:
                build_model(cls, sweep.point(i), 0)
            except Exception as exc:
                if refused(exc):
                    raise UsageError(f"points[{i}]: {model_cause(exc)}") from None
                # else not a bad value as such: the run will record it
        return
    built: set[str] = set()
    for name, values in sweep.params.items():
        others = {k: v for k, v in sweep.params.items() if k != name}
        if len(values) > most:
            values = values[: most // 2] + values[-(most // 2) :]
        for value in values:
            first: Exception | None = None
            for combo in itertools.islice(itertools.product(*others.values()), tries):
                params = {**dict(zip(others, combo, strict=True)), name: value}
                key = repr(sorted(params.items()))
                if key not in built:
                    try:
                        build_model(cls, params, 0)
                    except Exception as exc:
                        if refused(exc):
                            first = first or model_cause(exc)
                            continue
                        # else not a bad value as such: the run will record it
                    built.add(key)
                first = None
                break
            if first is not None:
                raise UsageError(f"{name}={value!r:.60}: {first}")


def sweep(
    model: type | str,
    params: Mapping[str, Any],
    out: str | Path,
    *,
    replications: int = 1,
    seed: int | None = None,
    max_steps: int | None = None,
    collect_steps: bool = False,
    collect_agents: bool = False,
    points: list[Mapping[str, Any]] | None = None,
    seed_per: str = "run",
    **run_options: Any,
) -> pd.DataFrame:
    """One call: define a sweep, run it into ``out`` (resuming) and return its rows."""
    s = Sweep(
        model,
        params,
        replications,
        seed,
        max_steps,
        collect_steps,
        collect_agents,
        points=points,
        seed_per=seed_per,
    )
    run_sweep(s, out, **run_options)
    return read_results(out)


def rerun(
    sweep: Sweep | str | Path, run_id: int, model: type | str | None = None
) -> tuple[dict[str, Any], Any]:
    """Re-run one run of a sweep (or of the sweep stored in a folder) alone.

    Returns ``(row, model)``: the row as the sweep stores it (wall time aside) and the
    finished model, for inspection (its DataCollector included). The same run by hand is
    ``run_model(build_model(model_cls, run.params, run.seed), max_steps)`` (``abm.core.model``)
    with ``run = sweep.run(run_id)``. A folder names no code: the model of a folder's
    sweep is its installed scenario, or ``model`` (the class the sweep ran) for a
    ``module:Class`` sweep.
    """
    if not isinstance(sweep, Sweep):
        sweep = Sweep.from_folder(sweep, model=model)
    elif model is not None:
        raise UsageError("model is only used with a folder; a Sweep names its own model")
    return execute(sweep.model_cls, sweep.run(run_id), sweep.max_steps)
