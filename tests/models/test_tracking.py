"""Scenario 3, the target-tracking swarm (Algorithm 4): equivalence, determinism, robustness,
and the numbers of issue 4 (Tables 6-7, huddling) as statistical checks."""

import math
import subprocess
import sys
from functools import cache
from pathlib import Path

import mesa
import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mesa.time import Priority
from tracking_reference import ReferenceTracking, step_in_lock_step

from abm.choice import two_action_probability
from abm.mesa_compat import (
    agent_records,
    collection_times,
    count_events,
    mesa_step,
    next_step_time,
    steps_paused,
)
from models.tracking import READINGS, Reading, RobotState, TargetTrackingModel
from models.tracking.agents import Robot

ROOT = Path(__file__).resolve().parents[2]


# ---- the model is the reference algorithm, step by step ---------------------------------
CONFIGS = [
    dict(n_robots=10),
    dict(n_robots=20, shot_model="eq47"),
    dict(n_robots=8, reading="literal", max_seconds=150),
    dict(n_robots=12, n_courageous=4, shot_model="eq47-10pct", max_seconds=250),
    dict(n_robots=12, shot_model="eq47", reading=Reading(shielding=1.0), max_seconds=200),
    dict(n_robots=8, reading=Reading(shot_form="gradient", shielding=3.0), max_seconds=150),
]


def _config_id(kw):
    return "-".join(
        f"shield{v.shielding}" if isinstance(v, Reading) else str(v) for v in kw.values()
    )


@pytest.mark.parametrize("kw", CONFIGS, ids=_config_id)
def test_every_step_of_a_mission_equals_the_plain_reference(kw):
    """From the model's exact state (and generator), the loop-based reference takes the same
    step: the same actions and shots, positions and traits equal to rounding (1e-7)."""
    model = TargetTrackingModel(rng=3, collect_every=0, **kw)
    ref = ReferenceTracking(seed=3, **kw)
    step_in_lock_step(model, ref)
    for mine, theirs in zip(model.shots, ref.shots, strict=True):
        assert (mine["robot"] - 1, mine["step"]) == theirs[:2]
        np.testing.assert_allclose(
            [mine["courage"], mine["fear"], mine["cooperation"]], theirs[4], atol=1e-7
        )


def test_free_running_model_and_reference_agree_until_rounding_grows():
    """Run side by side without resynchronising: identical to 1e-9 over the first 12 steps.
    (In a huddle rounding differences grow ~x1.8-2.5 per step; see the report.)"""
    model = TargetTrackingModel(n_robots=10, rng=0, collect_every=0)
    ref = ReferenceTracking(n_robots=10, seed=0)
    for _ in range(12):
        model.step()
        ref.step()
        np.testing.assert_allclose(model.space.agent_positions, np.c_[ref.x, ref.y], atol=1e-9)
        np.testing.assert_allclose(model.traits, np.array(ref.traits), atol=1e-9)


@pytest.mark.parametrize("shot", ["eq46", "eq47"])
@pytest.mark.parametrize("reading", ["calibrated", "literal"])
def test_free_running_missions_have_the_references_metrics(reading, shot):
    """100 whole missions each, never resynchronised: the same shots (robot, step), mission
    time and estimates (to 1e-9). One robot: with two or more interacting robots rounding
    differences grow by x1.8-2.5 per step in a huddle (measured, see the report), so whole
    missions agree only in lock-step. What this pins is the homecoming tolerance
    (kernel.HOME_TOL): without it the straight leg (dist <= speed on a whole number up to
    one ulp) and the retraced one (a track point on the base) arrive a step apart."""
    for seed in range(100):
        kw = dict(n_robots=1, shot_model=shot, reading=reading)
        model = TargetTrackingModel(rng=seed, collect_every=0, **kw)
        metrics = model.run()
        ref = ReferenceTracking(seed=seed, **kw).run()
        assert [(s["robot"] - 1, s["step"]) for s in model.shots] == [s[:2] for s in ref.shots]
        assert metrics["total_time"] == ref.total_time, seed
        np.testing.assert_allclose(
            [(s["x"], s["y"]) for s in model.shots], [s[2:4] for s in ref.shots], atol=1e-9
        )


def test_positions_and_traits_are_shared_arrays():
    model = TargetTrackingModel(n_robots=5, rng=1)
    assert model.swarm.positions is model.space.agent_positions
    robot = model.robots[2]
    assert np.shares_memory(robot.traits, model.traits)
    assert np.shares_memory(model.traits, model.swarm.table)
    model.run(30)
    assert robot.x == model.space.agent_positions[2, 0]


def test_probability_of_uphill_is_the_frameworks_eq43():
    rng = np.random.default_rng(0)
    u1, u2 = rng.normal(size=200) * 5, rng.normal(size=200) * 5
    ours = 0.5 * (1.0 + np.tanh(0.5 * (u1 - u2)))
    np.testing.assert_allclose(ours, two_action_probability(u1, u2), rtol=1e-14)


# ---- events, state, metrics --------------------------------------------------------------
def test_robot_i_leaves_the_base_at_step_i_and_mission_ends_all_home():
    model = TargetTrackingModel(n_robots=6, shot_model="eq47", rng=2)
    model.run()
    assert [r.launch_step for r in model.robots] == [1, 2, 3, 4, 5, 6]
    assert not model.running and all(r.state is RobotState.HOME for r in model.robots)
    m = model.mission_metrics()
    assert m["total_time"] == model.steps == max(r.home_step for r in model.robots)
    assert m["n_shot"] + m["n_capped"] + m["n_never_launched"] == 6
    errors = [s["error"] for s in model.shots]
    assert m["best_location_error"] == min(errors)
    assert math.isclose(m["mean_location_error"], float(np.mean(errors)))
    assert model.metrics() == m


def test_cap_sends_robots_home_unrecorded_and_counts_the_unlaunched():
    model = TargetTrackingModel(n_robots=30, max_seconds=20, rng=0)
    m = model.run()
    assert model.steps == 20 and not model.running
    assert m["n_never_launched"] == 10 and m["n_capped"] == 20 - m["n_shot"]


def test_table6_uses_the_traits_just_before_the_shot():
    model = TargetTrackingModel(n_robots=10, shot_model="eq47", rng=4)
    model.run()
    shot = [r for r in model.robots if r.traits_at_shot is not None]
    assert shot
    for r in shot:
        assert r.traits[1] > r.traits_at_shot[1]  # the fear bump came after
        assert math.isclose(r.traits.sum(), 1.0)
    courage = [r.traits_at_shot[0] for r in shot]
    assert math.isclose(model.mission_metrics()["courage_mean"], float(np.mean(courage)))


def test_courageous_robots_stay_fixed():
    model = TargetTrackingModel(n_robots=20, n_courageous=5, shot_model="eq47-10pct", rng=1)
    model.run(100)
    brave = [r for r in model.robots if r.courageous]
    assert len(brave) == 5
    for r in brave:
        assert r.traits.tolist() == [1.0, 0.0, 0.0]


def test_datacollector_histories_and_snapshot():
    model = TargetTrackingModel(n_robots=8, shot_model="eq47", rng=5)
    model.run()
    df = model.datacollector.get_model_vars_dataframe()
    assert len(df) == model.steps + 1
    assert {"n_active", "mean_courage", "nn_distance", "n_clusters"} <= set(df.columns)
    hist = model.robot_history(1)
    assert {"courage", "fear", "cooperation", "utility", "state", "x", "y"} <= set(hist.columns)
    assert len(hist) == model.steps + 1
    snap = model.snapshot()
    assert len(snap) == 8 and {"x", "y", "state", "courage", "courageous"} <= set(snap.columns)


def test_runs_under_mesa_batch_run():
    import mesa

    rows = mesa.batch_run(
        TargetTrackingModel,
        {"n_robots": [5], "shot_model": ["eq47"], "collect_every": [0]},
        number_processes=1,
        rng=[1, 2],
        max_steps=1000,
        display_progress=False,
    )
    assert len(rows) >= 2


# ---- determinism -------------------------------------------------------------------------
SCRIPT = (
    "from models.tracking import TargetTrackingModel as M;"
    "m=M(n_robots=10, shot_model='eq47', rng={seed}, collect_every=0); m.run();"
    "print(repr(m.space.agent_positions.tolist()), repr(m.traits.tolist()), m.shots)"
)


def _fresh(seed):
    out = subprocess.run(
        [sys.executable, "-c", SCRIPT.format(seed=seed)],
        capture_output=True,
        text=True,
        check=True,
        cwd=ROOT,
    )
    return out.stdout


def test_same_seed_same_mission_in_a_fresh_process():
    assert _fresh(7) == _fresh(7)


def test_different_seed_different_mission():
    a = TargetTrackingModel(n_robots=10, rng=1, collect_every=0)
    b = TargetTrackingModel(n_robots=10, rng=2, collect_every=0)
    a.run(50)
    b.run(50)
    assert a.target != b.target
    assert not np.allclose(a.traits, b.traits)


# ---- robustness --------------------------------------------------------------------------
points = st.sampled_from(["base", "target", "other", "free"])


@settings(max_examples=60, deadline=None)
@given(
    st.lists(points, min_size=2, max_size=7),
    st.lists(st.floats(-30, 30), min_size=14, max_size=14),
    st.sampled_from(sorted(READINGS)),
    st.sampled_from(["eq46", "eq47"]),
    st.integers(0, 2**16),
)
def test_traits_and_probabilities_stay_finite(where, coords, reading, shot, seed):
    """Coincident robots, robots on the target or base, exactly cancelling gradient sums."""
    n = len(where)
    model = TargetTrackingModel(
        n_robots=n, shot_model=shot, reading=reading, rng=seed, collect_every=0
    )
    for _ in range(n):  # launch everyone
        model.step()
    for i, kind in enumerate(where):
        z = {"base": 0j, "target": model.target, "other": model.robots[0].z}.get(
            kind, complex(coords[2 * i], coords[2 * i + 1])
        )
        model.robots[i].position = np.array([z.real, z.imag])
    if n >= 3:  # two robots symmetric about a third: their gradients cancel there
        pos = model.space.agent_positions
        model.robots[2].position = 2 * pos[0] - pos[1]
    for _ in range(5):
        model.step()
        for r in model.robots:
            if r.state is RobotState.ACTIVE or r.traits_at_shot is not None:
                assert 0.0 <= r.p_uphill <= 1.0 and 0.0 <= r.p_high_risk <= 1.0
        assert np.all(np.isfinite(model.traits)) and np.all(model.traits >= 0)
        np.testing.assert_allclose(model.traits.sum(axis=1), 1.0)
        assert np.all(np.isfinite(model.space.agent_positions))


@pytest.mark.parametrize(
    ("kw", "name"),
    [
        (dict(n_robots=5, n_courageous=6), "n_courageous"),
        (dict(n_courageous=-1), "n_courageous"),
        (dict(n_robots=0), "n_robots"),
        (dict(n_robots=-3), "n_robots"),
        (dict(target_sigma=(0.0, 5.0)), "target_sigma"),
        (dict(target_sigma=(-1.0, 5.0)), "target_sigma"),
        (dict(target_sigma=(10.0, 5.0)), "target_sigma"),
        (dict(target_distance=(-1.0, 5.0)), "target_distance"),
        (dict(reading="poetic"), "reading"),
        (dict(shot_model="eq48"), "shot_model"),
        (dict(eta=0.0), "eta"),
        (dict(max_seconds=0), "max_seconds"),
        (dict(n_robots=10_001), "n_robots"),
        (dict(target_sigma=(1e-300, 1e-300)), "target_sigma"),
        (dict(target_sigma=(1.0, 1e300)), "target_sigma"),
        (dict(target_distance=(0.0, 1e300)), "target_distance"),
        (dict(target_distance=(0.0, math.inf)), "target_distance"),
        (dict(target_sigma=(math.nan, 5.0)), "target_sigma"),
    ],
)
def test_bad_parameters_name_themselves(kw, name):
    with pytest.raises(ValueError, match=name):
        TargetTrackingModel(**kw)


def test_constructor_is_keyword_only():
    with pytest.raises(TypeError):
        TargetTrackingModel(20)


@pytest.mark.parametrize(
    "kw",
    [
        dict(target_sigma=(1e-3, 1e-3), target_distance=(1e6, 1e6)),
        dict(target_sigma=(1e6, 1e6), target_distance=(0.0, 0.0)),
        dict(reading=Reading(robot_sigma=1e-3)),
        dict(reading=Reading(robot_sigma=1e6, shot_form="gradient")),
        dict(reading="literal", target_sigma=(1e-3, 1e-3)),
    ],
    ids=["tiny-far-target", "huge-target", "tiny-robots", "huge-robots", "literal-tiny"],
)
def test_extreme_accepted_scales_stay_finite(kw):
    """The ends of every accepted length range give finite positions, traits and metrics."""
    model = TargetTrackingModel(n_robots=6, shot_model="eq47", max_seconds=60, rng=1, **kw)
    with np.errstate(all="raise"):
        metrics = model.run()
    assert np.all(np.isfinite(model.space.agent_positions))
    assert np.all(np.isfinite(model.traits))
    assert np.all(np.isfinite(model.swarm.table[:, :10]))
    assert math.isfinite(metrics["total_time"])


# ---- neighbour shielding (a Reading field, issue 10) -----------------------------------------
def _mission(reading, seed, steps=None):
    model = TargetTrackingModel(
        n_robots=20, shot_model="eq47", reading=reading, rng=seed, collect_every=0
    )
    model.run(steps)
    return model


def test_zero_shielding_is_the_unshielded_model_bit_for_bit():
    assert Reading().shielding == 0.0
    for seed in range(3):
        a = _mission(Reading(shielding=0.0), seed)
        b = _mission("calibrated", seed)
        assert a.shots == b.shots
        assert a.space.agent_positions.tobytes() == b.space.agent_positions.tobytes()
        assert a.traits.tobytes() == b.traits.tobytes()


def test_stronger_shielding_means_fewer_shots():
    """Shots in the first 60 steps of 20 missions (eq. 47): 0 > 1 > 4 (measured 458 / 48 /
    18 over 30 missions); the huddle protects robots more as the strength grows."""
    shots = [
        sum(len(_mission(Reading(shielding=s), seed, 60).shots) for seed in range(20))
        for s in (0.0, 1.0, 4.0)
    ]
    assert shots[0] > shots[1] > shots[2] > 0


def test_bad_reading_fields_name_themselves():
    with pytest.raises(ValueError, match="robot_sigma"):
        Reading(robot_sigma=0.0)
    with pytest.raises(ValueError, match="shot_form"):
        Reading(shot_form="laser")
    with pytest.raises(ValueError, match="shielding"):
        Reading(shielding=-1.0)
    with pytest.raises(ValueError, match="robot_sigma"):
        Reading(robot_sigma=1e-300)
    with pytest.raises(ValueError, match="speed"):
        Reading(speed=1e300)


# ---- the numbers of issue 4 --------------------------------------------------------------
#: The issue's brackets are 5-95% ranges of 10-run means. We average 100 runs (the issue
#: asks >= 100 for the ordinal facts), so that if our distribution is the prototype's the
#: mean falls inside a 10-run bracket almost surely (a 10-run mean would miss it one time
#: in ten by construction). Cohesion needs per-step collection and uses 10 runs.
RUNS = {("eq47", 0): 100, ("eq46", 0): 100, ("eq46", 1): 10}


@cache
def missions(n, shot, collect=0):
    return [
        TargetTrackingModel(n_robots=n, shot_model=shot, rng=s, collect_every=collect).run()
        for s in range(RUNS[shot, collect])
    ]


def mean(n, shot, key, collect=0):
    return float(np.nanmean([m[key] for m in missions(n, shot, collect)]))


@pytest.mark.parametrize(
    ("n", "best", "time"),
    [(10, (7.7, 15.8), (53, 97)), (20, (7.6, 15.1), (78, 119)), (50, (6.6, 11.7), (110, 148))],
)
def test_table7_eq47_within_the_prototypes_bands(n, best, time):
    """5-95% bands of 10-run means of the issue's prototype (calibrated reading)."""
    assert best[0] <= mean(n, "eq47", "best_location_error") <= best[1]
    assert 18.4 <= mean(n, "eq47", "mean_location_error") <= 26.5
    assert time[0] <= mean(n, "eq47", "total_time") <= time[1]


def test_table7_ordinal_facts():
    t = [mean(n, "eq47", "total_time") for n in (10, 20, 50)]
    assert t[0] < t[1] < t[2]
    assert mean(50, "eq47", "best_location_error") < mean(10, "eq47", "best_location_error")


@pytest.mark.parametrize(
    ("n", "band"), [(10, (0.44, 0.48)), (20, (0.54, 0.60)), (30, (0.57, 0.65))]
)
def test_table6_eq46_cooperation_within_the_prototypes_bands(n, band):
    assert band[0] <= mean(n, "eq46", "cooperation_mean") <= band[1]
    for trait in ("courage_mean", "fear_mean"):
        assert 0.15 <= mean(n, "eq46", trait) <= 0.30


def test_table6_ordinal_facts_and_huddling():
    coop = [mean(n, "eq46", "cooperation_mean") for n in (10, 20, 30)]
    assert coop[0] < coop[1] < coop[2]
    for n in (20, 30):
        c = mean(n, "eq46", "cooperation_mean")
        assert c > mean(n, "eq46", "courage_mean") and c > mean(n, "eq46", "fear_mean")
        last = np.nanmean(
            [np.nanmean([m["courage_left_1"], m["courage_left_2"]]) for m in missions(n, "eq46")]
        )
        assert last > mean(n, "eq46", "courage_left_10")
        # one tight cluster (issue: NN ~0.25; we measure ~0.3-0.4, see the report)
        assert mean(n, "eq46", "largest_cluster_fraction_mean", 1) > 0.95
        assert mean(n, "eq46", "nn_distance_mean", 1) < 0.5


def test_contiguous_position_copies_follow_the_space_and_outside_moves():
    """The O(N) sums read contiguous copies of the position columns (swarm.near): they must
    equal the Mesa space's array after every step, and a position set through Mesa between
    steps must be in them when the next step's sums are taken."""
    model = TargetTrackingModel(n_robots=30, shot_model="eq47", rng=3, collect_every=0)
    near = model.swarm.near
    for _ in range(12):
        model.step()
        np.testing.assert_array_equal(near[:2].T, model.space.agent_positions)
    waiting = model.robots[-1]  # still at the base: it does not move in the next step
    assert waiting.state.value == "waiting"
    waiting.position = np.array([5.0, -7.0])
    model.step()
    assert (near[0, waiting.index], near[1, waiting.index]) == (5.0, -7.0)


# ---- array-backed collection is the plain DataCollector's ----------------------------------
def _plain_collector():
    """Round 1's collector: one Mesa reporter per value, cohesion by networkx and scipy."""
    import mesa
    from scipy.spatial.distance import pdist, squareform

    from abm.swarm import proximity_graph

    def active_positions(m):
        return m.space.agent_positions[[r.state is RobotState.ACTIVE for r in m.robots]]

    def count(state):
        return lambda m: float(sum(r.state is state for r in m.robots))

    def mean_trait(k):
        def reporter(m):
            active = np.array([r.state is RobotState.ACTIVE for r in m.robots])
            return float(m.traits[active, k].mean()) if active.any() else math.nan

        return reporter

    def n_clusters(m):
        return float(len(list(nx.connected_components(proximity_graph(active_positions(m), 8)))))

    def largest(m):
        pos = active_positions(m)
        comps = list(nx.connected_components(proximity_graph(pos, 8)))
        return max(map(len, comps)) / len(pos) if len(pos) else math.nan

    def nn(m):
        pos = active_positions(m)
        if len(pos) < 2:
            return math.nan
        d = squareform(pdist(pos))
        np.fill_diagonal(d, np.inf)
        return float(d.min(axis=1).mean())

    def spread(m):
        pos = active_positions(m)
        if not len(pos):
            return math.nan
        return float(np.linalg.norm(pos - pos.mean(axis=0), axis=1).mean())

    import networkx as nx

    return mesa.DataCollector(
        model_reporters={
            "n_waiting": count(RobotState.WAITING),
            "n_active": count(RobotState.ACTIVE),
            "n_returning": count(RobotState.RETURNING),
            "n_home": lambda m: float(m._n_home),
            "mean_courage": mean_trait(0),
            "mean_fear": mean_trait(1),
            "mean_cooperation": mean_trait(2),
            "n_clusters": n_clusters,
            "largest_cluster_fraction": largest,
            "nn_distance": nn,
            "spread": spread,
        },
        agent_reporters={
            "courage": "courage",
            "fear": "fear",
            "cooperation": "cooperation",
            "state": "state_name",
            "x": "x",
            "y": "y",
            "utility": "last_utility",
            "action": "last_action",
        },
    )


@pytest.mark.parametrize(
    "kw",
    [dict(n_robots=8, shot_model="eq47"), dict(n_robots=12, max_seconds=40, collect_every=3)],
)
def test_array_collector_frames_equal_the_plain_datacollectors(kw):
    model = TargetTrackingModel(rng=5, **kw)
    plain = _plain_collector()
    plain.collect(model)
    own = model._collect

    def both():
        own()
        plain.collect(model)

    model._collect = both
    model.run()
    dc = model.datacollector
    ours, theirs = dc.get_model_vars_dataframe(), plain.get_model_vars_dataframe()
    assert list(ours.columns) == list(theirs.columns) and len(ours) == len(theirs) > 2
    pd.testing.assert_frame_equal(ours, theirs, rtol=1e-12)
    pd.testing.assert_frame_equal(
        dc.get_agent_vars_dataframe(), plain.get_agent_vars_dataframe(), rtol=1e-12
    )
    assert collection_times(dc) == collection_times(plain)
    assert agent_records(dc).keys() == agent_records(plain).keys()
    last = max(agent_records(plain))
    for mine, old in zip(agent_records(dc)[last], agent_records(plain)[last], strict=True):
        assert mine[:2] == old[:2] and mine[5] == old[5]  # time, id, state label
        np.testing.assert_allclose(
            [np.nan if v is None else v for v in mine[2:5] + mine[6:]],
            [np.nan if v is None else v for v in old[2:5] + old[6:]],
            rtol=1e-12,
        )
    assert dc.model_vars.keys() == plain.model_vars.keys()


def test_robots_are_mesa_space_agents_rows_in_order_with_the_frameworks_law():
    from abm.laws import RelativeRewardLaw, RewardNormalisedLaw

    m = TargetTrackingModel(n_robots=6, rng=2)
    assert m.space.active_agents == m.robots == list(m.agents)
    for i, r in enumerate(m.robots):
        assert r.index == i
        assert np.shares_memory(r.traits, m.swarm.traits)
        assert (r.courage, r.fear, r.cooperation) == tuple(m.swarm.traits[i])
    assert isinstance(m.law, RelativeRewardLaw)
    lit = TargetTrackingModel(n_robots=3, reading="literal", rng=2)
    assert isinstance(lit.law, RewardNormalisedLaw) and lit.law.clip is None


# ---- the compiled mission loop (run()) against stepping ---------------------------------------
def _stepped(**kw) -> TargetTrackingModel:
    """A mission stepped through Mesa's own event loop (its step wrapper, every event)."""
    model = TargetTrackingModel(**kw)
    while model.running:
        mesa_step(model)
    return model


def _assert_same_run(a: TargetTrackingModel, b: TargetTrackingModel) -> None:
    """Every observable of two models equal to the last bit."""
    ma, mb = a.mission_metrics(), b.mission_metrics()
    assert ma.keys() == mb.keys()
    for key in ma:
        assert ma[key] == mb[key] or (np.isnan(ma[key]) and np.isnan(mb[key])), key
    assert a.shots == b.shots
    assert a.courage_by_robots_left == b.courage_by_robots_left
    for get in ("get_model_vars_dataframe", "get_agent_vars_dataframe"):
        fa, fb = getattr(a.datacollector, get)(), getattr(b.datacollector, get)()
        pd.testing.assert_frame_equal(fa, fb, check_exact=True)
    assert (a.steps, a.time, a.running, a.total_time) == (b.steps, b.time, b.running, b.total_time)
    assert a.rng.bit_generator.state == b.rng.bit_generator.state
    for ra, rb in zip(a.robots, b.robots, strict=True):
        for name in ("launch_step", "home_step", "shot_step", "capped", "estimate", "state"):
            assert getattr(ra, name) == getattr(rb, name), name
        np.testing.assert_array_equal(ra.traits, rb.traits)
        np.testing.assert_array_equal(ra.position, rb.position)


@pytest.mark.parametrize("reading", ["calibrated", "literal"])
@pytest.mark.parametrize("shot_model", ["eq46", "eq47"])
@pytest.mark.parametrize(
    "kw",
    [
        {},
        {"n_courageous": 3, "collect_every": 7},
        {"max_seconds": 40, "collect_every": 0},  # the cap ends it with robots out
        {"n_robots": 6, "max_seconds": 4},  # the cap before every robot left
        {"reading": {"preset": "literal", "shielding": 0.3, "return_path": "straight"}},
    ],
)
def test_compiled_mission_equals_stepping_draw_for_draw(reading, shot_model, kw):
    kw = {"n_robots": 12, "shot_model": shot_model, "reading": reading, **kw}
    for seed in range(2):
        model = TargetTrackingModel(**kw, rng=seed)
        assert model._compiled_run_applies()
        model.run()
        _assert_same_run(model, _stepped(**kw, rng=seed))


@pytest.mark.parametrize("reading", ["calibrated", "literal"])
@pytest.mark.parametrize(
    "kw",
    [
        {"shot_model": "eq47"},
        {"shot_model": "eq46", "n_courageous": 3, "collect_every": 7},
        {"shot_model": "eq47", "max_seconds": 40, "collect_every": 0},
        {"shot_model": "eq47", "n_robots": 6, "max_seconds": 4},
    ],
)
def test_model_step_equals_mesas_event_loop_step_for_step(reading, kw):
    kw = {"n_robots": 12, "reading": reading, **kw}
    for seed in range(2):
        model, mesa_model = TargetTrackingModel(**kw, rng=seed), TargetTrackingModel(**kw, rng=seed)
        while mesa_model.running:
            model.step()
            mesa_step(mesa_model)
            assert model._direct_from is not None or not model.running
            assert (model.steps, model.time) == (mesa_model.steps, mesa_model.time)
            np.testing.assert_array_equal(model.swarm.table, mesa_model.swarm.table)
            assert len(model.datacollector.get_model_vars_dataframe()) == len(
                mesa_model.datacollector.get_model_vars_dataframe()
            )
        assert not model.running and model._direct_from is None
        _assert_same_run(model, mesa_model)
        model.step()  # past the end: Mesa's own step, its clock resumed
        mesa_step(mesa_model)
        assert (model.steps, model.time) == (mesa_model.steps, mesa_model.time)


def test_scheduling_or_run_for_after_direct_from_resumes_mesas_events():
    kw = {"n_robots": 8, "shot_model": "eq47", "rng": 4}
    fired = []
    model = TargetTrackingModel(**kw)
    for _ in range(3):
        model.step()
    assert model._direct_from is not None and steps_paused(model)

    def note() -> None:  # Mesa holds event callbacks weakly: keep it referenced
        fired.append(model.steps)

    model.schedule_event(note, at=10)  # Mesa's events back before the event is added
    assert model._direct_from is None
    assert next_step_time(model) == model.time + 1
    model.run_for(4)
    assert model.steps == 7
    while model.running:
        model.step()  # Mesa's step: an event of the user's is pending or ran
    assert fired == [10]
    _assert_same_run(model, _stepped(**kw))


@pytest.mark.parametrize("before", [0, 1, 5, 30])
def test_compiled_run_resumes_after_steps_and_steps_resume_after_it(before):
    kw = {"n_robots": 10, "shot_model": "eq47", "reading": "literal", "rng": before}
    model = TargetTrackingModel(**kw)
    for _ in range(before):
        model.step()
    model.run(max_steps=before + 20)
    assert model.steps == before + 20 and model.time == before + 20
    expected = _stepped(**{k: v for k, v in kw.items() if k != "rng"}, rng=before)
    # run() leaves Mesa's clock paused: the next step() goes on directly, as run() would
    assert model._direct_from is not None and steps_paused(model)
    twin = TargetTrackingModel(**kw)
    for _ in range(before):
        twin.step()
    twin.run(max_steps=before + 20)
    twin._resume_mesa()  # (what anything using Mesa's event list does first)
    assert twin._direct_from is None
    assert next_step_time(twin) == twin.time + 1
    assert twin._cap_event is not None and twin._cap_event.time == twin.max_seconds
    pending = twin._launch_event is not None
    assert pending == (twin._next_launch < twin._n_launch_events)
    while model.running:
        model.step()
    while twin.running:
        mesa_step(twin)  # Mesa's own loop from there
    _assert_same_run(model, expected)
    _assert_same_run(twin, expected)


def test_a_scheduled_event_or_a_subclass_step_runs_step_by_step():
    seen = []

    class Watched(TargetTrackingModel):
        def step(self):
            seen.append(self.steps)
            super().step()

    model = Watched(n_robots=8, shot_model="eq47", rng=3)
    assert not model._compiled_run_applies()
    model.run()
    assert seen == list(range(1, model.steps + 1))

    fired = []
    model = TargetTrackingModel(n_robots=8, shot_model="eq47", rng=3)

    def note() -> None:  # Mesa holds event callbacks weakly: keep it referenced
        fired.append(model.steps)

    model.schedule_event(note, at=12)
    assert not model._compiled_run_applies()
    model.run()
    assert fired == [12]
    _assert_same_run(model, _stepped(n_robots=8, shot_model="eq47", rng=3))


def test_the_compiled_run_applies_only_to_the_models_own_methods_and_collector():
    kw = {"n_robots": 6, "shot_model": "eq47", "rng": 1}

    class Plain(TargetTrackingModel):  # overrides none of the methods run_mission stands for
        pass

    class OwnCollect(TargetTrackingModel):
        def _collect(self):
            super()._collect()

    class SlowRobot(Robot):
        def launch(self):
            super().launch()

    assert TargetTrackingModel(**kw)._compiled_run_applies()
    assert Plain(**kw)._compiled_run_applies()
    assert not OwnCollect(**kw)._compiled_run_applies()
    model = TargetTrackingModel(**kw)
    model.end_mission = lambda: None  # replaced on the model
    assert not model._compiled_run_applies()
    model = TargetTrackingModel(**kw)
    model.robots[3].shot_down = lambda: None  # replaced on one robot
    assert not model._compiled_run_applies()
    model = TargetTrackingModel(**kw)
    model.robots[2].__class__ = SlowRobot  # one robot of a subclass with its own launch
    assert not model._compiled_run_applies()
    model = TargetTrackingModel(**kw)
    model.datacollector = mesa.DataCollector(model_reporters={"n": lambda m: m.steps})
    assert not model._compiled_run_applies()


def test_the_launch_chain_and_cap_enter_mesas_event_list_when_it_is_used():
    """A model owes Mesa's event list its launch chain and step cap until Mesa's loop runs
    or anything else is scheduled; they then come first, as when they were scheduled at
    construction: an event of the user's at the cap's time runs after the cap."""
    kw = {"n_robots": 6, "shot_model": "eq47", "max_seconds": 4, "rng": 2}
    model = TargetTrackingModel(**kw)
    assert count_events(model) == 1  # Mesa's own first step
    seen = []

    def note() -> None:  # Mesa holds event callbacks weakly: keep it referenced
        seen.append((model.steps, model.running, model.total_time))

    model.schedule_event(note, at=4, priority=Priority.LOW)
    assert model._launch_event.time == 0 and model._cap_event.time == 4
    assert count_events(model) == 4
    model.run()
    assert seen == [(4, False, 4)]  # the cap ran first
    _assert_same_run(model, _stepped(**{k: v for k, v in kw.items() if k != "rng"}, rng=2))


def test_mesas_deprecated_abm_simulator_still_runs_a_fresh_mission():
    from mesa.experimental.devs import ABMSimulator

    kw = {"n_robots": 8, "shot_model": "eq47", "rng": 6}
    model = TargetTrackingModel(**kw)
    with pytest.warns(FutureWarning):
        simulator = ABMSimulator()
    simulator.setup(model)
    simulator.run_until(400)  # Mesa's _advance_time, without model.step()
    assert not model.running and model.time == 400  # (Mesa's loop steps on past the end)
    expected = _stepped(**kw)
    assert model.metrics() == expected.metrics() and model.shots == expected.shots
