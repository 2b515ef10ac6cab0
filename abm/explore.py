"""Which reading of a paper reproduces which of its numbers: a full factorial over a
scenario's documented reading choices, each reading tested against the published numbers.

A scenario describes its reading space in an :class:`ExploreSpec` (advertised in the
``abm.explore`` entry-point group, so the framework imports no scenario): the choices and
their options, how a choice becomes model parameters, the conditions the paper's numbers
were measured under (N = 10 / 20 / 50 robots, a shot model, ...) and the numbers themselves
as :class:`Target` s, each with the standard error of the paper's own value. Targets are
data too: :func:`read_targets` reads any table as a CSV (``table,name,value,se`` or
``sd`` and ``n`` instead of ``se``), :func:`write_targets` writes a spec's own.

Both sides are noisy, so both variances count. Per number the implausibility is
``|mean_ours - paper| / sqrt(se_paper^2 + se_ours^2)``, ``se_ours`` the reading's own sd at
the target's condition, moderated over the readings (:func:`moderated_se`: a few runs' variance
pooled with the readings' fitted prior, Smyth 2004, so an sd of ~0 from 3 runs is not taken
at its word; readings of very different scales keep their own), / sqrt(its runs) (0 with one
run: then only the paper's error counts). A target declared as the paper's runs
(``Target.paper_runs``: the paper's number is that many runs of a model like ours) takes
each reading's own noise instead of its se (:func:`paper_noise`: under "reading j made the
paper" both sides' variances are j's, ``s_j^2 (1 / n + 1 / paper_runs)``, plus the paper's
rounding). Per table the numbers measured on the same runs
(one condition) are correlated; their correlation is the pooled within-reading correlation
of our runs at that condition, shrunk toward the identity (Ledoit-Wolf), taken for both
sides. Numbers that sum to a constant on every run (traits, frequencies) are declared in
the spec's ``dependent``, never inferred from a few runs: the last of each group is left
out of the statistic (and named, :func:`dependent_dropped`), every other published number
is kept. A block's statistic is ``d' V^-1 d``, ``V`` the sum of both sides' covariances,
referred to ``F(k, nu)`` with the degrees of freedom of our estimated variances
(:func:`block_test`); its p-value is carried as the chi-square with ``k`` dof of the same
p, so blocks and tables add: a table's ``chi2`` and ``dof`` sum over its conditions, ``p =
P(chi2_dof >= chi2)`` (scipy.stats) and the verdict is "consistent" when ``p >= alpha``
(0.05), else "rejected". The combined statistic sums chi2 and dof over the spec's
``combined`` tables; readings are ranked by ``score = chi2 / dof`` (the reduced chi-square:
about 1 for a reading that could have produced the numbers), equivalent to ranking by the
combined p as every reading has the same dof. p-values are per reading, not corrected for
the number of readings compared. P(rank 1) (:func:`rank_probability`) resamples our runs
and the paper's numbers (by their se), so readings the paper cannot separate share it: it
says how stable the ranking is. P(truth) (``p_truth``, :func:`truth_probability`) is the
posterior probability that a reading made the paper's numbers, a uniform prior over the
readings compared and, per block, the multivariate-t predictive density whose ``d' V^-1 d
/ k`` is the test's F (:func:`block_log_density`); racing stops on it.
"""

from __future__ import annotations

import inspect
import itertools
import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from importlib.metadata import entry_points
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from abm.atomic import write_atomic
from abm.errors import UsageError
from abm.lock import writing
from abm.validation import check_bool, check_int, check_number

if TYPE_CHECKING:
    from abm.sweep import SweepSummary

GROUP = "abm.explore"
EXPLORE = "explore.csv"


@dataclass(frozen=True)
class Target:
    """One published number: ``metric`` averaged over runs at ``condition`` should be
    ``paper``, whose standard error is ``se`` (e.g. the paper's sd / sqrt(its runs)).

    ``paper_runs`` declares the number as the mean of that many runs of the model like
    ours (the paper's n per run, as the spec's fixed parameters give it): under reading
    ``j`` its noise is then reading ``j``'s own, its variance ``s_j^2 / paper_runs`` from
    our runs of ``j`` (moderated, :func:`moderated_se`) plus ``resolution^2``, the paper's
    rounding or reporting error; ``se`` is used only where ``j`` has fewer than 2 runs
    (and by what needs one number: P(rank 1)'s draws of the paper, calibrate, the check's
    ``--se targets``). ``None``: ``se`` is the paper's error, whatever the reading.
    ``se_dof``: the degrees of freedom ``se`` was estimated with (an sd over ``n`` runs:
    ``n - 1``), counted in the test's F reference as ours are; ``None``: known.
    ``averages``: how many runs the paper's number is the mean of (its se their sd /
    sqrt(averages), e.g. Table 7's 10 missions); the test does not read it (``se`` says
    it), ``abm check`` makes its synthetic paper the mean of as many runs of the truth
    (``paper_runs``, when declared, is that number)."""

    table: str
    label: str
    metric: str
    paper: float
    se: float
    condition: Mapping[str, Any] = field(default_factory=dict)
    paper_runs: int | None = None
    resolution: float = 0.0
    se_dof: float | None = None
    averages: int = 1

    def __post_init__(self) -> None:
        check_int(f"target {self.label}: averages", self.averages, low=1, high=10**6)
        if not (self.se > 0 and math.isfinite(self.se)):
            raise UsageError(f"target {self.label}: se must be a positive number; got {self.se}")
        if self.paper_runs is not None:
            check_int(f"target {self.label}: paper_runs", self.paper_runs, low=1, high=10**6)
            check_number(
                f"target {self.label}: resolution", self.resolution, low=0, low_inclusive=False
            )  # a reading whose runs agree exactly would leave the paper's number no noise
        else:
            check_number(f"target {self.label}: resolution", self.resolution, low=0)
        if self.se_dof is not None:
            check_number(f"target {self.label}: se_dof", self.se_dof, low=0, low_inclusive=False)


@dataclass(frozen=True)
class ExploreSpec:
    """A scenario's reading space and the paper's numbers to score it against."""

    #: the model the readings run: a registered name, ``package.module:Class`` or the
    #: class (``""`` in a class's own ``explore_spec``: that class)
    scenario: str | type
    #: choice name -> its options (the factorial is over these)
    choices: Mapping[str, Sequence[Any]]
    #: a reading (choice name -> option) -> model parameters
    to_params: Callable[[dict[str, Any]], dict[str, Any]]
    targets: Sequence[Target]
    #: parameters fixed for every run (e.g. a smaller collection period)
    fixed: Mapping[str, Any] = field(default_factory=dict)
    replications: int = 10
    #: ``max_steps`` handed to each run (None: the model's own cap)
    max_steps: int | None = None
    #: a reading -> False to leave it out (e.g. options that only matter together)
    keep: Callable[[dict[str, Any]], bool] | None = None
    #: the results table -> the same with derived metric columns the targets name
    derive: Callable[[pd.DataFrame], pd.DataFrame] | None = None
    #: the tables whose chi-squares the combined statistic sums (None: every table); a
    #: table read another way (Table 6 as one run) is scored but left out of the ranking
    combined: Sequence[str] | None = None
    notes: str = ""
    #: the readings themselves, in factorial order, when the spec is a design over its
    #: choices (:func:`screened`) rather than their whole factorial
    subset: Sequence[Mapping[str, Any]] | None = None
    #: groups of target labels whose numbers sum to a constant on every run (a mission's
    #: traits, a table's frequencies): declared, never inferred from a few runs; the test
    #: leaves out the last label of each group (:func:`dependent_dropped` names them)
    dependent: Sequence[Sequence[str]] = ()

    def __post_init__(self) -> None:
        labels = {t.label: t for t in self.targets}
        for group in self.dependent:
            if isinstance(group, str) or len(group) < 2:
                raise UsageError(
                    f"dependent: each group names at least 2 target labels; got {group!r}"
                )
            unknown = [g for g in group if g not in labels]
            if unknown:
                raise UsageError(
                    f"dependent: {unknown[0]!r} is not a target label (one of "
                    f"{', '.join(list(labels)[:6])}, ...)"
                )
            where = {(labels[g].table, repr(sorted(labels[g].condition.items()))) for g in group}
            if len(where) > 1:
                raise UsageError(
                    f"dependent: the group {tuple(group)!r} spans several tables or conditions; "
                    "a group's numbers are measured on the same runs of one table"
                )

    def factorial_size(self) -> int:
        """Readings in the choices' full factorial (before ``keep`` and ``subset``)."""
        return math.prod(len(opts) for opts in self.choices.values())

    def size(self) -> int:
        """The number of readings :meth:`readings` gives, without listing a large space
        (its factorial, when nothing is left out)."""
        if self.subset is not None:
            return len(self.subset)
        if self.keep is None:
            return self.factorial_size()
        return len(self.readings())

    def reading(self, index: int) -> dict[str, Any]:
        """The factorial's reading number ``index`` (last choice varying fastest, as
        :meth:`readings` orders them; ``keep`` and ``subset`` not applied)."""
        index = check_int("reading index", index, low=0, high=self.factorial_size() - 1)
        out: dict[str, Any] = {}
        for name, opts in reversed(list(self.choices.items())):
            index, k = divmod(index, len(opts))
            out[name] = opts[k]
        return dict(reversed(list(out.items())))

    def readings(self) -> list[dict[str, Any]]:
        """Every kept combination of the choices, last choice varying fastest (the subset's
        readings for a screened spec). A factorial above :data:`MAX_LISTED` readings is
        refused: screen it (:func:`screened`, ``abm explore --screen N``)."""
        if self.subset is not None:
            return [dict(r) for r in self.subset]
        size = self.factorial_size()
        if size > MAX_LISTED:
            raise UsageError(
                f"{_name(self.scenario)}: {size} readings are too many to run or list whole "
                f"(at most {MAX_LISTED}); screen them (abm explore --screen N, or "
                "abm.explore.screened(spec, N))"
            )
        names = list(self.choices)
        out = [
            dict(zip(names, combo, strict=True))
            for combo in itertools.product(*self.choices.values())
        ]
        return [r for r in out if self.keep is None or self.keep(r)]

    def conditions(self) -> list[dict[str, Any]]:
        """The distinct conditions of the targets, in first-seen order."""
        seen: dict[str, dict[str, Any]] = {}
        for t in self.targets:
            seen.setdefault(repr(sorted(t.condition.items())), dict(t.condition))
        return list(seen.values())

    def points(self) -> tuple[list[dict[str, Any]], list[tuple[int, int]]]:
        """The sweep's design points and, for each, (reading index, condition index)."""
        pts, index = [], []
        for r, reading in enumerate(self.readings()):
            params = self.to_params(dict(reading))
            for c, cond in enumerate(self.conditions()):
                pts.append({**self.fixed, **params, **cond})
                index.append((r, c))
        return pts, index


#: balanced draws :func:`screened` makes at most to fill its subset
SCREEN_DRAWS = 50
#: the largest factorial :meth:`ExploreSpec.readings` lists (a larger one is screened)
MAX_LISTED = 200_000


def screened(spec: ExploreSpec, n: int, seed: int = 0) -> ExploreSpec:
    """The same spec over a screening subset of at most ``n`` of its readings.

    The subset is a random Latin-hypercube design over the categorical choices: for each
    choice a column of ``n`` entries in which every option appears equally often (to
    within one), the columns independently permuted by ``SeedSequence(seed,
    spawn_key=(0x5C4EE7,))``; each row is a reading. The spec's first reading (every choice
    at its first option: by convention the scenario's preset) is always in; repeated rows
    and rows the spec's ``keep`` leaves out are replaced from further balanced draws (at
    most :data:`SCREEN_DRAWS`), so it holds ``n`` readings (fewer only if those run out). Every
    option of every choice is run about ``n / options`` times (main effects balanced, as
    in a fractional factorial, without its aliasing pattern); ``n`` at least the
    factorial's size gives the spec back whole. The factorial is never listed (a space of
    millions is screened in the time of its ``n`` rows): the result holds its readings as
    ``subset``, in factorial order.
    """
    n = check_int("screen", n, low=1, high=10**6)
    if spec.subset is not None:
        raise UsageError("screened: the spec is already a screened subset")
    names = list(spec.choices)
    opts_of = [list(spec.choices[c]) for c in names]
    size = spec.factorial_size() if spec.keep is None else len(spec.readings())
    if n >= size:
        return spec

    def kept(idx: tuple[int, ...]) -> bool:
        reading = {c: opts_of[k][i] for k, (c, i) in enumerate(zip(names, idx, strict=True))}
        return spec.keep is None or bool(spec.keep(reading))

    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(0x5C4EE7,)))
    first = (0,) * len(names)  # the first reading (the spec's own preset) always
    if not kept(first):
        first = next(tuple(spec.choices[c].index(r[c]) for c in names) for r in spec.readings())
    chosen = {first}
    for _ in range(SCREEN_DRAWS):  # further balanced draws replace repeats
        cols = [rng.permutation(np.resize(np.arange(len(opts)), n)) for opts in opts_of]
        for i in range(n):
            idx = tuple(int(col[i]) for col in cols)
            if len(chosen) < n and idx not in chosen and kept(idx):
                chosen.add(idx)
        if len(chosen) >= n:
            break
    rows = [
        {c: opts_of[k][i] for k, (c, i) in enumerate(zip(names, idx, strict=True))}
        for idx in sorted(chosen)
    ]
    return replace(spec, subset=tuple(rows), notes=f"{spec.notes} Screened: {len(rows)} of {size}.")


class ReadingSpace(Sequence):
    """A spec's readings as a sequence (``len``, indexing, slices, iteration) that lists
    nothing: reading ``i`` of a plain factorial is computed from ``i``
    (:meth:`ExploreSpec.reading`); a spec with ``keep`` or ``subset`` is listed."""

    def __init__(self, spec: ExploreSpec) -> None:
        self.spec = spec
        lazy = spec.keep is None and spec.subset is None
        self._listed = None if lazy else spec.readings()
        self._len = spec.factorial_size() if lazy else len(self._listed)

    def __len__(self) -> int:
        return self._len

    def __getitem__(self, i: Any) -> Any:
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(self._len))]
        if self._listed is not None:
            return self._listed[i]
        i = int(i) + (self._len if int(i) < 0 else 0)
        if not 0 <= i < self._len:
            raise IndexError(f"reading {i} of {self._len}")
        return self.spec.reading(i)


def load_spec(scenario: str | type, *, quick: bool = False) -> ExploreSpec:
    """The reading space (and targets) of a scenario, as an :class:`ExploreSpec`.

    A name registered in the ``abm.explore`` entry-point group (installed packages) is
    loaded from there: the entry point is a function ``(quick) -> ExploreSpec`` and wins for
    the names it registers. Anything else is resolved to a Model class (a registered
    scenario name, ``package.module:Class`` or the class itself, see
    :func:`abm.scenarios.resolve_model`) whose classmethod ``explore_spec(quick=False)``
    declares it. A spec whose ``scenario`` is empty or the class itself is run on that
    class; one naming another model is refused (an inherited ``explore_spec`` that names
    its parent would otherwise explore the parent).
    """
    from abm.scenarios import resolve_model

    quick = check_bool("quick", quick)
    eps = {ep.name: ep for ep in entry_points(group=GROUP)}
    if isinstance(scenario, str) and scenario in eps:
        return _checked_spec(eps[scenario].load()(quick=quick), scenario)
    try:
        cls = resolve_model(scenario)
    except ValueError:
        if isinstance(scenario, str) and ":" in scenario:
            raise
        from abm.scenarios import scenario_names

        accepted = ", ".join(sorted({*eps, *scenario_names()})) or "(none installed)"
        raise UsageError(
            f"scenario must be one of {accepted} or package.module:Class for explore; "
            f"got {scenario!r}"
        ) from None
    declare = getattr(cls, "explore_spec", None)
    if not callable(declare):
        raise UsageError(
            f"scenario {_name(scenario)} declares no reading space (add a classmethod "
            f"explore_spec(cls, quick=False) -> abm.explore.ExploreSpec to {cls.__qualname__}, "
            f"or an {GROUP} entry point): explore and calibrate score readings against "
            "published targets, which a plain mesa.Model does not name (see "
            "docs/writing-a-scenario.md, section 6; abm run, sweep and sensitivity need none)"
        )
    if not isinstance(inspect.getattr_static(cls, "explore_spec"), classmethod | staticmethod):
        raise UsageError(
            f"{cls.__qualname__}.explore_spec must be a classmethod (@classmethod above it)"
        )
    spec = _checked_spec(declare(quick=quick), scenario)
    if not spec.scenario or spec.scenario is cls:
        return replace(spec, scenario=scenario if isinstance(scenario, str) else cls)
    if resolve_model(spec.scenario) is not cls:
        raise UsageError(
            f"{cls.__qualname__}.explore_spec names the scenario {_name(spec.scenario)}, "
            f"another model; give scenario=cls (or leave it empty) in its ExploreSpec"
        )
    return spec


def _name(scenario: str | type) -> str:
    if isinstance(scenario, type):
        return f"{scenario.__module__}:{scenario.__qualname__}"
    return repr(scenario)


def _checked_spec(spec: Any, scenario: str | type) -> ExploreSpec:
    if not isinstance(spec, ExploreSpec):
        raise UsageError(
            f"the reading space of {_name(scenario)} must be an abm.explore.ExploreSpec; "
            f"got {type(spec).__name__}"
        )
    return spec


ALPHA = 0.05
CONSISTENT, REJECTED = "consistent", "rejected"
#: the verdict of a table one of whose metrics a reading never measured (NaN, inf or not a
#: number in every run): neither consistent nor rejected; the reading is left unranked
UNRANKED = "unranked"
#: an effective degrees of freedom above this is taken as infinite (the chi-square limit)
_NU_INFINITE = 1e7


def dependent_dropped(spec: ExploreSpec, targets: Sequence[Target] | None = None) -> list[str]:
    """The labels the test leaves out: the last label of each of the spec's declared
    ``dependent`` groups (numbers that sum to a constant on every run) among ``targets``
    (default: the spec's), one per group; every other published number is kept."""
    present = {t.label for t in (spec.targets if targets is None else targets)}
    out = []
    for group in spec.dependent:
        kept = [g for g in group if g in present]
        if len(kept) == len(group):
            out.append(kept[-1])
    return out


def variance_prior(s2: np.ndarray, dof: np.ndarray) -> tuple[float, float]:
    """The scaled inverse-chi-square prior ``(d0, s0^2)`` of one number's variance over the
    readings, fitted by moments of the log sample variances ``s2`` (each on ``dof`` degrees
    of freedom; Smyth 2004, limma's ``fitFDist``): ``d0 = 0`` (no pooling) when fewer than
    three readings have a positive variance, ``inf`` (one variance for all) when the log
    variances spread no more than sampling alone would. Readings with very different scales
    give a wide spread, so a small ``d0``: each keeps its own variance."""
    from scipy.special import digamma, polygamma

    ok = (dof > 0) & (s2 > 0) & np.isfinite(s2)
    if ok.sum() < 3:
        return 0.0, 0.0
    s2, dof = s2[ok], dof[ok].astype(float)
    e = np.log(s2) - digamma(dof / 2) + np.log(dof / 2)
    excess = e.var(ddof=1) - float(np.mean(polygamma(1, dof / 2)))
    if excess <= 0:
        return math.inf, float(np.exp(e.mean()))
    d0 = 2 * _trigamma_inverse(excess)
    return d0, float(np.exp(e.mean() + digamma(d0 / 2) - np.log(d0 / 2)))


def _trigamma_inverse(x: float) -> float:
    """The y with trigamma(y) = x (Newton's method, as limma's ``trigammaInverse``)."""
    from scipy.special import polygamma

    if x > 1e7:
        return 1 / math.sqrt(x)
    if x < 1e-6:
        return 1 / x
    y = 0.5 + 1 / x
    for _ in range(50):
        tri = float(polygamma(1, y))
        step = tri * (1 - tri / x) / float(polygamma(2, y))
        y += step
        if -step / y < 1e-8:
            break
    return y


def moderated_se(
    sd: np.ndarray, n: np.ndarray, d0: np.ndarray, s0sq: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Our standard errors from ``n`` runs of sd ``sd``, each variance moderated by its
    number's prior (``d0``, ``s0^2``, :func:`variance_prior`): ``s~^2 = (d0 s0^2 +
    (n - 1) sd^2) / (d0 + n - 1)`` on ``d0 + n - 1`` degrees of freedom (Smyth 2004), and
    ``se = s~ / sqrt(n)``; one run or none: 0 on 0 degrees of freedom (the paper's error
    alone counts). Returns ``(se, dof)``."""
    n = np.asarray(n, dtype=float)
    d = np.maximum(n - 1, 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        pooled = np.where(
            np.isinf(d0),
            s0sq,
            (d0 * s0sq + d * np.nan_to_num(sd) ** 2) / np.maximum(d0 + d, 1e-300),
        )
        se = np.where(n > 1, np.sqrt(pooled / np.maximum(n, 1)), 0.0)
    return se, np.where(n > 1, d + d0, 0.0)


def block_test(
    d: np.ndarray,
    se_paper: np.ndarray,
    se_ours: np.ndarray,
    corr: np.ndarray,
    dof: np.ndarray,
    dof_paper: float = math.inf,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The test of one block of ``k`` numbers measured on the same runs, vectorised over
    leading axes: ``d`` (..., k) our means minus the paper's, ``se_paper`` (k,) or (..., k)
    the known part of the paper's error, ``se_ours``
    (..., k) our standard errors, whose variances are estimated with ``dof`` (...) degrees
    of freedom (``n - 1`` from ``n`` runs; more when moderated, :func:`moderated_se`),
    ``corr`` (k, k) both sides' correlation. Returns ``(stat, chi2, nu)``.

    ``stat = d' V^-1 d`` with ``V = Dp C Dp + Do C Do`` (the Hotelling-type statistic of
    two noisy sides). The paper's covariance is taken as known; ours is estimated, so
    ``stat / k`` is referred to ``F(k, nu)``, ``nu`` the Satterthwaite-type degrees of
    freedom of the estimated ``V`` (Krishnamoorthy & Yu 2004, with ``dof`` for the
    Wishart's): ``nu = k (k + 1) dof / (tr(A^2) + tr(A)^2)``, ``A = Do C Do V^-1``; ``nu``
    is ``dof`` when our noise is all of ``V`` and infinite (the chi-square) when it is none
    of it. ``dof_paper`` (finite: the paper's se estimated, e.g. an sd over its runs) adds
    the paper's Wishart term, ``(tr(B^2) + tr(B)^2) / dof_paper`` with ``B = Dp C Dp
    V^-1``, to the denominator, as Krishnamoorthy and Yu's two-sample statistic counts
    both samples. ``chi2`` is the chi-square with ``k`` degrees
    of freedom of the same p-value (so blocks and tables add), ``stat`` where that p
    underflows to 0."""
    from scipy.stats import chi2 as chi2_dist
    from scipy.stats import f as f_dist

    k = d.shape[-1]
    se_paper = np.asarray(se_paper, dtype=float)
    vp = corr * (se_paper[..., :, None] * se_paper[..., None, :])
    vo = corr * (se_ours[..., :, None] * se_ours[..., None, :])
    v = vp + vo
    good = np.isfinite(d).all(axis=-1)
    stat = np.full(d.shape[:-1], math.inf)
    nu = np.full(d.shape[:-1], math.inf)
    if good.any():
        full = (*d.shape[:-1], k, k)
        dg, vg, vog = d[good], np.broadcast_to(v, full)[good], np.broadcast_to(vo, full)[good]
        stat[good] = np.einsum("...i,...i->...", dg, np.linalg.solve(vg, dg[..., None])[..., 0])
        b = np.linalg.solve(vg, vog)  # V^-1 Do C Do: the spectrum of A
        tr = np.trace(b, axis1=-2, axis2=-1)
        tr2 = np.einsum("...ij,...ji->...", b, b)
        df = np.broadcast_to(np.asarray(dof, dtype=float), d.shape[:-1])[good]
        with np.errstate(divide="ignore", invalid="ignore"):
            den = np.where(df > 0, (tr2 + tr**2) / df, 0.0)
        if math.isfinite(dof_paper):  # the paper's se estimated too
            bp = np.linalg.solve(vg, np.broadcast_to(vp, full)[good])
            trp = np.trace(bp, axis1=-2, axis2=-1)
            den = den + (np.einsum("...ij,...ji->...", bp, bp) + trp**2) / dof_paper
        with np.errstate(divide="ignore"):
            nu[good] = np.where(den > 0, k * (k + 1) / den, math.inf)
    finite_nu = good & (nu < _NU_INFINITE)
    p = np.where(np.isfinite(stat), chi2_dist.sf(np.where(np.isfinite(stat), stat, 0), k), 0.0)
    if finite_nu.any():
        p[finite_nu] = f_dist.sf(stat[finite_nu] / k, k, nu[finite_nu])
    with np.errstate(over="ignore"):
        q = np.where(p > 0, chi2_dist.isf(np.where(p > 0, p, 1.0), k), stat)
    return stat, q, nu


def paper_noise(
    targets: Sequence[Target], se_ours: np.ndarray, n: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Both sides' standard errors under each reading, as :func:`block_test` takes them:
    ``(se_paper, se_est)``, the paper's known part and the estimated part, over leading
    axes (..., targets) of ``se_ours`` (our moderated standard errors from ``n`` runs).

    A target declared as ``paper_runs`` runs like ours takes reading ``j``'s own noise
    (under "j made the paper" the paper's number is ``paper_runs`` runs of ``j``): both
    sides' variances come from the same moderated ``s_j^2 = se_ours^2 n``, the
    two-sample prediction ``s_j^2 (1 / n + 1 / paper_runs)`` is all estimated (on our
    variance's degrees of freedom) and only ``resolution`` is known. Any other target, and
    a reading with fewer than 2 runs: ``se`` known, ``se_ours`` estimated (as before)."""
    se_ours = np.asarray(se_ours, dtype=float)
    n = np.broadcast_to(np.asarray(n, dtype=float), se_ours.shape)
    runs = np.array([t.paper_runs or 0 for t in targets], dtype=float)
    stated = np.array([t.se for t in targets], dtype=float)
    resolution = np.array([t.resolution for t in targets], dtype=float)
    own = (runs > 0) & (n > 1)
    paper_var = se_ours**2 * n / np.maximum(runs, 1)  # s_j^2 / paper_runs
    se_est = np.where(own, np.sqrt(se_ours**2 + paper_var), se_ours)  # s_j^2 (1/n + 1/n_p)
    se_paper = np.where(own, resolution, np.broadcast_to(stated, se_ours.shape))
    return se_paper, se_est


def _paper_dof(targets: Sequence[Target], n: np.ndarray) -> np.ndarray:
    """Per target, the degrees of freedom of the paper's known part (:func:`paper_noise`):
    its ``se_dof`` where the stated se counts, infinite (known) otherwise."""
    own = np.array([t.paper_runs is not None for t in targets]) & (np.asarray(n) > 1)
    stated = np.array([math.inf if t.se_dof is None else t.se_dof for t in targets])
    return np.where(own, math.inf, stated)


def block_log_density(
    stat: np.ndarray, se_paper: np.ndarray, se_ours: np.ndarray, corr: np.ndarray, nu: np.ndarray
) -> np.ndarray:
    """The log predictive density of the paper's ``k`` numbers of one block under a reading,
    from :func:`block_test`'s ``stat = d' V^-1 d`` and ``nu`` (vectorised over leading
    axes like it): the multivariate t with ``nu`` degrees of freedom, location our means
    and scale ``V = Dp C Dp + Do C Do``, the distribution whose ``stat / k`` is the test's
    ``F(k, nu)`` (Kotz & Nadarajah 2004, eq. 1.1), the normal ``N(our means, V)`` when
    ``nu`` is infinite; ``-inf`` where ``stat`` is. Its ``log |V|`` is what a bare p-value
    leaves out: a reading whose runs spread wider explains any paper less sharply."""
    from scipy.special import gammaln

    k = corr.shape[-1]
    vp = corr * np.outer(se_paper, se_paper)
    v = vp + corr * (se_ours[..., :, None] * se_ours[..., None, :])
    logdet = np.linalg.slogdet(v)[1]
    stat, nu = np.broadcast_arrays(np.asarray(stat, float), np.asarray(nu, float))
    t = np.isfinite(nu) & (nu < _NU_INFINITE)
    n = np.where(t, nu, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):  # eq. (1.1): the multivariate t
        kernel = np.where(
            t,
            gammaln((n + k) / 2) - gammaln(n / 2) - k / 2 * np.log(n * math.pi)
            - (n + k) / 2 * np.log1p(stat / n),
            -k / 2 * math.log(2 * math.pi) - stat / 2,
        )  # fmt: skip
    return np.where(np.isfinite(stat), kernel - logdet / 2, -math.inf)


def truth_probability(log_density: np.ndarray) -> np.ndarray:
    """The posterior probability that each reading made the paper's numbers, under a
    uniform prior over the readings compared (Bayes' rule: each reading's predictive
    density of the paper's numbers over their sum, :func:`block_log_density` summed over
    the combined tables); a NaN density (an unranked reading) is not compared (0), all
    ``-inf`` gives 0 everywhere."""
    x = np.asarray(log_density, dtype=float)
    x = np.where(np.isnan(x), -math.inf, x)
    top = x.max(initial=-math.inf)
    if not np.isfinite(top):
        return np.zeros_like(x)
    w = np.exp(x - top)
    return w / w.sum()


def score(
    spec: ExploreSpec,
    runs: pd.DataFrame,
    n_points: int,
    *,
    targets: Sequence[Target] | None = None,
    alpha: float = ALPHA,
) -> pd.DataFrame:
    """One row per reading, ranked best first: its choices; per number its mean
    (``<label>``), our standard error (``se_<label>``) and implausibility
    (``imp_<label>``); per table ``chi2_<table>``, ``dof_<table>``, ``p_<table>`` and
    ``verdict_<table>`` (``chi2`` the chi-square equivalent of the small-sample test's p,
    ``stat_<table>`` the raw ``d' V^-1 d`` and ``nu_<table>`` the smallest of its blocks'
    degrees of freedom, :func:`block_test`); combined ``chi2``, ``dof``, ``p`` and
    ``score`` (chi2 / dof). ``se_<label>`` is our moderated standard error; a target
    declared as the paper's runs (``paper_runs``) also gets ``se_paper_<label>``, the
    paper's se under that reading (:func:`paper_noise`).
    ``log_density`` is the paper's numbers' predictive log density under the reading over
    the combined tables (:func:`block_log_density`) and ``p_truth`` the posterior
    probability that the reading made them, a uniform prior over the readings scored
    (:func:`truth_probability`): unlike the bootstrap's ``p_rank1`` it is a probability of
    being the truth, and it sums to 1 over the ranked readings.

    A reading whose runs never measure a target's metric at its condition (NaN, inf or not
    a number in every run) is **unranked**, not rejected: its ``unranked`` column says why
    ("metric X missing in all N runs"), that table's verdict is ``"unranked"`` (chi2 and p
    NaN), its combined score is NaN, and it comes last with no rank (``rank`` is then a
    nullable integer). ``unranked`` is empty for a ranked reading.

    ``runs`` is the sweep's results table; run ``i`` belongs to design point
    ``i % n_points`` (the sweep engine puts replications outermost). ``targets`` (default:
    the spec's) must be measured under the spec's conditions.
    """
    from scipy.stats import chi2 as chi2_dist

    prep = _prepare(spec, runs, n_points, targets)
    targets, reading_of, conditions = prep.targets, prep.reading_of, prep.conditions
    tables, combined, blocks = prep.tables, prep.combined, prep.blocks
    rows, ours = [], []
    for r, reading in enumerate(spec.readings()):
        row: dict[str, Any] = {"reading": r, **reading}
        means = np.full(len(targets), math.nan)
        se_ours = np.zeros(len(targets))
        n_of = np.zeros(len(targets))
        missing: dict[str, int] = {}  # metric -> runs in which it is never a number
        for i, t in enumerate(targets):
            v = prep.metric(t.metric)[prep.rows(r, conditions.index(dict(t.condition)))]
            n_runs = len(v)
            v = v[np.isfinite(v)]
            if n_runs and not len(v):
                missing[t.metric] = missing.get(t.metric, 0) + n_runs
            n_of[i] = len(v)
            if len(v):
                means[i] = float(v.mean())
            if len(v) > 1:
                se_ours[i] = float(v.std(ddof=1))  # the sd, moderated below
        se_ours, dof_ours = moderated_se(se_ours, n_of, prep.d0, prep.s0sq)
        se_paper, se_est = paper_noise(targets, se_ours, n_of)
        dof_paper = _paper_dof(targets, n_of)
        paper = np.array([t.paper for t in targets])
        imp = np.abs(means - paper) / np.sqrt(se_paper**2 + se_est**2)
        absent = [t.metric in missing and not np.isfinite(means[i]) for i, t in enumerate(targets)]
        for i, t in enumerate(targets):
            row[t.label] = means[i]
            row[f"se_{t.label}"] = se_ours[i]
            if t.paper_runs is not None:  # the paper's se under this reading
                row[f"se_paper_{t.label}"] = math.sqrt(
                    se_paper[i] ** 2 + se_est[i] ** 2 - se_ours[i] ** 2
                )
            row[f"imp_{t.label}"] = (
                imp[i] if np.isfinite(means[i]) else math.nan if absent[i] else math.inf
            )
        total, total_dof = 0.0, 0
        for table in tables:
            stat, raw, dof, nu = 0.0, 0.0, 0, math.inf
            for kept, corr in blocks[table]:
                d = means[kept] - paper[kept]
                dof += len(kept)
                b_raw, b_stat, b_nu = block_test(
                    d, se_paper[kept], se_est[kept], corr, dof_ours[kept].min(),
                    float(dof_paper[kept].min()),
                )  # fmt: skip
                stat, raw, nu = stat + float(b_stat), raw + float(b_raw), min(nu, float(b_nu))
            p = float(chi2_dist.sf(stat, dof)) if math.isfinite(stat) else 0.0
            slug = _slug(table)
            row[f"stat_{slug}"], row[f"nu_{slug}"] = raw, nu
            verdict = CONSISTENT if p >= alpha else REJECTED
            if any(a and t.table == table for a, t in zip(absent, targets, strict=True)):
                stat, p, verdict = math.nan, math.nan, UNRANKED  # not measured: not rejected
            row[f"chi2_{slug}"], row[f"dof_{slug}"], row[f"p_{slug}"] = stat, dof, p
            row[f"verdict_{slug}"] = verdict
            if table in combined:
                total, total_dof = total + stat, total_dof + dof
        row["chi2"], row["dof"] = total, total_dof
        row["p"] = float(chi2_dist.sf(total, total_dof)) if math.isfinite(total) else 0.0
        row["score"] = total / total_dof
        row["runs"] = int((reading_of == r).sum())
        row["unranked"] = "; ".join(
            f"metric {m} missing in all {n} runs" for m, n in missing.items()
        )
        if missing:  # a metric never measured: the reading cannot be ranked (nor rejected)
            row["chi2"] = row["p"] = row["score"] = math.nan
        rows.append(row)
        ours.append((means, se_ours, dof_ours, n_of, not missing))
    df = pd.DataFrame(rows)
    df["log_density"] = _log_densities(spec, prep, ours)
    df["p_truth"] = truth_probability(df["log_density"].to_numpy())
    df = df.sort_values("score", kind="stable", ignore_index=True)
    ranked = (df["unranked"] == "").to_numpy()
    rank: Any = np.arange(1, len(df) + 1)
    if not ranked.all():  # unranked readings last, without a rank
        rank = pd.array([k if ok else pd.NA for k, ok in zip(rank, ranked, strict=True)], "Int64")
    df.insert(0, "rank", rank)
    return df


def _log_densities(
    spec: ExploreSpec,
    prep: _Prepared,
    ours: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool]],
) -> np.ndarray:
    """Per reading, the paper's numbers' predictive log density over the combined tables
    (NaN for an unranked reading): each number's mean under the reading is the posterior
    of :func:`reading_posterior` over the ranked readings, its uncertainty that posterior's
    sd on our variances' degrees of freedom, the paper's se and the block's correlation as
    in the test (:func:`block_test`, :func:`block_log_density`)."""
    means = np.array([m for m, *_ in ours])
    se = np.array([s for _, s, *_ in ours])
    dof = np.array([d for _, _, d, *_ in ours])
    n_of = np.array([n for *_, n, _ in ours])
    ranked = np.array([ok for *_, ok in ours])
    readings = spec.readings()
    post_m, post_se = means.copy(), se.copy()
    for i in range(len(prep.targets)):
        sel = ranked & np.isfinite(means[:, i])
        if sel.sum() >= 3:
            rows = [readings[r] for r in np.flatnonzero(sel)]
            post_m[sel, i], post_se[sel, i] = reading_posterior(means[sel, i], se[sel, i], rows)
    targets = prep.targets
    paper = np.array([t.paper for t in targets])
    out = np.zeros(len(ours))
    for r in range(len(ours)):
        # the paper's noise under reading r as the test takes it (paper_noise): the part a
        # declared target estimates from r's runs added to the posterior's uncertainty
        se_paper, se_est = paper_noise(targets, se[r], n_of[r])
        est = np.sqrt(np.maximum(post_se[r] ** 2 + se_est**2 - se[r] ** 2, 0.0))
        dof_paper = _paper_dof(targets, n_of[r])
        for table in prep.combined:
            for kept, corr in prep.blocks[table]:
                d = post_m[r, kept] - paper[kept]
                stat, _, nu = block_test(
                    d, se_paper[kept], est[kept], corr, dof[r, kept].min(),
                    float(dof_paper[kept].min()),
                )  # fmt: skip
                out[r] += block_log_density(stat, se_paper[kept], est[kept], corr, nu)
    return np.where(ranked, out, math.nan)


def reading_posterior(
    means: np.ndarray, se: np.ndarray, readings: Sequence[Mapping[str, Any]]
) -> tuple[np.ndarray, np.ndarray]:
    """One number's mean under each reading given every reading's runs: the posterior mean
    and sd of a random-effects model over the reading space (empirical Bayes).

    ``means`` (R,) our means, ``se`` (R,) their standard errors, ``readings`` the R readings'
    choices. The reading means are ``mu = 1 b + sum_g Z_g u_g``: a flat grand mean ``b``, one
    effect per option of each choice that varies (``u_g ~ N(0, tau_g^2 I)``) and one per
    reading (the interactions), ``means ~ N(mu, diag(se^2))``; the ``tau_g^2`` are fitted by
    restricted maximum likelihood (Patterson & Thompson 1971; Harville 1977), and the
    posterior is the BLUP ``mu~ = 1 b^ + K P m = m - S P m`` with error variance ``diag(S -
    S P S)`` (``S = diag(se^2)``, ``K = sum_g tau_g^2 Z_g Z_g'``, ``M = K + S``, ``P = M^-1
    - M^-1 1 1' M^-1 / 1' M^-1 1``; Henderson 1975), ``b`` uncertain as well. A choice
    that changes nothing gets ``tau_g = 0``, so readings differing only in it get the same
    mean and share the paper's evidence instead of splitting it by their runs' noise (the
    flat prior's overconfidence, docs/explore-test.md).
    """
    from scipy.optimize import minimize

    m, s2 = np.asarray(means, float), np.asarray(se, float) ** 2
    n = len(m)
    groups = [np.eye(n)]
    for name in readings[0]:
        opts = [repr(r[name]) for r in readings]
        levels = sorted(set(opts))
        if 1 < len(levels) < n:
            z = np.array([[o == lv for lv in levels] for o in opts], dtype=float)
            groups.append(z @ z.T)
    g = np.stack(groups)
    scale = max(float(np.var(m)), float(np.mean(s2)))
    if not scale > 1e-150:  # a number the same under every reading, without noise: itself
        return m.copy(), np.sqrt(s2)
    one = np.ones(n)

    def parts(tau2: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        k = np.tensordot(tau2 * scale, g, axes=1)  # tau_g^2 in units of the means' spread
        mi = np.linalg.inv(k + np.diag(s2) + 1e-12 * scale * np.eye(n))
        w = mi @ one
        return k, mi, mi - np.outer(w, w) / (one @ w)

    def reml(tau2: np.ndarray) -> tuple[float, np.ndarray]:  # minus the REML log likelihood
        k, mi, p = parts(tau2)
        logdet = np.linalg.slogdet(k + np.diag(s2) + 1e-12 * scale * np.eye(n))[1]
        pm = p @ m
        value = 0.5 * (logdet + math.log(one @ mi @ one) + m @ pm)
        grad = 0.5 * scale * (
            np.einsum("ij,gji->g", p, g) - np.einsum("i,gij,j->g", pm, g, pm)
        )  # fmt: skip
        return float(value), grad

    start = np.full(len(g), 1 / len(g))  # on tau^2 >= 0, so a null effect can reach 0
    fit = minimize(reml, start, jac=True, method="L-BFGS-B", bounds=[(0.0, 100.0)] * len(g))
    _, _, p = parts(fit.x)
    sp = s2[:, None] * p  # S P, S = diag(se^2): mu~ = m - S P m, its error S - S P S
    var = np.clip(s2 - s2**2 * np.diag(p), 0, None)
    return m - sp @ m, np.sqrt(var)


#: bootstrap resamples behind P(rank 1) and the score intervals
RESAMPLES = 200
#: the central probability of a reading's bootstrap score interval
INTERVAL = 0.95
#: spawn key of the bootstrap's generator (run seeds are children (run_id,) of the root)
_BOOTSTRAP_KEY = 0xB007


def rank_probability(
    spec: ExploreSpec,
    runs: pd.DataFrame,
    n_points: int,
    *,
    targets: Sequence[Target] | None = None,
    resamples: int = RESAMPLES,
    seed: int = 0,
    round: int = 0,
    level: float = INTERVAL,
) -> pd.DataFrame:
    """How sure the ranking is: per reading (index = reading number) ``p_rank1``, the
    share of bootstrap resamples in which it ranks first, and ``score_low`` /
    ``score_high``, the central ``level`` interval of its score over the resamples.

    A resample draws, for every reading and every condition (table row), as many of that
    reading's runs at that condition as it has, with replacement, and the paper's numbers
    from their own noise (``paper + N(0, Dp C Dp)`` per table and condition, the paper's
    se and the block's correlation: one draw per resample, shared by every reading), and
    re-scores every reading as :func:`score` does (means, our standard errors, the
    small-sample chi2 / dof over the combined tables), the correlations of each table's
    numbers held at the full data's. Readings tied in a resample share its win. So two
    readings the paper's se cannot separate share P(rank 1), however many runs we make.
    ``p_rank1_paper`` is the same share with the paper's numbers resampled alone (our runs
    as measured): what more of our runs could reach at most; a reading with
    ``p_rank1_paper > 0`` beside the leader is "indistinguishable from the leader" by the
    paper's noise. The generators are ``SeedSequence(seed, spawn_key=(0xB007, round))``
    (our runs) and ``(0xB007, round, 1)`` (the paper's): the same runs and seed give the
    same probabilities in any process.
    """
    resamples = check_int("resamples", resamples, low=1, high=100_000)
    prep = _prepare(spec, runs, n_points, targets)
    n_read, n_tg, b = len(spec.readings()), len(prep.targets), resamples
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(_BOOTSTRAP_KEY, round)))
    means = np.full((n_read, b, n_tg), math.nan)
    se_ours = np.zeros((n_read, b, n_tg))
    n_of = np.zeros((n_read, b, n_tg))
    for c, cond in enumerate(prep.conditions):
        tg = [i for i, t in enumerate(prep.targets) if dict(t.condition) == cond]
        if not tg:
            continue
        cols = np.column_stack([prep.metric(prep.targets[i].metric) for i in tg])
        # readings with the same number of runs here are resampled together
        by_n: dict[int, list[int]] = {}
        for r in range(n_read):
            by_n.setdefault(len(prep.rows(r, c)), []).append(r)
        for n, group in by_n.items():
            if n == 0:
                continue
            x = np.stack([cols[prep.rows(r, c)] for r in group])  # readings x n x numbers
            pick = rng.integers(0, n, size=(len(group), b, n))
            xb = x[np.arange(len(group))[:, None, None], pick]  # readings x b x n x numbers
            finite = np.isfinite(xb)
            count = finite.sum(axis=2)
            xz = np.where(finite, xb, 0.0)
            with np.errstate(invalid="ignore", divide="ignore"):
                m = xz.sum(axis=2) / count
                dev = np.where(finite, xb - m[:, :, None, :], 0.0)
                sd = np.sqrt((dev**2).sum(axis=2) / (count - 1))
            at = np.ix_(group, range(b), tg)
            means[at] = np.where(count > 0, m, math.nan)
            n_of[at] = count
            se_ours[at] = np.where(count > 1, sd, 0.0)  # the sd, moderated below
    se_ours, dof_ours = moderated_se(se_ours, n_of, prep.d0, prep.s0sq)
    known, se_est = paper_noise(prep.targets, se_ours, n_of)
    paper_rng = np.random.default_rng(
        np.random.SeedSequence(seed, spawn_key=(_BOOTSTRAP_KEY, round, 1))
    )
    full = _full_data(prep, n_read)
    se_paper = np.array([t.se for t in prep.targets])
    total, total_paper = np.zeros((n_read, b)), np.zeros((n_read, b))
    dof = 0
    for table in prep.combined:
        for kept, corr in prep.blocks[table]:
            dof += len(kept)
            sp = se_paper[kept]
            noise = paper_rng.multivariate_normal(
                np.zeros(len(kept)), corr * np.outer(sp, sp), size=b, method="cholesky"
            )
            paper = np.array([prep.targets[i].paper for i in kept]) + noise  # b x numbers
            dof_min = dof_ours[:, :, kept].min(axis=2)
            at = (slice(None), slice(None), kept)
            dof_p = float(_paper_dof([prep.targets[i] for i in kept], np.full(len(kept), 2)).min())
            total += block_test(means[at] - paper, known[at], se_est[at], corr, dof_min, dof_p)[1]
            m0, k0, s0, n0 = (x[:, None, kept] for x in full)
            d0 = m0 - paper[None]
            k0, s0 = np.broadcast_to(k0, d0.shape), np.broadcast_to(s0, d0.shape)
            total_paper += block_test(d0, k0, s0, corr, n0.min(axis=2), dof_p)[1]  # n0: dof
    scores = total / max(dof, 1)
    p_rank1 = _first_share(scores)
    p_rank1_paper = _first_share(total_paper / max(dof, 1))
    tail = (1 - level) / 2
    with np.errstate(invalid="ignore"):  # a reading never measured: infinite scores
        low, high = np.quantile(scores, [tail, 1 - tail], axis=1)
    return pd.DataFrame(
        {
            "p_rank1": p_rank1,
            "score_low": np.where(np.isnan(low), math.inf, low),
            "score_high": np.where(np.isnan(high), math.inf, high),
            "p_rank1_paper": p_rank1_paper,
        },
        index=pd.RangeIndex(n_read, name="reading"),
    )


def _first_share(scores: np.ndarray) -> np.ndarray:
    """Per reading (rows), the share of resamples (columns) in which its score is the
    lowest, ties sharing the win (an all-infinite resample: every reading ties)."""
    best = scores.min(axis=0)
    with np.errstate(invalid="ignore"):
        first = scores == best
    return (first / first.sum(axis=0)).sum(axis=1) / scores.shape[1]


def _full_data(
    prep: _Prepared, n_read: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per reading and target (readings x targets): our mean, the paper's known and the
    estimated standard error (:func:`paper_noise`) and its degrees of freedom, as
    :func:`score` computes them from every run."""
    means = np.full((n_read, len(prep.targets)), math.nan)
    se = np.zeros_like(means)
    n_of = np.zeros_like(means)
    for i, t in enumerate(prep.targets):
        c = prep.conditions.index(dict(t.condition))
        col = prep.metric(t.metric)
        for r in range(n_read):
            v = col[prep.rows(r, c)]
            v = v[np.isfinite(v)]
            n_of[r, i] = len(v)
            if len(v):
                means[r, i] = v.mean()
            if len(v) > 1:
                se[r, i] = v.std(ddof=1)
    se, dof = moderated_se(se, n_of, prep.d0, prep.s0sq)
    return means, *paper_noise(prep.targets, se, n_of), dof


@dataclass
class _Prepared:
    """What scoring needs from a sweep's runs: the ok runs (derived columns added), each
    run's reading and condition, the tables and, per (table, condition), the numbers kept
    and their correlation."""

    targets: list[Target]
    ok: pd.DataFrame
    reading_of: np.ndarray
    cond_of: np.ndarray
    conditions: list[dict[str, Any]]
    tables: list[str]
    combined: list[str]
    blocks: dict[str, list[tuple[list[int], np.ndarray]]]
    #: per target, the prior of our variance over the readings (:func:`variance_prior`)
    d0: np.ndarray = field(default_factory=lambda: np.zeros(0))
    s0sq: np.ndarray = field(default_factory=lambda: np.zeros(0))
    _metrics: dict[str, np.ndarray] = field(default_factory=dict)
    _rows: dict[tuple[int, int], np.ndarray] | None = None

    def metric(self, name: str) -> np.ndarray:
        """The ok runs' ``name`` as floats (NaN where missing or not a number)."""
        if name not in self._metrics:
            self._metrics[name] = _metric(self.ok, name)
        return self._metrics[name]

    def rows(self, reading: int, condition: int) -> np.ndarray:
        """Positions (in ``ok``, in run order) of a reading's runs at a condition."""
        if self._rows is None:
            key = self.reading_of * len(self.conditions) + self.cond_of
            order = np.argsort(key, kind="stable")
            cuts = np.flatnonzero(np.diff(key[order])) + 1
            self._rows = (
                {divmod(int(key[g[0]]), len(self.conditions)): g for g in np.split(order, cuts)}
                if len(order)
                else {}
            )
        return self._rows.get((reading, condition), np.empty(0, dtype=int))


def _prepare(
    spec: ExploreSpec, runs: pd.DataFrame, n_points: int, targets: Sequence[Target] | None
) -> _Prepared:
    targets = list(spec.targets if targets is None else targets)
    _, index = spec.points()
    conditions = spec.conditions()
    ok = runs[runs.status == "ok"]
    if spec.derive is not None and len(ok):
        ok = spec.derive(ok)
    point = (ok.run_id % n_points).to_numpy()
    reading_of = np.array([r for r, _ in index])[point]
    cond_of = np.array([c for _, c in index])[point]
    tables = list(dict.fromkeys(t.table for t in targets))
    combined = [t for t in (spec.combined or tables) if t in tables] or tables
    # per (table, condition) block: the numbers kept (all but one per declared dependent
    # group) and their correlation
    dropped = set(dependent_dropped(spec, targets))
    blocks: dict[str, list[tuple[list[int], np.ndarray]]] = {t: [] for t in tables}
    for table in tables:
        for c, cond in enumerate(conditions):
            idx = [
                i
                for i, t in enumerate(targets)
                if t.table == table and dict(t.condition) == cond and t.label not in dropped
            ]
            if idx:
                sel = cond_of == c
                values = np.column_stack([_metric(ok, targets[i].metric)[sel] for i in idx])
                blocks[table].append((idx, _correlation(values, reading_of[sel])))
    prep = _Prepared(targets, ok, reading_of, cond_of, conditions, tables, combined, blocks)
    prep.d0, prep.s0sq = np.zeros(len(targets)), np.zeros(len(targets))
    for i, t in enumerate(targets):  # each number's variance prior over the readings
        c, col = conditions.index(dict(t.condition)), prep.metric(t.metric)
        per = [col[prep.rows(r, c)] for r in range(len(spec.readings()))]
        per = [v[np.isfinite(v)] for v in per]
        s2 = np.array([v.var(ddof=1) if len(v) > 1 else math.nan for v in per])
        dof = np.array([len(v) - 1 for v in per])
        prep.d0[i], prep.s0sq[i] = variance_prior(s2, dof)
    return prep


def _metric(runs: pd.DataFrame, metric: str) -> np.ndarray:
    if metric not in runs:
        return np.full(len(runs), math.nan)
    return pd.to_numeric(runs[metric], errors="coerce").to_numpy(dtype=float)


def _correlation(values: np.ndarray, group: np.ndarray) -> np.ndarray:
    """The pooled within-``group`` correlation of the columns of ``values`` (runs x
    numbers), shrunk toward the identity by Ledoit and Wolf's (2004) estimated optimal
    intensity (the within-group residuals standardised by their pooled sd): a few runs
    give a noisy correlation whose small eigenvalues would inflate the statistic, many runs
    give it nearly unshrunk. Identity where it cannot be estimated (fewer than 2 residual
    degrees of freedom, a number without spread) or is singular even shrunk (an undeclared
    exact dependence: declare it in the spec's ``dependent``)."""
    finite = np.isfinite(values).all(axis=1)
    values, group = values[finite], group[finite]
    k = values.shape[1]
    resid = values.copy()
    labels = np.unique(group)
    for g in labels:
        resid[group == g] -= values[group == g].mean(axis=0)
    within_dof = len(values) - len(labels)
    if within_dof < 2:
        return np.eye(k)
    sd = np.sqrt((resid**2).sum(axis=0) / within_dof)
    ok = sd > 0
    corr = np.eye(k)
    if ok.sum() > 1:
        corr[np.ix_(ok, ok)] = ledoit_wolf_correlation(resid[:, ok] / sd[ok], within_dof)
    if np.linalg.eigvalsh(corr).min() < 1e-6:  # singular even shrunk: no correlation known
        return np.eye(k)
    return corr


def ledoit_wolf_correlation(z: np.ndarray, dof: int) -> np.ndarray:
    """Ledoit and Wolf's (2004) shrinkage of the sample correlation of ``z`` (centred,
    standardised rows, ``dof`` degrees of freedom) toward the identity, at their estimated
    optimal intensity (as scikit-learn's ``ledoit_wolf_shrinkage``, with ``dof`` for the
    number of rows)."""
    n, p = dof, z.shape[1]
    emp = z.T @ z / n
    mu = np.trace(emp) / p
    delta = ((emp - mu * np.eye(p)) ** 2).sum() / p
    z2 = z**2
    beta = ((z2.T @ z2).sum() / n - ((z.T @ z) ** 2).sum() / n**2) / (p * n)
    shrink = 0.0 if delta == 0 else min(beta, delta) / delta
    out = (1 - shrink) * emp + shrink * mu * np.eye(p)
    d = np.sqrt(np.diag(out))
    return out / np.outer(d, d)


TARGET_COLUMNS = ("table", "name", "value", "se")


def write_targets(spec: ExploreSpec, path: str | Path | None = None) -> str:
    """The spec's targets as CSV (``table,name,value,se``), written to ``path`` if given;
    the text is returned either way."""
    df = pd.DataFrame(
        [{"table": t.table, "name": t.label, "value": t.paper, "se": t.se} for t in spec.targets],
        columns=list(TARGET_COLUMNS),
    )
    text = df.to_csv(index=False, float_format="%.10g")
    if path is not None:
        write_atomic(Path(path), lambda tmp: Path(tmp).write_text(text))
    return text


def read_targets(spec: ExploreSpec, path: str | Path) -> list[Target]:
    """Targets from a CSV with columns ``table,name,value`` and ``se`` (or ``sd`` and ``n``:
    se = sd / sqrt(n), ``n`` a whole number of runs >= 2; a row gives one or the other, not
    both); ``name`` is one of the spec's target names (which gives the metric and
    condition, and a declared ``paper_runs``), ``table`` any grouping. Every row has the
    header's fields, no more. Raises
    ValueError (one line naming the line and the field) on a bad file."""
    where = f"targets file {str(path)!r}"
    if Path(path).exists() and not Path(path).is_file():  # a FIFO would block the read
        raise UsageError(f"{where}: not a regular file")
    try:
        _check_fields(path, where)
        df = pd.read_csv(path, dtype={"table": str, "name": str}, index_col=False)
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        if str(exc).startswith(where):
            raise
        raise UsageError(f"{where}: cannot be read as CSV ({str(exc).splitlines()[0]})") from None
    cols = set(df.columns)
    if not {"table", "name", "value"} <= cols or not ({"se"} <= cols or {"sd", "n"} <= cols):
        raise UsageError(
            f"{where}: needs columns table,name,value,se (or sd and n instead of se); "
            f"got {','.join(map(str, df.columns))}"
        )
    if df.empty:
        raise UsageError(f"{where}: holds no targets")
    known = {t.label: t for t in spec.targets}
    out = []
    for line, rec in enumerate(df.to_dict("records"), start=2):
        name = rec["name"]
        if name not in known:
            names = list(known)
            shown = ", ".join(names[:6]) + (", ..." if len(names) > 6 else "")
            raise UsageError(
                f"{where} line {line}: unknown name {name!r}; {spec.scenario} has "
                f"{len(names)} ({shown}; `abm explore {spec.scenario} --print-targets` "
                "lists them)"
            )
        has_se = "se" in cols and not pd.isna(rec.get("se"))
        has_sd = any(k in cols and not pd.isna(rec.get(k)) for k in ("sd", "n"))
        if has_se and has_sd:
            raise UsageError(
                f"{where} line {line} ({name}): gives both se and sd,n; give se, or sd and n "
                "(se = sd / sqrt(n)), not both"
            )
        if has_se:
            se = _number(rec["se"])
        else:
            sd, n = _number(rec.get("sd")), _number(rec.get("n"))
            if not (math.isfinite(n) and n == int(n) and n >= 2):
                raise UsageError(
                    f"{where} line {line} ({name}): n must be a whole number of runs, at "
                    f"least 2; got {rec.get('n')!r}"
                )
            se = sd / math.sqrt(n)
        averages = known[name].averages if has_se else int(n)  # sd and n: the mean of n runs
        value = _number(rec["value"])
        if not math.isfinite(value):
            raise UsageError(f"{where} line {line}: value must be a number; got {rec['value']!r}")
        if not (se > 0 and math.isfinite(se)):
            raise UsageError(
                f"{where} line {line} ({name}): se must be a positive number; got {se}"
            )
        if pd.isna(rec["table"]) or not str(rec["table"]).strip():
            raise UsageError(f"{where} line {line} ({name}): table is empty")
        base = known[name]
        out.append(replace(base, table=str(rec["table"]), paper=value, se=se, averages=averages))
    dup = [n for n in dict.fromkeys(t.label for t in out) if [t.label for t in out].count(n) > 1]
    if dup:
        raise UsageError(f"{where}: name {dup[0]!r} given twice")
    return out


def _check_fields(path: str | Path, where: str) -> None:
    """Refuse a row with more or fewer fields than the header (pandas would shift a row
    with one more into its index)."""
    import csv

    with open(path, newline="") as fh:
        rows = csv.reader(fh)
        header = next(rows, [])
        for row in rows:
            if not row or len(row) == len(header):
                continue
            line = rows.line_num
            if len(row) > len(header):
                extra = ", ".join(repr(v) for v in row[len(header) :])
                raise UsageError(
                    f"{where} line {line}: extra field(s) {extra} after the header's "
                    f"{len(header)} ({','.join(header)}); each row gives exactly those fields"
                )
            raise UsageError(
                f"{where} line {line}: {len(row)} field(s), the header has {len(header)} "
                f"({','.join(header)}); each row gives exactly those fields"
            )


def _number(x: Any) -> float:
    try:
        return float(x)
    except (TypeError, ValueError):
        return math.nan


def paper_row(spec: ExploreSpec) -> dict[str, float]:
    """The paper's own numbers under the column names :func:`score` uses."""
    return {t.label: t.paper for t in spec.targets}


def _slug(table: str) -> str:
    return "".join(ch if ch.isalnum() else "_" for ch in table.lower()).strip("_")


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


#: how an explore ended: every reading run the same number of times, or the racing stopped
#: at the confidence or at the budget
FIXED, AT_CONFIDENCE, AT_BUDGET = "fixed", "confidence", "budget"
CONFIDENCE = 0.95
#: racing without a budget: at most this many times the first round's missions
DEFAULT_BUDGET_ROUNDS = 10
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
    ``run_options`` go to :func:`abm.sweep.run_sweep`. Failed runs are stored and reported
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
    from abm.sweep import MANIFEST, Sweep, read_results, reuse_pool, run_sweep
    from abm.sweep.runner import SweepSummary, _check_values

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


def race_settings(
    n_read: int,
    n_cond: int,
    reps: int,
    confidence: float | None,
    budget: int | None,
    step: int | None,
) -> tuple[float | None, int | None, int | None]:
    """The race's ``(confidence, budget, step)`` checked from the design's size alone
    (``n_read`` readings x ``n_cond`` conditions x ``reps`` replications in the first
    round), so a screen too large for its budget is refused before it is drawn; all None
    when neither ``confidence`` nor ``budget`` is given (no racing)."""
    if confidence is None and budget is None:
        return None, None, step
    confidence = check_number(
        "confidence", CONFIDENCE if confidence is None else confidence,
        low=0, high=1, low_inclusive=False,
    )  # fmt: skip
    if step is not None:
        step = check_int("step", step, low=1, high=100_000)
    first_round = n_read * n_cond * reps
    budget = DEFAULT_BUDGET_ROUNDS * first_round if budget is None else budget
    try:
        budget = check_int("budget", budget, low=first_round, high=10**8)
    except ValueError as exc:
        raise UsageError(
            f"{exc} (missions, at least the first round: {n_read} readings x {n_cond} "
            f"condition(s) x {reps} replications)"
        ) from None
    return confidence, budget, step


def indistinguishable(table: pd.DataFrame, leader: int) -> dict[int, float]:
    """The readings the paper's noise cannot separate from the leader: those that rank
    first in some resample of the paper's numbers alone (``p_rank1_paper > 0``, our runs as
    measured), most likely first, the leader left out; reading -> that share."""
    others = table[(table.reading != leader) & (table.p_rank1_paper > 0)]
    others = others.sort_values("p_rank1_paper", ascending=False, kind="stable")
    return {int(r): float(p) for r, p in zip(others.reading, others.p_rank1_paper, strict=True)}


def _contenders(table: pd.DataFrame, leader: int, confidence: float) -> list[int]:
    """The readings still in contention: ``p_truth`` at least ``(1 - confidence) / n`` of
    the ``n`` readings (all those below it together hold less than ``1 - confidence``, so
    they cannot keep the most probable reading below the confidence), ``p_rank1 > 0``, or a
    score interval reaching the leader's; most probable first, then by P(rank 1) and
    score."""
    top = table.score_high[table.reading == leader].iloc[0]
    floor = (1 - confidence) / len(table)
    keep = table[(table.p_truth >= floor) | (table.p_rank1 > 0) | (table.score_low <= top)]
    keep = keep.sort_values(
        ["p_truth", "p_rank1", "score"], ascending=[False, False, True], kind="stable"
    )
    return [int(r) for r in keep.reading]


def _stored_replications(folder: Path) -> int:
    """The replications a sweep folder's manifest holds (0 if none)."""
    from abm.sweep import MANIFEST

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
    return (
        f"{m['readings']} readings{left}, {m['missions']} missions in {m['rounds']} round(s); "
        f"the leader ranks first in {m['leader_p_rank1']:.0%} of {m['resamples']} bootstrap "
        f"resamples (P(rank 1): how stable the ranking is, not a probability of being the "
        f"truth){truth}, {m['in_contention']} reading(s) still in contention; {why}{tied_line}"
        f"{dropped_line}"
    )
