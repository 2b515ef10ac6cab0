"""Racing: how an explore ends, the rounds' sizes (:func:`race_settings`) and the readings
still in the race beside the leader."""

from __future__ import annotations

import pandas as pd

from abm.core.errors import UsageError
from abm.core.validation import check_int, check_number

#: how an explore ended: every reading run the same number of times, or the racing stopped
#: at the confidence or at the budget
FIXED, AT_CONFIDENCE, AT_BUDGET = "fixed", "confidence", "budget"
CONFIDENCE = 0.95
#: racing without a budget: at most this many times the first round's missions
DEFAULT_BUDGET_ROUNDS = 10


def race_settings(
    n_read: int,
    n_cond: int,
    reps: int,
    confidence: float | None,
    budget: int | None,
    step: int | None,
) -> tuple[float | None, int | None, int | None]:
    """The race's ``(confidence, budget, step)`` checked from the design's size alone
    (``n_read`` readings x ``n_cond`` conditions x ``reps`` replications in the first
    round), so a screen too large for its budget is refused before it is drawn; all None
    when neither ``confidence`` nor ``budget`` is given (no racing)."""
    if confidence is None and budget is None:
        return None, None, step
    confidence = check_number(
        "confidence", CONFIDENCE if confidence is None else confidence,
        low=0, high=1, low_inclusive=False,
    )  # fmt: skip
    if step is not None:
        step = check_int("step", step, low=1, high=100_000)
    first_round = n_read * n_cond * reps
    budget = DEFAULT_BUDGET_ROUNDS * first_round if budget is None else budget
    try:
        budget = check_int("budget", budget, low=first_round, high=10**8)
    except ValueError as exc:
        raise UsageError(
            f"{exc} (missions, at least the first round: {n_read} readings x {n_cond} "
            f"condition(s) x {reps} replications)"
        ) from None
    return confidence, budget, step


def indistinguishable(table: pd.DataFrame, leader: int) -> dict[int, float]:
    """The readings the paper's noise cannot separate from the leader: those that rank
    first in some resample of the paper's numbers alone (``p_rank1_paper > 0``, our runs as
    measured), most likely first, the leader left out; reading -> that share."""
    others = table[(table.reading != leader) & (table.p_rank1_paper > 0)]
    others = others.sort_values("p_rank1_paper", ascending=False, kind="stable")
    return {int(r): float(p) for r, p in zip(others.reading, others.p_rank1_paper, strict=True)}


def _contenders(table: pd.DataFrame, leader: int, confidence: float) -> list[int]:
    """The readings still in contention: ``p_truth`` at least ``(1 - confidence) / n`` of
    the ``n`` readings (all those below it together hold less than ``1 - confidence``, so
    they cannot keep the most probable reading below the confidence), ``p_rank1 > 0``, or a
    score interval reaching the leader's; most probable first, then by P(rank 1) and
    score."""
    top = table.score_high[table.reading == leader].iloc[0]
    floor = (1 - confidence) / len(table)
    keep = table[(table.p_truth >= floor) | (table.p_rank1 > 0) | (table.score_low <= top)]
    keep = keep.sort_values(
        ["p_truth", "p_rank1", "score"], ascending=[False, False, True], kind="stable"
    )
    return [int(r) for r in keep.reading]
