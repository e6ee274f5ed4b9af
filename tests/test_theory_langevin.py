"""Stationary statistics of discretised Langevin equations (THEORY.md section 6)."""
import math

import numpy as np
import pytest
from scipy.linalg import solve_discrete_lyapunov

from polyfem.errors import ParameterError
from polyfem.theory import (
    held_force_stationary_variance,
    linear_stationary_covariance,
    modal_thermal_energies,
    paper_microtubule,
    theta_method_amplification,
    theta_method_stationary_covariance,
    theta_method_stationary_variance,
)


def _scalar_theta_step(rate, d, dt, theta):
    """x' = a x + b xi for x' = x - h[(1 - theta) x + theta x'] + sqrt(2 D dt) xi."""
    h = rate * dt
    return (1 - (1 - theta) * h) / (1 + theta * h), math.sqrt(2 * d * dt) / (1 + theta * h)


@pytest.mark.parametrize("theta", [0.0, 0.25, 0.5, 0.75, 1.0])
@pytest.mark.parametrize("h", [0.01, 0.5, 1.9, 20.0])
def test_scalar_theta_method_variance_matches_the_discrete_lyapunov_solution(theta, h):
    rate, d = 3.0, 0.7
    dt = h / rate
    a, b = _scalar_theta_step(rate, d, dt, theta)
    if abs(a) >= 1:
        with pytest.raises(ParameterError, match="unstable"):
            theta_method_stationary_variance(rate, d, dt, theta)
        return
    lyapunov = solve_discrete_lyapunov(np.array([[a]]), np.array([[b * b]]))[0, 0]
    assert theta_method_stationary_variance(rate, d, dt, theta) == pytest.approx(lyapunov,
                                                                                 rel=1e-12)
    assert theta_method_amplification(rate, dt, theta) == pytest.approx(a, rel=1e-14)


def test_crank_nicolson_is_exact_and_backward_euler_cools_by_one_plus_h_over_2():
    for h in (0.1, 10.0, 1e4):
        assert theta_method_stationary_variance(2.0, 1.0, h / 2, 0.5) == pytest.approx(0.5)
        assert theta_method_stationary_variance(2.0, 1.0, h / 2, 1.0) == pytest.approx(
            0.5 / (1 + h / 2))
    assert theta_method_amplification(1.0, 1e8, 0.5) == pytest.approx(-1.0, abs=1e-7)


def test_scalar_theta_method_monte_carlo_confirms_the_variance():
    rng = np.random.default_rng(8)
    rate, d, dt, theta = 1.0, 1.0, 1.5, 1.0
    a, b = _scalar_theta_step(rate, d, dt, theta)
    walkers = np.zeros(20000)
    for _ in range(40):                       # a^40 < 1e-15: stationary
        walkers = a * walkers + b * rng.standard_normal(walkers.size)
    expected = theta_method_stationary_variance(rate, d, dt, theta)
    samples = walkers**2
    se = samples.std() / math.sqrt(samples.size)
    assert abs(samples.mean() - expected) < 4 * se
    assert abs(samples.mean() - d / rate) > 4 * se     # the exact D/lambda is resolved away


@pytest.mark.parametrize("h_s", [1e-3, 0.3, 2.0, 30.0])
@pytest.mark.parametrize("substeps", [1, 3, 10, None])
def test_held_force_variance_matches_composing_the_substeps(h_s, substeps):
    rate, d = 2.0, 0.4
    dts = h_s / rate
    if substeps is None:
        a, gain = math.exp(-h_s), (1 - math.exp(-h_s)) / rate     # exact ODE over dt_s
    else:
        # compose m backward-Euler substeps x <- (x + delta f)/(1 + lambda delta) numerically
        delta = dts / substeps
        a, gain = 1.0, 0.0
        for _ in range(substeps):
            a, gain = a / (1 + rate * delta), (gain + delta) / (1 + rate * delta)
    force_var = 2 * d / dts
    lyapunov = solve_discrete_lyapunov(np.array([[a]]), np.array([[gain**2 * force_var]]))[0, 0]
    assert held_force_stationary_variance(rate, d, dts, substeps) == pytest.approx(
        lyapunov, rel=1e-10)


def test_held_force_is_right_for_smooth_modes_and_cools_stiff_ones():
    assert held_force_stationary_variance(1.0, 1.0, 1e-4) == pytest.approx(1.0, rel=1e-8)
    assert held_force_stationary_variance(1.0, 1.0, 100.0) == pytest.approx(0.02, rel=1e-12)
    assert held_force_stationary_variance(1.0, 1.0, 2.0, substeps=100000) == pytest.approx(
        held_force_stationary_variance(1.0, 1.0, 2.0), rel=1e-4)


def _beam_like_system(n=12, seed=3):
    """A stiff chain (K) with consistent P1 drag (C) plus a random SPD perturbation."""
    rng = np.random.default_rng(seed)
    k = np.diag(np.full(n, 2.0)) - np.diag(np.ones(n - 1), 1) - np.diag(np.ones(n - 1), -1)
    k = 50.0 * k @ k + 0.5 * np.eye(n)
    c = np.diag(np.full(n, 4.0)) + np.diag(np.ones(n - 1), 1) + np.diag(np.ones(n - 1), -1)
    c = c / 6.0
    m = rng.standard_normal((n, n)) * 0.05
    return k + m @ m.T, c


@pytest.mark.parametrize("theta", [0.5, 0.6, 1.0])
def test_fe_theta_method_covariance_matches_the_discrete_lyapunov_solution(theta):
    k, c = _beam_like_system()
    kT = 0.3
    lam_max = np.max(np.linalg.eigvals(np.linalg.solve(c, k)).real)
    dt = 20.0 / lam_max                                   # lambda_max dt = 20
    left = c + theta * dt * k
    step = np.linalg.solve(left, c - (1 - theta) * dt * k)
    noise = np.linalg.solve(left, np.linalg.solve(left, 2 * kT * dt * c).T).T
    lyapunov = solve_discrete_lyapunov(step, noise)
    cov = theta_method_stationary_covariance(k, c, dt, theta, kT)
    np.testing.assert_allclose(cov, lyapunov, rtol=1e-8, atol=1e-12 * np.abs(lyapunov).max())


def test_crank_nicolson_reproduces_kt_k_inverse_for_consistent_and_lumped_drag():
    k, c = _beam_like_system()
    lumped = np.diag(c.sum(axis=1))
    kT = 0.3
    for drag in (c, lumped):
        lam_max = np.max(np.linalg.eigvals(np.linalg.solve(drag, k)).real)
        cov = theta_method_stationary_covariance(k, drag, 20.0 / lam_max, 0.5, kT)
        np.testing.assert_allclose(cov, kT * np.linalg.inv(k), rtol=1e-10)


def test_fe_covariance_rejects_singular_stiffness_and_unstable_schemes():
    k, c = _beam_like_system()
    with pytest.raises(ParameterError, match="positive definite"):
        theta_method_stationary_covariance(np.zeros_like(k), c, 1.0, 1.0, 1.0)
    with pytest.raises(ParameterError, match="unstable"):
        theta_method_stationary_covariance(k, c, 1e3, 0.0, 1.0)
    with pytest.raises(ParameterError, match="square"):
        theta_method_stationary_covariance(k[:3], c, 1.0, 1.0, 1.0)


def _grafted_deflection_system(anisotropy, length=10.0, elements=20):
    """Grafted microtubule of N linear one-point Timoshenko elements, rotations condensed.

    Returns the Schur complement K_s on the deflections v_1..v_N, the
    consistent and lumped drag matrices, the element-constant-load noise
    intensity (kT zeta Le/2)[[1, 1], [1, 1]] per element, and kT.
    """
    mt = paper_microtubule(length, anisotropy)
    le, zeta, kT = length / elements, mt.drag_coefficient, mt.kT
    ndof = 2 * (elements + 1)
    k = np.zeros((ndof, ndof))
    b_bend = np.array([0.0, -1.0, 0.0, 1.0]) / le
    b_shear = np.array([-1.0 / le, -0.5, 1.0 / le, -0.5])
    for e in range(elements):
        idx = slice(2 * e, 2 * e + 4)
        k[idx, idx] += (mt.bending_stiffness * le * np.outer(b_bend, b_bend)
                        + mt.shear_stiffness * le * np.outer(b_shear, b_shear))
    v, psi = np.arange(2, ndof, 2), np.arange(3, ndof, 2)
    schur = k[np.ix_(v, v)] - k[np.ix_(v, psi)] @ np.linalg.solve(k[np.ix_(psi, psi)],
                                                                   k[np.ix_(psi, v)])
    n = elements + 1
    consistent, lumped, element_load = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n))
    for e in range(elements):
        idx = slice(e, e + 2)
        consistent[idx, idx] += zeta * le / 6 * np.array([[2.0, 1.0], [1.0, 2.0]])
        lumped[idx, idx] += zeta * le / 2 * np.eye(2)
        element_load[idx, idx] += kT * zeta * le / 2 * np.ones((2, 2))
    return schur, consistent[1:, 1:], lumped[1:, 1:], element_load[1:, 1:], kT


# THEORY.md section 6: (tip variance / kT K^-1, kT ratio of the highest mode or None)
_NOISE_TABLE = {
    "isotropic": {("consistent", "matched"): (1.00000, 1.0), ("lumped", "matched"): (1.00000, 1.0),
                  ("consistent", "lumped"): (1.0031, 2.9),
                  ("consistent", "element"): (0.9985, 0.046),
                  ("lumped", "element"): (0.9955, None)},
    6: {("consistent", "matched"): (1.00000, 1.0), ("lumped", "matched"): (1.00000, 1.0),
        ("consistent", "lumped"): (1.023, 3.0), ("consistent", "element"): (0.9887, 0.005),
        ("lumped", "element"): (0.9798, None)},
}


@pytest.mark.parametrize("anisotropy", list(_NOISE_TABLE))
def test_noise_not_matched_to_the_drag_gives_the_tabulated_tip_variance_errors(anisotropy):
    schur, consistent, lumped, element_load, kT = _grafted_deflection_system(anisotropy)
    drags = {"consistent": consistent, "lumped": lumped}
    noises = {"matched": None, "lumped": 2 * kT * lumped, "element": element_load}
    reference = kT * np.linalg.inv(schur)[-1, -1]
    for (drag_name, noise_name), (tip_ratio, top_ratio) in _NOISE_TABLE[anisotropy].items():
        drag = drags[drag_name]
        noise = 2 * kT * drag if noise_name == "matched" else noises[noise_name]
        cov = linear_stationary_covariance(schur, drag, noise)
        digits = len(repr(tip_ratio).split(".")[1]) if tip_ratio != 1.0 else 5
        assert round(cov[-1, -1] / reference, digits) == pytest.approx(tip_ratio), \
            (drag_name, noise_name)
        if top_ratio is not None:
            top = modal_thermal_energies(schur, drag, cov)[-1] / kT
            top_digits = len(repr(top_ratio).split(".")[1])
            assert round(top, max(top_digits, 1)) == pytest.approx(top_ratio, abs=1e-12)


def test_matched_noise_gives_kt_k_inverse_and_equipartition_in_every_mode():
    schur, consistent, lumped, _, kT = _grafted_deflection_system(6)
    for drag in (consistent, lumped):
        cov = linear_stationary_covariance(schur, drag, 2 * kT * drag)
        np.testing.assert_allclose(cov, kT * np.linalg.inv(schur), rtol=1e-8)
        np.testing.assert_allclose(modal_thermal_energies(schur, drag, cov), kT, rtol=1e-8)
