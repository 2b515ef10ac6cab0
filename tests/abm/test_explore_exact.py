"""abm.explore's test at the sizes used: its null distribution against exact solutions on
planted normal truths, and P(rank 1) under the paper's noise."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd
import pytest
from scipy.special import polygamma
from scipy.stats import binomtest

from abm.explore import (
    ExploreSpec,
    Target,
    _trigamma_inverse,
    block_test,
    indistinguishable,
    moderated_se,
    rank_probability,
    score,
    variance_prior,
)

ALPHA = 0.05
#: replicates per size; the 99.9 % binomial interval around 0.05 is about +-0.008
REPLICATES = 8000


def _size_holds(rejected: np.ndarray) -> tuple[float, bool]:
    """The rejection rate and whether its 99.9 % Clopper-Pearson interval holds ALPHA."""
    k, n = int(rejected.sum()), rejected.size
    ci = binomtest(k, n).proportion_ci(confidence_level=0.999, method="exact")
    return k / n, ci.low <= ALPHA <= ci.high


def _p(q: np.ndarray, k: int) -> np.ndarray:
    from scipy.stats import chi2

    return chi2.sf(q, k)


def test_known_variance_gives_the_chi_square_and_its_size():
    rng = np.random.default_rng(11)
    k = 3
    corr = np.array([[1.0, 0.6, 0.2], [0.6, 1.0, 0.4], [0.2, 0.4, 1.0]])
    se_paper = np.array([0.5, 1.0, 2.0])
    d = rng.multivariate_normal(np.zeros(k), corr * np.outer(se_paper, se_paper), REPLICATES)
    stat, q, nu = block_test(d, se_paper, np.zeros((REPLICATES, k)), corr, np.zeros(REPLICATES))
    assert np.isinf(nu).all() and np.allclose(q, stat)  # no estimated variance: chi-square
    rate, ok = _size_holds(_p(q, k) < ALPHA)
    assert ok, rate


@pytest.mark.parametrize("n", [2, 3])
def test_our_variance_alone_estimated_from_n_runs_gives_student_t_exactly(n):
    # the paper's se negligible: stat = t^2 on n - 1 degrees of freedom, exactly
    rng = np.random.default_rng(n)
    x = rng.normal(0.0, 2.0, size=(REPLICATES, n))
    se, dof = moderated_se(x.std(axis=1, ddof=1), np.full(REPLICATES, n), np.zeros(1), np.zeros(1))
    d = x.mean(axis=1, keepdims=True) - 0.0
    stat, q, nu = block_test(d, np.array([1e-9]), se[:, None], np.eye(1), dof)
    assert nu == pytest.approx(np.full(REPLICATES, n - 1), rel=1e-6)
    rate, ok = _size_holds(_p(q, 1) < ALPHA)
    assert ok, rate
    # the chi-square the explorer used before rejects far too often at these sizes
    rate_chi2 = float((_p(stat, 1) < ALPHA).mean())
    assert rate_chi2 > 0.1, rate_chi2


@pytest.mark.parametrize("n", [2, 3])
def test_variances_moderated_over_readings_give_the_nominal_size(n):
    # 40 readings whose runs share one variance (the paper's se comparable to one run's):
    # each reading's variance from n runs is moderated by the prior fitted over all 40
    rng = np.random.default_rng(20 + n)
    readings, trials = 40, REPLICATES // 40
    rejected = []
    for _ in range(trials):
        x = rng.normal(0.0, 1.5, size=(readings, n))
        paper = rng.normal(0.0, 0.5, size=readings)
        sd = x.std(axis=1, ddof=1)
        d0, s0sq = variance_prior(sd**2, np.full(readings, n - 1))
        se, dof = moderated_se(sd, np.full(readings, n), np.full(1, d0), np.full(1, s0sq))
        d = (x.mean(axis=1) - paper)[:, None]
        _, q, _ = block_test(d, np.array([0.5]), se[:, None], np.eye(1), dof)
        rejected.append(_p(q, 1) < ALPHA)
    rate, ok = _size_holds(np.concatenate(rejected))
    assert ok, rate


def test_the_variance_prior_recovers_a_planted_one_and_stays_out_of_unequal_scales():
    rng = np.random.default_rng(5)
    s2 = 4.0 * rng.chisquare(3, size=4000) / 3  # one variance 4, 3 degrees of freedom
    d0, s0sq = variance_prior(s2, np.full(4000, 3))
    assert d0 > 100 and s0sq == pytest.approx(4.0, rel=0.05)
    # scales spread over six decades (tracking's readings): almost no pooling
    scales = 10.0 ** rng.uniform(-3, 3, size=40)
    d0, _ = variance_prior(scales * rng.chisquare(2, size=40) / 2, np.full(40, 2))
    assert d0 < 1.0
    assert variance_prior(np.array([0.0, 0.0, 1.0]), np.full(3, 2)) == (0.0, 0.0)
    for x in (1e-3, 0.5, 3.0, 1e3):
        assert float(polygamma(1, _trigamma_inverse(x))) == pytest.approx(x, rel=1e-6)


def _spec(se: float) -> ExploreSpec:
    return ExploreSpec(
        "explore_models:NoisyModel", {"x1": [0.0, 0.1]}, dict, [Target("T", "y", "y", 0.06, se)]
    )


def _runs(means: list[float], n: int) -> pd.DataFrame:
    k = len(means)
    return pd.DataFrame({"run_id": np.arange(n * k), "status": "ok", "y": np.tile(means, n)})


def test_p_rank1_of_two_readings_the_papers_se_cannot_separate_is_a_coin_toss():
    # readings at exactly 0.0 and 0.1, the paper 0.06 +- 1.0: the second ranks first when
    # the paper's number is above 0.05, P = Phi(0.01) = 0.504; without the paper's noise
    # it would rank first in every resample (0.06 is nearer 0.1)
    b = 4000
    p = rank_probability(_spec(1.0), _runs([0.0, 0.1], 5), 2, resamples=b, seed=3)
    exact = 0.5 + 0.01 / math.sqrt(2 * math.pi)
    sd = math.sqrt(exact * (1 - exact) / b)
    assert abs(p.p_rank1[1] - exact) < 4 * sd and abs(p.p_rank1_paper[1] - exact) < 4 * sd
    assert p.p_rank1.sum() == pytest.approx(1.0)
    table = score(_spec(1.0), _runs([0.0, 0.1], 5), 2).join(p, on="reading")
    leader = int(table.reading.iloc[0])
    assert leader == 1 and list(indistinguishable(table, leader)) == [0]
    # a paper precise enough separates them: the nearer reading wins every resample
    sharp = rank_probability(_spec(0.001), _runs([0.0, 0.1], 5), 2, resamples=b, seed=3)
    assert sharp.p_rank1.tolist() == [0.0, 1.0]
    table = score(_spec(0.001), _runs([0.0, 0.1], 5), 2).join(sharp, on="reading")
    assert indistinguishable(table, 1) == {}


def test_the_pooled_correlation_is_shrunk_as_ledoit_and_wolf_estimate():
    from abm.explore import _correlation, ledoit_wolf_correlation

    rng = np.random.default_rng(8)
    true = np.array([[1.0, -0.7, 0.3], [-0.7, 1.0, -0.2], [0.3, -0.2, 1.0]])
    many = rng.multivariate_normal(np.zeros(3), true, size=(4000,))
    group = np.repeat(np.arange(40), 100)
    many += group[:, None] * np.array([1.0, 5.0, -2.0])  # reading means: removed
    assert _correlation(many, group) == pytest.approx(true, abs=0.05)  # barely shrunk
    # 8 unrelated numbers from 3 runs of 8 readings: mostly shrunk toward the identity
    few = rng.standard_normal((24, 8))
    off = _correlation(few, np.repeat(np.arange(8), 3)) - np.eye(8)
    assert np.abs(off).max() < 0.2
    sklearn = pytest.importorskip("sklearn.covariance")
    z = rng.standard_normal((12, 5)) @ np.linalg.cholesky(np.eye(5) * 0.5 + 0.5).T
    z -= z.mean(axis=0)
    z /= np.sqrt((z**2).mean(axis=0))
    s = sklearn.ledoit_wolf_shrinkage(z, assume_centered=True)
    emp = z.T @ z / 12
    ref = (1 - s) * emp + s * np.trace(emp) / 5 * np.eye(5)
    ref /= np.sqrt(np.outer(np.diag(ref), np.diag(ref)))
    assert ledoit_wolf_correlation(z, 12) == pytest.approx(ref, abs=1e-12)


def test_the_predictive_density_is_the_multivariate_t_of_the_test_and_normal_without_our_noise():
    from scipy.stats import multivariate_normal, multivariate_t

    from abm.explore import block_log_density

    rng = np.random.default_rng(4)
    corr = np.array([[1.0, 0.5, -0.2], [0.5, 1.0, 0.1], [-0.2, 0.1, 1.0]])
    sp, so = np.array([0.3, 0.7, 1.1]), np.array([0.4, 0.2, 0.9])
    d = rng.normal(size=(5, 3))
    stat, _, nu = block_test(d, sp, np.tile(so, (5, 1)), corr, np.full(5, 4.0))
    v = corr * np.outer(sp, sp) + corr * np.outer(so, so)
    want = [
        multivariate_t(np.zeros(3), v, df=float(n)).logpdf(x) for x, n in zip(d, nu, strict=True)
    ]
    got = block_log_density(stat, sp, np.tile(so, (5, 1)), corr, nu)
    assert got == pytest.approx(want, rel=1e-10)
    stat, _, nu = block_test(d, sp, np.zeros((5, 3)), corr, np.zeros(5))  # no noise of ours
    want = multivariate_normal(np.zeros(3), corr * np.outer(sp, sp)).logpdf(d)
    assert block_log_density(stat, sp, np.zeros((5, 3)), corr, nu) == pytest.approx(want)
    assert block_log_density(np.array(math.inf), sp, so, corr, np.array(3.0)) == -math.inf


def test_p_truth_of_two_exact_readings_is_bayes_rule_with_the_papers_normal():
    # readings at exactly 0.0 and 0.1, the paper 0.06 +- se: P(truth = 0.1) is
    # N(0.06; 0.1, se) / (N(0.06; 0.0, se) + N(0.06; 0.1, se)) = 1 / (1 + exp(-0.002 / 2se^2))
    for se in (1.0, 0.05, 0.001):
        table = score(_spec(se), _runs([0.0, 0.1], 5), 2).set_index("reading")
        exact = 1 / (1 + math.exp(-0.002 / (2 * se**2)))
        assert table.p_truth[1] == pytest.approx(exact, rel=1e-9)
        assert table.p_truth.sum() == pytest.approx(1.0)
    # at se 0.05 the bootstrap's P(rank 1) is Phi(0.2) = 0.579, not the 0.599 of Bayes' rule
    p = rank_probability(_spec(0.05), _runs([0.0, 0.1], 5), 2, resamples=4000, seed=3)
    assert abs(p.p_rank1[1] - 0.5793) < 4 * math.sqrt(0.25 / 4000)


def test_the_reading_posterior_pools_readings_that_differ_only_in_an_inert_choice():
    import itertools

    from abm.explore import reading_posterior

    readings = [dict(a=a, b=b, c=c) for a, b, c in itertools.product([0, 1], repeat=3)]
    # additive, noiseless and effects far above the noise: the main effects take it all
    # (no interactions) and barely shrink, so the posterior is the least-squares fit of
    # 1 + 3 main effects: the means themselves, sd se * sqrt(leverage) = 0.5 * sqrt(4 / 8)
    exact = np.array([4000.0 * r["a"] + 2000 * r["b"] + 1000 * r["c"] for r in readings])
    mean, sd = reading_posterior(exact, np.full(8, 0.5), readings)
    assert mean == pytest.approx(exact, abs=1e-3)
    assert sd == pytest.approx(np.full(8, 0.5 * math.sqrt(0.5)), rel=1e-3)
    # only `a` matters; b and c add noise alone: readings with the same a share a mean
    rng = np.random.default_rng(2)
    spread = []
    for _ in range(20):
        m = np.array([3.0 * r["a"] for r in readings]) + 0.5 * rng.standard_normal(8)
        mean, _ = reading_posterior(m, np.full(8, 0.5), readings)
        spread.append([np.ptp(mean[:4]) / np.ptp(m[:4]), np.ptp(mean[4:]) / np.ptp(m[4:])])
    assert np.median(spread) < 0.5  # pooled: within a level most of the noise is gone (0.28)


def test_the_reading_posterior_of_a_number_without_spread_is_itself_without_warnings():
    import warnings

    from abm.explore import reading_posterior

    readings = [dict(a=a) for a in range(4)]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # it overflowed in the search's report section
        mean, sd = reading_posterior(np.full(4, 2.5), np.zeros(4), readings)
    assert mean.tolist() == [2.5] * 4
    assert sd.tolist() == [0.0] * 4


def test_p_truth_is_calibrated_on_planted_truths():
    # three readings 0, 0.5 and 3 (the first two one paper se apart), the paper one run of
    # a truth drawn uniformly (se 0.5, known), ours 4 runs of sd 0.5 per reading: over
    # papers, the most probable reading is the truth as often as its P(truth) says, within
    # the binomial 99 % interval (the flat-prior limit: 3 readings, one choice)
    rng = np.random.default_rng(12)
    levels = np.array([0.0, 0.5, 3.0])
    spec = ExploreSpec(
        "explore_models:NoisyModel", {"x1": list(levels)}, dict, [Target("T", "y", "y", 0.0, 0.5)]
    )
    stated, hit = [], []
    for _ in range(300):
        truth = int(rng.integers(3))
        paper = [Target("T", "y", "y", levels[truth] + 0.5 * rng.standard_normal(), 0.5)]
        y = np.tile(levels, 4) + 0.5 * rng.standard_normal(12)
        runs = pd.DataFrame({"run_id": np.arange(12), "status": "ok", "y": y})
        t = score(spec, runs, 3, targets=paper)
        top = t.loc[t.p_truth.idxmax()]
        stated.append(top.p_truth)
        hit.append(top.reading == truth)
    expected = float(np.sum(stated))
    sd = math.sqrt(float(np.sum(np.array(stated) * (1 - np.array(stated)))))
    assert abs(sum(hit) - expected) < 2.58 * sd, (sum(hit), expected)


def _one_run_papers(noise: str, runs: int, papers: int, seed: int) -> np.ndarray:
    """Per paper (one run of a truth drawn uniformly from 6 readings, 3 numbers, readings
    0.3 apart on a line): the fitted temperature, the most probable reading's P(truth) and
    whether it is the truth; ours ``runs`` runs per reading of the same noise."""
    rng = np.random.default_rng(seed)
    levels = np.linspace(0.0, 1.5, 6)
    mean = levels[:, None] * np.array([1.0, -0.5, 0.7])

    def draw(size: Any) -> np.ndarray:
        if noise == "normal":
            return rng.standard_normal(size)
        return rng.standard_t(3, size) / math.sqrt(3)  # unit variance, heavy tails

    out = []
    for _ in range(papers):
        truth = int(rng.integers(6))
        x = mean[truth] + draw(3)
        targets = [
            Target("T", f"y{i}", f"y{i}", float(x[i]), 1.0, paper_runs=1, resolution=1e-6)
            for i in range(3)
        ]
        spec = ExploreSpec("explore_models:NoisyModel", {"x1": list(levels)}, dict, targets)
        y = np.tile(mean, (runs, 1)) + draw((runs * 6, 3))
        frame = pd.DataFrame(
            {"run_id": np.arange(runs * 6), "status": "ok", **{f"y{i}": y[:, i] for i in range(3)}}
        )
        t = score(spec, frame, 6)
        top = t.loc[t.p_truth.idxmax()]
        out.append((t.temperature.iloc[0], top.p_truth, top.reading == truth))
    return np.array(out, dtype=float)


def _within_binomial(stated: np.ndarray, hit: np.ndarray) -> bool:
    sd = math.sqrt(float(np.sum(stated * (1 - stated))))
    return abs(hit.sum() - stated.sum()) < 2.58 * sd


def test_p_truths_temperature_is_one_for_normal_runs_and_tempers_heavy_tails_to_calibration():
    # normal runs, 10 per reading: the held-out runs' best temperature is the cap, 1, and
    # P(truth) of the most probable reading is the truth as often as it says (99 %)
    lam, stated, hit = _one_run_papers("normal", 10, 100, seed=1).T
    assert np.median(lam) == 1.0
    assert _within_binomial(stated, hit)
    # heavy-tailed runs (Student's t on 3 dof), 4 per reading: the normal predictive is too
    # sharp, the held-out runs say so (temperature below 1) and the tempered P(truth) is
    # calibrated within the binomial 99 % interval
    lam, stated, hit = _one_run_papers("t3", 4, 150, seed=2).T
    assert np.median(lam) < 0.9
    assert _within_binomial(stated, hit), (stated.sum(), hit.sum())


def test_p_truth_is_untempered_without_one_run_targets():
    table = score(_spec(0.05), _runs([0.0, 0.1], 5), 2)
    assert (table.temperature == 1.0).all()


def test_the_held_out_blups_stacked_are_the_blups_one_at_a_time_to_the_bit():
    """_temperature's BLUPs of every held-out run at once (_blup_rows) are _blup's row by
    row, bit for bit (the stacked inverses are LAPACK per matrix)."""
    from abm.studies.explore.posterior import _blup
    from abm.studies.explore.temperature import _blup_rows

    rng = np.random.default_rng(31)
    for _ in range(40):
        n, rows = int(rng.integers(2, 18)), int(rng.integers(1, 50))
        b = rng.normal(size=(n, n))
        k = b @ b.T * rng.uniform(0.01, 10.0)
        m = rng.normal(size=(rows, n)) * 3.0
        s2 = rng.uniform(1e-3, 2.0, size=(rows, n))
        scale = float(rng.uniform(0.1, 10.0))
        mean, sd = _blup_rows(m, s2, k, scale)
        for r in range(rows):
            one_mean, one_sd = _blup(m[r], s2[r], k, scale)
            assert np.array_equal(mean[r], one_mean) and np.array_equal(sd[r], one_sd)
