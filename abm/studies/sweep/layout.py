"""Which layout a results folder holds (``abm folder FOLDER``), and migrating a layout-1
folder to this code's layout in place (``abm folder FOLDER --migrate``).

Layout 1 (folders without ``layout`` in ``sweep.json``) kept a parameter value holding a
dataclass or an enum as its ``repr`` in the runs cells; layout 2 keeps it as its codec
data (:mod:`abm.studies.sweep.codec`: its fields and schema version). The migration rewrites the
runs files only (the frame files hold no parameters; the folder keeps its identity and
digest), under the folder's lock: every new runs file is written beside the old ones and
flushed to disk, then ``sweep.json`` is replaced by one saying ``layout: 2`` (the one
commit point), then the old runs files are deleted. A kill before the commit leaves the
layout-1 folder (the new files are of another layout than the folder's: every reader
skips them, the next resume or migration deletes them); after it, the layout-2 folder
(the old files likewise).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from abm.studies.sweep.codec import LAYOUT, canonical, holds_class_value, old_repr
from abm.studies.sweep.design import FORMAT, Design
from abm.studies.sweep.storage import (
    FOREIGN,
    MANIFEST,
    STAGED,
    SweepFolderError,
    chunk_range,
    folder_layout,
    folder_lock,
    folder_path,
    named_file,
    read_manifest,
    survey,
    write_files,
    write_manifest,
)
from abm.studies.sweep.tables import JSON_COLUMNS, encode_arrow, to_json

#: Files that mark a study folder (its sweep folders are its subfolders holding sweep.json).
STUDIES = {
    "explore.json": "explore",
    "calibrate.json": "calibrate",
    "problem.json": "sensitivity",
    "search.json": "search",
    "check.json": "check",
}


@dataclass
class FolderInfo:
    """What one sweep folder holds: its layout, its runs and chunks."""

    path: Path
    layout: int | None  # None: format 1 (before identities)
    runs: int  # -1: not surveyed (the note says why)
    total: int
    chunks: int
    left_out: int
    note: str = ""

    def line(self) -> str:
        if self.layout is None:
            return f"{self.path}: format 1 (before sweep identities; read-only), {self.note}"
        now = "this code's" if self.layout == LAYOUT else f"migrate to {LAYOUT}: --migrate"
        if self.runs < 0:
            return f"{self.path}: layout {self.layout} ({now}); {self.note}"
        text = (
            f"{self.path}: layout {self.layout} ({now}); {self.runs} of {self.total} run(s) "
            f"stored in {self.chunks} chunk(s)"
        )
        if self.left_out:
            text += f"; {self.left_out} file(s) left out"
        return text + (f"; {self.note}" if self.note else "")


def study_kind(out: Path) -> str:
    """``sweep``, or the study (explore, calibrate, sensitivity) a folder holds."""
    for name, kind in STUDIES.items():
        if (out / name).is_file():
            return kind
    if (out / MANIFEST).is_file():
        return "sweep"
    raise SweepFolderError(
        f"{str(out)!r} holds no sweep ({MANIFEST}) nor study ({', '.join(STUDIES)})"
    )


def sweep_folders(out: Path) -> list[Path]:
    """The sweep folders of ``out``: itself, or a study's subfolders (one or two levels down,
    as a search's ``trials/<seed>/``) holding sweep.json."""
    if (out / MANIFEST).is_file():
        return [out]
    found = [*out.glob(f"*/{MANIFEST}"), *out.glob(f"*/*/{MANIFEST}")]  # a search's trials/*/
    return sorted(p.parent for p in found if p.is_file())


def describe(out: Any) -> FolderInfo:
    """The layout, runs and chunks of the sweep folder ``out``."""
    out = folder_path(out)
    m = read_manifest(out, required=True)
    if m["format"] != FORMAT:
        files = len(list((out / "runs").glob("chunk-*.parquet")))
        return FolderInfo(out, None, 0, 0, files, 0, f"{files} runs file(s)")
    design = _design(out, m)
    layout = folder_layout(m)
    try:
        found = survey(out, design, m["digest"], check=(), layout=layout)
    except SweepFolderError as exc:  # a layout-1 folder today's classes do not match
        return FolderInfo(out, layout, -1, design.n_runs, -1, 0, str(exc))
    runs = sum(len(c.rows) for c in found.chunks)
    left_out = [f for f in found.findings if f.kind != STAGED]
    return FolderInfo(out, layout, runs, design.n_runs, len(found.chunks), len(left_out))


def _design(out: Path, m: dict[str, Any]) -> Design:
    try:
        return Design.from_identity(m["identity"], m["replications"])
    except ValueError as exc:
        raise SweepFolderError(f"{str(out / MANIFEST)!r}: {exc}") from None


class _Written:
    """A value as a layout-1 folder wrote it: ``repr`` gives its stored text."""

    def __init__(self, text: str):
        self.text = text

    def __repr__(self) -> str:
        return self.text


def as_written(design: Design, identity: dict[str, Any]) -> Design:
    """``design`` with each value holding a dataclass or an enum replaced by the repr the
    code that wrote the folder gave it (:func:`~abm.studies.sweep.codec.old_repr` of its stored
    fields), to check layout-1 cells against."""

    def old(stored: Any, value: Any) -> Any:
        return _Written(old_repr(stored)) if holds_class_value(value) else value

    spec = identity["design"]
    if design.points is None:
        params = {
            k: [old(c, v) for c, v in zip(spec["params"][k], vs, strict=True)]
            for k, vs in design.params.items()
        }
        return dataclasses.replace(design, params=params)
    params = {k: [old(spec["fixed"][k], vs[0])] for k, vs in design.params.items()}
    points = [
        {k: old(s[k], v) for k, v in p.items()}
        for s, p in zip(spec["points"], design.points, strict=True)
    ]
    return dataclasses.replace(design, params=params, points=points)


def migrate(out: Any) -> int:
    """Rewrite the layout-1 sweep folder ``out`` to layout 2 in place, atomically (see the
    module's docstring); returns the number of runs files rewritten (0: already layout 2,
    leftovers of an interrupted migration deleted). Refuses (one line, nothing changed) a
    folder whose cells are not what its stored design gives."""
    out = folder_path(out)
    m = read_manifest(out, required=True)
    if m["format"] != FORMAT:
        raise SweepFolderError(
            f"{str(out)!r} was written in format {m['format']} (before sweep identities): "
            "it cannot be migrated; use a new folder"
        )
    design = _design(out, m)
    with folder_lock(out):
        layout = folder_layout(m)
        if layout == LAYOUT:
            _delete_staged(out, design, m["digest"])
            return 0
        found = survey(out, as_written(design, m["identity"]), m["digest"], check=(), layout=1)
        for finding in found.findings:
            if finding.kind == FOREIGN:
                raise SweepFolderError(f"cannot migrate {str(out)!r}: {finding.line()}")
            if finding.kind == STAGED:  # an earlier migration's, killed before its commit
                finding.path.unlink(missing_ok=True)
        for chunk in found.chunks:
            write_files(out, [_layout_2(chunk, design)])
        write_manifest(out, m | {"layout": LAYOUT})  # the commit
        for chunk in found.chunks:
            chunk.path.unlink(missing_ok=True)
    return len(found.chunks)


def _delete_staged(out: Path, design: Design, digest: str) -> None:
    for finding in survey(out, design, digest, check=(), layout=LAYOUT).findings:
        if finding.kind == STAGED:
            finding.path.unlink(missing_ok=True)


def _layout_2(chunk: Any, design: Design) -> tuple[str, str, bytes]:
    """A layout-1 runs file as layout 2: the parameter columns holding dataclasses or enums
    as the JSON of their codec data; every other column and the frame files as they were."""
    import pyarrow as pa

    table, meta = chunk.table, dict(chunk.meta)
    as_json = set(meta.get(JSON_COLUMNS, ()))
    points = [design.point(r % design.n_points) for r in table.column("run_id").to_pylist()]
    for name in {k for p in points for k, v in p.items() if holds_class_value(v)}:
        texts = [to_json(canonical(p.get(name), version=True)) for p in points]
        at = table.column_names.index(name)
        table = table.set_column(at, name, pa.array(texts, pa.string()))
        as_json.add(name)
    meta |= {"layout": LAYOUT} | ({JSON_COLUMNS: sorted(as_json)} if as_json else {})
    return named_file("runs", *chunk_range(chunk.path), encode_arrow(table, meta))
