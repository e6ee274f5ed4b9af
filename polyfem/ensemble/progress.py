"""A tqdm progress bar for :func:`~polyfem.ensemble.run_ensemble` (tqdm imported lazily)."""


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
