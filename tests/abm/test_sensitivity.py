"""abm.sensitivity against models whose indices are known exactly."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from explore_models import LinearModel

from abm.sensitivity import (
    CALIBRATED_SAMPLES,
    CONF_LEVEL,
    DUMMY,
    NULL,
    RESAMPLES,
    Factor,
    SensitivityWarning,
    analyze,
    calibration_warning,
    describe,
    leader,
    mark_above_noise,
    null_streams,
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


def test_the_null_factor_is_noise_an_inert_factor_zero_and_the_real_factor_above(tmp_path):
    res, idx = _noisy(tmp_path, "morris", "common", 20)
    assert list(idx.index) == ["x1", "x2", NULL] and NULL == DUMMY == "(null)"
    assert list(idx.above_noise) == [True, False, False]  # x1, x2, null
    # common seeds within a stream: the inert factor changes nothing, x1's effect is exact;
    # the null factor moves to another stream: its mu* is the noise's
    assert idx.mu_star["x2"] == 0.0 and idx.mu_star[NULL] > 0.1
    assert idx.mu_star["x1"] == pytest.approx(1.0)
    assert res.dominant("y") == "x1"
    assert describe(res.indices, "y").startswith("y: x1 (mu* 1 +- ")
    runs = read_results(tmp_path / "morris-common" / "runs")
    assert "x2" in runs and NULL not in runs  # the model never sees the null factor


def test_the_null_factor_alone_picks_each_points_random_stream(tmp_path):
    _noisy(tmp_path, "morris", "common", 6)
    x = sample("morris", [Factor("x1", 0, 1), Factor("x2", 0, 1)], 6, seed=1, dummy=True)
    runs = read_results(tmp_path / "morris-common" / "runs")
    seeds = runs.sort_values("run_id").seed.to_numpy().reshape(2, 6, 4)  # reps, traj., points
    assert (seeds[0] != seeds[1]).all()  # each replication its own seeds
    for t in range(6):
        steps = x[t * 4 : (t + 1) * 4]
        for i in range(3):  # one factor moves per step: the null keeps or changes the seed
            null_moved = steps[i + 1, 2] != steps[i, 2]
            assert (seeds[:, t, i + 1] != seeds[:, t, i]).all() == null_moved
            assert (seeds[:, t, i + 1] == seeds[:, t, i]).all() == (not null_moved)
    assert len(set(seeds[0, :, 0])) == 6  # no two trajectories share a stream


def test_streams_give_points_their_own_seeds_and_leave_other_sweeps_as_they_were(tmp_path):
    from explore_models import NoisyModel

    from abm.sweep import Sweep, rerun, run_seed, run_sweep

    pts = [{"x1": 0.1}, {"x1": 0.2}, {"x1": 0.3}]
    plain = Sweep(NOISY, {}, points=pts, replications=2, seed=7, seed_per="replication")
    assert [r.seed for r in plain.runs()] == [run_seed(7, 0)] * 3 + [run_seed(7, 1)] * 3
    assert "streams" not in plain.identity()
    streamed = Sweep(
        NOISY, {}, points=pts, replications=2, seed=7, seed_per="replication", streams=[5, 5, 9]
    )
    seeds = [r.seed for r in streamed.runs()]
    assert seeds[0] == seeds[1] != seeds[2] and seeds[3] == seeds[4] != seeds[5]
    assert seeds[0] == run_seed(7, 0, 5) and seeds[5] == run_seed(7, 1, 9)
    assert streamed.digest != plain.digest
    only = streamed.design.only([5])
    assert only.run(5).seed == seeds[5]  # what a task of a parallel engine carries
    run_sweep(streamed, tmp_path / "runs", engine="serial", progress=False)
    stored = Sweep.from_folder(tmp_path / "runs", model=NoisyModel)
    assert stored.digest == streamed.digest and stored.streams == [5, 5, 9]
    row, _ = rerun(tmp_path / "runs", 5, model=NoisyModel)
    assert row["seed"] == seeds[5] and row["y"] == read_results(tmp_path / "runs").y[5]
    with pytest.raises(ValueError, match="one integer per point"):
        Sweep(NOISY, {}, points=pts, streams=[1, 2])
    with pytest.raises(ValueError, match=r"streams\[1\] must be an integer in \[0, inf"):
        Sweep(NOISY, {}, points=pts, streams=[1, -2, 3])


def test_null_streams_are_the_values_bins_plus_the_trajectory():
    assert null_streams(np.array([0.0, 0.5, 0.5, 1.0])) == [0, 2**31, 2**31, 2**32]
    both = null_streams(np.array([0.0, 0.0, 0.0, 0.0]), trajectory=2)
    assert both == [0, 0, 2**32 + 1, 2**32 + 1]  # two trajectories: two streams
    with pytest.raises(ValueError, match=r"in \[0, 1\]"):
        null_streams(np.array([1.5]))


def test_without_common_seeds_noise_enters_every_index(tmp_path):
    res, idx = _noisy(tmp_path, "morris", "independent", 20)
    # the inert factor and the null factor get a third of the real factor's mu*, noise alone
    assert idx.mu_star["x2"] > 0.25 and idx.mu_star[NULL] > 0.25
    assert idx.mu_star["x2"] > 0.25 * idx.mu_star["x1"]
    assert list(idx.above_noise) == [True, False, False]  # the null factor tells them apart
    assert runs_seeds(tmp_path / "morris-independent") == res.n_runs  # a seed per run


def runs_seeds(folder) -> int:
    return read_results(folder / "runs").seed.nunique()


def test_sobol_with_common_seeds_gives_the_inert_factor_zero_and_the_null_factor_noise(
    tmp_path,
):
    _, crn = _noisy(tmp_path, "sobol", "common", 16)
    assert crn.ST["x2"] == 0.0 and crn.S1["x2"] == 0.0 and crn.ST[NULL] > 0.01
    assert not crn.above_noise["x2"] and not crn.above_noise[NULL]
    _, ind = _noisy(tmp_path, "sobol", "independent", 16)
    assert ind.ST["x2"] > 0.2 and ind.ST[NULL] > 0.2  # noise: ST of a factor doing nothing
    assert not ind.above_noise.any()  # 16 base samples cannot tell x1 from noise


def test_intervals_are_bootstrapped_as_documented():
    assert (RESAMPLES, CONF_LEVEL) == (1000, 0.95)
    fs = [Factor("a", 0, 1), Factor("b", 0, 1)]
    x = sample("morris", fs, 30, seed=4, dummy=True)
    assert x.shape == (30 * 4, 3)  # trajectories of k + 1 points, the null factor's column last
    rng = np.random.default_rng(0)
    y = pd.DataFrame({"y": 4 * x[:, 0] + x[:, 0] * rng.normal(size=len(x))})
    idx, _ = analyze("morris", fs, x, y, seed=4, dummy=True)
    assert list(idx.parameter) == ["a", "b", NULL] and (idx.mu_star_conf > 0).all()


def _table(method, rows):
    key, conf = ("mu_star", "mu_star_conf") if method == "morris" else ("ST", "ST_conf")
    return pd.DataFrame([{"parameter": p, "metric": "m", key: v, conf: c} for p, v, c in rows])


def test_stands_out_only_when_the_interval_clears_every_other_and_the_null_factors():
    t = _table("morris", [("a", 4.0, 0.1), ("b", 1.0, 0.1), (NULL, 0.0, 0.05)])
    assert describe(t, "m") == (
        "m: a (mu* 4 +- 0.1) stands out (its interval clears every other factor's and the "
        "null factor's), then b (mu* 1 +- 0.1); every factor is above noise (the null "
        "factor's mu* 0 +- 0.05)."
    )
    # a clears b but not the null factor's interval: nothing stands out
    t = _table("morris", [("a", 4.0, 0.1), ("b", 1.0, 0.1), (NULL, 3.5, 0.5)])
    assert leader(t, "m") is None
    assert describe(t, "m").startswith("m: no factor stands out: a (mu* 4 +- 0.1), b (mu* 1")


def test_overlapping_intervals_name_no_leader_and_noise_is_named():
    t = _table(
        "morris",
        [("a", 2.0, 0.5), ("b", 1.8, 0.5), ("c", 0.9, 0.1), ("d", 0.1, 0.1), (NULL, 0.1, 0.1)],
    )
    assert describe(t, "m") == (
        "m: no factor stands out: a (mu* 2 +- 0.5), b (mu* 1.8 +- 0.5), c (mu* 0.9 +- 0.1), "
        "d (mu* 0.1 +- 0.1); above noise: a, b, c; not above noise (the null factor's mu* "
        "0.1 +- 0.1): d."
    )
    marked = mark_above_noise(t).set_index("parameter").above_noise
    assert marked.to_dict() == {"a": True, "b": True, "c": True, "d": False, NULL: False}


def test_an_index_whose_interval_reaches_the_null_factors_is_never_said_to_stand_out():
    # the report once wrote "dominates" on mu* = 0.003 +- 0.005
    t = _table("morris", [("a", 0.003, 0.005), ("b", 0.001, 0.001), (NULL, 0.0, 0.0)])
    assert describe(t, "m") == (
        "m: no factor stands out: a (mu* 0.003 +- 0.005), b (mu* 0.001 +- 0.001); none is "
        "above noise (the null factor's mu* 0 +- 0)."
    )
    # a wide interval reaching above the leader's point estimate: no leader
    t = _table("sobol", [("a", 0.5, 0.1), ("b", 0.6, 0.7), (NULL, 0.05, 0.05)])
    assert leader(t, "m") is None and "no factor stands out" in describe(t, "m")
    with pytest.raises(ValueError, match=r"no \(null\) row"):
        mark_above_noise(_table("morris", [("a", 1.0, 0.1)]))


def test_a_named_leader_is_always_the_largest_index_and_clears_every_interval():
    rng = np.random.default_rng(0)
    named = 0
    for _ in range(400):
        k = int(rng.integers(2, 6))
        mu, conf = rng.exponential(1.0, k + 1), rng.exponential(0.3, k + 1)
        rows = [(f"f{i}", mu[i], conf[i]) for i in range(k)] + [(NULL, mu[k], conf[k])]
        t = _table("morris", rows)
        top = leader(t, "m")
        if top is None:
            assert "no factor stands out" in describe(t, "m")
            continue
        named += 1
        i = int(top[1:])
        assert mu[i] == mu[:k].max() and mu[i] > mu[k]  # the largest, and above the null's
        assert all(mu[i] - conf[i] > mu[j] + conf[j] for j in range(k + 1) if j != i)
        assert describe(t, "m").startswith(f"m: {top} (mu* ")
    assert 20 < named < 400  # both branches were exercised


def test_four_trajectories_whose_intervals_exceed_the_indices_name_no_leader(tmp_path):
    # the report's quick size: 4 trajectories, noise on every point (independent seeds)
    fs = [Factor("x1", 0, 1), Factor("x2", 0, 1)]
    with pytest.warns(SensitivityWarning, match="4 trajectories is below the 10 at which"):
        res = run_sensitivity(
            NOISY, "morris", fs, tmp_path / "sa", samples=4, replications=2, seed=1,
            fixed={"slope": 1.0, "noise": 2.0}, seeds="independent", engine="serial",
            progress=False,
        )  # fmt: skip
    idx = res.indices.set_index("parameter")
    assert idx.mu_star_conf["x1"] > idx.mu_star["x1"]  # the interval exceeds the index
    assert res.dominant("y") is None
    assert describe(res.indices, "y").startswith("y: no factor stands out: x1 (mu* 2.32 +- 2.35)")
    assert res.warning == calibration_warning("morris", 4)


def test_morris_mu_star_of_a_linear_model_is_its_slope_times_the_range_exactly():
    # y = 4 a + b with a in [0, 2], b in [1, 3]: every elementary effect (per unit of the
    # factor's range, SALib's scaling) is 8 for a and 2 for b, so mu* = |mu| = 8 and 2,
    # sigma 0 and a zero-width interval; the null factor here changes nothing (0 exactly)
    fs = [Factor("a", 0, 2), Factor("b", 1, 3)]
    x = sample("morris", fs, 10, seed=5, dummy=True)
    y = pd.DataFrame({"y": 4 * x[:, 0] + x[:, 1]})
    idx = analyze("morris", fs, x, y, seed=5, dummy=True)[0].set_index("parameter")
    assert idx.mu_star.to_dict() == pytest.approx({"a": 8.0, "b": 2.0, NULL: 0.0}, abs=1e-12)
    assert idx.mu.to_dict() == pytest.approx({"a": 8.0, "b": 2.0, NULL: 0.0}, abs=1e-12)
    assert idx.sigma.abs().max() < 1e-12 and idx.mu_star_conf.abs().max() < 1e-12
    assert leader(idx.reset_index(), "y") == "a"


def test_sobol_total_indices_of_a_linear_model_match_the_exact_values():
    # y = 4 a + b, a and b uniform on [0, 1]: Var y = 17/12, ST = S1 = 16/17 and 1/17, and
    # the null column (never in y) 0 exactly: every difference it enters is 0
    fs = [Factor("a", 0, 1), Factor("b", 0, 1)]
    x = sample("sobol", fs, 4096, seed=1, dummy=True)
    y = pd.DataFrame({"y": 4 * x[:, 0] + x[:, 1]})
    idx = analyze("sobol", fs, x, y, seed=1, dummy=True)[0].set_index("parameter")
    assert idx.ST["a"] == pytest.approx(16 / 17, abs=0.01)
    assert idx.ST["b"] == pytest.approx(1 / 17, abs=0.005)
    assert idx.ST[NULL] == 0.0 and idx.S1[NULL] == 0.0
    for p, exact in (("a", 16 / 17), ("b", 1 / 17)):  # the 95 % intervals cover the truth
        assert abs(idx.ST[p] - exact) <= idx.ST_conf[p] + 1e-3


def test_a_folder_of_the_old_dummy_factor_is_refused_in_one_line(tmp_path):
    import json

    out = tmp_path / "sa"
    out.mkdir()
    (out / "indices.csv").write_text("parameter,metric\n")
    old = {"method": "morris", "factors": [], "samples": 4, "levels": 4, "replications": 1,
           "seed": 1, "metrics": None, "seeds": "common", "dummy": "(dummy)"}  # fmt: skip
    (out / "problem.json").write_text(json.dumps(old))
    fs = [Factor("x1", 0, 1), Factor("x2", 0, 1)]
    with pytest.raises(ValueError, match="written before the null factor") as err:
        run_sensitivity(NOISY, "morris", fs, out, samples=4, seed=1, engine="serial",
                        progress=False)  # fmt: skip
    assert "\n" not in str(err.value) and "--overwrite" in str(err.value)


def test_below_the_calibrated_size_every_analysis_warns_and_above_it_none():
    for method in ("morris", "sobol"):
        need = CALIBRATED_SAMPLES[method]
        assert need >= 2 and calibration_warning(method, need) is None
        line = calibration_warning(method, need - 1)
        assert line is not None and "\n" not in line and f"below the {need}" in line
