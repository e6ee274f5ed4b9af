"""Brownian dynamics of one filament: the built model that steps realizations.

Describe, build, run: :class:`BrownianFilament` is built once from a
:class:`~polyfem.beam.Filament`, a :class:`~polyfem.dynamics.drag.Drag`, the
thermal energy kT (pN um) and a :class:`~polyfem.dynamics.integrator.ThetaMethod`;
it holds the drag band, its noise factor and layout (:mod:`polyfem.dynamics.noise`)
and the kernel configuration, and advances any number of :class:`Realization`
objects in one compiled call.

Every realization owns a numpy ``Generator`` (from a ``SeedSequence``) for its
thermal noise and a 64-bit state for bridge refinements, so its numbers do
not depend on how realizations are batched or distributed.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np

from ..beam import Filament
from ..errors import ConvergenceError, ParameterError, check_choice, check_integer, check_real
from ..kernels import hinged_batched, hinged_manifold, metropolis, metropolis_batched, stepper
from ..seeding import child_seed
from .drag import (
    KICK_ANGLE_ADVICE,
    THERMALIZE_ABOVE_SHEAR_ANGLE,
    Drag,
    default_drag,
    element_thermal_angle,
    thermal_kick,
    thermal_shear_angle,
)
from .independence import independence_walk
from .integrator import EquilibriumSampler, MetropolisAdjusted, ThetaMethod
from .noise import equilibrium_correction_channels, noise_layout

__all__ = ["Realization", "BrownianFilament", "StepStatistics"]

log = logging.getLogger(__name__)

#: advance() warns above this ratio of the per-step axial force noise to k_sGA
#: (:meth:`BrownianFilament.axial_force_noise_ratio`); the ratios at which the
#: sampler was found unbiased and biased are in docs/model.md section 5.
SHEAR_SOFT_WARNING = 3.0

#: the Fixman force models frozen, small shear strains: refused above this rms thermal
#: shear angle per element (rad; the same bound as the 'auto' rotational drag's)
FIXMAN_SHEAR_LIMIT = THERMALIZE_ABOVE_SHEAR_ANGLE


@dataclass
class StepStatistics:
    """Work counters of a realization (cumulative)."""

    steps: int = 0
    newton_iterations: int = 0
    rejected_solves: int = 0
    splits: int = 0
    max_split_depth: int = 0
    safeguarded_solves: int = 0
    #: Metropolis-adjusted step only: rejected proposals (all causes), of which
    #: indefinite Jacobians, unpolishable roots and failed reversibility checks
    rejections: int = 0
    indefinite_jacobians: int = 0
    residual_failures: int = 0
    reversibility_failures: int = 0

    @classmethod
    def from_counters(cls, c):
        """From a realization's counter array (the theta stepper's or the Metropolis
        kernel's, told apart by their lengths)."""
        if len(c) == metropolis.N_COUNTERS:
            m = metropolis
            return cls(steps=int(c[m.C_STEPS]), newton_iterations=int(c[m.C_NEWTON]),
                       rejected_solves=int(c[m.C_NEWTON_FAIL]),
                       safeguarded_solves=int(c[m.C_SAFE]), rejections=int(c[m.C_REJECT]),
                       indefinite_jacobians=int(c[m.C_INDEF]),
                       residual_failures=int(c[m.C_RESID]),
                       reversibility_failures=int(c[m.C_REVERSE]))
        s = stepper
        return cls(steps=int(c[s.C_STEPS]), newton_iterations=int(c[s.C_NEWTON]),
                   rejected_solves=int(c[s.C_REJECTED]), splits=int(c[s.C_SPLITS]),
                   max_split_depth=int(c[s.C_MAX_DEPTH]), safeguarded_solves=int(c[s.C_SAFE]))

    @property
    def newton_per_step(self) -> float:
        return self.newton_iterations / max(self.steps, 1)

    @property
    def acceptance_rate(self) -> float:
        """Accepted fraction of the Metropolis-adjusted proposals (1 for the theta method)."""
        return 1.0 - self.rejections / max(self.steps, 1)


@dataclass
class Realization:
    """State of one realization: DOFs q (um, um, rad), time (s) and RNG streams."""

    q: np.ndarray
    fq: np.ndarray
    time: float
    generator: np.random.Generator
    bridge_state: np.uint64
    counters: np.ndarray = field(default_factory=lambda: np.zeros(stepper.N_COUNTERS, np.int64))
    index: int = 0

    @property
    def statistics(self) -> StepStatistics:
        return StepStatistics.from_counters(self.counters)


class BrownianFilament:
    """A filament in a viscous fluid at temperature kT, ready to be stepped.

    Parameters
    ----------
    filament : Filament
    drag : Drag, optional
        Drag per unit length (pN s/um^2), rotational drag, lumped/consistent.
        Default: :func:`~polyfem.dynamics.drag.default_drag` for ``kT`` and
        ``time_step``.
    kT : float
        Thermal energy, pN um (> 0; 0 switches the noise off for relaxation tests).
    integrator : MetropolisAdjusted or ThetaMethod, optional
        Default :class:`ThetaMethod`; :class:`MetropolisAdjusted` samples the exact
        equilibrium at any dt (docs/model.md section 10).
    loads : array (3(N+1),), optional
        Dead loads (pN, pN um) held constant.
    time_step : float, optional
        Largest time step of the run (s), for the default drag only (needed
        where it thermalizes the rotations); a Simulation checks it against
        its schedule.
    """

    def __init__(self, filament: Filament, drag: Optional[Drag] = None,
                 kT: Optional[float] = None, integrator: Optional[ThetaMethod] = None,
                 loads=None, threads: bool = False, *, time_step: Optional[float] = None):
        if kT is None:
            raise ParameterError("kT must be given: the thermal energy in pN um (e.g. 4.045e-3)")
        #: the largest step (s) the default drag was built for (None: drag given)
        self.time_step = None if drag is not None else time_step
        if drag is None:
            drag = default_drag(filament, kT, time_step)
        self.filament = filament
        self.drag = drag
        #: advance batches of realizations on numba threads (same numbers as serial)
        self.threads = bool(threads)
        self.kT = check_real("fluid.kT", kT, low=0.0, unit="pN um")
        self.integrator = integrator or ThetaMethod()
        self.metropolis = isinstance(self.integrator, MetropolisAdjusted)
        self.sampler = isinstance(self.integrator, EquilibriumSampler)
        if self.sampler:
            from ..kernels import MODE_FAST
            if (filament.boundary.kind not in ("free", "grafted", "hinged")
                    or filament.measure_code != MODE_FAST):
                raise ParameterError(
                    "run.integrator = 'equilibrium' draws independent Gaussian strains, exact "
                    "only for 'free', 'grafted' or 'hinged' ends, Reissner strains and a linear "
                    "law; got "
                    f"boundary {filament.boundary.kind!r}, strains {filament.strain_measure!r} "
                    "(use run.integrator = 'metropolis' for an exact equilibrium otherwise)")
        fixed = np.flatnonzero(~filament.free_mask)
        #: the chain-coordinate proposal needs every fixed DOF on node 0 (free, grafted)
        chain = self.metropolis and getattr(self.integrator, "proposal", "auto") != "cartesian"
        self.strain_proposal = bool(chain and np.all(fixed < 3))
        #: hinged ends (y_0, y_N held): the chain proposal projected back onto the hinged
        #: states by turning the rotations (polyfem.kernels.hinged_manifold, docs/model.md 10.5)
        self.hinged_manifold = bool(chain and hinged_manifold.held_dofs_hinged(filament.free_mask))
        #: the proposal the Metropolis step runs: 'chain', 'hinged-manifold' or 'newton'
        self.proposal_used = (None if not self.metropolis else "chain" if self.strain_proposal
                              else "hinged-manifold" if self.hinged_manifold else "newton")
        #: the hinged step places the chain's abscissa by its friction-weighted centroid
        self.hinged_anchor = None
        if self.hinged_manifold:
            self.hinged_anchor = np.zeros(filament.element_lengths.size + 1)
            metropolis.anchor_weights(filament.element_lengths, self.hinged_anchor)
        #: where the chain proposal places the rebuilt chain (docs/model.md 10.1): the
        #: friction-weighted centroid for free ends, node 0 where node 0 is held
        self.chain_anchor = ("node 0 in y, the friction-weighted centroid (nodal lengths) in x; "
                             "projected onto y_N = y_0 along the section rotations"
                             if self.hinged_manifold else None if not self.strain_proposal else
                             "friction-weighted centroid (nodal lengths)" if fixed.size == 0
                             else "node 0")
        n = filament.n_dofs
        self.loads = np.zeros(n) if loads is None else np.ascontiguousarray(loads, float)
        if self.loads.shape != (n,):
            raise ParameterError(f"loads must have shape ({n},); got {self.loads.shape}")
        if self.sampler and np.any(self.loads):
            raise ParameterError("loads: run.integrator = 'equilibrium' draws the unloaded chain's "
                                 "independent strains; remove the loads or use 'metropolis' "
                                 "(exact at any dt)")
        # with anisotropic friction the kernel rebuilds the translational drag every
        # step; the constant bands then hold the rest (rotations, element parts)
        const = not drag.anisotropic
        self.drag_band = np.ascontiguousarray(drag.band(filament, translations=const))
        self.noise_band = np.ascontiguousarray(drag.noise_factor(filament, translations=const))
        self.anisotropy = np.ascontiguousarray(drag.element_anisotropy(filament))
        self.element_factors = np.ascontiguousarray(drag.element_factors(filament))
        self.free = np.ascontiguousarray(filament.free_mask)
        self.mean_element_length = float(filament.element_lengths.mean())
        self.fdt_channels = equilibrium_correction_channels(self.integrator)
        # the Metropolis proposal always carries the full stress noise (its own code)
        self.use_fdt = bool(self.fdt_channels.any() and self.integrator.theta > 0.5
                            and not self.metropolis)
        #: the theta step's Fixman force of the frozen axial and shear strains (on request)
        self.fixman = bool(getattr(self.integrator, "fixman_correction", False)
                           and not (self.metropolis or self.sampler))
        self.fixman_cinv = self._fixman_inverse_drag() if self.fixman else None
        self._warned = set()
        #: which normals of a step's noise row mean what, and their draw
        self.noise_layout = noise_layout(filament, self.element_factors, fdt=self.use_fdt,
                                         metropolis=self.metropolis)

    def _fixman_inverse_drag(self) -> np.ndarray:
        """1/C_ii per DOF (0 on fixed DOFs) for the Fixman force, which needs a diagonal
        drag in which the step freezes the axial and shear strains."""
        drag = self.drag
        why = None
        if drag.kind != "lumped" or drag.anisotropic:
            why = "a lumped, isotropic drag (fluid.drag_matrix = 'lumped', isotropic friction)"
        elif self.element_factors.shape[2] > 0:
            why = "no shear-rate damping (fluid.shear_damping_time = 0)"
        elif drag.rotational in ("none", "thermalized") or not \
                drag.rotational_coefficient(self.filament.section) > 0:
            why = ("a physical rotational drag ('rayleigh' or a number > 0): the step must "
                   "freeze the shear strains")
        if why is None and np.any(self.drag_band[1:] != 0.0):
            why = "a diagonal drag matrix"
        shear = thermal_shear_angle(self.filament, self.kT)
        if why is None and shear > FIXMAN_SHEAR_LIMIT:
            raise ParameterError(
                f"run.fixman_correction assumes frozen, small shear strains; the rms thermal "
                f"shear angle per element is {shear:.3g} rad > {FIXMAN_SHEAR_LIMIT} (shear-soft "
                "filament): use run.integrator = 'metropolis', exact at any dt")
        if why is not None:
            raise ParameterError(f"run.fixman_correction needs {why}; got drag {drag.describe()}")
        cinv = np.zeros(self.filament.n_dofs)
        cinv[self.free] = 1.0 / self.drag_band[0, self.free]
        return cinv

    @property
    def kernel_config(self):
        """The theta stepper's constants (:class:`polyfem.kernels.stepper.StepperConfig`;
        None for the other integrators), following the model's current attributes (a
        replaced integrator or array takes effect at the next :meth:`advance`)."""
        if self.metropolis or self.sampler:
            return None
        integ = self.integrator
        fil = self.filament
        arrays = (self.loads, self.drag_band, self.noise_band, self.element_factors,
                  self.anisotropy, self.free, fil.element_lengths, fil.params, self.fdt_channels)
        # the cached config holds the arrays, so their ids cannot be reused meanwhile
        key = (integ, self.kT, fil.measure_code, self.use_fdt, self.mean_element_length,
               tuple(map(id, arrays)))
        cached = self.__dict__.get("_kernel_config")
        if cached is not None and cached[0] == key:
            return cached[1]
        config = stepper.stepper_config(
            theta=integ.theta, kT=self.kT, loads=self.loads, drag_band=self.drag_band,
            noise_band=self.noise_band, element_factors=self.element_factors,
            anisotropy=self.anisotropy, free=self.free, element_lengths=fil.element_lengths,
            params=fil.params, measure=fil.measure_code, fdt=self.use_fdt,
            fdt_channels=self.fdt_channels,
            position_tolerance=integ.position_tolerance * self.mean_element_length,
            rotation_tolerance=integ.rotation_tolerance, position_limit=self.mean_element_length,
            max_newton=integ.max_newton, max_safeguarded=integ.max_safeguarded,
            max_splits=integ.max_splits, fixman=self.fixman, fixman_cinv=self.fixman_cinv)
        self._kernel_config = (key, config)
        return config

    def __getstate__(self):
        state = self.__dict__.copy()
        state.pop("_kernel_config", None)  # keyed by ids, which a copy does not share
        return state

    @property
    def noise_width(self) -> int:
        """Standard normals per step and realization (:attr:`noise_layout`)."""
        return self.noise_layout.width

    def element_thermal_angle(self) -> float:
        """The largest rms thermal rotation of an element, rad: its bending angle
        sqrt(kT l0/EI) or its shear angle sqrt(kT/(k_sGA l0))
        (:func:`polyfem.dynamics.drag.element_thermal_angle`)."""
        f = self.filament
        return element_thermal_angle(self.kT, f.element_lengths, f.params[:, 2], f.params[:, 1])

    def thermal_kick(self, dt: float) -> float:
        """rms thermal displacement of a node in one step (:func:`thermal_kick`), in units
        of the shortest element length."""
        return thermal_kick(self.kT, dt, self.drag.coefficient,
                            float(self.filament.element_lengths.min()))

    def axial_force_noise_ratio(self, dt: float) -> float:
        """sd of the per-step axial force, sqrt(2 kT zeta l0/dt) (pN), over k_s G A.

        A measure of how shear-soft a filament is at this step, used to warn of
        the extremely shear-soft regime where the sampled shear variance is biased
        (the measured ratios and biases: docs/model.md section 5).
        """
        l0 = float(self.filament.element_lengths.min())
        force = math.sqrt(2.0 * self.kT * self.drag.coefficient * l0 / dt)
        return force / self.filament.shear_stiffness

    def stiffest_rate(self) -> float:
        """Upper estimate of the fastest linear relaxation rate lambda_max (1/s) of the
        free DOFs about the straight state: max_i 2 K_ii / C_ii (Gershgorin-type bound of
        the generalised eigenproblem K v = lambda C v for a diagonally dominant C)."""
        if getattr(self, "_lambda_max", None) is None:
            fil = self.filament
            _, _, kb = fil.force_and_tangent_band(fil.reference_state())
            kd = kb[0]
            cd = self.drag_band[0].copy()
            if self.drag.anisotropic:
                cd = cd + np.repeat(self.drag.coefficient * fil.element_lengths.mean(), cd.size)
            free = self.free
            self._lambda_max = float(np.max(2.0 * kd[free] / np.maximum(cd[free], 1e-300)))
        return self._lambda_max

    def check_stability(self, dt: float) -> None:
        """Raise ParameterError if :meth:`stability_problem` finds one (scenes call this
        before any work; :meth:`advance` only warns)."""
        problem = self.stability_problem(dt)
        if problem:
            raise ParameterError(problem)

    def stability_problem(self, dt: float):
        """A one-line message if the theta scheme cannot be stable at this dt, else None:
        with
        theta < 1 the stiffest mode's amplification per step is
        r = (1 - (1 - theta) lambda h)/(1 + theta lambda h) (THEORY.md section 6), which
        tends to -(1 - theta)/theta: at theta near 1/2 the stiff axial and rotational
        modes are left undamped and the nonlinear beam pumps energy into them. The
        message names run.theta and a setting that works."""
        if self.metropolis or self.sampler or self.kT <= 0:
            return None  # without noise nothing excites the undamped stiff modes
        theta = self.integrator.theta
        if theta >= 1.0:
            return None
        lam_h = self.stiffest_rate() * dt
        r = (1.0 - (1.0 - theta) * lam_h) / (1.0 + theta * lam_h)
        if lam_h > 10.0 and abs(r) > 0.8:
            safe_dt = 2.0 / self.stiffest_rate()
            return (
                f"run.theta = {theta:g} with run.dt = {dt:.3g} s leaves the stiffest mode "
                f"undamped (lambda dt = {lam_h:.3g}, amplification {r:+.3f} per step): the "
                "nonlinear beam is unstable there; use run.theta = 1 (the default), or "
                f"run.theta >= 0.75 with run.dt < {safe_dt:.3g} s")
        return None

    # ------------------------------------------------------------------ initial states
    def linear_covariance(self) -> np.ndarray:
        """kT K^-1 on the free DOFs about the straight state (zero on rigid modes)."""
        fil = self.filament
        k = fil.tangent_stiffness(fil.reference_state())[np.ix_(self.free, self.free)]
        w, v = np.linalg.eigh(k)
        # rigid-body modes: far below the softest bending stiffness ~ EI/L^3
        keep = w > 1e-6 * fil.bending_stiffness / fil.length ** 3
        return self.kT * (v[:, keep] / w[keep]) @ v[:, keep].T

    def new_realization(self, seed, initial: str = "straight", index: int = 0) -> Realization:
        """A realization from ``seed`` (int, SeedSequence or Generator).

        ``initial``:

        * "straight": the reference configuration (the seed paper);
        * "equilibrium": a draw from the equilibrium of the discrete model, which
          removes most of the equilibration time. For free and grafted ends with
          a linear material this is exact and valid at any deflection: the
          geometrically exact chain's Boltzmann measure factorises into
          independent Gaussian strains with a constant Jacobian (T§3.3), so
          gamma_e ~ N(0, kT/(k_sGA l0)) and kappa_e ~ N(0, kT/(EI l0)) are drawn
          and the chain is built from node 0 (node 0 and psi_0 stay at the
          reference: the rigid-body gauge). The axial strains are left at zero,
          where the dynamics keeps them at any practical dt (docs/model.md,
          section 5). Hinged ends with a linear Reissner law: the state after
          :attr:`HINGED_BURN_IN` independence-Metropolis steps of the exact hinged
          chain (:meth:`_hinged_chain`, docs/THEORY.md section 10.6). Other boundary
          conditions draw from the linearised N(q_ref, kT K^-1) on the free DOFs and
          rebuild x so that the chords keep their length (the shortening delta of T§2.1
          instead of axial stretch).

        A SeedSequence is not consumed: the noise and bridge streams are its
        children with spawn keys (0,) and (1,), so the same seed always gives
        the same realization.
        """
        check_choice("run.initial", initial, ["straight", "equilibrium"])
        if isinstance(seed, np.random.Generator):
            gen = seed
            bridge = np.uint64(gen.integers(0, 2 ** 63))
        else:
            ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
            noise_ss = child_seed(ss, 0)
            bridge_ss = child_seed(ss, 1)
            gen = np.random.Generator(np.random.PCG64(noise_ss))
            bridge = np.uint64(bridge_ss.generate_state(1, np.uint64)[0])
        q = self.filament.reference_state()
        if initial == "equilibrium" and self.kT > 0:
            from ..kernels import MODE_FAST

            kind = self.filament.boundary.kind
            if kind in ("free", "grafted"):
                q = self._strain_space_sample(gen)
            elif kind == "hinged" and self.filament.measure_code == MODE_FAST:
                start = self.hinged_proposals(gen, 1)[0][0]
                q = self._hinged_chain(gen, start, self.HINGED_BURN_IN)[-1]
            else:
                cov = self.linear_covariance()
                w, v = np.linalg.eigh(cov)
                w = np.clip(w, 0, None)
                z = gen.standard_normal(w.size)
                q[self.free] += v @ (np.sqrt(w) * z)
                q = self._inextensible(q)
        fq = self.filament.internal_force(q)
        ncount = metropolis.N_COUNTERS if self.metropolis else stepper.N_COUNTERS
        return Realization(q=q, fq=fq, time=0.0, generator=gen, bridge_state=bridge, index=index,
                           counters=np.zeros(ncount, np.int64))

    def _inextensible(self, q) -> np.ndarray:
        """Rebuild x from node 0 so that every chord keeps its reference length
        (a linear draw stores the bending shortening as axial stretch, which would
        put R = L - delta at R ~ L; T§2.1). y, psi and the fixed x values stay."""
        fil = self.filament
        l0 = fil.element_lengths
        x, y = q[0::3].copy(), q[1::3]
        dy = np.diff(y)
        step = np.sqrt(np.clip(l0 ** 2 - dy ** 2, 0.0, None))
        x[1:] = x[0] + np.cumsum(step)
        out = q.copy()
        fixed_x = ~self.free[0::3]
        x[fixed_x] = q[0::3][fixed_x]
        out[0::3] = x
        return out

    def equilibrium_samples(self, gen, size: int) -> np.ndarray:
        """``size`` independent exact equilibrium states (size, n) of the free or grafted
        chain with a linear Reissner law: eps, gamma, kappa independent Gaussians of
        variance kT/(k l0) (docs/THEORY.md section 10), the chain rebuilt from node 0 (node
        0 and psi_0 at the reference: the rigid-body gauge of a free chain)."""
        fil = self.filament
        l0 = fil.element_lengths
        z = gen.standard_normal((size, 3, fil.elements))
        sd = np.sqrt(self.kT / (fil.params * l0[:, None]))  # (nel, 3)
        eps, gamma, kappa = (z[:, i] * sd[:, i] for i in range(3))
        q0 = fil.reference_state()
        out = np.empty((size, fil.n_dofs))
        psi = q0[2] + np.concatenate([np.zeros((size, 1)), np.cumsum(l0 * kappa, axis=1)], axis=1)
        pbar = 0.5 * (psi[:, 1:] + psi[:, :-1])
        c, s = np.cos(pbar), np.sin(pbar)
        out[:, 2::3] = psi
        out[:, 0] = q0[0]
        out[:, 1] = q0[1]
        out[:, 3::3] = q0[0] + np.cumsum(l0 * ((1 + eps) * c - gamma * s), axis=1)
        out[:, 4::3] = q0[1] + np.cumsum(l0 * ((1 + eps) * s + gamma * c), axis=1)
        return out

    #: independence-Metropolis proposals run before the first record of a hinged sampler
    HINGED_BURN_IN = 64

    def hinged_proposals(self, gen, size: int):
        """Free-chain draws (:meth:`equilibrium_samples`) turned about node 0 so that the
        chord lies on the x axis, in either direction with probability 1/2, with both end
        y at the reference: states (size, n) that satisfy the hinged constraints, and their
        end-to-end distances R (um). Under these draws the hinged equilibrium has density
        proportional to 1/R (docs/THEORY.md section 10.6)."""
        fil = self.filament
        q0 = fil.reference_state()
        d = self.equilibrium_samples(gen, size)
        x, y = d[:, 0::3] - q0[0], d[:, 1::3] - q0[1]
        phi = np.arctan2(y[:, -1], x[:, -1]) + np.pi * gen.integers(0, 2, size)
        c, s = np.cos(phi)[:, None], np.sin(phi)[:, None]
        d[:, 0::3] = q0[0] + c * x + s * y
        d[:, 1::3] = q0[1] - s * x + c * y
        d[:, 2::3] -= phi[:, None]
        d[:, 1] = q0[1]
        d[:, -2] = q0[-2]
        return d, np.abs(d[:, -3] - d[:, 0])

    def _hinged_chain(self, gen, q, count: int):
        """``count`` independence-Metropolis steps from state ``q`` for the hinged
        equilibrium: a proposal from :meth:`hinged_proposals` replaces the current state
        with probability min(1, R/R'), the ratio of the 1/R weights. Exact in
        stationarity; the states are correlated where proposals are rejected (the
        statistics' blocking accounts for it). Returns the (count, n) chain."""
        props, r_new = self.hinged_proposals(gen, count)
        keep, _ = independence_walk(abs(q[-3] - q[0]), r_new, gen.random(count), power=1)
        return np.where((keep < 0)[:, None], q[None], props[np.maximum(keep, 0)])

    def _advance_by_sampling(self, realizations, steps, dt, record_every, rec_dofs):
        """:meth:`advance` for :class:`EquilibriumSampler`: independent draws; only the
        recorded states and the final one are drawn (the others are never observed).
        Hinged ends: one independence-Metropolis step per record (:meth:`_hinged_chain`),
        after :attr:`HINGED_BURN_IN` steps before a realization's first record."""
        nrec = steps // record_every if record_every else 0
        out = np.zeros((len(realizations), nrec, rec_dofs.size))
        if self.filament.boundary.kind == "hinged":
            for i, r in enumerate(realizations):
                q = r.q
                if r.counters[stepper.C_STEPS] == 0:
                    q = self._hinged_chain(r.generator, q, self.HINGED_BURN_IN)[-1]
                draws = self._hinged_chain(r.generator, q, max(nrec, 1))
                if nrec:
                    out[i] = draws[:, rec_dofs]
                r.q = draws[-1].copy()
                r.fq = self.filament.internal_force(r.q)
                r.counters[stepper.C_STEPS] += steps
                r.time += steps * dt
            return out
        for i, r in enumerate(realizations):
            if nrec:
                draws = self.equilibrium_samples(r.generator, nrec)
                out[i] = draws[:, rec_dofs]
                last = draws[-1]
            else:
                last = self.equilibrium_samples(r.generator, 1)[0]
            r.q = last.copy()
            r.fq = self.filament.internal_force(r.q)
            r.counters[stepper.C_STEPS] += steps
            r.time += steps * dt
        return out

    def _strain_space_sample(self, gen) -> np.ndarray:
        fil = self.filament
        l0 = fil.element_lengths
        nel = fil.elements
        gamma = gen.standard_normal(nel) * np.sqrt(self.kT / (fil.params[:, 1] * l0))
        kappa = gen.standard_normal(nel) * np.sqrt(self.kT / (fil.params[:, 2] * l0))
        q = fil.reference_state()
        psi = q[2] + np.concatenate([[0.0], np.cumsum(l0 * kappa)])
        pbar = 0.5 * (psi[1:] + psi[:-1])
        c, s = np.cos(pbar), np.sin(pbar)
        q[2::3] = psi
        q[3::3] = q[0] + np.cumsum(l0 * (c - gamma * s))
        q[4::3] = q[1] + np.cumsum(l0 * (s + gamma * c))
        return q

    #: A run stops when a realization's elastic energy exceeds this many times
    #: the equipartition value n_free kT/2 (no loads): that is an instability
    #: (e.g. theta = 1/2 pumping the undamped stiff modes, THEORY.md section 6),
    #: never a physical state.
    energy_guard = 10.0

    def _check_energy(self, q, realizations, records, status):
        if self.kT <= 0 or np.any(self.loads):
            return
        bound = self.energy_guard * self.free.sum() * self.kT / 2
        for i, r in enumerate(realizations):
            if status[i] != stepper.STATUS_OK:
                continue
            e = self.filament.energy(q[i])
            if not (e <= bound):
                theta = self.integrator.theta
                channels = tuple(getattr(self.integrator, "equilibrium_correction", ()))
                if theta < 1.0:
                    why = (f"run.theta = {theta}: theta near 1/2 leaves the stiff axial and "
                           "rotational modes undamped; use theta > 0.5, e.g. 1, or a smaller dt")
                elif set(channels) - {"bending"}:
                    why = (f"run.equilibrium_correction = {'+'.join(channels)!r}: the step "
                           "became unstable with the correction of the stiff axial or shear "
                           "channel; use a smaller run.dt, or run.equilibrium_correction = "
                           "'bending' (which cools the axial stretch and the shear)")
                else:
                    why = f"run.theta = {theta}; use a smaller run.dt"
                raise ConvergenceError(
                    f"realization {r.index} became unstable at t = {r.time:.6g} s: its elastic "
                    f"energy is {e / (bound / self.energy_guard):.3g} times the equipartition value "
                    f"n kT/2 ({why})", records=records, status=status.copy())

    # ------------------------------------------------------------------ stepping
    def advance(self, realizations: Sequence[Realization], steps: int, dt: float,
                record_every: int = 0, record_dofs: Optional[Sequence[int]] = None,
                chunk: int = 4096):
        """Advance every realization by ``steps`` steps of ``dt`` seconds.

        Returns an array (B, steps // record_every, len(record_dofs)) of the
        recorded DOFs after every ``record_every``-th step (empty if 0).
        Raises :class:`ConvergenceError` if a step cannot be completed even
        after ``max_splits`` bridge refinements; the realizations then hold
        their last good state and the records up to there are attached to the
        error as ``details["records"]``.
        """
        steps = check_integer("steps", steps, low=0)
        dt = check_real("run.dt", dt, low=0.0, low_open=True, unit="s")
        if ("stability", dt) not in self._warned:
            self._warned.add(("stability", dt))
            problem = self.stability_problem(dt)
            if problem:
                log.warning(problem)
        # the chain proposal and the sampler solve no Newton problem
        kick = (0.0 if (self.sampler or self.proposal_used in ("chain", "hinged-manifold"))
                else self.thermal_kick(dt))
        if kick > 0.5 and self.element_thermal_angle() > KICK_ANGLE_ADVICE \
                and dt not in self._warned:
            self._warned.add(dt)
            accuracy = ("" if self.metropolis else
                        "the theta step's equilibrium and time correlations then depend on dt "
                        "(hinged L/lp = 2.4 at 0.70: <R^2> -2.5 %, MSD at 0.01 tau_c +22 %, "
                        "docs/reproduction.md section 5a), and ")
            log.warning("run.dt = %.3g s gives a thermal displacement of %.2f element lengths per "
                        "step: %sNewton needs many iterations or step splits (aim for < 0.2: "
                        "dt < %.3g s)", dt, kick, accuracy, dt * (0.2 / kick) ** 2)
        ratio = 0.0 if (self.sampler or self.metropolis) else self.axial_force_noise_ratio(dt)
        if ratio > SHEAR_SOFT_WARNING and ("shear", dt) not in self._warned:
            self._warned.add(("shear", dt))
            log.warning("run.dt = %.3g s: the per-step axial force noise is %.3g times the shear "
                        "stiffness k_sGA = %.3g pN; in this extremely shear-soft regime the sampled "
                        "shear variance is biased (measured in docs/model.md section 5); "
                        "run.integrator = 'metropolis' is exact there at any dt "
                        "(docs/reproduction.md section 4)",
                        dt, ratio, self.filament.shear_stiffness)
        record_every = check_integer("record_every", record_every, low=0)
        if record_every and steps % record_every:
            raise ParameterError(f"steps ({steps}) must be a multiple of record_every ({record_every})")
        rec_dofs = np.ascontiguousarray(record_dofs if record_dofs is not None else [], dtype=np.int64)
        if self.sampler:
            return self._advance_by_sampling(realizations, steps, dt, record_every, rec_dofs)
        b = len(realizations)
        nrec_total = steps // record_every if record_every else 0
        out = np.zeros((b, nrec_total, rec_dofs.size))
        if b == 0 or steps == 0:
            return out
        chunk = max(record_every, (chunk // record_every) * record_every) if record_every else chunk
        q = np.stack([r.q for r in realizations])
        fq = np.stack([r.fq for r in realizations])
        bridge = np.array([r.bridge_state for r in realizations], dtype=np.uint64)
        counters = np.stack([r.counters for r in realizations])
        status = np.zeros(b, dtype=np.int64)
        integ = self.integrator
        fil = self.filament
        steps_counter = metropolis.C_STEPS if self.metropolis else stepper.C_STEPS
        config = self.kernel_config
        done = 0
        rec_pos = 0
        try:
            while done < steps:
                m = min(chunk, steps - done)
                noise = self.noise_layout.draw(realizations, m)
                nrec = m // record_every if record_every else 0
                recs = np.zeros((b, nrec, rec_dofs.size))
                before = counters[:, steps_counter].copy()
                if self.hinged_manifold:
                    # realizations as SIMD lanes (bitwise the one-realization kernel's
                    # numbers; falls back to it where the lanes do not apply)
                    kernel = (hinged_batched.run_block_batched_parallel
                              if (self.threads and b > 1) else hinged_batched.run_block_batched)
                    kernel(q, fq, counters, noise, dt, self.kT, self.loads, self.drag_band,
                           self.anisotropy, self.free, fil.element_lengths, fil.params,
                           fil.law.response, fil.measure_code, hinged_manifold.END_WEIGHT,
                           self.hinged_anchor, record_every, rec_dofs, recs, status)
                elif self.metropolis:
                    # realizations as SIMD lanes (bitwise the one-realization kernel's
                    # numbers; falls back to it where the batched kernel does not apply)
                    kernel = (metropolis_batched.run_block_batched_parallel
                              if (self.threads and b > 1) else metropolis_batched.run_block_batched)
                    kernel(q, fq, counters, noise, dt, self.kT, self.loads, self.drag_band,
                           self.noise_band, self.element_factors, self.anisotropy, self.free,
                           fil.element_lengths, fil.params, fil.law.response, fil.measure_code,
                           integ.position_tolerance * self.mean_element_length,
                           integ.rotation_tolerance, self.mean_element_length,
                           integ.max_newton, integ.max_safeguarded, integ.residual_tolerance,
                           integ.reversibility_check, self.strain_proposal, record_every,
                           rec_dofs, recs, status)
                else:
                    kernel = (stepper.run_block_parallel if (self.threads and b > 1)
                              else stepper.run_block)
                    kernel(config, fil.law.response, q, fq, bridge, counters, noise, dt,
                           record_every, rec_dofs, recs, status)
                if nrec:
                    out[:, rec_pos:rec_pos + nrec] = recs
                for i, r in enumerate(realizations):
                    r.time += int(counters[i, steps_counter] - before[i]) * dt
                self._check_energy(q, realizations, out[:, :rec_pos + nrec], status)
                if np.any(status != stepper.STATUS_OK):
                    bad = int(np.flatnonzero(status)[0])
                    raise ConvergenceError(
                        f"time step failed for realization {realizations[bad].index} at "
                        f"t = {realizations[bad].time:.6g} s "
                        f"even after {integ.max_splits} Brownian-bridge halvings of dt = {dt:.3g} s "
                        f"(smallest substep {dt / 2 ** integ.max_splits:.3g} s); reduce run.dt or "
                        "check the parameters", records=out[:, :rec_pos + nrec], status=status.copy())
                rec_pos += nrec
                done += m
        finally:
            for i, r in enumerate(realizations):
                r.q = q[i].copy()
                r.fq = fq[i].copy()
                r.bridge_state = np.uint64(bridge[i])
                r.counters = counters[i].copy()
        return out
