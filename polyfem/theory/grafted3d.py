"""Grafted 3-D filament in the linear (stiff, small-deflection) regime: tip MSDs.

The oracle of the 3-D dynamics (docs/model3d.md section 8). A rod clamped at s = 0
along +x with section stiffnesses EI2 (bending about E2, deflection along z), EI3
(bending about E3, deflection along y, the 2-D I), torsional stiffness GJ, translational
drag zeta_t per length and spin drag zeta_r per length. To first order in the
deflections the three fields decouple:

    zeta_t dy/dt   = -EI3 y''''   + noise      (the 2-D grafted filament, EI = EI3)
    zeta_t dz/dt   = -EI2 z''''   + noise      (the 2-D grafted filament, EI = EI2)
    zeta_r dphi/dt =  GJ phi''     + noise      (torsion: a diffusion equation)

with phi(0) = 0, phi'(L) = 0 for the twist (clamped-free). Coupling between twist and
bending is of second order in the deflections (geometric nonlinearity), negligible for
L/lp -> 0. The tip MSDs are the mode sums

    <[y(L,t) - y(L,0)]^2> = 2 kT sum_n phi_n(L)^2/lam_n (1 - exp(-lam_n t/zeta_t))
    <[phi(L,t) - phi(L,0)]^2> = (4 kT L/GJ) sum_{n>=0} (1 - exp(-t/tau_n))/((n + 1/2) pi)^2,
    tau_n = zeta_r/(GJ k_n^2),  k_n = (n + 1/2) pi/L,

whose plateaus are twice kT x the static compliance: 2 kT [L^3/(3 EI) + L/(k GA)] and
2 kT L/(G J). Imports nothing of the simulator.

Units: um, s, pN; EI in pN um^2, GJ in pN um^2, k GA in pN, zeta_t in pN s/um^2,
zeta_r in pN s, kT in pN um; angles in rad.
"""
from __future__ import annotations

import math

import numpy as np

from polyfem.errors import ParameterError, check_integer, check_real
from polyfem.theory.grafted import tip_msd

__all__ = ["twist_relaxation_time", "twist_msd", "tip_msd_3d"]


def _positive(name, value, unit):
    return check_real(name, value, low=0, low_open=True, unit=unit)


def _lags(t):
    t = np.asarray(t, dtype=float)
    if np.any(t < 0) or not np.all(np.isfinite(t)):
        raise ParameterError("t must be finite and >= 0 s")
    return t


def twist_relaxation_time(length, torsional_stiffness, rotational_drag):
    """Longest relaxation time of the twist of a clamped-free rod, s.

    tau_0 = zeta_r/(GJ k_0^2) = 4 zeta_r L^2/(pi^2 GJ), k_0 = pi/(2L)
    (docs/model3d.md section 8).

    Parameters
    ----------
    length : float
        L, um.
    torsional_stiffness : float
        GJ, pN um^2.
    rotational_drag : float
        zeta_r, spin drag per length, pN s (4 pi eta r^2 for a cylinder of radius r).

    Examples
    --------
    >>> round(twist_relaxation_time(1.0, 4.0, math.pi ** 2), 12)
    1.0
    """
    length = _positive("length", length, "um")
    gj = _positive("torsional_stiffness", torsional_stiffness, "pN um^2")
    zeta_r = _positive("rotational_drag", rotational_drag, "pN s")
    return 4.0 * zeta_r * length ** 2 / (math.pi ** 2 * gj)


def twist_msd(t, length, torsional_stiffness, rotational_drag, kT, n_modes=2000):
    """Tip twist MSD <[phi(L, t) - phi(L, 0)]^2> of a grafted (clamped-free) rod, rad^2.

    The torsion of the rod obeys zeta_r dphi/dt = GJ phi'' + noise (spin drag zeta_r per
    length, torsional stiffness GJ), phi(0) = 0, phi'(L) = 0. The normal modes are
    sqrt(2/L) sin(k_n s), k_n = (n + 1/2) pi/L, n = 0, 1, ..., with relaxation times
    tau_n = zeta_r/(GJ k_n^2), each of stationary variance kT/(GJ k_n^2), so

        MSD(t) = (4 kT L/GJ) sum_{n>=0} (1 - exp(-t/tau_n))/((n + 1/2) pi)^2

    (docs/model3d.md section 8). The first ``n_modes`` terms are summed; the rest by the
    midpoint rule with its Euler-Maclaurin correction, sum_{n>=M} f(n + 1/2) =
    int_M^inf f(x) dx + f'(M)/24 + O(M^-5), f(x) = (1 - exp(-a x^2))/x^2,
    a = pi^2 GJ t/(zeta_r L^2), whose integral is
    (1 - exp(-a M^2))/M + sqrt(pi a) erfc(sqrt(a) M).
    Limits: the plateau 2 kT L/(G J) (twice kT x the torsional compliance) for
    t >> tau_0, and 4 kT sqrt(t/(pi GJ zeta_r)) (a free end of a diffusing field) for
    t << tau_0.

    Parameters
    ----------
    t : float or array_like
        Lag time(s) >= 0, s.
    length : float
        L, um.
    torsional_stiffness : float
        GJ, pN um^2.
    rotational_drag : float
        zeta_r, pN s (per length).
    kT : float
        pN um.
    n_modes : int, optional
        Terms summed explicitly (default 2000).

    Returns
    -------
    numpy.ndarray
        Same shape as ``t``, rad^2.

    Examples
    --------
    >>> float(twist_msd(1e9, 1.0, 2.0, 1.0, 1.0).round(12))   # 2 kT L/GJ
    1.0
    >>> t = 1e-6   # short times: 4 kT sqrt(t/(pi GJ zeta_r))
    >>> round(float(twist_msd(t, 1.0, 2.0, 1.0, 1.0)) / (4 * math.sqrt(t / (2 * math.pi))), 6)
    1.0
    """
    from scipy.special import erfc

    t = _lags(t)
    length = _positive("length", length, "um")
    gj = _positive("torsional_stiffness", torsional_stiffness, "pN um^2")
    zeta_r = _positive("rotational_drag", rotational_drag, "pN s")
    kT = _positive("kT", kT, "pN um")
    m = check_integer("n_modes", n_modes, low=1, high=10 ** 7)
    x = np.arange(m) + 0.5
    a = np.ravel(t) * math.pi ** 2 * gj / (zeta_r * length ** 2)    # t/tau_n = a x^2
    kept = -np.expm1(-np.multiply.outer(a, x ** 2)) @ (1.0 / x ** 2)
    decayed = -np.expm1(-a * m * m)
    tail = decayed / m + np.sqrt(math.pi * a) * erfc(np.sqrt(a) * m)
    tail += (-2.0 * decayed / m ** 3 + 2.0 * a * np.exp(-a * m * m) / m) / 24.0   # f'(M)/24
    out = 4.0 * kT * length / (gj * math.pi ** 2) * (kept + tail)
    return out.reshape(t.shape)


def tip_msd_3d(t, length, bending_stiffnesses, torsional_stiffness, translational_drag,
               rotational_drag, kT, shear_stiffnesses=None, n_modes=100):
    """Tip MSDs of a grafted 3-D rod in the linear regime: y, z and the twist.

    y and z are the 2-D grafted mode sums (:func:`polyfem.theory.grafted.tip_msd`,
    THEORY.md section 3.1) with EI3 (and k2 G A) for y and EI2 (and k3 G A) for z, the
    twist :func:`twist_msd` (docs/model3d.md section 8). Valid for small deflections
    (L/lp << 1; the exact chain's variances lie below the linear ones by about L/lp).

    Parameters
    ----------
    t : float or array_like
        Lag time(s) >= 0, s.
    length : float
        L, um.
    bending_stiffnesses : (float, float)
        (EI2, EI3), pN um^2: about the section axes E2 (deflection along z) and E3
        (deflection along y).
    torsional_stiffness : float
        GJ, pN um^2.
    translational_drag : float
        zeta_t per length, pN s/um^2 (isotropic).
    rotational_drag : float
        zeta_r, spin drag per length, pN s.
    kT : float
        pN um.
    shear_stiffnesses : (float, float), optional
        (k2 G A, k3 G A), pN: shear along E2 (y) and E3 (z); None: Euler-Bernoulli.
        With shear the quasi-static Timoshenko modes (no drag on the section rotations).
    n_modes : int, optional
        Bending modes summed explicitly (the rest enter exactly once relaxed).

    Returns
    -------
    dict
        ``y``, ``z`` (um^2) and ``twist`` (rad^2), arrays of the shape of ``t``.

    Examples
    --------
    >>> m = tip_msd_3d(1e9, 1.0, (1.0, 4.0), 2.0, 1.0, 1.0, 1.0)
    >>> [round(float(m[k]), 12) for k in ("y", "z", "twist")]   # 2 kT L^3/(3 EI), 2 kT L/GJ
    [0.166666666667, 0.666666666667, 1.0]
    """
    ei2, ei3 = (float(v) for v in bending_stiffnesses)
    k2, k3 = (None, None) if shear_stiffnesses is None else (float(v) for v in shear_stiffnesses)
    return {"y": tip_msd(t, length, ei3, translational_drag, kT, n_modes=n_modes,
                         shear_stiffness=k2),
            "z": tip_msd(t, length, ei2, translational_drag, kT, n_modes=n_modes,
                         shear_stiffness=k3),
            "twist": twist_msd(t, length, torsional_stiffness, rotational_drag, kT)}
