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
from __future__ import annotations

import collections
import datetime as _dt
import logging
import math
import multiprocessing
import os
import pickle
import re
import socket
import time
import traceback
import uuid
from concurrent import futures as _cf
from dataclasses import dataclass, field
from typing import Callable, Mapping, Sequence

import numpy as np

from polyfem.errors import ParameterError, check_integer, check_real
from polyfem.seeding import as_seed_sequence, realization_seed, same_stream
from polyfem.statistics import (ensemble_mean, paper_stopping_rule,
                                target_relative_error_reached)
from polyfem.store import MAX_REALIZATION_INDEX, Point, Store

__all__ = [
    "EXECUTORS",
    "EnsembleResult",
    "RealizationError",
    "run_ensemble",
    "paper_rule",
    "target_error_rule",
    "tqdm_progress",
]

logger = logging.getLogger(__name__)

#: Executor names accepted as strings (besides a dask scheduler address).
EXECUTORS = ("serial", "processes", "local-dask")
_MAX_WORKERS = 4096
_ADDRESS = re.compile(r"^([a-z][a-z0-9+]*://\S+|[\w.\-\[\]:]+:\d+)$")


# ---------------------------------------------------------------------------
# results and errors
# ---------------------------------------------------------------------------
class RealizationError(RuntimeError):
    """A realization raised; the finished ones are stored.

    Attributes
    ----------
    index : int
        The failed realization (the lowest failing one the ensemble needed).
    cause : BaseException
        The original exception (also chained as ``__cause__``).
    remote_traceback : str
        Traceback text formatted where the realization ran.
    """

    def __init__(self, index: int, cause: BaseException, remote_traceback: str = ""):
        self.index = index
        self.cause = cause
        self.remote_traceback = remote_traceback
        msg = f"realization {index} failed: {type(cause).__name__}: {cause}"
        if remote_traceback:
            msg += "\n\nTraceback in the worker:\n" + remote_traceback.rstrip()
        super().__init__(msg)

    def __reduce__(self):
        return (type(self), (self.index, self.cause, self.remote_traceback))


@dataclass(frozen=True)
class EnsembleResult:
    """Outcome of :func:`run_ensemble`.

    Attributes
    ----------
    results : list of dict
        One dict per used realization, in index order; values are numpy
        arrays or numpy scalars (a float returned by the task comes back as
        ``numpy.float64``, whether computed now or read from a store).
    indices : list of int
        The realizations used, always ``0..len(results)-1``.
    wall_time : float
        Wall-clock time of the call, s.
    executor : str
        ``"serial"``, ``"processes"``, ``"local-dask"`` or ``"dask:<scheduler address>"``.
    workers : int
        Worker processes (or dask threads) used, at most the number of
        realizations left to compute; 0 if nothing was computed.
    computed : list of int
        Used realizations computed in this call.
    reused : list of int
        Used realizations read from the store.
    unused : list of int
        Realizations beyond the stopping point that finished anyway in this
        call (stored with ``used=False``, not in ``results``).
    stopped_by_rule : bool
        True if ``stop_rule`` ended the ensemble.
    requested : int
        The ``realizations`` argument (upper bound of the ensemble size).
    realization_times : list of float
        Compute time of each used realization, s (NaN for reused ones whose
        time was not stored).
    """

    results: list
    indices: list
    wall_time: float
    executor: str
    workers: int
    computed: list = field(default_factory=list)
    reused: list = field(default_factory=list)
    unused: list = field(default_factory=list)
    stopped_by_rule: bool = False
    requested: int = 0
    realization_times: list = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.results)

    def stack(self, name: str) -> np.ndarray:
        """``numpy.stack`` of observable ``name`` over the used realizations (axis 0)."""
        try:
            return np.stack([np.asarray(r[name]) for r in self.results])
        except KeyError:
            raise ParameterError(
                f"name must be one of the observables {sorted(self.results[0])}; "
                f"got {name!r}") from None


# ---------------------------------------------------------------------------
# running one realization (in the worker)
# ---------------------------------------------------------------------------
@dataclass
class _Outcome:
    index: int
    result: dict | None
    error: BaseException | None
    traceback: str
    elapsed_s: float
    worker: str


def _normalize(raw, index: int, copy: bool = False) -> dict:
    """Task output as {name: ndarray or numpy scalar}; same types as a store read.

    ``copy``: copy arrays (serially, a task that reuses its output buffers
    would otherwise alias every realization to the last one; results that
    travel through pickle are copies already).
    """
    if not isinstance(raw, Mapping):
        raise TypeError(f"task.run({index}, seed) must return a dict of name -> array or "
                        f"number; got {type(raw).__name__}")
    out = {}
    for key, value in raw.items():
        if not isinstance(key, str) or key in ("", ".", "..") or "/" in key:
            raise TypeError(f"task.run({index}, seed) returned the key {key!r}; keys must be "
                            "non-empty strings without '/'")
        a = np.asarray(value)
        if a.dtype.kind not in "biufc":
            raise TypeError(f"task.run({index}, seed) returned {key!r} of dtype {a.dtype}; "
                            "values must be numbers or numeric arrays")
        out[key] = a[()] if a.ndim == 0 else (a.copy() if copy else a)
    return out


def _portable(exc: BaseException) -> BaseException:
    try:
        pickle.loads(pickle.dumps(exc))
        return exc
    except Exception:
        return RuntimeError(f"{type(exc).__name__}: {exc}")


def _execute(task, index: int, seed, copy: bool = False) -> _Outcome:
    worker = f"{socket.gethostname()}:{os.getpid()}"
    t0 = time.perf_counter()
    try:
        result = _normalize(task.run(index, seed), index, copy)
    except Exception as exc:
        return _Outcome(index, None, _portable(exc), traceback.format_exc(),
                        time.perf_counter() - t0, worker)
    return _Outcome(index, result, None, "", time.perf_counter() - t0, worker)


_WORKER_TASK = None


def _init_worker(task) -> None:
    global _WORKER_TASK
    _WORKER_TASK = task


def _execute_in_pool(index: int, seed) -> _Outcome:
    return _execute(_WORKER_TASK, index, seed)


# ---------------------------------------------------------------------------
# backends: submit(index, seed); wait() -> finished outcomes (blocks for >= 1);
# cancel(keep) -> cancel queued ones with index not in keep; drain() -> outcomes of
# what is still running; close(abort)
# ---------------------------------------------------------------------------
class _SerialBackend:
    name = "serial"

    def __init__(self, task):
        self._task = task
        self._queue = collections.deque()
        self.workers = 1

    def __len__(self):
        return len(self._queue)

    def submit(self, index, seed):
        self._queue.append((index, seed))

    def wait(self):
        index, seed = self._queue.popleft()
        return [_execute(self._task, index, seed, copy=True)]

    def cancel(self, keep):
        self._queue = collections.deque(q for q in self._queue if keep(q[0]))

    def drain(self):
        self._queue.clear()
        return []

    def close(self, abort=False):
        self._queue.clear()


class _ProcessBackend:
    name = "processes"

    def __init__(self, task, workers):
        self.workers = workers
        self._pool = _cf.ProcessPoolExecutor(
            max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
            initializer=_init_worker, initargs=(task,))
        self._futures = {}

    def __len__(self):
        return len(self._futures)

    def submit(self, index, seed):
        self._futures[self._pool.submit(_execute_in_pool, index, seed)] = index

    def _collect(self, done):
        out = []
        for fut in sorted(done, key=self._futures.get):
            index = self._futures.pop(fut)
            if fut.cancelled():
                continue
            exc = fut.exception()
            if exc is not None:  # the pool broke (worker killed, unpicklable result ...)
                out.append(_Outcome(index, None, exc, "".join(
                    traceback.format_exception(exc)), math.nan, "?"))
            else:
                out.append(fut.result())
        return out

    def wait(self):
        done, _ = _cf.wait(list(self._futures), return_when=_cf.FIRST_COMPLETED)
        return self._collect(done)

    def cancel(self, keep):
        for fut, index in list(self._futures.items()):
            if not keep(index) and fut.cancel():
                del self._futures[fut]

    def drain(self):
        for fut in list(self._futures):
            if fut.cancel():
                del self._futures[fut]
        done, _ = _cf.wait(list(self._futures))
        return self._collect(done)

    def close(self, abort=False):
        self._pool.shutdown(wait=not abort, cancel_futures=True)


class _DaskBackend:
    def __init__(self, task, client, name, workers, owned=()):
        import distributed

        self.name = name
        self.workers = workers
        self._client = client
        self._owned = owned  # (client, cluster) started here, closed in close()
        self._futures = {}
        self._token = uuid.uuid4().hex[:8]
        self._task = client.scatter(task, broadcast=True, hash=False)
        self._completed = distributed.as_completed()

    def __len__(self):
        return len(self._futures)

    def submit(self, index, seed):
        fut = self._client.submit(_execute, self._task, index, seed, pure=False,
                                  key=f"polyfem-realization-{index:06d}-{self._token}")
        self._futures[fut.key] = (fut, index)
        self._completed.add(fut)

    def wait(self):
        batch = [next(self._completed)]
        batch += self._completed.next_batch(block=False) if self._completed.has_ready() else []
        out = []
        for fut in batch:
            if fut.key not in self._futures:
                continue  # cancelled earlier
            _, index = self._futures.pop(fut.key)
            if fut.status == "finished":
                out.append(fut.result())
            elif fut.status == "cancelled":
                continue
            else:
                exc = fut.exception()
                out.append(_Outcome(index, None, _portable(exc), "".join(
                    traceback.format_exception(exc)), math.nan, "?"))
        return sorted(out, key=lambda o: o.index)

    def cancel(self, keep):
        drop = [(k, f) for k, (f, i) in self._futures.items() if not keep(i)]
        if drop:
            self._client.cancel([f for _, f in drop])
            for k, _ in drop:
                del self._futures[k]

    def drain(self):
        # running dask tasks cannot be interrupted; their results are dropped
        self.cancel(lambda i: False)
        return []

    def close(self, abort=False):
        try:
            self.cancel(lambda i: False)
            self._client.cancel([self._task])
        finally:
            for obj in self._owned:
                obj.close()


def _dask_client_type():
    try:
        import distributed
    except ImportError:  # pragma: no cover - distributed is a dependency
        return None
    return distributed.Client


def _resolve_executor(executor, workers):
    """Validate executor/workers; return (kind, workers, client_or_address)."""
    if workers is not None:
        workers = check_integer("workers", workers, low=1, high=_MAX_WORKERS)
    if isinstance(executor, str):
        if executor == "serial":
            if workers not in (None, 1):
                raise ParameterError(
                    f"workers must be 1 (or None) for the serial executor; got {workers}")
            return "serial", 1, None
        if executor in ("processes", "local-dask"):
            return executor, workers if workers is not None else (os.cpu_count() or 1), None
        if _ADDRESS.match(executor):
            return "address", workers, executor
        raise ParameterError(
            "executor must be one of 'serial', 'processes', 'local-dask', a dask scheduler "
            f"address such as 'tcp://host:8786', or a distributed.Client; got {executor!r}")
    client_type = _dask_client_type()
    if client_type is not None and isinstance(executor, client_type):
        return "client", workers, executor
    raise ParameterError(
        "executor must be one of 'serial', 'processes', 'local-dask', a dask scheduler "
        f"address such as 'tcp://host:8786', or a distributed.Client; got {executor!r}")


def _start_backend(kind, workers, target, task):
    if kind == "serial":
        return _SerialBackend(task)
    if kind == "processes":
        return _ProcessBackend(task, workers)
    import distributed

    if kind == "local-dask":
        cluster = distributed.LocalCluster(n_workers=workers, threads_per_worker=1,
                                           processes=True, dashboard_address=":0")
        try:
            client = distributed.Client(cluster)
        except BaseException:
            cluster.close()
            raise
        owned = (client, cluster)
        name = "local-dask"
    elif kind == "address":
        try:
            client = distributed.Client(target, timeout="20s")
        except (OSError, TimeoutError) as exc:
            raise ParameterError(
                f"executor: cannot connect to the dask scheduler at {target!r}: {exc}") from None
        owned = (client,)
        name = f"dask:{client.scheduler.address}"
    else:
        client, owned = target, ()
        name = f"dask:{client.scheduler.address}"
    try:
        threads = sum(client.nthreads().values()) or 1
        return _DaskBackend(task, client, name, workers or threads, owned)
    except BaseException:
        for obj in owned:
            obj.close()
        raise


def _resolve_store(store, seed):
    """Return (point or None, root SeedSequence)."""
    point = None
    if store is not None:
        if isinstance(store, Store):
            if len(store) != 1:
                raise ParameterError(
                    f"store {store.path} holds {len(store)} sweep points; pass one of them, "
                    "store.point(k)")
            point = store.point(0)
        elif isinstance(store, Point):
            point = store
        else:
            raise ParameterError(
                f"store must be a polyfem.store.Point (or a single-point Store); got {store!r}")
        if point.store.closed:
            raise ParameterError(f"store {point.store.path} is closed")
        if not point.store.writable:
            raise ParameterError(f"store {point.store.path} is open read-only; open it with "
                                 "mode 'a'")
    if seed is None:
        if point is None:
            raise ParameterError("seed must be given (an integer in [0, 2**128) or a "
                                 "SeedSequence) when no store is given")
        return point, point.seed
    root = as_seed_sequence(seed)
    if point is not None and not same_stream(root, point.seed):
        raise ParameterError(
            f"refusing to mix: point {point.index} of {point.store.path} uses the stream "
            f"(entropy {point.seed.entropy}, spawn_key {point.seed.spawn_key}); got "
            f"(entropy {root.entropy}, spawn_key {root.spawn_key}); pass seed=None to use "
            "the store's")
    return point, root


def _check_callable(name, value):
    if value is not None and not callable(value):
        raise ParameterError(f"{name} must be callable or None; got {value!r}")


# ---------------------------------------------------------------------------
# the driver
# ---------------------------------------------------------------------------
def run_ensemble(task, realizations: int, seed=None, *, executor="serial", workers=None,
                 store=None, progress=None, stop_rule=None, min_realizations: int = 2,
                 on_result=None, max_in_flight: int | None = None) -> EnsembleResult:
    """Run independent realizations of ``task`` and collect them in index order.

    Parameters
    ----------
    task : object
        Has ``run(index, seed) -> dict[str, ndarray | float]`` computing one
        realization from ``numpy.random.default_rng(seed)``.  Picklable for
        the parallel executors (standard pickle for ``"processes"``).
    realizations : int
        Number of realizations N_R in [1, 1000000]; with ``stop_rule``, the
        most that will be run.
    seed : int or numpy.random.SeedSequence, optional
        Root seed in [0, 2**128) (or a sweep point's stream from
        :func:`polyfem.seeding.point_seed`); realization ``i`` uses
        ``realization_seeds(seed, ...)[i]``.  Optional with ``store``: the
        store's stream for that point is used, and a different one is refused.
    executor : str or distributed.Client
        ``"serial"``, ``"processes"``, ``"local-dask"``, a dask scheduler
        address, or a ``distributed.Client`` (module docstring).
    workers : int, optional
        Worker processes for ``"processes"``/``"local-dask"`` (default: all
        cores, ``os.cpu_count()``); 1 or None for ``"serial"``; for an existing
        dask cluster it only sets how many realizations are kept in flight
        (default: the cluster's thread count).
    store : polyfem.store.Point, optional
        Results are written there as each realization finishes.  Completed
        realizations already stored are not recomputed: their stored arrays
        are used, so a resumed run gives the same final result bitwise.
        Half-written realizations are deleted and redone.  At the end every
        stored realization gets ``used=True/False`` and a timing record is
        appended (:meth:`~polyfem.store.Point.write_timing`).
    progress : callable, optional
        ``progress(done, total, elapsed_s)`` after each finished realization
        (``elapsed_s`` in s since the call); see :func:`tqdm_progress`.
    stop_rule : callable, optional
        ``stop_rule(results_in_index_order) -> bool``; True means enough.
        Evaluated in this process; it must be a deterministic function of
        the results it is given for the ensemble to be executor independent.
        See :func:`paper_rule` and :func:`target_error_rule`.
    min_realizations : int
        The rule is first evaluated on this many realizations (default 2).
    on_result : callable, optional
        ``on_result(index, result)`` for each used realization, called in
        index order as the contiguous prefix grows (reused ones included).
    max_in_flight : int, optional
        Realizations submitted but not finished at any time (default: twice
        the workers; 1 serially).

    Returns
    -------
    EnsembleResult

    Raises
    ------
    ParameterError
        Bad arguments, before any work starts.
    RealizationError
        A realization raised (the finished ones are stored).

    Examples
    --------
    >>> class Walk:
    ...     def run(self, index, seed):
    ...         return {"x": np.cumsum(np.random.default_rng(seed).normal(size=4))}
    >>> res = run_ensemble(Walk(), 3, seed=42)
    >>> res.indices, res.results[2]["x"].shape
    ([0, 1, 2], (4,))
    """
    # -- validation: nothing below starts work until every argument is checked
    n = check_integer("realizations", realizations, low=1, high=MAX_REALIZATION_INDEX + 1)
    if not callable(getattr(task, "run", None)):
        raise ParameterError(f"task must have a method run(index, seed); got {task!r}")
    kind, workers, target = _resolve_executor(executor, workers)
    min_realizations = check_integer("min_realizations", min_realizations, low=1, high=n)
    for name, value in (("stop_rule", stop_rule), ("progress", progress),
                        ("on_result", on_result)):
        _check_callable(name, value)
    if max_in_flight is not None:
        max_in_flight = check_integer("max_in_flight", max_in_flight, low=1)
    point, root = _resolve_store(store, seed)
    if kind != "serial":
        _check_picklable(task, kind)

    t0 = time.perf_counter()
    started = _dt.datetime.now(_dt.timezone.utc).isoformat()
    results: dict[int, dict] = {}
    times: dict[int, float] = {}
    reused: list[int] = []
    if point is not None:
        dropped = point.discard_incomplete()
        if dropped:
            logger.info("discarded %d half-written realizations of %s point %d",
                        len(dropped), point.store.path, point.index)
        for i in point.completed_indices():
            if i < n:
                r = point.read_realization(i)
                results[i] = r.arrays
                times[i] = float(r.attrs.get("elapsed_s", math.nan))
                reused.append(i)

    state = _Prefix(n, stop_rule, min_realizations, on_result)
    computed: list[int] = []
    failures: dict[int, _Outcome] = {}
    backend = None
    status = "interrupted"

    def elapsed():
        return time.perf_counter() - t0

    def accept(outcome: _Outcome):
        i = outcome.index
        if outcome.error is not None:
            failures[i] = outcome
            return
        results[i] = outcome.result
        times[i] = outcome.elapsed_s
        computed.append(i)
        if point is not None:
            point.write_realization(i, outcome.result, {
                "elapsed_s": float(outcome.elapsed_s), "worker": outcome.worker,
                "seed_spawn_key": np.array(realization_seed(root, i).spawn_key, dtype=np.int64)})

    try:
        if progress is not None:
            progress(len(results), n, 0.0)
        state.advance(results)
        todo = collections.deque(i for i in range(n) if i not in results)
        if state.stop is None and todo:
            if kind in ("processes", "local-dask"):
                workers = min(workers, len(todo))  # no idle processes to start
            backend = _start_backend(kind, workers, target, task)
            limit = max_in_flight or (1 if kind == "serial" else 2 * backend.workers)
            while state.stop is None:
                first_fail = min(failures) if failures else None
                if first_fail is not None and state.prefix >= first_fail:
                    break
                while todo and len(backend) < limit and (first_fail is None
                                                         or todo[0] < first_fail):
                    i = todo.popleft()
                    backend.submit(i, realization_seed(root, i))
                for outcome in backend.wait():
                    accept(outcome)
                    if progress is not None:
                        progress(len(results), n, elapsed())
                if failures:
                    # only realizations before the first failure can still matter
                    first_fail = min(failures)
                    backend.cancel(lambda i: i < first_fail)
                state.advance(results)
            backend.cancel(lambda i: False)
            for outcome in backend.drain():
                accept(outcome)
        if state.stop is None:  # the prefix reached a failed realization
            first = min(failures)
            out = failures[first]
            status = "failed"
            raise RealizationError(first, out.error, out.traceback) from out.error
        status = "completed"
        used = list(range(state.stop))
    finally:
        if backend is not None:
            backend.close(abort=status == "interrupted")
        if point is not None and point.store.writable:
            _record(point, status, kind, backend, elapsed(), started, n, state,
                    computed, reused, times)

    unused = sorted(i for i in computed if i >= len(used))
    if progress is not None and state.stopped_by_rule:
        progress(len(used), len(used), elapsed())
    return EnsembleResult(
        results=[results[i] for i in used], indices=used, wall_time=elapsed(),
        executor=backend.name if backend is not None else _name(kind, target),
        workers=backend.workers if backend is not None else 0,
        computed=sorted(i for i in computed if i < len(used)),
        reused=sorted(i for i in reused if i < len(used)), unused=unused,
        stopped_by_rule=state.stopped_by_rule, requested=n,
        realization_times=[times.get(i, math.nan) for i in used])


class _Prefix:
    """The contiguous prefix of finished realizations and the stopping rule."""

    def __init__(self, n, stop_rule, min_realizations, on_result):
        self.n = n
        self.prefix = 0
        self.stop = None
        self.stopped_by_rule = False
        self._rule = stop_rule
        self._min = min_realizations
        self._on_result = on_result

    def advance(self, results):
        while self.stop is None and self.prefix in results:
            i = self.prefix
            if self._on_result is not None:
                self._on_result(i, results[i])
            self.prefix += 1
            if self._rule is not None and self.prefix >= self._min:
                if self._rule([results[j] for j in range(self.prefix)]):
                    self.stop = self.prefix
                    self.stopped_by_rule = True
                    return
            if self.prefix == self.n:
                self.stop = self.n


def _name(kind, target):
    if kind in ("serial", "processes", "local-dask"):
        return kind
    if kind == "address":
        return f"dask:{target}"
    return f"dask:{target.scheduler.address}"


def _check_picklable(task, kind):
    if kind == "processes":
        dumps = pickle.dumps
    else:
        try:
            import cloudpickle
            dumps = cloudpickle.dumps
        except ImportError:  # pragma: no cover - cloudpickle comes with distributed
            dumps = pickle.dumps
    try:
        dumps(task)
    except Exception as exc:
        raise ParameterError(
            f"task must be picklable for executor {kind!r} (a module-level class, no "
            f"lambdas or open files); pickling {type(task).__name__} failed: {exc}") from None


def _record(point, status, kind, backend, wall, started, n, state, computed, reused, times):
    try:
        if status == "completed":
            point.mark_used(range(state.stop))
        comp_times = [times[i] for i in computed if math.isfinite(times.get(i, math.nan))]
        point.write_timing({
            "started_utc": started,
            "status": status,
            "executor": backend.name if backend is not None else kind,
            "workers": backend.workers if backend is not None else 0,
            "wall_s": wall,
            "realizations_requested": n,
            "realizations_used": state.stop if status == "completed" else None,
            "stopped_by_rule": state.stopped_by_rule,
            "realizations_computed": len(computed),
            "realizations_reused": len(reused),
            "mean_realization_s": (sum(comp_times) / len(comp_times)) if comp_times else None,
        })
    except Exception:  # never mask the run's own outcome
        logger.exception("could not record the timing of the run in %s", point.store.path)


# ---------------------------------------------------------------------------
# stopping rules
# ---------------------------------------------------------------------------
class _ObservableRule:
    """Per-realization scalar ``observable_fn(result)``, cached along the prefix."""

    def __init__(self, observable_fn):
        if not callable(observable_fn):
            raise ParameterError(f"observable_fn must be callable; got {observable_fn!r}")
        self._fn = observable_fn
        self._objects: list = []
        self._values: list = []

    def values(self, results: Sequence) -> list:
        cached = len(self._objects)
        same = cached <= len(results) and (cached == 0 or (
            results[0] is self._objects[0] and results[cached - 1] is self._objects[-1]))
        if not same:  # a different ensemble: start over
            self._objects, self._values = [], []
        for r in results[len(self._objects):]:
            v = self._fn(r)
            v = v.value if hasattr(v, "value") and hasattr(v, "standard_error") else v
            self._objects.append(r)
            self._values.append(float(v))
        return self._values


class _PaperRule(_ObservableRule):
    def __init__(self, observable_fn, window, tolerance):
        super().__init__(observable_fn)
        self.window = check_integer("window", window, low=1)
        self.tolerance = check_real("tolerance", tolerance, low=0.0, low_open=True)

    def __call__(self, results) -> bool:
        v = np.asarray(self.values(results))
        running = np.cumsum(v) / np.arange(1, v.size + 1)
        return paper_stopping_rule(list(running), self.window, self.tolerance)

    def __repr__(self):
        return f"paper_rule({self._fn!r}, window={self.window}, tolerance={self.tolerance})"


class _TargetErrorRule(_ObservableRule):
    def __init__(self, observable_fn, target):
        super().__init__(observable_fn)
        self.target = check_real("target", target, low=0.0, low_open=True)

    def __call__(self, results) -> bool:
        v = self.values(results)
        if len(v) < 2:
            return False
        return target_relative_error_reached(ensemble_mean(v), self.target)

    def __repr__(self):
        return f"target_error_rule({self._fn!r}, target={self.target})"


def paper_rule(observable_fn: Callable, window: int = 5, tolerance: float = 0.03):
    """Stopping rule of the seed paper on the ensemble mean of an observable.

    The running estimate after n realizations is the mean of
    ``observable_fn(result_i)`` over i < n (e.g. each realization's mean
    square tip deflection, um^2); the rule holds when each of the last
    ``window`` additions changed it by less than ``tolerance`` (relative),
    :func:`polyfem.statistics.paper_stopping_rule`.  Not an error bar: see
    its docstring; prefer :func:`target_error_rule`.

    Parameters
    ----------
    observable_fn : callable
        ``observable_fn(result) -> float`` (or an Estimate, its value is used).
    window, tolerance
        5 and 3 % in the paper.

    Returns
    -------
    callable
        A ``stop_rule`` for :func:`run_ensemble` (needs ``window + 1`` realizations).
    """
    return _PaperRule(observable_fn, window, tolerance)


def target_error_rule(observable_fn: Callable, target: float):
    """Stop when the ensemble mean of an observable has relative SE <= ``target``.

    The SE is the scatter of the per-realization values, s / sqrt(n)
    (:func:`polyfem.statistics.ensemble_mean`), which is right for
    independent realizations whatever their internal correlation.  The
    first few realizations give a noisy SE, so set ``min_realizations`` of
    :func:`run_ensemble` (e.g. 10) to avoid stopping on a lucky small scatter.

    Parameters
    ----------
    observable_fn : callable
        ``observable_fn(result) -> float``.
    target : float
        Relative standard error, e.g. 0.03 for 3 %.
    """
    return _TargetErrorRule(observable_fn, target)


# ---------------------------------------------------------------------------
# progress
# ---------------------------------------------------------------------------
class _TqdmProgress:
    def __init__(self, kwargs):
        self._kwargs = {"desc": "realizations", "unit": "realization", **kwargs}
        self._bar = None
        self._closed = False

    def __call__(self, done: int, total: int, elapsed_s: float) -> None:
        if self._closed:
            return
        if self._bar is None:
            from tqdm import tqdm

            self._bar = tqdm(total=total, initial=done, **self._kwargs)
        bar = self._bar
        if bar.total != total:  # a stopping rule ended the ensemble early
            bar.total = total
        if done > bar.n:
            bar.update(done - bar.n)  # update() refreshes by itself
        elif done < bar.n:  # realizations beyond the stop no longer count
            bar.n = done
            bar.refresh()
        if done >= total:
            self.close()

    def close(self) -> None:
        """Close the bar (done automatically when the ensemble is complete)."""
        self._closed = True
        if self._bar is not None:
            self._bar.close()


def tqdm_progress(**tqdm_kwargs):
    """A ``progress`` callable for :func:`run_ensemble` drawing a tqdm bar.

    Shows realizations done out of the total, the rate and the estimated
    time left (realizations reused from a store count as done from the
    start and do not distort the rate).  Meant for the command line; the
    library itself never prints.  Keyword arguments go to ``tqdm.tqdm``
    (e.g. ``disable=True``, ``file=sys.stderr``, ``desc="lp sweep"``).
    """
    return _TqdmProgress(tqdm_kwargs)
