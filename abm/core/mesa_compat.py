"""The one seam to Mesa's private names: everything else in the project calls these.

Mesa 3.5 has no public call to move its clock over steps run elsewhere (a compiled kernel),
to read its event list, or to derive a DataCollector's agent records; the functions here do
it through the private names each docstring lists, and say which public API would replace
it. Tested with Mesa ``MESA_TESTED`` (3.5.1 installed; tests/abm/test_mesa_compat.py);
tests/test_mesa_seam.py fails on a Mesa private name used anywhere else. See docs/mesa-seam.md.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import mesa

#: The Mesa versions these functions are tested against (the ``mesa`` pin in pyproject.toml).
MESA_TESTED = ">=3.5.1,<3.6"


# ---- the clock: the model's own step schedule ----------------------------------------------
def mesa_step(model: mesa.Model) -> None:
    """One step through Mesa's event loop: what ``model.step()`` is before a model replaces it
    (the clock to ``time + 1``, every event due on the way, the model's step among them).

    Private: ``Model._wrapped_step``. Public replacement: ``model.run_for(1)`` (the same loop,
    but a model that overrides ``run_for`` changes it)."""
    model._wrapped_step()


def user_step(model: mesa.Model) -> Callable[[], None]:
    """The model's own ``step`` (as Mesa keeps it once it wraps ``model.step``).

    Private: ``Model._user_step``. Public replacement: none (``type(model).step`` is the
    class's, not one replaced on the instance before ``Model.__init__``)."""
    return model._user_step


def pause_steps(model: mesa.Model) -> None:
    """Take the model's next step off the event list (steps run elsewhere meanwhile).

    Private: ``Model._default_schedule`` (its public ``pause``). Public replacement: a
    handle on the model's step generator (Mesa has none)."""
    model._default_schedule.pause()


def resume_steps(model: mesa.Model, steps_run: int = 0) -> None:
    """Put the model's next step back on the event list, at ``time + 1``, counting the
    ``steps_run`` steps run elsewhere since :func:`pause_steps` as the generator's own.

    Private: ``Model._default_schedule``, ``EventGenerator._execution_count``. Public
    replacement: a way to advance the step generator's count (Mesa has none)."""
    schedule = model._default_schedule
    schedule._execution_count += steps_run
    schedule.resume()


def advance_clock(model: mesa.Model, k: int) -> None:
    """Move Mesa's clock over ``k`` steps run elsewhere (a compiled kernel): ``steps`` and
    ``time`` advance by ``k``, the step generator counts them, and the next step is due at
    the new ``time + 1``, as ``k`` calls of ``model.step()`` leave them.

    Private: as :func:`pause_steps` and :func:`resume_steps`. Public replacement: an
    "advance the clock by k" call on the Model (Mesa has none)."""
    pause_steps(model)
    model.steps += k
    model.time += k
    resume_steps(model, k)


def steps_paused(model: mesa.Model) -> bool:
    """True while :func:`pause_steps` holds the model's step off the event list.

    Private: ``Model._default_schedule``, ``EventGenerator._paused``. Public replacement:
    none."""
    return model._default_schedule._paused


def steps_active(model: mesa.Model) -> bool:
    """True while the model's step generator is active (paused or not).

    Private: ``Model._default_schedule`` (its public ``is_active``). Public replacement:
    none."""
    return model._default_schedule.is_active


def next_step_time(model: mesa.Model) -> float | None:
    """When the model's next step is due (None while paused or stopped).

    Private: ``Model._default_schedule`` (its public ``next_scheduled_time``). Public
    replacement: none."""
    return model._default_schedule.next_scheduled_time


def steps_executed(model: mesa.Model) -> int:
    """Steps the model's step generator counts as run (:func:`advance_clock` included).

    Private: ``Model._default_schedule`` (its public ``execution_count``). Public
    replacement: none (``model.steps`` counts the same when nothing moves it by hand)."""
    return model._default_schedule.execution_count


# ---- the event list ----------------------------------------------------------------------
def count_events(model: mesa.Model) -> int:
    """Events on the model's event list, not cancelled (the next step among them).

    Private: ``Model._event_list`` (its public ``__len__``). Public replacement: none
    (``mesa.experimental.devs`` simulators expose theirs; Model does not)."""
    return len(model._event_list)


def count_generators(model: mesa.Model) -> int:
    """Active recurring event generators on the model (its own step generator among them).

    Private: ``Model._event_generators``. Public replacement: none."""
    return len(model._event_generators)


def only_steps_pending(model: mesa.Model) -> bool:
    """True when the model's next step, due at ``time + 1``, is the only event pending:
    ``k`` steps may then run elsewhere and :func:`advance_clock` stand for them.

    Private: ``Model._default_schedule``, ``EventGenerator._current_event``,
    ``Model._event_list``. Public replacement: none."""
    event = model._default_schedule._current_event
    return (
        event is not None
        and not event.CANCELED
        and event.time == model.time + 1
        and len(model._event_list) == 1
    )


class BeforeEventLoop:
    """Mixin for a Model (listed before it): :meth:`before_event_loop` runs each time Mesa's
    event loop is about to move the clock (``step()``, ``run_for``, ``run_until``, a
    simulator), for a model that owes the event list events it holds back meanwhile.

    Private: overrides ``Model._advance_time``. Public replacement: a hook or signal on the
    Model before it advances time (Mesa has none)."""

    def before_event_loop(self) -> None:
        """Called before Mesa's event loop runs (nothing by default)."""

    def _advance_time(self, until: float) -> None:
        self.before_event_loop()
        super()._advance_time(until)  # type: ignore[misc]


# ---- the DataCollector -------------------------------------------------------------------
class DerivedRecordsCollector(mesa.DataCollector):
    """A DataCollector whose agent records a subclass derives (from arrays, say) in
    :meth:`agent_records`, instead of storing one list per collection; Mesa's own readers
    (``get_agent_vars_dataframe``, ``mesa.batch_run``) read them as they always did.

    Private: overrides ``DataCollector._agent_records`` (Mesa assigns ``{}`` in ``__init__``;
    anything else is refused). Public replacement: none (a DataCollector whose storage a
    subclass provides; Mesa 3.5's experimental ``DataRegistry`` may become that)."""

    def agent_records(self) -> dict[float, list[tuple]]:
        """Mesa's ``{time: [(time, unique_id, value, ...) per agent]}``."""
        raise NotImplementedError

    @property
    def _agent_records(self) -> dict[float, list[tuple]]:
        return self.agent_records()

    @_agent_records.setter
    def _agent_records(self, value: dict) -> None:
        if value:
            raise AttributeError(f"{type(self).__name__}'s agent records are derived, not set")


def agent_records(collector: mesa.DataCollector) -> dict[float, list[tuple]]:
    """A DataCollector's agent records, ``{time: [(time, unique_id, value, ...) per agent]}``
    (the later collection's at a time collected twice).

    Private: ``DataCollector._agent_records``. Public replacement: a public read of the
    records (``get_agent_vars_dataframe`` holds the same values as a frame)."""
    return collector._agent_records


def collection_times(collector: Any) -> list[float] | None:
    """The ``model.time`` of each collection, in order: Mesa's own list (a collector that
    records collections itself appends to it); None for a collector that keeps none.

    Private: ``DataCollector._collection_steps``. Public replacement: none (the model frame's
    index counts collections, not their times)."""
    return getattr(collector, "_collection_steps", None)


# ---- spaces (mesa.discrete_space) ---------------------------------------------------------
def space_cells(space: Any) -> dict[Any, Any]:
    """A discrete space's cells by coordinate (a Network's: by node), in Mesa's order; empty
    for a space without cells.

    Private: ``DiscreteSpace._cells``. Public replacement: ``{c.coordinate: c for c in
    space.all_cells}`` (the same cells, through a CellCollection built per call)."""
    return getattr(space, "_cells", None) or {}


def given_position(cell: Any) -> Any | None:
    """The physical position a cell was given (a Network's layout), None if none was.

    Private: ``Cell._position``. Public replacement: none (``cell.position`` falls back to
    the coordinate, so a position given cannot be told from one made up)."""
    return getattr(cell, "_position", None)


def property_layers(space: Any) -> dict[str, Any] | None:
    """A discrete space's property layers by name (Mesa's own ``"empty"`` among them), None
    for a space without them.

    Private: ``HasPropertyLayers._mesa_property_layers``. Public replacement: the
    ``property_layers`` attribute DiscreteSpace's docstring lists (not defined in 3.5.1)."""
    return getattr(space, "_mesa_property_layers", None)


# ---- scenarios (mesa.experimental.scenarios) ---------------------------------------------
def scenario_defaults(scenario_cls: type) -> dict[str, Any]:
    """The defaults a ``mesa.experimental.scenarios.Scenario`` subclass declares.

    Private: ``Scenario._scenario_defaults``. Public replacement: none (``dict(scenario)``
    of an instance holds them with ``rng`` and any overrides)."""
    return scenario_cls._scenario_defaults
