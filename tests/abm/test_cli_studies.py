"""`abm explore` and `abm sensitivity` from the command line: outputs, resume, bad input."""

from __future__ import annotations

import contextlib
import json
import math
from pathlib import Path
from typing import ClassVar

import pandas as pd
import pytest
from explore_models import LinearModel  # noqa: F401  (importable by the engine)

from abm.cli import main
from abm.explore import ExploreSpec, Target
from abm.model import ScenarioModel
from abm.validation import check_choice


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
    assert "0 run(s) done, 8 already stored, 8 in the sweep; 0 failed" in capsys.readouterr().out


def test_explore_scores_against_a_targets_file(tmp_path, capsys):
    assert main(["explore", "zero-sum", "--quick", "--print-targets"]) == 0
    printed = capsys.readouterr().out
    assert printed.splitlines()[0] == "table,name,value,se"
    assert "Table 3,table3_A1,0.2204," in printed
    mine = tmp_path / "mine.csv"  # our own robots' numbers: two of the spec's names
    mine.write_text("table,name,value,sd,n\nlab,table3_A1,0.25,0.02,4\nlab,table3_B4,0.5,0.04,4\n")
    out = tmp_path / "ex"
    args = ["explore", "zero-sum", "--quick", "-r", "2", "--seed", "3", "--out", str(out),
            "--engine", "serial", "--no-progress", "--targets", str(mine)]  # fmt: skip
    assert main(args) == 0
    table = pd.read_csv(out / "explore.csv")
    assert {"chi2_lab", "dof_lab", "p_lab", "verdict_lab"} <= set(table.columns)
    assert (table["dof_lab"] == 2).all() and "p_table_3" not in table.columns
    assert "verdict_lab" in capsys.readouterr().out


def test_a_bad_targets_file_is_one_line_and_exit_2_before_any_run(tmp_path, capsys):
    bad = {
        "unknown.csv": "table,name,value,se\nT,table3_A9,0.2,0.01\n",
        "zero.csv": "table,name,value,se\nT,table3_A1,0.2,0\n",
        "columns.csv": "table,name,value\nT,table3_A1,0.2\n",
    }
    for name, text in [*bad.items(), ("missing.csv", None)]:
        path = tmp_path / name
        if text is not None:
            path.write_text(text)
        out = tmp_path / f"out-{name}"
        code = main(["explore", "zero-sum", "--quick", "--out", str(out), "--targets", str(path)])
        err = capsys.readouterr().err
        assert code == 2 and err.count("\n") == 1 and "targets file" in err, (name, err)
        assert not out.exists()  # nothing ran, no folder made


def test_sensitivity_from_the_command_line(tmp_path, capsys):
    out = tmp_path / "sa"
    code = main(
        ["sensitivity", "explore_models:LinearModel", "--method", "morris",
         "-p", "a=0:1", "-p", "b=0:1", "-p", "settings.c=0:0.5", "--set", "noise=0",
         "--samples", "4", "--seed", "1", "--out", str(out), "--engine", "serial",
         "--no-progress"]
    )  # fmt: skip
    assert code == 0
    captured = capsys.readouterr()
    text = captured.out
    assert "y: mu_star a 4" in text  # y = 4 a + b + c: a's elementary effect is exactly 4
    assert "    y: a (mu* 4 +- " in text and "the null factor's), then b (mu* 1 +- " in text
    assert captured.err == (  # 4 trajectories: below the calibrated size, one line
        "abm sensitivity: warning: 4 trajectories is below the 10 at which above_noise is "
        "calibrated (a factor that only shifts the random stream is above noise in at most "
        "5 % of analyses): treat above_noise and any factor named as indicative\n"
    )
    assert "4 x 4 common seeds" not in text and "points x 1 common seeds" in text
    idx = pd.read_csv(out / "indices.csv")
    assert set(idx.parameter) == {"a", "b", "settings.c", "(null)"}
    assert not idx.above_noise[idx.parameter == "(null)"].any()
    assert json.loads((out / "problem.json").read_text())["seeds"] == "common"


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
    assert not list(tmp_path.iterdir())  # a refused command makes no --out folder


def test_the_documented_explore_script_runs_as_pasted(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).parents[2]
    script = root / "examples" / "explore.py"
    guide = root / "docs" / "guide" / "explore.md"  # the explore guide shows this very file
    assert f"```python\n{script.read_text()}```" in guide.read_text()
    proc = subprocess.run(
        [sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=600
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert (tmp_path / "results" / "explore-zs" / "explore.csv").exists()
    idx = pd.read_csv(tmp_path / "results" / "sa-tracking-py" / "indices.csv")
    assert set(idx.parameter) == {"eta", "shot_factor", "(null)"}
    assert "mu_star" in proc.stdout and "best_location_error: " in proc.stdout
    # no metric is undefined at every point: the cohesion measures too (collect_every > 0)
    problem = json.loads((tmp_path / "results" / "sa-tracking-py" / "problem.json").read_text())
    assert not [n for n in problem["skipped"] if "undefined at every" in n], problem["skipped"]
    assert {"nn_distance_mean", "spread_mean"} <= set(idx.metric)


# ------------------------------------------------------------------ stored failures


def _toy_study(command: str, out, flag) -> list[str]:
    """A study of sweep_models:ToyModel whose runs with x == 2 fail while ``flag`` exists."""
    common = ["--seed", "1", "--out", str(out), "--engine", "serial", "--no-progress"]
    if command == "sensitivity":
        return ["sensitivity", "sweep_models:ToyModel", "--method", "morris", "-p", "x=0:3",
                "-p", "n_agents=1:3", "--set", f"fail_flag={str(flag)!r}", "--samples", "4",
                *common]  # fmt: skip
    if command == "search":  # 10 trials of the 4 readings, x = 2 among them
        return ["search", "toy", "--budget", "10", "--max-missions", "2", *common]
    return ["explore", "toy", *common]


def _toy_spec(flag):
    from abm.explore import ExploreSpec, Target

    return ExploreSpec(
        scenario="sweep_models:ToyModel",
        choices={"x": [0, 1, 2, 3]},
        to_params=dict,
        targets=[Target("T", "total", "total", 0.0, 1.0)],
        fixed={"fail_flag": str(flag)},
        replications=2,
    )


@pytest.mark.parametrize("command", ["sensitivity", "explore", "search"])
def test_stored_failures_are_reported_on_every_rerun_until_retried(
    tmp_path, capsys, monkeypatch, command
):
    import abm.explore

    flag = tmp_path / "fail"
    flag.touch()
    monkeypatch.setattr(abm.explore, "load_spec", lambda name, quick=False: _toy_spec(flag))
    args = _toy_study(command, tmp_path / "out", flag)
    assert main(args) == 1
    first = capsys.readouterr().out
    assert " failed (first: run " in first and "toy failure while the flag exists" in first
    assert main(args) == 1  # nothing runs, but the folder holds failures
    again = capsys.readouterr().out.splitlines()[-1]
    assert again.startswith(f"abm {command}: 0 run(s) done, ")
    assert "stored as failed (--retry-failed runs them again)" in again
    assert "(first: run " in again and "toy failure while the flag exists" in again
    flag.unlink()  # the cause is fixed
    assert main([*args, "--retry-failed"]) == 0
    assert "failed run(s) retried" in capsys.readouterr().out
    assert main(args) == 0
    if command == "search":  # each retried trial replaced, not added: still 10 trials
        table = pd.read_csv(tmp_path / "out" / "search.csv")
        assert len(table) == 10 and (table.failed == 0).all() and (table.state == "complete").all()


def test_the_python_calls_count_stored_failures_and_retry_them(tmp_path):
    from abm.explore import run_explore
    from abm.sensitivity import Factor, run_sensitivity

    flag = tmp_path / "fail"
    flag.touch()
    fs = [Factor("x", 0, 3), Factor("n_agents", 1, 3)]
    kw = {"samples": 4, "seed": 1, "fixed": {"fail_flag": str(flag)}, "engine": "serial",
          "progress": False}  # fmt: skip
    sa = lambda **more: run_sensitivity(  # noqa: E731
        "sweep_models:ToyModel", "morris", fs, tmp_path / "sa", **kw, **more
    )
    ex = lambda **more: run_explore(  # noqa: E731
        "", tmp_path / "ex", spec=_toy_spec(flag), engine="serial", progress=False, **more
    )
    for study in (sa, ex):
        first = study().failed
        assert first > 0
        second = study()
        assert second.failed == first and second.summary.ran == 0
        assert "toy failure" in second.summary.first_error
    flag.unlink()
    for study in (sa, ex):
        assert study(retry_failed=True).failed == 0
        assert study().summary.ok


# ------------------------------------------------------------------ checked before any run


@pytest.mark.parametrize(
    ("metric", "message"),
    [
        ("status", "'status' is a column the sweep keeps for every run"),
        ("seed", "'seed' is a column the sweep keeps for every run"),
        ("wall_time", "'wall_time' is a column the sweep keeps"),
        ("x", "'x' is a parameter of ToyModel, not a metric"),
        (
            "n_agents",
            "'n_agents' is a parameter of ToyModel, not a metric; its metric "
            "'n_agents' is stored as 'metric_n_agents'",
        ),
        ("nosuch", "'nosuch' is not a metric of ToyModel; its numeric metrics: total, "),
    ],
)
def test_metric_names_are_checked_before_any_run(tmp_path, capsys, metric, message):
    out = tmp_path / "sa"
    args = ["sensitivity", "sweep_models:ToyModel", "--method", "morris", "-p", "x=0:3",
            "-p", "n_steps=1:3", "--samples", "4", "--metric", metric, "--out", str(out),
            "--engine", "serial", "--no-progress"]  # fmt: skip
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"--metric {message}" in err, err
    assert not out.exists()  # nothing ran, no folder made


def test_a_non_numeric_metric_is_refused_before_any_run(tmp_path, capsys):
    out = tmp_path / "sa"
    args = ["sensitivity", "explore_models:LinearModel", "--method", "morris", "-p", "a=0:1",
            "-p", "b=0:1", "--samples", "4", "--metric", "label", "--out", str(out),
            "--engine", "serial", "--no-progress"]  # fmt: skip
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--metric 'label' is not numeric" in err, err
    assert not out.exists()


@pytest.mark.parametrize("command", ["explore", "sensitivity"])
def test_an_empty_out_is_refused(tmp_path, capsys, command):
    args = {
        "explore": ["explore", "zero-sum", "--quick", "--out", ""],
        "sensitivity": ["sensitivity", "zero-sum", "--method", "morris", "-p", "eta=0.1:1",
                        "-p", "n_iterations=10:100", "--samples", "4", "--out", ""],
    }[command]  # fmt: skip
    with contextlib.chdir(tmp_path):
        assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--out: must be a path; got ''" in err, err
    assert not list(tmp_path.iterdir())  # nothing written into the working directory


def test_set_errors_name_set(tmp_path, capsys):
    args = ["sensitivity", "zero-sum", "--method", "morris", "-p", "eta=0.1:1",
            "-p", "n_iterations=10:100", "--samples", "4", "--set", "=3",
            "--out", str(tmp_path / "sa")]  # fmt: skip
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--set must look like name=value; got '=3'" in err, err
    assert not (tmp_path / "sa").exists()


# ------------------------------------------------------------------ outputs


def _linear(out, *more: str) -> list[str]:
    return ["sensitivity", "explore_models:LinearModel", "--method", "morris", "-p", "a=0:1",
            "-p", "b=0:1", "--samples", "4", "--seed", "1", "--out", str(out), "--engine",
            "serial", "--no-progress", *more]  # fmt: skip


def test_indices_of_another_analysis_are_replaced_only_with_overwrite(tmp_path, capsys):
    out = tmp_path / "sa"
    assert main(_linear(out)) == 0
    before = (out / "indices.csv").read_text()
    assert main(_linear(out)) == 0  # the same analysis: recomputed from the stored runs
    assert (out / "indices.csv").read_text() == before
    capsys.readouterr()
    assert main(_linear(out, "--metric", "y")) == 2  # another analysis of the same runs
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "holds indices.csv of another analysis: metrics None" in err
    assert "--overwrite" in err and (out / "indices.csv").read_text() == before
    assert main(_linear(out, "--metric", "y", "--overwrite")) == 0
    assert set(pd.read_csv(out / "indices.csv").metric) == {"y"}
    (out / "problem.json").unlink()  # indices.csv of unknown origin
    assert main(_linear(out, "--metric", "y")) == 2
    assert "problem.json is missing or unreadable" in capsys.readouterr().err


def test_a_full_disk_while_writing_indices_is_one_line_and_keeps_the_old_files(
    tmp_path, capsys, monkeypatch
):
    import errno

    from matplotlib.figure import Figure

    out = tmp_path / "sa"
    assert main(_linear(out)) == 0
    old = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    capsys.readouterr()

    def full(self, fname, **kw):
        Path(fname).write_bytes(b"half a png")  # the disk fills up midway
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(Figure, "savefig", full)
    assert main(_linear(out)) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "indices.png" in err and "No space left on device" in err, err
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == old  # no .tmp


def test_no_metric_left_to_analyse_exits_1_and_says_so(tmp_path, capsys):
    assert main(_linear(tmp_path / "sa", "--metric", "constant")) == 1
    captured = capsys.readouterr()
    assert "not analysed: constant (constant)" in captured.out
    assert "no metric could be analysed" in captured.err


def test_explore_races_from_the_command_line_and_says_why_it_stopped(tmp_path, capsys):
    out = tmp_path / "race"
    args = ["explore", "zero-sum", "--quick", "-r", "1", "--seed", "3", "--out", str(out),
            "--engine", "serial", "--no-progress", "--budget", "16"]  # fmt: skip
    assert main(args) == 0
    text = capsys.readouterr().out
    meta = json.loads((out / "explore.json").read_text())
    assert meta["missions"] <= 16 and meta["stopped"] in ("confidence", "budget")
    assert f"8 readings, {meta['missions']} missions in {meta['rounds']} round(s)" in text
    assert f"racing stopped at the {meta['stopped']}" in text
    assert "p_rank1" in text
    assert main([*args[:-1], "7"]) == 2  # below the first round's 8 missions: one line
    err = capsys.readouterr().err
    assert "budget must be an integer in [8, " in err and len(err.strip().splitlines()) == 1


# ------------------------------------------------------------------ one writer, nothing made


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["explore", "zero-sum", "--quick", "-r", "1", "--budget", "3"],
         "budget must be an integer in [8, 100000000]; got 3"),
        (["sensitivity", "explore_models:LinearModel", "--method", "sobol", "-p", "a=0:1",
          "-p", "b=0:1", "--samples", "6"], "power of two"),
        (["sensitivity", "explore_models:LinearModel", "--method", "morris", "-p", "a=0:1",
          "-p", "a=0:1", "--samples", "4"], "each factor may be given once"),
        (["sensitivity", "explore_models:LinearModel", "--method", "morris", "-p", "a=0:1",
          "-p", "b=0:1", "--samples", "4", "--set", "noise=-1"], "noise"),
    ],
)  # fmt: skip
def test_a_refused_study_makes_no_out_folder(tmp_path, capsys, args, message):
    out = tmp_path / "deep" / "out"
    assert main([*args, "--out", str(out), "--engine", "serial", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err
    assert not (tmp_path / "deep").exists()


def test_a_huge_screen_is_refused_by_its_budget_before_it_is_drawn(tmp_path):
    """1,000,000 readings of tracking's space took a minute and 1.4 GB to draw before
    the budget was checked; now the screen's size alone refuses it."""
    import os
    import subprocess
    import sys

    out = tmp_path / "ex"
    root = Path(__file__).resolve().parents[2]
    done = subprocess.run(
        [sys.executable, "-m", "abm.cli", "explore", "tracking", "--screen", "1000000",
         "--budget", "100", "--out", str(out)],
        capture_output=True, text=True, timeout=45, cwd=tmp_path,
        env={**os.environ, "PYTHONPATH": str(root)},
    )  # fmt: skip
    assert done.returncode == 2, done.stderr
    assert done.stderr.count("\n") == 1 and "1000000 readings x 6 condition(s)" in done.stderr
    assert not out.exists()


@pytest.mark.parametrize("command", ["explore", "sensitivity", "search"])
def test_a_folder_another_study_writes_is_refused_in_one_line(tmp_path, capsys, command):
    """One writer per folder, whatever the commands: the refused one names the holder."""
    from abm.lock import folder_lock

    out = tmp_path / "out"
    out.mkdir()
    args = {
        "explore": ["explore", "zero-sum", "--quick", "-r", "1", "--seed", "3"],
        "sensitivity": ["sensitivity", "explore_models:LinearModel", "--method", "morris",
                        "-p", "a=0:1", "-p", "b=0:1", "--samples", "4", "--seed", "1"],
        "search": ["search", "search_models:ChoiceModel", "--budget", "2", "--objectives",
                   "combined", "--seed", "1"],
    }[command]  # fmt: skip
    with folder_lock(out, "calibration"):  # as another process's: flock is per open file
        assert main([*args, "--out", str(out), "--engine", "serial", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err == f"abm: error: another calibration is writing to '{out}'\n"  # the holder
    assert sorted(p.name for p in out.iterdir()) == [".lock"]  # nothing written
    assert main([*args, "--out", str(out), "--engine", "serial", "--no-progress"]) == 0


# ------------------------------------------------------------------ a metric never measured


class GappyModel(ScenarioModel):
    """A reading ``gap`` says how the metric ``w`` comes out: measured (2), NaN, inf or
    a text; ``u`` (1) is always measured."""

    W: ClassVar[dict[str, object]] = {
        "measured": 2.0, "not-a-number": math.nan, "infinite": math.inf, "text": "n/a",
    }  # fmt: skip

    def __init__(self, *, gap="measured", rng=None):
        super().__init__(rng=rng)
        self.gap = check_choice("gap", gap, self.W)

    def step(self):
        self.running = False

    def metrics(self):
        jitter = 0.01 * float(self.rng.normal())
        w = self.W[self.gap]
        return {"u": 1.0 + jitter, "w": w + jitter if isinstance(w, float) else w}

    @classmethod
    def explore_spec(cls, quick: bool = False) -> ExploreSpec:
        return ExploreSpec(
            scenario=cls,
            choices={"gap": list(cls.W)},
            to_params=dict,
            targets=[Target("U", "u", "u", 1.0, 0.1), Target("W", "w", "w", 2.0, 0.1)],
            replications=3,
        )


def test_a_metric_missing_in_every_run_leaves_its_reading_unranked(tmp_path, capsys):
    """NaN, inf or a text in every run of a reading: "unranked" with the reason, counted,
    exit 1 (as for failed runs); never "rejected"."""
    out = tmp_path / "ex"
    args = ["explore", f"{__name__}:GappyModel", "--seed", "1", "--out", str(out),
            "--engine", "serial", "--no-progress"]  # fmt: skip
    assert main(args) == 1
    captured = capsys.readouterr()
    for gap in ("not-a-number", "infinite", "text"):
        reading = list(GappyModel.W).index(gap)
        assert f"reading {reading} unranked: metric w missing in all 3 runs" in captured.err
    assert "1 readings ranked in" in captured.out and ", 3 unranked" in captured.out
    assert "4 readings, 3 unranked (a metric missing in all their runs)" in captured.out
    table = pd.read_csv(out / "explore.csv")
    assert list(table.gap) == ["measured", "not-a-number", "infinite", "text"]
    assert list(table["rank"].fillna(0)) == [1, 0, 0, 0]
    measured, rest = table.iloc[0], table.iloc[1:]
    assert measured.verdict_w == measured.verdict_u == "consistent"
    assert pd.isna(measured.unranked)
    assert set(rest.verdict_w) == {"unranked"} and set(rest.verdict_u) == {"consistent"}
    assert set(rest.unranked) == {"metric w missing in all 3 runs"}
    assert rest.score.isna().all() and rest.p_w.isna().all()
    assert json.loads((out / "explore.json").read_text())["unranked"] == 3
