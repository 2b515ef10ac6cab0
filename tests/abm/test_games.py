"""Matrix-game tools: exact LP solutions, best responses (eq. 10-11), V1+V2 (eq. 22-25)."""

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from abm.games import (
    best_response_col,
    best_response_row,
    check_mapping,
    col_regret,
    exploitability,
    row_regret,
    solve_zero_sum,
)

PAPER = np.array([[4, -4, 3, 2, -3, 3], [-1, -1, -2, 0, 0, 4], [-1, 2, 1, -1, 2, -3]], dtype=float)


def test_table2_is_the_exact_lp_solution():
    sol = solve_zero_sum(PAPER)
    a = [Fraction(5, 21), Fraction(3, 14), Fraction(23, 42)]
    b = [0, Fraction(5, 14), 0, Fraction(4, 7), 0, Fraction(1, 14)]
    np.testing.assert_allclose(sol.row_strategy, [float(f) for f in a], atol=1e-6)
    np.testing.assert_allclose(sol.col_strategy, [float(f) for f in b], atol=1e-6)
    assert sol.col_value == pytest.approx(1 / 14, abs=1e-6)
    assert sol.value == pytest.approx(-1 / 14, abs=1e-6)
    # Table 2 prints these rounded to whole percent
    np.testing.assert_allclose(np.round(100 * sol.row_strategy), [24, 21, 55])
    np.testing.assert_allclose(np.round(100 * sol.col_strategy), [0, 36, 0, 57, 0, 7])


def test_matching_pennies():
    sol = solve_zero_sum([[1, -1], [-1, 1]])
    np.testing.assert_allclose(sol.row_strategy, [0.5, 0.5], atol=1e-9)
    np.testing.assert_allclose(sol.col_strategy, [0.5, 0.5], atol=1e-9)
    assert sol.value == pytest.approx(0.0, abs=1e-9)


def test_rock_paper_scissors():
    sol = solve_zero_sum([[0, -1, 1], [1, 0, -1], [-1, 1, 0]])
    np.testing.assert_allclose(sol.row_strategy, [1 / 3] * 3, atol=1e-9)
    np.testing.assert_allclose(sol.col_strategy, [1 / 3] * 3, atol=1e-9)
    assert sol.value == pytest.approx(0.0, abs=1e-9)


def test_game_with_a_saddle_point_has_pure_solution():
    # row 2 / column 1 is a saddle point of value 2
    sol = solve_zero_sum([[1, 0], [2, 3]])
    np.testing.assert_allclose(sol.row_strategy, [0, 1], atol=1e-9)
    np.testing.assert_allclose(sol.col_strategy, [1, 0], atol=1e-9)
    assert sol.value == pytest.approx(2.0)


def test_two_by_two_closed_form():
    # value (ad - bc) / (a + d - b - c) for a 2x2 game without saddle point
    a, b, c, d = 3.0, -1.0, -2.0, 1.0
    sol = solve_zero_sum([[a, b], [c, d]])
    assert sol.value == pytest.approx((a * d - b * c) / (a + d - b - c))
    assert sol.row_strategy[0] == pytest.approx((d - c) / (a + d - b - c))


@settings(max_examples=40, deadline=None)
@given(
    arrays(
        np.float64,
        st.tuples(st.integers(1, 5), st.integers(1, 5)),
        elements=st.floats(-10, 10, allow_nan=False),
    )
)
def test_lp_solution_is_certified_optimal(m):
    sol = solve_zero_sum(m)
    x, y, v = sol.row_strategy, sol.col_strategy, sol.value
    assert x.sum() == pytest.approx(1.0) and y.sum() == pytest.approx(1.0)
    # x guarantees at least v against every column; y concedes at most v to every row
    assert np.min(x @ m) >= v - 1e-7
    assert np.max(m @ y) <= v + 1e-7
    assert exploitability(m, x, y) == pytest.approx(0.0, abs=1e-6)


def test_best_responses_are_pure_and_correct():
    np.testing.assert_array_equal(best_response_row(PAPER, [1, 0, 0, 0, 0, 0]), [1, 0, 0])
    np.testing.assert_array_equal(best_response_col(PAPER, [1, 0, 0]), [0, 1, 0, 0, 0, 0])
    # exact ties break to the lowest index (e.g. against the all-zero belief)
    np.testing.assert_array_equal(best_response_row(PAPER, np.zeros(6)), [1, 0, 0])
    np.testing.assert_array_equal(best_response_col(PAPER, np.zeros(3)), [1, 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(best_response_col([[1, 2, 2]], [1.0]), [1, 0, 0])


def test_exploitability_is_sum_of_regrets_and_positive_off_equilibrium():
    x = np.array([1.0, 0, 0])
    y = np.array([1.0, 0, 0, 0, 0, 0])
    # A playing A1 against B1 is already a best response (4 is B1's largest payoff to A)
    assert row_regret(PAPER, x, y) == pytest.approx(0.0)
    # B gets -4 but could get +4 with B2
    assert col_regret(PAPER, x, y) == pytest.approx(8.0)
    assert exploitability(PAPER, x, y) == pytest.approx(8.0)


def test_check_mapping_rules():
    check_mapping("mapping_a", np.random.default_rng(0).random((3, 5)), 3)
    with pytest.raises(ValueError, match="mapping_a must have full row rank 3"):
        check_mapping("mapping_a", np.ones((3, 5)), 3)
    with pytest.raises(ValueError, match="at least as many traits"):
        check_mapping("mapping_a", np.eye(3)[:, :2], 3)
    with pytest.raises(ValueError, match="one row per strategy"):
        check_mapping("mapping_b", np.eye(3), 6)
    with pytest.raises(ValueError, match="finite"):
        check_mapping("mapping_a", [[1, np.nan], [0, 1]], 2)
