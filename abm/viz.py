"""The generic browser page of any scenario, and the settings of its server.

``abm viz <scenario>`` serves a scenario's own ``app.py`` when it ships one, else the page
:mod:`abm.viz_page` builds from the model itself (in memory: nothing is written to disk),
for a registered name or a ``package.module:Class`` alike. This module holds what needs no
browser libraries: the sidebar's inputs read from the model. From ``__init__``'s signature
come a slider per number, a checkbox per bool, a choice per string, with their ranges taken
from (in this order)

1. the model's ``parameter_ranges`` class attribute (the public way to declare them):
   ``{"risk": (0.0, 1.0, 0.05), "n_robots": (1, 200), "rule": ["all", "pairs"]}``,
   a ``(low, high[, step])`` tuple for a slider, a list for the allowed choices;
2. the model's validation: the message of the ValueError that ``abm.validation`` raises
   for an out-of-range value names the interval or the choices;
3. the default alone (a slider from 0 to twice the default).

Each input is labelled with its words ("N robots") and explained by its sentence of the
docstring's ``Args:`` section (:func:`parameter_help`), a constant it names written as its
value ("3 to MAX_SIDE" reads "3 to 500"), and a slider's own ends added where the sentence
states another range (:func:`slider_help`); the seed is an integer input.

The server's settings live here too: how long a closed tab's model is kept
(:data:`CULL_TIMEOUT`) and the warning for an address other machines can reach
(:func:`exposure_warning`).
"""

from __future__ import annotations

import ast
import inspect
import ipaddress
import math
import re
import socket
import sys
from typing import Any

from abm.scenarios import model_parameters

#: How long the server keeps a browser tab's session (its model, its kernel) after the tab's
#: connection dropped without closing (a closed tab is freed at once): long enough to come
#: back from a network blip, short enough that abandoned sessions do not pile up (Solara's
#: default is 24 h: 350 -> 458 MB after 390 connections). ``SOLARA_KERNEL_CULL_TIMEOUT``
#: in the environment overrides it (Solara's own setting, e.g. "30s", "10m", "1h").
CULL_TIMEOUT = "2m"
CULL_TIMEOUT_VARIABLE = "SOLARA_KERNEL_CULL_TIMEOUT"
#: glibc's malloc arenas for the server (``MALLOC_ARENA_MAX``; its default is 8 per core).
#: Each session runs in threads of its own, and the memory of a culled session stays in
#: their arenas: the server grew ~7 MB per tracking page loaded and culled with the default,
#: and stays flat with 2 (tests/viz/test_server.py).
MALLOC_ARENAS = "2"

#: The environment variable naming the scenario of the generic page (abm/viz_app.py).
SCENARIO_VARIABLE = "ABM_VIZ_SCENARIO"
#: The sidebar's seed: an integer input (as on the scenario pages), 42 when the page opens.
SEED = {
    "type": "InputInt",
    "value": 42,
    "label": "Seed",
    "help": "the model's rng: the same seed gives the same run",
}
_INTERVAL = re.compile(
    r"must be (?:an integer )?in ([\[(])(-inf|[-+.\deE]+), (inf|[-+.\deE]+)([\])])"
)
_CHOICES = re.compile(r"must be one of (.+); got ")
#: A value no model accepts for a number or a string (so its validation names the range).
_PROBES: dict[type, Any] = {int: -(10**12), float: -1e300, str: "\x00"}


def parameter_inputs(model_cls: type) -> dict[str, dict[str, Any]]:
    """SolaraViz ``model_params`` for every scalar keyword of ``model_cls.__init__``.

    Parameters whose default is None, a sequence or an array are left out (the page
    uses the model's default).
    """
    declared = dict(getattr(model_cls, "parameter_ranges", {}) or {})
    helps = parameter_help(model_cls)
    out: dict[str, dict[str, Any]] = {"rng": dict(SEED)}
    for name, default in model_parameters(model_cls).items():
        if name in ("rng", "seed") or default is inspect.Parameter.empty:
            continue
        spec = declared.get(name)
        if spec is None and isinstance(default, bool | int | float | str):
            spec = probe_range(model_cls, name, default)
        widget = _widget(name, default, spec)
        if widget is not None:
            if helps.get(name):
                widget["help"] = slider_help(helps[name], widget)
            out[name] = widget
    return out


def probe_range(model_cls: type, name: str, default: Any) -> tuple | list | None:
    """The interval or choices the model's validation accepts for ``name``, if it says.

    Builds the model once with a value outside any sensible range and reads the
    ValueError's message (``"risk must be in [0, 1]; got -1e+300"``).
    """
    if isinstance(default, bool):
        return None
    probe = _PROBES[type(default)] if type(default) in _PROBES else None
    if probe is None:
        return None
    try:
        model_cls(**{name: probe})
    except ValueError as err:
        message = str(err)
    except Exception:
        return None
    else:
        return None
    if not message.startswith(name):
        return None
    if isinstance(default, str):
        m = _CHOICES.search(message)
        if not m:
            return None
        try:
            choices = ast.literal_eval(f"[{m.group(1)}]")
        except (ValueError, SyntaxError):
            return None
        return [c for c in choices if isinstance(c, str)] or None
    m = _INTERVAL.search(message)
    if not m:
        return None
    low, high = float(m.group(2)), float(m.group(3))
    if isinstance(default, float) and math.isfinite(low) and math.isfinite(high):
        # an open end is moved in by one slider step, so every slider value is valid
        step = (high - low) / 100
        low += step if m.group(1) == "(" else 0.0
        high -= step if m.group(4) == ")" else 0.0
        return (low, high, step)
    if isinstance(default, float) and m.group(1) == "(" and math.isfinite(low):
        return (low + max(abs(default), 1) / 100, high)
    return (low, high)


def _widget(name: str, default: Any, spec: Any) -> dict[str, Any] | None:
    label = label_of(name)
    if isinstance(default, bool):
        return {"type": "Checkbox", "value": default, "label": label}
    if isinstance(spec, list):
        return {"type": "Select", "value": default, "values": list(spec), "label": label}
    if not isinstance(default, int | float):
        return None
    is_int = isinstance(default, int)
    low, high, step = _slider_bounds(default, spec, is_int)
    kind = "SliderInt" if is_int else "SliderFloat"
    value = min(max(default, low), high)
    return {"type": kind, "value": value, "min": low, "max": high, "step": step, "label": label}


def _slider_bounds(default: float, spec: Any, is_int: bool) -> tuple[float, float, float]:
    low, high = (spec[0], spec[1]) if spec is not None else (min(0, default), math.inf)
    step = spec[2] if spec is not None and len(spec) > 2 else None
    span = max(abs(default), 1)
    if not math.isfinite(low):
        low = default - 2 * span
    if not math.isfinite(high):
        high = max(2 * default, low + (10 if is_int else 1)) if default > 0 else low + 2 * span
    if is_int:
        return math.ceil(low), math.floor(high), int(step or 1)
    return float(low), float(high), float(step or (high - low) / 100)


def parameter_help(model_cls: type) -> dict[str, str]:
    """Each parameter's sentence from the model's docstring: the ``Args:`` section (Google
    style, ``name: text``, ``a, b: text`` for several) or the ``Parameters`` section (NumPy
    style, ``name : type`` then the indented text), of ``__init__`` or else of the class."""
    out: dict[str, str] = {}
    for doc in (model_cls.__doc__, model_cls.__init__.__doc__):  # their own, not inherited
        if doc:
            doc = inspect.cleandoc(doc)
            out.update(_google_args(doc) or _numpy_parameters(doc))
    known = model_parameters(model_cls)  # not those of a base class's __init__ (mesa.Model)
    module = vars(sys.modules[model_cls.__module__]) if model_cls.__module__ in sys.modules else {}
    return {name: with_constants(text, module) for name, text in out.items() if name in known}


#: A constant's name in a docstring ("3 to MAX_SIDE"): capitals with an underscore.
_CONSTANT = re.compile(r"\b[A-Z][A-Z0-9]*(?:_[A-Z0-9]+)+\b")
#: A sentence that states a range: "3 to 500", "at most 200", "up to 9", "in [0, 1]",
#: "in (0, 1e6]", "> 0".
_RANGE = re.compile(
    r"\d\s+to\s+-?\d|\b(?:at most|at least|up to)\s+-?\d"
    r"|[\[(]\s*-?\d[^\])]*,[^\])]*[\])]|[<>]=?\s*-?\d"
)
_NUMBER = re.compile(r"-?\d[\d,]*(?:\.\d+)?(?:[eE][-+]?\d+)?")


def with_constants(text: str, namespace: dict[str, Any]) -> str:
    """``text`` with each constant the model's module defines (an int or a float named in
    capitals, ``MAX_SIDE``) written as its value: a page's reader sees "3 to 500", not the
    name. Other names are left as they are."""

    def value(match: re.Match) -> str:
        number = namespace.get(match.group(0))
        if isinstance(number, bool) or not isinstance(number, int | float):
            return match.group(0)
        return _number_text(number)

    return _CONSTANT.sub(value, text)


def _number_text(number: float) -> str:
    return f"{number:,}" if isinstance(number, int) else f"{number:g}"


def numbers_in(text: str) -> set[float]:
    """The numbers a sentence names ("10,000" is 10000)."""
    out = set()
    for token in _NUMBER.findall(text):
        try:
            out.add(float(token.replace(",", "")))
        except ValueError:  # pragma: no cover - the pattern reads numbers only
            continue
    return out


def slider_help(text: str, widget: dict[str, Any]) -> str:
    """A slider's help: the docstring's sentence, and the slider's own ends where the
    sentence states a range they are not (the model takes 3 to 500, the page's slider
    ``parameter_ranges`` offers 3 to 40): "grid size in cells, 3 to 500; the slider: 3 to
    40". Other inputs' help is the sentence as it is."""
    if widget.get("type") not in ("SliderInt", "SliderFloat") or not _RANGE.search(text):
        return text
    low, high = widget["min"], widget["max"]
    if {float(low), float(high)} <= numbers_in(text):
        return text
    return f"{text.rstrip('. ')}; the slider: {_number_text(low)} to {_number_text(high)}."


def _google_args(doc: str) -> dict[str, str]:
    out: dict[str, str] = {}
    lines = doc.splitlines()
    try:
        start = next(i for i, line in enumerate(lines) if line.strip() in ("Args:", "Arguments:"))
    except StopIteration:
        return out
    indent, names = None, []
    for line in lines[start + 1 :]:
        if not line.strip():
            continue
        width = len(line) - len(line.lstrip())
        if indent is None:
            indent = width
        if width < indent or (width == 0 and line.rstrip().endswith(":")):
            break  # the next section
        if width == indent:
            head, sep, text = line.strip().partition(":")
            head = re.sub(r"\s*\(.*\)$", "", head)  # "name (int)": the type in brackets
            if not sep:
                break
            names = [n.strip() for n in head.split(",") if n.strip().isidentifier()]
            for name in names:
                out[name] = text.strip()
        else:  # a continuation line of the last entry
            for name in names:
                out[name] = f"{out[name]} {line.strip()}".strip()
    return out


def _numpy_parameters(doc: str) -> dict[str, str]:
    out: dict[str, str] = {}
    lines = doc.splitlines()
    titles = {i - 1 for i, line in enumerate(lines) if line.strip() and set(line.strip()) == {"-"}}
    starts = [i for i in titles if lines[i].strip() == "Parameters"]
    if not starts:
        return out
    names: list[str] = []
    for i in range(starts[0] + 2, len(lines)):
        line = lines[i]
        if i in titles:
            break  # the next section
        if not line.strip():
            continue
        if not line.startswith((" ", "\t")):
            head = line.partition(":")[0]
            names = [n.strip() for n in head.split(",") if n.strip().isidentifier()]
            out.update(dict.fromkeys(names, ""))
        else:
            for name in names:
                out[name] = f"{out[name]} {line.strip()}".strip()
    return out


def label_of(name: str) -> str:
    """A parameter's label: its words, the first capitalised (``n_robots`` -> "N robots")."""
    words = name.replace("_", " ").strip()
    return words[:1].upper() + words[1:]


def scenario_page(model_cls: type | str, **options: Any):
    """The generic page of ``model_cls``: see :func:`abm.viz_page.scenario_page` (imported
    on demand: it needs solara and matplotlib, the ``viz`` extra)."""
    from abm.viz_page import scenario_page as page

    return page(model_cls, **options)


def server_settings(environ: dict[str, str]) -> dict[str, str]:
    """The server's environment settings that keep its memory flat: abandoned sessions
    culled after :data:`CULL_TIMEOUT`, and :data:`MALLOC_ARENAS` malloc arenas, each
    unless ``environ`` sets its own."""
    return {
        CULL_TIMEOUT_VARIABLE: environ.get(CULL_TIMEOUT_VARIABLE) or CULL_TIMEOUT,
        "MALLOC_ARENA_MAX": environ.get("MALLOC_ARENA_MAX") or MALLOC_ARENAS,
    }


def is_loopback(host: str) -> bool:
    """Whether every address ``host`` names is this machine's loopback (127.0.0.0/8, ::1):
    only then can no other machine reach a server bound to it."""
    try:
        infos = socket.getaddrinfo(host, None, type=socket.SOCK_STREAM)
    except (socket.gaierror, UnicodeError):
        return False
    addresses = {info[4][0].split("%")[0] for info in infos}
    return bool(addresses) and all(ipaddress.ip_address(a).is_loopback for a in addresses)


def exposure_warning(host: str) -> str | None:
    """The line ``abm viz`` prints before serving on an address other machines can reach
    (None for loopback). The page runs models on request and has no login."""
    if is_loopback(host):
        return None
    which = (
        "every network interface of this machine"
        if host in ("0.0.0.0", "::", "")
        else f"{host}, an address other machines can reach"
    )
    return (
        f"abm viz: warning: --host {host} serves the page on {which}; anyone who reaches it "
        "can run models here (no login). Use --host 127.0.0.1 to keep it to this machine."
    )
