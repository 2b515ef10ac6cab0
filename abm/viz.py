"""The generic browser page of any scenario: SolaraViz built from the model itself.

``abm viz <scenario>`` serves it when the scenario ships no ``app.py``. The sidebar comes
from the model's ``__init__`` signature: a slider per number, a checkbox per bool, a
choice per string, with their ranges taken from (in this order)

1. the model's ``parameter_ranges`` class attribute (the public way to declare them):
   ``{"risk": (0.0, 1.0, 0.05), "n_robots": (1, 200), "rule": ["all", "pairs"]}``,
   a ``(low, high[, step])`` tuple for a slider, a list for the allowed choices;
2. the model's validation: the message of the ValueError that ``abm.validation`` raises
   for an out-of-range value names the interval or the choices;
3. the default alone (a slider from 0 to twice the default).

The page shows a plot of ``mean_<trait>`` for every trait (the standard reporters of
:mod:`abm.reporters`), the model's Mesa space if it has one (``model.grid`` or
``model.space``: agents coloured by their dominant trait), and a one-line summary.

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
from typing import Any

from abm.agent import PersonalityAgent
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

#: SolaraViz's grid cells have a fixed height (390 px): a figure taller than its cell ran
#: over the cell under it (the space's tick labels under the summary at 1400x1000). Each
#: figure shrinks to its cell, keeping its proportions.
GRID_CSS = """
.vue-grid-item img { max-width: 100%; max-height: 100%; width: auto; height: auto; }
"""

#: The sidebar's seed slider.
SEED = {"type": "SliderInt", "value": 42, "min": 0, "max": 999, "step": 1, "label": "Seed"}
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
    out: dict[str, dict[str, Any]] = {"rng": dict(SEED)}
    for name, default in model_parameters(model_cls).items():
        if name in ("rng", "seed") or default is inspect.Parameter.empty:
            continue
        spec = declared.get(name)
        if spec is None and isinstance(default, bool | int | float | str):
            spec = probe_range(model_cls, name, default)
        widget = _widget(name, default, spec)
        if widget is not None:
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
    label = name.replace("_", " ")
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


def trait_names_of(model: Any) -> list[str]:
    """Every trait name of the model's PersonalityAgents, in first-seen order."""
    names: dict[str, None] = {}
    for agent in model.agents:
        if isinstance(agent, PersonalityAgent):
            names.update(dict.fromkeys(agent.trait_names))
    return list(names)


def model_space(model: Any) -> Any:
    """The model's Mesa space (``model.grid`` or ``model.space``), or None."""
    return getattr(model, "grid", None) or getattr(model, "space", None)


def scenario_page(model_cls: type | str, *, name: str | None = None):
    """A Solara ``Page`` component: SolaraViz for ``model_cls`` (a class or scenario name).

    One model per browser session, built with ``rng=42``; the sidebar's values apply on
    Reset, as on every SolaraViz page.
    """
    import solara
    from matplotlib import colormaps
    from matplotlib.figure import Figure
    from mesa.visualization import SolaraViz

    import abm.page  # noqa: F401 - imported for stay_offline(): no calls home in a notebook

    if isinstance(model_cls, str):
        from abm.scenarios import load_scenario

        name = name or model_cls
        model_cls = load_scenario(model_cls)
    title = name or model_cls.__name__
    params = parameter_inputs(model_cls)
    palette = colormaps["tab10"]

    def colours(traits: list[str]) -> dict[str, Any]:
        return {t: palette(i % 10) for i, t in enumerate(traits)}

    def TraitMeans(model):
        """mean_<trait> over time, from the model's DataCollector."""
        traits = trait_names_of(model)
        frame = model.datacollector.get_model_vars_dataframe()
        fig = Figure(figsize=(6, 3.4), layout="constrained")
        ax = fig.subplots()
        for trait, colour in colours(traits).items():
            if f"mean_{trait}" in frame:
                ax.plot(frame.index, frame[f"mean_{trait}"], color=colour, label=trait)
        ax.set(xlabel="collected step", ylabel="mean trait", title="trait means")
        if ax.lines:
            ax.legend(fontsize=8)
        return solara.FigureMatplotlib(fig, format="png")

    def SpaceView(model):
        """Agents in the model's space, coloured by their dominant trait."""
        fig = Figure(figsize=(5.6, 4.2), layout="constrained")
        ax = fig.subplots()
        _frame_space(ax, model_space(model))
        palette_of = colours(trait_names_of(model))
        points: dict[str, list] = {t: [] for t in palette_of}
        for agent in model.agents:
            if not isinstance(agent, PersonalityAgent):
                continue
            where = _where(agent)
            if where is not None:
                points[agent.dominant_trait].append(where)
        for trait, xy in points.items():
            if xy:
                xs, ys = zip(*xy, strict=True)
                ax.scatter(xs, ys, s=30, color=palette_of[trait], label=f"{trait} dominant")
        ax.set_aspect("equal")
        ax.set_title("agents by dominant trait", fontsize=10)
        if any(points.values()):  # beside the space: inside it, it hid agents
            ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=False)
        return solara.FigureMatplotlib(fig, format="png")

    def Summary(model):
        traits = trait_names_of(model)
        means = {t: [a.trait(t) for a in model.agents if _has(a, t)] for t in traits}
        line = ", ".join(f"mean {t} {sum(v) / len(v):.3f}" for t, v in means.items() if v)
        with solara.Column(classes=["abm-summary"], gap="4px") as summary:
            solara.Text(f"Step {model.steps}: {len(model.agents)} agents")
            solara.Text(line or "no personality agents")
        return summary

    @solara.component
    def Page():
        model = solara.use_memo(lambda: model_cls(rng=42), dependencies=[])
        components: list[Any] = []
        if model_space(model) is not None:
            components.append(SpaceView)
        components += [TraitMeans, Summary]
        solara.Style(GRID_CSS)
        return SolaraViz(model, components=components, model_params=params, name=title)

    return Page


def _frame_space(ax: Any, space: Any) -> None:
    """Axis limits covering the whole space: a grid's cells, a continuous space's box."""
    dims = getattr(space, "dimensions", None)
    if isinstance(dims, tuple | list) and len(dims) >= 2:
        ax.set(xlim=(-0.5, dims[0] - 0.5), ylim=(-0.5, dims[1] - 0.5))
    elif hasattr(space, "x_min"):
        ax.set(xlim=(space.x_min, space.x_max), ylim=(space.y_min, space.y_max))


def _has(agent: Any, trait: str) -> bool:
    return isinstance(agent, PersonalityAgent) and trait in agent.trait_names


def _where(agent: Any) -> tuple[float, float] | None:
    """An agent's (x, y): its cell's coordinate on a grid, its position in a continuous space."""
    cell = getattr(agent, "cell", None)
    if cell is not None:
        x, y = cell.coordinate[:2]
        return float(x), float(y)
    position = getattr(agent, "position", None)
    if position is not None and len(position) >= 2:
        return float(position[0]), float(position[1])
    return None


def app_source(scenario: str) -> str:
    """The text of a one-line Solara app serving the generic page of ``scenario``."""
    return (
        f'"""Generic abm viz page of {scenario!r} (written by `abm viz`)."""\n\n'
        "from abm.viz import scenario_page\n\n"
        f"Page = scenario_page({scenario!r})\n"
    )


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
