"""The names of a calibration's files, its priors (:class:`Prior`, :func:`make_priors`, the
ends checked before any particle) and the readings it compares."""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from abm.core.errors import UsageError, model_cause, refused
from abm.core.model import build_model
from abm.studies.explore import ExploreSpec, ReadingSpace
from abm.studies.sensitivity import Factor, parse_factor, points, typed_factors

DB = "abc.db"
CONFIG = "calibrate.json"
POSTERIOR = "posterior.csv"
SUMMARY = "summary.csv"
GENERATIONS = "generations.csv"
NOISE = "noise.json"
PREDICTIVE = "predictive.csv"
SIMULATIONS = "simulations"
DENSITY_FIGURE = "posterior.png"
PREDICTIVE_FIGURE = "predictive.png"
#: spawn key of the posterior predictive draws (generations use t + 1 >= 0)
_PPC_KEY = 2**31 - 1
#: spawn key of the pilot that estimates our own noise (synthetic targets use _PPC_KEY - 1)
_PILOT_KEY = _PPC_KEY - 2
#: a job (one accepted particle) gives up after this many simulations
MAX_TRIES = 10_000
#: a posterior median within this fraction of its range from an end "piles at the edge"
EDGE = 0.1
#: the last generation "still moved" when a median moved by more than this fraction of
#: its 90 % interval, or a reading's probability by more than this
MOVED = 0.1


# --------------------------------------------------------------------------- priors


@dataclass(frozen=True)
class Prior:
    """One calibrated parameter: uniform on [low, high], or log-uniform (``log``: uniform in
    log10) for a scale parameter. A dotted name sets a field of a dict parameter."""

    factor: Factor
    log: bool = False

    @property
    def name(self) -> str:
        return self.factor.name

    @property
    def bounds(self) -> tuple[float, float]:
        """The range pyabc samples (log10 of the parameter's for a log prior)."""
        lo, hi = self.factor.low, self.factor.high
        return (math.log10(lo), math.log10(hi)) if self.log else (lo, hi)

    def value(self, u: float) -> float | int:
        """The parameter value for pyabc's coordinate ``u``."""
        return self.factor.value(10.0**u if self.log else u)

    def coordinate(self, value: float) -> float:
        return math.log10(value) if self.log else float(value)

    def describe(self) -> str:
        f = self.factor
        kind = "log-uniform (uniform in log10)" if self.log else "uniform"
        return f"{kind} on [{f.low:g}, {f.high:g}]"


def make_priors(model_cls: type, params: Sequence[str], log: Sequence[str] = ()) -> list[Prior]:
    """Priors from ``name=low:high`` texts, checked against the model (names, ranges, both
    ends accepted by its constructor) before any simulation; ``log`` names log-uniform ones."""
    if not params:
        raise UsageError("give at least one --param name=low:high to calibrate")
    factors = typed_factors(model_cls, [parse_factor(p) for p in params])
    names = [f.name for f in factors]
    if len(set(names)) != len(names):
        raise UsageError(f"--param: each parameter may be given once; got {names}")
    for name in log:
        if list(log).count(name) > 1:
            raise UsageError(f"--log {name}: given {list(log).count(name)} times; give it once")
        if name not in names:
            raise UsageError(f"--log {name}: not one of the --param names {names}")
    priors = []
    for f in factors:
        if f.name in log and f.low <= 0:
            raise UsageError(
                f"--log {f.name}: a log-uniform prior needs low > 0; got {f.low:g}:{f.high:g}"
            )
        priors.append(Prior(f, f.name in log))
    return priors


def check_ends(
    spec: ExploreSpec, model_cls: type, priors: Sequence[Prior], readings: Sequence[dict]
) -> None:
    """Build (not run) the model at both ends of every range, so that a value the model
    refuses is one line before any simulation."""
    for prior in priors:
        for end in (prior.factor.low, prior.factor.high):
            values = [p.factor.value(end if p is prior else p.factor.low) for p in priors]
            for reading in readings:
                for point in _points(spec, reading, priors, values):
                    try:
                        build_model(model_cls, point, 0)
                    except Exception as exc:
                        if not refused(exc):
                            raise
                        raise UsageError(
                            f"--param {prior.name}={prior.factor.low:g}:{prior.factor.high:g}: "
                            f"the model refuses {prior.name}={end:g} ({model_cause(exc)})"
                        ) from None


# --------------------------------------------------------------------------- readings


def reading_space(spec: ExploreSpec, priors: Sequence[Prior]) -> Sequence[dict[str, Any]]:
    """The spec's readings without the choices a prior calibrates (``eta`` of zero-sum,
    ``reading.shielding`` of tracking): those are set by the prior instead."""
    calibrated = {p.name for p in priors} | {p.name.partition(".")[2] for p in priors}
    if not calibrated & set(spec.choices):
        return ReadingSpace(spec)  # (a space of millions is indexed, not listed)
    rest = {k: v for k, v in spec.choices.items() if k not in calibrated}
    sub = ExploreSpec(spec.scenario, rest, spec.to_params, spec.targets)
    return ReadingSpace(sub)


def reading_label(reading: Mapping[str, Any]) -> str:
    return ", ".join(f"{k}={v}" for k, v in reading.items()) or "the model's defaults"


def choose_readings(spec: ExploreSpec, space: list[dict], text: str | None) -> list[int]:
    """Indices into ``space`` from ``--readings``: None (the first reading), ``all`` or
    comma-separated indices (as ``abm explore``'s ``reading`` column numbers them)."""
    if text is None:
        return [0]
    if text.strip() == "all":
        return list(range(len(space)))
    out = []
    for part in text.split(","):
        try:
            i = int(part)
        except ValueError:
            i = -1
        if not 0 <= i < len(space):
            shown = "; ".join(f"{j} = {reading_label(r)}" for j, r in enumerate(space[:4]))
            raise UsageError(
                f"--readings: {part.strip()!r} is not a reading index; {spec.scenario} has "
                f"{len(space)} readings, 0-{len(space) - 1} ({shown}"
                f"{'; ...' if len(space) > 4 else ''}) or 'all'"
            )
        if i in out:
            raise UsageError(f"--readings: reading {i} given twice")
        out.append(i)
    return out


# --------------------------------------------------------------------------- one particle


def _to_params(spec: ExploreSpec, priors: Sequence[Prior], values: Sequence[float], reading):
    params = spec.to_params(dict(reading))
    return points([p.factor for p in priors], np.array([values], dtype=float), params)[0]


def _one_reading_spec(
    spec: ExploreSpec, reading: Mapping[str, Any], priors: Sequence[Prior], values: Sequence[float]
) -> ExploreSpec:
    """The spec of one reading at one parameter point (its points are the conditions)."""
    return ExploreSpec(
        scenario=spec.scenario,
        choices={k: [v] for k, v in reading.items()},
        to_params=functools.partial(_to_params, spec, tuple(priors), tuple(values)),
        targets=spec.targets,
        fixed=spec.fixed,
        max_steps=spec.max_steps,
        derive=spec.derive,
        combined=spec.combined,
    )


def _points(spec, reading, priors, values) -> list[dict[str, Any]]:
    return _one_reading_spec(spec, reading, priors, values).points()[0]


def _range(prior: Prior) -> tuple[float, float]:
    return prior.factor.low, prior.factor.high
