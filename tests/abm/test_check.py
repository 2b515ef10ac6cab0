"""abm check: simulation-based calibration of the explorer on a model whose exact answer is
known (tests/abm/check_models.py), and one smoke run on the room model."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
from check_models import AVERAGED, AveragedNormalModel, NormalModel  # noqa: F401
from scipy.stats import beta, binom

from abm.check import CHECK_CSV, ExploreCheck, clopper_pearson, read_check, run_check
from abm.cli import main

MODEL = "check_models:NormalModel"
ROOT = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), str(Path(__file__).parent)])}


def _check(out: Path, engine: str = "serial", workers: int | None = None) -> pd.DataFrame:
    config = ExploreCheck(MODEL, truths=6, replications=10, seed=5)
    return run_check(config, out, engine=engine, workers=workers, figure=False)


def test_clopper_pearson_is_the_exact_beta_interval():
    for k, n in [(0, 10), (3, 10), (10, 10), (57, 60), (1, 1)]:
        low, high = clopper_pearson(k, n)
        assert low == pytest.approx(beta.ppf(0.025, k, n - k + 1) if k else 0.0, abs=1e-12)
        assert high == pytest.approx(beta.ppf(0.975, k + 1, n - k) if k < n else 1.0, abs=1e-12)


def test_the_size_of_a_nearly_exact_test_on_a_planted_truth_is_nominal(tmp_path):
    # two independent normal numbers, the paper one run (se known exactly), ours the mean
    # of 10 runs: the chi-square is (nearly) exact, so the truth is consistent in ~95 %
    n = 60
    summary = run_check(
        ExploreCheck(MODEL, truths=n, replications=10, truth=2, seed=1), tmp_path / "c",
        engine="serial", figure=False,
    )  # fmt: skip
    size = summary[summary.statistic == "size"].set_index("what")
    low, high = binom.ppf(0.005, n, 0.95), binom.ppf(0.995, n, 0.95)
    for what in ("table_a", "table_b", "combined"):
        assert size.loc[what, "n"] == n
        assert low <= size.loc[what, "k"] <= high, what
        cp = clopper_pearson(int(size.loc[what, "k"]), n)
        assert (size.loc[what, "low"], size.loc[what, "high"]) == pytest.approx(cp)
    # six paper se away, the third reading is always rejected when it is not the truth
    df = read_check(tmp_path / "c")
    assert (df.truth == 2).all()
    assert df.rejected.str.split(";").map(lambda r: "0" in r).all()
    text = (tmp_path / "c" / "check.md").read_text()
    assert "size (combined)" in text and "nominal 0.950" in text


def test_a_paper_number_that_averages_runs_is_made_from_as_many_runs_of_the_truth(tmp_path):
    # Target.averages = 5: the synthetic paper's a is the mean of 5 runs (its spread
    # 1 / sqrt(5) of one run's, as its se says), b one run; so the size stays nominal
    import numpy as np
    from scipy.stats import f as f_dist

    from abm.check import synthetic_targets
    from abm.explore import load_spec

    spec = load_spec("check_models:AveragedNormalModel")
    config = ExploreCheck("check_models:AveragedNormalModel", truths=1)
    papers = [
        synthetic_targets(spec, 0, ss, config)[0] for ss in np.random.SeedSequence(3).spawn(300)
    ]
    a = np.array([t[0].paper for t in papers])
    b = np.array([t[1].paper for t in papers])
    ratio = b.var(ddof=1) / a.var(ddof=1)  # about AVERAGED
    lo, hi = AVERAGED * f_dist.ppf([0.001, 0.999], len(b) - 1, len(a) - 1)
    assert lo <= ratio <= hi, ratio
    n = 60
    summary = run_check(
        ExploreCheck("check_models:AveragedNormalModel", truths=n, replications=10, truth=2,
                     seed=4), tmp_path / "c", engine="serial", figure=False,
    )  # fmt: skip
    size = summary[summary.statistic == "size"].set_index("what")
    assert binom.ppf(0.005, n, 0.95) <= size.loc["table_a", "k"] <= binom.ppf(0.995, n, 0.95)


def test_every_reading_is_a_truth_in_turn_and_power_is_per_other_reading(tmp_path):
    summary = _check(tmp_path / "c")
    df = read_check(tmp_path / "c")
    assert list(df.truth) == [0, 1, 2, 0, 1, 2]
    power = summary[summary.statistic == "power"].set_index("what")
    assert list(power.n) == [4, 4, 4]  # each reading is another's "other" 4 times of 6
    # reading 2 (level 3) is six paper se from both others: always rejected
    assert power.loc["reading 2", "k"] == 4
    assert set(summary.statistic) >= {"size", "power", "reliability"}


def test_the_same_check_on_one_and_two_workers_and_on_dask(tmp_path):
    _check(tmp_path / "one", engine="processes", workers=1)
    one = (tmp_path / "one" / CHECK_CSV).read_bytes()
    _check(tmp_path / "two", engine="processes", workers=2)
    assert (tmp_path / "two" / CHECK_CSV).read_bytes() == one
    _check(tmp_path / "dask", engine="dask", workers=2)
    assert (tmp_path / "dask" / CHECK_CSV).read_bytes() == one


def _cli(out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "abm.cli", "check", MODEL, "--study", "explore", "--out",
            str(out), "--truths", "12", "-r", "10", "--seed", "9", "--engine", "serial",
            "--no-progress", *extra]  # fmt: skip


def test_resume_after_a_kill_gives_the_same_check_csv(tmp_path):
    whole = tmp_path / "whole"
    subprocess.run(_cli(whole), env=ENV, check=True, timeout=300, capture_output=True)
    out = tmp_path / "killed"
    proc = subprocess.Popen(_cli(out), env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and proc.poll() is None:
            if (out / CHECK_CSV).exists() and len(read_check(out)) >= 3:
                break
            time.sleep(0.05)
        assert proc.poll() is None, proc.stderr.read().decode()
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=60)
    assert 3 <= len(read_check(out)) < 12
    done = subprocess.run(_cli(out), env=ENV, timeout=300, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert (out / CHECK_CSV).read_bytes() == (whole / CHECK_CSV).read_bytes()
    assert (out / "check.png").stat().st_size > 0
    assert "replicate(s); root seed 9" in done.stdout


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--study", "bogus"], "--study must be one of explore, calibrate, sensitivity"),
        (["--study", "sensitivity"], "--study sensitivity needs at least one --param"),
        (["--param", "a=0:1"], "--param is for --study calibrate or sensitivity"),
        (["--truth", "3"], "truth must be an integer in [0, 2]; got 3"),
        (["--se", "paper"], "se must be one of 'targets', 'reference'; got 'paper'"),
        (["--engine", "threads"], "engine must be one of"),
        (["--alpha", "1.5"], "alpha"),
        (["--confidence", "0.9"], "give race=True (--race)"),
    ],
)
def test_refusals_are_one_line_and_make_no_folder(tmp_path, capsys, extra, message):
    out = tmp_path / "no" / "check"
    args = ["check", MODEL, "--study", "explore", "--out", str(out), "--no-progress", *extra]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "no").exists()


def test_a_changed_command_on_a_check_folder_is_refused(tmp_path, capsys):
    out = tmp_path / "c"
    args = ["check", MODEL, "--study", "explore", "--out", str(out), "--truths", "2", "-r", "4",
            "--engine", "serial", "--no-progress"]  # fmt: skip
    assert main(args) == 0
    before = (out / CHECK_CSV).read_bytes()
    capsys.readouterr()
    assert main([*args[:-4], "5", "--engine", "serial", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "holds another check (replications 4 there, 5 here)" in err
    assert (out / CHECK_CSV).read_bytes() == before


def test_smoke_check_of_the_room_explorer_from_the_command_line(tmp_path):
    out = tmp_path / "room"
    done = subprocess.run(
        [sys.executable, "-m", "abm.cli", "check", "leaving-room", "--study", "explore", "-r",
         "2", "--truths", "10", "--out", str(out), "--workers", "2", "--no-progress"],
        env=ENV, timeout=600, capture_output=True, text=True,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    df = read_check(out)
    # 10 truths of 12 readings: drawn from each replicate's own generator
    assert len(df) == 10 and df.truth.between(0, 11).all() and df.truth.nunique() > 1
    assert "size (combined)" in done.stdout
    assert {"check.csv", "check.json", "check.md", "check.png"} <= {p.name for p in out.iterdir()}


def test_the_null_factor_shifts_the_random_stream_and_nothing_else():
    from explore_models import NoisyModel

    from abm.check_sensitivity import NULL, null_model
    from abm.scenarios import model_parameters

    cls = null_model(NoisyModel)
    assert null_model(NoisyModel) is cls  # one class per model, named in its module
    assert set(model_parameters(cls)) == {*model_parameters(NoisyModel), NULL}
    y = [cls(x1=0.5, check_null=v, rng=7).run()["y"] for v in (0.2, 0.2, 0.7)]
    assert y[0] == y[1] != y[2]  # the same value, the same stream; another, another
    # the distribution is unchanged: 400 seeds at two null values, the same mean and sd
    a = [cls(x1=0.5, check_null=0.1, rng=s).run()["y"] for s in range(400)]
    b = [cls(x1=0.5, check_null=0.9, rng=s).run()["y"] for s in range(400)]
    from scipy.stats import ks_2samp

    assert ks_2samp(a, b).pvalue > 0.001


def test_sensitivity_check_counts_the_null_factor_above_noise(tmp_path, capsys):
    out = tmp_path / "s"
    args = ["check", "explore_models:NoisyModel", "--study", "sensitivity", "--param",
            "x1=0:1", "--samples", "4", "-r", "2", "--truths", "3", "--out", str(out),
            "--engine", "serial", "--no-progress"]  # fmt: skip
    assert main(args) == 0
    assert "null factor above noise (y)" in capsys.readouterr().out
    df = read_check(out)
    assert list(df.replicate) == [0, 1, 2] and set(df.null_above_y) <= {0.0, 1.0}
    text = (out / "check.md").read_text()
    k = int(df.null_above_y.sum())
    low, high = clopper_pearson(k, 3)
    assert f"| false_positive | y | {k} | 3 | {k / 3:.3f} | {low:.3f} | {high:.3f} |" in text
    assert main([*args[:4], "--out", str(tmp_path / "t"), "--no-progress"]) == 2
    assert "--study sensitivity needs at least one --param" in capsys.readouterr().err
    assert not (tmp_path / "t").exists()


def test_calibrate_check_records_coverage_and_sbc_ranks(tmp_path, capsys):
    out = tmp_path / "c"
    args = ["check", MODEL, "--study", "calibrate", "--param", "level=0:1", "--truths", "2",
            "--population", "10", "--generations", "1", "--missions", "2", "--rank-draws", "9",
            "--out", str(out), "--engine", "serial", "--no-progress"]  # fmt: skip
    assert main(args) == 0
    assert "coverage of the 90 % interval (level)" in capsys.readouterr().out
    df = read_check(out)
    assert list(df.replicate) == [0, 1]
    assert df.truth_level.between(0, 1).all() and df.truth_level.nunique() == 2
    assert set(df.covered_level) <= {0.0, 1.0} and df.rank_level.between(0, 9).all()
    assert "| coverage | level |" in (out / "check.md").read_text()
    # a prior the model refuses is one line, before any folder
    bad = [*args[:5], "draws=0:2", *args[6:-4], str(tmp_path / "no"), "--no-progress"]
    assert main(bad) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert not (tmp_path / "no").exists()


def test_a_racing_check_records_why_each_race_stopped(tmp_path):
    config = ExploreCheck(MODEL, truths=3, replications=4, race=True, budget=240, seed=2)
    summary = run_check(config, tmp_path / "r", engine="serial", figure=False)
    df = read_check(tmp_path / "r")
    assert set(df.stopped) <= {"confidence", "budget"}
    stops = df[df.stopped == "confidence"]
    assert list(df.wrong_leader) == [float(s == "confidence" and not t) for s, t in
                                     zip(df.stopped, df.likely_is_truth, strict=True)]  # fmt: skip
    wrong = summary[summary.statistic == "wrong_leader"].iloc[0]
    assert (wrong.k, wrong.n) == (int(stops.wrong_leader.sum()), len(stops))
    assert wrong.nominal == pytest.approx(0.05)


def test_a_sensitivity_check_refuses_an_unknown_metric_before_any_folder(tmp_path, capsys):
    out = tmp_path / "no"
    args = ["check", "explore_models:NoisyModel", "--study", "sensitivity", "--param",
            "x1=0:1", "--metric", "nope", "--out", str(out), "--no-progress"]  # fmt: skip
    assert main(args) == 2
    assert "--metric 'nope'" in capsys.readouterr().err
    assert not out.exists()


def test_more_truths_add_replicates_to_a_check_and_fewer_are_refused(tmp_path, capsys):
    base = ["check", MODEL, "--study", "explore", "-r", "4", "--engine", "serial",
            "--no-progress"]  # fmt: skip
    assert main([*base, "--out", str(tmp_path / "a"), "--truths", "2"]) == 0
    assert main([*base, "--out", str(tmp_path / "a"), "--truths", "4"]) == 0
    assert main([*base, "--out", str(tmp_path / "b"), "--truths", "4"]) == 0
    a, b = (tmp_path / "a" / CHECK_CSV).read_bytes(), (tmp_path / "b" / CHECK_CSV).read_bytes()
    assert a == b
    capsys.readouterr()
    assert main([*base, "--out", str(tmp_path / "a"), "--truths", "3"]) == 2
    assert "holds a check of 4 truths; give --truths 4 or more" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("statistic", "k", "n", "nominal", "word"),
    [
        ("size", 76, 80, 0.95, "calibrated"),  # [0.88, 0.99] holds 0.95, 0.11 wide
        ("size", 3, 3, 0.95, "undecided"),  # [0.29, 1] holds 0.95 and nearly anything
        ("size", 13, 40, 0.95, "NOT calibrated"),  # [0.19, 0.49]
        ("false_positive", 0, 80, 0.05, "calibrated"),  # [0, 0.045]
        ("false_positive", 0, 10, 0.05, "undecided"),  # [0, 0.31]
        ("false_positive", 12, 40, 0.05, "NOT calibrated"),  # [0.17, 0.47]
        # a ceiling: calibrated only when the interval stays below twice the nominal
        ("wrong_leader", 5, 119, 0.05, "calibrated"),  # [0.014, 0.095]
        ("wrong_leader", 1, 40, 0.05, "undecided"),  # [0.0006, 0.13]: narrow, but not shown
        ("wrong_leader", 9, 40, 0.05, "NOT calibrated"),  # [0.11, 0.39]
    ],
)
def test_a_verdict_says_calibrated_only_when_its_interval_is_narrow_and_holds_the_nominal(
    statistic, k, n, nominal, word
):
    from abm.check import verdict

    low, high = clopper_pearson(k, n)
    row = pd.Series(
        {"statistic": statistic, "what": "combined", "k": k, "n": n, "rate": k / n,
         "low": low, "high": high, "nominal": nominal}
    )  # fmt: skip
    assert verdict(row, "r = 2").startswith(f"{word} at r = 2")


def test_a_screened_check_draws_its_truths_from_the_screened_readings(tmp_path):
    import json

    from abm.check import check_spec
    from abm.explore import load_spec, screened

    config = ExploreCheck(MODEL, truths=2, replications=4, screen=2, screen_seed=3, seed=4)
    kept = screened(load_spec(MODEL), 2, seed=3)
    assert check_spec(config).readings() == kept.readings() and len(kept.readings()) == 2
    summary = run_check(config, tmp_path / "s", engine="serial", figure=False)
    df = read_check(tmp_path / "s")
    assert list(df.truth) == [0, 1]  # the two screened readings in turn
    assert list(summary[summary.statistic == "power"].n) == [1, 1]
    # a folder written before a setting existed resumes: the setting takes its default
    plain = ExploreCheck(MODEL, truths=1, replications=4, seed=4)
    run_check(plain, tmp_path / "p", engine="serial", figure=False)
    meta = json.loads((tmp_path / "p" / "check.json").read_text())
    del meta["screen"], meta["screen_seed"]
    (tmp_path / "p" / "check.json").write_text(json.dumps(meta))
    run_check(ExploreCheck(MODEL, truths=2, replications=4, seed=4), tmp_path / "p",
              engine="serial", figure=False)  # fmt: skip
    assert len(read_check(tmp_path / "p")) == 2


def test_the_check_takes_the_reports_screen_and_acceptor_from_the_command_line(tmp_path):
    """The report's full tracking explore is screened and its quick calibration accepts by
    distance: ``abm check`` reruns both at their sizes (``--screen``, ``--acceptor``)."""
    import json

    from abm.cli.command import build_parser

    out = tmp_path / "s"
    args = ["check", "leaving-room", "--study", "explore", "--quick", "--screen", "2",
            "--screen-seed", "5", "-r", "2", "--truths", "1", "--engine", "serial",
            "--no-progress", "--out", str(out)]  # fmt: skip
    assert main(args) == 0
    config = json.loads((out / "check.json").read_text())
    assert (config["screen"], config["screen_seed"]) == (2, 5)
    parsed = build_parser().parse_args(
        ["check", "leaving-room", "--study", "calibrate", "--param", "eta=0.001:0.1",
         "--acceptor", "distance", "--out", str(tmp_path / "c")]
    )  # fmt: skip
    assert parsed.acceptor == "distance"


class SeedKeywordModel:
    """A model as Mesa's older tutorials write one: seeded by ``seed=``, not ``rng=``."""

    def __init__(self, n: int = 10, seed=None):
        self.n, self.seed = n, seed

    def run(self, max_steps=None):
        return {"n": self.n}


def test_the_null_factor_wraps_a_model_seeded_by_seed_as_by_rng():
    """The sensitivity check's null factor shifts the seed by whichever keyword the model
    takes (a plain mesa.Model of the tutorials takes ``seed=``): the same seed and null
    level give the same stream, another null level another."""
    from abm.core.model import seed_keyword
    from abm.studies.check.sensitivity import null_model

    wrapped = null_model(SeedKeywordModel)
    assert seed_keyword(wrapped) == "seed"
    a, b = wrapped(n=3, seed=5, check_null=0.0), wrapped(n=3, seed=5, check_null=0.0)
    c = wrapped(n=3, seed=5, check_null=0.5)
    assert a.n == 3 and a.seed == b.seed != c.seed
    assert wrapped(n=3).seed is None  # unseeded stays unseeded
