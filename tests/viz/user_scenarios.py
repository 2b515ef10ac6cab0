"""Three scenarios written as a user would, in their own module, registered nowhere: the
generic page serves them as ``user_scenarios:GridForagers`` and so on (tests/viz).

One Mesa space each: a grid with a property layer (orthogonal or hexagonal), a continuous
space, and a network with some agents that have no traits; and plain Mesa models without
traits: one as Mesa's tutorial writes it (seeded by ``seed=``), and Mesa's own Schelling
model coloured by its agents' group (``page_color``).
"""

from __future__ import annotations

from typing import Any, ClassVar

import mesa
import networkx as nx
import numpy as np
import solara
from mesa import DataCollector
from mesa.discrete_space import CellAgent, HexGrid, Network, OrthogonalMooreGrid
from mesa.examples.basic.schelling.model import Schelling
from mesa.experimental.continuous_space import ContinuousSpace, ContinuousSpaceAgent

from abm import DriftLaw, PersonalityAgent, ScenarioModel, trait_reporters
from abm.validation import check_bool, check_int, check_number


class Grazer(PersonalityAgent, CellAgent):
    trait_names = ("greed", "rest")

    def __init__(self, model, cell, traits) -> None:
        super().__init__(model, traits=traits, normalized=True)
        self.cell = cell
        self.eaten = 0.0

    def step(self) -> None:
        if self.model.random.random() < self.greed:
            self.cell = self.model.random.choice(list(self.cell.neighborhood))
        self.eaten = min(self.cell.grass, 0.5)
        self.cell.grass -= self.eaten


class GridForagers(ScenarioModel):
    """Grazers on a grid of grass.

    Args:
        width: grid width in cells, 3 to 50.
        n_agents: number of grazers.
        regrow: grass regrown per cell and step, in [0, 1].
        hexagonal: a hexagonal grid instead of a square one.
    """

    def __init__(
        self,
        width: int = 12,
        n_agents: int = 25,
        regrow: float = 0.1,
        hexagonal: bool = False,
        n_steps: int = 40,
        rng: Any = None,
    ) -> None:
        super().__init__(rng=rng)
        width = check_int("width", width, low=3, high=50)
        n_agents = check_int("n_agents", n_agents, low=1, high=500)
        self.regrow = check_number("regrow", regrow, low=0, high=1)
        self.n_steps = check_int("n_steps", n_steps, low=1)
        kind = HexGrid if check_bool("hexagonal", hexagonal) else OrthogonalMooreGrid
        self.grid = kind((width, width), torus=True, random=self.random)
        self.grid.create_property_layer("grass", 1.0)
        cells = self.random.choices(self.grid.all_cells.cells, k=n_agents)
        traits = list(self.rng.random((n_agents, 2)))
        self.grazers = [Grazer(self, c, t) for c, t in zip(cells, traits, strict=True)]
        self.law = DriftLaw(eta=0.05, drift="reward", normalize=True)
        self.datacollector = DataCollector(
            **trait_reporters(
                Grazer.trait_names,
                model_reporters={
                    "grass_left": lambda m: float(m.grid.grass.data.sum()),
                    "eaten": lambda m: sum(g.eaten for g in m.grazers),
                },
            )
        )
        self.datacollector.collect(self)

    def step(self) -> None:
        self.agents.shuffle_do("step")
        for g in self.grazers:
            g.adapt(self.law, np.array([g.eaten, 0.5 - g.eaten]))
        grass = self.grid.grass.data
        grass[...] = np.minimum(1.0, grass + self.regrow)
        self.datacollector.collect(self)
        self.running = self.steps < self.n_steps

    def metrics(self) -> dict[str, Any]:
        return {"grass_left": float(self.grid.grass.data.sum())}


class Drifter(PersonalityAgent, ContinuousSpaceAgent):
    trait_names = ("speed", "calm", "curiosity")

    def __init__(self, space, model, traits) -> None:
        super().__init__(space, model, traits=traits, normalized=True)
        self.position = model.rng.random(2) * 10

    def step(self) -> None:
        move = (self.model.rng.random(2) - 0.5) * self.speed
        self.position = np.clip(self.position + move, 0, 10)


class ContinuousDrifters(ScenarioModel):
    """Drifters in a 10 x 10 box; fast ones move further.

    Parameters
    ----------
    n_agents : int
        number of drifters, 1 to 300.
    spread : float
        how far apart the traits start, in [0, 1].
    n_steps : int
        steps before the model stops.
    """

    page_reporters: ClassVar[list[str]] = ["spread_x"]

    def __init__(
        self, n_agents: int = 40, spread: float = 0.5, n_steps: int = 3, rng: Any = None
    ) -> None:
        super().__init__(rng=rng)
        n_agents = check_int("n_agents", n_agents, low=1, high=300)
        self.spread = check_number("spread", spread, low=0, high=1)
        self.n_steps = check_int("n_steps", n_steps, low=1)
        self.space = ContinuousSpace(
            [[0, 10], [0, 10]], torus=False, random=self.random, n_agents=n_agents
        )
        for _ in range(n_agents):
            Drifter(self.space, self, 0.5 + self.spread * (self.rng.random(3) - 0.5))
        self.datacollector = DataCollector(
            **trait_reporters(
                Drifter.trait_names,
                model_reporters={
                    "spread_x": lambda m: float(np.std(m.space.agent_positions[:, 0])),
                    "not_plotted": lambda m: 1.0,
                },
            )
        )
        self.datacollector.collect(self)

    def step(self) -> None:
        self.agents.shuffle_do("step")
        self.datacollector.collect(self)
        self.running = self.steps < self.n_steps

    def metrics(self) -> dict[str, Any]:
        return {"spread_x": float(np.std(self.space.agent_positions[:, 0]))}


class Citizen(PersonalityAgent, CellAgent):
    trait_names = ("trust", "doubt")

    def __init__(self, model, cell, traits) -> None:
        super().__init__(model, traits=traits, normalized=True)
        self.cell = cell
        self.cooperated = False

    def step(self) -> None:
        self.cooperated = self.model.random.random() < self.trust


class Stubborn(CellAgent):
    """A citizen without traits: it always defects."""

    def __init__(self, model, cell) -> None:
        super().__init__(model)
        self.cell = cell
        self.cooperated = False


def CooperationNote(model):
    """A component of the scenario's own, added to the generic page."""
    share = sum(a.cooperated for a in model.agents) / len(model.agents)
    return solara.Text(f"Cooperating now: {share:.0%}", classes=["user-note"])


class NetworkDilemma(ScenarioModel):
    """Citizens on a small-world network; some never cooperate.

    Args:
        n_nodes: number of citizens, 10 to 400.
        stubborn: share of citizens without traits, in [0, 1].
    """

    page_components: ClassVar[list] = [CooperationNote]

    def __init__(self, n_nodes: int = 60, stubborn: float = 0.2, rng: Any = None) -> None:
        super().__init__(rng=rng)
        n_nodes = check_int("n_nodes", n_nodes, low=10, high=400)
        self.stubborn = check_number("stubborn", stubborn, low=0, high=1)
        graph = nx.watts_strogatz_graph(n_nodes, 4, 0.1, seed=int(self.rng.integers(2**31)))
        self.layout = nx.circular_layout(graph)
        self.grid = Network(graph, random=self.random, layout=None)
        self.law = DriftLaw(eta=0.2, drift="reward", normalize=True)
        for cell in self.grid.all_cells:
            if self.random.random() < self.stubborn:
                Stubborn(self, cell)
            else:
                Citizen(self, cell, self.rng.random(2))
        self.datacollector = DataCollector(
            **trait_reporters(
                Citizen.trait_names,
                model_reporters={"cooperation": lambda m: m.cooperation()},
            )
        )
        self.datacollector.collect(self)

    def cooperation(self) -> float:
        return sum(a.cooperated for a in self.agents) / len(self.agents)

    def step(self) -> None:
        """Everyone plays; then each citizen trusts more where its neighbours cooperated."""
        self.agents.shuffle_do("step")
        for citizen in self.agents_by_type[Citizen]:
            others = list(citizen.cell.neighborhood.agents)
            share = sum(a.cooperated for a in others) / len(others) if others else 0.5
            citizen.adapt(self.law, np.array([share, 1.0 - share]))
        self.datacollector.collect(self)

    def metrics(self) -> dict[str, Any]:
        return {"cooperation": self.cooperation()}


class NeedsGraph(ScenarioModel):
    """A model the generic page cannot open: a parameter without a default."""

    def __init__(self, graph, rng: Any = None) -> None:
        super().__init__(rng=rng)
        self.graph = graph

    def metrics(self) -> dict[str, Any]:
        return {}


class MoneyAgent(CellAgent):
    """An agent with some money, as Mesa's tutorial writes it."""

    def __init__(self, model, cell) -> None:
        super().__init__(model)
        self.cell = cell
        self.wealth = 1

    def move(self) -> None:
        self.cell = self.cell.neighborhood.select_random_cell()

    def give_money(self) -> None:
        others = [a for a in self.cell.agents if a is not self]
        if self.wealth > 0 and others:
            self.random.choice(others).wealth += 1
            self.wealth -= 1


def compute_gini(model) -> float:
    wealths = sorted(agent.wealth for agent in model.agents)
    n = len(wealths)
    b = sum(x * (n - i) for i, x in enumerate(wealths)) / (n * sum(wealths))
    return 1 + (1 / n) - 2 * b


class TutorialMoney(mesa.Model):
    """Money changing hands on a grid, written as Mesa's tutorial writes a model (a plain
    mesa.Model, seeded by ``seed=``, no traits, no run() or metrics())."""

    def __init__(self, n: int = 50, width: int = 10, height: int = 10, seed=None) -> None:
        super().__init__(rng=seed)
        self.num_agents = n
        self.grid = OrthogonalMooreGrid((width, height), torus=True, random=self.random)
        cells = self.random.choices(self.grid.all_cells.cells, k=n)
        MoneyAgent.create_agents(self, n, cells)
        self.datacollector = DataCollector(
            model_reporters={"Gini": compute_gini}, agent_reporters={"Wealth": "wealth"}
        )
        self.datacollector.collect(self)

    def step(self) -> None:
        self.agents.shuffle_do("move")
        self.agents.shuffle_do("give_money")
        self.datacollector.collect(self)


class ColouredSchelling(Schelling):
    """Mesa's own Schelling model, its agents coloured by their group on the generic page."""

    page_color = "type"


class WrongColour(TutorialMoney):
    """A model the generic page cannot colour: its agents have no ``group``."""

    page_color = "group"
