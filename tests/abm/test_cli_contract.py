"""The command line's contract, whatever is typed: exit code 0, 1 or 2, one line for bad
input, never a traceback, always ending. Hypothesis generates argument lists for every
subcommand, the study commands (explore, sensitivity) included (run in-process, under a
time limit); a few cases run as real processes."""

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
    "explore": ["--seed", "--out", "-r", "--top", "--engine", "--workers", "--retry-failed",
                "--overwrite"],
    "sensitivity": ["-p", "--set", "--set", "--metric", "--metric", "--levels", "--seed",
                    "--out", "-r", "--engine", "--workers", "--retry-failed", "--overwrite"],
    "search": ["-p", "--log", "--seed", "--out", "--engine", "--workers", "--retry-failed",
               "--repeats", "--patience"],
}  # fmt: skip
#: a search's scenario: the test model with a known answer (tests/abm/search_models.py)
SEARCHED = "search_models:ChoiceModel"
#: The study commands' own values: factors (NAME=LOW:HIGH), fixed values, metrics. None
#: of them makes a run long (the toy model's n_steps has no upper bound of its own).
FACTORS = ["x=0:3", "n_agents=1:3", "n_steps=1:3", "x=3:0", "x=a:b", "x=0:nan", "x", "=0:1",
           "bogus=0:1", "seed=0:1", "x.y=0:1", "x=-1e308:1e308", "n_agents=0:2",
           "a.b.c=0:1"]  # fmt: skip
SETS = ["x=1", "n_steps=2", "n_steps=0", "n_agents=2.5", "fail_on=1", "bogus=1", "rng=3",
        "=", "x", "x=[[[", "x=\x00", "fail_on=[1]"]  # fmt: skip
METRICS = ["total", "uniform", "metric_n_agents", "status", "seed", "x", "nosuch", ""]
STUDY_SCENARIOS = [TOY, "zero-sum", "no-such", "no_module:X", ":", ""]


@st.composite
def argv(draw, tmp: Path) -> list[str]:
    """An argument list: mostly a subcommand's own options with good and bad values."""
    pick = st.sampled_from
    command = draw(pick([*OPTIONS, *OPTIONS, "bogus", ""]))
    args = [command] if command else []
    if command in ("run", "sweep", "viz") and draw(st.integers(0, 9)):
        args.append(draw(pick(SCENARIOS)))
    if command in ("explore", "sensitivity") and draw(st.integers(0, 9)):
        good = "zero-sum" if command == "explore" else TOY
        args.append(draw(pick([good, good, good, *STUDY_SCENARIOS])))
    if command == "search" and draw(st.integers(0, 9)):
        args.append(draw(pick([SEARCHED, SEARCHED, SEARCHED, *STUDY_SCENARIOS])))
    if command in ("sweep", "explore", "sensitivity", "search") and draw(st.integers(0, 9)):
        args += ["--out", _out(tmp, draw(pick(["dir", "s1", "s2", "s2", *OUTS])))]
    if command == "sensitivity":  # the required options, mostly good
        if draw(st.integers(0, 9)):
            args += ["--method", draw(pick(["morris", "morris", "sobol", "fast", ""]))]
        if draw(st.integers(0, 2)):
            args += ["-p", "x=0:3", "-p", "n_agents=1:3"]
        for _ in range(draw(st.integers(0, 2))):
            args += ["-p", draw(pick(FACTORS))]
        if draw(st.integers(0, 9)):
            args += ["--samples", draw(pick(["2", "4", "2", "4", "3", "1", "0", "1e9", "x"]))]
    names = OPTIONS.get(command, []) + ["--bogus", "--help"] * (draw(st.integers(0, 9)) == 0)
    for _ in range(draw(st.integers(0, 4)) if names else 0):
        option = draw(pick(names))
        value = {
            "-p": pick(
                FACTORS
                if command == "sensitivity"
                else ["k=0:1", "k=0.1:1", *FACTORS]
                if command == "search"
                else PARAMS
            ),
            "--log": pick(["k", "x", ""]),
            "--repeats": pick(["1", "2", "0", "x"]),
            "--patience": pick(["1", "0", "x"]),
            "--set": pick(SETS),
            "--metric": pick(METRICS),
            "--levels": pick(["2", "4", "1", "101", "x"]),
            "--top": pick(["1", "0", "x"]),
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
    elif command == "explore":
        args += ["--quick", "-r", "1", "--engine", "serial", "--no-progress"]
    elif command == "sensitivity":
        args += ["--engine", "serial", "--no-progress"]
    elif command == "search":
        args += ["--budget", "2", "--max-missions", "2", "--min-missions", "1", "--objectives",
                 "combined", "--engine", "serial", "--no-progress"]  # fmt: skip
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
        ["reproduce", "--out", "/proc/abm-out", "--only", "zero-sum"],
        ["reproduce", "--out", "{tmp}/f.csv/x", "--only", "zero-sum"],
        ["explore", "zero-sum", "--quick", "--out", ""],
        [
            "sensitivity",
            TOY,
            "--method",
            "morris",
            "-p",
            "x=0:3",
            "-p",
            "n_agents=1:3",
            "--samples",
            "2",
            "--metric",
            "status",
            "--out",
            "{tmp}/sa",
        ],
        [
            "sensitivity",
            TOY,
            "--method",
            "morris",
            "-p",
            "x=0:3",
            "-p",
            "n_agents=1:3",
            "--samples",
            "2",
            "--set",
            "x",
            "--out",
            "{tmp}/sa",
        ],
    ],
)
def test_real_processes_keep_the_contract(tmp_path, args):
    (tmp_path / "f.csv").write_text("a\n")
    result = abm(*[a.replace("{tmp}", str(tmp_path)) for a in args])
    assert result.returncode in (0, 1, 2)
    assert "Traceback" not in result.stdout + result.stderr
    if result.returncode == 2:
        assert result.stderr.count("\n") == 1, result.stderr
