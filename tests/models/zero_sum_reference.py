"""The zero-sum game as plain per-agent Python (the round-1 model), a reference for tests.

Each player is a Mesa agent doing its own numpy arithmetic through the framework's
functions (abm.choice, abm.games, abm.laws); the model steps them with AgentSet verbs and
collects with Mesa's own DataCollector. The compiled model (models/zero_sum) must give
exactly these trajectories and frames. The payoff and mappings come resolved and
validated from a compiled model (:meth:`ReferenceGame.like`).
"""

from __future__ import annotations

from typing import Any

import mesa
import numpy as np

from abm.agent import PersonalityAgent
from abm.choice import as_distribution, sample_index
from abm.fixedmath import matvec
from abm.games import best_response_row, exploitability, pure_strategy
from abm.laws import DriftLaw
from abm.reporters import trait_agent_reporters
from abm.traits import right_pseudo_inverse


class ReferencePlayer(PersonalityAgent):
    """One player of Algorithm 2 with its own arrays (round-1 PlayerAgent)."""

    def __init__(self, model, *, name, payoff, mapping, traits) -> None:
        super().__init__(
            model, traits=traits, trait_names=[f"g{i + 1}" for i in range(len(traits))]
        )
        self.name = name
        self.payoff = payoff
        self.mapping = mapping
        self.reward_map = right_pseudo_inverse(mapping)  # eq. (14)-(15)
        n_own, n_opp = payoff.shape
        self.belief = np.zeros(n_opp)
        self.seen = np.zeros(n_opp)  # the opponent's action counts (exact ties, eq. 10-11)
        self.action_counts = np.zeros(n_own)
        self.n_observed = 0
        self.empirical_frequency = np.zeros(n_own)
        self.opponent: ReferencePlayer | None = None
        self._refresh_strategy()

    def _refresh_strategy(self) -> None:
        self.raw_strategy = matvec(self.mapping, self.traits)  # eq. (13)
        self.strategy = as_distribution(self.raw_strategy)

    def set_traits(self, value: np.ndarray) -> None:
        super().set_traits(value)
        self._refresh_strategy()

    def choose(self) -> None:
        self.last_action = sample_index(self.model.rng, self.strategy)

    def update_traits(self) -> None:
        reward = self.reward_map @ best_response_row(self.payoff, self.seen)  # eq. (14)-(15)
        self.adapt(self.model.law, reward)  # eq. (5), (16)

    def observe(self) -> None:
        opp = self.opponent
        self.n_observed += 1
        vertex = pure_strategy(self.belief.shape[0], opp.last_action)
        self.seen[opp.last_action] += 1
        self.belief += (vertex - self.belief) / self.n_observed  # eq. (12)
        self.action_counts[self.last_action] += 1
        self.empirical_frequency = self.action_counts / self.n_observed
        self.last_reward = float(self.payoff[self.last_action, opp.last_action])


class ReferenceGame(mesa.Model):
    """Algorithm 2 stepped agent by agent, collected by mesa.DataCollector."""

    def __init__(
        self, *, payoff, mapping_a, mapping_b, eta, update_order, n_iterations, collect_every, rng
    ) -> None:
        super().__init__(rng=rng)
        self.payoff = payoff
        self.update_order = update_order
        self.n_iterations, self.collect_every = n_iterations, collect_every
        self.law = DriftLaw(eta=eta, drift="fictitious-play")
        gamma_a = self.rng.random(mapping_a.shape[1])
        gamma_b = self.rng.random(mapping_b.shape[1])
        self.player_a = ReferencePlayer(
            self, name="A", payoff=payoff, mapping=mapping_a.copy(), traits=gamma_a
        )
        self.player_b = ReferencePlayer(
            self, name="B", payoff=-payoff.T, mapping=mapping_b.copy(), traits=gamma_b
        )
        self.player_a.opponent, self.player_b.opponent = self.player_b, self.player_a
        self.payoff_b = np.nan
        self.total_payoff_b = 0.0
        reporters: dict[str, Any] = {
            "iteration": "steps",
            "payoff_b": "payoff_b",
            "mean_payoff_b": lambda m: m.total_payoff_b / m.steps if m.steps else np.nan,
            "exploitability": lambda m: (
                exploitability(
                    m.payoff, m.player_a.empirical_frequency, m.player_b.empirical_frequency
                )
                if m.steps
                else np.nan
            ),
            "exploitability_q": lambda m: exploitability(
                m.payoff, m.player_a.strategy, m.player_b.strategy
            ),
        }
        for player in (self.player_a, self.player_b):
            for i in range(player.payoff.shape[0]):
                label = f"{player.name}{i + 1}"
                reporters[f"q_{label}"] = _component(player, "strategy", i)
                reporters[f"freq_{label}"] = _component(player, "empirical_frequency", i)
        n_traits = max(mapping_a.shape[1], mapping_b.shape[1])
        agent_reporters: dict[str, Any] = {
            "player": "name",
            "action": "last_action",
            "reward": "last_reward",
            **trait_agent_reporters([f"g{i + 1}" for i in range(n_traits)]),
        }
        self.datacollector = mesa.DataCollector(
            model_reporters=reporters, agent_reporters=agent_reporters
        )
        self.datacollector.collect(self)

    @classmethod
    def like(cls, model, seed: int) -> ReferenceGame:
        """A reference game with a compiled model's resolved parameters, seeded ``seed``."""
        return cls(
            payoff=model.payoff,
            mapping_a=model.mapping_a,
            mapping_b=model.mapping_b,
            eta=model.eta,
            update_order=model.update_order,
            n_iterations=model.n_iterations,
            collect_every=model.collect_every,
            rng=seed,
        )

    def step(self) -> None:
        players = self.agents
        players.do("choose")  # lines 8-10
        self.payoff_b = float(-self.payoff[self.player_a.last_action, self.player_b.last_action])
        self.total_payoff_b += self.payoff_b  # lines 11, 15
        if self.update_order == "paper":
            players.do("update_traits")  # line 12
            players.do("observe")  # lines 13-14
        else:
            players.do("observe")
            players.do("update_traits")
        if self.steps % self.collect_every == 0 or self.steps == self.n_iterations:
            self.datacollector.collect(self)
        if self.steps >= self.n_iterations:
            self.running = False

    def run(self) -> None:
        while self.running:
            self.step()


def _component(player, attribute, index):
    def report(_model) -> float:
        return float(getattr(player, attribute)[index])

    return report
