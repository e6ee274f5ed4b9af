"""Where the compiled kernels are cached on disk: a directory keyed by their sources.

numba's cache (``cache=True``) checks only the source file of each cached
function, not the files of the functions it calls and compiles in: after an
edit of ``element.py`` (an editable install, a plugin author hacking on the
beam), the cached step of ``stepper.py`` would go on running the *old* element
code. polyfem therefore compiles its kernels into a cache directory named after
a SHA-256 of every kernel source file (this package, plus ``polyfem/builtin_law.py``
whose built-in law the element kernel compiles in) and the numba version: any
change to any of them starts a fresh cache. The directory is under
``$NUMBA_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/polyfem/numba`` (default
``~/.cache/polyfem/numba``). If it cannot be created, numba's own in-tree cache is
used, with the limitation above.
"""
from __future__ import annotations

import contextlib
import hashlib
import os
from pathlib import Path
from typing import Iterable, Iterator, Optional

import numba
from numba.core import config

_PACKAGE = Path(__file__).resolve().parent


def kernel_sources() -> list:
    """The source files whose content keys the kernel cache."""
    return sorted(_PACKAGE.glob("*.py")) + [_PACKAGE.parent / "builtin_law.py"]


def source_fingerprint(paths: Optional[Iterable[Path]] = None) -> str:
    """16 hex digits of SHA-256 over the numba version and the files' names and bytes."""
    h = hashlib.sha256(numba.__version__.encode())
    for p in (kernel_sources() if paths is None else paths):
        p = Path(p)
        h.update(p.name.encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def cache_directory() -> str:
    """The kernel cache directory of this source version (not created here)."""
    base = os.environ.get("NUMBA_CACHE_DIR")
    if not base:
        home = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        base = os.path.join(home, "polyfem", "numba")
    return os.path.join(base, f"kernels-{source_fingerprint()}")


@contextlib.contextmanager
def fingerprinted_cache(variant: str = "") -> Iterator[Optional[str]]:
    """Within this block, ``cache=True`` functions are cached in :func:`cache_directory`
    (in its sub-directory ``variant``, if given: a second compilation of the same source
    file, whose index would otherwise collide with the first's, since numba names cache
    files after the source file and the function).

    numba picks a function's cache location when it is decorated, so the kernel
    modules are imported inside this block; numba's global setting is restored
    afterwards (user code keeps its own cache location). Yields None where the directory
    cannot be created (numba's in-tree cache is then used).
    """
    old = config.CACHE_DIR
    path: Optional[str] = cache_directory()
    if variant:
        path = os.path.join(path, variant)
    try:
        os.makedirs(path, exist_ok=True)
        config.CACHE_DIR = path
    except OSError:
        path = None
    try:
        yield path
    finally:
        config.CACHE_DIR = old
