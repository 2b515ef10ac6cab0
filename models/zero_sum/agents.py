"""Players of the zero-sum game: personality traits mapped to mixed strategies (eq. 13)."""

from __future__ import annotations

import mesa
import numpy as np

from abm.agent import PersonalityAgent
from abm.choice import as_distribution, sample_index
from abm.games import best_response_row, pure_strategy
from abm.traits import right_pseudo_inverse


class PlayerAgent(PersonalityAgent):
    """One player of Algorithm 2.

    ``payoff`` is this player's own payoff matrix (rows: own strategies, columns: the
    opponent's), so the same best-response code serves both players: M for player A,
    -M^T for player B. ``mapping`` is the (strategies x traits) matrix A of eq. (13).
    Its traits are named ``g1``, ``g2``, ... (readable as ``player.g1``).
    """

    def __init__(
        self,
        model: mesa.Model,
        *,
        name: str,
        payoff: np.ndarray,
        mapping: np.ndarray,
        traits: np.ndarray,
    ) -> None:
        super().__init__(
            model, traits=traits, trait_names=[f"g{i + 1}" for i in range(len(traits))]
        )
        self.name = name
        self.payoff = payoff
        self.mapping = mapping
        self.reward_map = right_pseudo_inverse(mapping)  # eq. (14)-(15), computed once
        n_own, n_opp = payoff.shape
        self.belief = np.zeros(n_opp)  # empirical frequency of the opponent, eq. (12)
        self.action_counts = np.zeros(n_own)
        self.n_observed = 0
        self.empirical_frequency = np.zeros(n_own)  # own actions so far (Table 3)
        self.opponent: PlayerAgent | None = None
        self._refresh_strategy()

    def _refresh_strategy(self) -> None:
        # q = A gamma need not be a probability vector; the strategy played is q
        # clipped at zero and renormalised (docs/paper-notes.md).
        self.raw_strategy = self.mapping @ self.traits  # eq. (13)
        self.strategy = as_distribution(self.raw_strategy)

    def set_traits(self, value: np.ndarray) -> None:
        """Replace the traits and recompute the strategy they map to."""
        super().set_traits(value)
        self._refresh_strategy()

    def choose(self) -> None:
        """Draw this round's action from the current strategy (Algorithm 2, lines 8-9)."""
        self.last_action = sample_index(self.model.rng, self.strategy)

    def best_response(self) -> np.ndarray:
        """Pure best response to the empirical frequency of the opponent.  # eq. (10)-(11)"""
        return best_response_row(self.payoff, self.belief)

    def update_traits(self) -> None:
        """gamma += eta (A^T (A A^T)^-1 beta - gamma).  # eq. (5) with (14)-(16)"""
        reward = self.reward_map @ self.best_response()  # eq. (14)-(15)
        self.adapt(self.model.law, reward)  # eq. (5) with the drift of eq. (16)

    def observe(self) -> None:
        """Running average of the opponent's actions.  # eq. (12)"""
        opp = self.opponent
        self.n_observed += 1
        vertex = pure_strategy(self.belief.shape[0], opp.last_action)
        self.belief += (vertex - self.belief) / self.n_observed
        self.action_counts[self.last_action] += 1
        self.empirical_frequency = self.action_counts / self.n_observed
        self.last_reward = float(self.payoff[self.last_action, opp.last_action])
