"""Grafted filament (THEORY.md sections 3, 4 and the section 5 tables)."""
import math

import numpy as np
import pytest
from scipy.integrate import quad

from polyfem.errors import ParameterError
from polyfem.theory import (
    abaqus_effective_persistence_length,
    abaqus_slenderness_factor,
    corotational_chain_tip_moments,
    cowper_shear_coefficient,
    effective_persistence_length,
    linear_element_factor,
    mode_shape,
    paper_microtubule,
    parallel_width,
    reissner_chain_tip_moments,
    reissner_tip_moments,
    sample_tip_shortening,
    timoshenko_tip_variance,
    tip_deflection_pdf,
    tip_msd,
    tip_position_pdf,
    tip_shortening_laplace_transform,
    tip_shortening_mean,
    tip_shortening_pdf,
    tip_shortening_third_cumulant,
    tip_shortening_variance,
    tip_variance,
    tube_area,
    tube_second_moment,
    wavenumbers,
    wlc_tip_moments,
)

LENGTHS = [5.0, 10.0, 15.0, 20.0]

# ---------------------------------------------------------------- 3.1 linear tip variance


def test_grafted_tip_variance_sum_equals_one_twelfth():
    qL = wavenumbers("grafted", 3000, 1.0)
    tail = np.sum(1.0 / ((np.arange(3001, 300001) - 0.5) * np.pi) ** 4)
    assert np.sum(qL**-4.0) + tail == pytest.approx(1.0 / 12.0, rel=1e-10)


def test_grafted_tip_variance_is_the_mode_sum_and_mode_one_carries_97_percent():
    length, lp = 2.0, 7.0
    q = wavenumbers("grafted", 400, length)
    tips = np.array([mode_shape("grafted", n, length, length) for n in range(1, 401)])
    terms = tips**2 / (lp * q**4)
    assert terms.sum() == pytest.approx(tip_variance(length, lp), rel=1e-7)
    assert terms[0] / tip_variance(length, lp) == pytest.approx(0.9707, abs=5e-5)


def test_grafted_tip_msd_tends_to_twice_the_tip_variance_and_relaxes_with_tau_1():
    length, kappa, zeta, kT = 3.0, 2.0, 0.1, 0.5
    q = wavenumbers("grafted", 400, length)
    tau = zeta / (kappa * q**4)
    t = np.array([0.01, 0.3, 2.0]) * tau[0]
    tips2 = np.array([mode_shape("grafted", n, length, length) ** 2 for n in range(1, 401)])
    direct = 2 * kT * ((1 - np.exp(-np.outer(t, 1 / tau))) @ (tips2 / (kappa * q**4)))
    # tip_msd adds the relaxed modes beyond 400 exactly; the direct sum lacks them
    np.testing.assert_allclose(tip_msd(t, length, kappa, zeta, kT, n_modes=400), direct,
                               rtol=1e-7)
    assert tip_msd(1e6 * tau[0], length, kappa, zeta, kT) == pytest.approx(
        2 * tip_variance(length, kappa / kT), rel=1e-7)


def _linear_timoshenko_cantilever_stiffness(length, elements, ei, shear):
    """Stiffness of N 2-node linear Timoshenko elements, one-point shear, node 0 clamped.

    DOFs (v, psi) per node; bending EI (psi2 - psi1)^2/(2l); shear
    k l gamma^2/2 with gamma = (v2 - v1)/l - (psi1 + psi2)/2.  Returned on the
    free DOFs (v_1, psi_1, ..., v_N, psi_N).
    """
    le = length / elements
    ndof = 2 * (elements + 1)
    k = np.zeros((ndof, ndof))
    b_bend = np.array([0.0, -1.0, 0.0, 1.0]) / le
    b_shear = np.array([-1.0 / le, -0.5, 1.0 / le, -0.5])
    for e in range(elements):
        idx = slice(2 * e, 2 * e + 4)
        k[idx, idx] += ei * le * np.outer(b_bend, b_bend) + shear * le * np.outer(b_shear, b_shear)
    return k[2:, 2:]


def _linear_timoshenko_cantilever_compliance(length, elements, ei, shear):
    """Static tip compliance (unit tip force) of the cantilever above."""
    return np.linalg.inv(_linear_timoshenko_cantilever_stiffness(length, elements, ei, shear))[
        -2, -2]


def test_timoshenko_tip_msd_matches_a_fine_element_model_with_quasi_static_rotations():
    # chi = 6 microtubule at 10 um: k_sGA L^2/EI = 1.1, shear dominates the tip
    mt = paper_microtubule(10.0, 6)
    length, ei, shear, zeta, kT = 10.0, mt.bending_stiffness, mt.shear_stiffness, \
        mt.drag_coefficient, mt.kT
    elements = 200
    k = _linear_timoshenko_cantilever_stiffness(length, elements, ei, shear)
    v, psi = np.arange(0, k.shape[0], 2), np.arange(1, k.shape[0], 2)
    schur = k[np.ix_(v, v)] - k[np.ix_(v, psi)] @ np.linalg.solve(k[np.ix_(psi, psi)],
                                                                   k[np.ix_(psi, v)])
    drag = np.full(elements, zeta * length / elements)
    drag[-1] *= 0.5
    lam, phi = np.linalg.eigh(schur / np.sqrt(np.outer(drag, drag)))
    tip = phi[-1] / np.sqrt(drag[-1])                 # C-orthonormal tip components
    tau1 = zeta * length**4 / ei / 12.362
    # (below ~1e-2 tau_1 the 200-element model itself is not mesh-converged)
    t = tau1 * np.array([1e-2, 0.05, 0.5, 5.0, 1e3])
    fe = 2 * kT * ((1 - np.exp(-np.outer(t, lam))) @ (tip**2 / lam))
    exact = tip_msd(t, length, ei, zeta, kT, shear_stiffness=shear, n_modes=200)
    np.testing.assert_allclose(exact, fe, rtol=2e-3)
    assert exact[-1] == pytest.approx(2 * timoshenko_tip_variance(length, ei, shear, kT),
                                      rel=1e-9)
    # the Euler-Bernoulli curve is far off: the test resolves the shear
    assert tip_msd(t[2], length, ei, zeta, kT) < 0.6 * exact[2]


@pytest.mark.parametrize("elements", [1, 2, 5, 20])
def test_linear_one_point_timoshenko_compliance_has_the_one_minus_quarter_n2_factor(elements):
    length, ei, shear, kT = 4.0, 3.0, 5.0, 0.7
    compliance = _linear_timoshenko_cantilever_compliance(length, elements, ei, shear)
    assert kT * compliance == pytest.approx(
        timoshenko_tip_variance(length, ei, shear, kT, elements=elements), rel=1e-12)
    assert linear_element_factor(20) == pytest.approx(0.999375)


def test_timoshenko_tip_variance_adds_the_shear_compliance():
    assert timoshenko_tip_variance(2.0, 3.0, 4.0, 0.5) == pytest.approx(0.5 * (8 / 9 + 0.5))
    assert timoshenko_tip_variance(2.0, 3.0, None, 0.5) == pytest.approx(
        tip_variance(2.0, 6.0), rel=1e-14)


# ---------------------------------------------------------------- sections 4 and 5


def test_cowper_factor_for_the_microtubule_and_its_limits():
    assert cowper_shear_coefficient(0.3, 0.0075, 0.0125) == pytest.approx(0.58238, abs=5e-6)
    assert cowper_shear_coefficient(0.3, 0.0, 1.0) == pytest.approx(6 * 1.3 / 8.8)
    assert cowper_shear_coefficient(0.3, 0.0, 1.0) == pytest.approx(0.8864, abs=5e-5)
    thin = cowper_shear_coefficient(0.3, 1.0 - 1e-7, 1.0)
    assert thin == pytest.approx(2 * 1.3 / 4.9, rel=1e-6)
    assert thin == pytest.approx(0.5306, abs=5e-5)


def test_microtubule_section_and_stiffness_match_section5():
    mt = paper_microtubule(10.0)
    assert tube_second_moment(0.0075, 0.0125) == pytest.approx(1.66897e-8, rel=3e-6)
    assert tube_area(0.0075, 0.0125) == pytest.approx(3.14159e-4, rel=3e-6)
    assert mt.bending_stiffness == pytest.approx(21.6966, rel=3e-6)
    assert mt.axial_stiffness == pytest.approx(4.0841e5, rel=2e-5)
    assert mt.persistence_length == pytest.approx(5363.8, abs=0.05)
    # 6.3 mm would need E = 1.527e9 pN/um^2 or kBT = 3.444e-3 pN um
    assert 6300 * mt.kT / tube_second_moment(0.0075, 0.0125) == pytest.approx(1.527e9, rel=4e-4)
    assert mt.bending_stiffness / 6300 == pytest.approx(3.444e-3, rel=2e-4)


SHEAR_STIFFNESS = {"isotropic": 9.148e4, 1: 2.378e4, 2: 2.378e3, 3: 237.8, 6: 0.2378}
LP_EFF = {
    "isotropic": [5363.7, 5363.8, 5363.8, 5363.8],
    1: [5363.2, 5363.7, 5363.7, 5363.8],
    2: [5357.9, 5362.3, 5363.2, 5363.4],
    3: [5305.7, 5349.2, 5357.3, 5360.1],
    6: [449.0, 1435.5, 2420.2, 3184.9],
}
TIP_VARIANCE = {
    "isotropic": [0.00777, 0.06215, 0.20974, 0.49716],
    2: [0.00778, 0.06216, 0.20976, 0.49719],
    3: [0.00785, 0.06231, 0.20999, 0.49750],
    6: [0.0928, 0.2322, 0.4648, 0.8373],
}
# the Abaqus column, as printed: single values to the last digit, ranges over
# L = 5..20 um as (min, max) with half a unit of the last digit either side
ABAQUS = {
    "isotropic": [(5355.0, 5365.0)] * 4,             # "approximately 5360"
    1: [(5346.5, 5348.5)] * 4,
    2: [(5203.5, 5210.5)] * 4,
    3: [(4103.5, 4104.5), (4132.5, 4133.5), (4137.5, 4138.5), (4139.5, 4140.5)],
    6: [(17.35, 17.45), (17.95, 18.05), (18.05, 18.15), (18.05, 18.15)],
}


def _digits(value):
    text = repr(value)
    return len(text.split(".")[1]) if "." in text else 0


@pytest.mark.parametrize("anisotropy", list(SHEAR_STIFFNESS))
def test_section5_shear_stiffness_column(anisotropy):
    mt = paper_microtubule(10.0, anisotropy)
    assert mt.shear_stiffness == pytest.approx(SHEAR_STIFFNESS[anisotropy], rel=5e-4)


@pytest.mark.parametrize("anisotropy", list(LP_EFF))
def test_section5_effective_persistence_length_of_the_timoshenko_cantilever(anisotropy):
    for length, expected in zip(LENGTHS, LP_EFF[anisotropy]):
        mt = paper_microtubule(length, anisotropy)
        lp_eff = effective_persistence_length(length, mt.bending_stiffness, mt.shear_stiffness,
                                              mt.kT)
        assert round(lp_eff, 1) == pytest.approx(expected)
        # the Pampaloni form lp/(1 + 3EI/(k_sGA L^2)), independently
        assert lp_eff == pytest.approx(mt.persistence_length / (
            1 + 3 * mt.bending_stiffness / (mt.shear_stiffness * length**2)), rel=1e-12)


def test_section5_chi6_lp_eff_with_the_abaqus_pipe_factor():
    for length, expected in zip(LENGTHS, [411.7, 1338.6, 2295.7, 3061.9]):
        mt = paper_microtubule(length, 6, shear_correction_factor=0.53)
        lp_eff = effective_persistence_length(length, mt.bending_stiffness, mt.shear_stiffness,
                                              mt.kT)
        assert round(lp_eff, 1) == pytest.approx(expected)


@pytest.mark.parametrize("anisotropy", list(TIP_VARIANCE))
def test_section5_tip_variance_columns(anisotropy):
    for length, expected in zip(LENGTHS, TIP_VARIANCE[anisotropy]):
        mt = paper_microtubule(length, anisotropy)
        var = timoshenko_tip_variance(length, mt.bending_stiffness, mt.shear_stiffness, mt.kT)
        assert round(var, _digits(expected)) == pytest.approx(expected)


def test_slenderness_factor_values_of_section_3_1():
    area, inertia = tube_area(0.0075, 0.0125), tube_second_moment(0.0075, 0.0125)
    assert area / inertia == pytest.approx(18824, abs=0.5)
    for length, expected in zip(LENGTHS, [0.0392, 0.0101, 0.0045, 0.0025]):
        assert round(abaqus_slenderness_factor(length / 20, area, inertia), 4) == expected


@pytest.mark.parametrize("anisotropy", list(ABAQUS))
def test_section5_abaqus_emulated_lp_eff_column(anisotropy):
    area, inertia = tube_area(0.0075, 0.0125), tube_second_moment(0.0075, 0.0125)
    for length, (low, high) in zip(LENGTHS, ABAQUS[anisotropy]):
        mt = paper_microtubule(length, anisotropy, shear_correction_factor=0.53)
        lp_eff = abaqus_effective_persistence_length(
            length, 20, mt.bending_stiffness, mt.shear_stiffness, mt.kT, area, inertia)
        assert low <= lp_eff <= high


@pytest.mark.parametrize("anisotropy, extra", [(6, 295), (3, 0.295)])
def test_abaqus_factor_adds_e_over_g_scf_over_4_k_n2(anisotropy, extra):
    # 1 + 3EI/(f_p k_sGA L^2) = 1 + 3EI/(k_sGA L^2) + (E/G) SCF/(4 k_s N^2), exactly
    area, inertia = tube_area(0.0075, 0.0125), tube_second_moment(0.0075, 0.0125)
    k_s, n = 0.53, 20
    term = 10.0**anisotropy * 0.25 / (4 * k_s * n**2)
    assert term == pytest.approx(extra, rel=2e-3)
    mt = paper_microtubule(10.0, anisotropy, shear_correction_factor=k_s)
    lp_eff = abaqus_effective_persistence_length(10.0, n, mt.bending_stiffness,
                                                 mt.shear_stiffness, mt.kT, area, inertia)
    linear = 1 + 3 * mt.bending_stiffness / (mt.shear_stiffness * 100.0)
    assert lp_eff == pytest.approx(mt.persistence_length / (linear + term), rel=1e-12)


def test_chi6_rms_shear_angle_per_element():
    for length, expected in zip(LENGTHS, [0.26, 0.18, 0.15, 0.13]):
        mt = paper_microtubule(length, 6)
        angle = math.sqrt(mt.kT / (mt.shear_stiffness * length / 20))
        assert round(angle, 2) == expected


@pytest.mark.parametrize("column, length", list(enumerate(LENGTHS)))
def test_section5_grafted_rows(column, length):
    lp = paper_microtubule(length).persistence_length
    rows = {
        tip_variance: [0.00777, 0.06214, 0.20974, 0.49716],
        parallel_width: [0.00466, 0.01864, 0.04195, 0.07457],
        tip_shortening_mean: [0.00117, 0.00466, 0.01049, 0.01864],
        lambda L, p: math.sqrt(tip_shortening_variance(L, p)): [0.00135, 0.00538, 0.01211,
                                                                0.02153],
    }
    for function, values in rows.items():
        assert round(function(length, lp), 5) == pytest.approx(values[column])


def test_papers_reported_numbers_follow_from_lp_6300():
    assert tip_variance(10.0, 6300.0) == pytest.approx(0.0529, abs=5e-5)
    assert parallel_width(10.0, 6300.0) == pytest.approx(0.0159, abs=5e-5)
    lp = paper_microtubule(10.0).persistence_length
    assert 0.0550 / tip_variance(10.0, lp) - 1 == pytest.approx(-0.115, abs=0.001)


# ---------------------------------------------------------------- 3.2 tip shortening


def test_tip_shortening_cumulants_and_skewness():
    assert tip_shortening_mean(2.0, 1.0) == pytest.approx(1.0)
    assert math.sqrt(tip_shortening_variance(1.0, 1.0)) == pytest.approx(0.2887, abs=5e-5)
    skew = tip_shortening_third_cumulant(1.0, 1.0) / tip_shortening_variance(1.0, 1.0) ** 1.5
    assert skew == pytest.approx(2.77, abs=0.005)


@pytest.fixture(scope="module")
def clamped_brownian_shortening():
    """MC of delta = 1/2 int theta^2 for theta a Brownian path with theta(0) = 0 (L = lp = 1).

    Sampled directly as a random walk (not from the sine series of the
    implementation), trapezoid rule on 1000 steps.
    """
    rng = np.random.default_rng(31415)
    steps, batch = 1000, 5000
    ds = 1.0 / steps
    w = np.full(steps + 1, ds)
    w[[0, -1]] *= 0.5
    out = []
    for _ in range(4):
        theta = np.concatenate([np.zeros((batch, 1)), np.cumsum(
            rng.standard_normal((batch, steps)) * math.sqrt(ds), axis=1)], axis=1)
        out.append(0.5 * (theta**2) @ w)
    return np.concatenate(out)


def _assert_within_4_se(samples, expected, power=None):
    se = samples.std() / math.sqrt(samples.size)
    assert abs(samples.mean() - expected) < 4 * se
    if power is not None:
        assert se < power * abs(expected)


def test_clamped_shortening_mc_reproduces_mean_variance_and_third_cumulant(
        clamped_brownian_shortening):
    d = clamped_brownian_shortening
    _assert_within_4_se(d, tip_shortening_mean(1.0, 1.0), power=0.02)
    _assert_within_4_se((d - d.mean()) ** 2, tip_shortening_variance(1.0, 1.0), power=0.05)
    _assert_within_4_se((d - d.mean()) ** 3, tip_shortening_third_cumulant(1.0, 1.0), power=0.2)


@pytest.mark.parametrize("p", [2.0, 10.0, 50.0])
def test_clamped_shortening_laplace_transform_is_cosh_to_minus_half(
        clamped_brownian_shortening, p):
    assert tip_shortening_laplace_transform(p, 1.0, 1.0) == pytest.approx(
        math.cosh(math.sqrt(p)) ** -0.5, rel=1e-12)
    _assert_within_4_se(np.exp(-p * clamped_brownian_shortening), math.cosh(math.sqrt(p)) ** -0.5)


def test_sampler_moments_match_the_exact_cumulants():
    length, lp = 2.0, 5.0
    d = sample_tip_shortening(length, lp, 100000, rng=7, terms=64)
    _assert_within_4_se(d, tip_shortening_mean(length, lp), power=0.01)
    _assert_within_4_se((d - d.mean()) ** 2, tip_shortening_variance(length, lp), power=0.02)
    _assert_within_4_se((d - d.mean()) ** 3, tip_shortening_third_cumulant(length, lp), power=0.1)


def test_shortening_pdf_integrates_to_one_and_reproduces_the_moments():
    length, lp = 3.0, 2.0
    scale = length**2 / lp
    pdf = lambda d: float(tip_shortening_pdf(d, length, lp))   # noqa: E731
    moments = [quad(lambda d: d**k * pdf(d), 0, 12 * scale, points=[0.25 * scale],
                    limit=400, epsabs=1e-13)[0] for k in range(4)]
    assert moments[0] == pytest.approx(1.0, abs=1e-8)
    mean = moments[1]
    var = moments[2] - mean**2
    k3 = moments[3] - 3 * mean * moments[2] + 2 * mean**3
    assert mean == pytest.approx(tip_shortening_mean(length, lp), rel=1e-7)
    assert var == pytest.approx(tip_shortening_variance(length, lp), rel=1e-6)
    assert k3 == pytest.approx(tip_shortening_third_cumulant(length, lp), rel=1e-5)


@pytest.mark.parametrize("p", [0.5, 4.0, 30.0])
def test_shortening_pdf_has_the_exact_laplace_transform(p):
    value, _ = quad(lambda u: float(tip_shortening_pdf(u, 1.0, 1.0)) * math.exp(-p * u), 0, 15,
                    points=[0.25], limit=400, epsabs=1e-13)
    assert value == pytest.approx(math.cosh(math.sqrt(p)) ** -0.5, rel=1e-7)


def test_tip_position_pdf_matches_a_histogram_of_the_sampler():
    length, lp = 1.0, 10.0
    x = length - sample_tip_shortening(length, lp, 200000, rng=11, terms=64)
    edges = np.linspace(length - 0.15, length, 16)
    counts, _ = np.histogram(x, bins=edges)
    prob = np.array([quad(lambda xx: float(tip_position_pdf(xx, length, lp)), a, b,
                          epsabs=1e-12)[0] for a, b in zip(edges[:-1], edges[1:])])
    expected = prob * x.size
    assert np.all(np.abs(counts - expected) < 4 * np.sqrt(expected) + 1)
    assert float(tip_position_pdf(length + 0.01, length, lp)) == 0.0


def test_tip_deflection_pdf_is_gaussian_with_the_tip_variance():
    var = tip_variance(2.0, 3.0)
    total, _ = quad(lambda y: float(tip_deflection_pdf(y, 2.0, 3.0)), -np.inf, np.inf)
    second, _ = quad(lambda y: y * y * float(tip_deflection_pdf(y, 2.0, 3.0)), -np.inf, np.inf)
    assert total == pytest.approx(1.0) and second == pytest.approx(var)


# ---------------------------------------------------------------- 3.3 exact nonlinear


_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(80)


def _wlc_integrals(length, lp):
    """Independent quadrature of <x>, <y^2>, <x^2> for a clamped Brownian tangent angle.

    <cos a cos b>, <sin a sin b> = (e^{-Var(a-b)/2} +- e^{-Var(a+b)/2})/2 with
    Var(theta_s -+ theta_t) = (s + t -+ 2 min(s, t))/lp; the symmetric double
    integral is twice the integral over t < s, where the integrand is smooth,
    done by 80 x 80 Gauss-Legendre.
    """
    s = 0.5 * length * (_GL_NODES + 1)
    ws = 0.5 * length * _GL_WEIGHTS
    t = s[:, None] * 0.5 * (_GL_NODES[None, :] + 1)          # t in [0, s]
    wt = ws[:, None] * 0.5 * s[:, None] * _GL_WEIGHTS[None, :]
    minus = np.exp(-(s[:, None] - t) / (2 * lp))
    plus = np.exp(-(s[:, None] + 3 * t) / (2 * lp))
    mean_x = np.sum(ws * np.exp(-s / (2 * lp)))
    y2 = 2 * np.sum(wt * 0.5 * (minus - plus))
    x2 = 2 * np.sum(wt * 0.5 * (minus + plus))
    return mean_x, x2, y2


@pytest.mark.parametrize("ratio", [0.05, 1.0, 5.0])
def test_grafted_wlc_moments_match_quadrature_of_the_gaussian_angle(ratio):
    lp = 2.0
    exact = wlc_tip_moments(ratio * lp, lp)
    np.testing.assert_allclose(exact, _wlc_integrals(ratio * lp, lp), rtol=1e-10)


def test_grafted_wlc_moments_reduce_to_the_weakly_bending_results():
    length, lp = 1.0, 1e4
    m = wlc_tip_moments(length, lp)
    assert m.mean_square_y == pytest.approx(tip_variance(length, lp), rel=2e-4)
    assert length - m.mean_x == pytest.approx(tip_shortening_mean(length, lp), rel=2e-4)
    assert m.variance_x == pytest.approx(tip_shortening_variance(length, lp), rel=2e-3)


def test_grafted_wlc_moments_match_brownian_path_monte_carlo():
    rng = np.random.default_rng(2718)
    length, lp, steps, paths = 1.0, 1.0, 200, 20000
    ds = length / steps
    theta = np.cumsum(rng.standard_normal((paths, steps)) * math.sqrt(ds / lp), axis=1)
    # exact chain of straight segments at the midpoint angles of a finer walk
    mid = np.concatenate([np.zeros((paths, 1)), theta[:, :-1]], axis=1) + \
        0.5 * (theta - np.concatenate([np.zeros((paths, 1)), theta[:, :-1]], axis=1))
    x = ds * np.cos(mid).sum(axis=1)
    y = ds * np.sin(mid).sum(axis=1)
    exact = wlc_tip_moments(length, lp)
    _assert_within_4_se(x, exact.mean_x)
    _assert_within_4_se(y * y, exact.mean_square_y, power=0.02)
    _assert_within_4_se(x * x, exact.mean_square_x)


@pytest.mark.parametrize("ratio", [0.2, 2.0])
def test_reissner_continuum_moments_match_quadrature_with_white_shear_and_stretch(ratio):
    lp, kT = 1.5, 0.5
    length, ei, shear, axial = ratio * lp, lp * kT, 3.0, 7.0
    mean_x, x2, y2 = _wlc_integrals(length, lp)
    cos2 = quad(lambda s: 0.5 * (1 + math.exp(-2 * s / lp)), 0, length, epsabs=1e-13)[0]
    sin2 = length - cos2
    m = reissner_tip_moments(length, ei, kT, shear, axial)
    assert m.mean_x == pytest.approx(mean_x, rel=1e-9)
    assert m.mean_square_y == pytest.approx(y2 + kT / shear * cos2 + kT / axial * sin2, rel=1e-10)
    assert m.mean_square_x == pytest.approx(x2 + kT / axial * cos2 + kT / shear * sin2, rel=1e-10)


def test_reissner_chain_converges_to_the_reissner_continuum():
    length, ei, kT, shear, axial = 2.0, 1.0, 1.0, 5.0, 9.0
    continuum = reissner_tip_moments(length, ei, kT, shear, axial)
    fine = reissner_chain_tip_moments(length, 1600, ei, kT, shear, axial)
    coarse = reissner_chain_tip_moments(length, 800, ei, kT, shear, axial)
    for a, b, c in zip(fine, coarse, continuum):
        assert abs(a - c) < 1e-3 * abs(c)
        assert abs(a - c) < 0.6 * abs(b - c)    # first-order convergence in 1/N


def _paper_chain(length, k_s=0.5):
    mt = paper_microtubule(length, 6, shear_correction_factor=k_s)
    return mt.bending_stiffness, mt.kT, mt.shear_stiffness, mt.axial_stiffness


@pytest.mark.parametrize("elements", [20, 40])
def test_reissner_chain_tip_variance_chi6_is_mesh_converged_at_0_10676(elements):
    ei, kT, shear, axial = _paper_chain(5.0)
    m = reissner_chain_tip_moments(5.0, elements, ei, kT, shear, axial)
    assert round(m.mean_square_y, 5) == pytest.approx(0.10676)
    assert round(timoshenko_tip_variance(5.0, ei, shear, kT), 5) == pytest.approx(0.10681)


def test_reissner_chain_tip_variance_chi6_ten_elements():
    # THEORY.md prints 0.10676 "for N = 10, 20 and 40 alike"; the exact
    # formula gives 0.106744 at N = 10 (the 1 - 1/(4N^2) bending factor alone
    # lowers the linear value by 1.9e-5 there), so N = 10 agrees to 2e-5 only.
    ei, kT, shear, axial = _paper_chain(5.0)
    m = reissner_chain_tip_moments(5.0, 10, ei, kT, shear, axial)
    assert m.mean_square_y == pytest.approx(0.10676, abs=2e-5)


def test_reissner_chain_tip_variance_chi6_at_ten_micrometres():
    ei, kT, shear, axial = _paper_chain(10.0)
    m = reissner_chain_tip_moments(10.0, 20, ei, kT, shear, axial)
    assert round(m.mean_square_y, 5) == pytest.approx(0.25994)
    assert round(timoshenko_tip_variance(10.0, ei, shear, kT), 5) == pytest.approx(0.26019,
                                                                                  abs=5e-5)


@pytest.mark.parametrize("length, expected", [(5.0, 0.0987), (10.0, 0.2499)])
def test_corotational_chain_tip_variance_chi6(length, expected):
    ei, kT, shear, _ = _paper_chain(length)
    m = corotational_chain_tip_moments(length, 20, ei, shear, kT)
    assert round(m.mean_square_y, 4) == pytest.approx(expected)
    # and it drifts further from the linear value as N grows
    finer = corotational_chain_tip_moments(length, 40, ei, shear, kT)
    assert finer.mean_square_y < m.mean_square_y


def test_corotational_shear_shortening_warning_numbers():
    ei, kT, shear, axial = _paper_chain(10.0, k_s=0.58238)
    coro = corotational_chain_tip_moments(10.0, 20, ei, shear, kT)
    reis = reissner_chain_tip_moments(10.0, 20, ei, kT, shear, axial)
    assert round(coro.mean_square_y, 4) == pytest.approx(0.2242)
    assert round(reis.mean_square_y, 4) == pytest.approx(0.2319)
    assert 20 * kT / (2 * shear) == pytest.approx(0.170, abs=5e-4)
    bending = tip_shortening_mean(10.0, ei / kT)
    assert round(bending, 4) == pytest.approx(0.0047)
    # the exact shear shortening is the leading-order N kT/(2 k_sGA) to within 2 %
    shear_shortening = (10.0 - coro.mean_x) - (10.0 - reis.mean_x)
    assert shear_shortening == pytest.approx(20 * kT / (2 * shear), rel=0.02)
    chi3 = paper_microtubule(10.0, 3)
    assert 20 * kT / (2 * chi3.shear_stiffness) / bending == pytest.approx(0.036, abs=0.001)


def _sample_chain(rng, n_samples, length, elements, ei, kT, shear, axial, corotational):
    l0 = length / elements
    dpsi = rng.standard_normal((n_samples, elements)) * math.sqrt(kT * l0 / ei)
    psi = np.concatenate([np.zeros((n_samples, 1)), np.cumsum(dpsi, axis=1)], axis=1)
    mean_psi = 0.5 * (psi[:, :-1] + psi[:, 1:])
    gamma = rng.standard_normal((n_samples, elements)) * math.sqrt(kT / (shear * l0))
    if corotational:
        beta = mean_psi + gamma
        return l0 * np.cos(beta).sum(axis=1), l0 * np.sin(beta).sum(axis=1)
    eps = rng.standard_normal((n_samples, elements)) * math.sqrt(kT / (axial * l0))
    x = l0 * ((1 + eps) * np.cos(mean_psi) - gamma * np.sin(mean_psi)).sum(axis=1)
    y = l0 * ((1 + eps) * np.sin(mean_psi) + gamma * np.cos(mean_psi)).sum(axis=1)
    return x, y


def _assert_variance_within_4_se(samples, expected):
    centred = samples - samples.mean()
    _assert_within_4_se(centred**2, expected, power=0.02)


@pytest.mark.parametrize("corotational", [False, True])
def test_discrete_chain_moments_match_monte_carlo_in_the_strongly_nonlinear_regime(corotational):
    # L = lp with soft shear and stretch: every term of the formulas matters
    rng = np.random.default_rng(1234 + corotational)
    length, elements, ei, kT, shear, axial = 1.0, 8, 1.0, 1.0, 4.0, 6.0
    x, y = _sample_chain(rng, 400000, length, elements, ei, kT, shear, axial, corotational)
    if corotational:
        exact = corotational_chain_tip_moments(length, elements, ei, shear, kT)
    else:
        exact = reissner_chain_tip_moments(length, elements, ei, kT, shear, axial)
    _assert_within_4_se(x, exact.mean_x)
    _assert_within_4_se(y * y, exact.mean_square_y, power=0.01)
    _assert_within_4_se(x * x, exact.mean_square_x)
    _assert_variance_within_4_se(x, exact.variance_x)


def test_discrete_chain_monte_carlo_tells_reissner_from_corotational_at_chi6():
    rng = np.random.default_rng(99)
    ei, kT, shear, axial = _paper_chain(5.0)
    x, y = _sample_chain(rng, 200000, 5.0, 20, ei, kT, shear, axial, corotational=False)
    _assert_within_4_se(y * y, 0.10676, power=0.01)   # 0.0987 (corotational) is 25 SE away
    _assert_within_4_se(x, reissner_chain_tip_moments(5.0, 20, ei, kT, shear, axial).mean_x)


def test_chain_inputs_are_validated():
    with pytest.raises(ParameterError, match="elements"):
        reissner_chain_tip_moments(1.0, 0, 1.0, 1.0)
    with pytest.raises(ParameterError, match="shear_stiffness"):
        corotational_chain_tip_moments(1.0, 4, 1.0, -1.0, 1.0)
