"""The personality-trait agent: a Mesa Agent that carries a trait vector (eq. 1)."""

from __future__ import annotations

from collections.abc import Sequence

import mesa
import numpy as np

from abm.traits import normalize_traits


class PersonalityAgent(mesa.Agent):
    """A Mesa Agent whose behaviour is weighed by named personality traits (eq. 1).

    ``traits`` is a float vector, one entry per name in ``trait_names``. Scenarios that
    keep a whole swarm's traits in one ``(N, n)`` array may hand each agent a row view
    of it: the agent then reads and writes the shared array in place.

    The last action, reward and utility are kept as plain attributes
    (``last_action``, ``last_reward``, ``last_utility``) so that a DataCollector's
    agent reporters can read them by name; the full history lives in the collector.
    """

    trait_names: tuple[str, ...] = ()

    def __init__(
        self,
        model: mesa.Model,
        traits: Sequence[float] | np.ndarray,
        *,
        trait_names: Sequence[str] | None = None,
        normalized: bool = False,
    ) -> None:
        super().__init__(model)
        if trait_names is not None:
            self.trait_names = tuple(trait_names)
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
        self.normalized = normalized
        self._traits = normalize_traits(arr) if normalized else arr.copy()
        self.last_action: int | None = None
        self.last_reward: float | None = None
        self.last_utility: float | None = None

    @property
    def traits(self) -> np.ndarray:
        """The trait vector (a live array: write through :meth:`set_traits`)."""
        return self._traits

    @traits.setter
    def traits(self, value: np.ndarray) -> None:
        self.set_traits(value)

    def set_traits(self, value: np.ndarray) -> None:
        """Replace the traits in place (normalising per eq. 4 if the agent is normalised)."""
        value = np.asarray(value, dtype=float)
        if value.shape != self._traits.shape:
            raise ValueError(f"traits must have shape {self._traits.shape}; got {value.shape}")
        self._traits[...] = normalize_traits(value) if self.normalized else value

    def bind_traits(self, row: np.ndarray) -> None:
        """Make the agent's traits a view of ``row`` (e.g. a row of a swarm-wide array)."""
        if row.shape != self._traits.shape:
            raise ValueError(f"trait row must have shape {self._traits.shape}; got {row.shape}")
        row[...] = self._traits
        self._traits = row

    def trait(self, name: str) -> float:
        """The value of one trait by name."""
        try:
            return float(self._traits[self.trait_names.index(name)])
        except ValueError:
            raise ValueError(
                f"trait name must be one of {self.trait_names}; got {name!r}"
            ) from None

    @property
    def dominant_trait(self) -> str:
        """The name of the largest trait (the first one on ties)."""
        return self.trait_names[int(np.argmax(self._traits))]

    def trait_dict(self) -> dict[str, float]:
        """The traits as ``{name: value}``."""
        return {n: float(v) for n, v in zip(self.trait_names, self._traits, strict=True)}
