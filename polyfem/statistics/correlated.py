"""Errors of the mean of correlated series: autocorrelation, Sokal's
windowing and Flyvbjerg--Petersen blocking (with Jonsson's level choice)."""
from __future__ import annotations

import math
import warnings

import numpy as np
import scipy.fft
import scipy.stats

from polyfem.errors import ParameterError, check_integer, check_real


class UnreliableEstimateWarning(RuntimeWarning):
    """The data are too short for the error estimate to be trusted.

    Raised (as a warning) when Sokal's window or Jonsson's blocking criterion
    cannot be satisfied: the series is not much longer than its correlation
    time, and the SE returned is then probably too small.
    """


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


#: blocking warns when the chosen level has fewer blocks than this (SE of the
#: SE above 40 %, series shorter than ~100 tau_int)
_FEW_BLOCKS = 32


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
    is biased low by about twice that correlation (on AR(1) data it
    underestimates the SE markedly: docs/benchmarks.md, "Measured properties of
    the estimators").  So the estimate returned here keeps the lag-1 term,

        SE^2 = (S0 + 2 S1) / ((m - 1) (m - 2)),

    which is exactly unbiased for uncorrelated blocks and, for block means
    whose correlation beyond lag 1 vanishes, correct to O(1/m); a small
    residual excess comes from the data-dependent choice of level, and single
    runs scatter, rarely far when a chance correlation at a coarse level fails
    the test (measured on AR(1) data: docs/benchmarks.md, "Measured properties
    of the estimators"; tests/test_statistics.py checks the combined bias).  If
    the corrected value is not positive (strongly anti-correlated blocks) the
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
