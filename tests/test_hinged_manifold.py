"""The hinged planar step on its constraint manifold (polyfem.kernels.hinged_manifold,
docs/model.md section 10.5): the compiled kernel against its dense numpy twin, and the
equilibrium it samples against the exact hinged chain (the free chain weighted by 1/R,
polyfem.theory.hinged_chain_statistics, docs/THEORY.md section 10.6) in the flexible
regime, where the theta step is off (docs/model.md section 10.4) and the Newton proposal
hardly moves (hinged actin, L = 2 lp, N = 10, tau_c/1000: 0 of 50 accepted)."""
import numpy as np
import pytest
from conftest import KT, check_against, hinged_microtubule_section_filament, microtubule_material

from polyfem import theory
from polyfem.beam import Filament, band_to_dense
from polyfem.dynamics.drag import Drag
from polyfem.dynamics.integrator import MetropolisAdjusted
from polyfem.dynamics.model import BrownianFilament
from polyfem.kernels import hinged_manifold, metropolis
from polyfem.kernels.metropolis_reference import (
    chain_coordinates,
    chain_jacobian,
    chain_state,
    hinged_manifold_step,
)
from polyfem.statistics import mean

ZETA = 2e-3     # pN s/um^2
LENGTH = 10.0   # um


def _twin_model(length_over_lp):
    length, elements = 5.0, 6
    fil = Filament(length, elements, microtubule_material(None), boundary="hinged")
    fil.params[:, 2] = KT * length / length_over_lp
    f = np.zeros(fil.n_dofs)
    f[-3] = -KT / length      # a compressive end load
    f[-1] = 0.3 * KT          # and an end moment
    return BrownianFilament(fil, Drag(ZETA, rotational="rayleigh"), KT, MetropolisAdjusted(),
                            loads=f)


def test_chain_coordinates_invert_and_have_a_constant_jacobian():
    """zeta -> q is the inverse of q -> zeta, and |det dq/dzeta| does not depend on the
    state (for either anchor): the step's ratio carries no Jacobian of the coordinates."""
    model = _twin_model(3.0)
    l0 = model.filament.element_lengths
    dets = []
    for anchor in (None, model.hinged_anchor):
        for seed in (1, 2):
            q = model.new_realization(seed, initial="equilibrium").q
            z = chain_coordinates(q, l0, anchor)
            np.testing.assert_allclose(chain_state(z, l0, anchor), q, atol=1e-13)
            dets.append(abs(np.linalg.det(chain_jacobian(z, l0, anchor))))
    np.testing.assert_allclose(dets, dets[0], rtol=1e-10)


@pytest.mark.parametrize("length_over_lp,centroid", [(3.0, True), (3.0, False), (0.05, True)])
def test_compiled_hinged_step_follows_the_numpy_twin(length_over_lp, centroid):
    """Step by step from the kernel's own state, with a load: the same proposal and the same
    accept/reject decision in 60 steps, with both outcomes for the flexible chain (the stiff
    one, L = 0.05 lp, accepts nearly every step). (The twin projects with
    complex-step slopes in dense chain coordinates; the states agree to 2e-8 L, the
    round-off of the stiff axial modes through J^-1.)"""
    model = _twin_model(length_over_lp)
    assert model.hinged_manifold and not model.strain_proposal
    fil = model.filament
    anchor = model.hinged_anchor if centroid else np.eye(fil.element_lengths.size + 1)[0]
    dt = ZETA * fil.length ** 4 / fil.bending_stiffness / 5000
    r = model.new_realization(11, initial="equilibrium")
    assert r.q[1] == 0.0 and r.q[-2] == 0.0
    steps = 60
    noise = r.generator.standard_normal((1, steps, model.noise_width))
    c = band_to_dense(model.drag_band)
    q = r.q[None].copy()
    fq = r.fq[None].copy()
    accepted = 0
    for k in range(steps):
        start = q[0].copy()
        counters = np.zeros((1, metropolis.N_COUNTERS), np.int64)
        records = np.zeros((1, 1, fil.n_dofs))
        status = np.zeros(1, np.int64)
        hinged_manifold.run_block(q, fq, counters, noise[:, k:k + 1], dt, KT, model.loads,
                                  model.drag_band, model.anisotropy, model.free,
                                  fil.element_lengths, fil.params, fil.law.response,
                                  fil.measure_code, 1.0, anchor, 1, np.arange(fil.n_dofs),
                                  records, status)
        x, ok, log_a = hinged_manifold_step(fil, c, model.loads, KT, dt, start, noise[0, k],
                                            centroid=centroid)
        assert ok == (counters[0, metropolis.C_REJECT] == 0), (k, log_a)
        accepted += ok
        np.testing.assert_allclose(records[0, 0], x, rtol=0, atol=2e-8 * fil.length)
        assert records[0, 0, 1] == 0.0 and records[0, 0, -2] == 0.0
    assert 0 < accepted < steps or (length_over_lp < 1 and accepted == steps), accepted


def _run(ratio, elements, per_tau, tau1_run, seed, realizations=4):
    fil = hinged_microtubule_section_filament(LENGTH, ratio, elements)
    tau1 = ZETA * LENGTH ** 4 / (fil.bending_stiffness * np.pi ** 4)  # hinged mode 1
    model = BrownianFilament(fil, Drag(ZETA, rotational="rayleigh"), KT, MetropolisAdjusted())
    assert model.hinged_manifold
    rs = [model.new_realization(s, initial="equilibrium")
          for s in np.random.SeedSequence(seed).spawn(realizations)]
    every = max(per_tau // 10, 1)
    rec = model.advance(rs, int(tau1_run * per_tau), tau1 / per_tau, record_every=every,
                        record_dofs=np.arange(fil.n_dofs))
    n = elements
    r2 = (rec[:, :, 3 * n] - rec[:, :, 0]) ** 2
    k2 = np.mean((np.diff(rec[:, :, 2::3], axis=2) / fil.element_lengths[0]) ** 2, axis=2)
    ym2 = rec[:, :, 3 * (n // 2) + 1] ** 2
    exact = theory.hinged_chain_statistics(LENGTH, n, fil.axial_stiffness, fil.shear_stiffness,
                                           fil.bending_stiffness, KT, samples=4_000_000, rng=1)
    acc = np.mean([r.statistics.acceptance_rate for r in rs])
    return mean(list(r2)), mean(list(k2)), mean(list(ym2)), exact, acc



@pytest.mark.slow
@pytest.mark.parametrize("ratio,tau1_run,realizations", [(0.6, 500, 24), (2.0, 1000, 32)])
def test_hinged_manifold_samples_the_exact_hinged_chain(ratio, tau1_run, realizations):
    """L/lp = 0.6 and 2, N = 10, dt = tau_1/10, Rayleigh rotational drag, from exact
    hinged draws: <R^2> and <kappa^2> to 4 SE at SE <= 0.25 % (a 1 % error fails); at
    L/lp = 2 the midpoint <y^2> too, at SE <= 1 % (the long test below: 0.25 %). Over 20
    realizations or more, so that the SE is their scatter (the blocking SE of 4-16 long
    series came out 1.5-2 times too small at L/lp = 2)."""
    r2, k2, ym2, exact, acc = _run(ratio, 10, 10, tau1_run, seed=31, realizations=realizations)
    assert acc > 0.8, acc
    check_against(r2, exact["mean_square"], 0.0025)
    check_against(k2, exact["mean_square_curvature"], 0.0025)
    if ratio > 1:
        check_against(ym2, exact["mean_square_midpoint"], 0.01)


@pytest.mark.slow
def test_stiff_hinged_filament_at_a_coarse_step():
    """The stiff regime: L/lp = 0.002 (a microtubule), N = 10, dt = tau_1 (every mode
    relaxes by half or more per step), 20 x 30000 steps: the midpoint <y^2> and <kappa^2>
    against the exact hinged chain to 4 SE at SE <= 0.25 % (measured 1.0008 +- 0.0024 and
    0.9998 +- 0.0005 from another seed), acceptance 1.000."""
    r2, k2, ym2, exact, acc = _run(0.002, 10, 1, 30000, seed=43, realizations=20)
    assert acc > 0.999, acc
    check_against(k2, exact["mean_square_curvature"], 0.0025)
    check_against(ym2, exact["mean_square_midpoint"], 0.0025)


@pytest.mark.long
def test_hinged_manifold_midpoint_at_L_2_lp():
    """L/lp = 2, N = 10, tau_1/10, 32 x 10000 tau_1 (~1 min): the midpoint <y^2> to 4 SE at
    SE <= 0.25 %, with <R^2> and <kappa^2> (measured: 0.99795 +- 0.00202, 1.00091 +- 0.00061,
    0.99916 +- 0.00059 of the exact hinged chain, acceptance 0.873)."""
    r2, k2, ym2, exact, acc = _run(2.0, 10, 10, 10000, seed=32, realizations=32)
    check_against(r2, exact["mean_square"], 0.0025)
    check_against(k2, exact["mean_square_curvature"], 0.0025)
    check_against(ym2, exact["mean_square_midpoint"], 0.0025)


def test_threads_give_the_serial_numbers():
    """The hinged step on numba threads (BrownianFilament(threads=True)) gives bitwise the
    states, records and counters of the serial kernel, realization by realization."""
    outs = []
    for threads in (False, True):
        fil = hinged_microtubule_section_filament(LENGTH, 2.0, 10)
        model = BrownianFilament(fil, Drag(ZETA, rotational="rayleigh"), KT,
                                 MetropolisAdjusted(), threads=threads)
        rs = [model.new_realization(s, initial="equilibrium")
              for s in np.random.SeedSequence(5).spawn(4)]
        rec = model.advance(rs, 300, 0.05, record_every=10, record_dofs=np.arange(fil.n_dofs))
        outs.append((rec, np.stack([r.q for r in rs]), np.stack([r.counters for r in rs])))
    for a, b in zip(*outs):
        assert np.array_equal(a, b)
    assert 0 < outs[0][2][:, metropolis.C_REJECT].sum() < outs[0][2][:, metropolis.C_STEPS].sum()
