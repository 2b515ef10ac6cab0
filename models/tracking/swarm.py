"""The target-tracking swarm's array state: one object holding every per-robot array of the
mission (positions, traits, rewards, masks, states) and the kernel's parameter record.

The model owns it, the robots read and write their rows of it, and the compiled step
(models/tracking/step.py) advances all robots by one step over it, in the paper's order:
robots in turn, each seeing the others' new positions (or, with Reading.robot_updates
"synchronous", all on the positions of the step's start).
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np

from abm.core.spin import SpinPool
from models.tracking import layout as L
from models.tracking.params import PARAMS
from models.tracking.step import swarm_step
from models.tracking.sums import pair_worker, pool_totals


def _view(array: str, columns: int | slice) -> functools.cached_property:
    """A named view of some columns of a Swarm's array, made when first read."""

    def view(self: Swarm) -> np.ndarray:
        return getattr(self, array)[:, columns]

    return functools.cached_property(view)


class Swarm:
    """The arrays of one swarm, shared by the model, its robots and the kernels.

    ``positions`` is the Mesa space's ``(n, 2)`` ``agent_positions`` (the kernel writes it);
    ``near`` holds contiguous copies of its columns and the neighbour mask, the rows the
    O(N) sums read; ``table`` and ``flags`` hold one row per robot (column constants above),
    exposed through the named views below.
    """

    def __init__(
        self, positions: np.ndarray | int, neighbours_waiting: bool, params: Any = None
    ) -> None:
        # positions: the space's agent_positions, or the number of robots n when the
        # robots are made after the swarm (then :meth:`bind_positions` once they are in);
        # params: the kernel's record to start from (copied; zeros when None)
        n = positions if isinstance(positions, int) else len(positions)
        self.n = n
        self.positions = np.zeros((n, 2)) if isinstance(positions, int) else positions
        #: rows: x, y, neighbour weight (1 for robots whose field the others sense).
        self.near = np.zeros((3, n))
        if neighbours_waiting:
            self.near[2] = 1.0
        self.table = np.zeros((n, L.N_COLUMNS))
        for column in (L.C_PUP, L.C_PHIGH, L.C_UTILITY):  # (one column at a time: cheaper)
            self.table[:, column] = math.nan
        self.flags = np.zeros((n, L.N_FLAGS), dtype=np.int64)
        #: The kernel's parameters: one record of params.PARAMS, held by a one-element
        #: array (``param_array``); ``params`` is the record, a view of it, read by name.
        self.param_array = np.zeros(1, PARAMS) if params is None else np.array(params, PARAMS)
        self.draws = np.zeros((n, 2))
        #: The "retrace" return path's outward tracks: robot i's points are
        #: track[i, :track_len[i]] (grown by :meth:`reserve_track`; one point otherwise).
        self.track = np.zeros((n, 1, 2))
        self.track_len = np.zeros(n, dtype=np.int64)
        #: The step's work rows: the neighbour sums' (work[0]) and, for synchronous updates,
        #: the copy of ``near`` the sums read (work[1, :3]).
        self.work = np.empty((2, 4, n))
        #: Per-robot steps of launch, homecoming and shot (-1: not yet) and the cap flag.
        self.log = np.empty((n, L.N_LOG), dtype=np.int64)
        self.log.fill(-1)  # (np.full costs several times more on small arrays)
        self.log[:, L.L_CAPPED] = 0
        #: Traits logged with each shot, before the fear bump (NaN rows: not shot).
        self.shot_traits = np.empty((n, 3))
        self.shot_traits.fill(math.nan)
        #: Mean courage of the active robots when k were left (index k; NaN: not seen).
        self.courage_left = np.empty(n + 1)
        self.courage_left.fill(math.nan)
        #: Threads of the compiled step's pair terms (models/tracking/sums.py): None for
        #: the serial kernel, or a count of 2 or more (the same bits, docs/parallel.md).
        self.threads: int | None = None
        self._pool: SpinPool | None = None  # made by kernel_pool when first needed
        self._bind_views()

    def _bind_views(self) -> None:
        self.params = self.param_array[0]
        self.traits = self.table[:, L.C_TRAITS : L.C_TRAITS + 3]
        self.mask = self.near[2]
        self.state = self.flags[:, L.F_STATE]
        self.adaptive = self.flags[:, L.F_ADAPTIVE]
        self.action = self.flags[:, L.F_ACTION]

    #: Attributes that are views of the swarm's arrays (the named views below included).
    _VIEWS = ("params", "traits", "mask", "state", "adaptive", "action", "rewards", "prev_rewards",
              "f_max", "p_uphill", "p_high_risk", "utility", "estimate")  # fmt: skip

    def __getstate__(self) -> dict[str, Any]:
        # numpy pickles (and deep-copies) a view as an array of its own: the views are
        # left out and made again of the loaded arrays
        # (and the thread pool: a copy or a loaded swarm makes its own when it steps)
        state = {k: v for k, v in self.__dict__.items() if k not in self._VIEWS}
        state["_pool"] = None
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._bind_views()

    def kernel_pool(self) -> tuple[np.ndarray, np.ndarray] | None:
        """What the kernels take as ``pool``: None for the serial kernel (``threads`` None),
        else the arrays of this swarm's thread pool (abm.core.spin), started on first use
        and again when ``threads`` changed, in a forked child or after :meth:`close_pool`."""
        if self.threads is None:
            return None
        pool = self._pool
        if (
            pool is None or pool.threads != self.threads or not pool.alive()
            or pool.args[1] is not self.near or pool.args[2] is not self.work  # a copy's
        ):  # fmt: skip
            if pool is not None:
                pool.close()
            args = (pool_totals(self.n, self.threads), self.near, self.work)
            self._pool = pool = SpinPool(pair_worker, args, self.threads)
        return pool.ctrl, pool.args[0]

    def close_pool(self) -> None:
        """Stop the thread pool's workers now (else when the swarm is collected, or at exit)."""
        if self._pool is not None:
            self._pool.close()
            self._pool = None

    # The other named views of the table, made when first read (the kernels read the table).
    rewards = _view("table", slice(L.C_REWARD, L.C_REWARD + 3))
    prev_rewards = _view("table", slice(L.C_PREV, L.C_PREV + 3))
    f_max = _view("table", L.C_FMAX)
    p_uphill = _view("table", L.C_PUP)
    p_high_risk = _view("table", L.C_PHIGH)
    utility = _view("table", L.C_UTILITY)
    estimate = _view("table", slice(L.C_EST_X, L.C_EST_Y + 1))

    def bind_positions(self, positions: np.ndarray) -> None:
        """Make ``positions`` (the space's ``(n, 2)`` agent_positions) the swarm's."""
        if positions.shape != (self.n, 2):
            raise ValueError(f"positions must have shape ({self.n}, 2); got {positions.shape}")
        self.positions = positions

    @property
    def active(self) -> np.ndarray:
        """Boolean mask of the robots out looking for the target."""
        return self.state == L.ACTIVE

    def reserve_track(self, points: int) -> None:
        """Room for ``points`` track points per robot (doubling, contents kept)."""
        cap = self.track.shape[1]
        if points > cap:
            track = np.zeros((self.n, max(points, 2 * cap), 2))
            track[:, :cap] = self.track
            self.track = track

    def step(self) -> tuple[int, int, int]:
        """One compiled step over the current draws: (robots shot, arrived home, active)."""
        if not self.params["straight"]:  # a track may grow by one point in this step
            self.reserve_track(int(self.track_len.max()) + 1)
        arrays = (self.param_array, self.positions, self.near, self.table, self.flags,
                  self.draws, self.track, self.track_len, self.work)  # fmt: skip
        return swarm_step(*arrays, self.kernel_pool())
