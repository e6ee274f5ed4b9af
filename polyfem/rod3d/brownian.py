"""Brownian dynamics of a 3-D rod, exact in equilibrium at any time step.

A Metropolis-adjusted implicit (backward-Euler, theta = 1) step with "stress
noise" (docs/model3d.md, section 3). State x = (positions, quaternions);
increments v = (u, psi) per node are spatial: y = (x + u, exp(psi) q_x).
With the constant friction C (diagonal: translational zeta_t l_i, rotational
zeta_r l_i per node, zeta_r = 4 pi eta r^2 about every axis), dead forces F,
spatial internal force f and material stiffness K_mat (:mod:`kernel`), the
proposal y from x solves

    Phi_x(y) = C v + h (f(y) - F) = eta,   eta ~ N(0, Sigma(x)),
    Sigma(x) = kBT h (2 C + h K_mat(x)),

by Newton with the exact Jacobian J_fwd = dPhi_x/dv = C + h K_s(y) P(psi),
P = blockdiag(I, J_l(psi_i)) (dexp at finite psi). It is accepted with
probability min(1, a),

    log a = -(U(y) - U(x))/kBT + log N(Phi_y(x); Sigma(y)) - log N(Phi_x(y); Sigma(x))
            + log|det J_rev| - log|det J_fwd|,

Phi_y(x) = -C v + h (f(x) - F) (the reverse increment is -v), J_rev =
C + h K_s(x) P(-psi). The Haar factors of the forward and the reverse increment
are equal (|psi| is the same) and cancel. A Newton failure is a rejection. The
chain is then reversible for exp(-U/kBT) d^3x dHaar(R) per node, U = E - F.x,
whatever h, and for a linear system every proposal is accepted.

The chain proposals take the linear increment (no Newton solve) along chain coordinates
instead: free and grafted ends :mod:`chain_coordinates`; hinged (twist free) ends on the
hinged level set in chain coordinates, :mod:`hinged_manifold` (the default), or along the
chart of :mod:`hinged_chart` (docs/model3d.md sections 3, 3.3 and 3.4).

With ``friction="anisotropic"`` the translational friction of node i is
l_i [zeta_perp I + (zeta_par - zeta_perp) d_i d_i^T] about its own director
d_i = R(q_i) E1 (:mod:`friction`; docs/model3d.md section 3.1): C depends on the
state, so the forward equations use C(x) and the reverse density C(y) (Phi_y(x) =
-C(y) v + h (f(x) - F), Sigma(y), J_rev = C(y) + h K_s(x) P(-psi)); the chain stays
exact. div M = 0 in these coordinates (the block depends on the node's rotation only
and acts on its translation only), so no kBT div M drift is needed.

Units: um, s, pN, pN um (kBT); friction pN s/um (translation), pN s um
(rotation), per node.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np
from scipy.linalg import cho_solve_banded, cholesky_banded, lu_factor, lu_solve
from scipy.linalg.lapack import dgbtrf, dgbtrs

from ..errors import ParameterError, check_real
from .chain_coordinates import MAX_TURN, apply_chain_increment, chain_geometry
from .friction import band_matvec as _sym_band_matvec
from .friction import friction_band
from .hinged_chart import HingedChart
from .hinged_manifold import HingedManifold
from .kernel import BANDWIDTH
from .rod import Rod3D, RodState, restrict_band
from .rotations import left_jacobian

__all__ = ["BrownianRod3D", "StepStatistics", "slender_body_drag", "rotational_drag",
           "PROPOSALS", "CHAIN_ANCHORS"]

#: the proposals of :class:`BrownianRod3D` (its ``proposal`` parameter)
PROPOSALS = ("auto", "chain", "hinged-chain", "hinged-manifold", "newton")
#: the anchors of the chain proposal (:class:`BrownianRod3D` ``chain_anchor``)
CHAIN_ANCHORS = ("auto", "centroid", "node0")

log = logging.getLogger(__name__)
KL = BANDWIDTH


def slender_body_drag(viscosity: float, length: float, diameter: float) -> float:
    """zeta_t = 4 pi eta / ln(L/d), pN s/um^2 (isotropic, the perpendicular value)."""
    return 4 * math.pi * viscosity / math.log(length / diameter)


def rotational_drag(viscosity: float, radius: float) -> float:
    """zeta_r = 4 pi eta r^2 per length, pN s (spin about the axis; used for all axes)."""
    return 4 * math.pi * viscosity * radius ** 2


@dataclass
class StepStatistics:
    """Counts over the steps taken so far."""

    steps: int = 0
    accepted: int = 0
    newton_failures: int = 0
    newton_iterations: int = 0
    reverse_failures: int = 0
    #: chain and manifold proposals that turned a node by more than
    #: ``max_turn`` (default 0.9 pi) (rejected)
    chart_rejections: int = 0
    log_accept: list = field(default_factory=list)

    @property
    def acceptance_rate(self) -> float:
        return self.accepted / max(self.steps, 1)


class _Cache:
    """Quantities of one state that the step needs (computed once per accepted state)."""

    __slots__ = ("state", "potential", "force", "ks", "kmat", "sigma_chol", "logdet_sigma",
                 "noise_scale", "j_chol", "logdet_j", "geometry", "friction", "chart_point",
                 "chart_lu", "logdet_chart", "chart_tangent", "manifold_point")


def _require_factors(ok: bool):
    """Refuse a start state at which the compiled step cannot factor its matrices."""
    if not ok:
        raise ParameterError("the step's matrices C + h K and 2C + h K are not positive "
                             "definite at the start state")


def _step_buffers(n: int, m: int, hinged: bool = False) -> dict:
    """One state's arrays of the compiled steps (:mod:`stepper`) for n nodes and m free
    DOFs: positions, quaternions, force, the J band and the factors of J and Sigma, the
    chain geometry (triads, chords, material chords, spin maps) and the scalars
    [U, log det J, log det Sigma] (hinged: also dc, G_B and ln det G_B)."""
    n_el = n - 1
    out = {"x": np.zeros((n, 3)), "q": np.zeros((n, 4)), "f": np.zeros(6 * n),
           "jmat": np.zeros((KL + 1, m)), "jchol": np.zeros((KL + 1, m)),
           "schol": np.zeros((KL + 1, m)),
           "geo": (np.zeros((n_el, 3, 3)), np.zeros((n_el, 3)), np.zeros((n_el, 3)),
                   np.zeros((n_el, 3, 3))),
           "scal": np.zeros(4 if hinged else 3)}
    if hinged:
        out["dc"] = np.zeros((2, 6 * n - 3))
        out["gram"] = np.zeros((2, 2))
    return out


class BrownianRod3D:
    """Metropolis-adjusted implicit Brownian dynamics of a :class:`Rod3D`.

    Parameters
    ----------
    rod : Rod3D
    kT : float
        Thermal energy kBT, pN um.
    time_step : float
        h, s.
    viscosity : float, optional
        eta, pN s/um^2 (water at 20 C: 1e-3); sets both drags unless given explicitly.
    translational_drag : float, optional
        zeta_t per length, pN s/um^2 (default :func:`slender_body_drag`).
    rotational_drag_per_length : float, optional
        zeta_r per length, pN s (default :func:`rotational_drag` with r = d/2).
    friction : {"isotropic", "anisotropic"}
        "anisotropic": the translational friction of node i is l_i [zeta_perp I +
        (zeta_par - zeta_perp) d_i d_i^T] about its own director d_i = R(q_i) E1
        (:mod:`friction`; zeta_perp = ``translational_drag``); the step then uses C(x)
        forward and C(y) in the reverse density and stays exact (docs/model3d.md
        section 3.1).
    parallel_drag_ratio : float
        zeta_par / zeta_perp of the anisotropic friction (slender body: 1/2).
    loads : array_like (n, 6), optional
        Dead nodal forces (pN); moments must be zero (a dead moment has no potential).
    seed : int or numpy Generator
    newton_tol : float
        max |Phi_x(y) - eta| / sqrt(diag Sigma) at convergence.
    max_newton : int
        Newton iterations before the proposal is rejected.
    proposal : {"auto", "chain", "hinged-chain", "hinged-manifold", "newton"}
        "chain": the linear backward-Euler increment taken along the chain
        coordinates (:mod:`chain_coordinates`; free and grafted ends; no Newton
        solve); "hinged-chain": the same increment taken along the hinged chart
        (:mod:`hinged_chart`; ``hinged-twist-free`` ends); "hinged-manifold": the same
        increment on the hinged level set in chain coordinates, projected back onto it
        (:mod:`hinged_manifold`; ``hinged-twist-free`` ends); "newton": the nonlinear
        implicit equation in node coordinates (any boundary); "auto": "chain" or
        "hinged-manifold" where it applies, else "newton".
    compiled : bool
        Chain and manifold proposals: run the compiled step (:mod:`stepper`, default)
        or its numpy twin (same random numbers, same result).
    reverse_check : bool
        Also solve the reverse proposal from y and reject unless it returns to x
        (guards against a Newton root other than the one the reverse move would
        find; doubles the cost). The manifold step always checks its reverse move.
    manifold_chord_weight : float
        beta of the manifold step's metric (:mod:`hinged_manifold`): 0 (default)
        projects onto the hinged states by turning the nodes only, 1 along the
        Euclidean normal of the increments, which also stretches the chords.
    chain_anchor : {"auto", "centroid", "node0"}
        Chain proposal: the point that places the rebuilt chain (:mod:`chain_coordinates`,
        "Anchor"). "centroid": the friction-weighted centroid (nodal lengths; free ends
        only); "node0": the first node; "auto": "centroid" for free ends, else "node0".
        Both are exact; the centroid accepts more (docs/model3d.md section 3).
    max_turn : float
        Chain and manifold proposals: the largest node turn of an increment, rad, in
        (0, pi) (default :data:`chain_coordinates.MAX_TURN`, 0.9 pi); beyond it a
        proposal is rejected (outside the chart of one step).
    """

    def __init__(self, rod: Rod3D, kT: float, time_step: float, viscosity: float = 1e-3,
                 translational_drag: Optional[float] = None,
                 rotational_drag_per_length: Optional[float] = None, loads=None, seed=0,
                 newton_tol: float = 1e-9, max_newton: int = 40, reverse_check: bool = False,
                 proposal: str = "auto", compiled: bool = True, friction: str = "isotropic",
                 parallel_drag_ratio: float = 0.5, manifold_chord_weight: float = 0.0,
                 chain_anchor: str = "auto", max_turn: float = MAX_TURN):
        self.rod = rod
        self.kT = check_real("kT", kT, low=0.0, low_open=True, unit="pN um")
        self.h = check_real("time_step", time_step, low=0.0, low_open=True, unit="s")
        eta = check_real("viscosity", viscosity, low=0.0, low_open=True, unit="pN s/um^2")
        d = rod.section.diameter
        zt = slender_body_drag(eta, rod.length, d) if translational_drag is None else \
            check_real("translational_drag", translational_drag, low=0.0, low_open=True)
        zr = rotational_drag(eta, 0.5 * d) if rotational_drag_per_length is None else \
            check_real("rotational_drag_per_length", rotational_drag_per_length, low=0.0,
                       low_open=True)
        self.translational_drag = zt
        self.rotational_drag = zr
        w = rod.node_lengths()
        c = np.empty((rod.n_nodes, 6))
        c[:, :3] = zt * w[:, None]
        c[:, 3:] = zr * w[:, None]
        self.friction = c.reshape(-1)
        if friction not in ("isotropic", "anisotropic"):
            raise ParameterError("friction must be 'isotropic' or 'anisotropic'; got "
                                 f"{friction!r}")
        self.anisotropic = friction == "anisotropic"
        self.parallel_drag_ratio = check_real("parallel_drag_ratio", parallel_drag_ratio,
                                              low=0.0, low_open=True)
        #: zeta_par per length (pN s/um^2); equal to zeta_t when isotropic
        self.parallel_drag = self.parallel_drag_ratio * zt if self.anisotropic else zt
        self._node_lengths = w
        self.loads = np.zeros(rod.n_dofs) if loads is None else np.asarray(loads, float).reshape(-1)
        if self.loads.shape != (rod.n_dofs,):
            raise ParameterError(f"loads must have shape ({rod.n_nodes}, 6)")
        if np.any(self.loads.reshape(-1, 6)[:, 3:] != 0):
            raise ParameterError("loads: Brownian dynamics takes dead forces only (a dead moment "
                                 "has no potential energy); got nonzero moments")
        self.rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        self.newton_tol = newton_tol
        self.max_newton = max_newton
        self.free = rod.free_dofs
        self.reverse_check = reverse_check
        self.compiled = bool(compiled)
        chain_ok = all(d < 6 for d in rod.fixed_dofs) and rod.fixed_dofs.size in (0, 6)
        hinged_ok = rod.boundary == "hinged-twist-free"
        if proposal not in PROPOSALS:
            raise ParameterError("proposal must be one of " + ", ".join(map(repr, PROPOSALS))
                                 + f"; got {proposal!r}")
        if proposal == "chain" and not chain_ok:
            raise ParameterError("proposal 'chain' needs free or grafted ends (every fixed DOF "
                                 f"on node 0); boundary is {rod.boundary!r}")
        if proposal in ("hinged-chain", "hinged-manifold") and not hinged_ok:
            raise ParameterError(f"proposal {proposal!r} needs 'hinged-twist-free' ends; "
                                 f"boundary is {rod.boundary!r}")
        if proposal == "auto":
            proposal = "chain" if chain_ok else ("hinged-manifold" if hinged_ok else "newton")
        self.proposal = proposal
        if chain_anchor not in CHAIN_ANCHORS:
            raise ParameterError("chain_anchor must be one of "
                                 + ", ".join(map(repr, CHAIN_ANCHORS)) + f"; got {chain_anchor!r}")
        if chain_anchor == "auto":
            chain_anchor = "centroid" if rod.fixed_dofs.size == 0 else "node0"
        if chain_anchor == "centroid" and rod.fixed_dofs.size:
            raise ParameterError("chain_anchor 'centroid' needs free ends (a held node 0 "
                                 f"anchors the chain); boundary is {rod.boundary!r}")
        #: the chain's anchor ("centroid" or "node0") and its weights a (n,), None for
        #: node 0 (:mod:`chain_coordinates`)
        self.chain_anchor = chain_anchor
        self.anchor_weights = w / w.sum() if chain_anchor == "centroid" else None
        #: the largest node turn of a chain or manifold increment (rad)
        self.max_turn = check_real("max_turn", max_turn, low=0.0, high=math.pi,
                                   low_open=True, high_open=True)
        self._chart: Optional[HingedChart] = None
        self._manifold: Optional[HingedManifold] = None
        #: beta of the manifold step's metric (:mod:`hinged_manifold`)
        self.manifold_chord_weight = manifold_chord_weight
        #: a residual below this (in noise standard deviations) that Newton cannot
        #: reduce further is round-off and counts as converged
        self.roundoff_merit = 1e-6
        self.stats = StepStatistics()
        self._cache: Optional[_Cache] = None
        #: the step runs compiled (:mod:`stepper`): the chain and the manifold proposals
        self._runs_compiled = self.compiled and proposal in ("chain", "hinged-manifold")

    # -- pieces ----------------------------------------------------------------------------
    def potential(self, state: RodState, energy: float) -> float:
        """U = E - F . x (pN um)."""
        return energy - float(self.loads.reshape(-1, 6)[:, :3].ravel() @ state.positions.ravel())

    def friction_band(self, state: RodState) -> np.ndarray:
        """C at ``state`` on the free DOFs, lower band storage (rows, m): one row (the
        constant diagonal) for isotropic friction, three (:mod:`friction`) for anisotropic."""
        if not self.anisotropic:
            return self.friction[self.free][None, :]
        band = friction_band(state.quaternions, self._node_lengths, self.translational_drag,
                             self.parallel_drag, self.rotational_drag)
        return restrict_band(band, self.free, band.shape[0] - 1, 0, symmetric=True)

    def _sigma_cholesky(self, kmat_band, cband):
        h, kT = self.h, self.kT
        a = h * restrict_band(kmat_band, self.free, KL, 0, symmetric=True)
        a[: cband.shape[0]] += 2.0 * cband
        a *= kT * h
        chol = cholesky_banded(a, lower=True)
        return chol, 2.0 * float(np.sum(np.log(chol[0]))), np.sqrt(a[0])

    def _log_normal(self, r, chol, logdet):
        z = cho_solve_banded((chol, True), r)
        return -0.5 * float(r @ z) - 0.5 * logdet

    def _jacobian_lu(self, ks_band, psi, cband):
        """LU of C + h K_s P(psi) on the free DOFs (general band), and log|det|; C given
        in lower band storage ``cband`` (symmetric)."""
        n = self.rod.n_nodes
        ks = ks_band.copy()
        # right-multiply the rotational columns of each node by J_l(psi_node)
        cols = 6 * np.arange(n)[:, None] + 3 + np.arange(3)[None, :]    # (n, 3)
        jl = np.array([left_jacobian(p) for p in psi]) if np.any(psi) else None
        if jl is not None:
            new = np.zeros_like(ks)
            for beta in range(3):
                for alpha in range(3):
                    shift = beta - alpha   # target column = source column + shift
                    src = ks[:, cols[:, alpha]] * jl[:, alpha, beta][None, :]
                    # band row of entry (i, c) is KL + i - c; moving the column by +shift
                    if shift >= 0:
                        new[: 2 * KL + 1 - shift, cols[:, beta]] += src[shift:, :]
                    else:
                        new[-shift:, cols[:, beta]] += src[: 2 * KL + 1 + shift, :]
            rot = cols.ravel()
            ks[:, rot] = new[:, rot]
        a = self.h * restrict_band(ks, self.free, KL, KL)
        m = a.shape[1]
        a[KL] += cband[0]
        for k in range(1, cband.shape[0]):
            a[KL + k, : m - k] += cband[k, : m - k]    # C[j + k, j]
            a[KL - k, k:] += cband[k, : m - k]         # C[j, j + k]
        ab = np.zeros((3 * KL + 1, a.shape[1]))
        ab[KL:] = a
        lu, piv, info = dgbtrf(ab, KL, KL)
        if info != 0:
            return None, -np.inf
        return (lu, piv), float(np.sum(np.log(np.abs(lu[2 * KL]))))

    def _solve(self, lu, rhs):
        x, info = dgbtrs(lu[0], KL, KL, rhs, lu[1])
        return x

    def _evaluate(self, state: RodState, chart_point=None) -> _Cache:
        e, f, ks, km = self.rod.force_and_tangents(state)
        c = _Cache()
        c.state = state
        c.potential = self.potential(state, e)
        c.force = f
        c.ks = ks
        c.friction = self.friction_band(state)
        c.sigma_chol, c.logdet_sigma, c.noise_scale = self._sigma_cholesky(km, c.friction)
        if self.proposal in ("chain", "hinged-chain", "hinged-manifold"):
            c.kmat = restrict_band(km, self.free, KL, 0, symmetric=True)
            a = self.h * c.kmat
            a[: c.friction.shape[0]] += c.friction
            c.j_chol = cholesky_banded(a, lower=True)
            c.logdet_j = 2.0 * float(np.sum(np.log(c.j_chol[0])))
            if self.proposal == "chain":
                c.geometry = chain_geometry(state.positions, state.quaternions,
                                            self.rod.element_lengths)
            elif self.proposal == "hinged-manifold":
                if self._manifold is None:
                    self._manifold = HingedManifold(self.rod.element_lengths, state.positions[0],
                                                    chord_weight=self.manifold_chord_weight,
                                                    compiled=self.compiled,
                                                    max_turn=self.max_turn)
                c.manifold_point = self._manifold.point(state.positions, state.quaternions)
            else:
                if self._chart is None:
                    side = 1 if state.positions[-1, 0] >= state.positions[0, 0] else -1
                    self._chart = HingedChart(self.rod.element_lengths, state.positions[0], side)
                if chart_point is None:
                    chart_point = self._chart.coordinates(state.positions, state.quaternions)
                c.chart_point = chart_point
                t = self._chart.tangent(chart_point)[self.free]
                c.chart_tangent = t
                c.chart_lu = lu_factor(t)
                c.logdet_chart = float(np.sum(np.log(np.abs(np.diag(c.chart_lu[0])))))
        return c

    def _newton(self, x, eta, noise_scale, c):
        """Solve C v + h (f(x + v) - F) = eta on the free DOFs (C = ``c`` in lower band
        storage, the friction at x); damped Newton with backtracking on the rms of
        residual / noise_scale. None on failure."""
        free = self.free
        h = self.h
        v = np.zeros(self.rod.n_dofs)

        def evaluate(vv):
            y = x.incremented(vv)
            e, f, ks, km = self.rod.force_and_tangents(y)
            phi = _sym_band_matvec(c, vv[free]) + h * (f - self.loads)[free]
            merit = float(np.sqrt(np.mean(((phi - eta) / noise_scale) ** 2)))
            return y, e, f, ks, km, phi, merit

        cur = evaluate(v)
        for it in range(self.max_newton):
            y, e, f, ks, km, phi, merit = cur
            if not np.isfinite(merit):
                return None
            psi = v.reshape(-1, 6)[:, 3:]
            lu, logdet = self._jacobian_lu(ks, psi, c)
            if lu is None:
                return None
            if merit < self.newton_tol:
                return v, y, e, f, ks, km, phi, logdet
            dv = self._solve(lu, phi - eta)
            lam = 1.0
            for _ in range(12):
                trial = v.copy()
                trial[free] -= lam * dv
                if np.max(np.linalg.norm(trial.reshape(-1, 6)[:, 3:], axis=1)) < 3.0:
                    new = evaluate(trial)
                    if new[-1] < (1.0 - 1e-4 * lam) * merit:
                        break
                lam *= 0.5
            else:
                if merit < self.roundoff_merit:  # at the round-off floor: converged
                    return v, y, e, f, ks, km, phi, logdet
                return None
            v = trial
            cur = new
            self.stats.newton_iterations += 1
        return None

    # -- the step ---------------------------------------------------------------------------
    def step(self, state: Optional[RodState] = None) -> RodState:
        """One Metropolis-adjusted step from ``state`` (default: the current state)."""
        if self._runs_compiled:
            if state is None:
                state = self._compiled_state
            if self.proposal == "chain":
                return self._chain_step_compiled(state)
            return self._hinged_step_compiled(state)
        if state is not None and (self._cache is None or state is not self._cache.state):
            self._cache = self._evaluate(state)
        cx = self._cache
        if cx is None:
            raise ParameterError("step() needs a state the first time")
        if self.proposal == "chain":
            return self._chain_step_python(cx)
        if self.proposal == "hinged-chain":
            return self._hinged_step(cx)
        if self.proposal == "hinged-manifold":
            return self._manifold_step(cx)
        x = cx.state
        free = self.free
        m = free.size
        h = self.h
        fx_minus_load = (cx.force - self.loads)[free]
        # eta = L xi, L the lower Cholesky factor in band storage
        xi = self.rng.standard_normal(m)
        chol = cx.sigma_chol
        eta = chol[0] * xi
        for k in range(1, chol.shape[0]):
            eta[k:] += chol[k, : m - k] * xi[: m - k]
        self.stats.steps += 1
        sol = self._newton(x, eta, cx.noise_scale, cx.friction)
        ok = sol is not None
        if not ok:
            self.stats.newton_failures += 1
            return x
        v, y, e, f, ks, km, phi, logdet_fwd = sol
        psi = v.reshape(-1, 6)[:, 3:]
        cy = _Cache()
        cy.state = y
        cy.potential = self.potential(y, e)
        cy.force = f
        cy.ks = ks
        cy.friction = self.friction_band(y)
        try:
            cy.sigma_chol, cy.logdet_sigma, cy.noise_scale = self._sigma_cholesky(
                km, cy.friction)
        except np.linalg.LinAlgError:
            self.stats.newton_failures += 1   # Sigma(y) not factorisable: reject
            return x
        phi_rev = -_sym_band_matvec(cy.friction, v[free]) + h * fx_minus_load
        lu_rev, logdet_rev = self._jacobian_lu(cx.ks, -psi, cy.friction)
        if lu_rev is None:
            self.stats.newton_failures += 1
            return x
        log_a = (-(cy.potential - cx.potential) / self.kT
                 + self._log_normal(phi_rev, cy.sigma_chol, cy.logdet_sigma)
                 - self._log_normal(phi, cx.sigma_chol, cx.logdet_sigma)
                 + logdet_rev - logdet_fwd)
        if self.reverse_check:
            back = self._newton(y, phi_rev, cy.noise_scale, cy.friction)
            if back is None or np.max(np.abs(back[0] + v)) > 1e-6 * max(1.0, np.max(np.abs(v))):
                self.stats.reverse_failures += 1
                return x
        if len(self.stats.log_accept) < 100000:
            self.stats.log_accept.append(log_a)
        if log_a >= 0 or self.rng.random() < math.exp(log_a):
            self.stats.accepted += 1
            self._cache = cy
            return y
        return x

    def _noise(self, cx, xi):
        m = self.free.size
        chol = cx.sigma_chol
        eta = chol[0] * xi
        for k in range(1, chol.shape[0]):
            eta[k:] += chol[k, : m - k] * xi[: m - k]
        return eta

    def _linear_increment(self, cx):
        """One draw of the chain proposals' linear backward-Euler increment on the free
        DOFs, dq = J(x)^-1 [h (F - f(x)) + eta]: (uniform variate, eta, dq)."""
        self.stats.steps += 1
        xi = self.rng.standard_normal(self.free.size)
        uniform = self.rng.random()
        eta = self._noise(cx, xi)
        drive = self.h * (self.loads - cx.force)[self.free]
        return uniform, eta, cho_solve_banded((cx.j_chol, True), drive + eta)

    def _chain_log_ratio(self, cx, cy, back, eta):
        """log a of a chain proposal without its Jacobian terms: -(U(y) - U(x))/kBT +
        log N(J(y) back - h (F - f(y)); Sigma(y)) - log N(eta; Sigma(x)) + log det J(y) -
        log det J(x), ``back`` the reverse increment in node coordinates (free DOFs)."""
        h = self.h
        res_rev = _sym_band_matvec(cy.kmat, back) * h + _sym_band_matvec(cy.friction, back) \
            - h * (self.loads - cy.force)[self.free]
        return (-(cy.potential - cx.potential) / self.kT
                + self._log_normal(res_rev, cy.sigma_chol, cy.logdet_sigma)
                - self._log_normal(eta, cx.sigma_chol, cx.logdet_sigma)
                + cy.logdet_j - cx.logdet_j)

    def _metropolis_test(self, x, y, cy, log_a, uniform):
        """Accept y (its cache ``cy``) with probability min(1, exp(log_a)); returns the state."""
        if len(self.stats.log_accept) < 100000:
            self.stats.log_accept.append(log_a)
        if log_a >= 0 or uniform < math.exp(log_a):
            self.stats.accepted += 1
            self._cache = cy
            return y
        return x

    def _chain_step_python(self, cx):
        """The linear chain proposal (module docstring of :mod:`chain_coordinates`);
        numpy twin of :func:`polyfem.rod3d.stepper.chain_step` (same draws)."""
        x = cx.state
        uniform, eta, dq_free = self._linear_increment(cx)
        dq = np.zeros(self.rod.n_dofs)
        dq[self.free] = dq_free
        anchor = self.anchor_weights
        u0, theta, dg = cx.geometry.to_chain(dq, anchor)
        if np.max(np.linalg.norm(theta, axis=1)) > self.max_turn:
            self.stats.chart_rejections += 1   # outside the chart of the step: reject
            return x
        xy, qy = apply_chain_increment(x.positions, x.quaternions, cx.geometry, u0, theta, dg,
                                       anchor)
        y = RodState(xy, qy)
        try:
            cy = self._evaluate(y)
        except (np.linalg.LinAlgError, ValueError):
            self.stats.newton_failures += 1   # matrices not factorisable at y: reject
            return x
        back = cy.geometry.to_nodes(-u0, -theta, -dg, anchor).reshape(-1)[self.free]
        return self._metropolis_test(x, y, cy, self._chain_log_ratio(cx, cy, back, eta),
                                     uniform)

    def _hinged_step(self, cx):
        """The linear backward-Euler increment (as in the chain proposal) taken along the
        hinged chart (:mod:`hinged_chart`): dq = (C + h K_mat)^-1 (h (F - f) + eta) in node
        coordinates, dw = T_w(x)^-1 dq, y = state(w + dw); reverse increment -dw. The
        density of dw carries |det T_w(x)|, the target in w is exp(-U/kBT)/R^2, so

            log a = -(U(y) - U(x))/kBT - 2 ln(R_y/R_x) + log N(J_y T_y (-dw) - h (F - f(y));
                    Sigma(y)) - log N(eta; Sigma(x)) + log det J_y - log det J_x
                    + log|det T_y| - log|det T_x|.

        The Haar factors of dlambda and -dlambda are equal and cancel."""
        x = cx.state
        chart = self._chart
        uniform, eta, dq = self._linear_increment(cx)
        dw = lu_solve(cx.chart_lu, dq)
        n_el = self.rod.elements
        if (np.max(np.linalg.norm(dw[: 3 * n_el].reshape(-1, 3), axis=1)) > 0.5 * math.pi
                or abs(dw[-1]) > 0.5 * math.pi):
            self.stats.chart_rejections += 1   # outside the chart of the step: reject
            return x
        wy = chart.incremented(cx.chart_point, dw)
        y = RodState(*chart.state(wy))
        try:
            cy = self._evaluate(y, wy)
        except (np.linalg.LinAlgError, ValueError, FloatingPointError):
            self.stats.newton_failures += 1   # matrices not factorisable at y: reject
            return x
        log_a = (self._chain_log_ratio(cx, cy, -(cy.chart_tangent @ dw), eta)
                 - 2.0 * math.log(chart.end_to_end(wy) / chart.end_to_end(cx.chart_point))
                 + cy.logdet_chart - cx.logdet_chart)
        return self._metropolis_test(x, y, cy, log_a, uniform)

    def _manifold_step(self, cx):
        """The constraint-manifold step (:mod:`hinged_manifold`): the linear backward-Euler
        increment dq mapped to chain increments v = T(x)^-1 dq (tangent to the hinged level
        set), projected back onto it along B dc_x^T; the reverse increment's tangent part
        v' at y must project back to x. log a = [chain log ratio with the reverse node
        increment T(y) v'] - ln det G_B(y) + ln det G_B(x); the Jacobians of the two maps
        are equal and cancel (derivation in :mod:`hinged_manifold`)."""
        x = cx.state
        mf = self._manifold
        uniform, eta, dq = self._linear_increment(cx)
        full = np.zeros(self.rod.n_dofs)
        full[self.free] = dq
        forward = mf.propose(cx.manifold_point, full.reshape(-1, 6))
        if isinstance(forward, str):
            return self._count_rejection(x, forward)
        v, a, xy, qy = forward
        y = RodState(xy, qy)
        try:
            cy = self._evaluate(y)
        except (np.linalg.LinAlgError, ValueError, FloatingPointError):
            return self._count_rejection(x, "matrices")
        reverse = mf.reverse(cx.manifold_point, cy.manifold_point, v, a)
        if isinstance(reverse, str):
            return self._count_rejection(x, reverse)
        log_a = (self._chain_log_ratio(cx, cy, reverse[1].reshape(-1)[self.free], eta)
                 - (cy.manifold_point.logdet_gram - cx.manifold_point.logdet_gram))
        return self._metropolis_test(x, y, cy, log_a, uniform)

    def _count_rejection(self, x, reason):
        """Count a rejection of the manifold step and return x: "chart" (a node would turn
        by more than the manifold's max_turn, forward or back), "reverse" (the reverse move
        does not return to x), else ("projection", "matrices": no point of the level set found, matrices not
        factorisable at y) a Newton failure."""
        if reason == "chart":
            self.stats.chart_rejections += 1
        elif reason == "reverse":
            self.stats.reverse_failures += 1
        else:
            self.stats.newton_failures += 1
        return x

    # -- compiled chain step -------------------------------------------------------------
    def _compiled_init(self, state: RodState):
        if self.proposal == "hinged-manifold":
            return self._hinged_init(state)
        from . import stepper

        n = self.rod.n_nodes
        m = self.free.size
        s0 = int(self.free[0]) if m else 0
        bx, by, en = self._compiled_buffers(state)
        # the friction buffer: constant (one row) or C at the current proposal (three rows,
        # rewritten by chain_step at each y)
        self._cfriction = np.ascontiguousarray(self.friction_band(state))
        if self.anchor_weights is None:
            self._anchor = np.zeros(n)
            self._anchor[0] = 1.0
        else:
            self._anchor = np.ascontiguousarray(self.anchor_weights)
        ok, lj, ls = stepper.factor_step_matrices(self._kmat, s0, self._cfriction, self.h,
                                                  self.kT, bx["jmat"], bx["jchol"], bx["schol"])
        _require_factors(ok)
        bx["scal"][:] = [self.potential(state, en), lj, ls]
        self._s0 = s0
        self._compiled_ready(state, bx, by)

    def _compiled_buffers(self, state: RodState, hinged: bool = False):
        """The compiled steps' buffers (:func:`_step_buffers`) with ``state``, its force,
        K_mat (self._kmat) and chain geometry in the current ones, and the drag array;
        returns (current, proposal, elastic energy)."""
        from . import kernel, stepper

        rod = self.rod
        n = rod.n_nodes
        bx = _step_buffers(n, self.free.size, hinged)
        by = _step_buffers(n, self.free.size, hinged)
        bx["x"][:] = state.positions
        bx["q"][:] = state.quaternions
        self._kmat = np.zeros((KL + 1, 6 * n))
        self._strains = np.zeros((rod.elements, 6))
        en = kernel.rod_force_kmat(bx["x"], bx["q"], rod.element_lengths, rod.stiffness,
                                   bx["f"], self._kmat, self._strains)
        stepper.chain_state(bx["x"], bx["q"], rod.element_lengths, *bx["geo"])
        self._drag = np.array([self.translational_drag, self.parallel_drag,
                               self.rotational_drag])
        return bx, by, en

    def _compiled_ready(self, state: RodState, bx, by):
        """Make the initialised buffers the compiled step's, at ``state``."""
        self._bufs = [bx, by]
        self._compiled_state = state
        self._out = np.zeros(1)

    def _compiled_draw(self, state: RodState):
        """The compiled step's start: buffers at ``state`` (initialised if it is not the
        current one), the step counted, the draws (standard normals, uniform variate);
        returns (current buffers, proposal buffers, normals, uniform)."""
        if getattr(self, "_compiled_state", None) is not state:
            self._compiled_init(state)
        bx, by = self._bufs
        self.stats.steps += 1
        xi = self.rng.standard_normal(self.free.size)
        return bx, by, xi, self.rng.random()

    def _chain_step_compiled(self, state: RodState) -> RodState:
        from . import stepper

        bx, by, xi, uniform = self._compiled_draw(state)
        rod = self.rod
        code = stepper.chain_step(
            bx["x"], bx["q"], rod.element_lengths, rod.stiffness, self._cfriction,
            self._node_lengths, self._drag, self.loads,
            self.h, self.kT, self._s0, xi, uniform, self._anchor, self.max_turn, bx["f"],
            bx["jchol"], bx["schol"], bx["geo"], bx["scal"], by["x"], by["q"], by["f"],
            by["jmat"], by["jchol"], by["schol"], by["geo"], by["scal"], self._kmat,
            self._strains, self._out)
        return self._compiled_outcome(code, state)

    def _compiled_outcome(self, code, state: RodState) -> RodState:
        """Count the compiled step's result ``code`` (1 accepted, 0 rejected, -1 a node
        turned beyond the bound, -2 no projection or a failed factorisation, -3 the reverse
        check failed) and return the new state (the proposal buffers become the current
        ones) or ``state``."""
        bx, by = self._bufs
        if code == -1:
            self.stats.chart_rejections += 1
        elif code == -2:
            self.stats.newton_failures += 1
        elif code == -3:
            self.stats.reverse_failures += 1
        elif len(self.stats.log_accept) < 100000:
            self.stats.log_accept.append(float(self._out[0]))
        if code == 1:
            self.stats.accepted += 1
            self._bufs = [by, bx]
            new = RodState(by["x"].copy(), by["q"].copy())
            self._compiled_state = new
            return new
        return state

    # -- compiled manifold step ------------------------------------------------------------
    def _hinged_init(self, state: RodState):
        from . import stepper

        rod = self.rod
        n = rod.n_nodes
        if self._manifold is None:
            self._manifold = HingedManifold(rod.element_lengths, state.positions[0],
                                            chord_weight=self.manifold_chord_weight,
                                            compiled=True, max_turn=self.max_turn)
        bx, by, en = self._compiled_buffers(state, hinged=True)
        self._free_index = np.ascontiguousarray(self.free, dtype=np.int64)
        # the friction in full band storage: the constant diagonal, or C(q) (three rows,
        # rewritten by hinged_step at each y)
        if self.anisotropic:
            self._cfriction = np.zeros((3, 6 * n))
            stepper.friction_band(bx["q"], self._node_lengths, self._drag, 0, self._cfriction)
        else:
            self._cfriction = np.ascontiguousarray(self.friction[None, :])
        ok, lj, ls = stepper.restricted_step_matrices(
            self._kmat, self._free_index, self._cfriction, self.h, self.kT, bx["jmat"],
            bx["jchol"], bx["schol"])
        _require_factors(ok)
        mf = self._manifold
        lg = stepper.hinged_tip_gradient(rod.element_lengths, bx["geo"][0], bx["geo"][1],
                                         bx["geo"][3], mf.b, bx["dc"], bx["gram"])
        if not np.isfinite(lg):
            raise ParameterError("the hinged start state has a singular G_B = dc B dc^T (no "
                                 "node turn moves the tip off the axis)")
        bx["scal"][:] = [self.potential(state, en), lj, ls, lg]
        self._compiled_ready(state, bx, by)

    def _hinged_step_compiled(self, state: RodState) -> RodState:
        """The compiled twin of :meth:`_manifold_step` (:func:`stepper.hinged_step`; same
        draws, same decisions)."""
        from . import stepper

        bx, by, xi, uniform = self._compiled_draw(state)
        rod = self.rod
        mf = self._manifold
        code = stepper.hinged_step(
            bx["x"], bx["q"], rod.element_lengths, rod.stiffness, self._cfriction,
            self._node_lengths, self._drag, self.loads, self.h, self.kT, self._free_index,
            xi, uniform, mf.max_turn, mf.b, mf.origin, mf.tolerance, mf.return_tolerance,
            mf.max_iterations,
            bx["f"], bx["jchol"], bx["schol"], bx["geo"], bx["dc"], bx["gram"], bx["scal"],
            by["x"], by["q"], by["f"], by["jmat"], by["jchol"], by["schol"], by["geo"],
            by["dc"], by["gram"], by["scal"], self._kmat, self._strains, self._out)
        return self._compiled_outcome(code, state)

    def run(self, state: RodState, steps: int, observe: Optional[Callable] = None,
            every: int = 1):
        """Take ``steps`` steps from ``state``; returns (final state, stacked
        ``observe(state)`` every ``every`` steps, or None)."""
        out = []
        s = state
        if self._runs_compiled:
            if getattr(self, "_compiled_state", None) is not s:
                self._compiled_init(s)
        elif self._cache is None or self._cache.state is not s:
            self._cache = self._evaluate(s)
        for i in range(steps):
            s = self.step()
            if observe is not None and (i + 1) % every == 0:
                out.append(observe(s))
        return s, (np.array(out) if observe is not None else None)

