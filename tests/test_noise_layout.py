"""Thermal noise has one home per side of the kernel boundary (issue 13): the noise row's
layout per integrator and its draw in polyfem.dynamics.noise, the compiled impulses in
polyfem.kernels.noise; the theta stepper takes one named configuration and names its
counters."""
import pickle

import numpy as np
from conftest import KT, microtubule_material

from polyfem.beam import Filament
from polyfem.dynamics.drag import Drag, default_drag
from polyfem.dynamics.integrator import MetropolisAdjusted, ThetaMethod
from polyfem.dynamics.model import BrownianFilament, StepStatistics
from polyfem.dynamics.noise import NoiseLayout, mass_form_noise_factor
from polyfem.kernels import drag as kernel_drag
from polyfem.kernels import metropolis, stepper
from polyfem.kernels import noise as kernel_noise

DT = 2e-4


def _filament(elements=6):
    return Filament(5.0, elements, microtubule_material(6), boundary="grafted")


def test_the_noise_row_holds_the_drag_element_fdt_and_acceptance_normals_per_integrator():
    fil = _filament()
    n, nel = fil.n_dofs, fil.elements
    plain = BrownianFilament(fil, default_drag(fil, KT, DT), KT, ThetaMethod())
    assert plain.use_fdt and plain.noise_layout == NoiseLayout(n, 0, 3 * nel, 0)
    off = BrownianFilament(fil, default_drag(fil, KT, DT), KT,
                           ThetaMethod(equilibrium_correction=()))
    assert off.noise_layout == NoiseLayout(n, 0, 0, 0) and off.noise_width == n
    damped = BrownianFilament(fil, Drag(1e-3, shear_damping_time=1e-6), KT,
                              ThetaMethod(equilibrium_correction=()))
    assert damped.noise_layout.element == nel * damped.element_factors.shape[2] == nel
    mala = BrownianFilament(fil, Drag(1e-3, shear_damping_time=1e-6), KT, MetropolisAdjusted())
    assert not mala.use_fdt
    # the Metropolis proposal is drawn from the factor of Sigma(x): n normals, drag
    # (element part included) and stress noise in one, and the acceptance normal
    assert mala.noise_layout == NoiseLayout(n, 0, 0, 1) and mala.kernel_config is None


def test_the_draw_is_each_realizations_own_generator_row_by_row():
    layout = NoiseLayout(9, 3, 6, 1)
    model = BrownianFilament(_filament(2), default_drag(_filament(2), KT, DT), KT)
    rs = [model.new_realization(s) for s in (5, 6)]
    expected = [np.random.Generator(np.random.PCG64(np.random.SeedSequence(s).spawn(1)[0]))
                for s in (5, 6)]
    drawn = layout.draw(rs, 4)
    assert drawn.shape == (2, 4, layout.width)
    for i, g in enumerate(expected):
        assert np.array_equal(drawn[i], g.standard_normal((4, layout.width)))


def test_the_mass_form_noise_factor_reproduces_the_drag_matrix():
    fil = _filament()
    drag = Drag(2e-3, rotational="thermalized", rotational_time=1e-4)
    s = mass_form_noise_factor(drag, fil)
    n = fil.n_dofs
    lower = np.zeros((n, n))
    for k in range(s.shape[0]):
        idx = np.arange(n - k)
        lower[idx + k, idx] = s[k, :n - k]
    c = drag.mass_form_matrix(fil).toarray()
    assert np.allclose(lower @ lower.T, c, rtol=1e-12, atol=1e-12 * np.abs(c).max())
    assert np.array_equal(drag.noise_factor(fil), s)


def test_the_stepper_still_exports_the_moved_kernels_for_the_metropolis_step():
    assert stepper._impulse is kernel_noise._impulse
    assert stepper._anisotropic_impulse is kernel_noise._anisotropic_impulse
    assert stepper._fdt_impulse is kernel_noise._fdt_impulse
    assert stepper._anisotropic_drag is kernel_drag._anisotropic_drag
    assert metropolis._anisotropic_drag is kernel_drag._anisotropic_drag


def test_counters_are_read_by_name():
    assert len(stepper.COUNTER_NAMES) == stepper.N_COUNTERS
    c = np.zeros(stepper.N_COUNTERS, np.int64)
    for name, value in [("steps", 7), ("newton_iterations", 11), ("rejected_solves", 2),
                        ("splits", 3), ("max_split_depth", 1), ("safeguarded_solves", 4)]:
        c[stepper.COUNTER_NAMES.index(name)] = value
    stats = StepStatistics.from_counters(c)
    assert (stats.steps, stats.newton_iterations, stats.rejected_solves, stats.splits,
            stats.max_split_depth, stats.safeguarded_solves) == (7, 11, 2, 3, 1, 4)
    # the indices both step kernels share
    assert stepper.C_STEPS == metropolis.C_STEPS and stepper.C_NEWTON == metropolis.C_NEWTON


def test_the_kernel_configuration_follows_the_model_and_a_pickled_model_steps_the_same():
    fil = _filament()
    model = BrownianFilament(fil, default_drag(fil, KT, DT), KT)
    config = model.kernel_config
    assert isinstance(config, stepper.StepperConfig) and config.max_depth == 12
    assert config.pos_tol == 1e-6 * fil.element_lengths.mean()
    model.integrator = ThetaMethod(max_splits=3)  # read at every advance, never stale
    assert model.kernel_config.max_depth == 3
    copy = pickle.loads(pickle.dumps(model))
    a, b = model.new_realization(3), copy.new_realization(3)
    model.advance([a], 30, DT)
    copy.advance([b], 30, DT)
    assert np.array_equal(a.q, b.q) and np.array_equal(a.counters, b.counters)
