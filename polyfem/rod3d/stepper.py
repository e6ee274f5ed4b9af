"""The compiled steps of the 3-D Brownian dynamics (public entry): the chain proposal
and the hinged rod's constraint-manifold step.

The implementation is :mod:`polyfem.rod3d._compiled_step` and
:mod:`polyfem.rod3d._compiled_hinged`; its on-disk cache is keyed by every source it
compiles in (the steps, the 3-D element :mod:`polyfem.rod3d.kernel` and
polyfem's banded Cholesky :mod:`polyfem.kernels.banded`), so an edited element is never
served stale.
"""
from __future__ import annotations

from ._compiled_hinged import hinged_step, hinged_tip_gradient, restricted_step_matrices
from ._compiled_step import (
    SOURCES,
    apply_chain_increment,
    chain_state,
    chain_step,
    factor_step_matrices,
    friction_band,
    project_to_hinged,
)

__all__ = ["SOURCES", "apply_chain_increment", "chain_state", "chain_step",
           "factor_step_matrices", "friction_band", "hinged_step", "hinged_tip_gradient",
           "project_to_hinged", "restricted_step_matrices"]
