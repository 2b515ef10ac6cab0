"""The tracking model built in bulk (issue 20): robots made from one checked trait matrix,
the parameter checks kept per parameter set, and the same missions as before."""

import math
import threading

import numpy as np
import pytest

from models.tracking import TargetTrackingModel
from models.tracking import model as tracking_model
from models.tracking.agents import Robot
from models.tracking.kernel import Swarm


def test_bulk_robots_are_mesa_agents_viewing_the_swarms_rows():
    m = TargetTrackingModel(n_robots=7, n_courageous=2, rng=5)
    assert list(m.agents) == m.robots == m.space.active_agents
    assert [r.unique_id for r in m.robots] == list(range(1, 8))
    for i, r in enumerate(m.robots):
        assert r.model is m and r.space is m.space and r.swarm is m.swarm and r.index == i
        assert r.traits.base is not None and np.shares_memory(r.traits, m.swarm.traits[i])
        assert (r.courage, r.fear, r.cooperation) == tuple(m.swarm.traits[i])
        np.testing.assert_array_equal(r.position, [0.0, 0.0])
    brave = [r.index for r in m.robots if r.courageous]
    assert len(brave) == 2 and m.swarm.adaptive.tolist() == [
        int(not r.courageous) for r in m.robots
    ]
    assert m.swarm.traits[brave].tolist() == [[1.0, 0.0, 0.0]] * 2
    r = m.robots[3]
    r.fear = 0.9  # a write through the robot lands in the swarm's row
    assert m.swarm.traits[3, 1] == r.fear and r.last_action is None and r.last_utility is None


def test_a_robot_made_alone_still_checks_its_traits():
    m = TargetTrackingModel(n_robots=2, rng=1)
    with pytest.raises(ValueError, match=r"the traits of Robot 3 must be finite numbers; 'fear'"):
        Robot(m.space, m, np.array([0.5, math.nan, 0.5]), index=2)
    with pytest.raises(ValueError, match="give traits or trait_row, not both"):
        Robot(m.space, m, np.array([0.5, 0.5, 0.0]), index=0, swarm=m.swarm)


def test_the_swarms_trait_matrix_is_checked_once_naming_row_and_trait():
    bad = np.full((4, 3), 1 / 3)
    bad[2, 2] = math.inf
    with pytest.raises(ValueError, match="Robot agents must be finite numbers; row 2, 'coop"):
        Robot.trait_matrix(bad, 4)
    with pytest.raises(ValueError, match=r"one row per agent \(5 rows\)"):
        Robot.trait_matrix(bad, 5)


def _fresh(**kw):
    """A model whose parameters are checked afresh (the kept sets emptied first)."""
    tracking_model._CHECKED._sets.clear()
    return TargetTrackingModel(**kw)


@pytest.mark.parametrize(
    "kw",
    [
        dict(n_robots=20, shot_model="eq47", collect_every=0),
        dict(n_robots=9, n_courageous=3, reading="literal", max_seconds=60),
        dict(n_robots=6, reading={"preset": "literal", "shielding": 0.3}, shot_factor=0.05),
    ],
)
def test_a_kept_parameter_set_gives_the_same_mission_as_a_fresh_check(kw):
    a = _fresh(rng=11, **kw)
    b = TargetTrackingModel(rng=11, **kw)  # the set kept by a
    assert len(tracking_model._CHECKED) == 1
    assert not np.shares_memory(a.swarm.params, b.swarm.params)
    np.testing.assert_array_equal(a.swarm.params, b.swarm.params)
    assert repr(a.run()) == repr(b.run())  # every metric to the last bit (NaN too)
    assert a.reading == b.reading and a.law.__dict__ == b.law.__dict__
    assert a.law is not b.law  # each model its own law object


def test_kernel_parameters_are_those_of_the_uncached_formulas():
    """swarm.params: the kept part (_reading_params) and the target's, as one formula."""
    from abm.fields import max_gradient_norm, robot_amplitude
    from models.tracking import kernel as K

    m = _fresh(n_robots=3, reading="literal", rng=4)
    p = m.swarm.params
    amp = robot_amplitude(m.reading.robot_sigma)
    assert p[K.P_TK] == m.target_K and p[K.P_KT] == 1.0 / (2.0 * m.target_sigma**2)
    assert p[K.P_FLOOR_T] == m.reading.gradient_floor * max_gradient_norm(
        m.target_K, m.target_sigma
    )
    assert p[K.P_AR] == amp and p[K.P_CLIP] == math.inf and p[K.P_DELTA_DEN] == 0.0
    assert (p[K.P_TX], p[K.P_TY]) == (m.target.real, m.target.imag)


def test_bad_parameters_are_refused_every_time_and_kept_sets_are_bounded():
    for _ in range(2):  # a refused set is never kept
        with pytest.raises(ValueError, match=r"eta must be in \(0, 1\]"):
            TargetTrackingModel(eta=2.0, rng=0)
    tracking_model._CHECKED._sets.clear()
    for k in range(tracking_model._CHECKED.maxsize + 5):
        TargetTrackingModel(n_robots=1, max_seconds=k + 1, rng=0)
    assert len(tracking_model._CHECKED) == tracking_model._CHECKED.maxsize


def test_keys_tell_types_and_signed_zeros_apart_and_skip_unplain_values():
    key = tracking_model._parameters_key
    base = (20, 0, 0.01, "eq47", None, (10.0, 40.0), (15.0, 25.0), 1000, 1)
    assert key(base, "calibrated") != key((20.0, *base[1:]), "calibrated")
    minus, plus = (*base[:5], (-0.0, 40.0), *base[6:]), (*base[:5], (0.0, 40.0), *base[6:])
    assert key(minus, "calibrated") != key(plus, "calibrated")
    assert key((np.int64(20), *base[1:]), "calibrated") is None
    reading = tracking_model.Reading(shielding=0.5)
    assert key(base, reading) == key(base, reading) != key(base, tracking_model.Reading())
    assert key(base, {"preset": "literal"}) == key(base, {"preset": "literal"})
    assert key(base, {"preset": np.str_("literal")}) is None


def test_models_built_in_threads_share_the_kept_sets():
    tracking_model._CHECKED._sets.clear()
    results, errors = [], []

    def build(seed):
        try:
            for k in range(40):
                m = TargetTrackingModel(n_robots=3, max_seconds=20 + k % 7, rng=seed + k)
                results.append((seed + k, k % 7, m.run()["total_time"]))
        except Exception as exc:  # reported below
            errors.append(exc)

    threads = [threading.Thread(target=build, args=(1000 * t,)) for t in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors and len(results) == 160 and len(tracking_model._CHECKED) == 7
    for seed, k, total in results[::17]:
        assert _fresh(n_robots=3, max_seconds=20 + k, rng=seed).run()["total_time"] == total


def test_swarm_made_before_its_robots_binds_the_spaces_positions():
    swarm = Swarm(4, neighbours_waiting=True)
    assert swarm.positions.shape == (4, 2) and swarm.mask.tolist() == [1.0] * 4
    assert np.isnan(swarm.p_uphill).all() and (swarm.log[:, :3] == -1).all()
    assert np.shares_memory(swarm.utility, swarm.table) and swarm.rewards.shape == (4, 3)
    with pytest.raises(ValueError, match=r"positions must have shape \(4, 2\)"):
        swarm.bind_positions(np.zeros((3, 2)))


@pytest.mark.parametrize("bits", [np.random.PCG64, np.random.MT19937, np.random.Philox])
def test_the_one_draw_of_construction_is_rngs_uniform_then_random(bits):
    """The target, its sigma and the first traits come from one rng.random call: the same
    doubles as rng.uniform(distance), rng.uniform(0, 2 pi), rng.uniform(sigma) and
    rng.random((n, 3)), drawn in that order (construction before issue 20)."""
    for seed in range(5):
        model = TargetTrackingModel(
            n_robots=9, target_distance=(3.0, 71.5), target_sigma=(0.5, 30.0),
            rng=np.random.Generator(bits(seed)),
        )  # fmt: skip
        # (Mesa's Model draws its own seed first when given a Generator)
        reference = np.random.Generator(bits(seed))
        reference.integers(np.iinfo(np.int32).max)
        distance = float(reference.uniform(3.0, 71.5))
        angle = float(reference.uniform(0.0, 2.0 * math.pi))
        sigma = float(reference.uniform(0.5, 30.0))
        initial = reference.random((9, 3))
        assert model.target_sigma == sigma
        assert model.target == complex(distance * math.cos(angle), distance * math.sin(angle))
        np.testing.assert_array_equal(model.traits, initial / initial.sum(axis=1, keepdims=True))
        assert model.rng.random(4).tolist() == reference.random(4).tolist()  # same state
