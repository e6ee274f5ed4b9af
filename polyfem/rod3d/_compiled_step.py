"""Compiled chain-proposal step of the 3-D Metropolis-adjusted Brownian dynamics
(imported through :mod:`polyfem.rod3d.stepper`, which keys its on-disk cache).

numba twin of :meth:`polyfem.rod3d.brownian.BrownianRod3D._chain_step_python` (same
equations, same random numbers; a test ties the two): the linear backward-Euler
increment in node coordinates applied along the chain coordinates
(:mod:`polyfem.rod3d.chain_coordinates`), and the Metropolis-Hastings test
(docs/model3d.md section 3). Contiguous float64 arrays in, preallocated outputs
written in place; the banded Cholesky routines are polyfem's own
(:mod:`polyfem.kernels.banded`).
"""
from __future__ import annotations

import contextlib
import math
import os
from pathlib import Path

import numpy as np
from numba import njit
from numba.core import config

from ..kernels._cache import cache_directory, source_fingerprint
from ..kernels.banded import cholesky, cholesky_solve, lower_matvec, symmetric_matvec
from .kernel import rod_force_kmat

_HERE = Path(__file__).resolve().parent
#: the sources compiled into the step: its cache directory is keyed by all of them
SOURCES = [_HERE / "_compiled_step.py", _HERE / "_compiled_hinged.py", _HERE / "kernel.py",
           _HERE.parent / "kernels" / "banded.py"]


@contextlib.contextmanager
def _keyed_cache():
    """numba's cache checks only the file of each cached function, not the files of the
    functions it compiles in (polyfem.kernels._cache explains the failure this caused in
    2-D): compile into a directory named after a SHA-256 of all of SOURCES and the numba
    version. numba chooses the location when a function is decorated, so each decoration
    below runs inside this block, whichever module imports this one first."""
    config.reload_config()  # absorb pending environment changes before overriding
    old = config.CACHE_DIR
    base = os.path.dirname(cache_directory())
    path = os.path.join(base, f"rod3d-{source_fingerprint(SOURCES)}")
    try:
        os.makedirs(path, exist_ok=True)
        config.CACHE_DIR = path
    except OSError:
        pass
    try:
        yield
    finally:
        config.CACHE_DIR = old


def _jit(fn):
    with _keyed_cache():
        return njit(cache=True, nogil=True)(fn)

__all__ = ["SOURCES", "apply_chain_increment", "chain_state", "chain_step",
           "factor_step_matrices", "friction_band", "project_to_hinged"]


@_jit
def _qmul(a, b, out):
    out[0] = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3]
    out[1] = a[0] * b[1] + b[0] * a[1] + a[2] * b[3] - a[3] * b[2]
    out[2] = a[0] * b[2] + b[0] * a[2] + a[3] * b[1] - a[1] * b[3]
    out[3] = a[0] * b[3] + b[0] * a[3] + a[1] * b[2] - a[2] * b[1]


@_jit
def _rotmat(q, r):
    w, x, y, z = q[0], q[1], q[2], q[3]
    r[0, 0] = w * w + x * x - y * y - z * z
    r[0, 1] = 2 * (x * y - w * z)
    r[0, 2] = 2 * (x * z + w * y)
    r[1, 0] = 2 * (x * y + w * z)
    r[1, 1] = w * w - x * x + y * y - z * z
    r[1, 2] = 2 * (y * z - w * x)
    r[2, 0] = 2 * (x * z - w * y)
    r[2, 1] = 2 * (y * z + w * x)
    r[2, 2] = w * w - x * x - y * y + z * z


@_jit
def _jl(psi, inverse, out):
    """Left Jacobian J_l(psi) or its inverse (rotations.left_jacobian_batch)."""
    t = math.sqrt(psi[0] ** 2 + psi[1] ** 2 + psi[2] ** 2)
    t2 = t * t
    if t < 1e-3:
        a = 0.5 - t2 / 24.0 + t2 * t2 / 720.0
        b = 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0
        c = 1.0 / 12.0 + t2 / 720.0
    else:
        a = (1.0 - math.cos(t)) / t2
        b = (t - math.sin(t)) / (t2 * t)
        c = (1.0 - t * math.sin(t) / (2.0 * (1.0 - math.cos(t)))) / t2
    h = np.zeros((3, 3))
    h[0, 1], h[0, 2], h[1, 2] = -psi[2], psi[1], -psi[0]
    h[1, 0], h[2, 0], h[2, 1] = psi[2], -psi[1], psi[0]
    for i in range(3):
        for j in range(3):
            h2 = 0.0
            for k in range(3):
                h2 += h[i, k] * h[k, j]
            if inverse:
                out[i, j] = (1.0 if i == j else 0.0) - 0.5 * h[i, j] + c * h2
            else:
                out[i, j] = (1.0 if i == j else 0.0) + a * h[i, j] + b * h2


@_jit
def chain_state(x, q, l0, triads, chords, mchords, spin):
    """Chain geometry of a state (ChainGeometry): midpoint triads (N, 3, 3), chords,
    material chords, spin maps M_e (N, 3, 3)."""
    n_el = l0.shape[0]
    q2 = np.empty(4)
    qc = np.empty(4)
    r = np.empty(4)
    qm = np.empty(4)
    r1 = np.empty((3, 3))
    ja = np.empty((3, 3))
    jb = np.empty((3, 3))
    tt = np.empty((3, 3))
    ut = np.empty((3, 3))
    phi = np.empty(3)
    half = np.empty(3)
    for e in range(n_el):
        sg = 1.0
        if q[e, 0] * q[e + 1, 0] + q[e, 1] * q[e + 1, 1] + q[e, 2] * q[e + 1, 2] \
                + q[e, 3] * q[e + 1, 3] < 0.0:
            sg = -1.0
        for a in range(4):
            q2[a] = sg * q[e + 1, a]
            qm[a] = q[e, a] + q2[a]
        nm = math.sqrt(qm[0] ** 2 + qm[1] ** 2 + qm[2] ** 2 + qm[3] ** 2)
        for a in range(4):
            qm[a] /= nm
        _rotmat(qm, triads[e])
        for m in range(3):
            chords[e, m] = x[e + 1, m] - x[e, m]
        for k in range(3):
            s = 0.0
            for m in range(3):
                s += triads[e, m, k] * chords[e, m]
            mchords[e, k] = s / l0[e]
        # Phi = log(q1* q2)
        qc[0] = q[e, 0]
        qc[1] = -q[e, 1]
        qc[2] = -q[e, 2]
        qc[3] = -q[e, 3]
        _qmul(qc, q2, r)
        sv = math.sqrt(r[1] ** 2 + r[2] ** 2 + r[3] ** 2)
        fac = 2.0 * math.atan2(sv, r[0]) / sv if sv > 1e-8 else 2.0 / r[0] * (
            1.0 - sv * sv / (3.0 * r[0] * r[0]))
        for m in range(3):
            phi[m] = fac * r[1 + m]
            half[m] = 0.5 * phi[m]
        _rotmat(q[e], r1)
        _jl(half, False, ja)
        _jl(phi, True, jb)
        # M = 0.5 R1 ja jb R1^T (explicit 3 x 3 products: numba's @ calls BLAS)
        for i in range(3):
            for j in range(3):
                s = 0.0
                for k in range(3):
                    s += ja[i, k] * jb[k, j]
                tt[i, j] = s
        for i in range(3):
            for j in range(3):
                s = 0.0
                for k in range(3):
                    s += r1[i, k] * tt[k, j]
                ut[i, j] = s
        for i in range(3):
            for j in range(3):
                s = 0.0
                for k in range(3):
                    s += ut[i, k] * r1[j, k]
                spin[e, i, j] = 0.5 * s


@_jit
def apply_chain_increment(x0, q, mchords, l0, theta, dg, xy, qy):
    """numba twin of :func:`polyfem.rod3d.chain_coordinates.apply_chain_increment` with
    u_0 = 0: qy_i = exp(theta_i) q_i (normalised), positions rebuilt from x0 with the
    material chords mchords + dg and the midpoint triads of qy. Writes xy (n, 3), qy (n, 4)."""
    n = q.shape[0]
    eq = np.empty(4)
    qm = np.empty(4)
    r = np.empty((3, 3))
    for i in range(n):
        t = math.sqrt(theta[i, 0] ** 2 + theta[i, 1] ** 2 + theta[i, 2] ** 2)
        sfac = math.sin(0.5 * t) / t if t > 1e-4 else 0.5 - t * t / 48.0
        eq[0] = math.cos(0.5 * t)
        for k in range(3):
            eq[1 + k] = sfac * theta[i, k]
        _qmul(eq, q[i], qy[i])
        nq = math.sqrt(qy[i, 0] ** 2 + qy[i, 1] ** 2 + qy[i, 2] ** 2 + qy[i, 3] ** 2)
        for a in range(4):
            qy[i, a] /= nq
    for k in range(3):
        xy[0, k] = x0[k]
    for e in range(n - 1):
        sg = 1.0
        if qy[e, 0] * qy[e + 1, 0] + qy[e, 1] * qy[e + 1, 1] + qy[e, 2] * qy[e + 1, 2] \
                + qy[e, 3] * qy[e + 1, 3] < 0.0:
            sg = -1.0
        for a in range(4):
            qm[a] = qy[e, a] + sg * qy[e + 1, a]
        nm = math.sqrt(qm[0] ** 2 + qm[1] ** 2 + qm[2] ** 2 + qm[3] ** 2)
        for a in range(4):
            qm[a] /= nm
        _rotmat(qm, r)
        for i in range(3):
            s = 0.0
            for k in range(3):
                s += r[i, k] * (mchords[e, k] + dg[e, k])
            xy[e + 1, i] = xy[e, i] + l0[e] * s


@_jit
def project_to_hinged(x0, q, mchords, l0, theta, dg, normal, gram, target, tol, max_iter,
                      a, xy, qy):
    """numba twin of :meth:`polyfem.rod3d.hinged_manifold.HingedManifold.project` (same
    Newton-Broyden iteration): solves (y_N, z_N)(x (+) (tangent + normal a)) = target for
    a (2,), normal (m, 2) in the layout (theta (n, 3), dg (N, 3)). Writes a, xy, qy;
    returns True on convergence."""
    n = q.shape[0]
    th = np.empty((n, 3))
    gg = np.empty((n - 1, 3))
    s00, s01, s10, s11 = gram[0, 0], gram[0, 1], gram[1, 0], gram[1, 1]
    a[0] = 0.0
    a[1] = 0.0
    apply_chain_increment(x0, q, mchords, l0, theta, dg, xy, qy)
    c0 = xy[n - 1, 1] - target[0]
    c1 = xy[n - 1, 2] - target[1]
    for _ in range(max_iter):
        if not (math.isfinite(c0) and math.isfinite(c1)):
            return False
        if max(abs(c0), abs(c1)) < tol:
            return True
        det = s00 * s11 - s01 * s10
        if det == 0.0 or not math.isfinite(det):
            return False    # a singular slope: no projection (the caller rejects)
        d0 = -(s11 * c0 - s01 * c1) / det
        d1 = -(-s10 * c0 + s00 * c1) / det
        a[0] += d0
        a[1] += d1
        for i in range(n):
            for k in range(3):
                th[i, k] = theta[i, k] + normal[3 * i + k, 0] * a[0] \
                    + normal[3 * i + k, 1] * a[1]
        for e in range(n - 1):
            for k in range(3):
                r = 3 * n + 3 * e + k
                gg[e, k] = dg[e, k] + normal[r, 0] * a[0] + normal[r, 1] * a[1]
        apply_chain_increment(x0, q, mchords, l0, th, gg, xy, qy)
        n0 = xy[n - 1, 1] - target[0]
        n1 = xy[n - 1, 2] - target[1]
        # Broyden: S += (dc - S da) da^T / (da . da)
        r0 = n0 - c0 - (s00 * d0 + s01 * d1)
        r1 = n1 - c1 - (s10 * d0 + s11 * d1)
        dd = d0 * d0 + d1 * d1
        if dd == 0.0:
            return False
        s00 += r0 * d0 / dd
        s01 += r0 * d1 / dd
        s10 += r1 * d0 / dd
        s11 += r1 * d1 / dd
        c0, c1 = n0, n1
    return False


@_jit
def _cross(a, b, out):
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@_jit
def friction_band(q, w, drag, s0, out):
    """The nodal friction C(q) on the DOFs from s0 in lower band storage, out (3, m);
    drag = (zeta_perp, zeta_par, zeta_r) per length, w the nodal lengths. numpy twin:
    :func:`polyfem.rod3d.friction.friction_band` restricted to the DOFs from s0. s0 is a
    multiple of 6 (free: 0, grafted: 6), so every node block is kept whole or dropped;
    allocates nothing."""
    n = q.shape[0]
    zp, za, zr = drag[0], drag[1], drag[2]
    dz = za - zp
    for k in range(3):
        for j in range(out.shape[1]):
            out[k, j] = 0.0
    for i in range(s0 // 6, n):
        a0, a1, a2, a3 = q[i, 0], q[i, 1], q[i, 2], q[i, 3]
        d0 = a0 * a0 + a1 * a1 - a2 * a2 - a3 * a3
        d1 = 2 * (a1 * a2 + a0 * a3)
        d2 = 2 * (a1 * a3 - a0 * a2)
        o = 6 * i - s0
        out[0, o] = w[i] * (zp + dz * d0 * d0)
        out[0, o + 1] = w[i] * (zp + dz * d1 * d1)
        out[0, o + 2] = w[i] * (zp + dz * d2 * d2)
        for a in range(3):
            out[0, o + 3 + a] = zr * w[i]
        out[1, o] = w[i] * (dz * d1 * d0)
        out[1, o + 1] = w[i] * (dz * d2 * d1)
        out[2, o] = w[i] * (dz * d2 * d0)


@_jit
def factor_pair(jchol, schol):
    """Factor J and Sigma in place (lower band storage, their matrices on entry). Returns
    (ok, log det J, log det Sigma); log dets 0 where a factorisation failed."""
    if not cholesky(jchol) or not cholesky(schol):
        return False, 0.0, 0.0
    lj = 0.0
    ls = 0.0
    for j in range(jchol.shape[1]):
        lj += 2.0 * math.log(jchol[0, j])
        ls += 2.0 * math.log(schol[0, j])
    return True, lj, ls


@_jit
def factor_step_matrices(kmat, s0, c, h, kT, jmat, jchol, schol):
    """J = C + h K and Sigma = kT h (2C + h K) on the DOFs from s0; their Cholesky
    factors; C in lower band storage c (rows, m), rows <= the band's. Returns (ok,
    log det J, log det Sigma)."""
    w1, m = jmat.shape
    for k in range(w1):
        for j in range(m):
            v = h * kmat[k, s0 + j] if s0 + j + k < kmat.shape[1] else 0.0
            jmat[k, j] = v
            schol[k, j] = kT * h * v
        if k < c.shape[0]:
            for j in range(m):
                jmat[k, j] += c[k, j]
                schol[k, j] += kT * h * 2.0 * c[k, j]
    for k in range(w1):
        for j in range(m):
            jchol[k, j] = jmat[k, j]
    return factor_pair(jchol, schol)


@_jit
def to_chain(dq, tri, ch, sp, l0, theta, dg):
    """T^-1 without the anchor's increment (the caller's): node increments dq (6 n) ->
    theta (n, 3), dg (N, 3) (:meth:`ChainGeometry.to_chain`; dg depends only on the
    differences of the node increments)."""
    n = theta.shape[0]
    om = np.empty(3)
    dd = np.empty(3)
    cr = np.empty(3)
    for i in range(n):
        for k in range(3):
            theta[i, k] = dq[6 * i + 3 + k]
    for e in range(n - 1):
        for i in range(3):
            s = theta[e, i]
            for j in range(3):
                s += sp[e, i, j] * (theta[e + 1, j] - theta[e, j])
            om[i] = s
        _cross(ch[e], om, cr)
        for i in range(3):
            dd[i] = dq[6 * (e + 1) + i] - dq[6 * e + i] + cr[i]
        for k in range(3):
            s = 0.0
            for i in range(3):
                s += tri[e, i, k] * dd[i]
            dg[e, k] = s / l0[e]


@_jit
def to_nodes(theta, dg, tri, ch, sp, l0, dq):
    """T with node 0 as anchor and u_0 = 0: theta (n, 3), dg (N, 3) -> node increments
    dq (6 n) (:meth:`ChainGeometry.to_nodes`)."""
    n = theta.shape[0]
    om = np.empty(3)
    cr = np.empty(3)
    for k in range(3):
        dq[k] = 0.0
    for i in range(n):
        for k in range(3):
            dq[6 * i + 3 + k] = theta[i, k]
    for e in range(n - 1):
        for i in range(3):
            s = theta[e, i]
            for j in range(3):
                s += sp[e, i, j] * (theta[e + 1, j] - theta[e, j])
            om[i] = s
        _cross(om, ch[e], cr)
        for i in range(3):
            s = 0.0
            for k in range(3):
                s += tri[e, i, k] * dg[e, k]
            dq[6 * (e + 1) + i] = dq[6 * e + i] + cr[i] + l0[e] * s


@_jit
def max_turn_exceeded(theta, max_turn):
    """Whether a node's turn |theta_i| (theta (n, 3), rad) exceeds ``max_turn``."""
    for i in range(theta.shape[0]):
        if theta[i, 0] ** 2 + theta[i, 1] ** 2 + theta[i, 2] ** 2 > max_turn * max_turn:
            return True
    return False


@_jit
def _place_anchor(x, xy, anchor, ua):
    """Translate xy (n, 3) so that sum a_i xy_i = sum a_i x_i + u_a (``anchor`` = a)."""
    n = x.shape[0]
    for k in range(3):
        sh = ua[k]
        for i in range(n):
            sh += anchor[i] * x[i, k]
        for i in range(n):
            sh -= anchor[i] * xy[i, k]
        for i in range(n):
            xy[i, k] += sh


@_jit
def chain_step(x, q, l0, stiff, c, w, drag, loads, h, kT, s0, xi, u, anchor, max_turn,
               fx, jchol_x, schol_x, geo_x, scal_x,
               xy, qy, fy, jmat_y, jchol_y, schol_y, geo_y, scal_y, kmat_y, strains, out):
    """One chain-proposal step. ``geo_*`` = (triads, chords, mchords, spin) tuples,
    ``scal_*`` = [U, log det J, log det Sigma]. ``c`` is the friction in lower band
    storage: one row (isotropic, constant) or three (anisotropic: recomputed at y from qy,
    nodal lengths ``w`` and ``drag`` = (zeta_perp, zeta_par, zeta_r), :func:`friction_band`).
    ``anchor`` (n,): the weights a of the chain's anchor point (:mod:`chain_coordinates`;
    a = e_0 is node 0, bitwise the node-0 map).
    On return out[0] = log a; the result is
    1 (accepted: the y arrays hold the new state and its caches), 0 (rejected),
    -1 (a node turned by more than ``max_turn``, rad), -2 (a factorisation failed)."""
    n = x.shape[0]
    n_el = n - 1
    m = xi.shape[0]
    tri_x, ch_x, mc_x, sp_x = geo_x
    tri_y, ch_y, mc_y, sp_y = geo_y
    # noise and the linear backward-Euler increment
    eta = np.empty(m)
    lower_matvec(schol_x, xi, eta)
    dq = np.zeros(6 * n)
    rhs = np.empty(m)
    for j in range(m):
        rhs[j] = h * (loads[s0 + j] - fx[s0 + j]) + eta[j]
    cholesky_solve(jchol_x, rhs)
    for j in range(m):
        dq[s0 + j] = rhs[j]
    # to chain coordinates
    theta = np.empty((n, 3))
    dg = np.empty((n_el, 3))
    to_chain(dq, tri_x, ch_x, sp_x, l0, theta, dg)
    if max_turn_exceeded(theta, max_turn):
        out[0] = -np.inf
        return -1
    om = np.empty(3)
    cr = np.empty(3)
    # the anchor's increment u_a = sum_i a_i u_i
    ua = np.zeros(3)
    for i in range(n):
        for k in range(3):
            ua[k] += anchor[i] * dq[6 * i + k]
    # apply: rotations, material chords, rebuild positions from node 0 at x_0 + u_a, then
    # translate so that the anchor point moves by u_a
    x0y = np.empty(3)
    for k in range(3):
        x0y[k] = x[0, k] + ua[k]
    apply_chain_increment(x0y, q, mc_x, l0, theta, dg, xy, qy)
    _place_anchor(x, xy, anchor, ua)
    # evaluate y
    if c.shape[0] > 1:
        friction_band(qy, w, drag, s0, c)
    en = rod_force_kmat(xy, qy, l0, stiff, fy, kmat_y, strains)
    chain_state(xy, qy, l0, tri_y, ch_y, mc_y, sp_y)
    ok, ljy, lsy = factor_step_matrices(kmat_y, s0, c, h, kT, jmat_y, jchol_y, schol_y)
    if not ok:
        out[0] = -np.inf
        return -2
    work = 0.0
    for i in range(n):
        for k in range(3):
            work += loads[6 * i + k] * xy[i, k]
    scal_y[0] = en - work
    scal_y[1] = ljy
    scal_y[2] = lsy
    # reverse increment -dz seen from y, in node coordinates
    back = np.empty(6 * n)
    for i in range(n):
        for k in range(3):
            back[6 * i + 3 + k] = -theta[i, k]
    for k in range(3):
        back[k] = -ua[k]
    for e in range(n_el):
        for i in range(3):
            s = -theta[e, i]
            for j in range(3):
                s -= sp_y[e, i, j] * (theta[e + 1, j] - theta[e, j])
            om[i] = s
        _cross(om, ch_y[e], cr)
        for i in range(3):
            s = 0.0
            for k in range(3):
                s += tri_y[e, i, k] * dg[e, k]
            back[6 * (e + 1) + i] = back[6 * e + i] + cr[i] - l0[e] * s
    # the reverse increment's anchor moves by -u_a
    for k in range(3):
        sh = -ua[k]
        for i in range(n):
            sh -= anchor[i] * back[6 * i + k]
        for i in range(n):
            back[6 * i + k] += sh
    bf = np.empty(m)
    for j in range(m):
        bf[j] = back[s0 + j]
    res = np.empty(m)
    symmetric_matvec(jmat_y, bf, res)
    for j in range(m):
        res[j] -= h * (loads[s0 + j] - fy[s0 + j])
    z = res.copy()
    cholesky_solve(schol_y, z)
    quad_rev = 0.0
    quad_fwd = 0.0
    for j in range(m):
        quad_rev += res[j] * z[j]
        quad_fwd += xi[j] * xi[j]
    log_a = (-(scal_y[0] - scal_x[0]) / kT - 0.5 * quad_rev - 0.5 * lsy
             + 0.5 * quad_fwd + 0.5 * scal_x[2] + ljy - scal_x[1])
    out[0] = log_a
    if log_a >= 0.0 or u < math.exp(log_a):
        return 1
    return 0
