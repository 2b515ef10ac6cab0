"""abm.explore: P(rank 1) by bootstrap over missions, and racing (adaptive replication)."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from explore_models import NoisyModel  # noqa: F401  (importable by workers)

from abm.explore import ExploreSpec, Target, rank_probability, run_explore

MODEL = "explore_models:NoisyModel"


def spec(choices, se=0.1, replications=10) -> ExploreSpec:
    return ExploreSpec(
        MODEL, choices, dict, [Target("T", "y", "y", 0.5, se)], replications=replications
    )


def runs(means, n, seed, noise=0.3) -> pd.DataFrame:
    """n runs per reading (run i belongs to point i % len(means)), y ~ N(mean, noise)."""
    rng = np.random.default_rng(seed)
    k = len(means)
    y = np.tile(means, n) + noise * rng.standard_normal(n * k)
    return pd.DataFrame({"run_id": np.arange(n * k), "status": "ok", "y": y})


def test_a_clearly_better_reading_ranks_first_with_probability_one():
    s = spec({"x1": [0.5, 2.0]})
    p = rank_probability(s, runs([0.5, 2.0], 10, seed=1), 2, seed=1)
    assert p.p_rank1[0] >= 0.99 and p.p_rank1.sum() == pytest.approx(1.0)
    assert p.score_high[0] < p.score_low[1]  # intervals apart


def test_identical_readings_rank_first_half_the_time():
    s = spec({"x2": [0.2, 0.8]})
    first = [
        rank_probability(s, runs([0.5, 0.5], 10, seed=k), 2, seed=k).p_rank1[0] for k in range(20)
    ]
    assert 0.35 < np.mean(first) < 0.65  # uniform-ish over seeds, mean 1/2 (sd ~0.065)
    assert max(first) - min(first) > 0.3  # a real spread: no seed makes it certain either way


def test_ties_in_a_resample_share_the_win():
    s = spec({"x2": [0.2, 0.8]})
    same = pd.DataFrame({"run_id": range(20), "status": "ok", "y": 0.6})
    p = rank_probability(s, same, 2, seed=3)  # every resample of both readings: the same
    assert p.p_rank1.tolist() == [0.5, 0.5]


def test_the_bootstrap_is_the_same_for_a_seed_and_differs_across_seeds():
    s = spec({"x2": [0.2, 0.8]})
    data = runs([0.5, 0.55], 6, seed=4)
    a, b = rank_probability(s, data, 2, seed=9), rank_probability(s, data, 2, seed=9)
    pd.testing.assert_frame_equal(a, b)
    assert not rank_probability(s, data, 2, seed=10).equals(a)


def test_racing_stops_at_the_confidence_in_a_clear_case(tmp_path):
    s = spec({"x1": [0.5, 0.8, 3.0]}, se=0.05, replications=2)
    res = run_explore(
        MODEL, tmp_path, spec=s, seed=5, confidence=0.95, budget=400, engine="serial",
        progress=False,
    )  # fmt: skip
    t = res.table.set_index("x1")
    assert res.stopped == "confidence" and res.meta["rounds"] > 1
    assert t.p_rank1[0.5] >= 0.95 and t["rank"][0.5] == 1
    assert t.runs[3.0] == 2  # out of contention after the first round: no missions added
    assert t.runs[0.5] > 2 and res.n_runs == t.runs.sum() <= 400
    meta = json.loads((tmp_path / "explore.json").read_text())
    assert meta["stopped"] == "confidence" and meta["missions"] == res.n_runs
    assert meta["leader"] == {"x1": 0.5} and meta["leader_p_rank1"] >= 0.95
    assert "p_rank1" in pd.read_csv(tmp_path / "explore.csv")


def test_racing_stops_at_the_budget_when_readings_tie(tmp_path):
    s = spec({"x2": [0.2, 0.8]}, replications=2)
    res = run_explore(
        MODEL, tmp_path, spec=s, seed=6, confidence=0.95, budget=60, engine="serial",
        progress=False,
    )  # fmt: skip
    assert res.stopped == "budget" and res.meta["leader_p_rank1"] < 0.95
    assert res.n_runs <= 60 and res.table.runs.sum() == res.n_runs
    assert res.n_runs > 60 - res.table.runs.min()  # stopped because no doubling fits
    assert res.table.in_contention.all()


def test_a_race_is_the_same_for_a_seed_resumed_or_fresh(tmp_path):
    s = spec({"x1": [0.5, 0.6, 0.7]}, replications=2)
    kw = dict(spec=s, seed=7, budget=40, engine="serial", progress=False)
    first = run_explore(MODEL, tmp_path / "a", **kw)
    again = run_explore(MODEL, tmp_path / "a", **kw)  # resumed: every run is stored
    fresh = run_explore(MODEL, tmp_path / "b", **kw)
    assert again.summary.ran == 0 and again.summary.already_done == first.n_runs
    pd.testing.assert_frame_equal(first.table, again.table)
    pd.testing.assert_frame_equal(first.table, fresh.table)
    assert first.meta == fresh.meta
    # a smaller budget in the same folder scores only its own race's runs
    small = run_explore(MODEL, tmp_path / "a", **{**kw, "budget": 6})
    assert small.table.runs.sum() == 6 and small.stopped in ("budget", "confidence")


def test_a_budget_below_the_first_round_is_refused(tmp_path):
    s = spec({"x1": [0.5, 0.6]}, replications=3)
    first_round = r"budget must be an integer in \[6, .*the first round: 2 readings x 1 condit"
    with pytest.raises(ValueError, match=first_round):
        run_explore(MODEL, tmp_path, spec=s, budget=5, engine="serial", progress=False)
    with pytest.raises(ValueError, match="confidence"):
        run_explore(MODEL, tmp_path, spec=s, confidence=1.5, engine="serial", progress=False)


def test_a_screen_balances_every_option_and_keeps_the_preset():
    from collections import Counter

    from abm.explore import screened

    s = ExploreSpec(
        MODEL, {"a": [1, 2], "b": ["x", "y", "z"], "c": [0.1, 0.2, 0.3, 0.4], "d": [True, False]},
        lambda r: {"x1": 0.5}, [Target("T", "y", "y", 0.5, 0.1)],
    )  # fmt: skip
    sub = screened(s, 24, seed=3)
    rows = sub.readings()
    assert len(s.readings()) == 48 and len(rows) == 24  # repeats replaced, preset in
    assert rows == screened(s, 24, seed=3).readings() != screened(s, 24, seed=4).readings()
    assert {"a": 1, "b": "x", "c": 0.1, "d": True} in rows  # every choice's first option
    for name, opts in s.choices.items():
        counts = Counter(r[name] for r in rows)
        assert set(counts) == set(opts)
        assert max(counts.values()) - min(counts.values()) <= 5  # ~24 / options each
    assert screened(s, 48, seed=3) is s  # the whole factorial: the spec itself


def test_the_explore_line_names_the_declared_numbers_left_out_and_the_ties(tmp_path):
    from abm.explore import explore_line

    targets = [Target("T", "y_a", "y", 0.5, 5.0), Target("T", "y_b", "y", 0.5, 5.0)]
    s = ExploreSpec(
        MODEL, {"x2": [0.2, 0.8]}, dict, targets, replications=2, dependent=[("y_a", "y_b")]
    )
    res = run_explore(MODEL, tmp_path, spec=s, seed=1, engine="serial", progress=False)
    assert res.meta["dropped"] == ["y_b"] and (res.table.dof == 1).all()
    line = explore_line(res)
    assert "left out as declared dependent (a group summing to a constant): y_b" in line
    # x2 does not move y: the paper's se of 5 cannot separate the two readings
    assert "indistinguishable from the leader: reading" in line
