"""The array layer: named per-agent arrays, agents as row views, compiled helpers that
repeat numpy's arithmetic bit for bit."""

from __future__ import annotations

import math

import mesa
import numpy as np
import pytest

from abm import BoltzmannRule, DriftLaw, PersonalityAgent, SwarmArrays, SwarmRow
from abm.kernels import boltzmann_index, mean_std, pairwise_sum, reward_drift_update


class Walker(PersonalityAgent):
    trait_names = ("bold", "shy")
    energy = SwarmRow()
    spot = SwarmRow("position")


def _swarm(n=4):
    model = mesa.Model(rng=1)
    walkers = Walker.create_agents(model, n, traits=[[1.0, 3.0]] * n, normalized=True)
    swarm = SwarmArrays(n, traits=2, energy=0, position=2, alive=(0, bool))
    swarm.bind(walkers)
    return walkers.to_list(), swarm


def test_columns_have_one_row_per_agent_and_their_dtype():
    swarm = SwarmArrays(3, traits=2, cell=(0, np.int64), hit=(0, bool), x=0)
    assert swarm.names == ("traits", "cell", "hit", "x")
    assert swarm.traits.shape == (3, 2) and swarm.x.shape == (3,)
    assert swarm.cell.dtype == np.int64 and swarm.hit.dtype == bool
    assert not swarm.traits.any() and len(swarm) == 3 and "cell" in swarm
    assert swarm.arrays.cell is swarm.cell  # the named tuple holds the same arrays
    with pytest.raises(AttributeError, match=r"swarm has no array 'y'"):
        swarm.y  # noqa: B018


@pytest.mark.parametrize(
    ("args", "kwargs", "message"),
    [
        ((-1,), {"x": 0}, r"n must be an integer in \[0, inf\]; got -1"),
        ((3,), {}, "at least one column"),
        ((3,), {"x": -2}, r"x must be an integer in \[1, inf\]; got -2"),
    ],
)
def test_bad_columns_are_refused(args, kwargs, message):
    with pytest.raises(ValueError, match=message):
        SwarmArrays(*args, **kwargs)


def test_bind_makes_agents_views_of_their_rows():
    walkers, swarm = _swarm()
    assert [w.index for w in walkers] == [0, 1, 2, 3]
    np.testing.assert_array_equal(swarm.traits, [[0.25, 0.75]] * 4)  # traits copied in
    swarm.traits[2] = (0.6, 0.4)  # the model writes the array ...
    assert walkers[2].bold == 0.6  # ... the agent reads it
    walkers[1].shy = 3.0  # an agent's write renormalises into its row (eq. 4)
    np.testing.assert_allclose(swarm.traits[1], [0.25 / 3.25, 3.0 / 3.25])
    walkers[0].energy = 2.5
    assert swarm.energy[0] == 2.5 and type(walkers[0].energy) is float
    swarm.position[3] = (1.0, 2.0)
    np.testing.assert_array_equal(walkers[3].spot, [1.0, 2.0])
    with pytest.raises(ValueError, match="read-only"):
        walkers[3].spot[0] = 5.0
    with pytest.raises(ValueError, match=r"one agent per row \(4\); got 3"):
        swarm.bind(walkers[:3])


def test_pairwise_sum_is_numpys_sum_to_the_bit():
    rng = np.random.default_rng(0)
    for n in [*range(0, 140), 255, 256, 257, 1000, 4099]:
        a = rng.normal(size=n) * 10.0 ** rng.integers(-3, 4)
        assert pairwise_sum(a) == a.sum(), n
        col = np.stack([a, a], axis=1)[:, 0]  # a strided column, as kernels get them
        assert pairwise_sum(col) == col.sum(), n


def test_mean_std_are_numpys():
    rng = np.random.default_rng(1)
    for n in (1, 2, 7, 8, 9, 30, 129, 1000):
        a = rng.random((n, 2))[:, 1] * 3
        assert mean_std(a) == (a.mean(), a.std()), n
    assert all(math.isnan(v) for v in mean_std(np.zeros(0)))


def test_boltzmann_index_picks_what_the_rule_draws():
    """Same uniform, same action as BoltzmannRule.choose (eq. 28), over 20,000 draws."""
    rng = np.random.default_rng(2)
    for temperature in (0.2, 1.0, 5.0):
        rule = BoltzmannRule(temperature=temperature)
        for seed in range(20_000 // 3):
            u = rng.normal(size=rng.integers(1, 12)) * 3
            expected = rule.choose(np.random.default_rng(seed), u)
            assert boltzmann_index(u, rule.scale, np.random.default_rng(seed).random()) == expected


def test_reward_drift_update_is_the_drift_law_to_the_bit():
    rng = np.random.default_rng(3)
    law = DriftLaw(eta=0.07, drift="reward", normalize=True)
    for n_traits in (1, 2, 3, 9):
        traits = rng.random((50, n_traits))
        rewards = rng.normal(size=(50, n_traits)) * 4  # some rows clip to all zero
        expected = traits.copy()
        law.update(expected, rewards)  # eq. (5) with F = E, eq. (4)
        reward_drift_update(traits, rewards, 0.07)
        np.testing.assert_array_equal(traits, expected)


def test_choose_many_over_a_masked_population_draws_only_for_its_rows():
    rule = BoltzmannRule(temperature=0.7)
    utilities = np.random.default_rng(4).normal(size=(6, 5))
    active = np.array([True, False, True, True, False, True])
    picks = rule.choose_many(np.random.default_rng(9), utilities, where=active)
    one_by_one = np.random.default_rng(9)  # the same draws, row by row, active rows only
    rows = zip(utilities, active, strict=True)
    expected = [rule.choose(one_by_one, u) if a else -1 for u, a in rows]
    assert picks.tolist() == expected
    with pytest.raises(ValueError, match=r"one flag per row \(6\); got shape \(5,\)"):
        rule.choose_many(np.random.default_rng(0), utilities, where=active[:5])


def test_a_swarm_pickles_with_its_arrays():
    import pickle

    swarm = SwarmArrays(3, traits=2, hit=(0, bool))
    swarm.traits[1] = (0.2, 0.8)
    copy = pickle.loads(pickle.dumps(swarm))
    np.testing.assert_array_equal(copy.traits, swarm.traits)
    assert copy.arrays.traits is copy.traits and copy.arrays._fields == ("traits", "hit")


def test_bound_agents_pickle_as_rows_of_the_loaded_swarm():
    """numpy pickles a view as an array of its own: a bound agent's traits come back as its
    row of the loaded swarm's traits, not as a detached copy (an unbound agent's as they are)."""
    import pickle

    agents, swarm = _swarm(3)
    model = agents[0].model
    loose = Walker(model, traits=[0.3, 0.7])
    agents[1].traits = [0.1, 0.9]
    model2 = pickle.loads(pickle.dumps(model))
    by_id = {a.unique_id: a for a in model2.agents}
    copies = [by_id[a.unique_id] for a in agents]
    swarm2 = copies[0].swarm
    assert swarm2 is not swarm and all(c.swarm is swarm2 for c in copies)
    for i, c in enumerate(copies):
        assert np.shares_memory(c._traits, swarm2.traits) and c.index == i
    swarm2.traits[1] = (0.6, 0.4)  # the kernel's write is the agent's reading
    assert copies[1].traits.tolist() == [0.6, 0.4]
    assert agents[1].traits.tolist() == [0.1, 0.9]  # the original's swarm untouched
    loose2 = by_id[loose.unique_id]
    assert loose2.traits.tolist() == [0.3, 0.7] and "swarm" not in loose2.__dict__
