"""Ensembles and observables against theory (issue 4): the seed paper's MSD
validation, the grafted microtubule, and reproducibility across executors.

Statistical checks: fixed seeds, 4-SE tolerances, SEs from independent
realizations (16 for the MSD, so the Student-t tails of the SE estimate stay
negligible) or autocorrelation-aware blocking (tip samples)."""
import numpy as np
import pytest
from conftest import KT, microtubule_material
from simulation import quiet

from polyfem import theory
from polyfem.beam import Filament
from polyfem.dynamics.drag import default_drag, slender_body_drag
from polyfem.dynamics.integrator import ThetaMethod
from polyfem.dynamics.model import BrownianFilament
from polyfem.dynamics.schedule import ConstantSchedule
from polyfem.ensemble import run_ensemble
from polyfem.linear_response import discrete_linear_end_to_end_msd
from polyfem.observables import EndToEndMSD, TipPosition
from polyfem.simulation import Simulation
from polyfem.statistics import ks_test_gaussian

quiet()


def build(boundary, length, chi=None, elements=20, dt_per_tau=1000, duration_tau=100,
          observables=(), equilibration_tau=0.0, threads=True):
    fil = Filament(length, elements, microtubule_material(chi), boundary=boundary)
    zeta = slender_body_drag(1e-3, length, fil.section.diameter)
    shear = fil.shear_stiffness if chi is not None else None
    tau = theory.longest_relaxation_time(boundary, length, fil.bending_stiffness, zeta,
                                         shear_stiffness=shear)
    dt = tau / dt_per_tau
    model = BrownianFilament(fil, default_drag(fil, KT, dt, coefficient=zeta), KT, ThetaMethod(),
                             threads=threads)
    schedule = ConstantSchedule(dt, duration_tau * tau, equilibration=equilibration_tau * tau)
    return Simulation(model, schedule, list(observables)), tau, dt, zeta


@pytest.fixture(scope="module", params=[("free", 10.0), ("hinged", 20.0)],
                ids=["free-10um", "hinged-20um"])
def msd_ensemble(request):
    """16 realizations of 130 tau_c at dt = tau_c/1000 (exact tau_1), N = 20, the
    seed paper's microtubule; MSD with time-origin averaging (multi-tau)."""
    boundary, length = request.param
    sim, tau, dt, zeta = build(boundary, length, duration_tau=130, observables=[EndToEndMSD()])
    res = run_ensemble(sim, 16, seed=101)
    msd = sim.summarize(res.results)["end_to_end_msd"]
    return boundary, length, sim, tau, dt, zeta, msd


def test_msd_matches_the_discretised_models_own_linear_theory_over_four_decades(msd_ensemble):
    """Every lag from 4e-3 to 80 tau_c (four decades) within 4 SE of the exact
    second-order MSD of the same N = 20 model at the same step
    (polyfem.linear_response: its modes, its theta-method decay, its resolved
    axial-stretch share): the nonlinear simulator reproduces its linearisation."""
    from polyfem.linear_response import discrete_end_to_end_msd

    boundary, length, sim, tau, dt, zeta, msd = msd_ensemble
    t = np.asarray(msd["t"])
    sel = (t >= 4e-3 * tau) & (t <= 80 * tau)
    assert t[sel].max() / t[sel].min() >= 1e4
    expected = discrete_end_to_end_msd(sim.model, np.rint(t[sel] / dt), dt)
    value, se = np.asarray(msd["value"])[sel], np.asarray(msd["se"])[sel]
    z = (value - expected) / se
    assert np.all(np.abs(z) < 4), (t[sel][np.abs(z) >= 4] / tau, z[np.abs(z) >= 4])
    # resolution, measured with these seeds: at lags <= 0.1 tau_c the SE is <= 1.7 % (free)
    # and <= 3.2 % (hinged) of the MSD, so an error of 7 % / 13 % there fails this test (a
    # 20 % error in the drag or in the noise variance does); beyond 0.1 tau_c the SE grows to
    # 5-9 %. A 1 % error is NOT resolved by this ensemble (docs/benchmarks.md).
    short = t[sel] <= 0.1 * tau
    assert np.all(se[short] / expected[short] < (0.02 if boundary == "free" else 0.035))


def test_rescaled_msd_agrees_with_the_wlc_theory_where_the_mesh_is_resolved(msd_ensemble):
    """F(t) = MSD 90 lp^2/L^4 against t/tau_c: within 4 SE of the continuum mode
    sum (T§2.3, for the time step used, plus the resolved stretch share) for
    0.1 <= t/tau_c <= 80; at shorter lags the 20-element mesh lowers the MSD
    (14 % at 1e-3 tau_c for free ends, test below); the seed paper's tau_c
    (its q_1 for free and hinged ends swapped, T§1) shifts the curve by a
    factor 5 in time and is excluded."""
    boundary, length, sim, tau, dt, zeta, msd = msd_ensemble
    fil = sim.model.filament
    t = np.asarray(msd["t"])
    sel = (t >= 0.1 * tau) & (t <= 80 * tau)
    theory_msd = (theory.end_to_end_msd(t[sel], boundary, length, fil.bending_stiffness, zeta, KT,
                                        time_step=dt)
                  + discrete_linear_end_to_end_msd(sim.model, np.rint(t[sel] / dt), dt))
    value, se = np.asarray(msd["value"])[sel], np.asarray(msd["se"])[sel]
    assert np.all(np.abs(value - theory_msd) < 4 * se)
    paper_tau = theory.longest_relaxation_time(boundary, length, fil.bending_stiffness, zeta,
                                               convention="paper")
    early = (t[sel] >= 0.1 * tau) & (t[sel] <= 2 * tau)
    shifted = theory.end_to_end_msd(t[sel][early] * tau / paper_tau, boundary, length,
                                    fil.bending_stiffness, zeta, KT)
    assert np.mean(np.abs(value[early] - shifted) > 4 * se[early]) > 0.5


@pytest.mark.parametrize("boundary,length", [("free", 10.0), ("hinged", 20.0)])
def test_discretised_msd_converges_to_the_continuum_at_second_order(boundary, length):
    """The exact linear MSD of the FE model approaches the WLC mode sum as N
    doubles (20, 40, 80): the largest relative gap over 1e-3..100 tau_c falls
    by > 3x per doubling; at N = 20 the plateau is within 1.5 %."""
    from polyfem.linear_response import discrete_end_to_end_msd

    gaps = []
    for n in [20, 40, 80]:
        fil = Filament(length, n, microtubule_material(), boundary=boundary)
        zeta = slender_body_drag(1e-3, length, fil.section.diameter)
        tau = theory.longest_relaxation_time(boundary, length, fil.bending_stiffness, zeta)
        dt = tau / 1000
        model = BrownianFilament(fil, default_drag(fil, KT, dt, coefficient=zeta), KT, ThetaMethod())
        lags = np.array([1, 4, 10, 100, 1000, 100000])
        fe = discrete_end_to_end_msd(model, lags, dt)
        cont = (theory.end_to_end_msd(lags * dt, boundary, length, fil.bending_stiffness, zeta, KT,
                                      time_step=dt)
                + discrete_linear_end_to_end_msd(model, lags, dt))
        gap = np.abs(fe / cont - 1)
        gaps.append(gap.max())
        if n == 20:
            assert gap[-1] < 0.015
    assert gaps[0] / gaps[1] > 3 and gaps[1] / gaps[2] > 3, gaps


@pytest.fixture(scope="module")
def grafted_isotropic_ensemble():
    sim, tau, dt, zeta = build("grafted", 10.0, dt_per_tau=200, duration_tau=250,
                               observables=[TipPosition(every=0.0)])
    sim.observables[0].every = tau / 20
    res = run_ensemble(sim, 8, seed=202)
    return sim, res, tau


def test_grafted_microtubule_tip_variance_and_persistence_length(grafted_isotropic_ensemble):
    """L = 10 um: <y^2> = kBT(L^3 (1 - 1/(4N^2))/(3EI) + L/(k_sGA)) and
    lp = L^3/(3<y^2>) = EI/kBT = 5364 um (not the paper's 6.3 mm) within 4 SE."""
    sim, res, tau = grafted_isotropic_ensemble
    s = sim.summarize(res.results)["tip"]
    fil = sim.model.filament
    expected = theory.timoshenko_tip_variance(10.0, fil.bending_stiffness, fil.shear_stiffness, KT,
                                              elements=fil.elements)
    assert abs(s["y_mean_square"] - expected) < 4 * s["y_mean_square_se"]
    lp_fe = 10.0 ** 3 / (3 * expected)
    lp = s["persistence_length"]
    assert abs(lp["value"] - lp_fe) < 4 * lp["se"]
    assert abs(lp["value"] - 6300.0) > 4 * lp["se"]  # the paper's 6.3 mm is excluded
    assert 4 * lp["se"] < 0.25 * lp_fe  # a 2x error in the noise (lp halved) would fail


def test_grafted_tip_y_is_gaussian_and_mean_shortening_matches(grafted_isotropic_ensemble):
    """P(y) Gaussian with the theory variance (Kolmogorov-Smirnov on samples
    thinned to be independent: p > 0.001), and <L - x_tip> = L^2/(4 lp) (T§3.2)
    within 4 SE; the x distribution is skewed toward short x (not Gaussian)."""
    sim, res, tau = grafted_isotropic_ensemble
    fil = sim.model.filament
    lp = fil.bending_stiffness / KT
    ys = [r["tip.y"] for r in res.results]
    sd = np.sqrt(theory.timoshenko_tip_variance(10.0, fil.bending_stiffness, fil.shear_stiffness,
                                                KT, elements=fil.elements))
    pvals = [ks_test_gaussian(y, 0.0, sd).pvalue for y in ys]
    from scipy.stats import combine_pvalues
    assert combine_pvalues(pvals).pvalue > 1e-3
    s = sim.summarize(res.results)["tip"]
    expected = theory.tip_shortening_mean(10.0, lp)
    assert abs(s["shortening_mean"] - expected) < 4 * s["shortening_mean_se"], \
        (s["shortening_mean"], expected)
    x = np.concatenate([r["tip.x"] for r in res.results])
    skew = np.mean((x - x.mean()) ** 3) / x.std() ** 3
    assert skew < -1.0  # T§3.2: skewness of delta 2.77, so x is skewed to short x


@pytest.mark.parametrize("length", [5.0, 20.0])
def test_shear_soft_grafted_tip_variance_is_timoshenko_equipartition(length):
    """chi = 6: <y^2> = kBT(L^3 (1 - 1/(4N^2))/(3EI) + L/(k_sGA)) (the static
    Timoshenko cantilever, exact by equipartition; T§3.1, T§8 item 5) within 4 SE."""
    sim, tau, dt, zeta = build("grafted", length, chi=6, dt_per_tau=200, duration_tau=250,
                               observables=[TipPosition()])
    sim.observables[0].every = tau / 20
    res = run_ensemble(sim, 4, seed=303)
    s = sim.summarize(res.results)["tip"]
    fil = sim.model.filament
    expected = theory.timoshenko_tip_variance(length, fil.bending_stiffness, fil.shear_stiffness,
                                              KT, elements=fil.elements)
    assert abs(s["y_mean_square"] - expected) < 4 * s["y_mean_square_se"], (s["y_mean_square"], expected)
    assert 4 * s["y_mean_square_se"] < 0.25 * expected
