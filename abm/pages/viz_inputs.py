"""The generic page's sidebar, read from the model: what both :mod:`abm.viz` and
:mod:`abm.viz_page` need, and no browser library.

From ``__init__``'s signature come a slider per number, a checkbox per bool, a choice per
string, with their ranges taken from (in this order)

1. the model's ``parameter_ranges`` class attribute (the public way to declare them):
   ``{"risk": (0.0, 1.0, 0.05), "n_robots": (1, 200), "rule": ["all", "pairs"]}``,
   a ``(low, high[, step])`` tuple for a slider, a list for the allowed choices;
2. the model's validation: the message of the ValueError that ``abm.validation`` raises
   for an out-of-range value names the interval or the choices;
3. the default alone (a slider from 0 to twice the default).

A slider's positions always contain the model's default (:func:`slider_step`): the browser
moves a slider's value to its nearest position (:func:`slider_position`) when the page first
paints, so a default between two positions would be changed before anyone touched it (bite
1.0 on a slider from 0.01 in steps of 0.0199 showed, and ran, 1.005). Where no round step
reaches the default, the parameter gets a number input instead.

Each input is labelled with its words ("N robots") and explained by its sentence of the
docstring's ``Args:`` section (:func:`parameter_help`), a constant it names written as its
value ("3 to MAX_SIDE" reads "3 to 500"), and a slider's own ends added where the sentence
states another range (:func:`slider_help`); the seed is an integer input.
"""

from __future__ import annotations

import ast
import inspect
import math
import re
import sys
from collections.abc import Callable, Mapping
from decimal import ROUND_HALF_UP, Decimal
from typing import Any

from abm.core.scenarios import model_parameters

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
#: A float slider's positions when the model declares no step (its range in a hundred steps).
SLIDER_POSITIONS = 100
#: ... and at most this many: where no round step reaches the default, a number input.
MAX_SLIDER_POSITIONS = 100_000
#: The smallest step a slider may have: the browser writes smaller numbers with an exponent
#: (1e-7), and its slider then rounds every value to an integer.
MIN_STEP = 1e-6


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
    from abm.core.errors import model_cause
    from abm.core.model import build_model

    try:
        build_model(model_cls, {name: probe}, None)
    except Exception as err:
        if not isinstance(model_cause(err), ValueError):
            return None
        message = str(model_cause(err))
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
    if not isinstance(default, int | float) or not math.isfinite(default):
        return None
    is_int = isinstance(default, int)
    low, high, declared = _slider_bounds(default, spec, is_int)
    # a declared range that leaves the default out grows to take it in: the page opens on
    # the model's own defaults
    low, high = min(low, default), max(high, default)
    step = slider_step(default, low, high, declared, is_int)
    if step is None:  # no round step reaches the default: type it
        return {"type": "InputFloat", "value": default, "min": low, "max": high, "label": label}
    kind = "SliderInt" if is_int else "SliderFloat"
    return {"type": kind, "value": default, "min": low, "max": high, "step": step, "label": label}


def _slider_bounds(default: float, spec: Any, is_int: bool) -> tuple[float, float, float | None]:
    """A slider's (low, high) and the step the model declares, if it does."""
    low, high = (spec[0], spec[1]) if spec is not None else (min(0, default), math.inf)
    step = spec[2] if spec is not None and len(spec) > 2 else None
    span = max(abs(default), 1)
    if not math.isfinite(low):
        low = default - 2 * span
    if not math.isfinite(high):
        high = max(2 * default, low + (10 if is_int else 1)) if default > 0 else low + 2 * span
    if is_int:
        return math.ceil(low), math.floor(high), (int(step) if step else None)
    return float(low), float(high), (float(step) if step else None)


def _decimal(x: float) -> Decimal:
    return Decimal(repr(x))


def _round_steps(largest: Decimal, smallest: Decimal):
    """Round steps (1, 2, 2.5 and 5 times a power of ten) from ``largest`` down."""
    exponent = largest.adjusted() + 1
    while True:
        for mantissa in ("5", "2.5", "2", "1"):
            step = Decimal(mantissa).scaleb(exponent)
            if step < smallest:
                return
            if step <= largest:
                yield step
        exponent -= 1


def slider_step(
    default: float, low: float, high: float, declared: float | None = None, is_int: bool = False
) -> float | int | None:
    """A step whose slider positions, ``low + k * step``, hold ``default`` exactly (in decimal
    arithmetic, and where the browser's slider puts it: :func:`slider_position`).

    For a float, the first that does of: the declared step; a hundredth of the range; the
    round steps (1, 2, 2.5, 5 times a power of ten) below either, down to a range of
    :data:`MAX_SLIDER_POSITIONS` positions. None if none does (the page then shows a number
    input). For an integer, the declared step if it does, else 1.
    """
    offset = _decimal(default) - _decimal(low)

    def reaches(step: Decimal) -> bool:
        if step <= 0 or offset % step != 0:
            return False
        as_number = int(step) if is_int else float(step)
        return slider_position(default, low, high, as_number) == default

    if declared is not None and reaches(_decimal(declared)):
        return declared
    if is_int:
        return 1
    span = _decimal(high) - _decimal(low)
    if span <= 0:
        return None
    largest = _decimal(declared) if declared is not None else span / SLIDER_POSITIONS
    smallest = max(span / MAX_SLIDER_POSITIONS, _decimal(MIN_STEP))
    if largest >= smallest and reaches(largest):
        return float(largest)
    for step in _round_steps(largest, smallest):
        if reaches(step):
            return float(step)
    return None


def slider_position(value: float, low: float, high: float, step: float) -> float:
    """Where the browser's slider puts ``value``: Vuetify 2's ``VSlider.roundValue`` (the
    slider Solara draws), which the page reports back as the parameter's value.

    The nearest ``offset + k * step`` with ``offset = low % step`` (JavaScript's ``%``,
    ``Math.round``), at most ``high``, written with the step's decimals (``toFixed``).
    """
    value = min(max(value, low), high)
    decimals = max(0, -_decimal(step).normalize().as_tuple().exponent)
    offset = math.fmod(low, step)
    raw = min(math.floor((value - offset) / step + 0.5) * step + offset, high)
    exact = Decimal(raw).quantize(Decimal(1).scaleb(-decimals), rounding=ROUND_HALF_UP)
    return int(exact) if isinstance(step, int) and isinstance(value, int) else float(exact)


def parameter_help(model_cls: type) -> dict[str, str]:
    """Each parameter's sentence from the model's docstring: the ``Args:`` section (Google
    style, ``name: text``, ``a, b: text`` for several) or the ``Parameters`` section (NumPy
    style, ``name : type`` then the indented text), of ``__init__`` or else of the class, or
    of the Mesa Scenario the model takes its parameters by."""
    from abm.core.model import scenario_type

    out: dict[str, str] = {}
    kind = scenario_type(model_cls)
    docs = (kind.__doc__ if kind else None, model_cls.__doc__, model_cls.__init__.__doc__)
    for doc in docs:  # their own, not inherited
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


def page_color_of(model: Any) -> tuple[str | Callable, Any] | None:
    """The class's ``page_color`` (:class:`abm.viz_page.AgentColours`) as (an attribute's
    name or a function of the agent, its colours or colormap or None), or None if it
    declares none. ValueError for a declaration the page cannot use: another kind of value,
    a mapping of more than one entry, or an attribute that none of the model's agents has."""
    spec = getattr(type(model), "page_color", None)
    if spec is None:
        return None
    given = None
    if isinstance(spec, Mapping):
        if len(spec) != 1:
            raise ValueError(
                f"page_color must map one attribute to its colours; got {dict(spec)!r:.80}"
            )
        ((spec, given),) = spec.items()
        if not isinstance(given, str | Mapping):
            raise ValueError(
                "page_color maps an attribute to a colormap's name or to {value: colour}; "
                f"got {given!r:.60}"
            )
    if not (isinstance(spec, str) or callable(spec)):
        raise ValueError(
            "page_color must be an agent attribute's name, a function agent -> value, or "
            f"one of those mapped to its colours; got {spec!r:.60}"
        )
    agents = list(model.agents)
    if isinstance(spec, str) and agents and not any(hasattr(a, spec) for a in agents):
        kinds = ", ".join(sorted({type(a).__name__ for a in agents}))
        raise ValueError(f"page_color {spec!r} is not an attribute of any agent ({kinds})")
    return spec, given
