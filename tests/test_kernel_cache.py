"""The on-disk kernel cache is keyed by the content of every kernel source, so a
kernel edit can never be served by a stale compiled caller (numba itself checks
only each function's own file)."""
import shutil

from numba.core import config

import polyfem.kernels as kernels
from polyfem.kernels import _cache, element, hinged_batched, hinged_manifold, stepper


def test_fingerprint_changes_with_any_kernel_source(tmp_path):
    copies = []
    for p in _cache.kernel_sources():
        q = tmp_path / p.name
        shutil.copy(p, q)
        copies.append(q)
    before = _cache.source_fingerprint(copies)
    assert before == _cache.source_fingerprint()
    element_copy = next(q for q in copies if q.name == "element.py")
    element_copy.write_text(element_copy.read_text() + "\n# edited\n")
    assert _cache.source_fingerprint(copies) != before


def test_kernels_are_cached_under_the_fingerprinted_directory():
    directory = _cache.cache_directory()
    assert _cache.source_fingerprint() in directory
    for fn in (element.beam_force_tangent, stepper.fill_normals, kernels.cholesky,
               hinged_manifold.run_block, hinged_batched._run_serial):
        cache = getattr(fn, "_cache", None)
        path = getattr(cache, "_cache_path", None)
        if path is None:  # NUMBA_DISABLE_JIT or an unwritable cache directory
            continue
        assert path.startswith(directory), (fn, path)
    assert config.CACHE_DIR != directory  # numba's global setting was restored
