"""Scenario 3 read through plain values (what sweeps, explore and sensitivity hold), and
the reading fields of issue 17: synchronous robot updates, the E3 form, eq. (35) additive,
no renormalisation after step 13, the shielding radius."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from tracking_reference import ReferenceTracking, step_in_lock_step

from models.tracking import kernel as K
from models.tracking.model import READINGS, Reading, TargetTrackingModel, reading_from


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


def _flown(reading, seed, steps=None, n_robots=20):
    model = TargetTrackingModel(
        n_robots=n_robots, shot_model="eq47", reading=reading, rng=seed, collect_every=0
    )
    model.run(steps)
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


# ---- issue 17: the remaining reading gaps of sec. 4.5 ------------------------------------
@pytest.mark.parametrize(
    "field, default, other",
    [("robot_updates", "sequential", "synchronous"), ("e3_form", "dot", "norm"),
     ("e3_form", "dot", "field"), ("utility_form", "product", "additive"),
     ("renormalise", True, False)],
)  # fmt: skip
def test_each_new_field_is_todays_run_at_its_default_and_changes_it_set(field, default, other):
    assert getattr(Reading(), field) == default
    for seed in (0, 1):
        assert _same(_flown(Reading(**{field: default}), seed), _flown("calibrated", seed))
        assert not _same(_flown(Reading(**{field: other}), seed), _flown("calibrated", seed))


@pytest.mark.parametrize(
    "field, bad, accepted",
    [("robot_updates", "parallel", "sequential"), ("e3_form", "cross", "norm"),
     ("utility_form", "sum", "additive"), ("renormalise", "yes", "True or False"),
     ("shield_radius", -1.0, "[0, 1e+06]"), ("shield_radius", math.nan, "finite")],
)  # fmt: skip
def test_a_bad_value_is_refused_naming_the_field(field, bad, accepted):
    with pytest.raises(ValueError, match=f"reading.{field}") as err:
        Reading(**{field: bad})
    assert accepted in str(err.value)
    with pytest.raises(ValueError, match=f"reading.{field}"):  # as a sweep gives it
        TargetTrackingModel(reading={field: bad})


def _mirror_pair(updates: str) -> TargetTrackingModel:
    """Two robots out at mirror images about the x axis, the target on it, equal traits."""
    m = TargetTrackingModel(n_robots=2, reading={"robot_updates": updates}, rng=0)
    for robot in m.robots:
        robot.launch()
    sw = m.swarm
    sw.params[K.P_TX], sw.params[K.P_TY] = 30.0, 0.0
    sw.positions[:] = ((5.0, 3.0), (5.0, -3.0))
    sw.traits[:] = (0.2, 0.3, 0.5)
    return m


@pytest.mark.parametrize("updates", ["synchronous", "sequential"])
def test_synchronous_robots_at_a_symmetric_start_stay_symmetric(updates):
    """Same draws for both (never shot): on the step's start positions the two see mirror
    images of one another, to the bit; in turn the second sees the first already moved."""
    m = _mirror_pair(updates)
    sw = m.swarm
    symmetric = []
    for _ in range(15):
        sw.draws[:] = (0.3, 1.0)
        sw.step()
        (x0, y0), (x1, y1) = sw.positions.tolist()
        symmetric.append(
            x0 == x1 and y0 == -y1 and sw.traits[0].tobytes() == sw.traits[1].tobytes()
        )
    assert abs(y0) > 0.1  # they did not simply meet on the axis
    assert all(symmetric) if updates == "synchronous" else not any(symmetric)


def test_additive_utility_chooses_as_the_product_when_j_is_one():
    """eq. (35) read as payoff + J: with J = 1 for both actions P(uphill) is the product's
    (U shifts by 1 on both sides); with J = 0 the product is blind, the sum is the payoff."""
    par = TargetTrackingModel(rng=0).swarm.params.copy()
    add = par.copy()
    add[K.P_ADDITIVE] = 1.0
    for p1 in (0.0, 0.3, 0.8, 1.0):
        pu, pd = K.expected_utilities(par, p1, 1.0, 1.0)
        au, ad = K.expected_utilities(add, p1, 1.0, 1.0)
        assert (au, ad) == pytest.approx((pu + 1.0, pd + 1.0), abs=1e-15)
        assert au - ad == pytest.approx(pu - pd, abs=1e-14)
        assert K.expected_utilities(par, p1, 0.0, 0.0) == (0.0, 0.0)
        payoff = (-1 * p1 + 5 * (1 - p1), 4 * p1 - 2 * (1 - p1))  # Table 5
        assert K.expected_utilities(add, p1, 0.0, 0.0) == payoff
        j = (0.4, -0.7)
        assert K.expected_utilities(par, p1, *j) == (pu * j[0], pd * j[1])  # Table 5 x J


def test_without_renormalisation_the_traits_sum_drifts_and_the_model_still_runs():
    off = _flown({"renormalise": False}, 3, n_robots=10)
    on = _flown("calibrated", 3, n_robots=10)
    adaptive = off.swarm.adaptive.astype(bool)
    drift = np.abs(off.swarm.traits[adaptive].sum(axis=1) - 1.0)
    assert drift.max() > 1e-3  # eq. (44) alone: nothing pulls the sum back to 1
    assert np.allclose(on.swarm.traits.sum(axis=1), 1.0, atol=1e-12)
    metrics = off.run()
    assert metrics["n_shot"] > 0 and math.isfinite(metrics["courage_mean"])
    assert not off.running and len(off.snapshot()) == 10
    assert off.law.normalize is False and on.law.normalize is True


def test_without_renormalisation_a_trait_step_is_eq44_alone():
    """One compiled adaptation against gamma + eta * clip(Delta E / sum Delta E)."""
    m = TargetTrackingModel(n_robots=1, reading={"renormalise": False}, rng=0)
    sw = m.swarm
    sw.flags[0, [K.F_ACTED, K.F_ADAPTIVE, K.F_HAS_PREV]] = 1
    sw.traits[0] = (0.5, 0.3, 0.2)
    sw.prev_rewards[0] = (0.1, 0.2, 0.3)
    sw.rewards[0] = (0.4, -0.5, 0.2)
    K.adapt_traits(sw.params, sw.table, sw.flags)
    d = np.array([0.3, -0.7, -0.1])
    step = np.clip(d / d.sum(), -1.0, 1.0)
    assert sw.traits[0] == pytest.approx(np.array([0.5, 0.3, 0.2]) + 0.01 * step, abs=1e-15)
    assert sw.traits[0].sum() != pytest.approx(1.0, abs=1e-4)
    law = m.law  # the framework's law, normalize=False: the same step
    law.step(np.array([0.5, 0.3, 0.2]), np.array([0.1, 0.2, 0.3]))
    assert law.step(np.array([0.5, 0.3, 0.2]), np.array([0.4, -0.5, 0.2])) == pytest.approx(
        sw.traits[0], abs=1e-15
    )


@pytest.mark.parametrize("form", ["norm", "field"])
def test_e3_forms_are_the_neighbours_field_at_the_new_point(form):
    """cooperation_forms against numpy: |sum grad R_j(p +- u)| or sum R_j(p +- u)."""
    rng = np.random.default_rng(5)
    pts = rng.normal(scale=4.0, size=(12, 2))
    mask = (rng.random(12) < 0.8).astype(float)
    near = np.vstack([pts[:, 0], pts[:, 1], mask])
    p, u, s_r = np.array([0.5, -1.0]), np.array([0.6, 0.8]), 4.0
    kr = 1.0 / (2.0 * s_r**2)
    got = K.cooperation_forms(near, p[0], p[1], u[0], u[1], kr, form == "norm", np.empty((4, 12)))
    want = []
    for q in (p + u, p - u):
        d = pts - q
        wgt = mask * np.exp(-kr * (d**2).sum(axis=1))
        want.append(np.hypot(*(wgt[:, None] * d).sum(axis=0)) if form == "norm" else wgt.sum())
    assert got == pytest.approx(tuple(want), rel=1e-13)


@pytest.mark.parametrize("form", ["norm", "field"])
def test_e3_forms_reward_both_actions_non_negatively(form):
    """The dot form rewards moving up the neighbours' gradient and penalises moving down it;
    the norm and field forms read a magnitude at the new point, never negative."""
    model = TargetTrackingModel(
        n_robots=20, shot_model="eq47", reading={"e3_form": form}, rng=2, collect_every=0
    )
    dot = TargetTrackingModel(n_robots=20, shot_model="eq47", rng=2, collect_every=0)
    lows = {}
    for name, m in (("form", model), ("dot", dot)):
        low = 0.0
        for _ in range(80):
            m.step()
            acted = m.swarm.flags[:, K.F_ACTED].astype(bool)
            if acted.any():
                low = min(low, float(m.swarm.rewards[acted, 2].min()))
        lows[name] = low
    assert lows["form"] >= 0.0 and lows["dot"] < 0.0


def test_zero_shield_radius_is_no_shielding_bit_for_bit():
    for seed in (0, 1):
        a = _flown({"shielding": 1.0, "shield_radius": 0.0}, seed)
        assert _same(a, _flown("calibrated", seed))
        default = _flown({"shielding": 1.0}, seed)
        assert _same(default, _flown({"shielding": 1.0, "shield_radius": 2.0}, seed))
        assert not _same(default, _flown("calibrated", seed))


def test_a_wider_shielding_radius_means_fewer_shots():
    """Shots in the first 60 steps of 20 eq. (47) missions at shielding 1: more neighbours
    counted around the shot point divide P(shot) more (measured 303 / 46 / 33 at radius
    0 / 0.5 / 2 robot_sigma, and 33 up to 8: the early swarm is one huddle)."""
    shots = [
        sum(
            len(_flown({"shielding": 1.0, "shield_radius": r}, seed, 60).shots)
            for seed in range(20)
        )
        for r in (0.0, 0.5, 2.0)
    ]
    assert shots[0] > shots[1] > shots[2] > 0


#: the new fields off their defaults, alone and together, for the lock-step reference
LOCK_STEP = {
    "synchronous": dict(n_robots=10, reading=Reading(robot_updates="synchronous")),
    "sync-shielded": dict(
        n_robots=12, shot_model="eq47", max_seconds=200,
        reading=Reading(robot_updates="synchronous", shielding=1.0, shield_radius=1.0),
    ),
    "norm-additive": dict(
        n_robots=10, shot_model="eq47", reading=Reading(e3_form="norm", utility_form="additive")
    ),
    "field-raw-unnormalised": dict(
        n_robots=8, max_seconds=150,
        reading=Reading(e3_form="field", reward_scale="raw", renormalise=False),
    ),
    "literal-field-sync": dict(
        n_robots=8, shot_model="eq47", max_seconds=150,
        reading=replace(READINGS["literal"], e3_form="field", robot_updates="synchronous",
                        renormalise=False, shielding=2.0, shield_radius=3.0),
    ),
}  # fmt: skip


@pytest.mark.parametrize("kw", LOCK_STEP.values(), ids=LOCK_STEP)
def test_each_new_field_steps_as_the_plain_reference(kw):
    """From the model's exact state, the loop-based reference (tests/models/
    tracking_reference.py, one neighbour at a time) takes the same step: the same states and
    shots, positions and traits equal to rounding (1e-7), for a whole mission."""
    model = TargetTrackingModel(rng=3, collect_every=0, **kw)
    step_in_lock_step(model, ReferenceTracking(seed=3, **kw))
    assert len(model.shots) > 0 and model.steps > 20
