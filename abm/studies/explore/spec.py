"""A scenario's reading space and the paper's numbers: :class:`Target`, :class:`ExploreSpec`,
its screened subsets, the spec a scenario advertises (:func:`load_spec`), and the targets
read from and written to a CSV."""

from __future__ import annotations

import inspect
import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from abm.core.atomic import write_atomic
from abm.core.errors import UsageError
from abm.core.validation import check_bool, check_int, check_number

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
    ``n - 1``), counted in the test's F reference as ours are; ``None``: known. With
    ``paper_runs`` it says ``se`` is the sd of those runs over ``sqrt(paper_runs)`` (Table
    7's sd over its 10 missions): under reading ``j`` that sd is a second estimate of
    ``j``'s spread, pooled with ours (:func:`pooled_with_paper`, on ``se_dof`` more degrees
    of freedom), and a synthetic paper (``abm check``) states its own runs' sd.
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
    :func:`abm.core.scenarios.resolve_model`) whose classmethod ``explore_spec(quick=False)``
    declares it. A spec whose ``scenario`` is empty or the class itself is run on that
    class; one naming another model is refused (an inherited ``explore_spec`` that names
    its parent would otherwise explore the parent).
    """
    from abm.core.scenarios import resolve_model

    quick = check_bool("quick", quick)
    eps = {ep.name: ep for ep in entry_points(group=GROUP)}
    if isinstance(scenario, str) and scenario in eps:
        return _checked_spec(eps[scenario].load()(quick=quick), scenario)
    try:
        cls = resolve_model(scenario)
    except ValueError:
        if isinstance(scenario, str) and ":" in scenario:
            raise
        from abm.core.scenarios import scenario_names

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
