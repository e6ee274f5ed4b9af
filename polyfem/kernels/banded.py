"""Compiled symmetric banded Cholesky factorisation and solves.

Lower band storage as LAPACK/scipy ``solveh_banded(lower=True)``:
``ab[k, j] = A[j + k, j]`` for k = 0..w. The chain of 2-node elements with 3
DOFs per node has w = 5; the factor overwrites ``ab``. numpy twin:
``scipy.linalg.cholesky_banded(ab, lower=True)`` (tested equal).
"""
from __future__ import annotations

import math

from numba import njit


@njit(cache=True, nogil=True)
def cholesky(ab):
    """In-place lower banded Cholesky A = L L^T. Returns True on success,
    False if A is not numerically positive definite (a pivot <= 0 or non-finite)."""
    w = ab.shape[0] - 1
    n = ab.shape[1]
    for j in range(n):
        s = ab[0, j]
        kmax = w if j >= w else j
        for k in range(1, kmax + 1):
            v = ab[k, j - k]
            s -= v * v
        if not (s > 0.0) or not math.isfinite(s):
            return False
        d = math.sqrt(s)
        ab[0, j] = d
        imax = w if n - 1 - j >= w else n - 1 - j
        for i in range(1, imax + 1):
            s = ab[i, j]
            kmax = w - i
            if kmax > j:
                kmax = j
            for k in range(1, kmax + 1):
                s -= ab[i + k, j - k] * ab[k, j - k]
            ab[i, j] = s / d
    return True


@njit(cache=True, nogil=True)
def cholesky_solve(ab, x):
    """Solve (L L^T) x = b in place (x holds b on entry) with the factor in ab."""
    w = ab.shape[0] - 1
    n = ab.shape[1]
    for j in range(n):  # forward: L y = b
        s = x[j]
        kmax = w if j >= w else j
        for k in range(1, kmax + 1):
            s -= ab[k, j - k] * x[j - k]
        x[j] = s / ab[0, j]
    for j in range(n - 1, -1, -1):  # backward: L^T x = y
        s = x[j]
        kmax = w if n - 1 - j >= w else n - 1 - j
        for k in range(1, kmax + 1):
            s -= ab[k, j] * x[j + k]
        x[j] = s / ab[0, j]


@njit(cache=True, nogil=True)
def symmetric_matvec(ab, x, y):
    """y = A x for symmetric A in lower band storage."""
    w = ab.shape[0] - 1
    n = ab.shape[1]
    for i in range(n):
        y[i] = ab[0, i] * x[i]
    for k in range(1, w + 1):
        for j in range(n - k):
            v = ab[k, j]
            y[j + k] += v * x[j]
            y[j] += v * x[j + k]


@njit(cache=True, nogil=True)
def lower_matvec(lb, z, y):
    """y = L z for lower-triangular banded L in the same storage (noise factors)."""
    w = lb.shape[0] - 1
    n = lb.shape[1]
    for i in range(n):
        s = lb[0, i] * z[i]
        kmax = w if i >= w else i
        for k in range(1, kmax + 1):
            s += lb[k, i - k] * z[i - k]
        y[i] = s
