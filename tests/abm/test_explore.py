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
    assert high["score"] < 1 and high["verdict_table_a"] == high["verdict_table_b"] == "consistent"
    assert (high["dof_table_a"], high["dof_table_b"], high["dof"]) == (2, 1, 3)
    mixed = t[t["mode"] == "mixed"].iloc[0]
    # mixed reproduces Table A but is 20 standard errors off Table B (our se: 0.01 / 2)
    assert mixed["verdict_table_a"] == "consistent" and mixed["p_table_a"] > 0.5
    assert mixed["imp_v_n1"] == pytest.approx(20.0, rel=0.01)
    assert mixed["chi2_table_b"] == pytest.approx(400.0, rel=0.02)
    assert mixed["verdict_table_b"] == "rejected" and mixed["p_table_b"] < 1e-10
    assert mixed["score"] == pytest.approx((mixed["chi2_table_a"] + 400.0) / 3, rel=0.02)
    low = t[t["mode"] == "low"].iloc[0]
    # Table A: 20 at n=1 and 40 at n=2 (different runs: independent) -> 400 + 1600
    assert low["chi2_table_a"] == pytest.approx(2000.0, rel=0.02)
    on_disk = pd.read_csv(tmp_path / "ex" / "explore.csv")
    assert list(on_disk["mode"]) == list(t["mode"])
    assert set(on_disk.columns) >= {
        "rank",
        "reading",
        "mode",
        "u_n1",
        "se_u_n1",
        "imp_u_n1",
        "chi2_table_a",
        "dof_table_a",
        "p_table_a",
        "verdict_table_a",
        "chi2",
        "dof",
        "p",
        "score",
        "runs",
    }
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
    assert math.isinf(t.score.iloc[0]) and (t.p == 0).all()
    assert (t.verdict_table_a == "rejected").all()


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


# ------------------------------------------------------------------ the statistics


def _runs(values: dict[str, list[list[float]]], n_points: int) -> pd.DataFrame:
    """A results table: ``values[metric][point]`` lists the replications of each point."""
    reps = len(next(iter(values.values()))[0])
    rows = []
    for rep in range(reps):
        for pt in range(n_points):
            rows.append({"run_id": rep * n_points + pt, "status": "ok",
                         **{m: v[pt][rep] for m, v in values.items()}})  # fmt: skip
    return pd.DataFrame(rows)


def test_both_variances_enter_the_implausibility():
    s = ExploreSpec(
        scenario=MODEL, choices={"mode": ["a"]}, to_params=dict,
        targets=[Target("T", "u", "u", 1.0, 0.3)],
    )  # fmt: skip
    runs = _runs({"u": [[0.0, 0.8, 1.6, 2.4]]}, 1)  # mean 1.2, var 3.2 / 3
    t = score(s, runs, 1)
    se_ours = math.sqrt(3.2 / 3 / 4)
    assert t["se_u"].iloc[0] == pytest.approx(se_ours, rel=1e-4)
    assert t["imp_u"].iloc[0] == pytest.approx(0.2 / math.sqrt(0.09 + se_ours**2), rel=1e-4)
    assert t["stat_t"].iloc[0] == pytest.approx(t["imp_u"].iloc[0] ** 2)
    # our variance from 4 runs: Welch's degrees of freedom, 3 / r^2 (r our share of the
    # variance), and the chi-square of F(1, nu)'s p-value
    from scipy.stats import chi2, f

    nu = 3 / (se_ours**2 / (0.09 + se_ours**2)) ** 2
    assert t["nu_t"].iloc[0] == pytest.approx(nu, rel=1e-9)
    p = f.sf(t["stat_t"].iloc[0], 1, nu)
    assert t["p_t"].iloc[0] == pytest.approx(p, rel=1e-9)
    assert t["chi2_t"].iloc[0] == pytest.approx(chi2.isf(p, 1), rel=1e-9)
    # one run: our error is unknown and left out (only the paper's se counts)
    one = score(s, _runs({"u": [[1.6]]}, 1), 1)
    assert one["se_u"].iloc[0] == 0 and one["imp_u"].iloc[0] == pytest.approx(0.6 / 0.3)


def test_a_declared_dependence_leaves_out_one_number_per_group_and_says_which():
    import numpy as np

    from abm.explore import dependent_dropped

    rng = np.random.default_rng(1)
    a = rng.uniform(0.1, 0.4, size=(2, 6))
    b = rng.uniform(0.1, 0.4, size=(2, 6))
    c = 1 - a - b  # three shares of each run
    runs = _runs({"a": a.tolist(), "b": b.tolist(), "c": c.tolist(), "d": a.tolist()}, 2)
    targets = [Target("T", n, n, 1 / 3, 0.05) for n in ("a", "b", "c", "d")]
    kw = dict(scenario=MODEL, choices={"mode": ["x", "y"]}, to_params=dict, targets=targets)
    s = ExploreSpec(**kw, dependent=[("a", "b", "c")])
    assert dependent_dropped(s) == ["c"]
    t = score(s, runs, 2)
    assert (t["dof_t"] == 3).all() and (t["dof"] == 3).all()  # a, b and d kept
    assert np.isfinite(t["imp_c"]).all()  # the dropped number is still reported
    # never inferred from the runs: undeclared, every number counts (d = a on every run)
    assert (score(ExploreSpec(**kw), runs, 2)["dof_t"] == 4).all()
    with pytest.raises(ValueError, match="dependent: 'e' is not a target label"):
        ExploreSpec(**kw, dependent=[("a", "e")])
    with pytest.raises(ValueError, match="at least 2 target labels"):
        ExploreSpec(**kw, dependent=[("a",)])


def test_targets_round_trip_through_a_csv(tmp_path):
    from abm.explore import read_targets, write_targets

    s = spec()
    path = tmp_path / "t.csv"
    write_targets(s, path)
    assert path.read_text().splitlines()[0] == "table,name,value,se"
    back = read_targets(s, path)
    assert [(t.table, t.label, t.metric, t.paper, t.se, dict(t.condition)) for t in back] == [
        (t.table, t.label, t.metric, t.paper, t.se, dict(t.condition)) for t in s.targets
    ]
    # sd and n instead of se; a table of one's own, another grouping
    path.write_text("table,name,value,sd,n\nmine,u_n2,5.5,0.4,4\n")
    (t,) = read_targets(s, path)
    assert (t.table, t.metric, t.paper, t.se, dict(t.condition)) == (
        "mine",
        "u",
        5.5,
        0.2,
        {"n": 2},
    )


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("table,name,value\nA,u_n1,3\n", "needs columns table,name,value,se"),
        ("table,name,value,se\nA,nope,3,0.1\n", "line 2: unknown name 'nope'"),
        ("table,name,value,se\nA,u_n1,3,0\n", "line 2 (u_n1): se must be a positive"),
        ("table,name,value,se\nA,u_n1,3,-1\n", "se must be a positive"),
        ("table,name,value,sd,n\nA,u_n1,3,0.1,0\n", "line 2 (u_n1): n must be a whole number"),
        ("table,name,value,sd,n\nA,u_n1,3,0.1,1\n", "n must be a whole number of runs, at least 2"),
        (
            "table,name,value,sd,n\nA,u_n1,3,0.1,4.5\n",
            "n must be a whole number of runs, at least 2; got 4.5",
        ),
        ("table,name,value,se,sd,n\nA,u_n1,3,0.1,0.2,4\n", "line 2 (u_n1): gives both se and sd,n"),
        (
            "table,name,value,se\nA,u_n1,3,0.1\nA,u_n2,0.2,0.1,9\n",
            "line 3: extra field(s) '9' after the header's 4 (table,name,value,se)",
        ),
        ("table,name,value,se\nA,u_n1,3\n", "line 2: 3 field(s), the header has 4"),
        ("table,name,value,se\nA,u_n1,x,0.1\n", "value must be a number"),
        ("table,name,value,se\nA,u_n1,3,0.1\nA,u_n1,3,0.1\n", "'u_n1' given twice"),
        ("table,name,value,se\n", "holds no targets"),
    ],
)
def test_a_bad_targets_file_is_refused(tmp_path, text, message):
    from abm.explore import read_targets

    path = tmp_path / "t.csv"
    path.write_text(text)
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        read_targets(spec(), path)
