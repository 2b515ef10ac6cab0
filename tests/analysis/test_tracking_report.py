"""The `abm reproduce` section of scenario 3 runs and gives its verdicts (quick mode)."""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import stats

from abm.report import DIFFERS, NO_VERDICT, REPRODUCED, Report
from abm.studies.report import INDICATIVE
from analysis.tracking import (
    NOT_SHOWN,
    UNDERPOWERED,
    UNSETTLED,
    family_test,
    family_test_version,
    one_sided_welch,
    reproduce,
    run_missions,
    table_verdict,
    ten_run_band,
    trend_verdict,
)


def test_quick_section_has_its_tables_figures_and_verdicts(tmp_path):
    report = Report(tmp_path, quick=True, progress=False)
    reproduce(report)
    (section,) = report.sections
    verdicts = {v.item: v.verdict for v in section.verdicts}
    assert verdicts["Mission time grows with N (Table 7, N=10 vs 50)"] == "reproduced"
    marks = {v.item: v.why for v in section.verdicts}
    assert marks["Table 7, N=10, best_location_error"].startswith("(quick: 20 missions per row)")
    # the headline check: a 10-run band from 20 missions keeps the truth's paper of N = 20's
    # time only 0.81 of the time (nominal 0.90): NOT calibrated, so not drawn
    assert verdicts["Table 7, N=20, total_time"] == NO_VERDICT
    assert "10-run band" in marks["Table 7, N=20, total_time"]
    assert marks["Table 7, all numbers at once (family-wise)"].startswith("(quick: 20 missions")
    # the headline check: Table 6's test is conservative at 20 missions (0.985 of the
    # truth's papers kept), NOT calibrated; a conservative test's rejection holds at its
    # level, so its quick "differs" is drawn and the check says why
    checks = {v.item: v.check for v in section.verdicts}
    assert verdicts["Table 6, all numbers at once (family-wise)"] == "differs"
    assert "so its rejection holds" in checks["Table 6, all numbers at once (family-wise)"]
    # rules on our runs alone, not tests of the paper's numbers: drawn as indicative
    assert verdicts["Cooperation is the largest trait for N >= 20 (eq. 46)"] == (
        "reproduced" + INDICATIVE
    )
    assert verdicts["Robots huddle in one tight group (eq. 46)"] == "reproduced" + INDICATIVE
    assert "not checked by simulation" in checks["Robots huddle in one tight group (eq. 46)"]
    # the printed eq. 46-47 gradient forms do not locate the target (paper-notes)
    assert verdicts["Literal eq. 46-47 gradient forms locate the target"] == (
        "differs" + INDICATIVE
    )
    assert sum(k.startswith("Table 7, N=") for k in verdicts) == 9
    assert sum(k.startswith("Table 6, N=") for k in verdicts) == 3
    text = report.write().read_text()
    for name in ("figure4", "figure5", "figures6to8"):
        assert (tmp_path / f"tracking_{name}.png").stat().st_size > 10_000
        assert f"tracking_{name}.png" in text
    assert "**Table 7**" in text and "**Table 6**" in text and "**Huddling**" in text


def test_ten_run_band_is_the_spread_of_ten_mission_means():
    v = pd.Series(np.random.default_rng(1).normal(10.0, 3.0, size=400))
    lo, hi = ten_run_band(v)
    # a mean of 10 draws from the sample has sd s / sqrt(10); 5-95% is +- 1.645 of that
    half = 1.645 * v.std(ddof=0) / np.sqrt(10)
    assert abs(lo - (v.mean() - half)) < 0.1 and abs(hi - (v.mean() + half)) < 0.1
    assert all(np.isnan(ten_run_band(pd.Series([np.nan, np.nan]))))


def test_welch_gives_the_planted_difference_its_se_and_p():
    x = np.random.default_rng(2).normal(0.0, 2.0, size=50)
    diff, se, p = one_sided_welch(pd.Series(x), pd.Series(x + 0.5))
    # equal variances and sizes: se = sqrt(2 s^2 / n), Welch's dof = 2 (n - 1)
    assert abs(diff - 0.5) < 1e-12
    assert abs(se - np.sqrt(2 * x.var(ddof=1) / 50)) < 1e-12
    assert abs(p - stats.t.sf(0.5 / se, 98)) < 1e-12
    # a planted difference of 1 sd in 400 missions each: shown one way, not the other
    gen = np.random.default_rng(3)
    a, b = pd.Series(gen.normal(10, 1, 400)), pd.Series(gen.normal(11, 1, 400))
    assert one_sided_welch(a, b)[2] < 1e-20 and one_sided_welch(b, a)[2] > 0.999


def test_trend_verdict_follows_from_p_on_real_missions(tmp_path):
    report = Report(tmp_path, quick=True, progress=False, engine="serial")
    sec = report.section("t")
    runs = {n: run_missions(report, 12, f"N={n}", n_robots=n, shot_model="eq47",
                            collect_every=0) for n in (10, 50)}  # fmt: skip
    for col in ("total_time", "best_location_error"):
        for small, large in ((10, 50), (50, 10)):
            diff, se, p = trend_verdict(sec, report, col, "", runs[small][col], runs[large][col],
                                        12)  # fmt: skip
            assert (diff, se, p) == one_sided_welch(runs[small][col], runs[large][col])
            # (unchecked at 12 missions: marked indicative)
            word = sec.verdicts[-1].verdict.removesuffix(INDICATIVE)
            assert word == (REPRODUCED if p < 0.05 else NOT_SHOWN)
            assert f"p = {p:.2g}" in sec.verdicts[-1].ours
    assert sec.verdicts[0].verdict == REPRODUCED + INDICATIVE  # time grows even at 12 missions
    assert sec.verdicts[1].verdict == NOT_SHOWN + INDICATIVE  # and does not fall


def _runs(means, sd, n, seed):
    """Missions whose sample mean is exactly ``means`` (per N) and whose sd is ``sd``."""
    gen = np.random.default_rng(seed)
    out = {}
    for key, m in means.items():
        z = gen.normal(size=n)
        out[key] = pd.DataFrame({"x": m + sd * (z - z.mean()) / z.std(ddof=1)})
    return out


def test_family_test_takes_the_papers_noise_as_ours_and_is_students_t_for_one_number():
    """Under "our model made the paper" the paper's 10-mission mean has our variance over 10:
    one number per N is the two-sample t test on our missions' sd (n - 1 dof), whatever sd
    the paper states; two N add as chi-squares of the same p."""
    paper = {10: {"x": (5.0, 99.0)}, 20: {"x": (7.0, 0.01)}}  # stated sds: never read
    chi2, dof, p = family_test(_runs({10: 5.0, 20: 7.0}, 1.0, 100, 0), paper, {"x": "x"})
    assert dof == 2 and chi2 < 1e-9 and p > 1 - 1e-9  # ours exactly the paper's
    runs = _runs({10: 6.0}, 2.0, 40, 1)  # 1 off, sd 2
    _, dof, p = family_test(runs, {10: paper[10]}, {"x": "x"})
    t = 1.0 / (2.0 * np.sqrt(1 / 40 + 1 / 10))
    assert dof == 1 and abs(p - 2 * stats.t.sf(t, 39)) < 1e-9
    both = {**runs, **_runs({20: 7.5}, 1.0, 40, 2)}
    chi2, dof, p2 = family_test(both, paper, {"x": "x"})
    t2 = 0.5 / np.sqrt(1 / 40 + 1 / 10)
    q = stats.chi2.isf(2 * stats.t.sf(t, 39), 1) + stats.chi2.isf(2 * stats.t.sf(t2, 39), 1)
    assert dof == 2 and abs(chi2 - q) < 1e-6 and abs(p2 - stats.chi2.sf(q, 2)) < 1e-9


def test_table_verdict_is_drawn_only_where_both_blocks_agree(tmp_path):
    paper = {10: {"x": (5.0, np.sqrt(10.0))}}
    sec = Report(tmp_path, progress=False).section("t")
    near, far = _runs({10: 5.0}, 1.0, 100, 0), _runs({10: 10.0}, 1.0, 100, 1)
    for blocks, want in (([near, near], REPRODUCED), ([far, far], DIFFERS),
                         ([near, far], UNSETTLED)):  # fmt: skip
        table_verdict(sec, sec.report, "T", blocks, paper, {"x": "x"}, 100)
        # "T" has no headline check: the verdict is drawn as indicative only
        assert sec.verdicts[-1].verdict == want + INDICATIVE
        assert sec.verdicts[-1].check.startswith("not checked at this size")
    # a quick report whose se (sd 20 / sqrt(100) = 2) exceeds the paper's (1): under-powered
    quick = Report(tmp_path, quick=True, progress=False).section("t")
    wide = _runs({10: 5.0}, 20.0, 100, 2)
    table_verdict(quick, quick.report, "T", [wide, wide], paper, {"x": "x"}, 100)
    assert quick.verdicts[-1].verdict == UNDERPOWERED + INDICATIVE
    assert "our se at most 2.00 x the paper's" in quick.verdicts[-1].why


def test_a_table_verdict_shows_its_headline_check_and_is_withheld_where_it_fails(
    tmp_path, monkeypatch
):
    from analysis import check_table
    from analysis.headline_check import COLUMNS

    paper = {10: {"x": (5.0, np.sqrt(10.0))}}
    near = _runs({10: 5.0}, 1.0, 100, 0)
    artifact = tmp_path / "headline.csv"
    monkeypatch.setattr(check_table, "HEADLINE_ARTIFACT", artifact)
    row = {"table": "T, all numbers at once", "mode": "full", "missions": 100,
           "statistic": "size", "what": "one block", "n": 200, "nominal": 0.95,
           "papers_seed": 1, "test_version": family_test_version()}  # fmt: skip
    cases = (
        ((189, 0.945, 0.905, 0.971, "calibrated"), REPRODUCED),
        # conservative: a reading it keeps may only be one it cannot tell apart
        ((199, 0.995, 0.972, 1.0, "NOT calibrated"), NO_VERDICT),
        # liberal: it rejects its truth too often, so a reading it keeps stands
        ((170, 0.85, 0.793, 0.895, "NOT calibrated"), REPRODUCED),
    )
    for (k, rate, low, high, word), want in cases:
        planted = {**row, "k": k, "rate": rate, "low": low, "high": high, "verdict": word}
        pd.DataFrame([planted], columns=list(COLUMNS)).to_csv(artifact, index=False)
        sec = Report(tmp_path, progress=False).section("t")
        table_verdict(sec, sec.report, "T", [near, near], paper, {"x": "x"}, 100)
        (v,) = sec.verdicts
        assert v.verdict == want
        assert v.check.startswith(
            f"size (the truth's papers of 10 missions, one block) {rate:.2f} [{low:.2f}, "
            f"{high:.2f}] of 200, {word}"
        )
    # a row of another test's version is stale: not quoted
    pd.DataFrame([{**row, "k": 189, "rate": 0.945, "low": 0.905, "high": 0.971,
                   "verdict": "calibrated", "test_version": "old"}],
                 columns=list(COLUMNS)).to_csv(artifact, index=False)  # fmt: skip
    sec = Report(tmp_path, progress=False).section("t")
    table_verdict(sec, sec.report, "T", [near, near], paper, {"x": "x"}, 100)
    assert sec.verdicts[0].verdict == REPRODUCED + INDICATIVE
