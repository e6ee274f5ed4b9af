"""The compiled chain-proposal step, with an on-disk cache keyed by every source it uses.

numba's cache checks only the file of each cached function, not the files of the
functions it compiles in (polyfem.kernels._cache explains the failure this caused in
2-D). The step (:mod:`polyfem.rod3d._compiled_step`) compiles in the 3-D element
(:mod:`polyfem.rod3d.kernel`) and polyfem's banded Cholesky
(:mod:`polyfem.kernels.banded`), so it is compiled into a cache directory named after a
SHA-256 of those three files and the numba version (next to the 2-D kernels' cache).
"""
from __future__ import annotations

import contextlib
import os
from pathlib import Path

from numba.core import config

from ..kernels._cache import cache_directory, source_fingerprint

_HERE = Path(__file__).resolve().parent
SOURCES = [_HERE / "_compiled_step.py", _HERE / "kernel.py",
           _HERE.parent / "kernels" / "banded.py"]


@contextlib.contextmanager
def _keyed_cache():
    old = config.CACHE_DIR
    base = os.path.dirname(cache_directory())
    path = os.path.join(base, f"rod3d-{source_fingerprint(SOURCES)}")
    try:
        os.makedirs(path, exist_ok=True)
        config.CACHE_DIR = path
    except OSError:
        pass
    try:
        yield
    finally:
        config.CACHE_DIR = old


with _keyed_cache():
    from ._compiled_step import chain_state, chain_step, factor_step_matrices

__all__ = ["SOURCES", "chain_state", "chain_step", "factor_step_matrices"]
