"""Small dense linear algebra for the compiled tick.

Written out because BLAS and LAPACK calls cost more than the arithmetic at 3x3 (and
OpenBLAS's spinning worker threads would compete with the simulation for the cores).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def dot(x: np.ndarray, y: np.ndarray) -> float:
    total = 0.0
    for i in range(x.size):
        total += x[i] * y[i]
    return total


@njit(cache=True)
def matvec(a: np.ndarray, x: np.ndarray) -> np.ndarray:
    """a @ x for a 2-D a."""
    out = np.zeros(a.shape[0])
    for i in range(a.shape[0]):
        total = 0.0
        for j in range(a.shape[1]):
            total += a[i, j] * x[j]
        out[i] = total
    return out


@njit(cache=True)
def solve3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x with a x = b for a 3x3 matrix: Gaussian elimination with partial pivoting.

    A singular matrix gives non-finite values, which the loop reports as a fault.
    """
    m = a.copy()
    x = b.copy()
    for col in range(3):
        pivot = col
        for r in range(col + 1, 3):
            if abs(m[r, col]) > abs(m[pivot, col]):
                pivot = r
        if pivot != col:
            for c in range(3):
                m[col, c], m[pivot, c] = m[pivot, c], m[col, c]
            x[col], x[pivot] = x[pivot], x[col]
        for r in range(col + 1, 3):
            f = m[r, col] / m[col, col]
            for c in range(col, 3):
                m[r, c] -= f * m[col, c]
            x[r] -= f * x[col]
    for r in range(2, -1, -1):
        s = x[r]
        for c in range(r + 1, 3):
            s -= m[r, c] * x[c]
        x[r] = s / m[r, r]
    return x
