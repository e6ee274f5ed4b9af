"""Finite rotations: unit quaternions, rotation vectors, exp/log and their Jacobians.

Pure numpy (the numpy reference side; the compiled element in
:mod:`polyfem.rod3d.kernel` has its own scalar versions of the few it needs).

Conventions
-----------
- A quaternion is ``q = (w, x, y, z)`` with ``|q| = 1``; ``q`` and ``-q`` are
  the same rotation. :func:`rotation_matrix` gives ``R(q)`` with ``R v = q v q*``.
- A rotation vector ``psi`` (rad) has angle ``|psi|`` and axis ``psi/|psi|``:
  ``R = exp(hat(psi))`` (Rodrigues). :func:`log_quaternion` returns the
  principal value, ``|psi| <= pi``.
- Increments are *spatial* (left): ``R_new = exp(hat(psi)) R``. A variation of
  ``R`` is a spatial spin ``omega``: ``delta R = hat(omega) R``.
- Left Jacobian (``dexp``): ``exp(hat(psi + d)) = exp(hat(J_l(psi) d)) exp(hat(psi))``
  to first order in ``d``,
  ``J_l(psi) = I + (1 - cos t)/t^2 hat(psi) + (t - sin t)/t^3 hat(psi)^2``, t = |psi|.
- Haar measure in exponential coordinates about any rotation:
  ``d mu = 2 (1 - cos t)/t^2 d^3 psi`` (normalised so that it is 1 at psi = 0),
  :func:`haar_density`.
"""
from __future__ import annotations

import numpy as np

__all__ = ["hat", "quaternion_multiply", "quaternion_conjugate", "rotation_matrix",
           "exp_quaternion", "log_quaternion", "exp_matrix", "left_jacobian",
           "left_jacobian_inverse", "haar_density", "rotate", "hat_batch",
           "left_jacobian_batch"]


def hat(v) -> np.ndarray:
    """Skew matrix of a 3-vector: ``hat(a) b = a x b``."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def quaternion_multiply(a, b) -> np.ndarray:
    """Hamilton product ``a b`` of quaternions (w, x, y, z), broadcasting over leading axes."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    aw, av = a[..., 0], a[..., 1:]
    bw, bv = b[..., 0], b[..., 1:]
    w = aw * bw - np.sum(av * bv, axis=-1)
    cr = np.stack([av[..., 1] * bv[..., 2] - av[..., 2] * bv[..., 1],
                   av[..., 2] * bv[..., 0] - av[..., 0] * bv[..., 2],
                   av[..., 0] * bv[..., 1] - av[..., 1] * bv[..., 0]], axis=-1)
    v = aw[..., None] * bv + bw[..., None] * av + cr
    return np.concatenate([w[..., None], v], axis=-1)


def quaternion_conjugate(q) -> np.ndarray:
    """``q* = (w, -x, -y, -z)``."""
    q = np.array(q, dtype=float)
    q[..., 1:] *= -1.0
    return q


def rotation_matrix(q) -> np.ndarray:
    """3x3 rotation matrix of a unit quaternion (leading axes broadcast)."""
    q = np.asarray(q, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    r = np.empty(q.shape[:-1] + (3, 3))
    r[..., 0, 0] = w * w + x * x - y * y - z * z
    r[..., 0, 1] = 2 * (x * y - w * z)
    r[..., 0, 2] = 2 * (x * z + w * y)
    r[..., 1, 0] = 2 * (x * y + w * z)
    r[..., 1, 1] = w * w - x * x + y * y - z * z
    r[..., 1, 2] = 2 * (y * z - w * x)
    r[..., 2, 0] = 2 * (x * z - w * y)
    r[..., 2, 1] = 2 * (y * z + w * x)
    r[..., 2, 2] = w * w - x * x - y * y + z * z
    return r


def rotate(q, v) -> np.ndarray:
    """``R(q) v`` for quaternions ``q`` (..., 4) and vectors ``v`` (..., 3)."""
    return np.einsum("...ij,...j->...i", rotation_matrix(q), v)


def exp_quaternion(psi) -> np.ndarray:
    """Unit quaternion of the rotation vector ``psi`` (..., 3), rad."""
    psi = np.asarray(psi, dtype=float)
    t = np.linalg.norm(psi, axis=-1)
    half = 0.5 * t
    # sin(t/2)/t, with its series below 1e-4 rad
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(t > 1e-4, np.sin(half) / np.where(t > 0, t, 1.0), 0.5 - t * t / 48.0)
    return np.concatenate([np.cos(half)[..., None], s[..., None] * psi], axis=-1)


def log_quaternion(q) -> np.ndarray:
    """Principal rotation vector (|psi| <= pi) of a unit quaternion (..., 4)."""
    q = np.asarray(q, dtype=float)
    q = np.where(q[..., :1] < 0.0, -q, q)
    w = q[..., 0]
    v = q[..., 1:]
    s = np.linalg.norm(v, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        fac = np.where(s > 1e-8, 2.0 * np.arctan2(s, w) / np.where(s > 0, s, 1.0),
                       2.0 / w * (1.0 - s * s / (3.0 * w * w)))
    return fac[..., None] * v


def exp_matrix(psi) -> np.ndarray:
    """``exp(hat(psi))`` (Rodrigues)."""
    return rotation_matrix(exp_quaternion(psi))


def _coefficients(t):
    """(1 - cos t)/t^2 and (t - sin t)/t^3 with their series at small t."""
    if t < 1e-3:
        t2 = t * t
        return 0.5 - t2 / 24.0 + t2 * t2 / 720.0, 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0
    return (1.0 - np.cos(t)) / t ** 2, (t - np.sin(t)) / t ** 3


def left_jacobian(psi) -> np.ndarray:
    """``J_l(psi)`` (module docstring): d exp at psi in spatial increments."""
    psi = np.asarray(psi, dtype=float)
    a, b = _coefficients(float(np.linalg.norm(psi)))
    h = hat(psi)
    return np.eye(3) + a * h + b * (h @ h)


def left_jacobian_inverse(psi) -> np.ndarray:
    """``J_l(psi)^-1 = I - hat/2 + (1/t^2)(1 - t sin t / (2 (1 - cos t))) hat^2``."""
    psi = np.asarray(psi, dtype=float)
    t = float(np.linalg.norm(psi))
    if t < 1e-3:
        c = 1.0 / 12.0 + t * t / 720.0
    else:
        c = (1.0 - t * np.sin(t) / (2.0 * (1.0 - np.cos(t)))) / t ** 2
    h = hat(psi)
    return np.eye(3) - 0.5 * h + c * (h @ h)


def haar_density(psi) -> np.ndarray:
    """Haar density in rotation-vector coordinates, ``2 (1 - cos t)/t^2`` (1 at t = 0)."""
    t = np.linalg.norm(np.asarray(psi, dtype=float), axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(t > 1e-4, 2.0 * (1.0 - np.cos(t)) / np.where(t > 0, t, 1.0) ** 2,
                        1.0 - t * t / 12.0)


def _coefficients_batch(t):
    t2 = t * t
    small = t < 1e-3
    ts = np.where(small, 1.0, t)
    a = np.where(small, 0.5 - t2 / 24.0 + t2 * t2 / 720.0, (1.0 - np.cos(ts)) / ts ** 2)
    b = np.where(small, 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0, (ts - np.sin(ts)) / ts ** 3)
    c = np.where(small, 1.0 / 12.0 + t2 / 720.0,
                 (1.0 - ts * np.sin(ts) / (2.0 * (1.0 - np.cos(ts)))) / ts ** 2)
    return a, b, c


def hat_batch(v) -> np.ndarray:
    """Skew matrices (..., 3, 3) of vectors (..., 3)."""
    v = np.asarray(v, dtype=float)
    k = np.zeros(v.shape[:-1] + (3, 3))
    k[..., 0, 1], k[..., 0, 2], k[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    return k - np.swapaxes(k, -1, -2)


def left_jacobian_batch(psi, inverse: bool = False) -> np.ndarray:
    """``J_l(psi)`` (or its inverse) for vectors (..., 3): (..., 3, 3)."""
    psi = np.asarray(psi, dtype=float)
    a, b, c = _coefficients_batch(np.linalg.norm(psi, axis=-1))
    h = hat_batch(psi)
    h2 = h @ h
    eye = np.eye(3)
    if inverse:
        return eye - 0.5 * h + c[..., None, None] * h2
    return eye + a[..., None, None] * h + b[..., None, None] * h2
