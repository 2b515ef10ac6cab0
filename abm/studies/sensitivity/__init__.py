"""Global sensitivity analysis of a scenario with SALib: Morris screening or Sobol indices
(Saltelli sampling) of every numeric end-of-run metric, the runs going through the sweep engine.

A factor is a numeric model parameter, or a field of a dict-valued parameter named with a
dot (``reading.robot_sigma`` sets ``params["reading"]["robot_sigma"]``). SALib draws the
sample points; each point becomes one design point of a sweep made of an explicit list of
points, replicated ``replications`` times with seeds spawned from one root seed, so a stopped
analysis resumes and any single run can be re-run alone.

Noise. By default the seeds are common random numbers (``seeds="common"``, the sweep's
``seed_per="replication"``): replication ``r`` runs every design point of one random stream
(below) with one seed, so the difference between two such points is the factors', not the
noise's. The output of a point is the mean of its ``r`` replications, so **the indices
describe the model averaged over those r seeds** (a function of the factors alone), not
one run and not the expectation over all seeds; more replications bring it closer to the
latter. ``seeds="independent"`` gives every run its own seed (noise then enters every
difference between points, and every index).

The null factor. Every analysis also samples a **null factor**, :data:`NULL` (``(null)``
in ``indices.csv``), on [0, 1] like the others (SALib's design), that changes the random
stream and nothing else: a point's stream is ``floor(null * STREAM_BINS)``, plus its
trajectory's index under Morris (:func:`null_streams`), and its runs' seeds are child
``(replication, stream)`` of ``SeedSequence(seed)`` (``abm.studies.sweep``'s ``streams``); the
model never sees it. Two points that differ in the null factor (or, Morris, lie on two
trajectories) are different random runs; two that share its stream share their seeds.
Exactly what is common under ``seeds="common"``: the runs of one replication at points of
one stream (Morris: the points of a trajectory before and after each step that moves a
real factor; Sobol: each row of A with its rows AB_i, i a real factor, and B's row with
AB_null's), which is every pair whose difference a real factor's index is made of. Its
index is what the estimator and the noise give a factor that does nothing but send the
runs down other random paths (a factor that changes nothing at all scores exactly 0 under
common seeds, and would be no reference).
Before the null factor the reference was a dummy that the seeds never saw, 0 +- 0 under
common seeds (folders written then are refused in one line: see
:func:`check_indices_folder`); the seeds of a sensitivity design therefore changed with it,
every other sweep's seeds are as they were.

Each index has SALib's bootstrap interval (:data:`RESAMPLES` resamples, level
:data:`CONF_LEVEL`: ``*_conf`` is the half-width, the normal quantile times the bootstrap
sd, so the interval is index +- conf); it covers the sampling of the factor space given the
seeds. ``above_noise`` is True where a factor's main index (mu* for Morris, ST for Sobol)
minus its conf exceeds the null factor's plus its conf. Measured
(``benchmarks/check_sensitivity.py``), a factor that only shifts the random stream is
above noise that way in at most 5 % of analyses (upper Clopper-Pearson bound) from
:data:`CALIBRATED_SAMPLES` on; below it every analysis warns in one line
(:func:`calibration_warning`). :func:`describe` turns a metric's rows into a sentence from
those intervals alone.
"""

from abm.studies.sensitivity.design import (
    CALIBRATED_SAMPLES,
    CONF_LEVEL,
    DUMMY,
    FIGURE,
    INDEX_COLUMNS,
    INDICES,
    METHODS,
    NULL,
    PROBLEM,
    RESAMPLES,
    SEEDS,
    STREAM_BINS,
    Factor,
    SensitivityWarning,
    calibration_warning,
    null_streams,
    parse_factor,
    points,
    problem,
    sample,
    typed_factors,
)
from abm.studies.sensitivity.indices import (
    analyze,
    describe,
    indices_figure,
    leader,
    main_index,
    mark_above_noise,
)
from abm.studies.sensitivity.run import (
    BOOKKEEPING,
    SensitivityResult,
    check_indices_folder,
    check_metrics,
    run_sensitivity,
)

__all__ = [
    "BOOKKEEPING",
    "CALIBRATED_SAMPLES",
    "CONF_LEVEL",
    "DUMMY",
    "FIGURE",
    "INDEX_COLUMNS",
    "INDICES",
    "METHODS",
    "NULL",
    "PROBLEM",
    "RESAMPLES",
    "SEEDS",
    "STREAM_BINS",
    "Factor",
    "SensitivityResult",
    "SensitivityWarning",
    "analyze",
    "calibration_warning",
    "check_indices_folder",
    "check_metrics",
    "describe",
    "indices_figure",
    "leader",
    "main_index",
    "mark_above_noise",
    "null_streams",
    "parse_factor",
    "points",
    "problem",
    "run_sensitivity",
    "sample",
    "typed_factors",
]
