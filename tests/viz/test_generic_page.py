"""The generic `abm viz` page (abm/viz.py) for a scenario without app.py, in a real browser.

Reuses the server and browser fixtures of test_apps.py.
"""

from __future__ import annotations

from browser import (
    READ_COUNTER,
    click_step,
    counter,
)
from test_apps import (
    RENDER_TIMEOUT,
    STEP_TIMEOUT,
    VIEWPORTS,
    _plots,
    _summary,
    browser,
    check_nothing_covers_a_figure,
    opened_page,
)

from abm.cli import scenario_app
from abm.viz import parameter_inputs, probe_range, scenario_page
from models.foraging import ForagingModel
from models.leaving_room import LeavingRoomModel
from models.zero_sum import ZeroSumGameModel

__all__ = ["browser"]  # the fixture, imported for pytest


def test_sidebar_comes_from_declared_ranges_then_validation_then_defaults():
    inputs = parameter_inputs(ForagingModel)
    assert inputs["rng"]["type"] == "SliderInt"
    # declared in ForagingModel.parameter_ranges
    assert inputs["risk"] == {
        "type": "SliderFloat",
        "value": 0.2,
        "min": 0.0,
        "max": 1.0,
        "step": 0.05,
        "label": "risk",
    }
    # read from validation: check_int("width", low=3) -> [3, inf], capped at twice the default
    assert (inputs["width"]["min"], inputs["width"]["max"]) == (3, 40)
    assert inputs["regrowth"]["min"] == 0.0 and inputs["regrowth"]["max"] == 1.0
    assert inputs["learn"] == {"type": "Checkbox", "value": True, "label": "learn"}
    room = parameter_inputs(LeavingRoomModel)
    assert room["conflict"]["values"] == ["all", "colliding", "pairs"]
    assert "initial_traits" not in room and "payoff_x" not in room  # arrays: model default
    # eta in (0, 1]: an open end moves in by one step, so every slider value is valid
    eta = parameter_inputs(ZeroSumGameModel)["eta"]
    assert eta["min"] > 0 and eta["max"] == 1.0
    for params in (inputs, room):
        for name, spec in params.items():
            if spec["type"].startswith("Slider"):
                assert spec["min"] <= spec["value"] <= spec["max"], name


def test_probe_reads_the_validation_message():
    assert probe_range(ForagingModel, "risk", 0.2) == (0.0, 1.0, 0.01)
    assert probe_range(ZeroSumGameModel, "update_order", "paper") == ["paper", "beliefs-first"]
    assert probe_range(ForagingModel, "learn", True) is None


def test_viz_falls_back_to_the_generic_page():
    app = scenario_app("foraging")
    assert app.name == "foraging_app.py"
    assert "scenario_page('foraging')" in app.read_text()
    assert scenario_app("zero-sum").parent.name == "zero_sum"  # an app.py still wins
    assert callable(scenario_page(ForagingModel))


def test_generic_page_steps_and_resets_in_a_real_browser(browser, tmp_path):
    with opened_page(browser, "foraging", tmp_path, "foraging-last.png") as (page, problems):
        assert counter(page) == 0
        page.locator(".abm-summary").wait_for(timeout=RENDER_TIMEOUT)
        page.wait_for_function("document.images.length >= 2", timeout=RENDER_TIMEOUT)
        assert page.get_by_text("risk").count() >= 1  # a sidebar slider
        plots0, summary0 = _plots(page), _summary(page)
        click_step(page, STEP_TIMEOUT)
        assert counter(page) >= 1
        page.wait_for_function(
            "old => [...document.images].map(e => e.src).join() !== old",
            arg=",".join(plots0),
            timeout=STEP_TIMEOUT,
        )
        page.wait_for_function(
            "old => document.querySelector('.abm-summary').innerText !== old",
            arg=summary0,
            timeout=STEP_TIMEOUT,
        )
        page.screenshot(path=tmp_path / "foraging.png", full_page=True)
        for viewport in VIEWPORTS:  # no banner, no grid cell over a figure
            page.set_viewport_size(viewport)
            page.wait_for_timeout(300)
            check_nothing_covers_a_figure(page)
        page.get_by_role("button", name="Reset").click()
        page.wait_for_function(f"() => ({READ_COUNTER})() === 0", timeout=STEP_TIMEOUT)
    assert not problems, f"console errors or outside requests: {problems}"
