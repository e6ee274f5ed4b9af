"""Stationary statistics of discretised overdamped Langevin equations.

Implements THEORY.md section 6.  The continuous system is
C du/dt = -K u + f with <f(t) f(t')^T> = 2 kBT C delta(t - t'); its
stationary covariance is kBT K^-1.  A time integrator changes this; the
formulas below give the exact stationary statistics of the discrete schemes,
so a simulator can be tested against them at any time step.

Scalar Ornstein-Uhlenbeck (OU) mode: dx = -lambda x dt + sqrt(2 D) dW, with
rate lambda (1/s) and noise intensity D (units of x^2/s); exact stationary
variance D/lambda.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.linalg import eigh, solve_continuous_lyapunov

from polyfem.errors import ParameterError, check_integer, check_real

__all__ = [
    "theta_method_stationary_variance",
    "theta_method_amplification",
    "held_force_stationary_variance",
    "theta_method_stationary_covariance",
    "linear_stationary_covariance",
    "modal_thermal_energies",
]


def _square_pair(stiffness, drag):
    k = np.asarray(stiffness, dtype=float)
    c = np.asarray(drag, dtype=float)
    if k.ndim != 2 or k.shape[0] != k.shape[1] or c.shape != k.shape:
        raise ParameterError(f"stiffness and drag must be square matrices of the same shape; "
                             f"got {k.shape} and {c.shape}")
    return k, c


def _theta(theta):
    return check_real("theta", theta, low=0, high=1)


def theta_method_amplification(rate, time_step, theta):
    """Amplification factor (1 - (1 - theta) h)/(1 + theta h), h = rate dt, of the theta method.

    The deterministic part of one step x' = x - h[(1 - theta) x + theta x'].
    |factor| < 1 is the stability condition; for theta = 1/2 and h >> 1 it
    tends to -1 (stiff modes are not damped, THEORY.md section 6).

    Examples
    --------
    >>> theta_method_amplification(1.0, 2.0, 0.5)
    0.0
    """
    lam = check_real("rate", rate, low=0, low_open=True, unit="1/s")
    dt = check_real("time_step", time_step, low=0, low_open=True, unit="s")
    theta = _theta(theta)
    h = lam * dt
    return (1.0 - (1.0 - theta) * h) / (1.0 + theta * h)


def theta_method_stationary_variance(rate, noise_intensity, time_step, theta):
    """Stationary variance of the theta method for an OU mode, (D/lambda)/(1 + (theta - 1/2) h).

    Step: x' = x - h [(1 - theta) x + theta x'] + sqrt(2 D dt) xi, h = lambda dt,
    xi ~ N(0, 1) (THEORY.md section 6).  theta = 1/2 is exact for every h;
    backward Euler (theta = 1) gives (D/lambda)/(1 + h/2); theta = 0 is
    stable only for h < 2.

    Parameters
    ----------
    rate : float
        lambda > 0, 1/s.
    noise_intensity : float
        D >= 0, (units of x)^2/s.
    time_step : float
        dt > 0, s.
    theta : float
        Implicitness in [0, 1].

    Returns
    -------
    float
        Stationary variance, (units of x)^2.

    Raises
    ------
    ParameterError
        If the scheme is unstable (|amplification| >= 1).

    Examples
    --------
    >>> theta_method_stationary_variance(2.0, 1.0, 1.0, 1.0)
    0.25
    >>> theta_method_stationary_variance(2.0, 1.0, 10.0, 0.5)
    0.5
    """
    d = check_real("noise_intensity", noise_intensity, low=0)
    amp = theta_method_amplification(rate, time_step, theta)
    if abs(amp) >= 1.0:
        raise ParameterError(f"the theta method with theta = {theta:g} is unstable at "
                             f"rate * time_step = {rate * time_step:g}")
    h = rate * time_step
    return (d / rate) / (1.0 + (theta - 0.5) * h)


def held_force_stationary_variance(rate, noise_intensity, refresh_interval, substeps=None):
    """Stationary variance of an OU mode driven by a force held constant over each refresh interval.

    The random force is redrawn every dt_s (the seed's "refresh rate") with
    variance 2D/dt_s and held constant; the mode is sampled at the refresh
    instants (THEORY.md section 6).  One interval maps x -> A x + (1 - A) f/lambda,
    so Var = (D/lambda)(2/h_s)(1 - A)/(1 + A), h_s = lambda dt_s, with

    - A = (1 + h_s/m)^-m for m backward-Euler substeps per interval;
    - A = exp(-h_s) for exact integration (substeps None), which gives
      (D/lambda)(2/h_s) tanh(h_s/2).

    Smooth modes (h_s << 1) get D/lambda; stiff modes are cooled.

    Parameters
    ----------
    rate : float
        lambda > 0, 1/s.
    noise_intensity : float
        D >= 0.
    refresh_interval : float
        dt_s > 0, s.
    substeps : int, optional
        Backward-Euler substeps m >= 1 per interval; None for exact integration.

    Returns
    -------
    float

    Examples
    --------
    >>> round(held_force_stationary_variance(1.0, 1.0, 1e-6), 9)
    1.0
    >>> held_force_stationary_variance(1.0, 1.0, 1.0, substeps=1)
    0.6666666666666666
    """
    lam = check_real("rate", rate, low=0, low_open=True, unit="1/s")
    d = check_real("noise_intensity", noise_intensity, low=0)
    dts = check_real("refresh_interval", refresh_interval, low=0, low_open=True, unit="s")
    h = lam * dts
    if substeps is None:
        ratio = 2.0 / h * math.tanh(0.5 * h) if h > 1e-8 else 1.0 - h * h / 12.0
        return d / lam * ratio
    m = check_integer("substeps", substeps, low=1)
    a = math.exp(-m * math.log1p(h / m))
    return d / lam * (2.0 / h) * (1.0 - a) / (1.0 + a)


def theta_method_stationary_covariance(stiffness, drag, time_step, theta, kT):
    """Stationary covariance of the theta method for a linear FE system,
    kT sum phi phi^T / [lambda (1 + (theta - 1/2) lambda dt)].

    System C du/dt = -K u + f with per-step impulse covariance 2 kT C dt
    (noise matched to the drag).  The generalized eigenproblem
    K phi = lambda C phi with C-orthonormal phi (phi^T C phi = 1) decouples
    the step into scalar OU modes with D = kT, so (THEORY.md section 6)

        Cov = kT sum_i phi_i phi_i^T / [lambda_i (1 + (theta - 1/2) lambda_i dt)].

    theta = 1/2 gives kT K^-1 exactly for every dt.

    Parameters
    ----------
    stiffness : array_like, shape (n, n)
        Symmetric positive-definite K on the constrained DOFs.
    drag : array_like, shape (n, n)
        Symmetric positive-definite drag matrix C (consistent or lumped).
    time_step : float
        dt > 0, s.
    theta : float
        Implicitness in [0, 1]; every mode must be stable.
    kT : float
        Thermal energy, pN um.

    Returns
    -------
    numpy.ndarray, shape (n, n)

    Examples
    --------
    >>> k = np.array([[2.0, -1.0], [-1.0, 2.0]])
    >>> cov = theta_method_stationary_covariance(k, np.eye(2), 5.0, 0.5, 1.0)
    >>> bool(np.allclose(cov, np.linalg.inv(k)))
    True
    """
    k, c = _square_pair(stiffness, drag)
    dt = check_real("time_step", time_step, low=0, low_open=True, unit="s")
    theta = _theta(theta)
    kT = check_real("kT", kT, low=0, low_open=True, unit="pN um")
    try:
        lam, phi = eigh(k, c)          # C-orthonormal: phi^T C phi = I
    except np.linalg.LinAlgError as exc:
        raise ParameterError("drag must be symmetric positive definite") from exc
    if lam.min() <= 0:
        raise ParameterError("stiffness must be positive definite (constrain the rigid-body "
                             f"modes); smallest eigenvalue {lam.min():.3g}")
    h = lam * dt
    amp = (1.0 - (1.0 - theta) * h) / (1.0 + theta * h)
    if np.any(np.abs(amp) >= 1.0):
        raise ParameterError(f"the theta method with theta = {theta:g} is unstable for the "
                             f"stiffest mode (lambda dt = {h.max():.3g})")
    weights = kT / (lam * (1.0 + (theta - 0.5) * h))
    cov = (phi * weights) @ phi.T
    return 0.5 * (cov + cov.T)


def linear_stationary_covariance(stiffness, drag, noise_intensity):
    """Exact stationary covariance of C du/dt = -K u + f with any Gaussian white noise f.

    <f(t) f(t')^T> = Q delta(t - t').  With A = C^-1 K the covariance solves
    the Lyapunov equation A S + S A^T = C^-1 Q C^-1 (continuous time, no
    time-step error).  Fluctuation-dissipation, Q = 2 kT C, gives
    S = kT K^-1 for any drag matrix; a noise not matched to the drag (lumped
    noise with consistent drag, an element-constant random line load) gives
    the deviations of the table in THEORY.md section 6.

    Parameters
    ----------
    stiffness : array_like, shape (n, n)
        Symmetric positive-definite K on the constrained DOFs.
    drag : array_like, shape (n, n)
        Symmetric positive-definite drag matrix C.
    noise_intensity : array_like, shape (n, n)
        Q, symmetric positive semi-definite (force^2 time).

    Returns
    -------
    numpy.ndarray, shape (n, n)

    Examples
    --------
    >>> k = np.array([[2.0, -1.0], [-1.0, 2.0]])
    >>> c = np.array([[2.0, 1.0], [1.0, 2.0]]) / 6
    >>> s = linear_stationary_covariance(k, c, 2 * 0.5 * c)
    >>> bool(np.allclose(s, 0.5 * np.linalg.inv(k)))
    True
    """
    k, c = _square_pair(stiffness, drag)
    q = np.asarray(noise_intensity, dtype=float)
    if q.shape != k.shape:
        raise ParameterError(f"noise_intensity must have shape {k.shape}; got {q.shape}")
    a = np.linalg.solve(c, k)
    rhs = np.linalg.solve(c, np.linalg.solve(c, q).T).T
    s = solve_continuous_lyapunov(a, rhs)
    return 0.5 * (s + s.T)


def modal_thermal_energies(stiffness, drag, covariance):
    """Thermal energy lambda_i <a_i^2> of each mode of K phi = lambda C phi, pN um.

    With C-orthonormal modes phi_i, u = sum a_i phi_i and a = Phi^T C u, so
    <a_i^2> = (Phi^T C S C Phi)_ii.  Equipartition gives kT for every mode;
    THEORY.md section 6 quotes the ratio to kT of the highest mode (2.9 for
    lumped noise with consistent drag, 0.046 for an element-constant load).

    Parameters
    ----------
    stiffness, drag : array_like, shape (n, n)
        K and C as in :func:`linear_stationary_covariance`.
    covariance : array_like, shape (n, n)
        Stationary covariance S of u.

    Returns
    -------
    numpy.ndarray, shape (n,)
        Modal energies, modes in order of increasing rate lambda.

    Examples
    --------
    >>> k = np.diag([1.0, 4.0])
    >>> modal_thermal_energies(k, np.eye(2), 0.3 * np.linalg.inv(k)).round(12)
    array([0.3, 0.3])
    """
    k, c = _square_pair(stiffness, drag)
    lam, phi = eigh(k, c)
    proj = phi.T @ c
    return lam * np.einsum("ij,jk,ik->i", proj, np.asarray(covariance, dtype=float), proj)
