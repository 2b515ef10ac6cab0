"""Which reading of a paper reproduces which of its numbers: a full factorial over a
scenario's documented reading choices, each reading tested against the published numbers.

A scenario describes its reading space in an :class:`ExploreSpec` (advertised in the
``abm.explore`` entry-point group, so the framework imports no scenario): the choices and
their options, how a choice becomes model parameters, the conditions the paper's numbers
were measured under (N = 10 / 20 / 50 robots, a shot model, ...) and the numbers themselves
as :class:`Target` s, each with the standard error of the paper's own value. Targets are
data too: :func:`read_targets` reads any table as a CSV (``table,name,value,se`` or
``sd`` and ``n`` instead of ``se``), :func:`write_targets` writes a spec's own.

Both sides are noisy, so both variances count. Per number the implausibility is ``|mean_ours
- paper| / sqrt(se_paper^2 + se_ours^2)``, ``se_ours`` the reading's own sd at the target's
condition, moderated over the readings (:func:`moderated_se`: a few runs' variance pooled
with the readings' fitted prior, Smyth 2004, so an sd of ~0 from 3 runs is not taken at its
word; readings of very different scales keep their own), / sqrt(its runs) (0 with one run:
then only the paper's error counts). A target declared as the paper's runs
(``Target.paper_runs``: the paper's number is that many runs of a model like ours) takes
each reading's own noise instead of its se (:func:`paper_noise`: under "reading j made the
paper" both sides' variances are j's, ``s_j^2 (1 / n + 1 / paper_runs)``, plus the paper's
rounding); one whose se is also the sd of those runs (``se_dof``) has that sd pooled into
``s_j^2`` (:func:`pooled_with_paper`, the two-sample t test's pooled variance). Per table
the numbers measured on the same runs (one condition) are correlated; their correlation is
the pooled within-reading correlation of our runs at that condition, shrunk toward the
identity (Ledoit-Wolf), taken for both sides. Numbers that sum to a constant on every run
(traits, frequencies) are declared in the spec's ``dependent``, never inferred from a few
runs: the last of each group is left out of the statistic (and named,
:func:`dependent_dropped`), every other published number is kept. A block's statistic is
``d' V^-1 d``, ``V`` the sum of both sides' covariances, referred to ``F(k, nu)`` with the
degrees of freedom of our estimated variances (:func:`block_test`); its p-value is carried
as the chi-square with ``k`` dof of the same p, so blocks and tables add: a table's ``chi2``
and ``dof`` sum over its conditions, ``p = P(chi2_dof >= chi2)`` (scipy.stats' value, from
scipy.special: abm.core.distributions) and the verdict is "consistent" when ``p >= alpha``
(0.05), else "rejected". The combined statistic sums chi2 and dof over the spec's
``combined`` tables; readings are ranked by ``score = chi2 / dof`` (the reduced chi-square:
about 1 for a reading that could have produced the numbers), equivalent to ranking by the
combined p as every reading has the same dof.
p-values are per reading, not corrected for the number of readings compared. P(rank 1)
(:func:`rank_probability`) resamples our runs and the paper's numbers (by their se), so
readings the paper cannot separate share it: it says how stable the ranking is. P(truth)
(``p_truth``, :func:`truth_probability`) is the posterior probability that a reading made
the paper's numbers, a uniform prior over the readings compared and, per block, the
multivariate-t predictive density whose ``d' V^-1 d / k`` is the test's F
(:func:`block_log_density`); racing stops on it."""

from abm.studies.explore.posterior import (
    INTERVAL,
    RESAMPLES,
    rank_probability,
    reading_posterior,
    score,
)
from abm.studies.explore.race import (
    AT_BUDGET,
    AT_CONFIDENCE,
    CONFIDENCE,
    DEFAULT_BUDGET_ROUNDS,
    FIXED,
    indistinguishable,
    race_settings,
)
from abm.studies.explore.run import (
    META,
    ExploreResult,
    _add_summary,  # noqa: F401
    explore_line,
    run_explore,
)
from abm.studies.explore.spec import (
    EXPLORE,
    GROUP,
    MAX_LISTED,
    SCREEN_DRAWS,
    TARGET_COLUMNS,
    ExploreSpec,
    ReadingSpace,
    Target,
    _slug,  # noqa: F401
    load_spec,
    paper_row,
    read_targets,
    screened,
    write_targets,
)
from abm.studies.explore.statistic import (  # noqa: F401
    ALPHA,
    CONSISTENT,
    REJECTED,
    UNRANKED,
    _correlation,
    _trigamma_inverse,
    block_log_density,
    block_test,
    dependent_dropped,
    ledoit_wolf_correlation,
    moderated_se,
    paper_noise,
    pooled_with_paper,
    truth_probability,
    variance_prior,
)

__all__ = [
    "ALPHA",
    "AT_BUDGET",
    "AT_CONFIDENCE",
    "CONFIDENCE",
    "CONSISTENT",
    "DEFAULT_BUDGET_ROUNDS",
    "EXPLORE",
    "FIXED",
    "GROUP",
    "INTERVAL",
    "MAX_LISTED",
    "META",
    "REJECTED",
    "RESAMPLES",
    "SCREEN_DRAWS",
    "TARGET_COLUMNS",
    "UNRANKED",
    "ExploreResult",
    "ExploreSpec",
    "ReadingSpace",
    "Target",
    "block_log_density",
    "block_test",
    "dependent_dropped",
    "explore_line",
    "indistinguishable",
    "ledoit_wolf_correlation",
    "load_spec",
    "moderated_se",
    "paper_noise",
    "paper_row",
    "pooled_with_paper",
    "race_settings",
    "rank_probability",
    "read_targets",
    "reading_posterior",
    "run_explore",
    "score",
    "screened",
    "truth_probability",
    "variance_prior",
    "write_targets",
]
