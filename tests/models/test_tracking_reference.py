"""Every Reading field through the plain reference (issue 29): each non-default option,
one at a time on the calibrated preset, changes the run, and the compiled model and the
loop-based reference (tests/models/tracking_reference.py) take the same steps under it."""

from __future__ import annotations

import ast
import re
from dataclasses import fields, replace

import numpy as np
import pytest
from tracking_reference import ReferenceTracking, step_in_lock_step

from models.tracking.model import READINGS, Reading, TargetTrackingModel

PRESET = READINGS["calibrated"]
#: a small swarm (two fixed courageous robots, so that courageous_pick is read), eq. (46)
SWARM = dict(n_robots=8, n_courageous=2)
SEED = 3
#: enough steps that every option below changes the run (the latest first change measured
#: at this seed: f_max_field "total" at step 47) and shots have happened (fear_bump, retrace)
STEPS = 60

#: Fields the reference has no code for because they do not change the step, each with its
#: reason. Empty: every Reading field changes the step.
NOT_A_STEP: dict[str, str] = {}
#: The values tried for the numeric fields (choice and bool fields take every accepted value).
NUMBERS: dict[str, list] = {
    "gradient_floor": [1e-2],
    "trait_tol": [1e-2],
    "trait_clip": [None, 0.05],
    "fear_bump": [0.5],
    "robot_sigma": [2.0],
    "speed": [0.5],
    "shielding": [1.0],
    "shield_radius": [4.0],
}
#: A field read only when another is set is tried on the preset with that one set too.
ON_TOP = {"shield_radius": {"shielding": 1.0}}


def accepted(name: str) -> list | None:
    """A choice or bool field's accepted values (from its validation message); None else."""
    default = getattr(PRESET, name)
    if isinstance(default, bool):
        return [False, True]
    if not isinstance(default, str):
        return None
    try:
        Reading(**{name: "\x00not an option"})
    except ValueError as err:
        listed = re.search(r"must be one of (.*); got", str(err)).group(1)
        return list(ast.literal_eval(f"({listed},)"))
    raise AssertionError(f"reading.{name} accepts any string")


def options(name: str) -> list:
    """The non-default values of a field walked through the reference ([] if none given)."""
    values = accepted(name)
    if values is None:
        values = NUMBERS.get(name, [])
    return [v for v in values if v != getattr(PRESET, name)]


WALKED = [f.name for f in fields(Reading) if f.name not in NOT_A_STEP]
OPTIONS = [(name, value) for name in WALKED for value in options(name)]


def test_every_reading_field_is_walked_through_the_reference():
    """A new Reading field fails here until it has options below (or a reason it does not
    change the step); a choice gets all its options automatically."""
    assert set(NOT_A_STEP) <= {f.name for f in fields(Reading)}
    assert [name for name in WALKED if not options(name)] == []
    assert accepted("robot_sign") == ["as-written", "plus", "minus"]  # the parsing works
    assert len(OPTIONS) == 26


def flown(reading: Reading) -> np.ndarray:
    """Positions and traits of the swarm after each of the first STEPS steps."""
    model = TargetTrackingModel(rng=SEED, collect_every=0, reading=reading, **SWARM)
    out = []
    for _ in range(STEPS):
        model.step()
        out.append(np.c_[model.space.agent_positions, model.traits])
    return np.array(out)


@pytest.mark.parametrize("name, value", OPTIONS, ids=[f"{n}={v}" for n, v in OPTIONS])
def test_every_option_steps_as_the_plain_reference(name, value):
    """The option changes the run within STEPS (its branch is taken), and from the model's
    exact state each step the reference takes the same step: the same states and shots,
    positions and traits equal to rounding (1e-7)."""
    base = replace(PRESET, **ON_TOP.get(name, {}))
    reading = replace(base, **{name: value})
    assert not np.array_equal(flown(reading), flown(base))
    model = TargetTrackingModel(rng=SEED, collect_every=0, reading=reading, **SWARM)
    step_in_lock_step(model, ReferenceTracking(seed=SEED, reading=reading, **SWARM), STEPS)
    assert model.steps == STEPS and model.running


#: the three fields issue 29 found without reference code, together and with the shot forms
#: that read F_max after the move (calibrated) or before it (literal), for whole missions
COMBINED = {
    "gradient-shot-total-plus": dict(
        n_robots=6, shot_model="eq47", max_seconds=150,
        reading=replace(PRESET, shot_form="gradient", f_max_field="total", robot_sign="plus"),
    ),
    "literal-minus-total-field": dict(
        n_robots=8, shot_model="eq47", max_seconds=150,
        reading=replace(READINGS["literal"], robot_sign="minus", f_max_field="total",
                        p_high_form="field"),
    ),
}  # fmt: skip


@pytest.mark.parametrize("kw", COMBINED.values(), ids=COMBINED)
def test_the_new_fields_together_step_as_the_plain_reference_for_a_whole_mission(kw):
    """Together, and with F_max taken again after the move (eq. 46 at the new point), model
    and reference take the same steps to the mission's end."""
    model = TargetTrackingModel(rng=SEED, collect_every=0, **kw)
    step_in_lock_step(model, ReferenceTracking(seed=SEED, **kw))
    assert len(model.shots) > 0 and model.steps > 20
