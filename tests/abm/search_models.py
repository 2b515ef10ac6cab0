"""A scenario with an exactly known answer for the search tests (importable by module path,
so worker processes can load it): three reading choices, one loose number, two tables."""

from __future__ import annotations

from typing import ClassVar

from abm.explore import ExploreSpec, Target
from abm.model import ScenarioModel
from abm.validation import check_choice, check_number


class ChoiceModel(ScenarioModel):
    """One step. ``u = n * A[a] + B[b]`` and ``v = C[c] + k / 2``, each plus ``noise``
    times a standard normal draw: ``a`` and ``b`` set Table A, ``c`` and ``k`` Table B; every
    reading gives its own numbers (the levels are a whole unit apart)."""

    A: ClassVar[dict[str, float]] = {"x": 1.0, "y": 2.0, "z": 3.0}
    B: ClassVar[dict[str, float]] = {"p": 0.0, "q": 5.0}
    C: ClassVar[dict[int, float]] = {0: 0.0, 1: 1.0, 2: 2.0}

    def __init__(self, *, a="x", b="p", c=0, k=0.5, n=1, noise=0.1, rng=None):
        super().__init__(rng=rng)
        self.a = check_choice("a", a, self.A)
        self.b = check_choice("b", b, self.B)
        self.c = check_choice("c", c, self.C)
        self.k = check_number("k", k, low=0, high=1)
        self.n = n
        self.noise = check_number("noise", noise, low=0)

    def step(self):
        self.running = False

    def metrics(self):
        e1, e2 = self.rng.normal(size=2)
        return {
            "u": self.n * self.A[self.a] + self.B[self.b] + self.noise * float(e1),
            "v": self.C[self.c] + self.k / 2 + self.noise * float(e2),
        }

    @classmethod
    def explore_spec(cls, quick: bool = False) -> ExploreSpec:
        """The preset (a=x, b=p, c=0, k=0.5) as the "paper"; 18 readings."""
        return ExploreSpec(
            scenario="",
            choices={"a": ["x", "y", "z"], "b": ["p", "q"], "c": [0, 1, 2]},
            to_params=dict,
            targets=[
                Target("Table A", "u_n1", "u", 1.0, 0.02, {"n": 1}),
                Target("Table A", "u_n2", "u", 2.0, 0.02, {"n": 2}),
                Target("Table B", "v_n1", "v", 0.25, 0.02, {"n": 1}),
            ],
            replications=4,
        )
