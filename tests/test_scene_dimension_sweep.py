"""A sweep over filament.dimension: one scene file run as the plane model and as the 3-D rod,
each point validated, resolved and compared with the theory of its own dimension."""
import json

import pytest

from polyfem.cli import main
from polyfem.errors import ParameterError
from polyfem.scene import load_stored_scene, parse_scene
from polyfem.scene.parsing import load_scene

GRAFTED_BOTH = """
title = "grafted microtubule, plane and 3-D"
[filament]
dimension = [2, 3]
length = 10.0
elements = 4
[boundary]
kind = "grafted"
[run]
dt = "tau/20"
duration = "40 tau"
equilibration = "1 tau"
[ensemble]
realizations = 4
seed = 3
executor = "serial"
[observe]
tip = {}
"""


def test_each_dimension_is_its_own_point_with_its_own_defaults():
    s = parse_scene(GRAFTED_BOTH)
    assert s.sweep[0] == ("filament.dimension", [2, 3])
    assert [p.dimension for p in s.points] == [2, 3]
    two, three = s.points
    assert two.values["run"]["integrator"] == "theta" and "proposal" not in two.values["run"]
    assert three.values["run"]["integrator"] == "metropolis"
    assert three.values["loads"]["tip_force"] == [0.0, 0.0, 0.0]
    assert two.values["loads"]["tip_force"] == [0.0, 0.0]
    # the same filament: equal tau_c, and the 3-D point's softer plane is the plane model's EI
    assert two.tau_c == pytest.approx(three.tau_c, rel=1e-12)
    assert two.physics["bending_stiffness"] == pytest.approx(three.physics["bending_stiffness"])
    # one hash per scene, kept by the stored text, other than either single dimension's
    assert load_stored_scene(s.text).hash == s.hash
    singles = {parse_scene(GRAFTED_BOTH.replace("[2, 3]", str(d))).hash for d in (2, 3)}
    assert s.hash not in singles and len(singles) == 2


def test_a_dimension_sweep_combines_with_another_sweep():
    s = parse_scene(GRAFTED_BOTH.replace("length = 10.0", "length = [5.0, 10.0]"))
    assert [(p.dimension, p.get("filament.length")) for p in s.points] == [
        (2, 5.0), (2, 10.0), (3, 5.0), (3, 10.0)]
    assert [p.index for p in s.points] == [0, 1, 2, 3]


@pytest.mark.parametrize("text, message", [
    ("dimension = [2, 3]\nstrain_measure = 'chord'",
     "with filament.dimension = 3: filament.strain_measure: only used with filament.dimension = 2"),
    ("dimension = [2, 2]", "filament.dimension: a sweep is a list of distinct values out of 2 and 3"),
    ("dimension = [2, 4]", "filament.dimension: a sweep is a list of distinct values out of 2 and 3"),
    ("dimension = [3, 2]\nelements = 1", "filament.elements: expected an integer in [2, 100000]"),
])
def test_bad_dimension_sweeps_exit_2_with_one_line(text, message, tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(f"[filament]\n{text}\n[observe]\ntip = {{}}\n")
    with pytest.raises(ParameterError, match=message.replace("[", r"\[")):
        load_scene(path)
    capsys.readouterr()
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    # a problem of both dimensions is named once, without the dimension
    if "elements" in text:
        assert "with filament.dimension" not in err[0]


def test_both_points_run_and_hold_the_tip_variance_against_their_own_theory(tmp_path, capsys):
    """The plane point is stepped by the theta method, the 3-D point by the rod's Metropolis
    chain; each tip variance is held against kT x compliance of its own model (for this
    tube the two compliances are equal), within 4 SE (a display check, SE ~ 8 %)."""
    path = tmp_path / "both.toml"
    path.write_text(GRAFTED_BOTH)
    out = tmp_path / "both.h5"
    assert main(["run", str(path), "-o", str(out), "--no-progress"]) == 0
    capsys.readouterr()
    assert main(["summary", str(out), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert [p["parameters"]["filament.dimension"] for p in s["points"]] == [2, 3]
    assert s["points"][0]["work"]["integrator_settings"]["integrator"] == "theta"
    assert s["points"][1]["work"]["integrator_settings"]["dimension"] == 3
    y2 = [[r for r in p["comparison"] if r["quantity"] == "<y_tip^2>"] for p in s["points"]]
    plane_chain = next(r for r in y2[0] if r["note"].startswith("exact discrete chain"))
    rod_linear = next(r for r in y2[1] if r["note"].startswith("kT x compliance"))
    # the plane model's exact chain lies below the 3-D rod's linear kT x compliance by
    # O(L/lp) (L/lp = 0.0019 here), as the rod's own exact chain does
    lp_ratio = 10.0 / s["points"][0]["physics"]["persistence_length"]
    assert 0 < 1 - plane_chain["theory"] / rod_linear["theory"] < 2 * lp_ratio
    assert any(r["quantity"] == "<z_tip^2>" for r in s["points"][1]["comparison"])
    assert not any(r["quantity"] == "<z_tip^2>" for r in s["points"][0]["comparison"])
    for r in y2[0] + y2[1]:
        assert abs(r["measured"] - r["theory"]) < 4 * r["se"], r
