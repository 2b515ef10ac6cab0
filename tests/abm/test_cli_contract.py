"""The command line's contract, whatever is typed: exit code 0, 1 or 2, one line for bad
input, never a traceback, always ending. Hypothesis generates argument lists for every
subcommand (run in-process, under a time limit); a few cases run as real processes."""

from __future__ import annotations

import contextlib
import io
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from abm.cli import main

HERE = Path(__file__).parent
TOY = "sweep_models:ToyModel"
#: Seconds one in-process command may take before the test fails.
LIMIT = 30

PARAMS = [
    "x=1", "x=1e12", "x=nan", "x=inf", "x=-0.0", "x=[[[", "x=" + "[" * 500, "x=(1,",
    "x='a'", "x=0:3", "x=3:0", "x=0:10**9", "x=0:1000000000000", "x=1,2,,3", "x=\x00",
    "n_steps=2", "n_steps=1e12", "n_steps=2.5", "n_steps=0", "n_steps=True", "n_agents=2,3",
    "bogus=1", "rng=3", "seed=1", "=", "x", "x==1", " x = 2 ", "fail_on=1", "n_steps=2e0",
]  # fmt: skip
SEEDS = ["1", "-1", "abc", "1e3", "99999999999999999999999", "0"]
OUTS = ["dir", "file.txt", "new.csv", "new.parquet", "file.txt/sub", "/proc/abm-out", "", "dir"]
SCENARIOS = [TOY, "zero-sum", "no-such", "no_module:X", "sweep_models:Walker", ":", "a:b:c"]


def _out(tmp: Path, name: str) -> str:
    return name if name.startswith("/") or not name else str(tmp / name)


OPTIONS = {
    "run": ["-p", "-p", "-p", "--seed", "--out", "--overwrite"],
    "sweep": ["-p", "-p", "-p", "--seed", "--out", "-r", "--engine", "--chunk-size",
              "--workers", "--collect-steps", "--collect-agents", "--retry-failed"],
    "viz": ["--port", "--host"],
    "reproduce": ["--out", "--only"],
    "list": [],
}  # fmt: skip


@st.composite
def argv(draw, tmp: Path) -> list[str]:
    """An argument list: mostly a subcommand's own options with good and bad values."""
    pick = st.sampled_from
    command = draw(pick([*OPTIONS, *OPTIONS, "bogus", ""]))
    args = [command] if command else []
    if command in ("run", "sweep", "viz") and draw(st.integers(0, 9)):
        args.append(draw(pick(SCENARIOS)))
    if command == "sweep" and draw(st.integers(0, 9)):
        args += ["--out", _out(tmp, draw(pick(["dir", "s1", "s2", "s2", *OUTS])))]
    names = OPTIONS.get(command, []) + ["--bogus", "--help"] * (draw(st.integers(0, 9)) == 0)
    for _ in range(draw(st.integers(0, 4)) if names else 0):
        option = draw(pick(names))
        value = {
            "-p": pick(PARAMS),
            "--seed": pick(SEEDS),
            "--out": pick(OUTS).map(lambda n: _out(tmp, n)),
            "-r": pick(["0", "1", "2", "1e9", "-3"]),
            "--engine": pick(["serial", "serial", "gpu", ""]),
            "--chunk-size": pick(["0", "1", "x"]),
            "--workers": pick(["0", "1", "10000"]),
            "--port": pick(["0", "70000", "x", "8765"]),
            "--host": pick(["no.such.host.invalid", "10.255.255.1", "::1", "", "127.0.0.1"]),
            "--only": pick(["nosuch", ""]),
        }.get(option)
        args += [option] if value is None else [option, draw(value)]
    # keep every example cheap: short runs, one process, no server
    if command == "run":
        args += ["--steps", "2"]
    elif command == "sweep":
        args += ["--engine", "serial", "--max-steps", "2", "--no-progress"]
    elif command == "viz":
        args += ["--dry-run"]
    elif command == "reproduce":
        args += ["--only", "nosuch"]
    return args


class _Timeout(Exception):
    pass


def _alarm(signum, frame):
    raise _Timeout


def run_in_process(args: list[str], cwd: Path) -> tuple[int, str, str]:
    """``main(args)`` in ``cwd`` (relative paths land there), under the time limit."""
    out, err = io.StringIO(), io.StringIO()
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(LIMIT)
    try:
        with (
            contextlib.chdir(cwd),
            contextlib.redirect_stdout(out),
            contextlib.redirect_stderr(err),
        ):
            code = main(args)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def playground(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("cli")
    (tmp / "dir").mkdir()
    (tmp / "file.txt").write_text("not a folder\n")
    return tmp


@pytest.mark.skipif(not hasattr(signal, "SIGALRM"), reason="the time limit uses SIGALRM")
@settings(max_examples=150, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_any_argument_list_exits_0_1_or_2_without_a_traceback(playground, data):
    args = data.draw(argv(playground))
    code, out, err = run_in_process(args, playground)  # an exception or the time limit fails
    assert code in (0, 1, 2), (args, code, err)
    assert "Traceback" not in out + err
    if code == 2 and "--help" not in args:
        assert err.count("\n") == 1 and "error:" in err, (args, err)


def abm(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    path = os.pathsep.join(filter(None, [str(HERE), os.environ.get("PYTHONPATH")]))
    return subprocess.run(
        [sys.executable, "-m", "abm.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**os.environ, "PYTHONPATH": path},
    )


@pytest.mark.parametrize(
    "args",
    [
        [],
        ["sweep", TOY, "-p", "x=[[[", "--out", "{tmp}/o", "--workers", "2", "--no-progress"],
        ["sweep", TOY, "-p", "n_steps=1e12", "--out", "{tmp}/o"],
        ["run", TOY, "--out", "{tmp}", "--steps", "2"],
        ["run", TOY, "--out", "{tmp}/f.csv/x.csv"],
        ["viz", "zero-sum", "--port", "x"],
    ],
)
def test_real_processes_keep_the_contract(tmp_path, args):
    (tmp_path / "f.csv").write_text("a\n")
    result = abm(*[a.replace("{tmp}", str(tmp_path)) for a in args])
    assert result.returncode in (0, 1, 2)
    assert "Traceback" not in result.stdout + result.stderr
    if result.returncode == 2:
        assert result.stderr.count("\n") == 1, result.stderr
