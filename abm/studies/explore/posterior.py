"""Every reading scored against the paper's numbers from its runs: the score table
(:func:`score`), the reading posterior of a number (:func:`reading_posterior`) and P(rank 1)
by the bootstrap (:func:`rank_probability`)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from abm.core.validation import check_int
from abm.studies.explore.spec import ExploreSpec, Target, _slug
from abm.studies.explore.statistic import (
    ALPHA,
    CONSISTENT,
    REJECTED,
    UNRANKED,
    _correlation,
    _metric,
    _paper_dof,
    block_log_density,
    block_test,
    dependent_dropped,
    moderated_se,
    paper_noise,
    pooled_with_paper,
    truth_probability,
    variance_prior,
)
from abm.studies.explore.temperature import one_run_blocks, temperature


def score(
    spec: ExploreSpec,
    runs: pd.DataFrame,
    n_points: int,
    *,
    targets: Sequence[Target] | None = None,
    alpha: float = ALPHA,
) -> pd.DataFrame:
    """One row per reading, ranked best first: its choices; per number its mean
    (``<label>``), our moderated se (``se_<label>``), implausibility (``imp_<label>``) and,
    for a ``paper_runs`` target, the paper's se under the reading (``se_paper_<label>``);
    per table ``chi2_``, ``dof_``, ``p_``, ``verdict_``, ``stat_`` (raw ``d' V^-1 d``) and
    ``nu_<table>`` (:func:`block_test`); combined ``chi2``, ``dof``, ``p``, ``score`` (chi2
    / dof); ``log_density`` (:func:`block_log_density` over the combined tables),
    ``temperature`` (:func:`~abm.studies.explore.temperature.temperature`) and ``p_truth``,
    the posterior probability that the reading made the paper's numbers (uniform prior;
    sums to 1 over the ranked readings).
    A reading whose runs never measure a target's metric at its condition is **unranked**
    (its ``unranked`` column says why; that table's verdict ``"unranked"``, NaN scores, last,
    no rank). Run ``i`` of ``runs`` belongs to design point ``i % n_points``; ``targets``
    (default: the spec's) are measured under the spec's conditions (docs/explore-test.md).
    """
    from abm.core.distributions import chi2_sf

    prep = _prepare(spec, runs, n_points, targets)
    targets, reading_of, conditions = prep.targets, prep.reading_of, prep.conditions
    tables, combined, blocks = prep.tables, prep.combined, prep.blocks
    rows, ours = [], []
    for r, reading in enumerate(spec.readings()):
        row: dict[str, Any] = {"reading": r, **reading}
        means = np.full(len(targets), math.nan)
        se_ours = np.zeros(len(targets))
        n_of = np.zeros(len(targets))
        missing: dict[str, int] = {}  # metric -> runs in which it is never a number
        for i, t in enumerate(targets):
            v = prep.metric(t.metric)[prep.rows(r, conditions.index(dict(t.condition)))]
            n_runs = len(v)
            v = v[np.isfinite(v)]
            if n_runs and not len(v):
                missing[t.metric] = missing.get(t.metric, 0) + n_runs
            n_of[i] = len(v)
            if len(v):
                means[i] = float(v.mean())
            if len(v) > 1:
                se_ours[i] = float(v.std(ddof=1))  # the sd, moderated below
        se_ours, dof_ours = moderated_se(se_ours, n_of, prep.d0, prep.s0sq)
        se_test, dof_test = pooled_with_paper(targets, se_ours, n_of, dof_ours)
        se_paper, se_est = paper_noise(targets, se_test, n_of)
        dof_paper = _paper_dof(targets, n_of)
        paper = np.array([t.paper for t in targets])
        imp = np.abs(means - paper) / np.sqrt(se_paper**2 + se_est**2)
        absent = [t.metric in missing and not np.isfinite(means[i]) for i, t in enumerate(targets)]
        for i, t in enumerate(targets):
            row[t.label] = means[i]
            row[f"se_{t.label}"] = se_ours[i]
            if t.paper_runs is not None:  # the paper's se under this reading
                row[f"se_paper_{t.label}"] = math.sqrt(
                    max(se_paper[i] ** 2 + se_est[i] ** 2 - se_test[i] ** 2, 0.0)
                )
            row[f"imp_{t.label}"] = (
                imp[i] if np.isfinite(means[i]) else math.nan if absent[i] else math.inf
            )
        total, total_dof = 0.0, 0
        for table in tables:
            stat, raw, dof, nu = 0.0, 0.0, 0, math.inf
            for kept, corr in blocks[table]:
                d = means[kept] - paper[kept]
                dof += len(kept)
                b_raw, b_stat, b_nu = block_test(
                    d, se_paper[kept], se_est[kept], corr, dof_test[kept].min(),
                    float(dof_paper[kept].min()),
                )  # fmt: skip
                stat, raw, nu = stat + float(b_stat), raw + float(b_raw), min(nu, float(b_nu))
            p = float(chi2_sf(stat, dof)) if math.isfinite(stat) else 0.0
            slug = _slug(table)
            row[f"stat_{slug}"], row[f"nu_{slug}"] = raw, nu
            verdict = CONSISTENT if p >= alpha else REJECTED
            if any(a and t.table == table for a, t in zip(absent, targets, strict=True)):
                stat, p, verdict = math.nan, math.nan, UNRANKED  # not measured: not rejected
            row[f"chi2_{slug}"], row[f"dof_{slug}"], row[f"p_{slug}"] = stat, dof, p
            row[f"verdict_{slug}"] = verdict
            if table in combined:
                total, total_dof = total + stat, total_dof + dof
        row["chi2"], row["dof"] = total, total_dof
        row["p"] = float(chi2_sf(total, total_dof)) if math.isfinite(total) else 0.0
        row["score"] = total / total_dof
        row["runs"] = int((reading_of == r).sum())
        row["unranked"] = "; ".join(
            f"metric {m} missing in all {n} runs" for m, n in missing.items()
        )
        if missing:  # a metric never measured: the reading cannot be ranked (nor rejected)
            row["chi2"] = row["p"] = row["score"] = math.nan
        rows.append(row)
        ours.append((means, se_ours, dof_ours, n_of, not missing))
    df = pd.DataFrame(rows)
    density, one_run, lam = _log_densities(spec, prep, ours)
    df["log_density"], df["temperature"] = density, lam
    with np.errstate(invalid="ignore"):  # P ~ f_other f_one_run^lambda
        tempered = (
            density
            if lam == 1
            else np.where(np.isfinite(one_run), density - (1 - lam) * one_run, density)
        )
    df["p_truth"] = truth_probability(tempered)
    df = df.sort_values("score", kind="stable", ignore_index=True)
    ranked = (df["unranked"] == "").to_numpy()
    rank: Any = np.arange(1, len(df) + 1)
    if not ranked.all():  # unranked readings last, without a rank
        rank = pd.array([k if ok else pd.NA for k, ok in zip(rank, ranked, strict=True)], "Int64")
    df.insert(0, "rank", rank)
    return df


def _log_densities(
    spec: ExploreSpec,
    prep: _Prepared,
    ours: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool]],
) -> tuple[np.ndarray, np.ndarray, float]:
    """Per reading (NaN: unranked), the paper's predictive log density over the combined
    tables, means and sd from :func:`reading_posterior`, noise as in the test
    (:func:`block_test`); returns ``(density, its one-run blocks' part, their temperature)``."""
    means = np.array([m for m, *_ in ours])
    se = np.array([s for _, s, *_ in ours])
    dof = np.array([d for _, _, d, *_ in ours])
    n_of = np.array([n for *_, n, _ in ours])
    ranked = np.array([ok for *_, ok in ours])
    readings = spec.readings()
    post_m, post_se = means.copy(), se.copy()
    effects: dict[int, tuple[np.ndarray, np.ndarray, float]] = {}
    for i in range(len(prep.targets)):
        sel = ranked & np.isfinite(means[:, i])
        if sel.sum() >= 3:
            rows = [readings[r] for r in np.flatnonzero(sel)]
            post_m[sel, i], post_se[sel, i], k, scale = reading_posterior(
                means[sel, i], se[sel, i], rows, with_effects=True
            )
            if k is not None:
                effects[i] = (sel, k, scale)
    targets = prep.targets
    paper = np.array([t.paper for t in targets])
    one_run = one_run_blocks(prep)
    out, part = np.zeros(len(ours)), np.zeros(len(ours))
    for r in range(len(ours)):
        # the paper's noise under reading r as the test takes it (paper_noise, pooled_with_paper)
        se_pool, dof_pool = pooled_with_paper(targets, se[r], n_of[r], dof[r])
        se_paper, se_est = paper_noise(targets, se_pool, n_of[r])
        est = predictive_se(post_se[r], se[r], se_pool, se_est)
        dof_paper = _paper_dof(targets, n_of[r])
        for table in prep.combined:
            for kept, corr in prep.blocks[table]:
                d = post_m[r, kept] - paper[kept]
                stat, _, nu = block_test(
                    d, se_paper[kept], est[kept], corr, dof_pool[kept].min(),
                    float(dof_paper[kept].min()),
                )  # fmt: skip
                f = block_log_density(stat, se_paper[kept], est[kept], corr, nu)
                out[r] += f
                if any(kept == b for b, _, _ in one_run):
                    part[r] += f
    lam = temperature(prep, one_run, means, se, dof, n_of, ranked, effects) if one_run else 1.0
    return np.where(ranked, out, math.nan), np.where(ranked, part, math.nan), lam


def predictive_se(
    post_se: np.ndarray, se: np.ndarray, se_pool: np.ndarray, se_est: np.ndarray
) -> np.ndarray:
    """The estimated part of a paper's number's predictive sd under a reading:
    ``sqrt(post_se^2 se_pool^2 / se^2 + se_est^2 - se_pool^2)``, the reading posterior's sd
    rescaled by the paper's pooled spread (:func:`pooled_with_paper`) plus the paper's own
    part (:func:`paper_noise`), never below the paper's part."""
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(se > 0, se_pool**2 / np.where(se > 0, se, 1.0) ** 2, 1.0)
    return np.sqrt(np.maximum(post_se**2 * ratio + se_est**2 - se_pool**2, 0.0))


def reading_posterior(
    means: np.ndarray,
    se: np.ndarray,
    readings: Sequence[Mapping[str, Any]],
    *,
    with_effects: bool = False,
) -> tuple[np.ndarray, ...]:
    """One number's mean under each reading given every reading's runs: the posterior mean
    and sd of a random-effects model over the reading space (empirical Bayes): ``mu = 1 b +
    sum_g Z_g u_g``, one effect per option of each varying choice and one per reading,
    ``u_g ~ N(0, tau_g^2 I)`` fitted by REML (Patterson & Thompson 1971), the BLUP ``m - S P
    m`` with error ``diag(S - S P S)`` (Henderson 1975; :func:`_blup`). A choice that
    changes nothing gets ``tau_g = 0``: readings differing only in it share the paper's
    evidence (docs/explore-test.md). ``with_effects``: also the effects' covariance ``K``
    and its scale (``None`` for a number without spread)."""
    from scipy.optimize import minimize

    m, s2 = np.asarray(means, float), np.asarray(se, float) ** 2
    n = len(m)
    groups = [np.eye(n)]
    for name in readings[0]:
        opts = [repr(r[name]) for r in readings]
        levels = sorted(set(opts))
        if 1 < len(levels) < n:
            z = np.array([[o == lv for lv in levels] for o in opts], dtype=float)
            groups.append(z @ z.T)
    g = np.stack(groups)
    scale = max(float(np.var(m)), float(np.mean(s2)))
    if not scale > 1e-150:  # a number the same under every reading, without noise: itself
        post = m.copy(), np.sqrt(s2)
        return (*post, None, scale) if with_effects else post
    one = np.ones(n)

    def parts(tau2: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        k = np.tensordot(tau2 * scale, g, axes=1)  # tau_g^2 in units of the means' spread
        mi = np.linalg.inv(k + np.diag(s2) + 1e-12 * scale * np.eye(n))
        w = mi @ one
        return k, mi, mi - np.outer(w, w) / (one @ w)

    def reml(tau2: np.ndarray) -> tuple[float, np.ndarray]:  # minus the REML log likelihood
        k, mi, p = parts(tau2)
        logdet = np.linalg.slogdet(k + np.diag(s2) + 1e-12 * scale * np.eye(n))[1]
        pm = p @ m
        value = 0.5 * (logdet + math.log(one @ mi @ one) + m @ pm)
        grad = 0.5 * scale * (
            np.einsum("ij,gji->g", p, g) - np.einsum("i,gij,j->g", pm, g, pm)
        )  # fmt: skip
        return float(value), grad

    start = np.full(len(g), 1 / len(g))  # on tau^2 >= 0, so a null effect can reach 0
    fit = minimize(reml, start, jac=True, method="L-BFGS-B", bounds=[(0.0, 100.0)] * len(g))
    k = np.tensordot(fit.x * scale, g, axes=1)
    post = _blup(m, s2, k, scale)
    return (*post, k, scale) if with_effects else post


def _blup(
    m: np.ndarray, s2: np.ndarray, k: np.ndarray, scale: float
) -> tuple[np.ndarray, np.ndarray]:
    """The posterior mean and sd of :func:`reading_posterior` with its effects' covariance
    ``k`` fixed (Henderson 1975): ``m - S P m`` and ``sqrt(diag(S - S P S))``."""
    n, one = len(m), np.ones(len(m))
    mi = np.linalg.inv(k + np.diag(s2) + 1e-12 * scale * np.eye(n))
    w = mi @ one
    p = mi - np.outer(w, w) / (one @ w)
    sp = s2[:, None] * p  # S P, S = diag(se^2): mu~ = m - S P m, its error S - S P S
    var = np.clip(s2 - s2**2 * np.diag(p), 0, None)
    return m - sp @ m, np.sqrt(var)


#: bootstrap resamples behind P(rank 1) and the score intervals
RESAMPLES = 200
#: the central probability of a reading's bootstrap score interval
INTERVAL = 0.95
#: spawn key of the bootstrap's generator (run seeds are children (run_id,) of the root)
_BOOTSTRAP_KEY = 0xB007


def rank_probability(
    spec: ExploreSpec,
    runs: pd.DataFrame,
    n_points: int,
    *,
    targets: Sequence[Target] | None = None,
    resamples: int = RESAMPLES,
    seed: int = 0,
    round: int = 0,
    level: float = INTERVAL,
) -> pd.DataFrame:
    """How sure the ranking is: per reading ``p_rank1``, the share of bootstrap resamples
    in which it ranks first, and ``score_low`` / ``score_high``, the central ``level``
    interval of its score. A resample draws each reading's runs per condition with
    replacement and the paper's numbers from their noise (``paper + N(0, Dp C Dp)``, one
    draw shared by every reading), and re-scores as :func:`score` does; ties share a win.
    ``p_rank1_paper``: the paper's numbers resampled alone (> 0 beside the leader:
    "indistinguishable from the leader"). Generators ``SeedSequence(seed, spawn_key=(0xB007,
    round))`` and ``(0xB007, round, 1)``: the same in any process."""
    resamples = check_int("resamples", resamples, low=1, high=100_000)
    prep = _prepare(spec, runs, n_points, targets)
    n_read, n_tg, b = len(spec.readings()), len(prep.targets), resamples
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(_BOOTSTRAP_KEY, round)))
    means = np.full((n_read, b, n_tg), math.nan)
    se_ours = np.zeros((n_read, b, n_tg))
    n_of = np.zeros((n_read, b, n_tg))
    for c, cond in enumerate(prep.conditions):
        tg = [i for i, t in enumerate(prep.targets) if dict(t.condition) == cond]
        if not tg:
            continue
        cols = np.column_stack([prep.metric(prep.targets[i].metric) for i in tg])
        # readings with the same number of runs here are resampled together
        by_n: dict[int, list[int]] = {}
        for r in range(n_read):
            by_n.setdefault(len(prep.rows(r, c)), []).append(r)
        for n, group in by_n.items():
            if n == 0:
                continue
            x = np.stack([cols[prep.rows(r, c)] for r in group])  # readings x n x numbers
            pick = rng.integers(0, n, size=(len(group), b, n))
            xb = x[np.arange(len(group))[:, None, None], pick]  # readings x b x n x numbers
            finite = np.isfinite(xb)
            count = finite.sum(axis=2)
            xz = np.where(finite, xb, 0.0)
            with np.errstate(invalid="ignore", divide="ignore"):
                m = xz.sum(axis=2) / count
                dev = np.where(finite, xb - m[:, :, None, :], 0.0)
                sd = np.sqrt((dev**2).sum(axis=2) / (count - 1))
            at = np.ix_(group, range(b), tg)
            means[at] = np.where(count > 0, m, math.nan)
            n_of[at] = count
            se_ours[at] = np.where(count > 1, sd, 0.0)  # the sd, moderated below
    se_ours, dof_ours = moderated_se(se_ours, n_of, prep.d0, prep.s0sq)
    se_ours, dof_ours = pooled_with_paper(prep.targets, se_ours, n_of, dof_ours)
    known, se_est = paper_noise(prep.targets, se_ours, n_of)
    paper_rng = np.random.default_rng(
        np.random.SeedSequence(seed, spawn_key=(_BOOTSTRAP_KEY, round, 1))
    )
    full = _full_data(prep, n_read)
    se_paper = np.array([t.se for t in prep.targets])
    total, total_paper = np.zeros((n_read, b)), np.zeros((n_read, b))
    dof = 0
    for table in prep.combined:
        for kept, corr in prep.blocks[table]:
            dof += len(kept)
            sp = se_paper[kept]
            noise = paper_rng.multivariate_normal(
                np.zeros(len(kept)), corr * np.outer(sp, sp), size=b, method="cholesky"
            )
            paper = np.array([prep.targets[i].paper for i in kept]) + noise  # b x numbers
            dof_min = dof_ours[:, :, kept].min(axis=2)
            at = (slice(None), slice(None), kept)
            dof_p = float(_paper_dof([prep.targets[i] for i in kept], np.full(len(kept), 2)).min())
            total += block_test(means[at] - paper, known[at], se_est[at], corr, dof_min, dof_p)[1]
            m0, k0, s0, n0 = (x[:, None, kept] for x in full)
            d0 = m0 - paper[None]
            k0, s0 = np.broadcast_to(k0, d0.shape), np.broadcast_to(s0, d0.shape)
            total_paper += block_test(d0, k0, s0, corr, n0.min(axis=2), dof_p)[1]  # n0: dof
    scores = total / max(dof, 1)
    p_rank1 = _first_share(scores)
    p_rank1_paper = _first_share(total_paper / max(dof, 1))
    tail = (1 - level) / 2
    with np.errstate(invalid="ignore"):  # a reading never measured: infinite scores
        low, high = np.quantile(scores, [tail, 1 - tail], axis=1)
    return pd.DataFrame(
        {
            "p_rank1": p_rank1,
            "score_low": np.where(np.isnan(low), math.inf, low),
            "score_high": np.where(np.isnan(high), math.inf, high),
            "p_rank1_paper": p_rank1_paper,
        },
        index=pd.RangeIndex(n_read, name="reading"),
    )


def _first_share(scores: np.ndarray) -> np.ndarray:
    """Per reading (rows), the share of resamples (columns) in which its score is the
    lowest, ties sharing the win (an all-infinite resample: every reading ties)."""
    best = scores.min(axis=0)
    with np.errstate(invalid="ignore"):
        first = scores == best
    return (first / first.sum(axis=0)).sum(axis=1) / scores.shape[1]


def _full_data(
    prep: _Prepared, n_read: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per reading and target (readings x targets): our mean, the paper's known and the
    estimated standard error (:func:`paper_noise`) and its degrees of freedom, as
    :func:`score` computes them from every run."""
    means = np.full((n_read, len(prep.targets)), math.nan)
    se = np.zeros_like(means)
    n_of = np.zeros_like(means)
    for i, t in enumerate(prep.targets):
        c = prep.conditions.index(dict(t.condition))
        col = prep.metric(t.metric)
        for r in range(n_read):
            v = col[prep.rows(r, c)]
            v = v[np.isfinite(v)]
            n_of[r, i] = len(v)
            if len(v):
                means[r, i] = v.mean()
            if len(v) > 1:
                se[r, i] = v.std(ddof=1)
    se, dof = moderated_se(se, n_of, prep.d0, prep.s0sq)
    se, dof = pooled_with_paper(prep.targets, se, n_of, dof)
    return means, *paper_noise(prep.targets, se, n_of), dof


@dataclass
class _Prepared:
    """What scoring needs from a sweep's runs: the ok runs (derived columns added), each
    run's reading and condition, the tables and, per (table, condition), the numbers kept
    and their correlation."""

    targets: list[Target]
    ok: pd.DataFrame
    reading_of: np.ndarray
    cond_of: np.ndarray
    conditions: list[dict[str, Any]]
    tables: list[str]
    combined: list[str]
    blocks: dict[str, list[tuple[list[int], np.ndarray]]]
    #: per target, the prior of our variance over the readings (:func:`variance_prior`)
    d0: np.ndarray = field(default_factory=lambda: np.zeros(0))
    s0sq: np.ndarray = field(default_factory=lambda: np.zeros(0))
    _metrics: dict[str, np.ndarray] = field(default_factory=dict)
    _rows: dict[tuple[int, int], np.ndarray] | None = None

    def metric(self, name: str) -> np.ndarray:
        """The ok runs' ``name`` as floats (NaN where missing or not a number)."""
        if name not in self._metrics:
            self._metrics[name] = _metric(self.ok, name)
        return self._metrics[name]

    def rows(self, reading: int, condition: int) -> np.ndarray:
        """Positions (in ``ok``, in run order) of a reading's runs at a condition."""
        if self._rows is None:
            key = self.reading_of * len(self.conditions) + self.cond_of
            order = np.argsort(key, kind="stable")
            cuts = np.flatnonzero(np.diff(key[order])) + 1
            self._rows = (
                {divmod(int(key[g[0]]), len(self.conditions)): g for g in np.split(order, cuts)}
                if len(order)
                else {}
            )
        return self._rows.get((reading, condition), np.empty(0, dtype=int))


def _prepare(
    spec: ExploreSpec, runs: pd.DataFrame, n_points: int, targets: Sequence[Target] | None
) -> _Prepared:
    targets = list(spec.targets if targets is None else targets)
    _, index = spec.points()
    conditions = spec.conditions()
    ok = runs[runs.status == "ok"]
    if spec.derive is not None and len(ok):
        ok = spec.derive(ok)
    point = (ok.run_id % n_points).to_numpy()
    reading_of = np.array([r for r, _ in index])[point]
    cond_of = np.array([c for _, c in index])[point]
    tables = list(dict.fromkeys(t.table for t in targets))
    combined = [t for t in (spec.combined or tables) if t in tables] or tables
    # per (table, condition) block: the numbers kept (all but one per declared dependent
    # group) and their correlation
    dropped = set(dependent_dropped(spec, targets))
    blocks: dict[str, list[tuple[list[int], np.ndarray]]] = {t: [] for t in tables}
    for table in tables:
        for c, cond in enumerate(conditions):
            idx = [
                i
                for i, t in enumerate(targets)
                if t.table == table and dict(t.condition) == cond and t.label not in dropped
            ]
            if idx:
                sel = cond_of == c
                values = np.column_stack([_metric(ok, targets[i].metric)[sel] for i in idx])
                blocks[table].append((idx, _correlation(values, reading_of[sel])))
    prep = _Prepared(targets, ok, reading_of, cond_of, conditions, tables, combined, blocks)
    prep.d0, prep.s0sq = np.zeros(len(targets)), np.zeros(len(targets))
    for i, t in enumerate(targets):  # each number's variance prior over the readings
        c, col = conditions.index(dict(t.condition)), prep.metric(t.metric)
        per = [col[prep.rows(r, c)] for r in range(len(spec.readings()))]
        per = [v[np.isfinite(v)] for v in per]
        s2 = np.array([v.var(ddof=1) if len(v) > 1 else math.nan for v in per])
        dof = np.array([len(v) - 1 for v in per])
        prep.d0[i], prep.s0sq[i] = variance_prior(s2, dof)
    return prep
