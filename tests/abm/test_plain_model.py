"""A plain ``mesa.Model`` (no ``run()``, no ``metrics()``) runs and sweeps as Mesa's own
``batch_run`` runs it: Mesa's example models, and models written outside this repository
as Mesa's tutorial writes them (``seed=`` or ``rng=``), give the numbers batch_run gives
for the same seed, their DataCollector frames, and a sweep's table."""

from __future__ import annotations

import multiprocessing
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import mesa
import pandas as pd
import pytest
from mesa.examples.basic.boltzmann_wealth_model.model import BoltzmannScenario, BoltzmannWealth
from mesa.examples.basic.schelling.model import Schelling, SchellingScenario

from abm.cli import main
from abm.model import PLAIN_MAX_STEPS, build_model, run_model
from abm.sweep import Sweep, read_agents, read_results, rerun, run_sweep

BOLTZMANN = "mesa.examples.basic.boltzmann_wealth_model.model:BoltzmannWealth"
SCHELLING = "mesa.examples.basic.schelling.model:Schelling"

#: Models written as Mesa's tutorial writes them, in a module outside the repository.
TUTORIAL = textwrap.dedent(
    '''
    """Mesa's tutorial models, as a user writes them."""

    import mesa


    def compute_gini(model):
        wealths = sorted(agent.wealth for agent in model.agents)
        n = len(wealths)
        b = sum(x * (n - i) for i, x in enumerate(wealths)) / (n * sum(wealths))
        return 1 + (1 / n) - 2 * b


    class MoneyAgent(mesa.Agent):
        def __init__(self, model):
            super().__init__(model)
            self.wealth = 1

        def step(self):
            cells = self.model.grid.get_neighborhood(self.pos, moore=True, include_center=False)
            self.model.grid.move_agent(self, self.random.choice(cells))
            mates = self.model.grid.get_cell_list_contents([self.pos])
            if self.wealth > 0 and len(mates) > 1:
                self.random.choice(mates).wealth += 1
                self.wealth -= 1


    def populate(model, n, width, height):
        model.grid = mesa.space.MultiGrid(width, height, True)
        for _ in range(n):
            xy = (model.random.randrange(width), model.random.randrange(height))
            model.grid.place_agent(MoneyAgent(model), xy)
        model.datacollector = mesa.DataCollector(
            model_reporters={"Gini": compute_gini}, agent_reporters={"Wealth": "wealth"}
        )


    class MoneyModel(mesa.Model):
        """The tutorial's: seed=, collect() before each step."""

        def __init__(self, n=10, width=10, height=10, seed=None):
            super().__init__(seed=seed)
            populate(self, n, width, height)

        def step(self):
            self.datacollector.collect(self)
            self.agents.shuffle_do("step")


    class RngMoneyModel(mesa.Model):
        """Mesa 3.5's spelling: rng=, collect() after each step (and once at the start)."""

        def __init__(self, n=10, width=10, height=10, rng=None):
            super().__init__(rng=rng)
            populate(self, n, width, height)
            self.datacollector.collect(self)

        def step(self):
            self.agents.shuffle_do("step")
            self.datacollector.collect(self)


    class StopsEarly(RngMoneyModel):
        """Stops itself (running = False) once the poorest agent is broke, or after limit."""

        def __init__(self, n=10, width=10, height=10, limit=10**6, rng=None):
            super().__init__(n, width, height, rng=rng)
            self.limit = limit

        def step(self):
            super().step()
            if min(a.wealth for a in self.agents) == 0 or self.steps >= self.limit:
                self.running = False


    class Unseedable(mesa.Model):
        """Takes no rng= or seed=: its runs cannot be seeded."""

        def __init__(self, n=3):
            super().__init__()


    class NoCollector(mesa.Model):
        """No DataCollector at all; stops after n steps."""

        def __init__(self, n=4, rng=None):
            super().__init__(rng=rng)
            self.n = n
            self.total = 0.0

        def step(self):
            self.total += self.random.random()
            self.running = self.steps < self.n
    '''
)


@pytest.fixture(scope="module")
def tutorial(tmp_path_factory):
    """The tutorial module, importable as ``tutorial_models`` (its folder on sys.path)."""
    folder = tmp_path_factory.mktemp("outside")
    (folder / "tutorial_models.py").write_text(TUTORIAL)
    sys.path.insert(0, str(folder))
    import importlib

    module = importlib.import_module("tutorial_models")
    yield module
    sys.path.remove(str(folder))
    sys.modules.pop("tutorial_models", None)


@pytest.fixture(autouse=True)
def keep_start_method():
    """batch_run sets the multiprocessing start method to spawn globally; put it back."""
    before = multiprocessing.get_start_method(allow_none=True)
    yield
    multiprocessing.set_start_method(before, force=True)


def batch_row(model_cls, params, seed, steps) -> dict:
    """The one row ``mesa.batch_run`` returns for one seed (model variables only)."""
    rows = mesa.batch_run(
        model_cls,
        params,
        number_processes=1,
        data_collection_period=-1,
        max_steps=steps,
        display_progress=False,
        rng=[seed],
    )
    assert rows, "batch_run returned no rows"
    return rows[0]


def ours(model_cls, params, seed, steps):
    model = build_model(model_cls, params, seed)
    return run_model(model, steps), model


# Mesa 3.5.1's examples take their parameters as a Scenario (__init__(self, scenario=None)),
# which batch_run cannot build: it passes rng= (or seed=) to __init__ itself. These thin
# adapters take keywords and rng, as batch_run expects, and build the same model.
class BoltzmannKw(BoltzmannWealth):
    def __init__(self, rng=None, **params):
        super().__init__(scenario=BoltzmannScenario(rng=rng, **params))


class SchellingKw(Schelling):
    def __init__(self, rng=None, **params):
        super().__init__(scenario=SchellingScenario(rng=rng, **params))


def test_batch_run_cannot_build_mesas_own_examples():
    with pytest.raises(TypeError, match="unexpected keyword argument 'rng'"):
        batch_row(BoltzmannWealth, {}, 1, 2)


@pytest.mark.parametrize(
    ("model_cls", "adapter", "params", "steps"),
    [
        (BoltzmannWealth, BoltzmannKw, {"n": 30}, 15),
        (Schelling, SchellingKw, {"density": 0.6, "width": 12, "height": 12}, 40),
    ],
)
def test_mesas_examples_give_batch_runs_numbers(model_cls, adapter, params, steps):
    for seed in (3, 11):
        metrics, model = ours(model_cls, params, seed, steps)
        row = batch_row(adapter, params, seed, steps)
        assert metrics == {k: row[k] for k in model.datacollector.model_reporters}
        assert set(metrics) == set(model.datacollector.model_reporters)
    assert ours(model_cls, params, 3, steps)[0] == ours(model_cls, params, 3, steps)[0]


def test_the_tutorials_models_give_batch_runs_numbers(tutorial):
    for name in ("MoneyModel", "RngMoneyModel"):
        cls = getattr(tutorial, name)
        for seed in (1, 2, 3):
            with pytest.warns(FutureWarning) if name == "MoneyModel" else _nothing():
                metrics, model = ours(cls, {"n": 12}, seed, 25)
                row = batch_row(cls, {"n": 12}, seed, 25)
            assert model.steps == 25  # max_steps is the number of steps, as in batch_run
            assert metrics == {"Gini": row["Gini"]}
            # batch_run's "Step" is the model time of the last collect(): 25 for both
            # (Mesa counts a step before step() runs, so the tutorial's collect() at the
            # start of step 25 is at time 25, before that step's moves).
            assert row["Step"] == 25


def test_same_seed_same_numbers_other_seed_other_numbers(tutorial):
    for cls in (tutorial.RngMoneyModel, BoltzmannWealth):
        a = [ours(cls, {"n": 40}, seed, 30)[0]["Gini"] for seed in range(6)]
        b = [ours(cls, {"n": 40}, seed, 30)[0]["Gini"] for seed in range(6)]
        assert a == b and len(set(a)) > 1


def test_a_model_that_stops_itself_stops_where_batch_run_stops(tutorial):
    metrics, model = ours(tutorial.StopsEarly, {}, 5, None)
    assert not model.running and 0 < model.steps < PLAIN_MAX_STEPS
    row = batch_row(tutorial.StopsEarly, {}, 5, PLAIN_MAX_STEPS)
    assert metrics == {"Gini": row["Gini"]} and row["Step"] == model.steps
    stopped_at = model.steps
    _, model = ours(tutorial.StopsEarly, {"limit": stopped_at - 1}, 5, None)
    assert model.steps == stopped_at - 1 and not model.running  # its own limit
    _, model = ours(tutorial.StopsEarly, {}, 5, stopped_at - 1)
    assert model.steps == stopped_at - 1 and model.running  # max_steps came first


def test_a_model_without_a_datacollector_reports_its_steps(tutorial):
    metrics, model = ours(tutorial.NoCollector, {"n": 7}, 1, None)
    assert metrics == {"steps": 7} and model.steps == 7
    assert ours(tutorial.NoCollector, {"n": 7}, 1, 3)[0] == {"steps": 3}
    # batch_run has nothing to return for it:
    with pytest.raises(AttributeError, match="datacollector"):
        batch_row(tutorial.NoCollector, {"n": 7}, 1, 10)


def test_plain_models_default_to_batch_runs_thousand_steps(tutorial):
    _, model = ours(tutorial.RngMoneyModel, {"n": 3}, 0, None)
    assert model.steps == PLAIN_MAX_STEPS == 1000


# --------------------------------------------------------------------------- abm run


def abm(*args, cwd):
    exe = shutil.which("abm", path=str(Path(sys.executable).parent))
    return subprocess.run([exe, *args], capture_output=True, text=True, timeout=120, cwd=cwd)


def test_abm_run_writes_a_tutorial_models_frames(tutorial, tmp_path):
    folder = Path(tutorial.__file__).parent
    out = tmp_path / "money.csv"
    done = abm("run", "tutorial_models:RngMoneyModel", "-p", "n=8", "--seed", "6", "--steps",
               "12", "--out", str(out), cwd=folder)  # fmt: skip
    assert done.returncode == 0, done.stderr
    metrics, model = ours(tutorial.RngMoneyModel, {"n": 8}, 6, 12)
    assert "tutorial_models:RngMoneyModel: 12 steps (seed 6)" in done.stdout
    shown = [line.split() for line in done.stdout.splitlines() if line.startswith("  Gini")]
    assert float(shown[0][1]) == pytest.approx(metrics["Gini"], rel=1e-4)
    frame = pd.read_csv(out, index_col=0)
    expected = model.datacollector.get_model_vars_dataframe()
    assert list(frame["seed"].unique()) == [6] and len(frame) == 13  # the start and 12 steps
    assert frame["Gini"].tolist() == pytest.approx(expected["Gini"].tolist(), rel=1e-12)
    agents = pd.read_csv(tmp_path / "money_agents.csv")
    assert len(agents) == 13 * 8 and agents.groupby("Step")["Wealth"].sum().eq(8).all()


def test_abm_run_writes_schellings_frames(tmp_path, capsys):
    out = tmp_path / "s.parquet"
    argv = ["run", SCHELLING, "-p", "density=0.5", "-p", "width=10", "-p", "height=10"]
    assert main([*argv, "--seed", "4", "--out", str(out)]) == 0
    metrics, model = ours(Schelling, {"density": 0.5, "width": 10, "height": 10}, 4, None)
    text = capsys.readouterr().out
    assert f"{SCHELLING}: {model.steps} steps (seed 4)" in text
    frame = pd.read_parquet(out)
    assert frame.iloc[-1]["pct_happy"] == metrics["pct_happy"]
    assert len(frame) == len(model.datacollector.get_model_vars_dataframe())
    assert set(pd.read_parquet(tmp_path / "s_agents.parquet").columns) >= {"agent_type"}


def test_abm_run_of_a_model_without_a_collector(tutorial, tmp_path):
    folder = Path(tutorial.__file__).parent
    done = abm("run", "tutorial_models:NoCollector", "--seed", "1", cwd=folder)
    assert done.returncode == 0 and "4 steps (seed 1)" in done.stdout
    assert "steps  4" in done.stdout
    refused = abm("run", "tutorial_models:NoCollector", "--out", str(tmp_path / "x.csv"),
                  cwd=folder)  # fmt: skip
    assert refused.returncode == 2
    assert refused.stderr.strip().splitlines() == [
        "abm: error: --out: NoCollector has no datacollector, so a run has no frames to "
        "write (its metrics are printed)"
    ]


def test_a_model_that_takes_no_seed_is_refused_in_one_line(tutorial):
    folder = Path(tutorial.__file__).parent
    done = abm("run", "tutorial_models:Unseedable", cwd=folder)
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1
    assert "Unseedable.__init__ takes neither rng= nor seed=, so its runs cannot be seeded" in (
        done.stderr
    )


# --------------------------------------------------------------------------- abm sweep


@pytest.mark.parametrize(
    ("model", "params", "steps"),
    [
        ("tutorial_models:MoneyModel", {"n": [5, 9]}, 10),
        ("tutorial_models:RngMoneyModel", {"n": [5, 9]}, 10),
        (BOLTZMANN, {"n": [10, 20]}, 8),
        (SCHELLING, {"density": [0.4, 0.7], "width": [8], "height": [8]}, 20),
    ],
)
def test_a_sweeps_table_holds_each_runs_metrics(tutorial, tmp_path, model, params, steps):
    sweep = Sweep(model, params, replications=2, seed=7, max_steps=steps, collect_agents=True)
    with pytest.warns(FutureWarning) if model.endswith(":MoneyModel") else _nothing():
        run_sweep(sweep, tmp_path / "o", engine="serial", progress=False)
    df = read_results(tmp_path / "o")
    assert len(df) == sweep.design.n_runs == 4 and (df["status"] == "ok").all()
    cls = sweep.model_cls
    for row in df.to_dict("records"):
        run = sweep.run(row["run_id"])
        with pytest.warns(FutureWarning) if model.endswith(":MoneyModel") else _nothing():
            metrics, m = ours(cls, run.params, run.seed, steps)
        assert {k: row[k] for k in metrics} == metrics
        assert row["model_steps"] == m.steps
    agents = read_agents(tmp_path / "o")
    assert set(agents["run_id"]) == set(df["run_id"])
    with pytest.warns(FutureWarning) if model.endswith(":MoneyModel") else _nothing():
        again, _ = rerun(tmp_path / "o", 3, model=cls)  # one run alone, from the folder
    assert {k: v for k, v in again.items() if k != "wall_time"} == {
        k: v for k, v in df.iloc[3].to_dict().items() if k != "wall_time"
    }


def test_the_sweep_command_runs_boltzmann_wealth(tmp_path, capsys):
    out = tmp_path / "b"
    argv = ["sweep", BOLTZMANN, "-p", "n=10,30", "-r", "2", "--max-steps", "6", "--seed", "2"]
    assert main([*argv, "--out", str(out), "--engine", "serial", "--no-progress"]) == 0
    df = read_results(out)
    assert sorted(df["n"]) == [10, 10, 30, 30] and df["Gini"].notna().all()
    assert (df["model_steps"] == 6).all()
    row = df.iloc[0]
    metrics, _ = ours(BoltzmannWealth, {"n": int(row["n"])}, int(row["seed"]), 6)
    assert metrics == {"Gini": row["Gini"]}


def test_a_sweep_refuses_a_parameter_mesas_scenario_lacks(tmp_path, capsys):
    assert main(["sweep", SCHELLING, "-p", "colour=1,2", "--out", str(tmp_path / "o")]) == 2
    assert "Schelling has no parameter 'colour'" in capsys.readouterr().err


# --------------------------------------------------------------------------- studies


def test_sensitivity_runs_a_plain_model(tutorial, tmp_path):
    folder = Path(tutorial.__file__).parent
    done = abm("sensitivity", "tutorial_models:RngMoneyModel", "--method", "morris",
               "--param", "n=5:20", "--param", "width=3:10", "--samples", "2", "--seed", "1",
               "--engine", "serial", "--no-progress", "--out", str(tmp_path / "s"),
               cwd=folder)  # fmt: skip
    assert done.returncode == 0, done.stderr
    indices = pd.read_csv(tmp_path / "s" / "indices.csv")
    assert set(indices["metric"]) == {"Gini"}
    assert {"n", "width"} <= set(indices["parameter"])
    assert (read_results(tmp_path / "s" / "runs")["model_steps"] == PLAIN_MAX_STEPS).all()


@pytest.mark.parametrize("spelling", ["--max-steps", "--steps"])
def test_every_command_that_runs_a_plain_model_takes_its_number_of_steps(
    tutorial, tmp_path, spelling
):
    # abm run spells it --steps, abm sweep --max-steps; each takes both, and sensitivity
    # takes them too (without, a plain model runs batch_run's 1000 steps)
    folder = Path(tutorial.__file__).parent
    sens = tmp_path / "s"
    done = abm("sensitivity", "tutorial_models:RngMoneyModel", "--method", "morris",
               "--param", "n=5:20", "--param", "width=3:10", "--samples", "2", "--seed", "1",
               spelling, "4",
               "--engine", "serial", "--no-progress", "--out", str(sens), cwd=folder)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert (read_results(sens / "runs")["model_steps"] == 4).all()
    out = tmp_path / "b"
    argv = ["sweep", BOLTZMANN, "-p", "n=10", spelling, "3", "--seed", "2", "--out", str(out)]
    assert main([*argv, "--engine", "serial", "--no-progress"]) == 0
    assert (read_results(out)["model_steps"] == 3).all()
    ran = abm("run", "tutorial_models:RngMoneyModel", "-p", "n=8", "--seed", "6", spelling,
              "5", cwd=folder)  # fmt: skip
    assert ran.returncode == 0 and "tutorial_models:RngMoneyModel: 5 steps (seed 6)" in ran.stdout


@pytest.mark.parametrize(
    "argv",
    [["explore", SCHELLING], ["calibrate", SCHELLING, "--param", "density=0.2:0.9"]],
)
def test_explore_and_calibrate_say_what_a_plain_model_lacks(argv, tmp_path, capsys):
    assert main([*argv, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "declares no reading space (add a classmethod explore_spec(cls, quick=False)" in err[0]
    assert "a plain mesa.Model does not name" in err[0]
    assert "docs/writing-a-scenario.md" in err[0]


class _nothing:
    """A context that checks nothing (the branch of ``pytest.warns`` for no warning)."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False
