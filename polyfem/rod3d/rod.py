"""The 3-D filament: straight reference, section stiffnesses, boundary conditions,
and the compiled element assembled (energy, spatial force, tangents).

Units: um, pN, pN um (energies and moments), rad. State: node positions
(n, 3) and unit quaternions (n, 4) of the section frames (E1 = tangent).
Increments and DOFs are spatial: ``6*node + (u_x, u_y, u_z, th_x, th_y, th_z)``
with ``x -> x + u`` and ``q -> exp(theta) q`` (docs/model3d.md).
"""
from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Optional, Sequence, Union

import numpy as np

from ..errors import ParameterError, check_integer, check_real
from ..material import Material
from ..section import CrossSection, HollowCircle
from . import kernel
from .rotations import exp_quaternion, quaternion_multiply, rotation_matrix

__all__ = ["RodState", "Rod3D", "BOUNDARY_KINDS", "band_to_dense", "restrict_band"]

#: boundary conditions: name -> {node (0 first, -1 last): fixed spatial components}
BOUNDARY_KINDS = {
    "free": {},
    "grafted": {0: (0, 1, 2, 3, 4, 5)},
    # ball joint at the first node with its twist held, roller along x at the last
    "hinged": {0: (0, 1, 2, 3), -1: (1, 2)},
    "hinged-twist-free": {0: (0, 1, 2), -1: (1, 2)},
}


@dataclass
class RodState:
    """Configuration of a 3-D rod: positions (n, 3) um, unit quaternions (n, 4)."""

    positions: np.ndarray
    quaternions: np.ndarray

    def copy(self) -> "RodState":
        return RodState(self.positions.copy(), self.quaternions.copy())

    def incremented(self, increment) -> "RodState":
        """``x + u``, ``exp(theta) q`` for the spatial increment (6 n,) or (n, 6)."""
        v = np.asarray(increment, dtype=float).reshape(-1, 6)
        q = quaternion_multiply(exp_quaternion(v[:, 3:]), self.quaternions)
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        return RodState(self.positions + v[:, :3], np.ascontiguousarray(q))

    def rotated(self, quaternion, origin=None) -> "RodState":
        """The state after a rigid rotation ``quaternion`` about ``origin`` (default 0)."""
        o = np.zeros(3) if origin is None else np.asarray(origin, float)
        r = rotation_matrix(quaternion)
        x = (self.positions - o) @ r.T + o
        q = quaternion_multiply(np.broadcast_to(quaternion, self.quaternions.shape),
                                self.quaternions)
        return RodState(np.ascontiguousarray(x), np.ascontiguousarray(q))

    def frames(self) -> np.ndarray:
        """Rotation matrices (n, 3, 3); column 0 is the section tangent E1."""
        return rotation_matrix(self.quaternions)


def _frame_of(direction) -> np.ndarray:
    """A unit quaternion taking E1 = (1, 0, 0) to ``direction`` (minimal rotation)."""
    t = np.asarray(direction, dtype=float)
    t = t / np.linalg.norm(t)
    e1 = np.array([1.0, 0.0, 0.0])
    c = float(e1 @ t)
    if c < -1.0 + 1e-12:
        return np.array([0.0, 0.0, 0.0, 1.0])
    axis = np.cross(e1, t)
    q = np.concatenate([[1.0 + c], axis])
    return q / np.linalg.norm(q)


class Rod3D:
    """A straight filament discretised into two-node Simo-Reissner elements.

    Parameters
    ----------
    length : float
        Contour length L, um.
    elements : int
        Number of elements N (nodes N + 1).
    material : Material or sequence of 6 floats
        A material plugin (with ``section``), or the section stiffnesses
        (EA, k2GA, k3GA, GJ, EI2, EI3) directly (pN, pN, pN, pN um^2 x 3).
    section : CrossSection, optional
        Default: the microtubule tube.
    boundary : str
        One of :data:`BOUNDARY_KINDS` ("free", "grafted", "hinged",
        "hinged-twist-free"). "hinged" needs ``direction`` along x.
    direction : 3-vector
        Direction of the straight reference (default x); the first node is at ``origin``.
    frame : unit quaternion, optional
        Reference section frame (E1 must be along ``direction``); default: the
        minimal rotation of (1, 0, 0) onto ``direction``.
    """

    def __init__(self, length: float, elements: int,
                 material: Union[Material, Sequence[float]],
                 section: Optional[CrossSection] = None, boundary: str = "free",
                 direction=(1.0, 0.0, 0.0), origin=(0.0, 0.0, 0.0), frame=None):
        self.length = check_real("length", length, low=0.0, low_open=True, unit="um")
        self.elements = check_integer("elements", elements, low=1, high=100000)
        self.section = section if section is not None else HollowCircle()
        if isinstance(material, Material):
            self.material = material
            stiff = material.section_stiffnesses_3d(self.section)
        else:
            self.material = None
            stiff = tuple(float(v) for v in material)
            if len(stiff) != 6:
                raise ParameterError("material must be a Material or the 6 section stiffnesses "
                                     f"(EA, k2GA, k3GA, GJ, EI2, EI3); got {len(stiff)} values")
        if not all(np.isfinite(stiff)) or min(stiff) <= 0:
            raise ParameterError(f"section stiffnesses must be finite and > 0; got {stiff}")
        if boundary not in BOUNDARY_KINDS:
            raise ParameterError(f"boundary must be one of {sorted(BOUNDARY_KINDS)}; got {boundary!r}")
        self.boundary = boundary
        t = np.asarray(direction, dtype=float)
        if t.shape != (3,) or not np.all(np.isfinite(t)) or np.linalg.norm(t) == 0:
            raise ParameterError(f"direction must be a nonzero 3-vector; got {direction!r}")
        self.direction = t / np.linalg.norm(t)
        if boundary.startswith("hinged") and abs(self.direction[0] - 1.0) > 1e-12:
            raise ParameterError("boundary 'hinged' holds global components: direction must be "
                                 f"(1, 0, 0); got {tuple(direction)}")
        self.frame = _frame_of(self.direction) if frame is None else np.asarray(frame, float)
        if abs(rotation_matrix(self.frame)[:, 0] @ self.direction - 1.0) > 1e-10:
            raise ParameterError("frame must map E1 = (1, 0, 0) onto direction")
        self.origin = np.asarray(origin, dtype=float)
        n_el = self.elements
        self.element_lengths = np.full(n_el, self.length / n_el)
        self.stiffness = np.ascontiguousarray(np.tile(np.asarray(stiff, float), (n_el, 1)))
        n = n_el + 1
        self.n_nodes = n
        self.n_dofs = 6 * n
        fixed = []
        for node, comps in BOUNDARY_KINDS[boundary].items():
            base = 6 * (node % n)
            fixed.extend(base + c for c in comps)
        self.fixed_dofs = np.array(sorted(fixed), dtype=np.int64)
        mask = np.ones(self.n_dofs, dtype=bool)
        mask[self.fixed_dofs] = False
        self.free_dofs = np.flatnonzero(mask)
        self._strains = np.zeros((n_el, 6))

    # -- stiffnesses -------------------------------------------------------------------
    @property
    def axial_stiffness(self) -> float:
        """EA, pN."""
        return float(self.stiffness[0, 0])

    @property
    def shear_stiffnesses(self):
        """(k2 G A, k3 G A), pN."""
        return float(self.stiffness[0, 1]), float(self.stiffness[0, 2])

    @property
    def torsional_stiffness(self) -> float:
        """G J, pN um^2."""
        return float(self.stiffness[0, 3])

    @property
    def bending_stiffnesses(self):
        """(E I2, E I3), pN um^2 (deflection along E3, along E2)."""
        return float(self.stiffness[0, 4]), float(self.stiffness[0, 5])

    def node_lengths(self) -> np.ndarray:
        """Lumped length of each node (half of each adjacent element), um."""
        w = np.zeros(self.n_nodes)
        w[:-1] += 0.5 * self.element_lengths
        w[1:] += 0.5 * self.element_lengths
        return w

    # -- state ---------------------------------------------------------------------------
    def reference_state(self) -> RodState:
        """The straight, stress-free state."""
        s = np.concatenate([[0.0], np.cumsum(self.element_lengths)])
        x = self.origin + s[:, None] * self.direction
        q = np.tile(self.frame, (self.n_nodes, 1))
        return RodState(np.ascontiguousarray(x), np.ascontiguousarray(q))

    def _arrays(self, state: RodState):
        x = np.ascontiguousarray(state.positions, dtype=np.float64)
        q = np.ascontiguousarray(state.quaternions, dtype=np.float64)
        if x.shape != (self.n_nodes, 3) or q.shape != (self.n_nodes, 4):
            raise ParameterError(f"state must have positions ({self.n_nodes}, 3) and quaternions "
                                 f"({self.n_nodes}, 4); got {x.shape}, {q.shape}")
        return x, q

    # -- energy, force, tangents (compiled kernel) ---------------------------------------
    def energy(self, state: RodState) -> float:
        """Elastic energy, pN um."""
        x, q = self._arrays(state)
        return kernel.rod_energy(x, q, self.element_lengths, self.stiffness, self._strains)

    def strains(self, state: RodState) -> np.ndarray:
        """Element strains (N, 6): axial, shear 2, shear 3 (-), twist, curvature 2, 3 (1/um)."""
        x, q = self._arrays(state)
        out = np.zeros((self.elements, 6))
        kernel.rod_energy(x, q, self.element_lengths, self.stiffness, out)
        return out

    def internal_force(self, state: RodState) -> np.ndarray:
        """Spatial internal force (6 n,): pN on translations, pN um on rotations."""
        x, q = self._arrays(state)
        f = np.zeros(self.n_dofs)
        kernel.rod_force(x, q, self.element_lengths, self.stiffness, f, self._strains)
        return f

    def force_and_tangents(self, state: RodState):
        """(energy, force, K_s general band (23, 6n), K_mat lower band (12, 6n))."""
        x, q = self._arrays(state)
        f = np.zeros(self.n_dofs)
        ks = np.zeros((2 * kernel.BANDWIDTH + 1, self.n_dofs))
        km = np.zeros((kernel.BANDWIDTH + 1, self.n_dofs))
        e = kernel.rod_force_tangent(x, q, self.element_lengths, self.stiffness, f, ks, km,
                                     self._strains)
        return e, f, ks, km

    def spatial_tangent(self, state: RodState) -> np.ndarray:
        """Dense d(force)/d(spatial increment), (6n, 6n)."""
        return band_to_dense(self.force_and_tangents(state)[2], kernel.BANDWIDTH, kernel.BANDWIDTH)

    def material_stiffness(self, state: RodState) -> np.ndarray:
        """Dense K_mat = sum_e l0 B^T D B, (6n, 6n)."""
        km = self.force_and_tangents(state)[3]
        return band_to_dense(km, kernel.BANDWIDTH, 0, symmetric=True)

    def tip_rotation_vector(self, state: RodState) -> np.ndarray:
        """log(R_tip R_tip,ref^T), the spatial rotation vector of the last node, rad."""
        from .rotations import log_quaternion, quaternion_conjugate

        return log_quaternion(quaternion_multiply(state.quaternions[-1],
                                                  quaternion_conjugate(self.frame)))

    def describe(self) -> str:
        ea, g2, g3, gj, e2, e3 = self.stiffness[0]
        return (f"Rod3D(L={self.length} um, N={self.elements}, EA={ea:.4g} pN, k2GA={g2:.4g}, "
                f"k3GA={g3:.4g} pN, GJ={gj:.4g}, EI2={e2:.4g}, EI3={e3:.4g} pN um^2, "
                f"boundary={self.boundary})")

    __repr__ = describe


def band_to_dense(band, kl: int, ku: int, symmetric: bool = False) -> np.ndarray:
    """Dense matrix from LAPACK band storage (general ``band[ku + i - j, j]``, or lower
    symmetric ``band[i - j, j]`` with ``symmetric=True``)."""
    m = band.shape[1]
    a = np.zeros((m, m))
    if symmetric:
        for k in range(band.shape[0]):
            idx = np.arange(m - k)
            a[idx + k, idx] = band[k, : m - k]
            a[idx, idx + k] = band[k, : m - k]
        return a
    for k in range(-ku, kl + 1):
        j = np.arange(max(0, -k), min(m, m - k))
        a[j + k, j] = band[ku + k, j]
    return a


def restrict_band(band, keep, kl: int, ku: int, symmetric: bool = False) -> np.ndarray:
    """The band storage of ``A[keep][:, keep]`` (same bandwidths; ``keep`` sorted)."""
    keep = np.asarray(keep)
    m = keep.size
    if m and keep[-1] == band.shape[1] - 1 and keep[-1] - keep[0] == m - 1:
        # a trailing contiguous range (free or grafted ends): a slice
        out = np.array(band[:, keep[0]:])
        if not symmetric:
            for k in range(1, ku + 1):
                out[ku - k, :k] = 0.0   # rows before the range
        return out
    rows, cols, src_rows, src_cols = _restriction_indices(
        keep.astype(np.int64).tobytes(), m, kl, ku, symmetric)
    out = np.zeros((kl + 1 if symmetric else kl + ku + 1, m))
    out[rows, cols] = band[src_rows, src_cols]
    return out


@functools.lru_cache(maxsize=64)
def _restriction_indices(keep_bytes, m, kl, ku, symmetric):
    """Index arrays (out rows, out columns, band rows, band columns) of
    :func:`restrict_band` for one ``keep`` (cached: a rod restricts to the same DOFs at
    every step)."""
    keep = np.frombuffer(keep_bytes, dtype=np.int64)
    parts = []
    for k in (range(kl + 1) if symmetric else range(-ku, kl + 1)):
        j = np.arange(max(0, -k), min(m, m - k))
        big_i, big_j = keep[j + k], keep[j]
        d = big_i - big_j
        ok = (d <= kl) if symmetric else (d <= kl) & (d >= -ku)
        row = k if symmetric else ku + k
        parts.append((np.full(ok.sum(), row), j[ok], d[ok] if symmetric else ku + d[ok],
                      big_j[ok]))
    return tuple(np.concatenate([p[i] for p in parts]) for i in range(4))
