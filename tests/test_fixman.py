"""The Fixman pseudo-potential of the frozen axial and shear strains
(polyfem/kernels/fixman.py, docs/THEORY.md section 10): the O(N) kernel against the dense
numpy twin, its force against finite differences, and the identity that makes
(kBT/2) ln det Z the right potential for the Reissner chain,
det(J^T C J) = const det C det(B C^-1 B^T), on strongly bent shapes."""
import numpy as np
import pytest

from polyfem.kernels import fixman as fx
from polyfem.kernels import fixman_reference as fr

KT = 4.045e-3


def _chain(r0, psi, a, b, l0):
    pb = 0.5 * (psi[1:] + psi[:-1])
    q = np.zeros(3 * psi.size)
    q[2::3] = psi
    q[0::3] = r0[0] + np.concatenate([[0.0], np.cumsum(l0 * (a * np.cos(pb) - b * np.sin(pb)))])
    q[1::3] = r0[1] + np.concatenate([[0.0], np.cumsum(l0 * (a * np.sin(pb) + b * np.cos(pb)))])
    return q


def _bent(gen, n, spread=0.6):
    l0 = 0.4 * (1 + 0.2 * gen.random(n))
    psi = np.cumsum(gen.standard_normal(n + 1) * spread)
    a = 1 + 0.02 * gen.standard_normal(n)
    b = 0.03 * gen.standard_normal(n)
    return l0, psi, a, b, _chain(gen.standard_normal(2), psi, a, b, l0)


@pytest.mark.parametrize("n", [1, 2, 7, 30])
def test_kernel_matches_the_dense_twin_and_finite_differences(n):
    gen = np.random.default_rng(n)
    l0, psi, a, b, q = _bent(gen, n)
    cinv = 1.0 / (0.5 + gen.random(q.size))
    cinv[2::3] *= 300.0  # a small rotational drag, as the Rayleigh one
    free = np.ones(q.size, bool)
    free[:3] = False
    out = np.zeros(q.size)
    logdet = fx.fixman_force(q, l0, cinv, KT, free, out, *fx.fixman_work(n))
    assert logdet == pytest.approx(fr.log_det_metric(q, l0, cinv), rel=1e-12, abs=1e-10)
    ref = fr.fixman_force(q, l0, cinv, KT, free)
    np.testing.assert_allclose(out, ref, rtol=0, atol=1e-7 * np.abs(ref).max())
    assert np.all(out[:3] == 0.0)


def test_rigid_constraint_weight_is_det_z_for_bent_chains():
    """ln det(J^T C J) - ln det Z is the same for every shape (J = dx/d(r0, psi) at fixed
    strains), so sqrt(det Z) is the whole rigid-constraint weight (constant C)."""
    gen = np.random.default_rng(5)
    n = 8
    c = 0.5 + gen.random(3 * (n + 1))
    diffs = []
    l0 = None
    for _ in range(4):
        lk, psi, a, b, q = _bent(gen, n)
        l0 = lk if l0 is None else l0  # one set of element lengths for all shapes
        q = _chain(q[:2], psi, a, b, l0)
        s0 = np.concatenate([q[:2], psi])
        jac = np.zeros((q.size, s0.size))
        h = 1e-6
        for k in range(s0.size):
            up, dn = s0.copy(), s0.copy()
            up[k] += h
            dn[k] -= h
            jac[:, k] = (_chain(up[:2], up[2:], a, b, l0) - _chain(dn[:2], dn[2:], a, b, l0)) / (2 * h)
        g = jac.T @ (c[:, None] * jac)
        diffs.append(np.linalg.slogdet(g)[1] - fr.log_det_metric(q, l0, 1.0 / c))
    assert np.ptp(diffs) < 1e-6
