"""A sensitivity study's design: its factors (:class:`Factor`, typed by the model), SALib's
problem and sample (Morris or Sobol', a null factor beside them) and the points they give."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from abm.core.errors import UsageError
from abm.core.validation import check_choice, check_int, check_number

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
