"""Trait laws: normalisation (eq. 4), updates (eq. 5, 16, 26-27, 44-45), no NaN ever."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from abm.core import traits as T
from abm.traits import (
    adapt_traits,
    delta_over_reward_step,
    fictitious_play_drift,
    normalize_traits,
    pseudo_inverse_reward,
    relative_reward_step,
    right_pseudo_inverse,
    shared_right_pseudo_inverse,
    trait_update,
)

finite = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)
vectors = arrays(np.float64, st.integers(1, 8), elements=finite)
swarms = arrays(np.float64, st.tuples(st.integers(1, 5), st.integers(1, 6)), elements=finite)


def test_normalize_scales_to_simplex():
    np.testing.assert_allclose(normalize_traits([1.0, 3.0]), [0.25, 0.75])


def test_normalize_clips_negatives_before_scaling():
    np.testing.assert_allclose(normalize_traits([-1.0, 1.0, 3.0]), [0.0, 0.25, 0.75])


def test_normalize_all_zero_gives_uniform():
    np.testing.assert_allclose(normalize_traits([0.0, -2.0, 0.0, 0.0]), [0.25] * 4)


def test_normalize_works_row_wise_on_a_swarm():
    out = normalize_traits(np.array([[1.0, 1.0], [0.0, 0.0], [3.0, 1.0]]))
    np.testing.assert_allclose(out, [[0.5, 0.5], [0.5, 0.5], [0.75, 0.25]])


@given(swarms)
def test_normalize_property(g):
    out = normalize_traits(g)
    assert np.all(np.isfinite(out))
    assert np.all(out >= 0)
    np.testing.assert_allclose(out.sum(axis=-1), 1.0)


def test_trait_update_is_eq5():
    np.testing.assert_allclose(trait_update([0.5, 0.5], [1.0, -1.0], 0.1), [0.6, 0.4])


def test_fictitious_play_drift_is_eq16():
    np.testing.assert_allclose(fictitious_play_drift([0.2, 0.8], [1.0, 0.0]), [0.8, -0.8])


def test_pseudo_inverse_reward_maps_back_to_the_best_response():
    rng = np.random.default_rng(0)
    a = rng.random((3, 5))
    beta = np.array([0.0, 1.0, 0.0])
    np.testing.assert_allclose(a @ pseudo_inverse_reward(a, beta), beta, atol=1e-12)
    np.testing.assert_allclose(a @ right_pseudo_inverse(a), np.eye(3), atol=1e-12)
    # it is the minimum-norm solution, which numpy's pinv also gives
    np.testing.assert_allclose(right_pseudo_inverse(a), np.linalg.pinv(a), atol=1e-10)


def test_relative_step_is_eq26():
    np.testing.assert_allclose(relative_reward_step([1.0, 3.0]), [0.25, 0.75])
    np.testing.assert_allclose(relative_reward_step([2.0, -1.0]), [2.0, -1.0])


def test_relative_step_zero_denominator_gives_zero_step():
    np.testing.assert_array_equal(relative_reward_step([1.0, -1.0]), [0.0, 0.0])
    np.testing.assert_array_equal(relative_reward_step([0.0, 0.0, 0.0]), [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(relative_reward_step([1e-12, 0.0]), [0.0, 0.0])


def test_relative_step_clip_bounds_huge_steps():
    out = relative_reward_step([1.0, -1.0 + 1e-6], clip=1.0)
    np.testing.assert_array_equal(out, [1.0, -1.0])


def test_delta_over_reward_step_is_eq45():
    delta = np.array([[1.0, -1.0], [3.0, 0.0]])
    reward = np.array([[2.0, 2.0], [0.0, 0.0]])
    np.testing.assert_allclose(delta_over_reward_step(delta, reward), [[0.25, -0.25], [0, 0]])
    # with Delta E in place of E it is eq. (26)
    np.testing.assert_allclose(delta_over_reward_step(reward, reward), relative_reward_step(reward))


@given(vectors, vectors, st.floats(0.0, 1.0))
def test_adaptation_laws_never_nan_and_stay_on_simplex(gamma, reward, eta):
    n = min(len(gamma), len(reward))
    gamma, reward = gamma[:n], reward[:n]
    steps = (
        relative_reward_step(reward, clip=1.0),
        delta_over_reward_step(reward, gamma, clip=1.0),
        delta_over_reward_step(reward, gamma),
        reward,
    )
    for step in steps:
        out = adapt_traits(normalize_traits(gamma), step, eta)
        assert np.all(np.isfinite(out))
        assert np.all(out >= 0)
        np.testing.assert_allclose(out.sum(), 1.0)


@given(vectors)
def test_all_zero_rewards_leave_traits_unchanged(gamma):
    g = normalize_traits(gamma)
    out = adapt_traits(g, relative_reward_step(np.zeros_like(g)), 0.5)
    np.testing.assert_allclose(out, g)


def test_adapt_without_normalisation_keeps_raw_values():
    np.testing.assert_allclose(
        adapt_traits([0.5, 0.5], [2.0, -2.0], 0.5, normalize=False), [1.5, -0.5]
    )


@pytest.mark.parametrize("fn", [relative_reward_step, lambda x: delta_over_reward_step(x, x)])
def test_steps_are_vectorised_over_robots(fn):
    x = np.array([[1.0, 1.0, 2.0], [0.0, 0.0, 0.0], [1.0, -1.0, 0.0]])
    out = fn(x)
    assert out.shape == x.shape
    np.testing.assert_allclose(out[0], [0.25, 0.25, 0.5])
    np.testing.assert_array_equal(out[1:], 0.0)


def test_the_shared_pseudo_inverse_is_the_solved_one_per_mapping_value():
    rng = np.random.default_rng(5)
    a = rng.random((3, 5))
    first, again = shared_right_pseudo_inverse(a), shared_right_pseudo_inverse(a.copy())
    solved = right_pseudo_inverse(a)
    assert first.tobytes() == solved.tobytes() and first.strides == solved.strides
    assert again is not first and first.flags.writeable  # a new array each call
    first[...] = 0.0  # writing to one leaves what is kept as it was
    np.testing.assert_array_equal(shared_right_pseudo_inverse(a), solved)
    np.testing.assert_allclose(a @ shared_right_pseudo_inverse(a), np.eye(3), atol=1e-12)
    b = a.copy()
    b[0, 0] = np.nextafter(b[0, 0], 2.0)  # one bit of one entry: another mapping
    assert shared_right_pseudo_inverse(b).tobytes() == right_pseudo_inverse(b).tobytes()
    assert shared_right_pseudo_inverse(b).tobytes() != solved.tobytes()
    assert T._kept_pseudo_inverse.cache_info().maxsize == T.PSEUDO_INVERSES_KEPT
