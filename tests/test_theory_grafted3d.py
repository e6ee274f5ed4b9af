"""The linear 3-D tip MSD theory (polyfem.theory.grafted3d; docs/model3d.md section 8):
its plateaus are twice kBT x the static compliances, the twist mode sum equals an
independent fine finite-difference model of the torsion diffusion equation, and its
short-time limit is the free end of a diffusing field."""
import math

import numpy as np
import pytest
from scipy.linalg import eigh_tridiagonal

from polyfem import theory
from polyfem.errors import ParameterError
from polyfem.theory.grafted3d import tip_msd_3d, twist_msd, twist_relaxation_time

L, GJ, ZR, KT = 3.0, 2.5, 0.7, 0.4


def test_plateaus_are_twice_kT_times_the_compliances_of_each_plane_and_of_torsion():
    ei2, ei3, k2, k3, zt = 1.5, 6.0, 40.0, 30.0, 0.2
    m = tip_msd_3d(1e9, L, (ei2, ei3), GJ, zt, ZR, KT, shear_stiffnesses=(k2, k3))
    assert m["y"] == pytest.approx(2 * theory.timoshenko_tip_variance(L, ei3, k2, KT), rel=1e-9)
    assert m["z"] == pytest.approx(2 * theory.timoshenko_tip_variance(L, ei2, k3, KT), rel=1e-9)
    assert m["twist"] == pytest.approx(2 * KT * L / GJ, rel=1e-12)
    # y and z are the 2-D mode sums with their own plane's stiffness at every lag
    t = np.array([1e-3, 0.1, 1.0]) * zt * L ** 4 / ei2
    m = tip_msd_3d(t, L, (ei2, ei3), GJ, zt, ZR, KT)
    np.testing.assert_array_equal(m["y"], theory.tip_msd(t, L, ei3, zt, KT))
    np.testing.assert_array_equal(m["z"], theory.tip_msd(t, L, ei2, zt, KT))


def test_twist_msd_matches_a_fine_finite_difference_torsion_model():
    """zeta_r dphi/dt = GJ phi'', phi(0) = 0, phi'(L) = 0, on 2000 nodes (lumped drag,
    half a cell at the free end): the exact linear response of that model, 2 kT
    sum phi_tip^2/lam (1 - exp(-lam t)), against the mode sum, 1e-4 down to
    1e-3 tau_0 (the FD model converges as its cell^2)."""
    n = 2000
    h = L / n
    # stiffness on nodes 1..n (node 0 clamped): tridiagonal GJ/h [2, -1; ...; -1, 1]
    diag = np.full(n, 2 * GJ / h)
    diag[-1] = GJ / h
    drag = np.full(n, ZR * h)
    drag[-1] *= 0.5
    lam, phi = eigh_tridiagonal(diag / drag, -GJ / h / np.sqrt(drag[1:] * drag[:-1]))
    tip = phi[-1] / math.sqrt(drag[-1])
    tau0 = twist_relaxation_time(L, GJ, ZR)
    t = tau0 * np.array([1e-3, 1e-2, 0.1, 0.3, 1.0, 10.0])
    fd = 2 * KT * ((1 - np.exp(-np.outer(t, lam))) @ (tip ** 2 / lam))
    np.testing.assert_allclose(twist_msd(t, L, GJ, ZR, KT), fd, rtol=1e-4)
    assert tau0 == pytest.approx(ZR / (GJ * (math.pi / (2 * L)) ** 2))
    # mode 0 carries 8/pi^2 of the plateau and relaxes with tau_0
    late = twist_msd(np.array([3.0, 4.0]) * tau0, L, GJ, ZR, KT)
    plateau = 2 * KT * L / GJ
    assert (plateau - late[1]) / (plateau - late[0]) == pytest.approx(math.exp(-1), rel=1e-5)


def test_twist_msd_short_time_limit_and_refusals():
    t = np.array([1e-9, 1e-7]) * twist_relaxation_time(L, GJ, ZR)
    short = 4 * KT * np.sqrt(t / (math.pi * GJ * ZR))
    np.testing.assert_allclose(twist_msd(t, L, GJ, ZR, KT), short, rtol=1e-4)
    assert twist_msd(0.0, L, GJ, ZR, KT) == 0.0
    with pytest.raises(ParameterError, match="t must be finite"):
        twist_msd(-1.0, L, GJ, ZR, KT)
    with pytest.raises(ParameterError, match="torsional_stiffness"):
        twist_msd(1.0, L, 0.0, ZR, KT)
