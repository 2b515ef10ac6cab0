"""Personality-trait vectors and their adaptation laws (Givigi & Schwartz, sec. 3 and 4.3).

Every function here works on the last axis, so the same call updates one robot's trait
vector of shape ``(n,)`` or a whole swarm's ``(N, n)`` array at once. None of them ever
returns NaN for finite input: a zero denominator gives a zero step, a zero sum
renormalises to the uniform vector. Traits that are NaN or infinite are refused
(:func:`check_finite`, ValueError naming the entry): :func:`normalize_traits` would
otherwise turn NaN into the uniform vector and inf into ``[nan, 0, ...]``.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache

import numpy as np

from abm.core.fixedmath import gram, solve

#: Below this magnitude a denominator of eq. (26) or (45) counts as zero.
DENOMINATOR_TOL = 1e-9


def check_finite(
    values: np.ndarray,
    what: str = "traits",
    names: Sequence[str] | None = None,
    rows: str = "row",
) -> np.ndarray:
    """``values`` as a float array; ValueError naming the first NaN or infinite entry.

    The entry is named by ``names`` (one per position of the last axis, e.g. the trait
    names) or by its index, and for a 2-D array by its ``rows`` index (``row 3``). The
    check reads the values only: a finite array is returned as ``np.asarray`` gives it.
    """
    arr = np.asarray(values, dtype=float)
    if np.isfinite(arr).all():
        return arr
    index = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
    col = index[-1] if index else 0
    entry = repr(names[col]) if names is not None and col < len(names) else f"entry {col}"
    where = "".join(f"{rows} {i}, " for i in index[:-1])
    raise ValueError(f"{what} must be finite numbers; {where}{entry} is {float(arr[index])}")


def normalize_traits(gamma: np.ndarray) -> np.ndarray:
    """Clip to non-negative and scale to sum 1 along the last axis.  # eq. (4)

    A vector whose clipped entries are all zero becomes the uniform vector (the only
    point of the simplex that prefers no trait), never NaN. NaN or infinite entries are
    refused (ValueError, :func:`check_finite`).
    """
    g = np.clip(check_finite(gamma), 0.0, None)
    total = g.sum(axis=-1, keepdims=True)
    n = g.shape[-1]
    safe = np.where(total > 0, total, 1.0)
    return np.where(total > 0, g / safe, 1.0 / n)


def trait_update(gamma: np.ndarray, drift: np.ndarray, eta: float) -> np.ndarray:
    """One step of the general difference equation gamma + eta * F.  # eq. (5)"""
    return np.asarray(gamma, dtype=float) + eta * np.asarray(drift, dtype=float)


def fictitious_play_drift(gamma: np.ndarray, reward: np.ndarray) -> np.ndarray:
    """Drift F(gamma, E) = E - gamma of the zero-sum game.  # eq. (16)"""
    return np.asarray(reward, dtype=float) - np.asarray(gamma, dtype=float)


def right_pseudo_inverse(mapping: np.ndarray) -> np.ndarray:
    """A^T (A A^T)^-1 for a (strategies x traits) matrix A of full row rank.  # eq. (14)-(15)

    Precompute it once per player: then A @ (it @ beta) == beta exactly (up to rounding).
    Computed without BLAS or LAPACK (abm.fixedmath), so it has the same bits on every CPU.
    """
    a = np.asarray(mapping, dtype=float)
    return solve(gram(a), a).T


#: Mappings whose right pseudo-inverse :func:`shared_right_pseudo_inverse` keeps (least
#: recently used dropped): a sweep or a report builds thousands of models from a few.
PSEUDO_INVERSES_KEPT = 256


def shared_right_pseudo_inverse(mapping: np.ndarray) -> np.ndarray:
    """:func:`right_pseudo_inverse` solved once per process per mapping.  # eq. (14)-(15)

    Kept under a key of the mapping's shape and the bits of its float64 entries (never the
    array's identity: a mapping changed in place is a new key), at most
    :data:`PSEUDO_INVERSES_KEPT` of them; each call returns a new array (writable, the layout
    :func:`right_pseudo_inverse` gives), the same bits as solving it again.
    """
    a = np.ascontiguousarray(mapping, dtype=float)
    return _kept_pseudo_inverse(a.shape, a.tobytes()).copy(order="K")


@lru_cache(maxsize=PSEUDO_INVERSES_KEPT)
def _kept_pseudo_inverse(shape: tuple[int, ...], data: bytes) -> np.ndarray:
    solved = right_pseudo_inverse(np.frombuffer(data).reshape(shape))
    solved.flags.writeable = False
    return solved


def pseudo_inverse_reward(mapping: np.ndarray, best_response: np.ndarray) -> np.ndarray:
    """Trait rewards E = A^T (A A^T)^-1 beta for a best response beta.  # eq. (14)-(15)

    ``mapping`` is the (strategies x traits) matrix A of eq. (13), of full row rank.
    """
    return right_pseudo_inverse(mapping) @ np.asarray(best_response, dtype=float)


def relative_reward_step(
    delta_reward: np.ndarray, *, tol: float = DENOMINATOR_TOL, clip: float | None = None
) -> np.ndarray:
    """Step Delta gamma_i = Delta E_i / sum_j Delta E_j.  # eq. (26)

    ``delta_reward`` holds the change of each trait's reward since the last step. Where
    ``|sum_j Delta E_j| < tol`` the step is zero (no information, no move). ``clip``
    bounds each component to ``[-clip, clip]``: a denominator near zero otherwise
    produces steps of any size.
    """
    return delta_over_reward_step(delta_reward, delta_reward, tol=tol, clip=clip)


def delta_over_reward_step(
    delta_reward: np.ndarray,
    reward: np.ndarray,
    *,
    tol: float = DENOMINATOR_TOL,
    clip: float | None = None,
) -> np.ndarray:
    """Step Delta gamma_i = Delta E_i / sum_j E_j.  # eq. (45)

    Eq. (45) of Definition 4 divides the change of each reward by the sum of the rewards
    themselves (eq. 26 divides by the sum of the changes). Same zero-denominator and
    clipping rules as :func:`relative_reward_step`.
    """
    d = np.asarray(delta_reward, dtype=float)
    den = np.asarray(reward, dtype=float).sum(axis=-1, keepdims=True)
    ok = np.abs(den) >= tol
    out = np.where(ok, d / np.where(ok, den, 1.0), 0.0)
    return np.clip(out, -clip, clip) if clip is not None else out


def adapt_traits(
    gamma: np.ndarray, step: np.ndarray, eta: float, *, normalize: bool = True
) -> np.ndarray:
    """Adaptation law gamma(t) = gamma(t-1) + eta * Delta gamma(t).  # eq. (27) / (44)

    With ``normalize`` the result is clipped at zero and renormalised (eq. 4).
    """
    out = trait_update(gamma, step, eta)
    return normalize_traits(out) if normalize else out
