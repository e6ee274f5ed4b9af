"""A 3-D simulation: a :class:`~polyfem.rod3d.Rod3D`, its step, a constant schedule and
3-D observables; one realization at a time (the ensemble task of a 3-D scene point).

:class:`Simulation3D` has the contract of :class:`polyfem.simulation.Simulation`:
``run(index, seed)`` returns one realization's flat results ``"<observable>.<key>"
-> array`` (plus ``stats.*``), ``summarize(results)`` the ensemble estimates and the
``work`` record (every numerical choice: integrator, proposal, time steps, drag,
acceptance). It is picklable, and the numbers depend only on the seed (one
``numpy.random.default_rng(seed)`` stream per realization: the initial draw, then
the steps).

Integrators (``integrator``):

* ``"metropolis"``: :class:`polyfem.rod3d.BrownianRod3D`, the Metropolis-adjusted
  implicit step, exact in equilibrium at any dt (docs/model3d.md section 3);
  ``proposal`` "chain" (free and grafted ends) or "newton";
* ``"equilibrium"``: independent exact draws of the discrete chain
  (:func:`polyfem.rod3d.equilibrium.sample_states`), only at the recorded steps; no
  dynamics (the times are nominal). Hinged ends (``hinged-twist-free``): one step of the
  independence-Metropolis chain of the exact hinged equilibrium per record
  (:func:`polyfem.rod3d.equilibrium.hinged_chain`, the free chain weighted by 1/R^2).

``initial = "equilibrium"`` is an exact draw (free, grafted) or, for hinged ends, the
state after :data:`~polyfem.rod3d.equilibrium.HINGED_BURN_IN` independence-Metropolis
steps.

Units: um, s, pN, pN um; drags per length pN s/um^2 (translation), pN s (rotation).
"""
from __future__ import annotations

import math
import time
from functools import reduce
from typing import Dict, Optional, Sequence

import numpy as np

from .errors import ParameterError, check_choice, check_integer, check_real
from .observables3d import Observable3D, tip_msd_estimates
from .rod3d import hinged_manifold
from .rod3d.brownian import PROPOSALS, BrownianRod3D
from .rod3d.chain_coordinates import MAX_TURN
from .rod3d.equilibrium import HINGED_BOUNDARIES, hinged_chain, sample_states
from .rod3d.rod import Rod3D, RodState

__all__ = ["Simulation3D"]


class Simulation3D:
    """Parameters
    ----------
    rod : Rod3D
    kT : float
        pN um.
    time_step : float
        dt while collecting, s.
    collect_steps : int
        Steps of dt per realization while collecting.
    observables : list of Observable3D
    equilibration_steps : int
        Steps of ``equilibration_dt`` before collecting (metropolis only).
    equilibration_dt : float, optional
        s (default ``time_step``).
    integrator : {"metropolis", "equilibrium"}
    proposal : {"auto", "chain", "newton"}
        Of the Metropolis step (:class:`~polyfem.rod3d.BrownianRod3D`).
    translational_drag, rotational_drag : float
        zeta_t (pN s/um^2) and zeta_r (pN s) per length.
    friction : {"isotropic", "anisotropic"}
        Translational friction: zeta_t about every axis, or zeta_t across and
        ``parallel_drag_ratio`` x zeta_t along each node's director (docs/model3d.md
        section 3.1).
    parallel_drag_ratio : float
        zeta_par / zeta_perp of the anisotropic friction.
    loads : array (n, 6), optional
        Dead nodal forces (pN); no moments.
    initial : {"equilibrium", "straight"}
        An exact equilibrium draw, or the straight reference state.
    drag_description : str
        How the drags were chosen (stored with the results).
    chosen_by : str, optional
        Why ``run.integrator = "auto"`` picked ``"equilibrium"`` (into ``describe``).
    """

    def __init__(self, rod: Rod3D, kT: float, time_step: float, collect_steps: int,
                 observables: Sequence[Observable3D], *, equilibration_steps: int = 0,
                 equilibration_dt: Optional[float] = None, integrator: str = "metropolis",
                 proposal: str = "auto", translational_drag: float, rotational_drag: float,
                 friction: str = "isotropic", parallel_drag_ratio: float = 0.5, loads=None,
                 initial: str = "equilibrium", drag_description: str = "",
                 chosen_by: Optional[str] = None,
                 chunk_samples: int = 4096):
        self.rod = rod
        self.kT = check_real("fluid.kT", kT, low=0.0, low_open=True, unit="pN um")
        self.time_step = check_real("run.dt", time_step, low=0.0, low_open=True, unit="s")
        self.collect_steps = check_integer("collect_steps", collect_steps, low=1, high=10 ** 11)
        self.equilibration_steps = check_integer("equilibration_steps", equilibration_steps,
                                                 low=0, high=10 ** 11)
        self.equilibration_dt = (self.time_step if equilibration_dt is None else check_real(
            "run.equilibration_dt", equilibration_dt, low=0.0, low_open=True, unit="s"))
        self.integrator = check_choice("run.integrator", integrator, ["metropolis", "equilibrium"])
        self.proposal = check_choice("run.proposal", proposal, list(PROPOSALS))
        self.initial = check_choice("run.initial", initial, ["equilibrium", "straight"])
        self.translational_drag = float(translational_drag)
        self.rotational_drag = float(rotational_drag)
        self.friction = check_choice("fluid.friction", friction, ["isotropic", "anisotropic"])
        self.parallel_drag_ratio = check_real("fluid.parallel_drag_ratio", parallel_drag_ratio,
                                              low=0.0, low_open=True)
        self.loads = None if loads is None else np.asarray(loads, dtype=float)
        if self.integrator == "equilibrium" and self.loads is not None and np.any(self.loads):
            raise ParameterError("run.integrator: 'equilibrium' draws the unloaded chain; got "
                                 "nonzero loads (use 'metropolis')")
        self.observables = list(observables)
        names = [o.name for o in self.observables]
        if len(set(names)) != len(names):
            raise ParameterError(f"each observable may appear once; got {names}")
        if not all(isinstance(o, Observable3D) for o in self.observables):
            raise ParameterError("observables: a 3-D simulation needs polyfem.observables3d "
                                 "observables")
        self.drag_description = drag_description
        #: why run.integrator = 'auto' picked 'equilibrium' (None: it was named or not picked)
        self.chosen_by = chosen_by
        self.chunk_samples = int(chunk_samples)
        # the proposal actually used (resolved once, for the record)
        probe = self._model(self.time_step, 0)
        self.resolved_proposal = probe.proposal
        self.resolved_anchor = probe.chain_anchor

    # -- pieces ---------------------------------------------------------------------------
    def _model(self, dt: float, rng) -> BrownianRod3D:
        return BrownianRod3D(self.rod, self.kT, dt, translational_drag=self.translational_drag,
                             rotational_drag_per_length=self.rotational_drag, loads=self.loads,
                             seed=rng, proposal=self.proposal, friction=self.friction,
                             parallel_drag_ratio=self.parallel_drag_ratio)

    def _initial_state(self, rng) -> RodState:
        if self.initial == "straight":
            return self.rod.reference_state()
        if self.rod.boundary in HINGED_BOUNDARIES:
            x, q, _ = hinged_chain(self.rod, self.kT, 1, rng)
            return RodState(np.ascontiguousarray(x[0]), np.ascontiguousarray(q[0]))
        x, q = sample_states(self.rod, self.kT, 1, rng)
        return RodState(np.ascontiguousarray(x[0]), np.ascontiguousarray(q[0]))

    def _intervals(self, dt: float):
        intervals = [o.interval(dt) for o in self.observables]
        every = reduce(math.gcd, intervals) if intervals else 1
        return intervals, every

    def _feed(self, states, first: int, every: int, intervals, x, q, dt: float):
        """Give each observable the samples of a batch at its own interval; the batch holds
        the states after steps every*(first + 1), every*(first + 2), ..."""
        k = x.shape[0]
        idx = first + np.arange(1, k + 1)         # recorded sample numbers (1-based)
        times = dt * every * idx
        for o, st, interval in zip(self.observables, states, intervals):
            sel = (idx * every) % interval == 0
            if np.any(sel):
                o.update(st, times[sel], o.columns(x[sel], q[sel]))

    def pilot(self, steps: int = 200, seed=0) -> Dict[str, float]:
        """``steps`` Metropolis steps at the collection dt from the run's initial state
        (an exact equilibrium draw by default), before any realization: the fractions
        ``accepted`` and ``newton_failures`` (no factorisable step matrix or Newton root)."""
        if self.integrator != "metropolis":
            raise ParameterError("pilot: only the Metropolis step has an acceptance")
        rng = np.random.default_rng(seed)
        model = self._model(self.time_step, rng)
        model.run(self._initial_state(rng), int(steps))
        st = model.stats
        return {"steps": st.steps, "accepted": st.accepted / st.steps,
                "newton_failures": st.newton_failures / st.steps}

    # -- one realization ---------------------------------------------------------------------
    def run(self, index: int, seed) -> Dict[str, np.ndarray]:
        """One realization (index, seed or numpy SeedSequence); returns its results."""
        t0 = time.perf_counter()
        rng = np.random.default_rng(seed)
        states = [o.start() for o in self.observables]
        dt = self.time_step
        intervals, every = self._intervals(dt)
        n_rec = self.collect_steps // every
        out: Dict[str, np.ndarray] = {}
        stats = {"steps": 0, "accepted": 0, "chart_rejections": 0, "newton_failures": 0,
                 "equilibration_steps": 0, "equilibration_accepted": 0}
        if self.integrator == "equilibrium":
            s = self._initial_state(rng)  # the same stream layout as the dynamics
            hinged = self.rod.boundary in HINGED_BOUNDARIES
            done = accepted = 0
            while done < n_rec:
                m = min(self.chunk_samples, n_rec - done)
                if hinged:
                    x, q, acc = hinged_chain(self.rod, self.kT, m, rng,
                                             (s.positions, s.quaternions))
                    s = RodState(x[-1], q[-1])
                    accepted += acc
                else:
                    x, q = sample_states(self.rod, self.kT, m, rng)
                self._feed(states, done, every, intervals, x, q, dt)
                done += m
            if hinged:   # the independence-Metropolis proposals (one per record)
                stats["steps"], stats["accepted"] = n_rec, accepted
            else:
                stats["steps"] = stats["accepted"] = self.collect_steps
        else:
            s = self._initial_state(rng)
            if self.equilibration_steps:
                eq = self._model(self.equilibration_dt, rng)
                s, _ = eq.run(s, self.equilibration_steps)
                stats["equilibration_steps"] = eq.stats.steps
                stats["equilibration_accepted"] = eq.stats.accepted
            model = self._model(dt, rng)
            model.run(s, 0)   # factorises the step's matrices at s
            n = self.rod.n_nodes
            bx = np.empty((self.chunk_samples, n, 3))
            bq = np.empty((self.chunk_samples, n, 4))
            filled = fed = 0
            for i in range(1, self.collect_steps + 1):
                s = model.step(s)
                if i % every == 0 and self.observables:
                    bx[filled], bq[filled] = s.positions, s.quaternions
                    filled += 1
                    if filled == self.chunk_samples:
                        self._feed(states, fed, every, intervals, bx, bq, dt)
                        fed += filled
                        filled = 0
            if filled:
                self._feed(states, fed, every, intervals, bx[:filled], bq[:filled], dt)
            st = model.stats
            stats.update(steps=st.steps, accepted=st.accepted,
                         chart_rejections=st.chart_rejections,
                         newton_failures=st.newton_failures,
                         reverse_failures=st.reverse_failures)
        for o, st in zip(self.observables, states):
            for key, value in o.finish(st).items():
                out[f"{o.name}.{key}"] = np.asarray(value)
        for key, value in stats.items():
            out[f"stats.{key}"] = np.int64(value)
        out["stats.simulated_time"] = np.float64(self.collect_steps * dt)
        out["stats.wall_time"] = np.float64(time.perf_counter() - t0)
        return out

    # -- the ensemble ----------------------------------------------------------------------
    def describe(self) -> dict:
        """Every numerical choice of the step (stored with the results, printed by summary)."""
        d = {"integrator": self.integrator, "dimension": 3,
             "dt": f"{self.time_step:.6g} s", "collection_steps": self.collect_steps,
             "initial": self.initial}
        if self.integrator == "metropolis":
            d.update(proposal=self.resolved_proposal, theta=1.0,
                     friction=self._friction_text(),
                     equilibration_dt=f"{self.equilibration_dt:.6g} s",
                     equilibration_steps=self.equilibration_steps,
                     compiled=self.resolved_proposal in ("chain", "hinged-manifold"))
            if self.resolved_proposal == "hinged-manifold":
                d["projection"] = hinged_manifold.describe()
            if self.resolved_proposal == "chain":
                d["chain_anchor"] = {"centroid": "friction-weighted centroid (nodal lengths)",
                                     "node0": "node 0"}[self.resolved_anchor]
            if self.resolved_proposal in ("chain", "hinged-manifold"):
                d["node_turn_limit"] = f"{MAX_TURN / math.pi:g} pi"
        elif self.rod.boundary in HINGED_BOUNDARIES:
            d["sampler"] = ("independence Metropolis on the exact hinged chain (free chain "
                            "weighted by 1/R^2), one proposal per record")
        else:
            d["sampler"] = "independent exact draws of the discrete chain (Haar-weighted)"
        if self.integrator == "equilibrium" and self.chosen_by:
            d["chosen_by"] = ("run.integrator = 'auto': static observables only, and the "
                              f"Metropolis step here: {self.chosen_by}")
        return d

    def _friction_text(self) -> str:
        if self.friction == "isotropic":
            return "isotropic"
        return (f"anisotropic (parallel_drag_ratio {self.parallel_drag_ratio:.6g}: "
                f"zeta_par = {self.parallel_drag_ratio * self.translational_drag:.6g}, "
                f"zeta_perp = {self.translational_drag:.6g} pN s/um^2 about each node's "
                "director)")

    def summarize(self, results: Sequence[Dict[str, np.ndarray]]) -> dict:
        """Ensemble estimates of every observable (with standard errors) and ``work``."""
        summary = {}
        length = self.rod.length
        for o in self.observables:
            prefix = o.name + "."
            per = [{k[len(prefix):]: v for k, v in res.items() if k.startswith(prefix)}
                   for res in results]
            summary[o.name] = o.summarize(per, length)
            if o.name == "tip" and self.integrator == "metropolis" and summary[o.name].get(
                    "samples", 0):
                # the tip's MSDs from the same samples (equilibrium draws have no dynamics)
                summary[o.name]["msd"] = tip_msd_estimates(per)

        def total(key):
            return int(sum(int(r.get(f"stats.{key}", 0)) for r in results))

        steps = total("steps")
        summary["work"] = {
            "realizations": len(results),
            "steps": steps,
            "integrator": self.integrator,
            "integrator_settings": self.describe(),
            "drag": self.drag_description,
            "friction": self.friction,
            "parallel_drag_ratio": (self.parallel_drag_ratio if self.friction == "anisotropic"
                                    else None),
            "acceptance_rate": total("accepted") / max(steps, 1),
            "chart_rejection_rate": total("chart_rejections") / max(steps, 1),
            "newton_failure_rate": total("newton_failures") / max(steps, 1),
            "reverse_failure_rate": total("reverse_failures") / max(steps, 1),
            "equilibration_acceptance_rate": (total("equilibration_accepted")
                                              / max(total("equilibration_steps"), 1)),
            "wall_time_s": float(sum(float(r.get("stats.wall_time", 0.0)) for r in results)),
        }
        return summary
