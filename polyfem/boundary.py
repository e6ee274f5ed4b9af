"""Boundary conditions as sets of fixed degrees of freedom.

Built-in kinds (THEORY.md section 1):

* ``free``: no constraint (two rigid-body modes diffuse freely).
* ``hinged``: both end nodes held in y; x and rotation free (the seed paper's
  hinged ends "allowed to move along the x-axis").
* ``grafted``: node 0 clamped in x, y and rotation; the tip is free.
* custom: any per-node constraint, e.g. ``{0: ("x", "y"), -1: ("y",)}``.

Fixed DOFs keep the value of the initial state (the reference configuration
unless the caller moves them).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterable, Mapping, Tuple

import numpy as np

from .errors import ParameterError
from .geometry import COMPONENTS, DOF_PER_NODE

__all__ = ["BoundaryConditions", "BOUNDARY_KINDS"]

BOUNDARY_KINDS = ("free", "hinged", "grafted")


@dataclass(frozen=True)
class BoundaryConditions:
    """Per-node constraints.

    Parameters
    ----------
    kind : str
        "free", "hinged", "grafted" or "custom".
    constraints : mapping node -> tuple of components
        Components are "x", "y", "rotation"; negative node indices count from
        the tip (-1 is the last node).
    """

    kind: str = "free"
    constraints: Mapping[int, Tuple[str, ...]] = field(default_factory=dict)

    @classmethod
    def free(cls):
        return cls("free", {})

    @classmethod
    def hinged(cls):
        return cls("hinged", {0: ("y",), -1: ("y",)})

    @classmethod
    def grafted(cls):
        return cls("grafted", {0: ("x", "y", "rotation")})

    @classmethod
    def custom(cls, constraints: Mapping[int, Iterable[str]]):
        return cls("custom", {int(k): tuple(v) for k, v in constraints.items()})

    @classmethod
    def from_name(cls, kind: str):
        if kind not in BOUNDARY_KINDS:
            raise ParameterError(
                f"boundary.kind must be one of {', '.join(repr(k) for k in BOUNDARY_KINDS)}; got {kind!r}")
        return getattr(cls, kind)()

    def fixed_dofs(self, n_nodes: int) -> np.ndarray:
        """Sorted global indices of the fixed DOFs for a chain of ``n_nodes`` nodes."""
        dofs = set()
        for node, comps in self.constraints.items():
            idx = node + n_nodes if node < 0 else node
            if not 0 <= idx < n_nodes:
                raise ParameterError(
                    f"boundary constraint node must be in [-{n_nodes}, {n_nodes - 1}]; got {node}")
            for c in comps:
                if c not in COMPONENTS:
                    raise ParameterError(
                        f"boundary constraint component must be one of {sorted(COMPONENTS)}; got {c!r}")
                dofs.add(DOF_PER_NODE * idx + COMPONENTS[c])
        return np.array(sorted(dofs), dtype=np.int64)

    def fixed_mask(self, n_nodes: int) -> np.ndarray:
        """Boolean mask over the 3 n_nodes DOFs, True where fixed."""
        m = np.zeros(DOF_PER_NODE * n_nodes, dtype=bool)
        m[self.fixed_dofs(n_nodes)] = True
        return m
