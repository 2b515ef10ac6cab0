"""``abm new NAME --template grid``: grazers moving on a Mesa ``OrthogonalMooreGrid`` whose
grass (a ``PropertyLayer``) they eat and which regrows; their traits ``grazing`` and
``roaming`` learn whether staying or moving pays."""

from __future__ import annotations

AGENTS = '''"""The grazers of __NAME__: agents moving on a Mesa grid whose grass they eat."""

from __future__ import annotations

from abm import PersonalityAgent
from mesa.discrete_space import CellAgent

TRAIT_NAMES = ("grazing", "roaming")
STAY, MOVE = 0, 1


class Grazer(PersonalityAgent, CellAgent):
    """A grazer with two traits, ``grazing`` and ``roaming`` (on the simplex, eq. 4).

    Each step it stays on its cell with probability 1 / (1 + k^((roaming - grazing) / T))
    (the logistic rule, eq. 32), else it moves to the one of the 8 cells around (Moore)
    with the most grass (ties drawn at random); then it eats up to ``model.bite`` of the
    grass there. What it ate is its reward for the trait of the action it took (the
    model adapts all traits at once, eq. 5).
    """

    trait_names = TRAIT_NAMES

    def __init__(self, model, cell, *, traits=None) -> None:
        super().__init__(model, traits=traits, normalized=True)
        self.cell = cell
        self.action = STAY
        self.eaten = 0.0

    def step(self) -> None:
        """Stay or move (eq. 32), then eat; the reward goes to the action's trait."""
        self.action = self.model.choice.choose(self.model.rng, self.grazing, self.roaming)
        if self.action == MOVE:
            cells = list(self.cell.neighborhood)
            most = max(cell.grass for cell in cells)
            self.cell = self.model.random.choice([c for c in cells if c.grass == most])
        self.eaten = min(self.cell.grass, self.model.bite)
        self.cell.grass -= self.eaten
        self.model.rewards[self.index, self.action] = self.eaten
'''

MODEL = '''"""__NAME__: grazers on a Mesa grid whose grass regrows; their personality traits learn
whether staying or moving pays (built from the personality-swarm framework)."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from abm import DriftLaw, LogisticRule, ScenarioModel, SwarmArrays, trait_reporters
from abm.explore import ExploreSpec, Target
from abm.pickling import picklable_grid
from abm.validation import check_int, check_number
from mesa import DataCollector
from mesa.discrete_space import OrthogonalMooreGrid

from __PKG__.agents import TRAIT_NAMES, Grazer

#: Largest sizes accepted (a typo must not run for days): grazers, steps, a grid side
#: (Mesa builds one Cell object per cell).
MAX_AGENTS, MAX_STEPS, MAX_SIDE = 100_000, 10**7, 300


class __CLASS__(ScenarioModel):
    """Grazers on a torus grid eat its grass, which regrows; each step each grazer stays or
    moves by the logistic rule (eq. 32) on its traits, and what it ate is its reward for
    the trait of the action it took; all traits adapt at once by eq. (5) with F = E, then
    eq. (4).

    Args:
        n_agents: number of grazers, in [1, MAX_AGENTS] (several may share a cell).
        width: grid width in cells, in [3, MAX_SIDE] (a torus).
        height: grid height in cells, in [3, MAX_SIDE].
        regrowth: grass regrown per cell and step, in [0, 1] (a cell holds at most 1).
        bite: most grass a grazer eats per step, in (0, 1].
        eta: learning rate of the traits (eq. 5), >= 0; 0 keeps every grazer at (1/2, 1/2).
        temperature: temperature T of the choice (eq. 32), > 0.
        n_steps: steps to run, in [1, MAX_STEPS].
        rng: seed of the model's generators (None, an int or a numpy Generator).
    """

    #: What the model gives, declared once: each is a key of metrics() and a column of the
    #: collected frame; the tests and the report section read them from here.
    outputs: ClassVar[tuple[str, ...]] = ("grass", "mean_eaten", "mean_grazing")

    #: Slider ranges of the browser page: (low, high[, step]).
    parameter_ranges: ClassVar[dict[str, Any]] = {
        "n_agents": (1, 200),
        "width": (3, 50),
        "height": (3, 50),
        "regrowth": (0.0, 1.0, 0.01),
        "bite": (0.05, 1.0, 0.05),
        "eta": (0.0, 1.0, 0.01),
        "temperature": (0.05, 2.0, 0.05),
        "n_steps": (1, 500),
    }

    def __init__(
        self,
        *,
        n_agents: int = 30,
        width: int = 15,
        height: int = 15,
        regrowth: float = 0.05,
        bite: float = 0.5,
        eta: float = 0.1,
        temperature: float = 0.5,
        n_steps: int = 100,
        rng: Any = None,
    ) -> None:
        super().__init__(rng=rng)
        self.n_agents = check_int("n_agents", n_agents, low=1, high=MAX_AGENTS)
        width = check_int("width", width, low=3, high=MAX_SIDE)
        height = check_int("height", height, low=3, high=MAX_SIDE)
        self.regrowth = check_number("regrowth", regrowth, low=0, high=1)
        self.bite = check_number("bite", bite, low=0, high=1, low_inclusive=False)
        self.eta = check_number("eta", eta, low=0)
        self.n_steps = check_int("n_steps", n_steps, low=1, high=MAX_STEPS)
        self.default_max_steps = self.n_steps
        temperature = check_number("temperature", temperature, low=0, low_inclusive=False)
        self.choice = LogisticRule(temperature=temperature)  # eq. (32)
        self.law = DriftLaw(eta=self.eta, drift="reward", normalize=True)  # eq. (5), (4)

        #: The grid and its grass, a PropertyLayer (``cell.grass``, ``grid.grass.data``),
        #: full at first; picklable_grid keeps the layer when the model is pickled.
        self.grid = picklable_grid(
            OrthogonalMooreGrid((width, height), torus=True, random=self.random)
        )
        self.grid.create_property_layer("grass", 1.0)
        cells = self.random.choices(list(self.grid.all_cells.cells), k=self.n_agents)
        self.grazers = Grazer.create_agents(self, self.n_agents, cells)
        #: The traits (one row per grazer, viewed by it: grazer.index, grazer.swarm) and
        #: this step's rewards; a pickled or copied model keeps the rows bound.
        self.swarm = SwarmArrays(self.n_agents, traits=len(TRAIT_NAMES), rewards=len(TRAIT_NAMES))
        self.swarm.bind(self.grazers)
        self.traits, self.rewards = self.swarm.traits, self.swarm.rewards

        self.datacollector = DataCollector(
            **trait_reporters(
                TRAIT_NAMES,
                array="traits",
                model_reporters={"grass": "grass", "mean_eaten": "mean_eaten"},
                agent_reporters={"action": "action", "eaten": "eaten"},
            )
        )
        self.datacollector.collect(self)  # step 0

    @property
    def grass(self) -> float:
        """Mean grass per cell (1 is a full grid)."""
        return float(self.grid.grass.data.mean())

    @property
    def mean_eaten(self) -> float:
        """Mean grass the grazers ate in the last step."""
        return sum(g.eaten for g in self.grazers) / self.n_agents

    @property
    def mean_grazing(self) -> float:
        """Mean of the grazers' trait ``grazing``."""
        return float(self.traits[:, 0].mean())

    def step(self) -> None:
        """Every grazer stays or moves and eats; traits adapt; grass regrows; data is taken."""
        self.rewards[...] = 0.0
        self.grazers.shuffle_do("step")
        self.law.update(self.traits, self.rewards)  # eq. (5) with F = E, then eq. (4)
        grass = self.grid.grass.data
        grass[...] = np.minimum(1.0, grass + self.regrowth)
        self.datacollector.collect(self)
        if self.steps >= self.n_steps:
            self.running = False

    def metrics(self) -> dict[str, Any]:
        """End-of-run summary: the steps and the outputs (the grass left, what the grazers
        ate in the last step, the mean trait ``grazing``)."""
        return {
            "steps": int(self.steps),
            "grass": self.grass,
            "mean_eaten": self.mean_eaten,
            "mean_grazing": self.mean_grazing,
        }

    @classmethod
    def explore_spec(cls, quick: bool = False) -> ExploreSpec:
        """The reading space of ``abm explore __NAME__``: the regrowth, scored against the
        targets below.

        The one target is known exactly: when the grass regrows whole every step
        (regrowth = 1) the grid is full at every collection, so regrowth = 1 must be
        consistent with it and a grid that does not regrow rejected. Put the numbers
        your model should reproduce here, or score against a CSV:
        ``abm explore __NAME__ --print-targets`` writes the format, ``--targets FILE``
        reads one.
        """
        return ExploreSpec(
            scenario=cls,
            choices={"regrowth": [1.0, 0.0] if quick else [1.0, 0.1, 0.0]},
            to_params=dict,
            targets=[Target("Full regrowth", "grass", "grass", 1.0, 0.01)],
            fixed={"n_steps": 30},
            replications=4 if quick else 10,
        )
'''

TESTS = """

def test_the_grass_stays_in_its_bounds_and_traits_on_the_simplex():
    model = __CLASS__(n_steps=20, regrowth=0.02, rng=1)
    model.run()
    grass = model.grid.grass.data
    assert grass.min() >= 0.0 and grass.max() <= 1.0
    np.testing.assert_allclose(model.traits.sum(axis=1), 1.0)
    assert all(g.grazing == model.traits[g.index, 0] for g in model.grazers)


def test_full_regrowth_keeps_the_grid_full():
    model = __CLASS__(n_steps=10, regrowth=1.0, rng=2)
    model.run()
    frame = model.datacollector.get_model_vars_dataframe()
    assert (output(frame, "grass") == 1.0).all()


def test_without_regrowth_the_grass_eaten_is_the_grass_gone():
    model = __CLASS__(n_steps=15, regrowth=0.0, rng=3)
    model.run()
    frame = model.datacollector.get_model_vars_dataframe()
    cells = model.grid.grass.data.size
    eaten = output(frame, "mean_eaten").iloc[1:].sum() * model.n_agents
    assert (1.0 - output(frame, "grass").iloc[-1]) * cells == pytest.approx(eaten)


def test_without_learning_the_traits_stay_where_they_start():
    runs = [__CLASS__(eta=0.0, n_steps=5, rng=s).run() for s in range(5)]
    assert all(output(r, "mean_grazing") == 0.5 for r in runs)


def test_where_the_grass_does_not_regrow_moving_pays_so_roaming_grows():
    runs = [__CLASS__(eta=0.5, regrowth=0.0, n_steps=30, rng=s).run() for s in range(5)]
    assert np.mean([output(r, "mean_grazing") for r in runs]) < 0.4


def test_the_reading_space_ranks_full_regrowth_first(tmp_path):
    spec = load_spec("__NAME__", quick=True)
    assert spec.readings() == [{"regrowth": 1.0}, {"regrowth": 0.0}]
    res = run_explore(
        "__NAME__", tmp_path / "ex", quick=True, seed=1, engine="serial", progress=False
    )
    assert list(res.table["regrowth"]) == [1.0, 0.0]
    assert list(res.table["verdict_full_regrowth"]) == ["consistent", "rejected"]
"""

DESCRIPTION = "A personality-swarm scenario: grazers on a Mesa grid whose grass regrows."
README_WHAT = """grazers move on
a Mesa `OrthogonalMooreGrid` and eat its grass, a `PropertyLayer` that regrows; their traits
`grazing` and `roaming` choose whether to stay or move (logistic rule, eq. 32) and learn
from what they eat (eq. 5 with F = E, eq. 4)."""
README_AGENT = "the `Grazer` agent (`PersonalityAgent` + Mesa's `CellAgent`)"
RUN_EXAMPLE = "--param regrowth=0.02"
REPORT = {
    "__TITLE__": "__NAME__: grass and grazing as the grass regrows",
    "__VARIED__": "regrowth",
    "__VALUES__": "(1.0, 0.1, 0.0)",
    "__SUMMARY__": "Grazers on a grid: where the grass regrows whole, staying pays as much "
    "as moving; where it does not, moving to fresh grass pays and roaming grows (eq. 5 "
    "with F = what was eaten, eq. 4).",
}
BAD_PARAMS = (
    '[("n_agents", 0), ("width", 2), ("regrowth", 1.5), ("bite", 0.0), ("eta", -1.0), '
    '("temperature", 0.0), ("n_steps", 0)]'
)
