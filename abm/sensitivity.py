"""Global sensitivity analysis of a scenario with SALib: Morris screening or Sobol indices
(Saltelli sampling) of every numeric end-of-run metric, the runs going through the sweep engine.

A factor is a numeric model parameter, or a field of a dict-valued parameter named with a
dot (``reading.robot_sigma`` sets ``params["reading"]["robot_sigma"]``). SALib draws the
sample points; each point becomes one design point of a sweep made of an explicit list of
points, replicated ``replications`` times with seeds spawned from one root seed, so a stopped
analysis resumes and any single run can be re-run alone. The model's own randomness is
averaged out per point (the output of a point is the mean of its replications) before SALib
computes the indices; the bootstrap intervals then cover the sampling of the factor space,
and the replications the model's noise.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from abm.validation import check_choice, check_int, check_number

METHODS = ("morris", "sobol")
#: Columns of ``indices.csv`` after ``parameter`` and ``metric``, per method.
INDEX_COLUMNS = {
    "morris": ("mu_star", "mu_star_conf", "sigma", "mu"),
    "sobol": ("S1", "S1_conf", "ST", "ST_conf"),
}
INDICES = "indices.csv"
PROBLEM = "problem.json"


@dataclass(frozen=True)
class Factor:
    """One factor of the analysis: a parameter (or ``param.field``) varied over [low, high]."""

    name: str
    low: float
    high: float
    integer: bool = False

    def __post_init__(self) -> None:
        parts = self.name.split(".")
        if not self.name or len(parts) > 2 or not all(p.isidentifier() for p in parts):
            raise ValueError(f"factor name must be 'param' or 'param.field'; got {self.name!r}")
        low = check_number(f"{self.name} low", self.low)
        check_number(f"{self.name} high", self.high, low=low, low_inclusive=False)

    def value(self, x: float) -> float | int:
        """The parameter value for a sample coordinate ``x`` in [low, high]."""
        return round(x) if self.integer else float(x)


def parse_factor(text: str) -> Factor:
    """``name=low:high`` -> a (real) Factor; see :func:`typed_factors` for integers."""
    name, sep, span = text.partition("=")
    low, colon, high = span.partition(":")
    if not sep or not colon:
        raise ValueError(f"--param must look like name=low:high; got {text!r}")
    try:
        lo, hi = float(low), float(high)
    except ValueError:
        raise ValueError(
            f"--param {name.strip()}: low and high must be numbers; got {span!r}"
        ) from None
    return Factor(name.strip(), lo, hi)


def typed_factors(model_cls: type, factors: Sequence[Factor]) -> list[Factor]:
    """The factors, each integer where the model's default for it is an integer (a size
    such as n_robots is sampled on whole numbers), after checking the model takes them."""
    from dataclasses import replace

    from abm.scenarios import check_parameters, model_parameters

    check_parameters(model_cls, {f.name.partition(".")[0]: None for f in factors})
    defaults = model_parameters(model_cls)
    out = []
    for f in factors:
        d = defaults.get(f.name)
        integer = isinstance(d, int) and not isinstance(d, bool)
        out.append(replace(f, integer=integer) if integer != f.integer else f)
    return out


def problem(factors: Sequence[Factor]) -> dict[str, Any]:
    """The SALib problem dict of ``factors``."""
    names = [f.name for f in factors]
    if len(set(names)) != len(names):
        raise ValueError(f"each factor may be given once; got {names}")
    if len(factors) < 2:
        raise ValueError("a sensitivity analysis needs at least two factors")
    return {
        "num_vars": len(factors),
        "names": names,
        "bounds": [[f.low, f.high] for f in factors],
    }


def sample(
    method: str, factors: Sequence[Factor], samples: int, *, seed: int, levels: int = 4
) -> np.ndarray:
    """SALib's sample matrix, one row per design point.

    Morris: ``samples`` trajectories of ``len(factors) + 1`` points on a ``levels`` grid.
    Sobol: Saltelli's scheme without second-order terms, ``samples * (len(factors) + 2)``
    points (``samples`` should be a power of two).
    """
    check_choice("method", method, METHODS)
    samples = check_int("samples", samples, low=2, high=1_000_000)
    prob = problem(factors)
    if method == "morris":
        from SALib.sample import morris

        levels = check_int("levels", levels, low=2, high=100)
        return morris.sample(prob, samples, num_levels=levels, seed=seed)
    from SALib.sample import sobol

    if samples & (samples - 1):
        raise ValueError(f"samples must be a power of two for Sobol (Saltelli); got {samples}")
    return sobol.sample(prob, samples, calc_second_order=False, seed=seed)


def points(
    factors: Sequence[Factor], x: np.ndarray, fixed: Mapping[str, Any] | None = None
) -> list[dict[str, Any]]:
    """The model parameters of each sample row: ``fixed`` with the factors set on top."""
    out = []
    for row in np.asarray(x, dtype=float):
        params = {k: (dict(v) if isinstance(v, Mapping) else v) for k, v in (fixed or {}).items()}
        for f, value in zip(factors, row, strict=True):
            top, _, field = f.name.partition(".")
            if field:
                inner = params.get(top)
                if inner is not None and not isinstance(inner, Mapping):
                    raise ValueError(
                        f"factor {f.name}: parameter {top} is fixed to {inner!r}, not a dict"
                    )
                params[top] = {**(inner or {}), field: f.value(value)}
            else:
                params[top] = f.value(value)
        out.append(params)
    return out


def analyze(
    method: str,
    factors: Sequence[Factor],
    x: np.ndarray,
    outputs: pd.DataFrame,
    *,
    seed: int,
    levels: int = 4,
) -> tuple[pd.DataFrame, list[str]]:
    """Indices of every column of ``outputs`` (one row per sample row of ``x``).

    Returns the tidy table (``parameter``, ``metric``, the method's columns) and notes on
    the metrics left out (constant, or undefined at some point) or analysed in part: under
    Morris a metric undefined at some points is analysed on the trajectories where it is
    defined throughout (its elementary effects need both ends), if at least two remain.
    """
    check_choice("method", method, METHODS)
    prob = problem(factors)
    x = np.asarray(x, dtype=float)
    rows, skipped = [], []
    for metric in outputs.columns:
        y = outputs[metric].to_numpy(dtype=float)
        xm = x
        if not np.all(np.isfinite(y)):
            bad = int((~np.isfinite(y)).sum())
            if method != "morris":
                skipped.append(f"{metric} (undefined at {bad} points)")
                continue
            size = len(factors) + 1  # one Morris trajectory
            whole = np.isfinite(y.reshape(-1, size)).all(axis=1)
            if whole.sum() < 2:
                skipped.append(f"{metric} (undefined at {bad} points)")
                continue
            xm = x.reshape(-1, size, x.shape[1])[whole].reshape(-1, x.shape[1])
            y = y.reshape(-1, size)[whole].ravel()
            skipped.append(
                f"{metric} (on {int(whole.sum())} of {len(whole)} trajectories: "
                "undefined on the others)"
            )
        if np.ptp(y) == 0:
            skipped.append(f"{metric} (constant)")
            continue
        if method == "morris":
            from SALib.analyze import morris

            res = morris.analyze(prob, xm, y, num_levels=levels, seed=seed)
        else:
            from SALib.analyze import sobol

            res = sobol.analyze(prob, y, calc_second_order=False, seed=seed)
        for i, name in enumerate(prob["names"]):
            rows.append(
                {
                    "parameter": name,
                    "metric": metric,
                    **{c: float(res[c][i]) for c in INDEX_COLUMNS[method]},
                }
            )
    cols = ["parameter", "metric", *INDEX_COLUMNS[method]]
    return pd.DataFrame(rows, columns=cols), skipped


@dataclass
class SensitivityResult:
    """What :func:`run_sensitivity` wrote: the indices, and where."""

    out: Path
    method: str
    indices: pd.DataFrame
    skipped: list[str]
    n_points: int
    n_runs: int
    failed: int

    @property
    def figure(self) -> Path:
        return self.out / "indices.png"

    def dominant(self, metric: str) -> str | None:
        """The factor with the largest main index (mu_star or ST) for ``metric``."""
        key = INDEX_COLUMNS[self.method][0 if self.method == "morris" else 2]
        df = self.indices[self.indices.metric == metric]
        return None if df.empty else str(df.loc[df[key].idxmax(), "parameter"])


def run_sensitivity(
    model: type | str,
    method: str,
    factors: Sequence[Factor],
    out: str | Path,
    *,
    samples: int,
    replications: int = 1,
    seed: int = 0,
    fixed: Mapping[str, Any] | None = None,
    metrics: Sequence[str] | None = None,
    levels: int = 4,
    collect_steps: bool = False,
    derive: Callable[[Path], pd.DataFrame] | None = None,
    **run_options: Any,
) -> SensitivityResult:
    """Sample, run (resumably, on any sweep engine), analyse; write ``indices.csv`` and a figure.

    ``run_options`` go to :func:`abm.sweep.run_sweep` (engine, workers, address, progress).
    ``metrics`` limits the outputs (default: every numeric metric the runs return).
    ``collect_steps`` stores each run's DataCollector rows, and ``derive`` (the runs folder
    -> the results table with more columns, e.g. cohesion read at one step) makes outputs
    of them.
    """
    from abm.sweep import Sweep, read_results, run_sweep

    seed = check_int("seed", seed, low=0)
    replications = check_int("replications", replications, low=1, high=10_000)
    out = Path(out)
    x = sample(method, factors, samples, seed=seed, levels=levels)
    factors = typed_factors(_model_class(model), factors)
    # fixed values go into every point, so that a factor's field of a dict-valued
    # parameter lands on top of the fixed dict instead of replacing it
    design = Sweep(
        model,
        {},
        points=points(factors, x, fixed),
        replications=replications,
        seed=seed,
        collect_steps=collect_steps,
    )
    summary = run_sweep(design, out / "runs", **run_options)
    runs = read_results(out / "runs") if derive is None else derive(out / "runs")
    ok = runs[runs.status == "ok"].copy()
    ok["point"] = ok.run_id % design.n_points
    outputs = _point_means(ok, design.n_points, metrics, exclude=_bookkeeping(design))
    indices, skipped = analyze(method, factors, x, outputs, seed=seed, levels=levels)
    out.mkdir(parents=True, exist_ok=True)
    indices.to_csv(out / INDICES, index=False)
    (out / PROBLEM).write_text(
        json.dumps(
            {
                "method": method,
                "factors": [f.__dict__ for f in factors],
                "samples": samples,
                "levels": levels,
                "replications": replications,
                "seed": seed,
                "skipped": skipped,
            },
            indent=2,
        )
        + "\n"
    )
    result = SensitivityResult(
        out, method, indices, skipped, design.n_points, design.n_runs, summary.failed
    )
    import matplotlib.pyplot as plt

    fig = indices_figure(indices, method)
    fig.savefig(result.figure, dpi=110)
    plt.close(fig)
    return result


def _model_class(model: type | str) -> type:
    from abm.scenarios import resolve_model

    return resolve_model(model)


#: The bookkeeping columns of a sweep's results table (abm.sweep's execute): not metrics.
BOOKKEEPING = ("run_id", "replication", "seed", "status", "error", "wall_time", "model_steps")


def _bookkeeping(design: Any) -> set[str]:
    """Columns of a results table that are not metrics: ids, status, the parameters."""
    from abm.scenarios import model_parameters

    return {*BOOKKEEPING, "point", *model_parameters(design.model_cls)}


def _point_means(
    ok: pd.DataFrame, n_points: int, metrics: Sequence[str] | None, exclude: set[str]
) -> pd.DataFrame:
    """Per design point, the mean over its replications of each numeric metric."""
    numeric = [
        c
        for c in ok.columns
        if c not in exclude and pd.api.types.is_numeric_dtype(ok[c]) and ok[c].dtype != bool
    ]
    if metrics is not None:
        unknown = [m for m in metrics if m not in ok.columns]
        if unknown:
            raise ValueError(f"metrics {unknown} are not among the run's metrics {numeric}")
        numeric = list(metrics)
    means = ok.groupby("point")[numeric].mean()
    return means.reindex(range(n_points))  # a point with no ok run is undefined (NaN)


def indices_figure(indices: pd.DataFrame, method: str, metrics: Sequence[str] | None = None):
    """One horizontal bar panel per metric: mu* (Morris) or S1 and ST (Sobol), with intervals."""
    import matplotlib.pyplot as plt

    names = list(metrics or dict.fromkeys(indices.metric))
    n = max(len(names), 1)
    cols = min(n, 3)
    rows = math.ceil(n / cols)
    height = 0.6 + 0.4 * max(indices.parameter.nunique(), 2)
    fig, axes = plt.subplots(rows, cols, figsize=(4.4 * cols, height * rows), squeeze=False)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    for ax, metric in zip(axes.flat, names, strict=False):
        d = indices[indices.metric == metric]
        y = np.arange(len(d))
        if method == "morris":
            ax.barh(y, d.mu_star, xerr=d.mu_star_conf, color="tab:blue", capsize=3)
            ax.set_xlabel("mu* (mean |elementary effect|)")
        else:
            ax.barh(y - 0.2, d.S1, 0.4, xerr=d.S1_conf, label="S1 (first order)", capsize=3)
            ax.barh(y + 0.2, d.ST, 0.4, xerr=d.ST_conf, label="ST (total)", capsize=3)
            ax.set_xlabel("Sobol index")
            ax.legend(fontsize="small")
        ax.set_yticks(y, d.parameter)
        ax.set_title(metric, fontsize="medium")
    fig.tight_layout()
    return fig
