"""End-to-end distance fluctuations and MSD of a free or hinged filament.

Implements THEORY.md section 2.  R(t) = |r(L, t) - r(0, t)| and its mean
square displacement MSD(t) = <[R(t) - R(0)]^2> in equilibrium.

To second order in the deflection R = L - delta with delta = 1/2 sum_nm
B_nm a_n a_m, where a_n are the amplitudes of the Euler-Bernoulli bending
modes (:mod:`polyfem.theory.modes`).  For hinged ends B is diagonal,
B_nn = q_n^2.  For free ends

    B_nm = int_0^L phi_n' phi_m' ds - Delta_n Delta_m / L,
    Delta_n = phi_n(L) - phi_n(0),

computed here by Gauss-Legendre quadrature of the exact free-free modes.
Because the amplitudes are Gaussian Ornstein-Uhlenbeck processes with
variance v_n = 1/(lp q_n^4) and rate 1/tau_n = kappa q_n^4 / zeta,

    MSD(t) = sum_nm B_nm^2 v_n v_m [1 - exp(-(1/tau_n + 1/tau_m) t)].

Units: um, s, pN; kT in pN um; MSD in um^2.
"""
from __future__ import annotations

import functools
import math

import numpy as np
from scipy.special import gamma as _gamma_function

from polyfem.errors import ParameterError, check_choice, check_integer, check_real
from polyfem.theory.modes import _dimensionless_roots, mode_shape

__all__ = [
    "SHORT_TIME_COEFFICIENT_HINGED",
    "SHORT_TIME_COEFFICIENT_FREE",
    "coupling_matrix",
    "end_to_end_msd",
    "end_to_end_msd_3d",
    "rescaled_msd",
    "end_to_end_msd_plateau",
    "axial_stretch_msd",
    "long_time_amplitude",
    "short_time_msd",
    "end_to_end_variance",
    "mean_shortening",
    "shortening_third_cumulant",
    "shortening_laplace_transform",
]

#: c_h = 2^(3/4) Gamma(1/4) / (3 pi) = 0.646967: MSD lp^2/L^4 ~ c_h (t/tau_L)^(3/4)
#: for hinged ends, tau_L = zeta L^4/kappa (THEORY.md section 2.4, exact).
SHORT_TIME_COEFFICIENT_HINGED = 2.0**0.75 * float(_gamma_function(0.25)) / (3.0 * math.pi)

#: c_free = 2.699 +- 0.002 for free ends: a *numerical* value (the exact double
#: mode sum evaluated with a 1600-element FE and extrapolated, THEORY.md
#: section 2.4); no closed form is known.
SHORT_TIME_COEFFICIENT_FREE = 2.699

_MSD_BOUNDARIES = ("free", "hinged")
_DEFAULT_MODES = 200


def _check_msd_boundary(boundary):
    return check_choice("boundary", boundary, _MSD_BOUNDARIES)


@functools.lru_cache(maxsize=8)
def _dimensionless_coupling(n_modes: int) -> np.ndarray:
    """B_nm L^2 for free ends, n, m = 1..n_modes (quadrature of exact modes)."""
    roots = _dimensionless_roots("free", n_modes)
    # Gauss-Legendre on panels short against the shortest wavelength: with
    # 16 nodes per panel and >= 6 panels per wavelength the rule is exact to
    # rounding for these smooth integrands.
    panels = max(64, int(math.ceil(6 * roots[-1] / (2 * math.pi))) + 1)
    xg, wg = np.polynomial.legendre.leggauss(16)
    edges = np.linspace(0.0, 1.0, panels + 1)
    half = 0.5 * np.diff(edges)
    s = (edges[:-1, None] + half[:, None] * (xg[None, :] + 1.0)).ravel()
    w = (half[:, None] * wg[None, :]).ravel()
    slopes = np.array([mode_shape("free", n, s, 1.0, derivative=1)
                       for n in range(1, n_modes + 1)])
    ends = np.array([mode_shape("free", n, np.array([0.0, 1.0]), 1.0)
                     for n in range(1, n_modes + 1)])
    delta = ends[:, 1] - ends[:, 0]
    b = (slopes * w) @ slopes.T - np.outer(delta, delta)
    b = 0.5 * (b + b.T)
    # Modes of opposite parity about s = L/2 do not couple (exactly zero).
    parity = np.arange(n_modes) % 2
    b[parity[:, None] != parity[None, :]] = 0.0
    b.flags.writeable = False
    return b


def coupling_matrix(n_modes, length):
    """Free-free coupling matrix B_nm of the end-to-end shortening, 1/um^2.

    B_nm = int_0^L phi_n' phi_m' ds - Delta_n Delta_m / L with
    Delta_n = phi_n(L) - phi_n(0) (0 for odd n, -4/sqrt(L) for even n), so
    that delta = L - R = 1/2 sum_nm B_nm a_n a_m to second order (THEORY.md
    section 2.3).  Computed by composite Gauss-Legendre quadrature of the
    exact modes of :func:`polyfem.theory.modes.mode_shape`; B couples modes of
    equal parity only.

    Parameters
    ----------
    n_modes : int
        Number of bending modes (rigid-body modes excluded), in [1, 2000].
    length : float
        Contour length L, um.

    Returns
    -------
    numpy.ndarray, shape (n_modes, n_modes)
        B in 1/um^2 (a new, writeable array).

    Examples
    --------
    >>> coupling_matrix(4, 1.0).round(4)[[0, 0, 1, 1], [0, 2, 1, 3]]
    array([49.4808, 35.3775, 92.9246, 41.5888])
    """
    n_modes = check_integer("n_modes", n_modes, low=1, high=2000)
    length = check_real("length", length, low=0, low_open=True, unit="um")
    return np.array(_dimensionless_coupling(n_modes)) / length**2


def _check_stiffness(bending_stiffness, drag_coefficient, kT):
    kappa = check_real("bending_stiffness", bending_stiffness, low=0, low_open=True,
                       unit="pN um^2")
    zeta = check_real("drag_coefficient", drag_coefficient, low=0, low_open=True,
                      unit="pN s/um^2")
    kT = check_real("kT", kT, low=0, low_open=True, unit="pN um")
    return kappa, zeta, kT


def _check_times(t):
    t = np.asarray(t, dtype=float)
    if not np.all(np.isfinite(t)) or np.any(t < 0):
        raise ParameterError("t must be finite and >= 0 s")
    return t


def _decay(part, rates_a, rates_b, step, theta):
    """exp(-(r_a + r_b) t) for every t in ``part`` and rate pair, or its theta-method
    counterpart (rho_a rho_b)^k, k = t/step, rho = (1 - (1 - theta) h)/(1 + theta h),
    h = r step (all in units of tau_L)."""
    if step is None:
        return np.exp(-np.outer(part, rates_a + rates_b))
    def rho(r):
        h = r * step
        return (1.0 - (1.0 - theta) * h) / (1.0 + theta * h)
    k = np.rint(part / step)
    prod = rho(rates_a) * rho(rates_b)
    return np.sign(prod)[None, :] ** k[:, None] * np.exp(np.outer(k, np.log(np.abs(prod))))


def _bending_msd_dimensionless(tau, boundary, n_modes, step=None, theta=1.0):
    """MSD lp^2 / L^4 of the bending modes at times tau = t / tau_L.

    The modes beyond ``n_modes`` are added through their exact total weight
    1/90 - sum_kept (the plateau is exactly L^4/(90 lp^2)) times
    1 - exp(-r_min tau), r_min the smallest omitted pair rate: exact once they
    have relaxed and a lower bound before. With ``step`` (a time step in units
    of tau_L) every mode pair decays as the theta method makes it decay,
    (rho_n rho_m)^k after k steps instead of exp(-(r_n + r_m) t), the mode
    variances being exact (as with polyfem's bending-channel correction).
    """
    roots = _dimensionless_roots(boundary, n_modes + 1)
    rate = roots**4                       # 1/tau_n in units of 1/tau_L
    flat = tau.ravel()
    out = np.zeros(flat.shape)
    if boundary == "hinged":
        blocks = [(rate[:-1], rate[:-1], roots[:-1] ** -4)]   # B_nn^2 v_n^2 = q^4/q^8
        omitted = (rate[-1], rate[-1])
    else:
        b = _dimensionless_coupling(n_modes)
        blocks = []
        for parity in (0, 1):     # only modes of equal parity couple
            idx = np.arange(parity, n_modes, 2)
            weight = b[np.ix_(idx, idx)] ** 2 / np.outer(rate[idx], rate[idx])
            ra = np.repeat(rate[idx], idx.size)
            rb = np.tile(rate[idx], idx.size)
            blocks.append((ra, rb, weight.ravel()))
        omitted = (rate[0], rate[-1])
    kept = sum(weight.sum() for _, _, weight in blocks)
    chunk = max(1, 2_000_000 // max(len(r) for r, _, _ in blocks))
    for start in range(0, flat.size, chunk):
        part = flat[start:start + chunk]
        for ra, rb, weight in blocks:
            out[start:start + chunk] += (1.0 - _decay(part, ra, rb, step, theta)) @ weight
    tail = 1.0 - _decay(flat, np.array([omitted[0]]), np.array([omitted[1]]), step, theta)[:, 0]
    out += (1.0 / 90.0 - kept) * tail
    return out.reshape(tau.shape)


def axial_stretch_msd(t, length, axial_stiffness, drag_coefficient, kT):
    """Axial-stretch contribution to the end-to-end MSD of a free or hinged filament, um^2.

    Derivation (THEORY.md section 2.2, "extensible filaments").  The axial
    displacement u(s, t) obeys zeta du/dt = EA u'' + noise with u' = 0 at
    both ends (no end force: true for free ends and for hinged ends, which
    are free in x).  Its modes are sqrt(2/L) cos(n pi s/L), n >= 1, with
    <a_n^2> = kT/(EA q_n^2), q_n = n pi/L, and rate EA q_n^2/zeta.  To leading
    order the stretch changes R by u(L) - u(0) = -2 sqrt(2/L) sum_{n odd} a_n,
    independently of bending, so only odd n contribute:

        Var_stretch(R) = (8 kT L / (pi^2 EA)) sum_{n odd} n^-2 = kT L / EA,
        MSD_stretch(t) = (16 kT L/(pi^2 EA)) f(t / tau_ax),
        f(x) = sum_{n odd} n^-2 [1 - exp(-n^2 x)],  tau_ax = zeta L^2 / (pi^2 EA).

    f(x) -> pi^2/8, so MSD_stretch -> 2 kT L / EA.  By Poisson summation
    sum_{n odd} exp(-n^2 x) = (1/4) sqrt(pi/x) up to terms of order
    exp(-pi^2/(4x)), so f(x) = sqrt(pi x)/2 for x <= 0.1 (error < 1e-11);
    the sum is used above that.  The stretch relaxes as exp(-t/tau_n)
    (linear in the amplitudes), not exp(-2t/tau_n).

    Parameters
    ----------
    t : float or array_like
        Lag time(s) >= 0, s.
    length : float
        Contour length L, um.
    axial_stiffness : float
        EA, pN.
    drag_coefficient : float
        Drag per unit length along the axis, pN s/um^2.
    kT : float
        Thermal energy, pN um.

    Returns
    -------
    numpy.ndarray
        Same shape as ``t``, um^2.

    Examples
    --------
    >>> float(axial_stretch_msd(1e9, 2.0, 4.0, 1.0, 1.0))
    1.0
    >>> float(axial_stretch_msd(0.0, 2.0, 4.0, 1.0, 1.0))
    0.0
    """
    t = _check_times(t)
    length = check_real("length", length, low=0, low_open=True, unit="um")
    ea = check_real("axial_stiffness", axial_stiffness, low=0, low_open=True, unit="pN")
    zeta = check_real("drag_coefficient", drag_coefficient, low=0, low_open=True,
                      unit="pN s/um^2")
    kT = check_real("kT", kT, low=0, low_open=True, unit="pN um")
    tau_ax = zeta * length**2 / (math.pi**2 * ea)
    x = t / tau_ax
    f = np.empty_like(x)
    small = x <= 0.1
    f[small] = 0.5 * np.sqrt(math.pi * x[small])
    if np.any(~small):
        big = x[~small]
        # exp(-n^2 x) < 1e-17 beyond n = sqrt(40/x) <= 20
        n = np.arange(1, 2 * int(math.ceil(math.sqrt(40.0 / big.min()))) + 2, 2, dtype=float)
        f[~small] = math.pi**2 / 8 - np.exp(-np.outer(big, n**2)) @ n**-2
    return 16.0 * kT * length / (math.pi**2 * ea) * f


def end_to_end_msd(t, boundary, length, bending_stiffness, drag_coefficient, kT,
                   n_modes=_DEFAULT_MODES, axial_stiffness=None, time_step=None, theta=1.0):
    """Equilibrium MSD of the end-to-end distance, <[R(t) - R(0)]^2>, um^2.

    Exact second-order mode sums of THEORY.md section 2.3:

    - hinged: MSD = L^4/(pi^4 lp^2) sum_n n^-4 [1 - exp(-2 t/tau_n)],
      tau_n = zeta L^4/(kappa n^4 pi^4);
    - free: MSD = sum_nm B_nm^2 v_n v_m [1 - exp(-(1/tau_n + 1/tau_m) t)] with
      B from :func:`coupling_matrix`, v_n = 1/(lp q_n^4).

    Both tend to L^4/(90 lp^2).  With ``axial_stiffness`` the independent
    axial-stretch term of :func:`axial_stretch_msd` is added (same drag along
    the axis), which tends to 2 kT L/EA.

    Parameters
    ----------
    t : float or array_like
        Lag time(s) >= 0, s.
    boundary : {"free", "hinged"}
    length : float
        Contour length L, um.
    bending_stiffness : float
        kappa = EI, pN um^2.
    drag_coefficient : float
        Drag per unit length zeta, pN s/um^2 (isotropic).
    kT : float
        Thermal energy kBT, pN um.
    n_modes : int, optional
        Bending modes summed explicitly (default 200); the omitted modes enter
        through their exact total weight L^4/(90 lp^2) - (kept sum) times
        1 - exp(-r_min t), r_min their smallest pair rate.  With
        the default the relative error is below 1e-8 for t >= 1e-10 tau_L
        (checked against 1000 modes).
    axial_stiffness : float, optional
        EA, pN.  None (default) means inextensible.
    time_step, theta : float, optional
        If a time step (s) is given, the bending modes decay as the one-step
        theta method with that step makes them decay (each pair by
        (rho_n rho_m)^k after k = t/dt steps, rho = (1 - (1 - theta) h)/(1 + theta h),
        h = dt/tau_n), with exact variances: the continuous-time curve a
        simulation at that step converges to at lags of many steps. (THEORY.md
        section 6 for the scalar theta-method facts.)

    Returns
    -------
    numpy.ndarray
        Same shape as ``t``, um^2.

    Examples
    --------
    >>> msd = end_to_end_msd([0.0, 1e6], "hinged", 1.0, 1.0, 1.0, 1.0)
    >>> (msd * 90).round(6)
    array([0., 1.])
    """
    boundary = _check_msd_boundary(boundary)
    t = _check_times(t)
    length = check_real("length", length, low=0, low_open=True, unit="um")
    kappa, zeta, kT = _check_stiffness(bending_stiffness, drag_coefficient, kT)
    n_modes = check_integer("n_modes", n_modes, low=1, high=2000)
    lp = kappa / kT
    tau_l = zeta * length**4 / kappa
    step = None
    if time_step is not None:
        step = check_real("time_step", time_step, low=0, low_open=True, unit="s") / tau_l
        theta = check_real("theta", theta, low=0.0, high=1.0)
    msd = length**4 / lp**2 * _bending_msd_dimensionless(t / tau_l, boundary, n_modes, step, theta)
    if axial_stiffness is not None:
        msd = msd + axial_stretch_msd(t, length, axial_stiffness, zeta, kT)
    return msd


def end_to_end_msd_3d(t, boundary, length, bending_stiffnesses, drag_coefficient, kT,
                      n_modes=_DEFAULT_MODES, axial_stiffness=None, axial_drag_coefficient=None):
    """Equilibrium MSD of the end-to-end distance |R| of a free or hinged 3-D filament, um^2.

    To second order in the deflections (docs/model3d.md section 8.1)

        R = L + [u(L) - u(0)] - delta_2 - delta_3,

    where u is the axial displacement and delta_2, delta_3 are the contractions
    (THEORY.md section 2.3) of the deflections along the section axes E2 (bent with
    E I3) and E3 (bent with E I2). In the linear theory of a straight rod the stretch and
    the two planes are independent Gaussian processes (the stiffness and the drag do not
    couple them; twist enters only at third order), so the MSD of their sum is the sum of
    their MSDs:

        MSD_3D(t) = MSD_2D(t; E I3) + MSD_2D(t; E I2) [+ MSD_stretch(t)],

    each plane the 2-D mode sum of :func:`end_to_end_msd` (both tend to L^4/(90 lp^2)
    with lp = E I/kT of that plane), the stretch :func:`axial_stretch_msd` (tends to
    2 kT L/EA).

    Parameters
    ----------
    t : float or array_like
        Lag time(s) >= 0, s.
    boundary : {"free", "hinged"}
        Hinged: a ball joint at each end (both planes hinged).
    length : float
        Contour length L, um.
    bending_stiffnesses : (float, float)
        (E I2, E I3), pN um^2, as :attr:`polyfem.rod3d.Rod3D.bending_stiffnesses`.
    drag_coefficient : float
        Drag per unit length across the axis, pN s/um^2.
    kT : float
        Thermal energy, pN um.
    n_modes : int, optional
        Bending modes summed explicitly per plane (:func:`end_to_end_msd`).
    axial_stiffness : float, optional
        EA, pN; None (default) leaves the stretch out.
    axial_drag_coefficient : float, optional
        Drag per unit length along the axis, pN s/um^2 (default ``drag_coefficient``).

    Returns
    -------
    numpy.ndarray
        Same shape as ``t``, um^2.

    Examples
    --------
    >>> msd = end_to_end_msd_3d([0.0, 1e6], "hinged", 1.0, (1.0, 1.0), 1.0, 1.0)
    >>> (msd * 45).round(6)
    array([0., 1.])
    """
    try:
        ei2, ei3 = (float(v) for v in bending_stiffnesses)
    except (TypeError, ValueError):
        raise ParameterError("bending_stiffnesses must be two numbers (E I2, E I3) in pN um^2; "
                             f"got {bending_stiffnesses!r}") from None
    msd = (end_to_end_msd(t, boundary, length, ei3, drag_coefficient, kT, n_modes=n_modes)
           + end_to_end_msd(t, boundary, length, ei2, drag_coefficient, kT, n_modes=n_modes))
    if axial_stiffness is not None:
        zeta_ax = drag_coefficient if axial_drag_coefficient is None else axial_drag_coefficient
        msd = msd + axial_stretch_msd(t, length, axial_stiffness, zeta_ax, kT)
    return msd


def rescaled_msd(t, boundary, length, bending_stiffness, drag_coefficient, kT,
                 n_modes=_DEFAULT_MODES, axial_stiffness=None, time_step=None, theta=1.0):
    """The seed paper's rescaled MSD F(t) = MSD(t) 90 lp^2 / L^4 (dimensionless).

    F -> 1 at the bending plateau (1 + 180 kT lp^2/(EA L^3) with stretch).
    Arguments as for :func:`end_to_end_msd` (THEORY.md section 2.3).

    Examples
    --------
    >>> float(rescaled_msd(1e6, "free", 1.0, 1.0, 1.0, 1.0).round(5))
    1.0
    """
    msd = end_to_end_msd(t, boundary, length, bending_stiffness, drag_coefficient, kT,
                         n_modes=n_modes, axial_stiffness=axial_stiffness,
                         time_step=time_step, theta=theta)
    lp = bending_stiffness / kT
    return msd * 90.0 * lp**2 / length**4


def end_to_end_msd_plateau(length, bending_stiffness, kT, axial_stiffness=None):
    """Long-time limit of the end-to-end MSD, um^2 (free and hinged ends alike).

    L^4/(90 lp^2) = 2 Var(R) (THEORY.md section 2.2; correct in 2-D for both
    boundary conditions), plus 2 kT L/EA when ``axial_stiffness`` is given.

    Parameters
    ----------
    length : float
        Contour length L, um.
    bending_stiffness : float
        kappa, pN um^2.
    kT : float
        Thermal energy, pN um.
    axial_stiffness : float, optional
        EA, pN.

    Returns
    -------
    float
        um^2.

    Examples
    --------
    >>> end_to_end_msd_plateau(3.0, 1.0, 1.0)
    0.9
    >>> end_to_end_msd_plateau(3.0, 1.0, 1.0, axial_stiffness=60.0)
    1.0
    """
    length = check_real("length", length, low=0, low_open=True, unit="um")
    kappa = check_real("bending_stiffness", bending_stiffness, low=0, low_open=True,
                       unit="pN um^2")
    kT = check_real("kT", kT, low=0, low_open=True, unit="pN um")
    lp = kappa / kT
    plateau = length**4 / (90.0 * lp**2)
    if axial_stiffness is not None:
        ea = check_real("axial_stiffness", axial_stiffness, low=0, low_open=True, unit="pN")
        plateau += 2.0 * kT * length / ea
    return plateau


def long_time_amplitude(boundary, n_modes=_DEFAULT_MODES):
    """Amplitude A of the slowest term, F(t) ~ 1 - A exp(-2 t/tau_1) (dimensionless).

    Hinged: A = 90/pi^4 = 0.92394.  Free: A = 90 B_11^2 L^4/(q_1 L)^8 = 0.87942
    (THEORY.md section 2.3).  ``n_modes`` only matters for free ends through
    the quadrature grid of B and is kept for symmetry.

    Examples
    --------
    >>> round(long_time_amplitude("hinged"), 5)
    0.92394
    """
    boundary = _check_msd_boundary(boundary)
    n_modes = check_integer("n_modes", n_modes, low=1, high=2000)
    x1 = _dimensionless_roots(boundary, 1)[0]
    b11 = x1**2 if boundary == "hinged" else _dimensionless_coupling(n_modes)[0, 0]
    return float(90.0 * b11**2 / x1**8)


def short_time_msd(t, boundary, length, bending_stiffness, drag_coefficient, kT):
    """Short-time t^(3/4) asymptote of the end-to-end MSD, um^2.

    MSD ~ c_BC L kT^2 kappa^(-5/4) zeta^(-3/4) t^(3/4), equivalently
    MSD lp^2/L^4 = c_BC (t/tau_L)^(3/4), tau_L = zeta L^4/kappa, with
    c_hinged = 2^(3/4) Gamma(1/4)/(3 pi) = 0.646967 (exact) and
    c_free = 2.699 (numerical, THEORY.md section 2.4).  The next term is
    -t/tau_L (hinged) and about -8.3 t/tau_L (free); the pure law holds to 5 %
    only for t < 1.1e-6 tau_L (hinged) and 7e-8 tau_L (free).

    Parameters
    ----------
    t : float or array_like
        Lag time(s) >= 0, s.
    boundary : {"free", "hinged"}
    length, bending_stiffness, drag_coefficient, kT : float
        L (um), kappa (pN um^2), zeta (pN s/um^2), kBT (pN um).

    Returns
    -------
    numpy.ndarray
        Same shape as ``t``, um^2.

    Examples
    --------
    >>> round(SHORT_TIME_COEFFICIENT_HINGED, 6)
    0.646967
    >>> float(short_time_msd(1.0, "hinged", 1.0, 1.0, 1.0, 1.0)) == SHORT_TIME_COEFFICIENT_HINGED
    True
    """
    boundary = _check_msd_boundary(boundary)
    t = _check_times(t)
    length = check_real("length", length, low=0, low_open=True, unit="um")
    kappa, zeta, kT = _check_stiffness(bending_stiffness, drag_coefficient, kT)
    c = SHORT_TIME_COEFFICIENT_HINGED if boundary == "hinged" else SHORT_TIME_COEFFICIENT_FREE
    return c * length * kT**2 * kappa**-1.25 * zeta**-0.75 * t**0.75


def _check_length_lp(length, persistence_length):
    length = check_real("length", length, low=0, low_open=True, unit="um")
    lp = check_real("persistence_length", persistence_length, low=0, low_open=True, unit="um")
    return length, lp


def end_to_end_variance(length, persistence_length):
    """Var(R) = L^4/(180 lp^2) of a free or hinged filament, um^2 (THEORY.md 2.2).

    Leading order in L/lp; identical for free and hinged ends.

    Examples
    --------
    >>> end_to_end_variance(6.0, 1.0)
    7.2
    """
    length, lp = _check_length_lp(length, persistence_length)
    return length**4 / (180.0 * lp**2)


def mean_shortening(length, persistence_length):
    """Mean shortening <delta> = <L - R> = L^2/(12 lp) (free or hinged), um.

    THEORY.md section 2.2, leading order in L/lp.

    Examples
    --------
    >>> mean_shortening(6.0, 1.0)
    3.0
    """
    length, lp = _check_length_lp(length, persistence_length)
    return length**2 / (12.0 * lp)


def shortening_third_cumulant(length, persistence_length):
    """Third cumulant of delta = L - R, L^6/(945 lp^3) (free or hinged), um^3.

    From delta = sum_k c_k xi_k^2, c_k = L^2/(2 lp k^2 pi^2), kappa_3 =
    8 sum c_k^3 = L^6 zeta(6)/(pi^6 lp^3) (THEORY.md section 2.2).

    Examples
    --------
    >>> round(shortening_third_cumulant(3.0, 1.0) * 945 / 729, 12)
    1.0
    """
    length, lp = _check_length_lp(length, persistence_length)
    return length**6 / (945.0 * lp**3)


def shortening_laplace_transform(p, length, persistence_length):
    """<exp(-p delta)> = [z / sinh z]^(1/2), z = L sqrt(p/lp) (free or hinged).

    Weakly bending limit, THEORY.md section 2.2 (the 2-D case of Wilhelm and
    Frey 1996).

    Parameters
    ----------
    p : float or array_like
        Laplace variable >= 0, 1/um.
    length, persistence_length : float
        L and lp, um.

    Returns
    -------
    numpy.ndarray
        Same shape as ``p`` (dimensionless).

    Examples
    --------
    >>> float(shortening_laplace_transform(0.0, 1.0, 1.0))
    1.0
    """
    length, lp = _check_length_lp(length, persistence_length)
    p = np.asarray(p, dtype=float)
    if np.any(p < 0) or not np.all(np.isfinite(p)):
        raise ParameterError("p must be finite and >= 0 1/um")
    z = length * np.sqrt(p / lp)
    out = np.ones_like(z)
    nz = z > 1e-8
    zz = z[nz]
    # z/sinh z = 2 z e^-z / (1 - e^-2z), stable for large z
    out[nz] = np.sqrt(2.0 * zz * np.exp(-zz) / -np.expm1(-2.0 * zz))
    return out
