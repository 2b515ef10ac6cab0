"""The ``abm reproduce`` report: sections of paper-vs-ours tables, figures and verdicts.

Each scenario's analysis module advertises one function in the ``abm.reproduce``
entry-point group; it receives a :class:`Report` and adds a section to it. Sections are
reported in the order of their entry-point names; :func:`run_reproduce` runs them
concurrently on worker processes.
"""

from __future__ import annotations

import json
import os
import sys
import time
import warnings
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

import pandas as pd
from tqdm.auto import tqdm

from abm.core.atomic import save_figure, write_atomic, write_text_atomic
from abm.core.errors import UsageError
from abm.core.validation import check_choice
from abm.studies.sweep import open_executor, reuse_pool

GROUP = "abm.reproduce"
#: Report.map runs a batch in this process when it would take less than this (s).
SERIAL_BELOW = 0.5

REPRODUCED = "reproduced"
DIFFERS = "differs"
#: a verdict not drawn: the check of its test says the test is not calibrated at the size
NO_VERDICT = "no verdict"
#: appended to a verdict whose check cannot yet show its test calibrated at the size used
#: (undecided, or not checked there): drawn, but not counted with the calibrated ones
INDICATIVE = " (indicative)"


@dataclass
class Verdict:
    """One paper number (or claim) against ours."""

    item: str
    paper: str
    ours: str
    verdict: str
    why: str = ""
    #: the calibration check of the verdict's test at the size used (``abm check``), if any
    check: str = ""


@dataclass
class Section:
    """A titled part of the report: paragraphs, tables, figures and verdicts, in order."""

    title: str
    report: Report
    blocks: list[str] = field(default_factory=list)
    verdicts: list[Verdict] = field(default_factory=list)

    def text(self, markdown: str) -> None:
        """A paragraph of Markdown."""
        self.blocks.append(markdown.strip())

    def table(self, frame: pd.DataFrame | list[dict[str, Any]], *, floatfmt: str = ".4f") -> None:
        """A table (a DataFrame or a list of row dicts)."""
        df = frame if isinstance(frame, pd.DataFrame) else pd.DataFrame(frame)
        self.blocks.append(_markdown_table(df, floatfmt))

    def figure(self, fig: Any, name: str, caption: str) -> Path:
        """Save a matplotlib figure as ``name``.png beside the report and show it."""
        import matplotlib.pyplot as plt

        path = self.report.out_dir / f"{name}.png"
        try:
            save_figure(fig, path, dpi=110, bbox_inches="tight")
        finally:
            plt.close(fig)
        return self._show(path, caption)

    def image(self, source: str | Path, name: str, caption: str) -> Path:
        """Show a PNG already drawn elsewhere (a sweep's own figure), copied beside the
        report as ``name``.png: drawing the same figure twice costs matplotlib's time twice."""
        path = self.report.out_dir / f"{name}.png"
        data = Path(source).read_bytes()
        write_atomic(path, lambda tmp: tmp.write_bytes(data))
        return self._show(path, caption)

    def _show(self, path: Path, caption: str) -> Path:
        self.blocks.append(f"![{caption}]({path.name})\n\n*{caption}*")
        return path

    def verdict(
        self,
        item: str,
        paper: str,
        ours: str,
        reproduced: bool,
        why: str = "",
        *,
        check: str = "",
        withhold: bool = False,
        indicative: bool = False,
    ) -> None:
        """Record paper vs ours with a verdict; shown as a table at the end of the section.
        ``check``: the check of the verdict's test at this size, shown beside it;
        ``withhold``: that check says the test is not calibrated here, so no verdict is
        drawn (:data:`NO_VERDICT`, the reason in the Why column); ``indicative``: the
        check cannot yet show the test calibrated here (undecided, or not run at this
        size), so the verdict is marked :data:`INDICATIVE` and not counted as drawn."""
        word = REPRODUCED if reproduced else DIFFERS
        self.checked(Verdict(item, paper, ours, word, why), check=check, withhold=withhold,
                     indicative=indicative)  # fmt: skip

    def checked(
        self, v: Verdict, *, check: str = "", withhold: bool = False, indicative: bool = False
    ) -> None:
        """Record a verdict of any wording with its check, as :meth:`verdict` does: not drawn
        when ``withhold``, marked :data:`INDICATIVE` when ``indicative``."""
        if withhold:
            reason = f"no verdict: the test is not calibrated at this size ({check})"
            v = replace(v, verdict=NO_VERDICT, why=reason)
        elif indicative:
            lead = "indicative only: the check does not yet show the test calibrated at this size"
            v = replace(
                v, verdict=v.verdict + INDICATIVE, why="; ".join(x for x in (lead, v.why) if x)
            )
        self.verdicts.append(replace(v, check=check or v.check))

    def render(self) -> str:
        parts = [f"## {self.title}", *self.blocks]
        if self.verdicts:
            df = pd.DataFrame([v.__dict__ for v in self.verdicts])
            df.columns = ["Item", "Paper", "Ours", "Verdict", "Why", "Check"]
            if not df.Check.astype(bool).any():  # a section without checks: no column
                df = df.drop(columns="Check")
            parts.append("### Verdicts\n\n" + _markdown_table(df, ".4f"))
            withheld = sum(v.verdict == NO_VERDICT for v in self.verdicts)
            if withheld:
                parts.append(
                    f"{withheld} of {len(self.verdicts)} verdict(s) not drawn: the check of "
                    "their test (the Check column) says it is not calibrated at the size used."
                )
            marked = sum(v.verdict.endswith(INDICATIVE) for v in self.verdicts)
            if marked:
                parts.append(
                    f"{marked} of {len(self.verdicts)} verdict(s) indicative only: the check "
                    "of their test (the Check column) does not yet show it calibrated at the "
                    "size used (undecided, or not run there)."
                )
        return "\n\n".join(parts)


class Report:
    """Collects sections and writes ``out_dir/report.md`` with PNGs beside it (each file
    whole or not at all: abm.core.atomic)."""

    def __init__(
        self,
        out_dir: str | Path,
        *,
        quick: bool = False,
        progress: bool = True,
        engine: str = "serial",
    ):
        self.out_dir = Path(out_dir)
        #: Where :meth:`map` runs its calls: "serial" (this process) or "processes".
        self.engine = check_choice("engine", engine, ("serial", "processes"))
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.quick = quick
        self.show_progress = progress
        self.sections: list[Section] = []
        #: Seconds each section took (run_reproduce), by entry-point name.
        self.timings: dict[str, float] = {}
        #: CPU seconds each section took (its own process's; run_reproduce), by name.
        self.cpu: dict[str, float] = {}
        #: CPU seconds of sections' work each worker process did (run_reproduce), by pid:
        #: how evenly the sections were packed.
        self.workers: dict[int, float] = {}
        #: Seconds run_reproduce took, from loading the sections to the last one's end.
        self.wall: float | None = None

    def section(self, title: str) -> Section:
        s = Section(title, self)
        self.sections.append(s)
        return s

    def progress(self, iterable: Iterable, *, desc: str, total: int | None = None) -> Iterable:
        """Wrap long work in a tqdm bar (silent when progress is off)."""
        return tqdm(iterable, desc=desc, total=total, disable=not self.show_progress, leave=False)

    def map(self, fn: Callable[[Any], Any], items: Iterable, *, desc: str) -> list[Any]:
        """``[fn(item) for item in items]``, on the report's engine, in order, with a
        progress bar. ``fn`` must be picklable (a module-level function or a partial of
        one) and seed its own model: the results do not depend on the engine (under
        :func:`run_reproduce` a section's Report is serial: the sections run concurrently
        instead). The first two calls run
        here; if the rest would take less than :data:`SERIAL_BELOW` seconds at the second's
        pace, they run here too (handing them to workers would cost more)."""
        items = list(items)
        if self.engine == "serial" or len(items) < 2:
            return [fn(item) for item in self.progress(items, desc=desc)]
        done = [fn(items[0])]  # may load compiled code: the second call tells the pace
        start = time.perf_counter()
        done.append(fn(items[1]))
        rest = items[2:]
        if (time.perf_counter() - start) * len(rest) < SERIAL_BELOW:
            return done + [fn(item) for item in self.progress(rest, desc=desc)]
        with open_executor(self.engine) as (executor, slots):
            chunk = max(1, len(rest) // (4 * slots))
            results = executor.map(fn, rest, chunksize=chunk)
            return done + list(self.progress(results, desc=desc, total=len(rest)))

    def verdicts(self) -> list[Verdict]:
        return [v for s in self.sections for v in s.verdicts]

    def write(self) -> Path:
        mode = "quick (reduced replications)" if self.quick else "full"
        head = [
            "# Reproduction report: Givigi & Schwartz, personality-trait swarms",
            f"Generated by `abm reproduce` ({mode}) on {time.strftime('%Y-%m-%d %H:%M')}.",
        ]
        vs = self.verdicts()
        if vs:
            n_ok = sum(v.verdict == REPRODUCED for v in vs)
            marked = [v for v in vs if v.verdict.endswith(INDICATIVE)]
            drawn = [
                v for v in vs if v.verdict != NO_VERDICT and not v.verdict.endswith(INDICATIVE)
            ]
            line = (
                f"**{n_ok} of {len(drawn)} checks reproduced**; each section says why the rest "
                "differ."
            )
            withheld = len(vs) - len(drawn) - len(marked)
            if withheld:
                line += (
                    f" {withheld} more not drawn: their test is not calibrated at the size used."
                )
            if marked:
                n_marked = sum(v.verdict == REPRODUCED + INDICATIVE for v in marked)
                line += (
                    f" {len(marked)} more indicative only ({n_marked} of them reproduced): the"
                    " check does not yet show their test calibrated at the size used."
                )
            head.append(line)
        if self.timings:
            took = ", ".join(f"{name} {sec:.1f} s" for name, sec in self.timings.items())
            line = f"Sections took {sum(self.timings.values()):.0f} s: {took}."
            if self.wall is not None:
                how = "concurrently" if self.engine == "processes" else "one after the other"
                line += f" The report took {self.wall:.0f} s (sections run {how})."
            head.append(line)
        path = self.out_dir / "report.md"
        text = "\n\n".join([*head, *(s.render() for s in self.sections)]) + "\n"
        return write_text_atomic(path, text)


def reproduce_sections(only: list[str] | None = None) -> list[tuple[str, Callable]]:
    """The installed report sections (those whose name contains one of ``only``, if
    given), in order of their entry-point names; only the chosen ones are imported."""
    eps = sorted(entry_points(group=GROUP), key=lambda ep: ep.name)
    if only:
        eps = [ep for ep in eps if any(o in ep.name for o in only)]
    return [(ep.name, ep.load()) for ep in eps]


def run_reproduce(
    out_dir: str | Path,
    *,
    quick: bool = False,
    only: list[str] | None = None,
    progress: bool = True,
    engine: str = "processes",
    workers: int | None = None,
) -> Path:
    """Run every section (or those whose name contains one of ``only``) and write the report.

    With ``engine="processes"`` the sections run concurrently, each whole in one of
    ``workers`` (default: one per core) worker processes forked from this one once it has
    imported them and the modules they share (:data:`PRELOAD`; so no worker imports them
    again, while a module one task alone needs waits for its worker), longest first
    (:data:`COST`); a
    section there runs its batches serially (``Report(engine="serial")``: the same
    numbers, see :meth:`Report.map`). A section function with a ``parts(quick)``
    attribute is split into tasks ``fn(report, part=key)``, whose blocks are joined in
    order under one title. With fewer tasks than workers (``only`` one section), or
    ``engine="serial"``, the sections run one after the other here, on the report's engine
    (their batches and sweeps sharing one pool of workers: :func:`abm.studies.sweep.reuse_pool`)."""
    report = Report(out_dir, quick=quick, progress=progress, engine=engine)
    start = time.perf_counter()
    sections = reproduce_sections(only)
    n = workers or os.cpu_count() or 1
    concurrent = engine != "serial" and len(_tasks(sections, quick)) >= n
    if concurrent and _fork_safe():  # spawned workers would import them again anyway
        _preload(sections, quick)
    loaded = time.perf_counter() - start
    if only and not sections:
        names = ", ".join(ep.name for ep in entry_points(group=GROUP))
        raise UsageError(f"--only must match one of the report sections {names}; got {only}")
    if not concurrent:
        with reuse_pool():
            for name, fn in sections:
                began, cpu = time.perf_counter(), time.process_time()
                fn(report)
                report.timings[name] = time.perf_counter() - began
                report.cpu[name] = time.process_time() - cpu  # this process's only
                if progress:
                    print(f"{name}: {report.timings[name]:.1f} s", file=sys.stderr)
    else:
        _run_concurrently(report, sections, n)
    report.wall = time.perf_counter() - start
    timings = {
        "wall": report.wall,
        "load": loaded,
        "sections": report.timings,
        "cpu": report.cpu,
        "workers": sorted(report.workers.values(), reverse=True),
    }
    write_text_atomic(report.out_dir / "timings.json", json.dumps(timings, indent=1) + "\n")
    return report.write()


#: A section function's ``cost`` attribute: (quick, full) seconds, or a part's in ``parts``.
COST = "cost"
#: A section function's ``preload(quick)`` attribute: the modules its tasks share, imported
#: before the workers fork (once, for all); a module one task alone needs is better left
#: to that task's worker, which imports it while the other worker computes.
PRELOAD = "preload"


def _preload(sections: list[tuple[str, Callable]], quick: bool) -> None:
    """Import, before the fork, what the workers share: matplotlib's pyplot on Agg
    (:func:`subplots`: every worker draws) and each section's :data:`PRELOAD` modules."""
    import importlib

    _pyplot()
    for _, fn in sections:
        for module in getattr(fn, PRELOAD, lambda quick: ())(quick):
            importlib.import_module(module)


def _tasks(sections: list[tuple[str, Callable]], quick: bool) -> list[tuple[float, int, int, Any]]:
    """(expected seconds, section index, part index, part key or None), longest first."""
    tasks = []
    for i, (_, fn) in enumerate(sections):
        parts = getattr(fn, "parts", None)
        whole = [(None, getattr(fn, COST, (1.0, 1.0)))]
        for j, (key, cost) in enumerate(parts(quick) if parts else whole):
            tasks.append((cost[0] if quick else cost[1], i, j, key))
    return sorted(tasks, key=lambda t: (-t[0], t[1], t[2]))


def _run_concurrently(report: Report, sections: list[tuple[str, Callable]], n: int) -> None:
    import concurrent.futures as cf

    tasks = _tasks(sections, report.quick)
    done: dict[tuple[int, int], list[tuple[str, list[str], list[Verdict]]]] = {}
    # fork: the workers start with this process's imports (the sections' modules, loaded
    # above); safe while no Python thread runs here besides this one (numpy's and scipy's
    # OpenBLAS and pyarrow's jemalloc keep C threads of their own that handle a fork)
    start_method = "fork" if _fork_safe() else None
    with (
        open_executor("processes", workers=n, start_method=start_method) as (executor, _),
        warnings.catch_warnings(),
    ):
        warnings.filterwarnings("ignore", "This process .* is multi-threaded", DeprecationWarning)
        futures = {
            executor.submit(_section_task, sections[i][1], key, report.out_dir, report.quick): (
                i,
                j,
            )
            for _, i, j, key in tasks
        }
        for fut in cf.as_completed(futures):
            i, j = futures[fut]
            name = sections[i][0]
            done[(i, j)], seconds, cpu, pid = fut.result()
            report.timings[name] = report.timings.get(name, 0.0) + seconds
            report.cpu[name] = report.cpu.get(name, 0.0) + cpu
            report.workers[pid] = report.workers.get(pid, 0.0) + cpu
            if report.show_progress:
                part = "" if len([t for t in tasks if t[1] == i]) == 1 else f" (part {j + 1})"
                print(f"{name}{part}: {seconds:.1f} s ({cpu:.1f} s CPU)", file=sys.stderr)
    report.timings = {name: report.timings[name] for name, _ in sections}
    report.cpu = {name: report.cpu[name] for name, _ in sections}
    for i, j in sorted(done):  # report order: the sections', then each one's parts'
        for title, blocks, verdicts in done[(i, j)]:
            last = report.sections[-1] if report.sections else None
            if j > 0 and last is not None and last.title == title:  # the section goes on
                last.blocks += blocks
                last.verdicts += verdicts
            else:
                s = report.section(title)
                s.blocks, s.verdicts = blocks, verdicts


def _fork_safe() -> bool:
    import multiprocessing
    import threading

    return "fork" in multiprocessing.get_all_start_methods() and threading.active_count() == 1


def _section_task(
    fn: Callable, part: Any, out_dir: Path, quick: bool
) -> tuple[list[tuple[str, list[str], list[Verdict]]], float, float, int]:
    """In a worker: one section (or one part of it) on a serial Report; its sections'
    titles, blocks and verdicts, the seconds (wall, CPU) it took and the worker's pid."""
    start, cpu = time.perf_counter(), time.process_time()
    report = Report(out_dir, quick=quick, progress=False, engine="serial")
    fn(report) if part is None else fn(report, part=part)
    seconds, cpu = time.perf_counter() - start, time.process_time() - cpu
    return [(s.title, s.blocks, s.verdicts) for s in report.sections], seconds, cpu, os.getpid()


def subplots(*args: Any, **kwargs: Any) -> tuple[Any, Any]:
    """``matplotlib.pyplot.subplots`` on the Agg backend, matplotlib imported at the first
    figure: importing the framework, a scenario or a section's module does not load
    matplotlib's ~26 MB (tests/test_import_footprint.py)."""
    return _pyplot().subplots(*args, **kwargs)


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _markdown_table(df: pd.DataFrame, floatfmt: str) -> str:
    def cell(v: Any) -> str:
        if isinstance(v, float):
            return format(v, floatfmt)
        return str(v).replace("|", "\\|").replace("\n", " ")

    header = "| " + " | ".join(str(c) for c in df.columns) + " |"
    rule = "|" + "|".join("---" for _ in df.columns) + "|"
    rows = ["| " + " | ".join(cell(v) for v in row) + " |" for row in df.itertuples(index=False)]
    return "\n".join([header, rule, *rows])
