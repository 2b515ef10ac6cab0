"""The `abm reproduce` section of scenario 2 runs and gives its verdicts (quick mode)."""

from __future__ import annotations

from abm.report import Report
from analysis.leaving_room import reproduce


def test_quick_section_has_its_verdicts_and_figures(tmp_path):
    report = Report(tmp_path, quick=True, progress=False)
    reproduce(report)
    (section,) = report.sections
    verdicts = {v.item: v.verdict for v in section.verdicts}
    assert verdicts["Best total time"] == "reproduced"
    # the explorer's test, each verdict checked (analysis/room_check.py)
    whys = {v.item: v.why for v in section.verdicts}
    checks = {v.item: v.check for v in section.verdicts}
    time = "Time to leave, all numbers at once (literal reading, traits carried)"
    assert verdicts[time] == "differs" and "calibrated" in checks[time]
    assert "power: when another reading made the paper" in whys[time]
    # the end pattern's test is conservative (its words carry less error than it allows):
    # its rejection still holds at its level, so the verdict is drawn and the check says so
    end = "End pattern (literal reading, traits carried)"
    assert verdicts[end] == "differs" and "so its rejection holds" in checks[end]
    assert verdicts["The claimed end pattern gives the paper's times"] == "differs"
    assert (tmp_path / "leaving_room_traits.png").stat().st_size > 0
    assert (tmp_path / "leaving_room_exit_times.png").stat().st_size > 0
    assert "leaving_room_exit_times.png" in report.write().read_text()


def test_the_end_pattern_sorts_the_side_robots_as_a_row_max_and_min_would():
    """The explorer's derived columns of the room: the side robots' final walk traits as
    walker (the larger) and waiter, NaN skipped as pandas' row max/min skip it, the
    middle robot's as it is; the other columns and the index untouched."""
    import numpy as np
    import pandas as pd

    from analysis.readings import _room_end_pattern

    nan = float("nan")
    runs = pd.DataFrame(
        {"final_walk_trait_1": [0.9, 0.1, nan, nan], "final_walk_trait_2": [0.5, 0.4, 0.3, 0.2],
         "final_walk_trait_3": [0.2, 0.8, 0.7, nan], "status": ["ok"] * 4},
        index=[3, 5, 7, 9],
    )  # fmt: skip
    out = _room_end_pattern(runs)
    side = runs[["final_walk_trait_1", "final_walk_trait_3"]]
    same = {"check_names": False, "check_exact": True}
    pd.testing.assert_series_equal(out.walk_trait_side_high, side.max(axis=1), **same)
    pd.testing.assert_series_equal(out.walk_trait_side_low, side.min(axis=1), **same)
    assert np.array_equal(out.walk_trait_middle, runs.final_walk_trait_2)
    pd.testing.assert_frame_equal(out[runs.columns], runs, check_exact=True)
