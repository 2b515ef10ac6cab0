"""The error contract (docs/errors.md): what the user typed is one line and exit code 2; an
exception a model raises is one line naming the model and the step, exit code 1, and the
whole traceback only with ``--traceback`` or ``ABM_TRACEBACK=1``; in a study, such a run is a
failed run whose stored error names the model and the step, and the command's last line the
first error (exit code 1)."""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
from pathlib import Path

import pytest
from error_models import FailingModel

import abm.cli
from abm.cli import main
from abm.errors import ModelError, UsageError
from abm.model import build_model, run_model
from abm.sweep import read_results

HERE = Path(__file__).resolve().parent
ENV = {
    **os.environ,
    "PYTHONPATH": os.pathsep.join(
        filter(None, [str(HERE.parents[1]), str(HERE), os.environ.get("PYTHONPATH")])
    ),
}
ENV.pop("ABM_TRACEBACK", None)
HINT = " (--traceback or ABM_TRACEBACK=1 for the traceback)"

#: what each failure of error_models raises, as Python words it
RAISED = {
    "value": ("ValueError", "invalid literal for int() with base 10: 'twelve'"),
    "key": ("KeyError", "'robot'"),
    "shape": ("ValueError", "operands could not be broadcast together with shapes (3,) (4,)"),
}
STUDY = ["--seed", "1", "--engine", "serial", "--no-progress"]
#: the models whose explore and calibrate runs raise each failure (error_models)
MODELS = [("FailingModel", "value"), ("KeyFailingModel", "key"), ("ShapeFailingModel", "shape")]


@pytest.fixture(autouse=True)
def _no_traceback_asked(monkeypatch):
    monkeypatch.delenv("ABM_TRACEBACK", raising=False)


def _run(*more: str) -> list[str]:
    return ["run", "error_models:FailingModel", "--seed", "1", *more]


@pytest.mark.parametrize("fail", sorted(RAISED))
@pytest.mark.parametrize("at", [1, 4])
def test_run_names_the_model_and_the_step_in_one_line_and_exits_1(capsys, fail, at):
    kind, message = RAISED[fail]
    assert main(_run("-p", f"fail={fail}", "-p", f"at={at}")) == 1
    out, err = capsys.readouterr()
    assert err == f"abm run: FailingModel raised {kind} at step {at}: {message}{HINT}\n"
    assert out == ""  # no summary of a run that did not finish


def test_a_constructor_that_raises_is_named_in_init(capsys):
    assert main(_run("-p", "fail=key", "-p", "at=0")) == 1
    err = capsys.readouterr().err
    assert err == f"abm run: FailingModel raised KeyError in __init__: 'robot'{HINT}\n"


@pytest.mark.parametrize("at", [0, 2])
def test_ctrl_c_inside_an_import_the_model_makes_is_an_interrupt_not_its_error(capsys, at):
    """pybind11 turns a Ctrl+C during its module's import into ImportError("initialization
    failed") caused by the KeyboardInterrupt: the command stops as on any Ctrl+C (one line,
    exit 130), and a Python session gets the KeyboardInterrupt, not a ModelError."""
    assert main(_run("-p", "fail=interrupted-import", "-p", f"at={at}")) == 130
    assert capsys.readouterr().err == "abm: interrupted\n"
    with pytest.raises(KeyboardInterrupt):
        model = build_model(FailingModel, {"fail": "interrupted-import", "at": at}, 1)
        run_model(model)


@pytest.mark.parametrize(
    "where",
    ["before", "after", "environment"],
    ids=["abm --traceback run", "run ... --traceback", "ABM_TRACEBACK=1"],
)
def test_the_traceback_is_shown_when_asked(capsys, monkeypatch, where):
    args = _run("-p", "fail=value", "-p", "at=2")
    if where == "before":
        args = ["--traceback", *args]
    elif where == "after":
        args = [*args, "--traceback"]
    else:
        monkeypatch.setenv("ABM_TRACEBACK", "1")
    assert main(args) == 1
    lines = capsys.readouterr().err.splitlines()
    assert lines[0] == "Traceback (most recent call last):"
    assert 'int("twelve")' in "\n".join(lines)  # the user's line that raised
    assert lines[-2] == "ValueError: invalid literal for int() with base 10: 'twelve'"
    assert lines[-1] == (
        "abm run: FailingModel raised ValueError at step 2: invalid literal for int() with "
        "base 10: 'twelve'"
    )
    assert "ABM_TRACEBACK" not in os.environ or where == "environment"  # put back


def test_abm_traceback_0_shows_none(capsys, monkeypatch):
    monkeypatch.setenv("ABM_TRACEBACK", "0")
    assert main(_run("-p", "fail=key")) == 1
    assert "Traceback" not in capsys.readouterr().err


@pytest.mark.parametrize(
    "param, message",
    [
        (
            "fail=twelve",
            "fail must be one of 'none', 'value', 'key', 'shape', 'interrupted-import'; "
            "got 'twelve'",
        ),
        ("at=-1", "at must be an integer in [0, inf]; got -1"),
        ("robots=3", "FailingModel has no parameter 'robots'"),
    ],
)
@pytest.mark.parametrize("traceback", [False, True])
def test_what_the_user_typed_is_still_one_line_and_exit_2(capsys, param, message, traceback):
    args = _run("-p", param) + (["--traceback"] if traceback else [])
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"abm: error: {message}") and err.count("\n") == 1


def test_a_bug_in_abm_is_one_line_and_exit_1_with_its_traceback_when_asked(capsys, monkeypatch):
    def broken(*args, **kwargs):
        raise KeyError("a bug")

    monkeypatch.setattr(abm.cli.run, "check_parameters", broken)
    assert main(_run()) == 1
    assert capsys.readouterr().err == f"abm run: KeyError: 'a bug'{HINT}\n"
    assert main(["--traceback", *_run()]) == 1
    lines = capsys.readouterr().err.splitlines()
    assert lines[0] == "Traceback (most recent call last):" and "in cmd_run" in "\n".join(lines)
    assert lines[-1] == "abm run: KeyError: 'a bug'"


def test_run_model_raises_a_model_error_with_the_original_as_its_cause():
    model = build_model(FailingModel, {"fail": "shape", "at": 2}, 1)
    with pytest.raises(ModelError) as caught:
        run_model(model)
    exc = caught.value
    assert (exc.model, exc.step, type(exc.error)) == ("FailingModel", 2, ValueError)
    assert exc.__cause__ is exc.error and model.steps == 2
    again = pickle.loads(pickle.dumps(exc))  # crosses to and from worker processes
    assert str(again) == str(exc) and again.step == 2
    with pytest.raises(UsageError, match="at must be"):  # a checked value stays a ValueError
        build_model(FailingModel, {"at": -1}, 1)
    with pytest.raises(ValueError):
        build_model(FailingModel, {"at": -1}, 1)


@pytest.mark.parametrize("fail", sorted(RAISED))
def test_a_sweep_stores_the_failed_runs_naming_the_model_and_the_step(tmp_path, capsys, fail):
    kind, message = RAISED[fail]
    out = tmp_path / "sw"
    args = ["sweep", "error_models:FailingModel", "-p", f"fail={fail},none", "-p", "at=3"]
    assert main([*args, "--out", str(out), *STUDY]) == 1
    stdout, err = capsys.readouterr()
    stored = read_results(out).set_index("fail").error
    line = stored[fail]
    assert line.startswith(f"{kind}: {message} (FailingModel at step 3, error_models.py:")
    assert stored.isna()["none"]
    assert f"1 failed (first: run 0: {line})" in stdout.splitlines()[-1]
    assert "Traceback" not in err


def test_a_sweep_with_traceback_prints_each_failed_run_s_where_it_ran(tmp_path):
    """The processes engine: the workers see the request (ABM_TRACEBACK, set by the
    command for its run), and the command is a real ``abm`` process."""
    args = ["sweep", "error_models:FailingModel", "-p", "fail=key", "-p", "at=1,2"]
    args += ["--out", str(tmp_path / "sw"), "--seed", "1", "--no-progress"]
    proc = subprocess.run(
        [sys.executable, "-m", "abm.cli", "--traceback", *args, "--workers", "1"],
        capture_output=True, text=True, timeout=300, env=ENV,
    )  # fmt: skip
    assert proc.returncode == 1, proc.stderr
    assert proc.stderr.count("Traceback (most recent call last):") == 2
    assert "abm: run 0 failed:" in proc.stderr and "abm: run 1 failed:" in proc.stderr
    assert proc.stderr.count("KeyError: 'robot'") == 2
    last = proc.stdout.splitlines()[-1]
    assert "2 failed (first: run 0: KeyError: 'robot' (FailingModel at step 1," in last
    quiet = subprocess.run(
        [sys.executable, "-m", "abm.cli", *args, "--workers", "1", "--retry-failed"],
        capture_output=True, text=True, timeout=300, env=ENV,
    )  # fmt: skip
    assert quiet.returncode == 1 and quiet.stderr == "", quiet.stderr


@pytest.mark.parametrize("model, fail", MODELS)
def test_explore_stores_the_failed_runs_and_its_last_line_names_the_first(
    tmp_path, capsys, model, fail
):
    kind, message = RAISED[fail]
    out = tmp_path / "ex"
    assert main(["explore", f"error_models:{model}", "--out", str(out), *STUDY]) == 1
    stdout, err = capsys.readouterr()
    runs = read_results(out / "runs").sort_values("run_id")
    assert (runs.status == "error").all() and len(runs) == 2  # readings at=2 and at=3
    for at, line in zip(runs["at"], runs["error"], strict=True):
        assert line.startswith(f"{kind}: {message} ({model} at step {at}, error_models.py:")
    first = runs["error"].iloc[0]
    assert f"2 failed (first: run 0: {first})" in stdout.splitlines()[-1]
    assert "Traceback" not in err


@pytest.mark.parametrize("model, fail", MODELS)
def test_calibrate_stops_in_one_line_when_the_pilot_s_runs_raise(tmp_path, capsys, model, fail):
    args = ["calibrate", f"error_models:{model}", "-p", "a=0.2:0.8", "--out", str(tmp_path)]
    args += ["--population", "2", "--generations", "1", "--pilot", "2", "--missions", "1"]
    assert main([*args, *STUDY]) == 1
    stdout, err = capsys.readouterr()
    kind, message = RAISED[fail]
    assert err.startswith(
        f"abm calibrate: 6 of the pilot's runs failed (first: {kind}: {message} "
        f"({model} at step 2, error_models.py:"
    )  # 2 missions at 3 points of the prior
    assert err.count("\n") == 1 and stdout == ""
    assert not (tmp_path / "abc.db").exists()  # nothing was calibrated


def test_calibrate_counts_the_runs_that_raise_past_the_pilot_and_exits_1(tmp_path, capsys):
    """The model fails only where a > 0.7: the pilot (a = 0.35, 0.5, 0.65) runs, the
    particles drawn there fail (rejected, not NaN weights), and the last line names them."""
    args = ["calibrate", "error_models:EdgeFailingModel", "-p", "a=0.2:0.8"]
    args += ["--out", str(tmp_path), "--population", "4", "--generations", "1"]
    args += ["--pilot", "2", "--missions", "1"]
    assert main([*args, *STUDY]) == 1
    last = capsys.readouterr().out.splitlines()[-1]
    _, message = RAISED["value"]
    assert " run(s) failed (first: ValueError: " + message in last
    assert "(EdgeFailingModel at step 2, error_models.py:" in last
    assert last.startswith("abm calibrate: 1 generations")


@pytest.mark.parametrize(
    "args, message",
    [
        (["sweep", "error_models:FailingModel", "-p", "at=-1,2"],
         "at=-1: at must be an integer in [0, inf]; got -1"),
        (["calibrate", "error_models:FailingModel", "-p", "a=0.2:1.5"],
         "--param a=0.2:1.5: the model refuses a=1.5 (a must be in [0, 1]; got 1.5)"),
        (["explore", "error_models:FailingModel", "--replications", "0"],
         "argument --replications/-r: must be in [1, 1000000]; got 0"),
    ],
)  # fmt: skip
def test_a_study_s_bad_value_is_still_one_line_and_exit_2(tmp_path, capsys, args, message):
    out = tmp_path / "out"
    assert main([*args, "--out", str(out), *STUDY, "--traceback"]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists()  # refused before anything ran
