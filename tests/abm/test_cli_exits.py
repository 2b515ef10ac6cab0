"""How the ``abm`` command ends (abm.exits): Ctrl+C while it imports is the same one line and
exit code 130 as later, and a model that leaves a non-daemon thread running does not keep
``abm run``, ``sweep`` or ``explore`` alive once their results are written."""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from abm.exits import started_as_command

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
ENV = {
    **os.environ,
    "PYTHONPATH": os.pathsep.join(
        filter(None, [str(ROOT), str(HERE), os.environ.get("PYTHONPATH")])
    ),
}


def _importing(proc: subprocess.Popen, timeout: float = 60) -> None:
    """Wait until ``proc`` runs abm's imports: numpy's core is mapped (abm is the first to
    import numpy, after the interpreter's own start, when Ctrl+C is not abm's to handle)."""
    deadline = time.monotonic() + timeout
    while proc.poll() is None and time.monotonic() < deadline:
        try:
            if "_multiarray_umath" in Path(f"/proc/{proc.pid}/maps").read_text():
                return
        except OSError:
            pass
        time.sleep(0.002)
    raise AssertionError("the command never reached its imports")


def _console_script() -> list[str]:
    script = shutil.which("abm", path=str(Path(sys.executable).parent))
    assert script is not None
    return [sys.executable, script]


@pytest.mark.parametrize("delay", [0.0, 0.05, 0.2, 0.6, 1.5])
@pytest.mark.parametrize("command", ["module", "script"])
def test_ctrl_c_while_the_command_starts_is_one_line_and_130(tmp_path, delay, command):
    """A mission far longer than the delays, so each Ctrl+C lands before the work ends."""
    start = [sys.executable, "-m", "abm.cli"] if command == "module" else _console_script()
    args = ["run", "zero-sum", "-p", "n_iterations=10000000", "--seed", "1"]
    proc = subprocess.Popen(
        [*start, *args, "--out", str(tmp_path / "run.csv")],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV,
    )  # fmt: skip
    try:
        _importing(proc)
        time.sleep(delay)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    assert err.count("\n") == 1 and "interrupted" in err and "Traceback" not in err, err


@pytest.mark.parametrize("command", ["module", "script"])
@pytest.mark.parametrize("model", ["InterruptedInExecModel", "InterruptedInCallbackModel"])
def test_ctrl_c_caught_where_python_cannot_raise_it_is_still_the_one_line_and_130(command, model):
    """Two places an interrupt does not simply propagate: CPython 3.12 marks one that ends a
    string ``exec`` as unhandled even once the command caught it (``python -m`` would then
    die by SIGINT at exit: abm.exits.finish), and one raised in a ctypes callback (where a
    press lands while numba compiles or loads its cache) is printed as "Exception ignored
    ... Traceback" and lost (abm.exits._unraisable). Both: the one line and exit 130."""
    start = [sys.executable, "-m", "abm.cli"] if command == "module" else _console_script()
    proc = subprocess.run(
        [*start, "run", f"thread_models:{model}", "--seed", "1"],
        capture_output=True, text=True, timeout=180, env=ENV,
    )  # fmt: skip
    assert proc.returncode == 130, proc.stderr
    assert proc.stderr == "abm: interrupted\n"


def test_ctrl_c_as_the_command_ends_is_its_exit_code_or_130(tmp_path):
    """Ctrl+C at any moment of a short command, its last steps and Python's exit included:
    the exit code is the work's (0) or 130, never a death by SIGINT, and at most one line."""
    codes = []
    for i, delay in enumerate([0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0]):
        proc = subprocess.Popen(
            [sys.executable, "-m", "abm.cli", "run", "zero-sum", "--seed", "1",
             "--out", str(tmp_path / f"run{i}.csv")],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV,
        )  # fmt: skip
        try:
            _importing(proc)
            time.sleep(delay)
            with contextlib.suppress(ProcessLookupError):
                proc.send_signal(signal.SIGINT)
            _, err = proc.communicate(timeout=60)
        finally:
            proc.kill()
        assert proc.returncode in (0, 130), (delay, proc.returncode, err)
        assert err.count("\n") <= 1 and "Traceback" not in err, err
        codes.append(proc.returncode)
    assert 130 in codes  # the early presses land in the work


@pytest.mark.parametrize(
    "orig_argv, expected",
    [
        (["python", "-m", "abm.cli", "run"], True),
        (["python", "-X", "importtime", "-m", "abm.cli"], True),
        (["python", "-mabm.cli"], True),
        (["python", "-m", "abm", "sweep"], True),
        (["python", "-mabm"], True),
        (["python", "-m", "abm.warmup"], False),
        (["/venv/bin/python", "/venv/bin/abm", "explore"], True),
        (["python", "-m", "pytest", "tests"], False),
        (["python", "-c", "from multiprocessing.spawn import spawn_main"], False),
        (["python", "notebook.py"], False),
        (["python"], False),
    ],
)
def test_only_the_command_handles_ctrl_c_at_start(monkeypatch, orig_argv, expected):
    monkeypatch.setattr(sys, "orig_argv", orig_argv)
    monkeypatch.setattr(sys, "argv", ["/venv/bin/abm"])  # a spawned worker's: not used
    assert started_as_command() is expected


def abm(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "abm.cli", *args],
        capture_output=True, text=True, timeout=180, env=ENV,
    )  # fmt: skip


def _left_one_line(proc: subprocess.CompletedProcess) -> None:
    assert proc.returncode == 0, proc.stderr
    lines = [line for line in proc.stderr.splitlines() if "thread(s) running" in line]
    assert len(lines) == 1 and "left-by-the-model" in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr


def test_run_exits_past_a_models_thread():
    proc = abm("run", "thread_models:ThreadModel", "--seed", "1")
    _left_one_line(proc)
    assert "1 steps (seed 1)" in proc.stdout


def test_a_traceback_still_exits_past_a_models_thread(tmp_path):
    """The model's step raises KeyError: one line naming it and exit code 1 (the traceback
    with --traceback, docs/errors.md), not a process waiting for the thread."""
    proc = abm("run", "thread_models:ThreadModel", "--seed", "1", "-p", "fail=True")
    assert proc.returncode == 1
    assert "KeyError" in proc.stderr and "left-by-the-model" in proc.stderr


@pytest.mark.parametrize("engine", ["serial", "processes"])
def test_explore_exits_past_a_models_thread_once_its_results_are_written(tmp_path, engine):
    out = tmp_path / "ex"
    proc = abm(
        "explore", "thread_models:ThreadModel", "--out", str(out), "--engine", engine,
        "--workers", "2", "--no-progress", "--seed", "1",
    )  # fmt: skip
    _left_one_line(proc)
    table = pd.read_csv(out / "explore.csv")
    assert list(table["a"]) == [0.5, 0.2]  # the reading that gives y = 0.5 ranks first


def test_sweep_on_the_processes_engine_exits_past_a_models_thread(tmp_path):
    from abm.sweep import read_results

    out = tmp_path / "sw"
    proc = abm(
        "sweep", "thread_models:ThreadModel", "-p", "a=0.1,0.2", "--out", str(out),
        "--workers", "2", "--no-progress", "--seed", "1",
    )  # fmt: skip
    _left_one_line(proc)
    assert len(read_results(out)) == 2
