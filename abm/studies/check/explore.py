"""The explore study's check (:class:`ExploreCheck`): a truth picked per replicate, its
synthetic paper, ``abm explore`` run against it, and the rates summarised."""

from __future__ import annotations

import itertools
import math
import shutil
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from abm.core.errors import UsageError
from abm.core.validation import check_choice, check_int, check_number
from abm.studies.check.common import (
    RELIABILITY_BINS,
    SE_SOURCES,
    _int_seed,
    _rate,
    _run_points,
    replicate_seed,
)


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


def synthetic_targets(
    spec: Any,
    truth: int,
    ss: np.random.SeedSequence,
    config: Any,
    params: dict[str, Any] | None = None,
):
    """The spec's targets with the paper's numbers from runs of reading ``truth`` per
    condition (or of the model's ``params``, when given: a calibrate check's truth, a
    reading at a point of the priors; seeds from ``ss``): each number the mean of as many
    runs as the paper's
    averages (:func:`_averaged`: one for most; Table 7's 10 missions), se the spec's or,
    with ``config.se == "reference"``, the sd of ``config.reference_runs`` runs of the
    truth per condition over the square root of that many; and the first runs' seeds. A
    target declared as the paper's runs (``paper_runs``) keeps that declaration with the
    spec's se (the test takes each reading's own noise), or where the paper states its
    runs' sd (:func:`_states_its_sd`: Table 7) the sd of the synthetic paper's own runs;
    with the reference se it is the paper's error as it would have been, taken as known."""

    if params is None:
        params = {**spec.fixed, **spec.to_params(dict(spec.readings()[truth]))}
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
    if getattr(config, "se", "spec") == "reference":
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
        if ref is None and _states_its_sd(t):  # as the paper: its own runs' sd / sqrt(k)
            sd = float(runs.iloc[:k].std(ddof=1))
            se = max(sd if math.isfinite(sd) else 0.0, t.resolution) / math.sqrt(k)
        out.append(replace(t, paper=value, se=se, **own))
    return out, seeds


def _states_its_sd(target: Any) -> bool:
    """Whether the paper states its runs' sd for this number (``paper_runs`` with
    ``se_dof``: Table 7), which the test pools with ours (``pooled_with_paper``): a
    synthetic paper then states its own runs' sd, as the paper did, an sd of 0 (every run
    alike, e.g. at the time cap) printed as the number's resolution."""
    return target.paper_runs is not None and target.se_dof is not None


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
    row["temperature"] = float(res.table.temperature.iloc[0])  # P(truth)'s, last round
    row["stopped"] = res.stopped
    row["missions"] = res.n_runs
    row["wrong_leader"] = float(res.stopped == "confidence" and likely != truth)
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
