"""Brownian dynamics in the linear regime: the theta method against closed forms
(issue 3, items 1-4). In the linear regime (kBT so small that the geometric
nonlinearity is invisible) every C-orthonormal mode a_i of K phi = lambda C phi is an
independent Ornstein-Uhlenbeck process, so the discrete scheme can be checked mode by
mode against THEORY.md section 6:

    Var a_i = (kBT/lambda_i) / (1 + (theta - 1/2) lambda_i h)      (no correction)
    Var a_i = kBT/lambda_i                                         (exact-equilibrium correction)
"""
import numpy as np
import pytest
from conftest import KT, microtubule_material
from simulation import normal_modes

from polyfem.beam import Filament
from polyfem.dynamics.drag import Drag, slender_body_drag
from polyfem.dynamics.integrator import ThetaMethod
from polyfem.dynamics.model import BrownianFilament
from polyfem.statistics import mean_square
from polyfem.theory import theta_method_stationary_variance

LINEAR_KT = KT * 1e-10  # geometric nonlinearity ~ sqrt(kT): invisible



def amplitudes(model, samples, phi, c):
    """a = phi^T C (q - q_ref) for recorded free-DOF samples (realizations, time, n_free)."""
    ref = model.filament.reference_state()[model.free]
    return np.einsum("rtn,nm->rtm", samples - ref, c @ phi)


def run_linear(theta, correction, dt, steps, realizations=4, seed=0, elements=8):
    fil = Filament(2.0, elements, microtubule_material(3), boundary="grafted")
    drag = Drag(slender_body_drag(1e-3, 2.0, fil.section.diameter), rotational=1e-6)
    model = BrownianFilament(fil, drag, LINEAR_KT,
                             ThetaMethod(theta=theta, equilibrium_correction=correction))
    seeds = np.random.SeedSequence(seed).spawn(realizations)
    rs = [model.new_realization(s, initial="equilibrium") for s in seeds]
    free_dofs = np.flatnonzero(model.free)
    model.advance(rs, 200, dt)
    rec = model.advance(rs, steps, dt, record_every=1, record_dofs=free_dofs)
    return model, rec


@pytest.mark.parametrize("theta", [0.5, 1.0])
def test_mode_variances_follow_the_theta_method_closed_form(theta):
    """Modes with lambda h from ~0.1 to ~1e8: theta = 1/2 keeps every variance exact,
    backward Euler cools them by 1/(1 + lambda h/2); each mode within 4 SE.
    At theta = 1/2 a mode with lambda h >> 1 is undamped (amplification -> -1),
    its square decorrelates only over ~lambda h/8 steps, so only lambda h < 100 is
    checked there: that is THEORY.md's caution about theta = 1/2 on stiff modes."""
    dt = 2e-5
    model, rec = run_linear(theta, (), dt, 6000)
    lam, phi, c = normal_modes(model)
    a = amplitudes(model, rec, phi, c)
    cooled = 0
    for i in range(lam.size):
        if theta == 0.5 and lam[i] * dt > 100:
            continue
        est = mean_square(list(a[:, :, i]))
        expected = theta_method_stationary_variance(lam[i], LINEAR_KT, dt, theta) / 1.0
        # theta_method_stationary_variance(rate, D, h, theta) = (D/rate)/(1 + (theta-1/2) rate h)
        assert est.agrees_with(expected, n_se=4), (i, lam[i] * dt, est, expected)
        exact = LINEAR_KT / lam[i]
        if abs(expected - exact) > 10 * est.standard_error:
            cooled += 1
    if theta == 1.0:
        assert cooled >= 10  # power: the cooling of the stiff modes is resolved


def test_exact_equilibrium_correction_makes_every_linear_mode_exact():
    """Backward Euler with the discrete-FDT correction on all strain channels:
    Var a_i = kBT/lambda_i for every mode, and the modes are uncorrelated
    (the sampled covariance of the nodal DOFs is kBT K^-1)."""
    dt = 2e-5
    model, rec = run_linear(1.0, ("axial", "shear", "bending"), dt, 6000)
    lam, phi, c = normal_modes(model)
    a = amplitudes(model, rec, phi, c)
    var = np.empty(lam.size)
    for i in range(lam.size):
        est = mean_square(list(a[:, :, i]))
        var[i] = est.value
        assert est.agrees_with(LINEAR_KT / lam[i], n_se=4), (i, lam[i] * dt, est)
    # off-diagonal correlations vanish: |corr_ij| within 5 / sqrt(effective samples)
    flat = a.reshape(-1, lam.size)
    corr = np.corrcoef(flat.T)
    off = corr[~np.eye(lam.size, dtype=bool)]
    assert np.abs(off).max() < 5.0 / np.sqrt(flat.shape[0] / 50.0)


def test_threaded_batch_gives_bitwise_the_serial_numbers():
    """Realizations advanced together on numba threads, one by one, or in another
    batch order produce identical bits (each owns its noise rows and work arrays)."""
    from polyfem.dynamics.drag import default_drag

    fil = Filament(5.0, 10, microtubule_material(6), boundary="grafted")
    dt = 1e-4
    results = {}
    for mode in ["serial-batch", "threads", "one-by-one"]:
        model = BrownianFilament(fil, default_drag(fil, KT, dt), KT, ThetaMethod(),
                                 threads=(mode == "threads"))
        rs = [model.new_realization(np.random.SeedSequence([3, i]), initial="equilibrium")
              for i in range(4)]
        if mode == "one-by-one":
            rec = np.concatenate([model.advance([r], 500, dt, record_every=5, record_dofs=[31])
                                  for r in rs])
        else:
            rec = model.advance(rs, 500, dt, record_every=5, record_dofs=[31])
        results[mode] = (rec, np.stack([r.q for r in rs]))
    for mode in ["threads", "one-by-one"]:
        assert np.array_equal(results[mode][0], results["serial-batch"][0])
        assert np.array_equal(results[mode][1], results["serial-batch"][1])
