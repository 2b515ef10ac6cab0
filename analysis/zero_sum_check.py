"""The check beside the zero-sum section's Table 3 verdicts (issue 28): how often each
verdict keeps its truth, and how often it rejects the other reading, when a reading of
our model made the paper (:class:`analysis.section_tests.SectionCheck`).

Each replicate draws both sides afresh, as ``abm check`` does: our side is n runs of each
reading (``analysis.zero_sum.READINGS``; n = ``analysis.zero_sum.N_SEEDS``, 20, in the quick
and the full report alike; seeds from :data:`OURS_SEED`), tested as the section tests its
own (:func:`analysis.zero_sum.table3_tests`). The paper is made as the paper made Table 3:
one fresh run of 5000 plays of a reading (seeds from :data:`PAPER_SEED`), its frequencies
printed to 0.01 %, B's mean payoff to 0.0001 and the exploitability taken at the printed
frequencies. Counted over ``papers`` replicates, per verdict:

- **size**: the share of replicates in which the paper made by the verdict's own reading
  keeps it (p >= 0.05; nominal 0.95);
- **power**: the share in which the paper made by the other reading rejects it.

Fresh runs of ours in each replicate make this the test's calibration at its size. Held to
the section's own seeds instead (0-19) the rows would measure one seed block: the literal
reading's 20 runs there spread less than its runs do (sd 0.0099 against 0.0146 over 200
fresh runs), and its papers are kept 163 times in 200 (measured this way once, round 22).
At 5 runs a reading (the quick report's size before) the 9-number test kept the classic
reading 158 times in 200 (0.79 [0.73, 0.84], NOT calibrated; one reading, so no
moderation of its variances over readings): the section now runs 20 in both modes.

The rows go to :data:`ARTIFACT` with the test's version
(:func:`analysis.zero_sum.table3_test_version`), which the section quotes beside its
verdicts; a changed test makes them stale (a test says so).
Run: ``PYTHONPATH=. .venv/bin/python -m analysis.zero_sum_check [--papers 200]
[--workers 2]`` (about half a minute on 2 cores).
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from analysis.section_tests import SectionCheck, check_main
from analysis.zero_sum import (
    CHECK_ARTIFACT,
    LABELS,
    N_SEEDS,
    READINGS,
    TESTED,
    run_one,
    table3_targets,
    table3_test_version,
    table3_tests,
)

ARTIFACT = Path(CHECK_ARTIFACT)
#: root seeds of the papers' runs and of ours (the section's runs use seeds 0-19)
PAPER_SEED = 3_000_000
OURS_SEED = 4_000_000


def one_run(name: str, seed: int) -> dict:
    """One run of 5000 plays of reading ``name``: its end-of-run row."""
    return run_one(seed, READINGS[name], 5000, 10)[0]


def printed(run: pd.Series) -> dict[str, float]:
    """One run's Table 3 as the paper printed its own: frequencies in percent to 0.01,
    B's mean payoff to 0.0001."""
    out = {k: round(100 * float(run[f"freq_{k}"]), 2) for k in LABELS}
    out["mean_payoff_b"] = round(float(run["mean_payoff_b"]), 4)
    return out


def paper_targets(run: pd.Series) -> list:
    """The targets of a paper made by one run (:func:`printed`)."""
    return table3_targets(printed(run))


def main(argv: list[str] | None = None) -> int:
    def config() -> SectionCheck:  # (SectionCheck's fields in order)
        args = (TESTED, tuple(READINGS), one_run, paper_targets, table3_tests, N_SEEDS)
        return SectionCheck(*args, table3_test_version(), PAPER_SEED, OURS_SEED)

    return check_main(argv, __doc__, ARTIFACT, config)


if __name__ == "__main__":
    raise SystemExit(main())
