"""The checks behind the report: the artifact is at the report's current sizes and test, and
the report shows each verdict's check beside it and withholds a verdict its check fails."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

import analysis.check_table as check_table
from abm.report import DIFFERS, NO_VERDICT, REPRODUCED, Report
from abm.studies.report import INDICATIVE
from analysis.check_table import ARTIFACT, COLUMNS, RERUN, explore_sizes_text, mode_of

ROOT = Path(__file__).resolve().parents[2]


def _row(scenario, study, quick, sizes, statistic, what, k, n, low, high, nominal, verdict):
    return {"scenario": scenario, "study": study, "mode": mode_of(quick), "sizes": sizes,
            "statistic": statistic, "what": what, "k": k, "n": n, "rate": k / n, "low": low,
            "high": high, "nominal": nominal, "verdict": verdict, "seed": 1, "commit": "abc",
            "test_version": "v", "wall_s": 1.0}  # fmt: skip


@pytest.fixture
def fake_artifact(tmp_path, monkeypatch):
    """Point the report at a small artifact written from the rows given."""

    def write(rows):
        path = tmp_path / f"checks-{len(rows)}.csv"
        pd.DataFrame(rows, columns=list(COLUMNS)).to_csv(path, index=False)
        monkeypatch.setattr(check_table, "ARTIFACT", path)
        return path

    return write


def test_the_artifact_is_at_the_reports_sizes_and_its_tests_version():
    from analysis.checks import jobs, study_version

    art = pd.read_csv(ARTIFACT, keep_default_na=False, na_values=[""])
    current = {(j.scenario, j.study, mode_of(j.quick), j.sizes) for j in jobs()}
    stale = set(map(tuple, art[["scenario", "study", "mode", "sizes"]].to_numpy())) - current
    assert not stale, f"{ARTIFACT.name} holds checks at sizes no report runs: {stale}; rerun"
    for job in jobs():
        rows = art[
            (art.scenario == job.scenario) & (art.study == job.study)
            & (art["mode"] == mode_of(job.quick)) & (art.sizes == job.sizes)
        ]  # fmt: skip
        assert len(rows), f"{job.name} at {job.sizes} is not in {ARTIFACT.name}: rerun `{RERUN}`"
        versions = set(rows.test_version)
        assert versions == {study_version(job.study)}, (
            f"{job.name} was checked on test version {versions}, the code is now "
            f"{study_version(job.study)}: rerun `{RERUN}`"
        )
        assert (rows.n > 0).any() and ((0 <= rows.k) & (rows.k <= rows.n)).all()
        counted = rows[rows.n > 0]  # a race check may have no race stopped at the confidence
        assert ((counted.low <= counted.rate) & (counted.rate <= counted.high)).all()


def test_every_tested_module_is_the_code_itself_not_an_old_paths_alias():
    """An old path (abm.explore) is a three-line file that makes itself the moved module:
    hashing it would miss every change to the code the verdicts rest on."""
    import importlib

    from analysis.checks import TESTED, _files

    for study, modules in TESTED.items():
        for name in modules:
            assert importlib.import_module(name).__name__ == name, (study, name)
            files = _files(name)
            assert files, (study, name)
            for path in files:
                assert "sys.modules[__name__]" not in path.read_text(), (study, path)
    # the old paths the studies had are aliases: their files hold no code to hash
    for old in ("explore", "calibrate", "sensitivity", "check"):
        assert importlib.import_module(f"abm.{old}").__name__ != f"abm.{old}"
        assert len((ROOT / "abm" / f"{old}.py").read_text().splitlines()) < 10
    # every module of the studies' packages is hashed: explore's six parts (P(truth)'s
    # temperature among them), calibrate's seven (pyabc_parts among them)
    explore = _files("abm.studies.explore")
    assert len(explore) == 7 and len(_files("abm.studies.calibrate")) == 8
    assert any(path.name == "temperature.py" for path in explore)


def test_the_version_follows_the_code_not_its_comments_or_layout():
    from analysis.checks import _code_tokens

    a = _code_tokens('def f(x):\n    """Doc."""\n    return x + 1  # one\n')
    b = _code_tokens("def f(x):\n\n    return (\n        x + 1\n    )\n")
    assert a == b
    assert a != _code_tokens("def f(x):\n    return x + 2\n")


def test_each_explore_verdict_shows_its_check_and_a_not_calibrated_one_is_withheld(
    tmp_path, fake_artifact
):
    from test_explore_report import noisy_explore

    from abm.explore import _slug
    from analysis import explore_report

    res = noisy_explore(tmp_path)
    scenario, slug = res.spec.scenario, _slug(res.tables[0])
    sizes = explore_sizes_text(2, 20, 0.95, None)
    lead = float(res.meta["leader_p_rank1"])
    fake_artifact([
        # conservative: the verdict it would draw (some reading consistent) is withheld
        _row(scenario, "explore", True, sizes, "size", slug, 80, 80, 0.96, 1.0, 0.95,
             "NOT calibrated"),
        _row(scenario, "explore", True, sizes, "size", "combined", 76, 80, 0.877, 0.986,
             0.95, "calibrated"),
        _row(scenario, "explore", True, sizes, "reliability", "P(rank 1) in [0, 1]", 30, 40,
             0.59, 0.87, lead, "undecided"),
        # another size of the same scenario: never quoted
        _row(scenario, "explore", True, "r = 3, budget = 20, confidence = 0.95", "size",
             "combined", 1, 80, 0.0, 0.07, 0.95, "NOT calibrated"),
    ])  # fmt: skip
    report = Report(tmp_path, quick=True, progress=False)
    sec = report.section("readings")
    explore_report._explore_block(sec, res, 6, checked=(True, sizes))
    text = sec.render()
    by_item = {v.item: v for v in sec.verdicts}
    table = by_item[f"{scenario}: some reading is consistent with {res.tables[0]}"]
    assert table.verdict == NO_VERDICT
    assert table.why == (
        f"no verdict: the test is not calibrated at this size (size ({slug}) 1.00 "
        "[0.96, 1.00] of 80, NOT calibrated)"
    )
    both = by_item[f"{scenario}: one reading is consistent with every ranked table"]
    assert both.verdict != NO_VERDICT
    assert both.check == "size (combined) 0.95 [0.88, 0.99] of 80, calibrated"
    assert "| Check |" in text and "0.95 [0.88, 0.99] of 80, calibrated" in text
    assert "1 of 2 verdict(s) not drawn" in text
    assert "reliability (P(rank 1) in [0, 1]) 0.75 [0.59, 0.87] of 40, undecided" in text
    # a report whose sizes were never checked says so and marks its verdicts indicative
    sec2 = report.section("unchecked")
    explore_report._explore_block(sec2, res, 6, checked=(False, sizes))
    assert {v.verdict for v in sec2.verdicts} <= {REPRODUCED + INDICATIVE, "differs" + INDICATIVE}
    assert all(v.check.startswith("not checked at this size") for v in sec2.verdicts)


def test_the_head_counts_withheld_verdicts_apart_and_unchecked_sections_keep_their_table(
    tmp_path,
):
    report = Report(tmp_path, quick=True, progress=False)
    plain = report.section("plain")
    plain.verdict("a", "1", "1", True)
    checked = report.section("checked")
    checked.verdict("b", "1", "1", True, check="size 0.95 [0.9, 0.99] of 80, calibrated")
    checked.verdict("c", "1", "2", False, check="size 0.6 [0.5, 0.7] of 80, NOT calibrated",
                    withhold=True)  # fmt: skip
    checked.verdict("d", "1", "1", True, check="size 1.0 [0.63, 1.0] of 8, undecided",
                    indicative=True)  # fmt: skip
    assert "Check" not in plain.render()  # no check given: the table as before
    text = report.write().read_text()
    assert "**2 of 2 checks reproduced**" in text and "1 more not drawn" in text
    assert "1 more indicative only (1 of them reproduced)" in text
    assert "| c | 1 | 2 | no verdict | no verdict: the test is not calibrated" in text
    assert "| d | 1 | 1 | reproduced (indicative) | indicative only: the check does not" in text
    assert "1 of 3 verdict(s) indicative only" in text


def test_the_calibration_verdict_is_withheld_when_its_coverage_fails(tmp_path):
    from test_calibration_report import _result

    from analysis.calibration_report import CASES, _describe
    from analysis.check_table import Quote

    bad = [Quote("coverage", "eta", 3, 8, 0.375, 0.085, 0.755, "NOT calibrated")]
    unsure = [Quote("coverage", "eta", 8, 8, 1.0, 0.631, 1.0, "undecided")]
    good = [Quote("coverage", "eta", 36, 40, 0.9, 0.763, 0.972, "calibrated")]
    texts = []
    cases = ((bad, NO_VERDICT), (unsure, REPRODUCED + INDICATIVE), (good, REPRODUCED))
    for quotes, word in cases:
        sec = Report(tmp_path, quick=True, progress=False).section("calibration")
        _describe(sec, CASES[0], _result(tmp_path, best=0.5, edge=False, few=10), quotes)
        (v,) = sec.verdicts
        assert v.verdict == word and v.check == quotes[0].text()
        texts.append(sec.render())
    assert "(coverage (eta) 0.38 [0.09, 0.76] of 8, NOT calibrated)" in texts[0]
    assert "1 of 1 verdict(s) not drawn" in texts[0] and "not drawn" not in texts[1]
    assert "1 of 1 verdict(s) indicative only" in texts[1]
    assert "indicative" not in texts[2] and "not drawn" not in texts[2]


def test_the_sensitivity_section_quotes_the_null_factors_check(tmp_path, monkeypatch,
                                                                fake_artifact):  # fmt: skip
    from test_explore_report import _indices

    from abm.sensitivity import SensitivityResult
    from analysis import explore_report

    def fake(model, method, factors, out, **kw):
        from types import SimpleNamespace

        res = SensitivityResult(out, method, _indices(), [], 70, 280,
                                SimpleNamespace(failed=0, stored_failed=0))  # fmt: skip
        res.figure.parent.mkdir(parents=True)
        res.figure.write_bytes(b"png")
        return res

    monkeypatch.setattr(explore_report, "run_sensitivity", fake)
    fake_artifact([
        _row("tracking", "sensitivity", False, "samples = 10, r = 4", "false_positive", "any",
             3, 20, 0.032, 0.379, 0.05, "NOT calibrated"),
    ])  # fmt: skip
    report = Report(tmp_path, quick=False, progress=False)
    explore_report.reproduce_sensitivity(report)
    text = report.sections[0].render()
    assert "false-positive (any) 0.15 [0.03, 0.38] of 20, NOT calibrated" in text
    assert "The check says NOT calibrated: read it as indicative only." in text


def test_the_power_sentence_gives_the_median_and_the_lowest_with_its_interval():
    from analysis.check_table import Quote, power_sentence

    counts = ((0, 40), (1, 12), (2, 38))
    rows = [
        Quote("power", f"reading {r}", k, 40, k / 40, max(0.0, k / 40 - 0.1),
              min(1.0, k / 40 + 0.05), "no nominal")
        for r, k in counts
    ]  # fmt: skip
    text = power_sentence(rows)
    assert "in 0.95 of the papers at the median over 3 readings" in text
    assert "0.30 [0.20, 0.35] of 40 at the lowest (reading 1)" in text
    assert power_sentence([]) == ""


def test_a_miscalibrated_size_withholds_only_the_verdict_it_undermines():
    """A conservative test (its truth kept more often than nominal) rejects at most at its
    level: its *differs* is drawn, its *reproduced* withheld. A liberal one rejects too
    often: its *reproduced* is drawn, its *differs* withheld. Other statistics (coverage)
    and an unknown verdict withhold as before."""
    from analysis.check_table import Quote, check_cell

    conservative = [Quote("size", "t", 200, 200, 1.0, 0.982, 1.0, "NOT calibrated", 0.95)]
    liberal = [Quote("size", "t", 160, 200, 0.8, 0.74, 0.85, "NOT calibrated", 0.95)]
    coverage = [Quote("coverage", "eta", 40, 40, 1.0, 0.91, 1.0, "NOT calibrated", 0.90)]
    assert check_cell(conservative, DIFFERS) == {
        "check": conservative[0].text() + ": conservative (it keeps its truth more often "
        "than nominal), so its rejection holds at its level",
        "withhold": False, "indicative": False,
    }  # fmt: skip
    assert check_cell(conservative, REPRODUCED)["withhold"]
    assert not check_cell(liberal, REPRODUCED)["withhold"]
    assert "liberal" in check_cell(liberal, REPRODUCED)["check"]
    assert check_cell(liberal, DIFFERS)["withhold"]
    assert check_cell(coverage, DIFFERS)["withhold"] and check_cell(liberal)["withhold"]
    # an undecided row beside an excused one still marks the verdict indicative
    unsure = Quote("size", "u", 8, 8, 1.0, 0.63, 1.0, "undecided", 0.95)
    cell = check_cell([*conservative, unsure], DIFFERS)
    assert not cell["withhold"] and cell["indicative"]
