"""The files every template of ``abm new`` writes alike: the package's ``__init__``, its
``pyproject.toml`` and README, its report section and the head of its tests (what every
model promises: determinism, its declared outputs, pickling, its checks, its report).

A template fills the placeholders (``__NAME__``, ``__PKG__``, ``__CLASS__`` and those
named in :data:`abm.scaffold.TEMPLATE_KEYS`).
"""

from __future__ import annotations

INIT = '''"""__NAME__: a scenario package for the personality-swarm framework."""

from __PKG__.model import __CLASS__

__all__ = ["__CLASS__"]
'''

REPORT = '''"""The __NAME__ section of ``abm reproduce`` (registered under ``abm.reproduce``)."""

from __future__ import annotations

import itertools

import pandas as pd
from abm.report import Report

from __PKG__ import __CLASS__

#: The parameter the section varies, its values, and the steps of each run.
VARIED, VALUES, N_STEPS = "__VARIED__", __VALUES__, 30


def run(point: tuple[float, int]) -> dict:
    """One run's declared outputs (``__CLASS__.outputs``); module-level, so that
    ``report.map`` can send it to a worker."""
    value, seed = point
    metrics = __CLASS__(**{VARIED: value}, n_steps=N_STEPS, rng=seed).run()
    missing = [name for name in __CLASS__.outputs if name not in metrics]
    if missing:
        raise ValueError(
            f"__CLASS__.outputs declares {missing} but its metrics() do not give them: "
            "give them in metrics(), or drop them from outputs"
        )
    return {name: metrics[name] for name in __CLASS__.outputs}


def reproduce(report: Report) -> None:
    """Add the section: one row per value of VARIED, each declared output's mean over seeds."""
    sec = report.section("__TITLE__")
    seeds = range(3 if report.quick else 10)
    results = iter(report.map(run, list(itertools.product(VALUES, seeds)), desc="__NAME__"))
    rows = [{VARIED: v, **pd.DataFrame([next(results) for _ in seeds]).mean()} for v in VALUES]
    sec.text(
        "__SUMMARY__ "
        f"{N_STEPS} steps, means over {len(seeds)} seeds of {', '.join(__CLASS__.outputs)}."
    )
    sec.table(pd.DataFrame(rows), floatfmt=".3f")
'''

TEST_HEAD = '''"""__NAME__'s own tests: determinism, the outputs it declares, pickling, its checks,
what its equations promise, the study hooks."""

import copy
import pickle

import numpy as np
import pandas as pd
import pytest
from abm.explore import load_spec, run_explore
from abm.report import Report

from __PKG__ import __CLASS__
from __PKG__.report import reproduce

#: The outputs the model declares: keys of its metrics() and columns of its collected frame,
#: which these tests and the report section read (the tests through ``output``).
OUTPUTS = __CLASS__.outputs


def output(result, name):
    """``result[name]``, the output ``name`` of a run's metrics or of its collected frame:
    one the model declares and gives, else the test fails naming the output and the model."""
    model = __CLASS__.__name__
    assert name in OUTPUTS, (
        f"the test reads the output {name!r}, which {model}.outputs no longer declares "
        f"(it declares {OUTPUTS}): declare it again, or change the test"
    )
    where = "metrics()" if isinstance(result, dict) else "collected frame (model reporters)"
    assert name in result, (
        f"{model}.outputs declares the output {name!r} but {model}'s {where} does not "
        "give it: give it again, or drop it from outputs"
    )
    return result[name]


def frames(seed, **params):
    model = __CLASS__(n_steps=10, rng=seed, **params)
    model.run()
    return model.datacollector.get_model_vars_dataframe()


def test_same_seed_same_run_another_seed_another():
    pd.testing.assert_frame_equal(frames(4), frames(4))
    assert not frames(4).equals(frames(5))


def test_the_model_gives_every_output_it_declares():
    model = __CLASS__(n_steps=3, rng=1)
    metrics = model.run()
    frame = model.datacollector.get_model_vars_dataframe()
    for name in OUTPUTS:
        assert np.isfinite(output(metrics, name))
        assert len(output(frame, name)) == 4  # step 0, then one row per step


def test_a_pickled_or_copied_model_goes_on_to_the_same_run():
    """A checkpoint, a model sent to a worker process, a copy: each goes on as the
    original would have, to the last bit."""
    whole = __CLASS__(n_steps=8, rng=3)
    metrics = whole.run()
    model = __CLASS__(n_steps=8, rng=3)
    for _ in range(3):
        model.step()
    for clone in (pickle.loads(pickle.dumps(model)), copy.deepcopy(model)):
        assert clone.run() == metrics
        pd.testing.assert_frame_equal(
            clone.datacollector.get_model_vars_dataframe(),
            whole.datacollector.get_model_vars_dataframe(),
        )


def test_bad_parameters_are_refused_naming_them():
    for name, value in __BAD_PARAMS__:
        with pytest.raises(ValueError, match=name):
            __CLASS__(**{name: value})


def test_the_report_section_runs(tmp_path):
    report = Report(tmp_path, quick=True, progress=False, engine="serial")
    reproduce(report)
    text = report.sections[0].render()
    assert "__TITLE_TAIL__" in text
    for name in OUTPUTS:  # a column per declared output
        assert name in text, f"the report section has no column {name!r}"
'''

PYPROJECT = """[build-system]
requires = ["setuptools>=69"]
build-backend = "setuptools.build_meta"

[project]
name = "__NAME__"
version = "0.1.0"
description = "__DESCRIPTION__"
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

README = """# __NAME__

A scenario for the personality-swarm framework, written by `abm new`: __README_WHAT__

- `__PKG__/agents.py`: __README_AGENT__
- `__PKG__/model.py`: `__CLASS__` (space, law, choice, reporters, `outputs`, `explore_spec`)
- `__PKG__/report.py`: its section of `abm reproduce`
- `tests/`: its tests

`__CLASS__.outputs` declares what the model gives (keys of `metrics()`, columns of the
collected frame): the tests and the report section read it, so a test fails naming the
output and the model when an edit drops one. Change it together with the model.

Install it (in the environment that has personality-swarm) and use it:

```bash
pip install -e .            # registers it: pyproject.toml's entry points
abm list                    # __NAME__: __CLASS__(n_agents=..., ...)
abm run __NAME__ __RUN_EXAMPLE__ --seed 1
abm sweep __NAME__ __RUN_EXAMPLE__ --replications 2 --seed 1 --out sweep-__NAME__
abm viz __NAME__            # the framework's generic page
abm explore __NAME__ --quick --out explore-__NAME__
abm reproduce --only __NAME__ --quick --out report
python -m pytest            # its tests
```
"""
