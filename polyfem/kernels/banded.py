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


@njit(cache=True, nogil=True)
def cholesky_block3(ab):
    """In-place Cholesky of a block-tridiagonal matrix with 3 x 3 blocks (the
    node-to-node coupling of the 3-DOF chain) held in lower band storage (6, n),
    n = 3 m. Requires A[3i + r, 3j + c] = 0 for |i - j| > 1.

    The factor is the Cholesky factor L of :func:`cholesky` (it is unique) except
    that the diagonal holds the *reciprocals* 1/L_ii, so that
    :func:`cholesky_solve_block3` multiplies instead of dividing: the solves are
    latency-bound chains, and a division costs ~4 multiplications. Computed node
    by node with unrolled 3 x 3 algebra (benchmarks/bench_kernels.py).
    Returns False if A is not numerically positive definite.
    """
    n = ab.shape[1]
    m = n // 3
    for i in range(m):
        j = 3 * i
        s00 = ab[0, j]
        s10 = ab[1, j]
        s20 = ab[2, j]
        s11 = ab[0, j + 1]
        s21 = ab[1, j + 1]
        s22 = ab[0, j + 2]
        if i > 0:
            k = j - 3
            # previous diagonal block factor L_{i-1}: reciprocal diagonal, plain off-diagonals
            i00 = ab[0, k]
            p10 = ab[1, k]
            p20 = ab[2, k]
            i11 = ab[0, k + 1]
            p21 = ab[1, k + 1]
            i22 = ab[0, k + 2]
            # M = B L^{-T}, B[r, c] = A[j + r, k + c] = ab[3 + r - c, k + c]
            b00 = ab[3, k]
            b01 = ab[2, k + 1]
            b02 = ab[1, k + 2]
            b10 = ab[4, k]
            b11 = ab[3, k + 1]
            b12 = ab[2, k + 2]
            b20 = ab[5, k]
            b21 = ab[4, k + 1]
            b22 = ab[3, k + 2]
            m00 = b00 * i00
            m01 = (b01 - m00 * p10) * i11
            m02 = (b02 - m00 * p20 - m01 * p21) * i22
            m10 = b10 * i00
            m11 = (b11 - m10 * p10) * i11
            m12 = (b12 - m10 * p20 - m11 * p21) * i22
            m20 = b20 * i00
            m21 = (b21 - m20 * p10) * i11
            m22 = (b22 - m20 * p20 - m21 * p21) * i22
            ab[3, k] = m00
            ab[2, k + 1] = m01
            ab[1, k + 2] = m02
            ab[4, k] = m10
            ab[3, k + 1] = m11
            ab[2, k + 2] = m12
            ab[5, k] = m20
            ab[4, k + 1] = m21
            ab[3, k + 2] = m22
            s00 -= m00 * m00 + m01 * m01 + m02 * m02
            s10 -= m10 * m00 + m11 * m01 + m12 * m02
            s20 -= m20 * m00 + m21 * m01 + m22 * m02
            s11 -= m10 * m10 + m11 * m11 + m12 * m12
            s21 -= m20 * m10 + m21 * m11 + m22 * m12
            s22 -= m20 * m20 + m21 * m21 + m22 * m22
        if not (s00 > 0.0):
            return False
        r00 = 1.0 / math.sqrt(s00)
        l10 = s10 * r00
        l20 = s20 * r00
        t = s11 - l10 * l10
        if not (t > 0.0):
            return False
        r11 = 1.0 / math.sqrt(t)
        l21 = (s21 - l20 * l10) * r11
        t = s22 - l20 * l20 - l21 * l21
        if not (t > 0.0) or not math.isfinite(t):
            return False
        r22 = 1.0 / math.sqrt(t)
        ab[0, j] = r00
        ab[1, j] = l10
        ab[2, j] = l20
        ab[0, j + 1] = r11
        ab[1, j + 1] = l21
        ab[0, j + 2] = r22
    return True


@njit(cache=True, nogil=True)
def cholesky_forward_block3(ab, x):
    """Forward substitution L y = b in place with the factor of :func:`cholesky_block3`
    (x holds b); then |y|^2 = b^T A^-1 b."""
    n = ab.shape[1]
    m = n // 3
    y0p = 0.0
    y1p = 0.0
    y2p = 0.0
    for i in range(m):
        j = 3 * i
        b0 = x[j]
        b1 = x[j + 1]
        b2 = x[j + 2]
        if i > 0:
            k = j - 3
            b0 -= ab[3, k] * y0p + ab[2, k + 1] * y1p + ab[1, k + 2] * y2p
            b1 -= ab[4, k] * y0p + ab[3, k + 1] * y1p + ab[2, k + 2] * y2p
            b2 -= ab[5, k] * y0p + ab[4, k + 1] * y1p + ab[3, k + 2] * y2p
        y0 = b0 * ab[0, j]
        y1 = (b1 - ab[1, j] * y0) * ab[0, j + 1]
        y2 = (b2 - ab[2, j] * y0 - ab[1, j + 1] * y1) * ab[0, j + 2]
        x[j] = y0
        x[j + 1] = y1
        x[j + 2] = y2
        y0p = y0
        y1p = y1
        y2p = y2


@njit(cache=True, nogil=True)
def cholesky_solve_block3(ab, x):
    """Solve with the factor of :func:`cholesky_block3` in place (x holds b)."""
    n = ab.shape[1]
    m = n // 3
    cholesky_forward_block3(ab, x)
    x0n = 0.0
    x1n = 0.0
    x2n = 0.0
    for i in range(m - 1, -1, -1):
        j = 3 * i
        c0 = x[j]
        c1 = x[j + 1]
        c2 = x[j + 2]
        if i < m - 1:
            # subtract M_{i+1}^T x_{i+1}; M_{i+1}[r, c] sits at ab[3 + r - c, j + c]
            c0 -= ab[3, j] * x0n + ab[4, j] * x1n + ab[5, j] * x2n
            c1 -= ab[2, j + 1] * x0n + ab[3, j + 1] * x1n + ab[4, j + 1] * x2n
            c2 -= ab[1, j + 2] * x0n + ab[2, j + 2] * x1n + ab[3, j + 2] * x2n
        x2 = c2 * ab[0, j + 2]
        x1 = (c1 - ab[1, j + 1] * x2) * ab[0, j + 1]
        x0 = (c0 - ab[1, j] * x1 - ab[2, j] * x2) * ab[0, j]
        x[j] = x0
        x[j + 1] = x1
        x[j + 2] = x2
        x0n = x0
        x1n = x1
        x2n = x2


@njit(cache=True, nogil=True)
def identity_rows(band, free):
    """Make the rows and columns of the fixed DOFs (free[d] False) of a lower band matrix
    those of the identity (their unknowns then solve to the right-hand side, zero)."""
    n = band.shape[1]
    w1 = band.shape[0]
    for d in range(n):
        if not free[d]:
            for k in range(w1):
                band[k, d] = 0.0
                if k > 0 and d - k >= 0:
                    band[k, d - k] = 0.0
            band[0, d] = 1.0
