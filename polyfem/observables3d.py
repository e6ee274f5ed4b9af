"""Observables of a 3-D filament (polyfem.rod3d), recorded like the 2-D ones.

Each observable turns a batch of states (positions (k, n, 3) um, unit
quaternions (k, n, 4)) into the columns it records (:meth:`Observable3D.columns`);
the per-realization bookkeeping (``start``/``update``/``finish``) and the
ensemble estimates with standard errors are those of :mod:`polyfem.observables`
and :mod:`polyfem.statistics`. The stored keys of the 2-D observables keep
their names (``tip.y``, ``end_to_end.R``, ...), so the stopping rule and the
results layout are the same.

* :class:`TipPosition3D` (``tip``): tip (x, y, z) and the twist angle phi of the
  tip, the E1 component of log(R_0^T R_N) (rad; the rotation of the tip section
  about the first node's tangent, = the lab x component for a grafted rod on x).
* :class:`EndToEnd3D` (``end_to_end``): the vector R = r_N - r_0 and |R|.
* :class:`EndToEndMSD3D` (``end_to_end_msd``): MSD of |R| (as in 2-D).
* :class:`Shape3D` (``shape``): positions and quaternions of every node.
* :func:`tip_msd_estimates`: the time-origin-averaged MSDs of the tip y, z and twist
  from the recorded tip samples (added to the tip summary of a dynamics run).

Units: um, rad, s.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from .observables import EndToEndMSD, Observable
from .rod3d.rotations import log_quaternion, quaternion_conjugate, quaternion_multiply
from .statistics import histogram_density, mean, mean_square, variance

__all__ = ["Observable3D", "TipPosition3D", "EndToEnd3D", "EndToEndMSD3D", "Shape3D",
           "OBSERVABLES_3D", "tip_twist", "tip_msd_estimates"]


def tip_twist(quaternions) -> np.ndarray:
    """Twist angle of the tip relative to node 0, rad: log(R_0^T R_N) . E1 (k,)."""
    q = np.asarray(quaternions, dtype=float)
    rel = quaternion_multiply(quaternion_conjugate(q[:, 0]), q[:, -1])
    return log_quaternion(rel)[:, 0]


def _est(e) -> dict:
    return {"value": float(e.value), "se": float(e.standard_error)}


class Observable3D(Observable):
    """An observable of a 3-D rod: :meth:`columns` of a batch of states."""

    def dofs(self, filament) -> np.ndarray:
        return np.zeros(0, dtype=np.int64)

    def columns(self, positions, quaternions) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError


class TipPosition3D(Observable3D):
    """Tip (x, y, z) samples (um) and the tip twist phi (rad)."""

    name = "tip"

    def columns(self, positions, quaternions):
        return np.column_stack([positions[:, -1, :], tip_twist(quaternions)])

    def finish(self, state):
        t, v = self._stack(state)
        if not v.size:
            e = np.zeros(0)
            return {"t": t, "x": e, "y": e, "z": e, "twist": e}
        return {"t": t, "x": v[:, 0], "y": v[:, 1], "z": v[:, 2], "twist": v[:, 3]}

    def summarize(self, results: Sequence[dict], length: float) -> dict:
        keep = [r for r in results if np.size(r["y"]) > 1]
        if not keep:
            return {"samples": 0}
        xs, ys, zs, ph = ([np.asarray(r[k]) for r in keep] for k in ("x", "y", "z", "twist"))
        yz = [y * z for y, z in zip(ys, zs)]
        out = {"samples": int(sum(y.size for y in ys))}
        for name, est in (("x_mean", mean(xs)), ("x_var", variance(xs)), ("y_mean", mean(ys)),
                          ("z_mean", mean(zs)), ("y_mean_square", mean_square(ys)),
                          ("z_mean_square", mean_square(zs)), ("yz_mean", mean(yz)),
                          ("twist_mean", mean(ph)), ("twist_mean_square", mean_square(ph))):
            out[name] = float(est.value)
            out[name + "_se"] = float(est.standard_error)
        for name, data in (("y", ys), ("z", zs)):
            h = histogram_density(np.concatenate(data), bins=40)
            out[f"histogram_{name}"] = {"centers": h.centers, "density": h.density,
                                        "error": h.error}
        return out


class EndToEnd3D(Observable3D):
    """End-to-end vector R = r_N - r_0 (um) and its length."""

    name = "end_to_end"

    def columns(self, positions, quaternions):
        d = positions[:, -1, :] - positions[:, 0, :]
        return np.column_stack([d, np.linalg.norm(d, axis=1)])

    def finish(self, state):
        t, v = self._stack(state)
        if not v.size:
            e = np.zeros(0)
            return {"t": t, "R": e, "Rx": e, "Ry": e, "Rz": e}
        return {"t": t, "R": v[:, 3], "Rx": v[:, 0], "Ry": v[:, 1], "Rz": v[:, 2]}

    def summarize(self, results, length):
        rs = [np.asarray(r["R"]) for r in results if np.size(r["R"]) > 1]
        if not rs:
            return {"samples": 0}
        m, v, ms = mean(rs), variance(rs), mean_square(rs)
        out = {"samples": int(sum(r.size for r in rs)),
               "mean": float(m.value), "mean_se": float(m.standard_error),
               "var": float(v.value), "var_se": float(v.standard_error),
               "mean_square": float(ms.value), "mean_square_se": float(ms.standard_error)}
        for c in ("Rx", "Ry", "Rz"):
            e = mean([np.asarray(r[c]) for r in results if np.size(r[c]) > 1])
            out[f"{c}_mean"], out[f"{c}_mean_se"] = float(e.value), float(e.standard_error)
        return out


class EndToEndMSD3D(Observable3D, EndToEndMSD):
    """MSD of the end-to-end distance |R| (um^2) against the lag (s), as in 2-D."""

    name = "end_to_end_msd"

    def columns(self, positions, quaternions):
        return np.linalg.norm(positions[:, -1, :] - positions[:, 0, :], axis=1)[:, None]

    def distance(self, values):
        return np.asarray(values)[:, 0]


class Shape3D(Observable3D):
    """Full configurations: per sample the positions (n, 3) and quaternions (n, 4)."""

    name = "shape"

    def columns(self, positions, quaternions):
        k = positions.shape[0]
        return np.concatenate([positions.reshape(k, -1), quaternions.reshape(k, -1)], axis=1)

    def finish(self, state):
        t, v = self._stack(state)
        return {"t": t, "q": v}

    def summarize(self, results, length):
        return {"snapshots": int(sum(np.shape(r["q"])[0] for r in results))}


def tip_msd_estimates(results: Sequence[dict], per_decade: int = 4,
                      max_fraction: float = 0.25) -> dict:
    """MSDs <[a(t + tau) - a(t)]^2> of the tip y, z (um^2) and twist (rad^2), averaged over
    the time origins of each realization, at log-spaced lags (``per_decade`` per decade,
    from one sample interval to ``max_fraction`` of the shortest series); value and SE
    over the realizations (independent; SE NaN for one).

    ``results`` are :class:`TipPosition3D` results (``t``, ``y``, ``z``, ``twist``) of a
    run with a constant step (the lags are multiples of the sampling interval, s).
    """
    keep = [r for r in results if np.size(r["y"]) >= 8]
    if not keep:
        return {"t": np.zeros(0), "realizations": 0}
    n = min(np.size(r["y"]) for r in keep)
    t = np.asarray(keep[0]["t"], dtype=float)
    interval = float(t[1] - t[0])
    top = max(1, int(max_fraction * n))
    lags = np.unique(np.round(np.logspace(0, np.log10(top), max(
        2, int(per_decade * np.log10(top)) + 1))).astype(int))
    out = {"t": lags * interval, "realizations": len(keep)}
    for key in ("y", "z", "twist"):
        per = np.array([[np.mean((v[k:] - v[:-k]) ** 2) for k in lags]
                        for v in (np.asarray(r[key], dtype=float)[:n] for r in keep)])
        out[key] = per.mean(axis=0)
        out[key + "_se"] = (per.std(axis=0, ddof=1) / np.sqrt(len(keep)) if len(keep) > 1
                            else np.full(lags.size, np.nan))
    return out


OBSERVABLES_3D = {cls.name: cls for cls in (TipPosition3D, EndToEnd3D, EndToEndMSD3D, Shape3D)}
