"""The foraging model made fast: the swarm in arrays, the robots' moves one compiled loop.

Same model, same parameters, same draws as :class:`~models.foraging.ForagingModel`: the
same seed gives the same run (docs/writing-a-scenario.md, "Make it fast").
"""

from __future__ import annotations

import functools
import random
from collections import namedtuple

import numpy as np
from mesa.discrete_space import OrthogonalMooreGrid
from numba import njit

from abm import ArrayCollector, PersonalityAgent, SwarmArrays, SwarmRow
from abm.kernels import boltzmann_index, mean_std, pairwise_sum, reward_drift_update
from abm.pickling import picklable_grid
from models.foraging.agents import TRAIT_NAMES
from models.foraging.model import ForagingModel

#: The robots' arrays (the columns of ``model.swarm``), the grid as flat arrays (in the
#: order of ``grid.all_cells``) and the step's parameters.
COLUMNS = {"traits": 2, "rewards": 2, "cell": (0, np.int64), "eaten": 0, "hit": (0, bool)}
Arrays = namedtuple("Arrays", COLUMNS)
World = namedtuple("World", "food risk capacity neighbours")
Params = namedtuple("Params", "scale bite penalty eta regrowth learn")


@njit(cache=True, error_model="numpy")
def move_robots(swarm, world, order, draws, scale, bite, penalty) -> None:
    """Robots ``order[k]`` move, eat and may be hit, in turn, with uniforms ``draws[k]``.

    Robot i's utility of cell c is U = boldness food(c) - caution risk(c) over its cell
    and the 8 around it (``world.neighbours[cell]``); the Boltzmann rule (eq. 28) picks
    one with ``draws[k, 0]``; the robot eats up to ``bite`` there and is hit if
    ``draws[k, 1] < risk``. Its rewards are E = [eaten, penalty if hit]. A robot sees the
    food the robots before it left: the loop is sequential, as ``shuffle_do`` is.
    """
    utilities = np.empty(world.neighbours.shape[1])
    for k in range(order.shape[0]):
        i = order[k]
        around = world.neighbours[swarm.cell[i]]
        for j in range(around.shape[0]):
            c = around[j]
            utilities[j] = swarm.traits[i, 0] * world.food[c] - swarm.traits[i, 1] * world.risk[c]
        c = around[boltzmann_index(utilities, scale, draws[k, 0])]  # eq. (28)
        swarm.cell[i] = c
        eaten = min(world.food[c], bite)
        world.food[c] -= eaten
        swarm.eaten[i] = eaten
        swarm.hit[i] = draws[k, 1] < world.risk[c]
        swarm.rewards[i, 0] = eaten
        swarm.rewards[i, 1] = penalty * swarm.hit[i]


@njit(cache=True, error_model="numpy")
def report(swarm, world, row, block) -> None:
    """One collection: the plain model's reporters (its order of columns), from the arrays."""
    row[0], row[1] = mean_std(swarm.traits[:, 0])
    row[2], row[3] = mean_std(swarm.traits[:, 1])
    row[4] = pairwise_sum(swarm.rewards[:, 0])
    row[5] = row[6] = 0.0
    for i in range(swarm.cell.shape[0]):
        risk = world.risk[swarm.cell[i]]
        row[5] += swarm.hit[i]
        row[6] += risk > 0
        block[i, 0], block[i, 1] = swarm.traits[i, 0], swarm.traits[i, 1]
        block[i, 2], block[i, 3], block[i, 4] = swarm.eaten[i], swarm.hit[i], risk


@njit(cache=True, error_model="numpy")
def forage_step(traits, rewards, cell, eaten, hit, food, risk, capacity, neighbours,
                scale, bite, penalty, eta, regrowth, learn, order, draws, row, block):  # fmt: skip
    """One step of the model: moves, then (if ``learn``) the law, the regrowth, the data.

    Its arguments are ``*model.swarm.arrays, *model.world, *model.params`` and the step's
    own: numba types a tuple argument anew on every call (~25 us), an array or a number
    in well under a microsecond; inside, the named tuples cost nothing.
    """
    swarm = Arrays(traits, rewards, cell, eaten, hit)
    world = World(food, risk, capacity, neighbours)
    rewards[:] = 0.0
    move_robots(swarm, world, order, draws, scale, bite, penalty)
    if learn:
        reward_drift_update(traits, rewards, eta)  # eq. (5) with F = E, then eq. (4)
    for c in range(food.shape[0]):
        food[c] = min(capacity[c], food[c] + regrowth * capacity[c])
    report(swarm, world, row, block)


@functools.cache
def moore_offsets() -> tuple[tuple[int, int], ...]:
    """The offsets of a cell's neighbours in the order of Mesa's ``cell.neighborhood``
    (the order Mesa connects them in: the keys of ``cell.connections``)."""
    probe = OrthogonalMooreGrid((3, 3), torus=True, random=random.Random(0))
    centre = next(c for c in probe.all_cells.cells if c.coordinate == (1, 1))
    return tuple(centre.connections)


def torus_moore_table(width: int, height: int) -> np.ndarray:
    """Row k: cell k = (i, j) = (k // height, k % height) and its 8 neighbours on the torus,
    in the order of Mesa's ``cell.neighborhood`` (tested against Mesa's grid)."""
    offsets = np.array([(0, 0), *moore_offsets()])
    i, j = np.divmod(np.arange(width * height), height)
    return (i[:, None] + offsets[:, 0]) % width * height + (j[:, None] + offsets[:, 1]) % height


class FastForager(PersonalityAgent):
    """A foraging robot whose state is its row of ``model.swarm`` (it moves in the kernel).

    ``eaten``, ``hit`` and the traits read the row; ``cell`` is the grid cell the row's
    ``cell`` index names (read-only: the kernel moves the robots).
    """

    trait_names = TRAIT_NAMES
    eaten = SwarmRow()
    hit = SwarmRow()

    def __init__(self, model, *, traits) -> None:
        super().__init__(model, traits=traits, normalized=True)

    @property
    def cell(self):
        """The cell this robot stands on."""
        return self.model.cells[self.swarm.cell[self.index]]


class FastForagingModel(ForagingModel):
    """:class:`ForagingModel` with its step compiled: the same run, many times faster.

    The robots' state is one :class:`~abm.SwarmArrays` (``model.swarm``), the grid's food
    and risk are flat arrays (``model.world``: the property layers' data, once Mesa's grid
    is built on first use of ``model.grid``). A step
    shuffles the robots with ``model.random`` and draws two uniforms per robot with
    ``model.rng`` (what the plain robots draw, in their order) and hands them to
    :func:`forage_step`, which also writes the step's row of the :class:`~abm.ArrayCollector`
    (the plain model's columns).
    """

    #: The compiled step; ``staticmethod(forage_step.py_func)`` runs the same code in Python.
    kernel = staticmethod(forage_step)

    def make_grid(self, width: int, height: int, hazard: np.ndarray) -> None:
        """The grid as flat arrays; Mesa's grid is built when first asked for (``grid``)."""
        self.dimensions, self._grid = (width, height), None
        risk = np.where(hazard, self.risk, 0.0).reshape(-1)
        capacity = self.capacity.reshape(-1)
        self.world = World(capacity.copy(), risk, capacity, torus_moore_table(width, height))

    @property
    def grid(self) -> OrthogonalMooreGrid:
        """Mesa's grid with the food and risk layers, built on first use (Mesa builds a
        Python object per cell and per connection: as long as a run of this model); from
        then on the kernel works on the layers' data."""
        if self._grid is None:
            grid = OrthogonalMooreGrid(self.dimensions, torus=True, random=self.random)
            picklable_grid(grid)  # its cells keep their layers when pickled or copied
            for name in ("food", "risk"):
                grid.create_property_layer(name, 0.0)
                getattr(grid, name).data[...] = getattr(self.world, name).reshape(self.dimensions)
            self._grid = grid
            self._view_layers()
        return self._grid

    def _view_layers(self) -> None:
        """The world's food and risk as views of the grid's layers."""
        food, risk = self._grid.food.data.reshape(-1), self._grid.risk.data.reshape(-1)
        self.world = self.world._replace(food=food, risk=risk)

    def __setstate__(self, state: dict) -> None:
        super().__setstate__(state)
        if self._grid is not None:  # numpy pickles a view as an array of its own
            self._view_layers()

    @property
    def cells(self) -> list:
        """The grid's cells, in the order of the flat arrays (cell k is (k // h, k % h))."""
        return self.grid.all_cells.cells

    def make_robots(self) -> None:
        # the draws of the plain model: start cells (only the number of cells counts), traits
        cells = self.random.choices(range(len(self.world.food)), k=self.n_robots)
        start = self.rng.random((self.n_robots, len(TRAIT_NAMES)))
        self.params = Params(self.choice.scale, self.bite, self.hit_penalty, self.law.eta,
                             self.regrowth, self.learn)  # fmt: skip
        self.swarm = SwarmArrays(self.n_robots, **COLUMNS)
        self.swarm.cell[:] = cells
        self.robots = FastForager.create_agents(self, self.n_robots, traits=list(start))
        self.swarm.bind(self.robots)  # rows 0..n-1, traits copied into swarm.traits
        self.traits, self.rewards = self.swarm.traits, self.swarm.rewards

    def make_datacollector(self) -> ArrayCollector:
        names = ["mean_boldness", "std_boldness", "mean_caution", "std_caution", "food_eaten"]
        return ArrayCollector(
            {**dict.fromkeys(names, "float"), "hits": "int", "on_hazard": "int"},
            {
                "boldness": "float",
                "caution": "float",
                "eaten": "float",
                "hit": "bool",
                "risk": "float",
            },
            agent_ids=[r.unique_id for r in self.robots],
            fill=self.fill,
        )

    def fill(self, row: np.ndarray, block: np.ndarray) -> None:
        """A collection outside the step (step 0): the kernel's :func:`report`."""
        report(Arrays(*self.swarm.arrays), World(*self.world), row, block)

    def step(self) -> None:
        """Every robot moves and eats; then traits adapt, food regrows, data is taken."""
        order = list(range(self.n_robots))
        self.random.shuffle(order)  # the permutation shuffle_do makes of the n robots
        draws = self.rng.random((self.n_robots, 2))  # per robot in turn: choice, hit
        rows, blocks = self.datacollector.reserve(1)
        self.kernel(*self.swarm.arrays, *self.world, *self.params, np.array(order), draws,
                    rows[0], blocks[0])  # fmt: skip
        self.datacollector.commit([self.time])
        self.total_eaten += float(rows[0, 4])
        self.total_hits += int(rows[0, 5])
        if self.steps >= self.n_steps:
            self.running = False
