"""The tracking reading space of `abm explore` (analysis/readings.py): every gap of sec. 4.5
a choice, too large to list, screened and run through the command line."""

from __future__ import annotations

import math
from dataclasses import fields

import pandas as pd
import pytest

from abm.cli import main
from abm.explore import ReadingSpace, load_spec, screened
from models.tracking.model import Reading, TargetTrackingModel, reading_from

NEW = ("robot_updates", "e3_form", "utility_form", "renormalise", "shield_radius")
NEVER_EXPLORED = ("skip_first_update", "fear_bump", "trait_tol", "gradient_floor")
#: the space before these choices (its readings are the first ones, in order)
EARLIER = 12288


def test_the_space_holds_every_new_field_at_its_default_first():
    spec = load_spec("tracking")
    names = {f.name for f in fields(Reading)}
    assert set(NEW + NEVER_EXPLORED) <= set(spec.choices)
    assert set(spec.choices) - {"target"} <= names
    default = Reading()
    for name, opts in spec.choices.items():
        if name != "target":
            assert opts[0] == getattr(default, name), name
            assert len(opts) == len(set(map(repr, opts))) >= 2, name
    assert spec.size() == math.prod(len(o) for o in spec.choices.values()) == EARLIER * 1152
    # reading 0 is the calibrated preset; the first 12288 are the earlier space
    first = spec.to_params(spec.reading(0))
    assert reading_from(first["reading"]) == Reading() and len(first) == 1
    assert all(spec.reading(EARLIER - 1)[c] == spec.choices[c][0] for c in NEW + NEVER_EXPLORED)
    assert spec.reading(EARLIER)["gradient_floor"] == spec.choices["gradient_floor"][1]
    # every reading the space can name builds a model
    space = ReadingSpace(spec)
    for i in (1, 4_000_000, len(space) - 1):
        TargetTrackingModel(n_robots=3, rng=0, **spec.to_params(space[i]))
    assert space[-1] == spec.reading(len(space) - 1) and len(space[:3]) == 3


def test_too_large_to_list_whole_and_the_quick_space_stays_small():
    with pytest.raises(ValueError, match=r"14155776 readings .*--screen N"):
        load_spec("tracking").readings()
    quick = load_spec("tracking", quick=True)
    assert quick.size() == len(quick.readings()) == 8
    assert list(ReadingSpace(quick)) == quick.readings()
    assert [quick.reading(i) for i in range(8)] == quick.readings()


def test_a_screen_of_the_full_space_is_balanced_and_holds_the_preset():
    spec = load_spec("tracking")
    sub = screened(spec, 60, seed=65000)
    rows = sub.readings()
    assert len(rows) == sub.size() == 60 and rows[0] == spec.reading(0)
    assert len({repr(sorted(r.items(), key=str)) for r in rows}) == 60
    assert rows == screened(spec, 60, seed=65000).readings() != screened(spec, 60).readings()
    for name, opts in spec.choices.items():
        counts = pd.Series([repr(r[name]) for r in rows]).value_counts()
        assert len(counts) == len(opts), name  # every option run
        assert counts.max() - counts.min() <= 2, name  # balanced to within the preset's row
    assert "Screened: 60 of 14155776." in sub.notes
    with pytest.raises(ValueError, match="already a screened"):
        screened(sub, 10)


def test_abm_explore_tracking_screens_the_space_from_the_command_line(tmp_path, capsys):
    out = tmp_path / "ex"
    args = ["explore", "tracking", "--screen", "3", "-r", "1", "--seed", "5", "--out", str(out),
            "--engine", "serial", "--no-progress"]  # fmt: skip
    assert main(args) == 0
    header = capsys.readouterr().out.splitlines()[0].split()
    assert header.count("p_high_form") == 1 and "p_table_7" in header  # a choice, once
    table = pd.read_csv(out / "explore.csv")
    assert len(table) == 3 and set(NEW) <= set(table.columns)
    assert (table["robot_updates"] == "sequential").any()  # the preset is in
    assert main(args) == 0  # resumes with the same subset: nothing to run
    assert "0 run(s) done, 18 already stored" in capsys.readouterr().out
    assert main(["explore", "tracking", "--out", str(tmp_path / "all"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--screen N" in err[0]
