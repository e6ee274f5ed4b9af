"""Closed-form static beam solutions, checked by independent numerics."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_bvp, solve_ivp
from scipy.linalg import eigh

from polyfem.errors import ParameterError
from polyfem.theory import (
    arc_under_tip_moment,
    cantilever_tip_deflection,
    elastica_tip_under_transverse_force,
    engesser_buckling_load,
    euler_buckling_load,
    haringx_buckling_load,
    timoshenko_tip_variance,
)


def test_cantilever_tip_deflection_is_force_times_the_timoshenko_compliance():
    length, ei, shear = 3.0, 2.0, 5.0
    assert cantilever_tip_deflection(0.7, length, ei) == pytest.approx(0.7 * 27 / 6)
    for elements in (None, 1, 20):
        assert cantilever_tip_deflection(0.7, length, ei, shear, elements) == pytest.approx(
            0.7 * timoshenko_tip_variance(length, ei, shear, 1.0, elements), rel=1e-14)
    assert cantilever_tip_deflection(1.0, 1.0, 1.0, elements=20) / \
        cantilever_tip_deflection(1.0, 1.0, 1.0) == pytest.approx(0.999375)


# ---------------------------------------------------------------- circular arc


@pytest.mark.parametrize("moment", [1e-10, 0.3, 2.0, -4.0, 2 * math.pi])
def test_arc_under_tip_moment_matches_integrating_the_constant_curvature(moment):
    length, ei = 2.0, 1.5
    curvature = moment / ei
    sol = solve_ivp(lambda s, r: [math.cos(curvature * s), math.sin(curvature * s)],
                    (0, length), [0.0, 0.0], rtol=1e-12, atol=1e-13)
    pose = arc_under_tip_moment(moment, length, ei)
    assert pose.x == pytest.approx(sol.y[0, -1], abs=1e-10)
    assert pose.y == pytest.approx(sol.y[1, -1], abs=1e-10)
    assert pose.rotation == pytest.approx(curvature * length, rel=1e-14)


def test_arc_radius_is_ei_over_m():
    pose = arc_under_tip_moment(0.5 * math.pi, 1.0, 1.0)    # quarter circle, radius 2/pi
    assert (pose.x, pose.y) == pytest.approx((2 / math.pi, 2 / math.pi), rel=1e-14)


# ---------------------------------------------------------------- elastica


def _elastica_by_bvp(load):
    """theta'' = -load cos(theta) on [0, 1], theta(0) = 0, theta'(1) = 0, with x, y."""
    def rhs(s, u):
        theta, dtheta, _, _ = u
        return np.vstack([dtheta, -load * np.cos(theta), np.cos(theta), np.sin(theta)])

    def bc(a, b):
        return np.array([a[0], b[1], a[2], a[3]])

    s = np.linspace(0, 1, 201)
    guess = np.zeros((4, s.size))
    scale = min(load, 1.5)          # linear shape, capped below pi/2
    guess[0] = scale * (s - s**2 / 2)
    guess[1] = scale * (1 - s)
    guess[2] = s
    sol = solve_bvp(rhs, bc, s, guess, tol=1e-10, max_nodes=200000)
    assert sol.success, sol.message
    return sol.y[2, -1], sol.y[3, -1], sol.y[0, -1]


@pytest.mark.parametrize("load", [0.05, 0.5, 1.0, 2.0, 5.0, 10.0, 30.0])
def test_elastica_tip_matches_a_boundary_value_solution(load):
    length, ei = 2.0, 3.0
    force = load * ei / length**2
    pose = elastica_tip_under_transverse_force(force, length, ei)
    x, y, rotation = _elastica_by_bvp(load)
    assert pose.x / length == pytest.approx(x, abs=2e-8)
    assert pose.y / length == pytest.approx(y, abs=2e-8)
    assert pose.rotation == pytest.approx(rotation, abs=2e-8)


def test_elastica_reduces_to_linear_theory_for_small_loads():
    length, ei = 1.5, 2.0
    for force in (1e-9, 1e-5):
        pose = elastica_tip_under_transverse_force(force, length, ei)
        assert pose.y == pytest.approx(cantilever_tip_deflection(force, length, ei), rel=1e-7)
        assert pose.rotation == pytest.approx(force * length**2 / (2 * ei), rel=1e-7)


def test_elastica_is_odd_in_the_force_and_zero_without_it():
    up = elastica_tip_under_transverse_force(2.0, 1.0, 1.0)
    down = elastica_tip_under_transverse_force(-2.0, 1.0, 1.0)
    assert (down.x, down.y, down.rotation) == pytest.approx((up.x, -up.y, -up.rotation))
    assert tuple(elastica_tip_under_transverse_force(0.0, 1.0, 1.0)) == (1.0, 0.0, 0.0)


def test_elastica_refuses_loads_beyond_its_accurate_range():
    with pytest.raises(ParameterError, match="force"):
        elastica_tip_under_transverse_force(1000.0, 1.0, 1.0)


# ---------------------------------------------------------------- buckling


def _column_buckling_load(elements, ei, shear, length, kinematics):
    """Linear buckling of a hinged column of N one-point linear Timoshenko elements.

    Elastic energy per element: EI (psi2 - psi1)^2/(2l) + k l gamma^2/2,
    gamma = (v2 - v1)/l - (psi1 + psi2)/2.  The axial load P does work
    P/2 * int v'^2 when the shear is measured from the chord (corotational,
    Engesser) and P/2 * int (v'^2 - gamma^2) when it is measured in the
    cross-section frame (Reissner; the second-order part of the Reissner
    strains).  v = 0 at both ends, rotations free.
    """
    le = length / elements
    ndof = 2 * (elements + 1)
    k = np.zeros((ndof, ndof))
    g = np.zeros((ndof, ndof))
    b_bend = np.array([0.0, -1.0, 0.0, 1.0]) / le
    b_shear = np.array([-1.0 / le, -0.5, 1.0 / le, -0.5])
    b_slope = np.array([-1.0 / le, 0.0, 1.0 / le, 0.0])
    for e in range(elements):
        idx = slice(2 * e, 2 * e + 4)
        k[idx, idx] += ei * le * np.outer(b_bend, b_bend) + shear * le * np.outer(b_shear, b_shear)
        g[idx, idx] += le * np.outer(b_slope, b_slope)
        if kinematics == "reissner":
            g[idx, idx] -= le * np.outer(b_shear, b_shear)
    keep = [i for i in range(ndof) if i not in (0, ndof - 2)]
    # K is positive definite here: solve G phi = mu K phi, P_cr = 1/max(mu)
    kk, gg = k[np.ix_(keep, keep)], g[np.ix_(keep, keep)]
    mu = eigh(gg, kk, eigvals_only=True, subset_by_index=[len(keep) - 1, len(keep) - 1])
    return 1.0 / mu[0]


def test_euler_load_is_pi2_ei_over_l2_and_is_the_rigid_shear_limit():
    assert euler_buckling_load(2.0, 3.0) == pytest.approx(math.pi**2 * 3 / 4)
    pe = euler_buckling_load(2.0, 3.0)
    assert engesser_buckling_load(2.0, 3.0, 1e12) == pytest.approx(pe, rel=1e-10)
    assert haringx_buckling_load(2.0, 3.0, 1e12) == pytest.approx(pe, rel=1e-10)


@pytest.mark.parametrize("kinematics, formula", [("corotational", engesser_buckling_load),
                                                 ("reissner", haringx_buckling_load)])
def test_shear_corrected_buckling_loads_match_a_fine_timoshenko_column(kinematics, formula):
    ei, shear, length = 1.0, 10.0, 1.0
    numeric = _column_buckling_load(400, ei, shear, length, kinematics)
    assert numeric == pytest.approx(formula(length, ei, shear), rel=2e-4)


def test_haringx_exceeds_engesser_and_both_agree_to_first_order_in_the_shear_compliance():
    pe = euler_buckling_load(1.0, 1.0)
    for shear in (0.5, 10.0, 1e3):
        assert haringx_buckling_load(1.0, 1.0, shear) > engesser_buckling_load(1.0, 1.0, shear)
    shear = 1e6
    first_order = pe * (1 - pe / shear)
    for f in (engesser_buckling_load, haringx_buckling_load):
        assert f(1.0, 1.0, shear) == pytest.approx(first_order, rel=1e-9)
    # Haringx's load solves P (1 + P/k_sGA) = P_E
    p = haringx_buckling_load(1.0, 1.0, 0.5)
    assert p * (1 + p / 0.5) == pytest.approx(pe, rel=1e-13)
