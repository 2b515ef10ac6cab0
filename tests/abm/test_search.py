"""abm search: Optuna over a scenario's readings and loose numbers, on a model with a known
answer (tests/abm/search_models.py)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from search_models import ChoiceModel

import abm.search as search
from abm.calibrate import make_priors, synthetic_targets
from abm.cli import main
from abm.explore import load_spec

MODEL = "search_models:ChoiceModel"
TRUTH = {"a": "z", "b": "q", "c": 2}
TRUE_K = 0.8
FAST = dict(engine="serial", figures=False, min_missions=2, max_missions=4)


def truth_targets(seed: int = 2027):
    """A "paper" made by the model at a reading that is not the preset (fresh seeds)."""
    spec = load_spec(MODEL)
    priors = make_priors(ChoiceModel, ["k=0:1"])
    return synthetic_targets(spec, TRUTH, priors, [TRUE_K], 30, seed=seed)


@pytest.fixture(scope="module")
def found(tmp_path_factory):
    """One search per table (the default objectives) against the truth's synthetic paper:
    60 trials over 18 readings x k on [0, 1], 4 missions per condition, seed 0 (found the
    truth in 5 of 5 seeds measured at 60 trials, 4 of 5 at 40; docs/search.md)."""
    return search.run_search(
        MODEL, tmp_path_factory.mktemp("found") / "s", params=["k=0:1"], budget=60,
        patience=1000, targets=truth_targets(), seed=0, importance_seeds=2, **FAST,
    )  # fmt: skip


def test_the_search_finds_a_reading_the_test_cannot_tell_from_the_truth(found):
    best = found.best[found.best.table == "combined"].iloc[0]
    assert {c: best[c] for c in TRUTH} == TRUTH
    assert best.verdict == "consistent" and best.p >= 0.05
    assert abs(best["param.k"] - TRUE_K) < 0.2
    # every trial at another reading is rejected by the explorer's test (at 4 missions its
    # small-sample F reference leaves the nearest one, c off by one, at p ~ 1e-3 to 1e-2)
    from abm.explore import ALPHA

    done = found.table[found.table.state == "complete"]
    wrong = done[(done[list(TRUTH)] != pd.Series(TRUTH)).any(axis=1)]
    assert len(wrong) and (wrong.p < ALPHA).all()
    assert found.stopped == "budget" and len(found.table) == 60


def test_one_objective_per_table_gives_a_pareto_front_and_the_importances(found):
    res = found
    assert res.objectives == ["Table A", "Table B"]
    done = res.table[res.table.state == "complete"]
    assert (done.missions == 4).all() and (res.table.state != "fail").all()
    _halved_by_domination(res)
    obj = np.column_stack([done.stat_table_a / 2, done.stat_table_b / 1])
    front = done[search.on_front(obj)]
    assert sorted(res.front.trial) == sorted(front.trial)
    # no front trial is dominated by any trial
    for row in obj[search.on_front(obj)]:
        assert not ((obj <= row).all(axis=1) & (obj < row).any(axis=1)).any()
    imp = res.importances.set_index(["objective", "parameter"]).importance
    # Table A depends on a and b, never on c or k; Table B on c and k, never on a or b
    assert imp["Table A", "b"] + imp["Table A", "a"] > 0.8
    assert imp["Table B", "c"] + imp["Table B", "k"] > 0.8
    text = (res.out / search.REPORT).read_text()
    assert "Stopped at the budget of 60 trials" in text and "What matters for Table A" in text
    for _, d in res.best.groupby("table"):  # ranked by the explorer's joint score
        assert list(d["rank"]) == [1, 2, 3]
        assert (np.diff((d.chi2 / d.dof).to_numpy()) >= 0).all()
        assert d.p_rank1.sum() == pytest.approx(1.0)
    table_a = res.best[res.best.table == "Table A"].iloc[0]
    assert (table_a.a, table_a.b) == ("z", "q") and table_a.verdict == "consistent"


def _halved_by_domination(res):
    """Every trial's fate at the 2-mission rung, derived again from the rung objectives the
    study stored: pruned exactly when no table's p was >= 0.05 there and at least half the
    trials that reached the rung before it (max 1) dominated it."""
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    store = JournalStorage(JournalFileBackend(str(res.out / search.JOURNAL)))
    trials = optuna.load_study(study_name=search.STUDY, storage=store).trials
    seen, pruned = [], 0
    for t in trials:
        own = t.user_attrs["rung_2"]
        beaten = sum(all(o <= v for o, v in zip(x, own, strict=True)) and x != own for x in seen)
        guard = max(t.user_attrs["rung_2_p"]) >= 0.05  # some table's test keeps it there
        expect = not guard and beaten >= max(1, (len(seen) + 1) // 2)
        assert (t.state.name == "PRUNED") == expect, t.number
        pruned += expect
        seen.append(own)
    assert 0 < pruned < len(trials)  # the halving is exercised, and keeps some


def _run(out, **kw):
    return search.run_search(
        MODEL, out, params=["k=0:1"], budget=8, objectives="combined", patience=100,
        seed=5, startup=3, importance_seeds=2, **FAST, **kw,
    )  # fmt: skip


def test_same_seed_same_trials_and_a_killed_search_resumes_to_them(tmp_path, monkeypatch):
    a = _run(tmp_path / "a")
    b = _run(tmp_path / "b")
    ta = pd.read_csv(tmp_path / "a" / search.SEARCH)
    pd.testing.assert_frame_equal(ta, pd.read_csv(tmp_path / "b" / search.SEARCH))
    assert (ta.state == "pruned").any()  # the halving pruned some (it is exercised)
    # only trials the test rejected at the rung they stopped at (their last stats)
    assert (ta.p[ta.state == "pruned"] < 0.05).all() and (ta.p[ta.state == "pruned"] >= 0).all()
    assert a.summary.ran == b.summary.ran > 0

    calls = {"n": 0}
    evaluate = search._Missions.evaluate

    def killed(self, reading, values, seed, missions):  # the 6th evaluation is killed
        calls["n"] += 1
        if calls["n"] == 6:
            self.run(reading, values, seed, missions)  # its missions are stored, then Ctrl+C
            raise KeyboardInterrupt
        return evaluate(self, reading, values, seed, missions)

    monkeypatch.setattr(search._Missions, "evaluate", killed)
    with pytest.raises(KeyboardInterrupt):
        _run(tmp_path / "c")
    monkeypatch.setattr(search._Missions, "evaluate", evaluate)
    c = _run(tmp_path / "c")
    tc = pd.read_csv(tmp_path / "c" / search.SEARCH)
    # the same trials in the same order (Optuna's trial numbers skip the killed one)
    pd.testing.assert_frame_equal(ta.drop(columns="number"), tc.drop(columns="number"))
    assert c.summary.already_done > 0  # the killed trial's stored missions were reused
    # the default storage is the journal file in the folder, nothing else
    top = {p.name for p in (tmp_path / "c").iterdir()}
    assert top == {
        ".lock", "search.journal", "search.json", "search.csv", "front.csv", "best.csv",
        "importances.csv", "search.md", "trials",
    }  # fmt: skip


def test_a_trial_s_missions_are_the_same_on_every_engine(tmp_path):
    """The missions inside a trial go through the sweep engine: two worker processes give
    the serial search's trials, scores and best readings, byte for byte."""
    kw = dict(params=["k=0:1"], budget=4, objectives="combined", patience=100, seed=5,
              startup=3, importance_seeds=2, figures=False, min_missions=2,
              max_missions=4)  # fmt: skip
    search.run_search(MODEL, tmp_path / "serial", engine="serial", **kw)
    search.run_search(MODEL, tmp_path / "processes", engine="processes", workers=2, **kw)
    for name in (search.SEARCH, search.BEST):
        a, b = (tmp_path / e / name for e in ("serial", "processes"))
        assert a.read_bytes() == b.read_bytes(), name


def test_trial_seeds_come_from_the_reading_and_the_parameter_bits():
    s = search.trial_seed(0, 5, [0.25])
    assert s == search.trial_seed(0, 5, [0.25])
    assert s != search.trial_seed(0, 5, [np.nextafter(0.25, 1)])
    assert s != search.trial_seed(0, 6, [0.25]) != search.trial_seed(1, 5, [0.25])


def test_front_bookkeeping_on_known_points():
    v = np.array([[3.0, 3.0], [1.0, 4.0], [2.0, 2.0], [2.0, 2.0], [5.0, 0.5], [4.0, 4.0]])
    assert search.improved_front(v).tolist() == [True, True, True, False, True, False]
    assert search.on_front(v).tolist() == [False, True, True, True, True, False]
    assert search._rungs(2, 8) == [2, 4, 8] and search._rungs(2, 6) == [2, 4, 6]
    assert search._rungs(3, 3) == [3]


def test_other_settings_in_the_folder_are_refused(tmp_path):
    search.run_search(
        MODEL, tmp_path / "a", params=["k=0:1"], budget=2, objectives="combined",
        seed=5, startup=3, importance_seeds=2, **FAST,
    )  # fmt: skip
    with pytest.raises(ValueError, match=r"other settings \(max_missions\)"):
        search.run_search(
            MODEL, tmp_path / "a", params=["k=0:1"], budget=2, objectives="combined",
            seed=5, startup=3, engine="serial", figures=False, max_missions=8,
        )  # fmt: skip


def test_a_lock_a_killed_search_left_is_removed_whatever_the_path(tmp_path):
    """Optuna's journal lock is a symlink to the journal: one left by a kill, made from a
    relative --out, dangles, and Optuna's stale-lock check spun on it forever. The search
    opens its journal by its absolute path and, holding the folder's lock, removes a stale
    journal lock first (a subprocess, so that a regression fails by its timeout)."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    argv = [sys.executable, "-m", "abm", "search", MODEL, "--out", "s", "--engine", "serial",
            "--objectives", "combined", "--seed", "4", "--no-progress", "--budget"]  # fmt: skip
    path = os.pathsep.join(filter(None, [str(Path(__file__).parent), os.environ.get("PYTHONPATH")]))
    env = {**os.environ, "PYTHONPATH": path}
    first = subprocess.run([*argv, "2"], cwd=tmp_path, env=env, capture_output=True, text=True,
                           timeout=300)  # fmt: skip
    assert first.returncode == 0, first.stderr[-2000:]
    lock = tmp_path / "s" / "search.journal.lock"
    os.symlink("s/search.journal", lock)  # as Optuna made it from --out s, never released
    again = subprocess.run([*argv, "3"], cwd=tmp_path, env=env,
                           capture_output=True, text=True, timeout=300)  # fmt: skip
    assert again.returncode == 0, again.stderr[-2000:]
    assert "3 trials" in again.stdout and not lock.is_symlink()


def test_another_study_s_folder_and_a_damaged_journal_are_refused_in_one_line(tmp_path):
    def _run(out, budget):
        return search.run_search(MODEL, out, budget=budget, objectives="combined", seed=5,
                                 startup=3, importance_seeds=2, **FAST)  # fmt: skip

    (tmp_path / "ex").mkdir()
    (tmp_path / "ex" / "explore.json").write_text("{}")
    with pytest.raises(ValueError, match=r"holds an explore study \(explore.json\), not a search"):
        _run(tmp_path / "ex", 1)
    assert {p.name for p in (tmp_path / "ex").iterdir()} == {"explore.json"}
    _run(tmp_path / "j", 1)
    journal = tmp_path / "j" / search.JOURNAL
    journal.write_text("{not json\n" + journal.read_text())
    with pytest.raises(ValueError, match=r"search.journal' is not a readable search journal"):
        _run(tmp_path / "j", 2)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--param", "k=1:0"], "k high must be in (1, inf); got 0.0"),
        (["--param", "k"], "--param must look like name=low:high; got 'k'"),
        (["--param", "nope=0:1"], "has no parameter 'nope'"),
        (["--log", "k", "--param", "k=0:1"], "--log k: a log-uniform prior needs low > 0"),
        (["--storage", "redis://x"], "storage must be an RDB URL"),
        (["--min-missions", "8", "--max-missions", "4"], "--min-missions 8 is above"),
    ],
)
def test_bad_options_are_one_line_refusals(tmp_path, capsys, argv, message):
    out = tmp_path / "s"
    code = main(["search", MODEL, "--out", str(out), "--engine", "serial", *argv])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and message in err
    assert not out.exists()


def test_the_stopping_rule_ends_a_search_whose_front_stopped_moving(tmp_path):
    res = search.run_search(
        MODEL, tmp_path / "s", params=["k=0:1"], budget=40, objectives="combined",
        patience=5, seed=0, startup=3, importance_seeds=2, **FAST,
    )  # fmt: skip
    t = res.table
    assert res.stopped == "patience" and len(t) < 40
    # the last 5 trials improved nothing; the one before them did (else it stopped earlier)
    assert not t.improved_front.tail(5).any()
    assert res.meta["last_improved"] == t.trial[t.improved_front].max() < len(t) - 5
    assert (
        "Stopped by the rule: the last 5 trials did not improve the front"
        in (tmp_path / "s" / search.REPORT).read_text()
    )


def test_a_shared_rdb_study_is_resumed_and_an_unreachable_one_refused(tmp_path, capsys):
    url = f"sqlite:///{tmp_path / 'study.db'}"
    kw = dict(params=["k=0:1"], objectives="combined", seed=2, startup=3, storage=url)
    first = search.run_search(MODEL, tmp_path / "w1", budget=2, importance_seeds=2, **kw, **FAST)
    more = search.run_search(MODEL, tmp_path / "w1", budget=4, importance_seeds=2, **kw, **FAST)
    assert len(first.table) == 2 and len(more.table) == 4
    # the first two trials are kept as they were (only the front moved on)
    keep = [c for c in first.table if c != "on_front"]
    pd.testing.assert_frame_equal(more.table.head(2)[keep], first.table[keep])
    assert not (tmp_path / "w1" / search.JOURNAL).exists()
    bad = "postgresql://u:p@127.0.0.1:1/db"
    code = main(["search", MODEL, "--storage", bad, "--out", str(tmp_path / "w2")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "cannot be opened" in err
    assert not (tmp_path / "w2").exists()


def test_two_workers_started_together_share_one_rdb_study(tmp_path):
    """Two `abm search` processes on one fresh SQLite study, started at once: both make or
    load it and the study ends at the budget, or one over where both asked their last trial
    in the same instant (a worker counts the other's running trials, not the one it is
    about to ask). Both races are timing-dependent: this run may or may not meet them (the
    table-creation race, "table studies already exists" or "UNIQUE constraint failed:
    alembic_version.version_num", made this test fail under load before the loser
    retried)."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    import optuna

    url = f"sqlite:///{tmp_path / 'study.db'}"
    path = os.pathsep.join(filter(None, [str(Path(__file__).parent), os.environ.get("PYTHONPATH")]))
    env = {**os.environ, "PYTHONPATH": path}
    argv = [sys.executable, "-m", "abm", "search", MODEL, "--storage", url, "--engine",
            "serial", "--objectives", "combined", "--seed", "3", "--budget", "6",
            "--no-progress"]  # fmt: skip
    pipe = dict(cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    procs = [subprocess.Popen([*argv, "--out", f"w{k}"], **pipe) for k in (1, 2)]
    for proc in procs:
        _, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err[-2000:]
    study = optuna.load_study(study_name=search.STUDY, storage=url)
    assert 6 <= len(study.trials) <= 7
    assert all(t.state.is_finished() for t in study.trials)


def test_the_command_searches_readings_alone_and_says_how_to_resume(tmp_path, capsys, monkeypatch):
    out = tmp_path / "s"
    argv = ["search", MODEL, "--out", str(out), "--engine", "serial", "--budget", "3",
            "--objectives", "combined", "--seed", "4", "--no-progress"]  # fmt: skip
    assert main(argv) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[-1].startswith("abm search: ") and "root seed 4; 3 trials" in lines[-1]
    table = pd.read_csv(out / search.SEARCH)
    assert list(table.columns[3:6]) == ["a", "b", "c"] and len(table) == 3
    assert not any(c.startswith("param.") for c in table.columns)  # no --param: readings only

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(search, "run_search", interrupted)
    assert main([*argv[:-3], "--budget", "5", "--no-progress"]) == 130
    err = capsys.readouterr().err
    assert "interrupted; re-run the same command to resume (root seed" in err


def test_abm_folder_names_a_search_and_its_trial_folders(found, capsys):
    """``abm folder`` on a search: the study, then each trial's sweep folder (two levels
    down, ``trials/<seed>/``), written at today's layout."""
    assert main(["folder", str(found.out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    trials = {p.name for p in (found.out / search.TRIALS).iterdir()}
    assert lines[0].endswith(f"search study, {len(trials)} sweep folder(s)")
    assert len(lines) == 1 + len(trials) and all("layout 2" in line for line in lines[1:])


def test_an_objective_equal_on_every_trial_gets_no_importances():
    """One reading proposed again and again: fANOVA has no variance to share out (it raises
    "zero total variance"); that objective gets no rows, the other its importances."""
    import optuna

    study = optuna.create_study(directions=["minimize", "minimize"])
    for i in range(6):
        t = study.ask()
        x = t.suggest_categorical("x", ["p", "q"])
        t.suggest_float("y", 0, 1)
        study.tell(t, [1.0, float(i) + (x == "q")])
    imp = search.importances(study, study.trials, ["flat", "moving"], 2)
    assert set(imp.objective) == {"moving"} and set(imp.parameter) == {"x", "y"}


def test_the_pruner_keeps_a_trial_the_test_cannot_yet_reject_whatever_its_rank():
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(pruner=search.counted_halving(2))

    def trial_at(value: float, p: float) -> bool:
        t = study.ask()
        t.set_user_attr("stats", {"p": p})
        t.report(value, step=2)
        pruned = t.should_prune()
        if pruned:
            study.tell(t, state=optuna.trial.TrialState.PRUNED)
        else:
            study.tell(t, value)
        return pruned

    assert not any(trial_at(v, 0.5) for v in (1.0, 1.1, 1.2, 1.3))  # the best so far
    assert trial_at(9.0, 0.01)  # the worst, rejected by the test: halving prunes it
    assert not trial_at(9.0, 0.2)  # as bad, but consistent at this rung: kept
