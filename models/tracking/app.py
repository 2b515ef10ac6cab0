"""Browser page of the target-tracking scenario: the base, the target's Gaussian field as a
background, robots coloured by their dominant trait (returning robots drawn apart), the
trait means, the active/returning/home counts and the number of clusters over time.

Run with ``abm viz tracking`` (or ``solara run models/tracking/app.py``).

The swarm is drawn by a plain matplotlib component rather than ``SpaceRenderer``: Mesa's
space renderer has no background field for a continuous space, and its matplotlib backend
removes every image and line on each step, applying ``post_process`` only once.
"""

from __future__ import annotations

import numpy as np
import solara
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from mesa.visualization import SolaraViz, make_plot_component

from models.tracking import READINGS, SHOT_MODELS, RobotState, TargetTrackingModel
from models.tracking.agents import TRAIT_NAMES

#: Colour of a robot by its largest trait (courage, fear, cooperation).
TRAIT_COLORS = {"courage": "tab:red", "fear": "tab:blue", "cooperation": "tab:green"}
#: Field grid resolution (cells per side) of the background.
FIELD_CELLS = 160

#: Sliders and choices shown in the sidebar; they apply on Reset.
model_params = {
    "rng": {"type": "SliderInt", "value": 42, "min": 0, "max": 999, "step": 1, "label": "Seed"},
    "n_robots": {
        "type": "SliderInt",
        "value": 20,
        "min": 20,
        "max": 100,
        "step": 1,
        "label": "Robots",
    },
    # At most 20, the fewest robots the slider above allows, so every pair is valid.
    "n_courageous": {
        "type": "SliderInt",
        "value": 0,
        "min": 0,
        "max": 20,
        "step": 1,
        "label": "Fixed courageous robots",
    },
    "shot_model": {
        "type": "Select",
        "value": "eq46",
        "values": list(SHOT_MODELS),
        "label": "Shot model (eq. 46 / 47)",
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
    },
}


def _window(model: TargetTrackingModel) -> tuple[float, float, float, float]:
    """A square view holding the base, the target and its field's main lobe."""
    target = complex(model.target)
    centre = (model.base + target) / 2
    half = abs(target - model.base) / 2 + 1.2 * model.target_sigma
    return centre.real - half, centre.real + half, centre.imag - half, centre.imag + half


def _field(model: TargetTrackingModel, window) -> np.ndarray:
    """T(x, y) of the target (eq. 37) on a FIELD_CELLS x FIELD_CELLS grid."""
    x0, x1, y0, y1 = window
    xs, ys = np.linspace(x0, x1, FIELD_CELLS), np.linspace(y0, y1, FIELD_CELLS)
    gx, gy = np.meshgrid(xs, ys)
    d2 = (gx - model.target.real) ** 2 + (gy - model.target.imag) ** 2
    return model.target_K * np.exp(-d2 / (2 * model.target_sigma**2))


def SwarmView(model: TargetTrackingModel):
    """The plane: target field, base, target, robots out (by dominant trait), estimates."""
    window = _window(model)
    field = _field(model, window)
    fig = Figure(figsize=(5.6, 5.2), layout="constrained")
    ax = fig.subplots()
    image = ax.imshow(field, origin="lower", extent=window, cmap="Greys", alpha=0.55)
    fig.colorbar(image, ax=ax, shrink=0.7, label="target field T")

    robots = [r for r in model.robots if r.state in (RobotState.ACTIVE, RobotState.RETURNING)]
    for state, marker, size in ((RobotState.ACTIVE, "o", 28), (RobotState.RETURNING, "v", 40)):
        group = [r for r in robots if r.state is state]
        if not group:
            continue
        colors = [TRAIT_COLORS[TRAIT_NAMES[int(np.argmax(r.traits))]] for r in group]
        filled = state is RobotState.ACTIVE
        ax.scatter(
            [r.x for r in group],
            [r.y for r in group],
            s=size,
            marker=marker,
            c=colors if filled else "none",
            edgecolors="k" if filled else colors,
            linewidths=0.5 if filled else 1.4,
            zorder=3,
        )
    if model.shots:
        shots = np.array([(s["x"], s["y"]) for s in model.shots])
        ax.scatter(*shots.T, marker="x", s=22, c="tab:purple", lw=1, zorder=2)
    ax.plot(model.base.real, model.base.imag, "ks", ms=9, zorder=4)
    ax.plot(model.target.real, model.target.imag, "*", color="gold", mec="k", ms=16, zorder=4)
    ax.set_xlim(window[0], window[1])
    ax.set_ylim(window[2], window[3])
    ax.set_aspect("equal")
    ax.set_title(f"step {model.steps}", fontsize=10)
    ax.legend(handles=_legend(), fontsize=7, loc="upper left", framealpha=0.8)
    return solara.FigureMatplotlib(fig, format="png")


def _legend() -> list[Line2D]:
    def mark(label, **kw):
        return Line2D([], [], ls="", label=label, **kw)

    handles = [mark(f"{t} highest", marker="o", mfc=c, mec="k") for t, c in TRAIT_COLORS.items()]
    return [
        *handles,
        mark("shot, returning", marker="v", mfc="none", mec="0.3"),
        mark("estimate of the target", marker="x", mec="tab:purple"),
        mark("base", marker="s", mfc="k", mec="k"),
        mark("target", marker="*", mfc="gold", mec="k", ms=10),
    ]


def _axes(ylabel: str, ylim=None):
    def post_process(ax) -> None:
        ax.set(xlabel="step", ylabel=ylabel)
        if ylim is not None:
            ax.set_ylim(*ylim)

    return post_process


TraitMeans = make_plot_component(
    {f"mean_{t}": c for t, c in TRAIT_COLORS.items()},
    post_process=_axes("mean trait of active robots", (0, 1)),
    backend="matplotlib",
)
Counts = make_plot_component(
    {"n_active": "tab:orange", "n_returning": "tab:purple", "n_home": "k"},
    post_process=_axes("robots"),
    backend="matplotlib",
)
Clusters = make_plot_component(
    {"n_clusters": "tab:brown"},
    post_process=_axes("clusters (links < 2 sigma_R)"),
    backend="matplotlib",
)


def Summary(model: TargetTrackingModel):
    """The numbers behind the plots, as text."""
    errors = [s["error"] for s in model.shots]
    states = [r.state for r in model.robots]
    lines = [
        f"Step {model.steps}, {model.n_robots} robots "
        f"({model.n_courageous} fixed courageous), shot model {model.shot_model}",
        "waiting / active / returning / home: "
        + " / ".join(str(states.count(s)) for s in RobotState),
        f"shots: {len(errors)}"
        + (f", best estimate {min(errors):.2f} units from the target" if errors else ""),
        f"target {abs(model.target - model.base):.1f} units from the base, "
        f"sigma {model.target_sigma:.1f}",
        "mission " + ("running" if model.running else f"over after {model.total_time} steps"),
    ]
    # Plain text: solara.Markdown would fetch KaTeX, which solara-assets does not ship.
    with solara.Column(classes=["abm-summary"], gap="4px") as summary:
        for line in lines:
            solara.Text(line)
    return summary


@solara.component
def Page():
    """One model per browser session (a module-level model would be shared by every tab)."""
    model = solara.use_memo(lambda: TargetTrackingModel(rng=42), dependencies=[])
    return SolaraViz(
        model,
        components=[SwarmView, TraitMeans, Counts, Clusters, Summary],
        model_params=model_params,
        name="Tracking a target: courage, fear and cooperation",
    )
