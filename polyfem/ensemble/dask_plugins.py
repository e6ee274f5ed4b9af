"""Dask plugins that end the workers of a local cluster with the polyfem
process that started it (see :mod:`polyfem.ensemble.lifeline`).

A nanny would restart a worker that exits, so the nanny watches the main
process too; the worker, when it sees the main process gone, kills its nanny
and exits.  Registered by the local ``dask`` executor only: a cluster that
the user started belongs to the user.
"""
from __future__ import annotations

import os
import signal
import threading
import time

import distributed

from polyfem.ensemble.lifeline import POLL_S, _alive, _set_pdeathsig, die_with_parent

__all__ = ["DieWithParentNannyPlugin", "DieWithParentPlugin"]


class DieWithParentNannyPlugin(distributed.NannyPlugin):
    """Dask nanny plugin: the nanny exits when the polyfem process that
    started the local cluster dies (it would otherwise restart its worker)."""

    name = "polyfem-die-with-parent-nanny"

    def __init__(self, main_pid: int):
        self.main_pid = main_pid

    def setup(self, nanny):
        if os.getppid() == self.main_pid:
            die_with_parent(self.main_pid)

    def teardown(self, nanny):  # pragma: no cover - nothing to undo
        pass


class DieWithParentPlugin(distributed.WorkerPlugin):
    """Dask worker plugin: the worker exits when the polyfem process that
    started the cluster dies, and takes its nanny with it."""

    name = "polyfem-die-with-parent"

    def __init__(self, main_pid: int):
        self.main_pid = main_pid

    def setup(self, worker):
        nanny = os.getppid()
        if nanny == self.main_pid:  # no nanny
            die_with_parent(self.main_pid)
            return
        if _set_pdeathsig() and os.getppid() != nanny:
            os._exit(1)

        def watch():
            while True:
                if not _alive(self.main_pid):
                    try:
                        os.kill(nanny, signal.SIGKILL)
                    except OSError:
                        pass
                    os._exit(1)
                time.sleep(POLL_S)

        threading.Thread(target=watch, name="polyfem-die-with-parent", daemon=True).start()

    def teardown(self, worker):  # pragma: no cover - nothing to undo
        pass
