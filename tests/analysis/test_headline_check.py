"""analysis/headline_check.py: the size of the report's family-wise table tests when the
truth made the paper, on planted normal missions (nominal), and the checked-in rows the
report quotes (current for the test as it is)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from analysis.check_table import HEADLINE_ARTIFACT, headline_quotes
from analysis.headline_check import check, numbers, tables, trends
from analysis.tracking import MISSIONS, PAPER_RUNS, family_test_version


def _planted(ours: int, papers: int) -> dict[str, pd.DataFrame]:
    """Normal missions for every table's numbers: two blocks of ``ours`` per N, then the
    papers' 10 missions each (block 0)."""
    gen = np.random.default_rng(31)
    frames = {}
    for paper_table, _, params, _ in tables().values():
        key = params["shot_model"]
        cols = sorted(
            {c for _, cs, ps, _ in tables().values() if ps == params for c in cs.values()}
            | {c for k, _, c in numbers().values() if k == key}
        )
        rows = []
        for n in paper_table:
            for block, count in ((1, ours), (2, ours), (0, papers * PAPER_RUNS)):
                for i in range(count):
                    row = {"N": n, "block": block, "paper": i // PAPER_RUNS if not block else -1}
                    rows.append(row | {c: gen.normal(3.0, 1.5) for c in cols})
        frames[key] = pd.DataFrame(rows)
    return frames


def test_the_family_test_keeps_a_normal_truth_at_its_nominal_size():
    papers = 200
    out = check(_planted(200, papers), {"full": 200}, papers)
    size = out[out.statistic == "size"]
    assert len(size) == len(tables()) + len(numbers()) + len(trends())
    tests = size[size.nominal == 0.95]  # the tables' tests and the trends' Welch tests
    assert set(tests.table) == set(tables()) | set(trends())
    half = 4 * math.sqrt(0.05 * 0.95 / papers)
    assert tests.rate.between(0.95 - half, 0.95 + half).all(), tests[["table", "rate"]]
    words = out[out.statistic == "verdict"].groupby(["table", "mode"]).k.sum()
    assert (words == papers).all()  # every paper gets one of the three verdicts
    bands = size[size.nominal == 0.90]
    assert set(bands.table) == set(numbers())
    half = 4 * math.sqrt(0.10 * 0.90 / papers)
    assert bands.rate.between(0.90 - half, 0.90 + half).all(), bands[["table", "rate"]]


def test_the_checked_in_rows_are_current_for_every_table_verdict_the_report_draws():
    """A changed family test (or block_test) leaves the rows stale: rerun
    ``PYTHONPATH=. python -m analysis.headline_check``."""
    df = pd.read_csv(HEADLINE_ARTIFACT)
    assert set(df.test_version.astype(str)) == {family_test_version()}, "rerun the check"
    for table in [*tables(), *numbers(), *trends()]:
        for quick, missions in ((True, MISSIONS[0]), (False, MISSIONS[1])):
            (q,) = headline_quotes(table, quick, missions, family_test_version(), paper="{what}")
            assert q.n >= 200 and 0 <= q.low <= q.rate <= q.high <= 1
