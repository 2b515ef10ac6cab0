"""The test of a reading against the paper's numbers, block by block: the moderated variances,
the block's F / chi-square test, the paper's noise per reading, the multivariate-t predictive
density and P(truth), and the numbers' correlation (Ledoit-Wolf)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pandas as pd

from abm.studies.explore.spec import ExploreSpec, Target

ALPHA = 0.05
CONSISTENT, REJECTED = "consistent", "rejected"
#: the verdict of a table one of whose metrics a reading never measured (NaN, inf or not a
#: number in every run): neither consistent nor rejected; the reading is left unranked
UNRANKED = "unranked"
#: an effective degrees of freedom above this is taken as infinite (the chi-square limit)
_NU_INFINITE = 1e7


def dependent_dropped(spec: ExploreSpec, targets: Sequence[Target] | None = None) -> list[str]:
    """The labels the test leaves out: the last label of each of the spec's declared
    ``dependent`` groups (numbers that sum to a constant on every run) among ``targets``
    (default: the spec's), one per group; every other published number is kept."""
    present = {t.label for t in (spec.targets if targets is None else targets)}
    out = []
    for group in spec.dependent:
        kept = [g for g in group if g in present]
        if len(kept) == len(group):
            out.append(kept[-1])
    return out


def variance_prior(s2: np.ndarray, dof: np.ndarray) -> tuple[float, float]:
    """The scaled inverse-chi-square prior ``(d0, s0^2)`` of one number's variance over the
    readings, fitted by moments of the log sample variances ``s2`` (each on ``dof`` degrees
    of freedom; Smyth 2004, limma's ``fitFDist``): ``d0 = 0`` (no pooling) when fewer than
    three readings have a positive variance, ``inf`` (one variance for all) when the log
    variances spread no more than sampling alone would. Readings with very different scales
    give a wide spread, so a small ``d0``: each keeps its own variance."""
    from scipy.special import digamma, polygamma

    ok = (dof > 0) & (s2 > 0) & np.isfinite(s2)
    if ok.sum() < 3:
        return 0.0, 0.0
    s2, dof = s2[ok], dof[ok].astype(float)
    e = np.log(s2) - digamma(dof / 2) + np.log(dof / 2)
    excess = e.var(ddof=1) - float(np.mean(polygamma(1, dof / 2)))
    if excess <= 0:
        return math.inf, float(np.exp(e.mean()))
    d0 = 2 * _trigamma_inverse(excess)
    return d0, float(np.exp(e.mean() + digamma(d0 / 2) - np.log(d0 / 2)))


def _trigamma_inverse(x: float) -> float:
    """The y with trigamma(y) = x (Newton's method, as limma's ``trigammaInverse``)."""
    from scipy.special import polygamma

    if x > 1e7:
        return 1 / math.sqrt(x)
    if x < 1e-6:
        return 1 / x
    y = 0.5 + 1 / x
    for _ in range(50):
        tri = float(polygamma(1, y))
        step = tri * (1 - tri / x) / float(polygamma(2, y))
        y += step
        if -step / y < 1e-8:
            break
    return y


def moderated_se(
    sd: np.ndarray, n: np.ndarray, d0: np.ndarray, s0sq: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Our standard errors from ``n`` runs of sd ``sd``, each variance moderated by its
    number's prior (``d0``, ``s0^2``, :func:`variance_prior`): ``s~^2 = (d0 s0^2 +
    (n - 1) sd^2) / (d0 + n - 1)`` on ``d0 + n - 1`` degrees of freedom (Smyth 2004), and
    ``se = s~ / sqrt(n)``; one run or none: 0 on 0 degrees of freedom (the paper's error
    alone counts). Returns ``(se, dof)``."""
    n = np.asarray(n, dtype=float)
    d = np.maximum(n - 1, 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        pooled = np.where(
            np.isinf(d0),
            s0sq,
            (d0 * s0sq + d * np.nan_to_num(sd) ** 2) / np.maximum(d0 + d, 1e-300),
        )
        se = np.where(n > 1, np.sqrt(pooled / np.maximum(n, 1)), 0.0)
    return se, np.where(n > 1, d + d0, 0.0)


def block_test(
    d: np.ndarray,
    se_paper: np.ndarray,
    se_ours: np.ndarray,
    corr: np.ndarray,
    dof: np.ndarray,
    dof_paper: float = math.inf,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The test of one block of ``k`` numbers measured on the same runs, vectorised over
    leading axes: ``d`` (..., k) our means minus the paper's, ``se_paper`` (k,) or (..., k)
    the known part of the paper's error, ``se_ours``
    (..., k) our standard errors, whose variances are estimated with ``dof`` (...) degrees
    of freedom (``n - 1`` from ``n`` runs; more when moderated, :func:`moderated_se`),
    ``corr`` (k, k) both sides' correlation. Returns ``(stat, chi2, nu)``.

    ``stat = d' V^-1 d`` with ``V = Dp C Dp + Do C Do`` (the Hotelling-type statistic of
    two noisy sides). The paper's covariance is taken as known; ours is estimated, so
    ``stat / k`` is referred to ``F(k, nu)``, ``nu`` the Satterthwaite-type degrees of
    freedom of the estimated ``V`` (Krishnamoorthy & Yu 2004, with ``dof`` for the
    Wishart's): ``nu = k (k + 1) dof / (tr(A^2) + tr(A)^2)``, ``A = Do C Do V^-1``; ``nu``
    is ``dof`` when our noise is all of ``V`` and infinite (the chi-square) when it is none
    of it. ``dof_paper`` (finite: the paper's se estimated, e.g. an sd over its runs) adds
    the paper's Wishart term, ``(tr(B^2) + tr(B)^2) / dof_paper`` with ``B = Dp C Dp
    V^-1``, to the denominator, as Krishnamoorthy and Yu's two-sample statistic counts
    both samples. ``chi2`` is the chi-square with ``k`` degrees
    of freedom of the same p-value (so blocks and tables add), ``stat`` where that p
    underflows to 0."""
    from abm.core.distributions import chi2_isf, chi2_sf, f_sf

    k = d.shape[-1]
    se_paper = np.asarray(se_paper, dtype=float)
    vp = corr * (se_paper[..., :, None] * se_paper[..., None, :])
    vo = corr * (se_ours[..., :, None] * se_ours[..., None, :])
    v = vp + vo
    good = np.isfinite(d).all(axis=-1)
    stat = np.full(d.shape[:-1], math.inf)
    nu = np.full(d.shape[:-1], math.inf)
    if good.any():
        full = (*d.shape[:-1], k, k)
        dg, vg, vog = d[good], np.broadcast_to(v, full)[good], np.broadcast_to(vo, full)[good]
        stat[good] = np.einsum("...i,...i->...", dg, np.linalg.solve(vg, dg[..., None])[..., 0])
        b = np.linalg.solve(vg, vog)  # V^-1 Do C Do: the spectrum of A
        tr = np.trace(b, axis1=-2, axis2=-1)
        tr2 = np.einsum("...ij,...ji->...", b, b)
        df = np.broadcast_to(np.asarray(dof, dtype=float), d.shape[:-1])[good]
        with np.errstate(divide="ignore", invalid="ignore"):
            den = np.where(df > 0, (tr2 + tr**2) / df, 0.0)
        if math.isfinite(dof_paper):  # the paper's se estimated too
            bp = np.linalg.solve(vg, np.broadcast_to(vp, full)[good])
            trp = np.trace(bp, axis1=-2, axis2=-1)
            den = den + (np.einsum("...ij,...ji->...", bp, bp) + trp**2) / dof_paper
        with np.errstate(divide="ignore"):
            nu[good] = np.where(den > 0, k * (k + 1) / den, math.inf)
    finite_nu = good & (nu < _NU_INFINITE)
    p = np.where(np.isfinite(stat), chi2_sf(np.where(np.isfinite(stat), stat, 0), k), 0.0)
    if finite_nu.any():
        p[finite_nu] = f_sf(stat[finite_nu] / k, k, nu[finite_nu])
    with np.errstate(over="ignore"):
        q = np.where(p > 0, chi2_isf(np.where(p > 0, p, 1.0), k), stat)
    return stat, q, nu


def pooled_with_paper(
    targets: Sequence[Target], se_ours: np.ndarray, n: np.ndarray, dof: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Our standard errors and their degrees of freedom with the paper's own spread pooled
    in, over leading axes (..., targets) like :func:`paper_noise` takes them: ``(se, dof)``.

    A target declared as the mean of the paper's runs (``paper_runs``) whose ``se`` is
    their sd over the square root of their number (``se_dof``: Table 7's sd over its 10
    missions, 9) gives, under "reading j made the paper", a second sample of j's runs: j's
    variance is estimated from both, ``s_pool^2 = (dof s~_j^2 + se_dof (se sqrt(paper_runs))^2)
    / (dof + se_dof)`` on ``dof + se_dof`` degrees of freedom (the pooled variance of the
    two-sample t test, Student's; with ``dof = n - 1`` its statistic is that test's exactly),
    returned as ``s_pool / sqrt(n)``. Any other target, a reading with fewer than 2 runs, or
    one whose variance is fully pooled (``dof`` infinite): unchanged."""
    se_ours = np.asarray(se_ours, dtype=float)
    n = np.broadcast_to(np.asarray(n, dtype=float), se_ours.shape)
    dof = np.broadcast_to(np.asarray(dof, dtype=float), se_ours.shape)
    runs = np.array([t.paper_runs or 0 for t in targets], dtype=float)
    paper_dof = np.array([t.se_dof or 0.0 for t in targets], dtype=float)
    sd_paper = np.array([t.se for t in targets], dtype=float) * np.sqrt(runs)
    pooled = (runs > 0) & (paper_dof > 0) & (n > 1) & np.isfinite(dof)
    if not pooled.any():
        return se_ours, dof
    with np.errstate(invalid="ignore", divide="ignore"):
        s2 = (dof * se_ours**2 * n + paper_dof * sd_paper**2) / (dof + paper_dof)
        se = np.where(pooled, np.sqrt(s2 / np.maximum(n, 1)), se_ours)
    return se, np.where(pooled, dof + paper_dof, dof)


def paper_noise(
    targets: Sequence[Target], se_ours: np.ndarray, n: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Both sides' standard errors under each reading, as :func:`block_test` takes them:
    ``(se_paper, se_est)``, the paper's known part and the estimated part, over leading
    axes (..., targets) of ``se_ours`` (our moderated standard errors from ``n`` runs).

    A target declared as ``paper_runs`` runs like ours takes reading ``j``'s own noise
    (under "j made the paper" the paper's number is ``paper_runs`` runs of ``j``): both
    sides' variances come from the same moderated ``s_j^2 = se_ours^2 n``, the
    two-sample prediction ``s_j^2 (1 / n + 1 / paper_runs)`` is all estimated (on our
    variance's degrees of freedom) and only ``resolution`` is known. Any other target, and
    a reading with fewer than 2 runs: ``se`` known, ``se_ours`` estimated (as before)."""
    se_ours = np.asarray(se_ours, dtype=float)
    n = np.broadcast_to(np.asarray(n, dtype=float), se_ours.shape)
    runs = np.array([t.paper_runs or 0 for t in targets], dtype=float)
    stated = np.array([t.se for t in targets], dtype=float)
    resolution = np.array([t.resolution for t in targets], dtype=float)
    own = (runs > 0) & (n > 1)
    paper_var = se_ours**2 * n / np.maximum(runs, 1)  # s_j^2 / paper_runs
    se_est = np.where(own, np.sqrt(se_ours**2 + paper_var), se_ours)  # s_j^2 (1/n + 1/n_p)
    se_paper = np.where(own, resolution, np.broadcast_to(stated, se_ours.shape))
    return se_paper, se_est


def _paper_dof(targets: Sequence[Target], n: np.ndarray) -> np.ndarray:
    """Per target, the degrees of freedom of the paper's known part (:func:`paper_noise`):
    its ``se_dof`` where the stated se counts, infinite (known) otherwise."""
    own = np.array([t.paper_runs is not None for t in targets]) & (np.asarray(n) > 1)
    stated = np.array([math.inf if t.se_dof is None else t.se_dof for t in targets])
    return np.where(own, math.inf, stated)


def block_log_density(
    stat: np.ndarray, se_paper: np.ndarray, se_ours: np.ndarray, corr: np.ndarray, nu: np.ndarray
) -> np.ndarray:
    """The log predictive density of the paper's ``k`` numbers of one block under a reading,
    from :func:`block_test`'s ``stat = d' V^-1 d`` and ``nu`` (vectorised over leading
    axes like it): the multivariate t with ``nu`` degrees of freedom, location our means
    and scale ``V = Dp C Dp + Do C Do``, the distribution whose ``stat / k`` is the test's
    ``F(k, nu)`` (Kotz & Nadarajah 2004, eq. 1.1), the normal ``N(our means, V)`` when
    ``nu`` is infinite; ``-inf`` where ``stat`` is. Its ``log |V|`` is what a bare p-value
    leaves out: a reading whose runs spread wider explains any paper less sharply."""
    from scipy.special import gammaln

    k = corr.shape[-1]
    vp = corr * np.outer(se_paper, se_paper)
    v = vp + corr * (se_ours[..., :, None] * se_ours[..., None, :])
    logdet = np.linalg.slogdet(v)[1]
    stat, nu = np.broadcast_arrays(np.asarray(stat, float), np.asarray(nu, float))
    t = np.isfinite(nu) & (nu < _NU_INFINITE)
    n = np.where(t, nu, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):  # eq. (1.1): the multivariate t
        kernel = np.where(
            t,
            gammaln((n + k) / 2) - gammaln(n / 2) - k / 2 * np.log(n * math.pi)
            - (n + k) / 2 * np.log1p(stat / n),
            -k / 2 * math.log(2 * math.pi) - stat / 2,
        )  # fmt: skip
    return np.where(np.isfinite(stat), kernel - logdet / 2, -math.inf)


def truth_probability(log_density: np.ndarray) -> np.ndarray:
    """The posterior probability that each reading made the paper's numbers, under a
    uniform prior over the readings compared (Bayes' rule: each reading's predictive
    density of the paper's numbers over their sum, :func:`block_log_density` summed over
    the combined tables); a NaN density (an unranked reading) is not compared (0), all
    ``-inf`` gives 0 everywhere."""
    x = np.asarray(log_density, dtype=float)
    x = np.where(np.isnan(x), -math.inf, x)
    top = x.max(initial=-math.inf)
    if not np.isfinite(top):
        return np.zeros_like(x)
    w = np.exp(x - top)
    return w / w.sum()


def _metric(runs: pd.DataFrame, metric: str) -> np.ndarray:
    if metric not in runs:
        return np.full(len(runs), math.nan)
    return pd.to_numeric(runs[metric], errors="coerce").to_numpy(dtype=float)


def _correlation(values: np.ndarray, group: np.ndarray) -> np.ndarray:
    """The pooled within-``group`` correlation of the columns of ``values`` (runs x
    numbers), shrunk toward the identity by Ledoit and Wolf's (2004) estimated optimal
    intensity (the within-group residuals standardised by their pooled sd): a few runs
    give a noisy correlation whose small eigenvalues would inflate the statistic, many runs
    give it nearly unshrunk. Identity where it cannot be estimated (fewer than 2 residual
    degrees of freedom, a number without spread) or is singular even shrunk (an undeclared
    exact dependence: declare it in the spec's ``dependent``)."""
    finite = np.isfinite(values).all(axis=1)
    values, group = values[finite], group[finite]
    k = values.shape[1]
    resid = values.copy()
    labels = np.unique(group)
    for g in labels:
        resid[group == g] -= values[group == g].mean(axis=0)
    within_dof = len(values) - len(labels)
    if within_dof < 2:
        return np.eye(k)
    sd = np.sqrt((resid**2).sum(axis=0) / within_dof)
    ok = sd > 0
    corr = np.eye(k)
    if ok.sum() > 1:
        corr[np.ix_(ok, ok)] = ledoit_wolf_correlation(resid[:, ok] / sd[ok], within_dof)
    if np.linalg.eigvalsh(corr).min() < 1e-6:  # singular even shrunk: no correlation known
        return np.eye(k)
    return corr


def ledoit_wolf_correlation(z: np.ndarray, dof: int) -> np.ndarray:
    """Ledoit and Wolf's (2004) shrinkage of the sample correlation of ``z`` (centred,
    standardised rows, ``dof`` degrees of freedom) toward the identity, at their estimated
    optimal intensity (as scikit-learn's ``ledoit_wolf_shrinkage``, with ``dof`` for the
    number of rows)."""
    n, p = dof, z.shape[1]
    emp = z.T @ z / n
    mu = np.trace(emp) / p
    delta = ((emp - mu * np.eye(p)) ** 2).sum() / p
    z2 = z**2
    beta = ((z2.T @ z2).sum() / n - ((z.T @ z) ** 2).sum() / n**2) / (p * n)
    shrink = 0.0 if delta == 0 else min(beta, delta) / delta
    out = (1 - shrink) * emp + shrink * mu * np.eye(p)
    d = np.sqrt(np.diag(out))
    return out / np.outer(d, d)
