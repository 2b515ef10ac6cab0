"""The search's counted trials (a killed trial left out), its objectives, the Pareto front
and the stopping rule on it, and the choices' importances (fANOVA)."""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from abm.studies.explore import (
    _slug,
)
from abm.studies.search_space import IMPORTANCE_TOL


def _counted(study: Any) -> list[Any]:
    """The search's trials in order: every trial but those a kill interrupted and those
    run again for their failed missions (``retry_failed``: their reruns replace them)."""
    gone = {k for k in study.user_attrs if k.startswith(("killed_", "retried_"))}
    return [
        t
        for t in study.get_trials(deepcopy=False)
        if f"killed_{t.number}" not in gone and f"retried_{t.number}" not in gone
    ]


def _values(res: Mapping[str, Any], names: list[str]) -> list[float]:
    """A trial's objectives: per table (or over the combined tables) the explorer's raw
    distance ``d' V^-1 d`` per number (``stat_<table> / dof``), not the chi-square
    equivalent of its small-sample p: that one explodes in the far tail, where its few
    degrees of freedom make it noisy, and would teach the sampler that noise. The verdicts
    still come from the p."""
    if names == ["combined"]:
        return [res["distance"]]
    return [res[f"stat_{_slug(t)}"] / max(res[f"dof_{_slug(t)}"], 1) for t in names]


def _objective_matrix(trials: Sequence[Any]) -> np.ndarray:
    if not trials:  # every trial pruned or failed
        return np.zeros((0, 1))
    return np.array([t.values for t in trials], dtype=float).reshape(len(trials), -1)


def improved_front(values: np.ndarray) -> np.ndarray:
    """For each row (a complete trial's objectives, in trial order): True when no earlier
    row weakly dominates it (is at most as large in every objective)."""
    out = np.ones(len(values), dtype=bool)
    for i in range(1, len(values)):
        out[i] = not (values[:i] <= values[i]).all(axis=1).any()
    return out


def on_front(values: np.ndarray) -> np.ndarray:
    """The rows no other row dominates (at most as large everywhere, smaller somewhere)."""
    le = (values[:, None, :] <= values[None, :, :]).all(axis=2)
    lt = (values[:, None, :] < values[None, :, :]).any(axis=2)
    return ~(le & lt).any(axis=0)


def _settled(study, finished, names, patience) -> bool | None:
    """The last ``patience`` trials did not improve the front and the importances moved by
    at most :data:`IMPORTANCE_TOL` over them (None: the front moved, or too few trials; no
    importances were fitted)."""
    from optuna.trial import TrialState

    done = [t for t in finished if t.state == TrialState.COMPLETE]
    if len(finished) < 2 * patience or len(done) < 4:
        return None
    improved = improved_front(_objective_matrix(done))
    last = max(t.number for t, up in zip(done, improved, strict=True) if up)
    since = sum(t.number > last for t in finished)
    if since < patience:
        return None
    cut = finished[-patience].number
    before = [t for t in done if t.number < cut]
    if len(before) < 4:
        return None
    return _importance_shift(study, done, before, names) <= IMPORTANCE_TOL


def importances(study: Any, trials: Sequence[Any], names: list[str], seeds: int) -> pd.DataFrame:
    """fANOVA importances (Optuna's FanovaImportanceEvaluator) of every parameter for each
    objective, over ``trials`` (complete ones), as mean and sd over ``seeds`` evaluator
    seeds. An objective equal on every trial (one reading proposed again and again) has no
    variance to share out: it gets no rows."""
    import optuna
    from optuna.importance import FanovaImportanceEvaluator

    copy = optuna.create_study(directions=study.directions)
    copy.add_trials(trials)
    rows = []
    for i, name in enumerate(names):
        if np.ptp([t.values[i] for t in trials]) == 0:  # fANOVA: "zero total variance"
            continue
        per_seed = []
        for s in range(seeds):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                per_seed.append(optuna.importance.get_param_importances(
                    copy, evaluator=FanovaImportanceEvaluator(seed=s),
                    target=lambda t, i=i: t.values[i], normalize=True,
                ))  # fmt: skip
        for param in per_seed[0]:
            v = np.array([d.get(param, 0.0) for d in per_seed])
            rows.append({"objective": name, "parameter": param, "importance": float(v.mean()),
                         "sd": float(v.std(ddof=1)) if len(v) > 1 else 0.0})  # fmt: skip
    df = pd.DataFrame(rows, columns=["objective", "parameter", "importance", "sd"])
    return df.sort_values(["objective", "importance"], ascending=[True, False], ignore_index=True)


def _importance_shift(study, now, before, names) -> float:
    a = importances(study, now, names, 1).set_index(["objective", "parameter"]).importance
    b = importances(study, before, names, 1).set_index(["objective", "parameter"]).importance
    both = a.index.union(b.index)
    return float((a.reindex(both, fill_value=0) - b.reindex(both, fill_value=0)).abs().max())
