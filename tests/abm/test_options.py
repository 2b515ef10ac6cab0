"""abm.options: an option declared once gives its check, its record field, its place in an
explore space and its row in the docs table; adding one keeps every reading number."""

from __future__ import annotations

import dataclasses
import math

import pytest

from abm.errors import UsageError
from abm.explore import ExploreSpec
from abm.options import Options, option, options_page, schema_of


@dataclasses.dataclass(frozen=True)
class Toy(Options):
    """Three options of a toy kernel."""

    EXPLORE_ORDER = ("mode", "rate")

    mode: str = option(
        "a", "The mode.", choices=("a", "b", "c"), kernel={"a": 0, "b": 1, "c": 2},
        explore=("a", "b", "c"), paper="eq. (1)",
    )  # fmt: skip
    rate: float = option(
        0.5, "A rate.", low=0, high=1, low_inclusive=False, none=True,
        kernel=lambda r: math.inf if r is None else r, kernel_doc="value, inf for None",
        explore=(0.5, None),
    )  # fmt: skip
    sign: str = option(
        "up", "A sign pair.", choices=("up", "down"),
        kernel={"up": (1.0, -1.0), "down": (-1.0, 1.0)}, field=("s1", "s2"),
    )  # fmt: skip
    on: bool = option(True, "A flag.", kernel="value")
    free: int = option(3, "Read by the model only.", low=0)


# The same toy with one option added, as a new option is added: declared last, appended to
# EXPLORE_ORDER, its default first.
@dataclasses.dataclass(frozen=True)
class ToyPlus(Toy):
    EXPLORE_ORDER = (*Toy.EXPLORE_ORDER, "extra")

    extra: str = option("x", "A new option.", choices=("x", "y"), kernel={"x": False, "y": True},
                        explore=("x", "y"))  # fmt: skip


@pytest.mark.parametrize(
    "field, bad, message",
    [("mode", "d", "toy.mode must be one of 'a', 'b', 'c'; got 'd'"),
     ("rate", 0.0, "toy.rate must be in (0, 1]"),
     ("rate", math.nan, "toy.rate must be finite"),
     ("on", 1, "toy.on must be True or False"),
     ("free", -1, "toy.free must be in [0, inf)")],
)  # fmt: skip
def test_a_bad_value_is_refused_in_one_line_naming_the_option_and_its_accepted_values(
    field, bad, message, monkeypatch
):
    monkeypatch.setattr(Toy, "PREFIX", "toy")
    with pytest.raises(UsageError) as err:
        Toy(**{field: bad})
    assert str(err.value).startswith(message) and "\n" not in str(err.value)


def test_good_values_and_none_where_declared_are_accepted():
    assert Toy(mode="c", rate=None, on=False, free=0).rate is None
    assert Toy(rate=1.0).rate == 1.0


def test_the_record_is_made_of_the_declarations_with_named_typed_fields():
    dtype = schema_of(Toy).record_dtype([("eta", "f8")])
    assert dtype.names == ("mode", "rate", "s1", "s2", "on", "eta")
    kinds = [dtype.fields[n][0].kind for n in dtype.names]
    assert kinds == ["i", "f", "f", "f", "b", "f"]
    values = Toy(mode="b", rate=None, sign="down", on=False)
    rec = schema_of(Toy).record(values, dtype, {"eta": 0.5})
    assert rec.shape == (1,) and rec[0].tolist() == (1, math.inf, -1.0, 1.0, False, 0.5)
    assert schema_of(Toy).codes(values) == {"mode": 1, "rate": math.inf, "s1": -1.0, "s2": 1.0,
                                            "on": False}  # fmt: skip
    assert schema_of(Toy).record(Toy(), dtype, {})[0].tolist() == (0, 0.5, 1.0, -1.0, True, 0.0)


def test_explore_choices_put_the_latest_option_first_so_reading_numbers_keep_their_meaning():
    old = schema_of(Toy).explore_choices()
    new = schema_of(ToyPlus).explore_choices()
    assert list(old) == ["rate", "mode"] and list(new) == ["extra", "rate", "mode"]

    def spec(choices):
        return ExploreSpec("toy", choices, dict, targets=[])

    before, after = spec(old), spec(new)
    assert after.factorial_size() == 2 * before.factorial_size()
    for i in range(before.factorial_size()):  # every old number: the same reading, extra at "x"
        assert after.reading(i) == {"extra": "x", **before.reading(i)}


def test_an_explore_space_must_start_at_the_default_and_list_every_explored_option():
    @dataclasses.dataclass(frozen=True)
    class NotDefaultFirst(Options):
        EXPLORE_ORDER = ("k",)
        k: str = option("a", "k", choices=("a", "b"), explore=("b", "a"))

    with pytest.raises(TypeError, match="start with its default"):
        schema_of(NotDefaultFirst)

    @dataclasses.dataclass(frozen=True)
    class Unlisted(Options):
        k: str = option("a", "k", choices=("a", "b"), explore=("a", "b"))

    with pytest.raises(TypeError, match="EXPLORE_ORDER must list"):
        schema_of(Unlisted)

    @dataclasses.dataclass(frozen=True)
    class Undeclared:
        k: int = 1

    with pytest.raises(TypeError, match="not declared"):
        schema_of(Undeclared)


def test_an_option_in_the_space_from_its_start_may_keep_its_own_order_with_the_default():
    """``explore_default_first=False`` (an option whose space was made in another order, the
    zero-sum eta): its values stay in their order, the default must be among them, and the
    docs table says so."""

    @dataclasses.dataclass(frozen=True)
    class AsMade(Options):
        EXPLORE_ORDER = ("k", "rate")
        k: str = option("a", "k", choices=("a", "b"), explore=("a", "b"))
        rate: float = option(0.1, "r", low=0, high=1, explore=(0.05, 0.1, 1.0),
                             explore_default_first=False)  # fmt: skip

    schema = schema_of(AsMade)
    assert schema.explore_choices() == {"rate": [0.05, 0.1, 1.0], "k": ["a", "b"]}
    assert "`0.05`, `0.1`, `1.0` (the space's order since it was made)" in schema.markdown()

    @dataclasses.dataclass(frozen=True)
    class DefaultMissing(Options):
        EXPLORE_ORDER = ("rate",)
        rate: float = option(0.1, "r", low=0, high=1, explore=(0.05, 1.0),
                             explore_default_first=False)  # fmt: skip

    with pytest.raises(TypeError, match="rate: its explore values must include its default"):
        schema_of(DefaultMissing)


def test_the_docs_table_has_a_row_per_option_with_its_accepted_values_and_encoding():
    page = options_page(ToyPlus, "Toy")
    rows = [line for line in page.splitlines() if line.startswith("| `")]
    assert [r.split("`")[1] for r in rows] == ["mode", "rate", "sign", "on", "free", "extra"]
    assert "`s1`, `s2`: `'up'` -> (1.0, -1.0); `'down'` -> (-1.0, 1.0)" in page
    assert "(0, 1], or `None`" in page and "`rate` = value, inf for None" in page
    assert (
        "| `free` | `3` | [0, inf) | - | (read by the model) | - | Read by the model only. |"
        in page
    )
