"""A results folder's chunk files read back and checked: their bytes and Parquet footers,
each file against the design (:func:`check_file`), the folder surveyed and scanned for
damaged, duplicate, foreign, uncommitted and staged files (:func:`survey`, :func:`scan`)."""

from __future__ import annotations

import hashlib
import math
import os
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from abm.core.lock import file_kind as _kind
from abm.studies.sweep.codec import LAYOUT, OK, canonical, decode, holds_class_value, param_cell
from abm.studies.sweep.design import Design, Sweep
from abm.studies.sweep.folder import MANIFEST as MANIFEST
from abm.studies.sweep.folder import NeedsMigration as NeedsMigration
from abm.studies.sweep.folder import NotRegular as NotRegular
from abm.studies.sweep.folder import SweepFolderError as SweepFolderError
from abm.studies.sweep.folder import WrongSize as WrongSize
from abm.studies.sweep.folder import check_stat
from abm.studies.sweep.folder import folder_layout as folder_layout
from abm.studies.sweep.folder import folder_path as folder_path
from abm.studies.sweep.folder import read_manifest as read_manifest
from abm.studies.sweep.folder import read_regular as read_regular
from abm.studies.sweep.identity import dumps
from abm.studies.sweep.tables import table_meta, table_rows

FRAMES = ("steps", "agents")
SUBFOLDERS = ("runs", *FRAMES)
#: The runs file's record of its frame files' sizes in bytes (folders written before it
#: have none: their frame files are checked against their own Parquet footers).
FRAME_SIZES = "frame_sizes"
_NAME = re.compile(r"^chunk-(\d{8,})-(\d{8,})-([0-9a-f]{64})\.parquet$")


class SweepDataWarning(UserWarning):
    """A stored file was left out (damaged, of another sweep, not a regular file, or a
    frame file no sound runs file names)."""


def read_chunk_bytes(path: Path, size: int | None = None) -> bytes:
    """The bytes of a chunk file, checked before they are read whole: a regular file,
    of the ``size`` its runs file records (frame files), and in every case exactly as
    long as its own Parquet footer accounts for (read first, a few kilobytes), so a
    file that is larger than the table it holds is :class:`WrongSize`, never read."""
    return read_chunk(path, size)[0]


def read_chunk(path: Path, size: int | None = None) -> tuple[bytes, Any]:
    """:func:`read_chunk_bytes` and the file's Parquet metadata, parsed from its footer
    once (the footer read first is the one the bytes end with)."""
    check_stat(os.stat(path), size, None)
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    with open(fd, "rb") as fh:
        info = os.fstat(fd)
        check_stat(info, size, None, "read")
        metadata, footer = _check_footer(fd, info.st_size)
        try:
            data = fh.read()
        except MemoryError:  # a footer that describes that many bytes of columns
            raise WrongSize(f"it holds {info.st_size} bytes, more than fit in memory") from None
    if len(data) != info.st_size or not data.endswith(footer):
        raise WrongSize("it changed while it was read")
    return data, metadata


#: Largest Parquet footer a chunk file may have (ours hold a few kilobytes).
FOOTER_LIMIT = 2**26
_MAGIC = b"PAR1"


def _check_footer(fd: int, size: int) -> tuple[Any, bytes]:
    """The Parquet metadata of the file open as ``fd`` and the bytes of its footer (with
    its length and ``PAR1``); :class:`WrongSize` unless the file is exactly as long as the
    footer says: ``PAR1``, the column chunks, the footer, its length, ``PAR1``."""
    import struct

    import pyarrow as pa
    import pyarrow.parquet as pq

    head, tail = os.pread(fd, 4, 0), os.pread(fd, 8, max(size - 8, 0))
    if size < 12 or head != _MAGIC or tail[4:] != _MAGIC:
        raise WrongSize(f"it holds {size} bytes and is not a Parquet file (never read whole)")
    footer = struct.unpack("<I", tail[:4])[0]
    if footer > min(size - 12, FOOTER_LIMIT):
        raise WrongSize(f"it holds {size} bytes and a footer of {footer} (never read whole)")
    try:
        raw = os.pread(fd, footer, size - 8 - footer) + tail
        meta = pq.read_metadata(pa.BufferReader(_MAGIC + raw))
        end = 4
        for g in range(meta.num_row_groups):
            group = meta.row_group(g)
            for c in range(group.num_columns):
                col = group.column(c)
                start = col.dictionary_page_offset if col.has_dictionary_page else None
                end = max(end, (start or col.data_page_offset) + col.total_compressed_size)
    except Exception as exc:
        raise WrongSize(f"its Parquet footer is unreadable: {type(exc).__name__}: {exc}") from None
    if end + footer + 8 != size:
        raise WrongSize(
            f"it holds {size} bytes; its Parquet footer accounts for {end + footer + 8} "
            "(never read whole)"
        )
    return meta, raw


def _chunk_files(out: Path) -> list[Path]:
    return [p for sub in SUBFOLDERS if (out / sub).is_dir() for p in (out / sub).iterdir()]


# --------------------------------------------------------------------------- checking


class Damaged(Exception):
    """A chunk file whose bytes are not what was written."""


def check_file(
    path: Path, digest: str | None, size: int | None = None
) -> tuple[Any, dict[str, Any]]:
    """Read ``path`` whole after checking its bytes; returns (pyarrow table, metadata).

    Before a byte past its footer is read, the file must be a regular file of ``size``
    bytes (what its runs file records, for a frame file) and as long as its Parquet
    footer accounts for (:func:`read_chunk_bytes`). Raises :class:`Damaged` for damaged
    bytes or a wrong size, :class:`NotRegular` for what is not a regular file and
    :class:`SweepFolderError` for a sound file of another sweep.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    m = _NAME.match(path.name)
    if m is None:
        raise Damaged("its name is not chunk-A-B-<sha256>.parquet")
    try:
        data, metadata = read_chunk(path, size)
    except NotRegular:
        raise
    except WrongSize as exc:
        raise Damaged(str(exc)) from None
    except OSError as exc:
        raise Damaged(f"unreadable: {exc.strerror or exc}") from None
    if hashlib.sha256(data).hexdigest() != m.group(3):
        raise Damaged("its bytes differ from those written (SHA-256 mismatch)")
    try:
        table = pq.ParquetFile(pa.BufferReader(data), metadata=metadata).read()
        meta = table_meta(table)
    except Exception as exc:
        raise Damaged(f"unreadable: {type(exc).__name__}: {exc}") from None
    if digest is not None and meta.get("digest") != digest:
        raise SweepFolderError(
            f"it belongs to another sweep (digest {str(meta.get('digest'))[:12]}, the "
            f"folder's {digest[:12]})"
        )
    return table, meta


def chunk_range(path: Path) -> tuple[int, int]:
    m = _NAME.match(path.name)
    return (int(m.group(1)), int(m.group(2))) if m else (-1, -1)


#: What is wrong with a file a survey does not trust.
DAMAGED, DUPLICATE, FOREIGN, UNCOMMITTED, NOT_REGULAR, STAGED = (
    "damaged",
    "duplicate",
    "foreign",
    "uncommitted",
    "not regular",
    "staged",
)


class Staged(Exception):
    """A runs file of another layout than its folder's: left by an unfinished migration."""


@dataclass
class Finding:
    """A file left out of a folder's contents, and why (one line)."""

    path: Path
    problem: str
    kind: str

    def line(self) -> str:
        return f"left out {str(self.path)!r}: {self.problem}"


@dataclass
class Chunk:
    """A sound chunk: its runs file and rows, and the frame files its runs file names
    (with the tables of those the survey was asked to keep)."""

    path: Path
    table: Any
    meta: dict[str, Any]
    rows: list[dict[str, Any]]
    frames: dict[str, Path]
    kept: dict[str, tuple[Any, dict[str, Any]]] = field(default_factory=dict)


@dataclass
class Survey:
    """What a folder holds for a design: its sound chunks (in run-id order) and the
    files left out."""

    chunks: list[Chunk] = field(default_factory=list)
    findings: list[Finding] = field(default_factory=list)


def survey(
    out: Path,
    design: Design,
    digest: str,
    check: tuple[str, ...] = FRAMES,
    keep=(),
    layout: int = LAYOUT,
) -> Survey:
    """Check a folder's chunks against ``design``: the one scan the resume and every
    reader trust.

    A chunk counts when its runs file (the commit record) is sound: its bytes match its
    name, its digest is ``digest``, its run ids are unique and inside its range, every
    row is what the design gives its run id, and its frame files of the subfolders in
    ``check`` are sound and hold only its runs. A run stored in two sound chunks keeps
    the first (in run-id order). Frame files no sound runs file names, and anything
    named like a chunk that is not a regular file, are left out. ``keep`` lists the
    frame subfolders whose checked tables are kept in the chunks. A runs file of another
    ``layout`` than the folder's (one an unfinished migration left) is left out.
    """
    found = Survey()
    done: set[int] = set()
    named: set[Path] = set()
    for path in _listed(out / "runs", found):
        try:
            chunk = _check_chunk(out, path, design, digest, check, keep, layout)
        except Staged as exc:
            found.findings.append(Finding(path, str(exc), STAGED))
            continue
        except NeedsMigration as exc:
            raise NeedsMigration(f"{str(out)!r}: {exc}") from None
        except (Damaged, NotRegular) as exc:  # replaced by a FIFO since it was listed
            found.findings.append(Finding(path, str(exc), DAMAGED))
            continue
        except SweepFolderError as exc:
            found.findings.append(Finding(path, str(exc), FOREIGN))
            continue
        ids = {r["run_id"] for r in chunk.rows}
        if ids & done:
            found.findings.append(
                Finding(path, "holds runs a sound chunk before it holds", DUPLICATE)
            )
            continue
        done |= ids
        found.chunks.append(chunk)
        named |= set(chunk.frames.values())
    for sub in FRAMES:
        for path in _listed(out / sub, found):
            if path not in named:
                problem = "no sound runs file names it (its chunk never finished)"
                found.findings.append(Finding(path, problem, UNCOMMITTED))
    return found


def _listed(folder: Path, found: Survey) -> list[Path]:
    """The entries of ``folder`` named like chunks that are regular files, in run-id
    order; the others go to ``found`` (never opened)."""
    if not folder.is_dir():
        return []
    paths = []
    for entry in os.scandir(folder):
        if not (entry.name.startswith("chunk-") and entry.name.endswith(".parquet")):
            continue
        path = Path(entry.path)
        try:
            kind = _kind(os.stat(path).st_mode)
        except OSError as exc:
            kind = f"unreadable: {exc.strerror or exc}"
        if kind:
            found.findings.append(Finding(path, f"not a regular file ({kind})", NOT_REGULAR))
        else:
            paths.append(path)
    return sorted(paths, key=lambda p: (chunk_range(p), p.name))


def _check_chunk(out, path, design, digest, check, keep, layout) -> Chunk:
    table, meta = check_file(path, digest)
    if meta.get("layout", 1) != layout:
        raise Staged(
            f"it is of layout {meta.get('layout', 1)!r:.20}, the folder of layout {layout} "
            "(left by an unfinished migration)"
        )
    rows = table_rows(table, meta)
    first, last = chunk_range(path)
    ids = [r.get("run_id") for r in rows]
    inside = all(isinstance(i, int) and first <= i <= last for i in ids)
    if not inside or len(set(ids)) != len(ids):
        raise Damaged(f"its run ids are not unique and inside its range {first}..{last}")
    _check_rows(path.name, rows, design, digest, layout)
    frames = {}
    for sub, name in (meta.get("frames") or {}).items():
        if sub in FRAMES and name:
            if not isinstance(name, str) or not _NAME.match(name):
                raise Damaged(f"it names a {sub} file {str(name)!r:.80} (not a chunk name)")
            frames[sub] = out / sub / name
    sizes = meta.get(FRAME_SIZES) or {}
    if not isinstance(sizes, dict):
        raise Damaged(f"its {FRAME_SIZES} is not a record of sizes")
    chunk = Chunk(path, table, meta, rows, frames)
    for sub in (s for s in check if s in frames):
        size = sizes.get(sub)
        if size is not None and (type(size) is not int or size < 0):
            raise Damaged(f"it records the size of its {sub} file as {size!r:.40}")
        try:
            frame, frame_meta = check_file(frames[sub], digest, size)
        except (Damaged, NotRegular) as exc:
            raise Damaged(f"its {sub} file {frames[sub].name}: {exc}") from None
        except FileNotFoundError:
            raise Damaged(f"its {sub} file {frames[sub].name} is missing") from None
        held = set(frame.column("run_id").to_pylist()) if "run_id" in frame.column_names else None
        if held is None or not held <= set(ids):
            raise Damaged(f"its {sub} file {frames[sub].name} holds runs the chunk does not")
        if sub in keep:
            chunk.kept[sub] = (frame, frame_meta)
    return chunk


@dataclass
class Stored:
    """What a folder holds for a sweep, after checking: done run ids and stored failures."""

    done: set[int] = field(default_factory=set)
    failed: dict[int, str] = field(default_factory=dict)
    set_aside: list[Path] = field(default_factory=list)
    retried: int = 0


def scan(
    out: Path,
    sweep: Sweep,
    retry_failed: bool = False,
    digest: str | None = None,
    layout: int = LAYOUT,
) -> Stored:
    """Resume's side of :func:`survey`: refuse a folder holding another sweep's files; set
    damaged chunks (``*.corrupt``) and duplicates (``*.duplicate``) aside; delete
    half-written files, uncommitted frame files, runs files an unfinished migration left
    and (``retry_failed``) the chunks holding failed runs, so those runs run again; warn
    of what is not a regular file. ``digest`` and ``layout``: the folder's (default: the
    sweep's digest, this code's layout)."""
    for sub in SUBFOLDERS:
        for tmp in (out / sub).glob(".tmp-*"):
            if not tmp.is_dir():
                tmp.unlink(missing_ok=True)
    found = survey(out, sweep.design, digest or sweep.digest, layout=layout)
    for finding in found.findings:
        if finding.kind == FOREIGN:
            raise SweepFolderError(
                f"{str(finding.path)!r}: {finding.problem}; the folder holds another sweep; "
                "use a new folder"
            )
    stored = Stored()
    for finding in found.findings:
        if finding.kind == DAMAGED:
            _set_aside(finding.path, stored, ".corrupt")
        elif finding.kind == DUPLICATE:
            _set_aside(finding.path, stored, ".duplicate")
        elif finding.kind in (UNCOMMITTED, STAGED):
            finding.path.unlink(missing_ok=True)
        else:
            warnings.warn(finding.line(), SweepDataWarning, stacklevel=3)
    for chunk in found.chunks:
        failed = {r["run_id"]: r.get("error") for r in chunk.rows if r.get("status") != OK}
        if failed and retry_failed:
            chunk.path.unlink()
            for path in chunk.frames.values():
                if path.is_file():
                    path.unlink()
            stored.retried += len(failed)
            continue
        stored.done |= {r["run_id"] for r in chunk.rows}
        stored.failed.update(failed)
    return stored


def _set_aside(path: Path, stored: Stored, suffix: str) -> None:
    target = path.with_name(path.name + suffix)
    os.replace(path, target)
    stored.set_aside.append(target)


#: (digest, SHA-256 of a runs file) whose rows matched that design in this process: the
#: bytes are checked against the hash on every read, so the rows need no second check
#: (a resume followed by a read pays for the seeds once).
_ROWS_MATCH: set[tuple[str, str]] = set()


def _check_rows(
    name: str, rows: list[dict[str, Any]], design: Design, digest: str, layout: int
) -> None:
    """Raise :class:`SweepFolderError` unless every row is what ``design`` gives its id."""
    for row in rows:
        if not 0 <= row["run_id"] < design.n_runs:
            raise SweepFolderError(
                f"it holds run {row['run_id']}, outside this sweep's {design.n_runs} runs"
            )
    key = (digest, _name_hash(name))
    if key in _ROWS_MATCH:
        return
    known: dict[Any, str] = {}  # a value's canonical text, by its cell's text / the value
    for row in rows:
        _check_row(row, design, layout, known)
    _ROWS_MATCH.add(key)


def _name_hash(name: str) -> str:
    m = _NAME.match(name)
    return m.group(3) if m else name


def _check_row(row: dict[str, Any], design: Design, layout: int, known: dict) -> None:
    rid = row["run_id"]
    run = design.run(rid)
    for key, want in {"replication": run.replication, "seed": run.seed}.items():
        _check_cell(rid, key, row.get(key, _MISSING), want)
    for key, value in run.params.items():
        got = row.get(key, _MISSING)
        if layout >= 2 and holds_class_value(value):
            _check_value(rid, key, got, value, known)
            continue
        if layout == 1 and holds_class_value(value) and not _same(got, param_cell(value, 1)):
            raise NeedsMigration(
                f"run {rid} holds {key} as the repr of an older class ({str(got)[:80]}); "
                "a layout-1 folder keys values by repr: migrate it (`abm folder FOLDER "
                "--migrate`)"
            )
        _check_cell(rid, key, got, param_cell(value, layout))


def _check_cell(rid: int, key: str, got: Any, want: Any) -> None:
    if not _same(got, want):
        shown = "no such column" if got is _MISSING else f"{got!r:.60}"
        raise SweepFolderError(f"run {rid} holds {key}={shown}, this sweep gives {want!r:.60}")


def _check_value(rid: int, key: str, got: Any, want: Any, known: dict) -> None:
    """A layout-2 cell against the design's value: decoded with today's classes (a field
    gained since takes its default) and compared as values, never as reprs. ``known``
    holds the values already decoded and encoded (a design repeats its values)."""
    if got is _MISSING:
        raise SweepFolderError(f"run {rid} holds no {key} column, this sweep gives one")
    try:
        cell_text = dumps(got)
        if cell_text not in known:
            known[cell_text] = dumps(canonical(decode(got)))
    except (ValueError, TypeError, KeyError) as exc:
        raise SweepFolderError(f"run {rid}: {key}: {exc}") from None
    if id(want) not in known:
        known[id(want)] = dumps(canonical(want))
    if known[cell_text] != known[id(want)]:
        raise SweepFolderError(
            f"run {rid} holds {key}={decode(got)!r:.80}, this sweep gives {want!r:.80}"
        )


_MISSING = object()


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return (type(a) is type(b) and a == b) or (_number(a) and _number(b) and a == b)


def _number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)
