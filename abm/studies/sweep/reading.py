"""Reading a results folder: one tidy table of runs, and the optional per-collection frames.

Every reader trusts exactly the files the resume would keep (:func:`~abm.studies.sweep.storage.
survey`): a chunk counts when its runs file (the commit record) is sound and its rows are
what the stored design gives their run ids; a run stored twice is read from its first
chunk; frame files are read only when a sound runs file names them. A file left out is
named in a :class:`SweepDataWarning`; one bad file never makes the folder unreadable.
Columns stored as JSON (values whose types disagree) come back as object columns holding
each run's value as it was returned.
"""

from __future__ import annotations

import io
import warnings
from pathlib import Path

import pandas as pd

from abm.studies.sweep.codec import holds_class_value
from abm.studies.sweep.design import Design
from abm.studies.sweep.storage import (
    MANIFEST,
    STAGED,
    NotRegular,
    SweepDataWarning,
    SweepFolderError,
    WrongSize,
    folder_layout,
    folder_path,
    read_chunk_bytes,
    read_manifest,
    survey,
)
from abm.studies.sweep.tables import table_frame

__all__ = ["SweepDataWarning", "read_agents", "read_results", "read_steps", "resume_seed"]


def read_results(out: str | Path) -> pd.DataFrame:
    """The tidy table of a sweep folder: one row per stored run, sorted by run id."""
    return _read(out, "runs", ["run_id"])


def read_steps(out: str | Path) -> pd.DataFrame:
    """The DataCollector model frames of a sweep folder (``collect_steps=True``): one row
    per run and ``collect()`` call, numbered by ``collection``, with the model ``time`` of
    that call (equal to the step count for step-driven models)."""
    return _read(out, "steps", ["run_id", "collection"])


def read_agents(out: str | Path) -> pd.DataFrame:
    """The DataCollector agent frames of a sweep folder (``collect_agents=True``): one row
    per run, ``collect()`` time and agent (``Step``, ``AgentID``, then the reporters)."""
    return _read(out, "agents", ["run_id"])


def _read(out: str | Path, sub: str, order: list[str]) -> pd.DataFrame:
    out = folder_path(out)
    manifest = read_manifest(out, required=True)
    if manifest["format"] == 1:
        frames = _read_format_1(out, sub)
    else:
        frames = _read_checked(out, manifest, sub)
    frames = [f for f in frames if len(f)]
    if not frames:
        return pd.DataFrame()
    df = pd.concat(_exact_columns(frames), ignore_index=True)
    return df.sort_values(order, kind="stable", ignore_index=True)


def _exact_columns(frames: list[pd.DataFrame]) -> list[pd.DataFrame]:
    """The frames, with a column whose files' types pandas would merge lossily (bools
    with numbers become numbers; integers past float64's exact range become floats) made
    an object column in each, so every value comes back as stored."""
    names = {name for f in frames for name in f.columns}
    for name in names:
        columns = [f[name] for f in frames if name in f.columns]
        if len({c.dtype for c in columns}) > 1 and not _merge_exactly(columns):
            for f in frames:
                if name in f.columns:
                    f[name] = f[name].astype(object)
    return frames


def _merge_exactly(columns: list[pd.Series]) -> bool:
    kinds = {c.dtype.kind for c in columns}
    if "b" in kinds or "u" in kinds:
        return False
    if "i" in kinds and "f" in kinds:
        return all(c.abs().max() <= 2**53 for c in columns if c.dtype.kind == "i")
    return True


def _read_checked(out: Path, manifest: dict, sub: str) -> list[pd.DataFrame]:
    try:
        design = Design.from_identity(manifest["identity"], manifest["replications"])
    except ValueError as exc:
        raise SweepFolderError(f"{str(out / MANIFEST)!r}: {exc}") from None
    frames = () if sub == "runs" else (sub,)
    layout = folder_layout(manifest)
    found = survey(out, design, manifest["digest"], check=frames, keep=frames, layout=layout)
    for finding in found.findings:  # a migration's files of the other layout: not data
        if finding.path.parent.name in ("runs", sub) and finding.kind != STAGED:
            warnings.warn(finding.line(), SweepDataWarning, stacklevel=4)
    if sub == "runs":
        return [_values(table_frame(c.table, c.meta), design) for c in found.chunks]
    return [table_frame(*c.kept[sub]) for c in found.chunks if sub in c.kept]


def _values(df: pd.DataFrame, design: Design) -> pd.DataFrame:
    """A runs frame whose parameter columns holding dataclasses or enums hold the values
    (today's classes, every row already checked against the design), not their cells."""
    names = {k for k, vs in design.params.items() if any(map(holds_class_value, vs))}
    for p in design.points or ():
        names |= {k for k, v in p.items() if holds_class_value(v)}
    n = design.n_points
    for name in sorted(names & set(df.columns)):
        values = [design.point(int(r) % n).get(name) for r in df.run_id]
        df[name] = pd.Series(values, dtype=object, index=df.index)
    return df


def _read_format_1(out: Path, sub: str) -> list[pd.DataFrame]:
    warnings.warn(
        f"{str(out)!r} was written in format 1: its files cannot be verified",
        SweepDataWarning,
        stacklevel=4,
    )
    frames = []
    for path in sorted((out / sub).glob("chunk-*.parquet")):
        try:
            frames.append(pd.read_parquet(io.BytesIO(read_chunk_bytes(path))))
        except (NotRegular, WrongSize) as exc:
            warnings.warn(f"left out {str(path)!r}: {exc}", SweepDataWarning, stacklevel=4)
    return frames


def resume_seed(out: str | Path) -> int | None:
    """The root seed stored in ``out``, if a sweep was started there."""
    m = read_manifest(out)
    if m is None:
        return None
    return m["seed"] if m["format"] == 1 else m["identity"]["seed"]
