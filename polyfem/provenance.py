"""Where a result came from: software versions, source revision, machine, time.

:func:`provenance` returns a JSON-serialisable dict that :mod:`polyfem.store`
writes into every results file, so that a stored number can be traced to the
code and libraries that produced it.
"""
from __future__ import annotations

import datetime as _dt
import importlib.metadata
import os
import platform
import socket
import subprocess
import sys
from pathlib import Path

import polyfem

__all__ = ["PACKAGES", "provenance", "package_versions", "git_revision"]

#: Distributions whose versions are recorded (distribution names as on PyPI).
PACKAGES = ("numpy", "scipy", "numba", "scikit-fem", "h5py", "dask", "distributed")

#: seconds allowed for each git call (a slow network file system must not stall a run)
_GIT_TIMEOUT = 5.0


def package_versions(packages=PACKAGES) -> dict:
    """Installed versions of ``packages`` (None for those not installed).

    Read from the installed distribution metadata; nothing is imported.
    """
    out = {}
    for name in packages:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = None
    return out


def _git(args, cwd: Path):
    try:
        proc = subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True,
                              timeout=_GIT_TIMEOUT, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    if proc.returncode != 0:
        return None
    return proc.stdout


def git_revision(source_dir=None) -> dict:
    """Git revision of the polyfem source tree, if it is a git checkout.

    Parameters
    ----------
    source_dir : path-like, optional
        Directory of the package (default: the directory of ``polyfem``).

    Returns
    -------
    dict
        ``{"revision": sha1 or None, "dirty": bool or None}``.  ``dirty`` is
        True when tracked files differ from HEAD (untracked files are not
        counted, as in ``git describe --dirty``).  Both are None when git is
        not installed, the package is not inside a work tree, or the package
        is not tracked by the enclosing repository (e.g. a wheel installed
        into a virtual environment that happens to live inside some other
        repository).
    """
    pkg = Path(source_dir) if source_dir is not None else Path(polyfem.__file__).parent
    none = {"revision": None, "dirty": None}
    if not pkg.is_dir():
        return none
    # the package's own files must be tracked, not merely lie below a repository
    tracked = _git(["ls-files", "--error-unmatch", "--", "__init__.py"], pkg)
    if tracked is None:
        return none
    head = _git(["rev-parse", "--verify", "HEAD"], pkg)
    if head is None:
        return none
    status = _git(["status", "--porcelain", "--untracked-files=no"], pkg)
    return {"revision": head.strip(),
            "dirty": None if status is None else bool(status.strip())}


def provenance(source_dir=None) -> dict:
    """Provenance record of the running process.

    Parameters
    ----------
    source_dir : path-like, optional
        Where to look for the git checkout (default: the polyfem package).

    Returns
    -------
    dict
        JSON-serialisable, with keys

        ``polyfem``
            ``polyfem.__version__``.
        ``python``, ``python_implementation``, ``executable``
            Interpreter version, implementation (CPython ...) and path.
        ``platform``, ``machine``, ``cpu_count``
            ``platform.platform()``, ``platform.machine()``, ``os.cpu_count()``.
        ``packages``
            ``{name: version or None}`` for numpy, scipy, numba, scikit-fem,
            h5py, dask and distributed.
        ``git_revision``, ``git_dirty``
            See :func:`git_revision` (None outside a git checkout).
        ``hostname``
            ``socket.gethostname()``.
        ``time_utc``
            ISO 8601 UTC time of the call, e.g. ``2026-05-09T07:35:25.123456+00:00``.

    Examples
    --------
    >>> p = provenance()
    >>> p["polyfem"] == polyfem.__version__, sorted(p["packages"])[:2]
    (True, ['dask', 'distributed'])
    """
    git = git_revision(source_dir)
    return {
        "polyfem": polyfem.__version__,
        "python": platform.python_version(),
        "python_implementation": platform.python_implementation(),
        "executable": sys.executable,
        "platform": platform.platform(),
        "machine": platform.machine(),
        "cpu_count": os.cpu_count(),
        "packages": package_versions(),
        "git_revision": git["revision"],
        "git_dirty": git["dirty"],
        "hostname": socket.gethostname(),
        "time_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(),
    }
