"""The explore study as ``abm explore`` runs it: every reading swept into one results folder,
scored, raced (:func:`run_explore`), and its one-line summary."""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from abm.core.atomic import write_atomic
from abm.core.errors import UsageError
from abm.core.lock import writing
from abm.core.validation import check_bool, check_int
from abm.studies.explore.posterior import RESAMPLES, rank_probability, score
from abm.studies.explore.race import (
    AT_BUDGET,
    AT_CONFIDENCE,
    CONFIDENCE,
    FIXED,
    _contenders,
    indistinguishable,
    race_settings,
)
from abm.studies.explore.spec import EXPLORE, ExploreSpec, Target, _slug, load_spec
from abm.studies.explore.statistic import dependent_dropped

if TYPE_CHECKING:
    from abm.studies.sweep import SweepSummary


@dataclass
class ExploreResult:
    """What :func:`run_explore` wrote; ``summary`` is the sweep's (this call's runs and the
    failures stored in the folder)."""

    out: Path
    spec: ExploreSpec
    table: pd.DataFrame
    n_runs: int
    summary: SweepSummary
    #: what the table was scored against (the spec's targets unless others were given)
    targets: list[Target] = field(default_factory=list)
    #: what ``explore.json`` holds: missions, rounds, why it stopped, the leader's P(rank 1),
    #: the most probable reading and its P(truth)
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def stopped(self) -> str:
        """``"fixed"`` (no racing), ``"confidence"`` or ``"budget"``."""
        return self.meta.get("stopped", FIXED)

    @property
    def failed(self) -> int:
        """Failed runs in the folder: this call's and those stored by earlier calls."""
        return self.summary.failed + self.summary.stored_failed

    @property
    def unranked(self) -> pd.DataFrame:
        """The readings left unranked (a metric never measured in their runs) and why."""
        keep = self.table["unranked"].fillna("") != ""
        return self.table.loc[keep, ["reading", *self.spec.choices, "unranked"]]

    @property
    def tables(self) -> list[str]:
        return list(dict.fromkeys(t.table for t in self.targets or self.spec.targets))

    def best(self, table: str | None = None, n: int = 3) -> pd.DataFrame:
        """The ``n`` best readings for one table (lowest chi2 / dof), or combined."""
        if table is None:
            return self.table.head(n)
        slug = _slug(table)
        key = self.table[f"chi2_{slug}"] / self.table[f"dof_{slug}"]
        return self.table.loc[key.sort_values(kind="stable").index].head(n)


META = "explore.json"


def run_explore(
    scenario: str,
    out: str | Path,
    *,
    quick: bool = False,
    replications: int | None = None,
    seed: int = 0,
    spec: ExploreSpec | None = None,
    retry_failed: bool = False,
    overwrite: bool = False,
    targets: Sequence[Target] | None = None,
    confidence: float | None = None,
    budget: int | None = None,
    step: int | None = None,
    resamples: int = RESAMPLES,
    **run_options: Any,
) -> ExploreResult:
    """Run (resumably, on any sweep engine) and score a scenario's reading space.

    Writes the runs under ``out/runs``, the ranked table to ``out/explore.csv`` (whole or
    not at all) and what was run and why it stopped to ``out/explore.json``.
    ``run_options`` go to :func:`abm.studies.sweep.run_sweep`. Failed runs are stored and reported
    (``result.failed``, ``result.summary``) by every later call until
    ``retry_failed=True`` runs them again. The table is recomputed from ``out/runs``
    (whose design the sweep checks); an ``explore.csv`` without a sweep in ``out/runs``
    is only replaced with ``overwrite=True``. ``targets`` (e.g. from :func:`read_targets`)
    replace the spec's numbers in the scoring, not its runs.

    Every reading is first run ``replications`` times per condition (default: the
    spec's), and the table gets each reading's ``p_truth`` (:func:`score`), ``p_rank1``
    and bootstrap score interval (:func:`rank_probability`). With ``confidence`` or
    ``budget`` the explorer then races (adaptive replication): while the most probable
    reading's ``p_truth`` is below ``confidence`` (default 0.95) it adds ``step``
    replications per condition (default: as many as the reading has, doubling its missions
    each round) to every reading still in contention (``p_truth`` at least ``(1 -
    confidence) / readings``, ``p_rank1 > 0``, or its score interval reaching the
    leader's), most probable first, as long as they fit the ``budget`` of missions (runs,
    the first round's included; default ten times the first round's); it stops when no
    contender's step fits. A posterior does not depend on the stopping rule (the
    likelihood principle), so a race stopped at ``p_truth >= confidence`` names a wrong
    reading at most ``1 - confidence`` of the time when the posterior is calibrated
    (``abm check --race`` measures it).
    ``result.stopped`` (and ``explore.json``) says which ended it. Run ``k`` of a
    reading is the same run whatever the budget (the sweep's run-id seeds), and the
    bootstrap of round ``k`` is seeded from (``seed``, ``k``), so a seed gives the same
    race in any process, resumed or not.
    """
    from abm.studies.sweep import MANIFEST, Sweep, read_results, reuse_pool, run_sweep
    from abm.studies.sweep.runner import SweepSummary, _check_values

    retry_failed = check_bool("retry_failed", retry_failed)
    overwrite = check_bool("overwrite", overwrite)
    spec = spec or load_spec(scenario, quick=quick)
    reps = spec.replications if replications is None else replications
    reps = check_int("replications", reps, low=1, high=100_000)
    n_read, n_cond = len(spec.readings()), len(spec.conditions())
    confidence, budget, step = race_settings(n_read, n_cond, reps, confidence, budget, step)
    racing = confidence is not None
    pts, _ = spec.points()
    n_points = len(pts)
    out = Path(out)
    table_path = out / EXPLORE
    if table_path.exists() and not (out / "runs" / MANIFEST).exists() and not overwrite:
        raise UsageError(
            f"out {str(out)!r} holds {EXPLORE} but no sweep in runs/ (not this explorer's); "
            "give --overwrite (overwrite=True) to replace it, or another folder"
        )
    targets = list(spec.targets if targets is None else targets)
    count = np.full(n_read, reps)  # replications per reading (each at every condition)
    done = np.zeros(n_read, dtype=int)
    total = SweepSummary(out / "runs", 0, 0, 0, 0, 0)
    used, rounds = 0, 0
    if run_options.pop("check_values", True):  # every value is built before the folder is made
        _check_values(Sweep(spec.scenario, {}, points=pts, seed=seed, max_steps=spec.max_steps))
    with writing(out, "explore"):  # one writer at a time: the lock, then the rounds
        with reuse_pool():  # the rounds share one pool of warm workers
            while True:
                new = [
                    rep * n_points + r * n_cond + c
                    for r in range(n_read)
                    for rep in range(done[r], count[r])
                    for c in range(n_cond)
                ]
                stored_reps = _stored_replications(out / "runs")
                design = Sweep(
                    spec.scenario, {}, points=pts, replications=max(int(count.max()), stored_reps),
                    seed=seed, max_steps=spec.max_steps,
                )  # fmt: skip
                options = {**run_options, "check_values": False}
                options.update(retry_failed=retry_failed, run_ids=new)
                summary = run_sweep(design, out / "runs", **options)
                _add_summary(total, summary)
                used += len(new)
                done = count.copy()
                runs = read_results(out / "runs")
                rep_of, point_of = np.divmod(runs.run_id.to_numpy(), n_points)
                runs = runs[rep_of < count[point_of // n_cond]]  # this race's runs only
                table = score(spec, runs, n_points, targets=targets)
                boot = rank_probability(
                    spec,
                    runs,
                    n_points,
                    targets=targets,
                    resamples=resamples,
                    seed=seed,
                    round=rounds,
                )
                table = table.join(boot, on="reading")
                leader = int(table.reading.iloc[0])
                lead_p = float(boot.p_rank1[leader])
                likely = table.loc[table.p_truth.idxmax()]  # the most probable reading
                contenders = _contenders(table, leader, confidence or CONFIDENCE)
                table["in_contention"] = table.reading.isin(contenders)
                tied = indistinguishable(table, leader)
                rounds += 1
                if not racing:
                    stopped = FIXED
                    break
                if likely.p_truth >= confidence:
                    stopped = AT_CONFIDENCE
                    break
                left, added = budget - used, False
                for r in contenders:  # most likely first, while whole steps fit the budget
                    add = step or int(count[r])
                    if add * n_cond <= left:
                        count[r] += add
                        left -= add * n_cond
                        added = True
                if not added:
                    stopped = AT_BUDGET
                    break
        meta = {
            "stopped": stopped,
            "confidence": confidence,
            "budget": budget,
            "missions": used,
            "rounds": rounds,
            "replications": reps,
            "step": step,
            "resamples": resamples,
            "readings": n_read,
            "conditions": n_cond,
            "seed": seed,
            "leader": {c: _plain(table[c].iloc[0]) for c in spec.choices},
            "leader_p_rank1": lead_p,
            "most_probable": {c: _plain(likely[c]) for c in spec.choices},
            "most_probable_reading": int(likely.reading),
            "p_truth": float(likely.p_truth),
            "temperature": float(table.temperature.iloc[0]),
            "in_contention": int(table.in_contention.sum()),
            "indistinguishable": {str(r): round(p, 4) for r, p in tied.items()},
            "dropped": dependent_dropped(spec, targets),
            "unranked": int((table["unranked"] != "").sum()),
        }
        write_atomic(table_path, lambda tmp: table.to_csv(tmp, index=False))
        write_atomic(
            out / META, lambda tmp: Path(tmp).write_text(json.dumps(meta, indent=1) + "\n")
        )
    return ExploreResult(out, spec, table, used, total, targets, meta)


def _stored_replications(folder: Path) -> int:
    """The replications a sweep folder's manifest holds (0 if none)."""
    from abm.studies.sweep import MANIFEST

    try:
        return int(json.loads((folder / MANIFEST).read_text())["replications"])
    except (OSError, ValueError, KeyError, TypeError):
        return 0


def _add_summary(total: SweepSummary, part: SweepSummary) -> None:
    """Sum one round's sweep summary into the race's."""
    total.total += part.total
    total.already_done += part.already_done
    total.ran += part.ran
    total.failed += part.failed
    total.stored_failed += part.stored_failed
    total.retried += part.retried
    total.set_aside.extend(part.set_aside)
    total.first_error = total.first_error or part.first_error
    if part.missing:
        total.lose(part.missing, part.lost_because or "", part.resumable)


def _plain(x: Any) -> Any:
    """A numpy scalar as a plain Python value (for JSON)."""
    return x.item() if isinstance(x, np.generic) else x


def explore_line(res: ExploreResult) -> str:
    """One sentence: readings and missions run, the leader's P(rank 1), the most probable
    reading's P(truth), why it stopped."""
    m = res.meta
    if m["stopped"] == AT_CONFIDENCE:
        why = f"racing stopped at the confidence {m['confidence']:g} (of P(truth))"
    elif m["stopped"] == AT_BUDGET:
        why = (
            f"racing stopped at the budget of {m['budget']} missions (confidence "
            f"{m['confidence']:g} not reached)"
        )
    else:
        why = f"every reading run {m['replications']} time(s) per condition (no racing)"
    unranked = m.get("unranked", 0)
    left = f", {unranked} unranked (a metric missing in all their runs)" if unranked else ""
    tied = m.get("indistinguishable", {})
    shown = ", ".join(f"reading {r} ({p:.0%})" for r, p in list(tied.items())[:5])
    more = f" and {len(tied) - 5} more" if len(tied) > 5 else ""
    tied_line = f"; indistinguishable from the leader: {shown}{more}" if tied else ""
    dropped = m.get("dropped", [])
    dropped_line = (
        f"; left out as declared dependent (a group summing to a constant): {', '.join(dropped)}"
        if dropped
        else ""
    )
    truth = ""
    if "p_truth" in m:  # explore.json written before P(truth) has none
        truth = (
            f"; P(truth) (the posterior probability that a reading made the paper's numbers, "
            f"a uniform prior over the readings): reading {m['most_probable_reading']} "
            f"{m['p_truth']:.0%}"
        )
        if m.get("temperature", 1.0) < 1:
            truth += (
                f" (its one-run tables' densities tempered by {m['temperature']:.2f}, fitted "
                f"on our runs held out one at a time)"
            )
    return (
        f"{m['readings']} readings{left}, {m['missions']} missions in {m['rounds']} round(s); "
        f"the leader ranks first in {m['leader_p_rank1']:.0%} of {m['resamples']} bootstrap "
        f"resamples (P(rank 1): how stable the ranking is, not a probability of being the "
        f"truth){truth}, {m['in_contention']} reading(s) still in contention; {why}{tied_line}"
        f"{dropped_line}"
    )
