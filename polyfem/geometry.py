"""Reference geometry of the filament: the scikit-fem line mesh of arc length.

The reference (stress-free) configuration is straight along x:
node i sits at arc length s_i, position (s_i, 0), rotation 0. The mesh is the
reference arc length only; the current planar geometry (x, y, rotation per
node) is tracked by polyfem in a DOF vector laid out ``dof = 3*node + comp``
with comp 0 = x (um), 1 = y (um), 2 = cross-section rotation psi (rad,
unbounded: a filament may curl into loops, no wrap-around at +-pi).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ParameterError, check_integer, check_real

__all__ = ["Centreline", "DOF_PER_NODE", "X", "Y", "ROTATION", "COMPONENTS"]

DOF_PER_NODE = 3
X, Y, ROTATION = 0, 1, 2
COMPONENTS = {"x": X, "y": Y, "rotation": ROTATION}


@dataclass(frozen=True)
class Centreline:
    """Straight reference centreline of ``length`` um cut into ``elements`` elements.

    Parameters
    ----------
    length : float
        Contour length L, um, > 0.
    elements : int
        Number of 2-node elements N, in [1, 100000].
    nodes : array_like, optional
        Explicit increasing node arc lengths from 0 to L (um), overriding the
        uniform spacing.
    """

    length: float
    elements: int
    nodes: tuple = None

    def __post_init__(self):
        check_real("filament.length", self.length, low=0.0, low_open=True, unit="um")
        check_integer("filament.elements", self.elements, low=1, high=100000)
        if self.nodes is not None:
            s = np.asarray(self.nodes, dtype=float)
            if s.shape != (self.elements + 1,) or not np.all(np.diff(s) > 0) \
                    or not np.isclose(s[0], 0.0) or not np.isclose(s[-1], self.length):
                raise ParameterError(
                    f"filament.nodes must be {self.elements + 1} increasing arc lengths from 0 "
                    f"to {self.length} um")
            object.__setattr__(self, "nodes", tuple(float(v) for v in s))

    @property
    def arc_length(self) -> np.ndarray:
        """Node arc lengths s_i, um, shape (N+1,)."""
        if self.nodes is not None:
            return np.asarray(self.nodes)
        return np.linspace(0.0, self.length, self.elements + 1)

    @property
    def element_lengths(self) -> np.ndarray:
        """Reference element lengths l0_e, um, shape (N,)."""
        return np.diff(self.arc_length)

    @property
    def n_nodes(self) -> int:
        return self.elements + 1

    @property
    def n_dofs(self) -> int:
        return DOF_PER_NODE * (self.elements + 1)

    def reference_state(self) -> np.ndarray:
        """DOF vector of the straight reference configuration, shape (3(N+1),)."""
        q = np.zeros(self.n_dofs)
        q[X::3] = self.arc_length
        return q

    def mesh(self):
        """scikit-fem ``MeshLine`` of the reference arc length (nodes in chain order)."""
        from skfem import MeshLine

        return MeshLine(self.arc_length)

    @staticmethod
    def dof(node: int, component: int) -> int:
        """Global DOF index of ``component`` (X, Y, ROTATION) at ``node``."""
        return DOF_PER_NODE * node + component
