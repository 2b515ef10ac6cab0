"""Traits stay valid: NaN / inf writes refused naming the trait, laws refusing
non-finite rewards naming the law and the row, DriftLaw's where= / adapt=, and array
reporters that leave removed agents out."""

from __future__ import annotations

import math

import mesa
import numpy as np
import pytest

from abm.agent import PersonalityAgent
from abm.laws import DriftLaw, RelativeRewardLaw, RewardNormalisedLaw
from abm.reporters import trait_reporters
from abm.traits import normalize_traits, trait_update


class Citizen(PersonalityAgent):
    trait_names = ("trust", "greed")


@pytest.mark.parametrize("normalized", [True, False])
@pytest.mark.parametrize("bad", [math.inf, -math.inf, math.nan])
def test_a_non_finite_trait_write_is_refused_naming_the_trait(normalized, bad):
    model = mesa.Model(rng=1)
    agent = Citizen(model, traits=[0.3, 0.7], normalized=normalized)
    with pytest.raises(ValueError, match=rf"Citizen {agent.unique_id} .*'trust' is {bad}"):
        agent.trust = bad
    with pytest.raises(ValueError, match=rf"'greed' is {bad}"):
        agent.traits = [0.5, bad]
    with pytest.raises(ValueError, match=rf"'greed' is {bad}"):
        agent.set_trait("greed", bad)
    assert agent.traits.tolist() == [0.3, 0.7]  # unchanged
    with pytest.raises(ValueError, match=rf"'trust' is {bad}"):
        Citizen(model, traits=[bad, 0.5], normalized=normalized)


def test_a_refused_write_leaves_the_swarm_array_as_it_was():
    model = mesa.Model(rng=1)
    swarm = np.array([[0.2, 0.8], [0.6, 0.4]])
    agents = [Citizen(model, traits=row, normalized=True) for row in swarm]
    for agent, row in zip(agents, swarm, strict=True):
        agent.bind_traits(row)
    with pytest.raises(ValueError, match="'trust' is nan"):
        agents[1].trust = float("nan")
    assert swarm.tolist() == [[0.2, 0.8], [0.6, 0.4]]
    agents[1].trust = 0.4  # a finite write still renormalises into the array (eq. 4)
    assert swarm[1].tolist() == pytest.approx([0.5, 0.5])


def test_normalize_traits_refuses_nan_and_inf_naming_the_entry():
    # before: inf gave [nan, 0.0] (with a numpy warning) and nan the uniform [0.5, 0.5]
    with pytest.raises(ValueError, match="entry 1 is inf"):
        normalize_traits([0.2, math.inf])
    with pytest.raises(ValueError, match="row 1, entry 0 is nan"):
        normalize_traits([[0.2, 0.8], [math.nan, 1.0]])
    assert normalize_traits([[0.0, 0.0], [1.0, 3.0]]).tolist() == [[0.5, 0.5], [0.25, 0.75]]


LAWS = [
    lambda: DriftLaw(eta=0.1, drift="reward", normalize=True),
    lambda: DriftLaw(eta=0.1),
    lambda: RelativeRewardLaw(eta=0.1, skip_first=False),
    lambda: RewardNormalisedLaw(eta=0.1),
]


@pytest.mark.parametrize("make", LAWS)
@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_laws_refuse_a_non_finite_reward_naming_the_law_and_the_row(make, bad):
    law = make()
    traits = normalize_traits(np.random.default_rng(2).random((4, 2)))
    rewards = np.ones((4, 2))
    law.update(traits, rewards)  # the reward-step laws now remember a first reward
    before = traits.copy()
    memory = None if not hasattr(law, "previous") else law.previous.copy()
    rewards[2, 1] = bad
    name = type(law).__name__
    with pytest.raises(ValueError, match=rf"^{name}: rewards .* row 2, entry 1 is {bad}$"):
        law.update(traits, rewards)
    np.testing.assert_array_equal(traits, before)  # nothing written
    if memory is not None:
        np.testing.assert_array_equal(law.previous, memory)  # nothing remembered
    with pytest.raises(ValueError, match=rf"^{name}: rewards .* entry 0 is {bad}$"):
        make().step(traits[0], np.array([bad, 1.0]))  # one agent's vector
    # a row that did not act is not read: its reward may be NaN
    out = law.step(traits, rewards, where=np.array([True, True, False, True]))
    assert np.isfinite(out).all() and out[2].tolist() == traits[2].tolist()


def test_an_agent_adapting_with_a_non_finite_reward_names_itself_and_the_law():
    model = mesa.Model(rng=1)
    agent = Citizen(model, traits=[0.3, 0.7], normalized=True)
    law = DriftLaw(eta=0.5, drift="reward", normalize=True)
    with pytest.raises(ValueError, match=rf"^agent {agent.unique_id}: DriftLaw: rewards"):
        agent.adapt(law, np.array([1.0, math.inf]))
    assert agent.traits.tolist() == [0.3, 0.7]


def test_a_drift_that_yields_non_finite_traits_is_refused():
    law = DriftLaw(eta=1.0, drift=lambda g, e: np.log(e))  # log(0) = -inf
    with np.errstate(divide="ignore"), pytest.raises(ValueError, match="drifted traits"):
        law.step(np.array([[0.5, 0.5]]), np.array([[1.0, 0.0]]))


def test_drift_law_where_and_adapt_move_only_the_chosen_rows():
    rng = np.random.default_rng(3)
    traits = normalize_traits(rng.random((5, 3)))
    rewards = rng.random((5, 3))
    law = DriftLaw(eta=0.3, drift="reward", normalize=True)
    where = np.array([True, True, False, True, False])
    adapt = np.array([True, False, True, True, True])
    out = law.step(traits, rewards, where=where, adapt=adapt)
    moved = where & adapt  # rows 0 and 3
    np.testing.assert_array_equal(out[~moved], traits[~moved])
    np.testing.assert_array_equal(out[moved], law.step(traits[moved], rewards[moved]))
    assert not np.array_equal(out[moved], traits[moved])
    # no mask: the same bits as eq. (5) then eq. (4) over the whole array
    np.testing.assert_array_equal(
        law.step(traits, rewards), normalize_traits(trait_update(traits, rewards, 0.3))
    )
    in_place = traits.copy()
    law.update(in_place, rewards, adapt=adapt)
    np.testing.assert_array_equal(in_place[~adapt], traits[~adapt])
    single = law.step(traits[0], rewards[0], adapt=np.array([False]))
    np.testing.assert_array_equal(single, traits[0])
    with pytest.raises(ValueError, match=r"adapt must have one bool per row \(5\)"):
        law.step(traits, rewards, adapt=np.array([True, False]))


def test_array_reporters_leave_a_removed_agents_row_out():
    model = mesa.Model(rng=1)
    model.traits = np.array([[0.2, 0.8], [0.6, 0.4], [0.9, 0.1]])
    agents = [Citizen(model, traits=row) for row in model.traits]
    for agent, row in zip(agents, model.traits, strict=True):
        agent.bind_traits(row)
    by_array = trait_reporters(Citizen.trait_names, array="traits")["model_reporters"]
    assert by_array["mean_trust"](model) == pytest.approx(1.7 / 3)
    agents[1].remove()  # its row stays in model.traits
    by_agents = trait_reporters(Citizen.trait_names)["model_reporters"]
    assert by_array["mean_trust"](model) == pytest.approx(0.55)
    for key in by_agents:
        assert by_array[key](model) == pytest.approx(by_agents[key](model), abs=1e-15)
    Citizen(model, traits=[0.5, 0.5])  # carries the traits but views no row
    agents[2].remove()
    with pytest.raises(ValueError, match=r"reads no row of model\.traits"):
        by_array["mean_trust"](model)
