"""Chain coordinates of a 3-D rod and their tangent maps (the linear chain proposal).

Chain coordinates z = (x_0, R_0 ... R_N, g_0 ... g_{N-1}): the first node's
position, every node's rotation, and every element's *material chord*
g_e = R_r,e^T (x_{e+1} - x_e)/l0 = E1 + Gamma_e (R_r,e the midpoint triad). The
positions are rebuilt from node 0, x_{e+1} = x_e + l0 R_r,e g_e. For fixed
rotations the map (x_0, g) -> x is linear with determinant l0^(3N), so Lebesgue
measure on positions times Haar measure on rotations is, up to a constant,
Lebesgue measure on (x_0, g) times Haar measure on rotations; and the elastic
energy is exactly quadratic in g (the translational strains are g - E1).

Increments: dz = (u_0, theta_i spatial spins, dg_e). The tangent map T = dq/dz
(q the node coordinates, spatial increments) and its inverse are O(N):

    omega_r,e = theta_e + M_e (theta_{e+1} - theta_e),
    M_e = (1/2) R_e J_l(Phi_e/2) J_l(Phi_e)^-1 R_e^T        (spin of R_r,e)
    T:     u_{e+1} - u_e = omega_r,e x d_e + l0 R_r,e dg_e
    T^-1:  dg_e = R_r,e^T (u_{e+1} - u_e + d_e x omega_r,e)/l0

*Anchor.* The chain is placed by an anchor point x_a = sum_i a_i x_i with fixed weights
a_i (sum 1) instead of node 0: for fixed rotations (x_a, g) -> x is still linear with a
constant determinant, so the measure statement above holds for any fixed a. a = e_0
(``anchor=None``) is node 0, which must be used when node 0 is held (grafted, hinged);
free rods use the friction-weighted centroid, a_i proportional to the nodal lengths:
the chain map's second-order position error (chords carried by finitely turned triads),
which the reverse proposal density sees in the friction metric, is then centred, i.e.
shifted by the translation that minimises its friction-weighted square, instead of
growing from one end (docs/model3d.md section 3, with the measured acceptance).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .rotations import (
    exp_quaternion,
    left_jacobian_batch,
    log_quaternion,
    quaternion_conjugate,
    quaternion_multiply,
    rotation_matrix,
)

__all__ = ["ChainGeometry", "chain_geometry", "apply_chain_increment", "MAX_TURN"]

#: the largest node turn |theta_i| of a chain increment (rad); a proposal beyond it is
#: rejected (outside the chart of one step). Below pi exp is one-to-one on a node's
#: increment, so every state has one preimage and -theta_i from y is the exact inverse.
MAX_TURN = 0.9 * np.pi


def _cross(a, b):
    """Row-wise cross product (numpy.cross is slow on small arrays)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


@dataclass
class ChainGeometry:
    """Per-element quantities of a state: midpoint triads (N, 3, 3), chords d (N, 3),
    material chords g (N, 3), spin maps M (N, 3, 3)."""

    triads: np.ndarray
    chords: np.ndarray
    material_chords: np.ndarray
    spin_maps: np.ndarray
    l0: np.ndarray

    def to_chain(self, dq, anchor=None):
        """T^-1: node increments (n, 6) -> (u_a (3,), theta (n, 3), dg (N, 3)); u_a the
        increment of the anchor point (module docstring: ``anchor`` the weights a (n,),
        None for node 0)."""
        dq = np.asarray(dq, float).reshape(-1, 6)
        u, th = dq[:, :3], dq[:, 3:]
        om = th[:-1] + np.einsum("eij,ej->ei", self.spin_maps, th[1:] - th[:-1])
        dd = u[1:] - u[:-1] + _cross(self.chords, om)
        dg = np.einsum("eji,ej->ei", self.triads, dd) / self.l0[:, None]
        ua = u[0].copy() if anchor is None else np.asarray(anchor, float) @ u
        return ua, th.copy(), dg

    def to_nodes(self, ua, theta, dg, anchor=None):
        """T: chain increments -> node increments (n, 6) (``anchor`` as in
        :meth:`to_chain`)."""
        om = theta[:-1] + np.einsum("eij,ej->ei", self.spin_maps, theta[1:] - theta[:-1])
        dd = _cross(om, self.chords) + self.l0[:, None] * np.einsum("eij,ej->ei",
                                                                      self.triads, dg)
        u = np.empty((theta.shape[0], 3))
        u[0] = ua
        u[1:] = ua + np.cumsum(dd, axis=0)
        if anchor is not None:
            u += ua - np.asarray(anchor, float) @ u
        return np.concatenate([u, theta], axis=1)


def _midpoint(q):
    q1 = q[:-1]
    q2 = q[1:] * np.where(np.sum(q[:-1] * q[1:], axis=1) < 0, -1.0, 1.0)[:, None]
    p = q1 + q2
    qm = p / np.linalg.norm(p, axis=1, keepdims=True)
    phi = log_quaternion(quaternion_multiply(quaternion_conjugate(q1), q2))
    return q1, qm, phi


def chain_geometry(positions, quaternions, element_lengths) -> ChainGeometry:
    """The :class:`ChainGeometry` of a state."""
    x = np.asarray(positions, float)
    q = np.asarray(quaternions, float)
    q1, qm, phi = _midpoint(q)
    rr = rotation_matrix(qm)
    r1 = rotation_matrix(q1)
    d = x[1:] - x[:-1]
    l0 = np.asarray(element_lengths, float)
    g = np.einsum("eji,ej->ei", rr, d) / l0[:, None]
    m = 0.5 * r1 @ left_jacobian_batch(0.5 * phi) @ left_jacobian_batch(phi, inverse=True) \
        @ np.swapaxes(r1, 1, 2)
    return ChainGeometry(rr, d, g, m, l0)


def apply_chain_increment(positions, quaternions, geometry: ChainGeometry, u0, theta, dg,
                          anchor=None):
    """The state reached by the chain increment: exp(theta_i) q_i, g + dg, the positions
    rebuilt from node 0 at x_0 + u_0 and, with weights ``anchor`` (module docstring),
    translated so that the anchor point moves by u0: sum a_i y_i = sum a_i x_i + u0.
    Returns (positions, quaternions)."""
    q = quaternion_multiply(exp_quaternion(theta), quaternions)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    _, qm, _ = _midpoint(q)
    rr = rotation_matrix(qm)
    g = geometry.material_chords + dg
    d = geometry.l0[:, None] * np.einsum("eij,ej->ei", rr, g)
    x = np.empty_like(np.asarray(positions, float))
    x[0] = positions[0] + u0
    x[1:] = x[0] + np.cumsum(d, axis=0)
    if anchor is not None:
        a = np.asarray(anchor, float)
        x += (a @ positions + u0) - a @ x
    return np.ascontiguousarray(x), np.ascontiguousarray(q)
