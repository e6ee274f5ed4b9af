"""Stable evaluation of exponential polynomials that cancel at small argument.

Closed forms such as <R^2> = 4 lp L [1 - (2 lp/L)(1 - e^{-L/(2 lp)})] are sums
of terms c eps^p e^{-a eps} whose leading orders cancel for small eps, losing
digits.  :class:`ExpPolynomial` holds such a sum with exact rational
coefficients, derives its Taylor series exactly (fractions) and evaluates
the series below a threshold and the closed form above it.
"""
from __future__ import annotations

import math
from fractions import Fraction


class ExpPolynomial:
    """f(eps) = sum_i c_i eps^p_i exp(-a_i eps) / eps^shift, evaluated stably.

    Parameters
    ----------
    terms : iterable of (c, p, a)
        Rational coefficient, integer power >= 0 and rational decay rate.
    shift : int
        The series of the sum must start at eps^shift; f is the sum divided
        by eps^shift (so f(0) is finite).
    order : int
        Number of series terms kept.
    """

    def __init__(self, terms, shift, order=24):
        self.terms = [(Fraction(c), int(p), Fraction(a)) for c, p, a in terms]
        self.shift = shift
        degree = shift + order
        coeffs = [Fraction(0)] * (degree + 1)
        for c, p, a in self.terms:
            for k in range(degree + 1 - p):
                coeffs[p + k] += c * (-a) ** k / math.factorial(k)
        if any(coeffs[:shift]):
            raise ValueError("the series does not start at eps^shift")
        self.coefficients = coeffs[shift:]

    def series(self, eps):
        return sum(float(c) * eps**k for k, c in enumerate(self.coefficients))

    def closed(self, eps):
        s = sum(float(c) * eps**p * math.exp(-float(a) * eps) for c, p, a in self.terms)
        return s / eps**self.shift

    def __call__(self, eps, threshold=0.5):
        return self.series(eps) if eps < threshold else self.closed(eps)
