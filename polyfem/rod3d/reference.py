"""Numpy reference of the 3-D Simo-Reissner element (textbook matrix form).

The twin of the compiled element :mod:`polyfem.rod3d.kernel`, written
independently: rotation matrices and scipy's matrix logarithm here, quaternion
calculus there. Tests tie the two (energy, strains, force, material stiffness
to ~1e-12; tangent against central differences of this force).

Element (docs/model3d.md, section 1). Two nodes with positions x1, x2 (um)
and section rotations R1, R2 (material frame columns E1 = tangent, E2, E3);
one-point (midpoint) integration over the reference length l0:

    Phi     = log(R1^T R2)                  relative rotation (material), rad
    R_r     = R1 exp(Phi/2)                 midpoint triad (Crisfield & Jelenic 1999)
    Gamma   = R_r^T (x2 - x1)/l0 - E1       (axial strain, shear 2, shear 3)
    K       = Phi / l0                      (twist, curvature 2, curvature 3), 1/um
    W       = l0 [Gamma^T C_G Gamma + K^T C_K K] / 2,  pN um

with C_G = diag(EA, k2 G A, k3 G A) (pN) and C_K = diag(G J, E I2, E I3)
(pN um^2). Variations in spatial spins (delta R_i = hat(theta_i) R_i):

    J_l(Phi) delta Phi = R1^T (theta2 - theta1)
    omega_r            = theta1 + R1 J_l(Phi/2) delta Phi / 2   (spin of R_r)
    delta Gamma        = R_r^T (delta d + hat(d) omega_r) / l0,  d = x2 - x1

so B = d(Gamma, K)/d(dx1, theta1, dx2, theta2) (6 x 12), the internal force
f = l0 B^T (C_G Gamma, C_K K) and the material stiffness K_mat = l0 B^T D B.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from .rotations import exp_matrix, hat, left_jacobian, left_jacobian_inverse, rotation_matrix

__all__ = ["element_reference", "assemble_reference", "spatial_tangent_fd",
           "perturb_state"]


def element_reference(x1, x2, r1, r2, l0, stiffness):
    """Energy (pN um), strains (Gamma, K), force (12,) and B (6, 12) of one element.

    ``stiffness`` = (EA, k2GA, k3GA, GJ, EI2, EI3).
    """
    phi = Rotation.from_matrix(r1.T @ r2).as_rotvec()
    rr = r1 @ exp_matrix(0.5 * phi)
    d = np.asarray(x2, float) - np.asarray(x1, float)
    gamma = rr.T @ d / l0 - np.array([1.0, 0.0, 0.0])
    kappa = phi / l0
    c = np.asarray(stiffness, float)
    strain = np.concatenate([gamma, kappa])
    stress = c * strain
    w = 0.5 * l0 * float(np.dot(strain, stress))
    jinv_r1t = left_jacobian_inverse(phi) @ r1.T          # dPhi/d(theta2 - theta1)
    dom = 0.5 * r1 @ left_jacobian(0.5 * phi) @ jinv_r1t  # d omega_r / d(theta2 - theta1)
    b = np.zeros((6, 12))
    # Gamma rows
    b[0:3, 0:3] = -rr.T / l0
    b[0:3, 6:9] = rr.T / l0
    dh = rr.T @ hat(d) / l0
    b[0:3, 3:6] = dh @ (np.eye(3) - dom)
    b[0:3, 9:12] = dh @ dom
    # K rows
    b[3:6, 3:6] = -jinv_r1t / l0
    b[3:6, 9:12] = jinv_r1t / l0
    f = l0 * b.T @ stress
    return w, strain, f, b


def _unpack(positions, quaternions):
    x = np.asarray(positions, float).reshape(-1, 3)
    q = np.asarray(quaternions, float).reshape(-1, 4)
    return x, q, rotation_matrix(q)


def assemble_reference(positions, quaternions, element_lengths, stiffness):
    """Energy, internal force (6 n,) and dense material stiffness (6 n, 6 n).

    DOF layout ``6*node + (u_x, u_y, u_z, theta_x, theta_y, theta_z)`` in
    spatial increments; ``stiffness`` has shape (N, 6).
    """
    x, q, r = _unpack(positions, quaternions)
    n = x.shape[0]
    energy = 0.0
    force = np.zeros(6 * n)
    kmat = np.zeros((6 * n, 6 * n))
    strains = np.zeros((n - 1, 6))
    for e in range(n - 1):
        w, s, f, b = element_reference(x[e], x[e + 1], r[e], r[e + 1], element_lengths[e],
                                       stiffness[e])
        sl = slice(6 * e, 6 * e + 12)
        energy += w
        force[sl] += f
        kmat[sl, sl] += element_lengths[e] * b.T @ np.diag(stiffness[e]) @ b
        strains[e] = s
    return energy, force, kmat, strains


def perturb_state(positions, quaternions, increment):
    """State after the spatial increment ``(u, psi)`` per node: ``x + u``, ``exp(psi) q``."""
    from .rotations import exp_quaternion, quaternion_multiply

    x = np.asarray(positions, float).reshape(-1, 3)
    q = np.asarray(quaternions, float).reshape(-1, 4)
    v = np.asarray(increment, float).reshape(-1, 6)
    return x + v[:, :3], quaternion_multiply(exp_quaternion(v[:, 3:]), q)


def spatial_tangent_fd(positions, quaternions, element_lengths, stiffness, step=1e-6):
    """dF/d(u, theta) by central differences of the reference force (dense, 6n x 6n)."""
    x, q, _ = _unpack(positions, quaternions)
    m = 6 * x.shape[0]
    k = np.zeros((m, m))
    for j in range(m):
        v = np.zeros(m)
        v[j] = step
        fp = assemble_reference(*perturb_state(x, q, v), element_lengths, stiffness)[1]
        fm = assemble_reference(*perturb_state(x, q, -v), element_lengths, stiffness)[1]
        k[:, j] = (fp - fm) / (2 * step)
    return k
