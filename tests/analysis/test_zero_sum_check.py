"""The zero-sum section's Table 3 verdicts (analysis/zero_sum.py) and their check
(analysis/zero_sum_check.py): the exploitability at printed frequencies and its rounding,
the two verdicts on the section's own runs, and the checked-in rows the section quotes
(current for the test as it is)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from abm.games import exploitability
from analysis.check_table import BOTH_MODES, headline_quotes
from analysis.paper import TABLE3
from analysis.readings import TABLE3_RESOLUTION
from analysis.zero_sum import (
    CHECK_ARTIFACT,
    CONVERGENCE,
    LABELS,
    N_SEEDS,
    NUMBERS,
    READINGS,
    TESTED,
    printed_exploitability,
    run_one,
    table3_test_version,
    table3_tests,
)
from analysis.zero_sum_check import main
from models.zero_sum.model import PAPER_PAYOFF


def test_the_printed_exploitability_is_v1_plus_v2_and_its_rounding_sd_the_gradients():
    # at the LP optimum (Table 2, exact) V1 + V2 is 0
    exact = [500 / 21, 300 / 14, 2300 / 42, 0, 500 / 14, 0, 400 / 7, 0, 100 / 14]
    optimum = dict(zip(LABELS, exact, strict=True))
    assert abs(printed_exploitability(optimum)[0]) < 1e-12
    value, sd = printed_exploitability(TABLE3)
    f = np.array([TABLE3[k] for k in LABELS]) / 100
    assert value == exploitability(PAPER_PAYOFF, f[:3], f[3:])
    # the rounding's sd by simulation: each frequency off by a uniform error of one 0.01 %
    gen = np.random.default_rng(5)
    err = gen.uniform(-0.5e-4, 0.5e-4, size=(20_000, len(f)))
    v = [exploitability(PAPER_PAYOFF, g[:3], g[3:]) for g in f + err]
    assert abs(np.std(v) / sd - 1) < 0.05
    assert sd > TABLE3_RESOLUTION  # V moves by more than one number's rounding


def _section_runs(name: str) -> pd.DataFrame:
    return pd.DataFrame([run_one(s, READINGS[name], 5000, 10)[0] for s in range(N_SEEDS)])


def test_the_section_keeps_classic_fictitious_play_and_rejects_the_literal_reading():
    classic = table3_tests(_section_runs("classic FP (eta=1, beliefs first)"))
    literal = table3_tests(_section_runs("literal (eta=0.1, paper order)"))
    assert classic[NUMBERS][1] == 8  # 9 frequencies and the payoff, one left out per player
    assert classic[NUMBERS][2] >= 0.05 and classic[CONVERGENCE][2] >= 0.05
    assert literal[CONVERGENCE][1] == 1 and literal[CONVERGENCE][2] < 1e-6
    assert literal[NUMBERS][2] < 0.05


def test_the_checked_in_rows_are_current_for_both_verdicts_and_both_modes():
    """A changed test leaves the rows stale: rerun ``PYTHONPATH=. python -m
    analysis.zero_sum_check``."""
    df = pd.read_csv(CHECK_ARTIFACT)
    assert set(df.test_version.astype(str)) == {table3_test_version()}, "rerun the check"
    assert set(df["mode"]) == {BOTH_MODES}
    for item in TESTED:
        for quick in (True, False):
            for statistic in ("size", "power"):
                (q,) = headline_quotes(item, quick, N_SEEDS, table3_test_version(),
                                       CHECK_ARTIFACT, paper="papers of {what}",
                                       statistic=statistic)  # fmt: skip
                assert q.n >= 200 and 0 <= q.low <= q.rate <= q.high <= 1
                assert q.what.startswith("papers of one run of ")
        assert not headline_quotes(item, True, N_SEEDS, "stale", CHECK_ARTIFACT)


def test_the_check_counts_each_verdict_on_fresh_papers(tmp_path):
    out = tmp_path / "rows.csv"
    assert main(["--papers", "3", "--workers", "1", "--out", str(out)]) == 0
    df = pd.read_csv(out)
    assert len(df) == 2 * len(TESTED) and set(df.statistic) == {"size", "power"}
    assert ((df.n == 3) & (df.k <= df.n) & (df.low <= df.rate) & (df.rate <= df.high)).all()
    assert set(df[df.statistic == "size"].verdict) <= {"calibrated", "undecided",
                                                      "NOT calibrated"}  # fmt: skip
