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
from .correlated import autocorrelation, blocking_standard_error, integrated_autocorrelation_time
from .distributions import HistogramDensity, KSResult, histogram_density, ks_test, ks_test_gaussian
from .estimate import Estimate, UnreliableEstimateWarning
from .estimators import (RunningMoments, delta_method, ensemble_mean, mean, mean_square,
                         persistence_length_from_tip, ratio, variance)
from .stopping import paper_stopping_rule, target_relative_error_reached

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
