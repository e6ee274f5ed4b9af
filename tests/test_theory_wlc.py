"""Exact 2-D worm-like chain moments (THEORY.md section 7)."""
import math

import numpy as np
import pytest
from scipy.integrate import quad

from polyfem.theory import (
    discrete_mean_square_end_to_end,
    end_to_end_variance,
    end_to_end_variance_series,
    mean_end_to_end_series,
    mean_quartic_end_to_end,
    mean_square_end_to_end,
    tangent_correlation,
)


@pytest.mark.parametrize("eps, expected", [(0.1, 0.96756), (1.0, 0.73922), (2.0, 0.57276),
                                           (5.0, 0.31203)])
def test_fourth_moment_matches_tabulated_values(eps, expected):
    assert round(mean_quartic_end_to_end(eps * 3.0, 3.0) / (eps * 3.0) ** 4, 5) == expected


def test_fourth_moment_small_eps_series():
    for eps in (1e-3, 1e-2):
        ratio = mean_quartic_end_to_end(eps, 1.0) / eps**4
        series = 1 - eps / 3 + 11 * eps**2 / 120 - eps**3 / 42
        assert abs(ratio - series) < 0.01 * eps**4


def test_second_moment_small_eps_series_and_flexible_limit():
    for eps in (1e-3, 1e-2):
        ratio = mean_square_end_to_end(eps, 1.0) / eps**2
        assert abs(ratio - (1 - eps / 6 + eps**2 / 48 - eps**3 / 480)) < 0.01 * eps**4
    assert mean_square_end_to_end(1e6, 1.0) / (4e6) == pytest.approx(1.0, rel=1e-5)


def test_moments_are_continuous_across_the_series_threshold():
    for f in (mean_square_end_to_end, mean_quartic_end_to_end):
        below, above = f(0.5 - 1e-12, 1.0), f(0.5 + 1e-12, 1.0)
        assert above == pytest.approx(below, rel=1e-11)


def test_fourth_moment_has_the_gaussian_limit_twice_r2_squared():
    assert mean_quartic_end_to_end(1e5, 1.0) / (2 * mean_square_end_to_end(1e5, 1.0) ** 2) == \
        pytest.approx(1.0, rel=2e-4)


@pytest.mark.parametrize("eps", [0.3, 4.0])
def test_second_moment_is_the_double_integral_of_the_tangent_correlation(eps):
    lp = 2.0
    length = eps * lp
    # <R^2> = int int <cos(theta(s) - theta(t))> = 2 int_0^L (L - u) exp(-u/(2 lp)) du
    value, _ = quad(lambda u: 2 * (length - u) * float(tangent_correlation(u, lp)), 0, length,
                    epsabs=1e-13, epsrel=1e-13)
    assert mean_square_end_to_end(length, lp) == pytest.approx(value, rel=1e-11)


def test_tangent_correlation_is_exp_minus_s_over_2lp_for_a_brownian_angle():
    rng = np.random.default_rng(5)
    s, lp = 1.3, 0.8
    angle = rng.standard_normal(200000) * math.sqrt(s / lp)
    samples = np.cos(angle)
    se = samples.std() / math.sqrt(samples.size)
    assert abs(samples.mean() - float(tangent_correlation(s, lp))) < 4 * se
    # 3-D-like exp(-s/lp) is 100 SE away
    assert abs(math.exp(-s / lp) - float(tangent_correlation(s, lp))) > 50 * se


@pytest.mark.parametrize("elements, excess", [(20, 0.049), (40, 0.025), (80, 0.012),
                                              (160, 0.006)])
def test_discrete_chain_excess_over_the_continuum_at_l_equals_4_lp(elements, excess):
    ratio = discrete_mean_square_end_to_end(4.0, elements, 1.0) / mean_square_end_to_end(4.0, 1.0)
    assert round(ratio - 1, 3) == pytest.approx(excess)


def _sample_free_chain(rng, paths, elements, length, lp):
    """Chain of straight bonds at the mean nodal rotations of a Brownian nodal walk."""
    l0 = length / elements
    psi = np.concatenate([np.zeros((paths, 1)), np.cumsum(
        rng.standard_normal((paths, elements)) * math.sqrt(l0 / lp), axis=1)], axis=1)
    bond = 0.5 * (psi[:, 1:] + psi[:, :-1])
    rx = l0 * np.cos(bond).sum(axis=1)
    ry = l0 * np.sin(bond).sum(axis=1)
    return np.hypot(rx, ry)


def _within_4_se(samples, expected, power=None):
    se = samples.std() / math.sqrt(samples.size)
    ok = abs(samples.mean() - expected) < 4 * se
    return ok and (power is None or se < power * abs(expected))


def test_discrete_chain_second_moment_matches_monte_carlo_of_the_chain():
    rng = np.random.default_rng(77)
    r = _sample_free_chain(rng, 100000, 10, 4.0, 1.0)
    assert _within_4_se(r**2, discrete_mean_square_end_to_end(4.0, 10, 1.0), power=0.005)
    # the 10-element chain is 2.5 % above the continuum: the MC resolves it
    assert not _within_4_se(r**2, mean_square_end_to_end(4.0, 1.0))


@pytest.mark.parametrize("eps", [1.0, 2.0, 5.0])
def test_continuum_moments_match_monte_carlo_of_a_fine_chain(eps):
    rng = np.random.default_rng(int(eps * 10))
    r = _sample_free_chain(rng, 20000, 400, eps, 1.0)   # discretisation bias < 0.1 %
    assert _within_4_se(r**2, mean_square_end_to_end(eps, 1.0), power=0.01)
    assert _within_4_se(r**4, mean_quartic_end_to_end(eps, 1.0), power=0.02)


@pytest.mark.parametrize("eps, mean_r, mean_se, var_r, var_rel", [
    (0.5, 0.95932, 0.00005, 1.2530e-3, 0.004), (1.0, 0.92073, 0.00009, 4.459e-3, 0.003)])
def test_small_eps_series_agree_with_the_tabulated_monte_carlo(eps, mean_r, mean_se, var_r,
                                                               var_rel):
    # <R> has error O(eps^4); Var(R) relative error O(eps^2) (coefficient ~0.04)
    assert mean_end_to_end_series(eps, 1.0) / eps == pytest.approx(mean_r, abs=2 * mean_se)
    assert end_to_end_variance_series(eps, 1.0) / eps**2 == pytest.approx(
        var_r, rel=4 * var_rel + 0.04 * eps**2)


def test_small_eps_series_are_consistent_with_the_exact_second_moment():
    # <R>^2 + Var(R) = <R^2> up to O(eps^4) L^2 (here L = eps): a wrong
    # coefficient of order eps^2 or eps^3 in either series would leave eps^4 L^2
    # or more; the true remainder is about 1.4e-4 eps^4 L^2
    for eps in (0.02, 0.05, 0.1):
        residual = mean_end_to_end_series(eps, 1.0) ** 2 + end_to_end_variance_series(eps, 1.0) \
            - mean_square_end_to_end(eps, 1.0)
        assert abs(residual) < 3e-4 * eps**4 * eps**2


def test_variance_series_starts_with_the_weakly_bending_variance():
    assert end_to_end_variance_series(1e-3, 1.0) == pytest.approx(
        end_to_end_variance(1e-3, 1.0), rel=1e-3)
