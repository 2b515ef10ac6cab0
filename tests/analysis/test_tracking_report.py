"""The `abm reproduce` section of scenario 3 runs and gives its verdicts (quick mode)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from abm.report import Report
from analysis.tracking import reproduce, ten_run_band


def test_quick_section_has_its_tables_figures_and_verdicts(tmp_path):
    report = Report(tmp_path, quick=True, progress=False)
    reproduce(report)
    (section,) = report.sections
    verdicts = {v.item: v.verdict for v in section.verdicts}
    assert verdicts["Mission time grows with N (Table 7)"] == "reproduced"
    assert verdicts["Cooperation is the largest trait for N >= 20 (eq. 46)"] == "reproduced"
    assert verdicts["Robots huddle in one tight group (eq. 46)"] == "reproduced"
    # the printed eq. 46-47 gradient forms do not locate the target (paper-notes)
    assert verdicts["Literal eq. 46-47 gradient forms locate the target"] == "differs"
    assert sum(k.startswith("Table 7, N=") for k in verdicts) == 9
    assert sum(k.startswith("Table 6, N=") for k in verdicts) == 3
    text = report.write().read_text()
    for name in ("figure4", "figure5", "figures6to8"):
        assert (tmp_path / f"tracking_{name}.png").stat().st_size > 10_000
        assert f"tracking_{name}.png" in text
    assert "**Table 7**" in text and "**Table 6**" in text and "**Huddling**" in text


def test_ten_run_band_is_the_spread_of_ten_mission_means():
    v = pd.Series(np.random.default_rng(1).normal(10.0, 3.0, size=400))
    lo, hi = ten_run_band(v)
    # a mean of 10 draws from the sample has sd s / sqrt(10); 5-95% is +- 1.645 of that
    half = 1.645 * v.std(ddof=0) / np.sqrt(10)
    assert abs(lo - (v.mean() - half)) < 0.1 and abs(hi - (v.mean() + half)) < 0.1
    assert all(np.isnan(ten_run_band(pd.Series([np.nan, np.nan]))))
