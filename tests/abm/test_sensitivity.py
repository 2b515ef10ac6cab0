"""abm.sensitivity against models whose indices are known exactly."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from explore_models import LinearModel

from abm.sensitivity import (
    CONF_LEVEL,
    DUMMY,
    RESAMPLES,
    Factor,
    analyze,
    describe,
    mark_above_noise,
    parse_factor,
    points,
    run_sensitivity,
    sample,
    typed_factors,
)
from abm.sweep import read_results

MODEL = "explore_models:LinearModel"


def test_parse_factor():
    assert parse_factor("eta=0.001:0.1") == Factor("eta", 0.001, 0.1, False)
    assert parse_factor("eta=0:1") == Factor("eta", 0, 1, False)
    assert parse_factor("reading.robot_sigma=2:6").name == "reading.robot_sigma"
    for bad in ("eta", "eta=0.1", "eta=a:b", "eta=0.2:0.1", "a.b.c=0:1", "=0:1"):
        with pytest.raises(ValueError):
            parse_factor(bad)


def test_a_factor_is_integer_where_the_models_default_is():
    k, a, c = typed_factors(
        LinearModel, [Factor("k", 1, 5), Factor("a", 0, 1), Factor("settings.c", 0, 1)]
    )
    assert (k.integer, a.integer, c.integer) == (True, False, False)
    with pytest.raises(ValueError, match="no parameter 'kk'"):
        typed_factors(LinearModel, [Factor("kk", 1, 5)])


def test_points_set_top_level_and_dotted_fields():
    fs = [Factor("a", 0, 1), Factor("settings.c", 0, 10), Factor("n", 0, 10, integer=True)]
    pts = points(fs, np.array([[0.25, 5.0, 3.4]]), {"settings": {"d": 1}, "b": 2})
    assert pts == [{"a": 0.25, "b": 2, "settings": {"d": 1, "c": 5.0}, "n": 3}]
    with pytest.raises(ValueError, match="not a dict"):
        points(fs[1:2], np.array([[1.0]]), {"settings": 3})


def test_sobol_first_order_indices_of_a_linear_model():
    # y = 4 a + b with a, b uniform on [0, 1]: S1 = ST = 16/17 and 1/17 exactly.
    fs = [Factor("a", 0, 1), Factor("b", 0, 1)]
    x = sample("sobol", fs, 1024, seed=1)
    y = pd.DataFrame({"y": 4 * x[:, 0] + x[:, 1]})
    idx, skipped = analyze("sobol", fs, x, y, seed=1)
    assert not skipped
    s1 = idx.set_index("parameter").S1
    assert s1["a"] == pytest.approx(16 / 17, abs=0.03)
    assert s1["b"] == pytest.approx(1 / 17, abs=0.03)


def test_morris_ranks_and_ratio_of_a_linear_model_exactly():
    fs = [Factor("a", 0, 1), Factor("b", 0, 1)]
    x = sample("morris", fs, 20, seed=3)
    y = pd.DataFrame({"y": 4 * x[:, 0] + x[:, 1], "flat": np.ones(len(x))})
    idx, skipped = analyze("morris", fs, x, y, seed=3)
    mu = idx.set_index("parameter").mu_star
    assert mu["a"] / mu["b"] == pytest.approx(4.0)
    assert (idx.sigma.abs() < 1e-9).all()  # linear: every elementary effect is the same
    assert skipped == ["flat (constant)"]


def test_sobol_needs_a_power_of_two_and_two_factors():
    with pytest.raises(ValueError, match="power of two"):
        sample("sobol", [Factor("a", 0, 1), Factor("b", 0, 1)], 100, seed=0)
    with pytest.raises(ValueError, match="at least two factors"):
        sample("morris", [Factor("a", 0, 1)], 10, seed=0)
    with pytest.raises(ValueError, match="method must be one of"):
        sample("fast", [Factor("a", 0, 1), Factor("b", 0, 1)], 10, seed=0)


def test_run_sensitivity_through_the_sweep_engine(tmp_path):
    fs = [Factor("a", 0, 1), Factor("b", 0, 1), Factor("settings.c", 0, 0.5)]
    res = run_sensitivity(
        MODEL, "morris", fs, tmp_path / "sa", samples=6, replications=2, seed=5,
        fixed={"noise": 0.01}, engine="serial", progress=False,
    )  # fmt: skip
    assert res.n_points == 6 * 5 and res.n_runs == 60 and res.failed == 0  # 3 factors + dummy
    idx = pd.read_csv(tmp_path / "sa" / "indices.csv")
    assert list(idx.columns) == [
        "parameter", "metric", "mu_star", "mu_star_conf", "sigma", "mu", "above_noise"
    ]  # fmt: skip
    assert list(idx.parameter.unique()) == ["a", "b", "settings.c", DUMMY]
    assert set(idx.metric) == {"y", "z"}  # "constant" and "k_is_int" (always 1) are left out
    assert res.dominant("y") == "a"
    assert (tmp_path / "sa" / "indices.png").stat().st_size > 0
    # resuming runs nothing again and gives the same indices
    again = run_sensitivity(
        MODEL, "morris", fs, tmp_path / "sa", samples=6, replications=2, seed=5,
        fixed={"noise": 0.01}, engine="serial", progress=False,
    )  # fmt: skip
    pd.testing.assert_frame_equal(res.indices, again.indices)


def test_morris_uses_the_trajectories_where_a_metric_is_defined():
    fs = [Factor("a", 0, 1), Factor("b", 0, 1)]
    x = sample("morris", fs, 6, seed=2)
    y = 4 * x[:, 0] + x[:, 1]
    holes = y.copy()
    holes[4] = np.nan  # inside the second trajectory (rows 3-5)
    idx, notes = analyze("morris", fs, x, pd.DataFrame({"y": holes}), seed=2)
    assert notes == ["y (on 5 of 6 trajectories: undefined on the others)"]
    mu = idx.set_index("parameter").mu_star
    assert mu["a"] / mu["b"] == pytest.approx(4.0)  # linear: any trajectories give it
    sobol_x = sample("sobol", fs, 8, seed=2)
    sy = 4 * sobol_x[:, 0]
    sy[0] = np.nan
    idx, notes = analyze("sobol", fs, sobol_x, pd.DataFrame({"y": sy}), seed=2)
    assert idx.empty and notes == ["y (undefined at 1 points)"]


def test_a_metric_undefined_at_every_point_is_named_not_analysed():
    fs = [Factor("a", 0, 1), Factor("b", 0, 1)]
    for method, xs in (("morris", sample("morris", fs, 4, seed=1)),
                       ("sobol", sample("sobol", fs, 4, seed=1))):  # fmt: skip
        y = pd.DataFrame({"y": 4 * xs[:, 0] + xs[:, 1], "gone": np.full(len(xs), np.nan)})
        idx, notes = analyze(method, fs, xs, y, seed=1)
        assert set(idx.metric) == {"y"} and idx.notna().all().all()
        assert notes == ["gone (undefined at every point: not analysed)"]


# ------------------------------------------------------------------ noise: CRN, dummy, intervals

NOISY = "explore_models:NoisyModel"  # y = x1 + 0.3 N(0, 1); x2 inert


def _noisy(tmp_path, method, seeds, samples):
    fs = [Factor("x1", 0, 1), Factor("x2", 0, 1)]
    res = run_sensitivity(
        NOISY, method, fs, tmp_path / f"{method}-{seeds}", samples=samples, replications=2,
        seed=1, seeds=seeds, engine="serial", progress=False,
    )  # fmt: skip
    return res, res.indices.set_index("parameter")


def test_the_dummy_and_an_inert_factor_are_not_above_noise_and_the_real_factor_is(tmp_path):
    res, idx = _noisy(tmp_path, "morris", "common", 20)
    assert list(idx.above_noise) == [True, False, False]  # x1, x2, dummy
    # common seeds: the inert factor and the dummy change nothing; x1's effect is exact
    assert idx.mu_star["x2"] == idx.mu_star[DUMMY] == 0.0
    assert idx.mu_star["x1"] == pytest.approx(1.0)
    assert res.dominant("y") == "x1"
    assert describe(res.indices, "y").startswith("y: x1 (mu* 1 +- ")
    runs = read_results(tmp_path / "morris-common" / "runs")
    assert (runs.groupby("replication").seed.nunique() == 1).all()  # one seed per replicate
    assert "x2" in runs and DUMMY not in runs  # the model never sees the dummy


def test_without_common_seeds_noise_enters_every_index(tmp_path):
    res, idx = _noisy(tmp_path, "morris", "independent", 20)
    # the inert factor and the dummy get a third of the real factor's mu*, noise alone
    assert idx.mu_star["x2"] > 0.25 and idx.mu_star[DUMMY] > 0.25
    assert idx.mu_star["x2"] > 0.25 * idx.mu_star["x1"]
    assert list(idx.above_noise) == [True, False, False]  # the dummy tells them apart
    assert runs_seeds(tmp_path / "morris-independent") == res.n_runs  # a seed per run


def runs_seeds(folder) -> int:
    return read_results(folder / "runs").seed.nunique()


def test_sobol_with_common_seeds_gives_the_inert_factor_and_the_dummy_zero(tmp_path):
    _, crn = _noisy(tmp_path, "sobol", "common", 16)
    assert crn.ST["x2"] == crn.ST[DUMMY] == 0.0 and crn.S1["x2"] == 0.0
    assert list(crn.above_noise) == [True, False, False]
    _, ind = _noisy(tmp_path, "sobol", "independent", 16)
    assert ind.ST["x2"] > 0.2 and ind.ST[DUMMY] > 0.2  # noise: ST of a factor doing nothing
    assert not ind.above_noise.any()  # 16 base samples cannot tell x1 from noise


def test_intervals_are_bootstrapped_as_documented():
    assert (RESAMPLES, CONF_LEVEL) == (1000, 0.95)
    fs = [Factor("a", 0, 1), Factor("b", 0, 1)]
    x = sample("morris", fs, 30, seed=4, dummy=True)
    assert x.shape == (30 * 4, 3)  # trajectories of k + 1 points, the dummy's column last
    rng = np.random.default_rng(0)
    y = pd.DataFrame({"y": 4 * x[:, 0] + x[:, 0] * rng.normal(size=len(x))})
    idx, _ = analyze("morris", fs, x, y, seed=4, dummy=True)
    assert list(idx.parameter) == ["a", "b", DUMMY] and (idx.mu_star_conf > 0).all()


def _table(method, rows):
    key, conf = ("mu_star", "mu_star_conf") if method == "morris" else ("ST", "ST_conf")
    return pd.DataFrame([{"parameter": p, "metric": "m", key: v, conf: c} for p, v, c in rows])


def test_dominates_only_when_the_interval_clears_every_other_and_the_dummy():
    t = _table("morris", [("a", 4.0, 0.1), ("b", 1.0, 0.1), (DUMMY, 0.0, 0.05)])
    assert describe(t, "m") == (
        "m: a (mu* 4 +- 0.1) dominates, then b (mu* 1 +- 0.1); every factor is above noise "
        "(the dummy's mu* 0 +- 0.05)."
    )


def test_overlapping_intervals_cannot_be_told_apart_and_noise_is_named():
    t = _table(
        "morris",
        [("a", 2.0, 0.5), ("b", 1.8, 0.5), ("c", 0.9, 0.1), ("d", 0.1, 0.1), (DUMMY, 0.1, 0.1)],
    )
    assert describe(t, "m") == (
        "m: a (mu* 2 +- 0.5) leads but cannot be told apart from b (mu* 1.8 +- 0.5) (their "
        "intervals overlap its own); then c (mu* 0.9 +- 0.1); not above noise (the dummy's "
        "mu* 0.1 +- 0.1): d."
    )
    three = _table("morris", [("a", 2.0, 0.5), ("b", 1.8, 0.5), ("c", 1.6, 0.5), (DUMMY, 0, 0)])
    assert "a (mu* 2 +- 0.5) leads but cannot be told apart from b (mu* 1.8 +- 0.5) and " in (
        describe(three, "m")
    )
    marked = mark_above_noise(t).set_index("parameter").above_noise
    assert marked.to_dict() == {"a": True, "b": True, "c": True, "d": False, DUMMY: False}


def test_an_index_whose_interval_reaches_the_dummy_is_never_said_to_dominate():
    # the report once wrote "dominates" on mu* = 0.003 +- 0.005
    t = _table("morris", [("a", 0.003, 0.005), ("b", 0.001, 0.001), (DUMMY, 0.0, 0.0)])
    assert describe(t, "m") == (
        "m: no factor is above noise (the dummy's mu* 0 +- 0): a (mu* 0.003 +- 0.005), "
        "b (mu* 0.001 +- 0.001)."
    )
    # a factor not above noise whose wide interval reaches the leader's: not told apart
    t = _table("sobol", [("a", 0.5, 0.1), ("b", 0.6, 0.7), (DUMMY, 0.05, 0.05)])
    assert describe(t, "m") == (
        "m: a (ST 0.5 +- 0.1) leads but cannot be told apart from b (ST 0.6 +- 0.7) (their "
        "intervals overlap its own); not above noise (the dummy's ST 0.05 +- 0.05): b."
    )
    with pytest.raises(ValueError, match=r"no \(dummy\) row"):
        mark_above_noise(_table("morris", [("a", 1.0, 0.1)]))
