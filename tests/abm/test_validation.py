"""The validation helper: messages name the parameter, the value and what is accepted."""

import numpy as np
import pytest

from abm.validation import check_bool, check_choice, check_int, check_matrix, check_number


def test_number_interval_message():
    with pytest.raises(ValueError, match=r"eta must be in \(0, 1\]; got 1.5"):
        check_number("eta", 1.5, low=0, high=1, low_inclusive=False)
    with pytest.raises(ValueError, match=r"eta must be in \(0, 1\]; got 0"):
        check_number("eta", 0, low=0, high=1, low_inclusive=False)
    assert check_number("eta", 1, low=0, high=1, low_inclusive=False) == 1.0


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), "0.1", None, True])
def test_number_rejects_non_finite_and_non_numbers(bad):
    with pytest.raises(ValueError, match="eta must be"):
        check_number("eta", bad, low=0)


def test_int():
    assert check_int("n_games", 3, low=1) == 3
    assert check_int("n_games", 3.0, low=1) == 3
    with pytest.raises(ValueError, match=r"n_games must be an integer in \[1, inf\]; got 0"):
        check_int("n_games", 0, low=1)
    with pytest.raises(ValueError, match="n_games must be an integer; got 2.5"):
        check_int("n_games", 2.5)


def test_choice_lists_the_options():
    with pytest.raises(ValueError, match="shot_model must be one of 'eq46', 'eq47'; got 'x'"):
        check_choice("shot_model", "x", ["eq46", "eq47"])


def test_bool():
    assert check_bool("carry", np.bool_(True)) is True
    with pytest.raises(ValueError, match="carry must be True or False"):
        check_bool("carry", 1)


def test_matrix_checks():
    assert check_matrix("payoff", [[1, 2], [3, 4]], square=True).shape == (2, 2)
    with pytest.raises(ValueError, match=r"payoff must be square; got shape \(2, 3\)"):
        check_matrix("payoff", np.zeros((2, 3)), square=True)
    with pytest.raises(ValueError, match="payoff must contain only finite numbers"):
        check_matrix("payoff", [[1, np.nan]])
    with pytest.raises(ValueError, match="payoff must be a 2-D matrix"):
        check_matrix("payoff", [1, 2])
    with pytest.raises(ValueError, match="payoff must be a 2-D matrix of numbers"):
        check_matrix("payoff", [["a", "b"]])
    with pytest.raises(ValueError, match=r"payoff must have shape \(2, 'any'\)"):
        check_matrix("payoff", np.zeros((3, 3)), shape=(2, None))
