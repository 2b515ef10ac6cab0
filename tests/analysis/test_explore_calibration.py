"""The explorer's verdicts calibrated on the model itself: tables drawn from the room model
at a known reading (one run of 100 games each, the paper's n) must be judged consistent at
the nominal rate, the true reading ranked first, and a clearly different reading rejected."""

from __future__ import annotations

from scipy.stats import binom

from analysis.readings import calibrate_room

#: a failure of a calibrated test on one of these synthetic tables has probability alpha;
#: the thresholds are the binomial's 1% tails at that rate (not tuned to the outcome)
TAIL = 0.01


def test_tables_from_the_true_reading_are_consistent_at_the_nominal_rate():
    c = calibrate_room()
    n = c.n_tables
    # P(alpha-level test says consistent) = 1 - alpha for the true reading
    assert c.consistent >= binom.ppf(TAIL, n, 1 - c.alpha), c.p_truth
    # and the p-values are not all near 1 either: p < 0.5 about half the time
    below_half = sum(p < 0.5 for p in c.p_truth)
    assert binom.ppf(TAIL / 2, n, 0.5) <= below_half <= binom.isf(TAIL / 2, n, 0.5), c.p_truth
    # the true reading ranks first of the 12 most of the time
    assert c.ranked_first > n / 2
    # pairs with simultaneous moves: mean time 10.9 s against 9.7 s, ~6 se apart
    assert c.other_rejected >= binom.ppf(TAIL, n, 1 - c.alpha), c.p_other
