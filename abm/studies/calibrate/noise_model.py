"""The paper's noise model for ``abm calibrate``: a published number is the model's mean plus
Gaussian noise with its se, and a particle's mean over its missions adds our own simulation noise.

**Our own noise, once per calibration.** A particle has a handful of missions, too few to
estimate a variance (at 1 mission there is none; at 2-3 a correlation is rank-deficient). The
variance of one mission's number is instead estimated once, before any particle, from a
**pilot** of ``pilot`` missions at each of three points of the prior (the quartiles and the
centre of every range, in pyabc's coordinates) for every reading, the within-point variances
averaged over points and readings (pyabc shares one kernel between its models). Fixed points
are known before any sampling and the same on resume; the first generation's particles would
mix the parameters' effect into the noise; three points rather than the centre alone keep a
number that varies in one region of the prior from counting as exact. A particle's mean over
``m`` missions then has variance ``var_one / m``.

**Dependent numbers.** Targets named in ``spec.dependent`` (a table's numbers determined by its
others, e.g. traits that sum to 1) are declared, never inferred from a few runs: they are left
out of the kernel and of the chi-square, and every other published number is kept.

**Two routes.** ``stochastic`` (default): pyabc's ``StochasticAcceptor`` with an
``IndependentNormalKernel`` whose variance per number is ``se^2 + var_one / m`` and a
``Temperature`` schedule that ends at temperature 1, which is exact inference under that noise
model (Wilkinson 2013). ``distance``: the chi-square of the same numbers under the same
variances; for the truth its ``chi2 / dof`` has mean 1 at every ``--missions``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from abm.studies.explore import ALPHA, ExploreSpec, Target, _slug, dependent_dropped

ACCEPTORS = ("stochastic", "distance")
#: a posterior predictive check passes at p >= this
PPC_ALPHA = 0.05
#: and only from at least this many draws (fewer give neither the mean nor the spread)
MIN_DRAWS = 10


def dependent_labels(spec: ExploreSpec) -> set[str]:
    """The labels of the targets the spec declares determined by the others: the one
    number of each ``dependent`` group the explorer leaves out too."""
    return set(dependent_dropped(spec))


def kept_targets(spec: ExploreSpec, targets: Sequence[Target]) -> list[Target]:
    """The targets the noise model scores: all but the declared dependent ones."""
    dependent = dependent_labels(spec)
    return [t for t in targets if t.label not in dependent]


@dataclass(frozen=True)
class Noise:
    """The variance per kept target of one mission's number (pooled pilot) and the missions a
    particle averages; :meth:`variance` is the kernel's variance of (target - particle mean)."""

    labels: tuple[str, ...]
    tables: tuple[str, ...]
    paper: tuple[float, ...]
    se: tuple[float, ...]
    var_one: tuple[float, ...]
    missions: int
    pilot: int

    def variance(self) -> np.ndarray:
        return np.asarray(self.se) ** 2 + np.asarray(self.var_one) / self.missions

    def as_json(self) -> dict[str, list]:
        return {"labels": list(self.labels), "var_one": [float(v) for v in self.var_one]}


def pooled_variance(pilots: Sequence[Mapping[str, float]], labels: Sequence[str], runs: int):
    """Per label, the average over readings of the pilot's within-reading variance of one
    mission (``se_<label>^2 * runs``: :func:`abm.studies.calibrate.simulate` gives the se of
    the mean);
    a number without spread (or not measured) counts 0."""
    out = []
    for label in labels:
        v = [float(p.get(f"se_{label}", math.nan)) ** 2 * runs for p in pilots]
        v = [x for x in v if math.isfinite(x)]
        out.append(float(np.mean(v)) if v else 0.0)
    return out


def make_noise(
    kept: Sequence[Target], pilots: Sequence[Mapping[str, float]], runs: int, missions: int
) -> Noise:
    return Noise(
        tuple(t.label for t in kept),
        tuple(t.table for t in kept),
        tuple(float(t.paper) for t in kept),
        tuple(float(t.se) for t in kept),
        tuple(pooled_variance(pilots, [t.label for t in kept], runs)),
        missions,
        runs,
    )


def noise_scores(stats: Mapping[str, float], noise: Noise) -> dict[str, float]:
    """The chi-square of a particle's means against the kept targets under the noise model,
    per table (``chi2_/dof_/p_<table>``) and combined (``chi2``, ``dof``, ``p``, ``score`` =
    chi2 / dof); a number not measured makes its table's and the combined chi2 inf. A number
    the pilot found without spread (the model gives it exactly, e.g. a trait at its bound) adds
    its squared error to chi2 but no degree of freedom: for the truth it adds 0."""
    var = noise.variance()
    spread = np.asarray(noise.var_one) > 0
    out: dict[str, float] = {}
    total, total_dof = 0.0, 0
    for table in dict.fromkeys(noise.tables):
        idx = [i for i, t in enumerate(noise.tables) if t == table]
        d = np.array([float(stats.get(noise.labels[i], math.nan)) - noise.paper[i] for i in idx])
        stat = float(np.sum(d**2 / var[idx])) if np.isfinite(d).all() else math.inf
        dof = int(spread[idx].sum())
        slug = _slug(table)
        out[f"chi2_{slug}"], out[f"dof_{slug}"] = stat, float(dof)
        out[f"p_{slug}"] = _sf(stat, dof)
        total, total_dof = total + stat, total_dof + dof
    out["chi2"], out["dof"] = total, float(total_dof)
    out["p"] = _sf(total, total_dof)
    out["score"] = total / total_dof if total_dof else (0.0 if total == 0 else math.inf)
    return out


def _sf(stat: float, dof: int) -> float:
    """P(chi2_dof >= stat); on 0 degrees of freedom 1 for 0 and 0 otherwise."""
    from abm.core.distributions import chi2_sf_one  # scipy.stats' value, without its import

    if not math.isfinite(stat):
        return 0.0
    if dof == 0:
        return 1.0 if stat == 0 else 0.0
    return chi2_sf_one(stat, dof)


def log_density(stats: Mapping[str, float], noise: Noise) -> float:
    """The kernel's log-density of the targets given a particle's means, relative to its
    maximum (the targets' own point): ``-chi2 / 2``, so the truth's median is about
    ``-chi2_dof_median / 2`` and its mean ``-dof / 2``."""
    d = np.array([float(stats.get(k, math.nan)) for k in noise.labels]) - np.asarray(noise.paper)
    return float(-0.5 * np.sum(d**2 / noise.variance()))


def kernel(noise: Noise):
    """pyabc's IndependentNormalKernel over the kept targets with the noise model's variance
    (log scale; its maximum is at the targets themselves)."""
    import pyabc

    return pyabc.IndependentNormalKernel(var=noise.variance(), keys=list(noise.labels))


def acceptor():
    """pyabc's StochasticAcceptor with its default normalisation: the largest density found so
    far (pyabc reweights a particle that exceeds it, rejection-control importance sampling).
    The kernel's own maximum (the density at the targets) would make acceptance at
    temperature 1 about exp(-chi2 / 2): hopeless for a reading that misses the tables by a
    chi2 of 30, which is exactly what a calibration must be able to say."""
    import pyabc

    return pyabc.StochasticAcceptor()


def temperature(generations: int):
    """pyabc's Temperature: the first from pyabc's acceptance-rate scheme on the prior sample,
    then pyabc's exponential decay to 1, counted in absolute generations (forced to 1 in
    generation ``generations - 1`` however many a resumed run has left; pyabc counts those of
    one ``run`` call). pyabc's acceptance-rate scheme after the first generation evaluates the
    transitions of every model on every particle, and fails once a reading has lost all its
    particles (pyabc 0.13), so it is not used there."""
    import pyabc

    class AbsoluteTemperature(pyabc.Temperature):
        def initialize(self, t, get_weighted_distances, get_all_records, max_nr_populations,
                       acceptor_config):  # fmt: skip
            super().initialize(t, get_weighted_distances, get_all_records, generations,
                               acceptor_config)  # fmt: skip

        def restore(self, history) -> None:
            """The temperatures of the generations a resumed run has done (its History's
            epsilons), so that the next one continues from the last, never rises."""
            pops = history.get_all_populations()
            self.temperatures = {int(r.t): float(r.epsilon) for r in pops.itertuples()
                                 if r.t >= 0}  # fmt: skip

    return AbsoluteTemperature(schemes=[pyabc.ExpDecayFixedIterScheme()])


# --------------------------------------------------------------------------- the check


@dataclass(frozen=True)
class PredictiveCheck:
    """The targets' chi-square against the posterior predictive: per kept target,
    ``(target - mean of draws)^2 / (se^2 + v + sd^2 / draws)`` with ``v = max(sd^2 -
    noise_var, 0)`` the posterior's own spread of the number (the draws' variance ``sd^2``
    less our noise of a particle's mean, ``noise_var``, which a published number does not
    carry), summed; passes at p >= 0.05 from at least :data:`MIN_DRAWS` draws."""

    chi2: float
    dof: int
    p: float
    worst: str
    draws: int

    @property
    def passed(self) -> bool:
        return self.draws >= MIN_DRAWS and math.isfinite(self.p) and self.p >= PPC_ALPHA

    def sentence(self) -> str:
        if self.draws < MIN_DRAWS:
            return (
                f"not settled: the predictive check has {self.draws} draw(s), it needs {MIN_DRAWS}"
            )
        what = (
            f"chi2 = {self.chi2:.3g} on {self.dof} numbers, p = {self.p:.3g}; farthest {self.worst}"
        )
        if self.passed:
            return f"the predictive check agrees ({what})"
        return f"not settled: the predictive check fails ({what})"


def predictive_check(predictive: pd.DataFrame, kept: Sequence[str]) -> PredictiveCheck:
    """The check from ``predictive.csv`` itself: per kept number its target and se, the draws'
    mean, sd and count, and ``noise_var`` (so anyone can recompute it from the file)."""
    rows = predictive.set_index("name")
    stat, dof, worst, worst_z = 0.0, 0, "", -1.0
    draws = int(rows.draws.min()) if len(rows) else 0
    for label in kept:
        r = rows.loc[label]
        if int(r.draws) < 2:
            return PredictiveCheck(math.inf, len(kept), 0.0, label, int(r.draws))
        sd2 = float(r.sd) ** 2
        spread = max(sd2 - float(r.noise_var), 0.0)
        z2 = (float(r.target) - float(r["mean"])) ** 2 / (
            float(r.se) ** 2 + spread + sd2 / int(r.draws)
        )
        stat += z2
        dof += 1
        if z2 > worst_z:
            worst, worst_z = label, z2
    p = _sf(stat, dof)
    worst_text = f"{worst} at {math.sqrt(worst_z):.2g} sd" if dof else "none"
    return PredictiveCheck(stat, dof, p, worst_text, draws)


def table_consistent(p_values: Sequence[float]) -> float:
    p = np.asarray(p_values, dtype=float)
    return float(np.mean(p >= ALPHA)) if len(p) else math.nan
