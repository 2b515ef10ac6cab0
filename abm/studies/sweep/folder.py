"""A results folder as a path, and its ``sweep.json``: what every module of a sweep needs
to name a folder, refuse it in one line and read its manifest (below the design, the
storage and the readers, which import it; it imports neither).

Only regular files are read: :func:`read_regular` opens without blocking and checks the
file before a byte is read, so a FIFO named ``sweep.json`` never hangs a reader.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from abm.core.errors import UsageError
from abm.core.lock import file_kind as _kind
from abm.studies.sweep.codec import LAYOUT
from abm.studies.sweep.identity import FORMAT, digest

MANIFEST = "sweep.json"
#: Largest ``sweep.json`` read (an identity listing 10**6 design points is ~100 MB).
MANIFEST_LIMIT = 2**30


class SweepFolderError(UsageError):
    """A results folder that cannot be used as asked (one line naming the path)."""


class NeedsMigration(SweepFolderError):
    """A layout-1 folder whose repr-keyed cells today's classes no longer give (one line
    saying to migrate it: ``abm folder FOLDER --migrate``)."""


def folder_path(out: Any, name: str = "out") -> Path:
    """``out`` as the Path of a results folder: a str or path naming one (TypeError or
    ValueError naming ``name`` otherwise)."""
    if not isinstance(out, str | os.PathLike) or isinstance(os.fspath(out), bytes):
        raise TypeError(
            f"{name} must be a folder path (a str or pathlib.Path); got {type(out).__name__}"
        )
    text = os.fspath(out)
    if not text.strip() or "\0" in text:
        raise UsageError(f"{name} must be a folder path; got {text!r}")
    return Path(text)


def read_manifest(out: str | Path, required: bool = False) -> dict[str, Any] | None:
    """The folder's ``sweep.json`` (None if absent and not ``required``)."""
    out = folder_path(out)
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
        m = json.loads(read_regular(path, limit=MANIFEST_LIMIT).decode())
        if not isinstance(m, dict):
            raise ValueError("not a JSON object")
        fmt = m.get("format")
        if fmt == 1:
            return m
        if m.setdefault("layout", 1) not in (1, LAYOUT):
            raise ValueError(f"unknown layout {m['layout']!r:.20} (written by newer code)")
        if fmt != FORMAT:
            raise ValueError(f"unknown format {fmt!r}")
        for key in ("digest", "identity", "replications"):
            if key not in m:
                raise ValueError(f"no {key!r} entry")
        if digest(m["identity"]) != m["digest"]:
            raise ValueError("its digest is not the SHA-256 of its identity")
    except (OSError, UnicodeDecodeError, ValueError, TypeError) as exc:
        raise SweepFolderError(f"{str(path)!r} is unreadable or damaged: {exc}") from None
    return m


def read_regular(path: Path, size: int | None = None, limit: int | None = None) -> bytes:
    """The bytes of ``path``, a regular file (:class:`NotRegular` for anything else) of
    ``size`` bytes when that is known, else of at most ``limit`` (:class:`WrongSize`).

    The file is opened without blocking and checked before a byte is read, so a FIFO
    (which would block an ordinary open forever), a socket, a device or a folder is
    never read, nor is a file larger than it may be (a 50 GB sparse file named like a
    chunk is refused at once, never read into memory).
    """
    check_stat(os.stat(path), size, limit)
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    with open(fd, "rb") as fh:
        check_stat(os.fstat(fd), size, limit, "read")  # replaced since the check
        return fh.read()


def check_stat(info: os.stat_result, size: int | None, limit: int | None, verb="opened") -> None:
    kind = _kind(info.st_mode)
    if kind:
        raise NotRegular(f"not a regular file ({kind}): never {verb}")
    if size is not None and info.st_size != size:
        raise WrongSize(f"it holds {info.st_size} bytes, {size} were written (never {verb})")
    if limit is not None and info.st_size > limit:
        raise WrongSize(f"it holds {info.st_size} bytes, more than {limit} (never {verb})")


class NotRegular(OSError):
    """A path that is not a regular file (a FIFO, socket, device or folder)."""


class WrongSize(OSError):
    """A regular file whose size is not what was written (checked before reading it)."""


def folder_layout(manifest: dict[str, Any] | None) -> int:
    """The layout of a folder holding ``manifest`` (a new folder: this code's)."""
    return LAYOUT if manifest is None else int(manifest.get("layout", 1))
