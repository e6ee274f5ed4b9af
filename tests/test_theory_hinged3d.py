"""The exact hinged 3-D chain oracle (polyfem.theory.chain3d.hinged_chain_statistics,
docs/model3d.md section 4.1): the free chain weighted by 1/R^2, turned so that its chord lies
on +-x with a uniform rotation about x. Held against (a) the small-deflection limit, where the
midpoint <y^2> and <z^2> are kT times the mean of the two bending planes' midpoint compliances
of the discretised rod (its material stiffness K_mat; a rectangle, so that the planes
differ); (b) a Hamiltonian Monte Carlo of exp(-U/kT) on the hinged rod's own DOFs (positions
and node rotations, Lebesgue x Haar, the compiled element energy), an independent route that
assumes nothing about strains or weights, at L = 2 lp where the weight moves <R^2> by several
per cent from the free chain."""
import numpy as np
import pytest

from polyfem.rod3d import Rod3D
from polyfem.theory import chain3d

KT = 4.1e-3


def _midpoint_compliances(length, n, stiffness):
    """kT-free midpoint compliances (y, z) of the linear rod held at node 0 (x, y, z and
    the twist, which removes the rigid rotation about the chord) and at node N (y, z)."""
    rod = Rod3D(length, n, stiffness, boundary="hinged")
    k = rod.material_stiffness(rod.reference_state())
    free = rod.free_dofs
    c = np.linalg.inv(k[np.ix_(free, free)])
    iy = int(np.flatnonzero(free == 6 * (n // 2) + 1)[0])
    iz = int(np.flatnonzero(free == 6 * (n // 2) + 2)[0])
    return c[iy, iy], c[iz, iz]


def test_discrete_midpoint_compliance_is_the_closed_form():
    """K_mat^-1 at the midpoint of the one-point element (N even):
    L^3/(48 EI) (1 - 1/N^2) + L/(4 kGA), in each plane, to 1e-9."""
    length = 2.0
    for n in (4, 10):
        st = (1e5, 50.0, 80.0, 1.0, 20.0, 80.0)
        cy, cz = _midpoint_compliances(length, n, st)
        for c, ei, kga in ((cy, st[5], st[1]), (cz, st[4], st[2])):
            closed = length ** 3 / (48 * ei) * (1 - 1 / n ** 2) + length / (4 * kga)
            assert c == pytest.approx(closed, rel=1e-9)


def test_hinged_oracle_small_deflection_is_the_mean_midpoint_compliance():
    """L/lp = 1e-4 (stiff plane), 2:1 section (EI3 = 4 EI2), N = 10: <y_mid^2> = <z_mid^2> =
    kT (c_y + c_z)/2, the uniform rotation about the chord averaging the two planes, within
    4 SE at SE 0.22 % (5e5 draws); nonlinear terms are O(L/lp). Power: the planes' own
    values kT c_y, kT c_z are 60 % from it (a missing rotation about the chord fails)."""
    n, length = 10, 2.0
    ei3 = KT * 1e4 * length
    st = (1e5, 2e3, 2e3, ei3 / 4 / 1.3, ei3 / 4, ei3)
    cy, cz = _midpoint_compliances(length, n, st)
    expected = KT * (cy + cz) / 2
    s = chain3d.hinged_chain_statistics(n, length, KT, st, samples=500_000, rng=2)
    for key in ("y_mid_mean_square", "z_mid_mean_square"):
        value, se = s[key]
        assert se / value < 0.0025
        assert abs(value - expected) < 4 * se, (key, value, se, expected)
    assert abs(KT * cy - expected) > 40 * se
    assert s["mean"][0] == pytest.approx(length, rel=1e-3)


def _hmc(rod, chains, trajectories, burn, seed, leapfrog=10, h=0.3, mass=(1.0, 1.0)):
    """Per-chain means of (R^2, y_mid^2, z_mid^2, twist^2) from Hamiltonian Monte Carlo on
    the rod's free DOFs with the element's own energy and spatial force (the gradient
    along spatial increments): leapfrog kicks p -= h/2 f, drifts x += h p_t/m_t and
    R -> exp(h p_r/m_r) R. Each sub-step preserves Lebesgue x Haar x dp (left
    multiplication at fixed p) and the scheme is reversible under p -> -p, so the
    Metropolis test on H = U + |p|^2/2m makes exp(-U/kT) dx dHaar(R) stationary."""
    rng = np.random.default_rng(seed)
    n = rod.n_nodes
    free = np.zeros(rod.n_dofs, bool)
    free[rod.free_dofs] = True
    m = np.tile(np.r_[[mass[0]] * 3, [mass[1]] * 3], n)
    from polyfem.observables3d import tip_twist

    sums = np.zeros((chains, 4))
    acc = 0
    for c in range(chains):
        s = rod.reference_state()
        u, f = rod.energy(s), rod.internal_force(s)
        kept = 0
        for it in range(trajectories):
            step = h * rng.uniform(0.6, 1.0)
            p = rng.standard_normal(rod.n_dofs) * np.sqrt(m * KT) * free
            h0 = u + 0.5 * np.sum(p ** 2 / m)
            y, fy = s, f
            for _ in range(leapfrog):
                p = p - 0.5 * step * fy * free
                y = y.incremented(step * p / m)
                fy = rod.internal_force(y)
                p = p - 0.5 * step * fy * free
            uy = rod.energy(y)
            h1 = uy + 0.5 * np.sum(p ** 2 / m)
            if np.isfinite(h1) and rng.random() < np.exp(min(0.0, -(h1 - h0) / KT)):
                s, u, f = y, uy, fy
                acc += 1
            if it >= burn:
                x = s.positions
                sums[c] += [(x[-1, 0] - x[0, 0]) ** 2, x[n // 2, 1] ** 2, x[n // 2, 2] ** 2,
                            tip_twist(s.quaternions[None])[0] ** 2]
                kept += 1
        sums[c] /= kept
    return sums, acc / (chains * trajectories)


def _large_deflection_case():
    """L = 2 lp, N = 4, soft axial and shear strains (rms 0.1), EI3 = 2 EI2."""
    n, length, lp = 4, 1.0, 0.5
    l0 = length / n
    ei = KT * lp
    ea = KT / (l0 * 0.1 ** 2)
    st = (ea, ea, ea, ei / 1.3, ei, 2 * ei)
    rod = Rod3D(length, n, st, boundary="hinged-twist-free")
    return rod, st, (ea / l0, ei / l0 + ea * l0 / 4)


def _check_hmc_against_oracle(chains, trajectories, max_se):
    rod, st, mass = _large_deflection_case()
    sums, acc = _hmc(rod, chains, trajectories, 100, 11, h=0.6, mass=mass)
    assert acc > 0.6
    exact = chain3d.hinged_chain_statistics(rod.elements, rod.length, KT, st,
                                            samples=1_000_000, rng=5)
    keys = ("mean_square", "y_mid_mean_square", "z_mid_mean_square", "twist_mean_square")
    for row, key in zip(sums.T, keys):
        value, se = row.mean(), row.std(ddof=1) / np.sqrt(row.size)
        ref, ref_se = exact[key]
        assert abs(value - ref) < 4 * np.hypot(se, ref_se), (key, value, se, ref, ref_se)
    r2_se = sums[:, 0].std(ddof=1) / np.sqrt(chains) / sums[:, 0].mean()
    assert r2_se < max_se
    # the weight is not negligible: the free chain's <R^2> is 11 % higher (> 6 SE)
    assert exact["free_mean_square"] / exact["mean_square"][0] - 1 > 6 * r2_se
    return sums, exact


@pytest.mark.slow
def test_hinged_oracle_is_the_boltzmann_distribution_on_the_hinged_dofs():
    """L = 2 lp, N = 4: HMC on the hinged DOFs (16 chains x 1200 trajectories, ~30 s)
    against the weighted free chain (1e6 draws) within 4 SE: <R^2>, <y_mid^2>, <z_mid^2>
    and the tip twist <phi^2>. SE 1.3 % on <R^2> (the spread of the 16 chains). Power: the
    free chain's <R^2> is 11 % higher (8 SE), the 2-D weight 1/R gives 6 % higher (5 SE),
    so a missing or wrong weight fails; 0.25 % needs 16 times the run (the long test)."""
    _check_hmc_against_oracle(16, 1300, 0.015)


@pytest.mark.long
def test_hinged_oracle_is_the_boltzmann_distribution_at_quarter_percent():
    """The same at SE <= 0.25 % on <R^2>: 32 chains x 36000 trajectories (~13 min of one
    core). Measured in two runs of 16 chains (seeds 11 and 12, ~7 min each), not in this
    exact call: docs/model3d.md section 5."""
    _check_hmc_against_oracle(32, 36000, 0.0025)


def test_hinged_oracle_stratum_is_consistent_where_the_weights_are_heavy_tailed():
    """L = 4 lp, N = 10 (stiff axial and shear): the weight 1/R^2 has an infinite second
    moment, and the plain weighted <R> of three 4e5-draw seeds spread from 0.845 to 0.880
    (reported SE ~0.009). With the nearly closed chains (R < small_r L) from the locally
    quadratic free density (chain3d.hinged_chain_statistics): the exact region ending at
    0.2 L (8e5 draws) and at 0.35 L (4e5) give <R> and Var R within 4 SE of each other,
    each SE <= 0.5 %."""
    length, n = 2.0, 10
    ei = KT * length / 4.0
    st = (1e5 * ei, 1e5 * ei, 1e5 * ei, ei / 1.3, ei, ei)
    a = chain3d.hinged_chain_statistics(n, length, KT, st, samples=800_000, rng=1, small_r=0.2)
    b = chain3d.hinged_chain_statistics(n, length, KT, st, samples=400_000, rng=2, small_r=0.35)
    for key in ("mean", "variance"):
        (va, sa), (vb, sb) = a[key], b[key]
        assert max(sa / va, sb / vb) <= 0.005, (key, sa / va, sb / vb)
        assert abs(va - vb) < 4 * np.hypot(sa, sb), (key, va, sa, vb, sb)
