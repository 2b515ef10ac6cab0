"""Simulation-based calibration of the explorer's verdicts (``abm check``): truths drawn from
a scenario's reading space, synthetic papers made from them, the study run as a user runs it.

A replicate ``b`` draws its seeds from ``SeedSequence(seed, spawn_key=(b,))`` alone, so a
check gives the same ``check.csv`` on any engine and any number of workers, resumed or not.
For the explore study a replicate picks a truth (reading ``b mod size`` when ``truths`` covers
the space, else one drawn from the replicate's generator; ``truth`` fixes it), makes a
synthetic paper from one run of the truth per condition on fresh seeds (the spec's fixed
parameters give the paper's n, as they give every run; ``se`` from the spec's targets, or
the sd of ``reference_runs`` runs of the truth), then runs :func:`abm.studies.explore.run_explore`
on fresh seeds against those targets, as ``abm explore --targets`` would, and records the
truth's verdicts, its rank, every other reading's verdict, the leader's P(rank 1) and,
with ``race``, why the race stopped and whether it stopped on a wrong leader; and the
most probable reading (highest P(truth)), its P(truth) and the truth's.

Rates are reported with Clopper-Pearson (exact binomial) intervals
(``scipy.stats.binomtest(k, n).proportion_ci(method="exact")``); a statistic is called
calibrated when its interval holds the nominal value.
"""

from __future__ import annotations

import concurrent.futures as cf
import itertools
import json
import math
import shutil
from collections.abc import Callable, Sequence
from dataclasses import MISSING, asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from abm.core.atomic import save_figure, write_atomic
from abm.core.errors import UsageError
from abm.core.lock import writing
from abm.core.validation import check_choice, check_int, check_number

STUDIES = ("explore", "calibrate", "sensitivity", "search")
SE_SOURCES = ("targets", "reference")
CHECK_CSV, CHECK_JSON, CHECK_MD, CHECK_PNG = "check.csv", "check.json", "check.md", "check.png"
#: the bins of the reliability table: the most probable reading's stated P(truth) in [low, high)
RELIABILITY_BINS = (0.0, 0.5, 0.8, 0.95, 1.0 + 1e-9)
#: the central probability of every Clopper-Pearson interval the check reports
LEVEL = 0.95


def clopper_pearson(k: int, n: int, level: float = LEVEL) -> tuple[float, float]:
    """The exact (Clopper-Pearson) ``level`` interval of a binomial proportion ``k / n``
    (scipy's ``binomtest(k, n).proportion_ci(method="exact")``); NaNs for ``n = 0``."""
    from scipy.stats import binomtest

    if n == 0:
        return math.nan, math.nan
    ci = binomtest(int(k), int(n)).proportion_ci(confidence_level=level, method="exact")
    return float(ci.low), float(ci.high)


@dataclass(frozen=True)
class ExploreCheck:
    """What an explore check runs (stored in ``check.json``; a resume must match it)."""

    scenario: str
    truths: int = 20
    replications: int | None = None
    quick: bool = False
    truth: int | None = None
    se: str = "targets"
    reference_runs: int = 20
    race: bool = False
    confidence: float | None = None
    budget: int | None = None
    seed: int = 0
    alpha: float = 0.05
    #: explore a screening subset of this many readings (abm.studies.explore.screened), as the
    #: full report explores tracking; None: the whole space
    screen: int | None = None
    screen_seed: int = 0
    study: str = "explore"

    def checked(self) -> ExploreCheck:
        """The same settings, each checked (one line naming the field on a bad value)."""
        check_int("truths", self.truths, low=1, high=100_000)
        if self.replications is not None:
            check_int("replications", self.replications, low=1, high=100_000)
        check_choice("se", self.se, SE_SOURCES)
        check_int("reference_runs", self.reference_runs, low=2, high=100_000)
        check_int("seed", self.seed, low=0, high=2**63 - 1)
        check_number("alpha", self.alpha, low=0, high=1, low_inclusive=False, high_inclusive=False)
        if self.confidence is not None:
            check_number("confidence", self.confidence, low=0, high=1, low_inclusive=False)
        if self.screen is not None:
            check_int("screen", self.screen, low=1, high=10**6)
        check_int("screen_seed", self.screen_seed, low=0, high=2**63 - 1)
        if (self.confidence is not None or self.budget is not None) and not self.race:
            raise UsageError("confidence and budget are racing settings: give race=True (--race)")
        return self


def replicate_seed(root: int, replicate: int) -> np.random.SeedSequence:
    """The seed sequence of one replicate: ``SeedSequence(root, spawn_key=(replicate,))``."""
    return np.random.SeedSequence(root, spawn_key=(replicate,))


def _int_seed(ss: np.random.SeedSequence) -> int:
    return int(ss.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


def _run_points(spec: Any, points: list[dict[str, Any]], seeds: list[int]) -> pd.DataFrame:
    """One run per point, each on its seed, as the sweep engine runs it (derived columns
    added); a failed run raises RuntimeError naming its error."""
    from abm.core.scenarios import resolve_model
    from abm.studies.sweep.design import Run
    from abm.studies.sweep.executors import execute

    model_cls = resolve_model(spec.scenario)
    rows = []
    for i, (params, seed) in enumerate(zip(points, seeds, strict=True)):
        row, _ = execute(model_cls, Run(i, 0, seed, params), spec.max_steps)
        if row["status"] != "ok":
            raise RuntimeError(f"a run of the truth failed: {row['error']}")
        rows.append(row)
    df = pd.DataFrame(rows)
    return spec.derive(df) if spec.derive is not None else df


def check_spec(config: ExploreCheck) -> Any:
    """The reading space a check explores: the scenario's spec (quick or full), screened to
    ``config.screen`` readings (seed ``config.screen_seed``) when given."""
    from abm.studies.explore import load_spec, screened

    spec = load_spec(config.scenario, quick=config.quick)
    return spec if config.screen is None else screened(spec, config.screen, config.screen_seed)


def default_replications(spec: Any, config: ExploreCheck) -> int:
    """Runs per reading and condition: ``config.replications``, else the quick report's
    (half the quick spec's, at least 2) with ``quick``, else the spec's own."""
    if config.replications is not None:
        return config.replications
    return max(2, spec.replications // 2) if config.quick else spec.replications


def pick_truth(config: ExploreCheck, size: int, replicate: int) -> int:
    """The truth of a replicate: ``config.truth``; reading ``replicate mod size`` when the
    check's truths cover the space; else a reading drawn from the replicate's generator."""
    if config.truth is not None:
        return config.truth
    if config.truths >= size:
        return replicate % size
    pick = replicate_seed(config.seed, replicate).spawn(1)[0]
    return int(np.random.default_rng(pick).integers(size))


def synthetic_targets(spec: Any, truth: int, ss: np.random.SeedSequence, config: ExploreCheck):
    """The spec's targets with the paper's numbers from runs of reading ``truth`` per
    condition (seeds from ``ss``): each number the mean of as many runs as the paper's
    averages (:func:`_averaged`: one for most; Table 7's 10 missions), se the spec's or,
    with ``config.se == "reference"``, the sd of ``config.reference_runs`` runs of the
    truth per condition over the square root of that many; and the first runs' seeds. A
    target declared as the paper's runs (``paper_runs``) keeps that declaration with the
    spec's se (the test takes each reading's own noise); with the reference se it is the
    paper's error as it would have been, taken as known."""

    reading = spec.readings()[truth]
    params = {**spec.fixed, **spec.to_params(dict(reading))}
    conditions = spec.conditions()
    paper_ss, ref_ss = ss.spawn(2)
    cond_ss = paper_ss.spawn(len(conditions))
    seeds = [_int_seed(s) for s in cond_ss]
    paper = _run_points(spec, [{**params, **c} for c in conditions], seeds)
    paper["_condition"] = np.arange(len(conditions))
    count = [1] * len(conditions)  # runs the paper's numbers at a condition average
    for t in spec.targets:
        c = conditions.index(dict(t.condition))
        count[c] = max(count[c], _averaged(t))
    more = [(c, s) for c, k in enumerate(count) for s in cond_ss[c].spawn(k - 1)]
    if more:  # the rest of a condition's runs, on seeds spawned from its first one's
        extra = _run_points(
            spec, [{**params, **conditions[c]} for c, _ in more], [_int_seed(s) for _, s in more]
        )
        extra["_condition"] = [c for c, _ in more]
        paper = pd.concat([paper, extra], ignore_index=True)
    ref = None
    if config.se == "reference":
        n = config.reference_runs
        pts = [{**params, **c} for c in conditions for _ in range(n)]
        ref = _run_points(spec, pts, [_int_seed(s) for s in ref_ss.spawn(len(pts))])
        ref["_condition"] = np.repeat(np.arange(len(conditions)), n)
    out = []
    for t in spec.targets:
        c = conditions.index(dict(t.condition))
        k = _averaged(t)
        se, own = t.se, {}
        if ref is not None:  # the truth's sd over n runs / sqrt(k): known up to n - 1 dof
            sd = pd.to_numeric(ref[ref._condition == c][t.metric], errors="coerce").std(ddof=1)
            ok = bool(np.isfinite(sd) and sd > 0)
            se = float(sd) / math.sqrt(k) if ok else t.se
            own = {"paper_runs": None, "resolution": 0.0, "se_dof": n - 1 if ok else t.se_dof}
        runs = pd.to_numeric(paper[paper._condition == c][t.metric], errors="coerce")
        value = float(runs.iloc[:k].mean())  # the first k runs of the condition: the paper's
        out.append(replace(t, paper=value, se=se, **own))
    return out, seeds


def _averaged(target: Any) -> int:
    """How many runs of the truth a synthetic paper's number averages: the target's
    declared ``paper_runs``, else its ``averages`` (the paper's n behind its se)."""
    return int(target.paper_runs or target.averages)


def explore_replicate(config: ExploreCheck, replicate: int, work: str | Path) -> dict[str, Any]:
    """One replicate of an explore check (``work``: a scratch folder, removed after):
    the truth, its synthetic paper, the explorer run against it; one row of ``check.csv``."""
    from abm.studies.explore import run_explore

    spec = check_spec(config)
    size = len(spec.readings())
    truth = pick_truth(config, size, replicate)
    reps = default_replications(spec, config)
    _, paper_ss, run_ss = replicate_seed(config.seed, replicate).spawn(3)
    targets, paper_seeds = synthetic_targets(spec, truth, paper_ss, config)
    seed = _int_seed(run_ss)
    work = Path(work)
    shutil.rmtree(work, ignore_errors=True)
    race = {"confidence": config.confidence, "budget": config.budget} if config.race else {}
    if config.race and config.confidence is None and config.budget is None:
        race = {"confidence": 0.95}
    try:
        res = run_explore(
            config.scenario, work, spec=spec, replications=reps, seed=seed,
            targets=targets, engine="serial", progress=False, **race,
        )  # fmt: skip
    finally:
        shutil.rmtree(work, ignore_errors=True)
    table = res.table.set_index("reading")
    me = table.loc[truth]
    row: dict[str, Any] = {"replicate": replicate, "truth": truth, "seed": seed}
    row["paper_seeds"] = ";".join(map(str, paper_seeds))
    for col in [c for c in table if c.startswith("verdict_")]:
        v = me[col]
        row[f"consistent_{col[8:]}"] = math.nan if v == "unranked" else float(v == "consistent")
    row["consistent"] = float(me["p"] >= config.alpha) if np.isfinite(me["p"]) else math.nan
    row["truth_p"] = float(me["p"])
    row["truth_rank"] = float(me["rank"]) if not pd.isna(me["rank"]) else math.nan
    others = [int(r) for r in table.index if r != truth]
    row["others"] = ";".join(map(str, others))
    row["rejected"] = ";".join(str(r) for r in others if table.loc[r, "p"] < config.alpha)
    leader = int(res.table.reading.iloc[0])
    row["leader"] = leader
    row["leader_p_rank1"] = float(res.table.p_rank1.iloc[0])
    row["leader_is_truth"] = float(leader == truth)
    likely = int(res.table.reading[res.table.p_truth.idxmax()])  # the most probable reading
    row["likely"] = likely
    row["likely_p_truth"] = float(table.p_truth[likely])
    row["likely_is_truth"] = float(likely == truth)
    row["truth_p_truth"] = float(me["p_truth"])
    row["stopped"] = res.stopped
    row["missions"] = res.n_runs
    row["wrong_leader"] = float(res.stopped == "confidence" and likely != truth)
    return row


def _replicate(config: Any, replicate: int, work: str) -> dict[str, Any]:
    """The worker side: one replicate (module level, so any engine can ship it)."""
    folder = Path(work) / f"{replicate:06d}"
    if config.study == "calibrate":
        from abm.studies.check_calibrate import calibrate_replicate

        return calibrate_replicate(config, replicate, folder)
    if config.study == "sensitivity":
        from abm.studies.check_sensitivity import sensitivity_replicate

        return sensitivity_replicate(config, replicate, folder)
    if config.study == "search":
        from abm.studies.check_search import search_replicate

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
        from abm.studies.check_calibrate import summarize_calibrate

        return summarize_calibrate(df, config)
    if config.study == "sensitivity":
        from abm.studies.check_sensitivity import summarize_sensitivity

        return summarize_sensitivity(df, config)
    if config.study == "search":
        from abm.studies.check_search import summarize_search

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
    or :class:`abm.studies.check_sensitivity.SensitivityCheck`) asks for into ``out``:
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
        write_atomic(out / CHECK_MD, lambda p: Path(p).write_text(report(summary, config, sizes)))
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


def _rate(kind: str, what: str, k: int, n: int, nominal: float | None, **extra: Any) -> dict:
    low, high = clopper_pearson(k, n)
    row = {"statistic": kind, "what": what, "k": k, "n": n, "rate": k / n if n else math.nan}
    row.update(low=low, high=high, nominal=nominal if nominal is not None else math.nan, **extra)
    return row


def summarize(df: pd.DataFrame, config: ExploreCheck) -> pd.DataFrame:
    """The check's table: one row per statistic with ``k`` of ``n``, the rate and its
    Clopper-Pearson interval (``low``, ``high``) and the nominal value where there is one:
    ``size`` per table and combined (the truth consistent; nominal 1 - alpha), ``power``
    per other reading (rejected when it is not the truth), ``reliability`` per bin of the
    most probable reading's P(truth) (it is the truth; nominal the bin's mean stated P,
    :func:`reliability_rows`), and ``wrong_leader`` (races stopped at the confidence on a
    most probable reading that is not the truth; nominal 1 - confidence)."""
    rows = []
    for col in [c for c in df if c.startswith("consistent")]:
        v = df[col].dropna()
        what = "combined" if col == "consistent" else col[len("consistent_") :]
        rows.append(_rate("size", what, int(v.sum()), len(v), 1 - config.alpha))
    counts: dict[int, list[int]] = {}
    for others, rejected in zip(df.others, df.rejected, strict=True):
        rej = {int(x) for x in rejected.split(";") if x}
        for r in (int(x) for x in others.split(";") if x):
            k_n = counts.setdefault(r, [0, 0])
            k_n[0] += r in rej
            k_n[1] += 1
    for r in sorted(counts):
        rows.append(_rate("power", f"reading {r}", *counts[r], None))
    rows += reliability_rows(df)
    if config.race:
        stops = df[df.stopped == "confidence"]
        conf = config.confidence or 0.95
        rows.append(
            _rate("wrong_leader", "races stopped at the confidence", int(stops.wrong_leader.sum()),
                  len(stops), 1 - conf)
        )  # fmt: skip
    return pd.DataFrame(rows)


def reliability_rows(
    df: pd.DataFrame,
    stated: str = "likely_p_truth",
    hit: str = "likely_is_truth",
    name: str = "P(truth)",
) -> list[dict]:
    """The reliability rows: per bin of the most probable reading's stated P(truth) (the
    top-label reliability diagram), the share of replicates in which it is the truth, nominal
    the bin's mean stated P. ``stated="leader_p_rank1", hit="leader_is_truth", name="P(rank
    1)"`` gives the bootstrap leader's table from the same ``check.csv``; rows without the
    column (a check stored before it) are left out."""
    if stated not in df:
        return []
    keep = df[stated].notna().to_numpy()
    p, truth = df[stated].to_numpy(dtype=float)[keep], df[hit].to_numpy(dtype=float)[keep]
    rows = []
    for lo, hi in itertools.pairwise(RELIABILITY_BINS):
        sel = (p >= lo) & (p < hi)
        if sel.any():
            what = f"{name} in [{lo:g}, {min(hi, 1):g}]"
            rows.append(
                _rate(
                    "reliability", what, int(truth[sel].sum()), int(sel.sum()), float(p[sel].mean())
                )
            )
    return rows


#: statistics whose nominal is a ceiling (calibrated when the rate can be at most it)
AT_MOST = ("wrong_leader", "false_positive")


#: a verdict's interval wider than this is "undecided" even when it holds the nominal: at a
#: few replicates a 95 % Clopper-Pearson interval holds nearly any rate (3 of 3: [0.29, 1])
MAX_WIDTH = 0.2


def verdict(row: pd.Series, sizes: str) -> str:
    """One sentence from a summary row's interval: calibrated when it holds the nominal
    (for a rate that should be at most its nominal, when its lower end is at most it) and
    is at most :data:`MAX_WIDTH` wide; undecided when it holds it but is wider; NOT
    calibrated when it excludes it."""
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


def report(summary: pd.DataFrame, config: Any, sizes: str) -> str:
    """``check.md``: what was run, the table, and a verdict line per statistic."""
    settings = ", ".join(f"{k} = {v}" for k, v in asdict(config).items() if k != "study")
    sbc = (" SBC ranks | uniformity p |", "---|---|") if "ranks" in summary else ("", "")
    lines = [
        f"# abm check {config.scenario} --study {config.study}",
        "",
        f"{int(summary.n.max()) if len(summary) else 0} replicate(s) of {config.truths} at "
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
