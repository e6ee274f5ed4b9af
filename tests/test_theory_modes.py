"""Euler-Bernoulli normal modes (THEORY.md section 1) and the section 5 time scales."""
import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.linalg import eigh

from polyfem.errors import ParameterError
from polyfem.theory import (
    longest_relaxation_time,
    mode_shape,
    paper_microtubule,
    paper_wavenumber,
    relaxation_time,
    wavenumbers,
)


def test_free_roots_match_tabulated_values():
    qL = wavenumbers("free", 5, 1.0)
    np.testing.assert_allclose(qL, [4.730041, 7.853205, 10.995608, 14.137165, 17.278760],
                               atol=5e-7)


def test_grafted_roots_match_tabulated_values():
    qL = wavenumbers("grafted", 5, 1.0)
    np.testing.assert_allclose(qL, [1.875104, 4.694091, 7.854757, 10.995541, 14.137168],
                               atol=5e-7)


def test_hinged_wavenumbers_are_n_pi_over_length():
    np.testing.assert_allclose(wavenumbers("hinged", 4, 2.0), np.arange(1, 5) * math.pi / 2.0)


@pytest.mark.parametrize("boundary, sign", [("free", 1.0), ("grafted", -1.0)])
def test_roots_solve_the_characteristic_equation_to_1e12_for_60_modes(boundary, sign):
    # Independent residual in extended precision: cos x cosh x = sign, written
    # as cos x - sign / cosh x = 0, whose slope is ~1 in modulus at the roots,
    # so |residual| bounds the error of the root.
    x = wavenumbers(boundary, 60, 1.0).astype(np.longdouble)
    residual = np.cos(x) - sign / np.cosh(x)
    tol = 1e-12 if np.finfo(np.longdouble).eps < 1e-18 else 1e-13 * 200
    assert np.max(np.abs(residual)) < tol
    # and the roots approach the textbook asymptotes (n + 1/2) pi / (n - 1/2) pi
    n = np.arange(1, 61)
    shift = 0.5 if boundary == "free" else -0.5
    assert np.all(np.abs(x[10:] - (n[10:] + shift) * np.pi) < 1e-12)


def test_free_sum_of_inverse_fourth_powers_is_one_over_420():
    qL = wavenumbers("free", 2000, 1.0)
    tail = np.sum(1.0 / (np.arange(2001, 200001) + 0.5) ** 4) / np.pi**4
    assert np.sum(qL**-4.0) + tail == pytest.approx(1.0 / 420.0, rel=1e-10)


@pytest.mark.parametrize("boundary", ["free", "grafted", "hinged"])
@pytest.mark.parametrize("n", [1, 2, 3, 7, 60])
def test_mode_shapes_are_orthonormal(boundary, n):
    length = 2.5
    for m in (1, 2, n + 1):
        integral, _ = quad(lambda s: mode_shape(boundary, n, s, length)
                           * mode_shape(boundary, m, s, length), 0.0, length, limit=400,
                           epsabs=1e-12)
        assert integral == pytest.approx(1.0 if m == n else 0.0, abs=1e-9)


@pytest.mark.parametrize("n", [1, 2, 5, 60])
def test_free_mode_end_values_and_free_end_conditions(n):
    length = 3.0
    ends = np.array([0.0, length])
    np.testing.assert_allclose(mode_shape("free", n, ends, length),
                               [2 / math.sqrt(length), (-1) ** (n + 1) * 2 / math.sqrt(length)],
                               rtol=1e-11)
    q = wavenumbers("free", n, length)[-1]
    for k in (2, 3):   # y'' = y''' = 0 at both ends, relative to the scale q^k / sqrt(L)
        values = mode_shape("free", n, ends, length, derivative=k)
        assert np.max(np.abs(values)) < 1e-11 * q**k / math.sqrt(length)


@pytest.mark.parametrize("n", [1, 2, 5, 60])
def test_grafted_mode_is_clamped_at_zero_and_free_at_the_tip(n):
    length = 3.0
    q = wavenumbers("grafted", n, length)[-1]
    scale = 1.0 / math.sqrt(length)
    assert abs(mode_shape("grafted", n, 0.0, length)) < 1e-12 * scale
    assert abs(mode_shape("grafted", n, 0.0, length, derivative=1)) < 1e-11 * q * scale
    tip = mode_shape("grafted", n, length, length)
    assert tip == pytest.approx((-1) ** (n + 1) * 2 / math.sqrt(length), rel=1e-11)
    for k in (2, 3):
        assert abs(mode_shape("grafted", n, length, length, derivative=k)) < 1e-11 * q**k * scale


@pytest.mark.parametrize("boundary", ["free", "grafted", "hinged"])
@pytest.mark.parametrize("n", [1, 4, 40])
def test_mode_derivatives_match_finite_differences_and_the_beam_equation(boundary, n):
    length = 1.0
    q = wavenumbers(boundary, n, length)[-1]
    s = np.linspace(0.1, 0.9, 9)
    h = 1e-4 / q
    for k in range(4):
        numeric = (mode_shape(boundary, n, s + h, length, derivative=k)
                   - mode_shape(boundary, n, s - h, length, derivative=k)) / (2 * h)
        exact = mode_shape(boundary, n, s, length, derivative=k + 1)
        np.testing.assert_allclose(numeric, exact, atol=1e-6 * q ** (k + 1))
    np.testing.assert_allclose(mode_shape(boundary, n, s, length, derivative=4),
                               q**4 * mode_shape(boundary, n, s, length), atol=1e-9 * q**4)


def test_high_modes_do_not_overflow():
    values = mode_shape("free", 300, np.linspace(0, 1, 11), 1.0)
    assert np.all(np.isfinite(values)) and np.max(np.abs(values)) < 2.1


def test_paper_wavenumbers_are_the_papers_choice():
    assert paper_wavenumber("hinged", 2.0) == pytest.approx(1.5 * math.pi / 2.0)
    assert paper_wavenumber("free", 2.0) == pytest.approx(math.pi / 2.0)
    assert paper_wavenumber("grafted", 2.0) == pytest.approx(1.875 / 2.0)


def test_paper_tau_c_is_off_by_the_tabulated_factors():
    ratio = {b: longest_relaxation_time(b, 1.0, 1.0, 1.0, convention="paper")
             / longest_relaxation_time(b, 1.0, 1.0, 1.0) for b in ("hinged", "free", "grafted")}
    assert 1.0 / ratio["hinged"] == pytest.approx(5.06, abs=0.005)
    assert ratio["free"] == pytest.approx(5.14, abs=0.005)
    # THEORY.md's table prints 0.9998 for grafted, which is the inverse ratio
    # tau_1/tau_c: the paper's q1 L = 1.875 is below the exact 1.875104, so its
    # tau_c is longer, (1.875104/1.875)^4 = 1.0002.  Either way "fine".
    assert 1.0 / ratio["grafted"] == pytest.approx(0.9998, abs=5e-5)


def test_hinged_mode_one_is_only_a_third_equilibrated_after_the_papers_tau_c():
    tau_c = longest_relaxation_time("hinged", 1.0, 1.0, 1.0, convention="paper")
    tau_1 = longest_relaxation_time("hinged", 1.0, 1.0, 1.0)
    assert 1.0 - math.exp(-2.0 * tau_c / tau_1) == pytest.approx(0.33, abs=0.005)


def test_relaxation_time_is_drag_over_stiffness_times_q4():
    q = wavenumbers("grafted", 3, 2.0)[-1]
    assert relaxation_time("grafted", 3, 2.0, 5.0, 0.7) == pytest.approx(0.7 / (5.0 * q**4))


def _hinged_mode_compliance_by_minimising_over_rotation(q, kappa, shear):
    """Energy per unit a^2 of y = a sin(qs) with the rotation psi = b cos(qs) relaxed.

    Timoshenko energy density kappa psi'^2/2 + shear (y' - psi)^2/2; averaging
    sin^2 = cos^2 = 1/2 gives a 2x2 quadratic form in (a, b); minimise over b.
    """
    form = np.array([[shear * q * q, -shear * q], [-shear * q, kappa * q * q + shear]])
    return 1.0 / (form[0, 0] - form[0, 1] ** 2 / form[1, 1])


@pytest.mark.parametrize("anisotropy, correction", [("isotropic", 2.3e-5), (3, 9.0e-3), (6, 9.0)])
def test_hinged_timoshenko_correction_matches_energy_minimisation(anisotropy, correction):
    mt = paper_microtubule(10.0, anisotropy)
    eb = relaxation_time("hinged", 1, 10.0, mt.bending_stiffness, mt.drag_coefficient)
    tim = relaxation_time("hinged", 1, 10.0, mt.bending_stiffness, mt.drag_coefficient,
                          shear_stiffness=mt.shear_stiffness)
    q = math.pi / 10.0
    # the relaxation time is drag times the mode compliance (drag on y only)
    compliance = _hinged_mode_compliance_by_minimising_over_rotation(
        q, mt.bending_stiffness, mt.shear_stiffness)
    assert tim == pytest.approx(mt.drag_coefficient * compliance, rel=1e-9)
    assert tim / eb - 1.0 == pytest.approx(correction, rel=0.03)


def test_shear_is_refused_with_the_papers_convention():
    with pytest.raises(ParameterError, match="paper"):
        longest_relaxation_time("hinged", 1.0, 1.0, 1.0, shear_stiffness=1.0, convention="paper")


def test_bad_arguments_raise_parameter_errors_naming_the_parameter():
    with pytest.raises(ParameterError, match="boundary"):
        wavenumbers("clamped", 3, 1.0)
    with pytest.raises(ParameterError, match="n_modes"):
        wavenumbers("free", 0, 1.0)
    with pytest.raises(ParameterError, match="length"):
        wavenumbers("free", 3, -1.0)
    with pytest.raises(ParameterError, match="convention"):
        longest_relaxation_time("free", 1.0, 1.0, 1.0, convention="approximate")
    with pytest.raises(ParameterError, match="s must lie"):
        mode_shape("free", 1, 2.0, 1.0)


@pytest.mark.parametrize("column, length", list(enumerate([5.0, 10.0, 15.0, 20.0])))
def test_section5_time_scales(column, length):
    mt = paper_microtubule(length)
    args = (length, mt.bending_stiffness, mt.drag_coefficient)
    table = {
        "zeta": [2.3718e-3, 2.0974e-3, 1.9644e-3, 1.8799e-3],
        "grafted_paper": [5.528e-3, 7.821e-2, 0.3709, 1.1216],
        "hinged_exact": [7.014e-4, 9.924e-3, 4.706e-2, 0.1423],
        "hinged_paper": [1.386e-4, 1.960e-3, 9.295e-3, 2.811e-2],
        "free_exact": [1.365e-4, 1.931e-3, 9.157e-3, 2.770e-2],
    }
    rel = 6e-4   # the table prints 4 significant digits
    assert mt.drag_coefficient == pytest.approx(table["zeta"][column], rel=rel)
    assert longest_relaxation_time("grafted", *args, convention="paper") == pytest.approx(
        table["grafted_paper"][column], rel=rel)
    assert longest_relaxation_time("hinged", *args) == pytest.approx(
        table["hinged_exact"][column], rel=rel)
    # the paper's "free" tau_c (q = pi/L) is the exact hinged tau_1
    assert longest_relaxation_time("free", *args, convention="paper") == pytest.approx(
        longest_relaxation_time("hinged", *args), rel=1e-12)
    assert longest_relaxation_time("hinged", *args, convention="paper") == pytest.approx(
        table["hinged_paper"][column], rel=rel)
    assert longest_relaxation_time("free", *args) == pytest.approx(
        table["free_exact"][column], rel=rel)


def _timoshenko_fe_relaxation_times(boundary, elements, length, kappa, shear, zeta, n):
    """Independent check: N linear one-point Timoshenko elements, rotations condensed.

    Drag zeta h on each deflection DOF (lumped; h/2 at the ends), none on the
    rotations (quasi-static); the Schur complement over the rotations is the
    stiffness seen by y.  Returns the n slowest non-rigid relaxation times.
    """
    h = length / elements
    ndof = 2 * (elements + 1)
    k = np.zeros((ndof, ndof))
    b_bend = np.array([0.0, -1.0, 0.0, 1.0]) / h
    b_shear = np.array([-1.0 / h, -0.5, 1.0 / h, -0.5])
    for e in range(elements):
        idx = slice(2 * e, 2 * e + 4)
        k[idx, idx] += kappa * h * np.outer(b_bend, b_bend) + shear * h * np.outer(b_shear, b_shear)
    v = np.arange(0, ndof, 2)
    psi = np.arange(1, ndof, 2)
    drag = np.full(elements + 1, zeta * h)
    drag[[0, -1]] *= 0.5
    if boundary == "grafted":            # clamp node 0: drop v_0 and psi_0
        v, psi, drag = v[1:], psi[1:], drag[1:]
    schur = k[np.ix_(v, v)] - k[np.ix_(v, psi)] @ np.linalg.solve(k[np.ix_(psi, psi)],
                                                                   k[np.ix_(psi, v)])
    rigid = 2 if boundary == "free" else 0    # translation and rigid rotation
    lam = eigh(schur, np.diag(drag), eigvals_only=True, subset_by_index=[0, rigid + n - 1])
    return 1.0 / lam[rigid:]


@pytest.mark.parametrize("boundary", ["grafted", "free"])
@pytest.mark.parametrize("shear_ratio", [0.3, 3.0, 100.0])
def test_timoshenko_relaxation_times_match_a_fine_element_model(boundary, shear_ratio):
    # shear_ratio = k_sGA L^2 / kappa: from shear-dominated to nearly Euler-Bernoulli
    length, kappa, zeta = 2.0, 1.5, 0.4
    shear = shear_ratio * kappa / length**2
    fe = _timoshenko_fe_relaxation_times(boundary, 200, length, kappa, shear, zeta, 3)
    for n in (1, 2, 3):
        tau = relaxation_time(boundary, n, length, kappa, zeta, shear_stiffness=shear)
        assert tau == pytest.approx(fe[n - 1], rel=1e-3)
        assert tau > relaxation_time(boundary, n, length, kappa, zeta)   # shear slows modes


def test_timoshenko_relaxation_times_tend_to_euler_bernoulli_for_stiff_shear():
    for boundary in ("grafted", "free", "hinged"):
        for n in (1, 5, 30):
            ratio = relaxation_time(boundary, n, 1.0, 1.0, 1.0, shear_stiffness=1e12) / \
                relaxation_time(boundary, n, 1.0, 1.0, 1.0)
            assert ratio == pytest.approx(1.0, rel=1e-8)


def test_timoshenko_grafted_modes_tend_to_the_shear_beam_for_soft_shear():
    # k_sGA << kappa/L^2: y'' = -(lam/k_sGA) y with y(0) = y'(L) = 0, q = (n - 1/2) pi/L
    shear = 1e-6
    for n in (1, 2, 3):
        q = (n - 0.5) * math.pi
        tau = relaxation_time("grafted", n, 1.0, 1.0, 1.0, shear_stiffness=shear)
        assert tau * shear * q * q == pytest.approx(1.0, rel=1e-4)
