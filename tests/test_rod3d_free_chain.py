"""The free 3-D chain's <R^2> through the dynamics (the compiled chain-proposal step)
against its exact discrete value (polyfem.theory.chain3d, docs/model3d.md section 4) at
SE <= 0.25 %, at L/lp = 0.6 and 2 (issue 11: "the free 3-D chain's <R^2> against its
exact discrete value"; tests/test_rod3d_brownian.py covers 1e-3, 1 and 3 at SE ~10 % of
L^2 - <R^2>, the oracle alone 1e-3 to 10)."""
import pytest
from rod3d_chain import free_chain_mean_square


@pytest.mark.slow
@pytest.mark.parametrize("l_over_lp, dt_factor, steps, drag_factor, min_acceptance", [
    (0.6, 1.0, 12000, 100.0, 0.1),
    (0.6, 1.0, 4000, None, 0.3),
    pytest.param(2.0, 0.3, 80000, 100.0, 0.1, marks=pytest.mark.long),  # pytest --long
])
def test_free_chain_mean_square_end_to_end_is_the_exact_discrete_chain(
        l_over_lp, dt_factor, steps, drag_factor, min_acceptance):
    """Free circular rod, L = 2 um, N = 10 (EA, GA set so that an element's thermal axial
    force is 0.1 of its Euler load, as in tests/test_rod3d_brownian.py), rotational drag
    100 zeta_t l0^2/12 (any positive friction leaves the equilibrium unchanged; it lets the
    step resolve the rotations) or the section's own spin drag 4 pi eta r^2 (None, 1/600 of
    that), dt = dt_factor/lambda_1; 16 realizations from exact draws (SE over
    realizations). <R^2> against the quadrature of the exact chain, 4 SE, SE <= 0.25 %.
    Power: the continuum worm-like chain 2 lp L - 2 lp^2 (1 - e^(-L/lp)) is > 4 SE away
    (the 1/N discretisation of the chain is resolved). The chain is anchored at its
    friction-weighted centroid (the free rods' default, :mod:`chain_coordinates`); with the
    own spin drag it accepts 0.47 (node 0 as anchor: 0.12), the bound guards that."""
    value, se, exact, continuum, acceptance = free_chain_mean_square(
        l_over_lp, dt_factor, steps, 40, rotational_drag_factor=drag_factor)
    print(f"L/lp = {l_over_lp}: <R^2>/exact = {value / exact:.5f} +- {se / exact:.5f}, "
          f"continuum/exact = {continuum / exact:.5f}, acceptance {acceptance:.3f}")
    assert se / exact <= 0.0025, se / exact
    assert abs(value - exact) < 4 * se, (value / exact, se / exact)
    assert abs(value - continuum) > 4 * se, (value / continuum, se / exact)
    assert acceptance > min_acceptance
