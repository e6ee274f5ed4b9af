"""Executors: where realizations run (serially, in processes, on dask).

Every backend has the interface of :class:`Executor`; :func:`_start_backend`
builds one from a validated executor kind (:func:`_resolve_executor`).
"""
from __future__ import annotations

import collections
import contextlib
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
from dataclasses import dataclass
from typing import Mapping

from polyfem.errors import ParameterError, check_integer, require_extra
from polyfem.store import check_name, numeric_array

#: Executor names accepted as strings (besides a dask scheduler address).
EXECUTORS = ("serial", "processes", "dask")
_MAX_WORKERS = 4096
_ADDRESS = re.compile(r"^([a-z][a-z0-9+]*://\S+|[\w.\-\[\]:]+:\d+)$")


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
    for key, value in raw.items():  # the store's rules, checked where the task ran
        check_name(key, f"a key returned by task.run({index}, seed)", TypeError)
        a = numeric_array(value, f"task.run({index}, seed)[{key!r}]", TypeError)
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


def _init_worker(task, parent_pid=None) -> None:
    """Pool initializer: keep the task; leave Ctrl-C to the parent and die with it."""
    global _WORKER_TASK
    _WORKER_TASK = task
    if parent_pid is not None:
        from polyfem.ensemble.lifeline import die_with_parent, ignore_interrupts

        ignore_interrupts()
        die_with_parent(parent_pid)


def _execute_in_pool(index: int, seed) -> _Outcome:
    return _execute(_WORKER_TASK, index, seed)




class Executor:
    """The interface every backend implements (the driver uses only this).

    ``submit(index, seed)`` queues a realization; ``wait(timeout)`` blocks until at
    least one finishes and returns the finished outcomes (``[]`` after
    ``timeout`` s, so that the driver can notice a stop request); ``cancel(keep)``
    cancels queued realizations whose index does not satisfy ``keep``;
    ``drain()`` returns the outcomes of what is still running;
    ``harvest()`` returns, without waiting, the outcomes already finished
    (used on an interrupt, so that nothing finished is lost);
    ``close(abort)`` releases the workers (``abort``: at once, stopping
    running realizations, with every worker process ended when it returns);
    ``len()`` is the number in
    flight; ``name`` and ``workers`` describe the backend.
    """

    name: str
    workers: int

    def __len__(self):  # pragma: no cover - interface
        raise NotImplementedError

    def submit(self, index, seed):  # pragma: no cover - interface
        raise NotImplementedError

    def wait(self, timeout=None):  # pragma: no cover - interface
        raise NotImplementedError

    def cancel(self, keep):  # pragma: no cover - interface
        raise NotImplementedError

    def drain(self):  # pragma: no cover - interface
        raise NotImplementedError

    def harvest(self):
        return []

    def close(self, abort=False):  # pragma: no cover - interface
        raise NotImplementedError


class _SerialBackend(Executor):
    name = "serial"

    def __init__(self, task):
        self._task = task
        self._queue = collections.deque()
        self.workers = 1

    def __len__(self):
        return len(self._queue)

    def submit(self, index, seed):
        self._queue.append((index, seed))

    def wait(self, timeout=None):
        index, seed = self._queue.popleft()
        return [_execute(self._task, index, seed, copy=True)]

    def cancel(self, keep):
        self._queue = collections.deque(q for q in self._queue if keep(q[0]))

    def drain(self):
        self._queue.clear()
        return []

    def close(self, abort=False):
        self._queue.clear()


class _ProcessBackend(Executor):
    name = "processes"

    def __init__(self, task, workers):
        self.workers = workers
        self._pool = _cf.ProcessPoolExecutor(
            max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
            initializer=_init_worker, initargs=(task, os.getpid()))
        self._futures = {}

    def __len__(self):
        return len(self._futures)

    def submit(self, index, seed):
        from polyfem.ensemble.lifeline import children_ignore_interrupts

        if len(getattr(self._pool, "_processes", None) or ()) < self.workers:
            with children_ignore_interrupts():  # a submit may spawn a worker
                fut = self._pool.submit(_execute_in_pool, index, seed)
        else:
            fut = self._pool.submit(_execute_in_pool, index, seed)
        self._futures[fut] = index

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

    def wait(self, timeout=None):
        done, _ = _cf.wait(list(self._futures), timeout=timeout,
                           return_when=_cf.FIRST_COMPLETED)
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

    def harvest(self):
        return self._collect([f for f in self._futures if f.done()])

    def close(self, abort=False):
        if not abort:
            self._pool.shutdown(wait=True, cancel_futures=True)
            return
        # a running realization cannot be cancelled: end the worker processes
        # (the pool has no public handle on them before Python 3.14)
        processes = list((getattr(self._pool, "_processes", None) or {}).values())
        for proc in processes:
            if proc.is_alive():
                proc.terminate()
        deadline = time.monotonic() + 3.0
        for proc in processes:
            proc.join(max(0.0, deadline - time.monotonic()))
            if proc.is_alive():
                proc.kill()
                proc.join(1.0)
        # A worker killed while sending its result leaves the pool's manager thread
        # blocked in recv() for the rest of that message; the parent holds the last
        # write end of that pipe, so closing it turns the wait into an EOF (the pool
        # is then marked broken and its thread ends, instead of hanging at exit).
        writer = getattr(getattr(self._pool, "_result_queue", None), "_writer", None)
        if writer is not None:
            try:
                writer.close()
            except OSError:  # pragma: no cover - already closed
                pass
        manager = getattr(self._pool, "_executor_manager_thread", None)
        self._pool.shutdown(wait=False, cancel_futures=True)
        # let the manager thread finish its teardown now: racing it at interpreter
        # exit makes concurrent.futures write to a closed pipe (a printed traceback)
        if manager is not None:
            manager.join(timeout=5.0)


class _DaskBackend(Executor):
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

    def wait(self, timeout=None):
        if timeout is None:
            batch = [next(self._completed)]
        else:
            deadline = time.monotonic() + timeout
            while not self._completed.has_ready():
                if time.monotonic() >= deadline:
                    return []
                time.sleep(0.05)
            batch = []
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

    def harvest(self):
        out = []
        for key, (fut, index) in list(self._futures.items()):
            if fut.status == "finished":
                del self._futures[key]
                out.append(fut.result())
        return sorted(out, key=lambda o: o.index)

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


@contextlib.contextmanager
def _environment(**values):
    """Environment variables set while child processes are started, then restored."""
    old = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _dask_client_type():
    try:
        import distributed
    except ImportError:  # the cluster extra is not installed: no Client can be given
        return None
    return distributed.Client


def available_cores() -> int:
    """Cores this process may run on (respects CPU affinity, e.g. in containers);
    the default number of workers."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - not on Linux
        return os.cpu_count() or 1


def require_executor(executor) -> None:
    """Refuse, before any work, an executor whose optional package is missing: the
    ``"dask"`` executor and a scheduler address need dask.distributed (the
    ``cluster`` extra); ``"serial"`` and ``"processes"`` need nothing more."""
    if isinstance(executor, str) and (executor == "dask" or _ADDRESS.match(executor)):
        require_extra("distributed", f"the {executor!r} executor")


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
        if executor in ("processes", "dask"):
            require_executor(executor)
            return executor, workers if workers is not None else available_cores(), None
        if _ADDRESS.match(executor):
            require_executor(executor)
            return "address", workers, executor
        raise ParameterError(
            "executor must be one of 'serial', 'processes', 'dask', a dask scheduler "
            f"address such as 'tcp://host:8786', or a distributed.Client; got {executor!r}")
    client_type = _dask_client_type()
    if client_type is not None and isinstance(executor, client_type):
        return "client", workers, executor
    raise ParameterError(
        "executor must be one of 'serial', 'processes', 'dask', a dask scheduler "
        f"address such as 'tcp://host:8786', or a distributed.Client; got {executor!r}")


def _start_backend(kind, workers, target, task):
    if kind == "serial":
        return _SerialBackend(task)
    if kind == "processes":
        return _ProcessBackend(task, workers)
    import distributed

    if kind == "dask":
        from polyfem.ensemble.lifeline import children_ignore_interrupts

        # Ctrl-C is for the parent to handle; the workers log errors only (a stop
        # would otherwise print a warning per cancelled realization)
        with children_ignore_interrupts(), _environment(DASK_LOGGING__DISTRIBUTED="error"):
            cluster = distributed.LocalCluster(n_workers=workers, threads_per_worker=1,
                                               processes=True, dashboard_address=":0")
        try:
            client = distributed.Client(cluster)
            from polyfem.ensemble.dask_plugins import DieWithParentNannyPlugin, DieWithParentPlugin

            client.register_plugin(DieWithParentNannyPlugin(os.getpid()))
            client.register_plugin(DieWithParentPlugin(os.getpid()))
        except BaseException:
            cluster.close()
            raise
        owned = (client, cluster)
        name = "dask"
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


def _name(kind, target):
    if kind in ("serial", "processes", "dask"):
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
