"""``abm new NAME``: a ready scenario package for a scenario of your own, outside this
repository.

The package (``./NAME``) has its own ``pyproject.toml`` registering the model in the
``abm.scenarios`` group and its report section in ``abm.reproduce``, so ``pip install -e
NAME`` makes ``abm list``, ``abm run``, ``abm sweep``, ``abm viz``, ``abm explore`` and
``abm reproduce`` know it; and its tests pass as written. The model is built from the
framework (``PersonalityAgent``, ``DriftLaw``, ``LogisticRule``, ``trait_reporters``) on a
Mesa space of the chosen kind (an ``OrthogonalMooreGrid``, a ``ContinuousSpace`` or a
``Network``): a prisoner's dilemma whose players' traits ``cooperation`` and
``defection`` learn from their payoffs. It declares its reading space next to itself (the
classmethod ``explore_spec``), with one target known exactly.
"""

from __future__ import annotations

import importlib.util
import keyword
import os
import shutil
import tempfile
from importlib.metadata import entry_points
from pathlib import Path

SPACES = ("grid", "continuous", "network")

#: A citizen on a cell of a discrete space (a grid's or a network's).
_CELL_AGENT = """\
    def __init__(self, model, cell, *, traits=None) -> None:
        super().__init__(model, traits=traits, normalized=True)
        self.cell = cell
        self.action = COOPERATE
        self.payoff = 0.0

    def neighbours(self) -> list[Citizen]:
        \"\"\"The citizens __WHO__.\"\"\"
        return [a for a in self.cell.neighborhood.agents if isinstance(a, Citizen)]
"""

#: Per space: the agent's Mesa base class and import, how a citizen is placed, the
#: model's space parameters (signature, checks, docstring) and how the space is built.
_SPACE = {
    "grid": {
        "n_range": "in [2, width * height] (one per cell)",
        "agent_import": "from mesa.discrete_space import CellAgent",
        "agent_base": "CellAgent",
        "agent_init": _CELL_AGENT.replace("__WHO__", "on the 8 cells around this one (Moore)"),
        "move": "",
        "space_import": "",
        "space_from": "from mesa.discrete_space import OrthogonalMooreGrid",
        "signature": "        width: int = 10,\n        height: int = 10,\n",
        "args_doc": """\
        width: grid width in cells, in [3, MAX_SIDE] (a torus).
        height: grid height in cells, in [3, MAX_SIDE]; at most one citizen per cell.
""",
        "checks": """\
        width = check_int("width", width, low=3, high=MAX_SIDE)
        height = check_int("height", height, low=3, high=MAX_SIDE)
        high = min(MAX_AGENTS, width * height)
        self.n_agents = check_int("n_agents", n_agents, low=2, high=high)
""",
        "ranges": '        "width": (3, 50),\n        "height": (3, 50),\n',
        "build": """\
        self.grid = OrthogonalMooreGrid((width, height), torus=True, capacity=1, random=self.random)
        cells = self.random.sample(list(self.grid.all_cells.cells), k=self.n_agents)
        self.citizens = Citizen.create_agents(self, self.n_agents, cells)
""",
        "extra_max": """\
#: Largest grid side (Mesa builds one Cell object per cell).
MAX_SIDE = 300
""",
    },
    "continuous": {
        "n_range": "in [2, MAX_AGENTS]",
        "agent_import": "from mesa.experimental.continuous_space import ContinuousSpaceAgent",
        "agent_base": "ContinuousSpaceAgent",
        "agent_init": """\
    def __init__(self, model, *, position, traits=None) -> None:
        super().__init__(model.space, model, traits=traits, normalized=True)
        self.position = position
        self.action = COOPERATE
        self.payoff = 0.0

    def neighbours(self) -> list[Citizen]:
        \"\"\"The citizens within ``model.radius`` of this one (itself excluded).\"\"\"
        agents, _ = self.get_neighbors_in_radius(self.model.radius)
        return [a for a in agents if isinstance(a, Citizen)]
""",
        "move": """\
        # a random walk step (the space is a torus; assign a new array, never +=)
        self.position = self.position + self.model.rng.normal(0.0, self.model.speed, 2)
""",
        "space_import": "",
        "space_from": "from mesa.experimental.continuous_space import ContinuousSpace",
        "signature": """\
        size: float = 10.0,
        radius: float = 1.5,
        speed: float = 0.2,
""",
        "args_doc": """\
        size: side of the square space (a torus), in (0, 1e6].
        radius: citizens closer than this play each other, > 0.
        speed: sd of each citizen's random step per step, >= 0.
""",
        "checks": """\
        self.n_agents = check_int("n_agents", n_agents, low=2, high=MAX_AGENTS)
        size = check_number("size", size, low=0, high=1e6, low_inclusive=False)
        self.radius = check_number("radius", radius, low=0, low_inclusive=False)
        self.speed = check_number("speed", speed, low=0)
""",
        "ranges": '        "size": (2.0, 50.0, 0.5),\n        "radius": (0.1, 5.0, 0.1),\n'
        '        "speed": (0.0, 1.0, 0.05),\n',
        "build": """\
        self.space = ContinuousSpace(
            [[0, size], [0, size]], torus=True, random=self.random, n_agents=self.n_agents
        )
        positions = self.rng.random((self.n_agents, 2)) * size
        self.citizens = Citizen.create_agents(self, self.n_agents, position=list(positions))
""",
        "extra_max": "",
    },
    "network": {
        "n_range": "in [3, MAX_AGENTS] (one per node)",
        "agent_import": "from mesa.discrete_space import CellAgent",
        "agent_base": "CellAgent",
        "agent_init": _CELL_AGENT.replace("__WHO__", "on the nodes linked to this one"),
        "move": "",
        "space_import": "import networkx as nx\n",
        "space_from": "from mesa.discrete_space import Network",
        "signature": "        degree: int = 4,\n        rewire: float = 0.1,\n",
        "args_doc": """\
        degree: links of each node of the Watts-Strogatz ring before rewiring, even, in
            [2, n_agents - 1].
        rewire: probability of rewiring each link, in [0, 1].
""",
        "checks": """\
        self.n_agents = check_int("n_agents", n_agents, low=3, high=MAX_AGENTS)
        degree = check_int("degree", degree, low=2, high=self.n_agents - 1)
        if degree % 2:
            raise ValueError(f"degree must be even; got {degree}")
        rewire = check_number("rewire", rewire, low=0, high=1)
""",
        "ranges": '        "degree": (2, 20, 2),\n        "rewire": (0.0, 1.0, 0.05),\n',
        "build": """\
        # the graph from the model's generator; a layout that draws nothing (Mesa's
        # default spring layout draws from numpy's global generator)
        seed = int(self.rng.integers(2**31))
        graph = nx.watts_strogatz_graph(self.n_agents, degree, rewire, seed=seed)
        self.grid = Network(graph, capacity=1, random=self.random, layout=nx.circular_layout)
        cells = list(self.grid.all_cells.cells)
        self.citizens = Citizen.create_agents(self, self.n_agents, cells)
""",
        "extra_max": "",
    },
}

_AGENTS = '''"""The citizens of __NAME__: players of a prisoner's dilemma with their neighbours."""

from __future__ import annotations

import numpy as np
from abm import PersonalityAgent
__AGENT_IMPORT__

TRAIT_NAMES = ("cooperation", "defection")
COOPERATE, DEFECT = 0, 1
#: Payoff of my action (row) against a neighbour's (column): C/C 3, C/D 0, D/C 5, D/D 1.
PAYOFF = np.array([[3.0, 0.0], [5.0, 1.0]])


class Citizen(PersonalityAgent, __AGENT_BASE__):
    """A player with two traits, ``cooperation`` and ``defection`` (on the simplex, eq. 4).

    Each step it cooperates with probability 1 / (1 + k^((defection - cooperation) / T))
    (the logistic rule, eq. 32), then plays every neighbour; its mean payoff is credited
    to the trait of the action it took (the model adapts all traits at once, eq. 5).
    """

    trait_names = TRAIT_NAMES

__AGENT_INIT__
    def choose(self) -> None:
        """Cooperate or defect.  # eq. (32)"""
__MOVE__
        self.action = self.model.choice.choose(self.model.rng, self.cooperation, self.defection)

    def play(self) -> None:
        """Mean payoff against the neighbours, credited to the action taken."""
        others = self.neighbours()
        payoffs = [PAYOFF[self.action, other.action] for other in others]
        self.payoff = float(np.mean(payoffs)) if payoffs else 0.0
        self.model.rewards[self.index, self.action] = self.payoff
'''

_MODEL = '''"""__NAME__: a prisoner's dilemma on a Mesa __SPACE__ whose players' personality traits
learn from their payoffs (built from the personality-swarm framework)."""

from __future__ import annotations

from typing import Any, ClassVar

__SPACE_IMPORT__import numpy as np
from abm import DriftLaw, LogisticRule, ScenarioModel, trait_reporters
from abm.explore import ExploreSpec, Target
from abm.validation import check_int, check_number
from mesa import DataCollector
__SPACE_FROM__

from __PKG__.agents import COOPERATE, TRAIT_NAMES, Citizen

#: Largest sizes accepted (a typo must not run for days).
MAX_AGENTS = 100_000
MAX_STEPS = 10**7
__EXTRA_MAX__

class __CLASS__(ScenarioModel):
    """Citizens on a __SPACE__ play a prisoner's dilemma with their neighbours every step.

    Each citizen cooperates or defects by the logistic rule (eq. 32) on its traits; its
    mean payoff is its reward for the trait of the action it took, and all traits adapt
    at once by eq. (5) with F = E, then eq. (4).

    Args:
        n_agents: number of citizens, __N_RANGE__.
        eta: learning rate of the traits (eq. 5), >= 0; 0 keeps every citizen at (1/2, 1/2).
        temperature: temperature T of the choice (eq. 32), > 0.
        n_steps: steps to run, in [1, MAX_STEPS].
__ARGS_DOC__        rng: seed of the model's generators (None, an int or a numpy Generator).
    """

    #: Slider ranges of the browser page: (low, high[, step]).
    parameter_ranges: ClassVar[dict[str, Any]] = {
        "n_agents": (3, 200),
        "eta": (0.0, 1.0, 0.01),
        "temperature": (0.05, 2.0, 0.05),
        "n_steps": (1, 500),
__RANGES__    }

    def __init__(
        self,
        *,
        n_agents: int = 50,
        eta: float = 0.1,
        temperature: float = 0.5,
        n_steps: int = 100,
__SIGNATURE__        rng: Any = None,
    ) -> None:
        super().__init__(rng=rng)
__CHECKS__        self.eta = check_number("eta", eta, low=0)
        self.n_steps = check_int("n_steps", n_steps, low=1, high=MAX_STEPS)
        self.default_max_steps = self.n_steps
        temperature = check_number("temperature", temperature, low=0, low_inclusive=False)
        self.choice = LogisticRule(temperature=temperature)  # eq. (32)
        self.law = DriftLaw(eta=self.eta, drift="reward", normalize=True)  # eq. (5), (4)

__BUILD__
        #: The traits (one row per citizen, viewed by it) and this step's rewards.
        self.traits = np.empty((self.n_agents, len(TRAIT_NAMES)))
        self.rewards = np.zeros_like(self.traits)
        for i, citizen in enumerate(self.citizens):
            citizen.index = i
            citizen.bind_traits(self.traits[i])

        self.datacollector = DataCollector(
            **trait_reporters(
                TRAIT_NAMES,
                array="traits",
                model_reporters={"cooperating": "cooperating", "mean_payoff": "mean_payoff"},
                agent_reporters={"action": "action", "payoff": "payoff"},
            )
        )
        self.datacollector.collect(self)  # step 0

    @property
    def cooperating(self) -> float:
        """Share of the citizens whose last action was to cooperate."""
        return sum(c.action == COOPERATE for c in self.citizens) / self.n_agents

    @property
    def mean_payoff(self) -> float:
        return sum(c.payoff for c in self.citizens) / self.n_agents

    def step(self) -> None:
        """Every citizen chooses, then plays its neighbours; traits adapt; data is taken."""
        self.citizens.shuffle_do("choose")
        self.rewards[...] = 0.0
        self.citizens.do("play")
        self.law.update(self.traits, self.rewards)  # eq. (5) with F = E, then eq. (4)
        self.datacollector.collect(self)
        if self.steps >= self.n_steps:
            self.running = False

    def metrics(self) -> dict[str, Any]:
        """End-of-run summary: the last step's cooperation and payoff, the mean traits."""
        return {
            "steps": int(self.steps),
            "cooperating": self.cooperating,
            "mean_payoff": self.mean_payoff,
            "mean_cooperation": float(self.traits[:, 0].mean()),
        }

    @classmethod
    def explore_spec(cls, quick: bool = False) -> ExploreSpec:
        """The reading space of ``abm explore __NAME__``: the learning rate, scored against
        the targets below.

        The one target is known exactly: without learning (eta = 0) every citizen keeps
        the traits (1/2, 1/2) and cooperates with probability 1/2, so eta = 0 must be
        consistent with it and a learning swarm (defection pays) rejected. Put the
        numbers your model should reproduce here, or score against a CSV:
        ``abm explore __NAME__ --print-targets`` writes the format, ``--targets FILE``
        reads one.
        """
        return ExploreSpec(
            scenario=cls,
            choices={"eta": [0.0, 0.5] if quick else [0.0, 0.1, 0.5]},
            to_params=dict,
            targets=[Target("No learning", "cooperating", "cooperating", 0.5, 0.02)],
            fixed={"n_steps": 30},
            replications=4 if quick else 10,
        )
'''

_INIT = '''"""__NAME__: a scenario package for the personality-swarm framework."""

from __PKG__.model import __CLASS__

__all__ = ["__CLASS__"]
'''

_REPORT = '''"""The __NAME__ section of ``abm reproduce`` (registered under ``abm.reproduce``)."""

from __future__ import annotations

import itertools

import pandas as pd
from abm.report import Report

from __PKG__ import __CLASS__

ETAS = (0.0, 0.1, 0.5)


def run(point: tuple[float, int]) -> dict:
    """One run's metrics; module-level, so that ``report.map`` can send it to a worker."""
    eta, seed = point
    return __CLASS__(eta=eta, n_steps=30, rng=seed).run()


def reproduce(report: Report) -> None:
    """Add the section: one row per learning rate, means over seeds."""
    sec = report.section("__NAME__: cooperation as the traits learn")
    seeds = range(3 if report.quick else 10)
    results = iter(report.map(run, list(itertools.product(ETAS, seeds)), desc="__NAME__"))
    rows = [{"eta": eta, **pd.DataFrame([next(results) for _ in seeds]).mean()} for eta in ETAS]
    sec.text(
        f"A prisoner's dilemma on a __SPACE__, 30 steps, means over {len(seeds)} seeds: "
        "without learning half the citizens cooperate; learning (eq. 5 with F = payoff, "
        "eq. 4) lets defection, which pays more, take over."
    )
    sec.table(pd.DataFrame(rows).drop(columns="steps"), floatfmt=".3f")
'''

_TEST = '''"""__NAME__'s own tests: determinism, what the equations promise, the study hooks."""

import numpy as np
import pandas as pd
import pytest
from abm.explore import load_spec
from abm.report import Report

from __PKG__ import __CLASS__
from __PKG__.report import reproduce


def frames(seed, **params):
    model = __CLASS__(n_steps=10, rng=seed, **params)
    model.run()
    return model.datacollector.get_model_vars_dataframe()


def test_same_seed_same_run_another_seed_another():
    pd.testing.assert_frame_equal(frames(4), frames(4))
    assert not frames(4).equals(frames(5))


def test_step_zero_is_collected_and_traits_stay_on_the_simplex():
    model = __CLASS__(n_steps=5, rng=1)
    model.run()
    assert len(model.datacollector.get_model_vars_dataframe()) == 6
    np.testing.assert_allclose(model.traits.sum(axis=1), 1.0)
    assert all(c.cooperation == model.traits[c.index, 0] for c in model.citizens)


def test_without_learning_half_the_citizens_cooperate():
    runs = [__CLASS__(eta=0.0, n_steps=3, rng=s).run() for s in range(20)]
    assert np.mean([r["cooperating"] for r in runs]) == pytest.approx(0.5, abs=0.05)
    assert all(r["mean_cooperation"] == 0.5 for r in runs)


def test_defection_pays_so_learning_lowers_cooperation():
    runs = [__CLASS__(eta=0.5, n_steps=30, rng=s).run() for s in range(5)]
    assert np.mean([r["cooperating"] for r in runs]) < 0.4
    assert np.mean([r["mean_cooperation"] for r in runs]) < 0.4


def test_bad_parameters_are_refused_naming_them():
    for name, value in [("n_agents", 0), ("eta", -1.0), ("temperature", 0.0), ("n_steps", 0)]:
        with pytest.raises(ValueError, match=name):
            __CLASS__(**{name: value})


def test_the_reading_space_ranks_no_learning_first(tmp_path):
    from abm.explore import run_explore

    spec = load_spec("__NAME__", quick=True)
    assert spec.readings() == [{"eta": 0.0}, {"eta": 0.5}]
    res = run_explore(
        "__NAME__", tmp_path / "ex", quick=True, seed=1, engine="serial", progress=False
    )
    assert list(res.table["eta"]) == [0.0, 0.5]
    assert list(res.table["verdict_no_learning"]) == ["consistent", "rejected"]


def test_the_report_section_runs(tmp_path):
    report = Report(tmp_path, quick=True, progress=False, engine="serial")
    reproduce(report)
    assert "cooperation as the traits learn" in report.sections[0].render()
'''

_PYPROJECT = """[build-system]
requires = ["setuptools>=69"]
build-backend = "setuptools.build_meta"

[project]
name = "__NAME__"
version = "0.1.0"
description = "A personality-swarm scenario: a prisoner's dilemma on a Mesa __SPACE__."
readme = "README.md"
requires-python = ">=3.12"
dependencies = ["personality-swarm"]

# The framework finds the model and its report section through these entry points:
# `pip install -e .` is all it takes (nothing to edit in personality-swarm).
[project.entry-points."abm.scenarios"]
__NAME__ = "__PKG__:__CLASS__"

[project.entry-points."abm.reproduce"]
"90-__NAME__" = "__PKG__.report:reproduce"

[tool.setuptools.packages.find]
include = ["__PKG__*"]

[tool.pytest.ini_options]
testpaths = ["tests"]
"""

_README = """# __NAME__

A scenario for the personality-swarm framework, written by `abm new`: citizens on a
Mesa __SPACE__ play a prisoner's dilemma with their neighbours; their traits `cooperation`
and `defection` choose the action (logistic rule, eq. 32) and learn from the payoffs
(eq. 5 with F = E, eq. 4).

- `__PKG__/agents.py`: the `Citizen` agent (`PersonalityAgent` + a Mesa agent class)
- `__PKG__/model.py`: `__CLASS__` (space, law, choice, reporters, `explore_spec`)
- `__PKG__/report.py`: its section of `abm reproduce`
- `tests/`: its tests

Install it (in the environment that has personality-swarm) and use it:

```bash
pip install -e .            # registers it: pyproject.toml's entry points
abm list                    # __NAME__: __CLASS__(n_agents=50, ...)
abm run __NAME__ --param eta=0.5 --seed 1
abm viz __NAME__            # the framework's generic page
abm explore __NAME__ --quick --out explore-__NAME__
abm reproduce --only __NAME__ --quick --out report
python -m pytest            # its tests
```
"""


def package_name(name: str) -> str:
    """The import name of a scenario called ``name`` ('-' becomes '_'), or ValueError."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"name must be a Python identifier (after '-' -> '_'); got {name!r}")
    pkg = name.replace("-", "_")
    if not pkg.isidentifier() or keyword.iskeyword(pkg) or not pkg.isascii():
        raise ValueError(
            f"name must be a Python identifier after replacing '-' by '_' (letters, digits, "
            f"'_' or '-', not starting with a digit, not a keyword); got {name!r}"
        )
    return pkg


def class_name(pkg: str) -> str:
    """``my_swarm`` -> ``MySwarmModel``."""
    return "".join(p[:1].upper() + p[1:] for p in pkg.split("_") if p) + "Model"


def check_new(name: str, where: Path) -> tuple[str, Path]:
    """The package name and target folder of ``abm new name``; ValueError (one line) for a
    bad name, an existing folder, a module or a scenario of that name already installed."""
    pkg = package_name(name)
    target = Path(where) / name
    if target.exists() or target.is_symlink():
        raise ValueError(f"{str(target)!r} already exists; choose another name or folder")
    if name in {ep.name for ep in entry_points(group="abm.scenarios")}:
        raise ValueError(f"a scenario named {name!r} is already installed (see abm list)")
    try:
        found = importlib.util.find_spec(pkg)
    except (ImportError, ValueError):
        found = None
    if found is not None:
        raise ValueError(
            f"a module named {pkg!r} is already importable ({found.origin}); the package "
            "would clash with it: choose another name"
        )
    return pkg, target


def render(name: str, space: str) -> dict[str, str]:
    """The files of the package ``name`` with a ``space`` (relative path -> text)."""
    if space not in SPACES:
        raise ValueError(f"space must be one of {', '.join(SPACES)}; got {space!r}")
    pkg = package_name(name)
    parts = _SPACE[space]
    subs = {
        "__AGENT_IMPORT__": parts["agent_import"],
        "__AGENT_BASE__": parts["agent_base"],
        "__AGENT_INIT__": parts["agent_init"],
        "__MOVE__\n": parts["move"],
        "__SPACE_IMPORT__": parts["space_import"],
        "__SPACE_FROM__": parts["space_from"],
        "__SIGNATURE__": parts["signature"],
        "__ARGS_DOC__": parts["args_doc"],
        "__CHECKS__": parts["checks"],
        "__RANGES__": parts["ranges"],
        "__BUILD__": parts["build"],
        "__EXTRA_MAX__": parts["extra_max"],
        "__N_RANGE__": parts["n_range"],
        "__SPACE__": {"grid": "grid", "continuous": "continuous space", "network": "network"}[
            space
        ],
        "__CLASS__": class_name(pkg),
        "__PKG__": pkg,
        "__NAME__": name,
    }
    files = {
        "pyproject.toml": _PYPROJECT,
        "README.md": _README,
        f"{pkg}/__init__.py": _INIT,
        f"{pkg}/agents.py": _AGENTS,
        f"{pkg}/model.py": _MODEL,
        f"{pkg}/report.py": _REPORT,
        f"tests/test_{pkg}.py": _TEST,
    }
    out = {}
    for path, text in files.items():
        for key, value in subs.items():
            text = text.replace(key, value)
        out[path] = text
    return out


def write_package(name: str, *, space: str = "grid", where: str | Path = ".") -> Path:
    """Write the scenario package ``name`` into ``where/name`` (whole or not at all: the
    files are written to a fresh folder beside it, renamed into place) and return it."""
    if space not in SPACES:
        raise ValueError(f"--space must be one of {', '.join(SPACES)}; got {space!r}")
    _, target = check_new(name, Path(where))
    files = render(name, space)
    try:
        staging = Path(tempfile.mkdtemp(prefix=f".{name}-", dir=target.parent))
    except OSError as exc:
        raise ValueError(f"cannot write in {str(target.parent)!r}: {exc.strerror}") from None
    try:
        for path, text in files.items():
            file = staging / path
            file.parent.mkdir(parents=True, exist_ok=True)
            file.write_text(text)
        staging.chmod(0o777 & ~_umask())
        os.rename(staging, target)  # refuses a target made meanwhile (non-empty) or a file
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return target


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
