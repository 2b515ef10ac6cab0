"""The sensitivity section of the report writes its sentences from the intervals."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import pandas as pd

import analysis.explore_report as explore_report
from abm.report import Report
from abm.sensitivity import DUMMY, SensitivityResult, mark_above_noise


def _indices() -> pd.DataFrame:
    rows = [
        # best error: two factors whose intervals overlap, one not above the null factor
        ("eta", "best_location_error", 2.0, 0.5),
        ("shot_factor", "best_location_error", 1.7, 0.5),
        ("reading.shielding", "best_location_error", 0.2, 0.2),
        (DUMMY, "best_location_error", 0.1, 0.1),
        # total time: one clears every other interval and the null factor's
        ("eta", "total_time", 9.0, 1.0),
        ("shot_factor", "total_time", 3.0, 1.0),
        ("reading.shielding", "total_time", 1.0, 0.5),
        (DUMMY, "total_time", 0.0, 0.0),
        # cooperation: the largest mu* (0.003 +- 0.005) is not above noise
        ("eta", "cooperation_mean", 0.003, 0.005),
        ("shot_factor", "cooperation_mean", 0.001, 0.001),
        ("reading.shielding", "cooperation_mean", 0.0, 0.0),
        (DUMMY, "cooperation_mean", 0.0, 0.0),
    ]
    df = pd.DataFrame(rows, columns=["parameter", "metric", "mu_star", "mu_star_conf"])
    df["sigma"], df["mu"] = df.mu_star, df.mu_star
    return mark_above_noise(df[["parameter", "metric", "mu_star", "mu_star_conf", "sigma", "mu"]])


def test_the_section_names_a_factor_only_where_the_intervals_separate(tmp_path, monkeypatch):
    seen = {}

    def fake(model, method, factors, out, **kw):
        seen.update(kw, method=method)
        summary = SimpleNamespace(failed=0, stored_failed=0)
        res = SensitivityResult(out, method, _indices(), [], 70, 280, summary)
        res.figure.parent.mkdir(parents=True)
        res.figure.write_bytes(b"the sweep's figure")  # the section shows it, drawn once
        return res

    monkeypatch.setattr(explore_report, "run_sensitivity", fake)
    report = Report(tmp_path, quick=False, progress=False)
    explore_report.reproduce_sensitivity(report)
    assert seen["method"] == "morris" and "seeds" not in seen  # common seeds: the default
    text = report.sections[0].render()
    assert "common random numbers" in text and "averaged over those 4 seeds" in text
    assert "above_noise" in text and "(null)" in text  # the table's column, the null's row
    assert "10 trajectories: at or above the calibrated size" in text
    best = next(line for line in text.splitlines() if line.startswith("- **best_location"))
    assert best.startswith("- **best_location_error**: no factor stands out: eta (mu* 2 +- 0.5)")
    assert "not above noise (the null factor's mu* 0.1 +- 0.1): reading.shielding" in best
    total = next(line for line in text.splitlines() if line.startswith("- **total_time"))
    assert total.startswith("- **total_time**: eta (mu* 9 +- 1) stands out")
    coop = next(line for line in text.splitlines() if line.startswith("- **cooperation"))
    assert "no factor stands out" in coop and "none is above noise" in coop
    assert "nn_distance" not in text.split("Morris mu* per metric")[-1]  # not analysed: no line
    assert (tmp_path / "sensitivity-tracking.png").read_bytes() == b"the sweep's figure"
    # the sentences are the intervals printed in the table beside them
    for _, r in _indices().iterrows():
        if r.parameter != DUMMY:
            assert f"{r.parameter} (mu* {r.mu_star:.3g} +- {r.mu_star_conf:.3g})" in text


def test_the_quick_section_says_it_is_below_the_calibrated_size(tmp_path, monkeypatch):
    def fake(model, method, factors, out, **kw):
        res = SensitivityResult(out, method, _indices(), [], 28, 56, SimpleNamespace(
            failed=0, stored_failed=0), kw["samples"])  # fmt: skip
        res.figure.parent.mkdir(parents=True)
        res.figure.write_bytes(b"png")
        return res

    monkeypatch.setattr(explore_report, "run_sensitivity", fake)
    report = Report(tmp_path, quick=True, progress=False)
    explore_report.reproduce_sensitivity(report)
    text = report.sections[0].render()
    assert "**4 trajectories is below the calibrated size** (benchmarks/check_sensitivity.py" in (
        text
    )
    assert "from 10 trajectories on): above_noise and any factor named below are indicative" in (
        text
    )


def noisy_explore(tmp_path):
    """A small raced explore of the noisy test model: two readings, a budget of 20."""
    import sys

    sys.path.insert(0, str(Path(__file__).parents[1] / "abm"))  # the explore test models
    from explore_models import NoisyModel  # noqa: F401

    from abm.explore import ExploreSpec, Target, run_explore

    spec = ExploreSpec(
        "explore_models:NoisyModel", {"x2": [0.2, 0.8]}, dict,
        [Target("T", "y", "y", 0.5, 0.1)], replications=2,
    )  # fmt: skip
    return run_explore(
        spec.scenario, tmp_path / "x", spec=spec, seed=6, budget=20, engine="serial",
        progress=False,
    )  # fmt: skip


def test_the_readings_block_says_what_was_run_and_why_the_race_stopped(tmp_path):
    res = noisy_explore(tmp_path)
    report = Report(tmp_path, quick=True, progress=False)
    sec = report.section("readings")
    explore_report._explore_block(sec, res, 6)
    text = sec.render()
    m = res.meta
    assert "2 of the 6 readings (screened)" in text
    assert f"{res.n_runs} missions in {m['rounds']} round(s)" in text
    assert res.stopped == "budget" and "the budget of 20 missions ended it" in text
    assert f"the leader ranks first in {m['leader_p_rank1']:.0%} of the resamples" in text
    assert "p_rank1" in text and "p_truth" in text and "runs" in text  # the table's columns
    assert f"the most probable reading's P(truth) is {m['p_truth']:.0%}" in text


def test_the_readings_block_names_the_readings_the_papers_noise_cannot_separate(tmp_path):
    res = noisy_explore(tmp_path)
    tied = res.meta.get("indistinguishable", {})
    report = Report(tmp_path, quick=True, progress=False)
    sec = report.section("readings")
    explore_report._explore_block(sec, res, 6)
    text = sec.render()
    if tied:  # as the explorer found them
        assert "indistinguishable from the leader" in text
        for r in tied:
            assert f"{r} (" in text
    res.meta["indistinguishable"] = {"5": 0.31, "2": 0.04}  # planted
    sec = report.section("planted")
    explore_report._explore_block(sec, res, 6)
    assert (
        "The paper's own noise cannot separate the leader from reading(s) 5 (31% of the "
        "paper's resamples), 2 (4% of the paper's resamples): indistinguishable from the "
        "leader." in sec.render()
    )
    res.meta["indistinguishable"] = {}
    sec = report.section("none")
    explore_report._explore_block(sec, res, 6)
    assert "indistinguishable" not in sec.render()


def test_quick_readings_run_one_round_and_say_what_it_cannot_tell(tmp_path):
    report = Report(tmp_path, quick=True, progress=False, engine="serial")
    sec = report.section("readings")
    explore_report._readings_intro(sec, quick=True)
    explore_report._explore_scenario(sec, report, "zero-sum")
    text = sec.render()
    assert "one round of missions, no racing" in text and "not to rank close ones" in text
    # 8 readings x 1 condition x 2 missions: the budget is the first round, all of it run
    assert "16 missions in 1 round(s)" in text and "(0 failed; 2 to 2 per reading)" in text
    assert "the budget of 16 missions ended it before the most probable reading's P(truth)" in text
