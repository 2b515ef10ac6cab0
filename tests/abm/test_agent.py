"""PersonalityAgent: named traits on a Mesa Agent, optionally a view of a swarm array."""

import mesa
import numpy as np
import pytest

from abm.agent import PersonalityAgent


class Robot(PersonalityAgent):
    trait_names = ("courage", "fear", "cooperation")


def test_traits_by_name_and_dominant():
    model = mesa.Model(rng=0)
    robot = Robot(model, [0.2, 0.5, 0.3])
    assert robot.trait("fear") == 0.5
    assert robot.dominant_trait == "fear"
    assert robot.trait_dict() == {"courage": 0.2, "fear": 0.5, "cooperation": 0.3}
    assert robot in model.agents
    with pytest.raises(ValueError, match="trait name must be one of"):
        robot.trait("anger")


def test_normalised_agent_stays_on_the_simplex():
    robot = Robot(mesa.Model(rng=0), [2.0, 1.0, 1.0], normalized=True)
    np.testing.assert_allclose(robot.traits, [0.5, 0.25, 0.25])
    robot.traits = [-1.0, 1.0, 3.0]
    np.testing.assert_allclose(robot.traits, [0.0, 0.25, 0.75])


def test_unnormalised_agent_keeps_raw_values():
    agent = PersonalityAgent(mesa.Model(rng=0), [2.0, -1.0])
    assert agent.trait_names == ("trait_1", "trait_2")
    agent.set_traits([3.0, 4.0])
    np.testing.assert_array_equal(agent.traits, [3.0, 4.0])


def test_bound_traits_share_the_swarm_array():
    model = mesa.Model(rng=0)
    swarm = np.zeros((2, 3))
    robots = [Robot(model, [1.0, 0.0, 0.0]), Robot(model, [0.0, 0.0, 1.0])]
    for row, robot in zip(swarm, robots, strict=True):
        robot.bind_traits(row)
    np.testing.assert_array_equal(swarm, [[1, 0, 0], [0, 0, 1]])
    robots[0].set_traits([0.0, 1.0, 0.0])
    np.testing.assert_array_equal(swarm[0], [0, 1, 0])
    swarm[1] = [0.5, 0.5, 0.0]
    assert robots[1].dominant_trait == "courage"


def test_shape_errors_are_named():
    model = mesa.Model(rng=0)
    with pytest.raises(ValueError, match="one value per trait name"):
        Robot(model, [1.0, 0.0])
    robot = Robot(model, [1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"traits must have shape \(3,\)"):
        robot.set_traits([1.0])
