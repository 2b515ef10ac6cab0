"""docs/guide/new.md's example, "The framework's pieces", as a script (a test keeps both equal)."""

import mesa
import numpy as np
from mesa.discrete_space import CellAgent, OrthogonalMooreGrid

from abm import BoltzmannRule, DriftLaw, PersonalityAgent, trait_reporters


class Forager(PersonalityAgent, CellAgent):  # PersonalityAgent first, then Mesa's agent
    trait_names = ("boldness", "caution")  # also attributes: forager.boldness


model = mesa.Model(rng=1)
grid = OrthogonalMooreGrid((5, 5), torus=True, random=model.random)
robots = Forager.create_agents(model, 3, traits=[[1, 1], [3, 1], [1, 3]], normalized=True)
for robot, cell in zip(robots, grid.all_cells.cells, strict=False):
    robot.cell = cell
choice = BoltzmannRule(temperature=0.5)  # eq. (28)
print(choice.probabilities(np.array([0.0, 1.0, 2.0])))
law = DriftLaw(eta=0.1, drift="reward", normalize=True)  # eq. (5) with F = E, eq. (4)
for robot in robots:
    robot.adapt(law, np.array([1.0, 0.0]))  # reward to boldness
collector = mesa.DataCollector(**trait_reporters(Forager.trait_names))
collector.collect(model)  # model: mean_boldness, std_boldness, ...; agents: boldness, ...
print(collector.get_model_vars_dataframe())
