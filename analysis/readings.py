"""The reading spaces of the three scenarios and the paper's numbers each is scored against
(``abm explore``), with the standard error we give each published number.

Standard errors (the distance unit of :mod:`abm.explore`), per number:
- Table 7 and Table 6 (tracking): the paper's sd over its 10 missions / sqrt(10).
- Leaving the room (100 games): mean total time 1.82 / sqrt(100); games at the best 8 s,
  the binomial sqrt(100 * 0.24 * 0.76); the sd of the total time, 1.82 / sqrt(2 * 99).
  The end pattern (one side robot walks, the other waits, the middle one 50/50) is a
  claim without a spread: we score it with a tolerance of 0.1 on each final walk trait.
- Table 3 (zero-sum): one run of 5000 plays, no spread given: a frequency gets the binomial
  sqrt(p (1 - p) / 5000), at least 0.005 (half a percentage point, the table's rounding
  of B3 and B5 aside); B's mean payoff gets 1.955 / sqrt(5000), 1.955 being the sd of B's payoff
  per play at the game's equilibrium (Table 2's strategies).
"""

from __future__ import annotations

import math
from dataclasses import fields
from typing import Any

import pandas as pd

from abm.explore import ExploreSpec, Target
from analysis.leaving_room import PAPER_BEST_GAMES, PAPER_MEAN, PAPER_STD
from analysis.tracking import TABLE6, TABLE7
from analysis.zero_sum import PAPER_MEAN_PAYOFF_B, TABLE3

PAPER_RUNS_TRACKING = 10
PAPER_GAMES_ROOM = 100
PAPER_PLAYS_ZERO_SUM = 5000
#: sd of B's payoff per play at the equilibrium of the 3x6 game (exact, from the LP solution)
ZERO_SUM_PAYOFF_SD = 1.955
END_PATTERN_TOLERANCE = 0.1


# --------------------------------------------------------------------------- tracking


def tracking(quick: bool = False) -> ExploreSpec:
    """Every categorical Reading field of Algorithm 4 and a neighbour-shielding family."""
    from models.tracking.model import Reading

    names = {f.name for f in fields(Reading)}
    choices: dict[str, list[Any]] = {
        "neighbours": ["active", "unshot"],
        "reward_scale": ["direction-cosine", "raw"],
        "trait_denominator": ["delta-reward", "reward"],
        "trait_clip": [1.0, None],
        "shot_form": ["field", "gradient"],
        "shot_after_move": [True, False],
        "return_path": ["straight", "retrace"],
        "shielding": [0.0, 0.1, 0.3, 1.0],
    }
    if quick:
        choices = {
            "trait_denominator": ["delta-reward", "reward"],
            "shot_form": ["field", "gradient"],
            "shielding": [0.0, 0.3],
        }
    missing = set(choices) - names
    if missing:
        raise ValueError(f"the tracking Reading has no field(s) {sorted(missing)}")
    targets = [
        *_tracking_targets("Table 7", TABLE7, "eq47", lambda key: key),
        *_tracking_targets("Table 6", TABLE6, "eq46", lambda trait: f"{trait}_mean"),
    ]
    return ExploreSpec(
        scenario="tracking",
        choices=choices,
        to_params=lambda r: {"reading": dict(r)},
        targets=targets,
        fixed={"collect_every": 0},
        replications=3 if quick else 10,
        notes="Reading fields on top of the calibrated preset; shot model and N from the tables.",
    )


def _tracking_targets(table: str, rows: dict, shot_model: str, metric_of) -> list[Target]:
    """One target per N and number of a tracking table: its mean, se = sd / sqrt(10)."""
    slug = table.lower().replace(" ", "")
    return [
        Target(
            table,
            f"{slug}_N{n}_{metric_of(key)}",
            metric_of(key),
            mean,
            sd / math.sqrt(PAPER_RUNS_TRACKING),
            {"n_robots": n, "shot_model": shot_model},
        )
        for n, row in rows.items()
        for key, (mean, sd) in row.items()
    ]


# --------------------------------------------------------------------------- leaving the room


def _room_end_pattern(runs: pd.DataFrame) -> pd.DataFrame:
    """Side robots' final walk traits sorted (walker, waiter) and the middle robot's."""
    side = runs[["final_walk_trait_1", "final_walk_trait_3"]]
    return runs.assign(
        walk_trait_side_high=side.max(axis=1),
        walk_trait_side_low=side.min(axis=1),
        walk_trait_middle=runs["final_walk_trait_2"],
    )


def leaving_room(quick: bool = False) -> ExploreSpec:
    """Whom a robot plays against each second (every robot, as lines 6-14 say; only those it
    would collide with; or per pair, a robot in no conflicting pair walking without a game),
    sequential or simultaneous moves, and traits carried across games or reset."""
    choices: dict[str, list[Any]] = {
        "conflict": ["all", "colliding", "pairs"],
        "moves": ["sequential", "simultaneous"],
        "carry_traits": [True, False],
    }
    se_mean = PAPER_STD / math.sqrt(PAPER_GAMES_ROOM)
    p = PAPER_BEST_GAMES / PAPER_GAMES_ROOM
    targets = [
        Target("Time to leave", "mean_total_time_mean", "mean_total_time", PAPER_MEAN, se_mean),
        Target(
            "Time to leave",
            "std_total_time_mean",
            "std_total_time",
            PAPER_STD,
            PAPER_STD / math.sqrt(2 * (PAPER_GAMES_ROOM - 1)),
        ),
        Target(
            "Time to leave",
            "best_games_of_100",
            "n_best_games",
            float(PAPER_BEST_GAMES),
            math.sqrt(PAPER_GAMES_ROOM * p * (1 - p)),
        ),
        Target(
            "End pattern", "walk_trait_walker", "walk_trait_side_high", 1.0, END_PATTERN_TOLERANCE
        ),
        Target(
            "End pattern", "walk_trait_waiter", "walk_trait_side_low", 0.0, END_PATTERN_TOLERANCE
        ),
        Target("End pattern", "walk_trait_middle", "walk_trait_middle", 0.5, END_PATTERN_TOLERANCE),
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
    """Learning rate, order of updates and trait mappings of Algorithm 2."""
    choices: dict[str, list[Any]] = {
        "eta": [0.1, 1.0] if quick else [0.05, 0.1, 0.3, 1.0],
        "update_order": ["paper", "beliefs-first"],
        "mappings": ["paper", "identity"],
    }
    targets = []
    for key, pct in TABLE3.items():
        f = pct / 100
        se = max(math.sqrt(f * (1 - f) / PAPER_PLAYS_ZERO_SUM), 0.005)
        targets.append(Target("Table 3", f"table3_{key}", f"freq_{key}", f, se))
    targets.append(
        Target(
            "Table 3",
            "table3_mean_payoff_b",
            "mean_payoff_b",
            PAPER_MEAN_PAYOFF_B,
            ZERO_SUM_PAYOFF_SD / math.sqrt(PAPER_PLAYS_ZERO_SUM),
        )
    )

    def to_params(r: dict[str, Any]) -> dict[str, Any]:
        m = r.pop("mappings")
        return {**r, "mapping_a": m, "mapping_b": m}

    return ExploreSpec(
        scenario="zero-sum",
        choices=choices,
        to_params=to_params,
        targets=targets,
        fixed={"n_iterations": PAPER_PLAYS_ZERO_SUM, "collect_every": 100},
        replications=3 if quick else 10,
    )
