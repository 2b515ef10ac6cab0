"""Browser page of the leaving-a-room scenario: the room, its walls and one-robot door, the
three robots with their walk trait and current action, every game's total time against the
paper's, and the walk traits game by game.

Run with ``abm viz leaving-room`` (or ``solara run models/leaving_room/app.py``).

The figures are drawn once and then only updated (``abm.page.LiveFigure``); Mesa's space
renderer removes every line and patch on each step, so static walls would vanish.
"""

from __future__ import annotations

from itertools import pairwise

import numpy as np
import solara
from matplotlib import colormaps
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize
from matplotlib.patches import Circle
from matplotlib.transforms import Bbox

from abm.page import LiveFigure, ScenarioPage, figure, grown, image, integer_axis, summary
from models.leaving_room.model import (
    BEST_TOTAL_TIME,
    CONFLICT_RULES,
    DIAMETER,
    DOOR,
    MOVE_RULES,
    N_ROBOTS,
    ROOM,
    LeavingRoomModel,
)

#: The paper's mean total time over its 100 games (sec. 4.4).
PAPER_MEAN_TOTAL_TIME = 10.04
#: Walk trait 0 (always waits) is purple, 1/2 (undecided, the start) teal, 1 yellow.
TRAIT_COLORS = colormaps["viridis"]
TRAIT_NORM = Normalize(0.0, 1.0)
ROBOT_COLORS = [f"C{i}" for i in range(N_ROBOTS)]
DEFAULT_SEED = 42
#: The time series' bottom margin: room for the legend under the axes.
SERIES_BOTTOM = 0.27
#: The walls' line width (points), and the gap (pixels) a robot's label keeps from them.
WALL_WIDTH = 4
WALL_GAP = 2.0


def legend_under(ax) -> None:
    """The legend in one row under the axes' tick labels: the lines and points are drawn
    above the static legend, so inside the axes they ran over its text."""
    ax.legend(
        fontsize=7,
        loc="upper center",
        bbox_to_anchor=(0.5, -0.2),
        ncol=len(ax.get_legend_handles_labels()[1]),
        frameon=False,
        handlelength=1.5,
        columnspacing=1.0,
    )


#: The sidebar's inputs; they apply on Reset.
model_params = {
    "rng": {"type": "InputInt", "value": DEFAULT_SEED, "label": "Seed"},
    "n_games": {
        "type": "SliderInt",
        "value": 100,
        "min": 1,
        "max": 300,
        "step": 1,
        "label": "Games",
        "help": "the paper plays 100 evacuations",
    },
    "eta": {
        "type": "SliderFloat",
        "value": 0.01,
        "min": 0.0,
        "max": 0.2,
        "step": 0.005,
        "label": "Learning rate eta (line 13)",
    },
    "conflict": {
        "type": "Select",
        "value": "all",
        "values": list(CONFLICT_RULES),
        "label": "Learn from",
        "help": {
            "all": "every other robot still in the room (line 11, literal)",
            "colliding": "only robots whose next move would overlap its own",
            "pairs": "as colliding; a robot in no such pair just walks, without learning",
        },
    },
    "moves": {
        "type": "Select",
        "value": "sequential",
        "values": list(MOVE_RULES),
        "label": "Moves within a second",
        "help": {
            "sequential": "robots 1, 2, 3 in turn, each seeing the moves before it (line 6)",
            "simultaneous": "all decide on the same positions, then move at once",
        },
    },
    "learn": {"type": "Checkbox", "value": True, "label": "Learn (update traits)"},
    "carry_traits": {
        "type": "Checkbox",
        "value": True,
        "label": "Carry traits between games",
        "help": "off: every game starts again from walk trait 1/2",
    },
}


class RoomFigure:
    """Walls and door drawn once; the robots, their traits and actions every frame."""

    def __init__(self, model: LeavingRoomModel) -> None:
        fig = figure(5.6, 5.0, left=0.1, right=0.9, bottom=0.1, top=0.92)
        self.live = live = LiveFigure(fig)
        self.ax = ax = fig.subplots()
        (x0, x1), (y0, y1) = ROOM
        half = DIAMETER / 2
        self.door_right = DOOR[0] + half
        walls = [
            ((x0, x0, x1, x1), (y1, y0, y0, y1)),  # left, bottom, right walls
            ((x0, DOOR[0] - half), (y1, y1)),  # top wall, left of the door
            ((self.door_right, x1), (y1, y1)),  # top wall, right of the door
        ]
        self.walls = [
            ax.plot(xs, ys, color="0.15", lw=WALL_WIDTH, solid_capstyle="butt")[0]
            for xs, ys in walls
        ]
        ax.plot((DOOR[0] - half, self.door_right), (y1, y1), color="tab:green", lw=2, ls=":")
        ax.annotate("door", (DOOR[0], y1), (DOOR[0], y1 + 1.0), ha="center", color="tab:green")
        outside = [r.number for r in model.robots if not _inside(r.start)]
        if outside:
            ax.text(  # inside the axes: the colour bar stands right of them
                0.01,
                0.01,
                f"robot {', '.join(map(str, outside))} starts outside the wall:\n"
                "the paper's own start position",
                transform=ax.transAxes,
                fontsize=8,
                va="bottom",
                color="0.3",
            )
        fig.colorbar(
            ScalarMappable(TRAIT_NORM, TRAIT_COLORS), ax=ax, shrink=0.7, label="walk trait"
        )
        ax.set_xlim(min(model.space.x_min, x0) - 0.5, max(model.space.x_max, x1) + 0.5)
        ax.set_ylim(y0 - 1.0, y1 + 1.7)
        ax.set(aspect="equal", xlabel="x (m)", ylabel="y (m)")
        self.discs = [live.moving(ax.add_patch(Circle((0, 0), half, ec="k"))) for _ in model.robots]
        self.labels = [
            live.moving(ax.text(0, 0, "", ha="center", va="top", fontsize=8)) for _ in model.robots
        ]
        self.numbers = [
            live.moving(ax.text(0, 0, "", ha="center", va="center", fontsize=10, weight="bold"))
            for _ in model.robots
        ]
        self.title = live.moving(ax.set_title("", fontsize=10))
        ax.apply_aspect()  # the axes' final box now: labels are placed in its pixels

    def wall_boxes(self) -> list:
        """Each straight piece of wall as a box in pixels, as thick as it is drawn."""
        reach = WALL_WIDTH / 2 * self.live.figure.dpi / 72
        boxes = []
        for line in self.walls:
            xy = self.ax.transData.transform(line.get_xydata())
            for a, b in pairwise(xy):
                corners = (*np.minimum(a, b), *np.maximum(a, b))
                boxes.append(Bbox.from_extents(*corners).padded(reach))
        return boxes

    def _clear_of_walls(self, label, center) -> None:
        """Move a robot's label (under its disc) off the walls: sideways to the robot's side
        of a wall it crosses (a robot that starts outside walks along the left wall), above
        the disc from the bottom wall."""
        renderer = self.live.canvas.get_renderer()
        walls = self.wall_boxes()
        box = label.get_window_extent(renderer)
        if any(box.overlaps(w) for w in walls) and center[1] < ROOM[1][0] + DIAMETER:
            label.set_position((center[0], center[1] + DIAMETER / 2 + 0.05))
            label.set_verticalalignment("bottom")
            box = label.get_window_extent(renderer)
        x = self.ax.transData.transform(center)[0]
        for wall in walls:
            if box.overlaps(wall) and wall.width < wall.height:  # a side wall
                shift = wall.x0 - WALL_GAP - box.x1 if x < wall.x0 else wall.x1 + WALL_GAP - box.x0
                box = box.translated(shift, 0)
                px, py = self.ax.transData.transform(label.get_position())
                label.set_position(self.ax.transData.inverted().transform((px + shift, py)))

    def png(self, model: LeavingRoomModel) -> bytes:
        n_out = 0
        for robot, disc, label, number in zip(
            model.robots, self.discs, self.labels, self.numbers, strict=True
        ):
            walk = float(robot.walk)
            if robot.in_room:
                center, alpha = tuple(robot.position), 1.0
                action = robot.action_name or "ready"
            else:  # left the room: parked outside, beside the door, in exit order
                center, alpha = (self.door_right + 0.7 + 1.2 * n_out, ROOM[1][1] + 0.7), 0.5
                action = "out"
                n_out += 1
            disc.set_center(center)
            disc.set_facecolor(TRAIT_COLORS(TRAIT_NORM(walk)))
            disc.set_alpha(alpha)
            number.set_position(center)
            number.set_text(str(robot.number))
            number.set_color("w" if walk < 0.6 else "k")
            if robot.in_room:
                label.set_position((center[0], center[1] - DIAMETER / 2 - 0.05))
                label.set_verticalalignment("top")
                label.set_text(f"{walk:.2f} · {action}")
                self._clear_of_walls(label, center)
            else:  # above the parked disc, off the wall, short enough not to meet the next
                label.set_position((center[0], center[1] + DIAMETER / 2 + 0.05))
                label.set_verticalalignment("bottom")
                label.set_text(f"{walk:.2f}")
        self.title.set_text(
            f"game {model.game} of {model.n_games}, second {model.second}: walk trait · action"
        )
        return self.live.png()


def _inside(position) -> bool:
    (x0, x1), (y0, y1) = ROOM
    return bool(x0 <= position[0] <= x1 and y0 <= position[1] <= y1)


class ExitTimeFigure:
    """Each finished game's total time, their running mean, the paper's mean and the best."""

    def __init__(self, model: LeavingRoomModel) -> None:
        fig = figure(5.6, 3.8, left=0.12, right=0.97, bottom=SERIES_BOTTOM, top=0.9)
        self.live = live = LiveFigure(fig)
        self.ax = ax = fig.subplots()
        ax.axhline(PAPER_MEAN_TOTAL_TIME, color="k", ls="--", lw=1, label="paper's mean 10.04 s")
        ax.axhline(BEST_TOTAL_TIME, color="tab:green", ls=":", lw=1.5, label="fastest possible 8 s")
        self.totals = live.moving(ax.plot([], [], "o", ms=3, color="0.45", label="game total")[0])
        self.mean = live.moving(ax.plot([], [], color="tab:red", lw=1.6, label="running mean")[0])
        ax.set(xlabel="game", ylabel="total time (s)", xlim=(0.5, model.n_games + 0.5))
        ax.set_title("time until the last robot is out", fontsize=10)
        integer_axis(ax.xaxis, ax.yaxis)
        legend_under(ax)

    def png(self, model: LeavingRoomModel) -> bytes:
        games = model.games
        totals = games["total_time"].to_numpy(dtype=float)
        finished = np.isfinite(totals)
        number = games["game"].to_numpy(dtype=float)
        self.totals.set_data(number[finished], totals[finished])
        running = np.cumsum(totals[finished]) / np.arange(1, finished.sum() + 1)
        self.mean.set_data(number[finished], running)
        longest = float(games["seconds"].max()) if len(games) else 0.0
        top = grown(longest + 1, 16.0, 4.0)
        self.ax.set_ylim(0, top)
        return self.live.png(static_key=top)


class WalkTraitFigure:
    """Each robot's walk trait after every game (game 0: the start)."""

    def __init__(self, model: LeavingRoomModel) -> None:
        fig = figure(5.6, 3.8, left=0.12, right=0.97, bottom=SERIES_BOTTOM, top=0.9)
        self.live = live = LiveFigure(fig)
        ax = fig.subplots()
        ax.set(xlabel="game", ylabel="walk trait", ylim=(-0.02, 1.02))
        ax.set(xlim=(-0.5, model.n_games + 0.5))
        ax.set_title("walk trait after each game (1: always walks)", fontsize=10)
        integer_axis(ax.xaxis)
        ax.axhline(0.5, color="0.7", lw=0.8, ls=":")
        self.lines = [
            live.moving(ax.plot([], [], color=c, lw=1.4, label=f"robot {i + 1}")[0])
            for i, c in enumerate(ROBOT_COLORS)
        ]
        legend_under(ax)
        self.start = [float(r.walk) for r in model.robots]

    def png(self, model: LeavingRoomModel) -> bytes:
        games = model.games
        x = np.concatenate([[0.0], games["game"].to_numpy(dtype=float)])
        for i, line in enumerate(self.lines):
            line.set_data(x, np.concatenate([[self.start[i]], games[f"walk_trait_{i + 1}"]]))
        return self.live.png()


def RoomView(model: LeavingRoomModel):
    view = solara.use_memo(lambda: RoomFigure(model), [model])
    return image(view.png(model))


def ExitTimes(model: LeavingRoomModel):
    view = solara.use_memo(lambda: ExitTimeFigure(model), [model])
    return image(view.png(model))


def WalkTraits(model: LeavingRoomModel):
    view = solara.use_memo(lambda: WalkTraitFigure(model), [model])
    return image(view.png(model))


def _finished(model: LeavingRoomModel) -> str:
    return f"All {model.n_games} games played. Press Reset to play again."


def Summary(model: LeavingRoomModel):
    """The numbers behind the plots, as text."""
    games = model.games
    times = games["total_time"].dropna()
    last = f"{times.iloc[-1]:g} s" if len(times) else "n/a"
    mean = f"{times.mean():.2f} s" if len(times) else "n/a"
    lines = [
        f"Game {model.game} of {model.n_games}, second {model.second}, "
        f"{model.n_in_room} robot(s) in the room; walk traits "
        + ", ".join(f"{model.walk_trait_of(i):.3f}" for i in range(N_ROBOTS)),
        f"games finished: {len(games)}; total time: last game {last}, mean {mean} "
        f"(paper: {PAPER_MEAN_TOTAL_TIME} s; fastest possible: {BEST_TOTAL_TIME} s)",
    ]
    return summary(lines, None if model.running else _finished(model))


def _make_model() -> LeavingRoomModel:
    return LeavingRoomModel(rng=DEFAULT_SEED)


@solara.component
def Page():
    """One model per browser session (a module-level model would be shared by every tab)."""
    return ScenarioPage(
        make_model=_make_model,
        model_params=model_params,
        rows=[[Summary], [RoomView, ExitTimes], [WalkTraits]],
        name="Leaving a room: walk or wait?",
        finished=_finished,
        play_interval=50,
    )
