"""The identity of a sweep: an exact, order-independent serialisation of everything that
fixes what each run id means, and its SHA-256 digest.

:func:`canonical` turns a parameter value into plain JSON without losing anything that
tells two values apart: floats keep full precision (``repr`` round-trips), ``1`` and
``1.0`` and ``True`` stay distinct, a tuple is not a list, a numpy array keeps its dtype
and shape and every element, a frozen dataclass keeps its qualified class name and
every field (only a dataclass registered with :func:`abm.scenarios.register_dataclass`:
decoding never imports or calls anything else). Numpy integers, bools and float64 scalars
are the Python numbers they equal (a value read back from a Parquet table names the same
design); narrower floats keep their dtype. A plain JSON object in the output is always
one of these tags, so a user's dict cannot pass for a tagged value. :func:`decode` is
its inverse.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from typing import Any

import numpy as np

from abm.errors import UsageError
from abm.scenarios import dataclass_ref, registered_dataclass


def canonical(value: Any, name: str = "value") -> Any:
    """``value`` as exact, canonical JSON data (ValueError naming ``name`` if impossible)."""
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
        return [canonical(v, f"{name}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, tuple):
        return {"tuple": [canonical(v, f"{name}[{i}]") for i, v in enumerate(value)]}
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
        return {"dict": {k: canonical(v, f"{name}[{k!r}]") for k, v in sorted(value.items())}}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        cls = type(value)
        if not cls.__dataclass_params__.frozen:
            raise UsageError(
                f"{name}: a dataclass parameter must be frozen to be part of a sweep's "
                f"identity; {cls.__qualname__} is not"
            )
        ref = dataclass_ref(cls)
        try:
            registered_dataclass(ref)  # refused now, not when the folder is read back
        except ValueError as exc:
            raise UsageError(f"{name}: {exc}") from None
        fields = {f.name: getattr(value, f.name) for f in dataclasses.fields(value) if f.init}
        return {
            "dataclass": ref,
            "fields": {k: canonical(v, f"{name}.{k}") for k, v in fields.items()},
        }
    raise UsageError(
        f"{name}: a value of type {type(value).__name__} cannot be part of a sweep's identity "
        "(use numbers, strings, bools, None, lists, tuples, dicts, numpy arrays or frozen "
        "dataclasses)"
    )


def decode(data: Any) -> Any:
    """The value :func:`canonical` serialised (its exact type, dtype and shape)."""
    if isinstance(data, list):
        return [decode(v) for v in data]
    if not isinstance(data, dict):
        return data
    tag = "dataclass" if "dataclass" in data else next(iter(data))
    body = data[tag]
    if tag == "float":
        return float(body)
    if tag == "numpy":
        return np.dtype(body["dtype"]).type(decode(body["value"]))
    if tag == "complex":
        return complex(decode(body[0]), decode(body[1]))
    if tag == "tuple":
        return tuple(decode(v) for v in body)
    if tag == "ndarray":
        return np.array(body["data"], dtype=np.dtype(body["dtype"])).reshape(body["shape"])
    if tag == "dict":
        return {k: decode(v) for k, v in body.items()}
    if tag == "dataclass":
        cls = registered_dataclass(body)
        fields = data.get("fields")
        if not isinstance(fields, dict):
            raise UsageError(f"the dataclass {body!r} in a sweep identity has no fields")
        return cls(**{k: decode(v) for k, v in fields.items()})
    raise UsageError(f"unknown tag {tag!r} in a sweep identity")


def dumps(data: Any) -> str:
    """The one byte-exact text of canonical data (sorted keys, no spaces, no NaN)."""
    return json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False)


def digest(data: Any) -> str:
    """SHA-256 (hex) of :func:`dumps`."""
    return hashlib.sha256(dumps(data).encode()).hexdigest()


def differences(stored: Any, asked: Any, path: str = "") -> list[str]:
    """Where two canonical designs differ, as ``path: stored X, asked Y`` lines: the path
    goes down to the first differing element of a list, and long values are shortened
    around their first difference (so two long designs never show equal prefixes)."""
    if isinstance(stored, dict) and isinstance(asked, dict):
        out = []
        for k in sorted(stored.keys() | asked.keys()):
            p = f"{path}.{k}" if path else k
            if k not in stored:
                out.append(f"{p}: not stored, asked {_around(dumps(asked[k]), 0)}")
            elif k not in asked:
                out.append(f"{p}: stored {_around(dumps(stored[k]), 0)}, not asked")
            else:
                out += differences(stored[k], asked[k], p)
        return out
    if isinstance(stored, list) and isinstance(asked, list):
        for i, (a, b) in enumerate(zip(stored, asked, strict=False)):
            if a != b:
                return differences(a, b, f"{path}[{i}]")
        if len(stored) != len(asked):
            return [f"{path}: stored {len(stored)} entries, asked {len(asked)}"]
        return []
    if stored != asked:
        a, b = dumps(stored), dumps(asked)
        at = next((i for i, (x, y) in enumerate(zip(a, b, strict=False)) if x != y), len(a))
        return [f"{path}: stored {_around(a, at)}, asked {_around(b, at)}"]
    return []


def _around(text: str, at: int, width: int = 60) -> str:
    """``text`` shortened to about ``width`` characters around position ``at``."""
    if len(text) <= width:
        return text
    start = max(0, min(at - width // 3, len(text) - width))
    head = "..." if start > 0 else ""
    tail = "..." if start + width < len(text) else ""
    return head + text[start : start + width] + tail
