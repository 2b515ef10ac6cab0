"""PersonalityAgent: named traits on a Mesa Agent, optionally a view of a swarm array."""

import mesa
import numpy as np
import pytest

from abm.agent import PersonalityAgent


class Robot(PersonalityAgent):
    trait_names = ("courage", "fear", "cooperation")


def test_traits_by_name_and_dominant():
    model = mesa.Model(rng=0)
    robot = Robot(model, traits=[0.2, 0.5, 0.3])
    assert robot.trait("fear") == 0.5
    assert robot.dominant_trait == "fear"
    assert robot.trait_dict() == {"courage": 0.2, "fear": 0.5, "cooperation": 0.3}
    assert robot in model.agents
    with pytest.raises(ValueError, match="trait name must be one of"):
        robot.trait("anger")


def test_normalised_agent_stays_on_the_simplex():
    robot = Robot(mesa.Model(rng=0), traits=[2.0, 1.0, 1.0], normalized=True)
    np.testing.assert_allclose(robot.traits, [0.5, 0.25, 0.25])
    robot.traits = [-1.0, 1.0, 3.0]
    np.testing.assert_allclose(robot.traits, [0.0, 0.25, 0.75])


def test_unnormalised_agent_keeps_raw_values():
    agent = PersonalityAgent(mesa.Model(rng=0), traits=[2.0, -1.0])
    assert agent.trait_names == ("trait_1", "trait_2")
    agent.set_traits([3.0, 4.0])
    np.testing.assert_array_equal(agent.traits, [3.0, 4.0])


def test_bound_traits_share_the_swarm_array():
    model = mesa.Model(rng=0)
    swarm = np.zeros((2, 3))
    robots = [Robot(model, traits=[1.0, 0.0, 0.0]), Robot(model, traits=[0.0, 0.0, 1.0])]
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
        Robot(model, traits=[1.0, 0.0])
    robot = Robot(model, traits=[1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"traits must have shape \(3,\)"):
        robot.set_traits([1.0])


# -- composing with Mesa's own agents (issue 11) ------------------------------------------
from mesa.discrete_space import CellAgent, FixedAgent, OrthogonalMooreGrid  # noqa: E402
from mesa.experimental.continuous_space import (  # noqa: E402
    ContinuousSpace,
    ContinuousSpaceAgent,
)


class SpaceRobot(PersonalityAgent, ContinuousSpaceAgent):
    trait_names = ("bold", "shy")


class SpaceRobotMesaFirst(ContinuousSpaceAgent, PersonalityAgent):
    """Mesa's ContinuousSpaceAgent first: its __init__ passes only ``model`` up, so the
    traits start uniform and are set after ``super().__init__``."""

    trait_names = ("bold", "shy")

    def __init__(self, space, model, traits):
        super().__init__(space, model)
        self.traits = traits


class Walker(PersonalityAgent, CellAgent):
    trait_names = ("bold", "shy")


class WalkerMesaFirst(CellAgent, PersonalityAgent):
    trait_names = ("bold", "shy")


class Patch(PersonalityAgent, FixedAgent):
    trait_names = ("bold", "shy")


class PatchMesaFirst(FixedAgent, PersonalityAgent):
    trait_names = ("bold", "shy")


def test_composes_with_continuous_space_agent_by_super():
    model = mesa.Model(rng=0)
    space = ContinuousSpace([[0, 10], [0, 10]], random=model.random, n_agents=2)
    robot = SpaceRobot(space, model, traits=[3.0, 1.0], normalized=True)
    robot.position = np.array([2.0, 3.0])
    np.testing.assert_array_equal(space.agent_positions, [[2.0, 3.0]])
    assert robot in model.agents and robot.space is space
    assert robot.bold == 0.75 and robot.shy == 0.25
    other = SpaceRobotMesaFirst(space, model, [1.0, 3.0])
    other.position = np.array([5.0, 5.0])
    assert other.shy == 3.0 and len(space.agent_positions) == 2


def test_composes_with_cell_and_fixed_agents_in_both_orders():
    model = mesa.Model(rng=0)
    grid = OrthogonalMooreGrid((3, 3), random=model.random)
    for cls in (Walker, WalkerMesaFirst, Patch, PatchMesaFirst):
        agent = cls(model, traits=[0.2, 0.8])
        agent.cell = grid[(1, 1)]
        assert agent in grid[(1, 1)].agents
        assert agent.dominant_trait == "shy"
    walker = Walker(model, traits=[1.0, 0.0])
    walker.cell = grid[(0, 0)]
    walker.move_to(grid[(0, 1)])
    assert walker.cell is grid[(0, 1)]


def test_create_agents_passes_trait_rows():
    model = mesa.Model(rng=0)
    grid = OrthogonalMooreGrid((3, 3), random=model.random)
    walkers = Walker.create_agents(model, 3, traits=[[1, 0], [0, 1], [0.5, 0.5]])
    for w, cell in zip(walkers, grid.all_cells.cells[:3], strict=True):
        w.cell = cell
    assert [w.dominant_trait for w in walkers] == ["bold", "shy", "bold"]


def test_traits_view_is_read_only():
    robot = Robot(mesa.Model(rng=0), traits=[2.0, 1.0, 1.0], normalized=True)
    with pytest.raises(ValueError, match="read-only"):
        robot.traits[0] = 5.0
    np.testing.assert_allclose(robot.traits, [0.5, 0.25, 0.25])


def test_per_trait_attributes_write_through_and_renormalise():
    robot = Robot(mesa.Model(rng=0), traits=[0.5, 0.25, 0.25], normalized=True)
    robot.fear += 0.5  # tracking's "fear bump": add, then renormalise (eq. 4)
    np.testing.assert_allclose(robot.traits, np.array([0.5, 0.75, 0.25]) / 1.5)
    assert abs(robot.traits.sum() - 1) < 1e-15
    raw = Robot(mesa.Model(rng=0), traits=[0.5, 0.25, 0.25])
    raw.courage = 7.0
    np.testing.assert_array_equal(raw.traits, [7.0, 0.25, 0.25])


def test_constructor_trait_names_are_readable_attributes():
    agent = PersonalityAgent(mesa.Model(rng=0), traits=[1.0, 2.0], trait_names=["x", "y"])
    assert agent.y == 2.0
    agent.set_trait("x", 4.0)
    assert agent.x == 4.0
    with pytest.raises(AttributeError, match="no attribute 'z'"):
        _ = agent.z


def test_trait_name_clashing_with_a_method_is_refused():
    with pytest.raises(TypeError, match="clashes with an attribute"):

        class Bad(PersonalityAgent):
            trait_names = ("step",)


def test_uniform_start_without_traits_needs_names():
    assert Walker(mesa.Model(rng=0)).trait_dict() == {"bold": 0.5, "shy": 0.5}
    with pytest.raises(ValueError, match="traits must be given"):
        PersonalityAgent(mesa.Model(rng=0))


def test_adapt_applies_a_law_and_keeps_the_simplex():
    from abm.laws import DriftLaw

    robot = Robot(mesa.Model(rng=0), traits=[0.5, 0.25, 0.25], normalized=True)
    robot.adapt(DriftLaw(eta=0.5, drift="reward"), np.array([0.0, 1.0, 0.0]))
    np.testing.assert_allclose(robot.traits, [0.5, 0.75, 0.25] / np.float64(1.5))


def test_round1_positional_form_still_accepted():
    # PersonalityAgent(model, traits) used on its own, as round 1's scenarios called it.
    agent = PersonalityAgent(mesa.Model(rng=0), [1.0, 3.0], trait_names=["a", "b"])
    assert agent.trait_dict() == {"a": 1.0, "b": 3.0}


from hypothesis import given  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

_finite = st.floats(-1e6, 1e6, allow_nan=False)


@given(
    st.lists(_finite, min_size=3, max_size=3), _finite, st.lists(_finite, min_size=3, max_size=3)
)
def test_every_public_write_keeps_a_normalised_agent_on_the_simplex(vector, one, reward):
    from abm.laws import DriftLaw

    robot = Robot(mesa.Model(rng=0), traits=[1.0, 1.0, 1.0], normalized=True)
    for write in (
        lambda: setattr(robot, "traits", vector),
        lambda: robot.set_traits(vector),
        lambda: setattr(robot, "fear", one),
        lambda: robot.set_trait("courage", one),
        lambda: robot.adapt(DriftLaw(eta=0.5, drift="reward"), np.array(reward)),
    ):
        write()
        assert np.all(robot.traits >= 0)
        assert abs(robot.traits.sum() - 1.0) <= 1e-12


# -- bulk creation (issue 20): one check for the whole trait matrix -----------------------
class Forager(PersonalityAgent):
    """An agent with its own signature that passes ``traits`` on (as foraging's does)."""

    trait_names = ("bold", "shy")

    def __init__(self, model, cell, *, traits):
        super().__init__(model, traits=traits, normalized=True)
        self.cell_name = cell


def _owner(array):
    while array.base is not None:
        array = array.base
    return array


def test_create_agents_checks_the_matrix_once_and_gives_each_agent_its_row():
    model = mesa.Model(rng=0)
    given = np.array([[1.0, 0.0, 0.0], [0.2, 0.3, 0.5], [0.0, 0.0, 1.0]])
    robots = Robot.create_agents(model, 3, traits=given)
    assert list(model.agents) == list(robots)
    owners = {id(_owner(r.traits)) for r in robots}
    assert len(owners) == 1 and _owner(robots.to_list()[0].traits).shape == (3, 3)  # one matrix
    assert not np.shares_memory(
        _owner(robots.to_list()[0].traits), given
    )  # a copy of the caller's array
    given[1] = 9.0
    assert robots.to_list()[1].trait_dict() == {"courage": 0.2, "fear": 0.3, "cooperation": 0.5}
    same = Robot.create_agents(model, 2, traits=[0.1, 0.2, 0.7])  # one vector for all
    assert [r.fear for r in same] == [0.2, 0.2]
    bad = [[0.5, 0.5, 0.0], [0.5, float("nan"), 0.0]]
    with pytest.raises(
        ValueError, match="Robot agents must be finite numbers; row 1, 'fear' is nan"
    ):
        Robot.create_agents(model, 2, traits=bad)
    with pytest.raises(ValueError, match="one value per trait name"):
        Robot.create_agents(model, 2, traits=[[1.0, 0.0], [0.0, 1.0]])


def test_bulk_made_agents_equal_agents_made_one_by_one_to_the_last_bit():
    rng = np.random.default_rng(3)
    start = rng.random((50, 2)) * 10 ** rng.uniform(-3, 3, (50, 1))
    one = [Forager(mesa.Model(rng=0), "c", traits=row) for row in start]
    bulk = Forager.create_agents(mesa.Model(rng=0), 50, "c", traits=list(start))
    for a, b in zip(one, bulk, strict=True):
        assert a.traits.tobytes() == b.traits.tobytes() and b.normalized and b.cell_name == "c"
    wide = rng.random((9, 12))  # a long last axis (numpy sums it pairwise)
    names = tuple(f"t{i}" for i in range(12))
    per_agent = [PersonalityAgent(mesa.Model(rng=0), traits=r, trait_names=names, normalized=True)
                 for r in wide]  # fmt: skip
    matrix = PersonalityAgent.trait_matrix(wide, 9, trait_names=names, normalized=True)
    assert matrix.tobytes() == np.array([a.traits for a in per_agent]).tobytes()


def test_trait_row_is_taken_as_it_is_and_its_shape_checked():
    model = mesa.Model(rng=0)
    swarm = Robot.trait_matrix([[0.2, 0.3, 0.5], [0.6, 0.4, 0.0]], 2)
    a = Robot(model, trait_row=swarm[1])
    assert np.shares_memory(a.traits, swarm) and a.dominant_trait == "courage"
    a.set_traits([0.0, 1.0, 0.0])
    assert swarm[1].tolist() == [0.0, 1.0, 0.0]
    assert a.last_action is None and a.last_reward is None and not a.normalized
    with pytest.raises(ValueError, match=r"trait_row must have one value per trait name"):
        Robot(model, trait_row=np.zeros(2))
    with pytest.raises(ValueError, match="give traits or trait_row, not both"):
        Robot(model, traits=[1.0, 0.0, 0.0], trait_row=swarm[0])


def test_bulk_creation_without_trait_names_names_them_as_the_constructor_does():
    model = mesa.Model(rng=0)
    agents = PersonalityAgent.create_agents(model, 2, traits=[[1.0, 2.0], [3.0, 4.0]])
    assert [a.trait_dict() for a in agents] == [
        {"trait_1": 1.0, "trait_2": 2.0},
        {"trait_1": 3.0, "trait_2": 4.0},
    ]
    assert agents.to_list()[1].trait_2 == 4.0
    with pytest.raises(ValueError, match="row 1, 'trait_1' is nan"):
        PersonalityAgent.create_agents(model, 2, traits=[[1.0, 2.0], [float("nan"), 4.0]])
    with pytest.raises(ValueError, match=r"one row per agent \(2 rows\) of numbers; got \[\[1"):
        PersonalityAgent.create_agents(model, 2, traits=[[1.0, 2.0], [3.0]])


def test_traits_a_subclass_computes_from_its_row_are_checked_again():
    class Doubler(PersonalityAgent):
        trait_names = ("bold", "shy")

        def __init__(self, model, *, traits):
            with np.errstate(over="ignore"):
                doubled = traits * 1e308  # overflows to inf
            super().__init__(model, traits=doubled)

    with pytest.raises(ValueError, match="the traits of Doubler 1 must be finite numbers"):
        Doubler.create_agents(mesa.Model(rng=0), 2, traits=[[1.0, 2.0], [3.0, 4.0]])
