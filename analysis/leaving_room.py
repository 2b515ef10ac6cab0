"""Robots leaving a room (sec. 4.4, Algorithm 3): the 100-game statistics against the
paper's, the trait trajectories, the exit-time histogram and the claimed end pattern."""

from __future__ import annotations

from functools import partial

import numpy as np
import pandas as pd

from abm.explore import ALPHA, Target
from abm.report import DIFFERS, REPRODUCED, Report, Verdict, subplots
from analysis.check_table import EXACT
from analysis.paper import PAPER_BEST_GAMES, PAPER_MEAN, PAPER_STD
from analysis.readings import leaving_room as room_spec
from analysis.section_tests import (
    Tested,
    one_reading_tests,
    quotes,
    test_version,
    tests_table,
    verdict_p,
)
from models.leaving_room import BEST_TOTAL_TIME, LeavingRoomModel, fastest_evacuation
from models.leaving_room.agents import walk_probability

ROBOTS = (1, 2, 3)

#: The runs compared; each is 100 games per seed.
READINGS = {
    "literal, traits carried": {},
    "literal, traits reset each game": {"carry_traits": False},
    'conflict="colliding", carried': {"conflict": "colliding"},
    "fixed: 1 walks, 2 50/50, 3 waits": {
        "learn": False,
        "initial_traits": [[1.0, 0.0], [0.5, 0.5], [0.0, 1.0]],
    },
    "fixed: 1 waits, 2 50/50, 3 walks": {
        "learn": False,
        "initial_traits": [[0.0, 1.0], [0.5, 0.5], [1.0, 0.0]],
    },
    "fixed: all walk traits 1": {"learn": False, "initial_traits": [[1.0, 0.0]] * 3},
}
LITERAL, RESET, COLLIDING, PATTERN_A, PATTERN_B, ALL_WALK = READINGS
#: the explorer's two tables of the room (analysis.readings.leaving_room)
TIME, END = "Time to leave", "End pattern"
#: the section's verdicts: the readings each asks about (reproduced when one is kept), its
#: table, the reading whose papers measure its power
TESTED = {
    "Time to leave, all numbers at once (literal reading, traits carried)": Tested(
        (LITERAL,), TIME, RESET
    ),
    "End pattern (literal reading, traits carried)": Tested((LITERAL,), END, PATTERN_A),
    "The claimed end pattern gives the paper's times": Tested(
        (PATTERN_A, PATTERN_B), TIME, LITERAL
    ),
    'Rule conflict="colliding" (learn only from robots one would bump into): the times': (
        Tested((COLLIDING,), TIME, LITERAL)
    ),
}
#: runs of 100 games per reading, quick and full alike (analysis/room_check.py)
N_SEEDS = 20
#: the check of the section's verdicts (analysis/room_check.py)
CHECK_ARTIFACT = "analysis/checks/room_checks.csv"


def room_tests(
    runs: pd.DataFrame, targets: list[Target] | None = None
) -> dict[str, tuple[float, int, float]]:
    """One reading's runs (end-of-run rows) against the room's tables by the explorer's test
    (:func:`analysis.section_tests.one_reading_tests` on ``analysis.readings.leaving_room``:
    each table declared as the paper's one run of 100 games): table -> (chi2, dof, p)."""
    return one_reading_tests(room_spec(), runs, targets)


def room_test_version() -> str:
    """The code the section's verdicts rest on: the check's rows hold it."""
    return test_version(room_tests, room_spec)


def _tested(sec, report: Report, item: str, tests: dict, paper: str, ours: str) -> None:
    """Draw one of :data:`TESTED`'s verdicts from the tests of its readings, with its check."""
    tested = TESTED[item]
    p = verdict_p(tests, tested)
    stats = "; ".join(
        f"{r}: chi2 {tests[r][tested.table][0]:.1f} on {tests[r][tested.table][1]} dof, "
        f"p = {tests[r][tested.table][2]:.2g}"
        for r in tested.readings
    )
    word = REPRODUCED if p >= ALPHA else DIFFERS
    cell, power = quotes(item, report.quick, N_SEEDS, room_test_version(), CHECK_ARTIFACT, word)
    why = f"the explorer's test of {tested.table}, {N_SEEDS} runs a reading ({stats}); "
    why += f"consistent at p >= {ALPHA}{power}"
    sec.checked(Verdict(item, paper, ours, word, why), **cell)


def play(params: dict, seeds: list[int], report: Report, desc: str):
    """Run one reading over seeds: (one metrics row per seed, one row per game)."""
    results = report.map(partial(play_one, params=params), seeds, desc=desc)
    rows, games = zip(*results, strict=True)
    return pd.DataFrame(list(rows)), pd.concat(games, ignore_index=True)


def play_one(seed: int, params: dict) -> tuple[dict, pd.DataFrame]:
    """One seed of :func:`play`: its metrics row and its games."""
    model = LeavingRoomModel(**params, rng=seed)
    row = {"seed": seed, **model.run()}
    games = model.games
    games["seed"] = seed
    return row, games


def reproduce(report: Report) -> None:
    """Add the leaving-a-room section to the report."""
    sec = report.section("Scenario 2: robots leaving a room (sec. 4.4, Algorithm 3)")
    seeds = list(range(N_SEEDS))
    sec.text(
        "Three robots of diameter 1 walk straight to the door at (3, 8) at 1 unit/s or wait, "
        "with P(Walk) = e^g1 / (e^g1 + e^g2) (eq. 32) and the payoffs M1, M2 of eq. (30)-(31); "
        "one step is one second of Algorithm 3, eta = 0.01, 100 games per run, "
        f"{len(seeds)} seeds per reading. Robot 2 starts at (3, 2), not the printed (3, 6), "
        "so that all three are 6 units from the door as the text says (docs/paper-notes.md)."
    )

    # -- the best possible time ---------------------------------------------------------
    best, plan = fastest_evacuation()
    walked = all(a == (0, 0, 0) for a in plan)
    sec.text(
        f"**Best possible total time.** A breadth-first search over every Walk/Wait choice "
        f"of the three robots, using the model's own motion and collision rules, finds "
        f"{best} s; {'walking throughout' if walked else 'the plan found'} achieves it "
        "(robots 1 and 3 leave at 6 s, robot 2 is blocked one second near the door and "
        "leaves at 8 s). No sequence is faster."
    )
    sec.verdict("Best total time", "8 s", f"{best} s (exhaustive search)", best == 8, **EXACT)

    # -- the runs -------------------------------------------------------------------------
    metrics, games = {}, {}
    for name, params in READINGS.items():
        metrics[name], games[name] = play(params, seeds, report, f"leaving-room {name}")
    rows = []
    for name, m in metrics.items():
        rows.append(
            {
                "reading": name,
                "mean total time (s)": m["mean_total_time"].mean(),
                "sd of run means": m["mean_total_time"].std(ddof=1),
                "std within run (s)": m["std_total_time"].mean(),
                "8 s games / 100": m["n_best_games"].mean(),
                "final walk traits 1/2/3": "/".join(
                    f"{m[f'final_walk_trait_{i}'].mean():.3f}" for i in ROBOTS
                ),
            }
        )
    rows.append(
        {
            "reading": "paper",
            "mean total time (s)": PAPER_MEAN,
            "sd of run means": np.nan,
            "std within run (s)": PAPER_STD,
            "8 s games / 100": float(PAPER_BEST_GAMES),
            "final walk traits 1/2/3": "1/0.5/0 (or 0/0.5/1)",
        }
    )
    sec.text("**Per reading**, averaged over seeds (each seed is one run of 100 games):")
    sec.table(pd.DataFrame(rows), floatfmt=".2f")
    tests = {name: room_tests(m) for name, m in metrics.items()}
    sec.text(
        "Each reading is tested against the paper as the readings explorer tests it (the "
        "paper's time table and its end pattern each declared as one run of the reading, "
        "so the paper's noise is the reading's own run-to-run spread; "
        "`analysis.readings.leaving_room`):"
    )
    sec.table(tests_table(tests), floatfmt=".3g")

    lit = metrics[LITERAL]
    top = metrics[ALL_WALK]["n_best_games"].mean()
    _tested(
        sec, report, "Time to leave, all numbers at once (literal reading, traits carried)",
        tests, f"mean {PAPER_MEAN} s, sd {PAPER_STD} s, {PAPER_BEST_GAMES} games at 8 s",
        f"mean {lit.mean_total_time.mean():.2f} s, sd {lit.std_total_time.mean():.2f} s, "
        f"{lit.n_best_games.mean():.1f} games at 8 s",
    )  # fmt: skip
    sec.text(
        f"The paper's {PAPER_BEST_GAMES} games of 100 at the best 8 s are out of reach of "
        f"eq. (32): P(Walk) <= e/(e+1) = {walk_probability(np.array([1.0, 0.0])):.3f}, and "
        f"even traits fixed at always-walk give {top:.1f} of 100."
    )

    # -- trait trajectories -----------------------------------------------------------
    g = games[LITERAL]
    fig, ax = subplots(figsize=(7, 3.8))
    for i, colour in zip(ROBOTS, ("tab:blue", "tab:orange", "tab:green"), strict=True):
        col = f"walk_trait_{i}"
        by_game = g.groupby("game")[col]
        ax.plot(by_game.mean().index, by_game.mean(), color=colour, label=f"robot {i} (mean)")
        ax.fill_between(
            by_game.mean().index, by_game.min(), by_game.max(), color=colour, alpha=0.15
        )
        first = g[g["seed"] == seeds[0]]
        ax.plot(first["game"], first[col], color=colour, lw=0.8, ls="--")
    ax.axhline(0.5, color="grey", lw=0.6)
    ax.set(xlabel="game", ylabel="walk trait gamma_1 after the game", ylim=(0, 1.02))
    ax.legend(loc="lower right", fontsize=8)
    sec.figure(
        fig,
        "leaving_room_traits",
        f"Walk trait of each robot after each game (literal reading, traits carried): mean "
        f"over {len(seeds)} seeds, min-max band, seed {seeds[0]} dashed. All three go to 1.",
    )
    final = {i: lit[f"final_walk_trait_{i}"] for i in ROBOTS}
    _tested(
        sec, report, "End pattern (literal reading, traits carried)", tests,
        "one side robot walk 1, the other wait 1, middle 50/50",
        "walk trait -> 1 for all three (min over runs "
        + "/".join(f"{final[i].min():.3f}" for i in ROBOTS)
        + f"; {_paper_end_state(lit).mean():.0%} of runs end in the paper's pattern)",
    )  # fmt: skip
    sec.text(
        "Why the traits all go to walk: a Wait while others walk earns Y < 0 on gamma_wait, so "
        "waiting lowers itself; at gamma = (1, 0) a Walk keeps it there after renormalising "
        "and a Wait is clipped at 0: (1, 0) is absorbing."
    )

    # -- exit times and the claimed pattern ---------------------------------------------
    fig, ax = subplots(figsize=(7, 3.8))
    bins = np.arange(BEST_TOTAL_TIME - 0.5, 35.5, 1.0)
    pattern = pd.concat([games[PATTERN_A], games[PATTERN_B]])
    ax.hist(g["total_time"], bins=bins, alpha=0.6, density=True, label="literal, carried")
    ax.hist(
        pattern["total_time"],
        bins=bins,
        alpha=0.5,
        density=True,
        label="traits fixed at the paper's claimed pattern",
    )
    ax.axvline(PAPER_MEAN, color="k", ls="--", lw=1, label=f"paper mean {PAPER_MEAN} s")
    ax.set(xlabel="total time of a game (s)", ylabel="fraction of games")
    ax.legend(fontsize=8)
    sec.figure(
        fig,
        "leaving_room_exit_times",
        "Total time per game (time the last robot leaves), pooled over seeds.",
    )
    pa, pb = metrics[PATTERN_A]["mean_total_time"], metrics[PATTERN_B]["mean_total_time"]
    sec.text(
        "**The claimed end pattern.** With traits fixed at one side robot always-walk "
        "(P(Walk) = 0.73), the other always-wait (P(Walk) = 0.27) and the middle 50/50, "
        f"a game takes {pa.mean():.2f} s (robot 1 walks) or {pb.mean():.2f} s (robot 3 "
        f"walks) on average, against the paper's {PAPER_MEAN} s: the waiting robot needs "
        "about 6 / 0.27 s until the others are gone. The paper's times need all three "
        f"walking: with every walk trait at 1 a game takes "
        f"{metrics[ALL_WALK]['mean_total_time'].mean():.2f} s."
    )
    _tested(
        sec,
        report,
        "The claimed end pattern gives the paper's times",
        tests,
        f"mean {PAPER_MEAN} s",
        f"{pa.mean():.2f} s / {pb.mean():.2f} s (either side walking)",
    )
    sec.text(
        "So the claimed end state and the reported times contradict each other under eq. (32)."
    )
    col = metrics[COLLIDING]
    _tested(
        sec, report,
        'Rule conflict="colliding" (learn only from robots one would bump into): the times',
        tests, f"mean {PAPER_MEAN} s, {PAPER_BEST_GAMES} games at 8 s",
        f"mean {col['mean_total_time'].mean():.2f} s, {col['n_best_games'].mean():.1f} games "
        "at 8 s",
    )  # fmt: skip
    sec.text(
        "Under that rule robots far apart stop teaching each other and the traits stay near "
        "1/2 longer: "
        + (
            "further from the paper than the literal reading"
            if col["n_best_games"].mean() < lit["n_best_games"].mean()
            else "closer to the paper than the literal reading"
        )
        + " in games at the best 8 s."
    )
    rs = metrics[RESET]["mean_total_time"]
    sec.text(
        f"With traits reset every game a game takes {rs.mean():.2f} s on average (runs "
        f"{rs.min():.2f}-{rs.max():.2f}): carrying the traits is what brings the time down."
    )


def _paper_end_state(metrics: pd.DataFrame) -> pd.Series:
    """Per run: one side robot at walk 1, the other at wait 1, the middle near 50/50."""
    w = {i: metrics[f"final_walk_trait_{i}"] for i in ROBOTS}
    sides = ((w[1] > 0.99) & (w[3] < 0.01)) | ((w[1] < 0.01) & (w[3] > 0.99))
    return sides & w[2].between(0.4, 0.6)


#: expected seconds (quick, full), measured; they only order abm.report's work
reproduce.cost = (1.3, 1.8)  # type: ignore[attr-defined]
