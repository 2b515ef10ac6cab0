"""Zero-sum game (sec. 4.2): Table 2 against the exact LP, Table 3 under two readings,
and the exploitability (Theorem 1's Lyapunov function) falling over iterations."""

from __future__ import annotations

from dataclasses import replace
from functools import partial

import numpy as np
import pandas as pd

from abm.explore import ALPHA, Target
from abm.games import exploitability, solve_zero_sum
from abm.report import DIFFERS, REPRODUCED, Report, Verdict, subplots
from analysis.check_table import DESCRIPTIVE, EXACT
from analysis.paper import PAPER_MEAN_PAYOFF_B, TABLE2, TABLE3
from analysis.readings import TABLE3_RESOLUTION
from analysis.readings import zero_sum as zero_sum_spec
from analysis.section_tests import (
    Tested,
    one_reading_tests,
    quotes,
    test_version,
    tests_table,
)
from models.zero_sum import ZeroSumGameModel
from models.zero_sum.model import PAPER_PAYOFF

LABELS = list(TABLE2)

READINGS = {
    "classic FP (eta=1, beliefs first)": {"eta": 1.0, "update_order": "beliefs-first"},
    "literal (eta=0.1, paper order)": {"eta": 0.1, "update_order": "paper"},
}


#: the section's two tests of a reading against Table 3 (tables of ``abm.explore.score``)
NUMBERS = "Table 3"
CONVERGENCE = "Table 3's exploitability"
CLASSIC, LITERAL = "classic FP (eta=1, beliefs first)", "literal (eta=0.1, paper order)"
#: the section's verdicts: the reading each asks about, its test, the power's reading
TESTED = {
    "Table 3, all numbers at once (classic FP reading)": Tested((CLASSIC,), NUMBERS, LITERAL),
    "Table 3's exploitability with the stated eta = 0.1 (literal reading)": Tested(
        (LITERAL,), CONVERGENCE, CLASSIC
    ),
}
#: runs per reading behind Table 3's verdicts, quick and full alike (at 5 the 9-number test
#: kept its truth 0.79 of the time: analysis/zero_sum_check.py)
N_SEEDS = 20
#: the check of the two verdicts (analysis/zero_sum_check.py)
CHECK_ARTIFACT = "analysis/checks/zero_sum_checks.csv"
#: run-to-run sd of one run's exploitability at eta = 1, beliefs first (200 runs, seeds
#: 3,000,000-3,000,199: 0.00214): the stated se, used only where a number needs one (the
#: test takes the reading's own spread: Target.paper_runs)
EXPLOITABILITY_SE = 0.0021


def printed_exploitability(freq: dict[str, float]) -> tuple[float, float]:
    """V1 + V2 (eq. 22-25) at frequencies printed to 0.01 % (``freq``: label -> percent),
    and the sd the printing's rounding gives it: the gradient's norm (V is piecewise
    linear in the frequencies; central differences) times one rounding's sd."""
    f = np.array([freq[k] for k in LABELS], dtype=float) / 100

    def v(g: np.ndarray) -> float:
        return exploitability(PAPER_PAYOFF, g[:3], g[3:])

    h = 1e-7
    grad = [(v(f + h * e) - v(f - h * e)) / (2 * h) for e in np.eye(len(f))]
    return v(f), TABLE3_RESOLUTION * float(np.linalg.norm(grad))


def table3_targets(paper: dict[str, float] | None = None) -> list[Target]:
    """The explorer's Table 3 (its frequencies and B's mean payoff, one run:
    ``analysis.readings.zero_sum``) and :data:`CONVERGENCE`, the exploitability at the
    printed frequencies, as one run too; ``paper`` (the frequencies in percent and
    ``mean_payoff_b``) replaces the printed numbers (a synthetic paper)."""
    paper = paper or {**TABLE3, "mean_payoff_b": PAPER_MEAN_PAYOFF_B}
    value, rounding = printed_exploitability(paper)
    out = [
        replace(t, paper=paper[t.metric[5:]] / 100 if t.metric.startswith("freq_")
                else paper[t.metric])
        for t in zero_sum_spec().targets
    ]  # fmt: skip
    out.append(Target(CONVERGENCE, "table3_exploitability", "exploitability", value,
                      EXPLOITABILITY_SE, paper_runs=1, resolution=rounding))  # fmt: skip
    return out


def table3_tests(
    runs: pd.DataFrame, targets: list[Target] | None = None
) -> dict[str, tuple[float, int, float]]:
    """One reading's runs (end-of-run rows) against Table 3 by the explorer's test
    (:func:`analysis.section_tests.one_reading_tests`: each table declared as one run of the
    reading, each player's frequencies summing to 1): table -> (chi2, dof, p)."""
    return one_reading_tests(
        zero_sum_spec(), runs, table3_targets() if targets is None else targets
    )


def table3_test_version() -> str:
    """The code the section's Table 3 verdicts rest on (:func:`table3_tests`, its
    targets, the explorer's test): the check's rows hold it."""
    return test_version(printed_exploitability, table3_targets, table3_tests)


def percents(freq: dict[str, float]) -> str:
    """'A1/A2/A3; B1/.../B6 %' from frequencies in [0, 1]."""
    a = "/".join(f"{100 * freq[k]:.1f}" for k in LABELS[:3])
    b = "/".join(f"{100 * freq[k]:.1f}" for k in LABELS[3:])
    return f"{a}; {b} %"


def run_reading(params: dict, seeds: list[int], n_iterations: int, every: int, report: Report):
    """Run one reading over seeds: (end-of-run rows, per-iteration frames)."""
    one = partial(run_one, params=params, n_iterations=n_iterations, every=every)
    results = report.map(one, seeds, desc=f"zero-sum eta={params['eta']}")
    rows, frames = zip(*results, strict=True)
    return pd.DataFrame(list(rows)), pd.concat(frames, ignore_index=True)


def run_one(seed: int, params: dict, n_iterations: int, every: int) -> tuple[dict, pd.DataFrame]:
    """One seed of :func:`run_reading`: its end-of-run row and its frame."""
    model = ZeroSumGameModel(**params, n_iterations=n_iterations, collect_every=every, rng=seed)
    row = {"seed": seed, **model.run()}
    df = model.datacollector.get_model_vars_dataframe()
    df = df[df.iteration > 0].copy()  # iteration 0 has no play yet
    df["seed"] = seed
    return row, df


def reproduce(report: Report) -> None:
    """Add the zero-sum section to the report."""
    sec = report.section("Scenario 1: zero-sum game (sec. 4.2, Algorithm 2, Tables 2-3)")
    n_seeds = N_SEEDS
    long_iters = 10_000 if report.quick else 50_000
    seeds = list(range(n_seeds))

    # -- Table 2 -----------------------------------------------------------------------
    sol = solve_zero_sum(PAPER_PAYOFF)
    lp = dict(zip(LABELS, np.concatenate([sol.row_strategy, sol.col_strategy]), strict=True))
    sec.text(
        "**Table 2** is the exact solution of the 3x6 game (eq. 9), computed by "
        "`abm.games.solve_zero_sum` (linear programming, HiGHS): A = (5/21, 3/14, 23/42), "
        f"B = (0, 5/14, 0, 4/7, 0, 1/14); the value to B is {sol.col_value:.6f} = 1/14 "
        "(the paper rounds it to 0.07)."
    )
    sec.table(
        [{"strategy": k, "paper (%)": TABLE2[k], "LP (%)": 100 * lp[k]} for k in LABELS],
        floatfmt=".2f",
    )
    rounded_ok = all(round(100 * lp[k]) == TABLE2[k] for k in LABELS)
    sec.verdict(
        "Table 2 optimal strategies",
        "24/21/55; 0/36/0/57/0/7 %",
        percents(lp),
        rounded_ok,
        "LP optimum equals Table 2 to the printed precision",
        **EXACT,
    )
    sec.verdict(
        "Game value to B",
        "0.07",
        f"{sol.col_value:.4f} (1/14)",
        abs(sol.col_value - 0.07) < 5e-3,
        **EXACT,
    )

    # -- Table 3 under both readings ----------------------------------------------------
    results = {}
    for name, params in READINGS.items():
        results[name] = run_reading(params, seeds, 5000, 10, report)
    rows = []
    for k in LABELS:
        row = {"strategy": k, "optimal (%)": 100 * lp[k], "paper Table 3 (%)": TABLE3[k]}
        for name, (df, _) in results.items():
            col = 100 * df[f"freq_{k}"]
            row[f"{name}: mean (%)"] = col.mean()
            row[f"{name}: sd over seeds"] = col.std(ddof=1)
        rows.append(row)
    payoff_row = {"strategy": "mean B payoff", "optimal (%)": sol.col_value,
                  "paper Table 3 (%)": PAPER_MEAN_PAYOFF_B}  # fmt: skip
    expl_row = {"strategy": "exploitability V1+V2", "optimal (%)": 0.0, "paper Table 3 (%)": "-"}
    for name, (df, _) in results.items():
        payoff_row[f"{name}: mean (%)"] = df.mean_payoff_b.mean()
        payoff_row[f"{name}: sd over seeds"] = df.mean_payoff_b.std(ddof=1)
        expl_row[f"{name}: mean (%)"] = df.exploitability.mean()
        expl_row[f"{name}: sd over seeds"] = df.exploitability.std(ddof=1)
    sec.text(
        f"**Table 3** reports the *empirical action frequencies over the run* (not the final "
        f"strategies q, which at 5000 iterations sit at a vertex). Both readings, {n_seeds} "
        "seeds x 5000 iterations; frequencies in percent, the last two rows in payoff units."
    )
    sec.table([*rows, payoff_row, expl_row], floatfmt=".3f")

    fp, _ = results["classic FP (eta=1, beliefs first)"]
    tests = {name: table3_tests(df) for name, (df, _) in results.items()}
    paper_v, _ = printed_exploitability(TABLE3)
    sec.text(
        "Each reading is tested against Table 3 as the readings explorer tests it "
        "(`abm.explore.score`: Table 3 declared as one run of the reading, so the paper's "
        f"noise is the reading's own run-to-run spread, the difference's variance s^2 (1/"
        f"{n_seeds} + 1); each player's frequencies sum to 1, one left out per player): "
        f"its 9 frequencies and B's mean payoff together, and the exploitability V1 + V2 at "
        f"Table 3's printed frequencies ({paper_v:.4f}) alone."
    )
    sec.table(tests_table(tests), floatfmt=".3g")
    worst = max(abs(100 * fp[f"freq_{k}"].mean() - TABLE3[k]) for k in LABELS)
    sec.text(
        f"Classic fictitious play's frequencies are within {worst:.1f} points of Table 3; "
        f"B3 and B5 are played {100 * fp.freq_B3.mean():.3f} % and "
        f"{100 * fp.freq_B5.mean():.3f} % of the time (the paper: 0.02 %, 0 %)."
    )
    for item, tested in TESTED.items():
        (reading,), table = tested.readings, tested.table
        chi2, dof, p = tests[reading][table]
        df = results[reading][0]
        ours = (
            percents({k: df[f"freq_{k}"].mean() for k in LABELS})
            + f", B payoff {df.mean_payoff_b.mean():.4f}"
            if table == NUMBERS
            else f"exploitability {df.exploitability.mean():.4f} +- "
            f"{df.exploitability.std(ddof=1):.4f} (sd)"
        )
        paper = (
            "22.0/23.9/54.0; 1.1/36.1/0.0/56.4/0.0/6.4 %, B payoff 0.0710"
            if table == NUMBERS
            else f"exploitability {paper_v:.4f} at the printed frequencies"
        )
        word = REPRODUCED if p >= ALPHA else DIFFERS
        cell, power = quotes(
            item, report.quick, n_seeds, table3_test_version(), CHECK_ARTIFACT, word
        )
        why = f"chi2 {chi2:.1f} on {dof} dof, p = {p:.2g} ({n_seeds} runs; consistent at "
        why += f"p >= {ALPHA}){power}"
        sec.checked(Verdict(item, paper, ours, word, why), **cell)
    sec.text(
        "With the stated eta = 0.1, Algorithm 2 converges too slowly: Table 3 is not what it "
        "gives in 5000 iterations (see docs/paper-notes.md)."
    )

    # -- the literal reading keeps converging ----------------------------------------------
    long_seeds = seeds[:3]
    _, long_frames = run_reading(
        READINGS["literal (eta=0.1, paper order)"], long_seeds, long_iters, 100, report
    )
    at = long_frames.groupby("iteration").exploitability.mean()
    checkpoints = [c for c in (1000, 5000, 10_000, 20_000, 50_000) if c <= long_iters]
    sec.text(
        f"The literal reading is not wrong, only slow: over {long_iters} iterations "
        f"({len(long_seeds)} seeds) its exploitability keeps falling: "
        + ", ".join(f"{at.loc[c]:.3f} at {c}" for c in checkpoints)
        + "."
    )
    sec.verdict(
        "Literal reading converges (Theorem 1)",
        "V1+V2 -> 0",
        f"{at.loc[checkpoints[0]]:.3f} -> {at.loc[checkpoints[-1]]:.3f}",
        bool(np.all(np.diff([at.loc[c] for c in checkpoints]) < 0)),
        "monotone decrease of the mean over seeds at the checkpoints",
        **DESCRIPTIVE,
    )

    # -- figures ---------------------------------------------------------------------------
    fig, axes = subplots(1, 2, figsize=(11, 4), sharey=True)
    for ax, (name, (_, frames)) in zip(axes, results.items(), strict=True):
        for col, style in (("exploitability", "-"), ("exploitability_q", ":")):
            g = frames.groupby("iteration")[col]
            mean, lo, hi = g.mean(), g.quantile(0.05), g.quantile(0.95)
            label = "at empirical frequencies" if col == "exploitability" else "at strategies q"
            ax.plot(mean.index, mean, style, label=label)
            ax.fill_between(mean.index, lo, hi, alpha=0.2)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(name)
        ax.set_xlabel("iteration")
    axes[0].set_ylabel("exploitability V1 + V2 (eq. 22-25)")
    axes[0].legend()
    sec.figure(
        fig,
        "zero_sum_exploitability",
        f"Exploitability (the Lyapunov function of Theorem 1) over iterations, mean and "
        f"5-95% band over {n_seeds} seeds, for both readings.",
    )

    _, frames = results["classic FP (eta=1, beliefs first)"]
    one = frames[frames.seed == seeds[0]]
    fig, axes = subplots(1, 2, figsize=(11, 4))
    for ax, player, keys in ((axes[0], "A", LABELS[:3]), (axes[1], "B", LABELS[3:])):
        for k in keys:
            (line,) = ax.plot(one.iteration, one[f"freq_{k}"], label=k)
            ax.axhline(lp[k], color=line.get_color(), ls="--", lw=0.8)
        ax.set_xscale("log")
        ax.set_title(f"player {player}: empirical frequencies (dashed: LP optimum)")
        ax.set_xlabel("iteration")
        ax.legend(ncol=3, fontsize=8)
    sec.figure(
        fig,
        "zero_sum_frequencies",
        "Empirical strategy frequencies converging to the LP optimum (classic FP reading, "
        f"seed {seeds[0]}).",
    )


#: expected seconds (quick, full), measured; they only order abm.report's work
reproduce.cost = (2.7, 4.8)  # type: ignore[attr-defined]
