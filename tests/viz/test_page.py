"""abm.page's controller without a browser (Solara's test renderer): a batch of steps, by
Step or by a frame of Play, stops where the run ends, whatever the render interval."""

from __future__ import annotations

import time

import ipyvuetify as v
import solara
from mesa.visualization.utils import update_counter

from abm.page import Controller, advance
from models.zero_sum.app import Summary
from models.zero_sum.model import ZeroSumGameModel


class Countdown:
    """A model that ends after ``n`` steps."""

    def __init__(self, n: int) -> None:
        self.n, self.steps, self.running = n, 0, True

    def step(self) -> None:
        assert self.running, "stepped after the end"
        self.steps += 1
        self.running = self.steps < self.n


def test_advance_never_steps_past_the_end():
    model = Countdown(100)
    assert [advance(model, 40) for _ in range(4)] == [40, 40, 20, 0]
    assert model.steps == 100
    stopped = Countdown(100)
    assert advance(stopped, 40, stop=lambda: stopped.steps >= 7) == 7


def _page(n_iterations: int, render_interval: int):
    """A controller over a zero-sum model; returns the render context and the reactive model."""
    held = {}

    @solara.component
    def Page():
        update_counter.get()
        first = solara.use_memo(lambda: ZeroSumGameModel(rng=1, n_iterations=n_iterations), [])
        model = held["model"] = solara.use_reactive(first)
        parameters = solara.use_reactive({"rng": 1, "n_iterations": n_iterations})
        Controller(model, parameters, solara.use_reactive(1), solara.use_reactive(render_interval))
        Summary(model.value)

    _, rc = solara.render(Page(), handle_error=False)
    return rc, held["model"]


def _texts(rc) -> str:
    return " ".join(str(w.children) for w in rc.find(v.Html).widgets)


def test_step_with_an_interval_that_does_not_divide_the_run_stops_at_the_end():
    rc, model = _page(100, 40)  # 40 + 40 + 20
    for expected in (40, 80, 100):
        rc.find(v.Btn, children=["Step"]).widget.click()
        assert model.value.steps == expected
    assert "Iteration 100 of 100" in _texts(rc)
    assert "All 100 iterations played" in _texts(rc)
    assert rc.find(v.Btn, children=["Step"]).widget.disabled
    rc.find(v.Btn, children=["Reset"]).widget.click()
    assert model.value.steps == 0 and not rc.find(v.Btn, children=["Step"]).widget.disabled


def test_play_with_an_interval_that_does_not_divide_the_run_stops_at_the_end():
    rc, model = _page(100, 30)  # 30 + 30 + 30 + 10
    rc.find(v.Btn, children=["▶"]).widget.click()
    deadline = time.monotonic() + 30  # the loop's thread steps, then the page renders
    while time.monotonic() < deadline and (
        model.value.running or "Iteration 100 of 100" not in _texts(rc)
    ):
        time.sleep(0.05)
    time.sleep(0.3)  # a frame more, if the loop were to take one
    assert model.value.steps == 100
    assert "Iteration 100 of 100" in _texts(rc)
    play = rc.find(v.Btn, children=["▶"])  # finished: Play again, and disabled
    assert play.widget.disabled and rc.find(v.Btn, children=["Step"]).widget.disabled


def test_in_a_notebook_the_controls_are_on_the_page_not_behind_the_menu(monkeypatch):
    """Outside Solara's server (a notebook) the sidebar would be folded behind the app
    bar's menu button: the controls and parameters are drawn above the figures instead."""
    import abm.page
    from models.zero_sum.app import Page

    assert not abm.page.controls_in_sidebar()  # this test process is no Solara server
    _, rc = solara.render(Page(), handle_error=False)
    inline = rc.find(v.Html, class_="abm-row abm-inline-controls")
    inline.assert_single()
    for label in ("Step", "Reset", "▶"):
        inline.find(v.Btn, children=[label]).assert_single()
    inline.find(v.Slider, label="Iterations: 5000").assert_single()
    monkeypatch.setattr(solara, "_using_solara_server", lambda: True)
    assert abm.page.controls_in_sidebar()


def test_no_calls_home_from_a_notebook(monkeypatch, tmp_path):
    """Solara's one-time Jupyter check loads solara.dev in a hidden iframe, and its
    telemetry posts from the kernel: both are off once a page module is imported."""
    import solara.checks
    import solara.server.settings

    import models.zero_sum.app  # noqa: F401 - imports abm.page

    monkeypatch.delenv("PYTEST_CURRENT_TEST", raising=False)  # Solara skips it under pytest
    monkeypatch.setenv("SOLARA_HOME", str(tmp_path))
    assert solara.checks.should_perform_jupyter_check() is False
    assert solara.server.settings.telemetry.mixpanel_enable is False
