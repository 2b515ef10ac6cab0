"""Is the calibration calibrated: the truth's own distance under the paper's noise model
(:mod:`~abm.studies.calibrate.noise_model`, whose names this old module path
``abm.calibrate_noise`` also gives) against its nominal distribution."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from abm.studies.calibrate.noise_model import (  # the old path's names (abm.calibrate_noise)
    ACCEPTORS,
    MIN_DRAWS,
    PPC_ALPHA,
    Noise,
    PredictiveCheck,
    acceptor,
    dependent_labels,
    kept_targets,
    kernel,
    log_density,
    make_noise,
    noise_scores,
    pooled_variance,
    predictive_check,
    table_consistent,
    temperature,
)

__all__ = [
    "ACCEPTORS",
    "MIN_DRAWS",
    "PPC_ALPHA",
    "Noise",
    "PredictiveCheck",
    "acceptor",
    "dependent_labels",
    "kept_targets",
    "kernel",
    "log_density",
    "make_noise",
    "noise_scores",
    "nominal",
    "pooled_variance",
    "predictive_check",
    "table_consistent",
    "temperature",
    "truth_scores",
    "truth_table",
]  # fmt: skip

# --------------------------------------------------------------------------- calibrated?


def truth_scores(
    scenario: str,
    params: Sequence[str],
    missions: Sequence[int],
    truths: int,
    *,
    log: Sequence[str] = (),
    reading: int = 0,
    target_runs: int = 20,
    pilot: int = 20,
    seed: int = 0,
) -> pd.DataFrame:
    """The truth's own distance under the noise model: ``truths`` parameter points drawn from
    the priors (seeded), each with synthetic targets from ``target_runs`` runs, scored at its own
    values with fresh seeds at every ``missions``, with our noise from the pilot
    :func:`abm.studies.calibrate.run_calibrate` uses (``pilot`` missions at the prior's centre).
    One row
    per (truth, missions): ``chi2``, ``dof``, ``score`` (chi2 / dof, nominal mean 1) and
    ``log_density`` (relative to the kernel's maximum, nominal mean -dof / 2)."""
    from abm.core.scenarios import resolve_model
    from abm.studies.calibrate.prior import make_priors, reading_space
    from abm.studies.calibrate.simulator import Simulator, pilot_noise, synthetic_targets
    from abm.studies.explore import load_spec

    spec = load_spec(scenario)
    priors = make_priors(resolve_model(spec.scenario), params, log)
    space = reading_space(spec, priors)
    chosen = dict(space[reading])
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(1,)))
    rows = []
    for i in range(truths):
        coords = [rng.uniform(*p.bounds) for p in priors]
        values = [p.value(c) for p, c in zip(priors, coords, strict=True)]
        targets = synthetic_targets(spec, chosen, priors, values, target_runs, seed + 1 + i)
        kept = kept_targets(spec, targets)
        for m in missions:
            sim = Simulator(scenario, False, reading, chosen, tuple(priors), tuple(targets), m,
                            seed + 1 + i, spec)  # fmt: skip
            sim.noise = pilot_noise([sim], kept, pilot, seed + 1 + i)
            stats = sim.run(values, np.random.SeedSequence(seed + 1 + i, spawn_key=(7, m)))
            rows.append({"truth": i, **{p.name: v for p, v in zip(priors, values, strict=True)},
                         "missions": m, "chi2": stats["chi2"], "dof": stats["dof"],
                         "score": stats["score"], "log_density": stats["log_density"]})  # fmt: skip
    return pd.DataFrame(rows)


def nominal(dof: int) -> dict[str, float]:
    """The quartiles of chi2 / dof for a chi-square on ``dof`` degrees of freedom."""
    from scipy.stats import chi2 as chi2_dist

    return {f"q{int(q * 100)}": float(chi2_dist.ppf(q, dof)) / dof for q in (0.25, 0.5, 0.75)}


def truth_table(scores: pd.DataFrame) -> pd.DataFrame:
    """Per ``missions``: the truths' chi2 / dof quartiles and log-density median beside the
    nominal quartiles of chi2_dof / dof and the nominal median log-density."""
    rows = []
    for m, d in scores.groupby("missions"):
        dof = int(d.dof.iloc[0])
        nom = nominal(dof)
        q = d.score.quantile([0.25, 0.5, 0.75]).to_numpy()
        rows.append({"missions": int(m), "truths": len(d), "dof": dof,
                     "q25": q[0], "median": q[1], "q75": q[2],
                     "nominal q25": nom["q25"], "nominal median": nom["q50"],
                     "nominal q75": nom["q75"], "mean": float(d.score.mean()),
                     "log-density median": float(d.log_density.median()),
                     "nominal log-density median": -nom["q50"] * dof / 2})  # fmt: skip
    return pd.DataFrame(rows)
