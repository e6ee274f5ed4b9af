"""The exact hinged-chain oracle (polyfem.theory.hinged_chain_statistics, docs/THEORY.md
section 10.6): the free chain weighted by 1/R. Held against (a) a Hamiltonian Monte Carlo
of exp(-U/kT) on the hinged chain's own DOFs (Lebesgue measure, y_0 = y_N = 0), an
independent route that assumes nothing about strains or weights, at a large deflection
(L = 2 lp) where the weight moves <kappa^2> by +9 % and <R^2> by -5 % from the free chain;
(b) the small-deflection limit, where <y_mid^2> is kT times the midpoint compliance of the
discretised beam (the scikit-fem stiffness of polyfem's forms)."""
import numpy as np
import pytest

from polyfem import theory
from polyfem.beam import Filament
from polyfem.boundary import BoundaryConditions
from polyfem.material import make_material
from polyfem.section import HollowCircle

KT = 4.045e-3


def _energy_and_gradient(x, y, psi, l0, ea, kga, ei):
    """U = sum_e (l0/2)[EA eps^2 + k_sGA gamma^2 + EI kappa^2] of chains (rows), Reissner
    strains in the frame of the mean node rotation, and its gradient."""
    dx, dy = np.diff(x, axis=1), np.diff(y, axis=1)
    pb = 0.5 * (psi[:, 1:] + psi[:, :-1])
    c, s = np.cos(pb), np.sin(pb)
    eps = (c * dx + s * dy) / l0 - 1.0
    gam = (-s * dx + c * dy) / l0
    kap = np.diff(psi, axis=1) / l0
    u = 0.5 * l0 * np.sum(ea * eps ** 2 + kga * gam ** 2 + ei * kap ** 2, axis=1)
    gdx = ea * eps * c - kga * gam * s
    gdy = ea * eps * s + kga * gam * c
    gpb = l0 * (ea * eps * gam - kga * gam * (1.0 + eps))
    gk = ei * kap
    gx, gy, gp = np.zeros_like(x), np.zeros_like(y), np.zeros_like(psi)
    gx[:, 1:] += gdx
    gx[:, :-1] -= gdx
    gy[:, 1:] += gdy
    gy[:, :-1] -= gdy
    gp[:, 1:] += 0.5 * gpb + gk
    gp[:, :-1] += 0.5 * gpb - gk
    return u, gx, gy, gp


def _hinged_hmc(n, length, ea, kga, ei, chains, iterations, burn, seed, leapfrog=16, h=0.35):
    """Per-chain means of R^2, y_mid^2, the element-mean kappa^2 and R from Hamiltonian Monte
    Carlo (leapfrog, Metropolis test, jittered step) on the DOFs x_i, psi_i and the inner
    y_i; masses scale the translations by max(EA, k_sGA)/l0 and rotations by EI/l0."""
    rng = np.random.default_rng(seed)
    l0 = length / n
    x = np.tile(np.linspace(0.0, length, n + 1), (chains, 1))
    y, psi = np.zeros_like(x), np.zeros_like(x)
    mx, mp = max(ea, kga) / l0, ei / l0 + kga * l0 / 4
    inner = np.ones(n + 1)
    inner[[0, -1]] = 0.0
    u, gx, gy, gp = _energy_and_gradient(x, y, psi, l0, ea, kga, ei)
    sums, accepted = np.zeros((4, chains)), 0.0
    for it in range(iterations):
        step = h * rng.uniform(0.6, 1.0)
        px = rng.standard_normal(x.shape) * np.sqrt(mx * KT)
        py = rng.standard_normal(x.shape) * np.sqrt(mx * KT) * inner
        pp = rng.standard_normal(x.shape) * np.sqrt(mp * KT)
        h0 = u + ((px ** 2 + py ** 2).sum(1) / mx + (pp ** 2).sum(1) / mp) / 2
        nx, ny, npsi, ngx, ngy, ngp = x, y, psi, gx, gy, gp
        for _ in range(leapfrog):
            px, py, pp = px - step / 2 * ngx, py - step / 2 * ngy * inner, pp - step / 2 * ngp
            nx, ny, npsi = nx + step * px / mx, ny + step * py / mx, npsi + step * pp / mp
            nu, ngx, ngy, ngp = _energy_and_gradient(nx, ny, npsi, l0, ea, kga, ei)
            px, py, pp = px - step / 2 * ngx, py - step / 2 * ngy * inner, pp - step / 2 * ngp
        h1 = nu + ((px ** 2 + py ** 2).sum(1) / mx + (pp ** 2).sum(1) / mp) / 2
        acc = rng.random(chains) < np.exp(np.minimum(0.0, -(h1 - h0) / KT))
        accepted += acc.mean()
        a = acc[:, None]
        x, y, psi = np.where(a, nx, x), np.where(a, ny, y), np.where(a, npsi, psi)
        gx, gy, gp = np.where(a, ngx, gx), np.where(a, ngy, gy), np.where(a, ngp, gp)
        u = np.where(acc, nu, u)
        if it >= burn:
            sums += np.stack([(x[:, -1] - x[:, 0]) ** 2, y[:, n // 2] ** 2,
                              np.mean((np.diff(psi, axis=1) / l0) ** 2, axis=1),
                              np.abs(x[:, -1] - x[:, 0])])
    return sums / (iterations - burn), accepted / iterations


def test_the_hmc_energy_is_the_models():
    """The test's energy is polyfem's Reissner energy (so the HMC samples the model)."""
    gen = np.random.default_rng(3)
    n, length = 4, 1.0
    mat = make_material("isotropic", E=3e3, nu=0.3)
    fil = Filament(length, n, mat, section=HollowCircle(), boundary="hinged")
    q = fil.reference_state() + 0.1 * gen.standard_normal(fil.n_dofs)
    u, *_ = _energy_and_gradient(q[0::3][None], q[1::3][None], q[2::3][None], length / n,
                                 fil.axial_stiffness, fil.shear_stiffness,
                                 fil.bending_stiffness)
    assert u[0] == pytest.approx(fil.energy(q), rel=1e-12)


@pytest.mark.slow
def test_hinged_oracle_is_the_boltzmann_distribution_on_the_hinged_dofs():
    """L = 2 lp, N = 4, soft axial and shear strains (rms 0.1): the HMC of the hinged DOFs
    against the weighted free chain. SE (spread of 2000 independent chains) 0.1 % on
    <R^2>, 0.2 % on <kappa^2>: the 1/R weight moves them by -4.7 % and +8.8 %. Var R too
    (the oracle takes R < 0.3 L from the exact end-to-end density, docs/THEORY.md 10.9)."""
    n, length, lp = 4, 1.0, 0.5
    l0 = length / n
    ei, ea = KT * lp, KT / (l0 * 0.1 ** 2)
    kga = ea
    means, acc = _hinged_hmc(n, length, ea, kga, ei, chains=2000, iterations=1200, burn=200,
                             seed=11)
    assert acc > 0.8
    exact = theory.hinged_chain_statistics(length, n, ea, kga, ei, KT, samples=4_000_000, rng=5)
    keys = ("mean_square", "mean_square_midpoint", "mean_square_curvature")
    for row, key in zip(means, keys):
        value, se = row.mean(), row.std(ddof=1) / np.sqrt(row.size)
        ref, ref_se = exact[key]
        assert abs(value - ref) < 4 * np.hypot(se, ref_se), (key, value, se, ref, ref_se)
    # Var R = <R^2> - <R>^2 over all chains, its SE by the delta method over the chains
    r2, r = means[0], means[3]
    var = r2.mean() - r.mean() ** 2
    var_se = (r2 - 2 * r.mean() * r).std(ddof=1) / np.sqrt(r.size)
    ref, ref_se = exact["variance"]
    print("Var R", var, var_se, ref, ref_se)
    assert abs(var - ref) < 4 * np.hypot(var_se, ref_se), (var, var_se, ref, ref_se)
    assert means[0].std(ddof=1) / np.sqrt(2000) / means[0].mean() < 0.0025
    assert means[2].std(ddof=1) / np.sqrt(2000) / means[2].mean() < 0.0025
    # the weight is not negligible here: the free chain is far outside the error bars
    free_r2 = theory.chain_mean_square_end_to_end(length, n, ea, kga, ei, KT)
    assert free_r2 / exact["mean_square"][0] - 1 > 20 * exact["mean_square"][1] / free_r2


def test_hinged_oracle_small_deflection_is_the_midpoint_compliance():
    """L/lp = 1e-4, N = 10: <y_mid^2> = kT (K^-1)_mid,mid of the linear Timoshenko stiffness
    (scikit-fem forms; x held at node 0 to remove the free translation), to 4 SE with SE
    0.2 %; nonlinear terms are O(L/lp)."""
    n, length = 10, 2.0
    lp = 1e4 * length
    mat = make_material("isotropic", E=lp * KT / HollowCircle().second_moment, nu=0.3)
    hold = BoundaryConditions.custom({0: ("x", "y"), -1: ("y",)})
    fil = Filament(length, n, mat, section=HollowCircle(), boundary=hold)
    k = fil.linear_stiffness().toarray()
    free = fil.free_mask
    compliance = np.linalg.inv(k[np.ix_(free, free)])
    mid = int(np.flatnonzero(np.flatnonzero(free) == 3 * (n // 2) + 1)[0])
    expected = KT * compliance[mid, mid]
    exact = theory.hinged_chain_statistics(length, n, fil.axial_stiffness, fil.shear_stiffness,
                                           fil.bending_stiffness, KT, samples=400_000, rng=2)
    value, se = exact["mean_square_midpoint"]
    assert se / value < 0.0025
    assert abs(value - expected) < 4 * se, (value, se, expected)
