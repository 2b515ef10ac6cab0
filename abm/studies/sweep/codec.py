"""The value codec: parameter values as exact JSON data (a sweep's identity, a runs row's
cells) and back, keyed by value, never by ``repr``.

:func:`canonical` turns a parameter value into plain JSON without losing anything that
tells two values apart: floats keep full precision (``repr`` round-trips), ``1`` and
``1.0`` and ``True`` stay distinct, a tuple is not a list, a numpy array keeps its dtype
and shape and every element. A frozen dataclass is stored by its fields,
``{"dataclass": "module:QualName", "version": N, "fields": {...}}`` (nested dataclasses,
enums, tuples and arrays inside), an enum member as ``{"enum": "module:QualName", "name":
...}``. Numpy integers, bools and float64 scalars are the Python numbers they equal;
narrower floats keep their dtype. A plain JSON object in the output is always one of these
tags, so a user's dict cannot pass for a tagged value.

:func:`decode` is its inverse, against the code of today: it builds the current class
from the stored fields, a field the class gained since (with a default) taking its
default. It refuses in one line naming the field a stored field the class no longer has,
a field without default that is not stored, and a value stored at another schema version
than the class's (:func:`schema_version`: the meaning of a field changed). Only
allow-listed classes are built (:func:`abm.core.scenarios.register_dataclass`): decoding never
imports or calls anything a folder names.

The cells of a runs row (:func:`cell`, :func:`param_cell`, :func:`metric_cell`) are what a
Parquet column holds: scalars natively, a parameter value holding a dataclass or an enum
as its codec data (stored as JSON text, ``LAYOUT`` 2), other containers as their repr.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from abm.core.errors import UsageError
from abm.core.scenarios import dataclass_ref, registered_dataclass

#: The layout of the results folders this code writes: 1 kept dataclass parameter cells
#: as their repr; 2 keeps them as their codec data (fields and schema version).
LAYOUT = 2
#: A run's ``status`` cell.
OK, ERROR = "ok", "error"
#: A dataclass's schema version attribute (default 1); a field may carry its own in
#: ``dataclasses.field(metadata={FIELD_VERSION: N})``: the version its meaning dates from.
VERSION_ATTR = "__abm_version__"
FIELD_VERSION = "abm_version"


class StoredValueError(UsageError):
    """A stored value the code of today cannot build (one line naming the field)."""


def schema_version(cls: type) -> int:
    """The schema version of a dataclass: its ``__abm_version__`` (default 1), or the
    latest version a field's meaning dates from (``metadata={"abm_version": N}``)."""
    own = getattr(cls, VERSION_ATTR, 1)
    return max([own, *(_field_version(f) for f in dataclasses.fields(cls))])


def _field_version(f: dataclasses.Field) -> int:
    return int(f.metadata.get(FIELD_VERSION, 1))


# --------------------------------------------------------------------------- encoding


def canonical(value: Any, name: str = "value", *, version: bool = False) -> Any:
    """``value`` as exact, canonical JSON data (ValueError naming ``name`` if impossible).

    A dataclass records its schema version when it is not 1, or always with ``version``
    (the cells of a runs row): an identity of a version-1 class keeps the digest it had
    before versions were recorded."""

    def enc(v: Any, at: str) -> Any:
        return canonical(v, at, version=version)

    if value is None or isinstance(value, bool | str):
        return value
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, np.floating) and value.dtype != np.float64:
        return {"numpy": {"dtype": value.dtype.str, "value": canonical(float(value))}}
    if isinstance(value, float | np.floating):
        v = float(value)
        return v if math.isfinite(v) else {"float": repr(v)}
    if isinstance(value, complex | np.complexfloating):
        return {"complex": [canonical(value.real), canonical(value.imag)]}
    if isinstance(value, list):
        return [enc(v, f"{name}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, tuple):
        return {"tuple": [enc(v, f"{name}[{i}]") for i, v in enumerate(value)]}
    if isinstance(value, np.ndarray):
        if value.dtype.hasobject:
            raise UsageError(f"{name}: an object array cannot be part of a sweep's identity")
        return {
            "ndarray": {
                "dtype": value.dtype.str,
                "shape": list(value.shape),
                "data": canonical(value.ravel().tolist(), name),
            }
        }
    if isinstance(value, dict):
        if not all(isinstance(k, str) for k in value):
            raise UsageError(f"{name}: a dict parameter needs string keys; got {value!r:.80}")
        return {"dict": {k: enc(v, f"{name}[{k!r}]") for k, v in sorted(value.items())}}
    if isinstance(value, enum.Enum):
        return {"enum": _allowed_ref(type(value), name), "name": value.name}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        cls = type(value)
        if not cls.__dataclass_params__.frozen:
            raise UsageError(
                f"{name}: a dataclass parameter must be frozen to be part of a sweep's "
                f"identity; {cls.__qualname__} is not"
            )
        ref = _allowed_ref(cls, name)
        fields = {f.name: getattr(value, f.name) for f in dataclasses.fields(value) if f.init}
        out: dict[str, Any] = {
            "dataclass": ref,
            "fields": {k: enc(v, f"{name}.{k}") for k, v in fields.items()},
        }
        n = schema_version(cls)
        if version or n != 1:
            out["version"] = n
        return out
    raise UsageError(
        f"{name}: a value of type {type(value).__name__} cannot be part of a sweep's identity "
        "(use numbers, strings, bools, None, lists, tuples, dicts, numpy arrays, enums or "
        "frozen dataclasses)"
    )


def _allowed_ref(cls: type, name: str) -> str:
    ref = dataclass_ref(cls)
    try:
        registered_dataclass(ref)  # refused now, not when the folder is read back
    except ValueError as exc:
        raise UsageError(f"{name}: {exc}") from None
    return ref


# --------------------------------------------------------------------------- decoding


def decode(data: Any, allowed: Callable[[Any], type] = registered_dataclass) -> Any:
    """The value :func:`canonical` serialised (its exact type, dtype and shape), built with
    the classes of today; ``allowed`` maps a stored class name to the class (ValueError
    for any name not allowed: nothing is ever imported)."""
    if isinstance(data, list):
        return [decode(v, allowed) for v in data]
    if not isinstance(data, dict):
        return data
    if "dataclass" in data:
        return _decode_dataclass(data, allowed)
    if "enum" in data:
        cls = allowed(data["enum"])
        try:
            return cls[data["name"]]
        except (KeyError, TypeError):
            raise StoredValueError(
                f"{data['enum']} has no member {data.get('name')!r:.60} (renamed or removed)"
            ) from None
    tag = next(iter(data))
    body = data[tag]
    if tag == "float":
        return float(body)
    if tag == "numpy":
        return np.dtype(body["dtype"]).type(decode(body["value"]))
    if tag == "complex":
        return complex(decode(body[0]), decode(body[1]))
    if tag == "tuple":
        return tuple(decode(v, allowed) for v in body)
    if tag == "ndarray":
        return np.array(body["data"], dtype=np.dtype(body["dtype"])).reshape(body["shape"])
    if tag == "dict":
        return {k: decode(v, allowed) for k, v in body.items()}
    raise UsageError(f"unknown tag {tag!r:.40} in a stored value")


def _decode_dataclass(data: dict[str, Any], allowed: Callable[[Any], type]) -> Any:
    ref = data["dataclass"]
    cls = allowed(ref)
    stored = data.get("fields")
    if not isinstance(stored, dict):
        raise UsageError(f"the stored dataclass {ref!r:.80} has no fields")
    check_version(cls, ref, data.get("version", 1))
    init = {f.name: f for f in dataclasses.fields(cls) if f.init}
    for key in stored:
        if key not in init:
            raise StoredValueError(
                f"{ref}.{key} is stored but the class has no field {key!r} (renamed or "
                "removed): the stored values are not today's; use a new folder"
            )
    for key, f in init.items():
        if key not in stored and f.default is f.default_factory is dataclasses.MISSING:
            raise StoredValueError(
                f"{ref}.{key} is not stored and has no default: the stored values cannot "
                "be read as today's; give it a default or use a new folder"
            )
    try:
        return cls(**{k: decode(v, allowed) for k, v in stored.items()})
    except (TypeError, ValueError) as exc:
        raise StoredValueError(f"the stored {ref} is refused by the class: {exc}") from None


def check_version(cls: type, ref: str, stored: Any) -> None:
    """Refuse (one line naming the fields) a value of ``cls`` stored at another version."""
    now = schema_version(cls)
    if stored == now:
        return
    if not isinstance(stored, int) or isinstance(stored, bool) or stored > now:
        raise StoredValueError(
            f"{ref} is stored at version {stored!r:.20}, this code's is {now} (written by "
            "newer code): read it with that code"
        )
    changed = [f.name for f in dataclasses.fields(cls) if _field_version(f) > stored]
    what = ", ".join(f"{ref}.{n}" for n in changed) if changed else f"{ref} (its fields)"
    raise StoredValueError(
        f"the meaning of {what} changed since the folder was written (version {stored}, "
        f"now {now}): the stored values are not today's; use a new folder"
    )


def old_repr(data: Any, allowed: Callable[[Any], type] = registered_dataclass) -> str:
    """The ``repr`` the code that stored ``data`` (identity form) gave its value: a
    dataclass as ``QualName(field=..., ...)`` over the stored fields, in their stored
    order (what a layout-1 runs cell holds; the class may have gained fields since)."""
    if isinstance(data, dict) and "dataclass" in data:
        qualname = str(data["dataclass"]).partition(":")[2]
        body = ", ".join(f"{k}={old_repr(v, allowed)}" for k, v in data["fields"].items())
        return f"{qualname}({body})"
    if isinstance(data, list):
        return "[" + ", ".join(old_repr(v, allowed) for v in data) + "]"
    if isinstance(data, dict) and "tuple" in data:
        items = [old_repr(v, allowed) for v in data["tuple"]]
        return "(" + ", ".join(items) + ("," if len(items) == 1 else "") + ")"
    if isinstance(data, dict) and "dict" in data:
        items = [f"{k!r}: {old_repr(v, allowed)}" for k, v in data["dict"].items()]
        return "{" + ", ".join(items) + "}"
    return repr(decode(data, allowed))


# --------------------------------------------------------------------------- cells


def holds_class_value(v: Any) -> bool:
    """Whether ``v`` is, or holds, a dataclass or a plain enum (values a layout-1 folder
    kept as their repr)."""
    if isinstance(v, enum.Enum) and not isinstance(v, int | str):
        return True
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        return True
    if isinstance(v, list | tuple):
        return any(holds_class_value(x) for x in v)
    if isinstance(v, dict):
        return any(holds_class_value(x) for x in v.values())
    return False


def param_cell(v: Any, layout: int = LAYOUT) -> Any:
    """A parameter value as a runs cell: a value holding a dataclass or an enum as its
    codec data (layout 2; stored as JSON text) or its repr (layout 1); others as
    :func:`cell` gives them."""
    if layout >= 2 and holds_class_value(v):
        return canonical(v, version=True)
    return cell(v)


def cell(v: Any) -> Any:
    """A value as a Parquet cell (None, bool, int, float or str): numpy scalars unboxed,
    subclasses (an IntEnum) as their base type, containers and other objects as repr."""
    if v is None or type(v) in (bool, int, float, str):
        return v
    if isinstance(v, np.generic):
        return cell(v.item())
    if isinstance(v, list | tuple | dict | set | np.ndarray):
        return repr(v.tolist() if isinstance(v, np.ndarray) else v)
    for base in (bool, int, float, str):
        if isinstance(v, base):
            return base(v)
    return repr(v)


def metric_cell(v: Any) -> Any:
    """A metric as a cell: a scalar as :func:`cell` gives it; a list, tuple or numpy array
    as a list, and a dict with string keys as a dict, of such cells (nested), which the
    runs file stores as JSON and the readers give back as lists and dicts; anything else
    (a set, a dict with other keys, an object) as its repr, as :func:`cell` does."""
    if isinstance(v, np.ndarray):
        v = v.tolist()
    if isinstance(v, list | tuple):
        return [metric_cell(x) for x in v]
    if isinstance(v, dict) and all(type(k) is str for k in v):
        return {k: metric_cell(x) for k, x in v.items()}
    return cell(v)
