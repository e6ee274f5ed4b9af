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

Counters per realization: [steps, newton_iterations, rejected_solves, splits,
max_depth_reached, safeguarded_solves, failed_step_index (or -1)].
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .banded import cholesky_block3 as cholesky
from .banded import cholesky_solve_block3 as cholesky_solve
from .banded import identity_rows, lower_matvec, symmetric_matvec
from .element import (
    MODE_FAST,
    beam_energy,
    beam_force,
    beam_force_tangent_cs,
    element_strain_gradients,
    mean_rotation_trig,
)
from .rng import fill_normals

N_COUNTERS = 7
STATUS_OK = 0
STATUS_FAILED = 1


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
def _merit(q, q0, cvec, cband, h, theta, free, l0, params, response, measure, work, tmpa, tmpb):
    n = q.shape[0]
    for i in range(n):
        tmpa[i] = q[i] - q0[i] if free[i] else 0.0
    symmetric_matvec(cband, tmpa, tmpb)
    pi = 0.0
    for i in range(n):
        if free[i]:
            pi += 0.5 * tmpa[i] * tmpb[i] + cvec[i] * q[i]
    return pi + h * theta * beam_energy(q, l0, params, response, measure, work)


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
        cn = math.cos(pn)
        sn = math.sin(pn)
        cout[e] = cn
        sout[e] = sn
        out[i0 + 3] = out[i0] + l0[e] * (an * cn - bn * sn)
        out[i0 + 4] = out[i0 + 1] + l0[e] * (an * sn + bn * cn)
    for i in range(n):
        if not free[i]:
            out[i] = q[i] + alpha * dq[i]


@njit(cache=True, nogil=True)
def _solve_step(q0, fq0, xi, h, theta, fext, cband, free, l0, params, response, measure,
                pos_tol, rot_tol, pos_limit, max_full, max_safe, need_force,
                q, fq, ws, kband, hband, work, c0, s0, cq, sq, ct, st):
    """One implicit step; returns (ok, iterations, used_safeguard). On success q
    holds the new state and (if need_force) fq = f(q). c0, s0: cos/sin of the
    elements' psibar at q0 (in); cq, sq: at the returned q (out); ct, st: scratch."""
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
    # phase 1: plain Newton from q0
    for i in range(n):
        q[i] = q0[i]
    for e in range(nel):
        cq[e] = c0[e]
        sq[e] = s0[e]
    ok = False
    previous = np.inf
    for it in range(max_full):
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
                    tmpa, tmpb)
        for it in range(max_safe):
            beam_force_tangent_cs(q, cq, sq, l0, params, response, measure, ftmp, kband, work)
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
                             work, tmpa, tmpb)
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
def _fdt_impulse(q, h, theta, kT, l0, params, response, measure, channels, z, out, work, grad,
                 stiff):
    """Discrete-FDT correction impulse sqrt((2 theta - 1) kT) h sum_e sqrt(l0) B^T L z_e,
    restricted to the strain channels (eps, gamma, kappa) with channels[i] = 1."""
    nel = l0.shape[0]
    amp = math.sqrt(max(2.0 * theta - 1.0, 0.0) * kT) * h
    for i in range(out.shape[0]):
        out[i] = 0.0
    if measure == MODE_FAST and channels[0] == 0.0 and channels[1] == 0.0:
        # the default (bending only, linear law): B_kappa = (0,0,-1/l0,0,0,1/l0), L = sqrt(EI)
        for e in range(nel):
            v = amp * math.sqrt(l0[e] * params[e, 2]) * channels[2] * z[3 * e + 2] / l0[e]
            out[3 * e + 2] -= v
            out[3 * e + 5] += v
        return
    for e in range(nel):
        element_strain_gradients(q, e, l0[e], params[e], response, measure, grad, stiff, work)
        for i in range(3):
            for j in range(3):
                stiff[i, j] *= channels[i] * channels[j]
        # Cholesky of the 3x3 section tangent (clipped to its positive part)
        l00 = math.sqrt(max(stiff[0, 0], 0.0))
        l10 = stiff[1, 0] / l00 if l00 > 0 else 0.0
        l11 = math.sqrt(max(stiff[1, 1] - l10 * l10, 0.0))
        l20 = stiff[2, 0] / l00 if l00 > 0 else 0.0
        l21 = (stiff[2, 1] - l20 * l10) / l11 if l11 > 0 else 0.0
        l22 = math.sqrt(max(stiff[2, 2] - l20 * l20 - l21 * l21, 0.0))
        z0 = z[3 * e]
        z1 = z[3 * e + 1]
        z2 = z[3 * e + 2]
        s0 = l00 * z0
        s1 = l10 * z0 + l11 * z1
        s2 = l20 * z0 + l21 * z1 + l22 * z2
        scale = amp * math.sqrt(l0[e])
        i0 = 3 * e
        for i in range(6):
            out[i0 + i] += scale * (grad[0, i] * s0 + grad[1, i] * s1 + grad[2, i] * s2)


@njit(cache=True, nogil=True)
def _anisotropic_drag(q, l0, aniso, cband_const, cstep, nodefac):
    """cstep = constant drag + the lumped anisotropic translational drag at q, built about
    the nodal section directors: node i gets sum over its elements of
    (l0/2) [zeta_par t_i t_i^T + zeta_perp n_i n_i^T] with t_i = (cos psi_i, sin psi_i).
    The mobility block of node i then depends on psi_i alone and has no psi coupling, so
    div M = 0 exactly: no kBT div M (Ito) drift exists (docs/model.md section 8).
    nodefac (n_nodes, 3) receives its 2 x 2 Cholesky factor (l11, l21, l22) for the noise."""
    n = q.shape[0]
    nn = n // 3
    for k in range(cband_const.shape[0]):
        for j in range(n):
            cstep[k, j] = cband_const[k, j]
    for i in range(nn):
        zp = 0.0
        zn = 0.0
        if i > 0:
            zp += 0.5 * l0[i - 1] * aniso[i - 1, 0]
            zn += 0.5 * l0[i - 1] * aniso[i - 1, 1]
        if i < nn - 1:
            zp += 0.5 * l0[i] * aniso[i, 0]
            zn += 0.5 * l0[i] * aniso[i, 1]
        tx = math.cos(q[3 * i + 2])
        ty = math.sin(q[3 * i + 2])
        a11 = zp * tx * tx + zn * ty * ty
        a12 = (zp - zn) * tx * ty
        a22 = zp * ty * ty + zn * tx * tx
        cstep[0, 3 * i] += a11
        cstep[1, 3 * i] += a12
        cstep[0, 3 * i + 1] += a22
        l11 = math.sqrt(a11)
        l21 = a12 / l11
        nodefac[i, 0] = l11
        nodefac[i, 1] = l21
        nodefac[i, 2] = math.sqrt(max(a22 - l21 * l21, 0.0))


@njit(cache=True, nogil=True)
def _anisotropic_impulse(nodefac, z, out):
    """Add the translational noise L_i (z_x, z_y) of every node (z at its x, y slots)."""
    for i in range(nodefac.shape[0]):
        zx = z[3 * i]
        zy = z[3 * i + 1]
        out[3 * i] += nodefac[i, 0] * zx
        out[3 * i + 1] += nodefac[i, 1] * zx + nodefac[i, 2] * zy


@njit(cache=True, nogil=True)
def _impulse(sband, efac, z, out):
    """out = S z[:n] + sum_e G_e z[n + m e : n + m (e + 1)] (unit-variance impulse)."""
    n = out.shape[0]
    lower_matvec(sband, z[:n], out)
    nel = efac.shape[0]
    m = efac.shape[2]
    if m == 0:
        return
    for e in range(nel):
        i0 = 3 * e
        for c in range(m):
            zc = z[n + m * e + c]
            for i in range(6):
                out[i0 + i] += efac[e, i, c] * zc


@njit(cache=True, nogil=True)
def _run_one(b, q, fq, bridge_state, counters, noise, dt, theta, kT, fext, cband, sband, efac,
             aniso, free, l0, params, response, measure, fdt, fdt_channels, pos_tol, rot_tol, pos_limit,
             max_full, max_safe, max_depth, record_every, record_dofs, records, status):
    """Advance B realizations by ``noise.shape[1]`` steps of length dt.

    Arrays (B = batch): q, fq (B, n) in/out; bridge_state (B,) uint64 in/out;
    counters (B, N_COUNTERS) int64 in/out; noise (B, steps, n [+ 3 nel if fdt])
    standard normals; records (B, steps // record_every, len(record_dofs)) out;
    status (B,) out. free: (n,) boolean; fext (n,); cband (6, n) drag band;
    sband (4, n) lower noise factor and efac (nel, 6, m) element factors with
    S S^T + sum_e G_e G_e^T = C; aniso (nel, 2) [zeta_par, zeta_perp] per element
    for anisotropic friction (then cband and sband hold only the constant,
    non-translational part and the translational drag is rebuilt from the state at
    the start of every step), or shape (0, 2). Noise row layout per step:
    [n normals for S | nel m for the G_e | 3 nel for the FDT term if fdt].
    """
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
        _impulse(sband, efac, noise[b, k, :nth], xi)
        if anisotropic:
            _anisotropic_impulse(nodefac, noise[b, k, :nth], xi)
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
                _fdt_impulse(qb, h, theta, kT, l0, params, response, measure, fdt_channels,
                             zb[:3 * nel], xi, work, grad, stiff)
                for i in range(n):
                    tmp[i] += xi[i]
            first = False
            ok, its, safe = _solve_step(qb, fb, tmp, h, theta, fext, cstep, free, l0, params,
                                        response, measure, pos_tol, rot_tol, pos_limit,
                                        max_full, max_safe, need_force, qn, fn, ws, kband,
                                        hband, work, cpb, spb, cn, sn, ctmp, stmp)
            counters[b, 1] += its
            if safe:
                counters[b, 5] += 1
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
            counters[b, 2] += 1
            if depth >= max_depth:
                failed = True
                break
            # Brownian bridge: W(h/2) | W(h) ~ N(W/2, 2 kT C h/4); pending halves on the stack
            fill_normals(st, zb[:nth])
            _impulse(sband, efac, zb[:nth], xi)
            if anisotropic:
                _anisotropic_impulse(nodefac, zb[:nth], xi)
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
            counters[b, 3] += 1
            if depth + 1 > counters[b, 4]:
                counters[b, 4] = depth + 1
        if failed:
            status[b] = STATUS_FAILED
            counters[b, 6] = counters[b, 0]
            break
        counters[b, 0] += 1
        if record_every > 0 and (k + 1) % record_every == 0:
            for j in range(nrec_dofs):
                records[b, rec, j] = qb[record_dofs[j]]
            rec += 1
    bridge_state[b] = st[0]


@njit(cache=True, nogil=True)
def run_block(q, fq, bridge_state, counters, noise, dt, theta, kT, fext, cband, sband, efac,
              aniso, free, l0, params, response, measure, fdt, fdt_channels, pos_tol, rot_tol, pos_limit,
              max_full, max_safe, max_depth, record_every, record_dofs, records, status):
    """Advance B realizations by ``noise.shape[1]`` steps of length dt, one after
    the other (arguments: see :func:`_run_one`)."""
    for b in range(q.shape[0]):
        _run_one(b, q, fq, bridge_state, counters, noise, dt, theta, kT, fext, cband, sband, efac,
                 aniso, free, l0, params, response, measure, fdt, fdt_channels, pos_tol, rot_tol,
                 pos_limit, max_full, max_safe, max_depth, record_every, record_dofs, records,
                 status)
    return 0


@njit(cache=True, nogil=True, parallel=True)
def run_block_parallel(q, fq, bridge_state, counters, noise, dt, theta, kT, fext, cband, sband,
                       efac, aniso, free, l0, params, response, measure, fdt, fdt_channels, pos_tol,
                       rot_tol, pos_limit, max_full, max_safe, max_depth, record_every,
                       record_dofs, records, status):
    """As :func:`run_block` with the realizations spread over threads. Each
    realization runs exactly the same arithmetic as serially (own work arrays,
    own noise rows), so the numbers are bitwise the same."""
    for b in prange(q.shape[0]):
        _run_one(b, q, fq, bridge_state, counters, noise, dt, theta, kT, fext, cband, sband, efac,
                 aniso, free, l0, params, response, measure, fdt, fdt_channels, pos_tol, rot_tol,
                 pos_limit, max_full, max_safe, max_depth, record_every, record_dofs, records,
                 status)
    return 0
