"""The checks behind the report, read back: the rows of ``analysis/checks/report_checks.csv``
(written by ``python -m analysis.checks``) that the report quotes beside its verdicts.

A row is one ``abm check`` statistic at exactly one of the report's sizes: its rate, its
Clopper-Pearson 95 % interval over ``n`` replicates and the verdict ``abm.check.verdict``
draws from it (calibrated / undecided / NOT calibrated). The report withholds a verdict
whose row says NOT calibrated, and says "not checked at this size" where no row matches.
"""

from __future__ import annotations

import functools
import math
import statistics
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

#: the checked-in artifact (``python -m analysis.checks`` rewrites it)
ARTIFACT = Path(__file__).parent / "checks" / "report_checks.csv"
RERUN = "python -m analysis.checks"
CALIBRATED, UNDECIDED, NOT_CALIBRATED = "calibrated", "undecided", "NOT calibrated"
COLUMNS = (
    "scenario", "study", "mode", "sizes", "statistic", "what", "k", "n", "rate", "low",
    "high", "nominal", "verdict", "seed", "commit", "test_version", "wall_s", "detail",
)  # fmt: skip


def mode_of(quick: bool) -> str:
    return "quick" if quick else "full"


def explore_sizes_text(
    replications: int, budget: int, confidence: float, screen: int | None
) -> str:
    """The sizes of an explore as the artifact records them."""
    text = f"r = {replications}, budget = {budget}, confidence = {confidence:g}"
    return text + (f", screen = {screen}" if screen is not None else "")


def confirm_sizes_text(replications: int, screen: int) -> str:
    """The sizes of an unraced explore at fixed replications (the search's confirmation)."""
    return f"r = {replications}, unraced, screen = {screen}"


def calibrate_sizes_text(population: int, generations: int, missions: int, acceptor: str) -> str:
    return (
        f"population = {population}, generations = {generations}, missions = {missions}, "
        f"acceptor = {acceptor}"
    )


def sensitivity_sizes_text(samples: int, replications: int) -> str:
    return f"samples = {samples}, r = {replications}"


@functools.cache
def _artifact(path: str) -> pd.DataFrame:
    p = Path(path)
    if not p.is_file():
        return pd.DataFrame(columns=list(COLUMNS))
    return pd.read_csv(p, keep_default_na=False, na_values=[""])


def read_artifact(path: str | Path | None = None) -> pd.DataFrame:
    """The artifact's rows (default :data:`ARTIFACT`; an empty table when there is none)."""
    return _artifact(str(ARTIFACT if path is None else path)).copy()


@dataclass(frozen=True)
class Quote:
    """One artifact row as the report shows it."""

    statistic: str
    what: str
    k: int
    n: int
    rate: float
    low: float
    high: float
    verdict: str
    nominal: float = math.nan

    @property
    def not_calibrated(self) -> bool:
        return self.verdict == NOT_CALIBRATED

    def leaves(self, verdict: str | None) -> bool:
        """Whether this size row, NOT calibrated, still leaves ``verdict`` valid: a test
        that keeps its truth more often than nominal (conservative) rejects at most at its
        level, so its *differs* stands; one that keeps it less often (liberal) rejects too
        often, so a reading it keeps (*reproduced*) stands."""
        from abm.report import DIFFERS, REPRODUCED

        if self.statistic != "size" or not math.isfinite(self.nominal):
            return False
        return (verdict == DIFFERS and self.low > self.nominal) or (
            verdict == REPRODUCED and self.high < self.nominal
        )

    def text(self) -> str:
        """``size (combined) 0.650 [0.535, 0.753] of 80, NOT calibrated``."""
        name = f"{self.statistic.replace('_', '-')} ({self.what})"
        if self.n == 0:
            return f"{name}: no replicate to count (0)"
        return (
            f"{name} {self.rate:.2f} [{self.low:.2f}, {self.high:.2f}] of {self.n}, {self.verdict}"
        )


def quote(
    scenario: str,
    study: str,
    quick: bool,
    sizes: str,
    statistic: str,
    what: str | None = None,
    path: str | Path | None = None,
) -> list[Quote]:
    """The artifact's rows of ``statistic`` (and ``what``, if given) for this scenario,
    study, mode and exactly these sizes; [] when the check was not run at them."""
    df = read_artifact(path)
    sel = (
        (df.scenario == scenario) & (df.study == study) & (df["mode"] == mode_of(quick))
        & (df.sizes == sizes) & (df.statistic == statistic)
    )  # fmt: skip
    if what is not None:
        sel &= df.what.astype(str) == what
    return [
        Quote(r.statistic, str(r.what), int(r.k), int(r.n), float(r.rate), float(r.low),
              float(r.high), str(r.verdict), _float(r.nominal))
        for r in df[sel].itertuples(index=False)
    ]  # fmt: skip


#: the check beside the tracking headlines (``python -m analysis.headline_check``)
HEADLINE_ARTIFACT = ARTIFACT.parent / "headline_checks.csv"
#: a headline check's mode for a size the quick and the full report share
BOTH_MODES = "quick and full"
#: a headline check's rows (analysis/headline_check.py, analysis/zero_sum_check.py)
HEADLINE_COLUMNS = ("table", "mode", "missions", "statistic", "what", "k", "n", "rate", "low",
                    "high", "nominal", "verdict", "papers_seed", "test_version")  # fmt: skip


def headline_main(
    argv: list[str] | None, doc: str, out: Path, papers: int, max_papers: int,
    make: Callable[[int, int], pd.DataFrame],
) -> int:  # fmt: skip
    """A headline check's command line: ``--papers`` (1 to ``max_papers``, default
    ``papers``), ``--workers``, ``--out`` (default ``out``); ``make(papers, workers)``
    gives its rows, written atomically and printed."""
    import argparse
    import json
    import os

    from abm.atomic import write_atomic

    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--papers", type=int, default=papers, help="synthetic papers per verdict")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", type=Path, default=out)
    args = ap.parse_args(argv)
    if not 1 <= args.papers <= max_papers:  # the papers' seeds stay apart
        ap.error(f"--papers must be in [1, {max_papers}]; got {args.papers}")
    if args.workers < 1:
        ap.error(f"--workers must be at least 1; got {args.workers}")
    table = make(args.papers, args.workers)
    write_atomic(args.out, lambda tmp: table.to_csv(tmp, index=False))
    pd.set_option("display.width", 200)
    print(table.drop(columns=["papers_seed", "test_version"]).round(3).to_string(index=False))
    print(json.dumps({"artifact": str(args.out), "rows": len(table)}))
    return 0


def headline_quotes(
    table: str, quick: bool, missions: int, version: str, path: str | Path | None = None,
    *, paper: str = "the truth's papers of 10 missions", statistic: str = "size",
) -> list[Quote]:  # fmt: skip
    """A headline check's ``statistic`` rows of ``table`` at this mode (or
    :data:`BOTH_MODES`) and size, on the test of this ``version``; [] when it was not run
    there, or on another test (stale). ``paper`` says how the check made its papers (its
    ``{what}``, if any, takes the row's ``what``; else the row's ``what`` follows it)."""
    p = Path(path or HEADLINE_ARTIFACT)
    if not p.is_file():
        return []
    df = pd.read_csv(p, keep_default_na=False, na_values=[""])
    sel = (df.table == table) & df["mode"].isin([mode_of(quick), BOTH_MODES])
    sel &= (df.missions == missions) & (df.statistic == statistic)
    sel &= df.test_version.astype(str) == version
    return [
        Quote(statistic, paper.format(what=r.what) if "{what}" in paper else f"{paper}, {r.what}",
              int(r.k), int(r.n), float(r.rate),
              float(r.low), float(r.high), str(r.verdict), _float(r.nominal))
        for r in df[sel].itertuples(index=False)
    ]  # fmt: skip


#: a verdict computed exactly (linear programming, an exhaustive search): nothing to check
EXACT: dict[str, Any] = {"check": "exact (no sampling: nothing to calibrate)"}
#: a verdict drawn by a rule on our runs alone, no paper number tested: not checked by
#: simulation, so drawn as indicative (``Section.verdict``'s keywords)
DESCRIPTIVE: dict[str, Any] = {
    "check": "a rule on our runs, not a test of the paper's numbers: not checked by simulation",
    "indicative": True,
}


def check_cell(quotes: list[Quote], verdict: str | None = None) -> dict[str, Any]:
    """A verdict's check column and what it allows (``Section.verdict``'s keywords):
    ``withhold`` when some row is NOT calibrated in a way that does not leave ``verdict``
    (the word to be drawn) valid (:meth:`Quote.leaves`: a conservative test's *differs* and
    a liberal test's *reproduced* stand, and the column says why); ``indicative`` when
    none is NOT, but not every row is calibrated (undecided, or the check was not run at
    this size)."""
    from abm.report import DIFFERS

    if not quotes:
        return {"check": f"not checked at this size ({RERUN})", "indicative": True}
    bad = [q for q in quotes if q.not_calibrated]
    excused = [q for q in bad if q.leaves(verdict)]
    withhold = len(excused) < len(bad)
    shown = all(q.verdict == CALIBRATED for q in quotes if q not in excused)
    text = "; ".join(q.text() for q in quotes)
    if excused and not withhold:
        text += (
            ": conservative (it keeps its truth more often than nominal), so its rejection "
            "holds at its level"
            if verdict == DIFFERS
            else ": liberal (it rejects its truth too often), so a reading it keeps stands"
        )
    return {"check": text, "withhold": withhold,
            "indicative": not withhold and not shown}  # fmt: skip


def _float(x: Any) -> float:
    try:
        return float(x)
    except (TypeError, ValueError):
        return math.nan


def power_sentence(quotes: list[Quote]) -> str:
    """The check's power rows in one sentence: per reading, how often the combined test
    rejected it (p < 0.05) in the check's papers made by another reading; the median over
    the readings and the lowest with its interval; empty without rows."""
    rows = [q for q in quotes if q.n > 0]
    if not rows:
        return ""
    low = min(rows, key=lambda q: q.rate)
    mid = statistics.median(q.rate for q in rows)
    return (
        f" Power (the same check): a reading that did not make the paper is rejected by the "
        f"combined test in {mid:.2f} of the papers at the median over {len(rows)} readings, "
        f"{low.rate:.2f} [{low.low:.2f}, {low.high:.2f}] of {low.n} at the lowest ({low.what})."
    )


def check_sentence(label: str, quotes: list[Quote]) -> str:
    """One sentence quoting the check of a statement printed in a section's text."""
    if not quotes:
        return f"Check of {label}: not checked at this size (`{RERUN}`)."
    if any(q.not_calibrated for q in quotes):
        tail = " **The check says NOT calibrated: read it as indicative only.**"
    elif not all(q.verdict == CALIBRATED for q in quotes):
        tail = " The check does not yet show it calibrated here: read it as indicative only."
    else:
        tail = ""
    return (
        f"Check of {label} (`{RERUN}`, Clopper-Pearson 95 %): "
        + "; ".join(q.text() for q in quotes)
        + "."
        + tail
    )
