"""The check beside the zero-sum section's Table 3 verdicts (issue 28): how often each
verdict keeps its truth, and how often it rejects the other reading, when a reading of
our model made the paper.

Each replicate draws both sides afresh, as ``abm check`` does: our side is n runs of each
reading (``analysis.zero_sum.READINGS``; n = ``analysis.zero_sum.N_SEEDS``, 20, in the quick
and the full report alike; seeds from :data:`OURS_SEED`),
tested as the section tests its own (:func:`analysis.zero_sum.table3_tests`). The paper is
made as the paper made Table 3: one fresh run of 5000 plays of a reading (seeds from
:data:`PAPER_SEED`), its frequencies printed to 0.01 %, B's mean payoff to 0.0001 and the
exploitability taken at the printed frequencies. Counted over ``papers`` replicates, per
verdict:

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

import concurrent.futures as cf
from pathlib import Path

import pandas as pd

from analysis.check_table import BOTH_MODES, HEADLINE_COLUMNS, headline_main
from analysis.zero_sum import CHECK_ARTIFACT, N_SEEDS

ARTIFACT = Path(CHECK_ARTIFACT)
#: root seeds of the papers' runs and of ours (the section's runs use seeds 0-19)
PAPER_SEED = 3_000_000
OURS_SEED = 4_000_000
PAPERS = 200
COLUMNS = HEADLINE_COLUMNS


def _runs(chunk: list[tuple[str, int]]) -> list[dict]:
    from analysis.zero_sum import READINGS, run_one

    return [{"reading": name, **run_one(seed, READINGS[name], 5000, 10)[0]}
            for name, seed in chunk]  # fmt: skip


def runs(papers: int, workers: int) -> pd.DataFrame:
    """Both readings' runs per replicate ``i`` < ``papers``: the paper's (``side`` "paper")
    and ours (``side`` "ours", :data:`~analysis.zero_sum.N_SEEDS` of them)."""
    from analysis.zero_sum import READINGS

    n = N_SEEDS
    points, tags = [], []
    for r, name in enumerate(READINGS):
        for i in range(papers):
            points.append((name, PAPER_SEED + r * 100_000 + i))
            points += [(name, OURS_SEED + r * 10_000_000 + i * 100 + s) for s in range(n)]
            tags += [(i, "paper")] + [(i, "ours")] * n
    size = max(1, len(points) // (8 * workers))
    chunks = [points[i : i + size] for i in range(0, len(points), size)]
    if workers == 1:
        df = pd.DataFrame([r for chunk in chunks for r in _runs(chunk)])
    else:
        with cf.ProcessPoolExecutor(workers) as pool:
            df = pd.DataFrame([r for rows in pool.map(_runs, chunks) for r in rows])
    df["replicate"], df["side"] = [i for i, _ in tags], [side for _, side in tags]
    return df


def printed(run: pd.Series) -> dict[str, float]:
    """One run's Table 3 as the paper printed its own: frequencies in percent to 0.01,
    B's mean payoff to 0.0001."""
    from analysis.zero_sum import LABELS

    out = {k: round(100 * float(run[f"freq_{k}"]), 2) for k in LABELS}
    out["mean_payoff_b"] = round(float(run["mean_payoff_b"]), 4)
    return out


def check(df: pd.DataFrame, papers: int) -> pd.DataFrame:
    """The size and power rows per verdict (see the module's docstring)."""
    from abm.explore import ALPHA
    from abm.studies.check import clopper_pearson, verdict
    from analysis.checks import verdict_word
    from analysis.zero_sum import TESTED, table3_targets, table3_test_version, table3_tests

    version = table3_test_version()
    paper = df[df.side == "paper"].set_index(["reading", "replicate"])
    ours = {key: g.sort_values("seed") for key, g in df[df.side == "ours"].groupby(
        ["reading", "replicate"])}  # fmt: skip
    rows = []
    for item, (reading, table) in TESTED.items():
        other = next(r for r in paper.index.levels[0] if r != reading)
        base = {"table": item, "mode": BOTH_MODES, "missions": N_SEEDS,
                "papers_seed": PAPER_SEED, "test_version": version}  # fmt: skip
        for statistic, made_by in (("size", reading), ("power", other)):
            p = [
                table3_tests(ours[reading, i], table3_targets(printed(paper.loc[(made_by, i)])))[
                    table][2]
                for i in range(papers)
            ]  # fmt: skip
            k = sum(x >= ALPHA for x in p) if statistic == "size" else sum(x < ALPHA for x in p)
            low, high = clopper_pearson(k, len(p))
            row = {**base, "statistic": statistic, "what": f"one run of {made_by}", "k": k,
                   "n": len(p), "rate": k / len(p), "low": low, "high": high,
                   "nominal": 1 - ALPHA if statistic == "size" else float("nan")}  # fmt: skip
            word = verdict_word(verdict(pd.Series(row), f"{N_SEEDS} runs"))
            rows.append({**row, "verdict": word if statistic == "size" else ""})
    return pd.DataFrame(rows, columns=list(COLUMNS))


def main(argv: list[str] | None = None) -> int:
    def make(papers: int, workers: int) -> pd.DataFrame:
        return check(runs(papers, workers), papers)

    # at most 99,999: the readings' seeds stay apart
    return headline_main(argv, __doc__, ARTIFACT, PAPERS, 99_999, make)


if __name__ == "__main__":
    raise SystemExit(main())
