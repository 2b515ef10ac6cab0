"""The report's "Searching the whole reading space" section: what it says is what it ran,
its verdicts are the confirmation's on fresh seeds, and it is the same text every time."""

from __future__ import annotations

import pandas as pd

import analysis.search_report as sr
from abm.report import Report
from abm.search import FRONT, SEARCH


def _section(tmp_path, name):
    report = Report(tmp_path / name, quick=True, progress=False, engine="serial")
    sr.reproduce_search(report)
    return report.sections[0], tmp_path / name / "sweeps" / "search-tracking"


def test_the_quick_section_says_what_it_ran_and_is_deterministic(tmp_path):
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
    again, _ = _section(tmp_path, "b")
    assert again.render() == text and again.verdicts == sec.verdicts
