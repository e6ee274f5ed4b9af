"""Exact equilibrium states of a free or grafted 3-D rod (independent strain draws).

The target is exp(-E/kBT) with respect to Lebesgue measure on the positions and
Haar measure on each node's rotation (docs/model3d.md, sections 3 and 4). In
the chain coordinates (x_0, R_0, Lambda_e = R_e^T R_{e+1}, g_e) the energy is a
sum of per-element terms and the Jacobian is constant, so for free and grafted
ends the element strains are independent:

- Gamma_e = g_e - E1 ~ N(0, kBT/l0 diag(EA, k2GA, k3GA)^-1);
- psi_e = log Lambda_e has the density exp(-psi^T D psi/(2 l0 kBT)) x
  2(1 - cos|psi|)/|psi|^2 on |psi| <= pi, D = diag(GJ, EI2, EI3); drawn here by
  rejection from the Gaussian (acceptance probability the Haar factor, <= 1).

A state is rebuilt from node 0 (R_{e+1} = R_e exp(psi_e), x_{e+1} = x_e +
l0 R_e exp(psi_e/2) (E1 + Gamma_e)); node 0 sits at its reference pose, which is
the grafted clamp and, for a free rod, fixes the rigid-body motion (whose
measure is not normalisable) without changing any internal observable.

This module is the simulator's own sampler (it imports no theory);
``polyfem.theory.chain3d`` is the independent oracle it is tested against.

Units: um, pN, pN um (kBT), rad.
"""
from __future__ import annotations

import numpy as np

from ..errors import ParameterError, check_integer, check_real
from .rod import Rod3D
from .rotations import exp_quaternion, quaternion_multiply, rotate

__all__ = ["sample_relative_rotations", "sample_states", "EQUILIBRIUM_BOUNDARIES"]

#: boundaries whose equilibrium has independent strains
EQUILIBRIUM_BOUNDARIES = ("free", "grafted")


def sample_relative_rotations(size: int, l0: float, kT: float, stiffness,
                              rng: np.random.Generator) -> np.ndarray:
    """Exact draws (size, 3) of one element's relative rotation vector psi, rad.

    Parameters
    ----------
    size : int
    l0 : float
        Element length, um.
    kT : float
        pN um.
    stiffness : 3 floats
        (GJ, EI2, EI3), pN um^2.
    rng : numpy Generator
    """
    sd = np.sqrt(l0 * kT / np.asarray(stiffness, dtype=float))
    out = []
    have = 0
    while have < size:
        m = int(1.3 * (size - have)) + 16
        psi = rng.standard_normal((m, 3)) * sd
        t = np.linalg.norm(psi, axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            haar = np.where(t > 1e-6, 2.0 * (1.0 - np.cos(t)) / np.maximum(t, 1e-300) ** 2,
                            1.0)
        keep = psi[(t <= np.pi) & (rng.random(m) < haar)]
        out.append(keep)
        have += keep.shape[0]
    return np.concatenate(out)[:size]


def sample_states(rod: Rod3D, kT: float, size: int, rng: np.random.Generator):
    """``size`` independent equilibrium states of ``rod`` (free or grafted ends).

    Returns
    -------
    positions : ndarray (size, n_nodes, 3), um
    quaternions : ndarray (size, n_nodes, 4), unit, with q_e . q_{e+1} >= 0
    """
    if rod.boundary not in EQUILIBRIUM_BOUNDARIES:
        raise ParameterError(f"boundary: the exact equilibrium sampler needs "
                             f"{' or '.join(map(repr, EQUILIBRIUM_BOUNDARIES))} ends; got "
                             f"{rod.boundary!r}")
    kT = check_real("kT", kT, low=0.0, low_open=True, unit="pN um")
    size = check_integer("size", size, low=1, high=10 ** 9)
    n = rod.n_nodes
    ref = rod.reference_state()
    x = np.empty((size, n, 3))
    q = np.empty((size, n, 4))
    x[:, 0] = ref.positions[0]
    q[:, 0] = ref.quaternions[0]
    e1 = np.array([1.0, 0.0, 0.0])
    for e in range(rod.elements):
        l0 = float(rod.element_lengths[e])
        c = rod.stiffness[e]
        psi = sample_relative_rotations(size, l0, kT, c[3:], rng)
        gamma = rng.standard_normal((size, 3)) * np.sqrt(kT / (l0 * c[:3]))
        half = quaternion_multiply(q[:, e], exp_quaternion(0.5 * psi))
        x[:, e + 1] = x[:, e] + l0 * rotate(half, e1 + gamma)
        qn = quaternion_multiply(q[:, e], exp_quaternion(psi))
        q[:, e + 1] = qn / np.linalg.norm(qn, axis=1, keepdims=True)
    return x, q
