"""The leaving room's geometry, the paper's start and payoffs, and the model's parameters
checked at the boundary (each parameter set checked once, its checked values kept)."""

from __future__ import annotations

from typing import Any

import numpy as np

from abm.errors import UsageError
from abm.laws import DriftLaw
from abm.options import schema_of
from abm.validation import (
    CheckedSets,
    check_bool,
    check_int,
    check_matrix,
    check_number,
    check_vector,
)
from models.leaving_room import kernel as K
from models.leaving_room.agents import TRAIT_NAMES, payoff_matrix
from models.leaving_room.reading import RoomReading

#: The room's corners (0, 0) and (8, 8).
ROOM = np.array([[0.0, 8.0], [0.0, 8.0]])
#: The centre of the door, on the top wall.
DOOR = np.array([K.DOOR_X, K.DOOR_Y])
#: Robot diameter (units) and walking speed (units per second, one step = one second).
DIAMETER = K.DIAMETER
SPEED = K.SPEED
#: Distances below this count as zero (float round-off along the diagonal paths).
TOL = K.TOL
N_ROBOTS = K.N_ROBOTS
#: Bounds on sizes and magnitudes (a typo must not run for days or overflow): games,
#: seconds per game, |payoff|, |start coordinate| (units; the room is 6 x 8).
MAX_GAMES, MAX_SECONDS, MAX_PAYOFF, MAX_START = 10**6, 10**6, 1e100, 1e3
_S = 3.0 * np.sqrt(2.0)
#: Start positions, 6 units from the door. The paper prints (3, 6) for robot 2, which is
#: 2 units away; (3, 2) is the point 6 units away (docs/paper-notes.md).
PAPER_START = np.array([[3.0 + _S, 8.0 - _S], [3.0, 2.0], [3.0 - _S, 8.0 - _S]])
#: Payoffs of Table 4 per robot: M1 for robots 1 and 3 (X = 1, Y = -1), M2 for robot 2
#: (X = 3, Y = -1), eq. (30)-(31).
PAPER_X = (1.0, 3.0, 1.0)
PAPER_Y = (-1.0, -1.0, -1.0)
#: The fastest possible evacuation of the paper's geometry, in seconds (proved by
#: :func:`fastest_evacuation`, pinned by tests/models/test_leaving_room.py).
BEST_TOTAL_TIME = 8
READING = schema_of(RoomReading)
CONFLICT_RULES = READING.by_name["conflict"].choices
MOVE_RULES = READING.by_name["moves"].choices
#: The kernel's parameters (Room.params): one record, the options' fields, then the
#: adaptation law's rate, eq. (32)'s scale, learning on or off, and the run's sizes.
PARAMS = READING.record_dtype(
    [("eta", "f8"), ("scale", "f8"), ("learn", "?"), ("n_games", "i8"), ("max_seconds", "i8"),
     ("collect_every", "i8")]
)  # fmt: skip


def _check_parameters(
    n_games, eta, payoff_x, payoff_y, initial_traits, learn, carry_traits,
    conflict, moves, max_seconds, start_positions,
) -> tuple[tuple, tuple[np.ndarray, ...], DriftLaw, tuple[np.ndarray, ...]]:  # fmt: skip
    """The checked parameters: (n_games, eta, learn, carry_traits, conflict, moves,
    max_seconds), the arrays (payoff_x, payoff_y, initial_traits, start_positions), the
    learning law and the arrays the model derives from them (payoff matrices, normalised
    traits, space dimensions); a bad value raises ValueError naming it and its range."""
    n_games = check_int("n_games", n_games, low=1, high=MAX_GAMES)
    eta = check_number("eta", eta, low=0, high=1, high_inclusive=False)
    x = check_vector("payoff_x", payoff_x, length=N_ROBOTS, max_abs=MAX_PAYOFF)
    y = check_vector("payoff_y", payoff_y, length=N_ROBOTS, max_abs=MAX_PAYOFF)
    if np.any(x <= 0):  # eq. (29)
        raise UsageError(f"payoff_x must be > 0 for every robot (eq. 29); got {x.tolist()}")
    if np.any(y >= 0):  # eq. (29)
        raise UsageError(f"payoff_y must be < 0 for every robot (eq. 29); got {y.tolist()}")
    learn = check_bool("learn", learn)
    carry_traits = READING.by_name["carry_traits"].check(carry_traits)
    conflict = READING.by_name["conflict"].check(conflict)
    moves = READING.by_name["moves"].check(moves)
    max_seconds = check_int("max_seconds", max_seconds, low=1, high=MAX_SECONDS)
    arrays = (x, y, _check_traits(initial_traits), _check_start(start_positions))
    law = DriftLaw(eta=eta, drift="reward", normalize=True)
    x, y, traits, start = arrays
    # what the model builds from them: the payoff matrices (Table 4), the traits after
    # eq. (4) once more (as each normalised robot does on creation: the kernel's own
    # arithmetic on Python floats, numpy's for a row of two, without ufunc calls), and the
    # space's dimensions, which hold the room and every start position (the paper's robot 3
    # starts outside the walls, at x = 3 - 3 sqrt(2) < 0; walls play no part in Algorithm 3)
    payoffs = np.array([payoff_matrix(xi, yi) for xi, yi in zip(x, y, strict=True)])
    normalized = np.array([K._normalize.py_func(a, b) for a, b in traits.tolist()])
    lo = np.minimum(ROOM[:, 0], start.min(axis=0) - DIAMETER)
    hi = np.maximum(ROOM[:, 1], start.max(axis=0) + DIAMETER)
    derived = (payoffs, normalized, np.column_stack([lo, hi]))
    for a in (*arrays, *derived):
        a.flags.writeable = False  # kept for later models: each gets copies
    scalars = (n_games, eta, learn, carry_traits, conflict, moves, max_seconds)
    return scalars, arrays, law, derived


#: Checked parameter sets, by :func:`abm.validation.frozen_key` (thread-safe, bounded;
#: LeavingRoomModel._set_parameters).
_CHECKED_MAX = 256
_CHECKED = CheckedSets(_CHECKED_MAX)


def _check_traits(value: Any) -> np.ndarray:
    if value is None:
        return np.full((N_ROBOTS, len(TRAIT_NAMES)), 0.5)  # line 1
    arr = check_matrix(
        "initial_traits", value, shape=(N_ROBOTS, len(TRAIT_NAMES)), nonnegative=True
    )
    if np.any(arr.max(axis=1) <= 0):
        raise UsageError("initial_traits must have a positive sum in every row")
    arr = arr / arr.max(axis=1, keepdims=True)  # huge rows would overflow the sum
    return arr / arr.sum(axis=1, keepdims=True)  # eq. (4)


def _check_start(value: Any) -> np.ndarray:
    if value is None:
        return PAPER_START.copy()
    arr = check_matrix("start_positions", value, shape=(N_ROBOTS, 2), max_abs=MAX_START)
    for i, j in ((0, 1), (0, 2), (1, 2)):
        if np.hypot(*(arr[i] - arr[j])) < DIAMETER - TOL:
            raise UsageError(
                f"start_positions must not overlap (centre distance >= {DIAMETER:g}); "
                f"robots {i + 1} and {j + 1} are {np.hypot(*(arr[i] - arr[j])):.3g} apart"
            )
    if np.any(np.hypot(*(arr - DOOR).T) <= TOL):
        raise UsageError("start_positions must not be at the door centre")
    return arr
