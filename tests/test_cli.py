"""The polyfem command line and run_scene: summary keys, resuming to the identical
result, refusing a different scene, the materials listing and exit status 2."""
import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import ACTIN_TOML, refused_line

from polyfem.cli import main
from polyfem.errors import ParameterError
from polyfem.run import read_results, run_scene

TINY = """
title = "tiny grafted microtubule"
[filament]
length = 10.0
elements = 10
[run]
dt = "tau/50"
duration = "10 tau"
equilibration = "1 tau"
[ensemble]
realizations = 4
seed = 11
executor = "serial"
[observe]
tip = {every = "tau/10"}
end_to_end = {every = "tau/10"}
"""

TINY_MSD = """
title = "tiny free microtubule"
[filament]
length = 10.0
elements = 10
[boundary]
kind = "free"
[run]
dt = "tau/50"
duration = "10 tau"
equilibration = "1 tau"
[ensemble]
realizations = 3
executor = "serial"
[observe]
end_to_end_msd = {}
"""

#: keys that legitimately differ between sessions (timing, provenance; the stored scene
#: text is that of the session that created the file)
SESSION_KEYS = {"wall_time_s", "compute_time_s", "provenance", "created_utc", "sessions",
                "versions", "work", "scene_text"}


def physics_part(summary):
    return {k: v for k, v in summary.items() if k not in SESSION_KEYS}


def assert_same(a, b, path=""):
    if isinstance(a, dict):
        assert set(a) == set(b), path
        for k in a:
            assert_same(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, (list, tuple)) and not isinstance(a, str):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f"{path}[{i}]")
    elif isinstance(a, np.ndarray):
        np.testing.assert_array_equal(a, b, err_msg=path)
    elif isinstance(a, float) and np.isnan(a):
        assert np.isnan(b), path
    else:
        assert a == b, path


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    scene = d / "tiny.toml"
    scene.write_text(TINY)
    out = d / "tiny.h5"
    assert main(["run", str(scene), "-o", str(out), "--no-progress"]) == 0
    return scene, out


def test_summary_json_has_the_documented_keys(tiny, capsys):
    scene, out = tiny
    capsys.readouterr()
    assert main(["summary", str(out), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    for key in ("scene", "tau_c", "wall_time_s", "realizations", "tip", "persistence_length",
                "end_to_end", "theory", "comparison", "scene_hash", "seed"):
        assert key in s, key
    for key in ("x_mean", "y_mean", "y_var", "y_var_se", "samples"):
        assert key in s["tip"], key
    assert set(s["persistence_length"]) >= {"value", "se"}
    for key in ("mean", "var", "mean_square"):
        assert key in s["end_to_end"] and f"{key}_se" in s["end_to_end"]
    assert {"tip", "end_to_end", "tau_c", "persistence_length"} <= set(s["theory"])
    assert s["realizations"] == 4 and s["scene"]["filament"]["elements"] == 10
    assert s["tau_c"] == pytest.approx(s["theory"]["tau_c"]["exact"])
    assert s["tip"]["samples"] == 4 * 100
    assert "end_to_end_msd" not in s and "static" not in s     # only what was asked for


def test_human_summary_is_a_table_with_theory_and_z(tiny, capsys):
    _, out = tiny
    capsys.readouterr()
    assert main(["summary", str(out)]) == 0
    text = capsys.readouterr().out
    assert "quantity" in text and "measured +- SE" in text and "theory" in text
    assert "tau_c = " in text and "realizations 4" in text and "wall time" in text
    assert "<y_tip^2> (um^2)" in text and "lp = L^3/(3<y^2>)" in text


def test_an_interrupted_run_resumes_to_the_identical_summary(tmp_path):
    reference = run_scene(TINY, tmp_path / "ref.h5")

    class Interrupt:
        def __call__(self, point, n_points):
            def progress(done, total, elapsed):
                if done >= 2:
                    raise KeyboardInterrupt
            return progress

    out = tmp_path / "resumed.h5"
    with pytest.raises(KeyboardInterrupt):
        run_scene(TINY, out, progress=Interrupt())
    partial = read_results(out)
    assert not partial["finished"] and partial["realizations_stored"] == 2
    resumed = run_scene(TINY, out)
    assert resumed["sessions"] == 2
    assert_same(physics_part(resumed), physics_part(reference))
    # running a finished file again computes nothing and changes nothing
    again = run_scene(TINY, out)
    assert_same(physics_part(again), physics_part(reference))


def test_a_different_scene_is_refused(tiny, tmp_path, capsys):
    scene, out = tiny
    with pytest.raises(ParameterError, match="refusing to mix"):
        run_scene(TINY.replace("length = 10.0", "length = 12.0"), out)
    other = tmp_path / "other.toml"
    other.write_text(TINY.replace("seed = 11", "seed = 12"))
    capsys.readouterr()
    assert main(["run", str(other), "-o", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("polyfem: error: refusing to mix") and err.count("\n") == 1


def test_raising_realizations_extends_the_same_file(tiny, tmp_path):
    scene, out = tiny
    extended = tmp_path / "ext.h5"
    run_scene(TINY.replace("realizations = 4", "realizations = 2"), extended)
    s = run_scene(TINY, extended)
    assert s["realizations"] == 4
    assert_same(physics_part(s), physics_part(read_results(out)))


def test_materials_lists_the_builtin_plugins(capsys):
    assert main(["materials"]) == 0
    text = capsys.readouterr().out
    for name in ("isotropic", "transversely-isotropic", "shear-softening"):
        assert any(line.startswith(name + "  (") for line in text.splitlines()), name
    assert "pN/um^2" in text and "chi" in text


def test_bad_scene_exits_with_status_2_and_one_line(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[filament]\nlength = -3\n[observe]\ntip = {every = 'fast'}\n")
    proc = subprocess.run([sys.executable, "-m", "polyfem.cli", "run", str(bad), "-o",
                           str(tmp_path / "bad.h5")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert proc.stderr.startswith("polyfem: error: filament.length: expected a number in "
                                  "(0, inf) um; got -3")
    assert "observe.tip.every: expected a time" in proc.stderr
    assert not (tmp_path / "bad.h5").exists()          # rejected before any work


def test_check_lists_points_without_running(tmp_path, capsys):
    scene = tmp_path / "sweep.toml"
    scene.write_text(TINY.replace("length = 10.0", "length = [5.0, 10.0]"))
    assert main(["check", str(scene)]) == 0
    text = capsys.readouterr().out
    assert "2 point(s)" in text and "filament.length=5" in text and "tau_c = " in text


def test_msd_summary_and_single_origin_json_is_strict(tmp_path, capsys):
    scene = tmp_path / "msd.toml"
    scene.write_text(TINY_MSD)
    out = tmp_path / "msd.h5"
    assert main(["run", str(scene), "-o", str(out), "--no-progress", "--json"]) == 0
    s = json.loads(capsys.readouterr().out, parse_constant=lambda c: pytest.fail(c))
    m = s["end_to_end_msd"]
    assert len(m["t"]) == len(m["value"]) == len(m["se"]) == len(s["theory"]["end_to_end_msd"]["t"])
    assert s["theory"]["end_to_end_msd"]["plateau"] == pytest.approx(
        10.0 ** 4 / (90 * s["theory"]["persistence_length"] ** 2))


def test_an_unstable_theta_is_refused_before_any_work(tmp_path, capsys):
    """theta = 1/2 at a step far above the stiff modes' relaxation time: one line naming
    run.theta and a setting that works, exit 2, no results file."""
    scene = tmp_path / "unstable.toml"
    scene.write_text("[filament]\nlength = 10.0\nelements = 20\n[run]\ntheta = 0.5\n"
                     "dt = 1e-2\nduration = 5.0\nequilibration = 0\n[ensemble]\n"
                     "realizations = 2\nexecutor = 'serial'\n[observe]\ntip = {}\n")
    out = tmp_path / "unstable.h5"
    # `check` refuses what `run` refuses, with the same line, and `run` leaves no file
    # behind to block the corrected scene's run (it did, until 2026-12-24)
    err = refused_line(scene, out, capsys)
    assert "run.theta = 0.5" in err and "run.theta = 1" in err, err


HINGED_FLEXIBLE_METROPOLIS = """
[filament]
length = 34.0
elements = 10
[boundary]
kind = "hinged"
[run]
integrator = "metropolis"
duration = "0.2 tau"
equilibration = "0 tau"
initial = "equilibrium"
[ensemble]
realizations = 1
seed = 4
executor = "serial"
[observe]
end_to_end_msd = {}
""" + ACTIN_TOML


def test_a_flexible_hinged_2d_metropolis_scene_now_moves(tmp_path, capsys):
    """Hinged actin, L = 2 lp, tau_c/1000: the Metropolis step's Newton proposal accepted
    none of the pilot's 50 steps, and `run` refused the scene (a run of it read <R^2> at
    z = +1082, acceptance 0.0000, before the pilot existed). Hinged ends now take the chain
    proposal projected onto the hinged states (docs/model.md 10.5): `check` passes it
    without a pilot warning, and its 200 steps accept most proposals and move the chain."""
    from polyfem.scene import build_task, parse_scene

    path = tmp_path / "hinged2d.toml"
    path.write_text(HINGED_FLEXIBLE_METROPOLIS)
    capsys.readouterr()
    assert main(["check", str(path)]) == 0
    assert "pilot" not in capsys.readouterr().err
    r = build_task(parse_scene(HINGED_FLEXIBLE_METROPOLIS).points[0]).run(
        0, np.random.SeedSequence(2))
    assert int(r["stats.steps"]) == 200
    assert int(r["stats.metropolis_rejections"]) < 0.5 * 200
    assert np.all(r["end_to_end_msd.msd"][1:] > 0.0)
    # the results file and the summary name the proposal that ran and its anchor
    out = tmp_path / "hinged2d.h5"
    assert main(["run", str(path), "-o", str(out), "--no-progress"]) == 0
    capsys.readouterr()
    assert main(["summary", str(out)]) == 0
    text = capsys.readouterr().out
    assert "proposal_used hinged-manifold" in text, text
    assert "projected onto y_N = y_0 along the section rotations" in text, text


def test_a_failing_run_keeps_its_finished_realizations_and_says_how_to_resume(tmp_path, capsys,
                                                                              monkeypatch):
    """theta = 1/2 with a coarse step pumps the undamped stiff modes (THEORY.md 6):
    with the up-front refusal switched off, the energy guard stops realization 1;
    realization 0 stays in the file."""
    from polyfem.dynamics.model import BrownianFilament
    from polyfem.store import Store

    monkeypatch.setattr(BrownianFilament, "stability_problem", lambda self, dt: None)

    scene = tmp_path / "unstable.toml"
    scene.write_text("[filament]\nlength = 10.0\nelements = 20\n[run]\ntheta = 0.5\n"
                     "dt = 1e-2\nduration = 5.0\nequilibration = 0\n[ensemble]\n"
                     "realizations = 2\nexecutor = 'serial'\n[observe]\ntip = {}\n")
    out = tmp_path / "unstable.h5"
    capsys.readouterr()
    assert main(["run", str(scene), "-o", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("polyfem: error: realization 1 failed: ConvergenceError:")
    assert "1 finished realization(s) of this point are kept" in err and "resume" in err
    with Store.open(out) as store:
        assert store.point(0).completed_indices() == [0]


def test_output_into_a_closed_pipe_ends_quietly():
    """`polyfem check SWEEP | head -1`: no BrokenPipeError traceback, exit status 0.
    The reader is gone before the first write (a pipe with its read end closed)."""
    import os
    from pathlib import Path

    scene = Path(__file__).resolve().parents[1] / "examples" / "ex04_persistence_sweep.toml"
    read_end, write_end = os.pipe()
    os.close(read_end)
    try:
        proc = subprocess.run([sys.executable, "-m", "polyfem.cli", "check", str(scene)],
                              stdout=write_end, stderr=subprocess.PIPE, timeout=120)
    finally:
        os.close(write_end)
    err = proc.stderr.decode()
    assert proc.returncode == 0, err
    assert "Traceback" not in err and "BrokenPipe" not in err


def test_check_says_when_the_plain_theta_step_samples_the_rigid_measure(capsys):
    """A flexible filament (L = 4 lp) on the plain theta step gets a note naming the keys that
    sample the model's own equilibrium; with the Fixman force, and for the stiff default
    scene, there is none (docs/model.md section 10.4)."""
    from pathlib import Path

    scene = Path(__file__).resolve().parents[1] / "examples" / "ex09_free_actin_fixman.toml"
    assert main(["check", str(scene), "--set", "run.fixman_correction=false"]) == 0
    out = capsys.readouterr().out
    assert "note: L/lp = 4: the plain theta step" in out
    assert "run.fixman_correction = 'auto' (the default)" in out
    assert main(["check", str(scene)]) == 0
    assert "note:" not in capsys.readouterr().out
    assert main(["check", str(scene), "--set", "run.fixman_correction=auto"]) == 0
    assert "note:" not in capsys.readouterr().out
    # grafted ends: the force is not validated there, so 'auto' leaves it off and says so
    assert main(["check", str(scene), "--set", "boundary.kind=grafted", "--set",
                 "run.fixman_correction=auto"]) == 0
    out = capsys.readouterr().out
    assert "not validated for grafted ends" in out and "run.integrator = 'metropolis'" in out
    assert "note:" not in capsys.readouterr().out
    assert main(["check", "--default"]) == 0
    assert "note:" not in capsys.readouterr().out
    # a step that kicks nodes by several element lengths is named, with a dt that is not
    assert main(["check", str(scene), "--set", "run.dt=tau/2"]) == 0
    out = capsys.readouterr().out
    assert "element lengths per step (rms)" in out and "use run.dt <=" in out
    # ... and so is 0.91 of one (hinged ends, tau_c/100), where the hinged L/lp = 2.4 chain
    # at 0.70 measured <R^2> -2.5 % and its MSD at 0.01 tau_c +22 % against tau_c/1000
    # (docs/reproduction.md section 5a)
    assert main(["check", str(scene), "--set", "boundary.kind=hinged"]) == 0
    out = capsys.readouterr().out
    assert "element lengths per step (rms)" in out and "depend on dt" in out, out


def test_check_says_that_the_free_msd_samples_a_dt_dependent_share_of_the_stretch(capsys):
    """ex01 (free microtubule, L = 10 um): the stretch 2 kT L/EA is 5.1 % of the MSD plateau
    and relaxes in ~5e-8 s, below any dt; with the bending-only correction the theta step
    samples 2/(2 + lambda h) of it, so the MSD at short lags moves with dt
    (docs/reproduction.md 6a). check says so, naming the default that samples all of it;
    with the default (the axial channel corrected, exact at any dt) it says nothing."""
    from pathlib import Path

    scene = Path(__file__).resolve().parents[1] / "examples" / "ex01_free_msd.toml"
    assert main(["check", str(scene), "--set", "run.equilibrium_correction=bending"]) == 0
    out = capsys.readouterr().out
    assert "note: observe.end_to_end_msd: the axial stretch (2 kT L/EA, 5.1 %" in out
    assert "run.equilibrium_correction = 'all' (the default) samples all of it" in out
    assert main(["check", str(scene)]) == 0
    assert "axial stretch" not in capsys.readouterr().out


def test_the_pilot_leaves_the_run_bitwise_unchanged(monkeypatch):
    """The pilot steps the point's own model before the run (hinged microtubule, N = 20,
    tau_c/1000): a realization afterwards gives bitwise the numbers it gives without the
    pilot."""
    from polyfem.scene import build_task, builders, parse_scene

    text = (HINGED_FLEXIBLE_METROPOLIS.split("[section]")[0].replace("length = 34.0", "length = 10.0")
            .replace("elements = 10", "elements = 20").replace('"0.2 tau"', '"0.3 tau"'))
    point = parse_scene(text).points[0]
    with_pilot = build_task(point).run(0, np.random.SeedSequence(7))
    monkeypatch.setattr(builders, "metropolis_pilot_advice", lambda point, model, initial: None)
    without = build_task(point).run(0, np.random.SeedSequence(7))
    assert 0 < int(with_pilot["stats.metropolis_rejections"]) < int(with_pilot["stats.steps"])
    for key, value in with_pilot.items():
        if key != "stats.wall_time":
            assert np.array_equal(value, without[key]), key
