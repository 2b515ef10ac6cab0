"""The identity of a sweep: an exact, order-independent serialisation of everything that
fixes what each run id means, and its SHA-256 digest (the values through the codec,
:mod:`abm.studies.sweep.codec`).

The identity holds every parameter value as :func:`~abm.studies.sweep.codec.canonical` data (a
dataclass by its fields, its schema version recorded when it is not 1, so identities of
version-1 classes keep their digests); :func:`~abm.studies.sweep.codec.decode` is its inverse.
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

from abm.studies.sweep.codec import canonical, decode

__all__ = ["FORMAT", "canonical", "decode", "differences", "digest", "dumps"]

#: Version of the folder layout and identity written by this code (1: before identities;
#: the layout of the cells is the folder's ``layout``, :data:`abm.studies.sweep.codec.LAYOUT`).
FORMAT = 2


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
