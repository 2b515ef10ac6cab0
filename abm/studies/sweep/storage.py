"""Storage and integrity of a results folder (see docs/results-folder.md).

Layout (``layout`` 2 in ``sweep.json``; a folder without it is layout 1, whose runs cells
keep dataclass parameter values as their repr: see docs/results-folder.md)::

    sweep.json                          the sweep's identity, its digest, replications
    runs/chunk-A-B-<sha256>.parquet     one tidy row per run, runs A..B of one chunk
    steps/chunk-A-B-<sha256>.parquet    optional: DataCollector model rows of those runs
    agents/chunk-A-B-<sha256>.parquet   optional: DataCollector agent rows of those runs

Every chunk file is written to a temporary name, flushed to disk, named after the SHA-256
of its bytes and renamed into place; its Parquet metadata holds the sweep's digest. The
``runs`` file of a chunk is written last and names its frame files: it marks the chunk
as done. :func:`survey` checks every file whole (its bytes against its name, its digest
against the folder's, each row's run id, seed and parameters against the design, the
frame files its runs file names); the resume (:func:`scan`) and every reader use it, so
they trust exactly the same files. The resume sets a damaged chunk aside (renamed
``*.corrupt``) and runs its runs again; a reader leaves it out with a warning. Only
regular files are ever opened: a FIFO, socket, device or folder named like a chunk (or
like ``sweep.json``) is never opened; nor is a file read whole whose size is not what its
runs file records (``frame_sizes``) or what its own Parquet footer accounts for.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from abm.core.lock import folder_lock as hold_lock
from abm.studies.sweep.codec import LAYOUT
from abm.studies.sweep.design import Sweep, renewed_identity
from abm.studies.sweep.folder import MANIFEST as MANIFEST
from abm.studies.sweep.folder import NeedsMigration as NeedsMigration
from abm.studies.sweep.folder import NotRegular as NotRegular
from abm.studies.sweep.folder import SweepFolderError as SweepFolderError
from abm.studies.sweep.folder import WrongSize as WrongSize
from abm.studies.sweep.folder import folder_layout as folder_layout
from abm.studies.sweep.folder import folder_path as folder_path
from abm.studies.sweep.folder import read_manifest as read_manifest
from abm.studies.sweep.folder import read_regular as read_regular
from abm.studies.sweep.identity import FORMAT, differences, dumps
from abm.studies.sweep.integrity import (
    _ROWS_MATCH,
    FRAME_SIZES,
    SUBFOLDERS,
    _chunk_files,
    _name_hash,
)
from abm.studies.sweep.integrity import DAMAGED as DAMAGED
from abm.studies.sweep.integrity import DUPLICATE as DUPLICATE
from abm.studies.sweep.integrity import FOOTER_LIMIT as FOOTER_LIMIT
from abm.studies.sweep.integrity import FOREIGN as FOREIGN
from abm.studies.sweep.integrity import FRAMES as FRAMES
from abm.studies.sweep.integrity import NOT_REGULAR as NOT_REGULAR
from abm.studies.sweep.integrity import STAGED as STAGED
from abm.studies.sweep.integrity import UNCOMMITTED as UNCOMMITTED
from abm.studies.sweep.integrity import Chunk as Chunk
from abm.studies.sweep.integrity import Damaged as Damaged
from abm.studies.sweep.integrity import Finding as Finding
from abm.studies.sweep.integrity import Staged as Staged
from abm.studies.sweep.integrity import Stored as Stored
from abm.studies.sweep.integrity import Survey as Survey
from abm.studies.sweep.integrity import SweepDataWarning as SweepDataWarning
from abm.studies.sweep.integrity import check_file as check_file
from abm.studies.sweep.integrity import chunk_range as chunk_range
from abm.studies.sweep.integrity import read_chunk as read_chunk
from abm.studies.sweep.integrity import read_chunk_bytes as read_chunk_bytes
from abm.studies.sweep.integrity import scan as scan
from abm.studies.sweep.integrity import survey as survey
from abm.studies.sweep.tables import encode_table, runs_frame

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
    """Hold ``out/.lock`` while a sweep writes there (released by the OS if killed); the
    one lock of every results folder (:func:`abm.core.lock.folder_lock`)."""
    out = folder_path(out)
    ensure_folder(out)
    with hold_lock(out, "sweep", SweepFolderError):
        yield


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
    elif old["digest"] != new["digest"] and not _same_values(out, old, new):
        diff = differences(old["identity"], new["identity"]) or ["digest"]
        shown = "; ".join(diff[:3]) + ("; ..." if len(diff) > 3 else "")
        raise SweepFolderError(f"{str(out)!r} holds a different sweep ({shown}); use a new folder")
    if old is not None and new["replications"] < old["replications"]:
        raise SweepFolderError(
            f"{str(out)!r} holds {old['replications']} replications; asked for "
            f"{new['replications']} (a sweep can be extended, not shrunk)"
        )
    if old is not None and old.get("scenario") and not new["scenario"]:
        new["scenario"] = old["scenario"]
    if old is not None:  # the folder keeps its identity, digest and layout
        new |= {k: old[k] for k in ("digest", "identity", "layout")}
    return new


def _same_values(out: Path, old: dict[str, Any], new: dict[str, Any]) -> bool:
    """Whether the stored identity names the same values as ``new``'s once decoded with
    the classes of today (a dataclass that gained a field with a default names the same
    values); a stored value today's classes refuse is one line naming its field."""
    try:
        renewed = renewed_identity(old["identity"])
    except ValueError as exc:
        raise SweepFolderError(f"{str(out / MANIFEST)!r}: {exc}") from None
    if dumps(renewed) != dumps(new["identity"]):
        old["identity"] = renewed  # shown as it differs today
        return False
    return True


def write_manifest(out: Path, manifest: dict[str, Any]) -> None:
    _write_bytes(out / MANIFEST, (json.dumps(manifest, indent=1) + "\n").encode())


# --------------------------------------------------------------------------- writing


def _write_bytes(path: Path, data: bytes, sync_dir: bool = True) -> None:
    """Write to a temporary name, flush to disk, rename into place."""
    tmp = path.with_name(f".tmp-{os.getpid()}-{path.name[:40]}")
    try:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:  # a full disk: give back the space of the partial file
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    if sync_dir:
        _sync_dir(path.parent)


def _sync_dir(folder: Path) -> None:
    with contextlib.suppress(OSError, AttributeError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def pack_chunk(
    first: int, last: int, rows, steps, agents, digest: str, layout: int = LAYOUT
) -> list[tuple[str, str, bytes]]:
    """A chunk as files ``(subfolder, name, bytes)``: its frame files (``steps``,
    ``agents``: DataFrames or None) and its runs file last, which names them; each named
    ``chunk-A-B-<sha256 of its bytes>.parquet``. Runs in the worker: the parent only
    writes bytes. A runs file of layout 2 records it (``layout`` in its metadata)."""
    meta: dict[str, Any] = {"digest": digest, "format": FORMAT}
    files: list[tuple[str, str, bytes]] = []
    frames: dict[str, str | None] = {}
    sizes: dict[str, int] = {}
    for sub, df in (("steps", steps), ("agents", agents)):
        frames[sub] = None
        if df is not None:
            files.append(named_file(sub, first, last, encode_table(df, meta)))
            frames[sub] = files[-1][1]
            sizes[sub] = len(files[-1][2])
    runs, as_json = runs_frame(rows)
    chunk_meta = meta | {"frames": frames} | ({FRAME_SIZES: sizes} if sizes else {})
    if layout >= 2:
        chunk_meta["layout"] = layout
    files.append(named_file("runs", first, last, encode_table(runs, chunk_meta, as_json)))
    return files


def named_file(sub: str, first: int, last: int, data: bytes) -> tuple[str, str, bytes]:
    return sub, f"chunk-{first:08d}-{last:08d}-{hashlib.sha256(data).hexdigest()}.parquet", data


def write_files(out: Path, files: list[tuple[str, str, bytes]], digest: str | None = None) -> None:
    """Write packed chunk files durably, in order (the runs file, last, marks it done).

    ``digest``: the files were packed here from that design (by :func:`pack_chunk`), so
    their rows need no check against it when they are read back in this process."""
    for sub, name, data in files:
        _write_bytes(out / sub / name, data, sync_dir=False)
    for sub in {sub for sub, _, _ in files}:
        _sync_dir(out / sub)
    if digest is not None:
        _ROWS_MATCH.update((digest, _name_hash(name)) for sub, name, _ in files if sub == "runs")


def write_chunk(out: Path, first: int, last: int, rows, steps, agents, sweep: Sweep) -> None:
    """Store one chunk: its frames, then its runs file (which names them) last."""
    steps = steps if sweep.collect_steps else None
    agents = agents if sweep.collect_agents else None
    write_files(out, pack_chunk(first, last, rows, steps, agents, sweep.digest))
