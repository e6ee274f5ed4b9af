"""Stopping rules for the size of an ensemble.

:func:`paper_stopping_rule` and :func:`target_relative_error_reached` judge a
running estimate; :func:`paper_rule` and :func:`target_error_rule` wrap them
as ``stop_rule`` callables for :func:`polyfem.ensemble.run_ensemble` (each
evaluated on the per-realization values of an observable).
"""
from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

from polyfem.errors import ParameterError, check_integer, check_real

from .estimate import Estimate
from .estimators import ensemble_mean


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


class _ObservableRule:
    """Per-realization scalar ``observable_fn(result)``, cached along the prefix."""

    def __init__(self, observable_fn):
        if not callable(observable_fn):
            raise ParameterError(f"observable_fn must be callable; got {observable_fn!r}")
        self._fn = observable_fn
        self._objects: list = []
        self._values: list = []

    def values(self, results: Sequence) -> list:
        cached = len(self._objects)
        same = cached <= len(results) and (cached == 0 or (
            results[0] is self._objects[0] and results[cached - 1] is self._objects[-1]))
        if not same:  # a different ensemble: start over
            self._objects, self._values = [], []
        for r in results[len(self._objects):]:
            v = self._fn(r)
            v = v.value if hasattr(v, "value") and hasattr(v, "standard_error") else v
            self._objects.append(r)
            self._values.append(float(v))
        return self._values


class _PaperRule(_ObservableRule):
    def __init__(self, observable_fn, window, tolerance):
        super().__init__(observable_fn)
        self.window = check_integer("window", window, low=1)
        self.tolerance = check_real("tolerance", tolerance, low=0.0, low_open=True)

    def __call__(self, results) -> bool:
        v = np.asarray(self.values(results))
        running = np.cumsum(v) / np.arange(1, v.size + 1)
        return paper_stopping_rule(list(running), self.window, self.tolerance)

    def __repr__(self):
        return f"paper_rule({self._fn!r}, window={self.window}, tolerance={self.tolerance})"


class _TargetErrorRule(_ObservableRule):
    def __init__(self, observable_fn, target):
        super().__init__(observable_fn)
        self.target = check_real("target", target, low=0.0, low_open=True)

    def __call__(self, results) -> bool:
        v = self.values(results)
        if len(v) < 2:
            return False
        return target_relative_error_reached(ensemble_mean(v), self.target)

    def __repr__(self):
        return f"target_error_rule({self._fn!r}, target={self.target})"


def paper_rule(observable_fn: Callable, window: int = 5, tolerance: float = 0.03):
    """Stopping rule of the seed paper on the ensemble mean of an observable.

    The running estimate after n realizations is the mean of
    ``observable_fn(result_i)`` over i < n (e.g. each realization's mean
    square tip deflection, um^2); the rule holds when each of the last
    ``window`` additions changed it by less than ``tolerance`` (relative),
    :func:`polyfem.statistics.paper_stopping_rule`.  Not an error bar: see
    its docstring; prefer :func:`target_error_rule`.

    Parameters
    ----------
    observable_fn : callable
        ``observable_fn(result) -> float`` (or an Estimate, its value is used).
    window, tolerance
        5 and 3 % in the paper.

    Returns
    -------
    callable
        A ``stop_rule`` for :func:`run_ensemble` (needs ``window + 1`` realizations).
    """
    return _PaperRule(observable_fn, window, tolerance)


def target_error_rule(observable_fn: Callable, target: float):
    """Stop when the ensemble mean of an observable has relative SE <= ``target``.

    The SE is the scatter of the per-realization values, s / sqrt(n)
    (:func:`polyfem.statistics.ensemble_mean`), which is right for
    independent realizations whatever their internal correlation.  The
    first few realizations give a noisy SE, so set ``min_realizations`` of
    :func:`run_ensemble` (e.g. 10) to avoid stopping on a lucky small scatter.

    Parameters
    ----------
    observable_fn : callable
        ``observable_fn(result) -> float``.
    target : float
        Relative standard error, e.g. 0.03 for 3 %.
    """
    return _TargetErrorRule(observable_fn, target)
