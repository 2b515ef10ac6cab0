"""One writer per results folder: ``DIR/.lock``, held while a command writes there.

Every command that writes a results folder (``abm sweep``, ``explore``, ``sensitivity``,
``calibrate``) holds an exclusive ``flock`` on the folder's ``.lock`` file for as long as it
writes; a second writer is refused at once (never made to wait), and the lock goes with its
process, so a killed run leaves no stale lock behind.
"""

from __future__ import annotations

import contextlib
import errno
import os
import stat
from collections.abc import Iterator
from pathlib import Path

from abm.core.errors import UsageError

LOCK = ".lock"


class FolderLockError(UsageError):
    """A results folder another process is writing to, or whose ``.lock`` is not a file."""


def file_kind(mode: int) -> str | None:
    """None for a regular file, else what it is ("a FIFO", "a socket", ...)."""
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISSOCK(mode):
        return "a socket"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    return "a folder" if stat.S_ISDIR(mode) else "not a file"


def _holder(lock: Path, what: str) -> str:
    """What the holder of ``lock`` wrote in it ("sweep", "calibration", ...), else ``what``."""
    try:  # without blocking, whatever the file has become since it was checked
        fd = os.open(lock, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        try:
            text = os.read(fd, 200).decode("utf-8", "replace").strip()
        finally:
            os.close(fd)
    except OSError:
        text = ""
    return text if text and text.isprintable() else what


@contextlib.contextmanager
def folder_lock(
    out: str | Path, what: str = "sweep", error: type[ValueError] = FolderLockError
) -> Iterator[None]:
    """Hold ``out/.lock`` (``out`` must exist) while the block writes to ``out``.

    The holder writes ``what`` into the file. Raises ``error`` in one line: ``another
    <what the holder wrote> is writing to 'out'`` when another process holds it, or
    ``'out/.lock' is not a regular file (...)`` (a FIFO named ``.lock`` is refused, not
    waited on). Released by the OS if the process is killed.
    """
    out = Path(out)
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock
        yield
        return
    lock = out / LOCK
    try:  # never blocks: a FIFO named .lock is refused, not waited on
        fd = os.open(lock, os.O_WRONLY | os.O_CREAT | getattr(os, "O_NONBLOCK", 0), 0o644)
        kind = file_kind(os.fstat(fd).st_mode)
    except OSError as exc:
        kind = "a FIFO" if exc.errno == errno.ENXIO else exc.strerror
        fd = None
    if kind:
        if fd is not None:
            os.close(fd)
        raise error(f"{str(lock)!r} is not a regular file ({kind})")
    with open(fd, "w") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise error(f"another {_holder(lock, what)} is writing to {str(out)!r}") from None
        with contextlib.suppress(OSError):  # who holds it, for the message of a refused one
            fh.truncate(0)
            fh.write(f"{what}\n")
            fh.flush()
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


@contextlib.contextmanager
def writing(out: str | Path, what: str) -> Iterator[Path]:
    """Make the folder ``out`` (and its parents) and hold its lock while the block writes
    there (the study commands' one writer per folder; a sweep's folder takes
    :func:`abm.studies.sweep.folder_lock`, which also makes its subfolders). Call it only once
    everything is checked, so that a refused command leaves no folder behind."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise FolderLockError(f"out {str(out)!r} is a file, not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise FolderLockError(
            f"out {str(out)!r} cannot be written: {exc.strerror or exc}"
        ) from None
    with folder_lock(out, what):
        yield out
