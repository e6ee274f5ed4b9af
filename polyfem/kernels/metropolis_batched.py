"""Batched Metropolis chain step: realizations as the innermost (SIMD) array axis.

The same step as :func:`polyfem.kernels.metropolis._run_one_strain` (the
Metropolis-adjusted backward-Euler proposal along the chain coordinates, no Newton
solve; docs/model.md section 10.1), for a batch of ``lanes`` realizations at once:
every state array carries the lane as its last, contiguous axis (x (n, L), the bands
(6, n, L), the element data (nel, L)), and every loop -- the impulse, the banded
block-Cholesky factorisations and solves, the chain update, the element loop with the
force, energy and material band K_m, the reverse increment -- runs over the lanes
innermost, so LLVM can vectorise across realizations.

Each lane performs the IEEE operations of the single-realization kernel in the same
order (fastmath off, no contraction into FMAs), so a lane gives *bitwise* the numbers
of ``_run_one_strain`` for the same noise rows (tests/test_metropolis_batched.py).
Terms that the single kernel multiplies by an exact zero (the off-diagonal entries of
the linear law's section tangent, the zero entries of the curvature gradient) are left
out; they could only change the sign of an exact zero.

Work done once per step instead of twice (exactly):

* the strain gradients B_e(y) and the trigonometry of the proposal's mean section
  rotations are computed in one element loop with its force and energy, and kept: if
  y is accepted they are the next step's B_e(x) for the stress noise (the single
  kernel recomputes them in ``beam_force``, ``material_band`` and ``_fdt_impulse``);
* h K_m(y) is formed once for both Sigma(y) and J(y); the factors of Sigma and J at y
  become those at x on acceptance (as in the single kernel);
* an accepted batch swaps the proposal and state buffers instead of copying them.

Scope: isotropic friction, Reissner strains with the built-in linear law (MODE_FAST),
fixed DOFs on node 0 (free and grafted ends; the caller's ``strain_proposal``).
Anything else (anisotropic friction, the chord measure, a custom law, the Cartesian
Newton proposal) is passed on unchanged to :func:`polyfem.kernels.metropolis.run_block`.
"""
from __future__ import annotations

import math

import numpy as np
from numba import get_num_threads, njit, prange

from . import metropolis
from .element import MODE_FAST
from .metropolis import C_INDEF, C_NEWTON, C_REJECT, C_STEPS, N_COUNTERS, STATUS_OK

#: realizations per SIMD batch (the lane axis of every array)
LANES = 8

_opts = dict(cache=True, nogil=True, error_model="numpy")


@njit(**_opts)
def _block3_cholesky(ab, ok):
    """:func:`polyfem.kernels.banded.cholesky_block3` lane by lane: ab (6, n, L) in place,
    ok (L,) cleared where a pivot is not positive (the lane's factor is then garbage)."""
    n = ab.shape[1]
    nl = ab.shape[2]
    for i in range(n // 3):
        j = 3 * i
        k = j - 3
        for ln in range(nl):
            s00 = ab[0, j, ln]
            s10 = ab[1, j, ln]
            s20 = ab[2, j, ln]
            s11 = ab[0, j + 1, ln]
            s21 = ab[1, j + 1, ln]
            s22 = ab[0, j + 2, ln]
            if i > 0:
                i00 = ab[0, k, ln]
                p10 = ab[1, k, ln]
                p20 = ab[2, k, ln]
                i11 = ab[0, k + 1, ln]
                p21 = ab[1, k + 1, ln]
                i22 = ab[0, k + 2, ln]
                m00 = ab[3, k, ln] * i00
                m01 = (ab[2, k + 1, ln] - m00 * p10) * i11
                m02 = (ab[1, k + 2, ln] - m00 * p20 - m01 * p21) * i22
                m10 = ab[4, k, ln] * i00
                m11 = (ab[3, k + 1, ln] - m10 * p10) * i11
                m12 = (ab[2, k + 2, ln] - m10 * p20 - m11 * p21) * i22
                m20 = ab[5, k, ln] * i00
                m21 = (ab[4, k + 1, ln] - m20 * p10) * i11
                m22 = (ab[3, k + 2, ln] - m20 * p20 - m21 * p21) * i22
                ab[3, k, ln] = m00
                ab[2, k + 1, ln] = m01
                ab[1, k + 2, ln] = m02
                ab[4, k, ln] = m10
                ab[3, k + 1, ln] = m11
                ab[2, k + 2, ln] = m12
                ab[5, k, ln] = m20
                ab[4, k + 1, ln] = m21
                ab[3, k + 2, ln] = m22
                s00 -= m00 * m00 + m01 * m01 + m02 * m02
                s10 -= m10 * m00 + m11 * m01 + m12 * m02
                s20 -= m20 * m00 + m21 * m01 + m22 * m02
                s11 -= m10 * m10 + m11 * m11 + m12 * m12
                s21 -= m20 * m10 + m21 * m11 + m22 * m12
                s22 -= m20 * m20 + m21 * m21 + m22 * m22
            r00 = 1.0 / math.sqrt(s00)
            l10 = s10 * r00
            l20 = s20 * r00
            t1 = s11 - l10 * l10
            r11 = 1.0 / math.sqrt(t1)
            l21 = (s21 - l20 * l10) * r11
            t2 = s22 - l20 * l20 - l21 * l21
            r22 = 1.0 / math.sqrt(t2)
            ab[0, j, ln] = r00
            ab[1, j, ln] = l10
            ab[2, j, ln] = l20
            ab[0, j + 1, ln] = r11
            ab[1, j + 1, ln] = l21
            ab[0, j + 2, ln] = r22
            ok[ln] = ok[ln] & (s00 > 0.0) & (t1 > 0.0) & (t2 > 0.0) & (t2 < np.inf)


@njit(**_opts)
def _block3_solve(ab, x):
    """:func:`polyfem.kernels.banded.cholesky_solve_block3` lane by lane, x (n, L) in place."""
    n = ab.shape[1]
    nl = ab.shape[2]
    m = n // 3
    for i in range(m):
        j = 3 * i
        k = j - 3
        for ln in range(nl):
            b0 = x[j, ln]
            b1 = x[j + 1, ln]
            b2 = x[j + 2, ln]
            if i > 0:
                y0p = x[k, ln]
                y1p = x[k + 1, ln]
                y2p = x[k + 2, ln]
                b0 -= ab[3, k, ln] * y0p + ab[2, k + 1, ln] * y1p + ab[1, k + 2, ln] * y2p
                b1 -= ab[4, k, ln] * y0p + ab[3, k + 1, ln] * y1p + ab[2, k + 2, ln] * y2p
                b2 -= ab[5, k, ln] * y0p + ab[4, k + 1, ln] * y1p + ab[3, k + 2, ln] * y2p
            y0 = b0 * ab[0, j, ln]
            y1 = (b1 - ab[1, j, ln] * y0) * ab[0, j + 1, ln]
            y2 = (b2 - ab[2, j, ln] * y0 - ab[1, j + 1, ln] * y1) * ab[0, j + 2, ln]
            x[j, ln] = y0
            x[j + 1, ln] = y1
            x[j + 2, ln] = y2
    for i in range(m - 1, -1, -1):
        j = 3 * i
        for ln in range(nl):
            c0 = x[j, ln]
            c1 = x[j + 1, ln]
            c2 = x[j + 2, ln]
            if i < m - 1:
                x0n = x[j + 3, ln]
                x1n = x[j + 4, ln]
                x2n = x[j + 5, ln]
                c0 -= ab[3, j, ln] * x0n + ab[4, j, ln] * x1n + ab[5, j, ln] * x2n
                c1 -= ab[2, j + 1, ln] * x0n + ab[3, j + 1, ln] * x1n + ab[4, j + 1, ln] * x2n
                c2 -= ab[1, j + 2, ln] * x0n + ab[2, j + 2, ln] * x1n + ab[3, j + 2, ln] * x2n
            x2 = c2 * ab[0, j + 2, ln]
            x1 = (c1 - ab[1, j + 1, ln] * x2) * ab[0, j + 1, ln]
            x0 = (c0 - ab[1, j, ln] * x1 - ab[2, j, ln] * x2) * ab[0, j, ln]
            x[j, ln] = x0
            x[j + 1, ln] = x1
            x[j + 2, ln] = x2


@njit(**_opts)
def _log_det(ab, out):
    """log det A per lane from the block-Cholesky factor (diagonal holds 1/L_ii)."""
    nl = ab.shape[2]
    for ln in range(nl):
        out[ln] = 0.0
    for j in range(ab.shape[1]):
        for ln in range(nl):
            out[ln] -= 2.0 * math.log(ab[0, j, ln])


@njit(**_opts)
def _quadratic(factor, v, tmp, out):
    """out[ln] = v_l^T A_l^-1 v_l with the factor of A (as metropolis._quadratic)."""
    n = v.shape[0]
    nl = v.shape[1]
    for i in range(n):
        for ln in range(nl):
            tmp[i, ln] = v[i, ln]
    _block3_solve(factor, tmp)
    for ln in range(nl):
        out[ln] = 0.0
    for i in range(n):
        for ln in range(nl):
            out[ln] += v[i, ln] * tmp[i, ln]


@njit(**_opts)
def _symmetric_matvec_shared(ab, x, y):
    """y = A x for one symmetric lower band A (6, n) shared by all lanes (banded.symmetric_matvec)."""
    w = ab.shape[0] - 1
    n = ab.shape[1]
    nl = x.shape[1]
    for i in range(n):
        d = ab[0, i]
        for ln in range(nl):
            y[i, ln] = d * x[i, ln]
    for k in range(1, w + 1):
        for j in range(n - k):
            v = ab[k, j]
            for ln in range(nl):
                y[j + k, ln] += v * x[j, ln]
                y[j, ln] += v * x[j + k, ln]


@njit(**_opts)
def _symmetric_matvec(ab, x, y):
    """y = A_l x_l for per-lane symmetric lower bands ab (6, n, L)."""
    w = ab.shape[0] - 1
    n = ab.shape[1]
    nl = x.shape[1]
    for i in range(n):
        for ln in range(nl):
            y[i, ln] = ab[0, i, ln] * x[i, ln]
    for k in range(1, w + 1):
        for j in range(n - k):
            for ln in range(nl):
                v = ab[k, j, ln]
                y[j + k, ln] += v * x[j, ln]
                y[j, ln] += v * x[j + k, ln]


@njit(**_opts)
def _identity_rows(band, free):
    """banded.identity_rows on every lane."""
    n = band.shape[1]
    w1 = band.shape[0]
    nl = band.shape[2]
    for d in range(n):
        if not free[d]:
            for k in range(w1):
                for ln in range(nl):
                    band[k, d, ln] = 0.0
                if k > 0 and d - k >= 0:
                    for ln in range(nl):
                        band[k, d - k, ln] = 0.0
            for ln in range(nl):
                band[0, d, ln] = 1.0


@njit(**_opts)
def _factor_bands(cb, c2, km, h, kth, free, sig, jac, ok_s, ok_j, lds, ldj):
    """Sigma = kT h (2 C + h K_m) and J = C + h K_m per lane (h K_m formed once for both),
    fixed DOFs identity, factored; log dets into lds, ldj and the success flags into
    ok_s, ok_j (metropolis._noise_covariance and metropolis._jacobian)."""
    nl = km.shape[2]
    for k in range(6):
        for j in range(cb.shape[1]):
            c = cb[k, j]
            cc = c2[k, j]
            for ln in range(nl):
                v = h * km[k, j, ln]
                sig[k, j, ln] = kth * (cc + v)
                jac[k, j, ln] = c + v
    _identity_rows(sig, free)
    _identity_rows(jac, free)
    for ln in range(nl):
        ok_s[ln] = True
        ok_j[ln] = True
    _block3_cholesky(sig, ok_s)
    _block3_cholesky(jac, ok_j)
    _log_det(sig, lds)
    _log_det(jac, ldj)


@njit(**_opts)
def _elements(y, cs, ss, l0, inv_l0, params, f, km, grad, energy):
    """Force f (n, L), elastic energy (L,), the material band K_m (6, n, L) and the strain
    gradient data grad (4, nel, L) = (c/l0, s/l0, b/2, a/2) of the Reissner chain with the
    linear law, in one element loop (cs, ss (nel, L): cos, sin of the mean section rotation).

    Per lane these are the operations of element.beam_force (MODE_FAST) and
    metropolis.material_band: with B_e's rows
    da = (-c/l0, -s/l0, b/2, c/l0, s/l0, b/2), db = (s/l0, -c/l0, -a/2, -s/l0, c/l0, -a/2),
    dkappa = (0, 0, -1/l0, 0, 0, 1/l0), K_m += l0 [EA da da^T + kGA db db^T + EI dk dk^T]."""
    n = y.shape[0]
    nl = y.shape[1]
    for i in range(n):
        for ln in range(nl):
            f[i, ln] = 0.0
    for k in range(6):
        for i in range(n):
            for ln in range(nl):
                km[k, i, ln] = 0.0
    for ln in range(nl):
        energy[ln] = 0.0
    for e in range(l0.shape[0]):
        i0 = 3 * e
        le = l0[e]
        inv = inv_l0[e]
        ea = params[e, 0]
        ga = params[e, 1]
        ei = params[e, 2]
        for ln in range(nl):
            c = cs[e, ln]
            s = ss[e, ln]
            dx = y[i0 + 3, ln] - y[i0, ln]
            dy = y[i0 + 4, ln] - y[i0 + 1, ln]
            a = (dx * c + dy * s) * inv
            b = (-dx * s + dy * c) * inv
            kap = (y[i0 + 5, ln] - y[i0 + 2, ln]) * inv
            pa = ea * (a - 1.0)
            pb = ga * b
            m = ei * kap
            fz0 = pa * c - pb * s
            fz1 = pa * s + pb * c
            fz2 = le * (pa * b - pb * a)
            energy[ln] += 0.5 * le * (ea * (a - 1.0) ** 2 + ga * b * b + ei * kap * kap)
            f[i0, ln] -= fz0
            f[i0 + 1, ln] -= fz1
            f[i0 + 2, ln] += 0.5 * fz2 - m
            f[i0 + 3, ln] += fz0
            f[i0 + 4, ln] += fz1
            f[i0 + 5, ln] += 0.5 * fz2 + m
            ci = c * inv
            si = s * inv
            hb = 0.5 * b
            ha = 0.5 * a
            grad[0, e, ln] = ci
            grad[1, e, ln] = si
            grad[2, e, ln] = hb
            grad[3, e, ln] = ha
            # rows of B_e: da = (-ci, -si, hb, ci, si, hb), db = (si, -ci, -ha, -si, ci, -ha)
            a0 = -ci * ea
            a1 = -si * ea
            a2 = hb * ea
            a3 = ci * ea
            a4 = si * ea
            b0 = si * ga
            b1 = -ci * ga
            b2 = -ha * ga
            b3 = -si * ga
            b4 = ci * ga
            k2 = -inv * ei
            k5 = inv * ei
            # column 0 (local DOF 0) ... column 5: band[a - b, i0 + b] += l0 v_ab, a >= b
            km[0, i0, ln] += le * (a0 * -ci + b0 * si)
            km[1, i0, ln] += le * (a1 * -ci + b1 * si)
            km[2, i0, ln] += le * (a2 * -ci + b2 * si)
            km[3, i0, ln] += le * (a3 * -ci + b3 * si)
            km[4, i0, ln] += le * (a4 * -ci + b4 * si)
            km[5, i0, ln] += le * (a2 * -ci + b2 * si)
            km[0, i0 + 1, ln] += le * (a1 * -si + b1 * -ci)
            km[1, i0 + 1, ln] += le * (a2 * -si + b2 * -ci)
            km[2, i0 + 1, ln] += le * (a3 * -si + b3 * -ci)
            km[3, i0 + 1, ln] += le * (a4 * -si + b4 * -ci)
            km[4, i0 + 1, ln] += le * (a2 * -si + b2 * -ci)
            km[0, i0 + 2, ln] += le * (a2 * hb + b2 * -ha + k2 * -inv)
            km[1, i0 + 2, ln] += le * (a3 * hb + b3 * -ha)
            km[2, i0 + 2, ln] += le * (a4 * hb + b4 * -ha)
            km[3, i0 + 2, ln] += le * (a2 * hb + b2 * -ha + k5 * -inv)
            km[0, i0 + 3, ln] += le * (a3 * ci + b3 * -si)
            km[1, i0 + 3, ln] += le * (a4 * ci + b4 * -si)
            km[2, i0 + 3, ln] += le * (a2 * ci + b2 * -si)
            km[0, i0 + 4, ln] += le * (a4 * si + b4 * ci)
            km[1, i0 + 4, ln] += le * (a2 * si + b2 * ci)
            km[0, i0 + 5, ln] += le * (a2 * hb + b2 * -ha + k5 * inv)


@njit(**_opts)
def _mean_rotation_trig(x, cs, ss, pbar):
    """cos, sin of every element's mean section rotation (element.mean_rotation_trig)."""
    nl = x.shape[1]
    for e in range(cs.shape[0]):
        for ln in range(nl):
            pbar[e, ln] = 0.5 * (x[3 * e + 2, ln] + x[3 * e + 5, ln])
    _trig(pbar, cs, ss)


@njit(**_opts)
def _trig(angle, cs, ss):
    # libm cos/sin, as the single kernel (a vector polynomial would not be bitwise equal)
    nl = angle.shape[1]
    for e in range(angle.shape[0]):
        for ln in range(nl):
            cs[e, ln] = math.cos(angle[e, ln])
            ss[e, ln] = math.sin(angle[e, ln])


@njit(**_opts)
def _impulse(z, sband, efac, amp, scale, chol, grad, inv_l0, free, eta, xi):
    """eta ~ N(0, Sigma(x)) (metropolis._proposal_impulse, isotropic friction): amp (S z +
    sum_e G_e z_e) plus the stress noise sqrt(kT) h sqrt(l0) B_e^T L_e z_e, with B_e(x)
    from grad (see :func:`_elements`), scale[e] = sqrt(kT) h sqrt(l0_e) and chol (nel, 3) the
    diagonal Cholesky factor sqrt(EA, kGA, EI) of the section tangent; 0 on fixed DOFs."""
    n = eta.shape[0]
    nl = eta.shape[1]
    w = sband.shape[0] - 1
    for i in range(n):
        d = sband[0, i]
        for ln in range(nl):
            eta[i, ln] = d * z[i, ln]
        kmax = w if i >= w else i
        for k in range(1, kmax + 1):
            v = sband[k, i - k]
            for ln in range(nl):
                eta[i, ln] += v * z[i - k, ln]
    nel = efac.shape[0]
    m = efac.shape[2]
    for e in range(nel):
        i0 = 3 * e
        for c in range(m):
            r = n + m * e + c
            for i in range(6):
                g = efac[e, i, c]
                for ln in range(nl):
                    eta[i0 + i, ln] += g * z[r, ln]
    for i in range(n):
        for ln in range(nl):
            eta[i, ln] *= amp
            xi[i, ln] = 0.0
    nth = n + nel * m
    for e in range(nel):
        i0 = 3 * e
        r = nth + 3 * e
        sc = scale[e]
        l00 = chol[e, 0]
        l11 = chol[e, 1]
        l22 = chol[e, 2]
        inv = inv_l0[e]
        for ln in range(nl):
            s0 = l00 * z[r, ln]
            s1 = l11 * z[r + 1, ln]
            s2 = l22 * z[r + 2, ln]
            ci = grad[0, e, ln]
            si = grad[1, e, ln]
            hb = grad[2, e, ln]
            ha = grad[3, e, ln]
            xi[i0, ln] += sc * (-ci * s0 + si * s1)
            xi[i0 + 1, ln] += sc * (-si * s0 + -ci * s1)
            xi[i0 + 2, ln] += sc * (hb * s0 + -ha * s1 + -inv * s2)
            xi[i0 + 3, ln] += sc * (ci * s0 + -si * s1)
            xi[i0 + 4, ln] += sc * (si * s0 + ci * s1)
            xi[i0 + 5, ln] += sc * (hb * s0 + -ha * s1 + inv * s2)
    for i in range(n):
        if free[i]:
            for ln in range(nl):
                eta[i, ln] = eta[i, ln] + xi[i, ln]
        else:
            for ln in range(nl):
                eta[i, ln] = 0.0


@njit(**_opts)
def _chain_update(x, dq, l0, inv_l0, free, y, cx, sx, cy, sy, pn):
    """y = x + dq along the chain coordinates (stepper._curvilinear_update, alpha = 1);
    cx, sx: cos/sin kept at x (in); cy, sy: at y (out)."""
    n = x.shape[0]
    nl = x.shape[1]
    nel = l0.shape[0]
    for i in range(0, n, 3):
        for ln in range(nl):
            y[i + 2, ln] = x[i + 2, ln] + dq[i + 2, ln]
    for ln in range(nl):
        y[0, ln] = x[0, ln] + dq[0, ln]
        y[1, ln] = x[1, ln] + dq[1, ln]
    for e in range(nel):
        i0 = 3 * e
        for ln in range(nl):
            pn[e, ln] = 0.5 * (x[i0 + 2, ln] + x[i0 + 5, ln]) + 0.5 * (dq[i0 + 2, ln] + dq[i0 + 5, ln])
    _trig(pn, cy, sy)
    for e in range(nel):
        i0 = 3 * e
        inv = inv_l0[e]
        le = l0[e]
        for ln in range(nl):
            dx = x[i0 + 3, ln] - x[i0, ln]
            dy = x[i0 + 4, ln] - x[i0 + 1, ln]
            ddx = dq[i0 + 3, ln] - dq[i0, ln]
            ddy = dq[i0 + 4, ln] - dq[i0 + 1, ln]
            dpb = 0.5 * (dq[i0 + 2, ln] + dq[i0 + 5, ln])
            c = cx[e, ln]
            s = sx[e, ln]
            a = (dx * c + dy * s) * inv
            b = (-dx * s + dy * c) * inv
            an = a + ((ddx * c + ddy * s) * inv + b * dpb)
            bn = b + ((-ddx * s + ddy * c) * inv - a * dpb)
            cn = cy[e, ln]
            sn = sy[e, ln]
            y[i0 + 3, ln] = y[i0, ln] + le * (an * cn - bn * sn)
            y[i0 + 4, ln] = y[i0 + 1, ln] + le * (an * sn + bn * cn)
    for i in range(n):
        if not free[i]:
            for ln in range(nl):
                y[i, ln] = x[i, ln] + dq[i, ln]


@njit(**_opts)
def _chain_increment(y, x, l0, inv_l0, cy, sy, cx, sx, out):
    """metropolis.strain_increment lane by lane: the dq with chain_update(y, dq) == x."""
    n = y.shape[0]
    nl = y.shape[1]
    for i in range(0, n, 3):
        for ln in range(nl):
            out[i + 2, ln] = x[i + 2, ln] - y[i + 2, ln]
    for ln in range(nl):
        out[0, ln] = x[0, ln] - y[0, ln]
        out[1, ln] = x[1, ln] - y[1, ln]
    for e in range(l0.shape[0]):
        i0 = 3 * e
        inv = inv_l0[e]
        le = l0[e]
        for ln in range(nl):
            dxy = y[i0 + 3, ln] - y[i0, ln]
            dyy = y[i0 + 4, ln] - y[i0 + 1, ln]
            dxx = x[i0 + 3, ln] - x[i0, ln]
            dyx = x[i0 + 4, ln] - x[i0 + 1, ln]
            c = cy[e, ln]
            s = sy[e, ln]
            ay = (dxy * c + dyy * s) * inv
            by = (-dxy * s + dyy * c) * inv
            ax = (dxx * cx[e, ln] + dyx * sx[e, ln]) * inv
            bx = (-dxx * sx[e, ln] + dyx * cx[e, ln]) * inv
            dpb = 0.5 * (out[i0 + 2, ln] + out[i0 + 5, ln])
            u = (ax - ay - by * dpb) * le
            v = (bx - by + ay * dpb) * le
            out[i0 + 3, ln] = out[i0, ln] + u * c - v * s
            out[i0 + 4, ln] = out[i0 + 1, ln] + u * s + v * c


@njit(**_opts)
def _potential(energy, q, load_dofs, fext, out):
    """U = E - F.q per lane (metropolis._potential; only the free DOFs with a load)."""
    nl = q.shape[1]
    for ln in range(nl):
        out[ln] = energy[ln]
    for j in range(load_dofs.shape[0]):
        d = load_dofs[j]
        f = fext[d]
        for ln in range(nl):
            out[ln] -= f * q[d, ln]


@njit(**_opts)
def _blend(dst, src, mask):
    """dst[..., ln] = src[..., ln] where mask[ln] (a 2-D view)."""
    nl = dst.shape[1]
    for i in range(dst.shape[0]):
        for ln in range(nl):
            if mask[ln]:
                dst[i, ln] = src[i, ln]


@njit(**_opts)
def _run_lanes(b0, nl, q, fq, counters, noise, dt, kT, fext, cband, sband, efac, free, l0, params,
               record_every, record_dofs, records, status):
    """Advance realizations b0 .. b0 + nl - 1 together (arguments: metropolis._run_one_strain)."""
    n = q.shape[1]
    nel = l0.shape[0]
    nsteps = noise.shape[1]
    width = noise.shape[2]
    m = efac.shape[2]
    nth = n + nel * m
    h = dt
    kth = kT * h
    amp = math.sqrt(2.0 * kT * h)
    # per-element constants, computed as the single kernel computes them every step
    inv_l0 = np.empty(nel)
    scale = np.empty(nel)
    chol = np.empty((nel, 3))
    amp_fdt = math.sqrt(max(2.0 * 1.0 - 1.0, 0.0) * kT) * h
    for e in range(nel):
        inv_l0[e] = 1.0 / l0[e]
        scale[e] = amp_fdt * math.sqrt(l0[e])
        chol[e, 0] = math.sqrt(max(params[e, 0], 0.0))
        chol[e, 1] = math.sqrt(max(params[e, 1], 0.0))
        chol[e, 2] = math.sqrt(max(params[e, 2], 0.0))
    c2 = 2.0 * cband
    nload = 0
    for i in range(n):
        if free[i] and fext[i] != 0.0:
            nload += 1
    load_dofs = np.empty(nload, np.int64)
    nload = 0
    for i in range(n):
        if free[i] and fext[i] != 0.0:
            load_dofs[nload] = i
            nload += 1
    # state at x (kept) and proposal y; swapped as a whole when every lane accepts
    x = np.empty((n, nl))
    fx = np.empty((n, nl))
    cxs = np.empty((nel, nl))
    sxs = np.empty((nel, nl))
    gx = np.empty((4, nel, nl))
    sig_x = np.empty((6, n, nl))
    jac_x = np.empty((6, n, nl))
    y = np.empty((n, nl))
    fy = np.empty((n, nl))
    cys = np.empty((nel, nl))
    sys_ = np.empty((nel, nl))
    gy = np.empty((4, nel, nl))
    sig_y = np.empty((6, n, nl))
    jac_y = np.empty((6, n, nl))
    # scratch
    km = np.empty((6, n, nl))
    cst = np.empty((nel, nl))
    sst = np.empty((nel, nl))
    ang = np.empty((nel, nl))
    z = np.empty((width, nl))
    eta = np.empty((n, nl))
    xi = np.empty((n, nl))
    dq = np.empty((n, nl))
    back = np.empty((n, nl))
    phi = np.empty((n, nl))
    tmp = np.empty((n, nl))
    ex = np.empty(nl)
    ey = np.empty(nl)
    ux = np.empty(nl)
    uy = np.empty(nl)
    ldsx = np.empty(nl)
    ldjx = np.empty(nl)
    ldsy = np.empty(nl)
    ldjy = np.empty(nl)
    qr = np.empty(nl)
    qf = np.empty(nl)
    ok_s = np.empty(nl, np.bool_)
    ok_j = np.empty(nl, np.bool_)
    accept = np.empty(nl, np.bool_)
    reject = np.empty(nl, np.bool_)
    cnt = np.zeros((nl, N_COUNTERS), np.int64)
    for ln in range(nl):
        status[b0 + ln] = STATUS_OK
        for i in range(n):
            x[i, ln] = q[b0 + ln, i]
    # the current state: trig (curvilinear = from the state at the start), f, U, B, factors
    _mean_rotation_trig(x, cxs, sxs, ang)
    _elements(x, cxs, sxs, l0, inv_l0, params, fx, km, gx, ex)
    _potential(ex, x, load_dofs, fext, ux)
    _factor_bands(cband, c2, km, h, kth, free, sig_x, jac_x, ok_s, ok_j, ldsx, ldjx)
    rec = 0
    sqrt2 = math.sqrt(2.0)
    for step in range(nsteps):
        for ln in range(nl):
            for j in range(width):
                z[j, ln] = noise[b0 + ln, step, j]
        _impulse(z, sband, efac, amp, scale, chol, gx, inv_l0, free, eta, xi)
        for i in range(n):
            if free[i]:
                fe = fext[i]
                for ln in range(nl):
                    dq[i, ln] = h * (fe - fx[i, ln]) + eta[i, ln]
            else:
                for ln in range(nl):
                    dq[i, ln] = 0.0
        _block3_solve(jac_x, dq)
        for i in range(n):
            if not free[i]:
                for ln in range(nl):
                    dq[i, ln] = 0.0
        _chain_update(x, dq, l0, inv_l0, free, y, cxs, sxs, cys, sys_, ang)
        # force, energy, K_m, B_e at y, with the trig of y's own mean rotations
        _mean_rotation_trig(y, cst, sst, ang)
        _elements(y, cst, sst, l0, inv_l0, params, fy, km, gy, ey)
        _potential(ey, y, load_dofs, fext, uy)
        _factor_bands(cband, c2, km, h, kth, free, sig_y, jac_y, ok_s, ok_j, ldsy, ldjy)
        # reverse increment and its residual Phi' = J(y) dq' + h (f(y) - F)
        _chain_increment(y, x, l0, inv_l0, cys, sys_, cxs, sxs, back)
        for i in range(n):
            if not free[i]:
                for ln in range(nl):
                    back[i, ln] = 0.0
        _symmetric_matvec_shared(cband, back, phi)
        _symmetric_matvec(km, back, tmp)
        for i in range(n):
            if free[i]:
                fe = fext[i]
                for ln in range(nl):
                    phi[i, ln] = phi[i, ln] + h * tmp[i, ln] + h * (fy[i, ln] - fe)
            else:
                for ln in range(nl):
                    phi[i, ln] = 0.0
        _quadratic(sig_y, phi, tmp, qr)
        _quadratic(sig_x, eta, tmp, qf)
        n_acc = 0
        for ln in range(nl):
            acc = False
            if ok_s[ln] and ok_j[ln] and math.isfinite(uy[ln]):
                log_a = (-(uy[ln] - ux[ln]) / kT - 0.5 * qr[ln] - 0.5 * ldsy[ln] + ldjy[ln]
                         + 0.5 * qf[ln] + 0.5 * ldsx[ln] - ldjx[ln] + 2.0 * (0.0 - 0.0))
                if math.isfinite(log_a):
                    u = 0.5 * math.erfc(-noise[b0 + ln, step, nth + 3 * nel] / sqrt2)
                    acc = u > 0.0 and math.log(u) < log_a
            else:
                cnt[ln, C_INDEF] += 1
            accept[ln] = acc
            reject[ln] = not acc
            cnt[ln, C_NEWTON] += 1
            cnt[ln, C_STEPS] += 1
            if acc:
                n_acc += 1
                ux[ln] = uy[ln]
                ldsx[ln] = ldsy[ln]
                ldjx[ln] = ldjy[ln]
            else:
                cnt[ln, C_REJECT] += 1
        if n_acc == nl:
            x, y = y, x
            fx, fy = fy, fx
            cxs, cys = cys, cxs
            sxs, sys_ = sys_, sxs
            gx, gy = gy, gx
            sig_x, sig_y = sig_y, sig_x
            jac_x, jac_y = jac_y, jac_x
        elif n_acc > 0:
            _blend(x, y, accept)
            _blend(fx, fy, accept)
            _blend(cxs, cys, accept)
            _blend(sxs, sys_, accept)
            for k in range(4):
                _blend(gx[k], gy[k], accept)
            for k in range(6):
                _blend(sig_x[k], sig_y[k], accept)
                _blend(jac_x[k], jac_y[k], accept)
        if record_every > 0 and (step + 1) % record_every == 0:
            for ln in range(nl):
                for j in range(record_dofs.shape[0]):
                    records[b0 + ln, rec, j] = x[record_dofs[j], ln]
            rec += 1
    for ln in range(nl):
        for i in range(n):
            q[b0 + ln, i] = x[i, ln]
            fq[b0 + ln, i] = fx[i, ln]
        for c in range(N_COUNTERS):
            counters[b0 + ln, c] += cnt[ln, c]


@njit(**_opts)
def _run_serial(lanes, q, fq, counters, noise, dt, kT, fext, cband, sband, efac, free, l0, params,
                record_every, record_dofs, records, status):
    nb = q.shape[0]
    for b0 in range(0, nb, lanes):
        _run_lanes(b0, min(lanes, nb - b0), q, fq, counters, noise, dt, kT, fext, cband, sband,
                   efac, free, l0, params, record_every, record_dofs, records, status)
    return 0


@njit(cache=True, nogil=True, error_model="numpy", parallel=True)
def _run_parallel(per, q, fq, counters, noise, dt, kT, fext, cband, sband, efac, free, l0,
                  params, record_every, record_dofs, records, status):
    nb = q.shape[0]
    nbatch = -(-nb // per)
    for ib in prange(nbatch):
        b0 = ib * per
        _run_lanes(b0, min(per, nb - b0), q, fq, counters, noise, dt, kT, fext, cband, sband,
                   efac, free, l0, params, record_every, record_dofs, records, status)
    return 0


def batchable(aniso, measure, strain_proposal) -> bool:
    """Whether :func:`run_block_batched` runs the batched kernel (else it falls back)."""
    return bool(strain_proposal) and aniso.shape[0] == 0 and int(measure) == MODE_FAST


def run_block_batched(q, fq, counters, noise, dt, kT, fext, cband, sband, efac, aniso, free, l0,
                      params, response, measure, pos_tol, rot_tol, pos_limit, max_full, max_safe,
                      residual_tol, reversibility_check, strain_proposal, record_every,
                      record_dofs, records, status, lanes=LANES):
    """:func:`polyfem.kernels.metropolis.run_block` (same arguments, same numbers) with the
    chain-coordinate step run ``lanes`` realizations at a time in SIMD lanes; falls back to
    ``run_block`` where :func:`batchable` is false."""
    if not batchable(aniso, measure, strain_proposal):
        return metropolis.run_block(q, fq, counters, noise, dt, kT, fext, cband, sband, efac,
                                    aniso, free, l0, params, response, measure, pos_tol, rot_tol,
                                    pos_limit, max_full, max_safe, residual_tol,
                                    reversibility_check, strain_proposal, record_every,
                                    record_dofs, records, status)
    return _run_serial(int(lanes), q, fq, counters, noise, dt, kT, fext, cband, sband, efac, free,
                       l0, params, record_every, record_dofs, records, status)


def run_block_batched_parallel(q, fq, counters, noise, dt, kT, fext, cband, sband, efac, aniso,
                               free, l0, params, response, measure, pos_tol, rot_tol, pos_limit,
                               max_full, max_safe, residual_tol, reversibility_check,
                               strain_proposal, record_every, record_dofs, records, status,
                               lanes=LANES):
    """As :func:`run_block_batched`, the SIMD batches spread over numba threads
    (:func:`polyfem.kernels.metropolis.run_block_parallel` where it falls back)."""
    if not batchable(aniso, measure, strain_proposal):
        return metropolis.run_block_parallel(q, fq, counters, noise, dt, kT, fext, cband, sband,
                                             efac, aniso, free, l0, params, response, measure,
                                             pos_tol, rot_tol, pos_limit, max_full, max_safe,
                                             residual_tol, reversibility_check, strain_proposal,
                                             record_every, record_dofs, records, status)
    # as many SIMD batches as threads when the batch is small, at most `lanes` lanes each
    per = min(int(lanes), max(1, -(-q.shape[0] // get_num_threads())))
    return _run_parallel(per, q, fq, counters, noise, dt, kT, fext, cband, sband, efac,
                         free, l0, params, record_every, record_dofs, records, status)
