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


@pytest.mark.parametrize("boundary,ratio,loads", [("free", 2.0, False), ("grafted", 0.5, True)])
def test_compiled_chain_step_follows_the_numpy_twin(boundary, ratio, loads):
    model = _model(boundary, ratio, loads)
    assert model.strain_proposal
    fil = model.filament
    tau = 2e-3 * fil.length ** 4 / fil.bending_stiffness / 500
    dt = tau / 10
    r = model.new_realization(11, initial="equilibrium")
    steps = 60
    noise = r.generator.standard_normal((1, steps, model.noise_width))
    c = band_to_dense(model.drag_band)
    s = _lower_dense(model.noise_band)
    q = r.q[None].copy()
    fq = r.fq[None].copy()
    counters = np.zeros((1, metropolis.N_COUNTERS), np.int64)
    records = np.zeros((1, steps, fil.n_dofs))
    status = np.zeros(1, np.int64)
    integ = model.integrator
    metropolis.run_block(q, fq, counters, noise, dt, KT, model.loads, model.drag_band,
                         model.noise_band, model.element_factors, model.anisotropy, model.free,
                         fil.element_lengths, fil.params, fil.law.response, fil.measure_code,
                         1e-6, 1e-6, 1.0, integ.max_newton, integ.max_safeguarded,
                         integ.residual_tolerance, False, True, 1,
                         np.arange(fil.n_dofs), records, status)
    x = r.q.copy()
    accepted = 0
    for k in range(steps):
        x, ok, log_a = chain_step(fil, c, s, model.element_factors, model.loads, KT, dt, x,
                                  noise[0, k])
        accepted += ok
        np.testing.assert_allclose(records[0, k], x, rtol=0, atol=1e-9 * fil.length)
    rejected = counters[0, metropolis.C_REJECT]
    assert rejected == steps - accepted
    # a real test of the accept/reject branch: both happen
    assert 0 < accepted < steps


def test_chain_increment_inverts_the_chain_update():
    model = _model("free", 3.0)
    fil = model.filament
    gen = np.random.default_rng(2)
    x = model.new_realization(3, initial="equilibrium").q
    dq = 0.05 * gen.standard_normal(x.size)
    y = chain_update(x, dq, fil.element_lengths)
    back = chain_increment(y, x, fil.element_lengths)
    np.testing.assert_allclose(chain_update(y, back, fil.element_lengths), x, atol=1e-12)
