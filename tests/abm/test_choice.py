"""Boltzmann action choice (eq. 28) and sampling."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from abm.choice import (
    as_distribution,
    boltzmann_choice,
    boltzmann_probabilities,
    sample_index,
    two_action_probability,
)


def test_matches_eq28_directly():
    u = np.array([1.0, 0.0, -2.0])
    k, t = 3.0, 0.7
    direct = k ** (u / t) / np.sum(k ** (u / t))
    np.testing.assert_allclose(boltzmann_probabilities(u, k=k, temperature=t), direct)


def test_paper_defaults_are_softmax():
    u = np.array([0.3, 1.2])
    np.testing.assert_allclose(boltzmann_probabilities(u), np.exp(u) / np.exp(u).sum())


def test_higher_k_exploits_more():
    u = np.array([1.0, 0.0])
    assert boltzmann_probabilities(u, k=10)[0] > boltzmann_probabilities(u, k=math.e)[0]


def test_higher_temperature_explores_more():
    u = np.array([1.0, 0.0])
    hot = boltzmann_probabilities(u, temperature=10)[0]
    cold = boltzmann_probabilities(u, temperature=0.1)[0]
    assert 0.5 < hot < cold


@given(arrays(np.float64, st.integers(1, 6), elements=st.floats(-1e300, 1e300)))
def test_always_finite_probabilities(u):
    p = boltzmann_probabilities(u)
    assert np.all(np.isfinite(p))
    np.testing.assert_allclose(p.sum(), 1.0)


@given(st.floats(-1e6, 1e6), st.floats(-1e6, 1e6))
def test_two_action_form_equals_general_form(u1, u2):
    p = two_action_probability(u1, u2)
    q = boltzmann_probabilities(np.array([u1, u2]))[0]
    assert math.isfinite(p)
    assert p == pytest.approx(q, abs=1e-12)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan")])
def test_bad_k_or_temperature_named(bad):
    with pytest.raises(ValueError, match="k must"):
        boltzmann_probabilities([0.0, 1.0], k=bad)
    with pytest.raises(ValueError, match="temperature must"):
        boltzmann_probabilities([0.0, 1.0], temperature=bad)


def test_sampling_frequencies_follow_probabilities():
    rng = np.random.default_rng(1)
    p = np.array([0.2, 0.5, 0.3])
    draws = np.bincount([sample_index(rng, p) for _ in range(20000)], minlength=3) / 20000
    np.testing.assert_allclose(draws, p, atol=0.015)


def test_boltzmann_choice_never_picks_a_zero_probability_action():
    rng = np.random.default_rng(2)
    picks = {boltzmann_choice(rng, np.array([0.0, -1e6, 0.0])) for _ in range(500)}
    assert picks == {0, 2}


def test_as_distribution_clips_and_renormalises():
    np.testing.assert_allclose(as_distribution([-1.0, 1.0, 3.0]), [0, 0.25, 0.75])
    np.testing.assert_allclose(as_distribution([0.0, 0.0]), [0.5, 0.5])


# -- choice-rule objects and one validation (issue 11) -------------------------------------
from abm.choice import BoltzmannRule, LogisticRule  # noqa: E402


@pytest.mark.parametrize(
    "call",
    [
        lambda: two_action_probability(1.0, 0.0, temperature=0),
        lambda: boltzmann_probabilities(np.zeros(2), temperature=0),
        lambda: BoltzmannRule(temperature=0),
        lambda: LogisticRule(temperature=0),
    ],
)
def test_zero_temperature_is_a_value_error_everywhere(call):
    with pytest.raises(ValueError, match=r"temperature must be in \(0, inf\); got 0"):
        call()


def test_logistic_rule_is_eq28_for_two_actions():
    rule = LogisticRule(k=3.0, temperature=0.5)
    u1, u2 = np.array([0.2, 1.0]), np.array([0.7, -1.0])
    direct = boltzmann_probabilities(np.stack([u1, u2], axis=-1), k=3.0, temperature=0.5)[:, 0]
    np.testing.assert_allclose(rule.probability(u1, u2), direct)
    rng = np.random.default_rng(1)
    draws = rule.choose(rng, np.full(20_000, 1.0), np.zeros(20_000))
    p = float(rule.probability(1.0, 0.0))
    assert abs((draws == 0).mean() - p) < 4 * np.sqrt(p * (1 - p) / 20_000)
    assert rule.choose(np.random.default_rng(0), 50.0, 0.0) == 0


def test_boltzmann_rule_draws_like_boltzmann_choice():
    rule = BoltzmannRule(k=2.0)
    u = np.array([0.0, 1.0, 2.0])
    a = [rule.choose(np.random.default_rng(s), u) for s in range(50)]
    b = [boltzmann_choice(np.random.default_rng(s), u, k=2.0) for s in range(50)]
    assert a == b
    many = rule.choose_many(np.random.default_rng(2), np.tile(u, (30_000, 1)))
    freq = np.bincount(many, minlength=3) / 30_000
    np.testing.assert_allclose(freq, rule.probabilities(u), atol=0.015)
