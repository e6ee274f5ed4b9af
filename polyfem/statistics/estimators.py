"""Estimates with standard errors: means of correlated series (one or several
realizations), derived quantities (ratio, delta method, persistence length)
and ensembles of independent values."""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

from polyfem.errors import ParameterError, check_choice, check_integer, check_real

from ..estimate import Estimate
from .correlated import _blocking_se, _realizations, _sokal

_METHODS = ("blocking", "autocorrelation", "iid")
_COMBINE = ("auto", "within", "between")


# ---------------------------------------------------------------------------
# means of correlated series
# ---------------------------------------------------------------------------
def _mean_estimate(rows: list[np.ndarray], method: str, combine: str,
                   min_realizations_for_scatter: int) -> Estimate:
    method = check_choice("method", method, _METHODS)
    combine = check_choice("combine", combine, _COMBINE)
    min_realizations_for_scatter = check_integer(
        "min_realizations_for_scatter", min_realizations_for_scatter, low=2)
    lengths = np.array([r.size for r in rows], dtype=float)
    total = lengths.sum()
    weights = lengths / total
    row_means = np.array([r.mean() for r in rows])
    value = float(weights @ row_means)
    spread = sum(float(np.sum((r - value) ** 2)) for r in rows)
    sample_var = spread / (total - 1) if total > 1 else 0.0
    if combine == "auto":
        combine = "between" if len(rows) >= min_realizations_for_scatter else "within"
    if combine == "between":
        if len(rows) < 2:
            raise ParameterError("combine='between' needs at least 2 realizations; got 1")
        w2 = float(weights @ weights)
        var_mean = float(weights ** 2 @ (row_means - value) ** 2) / (1.0 - w2)
        tau = None
    elif method == "iid":
        var_mean = sample_var / total
        tau = None
    elif method == "autocorrelation":
        tau, window, acov = _sokal(rows, 5.0, center=value)
        if acov[0] > 0.0:
            windowed = acov[0] + 2.0 * float(np.sum(acov[1:]))
            # E[sum_{|k|<=M} C_k] = var(mean) (N - 2M - 1) once the centring on
            # the sample mean is accounted for (each C_k is low by var(mean)).
            var_mean = max(windowed, 0.0) / max(total - 2 * window - 1, 1.0)
        else:
            var_mean = 0.0
    else:
        var_mean = float(sum(
            (w * _blocking_se(r)) ** 2 for w, r in zip(weights, rows)))
    se = math.sqrt(var_mean)
    if var_mean > 0.0 and sample_var > 0.0:
        n_eff = sample_var / var_mean
        implied_tau = total / (2.0 * n_eff)
    else:
        n_eff, implied_tau = float(total), 0.5
    if method == "autocorrelation" and combine == "within":
        implied_tau = tau
    return Estimate(value, se, effective_samples=float(n_eff),
                    autocorrelation_time=float(implied_tau))


def mean(x, method: str = "blocking", *, combine: str = "auto",
         min_realizations_for_scatter: int = 20) -> Estimate:
    """Mean of a correlated series (or of several realizations) with its SE.

    Parameters
    ----------
    x : array_like
        One series (n,), a 2-D array (realizations, samples) or a list of 1-D
        arrays of possibly different lengths.
    method : {"blocking", "autocorrelation", "iid"}
        How the SE within a realization is computed:
        ``"blocking"``: :func:`blocking_standard_error` per realization;
        ``"autocorrelation"``: Sokal's windowed sum of the autocovariance,
        pooled over realizations, ``SE^2 = sum_{|k|<=M} C_k / (N - 2M - 1)``
        (each C_k about the sample mean is low by var(mean); the divisor
        removes that bias for a fixed window M; a small conservative excess
        from the data-dependent window remains, measured in docs/benchmarks.md,
        "Measured properties of the estimators");
        ``"iid"``: ``s^2 / N``, correct only for uncorrelated samples.
    combine : {"auto", "within", "between"}
        How realizations are combined (module docstring): per-realization SEs
        or the scatter of realization means; ``"auto"`` uses the scatter when
        there are at least ``min_realizations_for_scatter`` realizations.
    min_realizations_for_scatter : int
        Threshold for ``combine="auto"`` (default 20).

    Returns
    -------
    Estimate
        Pooled mean (weighted by length), SE, effective number of independent
        samples ``s^2 / SE^2`` and the autocorrelation time in samples (Sokal's
        for ``"autocorrelation"``, else the one implied by the SE).

    Examples
    --------
    >>> e = mean([[1.0, 2.0, 3.0], [3.0, 4.0, 5.0]], method="iid")
    >>> e.value, round(e.standard_error, 4)
    (3.0, 0.5774)
    """
    return _mean_estimate(_realizations(x), method, combine, min_realizations_for_scatter)


def mean_square(x, method: str = "blocking", *, combine: str = "auto",
                min_realizations_for_scatter: int = 20) -> Estimate:
    """Estimate of <x^2> from correlated samples.

    The SE is that of the mean of the correlated series x^2 (same ``method``
    and ``combine`` as :func:`mean`).  For the grafted tip deflection this is
    <y^2> of THEORY.md section 3.1 (no centring: <y> = 0 by symmetry).

    Examples
    --------
    >>> mean_square([1.0, -1.0, 1.0, -1.0], method="iid").value
    1.0
    """
    rows = [r * r for r in _realizations(x)]
    return _mean_estimate(rows, method, combine, min_realizations_for_scatter)


def variance(x, method: str = "blocking", *, combine: str = "auto",
             min_realizations_for_scatter: int = 20) -> Estimate:
    """Variance about the sample mean, corrected for the correlation bias.

    The mean of (x - m)^2 about the pooled sample mean m is biased low by
    var(m) = 2 tau_int sigma^2 / N (for uncorrelated data this is the familiar
    factor (N - 1) / N); the value returned adds the estimated SE(m)^2 back, so
    it is unbiased to O(1/N) whatever the correlation.  The SE is that of the
    mean of the correlated series (x - m)^2 (for Gaussian iid data it
    reproduces sqrt(2 / N) sigma^2); the O(1/N) effect of centring on m
    rather than the true mean is neglected.

    Examples
    --------
    >>> e = variance([1.0, 2.0, 3.0, 4.0], method="iid")
    >>> round(e.value, 6)   # ddof=1 variance for uncorrelated data
    1.666667
    """
    rows = _realizations(x)
    m = _mean_estimate(rows, method, combine, min_realizations_for_scatter)
    centred = [(r - m.value) ** 2 for r in rows]
    sq = _mean_estimate(centred, method, combine, min_realizations_for_scatter)
    return Estimate(sq.value + m.standard_error ** 2, sq.standard_error,
                    effective_samples=sq.effective_samples,
                    autocorrelation_time=sq.autocorrelation_time)


# ---------------------------------------------------------------------------
# derived quantities
# ---------------------------------------------------------------------------
def ratio(numerator: Estimate, denominator: Estimate, covariance: float = 0.0) -> Estimate:
    """Estimate of a / b by the delta method.

    ``SE^2 = (a/b)^2 [(se_a/a)^2 + (se_b/b)^2 - 2 cov(a, b) / (a b)]``; valid
    when both relative errors are small (the bias of a/b is of second order,
    ``(a/b) (se_b/b)^2``).

    Examples
    --------
    >>> r = ratio(Estimate(2.0, 0.02), Estimate(4.0, 0.04))
    >>> r.value, round(r.standard_error, 6)
    (0.5, 0.007071)
    """
    a, b = numerator.value, denominator.value
    if b == 0.0:
        raise ParameterError("denominator must be a non-zero estimate; got value 0")
    r = a / b
    var = (numerator.standard_error / b) ** 2 \
        + (a * denominator.standard_error / b ** 2) ** 2 \
        - 2.0 * a * covariance / b ** 3
    return Estimate(r, math.sqrt(max(var, 0.0)))


def delta_method(estimate: Estimate, function: Callable[[float], float],
                 derivative: Callable[[float], float] | None = None) -> Estimate:
    """Propagate an Estimate through a smooth function: SE_f = |f'(x)| SE_x.

    Parameters
    ----------
    estimate : Estimate
    function : callable
        f(x).
    derivative : callable, optional
        f'(x); if omitted, a central difference with step 1e-6 max(|x|, SE).

    The effective sample size and autocorrelation time are carried over.

    Examples
    --------
    >>> e = delta_method(Estimate(4.0, 0.1), math.sqrt, lambda x: 0.5 / math.sqrt(x))
    >>> e.value, round(e.standard_error, 6)
    (2.0, 0.025)
    """
    x, se = estimate.value, estimate.standard_error
    if derivative is None:
        h = 1e-6 * max(abs(x), se, 1e-300)
        slope = (function(x + h) - function(x - h)) / (2.0 * h)
    else:
        slope = derivative(x)
    return Estimate(float(function(x)), abs(float(slope)) * se,
                    effective_samples=estimate.effective_samples,
                    autocorrelation_time=estimate.autocorrelation_time)


def persistence_length_from_tip(y_samples, length: float, method: str = "blocking", *,
                                combine: str = "auto") -> Estimate:
    """Persistence length lp = L^3 / (3 <y^2>) of a grafted filament.

    THEORY.md section 3.1 (equipartition, small deflection): the tip's
    transverse variance is <y^2> = L^3 / (3 lp).  The SE follows by the delta
    method, se_lp = lp se(<y^2>) / <y^2>; lp is biased high at second order by
    lp (se/<y^2>)^2.

    Parameters
    ----------
    y_samples : array_like
        Tip deflections in um (one series, 2-D array or list of realizations).
    length : float
        Contour length L in um.
    method, combine
        As in :func:`mean_square`.

    Returns
    -------
    Estimate
        lp in um.
    """
    length = check_real("length", length, low=0.0, low_open=True, unit="um")
    msq = mean_square(y_samples, method, combine=combine)
    if msq.value <= 0.0:
        raise ParameterError(f"y_samples must not be all zero; got <y^2> = {msq.value}")
    cube = length ** 3 / 3.0
    return delta_method(msq, lambda m: cube / m, lambda m: -cube / m ** 2)


# ---------------------------------------------------------------------------
# ensembles of independent values
# ---------------------------------------------------------------------------
def ensemble_mean(values) -> Estimate:
    """Mean of independent values (one per realization), SE = s / sqrt(n).

    Examples
    --------
    >>> e = ensemble_mean([1.0, 2.0, 3.0, 4.0])
    >>> e.value, round(e.standard_error, 6), e.effective_samples
    (2.5, 0.645497, 4.0)
    """
    v = np.asarray(values, dtype=float).ravel()
    if v.size < 2:
        raise ParameterError(f"values must hold at least 2 realizations; got {v.size}")
    if not np.all(np.isfinite(v)):
        raise ParameterError("values contains NaN or inf")
    return Estimate(float(v.mean()), float(v.std(ddof=1) / math.sqrt(v.size)),
                    effective_samples=float(v.size), autocorrelation_time=0.5)
