"""Compiled thermal noise: the impulses of one step and the discrete-FDT stress noise.

The thermal impulse of a step of length h (docs/model.md, THEORY.md section 6) is

    xi = sqrt(2 kT h) [S z + sum_e G_e z_e + L_i (z_x, z_y)_i]
         + sqrt((2 theta - 1) kT) h sum_e sqrt(l0) B_e^T L_e z'_e

with z, z_e, z'_e standard normals and

* S (4, n) the lower band factor of the constant drag, S S^T = C_0;
* G_e (nel, 6, m) the element factors of the element part of the drag
  (shear-rate damping), sum_e G_e G_e^T = C_e;
* L_i the 2 x 2 Cholesky factor of node i's anisotropic translational drag
  (:func:`polyfem.kernels.drag._anisotropic_drag` writes it);
* the last term the optional discrete fluctuation-dissipation correction
  (B_e the element strain gradients, L_e L_e^T = D_e the section tangent),
  which makes the linear modes' stationary covariance exactly kT K^-1 at every
  h and theta.

The first three give the covariance 2 kT h C of the drag actually used. The
functions here write unit-variance parts; the caller scales them. The layout of
the standard normals in a noise row is owned on the Python side by
:mod:`polyfem.dynamics.noise`.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .banded import lower_matvec
from .element import MODE_FAST, element_strain_gradients


@njit(cache=True, nogil=True)
def _impulse(sband, efac, z, out):
    """out = S z[:n] + sum_e G_e z[n + m e : n + m (e + 1)] (unit-variance impulse)."""
    n = out.shape[0]
    lower_matvec(sband, z[:n], out)
    nel = efac.shape[0]
    m = efac.shape[2]
    if m == 0:
        return
    for e in range(nel):
        i0 = 3 * e
        for c in range(m):
            zc = z[n + m * e + c]
            for i in range(6):
                out[i0 + i] += efac[e, i, c] * zc


@njit(cache=True, nogil=True)
def _anisotropic_impulse(nodefac, z, out):
    """Add the translational noise L_i (z_x, z_y) of every node (z at its x, y slots)."""
    for i in range(nodefac.shape[0]):
        zx = z[3 * i]
        zy = z[3 * i + 1]
        out[3 * i] += nodefac[i, 0] * zx
        out[3 * i + 1] += nodefac[i, 1] * zx + nodefac[i, 2] * zy


@njit(cache=True, nogil=True)
def _unit_impulse(sband, efac, nodefac, anisotropic, z, out):
    """out = the unit-variance drag impulse S z + sum_e G_e z_e (+ L_i z_i if anisotropic)."""
    _impulse(sband, efac, z, out)
    if anisotropic:
        _anisotropic_impulse(nodefac, z, out)


@njit(cache=True, nogil=True)
def _fdt_impulse(q, h, theta, kT, l0, params, response, measure, channels, z, out, work, grad,
                 stiff):
    """Discrete-FDT correction impulse sqrt((2 theta - 1) kT) h sum_e sqrt(l0) B^T L z_e,
    restricted to the strain channels (eps, gamma, kappa) with channels[i] = 1."""
    nel = l0.shape[0]
    amp = math.sqrt(max(2.0 * theta - 1.0, 0.0) * kT) * h
    for i in range(out.shape[0]):
        out[i] = 0.0
    if measure == MODE_FAST and channels[0] == 0.0 and channels[1] == 0.0:
        # bending only (linear law): B_kappa = (0,0,-1/l0,0,0,1/l0), L = sqrt(EI)
        for e in range(nel):
            v = amp * math.sqrt(l0[e] * params[e, 2]) * channels[2] * z[3 * e + 2] / l0[e]
            out[3 * e + 2] -= v
            out[3 * e + 5] += v
        return
    for e in range(nel):
        element_strain_gradients(q, e, l0[e], params[e], response, measure, grad, stiff, work)
        s0, s1, s2 = _channel_factor_times(stiff, channels, z[3 * e], z[3 * e + 1],
                                           z[3 * e + 2])
        scale = amp * math.sqrt(l0[e])
        i0 = 3 * e
        for i in range(6):
            out[i0 + i] += scale * (grad[0, i] * s0 + grad[1, i] * s1 + grad[2, i] * s2)


@njit(cache=True, nogil=True)
def _channel_cholesky(stiff, channels):
    """Lower Cholesky factor (l00, l10, l11, l20, l21, l22) of the section tangent
    ``stiff`` (3 x 3, clipped to its positive part) restricted to the strain channels
    with channels[i] = 1 (stiff is overwritten with the restriction)."""
    for i in range(3):
        for j in range(3):
            stiff[i, j] *= channels[i] * channels[j]
    l00 = math.sqrt(max(stiff[0, 0], 0.0))
    l10 = stiff[1, 0] / l00 if l00 > 0 else 0.0
    l11 = math.sqrt(max(stiff[1, 1] - l10 * l10, 0.0))
    l20 = stiff[2, 0] / l00 if l00 > 0 else 0.0
    l21 = (stiff[2, 1] - l20 * l10) / l11 if l11 > 0 else 0.0
    l22 = math.sqrt(max(stiff[2, 2] - l20 * l20 - l21 * l21, 0.0))
    return l00, l10, l11, l20, l21, l22


@njit(cache=True, nogil=True)
def _channel_factor_times(stiff, channels, z0, z1, z2):
    """L z for L the Cholesky factor of :func:`_channel_cholesky`."""
    l00, l10, l11, l20, l21, l22 = _channel_cholesky(stiff, channels)
    return (l00 * z0, l10 * z0 + l11 * z1, l20 * z0 + l21 * z1 + l22 * z2)


#: The implicit step's predictor sets an element's shear strain to its shifted rest value
#: where the shear is stiffer than the bending at the element scale, Timoshenko parameter
#: 12 EI/(k_sGA l0^2) below this (the stiff limit holds there; where the shear is soft its
#: target is not where the step ends).
SHEAR_PREDICTOR_PHI = 1.0


@njit(cache=True, nogil=True)
def _fdt_stress_offset(q, theta, kT, l0, params, response, measure, channels, z, offset,
                       work, grad, stiff):
    """The discrete-FDT correction in follower form: per-element stress offsets
    s_e = sqrt((2 theta - 1) kT/l0) L_e z_e/theta (pN; pN um for bending) into
    offset[:, :3], L_e L_e^T = D_e the section tangent at q restricted to the corrected
    channels, and the rest-strain shifts (D_e^-1 s_e) of the axial strain into
    offset[:, 3] and of the shear strain into offset[:, 4], the implicit step's predictor
    (NaN where the channel is not corrected, and for the shear of an element with
    12 EI/(k_sGA l0^2) >= :data:`SHEAR_PREDICTOR_PHI`).
    Held in the implicit step's energy as -l0 s_e . strain_e(q') (the rest strains
    shifted by D_e^-1 s_e), they give the impulse h theta l0 B_e(q')^T s_e: the dead
    impulse of :func:`_fdt_impulse` to first order, but along the strain gradients at
    the new state, so a large axial or shear offset does not act on the bending modes
    as a random geometric stiffness (docs/model.md section 5)."""
    nel = l0.shape[0]
    amp = math.sqrt(max(2.0 * theta - 1.0, 0.0) * kT) / theta
    if measure == MODE_FAST:
        # the linear law: D = diag(EA, kGA, EI), s_i = amp sqrt(D_ii/l0) z_i
        for e in range(nel):
            scale = amp / math.sqrt(l0[e])
            for i in range(3):
                offset[e, i] = (scale * math.sqrt(params[e, i]) * channels[i] * z[3 * e + i])
            offset[e, 3] = (offset[e, 0] / params[e, 0] if channels[0] != 0.0 else np.nan)
            stiff_shear = 12.0 * params[e, 2] < SHEAR_PREDICTOR_PHI * params[e, 1] * l0[e] ** 2
            offset[e, 4] = (offset[e, 1] / params[e, 1] if channels[1] != 0.0 and stiff_shear
                            else np.nan)
        return
    for e in range(nel):
        element_strain_gradients(q, e, l0[e], params[e], response, measure, grad, stiff, work)
        l00, l10, l11, l20, l21, l22 = _channel_cholesky(stiff, channels)
        scale = amp / math.sqrt(l0[e])
        w0 = scale * z[3 * e] if l00 > 0 else 0.0
        w1 = scale * z[3 * e + 1] if l11 > 0 else 0.0
        w2 = scale * z[3 * e + 2] if l22 > 0 else 0.0
        offset[e, 0] = l00 * w0
        offset[e, 1] = l10 * w0 + l11 * w1
        offset[e, 2] = l20 * w0 + l21 * w1 + l22 * w2
        # D^-1 s = L^-T w (its axial component)
        r2 = w2 / l22 if l22 > 0 else 0.0
        r1 = (w1 - l21 * r2) / l11 if l11 > 0 else 0.0
        r0 = (w0 - l10 * r1 - l20 * r2) / l00 if l00 > 0 else 0.0
        offset[e, 3] = r0 if channels[0] != 0.0 else np.nan
        stiff_shear = 12.0 * stiff[2, 2] < SHEAR_PREDICTOR_PHI * stiff[1, 1] * l0[e] ** 2
        offset[e, 4] = r1 if channels[1] != 0.0 and stiff_shear else np.nan
