"""abm.collect.ArrayCollector: integer model columns, flag agent columns, and collections
written many at a time (reserve, then commit) give the frames mesa.DataCollector gives."""

from __future__ import annotations

import mesa
import numpy as np
import pandas as pd
import pytest

from abm.collect import ArrayCollector
from abm.mesa_compat import agent_records, collection_times


class Walker(mesa.Agent):
    def __init__(self, model):
        super().__init__(model)
        self.x = 0.0
        self.moving = False

    def step(self):
        self.moving = self.model.random.random() < 0.5
        self.x += 0.25 if self.moving else 0.0


class Counting(mesa.Model):
    """Three walkers; a model value that is an integer and one that is a float."""

    def __init__(self, rng=None):
        super().__init__(rng=rng)
        Walker.create_agents(self, 3)
        self.plain = mesa.DataCollector(
            model_reporters={"n_moving": "n_moving", "mean_x": "mean_x"},
            agent_reporters={"x": "x", "moving": "moving"},
        )
        self.arrays = ArrayCollector(
            {"n_moving": "int", "mean_x": "float"},
            {"x": "float", "moving": "bool"},
            [a.unique_id for a in self.agents],
        )
        self.observe()

    @property
    def n_moving(self):
        return sum(a.moving for a in self.agents)

    @property
    def mean_x(self):
        return float(np.mean([a.x for a in self.agents]))

    def observe(self):
        self.plain.collect(self)
        rows, blocks = self.arrays.reserve(1)
        rows[0] = self.n_moving, self.mean_x
        blocks[0] = [[a.x, a.moving] for a in self.agents]
        self.arrays.commit([self.time])

    def step(self):
        self.agents.do("step")
        self.observe()


def test_reserved_and_committed_rows_give_the_plain_collectors_frames():
    m = Counting(rng=4)
    for _ in range(100):  # past the first capacity: the arrays grow between reserves
        m.step()
    pd.testing.assert_frame_equal(
        m.arrays.get_model_vars_dataframe(), m.plain.get_model_vars_dataframe(), check_exact=True
    )
    pd.testing.assert_frame_equal(
        m.arrays.get_agent_vars_dataframe(), m.plain.get_agent_vars_dataframe(), check_exact=True
    )
    assert m.arrays.model_vars == m.plain.model_vars
    assert agent_records(m.arrays) == agent_records(m.plain)
    assert collection_times(m.arrays) == collection_times(m.plain)


def test_many_collections_in_one_reserve():
    dc = ArrayCollector({"k": "int"}, {"on": "bool"}, [7], capacity=2)
    rows, blocks = dc.reserve(5)
    rows[:, 0] = np.arange(5)
    blocks[:, 0, 0] = [0, 1, 1, 0, 1]
    dc.commit([1.0, 2.0, 3.0])  # only three of the five were used
    assert dc.model_vars == {"k": [0, 1, 2]}  # built once, kept until the next commit
    assert dc.model_vars is dc.model_vars and list(agent_records(dc)) == [1.0, 2.0, 3.0]
    frame = dc.get_model_vars_dataframe()
    assert frame["k"].dtype == np.int64 and frame["k"].tolist() == [0, 1, 2]
    agents = dc.get_agent_vars_dataframe()
    assert agents["on"].dtype == bool and agents["on"].tolist() == [False, True, True]
    rows, _ = dc.reserve(1)
    rows[0, 0] = 9
    dc.commit([4.0])
    assert dc.model_vars == {"k": [0, 1, 2, 9]}
    assert list(agent_records(dc)) == [1.0, 2.0, 3.0, 4.0]
    with pytest.raises(ValueError, match="commit times"):
        dc.commit([4.0])


def test_the_model_frame_is_kept_until_the_next_collection_and_read_as_a_copy():
    m = Counting(rng=2)
    for _ in range(5):
        m.step()
    frame = m.arrays.get_model_vars_dataframe()
    assert frame["n_moving"].dtype == np.int64 and frame["mean_x"].dtype == np.float64
    frame.loc[0, "mean_x"] = -1.0  # copy-on-write: the kept frame and the arrays as they were
    again = m.arrays.get_model_vars_dataframe()
    pd.testing.assert_frame_equal(again, m.plain.get_model_vars_dataframe(), check_exact=True)
    m.step()  # a collection: the next read has its row
    assert len(m.arrays.get_model_vars_dataframe()) == len(again) + 1 == 7
    empty = ArrayCollector({"k": "int", "v": "float"}, {}, []).get_model_vars_dataframe()
    assert list(empty.columns) == ["k", "v"] and len(empty) == 0
    assert list(empty.dtypes) == [np.int64, np.float64]


def test_rows_stored_a_column_at_a_time_give_the_same_frames_and_view_the_float_columns():
    dc = ArrayCollector({"k": "int", "u": "float", "v": "float"}, {"on": "bool"}, [7],
                        capacity=1, columns_first=True)  # fmt: skip
    plain = ArrayCollector({"k": "int", "u": "float", "v": "float"}, {"on": "bool"}, [7])
    for t in range(1, 12):  # past the first capacity: the arrays double, stored as they were
        for c in (dc, plain):
            rows, blocks = c.reserve(1)
            rows[0] = t, t / 3, -t
            blocks[0, 0, 0] = t % 2
            c.commit([float(t)])
    assert dc._model.strides[0] == dc._model.itemsize  # each column contiguous
    frame = dc.get_model_vars_dataframe()
    pd.testing.assert_frame_equal(frame, plain.get_model_vars_dataframe(), check_exact=True)
    pd.testing.assert_frame_equal(
        dc.get_agent_vars_dataframe(), plain.get_agent_vars_dataframe(), check_exact=True
    )
    assert dc.model_vars == plain.model_vars
    assert np.shares_memory(frame["u"].to_numpy(), dc.model_rows())  # a view, not a copy
    frame.loc[0, "u"] = 99.0  # written to the copy the read returned, not to the rows
    assert dc.model_column("u")[0] == 1 / 3
    rows, _ = dc.reserve(1)
    rows[0] = 12, 4.0, -12
    dc.commit([12.0])
    assert dc.get_model_vars_dataframe()["v"].tolist() == [-t for t in range(1, 13)]
    assert frame["v"].tolist() == [-t for t in range(1, 12)]  # an earlier read is as it was


class Clock:
    """A stand-in model: only ``time`` is read by ``collect``."""

    time = 0.0


def test_a_reader_racing_the_collecting_thread_sees_whole_collections_only():
    """Play collects in one thread while the page draws from another: every frame a reader
    gets holds whole collections (an agent row per agent, values of its own collection,
    never an unwritten block), whatever the writer does meanwhile (grow, collect twice at
    one time, commit many at once)."""
    import threading
    import time

    n_agents = 40
    clock = Clock()

    def fill(row, block):  # every value of a collection is its time
        row[:] = clock.time
        block[:] = clock.time

    dc = ArrayCollector(
        {"t": "float", "n": "int"}, {"a": "float", "b": "float"}, range(n_agents), fill, 2
    )
    dc.collect(clock)
    stop, problems, reads = threading.Event(), [], [0]

    def write():
        t = 0.0
        while not stop.is_set() and t < 3_000:
            t += 1
            clock.time = t
            dc.collect(clock)
            if int(t) % 7 == 0:
                dc.collect(clock)  # same time: its agent rows are rewritten
            if int(t) % 5 == 0:  # a kernel's batch
                rows, blocks = dc.reserve(3)
                rows[:] = np.arange(t + 1, t + 4)[:, None]
                blocks[:] = np.arange(t + 1, t + 4)[:, None, None]
                dc.commit([t + 1, t + 2, t + 3])
                t += 3
                clock.time = t
            time.sleep(0)  # let the reader in between any two collections

    def read():
        while not stop.is_set():
            try:
                agents = dc.get_agent_vars_dataframe()
                steps = agents.index.get_level_values("Step").to_numpy()
                if len(agents) % n_agents or not (agents["a"].to_numpy() == steps).all():
                    problems.append(f"agent frame of {len(agents)} rows mixes collections")
                model = dc.get_model_vars_dataframe()
                if not (model["t"].to_numpy() == model["n"].to_numpy()).all():
                    problems.append("model frame mixes collections")
                mv = dc.model_vars
                if len(mv["t"]) != len(mv["n"]):
                    problems.append("model_vars columns of different lengths")
                records = agent_records(dc)
                if any(len(rows) != n_agents for rows in records.values()):
                    problems.append("agent records with missing agents")
            except Exception as error:  # any error is the finding
                problems.append(repr(error))
            reads[0] += 1
            if problems:
                stop.set()

    threads = [threading.Thread(target=write), threading.Thread(target=read)]
    for thread in threads:
        thread.start()
    time.sleep(1.5)
    stop.set()
    for thread in threads:
        thread.join(timeout=30)
    assert not problems, problems[:3]
    assert reads[0] > 5, "the reader never ran alongside the writer"
    n = len(dc.get_model_vars_dataframe())
    assert n > 100 and len(dc.get_agent_vars_dataframe()) == n_agents * len(agent_records(dc))


def test_one_slot_at_a_time_gives_the_plain_collectors_frames():
    m = Counting(rng=4)
    sloted = ArrayCollector(
        {"n_moving": "int", "mean_x": "float"},
        {"x": "float", "moving": "bool"},
        [a.unique_id for a in m.agents],
        capacity=1,
    )
    for _ in range(40):  # past the first capacity: slot makes room
        rows, blocks, i, j = sloted.slot()
        rows[i] = m.n_moving, m.mean_x
        blocks[j] = [[a.x, a.moving] for a in m.agents]
        sloted.commit_one(m.time)
        m.step()
    rows, blocks, i, j = sloted.slot()
    rows[i] = -1.0, -1.0  # filled, not committed: no reader sees it
    assert len(sloted.get_model_vars_dataframe()) == 40
    plain = m.plain.get_model_vars_dataframe().iloc[:40]
    pd.testing.assert_frame_equal(sloted.get_model_vars_dataframe(), plain, check_exact=True)
    agents = m.plain.get_agent_vars_dataframe()
    pd.testing.assert_frame_equal(
        sloted.get_agent_vars_dataframe(),
        agents[agents.index.get_level_values("Step") < 40],
        check_exact=True,
    )
    assert collection_times(sloted) == collection_times(m.plain)[:40]
    with pytest.raises(ValueError, match="commit times must follow the last collection at 39.0"):
        sloted.commit_one(39.0)
