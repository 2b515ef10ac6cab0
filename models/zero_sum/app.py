"""Browser page of the zero-sum scenario: both players' strategy frequencies converging to
the exact LP optimum, and the exploitability V12 (eq. 22-25) falling over time.

Run with ``abm viz zero-sum`` (or ``solara run models/zero_sum/app.py``).
"""

from __future__ import annotations

import numpy as np
import solara
from matplotlib.figure import Figure
from mesa.visualization import SolaraViz

from models.zero_sum.model import UPDATE_ORDERS, ZeroSumGameModel

#: Sliders and choices shown in the sidebar; they apply on Reset.
model_params = {
    "rng": {"type": "SliderInt", "value": 42, "min": 0, "max": 999, "step": 1, "label": "Seed"},
    "eta": {
        "type": "SliderFloat",
        "value": 0.1,
        "min": 0.01,
        "max": 1.0,
        "step": 0.01,
        "label": "Learning rate eta (eq. 5)",
    },
    "update_order": {
        "type": "Select",
        "value": "paper",
        "values": list(UPDATE_ORDERS),
        "label": "Update order",
    },
    "n_iterations": {
        "type": "SliderInt",
        "value": 5000,
        "min": 100,
        "max": 20000,
        "step": 100,
        "label": "Iterations",
    },
}


def _history(model: ZeroSumGameModel):
    """The collected rows and the iteration each row was taken at."""
    df = model.datacollector.get_model_vars_dataframe()
    return df, df["iteration"].to_numpy()


def _frequency_plot(player_name: str, optimum_name: str):
    """A component: one player's empirical action frequencies beside its LP optimum."""

    def StrategyFrequencies(model: ZeroSumGameModel):
        df, x = _history(model)
        player = getattr(model, player_name)
        optimum = getattr(model.solution, optimum_name)
        fig = Figure(figsize=(6, 3.6), layout="constrained")
        ax = fig.subplots()
        for i, p_star in enumerate(optimum):
            label = f"{player.name}{i + 1}"
            if len(df):
                ax.plot(x, df[f"freq_{label}"], color=f"C{i}", lw=1.2, label=label)
            ax.axhline(p_star, color=f"C{i}", ls="--", lw=0.9)
        ax.set_title(
            f"player {player.name}: action frequencies (solid) vs LP optimum (dashed)", fontsize=9
        )
        ax.set_xlabel("iteration")
        ax.set_ylabel("probability")
        ax.set_ylim(-0.02, 1.02)
        if len(df):
            ax.legend(fontsize=7, ncol=3, loc="upper right")
        return solara.FigureMatplotlib(fig, format="png")

    return StrategyFrequencies


def Exploitability(model: ZeroSumGameModel):
    """V12 = V1 + V2 at the empirical frequencies and at the current mixed strategies."""
    df, x = _history(model)
    fig = Figure(figsize=(6, 3.4), layout="constrained")
    ax = fig.subplots()
    if len(df):
        ax.plot(x, df["exploitability"], color="C3", label="empirical frequencies")
        ax.plot(x, df["exploitability_q"], color="C7", lw=0.8, label="mixed strategies q")
        if (df[["exploitability", "exploitability_q"]] > 0).any().any():
            ax.set_yscale("log")
        ax.legend(fontsize=8)
    ax.set_title("exploitability V12 (0 exactly at the Nash point)", fontsize=9)
    ax.set_xlabel("iteration")
    return solara.FigureMatplotlib(fig, format="png")


def Summary(model: ZeroSumGameModel):
    """The numbers behind the plots, as text."""
    v12 = model.exploitability_empirical
    lines = [
        f"Iteration {model.steps} of {model.n_iterations}, eta = {model.eta:g}",
        f"exploitability V12 = {v12:.4f}" if model.steps else "exploitability V12 = n/a",
        f"mean payoff to B = {model.mean_payoff_b:.4f} "
        f"(game value to B = {model.solution.col_value:.4f})",
        "A's frequencies (LP optimum): "
        + _vector(model.player_a.empirical_frequency, model.solution.row_strategy),
        "B's frequencies (LP optimum): "
        + _vector(model.player_b.empirical_frequency, model.solution.col_strategy),
    ]
    # Plain text: solara.Markdown would fetch KaTeX, which solara-assets does not ship.
    with solara.Column(classes=["abm-summary"], gap="4px") as summary:
        for line in lines:
            solara.Text(line)
    return summary


def _vector(freq: np.ndarray, optimum: np.ndarray) -> str:
    return " ".join(f"{f:.3f} ({o:.3f})" for f, o in zip(freq, optimum, strict=True))


@solara.component
def Page():
    """One model per browser session (a module-level model would be shared by every tab)."""
    model = solara.use_memo(lambda: ZeroSumGameModel(rng=42), dependencies=[])
    return SolaraViz(
        model,
        components=[
            _frequency_plot("player_a", "row_strategy"),
            _frequency_plot("player_b", "col_strategy"),
            Exploitability,
            Summary,
        ],
        model_params=model_params,
        render_interval=25,
        name="Zero-sum game: personality-trait fictitious play",
    )
