"""Scenario 4, foraging (not in the paper): how much caution the swarm learns as the
rich centre of the grid gets more dangerous, against robots whose traits stay fixed."""

from __future__ import annotations

import itertools

import pandas as pd

from abm.report import Report
from models.foraging.fast import FastForagingModel

RISKS = (0.0, 0.2, 0.4, 0.8)


def run(point: tuple[float, bool, int]) -> dict:
    """One run's metrics; module-level, so that ``report.map`` can send it to a worker.

    The compiled model: the same run as ``ForagingModel`` with the same seed."""
    risk, learn, seed = point
    return FastForagingModel(risk=risk, learn=learn, rng=seed).run()


def reproduce(report: Report) -> None:
    """Add the foraging section: one row per hazard risk, learning vs fixed traits."""
    sec = report.section("Scenario 4: foraging robots on a grid (not in the paper)")
    seeds = range(3 if report.quick else 10)
    points = list(itertools.product(RISKS, (True, False), seeds))
    results = iter(report.map(run, points, desc="foraging"))  # in the order of points
    rows = []
    for risk, learn in itertools.product(RISKS, (True, False)):
        runs = pd.DataFrame([next(results) for _ in seeds])
        rows.append({"risk": risk, "learn": learn, **runs.mean(numeric_only=True)})
    sec.text(
        f"Robots with traits [boldness, caution] forage for 200 steps; the hazard cells hold "
        f"4x the food. Means over {len(seeds)} seeds. Learning (eq. 5 with F = [food, "
        "penalty when hit], eq. 4) makes the swarm bolder than its random start, and less "
        "so the riskier the centre."
    )
    sec.table(pd.DataFrame(rows).drop(columns="steps"), floatfmt=".3f")
