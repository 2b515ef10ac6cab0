"""Browser page of the zero-sum scenario: both players' trait vectors gamma and action
frequencies converging to the exact LP optimum, and the exploitability V12 (eq. 22-25).

Run with ``abm viz zero-sum`` (or ``solara run models/zero_sum/app.py``).

The figures are drawn once and then only updated (``abm.page.LiveFigure``).
"""

from __future__ import annotations

import numpy as np
import solara

from abm.page import LiveFigure, ScenarioPage, figure, grown, image, integer_axis, summary
from models.zero_sum.model import READING, UPDATE_ORDERS, ZeroSumGameModel

DEFAULT_SEED = 42
#: Below this an optimal probability counts as 0 (those actions share one line).
ZERO = 1e-9

#: The sidebar's inputs; they apply on Reset.
model_params = {
    "rng": {"type": "InputInt", "value": DEFAULT_SEED, "label": "Seed"},
    "eta": {
        "type": "SliderFloat",
        "value": READING.by_name["eta"].default,
        "min": 0.01,
        "max": float(READING.by_name["eta"].high),
        "step": 0.01,
        "label": "Learning rate eta (eq. 5)",
    },
    "update_order": {
        "type": "Select",
        "value": READING.by_name["update_order"].default,
        "values": list(UPDATE_ORDERS),
        "label": "Update order",
        "help": {
            "paper": "as the paper lists it: play, update the traits, then the beliefs",
            "beliefs-first": "update the beliefs about the opponent before the traits",
        },
    },
    "n_iterations": {
        "type": "SliderInt",
        "value": 5000,
        "min": 100,
        "max": 20000,
        "step": 100,
        "label": "Iterations",
        "help": "Table 3 reports 5000",
    },
}


def _history(model: ZeroSumGameModel, column: str) -> tuple[np.ndarray, np.ndarray]:
    """One reporter's collected values and the iteration each was taken at."""
    mv = model.datacollector.model_vars
    y = np.asarray(mv.get(column, []), dtype=float)
    x = np.asarray(mv.get("iteration", []), dtype=float)  # step 0 is collected too
    return x, y


class PlayerFigure:
    """One player's gamma (bars) and action frequencies over time against its LP optimum."""

    def __init__(self, model: ZeroSumGameModel, player_name: str, optimum_name: str) -> None:
        self.player = player = getattr(model, player_name)
        optimum = np.asarray(getattr(model.solution, optimum_name), dtype=float)
        fig = figure(7.4, 3.2, left=0.08, right=0.77, bottom=0.16, top=0.88, wspace=0.32)
        self.live = live = LiveFigure(fig)
        gamma_ax, self.ax = fig.subplots(1, 2, width_ratios=(0.45, 1.0))
        names = [str(k + 1) for k in range(len(player.traits))]
        self.bars = live.moving(*gamma_ax.bar(names, np.zeros(len(names)), color="0.5"))
        if not isinstance(self.bars, tuple):
            self.bars = (self.bars,)
        gamma_ax.set(ylim=(0, 1.02), ylabel="trait value", xlabel="trait k of gamma")
        gamma_ax.tick_params(axis="x", labelsize=7 if len(names) > 6 else 9)
        gamma_ax.set_title(f"{player.name}'s traits gamma", fontsize=10)
        ax = self.ax
        self.lines = []
        zero = [i for i, p in enumerate(optimum) if p < ZERO]
        for i, p_star in enumerate(optimum):
            label = f"{player.name}{i + 1}"
            self.lines.append(live.moving(ax.plot([], [], color=f"C{i}", lw=1.2, label=label)[0]))
            if i not in zero:
                ax.axhline(p_star, color=f"C{i}", ls="--", lw=0.9)
        if zero:
            names0 = ", ".join(f"{player.name}{i + 1}" for i in zero)
            ax.axhline(0, color="0.3", ls="--", lw=1.2, label=f"optimum 0: {names0}")
        ax.set(xlabel="iteration", ylabel="frequency played", ylim=(-0.04, 1.02))
        ax.set_title(f"player {player.name}: frequencies (solid), LP optimum (dashed)", fontsize=10)
        integer_axis(ax.xaxis)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))

    def png(self, model: ZeroSumGameModel) -> bytes:
        for bar, value in zip(self.bars, self.player.traits, strict=True):
            bar.set_height(float(value))
        for i, line in enumerate(self.lines):
            line.set_data(*_history(model, f"freq_{self.player.name}{i + 1}"))
        xmax = grown(model.steps, 100, 500)
        self.ax.set_xlim(0, xmax)
        return self.live.png(static_key=xmax)


class ExploitabilityFigure:
    """V12 = V1 + V2 at the empirical frequencies and at the mixed strategies, log axis."""

    def __init__(self) -> None:
        fig = figure(7.4, 3.0, left=0.1, right=0.77, bottom=0.17, top=0.88)
        self.live = live = LiveFigure(fig)
        self.ax = ax = fig.subplots()
        self.lines = {
            "exploitability": live.moving(
                ax.plot([], [], color="C3", lw=1.3, label="at frequencies played")[0]
            ),
            "exploitability_q": live.moving(
                ax.plot([], [], color="C7", lw=0.9, label="at strategies q")[0]
            ),
        }
        ax.set_yscale("log")
        ax.set(xlabel="iteration", ylabel="V12 = V1 + V2", ylim=(1e-3, 10))
        # no trend in the title: the frequencies' V12 falls, the strategies' need not (with
        # eta = 0.1 it stays near 5)
        ax.set_title("exploitability V12: how far from a Nash point (0 at one)", fontsize=10)
        integer_axis(ax.xaxis)
        # beside the axes, as the players' legends; short labels: it reached the figure's
        # right edge and its frame was cut off
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))

    def png(self, model: ZeroSumGameModel) -> bytes:
        low = 1e-3
        for column, line in self.lines.items():
            x, y = _history(model, column)
            line.set_data(x, np.where(y > 0, y, np.nan))
            positive = y[y > 0]
            if len(positive):
                low = min(low, float(positive.min()))
        bottom = 10 ** np.floor(np.log10(low))
        xmax = grown(model.steps, 100, 500)
        self.ax.set(xlim=(0, xmax), ylim=(bottom, 10))
        return self.live.png(static_key=(xmax, bottom))


def PlayerA(model: ZeroSumGameModel):
    view = solara.use_memo(lambda: PlayerFigure(model, "player_a", "row_strategy"), [model])
    return image(view.png(model))


def PlayerB(model: ZeroSumGameModel):
    view = solara.use_memo(lambda: PlayerFigure(model, "player_b", "col_strategy"), [model])
    return image(view.png(model))


def Exploitability(model: ZeroSumGameModel):
    view = solara.use_memo(ExploitabilityFigure, [model])
    return image(view.png(model))


def _finished(model: ZeroSumGameModel) -> str:
    return f"All {model.n_iterations} iterations played. Press Reset to play again."


def _vector(freq: np.ndarray, optimum: np.ndarray) -> str:
    return " ".join(f"{f:.3f} ({o:.3f})" for f, o in zip(freq, optimum, strict=True))


def Summary(model: ZeroSumGameModel):
    """The numbers behind the plots, as text (n/a before the first iteration)."""
    played = model.steps > 0
    v12 = f"{model.exploitability_empirical:.4f}" if played else "n/a"
    payoff = f"{model.mean_payoff_b:.4f}" if played else "n/a"
    lines = [
        f"Iteration {model.steps} of {model.n_iterations}, eta = {model.eta:g}: "
        f"exploitability V12 = {v12}, mean payoff to B = {payoff} "
        f"(game value to B = {model.solution.col_value:.4f})",
        "A's frequencies (LP optimum): "
        + _vector(model.player_a.empirical_frequency, model.solution.row_strategy),
        "B's frequencies (LP optimum): "
        + _vector(model.player_b.empirical_frequency, model.solution.col_strategy),
    ]
    return summary(lines, None if model.running else _finished(model))


def _make_model() -> ZeroSumGameModel:
    return ZeroSumGameModel(rng=DEFAULT_SEED)


@solara.component
def Page():
    """One model per browser session (a module-level model would be shared by every tab)."""
    return ScenarioPage(
        make_model=_make_model,
        model_params=model_params,
        rows=[[Summary], [PlayerA], [PlayerB], [Exploitability]],
        name="Zero-sum game: personality-trait fictitious play",
        finished=_finished,
        render_interval=25,
    )
