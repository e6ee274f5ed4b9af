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

Hinged ends with every rotation free (``hinged-twist-free``: node 0 held in x, y, z,
node N in y, z; docs/model3d.md section 4.1): the equilibrium is the free chain's
weighted by 1/R^2 (R = |x_N - x_0|), turned so that its chord lies on +x or -x with a
uniform rotation about x. :func:`hinged_proposals` makes such turned free states and
:func:`hinged_chain` runs the independence-Metropolis chain that accepts a proposal with
probability min(1, R^2/R'^2) (exact in stationarity).

This module is the simulator's own sampler (it imports no theory);
``polyfem.theory.chain3d`` is the independent oracle it is tested against.

Units: um, pN, pN um (kBT), rad.
"""
from __future__ import annotations

import numpy as np

from ..dynamics.independence import independence_walk
from ..errors import ParameterError, check_integer, check_real
from .rod import Rod3D
from .rotations import exp_quaternion, quaternion_multiply, rotate

__all__ = ["sample_relative_rotations", "sample_states", "hinged_proposals", "hinged_chain",
           "EQUILIBRIUM_BOUNDARIES", "HINGED_BOUNDARIES", "HINGED_BURN_IN"]

#: boundaries whose equilibrium has independent strains
EQUILIBRIUM_BOUNDARIES = ("free", "grafted")
#: boundaries sampled exactly by the independence-Metropolis chain (1/R^2 weight)
HINGED_BOUNDARIES = ("hinged-twist-free",)
#: independence-Metropolis steps before a hinged state is used as a start
HINGED_BURN_IN = 64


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
                             f"{rod.boundary!r} (hinged ends: hinged_chain)")
    return _free_states(rod, kT, size, rng)


def _free_states(rod: Rod3D, kT: float, size: int, rng: np.random.Generator):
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


def _check_hinged(rod: Rod3D):
    if rod.boundary not in HINGED_BOUNDARIES:
        raise ParameterError(f"boundary: the hinged sampler needs "
                             f"{' or '.join(map(repr, HINGED_BOUNDARIES))} ends; got "
                             f"{rod.boundary!r}")


def hinged_proposals(rod: Rod3D, kT: float, size: int, rng: np.random.Generator):
    """Free equilibrium states turned about node 0 so that the chord lies on the x axis
    (toward +x or -x with probability 1/2), with a uniform turn about x: states that meet
    the hinged constraints, under which the hinged equilibrium has density proportional
    to 1/R^2 (module docstring).

    Returns positions (size, n, 3) um, quaternions (size, n, 4) and R (size,) um.
    """
    _check_hinged(rod)
    x, q = _free_states(rod, kT, size, rng)
    o = rod.reference_state().positions[0]
    chord = x[:, -1] - x[:, 0]
    r = np.linalg.norm(chord, axis=1)
    d = chord / r[:, None]
    target = np.zeros((size, 3))
    target[:, 0] = np.where(rng.random(size) < 0.5, 1.0, -1.0)
    # minimal rotation d -> target: q = (1 + d.t, d x t)/norm; d = -t: a half turn about z
    turn = np.concatenate([1.0 + np.sum(d * target, axis=1)[:, None], np.cross(d, target)],
                          axis=1)
    bad = turn[:, 0] < 1e-12
    turn[bad] = (0.0, 0.0, 0.0, 1.0)
    turn /= np.linalg.norm(turn, axis=1, keepdims=True)
    alpha = rng.uniform(0.0, 2.0 * np.pi, size)
    spin = np.zeros((size, 3))
    spin[:, 0] = alpha
    turn = quaternion_multiply(exp_quaternion(spin), turn)
    tb = np.repeat(turn[:, None], x.shape[1], axis=1)
    xh = o + rotate(tb.reshape(-1, 4), (x - o).reshape(-1, 3)).reshape(x.shape)
    xh[:, -1, 1:] = o[1:]        # on the axis exactly (round-off)
    qh = quaternion_multiply(tb.reshape(-1, 4), q.reshape(-1, 4)).reshape(q.shape)
    return np.ascontiguousarray(xh), np.ascontiguousarray(qh), r


def hinged_chain(rod: Rod3D, kT: float, count: int, rng: np.random.Generator, start=None):
    """``count`` independence-Metropolis steps for the hinged equilibrium: a proposal of
    :func:`hinged_proposals` replaces the current state with probability
    min(1, R^2/R'^2), the ratio of the 1/R^2 weights. Exact in stationarity; rejected
    proposals repeat the state (the statistics' blocking accounts for it).

    ``start`` = (positions, quaternions) of a hinged state; default: a proposal followed by
    :data:`HINGED_BURN_IN` steps. Returns positions (count, n, 3), quaternions
    (count, n, 4) and the number of accepted proposals.
    """
    _check_hinged(rod)
    count = check_integer("count", count, low=1, high=10 ** 9)
    if start is None:
        x0, q0, _ = hinged_proposals(rod, kT, 1, rng)
        x, q, _ = hinged_chain(rod, kT, HINGED_BURN_IN, rng, (x0[0], q0[0]))
        start = (x[-1], q[-1])
    xc, qc = (np.asarray(a, float) for a in start)
    xp, qp, rp = hinged_proposals(rod, kT, count, rng)
    keep, accepted = independence_walk(float(np.linalg.norm(xc[-1] - xc[0])), rp,
                                       rng.random(count), power=2)
    x = np.where((keep < 0)[:, None, None], xc[None], xp[np.maximum(keep, 0)])
    q = np.where((keep < 0)[:, None, None], qc[None], qp[np.maximum(keep, 0)])
    return x, q, accepted
