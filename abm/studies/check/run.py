"""A check as ``abm check`` runs it (:func:`run_check`): the replicates on an engine into a
resumable folder, summarised, each statistic's verdict, the report and its figure."""

from __future__ import annotations

import concurrent.futures as cf
import itertools
import json
import shutil
from collections.abc import Callable, Sequence
from dataclasses import MISSING, asdict, fields
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from abm.core.atomic import save_figure, write_atomic
from abm.core.errors import UsageError
from abm.core.lock import writing
from abm.core.validation import check_choice, check_int
from abm.studies.check.common import CHECK_CSV, CHECK_JSON, CHECK_MD, CHECK_PNG, LEVEL
from abm.studies.check.explore import check_spec, default_replications, explore_replicate, summarize


def _replicate(config: Any, replicate: int, work: str) -> dict[str, Any]:
    """The worker side: one replicate (module level, so any engine can ship it)."""
    folder = Path(work) / f"{replicate:06d}"
    if config.study == "calibrate":
        from abm.studies.check.calibrate import calibrate_replicate

        return calibrate_replicate(config, replicate, folder)
    if config.study == "sensitivity":
        from abm.studies.check.sensitivity import sensitivity_replicate

        return sensitivity_replicate(config, replicate, folder)
    if config.study == "search":
        from abm.studies.check.search import search_replicate

        return search_replicate(config, replicate, folder)
    return explore_replicate(config, replicate, folder)


def _prepare_check(config: Any) -> tuple[Any, str]:
    """The checked config and the size the verdict lines name (refusals before any folder)."""
    config = config.checked()
    if config.study == "sensitivity":
        return config, f"samples = {config.samples}, r = {config.replications}"
    if config.study == "search":
        return config, (
            f"{config.budget} trials, missions {config.min_missions} -> {config.max_missions}"
        )
    if config.study == "calibrate":
        return config, (
            f"population = {config.population}, generations = {config.generations}, "
            f"missions = {config.missions}, acceptor = {config.acceptor}"
        )
    spec = check_spec(config)
    size = len(spec.readings())
    if config.truth is not None:
        check_int("truth", config.truth, low=0, high=size - 1)
    return config, f"r = {default_replications(spec, config)}"


def _summarize(df: pd.DataFrame, config: Any) -> pd.DataFrame:
    if config.study == "calibrate":
        from abm.studies.check.calibrate import summarize_calibrate

        return summarize_calibrate(df, config)
    if config.study == "sensitivity":
        from abm.studies.check.sensitivity import summarize_sensitivity

        return summarize_sensitivity(df, config)
    if config.study == "search":
        from abm.studies.check.search import summarize_search

        return summarize_search(df, config)
    return summarize(df, config)


def run_check(
    config: Any,
    out: str | Path,
    *,
    engine: str = "processes",
    workers: int | None = None,
    address: str | None = None,
    progress: Callable[[int, int], None] | None = None,
    figure: bool = True,
) -> pd.DataFrame:
    """Run (resumably, on any engine) the replicates ``config`` (an :class:`ExploreCheck`
    or :class:`abm.studies.check.sensitivity.SensitivityCheck`) asks for into ``out``:
    ``check.csv`` (rewritten whole as each replicate finishes), ``check.json``, ``check.md``
    and ``check.png``. A folder holding another check's ``check.json`` is refused (one
    line); the same check with more ``truths`` adds replicates (each depends on its index
    alone), fewer are refused. Returns the summary table (:func:`summarize`)."""
    from abm.studies.sweep.executors import ENGINES, open_executor

    check_choice("engine", engine, ENGINES)
    if address is not None and engine != "dask":
        raise UsageError(f"address is only used with engine 'dask'; got engine {engine!r}")
    if workers is not None:
        check_int("workers", workers, low=1, high=1024)
    config, sizes = _prepare_check(config)
    out = Path(out)
    meta = json.loads(json.dumps({**asdict(config), "layout": 1}))
    stored = _stored_meta(out, config)
    if stored is not None and {**stored, "truths": 0} != {**meta, "truths": 0}:
        diff = [k for k in meta if k != "truths" and stored.get(k) != meta[k]]
        shown = ", ".join(f"{k} {stored.get(k)!r} there, {meta[k]!r} here" for k in diff[:3])
        raise UsageError(
            f"out {str(out)!r} holds another check ({shown}); give another --out or the "
            "same command"
        )
    if stored is not None and int(stored.get("truths", 0)) > config.truths:
        raise UsageError(
            f"out {str(out)!r} holds a check of {stored['truths']} truths; give --truths "
            f"{stored['truths']} or more (more truths add replicates to it)"
        )
    with writing(out, "check"):
        write_atomic(out / CHECK_JSON, lambda p: Path(p).write_text(json.dumps(meta, indent=1)))
        rows = _stored_rows(out)
        done = {int(r["replicate"]) for r in rows}
        todo = [b for b in range(config.truths) if b not in done]
        work = out / "work"
        with open_executor(engine, workers=workers, address=address) as (pool, slots):
            pending = iter(todo)  # two replicates per slot in flight, each stored as it ends
            in_flight = {
                pool.submit(_replicate, config, b, str(work))
                for b in itertools.islice(pending, 2 * slots)
            }
            while in_flight:
                finished, in_flight = cf.wait(in_flight, return_when=cf.FIRST_COMPLETED)
                for fut in finished:
                    rows.append(fut.result())
                    _write_rows(out, rows)
                    if progress is not None:
                        progress(len(rows), config.truths)
                    for b in itertools.islice(pending, 1):
                        in_flight.add(pool.submit(_replicate, config, b, str(work)))
        shutil.rmtree(work, ignore_errors=True)
        summary = _summarize(_frame(rows), config)
        text = report(summary, config, sizes, replicates=len(rows))
        write_atomic(out / CHECK_MD, lambda p: Path(p).write_text(text))
        if figure:
            draw(summary, out / CHECK_PNG)
    return summary


def _stored_meta(out: Path, config: Any) -> dict[str, Any] | None:
    """The settings stored in ``out``, a field added since taking its default (a new
    setting with a default does not orphan an older check's folder)."""
    try:
        stored = json.loads((out / CHECK_JSON).read_text())
    except (OSError, ValueError):
        return None
    defaults = {
        f.name: json.loads(json.dumps(f.default))
        for f in fields(config)
        if f.default is not MISSING
    }
    return {**defaults, **stored}


def _stored_rows(out: Path) -> list[dict[str, Any]]:
    if not (out / CHECK_CSV).is_file():
        return []
    df = pd.read_csv(out / CHECK_CSV, dtype={"others": str, "rejected": str, "paper_seeds": str})
    return df.where(pd.notna(df), None).to_dict("records")


def _frame(rows: Sequence[dict[str, Any]]) -> pd.DataFrame:
    df = pd.DataFrame(list(rows)).sort_values("replicate", ignore_index=True)
    for col in ("others", "rejected", "paper_seeds"):
        if col in df:
            df[col] = df[col].fillna("").astype(str)
    return df


def _write_rows(out: Path, rows: Sequence[dict[str, Any]]) -> None:
    df = _frame(rows)
    write_atomic(out / CHECK_CSV, lambda p: df.to_csv(p, index=False, float_format="%.10g"))


def read_check(out: str | Path) -> pd.DataFrame:
    """A check folder's ``check.csv`` (one row per replicate, in replicate order)."""
    return _frame(_stored_rows(Path(out)))


#: statistics whose nominal is a ceiling: NOT calibrated when the interval's lower end is
#: above it, calibrated only when its upper end is at most :data:`CEILING_FACTOR` times it
#: (the rate shown at most that), undecided in between
AT_MOST = ("wrong_leader", "false_positive")
#: how far above a ceiling's nominal the interval may reach for "calibrated": a wrong-leader
#: rate of 0.05 is then shown below 0.10 (the two-sided rows allow their miss rate up to
#: 4-5x nominal: a size of 0.95 with an interval 0.2 wide)
CEILING_FACTOR = 2.0


#: a verdict's interval wider than this is "undecided" even when it holds the nominal: at a
#: few replicates a 95 % Clopper-Pearson interval holds nearly any rate (3 of 3: [0.29, 1])
MAX_WIDTH = 0.2


def verdict(row: pd.Series, sizes: str) -> str:
    """One sentence from a summary row's interval: calibrated when it holds the nominal
    and is at most :data:`MAX_WIDTH` wide; undecided when it holds it but is wider; NOT
    calibrated when it excludes it. For a rate that should be at most its nominal
    (:data:`AT_MOST`): NOT when the interval's lower end is above the nominal, calibrated
    when its upper end is at most :data:`CEILING_FACTOR` times the nominal, else
    undecided."""
    r = sizes
    shown = f"{row.rate:.3f} [{row.low:.3f}, {row.high:.3f}] of {row.n}"
    if row.statistic == "power":
        return f"power against {row.what} at {r}: {shown}"
    if row.statistic in ("reading", "pruner"):
        return f"{row.what} at {r}: {shown}"
    name = {
        "size": f"size ({row.what})",
        "reliability": f"reliability, {row.what}",
        "false_positive": f"null factor above noise ({row.what})",
        "coverage": f"coverage of the 90 % interval ({row.what})",
    }.get(row.statistic, "wrong-leader rate")
    if not np.isfinite(row.nominal) or row.n == 0:
        return f"{name} at {r}: no replicates"
    if row.statistic in AT_MOST:
        ok = row.low <= row.nominal
        ceiling = CEILING_FACTOR * row.nominal
        if ok and row.high > ceiling:  # can be at most the nominal, but not shown so
            return (
                f"undecided at {r}: {name} {shown} can be at most nominal {row.nominal:.3f},"
                f" but the interval reaches above {ceiling:.3f} (give more --truths)"
            )
    else:
        ok = row.low <= row.nominal <= row.high
    if ok and row.high - row.low > MAX_WIDTH:  # holds the nominal, but so would much else
        return (
            f"undecided at {r}: {name} {shown} holds nominal {row.nominal:.3f}, but the "
            f"interval is wider than {MAX_WIDTH:g} (give more --truths)"
        )
    word = "calibrated" if ok else "NOT calibrated"
    line = f"{word} at {r}: {name} {shown} {'holds' if ok else 'misses'} nominal {row.nominal:.3f}"
    if row.statistic == "coverage":
        line += f"; SBC rank histogram {row.ranks} (chi-square uniformity p = {row.rank_p:.2g})"
    return line


def report(summary: pd.DataFrame, config: Any, sizes: str, replicates: int | None = None) -> str:
    """``check.md``: what was run, the table, and a verdict line per statistic.
    ``replicates``: how many ran (default the largest ``n``, which counts trials, not
    replicates, in a search check)."""
    settings = ", ".join(f"{k} = {v}" for k, v in asdict(config).items() if k != "study")
    sbc = (" SBC ranks | uniformity p |", "---|---|") if "ranks" in summary else ("", "")
    done = replicates if replicates is not None else int(summary.n.max()) if len(summary) else 0
    lines = [
        f"# abm check {config.scenario} --study {config.study}",
        "",
        f"{done} replicate(s) of {config.truths} at "
        f"{sizes}; {settings}. Intervals: Clopper-Pearson {LEVEL:.0%}.",
        "",
        "| statistic | what | k | n | rate | low | high | nominal |" + sbc[0],
        "|---|---|---|---|---|---|---|---|" + sbc[1],
    ]
    for row in summary.itertuples(index=False):
        extra = f" {row.ranks} | {row.rank_p:.3g} |" if sbc[0] else ""
        lines.append(
            f"| {row.statistic} | {row.what} | {row.k} | {row.n} | {row.rate:.3f} | "
            f"{row.low:.3f} | {row.high:.3f} | {row.nominal:.3f} |{extra}".replace("nan", "")
        )
    lines += ["", *(f"- {verdict(row, sizes)}" for _, row in summary.iterrows()), ""]
    return "\n".join(lines)


def draw(summary: pd.DataFrame, path: str | Path) -> Path:
    """``check.png``: the size per table with its interval against the nominal, and the
    reliability diagram (stated P(truth) against the observed share it is the truth)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    size = summary[summary.statistic.isin(["size", "false_positive", "coverage", "pruner"])]
    x = np.arange(len(size))
    ax1.errorbar(x, size.rate, yerr=[size.rate - size.low, size.high - size.rate], fmt="o")
    if len(size) and np.isfinite(size.nominal.iloc[0]):
        ax1.axhline(float(size.nominal.iloc[0]), ls="--", color="grey", label="nominal")
        ax1.legend()
    ax1.set_xticks(x, size.what, rotation=20)
    ax1.set_ylim(0, 1.05)
    ax1.set_ylabel("share of replicates")
    ax1.set_title(
        {
            "size": "size (truth consistent)",
            "coverage": "coverage of the 90 % interval",
            "pruner": "the search's pruner",
        }.get(str(size.statistic.iloc[0]) if len(size) else "", "null factor above noise")
    )
    rel = summary[summary.statistic == "reliability"]
    ax2.plot([0, 1], [0, 1], ls="--", color="grey")
    ax2.errorbar(rel.nominal, rel.rate, yerr=[rel.rate - rel.low, rel.high - rel.rate], fmt="o")
    ax2.set_xlim(0, 1.05)
    ax2.set_ylim(0, 1.05)
    ax2.set_xlabel("stated P(truth) of the most probable reading")
    ax2.set_ylabel("observed share it is the truth")
    ax2.set_title("reliability")
    fig.tight_layout()
    try:
        return save_figure(fig, path, dpi=100)
    finally:
        plt.close(fig)
