"""Compiled geometrically exact beam element: energy, internal force, tangent.

numba twin of :mod:`polyfem.forms.reference` (same equations, see its
docstring and docs/model.md); tests tie the two together. Everything here is
private to :mod:`polyfem.kernels`: contiguous float64 arrays in, preallocated
outputs written in place.

Global DOF layout ``3*node + comp`` (x, y, psi). The tangent is written in
LAPACK lower band storage with half-bandwidth 5: ``band[i - j, j] = K[i, j]``
for ``0 <= i - j <= 5``.

The constitutive law enters as a compiled ``response(strain, params, stress,
tangent) -> W`` and a per-element parameter table (see polyfem.material).

Implementation note: with p = (a, b) the chord components in the section
frame and kappa, the element force is l0 [P_a da + P_b db + M dkappa] and the
tangent l0 [sum_ij Dt_ij u_i u_j^T + w h^T + h w^T - (P_a a + P_b b) h h^T],
where u = (da, db, dkappa), h = dpsibar/dq_e = (0,0,1/2,0,0,1/2),
w = P_a G^T n / l0 - P_b G^T t / l0, P = dW/dp (chain rule through the
strain measure) and Dt the second derivative of W in (a, b, kappa).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

BANDWIDTH = 5  # half-bandwidth of the interleaved 3-DOF chain


@njit(cache=True, nogil=True)
def _measure_derivatives(a, b, measure, g):
    """Strain measure (eps, gamma) = g(a, b) and its derivatives.

    Writes g[0] = eps, g[1] = gamma, g[2:4] = d eps/d(a,b), g[4:6] = d gamma/d(a,b),
    g[6:9] = d2 eps/(aa, ab, bb), g[9:12] = d2 gamma/(aa, ab, bb).
    """
    if measure == 0:  # Reissner: eps = a - 1, gamma = b
        g[0] = a - 1.0
        g[1] = b
        g[2] = 1.0
        g[3] = 0.0
        g[4] = 0.0
        g[5] = 1.0
        for k in range(6, 12):
            g[k] = 0.0
    else:  # chord frame: eps = |p| - 1, gamma = atan2(b, a)
        rho2 = a * a + b * b
        rho = math.sqrt(rho2)
        r3 = rho2 * rho
        r4 = rho2 * rho2
        g[0] = rho - 1.0
        g[1] = math.atan2(b, a)
        g[2] = a / rho
        g[3] = b / rho
        g[4] = -b / rho2
        g[5] = a / rho2
        g[6] = b * b / r3
        g[7] = -a * b / r3
        g[8] = a * a / r3
        g[9] = 2.0 * a * b / r4
        g[10] = (b * b - a * a) / r4
        g[11] = -2.0 * a * b / r4


@njit(cache=True, nogil=True)
def _element(q, e, l0, params, response, measure, want_tangent, fe, ke, work):
    """Energy of element e; its force (6,) into fe and tangent (6, 6) into ke.

    work: float64 scratch of length >= 64.
    """
    i0 = 3 * e
    dx = q[i0 + 3] - q[i0]
    dy = q[i0 + 4] - q[i0 + 1]
    pbar = 0.5 * (q[i0 + 2] + q[i0 + 5])
    c = math.cos(pbar)
    s = math.sin(pbar)
    inv = 1.0 / l0
    a = (dx * c + dy * s) * inv
    b = (-dx * s + dy * c) * inv
    kap = (q[i0 + 5] - q[i0 + 2]) * inv

    g = work[0:12]
    _measure_derivatives(a, b, measure, g)
    strain = work[12:15]
    stress = work[15:18]
    tang = work[18:27].reshape((3, 3))
    strain[0] = g[0]
    strain[1] = g[1]
    strain[2] = kap
    w = response(strain, params, stress, tang)

    # P = dW/d(a, b)
    pa = stress[0] * g[2] + stress[1] * g[4]
    pb = stress[0] * g[3] + stress[1] * g[5]

    # gradients: da = G^T t / l0 + b h ; db = G^T n / l0 - a h ; dk = (0,0,-1,0,0,1)/l0
    gt0 = -c * inv
    gt1 = -s * inv
    gn0 = s * inv
    gn1 = -c * inv
    ua = work[27:33]
    ub = work[33:39]
    uk = work[39:45]
    ua[0] = gt0
    ua[1] = gt1
    ua[2] = 0.5 * b
    ua[3] = -gt0
    ua[4] = -gt1
    ua[5] = 0.5 * b
    ub[0] = gn0
    ub[1] = gn1
    ub[2] = -0.5 * a
    ub[3] = -gn0
    ub[4] = -gn1
    ub[5] = -0.5 * a
    uk[0] = 0.0
    uk[1] = 0.0
    uk[2] = -inv
    uk[3] = 0.0
    uk[4] = 0.0
    uk[5] = inv

    for i in range(6):
        fe[i] = l0 * (pa * ua[i] + pb * ub[i] + stress[2] * uk[i])

    if want_tangent:
        # Dt in (a, b, kappa): chain rule through g
        d00 = tang[0, 0]
        d01 = tang[0, 1]
        d11 = tang[1, 1]
        daa = (d00 * g[2] * g[2] + 2.0 * d01 * g[2] * g[4] + d11 * g[4] * g[4]
               + stress[0] * g[6] + stress[1] * g[9])
        dab = (d00 * g[2] * g[3] + d01 * (g[2] * g[5] + g[3] * g[4]) + d11 * g[4] * g[5]
               + stress[0] * g[7] + stress[1] * g[10])
        dbb = (d00 * g[3] * g[3] + 2.0 * d01 * g[3] * g[5] + d11 * g[5] * g[5]
               + stress[0] * g[8] + stress[1] * g[11])
        dak = 0.5 * ((tang[0, 2] + tang[2, 0]) * g[2] + (tang[1, 2] + tang[2, 1]) * g[4])
        dbk = 0.5 * ((tang[0, 2] + tang[2, 0]) * g[3] + (tang[1, 2] + tang[2, 1]) * g[5])
        dkk = tang[2, 2]
        # w = P_a G^T n / l0 - P_b G^T t / l0 (only translational entries)
        wv = work[45:51]
        wv[0] = pa * gn0 - pb * gt0
        wv[1] = pa * gn1 - pb * gt1
        wv[2] = 0.0
        wv[3] = -wv[0]
        wv[4] = -wv[1]
        wv[5] = 0.0
        c0 = pa * a + pb * b
        for i in range(6):
            hi = 0.5 if (i == 2 or i == 5) else 0.0
            for j in range(6):
                hj = 0.5 if (j == 2 or j == 5) else 0.0
                v = (daa * ua[i] * ua[j] + dbb * ub[i] * ub[j] + dkk * uk[i] * uk[j]
                     + dab * (ua[i] * ub[j] + ub[i] * ua[j])
                     + dak * (ua[i] * uk[j] + uk[i] * ua[j])
                     + dbk * (ub[i] * uk[j] + uk[i] * ub[j])
                     + wv[i] * hj + hi * wv[j] - c0 * hi * hj)
                ke[i, j] = l0 * v
    return l0 * w


@njit(cache=True, nogil=True)
def beam_energy(q, l0, params, response, measure, work):
    """Total elastic energy (pN um) of DOF vector q."""
    nel = l0.shape[0]
    fe = work[64:70]
    ke = work[70:106].reshape((6, 6))
    e = 0.0
    for el in range(nel):
        e += _element(q, el, l0[el], params[el], response, measure, False, fe, ke, work)
    return e


@njit(cache=True, nogil=True)
def beam_force(q, l0, params, response, measure, f, work):
    """Energy; internal force dE/dq (pN, pN um) written into f."""
    nel = l0.shape[0]
    fe = work[64:70]
    ke = work[70:106].reshape((6, 6))
    f[:] = 0.0
    e = 0.0
    for el in range(nel):
        e += _element(q, el, l0[el], params[el], response, measure, False, fe, ke, work)
        i0 = 3 * el
        for i in range(6):
            f[i0 + i] += fe[i]
    return e


@njit(cache=True, nogil=True)
def beam_force_tangent(q, l0, params, response, measure, f, band, work):
    """Energy; internal force into f; tangent d2E/dq2 into lower band storage."""
    nel = l0.shape[0]
    fe = work[64:70]
    ke = work[70:106].reshape((6, 6))
    f[:] = 0.0
    band[:, :] = 0.0
    e = 0.0
    for el in range(nel):
        e += _element(q, el, l0[el], params[el], response, measure, True, fe, ke, work)
        i0 = 3 * el
        for i in range(6):
            f[i0 + i] += fe[i]
            for j in range(i + 1):
                band[i - j, i0 + j] += ke[i, j]
    return e


@njit(cache=True, nogil=True)
def element_strain_gradients(q, el, l0, params, response, measure, grad, stiff, work):
    """Strain gradients B = ds/dq_e (3, 6) into grad and the law's tangent D
    (3, 3) into stiff, at element el (used by the discrete-FDT noise)."""
    fe = work[64:70]
    ke = work[70:106].reshape((6, 6))
    _element(q, el, l0, params, response, measure, False, fe, ke, work)
    g = work[0:12]
    tang = work[18:27].reshape((3, 3))
    ua = work[27:33]
    ub = work[33:39]
    uk = work[39:45]
    for i in range(6):
        grad[0, i] = g[2] * ua[i] + g[3] * ub[i]
        grad[1, i] = g[4] * ua[i] + g[5] * ub[i]
        grad[2, i] = uk[i]
    for i in range(3):
        for j in range(3):
            stiff[i, j] = tang[i, j]


@njit(cache=True, nogil=True)
def element_strains(q, l0, params, response, measure, out, work):
    """Strains (eps, gamma, kappa) of every element into out (nel, 3)."""
    nel = l0.shape[0]
    fe = work[64:70]
    ke = work[70:106].reshape((6, 6))
    for el in range(nel):
        _element(q, el, l0[el], params[el], response, measure, False, fe, ke, work)
        out[el, 0] = work[12]
        out[el, 1] = work[13]
        out[el, 2] = work[14]


WORK_SIZE = 128
