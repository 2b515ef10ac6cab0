"""The page layout the three scenario apps share: a Step / Play / Reset controller (Mesa's,
but a batch of steps stops where the run ends), inputs that show their values, an integer
step counter, a finished state, and matplotlib figures that are drawn once and then only
updated (cheap enough to watch a mission play).

Every app composes ``ScenarioPage`` with its own figures and summary; nothing here knows a
scenario. Why not ``SolaraViz`` itself: it shows slider values only while dragging, the
time as a float, a "Page 0" tab, and lays components in a draggable grid that crops them.
Why not Mesa's ``ModelController``: it plays the whole render interval after the run has
ended ("Iteration 120 of 100" for an interval of 40).
"""

from __future__ import annotations

import io
import math
import time
import traceback
from collections.abc import Callable, Sequence
from typing import Any

import reacton.ipywidgets as rw
import solara
from matplotlib.artist import Artist
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator
from mesa.visualization.utils import force_update, update_counter
from PIL import Image

from abm.core.errors import ModelError, model_cause


def stay_offline() -> None:
    """Switch off what Solara fetches from outside the machine when a page is shown in a
    notebook: its one-time Jupyter check (hidden iframes loading
    ``https://solara.dev/static/public/success.html?check=purejs`` and ``check=widget``,
    added by ``AppLayout`` in a notebook until ``~/.solara/.jupyter_checked`` exists) and
    its usage telemetry (posted to Mixpanel from the kernel). ``abm viz`` turns the server's
    telemetry off through its environment; this covers the notebook kernel. Called when
    this module is imported."""
    import solara.checks
    import solara.server.settings

    solara.server.settings.telemetry.mixpanel_enable = False
    # Solara has no setting for the check; AppLayout looks this function up at each render
    solara.checks.should_perform_jupyter_check = lambda: False


stay_offline()


def hide_banner() -> None:
    """Switch off Solara's "This website runs on Solara" banner: it is pinned to the
    window's bottom right corner, over whichever chart scrolls under it (a legend at
    1400x1000, a chart's corner at 1280x800). ``abm viz`` sets it in the server's
    environment (``SOLARA_THEME_SHOW_BANNER``); this covers ``solara run app.py``.
    Called when this module is imported."""
    import solara.server.settings

    solara.server.settings.theme.show_banner = False


hide_banner()

#: PNG compression 1 of 9: a third of the encoding time of the default at similar size.
PNG_COMPRESS_LEVEL = 1
#: The page's CSS: the summary as a card, figures shrinking to their column.
PAGE_CSS = """
.abm-summary { font-size: 14px; line-height: 1.45; }
.abm-help { font-size: 12px; color: #555; margin: -6px 0 10px 0; line-height: 1.3; }
.abm-finished { font-weight: 600; color: #1b5e20; }
.abm-row { display: grid; gap: 8px; align-items: start; }
.abm-row > * { min-width: 0; }
"""


class LiveFigure:
    """A matplotlib figure rendered by blitting: the static part (axes, ticks, labels, legend,
    background image) is drawn once per ``static_key`` and kept as pixels; each frame only
    redraws the artists marked moving, then encodes the pixels as PNG.

    A new figure each render costs ~150 ms here (layout, colour bar, image resampling, PNG);
    restoring the pixels and drawing a few moving artists costs a few ms.
    """

    def __init__(self, figure: Figure) -> None:
        self.figure = figure
        self.canvas = FigureCanvasAgg(figure)
        self._moving: list[Artist] = []
        self._background = None
        self._key: Any = object()

    def moving(self, *artists: Artist):
        """Mark artists as redrawn every frame (their data may change); return the first."""
        for artist in artists:
            artist.set_animated(True)
            self._moving.append(artist)
        return artists[0] if len(artists) == 1 else artists

    def png(self, static_key: Any = None) -> bytes:
        """The current frame; the static part is redrawn only when ``static_key`` changes
        (pass everything it depends on: axis limits, titles that change)."""
        if static_key != self._key or self._background is None:
            self.canvas.draw()  # draws everything not animated
            self._background = self.canvas.copy_from_bbox(self.figure.bbox)
            self._key = static_key
        else:
            self.canvas.restore_region(self._background)
        for artist in self._moving:
            self.figure.draw_artist(artist)
        width, height = self.canvas.get_width_height()
        rgba = Image.frombuffer("RGBA", (width, height), self.canvas.buffer_rgba(), "raw")
        image = rgba.convert("RGB")  # the figure is opaque: a quarter less to compress
        out = io.BytesIO()
        image.save(out, format="png", compress_level=PNG_COMPRESS_LEVEL)
        return out.getvalue()


def read_while_playing(read: Callable[[], Any], attempts: int = 5) -> Any:
    """``read()``, tried again if Play's thread stepped the model under it: Mesa steps in a
    worker thread, so a read that iterates a growing dict (the DataCollector's agent
    records) can fail with "dictionary changed size during iteration"."""
    for attempt in range(attempts):
        try:
            return read()
        except RuntimeError as error:
            if "changed size during iteration" not in str(error) or attempt == attempts - 1:
                raise
    raise AssertionError("unreachable")  # pragma: no cover


def figure(width: float, height: float, **margins: float) -> Figure:
    """A figure with fixed margins (fractions), roomy enough for labels at any limits: a
    layout engine would recompute them, and clip nothing only while they fit."""
    fig = Figure(figsize=(width, height), dpi=100)
    fig.subplots_adjust(**{"left": 0.1, "right": 0.97, "bottom": 0.14, "top": 0.9, **margins})
    return fig


def image(png: bytes, width: int | None = None):
    """A PNG on the page, shrinking to fit its column (never cropped)."""
    style = {"max_width": "100%", "height": "auto"}
    if width:
        style["width"] = f"{width}px"
    return rw.Image(value=png, format="png", layout=style)


def integer_axis(*axes) -> None:
    """Integer quantities (robots, games, steps) get integer ticks."""
    for axis in axes:
        axis.set_major_locator(MaxNLocator(nbins=7, integer=True))


def grown(value: float, minimum: float, step: float) -> float:
    """An axis limit that grows in steps: ``minimum``, then the next multiple of ``step``
    above ``value`` (so the static part is redrawn once per ``step``, not every frame)."""
    if not math.isfinite(value) or value <= minimum:
        return minimum
    return step * math.ceil(value / step + 1e-9)


def summary(lines: Sequence[str], finished: str | None = None):
    """The numbers behind the plots, as text; the finished state in bold when there is one.

    Plain text: solara.Markdown would fetch KaTeX, which solara-assets does not ship."""
    with solara.Column(classes=["abm-summary"], gap="2px") as column:
        if finished:
            solara.Text(finished, classes=["abm-finished"])
        for line in lines:
            solara.Text(line)
    return column


def _defaults(model_params: dict) -> dict:
    return {name: spec["value"] for name, spec in model_params.items()}


def _shown(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


@solara.component
def ParameterInputs(model_params: dict, values: solara.Reactive[dict]):
    """Every parameter with its current value in its label; choices explained under them.

    A spec is Mesa's ({"type", "value", "label", "min", "max", "step", "values"}) plus
    "help": a sentence, or for a Select a dict choice -> sentence; and "max_from": the name
    of another parameter bounding this slider's maximum (fixed courageous <= robots).
    """
    current = values.value

    for name, spec in model_params.items():
        value = current.get(name, spec["value"])
        label = spec.get("label", name)

        def set_value(v, name=name):
            values.value = {**values.value, name: v}

        kind = spec["type"]
        if kind in ("SliderInt", "SliderFloat"):
            high = spec["max"]
            if "max_from" in spec:
                high = min(high, current.get(spec["max_from"], high))
                if value > high:  # the bound moved below the value: follow it
                    value = high
                    set_value(high)
            slider = solara.SliderInt if kind == "SliderInt" else solara.SliderFloat
            slider(
                f"{label}: {_shown(value)}",
                value=value,
                on_value=set_value,
                min=spec["min"],
                max=high,
                step=spec["step"],
            )
        elif kind == "InputInt":
            solara.InputInt(label, value=value, on_value=set_value, continuous_update=True)
        elif kind == "InputFloat":  # a number no slider position holds (abm.viz.slider_step)
            solara.InputFloat(label, value=value, on_value=set_value, continuous_update=True)
        elif kind == "Select":
            solara.Select(label, value=value, values=list(spec["values"]), on_value=set_value)
        elif kind == "Checkbox":
            solara.Checkbox(label=label, value=value, on_value=set_value)
        else:
            raise ValueError(f"parameter {name!r}: type {kind!r} is not supported")
        helptext = spec.get("help")
        if isinstance(helptext, dict):
            helptext = helptext.get(value)
        if helptext:
            solara.Text(helptext, classes=["abm-help"])


def advance(model: Any, steps: int, stop: Callable[[], bool] = lambda: False) -> int:
    """Step ``model`` up to ``steps`` times, never past its end (``model.running`` False)
    and not after ``stop()`` says so; return the steps taken."""
    taken = 0
    while taken < steps and model.running and not stop():
        model.step()
        taken += 1
    return taken


@solara.component
def Controller(
    model: solara.Reactive,
    parameters: solara.Reactive[dict],
    play_interval: solara.Reactive[int],
    render_interval: solara.Reactive[int],
    build: Callable[[dict], Any] | None = None,
):
    """Reset, Play / pause and Step, as Mesa's ``ModelController`` lays them out; a Step
    or a frame of Play takes ``render_interval`` steps or fewer: it stops at the run's end.
    Play runs in a worker thread (Solara's task); the figures read the model meanwhile, so
    what they read must tolerate a step under them (``abm.collect.ArrayCollector`` does).

    Reset builds the model with ``build(parameters)``, by default the model's class called
    with the parameters as keywords; a value the model refuses is shown, the model kept."""
    playing = solara.use_reactive(False)
    running = solara.use_reactive(bool(model.value.running))
    error = solara.use_reactive(None)

    def play_loop() -> None:
        try:
            while playing.value and running.value:
                time.sleep(play_interval.value / 1000)
                advance(model.value, render_interval.value, stop=lambda: not playing.value)
                running.value = bool(model.value.running)
                force_update()
            playing.value = False  # finished: the button reads Play again (disabled)
        except Exception as exc:
            error.value = f"error in step: {exc}"
            traceback.print_exc()

    solara.lab.use_task(play_loop, dependencies=[playing.value, running.value])

    def step() -> None:
        advance(model.value, render_interval.value)
        running.value = bool(model.value.running)
        force_update()

    def reset() -> None:
        playing.value = False
        error.value = None
        try:
            if build is None:
                model.value = type(model.value)(**parameters.value)
            else:
                model.value = build(parameters.value)
        except (ValueError, ModelError) as exc:  # a typed value the model refuses
            error.value = f"cannot build the model: {model_cause(exc)}"
        running.value = bool(model.value.running)
        force_update()

    def play_pause() -> None:
        playing.value = not playing.value

    with solara.Row(justify="space-between"):
        solara.Button(label="Reset", color="primary", on_click=reset)
        solara.Button(
            label="❚❚" if playing.value else "▶",
            color="primary",
            on_click=play_pause,
            disabled=not running.value,
        )
        solara.Button(
            label="Step",
            color="primary",
            on_click=step,
            disabled=playing.value or not running.value,
        )
    if error.value:
        solara.Error(label=error.value)


@solara.component
def StepCounter(model, finished: Callable[[Any], str | None]):
    """The step as an integer, and the finished state once the model stops."""
    update_counter.get()
    solara.Text(f"Step: {model.steps}")
    done = None if model.running else finished(model)
    if done:
        solara.Text(done, classes=["abm-finished"])


@solara.component
def _Live(component: Callable, model):
    """Re-render a component on every Step / Play frame (Mesa's update counter)."""
    update_counter.get()
    return component(model)


#: Controls and parameters side by side above the figures (in a notebook).
_INLINE_COLUMNS = "grid-template-columns: repeat(2, minmax(0, 1fr))"


def controls_in_sidebar() -> bool:
    """Whether the page is served by Solara's server (``abm viz``, ``solara run``), where
    the sidebar is open beside the figures. In a notebook Solara folds the sidebar behind
    the app bar's menu button, where nobody finds the controls: they go above the figures."""
    using_server = getattr(solara, "_using_solara_server", None)
    return bool(using_server()) if callable(using_server) else True


@solara.component
def ScenarioPage(
    *,
    make_model: Callable[[], Any],
    model_params: dict,
    rows: Sequence[Sequence[Callable]],
    name: str,
    finished: Callable[[Any], str],
    play_interval: int = 100,
    render_interval: int = 1,
    build: Callable[[dict], Any] | None = None,
):
    """A scenario's page: controls, parameters and step counter in the sidebar (above the
    figures in a notebook); ``rows`` of components (each a function model -> element) in
    the main panel. Reset builds the model with ``build(values)`` (see :func:`Controller`)."""
    initial = solara.use_memo(make_model, [])
    model = solara.use_reactive(initial)
    parameters = solara.use_reactive(_defaults(model_params))
    play = solara.use_reactive(play_interval)
    render = solara.use_reactive(render_interval)

    solara.Style(PAGE_CSS)
    with solara.AppBar():
        solara.AppBarTitle(name)

    def controls() -> None:
        with solara.Card("Controls"):
            # in tens of ms, or ms for an interval that is no multiple of ten: the slider's
            # positions hold the page's interval (the browser moves a value to a position)
            low = 10 if play_interval % 10 == 0 else 1
            solara.SliderInt(
                f"Play interval: {play.value} ms",
                value=play,
                min=low,
                max=max(500, play_interval),
                step=low,
            )
            solara.SliderInt(
                f"Render interval: {render.value} steps", value=render, min=1, max=100, step=1
            )
            Controller(model, parameters, play, render, build=build)
            StepCounter(model.value, finished)
        with solara.Card("Model parameters"):
            solara.Text("Changes apply on Reset.", classes=["abm-help"])
            ParameterInputs(model_params, parameters)

    if controls_in_sidebar():
        with solara.Sidebar(), solara.Column():
            controls()
    else:  # a notebook folds the sidebar behind the app bar's menu: show them above
        with solara.Div(classes=["abm-row", "abm-inline-controls"], style=_INLINE_COLUMNS):
            controls()
    with solara.Column(gap="8px"):
        for row in rows:
            columns = f"grid-template-columns: repeat({len(row)}, minmax(0, 1fr))"
            with solara.Div(classes=["abm-row"], style=columns):
                for component in row:
                    _Live(component, model.value)
