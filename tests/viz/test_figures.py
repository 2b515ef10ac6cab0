"""The pages' figures, drawn exactly as the pages draw them, checked with Matplotlib's own
bounding boxes: nothing clipped, legends in the paper's words, integer axes for counts,
and robots drawn above the markers that used to hide them.
"""

from __future__ import annotations

import io
import math
import random
import re

import mesa
import numpy as np
import pytest
from mesa.discrete_space import CellAgent, HexGrid
from PIL import Image

from abm import PersonalityAgent
from abm.page import read_while_playing
from abm.viz_page import SpaceFigure, hex_centres
from models.foraging import ForagingModel
from models.leaving_room.app import ExitTimeFigure, RoomFigure, WalkTraitFigure
from models.leaving_room.model import LeavingRoomModel
from models.tracking import TargetTrackingModel
from models.tracking.app import (
    RobotFigure,
    SeriesFigure,
    SwarmFigure,
    _counts_panels,
    _huddle_panels,
)
from models.zero_sum.app import ExploitabilityFigure, PlayerFigure
from models.zero_sum.model import ZeroSumGameModel

#: A DataCollector column name leaking into a legend (n_active, walk_trait_1, n_clusters).
COLUMN_NAME = re.compile(r"^[a-z]+(_[a-z0-9]+)+$")


def _run(model, steps: int):
    for _ in range(steps):
        if not model.running:
            break
        model.step()
    return model


def _figures(steps: int):
    """(name, live figure, render) for every figure of every page, after `steps` steps."""
    tracking = TargetTrackingModel(rng=3)
    room = LeavingRoomModel(rng=3, n_games=20)
    game = ZeroSumGameModel(rng=3, n_iterations=2000)
    built = [
        ("tracking plane", SwarmFigure(tracking), lambda f: f.png(tracking, 1)),
        ("tracking counts", SeriesFigure(_counts_panels()), lambda f: f.png(tracking)),
        ("tracking huddling", SeriesFigure(_huddle_panels()), lambda f: f.png(tracking)),
        ("tracking robot", RobotFigure(), lambda f: f.png(tracking, 1)),
        ("room", RoomFigure(room), lambda f: f.png(room)),
        ("exit times", ExitTimeFigure(room), lambda f: f.png(room)),
        ("walk traits", WalkTraitFigure(room), lambda f: f.png(room)),
        ("player A", PlayerFigure(game, "player_a", "row_strategy"), lambda f: f.png(game)),
        ("player B", PlayerFigure(game, "player_b", "col_strategy"), lambda f: f.png(game)),
        ("exploitability", ExploitabilityFigure(), lambda f: f.png(game)),
    ]
    for model in (tracking, room, game):
        _run(model, steps)
    return built


def _drawn_ticks(axis) -> list:
    """The tick labels Matplotlib draws (those inside the view limits)."""
    low, high = sorted(axis.get_view_interval())
    span = high - low
    return [
        tick.label1
        for tick in axis.get_major_ticks()
        if low - 1e-9 * span <= tick.get_loc() <= high + 1e-9 * span
    ]


@pytest.mark.parametrize("steps", [0, 150])
def test_no_text_outside_its_figure(steps):
    """Tick labels, axis labels, titles and legends all lie inside the image (an empty
    chart before any data included)."""
    for name, fig, render in _figures(steps):
        png = render(fig)
        figure = fig.live.figure
        renderer = fig.live.canvas.get_renderer()
        box = figure.bbox
        texts = [t for ax in figure.axes for t in _drawn_ticks(ax.xaxis) + _drawn_ticks(ax.yaxis)]
        texts += [ax.xaxis.label for ax in figure.axes] + [ax.yaxis.label for ax in figure.axes]
        texts += [ax.title for ax in figure.axes]
        legends = [ax.get_legend() for ax in figure.axes] + figure.legends
        shown = [t for t in texts if t.get_visible() and t.get_text()]
        shown += [lg for lg in legends if lg is not None]
        for artist in shown:
            extent = artist.get_window_extent(renderer)
            inside = (
                extent.x0 >= box.x0 - 0.5
                and extent.x1 <= box.x1 + 0.5
                and extent.y0 >= box.y0 - 0.5
                and extent.y1 <= box.y1 + 0.5
            )
            label = artist.get_text() if hasattr(artist, "get_text") else "legend"
            assert inside, f"{name}: {label!r} at {extent} outside the figure {box}"
        assert Image.open(io.BytesIO(png)).size == tuple(int(v) for v in box.size)


def test_legends_and_axes_speak_the_papers_language():
    for name, fig, render in _figures(40):
        render(fig)
        figure = fig.live.figure
        legends = [ax.get_legend() for ax in figure.axes] + figure.legends
        labels = [t.get_text() for lg in legends if lg is not None for t in lg.get_texts()]
        labels += [ax.get_xlabel() for ax in figure.axes] + [ax.get_ylabel() for ax in figure.axes]
        leaked = [s for s in labels if COLUMN_NAME.match(s)]
        assert not leaked, f"{name}: column names in legends or axes: {leaked}"


def test_counts_get_integer_ticks():
    """Robots, games, iterations: whole numbers on their axes."""
    checks = {
        "tracking counts": lambda f: [f.panels[0]["ax"].yaxis, f.panels[0]["ax"].xaxis],
        "exit times": lambda f: [f.ax.xaxis, f.ax.yaxis],
        "exploitability": lambda f: [f.ax.xaxis],
    }
    for name, fig, render in _figures(60):
        if name in checks:
            render(fig)
            for axis in checks[name](fig):
                ticks = axis.get_ticklocs()
                assert np.allclose(ticks, np.round(ticks)), f"{name}: {ticks}"


def test_tracking_robots_drawn_above_base_and_target():
    """Robots are moving layers drawn after (above) the hollow base and target markers, and
    the close-up frames every robot out."""
    model = _run(TargetTrackingModel(rng=3), 60)
    view = SwarmFigure(model)
    view.png(model, 1)
    for layers in view.layers:
        for layer in layers.values():
            assert layer.get_animated(), "robot layers are redrawn above the static markers"
    for line in view.plane.lines:  # base and target: hollow
        assert line.get_markerfacecolor() == "none"
    out = np.array([(r.x, r.y) for r in model.robots if str(r.state) in ("active", "returning")])
    assert len(out) > 1
    (x0, x1), (y0, y1) = view.close.get_xlim(), view.close.get_ylim()
    assert (out[:, 0] > x0).all() and (out[:, 0] < x1).all()
    assert (out[:, 1] > y0).all() and (out[:, 1] < y1).all()
    # the close-up is closer than the plane: a huddle is more than a dot there
    assert x1 - x0 < 0.5 * np.ptp(view.plane.get_xlim())


def test_fixed_courageous_robots_have_their_own_marker():
    model = _run(TargetTrackingModel(rng=3, n_courageous=5), 30)
    view = SwarmFigure(model)
    view.png(model, None)
    courageous = view.layers[0]["courageous"].get_offsets()
    active = {(r.x, r.y) for r in model.robots if r.courageous and str(r.state) == "active"}
    assert len(courageous) == len(active) > 0
    assert {tuple(p) for p in courageous} == active


@pytest.mark.parametrize("stride", [1, 7])
def test_picked_robot_chart_shows_that_robots_history(stride):
    """Drawn step by step (extended from the robot) or in jumps (read whole), the chart
    holds exactly the DataCollector's rows for that robot, and follows a new pick."""
    model = TargetTrackingModel(rng=3)
    view = RobotFigure()
    for robot_id in (4, 9):
        for _ in range(60 // stride):
            _run(model, stride)
            view.png(model, robot_id)
        history = model.robot_history(robot_id)
        np.testing.assert_array_equal(view.lines["courage"].get_xdata(), history.index)
        for trait in ("courage", "fear", "cooperation"):
            np.testing.assert_allclose(view.lines[trait].get_ydata(), history[trait])
        assert f"robot {robot_id}" in view.title.get_text()


def test_exit_time_chart_shows_running_mean_of_finished_games():
    model = _run(LeavingRoomModel(rng=3, n_games=20), 60)
    view = ExitTimeFigure(model)
    view.png(model)
    totals = model.games["total_time"].dropna().to_numpy()
    assert len(totals) >= 2
    np.testing.assert_allclose(view.mean.get_ydata()[-1], totals.mean())
    np.testing.assert_allclose(view.totals.get_ydata(), totals)


def test_a_read_racing_a_step_is_tried_again():
    """Play steps the model in a worker thread; a chart's read that meets a dict growing
    under it is repeated, and any other error still surfaces."""
    calls = []

    def racing():
        calls.append(1)
        if len(calls) < 3:
            raise RuntimeError("dictionary changed size during iteration")
        return "read"

    assert read_while_playing(racing) == "read" and len(calls) == 3

    def broken():
        raise RuntimeError("something else")

    with pytest.raises(RuntimeError, match="something else"):
        read_while_playing(broken)


def _overlap(a, b, pad: float = 0.0) -> bool:
    return a.x0 < b.x1 - pad and b.x0 < a.x1 - pad and a.y0 < b.y1 - pad and b.y0 < a.y1 - pad


#: Pixels a legend keeps from its figure's edges: its frame is drawn half a line width
#: outside its box, so a legend touching the edge loses its frame (exploitability did).
LEGEND_MARGIN = 2.0


@pytest.mark.parametrize("steps", [0, 150])
def test_legends_keep_clear_of_the_figure_edges(steps):
    for name, fig, render in _figures(steps):
        render(fig)
        figure = fig.live.figure
        renderer = fig.live.canvas.get_renderer()
        box = figure.bbox
        legends = [ax.get_legend() for ax in figure.axes] + figure.legends
        for legend in (lg for lg in legends if lg is not None):
            extent = legend.get_window_extent(renderer)
            margins = (
                extent.x0 - box.x0,
                box.x1 - extent.x1,
                extent.y0 - box.y0,
                box.y1 - extent.y1,
            )
            assert min(margins) >= LEGEND_MARGIN, f"{name}: legend {extent} at the edge {box}"


#: The time series whose legends sit under (tracking, the room) or beside (zero-sum) their
#: axes, where no line or point can run over them.
SERIES = (
    "tracking counts",
    "tracking huddling",
    "exit times",
    "walk traits",
    "player A",
    "player B",
    "exploitability",
)


@pytest.mark.parametrize("steps", [0, 150])
def test_series_legends_stay_clear_of_lines_and_labels(steps):
    """The time series' legends lie outside their axes: no line can cross them (they did,
    inside the axes: moving lines and points are drawn above the legend), and they meet no
    axis label or tick label."""
    for name, fig, render in _figures(steps):
        if name not in SERIES:
            continue
        render(fig)
        renderer = fig.live.canvas.get_renderer()
        axes = fig.live.figure.axes
        for ax in axes:
            if ax.get_legend() is None:  # a player's gamma bars
                continue
            legend = ax.get_legend().get_window_extent(renderer)
            for other in axes:
                assert not _overlap(legend, other.get_window_extent(renderer)), (
                    f"{name}: legend in axes"
                )
            texts = [ax.xaxis.label, ax.title, *_drawn_ticks(ax.xaxis), *_drawn_ticks(ax.yaxis)]
            for text in texts:
                box = text.get_window_extent(renderer)
                assert not _overlap(legend, box), f"{name}: legend over {text.get_text()!r}"


def test_room_texts_do_not_overlap_each_other_or_the_colour_bar():
    """The note about robot 3's start stays in the room's axes (not under the colour bar),
    and the labels of robots that left, parked side by side, do not run into each other."""
    model = LeavingRoomModel(rng=3, n_games=20)
    view = RoomFigure(model)
    parked = 0
    for _ in range(60):
        model.step()
        view.png(model)
        parked = sum(not r.in_room for r in model.robots)
        if parked >= 2:
            break
    assert parked >= 2
    renderer = view.live.canvas.get_renderer()
    axes = view.ax.get_window_extent(renderer)
    colour_bar = next(a for a in view.live.figure.axes if a is not view.ax)
    notes = [t for t in view.ax.texts if "starts outside" in t.get_text()]
    for note in notes:
        box = note.get_window_extent(renderer)
        assert axes.x0 <= box.x0 and box.x1 <= axes.x1, "the note leaves the room's axes"
        assert not _overlap(box, colour_bar.get_window_extent(renderer))
    labels = [t.get_window_extent(renderer) for t in view.labels if t.get_text()]
    for i, a in enumerate(labels):
        for b in labels[i + 1 :]:
            assert not _overlap(a, b, pad=0.5), "robot labels overlap"


class Walker(PersonalityAgent, CellAgent):
    """An agent with six traits on a hex grid: a legend as tall as the page draws."""

    trait_names = ("thirst", "hunger", "rest", "play", "fear", "greed")

    def __init__(self, model, cell, traits) -> None:
        super().__init__(model, traits=traits, normalized=True)
        self.cell = cell

    def step(self) -> None:
        self.cell = self.model.random.choice(list(self.cell.neighborhood))
        self.cell.water = self.cell.water * 0.5


class WideHexModel(mesa.Model):
    """A 16 x 10 hex grid (wider than tall: the axes are shorter than their box) with a
    water layer between 0.25 and 3 and six-trait walkers."""

    def __init__(self, rng=None) -> None:
        super().__init__(rng=rng)
        self.grid = HexGrid((16, 10), torus=False, random=self.random)
        self.grid.create_property_layer("water", 1.0)
        self.grid.water.data[...] = 0.25 + 2.75 * self.rng.random((16, 10))
        cells = self.random.choices(self.grid.all_cells.cells, k=30)
        for cell in cells:
            Walker(self, cell, list(self.rng.random(6)))

    def step(self) -> None:
        self.agents.shuffle_do("step")


def _hex_links(grid) -> list[tuple[tuple[int, int], tuple[int, int]]]:
    if hasattr(grid, "all_cells"):
        return [(c.coordinate, n.coordinate) for c in grid.all_cells for n in c.neighborhood]
    return [
        ((x, y), n)
        for x in range(grid.width)
        for y in range(grid.height)
        for n in grid.get_neighborhood((x, y))
    ]


@pytest.mark.parametrize("kind", ["HexGrid", "HexSingleGrid"])
def test_every_hex_neighbour_pair_is_drawn_side_by_side(kind):
    """The page draws a hex cell where the grid's links put it: every neighbour pair's
    centres are one cell width (sqrt 3) apart, every other pair further. Mesa 3.5.1's own
    ``cell.position`` puts 270 of the 858 pairs of this grid apart (docs/upstream)."""
    import warnings

    import mesa.space

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # mesa.space is maintenance-only
        if kind == "HexGrid":
            grid = HexGrid((16, 10), torus=False, random=random.Random(0))
        else:
            grid = mesa.space.HexSingleGrid(16, 10, torus=False)
        links = _hex_links(grid)
    centres = hex_centres(grid)
    assert len(centres) == 160 and len(links) == 858
    for a, b in links:
        gap = math.dist(centres[a], centres[b])
        assert math.isclose(gap, math.sqrt(3)), f"{kind}: neighbours {a} {b} drawn {gap:.3f} apart"
    linked = {frozenset(pair) for pair in links}
    xy = np.array(list(centres.values()))
    near = np.isclose(np.linalg.norm(xy[:, None] - xy[None], axis=2), math.sqrt(3))
    keys = list(centres)
    drawn = {frozenset((keys[i], keys[j])) for i, j in zip(*np.nonzero(near), strict=True)}
    assert drawn == linked, "cells drawn side by side that the grid does not link"


def test_a_hex_agent_is_drawn_on_its_cells_hexagon():
    model = WideHexModel(rng=4)
    view = SpaceFigure(model, Walker.trait_names)
    view.png(model)
    polygons = [p.vertices[:6].mean(axis=0) for p in view.heat.get_paths()]
    by_cell = dict(zip(hex_centres(model.grid), polygons, strict=True))
    for agent in model.agents:
        assert np.allclose(view.where(agent), by_cell[agent.cell.coordinate])


def test_the_colour_bar_sits_under_the_legend_and_ends_at_the_data():
    """On a wide hex grid with six traits, the colour bar's title and bar keep clear of the
    trait legend, and the bar spans exactly the values the layer has held (no padding)."""
    model = WideHexModel(rng=4)
    view = SpaceFigure(model, Walker.trait_names)
    view.png(model)
    renderer = view.live.canvas.get_renderer()
    legend = view.legend.get_window_extent(renderer)
    bar = view.colour_bar_axes
    for artist in (bar.title, bar):
        assert not _overlap(legend, artist.get_window_extent(renderer)), artist
    data = model.grid.water.data
    assert view.heat.get_clim() == (data.min(), data.max())
    low, high = float(data.min()), float(data.max())
    for _ in range(5):
        model.step()
        view.png(model)
        low, high = min(low, float(data.min())), max(high, float(data.max()))
        assert view.heat.get_clim() == (low, high)
    assert low < 0.25  # the walkers drank: the bar followed the data down


def test_a_square_grids_colour_bar_ends_at_the_data():
    model = ForagingModel(rng=2)
    view = SpaceFigure(model, ["boldness", "caution"])
    view.png(model)
    data = view.layer[1]
    assert data.min() < data.max()
    assert view.heat.get_clim() == (data.min(), data.max())


def test_room_labels_keep_off_the_walls():
    """A robot's label never lies on a wall line (robot 3 starts outside the left wall and
    walks along it; robots 1 and 2 pass the side walls), and stays beside its own robot."""
    model = LeavingRoomModel(rng=42, n_games=3)
    view = RoomFigure(model)
    renderer = view.live.canvas.get_renderer()
    near_a_wall = 0
    for _ in range(40):
        view.png(model)
        walls = view.wall_boxes()
        for robot, label in zip(model.robots, view.labels, strict=True):
            box = label.get_window_extent(renderer)
            hit = [w for w in walls if _overlap(box, w)]
            assert not hit, f"robot {robot.number}'s label {label.get_text()!r} on a wall {hit}"
            if robot.in_room:
                x, y = view.ax.transData.transform(robot.position)
                disc = view.discs[0].get_radius() * view.ax.transData.get_matrix()[0, 0]
                assert box.x0 - disc <= x <= box.x1 + disc
                assert abs((box.y0 + box.y1) / 2 - y) < 3 * disc
                near_a_wall += any(_overlap(box.padded(10), w) for w in walls)
        model.step()
    assert near_a_wall  # the run put a label next to a wall: the check was exercised


def test_the_huddling_legend_says_what_the_spread_column_holds():
    """'spread' is the mean distance of the robots out to their centroid (not the RMS):
    the legend says so, and the collected column is that mean."""
    model = _run(TargetTrackingModel(rng=3), 60)
    label = _huddle_panels()[0]["columns"]["spread"][0]
    assert "mean distance to the centre" in label and "RMS" not in label
    out = np.array([(r.x, r.y) for r in model.robots if str(r.state) == "active"])
    assert len(out) >= 3
    distances = np.linalg.norm(out - out.mean(axis=0), axis=1)
    spread = model.datacollector.model_vars["spread"][-1]
    assert spread == pytest.approx(distances.mean(), rel=1e-9)
    assert spread != pytest.approx(np.sqrt((distances**2).mean()), rel=1e-3)


#: Words that claim a direction for a whole chart.
TREND = re.compile(r"\b(fall|rise|grow|shrink|decreas|increas|converg|towards)", re.IGNORECASE)


def test_the_exploitability_caption_claims_no_trend_one_line_does_not_follow():
    """The title speaks for both lines; they do not move together (the frequencies' V12
    falls, the strategies' stays high), so it names no direction; the y axis and the
    legend say which line is which."""
    model = ZeroSumGameModel(rng=42, n_iterations=2000)
    view = ExploitabilityFigure()
    _run(model, 2000)
    view.png(model)
    title = view.ax.get_title()
    assert not TREND.search(title), title
    assert "Nash" in title and "0" in title
    played = view.lines["exploitability"].get_ydata()
    at_q = view.lines["exploitability_q"].get_ydata()
    assert played[-1] < played[10] / 3  # falls
    assert np.nanmean(at_q[-200:]) > np.nanmean(played[-200:]) * 5  # does not follow
