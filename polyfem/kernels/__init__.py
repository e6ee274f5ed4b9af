"""The compiled-kernel boundary of polyfem.

Everything numba lives in this package (plus the ``response_function``
decorator that plugin authors use). Each kernel has a numpy twin
(:mod:`polyfem.forms.reference`, scipy's banded Cholesky) and a test tying
the two together; ``NUMBA_DISABLE_JIT=1`` runs the same code as Python.

The functions re-exported here take plain contiguous float64 numpy arrays.
Their on-disk cache is keyed by the content of all kernel sources
(:mod:`polyfem.kernels._cache`), so an edited kernel is never served stale.
"""
from ._cache import fingerprinted_cache

# every kernel module is compiled into a cache keyed by all kernel sources (see _cache)
with fingerprinted_cache():
    from . import (  # noqa: F401  (cached alike)
        drag,
        fixman,
        hinged_batched,
        hinged_manifold,
        metropolis,
        metropolis_batched,
        noise,
        rng,
        stepper,
    )
    from .banded import (
        cholesky,
        cholesky_block3,
        cholesky_solve,
        cholesky_solve_block3,
        lower_matvec,
        symmetric_matvec,
    )
    from .element import (
        BANDWIDTH,
        MEASURE_CODES,
        MODE_CUSTOM_LAW,
        MODE_FAST,
        beam_energy,
        beam_force,
        beam_force_tangent,
        element_strain_gradients,
        element_strains,
        make_work,
    )
    from .metropolis import material_band

__all__ = [
    "BANDWIDTH", "MEASURE_CODES", "MODE_CUSTOM_LAW", "MODE_FAST", "make_work", "beam_energy",
    "beam_force", "beam_force_tangent",
    "element_strain_gradients", "element_strains", "cholesky", "cholesky_solve",
    "cholesky_block3", "cholesky_solve_block3",
    "lower_matvec", "symmetric_matvec", "material_band",
]
