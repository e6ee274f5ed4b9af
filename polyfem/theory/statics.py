"""Closed-form static beam solutions for checking a static (nonlinear) solver.

Conventions: a cantilever is clamped at the origin with its undeformed axis
along +x; loads act at the tip s = L.  Positions in um, rotations in rad
(counter-clockwise positive), forces in pN, moments in pN um, EI in
pN um^2, k_s G A in pN.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.optimize import brentq
from scipy.special import ellipeinc, ellipkinc

from polyfem.errors import ParameterError, check_real
from polyfem.theory.grafted import linear_element_factor

__all__ = [
    "TipPose",
    "cantilever_tip_deflection",
    "arc_under_tip_moment",
    "elastica_tip_under_transverse_force",
    "euler_buckling_load",
    "engesser_buckling_load",
    "haringx_buckling_load",
]


class TipPose(NamedTuple):
    """Deformed tip of a cantilever clamped at the origin along +x.

    Attributes
    ----------
    x, y : float
        Tip position, um (undeformed: (L, 0)).
    rotation : float
        Tip rotation (tangent angle), rad.
    """

    x: float
    y: float
    rotation: float


def _length(length):
    return check_real("length", length, low=0, low_open=True, unit="um")


def _ei(bending_stiffness):
    return check_real("bending_stiffness", bending_stiffness, low=0, low_open=True,
                      unit="pN um^2")


def cantilever_tip_deflection(force, length, bending_stiffness, shear_stiffness=None,
                              elements=None):
    """Small-deflection tip deflection of a cantilever under a transverse tip force, um.

    v = P [L^3/(3 EI) + L/(k_s G A)] (Timoshenko; THEORY.md section 3.1).
    With ``elements`` = N linear one-point Timoshenko elements the bending
    term is multiplied by 1 - 1/(4 N^2), the exact FE compliance.

    Parameters
    ----------
    force : float
        Transverse tip force P, pN (sign gives the direction).
    length : float
        L, um.
    bending_stiffness : float
        EI, pN um^2.
    shear_stiffness : float, optional
        k_s G A, pN (None: Euler-Bernoulli).
    elements : int, optional
        Number of linear one-point elements (None: continuum).

    Returns
    -------
    float
        Tip deflection, um.

    Examples
    --------
    >>> cantilever_tip_deflection(3.0, 1.0, 1.0)
    1.0
    >>> round(cantilever_tip_deflection(3.0, 1.0, 1.0, shear_stiffness=3.0, elements=1), 12)
    1.75
    """
    p = check_real("force", force, unit="pN")
    length = _length(length)
    ei = _ei(bending_stiffness)
    factor = 1.0 if elements is None else linear_element_factor(elements)
    compliance = factor * length**3 / (3.0 * ei)
    if shear_stiffness is not None:
        compliance += length / check_real("shear_stiffness", shear_stiffness, low=0,
                                          low_open=True, unit="pN")
    return p * compliance


def arc_under_tip_moment(moment, length, bending_stiffness):
    """Exact tip pose of a cantilever bent into a circular arc by a tip moment M.

    Constant curvature M/EI (radius rho = EI/M), tip angle phi = M L/EI:
    x = rho sin(phi), y = rho (1 - cos(phi)).  Exact for any rotation for a
    geometrically exact (Reissner) beam: a pure end moment leaves the axial
    and shear forces zero, so neither stretch nor shear appears.

    Parameters
    ----------
    moment : float
        Tip moment M, pN um (positive bends toward +y).
    length : float
        L, um.
    bending_stiffness : float
        EI, pN um^2.

    Returns
    -------
    TipPose

    Examples
    --------
    >>> pose = arc_under_tip_moment(2 * math.pi, 1.0, 1.0)   # a full circle
    >>> [round(v, 12) + 0.0 for v in pose]
    [0.0, 0.0, 6.28318530718]
    """
    m = check_real("moment", moment, unit="pN um")
    length = _length(length)
    ei = _ei(bending_stiffness)
    phi = m * length / ei
    if abs(phi) < 1e-8:
        # series of L sin(phi)/phi and L (1 - cos phi)/phi
        return TipPose(length * (1.0 - phi * phi / 6.0), length * phi / 2.0, phi)
    return TipPose(length * math.sin(phi) / phi,
                   length * 2.0 * math.sin(0.5 * phi) ** 2 / phi, phi)


def elastica_tip_under_transverse_force(force, length, bending_stiffness):
    """Exact tip pose of an inextensible, unshearable cantilever under a dead transverse tip force.

    The elastica theta'' = -(P/EI) cos(theta), theta(0) = 0, theta'(L) = 0
    (force P along +y, fixed in direction).  With alpha = P/EI, the first
    integral theta'^2/2 = alpha (sin theta_L - sin theta) and the substitution
    1 + sin(theta) = 2 k^2 sin^2(phi), k^2 = (1 + sin theta_L)/2, give
    (Bisshopp & Drucker 1945, Q. Appl. Math. 3:272):

    - sqrt(alpha) L = K(k) - F(phi_0, k), sin(phi_0) = 1/(k sqrt 2), solved for k;
    - sin(theta_L) = 2 k^2 - 1;
    - x_L = sqrt(2 sin(theta_L)/alpha);
    - y_L = [K(k) - F(phi_0, k) - 2 (E(k) - E(phi_0, k))]/sqrt(alpha),

    with F, E the incomplete elliptic integrals (scipy's parameter m = k^2).
    For small loads y_L -> P L^3/(3 EI).

    Parameters
    ----------
    force : float
        Tip force P, pN (the sign gives the direction along y).
    length : float
        L, um.
    bending_stiffness : float
        EI, pN um^2.

    Returns
    -------
    TipPose
        x, y in um, rotation theta_L in rad, in [0, pi/2) for P >= 0.
        |P| L^2/EI must not exceed 100 (theta_L is then within 2e-4 of pi/2).

    Examples
    --------
    >>> pose = elastica_tip_under_transverse_force(1e-6, 1.0, 1.0)
    >>> round(pose.y / 1e-6 * 3, 9), round(pose.rotation / 1e-6 * 2, 9)
    (1.0, 1.0)
    """
    p = check_real("force", force, unit="pN")
    length = _length(length)
    ei = _ei(bending_stiffness)
    load = abs(p) * length**2 / ei          # P L^2 / EI
    if load > 100.0:
        # beyond this 1 - k^2 < 1e-8 and the elliptic parameter loses digits
        raise ParameterError(f"force must give |P| L^2/EI in [0, 100]; got {load:g}")
    sign = 1.0 if p >= 0 else -1.0
    if load == 0.0:
        return TipPose(length, 0.0, 0.0)
    target = math.sqrt(load)
    # Unknown mu = k^2 - 1/2 in (0, 1/2): sin(theta_L) = 2 mu, and
    # phi_0 = atan2(1/sqrt 2, sqrt mu) without the cancellation of asin near 1.
    mu = brentq(lambda mu_: _elastica_integrals(mu_)[0] - target, 1e-300, 0.5 - 1e-17,
                xtol=1e-300, rtol=1e-15, maxiter=500)
    reduced_y = _elastica_integrals(mu)[1]
    sqrt_alpha = target / length
    sin_tip = 2.0 * mu
    x = math.sqrt(2.0 * sin_tip) / sqrt_alpha
    return TipPose(x, sign * reduced_y / sqrt_alpha, sign * math.asin(sin_tip))


_GAUSS_NODES, _GAUSS_WEIGHTS = np.polynomial.legendre.leggauss(40)


def _elastica_integrals(mu):
    """sqrt(alpha) L and sqrt(alpha) y_L of the elastica for k^2 = 1/2 + mu.

    sqrt(alpha) L = int_{phi_0}^{pi/2} dphi / D = K(k) - F(phi_0, k) and
    sqrt(alpha) y_L = int (2 k^2 sin^2 phi - 1) / D dphi
    = K - F(phi_0) - 2 (E - E(phi_0)), D = sqrt(1 - k^2 sin^2 phi).  For
    k^2 < 3/4 (D^2 >= 1/4, |P| L^2/EI < about 1.8) the same integrals are
    taken by 40-point Gauss-Legendre quadrature, with
    2 k^2 sin^2 phi - 1 = 2 k^2 sin(phi - phi_0) sin(phi + phi_0): this avoids
    the cancellation of the closed form for small loads.
    """
    m = 0.5 + mu
    phi0 = math.atan2(math.sqrt(0.5), math.sqrt(mu))
    if m >= 0.75:
        length = float(ellipkinc(math.pi / 2, m) - ellipkinc(phi0, m))
        e_part = float(ellipeinc(math.pi / 2, m) - ellipeinc(phi0, m))
        return length, length - 2.0 * e_part
    half = 0.5 * (math.pi / 2 - phi0)
    phi = phi0 + half * (_GAUSS_NODES + 1.0)
    d = np.sqrt(1.0 - m * np.sin(phi) ** 2)
    length = half * float(np.sum(_GAUSS_WEIGHTS / d))
    y = half * float(np.sum(_GAUSS_WEIGHTS * 2.0 * m * np.sin(phi - phi0) * np.sin(phi + phi0) / d))
    return length, y


def euler_buckling_load(length, bending_stiffness):
    """Euler buckling load P_E = pi^2 EI / L^2 of a hinged-hinged column, pN.

    Examples
    --------
    >>> round(euler_buckling_load(math.pi, 2.0), 12)
    2.0
    """
    return math.pi**2 * _ei(bending_stiffness) / _length(length) ** 2


def _shear(shear_stiffness):
    return check_real("shear_stiffness", shear_stiffness, low=0, low_open=True, unit="pN")


def engesser_buckling_load(length, bending_stiffness, shear_stiffness):
    """Engesser's shear-corrected buckling load P_E / (1 + P_E/(k_s G A)), pN.

    Hinged column.  This is what a chord-frame corotational Timoshenko beam
    gives: the axial load works on the chord rotation and the shear strain is
    measured from the chord, so 1/P = 1/P_E + 1/(k_s G A).

    Examples
    --------
    >>> round(engesser_buckling_load(math.pi, 1.0, 1.0), 12)
    0.5
    """
    pe = euler_buckling_load(length, bending_stiffness)
    k = _shear(shear_stiffness)
    return pe / (1.0 + pe / k)


def haringx_buckling_load(length, bending_stiffness, shear_stiffness):
    """Haringx's shear-corrected buckling load k_sGA (sqrt(1 + 4 P_E/k_sGA) - 1)/2, pN.

    Hinged column.  This is what the geometrically exact Reissner beam gives
    (shear measured in the cross-section frame): the critical load solves
    P (1 + P/(k_s G A)) = P_E.  It exceeds Engesser's load; both tend to
    P_E (1 - P_E/k_sGA) for stiff shear.

    Examples
    --------
    >>> round(haringx_buckling_load(math.pi, 2.0, 1.0), 12)
    1.0
    """
    pe = euler_buckling_load(length, bending_stiffness)
    k = _shear(shear_stiffness)
    # k (sqrt(1 + 4x) - 1)/2 = 2 k x / (sqrt(1 + 4x) + 1), without cancellation
    x = pe / k
    return 2.0 * k * x / (math.sqrt(1.0 + 4.0 * x) + 1.0)
