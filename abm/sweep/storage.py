"""Storage and integrity of a results folder (see docs/results-folder.md).

Layout::

    sweep.json                          the sweep's identity, its digest, replications
    runs/chunk-A-B-<sha256>.parquet     one tidy row per run, runs A..B of one chunk
    steps/chunk-A-B-<sha256>.parquet    optional: DataCollector model rows of those runs
    agents/chunk-A-B-<sha256>.parquet   optional: DataCollector agent rows of those runs

Every chunk file is written to a temporary name, flushed to disk, named after the SHA-256
of its bytes and renamed into place; its Parquet metadata holds the sweep's digest. The
``runs`` file of a chunk is written last and names its frame files: it marks the chunk
as done. On resume every file is checked whole (its bytes against its name, its digest
against the folder's, each row's run id, seed and parameters against the design); a
damaged chunk is set aside (renamed ``*.corrupt``) and its runs run again.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from abm.sweep.design import FORMAT, Sweep
from abm.sweep.executors import OK, cell
from abm.sweep.identity import differences

MANIFEST = "sweep.json"
FRAMES = ("steps", "agents")
SUBFOLDERS = ("runs", *FRAMES)
META_KEY = b"abm.sweep"
_NAME = re.compile(r"^chunk-(\d{8,})-(\d{8,})-([0-9a-f]{64})\.parquet$")
_HASH_BLOCK = 1 << 20


class SweepFolderError(ValueError):
    """A results folder that cannot be used as asked (one line naming the path)."""


# --------------------------------------------------------------------------- the folder


def ensure_folder(out: Path) -> None:
    """Create ``out`` (and its subfolders) or raise one line naming the problem."""
    if out.exists() and not out.is_dir():
        raise SweepFolderError(f"out {str(out)!r} is a file, not a folder")
    try:
        for sub in SUBFOLDERS:
            (out / sub).mkdir(parents=True, exist_ok=True)
        probe = out / f".tmp-{os.getpid()}-probe"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise SweepFolderError(f"out {str(out)!r} cannot be written: {exc.strerror}") from None


@contextlib.contextmanager
def folder_lock(out: Path) -> Iterator[None]:
    """Hold ``out/.lock`` while a sweep writes there (released by the OS if killed)."""
    out = Path(out)
    ensure_folder(out)
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock
        yield
        return
    with open(out / ".lock", "w") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise SweepFolderError(f"another sweep is writing to {str(out)!r}") from None
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def read_manifest(out: str | Path, required: bool = False) -> dict[str, Any] | None:
    """The folder's ``sweep.json`` (None if absent and not ``required``)."""
    out = Path(out)
    path = out / MANIFEST
    if not out.exists():
        if required:
            raise SweepFolderError(f"{str(out)!r} does not exist")
        return None
    if not path.exists():
        if required:
            raise SweepFolderError(f"{str(out)!r} holds no sweep ({MANIFEST} not found)")
        return None
    try:
        m = json.loads(path.read_text())
        if not isinstance(m, dict):
            raise ValueError("not a JSON object")
        fmt = m.get("format")
        if fmt == 1:
            return m
        if fmt != FORMAT:
            raise ValueError(f"unknown format {fmt!r}")
        for key in ("digest", "identity", "replications"):
            if key not in m:
                raise ValueError(f"no {key!r} entry")
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise SweepFolderError(f"{str(path)!r} is unreadable or damaged: {exc}") from None
    return m


def _chunk_files(out: Path) -> list[Path]:
    return [p for sub in SUBFOLDERS if (out / sub).is_dir() for p in (out / sub).iterdir()]


def check_manifest(sweep: Sweep, out: Path) -> dict[str, Any]:
    """The manifest to write for ``sweep``, after refusing a folder that does not prove it
    holds this sweep.

    A sweep with more replications than the stored one extends it; anything else that
    differs is an error naming the difference (a different sweep wants a new folder).
    """
    new = sweep.manifest()
    old = read_manifest(out)
    if old is None:
        data = [p for p in _chunk_files(out) if not p.name.startswith(".tmp-")]
        if data:
            raise SweepFolderError(
                f"{str(out)!r} holds {len(data)} result file(s) but no {MANIFEST}: nothing "
                "proves they belong to this sweep; use a new folder"
            )
    elif old["format"] != FORMAT:
        raise SweepFolderError(
            f"{str(out)!r} was written in format {old['format']} (before sweep identities); "
            "it can be read, not resumed: use a new folder"
        )
    elif old["digest"] != new["digest"]:
        diff = differences(old["identity"], new["identity"]) or ["digest"]
        shown = "; ".join(diff[:3]) + ("; ..." if len(diff) > 3 else "")
        raise SweepFolderError(f"{str(out)!r} holds a different sweep ({shown}); use a new folder")
    elif new["replications"] < old["replications"]:
        raise SweepFolderError(
            f"{str(out)!r} holds {old['replications']} replications; asked for "
            f"{new['replications']} (a sweep can be extended, not shrunk)"
        )
    if old is not None and old.get("scenario") and not new["scenario"]:
        new["scenario"] = old["scenario"]
    return new


def write_manifest(out: Path, manifest: dict[str, Any]) -> None:
    _write_bytes(out / MANIFEST, (json.dumps(manifest, indent=1) + "\n").encode())


# --------------------------------------------------------------------------- writing


def _write_bytes(path: Path, data: bytes, sync_dir: bool = True) -> None:
    """Write to a temporary name, flush to disk, rename into place."""
    tmp = path.with_name(f".tmp-{os.getpid()}-{path.name[:40]}")
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    if sync_dir:
        _sync_dir(path.parent)


def _sync_dir(folder: Path) -> None:
    with contextlib.suppress(OSError, AttributeError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def encode_table(df: pd.DataFrame, meta: dict[str, Any]) -> bytes:
    """``df`` as the bytes of a Parquet file whose metadata holds ``meta``."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pandas(df, preserve_index=False)
    schema_meta = dict(table.schema.metadata or {})
    schema_meta[META_KEY] = json.dumps(meta, sort_keys=True).encode()
    sink = pa.BufferOutputStream()
    pq.write_table(table.replace_schema_metadata(schema_meta), sink)
    return sink.getvalue().to_pybytes()


def pack_chunk(
    first: int, last: int, rows, steps, agents, sweep: Sweep, digest: str | None = None
) -> list[tuple[str, str, bytes]]:
    """A chunk as files ``(subfolder, name, bytes)``, its runs file last; each named
    ``chunk-A-B-<sha256 of its bytes>.parquet``. Runs in the worker: the parent only
    writes bytes."""
    meta: dict[str, Any] = {"digest": digest or sweep.digest, "format": FORMAT}
    files: list[tuple[str, str, bytes]] = []
    frames: dict[str, str | None] = {}
    for sub, df, wanted in (
        ("steps", steps, sweep.collect_steps),
        ("agents", agents, sweep.collect_agents),
    ):
        frames[sub] = None
        if wanted and df is not None:
            files.append(_named(sub, first, last, encode_table(df, meta)))
            frames[sub] = files[-1][1]
    files.append(
        _named("runs", first, last, encode_table(pd.DataFrame(rows), meta | {"frames": frames}))
    )
    return files


def _named(sub: str, first: int, last: int, data: bytes) -> tuple[str, str, bytes]:
    return sub, f"chunk-{first:08d}-{last:08d}-{hashlib.sha256(data).hexdigest()}.parquet", data


def write_files(out: Path, files: list[tuple[str, str, bytes]]) -> None:
    """Write packed chunk files durably, in order (the runs file, last, marks it done)."""
    for sub, name, data in files:
        _write_bytes(out / sub / name, data, sync_dir=False)
    for sub in {sub for sub, _, _ in files}:
        _sync_dir(out / sub)


def write_chunk(out: Path, first: int, last: int, rows, steps, agents, sweep: Sweep) -> None:
    """Store one chunk: its frames, then its runs file (which names them) last."""
    write_files(out, pack_chunk(first, last, rows, steps, agents, sweep))


def file_hash(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while block := fh.read(_HASH_BLOCK):
            h.update(block)
    return h.hexdigest()


# --------------------------------------------------------------------------- checking


class Damaged(Exception):
    """A chunk file whose bytes are not what was written."""


def check_file(path: Path, digest: str | None) -> tuple[Any, dict[str, Any]]:
    """Read ``path`` whole after checking its bytes; returns (pyarrow table, metadata).

    Raises :class:`Damaged` for damaged bytes and :class:`SweepFolderError` for a sound
    file of another sweep.
    """
    import pyarrow.parquet as pq

    m = _NAME.match(path.name)
    if m is None:
        raise Damaged("its name is not chunk-A-B-<sha256>.parquet")
    if file_hash(path) != m.group(3):
        raise Damaged("its bytes differ from those written (SHA-256 mismatch)")
    try:
        table = pq.read_table(path)
        meta = json.loads(table.schema.metadata[META_KEY])
    except Exception as exc:
        raise Damaged(f"unreadable: {type(exc).__name__}: {exc}") from None
    if digest is not None and meta.get("digest") != digest:
        raise SweepFolderError(
            f"{str(path)!r} belongs to another sweep (digest {str(meta.get('digest'))[:12]}, "
            f"the folder's {digest[:12]}); use a new folder"
        )
    return table, meta


def chunk_range(path: Path) -> tuple[int, int]:
    m = _NAME.match(path.name)
    return (int(m.group(1)), int(m.group(2))) if m else (-1, -1)


@dataclass
class Stored:
    """What a folder holds for a sweep, after checking: done run ids and stored failures."""

    done: set[int] = field(default_factory=set)
    failed: dict[int, str] = field(default_factory=dict)
    set_aside: list[Path] = field(default_factory=list)
    retried: int = 0


def scan(out: Path, sweep: Sweep, retry_failed: bool = False) -> Stored:
    """Check every stored chunk against ``sweep``; set damaged ones aside, drop half-written
    files and (``retry_failed``) the chunks holding failed runs, so those runs run again."""
    for sub in SUBFOLDERS:
        for tmp in (out / sub).glob(".tmp-*"):
            tmp.unlink(missing_ok=True)
    stored = Stored()
    digest = sweep.digest
    keep: set[tuple[str, str]] = set()
    for path in sorted((out / "runs").glob("chunk-*.parquet"), key=chunk_range):
        try:
            table, meta = check_file(path, digest)
            frames = meta.get("frames") or {}
            for sub in FRAMES:
                if frames.get(sub):
                    check_file(out / sub / frames[sub], digest)
        except (Damaged, OSError):
            _set_aside(path, stored)
            continue
        rows = table.to_pylist()
        ids = {r["run_id"] for r in rows}
        first, last = chunk_range(path)
        if len(ids) != len(rows) or not all(first <= i <= last for i in ids):
            _set_aside(path, stored)
            continue
        for row in rows:
            _check_row(path, row, sweep)
        if ids & stored.done:
            _set_aside(path, stored, ".duplicate")
            continue
        failed = {r["run_id"]: r["error"] for r in rows if r["status"] != OK}
        if failed and retry_failed:
            path.unlink()
            stored.retried += len(failed)
            continue
        stored.done |= ids
        stored.failed.update(failed)
        keep |= {(sub, frames[sub]) for sub in FRAMES if frames.get(sub)}
    for sub in FRAMES:  # frames of a chunk whose runs file never landed (or was set aside)
        for path in (out / sub).glob("chunk-*.parquet"):
            if (sub, path.name) not in keep:
                path.unlink()
    return stored


def _set_aside(path: Path, stored: Stored, suffix: str = ".corrupt") -> None:
    target = path.with_name(path.name + suffix)
    os.replace(path, target)
    stored.set_aside.append(target)


_BOOK = ("run_id", "replication", "seed")


def _check_row(path: Path, row: dict[str, Any], sweep: Sweep) -> None:
    rid = row["run_id"]
    if not 0 <= rid < sweep.n_runs:
        raise SweepFolderError(
            f"{str(path)!r} holds run {rid}, outside this sweep's {sweep.n_runs} runs; "
            "use a new folder"
        )
    run = sweep.run(rid)
    expected = {"replication": run.replication, "seed": run.seed}
    expected |= {k: cell(v) for k, v in run.params.items()}
    for key, want in expected.items():
        got = row.get(key, _MISSING)
        if not _same(got, want):
            shown = "no such column" if got is _MISSING else f"{got!r:.60}"
            raise SweepFolderError(
                f"{str(path)!r}: run {rid} holds {key}={shown}, this sweep gives "
                f"{want!r:.60}; the folder holds another sweep; use a new folder"
            )


_MISSING = object()


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return (type(a) is type(b) and a == b) or (_number(a) and _number(b) and a == b)


def _number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)
