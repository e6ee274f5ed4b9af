"""A simulation: a built model, a time schedule and observables; one realization at a time.

:class:`Simulation` is what the ensemble layer runs: ``run(index, seed)``
produces one realization's results (a flat dict ``"<observable>.<key>" ->
array``), recording only the DOFs and steps its observables need, in chunks so
memory stays bounded. It is picklable, so the same object runs serially, in
worker processes or on a dask cluster (polyfem.ensemble), with identical
numbers for the same seed.
"""
from __future__ import annotations

import math
import time
from functools import reduce
from typing import Dict, Sequence

import numpy as np

from .dynamics.model import BrownianFilament
from .errors import ParameterError, check_choice
from .observables import EndToEndMSD, Observable

__all__ = ["Simulation"]


class Simulation:
    """Parameters
    ----------
    model : BrownianFilament
    schedule : ConstantSchedule or PaperSchedule
    observables : list of Observable
    initial : "straight" or "equilibrium"
    chunk_steps : int
        Steps per kernel call while collecting (bounds the record buffer).
    """

    def __init__(self, model: BrownianFilament, schedule, observables: Sequence[Observable],
                 initial: str = "equilibrium", chunk_steps: int = 20000):
        self.model = model
        self.schedule = schedule
        self.observables = list(observables)
        self.initial = check_choice("run.initial", initial, ["straight", "equilibrium"])
        self.chunk_steps = int(chunk_steps)
        names = [o.name for o in self.observables]
        if len(set(names)) != len(names):
            raise ParameterError(f"each observable may appear once; got {names}")
        for o in self.observables:
            if isinstance(o, EndToEndMSD) and o.estimator == "multi-tau" \
                    and not schedule.constant_collection:
                raise ParameterError(
                    "observe.end_to_end_msd.estimator 'multi-tau' needs a constant step during "
                    "collection (run.schedule = 'constant'); with the paper's variable schedule "
                    "use estimator = 'single-origin'")
        _check_time_step(model, schedule)
        fil = model.filament
        self._dofs = [np.asarray(o.dofs(fil), dtype=np.int64) for o in self.observables]
        union = sorted(set(np.concatenate(self._dofs).tolist())) if self._dofs else []
        self._union = np.array(union, dtype=np.int64)
        self._columns = [np.searchsorted(self._union, d) for d in self._dofs]

    def run(self, index: int, seed) -> Dict[str, np.ndarray]:
        """One realization (index, numpy SeedSequence); returns its results."""
        t0 = time.perf_counter()
        model = self.model
        r = model.new_realization(seed, initial=self.initial, index=index)
        states = [o.start() for o in self.observables]
        t_collect = 0.0
        for seg in self.schedule.segments():
            if not seg.collect or not self.observables:
                model.advance([r], seg.steps, seg.dt)
                if seg.collect:
                    t_collect += seg.steps * seg.dt
                continue
            intervals = [o.interval(seg.dt) for o in self.observables]
            every = reduce(math.gcd, intervals)
            chunk = max(every, (self.chunk_steps // every) * every)
            done = 0
            while done < seg.steps:
                m = min(chunk, seg.steps - done)
                m_rec = (m // every) * every
                if m_rec:
                    rec = model.advance([r], m_rec, seg.dt, record_every=every,
                                        record_dofs=self._union)[0]
                    times = t_collect + seg.dt * (done + every * np.arange(1, rec.shape[0] + 1))
                    for o, st, cols, k in zip(self.observables, states, self._columns, intervals):
                        step = k // every
                        # samples at multiples of the observable's own interval
                        first = (step - 1 - (done // every) % step) % step
                        sel = slice(first, None, step)
                        o.update(st, times[sel], rec[sel][:, cols])
                if m - m_rec:
                    model.advance([r], m - m_rec, seg.dt)
                done += m
            t_collect += seg.steps * seg.dt
        out: Dict[str, np.ndarray] = {}
        for o, st in zip(self.observables, states):
            for key, value in o.finish(st).items():
                out[f"{o.name}.{key}"] = np.asarray(value)
        s = r.statistics
        out["stats.steps"] = np.int64(s.steps)
        out["stats.newton_iterations"] = np.int64(s.newton_iterations)
        out["stats.rejected_solves"] = np.int64(s.rejected_solves)
        out["stats.metropolis_rejections"] = np.int64(s.rejections)
        out["stats.safeguarded_solves"] = np.int64(s.safeguarded_solves)
        out["stats.simulated_time"] = np.float64(r.time)
        out["stats.wall_time"] = np.float64(time.perf_counter() - t0)
        return out

    def summarize(self, results: Sequence[Dict[str, np.ndarray]]) -> dict:
        """Ensemble estimates of every observable (with standard errors)."""
        summary = {}
        length = self.model.filament.length
        for o in self.observables:
            prefix = o.name + "."
            per = [{k[len(prefix):]: v for k, v in res.items() if k.startswith(prefix)}
                   for res in results]
            summary[o.name] = o.summarize(per, length)
        steps = sum(int(r.get("stats.steps", 0)) for r in results)
        newton = sum(int(r.get("stats.newton_iterations", 0)) for r in results)
        summary["work"] = {
            "realizations": len(results),
            "steps": steps,
            "newton_per_step": newton / max(steps, 1),
            "rejected_solves": sum(int(r.get("stats.rejected_solves", 0)) for r in results),
            "integrator": type(self.model.integrator).__name__,
            "integrator_settings": {**self.model.integrator.describe(),
                                    **({"proposal_used": self.model.proposal_used}
                                       if self.model.proposal_used else {}),
                                    **({"chain_anchor": self.model.chain_anchor}
                                       if self.model.chain_anchor else {})},
            "drag": self.model.drag.describe(),
            "acceptance_rate": 1.0 - sum(int(r.get("stats.metropolis_rejections", 0))
                                         for r in results) / max(steps, 1),
            "wall_time_s": float(sum(float(r.get("stats.wall_time", 0.0)) for r in results)),
        }
        return summary


def _check_time_step(model, schedule) -> None:
    """The default drag of ``model`` thermalizes rotations over ``time_step``: the
    schedule must step with it (the time step is given once, and checked)."""
    built_for = getattr(model, "time_step", None)
    if getattr(model.drag, "rotational", None) != "thermalized" or built_for is None:
        return
    largest = max(seg.dt for seg in schedule.segments())
    if not math.isclose(built_for, largest, rel_tol=1e-9):
        raise ParameterError(
            f"time_step: the model's default drag was built for a largest step of "
            f"{built_for:.6g} s; the schedule's largest step is {largest:.6g} s (give "
            "BrownianFilament the same time_step)")
