"""The :class:`Estimate` (a value with its standard error), the warning for
unreliable error bars and the input handling shared by the estimators."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from polyfem.errors import ParameterError


class UnreliableEstimateWarning(RuntimeWarning):
    """The data are too short for the error estimate to be trusted.

    Raised (as a warning) when Sokal's window or Jonsson's blocking criterion
    cannot be satisfied: the series is not much longer than its correlation
    time, and the SE returned is then probably too small.
    """


# ---------------------------------------------------------------------------
# Estimate
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class Estimate:
    """A measured value with its standard error.

    Parameters
    ----------
    value : float
        The estimate.
    standard_error : float
        Its standard error (same units as ``value``).
    effective_samples : float, optional
        Number of effectively independent samples, ``sample variance / SE^2``.
    autocorrelation_time : float, optional
        Integrated autocorrelation time in samples (``1/2`` for uncorrelated
        data) implied by the SE, ``n SE^2 / (2 sample variance)``.

    Examples
    --------
    >>> e = Estimate(0.06213, 0.00121)
    >>> print(e)
    0.0621 +/- 0.0012
    >>> round(e.z_score(0.0600), 2)
    1.76
    >>> e.agrees_with(0.0600), e.agrees_with(0.0500)
    (True, False)
    >>> round(e.relative_error, 4)
    0.0195
    """

    value: float
    standard_error: float
    effective_samples: float | None = None
    autocorrelation_time: float | None = None

    def z_score(self, reference) -> float:
        """Return ``(value - reference) / SE``.

        ``reference`` is a number (exact theory) or another :class:`Estimate`,
        whose SE is then added in quadrature.  A zero SE gives ``0`` for an
        exact match and ``+/-inf`` otherwise.
        """
        if isinstance(reference, Estimate):
            ref, ref_se = reference.value, reference.standard_error
        else:
            ref, ref_se = float(reference), 0.0
        diff = self.value - ref
        se = math.hypot(self.standard_error, ref_se)
        if se == 0.0:
            return 0.0 if diff == 0.0 else math.copysign(math.inf, diff)
        return diff / se

    @property
    def relative_error(self) -> float:
        """``SE / |value|`` (``inf`` for a zero value)."""
        if self.value == 0.0:
            return math.inf
        return self.standard_error / abs(self.value)

    def agrees_with(self, reference, n_se: float = 4.0) -> bool:
        """True if ``|z_score(reference)| <= n_se`` (default: 4 standard errors)."""
        return abs(self.z_score(reference)) <= n_se

    def __str__(self) -> str:
        return _format_value_error(self.value, self.standard_error)


def _format_value_error(value: float, error: float) -> str:
    """Format ``value +/- error`` with two significant digits of the error."""
    if not (math.isfinite(error) and error > 0.0 and math.isfinite(value)):
        return f"{value:.6g} +/- {error:.2g}"
    err_exp = math.floor(math.log10(error))
    scale = max(abs(value), error)
    exp = math.floor(math.log10(scale))
    if -3 <= exp < 6:
        decimals = max(1 - err_exp, 0)
        return f"{value:.{decimals}f} +/- {error:.{decimals}f}"
    decimals = max(1 - (err_exp - exp), 0)
    f = 10.0 ** exp
    return f"({value / f:.{decimals}f} +/- {error / f:.{decimals}f})e{exp:+03d}"


# ---------------------------------------------------------------------------
# input handling
# ---------------------------------------------------------------------------
def _realizations(x, name: str = "x") -> list[np.ndarray]:
    """Return the data as a list of 1-D float64 arrays (one per realization)."""
    if isinstance(x, np.ndarray):
        rows = [x] if x.ndim == 1 else (list(x) if x.ndim == 2 else None)
        if rows is None:
            raise ParameterError(
                f"{name} must be a 1-D series, a 2-D array (realizations, samples) "
                f"or a list of 1-D arrays; got an array of shape {x.shape}")
    else:
        try:
            arr = np.asarray(x, dtype=float)
        except (ValueError, TypeError):
            arr = None
        if arr is not None and arr.ndim in (1, 2):
            rows = [arr] if arr.ndim == 1 else list(arr)
        else:
            rows = list(x)
    out = []
    for i, r in enumerate(rows):
        a = np.ascontiguousarray(r, dtype=float)
        if a.ndim != 1 or a.size == 0:
            raise ParameterError(
                f"{name}: realization {i} must be a non-empty 1-D array; "
                f"got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ParameterError(f"{name}: realization {i} contains NaN or inf")
        out.append(a)
    if not out:
        raise ParameterError(f"{name} must contain at least one realization; got none")
    return out
