"""Parsing ``--param name=value`` arguments, shared by ``abm run`` and ``abm sweep``.

A value is read as a Python literal where it is one (``3``, ``0.1``, ``True``,
``[[1, 0], [0, 1]]``, ``'eq47'``), else as a plain string (``eq47``). For sweeps a
value may also be a list ``a,b,c`` or an inclusive integer range ``start:stop`` or
``start:stop:step`` (``0:20`` is 0, 1, ..., 20).
"""

from __future__ import annotations

import ast
import re
from typing import Any

from abm.core.errors import UsageError

_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_RANGE = re.compile(r"^(-?\d{1,18}):(-?\d{1,18})(?::(-?\d{1,18}))?$")
#: Longest value text and most values one ``--param`` may give.
MAX_TEXT = 100_000
MAX_VALUES = 100_000


def parse_literal(text: str, option: str = "--param") -> Any:
    """A Python literal if ``text`` is one, else ``text`` itself.

    Never raises anything but a one-line ValueError (naming ``option``, the command-line
    option the text came from): text that is no literal (or one too deeply nested or too
    large for the parser) is kept as the string it is.
    """
    if len(text) > MAX_TEXT:
        raise UsageError(f"{option} value is {len(text)} characters long; at most {MAX_TEXT}")
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
        return text


def split_assignment(text: str, option: str = "--param") -> tuple[str, str]:
    """Split ``name=value``, checking that ``name`` is an identifier."""
    name, sep, value = text.partition("=")
    name = name.strip()
    if not sep or not _NAME.match(name):
        raise UsageError(f"{option} must look like name=value; got {text!r}")
    return name, value.strip()


def parse_param(text: str, option: str = "--param") -> tuple[str, Any]:
    """``name=value`` -> (name, a single value) for ``abm run`` (or ``option``)."""
    name, value = split_assignment(text, option)
    return name, parse_literal(value, option)


def parse_sweep_param(text: str) -> tuple[str, list[Any]]:
    """``name=value`` -> (name, list of values) for sweeps: scalar, ``a,b,c`` or ``a:b[:s]``."""
    name, value = split_assignment(text)
    m = _RANGE.match(value)
    if m:
        start, stop = int(m.group(1)), int(m.group(2))
        step = int(m.group(3) or 1)
        if step == 0 or (stop - start) * step < 0:
            raise UsageError(f"--param {name}: range {value!r} is empty or its step is 0")
        values = range(start, stop + (1 if step > 0 else -1), step)
        if len(values) > MAX_VALUES:
            raise UsageError(
                f"--param {name}: range {value!r} gives {len(values)} values; at most {MAX_VALUES}"
            )
        return name, list(values)
    literal = parse_literal(value)
    if isinstance(literal, tuple):
        return name, list(literal)
    if isinstance(literal, str) and "," in value and not value.startswith("["):
        parts = value.split(",")
        if len(parts) > MAX_VALUES:
            raise UsageError(f"--param {name}: {len(parts)} values; at most {MAX_VALUES}")
        return name, [parse_literal(v.strip()) for v in parts]
    return name, [literal]


def parse_params(items: list[str] | None, option: str = "--param") -> dict[str, Any]:
    """Parse repeated ``--param`` options (or ``option``) for a single run; later ones win."""
    out: dict[str, Any] = {}
    for item in items or []:
        name, value = parse_param(item, option)
        out[name] = value
    return out
