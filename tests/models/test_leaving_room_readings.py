"""Scenario 2's further readings (abm explore): conflicts read per pair, simultaneous moves."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from models.leaving_room import LeavingRoomModel, fastest_evacuation
from models.leaving_room.agents import WAIT, WALK
from models.leaving_room.model import DIAMETER


def _no_overlap(m: LeavingRoomModel) -> bool:
    inside = [r.position for r in m.robots if r.in_room]
    return all(
        np.hypot(*(inside[i] - inside[j])) >= DIAMETER - 1e-6
        for i in range(len(inside))
        for j in range(i + 1, len(inside))
    )


def test_simultaneous_moves_make_7_seconds_possible():
    # Walking together, robot 2 follows robot 1 out through the door a second earlier:
    # under sequential moves it is blocked at the door (8 s, the paper's best).
    assert fastest_evacuation()[0] == 8
    seconds, plan = fastest_evacuation(moves="simultaneous")
    assert seconds == 7
    m = LeavingRoomModel(n_games=1, learn=False, moves="simultaneous", rng=0)
    for actions in plan:
        m.play_second(actions)
        assert _no_overlap(m)
    assert m.n_in_room == 0 and m.second == 7


def test_simultaneous_walks_into_each_others_end_points_are_both_blocked():
    # Robots 1 and 2 side by side, 1.2 apart, both stepping toward the door on
    # converging lines: their end points would overlap, so neither moves.
    m = LeavingRoomModel(
        n_games=1, learn=False, moves="simultaneous", rng=0,
        start_positions=[[2.4, 6.0], [3.6, 6.0], [7.0, 1.0]],
    )  # fmt: skip
    before = m.space.agent_positions.copy()
    m.play_second([WALK, WALK, WAIT])
    assert np.array_equal(m.space.agent_positions[:2], before[:2])
    seq = LeavingRoomModel(
        n_games=1, learn=False, rng=0, start_positions=[[2.4, 6.0], [3.6, 6.0], [7.0, 1.0]]
    )
    seq.play_second([WALK, WALK, WAIT])  # in turn: robot 1 walks, robot 2 is then blocked
    assert not np.array_equal(seq.space.agent_positions[0], before[0])
    assert np.array_equal(seq.space.agent_positions[1], before[1])


def test_pairs_a_robot_in_no_conflict_walks_without_learning():
    m = LeavingRoomModel(rng=0, conflict="pairs")
    m.play_second([WAIT, WAIT, WAIT])  # all >= 4.5 apart: nobody is in a conflict
    assert [r.last_action for r in m.robots] == [WALK, WALK, WALK]
    assert np.array_equal(m.traits, np.full((3, 2), 0.5))
    col = LeavingRoomModel(rng=0, conflict="colliding")
    col.play_second([WAIT, WAIT, WAIT])  # "colliding": the draws stand
    assert [r.last_action for r in col.robots] == [WAIT, WAIT, WAIT]
    near = LeavingRoomModel(rng=0, conflict="pairs", start_positions=[[3, 5], [3, 3.5], [7, 1]])
    near.play_second([WALK, WALK, WAIT])
    # robot 1 collides with 2 and learns (walk-walk, -1); 3 is in no pair and walks anyway
    assert near.traits[0, WALK] == pytest.approx(0.49 / 0.99)
    assert near.robots[2].last_action == WALK


def test_pairs_with_traits_reset_gives_the_papers_times():
    # The reading the explorer ranks first for the room's statistics (docs/paper-notes.md):
    # over 10 seeds x 100 games, mean total time and games at 8 s near 10.04 s and 24.
    runs = pd.DataFrame(
        [LeavingRoomModel(conflict="pairs", carry_traits=False, rng=s).run() for s in range(10)]
    )
    assert 9.4 <= runs.mean_total_time.mean() <= 10.0
    assert 20 <= runs.n_best_games.mean() <= 34
    assert 1.5 <= runs.std_total_time.mean() <= 1.95


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**32 - 1),
    conflict=st.sampled_from(["all", "colliding", "pairs"]),
    moves=st.sampled_from(["sequential", "simultaneous"]),
    carry=st.booleans(),
)
def test_every_reading_never_overlaps_and_evacuates(seed, conflict, moves, carry):
    m = LeavingRoomModel(n_games=3, conflict=conflict, moves=moves, carry_traits=carry, rng=seed)
    while m.running:
        m.step()
        assert _no_overlap(m)
    g = m.games
    assert (g["outcome"] == "evacuated").all()
    assert (g["total_time"] >= (7 if moves == "simultaneous" else 8)).all()
    assert np.allclose(m.traits.sum(axis=1), 1.0) and (m.traits >= 0).all()


def test_bad_move_rule_is_refused():
    with pytest.raises(ValueError, match="moves must be one of"):
        LeavingRoomModel(moves="parallel")
