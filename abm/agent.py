"""The personality-trait agent: a Mesa Agent that carries a trait vector (eq. 1).

It composes with Mesa's own agents by cooperative inheritance: put it first,
``class Robot(PersonalityAgent, ContinuousSpaceAgent)``, and call
``super().__init__(space, model, traits=..., trait_names=...)``.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from types import MappingProxyType
from typing import Any

import mesa
import numpy as np

from abm.traits import check_finite, normalize_traits

#: A normalised trait vector whose sum is within this of 1 is stored as given, so that a
#: law's already renormalised output (eq. 4) is not divided a second time.
SIMPLEX_TOL = 1e-12


def _trait_property(index: int, name: str) -> property:
    def fget(self: PersonalityAgent) -> float:
        return float(self._traits[index])

    def fset(self: PersonalityAgent, value: float) -> None:
        self.set_trait(name, value)

    return property(fget, fset, doc=f"The {name!r} trait (writing it renormalises if normalised).")


@functools.lru_cache(maxsize=256)
def _index_of_names(names: tuple[str, ...]) -> Mapping[str, int]:
    """``{name: position}`` of a tuple of trait names, shared by the agents that have it."""
    return MappingProxyType({name: i for i, name in enumerate(names)})


class PersonalityAgent(mesa.Agent):
    """A Mesa Agent whose behaviour is weighed by named personality traits (eq. 1).

    Keyword arguments (everything else goes up the MRO to the Mesa agent class it is
    combined with, e.g. ``space, model`` for ``ContinuousSpaceAgent``):

    ``traits``
        a float vector, one entry per trait name. Optional when the class declares
        ``trait_names``: the agent then starts at the uniform vector (1/n each).
    ``trait_names``
        names of the traits; a class attribute by default. Names declared on the class
        become attributes (``robot.courage``) for reading and writing; names given to
        the constructor are readable as attributes too.
    ``normalized``
        keep the traits on the simplex (eq. 4): every write is clipped at zero and
        renormalised.

    ``agent.traits`` is a read-only view: ``agent.traits[0] = 5`` raises ValueError.
    Write the whole vector (``agent.traits = v``, :meth:`set_traits`), one trait
    (``agent.courage = 0.4``, :meth:`set_trait`) or apply an adaptation law
    (:meth:`adapt`); all of these keep a normalised agent normalised.

    Scenarios that keep a whole swarm's traits in one ``(N, n)`` array hand each agent
    a row of it with :meth:`bind_traits`; the model then owns that array and updates it
    with a law's vectorised :meth:`~abm.laws.AdaptationLaw.update`.

    The last action, reward and utility are plain attributes (``last_action``,
    ``last_reward``, ``last_utility``) for a DataCollector's agent reporters.
    """

    trait_names: tuple[str, ...] = ()

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        names = cls.__dict__.get("trait_names")
        if names is None:
            return
        cls.trait_names = tuple(names)
        for i, name in enumerate(cls.trait_names):
            if not name.isidentifier():
                continue
            existing = getattr(cls, name, None)
            is_trait = isinstance(existing, property) and hasattr(existing.fget, "_is_trait")
            if existing is not None and not is_trait:
                raise TypeError(
                    f"trait name {name!r} of {cls.__name__} clashes with an attribute of the "
                    "class; rename the trait or the attribute"
                )
            prop = _trait_property(i, name)
            prop.fget._is_trait = True  # type: ignore[attr-defined]
            setattr(cls, name, prop)

    def __init__(
        self,
        *args: Any,
        traits: Sequence[float] | np.ndarray | None = None,
        trait_names: Sequence[str] | None = None,
        normalized: bool = False,
        **kwargs: Any,
    ) -> None:
        if traits is None and len(args) == 2 and isinstance(args[0], mesa.Model):
            mro = type(self).__mro__
            if mro[mro.index(PersonalityAgent) + 1] is mesa.Agent:
                # Round-1 form PersonalityAgent.__init__(self, model, traits), where the
                # next class (mesa.Agent) could take no second argument: still accepted.
                args, traits = args[:1], args[1]
        super().__init__(*args, **kwargs)
        if trait_names is not None:
            self.trait_names = tuple(trait_names)
        if traits is None:
            if not self.trait_names:
                raise ValueError("traits must be given when the class declares no trait_names")
            traits = np.full(len(self.trait_names), 1.0 / len(self.trait_names))
        arr = np.asarray(traits, dtype=float)
        if arr.ndim != 1:
            raise ValueError(f"traits must be a 1-D vector; got shape {arr.shape}")
        if self.trait_names and len(self.trait_names) != arr.shape[0]:
            raise ValueError(
                f"traits must have one value per trait name {self.trait_names}; "
                f"got {arr.shape[0]} values"
            )
        if not self.trait_names:
            self.trait_names = tuple(f"trait_{i + 1}" for i in range(arr.shape[0]))
        check_finite(arr, self._whose_traits(), self.trait_names)
        self._trait_index = _index_of_names(self.trait_names)
        self.normalized = normalized
        self._traits = normalize_traits(arr) if normalized else arr.copy()
        self.last_action: int | None = None
        self.last_reward: float | None = None
        self.last_utility: float | None = None

    def __getattr__(self, name: str) -> Any:
        # Only reached when normal lookup fails: traits named in the constructor.
        index = self.__dict__.get("_trait_index", {}).get(name)
        if index is None:
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")
        return float(self.__dict__["_traits"][index])

    # -- reading -----------------------------------------------------------------------
    @property
    def traits(self) -> np.ndarray:
        """The trait vector, as a read-only view (write with ``traits =`` or a law)."""
        view = self._traits.view()
        view.flags.writeable = False
        return view

    @traits.setter
    def traits(self, value: np.ndarray) -> None:
        self.set_traits(value)

    def trait(self, name: str) -> float:
        """The value of one trait by name."""
        return float(self._traits[self._index_of(name)])

    @property
    def dominant_trait(self) -> str:
        """The name of the largest trait (the first one on ties)."""
        return self.trait_names[int(np.argmax(self._traits))]

    def trait_dict(self) -> dict[str, float]:
        """The traits as ``{name: value}``."""
        return {n: float(v) for n, v in zip(self.trait_names, self._traits, strict=True)}

    # -- writing -----------------------------------------------------------------------
    def set_traits(self, value: np.ndarray) -> None:
        """Replace the traits in place (normalising per eq. 4 if the agent is normalised).

        A normalised agent given a vector already on the simplex (non-negative, sum
        within :data:`SIMPLEX_TOL` of 1) stores it unchanged. NaN or infinite values are
        refused with a ValueError naming the trait; the traits then stay as they were.
        """
        value = np.asarray(value, dtype=float)
        if value.shape != self._traits.shape:
            raise ValueError(f"traits must have shape {self._traits.shape}; got {value.shape}")
        check_finite(value, self._whose_traits(), self.trait_names)
        if self.normalized and not (
            np.all(value >= 0) and abs(float(value.sum()) - 1.0) <= SIMPLEX_TOL
        ):
            value = normalize_traits(value)
        self._traits[...] = value

    def set_trait(self, name: str, value: float) -> None:
        """Set one trait; a normalised agent then renormalises the whole vector (eq. 4)."""
        new = self._traits.copy()
        new[self._index_of(name)] = value
        self.set_traits(new)

    def adapt(self, law: Any, reward: np.ndarray, **kwargs: Any) -> None:
        """Apply an adaptation law (:mod:`abm.laws`) to this agent's traits with ``reward``.

        A law refusing the reward (NaN or infinite) raises a ValueError naming the law
        and this agent; the traits stay as they were.
        """
        try:
            new = law.step(self._traits, reward, **kwargs)
        except ValueError as exc:
            raise ValueError(f"agent {self.unique_id}: {exc}") from None
        self.set_traits(new)

    def bind_traits(self, row: np.ndarray) -> None:
        """Make the agent's traits a view of ``row`` (e.g. a row of a swarm-wide array).

        The current traits are copied into ``row``; from then on the agent reads the
        shared array, and whoever owns it (the model) may update it in place.
        """
        if row.shape != self._traits.shape:
            raise ValueError(f"trait row must have shape {self._traits.shape}; got {row.shape}")
        row[...] = self._traits
        self._traits = row

    def _whose_traits(self) -> str:
        return f"the traits of {type(self).__name__} {getattr(self, 'unique_id', '?')}"

    def _index_of(self, name: str) -> int:
        try:
            return self._trait_index[name]
        except KeyError:
            raise ValueError(
                f"trait name must be one of {self.trait_names}; got {name!r}"
            ) from None
