"""The resilience study's statistics, and its per-run table from a small real sweep."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from abm.sweep import run_sweep
from analysis.resilience import TIMES, change_point, design, mean_ci, per_run, summarise


def test_mean_ci_is_the_student_t_interval():
    v = pd.Series([1.0, 2.0, 4.0, np.nan, 7.0])
    m, h, n = mean_ci(v)
    lo, hi = stats.t.interval(0.95, 3, loc=3.5, scale=np.std([1, 2, 4, 7], ddof=1) / 2)
    assert (m, n) == (3.5, 4) and h == pytest.approx((hi - lo) / 2)
    assert np.isnan(mean_ci(pd.Series([5.0]))[1])


def test_change_point_is_the_first_k_that_differs_from_none():
    gen = np.random.default_rng(0)
    shift = {0: 0.0, 1: 0.0, 2: 0.05, 3: 3.0, 4: 3.0}
    runs = pd.DataFrame(
        [{"n_courageous": k, "y": d + gen.normal()} for k, d in shift.items() for _ in range(30)]
    )
    assert change_point(runs, "y") == 3
    assert change_point(runs[runs.n_courageous < 3], "y") is None
    table = summarise(runs, ["y"])
    assert table["runs"].tolist() == [30] * 5 and (table["y n"] == 30).all()


def test_per_run_reads_cohesion_at_fixed_times_from_a_sweep(tmp_path):
    sweep = design(replications=2, courageous=[0, 20], seed=1)
    assert run_sweep(sweep, tmp_path, engine="serial", progress=False).ok
    runs = per_run(tmp_path)
    assert len(runs) == 4
    for t in TIMES:
        assert runs[f"largest_cluster_fraction@{t}"].between(0, 1).all()
    adaptive = runs.set_index("n_courageous")["adaptive_courage"]
    assert adaptive.loc[0].between(0, 1).all() and adaptive.loc[20].isna().all()
