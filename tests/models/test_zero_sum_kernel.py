"""The zero-sum iteration compiled without numba's reference counts (abm.kernels.NO_REFCOUNTS)."""

from __future__ import annotations

import numpy as np
from numba import njit

from abm.fixedmath import fixed_dot, matvec, vecmat
from abm.kernels import NO_REFCOUNTS
from models.zero_sum import kernel as K


def _counts(fn) -> tuple[int, int]:
    """Calls of NRT_incref and NRT_decref in the compiled body of ``fn`` itself (not in its
    Python wrapper, nor in the helpers it calls rather than inlines)."""
    (ir,) = fn.inspect_llvm().values()
    incref = decref = 0
    body = False
    for line in ir.splitlines():
        if line.startswith("define"):
            name = line.split("@", 1)[1].split("(", 1)[0]
            body = fn.__name__ in name and not name.startswith(("_ZN7cpython", "cfunc"))
        elif body:
            incref += "call void @NRT_incref" in line
            decref += "call void @NRT_decref" in line
    return incref, decref


def _inlined_products(m, v, out, products):
    K.matvec(m, v, out, products)  # inlined: binds four arrays to the helper's names
    return K.vec_dot(v, v, products)


def test_no_refcounts_removes_the_counts_of_inlined_helpers_and_keeps_their_bits():
    """With numba's defaults an inlined helper's arrays are counted up and down at run time;
    under NO_REFCOUNTS the same code has no count at all, and the same results."""
    options = {k: v for k, v in NO_REFCOUNTS.items() if k != "cache"}
    counted = njit(error_model="numpy")(_inlined_products)
    plain = njit(error_model="numpy", **options)(_inlined_products)
    gen = np.random.default_rng(3)
    m, v = gen.normal(size=(6, 10)), gen.normal(size=10)
    out_a, out_b = np.empty(6), np.empty(6)
    assert counted(m, v, out_a, np.empty(10)) == plain(m, v, out_b, np.empty(10))
    np.testing.assert_array_equal(out_a, out_b)
    incref, decref = _counts(counted)
    assert incref > 0 and decref > 0
    assert _counts(plain) == (0, 0)


def test_exploitability_takes_numpys_max_and_min_nan_included():
    payoff = np.array([[4.0, -4.0, 3.0], [-1.0, -1.0, -2.0]])
    x, y = np.array([0.25, 0.75]), np.array([0.5, 0.2, 0.3])
    my, xm = matvec(payoff, y), vecmat(x, payoff)
    expected = (my.max() - fixed_dot(x, my)) + (fixed_dot(y, xm) - xm.min())
    got = K.exploitability(payoff, x, y, np.empty(2), np.empty(3), np.empty(3))
    assert got == expected
    values = np.array([1.0, np.nan, 3.0])
    assert np.isnan(K.extreme(values, 1.0)) and np.isnan(K.extreme(values, -1.0))
    values = np.array([2.0, -5.0, 7.5, 7.5])
    assert K.extreme(values, 1.0) == 7.5 and K.extreme(values, -1.0) == 5.0
