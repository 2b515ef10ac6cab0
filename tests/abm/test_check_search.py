"""abm check --study search: the pruner's wrong drops counted against a planted truth, on a
model whose readings are a unit apart (tests/abm/search_models.py)."""

from __future__ import annotations

import optuna
import pytest

import abm.search as search
from abm.check import clopper_pearson, run_check
from abm.check_search import SearchCheck, plant_truth, search_replicate, summarize_search
from abm.cli import main
from abm.errors import UsageError
from abm.explore import load_spec

MODEL = "search_models:ChoiceModel"
CONFIG = SearchCheck(MODEL, ("k=0:1",), budget=12, min_missions=2, max_missions=4,
                     startup=4, paper_runs=30)  # fmt: skip


class AlwaysPrune(optuna.pruners.BasePruner):
    def prune(self, study, trial) -> bool:
        return True


def test_the_truth_is_planted_away_from_the_preset():
    spec = load_spec(MODEL)
    import numpy as np

    for b in range(20):
        truth, values = plant_truth(CONFIG, spec, [], np.random.SeedSequence(b))
        assert truth != spec.reading(0) and values == []


@pytest.mark.parametrize("pruner", ["halving", "always", "never"])
def test_wrong_drops_are_the_consistent_trials_the_pruner_dropped(tmp_path, monkeypatch, pruner):
    if pruner != "halving":
        made = AlwaysPrune() if pruner == "always" else optuna.pruners.NopPruner()
        monkeypatch.setattr(search, "counted_halving", lambda m0: made)
    row = search_replicate(CONFIG, 0, tmp_path / "w")
    assert row["trials"] == 12 and not (tmp_path / "w").exists()
    assert row["equivalent"] > 0 and row["truth_trials"] > 0  # the search met the truth
    if pruner == "always":  # every trial dropped at 2 missions: every consistent one wrongly
        assert row["pruned"] == 12 and row["equivalent_pruned"] == row["equivalent"]
        assert row["truth_lost"] == 1.0 and row["found"] == 0.0
    elif pruner == "never":
        assert row["pruned"] == row["equivalent_pruned"] == 0 and row["found"] == 1.0
    else:
        assert 0 < row["pruned"] < 12 and row["equivalent_pruned"] <= row["equivalent"]
    # readings are a unit apart: only the truth's reading can be consistent with it
    assert row["equivalent"] <= row["truth_trials"]


def test_the_summary_gives_clopper_pearson_intervals(tmp_path):
    summary = run_check(CONFIG.__class__(**{**CONFIG.__dict__, "truths": 2}), tmp_path / "c",
                        engine="serial", figure=False)  # fmt: skip
    first = summary.iloc[0]
    assert first.statistic == "pruner" and "cannot tell from the truth" in first.what
    assert (first.low, first.high) == pytest.approx(clopper_pearson(first.k, first.n))
    text = (tmp_path / "c" / "check.md").read_text()
    assert "- trials the test cannot tell from the truth, pruned at 12 trials" in text
    # the header counts replicates, not the trials pooled in a row's n
    assert "\n2 replicate(s) of 2 at " in text
    from abm.studies.check.run import report

    assert "\n2 replicate(s) of 20 at " in report(summary.assign(n=58), CONFIG, "x", replicates=2)
    import pandas as pd

    df = pd.read_csv(tmp_path / "c" / "check.csv")
    again = summarize_search(df, CONFIG)
    assert again.k.tolist() == summary.k.tolist() and again.n.tolist() == summary.n.tolist()


def test_bad_settings_are_refused():
    with pytest.raises(UsageError, match="max_missions must be above min_missions 2"):
        SearchCheck(MODEL, max_missions=2).checked()
    with pytest.raises(UsageError, match="budget"):
        SearchCheck(MODEL, budget=0).checked()


def test_the_command_checks_the_search(tmp_path, capsys):
    out = tmp_path / "c"
    argv = ["check", MODEL, "--study", "search", "--param", "k=0:1", "--truths", "1",
            "--budget", "6", "--max-missions", "4", "--out", str(out), "--engine", "serial",
            "--no-progress"]  # fmt: skip
    assert main(argv) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("- trials the test cannot tell from the truth, pruned at 6 trials")
    assert lines[-1].startswith("abm check: 1 replicate(s); root seed 0")


def test_the_tables_search_s_halving_by_domination_is_checked_too(tmp_path):
    """``objectives="tables"``: the multi-objective search prunes by domination
    (abm.search.dominated_out), and the check counts its wrong drops as the halving's."""
    config = SearchCheck(MODEL, ("k=0:1",), budget=12, min_missions=2, max_missions=4,
                         startup=4, paper_runs=30, objectives="tables")  # fmt: skip
    row = search_replicate(config, 0, tmp_path / "w")
    assert row["trials"] == 12 and row["equivalent"] > 0 and row["truth_trials"] > 0
    assert 0 < row["pruned"] < 12 and row["equivalent_pruned"] <= row["equivalent"]
    assert row["equivalent"] <= row["truth_trials"]
    with pytest.raises(UsageError, match="objectives"):
        SearchCheck(MODEL, objectives="both").checked()
