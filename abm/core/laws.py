"""Adaptation laws as objects: how a swarm's traits move with its rewards (sec. 3, 4.3).

Every law works on the last axis, so one call updates one agent's ``(n,)`` traits or a
whole swarm's ``(N, n)`` array. ``law.step(traits, rewards)`` returns the new traits;
``law.update(traits, rewards)`` writes them into ``traits`` in place (a model's swarm
array, whose rows its agents view through ``PersonalityAgent.bind_traits``).

- :class:`DriftLaw`: gamma + eta F(gamma, E), the general difference equation (eq. 5)
  with the fictitious-play drift E - gamma (eq. 16) or the reward itself as drift.
- :class:`RelativeRewardLaw`: gamma + eta Delta E / sum Delta E (eq. 26, 27/44).
- :class:`RewardNormalisedLaw`: gamma + eta Delta E / sum E (eq. 45, 44).

The two reward-step laws remember each agent's previous reward (Delta E needs it), treat
a denominator below ``tol`` as no information (zero step), optionally clip each step
component to ``[-clip, clip]`` and renormalise the result (eq. 4).

Every law takes ``where=`` (the rows that received a reward this step) and ``adapt=``
(the rows whose traits may change); the other rows keep their traits, and their rewards
are not read. A NaN or infinite reward of a row that is read is refused with a ValueError
naming the law, the row and the entry (nothing is updated or remembered), and so are NaN
or infinite traits a law's drift would produce: a swarm's traits stay finite.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from abm.core.errors import UsageError
from abm.core.traits import (
    DENOMINATOR_TOL,
    adapt_traits,
    check_finite,
    delta_over_reward_step,
    fictitious_play_drift,
    normalize_traits,
    relative_reward_step,
    trait_update,
)
from abm.core.validation import check_bool, check_choice, check_number


def reward_drift(gamma: np.ndarray, reward: np.ndarray) -> np.ndarray:
    """Drift F(gamma, E) = E: the reward itself moves the traits.  # eq. (5), Algorithm 3 l. 13"""
    return np.asarray(reward, dtype=float)  # broadcast against gamma by eq. (5)


#: Named drifts F(gamma, E) for :class:`DriftLaw`.
DRIFTS: dict[str, Callable[[np.ndarray, np.ndarray], np.ndarray]] = {
    "fictitious-play": fictitious_play_drift,
    "reward": reward_drift,
}


class AdaptationLaw:
    """The common interface: ``step`` returns new traits, ``update`` writes them in place."""

    def step(self, traits: np.ndarray, rewards: np.ndarray, **kwargs: Any) -> np.ndarray:
        raise NotImplementedError

    def update(self, traits: np.ndarray, rewards: np.ndarray, **kwargs: Any) -> None:
        """Apply :meth:`step` to ``traits`` in place (a swarm's ``(N, n)`` array)."""
        traits[...] = self.step(traits, rewards, **kwargs)

    def reset(self) -> None:
        """Forget any memory of past rewards (a new run or a new game)."""

    def _check(self, values: np.ndarray, what: str, single: bool) -> None:
        """ValueError naming this law and the row (agent index) of a non-finite value."""
        check_finite(values[0] if single else values, f"{type(self).__name__}: {what}")


def _as_rows(traits: np.ndarray, rewards: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
    """Traits and rewards as ``(N, n)`` float arrays (one row for one agent's ``(n,)``
    vector), and whether the traits were one vector. Rewards of the traits' size are
    reshaped to them, others broadcast against them (eq. 5)."""
    gamma = np.asarray(traits, dtype=float)
    single = gamma.ndim == 1
    gamma2 = gamma[None, :] if single else gamma
    reward = np.asarray(rewards, dtype=float)
    if reward.size != gamma.size:
        reward = np.broadcast_to(reward, gamma.shape)
    return gamma2, reward.reshape(gamma2.shape), single


def _rows(name: str, mask: np.ndarray | None, n_rows: int) -> np.ndarray:
    """A ``where`` / ``adapt`` option as one bool per row (all rows for None)."""
    if mask is None:
        return np.ones(n_rows, dtype=bool)
    out = np.asarray(mask, dtype=bool).reshape(-1)
    if out.shape != (n_rows,):
        raise ValueError(f"{name} must have one bool per row ({n_rows}); got shape {out.shape}")
    return out


class DriftLaw(AdaptationLaw):
    """gamma(t+1) = gamma(t) + eta F(gamma(t), E(t)).  # eq. (5)

    Args:
        eta: learning rate, >= 0 (0 freezes the traits).
        drift: ``"fictitious-play"`` (F = E - gamma, eq. 16), ``"reward"`` (F = E) or a
            function ``F(gamma, E)`` working on the last axis.
        normalize: clip at zero and renormalise the result (eq. 4).

    ``step`` / ``update`` take ``where=`` and ``adapt=`` like the reward-step laws.
    """

    def __init__(
        self,
        *,
        eta: float,
        drift: str | Callable[[np.ndarray, np.ndarray], np.ndarray] = "fictitious-play",
        normalize: bool = False,
    ) -> None:
        self.eta = check_number("eta", eta, low=0)
        if isinstance(drift, str):
            drift = DRIFTS[check_choice("drift", drift, tuple(DRIFTS))]
        elif not callable(drift):
            raise UsageError(f"drift must be one of {tuple(DRIFTS)} or a function; got {drift!r}")
        self.drift = drift
        self.normalize = check_bool("normalize", normalize)

    def step(
        self,
        traits: np.ndarray,
        rewards: np.ndarray,
        *,
        where: np.ndarray | None = None,
        adapt: np.ndarray | None = None,
    ) -> np.ndarray:
        """The traits after one step with rewards ``E``.  # eq. (5)

        ``where`` (bool per row, default all) marks the rows that received a reward,
        ``adapt`` (bool per row, default all) the rows whose traits may change; rows
        outside ``where & adapt`` keep their traits and their rewards are not read (they
        may be NaN). Works on ``(n,)`` as on ``(N, n)``; ``rewards`` broadcast against
        ``traits``.
        """
        if where is None and adapt is None:  # the whole swarm: one vectorised call
            self._check(np.asarray(rewards, dtype=float), "rewards", False)
            out = trait_update(traits, self.drift(traits, rewards), self.eta)
            self._check(out, "the drifted traits", False)
            return normalize_traits(out) if self.normalize else out
        gamma2, rewards2, single = _as_rows(traits, rewards)
        n_rows = gamma2.shape[0]
        update = _rows("where", where, n_rows) & _rows("adapt", adapt, n_rows)
        out = gamma2.copy()
        if update.any():
            self._check(np.where(update[:, None], rewards2, 0.0), "rewards", single)
            moved = trait_update(out[update], self.drift(out[update], rewards2[update]), self.eta)
            full = np.zeros_like(out)
            full[update] = moved
            self._check(full, "the drifted traits", single)
            out[update] = normalize_traits(moved) if self.normalize else moved
        return out[0] if single else out


class RewardStepLaw(AdaptationLaw):
    """gamma(t) = gamma(t-1) + eta Delta gamma(t), Delta gamma from reward changes.

    Base of :class:`RelativeRewardLaw` (eq. 26) and :class:`RewardNormalisedLaw`
    (eq. 45). It keeps each row's previous reward: on a row's first reward there is no
    Delta E, so with ``skip_first`` (default) its traits stay put and only the reward is
    remembered; without it the previous reward counts as zero.

    Args:
        eta: learning rate, >= 0 (0 freezes the traits).
        tol: a denominator with ``|den| < tol`` gives a zero step.
        clip: bound each step component to ``[-clip, clip]`` (None: no bound).
        skip_first: no update on a row's first reward.
        normalize: clip at zero and renormalise after the step (eq. 4).
    """

    def __init__(
        self,
        *,
        eta: float,
        tol: float = DENOMINATOR_TOL,
        clip: float | None = None,
        skip_first: bool = True,
        normalize: bool = True,
    ) -> None:
        self.eta = check_number("eta", eta, low=0)
        self.tol = check_number("tol", tol, low=0)
        self.clip = None if clip is None else check_number("clip", clip, low=0, low_inclusive=False)
        self.skip_first = check_bool("skip_first", skip_first)
        self.normalize = check_bool("normalize", normalize)
        self.reset()

    def reset(self) -> None:
        self.previous: np.ndarray | None = None  # last reward of each row
        self.has_previous: np.ndarray | None = None  # rows that have one

    def delta_step(self, delta: np.ndarray, reward: np.ndarray) -> np.ndarray:
        """Delta gamma from the reward changes ``delta`` and the rewards ``reward``."""
        raise NotImplementedError

    def step(
        self,
        traits: np.ndarray,
        rewards: np.ndarray,
        *,
        where: np.ndarray | None = None,
        adapt: np.ndarray | None = None,
    ) -> np.ndarray:
        """New traits after the rows in ``where`` received ``rewards`` this step.

        ``where`` (bool per row, default all) marks the rows that acted: only their
        rewards are read and remembered (a NaN or infinite one is refused). ``adapt``
        (bool per row, default all) marks the rows whose traits may change (e.g. not the
        fixed courageous robots). Rows outside ``where & adapt`` keep their traits. Works
        on ``(n,)`` as on ``(N, n)``.
        """
        gamma2, rewards2, single = _as_rows(traits, rewards)
        n_rows = gamma2.shape[0]
        if self.previous is None:
            self.previous = np.zeros_like(gamma2)
            self.has_previous = np.zeros(n_rows, dtype=bool)
        elif self.previous.shape != gamma2.shape:
            raise ValueError(
                f"traits must keep the shape {self.previous.shape} between steps "
                f"(call reset() for a new swarm); got {gamma2.shape}"
            )
        acted = _rows("where", where, n_rows)
        update = acted & _rows("adapt", adapt, n_rows)
        self._check(np.where(acted[:, None], rewards2, 0.0), "rewards", single)
        if self.skip_first:
            update &= self.has_previous
        out = gamma2.copy()
        if update.any():
            reward = rewards2[update]
            delta = reward - self.previous[update]
            out[update] = adapt_traits(
                out[update], self.delta_step(delta, reward), self.eta, normalize=self.normalize
            )  # eq. (27) / (44)
        self.previous[acted] = rewards2[acted]
        self.has_previous |= acted
        return out[0] if single else out


class RelativeRewardLaw(RewardStepLaw):
    """Delta gamma_i = Delta E_i / sum_j Delta E_j, then eq. (27)/(44).  # eq. (26)"""

    def delta_step(self, delta: np.ndarray, reward: np.ndarray) -> np.ndarray:
        return relative_reward_step(delta, tol=self.tol, clip=self.clip)  # eq. (26)


class RewardNormalisedLaw(RewardStepLaw):
    """Delta gamma_i = Delta E_i / sum_j E_j, then eq. (44).  # eq. (45)"""

    def delta_step(self, delta: np.ndarray, reward: np.ndarray) -> np.ndarray:
        return delta_over_reward_step(delta, reward, tol=self.tol, clip=self.clip)  # eq. (45)
