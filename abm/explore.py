"""Which reading of a paper reproduces which of its numbers: a full factorial over a
scenario's documented reading choices, each reading scored against the published numbers.

A scenario describes its reading space in an :class:`ExploreSpec` (advertised in the
``abm.explore`` entry-point group, so the framework imports no scenario): the choices and
their options, how a choice becomes model parameters, the conditions the paper's numbers
were measured under (N = 10 / 20 / 50 robots, a shot model, ...) and the numbers themselves
as :class:`Target` s, each with the standard error of the paper's own value.

The distance of a reading to one number is ``z = |ours - paper| / se_paper``, with ``ours``
the mean over the replications at the target's condition (so z = 2 is "two of the paper's
standard errors away"). A table's score is the root mean square of its numbers' z; the
combined score is the mean of the table scores, so that each table weighs the same however
many numbers it has. Lower is better; a score below about 2 means the reading reproduces
the table within the paper's own uncertainty.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from abm.atomic import write_atomic
from abm.validation import check_bool, check_int

if TYPE_CHECKING:
    from abm.sweep import SweepSummary

GROUP = "abm.explore"
EXPLORE = "explore.csv"


@dataclass(frozen=True)
class Target:
    """One published number: ``metric`` averaged over runs at ``condition`` should be
    ``paper``, whose standard error is ``se`` (e.g. the paper's sd / sqrt(its runs))."""

    table: str
    label: str
    metric: str
    paper: float
    se: float
    condition: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not (self.se > 0 and math.isfinite(self.se)):
            raise ValueError(f"target {self.label}: se must be a positive number; got {self.se}")


@dataclass(frozen=True)
class ExploreSpec:
    """A scenario's reading space and the paper's numbers to score it against."""

    scenario: str
    #: choice name -> its options (the factorial is over these)
    choices: Mapping[str, Sequence[Any]]
    #: a reading (choice name -> option) -> model parameters
    to_params: Callable[[dict[str, Any]], dict[str, Any]]
    targets: Sequence[Target]
    #: parameters fixed for every run (e.g. a smaller collection period)
    fixed: Mapping[str, Any] = field(default_factory=dict)
    replications: int = 10
    #: ``max_steps`` handed to each run (None: the model's own cap)
    max_steps: int | None = None
    #: a reading -> False to leave it out (e.g. options that only matter together)
    keep: Callable[[dict[str, Any]], bool] | None = None
    #: the results table -> the same with derived metric columns the targets name
    derive: Callable[[pd.DataFrame], pd.DataFrame] | None = None
    notes: str = ""

    def readings(self) -> list[dict[str, Any]]:
        """Every kept combination of the choices, last choice varying fastest."""
        names = list(self.choices)
        out = [
            dict(zip(names, combo, strict=True))
            for combo in itertools.product(*self.choices.values())
        ]
        return [r for r in out if self.keep is None or self.keep(r)]

    def conditions(self) -> list[dict[str, Any]]:
        """The distinct conditions of the targets, in first-seen order."""
        seen: dict[str, dict[str, Any]] = {}
        for t in self.targets:
            seen.setdefault(repr(sorted(t.condition.items())), dict(t.condition))
        return list(seen.values())

    def points(self) -> tuple[list[dict[str, Any]], list[tuple[int, int]]]:
        """The sweep's design points and, for each, (reading index, condition index)."""
        pts, index = [], []
        for r, reading in enumerate(self.readings()):
            params = self.to_params(dict(reading))
            for c, cond in enumerate(self.conditions()):
                pts.append({**self.fixed, **params, **cond})
                index.append((r, c))
        return pts, index


def load_spec(scenario: str, *, quick: bool = False) -> ExploreSpec:
    """The ExploreSpec a scenario advertises (``abm.explore`` entry point)."""
    eps = {ep.name: ep for ep in entry_points(group=GROUP)}
    if scenario not in eps:
        accepted = ", ".join(sorted(eps)) or "(none installed)"
        raise ValueError(f"scenario must be one of {accepted} for explore; got {scenario!r}")
    return eps[scenario].load()(quick=quick)


def score(spec: ExploreSpec, runs: pd.DataFrame, n_points: int) -> pd.DataFrame:
    """One row per reading: its choices, the mean of each compared number, per-table scores
    (``score_<table>``) and the combined ``score``, ranked best first.

    ``runs`` is the sweep's results table; run ``i`` belongs to design point
    ``i % n_points`` (the sweep engine puts replications outermost).
    """
    _, index = spec.points()
    conditions = spec.conditions()
    ok = runs[runs.status == "ok"]
    if spec.derive is not None and len(ok):
        ok = spec.derive(ok)
    point = (ok.run_id % n_points).to_numpy()
    reading_of = np.array([r for r, _ in index])[point]
    cond_of = np.array([c for _, c in index])[point]
    rows = []
    tables = list(dict.fromkeys(t.table for t in spec.targets))
    for r, reading in enumerate(spec.readings()):
        row: dict[str, Any] = {"reading": r, **reading}
        z_by_table: dict[str, list[float]] = {t: [] for t in tables}
        for t in spec.targets:
            c = conditions.index(dict(t.condition))
            sel = (reading_of == r) & (cond_of == c)
            values = ok.loc[sel, t.metric].to_numpy(dtype=float) if t.metric in ok else []
            values = np.asarray(values, dtype=float)
            values = values[np.isfinite(values)]
            mean = float(values.mean()) if len(values) else math.nan
            row[t.label] = mean
            z_by_table[t.table].append(abs(mean - t.paper) / t.se if len(values) else math.inf)
        for table, zs in z_by_table.items():
            row[f"score_{_slug(table)}"] = math.sqrt(float(np.mean(np.square(zs))))
        row["score"] = float(np.mean([row[f"score_{_slug(t)}"] for t in tables]))
        row["runs"] = int((reading_of == r).sum())
        rows.append(row)
    df = pd.DataFrame(rows).sort_values("score", kind="stable", ignore_index=True)
    df.insert(0, "rank", np.arange(1, len(df) + 1))
    return df


def paper_row(spec: ExploreSpec) -> dict[str, float]:
    """The paper's own numbers under the column names :func:`score` uses."""
    return {t.label: t.paper for t in spec.targets}


def _slug(table: str) -> str:
    return "".join(ch if ch.isalnum() else "_" for ch in table.lower()).strip("_")


@dataclass
class ExploreResult:
    """What :func:`run_explore` wrote; ``summary`` is the sweep's (this call's runs and the
    failures stored in the folder)."""

    out: Path
    spec: ExploreSpec
    table: pd.DataFrame
    n_runs: int
    summary: SweepSummary

    @property
    def failed(self) -> int:
        """Failed runs in the folder: this call's and those stored by earlier calls."""
        return self.summary.failed + self.summary.stored_failed

    @property
    def tables(self) -> list[str]:
        return list(dict.fromkeys(t.table for t in self.spec.targets))

    def best(self, table: str | None = None, n: int = 3) -> pd.DataFrame:
        """The ``n`` best readings for one table (or combined)."""
        key = "score" if table is None else f"score_{_slug(table)}"
        return self.table.sort_values(key, kind="stable").head(n)


def run_explore(
    scenario: str,
    out: str | Path,
    *,
    quick: bool = False,
    replications: int | None = None,
    seed: int = 0,
    spec: ExploreSpec | None = None,
    retry_failed: bool = False,
    overwrite: bool = False,
    **run_options: Any,
) -> ExploreResult:
    """Run (resumably, on any sweep engine) and score a scenario's reading space.

    Writes the runs under ``out/runs`` and the ranked table to ``out/explore.csv`` (whole
    or not at all). ``run_options`` go to :func:`abm.sweep.run_sweep`. Failed runs are
    stored and reported (``result.failed``, ``result.summary``) by every later call until
    ``retry_failed=True`` runs them again. The table is recomputed from ``out/runs`` (whose
    design the sweep checks); an ``explore.csv`` without a sweep in ``out/runs`` is only
    replaced with ``overwrite=True``.
    """
    from abm.sweep import MANIFEST, Sweep, read_results, run_sweep

    retry_failed = check_bool("retry_failed", retry_failed)
    overwrite = check_bool("overwrite", overwrite)
    spec = spec or load_spec(scenario, quick=quick)
    reps = spec.replications if replications is None else replications
    reps = check_int("replications", reps, low=1, high=100_000)
    pts, _ = spec.points()
    design = Sweep(
        spec.scenario, {}, points=pts, replications=reps, seed=seed, max_steps=spec.max_steps
    )
    out = Path(out)
    table_path = out / EXPLORE
    if table_path.exists() and not (out / "runs" / MANIFEST).exists() and not overwrite:
        raise ValueError(
            f"out {str(out)!r} holds {EXPLORE} but no sweep in runs/ (not this explorer's); "
            "give --overwrite (overwrite=True) to replace it, or another folder"
        )
    summary = run_sweep(design, out / "runs", retry_failed=retry_failed, **run_options)
    table = score(spec, read_results(out / "runs"), design.n_points)
    write_atomic(table_path, lambda tmp: table.to_csv(tmp, index=False))
    return ExploreResult(out, spec, table, design.n_runs, summary)
