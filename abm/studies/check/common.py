"""What every study's check shares: the studies and file names, Clopper-Pearson intervals
and a rate row, a replicate's seeds, and runs of the truth as the sweep runs them."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

STUDIES = ("explore", "calibrate", "sensitivity", "search")
SE_SOURCES = ("targets", "reference")
CHECK_CSV, CHECK_JSON, CHECK_MD, CHECK_PNG = "check.csv", "check.json", "check.md", "check.png"
#: the bins of the reliability table: the most probable reading's stated P(truth) in [low, high)
RELIABILITY_BINS = (0.0, 0.5, 0.8, 0.95, 1.0 + 1e-9)
#: the central probability of every Clopper-Pearson interval the check reports
LEVEL = 0.95


def clopper_pearson(k: int, n: int, level: float = LEVEL) -> tuple[float, float]:
    """The exact (Clopper-Pearson) ``level`` interval of a binomial proportion ``k / n``
    (scipy's ``binomtest(k, n).proportion_ci(method="exact")``); NaNs for ``n = 0``."""
    from scipy.stats import binomtest

    if n == 0:
        return math.nan, math.nan
    ci = binomtest(int(k), int(n)).proportion_ci(confidence_level=level, method="exact")
    return float(ci.low), float(ci.high)


def replicate_seed(root: int, replicate: int) -> np.random.SeedSequence:
    """The seed sequence of one replicate: ``SeedSequence(root, spawn_key=(replicate,))``."""
    return np.random.SeedSequence(root, spawn_key=(replicate,))


def _int_seed(ss: np.random.SeedSequence) -> int:
    return int(ss.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


def _run_points(spec: Any, points: list[dict[str, Any]], seeds: list[int]) -> pd.DataFrame:
    """One run per point, each on its seed, as the sweep engine runs it (derived columns
    added); a failed run raises RuntimeError naming its error."""
    from abm.core.scenarios import resolve_model
    from abm.studies.sweep.design import Run
    from abm.studies.sweep.executors import execute

    model_cls = resolve_model(spec.scenario)
    rows = []
    for i, (params, seed) in enumerate(zip(points, seeds, strict=True)):
        row, _ = execute(model_cls, Run(i, 0, seed, params), spec.max_steps)
        if row["status"] != "ok":
            raise RuntimeError(f"a run of the truth failed: {row['error']}")
        rows.append(row)
    df = pd.DataFrame(rows)
    return spec.derive(df) if spec.derive is not None else df


def _rate(kind: str, what: str, k: int, n: int, nominal: float | None, **extra: Any) -> dict:
    low, high = clopper_pearson(k, n)
    row = {"statistic": kind, "what": what, "k": k, "n": n, "rate": k / n if n else math.nan}
    row.update(low=low, high=high, nominal=nominal if nominal is not None else math.nan, **extra)
    return row
