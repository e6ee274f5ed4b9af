"""sin and cos of a section rotation (rad) as a polynomial that vectorises across lanes.

A libm call cannot be vectorised by LLVM, and the batched Metropolis step spends a large
part of its time in the cos, sin of the elements' mean section rotations
(polyfem.kernels.metropolis_batched). Every 2-D kernel takes them from :func:`sincos`
here, so the single-realization and the batched kernels keep giving bitwise the same
numbers, and the batched kernel evaluates :func:`cos_sin_reduced` in lane loops.

Method (Cody & Waite 1980, "Software manual for the elementary functions", ch. 8):

* reduction x = k pi/2 + r, |r| <= pi/4, with k = round(2 x / pi) and pi/2 split into
  three doubles of 33, 33 and 53 bits (the first two products k P1, k P2 are exact for
  |k| < 2^20, i.e. |x| <= REDUCE_LIMIT);
* sin r, cos r from their Taylor series to r^17 and r^18, whose truncation error is below
  1e-19 on |r| <= pi/4 (Abramowitz & Stegun 4.3.65-66), evaluated by Horner's rule;
* the quadrant k mod 4 selects and signs the two (A & S 4.3.44), in floating point,
  without branches.

Absolute error <= 2.3e-16 on |x| <= REDUCE_LIMIT against the correctly rounded values
(tests/test_kernel_trig.py holds it against numpy); beyond it, and for non-finite x,
:func:`cos_sin` returns libm's values.
"""
from __future__ import annotations

import math

from numba import njit

#: |x| (rad) up to which the Cody-Waite reduction is used (|k| < 2^19)
REDUCE_LIMIT = 8.0e5
_TWO_OVER_PI = 0.6366197723675814
# pi/2 = P1 + P2 + P3 + O(1e-37): P1 and P2 have 33 significant bits
_P1 = 1.5707963267341256
_P2 = 6.077100506303966e-11
_P3 = 2.0222662487959506e-21
# Taylor coefficients (-1)^j / (2 j + 1)! and (-1)^j / (2 j)!
_S1, _S2, _S3, _S4 = -1.0 / 6.0, 1.0 / 120.0, -1.0 / 5040.0, 1.0 / 362880.0
_S5, _S6, _S7, _S8 = (-1.0 / 39916800.0, 1.0 / 6227020800.0, -1.0 / 1307674368000.0,
                      1.0 / 355687428096000.0)
_C2, _C3, _C4, _C5 = 1.0 / 24.0, -1.0 / 720.0, 1.0 / 40320.0, -1.0 / 3628800.0
_C6, _C7, _C8, _C9 = (1.0 / 479001600.0, -1.0 / 87178291200.0, 1.0 / 20922789888000.0,
                      -1.0 / 6402373705728000.0)


@njit(cache=True, nogil=True, inline="always")
def cos_sin_reduced(x):
    """(cos x, sin x) for |x| <= REDUCE_LIMIT (rad); branch-free, so a loop over lanes
    vectorises. Outside that range the result is not accurate: use :func:`cos_sin`."""
    k = math.floor(x * _TWO_OVER_PI + 0.5)
    r = ((x - k * _P1) - k * _P2) - k * _P3
    z = r * r
    s = r + r * z * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * (_S6 + z * (
        _S7 + z * _S8)))))))
    c = 1.0 - 0.5 * z + z * z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * (_C6 + z * (
        _C7 + z * (_C8 + z * _C9)))))))
    q = k - 4.0 * math.floor(0.25 * k)  # k mod 4 in {0, 1, 2, 3}
    odd = (q == 1.0) | (q == 3.0)
    sx = c if odd else s
    cx = s if odd else c
    if q >= 2.0:
        sx = -sx
    if (q == 1.0) | (q == 2.0):
        cx = -cx
    return cx, sx


@njit(cache=True, nogil=True, inline="always")
def cos_sin(x):
    """(cos x, sin x) of an angle x (rad): :func:`cos_sin_reduced` where |x| <=
    REDUCE_LIMIT, libm beyond it and for non-finite x."""
    if abs(x) <= REDUCE_LIMIT:
        return cos_sin_reduced(x)
    return math.cos(x), math.sin(x)
