"""Fast subset of the stiff/extreme grid of benchmarks/stiff_cases.py (issue 3,
item 8): every run finishes or stops with a clear error, never NaN, and the mean
elastic energy stays inside the equipartition bound n_free kBT/2."""
import itertools

import pytest

from polyfem.stiff_cases import stiff_case

CORNERS = list(itertools.product([None, 8], [1e-4, 10.0], [1e-6, 1.0], [0.5, 1.0]))


@pytest.mark.parametrize("chi,length_over_lp,dt_over_tau,theta", CORNERS)
def test_extreme_case_finishes_or_stops_cleanly_inside_equipartition(chi, length_over_lp,
                                                                      dt_over_tau, theta):
    r = stiff_case(chi, length_over_lp, dt_over_tau, theta, steps=200)
    assert r["finite"]
    if r["outcome"] == "ok":
        # A stability guard, and one that can fail: an undamped or pumped stiff mode
        # drives the energy ratio to 10-1e3 (issue 10: 24.5 at theta = 1/2), and 1.5 lies
        # below the 4-SE bound of even one equilibrium sample, 1 + 4 sqrt(2/n_free) = 1.73
        # for these chains (N = 20 grafted, n_free = 60; E/(n kT/2) ~ Gamma(n/2)/(n/2)).
        assert 0.0 < r["energy_ratio"] <= 1.5, r
    else:
        assert r["outcome"].startswith("error: ") and "dt" in r["outcome"], r
