"""The batched (SIMD-lane) Metropolis chain step against the single-realization kernel:
for the same noise rows every lane gives bitwise the states, forces, counters and
accept/reject decisions of :func:`polyfem.kernels.metropolis.run_block`, for a strongly
fluctuating free chain and a loaded grafted one, in full and ragged batches."""
import numpy as np
import pytest
from conftest import KT
from test_metropolis_reference import _model

from polyfem.kernels import metropolis, metropolis_batched


def _run(kernel, model, dt, q0, noise, **kw):
    fil = model.filament
    b, steps = noise.shape[:2]
    q = q0.copy()
    fq = np.zeros_like(q)
    counters = np.zeros((b, metropolis.N_COUNTERS), np.int64)
    records = np.zeros((b, steps, fil.n_dofs))
    status = np.ones(b, np.int64)
    integ = model.integrator
    kernel(q, fq, counters, noise, dt, KT, model.loads, model.drag_band, model.noise_band,
           model.element_factors, model.anisotropy, model.free, fil.element_lengths, fil.params,
           fil.law.response, fil.measure_code, 1e-6, 1e-6, 1.0, integ.max_newton,
           integ.max_safeguarded, integ.residual_tolerance, False, True, 1,
           np.arange(fil.n_dofs), records, status, **kw)
    return q, fq, counters, records, status


@pytest.mark.parametrize("boundary,ratio,loads", [("free", 2.0, False), ("grafted", 0.5, True)])
@pytest.mark.parametrize("batch,lanes", [(1, 8), (3, 8), (8, 8), (11, 4), (13, None)])
def test_batched_chain_step_is_bitwise_the_single_realization_kernel(boundary, ratio, loads,
                                                                      batch, lanes):
    model = _model(boundary, ratio, loads)
    assert model.strain_proposal and metropolis_batched.batchable(
        model.anisotropy, model.filament.measure_code, model.strain_proposal)
    fil = model.filament
    tau = 2e-3 * fil.length ** 4 / fil.bending_stiffness / 500
    dt = tau / 10
    steps = 120
    rs = [model.new_realization(11 + i, initial="equilibrium") for i in range(batch)]
    q0 = np.stack([r.q for r in rs])
    gen = np.random.default_rng(5)
    noise = gen.standard_normal((batch, steps, model.noise_width))
    ref = _run(metropolis.run_block, model, dt, q0, noise)
    # lanes None: the default, which runs 13 realizations in the wide compilation (stride 16)
    new = _run(metropolis_batched.run_block_batched, model, dt, q0, noise, lanes=lanes)
    if lanes is None:
        assert metropolis_batched._stride_for(batch, model.filament.elements) is not None
    for a, b in zip(ref, new):
        np.testing.assert_array_equal(a, b)
    rejected = ref[2][:, metropolis.C_REJECT]
    # both branches are exercised: rejections and acceptances
    assert rejected.sum() > 0 and np.all(rejected < steps)


def test_threaded_batches_give_the_serial_numbers():
    model = _model("grafted", 0.5, True)
    fil = model.filament
    dt = 2e-3 * fil.length ** 4 / fil.bending_stiffness / 5000
    q0 = np.stack([model.new_realization(i, initial="equilibrium").q for i in range(5)])
    noise = np.random.default_rng(1).standard_normal((5, 40, model.noise_width))
    ref = _run(metropolis_batched.run_block_batched, model, dt, q0, noise)
    par = _run(metropolis_batched.run_block_batched_parallel, model, dt, q0, noise, lanes=2)
    for a, b in zip(ref, par):
        np.testing.assert_array_equal(a, b)


def test_anisotropic_friction_and_other_laws_fall_back_to_the_single_kernel():
    model = _model("free", 2.0)
    assert not metropolis_batched.batchable(np.ones((3, 2)), model.filament.measure_code, True)
    assert not metropolis_batched.batchable(model.anisotropy, 1, True)
    assert not metropolis_batched.batchable(model.anisotropy, 0, False)
    # one long chain alone: the single kernel (the lane stride would waste memory traffic)
    assert not metropolis_batched.batchable(model.anisotropy, 0, True, batch=1, elements=2000)
    assert metropolis_batched.batchable(model.anisotropy, 0, True, batch=2, elements=2000)


def test_advance_gives_the_same_numbers_with_the_batched_kernel_switched_in(monkeypatch):
    """The drop-in switch in BrownianFilament.advance (same argument list): an ensemble of
    5 realizations advanced through the model is bitwise the same either way."""
    import types

    import polyfem.dynamics.model as model_module

    model = _model("grafted", 0.5, True)
    fil = model.filament
    dt = 2e-3 * fil.length ** 4 / fil.bending_stiffness / 5000

    def advance():
        rs = [model.new_realization(20 + i, initial="equilibrium") for i in range(5)]
        out = model.advance(rs, 60, dt, record_every=1, record_dofs=np.arange(fil.n_dofs))
        return out, np.stack([r.q for r in rs]), np.stack([r.counters for r in rs])

    ref = advance()
    switched = types.SimpleNamespace(**vars(metropolis))
    switched.run_block = metropolis_batched.run_block_batched
    switched.run_block_parallel = metropolis_batched.run_block_batched_parallel
    monkeypatch.setattr(model_module, "metropolis", switched)
    new = advance()
    for a, b in zip(ref, new):
        np.testing.assert_array_equal(a, b)
