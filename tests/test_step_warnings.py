"""Warnings before a run enters a regime where the sampler is known to be inaccurate:
a thermal kick of more than half an element per step, and (docs/model.md section 5)
a per-step axial force noise many times the shear stiffness."""
import logging

import pytest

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


STIFF_COARSE = """
title = "grafted isotropic microtubule at dt = tau_c"
[filament]
length = 10.0
elements = 20
[boundary]
kind = "grafted"
[run]
integrator = "theta"
dt = "1 tau"
duration = "{duration} tau"
equilibration = "5 tau"
initial = "equilibrium"
[ensemble]
realizations = 16
seed = 9
[observe]
tip = {{every = "1 tau"}}
"""

FLEXIBLE_COARSE = STIFF_COARSE.replace("length = 10.0", "length = 1.7").replace(
    "kind = \"grafted\"", "kind = \"free\"").replace(
    "[boundary]", "[section]\nshape = \"circle\"\nouter_radius = 0.0035\n[material]\n"
                  "model = \"isotropic\"\npersistence_length = 17.0\n[boundary]").replace(
    "elements = 20", "elements = 10").replace('dt = "1 tau"', 'dt = "10 tau"')


def test_the_kick_note_needs_elements_that_bend_thermally(caplog):
    """A thermal kick of 1.55 element lengths (dt = tau_c) on the stiff microtubule (an
    element turns by 0.0097 rad) draws no note from `check` or the model; 2 element lengths
    on a free L = 0.1 lp chain (0.10 rad) does. The measurements behind the rule are the
    slow test below and docs/model.md section 10.3."""
    from polyfem.scene import parse_scene
    from polyfem.scene.builders import step_advice

    stiff = parse_scene(STIFF_COARSE.format(duration=10)).points[0]
    flexible = parse_scene(FLEXIBLE_COARSE.format(duration=100)).points[0]
    assert not [a for a in step_advice(stiff) if "element lengths per step" in a]
    notes = [a for a in step_advice(flexible) if "element lengths per step" in a]
    assert len(notes) == 1 and "an element turns by 0.1 rad" in notes[0], notes
    with caplog.at_level(logging.WARNING, logger="polyfem.dynamics.model"):
        for point in (stiff, flexible):
            sim = build_simulation(point)
            model = sim.model
            model.advance([model.new_realization(1, initial="straight")], 1, sim.schedule.dt)
    kicks = [m for m in caplog.messages if "thermal displacement" in m]
    assert len(kicks) == 1 and "2.00 element lengths" in kicks[0], kicks


@pytest.mark.long
def test_the_stiff_theta_step_is_exact_at_a_kick_of_one_and_a_half_elements(tmp_path):
    """The claim that silences the kick note for stiff filaments: the grafted isotropic
    microtubule (L = 10 um, N = 20) at dt = tau_c, a thermal kick of 1.55 element lengths,
    holds its tip <y^2> to the exact discrete chain within 4 SE at SE <= 0.25 % (16 x 40000
    steps, ~25 s). Power: the flexible L = 0.1 lp chain at the same kind of step lost
    3.9 % of its shortening; a 1 % bias here is 4 SE."""
    from polyfem.run import run_scene

    s = run_scene(STIFF_COARSE.format(duration=40000), tmp_path / "stiff_coarse.h5")
    row = [r for r in s["comparison"] if r["quantity"] == "<y_tip^2>"
           and "exact discrete chain" in r["note"]][0]
    value, se, exact = row["measured"], row["se"], row["theory"]
    assert se / exact <= 0.0025 and abs(value - exact) < 4 * se, (value / exact, se / exact)
