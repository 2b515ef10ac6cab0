"""Gaussian potential fields irradiated by a target and by robots (Givigi & Schwartz, Definition 4).

Every function is vectorised: ``points`` is ``(..., 2)`` and ``sources`` is ``(S, 2)``; a
per-pair function returns ``(..., S)`` (or ``(..., S, 2)`` for gradients) and a summed one
returns ``(...)`` (or ``(..., 2)``). Nothing here returns NaN for finite input.
"""

from __future__ import annotations

import math

import numpy as np

SQRT_2PI = math.sqrt(2.0 * math.pi)


def target_amplitude(sigma: float) -> float:
    """K = 100 / (sigma sqrt(2 pi)), the target's scale in Algorithm 4, step 1."""
    return 100.0 / (sigma * SQRT_2PI)


def robot_amplitude(sigma: float) -> float:
    """1 / (sigma sqrt(2 pi)), the amplitude of a robot's field."""  # eq. (38)
    return 1.0 / (sigma * SQRT_2PI)


def max_gradient_norm(amplitude: float, sigma: float) -> float:
    """Largest |grad| of one Gaussian source: amplitude e^(-1/2) / sigma, at r = sigma."""
    return amplitude * math.exp(-0.5) / sigma


def gaussian_field(
    points: np.ndarray, sources: np.ndarray, sigma: float, amplitude: float
) -> np.ndarray:
    """Field of each source at each point, shape ``(..., S)``.  # eq. (37)-(38)

    A e^(-|p - c|^2 / (2 sigma^2)) (the product of the two 1-D Gaussians of the paper).
    """
    d = np.asarray(points, dtype=float)[..., None, :] - np.asarray(sources, dtype=float)
    return amplitude * np.exp(-np.einsum("...i,...i->...", d, d) / (2.0 * sigma * sigma))


def gaussian_gradient(
    points: np.ndarray, sources: np.ndarray, sigma: float, amplitude: float
) -> np.ndarray:
    """Gradient of each source's field at each point, shape ``(..., S, 2)``.  # eq. (37)-(38)

    grad = -(p - c) / sigma^2 * field: it points uphill, towards the source, and is exactly
    zero at the source itself.
    """
    d = np.asarray(points, dtype=float)[..., None, :] - np.asarray(sources, dtype=float)
    f = amplitude * np.exp(-np.einsum("...i,...i->...", d, d) / (2.0 * sigma * sigma))
    return -d * (f / (sigma * sigma))[..., None]


def summed_gradient(
    points: np.ndarray,
    sources: np.ndarray,
    sigma: float,
    amplitude: float,
    weights: np.ndarray | None = None,
) -> np.ndarray:
    """Sum over sources of the field gradients at each point, shape ``(..., 2)``.

    ``weights`` (shape ``(S,)`` or broadcastable to ``(..., S)``) selects or scales sources:
    a robot's sum over the *other* active robots is a 0/1 weight vector.
    """
    g = gaussian_gradient(points, sources, sigma, amplitude)
    if weights is not None:
        g = g * np.asarray(weights, dtype=float)[..., None]
    return g.sum(axis=-2)


def unit_vector(v: np.ndarray) -> np.ndarray:
    """v / |v| for plane vectors ``(..., 2)``, and the zero vector where |v| = 0.  # eq. (39)-(40)

    Each vector is first divided by its largest component, so that vectors of any size,
    subnormal ones included (whose norm rounds to a single ulp), come out of unit length.
    """
    v = np.asarray(v, dtype=float)
    m = np.abs(v).max(axis=-1, keepdims=True)
    w = v / np.where(m > 0, m, 1.0)  # components in [-1, 1], the largest +-1
    n = np.hypot(w[..., 0], w[..., 1])[..., None]
    return np.where(m > 0, w / np.where(m > 0, n, 1.0), 0.0)
