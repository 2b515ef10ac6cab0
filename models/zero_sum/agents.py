"""Players of the zero-sum game: personality traits mapped to mixed strategies (eq. 13)."""

from __future__ import annotations

from types import MappingProxyType
from typing import Any

import mesa
import numpy as np

from abm.agent import PersonalityAgent
from abm.games import pure_strategy
from models.zero_sum.kernel import (
    I_ACTION_A,
    I_OBSERVED,
    NO_ACTION,
    GameArrays,
    PlayerArrays,
    best_response,
)


class PlayerAgent(PersonalityAgent):
    """One player of Algorithm 2, a view of its row of the game's arrays.

    ``payoff`` is this player's own payoff matrix (rows: own strategies, columns: the
    opponent's), so the same best-response code serves both players: M for player A,
    -M^T for player B. ``mapping`` is the (strategies x traits) matrix A of eq. (13).
    Its traits are named ``g1``, ``g2``, ... (readable as ``player.g1``).

    The traits, strategy, belief and counts are views into the model's
    :class:`~models.zero_sum.kernel.GameArrays`, which the compiled kernel advances; the
    player itself only reads them (and renews its strategy when its traits are written).
    """

    def __init__(
        self, model: mesa.Model, *, name: str, game: GameArrays, arrays: PlayerArrays, index: int
    ) -> None:
        self._game, self._arrays, self._index = game, arrays, index
        traits = arrays.traits
        super().__init__(
            model, traits=traits, trait_names=[f"g{i + 1}" for i in range(len(traits))]
        )
        self.bind_traits(arrays.traits)
        self.name = name
        self.payoff = arrays.payoff
        self.mapping = arrays.mapping
        self.reward_map = arrays.reward_map  # eq. (14)-(15), computed once
        self.opponent: PlayerAgent | None = None

    # -- pickling ----------------------------------------------------------------------------
    def __getstate__(self) -> Any:
        # The name -> position map of the traits named here is a read-only mappingproxy,
        # which does not pickle; it follows from the names (made again on loading).
        state = super().__getstate__()
        attrs = state[0] if isinstance(state, tuple) else state
        attrs = {k: v for k, v in attrs.items() if k != "_trait_index"}
        return (attrs, state[1]) if isinstance(state, tuple) else attrs

    def __setstate__(self, state: Any) -> None:
        super().__setstate__(state)
        self._trait_index = MappingProxyType({n: i for i, n in enumerate(self.trait_names)})

    # -- views of the game's arrays --------------------------------------------------------
    @property
    def raw_strategy(self) -> np.ndarray:
        """q = A gamma (eq. 13), before clipping."""
        return self._arrays.raw_strategy

    @property
    def strategy(self) -> np.ndarray:
        """The mixed strategy played: q clipped at zero and renormalised (docs/paper-notes.md)."""
        return self._arrays.strategy

    @property
    def belief(self) -> np.ndarray:
        """Empirical frequency of the opponent's actions.  # eq. (12)"""
        return self._arrays.belief

    @property
    def seen(self) -> np.ndarray:
        """How often each opponent action was seen (belief times rounds observed); the best
        response is taken over these exact counts (ties to the lowest index)."""
        return self._arrays.seen

    @property
    def action_counts(self) -> np.ndarray:
        """How often each own strategy was played."""
        return self._arrays.action_counts

    @property
    def empirical_frequency(self) -> np.ndarray:
        """Own actions so far as frequencies (Table 3)."""
        return self._arrays.empirical_frequency

    @property
    def n_observed(self) -> int:
        """Rounds seen so far."""
        return int(self._game.ints[I_OBSERVED])

    @property
    def last_action(self) -> int | None:
        """This round's action (None before the first)."""
        action = int(self._game.ints[I_ACTION_A + self._index])
        return None if action == NO_ACTION else action

    @last_action.setter
    def last_action(self, value: int | None) -> None:
        self._game.ints[I_ACTION_A + self._index] = NO_ACTION if value is None else value

    @property
    def last_reward(self) -> float | None:
        """This round's payoff to the player (None before the first)."""
        own, other = self.last_action, self.opponent.last_action if self.opponent else None
        return None if own is None or other is None else float(self.payoff[own, other])

    @last_reward.setter
    def last_reward(self, value: float | None) -> None:
        if value is not None:
            raise AttributeError("last_reward follows from the last actions")

    # -- behaviour -----------------------------------------------------------------------
    def set_traits(self, value: np.ndarray) -> None:
        """Replace the traits and recompute the strategy they map to (eq. 13)."""
        super().set_traits(value)
        self._arrays.refresh_strategy()

    def best_response(self) -> np.ndarray:
        """Pure best response to the empirical frequency of the opponent.  # eq. (10)-(11)"""
        m, n = self.payoff.shape
        index = best_response(self.payoff, self.seen, np.empty(m), np.empty(n))
        return pure_strategy(self.payoff.shape[0], index)
