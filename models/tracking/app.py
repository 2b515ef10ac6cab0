"""Browser page of the target-tracking scenario: the plane with the target's field, the robots
drawn above the base and target markers, a close-up that follows the swarm, the huddling and
resilience measures, and one picked robot's traits over time (the page's Figure 4).

Run with ``abm viz tracking`` (or ``solara run models/tracking/app.py``).

The figures are drawn once and then only updated (``abm.page.LiveFigure``); Mesa's space
renderer has no background field for a continuous space and redraws everything each step.
"""

from __future__ import annotations

from dataclasses import asdict

import numpy as np
import solara
from matplotlib.lines import Line2D
from matplotlib.patches import Rectangle

from abm.page import (
    LiveFigure,
    ScenarioPage,
    figure,
    grown,
    image,
    integer_axis,
    read_while_playing,
    summary,
)
from models.tracking import READINGS, SHOT_MODELS, RobotState, TargetTrackingModel
from models.tracking.agents import TRAIT_NAMES

#: Colour of a robot by its largest trait.
TRAIT_COLORS = {"courage": "tab:red", "fear": "tab:blue", "cooperation": "tab:green"}
#: Model-level reporter of each trait's mean over the active robots (the one place to rename).
TRAIT_MEAN_COLUMNS = {name: f"mean_{name}" for name in TRAIT_NAMES}
#: Paper's words for the count and cohesion reporters, plotted under these labels.
COUNT_LABELS = {"n_active": "out searching", "n_returning": "shot, heading home", "n_home": "home"}
COUNT_COLORS = {"n_active": "tab:orange", "n_returning": "tab:purple", "n_home": "0.2"}
#: Field grid resolution (cells per side) of the background, and its number of grey bands.
FIELD_CELLS = 160
FIELD_LEVELS = 10
#: Close-up: at least this many units across, and this much room around the swarm.
CLOSE_UP_MIN_HALF = 2.5
CLOSE_UP_MARGIN = 1.25
DEFAULT_SEED = 42


def _shot_help() -> dict[str, str]:
    words = {
        "eq46": "eq. (46)",
        "eq47": "eq. (47)",
        "eq47-10pct": "10 % of eq. (47)'s factor, as in Figures 6-8",
    }
    return {
        name: f"{words.get(name, name)}: P(shot) factor f = {f:g}, neighbours' weight c = {c:g}"
        for name, (f, c) in SHOT_MODELS.items()
    }


def _reading_help() -> dict[str, str]:
    base = asdict(READINGS["calibrated"])
    out = {
        "calibrated": "the paper's gaps filled so missions behave as in Tables 6-7 "
        "(docs/paper-notes.md, Scenario 3)"
    }
    for name, reading in READINGS.items():
        if name != "calibrated":
            diff = [f"{k}={v}" for k, v in asdict(reading).items() if base[k] != v]
            out[name] = "Algorithm 4 word for word: " + ", ".join(diff)
    return out


#: The sidebar's inputs; they apply on Reset.
model_params = {
    "rng": {"type": "InputInt", "value": DEFAULT_SEED, "label": "Seed"},
    "n_robots": {
        "type": "SliderInt",
        "value": 20,
        "min": 2,
        "max": 100,
        "step": 1,
        "label": "Robots",
        "help": "Tables 6-7 use 10 and 20 robots",
    },
    "n_courageous": {
        "type": "SliderInt",
        "value": 0,
        "min": 0,
        "max": 100,
        "max_from": "n_robots",
        "step": 1,
        "label": "Fixed courageous robots",
        "help": "traits fixed at courage 1 and never adapting (Figures 6-8); drawn as diamonds",
    },
    "shot_model": {
        "type": "Select",
        "value": "eq46",
        "values": list(SHOT_MODELS),
        "label": "Shot model",
        "help": _shot_help(),
    },
    "eta": {
        "type": "SliderFloat",
        "value": 0.01,
        "min": 0.001,
        "max": 0.1,
        "step": 0.001,
        "label": "Learning rate eta (eq. 44)",
    },
    "reading": {
        "type": "Select",
        "value": "calibrated",
        "values": list(READINGS),
        "label": "Reading of the paper",
        "help": _reading_help(),
    },
}


def _window(model: TargetTrackingModel) -> tuple[float, float, float, float]:
    """A square view holding the base, the target and its field's main lobe."""
    target = complex(model.target)
    centre = (model.base + target) / 2
    half = abs(target - model.base) / 2 + 1.2 * model.target_sigma
    return centre.real - half, centre.real + half, centre.imag - half, centre.imag + half


def _field(model: TargetTrackingModel, window) -> np.ndarray:
    """T(x, y) of the target on a FIELD_CELLS x FIELD_CELLS grid."""  # eq. (37)
    x0, x1, y0, y1 = window
    xs, ys = np.linspace(x0, x1, FIELD_CELLS), np.linspace(y0, y1, FIELD_CELLS)
    gx, gy = np.meshgrid(xs, ys)
    d2 = (gx - model.target.real) ** 2 + (gy - model.target.imag) ** 2
    return model.target_K * np.exp(-d2 / (2 * model.target_sigma**2))


def _mark(label, **kw) -> Line2D:
    return Line2D([], [], ls="", label=label, **kw)


def _legend() -> list[Line2D]:
    return [
        *(_mark(f"{t} highest", marker="o", mfc=c, mec="k") for t, c in TRAIT_COLORS.items()),
        _mark("fixed courageous", marker="D", mfc="tab:red", mec="k", mew=1.4),
        _mark("shot, heading home", marker="v", mfc="none", mec="0.3"),
        _mark("estimate (where shot)", marker="x", mec="tab:purple"),
        _mark("picked robot", marker="o", mfc="none", mec="k", ms=11),
        _mark("base", marker="s", mfc="none", mec="k", ms=9),
        _mark("target", marker="*", mfc="none", mec="darkgoldenrod", ms=12),
    ]


class SwarmFigure:
    """The plane (left) and a close-up following the swarm (right), one figure."""

    def __init__(self, model: TargetTrackingModel) -> None:
        fig = figure(9.6, 5.0, left=0.065, right=0.99, bottom=0.2, top=0.93, wspace=0.1)
        self.live = live = LiveFigure(fig)
        plane, close = fig.subplots(1, 2, width_ratios=(1.0, 0.78))
        window = _window(model)
        # banded like a contour plot: flat areas read as levels and compress to small PNGs
        field = np.floor(_field(model, window) / model.target_K * FIELD_LEVELS) / FIELD_LEVELS
        plane.imshow(
            field, origin="lower", extent=window, cmap="Greys", alpha=0.5, vmin=0, vmax=1.2
        )
        plane.set(xlim=window[:2], ylim=window[2:], aspect="equal", xlabel="x", ylabel="y")
        plane.set_title("the plane (grey bands: target field T, tenths of its peak)", fontsize=10)
        close.set(xticks=[], yticks=[], aspect="equal")
        # hollow markers below the robots: robots stay visible over them
        plane.plot(model.base.real, model.base.imag, "s", mfc="none", mec="k", ms=11)
        plane.plot(
            model.target.real, model.target.imag, "*", mfc="none", mec="darkgoldenrod", ms=18
        )
        fig.legend(handles=_legend(), fontsize=8, loc="lower center", ncol=5, frameon=False)
        self.plane, self.close = plane, close
        self.frame = live.moving(
            plane.add_patch(Rectangle((0, 0), 0, 0, fill=False, ec="k", ls="--", lw=0.8))
        )
        live.moving(  # the close-up's limits move: everything in it is redrawn
            close.plot(model.base.real, model.base.imag, "s", mfc="none", mec="k", ms=14)[0],
            close.plot(
                model.target.real, model.target.imag, "*", mfc="none", mec="darkgoldenrod", ms=22
            )[0],
        )
        self.title = live.moving(close.set_title("", fontsize=10))
        self.layers = [self._layers(ax) for ax in (plane, close)]
        self.window = window

    def _layers(self, ax) -> dict:
        empty = np.empty((0, 2))
        live = self.live
        return {
            "shots": live.moving(ax.scatter(*empty.T, marker="x", s=26, c="tab:purple", lw=1)),
            "active": live.moving(ax.scatter(*empty.T, s=30, edgecolors="k", linewidths=0.5)),
            "courageous": live.moving(
                ax.scatter(*empty.T, marker="D", s=34, c="tab:red", edgecolors="k", linewidths=1.4)
            ),
            "returning": live.moving(
                ax.scatter(*empty.T, marker="v", s=42, facecolors="none", linewidths=1.4)
            ),
            "picked": live.moving(
                ax.scatter(*empty.T, s=170, facecolors="none", edgecolors="k", linewidths=1.2)
            ),
        }

    def png(self, model: TargetTrackingModel, picked: int | None) -> bytes:
        out = [r for r in model.robots if r.state in (RobotState.ACTIVE, RobotState.RETURNING)]
        groups = {
            "active": [r for r in out if r.state is RobotState.ACTIVE and not r.courageous],
            "courageous": [r for r in out if r.state is RobotState.ACTIVE and r.courageous],
            "returning": [r for r in out if r.state is RobotState.RETURNING],
            "picked": [r for r in out if r.unique_id == picked],
        }
        shots = np.array([(s["x"], s["y"]) for s in model.shots]).reshape(-1, 2)
        for layers in self.layers:
            layers["shots"].set_offsets(shots)
            for key, group in groups.items():
                xy = np.array([(r.x, r.y) for r in group]).reshape(-1, 2)
                layers[key].set_offsets(xy)
                colors = [TRAIT_COLORS[TRAIT_NAMES[int(np.argmax(r.traits))]] for r in group]
                if key == "active" and group:
                    layers[key].set_facecolors(colors)
                elif key == "returning" and group:
                    layers[key].set_edgecolors(colors)
        self._follow(np.array([(r.x, r.y) for r in out]).reshape(-1, 2), model)
        return self.live.png(static_key=None)

    def _follow(self, xy: np.ndarray, model: TargetTrackingModel) -> None:
        """Close-up limits: the robots out (or the base before launch), with a margin."""
        if len(xy) == 0:
            xy = np.array([[model.base.real, model.base.imag]])
        lo, hi = xy.min(axis=0), xy.max(axis=0)
        centre = (lo + hi) / 2
        half = max(CLOSE_UP_MIN_HALF, CLOSE_UP_MARGIN * float((hi - lo).max()) / 2 + 1.0)
        self.close.set_xlim(centre[0] - half, centre[0] + half)
        self.close.set_ylim(centre[1] - half, centre[1] + half)
        self.frame.set_bounds(centre[0] - half, centre[1] - half, 2 * half, 2 * half)
        self.title.set_text(f"close-up on the swarm: {2 * half:.1f} units across")


def _history(model: TargetTrackingModel, column: str) -> np.ndarray:
    """One model reporter's collected values (cheap: no DataFrame each frame)."""
    return np.asarray(model.datacollector.model_vars[column], dtype=float)


class SeriesFigure:
    """Time series side by side, their lines moving, their limits growing in steps."""

    def __init__(self, panels: list[dict], height: float = 3.5) -> None:
        # legends under the axes, beside nothing a line can reach
        fig = figure(4.8 * len(panels), height, left=0.075, right=0.985, bottom=0.3, top=0.9)
        fig.subplots_adjust(wspace=0.28)
        self.live = LiveFigure(fig)
        self.panels = panels
        axes = fig.subplots(1, len(panels), squeeze=False)[0]
        for ax, panel in zip(axes, panels, strict=True):
            ax.set_title(panel["title"], fontsize=10)
            ax.set(xlabel="step (s)", ylabel=panel["ylabel"], xlim=(0, 50))
            integer_axis(ax.xaxis)
            if panel.get("integer"):
                integer_axis(ax.yaxis)
            panel["ax"] = ax
            panel["lines"] = {
                col: self.live.moving(ax.plot([], [], color=color, lw=1.4, label=label)[0])
                for col, (label, color) in panel["columns"].items()
            }
            ax.legend(
                fontsize=7,
                loc="upper center",
                bbox_to_anchor=(0.5, -0.24),
                ncol=len(panel["columns"]),
                frameon=False,
                handlelength=1.5,
                columnspacing=1.0,
            )

    def png(self, model: TargetTrackingModel) -> bytes:
        key = []
        for panel in self.panels:
            ax, top = panel["ax"], 0.0
            n = 0
            for col, line in panel["lines"].items():
                y = _history(model, col)
                n = len(y)
                line.set_data(np.arange(n), y)
                finite = y[np.isfinite(y)]
                top = max(top, float(finite.max()) if len(finite) else 0.0)
            xmax = grown(n, 50, 100)
            ymax = panel["ylim"](model, top)
            ax.set_xlim(0, xmax)
            ax.set_ylim(0, ymax)
            key.append((xmax, ymax))
        return self.live.png(static_key=tuple(key))


def _fixed(limit: float):
    return lambda _model, _top: limit


def _robots(model, _top) -> float:
    return model.n_robots + 0.5


def _units(_model, top) -> float:
    return grown(top * 1.1, 5.0, 5.0)


def _counts_panels() -> list[dict]:
    return [
        {
            "title": "robots (Tables 6-7 count them)",
            "ylabel": "robots",
            "integer": True,
            "columns": {c: (COUNT_LABELS[c], COUNT_COLORS[c]) for c in COUNT_LABELS},
            "ylim": _robots,
        },
        {
            "title": "mean trait of the robots out searching",
            "ylabel": "trait (0 to 1)",
            "columns": {TRAIT_MEAN_COLUMNS[t]: (t, TRAIT_COLORS[t]) for t in TRAIT_NAMES},
            "ylim": _fixed(1.02),
        },
    ]


def _huddle_panels() -> list[dict]:
    return [
        {
            "title": "huddling: distances between robots out",
            "ylabel": "distance (units)",
            "columns": {
                "nn_distance": ("mean nearest-neighbour distance", "tab:cyan"),
                "spread": ("spread (mean distance to the centre)", "tab:olive"),
            },
            "ylim": _units,
        },
        {
            "title": "resilience: one group or many?",
            "ylabel": "fraction of robots out",
            "columns": {
                "largest_cluster_fraction": ("in the largest cluster (links < 2 sigma_R)", "k")
            },
            "ylim": _fixed(1.15),
        },
    ]


class TraitTrail:
    """One robot's traits and state by step: read whole from the DataCollector
    (``robot_history``) when the robot or the run changes, then extended by one row per
    consecutive step from the robot itself (the row the DataCollector just took), so a
    frame of Play does not rebuild the whole agent table."""

    def __init__(self) -> None:
        self.robot_id: int | None = None
        self.rows: dict[str, list] = {}

    def read(self, model: TargetTrackingModel, robot) -> dict[str, list]:
        last = self.rows["step"][-1] if self.rows else None
        if self.robot_id == robot.unique_id and last == model.steps:
            return self.rows
        if self.robot_id == robot.unique_id and model.collect_every == 1 and last is not None:
            if last == model.steps - 1:
                self.rows["step"].append(model.steps)
                for trait in TRAIT_NAMES:
                    self.rows[trait].append(getattr(robot, trait))
                self.rows["state"].append(str(robot.state))
                return self.rows
        history = read_while_playing(lambda: model.robot_history(robot.unique_id))
        self.robot_id = robot.unique_id
        self.rows = {"step": [int(s) for s in history.index], "state": list(history["state"])}
        for trait in TRAIT_NAMES:
            self.rows[trait] = list(history[trait])
        return self.rows


class RobotFigure:
    """One robot's traits over time, its launch and its shot marked (the paper's Figure 4)."""

    def __init__(self) -> None:
        fig = figure(6.0, 3.0, left=0.1, right=0.72, bottom=0.17, top=0.88)
        self.live = LiveFigure(fig)
        self.trail = TraitTrail()
        self.ax = ax = fig.subplots()
        ax.set(xlabel="step (s)", ylabel="trait (0 to 1)", ylim=(-0.02, 1.02))
        integer_axis(ax.xaxis)
        self.lines = {
            t: self.live.moving(ax.plot([], [], color=c, lw=1.5, label=t)[0])
            for t, c in TRAIT_COLORS.items()
        }
        self.events = self.live.moving(ax.vlines([], 0, 1, colors="0.4", linestyles=":"))
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        self.title = self.live.moving(ax.set_title("", fontsize=10))

    def png(self, model: TargetTrackingModel, robot_id: int) -> bytes:
        robot = next(r for r in model.robots if r.unique_id == robot_id)
        rows = self.trail.read(model, robot)
        for trait, line in self.lines.items():
            line.set_data(rows["step"], rows[trait])
        returning = str(RobotState.RETURNING)
        shot = next(
            (s for s, st in zip(rows["step"], rows["state"], strict=True) if st == returning), None
        )
        events = [s for s in (robot.launch_step, shot) if s is not None]
        self.events.set_segments([[(s, 0), (s, 1)] for s in events])
        kind = "fixed courageous" if robot.courageous else "adapting"
        self.title.set_text(f"robot {robot_id} ({kind}), now {robot.state}")
        xmax = grown(len(rows["step"]), 50, 100)
        self.ax.set_xlim(0, xmax)
        return self.live.png(static_key=xmax)


def SwarmView(model: TargetTrackingModel):
    view = solara.use_memo(lambda: SwarmFigure(model), [model])
    picked = picked_robot.value
    return image(view.png(model, picked))


def Counts(model: TargetTrackingModel):
    view = solara.use_memo(lambda: SeriesFigure(_counts_panels()), [model])
    return image(view.png(model))


def Huddling(model: TargetTrackingModel):
    view = solara.use_memo(lambda: SeriesFigure(_huddle_panels()), [model])
    return image(view.png(model))


#: The robot whose traits are shown (shared by the plane's ring and the trait chart).
picked_robot = solara.reactive(None)


def _robot_choices(model: TargetTrackingModel) -> dict[str, int]:
    return {
        f"robot {r.unique_id}" + (" (fixed courageous)" if r.courageous else ""): r.unique_id
        for r in model.robots
    }


def RobotTraits(model: TargetTrackingModel):
    view = solara.use_memo(RobotFigure, [model])
    choices = _robot_choices(model)
    ids = list(choices.values())
    if picked_robot.value not in ids:  # new model: the first robot that adapts
        adaptive = [r.unique_id for r in model.robots if not r.courageous]
        picked_robot.value = (adaptive or ids)[0]
    label = next(k for k, v in choices.items() if v == picked_robot.value)
    with solara.Column(gap="0px") as column:
        solara.Select(
            "Pick a robot (ringed on the plane)",
            values=list(choices),
            value=label,
            on_value=lambda k: picked_robot.set(choices[k]),
            style={"max-width": "320px"},
        )
        image(view.png(model, picked_robot.value))
    return column


def _finished(model: TargetTrackingModel) -> str:
    return f"Mission over after {model.total_time} steps. Press Reset to fly again."


def Summary(model: TargetTrackingModel):
    """The numbers behind the plots, as text."""
    errors = [s["error"] for s in model.shots]
    states = [r.state for r in model.robots]
    lines = [
        f"Step {model.steps}: {model.n_robots} robots ({model.n_courageous} fixed courageous), "
        f"shot model {model.shot_model}; target {abs(model.target - model.base):.1f} units "
        f"from the base, field sigma {model.target_sigma:.1f}",
        ", ".join(f"{s.value} {states.count(s)}" for s in RobotState)
        + f"; shots {len(errors)}"
        + (f", best estimate {min(errors):.2f} units from the target" if errors else ""),
    ]
    return summary(lines, None if model.running else _finished(model))


def _make_model() -> TargetTrackingModel:
    return TargetTrackingModel(rng=DEFAULT_SEED)


@solara.component
def Page():
    """One model per browser session (a module-level model would be shared by every tab)."""
    return ScenarioPage(
        make_model=_make_model,
        model_params=model_params,
        rows=[[Summary], [SwarmView], [Counts], [Huddling], [RobotTraits]],
        name="Tracking a target: courage, fear and cooperation",
        finished=_finished,
        play_interval=50,  # shorter, and a click on pause can wait behind the drawing
    )
