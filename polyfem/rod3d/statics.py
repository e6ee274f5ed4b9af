"""Newton statics of a 3-D rod under dead nodal forces and moments, with load stepping.

Equilibrium: f(x) = lambda F on the free DOFs, with f the spatial internal force
(:meth:`Rod3D.internal_force`) and F fixed spatial forces (pN) and moments
(pN um) per node. Each Newton iteration solves K_s v = -(f - lambda F) with the
consistent spatial tangent and updates multiplicatively
(x -> x + u, q -> exp(theta) q). The load factor lambda goes from 0 to 1 in
``steps`` equal steps; a step whose Newton iteration fails is halved (at most
``max_halvings`` times) before the solve is declared failed.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Optional

import numpy as np
from scipy.linalg import solve_banded

from ..errors import ParameterError, check_integer
from .kernel import BANDWIDTH
from .rod import Rod3D, RodState, restrict_band

__all__ = ["StaticResult", "nodal_loads", "solve_static", "residual_scale"]

log = logging.getLogger(__name__)


@dataclass
class StaticResult:
    """Outcome of :func:`solve_static`."""

    state: RodState
    converged: bool
    load_factor: float
    newton_iterations: int
    residual: float
    message: str = ""


def nodal_loads(rod: Rod3D, node: int = -1, force=(0.0, 0.0, 0.0),
                moment=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Dead loads (n, 6): ``force`` (pN) and ``moment`` (pN um) at ``node`` (default tip)."""
    f = np.zeros((rod.n_nodes, 6))
    f[node, :3] = force
    f[node, 3:] = moment
    return f


def residual_scale(rod: Rod3D) -> np.ndarray:
    """Per-DOF force scale: EI/L^2 (pN) on translations, EI/L (pN um) on rotations."""
    ei = min(rod.bending_stiffnesses)
    s = np.empty(rod.n_dofs)
    s.reshape(-1, 6)[:, :3] = ei / rod.length ** 2
    s.reshape(-1, 6)[:, 3:] = ei / rod.length
    return s


def _newton(rod, state, load, free, scale, tol, max_iterations):
    for it in range(1, max_iterations + 1):
        _, f, ks, _ = rod.force_and_tangents(state)
        r = (f - load)[free]
        res = float(np.max(np.abs(r) / scale[free])) if r.size else 0.0
        if not np.isfinite(res):
            return state, False, it, res
        if res < tol:
            return state, True, it - 1, res
        a = restrict_band(ks, free, BANDWIDTH, BANDWIDTH)
        try:
            dv = solve_banded((BANDWIDTH, BANDWIDTH), a, -r)
        except (np.linalg.LinAlgError, ValueError):
            return state, False, it, res
        v = np.zeros(rod.n_dofs)
        v[free] = dv
        rot = v.reshape(-1, 6)[:, 3:]
        big = np.max(np.linalg.norm(rot, axis=1)) if rot.size else 0.0
        if big > 1.0:  # keep each rotation update below a radian (|Phi| < pi per element)
            v *= 1.0 / big
        state = state.incremented(v)
        vv = v.reshape(-1, 6)
        step = max(float(np.max(np.abs(vv[:, :3]))) / rod.length,
                   float(np.max(np.abs(vv[:, 3:]))))
        if step < 1e-13:  # at round-off: the residual cannot fall further
            _, f, _, _ = rod.force_and_tangents(state)
            r = (f - load)[free]
            return state, True, it, float(np.max(np.abs(r) / scale[free]))
    _, f, _, _ = rod.force_and_tangents(state)
    r = (f - load)[free]
    res = float(np.max(np.abs(r) / scale[free])) if r.size else 0.0
    return state, res < tol, max_iterations, res


def solve_static(rod: Rod3D, loads, state: Optional[RodState] = None, steps: int = 10,
                 tol: float = 1e-10, max_iterations: int = 30,
                 max_halvings: int = 8, initial_loads=None) -> StaticResult:
    """Equilibrium under the dead loads ``loads`` (n, 6), by Newton with load stepping.

    Parameters
    ----------
    rod : Rod3D
    loads : array_like (n, 6)
        Spatial forces (pN) and moments (pN um) per node (:func:`nodal_loads`).
    state : RodState, optional
        Start (default: the reference state), in equilibrium with ``initial_loads``
        (default zero); the load follows initial + lambda (loads - initial).
    steps : int
        Number of equal load steps.
    tol : float
        Convergence: max |residual| / :func:`residual_scale` < tol, or a Newton
        increment below 1e-13 (L on translations, rad on rotations): round-off.
    """
    load = np.asarray(loads, dtype=float).reshape(-1)
    if load.shape != (rod.n_dofs,):
        raise ParameterError(f"loads must have shape ({rod.n_nodes}, 6); got {np.shape(loads)}")
    steps = check_integer("steps", steps, low=1, high=100000)
    start = (np.zeros(rod.n_dofs) if initial_loads is None
             else np.asarray(initial_loads, dtype=float).reshape(-1))
    if start.shape != (rod.n_dofs,):
        raise ParameterError(f"initial_loads must have shape ({rod.n_nodes}, 6); "
                             f"got {np.shape(initial_loads)}")
    state = rod.reference_state() if state is None else state.copy()
    free = rod.free_dofs
    scale = residual_scale(rod)
    lam = 0.0
    dlam = 1.0 / steps
    total = 0
    halvings = 0
    res = 0.0
    while lam < 1.0 - 1e-14:
        target = min(1.0, lam + dlam)
        new, ok, it, res = _newton(rod, state, start + target * (load - start), free, scale,
                                   tol, max_iterations)
        total += it
        if ok:
            state, lam = new, target
            continue
        halvings += 1
        if halvings > max_halvings:
            msg = f"Newton failed at load factor {target:.4g} (residual {res:.3g})"
            log.warning(msg)
            return StaticResult(state, False, lam, total, res, msg)
        dlam *= 0.5
    return StaticResult(state, True, 1.0, total, res, "converged")
