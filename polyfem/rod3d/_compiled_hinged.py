"""Compiled constraint-manifold step of a hinged 3-D rod (imported through
:mod:`polyfem.rod3d.stepper`, which keys its on-disk cache).

numba twin of :meth:`polyfem.rod3d.brownian.BrownianRod3D._manifold_step` (the same
equations and random numbers; tests/test_rod3d_hinged_compiled.py ties the two): the
chain proposals' linear backward-Euler increment on the hinged free DOFs, taken along the
chain coordinates, projected back onto the hinged states along B dc_x^T, the reverse
check, and the Metropolis-Hastings test with its ln det G_B terms (docs/model3d.md
section 3.4; :mod:`polyfem.rod3d.hinged_manifold` derives them). Node 0 is the chain's
anchor (it is held). The hinged free DOFs are not one contiguous range (y_N and z_N are
held), so the step matrices are restricted to an index set (:func:`restricted_step_matrices`).
Contiguous float64 arrays in, preallocated outputs written in place.
"""
from __future__ import annotations

import math

import numpy as np

from ..kernels.banded import cholesky_solve, lower_matvec, symmetric_matvec
from ._compiled_step import (
    _jit,
    chain_state,
    factor_pair,
    friction_band,
    max_turn_exceeded,
    project_to_hinged,
    to_chain,
    to_nodes,
)
from .kernel import rod_force_kmat

__all__ = ["hinged_step", "hinged_tip_gradient", "restricted_step_matrices"]

#: quaternion agreement (up to sign) of the reverse check (hinged_manifold.RETURN_TOLERANCE)
_QUATERNION_RETURN = 1e-9


@_jit
def restricted_step_matrices(kmat, free, c, h, kT, jmat, jchol, schol):
    """J = C + h K and Sigma = kT h (2C + h K) restricted to the DOFs ``free``
    (increasing indices), K in full lower band storage ``kmat`` (KL + 1, 6 n) and C in
    full lower band storage ``c`` (rows, 6 n); J, its Cholesky factor and Sigma's written
    in lower band storage (KL + 1, m). Removing DOFs only shortens the distances between
    the kept ones, so the restricted band is no wider. Returns (ok, log det J,
    log det Sigma)."""
    w1, m = jmat.shape
    kl = kmat.shape[0]
    cr = c.shape[0]
    for k in range(w1):
        for j in range(m):
            v = 0.0
            cc = 0.0
            if j + k < m:
                d = free[j + k] - free[j]
                col = free[j]
                if d < kl:
                    v = h * kmat[d, col]
                if d < cr:
                    cc = c[d, col]
            jmat[k, j] = v + cc
            jchol[k, j] = v + cc
            schol[k, j] = kT * h * (v + 2.0 * cc)
    return factor_pair(jchol, schol)


@_jit
def hinged_tip_gradient(l0, triads, chords, spin, b, dc, gram):
    """dc = d(y_N, z_N)/dz (2, 6 n - 3) in the layout (theta (n, 3), dg (N, 3)) and
    G_B = dc B dc^T (2, 2), B = diag(b) (numba twin of
    :meth:`polyfem.rod3d.hinged_manifold.HingedManifold.tip_gradient`): from
    x_N - o = sum_e (omega_r,e x d_e + l0 R_r,e dg_e), omega_r,e = (I - M_e) theta_e +
    M_e theta_{e+1}. Returns ln det G_B, or nan where det G_B <= 0."""
    n_el = l0.shape[0]
    n = n_el + 1
    for r in range(2):
        for j in range(dc.shape[1]):
            dc[r, j] = 0.0
    hrow = np.empty((2, 3))
    for e in range(n_el):
        d0, d1, d2 = chords[e, 0], chords[e, 1], chords[e, 2]
        # rows y, z of hat(d)
        hrow[0, 0], hrow[0, 1], hrow[0, 2] = d2, 0.0, -d0
        hrow[1, 0], hrow[1, 1], hrow[1, 2] = -d1, d0, 0.0
        for r in range(2):
            for k in range(3):
                hm = 0.0
                for j in range(3):
                    hm += hrow[r, j] * spin[e, j, k]
                dc[r, 3 * e + k] -= hrow[r, k] - hm
                dc[r, 3 * (e + 1) + k] -= hm
                dc[r, 3 * n + 3 * e + k] = l0[e] * triads[e, 1 + r, k]
    for r in range(2):
        for s in range(2):
            g = 0.0
            for j in range(dc.shape[1]):
                g += dc[r, j] * b[j] * dc[s, j]
            gram[r, s] = g
    det = gram[0, 0] * gram[1, 1] - gram[0, 1] * gram[1, 0]
    if not det > 0.0:
        return np.nan
    return math.log(det)


@_jit
def _normal(b, dc):
    """B dc^T (6 n - 3, 2): the directions of the projection (B = diag(b))."""
    out = np.empty((dc.shape[1], 2))
    for j in range(dc.shape[1]):
        out[j, 0] = b[j] * dc[0, j]
        out[j, 1] = b[j] * dc[1, j]
    return out


@_jit
def hinged_step(x, q, l0, stiff, c, w, drag, loads, h, kT, free, xi, u, max_turn, b,
                origin, tol, return_tol, max_iter,
                fx, jchol_x, schol_x, geo_x, dc_x, gram_x, scal_x,
                xy, qy, fy, jmat_y, jchol_y, schol_y, geo_y, dc_y, gram_y, scal_y,
                kmat_y, strains, out):
    """One constraint-manifold step of a hinged rod from x (positions (n, 3), unit
    quaternions (n, 4)). ``geo_*`` = (triads, chords, mchords, spin) of
    :func:`chain_state`, ``dc_*``/``gram_*`` of :func:`hinged_tip_gradient`, ``scal_*`` =
    [U, log det J, log det Sigma, ln det G_B]. ``c``: the friction in full lower band
    storage, one row (isotropic, constant) or three (anisotropic: rewritten at y from qy,
    nodal lengths ``w`` and ``drag``, :func:`friction_band`); ``b`` (6 n - 3) the diagonal
    of the metric B; ``origin`` the joint (um); ``tol``, ``return_tol`` (um) and
    ``max_iter`` those of :class:`polyfem.rod3d.hinged_manifold.HingedManifold`. On return
    out[0] = log a; the result is 1 (accepted: the y arrays hold the new state and its
    caches), 0 (rejected), -1 (a node turned by more than ``max_turn``, rad: forward,
    full or reverse increment), -2 (no projection, or a factorisation failed at y),
    -3 (the reverse projection did not return to x)."""
    n = x.shape[0]
    n_el = n - 1
    m = xi.shape[0]
    tri_x, ch_x, mc_x, sp_x = geo_x
    tri_y, ch_y, mc_y, sp_y = geo_y
    out[0] = -np.inf
    # noise and the linear backward-Euler increment on the free DOFs
    eta = np.empty(m)
    lower_matvec(schol_x, xi, eta)
    rhs = np.empty(m)
    for j in range(m):
        rhs[j] = h * (loads[free[j]] - fx[free[j]]) + eta[j]
    cholesky_solve(jchol_x, rhs)
    dq = np.zeros(6 * n)
    for j in range(m):
        dq[free[j]] = rhs[j]
    # v = T(x)^-1 dq, tangent to the hinged states
    theta = np.empty((n, 3))
    dg = np.empty((n_el, 3))
    to_chain(dq, tri_x, ch_x, sp_x, l0, theta, dg)
    if max_turn_exceeded(theta, max_turn):
        return -1
    normal_x = _normal(b, dc_x)
    a = np.empty(2)
    target = np.empty(2)
    target[0] = origin[1]
    target[1] = origin[2]
    if not project_to_hinged(x[0], q, mc_x, l0, theta, dg, normal_x, gram_x, target, tol,
                             max_iter, a, xy, qy):
        return -2
    # the full increment u = v + B dc_x^T a
    full_t = np.empty((n, 3))
    full_g = np.empty((n_el, 3))
    for i in range(n):
        for k in range(3):
            r = 3 * i + k
            full_t[i, k] = theta[i, k] + normal_x[r, 0] * a[0] + normal_x[r, 1] * a[1]
    for e in range(n_el):
        for k in range(3):
            r = 3 * n + 3 * e + k
            full_g[e, k] = dg[e, k] + normal_x[r, 0] * a[0] + normal_x[r, 1] * a[1]
    if max_turn_exceeded(full_t, max_turn):
        return -1
    # evaluate y
    if c.shape[0] > 1:
        friction_band(qy, w, drag, 0, c)
    en = rod_force_kmat(xy, qy, l0, stiff, fy, kmat_y, strains)
    chain_state(xy, qy, l0, tri_y, ch_y, mc_y, sp_y)
    ok, ljy, lsy = restricted_step_matrices(kmat_y, free, c, h, kT, jmat_y, jchol_y,
                                            schol_y)
    if not ok:
        return -2
    lgy = hinged_tip_gradient(l0, tri_y, ch_y, sp_y, b, dc_y, gram_y)
    if not math.isfinite(lgy):
        return -2
    work = 0.0
    for i in range(n):
        for k in range(3):
            work += loads[6 * i + k] * xy[i, k]
    scal_y[0] = en - work
    scal_y[1] = ljy
    scal_y[2] = lsy
    scal_y[3] = lgy
    # the reverse increment w = -u and its tangent part at y, v' = w - B dc_y^T G_y^-1 dc_y w
    wt = np.empty((n, 3))
    wg = np.empty((n_el, 3))
    c0 = 0.0
    c1 = 0.0
    for i in range(n):
        for k in range(3):
            r = 3 * i + k
            wt[i, k] = -full_t[i, k]
            c0 += dc_y[0, r] * wt[i, k]
            c1 += dc_y[1, r] * wt[i, k]
    for e in range(n_el):
        for k in range(3):
            r = 3 * n + 3 * e + k
            wg[e, k] = -full_g[e, k]
            c0 += dc_y[0, r] * wg[e, k]
            c1 += dc_y[1, r] * wg[e, k]
    det = gram_y[0, 0] * gram_y[1, 1] - gram_y[0, 1] * gram_y[1, 0]
    a0 = (gram_y[1, 1] * c0 - gram_y[0, 1] * c1) / det
    a1 = (-gram_y[1, 0] * c0 + gram_y[0, 0] * c1) / det
    normal_y = _normal(b, dc_y)
    for i in range(n):
        for k in range(3):
            r = 3 * i + k
            wt[i, k] -= normal_y[r, 0] * a0 + normal_y[r, 1] * a1
    for e in range(n_el):
        for k in range(3):
            r = 3 * n + 3 * e + k
            wg[e, k] -= normal_y[r, 0] * a0 + normal_y[r, 1] * a1
    if max_turn_exceeded(wt, max_turn):
        return -1
    # the reverse check: the projection of v' from y must return to x
    ar = np.empty(2)
    xr = np.empty((n, 3))
    qr = np.empty((n, 4))
    if not project_to_hinged(xy[0], qy, mc_y, l0, wt, wg, normal_y, gram_y, target, tol,
                             max_iter, ar, xr, qr):
        return -3
    for i in range(n):
        for k in range(3):
            if not abs(xr[i, k] - x[i, k]) <= return_tol:
                return -3
        dp = 0.0
        dm = 0.0
        for k in range(4):
            dp = max(dp, abs(qr[i, k] - q[i, k]))
            dm = max(dm, abs(qr[i, k] + q[i, k]))
        if not min(dp, dm) <= _QUATERNION_RETURN:
            return -3
    # the reverse node increment T(y) v' on the free DOFs and the chain log ratio
    back = np.empty(6 * n)
    to_nodes(wt, wg, tri_y, ch_y, sp_y, l0, back)
    bf = np.empty(m)
    for j in range(m):
        bf[j] = back[free[j]]
    res = np.empty(m)
    symmetric_matvec(jmat_y, bf, res)
    for j in range(m):
        res[j] -= h * (loads[free[j]] - fy[free[j]])
    z = res.copy()
    cholesky_solve(schol_y, z)
    quad_rev = 0.0
    quad_fwd = 0.0
    for j in range(m):
        quad_rev += res[j] * z[j]
        quad_fwd += xi[j] * xi[j]
    log_a = (-(scal_y[0] - scal_x[0]) / kT - 0.5 * quad_rev - 0.5 * lsy
             + 0.5 * quad_fwd + 0.5 * scal_x[2] + ljy - scal_x[1]
             - (lgy - scal_x[3]))
    out[0] = log_a
    if log_a >= 0.0 or u < math.exp(log_a):
        return 1
    return 0
