"""The compiled Metropolis chain step against its plain-numpy twin
(polyfem/kernels/metropolis_reference.py): same noise rows, same states, the same
accept/reject decisions, over many steps of a strongly fluctuating free chain and a
loaded grafted one."""
import numpy as np
import pytest
from conftest import KT, microtubule_material

from polyfem.beam import Filament, band_to_dense
from polyfem.dynamics.drag import Drag
from polyfem.dynamics.integrator import MetropolisAdjusted
from polyfem.dynamics.model import BrownianFilament
from polyfem.kernels import metropolis
from polyfem.kernels.metropolis_reference import chain_increment, chain_step, chain_update


def _lower_dense(band):
    w1, n = band.shape
    s = np.zeros((n, n))
    for k in range(w1):
        idx = np.arange(n - k)
        s[idx + k, idx] = band[k, : n - k]
    return s


def _model(boundary, length_over_lp, loads=False):
    length, elements = 5.0, 6
    fil = Filament(length, elements, microtubule_material(None), boundary=boundary)
    # soften the bending so that the chain bends strongly (lp = L / length_over_lp)
    fil.params[:, 2] = KT * length / length_over_lp
    f = np.zeros(fil.n_dofs)
    if loads:
        f[-2] = 3.0 * KT / length
        f[-1] = 0.5 * KT
    return BrownianFilament(fil, Drag(2e-3, rotational="rayleigh"), KT, MetropolisAdjusted(),
                            loads=f)


@pytest.mark.parametrize("boundary,ratio,loads", [("free", 3.0, False), ("grafted", 0.5, True)])
def test_compiled_chain_step_follows_the_numpy_twin(boundary, ratio, loads):
    """Step by step from the compiled kernel's own state (so that the two do not drift
    apart by round-off, which the stiff axial modes amplify to ~1e-9 L per step): the same
    proposal (1e-9 L) and the same accept/reject decision, 60 steps with both outcomes."""
    model = _model(boundary, ratio, loads)
    assert model.strain_proposal
    fil = model.filament
    tau = 2e-3 * fil.length ** 4 / fil.bending_stiffness / 500
    dt = tau / 10
    r = model.new_realization(11, initial="equilibrium")
    steps = 60
    noise = r.generator.standard_normal((1, steps, model.noise_width))
    c = band_to_dense(model.drag_band)
    q = r.q[None].copy()
    fq = r.fq[None].copy()
    integ = model.integrator
    accepted = 0
    for k in range(steps):
        start = q[0].copy()
        counters = np.zeros((1, metropolis.N_COUNTERS), np.int64)
        records = np.zeros((1, 1, fil.n_dofs))
        status = np.zeros(1, np.int64)
        metropolis.run_block(q, fq, counters, noise[:, k:k + 1], dt, KT, model.loads,
                             model.drag_band, model.noise_band, model.element_factors,
                             model.anisotropy, model.free, fil.element_lengths, fil.params,
                             fil.law.response, fil.measure_code, 1e-6, 1e-6, 1.0,
                             integ.max_newton, integ.max_safeguarded, integ.residual_tolerance,
                             False, True, 1, np.arange(fil.n_dofs), records, status)
        x, ok, log_a = chain_step(fil, c, model.loads, KT, dt, start, noise[0, k])
        assert ok == (counters[0, metropolis.C_REJECT] == 0), (k, log_a)
        accepted += ok
        np.testing.assert_allclose(records[0, 0], x, rtol=0, atol=1e-9 * fil.length)
    # a real test of the accept/reject branch: both happen
    assert 0 < accepted < steps, accepted


@pytest.mark.parametrize("boundary", ["free", "grafted"])
def test_proposal_noise_has_the_covariance_of_drag_and_stress_noise(boundary):
    """The Metropolis step draws eta = L_x z from the factor of Sigma(x): L_x L_x^T must be
    the covariance of the theta step's drag noise sqrt(2 kT h) S z (S S^T = C, from the
    drag's own noise factor) plus its stress noise sqrt(kT) h B^T L_e z (sum l0 B^T D B =
    K_m, from the numpy twin's strain gradients) on the free DOFs, at a deflected state."""
    from polyfem.kernels.metropolis_reference import material_stiffness

    model = _model(boundary, 2.0)
    fil = model.filament
    dt = 1e-4
    x = model.new_realization(5, initial="equilibrium").q
    n = fil.n_dofs
    s = _lower_dense(model.noise_band)
    drag = s @ s.T
    for e, g in enumerate(model.element_factors):
        drag[3 * e:3 * e + 6, 3 * e:3 * e + 6] += g @ g.T
    km = material_stiffness(x, fil.element_lengths, fil.params)
    free = fil.free_mask
    expected = (2 * KT * dt * drag + KT * dt ** 2 * km)[np.ix_(free, free)]
    km_band = np.zeros((6, n))
    dense = fil.material_stiffness(x)
    for k in range(6):
        km_band[k, :n - k] = np.diag(dense, -k)
    sig = np.zeros((6, n))
    assert metropolis._noise_covariance(model.drag_band.copy(), km_band, KT, dt, model.free,
                                        sig)[0]
    lx = np.zeros((n, n))
    for j in range(n):
        e = np.zeros(n)
        e[j] = 1.0
        col = np.zeros(n)
        metropolis.factor_impulse(sig, e, model.free, col)
        lx[:, j] = col
    got = (lx @ lx.T)[np.ix_(free, free)]
    np.testing.assert_allclose(got, expected, rtol=1e-10, atol=1e-12 * np.abs(expected).max())
    z = np.random.default_rng(3).standard_normal(n)
    eta = np.zeros(n)
    quad = metropolis.factor_impulse(sig, z, model.free, eta)
    assert np.isclose(quad, eta[free] @ np.linalg.solve(expected, eta[free]), rtol=1e-10)


def test_chain_increment_inverts_the_chain_update():
    model = _model("free", 3.0)
    fil = model.filament
    gen = np.random.default_rng(2)
    x = model.new_realization(3, initial="equilibrium").q
    dq = 0.05 * gen.standard_normal(x.size)
    y = chain_update(x, dq, fil.element_lengths)
    back = chain_increment(y, x, fil.element_lengths)
    np.testing.assert_allclose(chain_update(y, back, fil.element_lengths), x, atol=1e-12)
