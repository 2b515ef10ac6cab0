"""abm.explore: readings scored against published numbers, on a model with known answers."""

from __future__ import annotations

import math

import pandas as pd
import pytest
from explore_models import ModeModel  # noqa: F401  (importable by workers)

from abm.explore import ExploreSpec, Target, run_explore, score
from abm.sweep import read_results

MODEL = "explore_models:ModeModel"


def spec(**kw) -> ExploreSpec:
    targets = [
        # "Table A": u at n=1 is 3 and at n=2 is 6 (the "high" and "mixed" modes give it)
        Target("Table A", "u_n1", "u", 3.0, 0.1, {"n": 1}),
        Target("Table A", "u_n2", "u", 6.0, 0.1, {"n": 2}),
        # "Table B": v is 30 (only the "high" mode)
        Target("Table B", "v_n1", "v", 30.0, 1.0, {"n": 1}),
    ]
    return ExploreSpec(
        scenario=MODEL,
        choices={"mode": ["low", "high", "mixed"]},
        to_params=dict,
        targets=targets,
        replications=4,
        **kw,
    )


def test_points_cross_readings_with_the_targets_conditions():
    s = spec()
    pts, index = s.points()
    assert s.conditions() == [{"n": 1}, {"n": 2}]
    assert pts == [{"mode": m, "n": n} for m in ("low", "high", "mixed") for n in (1, 2)]
    assert index == [(r, c) for r in range(3) for c in range(2)]


def test_the_reading_that_gives_the_papers_numbers_ranks_first(tmp_path):
    res = run_explore("unused", tmp_path / "ex", spec=spec(), engine="serial", progress=False)
    t = res.table
    assert list(t["mode"]) == ["high", "mixed", "low"]
    high = t.iloc[0]
    # means are the known levels (up to the 0.01 jitter)
    assert high["u_n1"] == pytest.approx(3.0, abs=0.05)
    assert high["u_n2"] == pytest.approx(6.0, abs=0.05)
    assert high["v_n1"] == pytest.approx(30.0, abs=0.05)
    assert high["score"] < 1
    mixed = t[t["mode"] == "mixed"].iloc[0]
    # mixed reproduces Table A but is 20 standard errors off Table B
    assert mixed["score_table_a"] < 1
    assert mixed["score_table_b"] == pytest.approx(20.0, abs=0.1)
    assert mixed["score"] == pytest.approx((mixed["score_table_a"] + 20.0) / 2, abs=0.1)
    low = t[t["mode"] == "low"].iloc[0]
    # Table A: z = 20 at n=1 and 40 at n=2 -> RMS sqrt((400 + 1600) / 2)
    assert low["score_table_a"] == pytest.approx(math.sqrt(1000.0), rel=0.01)
    on_disk = pd.read_csv(tmp_path / "ex" / "explore.csv")
    assert list(on_disk["mode"]) == list(t["mode"])
    assert set(on_disk.columns) >= {"rank", "reading", "mode", "u_n1", "score", "runs"}
    assert (on_disk["runs"] == 8).all()


def test_explore_resumes_without_rerunning(tmp_path):
    out = tmp_path / "ex"
    first = run_explore("unused", out, spec=spec(), engine="serial", progress=False)
    stamp = read_results(out / "runs").wall_time.tolist()
    second = run_explore("unused", out, spec=spec(), engine="serial", progress=False)
    assert read_results(out / "runs").wall_time.tolist() == stamp  # nothing ran again
    pd.testing.assert_frame_equal(first.table, second.table)


def test_derived_metrics_and_dropped_readings(tmp_path):
    s = spec(
        derive=lambda df: df.assign(v=df.v * 0 + df.u),  # Table B now reads u
        keep=lambda r: r["mode"] != "low",
    )
    res = run_explore("unused", tmp_path / "ex", spec=s, engine="serial", progress=False)
    assert set(res.table["mode"]) == {"high", "mixed"}
    assert res.table["v_n1"].tolist() == pytest.approx([3.0, 3.0], abs=0.05)


def test_a_target_without_a_positive_standard_error_is_refused():
    with pytest.raises(ValueError, match="se must be a positive"):
        Target("T", "x", "u", 1.0, 0.0)


def test_scores_are_infinite_when_no_run_measured_a_target():
    s = spec()
    runs = pd.DataFrame(
        {"run_id": [0], "status": ["error"], "u": [float("nan")], "v": [float("nan")]}
    )
    t = score(s, runs, n_points=6)
    assert math.isinf(t.score.iloc[0])


def test_dask_engine_gives_the_serial_table(tmp_path):
    pytest.importorskip("distributed")
    a = run_explore("unused", tmp_path / "a", spec=spec(), engine="serial", progress=False)
    b = run_explore("unused", tmp_path / "b", spec=spec(), engine="dask", workers=1, progress=False)
    pd.testing.assert_frame_equal(a.table, b.table)


def test_scenario_specs_load_and_name_metrics_the_models_return():
    from abm.explore import load_spec

    for name in ("zero-sum", "tracking", "leaving-room"):
        s = load_spec(name, quick=True)
        assert s.readings() and s.targets
        pts, _ = s.points()
        assert pts
    with pytest.raises(ValueError, match="scenario must be one of"):
        load_spec("nope")


def test_an_explore_csv_without_runs_is_replaced_only_with_overwrite(tmp_path):
    out = tmp_path / "ex"
    out.mkdir()
    (out / "explore.csv").write_text("someone's table\n")
    with pytest.raises(ValueError, match="holds explore.csv but no sweep in runs/"):
        run_explore("unused", out, spec=spec(), engine="serial", progress=False)
    assert (out / "explore.csv").read_text() == "someone's table\n"
    res = run_explore("unused", out, spec=spec(), engine="serial", progress=False, overwrite=True)
    assert len(pd.read_csv(out / "explore.csv")) == len(res.table) == 3
    again = run_explore("unused", out, spec=spec(), engine="serial", progress=False)
    pd.testing.assert_frame_equal(again.table, res.table)  # the same runs: recomputed
