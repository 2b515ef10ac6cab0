"""Scenario discovery through the ``abm.scenarios`` entry-point group, the one resolver
of a model named by the user, and the allow-list of parameter dataclasses.

The framework never imports a scenario module by name: each scenario package
advertises its Model class in ``pyproject.toml``, and this registry loads it on demand.
A model that is not registered is named ``package.module:Class``; the module is imported
from ``sys.path`` and, failing that, from the current working directory (appended to the
end of ``sys.path``, so installed packages always win over a file of the same name).
Only a name the user typed (or passed) is resolved that way, never one read from a file.

A frozen dataclass that a scenario takes as a parameter value (such as the tracking
model's ``Reading``) joins :func:`register_dataclass` in its own module; a sweep's stored
identity may name only such classes (see docs/results-folder.md: a folder is data).
"""

from __future__ import annotations

import enum
import inspect
import os
import sys
from importlib import import_module
from importlib.metadata import entry_points
from typing import Any

from abm.core.errors import UsageError

GROUP = "abm.scenarios"
#: Parameters a scenario takes that are not model parameters a user sets by name.
RESERVED = frozenset({"rng", "seed", "scenario"})
#: "module:QualName" -> the frozen dataclasses a sweep identity may name.
_DATACLASSES: dict[str, type] = {}


#: the entry points found, per ``sys.path`` (a scan of every installed distribution's
#: metadata costs about 40 ms; a search resolved its model that way once per trial)
_FOUND: dict[tuple[str, ...], dict[str, Any]] = {}


def _registered() -> dict[str, Any]:
    """The group's entry points by name, scanned once per ``sys.path`` (a package
    installed while a process runs, with ``sys.path`` as it was, is seen by the next
    process)."""
    key = tuple(sys.path)
    if key not in _FOUND:
        _FOUND.clear()
        _FOUND[key] = {ep.name: ep for ep in entry_points(group=GROUP)}
    return _FOUND[key]


def scenario_names() -> list[str]:
    """Names of the installed scenarios, sorted."""
    return sorted(_registered())


def load_scenario(name: str) -> type:
    """The Model class registered under ``name``."""
    eps = _registered()
    if name not in eps:
        accepted = ", ".join(sorted(eps)) or "(none installed)"
        raise UsageError(
            f"scenario must be one of {accepted} or package.module:Class; got {name!r}"
        )
    return eps[name].load()


def resolve_model(model: type | str) -> type:
    """A Model class from a class, a registered scenario name or ``package.module:Class``."""
    if isinstance(model, type):
        return model
    if not isinstance(model, str):
        raise UsageError(f"model must be a class or a name; got {type(model).__name__}")
    if ":" not in model:
        return load_scenario(model)
    from abm.core.model import is_model_class

    obj = import_object(model)
    if not is_model_class(obj):
        raise UsageError(
            f"{model!r} is not a model class (a mesa.Model subclass or a class with a run() method)"
        )
    return obj


def register_dataclass(cls: type) -> type:
    """Class decorator: let sweep identities (and so results folders) name ``cls``, a
    frozen dataclass whose fields are parameter values, or an Enum (a field's or a
    parameter's type). Returns ``cls`` unchanged."""
    params = getattr(cls, "__dataclass_params__", None)
    is_enum = isinstance(cls, type) and issubclass(cls, enum.Enum)
    if not is_enum and (not isinstance(cls, type) or params is None or not params.frozen):
        raise UsageError(f"register_dataclass takes a frozen dataclass or an Enum; got {cls!r:.80}")
    _DATACLASSES[dataclass_ref(cls)] = cls
    return cls


def dataclass_ref(cls: type) -> str:
    """The name a sweep identity stores for a dataclass: ``module:QualName``."""
    return f"{cls.__module__}:{cls.__qualname__}"


def registered_dataclass(ref: Any) -> type:
    """The registered dataclass named ``ref``; ValueError (one line) for any other name.

    A name not yet registered in this process may belong to an installed scenario whose
    module was not imported yet: the scenarios (installed code, never a name read from a
    file) are loaded once, and the name is looked up again. Nothing else is imported.
    """
    if isinstance(ref, str) and ref not in _DATACLASSES:
        for ep in entry_points(group=GROUP):
            try:
                ep.load()
            except Exception:  # a broken scenario is reported when it is used
                continue
    if not isinstance(ref, str) or ref not in _DATACLASSES:
        raise UsageError(
            f"a sweep identity names the dataclass {ref!r:.80}, which is not registered: a "
            "results folder is data and is never used to import or call anything else "
            "(a parameter dataclass joins abm.scenarios.register_dataclass in its module)"
        )
    return _DATACLASSES[ref]


def import_object(ref: str, what: str = "model") -> Any:
    """``"package.module:Name"`` -> the object (ValueError naming ``ref`` if it fails).

    The module comes from ``sys.path``, else from the current working directory.
    """
    module, sep, qualname = ref.partition(":")
    if not sep or not module or not qualname:
        raise UsageError(f"a {what} reference must look like package.module:Name; got {ref!r}")
    try:
        try:
            obj = import_module(module)
        except ModuleNotFoundError as exc:
            cwd = os.getcwd()
            if exc.name != module.partition(".")[0] or cwd in sys.path:
                raise
            sys.path.append(cwd)
            obj = import_module(module)
        for part in qualname.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError) as exc:
        raise UsageError(f"cannot import the {what} {ref!r}: {exc}") from None
    except SystemExit as exc:  # the module called sys.exit() (or exit()) while importing
        raise UsageError(
            f"cannot import the {what} {ref!r}: the module called sys.exit({exc.code!r}) "
            "while being imported"
        ) from None
    except Exception as exc:  # the module itself raised while importing
        raise UsageError(f"cannot import the {what} {ref!r}: {type(exc).__name__}: {exc}") from None
    return obj


def model_parameters(model_cls: type) -> dict[str, Any]:
    """The keyword parameters a user sets on a model (``rng`` aside), with their defaults:
    a Mesa Scenario's fields for a model that takes one (``__init__(self, scenario=None)``)."""
    from abm.core.mesa_compat import scenario_defaults
    from abm.core.model import scenario_type

    if (kind := scenario_type(model_cls)) is not None:
        return {k: v for k, v in scenario_defaults(kind).items() if k not in RESERVED}
    sig = inspect.signature(model_cls.__init__)
    return {
        p.name: p.default
        for p in sig.parameters.values()
        if p.name != "self"
        and p.name not in RESERVED
        and p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)
    }


def check_parameters(model_cls: type, params: dict[str, Any]) -> None:
    """Raise ValueError if ``params`` names a parameter the model does not take."""
    known = model_parameters(model_cls)
    for name in params:
        if name in RESERVED:
            raise UsageError(
                f"{name} is not a model parameter: the seed is given with --seed (seed=)"
            )
        if name not in known:
            accepted = ", ".join(sorted(known))
            raise UsageError(
                f"{model_cls.__name__} has no parameter {name!r}; accepted: {accepted}"
            )
