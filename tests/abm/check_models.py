"""A model with an exactly known answer for the ``abm check`` tests (importable by module
path, so worker processes can load it): readings are means of normal draws."""

from __future__ import annotations

import math

from abm.explore import ExploreSpec, Target
from abm.model import ScenarioModel
from abm.validation import check_int, check_number

#: draws averaged per run: the synthetic paper's n (its se is 1 / sqrt(DRAWS))
DRAWS = 4
LEVELS = (0.0, 0.5, 3.0)


class NormalModel(ScenarioModel):
    """One step; ``a = level + mean of draws N(0, 1)`` and ``b = -level + mean of draws
    other N(0, 1)``, all from the run's seed: a run's ``a`` and ``b`` are independent, each
    with sd ``1 / sqrt(draws)`` about its known mean."""

    def __init__(self, *, level=0.0, draws=DRAWS, rng=None):
        super().__init__(rng=rng)
        self.level = check_number("level", level)
        self.draws = check_int("draws", draws, low=1)

    def step(self):
        self.running = False

    def metrics(self):
        x = self.rng.normal(size=(2, self.draws)).mean(axis=1)
        return {"a": self.level + float(x[0]), "b": -self.level + float(x[1])}

    @classmethod
    def explore_spec(cls, quick=False):
        """Three readings (levels 0 and 0.5, one paper se apart; 3, six apart) and two
        tables of one number each, se the sd of one run (the paper is one run)."""
        se = 1 / math.sqrt(DRAWS)
        return ExploreSpec(
            scenario="",
            choices={"level": list(LEVELS)},
            to_params=dict,
            targets=[Target("Table A", "a", "a", 0.0, se), Target("Table B", "b", "b", 0.0, se)],
            fixed={"draws": DRAWS},
            replications=10,
        )


#: runs the averaged model's paper number ``a`` is the mean of
AVERAGED = 5


class AveragedNormalModel(NormalModel):
    """:class:`NormalModel` whose paper gives ``a`` as the mean of :data:`AVERAGED` runs (se
    the run's sd / sqrt(AVERAGED), ``Target.averages``), ``b`` as one run."""

    @classmethod
    def explore_spec(cls, quick=False):
        se = 1 / math.sqrt(DRAWS)
        a = Target("Table A", "a", "a", 0.0, se / math.sqrt(AVERAGED), averages=AVERAGED)
        return ExploreSpec(
            scenario="",
            choices={"level": list(LEVELS)},
            to_params=dict,
            targets=[a, Target("Table B", "b", "b", 0.0, se)],
            fixed={"draws": DRAWS},
            replications=10,
        )
