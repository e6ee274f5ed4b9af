"""The compiled chain-proposal step of the 3-D Brownian dynamics (public entry).

The implementation is :mod:`polyfem.rod3d._compiled_step`; its on-disk cache is keyed by
every source it compiles in (the step, the 3-D element :mod:`polyfem.rod3d.kernel` and
polyfem's banded Cholesky :mod:`polyfem.kernels.banded`), so an edited element is never
served stale.
"""
from __future__ import annotations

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
           "factor_step_matrices", "friction_band", "project_to_hinged"]
