"""The generic page's help under each input (abm.viz.parameter_help, slider_help): the numbers
a user reads come from the model's own constants and agree with the slider beside them: no
"3 to MAX_SIDE" under a slider that ends at 40.
"""

from __future__ import annotations

import importlib
import re
import sys

import pytest

from abm.scaffold import SPACES, class_name, write_package
from abm.viz import numbers_in, parameter_inputs, slider_help, with_constants
from models.foraging import model as foraging

SLIDERS = ("SliderInt", "SliderFloat")
#: A constant's name (MAX_SIDE, MIN_LENGTH) and a range's words ("3 to 40", "at most 200").
CONSTANT = re.compile(r"\b[A-Z][A-Z0-9]*_[A-Z0-9_]+\b")
RANGE = re.compile(r"\d\s+to\s+\d|at most|at least|\[.*\d.*\]|[<>]=?\s*\d")


def _check_help(inputs: dict) -> None:
    for name, spec in inputs.items():
        text = spec.get("help")
        if not isinstance(text, str):
            continue
        assert not CONSTANT.search(text), f"{name}: a constant's name in its help: {text!r}"
        if spec["type"] in SLIDERS and RANGE.search(text):  # it names the slider's ends
            assert {float(spec["min"]), float(spec["max"])} <= numbers_in(text), (name, text)


def test_foragings_help_shows_its_constants_and_its_sliders_ends():
    inputs = parameter_inputs(foraging.ForagingModel)
    _check_help(inputs)
    expected = {
        "width": (foraging.MAX_SIDE, 3, 40),
        "height": (foraging.MAX_SIDE, 3, 40),
        "n_robots": (foraging.MAX_ROBOTS, 1, 200),
        "n_steps": (foraging.MAX_STEPS, 1, 2000),
    }
    for name, (limit, low, high) in expected.items():
        spec = inputs[name]
        assert (
            (spec["min"], spec["max"])
            == (low, high)
            == foraging.ForagingModel.parameter_ranges[name][:2]
        )
        numbers = numbers_in(spec["help"])
        assert {float(limit), float(low), float(high)} <= numbers, spec["help"]
        assert spec["help"].endswith(f"; the slider: {low:,} to {high:,}."), spec["help"]
    assert inputs["width"]["help"] == "grid size in cells, 3 to 500; the slider: 3 to 40."


@pytest.mark.parametrize("space", SPACES)
def test_a_new_scenarios_help_shows_numbers_not_names(tmp_path, monkeypatch, space):
    """``abm new`` writes docstrings naming its constants ("in [1, MAX_STEPS]"); its page
    shows their values and the sliders' ends."""
    name = f"helped-{space}"
    pkg = name.replace("-", "_")
    write_package(name, space=space, where=tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path / name))
    try:
        module = importlib.import_module(f"{pkg}.model")
        cls = getattr(module, class_name(pkg))
        inputs = parameter_inputs(cls)
        _check_help(inputs)
        steps = inputs["n_steps"]
        assert f"in [1, {module.MAX_STEPS:,}]" in steps["help"]
        assert steps["help"].endswith(f"; the slider: {steps['min']} to {steps['max']}.")
    finally:
        for mod in [m for m in sys.modules if m == pkg or m.startswith(f"{pkg}.")]:
            del sys.modules[mod]


def test_only_numeric_constants_are_written_out():
    namespace = {"MAX_SIDE": 500, "MIN_RATE": 0.25, "FLAG_ON": True, "NAME_OF": "x"}
    text = "3 to MAX_SIDE, at least MIN_RATE; FLAG_ON, NAME_OF, MAX_UNKNOWN, T, eq. 5"
    assert with_constants(text, namespace) == (
        "3 to 500, at least 0.25; FLAG_ON, NAME_OF, MAX_UNKNOWN, T, eq. 5"
    )


def test_the_slider_note_only_where_the_help_states_another_range():
    slider = {"type": "SliderInt", "min": 3, "max": 40}
    assert (
        slider_help("grid size, 3 to 500.", slider) == "grid size, 3 to 500; the slider: 3 to 40."
    )
    assert slider_help("grid size, 3 to 40.", slider) == "grid size, 3 to 40."
    assert slider_help("grid size in cells.", slider) == "grid size in cells."
    rate = {"type": "SliderFloat", "min": 0.05, "max": 2.0}
    assert slider_help("temperature, > 0.", rate) == "temperature, > 0; the slider: 0.05 to 2."
    box = {"type": "InputInt"}
    assert slider_help("seed, at most 10.", box) == "seed, at most 10."
