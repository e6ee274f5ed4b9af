"""Batched hinged Metropolis step on the constraint manifold: realizations as SIMD lanes.

The step of :func:`polyfem.kernels.hinged_manifold._run_one` (the chain proposal projected
back onto the hinged states y_N = y_0 by turning the section rotations; docs/model.md
section 10.5) for a batch of up to ``LANES`` realizations at once, in the flat lane-strided
layout of :mod:`polyfem.kernels.metropolis_batched`, whose lane routines it reuses for the
noise, the block-Cholesky solve, the element loop with its factorisations and the reverse
quadratic form. Each lane performs the IEEE operations of the single-realization kernel
in the same order, so a lane gives *bitwise* its numbers for the same noise rows
(tests/test_hinged_batched.py).

The projection is a Newton iteration per lane with its own number of iterations: every
iteration rebuilds all lanes, a lane that has converged (or failed) keeps its alpha, so
that its rebuilt state stays bitwise the one it converged to, and the loop ends when no
lane is still iterating. The reverse projection (the reverse check) runs for the lanes
whose Metropolis test accepted.

Scope: isotropic friction and the built-in linear Reissner law (MODE_FAST), as the
batched chain step; anything else, and a single realization, is passed on unchanged to
:func:`polyfem.kernels.hinged_manifold.run_block`.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from . import hinged_manifold
from .element import MODE_FAST
from .hinged_manifold import PROJECTION_ITERATIONS, PROJECTION_TOL, REVERSE_TOL
from .metropolis import (
    C_INDEF,
    C_NEWTON,
    C_NEWTON_FAIL,
    C_REJECT,
    C_REVERSE,
    C_STEPS,
    N_COUNTERS,
    STATUS_FAILED,
    STATUS_OK,
)
from .metropolis_batched import (
    E_C,
    E_S,
    LANES,
    NF,
    U,
    W,
    _blend,
    _block3_solve,
    _elements,
    _factor_impulse,
    _load_dofs,
    _potential,
    _quadratic,
    _store_lanes,
    _symmetric_matvec,
    _symmetric_matvec_shared,
)
from .trig import REDUCE_LIMIT, cos_sin_reduced

__all__ = ["LANES", "batchable", "run_block_batched", "run_block_batched_parallel"]

_opts = dict(cache=True, nogil=True, error_model="numpy")


@njit(**_opts)
def _element_trig(q, er, e, nl):
    """cos, sin of element e's mean section rotation of q into er's E_C, E_S, as
    trig.cos_sin (element.mean_rotation_trig): the reduced polynomial in a lane loop,
    libm for any lane beyond trig.REDUCE_LIMIT."""
    o = U(NF * W * e)
    xo = U(3 * W * e)
    for ln in range(U(nl)):
        er[o + E_C + ln], er[o + E_S + ln] = cos_sin_reduced(
            0.5 * (q[xo + U(2 * W) + ln] + q[xo + U(5 * W) + ln]))
    for ln in range(U(nl)):
        p = 0.5 * (q[xo + U(2 * W) + ln] + q[xo + U(5 * W) + ln])
        if not abs(p) <= REDUCE_LIMIT:
            er[o + E_C + ln] = math.cos(p)
            er[o + E_S + ln] = math.sin(p)


@njit(**_opts)
def _chord_components(q, er, l0, nl, a, b):
    """hinged_manifold.chord_components lane by lane (trig from er's E_C, E_S)."""
    for e in range(l0.shape[0]):
        o = U(NF * W * e)
        xo = U(3 * W * e)
        oe = U(W * e)
        le = l0[e]
        for ln in range(U(nl)):
            c = er[o + E_C + ln]
            s = er[o + E_S + ln]
            dx = q[xo + U(3 * W) + ln] - q[xo + ln]
            dy = q[xo + U(4 * W) + ln] - q[xo + U(W) + ln]
            a[oe + ln] = (dx * c + dy * s) / le
            b[oe + ln] = (-dx * s + dy * c) / le


@njit(**_opts)
def _chain_increment(dq, er, l0, a, b, nn, nl, dpsi, da, db):
    """hinged_manifold.chain_increment lane by lane."""
    for i in range(nn):
        o = U(W * i)
        od = U(W * (3 * i + 2))
        for ln in range(U(nl)):
            dpsi[o + ln] = dq[od + ln]
    for e in range(l0.shape[0]):
        o = U(NF * W * e)
        xo = U(3 * W * e)
        oe = U(W * e)
        le = l0[e]
        for ln in range(U(nl)):
            c = er[o + E_C + ln]
            s = er[o + E_S + ln]
            ddx = dq[xo + U(3 * W) + ln] - dq[xo + ln]
            ddy = dq[xo + U(4 * W) + ln] - dq[xo + U(W) + ln]
            dpb = 0.5 * (dpsi[oe + ln] + dpsi[oe + U(W) + ln])
            da[oe + ln] = (ddx * c + ddy * s) / le + b[oe + ln] * dpb
            db[oe + ln] = (-ddx * s + ddy * c) / le - a[oe + ln] * dpb


@njit(**_opts)
def _node_increment(er, l0, a, b, dpsi, da, db, dr0x, nn, nl, out):
    """hinged_manifold.node_increment lane by lane, dr0y = 0 (dr0x per lane)."""
    for i in range(nn):
        o = U(W * (3 * i + 2))
        oi = U(W * i)
        for ln in range(U(nl)):
            out[o + ln] = dpsi[oi + ln]
    for ln in range(U(nl)):
        out[ln] = dr0x[ln]
        out[U(W) + ln] = 0.0
    for e in range(l0.shape[0]):
        o = U(NF * W * e)
        xo = U(3 * W * e)
        oe = U(W * e)
        le = l0[e]
        for ln in range(U(nl)):
            c = er[o + E_C + ln]
            s = er[o + E_S + ln]
            dpb = 0.5 * (dpsi[oe + ln] + dpsi[oe + U(W) + ln])
            u = le * (da[oe + ln] - b[oe + ln] * dpb)
            v = le * (db[oe + ln] + a[oe + ln] * dpb)
            out[xo + U(3 * W) + ln] = out[xo + ln] + u * c - v * s
            out[xo + U(4 * W) + ln] = out[xo + U(W) + ln] + u * s + v * c


@njit(**_opts)
def _rotation_direction(q, weight_end, nn, nl, out, g):
    """hinged_manifold.rotation_direction lane by lane: out (nn, W), G_B into g."""
    for ln in range(U(nl)):
        g[ln] = 0.0
    for i in range(nn):
        o = U(W * i)
        w = weight_end if (i == 0 or i == nn - 1) else 1.0
        for ln in range(U(nl)):
            d = 0.0
            if i > 0:
                d += 0.5 * (q[U(W * (3 * i)) + ln] - q[U(W * (3 * i - 3)) + ln])
            if i < nn - 1:
                d += 0.5 * (q[U(W * (3 * i + 3)) + ln] - q[U(W * (3 * i)) + ln])
            out[o + ln] = w * d
            g[ln] += w * d * d


@njit(**_opts)
def _rebuild(q, l0, a, b, dpsi, da, db, dr0x, direction, alpha, n, nn, nl, out, er, cval,
             slope):
    """hinged_manifold.rebuild lane by lane (dr0y = 0): the state at zeta(q) + (dr_0,
    dpsi + alpha direction, da, db) into out, the cos, sin of its mean rotations into er's
    E_C, E_S, c = y_N - y_0 into cval and dc/dalpha into slope."""
    for i in range(nn):
        o = U(W * (3 * i + 2))
        oi = U(W * i)
        for ln in range(U(nl)):
            out[o + ln] = q[o + ln] + dpsi[oi + ln] + alpha[ln] * direction[oi + ln]
    for ln in range(U(nl)):
        out[ln] = q[ln] + dr0x[ln]
        out[U(W) + ln] = q[U(W) + ln] + 0.0
        slope[ln] = 0.0
    for e in range(l0.shape[0]):
        o = U(NF * W * e)
        xo = U(3 * W * e)
        oe = U(W * e)
        le = l0[e]
        _element_trig(out, er, e, nl)
        for ln in range(U(nl)):
            cc = er[o + E_C + ln]
            ss = er[o + E_S + ln]
            an = a[oe + ln] + da[oe + ln]
            bn = b[oe + ln] + db[oe + ln]
            dx = le * (an * cc - bn * ss)
            dy = le * (an * ss + bn * cc)
            out[xo + U(3 * W) + ln] = out[xo + ln] + dx
            out[xo + U(4 * W) + ln] = out[xo + U(W) + ln] + dy
            slope[ln] += dx * 0.5 * (direction[oe + ln] + direction[oe + U(W) + ln])
    for ln in range(U(nl)):
        cval[ln] = out[U(W * (n - 2)) + ln] - out[U(W) + ln]


@njit(**_opts)
def _project(q, l0, a, b, dpsi, da, db, dr0x, direction, tol, n, nn, nl, active, out, er,
             ok, its):
    """hinged_manifold.project for the lanes with ``active`` set: Newton from alpha = 0,
    each lane with its own iteration count; ok, its per lane (inactive lanes: False, 0).
    The held y_N of a converged lane is set to q's."""
    alpha = np.zeros(W)
    cval = np.zeros(W)
    slope = np.zeros(W)
    going = np.zeros(W, np.bool_)
    for ln in range(nl):
        going[ln] = active[ln]
        ok[ln] = False
        its[ln] = 0
    for it in range(PROJECTION_ITERATIONS):
        _rebuild(q, l0, a, b, dpsi, da, db, dr0x, direction, alpha, n, nn, nl, out, er,
                 cval, slope)
        more = False
        for ln in range(nl):
            if not going[ln]:
                continue
            cv = cval[ln]
            sl = slope[ln]
            if not math.isfinite(cv):
                going[ln] = False
                its[ln] = it + 1
            elif abs(cv) <= tol:
                going[ln] = False
                ok[ln] = True
                its[ln] = it + 1
            elif sl == 0.0 or not math.isfinite(sl):
                going[ln] = False
                its[ln] = it + 1
            else:
                alpha[ln] -= cv / sl
                more = True
        if not more:
            break
    for ln in range(nl):
        if going[ln]:
            its[ln] = PROJECTION_ITERATIONS     # did not converge
        if ok[ln]:
            out[U(W * (n - 2)) + ln] = q[U(W * (n - 2)) + ln]


@njit(**_opts)
def _translate_x(v, anchor, p, s, sign, nl):
    """hinged_manifold.translate_x lane by lane."""
    t = np.zeros(W)
    for i in range(anchor.shape[0]):
        o = U(W * (3 * i))
        ai = anchor[i]
        for ln in range(U(nl)):
            t[ln] += ai * (p[o + ln] + sign * s[o + ln])
    for i in range(anchor.shape[0]):
        o = U(W * (3 * i))
        ai = anchor[i]
        for ln in range(U(nl)):
            t[ln] -= ai * v[o + ln]
    for i in range(anchor.shape[0]):
        o = U(W * (3 * i))
        for ln in range(U(nl)):
            v[o + ln] += t[ln]


@njit(**_opts)
def _run_lanes(b0, nl, q, fq, counters, noise, dt, kT, fext, cband, free, l0, params,
               weight_end, anchor, record_every, record_dofs, records, status):
    """Advance realizations b0 .. b0 + nl - 1 (nl <= W) together (arguments:
    hinged_manifold._run_one)."""
    n = q.shape[1]
    nn = n // 3
    nel = l0.shape[0]
    nsteps = noise.shape[1]
    width = noise.shape[2]
    h = dt
    kth = kT * h
    inv_l0 = np.empty(nel)
    for e in range(nel):
        inv_l0[e] = 1.0 / l0[e]
    c2 = 2.0 * cband
    length = 0.0
    for e in range(nel):
        length += l0[e]
    mean_l0 = length / nel
    tol = PROJECTION_TOL * length
    load_dofs = _load_dofs(free, fext)
    x = np.zeros(n * W)
    fx = np.zeros(n * W)
    ex = np.zeros(nel * NF * W)
    sig_x = np.zeros(6 * n * W)
    jac_x = np.zeros(6 * n * W)
    ax = np.zeros(nel * W)
    bx = np.zeros(nel * W)
    dir_x = np.zeros(nn * W)
    y = np.zeros(n * W)
    fy = np.zeros(n * W)
    ey = np.zeros(nel * NF * W)
    sig_y = np.zeros(6 * n * W)
    jac_y = np.zeros(6 * n * W)
    ay = np.zeros(nel * W)
    by = np.zeros(nel * W)
    dir_y = np.zeros(nn * W)
    xr = np.zeros(n * W)
    er_r = np.zeros(nel * NF * W)
    km = np.zeros(6 * n * W)
    z = np.zeros(width * W)
    eta = np.zeros(n * W)
    dq = np.zeros(n * W)
    back = np.zeros(n * W)
    phi = np.zeros(n * W)
    tmp = np.zeros(n * W)
    dpsi = np.zeros(nn * W)
    da = np.zeros(nel * W)
    db = np.zeros(nel * W)
    dr0 = np.zeros(W)
    en = np.zeros(W)
    ux = np.zeros(W)
    uy = np.zeros(W)
    gx = np.zeros(W)
    gy = np.zeros(W)
    ldw = np.zeros(6 * W)
    ldsx = np.zeros(W)
    ldjx = np.zeros(W)
    ldsy = np.zeros(W)
    ldjy = np.zeros(W)
    qr = np.zeros(W)
    qf = np.zeros(W)
    ok_s = np.zeros(W, np.bool_)
    ok_j = np.zeros(W, np.bool_)
    ok_p = np.zeros(W, np.bool_)
    ok_r = np.zeros(W, np.bool_)
    its = np.zeros(W, np.int64)
    all_lanes = np.zeros(W, np.bool_)
    going = np.zeros(W, np.bool_)
    accept = np.zeros(W, np.bool_)
    cnt = np.zeros((W, N_COUNTERS), np.int64)
    for ln in range(nl):
        all_lanes[ln] = True
        status[b0 + ln] = STATUS_OK
        for i in range(n):
            x[W * i + ln] = q[b0 + ln, i]
    # the current state: trig, f, U, K_m, factors, G_B and its direction, chords
    for e in range(nel):
        _element_trig(x, ex, e, nl)
    _elements(x, ex, l0, inv_l0, params, cband, c2, h, kth, free, n, nl, fx, km, en, sig_x,
              jac_x, ok_s, ok_j, ldw, ldsx, ldjx)
    _potential(en, x, load_dofs, fext, nl, ux)
    _rotation_direction(x, weight_end, nn, nl, dir_x, gx)
    failed = False
    for ln in range(nl):
        if not ok_s[ln] or not gx[ln] > 0.0:
            status[b0 + ln] = STATUS_FAILED
            failed = True
    if failed:
        return
    _chord_components(x, ex, l0, nl, ax, bx)
    rec = 0
    sqrt2 = math.sqrt(2.0)
    for step in range(nsteps):
        for ln in range(nl):
            for j in range(width):
                z[W * j + ln] = noise[b0 + ln, step, j]
        # ---- the linear increment dq on the free DOFs (held y_0, y_N: 0)
        _factor_impulse(z, sig_x, free, n, nl, eta, qf)
        for i in range(n):
            o = U(W * i)
            if free[i]:
                fe = fext[i]
                for ln in range(U(nl)):
                    dq[o + ln] = h * (fe - fx[o + ln]) + eta[o + ln]
            else:
                for ln in range(U(nl)):
                    dq[o + ln] = 0.0
        _block3_solve(jac_x, dq, n, nl)
        for i in range(n):
            if not free[i]:
                o = U(W * i)
                for ln in range(U(nl)):
                    dq[o + ln] = 0.0
        # ---- its chain increment v, projected along B dc_x^T
        _chain_increment(dq, ex, l0, ax, bx, nn, nl, dpsi, da, db)
        for ln in range(nl):
            dr0[ln] = dq[ln]
        _project(x, l0, ax, bx, dpsi, da, db, dr0, dir_x, tol, n, nn, nl, all_lanes, y, ey,
                 ok_p, its)
        for ln in range(nl):
            cnt[ln, C_NEWTON] += its[ln]
            accept[ln] = False
            if not ok_p[ln]:
                cnt[ln, C_NEWTON_FAIL] += 1
        _translate_x(y, anchor, x, dq, 1.0, nl)
        _elements(y, ey, l0, inv_l0, params, cband, c2, h, kth, free, n, nl, fy, km, en,
                  sig_y, jac_y, ok_s, ok_j, ldw, ldsy, ldjy)
        _potential(en, y, load_dofs, fext, nl, uy)
        _rotation_direction(y, weight_end, nn, nl, dir_y, gy)
        # ---- the reverse increment: w = zeta(x) - zeta(y), its tangent part v' at y
        _chord_components(y, ey, l0, nl, ay, by)
        for i in range(nn):
            o = U(W * (3 * i + 2))
            oi = U(W * i)
            for ln in range(U(nl)):
                dpsi[oi + ln] = x[o + ln] - y[o + ln]
        for e in range(nel):
            oe = U(W * e)
            for ln in range(U(nl)):
                da[oe + ln] = ax[oe + ln] - ay[oe + ln]
                db[oe + ln] = bx[oe + ln] - by[oe + ln]
        for ln in range(nl):
            dr0[ln] = x[ln] - y[ln]
        _node_increment(ey, l0, ay, by, dpsi, da, db, dr0, nn, nl, back)
        for ln in range(nl):
            beta = (back[U(W * (n - 2)) + ln] - back[U(W) + ln]) / gy[ln]
            for i in range(nn):
                dpsi[W * i + ln] -= beta * dir_y[W * i + ln]
        _node_increment(ey, l0, ay, by, dpsi, da, db, dr0, nn, nl, back)
        _translate_x(back, anchor, x, y, -1.0, nl)
        # ---- reverse_quadratic: eta' = J(y) dq' + h (f(y) - F), its Sigma(y) norm
        for i in range(n):
            if not free[i]:
                o = U(W * i)
                for ln in range(U(nl)):
                    back[o + ln] = 0.0
        _symmetric_matvec_shared(cband, back, phi, nl)
        _symmetric_matvec(km, back, tmp, n, nl)
        for i in range(n):
            o = U(W * i)
            if free[i]:
                fe = fext[i]
                for ln in range(U(nl)):
                    phi[o + ln] = phi[o + ln] + h * tmp[o + ln] + h * (fy[o + ln] - fe)
            else:
                for ln in range(U(nl)):
                    phi[o + ln] = 0.0
        _quadratic(sig_y, phi, tmp, n, nl, qr)
        any_accept = False
        for ln in range(nl):
            going[ln] = False
            if not ok_p[ln]:
                continue
            if ok_s[ln] and ok_j[ln] and math.isfinite(uy[ln]) and gy[ln] > 0.0:
                log_a = (-(uy[ln] - ux[ln]) / kT - 0.5 * qr[ln] - 0.5 * ldsy[ln] + ldjy[ln]
                         + 0.5 * qf[ln] + 0.5 * ldsx[ln] - ldjx[ln] + math.log(gx[ln])
                         - math.log(gy[ln]))
                if math.isfinite(log_a):
                    u = 0.5 * math.erfc(-noise[b0 + ln, step, n] / sqrt2)
                    going[ln] = u > 0.0 and math.log(u) < log_a
                    any_accept = any_accept or going[ln]
            else:
                cnt[ln, C_INDEF] += 1
        if any_accept:
            # the reverse projection of the accepted lanes must return to x
            _project(y, l0, ay, by, dpsi, da, db, dr0, dir_y, tol, n, nn, nl, going, xr, er_r,
                     ok_r, its)
            _translate_x(xr, anchor, y, back, 1.0, nl)
            for ln in range(nl):
                if not going[ln]:
                    continue
                cnt[ln, C_NEWTON] += its[ln]
                home = ok_r[ln]
                if home:
                    for i in range(n):
                        lim = REVERSE_TOL if (i % 3) == 2 else REVERSE_TOL * mean_l0
                        if not (abs(xr[W * i + ln] - x[W * i + ln]) <= lim):
                            home = False
                if home:
                    accept[ln] = True
                else:
                    cnt[ln, C_REVERSE] += 1
        n_acc = 0
        for ln in range(nl):
            if accept[ln]:
                n_acc += 1
                ux[ln] = uy[ln]
                ldsx[ln] = ldsy[ln]
                ldjx[ln] = ldjy[ln]
                gx[ln] = gy[ln]
            else:
                cnt[ln, C_REJECT] += 1
            cnt[ln, C_STEPS] += 1
        if n_acc == nl:
            x, y = y, x
            fx, fy = fy, fx
            ex, ey = ey, ex
            sig_x, sig_y = sig_y, sig_x
            jac_x, jac_y = jac_y, jac_x
            ax, ay = ay, ax
            bx, by = by, bx
            dir_x, dir_y = dir_y, dir_x
        elif n_acc > 0:
            _blend(x, y, accept)
            _blend(fx, fy, accept)
            _blend(ex, ey, accept)
            _blend(sig_x, sig_y, accept)
            _blend(jac_x, jac_y, accept)
            _blend(ax, ay, accept)
            _blend(bx, by, accept)
            _blend(dir_x, dir_y, accept)
        if record_every > 0 and (step + 1) % record_every == 0:
            for ln in range(nl):
                for j in range(record_dofs.shape[0]):
                    records[b0 + ln, rec, j] = x[W * record_dofs[j] + ln]
            rec += 1
    _store_lanes(b0, nl, x, fx, cnt, q, fq, counters)


@njit(**_opts)
def _run_serial(lanes, q, fq, counters, noise, dt, kT, fext, cband, free, l0, params,
                weight_end, anchor, record_every, record_dofs, records, status):
    nb = q.shape[0]
    for b0 in range(0, nb, lanes):
        _run_lanes(b0, min(lanes, nb - b0), q, fq, counters, noise, dt, kT, fext, cband, free,
                   l0, params, weight_end, anchor, record_every, record_dofs, records, status)
    return 0


@njit(cache=True, nogil=True, error_model="numpy", parallel=True)
def _run_parallel(per, q, fq, counters, noise, dt, kT, fext, cband, free, l0, params,
                  weight_end, anchor, record_every, record_dofs, records, status):
    nb = q.shape[0]
    nbatch = -(-nb // per)
    for ib in prange(nbatch):
        b0 = ib * per
        _run_lanes(b0, min(per, nb - b0), q, fq, counters, noise, dt, kT, fext, cband, free,
                   l0, params, weight_end, anchor, record_every, record_dofs, records, status)
    return 0


def batchable(aniso, measure, batch) -> bool:
    """Whether :func:`run_block_batched` runs the lanes (else it falls back)."""
    return batch > 1 and aniso.shape[0] == 0 and int(measure) == MODE_FAST


def run_block_batched(q, fq, counters, noise, dt, kT, fext, cband, aniso, free, l0, params,
                      response, measure, weight_end, anchor, record_every, record_dofs,
                      records, status, lanes=LANES):
    """:func:`polyfem.kernels.hinged_manifold.run_block` (same arguments, same numbers),
    ``lanes`` (<= LANES) realizations at a time in SIMD lanes; falls back to it where
    :func:`batchable` is false."""
    if not batchable(aniso, measure, q.shape[0]):
        return hinged_manifold.run_block(q, fq, counters, noise, dt, kT, fext, cband, aniso,
                                         free, l0, params, response, measure, weight_end,
                                         anchor, record_every, record_dofs, records, status)
    lanes = int(lanes)
    if not 1 <= lanes <= W:
        raise ValueError(f"lanes must be an integer in [1, {W}]; got {lanes}")
    return _run_serial(lanes, q, fq, counters, noise, dt, kT, fext, cband, free, l0, params,
                       weight_end, anchor, record_every, record_dofs, records, status)


def run_block_batched_parallel(q, fq, counters, noise, dt, kT, fext, cband, aniso, free, l0,
                               params, response, measure, weight_end, anchor, record_every,
                               record_dofs, records, status):
    """As :func:`run_block_batched`, the SIMD batches spread over numba threads
    (:func:`polyfem.kernels.hinged_manifold.run_block_parallel` where it falls back)."""
    if not batchable(aniso, measure, q.shape[0]):
        return hinged_manifold.run_block_parallel(q, fq, counters, noise, dt, kT, fext, cband,
                                                  aniso, free, l0, params, response, measure,
                                                  weight_end, anchor, record_every,
                                                  record_dofs, records, status)
    # full batches of W lanes, spread over the threads; up to W realizations run as one
    # batch on this thread. A batch of fewer lanes costs nearly as much per step as a full
    # one (benchmarks/bench_hinged_batched.py: 8 realizations as two 4-lane batches on two
    # threads took 4.05 us per realization-step, as one 8-lane batch on one core 2.01 us)
    if q.shape[0] <= W:
        return _run_serial(W, q, fq, counters, noise, dt, kT, fext, cband, free, l0, params,
                           weight_end, anchor, record_every, record_dofs, records, status)
    return _run_parallel(W, q, fq, counters, noise, dt, kT, fext, cband, free, l0, params,
                         weight_end, anchor, record_every, record_dofs, records, status)
