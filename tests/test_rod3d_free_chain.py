"""The free 3-D chain's <R^2> through the dynamics (the compiled chain-proposal step)
against its exact discrete value (polyfem.theory.chain3d, docs/model3d.md section 4) at
SE <= 0.25 %, at L/lp = 0.6 and 2 (issue 11: "the free 3-D chain's <R^2> against its
exact discrete value"; tests/test_rod3d_brownian.py covers 1e-3, 1 and 3 at SE ~10 % of
L^2 - <R^2>, the oracle alone 1e-3 to 10)."""
import math

import numpy as np
import pytest

from polyfem.rod3d.brownian import BrownianRod3D, slender_body_drag
from polyfem.rod3d.equilibrium import sample_states
from polyfem.rod3d.rod import Rod3D, RodState
from polyfem.section import SolidCircle
from polyfem.theory import chain3d as chain

KT = 4.1e-3  # pN um


@pytest.mark.slow
@pytest.mark.parametrize("l_over_lp, dt_factor, steps", [
    (0.6, 1.0, 12000),
    pytest.param(2.0, 0.3, 80000, marks=pytest.mark.long),  # ~2 min: pytest --long
])
def test_free_chain_mean_square_end_to_end_is_the_exact_discrete_chain(l_over_lp, dt_factor,
                                                                        steps):
    """Free circular rod, L = 2 um, N = 10 (EA, GA set so that an element's thermal axial
    force is 0.1 of its Euler load, as in tests/test_rod3d_brownian.py), rotational drag
    100 zeta_t l0^2/12 (any positive friction leaves the equilibrium unchanged; it lets the
    step resolve the rotations), dt = dt_factor/lambda_1; 16 realizations from exact draws
    (SE over realizations). <R^2> against the quadrature of the exact chain, 4 SE, SE <=
    0.25 % (acceptance 0.52 at 0.6, 0.31 at 2; 16 x 12000 steps, ~20 s, and 16 x 80000,
    ~2 min; 16 x 50000 gave SE 0.253 % at L/lp = 2). Measured <R^2>/exact 1.0011 +- 0.0013
    (0.6) and 1.0015 +- 0.0019 (2). Power: the continuum worm-like chain 2 lp L - 2 lp^2 (1 - e^(-L/lp)) is
    > 4 SE away (the 1/N discretisation of the chain is resolved)."""
    length, n = 2.0, 10
    ei = KT * length / l_over_lp
    l0 = length / n
    ea = (0.1 * math.pi ** 2 * ei / l0 ** 1.5) ** 2 / KT
    stiffness = (ea, 0.5 * ea, 0.5 * ea, ei / 1.3, ei, ei)
    rod = Rod3D(length, n, stiffness, SolidCircle(radius=0.008), boundary="free")
    zeta = slender_body_drag(1e-3, length, rod.section.diameter)
    dt = dt_factor * zeta / (ei * (4.73 / length) ** 4)
    per, accepted = [], 0
    for ss in np.random.SeedSequence(40).spawn(16):
        rng = np.random.default_rng(ss)
        x, q = sample_states(rod, KT, 1, rng)
        bd = BrownianRod3D(rod, KT, dt, seed=rng,
                           rotational_drag_per_length=100 * zeta * l0 ** 2 / 12)
        _, r2 = bd.run(RodState(np.ascontiguousarray(x[0]), np.ascontiguousarray(q[0])), steps,
                       observe=lambda s: np.sum((s.positions[-1] - s.positions[0]) ** 2))
        per.append(r2.mean())
        accepted += bd.stats.accepted
    per = np.array(per)
    value, se = per.mean(), per.std(ddof=1) / math.sqrt(per.size)
    exact = chain.free_chain_mean_square_end_to_end(n, length, KT, stiffness)
    continuum = chain.wlc_mean_square_end_to_end_3d(length, ei / KT)
    acceptance = accepted / (16 * steps)
    print(f"L/lp = {l_over_lp}: <R^2>/exact = {value / exact:.5f} +- {se / exact:.5f}, "
          f"continuum/exact = {continuum / exact:.5f}, acceptance {acceptance:.3f}")
    assert se / exact <= 0.0025, se / exact
    assert abs(value - exact) < 4 * se, (value / exact, se / exact)
    assert abs(value - continuum) > 4 * se, (value / continuum, se / exact)
    assert acceptance > 0.1
