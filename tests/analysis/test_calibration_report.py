"""The calibration section writes its sentences from the numbers beside them."""

from __future__ import annotations

import pandas as pd

from abm.calibrate import CalibrationResult, make_priors
from abm.report import Report
from analysis.calibration_report import CASES, _describe
from models.leaving_room import LeavingRoomModel


def _result(tmp_path, best: float, edge: bool, few: int) -> CalibrationResult:
    priors = make_priors(LeavingRoomModel, ["eta=0.001:0.5"], ["eta"])
    readings = [{"conflict": "all"}, {"conflict": "pairs"}]
    summary = pd.DataFrame([
        {"kind": "reading", "reading": 0, "name": "conflict=all", "prior": "1/2",
         "mean": 0.2, "particles": few},
        {"kind": "reading", "reading": 9, "name": "conflict=pairs", "prior": "1/2",
         "mean": 0.8, "particles": 20 - few},
        {"kind": "parameter", "reading": 0, "name": "eta", "prior": priors[0].describe(),
         "mean": 0.1, "q05": 0.01, "q50": 0.1, "q95": 0.3, "at_edge": edge, "particles": few},
        {"kind": "parameter", "reading": 9, "name": "eta", "prior": priors[0].describe(),
         "mean": 0.4, "q05": 0.2, "q50": 0.45, "q95": 0.49, "at_edge": edge,
         "particles": 20 - few},
    ])  # fmt: skip
    posterior = pd.DataFrame({"reading": [0] * few + [9] * (20 - few), "score": best,
                              "dof": 3.0, "distance": -1.0, "weight": 1 / 20})  # fmt: skip
    gens = pd.DataFrame({"generation": [0, 1], "epsilon": [5.0, 2.0], "simulations": [30, 40],
                         "accepted": [20, 20], "acceptance_rate": [0.66, 0.5]})  # fmt: skip
    pred = pd.DataFrame([{"table": "Time to leave", "name": "mean_total_time_mean",
                          "source": "paper", "target": 10.04, "se": 0.18, "mean": 9.9,
                          "q05": 9.5, "q95": 10.3,
                          "draws": 10, "table_consistent": 1.0}])  # fmt: skip
    return CalibrationResult(
        tmp_path, "leaving-room", priors, readings, [0, 9], posterior, summary, gens, pred,
        ["generation count (2)"], False, [],
    )  # fmt: skip


def _text(tmp_path, **kw) -> str:
    report = Report(tmp_path, quick=True, progress=False)
    sec = report.section("calibration")
    _describe(sec, CASES[0], _result(tmp_path, **kw))
    return sec.render()


def test_sentences_follow_the_numbers(tmp_path):
    text = _text(tmp_path, best=3.2, edge=True, few=3)
    # 3 numbers: the truth's chi2 / dof stays below chi2.ppf(0.95, 3) / 3 = 2.6 95 % of the time
    assert "No posterior particle is within the paper's noise (chi2 / dof <= 2.6)" in text
    assert "best posterior particle's chi2 / dof 3.2 on 3 numbers" in text
    assert "Reading 9 carries the most posterior mass (0.80, next 0 at 0.20" in text
    assert "Reading(s) 0 kept fewer than 5 particles" in text
    # the edge is said only for the reading with enough particles
    assert "Under reading 9 the posterior of eta piles" in text
    assert "Under reading 0" not in text
    assert "10 of 10 posterior draws consistent (p >= 0.05): 100% [69%, 100%]" in text
    assert "| reproduced (quick: 10 posterior draws) reproduced when" not in text
    assert "(quick: 10 posterior draws) reproduced when the posterior's share" in text


def test_the_calibration_verdict_comes_from_the_interval_of_the_posteriors_share():
    """Reproduced when more than half the posterior's draws are shown consistent, differs
    when fewer are shown, else unsettled: 4 draws (the quick report's) never tell."""
    from abm.studies.check import clopper_pearson
    from analysis.calibration_report import UNSETTLED_POSTERIOR, _posterior_word

    for k, n, word in ((10, 10, "reproduced"), (8, 10, UNSETTLED_POSTERIOR),
                       (0, 10, "differs"), (4, 4, UNSETTLED_POSTERIOR),
                       (0, 4, UNSETTLED_POSTERIOR), (30, 40, "reproduced")):  # fmt: skip
        assert _posterior_word(*clopper_pearson(k, n)) == word, (k, n)


def test_no_claims_the_numbers_do_not_carry(tmp_path):
    text = _text(tmp_path, best=2.5, edge=False, few=10)
    assert "No posterior particle" not in text
    assert "piles" not in text and "fewer than" not in text
    assert "still moved" not in text


def test_quick_report_runs_the_quick_cases_and_says_the_rest_is_not_covered(tmp_path, monkeypatch):
    import analysis.calibration_report as cr

    ran = []

    def fake(scenario, out, *a, **kw):
        ran.append((scenario, kw["acceptor"]))
        return _result(tmp_path, best=0.8, edge=False, few=10)

    monkeypatch.setattr(cr, "run_calibrate", fake)
    texts = {}
    for quick in (True, False):
        ran.clear()
        report = Report(tmp_path / str(quick), quick=quick, progress=False)
        cr.reproduce(report)
        texts[quick] = (list(ran), report.sections[-1].render())
    # the quick report accepts by distance (the noise model at temperature 1 costs it
    # thousands of simulations) and says so; the full report runs the noise model
    assert texts[True][0] == [("leaving-room", "distance")] and cr.QUICK_CASES == ("leaving-room",)
    assert texts[False][0] == [(c.scenario, "stochastic") for c in CASES]
    assert "The quick report accepts by distance" in texts[True][1]
    assert "accepts by distance" not in texts[False][1]
    assert '"Tracking: Tables 6 and 7 together" runs in the full report' in texts[True][1]
    assert "### Tracking" not in texts[True][1] and "### Tracking" in texts[False][1]
    assert "quick report runs the case" not in texts[False][1]


def test_the_verdict_and_a_wide_interval_are_said_from_the_check(tmp_path):
    from abm.calibrate_noise import PredictiveCheck

    res = _result(tmp_path, best=1.0, edge=False, few=10)
    res.summary["vs_prior"] = [None, None, 0.3, 0.85]
    res.check = PredictiveCheck(chi2=20.0, dof=6, p=0.0028, worst="best_games_of_100 at 3 sd",
                                draws=10)  # fmt: skip
    report = Report(tmp_path, quick=True, progress=False)
    sec = report.section("calibration")
    _describe(sec, CASES[0], res)
    text = sec.render()
    assert "Under reading 9 the 90 % interval of eta is 85% of the prior's" in text
    assert "Under reading 0 the 90 % interval" not in text
    assert "Verdict: not settled: the predictive check fails (chi2 = 20 on 6 numbers" in text
    res.check = PredictiveCheck(chi2=5.0, dof=6, p=0.54, worst="x at 1 sd", draws=10)
    sec = report.section("calibration 2")
    _describe(sec, CASES[0], res)
    assert "Verdict: settled (the predictive check agrees (chi2 = 5 on 6" in sec.render()
    # fewer draws than a check needs: never settled, whatever its p
    res.check = PredictiveCheck(chi2=5.0, dof=6, p=0.54, worst="x at 1 sd", draws=4)
    sec = report.section("calibration 3")
    _describe(sec, CASES[0], res)
    assert "Verdict: not settled: the predictive check has 4 draw(s), it needs 10" in sec.render()
