"""Standard trait reporters: mean_/std_ at model level, <trait> at agent level."""

import math

import mesa
import numpy as np
import pytest

from abm.agent import PersonalityAgent
from abm.reporters import trait_reporters


class Bot(PersonalityAgent):
    trait_names = ("bold", "shy")


class Plain(mesa.Agent):
    pass


def _model():
    model = mesa.Model(rng=0)
    Bot(model, traits=[0.2, 0.8])
    Bot(model, traits=[0.6, 0.4])
    Plain(model)
    return model


def test_means_spreads_and_agent_values():
    model = _model()
    dc = mesa.DataCollector(**trait_reporters(Bot.trait_names))
    dc.collect(model)
    row = dc.get_model_vars_dataframe().iloc[0]
    assert row["mean_bold"] == pytest.approx(0.4)
    assert row["std_bold"] == pytest.approx(0.2)  # population spread of (0.2, 0.6)
    assert row["mean_shy"] == pytest.approx(0.6)
    agents = dc.get_agent_vars_dataframe()
    assert agents["bold"].tolist()[:2] == [0.2, 0.6]
    assert math.isnan(agents["bold"].tolist()[2])  # the plain agent has no traits


def test_names_never_collide_with_batch_run():
    params = trait_reporters(["bold"], model_reporters={"n": lambda m: len(m.agents)})
    assert set(params["model_reporters"]) == {"mean_bold", "std_bold", "n"}
    assert set(params["agent_reporters"]) == {"bold"}
    with pytest.raises(ValueError, match="already a standard trait reporter"):
        trait_reporters(["bold"], model_reporters={"mean_bold": "x"})
    with pytest.raises(ValueError, match="differ between model and agent level"):
        trait_reporters(["bold"], model_reporters={"bold": "x"})


def test_group_can_be_narrowed_and_empty_group_is_nan():
    model = _model()
    rep = trait_reporters(["bold"], agents=lambda m: m.agents.select(lambda a: False))
    assert math.isnan(rep["model_reporters"]["mean_bold"](model))
    everyone = trait_reporters(["bold"])["model_reporters"]["std_bold"](model)
    assert everyone == pytest.approx(np.std([0.2, 0.6]))


def test_array_source_gives_the_same_numbers():
    model = _model()
    model.traits = np.array([[a.bold, a.shy] for a in model.agents if isinstance(a, Bot)])
    by_agents = trait_reporters(Bot.trait_names)["model_reporters"]
    by_array = trait_reporters(Bot.trait_names, array="traits")["model_reporters"]
    for key in by_agents:
        assert by_array[key](model) == pytest.approx(by_agents[key](model), abs=1e-15)
    with pytest.raises(ValueError, match="not both"):
        trait_reporters(["bold"], array="traits", agents=lambda m: m.agents)
