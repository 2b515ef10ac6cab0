"""The `abm` command line: runs, data files, one-line errors with exit code 2."""

import shutil
import subprocess
import sys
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
        (["run", "zero-sum", "--steps", "0"], "argument --steps: must be in [1, 100000000]; got 0"),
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
