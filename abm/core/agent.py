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

from abm.core.traits import check_finite, normalize_traits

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


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


class _CheckedRows(np.ndarray):
    """Rows of a trait matrix that :meth:`PersonalityAgent.trait_matrix` checked (what
    ``create_agents`` hands each agent as its ``traits``). Arithmetic on them gives plain
    arrays, which a constructor checks again."""

    def __array_wrap__(
        self, array: np.ndarray, context: Any = None, return_scalar: bool = False
    ) -> Any:
        result = array.view(np.ndarray)
        return result[()] if return_scalar else result


#: What a pickled agent keeps for traits that are its row of ``agent.swarm.traits``.
_SWARM_ROW = "<the agent's row of swarm.traits>"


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

    Many agents at once: :meth:`create_agents` (Mesa's, with ``traits`` one ``(n, k)``
    matrix checked once for all rows), or :meth:`trait_matrix` to check a swarm's array
    once and ``trait_row=`` to hand each agent its row (a view, neither copied nor checked
    again).

    The last action, reward and utility are plain attributes (``last_action``,
    ``last_reward``, ``last_utility``) for a DataCollector's agent reporters.
    """

    trait_names: tuple[str, ...] = ()
    #: Class defaults, so that an agent sets only what differs (a bulk-made swarm of
    #: agents pays no per-agent attribute for them).
    normalized: bool = False
    last_action: int | None = None
    last_reward: float | None = None
    last_utility: float | None = None
    _trait_index: Mapping[str, int] = MappingProxyType({})

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        names = cls.__dict__.get("trait_names")
        if names is None:
            return
        cls.trait_names = tuple(names)
        cls._trait_index = _index_of_names(cls.trait_names)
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
        trait_row: np.ndarray | None = None,
        **kwargs: Any,
    ) -> None:
        if type(traits) is _CheckedRows:  # a row of the matrix create_agents checked
            trait_row, traits = traits.view(np.ndarray), None
            if normalized:  # (asked for by the class itself: a row at a time, eq. 4)
                trait_row[...] = normalize_traits(trait_row)
        if trait_row is not None:  # a row of a matrix checked once
            super().__init__(*args, **kwargs)
            if (
                traits is not None
                or trait_names is not None
                or trait_row.shape != (len(self.trait_names),)
            ):
                self._bind_checked_row(trait_row, traits, trait_names, normalized)
            else:  # (the common case inline: made in bulk, class trait names)
                self._traits = trait_row
                if normalized:
                    self.normalized = True
            return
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
        if trait_names is not None or "trait_names" in self.__dict__:
            self._trait_index = _index_of_names(self.trait_names)
        if normalized:
            self.normalized = True
        self._traits = normalize_traits(arr) if normalized else arr.copy()

    def _bind_checked_row(
        self,
        row: np.ndarray,
        traits: Any,
        trait_names: Sequence[str] | None,
        normalized: bool,
    ) -> None:
        """The ``trait_row=`` form of ``__init__``: the traits are ``row`` itself."""
        if traits is not None:
            raise ValueError("give traits or trait_row, not both")
        if trait_names is not None or (not self.trait_names and row.ndim == 1):
            # the names given, or named as the constructor names them
            self.trait_names = tuple(trait_names or (f"trait_{i + 1}" for i in range(len(row))))
            self._trait_index = _index_of_names(self.trait_names)
        if row.shape != (len(self.trait_names),):
            raise ValueError(
                f"trait_row must have one value per trait name {self.trait_names}; "
                f"got shape {row.shape}"
            )
        if normalized:
            self.normalized = True
        self._traits = row

    @classmethod
    def trait_matrix(
        cls,
        traits: Sequence[Sequence[float]] | np.ndarray,
        n: int,
        *,
        trait_names: Sequence[str] | None = None,
        normalized: bool = False,
    ) -> np.ndarray:
        """The traits of ``n`` agents of this class as one new checked ``(n, k)`` array.

        ``traits`` is one row per agent, or one vector that every agent starts from. The
        checks are those of the constructor, made once for all rows (one numpy pass):
        one value per trait name, finite (the message names the row and the trait), and
        each row normalised (eq. 4) when ``normalized``. Hand row ``i`` to agent ``i``
        with ``trait_row=``, as :meth:`create_agents` does.
        """
        names = tuple(trait_names) if trait_names is not None else cls.trait_names
        wanted = f"traits must be one vector or one row per agent ({n} rows) of numbers"
        try:
            arr = np.asarray(traits, dtype=float)
        except (TypeError, ValueError):  # ragged rows, strings
            raise ValueError(f"{wanted}; got {_short(traits)}") from None
        if arr.ndim == 1:
            arr = np.broadcast_to(arr, (n, arr.shape[0]))
        if arr.ndim != 2 or arr.shape[0] != n:
            raise ValueError(f"{wanted}; got shape {arr.shape}")
        if names and len(names) != arr.shape[1]:
            raise ValueError(
                f"traits must have one value per trait name {names}; got {arr.shape[1]} values"
            )
        if not names:  # named as the constructor names them
            names = tuple(f"trait_{i + 1}" for i in range(arr.shape[1]))
        check_finite(arr, f"the traits of {cls.__name__} agents", names)
        return normalize_traits(arr) if normalized else arr.copy()

    @classmethod
    def create_agents(cls, model: mesa.Model, n: int, *args: Any, **kwargs: Any) -> Any:
        """Mesa's ``Agent.create_agents``, with ``traits`` one matrix checked once.

        ``traits`` (one row per agent, or one vector for all) goes through
        :meth:`trait_matrix` once; each agent's ``traits`` is then its row of that new
        matrix, which the constructor keeps (a view: no second check, no copy; normalised
        in place if the agent is ``normalized``), also through a subclass's own
        ``__init__`` that passes ``traits`` on. The other arguments are Mesa's (a
        sequence of length ``n`` gives one item per agent).
        """
        traits = kwargs.get("traits")
        if traits is not None:
            matrix = cls.trait_matrix(traits, n, trait_names=kwargs.get("trait_names"))
            kwargs["traits"] = matrix.view(_CheckedRows)
        return super().create_agents(model, n, *args, **kwargs)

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

    def __getstate__(self) -> Any:
        state = super().__getstate__()  # the __dict__, or (__dict__, slots) with __slots__
        if self._is_swarm_row():  # numpy pickles a view as an array of its own
            attrs = {**(state[0] if isinstance(state, tuple) else state), "_traits": _SWARM_ROW}
            state = (attrs, state[1]) if isinstance(state, tuple) else attrs
        return state

    def __setstate__(self, state: Any) -> None:
        attrs, slots = state if isinstance(state, tuple) else (state, None)
        self.__dict__.update(attrs or {})
        for name, value in (slots or {}).items():
            setattr(self, name, value)
        traits = self.__dict__.get("_traits")
        if isinstance(traits, str) and traits == _SWARM_ROW:  # viewed again in the loaded swarm
            self._traits = self.swarm.traits[self.index]

    def _is_swarm_row(self) -> bool:
        """Whether the traits are the agent's row of ``swarm.traits`` (``agent.swarm`` and
        ``agent.index``: :meth:`abm.arrays.SwarmArrays.bind`, or a scenario's own swarm)."""
        swarm, index = self.__dict__.get("swarm"), self.__dict__.get("index")
        traits = getattr(swarm, "traits", None) if swarm is not None else None
        if not isinstance(traits, np.ndarray) or not isinstance(index, int):
            return False
        row = traits[index]
        return (
            row.shape == self._traits.shape
            and row.__array_interface__["data"][0] == self._traits.__array_interface__["data"][0]
            and row.strides == self._traits.strides
        )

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
