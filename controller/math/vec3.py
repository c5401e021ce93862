"""Loop-unrolled 3-vector and 3x3 kernels for the control laws (no BLAS call at this size)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["cross", "dot", "mv", "mtv", "mtm", "all_finite"]


@njit(cache=True)
def cross(a, b):
    """``a x b``."""
    out = np.empty(3)
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]
    return out


@njit(cache=True)
def dot(a, b):
    """``a . b``."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True)
def mv(M, v):
    """``M v`` for a 3x3 ``M``."""
    out = np.empty(3)
    for i in range(3):
        out[i] = M[i, 0] * v[0] + M[i, 1] * v[1] + M[i, 2] * v[2]
    return out


@njit(cache=True)
def mtv(M, v):
    """``M^T v`` for a 3x3 ``M``."""
    out = np.empty(3)
    for i in range(3):
        out[i] = M[0, i] * v[0] + M[1, i] * v[1] + M[2, i] * v[2]
    return out


@njit(cache=True)
def mtm(A, B):
    """``A^T B`` for 3x3 matrices."""
    out = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            out[i, j] = A[0, i] * B[0, j] + A[1, i] * B[1, j] + A[2, i] * B[2, j]
    return out


@njit(cache=True)
def all_finite(a):
    """True if no entry of the 1-D array ``a`` is nan or infinite (one call, no temporaries)."""
    for v in a:
        if not math.isfinite(v):
            return False
    return True
