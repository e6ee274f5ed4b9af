"""Time expressions of a scene: seconds or multiples of tau_c.

``"tau/1000"``, ``"30 tau"``, ``"3e-4"`` and plain numbers (seconds) are
resolved against the longest relaxation time tau_c (s) of each scene point.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from numbers import Real

from ..errors import ParameterError

_NUM = r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?"
_TAU = re.compile(rf"^\s*(?:(?P<a>{_NUM})\s*\*?\s*)?tau(?:_c)?\s*(?:/\s*(?P<b>{_NUM}))?\s*$")
_SECONDS = re.compile(rf"^\s*(?P<a>{_NUM})\s*(?:s)?\s*$")
TIME_HINT = "a time ('tau/1000', '30 tau', '2e-4' s or a number of seconds)"


@dataclass(frozen=True)
class Time:
    """A time given in seconds (``unit="s"``) or in multiples of tau_c (``unit="tau"``)."""

    value: float
    unit: str = "s"

    def seconds(self, tau_c: float) -> float:
        """The time in s, with tau_c in s."""
        return self.value * tau_c if self.unit == "tau" else self.value

    def canonical(self):
        """Seconds as a float, or ``"<m> tau"`` (the form stored in the canonical scene)."""
        return float(self.value) if self.unit == "s" else f"{float(self.value)!r} tau"

    def __str__(self):
        return f"{self.value:g} s" if self.unit == "s" else f"{self.value:g} tau"


def parse_time(value, path: str = "time") -> Time:
    """Parse a time expression.

    Numbers are seconds; strings are ``"3e-4"`` or ``"3e-4 s"`` (seconds),
    ``"tau"``, ``"30 tau"``, ``"30*tau"``, ``"tau/1000"`` or ``"2 tau/1000"``
    (multiples of tau_c; ``tau_c`` is accepted for ``tau``).

    >>> parse_time("tau/1000")
    Time(value=0.001, unit='tau')
    >>> parse_time("30 tau").seconds(0.1)
    3.0
    >>> parse_time(2e-4)
    Time(value=0.0002, unit='s')
    >>> parse_time("fast", "observe.tip.every")
    Traceback (most recent call last):
    ...
    polyfem.errors.ParameterError: observe.tip.every: expected a time ('tau/1000', '30 tau', '2e-4' s or a number of seconds); got 'fast'
    """
    if isinstance(value, Time):
        return value
    if isinstance(value, Real) and not isinstance(value, bool):
        v = float(value)
        if math.isfinite(v):
            return Time(v, "s")
    elif isinstance(value, str):
        m = _TAU.match(value)
        if m:
            a = float(m.group("a")) if m.group("a") else 1.0
            b = float(m.group("b")) if m.group("b") else 1.0
            if b != 0 and math.isfinite(a / b):
                return Time(a / b, "tau")
        m = _SECONDS.match(value)
        if m and math.isfinite(float(m.group("a"))):
            return Time(float(m.group("a")), "s")
    raise ParameterError(f"{path}: expected {TIME_HINT}; got {value!r}")
