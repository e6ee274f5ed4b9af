"""The wall-time estimate (polyfem.cost): within a factor 2 of the measured time of the
default scene at reduced size, printed by check and run, and a run above the limit is
refused in one line naming the limit unless --yes."""
import numpy as np
import pytest
from conftest import ACTIN_TOML

from polyfem.cli import main
from polyfem.cost import estimate, format_duration, step_seconds
from polyfem.run import run_scene
from polyfem.scene import build_task, default_scene_path, load_scene

REDUCED = {"ensemble.realizations": 6, "run.duration": "60 tau", "ensemble.executor": "serial",
           "ensemble.workers": 1}


def test_estimate_is_within_a_factor_2_of_the_measured_default_scene(tmp_path):
    scene = load_scene(default_scene_path(), overrides=REDUCED)
    build_task(scene.points[0]).run(0, np.random.SeedSequence(0))  # compile/load kernels first
    predicted = estimate(scene).wall_s
    summary = run_scene(scene, tmp_path / "reduced.h5")
    measured = summary["wall_time_s"]
    assert 0.5 < predicted / measured < 2.0, (predicted, measured)


def test_estimate_scales_with_steps_elements_and_realizations():
    base = load_scene(default_scene_path(), overrides=REDUCED)
    more = load_scene(default_scene_path(), overrides={**REDUCED, "ensemble.realizations": 12,
                                                       "filament.elements": 40})
    b, m = estimate(base).points[0], estimate(more).points[0]
    assert m.steps == b.steps and m.realizations == 2 * b.realizations
    assert estimate(base, done=[4]).points[0].realizations == 2  # a resume counts what is left
    assert np.isclose(m.realization_s - b.realization_s, b.steps * (step_seconds(40)
                                                                   - step_seconds(20)))


def test_check_prints_stiffnesses_times_steps_and_the_estimate(capsys):
    assert main(["check", "--default"]) == 0
    out = capsys.readouterr().out
    for text in ("EI = 21.7 pN um^2", "GA = ", "lp = EI/kT = 5364 um", "tau_c = 0.0782 s",
                 "40200 steps x 20 elements", "estimated wall time",
                 "ensemble.max_estimated_time"):
        assert text in out, (text, out)


def test_run_above_the_limit_is_refused_naming_it_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "long.h5"
    rc = main(["run", "--default", "-o", str(out), "--set", "run.duration=1e6"])
    err = capsys.readouterr().err
    assert rc == 2 and "ensemble.max_estimated_time = 3600 s" in err and "--yes" in err
    assert not out.exists()


def test_the_limit_is_the_scene_key_and_yes_overrides_it(tmp_path, capsys):
    tiny = ["--set", "ensemble.realizations=1", "--set", "run.duration='2 tau'",
            "--set", "filament.elements=4", "--set", "ensemble.executor='serial'",
            "--set", "ensemble.workers=1", "--no-progress"]
    low = ["--set", "ensemble.max_estimated_time=1e-3"]
    out = tmp_path / "tiny.h5"
    assert main(["run", "--default", "-o", str(out), *tiny, *low]) == 2
    assert "ensemble.max_estimated_time = 0.001 s" in capsys.readouterr().err
    assert not out.exists()
    assert main(["run", "--default", "-o", str(out), *tiny, *low, "--yes"]) == 0
    assert out.exists()


def test_format_duration_reads_naturally():
    assert [format_duration(s) for s in (3.0, 42.0, 720.0, 11520.0, 86400 * 41)] == \
        ["3 s", "42 s", "12 min", "3.2 h", "41 days"]


# -- three dimensions ------------------------------------------------------------------------
GRAFTED_3D = """
[filament]
dimension = 3
length = 10.0
elements = {n}
[boundary]
kind = "grafted"
[run]
integrator = "{integrator}"
dt = "tau/20"
duration = "{duration} tau"
equilibration = "0 tau"
[ensemble]
realizations = 2
seed = 3
executor = "serial"
[observe]
end_to_end = {{}}
"""


def _measured_3d(tmp_path, n, integrator, duration):
    from polyfem.scene import parse_scene

    scene = parse_scene(GRAFTED_3D.format(n=n, integrator=integrator, duration=duration))
    build_task(scene.points[0]).run(0, np.random.SeedSequence(0))  # compile/load kernels first
    summary = run_scene(scene, tmp_path / f"cost3d_{n}_{integrator}.h5")
    steps = estimate(scene).points[0].steps
    return estimate(scene).wall_s, summary["wall_time_s"], steps


@pytest.mark.parametrize("n, integrator, duration", [
    (20, "metropolis", 100), (100, "metropolis", 30), (20, "equilibrium", 4000)])
def test_3d_estimate_is_within_a_factor_3_of_a_measured_3d_run(tmp_path, n, integrator,
                                                                duration):
    """The 3-D constants (SECONDS_PER_STEP_3D + SECONDS_PER_ELEMENT_STEP_3D N for the compiled
    chain-proposal step, SECONDS_PER_ELEMENT_DRAW_3D N per exact draw) predict a grafted
    microtubule scene's measured wall time within a factor 3 (the machine is shared: no
    tighter bound is timing-safe); constants 10 x off would fail. Measured on the
    2-core machine (2026-12-25, after the step's constants were lowered to the compiled
    step's cost of that day): predicted/measured 1.17 (N = 20), 1.14 (N = 100), 1.97
    (equilibrium draws; 1.13 before the chain geometry got faster)."""
    predicted, measured, steps = _measured_3d(tmp_path, n, integrator, duration)
    assert 1 / 3 < predicted / measured < 3, (predicted, measured, steps)


HINGED_3D = """
[filament]
dimension = 3
length = 0.17
elements = {n}
[boundary]
kind = "hinged"
[run]
dt = "1e-4 tau"
duration = "0.03 tau"
equilibration = "0 tau"
[ensemble]
realizations = 2
seed = 3
executor = "serial"
[observe]
end_to_end_msd = {{}}
""" + ACTIN_TOML


@pytest.mark.parametrize("n,proposal", [(10, "newton"), (10, "hinged-chain"),
                                        (10, "hinged-manifold")])
def test_3d_estimate_of_the_hinged_proposals_is_within_a_factor_3_of_a_measured_run(
        tmp_path, n, proposal):
    """The hinged 3-D steps (numpy: the Newton proposal in node coordinates and the chain
    proposal along the hinged chart, ~5-35 x the compiled chain proposal per step; and
    the manifold step, the default, compiled); their own constants
    (SECONDS_PER_STEP_3D_NEWTON, ..._HINGED_CHAIN, ..._HINGED_MANIFOLD and the per-element
    ones) predict a hinged actin-like rod's wall time within a factor 3 (the
    compiled chain proposal's constants were 35 x low here)."""
    from polyfem.scene import parse_scene

    text = HINGED_3D.format(n=n).replace('equilibration = "0 tau"',
                                         f'equilibration = "0 tau"\nproposal = "{proposal}"')
    scene = parse_scene(text)
    assert scene.points[0].physics["proposal"] == proposal
    summary = run_scene(scene, tmp_path / f"cost3d_hinged_{n}_{proposal}.h5")
    predicted = estimate(scene).wall_s
    assert 1 / 3 < predicted / summary["wall_time_s"] < 3, (predicted, summary["wall_time_s"])


def test_3d_cost_grows_with_the_elements_as_measured():
    """The measured cost of the compiled 3-D step between N = 20 and N = 160 grows by the
    predicted ratio (10 + 4 N us: 7.2 x) within a factor 2 (measured 155 and 1181 us,
    7.6 x, before the element's K_mat-only path). This checks the form (linear in N, the
    per-element part dominating); the scale of the constants is checked by the scene runs
    above. A step cost flat in N (1 x)
    or growing as N^2 (64 x) would fail."""
    import time

    from polyfem.material import make_material
    from polyfem.rod3d.brownian import BrownianRod3D
    from polyfem.rod3d.rod import Rod3D
    from polyfem.section import HollowCircle

    per = {}
    for n in (20, 160):
        rod = Rod3D(10.0, n, make_material("isotropic", E=1.3e9), HollowCircle(),
                    boundary="grafted")
        bd = BrownianRod3D(rod, 4.1e-3, 1e-3, seed=1)
        s, _ = bd.run(rod.reference_state(), 20)
        best = []
        for _ in range(3):
            t = time.perf_counter()
            s, _ = bd.run(s, 100)
            best.append((time.perf_counter() - t) / 100)
        per[n] = min(best)
    predicted = step_seconds(160, "metropolis", dimension=3) / step_seconds(20, "metropolis",
                                                                          dimension=3)
    assert 0.5 < (per[160] / per[20]) / predicted < 2.0, (per, predicted)
