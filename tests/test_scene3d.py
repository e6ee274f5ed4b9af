"""3-D scenes (filament.dimension = 3): parsing and validation, the exact 3-D equilibrium
sampler against the oracle, a short 3-D run through the command line, 3-D statics,
and the grafted tip cloud in both planes against kBT x compliance at SE <= 0.25 %."""
import json
import math

import numpy as np
import pytest
from conftest import ACTIN_TOML

from polyfem import theory
from polyfem.cli import main
from polyfem.errors import ParameterError
from polyfem.rod3d import Rod3D
from polyfem.rod3d.equilibrium import sample_states
from polyfem.rod3d.rod import RodState
from polyfem.run import run_scene
from polyfem.scene import build_task, parse_scene
from polyfem.theory.chain3d import free_chain_mean_square_end_to_end

SMALL_3D = """
title = "small 3-D grafted rod"
[filament]
dimension = 3
length = 10.0
elements = 4
[boundary]
kind = "grafted"
[run]
dt = "tau/20"
duration = "20 tau"
equilibration = "1 tau"
[ensemble]
realizations = 2
seed = 5
executor = "serial"
[observe]
tip = {}
end_to_end = {}
end_to_end_msd = {}
"""


def scene3d(extra="", base="[filament]\ndimension = 3\n"):
    return parse_scene(base + extra + "\n[observe]\ntip = {}\n")


# -- parsing and validation ------------------------------------------------------------------
def test_dimension_3_fills_the_3d_defaults_and_drops_the_2d_keys():
    s = scene3d()
    d = s.data
    assert d["filament"]["dimension"] == 3
    assert d["run"]["integrator"] == "metropolis" and d["run"]["proposal"] == "auto"
    assert d["loads"] == {"tip_force": [0.0, 0.0, 0.0], "tip_moment": [0.0, 0.0, 0.0]}
    for table, key in (("filament", "strain_measure"), ("run", "theta"), ("fluid", "friction"),
                       ("run", "equilibrium_correction"), ("section", "abaqus_shear_compensation")):
        assert key not in d[table]
    ph = s.points[0].physics
    assert ph["dimension"] == 3 and ph["proposal"] == "chain"
    ea, k2, k3, gj, ei2, ei3 = ph["stiffness_3d"]
    assert ei2 == ei3 == ph["bending_stiffness"] and gj == pytest.approx(ei2 / 1.3)  # tube, nu 0.3
    assert isinstance(build_task(s.points[0]).rod, Rod3D)


def test_2d_scenes_hash_as_before_the_dimension_key_existed():
    plain = parse_scene("[observe]\ntip = {}\n")
    explicit = parse_scene("[filament]\ndimension = 2\n[observe]\ntip = {}\n")
    assert plain.hash == explicit.hash
    assert '"dimension"' not in plain.canonical_json()
    assert scene3d().hash != plain.hash


def test_rectangle_section_gives_two_bending_planes():
    s = scene3d('[section]\nshape = "rectangle"\nwidth = 0.02\nheight = 0.01\n')
    ea, k2, k3, gj, ei2, ei3 = s.points[0].physics["stiffness_3d"]
    assert ei3 == pytest.approx(4 * ei2)   # width along y = 2 x height


@pytest.mark.parametrize("text, message", [
    ("[filament]\ndimension = 4\n", "filament.dimension: expected an integer in [2, 3]; got 4"),
    ("[filament]\ndimension = 3\n[boundary]\nkind = 'hinged'\n[run]\nproposal = 'chain'\n",
     "run.proposal: 'chain' needs free or grafted ends; hinged 3-D ends are stepped by"),
    ("[filament]\ndimension = 3\n[run]\nintegrator = 'theta'\n",
     "run.integrator: filament.dimension = 3 is stepped by 'auto', 'metropolis', 'equilibrium'"),
    ("[filament]\ndimension = 3\n[run]\ntheta = 0.5\n",
     "run.theta: only used with filament.dimension = 2"),
    ("[filament]\ndimension = 3\nstrain_measure = 'chord'\n",
     "filament.strain_measure: only used with filament.dimension = 2"),
    ("[filament]\ndimension = 3\n[fluid]\nrotational_drag = 'rayleigh'\n",
     "fluid.rotational_drag: with filament.dimension = 3 one of 'auto', 'element'"),
    ("[filament]\ndimension = 3\n[loads]\ntip_force = [0.0, 1.0]\n",
     "loads.tip_force: three numbers [Fx, Fy, Fz] with filament.dimension = 3"),
    ("[filament]\ndimension = 3\n[loads]\ntip_moment = [1.0, 0.0, 0.0]\n",
     "loads.tip_moment: 3-D Brownian dynamics takes dead forces only"),
    ("[filament]\ndimension = 3\n[run]\nschedule = 'paper'\n",
     "run.schedule: filament.dimension = 3 needs 'constant'"),
    ("[loads]\ntip_force = [0.0, 1.0, 2.0]\n",
     "loads.tip_force: two numbers [Fx, Fy] with filament.dimension = 2"),
    ("[fluid]\nrotational_drag = 'element'\n",
     "fluid.rotational_drag: 'element' is for filament.dimension = 3"),
    ("[run]\nproposal = 'chain'\n", "run.proposal: only used with filament.dimension = 3"),
    # the 2-D sampler draws the unloaded chain: a load would be ignored
    ("[run]\nintegrator = 'equilibrium'\n[loads]\ntip_force = [0.0, 1.0]\n",
     "loads.tip_force: run.integrator = 'equilibrium' draws the unloaded chain"),
    ("[run]\nintegrator = 'equilibrium'\n[loads]\ntip_moment = 0.5\n",
     "loads.tip_moment: run.integrator = 'equilibrium' draws the unloaded chain"),
    ("[filament]\ndimension = 3\n[section]\nshape = 'rectangle'\nwidth = 0.02\n",
     "section.height: required with section.shape = 'rectangle'"),
])
def test_bad_3d_scenes_exit_2_with_one_line_naming_the_key(text, message, tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(text + "[observe]\ntip = {}\n")
    with pytest.raises(ParameterError, match=message.replace("[", r"\[").replace("]", r"\]")):
        parse_scene(path.read_text())
    capsys.readouterr()
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err


# -- the exact equilibrium sampler ---------------------------------------------------------------
def test_equilibrium_sampler_matches_the_exact_chain_and_the_element_strains():
    """<R^2> of the free chain against the quadrature oracle (SE 0.03 %), and the
    element's own strains (Rod3D.strains) of the drawn states Gaussian with
    variance kBT/(l0 C) (the sampler's chain uses the element's conventions)."""
    stiffness = (50.0, 20.0, 30.0, 0.3, 0.4, 0.8)
    kT, n, length = 0.1, 8, 2.0
    rod = Rod3D(length, n, stiffness, boundary="free")
    x, q = sample_states(rod, kT, 100_000, np.random.default_rng(0))
    r2 = np.sum((x[:, -1] - x[:, 0]) ** 2, axis=1)
    se = r2.std() / math.sqrt(r2.size)
    exact = free_chain_mean_square_end_to_end(n, length, kT, stiffness)
    assert abs(r2.mean() - exact) < 4 * se and se / exact < 5e-4
    strains = np.array([rod.strains(RodState(x[i], q[i])) for i in range(1500)])
    l0 = length / n
    var = (strains[:, :, :3] ** 2).mean(axis=(0, 1))
    assert var == pytest.approx(kT / (l0 * np.array(stiffness[:3])), rel=0.08)


# -- run.integrator = 'auto' in 3-D: exact draws for a flexible scene of static observables --
FLEXIBLE_3D = """
title = "free actin-like filament in 3-D, L = 2 lp, static observables only"
[filament]
dimension = 3
length = 34.0
elements = 10
[boundary]
kind = "free"
[run]
dt = "1 tau"
duration = "20000 tau"
equilibration = "0 tau"
[ensemble]
realizations = 4
seed = 11
executor = "serial"
[observe]
end_to_end = {}
""" + ACTIN_TOML


def test_auto_draws_the_exact_equilibrium_for_a_flexible_3d_scene_of_static_observables(tmp_path):
    """L = 2 lp, free, no MSD: 'auto' runs the exact sampler (the Metropolis step accepted
    0.005 of its proposals here and read <R^2> 19 % high at a misleading SE of 3 %), and
    <R^2> holds against the exact discrete 3-D chain (quadrature) at SE <= 0.25 %."""
    scene = parse_scene(FLEXIBLE_3D)
    point = scene.points[0]
    assert point.values["run"]["integrator"] == "equilibrium"
    assert point.integrator_reason.startswith("L/lp = 2: a flexible filament")
    assert scene.data["run"]["integrator"] == "auto"
    s = run_scene(FLEXIBLE_3D, tmp_path / "flexible.h5")
    settings = s["work"]["integrator_settings"]
    assert settings["integrator"] == "equilibrium" and "run.integrator = 'auto'" in \
        settings["chosen_by"]
    ph = s["physics"]
    exact = free_chain_mean_square_end_to_end(10, 34.0, ph["kT"], ph["stiffness_3d"])
    value, se = s["end_to_end"]["mean_square"], s["end_to_end"]["mean_square_se"]
    assert se / exact <= 0.0025 and abs(value - exact) < 4 * se, (value / exact, se / exact)


@pytest.mark.parametrize("change", [
    "[observe]\nend_to_end_msd = {}\n",            # dynamics asked for
    "[run]\nproposal = 'chain'\n",                 # a Metropolis key named
    "[loads]\ntip_force = [0.0, 0.01, 0.0]\n",     # the sampler draws the unloaded chain
    "[filament]\nlength = 4.0\n",                  # L/lp = 0.24: the Metropolis step mixes
])
def test_auto_keeps_the_metropolis_step_and_the_scene_hash_elsewhere_in_3d(change):
    text = FLEXIBLE_3D
    for line in change.strip().split("\n")[1:]:
        table = change.split("]")[0] + "]"
        key = line.split(" =")[0]
        text = "\n".join(row for row in text.split("\n") if not row.startswith(key + " ="))
        text = text.replace(table + "\n", table + "\n" + line + "\n") if table in text \
            else text + table + "\n" + line + "\n"
    scene = parse_scene(text)
    assert scene.points[0].values["run"]["integrator"] == "metropolis"
    assert scene.points[0].integrator_reason is None
    named = parse_scene(text.replace("[run]\n", "[run]\nintegrator = 'metropolis'\n"))
    assert scene.data["run"]["integrator"] == "metropolis" and scene.hash == named.hash


# -- a 3-D scene through the command line ----------------------------------------------------
def test_a_3d_scene_runs_through_the_cli_and_its_summary_shows_the_3d_rows(tmp_path, capsys):
    path = tmp_path / "small3d.toml"
    path.write_text(SMALL_3D)
    out = tmp_path / "small3d.h5"
    assert main(["run", str(path), "-o", str(out), "--no-progress"]) == 0
    capsys.readouterr()
    assert main(["summary", str(out)]) == 0
    text = capsys.readouterr().out
    for row in ("<y_tip^2>", "<z_tip^2>", "<phi_tip^2> (twist)", "<y_tip z_tip>", "<R^2>",
                "exact discrete chain", "kT x compliance", "kT L/(G J)",
                "step: metropolis (dimension 3", "proposal chain", "acceptance", "seed 5",
                "drag: translational", "rejections:"):
        assert row in text, row
    assert main(["summary", str(out), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    settings = s["work"]["integrator_settings"]
    assert settings["integrator"] == "metropolis" and settings["dimension"] == 3
    assert settings["equilibration_steps"] == 20 and settings["collection_steps"] == 400
    assert 0.9 < s["work"]["acceptance_rate"] <= 1.0
    assert s["scene"]["filament"]["dimension"] == 3 and s["seed"] == 5
    assert len(s["end_to_end_msd"]["t"]) > 5
    assert s["versions"]["polyfem"] and "numpy" in s["versions"]
    # a rerun resumes the same file (same hash) instead of computing again
    assert main(["run", str(path), "-o", str(out), "--no-progress"]) == 0
    # the report draws the tip cloud in y and z
    assert main(["report", str(out), "-d", str(tmp_path / "report")]) == 0
    assert (tmp_path / "report" / "tip_cloud.png").is_file()
    assert "<z_tip^2>" in (tmp_path / "report" / "report.md").read_text().replace("&lt;", "<") \
        .replace("&gt;", ">")


@pytest.mark.parametrize("load, check", [
    ("tip_moment = [0.01, 0.0, 0.0]", "torsion"),
    ("tip_force = [0.0, 0.0, 1e-4]", "linear_cantilever"),
    ("tip_moment = [0.0, 0.0, 2.0]", "arc"),
])
def test_3d_statics_through_the_scene_matches_the_closed_forms(load, check, tmp_path):
    text = (f"[filament]\ndimension = 3\nlength = 10.0\nelements = 20\n[loads]\n{load}\n"
            "[run]\nmode = 'static'\nload_steps = 4\n[ensemble]\nexecutor = 'serial'\n")
    s = run_scene(text, tmp_path / "static3d.h5")
    assert s["theory"]["static"]["reference"].startswith(check.split("_")[0])
    rows = {r["quantity"]: r for r in s["comparison"]}
    for q in ("tip x", "tip y", "tip z", "tip rotation x", "tip rotation y", "tip rotation z"):
        r = rows[q]
        assert r["measured"] == pytest.approx(r["theory"], rel=2e-3, abs=1e-6 * 10.0), q


# -- the grafted tip cloud in both planes, with power ---------------------------------------
RECTANGLE_3D = """
title = "grafted stiff rectangle 2:1, exact 3-D equilibrium draws"
[filament]
dimension = 3
length = 1.0
elements = 4
[section]
shape = "rectangle"
width = 0.04
height = 0.02
[material]
model = "isotropic"
E = 1.3e9
nu = 0.3
[boundary]
kind = "grafted"
[run]
integrator = "equilibrium"
dt = "tau/1000"
duration = "100 tau"
[ensemble]
realizations = 4
seed = 2027
executor = "serial"
[observe]
tip = {}
"""


def test_grafted_3d_tip_variances_in_both_planes_are_kT_times_compliance(tmp_path):
    """<y^2> = kBT c_y and <z^2> = kBT c_z (the discrete Timoshenko cantilever of each
    plane, EI3 = 4 EI2 for a 2:1 rectangle) and <phi^2> = kBT L/(G J), at L/lp = 1.2e-4
    where the exact chain lies within ~0.01 % of the linear values; 4e5 exact draws give
    SE <= 0.25 %. Power: a factor 2 in the noise is > 100 SE away; the planes swapped
    (a factor 4) fail by far more."""
    s = run_scene(RECTANGLE_3D, tmp_path / "rect.h5")
    tip, th, ph = s["tip"], s["theory"]["tip"], s["physics"]
    assert th["linear_valid"] and th["length_over_lp"] < 1e-3
    ea, k2, k3, gj, ei2, ei3 = ph["stiffness_3d"]
    kT, L, N = ph["kT"], ph["length"], ph["elements"]
    c_y = L ** 3 * (1 - 1 / (4 * N ** 2)) / (3 * ei3) + L / k2
    c_z = L ** 3 * (1 - 1 / (4 * N ** 2)) / (3 * ei2) + L / k3
    assert th["y_var_linear"] == pytest.approx(kT * c_y, rel=1e-12)
    assert th["z_var_linear"] == pytest.approx(kT * c_z, rel=1e-12)
    for key, ref in (("y_mean_square", kT * c_y), ("z_mean_square", kT * c_z),
                     ("twist_mean_square", kT * L / gj)):
        value, se = tip[key], tip[key + "_se"]
        assert se / value <= 0.0025, (key, se / value)
        assert abs(value - ref) < 4 * se, (key, value / ref, se / ref)
    assert abs(tip["yz_mean"]) < 4 * tip["yz_mean_se"]
    # negative control: the planes exchanged
    assert abs(tip["y_mean_square"] - kT * c_z) > 100 * tip["y_mean_square_se"]
    # the summary's rows agree (z within 4 against both references)
    rows = [r for r in s["comparison"] if r["quantity"] in ("<y_tip^2>", "<z_tip^2>")]
    assert len(rows) == 4 and all(abs(r["z"]) < 4 for r in rows)
    assert theory.timoshenko_tip_variance(L, ei3, k2, kT, elements=N) == pytest.approx(kT * c_y)


# -- the grafted tip MSDs in the summary, beside the linear theory ---------------------------
RECTANGLE_3D_DYNAMICS = RECTANGLE_3D.replace('integrator = "equilibrium"\ndt = "tau/1000"\n'
                                             'duration = "100 tau"',
                                             'integrator = "metropolis"\ndt = "tau/20"\n'
                                             'duration = "200 tau"\nequilibration = "0 tau"') \
    .replace("realizations = 4", "realizations = 8")


def test_grafted_3d_summary_shows_the_tip_msds_beside_the_linear_theory(tmp_path):
    """A Metropolis run of the grafted 2:1 rectangle (L/lp = 1.2e-4, N = 4, dt = tau_c/20,
    8 x 4000 steps): the summary has the y, z and twist MSD rows, at fractions of each
    field's own relaxation time and at the largest lag (50 tau_c: relaxed), and there the
    measured MSDs agree within 4 SE with the discrete model's plateau 2 kT x compliance
    (SE 2-5 %; the short-lag rows at this coarse dt are for display: backward Euler is
    ~5 % slow at one step of tau_y/5; the discretised model's exact linear response, shown
    beside them, is the reference at this N and dt, within 4 SE). No MSD rows for
    equilibrium draws (no dynamics) or beyond L/lp = LINEAR_3D_LIMIT."""
    assert 'integrator = "metropolis"' in RECTANGLE_3D_DYNAMICS
    s = run_scene(RECTANGLE_3D_DYNAMICS, tmp_path / "rect_dyn.h5")
    tm, msd = s["theory"]["tip_msd"], s["tip"]["msd"]
    ph = s["physics"]
    ea, k2, k3, gj, ei2, ei3 = ph["stiffness_3d"]
    assert tm["plateau_twist"] == pytest.approx(2 * ph["kT"] * ph["length"] / gj)
    assert tm["tau_z"] == pytest.approx(s["tau_c"], rel=1e-9) and tm["tau_y"] < tm["tau_z"] / 3.9
    assert msd["realizations"] == 8 and len(msd["t"]) == len(tm["t"]) > 8
    rows = {r["quantity"]: r for r in s["comparison"] if r["quantity"].startswith("MSD ")}
    largest = [r for q, r in rows.items() if q.endswith("largest lag)")]
    assert len(largest) == 3
    for r in largest:
        assert "plateau 2 kT x compliance" in r["note"]
        assert r["se"] / r["measured"] < 0.06 and abs(r["z"]) < 4, r
    # the discretised model's exact linear response (this N, this dt, backward Euler) is
    # beside each short-lag row; relaxed, it is the discrete plateau
    disc = [r for r in s["comparison"] if "exact linear response" in r["note"]]
    assert len(disc) >= 4 and all(abs(r["z"]) < 4 for r in disc), disc
    for key in ("y", "z", "twist"):
        assert tm[key + "_discrete"][-1] == pytest.approx(tm["plateau_" + key], rel=1e-6)
    assert any(q.startswith("MSD y_tip(t = 1") and "tau_y" in q for q in rows), list(rows)
    assert any(q.startswith("MSD z_tip(t = 0.1 tau_z") for q in rows), list(rows)
    # equilibrium draws have no dynamics: no MSD; a flexible rod: no linear theory
    eq = run_scene(RECTANGLE_3D.replace("realizations = 4", "realizations = 2"),
                   tmp_path / "rect_eq.h5")
    assert "msd" not in eq["tip"] and "tip_msd" not in eq["theory"]
    soft = run_scene(RECTANGLE_3D_DYNAMICS.replace("E = 1.3e9", "E = 1.0e6")
                     .replace("realizations = 8", "realizations = 2")
                     .replace('duration = "200 tau"', 'duration = "4 tau"'),
                     tmp_path / "rect_soft.h5")
    assert soft["theory"]["tip"]["length_over_lp"] > 0.01
    assert "tip_msd" not in soft["theory"]
    assert not any(r["quantity"].startswith("MSD ") for r in soft["comparison"])
