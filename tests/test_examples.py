"""Every example runs, with reduced sizes, and shows the physics it demonstrates.

Each scene of examples/ runs through ``run_scene(..., overrides=...)`` (fewer and
shorter realizations, serially); the assertions compare with theory within 4
standard errors of the measurement (THEORY.md sections cited), check that the
error bar is small enough for the comparison to mean something (power), and,
where cheap, that a wrong theory is rejected (negative control). No stored
numbers.
"""
import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from polyfem import compare
from polyfem.run import run_scene

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SERIAL = {"ensemble.executor": "serial", "ensemble.workers": "auto"}


def run_example(name, tmp_path, **overrides):
    return run_scene(EXAMPLES / name, tmp_path / (Path(name).stem + ".h5"),
                     overrides={**SERIAL, **overrides})


def msd_row(summary, fraction):
    """Measured MSD, SE and theory at the lag closest to fraction * tau_c: the mode sum with
    the axial stretch, which the default step samples whole at any dt (docs/model.md 5)."""
    m, th = summary["end_to_end_msd"], summary["theory"]["end_to_end_msd"]
    assert th["stretch_sampled"] == pytest.approx(1.0, abs=1e-3)
    i = int(np.argmin(np.abs(np.log(m["t"] / (fraction * summary["tau_c"])))))
    assert abs(math.log(m["t"][i] / (fraction * summary["tau_c"]))) < math.log(1.5)
    return i, m["value"][i], m["se"][i], th["value_with_stretch"][i]


MSD_SMALL = {"run.dt": "tau/1000", "run.duration": "20 tau", "run.equilibration": "1 tau",
             "ensemble.realizations": 16}


@pytest.mark.parametrize("name", ["ex01_free_msd.toml", "ex02_hinged_msd.toml"])
def test_end_to_end_msd_follows_the_exact_mode_sum(name, tmp_path):
    """F(t) against the exact mode sums (THEORY.md 2.3) with the axial stretch term (2.2),
    whose modes relax far below dt and which the default correction samples whole."""
    s = run_example(name, tmp_path, **MSD_SMALL)
    for fraction in (0.01, 0.1, 1.0):
        _, value, se, theory = msd_row(s, fraction)
        assert abs(value - theory) <= 4 * se, (fraction, value, se, theory)
    # power: the plateau scales as kT^2, so a factor 2 in the noise would be
    # many SE away; at t = 0.01 tau_c the error bar is a few percent
    i, value, se, theory = msd_row(s, 0.01)
    assert se / value < 0.1
    # negative control: the same theory with twice the drag (time axis halved)
    ph = s["physics"]
    wrong = compare.msd_predictions(s["end_to_end_msd"]["t"], ph["boundary"], ph["length"],
                                    ph["bending_stiffness"], ph["axial_stiffness"],
                                    2 * ph["drag_coefficient"], ph["kT"])
    assert abs(value - wrong["value_with_stretch"][i]) > 4 * se


def test_grafted_tip_variance_matches_equipartition(tmp_path):
    """<y_tip^2> = kT x tip compliance (THEORY.md 3.1), compared with the exact
    discrete chain (3.3); <x_tip> likewise; P(y) centred."""
    s = run_example("ex03_grafted_tip_cloud.toml", tmp_path, **{
        "filament.elements": 10, "run.dt": "tau/100", "run.duration": "50 tau",
        "run.equilibration": "1 tau", "ensemble.realizations": 16,
        "observe.tip.every": "tau/20"})
    tip, th = s["tip"], s["theory"]["tip"]
    assert abs(tip["y_mean_square"] - th["y_var"]) <= 4 * tip["y_mean_square_se"]
    assert tip["y_mean_square_se"] / tip["y_mean_square"] < 0.125   # power: 2x noise is 8 SE
    assert abs(tip["y_mean"]) <= 4 * tip["y_mean_se"]
    assert abs(tip["x_mean"] - th["x_mean"]) <= 4 * tip["x_mean_se"]
    lp = s["persistence_length"]
    assert abs(lp["value"] - th["persistence_length_chain"]) <= 4 * lp["se"]


def test_persistence_sweep_follows_the_static_timoshenko_model(tmp_path):
    """lp against L and chi (THEORY.md 3.1, 5): equal to the static Timoshenko
    cantilever model (the exact small-deflection answer) within 4 SE; at chi = 6 it
    grows with L and is far from the Abaqus emulation and from the isotropic lp."""
    s = run_example("ex04_persistence_sweep.toml", tmp_path, **{
        "filament.length": [5.0, 10.0], "material.chi": [3, 6], "filament.elements": 10,
        "run.dt": "tau/50", "run.duration": "50 tau", "run.equilibration": "1 tau",
        "ensemble.realizations": 16, "ensemble.min_realizations": 8,
        "ensemble.target_relative_error": 0.06, "observe.tip.every": "tau/20"})
    points = {(p["parameters"]["filament.length"], p["parameters"]["material.chi"]): p
              for p in s["points"]}
    assert len(points) == 4
    for key, p in points.items():
        lp, th = p["persistence_length"], p["theory"]["tip"]
        assert abs(lp["value"] - th["persistence_length_chain"]) <= 4 * lp["se"], key
        assert lp["se"] / lp["value"] < 0.125, key
        if p["stopped_by_rule"]:
            assert p["realizations"] < 16
    lp5, lp10 = (points[(L, 6.0)]["persistence_length"] for L in (5.0, 10.0))
    assert lp10["value"] - lp5["value"] > 4 * math.hypot(lp5["se"], lp10["se"])
    for L in (5.0, 10.0):
        p = points[(L, 6.0)]
        lp, th = p["persistence_length"], p["theory"]["tip"]
        assert lp["value"] - th["persistence_length_abaqus"] > 4 * lp["se"]
        assert th["persistence_length"] - lp["value"] > 4 * lp["se"]


def test_static_cantilever_converges_to_the_elastica(tmp_path):
    """Linear Timoshenko cantilever for the smallest load, the elastica for the
    others (docs/model.md 2), with second-order convergence in N."""
    errors = {}
    for n in (10, 20):
        s = run_example("ex05_static_cantilever.toml", tmp_path / str(n),
                        **{"filament.elements": n})
        errors[n] = []
        for p in s["points"]:
            ref = p["theory"]["static"]
            y, y_ref = p["static"]["tip_position"][1], ref["tip_position"][1]
            rel = abs(y - y_ref) / abs(y_ref)
            load = abs(p["physics"]["tip_force"][1]) * 100.0 / p["physics"]["bending_stiffness"]
            if ref["reference"] == "linear_cantilever":
                assert rel < load ** 2          # geometric nonlinearity, O((P L^2/EI)^2)
            else:
                assert ref["reference"] == "elastica"
                assert rel < 1.0 / n ** 2       # one-point elements: O(1/N^2)
                errors[n].append(rel)
    ratios = np.array(errors[10]) / np.array(errors[20])
    assert np.all((ratios > 3.0) & (ratios < 5.0)), ratios


def test_custom_material_example(tmp_path):
    """The Python-API example: a plugin's shear modulus enters the tip variance
    as Timoshenko predicts (THEORY.md 3.1); Euler-Bernoulli is rejected."""
    spec = importlib.util.spec_from_file_location("ex06_custom_material",
                                                  EXAMPLES / "ex06_custom_material.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    r = module.main(realizations=12, duration_in_tau=50.0, elements=10, verbose=False)
    assert abs(r["z_chain"]) <= 4 and abs(r["z_timoshenko"]) <= 4
    assert r["y_mean_square_se"] / r["y_mean_square"] < 0.125
    assert abs(r["z_euler_bernoulli"]) > 4
    from polyfem.material import available_materials, unregister_material
    assert "sliding-protofilaments" in available_materials()
    unregister_material("sliding-protofilaments")  # leave the registry as the session found it


def test_hinged_actin_metropolis_holds_the_exact_hinged_chain(tmp_path):
    """examples/ex10: hinged actin, L = 0.6 lp, the Metropolis step on the hinged states
    (docs/model.md 10.5), 8 x 250 tau_c: <R^2>, <R> and Var R against the exact hinged
    chain (THEORY.md 10.6) within 4 SE, <R^2> at SE <= 0.25 % (a 1 % error fails); the
    continuum WLC value, 1 % lower, is rejected."""
    s = run_example("ex10_hinged_actin_metropolis.toml", tmp_path, **{"run.duration": "250 tau"})
    e, th = s["end_to_end"], s["theory"]["end_to_end"]
    assert th["reference"].startswith("exact hinged chain")
    assert s["work"]["acceptance_rate"] > 0.9
    assert s["work"]["integrator_settings"]["proposal_used"] == "hinged-manifold"
    assert e["mean_square_se"] / e["mean_square"] <= 0.0025
    for key in ("mean_square", "mean", "var"):
        se = math.hypot(e[key + "_se"], th[key + "_se"])
        assert abs(e[key] - th[key]) <= 4 * se, (key, e[key], th[key], se)
    se = math.hypot(e["mean_square_se"], th["mean_square_se"])
    assert abs(e["mean_square"] - th["mean_square_continuum"]) > 4 * se
