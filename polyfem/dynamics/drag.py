"""Viscous drag (Rayleigh damping) of the filament and its noise factor.

The seed paper uses Rayleigh damping C = alpha M + beta K with alpha = zeta/(rho A)
and beta = 0, i.e. C = zeta times the "mass" form: translational drag zeta per
unit length (pN s/um^2) on x and y, and, through the rotary inertia rho I of M,
a rotational drag zeta I/A per unit length (pN s) on the section rotation.

Drag coefficient (per unit length, isotropic), slender-body formula
(Doi & Edwards 1986; seed paper eq. zeta):

    zeta = 4 pi eta / ln(L/d)

Matrices: "lumped" (nodal quadrature, diagonal; the default, because its
relaxation times are closer to the continuum at N = 20: tests/test_beam_modes.py)
or "consistent" (exact integration of the P1 x P1 form). Both satisfy
fluctuation-dissipation with the matched noise of :mod:`polyfem.dynamics.noise`.

Rotational drag choices (``rotational``):

* ``"rayleigh"``: zeta I/A, the seed paper's Rayleigh value (physical spin drag
  of the section; relaxation ~1e-10 s, far below any practical step).
* ``"none"``: 0, rotations quasi-static (each step puts them at their
  conditional equilibrium given the positions).
* a number: the rotational drag per unit length in pN s.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Union

import numpy as np

from ..errors import ParameterError, check_choice, check_real

__all__ = ["slender_body_drag", "Drag", "DRAG_KINDS"]

DRAG_KINDS = ("lumped", "consistent")


def slender_body_drag(viscosity: float, length: float, diameter: float) -> float:
    """zeta = 4 pi eta / ln(L/d), pN s/um^2 (eta in pN s/um^2, L and d in um).

    >>> round(slender_body_drag(1e-3, 10.0, 0.025), 7)   # THEORY.md section 5
    0.0020974
    """
    check_real("fluid.viscosity", viscosity, low=0.0, low_open=True, unit="pN s/um^2")
    check_real("filament.length", length, low=0.0, low_open=True, unit="um")
    check_real("section.diameter", diameter, low=0.0, low_open=True, unit="um")
    if length <= math.e * diameter:
        raise ParameterError(
            f"slender-body drag needs L/d > e (ln(L/d) > 1); got L/d = {length / diameter:.3g}: "
            "give the drag coefficient explicitly")
    return 4.0 * math.pi * viscosity / math.log(length / diameter)


@dataclass(frozen=True)
class Drag:
    """Drag model of the filament.

    Parameters
    ----------
    coefficient : float
        Translational drag per unit length zeta, pN s/um^2.
    rotational : "rayleigh", "none" or float
        Rotational drag per unit length (pN s); "rayleigh" = zeta I/A.
    kind : "lumped" or "consistent"
    """

    coefficient: float
    rotational: Union[str, float] = "rayleigh"
    kind: str = "lumped"
    rotational_time: float = 0.0

    def __post_init__(self):
        check_real("fluid.drag", self.coefficient, low=0.0, low_open=True, unit="pN s/um^2")
        check_choice("fluid.drag_matrix", self.kind, DRAG_KINDS)
        if isinstance(self.rotational, str):
            check_choice("fluid.rotational_drag", self.rotational, ["rayleigh", "none", "resolved"])
        else:
            check_real("fluid.rotational_drag", self.rotational, low=0.0, unit="pN s")

    def rotational_coefficient(self, section) -> float:
        """Rotational drag per unit length, pN s."""
        if self.rotational == "resolved":
            return 0.0
        if self.rotational == "rayleigh":
            return self.coefficient * section.second_moment / section.area
        if self.rotational == "none":
            return 0.0
        return float(self.rotational)

    def matrix(self, filament):
        """Assembled drag matrix C (scipy CSR) through the scikit-fem drag form."""
        from ..forms.timoshenko import drag_matrix

        c = drag_matrix(filament.centreline.mesh(), self.coefficient,
                        self.rotational_coefficient(filament.section), self.kind)
        if self.rotational == "resolved":
            c = c + self.rotational_time * _rotational_stiffness(filament)
        return c.tocsr()

    def band(self, filament) -> np.ndarray:
        """C in lower band storage (6, n)."""
        from ..beam import dense_to_band

        return dense_to_band(self.matrix(filament).toarray())

    def noise_factor(self, filament) -> np.ndarray:
        """Lower band factor S (4, n) with S S^T = C (half-bandwidth 3).

        C couples only equal components of neighbouring nodes, so each
        component block (tridiagonal, N+1) is factored separately; a component
        with zero drag gets a zero factor (no noise where there is no drag).
        """
        from scipy.linalg import cholesky_banded

        c = self.matrix(filament).toarray()
        n = c.shape[0]
        s = np.zeros((4, n))
        for comp in range(3):
            idx = np.arange(comp, n, 3)
            block = c[np.ix_(idx, idx)]
            if not np.any(block):
                continue
            tri = np.zeros((2, idx.size))
            tri[0] = np.diagonal(block)
            tri[1, :-1] = np.diagonal(block, -1)
            lower = cholesky_banded(tri, lower=True)
            s[0, idx] = lower[0]
            s[3, idx[:-1]] = lower[1, :-1]  # L[i+1, i] sits 3 DOFs below the diagonal
        return s


def _rotational_stiffness(filament):
    """K_rr: the rotation-rotation block of the linear stiffness (other blocks zero)."""
    import scipy.sparse as sp

    k = filament.linear_stiffness().tocoo()
    keep = (k.row % 3 == 2) & (k.col % 3 == 2)
    return sp.coo_matrix((k.data[keep], (k.row[keep], k.col[keep])), shape=k.shape).tocsr()
