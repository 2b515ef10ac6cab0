"""The room section's verdicts (analysis/leaving_room.py) and their check
(analysis/room_check.py): a paper printed as the paper printed its own, and the
checked-in rows the section quotes (current for the test as it is)."""

from __future__ import annotations

import pandas as pd

from analysis.check_table import BOTH_MODES, headline_quotes
from analysis.leaving_room import (
    CHECK_ARTIFACT,
    LITERAL,
    N_SEEDS,
    PATTERN_A,
    TESTED,
    room_test_version,
)
from analysis.room_check import WORDS, main, one_run, paper_targets


def test_a_paper_prints_its_times_to_the_hundredth_and_its_end_pattern_in_words():
    run = pd.Series(one_run(LITERAL, 12))
    targets = {t.label: t for t in paper_targets(run)}
    assert targets["mean_total_time_mean"].paper == round(run.mean_total_time, 2)
    assert targets["std_total_time_mean"].paper == round(run.std_total_time, 2)
    assert targets["best_games_of_100"].paper == run.n_best_games
    words = [targets[k].paper for k in ("walk_trait_walker", "walk_trait_waiter",
                                        "walk_trait_middle")]  # fmt: skip
    assert all(w in WORDS for w in words)
    # the claimed pattern's fixed traits are its words exactly: walker 1, waiter 0, middle 0.5
    fixed = {t.label: t.paper for t in paper_targets(pd.Series(one_run(PATTERN_A, 3)))}
    assert (fixed["walk_trait_walker"], fixed["walk_trait_waiter"]) == (1.0, 0.0)
    assert fixed["walk_trait_middle"] == 0.5


def test_the_checked_in_rows_are_current_for_every_verdict_and_both_modes():
    """A changed test leaves the rows stale: rerun ``PYTHONPATH=. python -m
    analysis.room_check``."""
    df = pd.read_csv(CHECK_ARTIFACT)
    assert set(df.test_version.astype(str)) == {room_test_version()}, "rerun the check"
    assert set(df["mode"]) == {BOTH_MODES} and set(df.table) == set(TESTED)
    for item in TESTED:
        for quick in (True, False):
            for statistic in ("size", "power"):
                (q,) = headline_quotes(item, quick, N_SEEDS, room_test_version(),
                                       CHECK_ARTIFACT, paper="papers of {what}",
                                       statistic=statistic)  # fmt: skip
                assert q.n >= 200 and 0 <= q.low <= q.rate <= q.high <= 1


def test_the_check_counts_each_verdict_on_fresh_papers(tmp_path):
    out = tmp_path / "rows.csv"
    assert main(["--papers", "2", "--workers", "1", "--out", str(out)]) == 0
    df = pd.read_csv(out)
    assert len(df) == 2 * len(TESTED) and set(df.statistic) == {"size", "power"}
    assert ((df.n == 2) & (df.k <= df.n)).all()
