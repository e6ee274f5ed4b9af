"""The free planar chain's end-to-end density from its characteristic function
(polyfem.theory.chain_density, docs/THEORY.md section 10.9), the part of the hinged oracle
that replaces the rare, heavily weighted nearly closed chains.

Held against (a) the closed-form <R^2> of the exact chain (the curvature of G at k = 0,
shear- and axially soft strains included) and (b) direct sampling of the chain's
independent strains: the probability and first moment of R < 0.3 L."""
import numpy as np
import pytest

from polyfem import theory
from polyfem.theory.chain_density import (
    free_chain_characteristic_function,
    free_chain_end_density,
    free_chain_end_to_end_moments,
)

KT = 4.045e-3


@pytest.mark.parametrize("ratio, n, soft", [(2.0, 5, 0.0), (4.0, 10, 0.1), (0.6, 8, 0.05)])
def test_curvature_at_zero_wavenumber_is_the_exact_mean_square(ratio, n, soft):
    """1 - G(k) = k^2 <R^2>/4 - k^4 <R^4>/64 + ...: (1 - G)/k^2 at three small k, fitted in
    powers of k^2, gives <R^2> to 1e-9."""
    length = 10.0
    ei = KT * length / ratio
    l0 = length / n
    ea = KT / (l0 * soft ** 2) if soft else 1e7 * ei
    kga = 0.5 * ea
    k = np.array([1e-2, 2e-2, 3e-2]) / length
    g = free_chain_characteristic_function(k, length, n, ea, kga, ei, KT)
    c = (1 - g) / k ** 2
    r2 = 4 * np.linalg.solve(np.vstack([np.ones(3), k ** 2, k ** 4]).T, c)[0]
    exact = theory.chain_mean_square_end_to_end(length, n, ea, kga, ei, KT)
    assert r2 == pytest.approx(exact, rel=1e-9)


@pytest.mark.parametrize("ratio, n", [(2.4, 20), (10.0, 20), (2.0, 5)])
def test_the_density_near_closure_is_that_of_direct_samples(ratio, n):
    """P(R < 0.3 L) and <R; R < 0.3 L> from the density against 4e6 direct draws, to 4 SE
    (SE 0.1 % at L/lp = 10, 0.6-1 % at 2 to 2.4); the extrapolation error estimate is below
    1e-3 of the density (the oracle needs the stratum to ~1e-3)."""
    length = 10.0
    ei = KT * length / ratio
    ea = kga = 1e7 * ei
    eps = 0.3 * length
    x, w = np.polynomial.legendre.leggauss(24)
    rq = eps * (x + 1) / 2
    f, err = free_chain_end_density(rq, length, n, ea, kga, ei, KT)
    assert np.all(err <= 1e-3 * f)
    jac = 2 * np.pi * w * eps / 2
    p_exact, r_exact = np.sum(jac * f * rq), np.sum(jac * f * rq ** 2)
    xs, ys, _ = theory.sample_chain(length, n, ea, kga, ei, KT, 4_000_000, np.random.default_rng(7))
    r = np.hypot(xs[:, -1], ys[:, -1])
    inside = r < eps
    p = inside.mean()
    rin = np.where(inside, r, 0.0)
    assert abs(p - p_exact) < 4 * np.sqrt(p * (1 - p) / r.size), (p, p_exact)
    assert abs(rin.mean() - r_exact) < 4 * rin.std() / np.sqrt(r.size), (rin.mean(), r_exact)


def test_the_hinged_oracle_does_not_depend_on_where_the_exact_region_ends():
    """L = 2.4 lp, N = 20: Var R (where the weighted draws had a 0.9 % SE) with the exact
    region R < 0.2 L and < 0.35 L agree within 4 SE, each SE <= 0.25 %."""
    length, n = 20.0, 20
    ei = KT * length / 2.4
    ea = kga = 1e7 * ei
    a = theory.hinged_chain_statistics(length, n, ea, kga, ei, KT, samples=1_000_000, rng=3,
                                       small_r=0.2)
    b = theory.hinged_chain_statistics(length, n, ea, kga, ei, KT, samples=1_000_000, rng=4,
                                       small_r=0.35)
    for key in ("variance", "mean", "mean_square_curvature"):
        (va, sa), (vb, sb) = a[key], b[key]
        assert max(sa / va, sb / vb) <= 0.0025, (key, sa / va, sb / vb)
        assert abs(va - vb) < 4 * np.hypot(sa, sb), (key, va, sa, vb, sb)


@pytest.mark.parametrize("ratio, n", [(0.6, 30), (4.0, 10), (10.0, 40)])
def test_exact_mean_end_to_end_distance_is_that_of_direct_samples(ratio, n):
    """<R> and Var R of the free chain from G against 2e6 direct draws (SE 0.003-0.03 % on
    <R>, 0.08-0.23 % on Var R), to 4 SE; the quadrature's error estimate (halving the
    reach) is below 1e-4 of Var R, and doubling the reach moves Var R by less than it."""
    length = 10.0
    ei = KT * length / ratio
    ea = kga = 1e7 * ei
    exact = free_chain_end_to_end_moments(length, n, ea, kga, ei, KT)
    assert exact["variance_error"] < 1e-4 * exact["variance"]
    far = free_chain_end_to_end_moments(length, n, ea, kga, ei, KT, reach=48.0)
    assert abs(far["variance"] - exact["variance"]) <= exact["variance_error"]
    mc = theory.chain_end_to_end_statistics(length, n, ea, kga, ei, KT, samples=2_000_000, rng=9)
    for key in ("mean", "variance"):
        value, se = mc[key]
        assert abs(value - exact[key]) < 4 * se, (key, value, se, exact[key])
