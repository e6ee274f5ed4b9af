"""Distributions: Kolmogorov--Smirnov tests on thinned correlated samples and
histogram densities."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
import scipy.fft
import scipy.stats

from polyfem.errors import check_integer, check_real

from .correlated import _realizations, integrated_autocorrelation_time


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
    given).  A stride of 3 tau_int + 1 (``thinning = 3``, the default) keeps
    the rejection rate of a true law at the nominal level on AR(1) data, a
    stride of 2 tau_int + 1 does not quite (the measured rates:
    docs/benchmarks.md, "Measured properties of the estimators").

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
