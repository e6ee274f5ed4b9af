"""The exact-chain oracle of the 3-D model (polyfem.theory.chain3d): quadrature against
its own direct sampler, the continuum worm-like chain as N grows, and the Haar factor."""
import numpy as np
import pytest

from polyfem.theory import chain3d as chain

KT = 4.1e-3


def stiffness_for(l_over_lp, length=2.0):
    ei = KT * length / l_over_lp
    return (1e9, 1e9, 1e9, ei / 1.3, ei, ei)


@pytest.mark.parametrize("l_over_lp", [1e-3, 0.1, 1.0, 10.0])
def test_quadrature_moments_match_direct_sampling(l_over_lp):
    """a = <exp(psi/2)>_11, m = <exp(psi)>_11 and <R^2> of the free chain (N = 10) by
    quadrature against rejection-sampled relative rotations and whole chains, 4 SE."""
    rng = np.random.default_rng(1)
    length, n = 2.0, 10
    st = stiffness_for(l_over_lp, length)
    l0 = length / n
    mom = chain.rotation_moments(l0, KT, st[3], st[4:])
    psi = chain.sample_relative_rotations(200000, l0, KT, st[3], st[4:], rng)
    for key, scale in (("a", 0.5), ("m", 1.0)):
        t = np.linalg.norm(scale * psi, axis=1)
        n1 = (psi[:, 0] / np.maximum(np.linalg.norm(psi, axis=1), 1e-300)) ** 2
        val = np.cos(t) + (1 - np.cos(t)) * n1
        se = val.std() / np.sqrt(val.size)
        assert abs(val.mean() - mom[key]) < 4 * se + 1e-12
    tip, _ = chain.sample_chains(40000, n, length, KT, st, rng)
    r2 = np.sum(tip ** 2, axis=1)
    exact = chain.free_chain_mean_square_end_to_end(n, length, KT, st)
    assert abs(r2.mean() - exact) < 4 * r2.std() / np.sqrt(r2.size)


def test_haar_factor_matters_for_flexible_elements():
    """Without the Haar factor (a plain Gaussian in psi) m would be wrong by far more than
    the sampling error at l0 = lp/2: the factor is not negligible (negative control)."""
    l0 = 0.5 / KT * KT  # l0 = lp/2 with EI = 2 l0 kT
    ei = 2 * l0 * KT
    mom = chain.rotation_moments(l0, KT, ei, (ei, ei))
    rng = np.random.default_rng(2)
    psi = rng.normal(size=(200000, 3)) * np.sqrt(l0 * KT / ei)
    t = np.linalg.norm(psi, axis=1)
    val = np.cos(t) + (1 - np.cos(t)) * psi[:, 0] ** 2 / t ** 2
    assert abs(val.mean() - mom["m"]) > 20 * val.std() / np.sqrt(val.size)


@pytest.mark.parametrize("l_over_lp", [1e-3, 1.0, 10.0])
def test_discrete_chain_tends_to_the_continuum_worm_like_chain(l_over_lp):
    """<R^2>_N -> 2 lp L - 2 lp^2 (1 - exp(-L/lp)) (3-D, lp = EI/kT) with error ~ 1/N."""
    length = 2.0
    st = stiffness_for(l_over_lp, length)
    wlc = chain.wlc_mean_square_end_to_end_3d(length, st[4] / KT)
    err = [chain.free_chain_mean_square_end_to_end(n, length, KT, st) / wlc - 1
           for n in (40, 160)]
    assert abs(err[1]) < 0.04
    assert err[0] / err[1] == pytest.approx(4.0, rel=0.15)
