"""Small dense linear algebra for the compiled tick.

Written out because BLAS and LAPACK calls cost more than the arithmetic at 3x3 (and
OpenBLAS's spinning worker threads would compete with the simulation for the cores). The
functions that make a vector take an optional `out`: the compiled tick passes its own
buffers, since a new small array costs more than the arithmetic.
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
def matvec(a: np.ndarray, x: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """a @ x for a 2-D a (into `out` if given; it must not be x)."""
    if out is None:
        out = np.empty(a.shape[0])
    for i in range(a.shape[0]):
        total = 0.0
        for j in range(a.shape[1]):
            total += a[i, j] * x[j]
        out[i] = total
    return out


@njit(cache=True, inline="always")
def _minus(row: tuple, f: float, pivot: tuple) -> tuple:
    """row - f pivot, for rows (a_r0, a_r1, a_r2, b_r) of the augmented matrix."""
    return (row[0] - f * pivot[0], row[1] - f * pivot[1], row[2] - f * pivot[2], row[3] - f * pivot[3])


@njit(cache=True)
def solve3(a: np.ndarray, b: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """x with a x = b for a 3x3 matrix: Gaussian elimination with partial pivoting, on the
    rows of the augmented matrix held as tuples (into `out` if given; it may be b).

    A singular matrix gives non-finite values, which the loop reports as a fault.
    """
    r0 = (a[0, 0], a[0, 1], a[0, 2], b[0])
    r1 = (a[1, 0], a[1, 1], a[1, 2], b[1])
    r2 = (a[2, 0], a[2, 1], a[2, 2], b[2])
    # column 0: the largest pivot (the first of equals) to the top
    if abs(r1[0]) > abs(r0[0]):
        if abs(r2[0]) > abs(r1[0]):
            r0, r2 = r2, r0
        else:
            r0, r1 = r1, r0
    elif abs(r2[0]) > abs(r0[0]):
        r0, r2 = r2, r0
    r1 = _minus(r1, r1[0] / r0[0], r0)
    r2 = _minus(r2, r2[0] / r0[0], r0)
    # column 1
    if abs(r2[1]) > abs(r1[1]):
        r1, r2 = r2, r1
    r2 = _minus(r2, r2[1] / r1[1], r1)
    if out is None:
        out = np.empty(3)
    x2 = r2[3] / r2[2]
    x1 = (r1[3] - r1[2] * x2) / r1[1]
    out[0] = (r0[3] - r0[1] * x1 - r0[2] * x2) / r0[0]
    out[1], out[2] = x1, x2
    return out


@njit(cache=True)
def all_finite(x: np.ndarray) -> bool:
    for value in x:
        if not np.isfinite(value):
            return False
    return True


@njit(cache=True, inline="always")
def put(out: np.ndarray, start: int, values: np.ndarray) -> None:
    """out[start : start + values.size] = values, without a view."""
    for i in range(values.size):
        out[start + i] = values[i]
