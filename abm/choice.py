"""Action choice: the Boltzmann ("randomized strategy") rule and sampling helpers (eq. 28)."""

from __future__ import annotations

import math

import numpy as np

from abm.validation import check_number


def boltzmann_probabilities(
    utilities: np.ndarray, *, k: float = math.e, temperature: float = 1.0
) -> np.ndarray:
    """P(a_i) = k^(U_i/T) / sum_j k^(U_j/T) along the last axis.  # eq. (28)

    ``k > 1`` favours exploitation, ``T`` scales exploration; the paper uses k = e, T = 1.
    Computed as a softmax of ``U ln(k) / T`` shifted by its maximum, so any finite
    utilities give finite probabilities.
    """
    k = check_number("k", k, low=0, low_inclusive=False)
    temperature = check_number("temperature", temperature, low=0, low_inclusive=False)
    z = np.asarray(utilities, dtype=float) * (math.log(k) / temperature)
    z = z - z.max(axis=-1, keepdims=True)
    w = np.exp(z)
    return w / w.sum(axis=-1, keepdims=True)


def two_action_probability(
    u_first: np.ndarray, u_second: np.ndarray, *, k: float = math.e, temperature: float = 1.0
) -> np.ndarray:
    """P(first of two actions) = 1 / (1 + k^((U2 - U1)/T)).  # eq. (28) with m = 2, eq. (32)/(43)

    Vectorised over any array shape; the logistic form never overflows.
    """
    scale = math.log(k) / temperature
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
