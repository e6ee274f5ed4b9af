"""The Metropolis-adjusted step samples the exact Boltzmann distribution of the
discretised model at any time step (docs/model.md section 6, docs/THEORY.md section 10).

References: the exact discrete chain (independent strains; polyfem.theory.chain), checked
against its own direct sampler; kernel pieces against closed forms and their inverses."""
import numpy as np
import pytest
from conftest import KT
from simulation import microtubule, quiet

from polyfem import theory
from polyfem.dynamics.drag import Drag
from polyfem.dynamics.integrator import MetropolisAdjusted
from polyfem.dynamics.model import BrownianFilament
from polyfem.kernels import metropolis
from polyfem.material import make_material
from polyfem.statistics import mean

quiet()

SECTION_I = 1.66897e-8  # microtubule tube, um^4


def flexible(length, elements, ratio, boundary="free"):
    """A filament of L/lp = ratio (lp = EI/kT, the 2-D persistence length EI/kT)."""
    lp = length / ratio
    return microtubule(length, elements, boundary=boundary,
                       material=make_material("isotropic", E=lp * KT / SECTION_I, nu=0.3))


def tau1(fil, zeta):
    return zeta * fil.length ** 4 / (fil.bending_stiffness * 4.730041 ** 4)


def test_polar_increment_is_the_exact_inverse_of_the_polar_update():
    fil = flexible(10.0, 12, 3.0)
    model = BrownianFilament(fil, Drag(2e-3, rotational="rayleigh"), KT)
    rng = np.random.default_rng(4)
    for seed in range(5):
        x = model.new_realization(seed, initial="equilibrium").q
        dq = rng.standard_normal(x.size) * 0.05
        y = np.empty_like(x)
        metropolis.polar_update(x, dq, fil.element_lengths, y)
        back = np.empty_like(x)
        metropolis.polar_increment(x, y, back)
        assert np.allclose(back, dq, atol=1e-12, rtol=0)


def test_material_stiffness_is_the_tangent_of_the_unstressed_state_and_the_skfem_form():
    fil = flexible(10.0, 8, 1.0)
    q0 = fil.reference_state()
    km = fil.material_stiffness(q0)
    assert np.allclose(km, fil.tangent_stiffness(q0), rtol=1e-12, atol=1e-9)
    assert np.allclose(km, fil.linear_stiffness().toarray(), rtol=1e-9, atol=1e-9)
    # positive semi-definite at a deflected state (the geometric part is excluded)
    model = BrownianFilament(fil, Drag(2e-3, rotational="rayleigh"), KT)
    q = model.new_realization(1, initial="equilibrium").q
    assert np.linalg.eigvalsh(fil.material_stiffness(q)).min() > -1e-9


def test_chain_sampler_matches_the_closed_form_mean_square_end_to_end():
    """Two independent computations of the oracle: direct sampling and the closed form."""
    fil = flexible(10.0, 20, 4.0)
    args = (fil.length, fil.elements, fil.axial_stiffness, fil.shear_stiffness,
            fil.bending_stiffness, KT)
    stats = theory.chain_end_to_end_statistics(*args, samples=400_000, rng=3)
    value, se = stats["mean_square"]
    exact = theory.chain_mean_square_end_to_end(*args)
    assert se / exact < 0.0025
    assert abs(value - exact) < 4 * se


def run_metropolis(fil, dt, steps, realizations, seed, every, rotational="rayleigh"):
    model = BrownianFilament(fil, Drag(2e-3, rotational=rotational), KT, MetropolisAdjusted())
    rs = [model.new_realization(s, initial="equilibrium")
          for s in np.random.SeedSequence(seed).spawn(realizations)]
    rec = model.advance(rs, steps, dt, record_every=every, record_dofs=np.arange(fil.n_dofs))
    return model, rs, rec


def test_linear_limit_is_accepted_almost_always():
    """For a nearly straight filament with resolved rotations the proposal is the exactly
    reversible linear scheme: rejections come only from the (tiny) nonlinearity."""
    fil = flexible(10.0, 10, 1e-3)
    model, rs, _ = run_metropolis(fil, tau1(fil, 2e-3) / 100, 2000, 2, 1, 100,
                                  rotational=0.1)
    acc = np.mean([r.statistics.acceptance_rate for r in rs])
    assert acc > 0.99, acc


@pytest.mark.slow
def test_flexible_free_filament_is_exact_at_a_coarse_step():
    """L = 2 lp, N = 10, dt = tau_1/10 (the theta method is 2-3 % low here): <R^2> and
    <kappa^2> against the exact chain, SE <= 0.25 %."""
    fil = flexible(10.0, 10, 2.0)
    dt = tau1(fil, 2e-3) / 10
    model, rs, rec = run_metropolis(fil, dt, 260_000, 4, 11, 20)
    n = fil.elements
    dx = rec[:, :, 3 * n] - rec[:, :, 0]
    dy = rec[:, :, 3 * n + 1] - rec[:, :, 1]
    r2 = mean(list(dx ** 2 + dy ** 2))
    args = (fil.length, n, fil.axial_stiffness, fil.shear_stiffness, fil.bending_stiffness, KT)
    exact = theory.chain_mean_square_end_to_end(*args)
    assert r2.standard_error / exact < 0.0025
    assert r2.agrees_with(exact, n_se=4), (r2, exact)
    psi = rec[:, :, 2::3]
    kappa = np.diff(psi, axis=2) / fil.element_lengths[0]
    k2 = mean(list((kappa ** 2).mean(axis=2)))
    k2_exact = theory.chain_mean_square_curvature(fil.element_lengths[0],
                                                  fil.bending_stiffness, KT)
    assert k2.standard_error / k2_exact < 0.0025
    assert k2.agrees_with(k2_exact, n_se=4), (k2, k2_exact)


@pytest.mark.slow
def test_grafted_chi6_tip_variance_is_exact_at_a_coarse_step():
    """The paper's shear-soft microtubule (chi = 6, L = 10 um, N = 20) at dt = tau_c/10,
    where the theta method's shear channel is biased (-10.8 % measured, issue 14): the tip
    <y^2> against the exact Reissner chain, SE <= 0.25 %."""
    from simulation import grafted_relaxation_time

    fil = microtubule(10.0, 20, chi=6, boundary="grafted")
    dt = grafted_relaxation_time(fil, 2e-3) / 10
    model = BrownianFilament(fil, Drag(2e-3, rotational="rayleigh"), KT, MetropolisAdjusted())
    rs = [model.new_realization(s, initial="equilibrium")
          for s in np.random.SeedSequence(23).spawn(4)]
    rec = model.advance(rs, 900_000, dt, record_every=5,
                        record_dofs=np.array([3 * fil.elements + 1]))
    est = mean(list(rec[:, :, 0] ** 2))
    exact = theory.reissner_chain_tip_moments(fil.length, fil.elements, fil.bending_stiffness,
                                              KT, shear_stiffness=fil.shear_stiffness
                                              ).mean_square_y
    assert est.standard_error / exact < 0.0025, est
    assert est.agrees_with(exact, n_se=4), (est, exact)
    assert min(r.statistics.acceptance_rate for r in rs) > 0.99


@pytest.mark.slow
def test_flexible_grafted_tip_is_exact_at_a_coarse_step():
    """A grafted actin-like filament, L = 2 lp, N = 10, dt = tau_c/10 (a rms thermal kick of
    5.7 element lengths per step, where no theta step is near its continuum): the tip <y^2>
    against the exact Reissner chain at any deflection (strains independent, closed form;
    THEORY.md section 3.3), SE <= 0.25 %; the tip <x> at SE <= 0.5 %, Var x at SE <= 0.75 %."""
    from simulation import grafted_relaxation_time

    fil = flexible(10.0, 10, 2.0, boundary="grafted")
    dt = grafted_relaxation_time(fil, 2e-3) / 10
    model, rs, rec = run_metropolis(fil, dt, 300_000, 4, 5, 5)
    n = fil.elements
    tip = theory.reissner_chain_tip_moments(fil.length, n, fil.bending_stiffness, KT,
                                            shear_stiffness=fil.shear_stiffness,
                                            axial_stiffness=fil.axial_stiffness)
    x, y = rec[:, :, 3 * n], rec[:, :, 3 * n + 1]
    y2 = mean(list(y ** 2))
    assert y2.standard_error / tip.mean_square_y < 0.0025, y2
    assert y2.agrees_with(tip.mean_square_y, n_se=4), (y2, tip.mean_square_y)
    xm = mean(list(x))
    assert xm.standard_error / tip.mean_x < 0.005, xm
    assert xm.agrees_with(tip.mean_x, n_se=4), (xm, tip.mean_x)
    vx = mean(list((x - tip.mean_x) ** 2))
    assert vx.standard_error / tip.variance_x < 0.0075, vx
    assert vx.agrees_with(tip.variance_x, n_se=4), (vx, tip.variance_x)
    assert min(r.statistics.acceptance_rate for r in rs) > 0.8


ABAQUS_EMULATION = """
[filament]
length = 5.0
elements = 20
[material]
model = "transversely-isotropic"
E1 = 1.3e9
nu = 0.3
chi = 6
[section]
abaqus_shear_compensation = true
shear_coefficient = 0.53
[boundary]
kind = "grafted"
[run]
dt = "tau/10"
duration = "10 tau"
[observe]
tip = {}
"""


@pytest.mark.slow
def test_extremely_shear_soft_residual_is_removed_by_the_metropolis_step():
    """The Abaqus shear emulation at chi = 6 (shear strains ~1-3 per element), where the
    theta method's lp is 5-9 % off (docs/reproduction.md section 4): the Metropolis step
    at dt = tau_c/10 gives the exact chain's tip <y^2> (SE <= 0.25 %)."""
    from polyfem.scene import build_simulation, load_scene

    sim = build_simulation(load_scene(ABAQUS_EMULATION).points[0])
    fil, kT = sim.model.filament, sim.model.kT
    model = BrownianFilament(fil, Drag(sim.model.drag.coefficient, rotational="rayleigh"), kT,
                             MetropolisAdjusted())
    rs = [model.new_realization(s, initial="equilibrium")
          for s in np.random.SeedSequence(31).spawn(4)]
    rec = model.advance(rs, 800_000, sim.schedule.dt, record_every=5,
                        record_dofs=np.array([3 * fil.elements + 1]))
    est = mean(list(rec[:, :, 0] ** 2))
    exact = theory.reissner_chain_tip_moments(fil.length, fil.elements, fil.bending_stiffness,
                                              kT, shear_stiffness=fil.shear_stiffness
                                              ).mean_square_y
    assert est.standard_error / exact < 0.0025, est
    assert est.agrees_with(exact, n_se=4), (est, exact)


@pytest.mark.slow
@pytest.mark.parametrize("ratio,steps", [(0.6, 200_000), (4.0, 500_000)])
def test_actin_like_free_filament_is_the_exact_chain(ratio, steps):
    """Free filament at L/lp = 0.6 and 4 (actin's range), N = 10, dt = tau_1/10: <R^2> and
    <kappa^2> against the exact discrete chain, SE <= 0.25 %."""
    fil = flexible(10.0, 10, ratio)
    model, rs, rec = run_metropolis(fil, tau1(fil, 2e-3) / 10, steps, 4, 13, 20)
    n = fil.elements
    r2 = mean(list((rec[:, :, 3 * n] - rec[:, :, 0]) ** 2
                   + (rec[:, :, 3 * n + 1] - rec[:, :, 1]) ** 2))
    exact = theory.chain_mean_square_end_to_end(fil.length, n, fil.axial_stiffness,
                                                fil.shear_stiffness, fil.bending_stiffness, KT)
    kappa = np.diff(rec[:, :, 2::3], axis=2) / fil.element_lengths[0]
    k2 = mean(list((kappa ** 2).mean(axis=2)))
    k2_exact = theory.chain_mean_square_curvature(fil.element_lengths[0],
                                                  fil.bending_stiffness, KT)
    for est, ref in ((r2, exact), (k2, k2_exact)):
        assert est.standard_error / ref < 0.0025, (est, ref)
        assert est.agrees_with(ref, n_se=4), (est, ref)


@pytest.mark.slow
def test_tip_msd_does_not_move_when_dt_is_halved():
    """Grafted chi = 6 microtubule (L = 10 um, N = 20), physical Rayleigh rotational drag:
    the tip y-MSD at lag 0.1 tau_c is the same at dt = tau_c/50 and tau_c/100 within 4 SE of
    the difference (each MSD at SE <= 0.25 %; 40 realizations of 400 tau_c)."""
    from simulation import grafted_relaxation_time

    fil = microtubule(10.0, 20, chi=6, boundary="grafted")
    tc = grafted_relaxation_time(fil, 2e-3)
    msd = {}
    for per in (50, 100):
        dt = tc / per
        model = BrownianFilament(fil, Drag(2e-3, rotational="rayleigh"), KT,
                                 MetropolisAdjusted())
        rs = [model.new_realization(s, initial="equilibrium")
              for s in np.random.SeedSequence(5).spawn(40)]
        every = per // 50
        steps = int(400 * per) // every * every
        y = model.advance(rs, steps, dt, record_every=every,
                          record_dofs=np.array([3 * fil.elements + 1]))[:, :, 0]
        lag = 5  # 0.1 tau_c at one record per tau_c/50
        per_realization = ((y[:, lag:] - y[:, :-lag]) ** 2).mean(axis=1)
        msd[per] = (per_realization.mean(),
                    per_realization.std(ddof=1) / np.sqrt(per_realization.size))
    (a, sa), (b, sb) = msd[50], msd[100]
    assert sa / a < 0.0025 and sb / b < 0.0025, msd
    assert abs(a - b) < 4 * np.hypot(sa, sb), msd
