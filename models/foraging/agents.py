"""Foraging robots on a grid: boldness draws them to food, caution keeps them off hazards."""

from __future__ import annotations

import numpy as np
from mesa.discrete_space import CellAgent

from abm import PersonalityAgent

TRAIT_NAMES = ("boldness", "caution")


class Forager(PersonalityAgent, CellAgent):
    """A robot that moves to one of the 9 cells around it (its own included) each step.

    Cell utility U = boldness * food - caution * risk; the cell is drawn with the
    Boltzmann rule (eq. 28). The robot eats up to ``model.bite`` food there and is hit
    with probability ``risk``. Its rewards this step, E = [food eaten, penalty if hit],
    go into the model's reward array; the model adapts all traits at once.
    """

    trait_names = TRAIT_NAMES

    def __init__(self, model, cell, *, traits) -> None:
        super().__init__(model, traits=traits, normalized=True)
        self.cell = cell
        self.eaten = 0.0  # food eaten this step
        self.hit = False  # hit by a hazard this step

    def utilities(self, cells) -> np.ndarray:
        """U(c) = boldness * food(c) - caution * risk(c) per candidate cell."""
        food = np.array([c.food for c in cells])
        risk = np.array([c.risk for c in cells])
        return self.boldness * food - self.caution * risk

    def step(self) -> None:
        cells = [self.cell, *self.cell.neighborhood]
        self.cell = cells[self.model.choice.choose(self.model.rng, self.utilities(cells))]
        self.eaten = min(self.cell.food, self.model.bite)
        self.cell.food -= self.eaten
        self.hit = bool(self.model.rng.random() < self.cell.risk)
        self.model.rewards[self.index] = (self.eaten, self.model.hit_penalty * self.hit)
