"""Scene files: validation messages with key paths, time expressions, sweeps,
the canonical hash, tau_c conventions and the builders (no simulation runs here)."""
import re
from pathlib import Path

import pytest

from polyfem import theory
from polyfem.errors import ParameterError
from polyfem.scene import (
    KEYS,
    build_filament,
    build_simulation,
    build_static,
    keys_markdown,
    load_scene,
    load_stored_scene,
    parse_override,
    parse_scene,
    parse_time,
)

ROOT = Path(__file__).resolve().parents[1]

GRAFTED = """
title = "grafted"
[filament]
length = 10.0
elements = 20
[observe]
tip = {}
"""


def error_of(text, **kw):
    with pytest.raises(ParameterError) as info:
        parse_scene(text, **kw)
    return str(info.value)


# -- validation messages ----------------------------------------------------------
def test_unknown_key_is_named_with_its_path_and_the_valid_keys():
    msg = error_of("[filament]\nlenght = 3\n[observe]\ntip = {}\n")
    assert msg == ("filament.lenght: unknown key; valid keys in [filament]: dimension, length, "
                   "elements, strain_measure")


def test_unknown_table_and_observable_list_the_valid_ones():
    assert error_of("[fluids]\nkT = 1\n[observe]\ntip = {}").startswith(
        "fluids: unknown key; valid top-level keys and tables: title, filament, section")
    assert error_of("[observe]\ntip_cloud = {}") == (
        "observe.tip_cloud: unknown observable; valid: tip, end_to_end, end_to_end_msd, shape")


def test_wrong_types_are_rejected_with_the_expected_type():
    assert error_of("[filament]\nelements = 20.5\n[observe]\ntip = {}") == (
        "filament.elements: expected an integer in [2, 100000]; got 20.5")
    assert error_of("[filament]\nlength = 'long'\n[observe]\ntip = {}") == (
        "filament.length: expected a number in (0, inf) um; got 'long'")
    assert error_of("[boundary]\nkind = 'pinned'\n[observe]\ntip = {}") == (
        "boundary.kind: expected one of 'free', 'hinged', 'grafted'; got 'pinned'")
    assert error_of("[section]\nabaqus_shear_compensation = 1\n[observe]\ntip = {}") == (
        "section.abaqus_shear_compensation: expected true or false; got 1")
    assert error_of("[loads]\ntip_force = [1.0]\n[observe]\ntip = {}").startswith(
        "loads.tip_force: expected two numbers [x, y] (2-D) or three [x, y, z] (3-D) (pN)")


def test_out_of_range_values_give_the_range():
    assert error_of("[run]\ntheta = 0.3\n[observe]\ntip = {}") == (
        "run.theta: expected a number in [0.5, 1]; got 0.3")
    assert error_of("[fluid]\nkT = -1.0\n[observe]\ntip = {}") == (
        "fluid.kT: expected a number in (0, inf) pN um; got -1.0")
    assert error_of("[filament]\nelements = 1\n[observe]\ntip = {}") == (
        "filament.elements: expected an integer in [2, 100000]; got 1")
    assert error_of("[ensemble]\nrealizations = [2, 4]\n[observe]\ntip = {}") == (
        "ensemble.realizations: expected an integer in [1, 1000000]; got a list (this key "
        "cannot be swept)")


def test_bad_time_expression_message():
    assert error_of("[observe]\ntip = {every = 'fast'}") == (
        "observe.tip.every: expected a time ('tau/1000', '30 tau', '2e-4' s or a number of "
        "seconds); got 'fast'")
    assert error_of("[run]\ndt = 'tau/0'\n[observe]\ntip = {}").startswith("run.dt: expected a time")
    assert error_of("[run]\ndt = 0\n[observe]\ntip = {}") == "run.dt: expected a time > 0; got 0"


def test_bad_material_parameters_are_validated_by_the_plugin_with_the_key_path():
    assert error_of("[material]\nE = -1.0\n[observe]\ntip = {}") == (
        "material.E: must be a finite number in (0, inf) pN/um^2; got -1")
    assert error_of("[material]\nmodel = 'isotropic'\nchi = 3\n[observe]\ntip = {}") == (
        "material.chi: unknown key for material 'isotropic'; valid: model, E, nu, "
        "persistence_length, bending_rigidity")
    msg = error_of("[material]\nmodel = 'transversely-isotropic'\n[observe]\ntip = {}")
    assert msg.startswith("material: 'transversely-isotropic' needs exactly one of chi")
    assert error_of("[material]\nmodel = 'steel'\n[observe]\ntip = {}").startswith(
        "material.model: expected one of 'isotropic', 'shear-softening', "
        "'transversely-isotropic'")


def test_bad_parameter_of_one_sweep_point_names_the_point():
    msg = error_of("[material]\nmodel = 'transversely-isotropic'\nchi = [3, 13]\n"
                   "[observe]\ntip = {}")
    assert msg.startswith("material.chi: must be a finite number in [-3, 12]")
    assert msg.endswith("(sweep point 1: material.chi=13)")


def test_every_problem_is_reported_at_once():
    msg = error_of("[filament]\nlenght = 3\nelements = 0\n[observe]\ntip = {every = 'x'}")
    assert "filament.lenght: unknown key" in msg
    assert "filament.elements: expected an integer" in msg
    assert "observe.tip.every: expected a time" in msg


def test_cross_key_rules():
    assert error_of("[run]\nmode = 'brownian'") .startswith("observe: nothing to measure")
    assert "needs 'grafted' ends" in error_of("[run]\nmode = 'static'\n[boundary]\nkind = 'hinged'")
    assert error_of("[run]\nmode = 'static'\n[observe]\ntip = {}").startswith(
        "observe: run.mode = 'static' measures the static tip pose")
    assert "'multi-tau' needs a constant step" in error_of(
        "[run]\nschedule = 'paper'\n[observe]\nend_to_end_msd = {estimator = 'multi-tau'}")
    assert error_of("[run]\nlargest_dt = 'tau/10'\n[observe]\ntip = {}").startswith(
        "run.largest_dt: only used with run.schedule = 'paper'")
    assert error_of("[section]\nshape = 'circle'\ninner_radius = 0.001\n[observe]\ntip = {}") \
        .startswith("section.inner_radius: not used with section.shape = 'circle'")
    assert error_of("[run]\ndt = 2.0\nduration = 1.0\n[observe]\ntip = {}").startswith(
        "run.dt: must not exceed run.duration")
    assert error_of("[ensemble]\nstop_on = 'tip'\n[observe]\nend_to_end = {}").startswith(
        "ensemble.stop_on: 'tip' is not observed")


def test_invalid_toml_is_a_parameter_error():
    assert error_of("[filament\nlength = 3").startswith("<string>: not valid TOML")


# -- time expressions -------------------------------------------------------------------
@pytest.mark.parametrize("text, seconds", [
    ("tau/1000", 1e-4), ("30 tau", 3.0), ("30*tau", 3.0), ("2 tau/1000", 2e-4),
    ("tau", 0.1), ("tau_c/10", 0.01), ("3e-4", 3e-4), ("3e-4 s", 3e-4), (2e-4, 2e-4), (0, 0.0),
])
def test_time_expressions_resolve_against_tau_c(text, seconds):
    assert parse_time(text).seconds(0.1) == pytest.approx(seconds, rel=1e-12)


def test_scene_times_follow_tau_c_of_each_point():
    scene = parse_scene(GRAFTED + "[run]\ndt = 'tau/200'\nduration = '50 tau'\n")
    p = scene.points[0]
    assert p.seconds["run.dt"] == pytest.approx(p.tau_c / 200, rel=1e-12)
    assert p.seconds["run.duration"] == pytest.approx(50 * p.tau_c, rel=1e-12)
    assert p.steps() == 10000
    assert p.seconds["run.equilibration"] == pytest.approx(5 * p.tau_c)   # constant default


# -- tau_c conventions (THEORY.md sections 1 and 5) -----------------------------------
@pytest.mark.parametrize("boundary, exact, paper", [
    ("hinged", 9.924e-3, 1.960e-3),     # T§5: tau1 hinged exact, paper's 1.5 pi
    ("free", 1.931e-3, 9.924e-3),       # T§5: tau1 free exact (4.7300), paper's pi
    ("grafted", 7.821e-2, 7.821e-2),
])
def test_tau_conventions_match_theory_table(boundary, exact, paper):
    text = f"[filament]\nlength = 10.0\n[boundary]\nkind = '{boundary}'\n[observe]\nend_to_end = {{}}\n"
    p_exact = parse_scene(text).points[0]
    p_paper = parse_scene(text + "[run]\ntau_convention = 'paper'\n").points[0]
    assert p_exact.tau_c == pytest.approx(exact, rel=1e-3)
    assert p_paper.tau_c == pytest.approx(paper, rel=1e-3)
    assert p_exact.tau_paper == p_paper.tau_c and p_paper.tau_exact == p_exact.tau_c
    # the paper's swap (T§1): 5.06x too short for hinged, 5.14x too long for free
    ratio = p_paper.tau_c / p_exact.tau_c
    assert ratio == pytest.approx({"hinged": 1 / 5.0625, "free": 5.138,
                                   "grafted": 0.9998}[boundary], rel=2e-3)


def test_shear_soft_tau_uses_the_timoshenko_relaxation_time():
    p = parse_scene("[filament]\nlength = 5.0\n[material]\nmodel = 'transversely-isotropic'\n"
                    "chi = 6\n[observe]\ntip = {}").points[0]
    ph = p.physics
    expected = theory.longest_relaxation_time("grafted", 5.0, ph["bending_stiffness"],
                                              ph["drag_coefficient"],
                                              shear_stiffness=ph["shear_stiffness"])
    eb = theory.longest_relaxation_time("grafted", 5.0, ph["bending_stiffness"],
                                        ph["drag_coefficient"])
    assert p.tau_c == pytest.approx(expected, rel=1e-12)
    assert p.tau_c > 10 * eb          # chi = 6: shear dominates the compliance (T§5)


# -- sweeps -------------------------------------------------------------------------------
def test_sweep_is_the_cartesian_product_in_schema_order():
    scene = parse_scene("[material]\nmodel = 'transversely-isotropic'\nchi = [0, 6]\n"
                        "[filament]\nlength = [5, 10, 20]\n[observe]\ntip = {}")
    assert [k for k, _ in scene.sweep] == ["filament.length", "material.chi"]
    params = [p.parameters for p in scene.points]
    assert params == [{"filament.length": L, "material.chi": c}
                      for L in (5.0, 10.0, 20.0) for c in (0.0, 6.0)]
    # each point fully resolved: its own length, stiffness and tau_c
    p = scene.points[5]
    assert p.values["filament"]["length"] == 20.0 and p.values["material"]["chi"] == 6.0
    assert p.physics["shear_stiffness"] < 1.0 < scene.points[0].physics["shear_stiffness"]
    assert p.tau_c > scene.points[4].tau_c


def test_sweep_of_pairs_and_distinct_values():
    scene = parse_scene("[run]\nmode = 'static'\n[loads]\ntip_force = [[0, 0.1], [0, 0.2]]")
    assert [p.parameters["loads.tip_force"] for p in scene.points] == [[0.0, 0.1], [0.0, 0.2]]
    assert error_of("[filament]\nlength = [5, 5.0]\n[observe]\ntip = {}") == (
        "filament.length: sweep values must be distinct; got [5, 5.0]")


# -- canonical hash -----------------------------------------------------------------------
def test_hash_ignores_formatting_comments_order_and_explicit_defaults():
    a = parse_scene(GRAFTED)
    b = parse_scene("# a comment\n[observe]\ntip = { every = 0 }\n[filament]\nelements = 20\n"
                    "length = 10   # um\n[boundary]\nkind = 'grafted'\n[material]\n"
                    "model = 'isotropic'\nE = 1.3e9\nnu = 0.3\ntitle_unused = 1\n"
                    .replace("title_unused = 1\n", "") + "\n")
    assert a.hash == b.hash
    assert re.fullmatch(r"[0-9a-f]{64}", a.hash)
    assert parse_scene(GRAFTED).hash == a.hash                      # stable between parses


def test_hash_changes_with_physics_but_not_with_ensemble_size_or_execution():
    base = parse_scene(GRAFTED).hash
    assert parse_scene(GRAFTED.replace("length = 10.0", "length = 10.5")).hash != base
    assert parse_scene(GRAFTED + "[ensemble]\nseed = 7\n").hash != base
    assert parse_scene(GRAFTED.replace("tip = {}", "tip = {every = 'tau/10'}")).hash != base
    same = GRAFTED.replace('title = "grafted"', 'title = "renamed"') + (
        "[ensemble]\nrealizations = 99\nworkers = 3\nexecutor = 'serial'\n"
        "target_relative_error = 0.05\n").replace("workers = 3\n", "")
    assert parse_scene(same).hash == base
    # a time written two ways is the same time
    assert parse_scene(GRAFTED + "[run]\ndt = 'tau/1000'\n").hash == parse_scene(
        GRAFTED + "[run]\ndt = '0.001 tau'\n").hash


def test_overrides_apply_before_validation_and_are_recorded():
    scene = parse_scene(GRAFTED, overrides={"filament.length": [5, 10], "run.dt": "tau/50",
                                            "observe.end_to_end": {}})
    assert len(scene.points) == 2 and "end_to_end" in scene.points[0].observables
    assert "# filament.length = [5, 10]" in scene.text
    assert scene.hash != parse_scene(GRAFTED).hash
    with pytest.raises(ParameterError, match="filament.elements: expected an integer"):
        parse_scene(GRAFTED, overrides={"filament.elements": 0.5})
    assert parse_override("run.duration=20 tau") == ("run.duration", "20 tau")
    assert parse_override("filament.length=[5, 10]") == ("filament.length", [5, 10])


def test_default_scene_and_examples_are_valid():
    from polyfem.scene import default_scene_path

    assert load_scene(default_scene_path()).points[0].physics["boundary"] == "grafted"
    for path in sorted((ROOT / "examples").glob("*.toml")):
        assert load_scene(path).points


def test_docs_key_reference_is_in_sync_with_the_schema():
    doc = (ROOT / "docs" / "scenes.md").read_text()
    assert keys_markdown() in doc, "regenerate the key reference of docs/scenes.md"
    for key in KEYS:
        assert f"`{key.name}`" in doc


# -- builders ---------------------------------------------------------------------------
def test_build_simulation_builds_only_the_requested_observables():
    scene = parse_scene(GRAFTED.replace("tip = {}", "tip = {every = 'tau/100'}\n"
                                        "end_to_end_msd = {}"))
    p = scene.points[0]
    sim = build_simulation(p)
    assert [o.name for o in sim.observables] == ["tip", "end_to_end_msd"]
    assert sim.observables[0].every == pytest.approx(p.tau_c / 100)
    assert sim.observables[1].estimator == "multi-tau"
    assert sim.model.drag.coefficient == pytest.approx(p.physics["drag_coefficient"])
    assert sim.model.drag.rotational == "rayleigh"      # isotropic: linear regime
    assert sim.schedule.dt == pytest.approx(p.tau_c / 1000)
    assert sim.model.filament.bending_stiffness == pytest.approx(21.6966, rel=1e-5)   # T§5


def test_anisotropic_friction_reaches_the_drag():
    p = parse_scene(GRAFTED + "[fluid]\nfriction = 'anisotropic'\nparallel_drag_ratio = 0.4\n"
                    ).points[0]
    drag = build_simulation(p).model.drag
    assert drag.anisotropic and drag.parallel_coefficient == pytest.approx(
        0.4 * p.physics["drag_coefficient"])
    assert error_of(GRAFTED + "[fluid]\nfriction = 'anisotropic'\ndrag_matrix = 'consistent'\n"
                    ) == "fluid.drag_matrix: anisotropic friction needs 'lumped'; got 'consistent'"


def test_abaqus_compensation_scales_the_shear_stiffness():
    text = ("[filament]\nlength = 10.0\n[material]\nmodel = 'transversely-isotropic'\nchi = 6\n"
            "[observe]\ntip = {}\n")
    plain = parse_scene(text).points[0]
    comp = parse_scene(text + "[section]\nabaqus_shear_compensation = true\n").points[0]
    f_p = theory.abaqus_slenderness_factor(0.5, plain.physics["area"],
                                           plain.physics["second_moment"])
    assert f_p == pytest.approx(0.0101, rel=1e-2)                      # T§3.1, L = 10 um
    assert comp.physics["shear_stiffness"] == pytest.approx(f_p * plain.physics["shear_stiffness"])
    fil = build_filament(comp)
    assert fil.shear_stiffness == pytest.approx(comp.physics["shear_stiffness"], rel=1e-12)


def test_paper_schedule_defaults():
    p = parse_scene(GRAFTED.replace("tip = {}", "end_to_end_msd = {}")
                    + "[run]\nschedule = 'paper'\n").points[0]
    sim = build_simulation(p)
    assert sim.observables[0].estimator == "single-origin"
    segs = sim.schedule.segments()
    assert not segs[0].collect and segs[0].dt == pytest.approx(p.tau_c / 100)
    assert segs[1].dt == pytest.approx(1e-5 * p.tau_c)


def test_build_static_task_solves_the_cantilever():
    p = parse_scene("[run]\nmode = 'static'\n[filament]\nelements = 10\n[loads]\n"
                    "tip_force = [0.0, 0.001]").points[0]
    out = build_static(p).run(0, None)
    ph = p.physics
    expected = theory.cantilever_tip_deflection(0.001, 10.0, ph["bending_stiffness"],
                                                shear_stiffness=ph["shear_stiffness"],
                                                elements=10)
    assert out["static.tip_y"] == pytest.approx(expected, rel=1e-4)


def test_stored_scene_text_reloads_with_its_overrides():
    """A results file stores the scene text plus its --set overrides as a comment
    block; load_stored_scene rebuilds the scene that ran (same hash, same times)."""
    text = ("[filament]\nlength = 20.0\n[boundary]\nkind = \"hinged\"\n[run]\ndt = \"tau/100\"\n"
            "[observe]\nend_to_end_msd = {}\n")
    ran = load_scene(text, overrides={"run.tau_convention": "paper", "filament.elements": 10,
                                      "run.equilibration": "1 tau"})
    again = load_stored_scene(ran.text)
    assert again.hash == ran.hash and again.hash != load_scene(text).hash
    p, q = ran.points[0], again.points[0]
    assert q.physics["elements"] == 10 and q.tau_c == p.tau_c
    assert q.seconds["run.dt"] == p.seconds["run.dt"]
    assert load_stored_scene(text).hash == load_scene(text).hash
