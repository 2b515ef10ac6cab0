"""Action choice: the Boltzmann ("randomized strategy") rule and sampling helpers (eq. 28).

The functions work on the last axis; :class:`BoltzmannRule` and :class:`LogisticRule`
hold ``k`` and ``T`` once (validated once, the same way for every form) for a model
that draws many actions.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from abm.core.validation import check_number


def check_boltzmann(k: float, temperature: float) -> float:
    """Validate ``k > 0`` and ``temperature > 0``; return the exponent scale ln(k) / T."""
    k = check_number("k", k, low=0, low_inclusive=False)
    temperature = check_number("temperature", temperature, low=0, low_inclusive=False)
    return math.log(k) / temperature


def boltzmann_probabilities(
    utilities: np.ndarray, *, k: float = math.e, temperature: float = 1.0
) -> np.ndarray:
    """P(a_i) = k^(U_i/T) / sum_j k^(U_j/T) along the last axis.  # eq. (28)

    ``k > 1`` favours exploitation, ``T`` scales exploration; the paper uses k = e, T = 1.
    Computed as a softmax of ``U ln(k) / T`` shifted by its maximum, so any finite
    utilities give finite probabilities.
    """
    return _softmax(utilities, check_boltzmann(k, temperature))


def _softmax(utilities: np.ndarray, scale: float) -> np.ndarray:
    z = np.asarray(utilities, dtype=float) * scale
    z = z - z.max(axis=-1, keepdims=True)
    w = np.exp(z)
    return w / w.sum(axis=-1, keepdims=True)


def two_action_probability(
    u_first: np.ndarray, u_second: np.ndarray, *, k: float = math.e, temperature: float = 1.0
) -> np.ndarray:
    """P(first of two actions) = 1 / (1 + k^((U2 - U1)/T)).  # eq. (28) with m = 2, eq. (32)/(43)

    Vectorised over any array shape; the logistic form never overflows.
    """
    return _logistic(u_first, u_second, check_boltzmann(k, temperature))


def _logistic(u_first: np.ndarray, u_second: np.ndarray, scale: float) -> np.ndarray:
    d = (np.asarray(u_first, dtype=float) - np.asarray(u_second, dtype=float)) * scale
    return 0.5 * (1.0 + np.tanh(0.5 * d))


def boltzmann_choice(
    rng: np.random.Generator,
    utilities: np.ndarray,
    *,
    k: float = math.e,
    temperature: float = 1.0,
) -> int:
    """Draw one action index with the probabilities of eq. (28).  # eq. (28)"""
    return sample_index(rng, boltzmann_probabilities(utilities, k=k, temperature=temperature))


def as_distribution(weights: np.ndarray) -> np.ndarray:
    """Clip a weight vector at zero and renormalise it into a probability vector.

    All-zero (or all-negative) weights give the uniform distribution.
    """
    w = np.clip(np.asarray(weights, dtype=float), 0.0, None)
    total = w.sum(axis=-1, keepdims=True)
    n = w.shape[-1]
    return np.where(total > 0, w / np.where(total > 0, total, 1.0), 1.0 / n)


def sample_index(rng: np.random.Generator, probabilities: np.ndarray) -> int:
    """Draw one index from a probability vector with the given generator (inverse CDF)."""
    cdf = np.cumsum(probabilities)
    u = rng.random() * cdf[-1]
    return int(min(np.searchsorted(cdf, u, side="right"), len(cdf) - 1))


class BoltzmannRule:
    """The Boltzmann choice rule of eq. (28) with fixed ``k`` and ``T``, over m actions.

    ``rule.probabilities(U)`` works on the last axis of any array of utilities;
    ``rule.choose(rng, U)`` draws one action index for a ``(m,)`` vector, and
    ``rule.choose_many(rng, U)`` one per row of an ``(N, m)`` array.
    """

    def __init__(self, *, k: float = math.e, temperature: float = 1.0) -> None:
        self.scale = check_boltzmann(k, temperature)
        self.k, self.temperature = float(k), float(temperature)

    def probabilities(self, utilities: np.ndarray) -> np.ndarray:
        """P(a_i) = k^(U_i/T) / sum_j k^(U_j/T).  # eq. (28)"""
        return _softmax(utilities, self.scale)

    def choose(self, rng: np.random.Generator, utilities: np.ndarray) -> int:
        """One action index drawn with the probabilities of eq. (28)."""
        return sample_index(rng, self.probabilities(utilities))

    def choose_many(
        self, rng: np.random.Generator, utilities: np.ndarray, *, where: np.ndarray | None = None
    ) -> np.ndarray:
        """One action index per row of ``(N, m)`` utilities (one uniform draw per row, in
        row order: the draws of N calls of :meth:`choose`).

        ``where`` (bool per row) limits the choice to those rows: only they draw, the
        others get -1 (e.g. the agents still active in a swarm's arrays).
        """
        utilities = np.asarray(utilities, dtype=float)
        if where is not None:
            where = np.asarray(where, dtype=bool)
            if where.shape != utilities.shape[:1]:
                raise ValueError(
                    f"where must have one flag per row ({utilities.shape[0]}); "
                    f"got shape {where.shape}"
                )
            out = np.full(utilities.shape[0], -1, dtype=np.int64)
            out[where] = self.choose_many(rng, utilities[where])
            return out
        cdf = np.cumsum(self.probabilities(utilities), axis=-1)
        u = rng.random(cdf.shape[0]) * cdf[:, -1]
        idx = (cdf <= u[:, None]).sum(axis=-1)
        return np.minimum(idx, cdf.shape[-1] - 1)


class LogisticRule:
    """Eq. (28) for two actions: P(first) = 1 / (1 + k^((U2 - U1)/T)).  # eq. (32)/(43)

    ``rule.choose(rng, u_first, u_second)`` returns 0 (the first action) with that
    probability, else 1, from one ``rng.random()`` per call (per element for arrays).
    """

    def __init__(self, *, k: float = math.e, temperature: float = 1.0) -> None:
        self.scale = check_boltzmann(k, temperature)
        self.k, self.temperature = float(k), float(temperature)

    def probability(self, u_first: np.ndarray, u_second: np.ndarray) -> np.ndarray:
        """P(first of two actions).  # eq. (28) with m = 2"""
        return _logistic(u_first, u_second, self.scale)

    def choose(self, rng: np.random.Generator, u_first: Any, u_second: Any) -> Any:
        """0 (first action) with :meth:`probability`, else 1."""
        p = self.probability(u_first, u_second)
        if np.ndim(p) == 0:
            return 0 if rng.random() < p else 1
        return np.where(rng.random(np.shape(p)) < p, 0, 1)
