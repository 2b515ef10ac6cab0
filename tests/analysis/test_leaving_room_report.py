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
    assert verdicts["Games at the best 8 s"] == "differs"
    assert verdicts["End state of the traits"] == "differs"
    assert verdicts["Claimed pattern gives the paper's times"] == "differs"
    assert (tmp_path / "leaving_room_traits.png").stat().st_size > 0
    assert (tmp_path / "leaving_room_exit_times.png").stat().st_size > 0
    assert "leaving_room_exit_times.png" in report.write().read_text()
