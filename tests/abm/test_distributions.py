"""abm.core.distributions gives scipy.stats' chi-square and F tails to the bit, edges too."""

import numpy as np
import pytest
from scipy import stats

from abm.core.distributions import chi2_isf, chi2_sf, chi2_sf_one, f_sf

X = np.array([-np.inf, -1.0, -0.0, 0.0, 1e-300, 1e-5, 0.3, 1.0, 5.0, 50.0, 700.0, 1e6, np.inf])
X = np.append(X, np.nan)
DF = np.array([-1.0, 0.0, 1e-3, 0.5, 1.0, 2.0, 2.5, 3.0, 7.0, 10.5, 100.0, 1e5, np.nan])
Q = np.array([-0.1, 0.0, 1e-300, 1e-20, 0.05, 0.5, 0.999, 1.0, 1.5, np.nan])


def same(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and np.array_equal(a, b, equal_nan=True)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_chi2_tails_are_scipy_stats_to_the_bit():
    x, df = np.meshgrid(X, DF)
    assert same(chi2_sf(x, df), stats.chi2.sf(x, df))
    q, df = np.meshgrid(Q, DF)
    assert same(chi2_isf(q, df), stats.chi2.isf(q, df))


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_f_tail_is_scipy_stats_to_the_bit():
    x, dfn, dfd = np.meshgrid(X, DF, np.array([0.0, 0.5, 1.0, 3.3, 10.0, 1e4, 1e12, np.inf]))
    assert same(f_sf(x, dfn, dfd), stats.f.sf(x, dfn, dfd))


def test_random_arguments_and_scalars():
    rng = np.random.default_rng(5)
    x = rng.exponential(5.0, 20_000)
    k = rng.integers(1, 30, 20_000).astype(float)
    nu = rng.uniform(0.5, 300.0, 20_000)
    p = rng.uniform(1e-12, 1.0, 20_000)
    assert same(chi2_sf(x, k), stats.chi2.sf(x, k))
    assert same(f_sf(x / k, k, nu), stats.f.sf(x / k, k, nu))
    assert same(chi2_isf(p, k), stats.chi2.isf(p, k))
    # a scalar in, a numpy scalar out (float() of it is the p-value), as scipy.stats does
    assert type(chi2_sf(3.0, 2)) is np.float64 and chi2_sf(3.0, 2) == stats.chi2.sf(3.0, 2)
    assert chi2_sf(0.0, 4) == 1.0 and chi2_isf(0.05, 1) == pytest.approx(3.841458820694124)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_the_scalar_chi2_tail_is_scipy_stats_to_the_bit():
    """chi2_sf_one (a calibration's per-particle p-values) is chi2.sf of each number."""
    rng = np.random.default_rng(11)
    xs = [*X, *rng.exponential(8.0, 3000)]
    dfs = [*DF, *rng.integers(1, 40, 50).astype(float)]
    for x in xs[::7] + list(X):
        for df in dfs:
            a, b = chi2_sf_one(float(x), float(df)), float(stats.chi2.sf(x, df))
            assert type(a) is float and np.array_equal(a, b, equal_nan=True), (x, df, a, b)
