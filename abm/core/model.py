"""The contract every scenario model keeps, so that the command line, the sweeps and the
report can drive any of them without knowing which one it is."""

from __future__ import annotations

import functools
from typing import Any

import mesa

from abm.core.errors import ModelError, UsageError, interrupt_within
from abm.core.validation import check_rng


class ScenarioModel(mesa.Model):
    """A Mesa Model with a run-to-completion loop and a flat end-of-run summary.

    Subclasses take keyword parameters plus ``rng`` (passed to ``mesa.Model``), set
    ``self.running = False`` when they are done, and implement :meth:`metrics`.
    """

    #: Steps after which :meth:`run` stops even if the model is still running.
    default_max_steps: int = 10_000

    def __init__(self, *args: Any, rng: Any = None, **kwargs: Any) -> None:
        # Checked once for every model. Mesa hands an integer rng to random.Random, which
        # refuses numpy integers (a seed read back from a Parquet table): check_rng makes
        # every seed a Python int.
        super().__init__(*args, rng=check_rng(rng), **kwargs)

    def metrics(self) -> dict[str, Any]:
        """End-of-run results as one flat ``{name: scalar}`` dict (one row of a sweep)."""
        raise NotImplementedError

    def run(self, max_steps: int | None = None) -> dict[str, Any]:
        """Step until ``running`` is False or ``max_steps`` steps; return :meth:`metrics`."""
        limit = self.default_max_steps if max_steps is None else max_steps
        while self.running and self.steps < limit:
            self.step()
        return self.metrics()


#: Steps a plain ``mesa.Model`` runs at most when none are given: ``mesa.batch_run``'s default.
PLAIN_MAX_STEPS = 1000


def is_model_class(obj: Any) -> bool:
    """True for a class this framework can run: a ``mesa.Model`` subclass (run as
    ``mesa.batch_run`` runs it) or any class with a ``run()`` method (a ScenarioModel)."""
    return isinstance(obj, type) and (
        issubclass(obj, mesa.Model) or callable(getattr(obj, "run", None))
    )


def is_plain(model_cls: type) -> bool:
    """True for a model without this framework's ``run()`` / ``metrics()`` contract."""
    return not (
        callable(getattr(model_cls, "run", None)) and callable(getattr(model_cls, "metrics", None))
    )


@functools.lru_cache(maxsize=256)
def scenario_type(model_cls: type) -> type | None:
    """The ``mesa.experimental.scenarios.Scenario`` subclass a model takes its parameters
    by (Mesa 3.5's own examples: ``__init__(self, scenario=None)``), or None.

    Read from the ``scenario`` parameter's annotation, else from the scenario a model built
    with no arguments makes for itself (one unseeded probe, cached per class).
    """
    import inspect
    import typing

    from mesa.experimental.scenarios import Scenario

    params = inspect.signature(model_cls.__init__).parameters
    if "scenario" not in params or not is_plain(model_cls):
        return None
    try:
        hint = typing.get_type_hints(model_cls.__init__).get("scenario")
    except Exception:  # an annotation that does not resolve: fall back to the probe
        hint = None
    for candidate in (hint, *typing.get_args(hint)):
        if isinstance(candidate, type) and issubclass(candidate, Scenario):
            if candidate is not Scenario:
                return candidate
    try:
        made = type(model_cls().scenario)
    except Exception:
        return None
    return made if made is not Scenario else None


@functools.lru_cache(maxsize=256)
def seed_keyword(model_cls: type) -> str:
    """The keyword a model takes its seed by: ``rng`` (Mesa 3.5's), else ``seed`` (Mesa's
    older tutorials write ``__init__(self, ..., seed=None)``); ValueError if neither."""
    import inspect

    params = inspect.signature(model_cls.__init__).parameters
    if "rng" in params or any(p.kind is p.VAR_KEYWORD for p in params.values()):
        return "rng"
    if "seed" in params:
        return "seed"
    raise UsageError(
        f"{model_cls.__name__}.__init__ takes neither rng= nor seed=, so its runs cannot be "
        "seeded: give it rng=None and pass it to super().__init__(rng=rng)"
    )


def build_model(model_cls: type, params: dict[str, Any], seed: Any) -> Any:
    """``model_cls(**params, rng=seed)``, or ``seed=seed`` for a model that takes that, or
    ``scenario=Scenario(rng=seed, **params)`` for one that takes a Mesa Scenario.

    A :class:`~abm.errors.UsageError` the model's checks raise (a value out of range)
    passes through; any other exception comes out as a :class:`~abm.errors.ModelError`
    naming the model (its ``__cause__`` the original)."""
    kind = scenario_type(model_cls)
    keyword = seed_keyword(model_cls) if kind is None else "rng"
    try:
        if kind is not None:
            return model_cls(scenario=kind(rng=seed, **params))
        return model_cls(**params, **{keyword: seed})
    except UsageError:  # a parameter value the model's checks refuse: what the user typed
        raise
    except Exception as exc:
        if (interrupt := interrupt_within(exc)) is not None:  # Ctrl+C inside an import
            raise interrupt from exc
        raise ModelError(model_cls.__name__, None, exc) from exc


def run_model(model: Any, max_steps: int | None = None) -> dict[str, Any]:
    """Run ``model`` to its end and return its metrics (one flat dict, a sweep's row).

    A model with this framework's contract runs its own ``run(max_steps)``. A plain
    ``mesa.Model`` runs as ``mesa.batch_run`` (Mesa 3.5.1, ``batchrunner._model_run_func``)
    runs it: ``step()`` while ``running`` is True and ``model.steps < max_steps`` (default
    :data:`PLAIN_MAX_STEPS`, batch_run's 1000), so ``max_steps`` is the number of steps, as
    in batch_run; its metrics are :func:`plain_metrics`, the model variables of the row
    ``batch_run(..., data_collection_period=-1)`` returns for the same seed. Deliberate
    differences, all about what batch_run cannot do or would warn about:

    - a model without a DataCollector (batch_run raises AttributeError), or whose
      collector holds no model variable (batch_run returns one row per agent, or none at
      all), gets ``{"steps": model.steps}``, so every run has a row;
    - agent reporters are not metrics (batch_run repeats the model's values on one row
      per agent): they are the run's frames (``abm run --out``, ``abm sweep
      --collect-agents``);
    - a model whose ``__init__`` takes both ``rng`` and ``seed`` is seeded by ``rng``
      (batch_run passes ``seed``, which Mesa 3.5 deprecates); see :func:`seed_keyword`.

    An exception the model raises comes out as a :class:`~abm.errors.ModelError` naming
    the model and its ``steps`` counter then (its ``__cause__`` the original).
    """
    try:
        if not is_plain(type(model)) or not isinstance(model, mesa.Model):
            return model.run(max_steps=max_steps)
        limit = PLAIN_MAX_STEPS if max_steps is None else max_steps
        while model.running and model.steps < limit:
            model.step()
        return plain_metrics(model)
    except Exception as exc:  # a check failing inside a step is the model's error too
        if (interrupt := interrupt_within(exc)) is not None:  # Ctrl+C inside an import
            raise interrupt from exc
        raise ModelError(type(model).__name__, getattr(model, "steps", 0), exc) from exc


def plain_metrics(model: Any) -> dict[str, Any]:
    """A plain model's metrics: each DataCollector model variable at the last
    ``collect()`` (batch_run's "end" with ``data_collection_period=-1``), or
    ``{"steps": model.steps}`` when it has none (no DataCollector, no model reporter, or
    nothing collected yet)."""
    dc = getattr(model, "datacollector", None)
    variables = getattr(dc, "model_vars", None) or {}
    metrics = {name: values[-1] for name, values in variables.items() if len(values)}
    return metrics or {"steps": model.steps}
