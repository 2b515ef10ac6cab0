"""analysis/table6_skew.py's resampling on planted banks: normal missions give both tests
their nominal size; skewed missions (exponential, skew 2) push the test whose variance is
estimated from our few missions above it, while the known variance stays nominal."""

import math

import numpy as np
import pandas as pd

from analysis.table6_skew import (
    INDEPENDENT,
    SIZES,
    bootstrap_rates,
    independent_rates,
    kurtosis_rates,
    rates,
)


def _bank(draw, missions: int = 400) -> pd.DataFrame:
    rng = np.random.default_rng(28)
    return pd.DataFrame(
        {
            "reading": 0,
            "N": 10,
            "courage_mean": draw(rng, missions),
            "fear_mean": draw(rng, missions),
        }
    )


def _interval(rate: float, n: int, z: float = 4.0) -> tuple[float, float]:
    half = z * math.sqrt(rate * (1 - rate) / n)
    return rate - half, rate + half


def test_normal_missions_give_both_tests_their_size():
    resamples = 4000
    table = rates(_bank(lambda rng, m: rng.normal(0.3, 0.05, m)), resamples)
    low, high = _interval(0.05, resamples)
    for size in SIZES:
        for kind in ("estimated", "known"):
            assert (table[f"{kind}_r{size}"].between(low, high)).all(), (kind, size)
    assert (table["skew"].abs() < 0.5).all()


def test_skewed_missions_oversize_the_estimated_variance_not_the_known_one():
    resamples = 4000
    table = rates(_bank(lambda rng, m: rng.exponential(0.05, m)), resamples)
    low, high = _interval(0.05, resamples)
    assert (table["skew"] > 1.2).all()
    assert (table["estimated_r5"] > high).all()  # above what a nominal test gives
    assert (table["estimated_r5"] > table["estimated_r80"]).all()  # falls with r
    for size in SIZES:
        assert table[f"known_r{size}"].between(low, high).all(), size


def test_the_bootstrap_is_run_on_the_skewed_cells_only():
    skewed = _bank(lambda rng, m: rng.exponential(0.05, m))
    out = bootstrap_rates(skewed, papers=60, inner=50)
    assert set(out.trait) == {"courage", "fear"} and set(out.r) == {5, 10, 20}
    assert out[["estimated", "bootstrap_t"]].apply(lambda c: c.between(0, 1)).all().all()
    plain = _bank(lambda rng, m: rng.normal(0.3, 0.05, m))
    assert bootstrap_rates(plain, papers=10, inner=10).empty


def test_a_variance_from_other_missions_is_nominal_for_normal_missions_not_for_skewed_ones():
    """Independent of our mean, the variance's own noise still oversizes the test under skew
    (the t reference assumes a chi-square variance; a skewed, heavy-tailed mean's sd from a
    few missions is more often small)."""
    resamples = 4000
    low, high = _interval(0.05, resamples)
    plain = independent_rates(_bank(lambda rng, m: rng.normal(0.3, 0.05, m)), resamples)
    columns = [f"r{r}_v{v}" for r, v in INDEPENDENT]
    for column in columns:
        assert plain[column].between(low, high).all(), column
    skewed = independent_rates(_bank(lambda rng, m: rng.exponential(0.05, m)), resamples)
    assert (skewed["r5_v5"] > high).all()
    assert (skewed["r5_v5"] > skewed["r5_v40"]).all()  # more of the variance's missions help


def test_kurtosis_corrected_degrees_of_freedom_do_not_mend_a_skewed_mean():
    """Normal missions (excess kurtosis 0) leave the corrected reference Student's t on
    r - 1 degrees of freedom; exponential ones (skew 2, kurtosis 6) are overcorrected by
    their true kurtosis (the test then rejects less than 5 %) where the plain t is oversized,
    so matching the variance's variance is no fix for a skewed mean (docs/explore-test.md)."""
    resamples = 4000
    low, high = _interval(0.05, resamples)
    plain = kurtosis_rates(_bank(lambda rng, m: rng.normal(0.3, 0.05, m)), resamples)
    for size in (5, 10):
        for name in ("t", "oracle", "pooled", "own"):
            assert plain[f"{name}_r{size}"].between(low, high).all(), (name, size)
    skewed = kurtosis_rates(_bank(lambda rng, m: rng.exponential(0.05, m)), resamples)
    assert (skewed["kurtosis"] > 3).all()
    assert (skewed["t_r5"] > high).all()
    assert (skewed["oracle_r5"] < low).all()
