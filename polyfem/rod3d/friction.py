"""Nodal friction of the 3-D rod: isotropic, or anisotropic (slender-body) translation.

Node i carries the lumped length l_i (half of each adjacent element). Its friction block is

    C_i = blockdiag( l_i [zeta_perp I + (zeta_par - zeta_perp) d_i d_i^T],  zeta_r l_i I )

(translation, pN s/um; rotation, pN s um), d_i = R(q_i) E1 the node's own section director
(Cyron & Wall 2010, as the 2-D model's anisotropic friction; zeta_par = ratio x zeta_perp,
slender body ratio 1/2). The block depends only on the node's own rotation and acts only on
its translation, so the mobility has zero divergence in the (x, rotation vector)
coordinates and the dynamics needs no kBT div M drift (docs/model3d.md section 3.1).

Storage: LAPACK lower band, ``band[k, j] = C[j + k, j]``, three rows (k = 0, 1, 2: the 3 x 3
translation block of a node spans offsets up to 2). The compiled twin is
:func:`polyfem.rod3d._compiled_step.friction_band` (tested equal).
"""
from __future__ import annotations

import numpy as np

__all__ = ["FRICTION_ROWS", "friction_band", "friction_dense", "directors"]

#: rows of the lower band storage of the anisotropic friction (offsets 0, 1, 2)
FRICTION_ROWS = 3


def directors(quaternions) -> np.ndarray:
    """d_i = R(q_i) E1, the first column of each node's rotation matrix, (n, 3)."""
    q = np.asarray(quaternions, dtype=float)
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.stack([w * w + x * x - y * y - z * z, 2 * (x * y + w * z), 2 * (x * z - w * y)],
                    axis=1)


def friction_band(quaternions, node_lengths, perpendicular: float, parallel: float,
                  rotational: float) -> np.ndarray:
    """The nodal friction C(q) in lower band storage, (3, 6 n).

    Parameters
    ----------
    quaternions : (n, 4) unit quaternions of the node frames.
    node_lengths : (n,) lumped lengths l_i, um.
    perpendicular, parallel : zeta_perp, zeta_par per length, pN s/um^2.
    rotational : zeta_r per length, pN s (about every axis).

    With ``parallel == perpendicular`` the off-diagonal entries are exactly zero and the
    diagonal is exactly ``zeta l_i`` (the isotropic friction, bitwise).
    """
    d = directors(quaternions)
    w = np.asarray(node_lengths, dtype=float)
    n = w.size
    dz = parallel - perpendicular
    band = np.zeros((FRICTION_ROWS, 6 * n))
    b = band.reshape(FRICTION_ROWS, n, 6)
    for a in range(3):
        b[0, :, a] = w * (perpendicular + dz * d[:, a] * d[:, a])
        b[0, :, 3 + a] = rotational * w
    b[1, :, 0] = w * (dz * d[:, 1] * d[:, 0])
    b[1, :, 1] = w * (dz * d[:, 2] * d[:, 1])
    b[2, :, 0] = w * (dz * d[:, 2] * d[:, 0])
    return band


def friction_dense(quaternions, node_lengths, perpendicular: float, parallel: float,
                   rotational: float) -> np.ndarray:
    """The same friction as a dense (6 n, 6 n) matrix, written directly from its definition
    (the check of :func:`friction_band`)."""
    d = directors(quaternions)
    w = np.asarray(node_lengths, dtype=float)
    n = w.size
    c = np.zeros((6 * n, 6 * n))
    for i in range(n):
        c[6 * i:6 * i + 3, 6 * i:6 * i + 3] = w[i] * (
            perpendicular * np.eye(3) + (parallel - perpendicular) * np.outer(d[i], d[i]))
        c[6 * i + 3:6 * i + 6, 6 * i + 3:6 * i + 6] = rotational * w[i] * np.eye(3)
    return c


def band_matvec(band, x) -> np.ndarray:
    """A x for a symmetric A in lower band storage ``band[k, j] = A[j + k, j]``."""
    m = x.size
    y = band[0] * x
    for k in range(1, band.shape[0]):
        y[k:] += band[k, : m - k] * x[: m - k]
        y[: m - k] += band[k, : m - k] * x[k:]
    return y
