"""Exact equilibrium of the discretised planar chain (any deflection), docs/THEORY.md s. 7, 10.

The discretised filament of N Reissner elements of length l0 with a linear section law
has the energy U = sum_e (l0/2) [EA eps_e^2 + k_sGA gamma_e^2 + EI kappa_e^2]. For free
and grafted ends the map from the nodal DOFs (x, y, psi) to (node 0, psi_0, strains) has
a constant Jacobian, so in equilibrium (density exp(-U/kT), Lebesgue measure on the
DOFs: the flexible, stiff-spring Boltzmann distribution) the strains are independent
Gaussians,

    eps_e ~ N(0, kT/(EA l0)),  gamma_e ~ N(0, kT/(k_sGA l0)),  kappa_e ~ N(0, kT/(EI l0)),

and the chain is rebuilt from node 0: psi_{e+1} = psi_e + l0 kappa_e,
r_{e+1} = r_e + l0 [(1 + eps_e) t(psibar_e) + gamma_e n(psibar_e)], psibar_e the mean of
the element's node rotations. This module depends on nothing in the simulator.

Units: lengths um, stiffnesses EA, k_sGA in pN, EI in pN um^2, kT in pN um.
"""
from __future__ import annotations

import numpy as np

__all__ = ["ChainStrainVariances", "chain_strain_variances", "sample_chain",
           "chain_mean_square_end_to_end", "chain_mean_square_curvature",
           "chain_end_to_end_statistics"]


class ChainStrainVariances(tuple):
    """(var eps, var gamma, var kappa [1/um^2]) per element."""


def chain_strain_variances(element_length, axial_stiffness, shear_stiffness,
                           bending_stiffness, kT):
    """Equilibrium variances of the element strains: kT/(EA l0), kT/(k_sGA l0),
    kT/(EI l0). ``shear_stiffness=None`` or ``inf`` (and likewise axial) means rigid.

    >>> v = chain_strain_variances(0.5, 1e3, 1e2, 2.0, 4e-3)
    >>> [round(float(x), 8) for x in v]
    [8e-06, 8e-05, 0.004]
    """
    l0 = float(element_length)
    def var(k):
        if k is None or not np.isfinite(k):
            return 0.0
        return kT / (float(k) * l0)
    return ChainStrainVariances((var(axial_stiffness), var(shear_stiffness),
                                 var(bending_stiffness)))


def sample_chain(length, elements, axial_stiffness, shear_stiffness, bending_stiffness, kT,
                 size, rng=None):
    """Exact equilibrium samples of the node positions and rotations of the free or
    grafted chain, node 0 at the origin with psi_0 = 0 (the gauge of the free chain).

    Returns x, y, psi arrays of shape (size, elements + 1).
    """
    rng = np.random.default_rng(rng)
    n = int(elements)
    l0 = float(length) / n
    ve, vg, vk = chain_strain_variances(l0, axial_stiffness, shear_stiffness,
                                        bending_stiffness, kT)
    eps = rng.standard_normal((size, n)) * np.sqrt(ve)
    gam = rng.standard_normal((size, n)) * np.sqrt(vg)
    kap = rng.standard_normal((size, n)) * np.sqrt(vk)
    psi = np.concatenate([np.zeros((size, 1)), np.cumsum(l0 * kap, axis=1)], axis=1)
    pbar = 0.5 * (psi[:, 1:] + psi[:, :-1])
    c, s = np.cos(pbar), np.sin(pbar)
    dx = l0 * ((1 + eps) * c - gam * s)
    dy = l0 * ((1 + eps) * s + gam * c)
    zeros = np.zeros((size, 1))
    x = np.concatenate([zeros, np.cumsum(dx, axis=1)], axis=1)
    y = np.concatenate([zeros, np.cumsum(dy, axis=1)], axis=1)
    return x, y, psi


def chain_mean_square_end_to_end(length, elements, axial_stiffness, shear_stiffness,
                                 bending_stiffness, kT):
    """Exact <R^2> (um^2) of the free (or grafted) chain:

        <R^2> = l0^2 [ sum_{e,f} exp(-|e - f|_* l0^2 var_kappa / 2) + N (var_eps + var_gamma) ],

    with |e - f|_* = |e - f| - 1/2 for e != f and 0 for e = f (the variance of
    psibar_e - psibar_f is (|e - f| - 1/2) l0^2 var_kappa).

    >>> float(round(chain_mean_square_end_to_end(1.0, 10, None, None, 1e6, 4e-3), 6))
    1.0
    """
    n = int(elements)
    l0 = float(length) / n
    ve, vg, vk = chain_strain_variances(l0, axial_stiffness, shear_stiffness,
                                        bending_stiffness, kT)
    d = np.arange(1, n)
    cross = 2.0 * np.sum((n - d) * np.exp(-(d - 0.5) * l0 ** 2 * vk / 2.0))
    return l0 ** 2 * (n + cross + n * (ve + vg))


def chain_mean_square_curvature(element_length, bending_stiffness, kT):
    """Exact <kappa_e^2> = kT/(EI l0) (1/um^2) of every element."""
    return kT / (float(bending_stiffness) * float(element_length))


def chain_end_to_end_statistics(length, elements, axial_stiffness, shear_stiffness,
                                bending_stiffness, kT, samples=2_000_000, rng=0,
                                batch=200_000):
    """<R>, Var R and <R^2> of the exact chain by direct sampling (R = |r_N - r_0|),
    with their standard errors: dict of (value, standard_error)."""
    rng = np.random.default_rng(rng)
    rs = []
    left = int(samples)
    while left > 0:
        m = min(batch, left)
        x, y, _ = sample_chain(length, elements, axial_stiffness, shear_stiffness,
                               bending_stiffness, kT, m, rng)
        rs.append(np.hypot(x[:, -1], y[:, -1]))
        left -= m
    r = np.concatenate(rs)
    m = r.size
    r2 = r ** 2
    var = r.var(ddof=1)
    # SE of the sample variance: sqrt((mu4 - var^2)/m)
    mu4 = np.mean((r - r.mean()) ** 4)
    return {"mean": (float(r.mean()), float(r.std(ddof=1) / np.sqrt(m))),
            "variance": (float(var), float(np.sqrt(max(mu4 - var ** 2, 0.0) / m))),
            "mean_square": (float(r2.mean()), float(r2.std(ddof=1) / np.sqrt(m)))}
