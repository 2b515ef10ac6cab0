"""The tracking model's step path: ``model.step()`` (pages, mesa.batch_run) runs each step and
that time's events in one compiled call (kernel.counted_step) and gives run()'s mission, and
Mesa's own loop's, to the last bit; whatever else acts between steps still takes its turn."""

from __future__ import annotations

import copy
import functools
import pickle

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from test_tracking import _assert_same_run, _stepped

from abm.collect import ParquetSink
from abm.mesa_compat import mesa_step
from models.tracking import TargetTrackingModel
from models.tracking import kernel as K


def _by_step(model: TargetTrackingModel) -> TargetTrackingModel:
    while model.running and model.steps < model.default_max_steps:
        model.step()
    return model


@pytest.mark.parametrize(
    "kw",
    [
        {"n_robots": 20, "shot_model": "eq47"},  # the benchmark's mission
        {"n_robots": 20, "shot_model": "eq47", "collect_every": 3, "n_courageous": 2},
        {"n_robots": 9, "reading": "literal", "max_seconds": 60},  # retraced tracks, the cap
    ],
)
def test_a_mission_by_step_is_the_mission_by_run_and_by_mesas_loop(kw):
    for seed in (0, 3):
        stepped = _by_step(TargetTrackingModel(**kw, rng=seed))
        assert stepped._direct_from is None  # Mesa's clock back at the end
        _assert_same_run(stepped, _run(kw, seed))
        _assert_same_run(stepped, _stepped(**kw, rng=seed))


def _run(kw: dict, seed: int) -> TargetTrackingModel:
    model = TargetTrackingModel(**kw, rng=seed)
    model.run()
    return model


def test_a_users_event_that_changes_the_swarm_takes_its_turn_and_the_direct_steps_come_back():
    kw = {"n_robots": 10, "shot_model": "eq47"}

    class Scare:  # Mesa holds event callbacks weakly: a live object's bound method
        def __init__(self, model: TargetTrackingModel) -> None:
            self.model = model

        def __call__(self) -> None:
            robot = self.model.robots[4]
            robot.swarm.table[robot.index, 0:3] = (0.1, 0.8, 0.1)  # courage, fear, cooperation

    models, direct = [], []
    for mesas_loop in (False, True):
        model = TargetTrackingModel(**kw, rng=2)
        scare = Scare(model)
        for _ in range(6):
            mesa_step(model) if mesas_loop else model.step()
        model.schedule_event(scare.__call__, at=9)
        while model.running:
            if mesas_loop:
                mesa_step(model)
            else:
                model.step()
                direct.append(model._direct_from is not None)
        models.append((model, scare))
    (a, _), (b, _) = models
    _assert_same_run(a, b)
    unscared = _run(kw, 2)
    assert not np.array_equal(a.swarm.table, unscared.swarm.table)  # the event changed the run
    # Mesa's loop while the user's event was pending (steps 7-9), the direct steps after it
    assert direct[:3] == [False] * 3 and all(direct[3:-1])


def test_a_mission_ended_or_a_generator_replaced_between_steps_is_mesas_loops():
    kw = {"n_robots": 8, "shot_model": "eq47", "rng": 5}
    a, b = TargetTrackingModel(**kw), TargetTrackingModel(**kw)
    for model, step in ((a, a.step), (b, functools.partial(mesa_step, b))):
        for _ in range(12):
            step()
        model.rng = np.random.default_rng(77)  # later draws come from the new Generator
        for _ in range(10):
            step()
    assert a._direct_from is not None
    _assert_same_run(a, b)
    for model, step in ((a, a.step), (b, functools.partial(mesa_step, b))):
        model.end_mission()  # from outside, between two steps
        step()
    _assert_same_run(a, b)
    assert not a.running and a._direct_from is None


def test_a_stepped_mission_streams_the_frames_it_keeps(tmp_path):
    kept = _by_step(TargetTrackingModel(n_robots=20, shot_model="eq47", rng=6))
    streamed = TargetTrackingModel(n_robots=20, shot_model="eq47", rng=6)
    sink = ParquetSink(tmp_path / "stepped.parquet", chunk_rows=100)
    with streamed.datacollector.stream(sink):
        _by_step(streamed)
    assert pq.ParquetFile(sink.agents_path).metadata.num_row_groups > 10
    dc = kept.datacollector
    pd.testing.assert_frame_equal(
        pd.read_parquet(sink.agents_path), dc.get_agent_vars_dataframe(), check_exact=True
    )
    pd.testing.assert_frame_equal(
        pd.read_parquet(sink.path), dc.get_model_vars_dataframe(), check_exact=True
    )
    got, expected = streamed.mission_metrics(), kept.mission_metrics()
    assert got.keys() == expected.keys()
    assert all(got[k] == expected[k] or (np.isnan(got[k]) and np.isnan(expected[k])) for k in got)


def test_a_copy_finds_the_draws_of_its_own_generator():
    model = TargetTrackingModel(n_robots=8, shot_model="eq47", rng=1)
    for _ in range(4):
        model.step()
    assert model._draws_from is model.rng
    clone = copy.copy(model)  # as pickle and deepcopy do: the model's __getstate__
    assert clone._draws_from is None  # the addresses are looked up again from clone.rng


def test_the_step_table_gives_the_arrays_addresses_or_none_when_one_is_not_as_read():
    model = TargetTrackingModel(n_robots=6, shot_model="eq47", rng=2)
    model.step()
    arrays = model._step_arrays
    table = K.step_table(arrays)
    assert table.tolist() == [6, arrays[6].shape[1], *(a.ctypes.data for a in arrays)]
    assert model._step_table.tolist() == table.tolist()
    for i, bad in (
        (3, np.asfortranarray(arrays[3])),  # not C-contiguous
        (4, arrays[4].astype(np.int32)),  # another dtype
        (11, arrays[11][:-1]),  # another shape
        (0, arrays[0].view()),  # read-only below
    ):
        if i == 0:
            bad.flags.writeable = False
        assert K.step_table((*arrays[:i], bad, *arrays[i + 1 :])) is None
    assert K.step_table(arrays[:-1]) is None


def test_steps_without_a_step_table_call_counted_step_with_the_arrays(monkeypatch):
    kw = {"n_robots": 9, "reading": "literal", "max_seconds": 60}  # retraced tracks grow
    monkeypatch.setattr(K, "step_table", lambda arrays: None)
    stepped = _by_step(TargetTrackingModel(**kw, rng=1))
    assert stepped._step_table is None
    _assert_same_run(stepped, _run(kw, 1))


def test_a_deep_copy_mid_mission_steps_its_own_arrays():
    """A copy (deepcopy, pickle) has arrays of its own: the swarm's views and the robots'
    trait rows are views of them again, its steps find their addresses, and neither the
    copy's steps nor the original's reach the other's swarm."""
    kw = {"n_robots": 10, "shot_model": "eq47"}
    model = TargetTrackingModel(**kw, rng=4)
    for _ in range(12):
        model.step()
    before = model.swarm.table.copy()
    for clone in (copy.deepcopy(model), pickle.loads(pickle.dumps(model))):
        assert np.shares_memory(clone.robots[2].traits, clone.swarm.table)  # views again
        assert np.shares_memory(clone.swarm.traits, clone.swarm.table)
        _by_step(clone)
        np.testing.assert_array_equal(model.swarm.table, before)  # the original untouched
        assert clone._step_arrays[3] is clone.swarm.table
        assert clone._step_table[5] == clone.swarm.table.ctypes.data
        _assert_same_run(clone, _run(kw, 4))
    _assert_same_run(_by_step(model), _run(kw, 4))
