"""The paper's published numbers (Givigi & Schwartz), as printed: data only.

The report sections (analysis/zero_sum.py, leaving_room.py, tracking.py) and the reading
spaces' targets (analysis/readings.py) read them from here, so that loading one scenario's
spec imports no other scenario's model or report code.
"""

from __future__ import annotations

#: Table 2 (zero-sum, optimal frequencies, percent, as printed).
TABLE2 = {"A1": 24, "A2": 21, "A3": 55, "B1": 0, "B2": 36, "B3": 0, "B4": 57, "B5": 0, "B6": 7}
#: Table 3 (zero-sum, experimental frequencies, percent).
TABLE3 = {
    "A1": 22.04, "A2": 23.93, "A3": 54.03,
    "B1": 1.05, "B2": 36.10, "B3": 0.02, "B4": 56.39, "B5": 0.0, "B6": 6.44,
}  # fmt: skip
#: Zero-sum: player B's mean payoff over the 5000 plays.
PAPER_MEAN_PAYOFF_B = 0.0710

#: Leaving the room (sec. 4.4): the mean and sd of the total time over 100 games (s), and
#: the number of games at the best total time.
PAPER_MEAN = 10.04
PAPER_STD = 1.82
PAPER_BEST_GAMES = 24

#: Table 6 (tracking, eq. 46): N -> trait -> (mean, sd).
TABLE6 = {
    10: {"courage": (0.1648, 0.1377), "fear": (0.1158, 0.1435), "cooperation": (0.7194, 0.2743)},
    20: {"courage": (0.2451, 0.1006), "fear": (0.2381, 0.1713), "cooperation": (0.5167, 0.2316)},
    30: {"courage": (0.1299, 0.0930), "fear": (0.3066, 0.1827), "cooperation": (0.5636, 0.1692)},
}
#: Table 7 (tracking, eq. 47): N -> metric -> (mean, sd).
TABLE7 = {
    10: {"best_location_error": (12.2, 6.5201), "total_time": (93.3, 55.6698),
         "mean_location_error": (17.3810, 7.7339)},
    20: {"best_location_error": (9.588, 3.8975), "total_time": (136.1, 45.4715),
         "mean_location_error": (15.5337, 5.4713)},
    50: {"best_location_error": (8.4136, 3.9315), "total_time": (322.5, 117.874),
         "mean_location_error": (15.3012, 5.5135)},
}  # fmt: skip
