"""The report's "Searching the whole reading space" section: what it says is what it ran,
its verdicts are the confirmation's on fresh seeds, and it is the same text every time."""

from __future__ import annotations

import pandas as pd
import pytest

import analysis.search_report as sr
from abm.report import Report
from abm.search import FRONT, SEARCH


def _confirm_rows(verdict, k):
    from analysis.check_table import confirm_sizes_text

    sizes = confirm_sizes_text(sr.QUICK_CONFIRM, sr.CONFIRM_SCREEN)
    return [
        {"scenario": "tracking", "study": "explore", "mode": "quick", "sizes": sizes,
         "statistic": "size", "what": what, "k": k, "n": 40, "rate": k / 40, "low": 0.8,
         "high": 0.99, "nominal": 0.95, "verdict": verdict, "seed": 1, "commit": "abc",
         "test_version": "v", "wall_s": 1.0}
        for what in ("table_7", "table_6", "table_6_as_one_run", "combined")
    ]  # fmt: skip


@pytest.fixture
def artifact(tmp_path, monkeypatch):
    """The section quotes the check written here (not the checked-in artifact's rows)."""
    import analysis.check_table as check_table

    def write(rows):
        path = tmp_path / f"checks-{len(rows)}-{rows[0]['verdict'] if rows else ''}.csv"
        pd.DataFrame(rows, columns=list(check_table.COLUMNS)).to_csv(path, index=False)
        monkeypatch.setattr(check_table, "ARTIFACT", path)

    return write


def _section(tmp_path, name):
    report = Report(tmp_path / name, quick=True, progress=False, engine="serial")
    sr.reproduce_search(report)
    return report.sections[0], tmp_path / name / "sweeps" / "search-tracking"


def test_the_quick_section_says_what_it_ran_and_is_deterministic(tmp_path, artifact):
    artifact(_confirm_rows("calibrated", 38))
    sec, out = _section(tmp_path, "a")
    text = sec.render()
    repeats, budget, _ = sr.QUICK_SEARCH
    assert f"{repeats} independent searches" in text and f"each {budget} trials" in text
    assert "quick: the reduced space, not the whole 14,155,776" in text
    tables = [pd.read_csv(out / f"repeat-{k}" / SEARCH) for k in range(repeats)]
    choices = ["trait_denominator", "shot_form", "shielding"]
    tried = {tuple(map(str, r)) for t in tables for r in t[choices].itertuples(index=False)}
    assert f"In all {sum(map(len, tables))} trials tried {len(tried)} distinct readings" in text
    # the confirmation runs every reading on a front (and the bests) again on fresh seeds
    front = pd.concat([pd.read_csv(out / f"repeat-{k}" / FRONT) for k in range(repeats)])
    fronts = {tuple(map(str, r)) for r in front[choices].itertuples(index=False)}
    confirmed = pd.read_csv(out / "confirm" / "explore.csv")
    assert fronts <= {tuple(map(str, r)) for r in confirmed[choices].itertuples(index=False)}
    assert f"run again at {sr.QUICK_CONFIRM} missions per condition" in text
    n = len(confirmed)
    for v in sec.verdicts:  # the verdicts count the confirmed readings, quick marked
        assert f"of {n} confirmed readings" in v.ours and v.why.startswith("quick: the 8-reading")
    table7 = next(v for v in sec.verdicts if v.item.endswith("consistent with Table 7"))
    k7 = int((confirmed.verdict_table_7 == "consistent").sum())
    assert table7.ours.startswith(f"{k7} of {n}") and (table7.verdict == "reproduced") == (k7 > 0)
    assert "**What the search supports:**" in text and "its null" in text
    # each verdict quotes the check of its own table at the confirmation's size
    assert all(v.check.startswith("size (") and "of 40, calibrated" in v.check
               for v in sec.verdicts)  # fmt: skip
    assert table7.check.startswith("size (table_7) 0.95")
    assert f"Check of the combined test at {sr.QUICK_CONFIRM} missions per condition" in text
    again, _ = _section(tmp_path, "b")
    assert again.render() == text and again.verdicts == sec.verdicts


def test_a_confirmation_whose_check_is_not_calibrated_draws_no_verdict(tmp_path, artifact):
    from abm.report import NO_VERDICT

    artifact(_confirm_rows("NOT calibrated", 26))
    sec, _ = _section(tmp_path, "c")
    assert sec.verdicts and all(v.verdict == NO_VERDICT for v in sec.verdicts)
    assert all("not calibrated at this size (size (" in v.why for v in sec.verdicts)
    text = sec.render()
    assert "**What the search supports:** nothing yet about Tables 7 and 6 together" in text
    artifact([])  # no check at this size: the verdicts are drawn and say so beside them
    sec, _ = _section(tmp_path, "d")
    assert all(v.verdict != NO_VERDICT for v in sec.verdicts)
    assert all(v.check.startswith("not checked at this size") for v in sec.verdicts)
    assert "not checked at this size" in sec.render()
