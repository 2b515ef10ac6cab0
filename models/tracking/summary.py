"""The end-of-mission numbers of ``TargetTrackingModel.mission_metrics``, compiled."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from abm.kernels import KEEPS_RUNTIME, pairwise_sum_range
from models.tracking.layout import C_EST_X, C_EST_Y, C_TRAITS, L_CAPPED, L_LAUNCH

# ---- the end-of-mission summary, compiled ---------------------------------------------------
#: Float entries of :func:`mission_summary`'s output, in order (the model names them).
S_BEST, S_MEAN_ERR = 0, 1
S_TRAITS = 2  # mean, std of courage, fear, cooperation at 2..7
S_COHESION = 8  # means of the four cohesion measures at 8..11
S_N_CAPPED, S_N_LAUNCHED = 12, 13
N_SUMMARY = 14


@njit(cache=True, error_model="numpy", **KEEPS_RUNTIME)
def _mean_std(values, n):
    """numpy's ``mean`` and ``std`` of values[:n] to the last bit (pairwise sums of the
    values and of the squared deviations, each divided by n)."""
    if n == 0:
        return math.nan, math.nan
    mean = pairwise_sum_range(values, 0, n) / n
    sq = np.empty(n)
    for i in range(n):
        d = values[i] - mean
        sq[i] = d * d
    return mean, math.sqrt(pairwise_sum_range(sq, 0, n) / n)


@njit(cache=True, error_model="numpy", **KEEPS_RUNTIME)
def mission_summary(table, log, shot_traits, shots, n_shots, tx, ty, rows, active, cohesion, out):
    """The end-of-mission numbers of ``TargetTrackingModel.mission_metrics`` into ``out``
    (S_* entries), as its numpy code computed them: the shots' location errors |estimate -
    target| (their best and mean), the mean and standard deviation of each trait over the
    launched robots (the traits logged with a shot, else the current ones), the mean of each
    cohesion column over the collections with two robots or more out (the collector's model
    ``rows``, read in place: ``active`` the index of its n_active column, ``cohesion`` those
    of the four cohesion columns), the capped and launched counts."""
    errors = np.empty(max(n_shots, 1))
    best = math.inf
    for s in range(n_shots):
        i = shots[s, 0]
        e = math.hypot(table[i, C_EST_X] - tx, table[i, C_EST_Y] - ty)  # abs of a complex
        errors[s] = e
        best = min(best, e)
    out[S_BEST] = best if n_shots else math.nan
    out[S_MEAN_ERR] = pairwise_sum_range(errors, 0, n_shots) / n_shots if n_shots else math.nan
    n = table.shape[0]
    col = np.empty(n)
    for k in range(3):
        m = 0
        for i in range(n):
            if log[i, L_LAUNCH] >= 0:
                logged = not math.isnan(shot_traits[i, 0])
                col[m] = shot_traits[i, k] if logged else table[i, C_TRAITS + k]
                m += 1
        out[S_TRAITS + 2 * k], out[S_TRAITS + 2 * k + 1] = _mean_std(col, m)
    n_rows = rows.shape[0]
    vals = np.empty(max(n_rows, 1))
    for c in range(cohesion.shape[0]):
        j = cohesion[c]
        m = 0
        for r in range(n_rows):
            if rows[r, active] >= 2:
                vals[m] = rows[r, j]
                m += 1
        out[S_COHESION + c] = pairwise_sum_range(vals, 0, m) / m if m else math.nan
    capped = 0
    launched = 0
    for i in range(n):
        capped += log[i, L_CAPPED]
        launched += log[i, L_LAUNCH] >= 0
    out[S_N_CAPPED] = capped
    out[S_N_LAUNCHED] = launched
