"""Compiled Metropolis-adjusted step of a hinged planar filament on its constraint manifold.

Hinged ends (both end nodes held in y, x and rotations free; :mod:`polyfem.boundary`) do
not fit the chain proposal of :func:`polyfem.kernels.metropolis._run_one_strain`: that
proposal rebuilds the chain from node 0, and the rebuilt last node leaves the axis. This
step keeps the chain proposal and puts the last node back on the axis by turning the
section rotations, in the way of the 3-D rod's manifold step (docs/model3d.md section 3.4;
projection steps on manifolds: Zappa, Holmes-Cerfon & Goodman, Commun. Pure Appl. Math.
71, 2609 (2018)). The derivation is docs/model.md section 10.5.

Chain coordinates zeta = (r_0, psi_0..psi_N, a_e, b_e) (node 0's position, the section
rotations, every element's chord components in the frame of its mean rotation psibar_e,
d_e = l0 R(psibar_e) (a_e, b_e)). They are a flat space: an increment is added, and the
map zeta -> q has a constant Jacobian. The hinged states are the level set

    M = {zeta : y_0 = 0 held,  c(zeta) = y_N - y_0 = sum_e d_e,y = 0}.

Metric B = diag(w_i on psi_i, 0 on r_0 and the chords) (the limit beta -> 0 of a positive
weight on them): the correction B dc^T alpha turns the rotations only, by
alpha w_i dc/dpsi_i, dc/dpsi_i = (d_{i-1,x} + d_{i,x})/2, and G_B = dc B dc^T = sum_i
w_i (dc/dpsi_i)^2 (um^2).

The step from x (units: um, s, pN, pN um, as the other kernels):

1. dq = J(x)^-1 [h (F - f(x)) + eta], eta ~ N(0, Sigma(x)) on the free DOFs (y_0 and y_N
   held: dq there is 0), as the chain proposal; v = the chain-coordinate increment of dq
   at x, so dc_x v = dq_yN - dq_y0 = 0.
2. y = x + v + alpha B dc_x^T with c(y) = 0: alpha by Newton from 0 (:func:`project`).
3. The reverse increment w = zeta(x) - zeta(y); its tangent part at y is
   v' = w - B dc_y^T (dc_y w)/G_B(y), and v' projected from y must return to x (the
   reverse check; else the step is rejected).
4. log a = [the chain proposal's log ratio, with the reverse node increment T_y v']
   + ln G_B(x) - ln G_B(y).

Counters as :mod:`polyfem.kernels.metropolis` (``newton_iterations``: projection
iterations; ``newton_failures``: forward projections that did not converge;
``reversibility_failures``: reverse projections that did not return to x).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .element import mean_rotation_trig
from .metropolis import (
    C_INDEF,
    C_NEWTON,
    C_NEWTON_FAIL,
    C_REJECT,
    C_REVERSE,
    C_STEPS,
    STATUS_FAILED,
    STATUS_OK,
    _record,
    _scratch,
    _take_state,
    chain_increment_draw,
    chain_state_factors,
    reverse_quadratic,
)
from .trig import cos_sin

#: weight w_i of the end nodes' rotations in the metric B, relative to the interior ones
END_WEIGHT = 1.0
#: the projection's tolerance on |y_N - y_0|, relative to the length
PROJECTION_TOL = 1e-12
#: Newton iterations of one projection before it counts as failed
PROJECTION_ITERATIONS = 30
#: the reverse projection must land within this fraction of the mean element length
#: (positions) and within this many rad (rotations) of x
REVERSE_TOL = 1e-8


def held_dofs_hinged(free) -> bool:
    """True where exactly y_0 and y_N are held (the pattern this step serves)."""
    free = np.asarray(free, bool)
    fixed = np.flatnonzero(~free)
    n = free.size
    return fixed.size == 2 and fixed[0] == 1 and fixed[1] == n - 2


@njit(cache=True, nogil=True)
def chord_components(q, l0, c, s, a, b):
    """a_e, b_e (dimensionless): the chords of q in the frames of their mean rotations
    (c, s: cos, sin of psibar_e at q)."""
    for e in range(l0.shape[0]):
        i0 = 3 * e
        dx = q[i0 + 3] - q[i0]
        dy = q[i0 + 4] - q[i0 + 1]
        a[e] = (dx * c[e] + dy * s[e]) / l0[e]
        b[e] = (-dx * s[e] + dy * c[e]) / l0[e]


@njit(cache=True, nogil=True)
def chain_increment(dq, l0, c, s, a, b, dpsi, da, db):
    """The chain-coordinate increment (dpsi, da, db; dr_0 = dq[0:2]) of a node increment dq
    at a state with chord components a, b and mean-rotation trig c, s: the linearisation
    that :func:`polyfem.kernels.stepper._curvilinear_update` takes."""
    nn = dpsi.shape[0]
    for i in range(nn):
        dpsi[i] = dq[3 * i + 2]
    for e in range(l0.shape[0]):
        i0 = 3 * e
        ddx = dq[i0 + 3] - dq[i0]
        ddy = dq[i0 + 4] - dq[i0 + 1]
        dpb = 0.5 * (dpsi[e] + dpsi[e + 1])
        da[e] = (ddx * c[e] + ddy * s[e]) / l0[e] + b[e] * dpb
        db[e] = (-ddx * s[e] + ddy * c[e]) / l0[e] - a[e] * dpb


@njit(cache=True, nogil=True)
def node_increment(l0, c, s, a, b, dpsi, da, db, dr0x, dr0y, out):
    """out = T dzeta: the node increment of a chain-coordinate increment (inverse of
    :func:`chain_increment`)."""
    nn = dpsi.shape[0]
    for i in range(nn):
        out[3 * i + 2] = dpsi[i]
    out[0] = dr0x
    out[1] = dr0y
    for e in range(l0.shape[0]):
        i0 = 3 * e
        dpb = 0.5 * (dpsi[e] + dpsi[e + 1])
        u = l0[e] * (da[e] - b[e] * dpb)
        v = l0[e] * (db[e] + a[e] * dpb)
        out[i0 + 3] = out[i0] + u * c[e] - v * s[e]
        out[i0 + 4] = out[i0 + 1] + u * s[e] + v * c[e]


@njit(cache=True, nogil=True)
def rotation_direction(q, weight_end, out):
    """out_i = w_i dc/dpsi_i, dc/dpsi_i = (d_{i-1,x} + d_{i,x})/2 (um), the correction
    direction B dc^T at q; returns G_B = sum_i w_i (dc/dpsi_i)^2 (um^2)."""
    nn = out.shape[0]
    g = 0.0
    for i in range(nn):
        d = 0.0
        if i > 0:
            d += 0.5 * (q[3 * i] - q[3 * i - 3])
        if i < nn - 1:
            d += 0.5 * (q[3 * i + 3] - q[3 * i])
        w = weight_end if (i == 0 or i == nn - 1) else 1.0
        out[i] = w * d
        g += w * d * d
    return g


@njit(cache=True, nogil=True)
def rebuild(q, l0, a, b, dpsi, da, db, dr0x, dr0y, direction, alpha, out, cn, sn):
    """out = the state at zeta(q) + (dr_0, dpsi + alpha direction, da, db), the chain
    rebuilt from node 0, with cn, sn its mean-rotation trig. Returns (c, dc/dalpha):
    c = y_N - y_0 (um) and its derivative along the direction."""
    nn = dpsi.shape[0]
    for i in range(nn):
        out[3 * i + 2] = q[3 * i + 2] + dpsi[i] + alpha * direction[i]
    out[0] = q[0] + dr0x
    out[1] = q[1] + dr0y
    slope = 0.0
    for e in range(l0.shape[0]):
        i0 = 3 * e
        cc, ss = cos_sin(0.5 * (out[i0 + 2] + out[i0 + 5]))
        cn[e] = cc
        sn[e] = ss
        an = a[e] + da[e]
        bn = b[e] + db[e]
        dx = l0[e] * (an * cc - bn * ss)
        dy = l0[e] * (an * ss + bn * cc)
        out[i0 + 3] = out[i0] + dx
        out[i0 + 4] = out[i0 + 1] + dy
        slope += dx * 0.5 * (direction[e] + direction[e + 1])
    n = out.shape[0]
    return out[n - 2] - out[1], slope


@njit(cache=True, nogil=True)
def project(q, l0, a, b, dpsi, da, db, dr0x, dr0y, direction, tol, out, cn, sn):
    """Newton from alpha = 0 for c(rebuild(alpha)) = 0; the held y_N is then set to y_0's
    value exactly (a move below ``tol``). Returns (converged, iterations)."""
    alpha = 0.0
    for it in range(PROJECTION_ITERATIONS):
        cval, slope = rebuild(q, l0, a, b, dpsi, da, db, dr0x, dr0y, direction, alpha,
                              out, cn, sn)
        if not math.isfinite(cval):
            return False, it + 1
        if abs(cval) <= tol:
            n = out.shape[0]
            out[n - 2] = q[n - 2]
            return True, it + 1
        if slope == 0.0 or not math.isfinite(slope):
            return False, it + 1
        alpha -= cval / slope
    return False, PROJECTION_ITERATIONS


@njit(cache=True, nogil=True)
def translate_x(v, anchor, p, s, sign):
    """Translate the x positions of v (n,) so that sum_i a_i v_x,i = sum_i a_i (p_x,i +
    sign s_x,i): the chain's anchor abscissa (weights ``anchor``) moves by the increment's
    (the y of node 0 stays the held anchor ordinate). A translation in x leaves c and every
    strain unchanged; one-hot weights on node 0 leave v as it is."""
    t = 0.0
    for i in range(anchor.shape[0]):
        t += anchor[i] * (p[3 * i] + sign * s[3 * i])
    for i in range(anchor.shape[0]):
        t -= anchor[i] * v[3 * i]
    for i in range(anchor.shape[0]):
        v[3 * i] += t


@njit(cache=True, nogil=True)
def _run_one(b, q, fq, counters, noise, dt, kT, fext, cband, aniso, free, l0, params,
             response, measure, weight_end, anchor, record_every, record_dofs, records,
             status):
    """Advance realization b by ``noise.shape[1]`` manifold steps (arguments as
    :func:`polyfem.kernels.metropolis._run_one_strain`; ``weight_end``: :data:`END_WEIGHT`;
    ``anchor`` (N + 1,): the weights of the chain's anchor abscissa, sum 1)."""
    n = q.shape[1]
    nn = n // 3
    nsteps = noise.shape[1]
    nel = l0.shape[0]
    (work, km_x, km_y, sig_x, sig_y, jac_x, cx, cy, nodefac_x, nodefac_y, eta, xi, y, fy, phi,
     tmp, tmp2, grad, stiff, channels, cpb, spb, cn, sn) = _scratch(n, nel, cband)
    jac_y = np.zeros((6, n))
    dq = np.zeros(n)
    xr = np.zeros(n)
    cr = np.zeros(nel)
    sr = np.zeros(nel)
    ax = np.zeros(nel)
    bx = np.zeros(nel)
    ay = np.zeros(nel)
    by = np.zeros(nel)
    dpsi = np.zeros(nn)
    da = np.zeros(nel)
    db = np.zeros(nel)
    dir_x = np.zeros(nn)
    dir_y = np.zeros(nn)
    length = 0.0
    for e in range(nel):
        length += l0[e]
    mean_l0 = length / nel
    tol = PROJECTION_TOL * length
    h = dt
    status[b] = STATUS_OK
    x = q[b]
    fx = fq[b]
    mean_rotation_trig(x, cpb, spb)
    ux, ok_s, ldsx, ok_j, ldjx = chain_state_factors(x, fx, l0, params, response, measure,
                                                     fext, free, aniso, cband, cx, nodefac_x,
                                                     km_x, sig_x, jac_x, work, grad, stiff,
                                                     kT, h)
    gx = rotation_direction(x, weight_end, dir_x)
    if not ok_s or not gx > 0.0:
        # Sigma(x) not positive definite, or the tip cannot be moved by the rotations
        status[b] = STATUS_FAILED
        return
    chord_components(x, l0, cpb, spb, ax, bx)
    rec = 0
    for k in range(nsteps):
        qf = chain_increment_draw(sig_x, noise[b, k], free, eta, fext, fx, h, jac_x, dq)
        # ---- the chain increment v of dq, then the projection along B dc_x^T
        chain_increment(dq, l0, cpb, spb, ax, bx, dpsi, da, db)
        ok_p, its = project(x, l0, ax, bx, dpsi, da, db, dq[0], 0.0, dir_x, tol,
                                    y, cn, sn)
        counters[b, C_NEWTON] += its
        accept = False
        if not ok_p:
            counters[b, C_NEWTON_FAIL] += 1
        else:
            translate_x(y, anchor, x, dq, 1.0)
            uy, ok_sy, ldsy, ok_jy, ldjy = chain_state_factors(y, fy, l0, params, response,
                                                               measure, fext, free, aniso,
                                                               cband, cy, nodefac_y, km_y,
                                                               sig_y, jac_y, work, grad, stiff,
                                                               kT, h)
            gy = rotation_direction(y, weight_end, dir_y)
            if ok_sy and ok_jy and math.isfinite(uy) and gy > 0.0:
                # ---- reverse: w = zeta(x) - zeta(y), its tangent part v' at y
                chord_components(y, l0, cn, sn, ay, by)
                for i in range(nn):
                    dpsi[i] = x[3 * i + 2] - y[3 * i + 2]
                for e in range(nel):
                    da[e] = ax[e] - ay[e]
                    db[e] = bx[e] - by[e]
                node_increment(l0, cn, sn, ay, by, dpsi, da, db, x[0] - y[0], 0.0, tmp2)
                beta = (tmp2[n - 2] - tmp2[1]) / gy
                for i in range(nn):
                    dpsi[i] -= beta * dir_y[i]
                node_increment(l0, cn, sn, ay, by, dpsi, da, db, x[0] - y[0], 0.0, tmp2)
                translate_x(tmp2, anchor, x, y, -1.0)
                qr = reverse_quadratic(cy, km_y, tmp2, fy, fext, h, free, sig_y, phi, tmp)
                log_a = (-(uy - ux) / kT - 0.5 * qr - 0.5 * ldsy + ldjy
                         + 0.5 * qf + 0.5 * ldsx - ldjx + math.log(gx) - math.log(gy))
                if math.isfinite(log_a):
                    u = 0.5 * math.erfc(-noise[b, k, n] / math.sqrt(2.0))
                    accept = u > 0.0 and math.log(u) < log_a
                if accept:
                    # the reverse projection must return to x
                    okr, itr = project(y, l0, ay, by, dpsi, da, db, x[0] - y[0], 0.0,
                                            dir_y, tol, xr, cr, sr)
                    counters[b, C_NEWTON] += itr
                    translate_x(xr, anchor, y, tmp2, 1.0)
                    back = okr
                    if okr:
                        for i in range(n):
                            lim = REVERSE_TOL if (i % 3) == 2 else REVERSE_TOL * mean_l0
                            if not (abs(xr[i] - x[i]) <= lim):
                                back = False
                    if not back:
                        accept = False
                        counters[b, C_REVERSE] += 1
            else:
                counters[b, C_INDEF] += 1
        if accept:
            _take_state(x, fx, cpb, spb, sig_x, cx, km_x, nodefac_x,
                        y, fy, cn, sn, sig_y, cy, km_y, nodefac_y)
            jac_x[:, :] = jac_y
            for e in range(nel):
                ax[e] = ay[e]
                bx[e] = by[e]
            for i in range(nn):
                dir_x[i] = dir_y[i]
            ux = uy
            ldsx = ldsy
            ldjx = ldjy
            gx = gy
        else:
            counters[b, C_REJECT] += 1
        counters[b, C_STEPS] += 1
        if record_every > 0 and (k + 1) % record_every == 0:
            _record(x, record_dofs, records[b, rec])
            rec += 1


@njit(cache=True, nogil=True)
def run_block(q, fq, counters, noise, dt, kT, fext, cband, aniso, free, l0, params, response,
              measure, weight_end, anchor, record_every, record_dofs, records, status):
    """Advance B realizations one after the other (arrays as
    :func:`polyfem.kernels.metropolis.run_block`)."""
    for b in range(q.shape[0]):
        _run_one(b, q, fq, counters, noise, dt, kT, fext, cband, aniso, free, l0, params,
                 response, measure, weight_end, anchor, record_every, record_dofs, records,
                 status)
    return 0


@njit(cache=True, nogil=True, parallel=True)
def run_block_parallel(q, fq, counters, noise, dt, kT, fext, cband, aniso, free, l0, params,
                       response, measure, weight_end, anchor, record_every, record_dofs,
                       records, status):
    """As :func:`run_block`, realizations spread over threads (bitwise the same numbers)."""
    for b in prange(q.shape[0]):
        _run_one(b, q, fq, counters, noise, dt, kT, fext, cband, aniso, free, l0, params,
                 response, measure, weight_end, anchor, record_every, record_dofs, records,
                 status)
    return 0
