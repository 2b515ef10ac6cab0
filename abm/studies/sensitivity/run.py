"""The sensitivity study as ``abm sensitivity`` runs it (:func:`run_sensitivity`): the design
swept into a results folder, the metrics checked, the indices written."""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from abm.core.atomic import save_figure, write_atomic, write_text_atomic
from abm.core.errors import UsageError
from abm.core.lock import writing
from abm.core.validation import check_bool, check_choice, check_int
from abm.studies.sensitivity.design import (
    FIGURE,
    INDICES,
    NULL,
    PROBLEM,
    SEEDS,
    Factor,
    SensitivityWarning,
    calibration_warning,
    null_streams,
    points,
    sample,
    typed_factors,
)
from abm.studies.sensitivity.indices import _point_means, analyze, describe, indices_figure, leader

if TYPE_CHECKING:
    from abm.studies.sweep import SweepSummary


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
    max_steps: int | None = None,
    **run_options: Any,
) -> SensitivityResult:
    """Sample, run (resumably, on any sweep engine), analyse; write ``indices.csv`` and a figure.

    Each design point runs ``replications`` times; with ``seeds="common"`` (the default)
    replication ``r`` uses the same seed at every point (common random numbers), and a
    point's output is the mean over those ``r`` seeds: the indices describe that mean
    (the module docstring says more). ``seeds="independent"`` gives every run its own
    seed. The :data:`NULL` factor is sampled in every analysis and changes only each
    point's random stream (:func:`null_streams`), never passed to the model; ``indices.csv``
    has its rows and ``above_noise`` against it. ``max_steps`` stops each run after that
    many steps (a plain ``mesa.Model`` runs batch_run's 1000 without it). Below
    :data:`CALIBRATED_SAMPLES` it warns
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
        max_steps=max_steps,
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
