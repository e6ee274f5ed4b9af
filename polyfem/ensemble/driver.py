"""The ensemble driver: :func:`run_ensemble`."""
from __future__ import annotations

import collections
import contextlib
import datetime as _dt
import logging
import math
import time

import numpy as np

from polyfem.ensemble.executors import (
    _check_picklable,
    _name,
    _Outcome,
    _resolve_executor,
    _start_backend,
)
from polyfem.ensemble.lifeline import POLL_S, deferred_interrupts, stop_requested
from polyfem.ensemble.results import EnsembleResult, RealizationError
from polyfem.errors import ParameterError, check_integer
from polyfem.seeding import as_seed_sequence, realization_seed, same_stream
from polyfem.store import MAX_REALIZATION_INDEX, Point, Store

logger = logging.getLogger(__name__)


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
        ``"serial"``, ``"processes"``, ``"dask"`` (a local cluster), a dask scheduler
        address, or a ``distributed.Client`` (module docstring).
    workers : int, optional
        Worker processes for ``"processes"``/``"dask"`` (default: the cores
        this process may run on,
        :func:`~polyfem.ensemble.executors.available_cores`); 1 or None for
        ``"serial"``; for an existing dask cluster it only sets how many realizations are kept in flight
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
            if kind in ("processes", "dask"):
                workers = min(workers, len(todo))  # no idle processes to start
            backend = _start_backend(kind, workers, target, task)
            limit = max_in_flight or (1 if kind == "serial" else 2 * backend.workers)
            # with workers, this process only waits and writes: a Ctrl-C then just
            # requests the stop, seen here within POLL_S (an exception raised by the
            # handler could land in a weakref callback and be dropped, or mid-write);
            # serially the realization runs here, and the handler raises at once
            deferral = deferred_interrupts() if kind != "serial" else contextlib.nullcontext()
            with deferral:
                while state.stop is None:
                    if stop_requested():
                        raise KeyboardInterrupt
                    first_fail = min(failures) if failures else None
                    if first_fail is not None and state.prefix >= first_fail:
                        break
                    while todo and len(backend) < limit and (first_fail is None
                                                             or todo[0] < first_fail):
                        i = todo.popleft()
                        backend.submit(i, realization_seed(root, i))
                    for outcome in backend.wait(timeout=POLL_S):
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
    except KeyboardInterrupt:
        # keep what finished while we were interrupted, then stop the workers
        if backend is not None:
            for outcome in backend.harvest():
                if outcome.error is None and outcome.index not in results:
                    accept(outcome)
        raise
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
