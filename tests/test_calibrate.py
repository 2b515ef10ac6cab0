"""abm calibrate (pyabc ABC-SMC) and abm discover (EMA Workbench PRIM).

Power: the recoveries run small ABC-SMCs (20-30 particles, 3 generations, 2 missions
per particle), so they check that the truth is inside the 90 % interval AND that the
interval is clearly narrower than the prior's (it has learnt something), not that the
posterior is well converged; the reading test compares two readings far apart (conflicts
read per pair and traits reset vs every robot playing and traits carried).
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from abm.calibrate import (
    make_priors,
    reading_space,
    run_calibrate,
    synthetic_targets,
)
from abm.cli import main
from abm.core.errors import UsageError
from abm.discover import find_boxes, run_discover
from abm.explore import load_spec
from abm.scenarios import resolve_model

ROOT = Path(__file__).resolve().parents[1]
ROOM_TRUE_ETA = 0.15
#: readings of the room's space: 0 = all / sequential / carried, 9 = pairs / sequential / reset
ROOM_OTHER, ROOM_TRUTH = 0, 9


def _room_targets():
    spec = load_spec("leaving-room")
    priors = make_priors(resolve_model(spec.scenario), ["eta=0.005:0.5"], ["eta"])
    space = reading_space(spec, priors)
    assert space[ROOM_TRUTH] == {"conflict": "pairs", "moves": "sequential", "carry_traits": False}
    return synthetic_targets(spec, space[ROOM_TRUTH], priors, [ROOM_TRUE_ETA], runs=10, seed=99)


def test_room_recovers_eta_and_the_reading(tmp_path):
    res = run_calibrate(
        "leaving-room", tmp_path, ["eta=0.005:0.5"], log=["eta"],
        readings=f"{ROOM_OTHER},{ROOM_TRUTH}", targets=_room_targets(), population=20,
        generations=3, missions=2, seed=3, engine="serial", progress=False,
        predictive_draws=4,
    )  # fmt: skip
    probs = res.probabilities
    assert probs[ROOM_TRUTH] > probs[ROOM_OTHER]
    assert probs[ROOM_TRUTH] > 0.5
    q05, q95 = res.interval("eta", ROOM_TRUTH)
    assert q05 <= ROOM_TRUE_ETA <= q95
    # learnt something: narrower (in log10) than the prior's central 90 % (0.9 * 2 decades)
    assert math.log10(q95 / q05) < 0.9 * 2.0
    assert res.generations.epsilon.is_monotonic_decreasing
    for name in ("posterior.csv", "summary.csv", "generations.csv", "predictive.csv",
                 "posterior.png", "predictive.png"):  # fmt: skip
        assert (tmp_path / name).stat().st_size > 0, name
    post = pd.read_csv(tmp_path / "posterior.csv")
    assert len(post) == 20 and math.isclose(post.weight.sum(), 1.0)
    assert set(post.reading) <= {ROOM_OTHER, ROOM_TRUTH}
    summary = pd.read_csv(tmp_path / "summary.csv")
    stop = summary[summary.kind == "stop"].set_index("name")
    # the stochastic route ends at temperature 1 (exact), here in the last generation allowed
    assert stop.loc["stopped_by", "prior"].startswith("temperature 1 reached")
    assert res.generations.epsilon.iloc[-1] == 1.0
    assert "log-uniform" in summary[summary.kind == "parameter"].prior.iloc[0]
    # discover over the calibration's simulations: a box in eta and the reading
    found = run_discover(tmp_path, condition="`p_time_to_leave` >= 0.05")
    assert found.kind == "calibrate" and found.n_cases > 20
    assert (tmp_path / "discover_boxes.csv").exists()


def test_zero_sum_recovers_eta(tmp_path):
    spec = load_spec("zero-sum")
    priors = make_priors(resolve_model(spec.scenario), ["eta=0.05:1"], ["eta"])
    space = reading_space(spec, priors)
    truth = 0.3
    targets = synthetic_targets(spec, space[0], priors, [truth], runs=6, seed=11)
    # 30 particles: the 90 % interval of fewer than 19 effective ones is the prior's range
    res = run_calibrate(
        "zero-sum", tmp_path, ["eta=0.05:1"], log=["eta"], targets=targets, population=30,
        generations=3, missions=2, seed=4, engine="serial", progress=False,
        predictive_draws=0,
    )  # fmt: skip
    q05, q95 = res.interval("eta")
    assert q05 <= truth <= q95
    assert math.log10(q95 / q05) < 0.9 * math.log10(20)


RESUME = {"population": 8, "generations": 3, "missions": 1, "seed": 8}


def _cli(out: Path) -> list[str]:
    return [
        sys.executable, "-m", "abm.cli", "calibrate", "leaving-room", "--param",
        "eta=0.005:0.5", "--log", "eta", "--readings", f"{ROOM_OTHER},{ROOM_TRUTH}",
        *(f"--{k}={v}" for k, v in RESUME.items()), "--engine", "serial", "--out", str(out),
    ]  # fmt: skip


def _in_process(out: Path):
    return run_calibrate(
        "leaving-room", out, ["eta=0.005:0.5"], log=["eta"],
        readings=f"{ROOM_OTHER},{ROOM_TRUTH}", engine="serial", progress=False, **RESUME,
    )  # fmt: skip


@pytest.fixture(scope="module")
def whole(tmp_path_factory):
    """The uninterrupted calibration the resume tests compare with (run once)."""
    return _in_process(tmp_path_factory.mktemp("whole") / "whole")


def _simulations(out: Path) -> dict[str, pd.DataFrame]:
    return {f.name: pd.read_csv(f) for f in sorted((out / "simulations").glob("*.csv"))}


@pytest.mark.parametrize("kill_at", ["generation 0:", "generation 1:"])
def test_resume_after_a_kill_gives_the_uninterrupted_posterior(tmp_path, kill_at, whole):
    """Killed once a generation is sampled (generation 1: generation 0 is stored, so the
    resumed call never samples it again), resumed: the posterior and every simulation of
    every generation, the killed call's included, are an uninterrupted run's."""
    import pyabc

    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    killed = tmp_path / "killed"
    proc = subprocess.Popen(_cli(killed), stderr=subprocess.PIPE, stdout=subprocess.DEVNULL,
                            env=env, text=True, cwd=tmp_path)  # fmt: skip
    for line in proc.stderr:
        if kill_at in line:
            break
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=60)
    assert pyabc.History(f"sqlite:///{killed / 'abc.db'}").max_t < 2
    assert not (killed / "posterior.csv").exists()
    resumed = _in_process(killed)
    assert len(whole.generations) == 3
    pd.testing.assert_frame_equal(resumed.posterior, whole.posterior)
    pd.testing.assert_frame_equal(resumed.generations, whole.generations)
    kept, every = _simulations(killed), _simulations(whole.out)
    assert list(kept) == list(every) == ["prior.csv", "t000.csv", "t001.csv", "t002.csv"]
    assert sum(map(len, kept.values())) == sum(map(len, every.values()))
    for name in every:
        pd.testing.assert_frame_equal(kept[name], every[name])


def test_a_second_calibration_on_one_folder_is_refused_and_the_folder_resumes(tmp_path, whole):
    """While one calibration writes a folder (here stopped mid-run with SIGSTOP, holding
    it), a second on that folder is refused in one line (exit 2) and changes nothing; the
    first then ends as an uninterrupted run does, and the folder resumes."""
    import pyabc

    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = tmp_path / "shared"
    first = subprocess.Popen(_cli(out), stderr=subprocess.PIPE, stdout=subprocess.DEVNULL,
                             env=env, text=True, cwd=tmp_path)  # fmt: skip
    try:
        for line in first.stderr:
            if "generation 0:" in line:
                break
        first.send_signal(signal.SIGSTOP)
        second = subprocess.run(_cli(out), capture_output=True, text=True, env=env,
                                cwd=tmp_path, timeout=300)  # fmt: skip
    finally:
        first.send_signal(signal.SIGCONT)
    assert second.returncode == 2, second.stderr
    err = second.stderr.strip().splitlines()
    assert err == [f"abm: error: another calibration is writing to '{out}'"], err
    first.stderr.read()
    assert first.wait(timeout=300) == 0
    history = pyabc.History(f"sqlite:///{out / 'abc.db'}")
    pops = history.get_all_populations()
    assert list(pops.t[pops.t >= 0]) == [0, 1, 2]  # each generation stored once
    pd.testing.assert_frame_equal(pd.read_csv(out / "posterior.csv"),
                                  pd.read_csv(whole.out / "posterior.csv"))  # fmt: skip
    again = subprocess.run(_cli(out), capture_output=True, text=True, env=env, cwd=tmp_path,
                           timeout=300)  # fmt: skip
    assert again.returncode == 0, again.stderr
    pd.testing.assert_frame_equal(pd.read_csv(out / "posterior.csv"), whole.posterior)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--param", "eta=0.5:0.1"], "eta high"),
        (["--param", "nope=0:1"], "no parameter 'nope'"),
        (["--param", "eta=0:1", "--log", "eta"], "low > 0"),
        (["--param", "eta=0.1:0.5", "--log", "rho"], "--log rho"),
        (["--param", "eta=0.1:0.5", "--readings", "12"], "not a reading index"),
        (["--param", "eta=-1:0.5"], "refuses eta=-1"),
        (["--param", "eta=0.1:0.5", "--engine", "gpu"], "engine"),
        (["--param", "eta=0.1:0.5", "--min-eps", "-1"], "min_eps"),
        ([], "--param"),
        (["--param", "eta=0.1:0.5", "--log", "eta", "--log", "eta"], "--log eta: given 2 times"),
        (["--param", "eta=0.1:0.5", "--targets", "{tmp}/targets.csv"], "extra field(s) '9'"),
        (["--param", "eta=0.1:0.5", "--targets", "{tmp}/none.csv"], "cannot be read as CSV"),
    ],
)
def test_refusals_before_any_simulation(tmp_path, capsys, args, message):
    """Every refusal is one line, exit 2, and leaves no --out folder behind."""
    (tmp_path / "targets.csv").write_text("table,name,value,se\nT,mean_total_time_mean,3,0.1,9\n")
    out = tmp_path / "deep" / "out"
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    code = main(["calibrate", "leaving-room", *args, "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "deep").exists()


def test_other_settings_in_the_folder_are_refused(tmp_path, capsys):
    (tmp_path / "calibrate.json").write_text('{"seed": 1}')
    code = main(["calibrate", "leaving-room", "--param", "eta=0.1:0.5", "--seed", "2",
                 "--out", str(tmp_path)])  # fmt: skip
    assert code == 2 and "other settings" in capsys.readouterr().err
    assert [p.name for p in tmp_path.iterdir()] == ["calibrate.json"]  # nothing else made


def test_prim_finds_a_planted_box():
    rng = np.random.default_rng(1)
    x = pd.DataFrame(rng.uniform(size=(1000, 3)), columns=["a", "b", "c"])
    x["reading"] = rng.choice(["u", "v", "w"], size=1000)
    y = ((x.a < 0.3) & (x.b > 0.6) & (x.reading != "w")).to_numpy()
    _, found, rows = find_boxes(x, y, 1, 0.8)
    box = pd.DataFrame(rows).set_index("parameter")
    assert found == [1]
    assert set(box.index) == {"a", "b", "reading"}  # c is not restricted
    assert box.loc["a", "high"] == pytest.approx(0.3, abs=0.03)
    assert box.loc["b", "low"] == pytest.approx(0.6, abs=0.03)
    assert box.loc["reading", "values"] == "u|v"
    assert box.coverage.iloc[0] >= 0.8 and box.density.iloc[0] >= 0.9


def test_discover_refuses_a_folder_it_cannot_read(tmp_path, capsys):
    assert main(["discover", str(tmp_path)]) == 2
    assert "not an abm explore" in capsys.readouterr().err


def test_discover_reads_an_explore_table(tmp_path):
    rows = []
    for conflict in ("all", "colliding", "pairs"):
        for carry in (True, False):
            ok = conflict == "pairs" and not carry
            rows.append({"rank": 0, "reading": len(rows), "conflict": conflict,
                         "carry_traits": carry, "t": 1.0, "se_t": 0.1, "chi2_time": 1.0,
                         "p_time": 0.5 if ok else 0.001})  # fmt: skip
    pd.DataFrame(rows).to_csv(tmp_path / "explore.csv", index=False)
    res = run_discover(tmp_path)
    assert res.kind == "explore" and res.condition == "`p_time` >= 0.05"
    assert res.n_cases == 6 and res.n_interest == 1
    box = res.boxes.set_index("parameter")
    assert box.density.iloc[0] == 1.0 and box.coverage.iloc[0] == 1.0
    assert set(box["values"]) <= {"pairs", "False"}
    assert (tmp_path / "discover.png").exists()


def test_without_figures_the_tables_are_written_and_no_png(tmp_path):
    """The quick report's calibrations (figures=False): the same tables, no figure drawn."""
    run_calibrate(
        "leaving-room", tmp_path, ["eta=0.005:0.5"], log=["eta"], readings=str(ROOM_TRUTH),
        population=4, generations=1, missions=1, seed=3, engine="serial", progress=False,
        predictive_draws=2, figures=False,
    )  # fmt: skip
    for name in ("posterior.csv", "summary.csv", "generations.csv", "predictive.csv"):
        assert (tmp_path / name).stat().st_size > 0, name
    assert not list(tmp_path.glob("*.png"))
    pred = pd.read_csv(tmp_path / "predictive.csv")
    assert set(pred.source) == {"paper"} and "paper" not in pred.columns


def test_predictive_names_a_targets_file_as_the_source(tmp_path, capsys):
    """A user's own targets are labelled by their file, not "paper" (table and figure)."""
    mine = tmp_path / "lab.csv"
    mine.write_text("table,name,value,sd,n\nlab,mean_total_time_mean,10,0.4,4\n")
    out = tmp_path / "out"
    code = main(["calibrate", "leaving-room", "--param", "eta=0.005:0.5", "--log", "eta",
                 "--readings", str(ROOM_TRUTH), "--targets", str(mine), "--population", "4",
                 "--generations", "1", "--missions", "1", "--seed", "3", "--engine", "serial",
                 "--no-progress", "--out", str(out)])  # fmt: skip
    assert code == 0, capsys.readouterr().err
    pred = pd.read_csv(out / "predictive.csv")
    assert list(pred.name) == ["mean_total_time_mean"] and set(pred.source) == {"lab.csv"}
    assert list(pred.target) == [10.0] and list(pred.se) == [0.2]


@pytest.mark.parametrize("params", [["eta=0.005:0.5"], ["eta=0.005:0.5", "payoff_x=0.5:2"]])
def test_the_posterior_figures_title_is_inside_the_figure(tmp_path, params):
    """With one parameter the figure is narrow: its title is wrapped, never cut."""
    import matplotlib.pyplot as plt

    from abm.calibrate import CalibrationResult, posterior_figure

    priors = make_priors(resolve_model("leaving-room"), params, ["eta"])
    rng = np.random.default_rng(0)
    post = pd.DataFrame({"reading": rng.integers(0, 2, 40), "weight": np.full(40, 1 / 40)})
    for p in priors:
        post[p.name] = rng.uniform(p.factor.low, p.factor.high, 40)
    none = pd.DataFrame()
    res = CalibrationResult(tmp_path, "leaving-room", priors, [{}, {}], [0, 9], post, none,
                            none, none, [], False, [])  # fmt: skip
    fig = posterior_figure(res)
    try:
        fig.canvas.draw()
        (title,) = [t for t in fig.texts if "posterior" in t.get_text()]
        box, page = title.get_window_extent(), fig.bbox
        assert page.x0 <= box.x0 and box.x1 <= page.x1 and box.y1 <= page.y1, (box, page)
    finally:
        plt.close(fig)


def test_synthetic_targets_without_spread_take_the_declared_se():
    spec = load_spec("leaving-room")
    priors = make_priors(resolve_model(spec.scenario), ["eta=0.005:0.5"], ["eta"])
    reading = reading_space(spec, priors)[ROOM_TRUTH]
    # one run per condition has no spread: every se is the spec's (the paper's), not ~0
    one = synthetic_targets(spec, reading, priors, [ROOM_TRUE_ETA], runs=1, seed=99)
    assert [t.se for t in one] == [t.se for t in spec.targets]
    # with spread, the runs' own se (not the paper's)
    ten = synthetic_targets(spec, reading, priors, [ROOM_TRUE_ETA], runs=10, seed=99)
    assert all(0 < t.se != s.se for t, s in zip(ten, spec.targets, strict=True))


@pytest.mark.parametrize("n", [2, 8, 18, 19, 20, 40, 101])
def test_the_interval_covers_a_fresh_draw_at_any_number_of_particles(n):
    """The 90 % interval from n equally weighted particles is [x_(l), x_(n+1-l)], l =
    floor(0.05 (n + 1)), the prior's bounds as x_(0) and x_(n+1): a truth exchangeable with
    the particles falls in it with probability (n + 1 - 2 l) / (n + 1) >= 0.90 (the
    particles' own 5-95 % quantiles cover it at most (n - 1) / (n + 1): 1/3 at n = 2)."""
    from scipy.stats import binomtest

    from abm.studies.calibrate.results import particle_interval

    rng = np.random.default_rng(n)
    draws = rng.normal(size=(4000, n + 1))
    low, high = np.array([particle_interval(d[:n], np.ones(n), (-50.0, 50.0)) for d in draws]).T
    hits = int(np.sum((low <= draws[:, n]) & (draws[:, n] <= high)))
    k = math.floor(0.05 * (n + 1))
    exact = (n + 1 - 2 * k) / (n + 1)
    assert exact >= 0.90
    assert binomtest(hits, len(draws), exact).pvalue > 0.001
    if n < 19:  # too few particles for a 90 % interval inside the prior: the prior
        assert np.all(low == -50.0) and np.all(high == 50.0)
    else:
        s = np.sort(draws[:, :n], axis=1)
        assert np.array_equal(low, s[:, k - 1]) and np.array_equal(high, s[:, n - k])


def test_weighted_particles_use_their_effective_size():
    """Importance-weighted particles (a wider proposal, weights to N(0, 1)) count as
    Kish's effective size: the interval still covers a fresh N(0, 1) draw at least 90 %."""
    from scipy.stats import binomtest, norm

    from abm.studies.calibrate.results import effective_size, particle_interval

    rng = np.random.default_rng(7)
    hits = 0
    for _ in range(3000):
        x = rng.normal(scale=2.0, size=60)
        w = norm.pdf(x) / norm.pdf(x, scale=2.0)
        low, high = particle_interval(x, w, (-50.0, 50.0))
        hits += low <= rng.normal() <= high
    assert binomtest(hits, 3000, 0.90, alternative="less").pvalue > 0.001
    assert effective_size(np.ones(7)) == 7.0
    assert math.isclose(effective_size(np.array([1.0, 0.0, 0.0])), 1.0)


@pytest.mark.parametrize("scenario, param, reading", [
    ("leaving-room", "eta=0.001:0.5", 9), ("zero-sum", "eta=0.05:1", 0),
])  # fmt: skip
@pytest.mark.parametrize("missions", [1, 3])
def test_the_noise_models_means_are_the_explorers_bit_for_bit(scenario, param, reading, missions):
    """Under the noise model a particle is scored from its means alone (target_means,
    without the explorer's whole score): each target's mean and se are the explorer's to
    the bit, and the statistics keep the explorer's keys in its order."""
    from abm.studies.calibrate.simulator import particle_seed, simulate

    spec = load_spec(scenario)
    model_cls = resolve_model(spec.scenario)
    priors = make_priors(model_cls, [param], ["eta"])
    space = reading_space(spec, priors)
    values = [0.07]
    args = (spec, model_cls, space[reading], priors, values, spec.targets, missions)
    # a SeedSequence counts its spawns: each call gets a fresh one, so the same runs
    full = simulate(*args, particle_seed(5, reading, values))
    fast = simulate(*args, particle_seed(5, reading, values), means_only=True)
    assert list(fast) == list(full)
    for t in spec.targets:
        for key in (t.label, f"se_{t.label}"):
            assert np.float64(fast[key]).tobytes() == np.float64(full[key]).tobytes(), key
    assert all(math.isnan(fast[k]) for k in ("score", "chi2", "dof", "p"))


def test_row_means_are_target_means_of_the_frame_bit_for_bit():
    """A particle's means without a pandas frame (row_means, for a spec with no derive or a
    ColumnDerive) are target_means of pd.DataFrame(rows) to the bit: floats, ints, a
    None, a string that to_numeric reads and one it does not, a failed run, a metric no run
    has, two conditions and several runs each; a frame-only derive is not read on rows."""
    from abm.core.columns import ColumnDerive
    from abm.explore import ExploreSpec, Target
    from abm.studies.calibrate.simulator import derives_on_rows, row_means, target_means

    def extra(runs):
        a = np.asarray(runs["a"], dtype=float)
        return {"twice": 2 * a, "n_copy": runs["n"]}

    conds = [{"n_robots": 10}, {"n_robots": 20}]
    metrics = ["a", "n", "maybe", "text", "twice", "n_copy", "absent"]
    targets = [Target("T", f"{m}{c['n_robots']}", m, 1.0, 0.1, condition=c)
               for c in conds for m in metrics]  # fmt: skip
    spec = ExploreSpec("zero-sum", {}, lambda r: {}, targets, derive=ColumnDerive(extra))
    rng = np.random.default_rng(3)
    rows = []
    for i in range(7):
        rows.append({
            "run_id": i, "status": "failed" if i == 4 else "ok", "error": None,
            "a": float(rng.normal()), "n": int(rng.integers(0, 50)),
            "maybe": None if i == 2 else float(rng.normal()),
            "text": "1.25" if i % 2 else "x",
        })  # fmt: skip
    frame = target_means(spec, pd.DataFrame(rows), 2, targets)
    rowed = row_means(spec, rows, 2, targets)
    assert list(rowed) == list(frame)
    for key in frame:
        assert np.float64(rowed[key]).tobytes() == np.float64(frame[key]).tobytes(), key
    assert frame["se_twice10"] > 0 and math.isnan(frame["absent20"])
    assert derives_on_rows(spec)
    assert not derives_on_rows(ExploreSpec("zero-sum", {}, lambda r: {}, targets,
                                           derive=lambda runs: runs))  # fmt: skip


def test_a_parameter_named_p_is_not_overwritten_by_the_p_value(tmp_path):
    """A plain mesa.Model whose parameter is named ``p`` (as a statistic is): the
    posterior's ``p`` is the parameter (inside its prior), the particle's p-value is
    ``stat.p``, and the summary's median is the parameter's; its share of heads comes from
    a ColumnDerive, on the particle's rows."""
    import sys

    sys.path.insert(0, str(Path(__file__).parent / "abm"))
    try:
        res = run_calibrate(
            "explore_models:CoinModel", tmp_path, ["p=0.3:0.9"], population=8,
            generations=2, missions=2, seed=3, engine="serial", progress=False,
            predictive_draws=0, figures=False,
        )  # fmt: skip
    finally:
        sys.path.remove(str(Path(__file__).parent / "abm"))
    post = pd.read_csv(tmp_path / "posterior.csv")
    assert post.p.between(0.3, 0.9).all() and post["stat.p"].between(0, 1).all()
    assert np.array_equal(post["stat.p"], post.p_lab)  # one table: its p is the combined p
    assert not np.array_equal(post.p, post["stat.p"])
    q05, q95 = res.interval("p")
    assert 0.3 <= q05 <= q95 <= 0.9
    median = res.summary.set_index("name").loc["p", "q50"]
    assert post.p.min() <= median <= post.p.max()


def test_the_streams_sampler_gives_one_posterior_on_any_engine_and_is_kept_on_resume(
    tmp_path, capsys
):
    """--sampler streams: the same posterior serially and on 2 worker processes (each
    particle's attempts seeded one by one), another draw than the jobs sampler's; a folder
    made with one sampler is not resumed with the other."""
    args = dict(readings=str(ROOM_TRUTH), population=8, generations=2, missions=1, seed=3,
                progress=False, predictive_draws=0, figures=False)  # fmt: skip
    runs = {}
    for name, kw in {"serial": dict(engine="serial"), "two": dict(workers=2),
                     "jobs": dict(engine="serial", sampler="jobs")}.items():  # fmt: skip
        kw = {"sampler": "streams", **kw}
        run_calibrate("leaving-room", tmp_path / name, ["eta=0.005:0.5"], log=["eta"],
                      **args, **kw)  # fmt: skip
        runs[name] = (tmp_path / name / "posterior.csv").read_bytes()
    assert runs["serial"] == runs["two"] != runs["jobs"]
    with pytest.raises(UsageError, match="sampler"):
        run_calibrate("leaving-room", tmp_path / "serial", ["eta=0.005:0.5"], log=["eta"],
                      **args, engine="serial")  # fmt: skip
