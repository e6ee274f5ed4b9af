"""End-to-end distance fluctuations and MSD (THEORY.md section 2)."""
import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.linalg import eigh_tridiagonal

from polyfem.errors import ParameterError
from polyfem.theory import (
    SHORT_TIME_COEFFICIENT_FREE,
    SHORT_TIME_COEFFICIENT_HINGED,
    axial_stretch_msd,
    coupling_matrix,
    end_to_end_msd,
    end_to_end_msd_plateau,
    end_to_end_variance,
    long_time_amplitude,
    longest_relaxation_time,
    mean_shortening,
    mode_shape,
    paper_microtubule,
    rescaled_msd,
    short_time_msd,
    shortening_laplace_transform,
    shortening_third_cumulant,
)

# ---------------------------------------------------------------- B matrix


def test_free_coupling_matrix_matches_tabulated_values():
    b = coupling_matrix(6, 1.0)
    expected = {(0, 0): 49.4808, (0, 2): 35.3775, (2, 2): 186.8667,
                (1, 1): 92.9246, (1, 3): 41.5888, (3, 3): 268.6831}
    for (i, j), value in expected.items():
        assert b[i, j] == pytest.approx(value, abs=5e-5)
        assert b[j, i] == b[i, j]


def test_free_coupling_matrix_couples_equal_parity_only_and_scales_as_one_over_length_squared():
    b = coupling_matrix(8, 1.0)
    parity = np.arange(8) % 2
    assert np.all(b[parity[:, None] != parity[None, :]] == 0.0)
    np.testing.assert_allclose(coupling_matrix(8, 2.0), b / 4.0, rtol=1e-13)


@pytest.mark.parametrize("n, slope_integral", [(1, 49.4808), (2, 108.9246)])
def test_free_coupling_diagonal_is_slope_integral_minus_end_difference(n, slope_integral):
    # independent adaptive quadrature of int phi_n'^2 and the end values
    integral, _ = quad(lambda s: mode_shape("free", n, s, 1.0, derivative=1) ** 2, 0, 1,
                       epsabs=1e-12, epsrel=1e-12)
    assert integral == pytest.approx(slope_integral, abs=5e-5)
    ends = mode_shape("free", n, np.array([0.0, 1.0]), 1.0)
    delta = ends[1] - ends[0]
    assert delta == pytest.approx(0.0 if n % 2 else -4.0, abs=1e-12)
    assert coupling_matrix(2, 1.0)[n - 1, n - 1] == pytest.approx(integral - delta**2, rel=1e-11)


# ---------------------------------------------------------------- F(t) table

_F_TIMES = np.array([1e-4, 1e-3, 1e-2, 0.1, 0.3, 1, 3, 10])
_F_TABLE = {
    # THEORY.md prints 0.0502 at t = 1e-2 tau_1: the sum is 0.0501456 (checked by
    # a 200000-term direct sum), so 0.0502 is a double rounding of 0.05015.
    ("hinged", "exact"): ["0.00179", "0.00964", "0.05015", "0.2412", "0.4929", "0.8750",
                          "0.9977", "1.0000"],
    ("hinged", "paper"): ["0.00054", "0.00295", "0.0158", "0.0807", "0.1707", "0.3775",
                          "0.7176", "0.9822"],
    ("free", "exact"): ["0.00215", "0.0114", "0.0581", "0.2667", "0.5168", "0.8810",
                        "0.9978", "1.0000"],
    ("free", "paper"): ["0.00708", "0.0366", "0.1746", "0.6853", "0.9597", "1.0000",
                        "1.0000", "1.0000"],
}


@pytest.mark.parametrize("boundary, convention", list(_F_TABLE))
def test_rescaled_msd_reproduces_the_tabulated_f_of_t(boundary, convention):
    length, kappa, zeta, kT = 3.0, 2.0, 0.5, 0.25
    tau = longest_relaxation_time(boundary, length, kappa, zeta, convention=convention)
    f = rescaled_msd(_F_TIMES * tau, boundary, length, kappa, zeta, kT)
    for value, printed in zip(f, _F_TABLE[boundary, convention]):
        decimals = len(printed.split(".")[1])
        assert round(float(value), decimals) == pytest.approx(float(printed), abs=1e-12), printed


@pytest.mark.parametrize("boundary", ["hinged", "free"])
def test_msd_plateau_is_l4_over_90_lp2_for_both_boundaries(boundary):
    length, kappa, kT = 2.0, 3.0, 0.5
    lp = kappa / kT
    msd = end_to_end_msd(1e6, boundary, length, kappa, 1.0, kT)
    assert msd == pytest.approx(length**4 / (90 * lp**2), rel=1e-9)
    assert end_to_end_msd_plateau(length, kappa, kT) == pytest.approx(
        2 * end_to_end_variance(length, lp), rel=1e-14)


@pytest.mark.parametrize("boundary, amplitude", [("hinged", 90 / math.pi**4), ("free", 0.87942)])
def test_slowest_term_has_the_tabulated_long_time_amplitude(boundary, amplitude):
    assert long_time_amplitude(boundary) == pytest.approx(amplitude, abs=5e-6)
    # and it is what the full sum shows at long times: 1 - F ~ A exp(-2t/tau_1)
    tau1 = longest_relaxation_time(boundary, 1.0, 1.0, 1.0)
    t = 2.0 * tau1
    one_minus_f = 1.0 - rescaled_msd(t, boundary, 1.0, 1.0, 1.0, 1.0)
    assert one_minus_f * math.exp(2 * t / tau1) == pytest.approx(amplitude, rel=2e-4)


def test_hinged_long_time_amplitude_is_90_over_pi4():
    assert round(90 / math.pi**4, 5) == 0.92394


def test_msd_is_zero_at_zero_lag_and_increases_monotonically():
    t = np.concatenate([[0.0], np.geomspace(1e-9, 10, 60)])
    for boundary in ("hinged", "free"):
        msd = end_to_end_msd(t, boundary, 1.0, 1.0, 1.0, 1.0, axial_stiffness=1e4)
        assert msd[0] == 0.0
        assert np.all(np.diff(msd) >= 0) and np.all(np.diff(msd[:30]) > 0)


# ---------------------------------------------------------------- short times


def test_hinged_short_time_coefficient_is_exact_euler_maclaurin_limit():
    assert SHORT_TIME_COEFFICIENT_HINGED == pytest.approx(0.646967, abs=5e-7)
    # MSD lp^2/L^4 = c_h x^(3/4) - x up to exponentially small terms
    x = np.geomspace(1e-8, 1e-5, 4)
    msd = end_to_end_msd(x, "hinged", 1.0, 1.0, 1.0, 1.0, n_modes=2000)
    np.testing.assert_allclose(msd, SHORT_TIME_COEFFICIENT_HINGED * x**0.75 - x, rtol=2e-7)


def test_free_short_time_coefficient_matches_the_numerical_value():
    # fit c x^(3/4) + b x + d x^(5/4) to the exact double sum at short times
    x = np.geomspace(1e-7, 1e-6, 8)
    msd = end_to_end_msd(x, "free", 1.0, 1.0, 1.0, 1.0, n_modes=400)
    design = np.column_stack([x**0.75, x, x**1.25])
    c, b, _ = np.linalg.lstsq(design, msd, rcond=None)[0]
    assert c == pytest.approx(SHORT_TIME_COEFFICIENT_FREE, abs=0.002)
    assert b == pytest.approx(-8.3, abs=0.2)
    assert c / SHORT_TIME_COEFFICIENT_HINGED == pytest.approx(4.17, abs=0.01)


@pytest.mark.parametrize("boundary, window", [("hinged", 1.1e-6), ("free", 7e-8)])
def test_pure_three_quarter_law_holds_to_five_percent_only_in_the_stated_window(boundary, window):
    msd = end_to_end_msd(window, boundary, 1.0, 1.0, 1.0, 1.0, n_modes=400)
    law = short_time_msd(window, boundary, 1.0, 1.0, 1.0, 1.0)
    assert 1.0 - msd / law == pytest.approx(0.05, abs=0.004)


@pytest.mark.parametrize("boundary, prefactor", [("hinged", 2.31e-4), ("free", 9.62e-4)])
def test_short_time_prefactors_at_ten_micrometres(boundary, prefactor):
    mt = paper_microtubule(10.0)
    law = short_time_msd(1.0, boundary, 10.0, mt.bending_stiffness, mt.drag_coefficient, mt.kT)
    assert law == pytest.approx(prefactor, abs=0.006e-4)


# ---------------------------------------------------------------- axial stretch


def _axial_chain_msd(t, length, ea, zeta, kT, nodes=801):
    """Independent check: a discretised axial string with lumped drag.

    Springs EA/h between nodes, nodal drag zeta h (zeta h/2 at the ends), free
    ends.  R changes by u_N - u_0; the translation mode drops out.  MSD(t) =
    2 kT sum_i (d.phi_i)^2 (1 - exp(-lambda_i t))/lambda_i over the non-rigid
    C-orthonormal modes.
    """
    h = length / (nodes - 1)
    diag = np.full(nodes, 2 * ea / h)
    diag[[0, -1]] = ea / h
    off = np.full(nodes - 1, -ea / h)
    c = np.full(nodes, zeta * h)
    c[[0, -1]] *= 0.5
    # K phi = lambda C phi with diagonal C: symmetric tridiagonal C^-1/2 K C^-1/2
    scale = 1 / np.sqrt(c)
    lam, w = eigh_tridiagonal(diag * scale**2, off * scale[:-1] * scale[1:])
    phi = w * scale[:, None]                       # C-orthonormal
    d = phi[-1] - phi[0]
    lam, d = lam[1:], d[1:]
    return 2 * kT * ((-np.expm1(-np.outer(t, lam))) @ (d * d / lam))


def test_axial_stretch_msd_matches_a_discretised_axial_string():
    length, ea, zeta, kT = 10.0, 4.0e5, 2e-3, 4e-3
    tau_ax = zeta * length**2 / (math.pi**2 * ea)
    t = tau_ax * np.array([1e-3, 0.05, 0.1, 0.2, 1.0, 5.0])
    exact = axial_stretch_msd(t, length, ea, zeta, kT)
    np.testing.assert_allclose(exact, _axial_chain_msd(t, length, ea, zeta, kT), rtol=5e-3)


def test_axial_stretch_msd_small_time_form_joins_the_mode_sum():
    # the Poisson-summation form used below x = 0.1 and a brute-force odd-mode sum
    x = np.array([0.02, 0.0999, 0.1001])
    n = np.arange(1, 400001, 2, dtype=float)
    # the omitted odd n > 4e5 are relaxed: their sum of n^-2 is 1/(2 * 4e5)
    brute = np.array([np.sum((1 - np.exp(-n * n * xi)) / n**2) for xi in x]) + 1 / 8e5
    exact = axial_stretch_msd(x, 1.0, math.pi**-2, 1.0, 1.0) / 16.0   # tau_ax = 1
    np.testing.assert_allclose(exact, brute, rtol=1e-6)


def test_axial_stretch_variance_sums_to_kt_length_over_ea():
    length, ea, kT = 7.0, 3.0, 0.2
    n = np.arange(1, 200001, 2, dtype=float)
    variance = np.sum(8 / length * kT / (ea * (n * math.pi / length) ** 2))
    assert variance == pytest.approx(kT * length / ea, rel=1e-5)
    assert axial_stretch_msd(1e12, length, ea, 1.0, kT) == pytest.approx(2 * kT * length / ea)


@pytest.mark.parametrize("length, added, f_plateau",
                         [(5.0, 0.41, 1.410), (10.0, 0.051, 1.051), (15.0, 0.015, 1.015),
                          (20.0, 0.006, 1.006)])
def test_stretch_adds_the_tabulated_share_to_the_plateau(length, added, f_plateau):
    mt = paper_microtubule(length)
    bend = end_to_end_msd_plateau(length, mt.bending_stiffness, mt.kT)
    total = end_to_end_msd_plateau(length, mt.bending_stiffness, mt.kT, mt.axial_stiffness)
    digits = len(str(added).split(".")[1])
    assert round(total / bend - 1, digits) == pytest.approx(added)
    f = rescaled_msd(1e3, "free", length, mt.bending_stiffness, mt.drag_coefficient, mt.kT,
                     axial_stiffness=mt.axial_stiffness)
    assert round(float(f), 3) == pytest.approx(f_plateau)


@pytest.mark.parametrize("column, length", list(enumerate([5.0, 10.0, 15.0, 20.0])))
def test_section5_variance_and_stretch_rows(column, length):
    mt = paper_microtubule(length)
    var_r = [1.207e-7, 1.931e-6, 9.776e-6, 3.090e-5][column]
    stretch = [4.95e-8, 9.90e-8, 1.49e-7, 1.98e-7][column]
    assert end_to_end_variance(length, mt.persistence_length) == pytest.approx(var_r, rel=6e-4)
    assert mt.kT * length / mt.axial_stiffness == pytest.approx(stretch, rel=4e-3)


# ---------------------------------------------------------------- statics of delta


@pytest.fixture(scope="module")
def brownian_shortening():
    """MC of delta = 1/2 int (theta - mean theta)^2 ds for Brownian theta (L = lp = 1).

    Independent of the cosine series behind the formulas: theta is sampled
    directly as a random walk on 1000 steps, integrals by the trapezoid rule.
    """
    rng = np.random.default_rng(20240501)
    steps, paths = 1000, 20000
    ds = 1.0 / steps
    w = np.full(steps + 1, ds)
    w[[0, -1]] *= 0.5
    out = []
    for _ in range(paths // 5000):
        theta = np.concatenate([np.zeros((5000, 1)),
                                np.cumsum(rng.standard_normal((5000, steps)) * math.sqrt(ds),
                                          axis=1)], axis=1)
        centred = theta - (theta @ w)[:, None]
        out.append(0.5 * (centred**2) @ w)
    return np.concatenate(out)


def test_mean_shortening_is_l2_over_12_lp(brownian_shortening):
    d = brownian_shortening
    se = d.std() / math.sqrt(d.size)
    assert abs(d.mean() - mean_shortening(1.0, 1.0)) < 4 * se
    assert se < 0.02 * mean_shortening(1.0, 1.0)     # power: a factor 2 would fail


def test_end_to_end_variance_is_l4_over_180_lp2(brownian_shortening):
    d = brownian_shortening
    centred2 = (d - d.mean()) ** 2
    se = centred2.std() / math.sqrt(d.size)
    assert abs(centred2.mean() - end_to_end_variance(1.0, 1.0)) < 4 * se
    assert se < 0.05 * end_to_end_variance(1.0, 1.0)


def test_shortening_third_cumulant_is_l6_over_945_lp3(brownian_shortening):
    d = brownian_shortening
    centred3 = (d - d.mean()) ** 3
    se = centred3.std() / math.sqrt(d.size)
    assert abs(centred3.mean() - shortening_third_cumulant(1.0, 1.0)) < 4 * se
    assert se < 0.2 * shortening_third_cumulant(1.0, 1.0)


@pytest.mark.parametrize("p", [3.0, 10.0, 40.0])
def test_shortening_laplace_transform_is_sqrt_z_over_sinh_z(brownian_shortening, p):
    samples = np.exp(-p * brownian_shortening)
    se = samples.std() / math.sqrt(samples.size)
    z = math.sqrt(p)
    assert shortening_laplace_transform(p, 1.0, 1.0) == pytest.approx(math.sqrt(z / math.sinh(z)))
    assert abs(samples.mean() - math.sqrt(z / math.sinh(z))) < 4 * se


def test_msd_rejects_grafted_and_negative_times():
    with pytest.raises(ParameterError, match="boundary"):
        end_to_end_msd(1.0, "grafted", 1.0, 1.0, 1.0, 1.0)
    with pytest.raises(ParameterError, match="t must be"):
        end_to_end_msd(-1.0, "free", 1.0, 1.0, 1.0, 1.0)


def test_theta_method_msd_tends_to_the_continuum_curve_as_the_step_shrinks():
    """With a time step the modes decay as rho^k: backward Euler approaches the
    continuous curve at first order (error halves with dt), the midpoint rule is
    >10x closer at the same step, and the plateau is unchanged."""
    from polyfem.theory import end_to_end_msd

    t = np.array([1e-3, 1e-2, 1e-1])
    exact = end_to_end_msd(t, "free", 1.0, 1.0, 1.0, 1.0)

    def err(dt, theta):
        return np.abs(end_to_end_msd(t, "free", 1.0, 1.0, 1.0, 1.0, time_step=dt,
                                     theta=theta) / exact - 1).max()

    be = [err(1e-6 * f, 1.0) for f in (8, 4, 2)]
    assert 1.8 < be[0] / be[1] < 2.2 and 1.8 < be[1] / be[2] < 2.2
    assert err(8e-6, 0.5) < 0.1 * be[0]
    plateau = end_to_end_msd([100.0], "free", 1.0, 1.0, 1.0, 1.0, time_step=1e-4)
    assert plateau[0] == pytest.approx(end_to_end_msd([100.0], "free", 1.0, 1.0, 1.0, 1.0)[0],
                                       rel=1e-9)
