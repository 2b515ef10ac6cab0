"""LeavingRoomModel checks a parameter set of plain values once and reuses it: the reuse
must never accept what a check refuses, nor share state between models."""

import math

import numpy as np
import pytest

from abm.validation import frozen_key
from models.leaving_room import LeavingRoomModel
from models.leaving_room import model as M


def test_a_checked_set_does_not_let_a_value_of_another_type_through():
    LeavingRoomModel(n_games=1, learn=True, rng=0)  # checked and kept
    with pytest.raises(ValueError, match="learn must be True or False; got 1"):
        LeavingRoomModel(n_games=1, learn=1, rng=0)  # 1 == True, but not a bool
    LeavingRoomModel(n_games=1, rng=0)
    with pytest.raises(ValueError, match="n_games must be an integer; got True"):
        LeavingRoomModel(n_games=True, rng=0)
    LeavingRoomModel(n_games=1, eta=1e-300, rng=0)
    with pytest.raises(ValueError, match="eta"):
        LeavingRoomModel(n_games=1, eta=-1e-300, rng=0)


def test_a_float_is_kept_by_its_bits_and_nan_is_refused_every_time():
    assert math.copysign(1.0, LeavingRoomModel(n_games=1, eta=0.0, rng=0).eta) == 1.0
    assert math.copysign(1.0, LeavingRoomModel(n_games=1, eta=-0.0, rng=0).eta) == -1.0
    nan = float("nan")
    for _ in range(2):
        with pytest.raises(ValueError, match="eta"):
            LeavingRoomModel(n_games=1, eta=nan, rng=0)


def test_models_of_one_set_share_no_arrays_and_run_as_an_unchecked_set():
    starts = [[5.0, 4.0], [3.0, 2.0], [1.0, 4.0]]
    a = LeavingRoomModel(n_games=20, start_positions=starts, rng=7)
    b = LeavingRoomModel(n_games=20, start_positions=starts, rng=7)
    assert frozen_key((20, starts)) is not None  # a list of lists is kept
    for name in ("start_positions", "initial_traits", "traits"):
        assert not np.shares_memory(getattr(a, name), getattr(b, name)), name
    assert not np.shares_memory(a.room.payoffs, b.room.payoffs)
    assert a.law is not b.law
    c = LeavingRoomModel(n_games=20, start_positions=np.array(starts), rng=7)  # checked anew
    assert frozen_key(np.array(starts)) is None
    runs = [m.run() for m in (a, b, c)]
    assert runs[0] == runs[1] == runs[2]
    a.start_positions[0, 0] = 99.0  # one model's arrays are its own
    assert LeavingRoomModel(n_games=20, start_positions=starts, rng=7).start_positions[0, 0] == 5
    np.testing.assert_array_equal(a.traits, c.traits)


def test_the_kept_sets_are_bounded():
    for k in range(M._CHECKED_MAX + 10):
        LeavingRoomModel(n_games=1, eta=k * 1e-6, rng=0)
    assert len(M._CHECKED) <= M._CHECKED_MAX


@pytest.mark.parametrize("n_games", [2, 7, 100, 300, 1000])  # numpy sums 8 at a time, 128 a block
def test_the_metrics_are_numpys_and_pythons_numbers_of_the_games_to_the_bit(n_games):
    for seed, params in enumerate(({}, {"carry_traits": False}, {"max_seconds": 9})):
        model = LeavingRoomModel(n_games=n_games, rng=seed, **params)
        out = model.run()
        games = model.games
        times = games.loc[games.outcome == "evacuated", "seconds"].to_numpy(dtype=float)
        assert out["n_evacuated"] == len(times)
        assert out["n_capped"] == (games.outcome == "capped").sum()
        if len(times) > 1:
            assert out["std_total_time"] == float(np.std(times, ddof=1))
        if len(times):
            assert out["mean_total_time"] == sum(times.tolist()) / len(times)
            assert out["min_total_time"] == times.min() and out["max_total_time"] == times.max()
        assert out["n_best_games"] == (times == M.BEST_TOTAL_TIME).sum()
        for i in (1, 2, 3):
            exits = games[f"exit_time_{i}"].dropna().tolist()
            expected = sum(exits) / len(exits) if exits else None
            assert out[f"mean_exit_time_{i}"] == expected or (
                expected is None and math.isnan(out[f"mean_exit_time_{i}"])
            )


def test_models_built_in_threads_keep_the_bound_and_their_own_sets():
    from concurrent.futures import ThreadPoolExecutor

    def build(k):
        return LeavingRoomModel(n_games=1, eta=(k % 300) * 1e-5, rng=0).eta

    with ThreadPoolExecutor(4) as pool:
        etas = list(pool.map(build, range(1200)))
    assert etas == [(k % 300) * 1e-5 for k in range(1200)]
    assert len(M._CHECKED) <= M._CHECKED_MAX
