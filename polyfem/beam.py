"""The filament: geometry, section, material and boundary conditions assembled
into the geometrically exact beam model (energy, internal force, tangent).

Units: um, pN, pN um (energies), rad. DOF layout ``3*node + comp``
(x, y, psi); see :mod:`polyfem.geometry`.
"""
from __future__ import annotations

from typing import Optional, Union

import numpy as np

from . import kernels
from .boundary import BoundaryConditions
from .errors import ParameterError, check_choice, check_real
from .forms.reference import STRAIN_MEASURES
from .geometry import Centreline
from .material import ConstitutiveLaw, Material
from .section import CrossSection, HollowCircle

__all__ = ["Filament", "abaqus_shear_factor"]


def abaqus_shear_factor(element_length, section: CrossSection, scf: float = 0.25):
    """Abaqus's slenderness compensation of the transverse shear stiffness, per element.

    f_p = 1 / (1 + xi SCF l^2 A / (12 I)) with xi = 1 (first-order elements, B21)
    and SCF = 0.25 by default, for each element length l (um):
    THEORY.md section 3.1; Abaqus Analysis User's Guide, "Transverse shear
    stiffness in beams" (:func:`polyfem.theory.abaqus_slenderness_factor` is
    the oracle's independent copy, which the tests compare with this one).
    This is an *emulation of that solver's default*, for testing the
    hypothesis that it explains the seed paper's chi = 6 result; it is not
    physics and is off unless asked for.
    """
    scf = check_real("scf", scf, low=0)
    lengths = np.atleast_1d(np.asarray(element_length, dtype=float))
    if not np.all(lengths > 0):
        raise ParameterError(f"element_length must be > 0 um; got {element_length!r}")
    a, i = float(section.area), float(section.second_moment)
    factors = np.array([1.0 / (1.0 + scf * length * length * a / (12.0 * i))
                        for length in lengths.tolist()])
    return factors.reshape(np.shape(element_length))


class Filament:
    """A planar filament discretised into geometrically exact Timoshenko elements.

    Parameters
    ----------
    length : float
        Contour length L, um.
    elements : int
        Number of 2-node elements N.
    material : Material or ConstitutiveLaw
        A material plugin instance (with ``section``) or a ready section law.
    section : CrossSection, optional
        Default: the microtubule tube (r_o = 12.5 nm, r_i = 7.5 nm).
    boundary : BoundaryConditions or str, optional
        "free" (default), "hinged", "grafted" or a BoundaryConditions.
    strain_measure : {"reissner", "chord"}
        "reissner" (default): geometrically exact strains in the frame of the
        mean section rotation. "chord": Crisfield's chord-frame strains, kept as
        a documented negative control (mesh-dependent thermal shear shortening,
        THEORY.md section 3.3).
    shear_stiffness_factor : array_like, optional
        Per-element factor multiplying k_s G A (e.g. :func:`abaqus_shear_factor`).
    """

    def __init__(self, length: float, elements: int, material: Union[Material, ConstitutiveLaw],
                 section: Optional[CrossSection] = None,
                 boundary: Union[BoundaryConditions, str] = "free",
                 strain_measure: str = "reissner", shear_stiffness_factor=None):
        self.centreline = Centreline(length, elements)
        self.section = section if section is not None else HollowCircle()
        if isinstance(material, ConstitutiveLaw):
            self.material = None
            self.law = material
        elif isinstance(material, Material):
            self.material = material
            self.law = material.constitutive_law(self.section)
        else:
            raise ParameterError("material must be a polyfem.material.Material or ConstitutiveLaw; "
                                 f"got {type(material).__name__}")
        if isinstance(boundary, str):
            boundary = BoundaryConditions.from_name(boundary)
        self.boundary = boundary
        check_choice("strain_measure", strain_measure, list(STRAIN_MEASURES))
        self.strain_measure = strain_measure
        # kernel mode: strain measure bit plus the custom-law bit (see kernels.element)
        from .material import linear_response

        builtin_linear = self.law.linear and self.law.response is linear_response
        self.measure_code = (kernels.MEASURE_CODES[strain_measure]
                             | (0 if builtin_linear else kernels.MODE_CUSTOM_LAW))
        nel = self.centreline.elements
        self.element_lengths = np.ascontiguousarray(self.centreline.element_lengths)
        self.params = np.ascontiguousarray(np.tile(self.law.params, (nel, 1)))
        if shear_stiffness_factor is not None:
            fac = np.broadcast_to(np.asarray(shear_stiffness_factor, dtype=float), (nel,))
            if not np.all(np.isfinite(fac)) or np.any(fac <= 0):
                raise ParameterError("shear_stiffness_factor must be finite and > 0")
            self.params[:, 1] *= fac
        self.fixed_dofs = boundary.fixed_dofs(self.centreline.n_nodes)
        self.free_mask = np.ones(self.n_dofs, dtype=bool)
        self.free_mask[self.fixed_dofs] = False
        self._work = kernels.make_work()

    # -- sizes and reference data ----------------------------------------------------
    @property
    def length(self) -> float:
        return self.centreline.length

    @property
    def elements(self) -> int:
        return self.centreline.elements

    @property
    def n_nodes(self) -> int:
        return self.centreline.n_nodes

    @property
    def n_dofs(self) -> int:
        return self.centreline.n_dofs

    @property
    def axial_stiffness(self) -> float:
        """EA, pN (zero strain, element 0)."""
        return float(self.params[0, 0])

    @property
    def shear_stiffness(self) -> float:
        """k_s G12 A, pN (zero strain, element 0, including any factor)."""
        return float(self.params[0, 1])

    @property
    def bending_stiffness(self) -> float:
        """E1 I, pN um^2."""
        return float(self.params[0, 2])

    def persistence_length(self, kT: float) -> float:
        """lp = EI / kBT, um."""
        return self.bending_stiffness / kT

    def reference_state(self) -> np.ndarray:
        """Straight, stress-free DOF vector."""
        return self.centreline.reference_state()

    # -- energy, force, tangent (compiled kernel) -------------------------------------
    def _q(self, q):
        q = np.ascontiguousarray(q, dtype=np.float64)
        if q.shape != (self.n_dofs,):
            raise ParameterError(f"state must have shape ({self.n_dofs},); got {q.shape}")
        return q

    def energy(self, q) -> float:
        """Elastic energy, pN um."""
        return kernels.beam_energy(self._q(q), self.element_lengths, self.params,
                                   self.law.response, self.measure_code, self._work)

    def internal_force(self, q) -> np.ndarray:
        """dE/dq: pN on translations, pN um on rotations."""
        f = np.empty(self.n_dofs)
        kernels.beam_force(self._q(q), self.element_lengths, self.params, self.law.response,
                           self.measure_code, f, self._work)
        return f

    def force_and_tangent_band(self, q):
        """(energy, force, tangent in lower band storage (6, n))."""
        f = np.empty(self.n_dofs)
        band = np.empty((kernels.BANDWIDTH + 1, self.n_dofs))
        e = kernels.beam_force_tangent(self._q(q), self.element_lengths, self.params,
                                       self.law.response, self.measure_code, f, band, self._work)
        return e, f, band

    def tangent_stiffness(self, q) -> np.ndarray:
        """Consistent tangent d2E/dq2 as a dense symmetric array."""
        _, _, band = self.force_and_tangent_band(q)
        return band_to_dense(band)

    def material_stiffness(self, q) -> np.ndarray:
        """Material (constitutive) part of the tangent, K_m = sum_e l0 B_e^T D_e B_e
        (dense, symmetric positive semi-definite; the geometric part excluded)."""
        band = np.empty((kernels.BANDWIDTH + 1, self.n_dofs))
        kernels.material_band(self._q(q), self.element_lengths, self.params, self.law.response,
                              self.measure_code, band, self._work, np.zeros((3, 6)),
                              np.zeros((3, 3)))
        return band_to_dense(band)

    def strains(self, q) -> np.ndarray:
        """Element strains (eps, gamma, kappa [1/um]), shape (N, 3)."""
        out = np.empty((self.elements, 3))
        kernels.element_strains(self._q(q), self.element_lengths, self.params, self.law.response,
                                self.measure_code, out, self._work)
        return out

    # -- linearised model (scikit-fem forms) ---------------------------------------------
    def linear_stiffness(self):
        """Linear Timoshenko stiffness from the scikit-fem forms (scipy CSR)."""
        from .forms.timoshenko import stiffness_matrix

        return stiffness_matrix(self.centreline.mesh(), self.params[:, 0], self.params[:, 1],
                                self.params[:, 2])

    def describe(self) -> str:
        return (f"Filament(L={self.length} um, N={self.elements}, {self.law!r}, "
                f"boundary={self.boundary.kind}, strains={self.strain_measure})")

    __repr__ = describe


def band_to_dense(band) -> np.ndarray:
    """Dense symmetric matrix from lower band storage."""
    w1, n = band.shape
    a = np.zeros((n, n))
    for k in range(w1):
        idx = np.arange(n - k)
        a[idx + k, idx] = band[k, : n - k]
        a[idx, idx + k] = band[k, : n - k]
    return a


def sparse_to_band(a, bandwidth=kernels.BANDWIDTH) -> np.ndarray:
    """Lower band storage (bandwidth+1, n) of a symmetric scipy sparse matrix
    (entries outside the band must be zero)."""
    coo = a.tocoo()
    n = a.shape[0]
    k = coo.row - coo.col
    if np.any(np.abs(k[coo.data != 0]) > bandwidth):
        raise ValueError(f"matrix has entries outside the half-bandwidth {bandwidth}")
    keep = k >= 0
    band = np.zeros((bandwidth + 1, n))
    np.add.at(band, (k[keep], coo.col[keep]), coo.data[keep])
    return band


def dense_to_band(a, bandwidth=kernels.BANDWIDTH) -> np.ndarray:
    """Lower band storage (bandwidth+1, n) of a symmetric matrix."""
    a = np.asarray(a)
    n = a.shape[0]
    band = np.zeros((bandwidth + 1, n))
    for k in range(bandwidth + 1):
        idx = np.arange(n - k)
        band[k, : n - k] = a[idx + k, idx]
    return band
