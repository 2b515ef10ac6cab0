"""abm.explore.load_spec: a model class declares its reading space next to itself (a
classmethod ``explore_spec``), for `abm explore` given ``package.module:Class``; the
``abm.explore`` entry point still wins for the names it registers."""

from __future__ import annotations

from typing import ClassVar

import pandas as pd
import pytest

from abm.cli import main
from abm.explore import ExploreSpec, Target, load_spec, run_explore
from abm.model import ScenarioModel
from abm.validation import check_choice, check_number

HERE = "test_explore_spec_classmethod"


class CoinModel(ScenarioModel):
    """Written in a test module as a user would, registered nowhere: a ``bias`` reading
    sets the mean of ``heads`` (a fraction of 20 tosses); ``n`` scales it (a condition)."""

    BIASES: ClassVar[dict[str, float]] = {"fair": 0.5, "loaded": 0.8}

    def __init__(self, *, bias="fair", n=1, offset=0.0, rng=None):
        super().__init__(rng=rng)
        self.bias = check_choice("bias", bias, self.BIASES)
        self.n = n
        self.offset = check_number("offset", offset)

    def step(self):
        self.running = False

    def metrics(self):
        tosses = self.rng.random(20) < self.BIASES[self.bias]
        return {"heads": self.n * float(tosses.mean()) + self.offset}

    @classmethod
    def explore_spec(cls, quick: bool = False) -> ExploreSpec:
        return ExploreSpec(
            scenario=cls,
            choices={"bias": ["fair"] if quick else ["fair", "loaded"]},
            to_params=dict,
            targets=[
                Target("Lab", "heads_n1", "heads", 0.8, 0.02, {"n": 1}),
                Target("Lab", "heads_n2", "heads", 1.6, 0.04, {"n": 2}),
            ],
            replications=6,
        )


class Undeclared(ScenarioModel):
    def step(self):
        self.running = False


class Inherits(CoinModel):
    """Inherits the classmethod: its spec is its own (scenario=cls)."""


class NamesAnother(CoinModel):
    @classmethod
    def explore_spec(cls, quick: bool = False) -> ExploreSpec:
        return ExploreSpec("zero-sum", {"x": [1]}, dict, [Target("T", "t", "m", 1.0, 1.0)])


class PlainMethod(CoinModel):
    def explore_spec(self, quick: bool = False):  # forgot @classmethod
        return CoinModel.explore_spec(quick)


class NotASpec(CoinModel):
    @classmethod
    def explore_spec(cls, quick: bool = False):
        return {"choices": {}}


def test_a_class_reference_loads_its_classmethod_spec():
    spec = load_spec(f"{HERE}:CoinModel")
    assert spec.scenario == f"{HERE}:CoinModel"  # what the user typed, run by the sweep
    assert spec.readings() == [{"bias": "fair"}, {"bias": "loaded"}]
    assert load_spec(f"{HERE}:CoinModel", quick=True).readings() == [{"bias": "fair"}]
    assert load_spec(CoinModel).scenario is CoinModel  # the class itself, from Python
    assert load_spec(Inherits).scenario is Inherits


def test_registered_names_still_come_from_the_entry_point():
    spec = load_spec("zero-sum", quick=True)
    assert spec.scenario == "zero-sum" and spec.targets


@pytest.mark.parametrize(
    ("scenario", "message"),
    [
        (f"{HERE}:Undeclared", "declares no reading space (add a classmethod explore_spec"),
        ("foraging", "scenario 'foraging' declares no reading space"),
        (f"{HERE}:NamesAnother", "NamesAnother.explore_spec names the scenario 'zero-sum'"),
        (f"{HERE}:NotASpec", "must be an abm.explore.ExploreSpec; got dict"),
        (f"{HERE}:PlainMethod", "PlainMethod.explore_spec must be a classmethod"),
        (f"{HERE}:Missing", "cannot import the model"),
        ("nope", "scenario must be one of"),
    ],
)
def test_what_declares_no_usable_reading_space_is_one_line(scenario, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(".", r"\.")):
        load_spec(scenario)


def test_explore_runs_and_ranks_a_class_reference(tmp_path):
    res = run_explore(f"{HERE}:CoinModel", tmp_path / "ex", seed=1, engine="serial",
                      progress=False)  # fmt: skip
    t = res.table
    assert list(t["bias"]) == ["loaded", "fair"]  # the loaded coin gives the lab's numbers
    loaded = t.iloc[0]
    assert loaded["heads_n1"] == pytest.approx(0.8, abs=0.1)
    assert loaded["heads_n2"] == pytest.approx(1.6, abs=0.2)
    assert t.iloc[1]["verdict_lab"] == "rejected"
    assert res.summary.ran == 2 * 2 * 6  # readings x conditions x replications


def test_the_cli_explores_and_prints_targets_of_a_class_reference(tmp_path, capsys):
    ref = f"{HERE}:CoinModel"
    assert main(["explore", ref, "--print-targets"]) == 0
    assert capsys.readouterr().out.splitlines() == [
        "table,name,value,se", "Lab,heads_n1,0.8,0.02", "Lab,heads_n2,1.6,0.04"
    ]  # fmt: skip
    out = tmp_path / "ex"
    args = ["explore", ref, "-r", "3", "--seed", "2", "--out", str(out), "--engine", "serial",
            "--no-progress"]  # fmt: skip
    assert main(args) == 0
    assert "12 run(s) done" in capsys.readouterr().out
    assert list(pd.read_csv(out / "explore.csv")["bias"]) == ["loaded", "fair"]
    assert main(["explore", f"{HERE}:Undeclared", "--print-targets"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "declares no reading space" in err[0]


def test_the_cli_runs_sensitivity_on_a_class_reference(tmp_path, capsys):
    out = tmp_path / "sa"
    args = ["sensitivity", f"{HERE}:CoinModel", "--method", "morris", "--param", "n=1:3",
            "--param", "offset=0:1",
            "--samples", "4", "-r", "2", "--seed", "1", "--out", str(out), "--engine", "serial",
            "--no-progress"]  # fmt: skip
    assert main(args) == 0
    indices = pd.read_csv(out / "indices.csv")
    assert set(indices["parameter"]) == {"n", "offset", "(null)"}
    assert set(indices["metric"]) == {"heads"}
