"""`abm explore` and `abm sensitivity` from the command line: outputs, resume, bad input."""

from __future__ import annotations

import pandas as pd
from explore_models import LinearModel  # noqa: F401  (importable by the engine)

from abm.cli import main


def test_explore_zero_sum_writes_a_ranked_table_and_resumes(tmp_path, capsys):
    out = tmp_path / "ex"
    args = ["explore", "zero-sum", "--quick", "-r", "1", "--seed", "3", "--out", str(out),
            "--engine", "serial", "--no-progress"]  # fmt: skip
    assert main(args) == 0
    first = capsys.readouterr().out
    assert "root seed 3" in first and "explore.csv" in first
    table = pd.read_csv(out / "explore.csv")
    assert len(table) == 8 and list(table["rank"]) == list(range(1, 9))
    assert table["score"].is_monotonic_increasing
    # classic fictitious play (eta = 1) is closer to Table 3 than the stated eta = 0.1
    assert table.iloc[0]["eta"] == 1.0
    assert main([*args[:-1], "--no-progress"]) == 0  # resumes: nothing to run
    assert "8 readings, 8 runs (0 failed)" in capsys.readouterr().out


def test_sensitivity_from_the_command_line(tmp_path, capsys):
    out = tmp_path / "sa"
    code = main(
        ["sensitivity", "explore_models:LinearModel", "--method", "morris",
         "-p", "a=0:1", "-p", "b=0:1", "-p", "settings.c=0:0.5", "--set", "noise=0",
         "--samples", "4", "--seed", "1", "--out", str(out), "--engine", "serial",
         "--no-progress"]
    )  # fmt: skip
    assert code == 0
    text = capsys.readouterr().out
    assert "y: mu_star a 4" in text  # y = 4 a + b + c: a's elementary effect is exactly 4
    idx = pd.read_csv(out / "indices.csv")
    assert set(idx.parameter) == {"a", "b", "settings.c"}


def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys):
    cases = [
        ["explore", "nope", "--out", str(tmp_path / "x")],
        ["sensitivity", "zero-sum", "--method", "fast", "-p", "eta=0.1:1", "-p",
         "n_iterations=10:100", "--samples", "4", "--out", str(tmp_path / "y")],
        ["sensitivity", "zero-sum", "--method", "morris", "-p", "etaa=0.1:1", "-p",
         "n_iterations=10:100", "--samples", "4", "--out", str(tmp_path / "z")],
        ["sensitivity", "zero-sum", "--method", "morris", "-p", "eta=1:0.1",
         "--samples", "4", "--out", str(tmp_path / "w")],
    ]  # fmt: skip
    for argv in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and "Traceback" not in err, err


def test_the_readme_explore_script_runs_as_pasted(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).parents[2]
    script = root / "examples" / "explore.py"
    assert f"```python\n{script.read_text()}```" in (root / "README.md").read_text()
    proc = subprocess.run(
        [sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=600
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert (tmp_path / "results" / "explore-zs" / "explore.csv").exists()
    idx = pd.read_csv(tmp_path / "results" / "sa-tracking-py" / "indices.csv")
    assert set(idx.parameter) == {"eta", "shot_factor"}
    assert "mu_star" in proc.stdout
