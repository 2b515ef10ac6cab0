"""The check beside the tracking headlines (issue 28): how often the report's family-wise
test of Tables 7 and 6 (:func:`analysis.tracking.family_test`, drawn where both seed blocks
agree) keeps the truth, when the truth made the paper.

Our side is exactly the report's: its two seed blocks of missions of the calibrated reading
(400 per row and block in the full report, 20 in the quick one; the same seeds). The paper
is made as the paper made its own: the mean and sd of 10 fresh missions of the same model
per row (seeds from :data:`PAPER_SEED`, disjoint from ours), ``papers`` times. For each
paper both blocks are tested as the report tests them. Counted, per table and mode:

- **size**: the share of (paper, block) tests with p >= 0.05 (nominal 0.95; the blocks'
  two tests of one paper share it, so the interval is over the papers, each counted once
  by its first block);
- **verdict**: how often the report's verdict on its truth would read *reproduced* (both
  blocks), *unsettled* or *differs* (neither).

The same papers check the per-number verdicts (:func:`numbers`: the paper's mean inside our
10-run band, ``analysis.tracking.ten_run_band``, in both blocks): the share of papers
inside the first block's band (nominal 0.90), and the verdicts' shares.

The rows go to :data:`ARTIFACT` with the test's version
(``analysis.tracking.family_test_version``: the code of the family test and of
``block_test``), which the report quotes beside the table verdicts
(``analysis.tracking.table_verdict``); a changed test makes the rows stale (a test says so).
Run: ``PYTHONPATH=. .venv/bin/python -m analysis.headline_check [--papers 200]
[--workers 2]`` (about 2 minutes on 2 cores).
"""

from __future__ import annotations

import concurrent.futures as cf

import numpy as np
import pandas as pd

from analysis.check_table import HEADLINE_ARTIFACT, HEADLINE_COLUMNS, headline_main
from analysis.paper import TABLE6, TABLE7

ARTIFACT = HEADLINE_ARTIFACT
#: root seed of the papers' missions (the report's blocks use 0-900,000)
PAPER_SEED = 2_000_000
PAPERS = 200
COLUMNS = HEADLINE_COLUMNS


def tables() -> dict[str, tuple[dict, dict[str, str], dict, int]]:
    """The report's family-wise verdicts: name -> (paper table, paper label -> our column,
    the missions' parameters, the first block's root seed)."""
    from analysis.tracking import TABLE6_TESTED

    errors = {k: k for k in ("best_location_error", "mean_location_error")}
    eq47, eq46 = {"shot_model": "eq47"}, {"shot_model": "eq46"}
    return {
        "Table 7, all numbers at once": (TABLE7, {k: k for k in TABLE7[10]}, eq47, 0),
        "Table 7, location errors only": (TABLE7, errors, eq47, 0),
        "Table 6, all numbers at once": (
            TABLE6, {t: f"{t}_mean" for t in TABLE6_TESTED}, eq46, 10_000,
        ),
    }  # fmt: skip


def _rows(chunk: list[tuple[int, int, dict]]) -> list[dict]:
    from analysis.tracking import mission_row

    return [
        {"N": n, **mission_row(seed, {**params, "n_robots": n, "collect_every": 0})}
        for n, seed, params in chunk
    ]


def _run(points: list[tuple[int, int, dict]], workers: int) -> pd.DataFrame:
    size = max(1, len(points) // (8 * workers))
    chunks = [points[i : i + size] for i in range(0, len(points), size)]
    with cf.ProcessPoolExecutor(workers) as pool:
        return pd.DataFrame([r for rows in pool.map(_rows, chunks) for r in rows])


def missions(papers: int, workers: int, modes: tuple[int, ...]) -> dict[str, pd.DataFrame]:
    """Per shot model: the report's blocks at the largest of ``modes`` missions per row (the
    smaller modes are their first missions) and the papers' missions, one frame with a
    ``block`` column (1, 2, or 0 for the papers, numbered by ``paper``)."""
    from analysis.tracking import PAPER_RUNS, SECOND_BLOCK

    out: dict[str, pd.DataFrame] = {}
    for paper_table, _, params, seed0 in tables().values():
        key = params["shot_model"]
        if key in out:
            continue
        pts, tags = [], []
        for n in paper_table:
            for b in (1, 2):
                base = seed0 + (b - 1) * SECOND_BLOCK
                pts += [(n, base + s, params) for s in range(max(modes))]
                tags += [(b, -1)] * max(modes)
            base = PAPER_SEED + (0 if key == "eq47" else 1_000_000) + n * 10_000
            pts += [(n, base + s, params) for s in range(papers * PAPER_RUNS)]
            tags += [(0, s // PAPER_RUNS) for s in range(papers * PAPER_RUNS)]
        df = _run(pts, workers)
        df["block"], df["paper"] = [b for b, _ in tags], [p for _, p in tags]
        out[key] = df
    return out


def check(frames: dict[str, pd.DataFrame], modes: dict[str, int], papers: int) -> pd.DataFrame:
    """The size and the verdicts' shares per table and mode (see the module's docstring)."""
    from abm.explore import ALPHA
    from analysis.tracking import (
        PAPER_RUNS,
        agreed,
        family_test,
        family_test_version,
    )

    rows = []
    version = family_test_version()
    for table, (paper_table, columns, params, _) in tables().items():
        df = frames[params["shot_model"]]
        for mode, size in modes.items():
            blocks = [
                {n: df[(df.N == n) & (df.block == b)].iloc[:size] for n in paper_table}
                for b in (1, 2)
            ]
            papers_of = df[df.block == 0].groupby(["N", "paper"])[list(columns.values())]
            assert (papers_of.size() == PAPER_RUNS).all()
            means, sds = papers_of.mean(), papers_of.std(ddof=1)
            kept, words = [], []
            for p in range(papers):
                paper = {
                    n: {k: (float(means.at[(n, p), c]), float(sds.at[(n, p), c]))
                        for k, c in columns.items()}
                    for n in paper_table
                }  # fmt: skip
                ok = [family_test(b, paper, columns)[2] >= ALPHA for b in blocks]
                kept.append(ok[0])
                words.append(agreed(ok))
            base = {"table": table, "mode": mode, "missions": size, "papers_seed": PAPER_SEED,
                    "test_version": version}  # fmt: skip
            rows += _size_and_verdicts(base, kept, words, "one block", 1 - ALPHA)
    rows += band_rows(frames, modes, papers, version)
    rows += trend_rows(frames, modes, papers, version)
    return pd.DataFrame(rows, columns=list(COLUMNS))


def trends() -> dict[str, tuple[str, int, int]]:
    """The report's trend verdicts (``analysis.tracking.trend_verdict``, eq. 47): item ->
    (our column, the N expected smaller, the N expected larger)."""
    return {
        "Mission time grows with N (Table 7, N=10 vs 50)": ("total_time", 10, 50),
        "Best location error falls with N (Table 7, N=10 vs 50)": ("best_location_error", 50, 10),
    }


def trend_rows(
    frames: dict[str, pd.DataFrame], modes: dict[str, int], papers: int, version: str
) -> list[dict]:
    """Per trend and mode, the size of its one-sided Welch test where there is no trend:
    both blocks' missions of the two N pooled and split at random into two groups of the
    report's sizes, ``papers`` times (a permutation: the verdict would read *reproduced*,
    p < 0.05, in about 5 % of splits if the test is calibrated on missions of this shape;
    counted is the share *not* shown, nominal 0.95)."""
    from abm.explore import ALPHA
    from analysis.tracking import one_sided_welch

    df = frames["eq47"]
    rows = []
    for item, (col, small, large) in trends().items():
        for mode, size in modes.items():
            pick = [df[(df.N == n) & (df.block == b)].iloc[:size] for n in (small, large)
                    for b in (1, 2)]  # fmt: skip
            pooled = pd.concat(pick)[col].dropna().to_numpy()
            half = len(pooled) // 2
            gen = np.random.default_rng(PAPER_SEED + size)
            kept = []
            for _ in range(papers):
                x = gen.permutation(pooled)
                kept.append(one_sided_welch(pd.Series(x[:half]), pd.Series(x[half:]))[2] >= ALPHA)
            base = {"table": item, "mode": mode, "missions": size, "papers_seed": PAPER_SEED,
                    "test_version": version}  # fmt: skip
            what = "our missions split at random"
            rows += _size_and_verdicts(base, kept, None, what, 1 - ALPHA)
    return rows


def _size_and_verdicts(
    base: dict, kept: list[bool], words: list[str] | None, what: str, nominal: float
) -> list[dict]:
    """The size row (the share of papers ``kept``, with ``abm check``'s verdict on it) and
    the verdicts' shares (``words``, one per paper; none without them), each with
    ``base``'s columns."""
    from abm.report import DIFFERS, REPRODUCED
    from abm.studies.check import clopper_pearson, verdict
    from analysis.checks import verdict_word
    from analysis.tracking import UNSETTLED

    n = len(kept)
    k = int(sum(kept))
    low, high = clopper_pearson(k, n)
    size = {**base, "statistic": "size", "what": what, "k": k, "n": n, "rate": k / n,
            "low": low, "high": high, "nominal": nominal}  # fmt: skip
    # abm check's own rule for the row (calibrated / undecided / NOT calibrated)
    rows = [{**size, "verdict": verdict_word(verdict(pd.Series(size), f"{base['missions']}"))}]
    for word in (REPRODUCED, UNSETTLED, DIFFERS) if words is not None else ():
        k = sum(w == word for w in words)
        low, high = clopper_pearson(k, n)
        rows.append({**base, "statistic": "verdict", "what": word, "k": k, "n": n,
                     "rate": k / n, "low": low, "high": high, "nominal": np.nan,
                     "verdict": ""})  # fmt: skip
    return rows


def numbers() -> dict[str, tuple[str, int, str]]:
    """The report's per-number verdicts (``analysis.tracking.number_verdict``): item ->
    (shot model, N, our column)."""
    out = {f"Table 7, N={n}, {k}": ("eq47", n, k) for n in TABLE7 for k in TABLE7[n]}
    out |= {f"Table 6, N={n}, cooperation": ("eq46", n, "cooperation_mean") for n in TABLE6}
    return out


def band_rows(
    frames: dict[str, pd.DataFrame], modes: dict[str, int], papers: int, version: str
) -> list[dict]:
    """Per number and mode: how often a paper of 10 missions of the truth falls inside the
    first block's 10-run band (``analysis.tracking.ten_run_band``, nominal 0.90), and the
    verdict both blocks give it (:func:`analysis.tracking.agreed`)."""
    from analysis.tracking import agreed, ten_run_band

    rows = []
    for item, (key, n, col) in numbers().items():
        df = frames[key]
        means = df[(df.block == 0) & (df.N == n)].groupby("paper")[col].mean()
        assert len(means) == papers
        for mode, size in modes.items():
            bands = [ten_run_band(df[(df.N == n) & (df.block == b)][col].iloc[:size])
                     for b in (1, 2)]  # fmt: skip
            inside = [[lo <= m <= hi for m in means] for lo, hi in bands]
            base = {"table": item, "mode": mode, "missions": size, "papers_seed": PAPER_SEED,
                    "test_version": version}  # fmt: skip
            words = [agreed(list(pair)) for pair in zip(*inside, strict=True)]
            rows += _size_and_verdicts(base, inside[0], words, "one block's 10-run band", 0.90)
    return rows


def main(argv: list[str] | None = None) -> int:
    from analysis.tracking import MISSIONS

    modes = {"quick": MISSIONS[0], "full": MISSIONS[1]}

    def make(papers: int, workers: int) -> pd.DataFrame:
        return check(missions(papers, workers, tuple(modes.values())), modes, papers)

    # at most 999: the papers' seeds of one N stay within 10,000
    return headline_main(argv, __doc__, ARTIFACT, PAPERS, 999, make)


if __name__ == "__main__":
    raise SystemExit(main())
