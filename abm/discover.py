"""Scenario discovery: the boxes of parameters and readings where a condition holds (the
patient rule induction method, EMA Workbench's ``ema_workbench.analysis.prim``), over the
cases of an ``abm explore`` folder (one case per reading), an ``abm sensitivity`` folder
(one per run) or an ``abm calibrate`` folder (one per simulation, the prior sample and
every generation, rejected ones included).

The condition is a pandas expression over the folder's columns (``DataFrame.eval``); by
default "every table consistent with the paper": ``p_<table> >= 0.05`` for every table
the folder scores (explore and calibrate; a sensitivity folder has no tables and needs
``--condition``). PRIM peels the box of all cases step by step, each step trading
coverage (the share of the cases of interest inside the box) for density (the share of
the box's cases that are of interest); the trade-off of each box is written whole, and the
box reported is the densest step with at least ``min_coverage`` coverage. Further boxes
are found on the cases the earlier boxes leave out.
"""

from __future__ import annotations

import json
import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from abm.atomic import save_figure, write_atomic
from abm.explore import ALPHA, EXPLORE

BOXES = "discover_boxes.csv"
TRADEOFF = "discover_tradeoff.csv"
FIGURE = "discover.png"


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


def cases(folder: Path) -> tuple[str, pd.DataFrame, list[str], str | None]:
    """The folder's kind, its cases (one row each), the columns PRIM may restrict and the
    default condition (None where there is none)."""
    from abm.calibrate import CONFIG, SIMULATIONS

    if (folder / CONFIG).exists():
        config = json.loads((folder / CONFIG).read_text())
        files = sorted((folder / SIMULATIONS).glob("*.csv"))
        if not files:
            raise ValueError(f"folder {str(folder)!r}: the calibration holds no simulations yet")
        df = pd.concat([pd.read_csv(f) for f in files], ignore_index=True)
        ids = [r[0] for r in config["readings"]]
        df["reading"] = [f"reading {ids[int(m)]}" for m in df["model"]]
        params = [c for c in df.columns if c.startswith("param.")]
        df = df.rename(columns={c: c.removeprefix("param.") for c in params})
        x_cols = [c.removeprefix("param.") for c in params] + (["reading"] if len(ids) > 1 else [])
        return "calibrate", df, x_cols, _tables_condition(df)
    if (folder / EXPLORE).exists():
        df = pd.read_csv(folder / EXPLORE)
        cols = list(df.columns)
        start = cols.index("reading") + 1
        end = next(i for i, c in enumerate(cols) if f"se_{c}" in df.columns)
        x_cols = cols[start:end]
        for c in x_cols:
            if not pd.api.types.is_numeric_dtype(df[c]) or pd.api.types.is_bool_dtype(df[c]):
                df[c] = df[c].astype(str)
        return "explore", df, x_cols, _tables_condition(df)
    if (folder / "problem.json").exists():
        from abm.sweep import read_results

        try:
            problem = json.loads((folder / "problem.json").read_text())
            names = [f["name"] for f in problem["factors"]]
        except (ValueError, KeyError, TypeError) as exc:
            raise ValueError(
                f"folder {str(folder)!r}: problem.json cannot be read ({exc})"
            ) from None
        runs = read_results(folder / "runs")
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
    raise ValueError(
        f"folder {str(folder)!r} is not an abm explore ({EXPLORE}), sensitivity "
        "(problem.json) or calibrate (calibrate.json) folder"
    )


def _field(value, name: str) -> float:
    if isinstance(value, str):  # a dict cell is stored as its repr
        import ast

        try:
            value = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            return math.nan
    return float(value[name]) if isinstance(value, dict) else math.nan


def _tables_condition(df: pd.DataFrame) -> str | None:
    tables = [c for c in df.columns if c.startswith("p_") and f"chi2_{c[2:]}" in df.columns]
    if not tables:
        return None
    return " and ".join(f"`{c}` >= {ALPHA:g}" for c in tables)


def run_discover(
    folder: str | Path,
    *,
    condition: str | None = None,
    boxes: int = 3,
    min_coverage: float = 0.5,
) -> DiscoverResult:
    """PRIM over a folder's cases; writes the boxes, the trade-off curves and a figure."""
    from abm.validation import check_int, check_number

    folder = Path(folder)
    boxes = check_int("boxes", boxes, low=1, high=20)
    min_coverage = check_number("min_coverage", min_coverage, low=0.0, high=1.0)
    kind, df, x_cols, default = cases(folder)
    condition = condition or default
    if condition is None:
        raise ValueError(
            f"a {kind} folder scores no tables: give --condition, a pandas expression over its "
            f"columns (e.g. '{_example(df, x_cols)}')"
        )
    if not x_cols:
        raise ValueError(f"folder {str(folder)!r} has no parameters or choices to restrict")
    try:
        y = df.eval(condition)
    except Exception as exc:  # pandas raises many kinds for a bad expression
        raise ValueError(f"--condition {condition!r}: {type(exc).__name__}: {exc}") from None
    y = np.asarray(y)
    if y.dtype != bool or y.shape != (len(df),):
        raise ValueError(f"--condition {condition!r} must give True or False per case")
    x = df[x_cols].copy()
    for c in x_cols:
        if pd.api.types.is_bool_dtype(x[c]) or not pd.api.types.is_numeric_dtype(x[c]):
            x[c] = x[c].astype(str)
        else:
            x[c] = x[c].astype(float)
    tradeoff, found, rows = find_boxes(x, y, boxes, min_coverage)
    result = DiscoverResult(
        kind, condition, len(df), int(y.sum()), pd.DataFrame(rows), tradeoff, found,
        [folder / BOXES, folder / TRADEOFF, folder / FIGURE],
    )  # fmt: skip
    write_atomic(folder / BOXES, lambda tmp: result.boxes.to_csv(tmp, index=False))
    write_atomic(folder / TRADEOFF, lambda tmp: tradeoff.to_csv(tmp, index=False))
    _figure(result, folder / FIGURE)
    return result


def _example(df: pd.DataFrame, x_cols: list[str]) -> str:
    from abm.sensitivity import BOOKKEEPING

    numeric = [
        c for c in df.select_dtypes("number").columns
        if c not in x_cols and c not in BOOKKEEPING and df[c].nunique() > 1
    ]  # fmt: skip
    name = next(iter(numeric), "metric")
    return f"{name} < {df[name].median():.3g}" if name in df else "metric < 1"


def find_boxes(
    x: pd.DataFrame, y: np.ndarray, boxes: int, min_coverage: float
) -> tuple[pd.DataFrame, list[int], list[dict]]:
    """Up to ``boxes`` PRIM boxes: the whole trade-off of each, and per box the densest
    step with coverage >= ``min_coverage`` (one row per restricted dimension)."""
    import warnings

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
