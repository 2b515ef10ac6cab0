"""The ``abm reproduce`` report: sections of paper-vs-ours tables, figures and verdicts.

Each scenario's analysis module advertises one function in the ``abm.reproduce``
entry-point group; it receives a :class:`Report` and adds a section to it. Sections run
in the order of their entry-point names.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

import pandas as pd
from tqdm.auto import tqdm

from abm.atomic import save_figure, write_text_atomic
from abm.sweep import open_executor, reuse_pool
from abm.validation import check_choice

GROUP = "abm.reproduce"
#: Report.map runs a batch in this process when it would take less than this (s).
SERIAL_BELOW = 0.5

REPRODUCED = "reproduced"
DIFFERS = "differs"


@dataclass
class Verdict:
    """One paper number (or claim) against ours."""

    item: str
    paper: str
    ours: str
    verdict: str
    why: str = ""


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
        self.blocks.append(f"![{caption}]({path.name})\n\n*{caption}*")
        return path

    def verdict(self, item: str, paper: str, ours: str, reproduced: bool, why: str = "") -> None:
        """Record paper vs ours with a verdict; shown as a table at the end of the section."""
        self.verdicts.append(Verdict(item, paper, ours, REPRODUCED if reproduced else DIFFERS, why))

    def render(self) -> str:
        parts = [f"## {self.title}", *self.blocks]
        if self.verdicts:
            df = pd.DataFrame([v.__dict__ for v in self.verdicts])
            df.columns = ["Item", "Paper", "Ours", "Verdict", "Why"]
            parts.append("### Verdicts\n\n" + _markdown_table(df, ".4f"))
        return "\n\n".join(parts)


class Report:
    """Collects sections and writes ``out_dir/report.md`` with PNGs beside it (each file
    whole or not at all: abm.atomic)."""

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
        one) and seed its own model: the results do not depend on the engine. Under
        :func:`run_reproduce` the processes share one warm pool. The first two calls run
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
            head.append(
                f"**{n_ok} of {len(vs)} checks reproduced**; each section says why the rest differ."
            )
        if self.timings:
            took = ", ".join(f"{name} {sec:.1f} s" for name, sec in self.timings.items())
            head.append(f"Sections took {sum(self.timings.values()):.0f} s: {took}.")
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
) -> Path:
    """Run every section (or those whose name contains one of ``only``) and write the report.

    With ``engine="processes"`` the sections' batches of runs (:meth:`Report.map`) and
    sweeps share one pool of worker processes, started at once and warmed up while the
    first section runs."""
    report = Report(out_dir, quick=quick, progress=progress, engine=engine)
    sections = reproduce_sections(only)
    if only and not sections:
        names = ", ".join(ep.name for ep in entry_points(group=GROUP))
        raise ValueError(f"--only must match one of the report sections {names}; got {only}")
    with reuse_pool():  # the sections' sweeps and maps share one warm pool of workers
        if engine == "processes":
            with open_executor(engine) as (executor, slots):
                for _ in range(slots):  # start the workers now, not at the first sweep
                    executor.submit(_warm_up, [ep_name for ep_name, _ in sections])
        for name, fn in sections:
            start = time.perf_counter()
            fn(report)
            report.timings[name] = time.perf_counter() - start
            if progress:
                print(f"{name}: {report.timings[name]:.1f} s", file=sys.stderr)
    return report.write()


def _warm_up(names: list[str]) -> None:
    """In a worker: import the report sections' modules (and what they import) ahead."""
    for ep in entry_points(group=GROUP):
        if ep.name in names:
            ep.load()


def subplots(*args: Any, **kwargs: Any) -> tuple[Any, Any]:
    """``matplotlib.pyplot.subplots`` on the Agg backend, matplotlib imported at the first
    figure: the report's worker processes import the sections' modules but never plot, and
    skip matplotlib's ~26 MB."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt.subplots(*args, **kwargs)


def _markdown_table(df: pd.DataFrame, floatfmt: str) -> str:
    def cell(v: Any) -> str:
        if isinstance(v, float):
            return format(v, floatfmt)
        return str(v).replace("|", "\\|").replace("\n", " ")

    header = "| " + " | ".join(str(c) for c in df.columns) + " |"
    rule = "|" + "|".join("---" for _ in df.columns) + "|"
    rows = ["| " + " | ".join(cell(v) for v in row) + " |" for row in df.itertuples(index=False)]
    return "\n".join([header, rule, *rows])
