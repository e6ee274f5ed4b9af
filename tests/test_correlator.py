"""MSD estimators checked against exact identities and processes with known MSD.

* Brownian motion (cumulative sum of unit normals): MSD(k) = k exactly.
* Stationary unit-variance AR(1), x_{k+1} = phi x_k + sqrt(1 - phi^2) z_k:
  MSD(k) = 2 (1 - phi^k) exactly.
* Algebra: the multi-tau levels reproduce brute-force pair averages.
"""
import math

import numpy as np
import pytest
import scipy.signal

from polyfem.correlator import (
    MultiTauMSD,
    _accumulate_kernel,
    _accumulate_numpy,
    msd_fft,
    msd_single_origin,
)
from polyfem.errors import ParameterError

MODES = ("corrected-average", "decimate")


def ar1(rng, phi, shape):
    z = rng.standard_normal(shape)
    z[..., 0] /= math.sqrt(1 - phi ** 2)
    return scipy.signal.lfilter([math.sqrt(1 - phi ** 2)], [1.0, -phi], z, axis=-1)


def brownian(rng, shape):
    return np.cumsum(rng.standard_normal(shape), axis=-1)


class Ensemble:
    """Mean and SE = s/sqrt(R) per lag of independent realizations' MSD curves."""

    def __init__(self, curves):
        c = np.asarray(curves, dtype=float)
        self.msd = c.mean(axis=0)
        self.standard_error = c.std(axis=0, ddof=1) / math.sqrt(c.shape[0])

    def z_scores(self, reference):
        return (self.msd - np.asarray(reference, dtype=float)) / self.standard_error


def ensemble_msd(curves, lags=None):
    return Ensemble(curves)


def level_and_k(c):
    """Level and per-level lag index of every lag of a correlator."""
    p, m = c.points_per_level, c.coarsening
    levels = np.concatenate([[0] * (p - 1)] + [[lv] * (p - p // m) for lv in range(1, c.levels)])
    return levels, c.lag_steps // m ** levels


def brute_force_block_pairs(x, block, lag_blocks):
    """Mean over block pairs (j, j+K) of the mean of (x_a - x_c)^2 over all a, c."""
    nb = x.size // block
    blocks = x[: nb * block].reshape(nb, block)
    values = [np.mean((blocks[j + lag_blocks][:, None] - blocks[j][None, :]) ** 2)
              for j in range(nb - lag_blocks)]
    return np.mean(values)


# ---------------------------------------------------------------------------
# reference estimator
# ---------------------------------------------------------------------------
def test_msd_fft_equals_the_direct_double_sum():
    x = np.random.default_rng(0).standard_normal(500) + 1e3     # offset: shift invariance
    direct = [np.mean((x[k:] - x[: x.size - k]) ** 2) for k in range(x.size)]
    assert np.allclose(msd_fft(x), direct, rtol=1e-10, atol=0)
    ramp = 0.25 * np.arange(64)
    assert np.allclose(msd_fft(ramp, 10), (0.25 * np.arange(11)) ** 2, rtol=1e-12, atol=1e-13)


def test_msd_fft_works_along_the_last_axis():
    x = np.random.default_rng(1).standard_normal((3, 200))
    assert np.array_equal(msd_fft(x, 20)[1], msd_fft(x[1], 20))


# ---------------------------------------------------------------------------
# exact identities of the multi-tau correlator
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("points, coarsening", [(16, 2), (16, 4), (6, 3)])
def test_level_zero_equals_the_all_origins_msd(mode, points, coarsening):
    x = brownian(np.random.default_rng(2), 20_000)
    c = MultiTauMSD(8, points, coarsening, mode=mode)
    c.add(x)
    assert np.allclose(c.msd[: points - 1], msd_fft(x, points - 1)[1:], rtol=1e-10)
    assert np.array_equal(c.counts[: points - 1], x.size - np.arange(1, points))


@pytest.mark.parametrize("points, coarsening", [(16, 2), (16, 4), (6, 3)])
def test_decimated_levels_equal_the_msd_of_the_subsampled_series(points, coarsening):
    x = brownian(np.random.default_rng(3), 30_001)
    c = MultiTauMSD(7, points, coarsening, mode="decimate")
    c.add(x)
    for level, k, msd, count in zip(*level_and_k(c), c.msd, c.counts):
        sub = x[:: coarsening ** level]
        assert count == max(sub.size - k, 0)
        if count:
            assert msd == pytest.approx(msd_fft(sub, k)[k], rel=1e-10)
        else:
            assert np.isnan(msd)


@pytest.mark.parametrize("points, coarsening", [(4, 2), (8, 4), (6, 3)])
def test_corrected_average_equals_the_mean_over_all_cross_block_pairs(points, coarsening):
    x = np.random.default_rng(4).standard_normal(700)
    c = MultiTauMSD(4, points, coarsening)
    c.add(x)
    for level, k, msd, count in zip(*level_and_k(c), c.msd, c.counts):
        block = coarsening ** level
        assert msd == pytest.approx(brute_force_block_pairs(x, block, k), rel=1e-12)
        assert count == x.size // block - k


@pytest.mark.parametrize("mode", MODES)
def test_chunk_boundaries_do_not_change_the_result_bitwise(mode):
    rng = np.random.default_rng(5)
    x = brownian(rng, 50_000)
    whole = MultiTauMSD(10, 16, 2, mode=mode)
    whole.add(x)
    chunked = MultiTauMSD(10, 16, 2, mode=mode)
    cuts = np.sort(rng.integers(0, x.size, size=3000))
    for piece in np.split(x, cuts):          # includes empty and 1-sample chunks
        chunked.add(piece)
    for name in ("msd", "counts", "sums"):
        assert np.array_equal(getattr(whole, name), getattr(chunked, name), equal_nan=True), name
    assert whole.samples == chunked.samples == x.size


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("points, coarsening", [(16, 2), (16, 4), (6, 3)])
def test_numba_kernel_and_numpy_twin_agree(mode, points, coarsening):
    rng = np.random.default_rng(6)
    x = brownian(rng, 40_000)
    shape = (9, points)
    states = [{"block_mean": np.zeros(shape), "block_var": np.zeros(shape),
               "pushed": np.zeros(9, dtype=np.int64), "sums": np.zeros(shape),
               "counts": np.zeros(shape, dtype=np.int64)} for _ in range(2)]
    average = mode == "corrected-average"
    for kernel, state in zip((_accumulate_kernel, _accumulate_numpy), states):
        for piece in np.split(x, [1, 2, 17, 5000, 5001, 33_333]):
            kernel(piece, points, coarsening, average, state["block_mean"],
                   state["block_var"], state["pushed"], state["sums"], state["counts"])
    jit, twin = states
    assert np.array_equal(jit["counts"], twin["counts"])
    assert np.array_equal(jit["pushed"], twin["pushed"])
    assert np.allclose(jit["block_mean"], twin["block_mean"], rtol=1e-14, atol=0)
    assert np.allclose(jit["block_var"], twin["block_var"], rtol=1e-13, atol=1e-300)
    assert np.allclose(jit["sums"], twin["sums"], rtol=1e-12, atol=0)


def test_lags_are_log_spaced_and_in_time_units():
    c = MultiTauMSD(levels=4, points_per_level=8, coarsening=2, dt=0.01)
    assert c.lag_steps.tolist() == [1, 2, 3, 4, 5, 6, 7, 8, 10, 12, 14, 16, 20, 24, 28,
                                    32, 40, 48, 56]
    assert np.allclose(c.lags, 0.01 * c.lag_steps)
    assert np.all(np.isnan(c.msd)) and np.all(c.counts == 0)


# ---------------------------------------------------------------------------
# processes with a known MSD
# ---------------------------------------------------------------------------
REALIZATIONS = 40


@pytest.mark.parametrize("mode", MODES)
def test_brownian_motion_msd_equals_the_lag(mode):
    x = brownian(np.random.default_rng(9), (REALIZATIONS, 2 ** 14))
    curves = []
    for r in x:
        c = MultiTauMSD(10, 16, 2, mode=mode)
        c.add(r)
        curves.append(c.msd)
    lags = c.lag_steps
    e = ensemble_msd(curves, lags)
    assert np.max(np.abs(e.z_scores(lags))) < 4
    # power: a 5 % error in the diffusion coefficient is detected
    assert np.max(np.abs(e.z_scores(1.05 * lags))) > 4


@pytest.mark.parametrize("mode", MODES)
def test_ar1_msd_equals_two_times_one_minus_phi_to_the_lag(mode):
    phi = 0.9
    x = ar1(np.random.default_rng(10), phi, (REALIZATIONS, 2 ** 14))
    curves = []
    for r in x:
        c = MultiTauMSD(10, 16, 2, mode=mode)
        c.add(r)
        curves.append(c.msd)
    lags = c.lag_steps
    e = ensemble_msd(curves, lags)
    exact = 2 * (1 - phi ** lags)
    assert np.max(np.abs(e.z_scores(exact))) < 4
    # power: the plateau (twice the variance) off by 5 % is detected
    assert np.max(np.abs(e.z_scores(1.05 * exact))) > 4


def test_block_averaging_without_correction_biases_the_brownian_msd():
    """Why coarse levels are not plain block averages (module docstring).

    For Brownian motion the MSD of block means of b samples at lag K blocks is
    K b - (b - 1/b)/3 exactly; restoring the within-block variances gives K b.
    """
    b, lag_blocks, realizations = 8, 8, 200     # first coarse lag of p = 16, m = 2
    x = brownian(np.random.default_rng(11), (realizations, 2 ** 14))
    blocks = x.reshape(realizations, -1, b)
    means, within = blocks.mean(axis=2), blocks.var(axis=2)
    d2 = (means[:, lag_blocks:] - means[:, :-lag_blocks]) ** 2
    plain = ensemble_msd(d2.mean(axis=1)[:, None])
    corrected = ensemble_msd(
        (d2 + within[:, lag_blocks:] + within[:, :-lag_blocks]).mean(axis=1)[:, None])
    tau = lag_blocks * b
    assert abs(plain.z_scores(tau - (b - 1 / b) / 3)[0]) < 4
    assert plain.z_scores(tau)[0] < -4                      # 4.1 % low, resolved
    assert abs(corrected.z_scores(tau)[0]) < 4


def test_decimation_loses_precision_in_the_plateau_where_corrected_average_does_not():
    phi = 0.9                                 # tau_int = 9.5 samples
    x = ar1(np.random.default_rng(12), phi, (REALIZATIONS, 2 ** 14))
    se = {}
    for mode in MODES:
        curves = []
        for r in x:
            c = MultiTauMSD(10, 16, 2, mode=mode)
            c.add(r)
            curves.append(c.msd)
        se[mode] = ensemble_msd(curves).standard_error
    every_origin = ensemble_msd(msd_fft(x, c.lag_steps[-1])[:, c.lag_steps]).standard_error
    longest = slice(-8, None)                 # lags 1024..3584 samples
    assert np.all(se["corrected-average"][longest] < 1.1 * every_origin[longest])
    assert np.all(se["decimate"][longest] > 2.0 * every_origin[longest])


def test_time_origin_averaging_beats_the_single_origin_estimator():
    phi, realizations = 0.9, 200      # (x_k - x_0)^2 is skewed: many realizations
    x = ar1(np.random.default_rng(13), phi, (realizations, 2 ** 12))
    lags = np.array([1, 4, 16, 64, 256, 1024])
    single = ensemble_msd(msd_single_origin(x, lags), lags)
    exact = 2 * (1 - phi ** lags)
    assert np.max(np.abs(single.z_scores(exact))) < 4   # unbiased, but ...
    averaged = ensemble_msd(msd_fft(x, lags[-1])[:, lags], lags)
    assert np.all(single.standard_error > 5 * averaged.standard_error)


def test_bad_parameters_raise_parameter_error():
    with pytest.raises(ParameterError, match="multiple of coarsening"):
        MultiTauMSD(4, 10, 4)
    with pytest.raises(ParameterError, match="levels"):
        MultiTauMSD(0)
    with pytest.raises(ParameterError, match="mode"):
        MultiTauMSD(4, mode="average")
    with pytest.raises(ParameterError, match="NaN"):
        MultiTauMSD(4).add([0.0, np.nan])
    with pytest.raises(ParameterError, match="lags"):
        msd_single_origin(np.zeros(10), [0, 10])
