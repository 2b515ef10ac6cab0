"""Scenario 2 compiled (models/leaving_room/kernel.py): every reading gives the frames,
games, tables and metrics of the plain Python model it replaced, to the last bit."""

from __future__ import annotations

import math

import mesa
import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from leaving_room_reference import ReferenceRoomModel

from models.leaving_room import LeavingRoomModel
from models.leaving_room import kernel as K
from models.leaving_room.agents import CHOICE, WAIT, WALK

READINGS = [
    {"conflict": c, "moves": m, "carry_traits": carry}
    for c in ("all", "colliding", "pairs")
    for m in ("sequential", "simultaneous")
    for carry in (True, False)
]
OTHER = [
    {"learn": False, "initial_traits": [[1.0, 0.0], [0.5, 0.5], [0.0, 1.0]]},
    {"initial_traits": [[0.9, 0.1], [0.3, 0.7], [0.5, 0.5]], "eta": 0.3},
    {"payoff_x": (2.0, 0.5, 4.0), "payoff_y": (-0.5, -3.0, -1.0), "eta": 0.2},
    {"max_seconds": 9, "conflict": "colliding"},  # capped games: NaN exit times
    {"start_positions": [[3.0, 7.1], [3.7, 8.0], [6.0, 1.0]], "max_seconds": 30},  # blocked
    {"start_positions": [[2.4, 6.0], [3.6, 6.0], [7.0, 1.0]], "moves": "simultaneous"},
]


def same_metrics(a: dict, b: dict) -> bool:
    assert a.keys() == b.keys()
    return all(
        (math.isnan(x) and math.isnan(y)) if isinstance(x, float) and math.isnan(x) else x == y
        for x, y in ((a[k], b[k]) for k in a)
    )


def assert_same_run(ref: ReferenceRoomModel, new: LeavingRoomModel) -> None:
    pd.testing.assert_frame_equal(new.games, ref.games, check_exact=True)
    dr, dn = ref.datacollector, new.datacollector
    pd.testing.assert_frame_equal(
        dn.get_model_vars_dataframe(), dr.get_model_vars_dataframe(), check_exact=True
    )
    pd.testing.assert_frame_equal(
        dn.get_agent_vars_dataframe(), dr.get_agent_vars_dataframe(), check_exact=True
    )
    pd.testing.assert_frame_equal(
        dn.get_table_dataframe("games"), dr.get_table_dataframe("games"), check_exact=True
    )
    assert same_metrics(new.metrics(), ref.metrics())
    assert (new.steps, new.time, new.running) == (ref.steps, ref.time, ref.running)
    assert np.array_equal(new.traits, ref.traits)
    assert np.array_equal(new.space.agent_positions, ref.space.agent_positions)


@pytest.mark.parametrize("params", READINGS, ids=lambda p: "-".join(map(str, p.values())))
def test_every_reading_gives_the_reference_frames(params):
    for seed in (0, 1, 2):
        ref = ReferenceRoomModel(n_games=15, rng=seed, **params)
        ref.run()
        new = LeavingRoomModel(n_games=15, rng=seed, **params)
        new.run()
        assert_same_run(ref, new)


@pytest.mark.parametrize("params", OTHER, ids=range(len(OTHER)))
def test_fixed_traits_payoffs_caps_and_starts_give_the_reference_frames(params):
    for seed in (3, 4):
        ref = ReferenceRoomModel(n_games=6, rng=seed, **params)
        ref.run()
        new = LeavingRoomModel(n_games=6, rng=seed, **params)
        new.run()
        assert_same_run(ref, new)


def test_100_game_runs_of_the_report_readings_give_the_reference_metrics():
    readings = ({}, {"carry_traits": False}, {"conflict": "pairs", "carry_traits": False})
    for seed, params in enumerate(readings, start=5):
        ref = ReferenceRoomModel(rng=seed, **params)
        new = LeavingRoomModel(rng=seed, **params)
        assert same_metrics(new.run(), ref.run())
        pd.testing.assert_frame_equal(new.games, ref.games, check_exact=True)


point = st.tuples(st.floats(0.5, 7.5), st.floats(0.5, 7.0))


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**32 - 1),
    starts=st.lists(point, min_size=3, max_size=3),
    traits=st.lists(st.floats(0.0, 1.0).map(lambda w: [w, 1.0 - w]), min_size=3, max_size=3),
    eta=st.floats(0.0, 0.99),
    x=st.lists(st.floats(0.1, 5.0), min_size=3, max_size=3),
    y=st.lists(st.floats(-5.0, -0.1), min_size=3, max_size=3),
    conflict=st.sampled_from(["all", "colliding", "pairs"]),
    moves=st.sampled_from(["sequential", "simultaneous"]),
    carry=st.booleans(),
)
def test_any_parameters_and_starts_give_the_reference_frames(
    seed, starts, traits, eta, x, y, conflict, moves, carry
):
    arr = np.array(starts)
    if min(np.hypot(*(arr[i] - arr[j])) for i, j in ((0, 1), (0, 2), (1, 2))) < 1.0:
        return  # overlapping starts are refused (test_leaving_room.py)
    params = dict(
        n_games=3, max_seconds=40, start_positions=starts, initial_traits=traits, eta=eta,
        payoff_x=x, payoff_y=y, conflict=conflict, moves=moves, carry_traits=carry, rng=seed,
    )  # fmt: skip
    ref = ReferenceRoomModel(**params)
    ref.run()
    new = LeavingRoomModel(**params)
    new.run()
    assert_same_run(ref, new)


def test_step_by_step_in_pieces_and_whole_runs_agree():
    ref = ReferenceRoomModel(n_games=5, rng=9)
    ref.run()
    stepped = LeavingRoomModel(n_games=5, rng=9)
    while stepped.running:
        stepped.step()
    assert_same_run(ref, stepped)
    pieces = LeavingRoomModel(n_games=5, rng=9)
    pieces.step()
    pieces.run(max_steps=13)  # stops mid-game
    assert pieces.steps == 13 and pieces.time == 13.0 and pieces.running
    pieces.step()
    pieces.run()
    assert_same_run(ref, pieces)
    rows = len(pieces.datacollector.get_model_vars_dataframe())
    traits = pieces.traits.copy()
    pieces.step()  # the run is over: nothing is played or collected
    assert len(pieces.games) == 5 and pieces.second == ref.second
    assert len(pieces.datacollector.get_model_vars_dataframe()) == rows
    assert np.array_equal(pieces.traits, traits)


class Watched(LeavingRoomModel):
    """A model with an event of its own at second 7: run() must then use the event loop."""

    def __init__(self, **kw):
        super().__init__(**kw)
        self.seen: list[tuple[float, int]] = []
        self.schedule_event(self.look, at=7)

    def look(self) -> None:
        self.seen.append((self.time, self.n_in_room))


def test_run_with_a_scheduled_event_goes_through_the_event_loop():
    ref = ReferenceRoomModel(n_games=3, rng=2)
    ref.run()
    m = Watched(n_games=3, rng=2)
    m.run()
    assert [t for t, _ in m.seen] == [7.0]
    assert_same_run(ref, m)


def test_a_draw_next_to_the_probability_is_decided_by_numpys_value():
    # libm's tanh and numpy's differ in the last bit for some arguments: a uniform draw
    # equal to numpy's P(Walk) must give Wait (u < p fails), whichever tanh is used.
    rng = np.random.default_rng(0)
    walks = rng.uniform(0, 1, 20_000)
    waits = 1.0 - walks
    p_numpy = CHOICE.probability(walks, waits)
    p_libm = 0.5 * (
        1.0 + np.array([math.tanh(0.5 * (w - q)) for w, q in zip(walks, waits, strict=True)])
    )
    differ = np.flatnonzero(p_numpy != p_libm)
    assert differ.size > 100  # the two tanh really differ here
    for k in differ[:50]:
        u = float(p_numpy[k])
        expected = WALK if u < p_numpy[k] else WAIT  # Wait
        assert K.choose_action(u, walks[k], waits[k], CHOICE.scale) == expected == WAIT
        below = np.nextafter(u, 0.0)
        assert K.choose_action(below, walks[k], waits[k], CHOICE.scale) == WALK


def test_kernel_draws_the_models_numpy_stream():
    # One uniform per robot in the room per second, from model.rng: the generator ends in
    # the state the reference's draws leave it in.
    ref = ReferenceRoomModel(n_games=4, rng=21)
    ref.run()
    new = LeavingRoomModel(n_games=4, rng=21)
    new.run()
    assert ref.rng.random() == new.rng.random()


@pytest.mark.parametrize("period", [-1, 1])
def test_batch_run_gives_the_reference_rows(period):
    params = {"n_games": 3, "conflict": ["all", "pairs"]}
    kw = dict(number_processes=1, data_collection_period=period, display_progress=False)
    ref = mesa.batch_run(ReferenceRoomModel, params, rng=[1, 2], max_steps=1000, **kw)
    new = mesa.batch_run(LeavingRoomModel, params, rng=[1, 2], max_steps=1000, **kw)
    if period == -1:
        assert len(new) == 12  # 2 readings x 2 seeds x 3 robots, at the last step
    else:
        assert len(new) > 12 * 24  # every step of 3 games of at least 8 s, and step 0
    pd.testing.assert_frame_equal(pd.DataFrame(new), pd.DataFrame(ref), check_exact=True)


def test_robots_read_and_write_their_row_of_the_room():
    m = LeavingRoomModel(n_games=1, learn=False, rng=0)
    r2 = m.robots[1]
    assert r2.index == 1 and r2.in_room and r2.exit_time is None and r2.last_action is None
    m.play_second([WALK, WAIT, WALK])
    assert r2.actions == [WAIT] and r2.last_action == WAIT and r2.action_name == "wait"
    for i, robot in enumerate(m.robots):  # each robot views its own rows, in the order 1, 2, 3
        assert robot.number == i + 1 and list(m.swarm)[i] is robot
        assert np.shares_memory(robot.position, m.room.positions[i])
        assert np.shares_memory(robot.traits, m.traits[i]) and m.traits is m.room.traits
    r2.in_room = False
    assert m.room.ints[1, K.I_IN_ROOM] == 0 and m.n_in_room == 2
    r2.position = np.array([1.0, 1.0])
    assert np.array_equal(m.room.positions[1], [1.0, 1.0])
