"""Two-player matrix games: best responses, exact zero-sum solutions, exploitability.

Conventions: ``payoff`` is the row player's payoff matrix M (row player = player 1 = A,
column player = player 2 = B); the game is zero-sum, so B receives -M. Strategies are
probability vectors over rows (``x``) and columns (``y``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from abm.core.errors import UsageError
from abm.core.fixedmath import fixed_dot, matvec, vecmat
from abm.core.validation import check_matrix, check_vector


def pure_strategy(n: int, index: int) -> np.ndarray:
    """Vertex ``index`` of the simplex Delta(n) (definition 2)."""
    v = np.zeros(n)
    v[index] = 1.0
    return v


def best_response_row(payoff: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Pure best response of the row player, argmax_x x^T M y.  # eq. (10)

    Ties go to the lowest index (``numpy.argmax``), so the result is a vertex.
    """
    m = np.asarray(payoff, dtype=float)
    return pure_strategy(m.shape[0], int(np.argmax(matvec(m, y))))


def best_response_col(payoff: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Pure best response of the column player, argmax_y -y^T M^T x.  # eq. (11)

    Ties go to the lowest index, so the result is a vertex.
    """
    m = np.asarray(payoff, dtype=float)
    return pure_strategy(m.shape[1], int(np.argmax(-vecmat(x, m))))


def row_regret(payoff: np.ndarray, x: np.ndarray, y: np.ndarray) -> float:
    """V1 = max_x' x'^T M y - x^T M y >= 0.  # eq. (22)-(24)"""
    m = np.asarray(payoff, dtype=float)
    my = matvec(m, y)
    return float(my.max() - fixed_dot(x, my))


def col_regret(payoff: np.ndarray, x: np.ndarray, y: np.ndarray) -> float:
    """V2 = max_y' -y'^T M^T x + y^T M^T x >= 0.  # eq. (25)"""
    m = np.asarray(payoff, dtype=float)
    xm = vecmat(x, m)
    return float(fixed_dot(y, xm) - xm.min())


def exploitability(payoff: np.ndarray, x: np.ndarray, y: np.ndarray) -> float:
    """V12 = V1 + V2, the Lyapunov function of Theorem 1; zero exactly at a Nash point."""
    return row_regret(payoff, x, y) + col_regret(payoff, x, y)


@dataclass(frozen=True)
class ZeroSumSolution:
    """Optimal (maximin) strategies of both players and the value to the row player."""

    row_strategy: np.ndarray
    col_strategy: np.ndarray
    value: float

    @property
    def col_value(self) -> float:
        """The value of the game to the column player (the negative of ``value``)."""
        return -self.value


def solve_zero_sum(payoff: np.ndarray) -> ZeroSumSolution:
    """Solve any zero-sum matrix game exactly by linear programming (scipy's HiGHS).

    The row player maximises v subject to x^T M >= v, x in the simplex; the column
    player's strategy is the dual (minimise w subject to M y <= w).
    """
    m = check_matrix("payoff", payoff)
    # The optimal strategies do not change with the payoff's scale; HiGHS treats entries
    # beyond 1e20 as infinite and drops ones below 1e-9, so a game far from unit size is
    # solved scaled to max |entry| = 1 and the value is scaled back (its tolerances are
    # absolute, so games near unit size are solved as given).
    scale = float(np.max(np.abs(m)))
    if scale == 0.0 or 1e-3 <= scale <= 1e3:
        scale = 1.0
    x, v = _maximin(m / scale)
    y, w = _maximin(-m.T / scale)
    if abs(v + w) > 1e-7 * max(1.0, abs(v)):
        raise ValueError(
            f"payoff: the game cannot be solved accurately (LP primal and dual values "
            f"disagree: {v * scale:g} vs {-w * scale:g})"
        )
    return ZeroSumSolution(row_strategy=x, col_strategy=y, value=v * scale)


def _maximin(m: np.ndarray) -> tuple[np.ndarray, float]:
    """max_x min_j (x^T m)_j over the simplex: variables (x, v), minimise -v."""
    from scipy.optimize import linprog  # here: 10 MB and 150 modules every `import abm` skips

    rows, cols = m.shape
    c = np.zeros(rows + 1)
    c[-1] = -1.0
    # v - (x^T m)_j <= 0 for every column j
    a_ub = np.hstack([-m.T, np.ones((cols, 1))])
    b_ub = np.zeros(cols)
    a_eq = np.hstack([np.ones((1, rows)), np.zeros((1, 1))])
    bounds = [(0, None)] * rows + [(None, None)]
    res = linprog(c, A_ub=a_ub, b_ub=b_ub, A_eq=a_eq, b_eq=[1.0], bounds=bounds, method="highs")
    if not res.success:  # a finite matrix game always has a solution: numerical trouble
        raise ValueError(f"payoff: the game's linear program failed: {res.message}")
    x = np.clip(res.x[:rows], 0.0, None)
    return x / x.sum(), float(res.x[-1])


#: Bounds that keep eq. (13)'s pseudo-inverse A^T (A A^T)^-1 accurate in float64.
MIN_MAPPING_SCALE, MAX_MAPPING_SCALE = 1e-100, 1e100
MAX_CONDITION = 1e12
MAX_MAPPING_TRAITS = 10_000


def check_mapping(name: str, mapping: np.ndarray, n_strategies: int) -> np.ndarray:
    """Validate a trait->strategy matrix A of eq. (13): shape (strategies, traits),
    traits >= strategies and rank A = strategies (so that A A^T is invertible)."""
    a = check_matrix(name, mapping, max_cols=MAX_MAPPING_TRAITS)
    if a.shape[0] != n_strategies:
        raise UsageError(
            f"{name} must have one row per strategy ({n_strategies}); got shape {a.shape}"
        )
    if a.shape[1] < n_strategies:
        raise UsageError(
            f"{name} must have at least as many traits (columns) as strategies "
            f"({n_strategies}); got shape {a.shape}"
        )
    rank = int(np.linalg.matrix_rank(a))
    if rank != n_strategies:
        raise UsageError(f"{name} must have full row rank {n_strategies}; got rank {rank}")
    # eq. (13) inverts A A^T: its entries must neither overflow nor vanish, and it must be
    # well conditioned, or the trait update is rounding noise
    size = float(np.max(np.abs(a)))
    if not MIN_MAPPING_SCALE <= size <= MAX_MAPPING_SCALE:
        raise UsageError(
            f"{name} must have its largest |entry| in [{MIN_MAPPING_SCALE:g}, "
            f"{MAX_MAPPING_SCALE:g}]; got {size:g}"
        )
    cond = float(np.linalg.cond(a @ a.T))
    if not cond <= MAX_CONDITION:
        raise UsageError(
            f"{name} is near-singular: A A^T has condition number {cond:.3g} "
            f"(at most {MAX_CONDITION:g})"
        )
    return a


def check_strategy(name: str, x: np.ndarray, n: int) -> np.ndarray:
    """Validate a probability vector of length ``n``."""
    v = check_vector(name, x, length=n, nonnegative=True)
    if abs(v.sum() - 1.0) > 1e-9:
        raise UsageError(f"{name} must sum to 1; got sum {v.sum():g}")
    return v
