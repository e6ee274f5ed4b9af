"""The accept/reject walk of an independence-Metropolis chain whose target is the proposal
distribution weighted by R^-p (hinged ends: p = 1 in 2-D, docs/THEORY.md section 10.6;
p = 2 in 3-D, docs/model3d.md section 4.1). Shared by the 2-D sampler
(:mod:`polyfem.dynamics.model`) and the 3-D one (:mod:`polyfem.rod3d.equilibrium`).
"""
from __future__ import annotations

import numpy as np


def independence_walk(r_current: float, r_proposals, uniforms, power: int):
    """Which state the chain holds after each step, from the current state's R (um), the
    proposals' R and one uniform per step: proposal k replaces the held state when
    u_k R_k^p < R_held^p (probability min(1, (R_held/R_k)^p), the ratio of the R^-p
    weights).

    Returns (keep, accepted): keep[k] is the index of the proposal held after step k, or
    -1 while the starting state is held; accepted is the number of accepted proposals.
    """
    r_new = np.asarray(r_proposals, float)
    u = np.asarray(uniforms, float)
    keep = np.empty(r_new.size, dtype=np.int64)
    cur, r_cur, accepted = -1, float(r_current), 0
    for k in range(r_new.size):
        if u[k] * r_new[k] ** power < r_cur ** power:
            cur, r_cur = k, r_new[k]
            accepted += 1
        keep[k] = cur
    return keep, accepted
