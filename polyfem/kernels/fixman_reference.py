"""Plain-numpy twin of :mod:`polyfem.kernels.fixman`: the dense constraint metric
Z = B C^-1 B^T of the axial and shear strains (a_e, b_e), ln det Z by numpy, and the
Fixman force -(kBT/2) grad ln det Z by central differences (slow; for verification)."""
from __future__ import annotations

import numpy as np

from .metropolis_reference import strain_gradients


def constraint_metric(q, l0, cinv):
    """Dense Z (2N, 2N) with rows (a_0, b_0, a_1, b_1, ...); cinv the inverse lumped drag."""
    nel = l0.size
    b = np.zeros((2 * nel, q.size))
    for e, be in enumerate(strain_gradients(q, l0)):
        b[2 * e:2 * e + 2, 3 * e:3 * e + 6] = be[:2]
    return b @ (cinv[:, None] * b.T)


def log_det_metric(q, l0, cinv):
    sign, value = np.linalg.slogdet(constraint_metric(q, l0, cinv))
    assert sign > 0
    return value


def fixman_force(q, l0, cinv, kT, free, step=1e-6):
    """-(kBT/2) d ln det Z/dq on the free DOFs by central differences."""
    out = np.zeros(q.size)
    for i in np.flatnonzero(free):
        up, dn = q.copy(), q.copy()
        up[i] += step
        dn[i] -= step
        out[i] = -0.5 * kT * (log_det_metric(up, l0, cinv) - log_det_metric(dn, l0, cinv)) / (2 * step)
    return out
