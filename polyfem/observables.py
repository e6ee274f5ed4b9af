"""Observables: what a realization measures, and how an ensemble of them is summarised.

An observable names the DOFs it needs and how often (``every``: a sampling
interval in s, or 0 for every step), is fed the recorded samples of one
realization as they are produced, returns that realization's result (plain
arrays, stored as they come), and summarises a list of such results into
estimates with standard errors (:mod:`polyfem.statistics`). A run records
only the DOFs and the steps its observables ask for.

Units: lengths um, times s.

* :class:`TipPosition`: tip (x, y) samples; <y^2>, lp = L^3/(3 <y^2>), P(x), P(y).
* :class:`EndToEnd`: end-to-end distance R(t) = |r_N - r_0|; mean, variance and
  mean square of R.
* :class:`EndToEndMSD`: <[R(t + tau) - R(t)]^2>, either with time-origin
  averaging on log-spaced lags (multi-tau, needs a constant step) or with the
  seed paper's one time origin per realization (after equilibration).
* :class:`Shape`: full configurations.
"""
from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import ClassVar, Dict, Sequence

import numpy as np

from .errors import check_choice, check_integer, check_real
from .statistics import (
    Estimate,
    histogram_density,
    mean,
    mean_square,
    persistence_length_from_tip,
    variance,
)

__all__ = ["Observable", "TipPosition", "EndToEnd", "EndToEndMSD", "Shape", "OBSERVABLES"]


class Observable(ABC):
    """Contract:

    1. ``dofs(filament)`` -> the global DOF indices to record.
    2. ``interval(dt)`` -> record every k-th step at step length dt (k >= 1).
    3. ``start()`` -> fresh per-realization state; ``update(state, times, values)``
       with times (k,) s and values (k, len(dofs)); ``finish(state)`` -> dict of
       arrays/floats (the stored per-realization result).
    4. ``summarize(results, length)`` -> nested dict of estimates (value, se).
    """

    name: ClassVar[str] = ""

    def __init__(self, every: float = 0.0):
        self.every = check_real(f"observe.{self.name}.every", every, low=0.0, unit="s")

    @abstractmethod
    def dofs(self, filament) -> np.ndarray: ...

    def interval(self, dt: float) -> int:
        if self.every <= 0:
            return 1
        return max(1, int(round(self.every / dt)))

    def start(self) -> dict:
        return {"chunks": [], "times": []}

    def update(self, state, times, values):
        state["chunks"].append(np.array(values, dtype=np.float64))
        state["times"].append(np.array(times, dtype=np.float64))

    @staticmethod
    def _stack(state):
        if not state["chunks"]:
            return np.zeros(0), np.zeros((0, 0))
        return np.concatenate(state["times"]), np.concatenate(state["chunks"])

    @abstractmethod
    def finish(self, state) -> Dict[str, np.ndarray]: ...

    @abstractmethod
    def summarize(self, results: Sequence[dict], length: float) -> dict: ...

    def describe(self) -> dict:
        return {"name": self.name, "every": self.every}


def _est(e: Estimate) -> dict:
    return {"value": float(e.value), "se": float(e.standard_error)}


class TipPosition(Observable):
    """Tip (last node) position samples, um."""

    name = "tip"

    def dofs(self, filament):
        n = 3 * filament.elements
        return np.array([n, n + 1])

    def finish(self, state):
        t, v = self._stack(state)
        return {"t": t, "x": v[:, 0] if v.size else v, "y": v[:, 1] if v.size else v}

    def summarize(self, results, length):
        xs = [np.asarray(r["x"]) for r in results if np.size(r["x"]) > 1]
        ys = [np.asarray(r["y"]) for r in results if np.size(r["y"]) > 1]
        if not ys:
            return {"samples": 0}
        y2 = mean_square(ys)
        lp = persistence_length_from_tip(ys, length)
        mx, my, vy, vx = mean(xs), mean(ys), variance(ys), variance(xs)
        allx, ally = np.concatenate(xs), np.concatenate(ys)
        hx = histogram_density(allx, bins=40)
        hy = histogram_density(ally, bins=40)
        return {
            "samples": int(ally.size),
            "x_mean": float(mx.value), "x_mean_se": float(mx.standard_error),
            "x_var": float(vx.value), "x_var_se": float(vx.standard_error),
            "y_mean": float(my.value), "y_mean_se": float(my.standard_error),
            "y_var": float(vy.value), "y_var_se": float(vy.standard_error),
            "y_mean_square": float(y2.value), "y_mean_square_se": float(y2.standard_error),
            "shortening_mean": float(length - mx.value), "shortening_mean_se": float(mx.standard_error),
            "persistence_length": _est(lp),
            "histogram_x": {"centers": hx.centers, "density": hx.density, "error": hx.error},
            "histogram_y": {"centers": hy.centers, "density": hy.density, "error": hy.error},
        }


class EndToEnd(Observable):
    """End-to-end distance R = |r_N - r_0| samples, um."""

    name = "end_to_end"

    def dofs(self, filament):
        n = 3 * filament.elements
        return np.array([0, 1, n, n + 1])

    @staticmethod
    def distance(values):
        v = np.asarray(values)
        return np.hypot(v[:, 2] - v[:, 0], v[:, 3] - v[:, 1])

    def finish(self, state):
        t, v = self._stack(state)
        return {"t": t, "R": self.distance(v) if v.size else np.zeros(0)}

    def summarize(self, results, length):
        rs = [np.asarray(r["R"]) for r in results if np.size(r["R"]) > 1]
        if not rs:
            return {"samples": 0}
        m, v, ms = mean(rs), variance(rs), mean_square(rs)
        return {"samples": int(sum(r.size for r in rs)),
                "mean": float(m.value), "mean_se": float(m.standard_error),
                "var": float(v.value), "var_se": float(v.standard_error),
                "mean_square": float(ms.value), "mean_square_se": float(ms.standard_error)}


class EndToEndMSD(Observable):
    """MSD of the end-to-end distance, um^2, against the lag (s).

    estimator "multi-tau": time-origin averaging on log-spaced lags
    (:class:`polyfem.correlator.MultiTauMSD`, points_per_level p, coarsening m;
    requires a constant step during collection). estimator "single-origin": the
    seed paper's <[R(t) - R(0)]^2>, t measured from the start of collection.
    """

    name = "end_to_end_msd"

    def __init__(self, every: float = 0.0, estimator: str = "multi-tau", points_per_level: int = 16,
                 coarsening: int = 2, max_lag: float = 0.0):
        super().__init__(every)
        self.estimator = check_choice("observe.end_to_end_msd.estimator", estimator,
                                      ["multi-tau", "single-origin"])
        self.points_per_level = check_integer("observe.end_to_end_msd.points_per_level",
                                              points_per_level, low=2, high=4096)
        self.coarsening = check_integer("observe.end_to_end_msd.coarsening", coarsening,
                                        low=2, high=64)
        self.max_lag = check_real("observe.end_to_end_msd.max_lag", max_lag, low=0.0, unit="s")

    def dofs(self, filament):
        n = 3 * filament.elements
        return np.array([0, 1, n, n + 1])

    def start(self):
        return {"corr": None, "dt": None, "r0": None, "t": [], "d2": []}

    def distance(self, values):
        """R of the recorded columns (x0, y0, xN, yN), um."""
        return EndToEnd.distance(values)

    def update(self, state, times, values):
        r = self.distance(values)
        if self.estimator == "single-origin":
            if state["r0"] is None:
                state["r0"] = float(r[0])
                state["t0"] = float(times[0])
            state["t"].append(np.asarray(times) - state["t0"])
            state["d2"].append((r - state["r0"]) ** 2)
            return
        from .correlator import MultiTauMSD

        if state["corr"] is None:
            dt = float(times[1] - times[0]) if len(times) > 1 else None
            if dt is None:
                state["pending"] = (np.asarray(times), r)
                return
            levels = 40
            state["corr"] = MultiTauMSD(levels, self.points_per_level, self.coarsening, dt=dt)
            state["dt"] = dt
            if "pending" in state:
                pt, pr = state.pop("pending")
                state["corr"].add(pr)
        state["corr"].add(r)

    def finish(self, state):
        if self.estimator == "single-origin":
            if not state["t"]:
                return {"t": np.zeros(0), "msd": np.zeros(0)}
            return {"t": np.concatenate(state["t"]), "msd": np.concatenate(state["d2"])}
        c = state["corr"]
        if c is None:
            return {"t": np.zeros(0), "msd": np.zeros(0), "counts": np.zeros(0)}
        keep = c.counts > 0
        lags, msd, counts = c.lags[keep], c.msd[keep], c.counts[keep]
        if self.max_lag > 0:
            sel = lags <= self.max_lag * (1 + 1e-9)
            lags, msd, counts = lags[sel], msd[sel], counts[sel]
        return {"t": lags, "msd": msd, "counts": counts.astype(np.float64)}

    def summarize(self, results, length):
        curves = [r for r in results if np.size(r["t"]) > 0]
        if not curves:
            return {"t": [], "value": [], "se": []}
        # common lags: those present in every realization (same dt/schedule -> identical)
        t = curves[0]["t"]
        for r in curves[1:]:
            if r["t"].size != t.size or not np.allclose(r["t"], t, rtol=1e-9):
                n = min(r["t"].size, t.size)
                t = t[:n]
        n = t.size
        m = np.array([r["msd"][:n] for r in curves])
        value = m.mean(axis=0)
        se = (m.std(axis=0, ddof=1) / math.sqrt(len(curves))) if len(curves) > 1 else np.full(n, np.nan)
        return {"t": t, "value": value, "se": se, "realizations": len(curves),
                "estimator": self.estimator}

    def describe(self):
        d = super().describe()
        d.update(estimator=self.estimator, points_per_level=self.points_per_level,
                 coarsening=self.coarsening, max_lag=self.max_lag)
        return d


class Shape(Observable):
    """Full configurations (x, y, psi of every node) at the sampling interval."""

    name = "shape"

    def dofs(self, filament):
        return np.arange(filament.n_dofs)

    def finish(self, state):
        t, v = self._stack(state)
        return {"t": t, "q": v}

    def summarize(self, results, length):
        return {"snapshots": int(sum(np.shape(r["q"])[0] for r in results))}


OBSERVABLES = {cls.name: cls for cls in (TipPosition, EndToEnd, EndToEndMSD, Shape)}
