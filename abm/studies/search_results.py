"""What a search wrote (:class:`SearchResult`): its trials, Pareto front, best readings and
importances as tables, its report's lines and its figure."""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from abm.core.atomic import write_atomic
from abm.studies.calibrate import _to_params
from abm.studies.explore import (
    ALPHA,
    CONSISTENT,
    REJECTED,
    ExploreSpec,
    _slug,
    rank_probability,
    score,
)
from abm.studies.search_front import (
    _counted,
    _objective_matrix,
    importances,
    improved_front,
    on_front,
)
from abm.studies.search_space import (
    AT_PATIENCE,
    BEST,
    BEST_N,
    FIGURE,
    FRONT,
    IMPORTANCE_TOL,
    IMPORTANCES,
    REPORT,
    SEARCH,
    Space,
    _plain,
    _qualname,
)


@dataclass
class SearchResult:
    """What :func:`run_search` wrote: ``table`` is ``search.csv`` (every trial), ``front``
    the non-dominated complete trials, ``best`` the best trials per table with their
    verdicts and P(rank 1), ``importances`` fANOVA importances (mean and sd over evaluator
    seeds) per objective, ``meta`` what ``search.json`` records of the run."""

    out: Path
    spec: ExploreSpec
    objectives: list[str]
    table: pd.DataFrame
    front: pd.DataFrame
    best: pd.DataFrame
    importances: pd.DataFrame
    meta: dict[str, Any] = field(default_factory=dict)
    #: the missions this call ran, the stored ones it reused and the failed ones
    summary: Any = None

    @property
    def stopped(self) -> str:
        """``"patience"`` or ``"budget"``."""
        return self.meta["stopped"]


# --------------------------------------------------------------------------- results


def _results(out, study, space, missions, names, tables, stopped, budget, patience, seeds):
    from optuna.trial import TrialState

    counted = _counted(study)
    rows = []
    for k, t in enumerate(counted):
        stats = dict(t.user_attrs.get("stats", {}))
        reading, values = _trial_point(space, t)
        row: dict[str, Any] = {"trial": k, "number": t.number, "state": t.state.name.lower()}
        row.update({c: _plain(v) for c, v in reading.items()})
        row.update({f"param.{p.name}": v for p, v in zip(space.priors, values, strict=True)})
        row["missions"] = stats.get("missions", 0)
        for table in tables:
            s = _slug(table)
            for key in ("chi2", "dof", "p", "stat"):
                row[f"{key}_{s}"] = stats.get(f"{key}_{s}", math.nan)
        for key in ("chi2", "dof", "p", "score", "distance", "failed"):
            row[key] = stats.get(key, math.nan)
        row["seed"] = t.user_attrs.get("seed")
        rows.append(row)
    table = pd.DataFrame(rows)
    done = [t for t in counted if t.state == TrialState.COMPLETE]
    vals = _objective_matrix(done)
    pos = {t.number: k for k, t in enumerate(counted)}
    table["improved_front"] = False
    table["on_front"] = False
    if len(done):
        table.loc[[pos[t.number] for t in done], "improved_front"] = improved_front(vals)
        table.loc[[pos[t.number] for t in done], "on_front"] = on_front(vals)
    front = table[table.on_front].copy()
    for i, name in enumerate(names):
        front[f"objective_{_slug(name)}"] = vals[on_front(vals), i] if len(done) else []
    imps = importances(study, done, names, seeds) if len(done) >= 4 else pd.DataFrame(
        columns=["objective", "parameter", "importance", "sd"])  # fmt: skip
    best = _best(space, missions, table, counted, tables)
    n_state = table.state.value_counts().to_dict() if len(table) else {}
    last = int(table.trial[table.improved_front].max()) if table.improved_front.any() else None
    meta = {
        "stopped": stopped, "budget": budget, "patience": patience, "trials": len(table),
        "states": n_state, "missions": int((table.missions * len(space.spec.conditions())).sum()),
        "last_improved": last, "objectives": names, "importance_seeds": seeds,
    }  # fmt: skip
    return SearchResult(out, space.spec, names, table, front, best, imps, meta)


def _trial_point(space: Space, t: Any) -> tuple[dict[str, Any], list[float]]:
    reading = {}
    for name, opts in space.choices.items():
        reading[name] = opts[space.labels(name).index(t.params[name])]
    values = [float(p.factor.value(t.params[p.name])) for p in space.priors]
    return reading, values


def _best(space, missions, table, counted, tables, n: int = BEST_N) -> pd.DataFrame:
    """The ``n`` best complete trials per table (and combined) by chi2 / dof, their
    verdicts, and their P(rank 1) among those ``n`` (the explorer's bootstrap on their
    stored missions)."""
    done = table[table.state == "complete"]
    rows = []
    for table_name in [*tables, None]:
        key = done.score if table_name is None else (
            done[f"chi2_{_slug(table_name)}"] / done[f"dof_{_slug(table_name)}"])  # fmt: skip
        top = done.loc[key.sort_values(kind="stable").index].drop_duplicates("seed").head(n)
        if top.empty:
            continue
        runs, params_of, readings = [], {}, []
        for k, rec in enumerate(top.itertuples()):
            t = counted[int(rec.trial)]
            reading, values = _trial_point(space, t)
            r, n_points, _ = missions.run(reading, values, int(rec.seed), int(rec.missions))
            rep, c = np.divmod(r.run_id.to_numpy(), n_points)
            r = r.assign(run_id=rep * (len(top) * n_points) + k * n_points + c)
            runs.append(r)
            params_of[k] = _to_params(space.spec, space.priors, values, reading)
            readings.append((reading, values))
        spec = space.spec
        race = ExploreSpec(
            spec.scenario, {"trial": list(range(len(top)))},
            functools.partial(_params_of, params_of), spec.targets, fixed=spec.fixed,
            derive=spec.derive, combined=spec.combined if table_name is None else [table_name],
        )  # fmt: skip
        allruns = pd.concat(runs, ignore_index=True)
        n_pts = len(top) * n_points
        scored = score(race, allruns, n_pts, targets=missions.targets).set_index("reading")
        boot = rank_probability(race, allruns, n_pts, targets=missions.targets, seed=0)
        s = None if table_name is None else _slug(table_name)
        group = []
        for k, rec in enumerate(top.itertuples()):
            reading, values = readings[k]
            row = {"table": table_name or "combined", "rank": 0, "trial": int(rec.trial)}
            row.update({c: _plain(v) for c, v in reading.items()})
            row.update({f"param.{p.name}": v for p, v in zip(space.priors, values, strict=True)})
            if s is None:
                row.update(chi2=scored.chi2[k], dof=scored.dof[k], p=scored.p[k])
                row["verdict"] = CONSISTENT if scored.p[k] >= ALPHA else REJECTED
            else:
                row.update(chi2=scored[f"chi2_{s}"][k], dof=scored[f"dof_{s}"][k],
                           p=scored[f"p_{s}"][k], verdict=scored[f"verdict_{s}"][k])  # fmt: skip
            row["p_rank1"] = float(boot.p_rank1[k])
            group.append(row)
        # ranked as the explorer ranks them scored together (their pooled correlation)
        group.sort(key=lambda r: r["chi2"] / max(r["dof"], 1))
        for rank, row in enumerate(group, start=1):
            row["rank"] = rank
        rows.extend(group)
    return pd.DataFrame(rows)


def _params_of(params_of: Mapping[int, dict[str, Any]], reading: Mapping[str, Any]) -> dict:
    return dict(params_of[reading["trial"]])


# --------------------------------------------------------------------------- writing


def _write(res: SearchResult, figures: bool) -> None:
    out = res.out
    write_atomic(out / SEARCH, lambda tmp: res.table.to_csv(tmp, index=False))
    write_atomic(out / FRONT, lambda tmp: res.front.to_csv(tmp, index=False))
    write_atomic(out / BEST, lambda tmp: res.best.to_csv(tmp, index=False))
    write_atomic(out / IMPORTANCES, lambda tmp: res.importances.to_csv(tmp, index=False))
    text = "\n".join(summary_lines(res)) + "\n"
    write_atomic(out / REPORT, lambda tmp: Path(tmp).write_text(text))
    if figures:
        fig = search_figure(res)
        write_atomic(out / FIGURE, lambda tmp: fig.savefig(tmp, format="png", dpi=110))
        import matplotlib.pyplot as plt

        plt.close(fig)


def summary_lines(res: SearchResult) -> list[str]:
    """search.md: sentences made from the numbers."""
    m, t = res.meta, res.table
    states = ", ".join(f"{n} {s}" for s, n in sorted(m["states"].items()))
    name = res.spec.scenario
    lines = [f"# Search of {name if isinstance(name, str) else _qualname(name)}", ""]
    lines.append(
        f"- {m['trials']} trials ({states}), {m['missions']} missions; objectives: "
        f"{', '.join(res.objectives)} (each the explorer's distance d' V^-1 d per number; "
        "verdicts and the best readings by its test's p)."
    )
    if m["stopped"] == AT_PATIENCE:
        lines.append(
            f"- Stopped by the rule: the last {m['patience']} trials did not improve the front "
            f"(last improvement at trial {m['last_improved']}) and the importances moved by at "
            f"most {IMPORTANCE_TOL:g}."
        )
    else:
        last = m["last_improved"]
        lines.append(
            f"- Stopped at the budget of {m['budget']} trials; the front last improved at trial "
            f"{last} ({m['trials'] - 1 - last if last is not None else m['trials']} trials "
            "before the end), so the front may still move."
        )
    lines.append(f"- The front holds {len(res.front)} trial(s).")
    for table_name, d in res.best.groupby("table", sort=False) if len(res.best) else []:
        r = d.iloc[0]
        choice = ", ".join(f"{c}={r[c]}" for c in res.spec.choices if c in r) or "the defaults"
        pars = ", ".join(f"{c[6:]}={r[c]:.4g}" for c in d if c.startswith("param."))
        lines.append(
            f"- {table_name}: best trial {int(r.trial)} ({choice}{'; ' + pars if pars else ''}): "
            f"chi2 = {r.chi2:.3g} on {int(r.dof)} dof, p = {r.p:.3g}, {r.verdict}; it ranks "
            f"first in {r.p_rank1:.0%} of the bootstrap resamples among the {len(d)} best."
        )
    for obj, d in res.importances.groupby("objective", sort=False):
        top = ", ".join(
            f"{r.parameter} {r.importance:.2f} ± {r.sd:.2f}" for r in d.head(3).itertuples()
        )
        lines.append(
            f"- What matters for {obj} (fANOVA, mean ± sd over {m['importance_seeds']} evaluator "
            f"seeds): {top}."
        )
    if not len(t):
        lines.append("- No trial ran.")
    return lines


def search_figure(res: SearchResult) -> Any:
    """Left: the trials' objectives (the first two; or score by trial), the front marked;
    right: the importances per objective."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4))
    done = res.table[res.table.state == "complete"]
    if len(res.objectives) >= 2:
        x, y = (done[f"stat_{_slug(o)}"] / done[f"dof_{_slug(o)}"] for o in res.objectives[:2])
        ax.scatter(x, y, s=10, c="0.6", label="trials")
        f = done.on_front
        ax.scatter(x[f], y[f], s=20, c="C3", label="front")
        ax.set_xlabel(f"{res.objectives[0]} distance per number")
        ax.set_ylabel(f"{res.objectives[1]} distance per number")
        ax.set_xscale("log")
    else:
        ax.scatter(done.trial, done.distance, s=10, c="0.6", label="trials")
        ax.set_xlabel("trial")
        ax.set_ylabel("combined distance per number")
    ax.set_yscale("log")
    ax.legend()
    imp = res.importances
    if len(imp):
        piv = imp.pivot(index="parameter", columns="objective", values="importance").fillna(0)
        err = imp.pivot(index="parameter", columns="objective", values="sd").fillna(0)
        piv.plot.barh(ax=bx, xerr=err)
        bx.set_xlabel("fANOVA importance")
    fig.tight_layout()
    return fig
