"""Compiled implicit theta-method stepping of the overdamped filament.

One step of length h from q0 (docs/model.md, THEORY.md section 6):

    C (q - q0) = -h [theta f(q) + (1 - theta) f(q0)] + h F + xi

with f the internal force, F dead loads and xi the thermal impulse,

    xi = sqrt(2 kT h) S z  +  [discrete-FDT term]  sqrt((2 theta - 1) kT) h sum_e sqrt(l0) B_e^T L_e z_e

where S S^T = C (drag), z, z_e standard normals, B_e the element strain
gradients and L_e L_e^T = D_e the section tangent at q0. The first term is the
usual fluctuation-dissipation noise 2 kT C h; the optional second term makes
the *discrete* scheme's stationary covariance exactly kT K^-1 for linear
modes at every h and theta (derivation in docs/model.md): without it a mode
with rate lambda is cooled by 1/(1 + (theta - 1/2) lambda h).

The step solves grad Pi(q) = 0 for the incremental potential
Pi(q) = (q - q0)^T C (q - q0)/2 + h theta E(q) + c^T q,
c = h (1 - theta) f(q0) - h F - xi. Every Newton update is taken along the
element strains (:func:`_curvilinear_update`), which removes the spurious
second-order axial stretch of a straight update under rotation: this is what
makes Newton converge in 3-5 iterations also at chi = 6. Strategy: plain Newton (tangent
C + h theta K, banded Cholesky) for up to ``max_full`` iterations; if that
fails (indefinite tangent, non-finite values, a wild or non-converging
sequence) the step restarts with Newton safeguarded by a Levenberg shift
(added until the Cholesky succeeds) and Armijo backtracking on Pi. If that
fails too, the step is split in two halves whose Wiener increments are drawn
from the Brownian bridge conditioned on the original increment, so the
noise path is kept (redrawing would discard the large kicks and cool the
filament); halves are split again up to ``max_depth`` levels (h / 2^max_depth).

The thermal impulses and the discrete-FDT stress noise are in
:mod:`polyfem.kernels.noise`, the anisotropic drag about the nodal directors in
:mod:`polyfem.kernels.drag` (both re-exported here for the Metropolis kernels).

The constant arrays and settings of a model reach the kernel as one
:class:`StepperConfig` (a named tuple, built by :func:`stepper_config`) and the
law's compiled response; a call adds only the state, the noise, dt and what to
record.

Counters per realization: indexed by the C_* constants, named in
:data:`COUNTER_NAMES`.
"""
from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit, prange

from .banded import cholesky_block3 as cholesky
from .banded import cholesky_solve_block3 as cholesky_solve
from .banded import identity_rows, symmetric_matvec
from .drag import _anisotropic_drag
from .element import (
    beam_energy,
    beam_force,
    beam_force_tangent_cs,
    beam_force_tangent_offset,
    mean_rotation_trig,
    stress_offset_energy,
)
from .fixman import fixman_force, fixman_work
from .noise import _anisotropic_impulse, _fdt_impulse, _fdt_stress_offset, _impulse, _unit_impulse
from .rng import fill_normals
from .trig import cos_sin

__all__ = ["COUNTER_NAMES", "N_COUNTERS", "STATUS_OK", "STATUS_FAILED", "StepperConfig",
           "stepper_config", "run_block", "run_block_parallel",
           # moved to .noise and .drag; kept here for the Metropolis kernels
           "_anisotropic_drag", "_anisotropic_impulse", "_fdt_impulse", "_impulse"]

#: counters per realization, cumulative: steps done, Newton iterations (all
#: attempts), rejected solves (each failed attempt), bridge splits, deepest split
#: level reached, solves that needed the safeguarded Newton, the index of the step
#: that failed (-1 if none)
COUNTER_NAMES = ("steps", "newton_iterations", "rejected_solves", "splits", "max_split_depth",
                 "safeguarded_solves", "failed_step_index")
N_COUNTERS = len(COUNTER_NAMES)
C_STEPS, C_NEWTON, C_REJECTED, C_SPLITS, C_MAX_DEPTH, C_SAFE, C_FAILED = range(N_COUNTERS)
STATUS_OK = 0
STATUS_FAILED = 1

#: What the kernel needs of a model, constant over its runs (numba sees a
#: heterogeneous named tuple; the fields are read into locals once per block). The
#: law's compiled response travels beside it, not in it: with a first-class function
#: inside, numba's dispatcher would type the whole tuple in Python on every call.
#:
#: theta, kT (pN um); fext (n,) dead loads; cband (6, n) lower band of the
#: drag; sband (4, n) lower band noise factor and efac (nel, 6, m) element
#: noise factors with S S^T + sum_e G_e G_e^T = C; aniso (nel, 2)
#: [zeta_par, zeta_perp] per element for anisotropic friction (then cband and
#: sband hold only the constant, non-translational part and the translational
#: drag is rebuilt from the state at the start of every step) or shape (0, 2);
#: free (n,) boolean; l0 (nel,) element lengths; params (nel, p) the law's
#: table, measure the mode code (:data:`polyfem.kernels.element.MODE_FAST` ...);
#: fdt (bool) and fdt_channels (3,) the discrete-FDT correction and its strain
#: channels (axial, shear, bending: 1 or 0); pos_tol, rot_tol the
#: Newton tolerances (um, rad); pos_limit (um) the scale of a wild update;
#: max_full, max_safe the plain and safeguarded Newton iteration limits;
#: max_depth the deepest bridge split; fixman (bool) and fixman_cinv (n,) the Fixman
#: force of the frozen axial and shear strains (:mod:`polyfem.kernels.fixman`; the mean
#: of its values at the start and at the end of the step, which a first solve with the
#: start value predicts) and the inverse lumped drag per DOF it is built with (0 on
#: fixed DOFs).
StepperConfig = namedtuple("StepperConfig", [
    "theta", "kT", "fext", "cband", "sband", "efac", "aniso", "free", "l0", "params",
    "measure", "fdt", "fdt_channels", "pos_tol", "rot_tol", "pos_limit",
    "max_full", "max_safe", "max_depth", "fixman", "fixman_cinv"])


def stepper_config(*, theta, kT, loads, drag_band, noise_band, element_factors, anisotropy,
                   free, element_lengths, params, measure, fdt, fdt_channels,
                   position_tolerance, rotation_tolerance, position_limit, max_newton,
                   max_safeguarded, max_splits, fixman=False,
                   fixman_cinv=None) -> StepperConfig:
    """The :class:`StepperConfig` of a model, every field of the type the kernel is
    compiled for (contiguous float64 arrays, a boolean mask, Python scalars), so that
    every model shares one compiled (and cached) kernel. Arguments in the order and
    units of :class:`StepperConfig`: ``position_tolerance`` and ``position_limit``
    in um (already scaled by the element length)."""
    def f64(a):
        return np.ascontiguousarray(a, dtype=np.float64)

    return StepperConfig(
        theta=float(theta), kT=float(kT), fext=f64(loads), cband=f64(drag_band),
        sband=f64(noise_band), efac=f64(element_factors), aniso=f64(anisotropy),
        free=np.ascontiguousarray(free, dtype=np.bool_), l0=f64(element_lengths),
        params=f64(params), measure=int(measure), fdt=bool(fdt),
        fdt_channels=f64(fdt_channels), pos_tol=float(position_tolerance),
        rot_tol=float(rotation_tolerance), pos_limit=float(position_limit),
        max_full=int(max_newton), max_safe=int(max_safeguarded), max_depth=int(max_splits),
        fixman=bool(fixman),
        fixman_cinv=f64(np.zeros(len(free)) if fixman_cinv is None else fixman_cinv))


@njit(cache=True, nogil=True)
def _scaled_norm(dq, free, pos_tol, rot_tol):
    """max_i |dq_i| / tol_i over free DOFs (NaN-propagating)."""
    n = dq.shape[0]
    m = 0.0
    for i in range(n):
        if free[i]:
            tol = rot_tol if (i % 3) == 2 else pos_tol
            v = abs(dq[i]) / tol
            if not (v <= m):
                m = v
    return m


@njit(cache=True, nogil=True)
def _converged(dq, free, pos_tol, rot_tol):
    return _scaled_norm(dq, free, pos_tol, rot_tol) <= 1.0


@njit(cache=True, nogil=True)
def _too_wild(dq, free, pos_limit, rot_limit):
    n = dq.shape[0]
    for i in range(n):
        if free[i]:
            lim = rot_limit if (i % 3) == 2 else pos_limit
            if not (abs(dq[i]) <= lim):
                return True
    return False


@njit(cache=True, nogil=True)
def _build_system(q, q0, cvec, cband, kband, f, h, theta, free, r, hband, tmpa):
    """Residual r = C (q - q0) + h theta f + c and H = C + h theta K, with
    fixed DOFs turned into identity rows/columns (and zero residual)."""
    n = q.shape[0]
    w1 = cband.shape[0]
    ht = h * theta
    for k in range(w1):
        for j in range(n):
            hband[k, j] = cband[k, j] + ht * kband[k, j]
    for i in range(n):
        tmpa[i] = q[i] - q0[i]
    symmetric_matvec(cband, tmpa, r)
    for i in range(n):
        if free[i]:
            r[i] = r[i] + ht * f[i] + cvec[i]
        else:
            r[i] = 0.0
    identity_rows(hband, free)


@njit(cache=True, nogil=True)
def _merit(q, q0, cvec, cband, h, theta, free, l0, params, response, measure, work, tmpa, tmpb,
           offset):
    n = q.shape[0]
    for i in range(n):
        tmpa[i] = q[i] - q0[i] if free[i] else 0.0
    symmetric_matvec(cband, tmpa, tmpb)
    pi = 0.0
    for i in range(n):
        if free[i]:
            pi += 0.5 * tmpa[i] * tmpb[i] + cvec[i] * q[i]
    energy = beam_energy(q, l0, params, response, measure, work)
    if offset.shape[0] > 0:
        energy += stress_offset_energy(q, l0, measure, offset, work)
    return pi + h * theta * energy


@njit(cache=True, nogil=True)
def _curvilinear_update(q, dq, alpha, l0, free, out, cpb, spb, cout, sout):
    """out = the Newton update q + alpha dq taken along the element strains.

    A straight update of node positions under a finite rotation stretches the
    very stiff axial springs to second order (|dpsi|^2/2), which makes Newton
    crawl or diverge when EA >> k_s G A (chi = 6). Instead, each element's
    chord components in its section frame, a_e = Delta_e . t(psibar_e)/l0 and
    b_e = Delta_e . n(psibar_e)/l0, take their *linearised* increments, and the
    chain is rebuilt from node 0:
        r_{e+1} = r_e + l0 R(psibar_e + alpha dpsibar_e) (a_e + alpha da_e, b_e + alpha db_e).
    This agrees with q + alpha dq to first order (same Newton direction, same
    descent slope), so quadratic convergence is kept, but the strains move
    linearly. Fixed DOFs other than node 0's are then restored (an O(dq^2)
    perturbation the next iteration removes).
    cpb, spb: cos/sin of psibar at q (in); cout, sout: at the update (out).
    """
    n = q.shape[0]
    nel = l0.shape[0]
    for i in range(0, n, 3):
        out[i + 2] = q[i + 2] + alpha * dq[i + 2]
    out[0] = q[0] + alpha * dq[0]
    out[1] = q[1] + alpha * dq[1]
    for e in range(nel):
        i0 = 3 * e
        dx = q[i0 + 3] - q[i0]
        dy = q[i0 + 4] - q[i0 + 1]
        ddx = dq[i0 + 3] - dq[i0]
        ddy = dq[i0 + 4] - dq[i0 + 1]
        pb = 0.5 * (q[i0 + 2] + q[i0 + 5])
        dpb = 0.5 * (dq[i0 + 2] + dq[i0 + 5])
        c = cpb[e]
        s = spb[e]
        inv = 1.0 / l0[e]
        a = (dx * c + dy * s) * inv
        b = (-dx * s + dy * c) * inv
        da = (ddx * c + ddy * s) * inv + b * dpb
        db = (-ddx * s + ddy * c) * inv - a * dpb
        an = a + alpha * da
        bn = b + alpha * db
        pn = pb + alpha * dpb
        cn, sn = cos_sin(pn)
        cout[e] = cn
        sout[e] = sn
        out[i0 + 3] = out[i0] + l0[e] * (an * cn - bn * sn)
        out[i0 + 4] = out[i0 + 1] + l0[e] * (an * sn + bn * cn)
    _hold_far_end_by_rotation(q, dq, alpha, free, out, cout, sout)
    for i in range(n):
        if not free[i]:
            out[i] = q[i] + alpha * dq[i]


@njit(cache=True, nogil=True)
def _hold_far_end_by_rotation(q, dq, alpha, free, out, cout, sout):
    """Hinged ends (one position component of the last node held, rotations and interior
    nodes free; node 0 stays where the rebuild put it): turn the rebuilt chain ``out``
    rigidly about node 0, rotations and cos/sin of psibar included, so that the held
    component lands on q + alpha dq. A rigid
    rotation leaves every strain unchanged, so the O(dq^2) mismatch of the rebuilt chain at
    the held end is not put into the last element's axial or shear strain (where EA or
    k_sGA made the next Newton iterate diverge for flexible chains); the turn is O(dq^2),
    so the update still agrees with q + alpha dq to first order. Any other pattern of
    fixed DOFs: nothing."""
    n = q.shape[0]
    last = n - 3
    if (free[last] and free[last + 1]) or not (free[last] or free[last + 1]):
        return
    for i in range(3, last):
        if not free[i]:
            return
    if not free[2] or not free[last + 2]:
        return
    comp = 1 if not free[last + 1] else 0
    target = q[last + comp] + alpha * dq[last + comp]
    x0 = out[0]
    y0 = out[1]
    dx = out[last] - x0
    dy = out[last + 1] - y0
    r = math.sqrt(dx * dx + dy * dy)
    if comp == 1:
        ratio = (target - y0) / r if r > 0.0 else 2.0
        if abs(ratio) >= 1.0:
            return
        phi = math.atan2(dy, dx)
        # the turn closest to zero that puts the far end's y on the target
        d1 = math.asin(ratio) - phi
        d2 = math.pi - math.asin(ratio) - phi
    else:
        ratio = (target - x0) / r if r > 0.0 else 2.0
        if abs(ratio) >= 1.0:
            return
        phi = math.atan2(dy, dx)
        d1 = math.acos(ratio) - phi
        d2 = -math.acos(ratio) - phi
    d1 = math.atan2(math.sin(d1), math.cos(d1))
    d2 = math.atan2(math.sin(d2), math.cos(d2))
    delta = d1 if abs(d1) <= abs(d2) else d2
    if delta == 0.0 or abs(delta) > 0.5:
        return
    c = math.cos(delta)
    s = math.sin(delta)
    for i in range(3, n, 3):
        px = out[i] - x0
        py = out[i + 1] - y0
        out[i] = x0 + c * px - s * py
        out[i + 1] = y0 + s * px + c * py
    for i in range(2, n, 3):
        out[i] += delta
    for e in range(cout.shape[0]):
        ce = cout[e]
        se = sout[e]
        cout[e] = ce * c - se * s
        sout[e] = se * c + ce * s


@njit(cache=True, nogil=True)
def _rest_strain_predictor(q0, c0, s0, l0, free, offset, out, cout, sout):
    """out = q0 with the axial strain of every element, and the shear strain of every
    shear-stiff one, set to the shifted rest values offset[:, 3], offset[:, 4] (NaN keeps
    the strain), the rotations kept and the chain rebuilt from node 0; a held position of
    the last node (hinged ends) is met by turning the rebuilt chain about node 0
    (:func:`_hold_far_end_by_rotation`; cout, sout: cos/sin of psibar at ``out``), a
    mismatch left is spread linearly over the nodes, and every fixed DOF keeps its value
    (the Newton iteration removes any mismatch left). It is the stiff limit (lambda h >> 1)
    of those channels' response to their stress offsets: starting there, the net axial
    and shear forces of the first Newton iterate are small, so its geometric stiffness
    stays that of the slow modes (docs/model.md section 5 has the iteration counts with
    and without it). c0, s0: cos/sin of psibar at q0."""
    n = q0.shape[0]
    nel = l0.shape[0]
    for i in range(0, n, 3):
        out[i + 2] = q0[i + 2]
    out[0] = q0[0]
    out[1] = q0[1]
    for e in range(nel):
        i0 = 3 * e
        c = c0[e]
        s = s0[e]
        inv = 1.0 / l0[e]
        dx = q0[i0 + 3] - q0[i0]
        dy = q0[i0 + 4] - q0[i0 + 1]
        a = (dx * c + dy * s) * inv
        b = (-dx * s + dy * c) * inv
        if not math.isnan(offset[e, 3]):
            a = 1.0 + offset[e, 3]
        if not math.isnan(offset[e, 4]):
            b = offset[e, 4]
        out[i0 + 3] = out[i0] + l0[e] * (a * c - b * s)
        out[i0 + 4] = out[i0 + 1] + l0[e] * (a * s + b * c)
    # a held end position (hinged ends): turn the rebuilt chain about node 0 onto it (no
    # strain changes); any other held position: spread the mismatch linearly along the
    # nodes instead of leaving it all in the last element
    for e in range(nel):
        cout[e] = c0[e]
        sout[e] = s0[e]
    _hold_far_end_by_rotation(q0, q0, 0.0, free, out, cout, sout)
    last = n - 3
    for comp in range(2):
        if not free[last + comp]:
            miss = out[last + comp] - q0[last + comp]
            for i in range(1, nel + 1):
                out[3 * i + comp] -= miss * i / nel
    for i in range(n):
        if not free[i]:
            out[i] = q0[i]


@njit(cache=True, nogil=True)
def _solve_step(q0, fq0, xi, h, theta, fext, cband, free, l0, params, response, measure,
                pos_tol, rot_tol, pos_limit, max_full, max_safe, need_force,
                q, fq, ws, kband, hband, work, c0, s0, cq, sq, ct, st, offset, warm):
    """One implicit step; returns (ok, iterations, used_safeguard). On success q
    holds the new state and (if need_force) fq = f(q), without the offsets. c0, s0:
    cos/sin of the elements' psibar at q0 (in); cq, sq: at the returned q (out); ct,
    st: scratch; offset (nel, 5) the step's stress offsets and rest-strain shifts
    (:func:`polyfem.kernels.noise._fdt_stress_offset`), or (0, 5) for none; with
    offsets, plain Newton starts from the predictor :func:`_rest_strain_predictor`.
    warm: plain Newton starts from q (cq, sq its cos/sin) as given instead, e.g. the
    solution of the same step with slightly different loads (the Fixman force's second
    solve); the safeguarded iteration still starts from q0."""
    n = q0.shape[0]
    cvec = ws[0]
    r = ws[1]
    dq = ws[2]
    qt = ws[3]
    ftmp = ws[4]
    tmpa = ws[5]
    tmpb = ws[6]
    for i in range(n):
        cvec[i] = h * (1.0 - theta) * fq0[i] - h * fext[i] - xi[i]
    iterations = 0
    nel = l0.shape[0]
    # phase 1: plain Newton from q0 (or from the offsets' predictor, or warm from q)
    if not warm and offset.shape[0] > 0:
        _rest_strain_predictor(q0, c0, s0, l0, free, offset, q, cq, sq)
    elif not warm:
        for i in range(n):
            q[i] = q0[i]
        for e in range(nel):
            cq[e] = c0[e]
            sq[e] = s0[e]
    ok = False
    previous = np.inf
    for it in range(max_full):
        if offset.shape[0] > 0:
            beam_force_tangent_offset(q, cq, sq, l0, params, response, measure, offset, ftmp,
                                      kband, work)
        else:
            beam_force_tangent_cs(q, cq, sq, l0, params, response, measure, ftmp, kband, work)
        _build_system(q, q0, cvec, cband, kband, ftmp, h, theta, free, r, hband, tmpa)
        iterations += 1
        if not cholesky(hband):
            break
        for i in range(n):
            dq[i] = -r[i]
        cholesky_solve(hband, dq)
        finite = True
        for i in range(n):
            if not math.isfinite(dq[i]):
                finite = False
        if not finite or _too_wild(dq, free, 2.0 * pos_limit, 3.0):
            break
        norm = _scaled_norm(dq, free, pos_tol, rot_tol)
        if it >= 2 and norm > 2.0 * previous:
            break  # diverging: leave it to the safeguarded iteration
        _curvilinear_update(q, dq, 1.0, l0, free, qt, cq, sq, ct, st)
        for i in range(n):
            q[i] = qt[i]
        for e in range(nel):
            cq[e] = ct[e]
            sq[e] = st[e]
        # converged; or quadratic convergence predicts the next correction
        # (~ norm^3 / previous^2) below a tenth of the tolerance, so the
        # tangent evaluation that would only confirm it is skipped; or stalled
        # at the round-off floor just above the tolerance
        if (norm <= 1.0 or (it >= 1 and norm * norm * norm <= 0.1 * previous * previous)
                or (norm <= 1e3 and norm >= 0.5 * previous)):
            ok = True
            break
        previous = norm
    used_safe = False
    if not ok:
        # phase 2: safeguarded Newton (Levenberg shift + Armijo on Pi) from q0
        used_safe = True
        for i in range(n):
            q[i] = q0[i]
        for e in range(nel):
            cq[e] = c0[e]
            sq[e] = s0[e]
        pi = _merit(q, q0, cvec, cband, h, theta, free, l0, params, response, measure, work,
                    tmpa, tmpb, offset)
        for it in range(max_safe):
            if offset.shape[0] > 0:
                beam_force_tangent_offset(q, cq, sq, l0, params, response, measure, offset,
                                          ftmp, kband, work)
            else:
                beam_force_tangent_cs(q, cq, sq, l0, params, response, measure, ftmp, kband,
                                      work)
            _build_system(q, q0, cvec, cband, kband, ftmp, h, theta, free, r, hband, tmpa)
            iterations += 1
            mu = 0.0
            factored = False
            for attempt in range(30):
                if attempt > 0:
                    # rebuild H and shift its free diagonal by mu * |H_ii|
                    _build_system(q, q0, cvec, cband, kband, ftmp, h, theta, free, r, hband, tmpa)
                    for i in range(n):
                        if free[i]:
                            hband[0, i] += mu * (abs(hband[0, i]) + 1e-300)
                if cholesky(hband):
                    factored = True
                    break
                mu = 1e-8 if mu == 0.0 else mu * 10.0
            if not factored:
                break
            for i in range(n):
                dq[i] = -r[i]
            cholesky_solve(hband, dq)
            slope = 0.0
            for i in range(n):
                slope += r[i] * dq[i]
            if not math.isfinite(slope) or slope >= 0.0:
                break
            alpha = 1.0
            accepted = False
            for ls in range(40):
                _curvilinear_update(q, dq, alpha, l0, free, qt, cq, sq, ct, st)
                pit = _merit(qt, q0, cvec, cband, h, theta, free, l0, params, response, measure,
                             work, tmpa, tmpb, offset)
                if math.isfinite(pit) and pit <= pi + 1e-4 * alpha * slope:
                    accepted = True
                    break
                alpha *= 0.5
            if not accepted:
                # at round-off the merit cannot resolve the decrease: accept a converged step
                if mu == 0.0 and _converged(dq, free, pos_tol, rot_tol):
                    _curvilinear_update(q, dq, 1.0, l0, free, qt, cq, sq, ct, st)
                    for i in range(n):
                        q[i] = qt[i]
                    for e in range(nel):
                        cq[e] = ct[e]
                        sq[e] = st[e]
                    ok = True
                break
            for i in range(n):
                q[i] = qt[i]
            for e in range(nel):
                cq[e] = ct[e]
                sq[e] = st[e]
            pi = pit
            if alpha == 1.0 and mu == 0.0 and _converged(dq, free, pos_tol, rot_tol):
                ok = True
                break
    if ok:
        for i in range(n):
            if not math.isfinite(q[i]):
                ok = False
    if ok and need_force:
        beam_force(q, l0, params, response, measure, fq, work)
    return ok, iterations, used_safe


@njit(cache=True, nogil=True)
def _run_one(b, config, response, q, fq, bridge_state, counters, noise, dt, record_every,
             record_dofs, records, status):
    """Advance realization b of the block by ``noise.shape[1]`` steps of length dt.

    config: the model's :class:`StepperConfig`; response: its law's compiled response
    (:func:`polyfem.material.response_function`). Arrays (B = batch): q, fq (B, n)
    in/out; bridge_state (B,) uint64 in/out; counters (B, N_COUNTERS) int64 in/out
    (indices C_*); noise (B, steps, width) standard normals in the layout of
    :mod:`polyfem.dynamics.noise`, per step [n normals for S | nel m for the G_e |
    3 nel for the FDT term if config.fdt]; record_every (0: none) and record_dofs
    (int64) what to record; records (B, steps // record_every, len(record_dofs))
    out; status (B,) out.
    """
    theta = config.theta
    kT = config.kT
    fext = config.fext
    cband = config.cband
    sband = config.sband
    efac = config.efac
    aniso = config.aniso
    free = config.free
    l0 = config.l0
    params = config.params
    measure = config.measure
    fdt = config.fdt
    fdt_channels = config.fdt_channels
    pos_tol = config.pos_tol
    rot_tol = config.rot_tol
    pos_limit = config.pos_limit
    max_full = config.max_full
    max_safe = config.max_safe
    max_depth = config.max_depth
    fixman = config.fixman
    fixman_cinv = config.fixman_cinv
    n = q.shape[1]
    nsteps = noise.shape[1]
    nel = l0.shape[0]
    nrec_dofs = record_dofs.shape[0]
    need_force = theta < 1.0
    work = (np.zeros(12), np.zeros(3), np.zeros(3), np.zeros((3, 3)), np.zeros((3, 6)),
            np.zeros(6), np.zeros(4), np.zeros((4, 4)))
    ws = np.zeros((7, n))
    kband = np.zeros((6, n))
    hband = np.zeros((6, n))
    qn = np.zeros(n)
    fn = np.zeros(n)
    xi = np.zeros(n)
    tmp = np.zeros(n)
    nth = n + nel * efac.shape[2]  # normals of one thermal impulse
    zb = np.zeros(max(nth, 3 * nel))
    grad = np.zeros((3, 6))
    stiff = np.zeros((3, 3))
    stack_xi = np.zeros((max_depth + 2, n))
    stack_h = np.zeros(max_depth + 2)
    stack_d = np.zeros(max_depth + 2, dtype=np.int64)
    st = np.zeros(1, dtype=np.uint64)
    anisotropic = aniso.shape[0] > 0
    cstep = cband.copy()
    nodefac = np.zeros((n // 3, 3))
    cpb = np.zeros(nel)
    spb = np.zeros(nel)
    cn = np.zeros(nel)
    sn = np.zeros(nel)
    ctmp = np.zeros(nel)
    stmp = np.zeros(nel)
    # the Fixman force of each (sub)step, trapezoidal: fstep = fext + (F_F(q0) + F_F(q1))/2,
    # F_F = -(kT/2) grad ln det Z
    fstep = fext.copy()
    ffix = np.zeros(n)
    ffix2 = np.zeros(n)
    fwork = fixman_work(nel if fixman else 1)
    # the axial and shear channels of the FDT correction act as stress offsets held in the
    # implicit step (follower form, _fdt_stress_offset); bending alone as a dead impulse
    follower = fdt and theta > 0.5 and (fdt_channels[0] != 0.0 or fdt_channels[1] != 0.0)
    offset = np.zeros((nel if follower else 0, 5))
    status[b] = STATUS_OK
    st[0] = bridge_state[b]
    qb = q[b]
    fb = fq[b]
    mean_rotation_trig(qb, cpb, spb)
    rec = 0
    for k in range(nsteps):
        # thermal impulse of the whole step: sqrt(2 kT dt) (S z + sum_e G_e z_e)
        if anisotropic:
            _anisotropic_drag(qb, l0, aniso, cband, cstep, nodefac)
        _unit_impulse(sband, efac, nodefac, anisotropic, noise[b, k, :nth], xi)
        amp = math.sqrt(2.0 * kT * dt)
        for i in range(n):
            xi[i] *= amp
        # push the whole step
        top = 0
        stack_h[0] = dt
        stack_d[0] = 0
        for i in range(n):
            stack_xi[0, i] = xi[i]
        top = 1
        first = True
        failed = False
        while top > 0:
            top -= 1
            h = stack_h[top]
            depth = stack_d[top]
            for i in range(n):
                tmp[i] = stack_xi[top, i]
            if fdt and theta > 0.5:
                if first:
                    for i in range(3 * nel):
                        zb[i] = noise[b, k, nth + i]
                else:
                    fill_normals(st, zb[:3 * nel])
                if follower:
                    _fdt_stress_offset(qb, theta, kT, l0, params, response, measure,
                                       fdt_channels, zb[:3 * nel], offset, work, grad, stiff)
                else:
                    _fdt_impulse(qb, h, theta, kT, l0, params, response, measure,
                                 fdt_channels, zb[:3 * nel], xi, work, grad, stiff)
                    for i in range(n):
                        tmp[i] += xi[i]
            first = False
            if fixman:
                fixman_force(qb, l0, fixman_cinv, kT, free, ffix, fwork[0], fwork[1], fwork[2],
                             fwork[3], fwork[4], fwork[5], fwork[6], fwork[7])
                for i in range(n):
                    fstep[i] = fext[i] + ffix[i]
            ok, its, safe = _solve_step(qb, fb, tmp, h, theta, fstep, cstep, free, l0, params,
                                        response, measure, pos_tol, rot_tol, pos_limit,
                                        max_full, max_safe, need_force, qn, fn, ws, kband,
                                        hband, work, cpb, spb, cn, sn, ctmp, stmp, offset,
                                        False)
            if ok and fixman:
                # the Fixman force of the step: the mean of its values at both ends (the
                # end from a first solve with the force at the start), then re-solved from
                # that end (the loads differ by a kT-scale force)
                fixman_force(qn, l0, fixman_cinv, kT, free, ffix2, fwork[0], fwork[1],
                             fwork[2], fwork[3], fwork[4], fwork[5], fwork[6], fwork[7])
                for i in range(n):
                    fstep[i] = fext[i] + 0.5 * (ffix[i] + ffix2[i])
                counters[b, C_NEWTON] += its
                ok, its, safe = _solve_step(qb, fb, tmp, h, theta, fstep, cstep, free, l0,
                                            params, response, measure, pos_tol, rot_tol,
                                            pos_limit, max_full, max_safe, need_force, qn, fn,
                                            ws, kband, hband, work, cpb, spb, cn, sn, ctmp,
                                            stmp, offset, True)
            counters[b, C_NEWTON] += its
            if safe:
                counters[b, C_SAFE] += 1
            if ok:
                for i in range(n):
                    qb[i] = qn[i]
                for e in range(nel):
                    cpb[e] = cn[e]
                    spb[e] = sn[e]
                if need_force:
                    for i in range(n):
                        fb[i] = fn[i]
                continue
            counters[b, C_REJECTED] += 1
            if depth >= max_depth:
                failed = True
                break
            # Brownian bridge: W(h/2) | W(h) ~ N(W/2, 2 kT C h/4); pending halves on the stack
            fill_normals(st, zb[:nth])
            _unit_impulse(sband, efac, nodefac, anisotropic, zb[:nth], xi)
            amp_b = math.sqrt(2.0 * kT * h / 4.0)
            for i in range(n):
                first_half = 0.5 * stack_xi[top, i] + amp_b * xi[i]
                second_half = stack_xi[top, i] - first_half
                stack_xi[top, i] = second_half
                stack_xi[top + 1, i] = first_half
            stack_h[top] = 0.5 * h
            stack_h[top + 1] = 0.5 * h
            stack_d[top] = depth + 1
            stack_d[top + 1] = depth + 1
            top += 2
            counters[b, C_SPLITS] += 1
            if depth + 1 > counters[b, C_MAX_DEPTH]:
                counters[b, C_MAX_DEPTH] = depth + 1
        if failed:
            status[b] = STATUS_FAILED
            counters[b, C_FAILED] = counters[b, C_STEPS]
            break
        counters[b, C_STEPS] += 1
        if record_every > 0 and (k + 1) % record_every == 0:
            for j in range(nrec_dofs):
                records[b, rec, j] = qb[record_dofs[j]]
            rec += 1
    bridge_state[b] = st[0]


@njit(cache=True, nogil=True)
def run_block(config, response, q, fq, bridge_state, counters, noise, dt, record_every,
              record_dofs, records, status):
    """Advance B realizations by ``noise.shape[1]`` steps of length dt, one after
    the other (arguments: see :func:`_run_one`)."""
    for b in range(q.shape[0]):
        _run_one(b, config, response, q, fq, bridge_state, counters, noise, dt, record_every,
                 record_dofs, records, status)
    return 0


@njit(cache=True, nogil=True, parallel=True)
def run_block_parallel(config, response, q, fq, bridge_state, counters, noise, dt,
                       record_every, record_dofs, records, status):
    """As :func:`run_block` with the realizations spread over threads. Each
    realization runs exactly the same arithmetic as serially (own work arrays,
    own noise rows), so the numbers are bitwise the same."""
    for b in prange(q.shape[0]):
        _run_one(b, config, response, q, fq, bridge_state, counters, noise, dt, record_every,
                 record_dofs, records, status)
    return 0
