"""Static equilibrium: Newton's method with load stepping and line search.

Solves f_int(q) = lambda F for conservative (dead) loads F, lambda stepped from
0 to 1, by minimising the potential Pi(q) = E(q) - lambda F.q on the free DOFs.
Each Newton direction solves K dq = -(f_int - lambda F) (banded LU, so
indefinite tangents past a bifurcation are allowed); a backtracking line
search on |residual| and Pi globalises it. A load step that fails is halved;
when the increment falls below ``min_increment`` a
:class:`~polyfem.errors.ConvergenceError` is raised (never a silent wrong answer).

Units: forces pN, moments pN um, positions um, rotations rad.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import List, Optional

import numpy as np
from scipy.linalg import solve_banded

from .beam import Filament
from .errors import ConvergenceError, ParameterError, check_integer, check_real
from .geometry import ROTATION, X, Y

__all__ = ["StaticResult", "solve_static", "tip_load_vector"]


@dataclass
class StaticResult:
    """Outcome of :func:`solve_static`.

    Attributes
    ----------
    state : (3(N+1),) DOF vector at equilibrium (um, um, rad).
    converged : bool
    load_factors : accepted load factors, ending at 1.
    iterations : Newton iterations per accepted load step.
    residual_history : residual norms (pN) of the Newton iterations of the last load step.
    correction_history : max-norms of the Newton corrections (um or rad) of that step;
        near the solution each is ~ C times the square of the previous one.
    message : str
    """

    state: np.ndarray
    converged: bool
    load_factors: List[float] = field(default_factory=list)
    iterations: List[int] = field(default_factory=list)
    residual_history: List[float] = field(default_factory=list)
    correction_history: List[float] = field(default_factory=list)
    message: str = ""

    @property
    def tip_position(self) -> np.ndarray:
        """(x, y) of the last node, um."""
        return self.state[-3:-1].copy()

    @property
    def tip_rotation(self) -> float:
        """Section rotation of the last node, rad."""
        return float(self.state[-1])


def tip_load_vector(filament: Filament, tip_force=(0.0, 0.0), tip_moment=0.0) -> np.ndarray:
    """Global load vector of a dead tip force (pN) and tip moment (pN um)."""
    f = np.zeros(filament.n_dofs)
    fx, fy = tip_force
    f[-3 + X] = check_real("loads.tip_force[0]", fx, unit="pN")
    f[-3 + Y] = check_real("loads.tip_force[1]", fy, unit="pN")
    f[-3 + ROTATION] = check_real("loads.tip_moment", tip_moment, unit="pN um")
    return f


def _banded_general(band, free):
    """Symmetric lower band (6, n) restricted to free DOFs -> solve_banded form."""
    from .beam import band_to_dense

    k = band_to_dense(band)[np.ix_(free, free)]
    n = k.shape[0]
    w = 5 + 3  # removing fixed DOFs never widens the band beyond the element span
    ab = np.zeros((2 * w + 1, n))
    for d in range(-w, w + 1):
        if d >= 0:
            ab[w - d, d:] = np.diagonal(k, d)
        else:
            ab[w - d, :n + d] = np.diagonal(k, d)
    return ab, w


def solve_static(filament: Filament, loads: Optional[np.ndarray] = None, *, tip_force=(0.0, 0.0),
                 tip_moment=0.0, initial_state: Optional[np.ndarray] = None,
                 load_steps: int = 10, tolerance: float = 1e-10, step_tolerance: float = 1e-9,
                 max_iterations: int = 40, min_increment: float = 1e-6,
                 max_load_steps: int = 1000) -> StaticResult:
    """Equilibrium of ``filament`` under dead loads.

    Parameters
    ----------
    filament : Filament
        Must be statically determinate under its boundary conditions (no free
        rigid-body mode), otherwise the tangent is singular and this raises.
    loads : array, optional
        Global load vector (pN, pN um) laid out like the DOFs; default built
        from ``tip_force`` (Fx, Fy; pN) and ``tip_moment`` (pN um).
    initial_state : array, optional
        Start (default: straight reference). Fixed DOFs keep its values.
    load_steps : int
        Initial number of equal load increments (halved adaptively on failure).
    tolerance, step_tolerance : float
        Converged when |R_free| <= tolerance * max(|F|, EI/L^2) (pN), or when
        the Newton correction is below step_tolerance * L (the residual of a
        stiff axial chain bottoms out at round-off, EA * 1e-16 * L/l0).
    max_iterations : int
        Bound on the Newton iterations of one attempt at a load step (each
        attempt runs at most twice this: full steps, then with line search;
        a line search halves the step at most 40 times).
    min_increment : float
        Smallest load-factor increment: a step that fails at this size is an
        error, and accepted steps never shrink the increment below it.
    max_load_steps : int
        Bound on the load-step attempts, accepted and rejected together, so
        that the solve ends (converged or with an error) after at most
        ``max_load_steps * 2 * max_iterations`` tangent solves.

    Returns
    -------
    StaticResult

    Raises
    ------
    ConvergenceError
        If a load increment below ``min_increment`` still fails, or after
        ``max_load_steps`` attempts (the message names the bound reached).
    """
    check_integer("load_steps", load_steps, low=1, high=100000)
    check_real("tolerance", tolerance, low=0.0, low_open=True)
    check_integer("max_iterations", max_iterations, low=1, high=10000)
    check_integer("max_load_steps", max_load_steps, low=1, high=10**7)
    check_real("min_increment", min_increment, low=0.0, high=1.0, low_open=True)
    F = tip_load_vector(filament, tip_force, tip_moment) if loads is None else np.asarray(loads, float)
    if F.shape != (filament.n_dofs,):
        raise ParameterError(f"loads must have shape ({filament.n_dofs},); got {F.shape}")
    q = filament.reference_state() if initial_state is None else np.array(initial_state, float)
    free = filament.free_mask
    L = filament.length
    force_scale = max(np.abs(F).max(), filament.bending_stiffness / L ** 2)

    lam = 0.0
    dlam = 1.0 / load_steps
    result = StaticResult(state=q.copy(), converged=False)
    attempts = 0
    while lam < 1.0 - 1e-14:
        if attempts >= max_load_steps:
            raise ConvergenceError(
                f"static solve did not converge: max_load_steps = {max_load_steps} load-step "
                f"attempts reached at load factor {lam:.6g} (increment {dlam:.3g}, "
                f"{len(result.load_factors)} accepted); raise max_load_steps or check the "
                "element and the loads", load_factor=lam, attempts=attempts)
        attempts += 1
        target = min(1.0, lam + dlam)
        ok, q_new, its, hist, corr = _newton(filament, q, target * F, free, tolerance,
                                             step_tolerance, force_scale, L, max_iterations)
        if ok:
            q, lam = q_new, target
            result.load_factors.append(lam)
            result.iterations.append(its)
            result.residual_history = hist
            result.correction_history = corr
            if its < 6:
                dlam = dlam * 1.5
            elif its > 15:
                # never below min_increment: halving on every slow success would
                # approach lambda = 1 geometrically and never reach it
                dlam = max(dlam * 0.5, min_increment)
        else:
            dlam *= 0.5
            if dlam < min_increment:
                raise ConvergenceError(
                    f"static solve did not converge: load factor stuck at {lam:.6g} "
                    f"(increment {dlam:.3g} < min_increment {min_increment:.3g}); last residual "
                    f"{hist[-1] if hist else float('nan'):.3g} pN",
                    load_factor=lam, residual_history=hist)
    result.state = q
    result.converged = True
    result.message = f"converged in {len(result.load_factors)} load steps"
    return result


def _newton(filament, q0, F, free, tol, step_tol, force_scale, L, max_iterations):
    """Newton iteration with a watchdog: full steps first (quadratic convergence
    from a good start, even though a linear update of positions under finite
    rotation stretches the stiff axial springs to second order and would make
    any monotone merit reject it); if the full-step sequence stalls, diverges or
    produces non-finite values, restart from q0 with a backtracking line search."""
    ok, q, its, hist, corr = _newton_iterations(filament, q0, F, free, tol, step_tol, force_scale,
                                                L, max_iterations, line_search=False)
    if ok:
        return ok, q, its, hist, corr
    ok, q, its2, hist2, corr2 = _newton_iterations(filament, q0, F, free, tol, step_tol,
                                                   force_scale, L, max_iterations, line_search=True)
    return ok, q, its + its2, hist2, corr2


def _newton_iterations(filament, q0, F, free, tol, step_tol, force_scale, L, max_iterations,
                       line_search):
    q = q0.copy()
    hist = []
    corr = []
    for it in range(1, max_iterations + 1):
        e, f, band = filament.force_and_tangent_band(q)
        r = (f - F)[free]
        rn = float(np.linalg.norm(r))
        hist.append(rn)
        if not np.isfinite(rn) or (not line_search and len(hist) > 3 and rn > 1e8 * hist[0]):
            return False, q, it, hist, corr
        if rn <= tol * force_scale:
            return True, q, it, hist, corr
        ab, w = _banded_general(band, free)
        try:
            dq = solve_banded((w, w), ab, -r)
        except (np.linalg.LinAlgError, ValueError):
            return False, q, it, hist, corr
        if not np.all(np.isfinite(dq)):
            return False, q, it, hist, corr
        corr.append(float(np.abs(dq).max()))
        if np.abs(dq).max() <= step_tol * L:
            q = q.copy()
            q[free] += dq
            return True, q, it, hist, corr
        if not line_search:
            q = q.copy()
            q[free] += dq
            continue
        # backtracking on the residual norm or the potential (robust for indefinite tangents)
        pi0 = e - F @ q
        alpha = 1.0
        for _ in range(40):
            qt = q.copy()
            qt[free] += alpha * dq
            ft = filament.internal_force(qt)
            rt = np.linalg.norm((ft - F)[free])
            pit = filament.energy(qt) - F @ qt
            if np.isfinite(rt) and (rt < (1 - 1e-4 * alpha) * rn or pit < pi0
                                    or rt <= tol * force_scale):
                break
            alpha *= 0.5
        else:
            return False, q, it, hist, corr
        q = qt
    return False, q, max_iterations, hist, corr
