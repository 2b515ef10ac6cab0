"""abm.fixedmath: products and solves whose bits do not depend on the CPU's BLAS kernel."""

import subprocess
import sys

import numpy as np
import pytest

from abm.fixedmath import fixed_dot, gram, matvec, solve, vecmat


def test_products_are_numpys_pairwise_sums_of_the_elementwise_products():
    gen = np.random.default_rng(1)
    for n in (1, 3, 7, 8, 9, 17, 130, 300):
        m, v, u = gen.normal(size=(4, n)), gen.normal(size=n), gen.normal(size=4)
        np.testing.assert_array_equal(matvec(m, v), [np.sum(row * v) for row in m])
        np.testing.assert_array_equal(vecmat(u, m), [np.sum(u * col) for col in m.T])
        assert fixed_dot(v, v) == np.sum(v * v)
        np.testing.assert_allclose(matvec(m, v), m @ v, rtol=1e-12, atol=1e-12)


def test_solve_agrees_with_lapack_and_refuses_a_singular_matrix():
    gen = np.random.default_rng(2)
    for n in (1, 2, 6, 12):
        a = gen.normal(size=(n, n + 3))
        g, b = gram(a), gen.normal(size=(n, 4))
        np.testing.assert_allclose(g, a @ a.T, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(solve(g, b), np.linalg.solve(g, b), rtol=1e-9, atol=1e-9)
    with pytest.raises(np.linalg.LinAlgError):
        solve(np.array([[1.0, 2.0], [2.0, 4.0]]), np.eye(2))


CHECK = (
    "import numpy as np; from abm.fixedmath import gram, matvec, solve;"
    "g = np.random.default_rng(3); a = g.normal(size=(6, 10)); v = g.normal(size=10);"
    "print(matvec(a, v).tobytes().hex(), solve(gram(a), a).tobytes().hex())"
)


def test_same_bits_whichever_kernel_openblas_picks():
    """Run the same products under OpenBLAS's other kernels (those this CPU can run)."""
    outs = set()
    for core in ("Prescott", "Sandybridge", "Haswell"):
        env = {"OPENBLAS_CORETYPE": core, "PATH": "/usr/bin:/bin"}
        done = subprocess.run(
            [sys.executable, "-c", CHECK], env=env, capture_output=True, text=True, timeout=120
        )
        assert done.returncode == 0, done.stderr
        outs.add(done.stdout)
    assert len(outs) == 1
