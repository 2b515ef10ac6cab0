"""Simulation-based calibration of the explorer's verdicts (``abm check``): truths drawn from
a scenario's reading space, synthetic papers made from them, the study run as a user runs it.

A replicate ``b`` draws its seeds from ``SeedSequence(seed, spawn_key=(b,))`` alone, so a
check gives the same ``check.csv`` on any engine and any number of workers, resumed or not.
For the explore study a replicate picks a truth (reading ``b mod size`` when ``truths`` covers
the space, else one drawn from the replicate's generator; ``truth`` fixes it), makes a
synthetic paper from one run of the truth per condition on fresh seeds (the spec's fixed
parameters give the paper's n, as they give every run; ``se`` from the spec's targets, or
the sd of ``reference_runs`` runs of the truth), then runs :func:`abm.studies.explore.run_explore`
on fresh seeds against those targets, as ``abm explore --targets`` would, and records the
truth's verdicts, its rank, every other reading's verdict, the leader's P(rank 1) and,
with ``race``, why the race stopped and whether it stopped on a wrong leader; and the
most probable reading (highest P(truth)), its P(truth) and the truth's.

Rates are reported with Clopper-Pearson (exact binomial) intervals
(``scipy.stats.binomtest(k, n).proportion_ci(method="exact")``); a statistic is called
calibrated when its interval holds the nominal value.
"""

from abm.studies.check.common import (  # noqa: F401
    CHECK_CSV,
    CHECK_JSON,
    CHECK_MD,
    CHECK_PNG,
    LEVEL,
    RELIABILITY_BINS,
    SE_SOURCES,
    STUDIES,
    _int_seed,
    _rate,
    _run_points,
    clopper_pearson,
    replicate_seed,
)
from abm.studies.check.explore import (
    ExploreCheck,
    check_spec,
    default_replications,
    explore_replicate,
    pick_truth,
    reliability_rows,
    summarize,
    synthetic_targets,
)
from abm.studies.check.run import AT_MOST, MAX_WIDTH, draw, read_check, report, run_check, verdict

__all__ = [
    "AT_MOST",
    "CHECK_CSV",
    "CHECK_JSON",
    "CHECK_MD",
    "CHECK_PNG",
    "LEVEL",
    "MAX_WIDTH",
    "RELIABILITY_BINS",
    "SE_SOURCES",
    "STUDIES",
    "ExploreCheck",
    "check_spec",
    "clopper_pearson",
    "default_replications",
    "draw",
    "explore_replicate",
    "pick_truth",
    "read_check",
    "reliability_rows",
    "replicate_seed",
    "report",
    "run_check",
    "summarize",
    "synthetic_targets",
    "verdict",
]
