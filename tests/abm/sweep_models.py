"""Tiny scenario models for the sweep tests, importable by module path so that worker
processes (a process pool, dask workers) can load them."""

from __future__ import annotations

import os
import time

import mesa

from abm.model import ScenarioModel
from abm.validation import check_int, check_number


class Walker(mesa.Agent):
    """Adds a normal draw from the model's numpy generator to its value each step."""

    def __init__(self, model):
        super().__init__(model)
        self.value = 0.0

    def step(self):
        self.value += self.model.rng.normal()
        self.model.order.append(self.unique_id)


class ToyModel(ScenarioModel):
    """A random walk of ``n_agents`` values for ``n_steps`` steps, using both generators.

    ``fail_on``: the value of ``x`` at which step 2 raises (a run that fails).
    The environment variable ``TOY_SLEEP`` (seconds) slows every step down without
    changing any result: a slow sweep to kill midway, whose resumption is fast.
    ``crash_flag``: a file; while it exists, the run with ``x == 1`` deletes it and kills
    its process (a dead worker, once).
    ``fail_flag``: a file; while it exists, the run with ``x == 2`` raises at step 2 (a
    failure that goes away, to retry).
    ``x`` does nothing else; it is a parameter to sweep.
    """

    def __init__(
        self, x=0, n_agents=3, n_steps=5, fail_on=None, crash_flag=None, fail_flag=None, rng=None
    ):
        super().__init__(rng=rng)
        self.crash_flag = crash_flag
        self.fail_flag = fail_flag
        self.x = x
        self.n_steps = check_int("n_steps", n_steps, low=1)
        self.fail_on = fail_on
        self.sleep = check_number("TOY_SLEEP", float(os.environ.get("TOY_SLEEP", 0)), low=0)
        self.order: list[int] = []
        Walker.create_agents(self, check_int("n_agents", n_agents, low=1))
        self.datacollector = mesa.DataCollector(
            model_reporters={"total": "total"}, agent_reporters={"value": "value"}
        )
        self.datacollector.collect(self)

    @property
    def total(self) -> float:
        return float(sum(a.value for a in self.agents))

    def step(self):
        if self.fail_on is not None and self.x == self.fail_on and self.steps == 2:
            raise RuntimeError(f"toy failure at x={self.x}")
        if self.fail_flag is not None and self.x == 2 and self.steps == 2:
            if os.path.exists(self.fail_flag):
                raise RuntimeError("toy failure while the flag exists")
        if self.crash_flag is not None and self.x == 1 and os.path.exists(self.crash_flag):
            os.remove(self.crash_flag)
            os._exit(1)
        self.agents.shuffle_do("step")
        if self.sleep:
            time.sleep(self.sleep)
        self.datacollector.collect(self)
        if self.steps >= self.n_steps:
            self.running = False

    def metrics(self):
        return {
            "total": self.total,
            "first_mover": self.order[0] if self.order else -1,
            "uniform": self.random.random(),
            "n_agents": len(self.agents),  # collides with the parameter: metric_n_agents
        }


def toy_metrics(seed: int) -> dict:
    """One ToyModel run's metrics (a module-level function for Report.map in a worker)."""
    return {"seed": seed, "pid": os.getpid(), **ToyModel(rng=seed).run()}


def sleepy_pid(seconds: float) -> int:
    """The worker's pid after a nap (tasks submitted together then reach every worker)."""
    time.sleep(seconds)
    return os.getpid()
