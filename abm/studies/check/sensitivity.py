"""``abm check --study sensitivity``: how often a factor that does nothing is "above noise".

Each replicate runs :func:`abm.studies.sensitivity.run_sensitivity` exactly as ``abm sensitivity``
would, on the scenario's model wrapped in a subclass (:func:`null_model`) that takes one
more factor, :data:`NULL` over [0, 1], and uses it only to shift the random stream: a run's
seed becomes ``SeedSequence(seed, spawn_key=(round(NULL * NULL_LEVELS),))``, so every
output's distribution is unchanged and only which draws a point sees moves with the
factor (as a seed offset per design point would). Its ``above_noise`` flag per metric is a
false positive; the check counts them over ``truths`` root seeds (each replicate's from
``SeedSequence(seed, spawn_key=(replicate,))``) with Clopper-Pearson intervals against the
nominal 5 %.
"""

from __future__ import annotations

import inspect
import math
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from abm.core.errors import UsageError
from abm.core.validation import check_choice, check_int

#: the null factor's name (a parameter of the wrapped model, ignored but for the seed)
NULL = "check_null"
#: distinct random streams over the null factor's range [0, 1]
NULL_LEVELS = 1000
#: the nominal false-positive rate a null factor's above_noise should keep
NOMINAL_FP = 0.05


def null_model(model_cls: type) -> type:
    """``model_cls`` with one more keyword parameter, :data:`NULL`, that only changes the
    seed (module-level in :mod:`abm.studies.check.sensitivity`, so the sweep can name it)."""
    name = f"Null{model_cls.__name__}"
    known = globals().get(name)
    if isinstance(known, type) and known.__mro__[1] is model_cls:
        return known

    from abm.core.model import seed_keyword

    try:  # rng= (Mesa 3.5's), or seed= as Mesa's tutorials write a plain model
        key = seed_keyword(model_cls)
    except UsageError:
        key = "rng"

    def __init__(self: Any, *args: Any, check_null: float = 0.0, **kw: Any) -> None:
        seed = kw.pop(key, None)
        if seed is not None:
            shift = round(float(check_null) * NULL_LEVELS)
            ss = np.random.SeedSequence(int(seed), spawn_key=(shift,))
            seed = int(ss.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))
        model_cls.__init__(self, *args, **{key: seed}, **kw)

    sig = inspect.signature(model_cls.__init__)
    params = list(sig.parameters.values())
    extra = inspect.Parameter(NULL, inspect.Parameter.KEYWORD_ONLY, default=0.0)
    at = next((i for i, p in enumerate(params) if p.kind is p.VAR_KEYWORD), len(params))
    __init__.__signature__ = sig.replace(parameters=[*params[:at], extra, *params[at:]])
    cls = type(name, (model_cls,), {"__init__": __init__, "__module__": __name__})
    cls.__qualname__ = name
    globals()[name] = cls
    return cls


@dataclass(frozen=True)
class SensitivityCheck:
    """What a sensitivity check runs (stored in ``check.json``; a resume must match it)."""

    scenario: str
    factors: tuple[tuple[str, float, float], ...]
    method: str = "morris"
    samples: int = 10
    replications: int = 4
    levels: int = 4
    metrics: tuple[str, ...] | None = None
    fixed: tuple[tuple[str, Any], ...] = ()
    truths: int = 20
    seed: int = 0
    study: str = "sensitivity"

    def checked(self) -> SensitivityCheck:
        from abm.core.scenarios import check_parameters, resolve_model
        from abm.studies.sensitivity import METHODS, Factor, check_metrics, points, typed_factors

        check_choice("method", self.method, METHODS)
        check_int("truths", self.truths, low=1, high=100_000)
        check_int("samples", self.samples, low=1, high=100_000)
        check_int("replications", self.replications, low=1, high=10_000)
        check_int("seed", self.seed, low=0, high=2**63 - 1)
        if not self.factors:
            raise UsageError("a sensitivity check needs at least one factor (--param)")
        names = [Factor(*f).name for f in self.factors]
        if NULL in names:
            raise UsageError(f"{NULL} is the check's own null factor; name another factor")
        model_cls = resolve_model(self.scenario)
        check_parameters(model_cls, dict(self.fixed))
        check_parameters(model_cls, {n.partition(".")[0]: None for n in names})
        if self.metrics is not None:  # named as abm sensitivity names them, before any run
            factors = typed_factors(model_cls, [Factor(*f) for f in self.factors])
            low = np.array([[f.low for f in factors]], dtype=float)
            point = points(factors, low, dict(self.fixed))[0]
            check_metrics(model_cls, list(self.metrics), point, option="--metric")
        return self


def sensitivity_replicate(
    config: SensitivityCheck, replicate: int, work: str | Path
) -> dict[str, Any]:
    """One replicate: the analysis with the null factor on the replicate's root seed; per
    metric whether the null factor is above noise (one row of ``check.csv``)."""
    from abm.core.scenarios import resolve_model
    from abm.studies.check.common import _int_seed, replicate_seed
    from abm.studies.sensitivity import Factor, run_sensitivity

    model = null_model(resolve_model(config.scenario))
    factors = [Factor(*f) for f in config.factors] + [Factor(NULL, 0.0, 1.0)]
    seed = _int_seed(replicate_seed(config.seed, replicate))
    work = Path(work)
    shutil.rmtree(work, ignore_errors=True)
    try:
        res = run_sensitivity(
            model, config.method, factors, work, samples=config.samples,
            replications=config.replications, seed=seed, fixed=dict(config.fixed),
            metrics=list(config.metrics) if config.metrics else None, levels=config.levels,
            engine="serial", progress=False,
        )  # fmt: skip
    finally:
        shutil.rmtree(work, ignore_errors=True)
    ind = res.indices[res.indices.parameter == NULL]
    row: dict[str, Any] = {"replicate": replicate, "seed": seed}
    for rec in ind.itertuples(index=False):
        row[f"null_above_{rec.metric}"] = float(bool(rec.above_noise))
    flags = [v for k, v in row.items() if k.startswith("null_above_")]
    row["null_above_any"] = float(any(flags)) if flags else math.nan
    return row


def summarize_sensitivity(df: pd.DataFrame, config: SensitivityCheck) -> pd.DataFrame:
    """One row per metric (and ``any``): how often the null factor is above noise, with
    its Clopper-Pearson interval and the nominal :data:`NOMINAL_FP`."""
    from abm.studies.check.common import _rate

    rows = []
    for col in [c for c in df if c.startswith("null_above_")]:
        v = df[col].dropna()
        what = col[len("null_above_") :]
        rows.append(_rate("false_positive", what, int(v.sum()), len(v), NOMINAL_FP))
    return pd.DataFrame(rows)
