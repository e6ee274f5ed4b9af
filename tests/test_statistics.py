"""Statistical estimators checked on synthetic processes with known answers.

The workhorse is the stationary Gaussian AR(1) process
x_{k+1} = phi x_k + sqrt(1 - phi^2) z_k (unit variance), for which

* rho_k = phi^k and tau_int = (1 + phi) / (2 (1 - phi)) exactly;
* var(mean of n samples) = [(1 + phi)/(1 - phi) - 2 phi (1 - phi^n)/(n (1 - phi)^2)] / n;
* x^2 has autocorrelation phi^(2k) and variance 2, so var(mean of x^2) is
  twice the expression above with phi -> phi^2.

Coverage tests use many independent short runs (fixed seeds): an honest SE
gives |z| > 2 in 4.55 % of runs (within the binomial error) and E[SE^2] equal
to the exact variance of the mean.
"""
import math
import warnings

import numpy as np
import pytest
import scipy.signal
import scipy.stats

from polyfem import statistics as st
from polyfem.errors import ParameterError
from polyfem.statistics import Estimate, UnreliableEstimateWarning

P_OUTSIDE_2SIGMA = 2 * scipy.stats.norm.sf(2.0)   # 0.0455


def ar1(rng, phi, shape):
    """Stationary unit-variance AR(1) series along the last axis."""
    z = rng.standard_normal(shape)
    z[..., 0] /= math.sqrt(1 - phi ** 2)
    return scipy.signal.lfilter([math.sqrt(1 - phi ** 2)], [1.0, -phi], z, axis=-1)


def ar1_tau(phi):
    return (1 + phi) / (2 * (1 - phi))


def ar1_variance_of_mean(phi, n):
    """Exact var of the mean of n consecutive unit-variance AR(1) samples."""
    return ((1 + phi) / (1 - phi) - 2 * phi * (1 - phi ** n) / (n * (1 - phi) ** 2)) / n


def binomial_consistent(k, n, p, n_se=4.0):
    """Is k successes in n trials within n_se binomial SEs of rate p?"""
    return abs(k / n - p) <= n_se * math.sqrt(p * (1 - p) / n)


def coverage_summary(values, standard_errors, truth, exact_var):
    z = (np.asarray(values) - truth) / np.asarray(standard_errors)
    se2 = np.asarray(standard_errors) ** 2
    ratio = se2.mean() / exact_var
    ratio_se = se2.std(ddof=1) / math.sqrt(se2.size) / exact_var
    return int(np.sum(np.abs(z) > 2)), ratio, ratio_se


# ---------------------------------------------------------------------------
# Estimate
# ---------------------------------------------------------------------------
def test_estimate_formats_value_with_two_significant_digits_of_error():
    assert str(Estimate(0.06213, 0.00121)) == "0.0621 +/- 0.0012"
    assert str(Estimate(1234.5, 12.0)) == "1234 +/- 12"   # rounds half to even
    assert str(Estimate(6.213e-6, 1.2e-7)) == "(6.21 +/- 0.12)e-06"
    assert str(Estimate(1.0, 0.0)) == "1 +/- 0"


def test_estimate_z_score_adds_errors_of_two_estimates_in_quadrature():
    a, b = Estimate(1.0, 0.3), Estimate(2.0, 0.4)
    assert a.z_score(b) == pytest.approx(-2.0)
    assert a.agrees_with(b) and not a.agrees_with(b, n_se=1.9)
    assert Estimate(1.0, 0.0).z_score(1.0) == 0.0
    assert Estimate(1.0, 0.0).z_score(0.5) == math.inf
    assert Estimate(0.0, 1.0).relative_error == math.inf


# ---------------------------------------------------------------------------
# autocorrelation time
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("phi", [0.0, 0.5, 0.9])
def test_sokal_tau_int_of_ar1_matches_closed_form(phi):
    n = 400_000
    x = ar1(np.random.default_rng(11), phi, n)
    tau = ar1_tau(phi)
    estimate = st.integrated_autocorrelation_time(x)
    window = 5 * tau
    # Sokal: var(tau_hat) ~ 2 (2M + 1) tau^2 / n; truncation bias ~ exp(-c) tau
    sigma = tau * math.sqrt(2 * (2 * window + 1) / n)
    assert abs(estimate - tau) <= 4 * sigma + math.exp(-5) * tau


def test_autocorrelation_of_ar1_is_phi_to_the_lag():
    phi = 0.8
    rho = st.autocorrelation(ar1(np.random.default_rng(3), phi, 200_000), max_lag=10)
    # Bartlett: var(rho_k) ~ (1/n) (1 + phi^2)/(1 - phi^2) for these lags (bounded by 5/n)
    assert np.allclose(rho, phi ** np.arange(11), atol=4 * math.sqrt(5 / 200_000))


def test_short_series_warns_that_the_error_is_unreliable():
    x = ar1(np.random.default_rng(0), 0.999, 2000)  # tau_int = 999.5: 2 tau_int long
    with pytest.warns(UnreliableEstimateWarning):
        tau = st.integrated_autocorrelation_time(x)
    assert tau < 0.5 * ar1_tau(0.999)    # what the warning is about
    with pytest.warns(UnreliableEstimateWarning):   # level 0 fails; coarser have < 32 blocks
        st.blocking_standard_error(x[:48])


# ---------------------------------------------------------------------------
# coverage of the SE of the mean
# ---------------------------------------------------------------------------
RUNS, LENGTH, PHI = 1000, 8192, 0.9   # runs of 860 tau_int


@pytest.fixture(scope="module")
def ar1_runs():
    return ar1(np.random.default_rng(2024), PHI, (RUNS, LENGTH))


# documented: the data-dependent choice of window (Sokal) or level (Jonsson)
# adds up to ~ +2 % to E[SE^2] at these run lengths
@pytest.mark.parametrize("method, systematic", [("autocorrelation", 0.02), ("blocking", 0.02)])
def test_standard_error_of_ar1_mean_has_nominal_coverage(ar1_runs, method, systematic):
    with warnings.catch_warnings():   # about 1 run in 1000 is flagged as short
        warnings.simplefilter("ignore", UnreliableEstimateWarning)
        estimates = [st.mean(x, method) for x in ar1_runs]
    exact = ar1_variance_of_mean(PHI, LENGTH)
    outside, ratio, ratio_se = coverage_summary(
        [e.value for e in estimates], [e.standard_error for e in estimates], 0.0, exact)
    assert binomial_consistent(outside, RUNS, P_OUTSIDE_2SIGMA)
    assert abs(ratio - 1) <= 4 * ratio_se + systematic
    # power of this very check: SEs off by a factor 1.5 either way fail it
    for factor in (1.5, 1 / 1.5):
        wrong, _, _ = coverage_summary(
            [e.value for e in estimates], [factor * e.standard_error for e in estimates],
            0.0, exact)
        assert not binomial_consistent(wrong, RUNS, P_OUTSIDE_2SIGMA)


def test_iid_standard_error_of_correlated_mean_fails_coverage(ar1_runs):
    """Negative control: ignoring the correlation (tau_int = 9.5) is detected."""
    estimates = [st.mean(x, "iid") for x in ar1_runs]
    outside, ratio, _ = coverage_summary(
        [e.value for e in estimates], [e.standard_error for e in estimates], 0.0,
        ar1_variance_of_mean(PHI, LENGTH))
    assert not binomial_consistent(outside, RUNS, P_OUTSIDE_2SIGMA)
    assert ratio == pytest.approx(1 / (2 * ar1_tau(PHI)), rel=0.05)


def test_estimates_report_the_ar1_autocorrelation_time(ar1_runs):
    x = ar1_runs[:50].ravel()   # one series of 4e5 samples (independent runs joined)
    e = st.mean(x, "autocorrelation")
    # Sokal's error 2.2 % (4 sigma = 9 %) plus truncation bias exp(-5)
    assert e.autocorrelation_time == pytest.approx(ar1_tau(PHI), rel=0.1)
    assert e.effective_samples == pytest.approx(x.size / (2 * ar1_tau(PHI)), rel=0.1)
    # blocking reports the tau implied by its SE: N SE^2 = 2 tau s^2 exactly ...
    for r in ar1_runs[:5]:
        b = st.mean(r, "blocking")
        assert 2 * b.autocorrelation_time * b.effective_samples == pytest.approx(r.size)
        assert b.effective_samples == pytest.approx(np.var(r, ddof=1) / b.standard_error ** 2)
    # ... and, single runs scattering by ~ +/-25 %, is right in the median
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnreliableEstimateWarning)
        implied = [st.mean(r, "blocking").autocorrelation_time for r in ar1_runs[:400]]
    assert np.median(implied) == pytest.approx(ar1_tau(PHI), rel=0.05)


@pytest.mark.parametrize("combine", ["within", "between"])
def test_realizations_of_different_lengths_combine_with_nominal_coverage(combine):
    rng = np.random.default_rng(7)
    trials, realizations, phi = 300, 24, 0.8
    values, errors, exact = [], [], []
    for _ in range(trials):
        lengths = rng.integers(400, 1600, size=realizations)
        rows = [ar1(rng, phi, n) for n in lengths]
        with warnings.catch_warnings():   # some runs are shorter than 100 tau_int
            warnings.simplefilter("ignore", UnreliableEstimateWarning)
            e = st.mean(rows, "blocking", combine=combine)
        w = lengths / lengths.sum()
        values.append(e.value)
        errors.append(e.standard_error)
        exact.append(sum(wi ** 2 * ar1_variance_of_mean(phi, n) for wi, n in zip(w, lengths)))
    values, errors, exact = map(np.asarray, (values, errors, exact))
    z = values / errors
    assert binomial_consistent(int(np.sum(np.abs(z) > 2)), trials, P_OUTSIDE_2SIGMA)
    ratio = errors ** 2 / exact
    assert abs(ratio.mean() - 1) <= 4 * ratio.std(ddof=1) / math.sqrt(trials) + 0.025


def test_auto_combine_uses_scatter_only_with_enough_realizations():
    rng = np.random.default_rng(1)
    few = [ar1(rng, 0.5, 1000) for _ in range(5)]
    many = few * 4   # 20 realizations
    assert st.mean(few).standard_error == st.mean(few, combine="within").standard_error
    assert st.mean(many).standard_error == st.mean(many, combine="between").standard_error


def test_mean_square_of_ar1_has_the_exact_error_of_the_squared_process():
    rng = np.random.default_rng(5)
    runs, n, phi = 400, 4096, 0.9
    x = ar1(rng, phi, (runs, n))
    estimates = [st.mean_square(r, "autocorrelation") for r in x]
    exact = 2 * ar1_variance_of_mean(phi ** 2, n)
    outside, ratio, ratio_se = coverage_summary(
        [e.value for e in estimates], [e.standard_error for e in estimates], 1.0, exact)
    assert binomial_consistent(outside, runs, P_OUTSIDE_2SIGMA)
    assert abs(ratio - 1) <= 4 * ratio_se


def test_variance_is_unbiased_for_correlated_data_where_the_sample_variance_is_not():
    rng = np.random.default_rng(9)
    runs, n, phi = 3000, 1000, 0.9    # plain sample variance low by var(mean) = 1.9 %
    x = ar1(rng, phi, (runs, n))
    with warnings.catch_warnings():   # a few of the 105-tau_int runs are flagged short
        warnings.simplefilter("ignore", UnreliableEstimateWarning)
        corrected = np.array([st.variance(r, "autocorrelation").value for r in x])
    plain = x.var(axis=1)
    sem = corrected.std(ddof=1) / math.sqrt(runs)
    assert abs(corrected.mean() - 1) <= 4 * sem
    assert plain.mean() == pytest.approx(1 - ar1_variance_of_mean(phi, n), abs=4 * sem)
    assert abs(plain.mean() - 1) > 4 * sem      # the bias is resolved by this test


def test_variance_of_uncorrelated_data_is_the_bessel_corrected_one():
    x = np.random.default_rng(4).standard_normal(20_000)
    e = st.variance(x, "iid")
    assert e.value == pytest.approx(np.var(x, ddof=1), rel=1e-12)
    # SE of a Gaussian variance is sqrt(2/n) sigma^2
    assert e.standard_error == pytest.approx(math.sqrt(2 / x.size), rel=0.1)


# ---------------------------------------------------------------------------
# derived quantities
# ---------------------------------------------------------------------------
def test_persistence_length_from_tip_propagates_the_relative_error():
    rng = np.random.default_rng(21)
    length, lp = 10.0, 6300.0                    # um; THEORY.md section 5
    sigma = math.sqrt(length ** 3 / (3 * lp))    # <y^2> = 0.0529 um^2
    y = sigma * ar1(rng, 0.95, 400_000)
    estimate = st.persistence_length_from_tip(y, length)
    msq = st.mean_square(y)
    assert estimate.value == pytest.approx(length ** 3 / (3 * msq.value), rel=1e-14)
    assert estimate.standard_error == pytest.approx(
        estimate.value * msq.standard_error / msq.value, rel=1e-12)
    assert estimate.agrees_with(lp)
    assert not estimate.agrees_with(1.2 * lp)    # power: a 20 % error in lp is detected


def test_ratio_and_delta_method_follow_first_order_propagation():
    rng = np.random.default_rng(8)
    a, b = Estimate(3.0, 0.03), Estimate(2.0, 0.04)
    r = st.ratio(a, b)
    draws = rng.normal(3.0, 0.03, 200_000) / rng.normal(2.0, 0.04, 200_000)
    assert r.value == 1.5
    assert r.standard_error == pytest.approx(1.5 * math.hypot(0.01, 0.02), rel=1e-12)
    assert r.standard_error == pytest.approx(draws.std(), rel=0.01)
    correlated = st.ratio(a, b, covariance=0.03 * 0.04)     # fully correlated
    assert correlated.standard_error == pytest.approx(1.5 * 0.01, rel=1e-9)
    numeric = st.delta_method(b, lambda v: v ** 3)
    assert numeric.standard_error == pytest.approx(3 * 4.0 * 0.04, rel=1e-8)


# ---------------------------------------------------------------------------
# ensembles
# ---------------------------------------------------------------------------
def test_ensemble_mean_has_nominal_coverage():
    rng = np.random.default_rng(13)
    trials = 2000
    samples = rng.normal(2.0, 0.5, size=(trials, 30))
    ests = [st.ensemble_mean(s) for s in samples]
    z = np.array([e.z_score(2.0) for e in ests])
    # with an estimated SE, z is Student-t with n - 1 = 29 degrees of freedom
    assert binomial_consistent(int(np.sum(np.abs(z) > 2)), trials,
                               2 * scipy.stats.t.sf(2.0, 29))
    assert ests[0].standard_error == pytest.approx(samples[0].std(ddof=1) / math.sqrt(30))


def test_paper_stopping_rule_stops_far_from_three_percent_accuracy():
    """The seed paper's rule (< 3 % change for 5 additions) is not a 3 % error bar."""
    rng = np.random.default_rng(19)
    rel_se_at_stop, sizes = [], []
    for _ in range(300):
        values = rng.gamma(4.0, 0.25, size=400)      # one realization scatters by 50 %
        history = np.cumsum(values) / np.arange(1, values.size + 1)
        n = next(k for k in range(2, values.size + 1)
                 if st.paper_stopping_rule(history[:k]))
        rel_se_at_stop.append(st.ensemble_mean(values[:n]).relative_error)
        sizes.append(n)
    assert np.median(sizes) < 40
    assert np.median(rel_se_at_stop) > 0.08


def test_target_relative_error_rule_reaches_its_target():
    e = st.ensemble_mean(np.random.default_rng(3).gamma(4.0, 0.25, 1200))
    assert st.target_relative_error_reached(e, 0.03)
    assert e.relative_error == pytest.approx(0.5 / math.sqrt(1200), rel=0.1)


# ---------------------------------------------------------------------------
# distributions
# ---------------------------------------------------------------------------
def test_ks_on_thinned_gaussian_ar1_rejects_at_the_nominal_rate():
    phi, seeds, n = 0.9, 400, 20_000
    x = ar1(np.random.default_rng(31), phi, (seeds, n))
    results = [st.ks_test_gaussian(r, 0.0, 1.0) for r in x]
    rejected = sum(r.pvalue < 0.05 for r in results)
    assert binomial_consistent(rejected, seeds, 0.05)
    assert all(r.stride >= 2 * ar1_tau(phi) for r in results)
    # negative control: the same samples without thinning reject far too often
    unthinned = sum(st.ks_test_gaussian(r, 0.0, 1.0, stride=1).pvalue < 0.05
                    for r in x[:100])
    assert unthinned > 30


def test_ks_rejects_a_gaussian_whose_variance_is_off_by_20_percent():
    x = ar1(np.random.default_rng(32), 0.9, 1_000_000)
    right = st.ks_test_gaussian(x, 0.0, 1.0)
    wrong = st.ks_test_gaussian(x, 0.0, math.sqrt(1.2))
    assert right.pvalue > 1e-3
    assert wrong.pvalue < 1e-6
    assert wrong.samples_used == right.samples_used > 25_000


def test_ks_against_any_cdf_pools_realizations():
    rng = np.random.default_rng(33)
    rows = [rng.exponential(1.0, size=n) for n in (300, 700, 1000)]
    res = st.ks_test(rows, scipy.stats.expon.cdf, autocorrelation_time=0.5)
    assert res.stride == 3 and res.samples_used == 100 + 234 + 334


def test_histogram_density_error_bars_match_bin_scatter():
    rng = np.random.default_rng(41)
    n, bins = 200_000, 40
    x = rng.standard_normal(n)
    h = st.histogram_density(x, bins=bins, range=(-4.0, 4.0))
    width = 8.0 / bins
    p = np.diff(scipy.stats.norm.cdf(h.edges))
    z = (h.density - p / width) / h.error
    assert np.allclose(h.error, np.sqrt(h.counts) / (n * width))
    assert np.sum(z[h.counts > 20] ** 2) < scipy.stats.chi2.ppf(0.9999, np.sum(h.counts > 20))
    assert np.sum(h.density * width) == pytest.approx(np.mean(np.abs(x) < 4), rel=1e-12)


# ---------------------------------------------------------------------------
# input checking
# ---------------------------------------------------------------------------
def test_bad_input_raises_parameter_error_naming_the_parameter():
    with pytest.raises(ParameterError, match="method must be one of"):
        st.mean([1.0, 2.0], method="bootstrap")
    with pytest.raises(ParameterError, match="realization 1"):
        st.mean([[1.0, 2.0], []])
    with pytest.raises(ParameterError, match="NaN"):
        st.mean([1.0, np.nan])
    with pytest.raises(ParameterError, match="length"):
        st.persistence_length_from_tip([0.1, -0.1], -1.0)
    with pytest.raises(ParameterError, match="one 1-D series"):
        st.blocking_standard_error(np.zeros((2, 10)))
    with pytest.raises(ParameterError, match="at least 2"):
        st.ensemble_mean([1.0])


def test_ragged_realizations_are_accepted():
    e = st.mean([[1.0, 2.0, 3.0], [4.0]], method="iid", combine="within")
    assert e.value == 2.5
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnreliableEstimateWarning)
        assert st.mean([np.ones(10), np.ones(3)], "autocorrelation").standard_error == 0.0
