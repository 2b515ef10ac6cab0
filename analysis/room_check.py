"""The check beside the room section's verdicts (issue 28): how often each verdict keeps
its truth, and how often it rejects another reading, when a reading of our model made the
paper (:class:`analysis.section_tests.SectionCheck`).

Each replicate draws both sides afresh: our side is n runs of 100 games of each reading
(``analysis.leaving_room.READINGS``; n = ``analysis.leaving_room.N_SEEDS``, 20, in the quick
and the full report alike; seeds from :data:`OURS_SEED`), tested as the section tests its
own (:func:`analysis.leaving_room.room_tests`). The paper is one fresh run of 100 games of a
reading (seeds from :data:`PAPER_SEED`), printed as the paper printed its own: the mean and
sd of the total time to 0.01 s, the games at the best 8 s as a count, the end pattern in
words: each of the run's final walk traits (side robots sorted, as the explorer reads the
words) told as "walks" (1), "50/50" (0.5) or "waits" (0), the nearest. Counted over
``papers`` replicates, per verdict: the **size** (the paper made by the verdict's first
reading keeps it: p >= 0.05 for one of its readings; nominal 0.95) and the **power** (the
paper made by its other reading rejects it).

The rows go to :data:`ARTIFACT` with the test's version
(:func:`analysis.leaving_room.room_test_version`), which the section quotes beside its
verdicts; a changed test makes them stale (a test says so).
Run: ``PYTHONPATH=. .venv/bin/python -m analysis.room_check [--papers 200] [--workers 2]``.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pandas as pd

from analysis.leaving_room import (
    CHECK_ARTIFACT,
    END,
    N_SEEDS,
    READINGS,
    TESTED,
    play_one,
    room_test_version,
    room_tests,
)
from analysis.readings import leaving_room as room_spec
from analysis.section_tests import SectionCheck, check_main

ARTIFACT = Path(CHECK_ARTIFACT)
#: root seeds of the papers' runs and of ours (the section's runs use seeds 0-19)
PAPER_SEED = 5_000_000
OURS_SEED = 6_000_000
#: the paper's printing of each number: decimals, or the end pattern's words
DECIMALS = {"mean_total_time": 2, "std_total_time": 2, "n_best_games": 0}
WORDS = (0.0, 0.5, 1.0)


def one_run(name: str, seed: int) -> dict:
    """One run of 100 games of reading ``name``: its end-of-run row."""
    return play_one(seed, READINGS[name])[0]


def paper_targets(run: pd.Series) -> list:
    """The room's targets as a paper made by this one run would print them."""
    spec = room_spec()
    row = spec.derive(pd.DataFrame([run.to_dict()])).iloc[0]
    out = []
    for t in spec.targets:
        value = float(row[t.metric])
        if t.metric in DECIMALS:
            value = round(value, DECIMALS[t.metric])
        elif t.table == END:
            value = min(WORDS, key=lambda w: abs(w - value))
        out.append(replace(t, paper=value))
    return out


def main(argv: list[str] | None = None) -> int:
    def config() -> SectionCheck:  # (SectionCheck's fields in order)
        args = (TESTED, tuple(READINGS), one_run, paper_targets, room_tests, N_SEEDS)
        return SectionCheck(*args, room_test_version(), PAPER_SEED, OURS_SEED)

    return check_main(argv, __doc__, ARTIFACT, config)


if __name__ == "__main__":
    raise SystemExit(main())
