"""abm calibrate under the paper's noise model: the truth's own distance is near its nominal
value at every --missions, and a new user's calibration says what its posterior can carry."""

from __future__ import annotations

import math

import pandas as pd
from scipy.stats import chi2 as chi2_dist

from abm.calibrate import make_priors, reading_space, run_calibrate, synthetic_targets
from abm.calibrate_noise import nominal, truth_scores, truth_table
from abm.explore import load_spec
from abm.scenarios import resolve_model


def test_the_truths_own_distance_is_near_nominal_at_one_and_three_missions():
    # the old distance (a particle's own missions alone) gave the room's truth a median
    # chi2 / dof of about 6 at 1 mission
    scores = truth_scores("leaving-room", ["eta=0.001:0.1"], [1, 3], 10, target_runs=10,
                          pilot=10)  # fmt: skip
    table = truth_table(scores).set_index("missions")
    for m in (1, 3):
        row = table.loc[m]
        nom = nominal(int(row.dof))
        # 10 truths: the median of chi2 / dof lies well inside [q05/2, 2 q95] of its nominal law
        assert nom["q25"] / 3 < row["median"] < 3 * nom["q75"], row
    # the stochastic route's distance is the kernel's log-density relative to its maximum
    assert ((scores.log_density + scores.chi2 / 2).abs() < 1e-9).all()


def test_a_new_users_calibration_reports_what_its_posterior_carries(tmp_path):
    spec = load_spec("leaving-room")
    priors = make_priors(resolve_model(spec.scenario), ["eta=0.001:0.1"])
    truth = 0.01
    targets = synthetic_targets(spec, reading_space(spec, priors)[0], priors, [truth], runs=100,
                                seed=5)  # fmt: skip
    res = run_calibrate(
        "leaving-room", tmp_path, ["eta=0.001:0.1"], targets=targets, population=20,
        generations=3, missions=1, engine="serial", progress=False, predictive_draws=10,
        figures=False, pilot=10,
    )  # fmt: skip
    q05, q95 = res.interval("eta")
    summary = pd.read_csv(tmp_path / "summary.csv")
    row = summary[summary.kind == "parameter"].iloc[0]
    stop = summary[summary.kind == "stop"].set_index("name")
    # an interval narrower than the prior's holds the truth; a wider one says so (vs_prior,
    # which the command line prints as "NN % of the prior's")
    if row.vs_prior < 0.9:
        assert q05 <= truth <= q95
    assert math.isclose(row.vs_prior, (q95 - q05) / (0.9 * 0.099), rel_tol=1e-9)
    # the predictive check's sentence agrees with predictive.csv, recomputed here
    pred = pd.read_csv(tmp_path / "predictive.csv")
    # the posterior's spread of a number: the draws' variance less our noise of a mean
    spread = (pred.sd**2 - pred.noise_var).clip(lower=0)
    var = pred.se**2 + spread + pred.sd**2 / pred.draws
    stat = float(((pred.target - pred["mean"]) ** 2 / var).sum())
    p = chi2_dist.sf(stat, len(pred))
    sentence = stop.loc["predictive_check", "prior"]
    assert math.isclose(stop.loc["predictive_check", "mean"], p, rel_tol=1e-9)
    assert sentence.startswith("the predictive check agrees" if p >= 0.05 else "not settled")
    assert f"p = {p:.3g}" in sentence
    settled = stop.loc["settled", "prior"]
    assert settled.startswith("settled") == (p >= 0.05 and not res.still_moving)
