"""Reading a results folder: one tidy table of runs, and the optional per-collection frames.

Every file is checked before it is read (its bytes against the SHA-256 in its name, the
sweep digest in its metadata against the folder's). A file that fails is left out with a
:class:`SweepDataWarning` naming it; one bad file never makes the folder unreadable.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import pandas as pd

from abm.sweep.storage import Damaged, SweepFolderError, check_file, read_manifest


class SweepDataWarning(UserWarning):
    """A stored file was left out of a table (damaged, or from another sweep)."""


def read_results(out: str | Path) -> pd.DataFrame:
    """The tidy table of a sweep folder: one row per stored run, sorted by run id."""
    return _read(Path(out), "runs", ["run_id"])


def read_steps(out: str | Path) -> pd.DataFrame:
    """The DataCollector model frames of a sweep folder (``collect_steps=True``): one row
    per run and ``collect()`` call, numbered by ``collection``, with the model ``time`` of
    that call (equal to the step count for step-driven models)."""
    return _read(Path(out), "steps", ["run_id", "collection"])


def read_agents(out: str | Path) -> pd.DataFrame:
    """The DataCollector agent frames of a sweep folder (``collect_agents=True``): one row
    per run, ``collect()`` time and agent (``Step``, ``AgentID``, then the reporters)."""
    return _read(Path(out), "agents", ["run_id"])


def _read(out: Path, sub: str, order: list[str]) -> pd.DataFrame:
    manifest = read_manifest(out, required=True)
    files = sorted((out / sub).glob("chunk-*.parquet"))
    frames = []
    if manifest["format"] == 1:
        warnings.warn(
            f"{str(out)!r} was written in format 1: its files cannot be verified",
            SweepDataWarning,
            stacklevel=3,
        )
        frames = [pd.read_parquet(f) for f in files]
    for path in files if manifest["format"] != 1 else ():
        try:
            table, _ = check_file(path, manifest["digest"])
        except (Damaged, SweepFolderError, OSError) as exc:
            warnings.warn(f"left out {str(path)!r}: {exc}", SweepDataWarning, stacklevel=3)
            continue
        frames.append(table.to_pandas())
    frames = [f for f in frames if len(f)]
    if not frames:
        return pd.DataFrame()
    df = pd.concat(frames, ignore_index=True)
    return df.sort_values(order, kind="stable", ignore_index=True)


def resume_seed(out: str | Path) -> int | None:
    """The root seed stored in ``out``, if a sweep was started there."""
    m = read_manifest(Path(out))
    if m is None:
        return None
    return m["seed"] if m["format"] == 1 else m["identity"]["seed"]
