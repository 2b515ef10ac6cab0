"""Sweeps: the design and its seeds, failed runs, resume after a kill, and the same rows
from every engine (serial, a process pool, a real dask LocalCluster)."""

from __future__ import annotations

import logging
import os
import signal
import subprocess
import sys
import textwrap
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from sweep_models import ToyModel, sleepy_pid

from abm.cli import main
from abm.sweep import (
    IncompleteSweep,
    Sweep,
    folder_lock,
    open_executor,
    read_agents,
    read_results,
    read_steps,
    rerun,
    reuse_pool,
    run_seed,
    run_sweep,
)

HERE = Path(__file__).parent
MODEL_REF = "sweep_models:ToyModel"


@pytest.fixture(scope="module")
def dask_address():
    """One small real LocalCluster (2 single-threaded worker processes) for the module."""
    distributed = pytest.importorskip("distributed")
    with warnings.catch_warnings():  # the scheduler's HTTP port moves if 8787 is taken
        warnings.filterwarnings("ignore", message="Port .* is already in use")
        cluster = distributed.LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=logging.ERROR,
        )
    with cluster:
        yield cluster.scheduler_address


def toy_sweep(**overrides) -> Sweep:
    spec = dict(
        model=ToyModel, params={"x": [0, 1, 2, 3], "n_agents": [2, 3]}, replications=3, seed=11
    )
    return Sweep(**{**spec, **overrides})


def without_wall_time(df: pd.DataFrame) -> pd.DataFrame:
    return df.drop(columns="wall_time")


def slow_child_env() -> dict[str, str]:
    """A child Python that imports sweep_models and whose toy runs are slow."""
    path = os.pathsep.join(filter(None, [str(HERE), os.environ.get("PYTHONPATH")]))
    return {**os.environ, "PYTHONPATH": path, "TOY_SLEEP": "0.05"}


# ------------------------------------------------------------------------- the design


def test_design_is_full_factorial_with_replications_outermost():
    sweep = toy_sweep()
    runs = list(sweep.runs())
    assert sweep.n_points == 8 and len(runs) == sweep.n_runs == 24
    assert [r.run_id for r in runs] == list(range(24))
    # parameters in name order, the last varying fastest, whatever order they came in
    assert [r.params for r in runs[:3]] == [
        {"n_agents": 2, "x": 0},
        {"n_agents": 2, "x": 1},
        {"n_agents": 2, "x": 2},
    ]
    assert runs[8].params == runs[0].params and runs[8].replication == 1
    points = {tuple(r.params.values()) for r in runs}
    assert len(points) == 8


def test_seeds_are_spawned_from_the_root_by_run_position():
    sweep = toy_sweep()
    children = np.random.SeedSequence(11).spawn(sweep.n_runs)
    expected = [int(c.generate_state(1, np.uint64)[0] >> np.uint64(1)) for c in children]
    assert [r.seed for r in sweep.runs()] == expected
    assert len(set(expected)) == len(expected)
    assert sweep.run(17).seed == run_seed(11, 17)
    # more replications extend the design without moving any run or seed
    bigger = toy_sweep(replications=5)
    assert [bigger.run(i) for i in range(24)] == list(sweep.runs())


def test_common_random_numbers_give_every_point_of_a_replication_one_seed(tmp_path):
    sweep = toy_sweep(seed_per="replication")
    seeds = {r.run_id: r.seed for r in sweep.runs()}
    assert [seeds[r * 8 + p] for r in range(3) for p in range(8)] == [
        run_seed(11, r) for r in range(3) for _ in range(8)
    ]
    assert sweep.digest != toy_sweep().digest and sweep.identity()["seed_per"] == "replication"
    assert "seed_per" not in toy_sweep().identity()  # a seed per run: the digest as before
    with pytest.raises(ValueError, match="seed_per must be one of 'run', 'replication'"):
        toy_sweep(seed_per="point")
    run_sweep(sweep, tmp_path, engine="serial", progress=False)
    df = read_results(tmp_path)  # rows checked against the design, seeds included
    assert (df.groupby("replication").seed.nunique() == 1).all()
    assert df.seed.tolist() == [seeds[i] for i in range(24)]
    again = Sweep.from_folder(tmp_path, model=ToyModel)
    assert again.seed_per == "replication" and again.digest == sweep.digest
    row, _ = rerun(tmp_path, 13, model=ToyModel)
    assert row["seed"] == run_seed(11, 1) and row["total"] == df.total[13]
    # a resume never mixes the modes
    with pytest.raises(ValueError, match="holds a different sweep.*seed_per"):
        run_sweep(toy_sweep(), tmp_path, engine="serial", progress=False)


def test_fixed_values_lists_and_ranges():
    sweep = Sweep(ToyModel, {"x": range(3), "n_agents": 2, "fail_on": [None]})
    assert sweep.params == {"fail_on": [None], "n_agents": [2], "x": [0, 1, 2]}
    with pytest.raises(ValueError, match="no parameter 'bogus'"):
        Sweep(ToyModel, {"bogus": [1]})
    with pytest.raises(ValueError, match="replications"):
        Sweep(ToyModel, {}, replications=0)
    with pytest.raises(ValueError, match="rng is set for each run"):
        Sweep(ToyModel, {"rng": [1, 2]})


# ------------------------------------------------------------------------- rows


def test_each_run_is_one_tidy_row_and_reruns_alone(tmp_path):
    sweep = toy_sweep(collect_steps=True, collect_agents=True, max_steps=4)
    summary = run_sweep(sweep, tmp_path, engine="serial", chunk_size=5, progress=False)
    assert summary.ok and summary.ran == 24
    df = read_results(tmp_path)
    assert list(df.columns[:5]) == ["run_id", "replication", "seed", "n_agents", "x"]
    assert {"status", "error", "wall_time", "model_steps", "total", "uniform"} <= set(df)
    assert "metric_n_agents" in df  # the metric named like a parameter is renamed
    assert (df["status"] == "ok").all() and (df["model_steps"] == 4).all()
    assert df["run_id"].tolist() == list(range(24))
    assert df["uniform"].nunique() == 24  # every run has its own seed
    steps = read_steps(tmp_path)
    assert len(steps) == 24 * 5 and set(steps) >= {"run_id", "collection", "time", "total"}
    assert steps.groupby("run_id")["time"].apply(list).iloc[0] == [0.0, 1.0, 2.0, 3.0, 4.0]
    assert len(read_agents(tmp_path)) == (2 + 3) * 4 * 5 * 3

    for run_id in (0, 13, 23):
        row, model = rerun(tmp_path, run_id, model=ToyModel)
        stored = df.iloc[run_id].to_dict()
        assert set(row) == set(stored)
        assert {k: v for k, v in row.items() if k != "wall_time"} == {
            k: stored[k] for k in row if k != "wall_time"
        }
        run = sweep.run(run_id)  # and by hand, Model(**params, rng=seed) alone
        by_hand = ToyModel(**run.params, rng=run.seed).run(max_steps=4)
        assert by_hand["total"] == stored["total"] == model.metrics()["total"]


def test_a_run_that_raises_is_recorded_and_the_rest_completes(tmp_path):
    sweep = toy_sweep(params={"x": [0, 1, 2, 3], "fail_on": 2})
    summary = run_sweep(sweep, tmp_path, engine="serial", chunk_size=4, progress=False)
    assert (summary.ran, summary.failed, summary.missing) == (12, 3, 0)
    assert not summary.ok and summary.first_error.startswith("run 2: RuntimeError: toy failure")
    df = read_results(tmp_path)
    bad = df[df["x"] == 2]
    assert (bad["status"] == "error").all() and bad["total"].isna().all()
    assert bad["error"].str.contains("toy failure at x=2").all()
    assert bad["model_steps"].tolist() == [2, 2, 2]
    good = df[df["x"] != 2]
    assert (good["status"] == "ok").all() and good["total"].notna().all()
    # resuming does not re-run the failed runs: they are results too
    again = run_sweep(sweep, tmp_path, engine="serial", progress=False)
    assert (again.ran, again.already_done) == (0, 12)


def test_a_bad_value_is_refused_before_any_run(tmp_path):
    with pytest.raises(ValueError, match="n_steps=0: n_steps must be an integer"):
        run_sweep(Sweep(ToyModel, {"n_steps": [3, 0]}), tmp_path / "out", engine="serial")
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------------------------- engines


def test_same_root_seed_gives_identical_parquet_on_every_engine(tmp_path, dask_address):
    sweep = toy_sweep(collect_steps=True)
    folders = {}
    for engine, options in [
        ("serial", {}),
        ("processes", {"workers": 2}),
        ("dask", {"address": dask_address}),
    ]:
        folders[engine] = tmp_path / engine
        summary = run_sweep(
            sweep, folders[engine], engine=engine, chunk_size=5, progress=False, **options
        )
        assert summary.ok and summary.ran == 24

    def chunks(folder: Path, sub: str) -> dict[str, Path]:
        # chunk-A-B-<sha256>.parquet: the hash covers wall times, which differ
        return {p.name[:23]: p for p in sorted((folder / sub).glob("chunk-*.parquet"))}

    files = {e: list(chunks(f, "runs")) for e, f in folders.items()}
    assert files["serial"] == files["processes"] == files["dask"]
    assert len(files["serial"]) == 5  # 24 runs in chunks of 5
    for name in files["serial"]:
        tables = [
            pq.read_table(chunks(f, "runs")[name]).drop(["wall_time"]) for f in folders.values()
        ]
        assert tables[0].equals(tables[1]) and tables[0].equals(tables[2])
        steps = [pq.read_table(chunks(f, "steps")[name]) for f in folders.values()]
        assert steps[0].equals(steps[1]) and steps[0].equals(steps[2])


def test_dask_local_cluster_started_by_the_engine(tmp_path):
    pytest.importorskip("distributed")
    sweep = toy_sweep(replications=1)
    run_sweep(sweep, tmp_path / "a", engine="serial", progress=False)
    summary = run_sweep(sweep, tmp_path / "b", engine="dask", workers=2, progress=False)
    assert summary.ok and summary.ran == 8
    pd.testing.assert_frame_equal(
        without_wall_time(read_results(tmp_path / "a")),
        without_wall_time(read_results(tmp_path / "b")),
    )


# ------------------------------------------------------------------------- resume


def _wait_for_chunks(folder: Path, n: int, proc: subprocess.Popen, timeout: float = 60) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if len(list((folder / "runs").glob("chunk-*.parquet"))) >= n:
            return
        if proc.poll() is not None:
            raise AssertionError(f"the sweep ended before {n} chunks: {proc.communicate()}")
        time.sleep(0.02)
    raise AssertionError(f"fewer than {n} chunks after {timeout} s")


SLOW = {"x": list(range(12)), "n_steps": 2}


def test_resume_after_sigkill_equals_an_uninterrupted_sweep(tmp_path, dask_address):
    out = tmp_path / "killed"
    script = textwrap.dedent(f"""
        from sweep_models import ToyModel, sleepy_pid
        from abm.sweep import Sweep, run_sweep
        if __name__ == "__main__":
            sweep = Sweep(ToyModel, {SLOW!r}, replications=4, seed=7)
            run_sweep(sweep, {str(out)!r}, engine="serial", chunk_size=4, progress=False)
    """)
    proc = subprocess.Popen(
        [sys.executable, "-c", script],
        env=slow_child_env(),
        start_new_session=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    try:
        _wait_for_chunks(out, 3, proc)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
    stored = len(read_results(out))
    assert 12 <= stored < 48

    sweep = Sweep(ToyModel, SLOW, replications=4, seed=7)
    summary = run_sweep(sweep, out, engine="dask", address=dask_address, progress=False)
    assert summary.already_done == stored and summary.ran == 48 - stored and summary.ok
    reference = tmp_path / "reference"
    run_sweep(sweep, reference, engine="dask", address=dask_address, progress=False)
    pd.testing.assert_frame_equal(
        without_wall_time(read_results(out)), without_wall_time(read_results(reference))
    )


def test_cli_sweep_interrupted_with_sigint_resumes(tmp_path, dask_address):
    out = tmp_path / "cli"
    args = [MODEL_REF, "-p", "x=0:11", "-p", "n_steps=2", "-r", "4"]
    args += ["--out", str(out), "--seed", "5", "--chunk-size", "4", "--no-progress"]
    proc = subprocess.Popen(
        [sys.executable, "-m", "abm.cli", "sweep", *args, "--engine", "processes"],
        env=slow_child_env(),
        start_new_session=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        _wait_for_chunks(out, 2, proc)
    finally:
        os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C reaches the whole process group
        _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    stored = len(read_results(out))
    assert 8 <= stored < 48

    dask = ["--engine", "dask", "--address", dask_address]
    assert main(["sweep", *args, *dask]) == 0
    assert (
        main(["sweep", *[a if a != str(out) else str(tmp_path / "ref") for a in args], *dask]) == 0
    )
    pd.testing.assert_frame_equal(
        without_wall_time(read_results(out)), without_wall_time(read_results(tmp_path / "ref"))
    )


def test_a_dead_worker_loses_only_its_chunks_and_the_sweep_resumes(tmp_path):
    flag = tmp_path / "crash-once"
    flag.touch()
    sweep = Sweep(ToyModel, {"x": [0, 1, 2, 3], "crash_flag": str(flag)}, replications=4)
    out = tmp_path / "out"
    with pytest.raises(IncompleteSweep, match="re-run the same sweep to resume") as lost:
        run_sweep(sweep, out, engine="processes", workers=2, chunk_size=2, progress=False)
    first = lost.value.summary
    assert first.missing > 0 and not first.complete
    assert first.ran + first.missing == 16 and len(read_results(out)) == first.ran
    again = run_sweep(sweep, out, engine="serial", progress=False)
    assert again.ok and again.already_done == first.ran
    reference = tmp_path / "reference"
    run_sweep(sweep, reference, engine="serial", progress=False)
    pd.testing.assert_frame_equal(
        without_wall_time(read_results(out)), without_wall_time(read_results(reference))
    )


def test_a_folder_holds_one_sweep(tmp_path):
    run_sweep(toy_sweep(), tmp_path, engine="serial", progress=False)
    with pytest.raises(ValueError, match="holds a different sweep"):
        run_sweep(toy_sweep(seed=12), tmp_path, engine="serial", progress=False)
    with pytest.raises(ValueError, match="extended, not shrunk"):
        run_sweep(toy_sweep(replications=2), tmp_path, engine="serial", progress=False)
    more = run_sweep(toy_sweep(replications=4), tmp_path, engine="serial", progress=False)
    assert (more.already_done, more.ran) == (24, 8)
    assert Sweep.from_folder(tmp_path, model=ToyModel).replications == 4


def test_two_sweeps_cannot_write_one_folder_at_once(tmp_path):
    with folder_lock(tmp_path), pytest.raises(ValueError, match="another sweep is writing"):
        run_sweep(toy_sweep(), tmp_path, engine="serial", progress=False)
    assert run_sweep(toy_sweep(), tmp_path, engine="serial", progress=False).ok


# ------------------------------------------------------------------------- command line


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["no-such-scenario"], "scenario must be one of"),
        ([MODEL_REF, "-p", "bogus=1"], "has no parameter 'bogus'"),
        ([MODEL_REF, "-p", "n_steps=0"], "n_steps=0: n_steps must be"),
        ([MODEL_REF, "-p", "x"], "--param must look like name=value"),
        ([MODEL_REF, "-p", "x=3:1:1"], "is empty"),
        ([MODEL_REF, "-p", "x=1", "-p", "x=2"], "given twice"),
        ([MODEL_REF, "--engine", "gpu"], "engine must be one of"),
        ([MODEL_REF, "--address", "tcp://127.0.0.1:1"], "only used with engine 'dask'"),
        ([MODEL_REF, "-r", "0"], "--replications/-r: must be in [1, 1000000]"),
        ([MODEL_REF, "--chunk-size", "0"], "chunk_size must be"),
        (["no_such_module:Model"], "cannot import the model"),
    ],
)
def test_cli_bad_input_is_one_line_and_exit_2(tmp_path, capsys, args, message):
    argv = ["sweep", *args, "--out", str(tmp_path / "o")]
    code = main(argv if "--engine" in args else [*argv, "--engine", "serial"])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err and err.count("\n") == 1


def test_cli_exits_non_zero_with_a_summary_when_runs_fail(tmp_path, capsys):
    args = ["sweep", MODEL_REF, "-p", "x=0:3", "-p", "fail_on=2", "-r", "2"]
    code = main([*args, "--out", str(tmp_path), "--engine", "serial", "--no-progress"])
    out = capsys.readouterr().out
    assert code == 1
    assert "2 failed (first: run 2: RuntimeError: toy failure at x=2" in out


def test_the_documented_sweep_script_runs_as_pasted(tmp_path):
    root = Path(__file__).parents[2]
    script = root / "examples" / "sweep.py"
    guide = (root / "docs" / "guide" / "sweep.md").read_text()
    assert f"```python\n{script.read_text()}```" in guide  # the sweep guide shows this file
    proc = subprocess.run(
        [sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert len(read_results(tmp_path / "results" / "zs")) == 30
    assert len(read_results(tmp_path / "results" / "zs-points")) == 10
    assert "beliefs-first" not in proc.stdout and "1.0" in proc.stdout


def worker_pids(pool) -> set[int]:
    """The pids of a 2-worker pool's processes (four naps submitted at once reach both)."""
    return {f.result() for f in [pool.submit(sleepy_pid, 0.2) for _ in range(4)]}


def test_sweeps_in_a_reuse_pool_block_share_one_pool_and_a_broken_one_is_replaced(tmp_path):
    reference = tmp_path / "reference"
    run_sweep(toy_sweep(), reference, engine="serial", progress=False)
    flag = tmp_path / "crash-once"
    with reuse_pool():
        run_sweep(toy_sweep(), tmp_path / "a", engine="processes", workers=2, progress=False)
        with open_executor("processes", workers=2) as (first, _):
            pids = worker_pids(first)
        run_sweep(toy_sweep(seed=12), tmp_path / "b", engine="processes", workers=2, progress=False)
        with open_executor("processes", workers=2) as (same, _):
            # the same pool, its processes still alive (the executor starts its second
            # worker when the work needs it, so the naps may meet it only now)
            alive = set(same._processes)
            assert same is first and pids <= alive and worker_pids(same) <= alive
        with open_executor("processes", workers=1) as (other, _):  # another size: its own
            assert other is not first
        flag.touch()  # a worker dies: the shared pool is broken, the next sweep gets a new one
        crash = Sweep(ToyModel, {"x": [0, 1, 2, 3], "crash_flag": str(flag)}, replications=2)
        with pytest.raises(IncompleteSweep):
            run_sweep(crash, tmp_path / "c", engine="processes", workers=2, chunk_size=1,
                      progress=False)  # fmt: skip
        with open_executor("processes", workers=2) as (fresh, _):
            assert fresh is not first and not worker_pids(fresh) & pids
    for pool in (fresh, other):  # shut down when the block ends
        with pytest.raises(RuntimeError, match="shutdown"):
            pool.submit(os.getpid)
    pd.testing.assert_frame_equal(
        without_wall_time(read_results(tmp_path / "a")), without_wall_time(read_results(reference))
    )


def test_default_chunks_halve_the_rest_for_several_workers_and_not_for_one():
    from abm.studies.sweep.runner import CHUNK_SECONDS, SMALL_REST_SECONDS, _Chunker

    def sizes(slots: int, n: int, per_run: float) -> list[int]:
        chunks, out = _Chunker(list(range(n)), None, slots), []
        while (c := chunks.next()) is not None:
            out.append(len(c))
            chunks.observe(len(c), per_run * len(c))
        return out

    # the first chunk holds one run (nothing timed yet); then, with one slot, a small rest
    # at once, as no worker waits; with two, half of what is left per slot, so none idles
    assert sizes(1, 12, 0.01) == [1, 11]
    assert sizes(2, 12, 0.01) == [1, 3, 2, 2, 1, 1, 1, 1]
    # one slot keeps a chunk to about CHUNK_SECONDS of work (little lost to a kill) and
    # halves a rest of more than SMALL_REST_SECONDS (the memory a chunk holds stays small)
    big = sizes(1, 1000, 0.1)
    assert big[0] == 1 and max(big) == int(CHUNK_SECONDS / 0.1) and sum(big) == 1000
    assert big[-3:] == [10, 5, 4] and 4 * 0.1 <= SMALL_REST_SECONDS < 9 * 0.1
    assert sizes(1, 630, 0.0035)[:3] == [1, 315, 157]


def test_a_small_serial_sweep_is_its_first_run_then_the_rest_in_one_chunk(tmp_path):
    # the serial engine runs a chunk as it is handed out: one in flight, so the second
    # chunk is cut once the first is timed (not before, at one run)
    sweep = Sweep(ToyModel, {"x": [0, 1, 2, 3]}, replications=3, seed=7)
    summary = run_sweep(sweep, tmp_path, engine="serial", progress=False)
    assert summary.ran == 12
    names = sorted(p.name[:23] for p in (tmp_path / "runs").glob("chunk-*.parquet"))
    assert names == ["chunk-00000000-00000000", "chunk-00000001-00000011"]
    assert sorted(read_results(tmp_path).run_id) == list(range(12))
