"""Scenario 2, robots leaving a room (sec. 4.4, Algorithm 3): geometry, rules, the paper's
numbers against ours, determinism and parameter checks."""

from __future__ import annotations

import hashlib
import subprocess
import sys
from functools import cache
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from abm.cli import main as abm_main
from models.leaving_room import BEST_TOTAL_TIME, LeavingRoomModel, fastest_evacuation
from models.leaving_room.agents import WAIT, WALK, walk_probability
from models.leaving_room.model import DIAMETER, DOOR, PAPER_START

ROOT = Path(__file__).resolve().parents[2]
SEEDS = range(20)
#: The paper's claimed end state: one side robot always walks, the other always waits,
#: the middle one 50/50 (both assignments of the side robots).
PATTERNS = {
    "1 walks, 3 waits": [[1.0, 0.0], [0.5, 0.5], [0.0, 1.0]],
    "1 waits, 3 walks": [[0.0, 1.0], [0.5, 0.5], [1.0, 0.0]],
}


@cache
def runs(**params) -> pd.DataFrame:
    """Per-seed metrics of 20 seeds x 100 games, one row per seed."""
    return pd.DataFrame([LeavingRoomModel(rng=s, **params).run() for s in SEEDS])


def frozen(traits):
    return tuple(tuple(r) for r in traits)


# --- geometry and the best time ---------------------------------------------------------
def test_every_robot_starts_6_units_from_the_door_without_overlap():
    assert np.allclose(np.hypot(*(PAPER_START - DOOR).T), 6.0)
    m = LeavingRoomModel(rng=0)
    pos = m.space.agent_positions
    assert np.allclose(pos, PAPER_START)
    for i, j in ((0, 1), (0, 2), (1, 2)):
        assert np.hypot(*(pos[i] - pos[j])) >= DIAMETER


def test_best_total_time_is_8_seconds_by_exhaustive_search():
    seconds, plan = fastest_evacuation()
    assert seconds == BEST_TOTAL_TIME == 8
    # Replaying the plan in a fresh model empties the room in exactly 8 seconds.
    m = LeavingRoomModel(n_games=1, learn=False, rng=0)
    for actions in plan:
        m.play_second(actions)
    assert m.n_in_room == 0 and m.second == 8


def test_walking_throughout_gives_the_best_time_robot_2_blocked_at_the_door():
    m = LeavingRoomModel(n_games=1, learn=False, rng=0)
    while m.n_in_room:
        m.play_second([WALK, WALK, WALK])
    assert [r.exit_time for r in m.robots] == [6, 8, 6]
    assert "".join("W" if a == WALK else "-" for a in m.robots[1].actions) == "WWWWWWWW"


def test_printed_start_3_6_would_make_the_best_time_6_seconds():
    printed = [PAPER_START[0].tolist(), [3.0, 6.0], PAPER_START[2].tolist()]
    seconds, _ = fastest_evacuation(start_positions=printed)
    assert seconds == 6 != BEST_TOTAL_TIME


# --- the rules of Algorithm 3 -----------------------------------------------------------
def test_walk_probability_is_eq_32():
    g = np.array([0.3, 0.7])
    assert walk_probability(g) == pytest.approx(np.exp(0.3) / (np.exp(0.3) + np.exp(0.7)))
    assert walk_probability(np.array([1.0, 0.0])) == pytest.approx(np.e / (np.e + 1))


def test_one_second_of_lines_11_to_15_with_known_actions():
    m = LeavingRoomModel(rng=0)
    m.play_second([WAIT, WALK, WALK])
    eta = 0.01
    # robot 1 waits against two walkers: wait += eta * (Y + Y), Y = -1 (M1)
    r1 = np.array([0.5, 0.5 - 2 * eta])
    # robot 2 walks against a waiter (X = 3, M2) and a walker (-1)
    r2 = np.array([0.5 + eta * (3 - 1), 0.5])
    # robot 3 walks against a waiter (X = 1, M1) and a walker (-1): no change
    r3 = np.array([0.5, 0.5])
    expected = np.array([r / r.sum() for r in (r1, r2, r3)])
    assert np.allclose(m.traits, expected, atol=1e-15)


def test_a_robot_alone_walks_and_does_not_learn():
    m = LeavingRoomModel(n_games=1, rng=0, start_positions=[[3, 7], [7, 1], [0, 1]])
    # Robot 1 is one unit from the door: it leaves in the first second.
    m.play_second([WALK, WAIT, WAIT])
    assert not m.robots[0].in_room
    m.play_second([WALK, WALK, WALK])
    before = m.traits.copy()
    m.robots[1].in_room = False  # leave robot 3 alone in the room
    m.play_second([WAIT, WAIT, WAIT])
    assert m.robots[2].last_action == WALK
    assert np.array_equal(m.traits, before)


def test_walk_trait_at_one_never_moves():
    traits = [[1.0, 0.0], [0.5, 0.5], [0.5, 0.5]]
    m = LeavingRoomModel(rng=3, initial_traits=traits)
    m.run()
    assert (m.games["walk_trait_1"] == 1.0).all()


def test_colliding_rule_ignores_robots_far_apart():
    m = LeavingRoomModel(rng=0, conflict="colliding")
    m.play_second([WAIT, WALK, WALK])  # robots are >= 4.5 units apart at the start
    assert np.array_equal(m.traits, np.full((3, 2), 0.5))
    near = LeavingRoomModel(rng=0, conflict="colliding", start_positions=[[3, 5], [3, 3.5], [7, 1]])
    # Robots 1 and 2 on one line, 1.5 apart: 2's walk would bump into 1, so 1 learns from
    # 2 only (walk-walk, -1); 1 then moves on, and 2 no longer collides with anyone.
    near.play_second([WALK, WALK, WAIT])
    assert near.traits[0, WALK] == pytest.approx(0.49 / 0.99)
    assert np.array_equal(near.traits[1:], np.full((2, 2), 0.5))


def test_games_table_and_run_bookkeeping():
    m = LeavingRoomModel(n_games=7, rng=5)
    m.run()
    g = m.games
    assert not m.running and len(g) == 7 and list(g["game"]) == list(range(1, 8))
    assert (g["outcome"] == "evacuated").all()
    exits = g[["exit_time_1", "exit_time_2", "exit_time_3"]].to_numpy()
    assert np.array_equal(g["total_time"].to_numpy(), exits.max(axis=1))
    assert m.steps == g["seconds"].sum()
    for n in (1, 2, 3):  # one action per second spent in the room (line 17)
        assert (g[f"actions_{n}"].str.len() == g[f"exit_time_{n}"]).all()
        assert (g[f"actions_{n}"].str.count("W") >= 6).all()
    last = g.iloc[-1]
    assert last["walk_trait_1"] == m.metrics()["final_walk_trait_1"]
    table = m.datacollector.get_table_dataframe("games")
    pd.testing.assert_frame_equal(table[list(g.columns)], g, check_dtype=False)
    steps = m.datacollector.get_model_vars_dataframe()
    assert len(steps) == m.steps + 1


def test_a_game_that_hits_the_cap_ends_with_outcome_capped():
    m = LeavingRoomModel(n_games=4, max_seconds=3, rng=0)
    out = m.run()
    assert not m.running and m.steps == 12
    assert (m.games["outcome"] == "capped").all() and m.games["total_time"].isna().all()
    assert out["n_capped"] == 4 and out["n_evacuated"] == 0 and np.isnan(out["mean_total_time"])


def test_two_robots_at_the_door_can_block_each_other_for_good():
    # 0.9 and 0.7 from the door, 1.14 apart: each step onto the door would overlap the other.
    starts = [[3.0, 7.1], [3.7, 8.0], [6.0, 1.0]]
    m = LeavingRoomModel(n_games=2, max_seconds=40, start_positions=starts, rng=0)
    out = m.run()
    assert out["n_capped"] == 2 and m.steps == 80
    assert m.games[["exit_time_1", "exit_time_2"]].isna().all().all()


# --- the paper's numbers (bands from the issue; 20 seeds x 100 games) -------------------
def test_carried_traits_bands_literal_reading():
    df = runs()
    assert df["mean_total_time"].between(9.9, 10.8).all(), df["mean_total_time"].describe()
    assert 10.15 <= df["mean_total_time"].mean() <= 10.45
    assert df["std_total_time"].between(1.3, 1.9).all(), df["std_total_time"].describe()
    assert 6 <= df["n_best_games"].mean() <= 12
    assert (df["n_best_games"] < 24).all()  # the paper's 24 is never reached
    assert df["min_total_time"].min() == BEST_TOTAL_TIME
    finals = df[["final_walk_trait_1", "final_walk_trait_2", "final_walk_trait_3"]]
    assert (finals > 0.99).all().all()


def test_reset_traits_each_game_is_slower():
    df = runs(carry_traits=False)
    assert 13.3 <= df["mean_total_time"].mean() <= 14.4


def test_the_papers_claimed_pattern_cannot_give_its_times():
    means = {}
    for name, traits in PATTERNS.items():
        df = runs(learn=False, initial_traits=frozen(traits))
        means[name] = df["mean_total_time"].mean()
        assert (df["mean_total_time"] > 13.5).all()  # paper: 10.04
        finals = df[[f"final_walk_trait_{i}" for i in (1, 2, 3)]].iloc[0].to_numpy()
        assert np.array_equal(finals, np.array(traits)[:, WALK])  # traits stayed fixed
    assert 15.0 <= np.mean(list(means.values())) <= 18.0, means
    assert all(m > 14.0 for m in means.values()), means


# --- determinism --------------------------------------------------------------------------
def _fingerprint(m: LeavingRoomModel) -> str:
    frames = [m.games, m.datacollector.get_model_vars_dataframe()]
    text = "".join(f.to_csv(float_format="%.17g") for f in frames)
    return hashlib.sha256(text.encode()).hexdigest()


def test_same_seed_same_data_different_seed_different():
    def run(seed):
        m = LeavingRoomModel(n_games=20, rng=seed)
        m.run()
        return m

    a, b, c = run(11), run(11), run(12)
    pd.testing.assert_frame_equal(a.games, b.games)
    pd.testing.assert_frame_equal(
        a.datacollector.get_agent_vars_dataframe(), b.datacollector.get_agent_vars_dataframe()
    )
    assert _fingerprint(a) == _fingerprint(b) != _fingerprint(c)


def test_same_seed_same_data_in_a_fresh_process():
    code = (
        "import hashlib;from models.leaving_room import LeavingRoomModel;"
        "m=LeavingRoomModel(n_games=20,rng=11);m.run();"
        "t=''.join(f.to_csv(float_format='%.17g') for f in "
        "[m.games,m.datacollector.get_model_vars_dataframe()]);"
        "print(hashlib.sha256(t.encode()).hexdigest())"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    )
    m = LeavingRoomModel(n_games=20, rng=11)
    m.run()
    assert out.stdout.strip() == _fingerprint(m)


# --- parameters -----------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("params", "name"),
    [
        ({"eta": -0.01}, "eta"),
        ({"eta": 1.0}, "eta"),
        ({"eta": "fast"}, "eta"),
        ({"n_games": 0}, "n_games"),
        ({"n_games": 2.5}, "n_games"),
        ({"payoff_x": (1, 0, 1)}, "payoff_x"),
        ({"payoff_x": (1, 3)}, "payoff_x"),
        ({"payoff_y": (-1, 1, -1)}, "payoff_y"),
        ({"payoff_y": (-1, 0, -1)}, "payoff_y"),
        ({"initial_traits": [[1, 0], [0, 1]]}, "initial_traits"),
        ({"initial_traits": [[1, -1], [0, 1], [1, 1]]}, "initial_traits"),
        ({"initial_traits": [[0, 0], [0, 1], [1, 1]]}, "initial_traits"),
        ({"conflict": "some"}, "conflict"),
        ({"carry_traits": "yes"}, "carry_traits"),
        ({"learn": 1}, "learn"),
        ({"max_seconds": 0}, "max_seconds"),
        ({"start_positions": [[3, 2], [3, 2.5], [1, 1]]}, "start_positions"),
        ({"start_positions": [[3, 8], [3, 2], [1, 1]]}, "start_positions"),
    ],
)
def test_bad_parameters_raise_value_error_naming_them(params, name):
    with pytest.raises(ValueError, match=name):
        LeavingRoomModel(**params)


def test_command_line_runs_the_scenario(capsys):
    assert abm_main(["run", "leaving-room", "--seed", "1", "--param", "n_games=3"]) == 0
    assert "mean_total_time" in capsys.readouterr().out
    assert abm_main(["run", "leaving-room", "--param", "eta=2"]) == 2
    assert "eta" in capsys.readouterr().err


# --- geometry under random settings ----------------------------------------------------------
def _no_overlap(m: LeavingRoomModel) -> bool:
    pos = np.array([r.position for r in m.robots if r.in_room])
    if len(pos) < 2:
        return True
    d = np.hypot(*(pos[:, None, :] - pos[None, :, :]).transpose(2, 0, 1))
    return bool((d[np.triu_indices(len(pos), 1)] >= DIAMETER - 1e-6).all())


traits_rows = st.lists(st.floats(0.0, 1.0).map(lambda w: [w, 1.0 - w]), min_size=3, max_size=3)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**32 - 1),
    traits=traits_rows,
    eta=st.floats(0.0, 0.99),
    x=st.lists(st.floats(0.1, 5.0), min_size=3, max_size=3),
    y=st.lists(st.floats(-5.0, -0.1), min_size=3, max_size=3),
    conflict=st.sampled_from(["all", "colliding"]),
    carry=st.booleans(),
)
def test_paper_room_never_overlaps_and_every_game_evacuates(
    seed, traits, eta, x, y, conflict, carry
):
    m = LeavingRoomModel(
        n_games=3,
        eta=eta,
        payoff_x=x,
        payoff_y=y,
        initial_traits=traits,
        conflict=conflict,
        carry_traits=carry,
        rng=seed,
    )
    while m.running:
        m.step()
        assert _no_overlap(m)
    g = m.games
    assert len(g) == 3 and (g["outcome"] == "evacuated").all()
    assert (g["total_time"] >= BEST_TOTAL_TIME).all()
    assert np.allclose(m.traits.sum(axis=1), 1.0) and (m.traits >= 0).all()


point = st.tuples(st.floats(0.5, 7.5), st.floats(0.5, 7.0))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), starts=st.lists(point, min_size=3, max_size=3))
def test_any_start_never_overlaps_and_each_game_ends_evacuated_or_capped(seed, starts):
    arr = np.array(starts)
    d = [np.hypot(*(arr[i] - arr[j])) for i, j in ((0, 1), (0, 2), (1, 2))]
    if min(d) < DIAMETER:
        return  # overlapping starts are rejected (see the parameter test)
    m = LeavingRoomModel(n_games=2, max_seconds=60, start_positions=starts, rng=seed)
    while m.running:
        m.step()
        assert _no_overlap(m)
    g = m.games
    assert len(g) == 2 and g["outcome"].isin(["evacuated", "capped"]).all()
    done = g["outcome"] == "evacuated"
    assert (g.loc[done, "total_time"] <= 60).all() and g.loc[~done, "total_time"].isna().all()
    assert (g.loc[~done, "seconds"] == 60).all()


# -- issue 11: framework laws, rules and reporters change no number ------------------------
DATA = Path(__file__).parent / "data"


def test_same_seed_gives_the_round1_frames():
    """Frames recorded with the round-1 code (hand-written update and choice), seed 7."""
    m = LeavingRoomModel(n_games=8, rng=7)
    m.run()
    old_model = pd.read_csv(DATA / "leaving_room_seed7_8games_model.csv", index_col=0)
    # round 1's model reporter "in_room" was overwritten by the agent one in batch_run
    old_model = old_model.rename(columns={"in_room": "n_in_room"})
    new_model = m.datacollector.get_model_vars_dataframe()
    pd.testing.assert_frame_equal(new_model[old_model.columns], old_model, check_exact=True)
    old_agents = pd.read_csv(DATA / "leaving_room_seed7_8games_agents.csv", index_col=[0, 1])
    new_agents = m.datacollector.get_agent_vars_dataframe()
    old_agents = old_agents.rename(columns={"walk_trait": "walk"})
    pd.testing.assert_frame_equal(
        new_agents[old_agents.columns], old_agents, check_exact=True, check_index_type=False
    )
    old_games = pd.read_csv(DATA / "leaving_room_seed7_8games_games.csv", index_col=0)
    old_games["actions_1"] = old_games["actions_1"].astype(str)
    games = m.games.astype({f"actions_{i}": str for i in (1, 2, 3)})
    pd.testing.assert_frame_equal(games, old_games.astype(games.dtypes), check_exact=True)


def test_standard_trait_reporters_and_attributes():
    m = LeavingRoomModel(n_games=2, rng=3)
    m.run()
    frame = m.datacollector.get_model_vars_dataframe()
    walk = np.array([[r.walk for r in m.robots]])
    assert frame["mean_walk"].iloc[-1] == pytest.approx(walk.mean())
    assert frame["std_walk"].iloc[-1] == pytest.approx(walk.std())
    np.testing.assert_allclose(frame["mean_walk"] + frame["mean_wait"], 1.0)
    agents = m.datacollector.get_agent_vars_dataframe()
    assert {"walk", "wait"} <= set(agents.columns)
    robot = m.robots[0]
    assert robot.walk == m.traits[0, WALK] and robot.wait == m.traits[0, WAIT]
