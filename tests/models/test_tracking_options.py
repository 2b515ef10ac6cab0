"""The tracking Reading declared once (abm.options): the explore space it gives is the one the
reading numbers were given in, the docs table is up to date, the kernel's record holds each
option's code under its name, and every option's every value steps as the plain reference."""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from tracking_reference import ReferenceTracking, step_in_lock_step

from abm.options import options_page, schema_of
from analysis.readings import TARGET_PLACEMENTS
from analysis.readings import tracking as tracking_spec
from models.tracking import kernel as K
from models.tracking.model import READINGS, Reading, TargetTrackingModel
from models.tracking.params import PARAMS, reading_params

ROOT = Path(__file__).resolve().parents[2]
SCHEMA = schema_of(Reading)

#: The explore space as analysis/readings.py wrote it out by hand before the declarations
#: (issue 29): the derived space must be this one, in this order, so that every reading
#: number (``abm calibrate --readings``, stored explore folders) keeps its meaning.
HAND_WRITTEN = {
    "robot_updates": ["sequential", "synchronous"],
    "e3_form": ["dot", "norm", "field"],
    "utility_form": ["product", "additive"],
    "renormalise": [True, False],
    "shield_radius": [2.0, 1.0, 4.0],
    "skip_first_update": [True, False],
    "fear_bump": [0.2, 0.5],
    "trait_tol": [1e-9, 1e-3],
    "gradient_floor": [1e-9, 1e-3],
    "neighbours": ["active", "unshot"],
    "reward_scale": ["direction-cosine", "raw"],
    "trait_denominator": ["delta-reward", "reward"],
    "trait_clip": [1.0, None],
    "shot_form": ["field", "gradient"],
    "shot_after_move": [True, False],
    "return_path": ["straight", "retrace"],
    "shielding": [0.0, 0.1, 0.3, 1.0],
    "p_high_form": ["gradient", "field"],
    "robot_sign": ["as-written", "plus", "minus"],
    "f_max_field": ["target", "total"],
    "target": ["drawn", "midpoint"],
}


def test_the_derived_explore_space_is_the_hand_written_one_number_for_number():
    spec = tracking_spec()
    assert list(spec.choices.items()) == list(HAND_WRITTEN.items())
    assert [type(v) for opts in spec.choices.values() for v in opts] == [
        type(v) for opts in HAND_WRITTEN.values() for v in opts
    ]
    assert spec.factorial_size() == 14_155_776
    # the numbers before issue 17's fields: its 9 choices at their defaults (first)
    assert spec.reading(12287) == {
        **{name: opts[0] for name, opts in HAND_WRITTEN.items()},
        **{name: opts[-1] for name, opts in list(HAND_WRITTEN.items())[9:]},
    }
    assert spec.reading(12288)["gradient_floor"] == 1e-3
    assert list(TARGET_PLACEMENTS) == HAND_WRITTEN["target"]


def test_the_options_page_is_generated_from_the_declarations_and_up_to_date():
    page = (ROOT / "docs" / "scenarios" / "tracking-options.md").read_text()
    assert page == options_page(Reading, "The tracking Reading's options"), (
        "regenerate: python -m abm.options models.tracking.model:Reading "
        '"The tracking Reading\'s options" > docs/scenarios/tracking-options.md'
    )
    rows = [line.split("`")[1] for line in page.splitlines() if line.startswith("| `")]
    assert rows == [o.name for o in SCHEMA.options]


def test_the_kernel_record_holds_each_options_code_under_its_name():
    literal = READINGS["literal"]
    rec = reading_params(literal, 0.01, 0.1, 10.0)[0]
    assert rec.dtype == PARAMS
    for opt in SCHEMA.options:
        for name, code in zip(opt.fields, opt.code(getattr(literal, opt.name)), strict=True):
            assert rec[name] == code, opt.name
    assert rec["clip"] == np.inf and not rec["delta_den"] and rec["raw"] and not rec["straight"]


def test_every_record_field_is_read_by_name_in_the_kernel():
    source = "".join(
        (ROOT / "models" / "tracking" / f"{m}.py").read_text() for m in ("step", "mission")
    )
    read = set(re.findall(r"\bpar\.(\w+)", source))
    assert set(PARAMS.names) == read


#: Numeric options no explore space tries, and the value the walk below tries for each: a
#: new one fails test_every_option_has_values_to_walk until it is given one here.
UNEXPLORED = {"robot_sigma": [2.0], "speed": [0.5]}
#: An option read only when another is set is walked with that one set too.
ON_TOP = {"shield_radius": {"shielding": 1.0}}


def values(opt) -> list:
    """An option's non-default values to walk: its choices, both bools, or its explore values."""
    if opt.choices is not None:
        vals = list(opt.choices)
    elif isinstance(opt.default, bool):
        vals = [False, True]
    else:
        vals = list(opt.explore) or UNEXPLORED.get(opt.name, [])
    return [v for v in vals if v != opt.default]


WALK = [(o.name, v) for o in SCHEMA.options for v in values(o)]


def test_every_option_has_values_to_walk():
    assert [o.name for o in SCHEMA.options if not values(o)] == []
    assert len(WALK) == 28


@pytest.mark.parametrize("name, value", WALK, ids=[f"{n}={v}" for n, v in WALK])
def test_every_declared_value_steps_as_the_plain_reference(name, value):
    """From the model's exact state each step, the reference takes the same step (states,
    shots, positions, traits and F_max) under every declared value of every option."""
    reading = replace(Reading(**ON_TOP.get(name, {})), **{name: value})
    swarm = dict(n_robots=8, n_courageous=2, collect_every=0)
    model = TargetTrackingModel(rng=5, reading=reading, **swarm)
    step_in_lock_step(
        model, ReferenceTracking(seed=5, reading=reading, n_robots=8, n_courageous=2), 40
    )
    assert model.steps == 40


def test_the_kernel_facade_names_its_old_slots_as_record_fields():
    m = TargetTrackingModel(n_robots=2, rng=0)
    assert m.swarm.params[K.P_TX] == m.target.real and K.P_TX in PARAMS.names
