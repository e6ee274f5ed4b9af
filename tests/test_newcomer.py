"""The small things a newcomer hit (issue 12): the seed's documented maximum, the materials
listing, summary lines said once, the scene text of an extended run, the "blocking"
warning that names its quantity, and materials given by persistence length or EI."""
import json
import warnings

import h5py
import numpy as np
import pytest

from polyfem.cli import format_summary, main
from polyfem.errors import ParameterError
from polyfem.run import read_results, run_scene
from polyfem.scene import load_scene, load_stored_scene
from polyfem.statistics import UnreliableEstimateWarning
from polyfem.store import Store

TINY = """
title = "newcomer"
[filament]
length = 10.0
elements = 4
[run]
dt = "tau/20"
duration = "3 tau"
equilibration = "1 tau"
[ensemble]
realizations = 2
seed = 1
executor = "serial"
[observe]
tip = {every = "tau/20"}
"""

ACTIN = """
title = "actin"
[filament]
length = 10.0
elements = 10
[section]
shape = "circle"
outer_radius = 0.0035
[material]
model = "isotropic"
%s
[run]
dt = "tau/50"
duration = "10 tau"
[observe]
tip = {}
"""


def test_the_documented_seed_maximum_is_accepted_and_one_more_refused():
    top = 2 ** 63 - 1
    assert load_scene(TINY.replace("seed = 1", f"seed = {top}")).data["ensemble"]["seed"] == top
    with pytest.raises(ParameterError, match=rf"\[0, {top}\]; got {top + 1}$"):
        load_scene(TINY.replace("seed = 1", f"seed = {top + 1}"))


def test_materials_lists_scene_defaults_and_exclusive_parameters(capsys):
    assert main(["materials"]) == 0
    out = capsys.readouterr().out
    iso = out[out.index("isotropic  ("):out.index("shear-softening  (")]
    e_line = next(line for line in iso.splitlines() if line.split()[:1] == ["E"])
    assert "required" not in e_line and "1.3e+09 (scene)" in e_line
    ti = out[out.index("transversely-isotropic  ("):]
    for name in ("chi", "G12"):
        line = next(x for x in ti.splitlines() if x.split()[:1] == [name])
        assert "required" not in line and "one of chi/G12" in line
    assert "give exactly one of chi, G12" in ti
    assert "persistence_length" in iso and "bending_rigidity" in iso


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("newcomer")
    out = d / "tiny.h5"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        summary = run_scene(TINY, out)
    return out, summary, caught


def test_summary_says_realizations_and_wall_time_once(tiny_run):
    out, summary, _ = tiny_run
    text = format_summary(summary, out)
    assert text.count("wall time") == 1 and text.count("realizations 2") == 1, text


def test_unfinished_notice_is_said_once(tiny_run, tmp_path):
    out, _, _ = tiny_run
    cut = tmp_path / "unfinished.h5"
    cut.write_bytes(out.read_bytes())
    with h5py.File(cut, "r+") as f:  # as if the run had stopped before its summary
        del f["points/0/summary"]
    text = format_summary(read_results(cut), cut)
    assert text.count("not finished") == 1 and text.count("run the same") == 1, text
    assert "2 of 2 realization(s) stored" in text


def test_blocking_warning_names_the_quantity_and_what_to_do(tiny_run):
    _, _, caught = tiny_run
    messages = [str(w.message) for w in caught if issubclass(w.category,
                                                             UnreliableEstimateWarning)]
    assert len(messages) == 1, messages
    assert "observe.tip" in messages[0] and "run.duration (now 3 tau_c)" in messages[0]


def test_extended_run_stores_the_scene_text_it_ran(tiny_run, tmp_path):
    out, _, _ = tiny_run
    ext = tmp_path / "extended.h5"
    ext.write_bytes(out.read_bytes())
    run_scene(TINY, ext, overrides={"ensemble.realizations": 3})
    with Store.open(ext) as s:
        text = s.scene_text
        history = json.loads(h5py.File(ext, "r").attrs["scene_text_history"])
    assert load_stored_scene(text).data["ensemble"]["realizations"] == 3
    assert load_stored_scene(history[0]).data["ensemble"]["realizations"] == 2
    assert read_results(ext)["realizations"] == 3


def test_material_by_persistence_length_gives_that_lp_and_by_ei_that_ei():
    kT = 4.045e-3  # pN um, the scene default
    by_lp = load_scene(ACTIN % "persistence_length = 17.0").points[0].physics
    assert np.isclose(by_lp["persistence_length"], 17.0)
    assert np.isclose(by_lp["bending_stiffness"], 17.0 * kT)
    by_ei = load_scene(ACTIN % "bending_rigidity = 0.07").points[0].physics
    assert np.isclose(by_ei["bending_stiffness"], 0.07)
    second_moment = np.pi * 0.0035 ** 4 / 4
    assert np.isclose(by_ei["young_modulus"], 0.07 / second_moment)
    at_kt = load_scene((ACTIN % "persistence_length = 17.0").replace(
        "[run]", "[fluid]\nkT = 8.09e-3\n[run]")).points[0].physics
    assert np.isclose(at_kt["bending_stiffness"], 17.0 * 8.09e-3)  # lp at the scene's kT


@pytest.mark.parametrize("given", ["E = 1e9\npersistence_length = 17.0",
                                   "persistence_length = 17.0\nbending_rigidity = 0.07"])
def test_more_than_one_of_e_lp_and_ei_is_refused_naming_them(given):
    with pytest.raises(ParameterError, match="give exactly one of E .*persistence_length"):
        load_scene(ACTIN % given)


def test_persistence_length_must_be_positive_and_sweeps():
    with pytest.raises(ParameterError, match="material.persistence_length"):
        load_scene(ACTIN % "persistence_length = -1.0")
    scene = load_scene(ACTIN % "persistence_length = [10.0, 17.0]")
    assert [round(p.physics["persistence_length"], 6) for p in scene.points] == [10.0, 17.0]


def test_progress_bar_says_it_is_compiling_until_the_first_realization():
    import io

    from polyfem.ensemble import tqdm_progress

    out = io.StringIO()
    bar = tqdm_progress(starting="compiling the kernels", file=out, mininterval=0)
    bar(0, 4, 0.0)
    assert "compiling the kernels" in out.getvalue()
    bar(1, 4, 40.0)  # the first realization, after a long compilation
    tail = out.getvalue().split("\r")[-1]
    assert "compiling" not in tail and "1/4" in tail
    assert bar._bar.initial == 1  # the rate (and time left) count from here
    bar(4, 4, 41.0)
