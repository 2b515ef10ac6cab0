"""``abm new NAME --template game``: a prisoner's dilemma on a Mesa space of the chosen kind
(an ``OrthogonalMooreGrid``, a ``ContinuousSpace`` or a ``Network``), whose players' traits
``cooperation`` and ``defection`` learn from their payoffs."""

from __future__ import annotations

SPACES = ("grid", "continuous", "network")
#: How the README and the docstrings name each space.
SPACE_NAMES = {"grid": "grid", "continuous": "continuous space", "network": "network"}

#: A citizen on a cell of a discrete space (a grid's or a network's).
CELL_AGENT = """\
    def __init__(self, model, cell, *, traits=None) -> None:
        super().__init__(model, traits=traits, normalized=True)
        self.cell = cell
        self.action = COOPERATE
        self.payoff = 0.0

    def neighbours(self) -> list[Citizen]:
        \"\"\"The citizens __WHO__.\"\"\"
        return [a for a in self.cell.neighborhood.agents if isinstance(a, Citizen)]
"""

#: Per space: the agent's Mesa base class and import, how a citizen is placed, the
#: model's space parameters (signature, checks, docstring) and how the space is built.
SPACE = {
    "grid": {
        "n_range": "in [2, width * height] (one per cell)",
        "agent_import": "from mesa.discrete_space import CellAgent",
        "agent_base": "CellAgent",
        "agent_init": CELL_AGENT.replace("__WHO__", "on the 8 cells around this one (Moore)"),
        "move": "",
        "space_import": "",
        "space_from": "from mesa.discrete_space import OrthogonalMooreGrid",
        "errors_import": "",
        "signature": "        width: int = 10,\n        height: int = 10,\n",
        "args_doc": """\
        width: grid width in cells, in [3, MAX_SIDE] (a torus).
        height: grid height in cells, in [3, MAX_SIDE]; at most one citizen per cell.
""",
        "checks": """\
        width = check_int("width", width, low=3, high=MAX_SIDE)
        height = check_int("height", height, low=3, high=MAX_SIDE)
        high = min(MAX_AGENTS, width * height)
        self.n_agents = check_int("n_agents", n_agents, low=2, high=high)
""",
        "ranges": '        "width": (3, 50),\n        "height": (3, 50),\n',
        "build": """\
        self.grid = OrthogonalMooreGrid((width, height), torus=True, capacity=1, random=self.random)
        cells = self.random.sample(list(self.grid.all_cells.cells), k=self.n_agents)
        self.citizens = Citizen.create_agents(self, self.n_agents, cells)
""",
        "extra_max": """\
#: Largest grid side (Mesa builds one Cell object per cell).
MAX_SIDE = 300
""",
    },
    "continuous": {
        "n_range": "in [2, MAX_AGENTS]",
        "agent_import": "from mesa.experimental.continuous_space import ContinuousSpaceAgent",
        "agent_base": "ContinuousSpaceAgent",
        "agent_init": """\
    def __init__(self, model, *, position, traits=None) -> None:
        super().__init__(model.space, model, traits=traits, normalized=True)
        self.position = position
        self.action = COOPERATE
        self.payoff = 0.0

    def neighbours(self) -> list[Citizen]:
        \"\"\"The citizens within ``model.radius`` of this one (itself excluded).\"\"\"
        agents, _ = self.get_neighbors_in_radius(self.model.radius)
        return [a for a in agents if isinstance(a, Citizen)]
""",
        "move": """\
        # a random walk step (the space is a torus; assign a new array, never +=)
        self.position = self.position + self.model.rng.normal(0.0, self.model.speed, 2)
""",
        "space_import": "",
        "space_from": "from mesa.experimental.continuous_space import ContinuousSpace",
        "errors_import": "",
        "signature": """\
        size: float = 10.0,
        radius: float = 1.5,
        speed: float = 0.2,
""",
        "args_doc": """\
        size: side of the square space (a torus), in (0, 1e6].
        radius: citizens closer than this play each other, > 0.
        speed: sd of each citizen's random step per step, >= 0.
""",
        "checks": """\
        self.n_agents = check_int("n_agents", n_agents, low=2, high=MAX_AGENTS)
        size = check_number("size", size, low=0, high=1e6, low_inclusive=False)
        self.radius = check_number("radius", radius, low=0, low_inclusive=False)
        self.speed = check_number("speed", speed, low=0)
""",
        "ranges": '        "size": (2.0, 50.0, 0.5),\n        "radius": (0.1, 5.0, 0.1),\n'
        '        "speed": (0.0, 1.0, 0.05),\n',
        "build": """\
        self.space = ContinuousSpace(
            [[0, size], [0, size]], torus=True, random=self.random, n_agents=self.n_agents
        )
        positions = self.rng.random((self.n_agents, 2)) * size
        self.citizens = Citizen.create_agents(self, self.n_agents, position=list(positions))
""",
        "extra_max": "",
    },
    "network": {
        "n_range": "in [3, MAX_AGENTS] (one per node)",
        "agent_import": "from mesa.discrete_space import CellAgent",
        "agent_base": "CellAgent",
        "agent_init": CELL_AGENT.replace("__WHO__", "on the nodes linked to this one"),
        "move": "",
        "space_import": "import networkx as nx\n",
        "space_from": "from mesa.discrete_space import Network",
        "errors_import": "from abm.errors import UsageError\n",
        "signature": "        degree: int = 4,\n        rewire: float = 0.1,\n",
        "args_doc": """\
        degree: links of each node of the Watts-Strogatz ring before rewiring, even, in
            [2, n_agents - 1].
        rewire: probability of rewiring each link, in [0, 1].
""",
        "checks": """\
        self.n_agents = check_int("n_agents", n_agents, low=3, high=MAX_AGENTS)
        degree = check_int("degree", degree, low=2, high=self.n_agents - 1)
        if degree % 2:
            raise UsageError(f"degree must be even; got {degree}")
        rewire = check_number("rewire", rewire, low=0, high=1)
""",
        "ranges": '        "degree": (2, 20, 2),\n        "rewire": (0.0, 1.0, 0.05),\n',
        "build": """\
        # the graph from the model's generator; a layout that draws nothing (Mesa's
        # default spring layout draws from numpy's global generator)
        seed = int(self.rng.integers(2**31))
        graph = nx.watts_strogatz_graph(self.n_agents, degree, rewire, seed=seed)
        self.grid = Network(graph, capacity=1, random=self.random, layout=nx.circular_layout)
        cells = list(self.grid.all_cells.cells)
        self.citizens = Citizen.create_agents(self, self.n_agents, cells)
""",
        "extra_max": "",
    },
}

AGENTS = '''"""The citizens of __NAME__: players of a prisoner's dilemma with their neighbours."""

from __future__ import annotations

import numpy as np
from abm import PersonalityAgent
__AGENT_IMPORT__

TRAIT_NAMES = ("cooperation", "defection")
COOPERATE, DEFECT = 0, 1
#: Payoff of my action (row) against a neighbour's (column): C/C 3, C/D 0, D/C 5, D/D 1.
PAYOFF = np.array([[3.0, 0.0], [5.0, 1.0]])


class Citizen(PersonalityAgent, __AGENT_BASE__):
    """A player with two traits, ``cooperation`` and ``defection`` (on the simplex, eq. 4).

    Each step it cooperates with probability 1 / (1 + k^((defection - cooperation) / T))
    (the logistic rule, eq. 32), then plays every neighbour; its mean payoff is credited
    to the trait of the action it took (the model adapts all traits at once, eq. 5).
    """

    trait_names = TRAIT_NAMES

__AGENT_INIT__
    def choose(self) -> None:
        """Cooperate or defect.  # eq. (32)"""
__MOVE__
        self.action = self.model.choice.choose(self.model.rng, self.cooperation, self.defection)

    def play(self) -> None:
        """Mean payoff against the neighbours, credited to the action taken."""
        others = self.neighbours()
        payoffs = [PAYOFF[self.action, other.action] for other in others]
        self.payoff = float(np.mean(payoffs)) if payoffs else 0.0
        self.model.rewards[self.index, self.action] = self.payoff
'''

MODEL = '''"""__NAME__: a prisoner's dilemma on a Mesa __SPACE__ whose players' personality traits
learn from their payoffs (built from the personality-swarm framework)."""

from __future__ import annotations

from typing import Any, ClassVar

__SPACE_IMPORT__from abm import DriftLaw, LogisticRule, ScenarioModel, SwarmArrays, trait_reporters
__ERRORS_IMPORT__from abm.explore import ExploreSpec, Target
from abm.validation import check_int, check_number
from mesa import DataCollector
__SPACE_FROM__

from __PKG__.agents import COOPERATE, TRAIT_NAMES, Citizen

#: Largest sizes accepted (a typo must not run for days).
MAX_AGENTS = 100_000
MAX_STEPS = 10**7
__EXTRA_MAX__

class __CLASS__(ScenarioModel):
    """Citizens on a __SPACE__ play a prisoner's dilemma with their neighbours every step.

    Each citizen cooperates or defects by the logistic rule (eq. 32) on its traits; its
    mean payoff is its reward for the trait of the action it took, and all traits adapt
    at once by eq. (5) with F = E, then eq. (4).

    Args:
        n_agents: number of citizens, __N_RANGE__.
        eta: learning rate of the traits (eq. 5), >= 0; 0 keeps every citizen at (1/2, 1/2).
        temperature: temperature T of the choice (eq. 32), > 0.
        n_steps: steps to run, in [1, MAX_STEPS].
__ARGS_DOC__        rng: seed of the model's generators (None, an int or a numpy Generator).
    """

    #: What the model gives, declared once: each is a key of metrics() and a column of the
    #: collected frame; the tests and the report section read them from here.
    outputs: ClassVar[tuple[str, ...]] = ("cooperating", "mean_payoff", "mean_cooperation")

    #: Slider ranges of the browser page: (low, high[, step]).
    parameter_ranges: ClassVar[dict[str, Any]] = {
        "n_agents": (3, 200),
        "eta": (0.0, 1.0, 0.01),
        "temperature": (0.05, 2.0, 0.05),
        "n_steps": (1, 500),
__RANGES__    }

    def __init__(
        self,
        *,
        n_agents: int = 50,
        eta: float = 0.1,
        temperature: float = 0.5,
        n_steps: int = 100,
__SIGNATURE__        rng: Any = None,
    ) -> None:
        super().__init__(rng=rng)
__CHECKS__        self.eta = check_number("eta", eta, low=0)
        self.n_steps = check_int("n_steps", n_steps, low=1, high=MAX_STEPS)
        self.default_max_steps = self.n_steps
        temperature = check_number("temperature", temperature, low=0, low_inclusive=False)
        self.choice = LogisticRule(temperature=temperature)  # eq. (32)
        self.law = DriftLaw(eta=self.eta, drift="reward", normalize=True)  # eq. (5), (4)

__BUILD__
        #: The traits (one row per citizen, viewed by it: citizen.index, citizen.swarm)
        #: and this step's rewards; a pickled or copied model keeps the rows bound.
        self.swarm = SwarmArrays(self.n_agents, traits=len(TRAIT_NAMES), rewards=len(TRAIT_NAMES))
        self.swarm.bind(self.citizens)
        self.traits, self.rewards = self.swarm.traits, self.swarm.rewards

        self.datacollector = DataCollector(
            **trait_reporters(
                TRAIT_NAMES,
                array="traits",
                model_reporters={"cooperating": "cooperating", "mean_payoff": "mean_payoff"},
                agent_reporters={"action": "action", "payoff": "payoff"},
            )
        )
        self.datacollector.collect(self)  # step 0

    @property
    def cooperating(self) -> float:
        """Share of the citizens whose last action was to cooperate."""
        return sum(c.action == COOPERATE for c in self.citizens) / self.n_agents

    @property
    def mean_payoff(self) -> float:
        """Mean payoff of the citizens in the last step."""
        return sum(c.payoff for c in self.citizens) / self.n_agents

    def step(self) -> None:
        """Every citizen chooses, then plays its neighbours; traits adapt; data is taken."""
        self.citizens.shuffle_do("choose")
        self.rewards[...] = 0.0
        self.citizens.do("play")
        self.law.update(self.traits, self.rewards)  # eq. (5) with F = E, then eq. (4)
        self.datacollector.collect(self)
        if self.steps >= self.n_steps:
            self.running = False

    @property
    def mean_cooperation(self) -> float:
        """Mean of the citizens' trait ``cooperation``."""
        return float(self.traits[:, 0].mean())

    def metrics(self) -> dict[str, Any]:
        """End-of-run summary: the steps and the outputs (the last step's cooperation and
        payoff, the mean trait ``cooperation``)."""
        return {
            "steps": int(self.steps),
            "cooperating": self.cooperating,
            "mean_payoff": self.mean_payoff,
            "mean_cooperation": self.mean_cooperation,
        }

    @classmethod
    def explore_spec(cls, quick: bool = False) -> ExploreSpec:
        """The reading space of ``abm explore __NAME__``: the learning rate, scored against
        the targets below.

        The one target is known exactly: without learning (eta = 0) every citizen keeps
        the traits (1/2, 1/2) and cooperates with probability 1/2, so eta = 0 must be
        consistent with it and a learning swarm (defection pays) rejected. Put the
        numbers your model should reproduce here, or score against a CSV:
        ``abm explore __NAME__ --print-targets`` writes the format, ``--targets FILE``
        reads one.
        """
        return ExploreSpec(
            scenario=cls,
            choices={"eta": [0.0, 0.5] if quick else [0.0, 0.1, 0.5]},
            to_params=dict,
            targets=[Target("No learning", "cooperating", "cooperating", 0.5, 0.02)],
            fixed={"n_steps": 30},
            replications=4 if quick else 10,
        )
'''


#: The pieces the common files take.
DESCRIPTION = "A personality-swarm scenario: a prisoner's dilemma on a Mesa __SPACE__."
README_WHAT = """citizens on a
Mesa __SPACE__ play a prisoner's dilemma with their neighbours; their traits `cooperation`
and `defection` choose the action (logistic rule, eq. 32) and learn from the payoffs
(eq. 5 with F = E, eq. 4)."""
README_AGENT = "the `Citizen` agent (`PersonalityAgent` + a Mesa agent class)"
RUN_EXAMPLE = "--param eta=0.5"
REPORT = {
    "__TITLE__": "__NAME__: cooperation as the traits learn",
    "__VARIED__": "eta",
    "__VALUES__": "(0.0, 0.1, 0.5)",
    "__SUMMARY__": "A prisoner's dilemma on a __SPACE__: without learning (eta = 0) half the "
    "citizens cooperate; learning (eq. 5 with F = payoff, eq. 4) lets defection, which "
    "pays more, take over.",
}
BAD_PARAMS = '[("n_agents", 0), ("eta", -1.0), ("temperature", 0.0), ("n_steps", 0)]'

TESTS = """

def test_step_zero_is_collected_and_traits_stay_on_the_simplex():
    model = __CLASS__(n_steps=5, rng=1)
    model.run()
    assert len(model.datacollector.get_model_vars_dataframe()) == 6
    np.testing.assert_allclose(model.traits.sum(axis=1), 1.0)
    assert all(c.cooperation == model.traits[c.index, 0] for c in model.citizens)


def test_without_learning_half_the_citizens_cooperate():
    runs = [__CLASS__(eta=0.0, n_steps=3, rng=s).run() for s in range(20)]
    assert np.mean([output(r, "cooperating") for r in runs]) == pytest.approx(0.5, abs=0.05)
    assert all(output(r, "mean_cooperation") == 0.5 for r in runs)


def test_defection_pays_so_learning_lowers_cooperation():
    runs = [__CLASS__(eta=0.5, n_steps=30, rng=s).run() for s in range(5)]
    assert np.mean([output(r, "cooperating") for r in runs]) < 0.4
    assert np.mean([output(r, "mean_cooperation") for r in runs]) < 0.4


def test_the_reading_space_ranks_no_learning_first(tmp_path):
    spec = load_spec("__NAME__", quick=True)
    assert spec.readings() == [{"eta": 0.0}, {"eta": 0.5}]
    res = run_explore(
        "__NAME__", tmp_path / "ex", quick=True, seed=1, engine="serial", progress=False
    )
    assert list(res.table["eta"]) == [0.0, 0.5]
    assert list(res.table["verdict_no_learning"]) == ["consistent", "rejected"]
"""
