"""The 3-D examples run in smoke mode and show the physics they demonstrate (4 SE)."""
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
