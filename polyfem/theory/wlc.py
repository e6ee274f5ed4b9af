"""Exact 2-D worm-like chain (WLC) statistics for large deflections.

Implements THEORY.md section 7 (free ends).  In 2-D the tangent angle
theta(s) of an inextensible, unshearable WLC is exactly a Brownian path with
<(theta(s) - theta(s'))^2> = |s - s'|/lp (Saito, Takahashi & Yunoki 1967), so
the moments of R = |r(L) - r(0)| follow from Gaussian averages for any L/lp.

Units: lengths in um; eps = L/lp is dimensionless.
"""
from __future__ import annotations

from fractions import Fraction

import numpy as np

from polyfem.errors import check_integer, check_real
from polyfem.theory._series import ExpPolynomial

__all__ = [
    "tangent_correlation",
    "mean_square_end_to_end",
    "mean_quartic_end_to_end",
    "discrete_mean_square_end_to_end",
    "mean_end_to_end_series",
    "end_to_end_variance_series",
]

# In units lp = 1, eps = L: <R^2> = 4 eps - 8 (1 - e^{-eps/2}) (series from eps^2)
_R2 = ExpPolynomial([(4, 1, 0), (-8, 0, 0), (8, 0, Fraction(1, 2))], shift=2)
# <R^4> of THEORY.md section 7 (series from eps^4)
_R4 = ExpPolynomial([(32, 2, 0), (-240, 1, 0), (Fraction(-320, 3), 1, Fraction(1, 2)),
                     (696, 0, 0), (Fraction(8, 9), 0, 2),
                     (Fraction(-6272, 9), 0, Fraction(1, 2))], shift=4)


def _length_lp(length, persistence_length):
    length = check_real("length", length, low=0, low_open=True, unit="um")
    lp = check_real("persistence_length", persistence_length, low=0, low_open=True, unit="um")
    return length, lp


def tangent_correlation(s, persistence_length):
    """<cos(theta(s) - theta(0))> = exp(-s/(2 lp)) of a 2-D WLC (dimensionless).

    Exact in 2-D for any s (THEORY.md section 7); in 3-D it would be
    exp(-s/lp).  Also exact for the discrete chain with nodal bending energy
    sum EI (dpsi)^2/(2 l0) at node separations s = |j - i| l0 (section 3.3).

    Parameters
    ----------
    s : float or array_like
        Arc-length separation(s) >= 0, um.
    persistence_length : float
        lp, um.

    Returns
    -------
    numpy.ndarray
        Same shape as ``s``.

    Examples
    --------
    >>> float(tangent_correlation(2.0, 1.0)) == float(np.exp(-1.0))
    True
    """
    lp = check_real("persistence_length", persistence_length, low=0, low_open=True, unit="um")
    s = np.asarray(s, dtype=float)
    return np.exp(-np.abs(s) / (2.0 * lp))


def mean_square_end_to_end(length, persistence_length):
    """<R^2> = 4 lp L [1 - (2 lp/L)(1 - e^{-L/(2 lp)})] of a free 2-D WLC, um^2.

    Series L^2 (1 - eps/6 + eps^2/48 - eps^3/480 + ...), eps = L/lp; tends to
    4 lp L for L >> lp (THEORY.md section 7).  Evaluated from the exact
    Taylor series for eps < 0.5 (no cancellation).

    Examples
    --------
    >>> round(mean_square_end_to_end(1.0, 1e9), 9)
    1.0
    >>> round(mean_square_end_to_end(2.0, 1.0) / (8 * float(np.exp(-1.0))), 12)
    1.0
    """
    length, lp = _length_lp(length, persistence_length)
    return length**2 * _R2(length / lp)


def mean_quartic_end_to_end(length, persistence_length):
    """<R^4> of a free 2-D WLC, um^4 (THEORY.md section 7, exact).

    <R^4> = 32 L^2 lp^2 - 240 L lp^3 - (320/3) L lp^3 e^{-L/(2lp)} + 696 lp^4
    + (8/9) lp^4 e^{-2L/lp} - (6272/9) lp^4 e^{-L/(2lp)};
    series L^4 (1 - eps/3 + 11 eps^2/120 - eps^3/42 + ...), Gaussian limit
    2 <R^2>^2.  Evaluated from the exact Taylor series for eps < 0.5.

    Examples
    --------
    >>> round(mean_quartic_end_to_end(1.0, 1.0), 5)
    0.73922
    """
    length, lp = _length_lp(length, persistence_length)
    return length**4 * _R4(length / lp)


def discrete_mean_square_end_to_end(length, elements, persistence_length):
    """<R^2>_N of the discrete chain of N one-point geometrically exact elements, um^2.

    The bond direction of element e is the mean nodal rotation psibar_e and
    Var(psibar_e - psibar_f) = (|e - f| - 1/2) l0/lp for e != f, so with
    shear and stretch negligible (THEORY.md section 7)

        <R^2>_N = l0^2 [N + 2 sum_{d=1}^{N-1} (N - d) e^{-(d - 1/2) l0/(2 lp)}],

    which exceeds the continuum value by O(l0/lp): 4.9, 2.5, 1.2, 0.6 % at
    N = 20, 40, 80, 160 for L = 4 lp.

    Parameters
    ----------
    length : float
        L, um.
    elements : int
        N >= 1.
    persistence_length : float
        lp, um.

    Returns
    -------
    float
        um^2.

    Examples
    --------
    >>> discrete_mean_square_end_to_end(1.0, 1, 1.0)
    1.0
    """
    length, lp = _length_lp(length, persistence_length)
    n = check_integer("elements", elements, low=1, high=10**7)
    l0 = length / n
    d = np.arange(1, n, dtype=float)
    return float(l0**2 * (n + 2.0 * np.sum((n - d) * np.exp(-(d - 0.5) * l0 / (2.0 * lp)))))


def mean_end_to_end_series(length, persistence_length):
    """Small-eps series <R> = L [1 - eps/12 + eps^2/240 - eps^3/10080], um.

    eps = L/lp; truncation error O(eps^4) (THEORY.md section 7).  Use for
    eps <~ 1; the exact moments are :func:`mean_square_end_to_end` and
    :func:`mean_quartic_end_to_end`.

    Examples
    --------
    >>> round(mean_end_to_end_series(1.0, 1e12), 12)
    1.0
    """
    length, lp = _length_lp(length, persistence_length)
    eps = length / lp
    return length * (1.0 - eps / 12.0 + eps**2 / 240.0 - eps**3 / 10080.0)


def end_to_end_variance_series(length, persistence_length):
    """Small-eps series Var(R) = (L^2 eps^2/180) [1 - (3/14) eps], um^2.

    eps = L/lp; relative truncation error O(eps^2) (THEORY.md section 7).
    The leading term is the weakly bending L^4/(180 lp^2) of section 2.2.

    Examples
    --------
    >>> round(end_to_end_variance_series(6.0, 1e6) * 1e12 / 7.2, 5)
    1.0
    """
    length, lp = _length_lp(length, persistence_length)
    eps = length / lp
    return length**2 * eps**2 / 180.0 * (1.0 - 3.0 * eps / 14.0)
