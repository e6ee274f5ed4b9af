"""Exceptions and parameter checks shared by every polyfem layer.

Bad input raises :class:`ParameterError` *before* any work starts; the message
names the parameter, the allowed range and the value given, e.g.
``elements must be an integer in [2, 100000]; got 1``.
Numerical failure of a solve that polyfem cannot recover from raises
:class:`ConvergenceError`.  A feature whose optional package (an extra of the
distribution, see the README) is not installed raises :class:`MissingExtraError`
from :func:`require_extra`, before any work.
"""
from __future__ import annotations

import importlib
import math
from numbers import Integral, Real

__all__ = [
    "ParameterError",
    "ConvergenceError",
    "FileError",
    "MissingExtraError",
    "require_extra",
    "check_real",
    "check_integer",
    "check_choice",
]


class ParameterError(ValueError):
    """A parameter is missing, of the wrong type, or outside its allowed range."""


class FileError(ParameterError):
    """A file cannot be read, is damaged, or cannot be written where asked.

    The message is one line naming the file and what is wrong with it; a file
    that raised this was not modified.  A subclass of :class:`ParameterError`,
    so the command line reports it the same way (one line, exit status 2).
    """


class MissingExtraError(ParameterError):
    """A feature needs an optional package that is not installed.

    The message is one line naming the package and the extra that installs it;
    a subclass of :class:`ParameterError`, so the command line prints it and
    exits with status 2.
    """


#: importable module -> (what to call it, the extra of polyfem-filament that installs it)
EXTRAS = {
    "matplotlib": ("matplotlib", "plots"),
    "tqdm": ("tqdm", "progress"),
    "distributed": ("dask.distributed", "cluster"),
}


def require_extra(module: str, needed_for: str):
    """Import and return the optional ``module`` (a key of :data:`EXTRAS`), or
    raise :class:`MissingExtraError` saying that ``needed_for`` needs it and
    which extra installs it.

    >>> EXTRAS["distributed"]
    ('dask.distributed', 'cluster')
    """
    try:
        return importlib.import_module(module)
    except ImportError:
        package, extra = EXTRAS[module]
        raise MissingExtraError(
            f"{needed_for} needs {package}, which is not installed: "
            f"pip install 'polyfem-filament[{extra}]' (or '.[{extra}]' in a clone)") from None


class ConvergenceError(RuntimeError):
    """A nonlinear solve did not converge and could not be recovered.

    Attributes
    ----------
    details : dict
        Diagnostics (iterations, residual norms, time, step size ...).
    """

    def __init__(self, message: str, **details):
        super().__init__(message)
        self.details = details


def _fmt(x) -> str:
    return repr(x) if not isinstance(x, float) else f"{x:.6g}"


def interval_text(low=None, high=None, *, low_open: bool = False, high_open: bool = False,
                  fmt=_fmt) -> str:
    """An interval for messages and documentation; None is unbounded.

    >>> interval_text(0, None, low_open=True)
    '(0, inf)'
    >>> interval_text(2, 100000, fmt=str)
    '[2, 100000]'
    """
    lo = "(" if (low is None or low_open) else "["
    hi = ")" if (high is None or high_open) else "]"
    return f"{lo}{'-inf' if low is None else fmt(low)}, {'inf' if high is None else fmt(high)}{hi}"


def check_real(name: str, value, *, low=None, high=None, low_open=False,
               high_open=False, unit: str = "") -> float:
    """Return ``value`` as float after checking it is a finite real in range.

    >>> check_real("length", 10, low=0, low_open=True, unit="um")
    10.0
    >>> check_real("length", -1, low=0, low_open=True, unit="um")
    Traceback (most recent call last):
    ...
    polyfem.errors.ParameterError: length must be a finite number in (0, inf) um; got -1
    """
    rng = interval_text(low, high, low_open=low_open, high_open=high_open)
    rng = rng + (f" {unit}" if unit else "")
    if isinstance(value, bool) or not isinstance(value, Real):
        raise ParameterError(f"{name} must be a finite number in {rng}; got {value!r}")
    v = float(value)
    ok = math.isfinite(v)
    if ok and low is not None:
        ok = v > low if low_open else v >= low
    if ok and high is not None:
        ok = v < high if high_open else v <= high
    if not ok:
        raise ParameterError(f"{name} must be a finite number in {rng}; got {_fmt(value)}")
    return v


def check_integer(name: str, value, *, low=None, high=None) -> int:
    """Return ``value`` as int after checking it is an integer in [low, high].

    >>> check_integer("elements", 20, low=2, high=100000)
    20
    >>> check_integer("elements", 1, low=2, high=100000)
    Traceback (most recent call last):
    ...
    polyfem.errors.ParameterError: elements must be an integer in [2, 100000]; got 1
    """
    rng = interval_text(low, high, fmt=str)
    if isinstance(value, bool) or not isinstance(value, Integral):
        raise ParameterError(f"{name} must be an integer in {rng}; got {value!r}")
    v = int(value)
    if (low is not None and v < low) or (high is not None and v > high):
        raise ParameterError(f"{name} must be an integer in {rng}; got {v}")
    return v


def check_choice(name: str, value, choices) -> str:
    """Check that ``value`` is one of ``choices``.

    >>> check_choice("boundary", "free", ["free", "hinged", "grafted"])
    'free'
    >>> check_choice("boundary", "pinned", ["free", "hinged", "grafted"])
    Traceback (most recent call last):
    ...
    polyfem.errors.ParameterError: boundary must be one of 'free', 'hinged', 'grafted'; got 'pinned'
    """
    choices = list(choices)
    if value not in choices:
        listing = ", ".join(repr(c) for c in choices)
        raise ParameterError(f"{name} must be one of {listing}; got {value!r}")
    return value
