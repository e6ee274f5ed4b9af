"""Equilibrium statistics of the Brownian dynamics at the seed paper's kBT against
exact theory (issue 3, items 1, 4, 6, 7; THEORY.md sections 3.1, 3.3, 6).

Every comparison: fixed seed, tolerance 4 standard errors from autocorrelation-aware
(blocking) error bars, plus a power check that a factor-2 error in the noise
(4x in <y^2>... 2x) would fail."""
import numpy as np
import pytest
from conftest import KT
from simulation import grafted_relaxation_time, microtubule, normal_modes, quiet, run

from polyfem import theory
from polyfem.dynamics.drag import slender_body_drag
from polyfem.statistics import mean, mean_square, variance

quiet()


@pytest.fixture(scope="module")
def grafted_isotropic():
    """L = 10 um, N = 20, dt = tau_1/200, 4 x 500 tau_1 (~5 s)."""
    fil = microtubule(10.0, 20)
    zeta = slender_body_drag(1e-3, 10.0, fil.section.diameter)
    tau = grafted_relaxation_time(fil, zeta)
    dt = tau / 200
    model, rec = run(fil, dt, 100_000, realizations=4, seed=11, record_every=20,
                     equilibrate=400)
    return fil, model, rec


@pytest.fixture(scope="module")
def grafted_chi6():
    """chi = 6, L = 5 um, N = 20, dt = tau_1/200, 4 x 500 tau_1 (default drag:
    rotations thermalized)."""
    fil = microtubule(5.0, 20, chi=6)
    zeta = slender_body_drag(1e-3, 5.0, fil.section.diameter)
    tau = grafted_relaxation_time(fil, zeta)
    dt = tau / 200
    model, rec = run(fil, dt, 100_000, realizations=4, seed=12, record_every=20,
                     equilibrate=400)
    return fil, model, rec


def _tip_y(fil, rec):
    return list(rec[:, :, 3 * fil.elements + 1])


@pytest.mark.parametrize("case", ["grafted_isotropic", "grafted_chi6"])
def test_grafted_tip_variance_matches_timoshenko_equipartition(case, request):
    """<y_tip^2> = kBT (L^3 (1 - 1/(4N^2))/(3 EI) + L/(k_s G A)) (T§3.1); the exact
    discrete geometrically exact chain (T§3.3) differs from it by < 0.1 % here."""
    fil, model, rec = request.getfixturevalue(case)
    est = mean_square(_tip_y(fil, rec))
    linear = theory.timoshenko_tip_variance(fil.length, fil.bending_stiffness,
                                            fil.shear_stiffness, KT, elements=fil.elements)
    chain = theory.reissner_chain_tip_moments(fil.length, fil.elements, fil.bending_stiffness, KT,
                                              shear_stiffness=fil.shear_stiffness,
                                              axial_stiffness=fil.axial_stiffness)
    assert abs(chain.mean_square_y / linear - 1) < 2e-3  # geometric nonlinearity ~ L/lp
    assert est.agrees_with(chain.mean_square_y, n_se=4), (est, chain.mean_square_y)
    # power: the error bar resolves a 2x error in the noise variance (y^2 doubles)
    assert 4 * est.standard_error < 0.25 * chain.mean_square_y


def test_first_five_normal_modes_carry_kT_over_two(grafted_isotropic):
    """Equipartition: <E_i> = lambda_i <a_i^2>/2 = kBT/2 for the five lowest modes
    (mode 5 has lambda h = 16 here: exact thanks to the bending-channel
    equilibrium correction; uncorrected backward Euler would give 1/9 of it)."""
    fil, model, rec = grafted_isotropic
    lam, phi, c = normal_modes(model)
    ref = fil.reference_state()[model.free]
    a = np.einsum("rtn,nm->rtm", rec[:, :, model.free] - ref, c @ phi[:, :5])
    for i in range(5):
        est = mean_square(list(a[:, :, i]))
        energy = 0.5 * lam[i] * est.value
        se = 0.5 * lam[i] * est.standard_error
        assert abs(energy - KT / 2) < 4 * se, (i, energy / (KT / 2), se / (KT / 2))
        assert 4 * se < 0.25 * KT / 2


def test_shear_soft_tip_distribution_matches_the_exact_discrete_chain(grafted_chi6):
    """chi = 6: mean and variance of x_tip and <y_tip^2> against the exact
    Reissner chain of the same N (T§3.3); the chord-frame value of <x_tip>
    (shorter by ~N kBT/(2 k_s G A) = 0.17 um) is excluded by > 100 SE."""
    fil, model, rec = grafted_chi6
    x = list(rec[:, :, 3 * fil.elements])
    chain = theory.reissner_chain_tip_moments(fil.length, fil.elements, fil.bending_stiffness, KT,
                                              shear_stiffness=fil.shear_stiffness,
                                              axial_stiffness=fil.axial_stiffness)
    chord = theory.corotational_chain_tip_moments(fil.length, fil.elements, fil.bending_stiffness,
                                                  fil.shear_stiffness, KT)
    mx = mean(x)
    assert mx.agrees_with(chain.mean_x, n_se=4), (mx, chain.mean_x)
    assert abs(chord.mean_x - chain.mean_x) > 100 * mx.standard_error
    vx = variance(x)
    assert vx.agrees_with(chain.variance_x, n_se=4), (vx, chain.variance_x)


def test_default_drag_thermalizes_rotations_only_when_the_shear_is_soft():
    """Policy of THEORY.md section 6 "Fast rotations": at chi = 6 the thermal shear
    angle per element is 0.26 rad (cold rotations bias <y^2> by +12 to +18 %:
    docs/reproduction.md section 4), so the default drag thermalizes the rotations; an
    isotropic microtubule (3e-4 rad) is linear, cold rotations are exact there, and
    the physical Rayleigh drag is kept (thermalizing it would slow mode 1 ~400x)."""
    from polyfem.dynamics.drag import default_drag, thermal_shear_angle

    soft = microtubule(5.0, 20, chi=6)
    stiff = microtubule(5.0, 20)
    assert thermal_shear_angle(soft, KT) == pytest.approx(0.2608, rel=1e-3)  # T§5: 0.26
    assert default_drag(soft, KT, 1e-4).rotational == "thermalized"
    assert default_drag(soft, KT, 1e-4).rotational_time == pytest.approx(1e-3)
    assert default_drag(stiff, KT, 1e-4).rotational == "rayleigh"


def test_split_steps_keep_their_brownian_path():
    """A step whose Newton solve fails is split in halves whose Wiener increments
    come from the Brownian bridge of the original increment: forcing most steps to
    split (two Newton iterations allowed) leaves the trajectory of the
    same seed almost unchanged (the same noise path integrated with finer steps;
    redrawing the noise would decorrelate it completely) and the equilibrium
    exact (chi = 6, L = 5 um)."""
    from polyfem.dynamics.integrator import ThetaMethod

    fil = microtubule(5.0, 20, chi=6)
    zeta = slender_body_drag(1e-3, 5.0, fil.section.diameter)
    dt = grafted_relaxation_time(fil, zeta) / 200
    tip = [3 * fil.elements + 1]
    model_a, rec_a = run(fil, dt, 40_000, realizations=2, seed=3, record_every=20, record_dofs=tip)
    # two Newton iterations to the default tolerance: ~1.9 splits per step with the default
    # correction (its axial predictor converges faster than a start from q0)
    strict = ThetaMethod(max_newton=2, max_safeguarded=2)
    model_b, rec_b = run(fil, dt, 40_000, realizations=2, seed=3, record_every=20, record_dofs=tip,
                         integrator=strict)
    stats = model_b.realizations[0].statistics
    assert stats.splits > 0.5 * stats.steps
    corr = np.corrcoef(rec_a[:, :, 0].ravel(), rec_b[:, :, 0].ravel())[0, 1]
    assert corr > 0.95, corr
    chain = theory.reissner_chain_tip_moments(fil.length, fil.elements, fil.bending_stiffness, KT,
                                              shear_stiffness=fil.shear_stiffness,
                                              axial_stiffness=fil.axial_stiffness)
    assert mean_square(list(rec_b[:, :, 0])).agrees_with(chain.mean_square_y, n_se=4)


def _exact_chain_tip_x(fil, samples, rng):
    """Monte Carlo of the exact discrete Reissner chain (T§3.3): independent
    Gaussian strains, clamped psi_0 = 0; x_tip = sum l0 [(1 + eps) cos psibar - gamma sin psibar]."""
    n = fil.elements
    l0 = fil.length / n
    ea, ga, ei = fil.axial_stiffness, fil.shear_stiffness, fil.bending_stiffness
    eps = rng.normal(0, np.sqrt(KT / (ea * l0)), (samples, n))
    gam = rng.normal(0, np.sqrt(KT / (ga * l0)), (samples, n))
    kap = rng.normal(0, np.sqrt(KT / (ei * l0)), (samples, n))
    psi = np.concatenate([np.zeros((samples, 1)), np.cumsum(l0 * kap, axis=1)], axis=1)
    pbar = 0.5 * (psi[:, 1:] + psi[:, :-1])
    return (l0 * ((1 + eps) * np.cos(pbar) - gam * np.sin(pbar))).sum(axis=1)


@pytest.mark.parametrize("elements", [10, 20, 40])
def test_chi6_tip_x_distribution_converges_with_the_mesh(elements):
    """chi = 6, L = 5 um (T§3.3): with the geometrically exact strains <x_tip>,
    Var x_tip and P(x) match the exact discrete chain of the same N at N = 10,
    20 and 40 -- which is itself nearly mesh-independent (its mean shortening
    changes by < 3 % between N = 10 and 40) -- while
    chord-frame strains would shorten <x> by ~N kBT/(2 k_s G A) (0.085, 0.17,
    0.34 um), > 100 SE away. P(x): Kolmogorov-Smirnov on decorrelated samples
    against 2e5 Monte Carlo draws of the exact chain."""
    from polyfem.statistics import ks_test

    fil = microtubule(5.0, elements, chi=6)
    zeta = slender_body_drag(1e-3, 5.0, fil.section.diameter)
    tau = grafted_relaxation_time(fil, zeta)
    dt = tau / (200 if elements <= 20 else 1000)
    steps = int(round(400 * tau / dt)) // 20 * 20
    model, rec = run(fil, dt, steps // 4, realizations=4, seed=40 + elements, record_every=20,
                     record_dofs=[3 * elements], equilibrate=200)
    x = rec[:, :, 0]
    chain = theory.reissner_chain_tip_moments(5.0, elements, fil.bending_stiffness, KT,
                                              shear_stiffness=fil.shear_stiffness,
                                              axial_stiffness=fil.axial_stiffness)
    chain20 = theory.reissner_chain_tip_moments(5.0, 20, fil.bending_stiffness, KT,
                                                shear_stiffness=fil.shear_stiffness,
                                                axial_stiffness=fil.axial_stiffness)
    # the exact chain's mean shortening (1.1e-3 um) depends on N only at first order in l0/lp
    assert abs(chain.mean_x - chain20.mean_x) < 0.03 * (5.0 - chain20.mean_x)
    mx, vx = mean(list(x)), variance(list(x))
    assert mx.agrees_with(chain.mean_x, n_se=4), (mx, chain.mean_x)
    assert vx.agrees_with(chain.variance_x, n_se=4), (vx, chain.variance_x)
    chord_shortening = elements * KT / (2 * fil.shear_stiffness)
    assert chord_shortening > 100 * mx.standard_error
    exact = np.sort(_exact_chain_tip_x(fil, 200_000, np.random.default_rng(1)))

    def cdf(v):
        return np.searchsorted(exact, v) / exact.size

    p = [ks_test(xi, cdf).pvalue for xi in x]
    from scipy.stats import combine_pvalues
    assert combine_pvalues(p).pvalue > 1e-3
