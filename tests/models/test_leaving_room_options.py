"""The leaving room's options declared once (models/leaving_room/reading.py): the model's
checks, the kernel's record and the explore space come from the declarations."""

from __future__ import annotations

from itertools import product
from pathlib import Path

import pytest

from abm.options import options_page, schema_of
from analysis.readings import leaving_room as leaving_room_spec
from models.leaving_room import LeavingRoomModel
from models.leaving_room.model import PARAMS
from models.leaving_room.reading import RoomReading

ROOT = Path(__file__).resolve().parents[2]


#: The room's explore space as analysis/readings.py wrote it out by hand before it was built
#: from the declarations (issue 29): the same readings in the same order, so that every
#: reading number (stored explore folders, ``abm calibrate --readings``) keeps its meaning.
HAND_WRITTEN = {
    "conflict": ["all", "colliding", "pairs"],
    "moves": ["sequential", "simultaneous"],
    "carry_traits": [True, False],
}


@pytest.mark.parametrize("quick", [False, True])
def test_the_explore_space_is_the_one_the_reading_numbers_were_given_in(quick):
    spec = leaving_room_spec(quick=quick)
    assert spec.choices == HAND_WRITTEN == schema_of(RoomReading).explore_choices()
    assert list(spec.choices) == ["conflict", "moves", "carry_traits"]
    expected = [
        dict(zip(HAND_WRITTEN, values, strict=True)) for values in product(*HAND_WRITTEN.values())
    ]  # the last choice varying fastest
    assert spec.readings() == expected
    assert [spec.reading(i) for i in range(len(expected))] == expected
    assert expected[0] == {"conflict": "all", "moves": "sequential", "carry_traits": True}
    assert expected[9] == {"conflict": "pairs", "moves": "sequential", "carry_traits": False}


def test_the_options_page_is_up_to_date():
    page = (ROOT / "docs" / "scenarios" / "leaving-room-options.md").read_text()
    assert page == options_page(RoomReading, "The leaving-room options")


@pytest.mark.parametrize(
    "kw, code",
    [({}, (True, 0, False)), ({"conflict": "pairs", "moves": "simultaneous",
      "carry_traits": False}, (False, 2, True))],
)  # fmt: skip
def test_the_kernel_record_holds_the_codes_and_the_model_s_fields_by_name(kw, code):
    m = LeavingRoomModel(n_games=3, collect_every=2, rng=0, **kw)
    p = m.room.params[0]
    assert m.room.params.dtype == PARAMS
    assert (bool(p["carry"]), int(p["conflict"]), bool(p["simultaneous"])) == code
    assert (p["n_games"], p["max_seconds"], p["collect_every"]) == (3, m.max_seconds, 2)
    assert p["eta"] == m.law.eta and bool(p["learn"]) is True


@pytest.mark.parametrize(
    "field, bad, message",
    [("conflict", "some", "conflict must be one of 'all', 'colliding', 'pairs'; got 'some'"),
     ("moves", "together", "moves must be one of 'sequential', 'simultaneous'"),
     ("carry_traits", 1, "carry_traits must be True or False")],
)  # fmt: skip
def test_a_bad_option_is_refused_naming_it_and_its_accepted_values(field, bad, message):
    with pytest.raises(ValueError, match=message):
        LeavingRoomModel(rng=0, **{field: bad})
    with pytest.raises(ValueError, match=message):
        RoomReading(**{field: bad})


def test_every_non_default_value_changes_the_run_and_the_defaults_are_the_model_s():
    """The kernel reads each option's code: every other value gives other games (20 games,
    seed 3); the declared defaults given explicitly give the default run to the bit."""

    def run(**kw):
        return repr(LeavingRoomModel(n_games=20, rng=3, **kw).run())

    default = run()
    schema = schema_of(RoomReading)
    assert run(**{o.name: o.default for o in schema.options}) == default
    for opt in schema.options:
        for value in opt.explore[1:]:
            assert run(**{opt.name: value}) != default, (opt.name, value)
