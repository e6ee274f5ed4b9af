"""Ensembles of independent realizations, serially, in processes or on dask.

A *task* is any picklable object with a method

``run(index: int, seed: numpy.random.SeedSequence) -> dict[str, numpy.ndarray | float]``

that computes one whole realization (e.g. one Brownian-dynamics trajectory of
a filament) from its own random stream ``seed`` (pass it to
:func:`numpy.random.default_rng`).  :func:`run_ensemble` runs realizations
``0, 1, 2, ...`` of a task, realization ``i`` always with
``polyfem.seeding.realization_seeds(seed, ...)[i]``, and returns the results
in index order.  Because a realization depends only on (task, seed, index),
the results are bitwise identical whatever the executor and the number of
workers, and an interrupted run stored in a :class:`~polyfem.store.Point`
resumes to the identical final result.

Executors
---------
``"serial"``
    In this process, in index order.
``"processes"``
    :class:`concurrent.futures.ProcessPoolExecutor` with the ``"spawn"``
    start method: fork is unsafe once numba's threading layer, BLAS or dask
    threads run in the parent, and spawn behaves the same on Linux, macOS and
    Windows (forkserver starts faster but does not exist on Windows and
    re-imports ``__main__`` differently).  Each worker receives the task once
    (pool initializer); each submission carries only ``(index, seed)``.  The
    task must therefore be picklable with the standard :mod:`pickle` and its
    class importable in a fresh interpreter, and a script that starts
    processes needs the usual ``if __name__ == "__main__":`` guard.  Workers
    are not limited to one BLAS/numba thread each; set e.g.
    ``OMP_NUM_THREADS=1`` in the environment if the task itself is threaded.
``"local-dask"``
    Starts a ``distributed.LocalCluster(workers, threads_per_worker=1,
    processes=True)`` and closes it afterwards.
a ``distributed.Client``, or a scheduler address (``"tcp://host:8786"``)
    Uses that cluster.  The task is scattered to every worker once
    (``broadcast=True``); realizations are ``client.submit(..., pure=False)``.

Submission is bounded (``max_in_flight``, default twice the number of
workers) so that a stopping rule can cancel the rest.

Stopping rules and determinism
------------------------------
``stop_rule(results) -> bool`` is evaluated only on the contiguous prefix
``0..k-1`` of finished realizations, in index order, for ``k =
min_realizations, min_realizations + 1, ...``; the ensemble is the first
prefix for which it holds (or all ``realizations``).  When it holds, queued
realizations are cancelled.  Those already running finish (processes: the
call waits for them, at most one realization time; dask: they are cancelled
and their results dropped).  Realizations with index >= k that finished
anyway are **stored** in the results file, marked ``used=False``, and are not
part of the result; a later run that needs them reuses them.

Failures
--------
A realization ``j`` that raises only matters if the prefix reaches it, so the
same realizations are used, and the same error is raised, whatever the
executor: nothing beyond ``j`` is submitted any more (queued ones are
cancelled), the realizations before ``j`` still run, and if the stopping
rule does not hold before ``j``, :class:`RealizationError` names the lowest
failed index and chains the original exception.  Everything that finished is
on disk, and a second call with the same store resumes.
"""
from polyfem.ensemble.driver import run_ensemble
from polyfem.ensemble.executors import EXECUTORS
from polyfem.ensemble.progress import tqdm_progress
from polyfem.ensemble.results import EnsembleResult, RealizationError
from polyfem.statistics.stopping import paper_rule, target_error_rule

__all__ = [
    "EXECUTORS",
    "EnsembleResult",
    "RealizationError",
    "run_ensemble",
    "paper_rule",
    "target_error_rule",
    "tqdm_progress",
]
