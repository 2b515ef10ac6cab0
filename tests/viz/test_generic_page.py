"""The generic `abm viz` page (abm/pages/viz.py, viz_page.py) for a scenario without app.py:
its inputs, its figures on every kind of Mesa space, the page in Solara's test renderer,
and in a real browser on three scenarios written as a user would (tests/viz/
user_scenarios.py, registered nowhere, served as ``user_scenarios:Class``).

Reuses the server and browser fixtures of test_apps.py.
"""

from __future__ import annotations

import contextlib
import os
import re
from decimal import Decimal
from pathlib import Path
from typing import ClassVar

import ipyvuetify as v
import numpy as np
import pytest
import solara
from browser import (
    READ_COUNTER,
    abm_viz,
    click_step,
    counter,
    free_port,
    pause,
    play,
    serve,
    wait_for_counter,
)
from test_apps import (
    RENDER_TIMEOUT,
    STEP_TIMEOUT,
    VIEWPORTS,
    _plots,
    _summary,
    _watch,
    browser,
    check_nothing_covers_a_figure,
)
from user_scenarios import (
    ColouredSchelling,
    ContinuousDrifters,
    CooperationNote,
    GridForagers,
    NetworkDilemma,
    TutorialMoney,
)

from abm import ScenarioModel
from abm.cli import main, scenario_app
from abm.scenarios import load_scenario, model_parameters, scenario_names
from abm.validation import check_number
from abm.viz import (
    parameter_help,
    parameter_inputs,
    probe_range,
    slider_position,
    slider_step,
)
from abm.viz_page import (
    SpaceFigure,
    model_space,
    page_reporters,
    scenario_page,
    summary_lines,
    trait_names_of,
)
from models.foraging import ForagingModel
from models.leaving_room import LeavingRoomModel
from models.zero_sum import ZeroSumGameModel

__all__ = ["browser"]  # the fixture, imported for pytest
HERE = Path(__file__).resolve().parent
#: Mesa's own example models (a Mesa Scenario holds their parameters and seed).
SCHELLING = "mesa.examples.basic.schelling.model:Schelling"
BOLTZMANN = "mesa.examples.basic.boltzmann_wealth_model.model:BoltzmannWealth"


def test_sidebar_comes_from_declared_ranges_then_validation_then_defaults():
    inputs = parameter_inputs(ForagingModel)
    assert inputs["rng"]["type"] == "InputInt" and inputs["rng"]["label"] == "Seed"
    # declared in ForagingModel.parameter_ranges; the help is the docstring's Args line
    assert inputs["risk"] == {
        "type": "SliderFloat",
        "value": 0.2,
        "min": 0.0,
        "max": 1.0,
        "step": 0.05,
        "label": "Risk",
        "help": "probability that a robot on a hazard cell is hit, per step.",
    }
    # read from validation: check_int("width", low=3) -> [3, inf], capped at twice the default
    assert (inputs["width"]["min"], inputs["width"]["max"]) == (3, 40)
    # "width, height:" both; MAX_SIDE written as its value, and the slider's own ends
    assert inputs["width"]["help"] == "grid size in cells, 3 to 500; the slider: 3 to 40."
    assert inputs["n_robots"]["label"] == "N robots"
    assert inputs["regrowth"]["min"] == 0.0 and inputs["regrowth"]["max"] == 1.0
    assert inputs["learn"]["type"] == "Checkbox" and inputs["learn"]["value"] is True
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


def test_the_slider_position_is_where_the_browser_puts_a_value():
    """Vuetify's slider moves a value to its nearest position when the page paints: bite 1.0
    on the old slider (from 0.01 in steps of 0.0199) showed, and ran, 1.005 in Chromium."""
    assert slider_position(1.0, 0.01, 2.0, 0.0199) == 1.005
    assert slider_position(0.3, 0.0, 1.0, 0.1) == 0.3  # 3 * 0.1 is 0.30000000000000004
    assert slider_position(7, 0, 10, 5) == 5 and slider_position(9.0, 0.0, 4.0, 0.5) == 4.0


@pytest.mark.parametrize(
    "model_cls",
    [
        *(load_scenario(name) for name in scenario_names()),
        GridForagers,
        ContinuousDrifters,
        NetworkDilemma,
        TutorialMoney,
        SCHELLING,
        BOLTZMANN,
    ],
    ids=lambda c: c if isinstance(c, str) else c.__name__,
)
def test_every_input_opens_on_the_models_default_and_a_slider_holds_it(model_cls):
    from abm.scenarios import resolve_model

    model_cls = resolve_model(model_cls)
    defaults = model_parameters(model_cls)
    inputs = parameter_inputs(model_cls)
    assert len(inputs) > 1
    for name, spec in inputs.items():
        if name == "rng":
            continue
        assert spec["value"] == defaults[name], name
        assert type(spec["value"]) is type(defaults[name]), name
        if spec["type"].startswith("Slider"):
            low, high, step = spec["min"], spec["max"], spec["step"]
            assert low <= spec["value"] <= high, name
            offset = Decimal(repr(spec["value"])) - Decimal(repr(low))
            assert offset % Decimal(repr(step)) == 0, (name, spec)  # a position, exactly
            assert slider_position(spec["value"], low, high, step) == spec["value"], name


@pytest.mark.parametrize("page", ["foraging", SCHELLING, "zero-sum app", "tracking app"])
def test_every_slider_on_a_page_holds_its_value_at_a_position(page):
    """The play interval's too: from 1 in steps of 10, its 100 ms showed as 101 ms."""
    if page.endswith(" app"):
        from importlib import import_module

        Page = import_module(f"models.{page.split()[0].replace('-', '_')}.app").Page
    else:
        Page = scenario_page(page)
    _, rc = solara.render(Page(), handle_error=False)
    sliders = rc.find(v.Slider).widgets
    assert len(sliders) >= 3
    for slider in sliders:
        value, low, high, step = slider.v_model, slider.min, slider.max, slider.step
        assert slider_position(value, low, high, step) == value, (slider.label, low, step)


def test_a_default_no_round_step_reaches_gets_a_number_input():
    class Odd(ScenarioModel):
        parameter_ranges: ClassVar[dict] = {"share": (0.0, 1.0, 0.3), "size": (0, 9, 4)}

        def __init__(self, third=1 / 3, share=0.5, size=6, outside=5.0, rng=None):
            super().__init__(rng=rng)

    inputs = parameter_inputs(Odd)
    assert inputs["third"] == {
        "type": "InputFloat", "value": 1 / 3, "min": 0.0, "max": 1.0, "label": "Third"
    }  # fmt: skip
    assert inputs["share"]["step"] == 0.25  # the declared 0.3 misses 0.5: a round step below
    assert inputs["size"]["step"] == 1 and inputs["size"]["value"] == 6
    assert slider_step(0.7, 0.1, 1.1) == 0.01 and slider_step(2.0, 0.0, 4.0, 0.04) == 0.04
    room = parameter_inputs(type("Declared", (Odd,), {"parameter_ranges": {"outside": (0, 1)}}))
    assert room["outside"]["value"] == 5.0 and room["outside"]["max"] == 5.0  # grown to it


def test_help_comes_from_google_and_numpy_docstrings():
    assert parameter_help(GridForagers) == {
        "width": "grid width in cells, 3 to 50.",
        "n_agents": "number of grazers.",
        "regrow": "grass regrown per cell and step, in [0, 1].",
        "hexagonal": "a hexagonal grid instead of a square one.",
    }
    assert parameter_help(ContinuousDrifters) == {
        "n_agents": "number of drifters, 1 to 300.",
        "spread": "how far apart the traits start, in [0, 1].",
        "n_steps": "steps before the model stops.",
    }
    assert parameter_inputs(NetworkDilemma)["stubborn"]["max"] == 1.0  # from validation


def test_probe_reads_the_validation_message():
    assert probe_range(ForagingModel, "risk", 0.2) == (0.0, 1.0, 0.01)
    assert probe_range(ZeroSumGameModel, "update_order", "paper") == ["paper", "beliefs-first"]
    assert probe_range(ForagingModel, "learn", True) is None


def test_an_app_beside_the_model_wins_else_the_generic_page_is_served_from_memory():
    assert scenario_app("zero-sum").parent.name == "zero_sum"
    assert scenario_app("foraging") is None
    assert scenario_app("user_scenarios:GridForagers") is None


def test_viz_writes_and_follows_no_file_in_the_shared_temp_folder(tmp_path, monkeypatch, capsys):
    """The old generic page was written to $TMPDIR/abm-viz/<name>_app.py, through any symlink
    another user had put there. Now nothing is written: a planted link stays untouched."""
    import tempfile

    shared = tmp_path / "shared-tmp"
    (shared / "abm-viz").mkdir(parents=True)
    victim = tmp_path / "victim.txt"
    victim.write_text("mine")
    (shared / "abm-viz" / "foraging_app.py").symlink_to(victim)
    monkeypatch.setattr(tempfile, "tempdir", str(shared))
    monkeypatch.setenv("TMPDIR", str(shared))
    before = sorted(p.name for p in shared.rglob("*"))
    for scenario in ("foraging", "user_scenarios:NetworkDilemma"):
        assert main(["viz", scenario, "--port", str(free_port()), "--dry-run"]) == 0
        out = capsys.readouterr().out
        assert f"ABM_VIZ_SCENARIO={scenario} " in out and "solara run abm.pages.viz_app" in out
    assert victim.read_text() == "mine"
    assert sorted(p.name for p in shared.rglob("*")) == before


@pytest.mark.parametrize(
    ("scenario", "message"),
    [
        ("user_scenarios:NoSuchModel", "has no attribute 'NoSuchModel'"),
        ("user_scenarios:NeedsGraph", "missing 1 required positional argument: 'graph'"),
        (
            "user_scenarios:WrongColour",
            "WrongColour.page_color 'group' is not an attribute of any agent (MoneyAgent)",
        ),
    ],
)
def test_a_model_the_page_cannot_open_is_one_line_before_any_address(scenario, message, capsys):
    assert main(["viz", scenario, "--port", str(free_port())]) == 2
    out, err = capsys.readouterr()
    assert "http" not in out and err.count("\n") == 1 and message in err, err


def test_reporters_are_the_models_own_or_those_the_class_names():
    grid = GridForagers(rng=1)
    assert page_reporters(grid) == ["grass_left", "eaten"]  # mean_/std_<trait> shown apart
    assert page_reporters(ContinuousDrifters(rng=1)) == ["spread_x"]  # page_reporters


def test_a_class_picks_its_layer_and_reporters_and_a_wrong_name_says_so():
    class FoodView(ForagingModel):
        page_layer = "food"
        page_reporters: ClassVar[list[str]] = ["hits", "food_eaten"]

    model = FoodView(rng=2, width=8, height=8, n_robots=5)
    assert SpaceFigure(model, trait_names_of(model)).layer[0] == "food"
    assert page_reporters(model) == ["hits", "food_eaten"]
    assert SpaceFigure(ForagingModel(rng=2), ["boldness", "caution"]).layer[0] == "risk"
    FoodView.page_layer, FoodView.page_reporters = "water", ["rain"]
    with pytest.raises(ValueError, match="page_layer 'water' is not a property layer"):
        SpaceFigure(model, trait_names_of(model))
    with pytest.raises(ValueError, match=r"page_reporters names \['rain'\]"):
        page_reporters(model)


@pytest.mark.parametrize(
    ("model", "points"),
    [
        (GridForagers(rng=3), 25),
        (GridForagers(rng=3, hexagonal=True), 25),
        (ContinuousDrifters(rng=3), 40),
        (NetworkDilemma(rng=3), None),  # some agents have no traits
    ],
    ids=["grid", "hex", "continuous", "network"],
)
def test_the_space_is_drawn_without_touching_the_run(model, points):
    state = (model.rng.bit_generator.state, model.random.getstate())
    view = SpaceFigure(model, trait_names_of(model))
    first = view.png(model)
    assert first.startswith(b"\x89PNG")
    assert (model.rng.bit_generator.state, model.random.getstate()) == state
    dots = len(view.dots.get_offsets())
    if points is not None:
        assert dots == points and len(view.others.get_offsets()) == 0
    else:  # a network: traits agents as dots, the others as crosses, one per node
        assert dots + len(view.others.get_offsets()) == 60 and len(view.others.get_offsets())
    if view.layer is not None:
        assert view.layer[0] == "grass"  # the scenario's layer, not Mesa's "empty"
    model.step()
    if points is not None:  # the agents moved (the network's stay on their nodes)
        assert view.png(model) != first


def _legend(view) -> list[str]:
    return [t.get_text() for t in view.ax.get_legend().get_texts()]


def test_agents_are_coloured_by_the_attribute_the_class_names_with_a_legend_of_its_values():
    from abm.model import build_model

    model = build_model(ColouredSchelling, {}, 42)
    state = (model.rng.bit_generator.state, model.random.getstate())
    view = SpaceFigure(model, trait_names_of(model))
    view.png(model)
    assert (model.rng.bit_generator.state, model.random.getstate()) == state
    assert view.ax.get_title() == "OrthogonalMooreGrid: agents by type"
    assert _legend(view) == ["type 0", "type 1", "other agents"]
    colours = view.dots.get_facecolors()
    assert len(colours) == len(model.agents) and len(view.others.get_offsets()) == 0
    by_type = {}
    for agent, colour in zip(model.agents, colours, strict=True):
        by_type.setdefault(agent.type, set()).add(tuple(colour))
    assert sorted(by_type) == [0, 1] and all(len(c) == 1 for c in by_type.values())
    assert by_type[0] != by_type[1]  # the two groups are told apart


def test_a_numeric_colour_has_a_colour_bar_and_a_function_or_a_wrong_name_works_or_says_so():
    from matplotlib import colormaps

    class ByWealth(TutorialMoney):
        page_color: ClassVar[dict] = {"wealth": "viridis"}

    model = ByWealth(seed=3)
    for _ in range(6):
        model.step()
    view = SpaceFigure(model, [])
    view.png(model)
    wealth = np.array([a.wealth for a in model.agents], dtype=float)
    assert len(set(wealth)) > 2
    low, high = view.by.limits.low, view.by.limits.high
    expected = colormaps["viridis"]((wealth - low) / (high - low))
    assert np.allclose(view.dots.get_facecolors(), expected)
    assert view.key_axes.get_title(loc="left") == "wealth" and view.key_axes.collections
    assert view.ax.get_title() == "OrthogonalMooreGrid: agents by wealth"

    class Rich(TutorialMoney):
        @staticmethod
        def page_color(agent):
            return "rich" if agent.wealth > 1 else "poor"

    rich = Rich(seed=3)
    for _ in range(6):
        rich.step()
    view = SpaceFigure(rich, [])
    view.png(rich)
    assert _legend(view) == ["colour poor", "colour rich", "other agents"]

    class Typo(TutorialMoney):
        page_color = "welth"

    with pytest.raises(ValueError, match="page_color 'welth' is not an attribute of any agent"):
        SpaceFigure(Typo(seed=1), [])
    for wrong, message in [
        ({"wealth": "no-such-map"}, "colormap 'no-such-map' is not a matplotlib colormap"),
        ({"wealth": {1: "no-such-colour"}}, "page_color's colours: "),
        ({"a": "viridis", "b": "viridis"}, "page_color must map one attribute"),
        (3, "page_color must be an agent attribute's name, a function"),
    ]:
        Typo.page_color = wrong
        with pytest.raises(ValueError, match=re.escape(message)):
            SpaceFigure(Typo(seed=1), [])


def test_a_model_without_traits_is_not_titled_by_dominant_trait():
    money = TutorialMoney(seed=1)
    plain = SpaceFigure(money, [])
    assert plain.ax.get_title() == "OrthogonalMooreGrid: agents"
    assert summary_lines(money, ["Gini"])[0] == "Step 0: 50 agents"
    assert _legend(plain) == ["agents"]
    grid = GridForagers(rng=1)
    traits = SpaceFigure(grid, trait_names_of(grid))
    assert traits.ax.get_title().endswith(": agents by dominant trait")
    assert _legend(traits) == ["greed dominant", "rest dominant", "other agents"]


def test_a_network_is_drawn_at_the_models_layout_else_a_seeded_one():
    model = NetworkDilemma(rng=5)
    view = SpaceFigure(model, trait_names_of(model))
    agent = next(iter(model.agents))
    assert np.allclose(view.where(agent), model.layout[agent.cell.coordinate])
    del model.layout
    again = [SpaceFigure(model, trait_names_of(model)).where(agent) for _ in range(2)]
    assert again[0] == again[1] and not np.allclose(again[0], view.where(agent))


def _texts(rc) -> str:
    return " ".join(str(w.children) for w in rc.find(v.Html).widgets)


def test_the_page_has_the_scenario_pages_parts(monkeypatch):
    """In Solara's test renderer: values in the labels, help, the Reset note, an integer
    step counter, the class's component and the page's own, the finished state."""
    extra = []

    def Note(model):
        extra.append(model.steps)
        return solara.Text(f"my note at {model.steps}")

    Page = scenario_page("user_scenarios:ContinuousDrifters", components=[Note])
    _, rc = solara.render(Page(), handle_error=False)
    rc.find(v.Slider, label="N agents: 40").assert_single()
    rc.find(v.TextField, label="Seed").assert_single()
    texts = _texts(rc)
    assert "Changes apply on Reset." in texts and "number of drifters, 1 to 300." in texts
    assert "Step: 0" in texts and "my note at 0" in texts and "Latest: spread_x" in texts
    for expected in (1, 2, 3):
        rc.find(v.Btn, children=["Step"]).widget.click()
        assert f"Step: {expected}" in _texts(rc)
    assert "Finished at step 3" in _texts(rc)
    assert rc.find(v.Btn, children=["Step"]).widget.disabled
    rc.find(v.Btn, children=["Reset"]).widget.click()
    assert "Step: 0" in _texts(rc) and "Finished" not in _texts(rc)
    with pytest.raises(ValueError, match="page components must be functions"):
        scenario_page(NetworkDilemma, components=["not a component"])
    with pytest.raises(ValueError, match="render_interval must be an integer in"):
        scenario_page(NetworkDilemma, render_interval=0)
    network = scenario_page(NetworkDilemma)
    _, rc = solara.render(network(), handle_error=False)
    assert "Cooperating now" in _texts(rc)  # page_components
    assert NetworkDilemma.page_components == [CooperationNote]


@pytest.mark.parametrize("scenario", ["foraging", "user_scenarios:TutorialMoney", SCHELLING])
def test_the_page_opens_on_and_resets_to_the_models_defaults_and_seed(scenario):
    """The page builds its model as ``abm run`` does (rng=, seed= or a Mesa Scenario), with
    the defaults: Reset passes the model only what the user changed, and the seed."""
    from abm.model import build_model
    from abm.scenarios import resolve_model

    seen = []

    def Record(model):
        seen.append(model)
        return solara.Text("recorded")

    model_cls = resolve_model(scenario)
    fresh = build_model(model_cls, {}, 42)
    for _ in range(3):
        fresh.step()
    Page = scenario_page(scenario, components=[Record])
    _, rc = solara.render(Page(), handle_error=False)
    for _ in range(3):
        rc.find(v.Btn, children=["Step"]).widget.click()
    rc.find(v.Btn, children=["Reset"]).widget.click()
    assert len({id(m) for m in seen}) == 2  # the first model, then Reset's
    for _ in range(3):
        rc.find(v.Btn, children=["Step"]).widget.click()
    model = seen[-1]
    assert model.steps == 3
    assert model.datacollector.get_model_vars_dataframe().equals(
        fresh.datacollector.get_model_vars_dataframe()
    )
    if scenario == "foraging":
        assert model.bite == 1.0


def test_a_number_the_model_refuses_is_shown_on_reset_and_the_model_kept():
    class Third(ScenarioModel):
        """A share no round slider step reaches."""

        def __init__(self, share: float = 1 / 3, rng=None) -> None:
            super().__init__(rng=rng)
            self.share = check_number("share", share, low=0, high=1)

    _, rc = solara.render(scenario_page(Third)(), handle_error=False)
    field = rc.find(v.TextField, label="Share")
    field.assert_single()  # a number input, not a slider
    field.widget.v_model = "2.5"
    rc.find(v.Btn, children=["Reset"]).widget.click()
    alert = rc.find(v.Alert).widget
    assert "cannot build the model: share must be in [0, 1]; got 2.5" in str(alert.children)
    rc.find(v.Btn, children=["Step"]).widget.click()
    assert "Step: 1" in _texts(rc)  # the model the page had


#: Per scenario: a sidebar label with its value, a help text, the images of the page
#: (summary has none: space, traits, reporters, and nothing more).
BROWSER_CASES = {
    "user_scenarios:GridForagers": ("Width: 12", "grid width in cells", 3),
    "user_scenarios:ContinuousDrifters": ("Spread: 0.5", "how far apart", 3),
    "user_scenarios:NetworkDilemma": ("N nodes: 60", "share of citizens", 3),
}


@pytest.mark.parametrize("scenario", list(BROWSER_CASES))
def test_generic_page_of_a_user_scenario_steps_in_a_real_browser(browser, scenario, tmp_path):
    label, helptext, images = BROWSER_CASES[scenario]
    port = free_port()
    env = {"PYTHONPATH": os.pathsep.join(filter(None, (str(HERE), os.environ.get("PYTHONPATH"))))}
    with serve(abm_viz(scenario, port), port, tmp_path / "server.log", env=env) as url:
        page = browser.new_page(viewport=VIEWPORTS[0])
        problems = _watch(page, url)
        try:
            page.goto(url)
            wait_for_counter(page, RENDER_TIMEOUT)
            page.wait_for_function(f"document.images.length >= {images}", timeout=RENDER_TIMEOUT)
            assert counter(page) == 0
            page.get_by_text(re.compile(r"^Step: 0$")).wait_for()  # an integer, not "0.0"
            for shown in (label, helptext, "Changes apply on Reset.", "Latest: "):
                assert page.get_by_text(shown).count() >= 1, shown
            assert page.get_by_text(re.compile("^(Time: |Page 0)", re.I)).count() == 0
            plots0, summary0 = _plots(page), _summary(page)
            for _ in range(2):
                click_step(page, STEP_TIMEOUT)
            assert counter(page) == 2
            page.wait_for_function(
                "old => [...document.images].map(e => e.src).join() !== old",
                arg=",".join(plots0),
                timeout=STEP_TIMEOUT,
            )
            assert _summary(page) != summary0 and len(_plots(page)) == images
            if scenario.endswith("NetworkDilemma"):
                assert page.get_by_text("Cooperating now").count() == 1
            if scenario.endswith("GridForagers"):  # no banner, no cell over a figure
                for viewport in VIEWPORTS:
                    page.set_viewport_size(viewport)
                    page.wait_for_timeout(300)
                    check_nothing_covers_a_figure(page)
            if scenario.endswith("ContinuousDrifters"):  # it stops after 3 steps
                click_step(page, STEP_TIMEOUT)
                finished = page.get_by_text(re.compile("^Finished at step 3"))
                finished.first.wait_for()  # in the summary and under the step counter
                assert page.get_by_role("button", name="Step").is_disabled()
            page.get_by_role("button", name="Reset").click()
            page.wait_for_function(f"() => ({READ_COUNTER})() === 0", timeout=STEP_TIMEOUT)
        finally:
            page.screenshot(path=tmp_path / "last.png", full_page=True)
            page.close()
    log = (tmp_path / "server.log").read_text()
    assert "Traceback" not in log, log[-3000:]
    assert not problems, f"console errors or outside requests: {problems}"


@contextlib.contextmanager
def generic_page(browser, scenario: str, tmp_path):
    """``abm viz --generic scenario`` (the generic page even where the model ships an
    app.py, as Mesa's examples do) loaded until its counter and figures show; yields the
    page and its console errors and outside requests; checks the server logged no error."""
    port = free_port()
    env = {"PYTHONPATH": os.pathsep.join(filter(None, (str(HERE), os.environ.get("PYTHONPATH"))))}
    cmd = [*abm_viz(scenario, port), "--generic"]
    with serve(cmd, port, tmp_path / "server.log", env=env) as url:
        page = browser.new_page(viewport=VIEWPORTS[0])
        problems = _watch(page, url)
        try:
            page.goto(url)
            wait_for_counter(page, RENDER_TIMEOUT)
            page.wait_for_function("document.images.length >= 2", timeout=RENDER_TIMEOUT)
            yield page, problems
        finally:
            page.screenshot(path=tmp_path / "last.png", full_page=True)
            page.close()
    log = (tmp_path / "server.log").read_text()
    assert "Traceback" not in log, log[-3000:]
    assert not problems, f"console errors or outside requests: {problems}"


def _no_error_text(page) -> None:
    shown = page.get_by_text(re.compile("Traceback|error in step|cannot build|Error:"))
    assert shown.count() == 0, shown.all_inner_texts()


def test_the_foraging_page_opens_on_and_resets_to_its_defaults_as_abm_run_builds_it(
    browser, tmp_path
):
    """The issue's case: bite 1.0 on a slider from 0.01 in steps of 0.0199 showed 1.005 from
    the first paint, and Reset ran it (food eaten at step 8: 16.38, not abm run's 16.35)."""
    model = ForagingModel(rng=42)
    for _ in range(8):
        model.step()
    eaten = f"food_eaten {model.datacollector.model_vars['food_eaten'][-1]:.4g}"
    with generic_page(browser, "foraging", tmp_path) as (page, _):
        assert page.get_by_text(re.compile(r"^Bite: 1$")).count() == 1
        page.get_by_role("button", name="Reset").click()
        page.wait_for_function(f"() => ({READ_COUNTER})() === 0", timeout=STEP_TIMEOUT)
        for _ in range(8):
            click_step(page, STEP_TIMEOUT)
        page.get_by_text(re.compile(r"^Step 8: ")).wait_for(timeout=STEP_TIMEOUT)
        assert eaten in _summary(page), (eaten, _summary(page))
        assert page.get_by_text(re.compile(r"^Bite: 1$")).count() == 1  # still the default
        _no_error_text(page)


@pytest.mark.parametrize(
    ("scenario", "reporter"),
    [
        (SCHELLING, "happy"),
        (BOLTZMANN, "Gini"),
        ("user_scenarios:ColouredSchelling", "happy"),
        ("user_scenarios:TutorialMoney", "Gini"),
    ],
    ids=["Schelling", "BoltzmannWealth", "ColouredSchelling", "TutorialMoney"],
)
def test_plain_mesa_models_step_on_the_generic_page(browser, scenario, reporter, tmp_path):
    """Mesa's own examples (a Mesa Scenario holds their parameters) and a model written as
    Mesa's tutorial writes one (seeded by ``seed=``), none of them with traits."""
    with generic_page(browser, scenario, tmp_path) as (page, _):
        assert counter(page) == 0
        assert f"Latest: {reporter} " in _summary(page)  # its DataCollector's reporters
        assert len(_plots(page)) == 2  # its grid and its reporters (no traits figure)
        plots0 = _plots(page)
        for _ in range(2):
            click_step(page, STEP_TIMEOUT)
        assert counter(page) == 2
        page.wait_for_function(
            "old => [...document.images].map(e => e.src).join() !== old",
            arg=",".join(plots0),
            timeout=STEP_TIMEOUT,
        )
        if scenario == BOLTZMANN:  # it never stops: Play, then pause
            play(page)
            page.wait_for_function(
                f"() => ({READ_COUNTER})() >= 4", timeout=STEP_TIMEOUT, polling="raf"
            )
            pause(page)
        _no_error_text(page)


@pytest.mark.parametrize("kind", ["MultiGrid", "HexSingleGrid", "ContinuousSpace", "NetworkGrid"])
def test_the_older_mesa_space_grids_are_drawn_too(kind):
    """``mesa.space`` (maintenance-only, still used): agents at their ``pos``."""
    import warnings

    import mesa
    import mesa.space
    import networkx as nx

    from abm import PersonalityAgent

    class Walker(PersonalityAgent, mesa.Agent):
        trait_names = ("a", "b")

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # mesa.space warns that it is maintenance-only
        model = mesa.Model(rng=1)
        if kind == "NetworkGrid":
            model.grid = mesa.space.NetworkGrid(nx.cycle_graph(8))
        elif kind == "ContinuousSpace":
            model.space = mesa.space.ContinuousSpace(5, 5, False)
        else:
            model.grid = getattr(mesa.space, kind)(5, 5, True)
        space = model_space(model)
        for i in range(5):
            agent = Walker(model, traits=[0.9, 0.1] if i % 2 else [0.2, 0.8], normalized=True)
            where = {"NetworkGrid": i, "ContinuousSpace": (i * 0.9, i * 0.5)}.get(kind, (i, i))
            space.place_agent(agent, where)
        view = SpaceFigure(model, ["a", "b"])
        assert view.png(model).startswith(b"\x89PNG")
    xy = view.dots.get_offsets()
    assert len(xy) == 5 and len(np.unique(np.round(xy, 6), axis=0)) == 5
    (x0, x1), (y0, y1) = view.box
    assert (x0 <= xy[:, 0]).all() and (xy[:, 0] <= x1).all() and (y0 <= xy[:, 1]).all()
    assert (xy[:, 1] <= y1).all()
