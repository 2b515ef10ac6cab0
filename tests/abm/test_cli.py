"""The `abm` command line: runs, data files, one-line errors with exit code 2."""

import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from abm.cli import main
from abm.params import parse_param, parse_sweep_param


def abm(*args):
    exe = shutil.which("abm", path=str(Path(sys.executable).parent))
    return subprocess.run([exe, *args], capture_output=True, text=True, timeout=120)


def test_run_prints_a_summary(capsys):
    code = main(["run", "zero-sum", "--param", "eta=1", "--param", "n_iterations=200",
                 "--param", "update_order=beliefs-first", "--seed", "4"])  # fmt: skip
    out = capsys.readouterr().out
    assert code == 0
    assert "zero-sum: 200 steps (seed 4)" in out
    assert "exploitability" in out and "mean_payoff_b" in out


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_run_writes_collected_data(tmp_path, suffix, capsys):
    out = tmp_path / f"zs{suffix}"
    assert main(["run", "zero-sum", "-p", "n_iterations=50", "--seed", "1", "--out", str(out)]) == 0
    df = pd.read_csv(out) if suffix == ".csv" else pd.read_parquet(out)
    assert len(df) == 51  # iteration 0, then 50 iterations
    assert {"payoff_b", "exploitability", "q_A1", "freq_B6"} <= set(df.columns)


def test_same_seed_same_output_from_the_command_line(tmp_path):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    for path in (a, b):
        assert (
            abm(
                "run", "zero-sum", "-p", "n_iterations=100", "--seed", "9", "--out", str(path)
            ).returncode
            == 0
        )
    assert a.read_text() == b.read_text()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["run", "no-such"], "scenario must be one of"),
        (["run", "zero-sum", "-p", "colour=red"], "has no parameter 'colour'"),
        (["run", "zero-sum", "-p", "eta=2"], r"eta must be in (0, 1]; got 2.0"),
        (
            [
                "run",
                "zero-sum",
                "-p",
                "payoff=[[1, -1], [-1, 1]]",
                "-p",
                "mapping_a=[[1, 2], [2, 4]]",
            ],
            "mapping_a must have full row rank 2",
        ),
        (["run", "zero-sum", "-p", "=3"], "--param must look like name=value"),
        (
            ["run", "zero-sum", "--steps", "0"],
            "argument --steps/--max-steps: must be in [1, 100000000]; got 0",
        ),
        (["run", "zero-sum", "--out", "x.txt"], "--out must end in .csv or .parquet"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(args, message):
    result = abm(*args)
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], result.stderr


def test_list_shows_scenarios(capsys):
    assert main(["list"]) == 0
    assert "zero-sum: ZeroSumGameModel(" in capsys.readouterr().out


def test_reproduce_quick_zero_sum_section(tmp_path, capsys):
    assert main(["reproduce", "--quick", "--only", "zero-sum", "--out", str(tmp_path),
                 "--no-progress"]) == 0  # fmt: skip
    text = (tmp_path / "report.md").read_text()
    assert "Table 2" in text and "Table 3" in text and "| reproduced |" in text
    assert "| differs |" in text  # the literal reading does not give Table 3
    assert (tmp_path / "zero_sum_exploitability.png").stat().st_size > 10_000


def test_param_values():
    assert parse_param("eta=0.1") == ("eta", 0.1)
    assert parse_param("shot_model=eq47") == ("shot_model", "eq47")
    assert parse_param("payoff=[[1, -1], [-1, 1]]") == ("payoff", [[1, -1], [-1, 1]])
    assert parse_param("carry_traits=False") == ("carry_traits", False)
    assert parse_sweep_param("n=0:3") == ("n", [0, 1, 2, 3])
    assert parse_sweep_param("n=0:10:5") == ("n", [0, 5, 10])
    assert parse_sweep_param("eta=0.01,0.1") == ("eta", [0.01, 0.1])
    assert parse_sweep_param("m=eq46,eq47") == ("m", ["eq46", "eq47"])
    assert parse_sweep_param("n=20") == ("n", [20])
    with pytest.raises(ValueError, match="empty"):
        parse_sweep_param("n=5:1")


# ------------------------------------------------------------------------- outputs first


@pytest.mark.parametrize(
    ("target", "message"),
    [
        ("dir.csv", "is a folder, not a file"),
        ("file.csv/out.csv", "is a file, not a folder"),
        ("old.csv", "exists; give --overwrite to replace it"),
        ("old_agents.parquet", "exists; give --overwrite"),
    ],
)
def test_run_checks_its_output_before_running(tmp_path, capsys, target, message):
    (tmp_path / "dir.csv").mkdir()
    (tmp_path / "file.csv").write_text("x\n")
    (tmp_path / "old.csv").write_text("keep me\n")
    (tmp_path / "old_agents.parquet").write_text("keep me\n")
    out = tmp_path / target
    if target == "old_agents.parquet":
        out = tmp_path / "old.parquet"
    start = time.perf_counter()
    # 10**7 iterations would take minutes: the refusal comes before any of them
    code = main(["run", "zero-sum", "-p", "n_iterations=10000000", "--out", str(out)])
    assert time.perf_counter() - start < 10
    err = capsys.readouterr().err
    assert code == 2 and message in err and err.count("\n") == 1
    assert (tmp_path / "old.csv").read_text() == "keep me\n"


def test_run_overwrites_only_when_asked(tmp_path, capsys):
    out = tmp_path / "zs.csv"
    out.write_text("old\n")
    assert main(["run", "zero-sum", "-p", "n_iterations=5", "--out", str(out), "--overwrite"]) == 0
    assert len(pd.read_csv(out)) == 6  # iterations 0 (the start) to 5


def test_a_run_without_seed_draws_prints_and_stores_it(tmp_path, capsys):
    out = tmp_path / "zs.parquet"
    assert main(["run", "zero-sum", "-p", "n_iterations=20", "--out", str(out)]) == 0
    printed = int(re.search(r"\(seed (\d+)\)", capsys.readouterr().out).group(1))
    stored = pd.read_parquet(out)
    assert (stored["seed"] == printed).all()
    again = tmp_path / "again.parquet"
    assert main(["run", "zero-sum", "-p", "n_iterations=20", "--seed", str(printed),
                 "--out", str(again)]) == 0  # fmt: skip
    pd.testing.assert_frame_equal(pd.read_parquet(again), stored)


def test_sweep_out_problems_are_one_line(tmp_path, capsys):
    (tmp_path / "f").write_text("x\n")
    for out, message in [(tmp_path / "f", "is a file"), (tmp_path / "f" / "sub", "is a file")]:
        code = main(["sweep", "zero-sum", "-p", "n_iterations=5", "--out", str(out)])
        err = capsys.readouterr().err
        assert code == 2 and message in err and err.count("\n") == 1


# ------------------------------------------------------------------------- naming models


def test_list_and_help_say_what_a_plain_mesa_model_gets(capsys):
    assert main(["list"]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last.startswith("also: package.module:Class, any mesa.Model subclass")
    for command in ("run", "sweep"):
        assert main([command, "--help"]) == 0
        text = " ".join(capsys.readouterr().out.split())
        assert "package.module:Class may name any mesa.Model subclass" in text
        assert "run as mesa.batch_run runs it" in text and "(default 1000)" in text


def test_list_does_not_offer_rng(capsys):
    assert main(["list"]) == 0
    assert "rng=" not in capsys.readouterr().out


@pytest.mark.parametrize("command", ["run", "sweep"])
def test_rng_is_not_a_param(tmp_path, capsys, command):
    code = main([command, "zero-sum", "-p", "rng=3", "--out", str(tmp_path / "o")])
    assert code == 2 and "--seed" in capsys.readouterr().err


def test_a_module_class_is_found_in_the_working_directory(tmp_path, monkeypatch, capsys):
    (tmp_path / "my_local_model.py").write_text(
        "from sweep_models import ToyModel\n\nclass Mine(ToyModel):\n    pass\n"
    )
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", [p for p in sys.path if p not in ("", str(tmp_path))])
    assert main(["run", "my_local_model:Mine", "--seed", "2"]) == 0
    assert "my_local_model:Mine: 5 steps (seed 2)" in capsys.readouterr().out
    assert sys.path[-1] == str(tmp_path)  # appended: installed packages win
    out = tmp_path / "sw"
    argv = ["sweep", "my_local_model:Mine", "-p", "x=0:3", "--out", str(out), "--workers", "2"]
    assert main([*argv, "--no-progress"]) == 0  # the workers find it too
    from abm.sweep import Sweep, read_results

    assert len(read_results(out)) == 4
    assert Sweep("my_local_model:Mine", {"x": [0, 1, 2, 3]}).model_cls.__name__ == "Mine"


def test_sweep_stores_agent_frames_when_asked(tmp_path, capsys):
    from abm.sweep import read_agents, read_steps

    out = tmp_path / "o"
    args = ["sweep", "sweep_models:ToyModel", "-p", "x=0:1", "-p", "n_agents=2", "--out", str(out)]
    assert main([*args, "--engine", "serial", "--collect-agents", "--no-progress"]) == 0
    agents = read_agents(out)
    assert len(agents) == 2 * 6 * 2  # runs x collect() calls x agents
    assert {"run_id", "Step", "AgentID", "value"} <= set(agents.columns)
    assert read_steps(out).empty  # model frames only with --collect-steps


def test_a_closed_pipe_ends_quietly():
    # `abm run ... | head -1`: the reader goes away; no BrokenPipeError traceback. The
    # read end is closed before the child (a fresh Python) writes, so every write fails.
    import subprocess
    import sys

    proc = subprocess.Popen(
        [sys.executable, "-m", "abm.cli", "run", "zero-sum", "-p", "n_iterations=50"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    proc.stdout.close()
    err = proc.stderr.read()
    assert proc.wait(timeout=120) == 0
    assert "Traceback" not in err and "BrokenPipe" not in err, err


# ------------------------------------------------------------------------- every size bounded


@pytest.mark.parametrize(
    ("scenario", "param", "message"),
    [
        ("foraging", "n_steps=1e12", "n_steps must be an integer in [1, 100000]"),
        ("foraging", "n_robots=1e6", "n_robots must be an integer in [1, 10000]"),
        ("foraging", "width=1e5", "width must be an integer in [3, 500]"),
        ("foraging", "height=1e5", "height must be an integer in [3, 500]"),
        ("foraging", "hazard_size=1e5", "hazard_size must be an integer in [0, 20]"),
        ("tracking", "n_robots=1e6", "n_robots must be an integer in [1, 10000]"),
        ("tracking", "max_seconds=1e12", "max_seconds must be an integer in [1, 10000000]"),
        ("tracking", "collect_every=1e12", "collect_every must be an integer in [0, 10000000]"),
        ("leaving-room", "n_games=1e12", "n_games must be an integer in [1, 1000000]"),
        ("leaving-room", "max_seconds=1e12", "max_seconds must be an integer in [1, 1000000]"),
        ("zero-sum", "n_iterations=1e12", "n_iterations must be an integer in [1, 100000000]"),
        ("zero-sum", "collect_every=1e12", "collect_every must be an integer in [1, 100000000]"),
    ],
)
def test_every_size_of_every_model_has_an_upper_bound(capsys, scenario, param, message):
    start = time.perf_counter()
    assert main(["run", scenario, "-p", param, "--seed", "1"]) == 2
    assert time.perf_counter() - start < 10  # refused, not run
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err


# ------------------------------------------------------------------------- rng, once for all


@pytest.mark.parametrize("scenario", ["zero-sum", "leaving-room", "tracking", "foraging"])
@pytest.mark.parametrize("rng", ["abc", 1.5, -1, 2**63, True, [1, 2]])
def test_every_model_refuses_a_bad_rng_in_one_line(scenario, rng):
    from abm.scenarios import load_scenario

    with pytest.raises(ValueError) as info:
        load_scenario(scenario)(rng=rng)
    text = str(info.value)
    assert "\n" not in text and text.startswith("rng must be None, an integer in [0, 2**63 - 1]")
    assert text.endswith(f"; got {rng!r}")


@pytest.mark.parametrize(
    "rng", [None, 0, 2**63 - 1, "numpy-int", "generator", "bit-generator", "seed-sequence"]
)
def test_models_take_every_rng_they_took_before(rng):
    import numpy as np

    from models.zero_sum import ZeroSumGameModel

    value = {
        "numpy-int": np.int64(7),
        "generator": np.random.default_rng(7),
        "bit-generator": np.random.PCG64(7),
        "seed-sequence": np.random.SeedSequence(7),
    }.get(rng, rng)
    model = ZeroSumGameModel(n_iterations=5, rng=value)
    assert model.run()["exploitability"] >= 0
    if rng == "numpy-int":  # the same run as the Python int
        assert model.metrics() == ZeroSumGameModel(n_iterations=5, rng=7).run()


# ------------------------------------------------------------------------- a user's module


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ("import sys\nsys.exit(0)\n", "the module called sys.exit(0) while being imported"),
        ("raise SystemExit('bye')\n", "the module called sys.exit('bye') while being imported"),
        ("exit()\n", "the module called sys.exit(None) while being imported"),
        ("1 / 0\n", "ZeroDivisionError: division by zero"),
    ],
)
@pytest.mark.parametrize("command", ["run", "sweep", "sensitivity"])
def test_a_module_that_exits_or_raises_on_import_is_one_line_and_exit_2(
    tmp_path, monkeypatch, capsys, body, message, command
):
    name = f"leaves_{command}_{abs(hash(body))}"
    (tmp_path / f"{name}.py").write_text(body)
    monkeypatch.chdir(tmp_path)
    argv = {
        "run": ["run", f"{name}:M"],
        "sweep": ["sweep", f"{name}:M", "--out", "o", "--engine", "serial"],
        "sensitivity": ["sensitivity", f"{name}:M", "--method", "morris", "-p", "a=0:1",
                        "-p", "b=0:1", "--samples", "4", "--out", "o"],
    }[command]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"cannot import the model '{name}:M'" in err
    assert message in err, err
    assert not (tmp_path / "o").exists()


# ------------------------------------------------------------------------- reproduce --out


@pytest.mark.parametrize(
    ("target", "message"),
    [
        ("/proc/abm-report", "cannot be written: No such file or directory"),
        ("{tmp}/file.txt", "is a file, not a folder"),
        ("{tmp}/file.txt/sub", "is a file, not a folder"),
    ],
)
def test_reproduce_refuses_an_out_it_cannot_write_in_one_line(tmp_path, capsys, target, message):
    (tmp_path / "file.txt").write_text("x\n")
    out = target.replace("{tmp}", str(tmp_path))
    assert main(["reproduce", "--out", out, "--only", "zero-sum", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"--out '{out}'" in err and message in err, err


@pytest.mark.skipif(os.geteuid() == 0, reason="permission bits do not stop root")
def test_reproduce_refuses_a_read_only_out(tmp_path, capsys):
    out = tmp_path / "ro"
    out.mkdir()
    out.chmod(0o555)
    try:
        assert main(["reproduce", "--out", str(out), "--only", "zero-sum"]) == 2
    finally:
        out.chmod(0o755)
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot be written" in err, err
