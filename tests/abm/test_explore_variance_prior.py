"""Our variance's prior with a reading effect (``variance_prior`` on readings x conditions of
one metric, issue 28): a reading's scale is seen at all its conditions, so a condition whose
few runs agree by chance, or all sit at a cap (an sd of 0), is not taken at its word."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.special import digamma
from scipy.stats import binomtest, chi2

from abm.explore import Target, block_test, moderated_se, paper_noise, variance_prior

ALPHA = 0.05


def _rate(rejected: np.ndarray) -> tuple[float, float, float]:
    k, n = int(rejected.sum()), rejected.size
    ci = binomtest(k, n).proportion_ci(confidence_level=0.999, method="exact")
    return k / n, ci.low, ci.high


def _per_condition(s2: np.ndarray, dof: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The old prior: each condition's own, over the readings (no reading effect)."""
    d0, s0 = np.zeros(s2.shape), np.zeros(s2.shape)
    for c in range(s2.shape[1]):
        d0[:, c], s0[:, c] = variance_prior(s2[:, c], dof[:, c])
    return d0, s0


def test_a_reading_whose_runs_all_sit_at_the_cap_takes_its_variance_from_its_own_scale():
    # exact case: log sigma^2 = condition + reading, each s2 the value whose unbiased log
    # (log s2 - digamma(d/2) + log(d/2)) is exactly log sigma^2; reading 2's runs at
    # condition 0 all at the cap (s2 = 0). The fit is exact: d0 infinite, s0^2 = sigma^2
    # everywhere, the capped cell included; its se from 2 runs of sd 0 is sigma / sqrt(2)
    cond = np.log([1e-2, 1.0, 1e4])
    reading = np.log([1.0, 4.0, 900.0, 0.25, 9.0, 2.0, 16.0, 0.5])
    sigma2 = np.exp(reading[:, None] + cond[None, :])
    dof = np.ones_like(sigma2)
    s2 = sigma2 * math.exp(digamma(0.5) - math.log(0.5))
    s2[2, 0] = 0.0
    d0, s0sq = variance_prior(s2, dof)
    assert (d0 > 1e12).all()  # infinite but for rounding
    assert s0sq == pytest.approx(sigma2, rel=1e-9)
    se, se_dof = moderated_se(np.zeros(1), np.full(1, 2), d0[2, :1], s0sq[2, :1])
    assert se[0] == pytest.approx(math.sqrt(sigma2[2, 0] / 2), rel=1e-9)
    assert (se_dof > 1e12).all()
    # without the reading effect the capped cell's prior is the readings' common one at
    # that condition, 30 times too small here
    _, old = _per_condition(s2, dof)
    assert old[2, 0] < sigma2[2, 0] / 30


@pytest.mark.parametrize("conditions", [3, 6])
def test_readings_of_different_scales_keep_the_size_at_two_runs(conditions):
    # 16 readings at sd 1, 2, 3, 5 (4 each) x conditions of scales 0.01 to 100; ours 2
    # runs, the paper one run of the same reading (paper_runs = 1): the two-sample t. The
    # per-condition prior pulls every reading to the common scale (the quiet ones'
    # variance too large, the noisy ones' too small: sizes 0.004 and 0.20); with the
    # reading effect each keeps its own, and the fit's own error counts in d0. Near
    # nominal, not exactly (the prior's fit is an approximation): measured 0.042-0.050 at
    # 6 conditions, 0.058-0.065 at 3 (tracking's N = 10, 20, 50)
    rng = np.random.default_rng(8)
    readings, r, trials = 16, 2, 500
    scales = np.array([0.01, 0.1, 1.0, 10.0, 100.0, 3.0])[:: 6 // conditions]
    sd_of = np.repeat([1.0, 2.0, 3.0, 5.0], 4)[:, None] * scales
    target = [Target("T", "y", "y", 0.0, 1.0, paper_runs=1, resolution=1e-9)]
    rejected = {"reading effect": [], "per condition": []}
    for _ in range(trials):
        x = rng.normal(size=(readings, r, conditions)) * sd_of[:, None]
        paper = rng.normal(size=(readings, conditions)) * sd_of
        sd = x.std(axis=1, ddof=1)
        dof = np.full(sd.shape, r - 1.0)
        for name, (d0, s0sq) in {
            "reading effect": variance_prior(sd**2, dof),
            "per condition": _per_condition(sd**2, dof),
        }.items():
            se, se_dof = moderated_se(sd, np.full(sd.shape, r), d0, s0sq)
            known, est = paper_noise(target, se[..., None], np.full((*sd.shape, 1), r))
            d = (x.mean(axis=1) - paper)[..., None]
            _, q, _ = block_test(d, known, est, np.eye(1), se_dof)
            rejected[name].append(chi2.sf(q, 1) < ALPHA)
    new = np.array(rejected["reading effect"])  # trials x readings x conditions
    old = np.array(rejected["per condition"])
    for g in range(4):  # each scale group on its own
        rate, low, high = _rate(new[:, 4 * g : 4 * g + 4])
        assert abs(rate - ALPHA) < 0.02, (g, rate, low, high)
    assert old[:, :4].mean() < 0.02 and old[:, 12:].mean() > 0.12


CAP = 1000.0
#: the share of missions at the 1000 s cap (gradient readings, measured: 0.73-1.00 over
#: 30 missions per N) and none for the field readings
SHARE = np.array([[0.83, 0.9, 0.87], [0.83, 0.87, 0.95], [0.87, 0.9, 0.73], [0.9, 0.9, 0.95]])
SHARE = np.vstack([SHARE, np.zeros((4, 3))])


def _missions(rng: np.random.Generator, j: int, n: int) -> np.ndarray:
    """n missions' times at N = 10, 20, 50 of planted reading j: a point mass at the cap
    beside a normal part (gradient readings twice as slow and three times as spread)."""
    slow = 1 + (j < 4)
    free = rng.normal(
        np.array([100, 150, 300.0]) * slow, np.array([50, 45, 40.0]) * (2 * slow - 1), (n, 3)
    )
    return np.where(rng.random((n, 3)) < SHARE[j], CAP, np.clip(free, 1, CAP))


def test_a_planted_truth_at_the_cap_is_rejected_far_less_with_the_reading_effect():
    # Table 7's mission time: 8 readings x 3 N, ours 2 missions, the paper the mean of 10
    # of the truth. Two missions both at the cap (sd 0) made the capped truths' variance
    # the readings' common one and rejected them in 0.23-0.33 of papers (the report's
    # quick check: Table 7 29/40); the reading effect lifts them to their own scale.
    # The point mass is not normal: the size is not nominal, measured 0.07-0.11 on 800
    rng = np.random.default_rng(2)
    target = [Target("T7", "t", "t", 0.0, 1.0, paper_runs=10, resolution=0.1 / math.sqrt(12))]
    rejected = {"reading effect": [], "per condition": []}
    for rep in range(400):
        truth = rep % 4  # the capped (gradient) truths
        runs = np.stack([_missions(rng, j, 2) for j in range(8)])  # readings x 2 x N
        paper = _missions(rng, truth, 10).mean(axis=0)
        sd = runs.std(axis=1, ddof=1)
        dof = np.ones(sd.shape)
        for name, (d0, s0sq) in {
            "reading effect": variance_prior(sd**2, dof),
            "per condition": _per_condition(sd**2, dof),
        }.items():
            se, se_dof = moderated_se(sd[truth], np.full(3, 2), d0[truth], s0sq[truth])
            known, est = paper_noise(target * 3, se, np.full(3, 2))
            d = (runs[truth].mean(axis=0) - paper)[:, None]
            _, q, _ = block_test(d, known[:, None], est[:, None], np.eye(1), se_dof)
            rejected[name].append(chi2.sf(q, 1) < ALPHA)
    old, new = np.mean(rejected["per condition"]), np.mean(rejected["reading effect"])
    assert old > 0.2 and new < 0.15 and new < old / 2, (old, new)
