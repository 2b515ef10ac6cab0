"""What a calibration wrote (:class:`CalibrationResult`): its posterior, summaries and
why it stopped, read from pyabc's history, and its figures."""

from __future__ import annotations

import math
import textwrap
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from abm.core.atomic import write_atomic
from abm.studies.calibrate import noise_model as cn
from abm.studies.calibrate.prior import (
    DENSITY_FIGURE,
    EDGE,
    GENERATIONS,
    MAX_TRIES,
    MOVED,
    POSTERIOR,
    PREDICTIVE_FIGURE,
    SUMMARY,
    Prior,
    _range,
    reading_label,
)
from abm.studies.explore import Target

# --------------------------------------------------------------------------- the run


@dataclass
class CalibrationResult:
    out: Path
    scenario: str
    priors: list[Prior]
    readings: list[dict[str, Any]]
    #: indices of the readings in the scenario's reading space
    reading_ids: list[int]
    posterior: pd.DataFrame
    summary: pd.DataFrame
    generations: pd.DataFrame
    predictive: pd.DataFrame
    stopped_by: list[str]
    still_moving: bool
    targets: list[Target]
    #: this call's sampling rounds: (generation, -1 the prior sample), simulations, seconds
    timings: list[tuple[int, int, float]] = field(default_factory=list)
    #: the same rounds' simulations per particle (attempts until its acceptance) and the
    #: sampler's waves (1 for the jobs sampler): what another number of workers would take
    attempts: list[tuple[int, list[int], int]] = field(default_factory=list)
    #: where the targets come from: "paper" (the spec's own), or a targets file's name
    source: str = "paper"
    #: the posterior predictive check (None without predictive draws)
    check: cn.PredictiveCheck | None = None
    #: "stochastic" (epsilon is the temperature) or "distance"
    acceptor: str = "stochastic"
    #: this call's runs that raised in the particles' simulations, and the first's error
    failed: int = 0
    first_error: str = ""

    @property
    def settled(self) -> bool:
        """The last generations agree and the posterior predictive check agrees."""
        return not self.still_moving and self.check is not None and self.check.passed

    def settled_sentence(self) -> str:
        """The verdict: "settled", or "not settled: ..." with the reason."""
        if self.check is None:
            return "not settled: no predictive check (no predictive draws)"
        if not self.check.passed:
            return self.check.sentence()
        if self.still_moving:
            return "not settled: the last generation still moved the posterior"
        return f"settled ({self.check.sentence()})"

    @property
    def probabilities(self) -> dict[int, float]:
        """Posterior probability of each reading (its index in the reading space)."""
        rows = self.summary[self.summary.kind == "reading"]
        return {int(r.reading): float(r.mean) for r in rows.itertuples()}

    def interval(self, name: str, reading: int | None = None) -> tuple[float, float]:
        """The 90 % posterior interval (q05, q95) of a parameter (of one reading, default
        the most probable)."""
        if reading is None:
            reading = max(self.probabilities, key=self.probabilities.get)
        rows = self.summary[
            (self.summary.kind == "parameter")
            & (self.summary.name == name)
            & (self.summary.reading == reading)
        ]
        if rows.empty:
            raise KeyError(f"no posterior for {name} under reading {reading}")
        return float(rows.q05.iloc[0]), float(rows.q95.iloc[0])

    @property
    def final_epsilon(self) -> float:
        return float(self.generations.epsilon.iloc[-1]) if len(self.generations) else math.inf


# --------------------------------------------------------------------------- outputs


def effective_size(w: np.ndarray) -> float:
    """Kish's effective sample size of importance weights: (sum w)^2 / sum w^2."""
    w = np.asarray(w, dtype=float)
    return float(w.sum() ** 2 / np.sum(w**2)) if w.sum() > 0 else 0.0


#: the fewest effective particles whose 90 % interval can lie inside the prior's range
#: (l = floor(0.05 (n + 1)) >= 1): below it the interval is the prior's range
INTERVAL_MIN_PARTICLES = 19


def particle_interval(
    x: np.ndarray, w: np.ndarray, bounds: tuple[float, float], level: float = 0.90
) -> tuple[float, float]:
    """The ``level`` interval a fresh draw of the posterior falls in, from ``n`` weighted
    particles: the order-statistic prediction interval (Wilks 1941; Vovk et al. 2005's
    conformal form), so that it keeps its coverage at any number of particles.

    A truth exchangeable with ``n`` particles has each of the ``n + 1`` ranks with
    probability ``1 / (n + 1)``, so the particles' own ``(1 - level) / 2`` quantiles cover
    it less often than ``level`` (at ``n = 2``, never more than 1/3 of the time). Here
    each end is the quantile of the particles with the mass ``1 / (n + 1)`` of the fresh
    draw put beyond that end (``n``: the weights' effective size); where that quantile
    falls on the added mass, the end is the prior's bound. With equal weights the
    interval is ``[x_(l), x_(n + 1 - l)]``, ``l = floor((1 - level) / 2 * (n + 1))``,
    ``x_(0)`` and ``x_(n + 1)`` the bounds: coverage at least ``level`` for exchangeable
    draws, the whole prior below ``n = 19`` at 90 %."""
    x = np.asarray(x, dtype=float)
    w = np.asarray(w, dtype=float)
    lo, hi = bounds
    if not len(x) or w.sum() <= 0:
        return float(lo), float(hi)
    w = w / w.sum()
    fresh = 1.0 / (effective_size(w) + 1.0)
    need = (1.0 + level) / 2.0 / (1.0 - fresh)  # of the particles' own mass, per end
    if need > 1.0 + 1e-12:
        return float(lo), float(hi)
    order = np.argsort(x, kind="stable")
    xs, cum = x[order], np.cumsum(w[order])
    # upper end: the smallest particle with at least `need` of the mass at or below it;
    # lower end: the largest with at least `need` at or above it (the mirror)
    upper = xs[min(int(np.searchsorted(cum, need - 1e-12)), len(xs) - 1)]
    above = np.cumsum(w[order][::-1])
    lower = xs[::-1][min(int(np.searchsorted(above, need - 1e-12)), len(xs) - 1)]
    return float(lower), float(upper)


def _results(
    out, scenario, priors, ids, chosen, targets, history, generations, min_eps, max_sims,
    exhausted, stochastic=False,
) -> CalibrationResult:  # fmt: skip
    from pyabc.weighted_statistics import weighted_quantile

    pops = history.get_all_populations()
    pops = pops[pops.t >= 0].reset_index(drop=True)
    gen_rows = []
    for rec in pops.itertuples():
        probs = history.get_model_probabilities(int(rec.t))
        row = {
            "generation": int(rec.t),
            "epsilon": float(rec.epsilon),
            "simulations": int(rec.samples),
            "accepted": int(rec.particles),
            "acceptance_rate": int(rec.particles) / max(int(rec.samples), 1),
        }
        for k, i in enumerate(ids):
            row[f"p_reading_{i}"] = float(probs.loc[k, "p"]) if k in probs.index else 0.0
        gen_rows.append(row)
    gens = pd.DataFrame(gen_rows)
    posterior = pd.DataFrame()
    if len(pops):
        population = history.get_population(t=int(pops.t.iloc[-1]))
        rows = []
        for p in population.particles:
            r = {"reading": ids[p.m], "reading_label": reading_label(chosen[p.m])}
            for i, prior in enumerate(priors):
                r[prior.name] = prior.value(float(p.parameter[f"p{i}"]))
            r["weight"] = float(p.weight)
            r["distance"] = float(p.distance)
            for k, v in p.sum_stat.items():
                if k.startswith("p_") or k in ("chi2", "p", "dof", "score", "log_density"):
                    r[f"stat.{k}" if k in r else k] = float(v)  # a parameter named p keeps p
            rows.append(r)
        posterior = pd.DataFrame(rows)
        posterior["weight"] /= posterior["weight"].sum()
    summary_rows: list[dict[str, Any]] = []
    moved = False
    prev = None
    if len(pops) >= 2:
        prev = history.get_population(t=int(pops.t.iloc[-2]))
    for k, i in enumerate(ids):
        sel = posterior[posterior.reading == i] if len(posterior) else posterior
        prob = float(sel.weight.sum()) if len(sel) else 0.0
        summary_rows.append({"kind": "reading", "reading": i, "name": reading_label(chosen[k]),
                             "prior": f"1/{len(ids)}", "mean": prob,
                             "particles": len(sel)})  # fmt: skip
        if len(gens) >= 2 and abs(prob - gens[f"p_reading_{i}"].iloc[-2]) > MOVED:
            moved = True
        if not len(sel):
            continue
        w = sel.weight.to_numpy() / sel.weight.sum()
        for prior in priors:
            x = sel[prior.name].to_numpy(dtype=float)
            q50 = float(weighted_quantile(x, w, alpha=0.5))
            lo, hi = prior.bounds
            q05, q95 = particle_interval(x, w, (prior.factor.low, prior.factor.high))
            c = prior.coordinate(q50)
            edge = min(c - lo, hi - c) < EDGE * (hi - lo)
            summary_rows.append({
                "kind": "parameter", "reading": i, "name": prior.name,
                "prior": prior.describe(), "mean": float(np.sum(w * x)),
                "q05": q05, "q50": q50, "q95": q95, "at_edge": bool(edge),
                "vs_prior": (prior.coordinate(q95) - prior.coordinate(q05)) / (0.9 * (hi - lo)),
                "particles": len(sel), "effective": effective_size(w),
                "whole_prior": bool(q05 <= prior.factor.low and q95 >= prior.factor.high),
            })  # fmt: skip
            if prev is not None:
                old = [(prior.value(float(p.parameter[f"p{priors.index(prior)}"])), p.weight)
                       for p in prev.particles if p.m == k]  # fmt: skip
                if old:
                    xo, wo = np.array(old).T
                    shift = abs(float(weighted_quantile(xo, wo / wo.sum(), alpha=0.5)) - q50)
                    if shift > MOVED * max(q95 - q05, 1e-300):
                        moved = True
    stopped = _stopped_by(gens, generations, min_eps, max_sims, exhausted, stochastic)
    total = int(gens.simulations.sum()) if len(gens) else 0
    for name, value, note in (
        ("stopped_by", math.nan, " and ".join(stopped)),
        ("generations", float(len(gens)), f"of at most {generations}"),
        ("simulations", float(total), "budget " + ("none" if max_sims is None else str(max_sims))),
        ("final_epsilon", float(gens.epsilon.iloc[-1]) if len(gens) else math.nan,
         "the temperature (1: exact under the noise model)" if stochastic
         else f"minimum epsilon {min_eps:g}"),
        ("still_moving", float(moved),
         "the last generation moved a median by more than "
         f"{MOVED:g} of its 90 % interval or a reading's probability by more than {MOVED:g}"
         if moved else "the last two generations agree"),
    ):  # fmt: skip
        summary_rows.append({"kind": "stop", "name": name, "mean": value, "prior": note})
    summary = pd.DataFrame(summary_rows)
    write_atomic(out / GENERATIONS, lambda tmp: gens.to_csv(tmp, index=False))
    write_atomic(out / POSTERIOR, lambda tmp: posterior.to_csv(tmp, index=False))
    write_atomic(out / SUMMARY, lambda tmp: summary.to_csv(tmp, index=False))
    return CalibrationResult(
        out, scenario, list(priors), list(chosen), list(ids), posterior, summary, gens,
        pd.DataFrame(), stopped, moved, list(targets),
        acceptor="stochastic" if stochastic else "distance",
    )  # fmt: skip


def _add_check(out: Path, result: CalibrationResult) -> None:
    """The predictive check's and the verdict's rows at the end of ``summary.csv``."""
    check = result.check
    rows = [
        {"kind": "stop", "name": "predictive_check", "mean": check.p,
         "prior": check.sentence()},
        {"kind": "stop", "name": "settled", "mean": float(result.settled),
         "prior": result.settled_sentence()},
    ]  # fmt: skip
    result.summary = pd.concat([result.summary, pd.DataFrame(rows)], ignore_index=True)
    write_atomic(out / SUMMARY, lambda tmp: result.summary.to_csv(tmp, index=False))


def _stopped_by(gens, generations, min_eps, max_sims, exhausted, stochastic=False) -> list[str]:
    if exhausted:
        return [f"a particle found no acceptance within {MAX_TRIES} simulations or the budget"]
    out = []
    if stochastic and len(gens) and gens.epsilon.iloc[-1] <= 1.0:
        out.append("temperature 1 reached (exact under the noise model)")
    elif len(gens) and gens.epsilon.iloc[-1] <= min_eps:
        out.append(f"minimum epsilon ({gens.epsilon.iloc[-1]:.3g} <= {min_eps:g})")
    if max_sims is not None and len(gens) and gens.simulations.sum() >= max_sims:
        out.append(f"simulation budget ({int(gens.simulations.sum())} >= {max_sims})")
    if len(gens) >= generations:
        out.append(f"generation count ({generations})")
    return out or ["not stopped (no generation yet)"]


def posterior_figure(result: CalibrationResult) -> Any:
    """The posterior's marginals (diagonal) and pairs of the last generation, one colour per
    reading; the title wrapped to the figure's width (a figure of one parameter is narrow)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    post, priors = result.posterior, result.priors
    k = len(priors)
    fig, axes = plt.subplots(k, k, figsize=(2.6 * k + 1, 2.6 * k), squeeze=False)
    for (reading, sel), colour in zip(post.groupby("reading"), plt.cm.tab10.colors, strict=False):
        w = sel.weight.to_numpy()
        for a in range(k):
            for b in range(k):
                ax = axes[a][b]
                xa, xb = sel[priors[b].name], sel[priors[a].name]
                if a == b:
                    bins = np.linspace(*_range(priors[a]), 21)
                    if priors[a].log:
                        bins = np.logspace(*priors[a].bounds, 21)
                    ax.hist(xa, bins=bins, weights=w, alpha=0.5, color=colour,
                            label=f"reading {reading}")  # fmt: skip
                else:
                    ax.scatter(xa, xb, s=60 * w / w.max(), alpha=0.5, color=colour)
                ax.set_xlim(*_range(priors[b]))
                if a != b:
                    ax.set_ylim(*_range(priors[a]))
                if priors[b].log:
                    ax.set_xscale("log")
                if a != b and priors[a].log:
                    ax.set_yscale("log")
                if a == k - 1:
                    ax.set_xlabel(priors[b].name)
                if b == 0:
                    ax.set_ylabel(priors[a].name if a else "weight")
    axes[0][0].legend(fontsize=7)
    what = "marginals, pairs" if k > 1 else "marginal"
    title = f"{result.scenario}: posterior ({what}; last generation)"
    # wrapped to the figure's width (about 11 characters of the title's font per inch)
    fig.suptitle(textwrap.fill(title, width=max(20, int(11 * fig.get_figwidth()))))
    fig.tight_layout()
    return fig


def _figures(result: CalibrationResult) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from abm.core.atomic import save_figure

    if len(result.posterior):
        fig = posterior_figure(result)
        save_figure(fig, result.out / DENSITY_FIGURE, dpi=100)
        plt.close(fig)
    pred = result.predictive
    if len(pred) and pred["draws"].sum():
        fig, ax = plt.subplots(figsize=(7, 0.28 * len(pred) + 1.5))
        z = (pred["mean"] - pred.target) / pred.se
        lo, hi = (pred.q05 - pred.target) / pred.se, (pred.q95 - pred.target) / pred.se
        what = "paper" if result.source == "paper" else "target"
        y = np.arange(len(pred))
        ax.errorbar(z, y, xerr=[z - lo, hi - z], fmt="o", capsize=2, label="posterior draws")
        ax.axvspan(-2, 2, color="0.9", label=f"{what} +- 2 se")
        ax.set_yticks(y, pred.name, fontsize=7)
        ax.set_xlabel(f"(simulated - {what}) / {what}'s se")
        ax.legend(fontsize=7)
        shown = "the paper" if result.source == "paper" else result.source
        ax.set_title(f"posterior predictive check against {shown}")
        fig.tight_layout()
        save_figure(fig, result.out / PREDICTIVE_FIGURE, dpi=100)
        plt.close(fig)
