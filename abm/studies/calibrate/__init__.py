"""Which region of a scenario's loose numeric parameters reproduces the paper's tables:
approximate Bayesian computation by sequential Monte Carlo (pyabc's ABCSMC), readings as
competing models.

A calibration is over the scenario's reading space (its :class:`abm.studies.explore.ExploreSpec`,
found by :func:`abm.studies.explore.load_spec`): each reading given is one pyabc model (so the
output has posterior model probabilities: which reading the tables favour), each
``--param name=low:high`` one parameter with a uniform prior on [low, high], or a
log-uniform one for a scale parameter given with ``--log`` (sampled uniformly in log10).

**Distance = the explorer's score.** A particle (reading, parameters) runs ``missions``
runs at every condition of the targets and is scored exactly as ``abm explore`` scores a
reading (:func:`abm.studies.explore.score`: implausibility with both variances, a chi-square per
table): its distance is the combined reduced chi-square ``chi2 / dof`` (about 1 for a
reading that could have produced the numbers), so calibrate and explore agree on
"reproduces". The summary statistics kept per particle are the explorer's: every target's
mean and our se, every table's chi2 and p.

**Seeds.** pyabc's samplers reseed numpy from the operating system in every worker, so
its own randomness is not reproducible. :class:`SeededSampler` (pyabc's MappingSampler
over any ``concurrent.futures`` executor: the project's process pool or a dask cluster)
gives job ``j`` of generation ``t`` the seed ``SeedSequence(seed, spawn_key=(t + 1, j))``
for pyabc's proposals, and every simulation draws its runs' seeds from its particle
alone (the reading's index and the parameters' bits), never from global state. The result
does not depend on the number of workers or on timing; a killed run resumes from pyabc's
History (``DIR/abc.db``, written after every generation) and ends with the posterior an
uninterrupted run gives.

**What a posterior from ABC does and does not prove.** It says which parameter values
(and readings), inside the prior's ranges, give simulated tables within ``epsilon`` of the
paper's, weighted by how often. It is conditional on the model, the ranges, the
summaries and the threshold: mass piled at a range's edge says the range is too narrow,
not where the truth is; an epsilon that stays well above 1 says no region inside the
ranges reproduces the tables; a reading's posterior probability compares only the
readings given, and is reliable only as far as the populations are large enough to not
lose a reading by chance.
"""

from abm.studies.calibrate.prior import (  # noqa: F401
    CONFIG,
    DB,
    DENSITY_FIGURE,
    EDGE,
    GENERATIONS,
    MAX_TRIES,
    MOVED,
    NOISE,
    POSTERIOR,
    PREDICTIVE,
    PREDICTIVE_FIGURE,
    SIMULATIONS,
    SUMMARY,
    Prior,
    _one_reading_spec,
    _to_params,
    check_ends,
    choose_readings,
    make_priors,
    reading_label,
    reading_space,
)
from abm.studies.calibrate.results import (
    INTERVAL_MIN_PARTICLES,
    CalibrationResult,
    particle_interval,
    posterior_figure,
)
from abm.studies.calibrate.run import run_calibrate
from abm.studies.calibrate.simulator import (
    PilotFailed,
    Simulator,
    distance,
    failed_runs,
    first_failure,
    loaded_spec,
    particle_seed,
    pilot_noise,
    predictive_table,
    simulate,
    synthetic_targets,
)

__all__ = [
    "CONFIG",
    "DB",
    "DENSITY_FIGURE",
    "EDGE",
    "GENERATIONS",
    "INTERVAL_MIN_PARTICLES",
    "MAX_TRIES",
    "MOVED",
    "NOISE",
    "POSTERIOR",
    "PREDICTIVE",
    "PREDICTIVE_FIGURE",
    "SIMULATIONS",
    "SUMMARY",
    "CalibrationResult",
    "PilotFailed",
    "Prior",
    "Simulator",
    "check_ends",
    "choose_readings",
    "distance",
    "failed_runs",
    "first_failure",
    "loaded_spec",
    "make_priors",
    "particle_interval",
    "particle_seed",
    "pilot_noise",
    "posterior_figure",
    "predictive_table",
    "reading_label",
    "reading_space",
    "run_calibrate",
    "simulate",
    "synthetic_targets",
]
