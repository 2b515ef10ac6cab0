"""Models with exactly known answers for the explore and sensitivity tests (importable by
module path, so worker processes can load them)."""

from __future__ import annotations

from typing import ClassVar

import mesa

from abm.model import ScenarioModel
from abm.validation import check_choice, check_number


class LinearModel(ScenarioModel):
    """One step; ``y = 4 a + b`` (+ ``noise`` times a standard normal draw), ``z = a * b``.

    ``settings`` is a dict-valued parameter whose field ``c`` adds ``c`` to ``y``; ``k`` is
    an integer parameter that only reports whether it was given an int; ``label`` is a
    metric that is not a number.
    """

    def __init__(self, *, a=0.5, b=0.5, noise=0.0, settings=None, k=1, rng=None):
        super().__init__(rng=rng)
        self.a = check_number("a", a)
        self.b = check_number("b", b)
        self.noise = check_number("noise", noise, low=0)
        self.c = check_number("settings.c", dict(settings or {}).get("c", 0.0))
        self.k = k

    def step(self):
        self.running = False

    def metrics(self):
        eps = float(self.rng.normal()) if self.noise else 0.0
        return {
            "y": 4 * self.a + self.b + self.c + self.noise * eps,
            "z": self.a * self.b,
            "constant": 1.0,
            "k_is_int": float(isinstance(self.k, int)),
            "label": "linear",  # not a number: never analysed
        }


class ModeModel(ScenarioModel):
    """A "reading" ``mode`` sets the level of two metrics; ``n`` is a condition."""

    LEVELS: ClassVar[dict[str, tuple[float, float]]] = {
        "low": (1.0, 10.0),
        "high": (3.0, 30.0),
        "mixed": (3.0, 10.0),
    }

    def __init__(self, *, mode="low", n=1, rng=None):
        super().__init__(rng=rng)
        self.mode = check_choice("mode", mode, self.LEVELS)
        self.n = n

    def step(self):
        self.running = False

    def metrics(self):
        u, v = self.LEVELS[self.mode]
        jitter = 0.01 * float(self.rng.normal())
        return {"u": u * self.n + jitter, "v": v + jitter}


class NoisyModel(ScenarioModel):
    """One step; ``y = slope * x1 + noise * N(0, 1)``, the draw from the run's seed alone;
    ``x2`` is taken and kept but changes nothing (an inert factor)."""

    def __init__(self, *, x1=0.5, x2=0.5, slope=1.0, noise=0.3, rng=None):
        super().__init__(rng=rng)
        self.x1 = check_number("x1", x1)
        self.x2 = check_number("x2", x2)
        self.slope = check_number("slope", slope)
        self.noise = check_number("noise", noise, low=0)

    def step(self):
        self.running = False

    def metrics(self):
        return {"y": self.slope * self.x1 + self.noise * float(self.rng.normal())}


class CoinModel(mesa.Model):
    """A plain ``mesa.Model`` as Mesa's tutorials write one (``seed=``, agents, a
    DataCollector): ``n`` coins flipped 20 times with P(heads) ``p``; its reading space
    scores the share of heads, a column derived from the runs' ``heads`` and ``n``
    (a ColumnDerive). A parameter named ``p`` shares its name with a statistic."""

    def __init__(self, n=10, p=0.5, seed=None):
        super().__init__(seed=seed)
        self.p, self.n = p, n
        for _ in range(n):
            mesa.Agent(self).heads = 0
        self.datacollector = mesa.DataCollector(
            model_reporters={"heads": lambda m: sum(a.heads for a in m.agents)}
        )

    def step(self):
        for a in self.agents:
            a.heads += self.random.random() < self.p
        self.datacollector.collect(self)
        self.running = self.steps < 20

    @classmethod
    def explore_spec(cls, quick=False):
        from abm.core.columns import ColumnDerive
        from abm.explore import ExploreSpec, Target

        return ExploreSpec(
            "",
            {"n": [10]},
            dict,
            [Target("lab", "share of heads", "share", 0.62, 0.02)],
            replications=2,
            derive=ColumnDerive(_share_of_heads),
        )


def _share_of_heads(runs):
    import numpy as np

    n = np.asarray(runs["n"], dtype=float)
    return {"share": np.asarray(runs["heads"], dtype=float) / (20 * n)}
