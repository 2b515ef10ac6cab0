"""Personality-trait fictitious play in a two-player zero-sum matrix game.

Givigi & Schwartz sec. 4.2, Algorithm 2: each player maps its traits to a mixed strategy
(eq. 13) and moves its traits toward the pseudo-inverse image of its best response.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np

from abm.collect import ArrayCollector, ColumnKind
from abm.errors import UsageError
from abm.games import ZeroSumSolution, check_mapping, solve_zero_sum
from abm.laws import DriftLaw
from abm.mesa_compat import advance_clock, only_steps_pending
from abm.model import ScenarioModel
from abm.options import schema_of
from abm.validation import check_choice, check_int, check_matrix
from models.zero_sum import kernel as K
from models.zero_sum.agents import PlayerAgent
from models.zero_sum.reading import ZeroSumReading

#: The 3 x 6 game of Table 1, payoffs to player A.  # eq. (9)
PAPER_PAYOFF = np.array(
    [
        [4, -4, 3, 2, -3, 3],
        [-1, -1, -2, 0, 0, 4],
        [-1, 2, 1, -1, 2, -3],
    ],
    dtype=float,
)

#: Player A's trait->strategy mapping, 3 strategies x 5 traits.  # eq. (18)
PAPER_MAPPING_A = np.array(
    [
        [0.3267, 0.5071, 0.7707, 0.0478, 0.3606],
        [0.5406, 0.7828, 0.9703, 0.1291, 0.4767],
        [0.1427, 0.2456, 0.3197, 0.9082, 0.2506],
    ]
)

#: Player B's trait->strategy mapping, 6 strategies x 10 traits.  # eq. (19)
PAPER_MAPPING_B = np.array(
    [
        [0.8686, 0.6813, 0.0693, 0.2760, 0.5695, 0.5676, 0.6390, 0.6081, 0.1034, 0.1500],
        [0.6264, 0.6658, 0.8529, 0.3685, 0.1593, 0.9805, 0.6690, 0.1760, 0.1573, 0.3844],
        [0.2412, 0.1347, 0.1803, 0.0129, 0.5944, 0.7918, 0.7721, 0.0020, 0.4075, 0.3111],
        [0.9781, 0.0225, 0.0324, 0.8892, 0.3311, 0.1526, 0.3798, 0.7902, 0.4078, 0.1685],
        [0.6405, 0.2622, 0.7339, 0.8660, 0.6586, 0.8330, 0.4416, 0.5136, 0.0527, 0.8966],
        [0.2298, 0.1165, 0.5365, 0.2542, 0.8636, 0.1919, 0.4831, 0.2132, 0.9418, 0.3227],
    ]
)

#: The declared options (models/zero_sum/reading.py): the checks of eta, update_order and
#: the named mappings.
READING = schema_of(ZeroSumReading)
UPDATE_ORDERS = READING.by_name["update_order"].choices
MAPPINGS = READING.by_name["mappings"].choices
#: Iterations per kernel call in run() (their draws are made first, 16 bytes each).
DRAW_BLOCK = 1 << 16
#: Size and magnitude bounds (a typo must not run for days, allocate without end or
#: overflow): strategies per player, traits per player, iterations, |payoff entry|.
MAX_STRATEGIES, MAX_TRAITS, MAX_ITERATIONS, MAX_PAYOFF = 1000, 10_000, 10**8, 1e100


class ZeroSumGameModel(ScenarioModel):
    """Two personality-trait players learning a zero-sum game (Algorithm 2).

    One step is one iteration of Algorithm 2: both players draw an action from
    q = A gamma (eq. 13), receive M_ab and -M_ab, update their traits (eq. 5, 14-16)
    and their empirical frequency of the opponent (eq. 12).

    Args:
        payoff: m x n payoff matrix to player A (rows) against player B (columns).
            Default: the paper's 3 x 6 game (eq. 9).
        mapping_a, mapping_b: trait->strategy matrices (strategies x traits) of full row
            rank, or ``"paper"`` (eq. 18 / 19, only for the paper's game) or
            ``"identity"`` (classic fictitious play). Default: the paper's matrices for
            the paper's game, identity otherwise.
        n_traits_a, n_traits_b: number of traits; must match the mapping's columns.
            Default: 5 and 10 for the paper's mappings, the number of strategies for
            identity mappings.
        eta: learning rate in (0, 1] (eq. 5). 0.1 in the paper; 1 gives classic
            fictitious play.
        update_order: ``"paper"`` updates traits before the empirical frequencies
            (Algorithm 2 lines 12-14); ``"beliefs-first"`` folds this round's actions
            into the frequencies first, as classic fictitious play does.
        n_iterations: iterations of Algorithm 2 before the model stops (5000).
        collect_every: record the DataCollector every this many iterations (1).
        rng: seed or numpy Generator for every random draw.
    """

    default_max_steps = 10**9

    def __init__(
        self,
        *,
        payoff: Any = None,
        mapping_a: Any = None,
        mapping_b: Any = None,
        n_traits_a: int | None = None,
        n_traits_b: int | None = None,
        eta: float = 0.1,
        update_order: str = "paper",
        n_iterations: int = 5000,
        collect_every: int = 1,
        rng: Any = None,
    ) -> None:
        super().__init__(rng=rng)
        self.payoff = np.ascontiguousarray(
            PAPER_PAYOFF.copy()
            if payoff is None
            else check_matrix(
                "payoff",
                payoff,
                max_rows=MAX_STRATEGIES,
                max_cols=MAX_STRATEGIES,
                max_abs=MAX_PAYOFF,
            )
        )  # C order: the kernel's matrix products run the BLAS path numpy runs
        self.is_paper_game = self.payoff.shape == PAPER_PAYOFF.shape and bool(
            np.array_equal(self.payoff, PAPER_PAYOFF)
        )
        m, n = self.payoff.shape
        self.mapping_a = self._mapping("mapping_a", mapping_a, n_traits_a, m, PAPER_MAPPING_A)
        self.mapping_b = self._mapping("mapping_b", mapping_b, n_traits_b, n, PAPER_MAPPING_B)
        self.eta = READING.by_name["eta"].check(eta)
        self.update_order = READING.by_name["update_order"].check(update_order)
        self.n_iterations = check_int("n_iterations", n_iterations, low=1, high=MAX_ITERATIONS)
        self.collect_every = check_int("collect_every", collect_every, low=1, high=MAX_ITERATIONS)
        self.solution = _solution(self.payoff)
        #: Algorithm 2, line 12: gamma += eta (E - gamma).  # eq. (5), (16)
        #: (the compiled kernel applies exactly this law's arithmetic, eq. 5 with eq. 16)
        self.law = DriftLaw(eta=self.eta, drift="fictitious-play")

        # Traits start uniform in [0, 1] (Algorithm 2, line 4).
        gamma_a = self.rng.random(self.mapping_a.shape[1])
        gamma_b = self.rng.random(self.mapping_b.shape[1])
        #: Both players' arrays, advanced by the compiled kernel (models/zero_sum/kernel.py).
        self.game = K.GameArrays(
            K.PlayerArrays(self.payoff, self.mapping_a, gamma_a),
            K.PlayerArrays(-self.payoff.T, self.mapping_b, gamma_b),
        )
        self.player_a = PlayerAgent(self, name="A", game=self.game, arrays=self.game.a, index=0)
        self.player_b = PlayerAgent(self, name="B", game=self.game, arrays=self.game.b, index=1)
        self.player_a.opponent, self.player_b.opponent = self.player_b, self.player_a

        columns = ["iteration", "payoff_b", "mean_payoff_b", "exploitability", "exploitability_q"]
        for player in (self.player_a, self.player_b):
            for i in range(player.payoff.shape[0]):
                columns += [f"q_{player.name}{i + 1}", f"freq_{player.name}{i + 1}"]
        n_traits = max(self.mapping_a.shape[1], self.mapping_b.shape[1])
        agent_columns: dict[str, ColumnKind] = {
            "player": ("A", "B"),
            "action": "int",
            "reward": "float",
            **{f"g{i + 1}": "float" for i in range(n_traits)},
        }
        #: Collections in preallocated arrays, written by the kernel (same frames as
        #: mesa.DataCollector with one reporter per column).
        self.datacollector = ArrayCollector(
            {name: "int" if name == "iteration" else "float" for name in columns},
            agent_columns,
            [self.player_a.unique_id, self.player_b.unique_id],
            self._record,
            capacity=2 + self.n_iterations // self.collect_every,
            columns_first=True,  # the model frame's float columns are views, not a copy
        )  # fmt: skip
        self.datacollector.collect(self)  # step 0: the initial traits and strategies

    def _mapping(self, name, mapping, n_traits, n_strategies, paper_default) -> np.ndarray:
        """Resolve and validate one trait->strategy mapping (eq. 13)."""
        traits_name = name.replace("mapping", "n_traits")
        if mapping is None:
            use_paper = self.is_paper_game and n_traits in (None, paper_default.shape[1])
            mapping = "paper" if use_paper else "identity"
        if isinstance(mapping, str):
            check_choice(name, mapping, MAPPINGS)
            if mapping == "paper":
                if not self.is_paper_game:
                    raise UsageError(f"{name}='paper' is only defined for the paper's game (eq. 9)")
                a = paper_default
            else:
                if n_traits not in (None, n_strategies):
                    raise UsageError(
                        f"{name} must be given as a matrix when {traits_name} ({n_traits}) "
                        f"differs from the number of strategies ({n_strategies})"
                    )
                a = np.eye(n_strategies)
        else:
            a = check_mapping(name, mapping, n_strategies)
        if n_traits is not None:
            n_traits = check_int(traits_name, n_traits, low=n_strategies, high=MAX_TRAITS)
            if n_traits != a.shape[1]:
                raise UsageError(
                    f"{traits_name} must equal the number of columns of {name} "
                    f"({a.shape[1]}); got {n_traits}"
                )
        return a.copy()

    # -- Algorithm 2 ---------------------------------------------------------------
    def _play(self, k: int) -> None:
        """k iterations of Algorithm 2 in kernel calls of up to DRAW_BLOCK iterations,
        collected as they come."""
        while k > 0:
            block = min(k, DRAW_BLOCK)
            self._play_block(block)
            k -= block

    def _play_block(self, k: int) -> None:
        g = self.game
        start = int(g.ints[K.I_STEPS])
        every, stop = self.collect_every, start + k
        collected = np.arange((start // every + 1) * every, stop + 1, every, dtype=float)
        if self.n_iterations % every and start < self.n_iterations <= stop:
            collected = np.append(collected, float(self.n_iterations))
        rows, blocks = self.datacollector.reserve(len(collected))
        # The players' draws, A then B each iteration, as 2k calls of rng.random() give them
        uniforms = self.rng.random((k, 2))
        done = K.play(
            uniforms, self.eta, self.update_order == "beliefs-first", self.n_iterations,
            every, g.ints, g.floats, self.payoff, g.a.arrays, g.b.arrays, rows, blocks,
        )  # fmt: skip
        assert done == len(collected)
        offset = self.time - self.steps  # Mesa's clock runs with the steps
        self.datacollector.commit(collected + offset)  # float64: read in one tolist

    def _record(self, row: np.ndarray, block: np.ndarray) -> None:
        g = self.game
        K.record(g.ints, g.floats, self.payoff, g.a.arrays, g.b.arrays, row, block)

    def step(self) -> None:
        """One iteration of Algorithm 2 (through the same kernel as :meth:`run`)."""
        self._play(1)
        if self.steps >= self.n_iterations:
            self.running = False

    def run(self, max_steps: int | None = None) -> dict[str, Any]:
        """Play the remaining iterations (at most ``max_steps`` in all) in one kernel call.

        Mesa's clock (``steps``, ``time`` and the next step event) moves with them. If
        other events are scheduled on the model, it steps one iteration at a time instead.
        """
        limit = self.n_iterations if max_steps is None else min(max_steps, self.n_iterations)
        k = limit - self.steps
        if self.running and k > 0:
            if not only_steps_pending(self):
                return super().run(limit)
            self._play(k)
            advance_clock(self, k)  # Mesa's clock as k calls of step() leave it
            if self.steps >= self.n_iterations:
                self.running = False
        return self.metrics()

    # -- measurements -------------------------------------------------------------------
    @property
    def payoff_b(self) -> float:
        """Player B's payoff in the last iteration (NaN before the first)."""
        return float(self.game.floats[K.F_PAYOFF_B])

    @property
    def total_payoff_b(self) -> float:
        """Player B's payoffs summed over the iterations so far."""
        return float(self.game.floats[K.F_TOTAL_B])

    @property
    def mean_payoff_b(self) -> float:
        """Running mean of player B's payoff."""
        return self.total_payoff_b / self.steps if self.steps else float("nan")

    @property
    def exploitability_empirical(self) -> float:
        """V1 + V2 (eq. 22-25) at the empirical action frequencies of both players."""
        if not self.steps:
            return float("nan")
        return self._exploitability(
            self.player_a.empirical_frequency, self.player_b.empirical_frequency
        )

    @property
    def exploitability_strategy(self) -> float:
        """V1 + V2 (eq. 22-25) at the players' current mixed strategies q."""
        return self._exploitability(self.player_a.strategy, self.player_b.strategy)

    def _exploitability(self, x: np.ndarray, y: np.ndarray) -> float:
        m, n = self.payoff.shape
        return float(
            K.exploitability(self.payoff, x, y, np.empty(m), np.empty(n), np.empty(max(m, n)))
        )

    def metrics(self) -> dict[str, Any]:
        """End-of-run summary: empirical frequencies, final strategies, payoff, exploitability."""
        out: dict[str, Any] = {
            "iterations": int(self.steps),
            "mean_payoff_b": self.mean_payoff_b,
            "game_value_b": self.solution.col_value,
            "exploitability": self.exploitability_empirical,
            "exploitability_q": self.exploitability_strategy,
        }
        for player, optimum in (
            (self.player_a, self.solution.row_strategy),
            (self.player_b, self.solution.col_strategy),
        ):
            freq, q = player.empirical_frequency, player.strategy
            for i in range(len(freq)):
                out[f"freq_{player.name}{i + 1}"] = float(freq[i])
            for i in range(len(q)):
                out[f"q_{player.name}{i + 1}"] = float(q[i])
            out[f"freq_error_{player.name}"] = float(np.abs(freq - optimum).max())
        return out


def _solution(payoff: np.ndarray) -> ZeroSumSolution:
    """The game's exact solution (a linear program, ~3 ms), solved once per payoff matrix."""
    sol = _solve(payoff.shape, payoff.tobytes())
    return ZeroSumSolution(sol.row_strategy.copy(), sol.col_strategy.copy(), sol.value)


@lru_cache(maxsize=64)
def _solve(shape: tuple[int, int], data: bytes) -> ZeroSumSolution:
    return solve_zero_sum(np.frombuffer(data).reshape(shape))
