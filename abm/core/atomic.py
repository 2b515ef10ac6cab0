"""Writing an output file whole or not at all: into a temporary file beside it, then renamed.

A reader (or a later run) sees either the previous file or the new one, never half a file:
a full disk, a kill or an exception while writing leaves the old file as it was and no
temporary file behind. Used for every file the study commands and the report write.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

#: The process's umask: a temporary file is made 0600, the output gets the usual mode.
_UMASK = os.umask(0o022)
os.umask(_UMASK)


class OutputError(OSError):
    """An output file could not be written (one line: the file and the system's reason)."""

    @classmethod
    def of(cls, path: Path, exc: OSError) -> OutputError:
        err = cls(f"cannot write {str(path)!r}: {exc.strerror or exc}")
        err.errno = exc.errno
        return err


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A temporary path in ``path``'s folder; renamed to ``path`` when the block ends well.

    >>> with atomic_path("out/table.csv") as tmp:  # doctest: +SKIP
    ...     frame.to_csv(tmp)

    If the block raises, the temporary file is removed and ``path`` is left as it was; an
    OSError (a full disk, a folder that cannot be written) becomes :class:`OutputError`
    naming ``path``.
    """
    path = Path(path)
    try:
        fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise OutputError.of(path, exc) from None
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        os.chmod(tmp, 0o666 & ~_UMASK)
        os.replace(tmp, path)
    except OutputError:
        raise
    except OSError as exc:
        raise OutputError.of(path, exc) from None
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


def write_atomic(path: str | Path, write: Callable[[Path], object]) -> Path:
    """``write(tmp)`` into a temporary file, then rename it to ``path``; returns ``path``."""
    with atomic_path(path) as tmp:
        write(tmp)
    return Path(path)


def write_text_atomic(path: str | Path, text: str) -> Path:
    """``path.write_text(text)``, whole or not at all."""
    return write_atomic(path, lambda tmp: tmp.write_text(text))


def save_figure(fig: object, path: str | Path, **savefig: object) -> Path:
    """``fig.savefig(path)`` whole or not at all (the format taken from ``path``'s suffix)."""
    fmt = Path(path).suffix.lstrip(".") or "png"
    return write_atomic(path, lambda tmp: fig.savefig(tmp, format=fmt, **savefig))
