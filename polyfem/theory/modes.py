"""Normal modes of a small-deflection filament (THEORY.md section 1).

The transverse deflection y(s, t) of an overdamped Euler-Bernoulli (EB)
filament obeys ``zeta dy/dt = -kappa d^4y/ds^4 + f``.  Its bending modes are
the eigenfunctions of d^4/ds^4 with the boundary conditions of each end:

==========  ===================================  ============================
boundary    conditions                           characteristic equation
==========  ===================================  ============================
"hinged"    y = y'' = 0 at s = 0 and s = L       sin(qL) = 0, qL = n pi
"free"      y'' = y''' = 0 at both ends          cos(qL) cosh(qL) = 1
"grafted"   y = y' = 0 at s = 0,                 cos(qL) cosh(qL) = -1
            y'' = y''' = 0 at s = L
==========  ===================================  ============================

Mode amplitudes are independent Ornstein-Uhlenbeck processes with variance
kBT/(kappa q_n^4) and relaxation time tau_n = zeta/(kappa q_n^4).

Units: lengths in um, wavenumbers in 1/um, stiffness in pN um^2, drag per
length in pN s/um^2, times in s.  Modes are numbered from n = 1 (the two
rigid-body modes of a free filament are not bending modes and are excluded).
"""
from __future__ import annotations

import functools
import math

import numpy as np
from scipy.optimize import brentq

from polyfem.errors import ParameterError, check_choice, check_integer, check_real

__all__ = [
    "BOUNDARIES",
    "wavenumbers",
    "paper_wavenumber",
    "mode_shape",
    "relaxation_time",
    "longest_relaxation_time",
]

#: Boundary conditions understood by the theory package.
BOUNDARIES = ("free", "hinged", "grafted")

#: Largest number of modes that :func:`wavenumbers` will compute.
MAX_MODES = 100000

#: The seed paper's q1 L for each boundary (its Eq. for tau_c): hinged and
#: free are swapped with respect to the exact values (THEORY.md section 8.1).
_PAPER_Q1L = {"hinged": 1.5 * math.pi, "free": math.pi, "grafted": 1.875}


def _check_boundary(boundary):
    return check_choice("boundary", boundary, BOUNDARIES)


def _char_free(x):
    # cos x cosh x = 1 divided by cosh x: bounded for every x.
    return math.cos(x) - 1.0 / math.cosh(x) if x < 700.0 else math.cos(x)


def _char_grafted(x):
    # cos x cosh x = -1 divided by cosh x.
    return math.cos(x) + 1.0 / math.cosh(x) if x < 700.0 else math.cos(x)


@functools.lru_cache(maxsize=None)
def _dimensionless_root(boundary: str, k: int) -> float:
    """q_k L of bending mode k >= 1 (cached, dimensionless)."""
    if boundary == "hinged":
        return k * math.pi
    if boundary == "free":
        # The k-th non-zero root lies in (k pi, (k+1) pi), near (k + 1/2) pi.
        a, b, f = k * math.pi, (k + 1) * math.pi, _char_free
    else:
        # The k-th root lies in ((k-1) pi, k pi), near (k - 1/2) pi.
        a, b, f = (k - 1) * math.pi, k * math.pi, _char_grafted
    return brentq(f, a, b, xtol=1e-15, rtol=1e-15, maxiter=200)


def _dimensionless_roots(boundary: str, n_modes: int) -> np.ndarray:
    """q_n L for n = 1..n_modes (dimensionless)."""
    return np.array([_dimensionless_root(boundary, k) for k in range(1, n_modes + 1)])


def wavenumbers(boundary, n_modes, length):
    """Exact bending wavenumbers q_1 .. q_n of an Euler-Bernoulli filament.

    Parameters
    ----------
    boundary : {"free", "hinged", "grafted"}
        End conditions (see the module docstring).
    n_modes : int
        Number of bending modes, in [1, 100000].
    length : float
        Contour length L, um.

    Returns
    -------
    numpy.ndarray, shape (n_modes,)
        q_n in 1/um.  Hinged: n pi / L.  Free: the non-zero roots of
        cos(qL) cosh(qL) = 1 (qL = 4.730041, 7.853205, ...).  Grafted: the
        roots of cos(qL) cosh(qL) = -1 (qL = 1.875104, 4.694091, ...).
        The equations are solved in the bounded form cos x = +-1/cosh x with
        Brent's method to an absolute accuracy of about 1e-13 in qL
        (THEORY.md section 1).

    Examples
    --------
    >>> wavenumbers("free", 2, 1.0).round(6)
    array([4.730041, 7.853205])
    >>> wavenumbers("grafted", 1, 2.0).round(6)
    array([0.937552])
    >>> wavenumbers("hinged", 2, 1.0) / np.pi
    array([1., 2.])
    """
    boundary = _check_boundary(boundary)
    n_modes = check_integer("n_modes", n_modes, low=1, high=MAX_MODES)
    length = check_real("length", length, low=0, low_open=True, unit="um")
    return _dimensionless_roots(boundary, n_modes) / length


def paper_wavenumber(boundary, length):
    """The seed paper's choice of the lowest wavenumber q1* (not the exact one).

    The paper uses q1* = 1.5 pi/L for hinged ends, pi/L for free ends and
    1.875/L for a grafted filament.  The hinged and free values are swapped
    with respect to the exact lowest modes (pi/L hinged, 4.730/L free,
    THEORY.md sections 1 and 8.1); the grafted value is the rounded exact
    root.  Use this only to reproduce the paper's time axis t/tau_c.

    Parameters
    ----------
    boundary : {"free", "hinged", "grafted"}
    length : float
        Contour length L, um.

    Returns
    -------
    float
        q1* in 1/um.

    Examples
    --------
    >>> round(paper_wavenumber("hinged", 1.0) / np.pi, 12)
    1.5
    >>> paper_wavenumber("grafted", 2.0)
    0.9375
    """
    boundary = _check_boundary(boundary)
    length = check_real("length", length, low=0, low_open=True, unit="um")
    return _PAPER_Q1L[boundary] / length


def _check_mode_index(n):
    return check_integer("n", n, low=1, high=MAX_MODES)


def mode_shape(boundary, n, s, length, derivative=0):
    """Orthonormal bending eigenfunction phi_n(s) or one of its derivatives.

    The eigenfunctions satisfy phi'''' = q_n^4 phi, the end conditions of
    ``boundary`` and int_0^L phi_n phi_m ds = delta_nm (THEORY.md section 1):

    - hinged: phi_n = sqrt(2/L) sin(n pi s/L);
    - free: phi_n = L^-1/2 [cosh qs + cos qs - sigma_n (sinh qs + sin qs)],
      sigma_n = (cosh qL - cos qL)/(sinh qL - sin qL);
    - grafted: phi_n = L^-1/2 [cosh qs - cos qs - sigma_n (sinh qs - sin qs)],
      sigma_n = (cosh qL + cos qL)/(sinh qL + sin qL).

    The hyperbolic part is evaluated as c1 e^{qs} + c2 e^{-qs} with
    c1 e^{qs} = (1 - sigma)/2 e^{qs} rewritten in terms of e^{q(s-L)}, so the
    cancellation of cosh - sigma sinh never happens and high modes (n of
    several hundred) keep full relative accuracy.  Signs: phi_n(0) = 2/sqrt(L)
    (free), phi_n(L) = (-1)^(n+1) 2/sqrt(L) (free and grafted).

    Parameters
    ----------
    boundary : {"free", "hinged", "grafted"}
    n : int
        Mode number, n >= 1 (bending modes only).
    s : float or array_like
        Arc length(s) in [0, L], um.
    length : float
        Contour length L, um.
    derivative : int, optional
        Order of the derivative d^k phi/ds^k to return, 0..4 (default 0).

    Returns
    -------
    numpy.ndarray
        Same shape as ``s``; units um^(-1/2 - derivative).

    Examples
    --------
    >>> float(mode_shape("free", 1, 0.0, 4.0))
    1.0
    >>> float(mode_shape("grafted", 2, 4.0, 4.0)).__round__(12)
    -1.0
    >>> float(mode_shape("hinged", 1, 1.0, 2.0) ** 2)
    1.0
    """
    boundary = _check_boundary(boundary)
    n = _check_mode_index(n)
    length = check_real("length", length, low=0, low_open=True, unit="um")
    derivative = check_integer("derivative", derivative, low=0, high=4)
    s = np.asarray(s, dtype=float)
    if np.any(s < -1e-12 * length) or np.any(s > length * (1 + 1e-12)):
        raise ParameterError(f"s must lie in [0, {length:g}] um (the contour); got values outside")
    X = _dimensionless_root(boundary, n)
    q = X / length
    x = q * s
    scale = q**derivative / math.sqrt(length)
    k = derivative
    if boundary == "hinged":
        # d^k sin(x) = sin(x + k pi/2)
        return math.sqrt(2.0) * scale * np.sin(x + k * math.pi / 2)
    sx, cx = math.sin(X), math.cos(X)
    emX = math.exp(-X)
    if boundary == "free":
        one_minus_sigma_num = cx - sx - emX          # (1 - sigma) (sinh X - sin X)
        denom = 1.0 - emX * emX - 2.0 * emX * sx     # 2 (sinh X - sin X) e^-X
        trig_sign = 1.0
    else:
        one_minus_sigma_num = sx - cx - emX          # (1 - sigma) (sinh X + sin X)
        denom = 1.0 - emX * emX + 2.0 * emX * sx     # 2 (sinh X + sin X) e^-X
        trig_sign = -1.0
    # (1 - sigma) = 2 e^-X num / denom ; sigma = 1 - that.
    one_minus_sigma = 2.0 * emX * one_minus_sigma_num / denom
    sigma = 1.0 - one_minus_sigma
    c2 = 0.5 * (1.0 + sigma)
    # c1 e^{x} = (1 - sigma)/2 e^{x} = num e^{x - X} / denom, stable for x <= X
    grow = one_minus_sigma_num * np.exp(x - X) / denom
    decay = c2 * np.exp(-x)
    hyper = grow + (-1.0) ** k * decay
    # trig part: trig_sign * (cos x - sigma sin x), k-th derivative
    trig = trig_sign * (np.cos(x + k * math.pi / 2) - sigma * np.sin(x + k * math.pi / 2))
    return scale * (hyper + trig)


def _check_mechanics(length, bending_stiffness, drag_coefficient):
    length = check_real("length", length, low=0, low_open=True, unit="um")
    bending_stiffness = check_real("bending_stiffness", bending_stiffness, low=0,
                                   low_open=True, unit="pN um^2")
    drag_coefficient = check_real("drag_coefficient", drag_coefficient, low=0,
                                  low_open=True, unit="pN s/um^2")
    return length, bending_stiffness, drag_coefficient


def _timoshenko_exponents(lam, shear):
    """alpha, beta of y'''' + a y'' - lam y = 0 with a = lam/shear (L = kappa = 1)."""
    a = lam / shear
    root = np.sqrt(a * a + 4.0 * lam)
    # alpha^2 = (root - a)/2, written without cancellation for large a
    alpha = np.sqrt(2.0 * lam / (root + a))
    beta = np.sqrt(0.5 * (root + a))
    return alpha, beta


def _timoshenko_basis(alpha, beta, s, k):
    """k-th derivatives of e^{alpha(s-1)}, e^{-alpha s}, cos(beta s), sin(beta s)."""
    alpha, beta, s = np.broadcast_arrays(alpha, beta, s)
    return np.stack([alpha**k * np.exp(alpha * (s - 1.0)),
                     (-alpha) ** k * np.exp(-alpha * s),
                     beta**k * np.cos(beta * s + k * math.pi / 2),
                     beta**k * np.sin(beta * s + k * math.pi / 2)], axis=-1)


def _timoshenko_conditions(boundary, lam, shear):
    """End conditions (rows) applied to the basis (columns): shape lam.shape + (4, 4).

    Each column is scaled to unit norm; positive scalings keep the sign of the
    determinant, and the scales are returned to recover the mode shape.
    """
    alpha, beta = _timoshenko_exponents(lam, shear)
    a = (lam / shear)[..., None]

    def at(s):
        d = [_timoshenko_basis(alpha, beta, s, k) for k in range(4)]
        return {"y": d[0],
                "psi": (1.0 + a / shear) * d[1] + d[3] / shear,
                "moment": d[2] + a * d[0],
                "shear": d[3] + a * d[1]}

    start, end = at(0.0), at(1.0)
    if boundary == "grafted":
        rows = [start["y"], start["psi"], end["moment"], end["shear"]]
    else:
        rows = [start["moment"], start["shear"], end["moment"], end["shear"]]
    m = np.stack(rows, axis=-2)
    scale = np.linalg.norm(m, axis=-2, keepdims=True)
    return m / scale, scale[..., 0, :]


@functools.lru_cache(maxsize=32)
def _timoshenko_modes(boundary: str, n_modes: int, shear: float):
    """Quasi-static-rotation Timoshenko modes at L = kappa = 1, shear = k_sGA L^2/kappa.

    Returns (lam_n = zeta L^4/(kappa tau_n), L phi_n(L)^2) for n = 1..n_modes,
    phi_n normalised in L2.  The eigenvalues lie below the Euler-Bernoulli
    ones (shear only adds compliance); they are bracketed on a logarithmic
    grid of ratio e^0.001 and refined with Brent's method.
    """
    if boundary == "hinged":
        q2 = (np.arange(1, n_modes + 1) * math.pi) ** 2
        return q2 * q2 / (1.0 + q2 / shear), np.zeros(n_modes)
    eb = _dimensionless_roots(boundary, n_modes) ** 4
    low = 0.1 * eb[0] / (1.0 + math.sqrt(eb[0]) / shear)
    grid = np.exp(np.arange(math.log(low), math.log(1.05 * eb[-1]), 1e-3))
    det = np.linalg.det(_timoshenko_conditions(boundary, grid, shear)[0])
    change = np.nonzero(np.sign(det[:-1]) != np.sign(det[1:]))[0][:n_modes]
    if len(change) < n_modes:
        raise RuntimeError(f"found {len(change)} of {n_modes} Timoshenko modes")

    def det_at(lam):
        return float(np.linalg.det(_timoshenko_conditions(boundary, np.array(lam), shear)[0]))

    lams = np.array([brentq(det_at, grid[i], grid[i + 1], xtol=1e-300, rtol=1e-14)
                     for i in change])
    xg, wg = np.polynomial.legendre.leggauss(16)
    tips = np.empty(n_modes)
    for i, lam in enumerate(lams):
        alpha, beta = _timoshenko_exponents(lam, shear)
        m, scale = _timoshenko_conditions(boundary, np.array(lam), shear)
        coeff = np.linalg.svd(m)[2][-1] / scale       # null vector, unscaled basis
        panels = max(8, int(3 * beta / math.pi) + 1)
        edges = np.linspace(0.0, 1.0, panels + 1)
        half = 0.5 * np.diff(edges)
        s = (edges[:-1, None] + half[:, None] * (xg + 1.0)).ravel()
        w = (half[:, None] * wg).ravel()
        y = _timoshenko_basis(alpha, beta, s, 0) @ coeff
        tip = _timoshenko_basis(alpha, beta, 1.0, 0) @ coeff
        tips[i] = tip * tip / np.sum(w * y * y)
    return lams, tips


def relaxation_time(boundary, n, length, bending_stiffness, drag_coefficient,
                    shear_stiffness=None):
    """Relaxation time tau_n of bending mode n, s.

    Euler-Bernoulli: tau_n = zeta / (kappa q_n^4) with the exact q_n of
    :func:`wavenumbers` (THEORY.md section 1).  The amplitude autocorrelation
    decays as exp(-t/tau_n); quantities quadratic in the amplitudes (R, delta)
    decay as exp(-2t/tau_n).

    With ``shear_stiffness`` the filament is a Timoshenko beam with drag on y
    only and the rotation psi quasi-static (THEORY.md section 1, Timoshenko
    correction).  Hinged: the sine modes stay exact and
    tau_n = zeta [1/(kappa q_n^4) + 1/(k_sGA q_n^2)].  Free and grafted (derived
    here): with lam = zeta/tau_n the modes obey
    y'''' + (lam/k_sGA) y'' - (lam/kappa) y = 0, with rotation
    psi = (1 + kappa lam/k_sGA^2) y' + (kappa/k_sGA) y''', bending moment
    kappa (y'' + lam y/k_sGA) and shear force -kappa (y''' + lam y'/k_sGA);
    tau_n follows from the zero of the 4x4 determinant of the end conditions
    (y = psi = 0 at a clamp, moment = shear force = 0 at a free end), found
    numerically to a relative accuracy of about 1e-12.

    Parameters
    ----------
    boundary : {"free", "hinged", "grafted"}
    n : int
        Mode number, n >= 1 (n <= 400 with shear).
    length : float
        Contour length L, um.
    bending_stiffness : float
        kappa = EI, pN um^2.
    drag_coefficient : float
        Transverse drag per unit length zeta, pN s/um^2.
    shear_stiffness : float, optional
        k_s G A, pN.

    Returns
    -------
    float
        tau_n in s.

    Examples
    --------
    >>> tau = relaxation_time("hinged", 1, 1.0, 1.0, 1.0)
    >>> round(tau * np.pi**4, 12)
    1.0
    >>> round(relaxation_time("hinged", 1, 1.0, 1.0, 1.0, shear_stiffness=np.pi**2) / tau, 12)
    2.0
    >>> stiff = relaxation_time("grafted", 2, 1.0, 1.0, 1.0, shear_stiffness=1e9)
    >>> round(stiff / relaxation_time("grafted", 2, 1.0, 1.0, 1.0), 6)
    1.0
    """
    boundary = _check_boundary(boundary)
    n = _check_mode_index(n)
    length, kappa, zeta = _check_mechanics(length, bending_stiffness, drag_coefficient)
    if shear_stiffness is None:
        q = wavenumbers(boundary, n, length)[-1]
        return float(zeta / (kappa * q**4))
    shear = check_real("shear_stiffness", shear_stiffness, low=0, low_open=True, unit="pN")
    n = check_integer("n", n, low=1, high=400)
    lam = _timoshenko_modes(boundary, n, shear * length**2 / kappa)[0][-1]
    return float(zeta * length**4 / (kappa * lam))


def longest_relaxation_time(boundary, length, bending_stiffness, drag_coefficient,
                            shear_stiffness=None, convention="exact"):
    """Relaxation time of the lowest bending mode, s.

    Parameters
    ----------
    boundary : {"free", "hinged", "grafted"}
    length : float
        Contour length L, um.
    bending_stiffness : float
        kappa = EI, pN um^2.
    drag_coefficient : float
        Drag per unit length zeta, pN s/um^2.
    shear_stiffness : float, optional
        k_s G A, pN; only with ``convention="exact"`` (quasi-static Timoshenko
        modes, see :func:`relaxation_time`).
    convention : {"exact", "paper"}
        "exact": tau_1 = zeta/(kappa q_1^4) with the exact q_1 (THEORY.md
        section 1).  "paper": the seed paper's tau_c = zeta/(kappa q1*^4) with
        q1* from :func:`paper_wavenumber` (5.06x too short for hinged ends,
        5.14x too long for free ends).

    Returns
    -------
    float
        The relaxation time in s.

    Examples
    --------
    >>> exact = longest_relaxation_time("hinged", 1.0, 1.0, 1.0)
    >>> paper = longest_relaxation_time("hinged", 1.0, 1.0, 1.0, convention="paper")
    >>> round(exact / paper, 4)
    5.0625
    """
    convention = check_choice("convention", convention, ("exact", "paper"))
    if convention == "exact":
        return relaxation_time(boundary, 1, length, bending_stiffness, drag_coefficient,
                               shear_stiffness=shear_stiffness)
    if shear_stiffness is not None:
        raise ParameterError("shear_stiffness must be None with convention 'paper' "
                             "(the paper's tau_c is the Euler-Bernoulli formula)")
    length, kappa, zeta = _check_mechanics(length, bending_stiffness, drag_coefficient)
    return float(zeta / (kappa * paper_wavenumber(boundary, length) ** 4))
