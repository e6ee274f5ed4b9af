"""Numpy reference of the geometrically exact (Simo-Reissner) 2-D beam element.

This is the readable twin of :mod:`polyfem.kernels.element`; tests tie the two
together and tie its linearisation to the scikit-fem forms of
:mod:`polyfem.forms.timoshenko`.

Kinematics (docs/model.md, THEORY.md section 3.3 "discrete geometrically exact
chain"). Element e joins nodes a and b, reference length l0, element DOFs
q_e = (x_a, y_a, psi_a, x_b, y_b, psi_b). With the chord vector
Delta = r_b - r_a and the frame of the element's *mean* cross-section rotation
psibar = (psi_a + psi_b)/2, t = (cos psibar, sin psibar), n = (-sin psibar, cos psibar):

    a = Delta . t / l0,    b = Delta . n / l0          (chord in the section frame)
    Reissner:  eps = a - 1,           gamma = b         (geometrically exact)
    chord:     eps = |Delta|/l0 - 1,  gamma = atan2(b, a)   (Crisfield's chord frame,
               kept only as a documented negative control)
    kappa = (psi_b - psi_a) / l0

Both are objective: a rigid rotation adds the same angle to psi_a, psi_b and
to the chord, leaving (a, b) unchanged. One-point integration of the strains
is the locking-free element. Energy of the element: l0 W(eps, gamma, kappa);
internal force f_e = dE/dq_e = l0 sum_i sigma_i ds_i/dq_e; consistent tangent
K_e = l0 [ sum_ij D_ij ds_i ds_j^T + sum_i sigma_i d^2 s_i/dq_e^2 ].
Rotations are unbounded reals: only cos/sin of psibar and differences of psi enter.
"""
from __future__ import annotations

import numpy as np

__all__ = ["STRAIN_MEASURES", "element_strains", "element_response", "assemble",
           "energy", "internal_force", "tangent_stiffness"]

#: name -> code used by the kernels.
STRAIN_MEASURES = {"reissner": 0, "chord": 1}

_G = np.array([[-1.0, 0.0, 0.0, 1.0, 0.0, 0.0],
               [0.0, -1.0, 0.0, 0.0, 1.0, 0.0]])
_H = np.array([0.0, 0.0, 0.5, 0.0, 0.0, 0.5])
_K = np.array([0.0, 0.0, -1.0, 0.0, 0.0, 1.0])


def element_strains(qe, l0, measure="reissner"):
    """Strains and their first and second derivatives for each element.

    Parameters
    ----------
    qe : array, shape (n, 6)
        Element DOFs (um, um, rad, um, um, rad).
    l0 : array, shape (n,)
        Reference element lengths, um.
    measure : "reissner" or "chord"

    Returns
    -------
    s : (n, 3) strains (eps, gamma, kappa)
    ds : (n, 3, 6) gradients
    d2s : (n, 3, 6, 6) Hessians
    """
    qe = np.atleast_2d(np.asarray(qe, dtype=float))
    l0 = np.broadcast_to(np.asarray(l0, dtype=float), qe.shape[:1])
    n = qe.shape[0]
    dx = qe[:, 3] - qe[:, 0]
    dy = qe[:, 4] - qe[:, 1]
    pbar = 0.5 * (qe[:, 2] + qe[:, 5])
    c, s_ = np.cos(pbar), np.sin(pbar)
    a = (dx * c + dy * s_) / l0
    b = (-dx * s_ + dy * c) / l0
    tvec = np.stack([c, s_], axis=1)
    nvec = np.stack([-s_, c], axis=1)
    Gt = (tvec @ _G) / l0[:, None]          # (n, 6): G^T t / l0
    Gn = (nvec @ _G) / l0[:, None]
    da = Gt + b[:, None] * _H
    db = Gn - a[:, None] * _H
    hh = np.einsum("i,j->ij", _H, _H)
    d2a = (np.einsum("ni,j->nij", Gn, _H) + np.einsum("i,nj->nij", _H, Gn)
           - a[:, None, None] * hh)
    d2b = (-np.einsum("ni,j->nij", Gt, _H) - np.einsum("i,nj->nij", _H, Gt)
           - b[:, None, None] * hh)

    s = np.empty((n, 3))
    ds = np.empty((n, 3, 6))
    d2s = np.zeros((n, 3, 6, 6))
    if measure == "reissner":
        s[:, 0] = a - 1.0
        s[:, 1] = b
        ds[:, 0], ds[:, 1] = da, db
        d2s[:, 0], d2s[:, 1] = d2a, d2b
    elif measure == "chord":
        rho2 = a * a + b * b
        rho = np.sqrt(rho2)
        s[:, 0] = rho - 1.0
        s[:, 1] = np.arctan2(b, a)
        # first derivatives in (a, b)
        ea, eb = a / rho, b / rho
        ga, gb = -b / rho2, a / rho2
        eaa, eab, ebb = b * b / rho ** 3, -a * b / rho ** 3, a * a / rho ** 3
        gaa, gab, gbb = 2 * a * b / rho2 ** 2, (b * b - a * a) / rho2 ** 2, -2 * a * b / rho2 ** 2
        ds[:, 0] = ea[:, None] * da + eb[:, None] * db
        ds[:, 1] = ga[:, None] * da + gb[:, None] * db

        def second(faa, fab, fbb, fa, fb):
            return (faa[:, None, None] * np.einsum("ni,nj->nij", da, da)
                    + fab[:, None, None] * (np.einsum("ni,nj->nij", da, db)
                                            + np.einsum("ni,nj->nij", db, da))
                    + fbb[:, None, None] * np.einsum("ni,nj->nij", db, db)
                    + fa[:, None, None] * d2a + fb[:, None, None] * d2b)

        d2s[:, 0] = second(eaa, eab, ebb, ea, eb)
        d2s[:, 1] = second(gaa, gab, gbb, ga, gb)
    else:
        raise ValueError(f"measure must be one of {sorted(STRAIN_MEASURES)}; got {measure!r}")
    s[:, 2] = (qe[:, 5] - qe[:, 2]) / l0
    ds[:, 2] = _K[None, :] / l0[:, None]
    return s, ds, d2s


def element_response(qe, l0, law, params=None, measure="reissner"):
    """Energy (n,), internal force (n, 6) and tangent (n, 6, 6) per element.

    ``law`` is a :class:`polyfem.material.ConstitutiveLaw`; ``params`` an
    optional per-element table (n, n_params) overriding its row.
    """
    l0 = np.broadcast_to(np.asarray(l0, dtype=float), np.atleast_2d(qe).shape[:1])
    s, ds, d2s = element_strains(qe, l0, measure)
    w, sig, d = law.evaluate(s, params)
    e = l0 * w
    f = l0[:, None] * np.einsum("ni,nij->nj", sig, ds)
    k = l0[:, None, None] * (np.einsum("nik,nij,nkl->njl", d, ds, ds)
                             + np.einsum("ni,nijk->njk", sig, d2s))
    return e, f, k


def _gather(q):
    q = np.asarray(q, dtype=float)
    nel = q.size // 3 - 1
    idx = 3 * np.arange(nel)[:, None] + np.arange(6)[None, :]
    return q[idx], idx


def assemble(q, l0, law, params=None, measure="reissner"):
    """Global energy (pN um), internal force (3(N+1),) and dense tangent."""
    qe, idx = _gather(q)
    e, f, k = element_response(qe, l0, law, params, measure)
    n = q.size
    F = np.zeros(n)
    K = np.zeros((n, n))
    np.add.at(F, idx, f)
    for el in range(idx.shape[0]):
        K[np.ix_(idx[el], idx[el])] += k[el]
    return e.sum(), F, K


def energy(q, l0, law, params=None, measure="reissner"):
    return assemble(q, l0, law, params, measure)[0]


def internal_force(q, l0, law, params=None, measure="reissner"):
    return assemble(q, l0, law, params, measure)[1]


def tangent_stiffness(q, l0, law, params=None, measure="reissner"):
    return assemble(q, l0, law, params, measure)[2]
