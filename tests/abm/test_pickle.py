"""Every shipped model pickles and deep-copies, fresh, mid-run and after a run, and the copy
goes on to the original's numbers: the same metrics, the same collected frames, to the bit
(what the guide promises: a checkpoint, a model sent to a worker, a page's copy)."""

from __future__ import annotations

import copy
import pickle

import mesa
import numpy as np
import pandas as pd
import pytest

from abm.pickling import picklable_grid
from abm.reporters import AgentAttribute, trait_reporters
from abm.scenarios import resolve_model

#: Each scenario with a short run of it (a few dozen steps).
MODELS = {
    "zero-sum": {"n_iterations": 40},
    "leaving-room": {"n_games": 4},
    "tracking": {"n_robots": 8, "max_seconds": 40},
    "foraging": {"width": 8, "height": 8, "n_robots": 10, "n_steps": 12},
    "models.foraging.fast:FastForagingModel": {"width": 8, "height": 8, "n_robots": 10,
                                               "n_steps": 12},
}  # fmt: skip
COPIES = {
    "pickle": lambda model: pickle.loads(pickle.dumps(model)),
    "deepcopy": copy.deepcopy,
}


def _steps(model: mesa.Model, n: int) -> None:
    for _ in range(n):
        if model.running:
            model.step()


def _frames(model: mesa.Model) -> tuple[pd.DataFrame, pd.DataFrame]:
    dc = model.datacollector
    return dc.get_model_vars_dataframe(), dc.get_agent_vars_dataframe()


def assert_same_run(model: mesa.Model, other: mesa.Model) -> None:
    """Equal metrics (NaN equal to NaN) and equal collected frames, bit for bit."""
    np.testing.assert_equal(other.metrics(), model.metrics())
    for ours, theirs in zip(_frames(model), _frames(other), strict=True):
        pd.testing.assert_frame_equal(theirs, ours, check_exact=True)


@pytest.mark.parametrize("how", COPIES)
@pytest.mark.parametrize("name", MODELS)
def test_a_copy_fresh_or_mid_run_continues_to_the_originals_numbers(name, how):
    cls, kw, make_copy = resolve_model(name), MODELS[name], COPIES[how]
    for stage in ("fresh", "steps", "part run"):
        model = cls(**kw, rng=5)
        if stage == "steps":
            _steps(model, 3)
        elif stage == "part run":
            model.run(max_steps=6)
        clone = make_copy(model)
        twice = make_copy(clone)  # a copy copies again (a loaded checkpoint, saved again)
        # the original and its copies go on side by side, a step each in turn: they share
        # nothing (no array, cell or generator of one moves the others)
        for _ in range(4):
            for m in (model, clone, twice):
                _steps(m, 1)
        for m in (model, clone, twice):
            m.run()
        assert_same_run(model, clone)
        assert_same_run(model, twice)
        assert_same_run(model, _reference(cls, kw))


def _reference(cls: type, kw: dict) -> mesa.Model:
    """The same run made without any copy: the copies changed nothing of the original."""
    model = cls(**kw, rng=5)
    model.run()
    return model


@pytest.mark.parametrize("name", MODELS)
def test_a_finished_model_copies_with_its_data(name):
    cls, kw = resolve_model(name), MODELS[name]
    model = cls(**kw, rng=2)
    model.run()
    for make_copy in COPIES.values():
        clone = make_copy(model)
        assert not clone.running
        assert_same_run(model, clone)


def test_the_fast_foraging_model_copies_with_the_grid_a_page_built():
    """FastForagingModel builds Mesa's grid on first use (a page's drawing) and then moves
    its robots on the layers' data: a copy's kernel works on the copy's layers."""
    cls = resolve_model("models.foraging.fast:FastForagingModel")
    kw = MODELS["models.foraging.fast:FastForagingModel"]
    reference = _reference(cls, kw)
    for make_copy in COPIES.values():
        model = cls(**kw, rng=5)
        _steps(model, 3)
        food = model.grid.food.data.copy()  # built now, its layers viewed by the kernel
        clone = make_copy(model)
        clone.run()
        np.testing.assert_array_equal(model.grid.food.data, food)  # the original untouched
        assert_same_run(reference, clone)
        np.testing.assert_array_equal(clone.grid.food.data, reference.grid.food.data)
        assert [c.food for c in clone.cells] == [c.food for c in reference.cells]


def test_a_loaded_grid_gives_every_cell_its_layers():
    """Mesa 3.5.1 loads each cell of a grid with property layers as a class of its own and
    gives the layers to the first one only; picklable_grid makes them load as one class."""
    grid = mesa.discrete_space.OrthogonalMooreGrid((4, 3), random=mesa.Model(rng=1).random)
    grid.create_property_layer("food", 1.0)
    picklable_grid(grid)
    grid.food.data[2, 1] = 5.0
    for make_copy in COPIES.values():
        loaded = make_copy(make_copy(grid))
        assert len({type(cell) for cell in loaded.all_cells}) == 1
        assert [cell.food for cell in loaded.all_cells] == [cell.food for cell in grid.all_cells]
        loaded[(0, 0)].food = 7.0  # the copy's cells write the copy's layer
        assert loaded.food.data[0, 0] == 7.0 and grid.food.data[0, 0] == 1.0
        assert [c.coordinate for c in loaded[(1, 1)].neighborhood] == [
            c.coordinate for c in grid[(1, 1)].neighborhood
        ]


def test_picklable_grid_refuses_what_is_not_a_grid():
    with pytest.raises(ValueError, match="grid must be a mesa.discrete_space Grid; got dict"):
        picklable_grid({})


def test_the_standard_reporters_and_string_agent_reporters_pickle():
    reporters = trait_reporters(
        ["bold", "shy"], model_reporters={"n": "n"}, agent_reporters={"energy": "energy"}
    )
    assert isinstance(reporters["agent_reporters"]["energy"], AgentAttribute)
    loaded = pickle.loads(pickle.dumps(reporters))
    assert list(loaded["model_reporters"]) == ["mean_bold", "std_bold", "mean_shy", "std_shy", "n"]
    assert list(loaded["agent_reporters"]) == ["bold", "shy", "energy"]


def test_a_string_agent_reporter_names_a_missing_attribute():
    agent = mesa.Agent(mesa.Model(rng=1))
    with pytest.raises(AttributeError, match="has no attribute 'energy' \\(reporter: 'power'\\)"):
        AgentAttribute("energy", "power")(agent)
