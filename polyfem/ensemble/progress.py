"""A tqdm progress bar for :func:`~polyfem.ensemble.run_ensemble` (tqdm imported lazily)."""


class _TqdmProgress:
    def __init__(self, kwargs, starting=None):
        self._kwargs = {"desc": "realizations", "unit": "realization", **kwargs}
        self._bar = None
        self._closed = False
        self._starting = starting
        self._initial = None

    def __call__(self, done: int, total: int, elapsed_s: float) -> None:
        if self._closed:
            return
        if self._bar is None:
            from tqdm import tqdm

            self._bar = tqdm(total=total, initial=done, **self._kwargs)
            self._initial = done
            if self._starting:
                self._bar.set_postfix_str(self._starting)
        bar = self._bar
        if self._starting and done > self._initial:
            # the first realization is in: restart the clock, so that the rate and
            # the time left do not count the compilation
            self._starting = None
            bar.reset(total=total)
            bar.initial = bar.n = bar.last_print_n = done
            bar.set_postfix_str("", refresh=True)
            if done >= total:
                self.close()
            return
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


def tqdm_progress(starting=None, **tqdm_kwargs):
    """A ``progress`` callable for :func:`run_ensemble` drawing a tqdm bar.

    Shows realizations done out of the total, the rate and the estimated
    time left (realizations reused from a store count as done from the
    start and do not distort the rate).  Meant for the command line; the
    library itself never prints.  Keyword arguments go to ``tqdm.tqdm``
    (e.g. ``disable=True``, ``file=sys.stderr``, ``desc="lp sweep"``).
    ``starting``: text shown beside the bar until the first realization is in
    (e.g. that the kernels are being compiled, which the rate cannot know).
    """
    return _TqdmProgress(tqdm_kwargs, starting)
