"""Estimates with honest standard errors from correlated simulation output.

The simulator produces long, strongly autocorrelated time series (the grafted
tip deflection y(t), the end-to-end distance R(t)) from a few independent
realizations.  Every comparison with theory in polyfem uses a tolerance of four
standard errors, so the error bars computed here must be right on average:
too small and tests flake, too large and tests cannot fail.

What is here
------------
* :class:`Estimate` -- a value with its standard error (SE), effective sample
  size and autocorrelation time; ``z_score``/``agrees_with`` against theory.
* Error of the mean of one correlated series:
  :func:`integrated_autocorrelation_time` (Sokal's automatic windowing) and
  :func:`blocking_standard_error` (Flyvbjerg--Petersen blocking with Jonsson's
  automatic level choice).
* :func:`mean`, :func:`mean_square`, :func:`variance` -- estimates from one
  series or from several independent realizations of different lengths.
* :func:`ratio`, :func:`delta_method`, :func:`persistence_length_from_tip`
  (THEORY.md section 3.1: lp = L^3 / (3 <y^2>)).
* Ensembles of independent values: :func:`ensemble_mean`,
  :class:`RunningMoments` (streaming, mergeable), the seed paper's stopping rule
  :func:`paper_stopping_rule` and :func:`target_relative_error_reached`.
* Distributions: :func:`ks_test`, :func:`ks_test_gaussian` (Kolmogorov--Smirnov
  on thinned correlated samples) and :func:`histogram_density`.

Conventions
-----------
The integrated autocorrelation time is measured in samples and defined as
``tau_int = 1/2 + sum_{k>=1} rho_k``, so that the variance of the mean of ``n``
samples of variance ``sigma^2`` is ``2 tau_int sigma^2 / n`` and ``n / (2
tau_int)`` is the number of effectively independent samples.  An uncorrelated
series has ``tau_int = 1/2``; an AR(1) process ``x_{k+1} = phi x_k + sqrt(1 -
phi^2) z_k`` has ``tau_int = (1 + phi) / (2 (1 - phi))``.

The sampling error of a time average is set by the run length in units of the
slowest relaxation time: the relative SE of <y^2> from a run of length T is
about sqrt(2 tau_1 / T) (THEORY.md section 3.3), i.e. 3 % needs T ~ 2200 tau_1.

Several realizations
--------------------
Every estimator accepts one series (1-D array), a 2-D array ``(realizations,
samples)`` or a list of 1-D arrays of different lengths.  The value is always
the pooled mean over all samples (each realization weighted by its length
``n_r``).  The SE is obtained in one of two ways (argument ``combine``):

``"within"``
    from the correlated samples inside each realization (the chosen
    ``method``), combined as ``SE^2 = sum_r w_r^2 SE_r^2`` with ``w_r = n_r /
    N``; exact for independent realizations if each ``SE_r`` is right, which
    requires every realization to be long compared with its autocorrelation
    time.
``"between"``
    from the scatter of the realization means,
    ``SE^2 = sum_r w_r^2 (m_r - m)^2 / (1 - sum_r w_r^2)``, which is unbiased
    for independent realizations whatever their internal correlation (if, as
    for a stationary process observed over runs much longer than tau_int, the
    variance of ``m_r`` scales as ``1 / n_r``; for equal lengths it is the
    familiar ``s^2 / R``).  Its relative uncertainty is ``1/sqrt(2 (R - 1))``.
``"auto"`` (default)
    ``"between"`` when there are at least ``min_realizations_for_scatter``
    (default 20, i.e. an SE known to +/- 16 %) realizations, otherwise
    ``"within"``.  With many realizations the scatter is the more robust
    choice: it does not rely on windowing or blocking having found the
    plateau, and it also covers realizations that are short compared with
    tau_int.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
import scipy.fft
import scipy.stats

from polyfem.errors import ParameterError, check_choice, check_integer, check_real

__all__ = [
    "Estimate",
    "UnreliableEstimateWarning",
    "autocorrelation",
    "integrated_autocorrelation_time",
    "blocking_standard_error",
    "mean",
    "mean_square",
    "variance",
    "ratio",
    "delta_method",
    "persistence_length_from_tip",
    "ensemble_mean",
    "RunningMoments",
    "paper_stopping_rule",
    "target_relative_error_reached",
    "KSResult",
    "ks_test",
    "ks_test_gaussian",
    "HistogramDensity",
    "histogram_density",
]

_METHODS = ("blocking", "autocorrelation", "iid")
#: blocking warns when the chosen level has fewer blocks than this (SE of the
#: SE above 40 %, series shorter than ~100 tau_int)
_FEW_BLOCKS = 32
_COMBINE = ("auto", "within", "between")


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


# ---------------------------------------------------------------------------
# autocorrelation
# ---------------------------------------------------------------------------
def _autocovariance(rows: list[np.ndarray], center: float, max_lag: int) -> np.ndarray:
    """Pooled autocovariance C_k, k = 0..max_lag, about a common ``center``.

    C_k = sum_r sum_i d_{r,i} d_{r,i+k} / sum_r max(n_r - k, 0): each lag is
    normalised by its own number of products (no 1 - k/n taper), computed by
    zero-padded FFT in O(n log n).
    """
    sums = np.zeros(max_lag + 1)
    pairs = np.zeros(max_lag + 1)
    for r in rows:
        n = r.size
        d = r - center
        nfft = scipy.fft.next_fast_len(2 * n, real=True)
        f = scipy.fft.rfft(d, nfft)
        acf = scipy.fft.irfft(f * np.conj(f), nfft)[: min(n, max_lag + 1)]
        sums[: acf.size] += acf
        pairs[: acf.size] += n - np.arange(acf.size)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(pairs > 0, sums / np.maximum(pairs, 1), np.nan)


def autocorrelation(x, max_lag: int | None = None) -> np.ndarray:
    """Normalised autocorrelation function rho_k of a series, by FFT.

    Parameters
    ----------
    x : array_like
        One series, or several realizations (pooled about their common mean).
    max_lag : int, optional
        Largest lag in samples (default: length of the longest realization - 1).

    Returns
    -------
    numpy.ndarray, shape (max_lag + 1,)
        rho_k = C_k / C_0 with rho_0 = 1 (NaN for a constant series).

    Examples
    --------
    >>> rho = autocorrelation([1.0, -1.0, 1.0, -1.0])
    >>> [round(float(r), 12) for r in rho]
    [1.0, -1.0, 1.0, -1.0]
    """
    rows = _realizations(x)
    longest = max(r.size for r in rows)
    if max_lag is None:
        max_lag = longest - 1
    max_lag = check_integer("max_lag", max_lag, low=0, high=longest - 1)
    center = float(np.mean(np.concatenate(rows)))
    acov = _autocovariance(rows, center, max_lag)
    with np.errstate(invalid="ignore", divide="ignore"):
        return acov / acov[0]


def _sokal_window(rho: np.ndarray, c: float) -> tuple[float, int, bool]:
    """Sokal's automatic window: smallest M >= 1 with M >= c tau(M).

    Returns (tau_int(M), M, found).  If no M up to the largest lag satisfies
    the condition, the largest lag is used and ``found`` is False.
    """
    if rho.size < 2 or not np.isfinite(rho[0]):
        return 0.5, 0, True
    tau = 0.5 + np.cumsum(np.nan_to_num(rho[1:]))
    window = np.arange(1, rho.size)
    ok = window >= c * tau
    if np.any(ok):
        i = int(np.argmax(ok))
        return float(tau[i]), int(window[i]), True
    return float(tau[-1]), int(window[-1]), False


def integrated_autocorrelation_time(x, c: float = 5.0) -> float:
    """Integrated autocorrelation time by Sokal's automatic windowing.

    tau_int(M) = 1/2 + sum_{k=1}^{M} rho_k, with the window M chosen as the
    smallest M >= c tau_int(M) (A. D. Sokal, "Monte Carlo methods in
    statistical mechanics: foundations and new algorithms", Cargese lectures
    1996, section 3).  The truncation bias is about exp(-c) for an exponential
    correlation (0.7 % for c = 5), the statistical error var(tau) ~ 2 (2M + 1)
    tau^2 / n.  The autocovariance is computed by FFT; several realizations
    are pooled about their common mean (C_k summed over realizations).

    Parameters
    ----------
    x : array_like
        One series (n samples), a 2-D array (realizations, samples) or a list
        of 1-D arrays.
    c : float
        Window constant (default 5).

    Returns
    -------
    float
        tau_int in samples, with the convention var(mean) = 2 tau_int var / n.
        0.5 for a constant series.

    Warns
    -----
    UnreliableEstimateWarning
        If no window satisfies the criterion, or the data are shorter than 50
        autocorrelation times per realization.

    Examples
    --------
    >>> integrated_autocorrelation_time(np.tile([1.0, -1.0], 500)) < 0.01
    True
    """
    c = check_real("c", c, low=0.0, low_open=True)
    rows = _realizations(x)
    tau, _, _ = _sokal(rows, c)
    return tau


def _sokal(rows: list[np.ndarray], c: float, center: float | None = None):
    """Return (tau_int, window M, autocovariance C_0..C_M) with warnings."""
    if center is None:
        center = float(np.mean(np.concatenate(rows)))
    longest = max(r.size for r in rows)
    acov = _autocovariance(rows, center, longest - 1)
    if not acov[0] > 0.0:
        return 0.5, 0, acov[:1]
    tau, window, found = _sokal_window(acov / acov[0], c)
    mean_length = sum(r.size for r in rows) / len(rows)
    if not found or mean_length < 50.0 * tau:
        warnings.warn(
            f"autocorrelation window: series of {mean_length:.0f} samples per "
            f"realization is not much longer than tau_int = {tau:.3g} samples "
            f"(window criterion {'met' if found else 'not met'}); the standard "
            "error is unreliable, probably too small",
            UnreliableEstimateWarning, stacklevel=3)
    return tau, window, acov[: window + 1]


# ---------------------------------------------------------------------------
# blocking
# ---------------------------------------------------------------------------
def _blocking_levels(x: np.ndarray, center: float, min_blocks: int):
    """Per blocking level: number of blocks m_k, S0_k and S1_k.

    Level k has blocks of 2^k samples (pairs of level k-1 averaged, a trailing
    odd block dropped); S0 = sum (B_i - center)^2, S1 = sum (B_i - center)
    (B_{i+1} - center).
    """
    counts, s0, s1 = [], [], []
    y = x
    while y.size >= min_blocks:
        d = y - center
        counts.append(y.size)
        s0.append(float(d @ d))
        s1.append(float(d[:-1] @ d[1:]))
        half = y.size // 2
        y = 0.5 * (y[0:2 * half:2] + y[1:2 * half:2])
    return np.array(counts), np.array(s0), np.array(s1)


def blocking_standard_error(x, confidence: float = 0.99, min_blocks: int = 8) -> float:
    """Standard error of the mean of a correlated series by blocking.

    Flyvbjerg--Petersen blocking (J. Chem. Phys. 91:461, 1989): replace the
    series by means of pairs, repeatedly; once blocks are longer than the
    correlation time the block means are independent and their scatter gives
    the SE.  The level is chosen automatically by Jonsson's test (PRE
    98:043304, 2018): the first level j at which
    ``M_j = sum_{k>=j} m_k (S1_k / S0_k)^2`` (m_k blocks, S1/S0 their lag-1
    autocorrelation) is below the ``confidence`` quantile of chi^2 with as
    many degrees of freedom as levels summed (the theorem's d - j; Jonsson's
    reference code indexes its quantile table differently).

    At the chosen level the lag-1 correlation of the block means is not
    significant but not zero either: the plain estimate ``S0 / (m (m - 1))``
    is biased low by about twice that correlation.  Measured on AR(1) with phi
    = 0.9 and n = 8192, Jonsson's level gives E[SE^2] / var(mean) = 0.76 and
    |z| > 2 for 8.7 % of runs (instead of 4.55 %).  So the estimate returned
    here keeps the lag-1 term,

        SE^2 = (S0 + 2 S1) / ((m - 1) (m - 2)),

    which is exactly unbiased for uncorrelated blocks and, for block means
    whose correlation beyond lag 1 vanishes, correct to O(1/m).  Measured
    (2000 runs each): E[SE^2] / var(mean) = 1.017, 1.019 and 1.006 for AR(1)
    phi = 0.9 (n = 1e4), 0.99 (n = 1e5), 0.5 (n = 4000), with |z| > 2 in 4.6,
    4.5 and 4.3 % of runs; the residual +1 to +3 % (+3.1 % for 24 runs of
    90 -- 350 tau_int combined, tests/test_statistics.py) comes from the
    data-dependent choice of level.  Single runs scatter: SE / true SE has a
    1 -- 99 % range of 0.83 -- 1.28 at n = 860 tau_int, with rare runs up to
    1.7 when a chance correlation at a coarse level fails the test.  If the
    corrected value is not positive (strongly anti-correlated blocks) the
    plain one is returned.

    Parameters
    ----------
    x : array_like, shape (n,)
        One series.
    confidence : float
        Level of Jonsson's test (default 0.99, as in the paper).
    min_blocks : int
        Coarsest level considered has at least this many blocks (default 8).

    Returns
    -------
    float
        SE of the sample mean (0 for a constant series).

    Warns
    -----
    UnreliableEstimateWarning
        If no level passes the test (the coarsest level is then used) or the
        chosen level has fewer than 32 blocks: the series is too short for its
        correlation time (shorter than ~100 tau_int).  Note that a short
        series also *looks* less correlated than it is, so the absence of the
        warning is no proof of a long enough run.

    Examples
    --------
    >>> x = np.random.default_rng(0).standard_normal(4096)
    >>> se = blocking_standard_error(x)
    >>> bool(abs(se / (x.std(ddof=1) / 64) - 1) < 0.1)
    True
    """
    confidence = check_real("confidence", confidence, low=0.0, high=1.0,
                            low_open=True, high_open=True)
    min_blocks = check_integer("min_blocks", min_blocks, low=4)
    rows = _realizations(x)
    if len(rows) != 1:
        raise ParameterError(
            f"x must be one 1-D series; got {len(rows)} realizations "
            "(use mean(x, method='blocking') to combine several)")
    return _blocking_se(rows[0], confidence, min_blocks)


def _blocking_se(x: np.ndarray, confidence: float = 0.99, min_blocks: int = 8) -> float:
    n = x.size
    if n < min_blocks:
        warnings.warn(f"blocking: {n} samples are fewer than min_blocks = {min_blocks}; "
                      "using the uncorrelated formula", UnreliableEstimateWarning,
                      stacklevel=3)
        return float(np.std(x, ddof=1) / math.sqrt(n)) if n > 1 else math.inf
    counts, s0, s1 = _blocking_levels(x, float(np.mean(x)), min_blocks)
    if s0[0] == 0.0:
        return 0.0
    with np.errstate(invalid="ignore", divide="ignore"):
        stat = counts * np.where(s0 > 0, s1 / s0, 0.0) ** 2
    tail = np.cumsum(stat[::-1])[::-1]
    dof = np.arange(counts.size, 0, -1)
    passed = np.nonzero(tail < scipy.stats.chi2.ppf(confidence, dof))[0]
    level = int(passed[0]) if passed.size else counts.size - 1
    m = counts[level]
    if not passed.size or m < _FEW_BLOCKS:
        warnings.warn(
            f"blocking: the {n}-sample series decorrelates only at blocks of "
            f"{2 ** level} samples ({m} blocks{'' if passed.size else ', test not passed'}); "
            "it is too short for its correlation time and the standard error is "
            "unreliable, probably too small", UnreliableEstimateWarning, stacklevel=3)
    corrected = s0[level] + 2.0 * s1[level]
    if corrected > 0.0:
        return math.sqrt(corrected / ((m - 1) * (m - 2)))
    return math.sqrt(s0[level] / (m * (m - 1)))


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
        removes that bias for a fixed window M).  Measured over 4000 AR(1)
        runs, phi = 0.9: E[SE^2]/var(mean) = 1.11, 1.016, 1.002 for runs of
        108, 430 and 1700 tau_int -- the residual, conservative excess comes
        from the data-dependent window (divisor N instead: 0.98, 0.99, 0.996);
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


class RunningMoments:
    """Streaming mean and variance (Welford), mergeable across workers.

    Each observation is a scalar (``shape=()``) or an array of fixed ``shape``
    (e.g. one MSD curve per realization).  ``add`` takes one observation or a
    batch stacked along a new first axis; a batch is reduced by a two-pass
    formula and folded in with the exact pairwise update of Chan, Golub &
    LeVeque (1979):

        n = n_a + n_b,  delta = mean_b - mean_a,
        mean = mean_a + delta n_b / n,
        M2 = M2_a + M2_b + delta^2 n_a n_b / n.

    This is an identity, so merging accumulators of disjoint data gives the
    moments of the union; different orders or groupings agree up to rounding
    (about 1e-15 relative), not bitwise.

    Examples
    --------
    >>> a = RunningMoments().add([1.0, 2.0, 3.0])
    >>> b = RunningMoments().add(4.0).add(5.0)
    >>> m = a.merge(b)
    >>> m.count, m.mean, m.variance
    (5, 3.0, 2.5)
    """

    def __init__(self, shape: tuple[int, ...] = ()):
        self._shape = tuple(int(s) for s in shape)
        self._count = 0
        self._mean = np.zeros(self._shape)
        self._m2 = np.zeros(self._shape)

    @property
    def shape(self) -> tuple[int, ...]:
        return self._shape

    def add(self, values) -> "RunningMoments":
        """Add one observation or a batch (first axis); returns ``self``."""
        v = np.asarray(values, dtype=float)
        if v.shape == self._shape:
            v = v[np.newaxis]
        elif v.shape[1:] != self._shape:
            raise ParameterError(
                f"values must have shape {self._shape} or (k, *{self._shape}); "
                f"got {v.shape}")
        if v.shape[0] == 0:
            return self
        if not np.all(np.isfinite(v)):
            raise ParameterError("values contains NaN or inf")
        n_b = v.shape[0]
        mean_b = v.mean(axis=0)
        m2_b = ((v - mean_b) ** 2).sum(axis=0)
        self._count, self._mean, self._m2 = _chan_merge(
            self._count, self._mean, self._m2, n_b, mean_b, m2_b)
        return self

    def merge(self, other: "RunningMoments") -> "RunningMoments":
        """Return a new accumulator holding the data of ``self`` and ``other``."""
        if other._shape != self._shape:
            raise ParameterError(f"other must have shape {self._shape}; got {other._shape}")
        out = RunningMoments(self._shape)
        out._count, out._mean, out._m2 = _chan_merge(
            self._count, self._mean, self._m2, other._count, other._mean, other._m2)
        return out

    @property
    def count(self) -> int:
        return self._count

    @property
    def mean(self):
        """Mean (NaN while empty)."""
        return _scalar(self._mean if self._count else np.full(self._shape, np.nan))

    @property
    def variance(self):
        """Sample variance with ddof = 1 (NaN with fewer than 2 observations)."""
        if self._count < 2:
            return _scalar(np.full(self._shape, np.nan))
        return _scalar(self._m2 / (self._count - 1))

    @property
    def standard_error(self):
        """SE of the mean, sqrt(variance / count), for independent observations."""
        if self._count < 2:
            return _scalar(np.full(self._shape, np.nan))
        return _scalar(np.sqrt(self._m2 / (self._count - 1) / self._count))

    def estimate(self) -> Estimate:
        """The mean as an :class:`Estimate` (scalar accumulators only)."""
        if self._shape != ():
            raise ParameterError(f"estimate() needs a scalar accumulator; shape is {self._shape}")
        if self._count < 2:
            raise ParameterError(f"estimate() needs at least 2 observations; got {self._count}")
        return Estimate(self.mean, self.standard_error,
                        effective_samples=float(self._count), autocorrelation_time=0.5)

    def state_dict(self) -> dict:
        """Plain-array state, for checkpoints (HDF5/npz)."""
        return {"count": np.int64(self._count), "mean": np.array(self._mean),
                "m2": np.array(self._m2)}

    @classmethod
    def from_state_dict(cls, state: dict) -> "RunningMoments":
        mean_ = np.asarray(state["mean"], dtype=float)
        out = cls(mean_.shape)
        out._count = int(state["count"])
        out._mean = mean_.copy()
        out._m2 = np.asarray(state["m2"], dtype=float).reshape(mean_.shape).copy()
        return out


def _chan_merge(n_a, mean_a, m2_a, n_b, mean_b, m2_b):
    n = n_a + n_b
    if n_b == 0:
        return n_a, np.array(mean_a, dtype=float), np.array(m2_a, dtype=float)
    if n_a == 0:
        return n_b, np.array(mean_b, dtype=float), np.array(m2_b, dtype=float)
    delta = mean_b - mean_a
    mean_ = mean_a + delta * (n_b / n)
    m2 = m2_a + m2_b + delta ** 2 * (n_a * n_b / n)
    return n, mean_, m2


def _scalar(a: np.ndarray):
    return float(a) if a.ndim == 0 else a.copy()


# ---------------------------------------------------------------------------
# stopping rules
# ---------------------------------------------------------------------------
def paper_stopping_rule(history: Sequence, window: int = 5, tolerance: float = 0.03) -> bool:
    """The seed paper's rule for the size of an ensemble.

    "The ensemble was considered to contain enough realizations ... if for
    each consecutive addition of the last five realizations to the ensemble
    the mean square transverse displacement did not change by more than 3 %."
    Returns True when each of the last ``window`` changes of the running
    estimate is below ``tolerance`` relative to the previous value.

    This is not an error bar: adding the n-th of n realizations moves the
    mean by about (scatter of one realization) / n, while the SE is scatter /
    sqrt(n), so the rule stops when the relative SE is still about
    sqrt(tolerance x relative scatter): with one realization scattering by
    50 %, at about n = 17 and a 12 % SE.  Use
    :func:`target_relative_error_reached` for a stated accuracy.

    Parameters
    ----------
    history : sequence of float or Estimate
        Running estimate after each realization was added (oldest first).
    window, tolerance
        Five realizations and 3 % in the paper.

    Examples
    --------
    >>> paper_stopping_rule([1.0, 1.2, 1.1, 1.11, 1.12, 1.115, 1.12, 1.121])
    True
    >>> paper_stopping_rule([1.0, 1.2, 1.1, 1.11, 1.12, 1.115, 1.2])
    False
    """
    window = check_integer("window", window, low=1)
    tolerance = check_real("tolerance", tolerance, low=0.0, low_open=True)
    h = np.array([v.value if isinstance(v, Estimate) else float(v) for v in history])
    if h.size < window + 1:
        return False
    recent = h[-(window + 1):]
    prev = recent[:-1]
    if np.any(prev == 0.0):
        return False
    return bool(np.all(np.abs(np.diff(recent)) < tolerance * np.abs(prev)))


def target_relative_error_reached(estimate: Estimate, target: float) -> bool:
    """True when ``estimate.relative_error <= target`` (e.g. 0.03 for 3 %).

    Examples
    --------
    >>> target_relative_error_reached(Estimate(0.055, 0.0015), 0.03)
    True
    """
    target = check_real("target", target, low=0.0, low_open=True)
    return bool(estimate.relative_error <= target)


# ---------------------------------------------------------------------------
# distributions
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class KSResult:
    """Result of a Kolmogorov--Smirnov test on thinned samples.

    Attributes
    ----------
    statistic : float
        KS distance sup |F_n - F|.
    pvalue : float
        Two-sided p-value for the thinned (approximately independent) samples.
    samples_used : int
        Number of samples after thinning.
    stride : int
        Thinning stride in samples.
    autocorrelation_time : float
        tau_int (samples) used to choose the stride.
    """

    statistic: float
    pvalue: float
    samples_used: int
    stride: int
    autocorrelation_time: float


def ks_test(samples, cdf: Callable, autocorrelation_time: float | None = None, *,
            stride: int | None = None, thinning: float = 3.0) -> KSResult:
    """Kolmogorov--Smirnov test of correlated samples against a CDF.

    The KS p-value assumes independent samples; correlated samples inflate
    the statistic and reject a true law far too often.  The series is
    therefore thinned with stride ``1 + ceil(thinning * tau_int)``
    (tau_int estimated by :func:`integrated_autocorrelation_time` unless
    given).  Measured rejection rates at the 5 % level for AR(1) with phi =
    0.9 (1000 runs each): 5.9 -- 6.6 % with a stride of 2 tau_int + 1
    (residual lag correlation 0.11), 4.9 -- 6.0 % with 3 tau_int + 1 (0.04),
    hence ``thinning = 3`` by default.

    Parameters
    ----------
    samples : array_like
        One series, a 2-D array (realizations, samples) or a list of
        realizations (each thinned, then pooled).
    cdf : callable
        Cumulative distribution function F(x), vectorised.
    autocorrelation_time : float, optional
        tau_int in samples, if known.
    stride : int, optional
        Explicit thinning stride (overrides ``thinning``).
    thinning : float
        Stride in units of tau_int.

    Returns
    -------
    KSResult
    """
    rows = _realizations(samples, "samples")
    if stride is None:
        if autocorrelation_time is None:
            autocorrelation_time = integrated_autocorrelation_time(rows)
        tau = check_real("autocorrelation_time", autocorrelation_time, low=0.0)
        thinning = check_real("thinning", thinning, low=0.0)
        stride = 1 + int(math.ceil(thinning * tau))
    else:
        stride = check_integer("stride", stride, low=1)
        tau = float("nan") if autocorrelation_time is None else float(autocorrelation_time)
    thinned = np.concatenate([r[::stride] for r in rows])
    res = scipy.stats.kstest(thinned, cdf)
    return KSResult(float(res.statistic), float(res.pvalue), int(thinned.size),
                    int(stride), float(tau))


def ks_test_gaussian(samples, mean: float, std: float,
                     autocorrelation_time: float | None = None, **kwargs) -> KSResult:
    """KS test of correlated samples against the normal law N(mean, std^2).

    See :func:`ks_test` for the thinning; ``kwargs`` (``stride``,
    ``thinning``) are passed on.  For P(y) of the grafted tip, mean = 0 and
    std = sqrt(L^3 / (3 lp)) (THEORY.md section 3.1).
    """
    mu = check_real("mean", mean)
    sigma = check_real("std", std, low=0.0, low_open=True)
    return ks_test(samples, scipy.stats.norm(loc=mu, scale=sigma).cdf,
                   autocorrelation_time, **kwargs)


@dataclass(frozen=True)
class HistogramDensity:
    """A normalised histogram with per-bin error bars.

    Attributes
    ----------
    edges : ndarray, shape (bins + 1,)
    centers : ndarray, shape (bins,)
    density : ndarray, shape (bins,)
        counts / (N width): integrates to the fraction of samples in range.
    error : ndarray, shape (bins,)
        sqrt(counts) / (N width), times sqrt(2 tau_int) if a correlation time
        was given.
    counts : ndarray of int, shape (bins,)
    samples : int
        N, all samples including those outside ``range``.
    """

    edges: np.ndarray
    centers: np.ndarray
    density: np.ndarray
    error: np.ndarray
    counts: np.ndarray
    samples: int


def histogram_density(x, bins=50, range=None, *,
                      autocorrelation_time: float | None = None) -> HistogramDensity:
    """Probability density P(x) with Poisson error bars per bin.

    The error of a bin with k counts is sqrt(k) / (N width) (Poisson; for a
    bin holding a fraction p of the samples the exact binomial error is
    smaller by sqrt(1 - p)).  Counts of correlated samples fluctuate more:
    pass ``autocorrelation_time`` (of x, in samples) to scale the errors by
    sqrt(2 tau_int), an approximation (the indicator of a bin decorrelates no
    slower than x itself for Gaussian processes).  Normalised over all N
    samples, so samples outside ``range`` lower the density rather than being
    renormalised away.

    Parameters
    ----------
    x : array_like
        Samples (any shape; flattened) or a list of realizations.
    bins : int or sequence
        As in :func:`numpy.histogram`.
    range : (float, float), optional
        As in :func:`numpy.histogram`.

    Examples
    --------
    >>> h = histogram_density([0.1, 0.2, 0.6, 0.7], bins=2, range=(0.0, 1.0))
    >>> h.density.tolist(), h.error.tolist()
    ([1.0, 1.0], [0.7071067811865476, 0.7071067811865476])
    """
    data = np.concatenate([r.ravel() for r in _realizations(
        np.ravel(x) if isinstance(x, np.ndarray) else x)])
    counts, edges = np.histogram(data, bins=bins, range=range)
    width = np.diff(edges)
    n = data.size
    density = counts / (n * width)
    error = np.sqrt(counts) / (n * width)
    if autocorrelation_time is not None:
        tau = check_real("autocorrelation_time", autocorrelation_time, low=0.0)
        error = error * math.sqrt(max(2.0 * tau, 1.0))
    return HistogramDensity(edges, 0.5 * (edges[:-1] + edges[1:]), density, error,
                            counts, int(n))
