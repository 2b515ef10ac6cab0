"""A results folder is the identity of its sweep: fault injection on real folders
(reordered parameters, a missing or damaged manifest, bytes overwritten inside a data page,
a chunk of another sweep, failed runs, a script without a __main__ guard, a killed parent),
exact identities, explicit design points and seeds read back from a folder."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from sweep_models import ToyModel

from abm.cli import main
from abm.scenarios import load_scenario, register_dataclass, scenario_names
from abm.sweep import (
    Sweep,
    SweepDataWarning,
    SweepFolderError,
    canonical,
    decode,
    read_agents,
    read_results,
    read_steps,
    run_sweep,
)
from abm.sweep.storage import write_chunk

HERE = Path(__file__).parent
MODEL_REF = "sweep_models:ToyModel"


def toy(**overrides) -> Sweep:
    spec = dict(model=ToyModel, params={"x": [0, 1, 2, 3]}, replications=2, seed=5)
    return Sweep(**{**spec, **overrides})


def rows(out: Path) -> pd.DataFrame:
    return read_results(out).drop(columns="wall_time")


def serial(sweep: Sweep, out: Path, **kw):
    return run_sweep(sweep, out, engine="serial", progress=False, **kw)


def child_env(**extra: str) -> dict[str, str]:
    path = os.pathsep.join(filter(None, [str(HERE), os.environ.get("PYTHONPATH")]))
    return {**os.environ, "PYTHONPATH": path, **extra}


# ------------------------------------------------------------------------- identity


@register_dataclass
@dataclass(frozen=True)
class Frozen:
    a: float = 0.1
    b: tuple = (1, 2)


def test_identity_is_exact_for_every_value_type():
    values = [
        0.1 + 0.2,
        0.3,
        1,
        1.0,
        True,
        None,
        "1",
        [1, [2, 3]],
        (1, [2, 3]),
        np.arange(6.0).reshape(2, 3),
        np.arange(6.0).reshape(3, 2),
        np.arange(6, dtype=np.int32).reshape(2, 3),
        np.float32(0.1),
        {"k": (1,)},
        Frozen(),
        Frozen(a=0.1 + 1e-16 + 1e-17),
        float("nan"),
    ]
    encoded = [json.dumps(canonical(v), sort_keys=True) for v in values]
    assert len(set(encoded)) == len(values)  # every value tells itself apart
    for v in values:
        back = decode(canonical(v))
        assert type(back) is type(v) and json.dumps(canonical(back)) == json.dumps(canonical(v))
    arr = decode(canonical(np.arange(6, dtype=np.int32).reshape(2, 3)))
    assert arr.dtype == np.int32 and arr.shape == (2, 3)
    with pytest.raises(ValueError, match="payoff: a value of type object"):
        canonical(object(), "payoff")


def test_identity_ignores_parameter_order_and_sees_every_matrix_entry():
    a = Sweep(ToyModel, {"x": [0, 1], "n_agents": [2, 3]}, seed=1)
    b = Sweep(ToyModel, {"n_agents": [2, 3], "x": [0, 1]}, seed=1)
    assert a.digest == b.digest and list(a.runs()) == list(b.runs())
    m1 = np.ones((40, 40))
    m2 = m1.copy()
    m2[17, 23] += 1e-12  # the printed (shortened) forms of the two are equal
    assert repr(m1) == repr(m2)
    d1 = Sweep(ToyModel, {"x": [m1]}, seed=1).digest
    d2 = Sweep(ToyModel, {"x": [m2]}, seed=1).digest
    assert d1 != d2
    assert (
        Sweep(ToyModel, {"x": [1]}, seed=1).digest != Sweep(ToyModel, {"x": [1.0]}, seed=1).digest
    )


def test_reordered_cli_params_resume_the_same_sweep(tmp_path, capsys):
    out = tmp_path / "out"
    base = ["sweep", MODEL_REF, "--out", str(out), "--engine", "serial", "--no-progress"]
    assert main([*base, "-p", "x=0:2", "-p", "n_agents=2,3", "--seed", "3"]) == 0
    first = rows(out)
    capsys.readouterr()
    assert main([*base, "-p", "n_agents=2,3", "-p", "x=0:2"]) == 0
    assert "0 run(s) done, 6 already stored" in capsys.readouterr().out
    pd.testing.assert_frame_equal(rows(out), first)


def test_a_different_matrix_is_refused_naming_the_difference(tmp_path):
    m = np.eye(3)
    serial(toy(params={"x": [m]}), tmp_path)
    m2 = m.copy()
    m2[2, 2] = 1 + 1e-15
    with pytest.raises(SweepFolderError, match=r"holds a different sweep \(design\.params\.x"):
        serial(toy(params={"x": [m2]}), tmp_path)


def test_a_folder_without_its_manifest_is_refused(tmp_path, capsys):
    serial(toy(), tmp_path)
    (tmp_path / "sweep.json").unlink()
    with pytest.raises(SweepFolderError, match="no sweep.json: nothing proves"):
        serial(toy(), tmp_path)
    with pytest.raises(SweepFolderError, match="holds no sweep"):
        read_results(tmp_path)
    code = main(["sweep", MODEL_REF, "-p", "x=0:3", "--out", str(tmp_path), "--engine", "serial"])
    err = capsys.readouterr().err
    assert code == 2 and "no sweep.json" in err and err.count("\n") == 1


@pytest.mark.parametrize("text", ["{not json", "[]", '{"format": 2}', "\xff\xfe"])
def test_a_damaged_manifest_is_one_line_naming_the_file(tmp_path, capsys, text):
    serial(toy(), tmp_path)
    (tmp_path / "sweep.json").write_text(text, encoding="latin-1")
    code = main(["sweep", MODEL_REF, "-p", "x=0:3", "--out", str(tmp_path), "--engine", "serial"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert "sweep.json' is unreadable or damaged" in err and "Traceback" not in err


def test_rows_that_do_not_match_the_design_are_refused(tmp_path):
    sweep = toy()
    serial(sweep, tmp_path)
    # a sound chunk with this sweep's digest whose rows claim other parameters
    for p in (tmp_path / "runs").glob("chunk-*"):
        p.unlink()
    forged = [{"run_id": 0, "replication": 0, "seed": sweep.run(0).seed, "x": 99, "status": "ok"}]
    write_chunk(tmp_path, 0, 0, forged, None, None, sweep)
    with pytest.raises(SweepFolderError, match="run 0 holds x=99, this sweep gives 0"):
        serial(sweep, tmp_path)


def test_a_chunk_of_another_sweep_is_refused(tmp_path):
    serial(toy(), tmp_path / "a")
    serial(toy(seed=6), tmp_path / "b")
    for p in (tmp_path / "a" / "runs").glob("chunk-*"):
        p.rename(tmp_path / "b" / "runs" / p.name)
    with pytest.raises(SweepFolderError, match="belongs to another sweep"):
        serial(toy(seed=6), tmp_path / "b")


def overwrite_inside_a_data_page(path: Path, column: str) -> None:
    """Overwrite bytes in the middle of ``column``'s first data page (not the footer)."""
    meta = pq.ParquetFile(path).metadata
    names = [meta.schema.column(i).name for i in range(meta.num_columns)]
    col = meta.row_group(0).column(names.index(column))
    start = col.data_page_offset
    middle = start + col.total_compressed_size // 2
    data = bytearray(path.read_bytes())
    data[middle : middle + 4] = b"\x00\xff\x00\xff"
    path.write_bytes(bytes(data))


def test_bytes_overwritten_in_a_data_page_are_caught_and_rerun(tmp_path):
    sweep = toy(collect_steps=True, collect_agents=True)
    serial(sweep, tmp_path / "ref")
    out = tmp_path / "out"
    serial(sweep, out, chunk_size=3)
    victim = sorted((out / "runs").glob("chunk-*"))[1]
    overwrite_inside_a_data_page(victim, "total")
    with pytest.warns(SweepDataWarning, match=victim.name):
        partial = read_results(out)  # the rest of the folder still reads
    assert len(partial) == sweep.n_runs - 3
    again = serial(sweep, out)
    assert again.ran == 3 and again.ok and len(again.set_aside) == 1
    assert "damaged file(s) set aside" in again.line()
    assert (out / "runs" / (victim.name + ".corrupt")).exists()
    pd.testing.assert_frame_equal(rows(out), rows(tmp_path / "ref"))
    pd.testing.assert_frame_equal(read_steps(out), read_steps(tmp_path / "ref"))
    pd.testing.assert_frame_equal(read_agents(out), read_agents(tmp_path / "ref"))


def test_a_damaged_frame_file_reruns_its_chunk(tmp_path):
    sweep = toy(collect_steps=True)
    out = tmp_path / "out"
    serial(sweep, out, chunk_size=4)
    victim = sorted((out / "steps").glob("chunk-*"))[0]
    overwrite_inside_a_data_page(victim, "total")
    again = serial(sweep, out)
    assert again.ran == 4 and again.ok
    assert len(read_steps(out)) == len(read_steps(out).drop_duplicates()) == 8 * 6


def test_reading_a_path_that_does_not_exist_is_an_error(tmp_path):
    with pytest.raises(SweepFolderError, match="does not exist"):
        read_results(tmp_path / "nowhere")


# ------------------------------------------------------------------------- failures


def test_stored_failures_are_reported_on_every_rerun_and_can_be_retried(tmp_path, capsys):
    flag = tmp_path / "fail"
    flag.touch()
    out = tmp_path / "out"
    args = ["sweep", MODEL_REF, "-p", "x=0:3", "-p", f"fail_flag={str(flag)!r}", "-r", "2"]
    args += ["--out", str(out), "--engine", "serial", "--no-progress", "--chunk-size", "2"]
    assert main(args) == 1
    assert "2 failed" in capsys.readouterr().out
    assert main(args) == 1  # nothing ran, but the folder holds failures
    out_text = capsys.readouterr().out
    assert "0 run(s) done, 8 already stored" in out_text
    assert "2 stored as failed (--retry-failed" in out_text and "toy failure" in out_text
    flag.unlink()
    assert main([*args, "--retry-failed"]) == 0
    assert "2 failed run(s) retried" in capsys.readouterr().out
    df = read_results(out)
    assert (df["status"] == "ok").all() and len(df) == 8
    assert main(args) == 0


def test_a_script_without_a_main_guard_raises_and_says_what_to_do(tmp_path):
    script = tmp_path / "no_guard.py"
    script.write_text(
        textwrap.dedent(
            f"""
            from abm.sweep import Sweep, run_sweep
            from sweep_models import ToyModel

            run_sweep(Sweep(ToyModel, {{"x": [0, 1, 2]}}, seed=1), {str(tmp_path / "o")!r},
                      workers=2, progress=False)
            """
        )
    )
    proc = subprocess.run(
        [sys.executable, str(script)],
        capture_output=True,
        text=True,
        timeout=120,
        env=child_env(),
        cwd=tmp_path,
    )
    assert proc.returncode != 0
    assert "IncompleteSweep" in proc.stderr
    assert 'if __name__ == "__main__":' in proc.stderr


def descendants(pid: int) -> set[int]:
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(ppid, []).append(int(entry.name))
    out, todo = set(), [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            out.add(c)
            todo.append(c)
    return out


def alive(pid: int) -> bool:
    try:
        state = (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc (Linux)")
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_no_worker_outlives_a_killed_sweep(tmp_path, sig):
    cmd = [sys.executable, "-m", "abm.cli", "sweep", MODEL_REF, "-p", "x=0:30"]
    cmd += ["--out", str(tmp_path / "o"), "--workers", "2", "--no-progress"]
    proc = subprocess.Popen(
        cmd, env=child_env(TOY_SLEEP="0.2"), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    try:
        deadline = time.monotonic() + 60
        while len(descendants(proc.pid)) < 4 and time.monotonic() < deadline:
            time.sleep(0.1)  # resource tracker, forkserver, 2 workers
        family = descendants(proc.pid)
        assert len(family) >= 4, family
        proc.send_signal(sig)
        proc.wait(timeout=30)
        deadline = time.monotonic() + 30  # seconds, not minutes: 10 s was short at load 8
        while any(alive(p) for p in family) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not [p for p in family if alive(p)]
    finally:
        if proc.poll() is None:
            proc.kill()


# ------------------------------------------------------------------------- design points


def test_explicit_points_share_the_run_ids_identity_and_resume(tmp_path):
    points = [{"x": 3, "n_agents": 2}, {"x": 0}, {"x": 1, "n_agents": 4}]
    sweep = Sweep(ToyModel, {"n_steps": 4}, points=points, replications=2, seed=8)
    assert sweep.n_points == 3 and sweep.n_runs == 6
    runs = list(sweep.runs())
    assert runs[0].params == {"n_agents": 2, "n_steps": 4, "x": 3}
    assert runs[1].params == {"n_steps": 4, "x": 0}
    assert runs[4].params == runs[1].params and runs[4].replication == 1
    assert serial(sweep, tmp_path / "a", chunk_size=2).ok
    df = rows(tmp_path / "a")
    assert df["x"].tolist() == [3, 0, 1, 3, 0, 1]
    single = ToyModel(n_steps=4, x=1, n_agents=4, rng=runs[5].seed).run()
    assert df.loc[5, "total"] == single["total"]
    # resumed, extended by a replication, read back from its folder
    bigger = Sweep(ToyModel, {"n_steps": 4}, points=points, replications=3, seed=8)
    assert serial(bigger, tmp_path / "a").ran == 3
    assert Sweep.from_folder(tmp_path / "a", model=ToyModel).digest == bigger.digest
    # points in another order are another design
    swapped = Sweep(ToyModel, {"n_steps": 4}, points=points[::-1], replications=3, seed=8)
    with pytest.raises(SweepFolderError, match="design.points"):
        serial(swapped, tmp_path / "a")


@pytest.mark.parametrize(
    ("params", "points", "message"),
    [
        ({"x": [1, 2]}, [{"n_agents": 2}], "params holds fixed values only; x has 2 values"),
        ({"x": 1}, [{"x": 2}], "points\\[0\\] sets x, which params holds fixed"),
        ({}, [], "at least one design point"),
        ({}, [{"bogus": 1}], "no parameter 'bogus'"),
        ({}, [{"rng": 1}], "points\\[0\\] sets rng"),
        ({}, {"x": 1}, "points must be a list of dicts"),
        ({}, [{"n_steps": 0}], "points\\[0\\]: n_steps must be"),
    ],
)
def test_bad_points_are_refused(tmp_path, params, points, message):
    with pytest.raises(ValueError, match=message):
        serial(Sweep(ToyModel, params, points=points), tmp_path)


# ------------------------------------------------------------------------- seeds


@pytest.mark.parametrize("name", scenario_names())
def test_every_model_takes_a_seed_read_back_from_a_folder(tmp_path, name):
    small = {
        "zero-sum": {"n_iterations": 5},
        "leaving-room": {"n_games": 1},
        "tracking": {"n_robots": 3, "max_seconds": 5},
    }.get(name, {})
    sweep = Sweep(name, small, seed=1)
    assert serial(sweep, tmp_path).ok
    seed = read_results(tmp_path)["seed"].iloc[0]
    assert isinstance(seed, np.integer)
    cls = load_scenario(name)
    a, b = cls(**small, rng=seed).run(), cls(**small, rng=int(seed)).run()
    assert json.dumps(a, default=repr, sort_keys=True) == json.dumps(
        b, default=repr, sort_keys=True
    )


def test_a_huge_design_is_refused_before_anything_is_listed():
    with pytest.raises(ValueError, match=r"the design has 10000000000000 runs"):
        Sweep(ToyModel, {"x": list(range(10))}, replications=10**12)


def test_a_frozen_dataclass_parameter_is_part_of_the_identity(tmp_path):
    from models.tracking.model import READINGS

    readings = [READINGS["calibrated"], READINGS["literal"]]
    sweep = Sweep("tracking", {"reading": readings}, seed=3)
    again = Sweep.from_manifest(json.loads(json.dumps(sweep.manifest())))
    assert again.params["reading"] == readings and again.digest == sweep.digest
    assert Sweep("tracking", {"reading": readings[:1]}, seed=3).digest != sweep.digest
    ident = sweep.identity()["design"]["params"]["reading"][0]
    assert ident["dataclass"].endswith(":Reading") and "fields" in ident


def test_a_folder_of_the_first_format_reads_with_a_warning_and_is_not_resumed(tmp_path):
    (tmp_path / "runs").mkdir()
    pd.DataFrame({"run_id": [1, 0], "x": [5, 6]}).to_parquet(
        tmp_path / "runs" / "chunk-00000000-00000001.parquet"
    )
    (tmp_path / "sweep.json").write_text(json.dumps({"format": 1, "seed": 4}))
    with pytest.warns(SweepDataWarning, match="format 1"):
        assert read_results(tmp_path)["run_id"].tolist() == [0, 1]
    with pytest.raises(SweepFolderError, match="format 1 .* can be read, not resumed"):
        serial(toy(), tmp_path)
    with pytest.raises(ValueError, match="format 1 .* not re-run from it"):
        Sweep.from_folder(tmp_path)


def test_the_registry_is_scanned_once_per_sys_path(tmp_path, monkeypatch):
    """The entry points are read once per ``sys.path`` (a scan costs about 40 ms, and a
    search resolves its model once per trial): a distribution on a new path entry is seen,
    and one removed from the path is gone again."""
    from abm.core import scenarios

    dist = tmp_path / "fakescenario-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: fakescenario\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[abm.scenarios]\nfake-one = fake_mod:Model\n")
    before = scenario_names()
    assert "fake-one" not in before
    assert scenarios._registered() is scenarios._registered()  # the same scan, kept
    monkeypatch.syspath_prepend(str(tmp_path))
    assert "fake-one" in scenario_names()
    monkeypatch.undo()
    assert scenario_names() == before
