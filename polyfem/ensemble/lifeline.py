"""Worker processes that die with their parent and leave Ctrl-C to it.

A worker computing a long realization must not outlive the run that started
it: when the parent is killed (SIGKILL, a crash, the batch system) nothing
would otherwise stop the worker, which keeps the CPU, and the resource
tracker that shares its pipes, alive for hours.  And a terminal's Ctrl-C,
which reaches every process of the foreground group, must be handled once,
by the parent (which stores what is finished and then stops its workers),
not by each worker with its own traceback.

Workers are started with SIGINT ignored (:func:`children_ignore_interrupts`)
and keep ignoring it; the parent ends them when it is interrupted.  They die
with their parent by two mechanisms, because neither suffices alone:

* On Linux, ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` (through :mod:`ctypes`):
  the kernel kills the worker the moment its parent dies, even while the
  worker is inside a compiled kernel that holds the GIL.
* Everywhere, a daemon thread that polls the parent (every
  :data:`POLL_S` seconds) and exits the process once it is gone (the
  worker has been re-parented); it runs whenever the GIL is free.

Dask workers (a ``LocalCluster`` started by polyfem) get the same through
the plugins of :mod:`polyfem.ensemble.dask_plugins`.
"""
from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import logging
import os
import signal
import sys
import threading
import time

__all__ = ["POLL_S", "ignore_interrupts", "children_ignore_interrupts", "die_with_parent",
           "request_stop", "stop_requested", "clear_stop", "deferred_interrupts",
           "interrupts_deferred"]

logger = logging.getLogger(__name__)

#: seconds between two checks of the parent
POLL_S = 0.5
_PR_SET_PDEATHSIG = 1


def ignore_interrupts() -> None:
    """Ignore SIGINT in this process (call in a worker's main thread)."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


_STOP = threading.Event()


def request_stop() -> None:
    """Ask a running ensemble to stop (what a Ctrl-C handler calls).

    A signal handler that raises KeyboardInterrupt is not enough: raised
    while Python runs a weakref callback or a ``__del__``, the exception is
    printed and dropped.  The ensemble driver also checks this flag at least
    every :data:`POLL_S` s and raises KeyboardInterrupt itself.
    """
    _STOP.set()


def stop_requested() -> bool:
    """True once :func:`request_stop` was called (until :func:`clear_stop`)."""
    return _STOP.is_set()


def clear_stop() -> None:
    _STOP.clear()


_DEFERRED = [0]


@contextlib.contextmanager
def deferred_interrupts():
    """Inside, a Ctrl-C handler that honours :func:`interrupts_deferred` only
    requests the stop (:func:`request_stop`) instead of raising; the code
    inside polls :func:`stop_requested` and raises KeyboardInterrupt itself."""
    _DEFERRED[0] += 1
    try:
        yield
    finally:
        _DEFERRED[0] -= 1


def interrupts_deferred() -> bool:
    """True inside :func:`deferred_interrupts`."""
    return _DEFERRED[0] > 0


@contextlib.contextmanager
def children_ignore_interrupts():
    """Start child processes inside this block so that they ignore SIGINT from
    their first instruction: an ignored signal stays ignored across ``exec``
    (and Python then leaves it so), whereas a handler would be reset.  A
    Ctrl-C that arrives during the block itself (the milliseconds of a
    spawn, the seconds of a dask cluster's start) is not seen by the parent.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _set_pdeathsig() -> bool:
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        return libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0
    except (OSError, AttributeError):  # pragma: no cover - exotic libc
        return False


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # pragma: no cover - exists, not ours
        return True
    return True


def die_with_parent(parent_pid: int, *, then=None) -> None:
    """Make this process exit when ``parent_pid`` (its parent) dies.

    Parameters
    ----------
    parent_pid : int
        The process whose death ends this one: the parent for the
        kernel's parent-death signal, and the one the watchdog polls.
    then : callable, optional
        Called by the watchdog just before it exits the process (e.g. to
        stop a dask nanny that would restart this worker).
    """
    pdeath = _set_pdeathsig() and os.getppid() == parent_pid

    def watch():
        while True:
            if os.getppid() != parent_pid or not _alive(parent_pid):
                if then is not None:
                    try:
                        then()
                    except Exception:  # pragma: no cover - best effort
                        pass
                os._exit(1)
            time.sleep(POLL_S)

    if os.getppid() != parent_pid and not pdeath:
        os._exit(1)  # the parent died before we could watch it
    threading.Thread(target=watch, name="polyfem-die-with-parent", daemon=True).start()
