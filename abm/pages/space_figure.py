"""The generic page's space figure (:class:`SpaceFigure`): any Mesa space drawn (continuous,
grids, hexagons, networks, a property layer beneath), its agents coloured by a reporter
(:class:`AgentColours`)."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib import colormaps
from matplotlib.collections import LineCollection, PolyCollection
from matplotlib.colors import ListedColormap, Normalize, to_rgba
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from abm.core.agent import PersonalityAgent
from abm.core.mesa_compat import given_position, property_layers, space_cells
from abm.pages.page import (
    LiveFigure,
    figure,
    integer_axis,
)
from abm.pages.viz_inputs import page_color_of

#: The trait colours (a trait keeps its colour in every figure).
PALETTE = colormaps["tab10"]
#: A property layer's colours: the light half of grey, so the trait colours stay readable.
LAYER_COLOURS = ListedColormap(colormaps["Greys"](np.linspace(0.0, 0.55, 256)), name="layer")
#: A hexagonal cell's corners around its centre, size 1 (centre to corner): pointy top for
#: ``mesa.discrete_space.HexGrid`` (rows offset), flat top for ``mesa.space``'s hex grids
#: (columns offset). Neighbouring centres are sqrt(3) apart in both (:func:`hex_centres`).
HEXAGON = np.array([(math.cos(a), math.sin(a)) for a in np.pi / 6 + np.arange(6) * np.pi / 3])
FLAT_HEXAGON = np.array([(math.cos(a), math.sin(a)) for a in np.arange(6) * np.pi / 3])
#: The space figure's margins (figure fractions): the legend's and the colour bar's left
#: edge right of the axes, the legend's top, the colour bar's bottom and highest top, its
#: least height, and the room its title takes between the legend and the bar.
SIDE_X, TOP, BOTTOM, BAR_TOP, MIN_BAR, BAR_GAP = 0.72, 0.92, 0.1, 0.55, 0.12, 0.07


def model_space(model: Any) -> Any:
    """The model's Mesa space (``model.grid`` or ``model.space``), or None."""
    for name in ("grid", "space"):
        space = getattr(model, name, None)
        if space is not None:
            return space
    return None


def _number(value: Any) -> float:
    if isinstance(value, bool | int | float | np.integer | np.floating):
        return float(value)
    return math.nan


class _Limits:
    """An axis range that only grows (padded by a tenth), so a figure's static part is
    redrawn when the data leave it, not every frame."""

    def __init__(self, low: float | None = None, high: float | None = None) -> None:
        self.low, self.high = low, high

    def cover(self, values: np.ndarray) -> tuple[float, float]:
        finite = values[np.isfinite(values)] if len(values) else values
        if len(finite):
            lo, hi = float(finite.min()), float(finite.max())
            if self.low is None or lo < self.low or hi > self.high:
                lo = min(lo, self.low) if self.low is not None else lo
                hi = max(hi, self.high) if self.high is not None else hi
                pad = (hi - lo) / 10 or max(abs(hi), 1.0) / 10
                self.low, self.high = lo - pad, hi + pad
        if self.low is None:
            return (0.0, 1.0)
        return (self.low, self.high)


MAX_CATEGORIES = 10


class AgentColours:
    """How the space figure colours agents by what the model class names in ``page_color``
    (as a Mesa ``agent_portrayal`` colours them):

    - an agent attribute's name, ``page_color = "type"``;
    - a function of the agent, ``page_color = lambda agent: agent.wealth > 2``;
    - either of those mapped to its colours, ``page_color = {"type": {0: "tab:blue",
      1: "tab:red"}}`` (categorical), or to a colormap, ``{"wealth": "viridis"}`` (numeric).

    Numbers with more than :data:`MAX_CATEGORIES` distinct values (or any fraction) among
    the agents when the page opens are numeric (a colour bar whose range only grows); the
    rest are categorical (a legend of the values: ``type 0``, ``type 1``). Agents without
    the attribute are drawn as the other agents (grey crosses). The declaration is checked
    by :func:`abm.viz.page_color_of` (``abm viz`` checks it before serving).
    """

    def __init__(self, model: Any, spec: str | Callable, given: Any = None) -> None:
        if isinstance(spec, str):
            self.name = spec
            self.read: Callable[[Any], Any] = lambda agent: getattr(agent, spec)
        else:
            self.name = getattr(spec, "__name__", "colour")
            if self.name in ("<lambda>", "page_color"):  # a name that says nothing
                self.name = "colour"
            self.read = spec
        values = [v for v in map(self.value, model.agents) if v is not None]
        if isinstance(given, str):
            if given not in colormaps:
                raise ValueError(f"page_color's colormap {given!r} is not a matplotlib colormap")
            self.cmap, self.categories = colormaps[given], None
        elif given is None and _is_numeric(values):
            self.cmap, self.categories = colormaps["viridis"], None
        else:
            self.cmap = None
            try:
                fixed = {k: to_rgba(c) for k, c in (given or {}).items()}
            except ValueError as exc:
                raise ValueError(f"page_color's colours: {exc}") from None
            self.categories: dict[Any, tuple] | None = fixed
            for v in _sorted(set(values)):
                self.category(v)
        self.limits = _Limits()

    @property
    def numeric(self) -> bool:
        return self.cmap is not None

    def value(self, agent: Any) -> Any:
        """The agent's value, or None if it has none (drawn as the other agents)."""
        try:
            return self.read(agent)
        except AttributeError:
            return None

    def category(self, value: Any) -> tuple:
        """A categorical value's colour, the next of the palette for a value not seen yet."""
        if value not in self.categories:
            self.categories[value] = PALETTE(len(self.categories) % 10)
        return self.categories[value]

    def colours(self, values: list) -> np.ndarray:
        """RGBA rows for the agents' values (a numeric range grows to cover them)."""
        if not self.numeric:
            return np.array([self.category(v) for v in values]).reshape(-1, 4)
        numbers = np.array([_number(v) for v in values], dtype=float)
        low, high = self.limits.cover(numbers)
        return self.cmap(Normalize(low, high)(numbers)).reshape(-1, 4)

    def key(self) -> tuple:
        """What the legend or the colour bar shows (the figure's static part)."""
        if self.numeric:
            return (self.limits.low, self.limits.high)
        return tuple(self.categories)


def _is_numeric(values: list) -> bool:
    numbers = [v for v in values if isinstance(v, int | float | np.integer | np.floating)]
    if not values or len(numbers) < len(values) or any(isinstance(v, bool) for v in values):
        return False
    return len(set(numbers)) > MAX_CATEGORIES or any(float(v) != int(v) for v in numbers)


def _sorted(values: set) -> list:
    try:
        return sorted(values)
    except TypeError:
        return sorted(values, key=repr)


class SpaceFigure:
    """The model's Mesa space: a grid's first property layer (or ``page_layer``) as a heat
    map, a network's edges, a continuous space's box; agents as dots coloured by their
    dominant trait (other agents grey), or by the class's ``page_color`` (:class:`AgentColours`).
    The title says which: "agents by dominant trait", "agents by type", or just "agents"."""

    def __init__(self, model: Any, traits: Sequence[str]) -> None:
        self.space = space = model_space(model)
        self.traits = list(traits)
        self.colour = {t: PALETTE(i % 10) for i, t in enumerate(self.traits)}
        declared = page_color_of(model)
        self.by = AgentColours(model, *declared) if declared is not None else None
        self.layout = _node_layout(model, space)
        fig = figure(6.4, 4.6, left=0.08, right=0.7, bottom=BOTTOM, top=TOP)
        self.live = live = LiveFigure(fig)
        self.ax = ax = fig.subplots()
        self.layer, self.heat, self.heat_range = _layer(model, space), None, None
        if self.layer is not None:
            self._draw_layer(ax)
        if self.layout is not None:  # a network: its edges, drawn once
            graph = getattr(space, "G", None)
            edges = [
                (self.layout[u], self.layout[v])
                for u, v in (graph.edges() if graph is not None else ())
                if u in self.layout and v in self.layout
            ]
            ax.add_collection(LineCollection(edges, colors="0.8", linewidths=0.6, zorder=0))
        self.dots = live.moving(ax.scatter([], [], s=28, zorder=3, edgecolors="none"))
        self.others = live.moving(
            ax.scatter([], [], s=22, marker="x", color="0.45", zorder=2, linewidths=1)
        )
        self.box = _box(space, self.layout)
        self.xlim, self.ylim = _Limits(), _Limits()
        if self.box is not None:
            ax.set(xlim=self.box[0], ylim=self.box[1])
        ax.set_aspect("equal", adjustable="box")
        if self.layout is not None:  # a layout's coordinates mean nothing: no ticks
            ax.set(xticks=[], yticks=[])
        elif _dimensions(space) and not (_is_hex(space) or hasattr(space, "x_min")):
            integer_axis(ax.xaxis, ax.yaxis)  # cells
        if self.by is not None:
            what = f"agents by {self.by.name}"
        else:
            what = "agents by dominant trait" if self.traits else "agents"
        ax.set_title(f"{type(space).__name__}: {what}", fontsize=10)
        self.key_axes = None
        if self.by is not None and self.by.numeric:  # a colour bar above the layer's
            self.key_axes = fig.add_axes((0.74, 0.6, 0.025, 0.2))
            self.key_axes.set_title(self.by.name, fontsize=8, loc="left")
            self.key_axes.tick_params(labelsize=7)
        self._legend()
        if self.heat is not None:
            self._layer_bar(fig)

    def _legend(self) -> None:
        """The legend: the traits' or ``page_color``'s categories, and the other agents (all
        agents when there are neither); a numeric ``page_color`` has its colour bar."""
        if self.by is not None and not self.by.numeric:
            name, colours = self.by.name, self.by.categories
            handles = [
                Line2D([], [], ls="", marker="o", color=colours[value], label=f"{name} {value}")
                for value in _sorted(set(colours))
            ]
        else:
            handles = [
                Line2D([], [], ls="", marker="o", color=c, label=f"{t} dominant")
                for t, c in self.colour.items()
            ]
        coloured = self.by is not None or self.traits
        label = "other agents" if coloured else "agents"
        handles.append(Line2D([], [], ls="", marker="x", color="0.45", label=label))
        # at the figure's top right, not at the axes' corner: an equal-aspect axes (a wide
        # hex grid) is shorter than its box, and the legend came down onto the colour bar
        self.legend = self.ax.legend(
            handles=handles,
            fontsize=7,
            loc="upper left",
            bbox_to_anchor=(SIDE_X, TOP),
            bbox_transform=self.ax.figure.transFigure,
        )

    def _colour_bar(self) -> None:
        """A numeric ``page_color``'s colour bar, at the range it has grown to."""
        from matplotlib.cm import ScalarMappable
        from matplotlib.colorbar import Colorbar

        self.key_axes.clear()
        mappable = ScalarMappable(Normalize(*self.by.key()), cmap=self.by.cmap)
        Colorbar(self.key_axes, mappable)
        self.key_axes.set_title(self.by.name, fontsize=8, loc="left")
        self.key_axes.tick_params(labelsize=7)

    def _draw_layer(self, ax: Any) -> None:
        data = self.layer[1]
        if _is_hex(self.space):
            centres = hex_centres(self.space)
            xy = np.array(list(centres.values()))
            self.hex_index = tuple(np.array(list(centres)).T)
            values = np.asarray(data[self.hex_index], dtype=float)
            corners = FLAT_HEXAGON if _columns_offset(self.space) else HEXAGON
            self.heat = PolyCollection(xy[:, None, :] + corners, array=values, cmap=LAYER_COLOURS)
            ax.add_collection(self.heat)
        else:
            width, height = data.shape[:2]
            extent = (-0.5, width - 0.5, -0.5, height - 0.5)
            self.heat = ax.imshow(
                data.T, origin="lower", extent=extent, cmap=LAYER_COLOURS, interpolation="nearest"
            )
        self.live.moving(self.heat)
        self._clim(data)

    def _layer_bar(self, fig: Figure) -> None:
        """The layer's colour bar under the legend, its title clear of the legend's box."""
        renderer = self.live.canvas.get_renderer()
        legend = self.legend.get_window_extent(renderer).transformed(fig.transFigure.inverted())
        top = max(BOTTOM + MIN_BAR, min(BAR_TOP, legend.y0 - BAR_GAP))
        self.colour_bar_axes = cax = fig.add_axes((SIDE_X + 0.02, BOTTOM, 0.025, top - BOTTOM))
        fig.colorbar(self.heat, cax=cax)
        cax.set_title(self.layer[0], fontsize=8, loc="left")
        cax.tick_params(labelsize=7)

    def _clim(self, data: np.ndarray) -> tuple[float, float]:
        """The layer's colour limits: the least and greatest value it has held while drawn
        (not padded: the bar ends where the data do; a scale that only widens keeps a shade
        meaning one value from frame to frame). A layer that has held one value only gets
        a bar of width 1 around it."""
        finite = np.asarray(data, dtype=float)
        finite = finite[np.isfinite(finite)]
        if len(finite):
            lo, hi = float(finite.min()), float(finite.max())
            if self.heat_range is not None:
                lo, hi = min(lo, self.heat_range[0]), max(hi, self.heat_range[1])
            self.heat_range = (lo, hi)
        lo, hi = self.heat_range or (0.0, 1.0)
        limits = (lo, hi) if hi > lo else (lo - 0.5, hi + 0.5)
        self.heat.set_clim(*limits)
        return limits

    def png(self, model: Any) -> bytes:
        points, colours, others, values = [], [], [], []
        for agent in model.agents:
            xy = self.where(agent)
            if xy is None:
                continue
            if self.by is not None:
                value = self.by.value(agent)
                if value is None:
                    others.append(xy)
                else:
                    points.append(xy)
                    values.append(value)
            elif isinstance(agent, PersonalityAgent):
                points.append(xy)
                colours.append(self.colour.get(agent.dominant_trait, (0.3, 0.3, 0.3, 1.0)))
            else:
                others.append(xy)
        colour_key: tuple = ()
        if self.by is not None:
            before = self.by.key()
            colours = self.by.colours(values)
            colour_key = self.by.key()
            if colour_key != before and self.by.numeric:  # the numbers left the colour bar
                self._colour_bar()
            elif colour_key != before:  # a new category
                self._legend()
        self.dots.set_offsets(np.array(points).reshape(-1, 2))
        self.dots.set_facecolors(np.array(colours).reshape(-1, 4))
        self.others.set_offsets(np.array(others).reshape(-1, 2))
        key: tuple = ()
        if self.heat is not None:
            data = np.asarray(_layer(model, self.space)[1], dtype=float)
            if _is_hex(self.space):
                self.heat.set_array(data[self.hex_index])
            else:
                self.heat.set_data(data.T)
            key = self._clim(data)
        if self.box is None:  # a space without bounds: follow the agents
            allxy = np.array(points + others).reshape(-1, 2)
            if len(allxy):
                self.ax.set(xlim=self.xlim.cover(allxy[:, 0]), ylim=self.ylim.cover(allxy[:, 1]))
                key = (*key, *self.ax.get_xlim(), *self.ax.get_ylim())
        return self.live.png(static_key=(colour_key, key))

    def where(self, agent: Any) -> tuple[float, float] | None:
        """An agent's (x, y) on the plot: its cell's position (a network node's from the
        layout), its position in a continuous space, or its ``pos`` in a ``mesa.space``."""
        cell = getattr(agent, "cell", None)
        if cell is not None:
            if self.layout is not None:
                return self.layout.get(cell.coordinate)
            if _is_hex(self.space):
                return hex_centre(self.space, cell.coordinate)
            return _xy(cell.position)
        position = getattr(agent, "position", None)
        if position is not None:
            return _xy(position)
        pos = getattr(agent, "pos", None)
        if pos is None:
            return None
        if self.layout is not None:
            return self.layout.get(pos)
        if _is_hex(self.space):
            return hex_centre(self.space, pos)
        return _xy(pos)


def _xy(position: Any) -> tuple[float, float] | None:
    flat = np.asarray(position, dtype=float).ravel()
    return (float(flat[0]), float(flat[1])) if flat.size >= 2 else None


def _is_hex(space: Any) -> bool:
    return "hex" in type(space).__name__.lower()


def _columns_offset(space: Any) -> bool:
    """Whether a hex grid offsets its columns (``mesa.space``'s, flat top) rather than its
    rows (``mesa.discrete_space.HexGrid``, pointy top)."""
    return not hasattr(space, "all_cells")


def hex_centre(space: Any, coordinate: Any) -> tuple[float, float]:
    """Where a hex grid's cell is drawn: centres sqrt(3) apart exactly where the grid links
    cells as neighbours (the links are what the model uses).

    ``mesa.discrete_space.HexGrid`` links (col, row) to (col +- 1, row) and, in the rows
    above and below, to columns col - 1 and col from an odd row, col and col + 1 from an
    even one: even rows sit half a cell to the right, as Mesa's own ``HexSpaceDrawer`` draws
    them. Its cells' ``position`` (Mesa 3.5.1) shifts the odd rows instead, which puts 270 of
    the 858 neighbour pairs of a 16 x 10 grid apart (docs/upstream/mesa-hexgrid.md): it is
    not used. ``mesa.space``'s hex grids link (x, y) to (x +- 1, y) and (x +- 1, y + 1) in an
    even column, (x +- 1, y - 1) in an odd one: even columns sit half a cell higher."""
    col, row = int(coordinate[0]), int(coordinate[1])
    if _columns_offset(space):
        return (1.5 * col, math.sqrt(3) * (row + 0.5 * (1 - col % 2)))
    return (math.sqrt(3) * (col + 0.5 * (1 - row % 2)), 1.5 * row)


def hex_centres(space: Any) -> dict[tuple[int, int], tuple[float, float]]:
    """Every cell's centre (:func:`hex_centre`), by coordinate, in the layer array's order."""
    width, height = _dimensions(space)
    return {(c, r): hex_centre(space, (c, r)) for c in range(width) for r in range(height)}


def _is_network(space: Any) -> bool:
    return getattr(space, "G", None) is not None


def _node_layout(model: Any, space: Any) -> dict[Any, tuple[float, float]] | None:
    """A network's node positions: the model's ``layout`` or ``pos`` (node -> (x, y)), else
    those of the space's cells, else a spring layout seeded with 0, computed once (never
    from the model's generators: drawing must not change the run)."""
    if not _is_network(space):
        return None
    for name in ("layout", "pos"):
        given = getattr(model, name, None)
        if isinstance(given, Mapping) and given:
            return {node: _xy(xy) for node, xy in given.items()}
    from_cells = {}
    for node, cell in space_cells(space).items():
        xy = _xy(given_position(cell))
        if xy is None:
            break
        from_cells[node] = xy
    else:
        if from_cells:
            return from_cells
    import networkx as nx

    return {node: _xy(xy) for node, xy in nx.spring_layout(space.G, seed=0).items()}


def _layer(model: Any, space: Any) -> tuple[str, np.ndarray] | None:
    """The property layer the page shows: ``page_layer`` if the model names one, else the
    space's first (Mesa's discrete grids), as (name, 2-d array); None without layers."""
    layers = property_layers(space) or getattr(space, "properties", None)
    layers = {k: v for k, v in (layers or {}).items() if k != "empty"}  # Mesa's own layer
    if not layers:
        return None
    name = getattr(type(model), "page_layer", None) or next(iter(layers))
    if name not in layers:
        raise ValueError(
            f"page_layer {name!r} is not a property layer of the space ({list(layers)})"
        )
    data = np.asarray(layers[name].data)
    return (name, data) if data.ndim == 2 else None


def _box(space: Any, layout: dict | None) -> tuple[tuple[float, float], tuple[float, float]] | None:
    """The plot's limits: a grid's cells, a continuous space's box, a layout's extent."""
    if layout is not None:
        xy = np.array([v for v in layout.values() if v is not None]).reshape(-1, 2)
        if not len(xy):
            return None
        pad = max(float(np.ptp(xy)) / 20, 0.05)
        return (xy[:, 0].min() - pad, xy[:, 0].max() + pad), (
            xy[:, 1].min() - pad,
            xy[:, 1].max() + pad,
        )
    if hasattr(space, "x_min"):
        return (float(space.x_min), float(space.x_max)), (float(space.y_min), float(space.y_max))
    if _is_hex(space):  # the cells' centres and a corner's reach around them
        xy = np.array(list(hex_centres(space).values()))
        return (xy[:, 0].min() - 1.0, xy[:, 0].max() + 1.0), (
            xy[:, 1].min() - 1.0,
            xy[:, 1].max() + 1.0,
        )
    dims = _dimensions(space)
    if dims is not None:
        return (-0.5, dims[0] - 0.5), (-0.5, dims[1] - 0.5)
    return None


def _dimensions(space: Any) -> tuple[int, int] | None:
    dims = getattr(space, "dimensions", None)
    if isinstance(dims, tuple | list) and len(dims) >= 2:
        return int(dims[0]), int(dims[1])
    if hasattr(space, "width") and hasattr(space, "height"):
        return int(space.width), int(space.height)
    return None
