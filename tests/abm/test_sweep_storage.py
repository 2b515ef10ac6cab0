"""Issue 21, storage: nothing lost to a value's type, nothing executed from a folder,
nothing read that no commit record names, nothing hung on a FIFO, a full disk reported in
one line, and the small edges (messages, ``out``, seeds, what a task carries)."""

from __future__ import annotations

import builtins
import errno
import json
import os
import pickle
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from sweep_models import ToyModel

from abm.cli import main
from abm.sweep import (
    IncompleteSweep,
    SerialExecutor,
    Sweep,
    SweepDataWarning,
    SweepFolderError,
    read_results,
    read_steps,
    rerun,
    run_sweep,
    runner,
    storage,
)
from abm.sweep.executors import run_chunk
from abm.sweep.identity import digest
from abm.sweep.runner import ChunkTask, run_and_pack
from abm.sweep.storage import write_chunk
from abm.validation import MAX_SEED

HERE = Path(__file__).parent
MODEL_REF = "sweep_models:ToyModel"


def serial(sweep: Sweep, out: Path, **kw):
    return run_sweep(sweep, out, engine="serial", progress=False, **kw)


def rows(out: Path) -> pd.DataFrame:
    return read_results(out).drop(columns="wall_time")


def toy(**overrides) -> Sweep:
    spec = dict(model=ToyModel, params={"x": [0, 1, 2, 3]}, replications=2, seed=5)
    return Sweep(**{**spec, **overrides})


# ------------------------------------------------------------------------- 1. types


class MixedModel:
    """Metrics whose types differ from run to run, as a user's model may return them."""

    def __init__(self, x=0, rng=None):
        self.x = x

    def run(self, max_steps=None):
        x = self.x
        return {
            "label": "none" if x == 1 else float(x),  # a string in one run, numbers elsewhere
            "big": 2**70 + x,  # beyond int64
            "flag": True if x == 0 else x,  # a bool beside ints
            "tail": float("nan") if x == 2 else "t",  # NaN beside strings
        }


class NoRepr:
    def __repr__(self):
        raise RuntimeError("no repr")


class UnstorableModel:
    """Run x == 1 returns a metric that can never be stored."""

    def __init__(self, x=0, rng=None):
        self.x = x

    def run(self, max_steps=None):
        return {"v": NoRepr() if self.x == 1 else self.x}


@pytest.mark.parametrize("chunk_size", [1, 2, 4])
def test_values_of_mixed_types_are_all_stored_and_read_back_whatever_the_chunking(
    tmp_path, chunk_size
):
    sweep = Sweep(MixedModel, {"x": [0, 1, 2, 3]}, seed=1)
    summary = serial(sweep, tmp_path, chunk_size=chunk_size)
    assert summary.ok and summary.ran == 4
    df = read_results(tmp_path)
    assert df["label"].tolist() == [0.0, "none", 2.0, 3.0]
    assert df["big"].tolist() == [2**70, 2**70 + 1, 2**70 + 2, 2**70 + 3]
    assert df["flag"].tolist() == [True, 1, 2, 3]
    assert isinstance(df["flag"][0], bool | np.bool_) and not isinstance(df["flag"][1], bool)
    assert df["tail"][0] == "t" and np.isnan(df["tail"][2])
    again = serial(sweep, tmp_path)  # nothing is lost, so nothing runs again
    assert (again.ran, again.already_done) == (0, 4)


class ListModel:
    """Metrics that are lists, arrays and dicts (a histogram, a trajectory), and a string
    that only looks like a list."""

    def __init__(self, x=0, rng=None):
        self.x = x

    def run(self, max_steps=None):
        return {
            "hist": [self.x, 1.5, float("nan")] if self.x != 2 else None,
            "path": np.arange(3) * self.x,  # numpy: a list of Python ints
            "pair": (self.x, "a"),  # a tuple: a list, as JSON has no tuples
            "by_kind": {"a": [np.int64(self.x)], "b": 0.5},
            "tags": {self.x},  # a set: its repr, as before
            "label": "[1, 2]",
        }


@pytest.mark.parametrize("chunk_size", [1, 3])
def test_list_metrics_come_back_as_lists(tmp_path, chunk_size):
    sweep = Sweep(ListModel, {"x": [0, 1, 2]}, seed=1)
    serial(sweep, tmp_path, chunk_size=chunk_size)
    df = read_results(tmp_path)
    assert df["hist"][0][:2] == [0, 1.5] and np.isnan(df["hist"][0][2]) and df["hist"][2] is None
    assert df["path"].tolist() == [[0, 0, 0], [0, 1, 2], [0, 2, 4]]
    assert all(type(v) is int for v in df["path"][2])
    assert df["pair"][1] == [1, "a"]
    assert df["by_kind"][2] == {"a": [2], "b": 0.5}
    assert df["tags"].tolist() == ["{0}", "{1}", "{2}"]
    assert df["label"].tolist() == ["[1, 2]"] * 3  # a string stays a string
    row, _ = rerun(sweep, 1)
    assert row["path"] == [0, 1, 2] and row["pair"] == [1, "a"]


def test_a_value_that_can_never_be_stored_fails_its_run_not_its_chunk(tmp_path):
    summary = serial(Sweep(UnstorableModel, {"x": [0, 1, 2]}, seed=1), tmp_path, chunk_size=3)
    assert (summary.ran, summary.failed, summary.missing) == (3, 1, 0)
    df = read_results(tmp_path)
    assert df["status"].tolist() == ["ok", "error", "ok"]
    assert "metric 'v' cannot be stored: RuntimeError: no repr" in df["error"][1]
    assert df["v"][0] == 0 and df["v"][2] == 2


def test_a_task_that_fails_for_its_own_reason_says_so_not_re_run_to_resume(tmp_path, monkeypatch):
    def broken_pack(*args, **kwargs):
        raise ValueError("cannot pack this")

    monkeypatch.setattr(runner, "pack_chunk", broken_pack)
    with pytest.raises(IncompleteSweep) as lost:
        serial(toy(), tmp_path)
    text = str(lost.value)
    assert "ValueError: cannot pack this" in text  # the real error, on the serial engine
    assert "repeats it" in text and "re-run the same sweep to resume" not in text


# ------------------------------------------------------------------------- 2. folder is data


def craft(out: Path, change) -> None:
    """Edit a stored sweep.json with ``change`` and give it the digest of its new identity
    (what someone crafting a folder would do)."""
    path = out / "sweep.json"
    m = json.loads(path.read_text())
    change(m)
    m["digest"] = digest(m["identity"])
    path.write_text(json.dumps(m))


@pytest.fixture
def side_effect_module(tmp_path, monkeypatch):
    """An importable module ``evil`` that creates a file when imported."""
    marker = tmp_path / "imported"
    (tmp_path / "evil.py").write_text(
        textwrap.dedent(f"""
            import dataclasses, pathlib
            pathlib.Path({str(marker)!r}).touch()

            @dataclasses.dataclass(frozen=True)
            class Thing:
                command: str = ""

            class Model:
                def __init__(self, x=0, rng=None):
                    pathlib.Path({str(marker)!r}).touch()

                def run(self, max_steps=None):
                    return {{}}
        """)
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    yield marker
    sys.modules.pop("evil", None)


@pytest.mark.parametrize("ref", ["os:system", "evil:Thing"])
def test_a_folder_naming_a_callable_runs_nothing_and_is_refused(tmp_path, side_effect_module, ref):
    out = tmp_path / "out"
    serial(toy(), out)
    touched = tmp_path / "touched"
    value = {"dataclass": ref, "fields": {"command": f"touch {touched}"}}
    craft(out, lambda m: m["identity"]["design"]["params"].update(x=[value]))
    for attempt in (
        lambda: Sweep.from_folder(out, model=ToyModel),
        lambda: rerun(out, 0, model=ToyModel),
        lambda: read_results(out),
    ):
        with pytest.raises(SweepFolderError, match=rf"names the dataclass '{ref}', which is not"):
            attempt()
    assert not touched.exists() and not side_effect_module.exists()
    assert "evil" not in sys.modules


def test_a_folder_naming_a_model_module_never_imports_it(tmp_path, side_effect_module):
    out = tmp_path / "out"
    serial(toy(), out)

    def name_evil(m):
        m["scenario"] = "evil:Model"
        m["identity"]["model"] = "evil:Model"

    craft(out, name_evil)
    with pytest.raises(SweepFolderError, match="not an installed scenario.*pass the class"):
        rerun(out, 0)
    assert not side_effect_module.exists() and "evil" not in sys.modules


def test_rerun_of_a_module_class_sweep_takes_the_class_and_refuses_another(tmp_path):
    serial(toy(), tmp_path)
    with pytest.raises(SweepFolderError, match=r"rerun\(out, run_id, model=ModelClass\)"):
        rerun(tmp_path, 3)
    row, _ = rerun(tmp_path, 3, model=ToyModel)
    assert row["total"] == read_results(tmp_path)["total"][3]
    with pytest.raises(SweepFolderError, match="cannot be rebuilt exactly .*model"):
        Sweep.from_folder(tmp_path, model=MixedModel)


def test_a_scenario_folder_is_read_back_without_naming_its_model(tmp_path):
    sweep = Sweep("zero-sum", {"n_iterations": [3, 4]}, seed=2)
    serial(sweep, tmp_path)
    assert Sweep.from_folder(tmp_path).digest == sweep.digest
    row, _ = rerun(tmp_path, 1)
    assert row["seed"] == sweep.run(1).seed


# ------------------------------------------------------------------------- 4. readers


def test_readers_read_only_what_a_commit_record_names(tmp_path):
    sweep = toy(collect_steps=True)
    serial(sweep, tmp_path, chunk_size=2)
    victim = sorted((tmp_path / "runs").glob("chunk-*"))[1]  # runs 2-3: as if killed
    victim.unlink()
    orphan = next(p for p in (tmp_path / "steps").glob("chunk-00000002-*"))
    with pytest.warns(SweepDataWarning, match=rf"{orphan.name}': no sound runs file names it"):
        steps = read_steps(tmp_path)
    assert sorted(steps["run_id"].unique()) == [0, 1, 4, 5, 6, 7]
    assert sorted(read_results(tmp_path)["run_id"]) == [0, 1, 4, 5, 6, 7]


def test_readers_refuse_ids_outside_a_chunk_and_rows_outside_the_design(tmp_path):
    sweep = toy()
    serial(sweep, tmp_path, chunk_size=4)
    first = sorted((tmp_path / "runs").glob("chunk-*"))[0]
    moved = first.with_name(first.name.replace("00000000-00000003", "00000004-00000007"))
    first.rename(moved)  # its rows 0..3 are outside the range its name claims
    forged = [{"run_id": 1, "replication": 0, "seed": sweep.run(1).seed, "x": 99, "status": "ok"}]
    write_chunk(tmp_path, 1, 1, forged, None, None, sweep)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        df = read_results(tmp_path)
    text = " | ".join(str(w.message) for w in caught if w.category is SweepDataWarning)
    assert f"{moved.name}': its run ids are not unique and inside its range 4..7" in text
    assert "run 1 holds x=99, this sweep gives 1" in text
    assert df["run_id"].tolist() == [4, 5, 6, 7]


def test_a_run_stored_twice_is_read_once_from_the_first_chunk_as_resume_keeps_it(tmp_path):
    serial(toy(), tmp_path / "a", chunk_size=4)
    serial(toy(), tmp_path / "b", chunk_size=2)
    twin = sorted((tmp_path / "b" / "runs").glob("chunk-*"))[0]  # runs 0-1
    (tmp_path / "a" / "runs" / twin.name).write_bytes(twin.read_bytes())
    with pytest.warns(SweepDataWarning, match="chunk-00000000-00000003-.*holds runs a sound"):
        df = read_results(tmp_path / "a")
    assert df["run_id"].tolist() == [0, 1, 4, 5, 6, 7]  # what the resume keeps
    summary = serial(toy(), tmp_path / "a")
    assert summary.ran == 2 and len(summary.set_aside) == 1
    pd.testing.assert_frame_equal(rows(tmp_path / "a"), rows(tmp_path / "b"))


# ------------------------------------------------------------------------- 5. hangs


def test_a_fifo_named_like_a_chunk_the_manifest_or_the_lock_never_blocks(tmp_path):
    out = tmp_path / "out"
    serial(toy(collect_steps=True), out, chunk_size=4)
    os.mkfifo(out / "runs" / f"chunk-00000008-00000009-{'0' * 64}.parquet")
    os.mkfifo(out / "steps" / f"chunk-00000008-00000009-{'1' * 64}.parquet")
    (out / "steps" / f"chunk-00000010-00000011-{'2' * 64}.parquet").mkdir()
    for name in ("manifest", "lock"):
        (tmp_path / name).mkdir()
    os.mkfifo(tmp_path / "manifest" / "sweep.json")
    os.mkfifo(tmp_path / "lock" / ".lock")
    script = textwrap.dedent(f"""
        import warnings
        from sweep_models import ToyModel
        from abm.sweep import Sweep, SweepFolderError, read_results, read_steps, run_sweep
        warnings.simplefilter("always")
        sweep = Sweep(ToyModel, {{"x": [0, 1, 2, 3]}}, replications=2, seed=5,
                      collect_steps=True)
        with warnings.catch_warnings(record=True) as caught:
            print(len(read_results({str(out)!r})), len(read_steps({str(out)!r})))
            print(run_sweep(sweep, {str(out)!r}, engine="serial", progress=False).ran)
        print(sum("not a regular file (a FIFO)" in str(w.message) for w in caught))
        for attempt in (lambda: read_results({str(tmp_path / "manifest")!r}),
                        lambda: run_sweep(sweep, {str(tmp_path / "lock")!r}, engine="serial")):
            try:
                attempt()
            except SweepFolderError as exc:
                print(exc)
    """)
    proc = subprocess.run(
        [sys.executable, "-c", script],
        capture_output=True,
        text=True,
        timeout=120,  # a blocking open would hang here: the test fails, never hangs
        env={**os.environ, "PYTHONPATH": os.pathsep.join([str(HERE), *sys.path])},
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    lines = proc.stdout.splitlines()
    assert lines[:3] == ["8 48", "0", "5"]  # every stored run read; 5 FIFO warnings
    assert "sweep.json' is unreadable or damaged: not a regular file (a FIFO)" in lines[3]
    assert ".lock' is not a regular file (a FIFO)" in lines[4]


def test_a_huge_file_named_like_a_chunk_or_the_manifest_is_refused_unread(tmp_path):
    """50 GB sparse files (instant, no disk) and a FIFO where chunks and sweep.json are
    expected: each is refused in one line naming it, read by no reader and no resume."""
    out, lone = tmp_path / "out", tmp_path / "lone"
    serial(toy(collect_steps=True), out, chunk_size=4)
    huge = 50 * 2**30
    with open(out / "runs" / f"chunk-00000008-00000009-{'0' * 64}.parquet", "wb") as f:
        f.truncate(huge)  # zeros, a hole: no Parquet footer
    padded = sorted((out / "runs").glob("chunk-*"))[0]  # runs 0-3: a sound runs file...
    data = padded.read_bytes()
    with open(padded, "r+b") as f:  # ...moved to the end of 50 GB: its footer is sound
        f.truncate(huge)
        f.seek(huge - len(data))
        f.write(data)
    named = sorted((out / "steps").glob("chunk-00000004-*"))[0]  # runs 4-7's steps file
    named.unlink()
    os.mkfifo(named)
    lone.mkdir()
    with open(lone / "sweep.json", "wb") as f:
        f.truncate(huge)
    script = textwrap.dedent(f"""
        import warnings
        from sweep_models import ToyModel
        from abm.sweep import Sweep, SweepFolderError, read_results, read_steps, run_sweep
        warnings.simplefilter("always")
        sweep = Sweep(ToyModel, {{"x": [0, 1, 2, 3]}}, replications=2, seed=5,
                      collect_steps=True)
        ids = lambda df: sorted(set(df["run_id"])) if len(df) else []
        with warnings.catch_warnings(record=True) as caught:
            print(ids(read_results({str(out)!r})))
            print(ids(read_steps({str(out)!r})))
        for w in caught:
            print("warned", w.message)
        print("ran", run_sweep(sweep, {str(out)!r}, engine="serial", progress=False).ran)
        print(ids(read_steps({str(out)!r})))
        try:
            read_results({str(lone)!r})
        except SweepFolderError as exc:
            print(exc)
    """)
    proc = subprocess.run(
        [sys.executable, "-c", script],
        capture_output=True,
        text=True,
        timeout=120,  # reading 50 GB would take minutes or raise MemoryError: fails fast
        env={**os.environ, "PYTHONPATH": os.pathsep.join([str(HERE), *sys.path])},
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    lines = proc.stdout.splitlines()
    assert lines[0] == "[4, 5, 6, 7]" and lines[1] == "[]"
    warned = "\n".join(line for line in lines if line.startswith("warned"))
    assert f"{padded.name}': it holds {huge} bytes; its Parquet footer accounts for " in warned
    assert (
        f"chunk-00000008-00000009-{'0' * 64}.parquet': it holds {huge} bytes and is not "
        "a Parquet file (never read whole)" in warned
    )
    assert f"its steps file {named.name}: not a regular file (a FIFO): never opened" in warned
    assert "ran 8" in lines  # both damaged chunks set aside (*.corrupt) and run again
    assert lines[-2] == "[0, 1, 2, 3, 4, 5, 6, 7]"
    assert lines[-1] == (
        f"{str(lone / 'sweep.json')!r} is unreadable or damaged: it holds {huge} bytes, "
        "more than 1073741824 (never opened)"
    )


def test_runs_files_record_their_frames_sizes_and_old_folders_still_read(tmp_path, monkeypatch):
    sweep = toy(collect_steps=True, collect_agents=True)
    serial(sweep, tmp_path / "new", chunk_size=4)
    for runs in (tmp_path / "new" / "runs").glob("chunk-*"):
        meta = storage.check_file(runs, sweep.digest)[1]
        for sub, name in meta["frames"].items():
            assert meta[storage.FRAME_SIZES][sub] == (tmp_path / "new" / sub / name).stat().st_size
    # A folder written before sizes were recorded: its runs files name frames, no sizes.
    old = tmp_path / "old"
    storage.ensure_folder(old)
    storage.write_manifest(old, sweep.manifest())
    real = storage.encode_table

    def without_sizes(df, meta, as_json=()):
        return real(df, {k: v for k, v in meta.items() if k != storage.FRAME_SIZES}, as_json)

    runs_rows, steps, _ = run_chunk(ToyModel, [sweep.run(i) for i in range(4)], None, True)
    with monkeypatch.context() as m:
        m.setattr(storage, "encode_table", without_sizes)
        storage.write_chunk(old, 0, 3, runs_rows, steps, None, sweep)
    runs = next((old / "runs").glob("chunk-*"))
    assert storage.FRAME_SIZES not in storage.check_file(runs, sweep.digest)[1]
    assert sorted(read_steps(old)["run_id"].unique()) == [0, 1, 2, 3]


# ------------------------------------------------------------------------- 6. full disk


def fill_disk_after(monkeypatch, n_files: int) -> None:
    """Every file the storage opens for writing after the first ``n_files`` takes a few
    bytes and then fails with ENOSPC, as on a full disk."""
    real_open = builtins.open
    opened = [0]

    class Full:
        def __init__(self, fh):
            self.fh = fh

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.fh.close()

        def write(self, data):
            self.fh.write(data[:16])
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    def full_open(file, mode="r", *args, **kwargs):
        fh = real_open(file, mode, *args, **kwargs)
        if "w" not in mode:
            return fh
        opened[0] += 1
        return fh if opened[0] <= n_files else Full(fh)

    monkeypatch.setattr(storage, "open", full_open, raising=False)


def test_a_full_disk_ends_the_sweep_in_one_line_and_it_resumes(tmp_path, monkeypatch, capsys):
    out = tmp_path / "out"
    args = ["sweep", MODEL_REF, "-p", "x=0:3", "-r", "2", "--seed", "5", "--out", str(out)]
    args += ["--engine", "serial", "--no-progress", "--chunk-size", "2"]
    fill_disk_after(monkeypatch, 3)  # sweep.json and two chunks fit (abm.lock opens .lock)
    assert main(args) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert f"cannot write to {str(out)!r}: No space left on device" in err
    assert "4 not run" in err and "re-run the same sweep to resume" in err
    assert len(read_results(out)) == 4 and not list(out.glob("*/.tmp-*"))
    monkeypatch.undo()
    assert main(args) == 0
    assert "4 run(s) done, 4 already stored" in capsys.readouterr().out
    serial(toy(), tmp_path / "ref")
    pd.testing.assert_frame_equal(rows(out), rows(tmp_path / "ref"))


# ------------------------------------------------------------------------- 13. edges


def test_a_different_sweep_is_shown_where_it_differs(tmp_path):
    serial(Sweep(ToyModel, {"x": list(range(100))}, seed=1), tmp_path)
    asked = list(range(100))
    asked[70] = 700
    with pytest.raises(SweepFolderError, match=r"design\.params\.x\[70\]: stored 70, asked 700"):
        serial(Sweep(ToyModel, {"x": asked}, seed=1), tmp_path)
    long = "a" * 100
    serial(Sweep(ToyModel, {"fail_on": [long + "b"]}, seed=1), tmp_path / "s")
    with pytest.raises(
        SweepFolderError, match=r'fail_on\[0\]: stored \.\.\.a+b", asked \.\.\.a+c"'
    ):
        serial(Sweep(ToyModel, {"fail_on": [long + "c"]}, seed=1), tmp_path / "s")


@pytest.mark.parametrize(
    ("out", "error", "message"),
    [
        (None, TypeError, r"out must be a folder path \(a str or pathlib.Path\); got NoneType"),
        (3, TypeError, "out must be a folder path .* got int"),
        ("", ValueError, "out must be a folder path; got ''"),
    ],
)
def test_out_is_checked_where_it_enters(out, error, message):
    with pytest.raises(error, match=message):
        run_sweep(toy(), out, engine="serial")
    with pytest.raises(error, match=message):
        read_results(out)


def test_one_seed_bound_for_the_api_and_the_command_line(tmp_path, capsys):
    assert Sweep(ToyModel, seed=MAX_SEED).seed == MAX_SEED
    with pytest.raises(ValueError, match=rf"seed must be an integer in \[0, {MAX_SEED}\]"):
        Sweep(ToyModel, seed=MAX_SEED + 1)
    base = ["sweep", MODEL_REF, "--out", str(tmp_path), "--engine", "serial", "--no-progress"]
    assert main([*base, "--seed", str(MAX_SEED)]) == 0
    assert main([*base, "--seed", str(MAX_SEED + 1)]) == 2
    assert "--seed: must be in [0, 2**63 - 1]" in capsys.readouterr().err


class RecordingExecutor(SerialExecutor):
    """Ships every task through pickle, as a process pool does, and records its size."""

    def __init__(self):
        self.tasks: list[tuple[int, ChunkTask, list[int]]] = []

    def submit(self, fn, /, *args, **kwargs):
        data = pickle.dumps((fn, args))
        fn, args = pickle.loads(data)
        self.tasks.append((len(data), *args))
        return super().submit(fn, *args)


def test_each_task_carries_only_its_own_design_points(tmp_path):
    points = [{"x": i, "n_steps": 1} for i in range(200)]
    sweep = Sweep(ToyModel, {}, points=points, replications=2, seed=3)
    pool = RecordingExecutor()
    run_sweep(sweep, tmp_path, engine=pool, workers=1, chunk_size=10, progress=False)
    assert len(pool.tasks) == 40
    for size, task, run_ids in pool.tasks:
        assert set(task.design.points) == {i % 200 for i in run_ids}
        assert size < 4000
    big = Sweep(ToyModel, {}, points=[{"x": i} for i in range(100_000)], seed=3)
    assert len(pickle.dumps(ChunkTask.of(big, [5, 6], big.digest))) < 4000
    files, n_rows, _, _ = run_and_pack(ChunkTask.of(big, [99_999], big.digest), [99_999])
    assert n_rows == 1 and files[-1][0] == "runs"
    assert rows(tmp_path)["x"].tolist() == [p["x"] for p in points] * 2
