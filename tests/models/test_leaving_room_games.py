"""The room's games table: built from the room's arrays in one go, kept, and the frame
pandas' own constructor makes of the same columns."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from models.leaving_room import LeavingRoomModel
from models.leaving_room import kernel as K
from models.leaving_room.model import _text_column


@pytest.mark.parametrize(
    "params", [{"n_games": 40}, {"n_games": 6, "max_seconds": 3}, {"n_games": 9, "learn": False}]
)
def test_games_is_the_frame_pandas_builds_from_the_columns(params):
    model = LeavingRoomModel(**params, rng=4)
    model.run()
    games = model.games
    plain = pd.DataFrame(model._game_columns(text=_text_column))
    pd.testing.assert_frame_equal(games, plain, check_exact=True)
    assert list(games.dtypes) == list(plain.dtypes)
    assert games.columns.dtype == plain.columns.dtype and games.columns.equals(plain.columns)
    assert isinstance(games.index, pd.RangeIndex) and games.index.equals(plain.index)
    objects = model.game_columns()  # the dict of arrays: str objects for the text columns
    for name in games.columns:
        np.testing.assert_array_equal(games[name].to_numpy(), objects[name])
    if params.get("max_seconds") == 3:
        assert (games["outcome"] == "capped").all() and games["total_time"].isna().all()


def test_games_is_kept_until_a_game_finishes_and_a_write_to_it_stays_in_the_copy():
    model = LeavingRoomModel(n_games=5, rng=2)
    assert model.games.empty and list(model.games.columns) == list(model.game_columns())
    while len(model.games) == 0:
        model.step()
    first = model.games
    kept = model.__dict__["_games_frame"][1]
    model.step()  # one second into the next game (a game lasts 8 or more): the same table
    assert model.__dict__["_games_frame"][1] is kept
    first.loc[0, "seconds"] = -1
    first["outcome"] = "changed"
    again = model.games
    assert again is not first and again.loc[0, "seconds"] > 0
    assert (again["outcome"] != "changed").all()
    assert model.room.games[0, K.G_SECONDS] == again.loc[0, "seconds"]  # the room untouched
    model.run()
    assert len(model.games) == 5 and model.__dict__["_games_frame"][1] is not kept
    pd.testing.assert_frame_equal(model.games.iloc[: len(first)], again, check_exact=True)


def test_games_reads_each_finished_game_from_the_rooms_arrays():
    """Every cell of the table against the room's rows and action log, read plainly."""
    model = LeavingRoomModel(n_games=12, max_seconds=9, rng=7)  # some games capped
    model.run()
    games, room = model.games, model.room
    rows = room.games[: room.clock[K.C_N_FINISHED]]
    assert len(games) == 12 and set(games["outcome"]) == {"evacuated", "capped"}
    for g, row in enumerate(rows):
        got = games.iloc[g]
        evacuated = row[K.G_OUTCOME] == K.EVACUATED
        assert got["game"] == row[K.G_GAME] and got["seconds"] == row[K.G_SECONDS]
        assert got["outcome"] == ("evacuated" if evacuated else "capped")
        assert (got["total_time"] == row[K.G_SECONDS]) if evacuated else np.isnan(got["total_time"])
        for i in range(K.N_ROBOTS):
            n = i + 1
            start, end = int(row[K.G_LOG_START + i]), int(row[K.G_LOG_END + i])
            actions = "".join("W" if a == K.WALK else "-" for a in room.log[i, start:end])
            assert got[f"actions_{n}"] == actions and 0 < len(actions) <= got["seconds"]
            np.testing.assert_array_equal(got[f"exit_time_{n}"], row[K.G_EXIT + i])
            assert got[f"walk_trait_{n}"] == row[K.G_WALK + i]
            assert got[f"wait_trait_{n}"] == row[K.G_WAIT + i]
