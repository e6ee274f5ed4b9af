"""Warnings before a run enters a regime where the sampler is known to be inaccurate:
a thermal kick of more than half an element per step, and (docs/model.md section 5)
a per-step axial force noise many times the shear stiffness."""
import logging

from polyfem.scene import build_simulation, load_scene

SWEEP = "examples/ex04_persistence_sweep.toml"


def _model(overrides):
    sim = build_simulation(load_scene(SWEEP, overrides=overrides).points[0])
    return sim.model, sim.schedule.dt


def test_shear_soft_warning_fires_for_the_abaqus_emulation_only(caplog):
    physical, dt_p = _model({"material.chi": 6, "filament.length": 5.0, "run.dt": "tau/1000"})
    emulated, dt_e = _model({"material.chi": 6, "filament.length": 5.0, "run.dt": "tau/2000",
                             "run.integrator": "theta",
                             "section.abaqus_shear_compensation": True,
                             "section.shear_coefficient": 0.53})
    # the measured regimes of docs/reproduction.md section 4
    assert physical.axial_force_noise_ratio(dt_p) < 1.0
    assert 5.0 < emulated.axial_force_noise_ratio(dt_e) < 10.0
    with caplog.at_level(logging.WARNING, logger="polyfem.dynamics.model"):
        for model, dt in ((physical, dt_p), (emulated, dt_e)):
            r = model.new_realization(1, initial="straight")
            model.advance([r], 2, dt)
    shear = [m for m in caplog.messages if "axial force noise" in m]
    assert len(shear) == 1 and "k_sGA" in shear[0]
