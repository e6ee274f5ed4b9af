"""Time-step schedules: constant steps and the seed paper's variable schedule.

A schedule is a list of :class:`Segment` (number of steps, step length dt in s,
and whether observables are collected). Times are in seconds; relaxation
times come from the caller (e.g. ``polyfem.theory.longest_relaxation_time``
with ``convention="exact"`` or ``"paper"``, the seed paper's q_1 choice).

* :class:`ConstantSchedule`: an equilibration phase, then collection with one
  constant dt (required by the time-origin-averaged, multi-tau MSD).
* :class:`PaperSchedule`: the seed paper's scheme (its Fig. "timeline"): coarse
  steps while the filament equilibrates over tau_c, then the finest step, which
  grows tenfold every decade of collection time up to a largest step, which is
  then kept to the end. Sample times are log-spaced (~90 per decade), which suits
  the one-time-origin MSD estimator the paper uses.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import List

from ..errors import ParameterError, check_integer, check_real

__all__ = ["Segment", "ConstantSchedule", "PaperSchedule"]


@dataclass(frozen=True)
class Segment:
    """``steps`` steps of ``dt`` seconds; ``collect``: observables are fed."""

    steps: int
    dt: float
    collect: bool

    @property
    def duration(self) -> float:
        return self.steps * self.dt


def _steps(name, duration, dt):
    n = duration / dt
    k = int(round(n))
    if k < 0 or abs(n - k) > 1e-6 * max(1.0, n):
        raise ParameterError(f"{name} ({duration:.6g} s) must be a whole number of steps of "
                             f"{dt:.6g} s; got {n:.6g} steps")
    return k


@dataclass(frozen=True)
class ConstantSchedule:
    """Equilibrate for ``equilibration`` s with steps ``equilibration_dt``
    (default dt), then collect for ``duration`` s with steps ``dt``."""

    dt: float
    duration: float
    equilibration: float = 0.0
    equilibration_dt: float = 0.0

    def __post_init__(self):
        check_real("run.dt", self.dt, low=0.0, low_open=True, unit="s")
        check_real("run.duration", self.duration, low=0.0, low_open=True, unit="s")
        check_real("run.equilibration", self.equilibration, low=0.0, unit="s")
        check_real("run.equilibration_dt", self.equilibration_dt, low=0.0, unit="s")

    def segments(self) -> List[Segment]:
        out = []
        if self.equilibration > 0:
            edt = self.equilibration_dt or self.dt
            out.append(Segment(max(1, int(math.ceil(self.equilibration / edt - 1e-9))), edt, False))
        out.append(Segment(_steps("run.duration", self.duration, self.dt), self.dt, True))
        return out

    @property
    def largest_dt(self) -> float:
        return max(self.dt, self.equilibration_dt or 0.0)

    @property
    def constant_collection(self) -> bool:
        return True


@dataclass(frozen=True)
class PaperSchedule:
    """The seed paper's variable time stepping.

    Parameters
    ----------
    relaxation_time : float
        tau_c, s.
    duration : float
        Collection time after equilibration, s (the paper: ~29 tau_c of its 30).
    equilibration : float
        Coarse-step equilibration time, s (the paper: tau_c).
    coarse_dt : float
        Step during equilibration, s.
    finest_dt : float
        First collection step, s.
    largest_dt : float
        The step stops growing here, s.
    steps_per_decade : int
        Steps in each decade (the first decade starts at t = 0).
    """

    relaxation_time: float
    duration: float
    equilibration: float
    coarse_dt: float
    finest_dt: float
    largest_dt: float
    steps_per_decade: int = 90

    def __post_init__(self):
        for k in ("relaxation_time", "duration", "coarse_dt", "finest_dt", "largest_dt"):
            check_real(f"run.{k}", getattr(self, k), low=0.0, low_open=True, unit="s")
        check_real("run.equilibration", self.equilibration, low=0.0, unit="s")
        check_integer("run.steps_per_decade", self.steps_per_decade, low=1, high=10 ** 7)
        if self.largest_dt < self.finest_dt:
            raise ParameterError(f"run.largest_dt ({self.largest_dt:.3g} s) must be >= "
                                 f"run.finest_dt ({self.finest_dt:.3g} s)")

    @classmethod
    def paper(cls, relaxation_time: float, duration_in_tau: float = 29.0,
              finest_fraction: float = 1e-5, largest_fraction: float = 1e-2,
              coarse_fraction: float = 1e-2, steps_per_decade: int = 90):
        """The paper's settings in units of tau_c: equilibrate 1 tau_c with
        tau_c/100 steps, then collect from tau_c * 1e-5 upwards to 29 tau_c."""
        t = relaxation_time
        return cls(t, duration_in_tau * t, t, coarse_fraction * t, finest_fraction * t,
                   largest_fraction * t, steps_per_decade)

    def segments(self) -> List[Segment]:
        out = []
        if self.equilibration > 0:
            out.append(Segment(max(1, int(math.ceil(self.equilibration / self.coarse_dt - 1e-9))),
                               self.coarse_dt, False))
        t = 0.0
        dt = self.finest_dt
        n = self.steps_per_decade
        while t < self.duration * (1 - 1e-12):
            if dt * 10 <= self.largest_dt * (1 + 1e-12):
                steps = n
            else:
                dt = min(dt, self.largest_dt)
                steps = int(math.ceil((self.duration - t) / dt - 1e-9))
            steps = min(steps, int(math.ceil((self.duration - t) / dt - 1e-9)))
            out.append(Segment(steps, dt, True))
            t += steps * dt
            dt = min(dt * 10, self.largest_dt)
        return out

    @property
    def constant_collection(self) -> bool:
        return False

    @property
    def dt(self) -> float:
        return self.finest_dt
