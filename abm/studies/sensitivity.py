"""Global sensitivity analysis of a scenario with SALib: Morris screening or Sobol indices
(Saltelli sampling) of every numeric end-of-run metric, the runs going through the sweep engine.

A factor is a numeric model parameter, or a field of a dict-valued parameter named with a
dot (``reading.robot_sigma`` sets ``params["reading"]["robot_sigma"]``). SALib draws the
sample points; each point becomes one design point of a sweep made of an explicit list of
points, replicated ``replications`` times with seeds spawned from one root seed, so a stopped
analysis resumes and any single run can be re-run alone.

Noise. By default the seeds are common random numbers (``seeds="common"``, the sweep's
``seed_per="replication"``): replication ``r`` runs every design point of one random stream
(below) with one seed, so the difference between two such points is the factors', not the
noise's. The output of a point is the mean of its ``r`` replications, so **the indices
describe the model averaged over those r seeds** (a function of the factors alone), not
one run and not the expectation over all seeds; more replications bring it closer to the
latter. ``seeds="independent"`` gives every run its own seed (noise then enters every
difference between points, and every index).

The null factor. Every analysis also samples a **null factor**, :data:`NULL` (``(null)``
in ``indices.csv``), on [0, 1] like the others (SALib's design), that changes the random
stream and nothing else: a point's stream is ``floor(null * STREAM_BINS)``, plus its
trajectory's index under Morris (:func:`null_streams`), and its runs' seeds are child
``(replication, stream)`` of ``SeedSequence(seed)`` (``abm.studies.sweep``'s ``streams``); the
model never sees it. Two points that differ in the null factor (or, Morris, lie on two
trajectories) are different random runs; two that share its stream share their seeds.
Exactly what is common under ``seeds="common"``: the runs of one replication at points of
one stream (Morris: the points of a trajectory before and after each step that moves a
real factor; Sobol: each row of A with its rows AB_i, i a real factor, and B's row with
AB_null's), which is every pair whose difference a real factor's index is made of. Its
index is what the estimator and the noise give a factor that does nothing but send the
runs down other random paths (a factor that changes nothing at all scores exactly 0 under
common seeds, and would be no reference).
Before the null factor the reference was a dummy that the seeds never saw, 0 +- 0 under
common seeds (folders written then are refused in one line: see
:func:`check_indices_folder`); the seeds of a sensitivity design therefore changed with it,
every other sweep's seeds are as they were.

Each index has SALib's bootstrap interval (:data:`RESAMPLES` resamples, level
:data:`CONF_LEVEL`: ``*_conf`` is the half-width, the normal quantile times the bootstrap
sd, so the interval is index +- conf); it covers the sampling of the factor space given the
seeds. ``above_noise`` is True where a factor's main index (mu* for Morris, ST for Sobol)
minus its conf exceeds the null factor's plus its conf. Measured
(``benchmarks/check_sensitivity.py``), a factor that only shifts the random stream is
above noise that way in at most 5 % of analyses (upper Clopper-Pearson bound) from
:data:`CALIBRATED_SAMPLES` on; below it every analysis warns in one line
(:func:`calibration_warning`). :func:`describe` turns a metric's rows into a sentence from
those intervals alone.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from abm.core.atomic import save_figure, write_atomic, write_text_atomic
from abm.core.errors import UsageError
from abm.core.lock import writing
from abm.core.validation import check_bool, check_choice, check_int, check_number

if TYPE_CHECKING:
    from abm.studies.sweep import SweepSummary

METHODS = ("morris", "sobol")
#: How the replications' seeds are spawned: common to every point, or one per run.
SEEDS = ("common", "independent")
#: The row of the null factor in ``indices.csv``: sampled like a factor, it changes each
#: point's random stream and nothing else (the model never sees it).
NULL = "(null)"
#: The old name of the reference row (kept for callers: it now names the null factor).
DUMMY = NULL
#: A point's random stream is ``floor(null * STREAM_BINS)``: distinct null values (Morris's
#: grid levels, Sobol's sample values) give distinct streams.
STREAM_BINS = 2**32
#: The samples (Morris trajectories, Sobol base samples) from which a factor that only
#: shifts the random stream is above noise in at most 5 % of analyses (the upper
#: Clopper-Pearson 95 % bound, measured by benchmarks/check_sensitivity.py; see there):
#: Morris 0/80 from 10 trajectories (2/80, bound 9 %, at 4), Sobol 0/80 from 8 base
#: samples (the smallest measured); the report's tracking design 1/167 at 10.
CALIBRATED_SAMPLES = {"morris": 10, "sobol": 8}
#: Bootstrap resamples and confidence level of every interval (SALib's ``*_conf``).
RESAMPLES = 1000
CONF_LEVEL = 0.95
#: Index columns of ``indices.csv`` after ``parameter`` and ``metric``, per method (then
#: ``above_noise`` when the analysis has the null factor).
INDEX_COLUMNS = {
    "morris": ("mu_star", "mu_star_conf", "sigma", "mu"),
    "sobol": ("S1", "S1_conf", "ST", "ST_conf"),
}
INDICES = "indices.csv"
FIGURE = "indices.png"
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
            raise UsageError(f"factor name must be 'param' or 'param.field'; got {self.name!r}")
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
        raise UsageError(f"--param must look like name=low:high; got {text!r}")
    try:
        lo, hi = float(low), float(high)
    except ValueError:
        raise UsageError(
            f"--param {name.strip()}: low and high must be numbers; got {span!r}"
        ) from None
    return Factor(name.strip(), lo, hi)


def typed_factors(model_cls: type, factors: Sequence[Factor]) -> list[Factor]:
    """The factors, each integer where the model's default for it is an integer (a size
    such as n_robots is sampled on whole numbers), after checking the model takes them."""
    from dataclasses import replace

    from abm.core.scenarios import check_parameters, model_parameters

    check_parameters(model_cls, {f.name.partition(".")[0]: None for f in factors})
    defaults = model_parameters(model_cls)
    out = []
    for f in factors:
        d = defaults.get(f.name)
        integer = isinstance(d, int) and not isinstance(d, bool)
        out.append(replace(f, integer=integer) if integer != f.integer else f)
    return out


def problem(factors: Sequence[Factor], *, dummy: bool = False) -> dict[str, Any]:
    """The SALib problem dict of ``factors`` (and, last with ``dummy``, the :data:`NULL`
    factor on [0, 1])."""
    names = [f.name for f in factors]
    if len(set(names)) != len(names):
        raise UsageError(f"each factor may be given once; got {names}")
    if len(factors) < 2:
        raise UsageError("a sensitivity analysis needs at least two factors")
    bounds = [[f.low, f.high] for f in factors]
    if dummy:
        names, bounds = [*names, NULL], [*bounds, [0.0, 1.0]]
    return {"num_vars": len(names), "names": names, "bounds": bounds}


def sample(
    method: str,
    factors: Sequence[Factor],
    samples: int,
    *,
    seed: int,
    levels: int = 4,
    dummy: bool = False,
) -> np.ndarray:
    """SALib's sample matrix, one row per design point (``dummy``: the null factor's column
    last).

    Morris: ``samples`` trajectories of ``k + 1`` points on a ``levels`` grid, ``k`` the
    number of factors (the null factor included). Sobol: Saltelli's scheme without second-order
    terms, ``samples * (k + 2)`` points (``samples`` should be a power of two).
    """
    check_choice("method", method, METHODS)
    samples = check_int("samples", samples, low=2, high=1_000_000)
    prob = problem(factors, dummy=dummy)
    if method == "morris":
        from SALib.sample import morris

        levels = check_int("levels", levels, low=2, high=100)
        return morris.sample(prob, samples, num_levels=levels, seed=seed)
    from SALib.sample import sobol

    if samples & (samples - 1):
        raise UsageError(f"samples must be a power of two for Sobol (Saltelli); got {samples}")
    return sobol.sample(prob, samples, calc_second_order=False, seed=seed)


def null_streams(null: np.ndarray, trajectory: int | None = None) -> list[int]:
    """The random stream of each point from its null factor's value in [0, 1]:
    ``floor(null * STREAM_BINS)``, so equal values share a stream and distinct ones do not.

    ``trajectory`` (Morris: the points per trajectory, ``k + 1``) adds the trajectory's
    index, ``t * (STREAM_BINS + 1)``: Morris's null takes only ``levels`` values, and
    streams shared across trajectories would make its elementary effects the same few
    differences over and over (measured: a stream-shifting factor then came out above
    noise in 15-20 % of analyses at any size). Sobol's values are distinct already.
    """
    v = np.asarray(null, dtype=float)
    if v.ndim != 1 or not np.all((v >= 0) & (v <= 1)):
        raise ValueError("the null factor's values must be a 1-D array in [0, 1]")
    bins = [int(b) for b in np.floor(v * STREAM_BINS).astype(np.int64)]
    if trajectory is None:
        return bins
    return [(i // trajectory) * (STREAM_BINS + 1) + b for i, b in enumerate(bins)]


def calibration_warning(method: str, samples: int) -> str | None:
    """One line when ``samples`` is below :data:`CALIBRATED_SAMPLES` for ``method``, else None."""
    need = CALIBRATED_SAMPLES[check_choice("method", method, METHODS)]
    if samples >= need:
        return None
    what = "trajectories" if method == "morris" else "base samples"
    return (
        f"{samples} {what} is below the {need} at which above_noise is calibrated (a factor "
        "that only shifts the random stream is above noise in at most 5 % of analyses): "
        "treat above_noise and any factor named as indicative"
    )


class SensitivityWarning(UserWarning):
    """An analysis ran below its calibrated size (:func:`calibration_warning`)."""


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
                    raise UsageError(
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
    dummy: bool = False,
) -> tuple[pd.DataFrame, list[str]]:
    """Indices of every column of ``outputs`` (one row per sample row of ``x``).

    Returns the tidy table (``parameter``, ``metric``, the method's columns, with
    ``dummy`` the :data:`NULL` factor's rows and ``above_noise``) and notes on the metrics left
    out (constant, or undefined at some point) or analysed in part: under Morris a metric
    undefined at some points is analysed on the trajectories where it is defined
    throughout (its elementary effects need both ends), if at least two remain. Intervals:
    :data:`RESAMPLES` bootstrap resamples at level :data:`CONF_LEVEL`.
    """
    check_choice("method", method, METHODS)
    prob = problem(factors, dummy=dummy)
    x = np.asarray(x, dtype=float)
    rows, skipped = [], []
    for metric in outputs.columns:
        y = outputs[metric].to_numpy(dtype=float)
        xm = x
        if not np.all(np.isfinite(y)):
            bad = int((~np.isfinite(y)).sum())
            if bad == len(y):
                skipped.append(f"{metric} (undefined at every point: not analysed)")
                continue
            if method != "morris":
                skipped.append(f"{metric} (undefined at {bad} points)")
                continue
            size = prob["num_vars"] + 1  # one Morris trajectory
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

            res = morris.analyze(
                prob, xm, y, num_levels=levels, seed=seed,
                num_resamples=RESAMPLES, conf_level=CONF_LEVEL,
            )  # fmt: skip
        else:
            from SALib.analyze import sobol

            res = sobol.analyze(
                prob, y, calc_second_order=False, seed=seed,
                num_resamples=RESAMPLES, conf_level=CONF_LEVEL,
            )  # fmt: skip
        for i, name in enumerate(prob["names"]):
            rows.append(
                {
                    "parameter": name,
                    "metric": metric,
                    **{c: float(res[c][i]) for c in INDEX_COLUMNS[method]},
                }
            )
    cols = ["parameter", "metric", *INDEX_COLUMNS[method]]
    table = pd.DataFrame(rows, columns=cols)
    return (mark_above_noise(table) if dummy else table), skipped


def main_index(indices: pd.DataFrame) -> tuple[str, str]:
    """The main index of a table and its interval's column: mu* (Morris) or ST (Sobol)."""
    return ("mu_star", "mu_star_conf") if "mu_star" in indices else ("ST", "ST_conf")


def mark_above_noise(indices: pd.DataFrame) -> pd.DataFrame:
    """``indices`` with ``above_noise``: per metric, True where a factor's main index minus
    its conf exceeds the :data:`NULL` factor's plus its conf (False for the null itself)."""
    key, conf = main_index(indices)
    out = indices.copy()
    null = out[out.parameter == NULL]
    if null.metric.duplicated().any():
        raise ValueError(f"one {NULL} row per metric; got {len(null)}")
    null = null.set_index("metric")
    ceiling = out.metric.map(null[key] + null[conf])
    if out.metric.map(lambda m: m not in null.index).any():
        missing = sorted(set(out.metric[~out.metric.isin(null.index)]))
        raise ValueError(f"no {NULL} row for metric(s) {missing}")
    out["above_noise"] = (out[key] - out[conf] > ceiling) & (out.parameter != NULL)
    return out


def leader(indices: pd.DataFrame, metric: str) -> str | None:
    """The factor of ``metric`` whose interval's lower bound clears every other factor's
    upper bound and the :data:`NULL` factor's, or None: at most one can (its index is then
    the largest too), and none where an interval is undefined."""
    key, conf = main_index(indices)
    d = indices[indices.metric == metric]
    lower, upper = d[key] - d[conf], d[key] + d[conf]
    for i in d.index[d.parameter != NULL]:
        others = upper.drop(i)
        if len(others) and bool((lower[i] > others).all()):
            return str(d.parameter[i])
    return None


def describe(indices: pd.DataFrame, metric: str) -> str:
    """One sentence on ``metric`` from its rows' intervals (index +- conf) alone, each
    number to 3 significant digits (as the report's table prints them).

    A factor "stands out" only when its lower bound clears every other factor's upper
    bound and the null factor's (:func:`leader`); otherwise "no factor stands out", with
    every interval. Then which factors are above noise (lower bound above the null's upper
    bound, ``above_noise``) and which are not, with the null factor's interval.
    """
    key, conf = main_index(indices)
    label = "mu*" if key == "mu_star" else "ST"
    d = indices[indices.metric == metric]
    if d.empty:
        return f"{metric}: not analysed."
    d = mark_above_noise(d)  # (recomputed: the sentence rests on the intervals alone)
    null = d[d.parameter == NULL].iloc[0]
    d = d[d.parameter != NULL].sort_values(key, ascending=False)

    def show(r: Any) -> str:
        return f"{r.parameter} ({label} {r[key]:.3g} +- {r[conf]:.3g})"

    noise = f"the null factor's {label} {null[key]:.3g} +- {null[conf]:.3g}"
    above, below = list(d.parameter[d.above_noise]), list(d.parameter[~d.above_noise])
    if not above:
        rest = f"none is above noise ({noise})"
    elif not below:
        rest = f"every factor is above noise ({noise})"
    else:
        rest = f"above noise: {', '.join(above)}; not above noise ({noise}): {', '.join(below)}"
    top = leader(indices, metric)
    if top is None:
        shown = ", ".join(show(r) for _, r in d.iterrows())
        return f"{metric}: no factor stands out: {shown}; {rest}."
    first = d[d.parameter == top].iloc[0]
    others = ", ".join(show(r) for _, r in d[d.parameter != top].iterrows())
    then = f", then {others}" if others else ""
    return (
        f"{metric}: {show(first)} stands out (its interval clears every other factor's and "
        f"the null factor's){then}; {rest}."
    )


def _and(items: Sequence[str]) -> str:
    return items[0] if len(items) == 1 else f"{', '.join(items[:-1])} and {items[-1]}"


@dataclass
class SensitivityResult:
    """What :func:`run_sensitivity` wrote: the indices, and where; ``summary`` is the
    sweep's (this call's runs and the failures stored in the folder)."""

    out: Path
    method: str
    indices: pd.DataFrame
    skipped: list[str]
    n_points: int
    n_runs: int
    summary: SweepSummary
    samples: int = 0

    @property
    def failed(self) -> int:
        """Failed runs in the folder: this call's and those stored by earlier calls."""
        return self.summary.failed + self.summary.stored_failed

    @property
    def figure(self) -> Path:
        return self.out / FIGURE

    @property
    def warning(self) -> str | None:
        """One line when the analysis ran below :data:`CALIBRATED_SAMPLES`, else None."""
        return calibration_warning(self.method, self.samples)

    def dominant(self, metric: str) -> str | None:
        """The factor whose interval clears every other factor's and the null factor's for
        ``metric`` (:func:`leader`), or None if no factor does."""
        return leader(self.indices, metric)

    def describe(self, metric: str) -> str:
        """One sentence on ``metric`` from the intervals (:func:`describe`)."""
        return describe(self.indices, metric)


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
    retry_failed: bool = False,
    overwrite: bool = False,
    metrics_option: str = "metrics",
    seeds: str = "common",
    figure: bool = True,
    **run_options: Any,
) -> SensitivityResult:
    """Sample, run (resumably, on any sweep engine), analyse; write ``indices.csv`` and a figure.

    Each design point runs ``replications`` times; with ``seeds="common"`` (the default)
    replication ``r`` uses the same seed at every point (common random numbers), and a
    point's output is the mean over those ``r`` seeds: the indices describe that mean
    (the module docstring says more). ``seeds="independent"`` gives every run its own
    seed. The :data:`NULL` factor is sampled in every analysis and changes only each
    point's random stream (:func:`null_streams`), never passed to the model; ``indices.csv``
    has its rows and ``above_noise`` against it. Below :data:`CALIBRATED_SAMPLES` it warns
    (a :class:`SensitivityWarning`, and ``result.warning``).

    ``run_options`` go to :func:`abm.studies.sweep.run_sweep` (engine, workers, address, progress).
    ``metrics`` limits the outputs (default: every numeric metric the runs return); the
    names are checked before any run (:func:`check_metrics`; its messages name the
    argument ``metrics_option``, ``--metric`` on the command line). ``collect_steps`` stores
    each run's DataCollector rows, and ``derive`` (the runs folder -> the results table
    with more columns, e.g. cohesion read at one step) makes outputs of them.
    ``figure=False`` draws no ``indices.png`` (a check that runs many analyses).

    Failed runs are stored and reported (``result.failed``, ``result.summary``) by every
    later call until ``retry_failed=True`` runs them again. ``out/indices.*`` are
    recomputed when ``out/problem.json`` records this same analysis (its runs are then
    this design's: the sweep checks ``out/runs``); indices of another analysis are only
    replaced with ``overwrite=True``. Every file is written whole or not at all.
    """
    from abm.studies.sweep import Sweep, read_results, run_sweep
    from abm.studies.sweep.runner import _check_values

    seed = check_int("seed", seed, low=0)
    seeds = check_choice("seeds", seeds, SEEDS)
    replications = check_int("replications", replications, low=1, high=10_000)
    retry_failed = check_bool("retry_failed", retry_failed)
    overwrite = check_bool("overwrite", overwrite)
    out = Path(out)
    x = sample(method, factors, samples, seed=seed, levels=levels, dummy=True)
    factors = typed_factors(_model_class(model), factors)
    # fixed values go into every point, so that a factor's field of a dict-valued
    # parameter lands on top of the fixed dict instead of replacing it; the null factor's
    # column (last) is not passed to the model: it picks each point's random stream
    design = Sweep(
        model,
        {},
        points=points(factors, x[:, : len(factors)], fixed),
        replications=replications,
        seed=seed,
        collect_steps=collect_steps,
        seed_per="replication" if seeds == "common" else "run",
        streams=null_streams(x[:, -1], len(factors) + 2 if method == "morris" else None),
    )
    metrics = check_metrics(
        design.model_cls, metrics, design.point(0), derived=derive is not None,
        option=metrics_option,
    )  # fmt: skip
    analysis = {
        "method": method,
        "factors": [f.__dict__ for f in factors],
        "samples": samples,
        "levels": levels,
        "replications": replications,
        "seed": seed,
        "metrics": metrics,
        "seeds": seeds,
        "null": NULL,
    }
    check_indices_folder(out, analysis, overwrite=overwrite)
    if run_options.pop("check_values", True):  # every value is built before the folder is made
        _check_values(design)
    run_options["check_values"] = False
    warning = calibration_warning(method, samples)
    if warning is not None:
        import warnings

        warnings.warn(warning, SensitivityWarning, stacklevel=2)
    with writing(out, "sensitivity analysis"):  # one writer at a time
        summary = run_sweep(design, out / "runs", retry_failed=retry_failed, **run_options)
        runs = read_results(out / "runs") if derive is None else derive(out / "runs")
        ok = runs[runs.status == "ok"].copy()
        ok["point"] = ok.run_id % design.n_points
        outputs = _point_means(ok, design.n_points, metrics, exclude=_bookkeeping(design))
        indices, skipped = analyze(
            method, factors, x, outputs, seed=seed, levels=levels, dummy=True
        )
        write_atomic(out / INDICES, lambda tmp: indices.to_csv(tmp, index=False))
        if check_bool("figure", figure):
            import matplotlib.pyplot as plt

            fig = indices_figure(indices, method)
            try:
                save_figure(fig, out / FIGURE, dpi=110)
            finally:
                plt.close(fig)
        # last: a problem.json that matches means indices.csv and indices.png are this analysis'
        text = json.dumps({**analysis, "skipped": skipped}, indent=2) + "\n"
        write_text_atomic(out / PROBLEM, text)
    return SensitivityResult(
        out, method, indices, skipped, design.n_points, design.n_runs, summary, samples
    )


def check_indices_folder(out: Path, analysis: Mapping[str, Any], *, overwrite: bool) -> None:
    """Refuse to replace ``out``'s indices of another analysis (unless ``overwrite``).

    The indices of this same analysis (``problem.json`` records it) are recomputed from
    ``out/runs``, which the sweep checks holds this design. A folder written with the old
    dummy factor (before the null factor changed the design's seeds) is refused in one line.
    """
    found = [name for name in (INDICES, FIGURE, PROBLEM) if (out / name).exists()]
    if not found or overwrite:
        return
    try:
        stored = json.loads((out / PROBLEM).read_text())
    except (OSError, ValueError):
        stored = None
    if isinstance(stored, dict):
        stored.pop("skipped", None)
        stored.setdefault("metrics", None)  # written before metrics were recorded
        stored.setdefault("seeds", "independent")  # before common seeds
        stored.setdefault("null", None)  # before the null factor
    if stored == json.loads(json.dumps(dict(analysis))):
        return
    if isinstance(stored, dict) and stored.get("null") is None:
        why = (
            "an analysis written before the null factor (its reference was a dummy the "
            "seeds never saw; the null factor's design has other seeds)"
        )
    elif not isinstance(stored, dict):
        why = f"{PROBLEM} is missing or unreadable"
    else:
        keys = sorted(k for k in {*stored, *analysis} if stored.get(k) != analysis.get(k))
        why = "another analysis: " + ", ".join(
            f"{k} {stored.get(k)!r} there, {analysis.get(k)!r} now" for k in keys
        )
    raise UsageError(
        f"out {str(out)!r} holds {found[0]} of {why}; give --overwrite (overwrite=True) to "
        "replace it, or another folder"
    )


def check_metrics(
    model_cls: type,
    metrics: Sequence[str] | None,
    point: Mapping[str, Any],
    *,
    derived: bool = False,
    option: str = "metrics",
) -> list[str] | None:
    """The metric names to analyse, checked before any run (``None``: every numeric one).

    A name must not be a column the sweep keeps for every run (:data:`BOOKKEEPING`) or a
    model parameter. The model's metrics are known from a probe: the model built at the
    first design ``point`` and run for one step (its ``metrics()`` keys, named as the
    sweep stores them); a name that is not among them, or whose value is not a number, is
    refused. If the probe itself fails, or ``derived`` columns are added after the runs,
    unknown names are refused after the runs instead.
    """
    if metrics is None:
        return None
    if isinstance(metrics, str) or not all(isinstance(m, str) for m in metrics):
        raise UsageError(f"{option} must be a list of metric names; got {metrics!r}")
    from abm.core.scenarios import model_parameters

    params = model_parameters(model_cls)
    probe = _probe_metrics(model_cls, point)
    names = list(dict.fromkeys(metrics))
    for name in names:
        if name in (*BOOKKEEPING, "point"):
            raise UsageError(
                f"{option} {name!r} is a column the sweep keeps for every run "
                f"({', '.join(BOOKKEEPING)}), not a metric"
            )
        if name in params:
            stored = (
                f"; its metric {name!r} is stored as 'metric_{name}'"
                if (probe is not None and f"metric_{name}" in probe)
                else ""
            )
            raise UsageError(
                f"{option} {name!r} is a parameter of {model_cls.__name__}, not a metric{stored}"
            )
        if probe is None or (derived and name not in probe):
            continue
        numeric = [k for k, v in probe.items() if _is_number(v)]
        if name not in probe:
            raise UsageError(
                f"{option} {name!r} is not a metric of {model_cls.__name__}; its numeric "
                f"metrics: {', '.join(numeric)}"
            )
        if not _is_number(probe[name]):
            raise UsageError(
                f"{option} {name!r} is not numeric ({model_cls.__name__} gives "
                f"{type(probe[name]).__name__} values); its numeric metrics: {', '.join(numeric)}"
            )
    return names


def _probe_metrics(model_cls: type, point: Mapping[str, Any]) -> dict[str, Any] | None:
    """The metrics (named as the sweep stores them) of one step of ``point``; None if that fails."""
    from abm.studies.sweep import Run, execute

    row, _ = execute(model_cls, Run(0, 0, 0, dict(point)), max_steps=1)
    if row["status"] != "ok":
        return None
    skip = {*BOOKKEEPING, *point}
    return {k: v for k, v in row.items() if k not in skip}


def _is_number(value: Any) -> bool:
    import numbers

    return isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_)


def _model_class(model: type | str) -> type:
    from abm.core.scenarios import resolve_model

    return resolve_model(model)


#: The bookkeeping columns of a sweep's results table (abm.studies.sweep's execute): not metrics.
BOOKKEEPING = ("run_id", "replication", "seed", "status", "error", "wall_time", "model_steps")


def _bookkeeping(design: Any) -> set[str]:
    """Columns of a results table that are not metrics: ids, status, the parameters."""
    from abm.core.scenarios import model_parameters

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
        if unknown and len(ok):  # (checked before the runs unless the model's probe failed)
            raise UsageError(f"metrics {unknown} are not among the run's metrics {numeric}")
        numeric = list(metrics)
        ok = ok.reindex(columns=[*ok.columns, *unknown])  # no run ok: undefined (NaN)
    means = ok.groupby("point")[numeric].mean()
    return means.reindex(range(n_points))  # a point with no ok run is undefined (NaN)


def indices_figure(indices: pd.DataFrame, method: str, metrics: Sequence[str] | None = None):
    """One horizontal bar panel per metric: mu* (Morris) or S1 and ST (Sobol), with intervals;
    a dotted line at the null factor's upper bound (mu* or ST) where the table has it."""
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
        key, conf = main_index(indices)
        noise = d[d.parameter == NULL]
        if len(noise):  # the null factor's upper bound: what noise and the estimator give
            ax.axvline(float(noise[key].iloc[0] + noise[conf].iloc[0]), color="grey", ls=":")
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
