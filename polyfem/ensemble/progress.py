"""A tqdm progress bar for :func:`~polyfem.ensemble.run_ensemble` (tqdm imported lazily).

tqdm is the ``progress`` extra; without it the same callable writes a plain text
line now and then instead of a bar (:class:`_PlainProgress`).
"""
import sys
import time

#: seconds between two plain progress lines (tqdm not installed)
PLAIN_INTERVAL_S = 10.0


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
            try:
                from tqdm import tqdm
            except ImportError:  # the progress extra is not installed: plain lines
                tqdm = _PlainProgress
            self._bar = tqdm(total=total, initial=done, **self._kwargs)
            self._initial = done
            if self._starting:
                self._bar.set_postfix_str(self._starting)
            if isinstance(self._bar, _PlainProgress):
                self._bar.show()  # tqdm draws its bar at once; the first plain line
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


class _PlainProgress:
    """The part of ``tqdm.tqdm`` that :class:`_TqdmProgress` uses, as plain text
    lines ("realizations: 3/48 (... )"): the first, then one every
    :data:`PLAIN_INTERVAL_S` seconds at most, and the last."""

    def __init__(self, total, initial=0, desc="realizations", file=None, disable=False, **_):
        self.total, self.n, self.initial, self.last_print_n = total, initial, initial, initial
        self._desc, self._file, self._disable = desc, file, disable
        self._postfix, self._printed, self._shown, self._note = "", None, None, True

    def show(self):
        """Write the line now."""
        self._print(force=True)

    def _print(self, force=False):
        now = time.monotonic()
        if self._disable or (not force and self._printed is not None
                             and now - self._printed < PLAIN_INTERVAL_S):
            return
        self._printed, self._shown = now, self.n
        line = f"{self._desc}: {self.n}/{self.total}"
        if self._postfix:
            line += f" ({self._postfix})"
        if self._note:  # once: why there is no bar
            line += " [tqdm not installed, no progress bar: pip install 'polyfem-filament[progress]']"
            self._note = False
        print(line, file=self._file if self._file is not None else sys.stderr, flush=True)

    def set_postfix_str(self, text="", refresh=True):
        self._postfix = text

    def reset(self, total=None):
        self.total = total if total is not None else self.total
        self.n = 0

    def update(self, n=1):
        self.n += n
        self._print(force=self.n >= self.total)

    def refresh(self):
        self._print()

    def close(self):
        if self._shown != self.n:
            self._print(force=True)


def tqdm_progress(starting=None, **tqdm_kwargs):
    """A ``progress`` callable for :func:`run_ensemble` drawing a tqdm bar.

    Shows realizations done out of the total, the rate and the estimated
    time left (realizations reused from a store count as done from the
    start and do not distort the rate).  Meant for the command line; the
    library itself never prints.  Keyword arguments go to ``tqdm.tqdm``
    (e.g. ``disable=True``, ``file=sys.stderr``, ``desc="lp sweep"``).
    ``starting``: text shown beside the bar until the first realization is in
    (e.g. that the kernels are being compiled, which the rate cannot know).
    Without tqdm (the ``progress`` extra) it writes plain lines ``desc: done/total``
    to ``file`` (default stderr) instead, at most one per :data:`PLAIN_INTERVAL_S`.
    """
    return _TqdmProgress(tqdm_kwargs, starting)
