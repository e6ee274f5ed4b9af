"""Compiled Fixman pseudo-potential of the frozen axial and shear strains, O(N).

A step that freezes the stiff strains g = (a_e - 1, b_e) of every element (backward Euler
at lambda h >> 1) samples the rigid-constraint measure, which carries the factor
sqrt(det Z) relative to the flexible Boltzmann distribution of the discretised model, with

    Z = B C^-1 B^T,   B = dg/dq  (2N x 3(N+1)),

C the (lumped, diagonal) drag matrix (docs/THEORY.md section 10: det(J^T C J) =
const det C det Z for the Reissner chain). The pseudo-potential

    U_F = (kBT/2) ln det Z     (pN um)

cancels that factor (Fixman, J. Chem. Phys. 60, 3508 (1974); Hinch, J. Fluid Mech. 271,
219 (1994)). Z is block tridiagonal with 2 x 2 blocks (elements e and e+1 share a node):
ln det Z comes from its block Cholesky factorisation, and the force

    F_F = -(kBT/2) grad ln det Z = -kBT sum_e sum_{r,k} Y_e[r, k] dB_e[r, k]/dq,
    Y = Z^-1 B C^-1,

needs only the three central block diagonals of Z^-1 (selected inversion by the backward
recurrence) and the element's strain-gradient derivatives, O(N) in all (Pasquali & Morse,
J. Chem. Phys. 116, 1834 (2002), for bead-rod chains). Plain-numpy twin:
:mod:`polyfem.kernels.fixman_reference`.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .trig import cos_sin


@njit(cache=True, nogil=True)
def _inv2(m, out):
    det = m[0, 0] * m[1, 1] - m[0, 1] * m[1, 0]
    out[0, 0] = m[1, 1] / det
    out[1, 1] = m[0, 0] / det
    out[0, 1] = -m[0, 1] / det
    out[1, 0] = -m[1, 0] / det
    return det


@njit(cache=True, nogil=True)
def constraint_gradients(q, l0, grad, trig):
    """B_e = d(a_e, b_e)/dq_e (nel, 2, 6) into grad; (cos, sin of psibar_e, a_e, b_e)
    into trig (nel, 4). a, b: chord components in the section frame over l0."""
    for e in range(l0.shape[0]):
        i0 = 3 * e
        pb = 0.5 * (q[i0 + 2] + q[i0 + 5])
        c, s = cos_sin(pb)
        inv = 1.0 / l0[e]
        dx = q[i0 + 3] - q[i0]
        dy = q[i0 + 4] - q[i0 + 1]
        a = (dx * c + dy * s) * inv
        b = (-dx * s + dy * c) * inv
        trig[e, 0] = c
        trig[e, 1] = s
        trig[e, 2] = a
        trig[e, 3] = b
        grad[e, 0, 0] = -c * inv
        grad[e, 0, 1] = -s * inv
        grad[e, 0, 2] = 0.5 * b
        grad[e, 0, 3] = c * inv
        grad[e, 0, 4] = s * inv
        grad[e, 0, 5] = 0.5 * b
        grad[e, 1, 0] = s * inv
        grad[e, 1, 1] = -c * inv
        grad[e, 1, 2] = -0.5 * a
        grad[e, 1, 3] = -s * inv
        grad[e, 1, 4] = c * inv
        grad[e, 1, 5] = -0.5 * a


@njit(cache=True, nogil=True)
def fixman_force(q, l0, cinv, kT, free, out, grad, trig, diag, offd, dinv, winv, woff,
                 small):
    """out = -(kBT/2) grad ln det Z on the free DOFs (pN, pN um); returns ln det Z.

    cinv (n,): the inverse lumped drag per DOF; work arrays grad (nel, 2, 6),
    trig (nel, 4), diag, offd, dinv, winv, woff (nel, 2, 2), small (4, 6)."""
    nel = l0.shape[0]
    n = q.shape[0]
    constraint_gradients(q, l0, grad, trig)
    # blocks: diag[e] = Z_ee, offd[e] = Z_{e, e+1}
    for e in range(nel):
        for i in range(2):
            for j in range(2):
                v = 0.0
                for k in range(6):
                    v += grad[e, i, k] * cinv[3 * e + k] * grad[e, j, k]
                diag[e, i, j] = v
                w = 0.0
                if e + 1 < nel:
                    for k in range(3):
                        w += grad[e, i, 3 + k] * cinv[3 * e + 3 + k] * grad[e + 1, j, k]
                offd[e, i, j] = w
    # forward block Cholesky: D_e = Z_ee - O_{e-1}^T D_{e-1}^-1 O_{e-1}
    logdet = 0.0
    tmp = small[0:2, 0:2]
    for e in range(nel):
        if e > 0:
            for i in range(2):
                for j in range(2):
                    tmp[i, j] = (dinv[e - 1, i, 0] * offd[e - 1, 0, j]
                                 + dinv[e - 1, i, 1] * offd[e - 1, 1, j])
            for i in range(2):
                for j in range(2):
                    diag[e, i, j] -= offd[e - 1, 0, i] * tmp[0, j] + offd[e - 1, 1, i] * tmp[1, j]
        det = _inv2(diag[e], dinv[e])
        logdet += math.log(det)
    # backward selected inversion: W_ee (winv) and W_{e,e+1} (woff)
    winv[nel - 1, :, :] = dinv[nel - 1]
    x = small[2:4, 0:2]
    for e in range(nel - 2, -1, -1):
        for i in range(2):
            for j in range(2):
                x[i, j] = dinv[e, i, 0] * offd[e, 0, j] + dinv[e, i, 1] * offd[e, 1, j]
        for i in range(2):
            for j in range(2):
                woff[e, i, j] = -(x[i, 0] * winv[e + 1, 0, j] + x[i, 1] * winv[e + 1, 1, j])
        for i in range(2):
            for j in range(2):
                winv[e, i, j] = dinv[e, i, j] - (woff[e, i, 0] * x[j, 0] + woff[e, i, 1] * x[j, 1])
    for i in range(n):
        out[i] = 0.0
    ya = small[0]
    yb = small[1]
    for e in range(nel):
        inv = 1.0 / l0[e]
        c = trig[e, 0]
        s = trig[e, 1]
        for k in range(6):
            g = 3 * e + k
            va = winv[e, 0, 0] * grad[e, 0, k] + winv[e, 0, 1] * grad[e, 1, k]
            vb = winv[e, 1, 0] * grad[e, 0, k] + winv[e, 1, 1] * grad[e, 1, k]
            if k < 3 and e > 0:
                # W_{e, e-1} = woff[e-1]^T, with element e-1's column k + 3
                b0 = grad[e - 1, 0, k + 3]
                b1 = grad[e - 1, 1, k + 3]
                va += woff[e - 1, 0, 0] * b0 + woff[e - 1, 1, 0] * b1
                vb += woff[e - 1, 0, 1] * b0 + woff[e - 1, 1, 1] * b1
            elif k >= 3 and e + 1 < nel:
                b0 = grad[e + 1, 0, k - 3]
                b1 = grad[e + 1, 1, k - 3]
                va += woff[e, 0, 0] * b0 + woff[e, 0, 1] * b1
                vb += woff[e, 1, 0] * b0 + woff[e, 1, 1] * b1
            ya[k] = va * cinv[g]
            yb[k] = vb * cinv[g]
        # sum_{r,k} Y[r,k] dB[r,k]/dq_j (docstring); dpsibar/dpsi = 1/2
        dpsi = 0.5 * inv * (s * ya[0] - c * ya[1] - s * ya[3] + c * ya[4]
                            + c * yb[0] + s * yb[1] - c * yb[3] - s * yb[4])
        ha = 0.5 * (ya[2] + ya[5])
        hb = 0.5 * (yb[2] + yb[5])
        for j in range(6):
            v = ha * grad[e, 1, j] - hb * grad[e, 0, j]
            if j == 2 or j == 5:
                v += dpsi
            out[3 * e + j] -= kT * v
    for i in range(n):
        if not free[i]:
            out[i] = 0.0
    return logdet


@njit(cache=True, nogil=True)
def fixman_work(elements):
    """The work arrays of :func:`fixman_force` for ``elements`` elements."""
    return (np.zeros((elements, 2, 6)), np.zeros((elements, 4)), np.zeros((elements, 2, 2)),
            np.zeros((elements, 2, 2)), np.zeros((elements, 2, 2)), np.zeros((elements, 2, 2)),
            np.zeros((elements, 2, 2)), np.zeros((4, 6)))
