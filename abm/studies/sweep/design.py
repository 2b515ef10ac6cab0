"""The design of a sweep and its seeds: which parameters each run id gets, and which seed.

Two kinds of design share one run-id scheme, ``run_id = replication * n_points + point``
(replication outermost, so more replications keep every run and seed already stored):

- factorial: every combination of the ``params`` values, parameters taken in name order
  (the order they were given in does not matter), the last name varying fastest;
- points: an explicit list of design points (dicts), in the order given, each merged
  with the values ``params`` holds fixed for every point.

Seeds are children of ``SeedSequence(root)`` (:func:`run_seed`), one per run id by default
(``seed_per="run"``), or one per replication (``seed_per="replication"``: every point of
replication ``r`` gets child ``r``, the same seed, so that differences between points
are the parameters', not the noise's: common random numbers). A design may also give each
point a random ``stream`` (an integer, :attr:`Design.streams`): the seed of a run is then
child ``(child, stream)`` of ``SeedSequence(root)``, so points of different streams are
different random runs and points of one stream keep the scheme above between them (what
``abm.studies.sensitivity``'s null factor uses). Without streams the seeds are as they always were.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from abm.core.errors import UsageError
from abm.core.scenarios import RESERVED, check_parameters, resolve_model, scenario_names
from abm.core.validation import MAX_SEED, check_choice, check_int, check_seed
from abm.studies.sweep.codec import LAYOUT
from abm.studies.sweep.folder import SweepFolderError, folder_path, read_manifest
from abm.studies.sweep.identity import FORMAT, canonical, decode, differences, digest, dumps

#: Most runs one sweep may hold (the run ids of a sweep are listed in memory).
MAX_RUNS = 10**8
#: How seeds are spawned: a seed per run id, or one per replication (common random numbers).
SEED_PER = ("run", "replication")


@dataclass(frozen=True)
class Run:
    """One run of a design: ``run_model(build_model(model_cls, params, seed), max_steps)``
    (``abm.core.model``: ``model_cls(**params, rng=seed).run(max_steps)`` for a ScenarioModel)."""

    run_id: int
    replication: int
    seed: int
    params: dict[str, Any]


@dataclass(frozen=True)
class Design:
    """Which parameters and which seed each run id gets: a sweep without its model.

    ``params`` maps each name to its list of values (factorial), or to one fixed value in
    a one-element list (with ``points``). ``points`` is the list of design points, or
    (:meth:`only`) a dict of some of them by index, with ``size`` the number of points of
    the whole design. ``seed_per``: see :data:`SEED_PER` and :meth:`run`. ``streams`` (one
    integer per point, like ``points``, or None): see :meth:`run`. Reading a folder needs
    only this, so it never imports a model.
    """

    params: Mapping[str, list[Any]]
    points: Sequence[Mapping[str, Any]] | Mapping[int, Mapping[str, Any]] | None
    replications: int
    seed: int
    size: int | None = None
    seed_per: str = "run"
    streams: Sequence[int] | Mapping[int, int] | None = None

    @property
    def n_points(self) -> int:
        if self.size is not None:
            return self.size
        if self.points is not None:
            return len(self.points)
        return math.prod(len(v) for v in self.params.values())

    @property
    def n_runs(self) -> int:
        return self.n_points * self.replications

    def point(self, index: int) -> dict[str, Any]:
        """The parameters of design point ``index``."""
        if self.points is not None:
            merged = {k: v[0] for k, v in self.params.items()} | dict(self.points[index])
            return dict(sorted(merged.items()))
        out = {}
        for name, values in reversed(self.params.items()):
            index, k = divmod(index, len(values))
            out[name] = values[k]
        return dict(reversed(out.items()))

    def run(self, run_id: int) -> Run:
        """Run ``run_id`` of the design, with its seed; O(1), no other run is needed.

        The seed is child ``run_id`` of ``SeedSequence(seed)``, or child ``replication``
        with ``seed_per="replication"`` (every point of a replication gets the same seed).
        With :attr:`streams` it is child ``(child, stream)``, the point's stream second: two
        points share a seed only if they share a stream.
        """
        run_id = check_int("run_id", run_id, low=0, high=self.n_runs - 1)
        replication, index = divmod(run_id, self.n_points)
        child = replication if self.seed_per == "replication" else run_id
        key = (child,) if self.streams is None else (child, int(self.streams[index]))
        return Run(run_id, replication, run_seed(self.seed, *key), self.point(index))

    def runs(self) -> Iterator[Run]:
        """Every run of the design, in run-id order."""
        return (self.run(i) for i in range(self.n_runs))

    def only(self, run_ids: Sequence[int]) -> Design:
        """The same design holding only the points ``run_ids`` use: what one task needs
        (a task of a 100 000-point design carries its own points, not all of them)."""
        n = self.n_points
        points = {i: self.point(i) for i in sorted({r % n for r in run_ids})}
        streams = None if self.streams is None else {i: self.streams[i] for i in points}
        return Design(
            {}, points, self.replications, self.seed, size=n, seed_per=self.seed_per,
            streams=streams,
        )  # fmt: skip

    @classmethod
    def from_identity(cls, identity: Mapping[str, Any], replications: int) -> Design:
        """The design a stored identity describes, every value decoded exactly (ValueError
        if it is malformed or names a dataclass that is not registered)."""
        try:
            design, seed = identity["design"], identity["seed"]
            if design["kind"] == "points":
                params = {k: [decode(v)] for k, v in design["fixed"].items()}
                points = [{k: decode(v) for k, v in p.items()} for p in design["points"]]
            elif design["kind"] == "factorial":
                params = {k: decode(v) for k, v in design["params"].items()}
                points = None
            else:
                raise UsageError(f"unknown design kind {design['kind']!r:.40}")
            seed_per = identity.get("seed_per", "run")  # absent: a seed per run
            streams = identity.get("streams")  # absent: no streams
        except (KeyError, TypeError, AttributeError, IndexError) as exc:
            raise UsageError(f"the stored design is malformed ({type(exc).__name__})") from None
        replications = check_int("replications", replications, low=1)
        seed_per = check_choice("seed_per", seed_per, SEED_PER)
        streams = _check_streams(streams, points)
        return cls(
            params, points, replications, check_seed("seed", seed), seed_per=seed_per,
            streams=streams,
        )  # fmt: skip


@dataclass
class Sweep:
    """A replicated sweep: a full factorial design over ``params``, or the explicit design
    ``points``, each point run ``replications`` times.

    ``model`` is a Model class (importable by module path, for the parallel engines), an
    installed scenario name (``abm list``) or ``"package.module:ClassName"``. A value in
    ``params`` that is a list (or a range, or a 1-D array) is the list of values to sweep;
    anything else is held fixed. To hold a list-valued parameter fixed, wrap it in a list:
    ``{"payoff": [[[1, -1], [-1, 1]]]}``. With ``points`` (a sequence of dicts, one design
    point each, run in that order) ``params`` holds only fixed values.
    ``seed`` is the root seed; ``None`` draws fresh entropy, recorded so that the sweep can
    be repeated. ``seed_per="run"`` (the default) gives each run id its own seed;
    ``seed_per="replication"`` gives every point of replication ``r`` the same seed (common
    random numbers: points then differ by their parameters only). ``streams`` (with
    ``points``: one non-negative integer per point) gives points their own random streams
    (:meth:`Design.run`). ``max_steps`` is passed
    to ``model.run``. ``collect_steps`` and ``collect_agents`` also store every run's
    DataCollector model and agent rows.
    """

    model: type | str
    params: Mapping[str, Any] = field(default_factory=dict)
    replications: int = 1
    seed: int | None = None
    max_steps: int | None = None
    collect_steps: bool = False
    collect_agents: bool = False
    points: Sequence[Mapping[str, Any]] | None = None
    seed_per: str = "run"
    streams: Sequence[int] | None = None

    def __post_init__(self) -> None:
        self.replications = check_int("replications", self.replications, low=1)
        self.seed_per = check_choice("seed_per", self.seed_per, SEED_PER)
        if self.max_steps is not None:
            self.max_steps = check_int("max_steps", self.max_steps, low=1)
        if self.seed is None:
            self.seed = int(np.random.SeedSequence().entropy) % (MAX_SEED + 1)
        self.seed = check_seed("seed", self.seed)
        if not isinstance(self.params, Mapping):
            raise UsageError(f"params must be a dict; got {type(self.params).__name__}")
        reserved = RESERVED & set(self.params)
        if reserved:
            raise UsageError(
                f"{min(reserved)} is set for each run from the root seed; give seed= (--seed)"
            )
        self.params = {name: _as_values(name, v) for name, v in sorted(self.params.items())}
        check_parameters(self.model_cls, self.params)
        if self.points is not None:
            self.points = _check_points(self.points, self.params)
            for p in self.points:
                check_parameters(self.model_cls, p)
        self.streams = _check_streams(self.streams, self.points)
        if self.n_runs > MAX_RUNS:
            raise UsageError(
                f"the design has {self.n_runs} runs ({self.n_points} points x "
                f"{self.replications} replications); at most {MAX_RUNS}"
            )
        # the identity must exist for every value (ValueError naming it if not)
        self.identity()

    @functools.cached_property
    def model_cls(self) -> type:
        return resolve_model(self.model)

    @property
    def model_ref(self) -> str:
        cls = self.model_cls
        return f"{cls.__module__}:{cls.__qualname__}"

    @property
    def design(self) -> Design:
        """Which parameters and seed each run id gets (the sweep without its model)."""
        return Design(
            self.params, self.points, self.replications, self.seed, seed_per=self.seed_per,
            streams=self.streams,
        )  # fmt: skip

    @property
    def n_points(self) -> int:
        return self.design.n_points

    @property
    def n_runs(self) -> int:
        return self.design.n_runs

    @property
    def varied(self) -> list[str]:
        """The names of the parameters set per design point (the rest are fixed)."""
        names = set(self.params)
        return sorted(names | {k for p in self.points or () for k in p})

    def point(self, index: int) -> dict[str, Any]:
        """The parameters of design point ``index``."""
        return self.design.point(index)

    def run(self, run_id: int) -> Run:
        """Run ``run_id`` of the design, with its seed; O(1), no other run is needed."""
        return self.design.run(run_id)

    def runs(self) -> Iterator[Run]:
        """Every run of the design, in run-id order."""
        return self.design.runs()

    def identity(self) -> dict[str, Any]:
        """Everything that fixes what each run id means (replications aside: a sweep may
        grow by whole replications), as canonical JSON data."""
        design = design_identity(self.params, self.points)
        ident = {
            "format": FORMAT,
            "model": self.model_ref,
            "design": design,
            "seed": self.seed,
            "max_steps": self.max_steps,
            "collect_steps": bool(self.collect_steps),
            "collect_agents": bool(self.collect_agents),
        }
        if self.seed_per != "run":  # absent for a seed per run: older folders keep their digest
            ident["seed_per"] = self.seed_per
        if self.streams is not None:  # absent without streams: older folders keep their digest
            ident["streams"] = list(self.streams)
        return ident

    @property
    def digest(self) -> str:
        """SHA-256 of :meth:`identity`: equal for equal designs, different otherwise."""
        return digest(self.identity())

    def manifest(self) -> dict[str, Any]:
        """What ``sweep.json`` holds."""
        return {
            "format": FORMAT,
            "digest": self.digest,
            "identity": self.identity(),
            "replications": self.replications,
            "scenario": self.model if isinstance(self.model, str) else None,
            "layout": LAYOUT,
        }

    @classmethod
    def from_manifest(cls, m: Mapping[str, Any], model: type | str | None = None) -> Sweep:
        """The sweep a manifest describes, every parameter value decoded exactly.

        A manifest is data, never code: its design may name only registered dataclasses,
        and its model is taken from the installed scenarios by the stored scenario name.
        A sweep of a ``module:Class`` model needs the class (or its name) as ``model``;
        ``model`` must be the model the sweep ran.
        """
        try:
            ident = m["identity"]
            design = Design.from_identity(ident, m["replications"])
            options = {k: ident[k] for k in ("max_steps", "collect_steps", "collect_agents")}
        except (KeyError, TypeError) as exc:
            raise UsageError(
                f"the stored sweep is malformed ({type(exc).__name__}: {exc})"
            ) from None
        sweep = cls(
            model=_stored_model(m, model),
            params=design.params,
            replications=design.replications,
            seed=design.seed,
            points=design.points,
            seed_per=design.seed_per,
            streams=design.streams,
            **options,
        )
        renewed = renewed_identity(m["identity"])  # a field gained since: its default
        if sweep.digest != m.get("digest") and dumps(renewed) != dumps(sweep.identity()):
            diff = differences(renewed, sweep.identity()) or ["digest"]
            raise UsageError(f"the stored sweep cannot be rebuilt exactly ({diff[0]})")
        return sweep

    @classmethod
    def from_folder(cls, out: Any, model: type | str | None = None) -> Sweep:
        """The sweep stored in ``out/sweep.json`` (``model``: see :meth:`from_manifest`)."""
        m = read_manifest(out, required=True)
        if m["format"] != FORMAT:
            raise UsageError(
                f"{str(out)!r} was written in format {m['format']} (before sweep identities): "
                "its runs can be read (read_results), not re-run from it"
            )
        try:
            return cls.from_manifest(m, model)
        except ValueError as exc:
            raise SweepFolderError(f"{str(folder_path(out))!r}: {exc}") from None


def _stored_model(m: Mapping[str, Any], model: type | str | None) -> type | str:
    """The model of a stored sweep: ``model`` if given, else its installed scenario."""
    if model is not None:
        return model
    name = m.get("scenario")
    if isinstance(name, str) and name in scenario_names():
        return name  # through the installed entry points only
    ran = m["identity"].get("model")
    raise UsageError(
        f"its sweep ran the model {ran!r:.80}, not an installed scenario; a results folder "
        "is data and never names code to import: pass the class, e.g. "
        "Sweep.from_folder(out, model=ModelClass) or rerun(out, run_id, model=ModelClass)"
    )


def design_identity(
    params: Mapping[str, list[Any]], points: Sequence[Mapping[str, Any]] | None
) -> dict[str, Any]:
    """The ``design`` entry of an identity: the values, canonical (:mod:`~abm.sweep.codec`)."""
    if points is None:
        return {"kind": "factorial", "params": {k: canonical(v, k) for k, v in params.items()}}
    return {
        "kind": "points",
        "fixed": {k: canonical(v[0], k) for k, v in params.items()},
        "points": [
            {k: canonical(v, f"points[{i}].{k}") for k, v in sorted(p.items())}
            for i, p in enumerate(points)
        ],
    }


def renewed_identity(identity: Mapping[str, Any]) -> dict[str, Any]:
    """A stored identity with its values decoded and encoded again by the classes of
    today: equal to a sweep's identity exactly when they name the same values (a
    dataclass that gained a field with a default gets it). ValueError (one line naming
    the field) for a value today's classes refuse."""
    design = Design.from_identity(identity, 1)
    points = None if design.points is None else list(design.points)
    return dict(identity) | {"design": design_identity(design.params, points)}


def _as_values(name: str, v: Any) -> list[Any]:
    """A list (or range, or 1-D array) is the values to sweep; anything else is held fixed."""
    if isinstance(v, range) or (isinstance(v, np.ndarray) and v.ndim == 1):
        v = list(v) if isinstance(v, range) else v.tolist()
    if isinstance(v, list):
        if not v:
            raise UsageError(f"{name}: a swept parameter needs at least one value; got []")
        return list(v)
    return [v]


def _check_points(points: Any, params: Mapping[str, list[Any]]) -> list[dict[str, Any]]:
    if isinstance(points, Mapping | str) or not isinstance(points, Sequence):
        raise UsageError(f"points must be a list of dicts; got {type(points).__name__}")
    if not points:
        raise UsageError("points must hold at least one design point; got []")
    many = [k for k, v in params.items() if len(v) != 1]
    if many:
        raise UsageError(
            f"with points=, params holds fixed values only; {many[0]} has "
            f"{len(params[many[0]])} values (put them in the points)"
        )
    out = []
    for i, p in enumerate(points):
        if not isinstance(p, Mapping) or not all(isinstance(k, str) for k in p):
            raise UsageError(f"points[{i}] must be a dict of parameter values; got {p!r:.80}")
        both = sorted(set(p) & set(params))
        if both:
            raise UsageError(f"points[{i}] sets {both[0]}, which params holds fixed")
        reserved = sorted(RESERVED & set(p))
        if reserved:
            raise UsageError(f"points[{i}] sets {reserved[0]}; seeds come from the root seed")
        out.append(dict(sorted(p.items())))
    return out


def _check_streams(streams: Any, points: Sequence[Any] | None) -> list[int] | None:
    """``streams`` as a list of non-negative ints, one per point (None stays None)."""
    if streams is None:
        return None
    if points is None:
        raise UsageError("streams need an explicit list of points (points=)")
    if isinstance(streams, Mapping | str) or not isinstance(streams, Sequence | np.ndarray):
        raise UsageError(f"streams must be a list of integers; got {type(streams).__name__}")
    out = [check_int(f"streams[{i}]", s, low=0) for i, s in enumerate(streams)]
    if len(out) != len(points):
        raise UsageError(f"streams must hold one integer per point ({len(points)}); got {len(out)}")
    return out


def run_seed(root: int, run_id: int, *more: int) -> int:
    """The integer seed of run ``run_id``: child ``run_id`` of ``SeedSequence(root)``
    (``more``: the grandchild ``(run_id, *more)``, e.g. a point's random stream).

    ``SeedSequence(root, spawn_key=(i,))`` is exactly ``SeedSequence(root).spawn(n)[i]``,
    so a run's seed needs no other run. 63 bits, so it fits a Parquet int64.
    """
    child = np.random.SeedSequence(root, spawn_key=(run_id, *more))
    return int(child.generate_state(1, np.uint64)[0] >> np.uint64(1))
