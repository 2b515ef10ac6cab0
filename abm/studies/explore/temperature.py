"""P(truth)'s temperature (:func:`temperature`): the one-run blocks' densities raised to
the power that best predicts our own held-out runs (Gruenwald 2012's SafeBayes), every
held-out run of a condition scored at once (:func:`_blup_rows`)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

from abm.studies.explore.statistic import block_log_density, block_test

if TYPE_CHECKING:
    from abm.studies.explore.posterior import _Prepared

#: the smallest temperature :func:`temperature` fits
MIN_TEMPERATURE = 0.01


def one_run_blocks(prep: _Prepared) -> list[tuple[list[int], np.ndarray, int]]:
    """The combined tables' blocks of one-run numbers (``paper_runs=1``, se not estimated),
    ``(kept, corr, condition)``: a held-out run of ours has their shape."""
    out = []
    for table in prep.combined:
        for kept, corr in prep.blocks[table]:
            ts = [prep.targets[i] for i in kept]
            if all(t.paper_runs == 1 and t.se_dof is None for t in ts):
                out.append((kept, corr, prep.conditions.index(dict(ts[0].condition))))
    return out


def temperature(
    prep: _Prepared,
    blocks: list[tuple[list[int], np.ndarray, int]],
    means: np.ndarray,
    se: np.ndarray,
    dof: np.ndarray,
    n_of: np.ndarray,
    ranked: np.ndarray,
    effects: Mapping[int, tuple[np.ndarray, np.ndarray, float]],
) -> float:
    """The temperature ``lambda`` in [MIN_TEMPERATURE, 1] of the one-run blocks' densities
    (``P(truth) ~ f^lambda``; Gruenwald 2012's SafeBayes): each run of a ranked reading held
    out as a one-run paper (its reading downdated to its other runs, the reading posterior's
    BLUP with the effects held), ``lambda`` maximising the mean log probability of the
    held-out run's own reading (concave; capped at 1). docs/explore-test.md, "P(truth)
    tempered by our held-out runs"."""
    from scipy.optimize import minimize_scalar

    targets = prep.targets
    res = np.array([t.resolution for t in targets], dtype=float)
    d0 = np.broadcast_to(prep.d0, means.shape[-1:])
    s0sq = np.broadcast_to(prep.s0sq, means.shape[-1:])
    s2_all = se**2 * n_of  # each reading's moderated variance of one run
    by_cond: dict[int, list[tuple[list[int], np.ndarray]]] = {}
    for kept, corr, c in blocks:
        by_cond.setdefault(c, []).append((kept, corr))
    scores: list[np.ndarray] = []
    owners: list[int] = []
    for c, cblocks in by_cond.items():
        idx = sorted({i for kept, _ in cblocks for i in kept})
        cols = np.column_stack([prep.metric(targets[i].metric) for i in idx])
        # compared: the ranked readings with a variance of their own on every number here
        compared = ranked & (n_of[:, idx] >= 2).all(axis=1)
        held: list[tuple[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
        for j in np.flatnonzero(compared):
            runs = cols[prep.rows(int(j), c)]
            if len(runs) < 2:
                continue
            for h in range(len(runs)):
                rest, x = np.delete(runs, h, axis=0), runs[h]
                if not np.isfinite(x).all():
                    continue
                n1 = np.isfinite(rest).sum(axis=0).astype(float)
                with np.errstate(invalid="ignore", divide="ignore"):
                    m1 = np.nanmean(np.where(np.isfinite(rest), rest, np.nan), axis=0)
                    ss = np.nansum((rest - m1) ** 2 * np.isfinite(rest), axis=0)
                dd = np.where(np.isinf(d0[idx]), math.inf, d0[idx] + n1 - 1)
                with np.errstate(invalid="ignore", divide="ignore"):
                    v1 = np.where(np.isinf(d0[idx]), s0sq[idx], (d0[idx] * s0sq[idx] + ss) / dd)
                if not (np.isfinite(m1).all() and (n1 >= 1).all() and (dd > 0).all()):
                    continue  # one run left and no variance prior: no predictive
                held.append((int(j), x, m1, v1, n1, dd))
        if not held:
            continue
        # every held-out run of this condition at once (axis 0): its reading j downdated
        rows_j = np.array([j for j, *_ in held])
        at = (np.arange(len(held))[:, None], rows_j[:, None], np.array(idx)[None, :])
        x_all = np.array([x for _, x, *_ in held])
        mj = np.repeat(means[None], len(held), axis=0)
        s2j = np.repeat(s2_all[None], len(held), axis=0)
        se_j = np.repeat(se[None], len(held), axis=0)
        dof_j = np.repeat(dof[None], len(held), axis=0)
        mj[at] = np.array([m1 for *_, m1, _, _, _ in held])
        v1s = np.array([v1 for *_, v1, _, _ in held])
        s2j[at] = v1s
        se_j[at] = np.sqrt(v1s / np.array([n1 for *_, n1, _ in held]))
        dof_j[at] = np.array([dd for *_, dd in held])
        pm, ps = mj.copy(), se_j.copy()
        for i in idx:
            if i in effects:
                sel, k, scale = effects[i]
                pm[:, sel, i], ps[:, sel, i] = _blup_rows(
                    mj[:, sel, i], se_j[:, sel, i] ** 2, k, scale
                )
        total = np.zeros((len(held), len(means)))
        for kept, corr in cblocks:
            pos = [idx.index(i) for i in kept]
            est = np.sqrt(ps[:, :, kept] ** 2 + s2j[:, :, kept])  # predictive_se, one run
            d = pm[:, :, kept] - x_all[:, None, pos]
            stat, _, nu = block_test(d, res[kept], est, corr, dof_j[:, :, kept].min(axis=2))
            total += block_log_density(stat, res[kept], est, corr, nu)
        for r, j in enumerate(rows_j):
            if np.isfinite(total[r, j]):
                scores.append(np.where(compared, total[r], -math.inf))
                owners.append(int(j))
    if not scores:
        return 1.0
    f = np.array(scores)
    own = f[np.arange(len(f)), owners]

    def loss(lam: float) -> float:  # minus the mean log probability of the own reading
        z = lam * f
        top = z.max(axis=1)
        lse = top + np.log(np.exp(z - top[:, None]).sum(axis=1))
        return float(np.mean(lse - lam * own))

    if loss(1.0) <= loss(1.0 - 1e-6):  # still improving at 1: the densities are right
        return 1.0
    fit = minimize_scalar(loss, bounds=(MIN_TEMPERATURE, 1.0), method="bounded")
    return float(fit.x)


def _blup_rows(
    m: np.ndarray, s2: np.ndarray, k: np.ndarray, scale: float
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`~abm.studies.explore.posterior._blup` of each row of ``m`` and ``s2`` (same
    ``k``), the same bits row by row: the inverses stacked (LAPACK per matrix, as one at a
    time), each row's two BLAS products (``1 . w`` and ``S P m``) called on its own."""
    rows, n = m.shape
    one = np.ones(n)
    diag = np.zeros((rows, n, n))
    diag[:, np.arange(n), np.arange(n)] = s2
    mi = np.linalg.inv(k + diag + 1e-12 * scale * np.eye(n))
    w = mi @ one
    den = np.array([one @ w[r] for r in range(rows)])
    p = mi - (w[:, :, None] * w[:, None, :]) / den[:, None, None]
    sp = s2[:, :, None] * p
    var = np.clip(s2 - s2**2 * np.diagonal(p, axis1=1, axis2=2), 0, None)
    return m - np.array([sp[r] @ m[r] for r in range(rows)]), np.sqrt(var)
