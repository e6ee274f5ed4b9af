"""Mean-square displacement of a scalar signal with time-origin averaging.

The seed paper measures the MSD of the end-to-end distance,
<[R(t + tau) - R(t)]^2>, from one time origin per realization
(:func:`msd_single_origin`).  Averaging over all time origins of a stationary
signal uses the same data far better; this module provides

* :class:`MultiTauMSD` -- a streaming multi-tau correlator on log-spaced lags
  (Ramirez, Sukumaran, Vorselaars & Likhtman, J. Chem. Phys. 133:154103,
  2010), memory O(levels x points), cost O(points) per sample;
* :func:`msd_fft` -- the exact time-origin-averaged MSD at every lag, by FFT,
  O(n log n) (the reference in tests);
* :func:`msd_single_origin` -- the seed paper's estimator.

Coarse levels: the averaging bias and what is done about it
-----------------------------------------------------------
The classic multi-tau correlator feeds level l+1 with *averages* of m values
of level l, i.e. level l holds means X_j of blocks of b = m^l samples.  An MSD
of block means is biased, because averaging removes the spread inside each
block: with W_j the variance of the samples inside block j,

    mean_{a in block j+K, c in block j} (x_a - x_c)^2
        = (X_{j+K} - X_j)^2 + W_j + W_{j+K}                         (*)

so (X_{j+K} - X_j)^2 alone misses W_j + W_{j+K}.  Measured: for Brownian
motion (MSD = k) the block-mean MSD at lag K b is K b - (b - 1/b)/3, low by
1/(3K) (4.2 % at the first coarse lag, K = 8, of p = 16, m = 2); for a signal
that relaxes inside a block (AR(1), phi = 0.9, b = 128: MSD plateau 2) it is
0.27 instead of 2 -- the plateau is lost.  Two remedies are implemented
(argument ``mode``):

``"corrected-average"`` (default)
    Each level also carries W_j (combined exactly from its m sub-blocks) and
    accumulates the right-hand side of (*): the estimate at lag K b is the
    mean of (x_a - x_c)^2 over *all* pairs of raw samples with a in block
    j + K and c in block j.  Its expectation is the MSD g smoothed with the
    triangular weights (b - |d|)/b^2 over lags K b + d, |d| < b: exact for
    g linear (Brownian motion) or constant (a plateau), and otherwise off by
    g''(K b) (b^2 - 1)/12, at most 0.09 % of g for an exponential approach
    to a plateau with p = 16, m = 2 (0.34 % with m = 4).  Every sample
    contributes at every level, so its SE stays close to that of the
    all-origins ``msd_fft`` (measured: docs/benchmarks.md, "Measured
    properties of the estimators").
``"decimate"``
    Level l holds the raw samples x[j m^l] and correlates them at lags
    k m^l: exact pairs of raw samples, so at each lag the estimate equals
    ``msd_fft(x[::m**l])[k]`` to rounding, with no smoothing at all.  It
    drops the time origins that are not multiples of m^l: harmless while the
    signal is still correlated over the origin spacing (Brownian motion), but
    in a plateau far beyond the relaxation time the SE grows as
    sqrt(m^l / (2 tau_int)) relative to ``msd_fft``'s (measured:
    docs/benchmarks.md, "Measured properties of the estimators").

Level 0 (lags 1 .. p-1) is identical in both modes and equals ``msd_fft(x)``
at those lags.
"""
from __future__ import annotations

import numpy as np
import scipy.fft
from numba import njit

from polyfem.errors import ParameterError, check_choice, check_integer, check_real

__all__ = [
    "MultiTauMSD",
    "msd_fft",
    "msd_single_origin",
]

_MODES = ("corrected-average", "decimate")


# ---------------------------------------------------------------------------
# kernels: numba hot loop and its numpy twin (tied together by a test)
# ---------------------------------------------------------------------------
# Private to this module for now (STYLE.md puts numba kernels in
# polyfem/kernels/; this one has no other user and may move there unchanged:
# it only takes contiguous float64/int64 arrays and writes into them).
@njit(cache=True)
def _accumulate_kernel(x, points, coarsening, average, block_mean, block_var, pushed,
                       sums, counts):  # pragma: no cover - jitted
    """Feed samples ``x`` to the correlator state, in place.

    Level l holds values v_j (with within-block variances w_j, all zero when
    decimating) in ``block_mean[l, j % points]`` / ``block_var[l, j % points]``.
    A new value at level l is paired with v_{j-k} for the level's lags k
    (1..p-1 at level 0, p/m..p-1 above): (v_j - v_{j-k})^2 + w_j + w_{j-k} is
    added to ``sums[l, k]``.  Then level l+1 receives, when averaging, the
    block of the last m values once (j + 1) % m == 0 (mean, and variance
    combined exactly from the sub-block means and variances), or, when
    decimating, v_j itself when j % m == 0.  Sums are accumulated in arrival
    order, so the result does not depend on how the stream is cut into chunks.
    """
    levels = block_mean.shape[0]
    first = points // coarsening
    for s in range(x.shape[0]):
        v = x[s]
        w = 0.0
        for level in range(levels):
            j = pushed[level]
            slot = j % points
            k0 = 1 if level == 0 else first
            k1 = min(points - 1, j)
            row_mean = block_mean[level]
            row_var = block_var[level]
            for k in range(k0, k1 + 1):
                back = slot - k
                if back < 0:
                    back += points
                d = v - row_mean[back]
                sums[level, k] += d * d + (w + row_var[back])
                counts[level, k] += 1
            row_mean[slot] = v
            row_var[slot] = w
            pushed[level] = j + 1
            if average:
                if (j + 1) % coarsening != 0:
                    break
                acc = 0.0
                for q in range(coarsening - 1, -1, -1):
                    i = slot - q
                    if i < 0:
                        i += points
                    acc += row_mean[i]
                v = acc / coarsening
                acc = 0.0
                for q in range(coarsening - 1, -1, -1):
                    i = slot - q
                    if i < 0:
                        i += points
                    d = row_mean[i] - v
                    acc += row_var[i] + d * d
                w = acc / coarsening
            elif j % coarsening != 0:
                break


def _accumulate_numpy(x, points, coarsening, average, block_mean, block_var, pushed,
                      sums, counts):
    """Numpy twin of :func:`_accumulate_kernel` (vectorised over each chunk).

    Same pairs, same state updates; sums are added per chunk by numpy's
    pairwise summation (and block means by ``mean``), so the result agrees
    with the kernel to rounding, not bitwise.
    """
    levels = block_mean.shape[0]
    first = points // coarsening
    values = np.asarray(x, dtype=np.float64)
    variances = np.zeros_like(values)
    for level in range(levels):
        if values.size == 0:
            break
        j0 = int(pushed[level])
        held = min(j0, points - 1)
        slots = np.arange(j0 - held, j0) % points
        y = np.concatenate([block_mean[level, slots], values])
        u = np.concatenate([block_var[level, slots], variances])
        k0 = 1 if level == 0 else first
        for k in range(k0, points):
            start = max(held, k)
            if start >= y.size:
                continue
            d = y[start:] - y[start - k:y.size - k]
            sums[level, k] += np.sum(d * d + (u[start:] + u[start - k:y.size - k]))
            counts[level, k] += d.size
        new = j0 + np.arange(values.size)
        block_mean[level, new[-points:] % points] = values[-points:]
        block_var[level, new[-points:] % points] = variances[-points:]
        pushed[level] = j0 + values.size
        if average:
            # blocks completed by the new values: positions (in y) of their last member
            ends = np.nonzero((np.arange(j0 - held, j0 + values.size) + 1) % coarsening == 0)[0]
            ends = ends[ends >= held]
            members = ends[:, None] + np.arange(1 - coarsening, 1)[None, :]
            parent = y[members].mean(axis=1)
            spread = u[members] + (y[members] - parent[:, None]) ** 2
            values, variances = parent, spread.mean(axis=1)
        else:
            values = values[(-j0) % coarsening::coarsening]
            variances = np.zeros_like(values)


# ---------------------------------------------------------------------------
# streaming multi-tau correlator
# ---------------------------------------------------------------------------
class MultiTauMSD:
    """Streaming multi-tau estimator of <[x(t + tau) - x(t)]^2>.

    Parameters
    ----------
    levels : int
        Number of levels L (>= 1).  The largest lag is (p - 1) m^(L - 1)
        samples.
    points_per_level : int
        p, lags per level (>= 2, a multiple of ``coarsening``; 16 is usual).
    coarsening : int
        m, block (or decimation) factor between levels (2 or 4 are usual).
    dt : float
        Sampling interval of the pushed samples (s); lags are reported in the
        same unit.
    mode : {"corrected-average", "decimate"}
        How coarse levels are fed (module docstring): block averages with the
        within-block variance restored (default), or plain subsampling.

    Notes
    -----
    Lags: k dt for k = 1..p-1 at level 0, then k m^l dt for k = p/m..p-1 at
    level l >= 1; (p - 1) + (L - 1)(p - p/m) lags in all, strictly increasing,
    log-spaced with ratio m^(1 / (p - p/m)) per point.  Guarantees (tested):

    * level 0: ``msd`` equals ``msd_fft(x)[k]`` to rounding, both modes;
    * ``"decimate"``: at level l, ``msd`` equals ``msd_fft(x[::m**l])[k]``;
      ``counts`` = ceil(n / m^l) - k pairs;
    * ``"corrected-average"``: at level l, ``msd`` equals the mean of
      (x_a - x_c)^2 over all raw-sample pairs of blocks of m^l samples K
      blocks apart (blocks aligned at sample 0); ``counts`` = floor(n / m^l)
      - K block pairs;
    * pushing the stream in chunks of any size gives bitwise identical state.

    For an ensemble SE keep the per-realization curves (realizations are
    independent; the observables do this).

    Cost: about p + (p - p/m)/(m - 1) pair updates per sample (23 for p = 16,
    m = 2), independent of the number of levels.

    Examples
    --------
    >>> c = MultiTauMSD(levels=2, points_per_level=4, coarsening=2, dt=0.5)
    >>> c.add(np.arange(16.0))
    >>> c.lags.tolist()
    [0.5, 1.0, 1.5, 2.0, 3.0]
    >>> c.msd.tolist()     # x = t / dt: MSD of pairs of blocks = (lag/dt)^2 + 1/2
    [1.0, 4.0, 9.0, 16.5, 36.5]
    >>> c.counts.tolist()
    [15, 14, 13, 6, 5]
    """

    def __init__(self, levels: int, points_per_level: int = 16, coarsening: int = 2,
                 dt: float = 1.0, *, mode: str = "corrected-average"):
        self._levels = check_integer("levels", levels, low=1, high=64)
        self._points = check_integer("points_per_level", points_per_level, low=2)
        self._coarsening = check_integer("coarsening", coarsening, low=2)
        self._dt = check_real("dt", dt, low=0.0, low_open=True, unit="s")
        self._mode = check_choice("mode", mode, _MODES)
        if self._points % self._coarsening != 0:
            raise ParameterError(
                f"points_per_level must be a multiple of coarsening = {self._coarsening}; "
                f"got {self._points}")
        if (self._points - 1) * float(self._coarsening) ** (self._levels - 1) >= 2.0 ** 62:
            raise ParameterError(
                f"levels must keep the largest lag below 2^62 samples; got {self._levels}")
        shape = (self._levels, self._points)
        self._block_mean = np.zeros(shape)
        self._block_var = np.zeros(shape)
        self._pushed = np.zeros(self._levels, dtype=np.int64)
        self._sums = np.zeros(shape)
        self._counts = np.zeros(shape, dtype=np.int64)
        mask = np.zeros(shape, dtype=bool)
        mask[0, 1:] = True
        mask[1:, self._points // self._coarsening:] = True
        self._mask = mask
        steps = np.arange(self._points, dtype=np.int64)[None, :] * \
            self._coarsening ** np.arange(self._levels, dtype=np.int64)[:, None]
        self._lag_steps = steps[mask]

    # -- configuration -----------------------------------------------------
    @property
    def levels(self) -> int:
        return self._levels

    @property
    def points_per_level(self) -> int:
        return self._points

    @property
    def coarsening(self) -> int:
        return self._coarsening

    @property
    def dt(self) -> float:
        return self._dt

    @property
    def mode(self) -> str:
        return self._mode

    # -- streaming -----------------------------------------------------------
    def add(self, samples) -> None:
        """Push the next samples of the signal (1-D array or scalar)."""
        x = np.ascontiguousarray(np.atleast_1d(np.asarray(samples, dtype=np.float64)))
        if x.ndim != 1:
            raise ParameterError(f"samples must be a 1-D array; got shape {x.shape}")
        if not np.all(np.isfinite(x)):
            raise ParameterError("samples contains NaN or inf")
        if x.size:
            _accumulate_kernel(x, self._points, self._coarsening,
                               self._mode == "corrected-average", self._block_mean,
                               self._block_var, self._pushed, self._sums, self._counts)

    @property
    def samples(self) -> int:
        """Number of samples pushed so far."""
        return int(self._pushed[0])

    # -- results ------------------------------------------------------------
    @property
    def lag_steps(self) -> np.ndarray:
        """Lags in samples, shape (n_lags,), int64, strictly increasing."""
        return self._lag_steps.copy()

    @property
    def lags(self) -> np.ndarray:
        """Lags in units of time (``lag_steps * dt``)."""
        return self._lag_steps * self._dt

    @property
    def counts(self) -> np.ndarray:
        """Number of pairs (of samples or blocks) averaged at each lag."""
        return self._counts[self._mask].copy()

    @property
    def sums(self) -> np.ndarray:
        """Sum of squared displacements at each lag."""
        return self._sums[self._mask].copy()

    @property
    def msd(self) -> np.ndarray:
        """MSD at each lag (signal units squared); NaN where no pair exists yet."""
        counts = self._counts[self._mask]
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(counts > 0, self._sums[self._mask] / np.maximum(counts, 1),
                            np.nan)


# ---------------------------------------------------------------------------
# reference estimators
# ---------------------------------------------------------------------------
def msd_fft(x, max_lag: int | None = None) -> np.ndarray:
    """Exact time-origin-averaged MSD at every lag, by FFT.

    MSD(k) = 1/(n - k) sum_{i=0}^{n-k-1} (x_{i+k} - x_i)^2
           = [sum_{i<n-k} x_i^2 + sum_{i>=k} x_i^2 - 2 sum_i x_i x_{i+k}] / (n - k),

    with the square sums from cumulative sums and the correlation by a
    zero-padded FFT (O(n log n)).  The signal is first shifted by its mean
    (the MSD is shift invariant), so the rounding error is about
    1e-16 var(x) / MSD(k) relative; for a drifting signal (Brownian motion of
    n steps, MSD(1) = 1 and var ~ n/6) that is still ~1e-11 at n = 1e5.

    Parameters
    ----------
    x : array_like, shape (..., n)
        Signal(s), time along the last axis.
    max_lag : int, optional
        Largest lag in samples (default n - 1).

    Returns
    -------
    numpy.ndarray, shape (..., max_lag + 1)
        MSD at lags 0..max_lag (MSD(0) = 0).

    Examples
    --------
    >>> np.round(msd_fft([0.0, 1.0, 2.0, 3.0]), 12).tolist()
    [0.0, 1.0, 4.0, 9.0]
    """
    x = np.asarray(x, dtype=float)
    if x.ndim == 0 or x.shape[-1] < 1:
        raise ParameterError(f"x must have at least one sample along its last axis; got shape {x.shape}")
    n = x.shape[-1]
    if max_lag is None:
        max_lag = n - 1
    max_lag = check_integer("max_lag", max_lag, low=0, high=n - 1)
    d = x - x.mean(axis=-1, keepdims=True)
    sq = d * d
    zero = np.zeros(sq.shape[:-1] + (1,))
    csum = np.concatenate([zero, np.cumsum(sq, axis=-1)], axis=-1)
    k = np.arange(max_lag + 1)
    head = csum[..., n - k]                      # sum_{i < n-k} d_i^2
    tail = csum[..., n:n + 1] - csum[..., k]     # sum_{i >= k} d_i^2
    nfft = scipy.fft.next_fast_len(2 * n, real=True)
    f = scipy.fft.rfft(d, nfft, axis=-1)
    corr = scipy.fft.irfft(f * np.conj(f), nfft, axis=-1)[..., : max_lag + 1]
    msd = (head + tail - 2.0 * corr) / (n - k)
    msd[..., 0] = 0.0
    return np.maximum(msd, 0.0)


def msd_single_origin(x, lags) -> np.ndarray:
    """The seed paper's MSD estimator: one time origin per realization.

    delta R^2(t) = [x(t) - x(0)]^2 (paper, eq. for <delta R^2(t_coll)>), one
    curve per realization (average them over realizations).

    Parameters
    ----------
    x : array_like, shape (n,) or (realizations, n)
    lags : array_like of int
        Lags in samples, each in [0, n - 1].

    Returns
    -------
    numpy.ndarray, shape (len(lags),) or (realizations, len(lags))

    Examples
    --------
    >>> msd_single_origin([1.0, 3.0, 0.0], [0, 1, 2]).tolist()
    [0.0, 4.0, 1.0]
    """
    x = np.asarray(x, dtype=float)
    if x.ndim not in (1, 2):
        raise ParameterError(f"x must be 1-D or 2-D (realizations, samples); got shape {x.shape}")
    lags = np.asarray(lags)
    n = x.shape[-1]
    if lags.ndim != 1 or not np.issubdtype(lags.dtype, np.integer) \
            or np.any(lags < 0) or np.any(lags >= n):
        raise ParameterError(f"lags must be a 1-D array of integers in [0, {n - 1}]; got {lags!r}")
    return (x[..., lags] - x[..., :1]) ** 2
