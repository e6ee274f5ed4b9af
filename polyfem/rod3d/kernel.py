"""Compiled 3-D Simo-Reissner element: energy, force, spatial tangent, material stiffness.

numba twin of :mod:`polyfem.rod3d.reference` (same element, docs/model3d.md
section 1), written independently in quaternion calculus: the element energy
is a smooth function of the 14 ambient coordinates
z = (x1, q1, x2, q2) through

    p = q1 + q2,  R_r = R(p)/|p|^2            (midpoint triad = normalised sum,
                                              the slerp midpoint of q1 and q2)
    Gamma = R_r^T (x2 - x1)/l0 - E1
    r = q1* q2,  Phi = 2 atan2(|r_v|, r_w) r_v/|r_v|,  K = Phi/l0

whose gradient and Hessian in z are exact (no finite differences). They are
pulled back to spatial spins with q(psi) = exp(psi) q
= q + (1/2) E(q) psi - |psi|^2 q/8 + O(psi^3), E(q) psi = (0, psi) q:

    f   = P^T grad_z W,      P = blockdiag(I, E(q1)/2, I, E(q2)/2)
    H0  = P^T Hess_z W P - (1/4) (grad_q W . q) I_3   (per node)
    K_s = H0 - (1/2) hat(f_theta)                      (per node)

K_s is the derivative of the spatial force with respect to spatial spins,
f(exp(psi) R) = f + K_s psi + O(psi^2) (not symmetric away from equilibrium).
K_mat = l0 B^T D B with B = d(Gamma, K)/dz P is the material part (SPD up to
rigid motions) used by the noise covariance.

Everything is private: contiguous float64 arrays in, preallocated outputs
written in place. Global DOF layout ``6*node + (u_x, u_y, u_z, th_x, th_y, th_z)``.
Storage: ``kmat`` in LAPACK lower band form, half-bandwidth 11
(``kmat[i - j, j] = K[i, j]``); ``ks`` in LAPACK general band form with
kl = ku = 11 (``ks[11 + i - j, j] = K[i, j]``, scipy.linalg.solve_banded's layout).
Each element keeps |Phi| < pi (one relative rotation per element below a half turn).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

BANDWIDTH = 11


def _rotation_hessians():
    """Q[m, k] (4x4, symmetric) with R(p)[m, k] = p^T Q[m, k] p (R homogeneous quadratic)."""
    q = np.zeros((3, 3, 4, 4))

    def put(m, k, a, b, val):
        q[m, k, a, b] += val / 2.0
        q[m, k, b, a] += val / 2.0
    # R00 = w2 + x2 - y2 - z2 etc. (indices 0=w, 1=x, 2=y, 3=z)
    for m, k, diag in ((0, 0, (1, 1, -1, -1)), (1, 1, (1, -1, 1, -1)), (2, 2, (1, -1, -1, 1))):
        for a in range(4):
            q[m, k, a, a] = diag[a]
    for m, k, a, b, val in ((0, 1, 1, 2, 2.0), (0, 1, 0, 3, -2.0), (0, 2, 1, 3, 2.0),
                            (0, 2, 0, 2, 2.0), (1, 0, 1, 2, 2.0), (1, 0, 0, 3, 2.0),
                            (1, 2, 2, 3, 2.0), (1, 2, 0, 1, -2.0), (2, 0, 1, 3, 2.0),
                            (2, 0, 0, 2, -2.0), (2, 1, 2, 3, 2.0), (2, 1, 0, 1, 2.0)):
        put(m, k, a, b, val)
    return q


def _product_tensor():
    """T[i, a, b] with (q1* q2)_i = sum_ab T[i, a, b] q1_a q2_b."""
    t = np.zeros((4, 4, 4))
    for a in range(4):
        for b in range(4):
            e1 = np.zeros(4)
            e1[a] = 1.0
            e2 = np.zeros(4)
            e2[b] = 1.0
            c = e1.copy()
            c[1:] *= -1.0
            w = c[0] * e2[0] - c[1:] @ e2[1:]
            v = c[0] * e2[1:] + e2[0] * c[1:] + np.cross(c[1:], e2[1:])
            t[0, a, b] = w
            t[1:, a, b] = v
    return t


_QROT = _rotation_hessians()
_TPROD = _product_tensor()


@njit(cache=True, nogil=True)
def _atan_series(t):
    """F(t) = atan(sqrt t)/sqrt t and its first two derivatives (t >= 0)."""
    if t < 0.05:
        # F = sum_k (-t)^k/(2k+1), differentiated term by term (16 terms: t^16 < 2e-21)
        f = 0.0
        f1 = 0.0
        f2 = 0.0
        tk = 1.0
        for k in range(16):
            sgn = 1.0 if k % 2 == 0 else -1.0
            f += sgn * tk / (2 * k + 1)
            f1 -= sgn * (k + 1) * tk / (2 * k + 3)
            f2 += sgn * (k + 1) * (k + 2) * tk / (2 * k + 5)
            tk *= t
        return f, f1, f2
    s = math.sqrt(t)
    f = math.atan(s) / s
    f1 = (1.0 / (1.0 + t) - f) / (2.0 * t)
    f2 = (-1.0 / (1.0 + t) ** 2 - 3.0 * f1) / (2.0 * t)
    return f, f1, f2


@njit(cache=True, nogil=True)
def _scratch():
    """Work arrays of :func:`_element`, allocated once per assembly."""
    return (np.empty(4), np.empty(3), np.empty(4), np.empty((3, 3)), np.empty((3, 3, 4)),
            np.empty(3), np.empty((3, 7)), np.empty((3, 7, 7)), np.empty(7), np.empty((7, 7)),
            np.empty(4), np.empty((4, 4)), np.empty((4, 4)), np.empty(3), np.empty((3, 4)),
            np.empty((3, 4, 4)), np.empty(6), np.empty((6, 14)), np.empty((14, 12)),
            np.empty((6, 12)), np.empty((14, 12)))


@njit(cache=True, nogil=True)
def _element(x, q, e, l0, c, want, wk, gz, hz, f12, ks12, km12, strain):
    """One element: energy; if want >= 1 the spatial force f12; if want == 2 also
    the spatial tangent ks12 and the material stiffness km12 (12 x 12 each); if
    want == 3 the force and km12 only.

    Scratch: wk (the tuple of :func:`_scratch`), gz (14,), hz (14, 14)."""
    i = e
    j = e + 1
    # -- quaternions, sign-aligned (q and -q are the same rotation) ------------------
    q1 = q[i]
    sg = 1.0
    if q1[0] * q[j, 0] + q1[1] * q[j, 1] + q1[2] * q[j, 2] + q1[3] * q[j, 3] < 0.0:
        sg = -1.0
    (q2, d, p, rq, qp, gam, dn, hn, dN, hN, r, dr1, dr2, phi, dphi_r, hphi_r, sig, dz, pm,
     bm, tmp) = wk
    for a in range(4):
        q2[a] = sg * q[j, a]
    for m in range(3):
        d[m] = x[j, m] - x[i, m]
    for a in range(4):
        p[a] = q1[a] + q2[a]
    pp = p[0] * p[0] + p[1] * p[1] + p[2] * p[2] + p[3] * p[3]
    rho = 1.0 / pp
    # R(p)[m, k] and Qp[m, k, a] = (Q[m, k] p)_a
    rq[:, :] = 0.0
    for m in range(3):
        for k in range(3):
            for a in range(4):
                s = 0.0
                for b in range(4):
                    s += _QROT[m, k, a, b] * p[b]
                qp[m, k, a] = s
                rq[m, k] += p[a] * s
    # n_k = rho N_k, N_k = sum_m R[m, k] d_m ; derivatives in w = (p[4], d[3])
    for k in range(3):
        nk = 0.0
        for m in range(3):
            nk += rq[m, k] * d[m]
        for a in range(4):
            s = 0.0
            for m in range(3):
                s += d[m] * qp[m, k, a]
            dN[a] = 2.0 * s
        for m in range(3):
            dN[4 + m] = rq[m, k]
        gam[k] = rho * nk / l0
        for a in range(7):
            drho_a = -2.0 * rho * rho * p[a] if a < 4 else 0.0
            dn[k, a] = rho * dN[a] + nk * drho_a
        if want != 2:
            continue   # the strain Hessians enter the spatial tangent only
        hN[:, :] = 0.0
        for a in range(4):
            for b in range(4):
                s2 = 0.0
                for m in range(3):
                    s2 += d[m] * _QROT[m, k, a, b]
                hN[a, b] = 2.0 * s2
        for m in range(3):
            for a in range(4):
                hN[a, 4 + m] = 2.0 * qp[m, k, a]
                hN[4 + m, a] = 2.0 * qp[m, k, a]
        for a in range(7):
            drho_a = -2.0 * rho * rho * p[a] if a < 4 else 0.0
            for b in range(7):
                drho_b = -2.0 * rho * rho * p[b] if b < 4 else 0.0
                h2 = 0.0
                if a < 4 and b < 4:
                    h2 = 8.0 * rho ** 3 * p[a] * p[b]
                    if a == b:
                        h2 -= 2.0 * rho * rho
                hn[k, a, b] = rho * hN[a, b] + dN[a] * drho_b + drho_a * dN[b] + nk * h2
    gam[0] -= 1.0
    # -- relative rotation r = q1* q2 and Phi(r) --------------------------------------
    r[:] = 0.0
    dr1[:, :] = 0.0  # dr_i/dq1_a
    dr2[:, :] = 0.0  # dr_i/dq2_b
    for ii in range(4):
        for a in range(4):
            for b in range(4):
                t = _TPROD[ii, a, b]
                if t != 0.0:
                    r[ii] += t * q1[a] * q2[b]
                    dr1[ii, a] += t * q2[b]
                    dr2[ii, b] += t * q1[a]
    rw = r[0]
    u = r[1] * r[1] + r[2] * r[2] + r[3] * r[3]
    tt = u / (rw * rw)
    fF, fF1, fF2 = _atan_series(tt)
    beta = fF / rw
    b_w = -(fF + 2.0 * tt * fF1) / (rw * rw)
    b_u = fF1 / rw ** 3
    b_ww = 2.0 * (fF + 2.0 * tt * fF1) / rw ** 3 + 2.0 * tt * (3.0 * fF1 + 2.0 * tt * fF2) / rw ** 3
    b_wu = -(3.0 * fF1 + 2.0 * tt * fF2) / rw ** 4
    b_uu = fF2 / rw ** 5
    for ii in range(3):
        vi = r[1 + ii]
        phi[ii] = 2.0 * beta * vi
        dphi_r[ii, 0] = 2.0 * b_w * vi
        for jj in range(3):
            vj = r[1 + jj]
            dij = 1.0 if ii == jj else 0.0
            dphi_r[ii, 1 + jj] = 2.0 * (beta * dij + 2.0 * b_u * vi * vj)
        if want != 2:
            continue
        hphi_r[ii, 0, 0] = 2.0 * b_ww * vi
        for jj in range(3):
            vj = r[1 + jj]
            dij = 1.0 if ii == jj else 0.0
            hv = 2.0 * (b_w * dij + 2.0 * b_wu * vi * vj)
            hphi_r[ii, 0, 1 + jj] = hv
            hphi_r[ii, 1 + jj, 0] = hv
            for kk in range(3):
                vk = r[1 + kk]
                dik = 1.0 if ii == kk else 0.0
                djk = 1.0 if jj == kk else 0.0
                hphi_r[ii, 1 + jj, 1 + kk] = 2.0 * (2.0 * b_u * (dij * vk + dik * vj + djk * vi)
                                                    + 4.0 * b_uu * vi * vj * vk)
    # -- strains, stresses, energy ---------------------------------------------------
    for k in range(3):
        strain[k] = gam[k]
        strain[3 + k] = phi[k] / l0
    en = 0.0
    for k in range(6):
        sig[k] = c[k] * strain[k]
        en += 0.5 * l0 * sig[k] * strain[k]
    if want == 0:
        return en
    # -- strain gradients in z = (x1 0:3, q1 3:7, x2 7:10, q2 10:14) -------------------
    dz[:, :] = 0.0
    for k in range(3):
        for a in range(4):
            dz[k, 3 + a] = dn[k, a] / l0
            dz[k, 10 + a] = dn[k, a] / l0
        for m in range(3):
            dz[k, m] = -dn[k, 4 + m] / l0
            dz[k, 7 + m] = dn[k, 4 + m] / l0
    for ii in range(3):
        for a in range(4):
            s1 = 0.0
            s2 = 0.0
            for cc in range(4):
                s1 += dphi_r[ii, cc] * dr1[cc, a]
                s2 += dphi_r[ii, cc] * dr2[cc, a]
            dz[3 + ii, 3 + a] = s1 / l0
            dz[3 + ii, 10 + a] = s2 / l0
    for a in range(14):
        s = 0.0
        for k in range(6):
            s += sig[k] * dz[k, a]
        gz[a] = l0 * s
    # -- projection to spatial spins: P (14 x 12) ------------------------------------
    pm[:, :] = 0.0
    for m in range(3):
        pm[m, m] = 1.0
        pm[7 + m, 6 + m] = 1.0
    for node in range(2):
        qq = q1 if node == 0 else q2
        r0 = 3 + 7 * node
        c0 = 3 + 6 * node
        # E(q) psi = (0, psi) q = (-psi.v, w psi + psi x v)
        for m in range(3):
            pm[r0, c0 + m] = -0.5 * qq[1 + m]
        for a in range(3):
            for m in range(3):
                val = 0.0
                if a == m:
                    val = qq[0]
                # (psi x v)_a = eps_{a m n} psi_m v_n
                if (a, m) == (0, 1):
                    val += qq[3]
                elif (a, m) == (0, 2):
                    val -= qq[2]
                elif (a, m) == (1, 0):
                    val -= qq[3]
                elif (a, m) == (1, 2):
                    val += qq[1]
                elif (a, m) == (2, 0):
                    val += qq[2]
                elif (a, m) == (2, 1):
                    val -= qq[1]
                pm[r0 + 1 + a, c0 + m] = 0.5 * val
    for a in range(12):
        s = 0.0
        for b in range(14):
            s += pm[b, a] * gz[b]
        f12[a] = s
    if want == 1:
        return en
    # -- B = dz P (6 x 12), K_mat = l0 B^T D B ------------------------------------------
    # P has identity blocks on the translations and 4 x 3 blocks E(q)/2 on the rotations:
    # the product runs over its nonzeros only
    for k in range(6):
        for m in range(3):
            bm[k, m] = dz[k, m]
            bm[k, 6 + m] = dz[k, 7 + m]
        for node in range(2):
            r0 = 3 + 7 * node
            c0 = 3 + 6 * node
            for m in range(3):
                s = 0.0
                for cc in range(4):
                    s += dz[k, r0 + cc] * pm[r0 + cc, c0 + m]
                bm[k, c0 + m] = s
    for a in range(12):
        for b in range(a, 12):
            s = 0.0
            for k in range(6):
                s += bm[k, a] * c[k] * bm[k, b]
            km12[a, b] = l0 * s
            km12[b, a] = l0 * s
    if want == 3:
        return en
    # -- Hessian in z: material part + stress times strain Hessians --------------------
    for a in range(14):
        for b in range(14):
            hz[a, b] = 0.0
    # Gamma: variables w = (p, d); p from q1 (3:7) and q2 (10:14); d = x2 - x1
    for k in range(3):
        sk = sig[k]  # d W / d Gamma_k / l0 (the l0 of Gamma cancels one l0)
        for a in range(7):
            for b in range(7):
                hv = sk * hn[k, a, b]
                if hv == 0.0:
                    continue
                # map w index -> list of (z index, sign)
                for ia in range(2):
                    if a < 4:
                        za = 3 + a if ia == 0 else 10 + a
                        sa = 1.0
                    else:
                        za = 7 + a - 4 if ia == 0 else a - 4
                        sa = 1.0 if ia == 0 else -1.0
                    for ib in range(2):
                        if b < 4:
                            zb = 3 + b if ib == 0 else 10 + b
                            sb = 1.0
                        else:
                            zb = 7 + b - 4 if ib == 0 else b - 4
                            sb = 1.0 if ib == 0 else -1.0
                        hz[za, zb] += hv * sa * sb
    # Phi: chain through r(q1, q2)
    for ii in range(3):
        sk = sig[3 + ii]
        if sk == 0.0:
            continue
        for a in range(4):
            for b in range(4):
                h11 = 0.0
                h12 = 0.0
                h22 = 0.0
                for cc in range(4):
                    for dd in range(4):
                        hr = hphi_r[ii, cc, dd]
                        h11 += dr1[cc, a] * hr * dr1[dd, b]
                        h12 += dr1[cc, a] * hr * dr2[dd, b]
                        h22 += dr2[cc, a] * hr * dr2[dd, b]
                    h12 += dphi_r[ii, cc] * _TPROD[cc, a, b]
                hz[3 + a, 3 + b] += sk * h11
                hz[3 + a, 10 + b] += sk * h12
                hz[10 + b, 3 + a] += sk * h12
                hz[10 + a, 10 + b] += sk * h22
    # H0 = K_mat + P^T hz_geo P (the material part of P^T Hess P is l0 B^T D B = km12);
    # P is block-diagonal: identity on translations, the 4 x 3 blocks E(q)/2 on rotations,
    # so the products run over its nonzeros only
    for a in range(14):
        for b in range(12):
            if b < 3 or (6 <= b < 9):
                tmp[a, b] = hz[a, b if b < 3 else b + 1]
            else:
                r0 = 3 if b < 6 else 10
                s = 0.0
                for cc in range(4):
                    s += hz[a, r0 + cc] * pm[r0 + cc, b]
                tmp[a, b] = s
    for a in range(12):
        for b in range(12):
            if a < 3 or (6 <= a < 9):
                s = tmp[a if a < 3 else a + 1, b]
            else:
                r0 = 3 if a < 6 else 10
                s = 0.0
                for cc in range(4):
                    s += pm[r0 + cc, a] * tmp[r0 + cc, b]
            ks12[a, b] = km12[a, b] + s
    for node in range(2):
        qq = q1 if node == 0 else q2
        r0 = 3 + 7 * node
        c0 = 3 + 6 * node
        gq = 0.0
        for a in range(4):
            gq += gz[r0 + a] * qq[a]
        fx = f12[c0]
        fy = f12[c0 + 1]
        fzz = f12[c0 + 2]
        for m in range(3):
            ks12[c0 + m, c0 + m] -= 0.25 * gq
        # - (1/2) hat(f_theta)
        ks12[c0 + 0, c0 + 1] += 0.5 * fzz
        ks12[c0 + 0, c0 + 2] -= 0.5 * fy
        ks12[c0 + 1, c0 + 0] -= 0.5 * fzz
        ks12[c0 + 1, c0 + 2] += 0.5 * fx
        ks12[c0 + 2, c0 + 0] += 0.5 * fy
        ks12[c0 + 2, c0 + 1] -= 0.5 * fx
    return en


@njit(cache=True, nogil=True)
def rod_energy(x, q, l0, stiff, strains):
    """Elastic energy (pN um); writes the element strains (N, 6)."""
    n_el = l0.shape[0]
    wk = _scratch()
    gz = np.empty(14)
    hz = np.empty((14, 14))
    f12 = np.empty(12)
    ks12 = np.empty((12, 12))
    km12 = np.empty((12, 12))
    en = 0.0
    for e in range(n_el):
        en += _element(x, q, e, l0[e], stiff[e], 0, wk, gz, hz, f12, ks12, km12, strains[e])
    return en


@njit(cache=True, nogil=True)
def rod_force(x, q, l0, stiff, force, strains):
    """Energy; writes the spatial internal force (6 n,) and the strains."""
    n_el = l0.shape[0]
    wk = _scratch()
    gz = np.empty(14)
    hz = np.empty((14, 14))
    f12 = np.empty(12)
    ks12 = np.empty((12, 12))
    km12 = np.empty((12, 12))
    for a in range(force.shape[0]):
        force[a] = 0.0
    en = 0.0
    for e in range(n_el):
        en += _element(x, q, e, l0[e], stiff[e], 1, wk, gz, hz, f12, ks12, km12, strains[e])
        for a in range(12):
            force[6 * e + a] += f12[a]
    return en


@njit(cache=True, nogil=True)
def rod_force_tangent(x, q, l0, stiff, force, ks, kmat, strains):
    """Energy; writes force (6 n,), spatial tangent ``ks`` (23, 6 n; general band,
    kl = ku = 11) and material stiffness ``kmat`` (12, 6 n; lower band)."""
    n_el = l0.shape[0]
    wk = _scratch()
    gz = np.empty(14)
    hz = np.empty((14, 14))
    f12 = np.empty(12)
    ks12 = np.empty((12, 12))
    km12 = np.empty((12, 12))
    for a in range(force.shape[0]):
        force[a] = 0.0
    for a in range(ks.shape[0]):
        for b in range(ks.shape[1]):
            ks[a, b] = 0.0
    for a in range(kmat.shape[0]):
        for b in range(kmat.shape[1]):
            kmat[a, b] = 0.0
    en = 0.0
    for e in range(n_el):
        en += _element(x, q, e, l0[e], stiff[e], 2, wk, gz, hz, f12, ks12, km12, strains[e])
        o = 6 * e
        for a in range(12):
            force[o + a] += f12[a]
            for b in range(12):
                ks[BANDWIDTH + a - b, o + b] += ks12[a, b]
                if a >= b:
                    kmat[a - b, o + b] += km12[a, b]
    return en


@njit(cache=True, nogil=True)
def rod_force_kmat(x, q, l0, stiff, force, kmat, strains):
    """Energy; writes force (6 n,) and the material stiffness ``kmat`` (12, 6 n; lower
    band) without the spatial tangent (what the chain proposal needs)."""
    n_el = l0.shape[0]
    wk = _scratch()
    gz = np.empty(14)
    hz = np.empty((14, 14))
    f12 = np.empty(12)
    ks12 = np.empty((12, 12))
    km12 = np.empty((12, 12))
    for a in range(force.shape[0]):
        force[a] = 0.0
    for a in range(kmat.shape[0]):
        for b in range(kmat.shape[1]):
            kmat[a, b] = 0.0
    en = 0.0
    for e in range(n_el):
        en += _element(x, q, e, l0[e], stiff[e], 3, wk, gz, hz, f12, ks12, km12, strains[e])
        o = 6 * e
        for a in range(12):
            force[o + a] += f12[a]
            for b in range(a + 1):
                kmat[a - b, o + b] += km12[a, b]
    return en
