"""Smoke runs of benchmarks/regime_map_3d.py (the 3-D regime map, issue 11): four short runs
(free and grafted, L/lp = 0.1, N = 10, dt = tau_1/10 and /100, 0.3 s each) and one hinged
run, checking
that every estimate and its reference are written and that the near-rigid free chain's
<R^2> is the exact discrete chain's (6 SE: a loose bound, the runs are 0.1 s per
realization)."""
import importlib.util
import json
import math
from pathlib import Path

SCRIPT = Path(__file__).resolve().parent.parent / "benchmarks" / "regime_map_3d.py"


def _load():
    spec = importlib.util.spec_from_file_location("regime_map_3d", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_regime_map_3d_smoke_writes_every_estimate_against_the_exact_chain(tmp_path, capsys):
    rm = _load()
    stem = tmp_path / "rm3d"
    rm.main(["--ratios", "0.1", "--ns", "10", "--dts", "10,100", "--budget", "0.3",
             "--oracle-samples", "2000", "--out", str(stem)])
    doc = json.loads(Path(str(stem) + ".json").read_text())
    assert Path(str(stem) + ".txt").exists()
    runs = {(r["boundary"], r["per_tau"]): r for r in doc["runs"]}
    assert set(runs) == {(b, k) for b in ("free", "grafted") for k in (10, 100)}
    for r in runs.values():
        assert "error" not in r, r
        assert 0.0 < r["acceptance"] <= 1.0
        assert r["steps_per_realization"] > 0
    free = runs["free", 10]
    assert abs(free["R2_bias"]) < 6 * free["R2_se"], (free["R2_bias"], free["R2_se"])
    assert math.isfinite(runs["grafted", 10]["tip_y2_bias"])
    assert runs["grafted", 100]["oracle"]["samples"] == 2000
    # the MSD of the coarse run is compared with the finest (tau_1/100) run of its point
    assert runs["free", 10]["msd_0.1_ref_per_tau"] == 100
    assert "msd_0.1_bias" not in runs["free", 100]


def test_regime_map_3d_hinged_smoke_compares_with_the_exact_hinged_chain(tmp_path):
    """One hinged run (L/lp = 0.1, N = 10, dt = tau_1/10, 0.3 s, the manifold step): its
    <R^2> and midpoint estimates and their exact-chain references are written."""
    rm = _load()
    stem = tmp_path / "rm3d_hinged"
    rm.main(["--boundaries", "hinged", "--ratios", "0.1", "--ns", "10", "--dts", "10",
             "--budget", "0.3", "--oracle-samples", "2000", "--out", str(stem)])
    (run,) = json.loads(Path(str(stem) + ".json").read_text())["runs"]
    assert "error" not in run, run
    assert run["proposal"] == "hinged-manifold" and run["oracle"]["samples"] == 2000
    assert 0.0 < run["acceptance"] <= 1.0
    for name in ("R2", "mid_yz2"):
        assert math.isfinite(run[name + "_bias"]) and run[name + "_se"] > 0
