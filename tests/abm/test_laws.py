"""Adaptation laws as objects (eq. 5, 16, 26, 44, 45), vectorised over (N, n)."""

import numpy as np
import pytest

from abm.laws import DriftLaw, RelativeRewardLaw, RewardNormalisedLaw
from abm.traits import (
    adapt_traits,
    delta_over_reward_step,
    fictitious_play_drift,
    normalize_traits,
    relative_reward_step,
    trait_update,
)


def _reference_run(traits, rewards_seq, acted_seq, adaptive, *, eq, eta, tol, clip, skip=True):
    """The tracking model's hand-written loop (round 1), kept here as the reference."""
    traits = traits.copy()
    prev = np.zeros_like(traits)
    has_prev = np.zeros(len(traits), dtype=bool)
    for rewards, acted in zip(rewards_seq, acted_seq, strict=True):
        update = acted & adaptive & has_prev if skip else acted & adaptive
        if update.any():
            reward = rewards[update]
            delta = reward - prev[update]
            if eq == 26:
                step = relative_reward_step(delta, tol=tol, clip=clip)
            else:
                step = delta_over_reward_step(delta, reward, tol=tol, clip=clip)
            traits[update] = adapt_traits(traits[update], step, eta)
        prev[acted] = rewards[acted]
        has_prev |= acted
    return traits


@pytest.mark.parametrize(
    ("law_cls", "eq", "clip", "skip"),
    [
        (RelativeRewardLaw, 26, 1.0, True),
        (RelativeRewardLaw, 26, None, True),
        (RewardNormalisedLaw, 45, None, True),
        (RewardNormalisedLaw, 45, 1.0, False),
    ],
)
def test_reward_step_laws_are_bit_identical_to_the_tracking_loop(law_cls, eq, clip, skip):
    rng = np.random.default_rng(5)
    n = 40
    traits = normalize_traits(rng.random((n, 3)))
    rewards_seq = [rng.normal(size=(n, 3)) for _ in range(30)]
    acted_seq = [rng.random(n) < 0.8 for _ in range(30)]
    adaptive = rng.random(n) < 0.9
    expected = _reference_run(
        traits, rewards_seq, acted_seq, adaptive, eq=eq, eta=0.3, tol=1e-9, clip=clip, skip=skip
    )
    law = law_cls(eta=0.3, tol=1e-9, clip=clip, skip_first=skip)
    ours = traits.copy()
    for rewards, acted in zip(rewards_seq, acted_seq, strict=True):
        law.update(ours, rewards, where=acted, adapt=adaptive)
    np.testing.assert_array_equal(ours, expected)
    assert not np.array_equal(ours, traits)


def test_first_reward_is_only_remembered():
    law = RelativeRewardLaw(eta=0.5)
    gamma = np.array([0.5, 0.5])
    assert np.array_equal(law.step(gamma, np.array([1.0, 0.0])), gamma)
    # Delta E = (1, 2) - (1, 0) = (0, 2); step = Delta E / sum Delta E = (0, 1)   eq. (26)
    np.testing.assert_allclose(law.step(gamma, np.array([1.0, 2.0])), [0.5, 1.0] / np.float64(1.5))
    law.reset()
    assert np.array_equal(law.step(gamma, np.array([3.0, 3.0])), gamma)


def test_without_skip_first_previous_reward_is_zero():
    law = RewardNormalisedLaw(eta=1.0, skip_first=False, normalize=False)
    # Delta E = E - 0, step = E / sum E = (0.25, 0.75)   eq. (45)
    np.testing.assert_allclose(law.step(np.zeros(2), np.array([1.0, 3.0])), [0.25, 0.75])


def test_zero_denominator_gives_no_move_and_clip_bounds_the_step():
    law = RelativeRewardLaw(eta=1.0, skip_first=False, normalize=False)
    gamma = np.array([0.2, 0.8])
    np.testing.assert_array_equal(law.step(gamma, np.array([1.0, -1.0])), gamma)  # sum 0
    clipped = RelativeRewardLaw(eta=1.0, skip_first=False, normalize=False, clip=2.0)
    # Delta E = (3, -2.9): sum 0.1, raw step (30, -29), clipped to (2, -2)
    np.testing.assert_allclose(clipped.step(gamma, np.array([3.0, -2.9])), [2.2, -1.2])


def test_drift_law_is_eq5_with_eq16():
    gamma = np.array([[0.1, 0.9], [0.6, 0.4]])
    reward = np.array([[1.0, 0.0], [0.0, 1.0]])
    law = DriftLaw(eta=0.1)
    expected = trait_update(gamma, fictitious_play_drift(gamma, reward), 0.1)
    np.testing.assert_array_equal(law.step(gamma, reward), expected)
    reward_law = DriftLaw(eta=0.5, drift="reward", normalize=True)
    np.testing.assert_allclose(
        reward_law.step(gamma[0], np.array([0.0, 1.0])), np.array([0.1, 1.4]) / 1.5
    )


def test_shape_change_without_reset_is_refused():
    law = RelativeRewardLaw(eta=0.1)
    law.step(np.ones((3, 2)) / 2, np.ones((3, 2)))
    with pytest.raises(ValueError, match=r"keep the shape \(3, 2\)"):
        law.step(np.ones((4, 2)) / 2, np.ones((4, 2)))


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: DriftLaw(eta=-0.1), r"eta must be in \[0, inf\)"),
        (lambda: DriftLaw(eta=0.1, drift="nope"), "drift must be one of"),
        (lambda: RelativeRewardLaw(eta=0.1, clip=0), "clip must be in"),
        (lambda: RewardNormalisedLaw(eta=0.1, tol=-1), "tol must be in"),
    ],
)
def test_parameters_are_validated(make, message):
    with pytest.raises(ValueError, match=message):
        make()
