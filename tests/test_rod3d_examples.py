"""The 3-D examples (Python API and scene files) run in smoke mode and show the physics
they demonstrate (4 SE)."""
import importlib.util
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def load(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_free_actin_3d_end_to_end_matches_the_exact_chain():
    r = load("ex07_free_actin_3d").run(steps=3000, seed=2)
    assert abs(r["R2"] - r["exact_discrete"]) < 4 * r["se"]
    assert r["acceptance"] > 0.1


def test_grafted_microtubule_3d_tip_cloud_is_kT_times_compliance():
    r = load("ex08_grafted_microtubule_3d").run(steps=1500, seed=3)
    for name in ("y2", "z2", "twist2"):
        assert abs(r[name] - r[name + "_theory"]) < 4 * r[name + "_se"], name
    assert r["y2_theory"] == pytest.approx(r["z2_theory"], rel=1e-9)
    assert r["acceptance"] > 0.9


# -- the same two experiments as scene files (polyfem run examples/ex0[78]_*.toml) -------------
SERIAL = {"ensemble.executor": "serial", "ensemble.workers": "auto"}


def run_scene_example(name, tmp_path, **overrides):
    from polyfem.run import run_scene

    return run_scene(EXAMPLES / name, tmp_path / (Path(name).stem + ".h5"),
                     overrides={**SERIAL, **overrides})


def rows_of(summary):
    out = {}
    for r in summary["comparison"]:
        out.setdefault(r["quantity"], []).append(r)
    return out


def test_free_actin_3d_scene_end_to_end_matches_the_exact_chain(tmp_path):
    s = run_scene_example("ex07_free_actin_3d.toml", tmp_path, **{
        "ensemble.realizations": 2, "run.duration": "3000 tau"})
    e2e, exact = s["end_to_end"], s["theory"]["end_to_end"]["mean_square"]
    assert abs(e2e["mean_square"] - exact) < 4 * e2e["mean_square_se"]
    # power: L^2 - <R^2> ~ kT; a factor 2 in the noise moves it by > 4 SE
    assert 4 * e2e["mean_square_se"] < 0.5 * (s["physics"]["length"] ** 2 - exact)
    twist = rows_of(s)["<phi_tip^2> (twist)"][0]
    assert abs(twist["z"]) < 4 and "exact discrete chain" in twist["note"]
    assert "<y_tip^2>" not in rows_of(s)     # a free tip cloud has no equilibrium value
    assert s["work"]["acceptance_rate"] > 0.1


def test_grafted_microtubule_3d_scene_tip_cloud_is_kT_times_compliance(tmp_path):
    s = run_scene_example("ex08_grafted_microtubule_3d.toml", tmp_path, **{
        "ensemble.realizations": 4, "run.duration": "75 tau"})
    tip, th = s["tip"], s["theory"]["tip"]
    assert th["y_var_linear"] == pytest.approx(th["z_var_linear"], rel=1e-12)
    for key, lin in (("y_mean_square", "y_var_linear"), ("z_mean_square", "z_var_linear"),
                     ("twist_mean_square", "twist_var_linear")):
        assert abs(tip[key] - th[lin]) < 4 * tip[key + "_se"], key
        assert tip[key + "_se"] / tip[key] < 0.125, key   # power: 2x noise is 8 SE
    # the short-lag tip MSD rows are left out: at dt = tau_c/20 with 1.6 % of the steps
    # rejected (each a step without motion) and an SE from 4 realizations they are for
    # display (tests/test_rod3d_msd.py tests the dynamics); the relaxed largest lag is exact
    assert all(abs(r["z"]) < 4 for q, rs in rows_of(s).items() for r in rs if r["z"] is not None
               and not (q.startswith("MSD ") and "largest lag" not in q))
    assert sum(q.startswith("MSD ") and "largest lag" in q for q in rows_of(s)) == 3
    assert s["work"]["acceptance_rate"] > 0.9


def test_hinged_microtubule_3d_scene_end_to_end_matches_the_exact_hinged_chain(tmp_path):
    """examples/ex11 (the compiled manifold step) at half its realizations: <R^2>, <R> and
    Var R within 4 SE of the exact hinged 3-D chain. Power: the measured quantity is
    the deficit L^2 - <R^2> (0.06 um^2 of 100): a 10 % error in it is > 4 SE (4.3
    measured)."""
    s = run_scene_example("ex11_hinged_microtubule_3d.toml", tmp_path, **{
        "ensemble.realizations": 4})
    assert s["work"]["integrator_settings"]["proposal"] == "hinged-manifold"
    e2e, exact = s["end_to_end"], s["theory"]["end_to_end"]["mean_square"]
    assert abs(e2e["mean_square"] - exact) < 4 * e2e["mean_square_se"]
    assert 4 * e2e["mean_square_se"] < 0.1 * (s["physics"]["length"] ** 2 - exact)
    rows = rows_of(s)
    for q in ("<R^2>", "<R>", "Var R"):
        assert abs(rows[q][0]["z"]) < 4 and "exact hinged 3-D chain" in rows[q][0]["note"], q
    assert s["work"]["acceptance_rate"] > 0.9
