"""The chi-square and F tail probabilities a test needs, from :mod:`scipy.special`.

They are the values :mod:`scipy.stats` gives, to the bit: its ``chi2.sf``, ``chi2.isf`` and
``f.sf`` are these very functions (``chdtrc``, ``chdtri``, ``fdtrc``) behind its argument
checks, which are repeated here (NaN for degrees of freedom <= 0, the support's ends).
Importing :mod:`scipy.stats` costs 0.7-0.9 s of CPU (its distributions' docstrings are
assembled at import), more than the scoring of a small study; :mod:`scipy.special` is
already imported with Mesa (docs/performance.md, "Studies against a plain loop").
"""

from __future__ import annotations

import math

import numpy as np
from scipy import special


def _out(a: np.ndarray) -> np.ndarray | np.float64:
    return a[()]  # a 0-d result as a numpy scalar, as scipy.stats returns it


def _support(x: np.ndarray, p: np.ndarray) -> np.ndarray:
    """An upper tail on [0, inf): 1 at and below 0, 0 at inf, NaN at NaN, else ``p``."""
    return np.where(x <= 0, 1.0, np.where(x == np.inf, 0.0, np.where(np.isnan(x), np.nan, p)))


def chi2_sf(x, df):
    """P(X >= x) for X ~ chi-square(df): 1 at and below 0, NaN for df <= 0."""
    x, df = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(df, dtype=float))
    with np.errstate(invalid="ignore"):
        p = special.chdtrc(df, np.where(x > 0, x, 1.0))
    return _out(np.where(df > 0, _support(x, p), np.nan))


def chi2_sf_one(x: float, df: float) -> float:
    """:func:`chi2_sf` of one number as a float, without the array checks (a few us
    against 20-50: a calibration scores every particle with it)."""
    if df != df or df <= 0 or x != x:
        return math.nan
    if x <= 0:
        return 1.0
    return 0.0 if x == math.inf else float(special.chdtrc(df, x))


def chi2_isf(q, df):
    """The x with P(X >= x) = q for X ~ chi-square(df): inf at q = 0, 0 at q = 1, NaN for q
    outside [0, 1] or df <= 0."""
    q, df = np.broadcast_arrays(np.asarray(q, dtype=float), np.asarray(df, dtype=float))
    inside = (q > 0) & (q < 1)
    with np.errstate(invalid="ignore"):
        x = special.chdtri(df, np.where(inside, q, 0.5))
    x = np.where(inside, x, np.where(q == 0, np.inf, np.where(q == 1, 0.0, np.nan)))
    return _out(np.where(df > 0, x, np.nan))


def f_sf(x, dfn, dfd):
    """P(X >= x) for X ~ F(dfn, dfd): 1 at and below 0, NaN for dfn or dfd <= 0."""
    x, dfn, dfd = np.broadcast_arrays(
        np.asarray(x, dtype=float), np.asarray(dfn, dtype=float), np.asarray(dfd, dtype=float)
    )
    with np.errstate(invalid="ignore"):
        p = special.fdtrc(dfn, dfd, np.where(x > 0, x, 1.0))
    return _out(np.where((dfn > 0) & (dfd > 0), _support(x, p), np.nan))
