"""``abm new NAME --template swarm``: a swarm in Mesa's continuous space
(``mesa.experimental.continuous_space``) whose members' traits ``cohesion`` and
``separation`` draw them to their neighbours or away, and learn whether company pays."""

from __future__ import annotations

AGENTS = '''"""The members of __NAME__: agents in a Mesa continuous space, drawn to their
neighbours or kept apart by their traits."""

from __future__ import annotations

import numpy as np
from abm import PersonalityAgent
from mesa.experimental.continuous_space import ContinuousSpaceAgent

TRAIT_NAMES = ("cohesion", "separation")


class Member(PersonalityAgent, ContinuousSpaceAgent):
    """A member with two traits, ``cohesion`` and ``separation`` (on the simplex, eq. 4).

    Each step it moves toward the centre of its neighbours (the members within
    ``model.radius``) by ``model.speed * (cohesion - separation)`` (away from it when
    separation is the larger), plus a random step of sd ``model.noise``, and stays in the
    square. Company is what it learns from: with fewer than ``model.crowd`` neighbours
    its reward goes to ``cohesion``, with more to ``separation`` (the model adapts all
    traits at once, eq. 5).
    """

    trait_names = TRAIT_NAMES

    def __init__(self, model, *, position, traits=None) -> None:
        super().__init__(model.space, model, traits=traits, normalized=True)
        self.position = position
        self.n_neighbours = 0

    def step(self) -> None:
        """Move toward (or away from) the neighbours' centre; reward company or room."""
        model = self.model
        neighbours, _ = self.get_neighbors_in_radius(model.radius)
        self.n_neighbours = len(neighbours)
        move = model.rng.normal(0.0, model.noise, 2)
        if neighbours:
            centre = np.mean([m.position for m in neighbours], axis=0)
            offset = centre - self.position
            distance = float(np.hypot(*offset))
            if distance > 0:
                move += model.speed * (self.cohesion - self.separation) * offset / distance
        # a new array, never +=: the position is a view of the space's array
        self.position = np.clip(self.position + move, 0.0, model.size)
        lonely, crowded = self.n_neighbours < model.crowd, self.n_neighbours > model.crowd
        model.rewards[self.index] = (lonely, crowded)
'''

MODEL = '''"""__NAME__: a swarm in a Mesa continuous space whose members' personality traits learn
whether company pays (built from the personality-swarm framework)."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from abm import DriftLaw, ScenarioModel, SwarmArrays, trait_reporters
from abm.explore import ExploreSpec, Target
from abm.validation import check_int, check_number
from mesa import DataCollector
from mesa.experimental.continuous_space import ContinuousSpace
from scipy.spatial import KDTree

from __PKG__.agents import TRAIT_NAMES, Member

#: Largest sizes accepted (a typo must not run for days).
MAX_AGENTS, MAX_STEPS = 10_000, 10**7


class __CLASS__(ScenarioModel):
    """Members of a swarm in a square move toward their neighbours' centre or away from
    it, as their traits ``cohesion`` and ``separation`` weigh it; company (fewer than
    ``crowd`` neighbours) rewards cohesion, a crowd rewards separation, and all traits
    adapt at once by eq. (5) with F = E, then eq. (4).

    Args:
        n_agents: number of members, in [2, MAX_AGENTS].
        size: side of the square (not a torus), in (0, 1e6].
        radius: members closer than this are neighbours, > 0.
        speed: step toward the neighbours' centre of a member all cohesion, >= 0.
        noise: sd of each member's random step per step, >= 0.
        crowd: neighbours a member is content with, in [0, MAX_AGENTS].
        eta: learning rate of the traits (eq. 5), >= 0; 0 keeps every member at (1/2, 1/2).
        n_steps: steps to run, in [1, MAX_STEPS].
        rng: seed of the model's generators (None, an int or a numpy Generator).
    """

    #: What the model gives, declared once: each is a key of metrics() and a column of the
    #: collected frame; the tests and the report section read them from here.
    outputs: ClassVar[tuple[str, ...]] = ("mean_neighbours", "spread", "mean_cohesion")

    #: Slider ranges of the browser page: (low, high[, step]).
    parameter_ranges: ClassVar[dict[str, Any]] = {
        "n_agents": (2, 300),
        "size": (2.0, 50.0, 0.5),
        "radius": (0.1, 5.0, 0.1),
        "speed": (0.0, 1.0, 0.05),
        "noise": (0.0, 1.0, 0.05),
        "crowd": (0, 30),
        "eta": (0.0, 1.0, 0.01),
        "n_steps": (1, 500),
    }

    def __init__(
        self,
        *,
        n_agents: int = 50,
        size: float = 10.0,
        radius: float = 1.5,
        speed: float = 0.3,
        noise: float = 0.1,
        crowd: int = 5,
        eta: float = 0.1,
        n_steps: int = 100,
        rng: Any = None,
    ) -> None:
        super().__init__(rng=rng)
        self.n_agents = check_int("n_agents", n_agents, low=2, high=MAX_AGENTS)
        self.size = check_number("size", size, low=0, high=1e6, low_inclusive=False)
        self.radius = check_number("radius", radius, low=0, low_inclusive=False)
        self.speed = check_number("speed", speed, low=0)
        self.noise = check_number("noise", noise, low=0)
        self.crowd = check_int("crowd", crowd, low=0, high=MAX_AGENTS)
        self.eta = check_number("eta", eta, low=0)
        self.n_steps = check_int("n_steps", n_steps, low=1, high=MAX_STEPS)
        self.default_max_steps = self.n_steps
        self.law = DriftLaw(eta=self.eta, drift="reward", normalize=True)  # eq. (5), (4)

        self.space = ContinuousSpace(
            [[0, self.size], [0, self.size]], torus=False, random=self.random,
            n_agents=self.n_agents,
        )  # fmt: skip
        positions = self.rng.random((self.n_agents, 2)) * self.size
        self.members = Member.create_agents(self, self.n_agents, position=list(positions))
        #: The traits (one row per member, viewed by it: member.index, member.swarm) and
        #: this step's rewards; a pickled or copied model keeps the rows bound.
        self.swarm = SwarmArrays(self.n_agents, traits=len(TRAIT_NAMES), rewards=len(TRAIT_NAMES))
        self.swarm.bind(self.members)
        self.traits, self.rewards = self.swarm.traits, self.swarm.rewards

        self.datacollector = DataCollector(
            **trait_reporters(
                TRAIT_NAMES,
                array="traits",
                model_reporters={"mean_neighbours": "mean_neighbours", "spread": "spread"},
                agent_reporters={"n_neighbours": "n_neighbours"},
            )
        )
        self.datacollector.collect(self)  # step 0

    @property
    def mean_neighbours(self) -> float:
        """Mean number of neighbours (members within ``radius``) of a member."""
        pairs = KDTree(self.space.agent_positions).query_pairs(self.radius, output_type="ndarray")
        return 2 * len(pairs) / self.n_agents

    @property
    def spread(self) -> float:
        """Mean distance of the members to the swarm's centre."""
        positions = self.space.agent_positions
        return float(np.hypot(*(positions - positions.mean(axis=0)).T).mean())

    @property
    def mean_cohesion(self) -> float:
        """Mean of the members' trait ``cohesion``."""
        return float(self.traits[:, 0].mean())

    def step(self) -> None:
        """Every member moves and counts its neighbours; traits adapt; data is taken."""
        self.rewards[...] = 0.0
        self.members.shuffle_do("step")
        self.law.update(self.traits, self.rewards)  # eq. (5) with F = E, then eq. (4)
        self.datacollector.collect(self)
        if self.steps >= self.n_steps:
            self.running = False

    def metrics(self) -> dict[str, Any]:
        """End-of-run summary: the steps and the outputs (neighbours per member, the
        swarm's spread, the mean trait ``cohesion``)."""
        return {
            "steps": int(self.steps),
            "mean_neighbours": self.mean_neighbours,
            "spread": self.spread,
            "mean_cohesion": self.mean_cohesion,
        }

    @classmethod
    def explore_spec(cls, quick: bool = False) -> ExploreSpec:
        """The reading space of ``abm explore __NAME__``: the learning rate, scored against
        the targets below.

        The one target is known exactly: without learning (eta = 0) every member keeps
        the traits (1/2, 1/2), so eta = 0 must be consistent with it, and a swarm that
        learns while company always pays (``crowd`` above any count of neighbours)
        rejected. Put the numbers your model should reproduce here, or score against a
        CSV: ``abm explore __NAME__ --print-targets`` writes the format, ``--targets
        FILE`` reads one.
        """
        return ExploreSpec(
            scenario=cls,
            choices={"eta": [0.0, 0.5] if quick else [0.0, 0.1, 0.5]},
            to_params=dict,
            targets=[Target("No learning", "mean_cohesion", "mean_cohesion", 0.5, 0.02)],
            fixed={"n_steps": 30, "n_agents": 30, "crowd": 30},
            replications=4 if quick else 10,
        )
'''

TESTS = '''

def frames_of(model):
    model.run()
    return model.datacollector.get_model_vars_dataframe()


def test_the_members_stay_in_the_square_and_traits_on_the_simplex():
    model = __CLASS__(n_steps=20, noise=0.5, rng=1)
    model.run()
    positions = model.space.agent_positions
    assert positions.min() >= 0.0 and positions.max() <= model.size
    np.testing.assert_allclose(model.traits.sum(axis=1), 1.0)
    assert all(m.cohesion == model.traits[m.index, 0] for m in model.members)


def test_without_learning_or_noise_nobody_moves():
    model = __CLASS__(eta=0.0, noise=0.0, n_steps=5, rng=2)
    start = model.space.agent_positions.copy()
    metrics = model.run()
    np.testing.assert_array_equal(model.space.agent_positions, start)
    assert output(metrics, "mean_cohesion") == 0.5


def test_when_company_always_pays_the_swarm_gathers():
    """crowd above any count: cohesion is rewarded every step, and the members draw in."""
    for seed in range(3):
        frame = frames_of(__CLASS__(eta=0.5, crowd=10_000, n_steps=40, rng=seed))
        assert output(frame, "mean_cohesion").iloc[-1] > 0.9
        neighbours = output(frame, "mean_neighbours")
        assert neighbours.iloc[-1] > 1.5 * neighbours[0]


def test_when_a_crowd_never_pays_the_swarm_spreads():
    """crowd = 0: any neighbour is a crowd, separation is rewarded, the members draw apart."""
    for seed in range(3):
        frame = frames_of(__CLASS__(eta=0.5, crowd=0, n_steps=40, rng=seed))
        assert output(frame, "mean_cohesion").iloc[-1] < 0.1
        neighbours = output(frame, "mean_neighbours")
        assert neighbours.iloc[-1] < 0.5 * neighbours[0]
        assert output(frame, "spread").iloc[-1] > output(frame, "spread")[0]


def test_the_reading_space_ranks_no_learning_first(tmp_path):
    spec = load_spec("__NAME__", quick=True)
    assert spec.readings() == [{"eta": 0.0}, {"eta": 0.5}]
    res = run_explore(
        "__NAME__", tmp_path / "ex", quick=True, seed=1, engine="serial", progress=False
    )
    assert list(res.table["eta"]) == [0.0, 0.5]
    assert list(res.table["verdict_no_learning"]) == ["consistent", "rejected"]
'''

DESCRIPTION = "A personality-swarm scenario: a swarm in a Mesa continuous space."
README_WHAT = """members of a swarm
in a Mesa `ContinuousSpace` move toward their neighbours' centre or away from it, as
their traits `cohesion` and `separation` weigh it; the traits learn whether company pays
(eq. 5 with F = E, eq. 4)."""
README_AGENT = "the `Member` agent (`PersonalityAgent` + Mesa's `ContinuousSpaceAgent`)"
RUN_EXAMPLE = "--param crowd=10"
REPORT = {
    "__TITLE__": "__NAME__: the swarm as its members learn",
    "__VARIED__": "eta",
    "__VALUES__": "(0.0, 0.1, 0.5)",
    "__SUMMARY__": "A swarm in a continuous space: without learning (eta = 0) the members "
    "keep cohesion and separation equal and wander; learning (eq. 5 with F = company or "
    "room, eq. 4) draws them into groups of about `crowd` neighbours.",
}
BAD_PARAMS = (
    '[("n_agents", 1), ("size", 0.0), ("radius", 0.0), ("speed", -1.0), ("noise", -1.0), '
    '("crowd", -1), ("eta", -1.0), ("n_steps", 0)]'
)
