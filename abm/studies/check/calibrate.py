"""``abm check --study calibrate``: coverage of calibrate's 90 % intervals and SBC ranks.

Each replicate draws a truth from the priors (each ``--param`` uniform on its range, or in
log10 for a ``--log`` one, as calibrate's prior is) and, with several ``--readings``, one of
them; makes synthetic targets on fresh seeds as the explore check does (each number the mean
of the paper's runs of the truth, ``Target.paper_runs``: Tables 6-7's 10 missions; the se the
spec's); runs :func:`abm.studies.calibrate.run_calibrate` against them at the sizes given, as
``abm calibrate --targets`` would; and records per parameter whether the truth is inside
the 90 % interval of its reading's posterior and its rank among ``rank_draws`` draws from
that posterior (simulation-based calibration, Talts et al. 2018: over truths drawn from
the prior, the rank is uniform on 0..rank_draws when the posterior is calibrated).
Seeds: replicate ``b`` from ``SeedSequence(seed, spawn_key=(b,))`` alone.
"""

from __future__ import annotations

import math
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from abm.core.validation import check_choice, check_int, check_number

#: the central probability of calibrate's interval (q05, q95)
COVERAGE = 0.90


@dataclass(frozen=True)
class CalibrateCheck:
    """What a calibrate check runs (stored in ``check.json``; a resume must match it)."""

    scenario: str
    params: tuple[str, ...]
    log: tuple[str, ...] = ()
    readings: str | None = None
    quick: bool = False
    missions: int = 3
    population: int = 50
    generations: int = 8
    min_eps: float = 1.0
    rank_draws: int = 19
    #: calibrate's route of acceptance (abm.studies.calibrate.noise_model.ACCEPTORS)
    acceptor: str = "stochastic"
    truths: int = 4
    seed: int = 0
    study: str = "calibrate"

    def checked(self) -> CalibrateCheck:
        from abm.core.scenarios import resolve_model
        from abm.studies.calibrate import check_ends, choose_readings, make_priors, reading_space
        from abm.studies.calibrate.noise_model import ACCEPTORS
        from abm.studies.explore import load_spec

        check_int("truths", self.truths, low=1, high=100_000)
        check_int("missions", self.missions, low=1, high=1000)
        check_int("population", self.population, low=2, high=100_000)
        check_int("generations", self.generations, low=1, high=1000)
        check_number("min_eps", self.min_eps, low=0.0)
        check_int("rank_draws", self.rank_draws, low=1, high=10_000)
        check_int("seed", self.seed, low=0, high=2**63 - 1)
        check_choice("acceptor", self.acceptor, ACCEPTORS)
        spec = load_spec(self.scenario, quick=self.quick)
        model_cls = resolve_model(spec.scenario)
        priors = make_priors(model_cls, list(self.params), list(self.log))
        space = reading_space(spec, priors)
        ids = choose_readings(spec, space, self.readings)
        check_ends(spec, model_cls, priors, [space[i] for i in ids])
        return self


def calibrate_replicate(config: CalibrateCheck, replicate: int, work: str | Path) -> dict:
    """One replicate: a truth from the priors, its synthetic targets, the calibration;
    coverage and SBC rank per parameter (one row of ``check.csv``)."""
    from abm.core.scenarios import resolve_model
    from abm.studies.calibrate import choose_readings, make_priors, reading_space, run_calibrate
    from abm.studies.check.common import _int_seed, replicate_seed
    from abm.studies.check.explore import synthetic_targets
    from abm.studies.explore import load_spec
    from abm.studies.sensitivity import points

    spec = load_spec(config.scenario, quick=config.quick)
    priors = make_priors(resolve_model(spec.scenario), list(config.params), list(config.log))
    space = reading_space(spec, priors)
    ids = choose_readings(spec, space, config.readings)
    pick_ss, paper_ss, run_ss, rank_ss = replicate_seed(config.seed, replicate).spawn(4)
    rng = np.random.default_rng(pick_ss)
    truth_id = ids[int(rng.integers(len(ids)))] if len(ids) > 1 else ids[0]
    values = [p.value(float(rng.uniform(*p.bounds))) for p in priors]
    params = spec.to_params(dict(space[truth_id]))
    params = points([p.factor for p in priors], np.array([values], dtype=float), params)[0]
    # the paper as the explore check makes it: each number the mean of the paper's runs
    # (Tables 6-7: 10 missions), the se the spec's (or Table 7's own runs' sd)
    targets, _ = synthetic_targets(spec, truth_id, paper_ss, config, {**spec.fixed, **params})
    seed = _int_seed(run_ss)
    work = Path(work)
    shutil.rmtree(work, ignore_errors=True)
    try:
        res = run_calibrate(
            config.scenario, work, list(config.params), log=list(config.log),
            readings=config.readings, targets=targets, quick=config.quick,
            missions=config.missions, population=config.population,
            generations=config.generations, min_eps=config.min_eps, seed=seed,
            acceptor=config.acceptor, engine="serial", progress=False, predictive_draws=0,
            figures=False,
        )  # fmt: skip
    finally:
        shutil.rmtree(work, ignore_errors=True)
    row: dict[str, Any] = {"replicate": replicate, "truth_reading": truth_id, "seed": seed}
    probs = res.probabilities
    row["truth_reading_first"] = float(bool(probs) and max(probs, key=probs.get) == truth_id)
    post = res.posterior
    sel = post[post.reading == truth_id] if len(post) else post
    draw = np.random.default_rng(rank_ss)
    picks = (
        draw.choice(len(sel), size=config.rank_draws, p=sel.weight / sel.weight.sum())
        if len(sel)
        else None
    )
    for prior, value in zip(priors, values, strict=True):
        row[f"truth_{prior.name}"] = value
        try:
            low, high = res.interval(prior.name, truth_id)
            row[f"covered_{prior.name}"] = float(low <= value <= high)
        except KeyError:  # the truth's reading has no posterior particle: not covered
            row[f"covered_{prior.name}"] = 0.0
        if picks is None:
            row[f"rank_{prior.name}"] = math.nan
        else:
            row[f"rank_{prior.name}"] = int((sel[prior.name].to_numpy()[picks] < value).sum())
    row["final_epsilon"] = float(res.final_epsilon)
    return row


def summarize_calibrate(df: pd.DataFrame, config: CalibrateCheck) -> pd.DataFrame:
    """Per parameter: the coverage of the 90 % interval (Clopper-Pearson interval, nominal
    0.90) and the SBC rank histogram's chi-square uniformity p-value (``ranks``: the
    counts in equal bins of 0..rank_draws)."""
    from scipy.stats import chisquare

    from abm.studies.check.common import _rate

    rows = []
    for col in [c for c in df if c.startswith("covered_")]:
        name = col[len("covered_") :]
        v = df[col].dropna()
        ranks = df[f"rank_{name}"].dropna().to_numpy(dtype=int)
        values = config.rank_draws + 1  # equal bins: a divisor of the ranks' count
        most = max(2, len(ranks) // 5)
        n_bins = max(d for d in range(1, values + 1) if values % d == 0 and d <= most)
        counts = np.bincount(ranks * n_bins // (config.rank_draws + 1), minlength=n_bins)
        p = float(chisquare(counts).pvalue) if len(ranks) else math.nan
        rows.append(
            _rate("coverage", name, int(v.sum()), len(v), COVERAGE,
                  ranks=" ".join(map(str, counts)), rank_p=p)
        )  # fmt: skip
    v = df["truth_reading_first"].dropna()
    rows.append(_rate("reading", "truth's reading most probable", int(v.sum()), len(v), None))
    return pd.DataFrame(rows)
