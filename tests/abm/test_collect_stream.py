"""ArrayCollector.stream / ParquetSink and ``abm run --stream``: the rows of a mission go to
Parquet in chunks, read back as the in-memory frames bit for bit, and a run that stops
half-way leaves no file that reads as complete."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from abm.cli import main, write_collected
from abm.collect import ArrayCollector, ParquetSink
from models.tracking.model import TargetTrackingModel
from models.zero_sum.model import ZeroSumGameModel


def same_metrics(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(
        a[k] == b[k] or (isinstance(a[k], float) and math.isnan(a[k]) and math.isnan(b[k]))
        for k in a
    )


def test_a_streamed_mission_reads_back_as_the_in_memory_frames(tmp_path):
    kept = TargetTrackingModel(n_robots=30, rng=5)
    expected = kept.run()
    write_collected(kept, tmp_path / "memory.parquet", seed=5)
    streamed = TargetTrackingModel(n_robots=30, rng=5)
    sink = ParquetSink(tmp_path / "stream.parquet", chunk_rows=100, constants={"seed": 5})
    with streamed.datacollector.stream(sink):
        got = streamed.run()
    assert same_metrics(got, expected)  # streaming changes no result
    # many row groups of at most chunk_rows agent rows
    groups = pq.ParquetFile(sink.agents_path).metadata
    assert groups.num_row_groups > 10
    assert max(groups.row_group(g).num_rows for g in range(groups.num_row_groups)) <= 100
    for name in ("", "_agents"):
        pd.testing.assert_frame_equal(
            pd.read_parquet(tmp_path / f"stream{name}.parquet"),
            pd.read_parquet(tmp_path / f"memory{name}.parquet"),
            check_exact=True,
        )
    agents = pd.read_parquet(sink.agents_path).drop(columns="seed")
    frame = kept.datacollector.get_agent_vars_dataframe()
    assert agents.index.names == ["Step", "AgentID"] and len(agents) == 30 * len(
        frame.index.levels[0]
    )
    assert (agents.dtypes.drop("state") == frame.dtypes.drop("state")).all()
    pd.testing.assert_frame_equal(agents, frame, check_exact=True, check_dtype=False)
    model = pd.read_parquet(sink.path).drop(columns="seed")
    pd.testing.assert_frame_equal(
        model, kept.datacollector.get_model_vars_dataframe(), check_exact=True
    )
    # the model rows stay for the metrics; the agent rows say where they went
    assert len(streamed.datacollector.model_column("n_active")) == len(model)
    with pytest.raises(RuntimeError, match="streamed to .*stream_agents.parquet"):
        streamed.datacollector.get_agent_vars_dataframe()


def test_integer_columns_with_and_without_missing_values_keep_the_frames_dtype(tmp_path):
    """An "int" agent column is int64 in the frame when no value is missing, float64 (NaN)
    otherwise; a chunked file cannot know that in advance, and reads back the same."""
    for values, dtype in (([1, 2, 3, 4], np.int64), ([1, np.nan, 3, 4], np.float64)):
        frames = []
        for sink in (None, ParquetSink(tmp_path / f"{dtype.__name__}.parquet", chunk_rows=1)):
            dc = ArrayCollector({"k": "int"}, {"a": "int", "s": ("x", "y")}, [3, 8])
            rows, blocks = dc.reserve(2)
            rows[:, 0] = [0, 1]
            blocks[:, :, 0] = np.reshape(values, (2, 2))
            blocks[:, :, 1] = [[0, 1], [1, 1]]
            if sink is None:
                dc.commit([0.0, 1.0])
                frames.append(dc.get_agent_vars_dataframe())
                continue
            with dc.stream(sink):
                dc.commit([0.0, 1.0])
            frames.append(pd.read_parquet(sink.agents_path))
        memory, streamed = frames
        assert streamed["a"].dtype == memory["a"].dtype == dtype
        pd.testing.assert_frame_equal(streamed, memory, check_exact=True, check_dtype=False)


class Clock:
    """A stand-in model: only ``time`` is read by ``collect``."""

    time = 0.0


def test_a_collection_at_the_same_time_replaces_the_agent_rows_before_they_are_written(tmp_path):
    def fill(row, block):
        row[0] = clock.time
        block[:, 0] = clock.time * 10 + np.arange(2)

    clock = Clock()
    times = [0.0, 0.0, 1.0, 2.0, 2.0, 2.0, 3.0, 3.0]
    plain = ArrayCollector(["t"], {"v": "float"}, [1, 2], fill)
    for clock.time in times:
        plain.collect(clock)
    streamed = ArrayCollector(["t"], {"v": "float"}, [1, 2], fill, capacity=1)
    sink = ParquetSink(tmp_path / "same.parquet", chunk_rows=1)
    with streamed.stream(sink):
        for clock.time in times:
            streamed.collect(clock)
    pd.testing.assert_frame_equal(
        pd.read_parquet(sink.agents_path), plain.get_agent_vars_dataframe(), check_exact=True
    )
    pd.testing.assert_frame_equal(
        pd.read_parquet(sink.path), plain.get_model_vars_dataframe(), check_exact=True
    )


def test_zero_sum_streams_its_integer_model_columns(tmp_path):
    kept = ZeroSumGameModel(n_iterations=300, rng=2)
    kept.run()
    streamed = ZeroSumGameModel(n_iterations=300, rng=2)
    sink = ParquetSink(tmp_path / "zs.parquet", chunk_rows=7)
    with streamed.datacollector.stream(sink):
        streamed.run()
    pd.testing.assert_frame_equal(
        pd.read_parquet(sink.path), kept.datacollector.get_model_vars_dataframe(), check_exact=True
    )


def test_a_stream_that_stops_half_way_leaves_no_file_that_reads_as_complete(tmp_path):
    out = tmp_path / "m.parquet"
    out.write_text("the previous run's file")
    sink = ParquetSink(out, chunk_rows=50)
    model = TargetTrackingModel(n_robots=20, rng=1)
    with pytest.raises(KeyboardInterrupt), model.datacollector.stream(sink):
        model.run(max_steps=40)
        # as a kill finds it: chunks written to hidden temporary files, without a footer
        hidden = sorted(tmp_path.glob(".m*.tmp"))
        assert len(hidden) == 2 and not sink.agents_path.exists()
        assert out.read_text() == "the previous run's file"
        for tmp in hidden:
            assert tmp.stat().st_size > 0
            with pytest.raises(pa.ArrowInvalid):
                pq.ParquetFile(tmp)
        raise KeyboardInterrupt
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.parquet"]
    assert out.read_text() == "the previous run's file"


def test_a_sink_is_checked_and_takes_one_stream(tmp_path):
    with pytest.raises(ValueError, match="chunk_rows must be"):
        ParquetSink(tmp_path / "a.parquet", chunk_rows=0)
    with pytest.raises(ValueError, match="must end in .parquet"):
        ParquetSink(tmp_path / "a.csv")
    model = TargetTrackingModel(n_robots=3, rng=1)
    with model.datacollector.stream(ParquetSink(tmp_path / "a.parquet")):
        model.run()
    with (
        pytest.raises(RuntimeError, match="streams"),
        model.datacollector.stream(ParquetSink(tmp_path / "b.parquet")),
    ):
        pass


def test_abm_run_stream_writes_the_files_the_in_memory_run_writes(tmp_path, capsys):
    common = ["run", "tracking", "-p", "n_robots=40", "--seed", "8"]
    assert main([*common, "--out", str(tmp_path / "a.parquet")]) == 0
    assert main([*common, "--out", str(tmp_path / "b.parquet"), "--stream",
                 "--chunk-rows", "500"]) == 0  # fmt: skip
    out = capsys.readouterr().out
    assert f"wrote {tmp_path / 'b_agents.parquet'}" in out
    for name in ("", "_agents"):
        pd.testing.assert_frame_equal(
            pd.read_parquet(tmp_path / f"b{name}.parquet"),
            pd.read_parquet(tmp_path / f"a{name}.parquet"),
            check_exact=True,
        )
    assert main([*common, "--out", str(tmp_path / "b.parquet"), "--stream"]) == 2  # exists
    assert "exists; give --overwrite" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["run", "zero-sum", "--stream"], "--stream needs --out ending in .parquet"),
        (["run", "zero-sum", "--stream", "--out", "x.csv"], "--stream needs --out ending in"),
        (
            ["run", "foraging", "--stream", "--out", "f.parquet"],
            "--stream needs a model whose datacollector is an abm.collect.ArrayCollector",
        ),
    ],
)
def test_abm_run_stream_usage_errors(tmp_path, monkeypatch, capsys, args, message):
    monkeypatch.chdir(tmp_path)
    assert main(args) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []


def test_a_full_disk_while_streaming_is_one_line_exit_1_and_no_file(tmp_path, monkeypatch, capsys):
    import errno

    def full(self, table, row_group_size=None):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(pq.ParquetWriter, "write_table", full)
    out = tmp_path / "m.parquet"
    args = ["run", "tracking", "-p", "n_robots=5", "--seed", "1", "--out", str(out), "--stream"]
    assert main(args) == 1
    err = capsys.readouterr().err
    assert err == f"abm: error: cannot write {str(out)!r}: No space left on device\n"
    assert list(tmp_path.iterdir()) == []
