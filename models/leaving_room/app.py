"""Browser page of the leaving-a-room scenario: the room, its walls and door, the three
robots coloured by their walk trait, the traits over time and the exit time of every game.

Run with ``abm viz leaving-room`` (or ``solara run models/leaving_room/app.py``).

The room is drawn by a plain matplotlib component rather than ``SpaceRenderer``: Mesa's
matplotlib space renderer removes every line and patch on each step and applies its
``post_process`` hook only once, so static walls drawn there vanish after the first Step.
"""

from __future__ import annotations

import solara
from matplotlib import colormaps
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.patches import Circle
from mesa.visualization import SolaraViz, make_plot_component

from models.leaving_room.model import (
    BEST_TOTAL_TIME,
    CONFLICT_RULES,
    DIAMETER,
    DOOR,
    N_ROBOTS,
    ROOM,
    LeavingRoomModel,
)

#: Walk trait 0 (always waits) is blue, 1 (always walks) is red.
TRAIT_COLORS = colormaps["coolwarm"]
TRAIT_NORM = Normalize(0.0, 1.0)

#: Sliders and choices shown in the sidebar; they apply on Reset.
model_params = {
    "rng": {"type": "SliderInt", "value": 42, "min": 0, "max": 999, "step": 1, "label": "Seed"},
    "n_games": {
        "type": "SliderInt",
        "value": 100,
        "min": 1,
        "max": 300,
        "step": 1,
        "label": "Games",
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
    },
    "learn": {"type": "Checkbox", "value": True, "label": "Learn (update traits)"},
    "carry_traits": {"type": "Checkbox", "value": True, "label": "Carry traits between games"},
}


def RoomView(model: LeavingRoomModel):
    """Walls, the one-robot door, and the robots to scale; those that left wait outside."""
    fig = Figure(figsize=(5.5, 5.2), layout="constrained")
    ax = fig.subplots()
    (x0, x1), (y0, y1) = ROOM
    half = DIAMETER / 2
    door_left, door_right = DOOR[0] - half, DOOR[0] + half
    walls = [
        ((x0, x0, x1, x1), (y1, y0, y0, y1)),  # left, bottom, right walls
        ((x0, door_left), (y1, y1)),  # top wall, left of the door
        ((door_right, x1), (y1, y1)),  # top wall, right of the door
    ]
    for xs, ys in walls:
        ax.plot(xs, ys, color="0.15", lw=4, solid_capstyle="butt")
    ax.plot((door_left, door_right), (y1, y1), color="tab:green", lw=2, ls=":")
    ax.annotate("door", (DOOR[0], y1), (DOOR[0], y1 + 0.95), ha="center", color="tab:green")

    n_out = 0
    for robot in model.robots:
        walk = float(robot.walk)
        if robot.in_room:
            center, alpha = robot.position, 1.0
        else:  # left the room: parked outside, beside the door, in exit order
            center, alpha = (door_right + 0.6 + 1.1 * n_out, y1 + 0.6), 0.45
            n_out += 1
        ax.add_patch(
            Circle(center, half, fc=TRAIT_COLORS(TRAIT_NORM(walk)), ec="k", alpha=alpha, zorder=3)
        )
        ax.text(*center, str(robot.number), ha="center", va="center", zorder=4, fontsize=10)
    fig.colorbar(ScalarMappable(TRAIT_NORM, TRAIT_COLORS), ax=ax, shrink=0.7, label="walk trait")
    ax.set_xlim(min(model.space.x_min, x0) - 0.5, max(model.space.x_max, x1) + 0.5)
    ax.set_ylim(y0 - 0.5, y1 + 1.6)
    ax.set_aspect("equal")
    ax.set_title(f"game {model.game}, second {model.second}", fontsize=10)
    return solara.FigureMatplotlib(fig, format="png")


def ExitTimes(model: LeavingRoomModel):
    """Each finished game's total time (last robot out) and each robot's exit time."""
    games = model.games
    fig = Figure(figsize=(6, 3.6), layout="constrained")
    ax = fig.subplots()
    ax.axhline(BEST_TOTAL_TIME, color="k", ls="--", lw=0.8, label=f"fastest ({BEST_TOTAL_TIME} s)")
    if len(games):
        for i in range(N_ROBOTS):
            exits = games[f"exit_time_{i + 1}"]
            ax.plot(games["game"], exits, ".", ms=4, color=f"C{i}", label=f"robot {i + 1} out")
        ax.plot(games["game"], games["total_time"], color="k", lw=1, label="total time")
    ax.set_xlim(0, max(len(games), 1) + 1)
    longest = games["seconds"].max() if len(games) else 0  # a capped game has no total time
    ax.set_ylim(0, max(longest, BEST_TOTAL_TIME) + 2)
    ax.set(xlabel="game", ylabel="seconds", title="exit time per game")
    ax.legend(fontsize=7, ncol=2)
    return solara.FigureMatplotlib(fig, format="png")


def _label_traits(ax) -> None:
    ax.set(ylim=(-0.02, 1.02), xlabel="second (all games)", ylabel="walk trait")


WalkTraits = make_plot_component(
    {f"walk_trait_{i + 1}": f"C{i}" for i in range(N_ROBOTS)},
    post_process=_label_traits,
    backend="matplotlib",
)


def Summary(model: LeavingRoomModel):
    """The numbers behind the plots, as text."""
    games = model.games
    times = games["total_time"].dropna()
    lines = [
        f"Game {model.game} of {model.n_games}, second {model.second}, "
        f"{model.n_in_room} robot(s) in the room",
        "walk traits: " + ", ".join(f"{model.walk_trait_of(i):.3f}" for i in range(N_ROBOTS)),
        f"games finished: {len(games)}",
        f"total time: last game {_seconds(times.iloc[-1:])}, mean {_seconds(times, '.2f')}"
        f" (fastest possible: {BEST_TOTAL_TIME} s)",
    ]
    # Plain text: solara.Markdown would fetch KaTeX, which solara-assets does not ship.
    with solara.Column(classes=["abm-summary"], gap="4px") as summary:
        for line in lines:
            solara.Text(line)
    return summary


def _seconds(times, fmt: str = "g") -> str:
    return f"{times.mean():{fmt}} s" if len(times) else "n/a"


@solara.component
def Page():
    """One model per browser session (a module-level model would be shared by every tab)."""
    model = solara.use_memo(lambda: LeavingRoomModel(rng=42), dependencies=[])
    return SolaraViz(
        model,
        components=[RoomView, ExitTimes, WalkTraits, Summary],
        model_params=model_params,
        name="Leaving a room: walk or wait?",
    )
