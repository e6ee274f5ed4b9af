"""The kernels' own elementary functions against numpy (the reference): the polynomial cos,
sin of the section rotations (polyfem.kernels.trig) and the rescaled-product log det of a
block-Cholesky factor (polyfem.kernels.metropolis._log_det_factor)."""
import math

import numpy as np
import pytest
from numba import njit

from polyfem.kernels.metropolis import _log_det_factor
from polyfem.kernels.trig import REDUCE_LIMIT, cos_sin


@njit(cache=True)
def _cos_sin_array(x, c, s):
    for i in range(x.shape[0]):
        c[i], s[i] = cos_sin(x[i])


def _evaluate(x):
    c = np.empty_like(x)
    s = np.empty_like(x)
    _cos_sin_array(x, c, s)
    return c, s


@pytest.mark.parametrize("scale", [1e-8, 1.0, math.pi, 50.0, 1e4, REDUCE_LIMIT])
def test_cos_sin_is_within_one_ulp_of_one_of_numpy(scale):
    """|error| <= 2.3e-16 (about one ulp of 1) over |x| <= scale, near the multiples of
    pi/4 where the reduction and the quadrant switch act, and sin x = x for tiny x."""
    rng = np.random.default_rng(3)
    x = rng.uniform(-scale, scale, 200_000)
    k = np.round(x / (math.pi / 4))
    x = np.concatenate([x, k * (math.pi / 4), np.nextafter(k * (math.pi / 4), np.inf)])
    x = x[np.abs(x) <= REDUCE_LIMIT]
    c, s = _evaluate(x)
    assert np.abs(c - np.cos(x)).max() <= 2.3e-16
    assert np.abs(s - np.sin(x)).max() <= 2.3e-16
    tiny = x[np.abs(x) < 1e-9]
    assert np.array_equal(_evaluate(tiny)[1], tiny)


def test_cos_sin_beyond_the_reduction_and_not_finite_are_libm():
    x = np.array([REDUCE_LIMIT * 1.0000001, -3e7, 1e300, np.inf, -np.inf, np.nan])
    c, s = _evaluate(x)
    with np.errstate(invalid="ignore"):
        np.testing.assert_array_equal(c, np.cos(x))
        np.testing.assert_array_equal(s, np.sin(x))
    c, s = _evaluate(np.array([0.0, -0.0]))
    assert c.tolist() == [1.0, 1.0] and s.tolist() == [0.0, 0.0]


def _factor_with_diagonal(d):
    band = np.zeros((6, d.size))
    band[0] = d
    return band


@pytest.mark.parametrize("log10_range", [(-1, 1), (-40, 40), (-120, 120), (-200, 200)])
def test_log_det_of_a_factor_is_numpys_sum_of_logs(log10_range):
    """log det A = -2 sum log(1/L_ii) to 1e-13 relative, with pivots over up to 400 decades
    (the widest ranges send whole nodes out of the product's range: the per-node fallback)."""
    rng = np.random.default_rng(5)
    for nodes in (2, 21, 201):
        d = 10.0 ** rng.uniform(*log10_range, 3 * nodes)
        exact = -2.0 * np.sum(np.log(d))
        got = _log_det_factor(_factor_with_diagonal(d))
        assert abs(got - exact) <= 1e-13 * max(1.0, np.sum(np.abs(np.log(d))))


def test_log_det_of_a_factor_with_a_bad_pivot_is_not_a_number():
    d = np.ones(9)
    d[4] = np.nan
    assert math.isnan(_log_det_factor(_factor_with_diagonal(d)))
    d[4] = 0.0
    assert _log_det_factor(_factor_with_diagonal(d)) == np.inf
