"""analysis/search_power.py: the report's search procedure against planted truths, its rates
and the sentence the report prints beside "none found"."""

from __future__ import annotations

import pandas as pd

import analysis.search_power as sp


def test_one_quick_replicate_plants_a_truth_and_runs_the_reports_procedure(tmp_path):
    row = sp.replicate(0, True, tmp_path)
    assert row["settings"] == sp.settings(True)
    assert row["truth"].count("=") == len(row["truth"].split(";")) == 3  # the quick choices
    assert 1 <= row["tried"] <= 12 and row["confirmed"] >= 1  # 2 searches x 6 trials
    assert row["found_combined"] <= (row["found_table_7"] and row["found_table_6"])
    assert row["truth_confirmed"] <= row["truth_tried"]
    assert not list(tmp_path.iterdir())  # its folder removed
    assert sp.replicate(0, True, tmp_path) == row  # the replicate's seeds alone fix it


def _rows(found: list[bool], settings: str) -> pd.DataFrame:
    return pd.DataFrame(
        [
            {"replicate": b, "settings": settings, "truth": "a=1", "tried": 100,
             "truth_tried": b == 0, "confirmed": 10, "truth_confirmed": False,
             "found_table_7": True, "found_table_6": f, "found_combined": f,
             "best_p_combined": 0.01}
            for b, f in enumerate(found)
        ]
    )  # fmt: skip


def test_the_rates_and_the_sentence_follow_from_the_rows(tmp_path):
    path = tmp_path / "power.csv"
    assert sp.power_quote(False, path) is None  # not measured: nothing quoted
    _rows([True, False, False, False], "other settings").to_csv(path, index=False)
    assert sp.power_quote(False, path) is None  # measured at other settings only
    df = _rows([True, False, False, False], sp.settings(False))
    r = sp.rates(df).set_index("what")
    assert r.loc["some reading consistent with combined", "k"] == 1
    assert r.loc["some reading consistent with table_7", "k"] == 4
    assert r.loc["the truth's own reading tried", "k"] == 1
    df.to_csv(path, index=False)
    text = sp.power_quote(False, path)
    assert "found a reading consistent with both tables in 1 of 4 (0.25 [0.01, 0.81])" in text
    assert "tried the truth's own reading in 1 of 4" in text
    assert "about 75% of the time" in text


def test_the_checked_in_rows_are_at_the_reports_settings():
    """The report quotes the artifact only at its own settings: a change to the search's
    budget or the confirmation's missions leaves it unquoted until rerun."""
    df = pd.read_csv(sp.ARTIFACT)
    assert set(df.settings) == {sp.settings(False)}
    assert len(df) >= sp.TRUTHS and sp.power_quote(False) is not None
