"""The batched (SIMD-lane) hinged manifold step against the single-realization kernel
(polyfem.kernels.hinged_batched against polyfem.kernels.hinged_manifold.run_block): for
the same noise rows every lane gives bitwise the states, forces, records, counters and
accept/reject decisions, for a flexible hinged chain under a compressive end load and an
end moment (rejections, failed reverse checks and projections of several iterations all
occur), in full and ragged batches, serial and threaded; through
BrownianFilament.advance as well."""
import numpy as np
import pytest
from conftest import KT
from test_hinged_manifold import _twin_model

from polyfem.kernels import hinged_batched, hinged_manifold, metropolis


def _run(kernel, model, dt, q0, noise, **kw):
    fil = model.filament
    b, steps = noise.shape[:2]
    q = q0.copy()
    fq = np.zeros_like(q)
    counters = np.zeros((b, metropolis.N_COUNTERS), np.int64)
    records = np.zeros((b, steps, fil.n_dofs))
    status = np.ones(b, np.int64)
    kernel(q, fq, counters, noise, dt, KT, model.loads, model.drag_band, model.anisotropy,
           model.free, fil.element_lengths, fil.params, fil.law.response, fil.measure_code,
           hinged_manifold.END_WEIGHT, model.hinged_anchor, 1, np.arange(fil.n_dofs), records,
           status, **kw)
    return q, fq, counters, records, status


def _case(ratio, batch, steps=150, seed=5):
    model = _twin_model(ratio)
    assert model.hinged_manifold
    fil = model.filament
    dt = 2e-3 * fil.length ** 4 / fil.bending_stiffness / 97.4 / 10
    q0 = np.stack([model.new_realization(11 + i, initial="equilibrium").q
                   for i in range(batch)])
    noise = np.random.default_rng(seed).standard_normal((batch, steps, model.noise_width))
    return model, dt, q0, noise


@pytest.mark.parametrize("ratio", [0.6, 3.0])
@pytest.mark.parametrize("batch,lanes", [(3, 8), (8, 8), (11, 4)])
def test_batched_hinged_step_is_bitwise_the_single_realization_kernel(ratio, batch, lanes):
    model, dt, q0, noise = _case(ratio, batch)
    assert hinged_batched.batchable(model.anisotropy, model.filament.measure_code, batch)
    ref = _run(hinged_manifold.run_block, model, dt, q0, noise)
    new = _run(hinged_batched.run_block_batched, model, dt, q0, noise, lanes=lanes)
    for a, b in zip(ref, new):
        np.testing.assert_array_equal(a, b)
    c = ref[2]
    steps = noise.shape[1]
    # both outcomes occur, and projections take more than one iteration
    assert c[:, metropolis.C_REJECT].sum() > 0 and np.all(c[:, metropolis.C_REJECT] < steps)
    assert c[:, metropolis.C_NEWTON].sum() > 2 * c[:, metropolis.C_STEPS].sum()


def test_threaded_hinged_batches_give_the_serial_numbers():
    model, dt, q0, noise = _case(3.0, 6, steps=60)
    ref = _run(hinged_manifold.run_block, model, dt, q0, noise)
    par = _run(hinged_batched.run_block_batched_parallel, model, dt, q0, noise)
    for a, b in zip(ref, par):
        np.testing.assert_array_equal(a, b)


def test_advance_runs_the_batched_hinged_step_with_the_serial_numbers(monkeypatch):
    """BrownianFilament.advance takes the lanes for an ensemble (bitwise the serial
    kernel's numbers: the serial kernel switched in gives the same arrays)."""
    import types

    import polyfem.dynamics.model as model_module

    model, dt, _, _ = _case(0.6, 1)
    fil = model.filament

    def advance():
        rs = [model.new_realization(20 + i, initial="equilibrium") for i in range(5)]
        out = model.advance(rs, 60, dt, record_every=1, record_dofs=np.arange(fil.n_dofs))
        return out, np.stack([r.q for r in rs]), np.stack([r.counters for r in rs])

    new = advance()
    serial = types.SimpleNamespace(**vars(hinged_batched))
    serial.run_block_batched = hinged_manifold.run_block
    serial.run_block_batched_parallel = hinged_manifold.run_block_parallel
    monkeypatch.setattr(model_module, "hinged_batched", serial)
    ref = advance()
    for a, b in zip(ref, new):
        np.testing.assert_array_equal(a, b)


def test_anisotropic_friction_other_laws_and_one_realization_fall_back():
    model = _twin_model(0.6)
    assert not hinged_batched.batchable(np.ones((3, 2)), model.filament.measure_code, 4)
    assert not hinged_batched.batchable(model.anisotropy, 1, 4)
    assert not hinged_batched.batchable(model.anisotropy, model.filament.measure_code, 1)
