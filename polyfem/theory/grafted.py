"""Grafted (clamped-free) filament: tip statistics, linear and nonlinear.

Implements THEORY.md section 3 (and the Cowper shear factor of section 4).
The filament is clamped at s = 0 along +x; the tip is r(L) = (x, y).

Linear (small deflection) results rest on one exact statement: for a linear
elastic model in equilibrium the tip variance is kBT times the static tip
compliance (equipartition), whatever the drag or noise model
(THEORY.md section 3.1).  Nonlinear results (any deflection) use that the
tangent angle of a 2-D worm-like chain is exactly a Gaussian random walk
(section 3.3).

Units: um, s, pN; stiffnesses EI in pN um^2, k_s G A and EA in pN; kT in
pN um; persistence length lp = EI/kT in um.
"""
from __future__ import annotations

import math
from fractions import Fraction
from typing import NamedTuple

import numpy as np

from polyfem.errors import ParameterError, check_integer, check_real
from polyfem.theory._series import ExpPolynomial
from polyfem.theory.modes import _dimensionless_roots, _timoshenko_modes

__all__ = [
    "TipMoments",
    "tip_variance",
    "tip_msd",
    "timoshenko_tip_variance",
    "linear_element_factor",
    "effective_persistence_length",
    "abaqus_slenderness_factor",
    "abaqus_effective_persistence_length",
    "cowper_shear_coefficient",
    "tip_deflection_pdf",
    "parallel_width",
    "tip_shortening_mean",
    "tip_shortening_variance",
    "tip_shortening_third_cumulant",
    "tip_shortening_laplace_transform",
    "tip_shortening_pdf",
    "tip_position_pdf",
    "sample_tip_shortening",
    "wlc_tip_moments",
    "reissner_tip_moments",
    "reissner_chain_tip_moments",
    "corotational_chain_tip_moments",
]

_MAX_ELEMENTS = 100000


class TipMoments(NamedTuple):
    """Equilibrium moments of the tip position of a grafted filament.

    Attributes
    ----------
    mean_x : float
        <x_tip>, um (the clamp is at the origin, the filament along +x).
    mean_square_x : float
        <x_tip^2>, um^2.
    mean_square_y : float
        <y_tip^2> = Var(y_tip) (<y_tip> = 0 by symmetry), um^2.
    """

    mean_x: float
    mean_square_x: float
    mean_square_y: float

    @property
    def variance_x(self) -> float:
        """Var(x_tip) = <x^2> - <x>^2, um^2."""
        return self.mean_square_x - self.mean_x**2


def _length(length):
    return check_real("length", length, low=0, low_open=True, unit="um")


def _lp(persistence_length):
    return check_real("persistence_length", persistence_length, low=0, low_open=True, unit="um")


def _stiff(name, value, unit):
    return check_real(name, value, low=0, low_open=True, unit=unit)


def _kT(kT):
    return check_real("kT", kT, low=0, low_open=True, unit="pN um")


def _optional_stiffness(name, value):
    """Compliance 1/value, or 0 for None (rigid)."""
    if value is None:
        return 0.0
    return 1.0 / _stiff(name, value, "pN")


# --------------------------------------------------------------------------
# Section 3.1: transverse tip variance, linear theory
# --------------------------------------------------------------------------

def tip_variance(length, persistence_length):
    """Euler-Bernoulli tip variance <y(L)^2> = L^3/(3 lp) of a grafted filament, um^2.

    Equals sum_n phi_n(L)^2 / (lp q_n^4) = (4 L^3/lp) sum_n (q_n L)^-4 with
    sum (q_n L)^-4 = 1/12 (THEORY.md section 3.1), i.e. kBT times the static
    cantilever compliance L^3/(3 EI).

    Examples
    --------
    >>> tip_variance(3.0, 1.0)
    9.0
    """
    return _length(length) ** 3 / (3.0 * _lp(persistence_length))


def tip_msd(t, length, bending_stiffness, drag_coefficient, kT, n_modes=100,
            shear_stiffness=None):
    """Transverse tip MSD <[y(L, t) - y(L, 0)]^2> of a grafted filament, um^2.

    2 kT sum_n phi_n(L)^2/lam_n [1 - exp(-lam_n t/zeta)] over the bending
    modes.  Euler-Bernoulli: lam_n = kappa q_n^4 with the exact clamped-free
    q_n and phi_n(L)^2 = 4/L, i.e. (8 L^3/lp) sum (q_n L)^-4 (1 - e^{-t/tau_n})
    (THEORY.md section 3.1); mode 1 carries 97.07 % of the plateau.  With
    ``shear_stiffness``: the quasi-static Timoshenko modes of
    :func:`polyfem.theory.modes.relaxation_time` (drag on y only), whose
    phi_n(L)^2 are computed from the normalised mode shapes.  The plateau is
    2 kT [L^3/(3EI) + L/(k_sGA)]; the modes beyond ``n_modes`` enter through
    their exact total weight (plateau minus the kept sum) times
    1 - exp(-lam_{N+1} t/zeta): exact once relaxed, a lower bound before.

    Parameters
    ----------
    t : float or array_like
        Lag time(s) >= 0, s.
    length : float
        L, um.
    bending_stiffness : float
        kappa = EI, pN um^2.
    drag_coefficient : float
        zeta, pN s/um^2.
    kT : float
        pN um.
    n_modes : int, optional
        Modes summed explicitly (default 100; at most 400 with shear).
    shear_stiffness : float, optional
        k_s G A, pN.

    Returns
    -------
    numpy.ndarray
        Same shape as ``t``, um^2.

    Examples
    --------
    >>> float(tip_msd(1e9, 1.0, 3.0, 1.0, 1.0).round(12))
    0.222222222222
    >>> float(tip_msd(1e9, 1.0, 3.0, 1.0, 1.0, shear_stiffness=1.0).round(12))
    2.222222222222
    """
    length = _length(length)
    kappa = _stiff("bending_stiffness", bending_stiffness, "pN um^2")
    zeta = _stiff("drag_coefficient", drag_coefficient, "pN s/um^2")
    kT = _kT(kT)
    t = np.asarray(t, dtype=float)
    if np.any(t < 0) or not np.all(np.isfinite(t)):
        raise ParameterError("t must be finite and >= 0 s")
    if shear_stiffness is None:
        n_modes = check_integer("n_modes", n_modes, low=1, high=_MAX_ELEMENTS)
        lam = _dimensionless_roots("grafted", n_modes + 1) ** 4
        tip2 = np.full(n_modes + 1, 4.0)
        total = 1.0 / 3.0
    else:
        n_modes = check_integer("n_modes", n_modes, low=1, high=399)
        shear = _stiff("shear_stiffness", shear_stiffness, "pN") * length**2 / kappa
        lam, tip2 = _timoshenko_modes("grafted", n_modes + 1, shear)
        total = 1.0 / 3.0 + 1.0 / shear
    x = t / (zeta * length**4 / kappa)
    weight = tip2[:-1] / lam[:-1]
    msd = -np.expm1(-np.multiply.outer(x, lam[:-1])) @ weight
    msd = msd + (total - weight.sum()) * -np.expm1(-lam[-1] * x)
    return 2.0 * kT * length**3 / kappa * msd


def linear_element_factor(elements):
    """Bending-compliance factor 1 - 1/(4 N^2) of N linear one-point Timoshenko elements.

    For 2-node linear Timoshenko elements with one-point (reduced) shear
    integration and N equal elements, the static tip compliance of a
    cantilever is exactly L^3 (1 - 1/(4 N^2)) / (3 EI) + L/(k_s G A)
    (THEORY.md section 3.1).

    Examples
    --------
    >>> linear_element_factor(20)
    0.999375
    """
    n = check_integer("elements", elements, low=1, high=_MAX_ELEMENTS)
    return 1.0 - 1.0 / (4.0 * n * n)


def timoshenko_tip_variance(length, bending_stiffness, shear_stiffness, kT, elements=None):
    """Tip variance of a grafted Timoshenko filament, kT [L^3/(3EI) + L/(k_sGA)], um^2.

    Exact by equipartition for any linear model (THEORY.md section 3.1).
    With ``elements`` = N, the bending term carries the factor
    1 - 1/(4 N^2) of N linear one-point elements (:func:`linear_element_factor`).

    Parameters
    ----------
    length : float
        L, um.
    bending_stiffness : float
        EI, pN um^2.
    shear_stiffness : float or None
        k_s G A, pN (None: Euler-Bernoulli, no shear).
    kT : float
        pN um.
    elements : int, optional
        Number of linear one-point elements; None for the continuum.

    Returns
    -------
    float
        um^2.

    Examples
    --------
    >>> timoshenko_tip_variance(3.0, 1.0, 3.0, 1.0)
    10.0
    """
    length = _length(length)
    ei = _stiff("bending_stiffness", bending_stiffness, "pN um^2")
    kT = _kT(kT)
    factor = 1.0 if elements is None else linear_element_factor(elements)
    shear_compliance = _optional_stiffness("shear_stiffness", shear_stiffness)
    return kT * (factor * length**3 / (3.0 * ei) + length * shear_compliance)


def effective_persistence_length(length, bending_stiffness, shear_stiffness, kT, elements=None):
    """Effective persistence length L^3/(3 <y^2>) of a grafted Timoshenko filament, um.

    lp_eff = lp / (1 + 3 EI/(k_s G A L^2)): the static Timoshenko cantilever
    model of Pampaloni et al. 2006 (PNAS 103:10248), which is the exact
    small-deflection equilibrium answer (THEORY.md section 3.1).  With
    ``elements`` the FE factor enters: lp / (1 - 1/(4N^2) + 3EI/(k_sGA L^2)).

    Parameters
    ----------
    length : float
        L, um.
    bending_stiffness : float
        EI, pN um^2.
    shear_stiffness : float or None
        k_s G A, pN (None: no shear, lp_eff = lp).
    kT : float
        pN um.
    elements : int, optional
        Number of linear one-point elements.

    Returns
    -------
    float
        um.

    Examples
    --------
    >>> effective_persistence_length(1.0, 1.0, 3.0, 0.5)
    1.0
    """
    length = _length(length)
    return length**3 / (3.0 * timoshenko_tip_variance(length, bending_stiffness,
                                                      shear_stiffness, kT, elements))


def abaqus_slenderness_factor(element_length, area, second_moment, scf=0.25, element_order=1):
    """Abaqus slenderness compensation f_p = 1/(1 + xi SCF l^2 A/(12 I)) (dimensionless).

    Abaqus scales the section's transverse shear stiffness by f_p; SCF = 0.25
    by default, xi = 1 for first-order elements (B21) and 1e-4 for
    second-order elements (THEORY.md section 3.1; Abaqus Analysis User's
    Guide, "Transverse shear stiffness in beams").

    Parameters
    ----------
    element_length : float
        l, um.
    area : float
        Cross-section area A, um^2.
    second_moment : float
        Second moment of area I, um^4.
    scf : float, optional
        Slenderness compensation factor (default 0.25).
    element_order : {1, 2}
        1 for linear elements (xi = 1), 2 for quadratic (xi = 1e-4).

    Returns
    -------
    float

    Examples
    --------
    >>> round(abaqus_slenderness_factor(0.25, 18824.0, 1.0), 4)
    0.0392
    """
    le = check_real("element_length", element_length, low=0, low_open=True, unit="um")
    a = check_real("area", area, low=0, low_open=True, unit="um^2")
    i = check_real("second_moment", second_moment, low=0, low_open=True, unit="um^4")
    scf = check_real("scf", scf, low=0)
    order = check_integer("element_order", element_order, low=1, high=2)
    xi = 1.0 if order == 1 else 1e-4
    return 1.0 / (1.0 + xi * scf * le * le * a / (12.0 * i))


def abaqus_effective_persistence_length(length, elements, bending_stiffness, shear_stiffness,
                                        kT, area, second_moment, scf=0.25, element_order=1):
    """lp_eff that an Abaqus beam model would report, a hypothesis for the seed's chi = 6 result, um.

    lp / (1 + 3 EI / (f_p k_sGA L^2)) with f_p from
    :func:`abaqus_slenderness_factor` at element length L/N: the linear
    Timoshenko cantilever with the shear stiffness scaled by f_p (THEORY.md
    sections 3.1 and 5; k = 0.53 is Abaqus' PIPE default).  It is nearly
    L-independent at about 18 um for chi = 6.  The 1 - 1/(4N^2) FE factor is
    not applied (it changes the result by < 0.07 % at N = 20).

    Parameters
    ----------
    length : float
        L, um.
    elements : int
        Number of elements N.
    bending_stiffness : float
        EI, pN um^2.
    shear_stiffness : float
        k G A before the Abaqus scaling, pN.
    kT : float
        pN um.
    area, second_moment : float
        A (um^2) and I (um^4) of the section.
    scf, element_order
        As in :func:`abaqus_slenderness_factor`.

    Returns
    -------
    float
        um.

    Examples
    --------
    >>> round(abaqus_effective_persistence_length(1.0, 1, 1.0, 12.0, 1.0, 12.0, 1.0, scf=0.0), 12)
    0.8
    """
    length = _length(length)
    n = check_integer("elements", elements, low=1, high=_MAX_ELEMENTS)
    f_p = abaqus_slenderness_factor(length / n, area, second_moment, scf, element_order)
    shear = _stiff("shear_stiffness", shear_stiffness, "pN")
    return effective_persistence_length(length, bending_stiffness, f_p * shear, kT)


def cowper_shear_coefficient(poisson_ratio, inner_radius, outer_radius):
    """Cowper's shear correction factor k_s of a hollow circular tube (dimensionless).

    k_s = 6 (1 + nu)(1 + m^2)^2 / [(7 + 6 nu)(1 + m^2)^2 + (20 + 12 nu) m^2],
    m = r_i / r_o (Cowper 1966, J. Appl. Mech. 33:335; THEORY.md section 4).
    Solid (m = 0): 6(1+nu)/(7+6nu); thin wall (m -> 1): 2(1+nu)/(4+3nu).

    Parameters
    ----------
    poisson_ratio : float
        nu, in (-1, 0.5].
    inner_radius, outer_radius : float
        r_i in [0, r_o) and r_o > 0, um.

    Returns
    -------
    float

    Examples
    --------
    >>> round(cowper_shear_coefficient(0.3, 0.0075, 0.0125), 5)
    0.58238
    >>> round(cowper_shear_coefficient(0.3, 0.0, 1.0), 4)
    0.8864
    """
    nu = check_real("poisson_ratio", poisson_ratio, low=-1, high=0.5, low_open=True)
    r_o = check_real("outer_radius", outer_radius, low=0, low_open=True, unit="um")
    r_i = check_real("inner_radius", inner_radius, low=0, high=r_o, high_open=True, unit="um")
    m2 = (r_i / r_o) ** 2
    return 6.0 * (1 + nu) * (1 + m2) ** 2 / ((7 + 6 * nu) * (1 + m2) ** 2 + (20 + 12 * nu) * m2)


def tip_deflection_pdf(y, length, persistence_length):
    """Gaussian pdf P(y) of the transverse tip deflection, variance L^3/(3 lp), 1/um.

    Leading order in L/lp (THEORY.md section 3.2; Lattanzi, Munk & Frey 2004).

    Examples
    --------
    >>> round(float(tip_deflection_pdf(0.0, 3.0, 9.0) * np.sqrt(2 * np.pi)), 12)
    1.0
    """
    var = tip_variance(length, persistence_length)
    y = np.asarray(y, dtype=float)
    return np.exp(-0.5 * y * y / var) / math.sqrt(2.0 * math.pi * var)


# --------------------------------------------------------------------------
# Section 3.2: longitudinal tip coordinate, weakly bending
# --------------------------------------------------------------------------

def parallel_width(length, persistence_length):
    """The scaling width L_par = L^2/lp of P(x) (Lattanzi et al. 2004), um.

    A scaling statement only: the actual sd of x is L^2/(sqrt(12) lp) =
    0.2887 L^2/lp and the mean shortening L^2/(4 lp) (THEORY.md section 3.2).

    Examples
    --------
    >>> parallel_width(2.0, 4.0)
    1.0
    """
    return _length(length) ** 2 / _lp(persistence_length)


def tip_shortening_mean(length, persistence_length):
    """<delta> = <L - x_tip> = L^2/(4 lp) of a grafted filament, um (THEORY.md 3.2).

    Examples
    --------
    >>> tip_shortening_mean(2.0, 1.0)
    1.0
    """
    return parallel_width(length, persistence_length) / 4.0


def tip_shortening_variance(length, persistence_length):
    """Var(delta) = L^4/(12 lp^2) of a grafted filament, um^2 (THEORY.md 3.2).

    Examples
    --------
    >>> tip_shortening_variance(2.0, 4.0)
    0.08333333333333333
    """
    return parallel_width(length, persistence_length) ** 2 / 12.0


def tip_shortening_third_cumulant(length, persistence_length):
    """Third cumulant kappa_3(delta) = L^6/(15 lp^3) of a grafted filament, um^3.

    Skewness kappa_3/Var^(3/2) = 12^(3/2)/15 = 2.77 (THEORY.md 3.2).

    Examples
    --------
    >>> round(tip_shortening_third_cumulant(1.0, 1.0) / tip_shortening_variance(1.0, 1.0) ** 1.5, 2)
    2.77
    """
    return parallel_width(length, persistence_length) ** 3 / 15.0


def _log_cosh_sqrt(p):
    """log cosh(sqrt(p)), continuous on the plane cut along p <= 0, p complex."""
    z = np.sqrt(np.asarray(p, dtype=complex))
    # Re z >= 0, so |exp(-2z)| <= 1 and the principal log1p is continuous.
    return z + np.log1p(np.exp(-2.0 * z)) - math.log(2.0)


def tip_shortening_laplace_transform(p, length, persistence_length):
    """<exp(-p delta)> = [cosh(L sqrt(p/lp))]^(-1/2) for a grafted filament.

    delta = L - x_tip, weakly bending limit (THEORY.md section 3.2): the
    clamped tangent angle expands in sin((k - 1/2) pi s/L) so that
    delta = (L^2/(2 lp)) sum_k xi_k^2/((k - 1/2)^2 pi^2), xi_k iid N(0, 1).

    Parameters
    ----------
    p : float or array_like
        Laplace variable >= 0, 1/um.
    length, persistence_length : float
        L and lp, um.

    Returns
    -------
    numpy.ndarray
        Same shape as ``p``.

    Examples
    --------
    >>> float(tip_shortening_laplace_transform(0.0, 1.0, 1.0))
    1.0
    """
    length, lp = _length(length), _lp(persistence_length)
    p = np.asarray(p, dtype=float)
    if np.any(p < 0) or not np.all(np.isfinite(p)):
        raise ParameterError("p must be finite and >= 0 1/um")
    return np.exp(-0.5 * _log_cosh_sqrt(p * length**2 / lp).real)


# Fixed-Talbot contour (Abate & Valko 2004, Int. J. Numer. Meth. Eng. 60:979):
# with M = 24 nodes it agrees with a direct Fourier inversion to ~1e-9.
_TALBOT_NODES = 24


def _shortening_density_dimensionless(u):
    """Density of u = delta lp / L^2, whose Laplace transform is cosh(sqrt(p))^-1/2."""
    u = np.asarray(u, dtype=float)
    flat = u.ravel()
    out = np.zeros(flat.shape)
    pos = flat > 0
    t = flat[pos]
    if t.size:
        m = _TALBOT_NODES
        theta = np.arange(1, m) * math.pi / m
        cot = 1.0 / np.tan(theta)
        sigma = theta + (theta * cot - 1.0) * cot
        r = 2.0 * m / (5.0 * t)                                  # (n,)
        nodes = r[:, None] * theta[None, :] * (cot[None, :] + 1j)  # (n, m-1)
        term = np.exp(t[:, None] * nodes - 0.5 * _log_cosh_sqrt(nodes)) * (1.0 + 1j * sigma)
        first = 0.5 * np.exp(r * t - 0.5 * _log_cosh_sqrt(r).real)
        out[pos] = r / m * (first + term.real.sum(axis=1))
    # the inversion leaves round-off of order 1e-12 where the density vanishes
    return np.clip(out, 0.0, None).reshape(u.shape)


def tip_shortening_pdf(delta, length, persistence_length):
    """Probability density of the tip shortening delta = L - x_tip, 1/um.

    Numerical inversion (fixed Talbot contour, 24 nodes) of the Laplace
    transform [cosh(L sqrt(p/lp))]^(-1/2) of THEORY.md section 3.2 (weakly
    bending, grafted); it agrees with a direct Fourier inversion to ~1e-9
    relative near the peak and ~1e-7 in the far tail (delta = 20 <delta>).
    Zero for delta <= 0.

    Parameters
    ----------
    delta : float or array_like
        Shortening(s), um.
    length, persistence_length : float
        L and lp, um.

    Returns
    -------
    numpy.ndarray
        Same shape as ``delta``, 1/um.

    Examples
    --------
    >>> float(tip_shortening_pdf(-1.0, 1.0, 1.0))
    0.0
    """
    scale = parallel_width(length, persistence_length)
    delta = np.asarray(delta, dtype=float)
    return _shortening_density_dimensionless(delta / scale) / scale


def tip_position_pdf(x, length, persistence_length):
    """Probability density P(x) of the longitudinal tip coordinate x = L - delta, 1/um.

    See :func:`tip_shortening_pdf` (THEORY.md section 3.2): skewed, with its
    tail toward short x; zero for x >= L.

    Examples
    --------
    >>> float(tip_position_pdf(1.0, 1.0, 1.0))
    0.0
    """
    length = _length(length)
    return tip_shortening_pdf(length - np.asarray(x, dtype=float), length, persistence_length)


def sample_tip_shortening(length, persistence_length, size, rng=None, terms=256):
    """Draw samples of the tip shortening delta = L - x_tip of a grafted filament, um.

    From the sine series of the clamped tangent angle (THEORY.md section
    3.2): delta = (L^2/(2 lp)) sum_k xi_k^2/((k - 1/2)^2 pi^2).  The first
    ``terms`` terms are drawn exactly; the remainder (relative weight
    ~ 1/(pi^2 terms) of the mean) is drawn from a gamma distribution with its
    exact mean and variance, so the first two moments are exact and higher
    cumulants are off by O(terms^-5).

    Parameters
    ----------
    length, persistence_length : float
        L and lp, um.
    size : int
        Number of samples.
    rng : numpy.random.Generator or int or None
        Random generator or seed.
    terms : int, optional
        Exact series terms (default 256).

    Returns
    -------
    numpy.ndarray, shape (size,)
        Samples of delta, um.

    Examples
    --------
    >>> d = sample_tip_shortening(1.0, 1.0, 4, rng=0)
    >>> d.shape, bool(np.all(d > 0))
    ((4,), True)
    """
    scale = parallel_width(length, persistence_length)
    size = check_integer("size", size, low=1, high=10**9)
    terms = check_integer("terms", terms, low=1, high=100000)
    rng = np.random.default_rng(rng)
    weights = 1.0 / (2.0 * ((np.arange(1, terms + 1) - 0.5) * math.pi) ** 2)
    u = np.zeros(size)
    for w in weights:
        u += w * rng.standard_normal(size) ** 2
    # remainder of the series: mean 1/4 - sum w, variance 1/12 - 2 sum w^2
    tail_mean = 0.25 - weights.sum()
    tail_var = 1.0 / 12.0 - 2.0 * np.sum(weights**2)
    if tail_mean > 0 and tail_var > 0:
        u += rng.gamma(tail_mean**2 / tail_var, tail_var / tail_mean, size)
    return scale * u


# --------------------------------------------------------------------------
# Section 3.3: exact nonlinear grafted moments
# --------------------------------------------------------------------------

def _one_minus_exp(x):
    return -math.expm1(-x)


# Closed forms of section 3.3 in units P = 2 lp, eps = L/P, divided by the
# power of eps their series starts with (stable at small eps, see _series).
_WLC_MEAN_X = ExpPolynomial([(1, 0, 0), (-1, 0, 1)], shift=1)            # <x>/L
_WLC_Y2 = ExpPolynomial([(1, 1, 0), (Fraction(-4, 3), 0, 0), (Fraction(4, 3), 0, 1),
                         (Fraction(1, 12), 0, 0), (Fraction(-1, 12), 0, 4)], shift=3)
_WLC_X2 = ExpPolynomial([(1, 1, 0), (Fraction(-2, 3), 0, 0), (Fraction(2, 3), 0, 1),
                         (Fraction(-1, 12), 0, 0), (Fraction(1, 12), 0, 4)], shift=2)


def wlc_tip_moments(length, persistence_length):
    """Exact tip moments of a grafted inextensible, unshearable 2-D worm-like chain.

    The clamped tangent angle is exactly a Brownian path with
    <theta(s)^2> = s/lp, so with P = 2 lp (THEORY.md section 3.3):

    - <x> = P (1 - e^{-L/P});
    - <y^2> = P L - (4P^2/3)(1 - e^{-L/P}) + (P^2/12)(1 - e^{-4L/P});
    - <x^2> = P L - P^2 (1 - e^{-L/P}) + (P^2/3)(1 - e^{-L/P}) - (P^2/12)(1 - e^{-4L/P}).

    Valid for any L/lp (no small-deflection assumption).  For L < lp the
    exact Taylor series is used (the closed forms cancel to leading order).

    Parameters
    ----------
    length, persistence_length : float
        L and lp, um.

    Returns
    -------
    TipMoments

    Examples
    --------
    >>> m = wlc_tip_moments(1e-6, 1.0)
    >>> round(m.mean_square_y / 1e-18 * 3, 5), round((1e-6 - m.mean_x) / 1e-12 * 4, 5)
    (1.0, 1.0)
    """
    length, lp = _length(length), _lp(persistence_length)
    eps = length / (2.0 * lp)
    mean_x = length * _WLC_MEAN_X(eps)
    mean_y2 = length**2 * eps * _WLC_Y2(eps)
    mean_x2 = length**2 * _WLC_X2(eps)
    return TipMoments(mean_x, mean_x2, mean_y2)


def reissner_tip_moments(length, bending_stiffness, kT, shear_stiffness=None,
                         axial_stiffness=None):
    """Exact tip moments of a grafted geometrically exact (Reissner) continuum filament.

    Kinematics r' = (1 + eps) t(psi) + gamma n(psi) with energy quadratic in
    (eps, gamma, psi'): eps and gamma are white noises of intensity kT/EA and
    kT/(k_sGA), independent of the Brownian path psi (THEORY.md section 3.3).
    Then <x> is the worm-like-chain value and

    - <y^2> = WLC + (kT/k_sGA)[L/2 + (lp/4) e2] + (kT/EA)[L/2 - (lp/4) e2],
    - <x^2> = WLC + (kT/EA)[L/2 + (lp/4) e2] + (kT/k_sGA)[L/2 - (lp/4) e2],

    with e2 = 1 - exp(-2L/lp), using int_0^L <cos^2 psi> ds = L/2 + (lp/4) e2
    and int_0^L <sin^2 psi> ds = L/2 - (lp/4) e2.  (The <x^2> line follows in
    the same way from x = int [(1 + eps) cos psi - gamma sin psi] ds.)

    Parameters
    ----------
    length : float
        L, um.
    bending_stiffness : float
        EI, pN um^2.
    kT : float
        pN um.
    shear_stiffness, axial_stiffness : float, optional
        k_s G A and EA, pN; None means rigid.

    Returns
    -------
    TipMoments

    Examples
    --------
    >>> a = reissner_tip_moments(2.0, 1.0, 1.0)
    >>> a == wlc_tip_moments(2.0, 1.0)
    True
    """
    length = _length(length)
    ei = _stiff("bending_stiffness", bending_stiffness, "pN um^2")
    kT = _kT(kT)
    shear_c = kT * _optional_stiffness("shear_stiffness", shear_stiffness)
    axial_c = kT * _optional_stiffness("axial_stiffness", axial_stiffness)
    lp = ei / kT
    base = wlc_tip_moments(length, lp)
    e2 = _one_minus_exp(2.0 * length / lp)
    cos2 = 0.5 * length + 0.25 * lp * e2
    sin2 = length - cos2
    return TipMoments(base.mean_x,
                      base.mean_square_x + axial_c * cos2 + shear_c * sin2,
                      base.mean_square_y + shear_c * cos2 + axial_c * sin2)


def _chain_covariance(elements, sigma2_psi):
    """Var(psibar_e) (diagonal) and Cov(psibar_e, psibar_f) of the clamped chain.

    psi_0 = 0 clamped, psi_j - psi_{j-1} iid N(0, sigma2_psi); the element
    rotation psibar_e = (psi_{e-1} + psi_e)/2, e = 1..N, so that
    Var psibar_e = (e - 3/4) sigma^2 and Cov = (min(e, f) - 1/2) sigma^2 for
    e != f (THEORY.md section 3.3).
    """
    e = np.arange(1, elements + 1, dtype=float)
    cov = (np.minimum.outer(e, e) - 0.5) * sigma2_psi
    np.fill_diagonal(cov, (e - 0.75) * sigma2_psi)
    return cov


def _cos_sin_products(cov, diagonal_extra=0.0):
    """<cos a_e cos a_f> and <sin a_e sin a_f> for jointly Gaussian zero-mean angles.

    cov is Cov(a_e, a_f); ``diagonal_extra`` is added to every Var(a_e)
    (independent per-element angle noise).  Uses
    <cos a cos b> = (e^{-Var(a-b)/2} + e^{-Var(a+b)/2})/2 and
    <sin a sin b> = (e^{-Var(a-b)/2} - e^{-Var(a+b)/2})/2.
    """
    var = np.diag(cov) + diagonal_extra
    c = cov + np.diag(np.full(len(var), diagonal_extra))
    vsum = var[:, None] + var[None, :]
    minus = np.exp(-0.5 * (vsum - 2.0 * c))
    plus = np.exp(-0.5 * (vsum + 2.0 * c))
    return 0.5 * (minus + plus), 0.5 * (minus - plus), var


def _chain_inputs(length, elements, bending_stiffness, kT):
    length = _length(length)
    n = check_integer("elements", elements, low=1, high=2000)
    ei = _stiff("bending_stiffness", bending_stiffness, "pN um^2")
    kT = _kT(kT)
    l0 = length / n
    return length, n, l0, kT * l0 / ei, kT


def reissner_chain_tip_moments(length, elements, bending_stiffness, kT, shear_stiffness=None,
                               axial_stiffness=None):
    """Exact tip moments of a discrete geometrically exact (Reissner) grafted chain.

    The FE model of N 2-node elements with one-point strains measured in the
    frame of the mean rotation psibar_e = (psi_{e-1} + psi_e)/2:
    eps_e = dr.t(psibar_e)/l0 - 1, gamma_e = dr.n(psibar_e)/l0,
    kappa_e = (psi_e - psi_{e-1})/l0, energy sum l0 (EA eps^2 + k_sGA gamma^2
    + EI kappa^2)/2, clamp psi_0 = 0 at the origin, rotations thermalised.
    At fixed psibar_e the map dr -> (eps, gamma) is linear with a constant
    Jacobian, so eps_e, gamma_e are exactly independent Gaussians with
    variances s_eps^2 = kT/(EA l0), s_gam^2 = kT/(k_sGA l0), and psi is a
    Gaussian random walk with step variance s_psi^2 = kT l0/EI
    (THEORY.md section 3.3).  With dr_e = l0[(1 + eps) t + gamma n]:

    - <y^2> = l0^2 [sum_ef S_ef (1 + delta_ef s_eps^2)
      + s_gam^2 sum_e (1 + e^{-2 V_e})/2]   (THEORY.md, [num]);
    - <x> = l0 sum_e [(1 + <eps>) <cos psibar_e> - <gamma sin psibar_e>]
      = l0 sum_e e^{-V_e/2}, since eps, gamma have zero mean and are
      independent of psi;
    - <x^2> = l0^2 [sum_ef C_ef (1 + delta_ef s_eps^2)
      + s_gam^2 sum_e (1 - e^{-2 V_e})/2]  (derived here the same way: the
      cross terms in eps_e gamma_e and those between different elements'
      eps, gamma vanish; <(1+eps)^2> = 1 + s_eps^2, <gamma^2> = s_gam^2);

    where V_e = Var psibar_e = (e - 3/4) s_psi^2, Cov(psibar_e, psibar_f) =
    (min(e, f) - 1/2) s_psi^2 (e != f), S_ef = <sin psibar_e sin psibar_f> =
    (e^{-Var(psibar_e - psibar_f)/2} - e^{-Var(psibar_e + psibar_f)/2})/2 and
    C_ef = <cos psibar_e cos psibar_f> (same with +).  Var(x_tip) =
    <x^2> - <x>^2 is :attr:`TipMoments.variance_x`.

    Parameters
    ----------
    length : float
        L, um.
    elements : int
        N, in [1, 2000].
    bending_stiffness : float
        EI, pN um^2.
    kT : float
        pN um.
    shear_stiffness, axial_stiffness : float, optional
        k_s G A and EA, pN; None means rigid.

    Returns
    -------
    TipMoments

    Examples
    --------
    >>> m = reissner_chain_tip_moments(1.0, 1, 1.0, 1.0)
    >>> bool(abs(m.mean_x - np.exp(-0.125)) < 1e-14)
    True
    """
    length, n, l0, s2psi, kT = _chain_inputs(length, elements, bending_stiffness, kT)
    s2gam = kT / l0 * _optional_stiffness("shear_stiffness", shear_stiffness)
    s2eps = kT / l0 * _optional_stiffness("axial_stiffness", axial_stiffness)
    cc, ss, var = _cos_sin_products(_chain_covariance(n, s2psi))
    mean_x = l0 * np.sum(np.exp(-0.5 * var))
    e2v = np.exp(-2.0 * var)
    mean_y2 = l0**2 * (ss.sum() + s2eps * np.trace(ss) + s2gam * np.sum(0.5 * (1 + e2v)))
    mean_x2 = l0**2 * (cc.sum() + s2eps * np.trace(cc) + s2gam * np.sum(0.5 * (1 - e2v)))
    return TipMoments(float(mean_x), float(mean_x2), float(mean_y2))


def corotational_chain_tip_moments(length, elements, bending_stiffness, shear_stiffness, kT):
    """Exact tip moments of a discrete chord-based corotational Timoshenko grafted chain.

    2-node linear elements with one-point strains in the chord frame:
    kappa_e = (psi_e - psi_{e-1})/l0, gamma_e = beta_e - psibar_e with beta_e
    the chord angle, eps_e = (l_e - l0)/l0.  The strains are independent
    Gaussians (up to a polar-Jacobian bias <eps> ~ kT/(EA l0), neglected:
    the chain is taken inextensible), so the chord angles are Gaussian with
    Var beta_e = (e - 3/4) s_psi^2 + s_gam^2 and Cov(beta_e, beta_f) =
    (min(e, f) - 1/2) s_psi^2, s_psi^2 = kT l0/EI, s_gam^2 = kT/(k_sGA l0)
    (THEORY.md section 3.3).  With x = l0 sum cos beta_e, y = l0 sum sin beta_e:

    - <x> = l0 sum_e exp(-Var beta_e/2);
    - <y^2> = (l0^2/2) sum_ef [e^{-Var(beta_e - beta_f)/2} - e^{-Var(beta_e + beta_f)/2}];
    - <x^2> = (l0^2/2) sum_ef [e^{-Var(beta_e - beta_f)/2} + e^{-Var(beta_e + beta_f)/2}].

    The thermal shear shortens the chain by about N kT/(2 k_sGA), which grows
    with N: this element is not mesh-convergent for shear-soft filaments
    (THEORY.md section 3.3, warning).

    Parameters
    ----------
    length : float
        L, um.
    elements : int
        N, in [1, 2000].
    bending_stiffness : float
        EI, pN um^2.
    shear_stiffness : float
        k_s G A, pN.
    kT : float
        pN um.

    Returns
    -------
    TipMoments

    Examples
    --------
    >>> m = corotational_chain_tip_moments(1.0, 1, 1e12, 1.0, 1.0)
    >>> bool(abs(m.mean_x - np.exp(-0.5)) < 1e-9)
    True
    """
    length, n, l0, s2psi, kT = _chain_inputs(length, elements, bending_stiffness, kT)
    s2gam = kT / (l0 * _stiff("shear_stiffness", shear_stiffness, "pN"))
    cc, ss, var = _cos_sin_products(_chain_covariance(n, s2psi), diagonal_extra=s2gam)
    mean_x = l0 * np.sum(np.exp(-0.5 * var))
    return TipMoments(float(mean_x), float(l0**2 * cc.sum()), float(l0**2 * ss.sum()))
