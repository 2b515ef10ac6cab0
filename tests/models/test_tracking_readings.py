"""Scenario 3 read through plain values (what sweeps, explore and sensitivity hold)."""

from __future__ import annotations

import pytest

from models.tracking.model import READINGS, TargetTrackingModel, reading_from


def test_a_dict_reading_is_its_fields_on_a_preset():
    r = reading_from({"robot_sigma": 3.0})
    assert r == READINGS["calibrated"].__class__(robot_sigma=3.0)
    lit = reading_from({"preset": "literal", "fear_bump": 0.1})
    assert lit.shot_form == READINGS["literal"].shot_form and lit.fear_bump == 0.1
    a = TargetTrackingModel(reading={"preset": "literal"}, rng=4, collect_every=0).run()
    b = TargetTrackingModel(reading="literal", rng=4, collect_every=0).run()
    assert a == pytest.approx(b, nan_ok=True)


def test_a_dict_reading_names_unknown_fields_and_bad_values():
    with pytest.raises(ValueError, match="no field"):
        reading_from({"robot_sigmaa": 3.0})
    with pytest.raises(ValueError, match="reading preset must be one of"):
        reading_from({"preset": "loose"})
    with pytest.raises(ValueError, match="reading.robot_sigma"):
        TargetTrackingModel(reading={"robot_sigma": -1.0})


def test_shot_factor_overrides_the_shot_models_factor():
    m = TargetTrackingModel(shot_model="eq47", shot_factor=0.05, rng=0)
    assert m.shot_factor == 0.05
    assert TargetTrackingModel(shot_model="eq47", rng=0).shot_factor == 0.1
    never = TargetTrackingModel(n_robots=5, shot_factor=0.0, rng=1, collect_every=0)
    assert never.run()["n_shot"] == 0
    with pytest.raises(ValueError, match="shot_factor must be in"):
        TargetTrackingModel(shot_factor=2.0)


def _flown(reading, seed):
    model = TargetTrackingModel(
        n_robots=20, shot_model="eq47", reading=reading, rng=seed, collect_every=0
    )
    model.run()
    return model


def _same(a, b) -> bool:
    return (
        a.shots == b.shots
        and a.swarm.positions.tobytes() == b.swarm.positions.tobytes()
        and a.swarm.traits.tobytes() == b.swarm.traits.tobytes()
    )


@pytest.mark.parametrize(
    "field, default, other",
    [("p_high_form", "gradient", "field"), ("robot_sign", "as-written", "plus"),
     ("robot_sign", "as-written", "minus"), ("f_max_field", "target", "total")],
)  # fmt: skip
def test_new_reading_fields_leave_the_run_bit_identical_at_default_and_change_it_set(
    field, default, other
):
    Reading = READINGS["calibrated"].__class__
    assert getattr(Reading(), field) == default
    for seed in (0, 1):
        assert _same(_flown(Reading(**{field: default}), seed), _flown("calibrated", seed))
    changed = [
        not _same(_flown(Reading(**{field: other}), s), _flown("calibrated", s)) for s in (0, 1)
    ]
    assert all(changed)
    with pytest.raises(ValueError, match=f"reading.{field}"):
        Reading(**{field: "sideways"})
