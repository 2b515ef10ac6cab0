"""abm.kernels' compile options: NO_REFCOUNTS kernels, and the helpers that keep numba's
runtime whichever caller compiles them first (KEEPS_RUNTIME)."""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit
from numba.core.errors import TypingError

from abm import kernels
from abm.kernels import KEEPS_RUNTIME, NO_REFCOUNTS
from models.leaving_room import kernel as RK
from models.tracking import kernel as TK
from models.zero_sum import kernel as ZK

OPTIONS = {k: v for k, v in NO_REFCOUNTS.items() if k != "cache"}  # fresh, not cached


def _allocating(n):
    return np.zeros(n).sum()


def _caller(n):
    return CALLEE(n)


def test_an_allocating_helper_compiles_under_a_no_refcounts_caller_only_if_it_keeps_the_runtime():
    """numba compiles a callee with its caller's runtime option unless the callee sets one."""
    global CALLEE
    CALLEE = njit(_allocating)
    with pytest.raises(TypingError):
        njit(**OPTIONS)(_caller)(3)
    CALLEE = njit(**KEEPS_RUNTIME)(_allocating)
    assert njit(**OPTIONS)(_caller)(3) == 0.0


def test_the_kernels_hot_functions_count_nothing_and_their_allocating_helpers_keep_the_runtime():
    hot = (ZK.play, ZK.record, ZK.record_player, ZK.exploitability)
    hot += (RK.play_seconds, RK.play_drawn_second, RK.play_second, RK.observe, RK._end_game)
    hot += (TK.run_mission, TK.counted_step, TK.mission_step, TK.tracking_step, TK.explore)
    hot += (TK.neighbour_gradient, TK.cooperation_sums, TK.adapt_traits, TK.launch_robot)
    hot += (TK.cooperation_forms, TK.pooled_sums)
    for fn in hot:
        assert fn.targetoptions["_nrt"] is False, fn.__name__
        assert "fastmath" not in fn.targetoptions
    allocating = (kernels.pairwise_sum_range, RK._move_all, RK.choose_action)
    allocating += (TK.observe_swarm, TK.active_courage_mean, TK.mission_summary)
    for fn in allocating:
        assert fn.targetoptions["_nrt"] is True, fn.__name__
