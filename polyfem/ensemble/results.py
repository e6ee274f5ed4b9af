"""What :func:`~polyfem.ensemble.run_ensemble` returns and raises."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from polyfem.errors import ParameterError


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
