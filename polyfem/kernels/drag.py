"""Compiled state-dependent drag: the anisotropic translational friction about nodal directors.

Anisotropic friction (Cyron & Wall 2010; docs/model.md section 8): per unit length
the drag force is -[zeta_par t t^T + zeta_perp (I - t t^T)] r_dot. Lumped per node
and built about the node's section director t_i = (cos psi_i, sin psi_i), the
mobility block of node i depends on psi_i alone and has no psi coupling, so
div M = 0 exactly and no kT div M (Ito) drift exists. The constant part of the
drag (rotations, element parts) is assembled on the Python side
(:mod:`polyfem.dynamics.drag`); the matched noise is in :mod:`polyfem.kernels.noise`.
"""
from __future__ import annotations

import math

from numba import njit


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
