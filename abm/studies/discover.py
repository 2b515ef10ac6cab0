"""Scenario discovery: the boxes of parameters and readings where a condition holds (the
patient rule induction method, EMA Workbench's ``ema_workbench.analysis.prim``), over the
cases of an ``abm explore`` folder (one case per reading), an ``abm sensitivity`` folder
(one per run) or an ``abm calibrate`` folder (one per simulation, the prior sample and
every generation, rejected ones included).

The condition is parsed by the small grammar of :mod:`abm.studies.condition` (comparisons of the
folder's columns with values, ``and``/``or``/``not``; never ``eval``-ed); by default "every
table consistent with the paper": ``p_<table> >= 0.05`` for every table the folder scores
(explore and calibrate; a sensitivity folder has no tables and needs ``--condition``),
built as data from the folder's column names. PRIM peels the box of all cases step by step,
each step trading coverage (the share of the cases of interest inside the box) for density
(the share of the box's cases that are of interest); the trade-off of each box is written
whole, and the box reported is the densest step with at least ``min_coverage`` coverage.
Further boxes are found on the cases the earlier boxes leave out, while any case of
interest is left.

A results folder is data: its files are opened only when they are regular files (a FIFO or
a device named like one is refused, never waited on), and a file that is empty, damaged,
truncated or of another kind is refused in one line naming it (:class:`FolderError`).
"""

from __future__ import annotations

import csv
import io
import json
import logging
import math
import os
import stat
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from abm.core.atomic import save_figure, write_atomic
from abm.core.errors import UsageError
from abm.core.lock import folder_lock
from abm.studies.condition import Condition, all_of, parse_condition, show_name
from abm.studies.explore import ALPHA, EXPLORE

BOXES = "discover_boxes.csv"
TRADEOFF = "discover_tradeoff.csv"
FIGURE = "discover.png"
#: Largest file of a results folder read (bytes).
MAX_FILE_BYTES = 2**30


class FolderError(UsageError):
    """A results folder, or a file in it, that cannot be read as the kind it claims to be
    (one line naming the file and what is wrong; exit code 2)."""


@dataclass
class DiscoverResult:
    kind: str
    condition: str
    n_cases: int
    n_interest: int
    #: one row per box and restricted dimension: limits, coverage, density, mass
    boxes: pd.DataFrame
    tradeoff: pd.DataFrame
    boxes_found: list[int]
    files: list[Path]


def _folder_of_cases(folder: Path) -> Path:
    """``folder``, checked to be a folder (FolderError in one line otherwise)."""
    folder = Path(folder)
    try:
        info = folder.stat()
    except OSError as exc:
        raise FolderError(f"folder {str(folder)!r}: {exc.strerror}") from None
    if not stat.S_ISDIR(info.st_mode):
        raise FolderError(f"{str(folder)!r} is {_kind(info.st_mode)}, not a folder")
    return folder


def cases(folder: Path) -> tuple[str, pd.DataFrame, list[str], Condition | None]:
    """The folder's kind, its cases (one row each), the columns PRIM may restrict and the
    default condition (None where there is none)."""
    from abm.studies.calibrate import CONFIG

    folder = _folder_of_cases(folder)
    if _present(folder / CONFIG):
        return _calibrate_cases(folder)
    if _present(folder / EXPLORE):
        return _explore_cases(folder / EXPLORE)
    if _present(folder / "problem.json"):
        return _sensitivity_cases(folder)
    raise FolderError(
        f"folder {str(folder)!r} is not an abm explore ({EXPLORE}), sensitivity "
        "(problem.json) or calibrate (calibrate.json) folder"
    )


def _present(path: Path) -> bool:
    return os.path.lexists(path)


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket"), (stat.S_ISREG, "a file")):  # fmt: skip
        if test(mode):
            return name
    return "not a regular file"


def read_bytes(path: Path) -> bytes:
    """The bytes of a regular file, or :class:`FolderError`. Anything else (missing, a
    folder, a FIFO, a device, a socket) is refused from its ``stat`` before it is opened,
    and the file is opened without blocking and checked again."""
    try:
        before = os.stat(path)
    except OSError as exc:
        raise FolderError(f"{str(path)!r}: {exc.strerror}") from None
    if not stat.S_ISREG(before.st_mode):
        raise FolderError(f"{str(path)!r} is {_kind(before.st_mode)}, not a file")
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOCTTY", 0))
    except OSError as exc:
        raise FolderError(f"{str(path)!r} cannot be opened: {exc.strerror}") from None
    with os.fdopen(fd, "rb") as f:
        mode = os.fstat(f.fileno()).st_mode
        if not stat.S_ISREG(mode):  # replaced between the stat and the open
            raise FolderError(f"{str(path)!r} is {_kind(mode)}, not a file")
        try:
            data = f.read(MAX_FILE_BYTES + 1)
        except OSError as exc:
            raise FolderError(f"{str(path)!r} cannot be read: {exc.strerror}") from None
    if len(data) > MAX_FILE_BYTES:
        raise FolderError(f"{str(path)!r} is larger than {MAX_FILE_BYTES >> 30} GiB")
    return data


def _read_text(path: Path) -> str:
    data = read_bytes(path)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise FolderError(
            f"{str(path)!r} is not a text file (byte {exc.start} is not UTF-8)"
        ) from None
    if "\0" in text:
        raise FolderError(f"{str(path)!r} is not a text file (it holds NUL bytes)")
    return text


def read_json(path: Path) -> Any:
    """A JSON file of a results folder, or :class:`FolderError`."""
    text = _read_text(path)
    try:
        return json.loads(text)
    except (ValueError, RecursionError) as exc:
        raise FolderError(f"{str(path)!r} is not JSON ({_short(exc)})") from None


def read_csv(path: Path) -> pd.DataFrame:
    """A CSV file of a results folder with a header and one field per column on every
    line, or :class:`FolderError` (an empty file, a header naming a column twice or not
    at all, a line with too few or too many fields: a truncated or damaged file)."""
    text = _read_text(path)
    if not text.strip():
        raise FolderError(f"{str(path)!r} is empty")
    reader = csv.reader(io.StringIO(text))
    try:
        header = next(reader)
        if not header or any(not name.strip() for name in header):
            raise FolderError(f"{str(path)!r}: its header names a column with no name")
        seen: set[str] = set()
        for name in header:
            if name in seen:
                raise FolderError(f"{str(path)!r}: its header names column {name!r} twice")
            seen.add(name)
        for row in reader:
            if row and len(row) != len(header):
                raise FolderError(
                    f"{str(path)!r}: line {reader.line_num} has {len(row)} fields, the "
                    f"header {len(header)} (a truncated or damaged file)"
                )
    except csv.Error as exc:
        raise FolderError(f"{str(path)!r} is not a CSV file ({_short(exc)})") from None
    try:
        return pd.read_csv(io.StringIO(text))
    except (ValueError, pd.errors.ParserError) as exc:
        raise FolderError(f"{str(path)!r} is not a CSV file ({_short(exc)})") from None


def _short(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text if len(text) <= 120 else text[:117] + "..."


def _explore_cases(path: Path) -> tuple[str, pd.DataFrame, list[str], Condition | None]:
    df = read_csv(path)
    cols = [str(c) for c in df.columns]
    if "reading" not in cols:
        raise FolderError(f"{str(path)!r} has no 'reading' column: not an abm explore table")
    start = cols.index("reading") + 1
    end = next((i for i in range(start, len(cols)) if f"se_{cols[i]}" in cols), None)
    if end is None:
        raise FolderError(
            f"{str(path)!r} has no metric columns (a column X beside its se_X): not an abm "
            "explore table"
        )
    if df.empty:
        raise FolderError(f"{str(path)!r} holds no readings (a header only)")
    x_cols = cols[start:end]
    for c in x_cols:
        if not pd.api.types.is_numeric_dtype(df[c]) or pd.api.types.is_bool_dtype(df[c]):
            df[c] = df[c].astype(str)
    _check_numbers(path, df, _table_columns(df))
    return "explore", df, x_cols, _tables_condition(df)


def _check_numbers(path: Path, df: pd.DataFrame, columns: list[str]) -> None:
    """Refuse a column of scores that holds something other than numbers."""
    for c in columns:
        if pd.api.types.is_numeric_dtype(df[c]) and not pd.api.types.is_bool_dtype(df[c]):
            continue
        values = pd.to_numeric(df[c], errors="coerce")
        bad = df[c][values.isna() & df[c].notna()]
        cell = bad.iloc[0] if len(bad) else df[c].iloc[0]
        line = int(bad.index[0]) + 2 if len(bad) else 2
        raise FolderError(
            f"{str(path)!r}: column {c!r} holds {_short_value(cell)} on line {line}, not a number"
        )


def _short_value(value: object) -> str:
    text = repr(value.item() if isinstance(value, np.generic) else value)
    return text if len(text) <= 40 else text[:37] + "..."


def _calibrate_cases(folder: Path) -> tuple[str, pd.DataFrame, list[str], Condition | None]:
    from abm.studies.calibrate import CONFIG, SIMULATIONS

    config = read_json(folder / CONFIG)
    readings = config.get("readings") if isinstance(config, dict) else None
    if (
        not isinstance(readings, list)
        or not readings
        or not all(isinstance(r, list) and r for r in readings)
    ):
        raise FolderError(
            f"{str(folder / CONFIG)!r}: 'readings' is not a list of readings (not an abm "
            "calibrate folder, or a damaged one)"
        )
    ids = [r[0] for r in readings]
    sims = folder / SIMULATIONS
    if _present(sims) and not sims.is_dir():
        raise FolderError(f"{str(sims)!r} is {_kind(os.lstat(sims).st_mode)}, not a folder")
    files = sorted(sims.glob("*.csv")) if sims.is_dir() else []
    if not files:
        raise FolderError(f"folder {str(folder)!r}: the calibration holds no simulations yet")
    frames = []
    for path in files:
        df = read_csv(path)
        if "model" not in df.columns:
            raise FolderError(f"{str(path)!r} has no 'model' column: not a calibration's table")
        model = pd.to_numeric(df["model"], errors="coerce")
        bad = model.isna() | (model % 1 != 0) | (model < 0) | (model >= len(ids))
        if bad.any():
            i = int(np.flatnonzero(bad.to_numpy())[0])
            raise FolderError(
                f"{str(path)!r}: model {_short_value(df['model'].iloc[i])} on line {i + 2} "
                f"is none of the {len(ids)} reading(s) of {CONFIG} (0 to {len(ids) - 1})"
            )
        df["model"] = model.astype(int)
        _check_numbers(path, df, _table_columns(df))
        frames.append(df)
    df = pd.concat(frames, ignore_index=True)
    df["reading"] = [f"reading {ids[m]}" for m in df["model"]]
    params = [c for c in df.columns if str(c).startswith("param.")]
    renamed = {c: c.removeprefix("param.") for c in params}
    clash = sorted(set(renamed.values()) & (set(df.columns) - set(params)))
    if clash:
        raise FolderError(
            f"folder {str(sims)!r}: column {clash[0]!r} is also a parameter (param.{clash[0]})"
        )
    df = df.rename(columns=renamed)
    x_cols = list(renamed.values()) + (["reading"] if len(ids) > 1 else [])
    return "calibrate", df, x_cols, _tables_condition(df)


def _sensitivity_cases(folder: Path) -> tuple[str, pd.DataFrame, list[str], Condition | None]:
    from abm.studies.sweep import read_results

    problem = read_json(folder / "problem.json")
    factors = problem.get("factors") if isinstance(problem, dict) else None
    if not isinstance(factors, list) or not all(
        isinstance(f, dict) and isinstance(f.get("name"), str) for f in factors
    ):
        raise FolderError(
            f"{str(folder / 'problem.json')!r}: 'factors' is not a list of named factors (not "
            "an abm sensitivity folder, or a damaged one)"
        )
    names = [f["name"] for f in factors]
    runs_dir = folder / "runs"
    _check_tree(runs_dir)
    try:
        with warnings.catch_warnings(record=True) as caught:  # damaged chunks left out
            warnings.simplefilter("always")
            runs = read_results(runs_dir)
    except (OSError, ValueError, KeyError, TypeError, IndexError, AttributeError) as exc:
        raise FolderError(
            f"{str(runs_dir)!r} cannot be read: {type(exc).__name__}: {_short(exc)}"
        ) from None
    if "status" not in runs.columns or not (runs.status == "ok").any():
        damaged = f" ({len(caught)} damaged: {_short(caught[0].message)})" if caught else ""
        raise FolderError(f"{str(runs_dir)!r} holds no finished run{damaged}")
    for w in caught:  # some runs are read: say what was left out, as read_results does
        warnings.warn(w.message, w.category, stacklevel=2)
    runs = runs[runs.status == "ok"].reset_index(drop=True)
    x_cols = []
    for name in names:
        top, _, fld = name.partition(".")
        if name in runs:
            x_cols.append(name)
        elif fld and top in runs:
            runs[name] = [_field(v, fld) for v in runs[top]]
            x_cols.append(name)
    return "sensitivity", runs, x_cols, None


def _check_tree(root: Path) -> None:
    """Refuse a folder that is missing or holds anything but folders and regular files
    (a FIFO would block its reader), before a reader opens any file in it."""
    _folder_of_cases(root)
    for here, dirs, files in os.walk(root):
        for name in files + dirs:
            path = Path(here) / name
            try:
                mode = path.stat().st_mode
            except OSError as exc:
                raise FolderError(f"{str(path)!r}: {exc.strerror}") from None
            if not (stat.S_ISREG(mode) or stat.S_ISDIR(mode)):
                raise FolderError(f"{str(path)!r} is {_kind(mode)}, not a file")


def _field(value, name: str) -> float:
    if isinstance(value, str):  # a dict cell is stored as its repr
        import ast

        try:
            value = ast.literal_eval(value)
        except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
            return math.nan
    if not isinstance(value, dict):
        return math.nan
    try:
        return float(value[name])
    except (KeyError, TypeError, ValueError, OverflowError):
        return math.nan


def _table_columns(df: pd.DataFrame) -> list[str]:
    """The per-table p-values the folder scores (``p_<table>`` beside ``chi2_<table>``)."""
    names = {str(c) for c in df.columns}
    return [str(c) for c in df.columns if str(c).startswith("p_") and f"chi2_{str(c)[2:]}" in names]


def _tables_condition(df: pd.DataFrame) -> Condition | None:
    """Every table consistent with the paper, as data: (column, ">=", ALPHA) per table."""
    tables = _table_columns(df)
    return all_of([(c, ">=", ALPHA) for c in tables]) if tables else None


def run_discover(
    folder: str | Path,
    *,
    condition: str | None = None,
    boxes: int = 3,
    min_coverage: float = 0.5,
) -> DiscoverResult:
    """PRIM over a folder's cases; writes the boxes, the trade-off curves and a figure.

    ``condition`` follows the grammar of :mod:`abm.studies.condition`; it is parsed before the
    folder is read, so a refused condition costs nothing."""
    from abm.core.validation import check_int, check_number

    folder = Path(folder)
    boxes = check_int("boxes", boxes, low=1, high=20)
    min_coverage = check_number("min_coverage", min_coverage, low=0.0, high=1.0)
    parsed = None if condition is None else parse_condition(condition)
    _folder_of_cases(folder)  # one line for a missing folder or a file, before any lock
    # one writer at a time, and never while a study still writes the folder (a half-stored
    # simulations/ would give another box)
    with folder_lock(folder, "discover"):
        return _discover(folder, parsed, boxes, min_coverage)


def _discover(
    folder: Path, parsed: Condition | None, boxes: int, min_coverage: float
) -> DiscoverResult:
    kind, df, x_cols, default = cases(folder)
    parsed = parsed or default
    if parsed is None:
        raise UsageError(
            f"a {kind} folder scores no tables: give --condition, comparisons of its "
            f"columns (e.g. '{_example(df, x_cols)}')"
        )
    if not x_cols:
        raise FolderError(f"folder {str(folder)!r} has no parameters or choices to restrict")
    if len(df) < 2:
        raise FolderError(f"folder {str(folder)!r} holds {len(df)} case(s); PRIM needs two or more")
    y = parsed.evaluate(df)
    x = df[x_cols].copy()
    for c in x_cols:
        if x[c].isna().any():
            raise FolderError(
                f"folder {str(folder)!r}: {int(x[c].isna().sum())} case(s) have no value of {c!r}"
            )
        if pd.api.types.is_bool_dtype(x[c]) or not pd.api.types.is_numeric_dtype(x[c]):
            x[c] = x[c].astype(str)
        else:
            x[c] = x[c].astype(float)
    tradeoff, found, rows = find_boxes(x, y, boxes, min_coverage)
    result = DiscoverResult(
        kind, parsed.text, len(df), int(y.sum()), pd.DataFrame(rows), tradeoff, found,
        [folder / BOXES, folder / TRADEOFF, folder / FIGURE],
    )  # fmt: skip
    write_atomic(folder / BOXES, lambda tmp: result.boxes.to_csv(tmp, index=False))
    write_atomic(folder / TRADEOFF, lambda tmp: tradeoff.to_csv(tmp, index=False))
    _figure(result, folder / FIGURE)
    return result


def _example(df: pd.DataFrame, x_cols: list[str]) -> str:
    from abm.studies.sensitivity import BOOKKEEPING

    numeric = [
        c for c in df.select_dtypes("number").columns
        if c not in x_cols and c not in BOOKKEEPING and df[c].nunique() > 1
    ]  # fmt: skip
    name = next(iter(numeric), None)
    return f"{show_name(str(name))} < {df[name].median():.3g}" if name is not None else "metric < 1"


def find_boxes(
    x: pd.DataFrame, y: np.ndarray, boxes: int, min_coverage: float
) -> tuple[pd.DataFrame, list[int], list[dict]]:
    """Up to ``boxes`` PRIM boxes, while a case of interest is left outside the earlier
    ones: the whole trade-off of each, and per box the densest step with coverage >=
    ``min_coverage`` (one row per restricted dimension)."""
    with warnings.catch_warnings():  # "ipyparallel not installed": not used here
        warnings.simplefilter("ignore", UserWarning)
        from ema_workbench.analysis import prim

    logging.getLogger("EMA").setLevel(logging.WARNING)
    if not y.any():
        return pd.DataFrame(columns=["box", "step", "coverage", "density", "mass"]), [], []
    with warnings.catch_warnings():  # EMA's own use of a deprecated pandas keyword
        warnings.simplefilter("ignore", FutureWarning)
        warnings.simplefilter("ignore", DeprecationWarning)
        p = prim.Prim(x, y.astype(int), peel_alpha=0.05, mass_min=0.05)
    trade, found, rows = [], [], []
    for b in range(1, boxes + 1):
        box = p.find_box()
        if box is None:
            break
        traj = box.peeling_trajectory.reset_index(drop=True)
        if not (traj.coverage > 0).any():  # no case of interest left outside earlier boxes
            break
        ok = traj[traj.coverage >= min_coverage]
        step = int(ok.density.idxmax()) if len(ok) else 0
        box.select(step)
        for i, r in traj.iterrows():
            trade.append({"box": b, "step": int(i), "coverage": r.coverage, "density": r.density,
                          "mass": r["mass"], "res_dim": int(r.res_dim),
                          "selected": int(i) == step})  # fmt: skip
        sel = traj.iloc[step]
        if int(sel.res_dim) == 0:  # the whole remaining space: no box
            break
        lims = box.box_lims[step]
        init = p.box_init
        restricted = [c for c in lims.columns if not _same(lims[c], init[c])]
        base = {"box": b, "step": step, "coverage": sel.coverage, "density": sel.density,
                "mass": sel["mass"]}  # fmt: skip
        for c in restricted:
            row = dict(base, parameter=c, low=math.nan, high=math.nan, values="")
            lo, hi = lims[c].iloc[0], lims[c].iloc[1]
            if isinstance(lo, set):
                row["values"] = "|".join(sorted(map(str, lo)))
            else:
                row["low"], row["high"] = float(lo), float(hi)
            rows.append(row)
        found.append(b)
        if sel.density <= 0 or not np.isfinite(sel.density):
            break
    return pd.DataFrame(trade), found, rows


def _same(a: pd.Series, b: pd.Series) -> bool:
    return all(
        (x == y) if isinstance(x, set) else bool(np.isclose(float(x), float(y)))
        for x, y in zip(a, b, strict=True)
    )


def _figure(result: DiscoverResult, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 4))
    t = result.tradeoff
    for b, d in t.groupby("box") if len(t) else []:
        ax.plot(d.coverage, d.density, "-o", ms=3, label=f"box {b}")
        s = d[d.selected]
        ax.plot(s.coverage, s.density, "k*", ms=12)
    ax.set_xlabel("coverage")
    ax.set_ylabel("density")
    ax.set_xlim(0, 1.02)
    ax.set_ylim(0, 1.02)
    ax.set_title(f"PRIM trade-off ({result.n_interest} of {result.n_cases} cases of interest)")
    if len(t):
        ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, dpi=100)
    plt.close(fig)
