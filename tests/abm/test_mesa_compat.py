"""abm.mesa_compat against the installed Mesa: each function does what it says, checked
through Mesa's public API (its own step loop, events, frames) wherever one exists."""

import random
import tomllib
from pathlib import Path

import mesa
import networkx as nx
import pytest
from mesa.discrete_space import Network, OrthogonalMooreGrid
from mesa.experimental.scenarios import Scenario
from packaging.requirements import Requirement
from packaging.specifiers import SpecifierSet
from packaging.version import Version

from abm import mesa_compat as mc

PYPROJECT = Path(__file__).resolve().parents[2] / "pyproject.toml"


class Counter(mesa.Model):
    """A model whose step counts its calls and collects ``calls`` and each agent's ``x``."""

    def __init__(self, rng=None):
        super().__init__(rng=rng)
        self.calls = 0
        for x in (0.5, 1.5):
            mesa.Agent(self).x = x
        self.datacollector = mesa.DataCollector({"calls": "calls"}, {"x": "x"})

    def step(self):
        self.calls += 1

    def note(self):
        """An event's callback (Mesa holds callbacks weakly: a bound method of the model)."""


def _clock(model):
    return model.steps, model.time, mc.next_step_time(model), mc.steps_executed(model)


def test_the_installed_mesa_is_the_tested_range_and_the_pin():
    pins = [Requirement(d) for d in tomllib.loads(PYPROJECT.read_text())["project"]["dependencies"]]
    (pin,) = [r for r in pins if r.name == "mesa"]
    assert pin.specifier == SpecifierSet(mc.MESA_TESTED)  # a new pin: test the seam
    assert Version(mesa.__version__) in pin.specifier


@pytest.mark.parametrize("k", [1, 5, 37])
def test_advance_clock_leaves_mesas_clock_as_k_steps_do_without_stepping(k):
    fast, slow = Counter(rng=1), Counter(rng=1)
    mc.advance_clock(fast, k)
    for _ in range(k):
        mc.mesa_step(slow)
    assert _clock(fast) == _clock(slow) == (k, float(k), k + 1.0, k)
    assert fast.calls == 0 and slow.calls == k
    assert mc.count_events(fast) == 1 and mc.only_steps_pending(fast)
    mc.mesa_step(fast)  # Mesa's own loop goes on from there: the next step at k + 1
    assert fast.calls == 1 and _clock(fast) == (k + 1, k + 1.0, k + 2.0, k + 1)


def test_paused_steps_leave_the_event_list_and_resume_counting_the_steps_run():
    model = Counter(rng=2)
    mc.pause_steps(model)
    assert mc.steps_paused(model) and mc.steps_active(model)
    assert mc.next_step_time(model) is None and mc.count_events(model) == 0
    assert not mc.only_steps_pending(model)
    model.run_for(3)  # the clock moves, no step runs
    assert (model.time, model.steps, model.calls) == (3.0, 0, 0)
    model.steps = 3  # three steps run elsewhere
    mc.resume_steps(model, 3)
    assert not mc.steps_paused(model) and _clock(model) == (3, 3.0, 4.0, 3)
    model.step()
    assert model.calls == 1 and _clock(model) == (4, 4.0, 5.0, 4)


def test_only_steps_pending_is_false_with_another_event_or_off_the_step_grid():
    model = Counter(rng=3)
    assert mc.only_steps_pending(model) and mc.count_generators(model) == 1
    event = model.schedule_event(model.note, at=2.0)
    assert not mc.only_steps_pending(model) and mc.count_events(model) == 2
    event.cancel()
    assert mc.only_steps_pending(model)
    model.run_until(2.5)  # the next step is due at 3.0, not time + 1
    assert not mc.only_steps_pending(model) and mc.next_step_time(model) == 3.0
    model.schedule_recurring(model.note, mesa.time.Schedule(interval=2.0))
    assert mc.count_generators(model) == 2


def test_user_step_is_the_models_own_step_and_mesa_step_runs_it_through_the_loop():
    model = Counter(rng=4)
    assert mc.user_step(model).__func__ is Counter.step
    mc.user_step(model)()  # the bare step: Mesa's clock stays
    assert (model.calls, model.steps, model.time) == (1, 0, 0.0)
    mc.mesa_step(model)
    assert (model.calls, model.steps, model.time) == (2, 1, 1.0)


class Hooked(mc.BeforeEventLoop, Counter):
    def __init__(self, rng=None):
        super().__init__(rng=rng)
        self.hooked = []

    def before_event_loop(self):
        self.hooked.append((self.time, self.calls))


def test_the_hook_runs_before_each_move_of_mesas_clock():
    model = Hooked(rng=5)
    model.step()
    model.run_for(2)
    model.run_until(4.5)
    mc.mesa_step(model)
    assert model.hooked == [(0.0, 0), (1.0, 1), (3.0, 3), (4.5, 4)]
    assert (model.calls, model.time) == (5, 5.5)


def test_agent_records_and_collection_times_read_back_mesas_collections():
    model = Counter(rng=6)
    for _ in range(2):
        model.step()
        model.datacollector.collect(model)
    model.datacollector.collect(model)  # a second collection at time 2: one set of agent rows
    dc = model.datacollector
    assert mc.collection_times(dc) == [1.0, 2.0, 2.0]
    records = mc.agent_records(dc)
    assert list(records) == [1.0, 2.0]
    assert records[2.0] == [(2.0, 1, 0.5), (2.0, 2, 1.5)]
    assert len(dc.get_agent_vars_dataframe()) == 4
    assert mc.collection_times(object()) is None


class Planted(mc.DerivedRecordsCollector):
    def __init__(self):
        super().__init__(agent_reporters={"x": "x"})

    def agent_records(self):
        return {1.0: [(1.0, 7, 0.25), (1.0, 8, 0.75)], 3.0: [(3.0, 7, 0.5), (3.0, 8, 1.0)]}


def test_a_derived_records_collector_feeds_mesas_own_frames():
    dc = Planted()
    frame = dc.get_agent_vars_dataframe()
    assert frame.index.names == ["Step", "AgentID"]
    assert frame["x"].tolist() == [0.25, 0.75, 0.5, 1.0]
    assert list(mc.agent_records(dc)) == [1.0, 3.0]


def test_space_cells_given_positions_and_property_layers():
    graph = nx.path_graph(3)
    layout = {0: (0.0, 1.0), 1: (2.0, 3.0), 2: (4.0, 5.0)}
    net = Network(graph, layout=layout, random=random.Random(0))
    cells = mc.space_cells(net)
    assert list(cells) == [0, 1, 2]
    assert {n: tuple(mc.given_position(c)) for n, c in cells.items()} == layout
    bare = Network(graph, layout=None, random=random.Random(0))
    assert [mc.given_position(c) for c in mc.space_cells(bare).values()] == [None] * 3
    grid = OrthogonalMooreGrid((3, 2), random=random.Random(0))
    grid.create_property_layer("sugar", default_value=2.0)
    layers = mc.property_layers(grid)
    assert set(layers) == {"empty", "sugar"} and layers["sugar"].data.shape == (3, 2)
    assert mc.given_position(grid[(1, 1)]) is None
    assert len(mc.space_cells(grid)) == 6
    assert mc.space_cells(object()) == {} and mc.property_layers(object()) is None


def test_scenario_defaults_are_the_fields_a_scenario_declares():
    class Room(Scenario):
        width: float = 10.0
        robots: int = 20

    class Bigger(Room):
        robots: int = 40

    assert mc.scenario_defaults(Room) == {"width": 10.0, "robots": 20}
    assert mc.scenario_defaults(Bigger) == {"width": 10.0, "robots": 40}
