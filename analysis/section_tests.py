"""A scenario section's verdicts on one reading at a time, by the readings explorer's own
test, and their check by simulation (issue 28).

A section (zero-sum's Table 3, the room's time table and end pattern) runs a few readings
n times each and asks of each whether it made the paper's numbers. :func:`one_reading_tests`
answers as ``abm explore`` does (``abm.explore.score`` over a one-reading space: each table
declared as the paper's one run, so its noise is the reading's own run-to-run spread; the
spec's declared dependences; its derived metrics). :class:`SectionCheck` says how often
that answer is right: in each replicate it draws n fresh runs of every reading and one fresh
run of each as the paper, printed as the paper printed its own, and counts per verdict the
**size** (the paper made by the verdict's own reading keeps it, p >= 0.05 in one of its
readings; nominal 0.95) and the **power** (the paper made by another reading rejects it).
The rows (``analysis.check_table.HEADLINE_COLUMNS``) go to a checked-in artifact with the
test's version, which the section quotes beside each verdict (:func:`quotes`).
"""

from __future__ import annotations

import concurrent.futures as cf
import hashlib
import inspect
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from abm.explore import ALPHA, ExploreSpec, Target, score
from analysis.check_table import BOTH_MODES, HEADLINE_COLUMNS, check_cell, headline_quotes


def one_reading_tests(
    spec: ExploreSpec, runs: pd.DataFrame, targets: Sequence[Target] | None = None
) -> dict[str, tuple[float, int, float]]:
    """One reading's runs (end-of-run rows) against ``targets`` (default: the spec's) by
    the explorer's test, the spec's dependences and derived metrics kept: table ->
    (chi2, dof, p)."""
    from abm.studies.explore.spec import _slug

    one = ExploreSpec(
        scenario=spec.scenario, choices={"reading": ["ours"]}, to_params=lambda r: {},
        targets=list(spec.targets if targets is None else targets),
        dependent=spec.dependent, derive=spec.derive,
    )  # fmt: skip
    row = score(one, runs.assign(status="ok", run_id=np.arange(len(runs))), 1).iloc[0]
    slugs = {t.table: _slug(t.table) for t in one.targets}
    return {
        t: (float(row[f"chi2_{s}"]), int(row[f"dof_{s}"]), float(row[f"p_{s}"]))
        for t, s in slugs.items()
    }


def tests_table(tests: dict[str, dict[str, tuple[float, int, float]]]) -> list[dict]:
    """The section's table of its tests: per reading, each table's chi2, dof and p."""
    return [
        {"reading": name, **{f"{t}: {c}": v for t, (chi2, dof, p) in tt.items()
                             for c, v in (("chi2", chi2), ("dof", dof), ("p", p))}}
        for name, tt in tests.items()
    ]  # fmt: skip


def test_version(*objects: Any) -> str:
    """A hash of the code a section's verdicts rest on: ``objects`` (functions, modules),
    :func:`one_reading_tests` and the explorer's score and statistic modules."""
    import abm.studies.explore.posterior as posterior
    import abm.studies.explore.statistic as statistic

    h = hashlib.sha256()
    for obj in (*objects, one_reading_tests, posterior, statistic):
        h.update(inspect.getsource(obj).encode())
    return h.hexdigest()[:12]


@dataclass(frozen=True)
class Tested:
    """One section verdict: the readings it asks about (reproduced when one is kept), the
    table it tests, and the reading whose papers measure its power."""

    readings: tuple[str, ...]
    table: str
    other: str


def verdict_p(tests: dict[str, dict[str, tuple[float, int, float]]], tested: Tested) -> float:
    """The verdict's p: the largest over its readings (``tests``: reading -> table ->
    (chi2, dof, p)); reproduced when at least :data:`~abm.explore.ALPHA`."""
    return max(tests[r][tested.table][2] for r in tested.readings)


def quotes(
    item: str, quick: bool, n: int, version: str, artifact: str, verdict: str
) -> tuple[dict, str]:
    """A section verdict's check (``Section.checked``'s keywords, for the word ``verdict``
    to be drawn: ``analysis.check_table.check_cell``) and its power sentence."""
    size, power = (
        headline_quotes(item, quick, n, version, artifact, paper="papers of {what}",
                        statistic=statistic)
        for statistic in ("size", "power")
    )  # fmt: skip
    text = ""
    if power:
        q = power[0]
        text = (f"; power: when another reading made the paper ({q.what}), this test rejects "
                f"in {q.rate:.2f} [{q.low:.2f}, {q.high:.2f}] of {q.n} papers")  # fmt: skip
    return check_cell(size, verdict), text


@dataclass(frozen=True)
class SectionCheck:
    """How a section's verdicts are checked. ``run(reading, seed)`` gives one run's
    end-of-run row; ``paper(row)`` the targets a paper made by that run would print;
    ``test(runs, targets)`` the section's test (table -> (chi2, dof, p)); all three
    module-level functions (they go to worker processes)."""

    tested: dict[str, Tested]
    readings: tuple[str, ...]
    run: Callable[[str, int], dict]
    paper: Callable[[pd.Series], list[Target]]
    test: Callable[[pd.DataFrame, list[Target]], dict[str, tuple[float, int, float]]]
    n: int
    version: str
    paper_seed: int
    ours_seed: int


def check_main(
    argv: list[str] | None, doc: str, artifact: Any, config: Callable[[], SectionCheck]
) -> int:
    """A section check's command line (``analysis.check_table.headline_main``): 200 papers
    by default."""
    from analysis.check_table import headline_main

    def make(papers: int, workers: int) -> pd.DataFrame:
        cfg = config()
        return check_rows(cfg, check_runs(cfg, papers, workers), papers)

    return headline_main(argv, doc, artifact, 200, 99_999, make)


def _runs(run: Callable[[str, int], dict], chunk: list[tuple[str, int]]) -> list[dict]:
    return [{"reading": name, **run(name, seed)} for name, seed in chunk]


def check_runs(config: SectionCheck, papers: int, workers: int) -> pd.DataFrame:
    """Every reading's runs per replicate ``i`` < ``papers``: the paper's (``side``
    "paper", seed ``paper_seed + r * 100,000 + i``) and ours (``side`` "ours", ``n`` of
    them from ``ours_seed + r * 10,000,000 + i * 100``)."""
    if papers > 99_999 or config.n > 100:
        raise ValueError(f"at most 99,999 papers and 100 runs a reading; got {papers}, {config.n}")
    points, tags = [], []
    for r, name in enumerate(config.readings):
        for i in range(papers):
            points.append((name, config.paper_seed + r * 100_000 + i))
            points += [(name, config.ours_seed + r * 10_000_000 + i * 100 + s)
                       for s in range(config.n)]  # fmt: skip
            tags += [(i, "paper")] + [(i, "ours")] * config.n
    size = max(1, len(points) // (8 * workers))
    chunks = [points[i : i + size] for i in range(0, len(points), size)]
    if workers == 1:
        rows = [r for chunk in chunks for r in _runs(config.run, chunk)]
    else:
        with cf.ProcessPoolExecutor(workers) as pool:
            parts = pool.map(_runs, [config.run] * len(chunks), chunks)
            rows = [r for part in parts for r in part]
    df = pd.DataFrame(rows)
    df["replicate"], df["side"] = [i for i, _ in tags], [side for _, side in tags]
    return df


def check_rows(config: SectionCheck, df: pd.DataFrame, papers: int) -> pd.DataFrame:
    """The size and power rows per verdict (the module's docstring) from
    :func:`check_runs`' frame."""
    from abm.studies.check import clopper_pearson, verdict
    from analysis.checks import verdict_word

    paper = df[df.side == "paper"].set_index(["reading", "replicate"])
    ours = {key: g.sort_values("seed") for key, g in df[df.side == "ours"].groupby(
        ["reading", "replicate"])}  # fmt: skip
    rows = []
    for item, tested in config.tested.items():
        base = {"table": item, "mode": BOTH_MODES, "missions": config.n,
                "papers_seed": config.paper_seed, "test_version": config.version}  # fmt: skip
        for statistic, made_by in (("size", tested.readings[0]), ("power", tested.other)):
            kept = 0
            for i in range(papers):
                targets = config.paper(paper.loc[(made_by, i)])
                tests = {r: config.test(ours[r, i], targets) for r in tested.readings}
                kept += verdict_p(tests, tested) >= ALPHA
            k = int(kept if statistic == "size" else papers - kept)
            low, high = clopper_pearson(k, papers)
            row = {**base, "statistic": statistic, "what": f"one run of {made_by}", "k": k,
                   "n": papers, "rate": k / papers, "low": low, "high": high,
                   "nominal": 1 - ALPHA if statistic == "size" else float("nan")}  # fmt: skip
            word = verdict_word(verdict(pd.Series(row), f"{config.n} runs"))
            rows.append({**row, "verdict": word if statistic == "size" else ""})
    return pd.DataFrame(rows, columns=list(HEADLINE_COLUMNS))
