"""polyfem report: PNG figures and report.md from stored results, never recomputing."""
from polyfem.cli import main
from polyfem.run import run_scene

PNG = b"\x89PNG\r\n\x1a\n"

SWEEP = """
title = "tiny tip sweep"
[filament]
length = [5.0, 10.0]
elements = 10
[material]
model = "transversely-isotropic"
chi = [2, 6]
[run]
dt = "tau/50"
duration = "10 tau"
equilibration = "1 tau"
[ensemble]
realizations = 3
executor = "serial"
[observe]
tip = {every = "tau/20"}
"""

MSD = """
title = "tiny hinged MSD"
[filament]
length = 20.0
elements = 10
[boundary]
kind = "hinged"
[run]
dt = "tau/100"
duration = "10 tau"
equilibration = "1 tau"
[ensemble]
realizations = 3
executor = "serial"
[observe]
end_to_end_msd = {}
end_to_end = {}
"""

STATIC = """
[run]
mode = "static"
[filament]
elements = 10
[loads]
tip_force = [[0.0, 0.001], [0.0, 0.3]]
"""


def _report(text, tmp_path, monkeypatch, name):
    """Run ``text``, then write its report while any attempt to simulate fails
    (reports read stored results only)."""
    out = tmp_path / f"{name}.h5"
    run_scene(text, out)
    import polyfem.simulation
    import polyfem.static

    def refuse(*args, **kwargs):
        raise AssertionError("the report recomputed a simulation")

    monkeypatch.setattr(polyfem.simulation.Simulation, "run", refuse)
    monkeypatch.setattr(polyfem.static, "solve_static", refuse)
    directory = tmp_path / f"{name}-report"
    assert main(["report", str(out), "-d", str(directory)]) == 0
    return directory


def check_png(path):
    data = path.read_bytes()
    assert data.startswith(PNG) and len(data) > 10_000, path


def test_sweep_report_has_lp_figure_clouds_and_tables(tmp_path, monkeypatch):
    d = _report(SWEEP, tmp_path, monkeypatch, "sweep")
    check_png(d / "persistence_length.png")
    for k in range(4):
        check_png(d / f"tip_cloud_{k}.png")
    md = (d / "report.md").read_text()
    assert "![lp against L](persistence_length.png)" in md
    assert "| quantity | measured ± SE | theory | z | note |" in md
    assert "&lt;y_tip^2&gt; (um^2)" in md and "## Point 3: filament.length=10, material.chi=6" in md
    assert "static Timoshenko" in md and "```toml" in md


def test_msd_report_has_the_rescaled_msd_figure(tmp_path, monkeypatch):
    d = _report(MSD, tmp_path, monkeypatch, "msd")
    check_png(d / "msd.png")
    md = (d / "report.md").read_text()
    assert "](msd.png)" in md and "MSD(t = " in md and "Var R" in md


def test_static_report(tmp_path, monkeypatch):
    d = _report(STATIC, tmp_path, monkeypatch, "static")
    check_png(d / "static.png")
    md = (d / "report.md").read_text()
    assert "linear_cantilever" in md and "elastica" in md


def test_msd_summary_carries_the_discretised_model_at_the_measured_lags(tmp_path):
    """The stored MSD theory includes the exact linear response of the run's own
    mesh and time step (polyfem.linear_response), at the lags measured."""
    import numpy as np

    summary = run_scene(MSD, tmp_path / "msd.h5")
    tm = summary["theory"]["end_to_end_msd"]
    t = np.asarray(summary["end_to_end_msd"]["t"], float)
    # (the stored discrete curve is not compared with the function that made it:
    # that would test nothing; its physics is tested in tests/test_theory_msd.py)
    assert len(tm["value_discrete"]) == len(t)
    # the two theories share the plateau up to the mesh error of N = 10 (~5 %)
    assert abs(tm["value_discrete"][-1] / tm["value"][-1] - 1) < 0.08
    rows = [r for r in summary["comparison"] if "discretised model" in r.get("note", "")]
    assert rows and all(r["theory"] > 0 for r in rows)


def test_a_sampled_oracles_own_error_enters_the_z_of_its_row():
    """The hinged and free-chain <R>, Var R, <R^2> oracles are weighted or direct samples
    (2e6 draws): at L/lp = 2.4 (hinged, L = 20 um, N = 20) the oracle's Var R had a 0.7 %
    SE before it took the nearly closed chains from the exact density (0.09 % since,
    docs/THEORY.md 10.9), larger than a long run's 0.16 %. Measured on such a run: 14.393 +- 0.023 against
    14.491 +- 0.100; without the oracle's SE the row read z = -4.3, a false alarm."""
    from polyfem.compare import _oracle_row

    row = _oracle_row("Var R", "um^2", 14.393, 0.023, 14.4911, 0.1002, "exact hinged chain")
    assert row["theory_se"] == 0.1002 and "SE 0.1" in row["note"]
    assert -1.0 < row["z"] < -0.9  # not the -4.3 of the run's SE alone
    exact = _oracle_row("<R^2>", "um^2", 1.0, 0.01, 1.02, None, "closed form")
    assert "theory_se" not in exact and abs(exact["z"] + 2.0) < 1e-12
