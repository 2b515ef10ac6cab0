"""Scenario 4 (not in the paper): personality-trait robots foraging on a Mesa grid, where
the richest cells are also the dangerous ones."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from mesa import DataCollector
from mesa.discrete_space import OrthogonalMooreGrid

from abm import BoltzmannRule, DriftLaw, ScenarioModel, trait_reporters
from abm.pickling import picklable_grid
from abm.validation import check_bool, check_int, check_number
from models.foraging.agents import TRAIT_NAMES, Forager

#: Largest sizes the model accepts (a typo must not run for days): a grid side (Mesa
#: builds one Cell object per cell: 300 x 300 takes ~3 s), robots (each moves in Python:
#: ~0.1 ms a step) and steps (the default swarm takes ~2.5 ms a step).
MAX_SIDE, MAX_ROBOTS, MAX_STEPS = 500, 10_000, 100_000


class ForagingModel(ScenarioModel):
    """Robots with traits [boldness, caution] forage on a torus grid.

    A square of hazard cells in the middle holds ``rich_food`` per cell and hits a robot
    there with probability ``risk`` per step; every other cell holds 1 food and is safe.
    Eaten food regrows by ``regrowth`` of a cell's capacity per step. Each step every
    robot moves and eats (random order), then all traits adapt at once:
    gamma += eta E, clipped and renormalised (eq. 5 with F = E, eq. 4), where
    E = [food eaten, hit_penalty if hit].

    Args:
        width, height: grid size in cells, 3 to MAX_SIDE.
        n_robots: number of robots, placed on random cells, at most MAX_ROBOTS.
        hazard_size: side of the central hazard square, in cells (0: no hazard).
        rich_food: food capacity of a hazard cell (safe cells hold 1).
        risk: probability that a robot on a hazard cell is hit, per step.
        hit_penalty: caution's reward when hit.
        regrowth: fraction of capacity regrown per step, in [0, 1].
        bite: most food a robot eats per step.
        eta: learning rate (eq. 5); 0 keeps the traits fixed.
        temperature: Boltzmann temperature T of the cell choice (eq. 28, k = e).
        learn: False keeps the traits fixed (same as eta = 0).
        n_steps: steps before the model stops, at most MAX_STEPS.
        rng: seed or numpy Generator.
    """

    parameter_ranges: ClassVar[dict[str, tuple]] = {
        "width": (3, 40, 1),
        "height": (3, 40, 1),
        "n_robots": (1, 200, 1),
        "hazard_size": (0, 20, 1),
        "rich_food": (1.0, 10.0, 0.5),
        "risk": (0.0, 1.0, 0.05),
        "eta": (0.0, 0.5, 0.01),
        "temperature": (0.05, 5.0, 0.05),
        "n_steps": (1, 2000, 1),
    }

    def __init__(
        self,
        *,
        width: int = 20,
        height: int = 20,
        n_robots: int = 30,
        hazard_size: int = 6,
        rich_food: float = 4.0,
        risk: float = 0.2,
        hit_penalty: float = 2.0,
        regrowth: float = 0.05,
        bite: float = 1.0,
        eta: float = 0.05,
        temperature: float = 1.0,
        learn: bool = True,
        n_steps: int = 200,
        rng: Any = None,
    ) -> None:
        super().__init__(rng=rng)
        width = check_int("width", width, low=3, high=MAX_SIDE)
        height = check_int("height", height, low=3, high=MAX_SIDE)
        self.n_robots = check_int("n_robots", n_robots, low=1, high=MAX_ROBOTS)
        size = check_int("hazard_size", hazard_size, low=0, high=min(width, height))
        self.rich_food = check_number("rich_food", rich_food, low=0)
        self.risk = check_number("risk", risk, low=0, high=1)
        self.hit_penalty = check_number("hit_penalty", hit_penalty, low=0)
        self.regrowth = check_number("regrowth", regrowth, low=0, high=1)
        self.bite = check_number("bite", bite, low=0, low_inclusive=False)
        self.learn = check_bool("learn", learn)
        self.n_steps = check_int("n_steps", n_steps, low=1, high=MAX_STEPS)
        self.default_max_steps = self.n_steps
        self.choice = BoltzmannRule(temperature=temperature)  # eq. (28)
        self.law = DriftLaw(eta=eta, drift="reward", normalize=True)  # eq. (5), (4)

        x0, y0 = (width - size) // 2, (height - size) // 2
        hazard = np.zeros((width, height), dtype=bool)
        hazard[x0 : x0 + size, y0 : y0 + size] = True
        self.capacity = np.where(hazard, self.rich_food, 1.0)
        self.make_grid(width, height, hazard)
        self.make_robots()
        self.datacollector = self.make_datacollector()
        self.datacollector.collect(self)  # step 0
        self.total_eaten = 0.0
        self.total_hits = 0

    def make_grid(self, width: int, height: int, hazard: np.ndarray) -> None:
        """The torus grid, with a risk layer and a food layer (each cell at capacity)."""
        self.grid = OrthogonalMooreGrid((width, height), torus=True, random=self.random)
        picklable_grid(self.grid)  # its cells keep their layers when pickled or copied
        self.grid.create_property_layer("risk", 0.0)
        self.grid.create_property_layer("food", 0.0)
        self.grid.risk.data[...] = np.where(hazard, self.risk, 0.0)
        self.grid.food.data[...] = self.capacity

    def make_robots(self) -> None:
        """The robots on random cells with random traits, each a row of the trait array."""
        cells = self.random.choices(self.grid.all_cells.cells, k=self.n_robots)
        start = self.rng.random((self.n_robots, len(TRAIT_NAMES)))
        #: The swarm's traits (one row per robot, viewed by each robot) and rewards.
        self.traits = np.empty((self.n_robots, len(TRAIT_NAMES)))
        self.rewards = np.zeros_like(self.traits)
        self.robots = Forager.create_agents(self, self.n_robots, cells, traits=list(start))
        for i, robot in enumerate(self.robots):
            robot.index = i
            robot.bind_traits(self.traits[i])

    def make_datacollector(self) -> DataCollector:
        """The standard trait reporters, food eaten, hits and robots on hazard cells."""
        return DataCollector(
            **trait_reporters(
                TRAIT_NAMES,
                array="traits",
                model_reporters={"food_eaten": food_eaten, "hits": hits, "on_hazard": on_hazard},
                agent_reporters={"eaten": "eaten", "hit": "hit", "risk": cell_risk},
            )
        )

    def __setstate__(self, state: dict[str, Any]) -> None:
        # numpy pickles (and deep-copies) a view as an array of its own: each robot views
        # its row of the loaded trait array again
        self.__dict__.update(state)
        for robot in self.robots:
            robot.bind_traits(self.traits[robot.index])

    def step(self) -> None:
        """Every robot moves and eats; then traits adapt, food regrows, data is taken."""
        self.rewards[...] = 0.0
        self.robots.shuffle_do("step")
        if self.learn:
            self.law.update(self.traits, self.rewards)  # eq. (5) with F = E, then eq. (4)
        food = self.grid.food.data
        food[...] = np.minimum(self.capacity, food + self.regrowth * self.capacity)
        self.total_eaten += float(self.rewards[:, 0].sum())
        self.total_hits += sum(r.hit for r in self.robots)
        self.datacollector.collect(self)
        if self.steps >= self.n_steps:
            self.running = False

    def metrics(self) -> dict[str, Any]:
        """End-of-run summary: mean traits, food eaten and hits per robot-step."""
        robot_steps = max(self.steps, 1) * self.n_robots
        return {
            "steps": int(self.steps),
            "mean_boldness": float(self.traits[:, 0].mean()),
            "mean_caution": float(self.traits[:, 1].mean()),
            "food_per_robot_step": self.total_eaten / robot_steps,
            "hits_per_robot_step": self.total_hits / robot_steps,
        }


# The model's own reporters: module-level functions, so that the model pickles.
def food_eaten(model: ForagingModel) -> float:
    """Food the robots ate this step."""
    return float(model.rewards[:, 0].sum())


def hits(model: ForagingModel) -> int:
    """Robots hit this step."""
    return sum(r.hit for r in model.robots)


def on_hazard(model: ForagingModel) -> int:
    """Robots on a hazard cell."""
    return sum(r.cell.risk > 0 for r in model.robots)


def cell_risk(robot: Forager) -> float:
    """The risk of the robot's cell (an agent reporter)."""
    return robot.cell.risk
