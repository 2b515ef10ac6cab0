"""abm discover over folders a user did not make: a results folder is data (its column
names never run as code), ``--condition`` is a small grammar (abm.condition) and never
Python, and a corrupt, empty or foreign folder is one line and exit code 2, never a
traceback nor a hang (a FIFO named like a CSV)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from abm.cli import main
from abm.condition import ConditionError, all_of, parse_condition
from abm.discover import run_discover
from abm.sensitivity import parse_factor, run_sensitivity

ROOT = Path(__file__).resolve().parents[2]


def abm(*args: str) -> subprocess.CompletedProcess:
    """``python -m abm.cli ARGS`` in a fresh process (a hang fails the test in 60 s)."""
    path = os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))
    return subprocess.run(
        [sys.executable, "-m", "abm.cli", *args],
        capture_output=True, text=True, timeout=60, env={**os.environ, "PYTHONPATH": path},
    )  # fmt: skip


def explore_table(extra: dict | None = None) -> pd.DataFrame:
    """An explore.csv of six readings, of which one (pairs, not carried) fits the paper."""
    rows = []
    for conflict in ("all", "colliding", "pairs"):
        for carry in (True, False):
            ok = conflict == "pairs" and not carry
            rows.append({"rank": 0, "reading": len(rows), "conflict": conflict,
                         "carry_traits": carry, "t": 1.0 + len(rows), "se_t": 0.1,
                         "chi2_time": 1.0, "p_time": 0.5 if ok else 0.001,
                         **(extra or {})})  # fmt: skip
    return pd.DataFrame(rows)


def write_explore(folder: Path, df: pd.DataFrame | None = None) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (explore_table() if df is None else df).to_csv(folder / "explore.csv", index=False)
    return folder


def write_calibration(folder: Path, simulations: str | None = None, config=None) -> Path:
    """A calibrate folder: calibrate.json with two readings and one simulations table."""
    (folder / "simulations").mkdir(parents=True)
    config = {"readings": [[0, {}], [9, {}]], "seed": 1} if config is None else config
    (folder / "calibrate.json").write_text(json.dumps(config))
    if simulations is None:
        rng = np.random.default_rng(0)
        eta = rng.uniform(0, 1, 40)
        model = np.arange(40) % 2
        ok = (eta < 0.3) & (model == 1)
        simulations = pd.DataFrame({
            "model": model, "param.eta": eta, "chi2_time": 1.0, "p_time": np.where(ok, 0.5, 0.0)
        }).to_csv(index=False)  # fmt: skip
    (folder / "simulations" / "gen-0.csv").write_text(simulations)
    return folder


# -- the folder is data ------------------------------------------------------------------

CRAFTED = "p_x` >= 0 or @logging.os.system('touch {flag}') or `p_x"


def test_a_crafted_column_name_runs_no_command(tmp_path):
    """A column named to close the backquotes of pandas' eval and call os.system: the
    default condition compares names as strings, so the file is never made."""
    flag = tmp_path / "F"
    name = CRAFTED.format(flag=flag)
    df = explore_table({"p_x": 0.5})
    df[name] = 0.5  # p_<crafted> beside chi2_<crafted>: a table the default scores
    df["chi2_" + name[2:]] = 1.0
    write_explore(tmp_path / "ex", df)
    proc = abm("discover", str(tmp_path / "ex"))
    assert not flag.exists()
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    assert "1 of interest" in proc.stdout  # the crafted column is a p-value like any other


@pytest.mark.parametrize(
    "condition, refused",
    [
        ("__import__('os').system('touch {flag}')", "a call is refused"),
        ("@logging.os.system('touch {flag}')", "'@'"),
        ("`p_time` >= 0 or @os.system('touch {flag}')", "'@'"),
        ("p_time.__class__ == 'x'", "an attribute is refused"),
        ("t[0] > 1", "a subscript is refused"),
        ("t + 1 > 2", "arithmetic (+) is refused"),
        ("t > 10**400", "arithmetic (**) is refused"),
        ("(lambda: open('{flag}', 'w'))() == 1", "a call is refused"),
        ("f'{{t}}' == 'x'", "an f-string is refused"),
        ("[c for c in t] == 1", "ListComp"),
        ("(x := 1) == t", "an assignment (:=)"),
        ("1 < 2", "a comparison of two values"),
        ("p_time", "'p_time' is not True/False"),
        ("no_such_column > 1", "no column 'no_such_column'"),
        ("conflict > 'a'", "holds text: compare it with ==, != or in"),
        ("conflict == 3", "column 'conflict' holds text, 3.0 is a number"),
        ("t == 'x'", "column 't' holds numbers, 'x' is text"),
        ("conflict == None", "the value None is refused"),
        ("conflict is 'pairs'", "'is' (compare with == or !=) is refused"),
        ("conflict == b'pairs'", "the value b'pairs' is refused"),
        ("conflict == '\\ ' or t > 1j", "the value 1j is refused"),
        ("conflict in 'pairs'", "'in' without a list"),
        ("t >", "is not a condition"),
        ("`t", "a backquote is not closed"),
        ("``", "`` names no column"),
        ("   ", "is empty"),
        ("(" * 300 + "t > 1" + ")" * 300, "--condition"),
        ("not " * 100 + "t > 1", "nested more than 50 deep"),
    ],
)
def test_a_condition_outside_the_grammar_is_one_line_and_runs_nothing(
    tmp_path, capsys, condition, refused
):
    flag = tmp_path / "F"
    folder = write_explore(tmp_path / "ex")
    code = main(["discover", str(folder), "--condition", condition.format(flag=flag)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("abm: error: --condition"), err
    assert refused in err
    assert not flag.exists()
    assert not (folder / "discover_boxes.csv").exists()


def test_a_crafted_condition_in_a_fresh_process_runs_nothing(tmp_path):
    flag = tmp_path / "F"
    folder = write_explore(tmp_path / "ex")
    proc = abm("discover", str(folder), "--condition", f"__import__('os').system('touch {flag}')")
    assert proc.returncode == 2 and not flag.exists()
    assert proc.stderr.count("\n") == 1 and "a call is refused" in proc.stderr


# -- the grammar ---------------------------------------------------------------------------

FRAME = pd.DataFrame({
    "eta": [0.1, 0.2, 0.3, np.nan],
    "mode": ["a", "b", "c", "a"],
    "flag": [True, False, True, False],
    "carried": ["True", "False", "False", "True"],  # a True/False choice read back as text
    "p time": [0.5, 0.01, 0.2, 0.9],
    "eta2": [0.1, 0.3, 0.2, 0.0],
})  # fmt: skip


@pytest.mark.parametrize(
    "condition, expected",
    [
        ("eta > 0.15", [0, 1, 1, 0]),  # a missing number compares False
        ("eta != 0.2", [1, 0, 1, 1]),  # ... and != True, as pandas and numpy do
        ("0.15 < eta", [0, 1, 1, 0]),
        ("0.1 < eta <= 0.3", [0, 1, 1, 0]),
        ("-1 < eta2 < +0.25", [1, 0, 1, 1]),
        ("`p time` >= 0.05", [1, 0, 1, 1]),
        ("`p time`>=0.05 and mode=='a'", [1, 0, 0, 1]),
        ("mode == 'a' or eta >= 0.3", [1, 0, 1, 1]),
        ("not (mode == 'a')", [0, 1, 1, 0]),
        ("mode in ['a', 'c']", [1, 0, 1, 1]),
        ("mode not in ('a',)", [0, 1, 1, 0]),
        ("eta in [0.1, 0.3]", [1, 0, 1, 0]),
        ("flag", [1, 0, 1, 0]),
        ("not flag", [0, 1, 0, 1]),
        ("flag == False", [0, 1, 0, 1]),
        ("carried", [1, 0, 0, 1]),
        ("carried == True", [1, 0, 0, 1]),
        ("eta < eta2", [0, 1, 0, 0]),
        ("eta <= eta2", [1, 1, 0, 0]),
        ('mode == "b" or (flag and `p time` > 0.3)', [1, 1, 0, 0]),
        ("mode == '`'", [0, 0, 0, 0]),  # a backquote inside a string is a string
        ("eta > 1e999", [0, 0, 0, 0]),
    ],
)
def test_the_grammar_selects_the_rows_it_says(condition, expected):
    assert parse_condition(condition).evaluate(FRAME).tolist() == [bool(v) for v in expected]


def test_a_condition_built_as_data_compares_names_as_strings():
    name = "x` > 0 or @os.system('touch F') or `x"
    df = pd.DataFrame({name: [0.01, 0.5], "p_b": [0.5, 0.5]})
    cond = all_of([(name, ">=", 0.05), ("p_b", ">=", 0.05)])
    assert cond.evaluate(df).tolist() == [False, True]
    assert cond.text.startswith(repr(name))  # shown, never parsed
    with pytest.raises(ConditionError, match="no column 'p_c'"):
        all_of([("p_c", ">=", 0.05)]).evaluate(df)


# -- corrupt, empty and foreign folders ----------------------------------------------------


def _explore_text() -> str:
    return explore_table().to_csv(index=False)


def _make(folder: Path, case: str) -> Path:
    """Build the folder of one hostile case; returns the file the message must name."""
    folder.mkdir()
    ex = folder / "explore.csv"
    sims = folder / "simulations" / "gen-0.csv"
    good = _explore_text()
    if case == "explore.csv empty":
        ex.write_text("")
    elif case == "explore.csv header only":
        ex.write_text(good.splitlines()[0] + "\n")
    elif case == "explore.csv without a reading column":
        ex.write_text("a,b\n1,2\n")
    elif case == "explore.csv without metric columns":  # was StopIteration
        ex.write_text("rank,reading,conflict,t\n1,0,all,2\n")
    elif case == "explore.csv with text for a p-value":
        ex.write_text(good.replace("0.001", "oops", 1))
    elif case == "explore.csv a folder":  # was IsADirectoryError
        ex.mkdir()
    elif case == "explore.csv a FIFO":  # was a hang
        os.mkfifo(ex)
    elif case == "explore.csv a device":  # was a hang
        ex.symlink_to("/dev/zero")
    elif case == "explore.csv binary garbage":
        ex.write_bytes(bytes(range(256)) * 8)
    elif case == "explore.csv truncated":
        ex.write_text(good[: len(good) // 2])
    elif case == "explore.csv with NUL bytes":
        ex.write_text(good.replace("pairs", "pa\0rs"))
    elif case == "calibrate.json without readings":  # was KeyError
        write_calibration(folder / "c", config={"seed": 1})
        return folder / "c" / "calibrate.json"
    elif case == "calibrate.json readings a number":  # was TypeError
        write_calibration(folder / "c", config={"readings": 3})
        return folder / "c" / "calibrate.json"
    elif case == "calibrate.json not JSON":
        write_calibration(folder / "c")
        (folder / "c" / "calibrate.json").write_text("{{")
        return folder / "c" / "calibrate.json"
    elif case == "simulations without a model column":  # was KeyError
        write_calibration(folder / "c", simulations="param.eta,chi2_t,p_t\n0.1,1,0.5\n")
        return folder / "c" / sims.relative_to(folder)
    elif case == "simulations with a model of no reading":  # was IndexError
        write_calibration(folder / "c", simulations="model,param.eta,chi2_t,p_t\n5,0.1,1,0.5\n")
        return folder / "c" / sims.relative_to(folder)
    elif case == "simulations holding a FIFO":  # was a hang
        write_calibration(folder / "c")
        os.mkfifo(folder / "c" / "simulations" / "gen-1.csv")
        return folder / "c" / "simulations" / "gen-1.csv"
    elif case == "simulations holding a folder":  # was IsADirectoryError
        write_calibration(folder / "c")
        (folder / "c" / "simulations" / "gen-1.csv").mkdir()
        return folder / "c" / "simulations" / "gen-1.csv"
    elif case == "problem.json a folder":  # was IsADirectoryError
        (folder / "problem.json").mkdir()
        return folder / "problem.json"
    elif case == "problem.json without runs":
        (folder / "problem.json").write_text('{"factors": [{"name": "a"}]}')
        return folder / "runs"
    elif case == "sensitivity runs holding a FIFO":
        (folder / "problem.json").write_text('{"factors": [{"name": "a"}]}')
        (folder / "runs").mkdir()
        os.mkfifo(folder / "runs" / "sweep.json")
        return folder / "runs" / "sweep.json"
    elif case == "an empty folder":
        return folder
    elif case == "a folder of another kind":
        (folder / "sweep.json").write_text("{}")
        (folder / "notes.txt").write_text("mine")
        return folder
    elif case == "a file, not a folder":
        folder.rmdir()
        folder.write_text("x")
        return folder
    else:
        raise AssertionError(case)
    return ex


CASES = {
    "explore.csv empty": "is empty",
    "explore.csv header only": "holds no readings",
    "explore.csv without a reading column": "no 'reading' column",
    "explore.csv without metric columns": "no metric columns",
    "explore.csv with text for a p-value": "column 'p_time' holds 'oops' on line 2, not a number",
    "explore.csv a folder": "is a folder, not a file",
    "explore.csv a FIFO": "is a FIFO, not a file",
    "explore.csv a device": "is a character device, not a file",
    "explore.csv binary garbage": "is not a text file",
    "explore.csv truncated": "a truncated or damaged file",
    "explore.csv with NUL bytes": "NUL bytes",
    "calibrate.json without readings": "'readings' is not a list of readings",
    "calibrate.json readings a number": "'readings' is not a list of readings",
    "calibrate.json not JSON": "is not JSON",
    "simulations without a model column": "no 'model' column",
    "simulations with a model of no reading": "model 5 on line 2 is none of the 2 reading(s)",
    "simulations holding a FIFO": "is a FIFO, not a file",
    "simulations holding a folder": "is a folder, not a file",
    "problem.json a folder": "is a folder, not a file",
    "problem.json without runs": "No such file or directory",
    "sensitivity runs holding a FIFO": "is a FIFO, not a file",
    "an empty folder": "is not an abm explore",
    "a folder of another kind": "is not an abm explore",
    "a file, not a folder": "is a file, not a folder",
}


@pytest.mark.parametrize("case", CASES)
def test_a_corrupt_empty_or_foreign_folder_is_one_line_naming_the_file(tmp_path, case):
    named = _make(tmp_path / "f", case)
    calibration = tmp_path / "f" / "c"
    folder = calibration if calibration.is_dir() else tmp_path / "f"
    proc = abm("discover", str(folder))
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    assert proc.stderr.count("\n") == 1 and proc.stderr.startswith("abm: error: "), proc.stderr
    assert CASES[case] in proc.stderr
    assert str(named) in proc.stderr
    assert not (folder / "discover_boxes.csv").exists()


# -- what is found -------------------------------------------------------------------------


def test_no_phantom_box_once_the_cases_of_interest_are_boxed(tmp_path):
    """The one reading of interest is boxed first; no second box of coverage 0 and density 0
    is written to the trade-off (the figure is drawn from the same table)."""
    folder = write_explore(tmp_path / "ex")
    res = run_discover(folder, boxes=3)
    assert res.boxes_found == [1]
    on_disk = pd.read_csv(folder / "discover_tradeoff.csv")
    assert set(on_disk.box) == {1} and set(res.tradeoff.box) == {1}
    assert not ((on_disk.coverage == 0) & (on_disk.density == 0)).any()


def test_a_calibration_folder_is_read_without_running_pyabc(tmp_path):
    folder = write_calibration(tmp_path / "cal")
    res = run_discover(folder)
    assert res.kind == "calibrate" and res.condition == "`p_time` >= 0.05"
    assert res.n_cases == 40 and res.n_interest > 0
    box = res.boxes.set_index("parameter")
    assert box.loc["reading", "values"] == "reading 9"
    assert box.loc["eta", "high"] == pytest.approx(0.3, abs=0.1)


@pytest.fixture(scope="module")
def sensitivity_folder(tmp_path_factory) -> Path:
    """A Morris analysis of the linear model y = 4 a + b (16 runs, serial)."""
    out = tmp_path_factory.mktemp("sa") / "sa"
    factors = [parse_factor("a=0:1"), parse_factor("b=0:1")]
    run_sensitivity("explore_models:LinearModel", "morris", factors, out, samples=4, seed=1,
                    engine="serial", progress=False)  # fmt: skip
    return out


def _copy(folder: Path, to: Path) -> Path:
    import shutil

    shutil.copytree(folder, to)
    return to


def test_a_sensitivity_folder_needs_a_condition_and_finds_the_box_of_a(
    tmp_path, capsys, sensitivity_folder
):
    folder = _copy(sensitivity_folder, tmp_path / "sa")
    assert main(["discover", str(folder)]) == 2
    assert "scores no tables: give --condition" in capsys.readouterr().err
    res = run_discover(folder, condition="y > 2.5")
    box = res.boxes.set_index("parameter")
    assert res.kind == "sensitivity" and res.n_cases == 16
    assert box.loc["a", "low"] == pytest.approx(0.5, abs=0.2)


def test_a_sensitivity_folder_with_a_fifo_or_damaged_chunks_is_one_line(
    tmp_path, sensitivity_folder
):
    fifo = _copy(sensitivity_folder, tmp_path / "fifo")
    os.mkfifo(fifo / "runs" / "extra.parquet")
    proc = abm("discover", str(fifo), "--condition", "y > 2.5")
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert f"{fifo / 'runs' / 'extra.parquet'}' is a FIFO, not a file" in proc.stderr
    damaged = _copy(sensitivity_folder, tmp_path / "damaged")
    for chunk in (damaged / "runs").rglob("*.parquet"):
        chunk.write_bytes(b"not parquet")
    proc = abm("discover", str(damaged), "--condition", "y > 2.5")
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert "holds no finished run" in proc.stderr and "damaged" in proc.stderr


def test_one_case_is_refused_before_prim(tmp_path):
    folder = write_explore(tmp_path / "ex", explore_table().iloc[-1:])
    with pytest.raises(ValueError, match="holds 1 case"):
        run_discover(folder)
    assert not (folder / "discover_boxes.csv").exists()


def test_a_folder_a_study_is_writing_is_refused_and_read_once_it_is_done(tmp_path):
    # a calibration still storing simulations/ would give another box: discover waits for
    # no one and reads nothing while another command holds the folder
    from abm.discover import run_discover
    from abm.lock import folder_lock

    folder = write_calibration(tmp_path / "cal")
    with folder_lock(folder, "calibration"):
        before = sorted(p.name for p in folder.iterdir())
        with pytest.raises(ValueError, match="another calibration is writing"):
            run_discover(folder)
        assert sorted(p.name for p in folder.iterdir()) == before
    assert run_discover(folder).n_cases > 0
