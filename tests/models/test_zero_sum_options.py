"""The zero-sum game's options declared once (models/zero_sum/reading.py): the model's checks
and the explore space come from the declarations, the docs table is up to date, and every
explored value of every option changes the run."""

from __future__ import annotations

from itertools import product
from pathlib import Path

import pytest

from abm.errors import UsageError
from abm.options import options_page, schema_of
from analysis.readings import zero_sum as zero_sum_spec
from models.zero_sum import ZeroSumGameModel
from models.zero_sum.reading import ZeroSumReading, reading_params

ROOT = Path(__file__).resolve().parents[2]
SCHEMA = schema_of(ZeroSumReading)

#: The explore space as analysis/readings.py wrote it out by hand before the declarations
#: (issue 29): the derived space must be this one, in this order, so that every reading
#: number keeps its meaning.
HAND_WRITTEN = {
    "eta": [0.05, 0.1, 0.3, 1.0],
    "update_order": ["paper", "beliefs-first"],
    "mappings": ["paper", "identity"],
}
HAND_WRITTEN_QUICK = {**HAND_WRITTEN, "eta": [0.1, 1.0]}


@pytest.mark.parametrize("quick, hand", [(False, HAND_WRITTEN), (True, HAND_WRITTEN_QUICK)])
def test_the_explore_space_is_the_one_the_reading_numbers_were_given_in(quick, hand):
    spec = zero_sum_spec(quick=quick)
    assert spec.choices == hand
    assert list(spec.choices) == list(hand)  # the same order: the last varies fastest
    expected = [dict(zip(hand, values, strict=True)) for values in product(*hand.values())]
    assert spec.readings() == expected
    assert [spec.reading(i) for i in range(len(expected))] == expected


def test_a_reading_goes_to_the_model_s_parameters():
    r = {"eta": 1.0, "update_order": "beliefs-first", "mappings": "identity"}
    params = reading_params(r)
    assert params == {"eta": 1.0, "update_order": "beliefs-first", "mapping_a": "identity",
                      "mapping_b": "identity"}  # fmt: skip
    assert r["mappings"] == "identity"  # the reading itself is left as it was
    assert zero_sum_spec().to_params(dict(r)) == params


def test_the_options_page_is_up_to_date():
    page = (ROOT / "docs" / "scenarios" / "zero-sum-options.md").read_text()
    assert page == options_page(ZeroSumReading, "The zero-sum options")


@pytest.mark.parametrize(
    "params, message",
    [({"eta": 0.0}, r"eta must be in \(0, 1\]; got 0"),
     ({"eta": "fast"}, "eta must be a real number; got 'fast'"),
     ({"update_order": "random"}, "update_order must be one of 'paper', 'beliefs-first'; got"),
     ({"mapping_a": "pseudo"}, "mapping_a must be one of 'paper', 'identity'; got 'pseudo'"),
     ({"mapping_b": "pseudo"}, "mapping_b must be one of 'paper', 'identity'; got 'pseudo'")],
)  # fmt: skip
def test_a_bad_option_is_refused_naming_it_and_its_accepted_values(params, message):
    with pytest.raises(UsageError, match=message):
        ZeroSumGameModel(**params)


@pytest.mark.parametrize(
    "field, bad, message",
    [("eta", 1.5, r"eta must be in \(0, 1\]; got 1.5"),
     ("update_order", "random", "update_order must be one of 'paper', 'beliefs-first'"),
     ("mappings", "pseudo", "mappings must be one of 'paper', 'identity'")],
)  # fmt: skip
def test_the_reading_checks_each_option_where_it_is_made(field, bad, message):
    with pytest.raises(UsageError, match=message):
        ZeroSumReading(**{field: bad})


def test_every_explored_value_changes_the_run_and_the_defaults_are_the_model_s():
    """Each option's every other explored value gives another run (300 plays, seed 3); the
    declared defaults given explicitly give the default run to the bit."""

    def run(**reading):
        model = ZeroSumGameModel(n_iterations=300, rng=3, **reading_params(reading))
        return repr(model.run()), repr(model.game.a.traits.tolist())

    default = run()
    assert run(**{o.name: o.default for o in SCHEMA.options}) == default
    for opt in SCHEMA.options:
        assert opt.explore, opt.name  # every option is explored
        for value in opt.explore:
            if value != opt.default:
                assert run(**{opt.name: value}) != default, (opt.name, value)


def test_the_model_takes_the_declared_defaults():
    m = ZeroSumGameModel(n_iterations=1, rng=0)
    assert (m.eta, m.update_order) == (SCHEMA.by_name["eta"].default,
                                       SCHEMA.by_name["update_order"].default)  # fmt: skip
    paper = ZeroSumGameModel(n_iterations=1, rng=0, mapping_a="paper", mapping_b="paper")
    assert (m.mapping_a == paper.mapping_a).all() and (m.mapping_b == paper.mapping_b).all()
