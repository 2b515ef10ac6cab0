"""Linear algebra that gives the same bits on every CPU.

numpy's ``@``, ``np.dot`` and ``np.linalg`` go through BLAS and LAPACK, and OpenBLAS picks
its kernels per CPU at run time (Haswell, SkylakeX, Zen, ...), each summing in its own order
and some fusing multiply-adds: the same seed then gives the same run only up to the last
bits, and a trajectory that branches on a comparison can part ways. The functions here use
only elementwise arithmetic (exact IEEE operations, never fused) and numpy's pairwise sum
of a contiguous row, whose order is fixed by numpy's source, not by the CPU. They are for
the small matrices of matrix games and trait mappings; use BLAS for anything large.
"""

from __future__ import annotations

import numpy as np


def matvec(m: np.ndarray, v: np.ndarray) -> np.ndarray:
    """M v: each row's products M_ij v_j summed by numpy's pairwise sum."""
    return (np.asarray(m, dtype=float) * np.asarray(v, dtype=float)).sum(axis=-1)


def vecmat(v: np.ndarray, m: np.ndarray) -> np.ndarray:
    """v^T M: :func:`matvec` over the columns of M."""
    return matvec(np.ascontiguousarray(np.asarray(m, dtype=float).T), v)


def fixed_dot(u: np.ndarray, v: np.ndarray) -> float:
    """u . v: the products summed by numpy's pairwise sum."""
    return float((np.asarray(u, dtype=float) * np.asarray(v, dtype=float)).sum())


def gram(a: np.ndarray) -> np.ndarray:
    """A A^T: entry (i, k) is the pairwise sum of the products a_ij a_kj."""
    a = np.ascontiguousarray(a, dtype=float)
    return (a[:, None, :] * a[None, :, :]).sum(axis=-1)


def solve(g: np.ndarray, b: np.ndarray) -> np.ndarray:
    """X with G X = B, by Gauss-Jordan elimination with partial pivoting.

    Every update is one elementwise multiply and one subtract (no BLAS, no fused
    multiply-add), so X has the same bits on every CPU. ``G`` must be square and
    non-singular (a zero pivot raises ``numpy.linalg.LinAlgError``, as numpy's solve does).
    """
    g = np.array(g, dtype=float)
    x = np.array(b, dtype=float)
    n = g.shape[0]
    for k in range(n):
        p = k + int(np.argmax(np.abs(g[k:, k])))
        if g[p, k] == 0.0:
            raise np.linalg.LinAlgError("Singular matrix")
        if p != k:
            g[[k, p]] = g[[p, k]]
            x[[k, p]] = x[[p, k]]
        pivot = g[k, k]
        g[k] = g[k] / pivot
        x[k] = x[k] / pivot
        for i in range(n):
            if i != k and g[i, k] != 0.0:
                factor = g[i, k]
                g[i] = g[i] - factor * g[k]
                x[i] = x[i] - factor * x[k]
    return x
