"""The pilot of a Metropolis point's chain proposal (free and grafted ends, 2-D and 3-D):
a scene whose step would not move is refused before any work, one with a low acceptance
is warned, and the pilot leaves the run bitwise unchanged (docs/scenes.md "Validation",
docs/model3d.md section 3.2)."""
import logging

import numpy as np
import pytest
from conftest import ACTIN_TOML, refused_line

FREE_ACTIN_3D = """
title = "free actin 3-D, L = 0.6 lp, N = 30"
[filament]
dimension = 3
length = 10.2
elements = 30
[boundary]
kind = "free"
[run]
duration = "0.01 tau"
[ensemble]
realizations = 1
seed = 4
executor = "serial"
[observe]
end_to_end = {}
end_to_end_msd = {}
""" + ACTIN_TOML

FREE_FLEXIBLE_2D = """
title = "free actin 2-D, L = 30 lp, N = 60, Metropolis"
[filament]
length = 510.0
elements = 60
[boundary]
kind = "free"
[run]
integrator = "metropolis"
duration = "0.01 tau"
[ensemble]
realizations = 1
seed = 4
executor = "serial"
[observe]
end_to_end_msd = {}
""" + ACTIN_TOML


def test_a_2d_chain_step_that_would_not_move_is_refused(tmp_path, capsys, monkeypatch):
    """Free, L = 30 lp, N = 60, tau_c/1000, 'metropolis': the chain proposal accepts none
    of the pilot's 50 steps, nor of 50 more from a second equilibrium state (L = 10 lp,
    N = 40 accepted 0 with the chain anchored at node 0 and accepts 0.06 with the centroid
    anchor). `run` and `check` refuse it in one line,
    exit 2, no file. The claim, with the guard off: a realization (5000 steps of
    equilibration, 100 recorded) accepts 0.08 of its 5100 steps (0.007 with the node-0
    anchor), i.e. it is all but frozen; the acceptance depends on the state (50 steps
    from exact draws of seeds 0-5: 0, 0, 0.18, 0.10, 0, 0.08), and the pilot's seed-0
    state is one of the stuck ones."""
    from polyfem.scene import build_task, builders, parse_scene

    path, out = tmp_path / "stuck.toml", tmp_path / "stuck.h5"
    path.write_text(FREE_FLEXIBLE_2D)
    err = refused_line(path, out, capsys)
    assert "a pilot of 50 Metropolis steps of the chain proposal (free ends, L/lp = 30, " \
           "N = 60)" in err, err
    assert "accepted 0.00" in err and "run.integrator = 'equilibrium'" in err, err
    assert "and 0.00 of 50 more from a second equilibrium state" in err, err
    monkeypatch.setattr(builders, "metropolis_pilot_advice", lambda point, model, initial: None)
    r = build_task(parse_scene(FREE_FLEXIBLE_2D.replace('"0.01 tau"', '"0.1 tau"'))
                   .points[0]).run(0, np.random.SeedSequence(2))
    steps, rejected = int(r["stats.steps"]), int(r["stats.metropolis_rejections"])
    assert steps == 5100 and steps - rejected < 0.15 * steps, (steps, rejected)


def test_a_3d_chain_step_with_low_acceptance_is_warned_with_the_twist_time(caplog):
    """Free actin in 3-D, L = 0.6 lp, N = 30, tau_c/1000, spin drag: the pilot accepts
    0.34 (docs/model3d.md section 3: 0.28 in 2000 steps; 0.010 with the chain anchored at
    node 0); building the point warns, naming the twist relaxation time zeta_r l0^2/GJ
    against run.dt. The L = 10 lp, N = 80 rod accepts none of 50 steps from either of two
    equilibrium states and is refused (L = 4 lp, N = 40 accepted 0 and then 0.10 from a
    second state: warned)."""
    from polyfem.errors import ParameterError
    from polyfem.scene import build_task, builders3d, parse_scene

    point = parse_scene(FREE_ACTIN_3D).points[0]
    with caplog.at_level(logging.WARNING, logger="polyfem"):
        build_task(point)
    lines = [r.getMessage() for r in caplog.records
             if "a pilot of 50 Metropolis steps of the chain proposal" in r.getMessage()]
    assert len(lines) == 1, [r.getMessage() for r in caplog.records]
    # from the scene's physical inputs alone: zeta_r = 4 pi eta r^2 (spin drag), and for
    # the solid circle GJ = G pi r^4/2 with G = E/(2 (1 + nu)), E = lp kT/(pi r^4/4), so
    # GJ = lp kT/(1 + nu): tau_tw = 4 pi eta r^2 l0^2 (1 + nu)/(lp kT)
    eta, r, l0, nu = 1e-3, 0.0035, 10.2 / 30, 0.3
    tau_tw = 4 * np.pi * eta * r ** 2 * l0 ** 2 * (1 + nu) / (17.0 * point.physics["kT"])
    assert f"zeta_r l0^2/GJ = {tau_tw:.2g} s" in lines[0], lines[0]
    rod = builders3d.build_rod3d(point)
    assert builders3d.twist_relaxation_time(rod, point.physics["rotational_drag"]) == \
        pytest.approx(tau_tw, rel=1e-9)
    assert "rejected steps do not move" in lines[0]
    stiff = FREE_ACTIN_3D.replace("length = 10.2", "length = 170.0").replace(
        "elements = 30", "elements = 80")
    with pytest.raises(ParameterError, match="second equilibrium state: the run would record"):
        build_task(parse_scene(stiff).points[0])


def test_a_stiff_3d_chain_step_is_not_warned(caplog):
    """A grafted microtubule in 3-D (L = 10 um, N = 20, tau_c/1000) accepts ~0.96: no
    pilot line."""
    from polyfem.scene import build_task, parse_scene

    text = """
title = "grafted microtubule 3-D"
[filament]
dimension = 3
length = 10.0
elements = 20
[boundary]
kind = "grafted"
[run]
duration = "0.01 tau"
[ensemble]
realizations = 1
seed = 1
[observe]
tip = {}
"""
    with caplog.at_level(logging.WARNING, logger="polyfem"):
        build_task(parse_scene(text).points[0])
    assert not [r for r in caplog.records if "a pilot of" in r.getMessage()]


@pytest.mark.parametrize("text", [FREE_ACTIN_3D, FREE_FLEXIBLE_2D.replace(
    "length = 510.0", "length = 10.2").replace("elements = 60", "elements = 10")],
    ids=["3d", "2d"])
def test_the_chain_pilot_leaves_the_run_bitwise_unchanged(text, monkeypatch):
    """The pilot steps a model of its own (seed 0) before the run: a realization afterwards
    gives bitwise the numbers it gives without the pilot (3-D free actin at N = 30; 2-D at
    L = 0.6 lp, N = 10, where the chain proposal accepts most steps)."""
    from polyfem.scene import build_task, builders, builders3d, parse_scene

    point = parse_scene(text).points[0]
    with_pilot = build_task(point).run(0, np.random.SeedSequence(7))
    monkeypatch.setattr(builders, "metropolis_pilot_advice", lambda point, model, initial: None)
    monkeypatch.setattr(builders3d, "metropolis_pilot_advice", lambda point, sim: None)
    without = build_task(point).run(0, np.random.SeedSequence(7))
    assert with_pilot.keys() == without.keys()
    for key, value in with_pilot.items():
        if key != "stats.wall_time":
            assert np.array_equal(value, without[key]), key
