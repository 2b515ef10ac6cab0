"""abm.sensitivity against models whose indices are known exactly."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from explore_models import LinearModel

from abm.sensitivity import (
    Factor,
    analyze,
    parse_factor,
    points,
    run_sensitivity,
    sample,
    typed_factors,
)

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
    assert res.n_points == 6 * 4 and res.n_runs == 48 and res.failed == 0
    idx = pd.read_csv(tmp_path / "sa" / "indices.csv")
    assert list(idx.columns) == ["parameter", "metric", "mu_star", "mu_star_conf", "sigma", "mu"]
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
