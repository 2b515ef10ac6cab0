"""The contract every scenario model keeps, so that the command line, the sweeps and the
report can drive any of them without knowing which one it is."""

from __future__ import annotations

from typing import Any

import mesa

from abm.validation import check_rng


class ScenarioModel(mesa.Model):
    """A Mesa Model with a run-to-completion loop and a flat end-of-run summary.

    Subclasses take keyword parameters plus ``rng`` (passed to ``mesa.Model``), set
    ``self.running = False`` when they are done, and implement :meth:`metrics`.
    """

    #: Steps after which :meth:`run` stops even if the model is still running.
    default_max_steps: int = 10_000

    def __init__(self, *args: Any, rng: Any = None, **kwargs: Any) -> None:
        # Checked once for every model. Mesa hands an integer rng to random.Random, which
        # refuses numpy integers (a seed read back from a Parquet table): check_rng makes
        # every seed a Python int.
        super().__init__(*args, rng=check_rng(rng), **kwargs)

    def metrics(self) -> dict[str, Any]:
        """End-of-run results as one flat ``{name: scalar}`` dict (one row of a sweep)."""
        raise NotImplementedError

    def run(self, max_steps: int | None = None) -> dict[str, Any]:
        """Step until ``running`` is False or ``max_steps`` steps; return :meth:`metrics`."""
        limit = self.default_max_steps if max_steps is None else max_steps
        while self.running and self.steps < limit:
            self.step()
        return self.metrics()
