"""Columns derived from a run's own columns, on a results table or on plain arrays."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import pandas as pd


@dataclass(frozen=True)
class ColumnDerive:
    """An :class:`~abm.studies.explore.ExploreSpec`'s ``derive`` written per run:
    ``columns(runs)`` returns the new columns (name -> one value per run) from the runs'
    columns, ``runs[name]`` being a results table's column or a numpy array. Called on a
    results table, it is a ``derive`` (the table with the new columns after its own); a
    calibration's particle, whose one mission costs less than a pandas frame of it, calls
    ``columns`` on plain arrays instead
    (:func:`abm.studies.calibrate.simulator.row_means`)."""

    columns: Callable[[Mapping[str, Any]], Mapping[str, Any]]

    def __call__(self, runs: pd.DataFrame) -> pd.DataFrame:
        extra = pd.DataFrame(dict(self.columns(runs)), index=runs.index)
        return pd.concat([runs, extra], axis=1)
