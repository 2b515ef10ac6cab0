"""The room's collection period (``collect_every``): the frames are the every-second frames
thinned to time 0, the period's seconds and the run's last second; nothing else changes."""

from __future__ import annotations

import pandas as pd
import pytest

from models.leaving_room import LeavingRoomModel

PARAMS = {"n_games": 6, "rng": 4}


def frames(model: LeavingRoomModel) -> tuple[pd.DataFrame, pd.DataFrame]:
    dc = model.datacollector
    return dc.get_model_vars_dataframe(), dc.get_agent_vars_dataframe()


@pytest.fixture(scope="module")
def every_second() -> LeavingRoomModel:
    model = LeavingRoomModel(**PARAMS)
    model.run()
    return model


@pytest.mark.parametrize("every", [2, 10, 10**6])
def test_frames_are_the_every_second_frames_thinned(every_second, every):
    full_rows, full_agents = frames(every_second)
    last = every_second.steps
    assert last % 10 != 0  # the run's last second falls off the period of 10
    model = LeavingRoomModel(**PARAMS, collect_every=every)
    model.run()
    rows, agents = frames(model)
    kept = [0, *(s for s in range(1, last + 1) if s % every == 0 or s == last)]
    assert len(rows) == len(kept) < len(full_rows)
    assert rows.iloc[0].equals(full_rows.iloc[0]) and rows.iloc[-1].equals(full_rows.iloc[-1])
    pd.testing.assert_frame_equal(
        rows.reset_index(drop=True), full_rows.iloc[kept].reset_index(drop=True)
    )
    assert agents.index.get_level_values("Step").unique().tolist() == [float(s) for s in kept]
    pd.testing.assert_frame_equal(agents, full_agents.loc[[float(s) for s in kept]])
    pd.testing.assert_frame_equal(model.games, every_second.games)
    assert model.metrics() == every_second.metrics()


def test_step_by_step_and_in_pieces_collect_the_same_rows():
    whole = LeavingRoomModel(**PARAMS, collect_every=7)
    whole.run()
    stepped = LeavingRoomModel(**PARAMS, collect_every=7)
    while stepped.running:
        stepped.step()
    pieces = LeavingRoomModel(**PARAMS, collect_every=7)
    for k in (3, 11, 1, 20):  # runs that stop between and on collected seconds
        pieces.run(max_steps=pieces.steps + k)
    for _ in range(4):
        pieces.step()
    pieces.run()
    for model in (stepped, pieces):
        for got, want in zip(frames(model), frames(whole), strict=True):
            pd.testing.assert_frame_equal(got, want)
    assert len(frames(whole)[0]) == 2 + whole.steps // 7 - (whole.steps % 7 == 0)


@pytest.mark.parametrize("bad", [0, -3, 2.5, "7", True, None])
def test_a_bad_period_is_refused_naming_the_parameter(bad):
    with pytest.raises(ValueError, match="collect_every must be an integer"):
        LeavingRoomModel(collect_every=bad)
