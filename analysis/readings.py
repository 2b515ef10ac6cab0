"""The reading spaces of the three scenarios and the paper's numbers each is scored against
(``abm explore``), with the standard error we give each published number.

Every published number is declared as the mean of the paper's runs of a model like ours
(``Target.paper_runs``: one run of 100 games, 10 missions, one run of 5000 plays), so the
explorer's test takes each reading's own run-to-run noise for the paper's side, plus the
paper's printing (``resolution``); the stated se below is what needs one number (P(rank 1)'s
draws of the paper, calibrate, a reading with fewer than 2 runs). Issue 28: a truth's
spread is not the stated se's (the room's 0.7-1.9x, Table 7's up to 4.9x), and a test that
believes the se rejects such truths the more, the more missions we make.

Standard errors of the paper's numbers (stated; see above):
- Table 7 (tracking): the paper's sd over its 10 missions / sqrt(10).
- Table 6 (tracking) is read two ways, both scored: as 10 missions (sd / sqrt(10), like
  Table 7: "Table 6", in the ranking) and as one run, as its text says ("in a given run"),
  the sd being the spread over that run's robots: then the se of the one run's mean is at
  most the sd (robots moving together), and we use the sd ("Table 6 as one run", scored,
  not in the ranking). A mission's three traits sum to 1, declared in the spec's
  ``dependent``: the explorer leaves out the last one, cooperation (two degrees of freedom
  per N), and says so.
- Leaving the room (one run of 100 games): the mean total time 1.82 / sqrt(100) (the
  paper's own sd); the sd of the times and the games at the best 8 s from our run-to-run
  spread at the paper's n, one run of 100 games of the reading that gives the paper's times
  (conflict=pairs, sequential, traits reset; 200 runs, seeds 10000-10199): 0.19 s (the
  textbook 1.82 / sqrt(2 x 99) = 0.13 is 1.4x too small) and 4.9 games (binomial 4.3).
  The end pattern (one side robot walks, the other waits, the middle one 50/50) is the
  end of that same run, told in words: declared as one run (``paper_runs=1``), so under a
  reading its noise is the reading's own run-to-run spread of the final walk traits, plus
  the words' error: the tolerance of 0.1 on each trait, taken as an sd as before (it is
  also its stated se).
- Table 3 (zero-sum, one run of 5000 plays): declared as one run (``paper_runs=1``): under
  a reading its noise is that reading's own run-to-run spread (one run at eta = 0.1 spreads
  2-5x wider than at eta = 1), plus the table's rounding to 0.01 % (sd 0.0001 / sqrt(12)).
  The stated se (P(rank 1)'s draws of the paper, calibrate, the check's ``--se targets``)
  is our run-to-run sd of each number at the paper's n, one run of 5000 plays, RMS over
  the four eta = 1 readings (both update orders and mappings, 40 runs each, seeds
  20000-20039): 1.6x to 3.8x the binomial sqrt(p (1 - p) / 5000), which takes the plays
  as independent (they are not: a player's belief moves slowly). At least 0.0001, the
  table's rounding.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
import pandas as pd

from abm.core.columns import ColumnDerive
from abm.explore import ALPHA, ExploreSpec, Target, score
from analysis.paper import (
    PAPER_BEST_GAMES,
    PAPER_MEAN,
    PAPER_MEAN_PAYOFF_B,
    PAPER_STD,
    TABLE3,
    TABLE6,
    TABLE7,
)

PAPER_RUNS_TRACKING = 10
PAPER_GAMES_ROOM = 100
PAPER_PLAYS_ZERO_SUM = 5000
END_PATTERN_TOLERANCE = 0.1
#: the end pattern's words: their error, the tolerance taken as an sd (as before the
#: run's own noise was added)
END_PATTERN_RESOLUTION = END_PATTERN_TOLERANCE
#: the paper's printing of its numbers, each as a rounding's sd (the known part of a
#: number declared as the paper's runs): the room's times to 0.01 s, its count of 8 s games
#: to the game (a count's unit, so that a reading whose runs agree still leaves it noise),
#: Table 7 to 0.1 at its coarsest (12.2, 93.3), Table 6 to 0.0001
ROOM_TIME_RESOLUTION = 0.01 / math.sqrt(12)
ROOM_GAMES_RESOLUTION = 1 / math.sqrt(12)
TABLE7_RESOLUTION = 0.1 / math.sqrt(12)
TABLE6_RESOLUTION = 0.0001 / math.sqrt(12)
TABLE6_ONE_RUN = "Table 6 as one run"
#: run-to-run sd of one run of 100 games (conflict=pairs, sequential, traits reset)
ROOM_SE_STD_TIME = 0.19
ROOM_SE_BEST_GAMES = 4.9
#: run-to-run sd of one run of 5000 plays (eta = 1, RMS over orders and mappings)
TABLE3_SE = {
    "A1": 0.0139, "A2": 0.0227, "A3": 0.0115,
    "B1": 0.0092, "B2": 0.0123, "B3": 0.0001, "B4": 0.0260, "B5": 0.0001, "B6": 0.0105,
    "mean_payoff_b": 0.0191,
}  # fmt: skip
TABLE3_SE_FLOOR = 0.0001
#: Table 3 is rounded to 0.01 % (the mean payoff to 0.0001): the rounding's sd
TABLE3_RESOLUTION = 0.0001 / math.sqrt(12)


# --------------------------------------------------------------------------- tracking


def tracking(quick: bool = False) -> ExploreSpec:
    """Every categorical Reading field of Algorithm 4, its numeric gaps at a few levels, a
    neighbour-shielding family and the target's placement (14,155,776 readings: far too many
    to run whole, the report screens them).

    The choices come from the Reading's declarations (abm.options), index-stable: the
    option explored last comes first, at its default first (Reading.EXPLORE_ORDER), so a
    reading number keeps its meaning when an option is added: readings 0-12287 are the
    space before issue 17 in its order (the indices ``abm calibrate --readings`` takes)."""
    from abm.options import schema_of
    from models.tracking.model import Reading

    names = {f.name for f in fields(Reading)}
    choices: dict[str, list[Any]] = {
        **schema_of(Reading).explore_choices(),
        "target": list(TARGET_PLACEMENTS),
    }
    if quick:
        choices = {
            "trait_denominator": ["delta-reward", "reward"],
            "shot_form": ["field", "gradient"],
            "shielding": [0.0, 0.3],
        }
    missing = set(choices) - names - {"target"}
    if missing:
        raise ValueError(f"the tracking Reading has no field(s) {sorted(missing)}")
    targets = [
        *_tracking_targets(
            "Table 7", TABLE7, "eq47", lambda key: key, TABLE7_RESOLUTION, states_sd=True
        ),
        *_tracking_targets(
            "Table 6", TABLE6, "eq46", lambda trait: f"{trait}_mean", TABLE6_RESOLUTION
        ),
        *_tracking_targets(
            TABLE6_ONE_RUN,
            TABLE6,
            "eq46",
            lambda t: f"{t}_mean",
            TABLE6_RESOLUTION,
            runs=1,
            slug="table6run",
        ),
    ]
    return ExploreSpec(
        scenario="tracking",
        choices=choices,
        to_params=_tracking_params,
        targets=targets,
        fixed={"collect_every": 0},
        # quick as full: 10 missions a reading, so the quick report's half is 5; at 2-3 the
        # test rejects gradient truths, whose times sit at the cap, 16-19 % of the time
        # (docs/explore-test.md, "Tracking's quick size")
        replications=10,
        combined=("Table 7", "Table 6"),
        notes="Reading fields on top of the calibrated preset; shot model and N from the tables.",
        dependent=[
            tuple(f"{slug}_N{n}_{trait}_mean" for trait in row)
            for slug in ("table6", "table6run")
            for n, row in TABLE6.items()
        ],
    )


#: Where the target is (not a Reading field: the model's target_distance / target_sigma
#: ranges): "drawn", U(10, 40) away with sigma U(15, 25), our default; "midpoint", always
#: 25 away with sigma 20, the middle of both ranges (the paper gives neither).
TARGET_PLACEMENTS: dict[str, dict[str, Any]] = {
    "drawn": {},
    "midpoint": {"target_distance": (25.0, 25.0), "target_sigma": (20.0, 20.0)},
}


def _tracking_params(reading: dict[str, Any]) -> dict[str, Any]:
    """A tracking reading as model parameters: its Reading fields and the target's placement."""
    r = dict(reading)
    return {"reading": r, **TARGET_PLACEMENTS[r.pop("target", "drawn")]}


def _tracking_targets(
    table: str,
    rows: dict,
    shot_model: str,
    metric_of,
    resolution: float,
    runs=PAPER_RUNS_TRACKING,
    slug=None,
    states_sd=False,
) -> list[Target]:
    """One target per N and number of a tracking table: its mean, se = sd / sqrt(runs),
    declared as the mean of the paper's ``runs`` missions (``paper_runs``: under a reading
    its noise is that reading's own) printed to ``resolution``; ``states_sd``: the sd is
    over those missions (Table 7: "obtained through 10 executions"), declared on ``runs -
    1`` degrees of freedom (``se_dof``) and pooled with ours under each reading."""
    slug = slug or table.lower().replace(" ", "")
    return [
        Target(
            table,
            f"{slug}_N{n}_{metric_of(key)}",
            metric_of(key),
            mean,
            sd / math.sqrt(runs),
            {"n_robots": n, "shot_model": shot_model},
            paper_runs=runs,
            resolution=resolution,
            se_dof=runs - 1 if states_sd else None,
        )
        for n, row in rows.items()
        for key, (mean, sd) in row.items()
    ]


# --------------------------------------------------------------------------- leaving the room


def _room_end_columns(runs: Mapping[str, Any]) -> dict[str, Any]:
    """Side robots' final walk traits sorted (walker, waiter) and the middle robot's.
    (``np.fmax``/``fmin`` skip a NaN as ``DataFrame.max(axis=1)`` does.)"""
    one = np.asarray(runs["final_walk_trait_1"], dtype=float)
    three = np.asarray(runs["final_walk_trait_3"], dtype=float)
    return {
        "walk_trait_side_high": np.fmax(one, three),
        "walk_trait_side_low": np.fmin(one, three),
        "walk_trait_middle": runs["final_walk_trait_2"],
    }


#: the end pattern added to a results table (or, in a calibration, to a particle's arrays)
_room_end_pattern = ColumnDerive(_room_end_columns)


#: the end pattern is the end of the paper's one run, told in words (module docstring)
ONE_RUN_ROOM = {"paper_runs": 1, "resolution": END_PATTERN_RESOLUTION}


def leaving_room(quick: bool = False) -> ExploreSpec:
    """Whom a robot plays against each second (every robot, as lines 6-14 say; only those it
    would collide with; or per pair, a robot in no conflicting pair walking without a game),
    sequential or simultaneous moves, and traits carried across games or reset.

    The choices come from RoomReading's declarations (abm.options), index-stable
    (RoomReading.EXPLORE_ORDER): conflict, moves, carry_traits, as the space was made."""
    from abm.options import schema_of
    from models.leaving_room.reading import RoomReading

    choices: dict[str, list[Any]] = schema_of(RoomReading).explore_choices()
    se_mean = PAPER_STD / math.sqrt(PAPER_GAMES_ROOM)
    one_run_time = {"paper_runs": 1, "resolution": ROOM_TIME_RESOLUTION}  # the paper's one run
    targets = [
        Target(
            "Time to leave",
            "mean_total_time_mean",
            "mean_total_time",
            PAPER_MEAN,
            se_mean,
            **one_run_time,
        ),
        Target(
            "Time to leave",
            "std_total_time_mean",
            "std_total_time",
            PAPER_STD,
            ROOM_SE_STD_TIME,
            **one_run_time,
        ),
        Target(
            "Time to leave",
            "best_games_of_100",
            "n_best_games",
            float(PAPER_BEST_GAMES),
            ROOM_SE_BEST_GAMES,
            paper_runs=1,
            resolution=ROOM_GAMES_RESOLUTION,
        ),
        *(
            Target("End pattern", label, metric, value, END_PATTERN_TOLERANCE, **ONE_RUN_ROOM)
            for label, metric, value in (
                ("walk_trait_walker", "walk_trait_side_high", 1.0),
                ("walk_trait_waiter", "walk_trait_side_low", 0.0),
                ("walk_trait_middle", "walk_trait_middle", 0.5),
            )
        ),
    ]
    return ExploreSpec(
        scenario="leaving-room",
        choices=choices,
        to_params=dict,
        targets=targets,
        fixed={"n_games": PAPER_GAMES_ROOM},
        replications=3 if quick else 20,
        derive=_room_end_pattern,
        notes="100 games per run, as the paper's statistics.",
    )


# --------------------------------------------------------------------------- zero-sum


def zero_sum(quick: bool = False) -> ExploreSpec:
    """Learning rate, order of updates and trait mappings of Algorithm 2.

    The choices come from ZeroSumReading's declarations (abm.options), index-stable
    (ZeroSumReading.EXPLORE_ORDER): eta, update_order, mappings, as the space was made; the
    quick space tries eta at the paper's 0.1 and at classic fictitious play's 1 only."""
    from abm.options import schema_of
    from models.zero_sum.reading import ZeroSumReading, reading_params

    choices: dict[str, list[Any]] = schema_of(ZeroSumReading).explore_choices()
    if quick:
        choices["eta"] = [0.1, 1.0]
    one_run = {"paper_runs": 1, "resolution": TABLE3_RESOLUTION}  # the paper's one run
    targets = []
    for key, pct in TABLE3.items():
        se = max(TABLE3_SE[key], TABLE3_SE_FLOOR)
        targets.append(Target("Table 3", f"table3_{key}", f"freq_{key}", pct / 100, se, **one_run))
    targets.append(
        Target(
            "Table 3",
            "table3_mean_payoff_b",
            "mean_payoff_b",
            PAPER_MEAN_PAYOFF_B,
            TABLE3_SE["mean_payoff_b"],
            **one_run,
        )
    )

    return ExploreSpec(
        scenario="zero-sum",
        choices=choices,
        to_params=reading_params,
        targets=targets,
        fixed={"n_iterations": PAPER_PLAYS_ZERO_SUM, "collect_every": 100},
        replications=3 if quick else 10,
        dependent=[  # each player's action frequencies sum to 1 on every run
            tuple(f"table3_{key}" for key in TABLE3 if key.startswith(player))
            for player in ("A", "B")
        ],
    )


# --------------------------------------------------------------------------- calibration


@dataclass(frozen=True)
class Calibration:
    """How the explorer judges tables drawn from the model itself at a known reading."""

    truth: dict[str, Any]
    other: dict[str, Any]
    n_tables: int
    replications: int
    n_readings: int
    #: per synthetic table: the true reading's combined p, whether it ranked first, and
    #: the other reading's combined p
    p_truth: list[float]
    first: list[bool]
    p_other: list[float]
    alpha: float = ALPHA

    @property
    def consistent(self) -> int:
        return sum(p >= self.alpha for p in self.p_truth)

    @property
    def ranked_first(self) -> int:
        return sum(self.first)

    @property
    def other_rejected(self) -> int:
        return sum(p < self.alpha for p in self.p_other)


ROOM_TRUTH = {"conflict": "pairs", "moves": "sequential", "carry_traits": False}
ROOM_OTHER = {"conflict": "pairs", "moves": "simultaneous", "carry_traits": False}


def calibrate_room(
    n_tables: int = 30, replications: int = 4, reference_runs: int = 60, seed: int = 7
) -> Calibration:
    """Synthetic "papers" from the room model at :data:`ROOM_TRUTH`: each table is one run of
    100 games (the paper's n) on its own seed, its se the run-to-run sd of ``reference_runs``
    other runs; every quick reading is run ``replications`` times on fresh seeds per table
    and scored by :func:`abm.explore.score`. Seeds: one SeedSequence(seed), spawned."""
    from models.leaving_room import LeavingRoomModel

    spec = leaving_room(quick=True)
    readings = spec.readings()
    pts, _ = spec.points()
    root = np.random.SeedSequence(seed)
    ref_seq, *table_seqs = root.spawn(1 + n_tables)

    def run(params: dict[str, Any], ss: np.random.SeedSequence) -> dict[str, Any]:
        return LeavingRoomModel(**params, rng=np.random.default_rng(ss)).run()

    truth_params = {**spec.fixed, **spec.to_params(dict(ROOM_TRUTH))}
    ref = pd.DataFrame([run(truth_params, s) for s in ref_seq.spawn(reference_runs)])
    ref = spec.derive(ref) if spec.derive else ref
    p_truth, first, p_other = [], [], []
    for ss in table_seqs:
        paper_ss, *run_ss = ss.spawn(1 + replications * len(pts))
        paper = spec.derive(pd.DataFrame([run(truth_params, paper_ss)])).iloc[0]
        targets = [
            Target(t.table, t.label, t.metric, float(paper[t.metric]),
                   float(ref[t.metric].std(ddof=1)), t.condition)
            for t in spec.targets
        ]  # fmt: skip
        rows = [
            {"run_id": i, "status": "ok", **run(pts[i % len(pts)], s)} for i, s in enumerate(run_ss)
        ]
        table = score(spec, pd.DataFrame(rows), len(pts), targets=targets)
        by = {tuple(r[c] for c in spec.choices): r for r in table.to_dict("records")}
        key = lambda reading: tuple(reading[c] for c in spec.choices)  # noqa: E731
        p_truth.append(float(by[key(ROOM_TRUTH)]["p"]))
        first.append(by[key(ROOM_TRUTH)]["rank"] == 1)
        p_other.append(float(by[key(ROOM_OTHER)]["p"]))
    return Calibration(
        dict(ROOM_TRUTH), dict(ROOM_OTHER), n_tables, replications, len(readings),
        p_truth, first, p_other,
    )  # fmt: skip
