"""The generic page of any model: the layout of the three scenario pages
(:class:`abm.page.ScenarioPage`: Step / Play / Reset, inputs showing their values and help,
"Changes apply on Reset", an integer step counter, a finished state) filled from the model:

- its Mesa space (``model.grid`` or ``model.space``): orthogonal and hexagonal grids with a
  property layer as a heat map (the first, or the one the class names in ``page_layer``;
  its colour bar spans the values the layer has held; hex cells are drawn where the grid's
  neighbour links put them, :func:`hex_centre`),
  continuous spaces, networks (positions from the model's ``layout`` / ``pos`` mapping, else
  from the space's cells, else a spring layout seeded with 0, computed once), the older
  ``mesa.space`` grids too; agents coloured by their dominant trait, other agents grey, or
  by what the class names in ``page_color`` (:class:`AgentColours`: any agent attribute or
  a function of the agent, categorical with a legend of its values, or numeric with a
  colour bar);
- the trait means (now, and over time from the ``mean_<trait>`` reporters);
- the model's own DataCollector model reporters, one small plot each: every one, or those
  the class names in ``page_reporters``;
- the components the class lists in ``page_components`` (functions model -> element) and
  those passed to :func:`scenario_page`.

The figures are drawn once and then only updated (:class:`abm.page.LiveFigure`), as on the
scenario pages. Nothing reads the model's random generators: watching a run leaves it as is.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from abm.core.agent import PersonalityAgent
from abm.core.mesa_compat import collection_times
from abm.core.model import build_model
from abm.core.validation import check_int
from abm.pages.page import (
    LiveFigure,
    ScenarioPage,
    figure,
    grown,
    image,
    integer_axis,
    read_while_playing,
    summary,
)
from abm.pages.space_figure import BAR_GAP as BAR_GAP
from abm.pages.space_figure import BAR_TOP as BAR_TOP
from abm.pages.space_figure import BOTTOM as BOTTOM
from abm.pages.space_figure import FLAT_HEXAGON as FLAT_HEXAGON
from abm.pages.space_figure import HEXAGON as HEXAGON
from abm.pages.space_figure import LAYER_COLOURS as LAYER_COLOURS
from abm.pages.space_figure import MAX_CATEGORIES as MAX_CATEGORIES
from abm.pages.space_figure import MIN_BAR as MIN_BAR
from abm.pages.space_figure import PALETTE, SpaceFigure, _Limits, _number, model_space
from abm.pages.space_figure import SIDE_X as SIDE_X
from abm.pages.space_figure import TOP as TOP
from abm.pages.space_figure import AgentColours as AgentColours
from abm.pages.space_figure import hex_centre as hex_centre
from abm.pages.space_figure import hex_centres as hex_centres
from abm.pages.viz_inputs import SEED, parameter_inputs

#: At most this many reporters are plotted (name the others out with ``page_reporters``).
MAX_REPORTERS = 12


def trait_names_of(model: Any) -> list[str]:
    """Every trait name of the model's PersonalityAgents, in first-seen order."""
    names: dict[str, None] = {}
    for agent in model.agents:
        if isinstance(agent, PersonalityAgent):
            names.update(dict.fromkeys(agent.trait_names))
    return list(names)


def page_reporters(model: Any) -> list[str]:
    """The model reporters the page plots: those the class names in ``page_reporters``, else
    every model reporter of its DataCollector but the trait means and spreads (the trait
    figure shows those). A name the DataCollector does not have is a ValueError."""
    collector = getattr(model, "datacollector", None)
    reporters = list(getattr(collector, "model_reporters", {}) or {})
    named = getattr(type(model), "page_reporters", None)
    if named is not None:
        missing = [n for n in named if n not in reporters]
        if missing:
            raise ValueError(
                f"page_reporters names {missing}, which the model's DataCollector does not "
                f"collect (it has {reporters})"
            )
        return list(named)
    standard = {f"{kind}_{t}" for t in trait_names_of(model) for kind in ("mean", "std")}
    return [n for n in reporters if n not in standard]


def collected(model: Any, name: str) -> tuple[np.ndarray, np.ndarray]:
    """A model reporter's collected values (nan where not a number) and the time of each."""
    collector = getattr(model, "datacollector", None)
    values = list(getattr(collector, "model_vars", {}).get(name, ()))
    times = list(collection_times(collector) or ())  # Mesa: model.time
    n = min(len(values), len(times)) if times else len(values)
    y = np.array([_number(v) for v in values[:n]], dtype=float)
    x = np.asarray(times[:n], dtype=float) if times else np.arange(n, dtype=float)
    return x, y


class ReportersFigure:
    """The model's own reporters over time: one small axis each (two columns)."""

    def __init__(self, names: Sequence[str]) -> None:
        self.names = list(names)[:MAX_REPORTERS]
        n = len(self.names)
        cols = 1 if n == 1 else 2
        rows = math.ceil(n / cols)
        fig = figure(7.4, 0.5 + 1.9 * rows, left=0.1, right=0.97, bottom=0.5 / (0.5 + 1.9 * rows))
        fig.subplots_adjust(top=1 - 0.3 / (0.5 + 1.9 * rows), hspace=0.55, wspace=0.3)
        self.live = live = LiveFigure(fig)
        axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False).ravel())
        self.axes, self.lines, self.limits = [], [], []
        for i, ax in enumerate(axes):
            if i >= n:
                ax.set_visible(False)
                continue
            ax.set_title(self.names[i], fontsize=9)
            ax.tick_params(labelsize=7)
            integer_axis(ax.xaxis)
            if i >= n - cols:
                ax.set_xlabel("step", fontsize=8)
            self.axes.append(ax)
            self.lines.append(live.moving(ax.plot([], [], color=f"C{i % 10}", lw=1.2)[0]))
            self.limits.append(_Limits())

    def png(self, model: Any) -> bytes:
        key = []
        for name, ax, line, limits in zip(
            self.names, self.axes, self.lines, self.limits, strict=True
        ):
            x, y = collected(model, name)
            line.set_data(x, y)
            xmax = grown(float(x[-1]) if len(x) else 0.0, 50, 50)
            low, high = limits.cover(y)
            ax.set(xlim=(0, xmax), ylim=(low, high))
            key.append((xmax, low, high))
        return self.live.png(static_key=tuple(key))


class TraitsFigure:
    """The trait means now (bars) and over time (lines of the collected ``mean_<trait>``)."""

    def __init__(self, traits: Sequence[str]) -> None:
        self.traits = list(traits)
        fig = figure(7.4, 2.8, left=0.08, right=0.8, bottom=0.17, top=0.88, wspace=0.3)
        self.live = live = LiveFigure(fig)
        bar_ax, self.ax = fig.subplots(1, 2, width_ratios=(0.4, 1.0))
        colours = [PALETTE(i % 10) for i in range(len(self.traits))]
        bars = bar_ax.bar(self.traits, np.zeros(len(self.traits)), color=colours)
        self.bars = [live.moving(bar) for bar in bars]
        bar_ax.set(ylim=(0, 1.02), ylabel="mean trait value")
        bar_ax.tick_params(axis="x", labelsize=7, rotation=30 if len(self.traits) > 3 else 0)
        bar_ax.set_title("trait means now", fontsize=10)
        self.lines = {}
        for trait, colour in zip(self.traits, colours, strict=True):
            line = self.ax.plot([], [], color=colour, lw=1.2, label=trait)[0]
            self.lines[trait] = live.moving(line)
        self.ax.set(xlabel="step", ylabel="mean trait value", ylim=(-0.02, 1.02))
        self.ax.set_title("trait means over time (mean_<trait>)", fontsize=10)
        integer_axis(self.ax.xaxis)
        if self.traits:
            self.ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))

    def png(self, model: Any) -> bytes:
        means = trait_means(model)
        for trait, bar in zip(self.traits, self.bars, strict=True):
            bar.set_height(means.get(trait, 0.0))
        last = 0.0
        for trait, line in self.lines.items():
            x, y = collected(model, f"mean_{trait}")
            line.set_data(x, y)
            last = max(last, float(x[-1]) if len(x) else 0.0)
        xmax = grown(max(last, model.steps), 50, 50)
        self.ax.set_xlim(0, xmax)
        return self.live.png(static_key=xmax)


def trait_means(model: Any) -> dict[str, float]:
    """Each trait's mean over the model's PersonalityAgents now."""
    sums: dict[str, list[float]] = {}
    for agent in model.agents:
        if isinstance(agent, PersonalityAgent):
            for name, value in zip(agent.trait_names, agent.traits, strict=True):
                sums.setdefault(name, []).append(float(value))
    return {t: sum(v) / len(v) for t, v in sums.items()}


#: A ``page_color`` with more distinct numbers than this (or any fraction) is numeric.
def finished_text(model: Any) -> str:
    """The finished state: the step the model stopped at."""
    return f"Finished at step {model.steps} (the model stopped). Press Reset to run again."


def summary_lines(model: Any, reporters: Sequence[str]) -> list[str]:
    """The numbers behind the figures: agents, trait means, each reporter's latest value."""
    n_personality = sum(isinstance(a, PersonalityAgent) for a in model.agents)
    lines = [f"Step {model.steps}: {len(model.agents)} agents"]
    if n_personality:  # a model without traits is not told it has none
        lines[0] += f", {n_personality} with traits"
    means = trait_means(model)
    if means:
        lines.append("Trait means: " + ", ".join(f"{t} {m:.3f}" for t, m in means.items()))
    latest = []
    for name in reporters:
        _, y = collected(model, name)
        if len(y):
            latest.append(f"{name} {y[-1]:.4g}")
    if latest:
        lines.append("Latest: " + ", ".join(latest))
    if len(reporters) > MAX_REPORTERS:
        lines.append(
            f"Plotted: the first {MAX_REPORTERS} of {len(reporters)} reporters "
            "(the class's page_reporters names those to plot)"
        )
    return lines


def scenario_page(
    model_cls: type | str,
    *,
    name: str | None = None,
    components: Sequence[Callable] = (),
    reporters: Sequence[str] | None = None,
    render_interval: int = 1,
):
    """A Solara ``Page`` component: the generic page of ``model_cls`` (a class, a registered
    name or ``package.module:Class``), laid out as the scenario pages (abm.page.ScenarioPage).

    One model per browser session, built with its defaults and the seed 42 as ``abm run``
    builds it (:func:`abm.model.build_model`: ``rng=``, ``seed=`` or a Mesa Scenario's);
    Reset passes the model only the parameters the user changed, and the seed.
    ``components`` (functions model -> element) are added below the built-in figures, after
    the class's ``page_components``; ``reporters`` overrides the class's ``page_reporters``.
    """
    import solara

    from abm.core.scenarios import resolve_model

    if isinstance(model_cls, str):
        name = name or (None if ":" in model_cls else model_cls)
        model_cls = resolve_model(model_cls)
    doc = (model_cls.__doc__ or "").strip().splitlines()
    title = name or (f"{model_cls.__name__}: {doc[0]}" if doc else model_cls.__name__)
    params = parameter_inputs(model_cls)
    render_interval = check_int("render_interval", render_interval, low=1)
    extra = [*(getattr(model_cls, "page_components", None) or ()), *components]
    for component in extra:
        if not callable(component):
            raise ValueError(
                f"page components must be functions model -> element; got {component!r:.60}"
            )

    def chosen_reporters(model: Any) -> list[str]:
        if reporters is None:
            return page_reporters(model)
        known = list(getattr(getattr(model, "datacollector", None), "model_reporters", {}))
        missing = [r for r in reporters if r not in known]
        if missing:
            raise ValueError(f"reporters {missing} are not collected by the model ({known})")
        return list(reporters)

    def Space(model):
        view = solara.use_memo(lambda: SpaceFigure(model, trait_names_of(model)), [model])
        return image(read_while_playing(lambda: view.png(model)))

    def Traits(model):
        view = solara.use_memo(lambda: TraitsFigure(trait_names_of(model)), [model])
        return image(read_while_playing(lambda: view.png(model)))

    def Reporters(model):
        view = solara.use_memo(lambda: ReportersFigure(chosen_reporters(model)), [model])
        return image(read_while_playing(lambda: view.png(model)))

    def Summary(model):
        finished = None if model.running else finished_text(model)
        lines = read_while_playing(lambda: summary_lines(model, chosen_reporters(model)))
        return summary(lines, finished)

    defaults = {name: spec["value"] for name, spec in params.items() if name != "rng"}

    def build(values: dict) -> Any:
        changed = {k: v for k, v in values.items() if k != "rng" and v != defaults.get(k)}
        return build_model(model_cls, changed, values.get("rng", SEED["value"]))

    def make_model():
        return build({})

    probe = make_model()
    rows: list[list[Callable]] = [[Summary]]
    if model_space(probe) is not None:
        rows.append([Space])
    if trait_names_of(probe):
        rows.append([Traits])
    if chosen_reporters(probe):
        rows.append([Reporters])
    rows += [[component] for component in extra]

    @solara.component
    def Page():
        return ScenarioPage(
            make_model=make_model,
            model_params=params,
            rows=rows,
            name=title,
            finished=finished_text,
            render_interval=render_interval,
            build=build,
        )

    return Page
